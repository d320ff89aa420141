//! A one-dimensional turbulent channel column: the flow u(z) along y of a channel periodic in x and
//! y, driven by a uniform body force f, over and through a bed of grains, at equilibrium with them
//! (docs/model.md §7, the threshold-of-motion check of `dumpsim calibrate shields`).
//!
//! The MAC solver is laminar: on its 5 mm grid it cannot carry the rough turbulent boundary layer a
//! bed of 3 mm grains sits in (d⁺ = u* d/ν ≈ 140 at the threshold). This column closes the
//! turbulence with a mixing length, as the minimal coupled fluid–DEM model of bedload of Maurin,
//! Chauchat, Chareyre & Frey (2015, Phys. Fluids 27, 113302, eqs. 9–12), here at steady state:
//!
//!   0 = d/dz[(1 − φ) ρ (ν + ν_t) du/dz] + (1 − φ) ρ f − n F_D,
//!
//! with φ(z) the grains' solid fraction, n F_D the drag of the grains on the water per unit volume,
//! ν_t = ℓ² |du/dz|, and the mixing length of Li & Sawamoto (1995, Coastal Eng. Japan 38, 157)
//!
//!   ℓ(z) = κ ∫₀ᶻ (φ_max − φ(ζ))/φ_max dζ,   κ = 0.41,
//!
//! which is κ (z − z_d) above a bed whose top lies near z_d and vanishes inside it. Boundaries: u = 0
//! on the floor, du/dz = 0 at the lid (a symmetry plane, so that the momentum balance of the clear
//! water gives the shear stress at the top of the bed, τ_b = ρ f h, h the depth above it).
//!
//! Grains: sphere i of radius r at height z_i occupies the slices of the column by the volume it has
//! in each, w_ic = V_ic / V_i (Σ_c w_ic = 1, V_ic = π[r²(b − a) − ((b − z_i)³ − (a − z_i)³)/3] on
//! [a, b]). It sees the mean of u over its volume, ū_i = Σ_c w_ic u_c; its drag K_i (ū_i − v_i)
//! (K_i = ½ C_D A ρ |u'| of the grain's law, docs/model.md §1.2) returns to the slices by the same
//! weights, so the water loses exactly the momentum the grains gain. φ_c = Σ_i V_ic / (A Δz).
//!
//! Numerics: cells of Δz over the column, u at the centres; the fluxes at the faces, the floor's
//! half a cell away. The system is symmetric positive definite (the diffusion plus Σ K_i w_i w_iᵀ),
//! banded with the grains' span in cells, solved by banded Cholesky. The non-linearity is solved by
//! Newton's method on the turbulent fluxes (∂F/∂g = (1 − φ)(ν + 2ℓ²|g|) for F = (1 − φ)(ν + ℓ²|g|) g)
//! with the grains' K_i taken from the last iterate, to a change of 1e-10 of the largest u.

use crate::math::Real;

/// Von Kármán's constant.
pub const KARMAN: Real = 0.41;

/// Errors of the column.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ColumnError {
    /// A parameter is out of range.
    #[error("channel column: {0}")]
    Invalid(String),
    /// The Picard iteration did not settle.
    #[error("channel column: the flow did not converge in {iterations} iterations (last change {change:.3e} m/s)")]
    NotConverged {
        /// Iterations run.
        iterations: usize,
        /// The last change of u (m/s).
        change: Real,
    },
}

/// One grain as the column sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnGrain {
    /// Height of the centre (m).
    pub z: Real,
    /// Radius (m).
    pub radius: Real,
    /// Velocity along the flow (m/s).
    pub velocity: Real,
    /// The square of the rest of its velocity (across the flow), for the drag's relative speed.
    pub cross_speed_sq: Real,
}

/// The column: its cells, the water and the bed's slices.
#[derive(Debug, Clone)]
pub struct Column {
    cells: usize,
    dz: Real,
    nu: Real,
    area: Real,
    phi: Vec<Real>,
    /// Each grain's first cell and its weights.
    start: Vec<usize>,
    weights: Vec<Vec<Real>>,
    /// Half bandwidth of the system.
    band: usize,
}

