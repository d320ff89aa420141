//! Direct pressure solve of the 3D model on a box of equal cells: orthonormal transforms along y and z,
//! then one tridiagonal system along x per pair of modes (Hockney 1965, "A fast direct solution of
//! Poisson's equation using Fourier analysis", in three dimensions; as [`crate::fluid::direct`] does
//! in 2D with one transform).
//!
//! The operator is `T = T_x ⊗ I ⊗ I + I ⊗ T_y ⊗ I + I ⊗ I ⊗ T_z` with `T` the negative second
//! difference, a wall removing the neighbour (homogeneous Neumann for the pressure): along a walled
//! axis `(T ψ)_j = (n_j ψ_j − ψ_{j−1} − ψ_{j+1})/h²`, `n_j` the number of neighbours (1 at a wall).
//! Its orthonormal eigenvectors along a walled axis of n cells are the DCT-II basis
//! `v_k(j) = c_k cos(π k (j + ½)/n)`, `c_0 = √(1/n)`, `c_k = √(2/n)`, with eigenvalues
//! `(4/h²) sin²(π k/(2n))` (Strang 1999, "The discrete cosine transform"); along a periodic axis the
//! real Fourier basis `1/√n`, `√(2/n) cos(2π k j/n)`, `√(2/n) sin(2π k j/n)` (and `(−1)^j/√n` for even
//! n), with eigenvalues `(4/h²) sin²(π k/n)`. With `ψ = Σ_{p,q} v_p(j) w_q(k) y_{pq}(i)` the equation
//! `T ψ = r` separates into `(T_x + λ_p + μ_q) y_pq = r̂_pq`: tridiagonal, symmetric positive definite
//! for (p, q) ≠ (0, 0), solved by Thomas's elimination with pivots computed once. Mode (0, 0) is the
//! pure Neumann problem along x: `y(0) = 0` is pinned and its first equation, which a compatible
//! right-hand side (zero sum) satisfies once the others are, dropped; the caller removes the mean.
//!
//! The transforms are dense products (n_y + n_z multiply–adds a cell each way): on the tank grids,
//! long in x and short across, that is cheaper than any iteration, and the residual is at round-off.
//! They run as register-blocked matrix products, each value summed in the plain loop's order.

use crate::math::Real;
use crate::work::{for_blocks, split_at_bounds, Job, Workers};

/// An orthonormal eigenbasis of the 1D negative second difference along one axis.
#[derive(Debug, Clone)]
struct Basis {
    /// `vectors[k * n + j]`: mode k at cell j.
    vectors: Vec<Real>,
    /// The transpose, `transposed[j * n + k]` (for the inverse transform).
    transposed: Vec<Real>,
    /// The mode's eigenvalue (1/m²).
    values: Vec<Real>,
    n: usize,
}

impl Basis {
    fn new(n: usize, h: Real, periodic: bool) -> Self {
        use std::f64::consts::PI;
        let mut vectors = vec![0.0; n * n];
        let mut values = vec![0.0; n];
        let nf = n as Real;
        for k in 0..n {
            if periodic {
                // Modes 0, cos 1, sin 1, cos 2, sin 2, …, and (−1)^j for even n.
                let m = k.div_ceil(2);
                let nyquist = n.is_multiple_of(2) && m == n / 2;
                for j in 0..n {
                    let a = 2.0 * PI * (m as Real) * (j as Real) / nf;
                    vectors[k * n + j] = if k == 0 {
                        (1.0 / nf).sqrt()
                    } else if nyquist {
                        if j % 2 == 0 {
                            (1.0 / nf).sqrt()
                        } else {
                            -(1.0 / nf).sqrt()
                        }
                    } else if k % 2 == 1 {
                        (2.0 / nf).sqrt() * a.cos()
                    } else {
                        (2.0 / nf).sqrt() * a.sin()
                    };
                }
                values[k] = 4.0 / (h * h) * (PI * m as Real / nf).sin().powi(2);
            } else {
                let c = if k == 0 {
                    (1.0 / nf).sqrt()
                } else {
                    (2.0 / nf).sqrt()
                };
                for j in 0..n {
                    vectors[k * n + j] = c * (PI * (k as Real) * (j as Real + 0.5) / nf).cos();
                }
                values[k] = 4.0 / (h * h) * (PI * k as Real / (2.0 * nf)).sin().powi(2);
            }
        }
        let mut transposed = vec![0.0; n * n];
        for k in 0..n {
            for j in 0..n {
                transposed[j * n + k] = vectors[k * n + j];
            }
        }
        Self {
            vectors,
            transposed,
            values,
            n,
        }
    }

