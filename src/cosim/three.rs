//! The 3D two-way coupling in one process (docs/model.md §2.4 and §6), momentum mode: spheres
//! ([`SphereWorld`]) and the 3D MAC fluid ([`Fluid3`]) exchange, once per coupling interval Δt_c,
//! the fluid at the spheres and the momentum the spheres took from it.
//!
//! One interval, in the 2D serial order (the fluid advances with the grains of the end of the
//! interval):
//! 1. samples: u_f,i = (B S u)(x_i) for each velocity component on its own faces, ρ_i = (B S ρ)(x_i)
//!    at the centres ([`GridCoupling3::interpolate_smoothed`]);
//! 2. the DEM advances Δt_c with them; J_i = Σ Δt (drag − m' a) is each sphere's fluid impulse;
//! 3. the reaction −J_i is spread with S Bᵀ, the exact transpose of step 1, onto each component's
//!    faces at the spheres' new positions and applied to the fluid over the interval as the
//!    acceleration a = −(S Bᵀ J)/(ρw ΔV Δt_c), so the water gains exactly −Σ J_i (except on the
//!    faces of a wall, which the fluid does not update: that share goes into the wall);
//! 4. the fluid advances Δt_c in n = ⌈Δt_c / Δt_stable⌉ equal steps.
//!
//! In `density` mode (the paper's) step 3 is instead: ρ on the cells is the mixture density of the
//! spheres, each entering with the share of its submerged weight W′ = (ρs − ρw) V g that its
//! contacts did not carry over the interval, clip((W′ − F̄_contact,z)/W′, 0, 1) (the 2D weight
//! accounting), so the Boussinesq term drives the flow; with `density_drag` the faces also get the
//! reaction of the horizontal fluid impulse (x and y), and the velocity is sampled through B S;
//! without it, through B. `none` leaves the water still. As in 2D, spheres whose centre is above the
//! water surface are left out of the exchange.

use crate::coupling::three::{FluidSamples3, GridCoupling3, Location3};
use crate::dem::spheres::SphereWorld;
use crate::dem::DemError;
use crate::fluid::three::{Field3, Fluid3};
use crate::fluid::FluidError;
use crate::math::{Real, Vector3};
use crate::scenario::CouplingMode;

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

const FACES: [Location3; 3] = [Location3::U, Location3::V, Location3::W];

/// Spheres and fluid coupled in one process.
#[derive(Debug, Clone)]
pub struct Coupled3 {
    /// The spheres.
    pub dem: SphereWorld,
    /// The fluid.
    pub fluid: Fluid3,
    /// The transfer between them.
    pub coupling: GridCoupling3,
    /// The coupling interval Δt_c (s), a whole number of DEM steps.
    pub interval: Real,
    /// How spheres and water exchange momentum.
    pub mode: CouplingMode,
    /// Density mode: the faces also get the reaction of the horizontal fluid impulse.
    pub density_drag: bool,
}

impl Coupled3 {
    /// The fluid at the spheres' centres now (through B S, or through B in density mode without
    /// the drag reaction).
    pub fn samples(&self) -> FluidSamples3 {
        let pos = &self.dem.grains.position;
        let smoothed = self.mode != CouplingMode::Density || self.density_drag;
        let at = |loc: Location3, f: &Field3| -> Vec<Real> {
            let v = interior(f);
            if smoothed {
                self.coupling.interpolate_smoothed(loc, &v, pos)
            } else {
                pos.iter()
                    .map(|&p| self.coupling.interpolate(loc, &v, p))
                    .collect()
            }
        };
        let comp: Vec<Vec<Real>> = FACES
            .iter()
            .enumerate()
            .map(|(c, &loc)| at(loc, &self.fluid.vel[c]))
            .collect();
        FluidSamples3 {
            velocity: (0..pos.len())
                .map(|i| Vector3::new(comp[0][i], comp[1][i], comp[2][i]))
                .collect(),
            density: at(Location3::Cell, &self.fluid.rho),
        }
    }

    /// The water surface of the DEM's medium (spheres above it take no part), +∞ when dry.
    fn surface(&self) -> Real {
        match self.dem.params().medium {
            crate::coupling::drag::Medium::Water(w) => w.surface,
            crate::coupling::drag::Medium::Dry => Real::INFINITY,
        }
    }

