//! Direct pressure solve on a rectangle of equal cells with homogeneous Neumann walls all round:
//! a cosine transform along z, then one tridiagonal system along x per cosine mode (Hockney 1965,
//! "A fast direct solution of Poisson's equation using Fourier analysis"; the cosine basis of the
//! cell-centred Neumann problem is the DCT-II, Strang 1999, "The discrete cosine transform").
//!
//! The operator is the finite-volume `M = V (T_x ⊗ I + I ⊗ T_z)` of [`super::pressure`] on its
//! finest level (V = Δx Δz the cell area), with `T` the negative second difference and a wall
//! removing the neighbour: `(T_z ψ)_j = (n_j ψ_j − ψ_{j−1} − ψ_{j+1})/Δz²`, `n_j` the number of
//! neighbours along z (1 at a wall). Its orthonormal eigenvectors are
//!
//!   `v_k(j) = c_k cos(π k (j + ½)/n_z)`, `c_0 = √(1/n_z)`, `c_k = √(2/n_z)` (k ≥ 1),
//!
//! with eigenvalues `μ_k = (4/Δz²) sin²(π k/(2 n_z))`. With `ψ(i, j) = Σ_k v_k(j) y_k(i)` the
//! equation `M ψ = r` separates into `(T_x + μ_k) y_k = r̂_k / V`, `r̂_k(i) = Σ_j v_k(j) r(i, j)`:
//! symmetric positive definite tridiagonal systems for k ≥ 1, solved by Thomas's elimination
//! (diagonally dominant, so stable without pivoting) whose pivots depend on the grid only and are
//! computed once. Mode 0 is the pure Neumann problem along x, singular with the constants as null
//! space: `y_0(0) = 0` is pinned and its first equation, which a compatible right-hand side (zero
//! sum) satisfies once the others are, dropped. The caller removes the mean.
//!
//! Cost per solve: the two transforms, `n_z` multiply–adds a cell together since `v_k(n_z − 1 − j)
//! = (−1)^k v_k(j)` lets the even modes use the sums of mirrored rows and the odd ones their
//! differences, and `≈ 4` a cell for the eliminations. The transforms run in blocks of four modes
//! (or rows) by four or eight cells whose sums stay in registers while the input rows stream past,
//! and four eliminations run side by side (each alone is a chain of dependent operations); every
//! sum keeps its terms and their order, so the blocking does not change the bits. No iteration; the
//! residual is at round-off (≈ 1e-12 of ‖b‖ on the tank grids). Used where it is cheaper than the
//! multigrid (few cells along z: [`DIRECT_MAX_NZ`]); the operations and their order depend on the
//! grid only, so the same bits on every run.

use crate::math::Real;

/// Most cells along z for which the direct solve is used. Its transforms cost `n_z` multiply–adds a
/// cell, the MGPCG cycles it replaces a fixed count. Measured after the transforms were blocked
/// (one thread, one after the other): `bench fluid --cells N` (cavities at 1e-8, ~7 MGPCG
/// iterations) ran 1.98× MGPCG's rate at N = 320 and 1.65× at 384; `bench fluid --tank 2.0,2.5`
/// (400 × 400 and 400 × 500 cells at the dump's 1e-10, ~10 iterations) 2.46× and 2.18×. The ratio
/// falls about as 1/n_z, so the crossover lies near 600 cells at 1e-8 and 1,000 at 1e-10. 384 is the
/// largest measured on both (and leaves the cavity benchmark, at most 400 cells, a size that runs
/// MGPCG).
pub const DIRECT_MAX_NZ: usize = 384;

/// Modes (forward) or rows (inverse) a block of the transforms produces at once, and modes
/// eliminated side by side.
const BLOCK: usize = 4;
/// Cells along x a block of the transforms keeps in registers at once: with AVX2 two registers a
/// sum, else two of SSE2's (measured on 400 × 100: 8 and 4 cells were the fastest of 2–16).
const LANES_AVX2: usize = 8;
const LANES: usize = 4;

/// One block of a transform: up to [`BLOCK`] outputs, each a sum over the same input rows with
/// its own coefficients (`coef[t][m]` for input row t and output m; unused outputs have zeros).
#[derive(Debug, Clone)]
struct Block {
    /// The output rows (modes in the forward transform, rows j < n_z/2 in the inverse).
    outputs: Vec<usize>,
    coef: Vec<[Real; BLOCK]>,
}

