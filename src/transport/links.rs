//! The topics each node uses, bundled per role (DEM, fluid, recorder), and the handshake.

use super::{publish, setup, Endpoint, Inbox, StepInbox, TransportConfig, TransportError};
use crate::cosim::checkpoint::CheckpointPart;
use crate::cosim::messages::Hello;
use crate::cosim::messages::{Finish, FluidSampleSet, GrainStates};
use crate::cosim::protocol::Role;
use crate::cosim::topics::Topic;
use ros2_client::{qos::History, MessageTypeName, Name, Publisher, QosProfile, Subscription};
use std::time::{Duration, Instant};

/// Grain-state, sample and final-message topics as the DEM node sees them.
pub struct DemLink {
    /// `<ns>/hello` out.
    pub hello_out: Publisher<Hello>,
    /// `<ns>/hello` in (the fluid's).
    pub hello_in: Inbox<Hello>,
    /// `<ns>/grain_states`.
    pub states: Publisher<GrainStates>,
    /// `<ns>/fluid_samples`, whole steps.
    pub samples: StepInbox<FluidSampleSet>,
    /// `<ns>/finish`.
    pub finish: Publisher<Finish>,
    /// `/clock` (`rosgraph_msgs/msg/Clock`, global, not namespaced), the simulated time.
    pub clock: Publisher<crate::cosim::messages::RosClock>,
    /// `<ns>/checkpoint`, the DEM's checkpoints.
    pub checkpoint: Publisher<CheckpointPart>,
    /// Endpoint (declared last: readers and writers drop before their participant).
    pub endpoint: Endpoint,
}

/// The same topics as the fluid node sees them.
pub struct FluidLink {
    /// `<ns>/hello` out.
    pub hello_out: Publisher<Hello>,
    /// `<ns>/hello` in (the DEM's).
    pub hello_in: Inbox<Hello>,
    /// `<ns>/grain_states`, whole steps.
    pub states: StepInbox<GrainStates>,
    /// `<ns>/fluid_samples`.
    pub samples: Publisher<FluidSampleSet>,
    /// `<ns>/fluid_field`, every `field_every` steps.
    pub field: Publisher<crate::cosim::messages::FluidField>,
    /// `<ns>/finish`.
    pub finish: Inbox<Finish>,
    /// `<ns>/checkpoint`, the fluid's checkpoints.
    pub checkpoint: Publisher<CheckpointPart>,
    /// Endpoint (declared last: readers and writers drop before their participant).
    pub endpoint: Endpoint,
}

impl DemLink {
    /// Creates the DEM node's topics.
    pub fn new(config: TransportConfig) -> Result<Self, TransportError> {
        let mut e = Endpoint::new(config, "dumpsim_dem")?;
        Ok(Self {
            hello_out: e.publisher(Topic::Hello)?,
            hello_in: Inbox::new(e.subscription(Topic::Hello)?),
            states: e.publisher(Topic::GrainStates)?,
            samples: StepInbox::new(e.subscription(Topic::FluidSamples)?),
            finish: e.publisher(Topic::Finish)?,
            clock: e.clock_publisher()?,
            checkpoint: e.publisher(Topic::Checkpoint)?,
            endpoint: e,
        })
    }
}

impl FluidLink {
    /// Creates the fluid node's topics.
    pub fn new(config: TransportConfig) -> Result<Self, TransportError> {
        let mut e = Endpoint::new(config, "dumpsim_fluid")?;
        Ok(Self {
            hello_out: e.publisher(Topic::Hello)?,
            hello_in: Inbox::new(e.subscription(Topic::Hello)?),
            states: StepInbox::new(e.subscription(Topic::GrainStates)?),
            samples: e.publisher(Topic::FluidSamples)?,
            field: e.publisher(Topic::FluidField)?,
            finish: Inbox::new(e.subscription(Topic::Finish)?),
            checkpoint: e.publisher(Topic::Checkpoint)?,
            endpoint: e,
        })
    }
}

