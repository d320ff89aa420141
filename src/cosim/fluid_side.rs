//! The fluid side of the coupling: the MAC solver on the tank, the grain ↔ grid transfers, and the
//! answers to the protocol's commands.
//!
//! * `momentum` coupling (the default, docs/model.md §2.1): ρ stays ρw and the faces receive the
//!   acceleration −S Bᵀ(F_i)/(ρw Δx Δz b), F_i the fluid force on grain i (drag plus added-mass
//!   reaction) averaged over the interval; the velocity is sampled through B S so that spreading and
//!   sampling are adjoint. For a grain settling at w_t the vertical reaction is its submerged weight;
//!   for a grain resting on the bed it is zero.
//! * `density` coupling (the paper's model): ρ on the cells is the mixture density of the deposited
//!   grains; the Boussinesq force ((ρ − ρw)/ρw) g drives the flow. Each grain loads the fluid with the
//!   part of its submerged weight W′ = (ρs − ρw) V g that its contacts do not carry,
//!   f_i = clip((W′ − F_contact,z)/W′, 0, 1) with F_contact,z averaged over the interval: it enters the
//!   mixture density with the excess density f_i (ρs − ρw). A grain in free fall loads it fully, a
//!   grain resting on the bed not at all.
//!   The mixture density carries only the vertical exchange; with `coupling.density_drag` (the
//!   default) the faces also receive the reaction of the *horizontal* fluid force on the grains,
//!   −S Bᵀ(F_x,i)/(ρw Δx Δz b), sampled through B S like momentum coupling. Without it nothing takes
//!   horizontal momentum out of the induced flow but molecular viscosity, and the circulation left
//!   by the falling cloud sweeps the heaps along the floor for many seconds (README, "Density
//!   coupling").
//!
//! Grains whose centre is above the water surface are left out of both.
//! The interval Δt_f is split into equal fluid steps when the CFL or viscous limit requires it.

use super::messages::{FluidSampleSet, GrainStates, CONTRACT_VERSION};
use super::protocol::FluidCommand;
use crate::coupling::deposition::GridCoupling;
use crate::fluid::grid::{Location, MacGrid};
use crate::fluid::{Boundaries, FluidError, FluidParameters, FluidWorld};
use crate::math::{vector, Real, Vector};

pub use crate::scenario::{CouplingMode, FluidModel};

/// The fluid side.
#[derive(Debug, Clone)]
pub struct FluidSide {
    /// The solver.
    pub fluid: FluidWorld,
    /// Moves grain quantities onto the grid and fluid values back to the grains.
    pub transfer: GridCoupling,
    /// How grains and fluid exchange momentum (docs/model.md §2).
    pub mode: CouplingMode,
    /// Coupling interval (s).
    pub interval: Real,
    /// Cells where φ was clipped at the last deposition.
    pub clipped: usize,
    /// Density coupling: the faces also receive the reaction of the horizontal fluid force.
    pub density_drag: bool,
    /// Fluid steps taken.
    pub fluid_steps: u64,
    /// MGPCG iterations so far.
    pub pressure_iterations: u64,
    surface: Real,
}

/// The fraction of grain `i`'s submerged weight `(ρs − ρw) V g` (with `vg` = V g) that its contacts do
/// not carry: clip((W′ − F_contact,z)/W′, 0, 1). A grain no heavier than water loads nothing.
pub fn unsupported(s: &GrainStates, i: usize, vg: Real, rho_w: Real) -> Real {
    let w = (s.density[i] - rho_w) * vg;
    if w <= 0.0 {
        return 0.0;
    }
    ((w - s.contact_fz[i]) / w).clamp(0.0, 1.0)
}

impl FluidSide {
    /// The fluid side of a scenario for a model: [`FluidModel::Still`] is the scenario's grid with
    /// the coupling switched off (no deposit, no fluid steps, samples u = w = 0, ρ = ρ_w).
    pub fn with_model(
        sc: &crate::scenario::Scenario,
        model: FluidModel,
    ) -> Result<Self, FluidError> {
        let mut f = Self::from_scenario(sc)?;
        if model == FluidModel::Still {
            f.mode = CouplingMode::None;
        }
        Ok(f)
    }

