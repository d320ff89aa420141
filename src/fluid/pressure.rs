//! Pressure Poisson solver: multigrid-preconditioned conjugate gradients (MGPCG) on the cell-centred
//! MAC grid, for any grid size (elongated, odd, non-power-of-two). On grids with walls all round and
//! few cells along z (the tanks) a solve starts with the direct solve of [`super::direct`], whose
//! residual is at round-off; CG takes over from its result only if that misses the tolerance.
//!
//! Solves `A ψ = b` with `A ψ_ij = Σ_nb (ψ_ij − ψ_nb)/h²` (the negative five-point Laplacian; a wall
//! removes its neighbour, i.e. homogeneous Neumann, a periodic side wraps). With Neumann walls all
//! round, A is singular with the constants as null space: `b` is projected to zero mean (its
//! compatibility condition) and so is every preconditioned residual, which fixes the mean of ψ.
//! Internally every level works with the finite-volume form `M = V A` (V the cell area), whose
//! coefficient across a face is `face length / distance between the two cell centres`; it is
//! symmetric on a grid of unequal cells as well.
//!
//! Preconditioner: one V-cycle. Each level pairs the cells of the level above along both axes,
//! `n → ⌈n/2⌉`; with an odd count the last coarse cell holds one cell only, so a coarse grid covers
//! exactly the domain and its cells may be unequal near the far wall. Prolongation P is bilinear
//! between cell centres (on equal cells the weights 9/16, 3/16, 3/16, 1/16 from the four nearest
//! coarse cells; constant beyond the outermost centre at a wall; wrapped when periodic), restriction
//! is its exact transpose Pᵀ (applied one axis at a time: P is a product of the two axes' linear
//! interpolations), and the coarse operator is M rediscretised on the coarse cells (the
//! correction `P M_c⁻¹ Pᵀ`). Smoothing is red–black Gauss–Seidel, red–black before and black–red
//! after the coarse correction, so the cycle is a symmetric operator and CG applies (Tatebe 1993,
//! "The multigrid preconditioned conjugate gradient method"). Coarsening stops when a side has fewer
//! than 3 cells (a periodic side also stops when odd); the coarsest level, a few dozen cells on the
//! default grids, is solved exactly by a banded Cholesky factorisation computed once (the operator's
//! coefficients depend on the grid only; one cell is pinned to remove the constant null space and the
//! result is projected to zero mean). Converged when ‖b − Aψ‖₂ ≤ tol ‖b‖₂.
//!
//! The first red pass of each level starts from ψ = 0, so it is `b / diag` at every red cell. The
//! sums of CG (dot products, means) are kept in [`LANES`] interleaved partial sums added pairwise at
//! the end: a fixed order for a given grid, so the same bits on every run and for any thread count,
//! and additions that do not wait on each other; the vector updates of CG are done in the same
//! pass as the sums that follow them.

use super::direct::{CosineSolver, DIRECT_MAX_NZ};
use crate::math::Real;

/// Errors of the pressure solver.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PressureError {
    /// Grid too small.
    #[error("pressure grid {nx} x {nz} is too small: at least 2 x 2 cells are needed")]
    TooSmall {
        /// Cells along x.
        nx: usize,
        /// Cells along z.
        nz: usize,
    },
    /// The requested depth is more than the grid allows.
    #[error("multigrid depth {requested} is more than the {nx} x {nz} grid allows (at most {possible} levels: each coarsening halves both sides, rounding up, while both have at least 3 cells)")]
    TooDeep {
        /// Levels requested.
        requested: usize,
        /// Levels possible.
        possible: usize,
        /// Cells along x.
        nx: usize,
        /// Cells along z.
        nz: usize,
    },
    /// No convergence.
    #[error("pressure solver did not reach relative residual {tol:.1e} in {iterations} iterations (reached {residual:.3e})")]
    NotConverged {
        /// Relative residual asked for.
        tol: Real,
        /// Iterations done.
        iterations: usize,
        /// Relative residual reached.
        residual: Real,
    },
}

/// The cells of one level along one axis.
#[derive(Debug, Clone)]
struct Axis {
    periodic: bool,
    /// Length of the domain (m).
    length: Real,
    /// Cell widths (m).
    width: Vec<Real>,
    /// Cell centres (m from the first wall).
    centre: Vec<Real>,
    /// Fine cells held by each cell (1 or 2; 1 on the finest level).
    children: Vec<u8>,
    /// `g[f]` = 1 / (distance between the centres on either side of face f), faces 0..=n, face f
    /// between cells f − 1 and f; 0 at a wall; across the wrap (faces 0 and n) when periodic.
    g: Vec<Real>,
}

impl Axis {
    fn from_widths(width: Vec<Real>, children: Vec<u8>, periodic: bool) -> Self {
        let n = width.len();
        let mut centre = Vec::with_capacity(n);
        let mut start = 0.0;
        for w in &width {
            centre.push(start + 0.5 * w);
            start += w;
        }
        let length = start;
        let mut g = vec![0.0; n + 1];
        for f in 1..n {
            g[f] = 1.0 / (centre[f] - centre[f - 1]);
        }
        if periodic {
            let wrap = 1.0 / (length - centre[n - 1] + centre[0]);
            g[0] = wrap;
            g[n] = wrap;
        }
        Self {
            periodic,
            length,
            width,
            centre,
            children,
            g,
        }
    }

    fn uniform(n: usize, h: Real, periodic: bool) -> Self {
        Self::from_widths(vec![h; n], vec![1; n], periodic)
    }

