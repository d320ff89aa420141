//! The DEM side of the coupling and the in-process driver.
//!
//! [`DemSide`] advances the barge dump by one coupling interval Δt_f in n = ceil(Δt_f/Δt_DEM) equal
//! sub-steps holding the fluid samples fixed, accumulates the fluid impulse on each grain, samples the
//! cloud, and decides the end (every grain at rest, or `run.end_time`). [`run_coupled`] feeds the two
//! sides through the protocol endpoints of [`super::protocol`] exactly as the DDS nodes do, so the
//! in-process and the multi-process runs perform the same operations in the same order.
//!
//! Timing is measured through an injected [`Clock`] so that this module reads no clock itself.

use super::checkpoint::{Checkpoint, CheckpointError, FluidSideState, Side};
use super::fluid_side::{CouplingMode, FluidSide};
use super::messages::{Finish, FluidSampleSet, GrainStates, CONTRACT_VERSION};
use super::protocol::{
    DemCommand, DemEndpoint, FluidCommand, FluidEndpoint, Outcome, ProtocolError,
};
use crate::analysis::{self, CloudSample};
use crate::coupling::{FluidInput, FluidSamples};
use crate::fluid::FluidError;
use crate::math::{vector, Real};
use crate::scenario::barge::{
    BargeDump, DumpError, DumpOutcome, EndReason, FillReport, Progress, RunEnd,
};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};