/// The volume of the part of a sphere of radius `r` centred at `zc` that lies in `[a, b]`.
pub fn sphere_slice_volume(zc: Real, r: Real, a: Real, b: Real) -> Real {
    let (lo, hi) = (a.max(zc - r), b.min(zc + r));
    if hi <= lo {
        return 0.0;
    }
    let cube = |z: Real| (z - zc).powi(3);
    std::f64::consts::PI * (r * r * (hi - lo) - (cube(hi) - cube(lo)) / 3.0)
}

impl Column {
    /// A column of `cells` cells from the floor to the lid at `height` (m), of water of kinematic
    /// viscosity `nu`, over a bed patch of horizontal area `area` (m²).
    pub fn new(height: Real, cells: usize, nu: Real, area: Real) -> Result<Self, ColumnError> {
        let ok = |x: Real| x.is_finite() && x > 0.0;
        if cells < 2 || !ok(height) || !ok(nu) || !ok(area) {
            return Err(ColumnError::Invalid(format!(
                "needs at least 2 cells and a positive height, viscosity and area (got {cells}, {height}, {nu}, {area})"
            )));
        }
        Ok(Self {
            cells,
            dz: height / cells as Real,
            nu,
            area,
            phi: vec![0.0; cells],
            start: vec![],
            weights: vec![],
            band: 1,
        })
    }

    /// Cell size Δz (m).
    pub fn dz(&self) -> Real {
        self.dz
    }

    /// The cells' solid fraction φ_c.
    pub fn solid_fraction(&self) -> &[Real] {
        &self.phi
    }

    /// Places the grains `(z, r)`: their slices and the solid fraction.
    pub fn set_bed(&mut self, grains: &[(Real, Real)]) {
        let n = self.cells;
        self.phi.iter_mut().for_each(|p| *p = 0.0);
        self.start.clear();
        self.weights.clear();
        self.band = 1;
        for &(z, r) in grains {
            let first = (((z - r) / self.dz).floor().max(0.0) as usize).min(n - 1);
            let last = (((z + r) / self.dz).floor().max(0.0) as usize).min(n - 1);
            let v = (4.0 / 3.0) * std::f64::consts::PI * r * r * r;
            let mut w: Vec<Real> = (first..=last)
                .map(|c| {
                    let (a, b) = (c as Real * self.dz, (c + 1) as Real * self.dz);
                    // The floor cell takes what lies below the floor, the top cell what is above
                    // the lid: every grain's weights sum to one.
                    let a = if c == 0 { Real::NEG_INFINITY } else { a };
                    let b = if c == n - 1 { Real::INFINITY } else { b };
                    sphere_slice_volume(z, r, a, b)
                })
                .collect();
            for (k, wk) in w.iter_mut().enumerate() {
                self.phi[first + k] += *wk / (self.area * self.dz);
                *wk /= v;
            }
            self.band = self.band.max(w.len().saturating_sub(1));
            self.start.push(first);
            self.weights.push(w);
        }
    }

    /// The mean of `u` over grain `i`'s volume, ū_i.
    pub fn seen_by(&self, i: usize, u: &[Real]) -> Real {
        let s = self.start[i];
        self.weights[i]
            .iter()
            .enumerate()
            .map(|(k, w)| w * u[s + k])
            .sum()
    }

    /// The mixing length at each face k = 0..=cells (z = k Δz), with the bed's packing `phi_max`.
    pub fn mixing_length(&self, phi_max: Real) -> Vec<Real> {
        let mut l = Vec::with_capacity(self.cells + 1);
        let mut acc = 0.0;
        l.push(0.0);
        for &p in &self.phi {
            acc += (1.0 - p / phi_max).max(0.0) * self.dz;
            l.push(KARMAN * acc);
        }
        l
    }

