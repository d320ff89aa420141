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
//! bytes a grain more).

use super::Scenario;
use crate::math::Real;

/// Bytes estimated per fluid cell.
pub const BYTES_PER_CELL: f64 = 34.0 * 8.0;
/// Bytes estimated per grain.
pub const BYTES_PER_GRAIN: f64 = 600.0;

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
}