    /// The fluid side of a scenario: the tank of W × h with cells of about `fluid.cell_size`.
    pub fn from_scenario(sc: &crate::scenario::Scenario) -> Result<Self, FluidError> {
        let params = FluidParameters {
            viscosity: sc.water.kinematic_viscosity,
            density: sc.water.density,
            gravity: sc.water.gravity,
            cfl: sc.fluid.cfl,
            advection: sc.fluid.advection,
            tolerance: sc.fluid.pressure_tolerance,
            acceleration: (0.0, 0.0),
            advect_density: false,
        };
        let (width, depth, cell) = (sc.tank.width, sc.water.depth, sc.fluid.cell_size);
        let nx = ((width / cell).round() as usize).max(2);
        let nz = ((depth / cell).round() as usize).max(2);
        let grid = MacGrid {
            nx,
            nz,
            dx: width / nx as Real,
            dz: depth / nz as Real,
        };
        let fluid = FluidWorld::new(grid, params, Boundaries::tank())?;
        Ok(Self {
            transfer: GridCoupling::new(
                grid,
                sc.grains.size.representative_diameter(),
                sc.fluid.slab_thickness,
            ),
            fluid,
            mode: sc.coupling.mode,
            interval: sc.coupling.interval,
            clipped: 0,
            density_drag: sc.coupling.density_drag,
            fluid_steps: 0,
            pressure_iterations: 0,
            surface: depth,
        })
    }

    fn submerged(&self, s: &GrainStates) -> (Vec<usize>, Vec<Vector>) {
        let idx: Vec<usize> = (0..s.len()).filter(|&i| s.z[i] <= self.surface).collect();
        let pts = idx.iter().map(|&i| vector(s.x[i], s.z[i])).collect();
        (idx, pts)
    }

    /// Carries out one command of the fluid endpoint ([`super::protocol::FluidEndpoint`]) on the
    /// grain states `s` it was issued for: the one entry both the in-process driver and the fluid
    /// node use, so that they do the same work in the same order. Returns the samples to publish
    /// for [`FluidCommand::PublishSamples`], nothing otherwise.
    pub fn execute(
        &mut self,
        command: FluidCommand,
        s: &GrainStates,
    ) -> Result<Option<FluidSampleSet>, FluidError> {
        match command {
            FluidCommand::Deposit => self.deposit(s),
            FluidCommand::Advance(_) => self.advance()?,
            FluidCommand::PublishSamples(_) => return Ok(Some(self.sample(s))),
            FluidCommand::Stop => {}
        }
        Ok(None)
    }

    /// Builds solid fraction, mixture density and (momentum coupling) the spread grain forces from
    /// the grain states `s`.
    pub fn deposit(&mut self, s: &GrainStates) {
        let rw = self.fluid.params.density;
        let (idx, pts) = self.submerged(s);
        match self.mode {
            CouplingMode::None => {}
            CouplingMode::Density => {
                let g = self.fluid.params.gravity;
                let vols: Vec<Real> = idx
                    .iter()
                    .map(|&i| crate::math::sphere_volume(s.diameter[i]))
                    .collect();
                let dens: Vec<Real> = idx
                    .iter()
                    .zip(&vols)
                    .map(|(&i, &v)| rw + (s.density[i] - rw) * unsupported(s, i, v * g, rw))
                    .collect();
                let dep = self.transfer.deposit(&pts, &vols, &dens, rw);
                self.clipped = dep.clipped;
                self.fluid
                    .rho
                    .fill_with(|i, j| dep.density[j * self.fluid.grid.nx + i]);
                if self.density_drag {
                    self.spread_reaction(s, &idx, &pts, false);
                }
            }
            CouplingMode::Momentum => self.spread_reaction(s, &idx, &pts, true),
        }
    }