    /// The forward (`inverse` false: rows are modes) or inverse (rows are cells) matrix.
    fn matrix(&self, inverse: bool) -> &[Real] {
        if inverse {
            &self.transposed
        } else {
            &self.vectors
        }
    }
}

/// The direct solver for one box of `nx × ny × nz` equal cells, walls in x and z, y walled or
/// periodic.
#[derive(Debug, Clone)]
pub struct DirectSolver3 {
    nx: usize,
    ny: usize,
    nz: usize,
    dx: Real,
    by: Basis,
    bz: Basis,
    /// Per mode pair (q * ny + p): the eliminated pivots' reciprocals along x.
    inverse_pivots: Vec<Real>,
    scratch: Vec<Real>,
}

impl DirectSolver3 {
    /// The solver for the grid (cell sizes `dx`, `dy`, `dz`).
    pub fn new(
        (nx, ny, nz): (usize, usize, usize),
        (dx, dy, dz): (Real, Real, Real),
        periodic_y: bool,
    ) -> Self {
        let by = Basis::new(ny, dy, periodic_y);
        let bz = Basis::new(nz, dz, false);
        let mut inverse_pivots = vec![0.0; ny * nz * nx];
        let off = -1.0 / (dx * dx);
        for q in 0..nz {
            for p in 0..ny {
                let shift = by.values[p] + bz.values[q];
                let piv = &mut inverse_pivots[(q * ny + p) * nx..][..nx];
                let diag = |i: usize| {
                    let neighbours = (i > 0) as usize + (i + 1 < nx) as usize;
                    neighbours as Real / (dx * dx) + shift
                };
                let singular = p == 0 && q == 0;
                // Thomas: d'_i = d_i − off²/d'_{i−1}; the singular mode starts at i = 1 (y_0 = 0).
                let first = singular as usize;
                let mut prev: Real = 0.0;
                for (i, p) in piv.iter_mut().enumerate().skip(first) {
                    let d = if i == first {
                        diag(i)
                    } else {
                        diag(i) - off * off / prev
                    };
                    *p = 1.0 / d;
                    prev = d;
                }
            }
        }
        Self {
            nx,
            ny,
            nz,
            dx,
            by,
            bz,
            inverse_pivots,
            scratch: vec![0.0; nx * ny * nz],
        }
    }

    /// Solves `T ψ = r` (cell index `(k ny + j) nx + i`) for a right-hand side of zero sum;
    /// returns ψ of zero mean in `x`. The transforms and the lines along x run as jobs on `workers`
    /// (of whole output planes or lines: the bits do not depend on the workers).
    pub fn solve(&mut self, r: &[Real], x: &mut [Real], workers: &dyn Workers) {
        let (nx, ny, nz) = (self.nx, self.ny, self.nz);
        // Forward: along z into scratch, then along y back into x.
        product(workers, &self.bz, false, r, &mut self.scratch, nx * ny, 1);
        product(workers, &self.by, false, &self.scratch, x, nx, nz);
        let off = -1.0 / (self.dx * self.dx);
        let pivots = &self.inverse_pivots;
        for_blocks(workers, x, nx, LINES_A_JOB, |first, part| {
            for (l, y) in part.chunks_exact_mut(nx).enumerate() {
                let line = first + l;
                let piv = &pivots[line * nx..(line + 1) * nx];
                eliminate(y, piv, off, (line == 0) as usize);
            }
        });
        // Inverse: along y into scratch, then along z back into x.
        product(workers, &self.by, true, x, &mut self.scratch, nx, nz);
        product(workers, &self.bz, true, &self.scratch, x, nx * ny, 1);
        let mean = x.iter().sum::<Real>() / x.len() as Real;
        for v in x.iter_mut() {
            *v -= mean;
        }
    }
}

/// Mode lines a job of the elimination takes.
const LINES_A_JOB: usize = 256;

