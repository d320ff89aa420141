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
//! Cost per solve: the two transforms, dense in rows that run along x (each a contiguous
//! `row_k += v_k(j) row_j`), `n_z` multiply–adds a cell together since `v_k(n_z − 1 − j) = (−1)^k
//! v_k(j)` lets the even modes use the sums of mirrored rows and the odd ones their differences;
//! and `≈ 4` a cell for the eliminations. No iteration; the residual is at round-off (≈ 1e-12 of
//! ‖b‖ on the tank grids). Used where it is cheaper than the multigrid (few cells
//! along z: [`DIRECT_MAX_NZ`]); the operations and their order depend on the grid only, so the same
//! bits on every run.

use crate::math::Real;

/// Most cells along z for which the direct solve is used. Its transforms cost `n_z` multiply–adds a
/// cell, the MGPCG cycles it replaces a fixed count: in `bench fluid --cells N` (square cavities,
/// one thread, each pair one after the other) the direct solve ran at 1.6–1.8 times MGPCG's rate at
/// N = 128, 1.3 at 192, 1.1–1.2 at 256, 0.96–1.06 at 320 and 0.88–0.90 at 384.
pub const DIRECT_MAX_NZ: usize = 256;

/// The direct solver for one grid.
#[derive(Debug, Clone)]
pub struct CosineSolver {
    nx: usize,
    nz: usize,
    /// `basis[k * nz + j] = v_k(j)`.
    basis: Vec<Real>,
    /// Per mode k and cell i: `1/m_i`, the reciprocal of Thomas's pivot (`nx` values a mode).
    inv_pivot: Vec<Real>,
    /// Per mode k and cell i: `c'_i = a/m_i`, the eliminated super-diagonal.
    upper: Vec<Real>,
    /// The off-diagonal of `T_x`, `a = −1/Δx²`.
    off: Real,
    /// `1/V`.
    inv_area: Real,
    /// The transformed right-hand side, then the modes' solutions (`nx` values a mode).
    hat: Vec<Real>,
    /// The sums then the differences of mirrored rows (`n_z/2` rows each); in the inverse, the even
    /// then the odd modes' sums.
    mirror: Vec<Real>,
}

impl CosineSolver {
    /// The solver for `nx` × `nz` cells of `dx` × `dz` (both at least 2 cells).
    pub fn new(nx: usize, nz: usize, dx: Real, dz: Real) -> Self {
        let pi = std::f64::consts::PI;
        let mut basis = vec![0.0; nz * nz];
        for k in 0..nz {
            let c = if k == 0 {
                (1.0 / nz as Real).sqrt()
            } else {
                (2.0 / nz as Real).sqrt()
            };
            for j in 0..nz {
                basis[k * nz + j] = c * (pi * k as Real * (j as Real + 0.5) / nz as Real).cos();
            }
        }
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
        Self {
            nx,
            nz,
            basis,
            inv_pivot,
            upper,
            off,
            inv_area: 1.0 / (dx * dz),
            hat: vec![0.0; nx * nz],
            mirror: vec![0.0; 2 * (nz / 2) * nx],
        }
    }

    /// `x = M⁻¹ r` up to a constant (`r` of zero sum, row-major along x; `x` is overwritten).
    pub fn solve(&mut self, r: &[Real], x: &mut [Real]) {
        let (nx, nz) = (self.nx, self.nz);
        let (r, x) = (&r[..nx * nz], &mut x[..nx * nz]);
        let half = nz / 2;
        // v_k(n_z − 1 − j) = (−1)^k v_k(j): the even modes need only the sums of mirrored rows, the
        // odd ones their differences (and an odd n_z's middle row enters the even modes only).
        for j in 0..half {
            let (lo, hi) = (
                &r[j * nx..(j + 1) * nx],
                &r[(nz - 1 - j) * nx..(nz - j) * nx],
            );
            let (sum, diff) = self.mirror.split_at_mut(half * nx);
            let (s, d) = (
                &mut sum[j * nx..(j + 1) * nx],
                &mut diff[j * nx..(j + 1) * nx],
            );
            for i in 0..nx {
                s[i] = lo[i] + hi[i];
                d[i] = lo[i] - hi[i];
            }
        }
        // r̂_k = Σ_j v_k(j) r_j / V, row by row.
        for k in 0..nz {
            let out = &mut self.hat[k * nx..(k + 1) * nx];
            let v = &self.basis[k * nz..(k + 1) * nz];
            let rows = if k % 2 == 0 {
                &self.mirror[..half * nx]
            } else {
                &self.mirror[half * nx..]
            };
            out.fill(0.0);
            for (j, &vkj) in v[..half].iter().enumerate() {
                let s = vkj * self.inv_area;
                for (o, &rj) in out.iter_mut().zip(&rows[j * nx..(j + 1) * nx]) {
                    *o += s * rj;
                }
            }
            if nz % 2 == 1 && k % 2 == 0 {
                let s = v[half] * self.inv_area;
                for (o, &rj) in out.iter_mut().zip(&r[half * nx..(half + 1) * nx]) {
                    *o += s * rj;
                }
            }
        }
        // (T_x + μ_k) y_k = r̂_k, in place.
        for k in 0..nz {
            let first = usize::from(k == 0);
            let y = &mut self.hat[k * nx..(k + 1) * nx];
            let inv = &self.inv_pivot[k * nx..(k + 1) * nx];
            let up = &self.upper[k * nx..(k + 1) * nx];
            let mut prev = 0.0;
            for i in first..nx {
                prev = (y[i] - self.off * prev) * inv[i];
                y[i] = prev;
            }
            let mut next = 0.0;
            for i in (first..nx).rev() {
                next = y[i] - up[i] * next;
                y[i] = next;
            }
            if first == 1 {
                y[0] = 0.0;
            }
        }
        // x_j = E_j + O_j and x_{n_z−1−j} = E_j − O_j, E and O the sums over the even and the odd
        // modes of v_k(j) y_k.
        for j in 0..half {
            let (even, odd) = self.mirror.split_at_mut(half * nx);
            let (e, o) = (
                &mut even[j * nx..(j + 1) * nx],
                &mut odd[j * nx..(j + 1) * nx],
            );
            e.fill(0.0);
            o.fill(0.0);
            for k in 0..nz {
                let vkj = self.basis[k * nz + j];
                let out = if k % 2 == 0 { &mut *e } else { &mut *o };
                for (t, &yk) in out.iter_mut().zip(&self.hat[k * nx..(k + 1) * nx]) {
                    *t += vkj * yk;
                }
            }
            let (low, high) = x.split_at_mut((nz - 1 - j) * nx);
            let (lo, hi) = (&mut low[j * nx..(j + 1) * nx], &mut high[..nx]);
            for i in 0..nx {
                lo[i] = e[i] + o[i];
                hi[i] = e[i] - o[i];
            }
        }
        if nz % 2 == 1 {
            let out = &mut x[half * nx..(half + 1) * nx];
            out.fill(0.0);
            for k in (0..nz).step_by(2) {
                let vkj = self.basis[k * nz + half];
                for (t, &yk) in out.iter_mut().zip(&self.hat[k * nx..(k + 1) * nx]) {
                    *t += vkj * yk;
                }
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