    fn len(&self) -> usize {
        self.width.len()
    }

    /// The next coarser axis: cells 2c and 2c + 1 become cell c (the last alone when n is odd).
    fn coarsen(&self) -> Self {
        let n = self.len();
        let (width, children): (Vec<Real>, Vec<u8>) = (0..n.div_ceil(2))
            .map(|c| {
                if 2 * c + 1 < n {
                    (self.width[2 * c] + self.width[2 * c + 1], 2)
                } else {
                    (self.width[2 * c], 1)
                }
            })
            .unzip();
        Self::from_widths(width, children, self.periodic)
    }

    fn is_uniform(&self) -> bool {
        self.width.iter().all(|w| *w == self.width[0])
    }

    /// Linear-interpolation weights from the coarse cells onto each fine cell: `(a, w_a, b, w_b)`.
    fn prolongation_weights(&self, coarse: &Axis) -> Vec<(usize, Real, usize, Real)> {
        let cn = coarse.len();
        (0..self.len())
            .map(|i| {
                let c = i / 2;
                if coarse.children[c] == 1 {
                    return (c, 1.0, c, 0.0);
                }
                let xf = self.centre[i];
                let xc = coarse.centre[c];
                // The other coarse centre on the far side of the fine one, if there is one.
                let other = if xf < xc {
                    if c > 0 {
                        Some((c - 1, coarse.centre[c - 1]))
                    } else if coarse.periodic {
                        Some((cn - 1, coarse.centre[cn - 1] - coarse.length))
                    } else {
                        None
                    }
                } else if c + 1 < cn {
                    Some((c + 1, coarse.centre[c + 1]))
                } else if coarse.periodic {
                    Some((0, coarse.centre[0] + coarse.length))
                } else {
                    None
                };
                match other {
                    Some((o, xo)) => {
                        let wo = (xf - xc) / (xo - xc);
                        (c, 1.0 - wo, o, wo)
                    }
                    None => (c, 1.0, c, 0.0),
                }
            })
            .collect()
    }
}

/// The restriction along one axis, the transpose of [`Axis::prolongation_weights`]: for each coarse
/// cell the fine cells its prolongation reaches, in ascending order, with their weights, in
/// [`Gather::WIDTH`] slots (unused slots weigh zero and point at the first fine cell).
#[derive(Debug, Clone, Default)]
struct Gather {
    /// Fine cell of slot s of coarse cell c at `c * WIDTH + s`.
    fine: Vec<usize>,
    weight: Vec<Real>,
}

impl Gather {
    /// Slots a coarse cell has: two fine cells of its own and one on either side.
    const WIDTH: usize = 4;

    fn transpose(weights: &[(usize, Real, usize, Real)], coarse_cells: usize) -> Self {
        let mut lists: Vec<Vec<(usize, Real)>> = vec![vec![]; coarse_cells];
        for (f, &(a, wa, b, wb)) in weights.iter().enumerate() {
            for (c, w) in [(a, wa), (b, wb)] {
                if w != 0.0 {
                    lists[c].push((f, w));
                }
            }
        }
        let mut g = Self::default();
        for list in lists {
            // Every coarse cell is the parent of at least one fine cell, whose weight to it is
            // non-zero, and of at most two, with at most one neighbour on either side.
            assert!(
                !list.is_empty() && list.len() <= Self::WIDTH,
                "a coarse cell gathers from one to {} fine cells",
                Self::WIDTH
            );
            let pad = list[0].0;
            for s in 0..Self::WIDTH {
                let (f, w) = list.get(s).copied().unwrap_or((pad, 0.0));
                g.fine.push(f);
                g.weight.push(w);
            }
        }
        g
    }

    /// The fine cells and weights of coarse cell `c`.
    #[inline(always)]
    fn of(&self, c: usize) -> (&[usize], &[Real]) {
        let range = c * Self::WIDTH..(c + 1) * Self::WIDTH;
        (&self.fine[range.clone()], &self.weight[range])
    }
}

#[derive(Debug, Clone)]
struct Level {
    nx: usize,
    nz: usize,
    ax: Axis,
    az: Axis,
    /// `(c_x, c_z)`: the face coefficients when all cells are equal (`dz/dx`, `dx/dz`).
    uniform: Option<(Real, Real)>,
    /// Interpolation weights from the next coarser level (empty on the coarsest).
    px: Vec<(usize, Real, usize, Real)>,
    pz: Vec<(usize, Real, usize, Real)>,
    /// The restriction (Pᵀ) along each axis onto the next coarser level (empty on the coarsest).
    rx: Gather,
    rz: Gather,
    /// The residual restricted along x only: fine rows × coarse columns.
    t: Vec<Real>,
    x: Vec<Real>,
    b: Vec<Real>,
    r: Vec<Real>,
}

impl Level {
    fn new(ax: Axis, az: Axis) -> Self {
        let (nx, nz) = (ax.len(), az.len());
        let uniform = (ax.is_uniform() && az.is_uniform()).then(|| {
            let (hx, hz) = (ax.width[0], az.width[0]);
            (hz / hx, hx / hz)
        });
        Self {
            nx,
            nz,
            ax,
            az,
            uniform,
            px: vec![],
            pz: vec![],
            rx: Gather::default(),
            rz: Gather::default(),
            t: vec![],
            x: vec![0.0; nx * nz],
            b: vec![0.0; nx * nz],
            r: vec![0.0; nx * nz],
        }
    }

