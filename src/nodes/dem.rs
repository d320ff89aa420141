//! The DEM node: fill, handshake, lockstep with the fluid (re-sending each step until its samples
//! arrive), the final message until the fluid acknowledges it.

use super::{silent, DemNodeOutcome, NoWatch, NodeError, PartnerWatch};
use crate::cosim::checkpoint::CHECKPOINT_PART_BYTES;
use crate::cosim::checkpoint::{self, Checkpoint, CheckpointError, CheckpointPart, Side};
use crate::cosim::driver::{CoupledError, DemDone, DemPart, DemSide};
use crate::cosim::dump3::Dump3Outcome;
use crate::cosim::messages::{Finish, FinishReason, FluidSampleSet, GrainStates, CONTRACT_VERSION};
use crate::cosim::messages::{RosClock, RosTime};
use crate::cosim::parts::Parted;
use crate::cosim::protocol::{DemCommand, DemEndpoint, Outcome, ProtocolError, Role};
use crate::cosim::side3::DemSide3;
use crate::cosim::topics::Topic;
use crate::scenario::barge::{BargeDump, EndReason, Progress};
use crate::scenario::barge3::BargeDump3;
use crate::scenario::Scenario;
use crate::transport::{publish, publish_parts, DemLink, Greet, Hello, TransportConfig};
use std::time::{Duration, Instant};

/// Logs samples of step `step` refused while the DEM waits for step `expected`, and tells `watch`.
fn refuse(watch: &mut dyn PartnerWatch, expected: u64, step: u64, e: ProtocolError) {
    tracing::warn!("refused fluid samples: {e}");
    watch.samples(expected, step, &Err(e));
}