/// Errors of a coupled run.
#[derive(Debug, thiserror::Error)]
pub enum CoupledError {
    /// Scenario, fill or DEM.
    #[error(transparent)]
    Dump(#[from] DumpError),
    /// Fluid.
    #[error("fluid: {0}")]
    Fluid(#[from] FluidError),
    /// Exchange.
    #[error("coupling: {0}")]
    Protocol(#[from] ProtocolError),
    /// A checkpoint that cannot be written or resumed from.
    #[error("checkpoint: {0}")]
    Checkpoint(#[from] CheckpointError),
    /// The observer asked the run to stop (Ctrl-C on the command line).
    #[error("stopped on request after coupling step {step}")]
    Interrupted {
        /// The last coupling step completed.
        step: u64,
    },
    /// The run stopped part-way; what it had computed until then is kept.
    #[error("{source}")]
    Stopped {
        /// Why.
        source: Box<CoupledError>,
        /// The outcome up to the stop.
        partial: Box<CoupledOutcome>,
    },
}

/// Seconds from some fixed origin; supplied by the caller.
pub trait Clock {
    /// Seconds now.
    fn now(&mut self) -> f64;
}

/// A clock that always says 0 (for runs that need no timing).
#[derive(Debug, Default)]
pub struct NoClock;

impl Clock for NoClock {
    fn now(&mut self) -> f64 {
        0.0
    }
}

/// Wall-time split of a coupled run (s).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeSplit {
    /// Advancing the grains (all DEM sub-steps).
    pub dem: f64,
    /// Advancing the fluid (pressure solve included).
    pub fluid: f64,
    /// Deposition, sampling, messages, protocol, bookkeeping.
    pub coupling: f64,
}

/// The DEM side of the lockstep as the driver and the DEM node see it, in 2D ([`DemSide`]) or 3D
/// ([`super::side3::DemSide3`]): the same commands of [`DemEndpoint`], the same messages.
pub trait DemPart {
    /// The dimensions of the run (2 or 3): what its grain states and samples carry.
    const DIMENSIONS: u8;
    /// Carries out one command of the DEM endpoint.
    fn execute(
        &mut self,
        command: DemCommand,
        endpoint: &mut DemEndpoint,
    ) -> Result<DemDone, DumpError>;
    /// Takes the fluid samples the endpoint admitted; the next `Advance` holds them fixed.
    fn receive(&mut self, samples: &FluidSampleSet) -> Result<(), DumpError>;
    /// Simulated time at coupling step `k` (s).
    fn time_of(&self, k: u64) -> Real;
    /// Grains in the load.
    fn grains(&self) -> usize;
    /// DEM sub-steps per coupling interval.
    fn substeps(&self) -> u64;
    /// The side's whole state, encoded, at the cut of a checkpoint ([`super::checkpoint`]: after
    /// the interval that ended at step k, before `CheckEnd(k)`).
    fn save(&self) -> Result<Vec<u8>, CheckpointError>;
    /// The side a [`DemPart::save`] of a run of scenario `s` encoded, its DEM jobs on `workers`.
    fn load(
        payload: &[u8],
        s: &Scenario,
        workers: crate::work::SharedWorkers,
    ) -> Result<Self, CheckpointError>
    where
        Self: Sized;
    /// The side's checkpoint of step `k` of a run of `s` ([`DemPart::save`] with its header).
    fn checkpoint(&self, k: u64, s: &Scenario) -> Result<Checkpoint, CheckpointError> {
        Ok(Checkpoint::new(Side::Dem, k, s, self.save()?))
    }
}

/// The fluid side of the lockstep as the driver and the fluid node see it, in 2D ([`FluidSide`])
/// or 3D ([`super::side3::FluidSide3`]).
pub trait FluidPart {
    /// Carries out one command of the fluid endpoint on the grain states it was issued for;
    /// returns the samples to publish for `PublishSamples`.
    fn execute(
        &mut self,
        command: FluidCommand,
        states: &GrainStates,
    ) -> Result<Option<FluidSampleSet>, FluidError>;
    /// The current field as a message (for recording and viewing).
    fn field(&mut self, step: u64, time: Real) -> super::messages::FluidField;
    /// What the fluid did: steps, solver iterations, grid, digest.
    fn report(&self) -> FluidReport;
    /// The side's state, encoded, at the cut of a checkpoint ([`super::checkpoint`]: after the
    /// samples of step k − 1, awaiting the grain states of step k).
    fn save(&self) -> Result<Vec<u8>, CheckpointError>;
    /// Puts back a [`FluidPart::save`] onto this side, built from the same scenario.
    fn restore(&mut self, payload: &[u8]) -> Result<(), CheckpointError>;
    /// The side's checkpoint of step `k` of a run of `s` ([`FluidPart::save`] with its header).
    fn checkpoint(&self, k: u64, s: &Scenario) -> Result<Checkpoint, CheckpointError> {
        Ok(Checkpoint::new(Side::Fluid, k, s, self.save()?))
    }
}

/// What a fluid side reports at the end of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FluidReport {
    /// Fluid steps taken.
    pub fluid_steps: u64,
    /// Mean pressure-solver iterations per fluid step (0 for a direct solver).
    pub mean_pressure_iterations: f64,
    /// Cells along each axis (x, z in 2D; x, y, z in 3D).
    pub cells: Vec<usize>,
    /// Cells where φ was clipped at the last deposition.
    pub clipped_cells: usize,
    /// Digest of the final fluid fields.
    pub fluid_digest: String,
}

/// The DEM side of the coupling.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct DemSide {
    /// The dump (filled and released).
    pub dump: BargeDump,
    /// How the load settled before the release.
    pub fill: FillReport,
    /// Sub-steps per interval.
    pub substeps: u64,
    /// Interval (s).
    pub interval: Real,
    samples: FluidSamples,
    end: RunEnd,
    /// Cloud time series.
    pub series: Vec<CloudSample>,
    next_sample: Real,
    step: u64,
}

impl DemSide {
    /// Takes a filled and released dump and the report of its fill; sets Δt_DEM = Δt_f / n.
    pub fn new(mut dump: BargeDump, fill: FillReport, interval: Real) -> Result<Self, DumpError> {
        let dt = dump.world.parameters().dt;
        let substeps = (interval / dt).ceil().max(1.0) as u64;
        dump.world
            .set_time_step(interval / substeps as Real)
            .map_err(|e| DumpError::Dem {
                phase: "coupling",
                source: e,
            })?;
        let n = dump.world.grains().len();
        let rw = dump.scenario().water.density;
        let series = vec![dump.sample()];
        Ok(Self {
            dump,
            fill,
            substeps,
            interval,
            samples: FluidSamples::still(n, rw),
            end: RunEnd::default(),
            series,
            next_sample: 0.0,
            step: 0,
        })
    }

    /// Simulated time at coupling step `k` (s).
    pub fn time_of(&self, k: u64) -> Real {
        k as Real * self.interval
    }