    /// The steady flow u (cell centres, m/s) under body force `f` (m/s²), starting the iteration
    /// from `u` and writing it back. `drag_factor(i, |u'|)` is grain i's K_i (kg/s) at relative
    /// speed |u'|; `grains` are the ones given to [`Column::set_bed`], in the same order, and
    /// `phi_max` the bed's packing for the mixing length. Returns the iterations used.
    pub fn solve(
        &self,
        f: Real,
        phi_max: Real,
        grains: &[ColumnGrain],
        drag_factor: impl Fn(usize, Real) -> Real,
        rho: Real,
        u: &mut Vec<Real>,
    ) -> Result<usize, ColumnError> {
        let n = self.cells;
        if grains.len() != self.weights.len() {
            return Err(ColumnError::Invalid(format!(
                "{} grains given, {} placed",
                grains.len(),
                self.weights.len()
            )));
        }
        if !(phi_max > 0.0 && phi_max.is_finite() && f.is_finite() && rho > 0.0) {
            return Err(ColumnError::Invalid(format!(
                "packing {phi_max}, force {f} and density {rho} must be finite, the first and last positive"
            )));
        }
        u.resize(n, 0.0);
        let ell = self.mixing_length(phi_max);
        let b = self.band;
        let mut m = vec![0.0; n * (b + 1)];
        let mut rhs = vec![0.0; n];
        let mut k = vec![0.0; grains.len()];
        let mut change = Real::INFINITY;
        const MAX_ITERATIONS: usize = 400;
        for it in 1..=MAX_ITERATIONS {
            // Residual R = F_c − F_{c+1} + drag_c − (1 − φ_c) f Δz and its Jacobian J (the drag
            // factors frozen): Newton's step J Δu = −R.
            m.iter_mut().for_each(|x| *x = 0.0);
            for (c, r) in rhs.iter_mut().enumerate() {
                *r = (1.0 - self.phi[c]) * f * self.dz;
            }
            // Faces: the floor's (u = 0 half a cell below the first centre), then the inner ones.
            let a0 = (1.0 - self.phi[0]) * self.nu / (0.5 * self.dz);
            m[0] += a0;
            rhs[0] -= a0 * u[0];
            for face in 1..n {
                let grad = (u[face] - u[face - 1]) / self.dz;
                let ell2 = ell[face] * ell[face];
                let open = 1.0 - 0.5 * (self.phi[face - 1] + self.phi[face]);
                let flux = open * (self.nu + ell2 * grad.abs()) * grad;
                let j = open * (self.nu + 2.0 * ell2 * grad.abs()) / self.dz;
                rhs[face - 1] += flux;
                rhs[face] -= flux;
                m[(face - 1) * (b + 1)] += j;
                m[face * (b + 1)] += j;
                m[face * (b + 1) + 1] -= j; // M[face][face − 1], stored in row `face` at offset 1
            }
            for (i, g) in grains.iter().enumerate() {
                let ubar = self.seen_by(i, u);
                let rel = ((ubar - g.velocity).powi(2) + g.cross_speed_sq).sqrt();
                k[i] = drag_factor(i, rel) / (rho * self.area);
                let (s, w) = (self.start[i], &self.weights[i]);
                for (p, wp) in w.iter().enumerate() {
                    rhs[s + p] -= k[i] * wp * (ubar - g.velocity);
                    for (q, wq) in w.iter().enumerate().take(p + 1) {
                        m[(s + p) * (b + 1) + (p - q)] += k[i] * wp * wq;
                    }
                }
            }
            cholesky_banded(&mut m, n, b)?;
            solve_banded(&m, n, b, &mut rhs);
            change = 0.0;
            let mut top: Real = 0.0;
            for (uc, du) in u.iter_mut().zip(&rhs) {
                *uc += du;
                change = change.max(du.abs());
                top = top.max(uc.abs());
            }
            if change <= 1e-10 * top.max(1e-9) {
                return Ok(it);
            }
        }
        Err(ColumnError::NotConverged {
            iterations: MAX_ITERATIONS,
            change,
        })
    }