    /// Calls `f(neighbour index, coefficient)` for every face of cell (i, j) that has a neighbour.
    #[inline(always)]
    fn for_each_neighbour(&self, i: usize, j: usize, mut f: impl FnMut(usize, Real)) {
        let (nx, nz) = (self.nx, self.nz);
        let k = j * nx + i;
        let (hx, hz) = (self.ax.width[i], self.az.width[j]);
        if i > 0 {
            f(k - 1, hz * self.ax.g[i]);
        } else if self.ax.periodic {
            f(k + nx - 1, hz * self.ax.g[0]);
        }
        if i + 1 < nx {
            f(k + 1, hz * self.ax.g[i + 1]);
        } else if self.ax.periodic {
            f(k + 1 - nx, hz * self.ax.g[nx]);
        }
        if j > 0 {
            f(k - nx, hx * self.az.g[j]);
        }
        if j + 1 < nz {
            f(k + nx, hx * self.az.g[j + 1]);
        }
    }

    /// Diagonal and Σ c_nb x_nb at cell (i, j).
    #[inline(always)]
    fn edge_terms(&self, x: &[Real], i: usize, j: usize) -> (Real, Real) {
        let (mut diag, mut s) = (0.0, 0.0);
        self.for_each_neighbour(i, j, |n, c| {
            diag += c;
            s += c * x[n];
        });
        (diag, s)
    }

    /// `out = M x`.
    fn apply(&self, x: &[Real], out: &mut [Real]) {
        let (nx, nz) = (self.nx, self.nz);
        for j in 0..nz {
            match self.uniform {
                Some((cx, cz)) if j > 0 && j + 1 < nz => {
                    let d = 2.0 * (cx + cz);
                    for i in [0, nx - 1] {
                        let (diag, s) = self.edge_terms(x, i, j);
                        out[j * nx + i] = diag * x[j * nx + i] - s;
                    }
                    // Row slices: the loop has no index checks (the same sums as cell by cell).
                    let row = j * nx;
                    let (xd, xr, xu) = (
                        &x[row - nx..row],
                        &x[row..row + nx],
                        &x[row + nx..row + 2 * nx],
                    );
                    let o = &mut out[row..row + nx];
                    for i in 1..nx - 1 {
                        o[i] = d * xr[i] - cx * (xr[i - 1] + xr[i + 1]) - cz * (xd[i] + xu[i]);
                    }
                }
                _ => {
                    for i in 0..nx {
                        let (diag, s) = self.edge_terms(x, i, j);
                        out[j * nx + i] = diag * x[j * nx + i] - s;
                    }
                }
            }
        }
    }

    /// `r = b − M x` (the arithmetic of [`Level::apply`] followed by the subtraction).
    fn residual(&mut self) {
        let (nx, nz) = (self.nx, self.nz);
        let mut r = std::mem::take(&mut self.r);
        for j in 0..nz {
            let row = j * nx;
            match self.uniform {
                Some((cx, cz)) if j > 0 && j + 1 < nz => {
                    let d = 2.0 * (cx + cz);
                    let (x, b) = (&self.x, &self.b);
                    let (xd, xr, xu) = (
                        &x[row - nx..row],
                        &x[row..row + nx],
                        &x[row + nx..row + 2 * nx],
                    );
                    let (br, rr) = (&b[row..row + nx], &mut r[row..row + nx]);
                    for i in 1..nx - 1 {
                        rr[i] = br[i]
                            - (d * xr[i] - cx * (xr[i - 1] + xr[i + 1]) - cz * (xd[i] + xu[i]));
                    }
                    for i in [0, nx - 1] {
                        let (diag, s) = self.edge_terms(x, i, j);
                        r[row + i] = b[row + i] - (diag * x[row + i] - s);
                    }
                }
                _ => {
                    for i in 0..nx {
                        let k = row + i;
                        let (diag, s) = self.edge_terms(&self.x, i, j);
                        r[k] = self.b[k] - (diag * self.x[k] - s);
                    }
                }
            }
        }
        self.r = r;
    }

    /// The red pass from x = 0: every red cell's neighbours are zero, so it becomes `b / diag`
    /// (as [`Level::smooth_colour`] computes it); the black cells stay zero.
    fn smooth_red_from_zero(&mut self) {
        let (nx, nz) = (self.nx, self.nz);
        let mut x = std::mem::take(&mut self.x);
        x.fill(0.0);
        for j in 0..nz {
            let row = j * nx;
            let start = j % 2;
            match self.uniform {
                Some((cx, cz)) if j > 0 && j + 1 < nz && nx > 2 => {
                    let inv_d = 1.0 / (2.0 * (cx + cz));
                    let mut i = 2 - start;
                    while i + 1 < nx {
                        x[row + i] = self.b[row + i] * inv_d;
                        i += 2;
                    }
                    for i in [0, nx - 1] {
                        if i % 2 == start {
                            x[row + i] = self.b[row + i] / self.edge_terms(&x, i, j).0;
                        }
                    }
                }
                _ => {
                    for i in (start..nx).step_by(2) {
                        x[row + i] = self.b[row + i] / self.edge_terms(&x, i, j).0;
                    }
                }
            }
        }
        self.x = x;
    }