    /// The grain states of step `k` (the fluid force averaged over the interval that ended).
    pub fn states(&mut self, k: u64) -> GrainStates {
        let (imp, cimp) = self.dump.world.take_impulses();
        let g = self.dump.world.grains();
        let inv = if k == 0 { 0.0 } else { 1.0 / self.interval };
        GrainStates {
            version: CONTRACT_VERSION,
            step: k,
            time: k as Real * self.interval,
            first: 0,
            total: g.id.len() as u32,
            ids: g.id.clone(),
            x: g.position.iter().map(|p| p.x).collect(),
            z: g.position.iter().map(|p| p.y).collect(),
            vx: g.velocity.iter().map(|v| v.x).collect(),
            vz: g.velocity.iter().map(|v| v.y).collect(),
            omega: g.angular_velocity.clone(),
            diameter: g.radius.iter().map(|r| 2.0 * r).collect(),
            density: g.density.clone(),
            fluid_fx: imp.iter().map(|f| f.x * inv).collect(),
            fluid_fz: imp.iter().map(|f| f.y * inv).collect(),
            contact_fz: cimp.iter().map(|f| f * inv).collect(),
            ..GrainStates::default()
        }
    }

    /// Carries out one command of the DEM endpoint ([`DemEndpoint`]): the one entry both the
    /// in-process driver and the DEM node use, so that they do the same work in the same order.
    /// `Advance` uses the samples last handed to [`DemSide::receive`]; `CheckEnd` asks `endpoint`
    /// for the next commands.
    pub fn execute(
        &mut self,
        command: DemCommand,
        endpoint: &mut DemEndpoint,
    ) -> Result<DemDone, DumpError> {
        Ok(match command {
            DemCommand::PublishStates(k) => DemDone::Publish(Box::new(self.states(k))),
            DemCommand::Advance(_) => {
                self.advance()?;
                DemDone::Advanced
            }
            DemCommand::CheckEnd(k) => {
                let end = self.check_end();
                DemDone::after_check(end, k, self.time_of(k), endpoint)
            }
        })
    }

    /// Takes the fluid samples the endpoint admitted; the next `Advance` holds them fixed.
    pub fn receive(&mut self, s: &FluidSampleSet) {
        for i in 0..s.u.len() {
            self.samples.velocity[i] = vector(s.u[i], s.w[i]);
            self.samples.density[i] = s.density[i];
        }
    }

    /// Advances one interval with the samples last received.
    fn advance(&mut self) -> Result<(), DumpError> {
        let sample_dt = self.dump.scenario().run.sample_interval;
        // The sub-steps on the DEM's workers, handed over once per interval.
        let workers = self.dump.world.workers();
        let (dump, samples, n) = (&mut self.dump, &self.samples, self.substeps);
        let mut result = Ok(());
        workers.install(&mut || {
            for _ in 0..n {
                if let Err(e) = dump.step(FluidInput::Samples(samples)) {
                    result = Err(e);
                    return;
                }
            }
        });
        result?;
        self.step += 1;
        let t = self.time_of(self.step);
        if t + 1e-12 >= self.next_sample + sample_dt {
            self.next_sample += sample_dt;
            let mut c = self.dump.sample();
            c.time = t;
            self.series.push(c);
        }
        Ok(())
    }

    /// After an interval: has the run ended?
    fn check_end(&mut self) -> Option<EndReason> {
        let r = &self.dump.scenario().run;
        let t = self.time_of(self.step);
        let g = &self.dump.world.grains();
        self.end
            .check(r, t, g.count_slower_than(r.rest_speed), g.len())
    }

