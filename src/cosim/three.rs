//! The 3D two-way coupling in one process without the protocol (docs/model.md §2.4 and §6): spheres
//! ([`SphereWorld`]) and the 3D MAC fluid ([`FluidSide3`]) exchange, once per coupling interval Δt_c,
//! the fluid at the spheres and the momentum the spheres took from it, by the operations of the two
//! sides of the dump ([`super::side3`], whose documentation states the equations):
//! 1. samples u_f,i = (B S u)(x_i) for each velocity component on its own faces, ρ_i = (B S ρ)(x_i);
//! 2. the DEM advances Δt_c with them; J_i = Σ Δt (drag − m' a) is each sphere's fluid impulse and
//!    F̄_i = J_i/Δt_c its mean;
//! 3. the reaction −S Bᵀ F̄/(ρw ΔV) as an acceleration over the interval (momentum mode), so the
//!    water gains −Σ J_i but on the faces of a wall; or, in density mode, the mixture density of
//!    the weight the contacts did not carry;
//! 4. the fluid advances Δt_c in n = ⌈Δt_c / Δt_stable⌉ equal steps.
//!
//! The dump runs the same operations through the protocol endpoints ([`super::driver::drive`]);
//! this loop serves the checks of the exchange on its own.

use super::side3::{grain_states, samples3, FluidSide3};
use crate::dem::spheres::SphereWorld;
use crate::dem::DemError;
use crate::fluid::three::Field3;
use crate::fluid::FluidError;
use crate::math::{Real, Vector3};

/// Errors of a coupled 3D interval.
#[derive(Debug, thiserror::Error)]
pub enum Coupled3Error {
    /// The DEM.
    #[error(transparent)]
    Dem(#[from] DemError),
    /// The fluid.
    #[error(transparent)]
    Fluid(#[from] FluidError),
}

/// The values of a field's nodes without its ghosts, x fastest (the coupling's layout).
pub fn interior(f: &Field3) -> Vec<Real> {
    let n = f.n;
    let mut out = Vec::with_capacity(n[0] * n[1] * n[2]);
    for k in 0..n[2] as isize {
        for j in 0..n[1] as isize {
            for i in 0..n[0] as isize {
                out.push(f.at(i, j, k));
            }
        }
    }
    out
}

/// Writes `v` (the coupling's layout) into the nodes of `f`, ghosts untouched.
pub fn set_interior(f: &mut Field3, v: &[Real]) {
    let n = f.n;
    let mut it = v.iter();
    for k in 0..n[2] as isize {
        for j in 0..n[1] as isize {
            for i in 0..n[0] as isize {
                if let Some(&x) = it.next() {
                    f.set(i, j, k, x);
                }
            }
        }
    }
}

/// Spheres and fluid coupled in one process, interval by interval, through the two sides' own
/// operations ([`super::side3`]): the exchange of the dump without its protocol.
#[derive(Debug, Clone)]
pub struct Coupled3 {
    /// The spheres.
    pub dem: SphereWorld,
    /// The fluid and the transfer between grid and spheres.
    pub fluid: FluidSide3,
    /// Intervals done.
    pub step: u64,
}

impl Coupled3 {
    /// Couples `dem` and `fluid` (whose interval, a whole number of DEM steps, is the coupling's).
    pub fn new(dem: SphereWorld, fluid: FluidSide3) -> Self {
        Self {
            dem,
            fluid,
            step: 0,
        }
    }

    /// One coupling interval: the fluid sampled at the spheres, the spheres advanced with it,
    /// their reaction (or mixture density) given to the fluid, the fluid advanced. Returns the
    /// spheres' fluid impulses of the interval (N s), the mean force of the grain states times
    /// the interval.
    pub fn interval(&mut self) -> Result<Vec<Vector3>, Coupled3Error> {
        let dt_c = self.fluid.interval;
        let now = grain_states(&mut self.dem, self.step, dt_c);
        let samples = self.fluid.sample(&now);
        self.dem.set_fluid(Some(samples3(&samples)))?;
        let n = (dt_c / self.dem.params().dt).round().max(1.0) as u64;
        self.dem.steps(n)?;
        self.step += 1;
        let end = grain_states(&mut self.dem, self.step, dt_c);
        self.fluid.deposit(&end);
        self.fluid.advance()?;
        Ok((0..end.len())
            .map(|i| Vector3::new(end.fluid_fx[i], end.fluid_fy[i], end.fluid_fz[i]) * dt_c)
            .collect())
    }

    /// The water's momentum ρw Σ u ΔV over every face node of each component (kg m/s).
    pub fn fluid_momentum(&self) -> Vector3 {
        let f = &self.fluid.fluid;
        let cell: Real = f.grid.size.iter().product();
        let rho = f.params.density;
        let s = |c: usize| interior(&f.vel[c]).iter().sum::<Real>() * rho * cell;
        Vector3::new(s(0), s(1), s(2))
    }
}