/// The direct solver for one grid.
#[derive(Debug, Clone)]
pub struct CosineSolver {
    nx: usize,
    nz: usize,
    /// Forward transform: blocks of even modes (over the sums of mirrored rows, then the middle
    /// row of an odd n_z) and of odd modes (over their differences); coefficients `v_k(j)/V`.
    forward_even: Vec<Block>,
    forward_odd: Vec<Block>,
    /// Inverse transform: blocks of rows j < n_z/2, each over the even modes and over the odd
    /// modes, then for an odd n_z its middle row over the even modes alone; coefficients `v_k(j)`.
    inverse: Vec<(Block, Option<Block>)>,
    /// Per mode k and cell i: `1/m_i`, the reciprocal of Thomas's pivot (`nx` values a mode).
    inv_pivot: Vec<Real>,
    /// Per mode k and cell i: `c'_i = a/m_i`, the eliminated super-diagonal.
    upper: Vec<Real>,
    /// The off-diagonal of `T_x`, `a = −1/Δx²`.
    off: Real,
    /// The transformed right-hand side, then the modes' solutions (`nx` values a mode).
    hat: Vec<Real>,
    /// The sums of mirrored rows (and an odd n_z's middle row after them), then their differences.
    mirror: Vec<Real>,
}

/// Blocks of [`BLOCK`] outputs: output `outputs[m]` takes `coef(t, outputs[m])` for input row t
/// (`rows` input rows).
fn blocks(outputs: &[usize], rows: usize, coef: impl Fn(usize, usize) -> Real) -> Vec<Block> {
    outputs
        .chunks(BLOCK)
        .map(|o| Block {
            outputs: o.to_vec(),
            coef: (0..rows)
                .map(|t| {
                    let mut c = [0.0; BLOCK];
                    for (m, &k) in o.iter().enumerate() {
                        c[m] = coef(t, k);
                    }
                    c
                })
                .collect(),
        })
        .collect()
}

/// The [`BLOCK`] sums `Σ_t coef[t][m] · input_t[i0 + w]` for `W` cells from `i0`, input row t at
/// `input[(first + t·step)·nx..]`, each summed from +0 in ascending t (the order of the rows, so
/// the bits do not depend on the blocking).
#[inline(always)]
fn sums<const W: usize>(
    coef: &[[Real; BLOCK]],
    input: &[Real],
    (first, step, nx): (usize, usize, usize),
    i0: usize,
) -> [[Real; W]; BLOCK] {
    let mut acc = [[0.0; W]; BLOCK];
    for (t, c) in coef.iter().enumerate() {
        let at = (first + t * step) * nx + i0;
        let r: &[Real; W] = input[at..at + W].try_into().expect("W cells");
        for m in 0..BLOCK {
            for w in 0..W {
                acc[m][w] += c[m] * r[w];
            }
        }
    }
    acc
}

/// Thomas's elimination with the pivots computed once, for `G` modes side by side.
struct Thomas<'a> {
    inv_pivot: &'a [Real],
    upper: &'a [Real],
    off: Real,
    nx: usize,
}

impl Thomas<'_> {
    /// Solves modes `k0..k0 + G` in place in `y` (`nx` values a mode), from cell `first` on.
    #[inline(always)]
    fn solve<const G: usize>(&self, y: &mut [Real], k0: usize, first: usize) {
        let nx = self.nx;
        let (y, inv, up) = (
            &mut y[k0 * nx..(k0 + G) * nx],
            &self.inv_pivot[k0 * nx..(k0 + G) * nx],
            &self.upper[k0 * nx..(k0 + G) * nx],
        );
        let mut prev = [0.0; G];
        for i in first..nx {
            for (g, p) in prev.iter_mut().enumerate() {
                let c = g * nx + i;
                *p = (y[c] - self.off * *p) * inv[c];
                y[c] = *p;
            }
        }
        let mut next = [0.0; G];
        for i in (first..nx).rev() {
            for (g, n) in next.iter_mut().enumerate() {
                let c = g * nx + i;
                *n = y[c] - up[c] * *n;
                y[c] = *n;
            }
        }
    }
}

impl Block {
    /// The forward transform's modes of this block at `W` cells from `i0`, into `hat`.
    #[inline(always)]
    fn forward<const W: usize>(
        &self,
        input: &[Real],
        layout: (usize, usize, usize),
        hat: &mut [Real],
        i0: usize,
    ) {
        let nx = layout.2;
        let acc = sums::<W>(&self.coef, input, layout, i0);
        for (m, &k) in self.outputs.iter().enumerate() {
            hat[k * nx + i0..][..W].copy_from_slice(&acc[m]);
        }
    }