    /// The outcome so far.
    pub fn outcome(&self, ended_by: EndReason) -> DumpOutcome {
        let s = self.dump.scenario();
        let h = s.water.depth;
        let g = &self.dump.world.grains();
        let released: Vec<_> = (0..g.len())
            .filter(|&i| g.position[i].y < h)
            .map(|i| (g.position[i], g.radius[i], g.mass[i]))
            .collect();
        DumpOutcome {
            grains: g.len(),
            released: released.len(),
            simulated_time: self.time_of(self.step),
            steps: self.dump.world.step_count(),
            dt: self.dump.world.parameters().dt,
            ended_by,
            deposit: analysis::deposit(&released, g.mean_diameter()),
            front_speed: analysis::front_speed(&self.series, h, 0.2, 0.8),
            resting_99: analysis::resting_from(&self.series, g.len(), 0.99),
            series: self.series.clone(),
            terminal_speed: s.fluid_force.drag.terminal_speed(
                s.grains.size.representative_diameter(),
                s.grains.density,
                s.water.density,
                s.water.kinematic_viscosity,
                s.water.gravity,
            ),
            digest: format!("{:016x}", self.dump.world.digest()),
        }
    }
}

/// What [`DemSide::execute`] gives the caller to do.
#[derive(Debug, Clone, PartialEq)]
pub enum DemDone {
    /// `PublishStates`: publish these states.
    Publish(Box<GrainStates>),
    /// `Advance`: one interval done.
    Advanced,
    /// `CheckEnd`: the run goes on; carry out these commands next.
    Continue(Vec<DemCommand>),
    /// `CheckEnd`: the run ends for `reason`; carry out these commands, then send `finish`.
    End {
        /// The last commands (publish the final states).
        commands: Vec<DemCommand>,
        /// The final message.
        finish: Finish,
        /// Why the run ended.
        reason: EndReason,
    },
}

impl DemDone {
    /// What `CheckEnd(k)` gives once the side has decided: go on, or end for `end` with the final
    /// message of step `k` at simulated time `time` (either dimension).
    pub fn after_check(
        end: Option<EndReason>,
        k: u64,
        time: Real,
        endpoint: &mut DemEndpoint,
    ) -> DemDone {
        match end {
            None => DemDone::Continue(endpoint.continue_after(k)),
            Some(reason) => DemDone::End {
                commands: endpoint.finish(k),
                finish: Finish {
                    version: CONTRACT_VERSION,
                    step: k,
                    time,
                    reason: reason.into(),
                },
                reason,
            },
        }
    }
}

/// Result of a coupled run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CoupledOutcome {
    /// The fill.
    pub fill: FillReport,
    /// The dump.
    pub dump: DumpOutcome,
    /// Coupling mode.
    pub mode: CouplingMode,
    /// Coupling intervals.
    pub intervals: u64,
    /// DEM sub-steps per interval.
    pub substeps: u64,
    /// Fluid steps taken (one per coupling interval).
    pub fluid_steps: u64,
    /// Mean MGPCG iterations per fluid step.
    pub mean_pressure_iterations: f64,
    /// Fluid grid.
    pub fluid_cells: (usize, usize),
    /// Cells where φ was clipped at the last deposition.
    pub clipped_cells: usize,
    /// Digest of the final fluid velocity and density fields.
    pub fluid_digest: String,
    /// Wall-time split (zero with [`NoClock`]).
    pub time: TimeSplit,
}

/// Observer of a running coupled dump (progress bars, snapshots); called after every interval.
/// `D` and `F` are the sides it sees: 2D by default, [`super::side3::DemSide3`] and
/// [`super::side3::FluidSide3`] in 3D.
pub trait Observer<D = DemSide, F = FluidSide> {
    /// After the interval that ended at `step`.
    fn interval(&mut self, _step: u64, _dem: &D, _fluid: &F) {}
    /// Progress of the fill and the dump.
    fn progress(&mut self, _p: Progress) {}
    /// The grain states of a step, as the DEM sends them.
    fn states(&mut self, _m: &GrainStates) {}
    /// The samples of a step, as the fluid answers them.
    fn samples(&mut self, _m: &FluidSampleSet) {}
    /// The fluid field is handed to [`Observer::field`] every this many steps (0: never).
    fn field_every(&self) -> u64 {
        0
    }
    /// The fluid field after the step it names.
    fn field(&mut self, _m: &super::messages::FluidField) {}
    /// The final message.
    fn finished(&mut self, _m: &Finish) {}
    /// Checkpoints are handed to [`Observer::checkpoint`] every this many coupling steps (0:
    /// never).
    fn checkpoint_every(&self) -> u64 {
        0
    }
    /// The two sides' checkpoints of one step ([`super::checkpoint`]).
    fn checkpoint(&mut self, _dem: &Checkpoint, _fluid: &Checkpoint) {}
    /// Asked after every interval: true stops the run there, with what it computed so far
    /// ([`CoupledError::Stopped`] around [`CoupledError::Interrupted`]).
    fn stop_requested(&self) -> bool {
        false
    }
}

/// Observes nothing.
#[derive(Debug, Default)]
pub struct Quiet;
impl<D, F> Observer<D, F> for Quiet {}

