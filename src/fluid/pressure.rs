//! Pressure Poisson solver: multigrid-preconditioned conjugate gradients (MGPCG) on the cell-centred
//! MAC grid, for any grid size (elongated, odd, non-power-of-two).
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
//! is its exact transpose Pᵀ, and the coarse operator is M rediscretised on the coarse cells (the
//! correction `P M_c⁻¹ Pᵀ`). Smoothing is red–black Gauss–Seidel, red–black before and black–red
//! after the coarse correction, so the cycle is a symmetric operator and CG applies (Tatebe 1993,
//! "The multigrid preconditioned conjugate gradient method"). Coarsening stops when a side has fewer
//! than 3 cells (a periodic side also stops when odd); the coarsest level, a few dozen cells on the
//! default grids, is solved exactly by a banded Cholesky factorisation computed once (the operator's
//! coefficients depend on the grid only; one cell is pinned to remove the constant null space and the
//! result is projected to zero mean). Converged when ‖b − Aψ‖₂ ≤ tol ‖b‖₂.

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
                    for k in j * nx + 1..(j + 1) * nx - 1 {
                        out[k] =
                            d * x[k] - cx * (x[k - 1] + x[k + 1]) - cz * (x[k - nx] + x[k + nx]);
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

    /// One Gauss–Seidel sweep over the cells of one colour ((i + j) % 2 == colour).
    fn smooth_colour(&mut self, colour: usize) {
        let (nx, nz) = (self.nx, self.nz);
        let mut x = std::mem::take(&mut self.x);
        for j in 0..nz {
            let start = (colour + j) % 2;
            match self.uniform {
                Some((cx, cz)) if j > 0 && j + 1 < nz => {
                    let inv_d = 1.0 / (2.0 * (cx + cz));
                    let mut i = start;
                    while i < nx {
                        let k = j * nx + i;
                        if i > 0 && i + 1 < nx {
                            x[k] = (self.b[k]
                                + cx * (x[k - 1] + x[k + 1])
                                + cz * (x[k - nx] + x[k + nx]))
                                * inv_d;
                        } else {
                            let (diag, s) = self.edge_terms(&x, i, j);
                            x[k] = (self.b[k] + s) / diag;
                        }
                        i += 2;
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

/// Statistics of one solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveStats {
    /// CG iterations (one V-cycle each).
    pub iterations: usize,
    /// Relative residual at the start.
    pub initial_residual: Real,
    /// Relative residual at the end.
    pub final_residual: Real,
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

fn dot(a: &[Real], b: &[Real]) -> Real {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn remove_mean(v: &mut [Real]) {
    let m = v.iter().sum::<Real>() / v.len() as Real;
    for x in v.iter_mut() {
        *x -= m;
    }
}

/// Calls `f(fine index, coarse index, weight)` for every term of the bilinear prolongation onto
/// `fine` from the next coarser level of `cnx` columns.
#[inline(always)]
fn for_each_prolongation_weight(fine: &Level, cnx: usize, mut f: impl FnMut(usize, usize, Real)) {
    for (jf, &(za, wza, zb, wzb)) in fine.pz.iter().enumerate() {
        for (i_f, &(xa, wxa, xb, wxb)) in fine.px.iter().enumerate() {
            let kf = jf * fine.nx + i_f;
            f(kf, za * cnx + xa, wza * wxa);
            f(kf, za * cnx + xb, wza * wxb);
            f(kf, zb * cnx + xa, wzb * wxa);
            f(kf, zb * cnx + xb, wzb * wxb);
        }
    }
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
                (ax, az) = (cx, cz);
            }
            lv.push(Level::new(ax.clone(), az.clone()));
        }
        let coarse = BandedCholesky::new(lv.last().expect("at least one level"));
        let n = nx * nz;
        Ok(Self {
            levels: lv,
            coarse,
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
            lev.x.iter_mut().for_each(|v| *v = 0.0);
            for _ in 0..self.sweeps {
                lev.smooth_colour(0);
                lev.smooth_colour(1);
            }
            let mut r = std::mem::take(&mut lev.r);
            lev.apply(&lev.x, &mut r);
            for (ri, bi) in r.iter_mut().zip(&lev.b) {
                *ri = bi - *ri;
            }
            lev.r = r;
        }
        // Restrict: the transpose of the prolongation.
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let f = &fine[l];
            let c = &mut coarse[0];
            c.b.iter_mut().for_each(|v| *v = 0.0);
            for_each_prolongation_weight(f, c.nx, |kf, kc, wgt| {
                c.b[kc] += wgt * f.r[kf];
            });
        }
        self.vcycle(l + 1);
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let f = &mut fine[l];
            let c = &coarse[0];
            let mut fx = std::mem::take(&mut f.x);
            for_each_prolongation_weight(f, c.nx, |kf, kc, wgt| {
                fx[kf] += wgt * c.x[kc];
            });
            f.x = fx;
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

    /// Applies the preconditioner: `z = V(r)`, zero mean.
    fn precondition(&mut self) {
        self.levels[0].b.copy_from_slice(&self.r);
        self.vcycle(0);
        self.z.copy_from_slice(&self.levels[0].x);
        remove_mean(&mut self.z);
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

    fn solve_scaled(&mut self, b: &[Real], x: &mut [Real]) -> Result<SolveStats, PressureError> {
        let bnorm = dot(b, b).sqrt();
        if bnorm == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return Ok(SolveStats::default());
        }
        let mut r = std::mem::take(&mut self.r);
        self.levels[0].apply(x, &mut r);
        for (ri, bi) in r.iter_mut().zip(b.iter()) {
            *ri = bi - *ri;
        }
        self.r = r;
        let initial = dot(&self.r, &self.r).sqrt() / bnorm;
        let mut stats = SolveStats {
            iterations: 0,
            initial_residual: initial,
            final_residual: initial,
        };
        if initial <= self.tolerance {
            return Ok(stats);
        }
        self.precondition();
        self.p.copy_from_slice(&self.z);
        let mut rz = dot(&self.r, &self.z);
        for it in 1..=self.max_iterations {
            let mut q = std::mem::take(&mut self.q);
            self.levels[0].apply(&self.p, &mut q);
            self.q = q;
            let pq = dot(&self.p, &self.q);
            let alpha = rz / pq;
            for ((xk, rk), (pk, qk)) in x
                .iter_mut()
                .zip(self.r.iter_mut())
                .zip(self.p.iter().zip(&self.q))
            {
                *xk += alpha * pk;
                *rk -= alpha * qk;
            }
            let res = dot(&self.r, &self.r).sqrt() / bnorm;
            stats.iterations = it;
            stats.final_residual = res;
            if res <= self.tolerance {
                remove_mean(x);
                return Ok(stats);
            }
            self.precondition();
            let rz_new = dot(&self.r, &self.z);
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