/// A link that greets its partner: the DEM's link greets the fluid node, the fluid's the DEM.
pub trait Greet {
    /// The role whose `Hello` this link waits for.
    const PARTNER: Role;
    /// The `Hello` writer and reader and the configuration of this link.
    fn hello_parts(&mut self) -> (&Publisher<Hello>, &mut Inbox<Hello>, &TransportConfig);
    /// [`handshake`] with [`Greet::PARTNER`]: returns the partner's `Hello`.
    fn handshake(
        &mut self,
        ours: &Hello,
        stop: &dyn Fn() -> bool,
    ) -> Result<Hello, TransportError> {
        let (out, inbox, config) = self.hello_parts();
        handshake(out, inbox, ours, Self::PARTNER, config, stop)
    }
}

impl Greet for DemLink {
    const PARTNER: Role = Role::Fluid;
    fn hello_parts(&mut self) -> (&Publisher<Hello>, &mut Inbox<Hello>, &TransportConfig) {
        (&self.hello_out, &mut self.hello_in, &self.endpoint.config)
    }
}

impl Greet for FluidLink {
    const PARTNER: Role = Role::Dem;
    fn hello_parts(&mut self) -> (&Publisher<Hello>, &mut Inbox<Hello>, &TransportConfig) {
        (&self.hello_out, &mut self.hello_in, &self.endpoint.config)
    }
}

/// Publishes `ours` every 100 ms until a Hello with role `want` arrives (and, with
/// `wait_for_recorder`, a recorder's), then checks it, publishes `ours` once more and returns; gives
/// up when `stop()` says so.
///
/// The topic is volatile, so a Hello written before a reader matched is lost to that reader. The
/// last Hello goes out after every awaited peer has been heard from, so that a recorder that
/// matched late still records this node's Hello (a node that stopped at its partner's first
/// Hello could otherwise be missing from the recording).
pub fn handshake(
    out: &Publisher<Hello>,
    inbox: &mut Inbox<Hello>,
    ours: &Hello,
    want: Role,
    config: &TransportConfig,
    stop: &dyn Fn() -> bool,
) -> Result<Hello, TransportError> {
    let start = Instant::now();
    let mut need_recorder = config.wait_for_recorder;
    let mut partner: Option<Hello> = None;
    let mut told = std::collections::BTreeSet::new();
    loop {
        if stop() {
            return Err(TransportError::Stopped);
        }
        // Each participant the security refused, as soon as that is final: a user (or a test)
        // waiting for a partner sees who tried to join.
        for r in super::security::definite_refusals() {
            if told.insert(r.participant.clone()) {
                tracing::warn!(
                    "DDS security: refused participant {} ({})",
                    r.participant,
                    r.reason
                );
            }
        }
        publish(out, Topic::Hello, ours.clone())?;
        let until = Instant::now() + Duration::from_millis(100);
        while let Some(h) = inbox.take_until(until) {
            if Role::of(&h) == Some(Role::Recorder) && need_recorder {
                crate::cosim::protocol::check_peer(&h, ours)?;
                tracing::info!("recorder matched");
                need_recorder = false;
            }
            if Role::of(&h) == Some(want) {
                crate::cosim::protocol::check_peer(&h, ours)?;
                partner = Some(h);
            }
            if partner.is_some() && !need_recorder {
                // Everyone is here: no need to wait out the window.
                break;
            }
        }
        if let Some(p) = partner.as_ref().filter(|_| !need_recorder) {
            publish(out, Topic::Hello, ours.clone())?;
            return Ok(p.clone());
        }
        if start.elapsed().as_secs_f64() > config.start_timeout {
            let peer = if partner.is_some() {
                Role::Recorder.label()
            } else {
                want.label()
            };
            return Err(TransportError::PeerSilent {
                peer,
                waited: start.elapsed().as_secs_f64(),
                last_step: "none (no handshake)".into(),
                domain: config.domain,
                namespace: config.namespace.clone(),
            });
        }
    }
}

/// Every topic of a run as the recorder sees them: all subscribed, nothing published but its own
/// `Hello` (role `recorder`), with one readiness poll over all of them.
pub struct RecorderLink {
    /// `<ns>/hello` out.
    pub hello_out: Publisher<Hello>,
    hello: Subscription<Hello>,
    states: Subscription<GrainStates>,
    samples: Subscription<FluidSampleSet>,
    field: Subscription<crate::cosim::messages::FluidField>,
    finish: Subscription<Finish>,
    checkpoint: Subscription<CheckpointPart>,
    clock: Subscription<crate::cosim::messages::RosClock>,
    /// The grain states and samples come in parts (contract version 3); the recorder records
    /// whole steps.
    steps: crate::record::StepAssembler,
    poll: Option<(rustdds::mio1::Poll, rustdds::mio1::Events)>,
    /// Endpoint (declared last: readers and writers drop before their participant).
    pub endpoint: Endpoint,
}

