//! The DEM and fluid as separate ROS 2 nodes, each running its side of the lockstep protocol of
//! [`crate::cosim::protocol`] over the topics of [`crate::transport`]. Each node performs exactly the
//! operations of the in-process driver ([`crate::cosim::driver::run_released`]) for its side, in the
//! same order, so a serial multi-process run ends bit for bit where the in-process run ends.
//!
//! Start-up: the DEM fills and settles the load, then both nodes exchange `Hello` (contract version and
//! scenario digest must agree). Steps: the DEM publishes the grain states of step k and re-sends them
//! (with its `Hello`) every 250 ms until the samples of step k arrive; the fluid answers a repeated
//! step with the samples it already computed. End: the DEM publishes its last states, waits for their
//! samples, then publishes `Finish` until the fluid acknowledges with a `Hello` of role `fluid-done`.
//! A partner silent for `step_timeout` seconds stops the node with an error naming it and the last
//! completed step.

use crate::cosim::driver::{fluid_digest, CoupledError, DemDone, DemSide};
use crate::cosim::fluid_side::FluidSide;
use crate::cosim::messages::{Finish, FinishReason, FluidSampleSet, GrainStates, CONTRACT_VERSION};
use crate::cosim::protocol::{
    DemCommand, DemEndpoint, FluidEndpoint, Outcome, ProtocolError, Role,
};
use crate::cosim::topics::Topic;
use crate::scenario::barge::{BargeDump, DumpError, DumpOutcome, EndReason, FillReport};
use crate::scenario::Scenario;
use crate::transport::{
    handshake, publish, DemLink, FluidLink, Hello, TransportConfig, TransportError,
};
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// Errors of a node.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// DDS.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// Exchange.
    #[error("coupling: {0}")]
    Protocol(#[from] ProtocolError),
    /// DEM side.
    #[error(transparent)]
    Dump(#[from] DumpError),
    /// Fluid side.
    #[error(transparent)]
    Coupled(#[from] CoupledError),
    /// The DEM aborted the run.
    #[error("the DEM node aborted the run at step {0}")]
    Aborted(u64),
    /// Recording.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// A recording that cannot be fed to a node.
    #[error("{0}")]
    Recording(String),
    /// Stopped on request (Ctrl-C or SIGTERM).
    #[error("stopped on request after step {0}")]
    Interrupted(u64),
}

pub use crate::cosim::messages::{RosClock, RosTime};

/// What the DEM node reports.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DemNodeOutcome {
    /// Fill.
    pub fill: FillReport,
    /// Dump.
    pub dump: DumpOutcome,
    /// Coupling intervals.
    pub intervals: u64,
    /// DEM sub-steps per interval.
    pub substeps: u64,
    /// Wall time spent advancing the DEM (s).
    pub compute_s: f64,
    /// Wall time spent waiting for the fluid's samples (s).
    pub wait_s: f64,
}

/// What the fluid node reports.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FluidNodeOutcome {
    /// Steps answered.
    pub steps: u64,
    /// Fluid steps taken.
    pub fluid_steps: u64,
    /// Digest of the final fluid fields.
    pub fluid_digest: String,
    /// Mean MGPCG iterations per fluid step.
    pub mean_pressure_iterations: f64,
    /// Fluid grid.
    pub fluid_cells: (usize, usize),
    /// Cells where φ was clipped at the last deposition.
    pub clipped_cells: usize,
    /// Wall time spent depositing, advancing and sampling (s).
    pub compute_s: f64,
}

fn silent(peer: Role, waited: f64, last: Option<u64>, c: &TransportConfig) -> NodeError {
    NodeError::Transport(TransportError::PeerSilent {
        peer: peer.label(),
        waited,
        last_step: last.map_or("none".to_string(), |k| k.to_string()),
        domain: c.domain,
        namespace: c.namespace.clone(),
    })
}