/// Digest of the fluid state.
pub fn fluid_digest(f: &FluidSide) -> String {
    let mut h = crate::digest::Fnv64::new();
    for field in [&f.fluid.u, &f.fluid.w, &f.fluid.rho] {
        for v in field.interior() {
            h.f64(v);
        }
    }
    format!("{:016x}", h.finish())
}

/// Runs the coupled barge dump of scenario `s` in one process.
pub fn run_coupled(
    s: &Scenario,
    obs: &mut dyn Observer,
    clock: &mut dyn Clock,
) -> Result<CoupledOutcome, CoupledError> {
    run_coupled_on(s, obs, clock, crate::work::serial())
}

/// [`run_coupled`] with the DEM's jobs on `workers` (the same bits for any workers).
pub fn run_coupled_on(
    s: &Scenario,
    obs: &mut dyn Observer,
    clock: &mut dyn Clock,
    workers: crate::work::SharedWorkers,
) -> Result<CoupledOutcome, CoupledError> {
    let mut dump = BargeDump::new(s)?;
    dump.world.set_workers(workers.clone());
    let fill = dump.fill(&mut |p| obs.progress(p))?;
    dump.release();
    run_released_on(dump, fill, obs, clock, workers)
}

/// Runs a filled and released dump coupled to the fluid of its scenario.
pub fn run_released(
    dump: BargeDump,
    fill: FillReport,
    obs: &mut dyn Observer,
    clock: &mut dyn Clock,
) -> Result<CoupledOutcome, CoupledError> {
    run_released_on(dump, fill, obs, clock, crate::work::serial())
}

/// [`run_released`] with the DEM's jobs on `workers`.
pub fn run_released_on(
    mut dump: BargeDump,
    fill: FillReport,
    obs: &mut dyn Observer,
    clock: &mut dyn Clock,
    workers: crate::work::SharedWorkers,
) -> Result<CoupledOutcome, CoupledError> {
    dump.world.set_workers(workers);
    let s = &dump.scenario().clone();
    let mut dem = DemSide::new(dump, fill, s.coupling.interval)?;
    let mut fluid = FluidSide::from_scenario(s)?;
    let run = drive(&mut dem, &mut fluid, s, obs, clock);
    coupled_outcome(s, &dem, &fluid, run)
}

/// Resumes the coupled dump of scenario `s` in one process from a pair of checkpoints of the same
/// step ([`super::checkpoint`]), the DEM's jobs on `workers`: the outcome is the uninterrupted
/// run's, bit for bit. Checkpoints of another scenario, contract, physics or dimension are refused.
pub fn resume_coupled(
    s: &Scenario,
    dem_cp: &Checkpoint,
    fluid_cp: &Checkpoint,
    obs: &mut dyn Observer,
    clock: &mut dyn Clock,
    workers: crate::work::SharedWorkers,
) -> Result<CoupledOutcome, CoupledError> {
    let (mut dem, mut fluid, from) = resumed_sides::<DemSide, FluidSide>(
        s,
        dem_cp,
        fluid_cp,
        FluidSide::from_scenario(s)?,
        workers,
    )?;
    let run = drive_from(&mut dem, &mut fluid, s, obs, clock, from);
    coupled_outcome(s, &dem, &fluid, run)
}

/// The two sides restored from checkpoints of one step, each checked against `s`, the fluid onto
/// `fresh` (built from `s`); and the step to go on from.
pub fn resumed_sides<D: DemPart, F: FluidPart>(
    s: &Scenario,
    dem_cp: &Checkpoint,
    fluid_cp: &Checkpoint,
    mut fresh: F,
    workers: crate::work::SharedWorkers,
) -> Result<(D, F, u64), CheckpointError> {
    dem_cp.check(s, Side::Dem, D::DIMENSIONS)?;
    fluid_cp.check(s, Side::Fluid, D::DIMENSIONS)?;
    if dem_cp.step != fluid_cp.step {
        return Err(CheckpointError::Steps {
            dem: dem_cp.step,
            fluid: fluid_cp.step,
        });
    }
    let dem = D::load(&dem_cp.payload, s, workers)?;
    fresh.restore(&fluid_cp.payload)?;
    Ok((dem, fresh, dem_cp.step))
}