    /// One Gauss–Seidel sweep over the cells of one colour ((i + j) % 2 == colour), in ascending
    /// order along each row.
    fn smooth_colour(&mut self, colour: usize) {
        let (nx, nz) = (self.nx, self.nz);
        let mut x = std::mem::take(&mut self.x);
        for j in 0..nz {
            let start = (colour + j) % 2;
            match self.uniform {
                Some((cx, cz)) if j > 0 && j + 1 < nz && nx > 2 => {
                    let inv_d = 1.0 / (2.0 * (cx + cz));
                    let row = j * nx;
                    if start == 0 {
                        let (diag, s) = self.edge_terms(&x, 0, j);
                        x[row] = (self.b[row] + s) / diag;
                    }
                    {
                        let (below, rest) = x.split_at_mut(row);
                        let xd = &below[row - nx..];
                        let (xr, above) = rest.split_at_mut(nx);
                        let xu = &above[..nx];
                        let br = &self.b[row..row + nx];
                        let mut i = 2 - start;
                        while i + 1 < nx {
                            xr[i] = (br[i] + cx * (xr[i - 1] + xr[i + 1]) + cz * (xd[i] + xu[i]))
                                * inv_d;
                            i += 2;
                        }
                    }
                    if (nx - 1 - start).is_multiple_of(2) {
                        let (diag, s) = self.edge_terms(&x, nx - 1, j);
                        x[row + nx - 1] = (self.b[row + nx - 1] + s) / diag;
                    }
                }
                _ => {
                    let mut i = start;
                    while i < nx {
                        let k = j * nx + i;
                        let (diag, s) = self.edge_terms(&x, i, j);
                        x[k] = (self.b[k] + s) / diag;
                        i += 2;
                    }
                }
            }
        }
        self.x = x;
    }

    /// `coarse.b = Pᵀ r`, one axis at a time: each fine row onto the coarse columns (into `t`),
    /// then those rows onto the coarse rows.
    fn restrict_onto(&mut self, coarse: &mut Level) {
        let cnx = coarse.nx;
        let slots = || {
            self.rx
                .fine
                .chunks_exact(Gather::WIDTH)
                .zip(self.rx.weight.chunks_exact(Gather::WIDTH))
        };
        for (fr, tr) in self
            .r
            .chunks_exact(self.nx)
            .zip(self.t.chunks_exact_mut(cnx))
        {
            for (t, (cols, wx)) in tr.iter_mut().zip(slots()) {
                *t = wx[0] * fr[cols[0]]
                    + wx[1] * fr[cols[1]]
                    + wx[2] * fr[cols[2]]
                    + wx[3] * fr[cols[3]];
            }
        }
        for jc in 0..coarse.nz {
            let (rows, wz) = self.rz.of(jc);
            let acc = &mut coarse.b[jc * cnx..(jc + 1) * cnx];
            acc.fill(0.0);
            for (&jf, &wz) in rows.iter().zip(wz) {
                if wz == 0.0 {
                    continue;
                }
                for (a, t) in acc.iter_mut().zip(&self.t[jf * cnx..(jf + 1) * cnx]) {
                    *a += wz * t;
                }
            }
        }
    }

    /// `x += P coarse.x`, the four bilinear terms of each fine cell in order.
    fn prolong_from(&mut self, coarse: &Level) {
        let (nxf, cnx) = (self.nx, coarse.nx);
        for (jf, &(za, wza, zb, wzb)) in self.pz.iter().enumerate() {
            let ca = &coarse.x[za * cnx..(za + 1) * cnx];
            let cb = &coarse.x[zb * cnx..(zb + 1) * cnx];
            let row = &mut self.x[jf * nxf..(jf + 1) * nxf];
            for (v, &(xa, wxa, xb, wxb)) in row.iter_mut().zip(&self.px) {
                let mut t = *v;
                t += wza * wxa * ca[xa];
                t += wza * wxb * ca[xb];
                t += wzb * wxa * cb[xa];
                t += wzb * wxb * cb[xb];
                *v = t;
            }
        }
    }
}

/// Exact solver of the coarsest level: banded Cholesky of M with the first cell pinned to zero.
#[derive(Debug, Clone)]
struct BandedCholesky {
    /// Position of each cell in the elimination order (the pinned cell at 0).
    pos: Vec<usize>,
    /// Half bandwidth.
    bw: usize,
    /// Rows of L (positions 1..n, renumbered from 0), each `bw + 1` entries ending at the diagonal.
    l: Vec<Real>,
    y: Vec<Real>,
}

/// Largest band storage of the coarsest level's factor (entries); beyond it CG is used.
const MAX_BAND_ENTRIES: usize = 1 << 22;