/// Thomas's elimination of one line `(T_x + shift) y = b` in place (`b` in `y`), with the pivots'
/// reciprocals `piv`, the off-diagonal `off`, from node `first` (1 for the pinned mode (0, 0)).
#[inline]
fn eliminate(y: &mut [Real], piv: &[Real], off: Real, first: usize) {
    let nx = y.len();
    // Forward elimination, then back substitution.
    let mut prev = 0.0;
    for i in first..nx {
        let b = if i == first { y[i] } else { y[i] - off * prev };
        y[i] = b;
        prev = b * piv[i];
    }
    let mut next = 0.0;
    for i in (first..nx).rev() {
        let v = (y[i] - off * next) * piv[i];
        y[i] = v;
        next = v;
    }
    if first == 1 {
        y[0] = 0.0;
    }
}

/// In each of `batches` consecutive blocks, `out(r, t) = Σ_k m(r, k) a(k, t)` for the n × n matrix
/// `m` of `basis` (its modes as rows, or when `inverse` its transpose) and the block's n rows of `cols` values: the transform along z is one block of
/// rows of a whole plane, the one along y a block per z plane of rows of x lines. Each value is
/// summed from 0 in the order k = 0, 1, …, n − 1, as the plain loop would; the jobs are groups of
/// output rows.
fn product(
    workers: &dyn Workers,
    basis: &Basis,
    inverse: bool,
    a: &[Real],
    out: &mut [Real],
    cols: usize,
    batches: usize,
) {
    let (m, n) = (basis.matrix(inverse), basis.n);
    let rows = n * batches;
    // Jobs of whole output rows; a job's rows stay inside one block.
    let per_job = (PRODUCT_VALUES / cols.max(1)).clamp(1, n.div_ceil(2));
    let mut bounds = vec![0];
    for b in 0..batches {
        let mut r = per_job;
        while r < n {
            bounds.push(b * n + r);
            r += per_job;
        }
        bounds.push((b + 1) * n);
    }
    let cuts: Vec<usize> = bounds.iter().map(|r| r * cols).collect();
    debug_assert_eq!(*bounds.last().unwrap(), rows);
    let jobs: Vec<Job<'_>> = split_at_bounds(out, &cuts)
        .into_iter()
        .zip(bounds.windows(2))
        .map(|(part, w)| -> Job<'_> {
            let (batch, r0) = (w[0] / n, w[0] % n);
            let block = &a[batch * n * cols..(batch + 1) * n * cols];
            let rows = &m[r0 * n..(r0 + w[1] - w[0]) * n];
            Box::new(move || product_rows(rows, block, part, n, cols))
        })
        .collect();
    workers.run(jobs);
}

/// Output values a job of [`product`] takes at least (each job reads the whole block `a`), and at
/// most half the block's rows, so that two workers share even one block.
const PRODUCT_VALUES: usize = 65536;

/// `out(r, t) = Σ_k m(r, k) a(k, t)` for the rows of `m` (each `n` long) and `a`'s n rows of `cols`.
fn product_rows(m: &[Real], a: &[Real], out: &mut [Real], n: usize, cols: usize) {
    #[cfg(target_arch = "x86_64")]
    if crate::work::avx2(true) {
        // SAFETY: `work::avx2` returned true: the processor has AVX2, which the function is
        // compiled for.
        unsafe { product_rows_avx2(m, a, out, n, cols) };
        return;
    }
    product_rows_with(m, a, out, n, cols)
}

/// [`product_rows`] with AVX2 enabled.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn product_rows_avx2(m: &[Real], a: &[Real], out: &mut [Real], n: usize, cols: usize) {
    product_rows_with(m, a, out, n, cols)
}

/// Rows of the output computed together (each matrix value loaded once for them), and the columns
/// of one register block.
const ROWS: usize = 4;
const COLS: usize = 8;
/// Columns of `a` swept by one tile (kept in cache while every row block passes over it).
const TILE: usize = 256;