fn coupled_outcome(
    s: &Scenario,
    dem: &DemSide,
    fluid: &FluidSide,
    run: Driven,
) -> Result<CoupledOutcome, CoupledError> {
    let r = fluid.report();
    let outcome = CoupledOutcome {
        fill: dem.fill.clone(),
        dump: dem.outcome(run.ended),
        mode: s.coupling.mode,
        intervals: dem.step,
        substeps: dem.substeps,
        fluid_steps: r.fluid_steps,
        mean_pressure_iterations: r.mean_pressure_iterations,
        fluid_cells: (fluid.fluid.grid.nx, fluid.fluid.grid.nz),
        clipped_cells: r.clipped_cells,
        fluid_digest: r.fluid_digest,
        time: run.split,
    };
    match run.result {
        Ok(()) => Ok(outcome),
        Err(e) => Err(CoupledError::Stopped {
            source: Box::new(e),
            partial: Box::new(outcome),
        }),
    }
}

/// How [`drive`] ended.
#[derive(Debug)]
pub struct Driven {
    /// `Err` when a side failed or the observer stopped the run.
    pub result: Result<(), CoupledError>,
    /// Why the run ended (`Failed` when `result` is an error).
    pub ended: EndReason,
    /// Wall time by side.
    pub split: TimeSplit,
}

/// Feeds a DEM side and a fluid side through the protocol endpoints of [`super::protocol`] exactly
/// as the DDS nodes do, in 2D or 3D, until the DEM decides the end (or a side fails, or `obs`
/// asks to stop).
pub fn drive<D: DemPart, F: FluidPart>(
    dem: &mut D,
    fluid: &mut F,
    s: &Scenario,
    obs: &mut dyn Observer<D, F>,
    clock: &mut dyn Clock,
) -> Driven {
    drive_from(dem, fluid, s, obs, clock, 0)
}

/// [`drive`] from coupling step `from`: 0 for a fresh run, or the step of the checkpoints the two
/// sides were restored from (the DEM then starts with `CheckEnd(from)`, the fluid awaits the grain
/// states of step `from`).
pub fn drive_from<D: DemPart, F: FluidPart>(
    dem: &mut D,
    fluid: &mut F,
    s: &Scenario,
    obs: &mut dyn Observer<D, F>,
    clock: &mut dyn Clock,
    from: u64,
) -> Driven {
    let n = dem.grains();
    let mut de = DemEndpoint::new();
    let mut fe = FluidEndpoint::resumed(s.coupling.exchange, from);
    let mut split = TimeSplit::default();
    let mut to_fluid: Option<GrainStates> = None;
    let mut to_dem: Option<FluidSampleSet> = None;
    let mut finish: Option<Finish> = None;
    let mut ended = EndReason::EndTime;
    let mut pending: Vec<DemCommand> = if from == 0 {
        de.begin()
    } else {
        vec![DemCommand::CheckEnd(from)]
    };
    let end_time = s.run.end_time;
    let mut t0 = clock.now();
    let mut run = || -> Result<(), CoupledError> {
        loop {
            // DEM commands.
            while !pending.is_empty() {
                let cmds = std::mem::take(&mut pending);
                for c in cmds {
                    let advancing = matches!(c, DemCommand::Advance(_));
                    if let DemCommand::CheckEnd(k) = c {
                        obs.interval(k, dem, fluid);
                        obs.progress(Progress {
                            phase: "dump",
                            time: dem.time_of(k),
                            end: end_time,
                        });
                        if obs.stop_requested() {
                            return Err(CoupledError::Interrupted { step: k });
                        }
                        if super::checkpoint::due(obs.checkpoint_every(), k) {
                            obs.checkpoint(&dem.checkpoint(k, s)?, &fluid.checkpoint(k, s)?);
                        }
                    }
                    let t = clock.now();
                    if advancing {
                        split.coupling += t - t0;
                    }
                    let done = dem.execute(c, &mut de)?;
                    if advancing {
                        t0 = clock.now();
                        split.dem += t0 - t;
                    }
                    match done {
                        DemDone::Publish(st) => {
                            obs.states(&st);
                            to_fluid = Some(*st);
                        }
                        DemDone::Advanced => {}
                        DemDone::Continue(next) => pending = next,
                        DemDone::End {
                            commands,
                            finish: f,
                            reason,
                        } => {
                            ended = reason;
                            finish = Some(f);
                            pending = commands;
                        }
                    }
                }
            }
            // Fluid side.
            if let Some(states) = to_fluid.take() {
                match fe.on_states(states.step, || {
                    states.validate()?;
                    states.check_dimensions(D::DIMENSIONS)
                })? {
                    Outcome::Duplicate(_) => {}
                    Outcome::Run(cmds) => {
                        for c in cmds {
                            let advancing = matches!(c, FluidCommand::Advance(_));
                            let t = clock.now();
                            if advancing {
                                split.coupling += t - t0;
                            }
                            let published = fluid.execute(c, &states)?;
                            if advancing {
                                t0 = clock.now();
                                split.fluid += t0 - t;
                            }
                            if let Some(smp) = published {
                                obs.samples(&smp);
                                let every = obs.field_every();
                                if every > 0 && states.step % every == 0 {
                                    obs.field(&fluid.field(states.step, states.time));
                                }
                                to_dem = Some(smp);
                            }
                        }
                    }
                }
            }
            if let Some(f) = finish {
                fe.on_finish(f.version)?;
                obs.finished(&f);
                break;
            }
            let Some(samples) = to_dem.as_ref() else {
                break;
            };
            match de.on_samples(samples.step, || samples.validate(n, D::DIMENSIONS))? {
                Outcome::Duplicate(_) => to_dem = None,
                Outcome::Run(cmds) => {
                    dem.receive(samples)?;
                    to_dem = None;
                    pending = cmds;
                }
            }
        }
        Ok(())
    };
    let result = run();
    if result.is_err() {
        ended = EndReason::Failed;
    }
    split.coupling += clock.now() - t0;
    Driven {
        result,
        ended,
        split,
    }
}