    /// The inverse transform's rows of the blocks `e` (even modes) and `o` (odd modes, the same rows;
    /// `None` for an odd n_z's middle row) at `W` cells from `i0`: `x_j = E_j + O_j` and
    /// `x_{n_z−1−j} = E_j − O_j`.
    #[inline(always)]
    fn inverse<const W: usize>(
        e: &Block,
        o: Option<&Block>,
        hat: &[Real],
        (nx, nz): (usize, usize),
        x: &mut [Real],
        i0: usize,
    ) {
        let acc_e = sums::<W>(&e.coef, hat, (0, 2, nx), i0);
        match o {
            Some(o) => {
                let acc_o = sums::<W>(&o.coef, hat, (1, 2, nx), i0);
                for (m, &j) in e.outputs.iter().enumerate() {
                    let (lo, hi) = (j * nx + i0, (nz - 1 - j) * nx + i0);
                    for w in 0..W {
                        x[lo + w] = acc_e[m][w] + acc_o[m][w];
                        x[hi + w] = acc_e[m][w] - acc_o[m][w];
                    }
                }
            }
            None => {
                for (m, &j) in e.outputs.iter().enumerate() {
                    x[j * nx + i0..][..W].copy_from_slice(&acc_e[m]);
                }
            }
        }
    }
}

impl CosineSolver {
    /// The solver for `nx` × `nz` cells of `dx` × `dz` (both at least 2 cells).
    pub fn new(nx: usize, nz: usize, dx: Real, dz: Real) -> Self {
        let pi = std::f64::consts::PI;
        let v = |k: usize, j: usize| {
            let c = if k == 0 {
                (1.0 / nz as Real).sqrt()
            } else {
                (2.0 / nz as Real).sqrt()
            };
            c * (pi * k as Real * (j as Real + 0.5) / nz as Real).cos()
        };
        let idx2 = 1.0 / (dx * dx);
        let off = -idx2;
        let mut inv_pivot = vec![0.0; nz * nx];
        let mut upper = vec![0.0; nz * nx];
        for k in 0..nz {
            let s = (pi * k as Real / (2.0 * nz as Real)).sin();
            let mu = 4.0 * s * s / (dz * dz);
            // Mode 0 starts at cell 1 (cell 0 pinned to zero, its equation dropped).
            let first = usize::from(k == 0);
            let row = k * nx;
            let mut prev_upper = 0.0;
            for i in first..nx {
                let neighbours = if i == 0 || i + 1 == nx { 1.0 } else { 2.0 };
                let diag = neighbours * idx2 + mu;
                let m = if i == first {
                    diag
                } else {
                    diag - off * prev_upper
                };
                inv_pivot[row + i] = 1.0 / m;
                upper[row + i] = off / m;
                prev_upper = upper[row + i];
            }
        }
        let inv_area = 1.0 / (dx * dz);
        let half = nz / 2;
        let odd_nz = nz % 2 == 1;
        let even: Vec<usize> = (0..nz).step_by(2).collect();
        let odd: Vec<usize> = (1..nz).step_by(2).collect();
        // The forward sums run over rows j (sums, then the middle row), the inverse ones over
        // modes of one parity in ascending order.
        let forward_even = blocks(&even, half + usize::from(odd_nz), |j, k| v(k, j) * inv_area);
        let forward_odd = blocks(&odd, half, |j, k| v(k, j) * inv_area);
        let rows: Vec<usize> = (0..half).collect();
        let inverse_odd = blocks(&rows, odd.len(), |t, j| v(2 * t + 1, j));
        let mut inverse: Vec<(Block, Option<Block>)> =
            blocks(&rows, even.len(), |t, j| v(2 * t, j))
                .into_iter()
                .zip(inverse_odd.into_iter().map(Some))
                .collect();
        if odd_nz {
            let middle = blocks(&[half], even.len(), |t, j| v(2 * t, j));
            inverse.extend(middle.into_iter().map(|b| (b, None)));
        }
        Self {
            nx,
            nz,
            forward_even,
            forward_odd,
            inverse,
            inv_pivot,
            upper,
            off,
            hat: vec![0.0; nx * nz],
            mirror: vec![0.0; (2 * half + usize::from(odd_nz)) * nx],
        }
    }

    /// `x = M⁻¹ r` up to a constant (`r` of zero sum, row-major along x; `x` is overwritten).
    ///
    /// Compiled a second time for AVX2 and chosen at run time where the processor has it: the same
    /// IEEE operations in the same order (Rust never fuses a multiply and an add on its own), so
    /// the same bits on either path.
    pub fn solve(&mut self, r: &[Real], x: &mut [Real]) {
        #[cfg(target_arch = "x86_64")]
        if crate::work::avx2(true) {
            // SAFETY: `work::avx2` returned true: the processor has AVX2, which the function is
            // compiled for.
            return unsafe { self.solve_avx2(r, x) };
        }
        self.solve_here::<LANES>(r, x)
    }