#[inline(always)]
fn product_rows_with(m: &[Real], a: &[Real], out: &mut [Real], n: usize, cols: usize) {
    let rows = m.len() / n;
    for t0 in (0..cols).step_by(TILE) {
        let t1 = (t0 + TILE).min(cols);
        let mut r = 0;
        while r + ROWS <= rows {
            let mr: [&[Real]; ROWS] = std::array::from_fn(|d| &m[(r + d) * n..(r + d + 1) * n]);
            let mut t = t0;
            while t + COLS <= t1 {
                let mut acc = [[0.0; COLS]; ROWS];
                for k in 0..n {
                    let s: &[Real; COLS] = a[k * cols + t..][..COLS].try_into().expect("COLS");
                    for d in 0..ROWS {
                        let c = mr[d][k];
                        for l in 0..COLS {
                            acc[d][l] += c * s[l];
                        }
                    }
                }
                for (d, acc) in acc.iter().enumerate() {
                    out[(r + d) * cols + t..][..COLS].copy_from_slice(acc);
                }
                t += COLS;
            }
            for t in t..t1 {
                for d in 0..ROWS {
                    out[(r + d) * cols + t] = dot_column(mr[d], a, cols, t);
                }
            }
            r += ROWS;
        }
        for r in r..rows {
            let mr = &m[r * n..(r + 1) * n];
            let mut t = t0;
            while t + COLS <= t1 {
                let mut acc = [0.0; COLS];
                for (k, &c) in mr.iter().enumerate() {
                    let s: &[Real; COLS] = a[k * cols + t..][..COLS].try_into().expect("COLS");
                    for l in 0..COLS {
                        acc[l] += c * s[l];
                    }
                }
                out[r * cols + t..][..COLS].copy_from_slice(&acc);
                t += COLS;
            }
            for t in t..t1 {
                out[r * cols + t] = dot_column(mr, a, cols, t);
            }
        }
    }
}

/// `Σ_k row(k) a(k, t)` from 0 in the order of k.
#[inline(always)]
fn dot_column(row: &[Real], a: &[Real], cols: usize, t: usize) -> Real {
    let mut s = 0.0;
    for (k, &c) in row.iter().enumerate() {
        s += c * a[k * cols + t];
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `T ψ` on the box, walls in x and z, y walled or periodic.
    fn apply(
        (nx, ny, nz): (usize, usize, usize),
        (dx, dy, dz): (Real, Real, Real),
        periodic: bool,
        x: &[Real],
    ) -> Vec<Real> {
        let at = |i: usize, j: usize, k: usize| x[(k * ny + j) * nx + i];
        let mut out = vec![0.0; x.len()];
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let c = at(i, j, k);
                    let mut s = 0.0;
                    if i > 0 {
                        s += (c - at(i - 1, j, k)) / (dx * dx);
                    }
                    if i + 1 < nx {
                        s += (c - at(i + 1, j, k)) / (dx * dx);
                    }
                    if periodic {
                        s += (2.0 * c - at(i, (j + ny - 1) % ny, k) - at(i, (j + 1) % ny, k))
                            / (dy * dy);
                    } else {
                        if j > 0 {
                            s += (c - at(i, j - 1, k)) / (dy * dy);
                        }
                        if j + 1 < ny {
                            s += (c - at(i, j + 1, k)) / (dy * dy);
                        }
                    }
                    if k > 0 {
                        s += (c - at(i, j, k - 1)) / (dz * dz);
                    }
                    if k + 1 < nz {
                        s += (c - at(i, j, k + 1)) / (dz * dz);
                    }
                    out[(k * ny + j) * nx + i] = s;
                }
            }
        }
        out
    }

    #[test]
    fn direct_solve_leaves_a_round_off_residual_walled_and_periodic() {
        let mut rng = crate::rng::SplitMix64::new(3);
        for (dims, periodic) in [((12, 5, 7), false), ((9, 6, 4), true), ((8, 7, 5), true)] {
            let h = (0.01, 0.013, 0.008);
            let n = dims.0 * dims.1 * dims.2;
            let mut r: Vec<Real> = (0..n).map(|_| rng.uniform() - 0.5).collect();
            let mean = r.iter().sum::<Real>() / n as Real;
            r.iter_mut().for_each(|v| *v -= mean);
            let mut x = vec![0.0; n];
            DirectSolver3::new(dims, h, periodic).solve(&r, &mut x, &crate::work::Serial);
            let back = apply(dims, h, periodic, &x);
            let res = back
                .iter()
                .zip(&r)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<Real>()
                .sqrt();
            let norm = r.iter().map(|v| v * v).sum::<Real>().sqrt();
            assert!(
                res < 1e-12 * norm,
                "{dims:?} periodic {periodic}: residual {res:.3e} of {norm:.3e}"
            );
            assert!(x.iter().sum::<Real>().abs() < 1e-12 * x.iter().map(|v| v.abs()).sum::<Real>());
        }
    }
}