impl BandedCholesky {
    /// Factorises M of `lev`, ordering the cells so that the band is narrowest, or `None` when the
    /// factor would exceed [`MAX_BAND_ENTRIES`].
    fn new(lev: &Level) -> Option<Self> {
        let (nx, nz) = (lev.nx, lev.nz);
        let n = nx * nz;
        // Candidate orders: x fastest; z fastest with the columns folded (0, nx−1, 1, nx−2, …) so
        // that a periodic wrap stays inside the band, or in natural order without a wrap.
        let rank_x: Vec<usize> = if lev.ax.periodic {
            (0..nx)
                .map(|i| {
                    if 2 * i < nx {
                        2 * i
                    } else {
                        2 * (nx - 1 - i) + 1
                    }
                })
                .collect()
        } else {
            (0..nx).collect()
        };
        let x_fastest: Vec<usize> = (0..n).collect();
        let z_fastest: Vec<usize> = (0..n).map(|k| rank_x[k % nx] * nz + k / nx).collect();
        let band = |pos: &[usize]| {
            let mut bw = 0;
            for j in 0..nz {
                for i in 0..nx {
                    let k = j * nx + i;
                    lev.for_each_neighbour(i, j, |m, _| bw = bw.max(pos[k].abs_diff(pos[m])));
                }
            }
            bw
        };
        let (bx, bz) = (band(&x_fastest), band(&z_fastest));
        let (pos, bw) = if bz < bx {
            (z_fastest, bz)
        } else {
            (x_fastest, bx)
        };
        let m = n - 1;
        if m * (bw + 1) > MAX_BAND_ENTRIES {
            return None;
        }
        let w = bw + 1;
        // Assemble the band of M without the pinned row and column: a[(p, q)] at p*w + q + bw − p.
        let mut l = vec![0.0; m * w];
        for j in 0..nz {
            for i in 0..nx {
                let k = j * nx + i;
                let p = pos[k];
                if p == 0 {
                    continue;
                }
                lev.for_each_neighbour(i, j, |nb, c| {
                    l[(p - 1) * w + bw] += c;
                    let q = pos[nb];
                    if q != 0 && q < p {
                        l[(p - 1) * w + (q - 1) + bw - (p - 1)] -= c;
                    }
                });
            }
        }
        // In-place Cholesky, row by row.
        for p in 0..m {
            let lo = p.saturating_sub(bw);
            for q in lo..=p {
                let mut s = l[p * w + q + bw - p];
                for k in lo.max(q.saturating_sub(bw))..q {
                    s -= l[p * w + k + bw - p] * l[q * w + k + bw - q];
                }
                if q == p {
                    // M without one row and column is positive definite (irreducibly diagonally
                    // dominant); a non-positive pivot cannot happen, but guard against round-off.
                    l[p * w + bw] = s.max(Real::MIN_POSITIVE).sqrt();
                } else {
                    l[p * w + q + bw - p] = s / l[q * w + bw];
                }
            }
        }
        Some(Self {
            pos,
            bw,
            l,
            y: vec![0.0; m],
        })
    }

    /// Solves M x = b (b summing to zero) for x with zero mean.
    fn solve(&mut self, b: &[Real], x: &mut [Real]) {
        let (bw, w, m) = (self.bw, self.bw + 1, self.y.len());
        let y = &mut self.y;
        for (k, &p) in self.pos.iter().enumerate() {
            if p > 0 {
                y[p - 1] = b[k];
            }
        }
        for p in 0..m {
            let lo = p.saturating_sub(bw);
            let s: Real = y[lo..p]
                .iter()
                .enumerate()
                .fold(y[p], |s, (d, yq)| s - self.l[p * w + lo + d + bw - p] * yq);
            y[p] = s / self.l[p * w + bw];
        }
        for p in (0..m).rev() {
            let hi = (p + w).min(m);
            let s: Real = y[p + 1..hi].iter().enumerate().fold(y[p], |s, (d, yq)| {
                let q = p + 1 + d;
                s - self.l[q * w + p + bw - q] * yq
            });
            y[p] = s / self.l[p * w + bw];
        }
        for (k, &p) in self.pos.iter().enumerate() {
            x[k] = if p > 0 { y[p - 1] } else { 0.0 };
        }
        remove_mean(x);
    }
}

/// Whether a grid of `nz` cells along z (periodic along x or not) is solved by the direct solve of
/// [`super::direct`]: walls all round and at most [`DIRECT_MAX_NZ`] cells along z.
pub fn solves_directly(nz: usize, periodic_x: bool) -> bool {
    !periodic_x && nz <= DIRECT_MAX_NZ
}

/// Statistics of one solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveStats {
    /// CG iterations (one V-cycle each).
    pub iterations: usize,
    /// Relative residual at the start.
    pub initial_residual: Real,
    /// Relative residual at the end.
    pub final_residual: Real,
    /// The direct solve was used (CG iterations, if any, followed it).
    pub direct: bool,
}

impl SolveStats {
    /// Mean reduction of the residual per iteration (the convergence factor per cycle).
    pub fn factor_per_cycle(&self) -> Real {
        if self.iterations == 0 || self.initial_residual <= 0.0 {
            return 0.0;
        }
        (self.final_residual / self.initial_residual).powf(1.0 / self.iterations as Real)
    }
}

/// The MGPCG solver for one grid.
#[derive(Debug, Clone)]
pub struct PressureSolver {
    levels: Vec<Level>,
    coarse: Option<BandedCholesky>,
    /// The direct solve, on grids where it applies and is the cheaper (`None` elsewhere).
    direct: Option<CosineSolver>,
    /// Cell area of the finest grid (m²): `M = area · A`.
    area: Real,
    /// Relative residual target.
    pub tolerance: Real,
    /// Iteration cap.
    pub max_iterations: usize,
    /// Smoothing sweeps (each a red and a black pass) before and after the coarse correction.
    pub sweeps: usize,
    r: Vec<Real>,
    z: Vec<Real>,
    p: Vec<Real>,
    q: Vec<Real>,
}

/// Partial sums a reduction keeps.
const LANES: usize = 8;

/// `Σ_k f(k)` over `0..n`, calling `f` in ascending k: term k goes to partial sum `k mod LANES`
/// (the last `n mod LANES` terms to a tail), the partial sums are then added pairwise. The order
/// is fixed by `n` alone, so the result is the same bits on every run; the independent partial
/// sums let the additions overlap instead of waiting on each other.
#[inline(always)]
fn lane_sum(n: usize, mut f: impl FnMut(usize) -> Real) -> Real {
    let mut s = [0.0; LANES];
    let full = n - n % LANES;
    for k in (0..full).step_by(LANES) {
        for (l, sl) in s.iter_mut().enumerate() {
            *sl += f(k + l);
        }
    }
    let mut tail = 0.0;
    for k in full..n {
        tail += f(k);
    }
    let mut w = LANES;
    while w > 1 {
        w /= 2;
        for l in 0..w {
            s[l] += s[l + w];
        }
    }
    s[0] + tail
}