fn source_ns(info: &ros2_client::MessageInfo) -> Option<u64> {
    info.source_timestamp()
        .map(|t| t.to_nanos())
        .filter(|&n| n > 0)
        .map(|n| n as u64)
}

impl RecorderLink {
    /// Creates the recorder's subscriptions (reliable, the writers' depths; `/clock` best-effort
    /// like its writer).
    pub fn new(config: TransportConfig) -> Result<Self, TransportError> {
        use rustdds::mio1::{Events, Interest, Poll, Token};
        let mut e = Endpoint::new(config, "dumpsim_recorder")?;
        let n = Name::new("/", "clock").map_err(setup)?;
        let q = QosProfile::publisher_default()
            .reliability_best_effort()
            .history(History::KeepLast { depth: 32 });
        let ct = e
            .node
            .create_topic(&n, MessageTypeName::new("rosgraph_msgs", "Clock"), &q)
            .map_err(setup)?;
        let clock = e.node.create_subscription(&ct, Some(q)).map_err(setup)?;
        let mut link = Self {
            hello_out: e.publisher(Topic::Hello)?,
            hello: e.subscription(Topic::Hello)?,
            states: e.subscription(Topic::GrainStates)?,
            samples: e.subscription(Topic::FluidSamples)?,
            field: e.subscription(Topic::FluidField)?,
            finish: e.subscription(Topic::Finish)?,
            checkpoint: e.subscription(Topic::Checkpoint)?,
            clock,
            steps: Default::default(),
            poll: None,
            endpoint: e,
        };
        link.poll = Poll::new().ok().and_then(|p| {
            let r = p.registry();
            r.register(&mut link.hello, Token(0), Interest::READABLE)
                .ok()?;
            r.register(&mut link.states, Token(1), Interest::READABLE)
                .ok()?;
            r.register(&mut link.samples, Token(2), Interest::READABLE)
                .ok()?;
            r.register(&mut link.field, Token(3), Interest::READABLE)
                .ok()?;
            r.register(&mut link.finish, Token(4), Interest::READABLE)
                .ok()?;
            r.register(&mut link.clock, Token(5), Interest::READABLE)
                .ok()?;
            r.register(&mut link.checkpoint, Token(6), Interest::READABLE)
                .ok()?;
            Some((p, Events::with_capacity(16)))
        });
        Ok(link)
    }

    /// Hands every waiting message to `f` with its send time (ns, if the writer stamped it);
    /// waits up to `timeout` when none is waiting. Returns how many were handed over.
    pub fn drain(
        &mut self,
        timeout: Duration,
        f: &mut dyn FnMut(crate::record::Recorded, Option<u64>),
    ) -> usize {
        use crate::record::Recorded;
        let mut n = 0;
        for round in 0..2 {
            loop {
                let before = n;
                macro_rules! take {
                    ($sub:expr, $wrap:expr) => {
                        match $sub.take() {
                            Ok(Some((m, info))) => {
                                n += 1;
                                match self.steps.push($wrap(m)) {
                                    Ok(Some(r)) => f(r, source_ns(&info)),
                                    Ok(None) => {}
                                    Err(e) => tracing::warn!("refused a part: {e}"),
                                }
                            }
                            Ok(None) => {}
                            Err(e) => {
                                tracing::warn!("dropped a sample that could not be read: {e:?}")
                            }
                        }
                    };
                }
                take!(self.hello, Recorded::Hello);
                take!(self.states, Recorded::GrainStates);
                take!(self.samples, Recorded::FluidSamples);
                take!(self.field, Recorded::FluidField);
                take!(self.finish, Recorded::Finish);
                take!(self.clock, Recorded::Clock);
                take!(self.checkpoint, Recorded::Checkpoint);
                if n == before {
                    break;
                }
            }
            if n > 0 || round == 1 {
                break;
            }
            match self.poll.as_mut() {
                Some((p, ev)) => {
                    let _ = p.poll(ev, Some(timeout));
                }
                None => std::thread::sleep(timeout.min(Duration::from_millis(5))),
            }
        }
        n
    }
}
