//! The lockstep exchange as two state machines with no I/O (the sans-IO shape of the mcap crate):
//! each takes what arrived and answers with the commands its owner must carry out, so the same code
//! drives the in-process run and the DDS nodes, and the sequencing is testable without a network.
//!
//! Exchange per coupling interval k (docs/model.md §3). The DEM always advances t_k → t_{k+1} with the
//! fluid samples of step k and then publishes its grain states of step k+1.
//! * Serial (default): on the grain states of step k the fluid deposits them, advances
//!   t_{k−1} → t_k (not for k = 0), samples at the grains and publishes the samples of step k.
//! * Parallel (Jacobi): on the grain states of step k the fluid first samples and publishes the samples
//!   of step k, then deposits the same states and advances t_k → t_{k+1} while the DEM works: the fluid
//!   sees the grains one interval late.
//!
//! Neither side advances past step k without its partner's data for step k. A message for a step
//! already handled is a duplicate and is ignored (never applied twice); one for a later step than the
//! next expected is refused as out of order.

use super::messages::{Hello, MessageError, CONTRACT_VERSION};

pub use crate::scenario::Exchange;

/// Who sends a `Hello` (its `role` field on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The DEM node.
    Dem,
    /// The fluid node.
    Fluid,
    /// The fluid node's acknowledgement of the final message.
    FluidDone,
    /// A recorder node.
    Recorder,
}

impl crate::scenario::Choice for Role {
    const NAMES: &'static [(&'static str, Self)] = &[
        ("dem", Role::Dem),
        ("fluid", Role::Fluid),
        ("fluid-done", Role::FluidDone),
        ("recorder", Role::Recorder),
    ];
}

impl Hello {
    /// The `Hello` a node of `role` sends for scenario `s` (`grains`: the load, from the DEM).
    pub fn of(role: Role, s: &crate::scenario::Scenario, grains: u32) -> Self {
        Hello {
            version: CONTRACT_VERSION,
            role: role.name().into(),
            scenario: s.name.clone(),
            scenario_digest: s.digest(),
            grains,
            interval: s.coupling.interval,
        }
    }
}

impl Role {
    /// The `role` string on the wire.
    pub fn name(self) -> &'static str {
        crate::scenario::Choice::name(self)
    }

    /// The role a `Hello` names, if it is one of the contract's.
    pub fn of(h: &Hello) -> Option<Role> {
        <Role as crate::scenario::Choice>::parse(&h.role).ok()
    }

    /// How messages name a node of this role ("DEM", "fluid", "recorder").
    pub fn label(self) -> &'static str {
        match self {
            Role::Dem => "DEM",
            Role::Fluid | Role::FluidDone => "fluid",
            Role::Recorder => "recorder",
        }
    }
}

/// A peer that cannot be partnered.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum PeerError {
    /// The peer speaks another contract.
    #[error("peer {role} speaks contract version {got}, this node version {CONTRACT_VERSION}")]
    Version {
        /// Peer role.
        role: String,
        /// Its version.
        got: u32,
    },
    /// The peer loaded another scenario.
    #[error("peer {role} loaded scenario `{theirs}` (digest {their_digest:016x}), this node `{ours}` (digest {our_digest:016x})")]
    Scenario {
        /// Peer role.
        role: String,
        /// Its scenario.
        theirs: String,
        /// Its digest.
        their_digest: u64,
        /// The scenario name this node loaded.
        ours: String,
        /// The digest of this node's scenario.
        our_digest: u64,
    },
}

/// The peer check of the handshake: the partner's `Hello` must carry our contract version and the
/// digest of the scenario we loaded ([`crate::scenario::Scenario::digest`]).
pub fn check_peer(theirs: &Hello, ours: &Hello) -> Result<(), PeerError> {
    if theirs.version != CONTRACT_VERSION {
        return Err(PeerError::Version {
            role: theirs.role.clone(),
            got: theirs.version,
        });
    }
    if theirs.scenario_digest != ours.scenario_digest {
        return Err(PeerError::Scenario {
            role: theirs.role.clone(),
            theirs: theirs.scenario.clone(),
            their_digest: theirs.scenario_digest,
            ours: ours.scenario.clone(),
            our_digest: ours.scenario_digest,
        });
    }
    Ok(())
}