fn dot(a: &[Real], b: &[Real]) -> Real {
    let (a, b) = (&a[..a.len()], &b[..a.len()]);
    lane_sum(a.len(), |k| a[k] * b[k])
}

fn mean(v: &[Real]) -> Real {
    lane_sum(v.len(), |k| v[k]) / v.len() as Real
}

pub(crate) fn remove_mean(v: &mut [Real]) {
    let m = mean(v);
    for x in v.iter_mut() {
        *x -= m;
    }
}

/// `x += α p`, `r −= α q`, returning the new `r · r`.
fn step_and_norm(alpha: Real, x: &mut [Real], r: &mut [Real], p: &[Real], q: &[Real]) -> Real {
    let n = x.len();
    let (r, p, q) = (&mut r[..n], &p[..n], &q[..n]);
    lane_sum(n, |k| {
        x[k] += alpha * p[k];
        r[k] -= alpha * q[k];
        r[k] * r[k]
    })
}

/// Removes the mean of z, returning the new `r · z`.
fn centre_and_dot(z: &mut [Real], r: &[Real]) -> Real {
    let m = mean(z);
    let r = &r[..z.len()];
    lane_sum(z.len(), |k| {
        z[k] -= m;
        r[k] * z[k]
    })
}

impl PressureSolver {
    /// Largest number of levels for an `nx` × `nz` grid: both sides halve (rounding up) while both
    /// have at least 3 cells.
    pub fn possible_levels(nx: usize, nz: usize) -> usize {
        let (mut a, mut b, mut l) = (nx, nz, 1);
        while a >= 3 && b >= 3 {
            a = a.div_ceil(2);
            b = b.div_ceil(2);
            l += 1;
        }
        l
    }

    /// A solver for `nx` × `nz` cells of `dx` × `dz`; `levels = None` uses as many as the grid allows.
    pub fn new(
        nx: usize,
        nz: usize,
        dx: Real,
        dz: Real,
        periodic_x: bool,
        levels: Option<usize>,
    ) -> Result<Self, PressureError> {
        if nx < 2 || nz < 2 {
            return Err(PressureError::TooSmall { nx, nz });
        }
        let possible = Self::possible_levels(nx, nz);
        let depth = levels.unwrap_or(possible);
        if depth > possible || depth == 0 {
            return Err(PressureError::TooDeep {
                requested: depth,
                possible,
                nx,
                nz,
            });
        }
        let mut lv: Vec<Level> = Vec::with_capacity(depth);
        let (mut ax, mut az) = (
            Axis::uniform(nx, dx, periodic_x),
            Axis::uniform(nz, dz, false),
        );
        for l in 0..depth {
            if l > 0 {
                let (cx, cz) = (ax.coarsen(), az.coarsen());
                let fine = lv.last_mut().expect("a finer level exists");
                fine.px = ax.prolongation_weights(&cx);
                fine.pz = az.prolongation_weights(&cz);
                fine.rx = Gather::transpose(&fine.px, cx.len());
                fine.rz = Gather::transpose(&fine.pz, cz.len());
                fine.t = vec![0.0; fine.nz * cx.len()];
                (ax, az) = (cx, cz);
            }
            lv.push(Level::new(ax.clone(), az.clone()));
        }
        let coarse = BandedCholesky::new(lv.last().expect("at least one level"));
        let n = nx * nz;
        let direct = solves_directly(nz, periodic_x).then(|| CosineSolver::new(nx, nz, dx, dz));
        Ok(Self {
            levels: lv,
            coarse,
            direct,
            area: dx * dz,
            tolerance: 1e-10,
            max_iterations: 200,
            sweeps: 1,
            r: vec![0.0; n],
            z: vec![0.0; n],
            p: vec![0.0; n],
            q: vec![0.0; n],
        })
    }

    /// The same solver without the direct solve: MGPCG on every grid (for comparing the two).
    pub fn without_direct(mut self) -> Self {
        self.direct = None;
        self
    }

    /// Whether solves start with the direct solve ([`super::direct`]) on this grid.
    pub fn is_direct(&self) -> bool {
        self.direct.is_some()
    }

    /// Number of multigrid levels.
    pub fn depth(&self) -> usize {
        self.levels.len()
    }

    /// Cells of the coarsest level (solved directly).
    pub fn coarsest_cells(&self) -> (usize, usize) {
        let l = self.levels.last().expect("at least one level");
        (l.nx, l.nz)
    }

    /// `out = A x` on the finest grid.
    pub fn apply(&self, x: &[Real], out: &mut [Real]) {
        self.levels[0].apply(x, out);
        let inv = 1.0 / self.area;
        out.iter_mut().for_each(|v| *v *= inv);
    }