    /// One coupling interval; returns the spheres' fluid impulses of it (N s).
    pub fn interval(&mut self) -> Result<Vec<Vector3>, Coupled3Error> {
        self.interval_timed(&mut crate::cosim::driver::NoClock)
            .map(|(impulse, _)| impulse)
    }

    /// One coupling interval, its wall time split by `clock` into the DEM's sub-steps, the fluid's
    /// steps and the exchange (sampling, reaction, deposition).
    pub fn interval_timed(
        &mut self,
        clock: &mut dyn crate::cosim::driver::Clock,
    ) -> Result<(Vec<Vector3>, crate::cosim::driver::TimeSplit), Coupled3Error> {
        let mut split = crate::cosim::driver::TimeSplit::default();
        let t0 = clock.now();
        let samples = self.samples();
        self.dem.set_fluid(Some(samples))?;
        let t1 = clock.now();
        let n = (self.interval / self.dem.params().dt).round().max(1.0) as u64;
        self.dem.steps(n)?;
        let t2 = clock.now();
        let impulse = self.dem.take_fluid_impulse();
        let carried = self.dem.take_contact_impulse_z();
        split.dem = t2 - t1;
        if self.mode == CouplingMode::None {
            split.coupling = (t1 - t0) + (clock.now() - t2);
            return Ok((impulse, split));
        }
        self.react(&impulse, &carried);
        let t3 = clock.now();
        let steps = (self.interval / self.fluid.stable_dt()).ceil().max(1.0);
        let dt = self.interval / steps;
        for _ in 0..steps as u64 {
            self.fluid.step(dt)?;
        }
        split.fluid = clock.now() - t3;
        split.coupling = (t1 - t0) + (t3 - t2);
        Ok((impulse, split))
    }

    /// Step 3: the spheres' reaction (or, in density mode, their mixture density) onto the fluid.
    fn react(&mut self, impulse: &[Vector3], carried: &[Real]) {
        let surface = self.surface();
        let g = &self.dem.grains;
        let wet: Vec<usize> = (0..g.len())
            .filter(|&i| g.position[i].z <= surface)
            .collect();
        let pos: Vec<Vector3> = wet.iter().map(|&i| g.position[i]).collect();
        let rho_w = self.fluid.params.density;
        let cell: Real = self.fluid.grid.size.iter().product();
        let scale = -1.0 / (rho_w * cell * self.interval);
        let react = match self.mode {
            CouplingMode::Density => {
                let gravity = self.fluid.params.gravity;
                let d: Vec<Real> = wet.iter().map(|&i| 2.0 * g.radius[i]).collect();
                let dens: Vec<Real> = wet
                    .iter()
                    .map(|&i| {
                        let w = (g.density(i) - rho_w) * g.volume[i] * gravity;
                        let share = if w > 0.0 {
                            ((w - carried[i] / self.interval) / w).clamp(0.0, 1.0)
                        } else {
                            0.0
                        };
                        rho_w + (g.density(i) - rho_w) * share
                    })
                    .collect();
                let dep = self.coupling.deposit(&pos, &d, &dens, rho_w);
                set_interior(&mut self.fluid.rho, &dep.density);
                if self.density_drag {
                    [true, true, false]
                } else {
                    [false; 3]
                }
            }
            _ => [true; 3],
        };
        for (c, &loc) in FACES.iter().enumerate() {
            let a = if react[c] {
                let values: Vec<Real> = wet.iter().map(|&i| impulse[i][c] * scale).collect();
                self.coupling.spread(loc, &pos, &values)
            } else {
                vec![0.0; self.coupling.len(loc)]
            };
            set_interior(&mut self.fluid.accel[c], &a);
        }
    }

    /// The water's momentum ρw Σ u ΔV over every face node of each component (kg m/s).
    pub fn fluid_momentum(&self) -> Vector3 {
        let cell: Real = self.fluid.grid.size.iter().product();
        let rho = self.fluid.params.density;
        let s = |c: usize| interior(&self.fluid.vel[c]).iter().sum::<Real>() * rho * cell;
        Vector3::new(s(0), s(1), s(2))
    }
}