/// Publishes `states` (and the DEM hello) until the samples of its step arrive (`n` grains, a run
/// in `dims` dimensions); returns them.
#[allow(clippy::too_many_arguments)]
pub(super) fn exchange_step(
    link: &mut DemLink,
    de: &mut DemEndpoint,
    hello: &Hello,
    states: &GrainStates,
    n: usize,
    dims: u8,
    stop: &dyn Fn() -> bool,
    watch: &mut dyn PartnerWatch,
    from: u64,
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
            // Three copies 20 ms apart, as at a normal end: nobody acknowledges an abort and this
            // process exits next (the fluid and the recorder drop the repeats).
            for k in 0..3 {
                if k > 0 {
                    std::thread::sleep(Duration::from_millis(20));
                }
                publish(&link.finish, Topic::Finish, fin)?;
            }
            return Err(NodeError::Interrupted(states.step));
        }
        // The first step sent carries the ids, diameters and densities: step 0, or the step a
        // resumed run starts from.
        let per = cfg.part_grains(states.part_size());
        let parts = if states.step == from {
            states.parts(per)
        } else {
            states.wire_parts(per)
        };
        publish_parts(&link.states, Topic::GrainStates, parts)?;
        let until = Instant::now() + Duration::from_millis(250);
        while let Some(got) = link.samples.take_until(until) {
            let m = match got {
                Ok(m) => m,
                Err((step, source)) => {
                    let e = ProtocolError::Malformed {
                        what: "fluid samples",
                        source,
                    };
                    refuse(watch, states.step, step, e);
                    continue;
                }
            };
            if de.is_finished() {
                // The last states: their samples only acknowledge that the fluid reached the end.
                let verdict = de.on_final_samples(m.step, || m.validate(n, dims));
                let acknowledged = verdict.as_ref().is_ok_and(|a| *a);
                watch.samples(states.step, m.step, &verdict.map(|_| ()));
                if acknowledged {
                    return Ok((m, vec![]));
                }
                continue;
            }
            match de.on_samples(m.step, || m.validate(n, dims)) {
                Ok(Outcome::Duplicate(k)) => {
                    watch.samples(states.step, m.step, &Ok(()));
                    tracing::debug!(step = k, "duplicate fluid samples ignored")
                }
                Ok(Outcome::Run(cmds)) => {
                    watch.samples(states.step, m.step, &Ok(()));
                    return Ok((m, cmds));
                }
                Err(e @ (ProtocolError::Malformed { .. } | ProtocolError::OutOfOrder { .. })) => {
                    refuse(watch, states.step, m.step, e)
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
pub(super) fn finish_run(link: &mut DemLink, fin: Finish, last: u64) -> Result<(), NodeError> {
    let start = Instant::now();
    loop {
        publish(&link.finish, Topic::Finish, fin)?;
        let until = Instant::now() + Duration::from_millis(100);
        while let Some(h) = link.hello_in.take_until(until) {
            if Role::of(&h) == Some(Role::FluidDone) {
                // A few more copies for the recorder: the fluid can acknowledge before the
                // recorder's reader has the message, and this process exits next (a reliable
                // writer that is gone repairs nothing). The recorder drops the repeats.
                for _ in 0..3 {
                    std::thread::sleep(Duration::from_millis(20));
                    publish(&link.finish, Topic::Finish, fin)?;
                }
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
        clock: RosTime::from_seconds(t),
    };
    if let Err(e) = publish(&link.clock, Topic::Clock, clock) {
        tracing::warn!("{e}");
    }
}

/// Runs the DEM node: its participant (discovery then proceeds while the load settles), fill,
/// handshake, lockstep, finish.
pub fn run_dem_node(
    s: &Scenario,
    config: TransportConfig,
    workers: crate::work::SharedWorkers,
    progress: &mut dyn FnMut(Progress),
    stop: &dyn Fn() -> bool,
    resume: Option<&Checkpoint>,
) -> Result<DemNodeOutcome, NodeError> {
    run_dem_node_watched(s, config, workers, progress, stop, &mut NoWatch, resume)
}

/// [`run_dem_node`], reporting what the fluid partner does to `watch`.
pub fn run_dem_node_watched(
    s: &Scenario,
    config: TransportConfig,
    workers: crate::work::SharedWorkers,
    progress: &mut dyn FnMut(Progress),
    stop: &dyn Fn() -> bool,
    watch: &mut dyn PartnerWatch,
    resume: Option<&Checkpoint>,
) -> Result<DemNodeOutcome, NodeError> {
    // The participant first: discovery runs in the transport's threads while the load settles.
    let mut link = DemLink::new(config.clone())?;
    let filling = Instant::now();
    let (mut dem, from) = match resumed::<DemSide>(s, resume, workers.clone())? {
        Some(resumed) => resumed,
        None => {
            let mut dump = BargeDump::new(s)?;
            dump.world.set_workers(workers);
            let fill = dump.fill(progress)?;
            dump.release();
            (DemSide::new(dump, fill, s.coupling.interval)?, 0)
        }
    };
    let fill_s = filling.elapsed().as_secs_f64();
    let fill = dem.fill.clone();
    let run = lockstep(&mut link, &mut dem, s, progress, stop, watch, from);
    let outcome = |r: &Lockstep| DemNodeOutcome {
        fill: fill.clone(),
        dump: dem.outcome(r.ended),
        intervals: r.intervals,
        substeps: dem.substeps,
        compute_s: r.compute_s,
        wait_s: r.wait_s,
        fill_s,
    };
    match run {
        Ok(r) => Ok(outcome(&r)),
        Err((NodeError::Interrupted(step), r)) => Err(NodeError::Stopped {
            step,
            partial: Box::new(outcome(&r)),
        }),
        Err((e, _)) => Err(e),
    }
}

/// The 3D DEM node ([`DemSide3`]): as [`run_dem_node_watched`], with the spheres of a
/// `dimensions = 3` scenario. Its outcome has no fluid digest (the fluid node reports it) and the fluid grid of
/// the scenario.
pub fn run_dem_node3(
    s: &Scenario,
    config: TransportConfig,
    workers: crate::work::SharedWorkers,
    progress: &mut dyn FnMut(Progress),
    stop: &dyn Fn() -> bool,
    watch: &mut dyn PartnerWatch,
    resume: Option<&Checkpoint>,
) -> Result<DemNodeOutcome<Dump3Outcome>, NodeError> {
    let mut link = DemLink::new(config.clone())?;
    let filling = Instant::now();
    let (mut dem, from) = match resumed::<DemSide3>(s, resume, workers.clone())? {
        Some(resumed) => resumed,
        None => {
            let mut dump = BargeDump3::new(s)?;
            dump.world.set_workers(workers);
            let fill = dump.fill(progress)?;
            dump.release();
            (DemSide3::new(dump, fill), 0)
        }
    };
    let fill_s = filling.elapsed().as_secs_f64();
    let fill = dem.fill.clone();
    let run = lockstep(&mut link, &mut dem, s, progress, stop, watch, from);
    let cells = crate::cosim::dump3::grid_for(s).cells;
    let outcome = |r: &Lockstep| DemNodeOutcome {
        fill: fill.clone(),
        dump: dem.outcome(r.ended, cells, String::new()),
        intervals: r.intervals,
        substeps: dem.substeps,
        compute_s: r.compute_s,
        wait_s: r.wait_s,
        fill_s,
    };
    match run {
        Ok(r) => Ok(outcome(&r)),
        Err((NodeError::Interrupted(step), r)) => Err(NodeError::Stopped3 {
            step,
            partial: Box::new(outcome(&r)),
        }),
        Err((e, _)) => Err(e),
    }
}

/// The DEM side restored from the checkpoint `resume`, and its step, if there is one.
fn resumed<D: DemPart>(
    s: &Scenario,
    resume: Option<&Checkpoint>,
    workers: crate::work::SharedWorkers,
) -> Result<Option<(D, u64)>, NodeError> {
    let Some(cp) = resume else {
        return Ok(None);
    };
    cp.check(s, Side::Dem, D::DIMENSIONS)
        .map_err(CoupledError::from)?;
    let dem = D::load(&cp.payload, s, workers).map_err(CoupledError::from)?;
    tracing::info!(
        step = cp.step,
        time = cp.time,
        "DEM resumed from its checkpoint"
    );
    Ok(Some((dem, cp.step)))
}

/// Publishes a checkpoint's parts on `<ns>/checkpoint`; a failure is only logged (the run goes
/// on without that checkpoint).
pub(super) fn publish_checkpoint(
    p: &ros2_client::Publisher<CheckpointPart>,
    make: impl FnOnce() -> Result<Checkpoint, CheckpointError>,
) {
    let t = Instant::now();
    let published = make().map_err(|e| e.to_string()).and_then(|c| {
        let encoded = t.elapsed().as_secs_f64();
        let parts = c.parts(CHECKPOINT_PART_BYTES);
        let n = parts.len();
        publish_parts(p, Topic::Checkpoint, parts).map_err(|e| e.to_string())?;
        tracing::info!(
            step = c.step,
            side = c.side.name(),
            bytes = c.payload.len(),
            parts = n,
            encode_ms = (encoded * 1e3).round(),
            publish_ms = ((t.elapsed().as_secs_f64() - encoded) * 1e3).round(),
            "checkpoint published"
        );
        Ok(())
    });
    if let Err(e) = published {
        tracing::warn!("checkpoint not published: {e}");
    }
}

/// What the lockstep of the DEM node did.
#[derive(Debug, Clone, Copy)]
struct Lockstep {
    /// Why the run ended (`Failed` when stopped or aborted).
    ended: EndReason,
    /// Coupling intervals: the last step sent.
    intervals: u64,
    /// Wall time advancing the DEM (s).
    compute_s: f64,
    /// Wall time waiting for the fluid (s).
    wait_s: f64,
}

/// Handshake, lockstep and finish of a DEM side of either dimension; on an error also what was
/// done until then.
fn lockstep<D: DemPart>(
    link: &mut DemLink,
    dem: &mut D,
    s: &Scenario,
    progress: &mut dyn FnMut(Progress),
    stop: &dyn Fn() -> bool,
    watch: &mut dyn PartnerWatch,
    from: u64,
) -> Result<Lockstep, (NodeError, Lockstep)> {
    let mut done = Lockstep {
        ended: EndReason::Failed,
        intervals: 0,
        compute_s: 0.0,
        wait_s: 0.0,
    };
    let n = dem.grains();
    let hello = Hello::of(Role::Dem, s, n as u32);
    let peer = match link.handshake(&hello, stop) {
        Ok(p) => p,
        Err(e) => return Err((e.into(), done)),
    };
    watch.handshake(&peer);
    tracing::info!(domain = link.endpoint.config.domain, namespace = %link.endpoint.config.namespace, "fluid node matched");
    let mut de = DemEndpoint::new();
    let mut pending = if from == 0 {
        de.begin()
    } else {
        vec![DemCommand::CheckEnd(from)]
    };
    let every = link.endpoint.config.checkpoint_every;
    // The end the DEM side decided (the final message and why), and the last step published.
    let mut end: Option<(Finish, EndReason)> = None;
    let mut last = 0;
    'run: loop {
        let cmds = std::mem::take(&mut pending);
        for c in cmds {
            if let DemCommand::CheckEnd(k) = c {
                progress(Progress {
                    phase: "dump",
                    time: dem.time_of(k),
                    end: s.run.end_time,
                });
                publish_clock(link, dem.time_of(k));
                if checkpoint::due(every, k) {
                    publish_checkpoint(&link.checkpoint, || dem.checkpoint(k, s));
                }
                super::kill_point(Role::Dem, k);
            }
            let t = Instant::now();
            let result = dem.execute(c, &mut de);
            if matches!(c, DemCommand::Advance(_)) {
                done.compute_s += t.elapsed().as_secs_f64();
            }
            let result = match result {
                Ok(r) => r,
                Err(e) => return Err((e.into(), done)),
            };
            match result {
                DemDone::Publish(states) => {
                    last = states.step;
                    done.intervals = last;
                    let t = Instant::now();
                    let got = exchange_step(
                        link,
                        &mut de,
                        &hello,
                        &states,
                        n,
                        D::DIMENSIONS,
                        stop,
                        watch,
                        from,
                    );
                    done.wait_s += t.elapsed().as_secs_f64();
                    let (samples, next) = match got {
                        Ok(got) => got,
                        // On a stop the partner has been told (ABORTED); keep what was computed.
                        Err(e) => return Err((e, done)),
                    };
                    if de.is_finished() {
                        break 'run;
                    }
                    if let Err(e) = dem.receive(&samples) {
                        return Err((e.into(), done));
                    }
                    pending.extend(next);
                }
                DemDone::Advanced => {}
                DemDone::Continue(next) => pending.extend(next),
                DemDone::End {
                    commands,
                    finish,
                    reason,
                } => {
                    end = Some((finish, reason));
                    pending.extend(commands);
                }
            }
        }
        if pending.is_empty() {
            break;
        }
    }
    // Without an end decided the loop can only have run out of commands: an aborted run.
    let (fin, ended) = end.unwrap_or((
        Finish {
            version: CONTRACT_VERSION,
            step: last,
            time: dem.time_of(last),
            reason: FinishReason::Aborted,
        },
        EndReason::Failed,
    ));
    done.ended = ended;
    done.intervals = fin.step;
    if let Err(e) = finish_run(link, fin, fin.step) {
        return Err((e, done));
    }
    watch.acknowledged();
    Ok(done)
}