    /// One symmetric V-cycle from level `l` with right-hand side in `levels[l].b`; result in `.x`.
    fn vcycle(&mut self, l: usize) {
        let last = l + 1 == self.levels.len();
        if last {
            self.coarse_solve(l);
            return;
        }
        {
            let lev = &mut self.levels[l];
            if self.sweeps == 0 {
                lev.x.fill(0.0);
            } else {
                // The cycle starts from zero: its first red pass needs no neighbours.
                lev.smooth_red_from_zero();
                lev.smooth_colour(1);
                for _ in 1..self.sweeps {
                    lev.smooth_colour(0);
                    lev.smooth_colour(1);
                }
            }
            lev.residual();
        }
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            fine[l].restrict_onto(&mut coarse[0]);
        }
        self.vcycle(l + 1);
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let f = &mut fine[l];
            let c = &coarse[0];
            f.prolong_from(c);
            for _ in 0..self.sweeps {
                f.smooth_colour(1);
                f.smooth_colour(0);
            }
        }
    }

    /// The coarsest level to round-off (null space removed): the banded factor, or plain CG when
    /// the level is too large to factorise.
    fn coarse_solve(&mut self, l: usize) {
        let lev = &mut self.levels[l];
        let mut b = std::mem::take(&mut lev.b);
        remove_mean(&mut b);
        let mut x = std::mem::take(&mut lev.x);
        match self.coarse.as_mut() {
            Some(chol) => chol.solve(&b, &mut x),
            None => conjugate_gradients(lev, &b, &mut x),
        }
        lev.b = b;
        lev.x = x;
    }

    /// Applies the preconditioner, `z = V(r)`, and returns `r · z` after removing z's mean.
    fn precondition(&mut self) -> Real {
        if self.levels.len() > 1 {
            // The finest level only reads its right-hand side: lend it r instead of copying.
            std::mem::swap(&mut self.levels[0].b, &mut self.r);
            self.vcycle(0);
            std::mem::swap(&mut self.levels[0].b, &mut self.r);
        } else {
            // A lone level is the coarsest, whose solve projects its right-hand side.
            self.levels[0].b.copy_from_slice(&self.r);
            self.vcycle(0);
        }
        // The V-cycle starts from zero on every level, so the old z can be its next start.
        std::mem::swap(&mut self.z, &mut self.levels[0].x);
        centre_and_dot(&mut self.z, &self.r)
    }

    /// Solves `A x = b` starting from the `x` given (warm start). `b` is made compatible first.
    pub fn solve(&mut self, b: &mut [Real], x: &mut [Real]) -> Result<SolveStats, PressureError> {
        remove_mean(b);
        // The finite-volume form: M x = area · b.
        let area = self.area;
        b.iter_mut().for_each(|v| *v *= area);
        let result = self.solve_scaled(b, x);
        let inv = 1.0 / area;
        b.iter_mut().for_each(|v| *v *= inv);
        result
    }

    /// Sets `r = b − M x` on the finest grid and returns `r · r`.
    fn residual_of(&mut self, b: &[Real], x: &[Real]) -> Real {
        let mut r = std::mem::take(&mut self.r);
        self.levels[0].apply(x, &mut r);
        let rr = lane_sum(r.len(), |k| {
            r[k] = b[k] - r[k];
            r[k] * r[k]
        });
        self.r = r;
        rr
    }

    fn solve_scaled(&mut self, b: &[Real], x: &mut [Real]) -> Result<SolveStats, PressureError> {
        let bnorm = dot(b, b).sqrt();
        if bnorm == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return Ok(SolveStats::default());
        }
        let initial = self.residual_of(b, x).sqrt() / bnorm;
        let mut stats = SolveStats {
            iterations: 0,
            initial_residual: initial,
            final_residual: initial,
            direct: false,
        };
        if initial <= self.tolerance {
            return Ok(stats);
        }
        if let Some(direct) = self.direct.as_mut() {
            // x += M⁻¹ r, then the residual of the result: at round-off, so CG only takes over if
            // it is not (it starts from this x).
            direct.solve(&self.r, &mut self.z);
            for (xi, zi) in x.iter_mut().zip(&self.z) {
                *xi += zi;
            }
            stats.direct = true;
            stats.final_residual = self.residual_of(b, x).sqrt() / bnorm;
            if stats.final_residual <= self.tolerance {
                remove_mean(x);
                return Ok(stats);
            }
        }
        let mut rz = self.precondition();
        self.p.copy_from_slice(&self.z);
        for it in 1..=self.max_iterations {
            let mut q = std::mem::take(&mut self.q);
            self.levels[0].apply(&self.p, &mut q);
            self.q = q;
            let pq = dot(&self.p, &self.q);
            let alpha = rz / pq;
            let res = step_and_norm(alpha, x, &mut self.r, &self.p, &self.q).sqrt() / bnorm;
            stats.iterations = it;
            stats.final_residual = res;
            if res <= self.tolerance {
                remove_mean(x);
                return Ok(stats);
            }
            let rz_new = self.precondition();
            let beta = rz_new / rz;
            rz = rz_new;
            for k in 0..x.len() {
                self.p[k] = self.z[k] + beta * self.p[k];
            }
        }
        Err(PressureError::NotConverged {
            tol: self.tolerance,
            iterations: self.max_iterations,
            residual: stats.final_residual,
        })
    }
}