/// Errors of the exchange.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ProtocolError {
    /// A message from the future.
    #[error("received {what} for step {got} while waiting for step {expected}")]
    OutOfOrder {
        /// Message kind.
        what: &'static str,
        /// Step expected.
        expected: u64,
        /// Step received.
        got: u64,
    },
    /// A malformed message.
    #[error("malformed {what}: {source}")]
    Malformed {
        /// Message kind.
        what: &'static str,
        /// Cause.
        source: MessageError,
    },
    /// The run is over.
    #[error("{what} for step {step} after the run finished")]
    AfterFinish {
        /// Message kind.
        what: &'static str,
        /// Coupling step of the message.
        step: u64,
    },
}

/// What the DEM owner must do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DemCommand {
    /// Publish the grain states of this step.
    PublishStates(u64),
    /// Advance one interval from this step with the samples just received.
    Advance(u64),
    /// Decide whether the run ends after the states of this step; then call
    /// [`DemEndpoint::continue_after`] or [`DemEndpoint::finish`].
    CheckEnd(u64),
}

/// What the fluid owner must do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FluidCommand {
    /// Build solid fraction and density from the grain states just received.
    Deposit,
    /// Advance one interval from this step to the next.
    Advance(u64),
    /// Sample at the grains and publish the samples of this step.
    PublishSamples(u64),
    /// The run is over.
    Stop,
}

/// Result of offering a message to an endpoint.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome<C> {
    /// Carry out these commands in order.
    Run(Vec<C>),
    /// A duplicate of a step already handled: ignored.
    Duplicate(u64),
}

/// The rule every stepped message meets, on either side: after the final message nothing is
/// taken; a step already handled is a duplicate (ignored, never applied twice); a later step than
/// the one awaited is out of order; the awaited step is taken only if its payload is well formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepGate {
    /// The step awaited next.
    awaiting: u64,
    finished: bool,
}

/// What [`StepGate::admit`] lets through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admitted {
    /// The awaited step, well formed.
    Awaited,
    /// A step already handled.
    Duplicate,
}

impl StepGate {
    /// Offers a message `what` of `step`; `check` validates its payload (only for the awaited step).
    pub fn admit(
        &self,
        what: &'static str,
        step: u64,
        check: impl FnOnce() -> Result<(), MessageError>,
    ) -> Result<Admitted, ProtocolError> {
        if self.finished {
            return Err(ProtocolError::AfterFinish { what, step });
        }
        self.admit_step(what, step, check)
    }

    fn admit_step(
        &self,
        what: &'static str,
        step: u64,
        check: impl FnOnce() -> Result<(), MessageError>,
    ) -> Result<Admitted, ProtocolError> {
        if step < self.awaiting {
            return Ok(Admitted::Duplicate);
        }
        if step > self.awaiting {
            return Err(ProtocolError::OutOfOrder {
                what,
                expected: self.awaiting,
                got: step,
            });
        }
        check().map_err(|e| ProtocolError::Malformed { what, source: e })?;
        Ok(Admitted::Awaited)
    }
}

/// The DEM side.
#[derive(Debug, Clone, PartialEq)]
pub struct DemEndpoint {
    /// Samples of `gate.awaiting` are awaited next.
    gate: StepGate,
}

impl Default for DemEndpoint {
    fn default() -> Self {
        Self::new()
    }
}

impl DemEndpoint {
    /// A DEM endpoint before its first message.
    pub fn new() -> Self {
        Self {
            gate: StepGate::default(),
        }
    }

    /// The step whose samples are awaited next.
    pub fn awaiting(&self) -> u64 {
        self.gate.awaiting
    }

    /// The first commands: publish the states of step 0.
    pub fn begin(&self) -> Vec<DemCommand> {
        vec![DemCommand::PublishStates(0)]
    }

    /// Samples of `step` for `n` grains arrived (`check` validates the payload).
    pub fn on_samples(
        &mut self,
        step: u64,
        check: impl FnOnce() -> Result<(), MessageError>,
    ) -> Result<Outcome<DemCommand>, ProtocolError> {
        match self.gate.admit("fluid samples", step, check)? {
            Admitted::Duplicate => Ok(Outcome::Duplicate(step)),
            Admitted::Awaited => Ok(Outcome::Run(vec![
                DemCommand::Advance(step),
                DemCommand::CheckEnd(step + 1),
            ])),
        }
    }

    /// After [`DemEndpoint::finish`]: samples only acknowledge that the fluid reached the final
    /// states. True for the (well-formed) samples of the final step, false for an earlier step's;
    /// a later step is out of order.
    pub fn on_final_samples(
        &self,
        step: u64,
        check: impl FnOnce() -> Result<(), MessageError>,
    ) -> Result<bool, ProtocolError> {
        Ok(self.gate.admit_step("fluid samples", step, check)? == Admitted::Awaited)
    }

