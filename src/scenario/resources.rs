//! What a scenario will cost before it runs: the fluid cells, the grains, an estimate of the memory
//! they take, and the number of DEM steps the run implies, so that a run far beyond the machine is
//! refused, and one far beyond the default is announced, before any time is spent.
//!
//! The memory figures are estimates from the solvers' arrays: about 34 arrays of `f64` per fluid
//! cell (velocities, densities, forcing, the projection's scratch, the multigrid levels — 4/3 of the
//! finest —, the direct pressure solve's four where it applies, the coupling transfers and the
//! recorded field), and about 600 bytes per grain (state,
//! the integration's per-grain constants, neighbour list with contact history and the reaction
//! jobs' arrays: 452 bytes a grain measured at a million grains on two threads, plus the exchanged
//! messages; with rolling resistance each pair also keeps its rolling constants, 32 bytes, about 120
//! bytes a grain more). In 3D ([`Scenario::resources`] with `dimensions = 3`): [`FIELDS_3D`] fields
//! with their ghost layers and [`CELL_ARRAYS_3D`] arrays per cell, and [`BYTES_PER_SPHERE`]; the
//! default 3D dump (2,500 spheres, 400 × 5 × 20 cells) is estimated at 14.1 MiB and its process
//! peaked at 25.9 MiB resident, the program itself included; with twice the tank's length 23.6 and
//! 34.3 MiB (the estimate grows by 9.5 MiB, the process by 8.4).

use super::Scenario;
use crate::math::Real;

/// Bytes estimated per fluid cell.
pub const BYTES_PER_CELL: f64 = 34.0 * 8.0;
/// Bytes estimated per grain.
pub const BYTES_PER_GRAIN: f64 = 600.0;

/// 3D: fields of the fluid held with their two ghost layers on every side (u, v, w, their forcing,
/// ρ, the advection's and the viscous step's copies).
pub const FIELDS_3D: f64 = 12.0;
/// 3D: arrays of one value per cell without ghosts (ψ, the pressure solve's, the coupling's copies
/// of each field and its smoothing).
pub const CELL_ARRAYS_3D: f64 = 8.0;
/// 3D: bytes estimated per sphere (865 measured at a million spheres, `bench dem --dimensions 3`,
/// plus the coupling's samples and impulses).
pub const BYTES_PER_SPHERE: f64 = 1000.0;

/// The cost of a scenario's run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resources {
    /// Fluid cells (nx × nz).
    pub fluid_cells: f64,
    /// Grains in the load.
    pub grains: f64,
    /// Estimated memory of the fluid (bytes).
    pub fluid_bytes: f64,
    /// Estimated memory of the grains (bytes).
    pub grain_bytes: f64,
    /// DEM steps of the dump up to `run.end_time` (the fill adds its own).
    pub dem_steps: f64,
}

impl Resources {
    /// Total estimated memory (bytes).
    pub fn bytes(&self) -> f64 {
        self.fluid_bytes + self.grain_bytes
    }

    /// One line for the user.
    pub fn describe(&self) -> String {
        format!(
            "{:.0} fluid cells (about {:.0} MiB), {:.0} grains (about {:.1} MiB), up to {:.3e} DEM steps after the release",
            self.fluid_cells,
            self.fluid_bytes / MIB,
            self.grains,
            self.grain_bytes / MIB,
            self.dem_steps
        )
    }

    /// How many times the default scenario's cells or DEM steps this run takes, the larger.
    pub fn times_default(&self) -> f64 {
        let d = Scenario::default().resources();
        (self.fluid_cells / d.fluid_cells).max(self.dem_steps / d.dem_steps)
    }
}

const MIB: f64 = 1024.0 * 1024.0;

impl Scenario {
    /// The cost of this scenario's run (computed in floating point, so absurd inputs give large
    /// numbers rather than overflow).
    pub fn resources(&self) -> Resources {
        if self.dimensions == 3 {
            return self.resources_3d();
        }
        let cell = self.fluid.cell_size;
        let nx = (self.tank.width / cell).round().max(2.0);
        let nz = (self.water.depth / cell).round().max(2.0);
        let fluid_cells = nx * nz;
        let grains = self.grains.count as Real;
        let dt = self.dem_time_step();
        Resources {
            fluid_cells,
            grains,
            fluid_bytes: fluid_cells * BYTES_PER_CELL,
            grain_bytes: grains * BYTES_PER_GRAIN,
            dem_steps: (self.run.end_time / dt).ceil(),
        }
    }

    /// The cost of a 3D run: the tank's cells in x, y and z (memory with the ghost layers of
    /// [`FIELDS_3D`] fields), the spheres of the load (the 2D load per unit barge length), and
    /// the DEM steps of the coupled step.
    fn resources_3d(&self) -> Resources {
        let cell = self.fluid.cell_size;
        let n = [self.tank.width, self.tank.length, self.water.depth]
            .map(|l| (l / cell).round().max(2.0));
        let fluid_cells = n[0] * n[1] * n[2];
        let with_ghosts = (n[0] + 5.0) * (n[1] + 5.0) * (n[2] + 5.0);
        let grains = super::barge3::sphere_count(self) as Real;
        Resources {
            fluid_cells,
            grains,
            fluid_bytes: (FIELDS_3D * with_ghosts + CELL_ARRAYS_3D * fluid_cells) * 8.0,
            grain_bytes: grains * BYTES_PER_SPHERE,
            dem_steps: (self.run.end_time / super::barge3::time_step(self)).ceil(),
        }
    }
}