    /// The shear stress / ρ at face `face` (0 the floor) of the flow `u`: (1 − φ)(ν + ν_t) du/dz.
    pub fn stress(&self, u: &[Real], phi_max: Real, face: usize) -> Real {
        let ell = self.mixing_length(phi_max);
        if face == 0 {
            return (1.0 - self.phi[0]) * self.nu * u[0] / (0.5 * self.dz);
        }
        if face >= self.cells {
            return 0.0;
        }
        let grad = (u[face] - u[face - 1]) / self.dz;
        let open = 1.0 - 0.5 * (self.phi[face - 1] + self.phi[face]);
        open * (self.nu + ell[face] * ell[face] * grad.abs()) * grad
    }
}

/// In place: the lower Cholesky factor of a symmetric banded matrix stored by rows, row i holding
/// M[i][i − k] at offset k = 0..=b.
fn cholesky_banded(m: &mut [Real], n: usize, b: usize) -> Result<(), ColumnError> {
    let w = b + 1;
    for i in 0..n {
        for j in i.saturating_sub(b)..=i {
            let mut s = m[i * w + (i - j)];
            for k in i.saturating_sub(b).max(j.saturating_sub(b))..j {
                s -= m[i * w + (i - k)] * m[j * w + (j - k)];
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return Err(ColumnError::Invalid(format!(
                        "the flow's system is not positive definite at cell {i}"
                    )));
                }
                m[i * w] = s.sqrt();
            } else {
                m[i * w + (i - j)] = s / m[j * w];
            }
        }
    }
    Ok(())
}