    /// [`CosineSolver::solve`] with AVX2 enabled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn solve_avx2(&mut self, r: &[Real], x: &mut [Real]) {
        self.solve_here::<LANES_AVX2>(r, x)
    }

    /// The solve, `W` cells at a time in the transforms, inlined into the build's baseline and the
    /// AVX2 variants.
    #[inline(always)]
    fn solve_here<const W: usize>(&mut self, r: &[Real], x: &mut [Real]) {
        let (nx, nz) = (self.nx, self.nz);
        let (r, x) = (&r[..nx * nz], &mut x[..nx * nz]);
        let half = nz / 2;
        let odd_nz = nz % 2 == 1;
        let sums_rows = half + usize::from(odd_nz);
        // v_k(n_z − 1 − j) = (−1)^k v_k(j): the even modes need only the sums of mirrored rows, the
        // odd ones their differences (and an odd n_z's middle row enters the even modes only).
        {
            let (sum, diff) = self.mirror.split_at_mut(sums_rows * nx);
            for j in 0..half {
                let (lo, hi) = (
                    &r[j * nx..(j + 1) * nx],
                    &r[(nz - 1 - j) * nx..(nz - j) * nx],
                );
                let (s, d) = (
                    &mut sum[j * nx..(j + 1) * nx],
                    &mut diff[j * nx..(j + 1) * nx],
                );
                for i in 0..nx {
                    s[i] = lo[i] + hi[i];
                    d[i] = lo[i] - hi[i];
                }
            }
            if odd_nz {
                sum[half * nx..(half + 1) * nx].copy_from_slice(&r[half * nx..(half + 1) * nx]);
            }
        }
        // r̂_k = Σ_j v_k(j) r_j / V, over the sums for the even modes and the differences for the
        // odd ones.
        let full = nx - nx % W;
        for (blocks, first) in [(&self.forward_even, 0), (&self.forward_odd, sums_rows)] {
            for b in blocks {
                let layout = (first, 1, nx);
                for i0 in (0..full).step_by(W) {
                    b.forward::<W>(&self.mirror, layout, &mut self.hat, i0);
                }
                for i0 in full..nx {
                    b.forward::<1>(&self.mirror, layout, &mut self.hat, i0);
                }
            }
        }
        // (T_x + μ_k) y_k = r̂_k, in place: mode 0 from cell 1, then the others [`BLOCK`] at a time
        // (independent eliminations side by side).
        let t = Thomas {
            inv_pivot: &self.inv_pivot,
            upper: &self.upper,
            off: self.off,
            nx,
        };
        t.solve::<1>(&mut self.hat, 0, 1);
        self.hat[0] = 0.0;
        let mut k = 1;
        while k + BLOCK <= nz {
            t.solve::<BLOCK>(&mut self.hat, k, 0);
            k += BLOCK;
        }
        while k < nz {
            t.solve::<1>(&mut self.hat, k, 0);
            k += 1;
        }
        // x_j = E_j + O_j and x_{n_z−1−j} = E_j − O_j, E and O the sums over the even and the odd
        // modes of v_k(j) y_k (an odd n_z's middle row is E alone).
        for (e, o) in &self.inverse {
            let o = o.as_ref();
            for i0 in (0..full).step_by(W) {
                Block::inverse::<W>(e, o, &self.hat, (nx, nz), x, i0);
            }
            for i0 in full..nx {
                Block::inverse::<1>(e, o, &self.hat, (nx, nz), x, i0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid::pressure::{remove_mean, PressureSolver};

    /// The cell-centred cosine mode (p, q), an eigenfunction of the discrete operator.
    fn mode(nx: usize, nz: usize, p: usize, q: usize) -> Vec<Real> {
        let pi = std::f64::consts::PI;
        (0..nx * nz)
            .map(|c| {
                let (i, j) = ((c % nx) as Real, (c / nx) as Real);
                (pi * p as Real * (i + 0.5) / nx as Real).cos()
                    * (pi * q as Real * (j + 0.5) / nz as Real).cos()
            })
            .collect()
    }

    fn max_abs(v: &[Real]) -> Real {
        v.iter().fold(0.0, |m, x| m.max(x.abs()))
    }

    #[test]
    fn direct_solve_inverts_the_operator_on_its_closed_form_eigenfunctions() {
        // M ψ = V (λ_p + μ_q) ψ with λ_p = (4/Δx²) sin²(π p/(2 n_x)), μ_q likewise along z.
        for (nx, nz, dx, dz) in [
            (400, 20, 0.005, 0.005),
            (37, 11, 0.01, 0.003),
            (2, 2, 1.0, 1.0),
            (3, 128, 0.02, 0.001),
        ] {
            let mut s = CosineSolver::new(nx, nz, dx, dz);
            for (p, q) in [(1, 0), (0, 1), (1, 1), (nx - 1, nz - 1), (nx / 2, nz / 3)] {
                if p == 0 && q == 0 {
                    continue;
                }
                let pi = std::f64::consts::PI;
                let sp = (pi * p as Real / (2.0 * nx as Real)).sin();
                let sq = (pi * q as Real / (2.0 * nz as Real)).sin();
                let eig = 4.0 * sp * sp / (dx * dx) + 4.0 * sq * sq / (dz * dz);
                let psi = mode(nx, nz, p, q);
                let r: Vec<Real> = psi.iter().map(|v| dx * dz * eig * v).collect();
                let mut x = vec![0.0; nx * nz];
                s.solve(&r, &mut x);
                remove_mean(&mut x);
                let err: Vec<Real> = x.iter().zip(&psi).map(|(a, b)| a - b).collect();
                assert!(
                    max_abs(&err) < 1e-11,
                    "{nx}x{nz} mode ({p}, {q}): max error {:.3e}",
                    max_abs(&err)
                );
            }
        }
    }

    #[test]
    fn direct_solve_gives_the_same_bits_on_the_baseline_and_the_avx2_paths() {
        // Where the processor has no AVX2 both calls take the baseline path.
        for (nx, nz) in [(400, 100), (401, 101), (7, 5), (2, 2)] {
            let r: Vec<Real> = (0..nx * nz)
                .map(|k| ((k * 7919) % 1000) as Real * 1e-3 - 0.4995)
                .collect();
            let mut s = CosineSolver::new(nx, nz, 0.005, 0.004);
            let (mut wide, mut base) = (vec![0.0; nx * nz], vec![0.0; nx * nz]);
            s.solve(&r, &mut wide);
            s.solve_here::<LANES>(&r, &mut base);
            let same = wide
                .iter()
                .zip(&base)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{nx}x{nz}");
        }
    }

    #[test]
    fn direct_solve_agrees_with_multigrid_and_leaves_a_round_off_residual() {
        for (nx, nz) in [(400, 20), (400, 100), (401, 101), (333, 77), (5, 128)] {
            let (dx, dz) = (0.005, 0.005);
            // A smooth right-hand side plus a point source.
            let b0: Vec<Real> = (0..nx * nz)
                .map(|k| {
                    let (i, j) = ((k % nx) as Real, (k / nx) as Real);
                    (0.03 * i).sin() * (0.2 * j).cos() + if k == nx * nz / 3 { 50.0 } else { 0.0 }
                })
                .collect();
            let mut direct = PressureSolver::new(nx, nz, dx, dz, false, None).unwrap();
            assert!(direct.is_direct(), "{nx}x{nz}");
            let mut multigrid = direct.clone().without_direct();
            direct.tolerance = 1e-10;
            multigrid.tolerance = 1e-12;
            let (mut b1, mut b2) = (b0.clone(), b0.clone());
            let (mut x1, mut x2) = (vec![0.0; nx * nz], vec![0.0; nx * nz]);
            let s1 = direct.solve(&mut b1, &mut x1).unwrap();
            let s2 = multigrid.solve(&mut b2, &mut x2).unwrap();
            // The default tolerance met by the direct solve alone, without a CG iteration.
            println!("{nx}x{nz}: direct residual {:.3e}", s1.final_residual);
            assert!(s1.direct && s1.iterations == 0, "{nx}x{nz}: {s1:?}");
            assert!(s1.final_residual <= 1e-10, "{nx}x{nz}: {s1:?}");
            assert!(!s2.direct && s2.iterations > 0, "{nx}x{nz}: {s2:?}");
            let diff: Vec<Real> = x1.iter().zip(&x2).map(|(a, b)| a - b).collect();
            assert!(
                max_abs(&diff) <= 1e-9 * max_abs(&x2),
                "{nx}x{nz}: differ by {:.3e} of {:.3e}",
                max_abs(&diff),
                max_abs(&x2)
            );
        }
        // Periodic sides and tall grids keep the multigrid.
        assert!(!PressureSolver::new(64, 32, 0.01, 0.01, true, None)
            .unwrap()
            .is_direct());
        assert!(
            !PressureSolver::new(64, DIRECT_MAX_NZ + 1, 0.01, 0.01, false, None)
                .unwrap()
                .is_direct()
        );
    }
}
