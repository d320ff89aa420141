//! The 3D barge dump coupled in one process (docs/model.md §6): [`BargeDump3`] filled and released,
//! then [`Coupled3`] interval by interval until the spheres rest or `run.end_time`.
//!
//! The fluid box is the tank below the water surface: ⌊W/Δ⌉ × ⌊L_y/Δ⌉ × ⌊h/Δ⌉ cells of the
//! scenario's `fluid.cell_size` Δ (each axis stretched to fit the tank exactly), no-slip floor and
//! ends, a free-slip rigid lid at the surface, and at y = 0, L_y the tank's sides: periodic, or
//! no-slip walls. The end of the run is the 2D rule (docs/model.md §4): the share
//! `run.rest_fraction` of the spheres slower than `run.rest_speed` for `run.rest_duration`, checked
//! after every interval; the time series is sampled every `run.sample_interval`.

use super::three::{Coupled3, Coupled3Error};
use crate::analysis::{self, CloudSample, Deposit3};
use crate::coupling::three::GridCoupling3;
use crate::fluid::three::{Fluid3, Fluid3Parameters, Grid3, Walls3};
use crate::fluid::{FluidError, Wall};
use crate::math::Real;
use crate::scenario::barge::{EndReason, RunEnd};
use crate::scenario::barge3::{self, BargeDump3, DumpError, FillReport, Progress};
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
    /// An interval failed.
    #[error("interval {interval} (t = {time:.4} s): {source}")]
    Interval {
        /// Coupling interval.
        interval: u64,
        /// Simulated time (s).
        time: Real,
        /// Cause.
        source: Coupled3Error,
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
}

/// The tank's fluid box for a 3D scenario.
pub fn fluid_for(s: &Scenario) -> Result<Fluid3, FluidError> {
    let h = s.fluid.cell_size;
    let len = [s.tank.width, s.tank.length, s.water.depth];
    let cells = len.map(|l| ((l / h).round() as usize).max(2));
    let periodic_y = s.tank.sides == Sides::Periodic;
    let grid = Grid3 {
        cells,
        size: [0, 1, 2].map(|a| len[a] / cells[a] as Real),
        periodic_y,
    };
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

/// A 3D dump under way: the coupled system and its bookkeeping.
#[derive(Debug, Clone)]
pub struct Dump3 {
    /// Spheres, fluid and their coupling.
    pub system: Coupled3,
    scenario: Scenario,
    fill: FillReport,
    series: Vec<CloudSample>,
    next_sample: Real,
    end: RunEnd,
    interval: u64,
}

impl Dump3 {
    /// Builds the dump, fills the barge (reporting to `progress`) and opens it.
    pub fn start(
        s: &Scenario,
        workers: SharedWorkers,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Self, Dump3Error> {
        let mut dump = BargeDump3::new(s)?;
        dump.world.set_workers(workers);
        let fill = dump.fill(progress)?;
        dump.release();
        let series = vec![dump.sample()];
        let fluid = fluid_for(s)?;
        let d = s.grains.size.representative_diameter();
        let system = Coupled3 {
            coupling: GridCoupling3::new(fluid.grid, d),
            dem: dump.into_world(),
            fluid,
            interval: s.coupling.interval,
            mode: s.coupling.mode,
            density_drag: s.coupling.density_drag,
        };
        Ok(Self {
            system,
            scenario: s.clone(),
            fill,
            series,
            next_sample: 0.0,
            end: RunEnd::default(),
            interval: 0,
        })
    }

    /// Simulated time after the release (s).
    pub fn time(&self) -> Real {
        self.interval as Real * self.scenario.coupling.interval
    }

    /// One coupling interval; returns why the run ends, if it does.
    pub fn advance(&mut self) -> Result<Option<EndReason>, Dump3Error> {
        self.advance_timed(&mut crate::cosim::driver::NoClock)
            .map(|(end, _)| end)
    }

    /// [`Dump3::advance`] with its wall time split by `clock` (DEM, fluid, exchange).
    pub fn advance_timed(
        &mut self,
        clock: &mut dyn crate::cosim::driver::Clock,
    ) -> Result<(Option<EndReason>, crate::cosim::driver::TimeSplit), Dump3Error> {
        let k = self.interval + 1;
        let (_, split) =
            self.system
                .interval_timed(clock)
                .map_err(|source| Dump3Error::Interval {
                    interval: k,
                    time: self.time(),
                    source,
                })?;
        self.interval = k;
        let r = &self.scenario.run;
        let t = self.time();
        if t + 1e-12 >= self.next_sample + r.sample_interval {
            self.next_sample += r.sample_interval;
            let mut c = barge3::cloud_sample(&self.system.dem, &self.scenario);
            c.time = t;
            self.series.push(c);
        }
        let g = &self.system.dem.grains;
        let slow = g
            .velocity
            .iter()
            .filter(|v| v.norm() < r.rest_speed)
            .count();
        Ok((self.end.check(r, t, slow, g.len()), split))
    }

    /// The outcome so far.
    pub fn outcome(&self, ended_by: EndReason) -> Dump3Outcome {
        let s = &self.scenario;
        let dem = &self.system.dem;
        let deposit = barge3::deposit(dem, s);
        Dump3Outcome {
            fill: self.fill.clone(),
            spheres: dem.grains.len(),
            released: deposit.profile.grains,
            cells: self.system.fluid.grid.cells,
            simulated_time: self.time(),
            steps: dem.step_count(),
            dt: dem.params().dt,
            ended_by,
            deposit,
            front_speed: analysis::front_speed(&self.series, s.water.depth, 0.2, 0.8),
            growth_rate: analysis::growth_rate(&self.series, s.water.depth, 0.2, 0.8),
            resting_99: analysis::resting_from(&self.series, dem.grains.len(), 0.99),
            series: self.series.clone(),
            terminal_speed: s.fluid_force.drag.terminal_speed(
                s.grains.size.representative_diameter(),
                s.grains.density,
                s.water.density,
                s.water.kinematic_viscosity,
                s.water.gravity,
            ),
            digest: format!("{:016x}", dem.digest()),
            fluid_digest: format!("{:016x}", self.system.fluid.digest()),
        }
    }
}

/// Runs a 3D dump to its end: filled, opened, coupled until rest or `run.end_time`; `progress`
/// hears the fill and every interval of the dump.
pub fn run_dump3(
    s: &Scenario,
    workers: SharedWorkers,
    progress: &mut dyn FnMut(Progress),
) -> Result<Dump3Outcome, Dump3Error> {
    let mut dump = Dump3::start(s, workers, progress)?;
    loop {
        if let Some(reason) = dump.advance()? {
            return Ok(dump.outcome(reason));
        }
        progress(Progress {
            phase: "dump",
            time: dump.time(),
            end: s.run.end_time,
        });
    }
}