impl DemPart for DemSide {
    const DIMENSIONS: u8 = 2;
    fn execute(
        &mut self,
        command: DemCommand,
        endpoint: &mut DemEndpoint,
    ) -> Result<DemDone, DumpError> {
        DemSide::execute(self, command, endpoint)
    }
    fn receive(&mut self, samples: &FluidSampleSet) -> Result<(), DumpError> {
        DemSide::receive(self, samples);
        Ok(())
    }
    fn time_of(&self, k: u64) -> Real {
        DemSide::time_of(self, k)
    }
    fn grains(&self) -> usize {
        self.dump.world.grains().len()
    }
    fn substeps(&self) -> u64 {
        self.substeps
    }
    fn save(&self) -> Result<Vec<u8>, CheckpointError> {
        super::checkpoint::encode(Side::Dem, self)
    }
    fn load(
        payload: &[u8],
        s: &Scenario,
        workers: crate::work::SharedWorkers,
    ) -> Result<Self, CheckpointError> {
        let mut d: DemSide = super::checkpoint::decode(Side::Dem, payload)?;
        d.dump.world.set_workers(workers);
        d.dump.set_scenario(s.clone());
        Ok(d)
    }
}

impl FluidPart for FluidSide {
    fn execute(
        &mut self,
        command: FluidCommand,
        states: &GrainStates,
    ) -> Result<Option<FluidSampleSet>, FluidError> {
        FluidSide::execute(self, command, states)
    }
    fn field(&mut self, step: u64, time: Real) -> super::messages::FluidField {
        FluidSide::field(self, step, time)
    }
    fn report(&self) -> FluidReport {
        FluidReport {
            fluid_steps: self.fluid_steps,
            mean_pressure_iterations: if self.fluid_steps > 0 {
                self.pressure_iterations as f64 / self.fluid_steps as f64
            } else {
                0.0
            },
            cells: vec![self.fluid.grid.nx, self.fluid.grid.nz],
            clipped_cells: self.clipped,
            fluid_digest: fluid_digest(self),
        }
    }
    fn save(&self) -> Result<Vec<u8>, CheckpointError> {
        super::checkpoint::encode(
            Side::Fluid,
            &FluidSideState {
                fluid: self.fluid.state(),
                clipped: self.clipped,
                fluid_steps: self.fluid_steps,
                pressure_iterations: self.pressure_iterations,
            },
        )
    }
    fn restore(&mut self, payload: &[u8]) -> Result<(), CheckpointError> {
        let fluid = &mut self.fluid;
        (self.clipped, self.fluid_steps, self.pressure_iterations) =
            FluidSideState::restore_with(payload, |st| fluid.restore(st))?;
        Ok(())
    }
}