/// What the DEM node sees of its fluid partner, for the conformance check
/// (`dumpsim check-fluid-node`); every method has a do-nothing default.
pub trait PartnerWatch {
    /// The partner's handshake was accepted.
    fn handshake(&mut self, _peer: &Hello) {}
    /// A samples message arrived while the DEM waited for step `expected`; `verdict` is `Ok` for an
    /// accepted answer or an ignored repeat, `Err` with the reason it was refused.
    fn samples(
        &mut self,
        _expected: u64,
        _m: &FluidSampleSet,
        _verdict: &Result<(), ProtocolError>,
    ) {
    }
    /// The partner acknowledged the final message.
    fn acknowledged(&mut self) {}
}

/// Watches nothing.
pub struct NoWatch;
impl PartnerWatch for NoWatch {}

/// Publishes `states` (and the DEM hello) until the samples of its step arrive; returns them.
fn exchange_step(
    link: &mut DemLink,
    de: &mut DemEndpoint,
    hello: &Hello,
    states: &GrainStates,
    n: usize,
    stop: &dyn Fn() -> bool,
    watch: &mut dyn PartnerWatch,
) -> Result<(FluidSampleSet, Vec<DemCommand>), NodeError> {
    let cfg = &link.endpoint.config;
    let start = Instant::now();
    loop {
        if stop() {
            let fin = Finish {
                version: CONTRACT_VERSION,
                step: states.step,
                time: states.time,
                reason: FinishReason::Aborted,
            };
            publish(&link.finish, Topic::Finish, fin)?;
            return Err(NodeError::Interrupted(states.step));
        }
        publish(&link.states, Topic::GrainStates, states.clone())?;
        let until = Instant::now() + Duration::from_millis(250);
        while let Some(m) = link.samples.take_until(until) {
            if de.is_finished() {
                // The last states: their samples only acknowledge that the fluid reached the end.
                let verdict = de.on_final_samples(m.step, || m.validate(n));
                let acknowledged = verdict.as_ref().is_ok_and(|a| *a);
                watch.samples(states.step, &m, &verdict.map(|_| ()));
                if acknowledged {
                    return Ok((m, vec![]));
                }
                continue;
            }
            match de.on_samples(m.step, || m.validate(n)) {
                Ok(Outcome::Duplicate(k)) => {
                    watch.samples(states.step, &m, &Ok(()));
                    tracing::debug!(step = k, "duplicate fluid samples ignored")
                }
                Ok(Outcome::Run(cmds)) => {
                    watch.samples(states.step, &m, &Ok(()));
                    return Ok((m, cmds));
                }
                Err(e @ (ProtocolError::Malformed { .. } | ProtocolError::OutOfOrder { .. })) => {
                    tracing::warn!("refused fluid samples: {e}");
                    watch.samples(states.step, &m, &Err(e));
                }
                Err(e) => return Err(e.into()),
            }
        }
        if start.elapsed().as_secs_f64() > cfg.step_timeout {
            return Err(silent(
                Role::Fluid,
                start.elapsed().as_secs_f64(),
                states.step.checked_sub(1),
                cfg,
            ));
        }
        publish(&link.hello_out, Topic::Hello, hello.clone())?;
    }
}

/// Publishes the final message until the fluid acknowledges it (`Hello` of role `fluid-done`);
/// the partner's silence error after the step time-out.
fn finish_run(link: &mut DemLink, fin: Finish, last: u64) -> Result<(), NodeError> {
    let start = Instant::now();
    loop {
        publish(&link.finish, Topic::Finish, fin)?;
        let until = Instant::now() + Duration::from_millis(100);
        while let Some(h) = link.hello_in.take_until(until) {
            if Role::of(&h) == Some(Role::FluidDone) {
                return Ok(());
            }
        }
        let cfg = &link.endpoint.config;
        if start.elapsed().as_secs_f64() > cfg.step_timeout {
            return Err(silent(
                Role::Fluid,
                start.elapsed().as_secs_f64(),
                Some(last),
                cfg,
            ));
        }
    }
}

