//! The fluid node: handshake, answer every step (a repeated step with the samples already
//! computed), stop on the final message and acknowledge it.

use super::{silent, FluidNodeOutcome, NodeError};
use crate::cosim::checkpoint::{self, Checkpoint, Side};
use crate::cosim::driver::{CoupledError, FluidPart};
use crate::cosim::fluid_side::FluidSide;
use crate::cosim::messages::{FinishReason, FluidSampleSet, GrainStates, Parted};
use crate::cosim::protocol::{FluidEndpoint, Outcome, ProtocolError, Role};
use crate::cosim::side3::FluidSide3;
use crate::cosim::topics::Topic;
use crate::scenario::Scenario;
use crate::transport::{publish, publish_parts, FluidLink, Greet, Hello, TransportConfig};
use std::time::{Duration, Instant};

/// Runs the fluid node: handshake, answer every step, stop on the final message.
pub fn run_fluid_node(
    s: &Scenario,
    config: TransportConfig,
    model: crate::cosim::fluid_side::FluidModel,
    observe: &mut dyn FnMut(&GrainStates, &FluidSide),
    stop: &dyn Fn() -> bool,
    resume: Option<&Checkpoint>,
) -> Result<FluidNodeOutcome, NodeError> {
    let mut fluid = FluidSide::with_model(s, model).map_err(CoupledError::from)?;
    serve(&mut fluid, s, config, observe, stop, resume)
}

/// The 3D fluid node ([`FluidSide3`]): as [`run_fluid_node`] for a `dimensions = 3` scenario, the
/// solver's momentum stage and pressure solve on `workers` (the same bits for any count).
pub fn run_fluid_node3(
    s: &Scenario,
    config: TransportConfig,
    model: crate::cosim::fluid_side::FluidModel,
    workers: crate::work::SharedWorkers,
    observe: &mut dyn FnMut(&GrainStates, &FluidSide3),
    stop: &dyn Fn() -> bool,
    resume: Option<&Checkpoint>,
) -> Result<FluidNodeOutcome, NodeError> {
    let mut fluid = FluidSide3::with_model(s, model).map_err(CoupledError::from)?;
    fluid.fluid.set_workers(workers);
    serve(&mut fluid, s, config, observe, stop, resume)
}

/// Handshake and lockstep of a fluid side of either dimension.
fn serve<F: FluidPart>(
    fluid: &mut F,
    s: &Scenario,
    config: TransportConfig,
    observe: &mut dyn FnMut(&GrainStates, &F),
    stop: &dyn Fn() -> bool,
    resume: Option<&Checkpoint>,
) -> Result<FluidNodeOutcome, NodeError> {
    let dims = s.dimensions;
    let from = match resume {
        Some(cp) => {
            cp.check(s, Side::Fluid, dims).map_err(CoupledError::from)?;
            fluid.restore(&cp.payload).map_err(CoupledError::from)?;
            tracing::info!(
                step = cp.step,
                time = cp.time,
                "fluid resumed from its checkpoint"
            );
            cp.step
        }
        None => 0,
    };
    let mut link = FluidLink::new(config.clone())?;
    let hello = Hello::of(Role::Fluid, s, 0);
    link.handshake(&hello, stop)?;
    // The DEM may still be waiting for our hello: keep sending it until its first states arrive.
    let mut fe = FluidEndpoint::resumed(s.coupling.exchange, from);
    // A checkpoint whenever the side awaits a step k with k a multiple of `every` (k > 0): its state
    // at the cut of step k. A resumed run writes the one it started from again, so that its own
    // recording can be resumed from.
    let every = config.checkpoint_every;
    let checkpoint = |fluid: &F, link: &FluidLink, k: u64| {
        if checkpoint::due(every, k) {
            super::dem::publish_checkpoint(&link.checkpoint, || fluid.checkpoint(k, s));
        }
    };
    checkpoint(fluid, &link, from);
    let mut answered: Option<FluidSampleSet> = None;
    let mut waited_since = Instant::now();
    let (mut compute_s, mut answer_s) = (0.0, 0.0);
    // The ids, diameters and densities of step 0 (contract version 2 sends them once).
    let mut statics = None;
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
        let Some(got) = link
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
        let mut states = match got {
            Ok(m) => m,
            Err((step, e)) => {
                tracing::warn!("refused a part of the grain states of step {step}: {e}");
                continue;
            }
        };
        waited_since = Instant::now();
        let outcome = match fe.on_states(states.step, || {
            states.validate()?;
            states.check_dimensions(dims)?;
            states.complete(&mut statics)
        }) {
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
                    publish_parts(
                        &link.samples,
                        Topic::FluidSamples,
                        a.parts(config.part_grains(states.part_size())),
                    )?;
                }
            }
            Outcome::Run(cmds) => {
                let t = Instant::now();
                for c in cmds {
                    let published = fluid.execute(c, &states).map_err(CoupledError::from)?;
                    if let Some(m) = published {
                        publish_parts(
                            &link.samples,
                            Topic::FluidSamples,
                            m.parts(config.part_grains(states.part_size())),
                        )?;
                        answer_s += t.elapsed().as_secs_f64();
                        answered = Some(m);
                        observe(&states, fluid);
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
                let k = fe.awaiting();
                checkpoint(fluid, &link, k);
                super::kill_point(Role::Fluid, k);
            }
        }
    }
    Ok(FluidNodeOutcome {
        steps: answered.map_or(0, |a| a.step),
        report: fluid.report(),
        compute_s,
        answer_s,
    })
}
