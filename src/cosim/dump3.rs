//! The 3D barge dump coupled in one process (docs/model.md §6): [`BargeDump3`] filled and released,
//! then its two sides ([`DemSide3`], [`FluidSide3`]) driven through the protocol endpoints, as the
//! DDS nodes drive them, until the spheres rest or `run.end_time`.
//!
//! The fluid box is the tank below the water surface: ⌊W/Δ⌉ × ⌊L_y/Δ⌉ × ⌊h/Δ⌉ cells of the
//! scenario's `fluid.cell_size` Δ (each axis stretched to fit the tank exactly), no-slip floor and
//! ends, a free-slip rigid lid at the surface, and at y = 0, L_y the tank's sides: periodic, or
//! no-slip walls. The end of the run is the 2D rule (docs/model.md §4): the share
//! `run.rest_fraction` of the spheres slower than `run.rest_speed` for `run.rest_duration`, checked
//! after every interval; the time series is sampled every `run.sample_interval`.

use super::checkpoint::{Checkpoint, CheckpointError};
use super::driver::{drive, drive_from, resumed_sides, Clock, CoupledError, Driven, FluidPart};
use super::driver::{Observer, TimeSplit};
use super::side3::{DemSide3, FluidSide3};
use crate::analysis::{CloudSample, Deposit3};
use crate::fluid::three::{Fluid3, Fluid3Parameters, Grid3, Walls3};
use crate::fluid::{FluidError, Wall};
use crate::math::Real;
use crate::scenario::barge::EndReason;
use crate::scenario::barge3::{BargeDump3, DumpError, FillReport, Progress};
use crate::scenario::{Scenario, Sides};
use crate::work::SharedWorkers;
use serde::{Deserialize, Serialize};