/// Publishes the simulated time on `/clock` (a lost clock message is only logged).
fn publish_clock(link: &DemLink, t: f64) {
    let clock = RosClock {
        clock: RosTime {
            sec: t.floor() as i32,
            nanosec: ((t - t.floor()) * 1e9).round().min(999_999_999.0) as u32,
        },
    };
    if let Err(e) = publish(&link.clock, Topic::Clock, clock) {
        tracing::warn!("{e}");
    }
}

/// Runs the DEM node: fill, handshake, lockstep, finish.
pub fn run_dem_node(
    s: &Scenario,
    config: TransportConfig,
    workers: crate::work::SharedWorkers,
    progress: &mut dyn FnMut(f64, f64),
    stop: &dyn Fn() -> bool,
) -> Result<DemNodeOutcome, NodeError> {
    run_dem_node_watched(s, config, workers, progress, stop, &mut NoWatch)
}

/// [`run_dem_node`], reporting what the fluid partner does to `watch`.
pub fn run_dem_node_watched(
    s: &Scenario,
    config: TransportConfig,
    workers: crate::work::SharedWorkers,
    progress: &mut dyn FnMut(f64, f64),
    stop: &dyn Fn() -> bool,
    watch: &mut dyn PartnerWatch,
) -> Result<DemNodeOutcome, NodeError> {
    let mut dump = BargeDump::new(s)?;
    dump.world.set_workers(workers);
    let fill = dump.fill(&mut |_| {})?;
    dump.release();
    let mut dem = DemSide::new(dump, s.coupling.interval)?;
    let n = dem.dump.world.grains.len();
    let mut link = DemLink::new(config.clone())?;
    let hello = Hello::of(Role::Dem, s, n as u32);
    let peer = handshake(
        &link.hello_out,
        &mut link.hello_in,
        &hello,
        Role::Fluid,
        &config,
        stop,
    )?;
    watch.handshake(&peer);
    tracing::info!(domain = config.domain, namespace = %config.namespace, "fluid node matched");
    let mut de = DemEndpoint::new();
    let mut pending = de.begin();
    let mut ended = EndReason::EndTime;
    let mut last = 0;
    let (mut compute_s, mut wait_s) = (0.0, 0.0);
    let mut fin = None;
    'run: loop {
        let cmds = std::mem::take(&mut pending);
        for c in cmds {
            if let DemCommand::CheckEnd(k) = c {
                progress(dem.time_of(k), s.run.end_time);
                publish_clock(&link, dem.time_of(k));
            }
            let t = Instant::now();
            let done = dem.execute(c, &mut de)?;
            if matches!(c, DemCommand::Advance(_)) {
                compute_s += t.elapsed().as_secs_f64();
            }
            match done {
                DemDone::Publish(states) => {
                    last = states.step;
                    let t = Instant::now();
                    let (samples, next) =
                        exchange_step(&mut link, &mut de, &hello, &states, n, stop, watch)?;
                    wait_s += t.elapsed().as_secs_f64();
                    if de.is_finished() {
                        break 'run;
                    }
                    dem.receive(&samples);
                    pending.extend(next);
                }
                DemDone::Advanced => {}
                DemDone::Continue(next) => pending.extend(next),
                DemDone::End {
                    commands,
                    finish,
                    reason,
                } => {
                    ended = reason;
                    fin = Some(finish);
                    pending.extend(commands);
                }
            }
        }
        if pending.is_empty() {
            break;
        }
    }
    let fin = fin.unwrap_or(Finish {
        version: CONTRACT_VERSION,
        step: last,
        time: dem.time_of(last),
        reason: ended.into(),
    });
    finish_run(&mut link, fin, last)?;
    watch.acknowledged();
    Ok(DemNodeOutcome {
        fill,
        dump: dem.outcome(ended),
        intervals: last,
        substeps: dem.substeps,
        compute_s,
        wait_s,
    })
}