    /// The run goes on after the states of `step`: publish them and wait for their samples.
    pub fn continue_after(&mut self, step: u64) -> Vec<DemCommand> {
        self.gate.awaiting = step;
        vec![DemCommand::PublishStates(step)]
    }

    /// The run ends after the states of `step`: publish them, then the final message.
    pub fn finish(&mut self, step: u64) -> Vec<DemCommand> {
        self.gate.awaiting = step;
        self.gate.finished = true;
        vec![DemCommand::PublishStates(step)]
    }

    /// True once finished.
    pub fn is_finished(&self) -> bool {
        self.gate.finished
    }
}

/// The fluid side.
#[derive(Debug, Clone, PartialEq)]
pub struct FluidEndpoint {
    /// Serial (fluid waits for the states of the interval's end) or parallel.
    pub exchange: Exchange,
    /// Grain states of `gate.awaiting` are awaited next.
    gate: StepGate,
}

impl FluidEndpoint {
    /// A fluid endpoint before its first message.
    pub fn new(exchange: Exchange) -> Self {
        Self {
            exchange,
            gate: StepGate::default(),
        }
    }

    /// A fluid endpoint that awaits the grain states of step `from` (0: a fresh run; otherwise the
    /// step of the checkpoint its side was restored from).
    pub fn resumed(exchange: Exchange, from: u64) -> Self {
        let mut e = Self::new(exchange);
        e.gate.awaiting = from;
        e
    }

    /// Grain states of `step` arrived.
    pub fn on_states(
        &mut self,
        step: u64,
        check: impl FnOnce() -> Result<(), MessageError>,
    ) -> Result<Outcome<FluidCommand>, ProtocolError> {
        if self.gate.admit("grain states", step, check)? == Admitted::Duplicate {
            return Ok(Outcome::Duplicate(step));
        }
        self.gate.awaiting = step + 1;
        use FluidCommand::*;
        let cmds = match (self.exchange, step) {
            (Exchange::Serial, 0) => vec![Deposit, PublishSamples(0)],
            (Exchange::Serial, k) => vec![Deposit, Advance(k - 1), PublishSamples(k)],
            (Exchange::Parallel, k) => vec![PublishSamples(k), Deposit, Advance(k)],
        };
        Ok(Outcome::Run(cmds))
    }

    /// The final message arrived.
    pub fn on_finish(&mut self, version: u32) -> Result<Vec<FluidCommand>, ProtocolError> {
        if version != CONTRACT_VERSION {
            return Err(ProtocolError::Malformed {
                what: "final message",
                source: MessageError::Version {
                    expected: CONTRACT_VERSION,
                    got: version,
                },
            });
        }
        self.gate.finished = true;
        Ok(vec![FluidCommand::Stop])
    }

    /// True once finished.
    pub fn is_finished(&self) -> bool {
        self.gate.finished
    }

    /// The step whose grain states are awaited next.
    pub fn awaiting(&self) -> u64 {
        self.gate.awaiting
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serial_fluid_advances_only_after_the_states_of_the_interval_end() {
        let mut f = FluidEndpoint::new(Exchange::Serial);
        assert_eq!(
            f.on_states(0, || Ok(())).unwrap(),
            Outcome::Run(vec![FluidCommand::Deposit, FluidCommand::PublishSamples(0)])
        );
        assert_eq!(
            f.on_states(1, || Ok(())).unwrap(),
            Outcome::Run(vec![
                FluidCommand::Deposit,
                FluidCommand::Advance(0),
                FluidCommand::PublishSamples(1)
            ])
        );
        assert_eq!(f.on_states(1, || Ok(())).unwrap(), Outcome::Duplicate(1));
        assert!(matches!(
            f.on_states(5, || Ok(())),
            Err(ProtocolError::OutOfOrder {
                expected: 2,
                got: 5,
                ..
            })
        ));
    }

    #[test]
    fn dem_waits_for_the_samples_of_its_step() {
        let mut d = DemEndpoint::new();
        assert_eq!(d.begin(), vec![DemCommand::PublishStates(0)]);
        assert!(matches!(
            d.on_samples(1, || Ok(())),
            Err(ProtocolError::OutOfOrder { .. })
        ));
        assert_eq!(
            d.on_samples(0, || Ok(())).unwrap(),
            Outcome::Run(vec![DemCommand::Advance(0), DemCommand::CheckEnd(1)])
        );
        assert_eq!(d.continue_after(1), vec![DemCommand::PublishStates(1)]);
        assert_eq!(d.on_samples(0, || Ok(())).unwrap(), Outcome::Duplicate(0));
    }
}