/// Solves L Lᵀ x = rhs in place with the factor of [`cholesky_banded`].
fn solve_banded(l: &[Real], n: usize, b: usize, x: &mut [Real]) {
    let w = b + 1;
    for i in 0..n {
        let mut s = x[i];
        for k in i.saturating_sub(b)..i {
            s -= l[i * w + (i - k)] * x[k];
        }
        x[i] = s / l[i * w];
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..(i + b + 1).min(n) {
            s -= l[k * w + (k - i)] * x[k];
        }
        x[i] = s / l[i * w];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clear_laminar_column_is_the_half_poiseuille_parabola() {
        // Clear water keeps ℓ = κ z, so the laminar limit is taken with ν so large that ν_t ≪ ν:
        // then u = f/ν (h z − z²/2), which the centred scheme gives to second order in Δz.
        let (h, n, nu, f) = (0.04, 80, 1.0, 0.01);
        let c = Column::new(h, n, nu, 1e-3).unwrap();
        let mut u = vec![];
        c.solve(f, 0.6, &[], |_, _| 0.0, 1000.0, &mut u).unwrap();
        let dz = h / n as Real;
        for (k, uc) in u.iter().enumerate() {
            let z = (k as Real + 0.5) * dz;
            let exact = f / nu * (h * z - 0.5 * z * z);
            // ν_t = (κz)² du/dz ≤ (0.41·0.04)²·(f h/ν) ≈ 1.1e-7 of ν: second-order in Δz otherwise.
            // The half-cell floor flux shifts the profile by f Δz²/(8ν) (second order).
            let bound = 0.2 * f * dz * dz / nu;
            assert!((uc - exact).abs() < bound, "{k}: {uc} vs {exact}");
        }
    }

    #[test]
    fn clear_turbulent_column_follows_the_mixing_length_profile() {
        // ℓ = κ z, τ/ρ = u*²(1 − z/h) ⇒ du/dz = u* √(1 − z/h)/(κ z) where ν ≪ ν_t: the difference
        // u(z₂) − u(z₁) against that integral (midpoint rule on a fine grid).
        let (h, n, nu, f) = (0.05, 400, 1e-9, 0.044);
        let c = Column::new(h, n, nu, 1e-3).unwrap();
        let mut u = vec![];
        c.solve(f, 0.6, &[], |_, _| 0.0, 1000.0, &mut u).unwrap();
        let us = (f * h).sqrt();
        let dz = h / n as Real;
        let (i1, i2) = (40, 300);
        let (z1, z2) = ((i1 as Real + 0.5) * dz, (i2 as Real + 0.5) * dz);
        let m = 100_000;
        let integral: Real = (0..m)
            .map(|k| {
                let z = z1 + (k as Real + 0.5) * (z2 - z1) / m as Real;
                us * (1.0 - z / h).sqrt() / (KARMAN * z) * (z2 - z1) / m as Real
            })
            .sum();
        let got = u[i2] - u[i1];
        assert!(
            (got - integral).abs() < 0.01 * integral,
            "{got} vs {integral}"
        );
        // The stress at every inner face is ρ f times the depth above it.
        for face in [1, 50, 200, 399] {
            let want = f * (h - face as Real * dz);
            let got = c.stress(&u, 0.6, face);
            assert!((got - want).abs() < 1e-6 * f * h, "{face}: {got} vs {want}");
        }
    }

    #[test]
    fn a_resting_bed_takes_the_drive_of_the_water_above_it_and_the_floor_the_rest() {
        // A resting bed of many small spheres in the lower part: the drag they take plus the floor's
        // stress equal the drive ∫ (1 − φ) f dz, to round-off, and the stress at the bed's top is
        // ρ f times the depth above it.
        let (h, n, nu, f, area) = (0.03, 60, 1e-6, 0.05, 4e-4);
        let mut c = Column::new(h, n, nu, area).unwrap();
        let r = 0.0015;
        let mut bed = vec![];
        for layer in 0..3 {
            for k in 0..40 {
                bed.push((r + 1.9 * r * layer as Real + 1e-5 * k as Real, r));
            }
        }
        c.set_bed(&bed);
        let grains: Vec<ColumnGrain> = bed
            .iter()
            .map(|&(z, radius)| ColumnGrain {
                z,
                radius,
                velocity: 0.0,
                cross_speed_sq: 0.0,
            })
            .collect();
        let k_of = |_: usize, _s: Real| 1e-3; // a drag factor growing with speed
        let mut u = vec![];
        c.solve(f, 0.55, &grains, k_of, 1000.0, &mut u).unwrap();
        let drive: Real = c
            .solid_fraction()
            .iter()
            .map(|p| (1.0 - p) * f * c.dz())
            .sum();
        let drag: Real = (0..bed.len())
            .map(|i| {
                let ub = c.seen_by(i, &u);
                k_of(i, ub.abs()) * ub / (1000.0 * area)
            })
            .sum();
        let floor = c.stress(&u, 0.55, 0);
        assert!(
            (drag + floor - drive).abs() < 1e-10 * drive,
            "drag {drag} + floor {floor} vs drive {drive}"
        );
        assert!(
            drag > 10.0 * floor,
            "the bed, not the floor, carries the flow"
        );
        let top_face = bed.iter().map(|b| b.0 + b.1).fold(0.0, Real::max) / c.dz();
        let face = top_face.ceil() as usize + 1;
        let want = f * (h - face as Real * c.dz());
        assert!((c.stress(&u, 0.55, face) - want).abs() < 1e-6 * f * h);
    }

    #[test]
    fn slice_volumes_of_a_sphere_sum_to_its_volume() {
        let (zc, r) = (0.0021, 0.0015);
        let dz = 0.0004;
        let total: Real = (0..20)
            .map(|c| sphere_slice_volume(zc, r, c as Real * dz, (c + 1) as Real * dz))
            .sum();
        let v = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        assert!((total - v).abs() < 1e-15, "{total} vs {v}");
        // Half a sphere below its centre.
        assert!((sphere_slice_volume(zc, r, -1.0, zc) - 0.5 * v).abs() < 1e-16);
    }
}