/// Runs the fluid node: handshake, answer every step, stop on the final message.
pub fn run_fluid_node(
    s: &Scenario,
    config: TransportConfig,
    model: crate::cosim::fluid_side::FluidModel,
    observe: &mut dyn FnMut(&GrainStates, &FluidSide),
    stop: &dyn Fn() -> bool,
) -> Result<FluidNodeOutcome, NodeError> {
    let mut fluid = FluidSide::with_model(s, model).map_err(CoupledError::from)?;
    let mut link = FluidLink::new(config.clone())?;
    let hello = Hello::of(Role::Fluid, s, 0);
    handshake(
        &link.hello_out,
        &mut link.hello_in,
        &hello,
        Role::Dem,
        &config,
        stop,
    )?;
    // The DEM may still be waiting for our hello: keep sending it until its first states arrive.
    let mut fe = FluidEndpoint::new(s.coupling.exchange);
    let mut answered: Option<FluidSampleSet> = None;
    let mut waited_since = Instant::now();
    let mut compute_s = 0.0;
    loop {
        if stop() {
            return Err(NodeError::Interrupted(
                answered.as_ref().map_or(0, |a| a.step),
            ));
        }
        if let Some(f) = link.finish.take_until(Instant::now()) {
            fe.on_finish(f.version)?;
            if f.reason == FinishReason::Aborted {
                return Err(NodeError::Aborted(f.step));
            }
            for _ in 0..5 {
                publish(
                    &link.hello_out,
                    Topic::Hello,
                    Hello {
                        role: Role::FluidDone.name().into(),
                        ..hello.clone()
                    },
                )?;
                std::thread::sleep(Duration::from_millis(20));
            }
            break;
        }
        let Some(states) = link
            .states
            .take_until(Instant::now() + Duration::from_millis(100))
        else {
            if answered.is_none() {
                publish(&link.hello_out, Topic::Hello, hello.clone())?;
            }
            if waited_since.elapsed().as_secs_f64() > config.step_timeout {
                return Err(silent(
                    Role::Dem,
                    waited_since.elapsed().as_secs_f64(),
                    answered.as_ref().map(|a| a.step),
                    &config,
                ));
            }
            continue;
        };
        waited_since = Instant::now();
        let outcome = match fe.on_states(states.step, || states.validate()) {
            Ok(o) => o,
            Err(e @ (ProtocolError::Malformed { .. } | ProtocolError::OutOfOrder { .. })) => {
                tracing::warn!("refused grain states: {e}");
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        match outcome {
            Outcome::Duplicate(k) => {
                if let Some(a) = answered.as_ref().filter(|a| a.step == k) {
                    publish(&link.samples, Topic::FluidSamples, a.clone())?;
                }
            }
            Outcome::Run(cmds) => {
                let t = Instant::now();
                for c in cmds {
                    let published = fluid.execute(c, &states).map_err(CoupledError::from)?;
                    if let Some(m) = published {
                        publish(&link.samples, Topic::FluidSamples, m.clone())?;
                        answered = Some(m);
                        observe(&states, &fluid);
                        let every = link.endpoint.config.field_every;
                        if every > 0 && states.step % every == 0 {
                            let f = fluid.field(states.step, states.time);
                            if let Err(e) = publish(&link.field, Topic::FluidField, f) {
                                tracing::warn!("{e}");
                            }
                        }
                    }
                }
                compute_s += t.elapsed().as_secs_f64();
            }
        }
    }
    Ok(FluidNodeOutcome {
        steps: answered.map_or(0, |a| a.step),
        fluid_steps: fluid.fluid_steps,
        fluid_digest: fluid_digest(&fluid),
        mean_pressure_iterations: if fluid.fluid_steps > 0 {
            fluid.pressure_iterations as f64 / fluid.fluid_steps as f64
        } else {
            0.0
        },
        fluid_cells: (fluid.fluid.grid.nx, fluid.fluid.grid.nz),
        clipped_cells: fluid.clipped,
        compute_s,
    })
}

/// How the recorder node records.
#[derive(Debug, Clone)]
pub struct RecorderOptions {
    /// The MCAP file.
    pub path: std::path::PathBuf,
    /// Per-topic decimation.
    pub decimation: crate::record::Decimation,
    /// The topics to record.
    pub topics: Vec<crate::record::Topic>,
    /// Stop (and finish the file) after this many seconds without any message once the run has
    /// started; `None`: wait until the run ends or a signal.
    pub idle_timeout: Option<f64>,
}

/// Runs the recorder node: announces itself (so a DEM started with `wait_for_recorder` waits for
/// it), records every topic of the run into the MCAP file, and finishes the file when the run ends
/// (the `Finish` message, then half a second of quiet), on `stop()` (Ctrl-C, SIGTERM) or after the
/// idle time-out. Every message it keeps is also handed to `live` (e.g. a Rerun view).
pub fn run_recorder_node(
    s: &Scenario,
    config: TransportConfig,
    opts: &RecorderOptions,
    live: &mut dyn FnMut(&crate::record::Recorded),
    stop: &dyn Fn() -> bool,
) -> Result<crate::record::RecordingSummary, NodeError> {
    use crate::record::{now_ns, McapRecorder, Recorded};
    let mut rec = McapRecorder::create_selected(
        &opts.path,
        s,
        &config.namespace,
        opts.decimation,
        &opts.topics,
    )?;
    let mut link = crate::transport::RecorderLink::new(config.clone())?;
    let hello = Hello::of(Role::Recorder, s, 0);
    tracing::info!(file = %opts.path.display(), namespace = %config.namespace, "recording");
    let mut started = false;
    let mut finished_at: Option<Instant> = None;
    let mut last_message = Instant::now();
    let mut last_hello = Instant::now() - Duration::from_secs(1);
    let mut failure: Option<NodeError> = None;
    loop {
        if stop() {
            tracing::info!("stopped on request; finishing the recording");
            break;
        }
        if !started && last_hello.elapsed() >= Duration::from_millis(100) {
            publish(&link.hello_out, Topic::Hello, hello.clone())?;
            last_hello = Instant::now();
        }
        let got = link.drain(Duration::from_millis(20), &mut |m, sent| {
            if failure.is_some() {
                return;
            }
            if let Recorded::Hello(h) = &m {
                if Role::of(h) == Some(Role::Recorder) {
                    return;
                }
                if let Err(e) = crate::transport::check_peer(h, &hello) {
                    failure = Some(e.into());
                    return;
                }
            }
            if matches!(m, Recorded::GrainStates(_)) {
                started = true;
            }
            if matches!(m, Recorded::Finish(_)) {
                finished_at = Some(Instant::now());
            }
            let t = now_ns();
            match rec.record(&m, t, sent.unwrap_or(t)) {
                Ok(true) => live(&m),
                Ok(false) => {}
                Err(e) => failure = Some(e.into()),
            }
        });
        if let Some(e) = failure.take() {
            // Finish what can be finished, then report the cause.
            if let Err(fe) = rec.finish() {
                tracing::warn!("{fe}");
            }
            return Err(e);
        }
        if got > 0 {
            last_message = Instant::now();
        }
        if finished_at.is_some() && last_message.elapsed() > Duration::from_millis(500) {
            break;
        }
        if let Some(idle) = opts.idle_timeout {
            if started && last_message.elapsed().as_secs_f64() > idle {
                tracing::warn!("no message for {idle} s; finishing the recording");
                break;
            }
        }
    }
    let (summary, _) = rec.finish()?;
    Ok(summary)
}

/// How a fluid node's answers compare with the samples of a recording.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct FeedReport {
    /// Steps fed to the node.
    pub steps: u64,
    /// Steps whose answer equals the recorded samples bit for bit.
    pub identical: u64,
    /// Steps with no recorded samples to compare with.
    pub unrecorded: u64,
    /// The first step that differs, the field, and the largest |difference| in it.
    pub first_difference: Option<(u64, String, f64)>,
    /// Largest |difference| per field over the run.
    pub max_abs_difference: std::collections::BTreeMap<String, f64>,
    /// The node acknowledged the final message.
    pub acknowledged: bool,
}

/// Feeds the grain states of a recording (read on from `reader`, whose scenario is `s`) to a fluid
/// node, step by step in lockstep as the DEM would, and compares each answer with the samples
/// recorded for that step. The recording must hold every step (no decimation of `grain_states`).
pub fn feed_fluid_node<R: std::io::Read>(
    reader: &mut crate::record::RecordingReader<R>,
    s: &Scenario,
    config: TransportConfig,
    stop: &dyn Fn() -> bool,
) -> Result<FeedReport, NodeError> {
    use crate::record::{ReadItem, Recorded};
    let mut link = DemLink::new(config.clone())?;
    let hello = Hello::of(Role::Dem, s, 0);
    handshake(
        &link.hello_out,
        &mut link.hello_in,
        &hello,
        Role::Fluid,
        &config,
        stop,
    )?;
    let mut report = FeedReport::default();
    let mut de = DemEndpoint::new();
    let mut recorded: std::collections::BTreeMap<u64, FluidSampleSet> = Default::default();
    let mut finish: Option<Finish> = None;
    // Reads on to the next grain states, keeping the recorded samples and final message met on
    // the way (the samples of step k come before the states of step k + 1).
    let mut read_on = |recorded: &mut std::collections::BTreeMap<u64, FluidSampleSet>,
                       finish: &mut Option<Finish>|
     -> Result<Option<GrainStates>, NodeError> {
        while let Some(item) = reader
            .next_item()
            .map_err(|e| NodeError::Recording(e.to_string()))?
        {
            if let ReadItem::Message { message, .. } = item {
                match message {
                    Recorded::GrainStates(g) => return Ok(Some(g)),
                    Recorded::FluidSamples(m) => {
                        recorded.insert(m.step, m);
                    }
                    Recorded::Finish(f) => *finish = Some(f),
                    _ => {}
                }
            }
        }
        Ok(None)
    };
    let mut next = read_on(&mut recorded, &mut finish)?;
    while let Some(states) = next.take() {
        if states.step != de.awaiting() {
            return Err(NodeError::Recording(format!(
                "the recording jumps from step {} to step {} of grain_states (decimated?); record every step (no --decimate) to feed a node",
                de.awaiting().saturating_sub(1),
                states.step
            )));
        }
        let n = states.len();
        let (answer, _) =
            exchange_step(&mut link, &mut de, &hello, &states, n, stop, &mut NoWatch)?;
        de.continue_after(states.step + 1);
        report.steps += 1;
        next = read_on(&mut recorded, &mut finish)?;
        match recorded.remove(&states.step) {
            None => report.unrecorded += 1,
            Some(r) => {
                let mut same = true;
                for (name, a, b) in [
                    ("u", &answer.u, &r.u),
                    ("w", &answer.w, &r.w),
                    ("density", &answer.density, &r.density),
                ] {
                    let differs = a.len() != b.len()
                        || a.iter().zip(b).any(|(x, y)| x.to_bits() != y.to_bits());
                    let worst = if a.len() != b.len() {
                        f64::INFINITY
                    } else {
                        a.iter()
                            .zip(b)
                            .map(|(x, y)| (x - y).abs())
                            .fold(0.0, f64::max)
                    };
                    let e = report
                        .max_abs_difference
                        .entry(name.to_string())
                        .or_insert(0.0);
                    *e = e.max(worst);
                    if differs {
                        same = false;
                        if report.first_difference.is_none() {
                            report.first_difference = Some((states.step, name.to_string(), worst));
                        }
                    }
                }
                if same {
                    report.identical += 1;
                }
            }
        }
        recorded.retain(|&k, _| k > states.step);
    }
    // The end, as the DEM ends a run.
    let fin = finish.unwrap_or(Finish {
        version: CONTRACT_VERSION,
        step: de.awaiting().saturating_sub(1),
        time: de.awaiting().saturating_sub(1) as f64 * s.coupling.interval,
        reason: FinishReason::EndTime,
    });
    report.acknowledged = match finish_run(&mut link, fin, fin.step) {
        Ok(()) => true,
        Err(NodeError::Transport(TransportError::PeerSilent { .. })) => false,
        Err(e) => return Err(e),
    };
    Ok(report)
}