/// Plain CG to round-off on one level (`b` of zero sum); the result has zero mean.
fn conjugate_gradients(lev: &Level, b: &[Real], x: &mut [Real]) {
    let n = b.len();
    x.iter_mut().for_each(|v| *v = 0.0);
    let mut r = b.to_vec();
    let mut p = r.clone();
    let mut q = vec![0.0; n];
    let bb = dot(b, b);
    let mut rr = bb;
    if bb > 0.0 {
        for _ in 0..(4 * n).max(50) {
            lev.apply(&p, &mut q);
            let pq = dot(&p, &q);
            if pq <= 0.0 {
                break;
            }
            let a = rr / pq;
            for k in 0..n {
                x[k] += a * p[k];
                r[k] -= a * q[k];
            }
            let rr_new = dot(&r, &r);
            if rr_new <= 1e-28 * bb {
                break;
            }
            let beta = rr_new / rr;
            rr = rr_new;
            for k in 0..n {
                p[k] = r[k] + beta * p[k];
            }
        }
    }
    remove_mean(x);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_manufactured_neumann_problem_to_the_tolerance() {
        let (nx, nz) = (64, 32);
        let mut s = PressureSolver::new(nx, nz, 1.0 / 64.0, 0.5 / 32.0, false, None).unwrap();
        s.tolerance = 1e-10;
        let mut exact = vec![0.0; nx * nz];
        for j in 0..nz {
            for i in 0..nx {
                exact[j * nx + i] =
                    ((i as Real + 0.5) / nx as Real * 3.0).cos() * (j as Real * 0.1).sin();
            }
        }
        remove_mean(&mut exact);
        let mut b = vec![0.0; nx * nz];
        s.apply(&exact, &mut b);
        let mut x = vec![0.0; nx * nz];
        let st = s.solve(&mut b, &mut x).unwrap();
        let err = exact
            .iter()
            .zip(&x)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, Real::max);
        assert!(err < 1e-7, "max error {err}, {st:?}");
        assert!(st.iterations < 25, "{st:?}");
    }

    #[test]
    fn banded_factor_of_an_unequal_level_agrees_with_conjugate_gradients() {
        // A level of unequal cells (two coarsenings of odd sides), walls and a periodic wrap.
        for periodic in [false, true] {
            let (mut ax, mut az) = (
                Axis::uniform(13, 0.1, periodic),
                Axis::uniform(7, 0.2, false),
            );
            for _ in 0..2 {
                (ax, az) = (ax.coarsen(), az.coarsen());
            }
            let lev = Level::new(ax, az);
            assert!(lev.uniform.is_none());
            let n = lev.nx * lev.nz;
            let mut b: Vec<Real> = (0..n).map(|k| ((k * 7919) % 13) as Real - 6.0).collect();
            remove_mean(&mut b);
            let mut direct = vec![0.0; n];
            BandedCholesky::new(&lev).unwrap().solve(&b, &mut direct);
            let mut cg = vec![0.0; n];
            conjugate_gradients(&lev, &b, &mut cg);
            let mut check = vec![0.0; n];
            lev.apply(&direct, &mut check);
            for k in 0..n {
                assert!(
                    (direct[k] - cg[k]).abs() < 1e-9,
                    "periodic {periodic} cell {k}"
                );
                assert!(
                    (check[k] - b[k]).abs() < 1e-9,
                    "periodic {periodic} cell {k}"
                );
            }
        }
    }

    #[test]
    fn restriction_is_the_transpose_of_prolongation_on_every_grid_shape() {
        // <P c, f> = <c, Pᵀ f> for every pair of levels of grids elongated, odd, tiny and
        // periodic: the identity that keeps the V-cycle symmetric, so CG applies.
        let value =
            |k: usize, seed: usize| (((k + 1) * 7919 + seed * 104_729) % 997) as Real - 498.0;
        for nx in [3, 4, 5, 7, 12, 13, 25, 40] {
            for nz in [3, 5, 6, 11, 20] {
                for periodic in [false, true] {
                    let mut s = PressureSolver::new(nx, nz, 0.01, 0.02, periodic, None).unwrap();
                    for l in 0..s.levels.len() - 1 {
                        let (fine, coarse) = s.levels.split_at_mut(l + 1);
                        let (f, c) = (&mut fine[l], &mut coarse[0]);
                        let cx: Vec<Real> = (0..c.nx * c.nz).map(|k| value(k, 1)).collect();
                        let fr: Vec<Real> = (0..f.nx * f.nz).map(|k| value(k, 2)).collect();
                        c.x.copy_from_slice(&cx);
                        f.x.iter_mut().for_each(|v| *v = 0.0);
                        f.prolong_from(c);
                        f.r.copy_from_slice(&fr);
                        f.restrict_onto(c);
                        let lhs: Real = f.x.iter().zip(&fr).map(|(a, b)| a * b).sum();
                        let rhs: Real = cx.iter().zip(&c.b).map(|(a, b)| a * b).sum();
                        assert!(
                            (lhs - rhs).abs() <= 1e-9 * lhs.abs().max(1.0),
                            "{nx} x {nz}, periodic {periodic}, level {l}: {lhs} vs {rhs}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn lane_sums_agree_with_the_plain_sum_and_are_exact_on_integers() {
        for n in [0, 1, 7, 8, 9, 63, 64, 65, 1000] {
            let v: Vec<Real> = (0..n).map(|k| ((k * 37) % 101) as Real - 50.0).collect();
            let plain: Real = v.iter().sum();
            assert_eq!(lane_sum(n, |k| v[k]), plain, "n = {n}");
            let w: Vec<Real> = (0..n).map(|k| 1.0 / (k as Real + 1.0)).collect();
            let plain: Real = w.iter().zip(&v).map(|(a, b)| a * b).sum();
            assert!((dot(&w, &v) - plain).abs() <= 1e-12 * plain.abs().max(1.0));
        }
    }

    #[test]
    fn refuses_grids_too_small_or_too_deep() {
        assert!(matches!(
            PressureSolver::new(1, 8, 1.0, 1.0, false, None),
            Err(PressureError::TooSmall { .. })
        ));
        assert!(matches!(
            PressureSolver::new(16, 16, 1.0, 1.0, false, Some(9)),
            Err(PressureError::TooDeep { .. })
        ));
    }
}