    /// Face accelerations from the reaction of the fluid forces on the submerged grains `idx` at
    /// `pts`: both components, or only the horizontal one (`vertical = false`).
    fn spread_reaction(&mut self, s: &GrainStates, idx: &[usize], pts: &[Vector], vertical: bool) {
        let g = self.fluid.grid;
        let scale = -1.0 / (self.fluid.params.density * g.dx * g.dz * self.transfer.slab);
        let fx: Vec<Real> = idx.iter().map(|&i| s.fluid_fx[i] * scale).collect();
        let au = self.transfer.spread(Location::UFace, pts, &fx);
        let (ni, _) = g.nodes(Location::UFace);
        self.fluid.force_u.fill_with(|i, j| au[j * ni + i]);
        if vertical {
            let fz: Vec<Real> = idx.iter().map(|&i| s.fluid_fz[i] * scale).collect();
            let aw = self.transfer.spread(Location::WFace, pts, &fz);
            let (ni, _) = g.nodes(Location::WFace);
            self.fluid.force_w.fill_with(|i, j| aw[j * ni + i]);
        }
    }

    /// Whether the horizontal velocity is sampled through B S (the adjoint of the spreading).
    fn smoothed_u(&self) -> bool {
        self.mode == CouplingMode::Momentum
            || (self.mode == CouplingMode::Density && self.density_drag)
    }

    /// Command `Advance`: one coupling interval, in equal sub-steps within the stability limit.
    pub fn advance(&mut self) -> Result<(), FluidError> {
        if self.mode == CouplingMode::None {
            return Ok(());
        }
        let n = (self.interval / self.fluid.stable_dt()).ceil().max(1.0) as u64;
        let dt = self.interval / n as Real;
        for _ in 0..n {
            let r = self.fluid.step(dt)?;
            self.fluid_steps += 1;
            self.pressure_iterations += r.pressure.iterations as u64;
        }
        Ok(())
    }

    /// The current field as a message (for recording and viewing).
    pub fn field(&mut self, step: u64, time: Real) -> super::messages::FluidField {
        self.fluid.fill_ghosts();
        let f = &self.fluid;
        let rw = f.params.density;
        super::messages::FluidField {
            version: CONTRACT_VERSION,
            step,
            time,
            nx: f.grid.nx as u32,
            nz: f.grid.nz as u32,
            dx: f.grid.dx,
            dz: f.grid.dz,
            u: f.u.interior(),
            w: f.w.interior(),
            pressure: f.psi.iter().map(|p| p * rw).collect(),
            density: f.rho.interior(),
            ..Default::default()
        }
    }

    /// Command `PublishSamples`: fluid velocity and mixture density at each grain.
    pub fn sample(&mut self, s: &GrainStates) -> FluidSampleSet {
        let rw = self.fluid.params.density;
        let n = s.len();
        let mut out = FluidSampleSet {
            version: CONTRACT_VERSION,
            step: s.step,
            time: s.time,
            first: 0,
            total: n as u32,
            u: vec![0.0; n],
            w: vec![0.0; n],
            density: vec![rw; n],
            v: vec![],
        };
        if self.mode == CouplingMode::None {
            return out;
        }
        self.fluid.fill_ghosts();
        let (idx, pts) = self.submerged(s);
        let u = self.fluid.u.interior();
        let w = self.fluid.w.interior();
        let rho = self.fluid.rho.interior();
        let plain = |loc: Location, f: &[Real]| -> Vec<Real> {
            pts.iter()
                .map(|&p| self.transfer.interpolate(loc, f, p))
                .collect()
        };
        let us = if self.smoothed_u() {
            self.transfer
                .interpolate_smoothed(Location::UFace, &u, &pts)
        } else {
            plain(Location::UFace, &u)
        };
        let ws = if self.mode == CouplingMode::Momentum {
            self.transfer
                .interpolate_smoothed(Location::WFace, &w, &pts)
        } else {
            plain(Location::WFace, &w)
        };
        for (k, &i) in idx.iter().enumerate() {
            out.u[i] = us[k];
            out.w[i] = ws[k];
            out.density[i] = self.transfer.interpolate(Location::Cell, &rho, pts[k]);
        }
        out
    }
}