/// Errors of a 3D dump.
#[derive(Debug, thiserror::Error)]
pub enum Dump3Error {
    /// Set-up or fill.
    #[error(transparent)]
    Dump(#[from] DumpError),
    /// The fluid could not be built.
    #[error("the 3D fluid: {0}")]
    Fluid(#[from] FluidError),
    /// Checkpoints that cannot be resumed from.
    #[error("checkpoint: {0}")]
    Checkpoint(#[from] CheckpointError),
    /// The run stopped part-way (a side failed, or a stop was asked for); what it had computed
    /// until then is kept.
    #[error("{source}")]
    Stopped {
        /// Why.
        source: Box<CoupledError>,
        /// The outcome up to the stop.
        partial: Box<Dump3Outcome>,
    },
}

/// The result of a 3D dump.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Dump3Outcome {
    /// The fill.
    pub fill: FillReport,
    /// Spheres in the load.
    pub spheres: usize,
    /// Spheres below the water surface at the end.
    pub released: usize,
    /// Fluid cells along x, y, z.
    pub cells: [usize; 3],
    /// Simulated time after the release (s).
    pub simulated_time: Real,
    /// DEM steps after the release.
    pub steps: u64,
    /// DEM time step (s).
    pub dt: Real,
    /// Why it stopped.
    pub ended_by: EndReason,
    /// The deposit.
    pub deposit: Deposit3,
    /// The cloud's time series.
    pub series: Vec<CloudSample>,
    /// Front speed while the front is between 20 % and 80 % of the depth (m/s).
    pub front_speed: Option<Real>,
    /// The cloud's growth rate α (half-width against front depth, front between 20 % and 80 % of
    /// the depth; [`analysis::growth_rate`]).
    pub growth_rate: Option<Real>,
    /// Time from which 99 % of the spheres rest in every later sample (s).
    pub resting_99: Option<Real>,
    /// Single-grain terminal speed of the drag law (m/s).
    pub terminal_speed: Real,
    /// Digest of the spheres' final state.
    pub digest: String,
    /// Digest of the fluid's final state.
    pub fluid_digest: String,
    /// Fluid steps taken.
    #[serde(default)]
    pub fluid_steps: u64,
    /// Wall-time split (zero without a clock).
    #[serde(default)]
    pub time: TimeSplit,
}

/// The tank's fluid grid for a 3D scenario: ⌊W/Δ⌉ × ⌊L_y/Δ⌉ × ⌊h/Δ⌉ cells (at least 2 a side).
pub fn grid_for(s: &Scenario) -> Grid3 {
    let h = s.fluid.cell_size;
    let len = [s.tank.width, s.tank.length, s.water.depth];
    let cells = len.map(|l| ((l / h).round() as usize).max(2));
    Grid3 {
        cells,
        size: [0, 1, 2].map(|a| len[a] / cells[a] as Real),
        periodic_y: s.tank.sides == Sides::Periodic,
    }
}

/// The tank's fluid box for a 3D scenario.
pub fn fluid_for(s: &Scenario) -> Result<Fluid3, FluidError> {
    let grid = grid_for(s);
    let walls = Walls3 {
        ends: [Wall::NoSlip; 2],
        sides: [Wall::NoSlip; 2],
        floor_lid: [Wall::NoSlip, Wall::FreeSlip],
    };
    let params = Fluid3Parameters {
        viscosity: s.water.kinematic_viscosity,
        density: s.water.density,
        gravity: s.water.gravity,
        cfl: s.fluid.cfl,
        advection: s.fluid.advection,
        acceleration: [0.0; 3],
        advect_density: false,
    };
    Fluid3::new(grid, walls, params)
}

/// Builds the 3D dump of `s`: fills the barge (reporting to `progress`), opens it, and returns
/// the two sides ready for step 0.
pub fn start3(
    s: &Scenario,
    workers: SharedWorkers,
    progress: &mut dyn FnMut(Progress),
) -> Result<(DemSide3, FluidSide3), Dump3Error> {
    let mut fluid = FluidSide3::from_scenario(s)?;
    fluid.fluid.set_workers(workers.clone());
    let mut dump = BargeDump3::new(s)?;
    dump.world.set_workers(workers);
    let fill = dump.fill(progress)?;
    dump.release();
    Ok((DemSide3::new(dump, fill), fluid))
}

/// Runs a 3D dump to its end in one process: filled, opened, and the two sides driven through
/// the protocol endpoints as the nodes are ([`drive`]) until rest or `run.end_time`; `obs` hears
/// the fill, every interval and the messages, `clock` times the sides.
pub fn run_dump3(
    s: &Scenario,
    workers: SharedWorkers,
    obs: &mut dyn Observer<DemSide3, FluidSide3>,
    clock: &mut dyn Clock,
) -> Result<Dump3Outcome, Dump3Error> {
    let (mut dem, mut fluid) = start3(s, workers, &mut |p| obs.progress(p))?;
    let run = drive(&mut dem, &mut fluid, s, obs, clock);
    finished(&dem, &fluid, run)
}

/// Resumes a 3D dump in one process from a pair of checkpoints of one step
/// ([`crate::cosim::checkpoint`]): the outcome is the uninterrupted run's, bit for bit.
pub fn resume_dump3(
    s: &Scenario,
    dem_cp: &Checkpoint,
    fluid_cp: &Checkpoint,
    workers: SharedWorkers,
    obs: &mut dyn Observer<DemSide3, FluidSide3>,
    clock: &mut dyn Clock,
) -> Result<Dump3Outcome, Dump3Error> {
    let mut fresh = FluidSide3::from_scenario(s)?;
    fresh.fluid.set_workers(workers.clone());
    let (mut dem, mut fluid, from) =
        resumed_sides::<DemSide3, FluidSide3>(s, dem_cp, fluid_cp, fresh, workers)?;
    let run = drive_from(&mut dem, &mut fluid, s, obs, clock, from);
    finished(&dem, &fluid, run)
}

fn finished(dem: &DemSide3, fluid: &FluidSide3, run: Driven) -> Result<Dump3Outcome, Dump3Error> {
    let outcome = outcome_of(dem, fluid, run.ended, run.split);
    match run.result {
        Ok(()) => Ok(outcome),
        Err(e) => Err(Dump3Error::Stopped {
            source: Box::new(e),
            partial: Box::new(outcome),
        }),
    }
}

/// The outcome of the two sides of a 3D run.
pub fn outcome_of(
    dem: &DemSide3,
    fluid: &FluidSide3,
    ended: EndReason,
    split: TimeSplit,
) -> Dump3Outcome {
    let r = fluid.report();
    let mut o = dem.outcome(ended, fluid.fluid.grid.cells, r.fluid_digest);
    o.fluid_steps = r.fluid_steps;
    o.time = split;
    o
}
