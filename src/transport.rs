//! The only module that touches DDS: participant and node set-up, topics, QoS, and the bridge that
//! moves the exchange messages between the protocol of [`crate::cosim::protocol`] and the network.
//!
//! * Discovery is bound to loopback (`127.0.0.1`) unless the user asks for more: the `--discovery`
//!   flag, or the ROS conventions `ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET|LOCALHOST|OFF` and legacy
//!   `ROS_LOCALHOST_ONLY=1`. `ROS_DOMAIN_ID` picks the domain (default 0).
//! * Topics live under a namespace (default `/dumpsim`) so that two runs on one domain do not mix:
//!   `<ns>/hello`, `<ns>/grain_states`, `<ns>/fluid_samples`, `<ns>/finish`, and every N steps
//!   `<ns>/fluid_field`, types `dumpsim_msgs/msg/*`;
//!   the DEM also publishes the simulated time on the global `/clock` (`rosgraph_msgs/msg/Clock`).
//!   No spinner runs, so ros2-client's own `/clock` reader (typed `builtin_interfaces/Time`) is never
//!   created and the type clash noted in PITFALLS.md does not arise.
//! * QoS: reliable, volatile, keep-last 32 on both writers and readers (a reader's default is
//!   best-effort depth 1, which would lose samples under load).
//! * Matching is not delivery: the DEM re-sends the grain states of a step until the samples of that
//!   step arrive, and the fluid answers a repeated step with the samples it already computed; the
//!   protocol ignores the duplicates, so nothing is applied twice.

pub use crate::cosim::messages::Hello;
use crate::cosim::messages::{Finish, FluidSampleSet, GrainStates};
use crate::cosim::protocol::Role;
use crate::cosim::topics::Topic;
use ros2_client::{
    qos::{Durability, History, WhenFull},
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use serde::{Deserialize, Serialize};
use std::net::{IpAddr, Ipv4Addr};
use std::time::{Duration, Instant};

/// Errors of the transport.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// DDS set-up failed.
    #[error("cannot set up DDS: {0}")]
    Setup(String),
    /// A bad environment value.
    #[error("{name}={value}: {allowed}")]
    Env {
        /// Variable.
        name: &'static str,
        /// Value.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// Publishing failed.
    #[error("cannot publish on {topic}: {message}")]
    Publish {
        /// Topic.
        topic: &'static str,
        /// Cause.
        message: String,
    },
    /// The partner did not answer in time.
    #[error("{peer} node silent for {waited:.1} s (last step completed: {last_step}); is it running on ROS_DOMAIN_ID {domain}, namespace {namespace}?")]
    PeerSilent {
        /// Which peer.
        peer: &'static str,
        /// Seconds waited.
        waited: f64,
        /// Last completed step, or "none".
        last_step: String,
        /// Domain.
        domain: u16,
        /// Namespace.
        namespace: String,
    },
    /// Stopped on request (Ctrl-C or SIGTERM) before the partner appeared.
    #[error("stopped on request while waiting for the partner")]
    Stopped,
    /// The peer cannot be partnered (contract version, scenario).
    #[error(transparent)]
    Peer(#[from] crate::cosim::protocol::PeerError),
}

/// How far discovery reaches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Discovery {
    /// Loopback only (the default).
    Localhost,
    /// Every interface (multicast on the local subnet).
    Subnet,
}

impl crate::scenario::Choice for Discovery {
    const NAMES: &'static [(&'static str, Self)] =
        &[("localhost", Self::Localhost), ("subnet", Self::Subnet)];
}

/// Where a node talks.
#[derive(Debug, Clone, PartialEq)]
pub struct TransportConfig {
    /// DDS domain.
    pub domain: u16,
    /// Topic namespace, e.g. `/dumpsim`.
    pub namespace: String,
    /// Discovery range.
    pub discovery: Discovery,
    /// How long to wait for the partner during the run (s).
    pub step_timeout: f64,
    /// How long to wait for the partner to appear (s).
    pub start_timeout: f64,
    /// The fluid publishes its field every this many coupling steps (0: never).
    pub field_every: u64,
    /// The DEM waits for a recorder's `Hello` (role `recorder`) before step 0, so that the
    /// recording starts at the first step.
    pub wait_for_recorder: bool,
}

impl TransportConfig {
    /// From the flags, falling back on `ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE` and
    /// `ROS_LOCALHOST_ONLY`.
    pub fn from_env(namespace: &str, discovery: Option<Discovery>) -> Result<Self, TransportError> {
        let domain = match std::env::var("ROS_DOMAIN_ID") {
            Ok(v) if !v.trim().is_empty() => v
                .trim()
                .parse::<u16>()
                .ok()
                .filter(|d| *d <= 232)
                .ok_or(TransportError::Env {
                    name: "ROS_DOMAIN_ID",
                    value: v.clone(),
                    allowed: "must be an integer from 0 to 232",
                })?,
            _ => 0,
        };
        let discovery = match discovery {
            Some(d) => d,
            None => match std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE")
                .ok()
                .as_deref()
                .map(str::trim)
            {
                Some("SUBNET") => Discovery::Subnet,
                Some("LOCALHOST") | Some("OFF") | Some("") | None => Discovery::Localhost,
                Some(other) => {
                    return Err(TransportError::Env {
                        name: "ROS_AUTOMATIC_DISCOVERY_RANGE",
                        value: other.to_string(),
                        allowed: "must be SUBNET, LOCALHOST or OFF",
                    })
                }
            },
        };
        let discovery = if std::env::var("ROS_LOCALHOST_ONLY").ok().as_deref() == Some("1") {
            Discovery::Localhost
        } else {
            discovery
        };
        let ns = if namespace.starts_with('/') {
            namespace.to_string()
        } else {
            format!("/{namespace}")
        };
        Ok(Self {
            domain,
            namespace: ns,
            discovery,
            step_timeout: 5.0,
            start_timeout: 60.0,
            field_every: 20,
            wait_for_recorder: false,
        })
    }
}

fn qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_secs(2)))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 32 })
}

/// A DDS participant, context and node bound as configured.
pub struct Endpoint {
    /// Configuration.
    pub config: TransportConfig,
    // Fields drop in order: the node before the context that owns the participant.
    node: Node,
    _context: Context,
}

fn setup<E: std::fmt::Debug>(e: E) -> TransportError {
    TransportError::Setup(format!("{e:?}"))
}

impl Endpoint {
    /// Creates the participant (loopback-only unless configured otherwise) and a node `name`.
    pub fn new(config: TransportConfig, name: &str) -> Result<Self, TransportError> {
        let mut b = rustdds::DomainParticipantBuilder::new(config.domain);
        if config.discovery == Discovery::Localhost {
            b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        let dp = b.build().map_err(setup)?;
        let context = Context::from_domain_participant(dp).map_err(setup)?;
        let node = context
            .new_node(
                NodeName::new(&config.namespace, name).map_err(setup)?,
                NodeOptions::new(),
            )
            .map_err(setup)?;
        Ok(Self {
            config,
            node,
            _context: context,
        })
    }

    fn topic(&mut self, topic: Topic) -> Result<rustdds::Topic, TransportError> {
        let n = Name::new(&self.config.namespace, topic.short_name()).map_err(setup)?;
        self.node
            .create_topic(
                &n,
                MessageTypeName::new("dumpsim_msgs", topic.type_short_name()),
                &qos(),
            )
            .map_err(setup)
    }

    /// A reliable publisher on `<ns>/name` of type `dumpsim_msgs/msg/ty`.
    pub fn publisher<M: Serialize>(
        &mut self,
        topic: Topic,
    ) -> Result<Publisher<M>, TransportError> {
        let t = self.topic(topic)?;
        self.node.create_publisher(&t, Some(qos())).map_err(setup)
    }

    /// A publisher on the global `/clock` topic (`rosgraph_msgs/msg/Clock`).
    pub fn clock_publisher(
        &mut self,
    ) -> Result<Publisher<crate::cosim::messages::RosClock>, TransportError> {
        let n = Name::new("/", "clock").map_err(setup)?;
        let q = QosProfile::publisher_default()
            .reliability_best_effort()
            .history(History::KeepLast { depth: 1 });
        let t = self
            .node
            .create_topic(&n, MessageTypeName::new("rosgraph_msgs", "Clock"), &q)
            .map_err(setup)?;
        self.node.create_publisher(&t, Some(q)).map_err(setup)
    }

    /// A reliable subscription on `<ns>/name` of type `dumpsim_msgs/msg/ty`.
    pub fn subscription<M: 'static + for<'de> Deserialize<'de>>(
        &mut self,
        topic: Topic,
    ) -> Result<Subscription<M>, TransportError> {
        let t = self.topic(topic)?;
        self.node
            .create_subscription(&t, Some(qos()))
            .map_err(setup)
    }
}

/// A subscription with a readiness poll: waits block in the kernel instead of spinning, so a node
/// waiting for its partner leaves the CPU to it.
pub struct Inbox<M: 'static> {
    sub: Subscription<M>,
    poll: Option<(rustdds::mio1::Poll, rustdds::mio1::Events)>,
}

impl<M: 'static + for<'de> Deserialize<'de>> Inbox<M> {
    /// Wraps a subscription; falls back to short sleeps if it cannot be registered for readiness.
    pub fn new(mut sub: Subscription<M>) -> Self {
        use rustdds::mio1::{Events, Interest, Poll, Token};
        let poll = Poll::new().ok().and_then(|p| {
            p.registry()
                .register(&mut sub, Token(0), Interest::READABLE)
                .ok()?;
            Some((p, Events::with_capacity(4)))
        });
        Self { sub, poll }
    }

    /// Takes the next message, waiting until `deadline`; `None` on time-out.
    pub fn take_until(&mut self, deadline: Instant) -> Option<M> {
        loop {
            match self.sub.take() {
                Ok(Some((m, _))) => return Some(m),
                Ok(None) => {}
                Err(e) => tracing::warn!("dropped a sample that could not be read: {e:?}"),
            }
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            let wait = (deadline - now).min(Duration::from_millis(20));
            match self.poll.as_mut() {
                Some((p, ev)) => {
                    let _ = p.poll(ev, Some(wait));
                }
                None => std::thread::sleep(Duration::from_micros(50).min(wait)),
            }
        }
    }
}

/// Publishes, naming the topic in the error.
pub fn publish<M: Serialize>(p: &Publisher<M>, topic: Topic, m: M) -> Result<(), TransportError> {
    p.publish(m).map_err(|e| TransportError::Publish {
        topic: topic.short_name(),
        message: e.to_string(),
    })
}

/// Grain-state, sample and final-message topics as the DEM node sees them.
pub struct DemLink {
    /// `<ns>/hello` out.
    pub hello_out: Publisher<Hello>,
    /// `<ns>/hello` in (the fluid's).
    pub hello_in: Inbox<Hello>,
    /// `<ns>/grain_states`.
    pub states: Publisher<GrainStates>,
    /// `<ns>/fluid_samples`.
    pub samples: Inbox<FluidSampleSet>,
    /// `<ns>/finish`.
    pub finish: Publisher<Finish>,
    /// `/clock` (`rosgraph_msgs/msg/Clock`, global, not namespaced), the simulated time.
    pub clock: Publisher<crate::cosim::messages::RosClock>,
    /// Endpoint (declared last: readers and writers drop before their participant).
    pub endpoint: Endpoint,
}

/// The same topics as the fluid node sees them.
pub struct FluidLink {
    /// `<ns>/hello` out.
    pub hello_out: Publisher<Hello>,
    /// `<ns>/hello` in (the DEM's).
    pub hello_in: Inbox<Hello>,
    /// `<ns>/grain_states`.
    pub states: Inbox<GrainStates>,
    /// `<ns>/fluid_samples`.
    pub samples: Publisher<FluidSampleSet>,
    /// `<ns>/fluid_field`, every `field_every` steps.
    pub field: Publisher<crate::cosim::messages::FluidField>,
    /// `<ns>/finish`.
    pub finish: Inbox<Finish>,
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
            samples: Inbox::new(e.subscription(Topic::FluidSamples)?),
            finish: e.publisher(Topic::Finish)?,
            clock: e.clock_publisher()?,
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
            states: Inbox::new(e.subscription(Topic::GrainStates)?),
            samples: e.publisher(Topic::FluidSamples)?,
            field: e.publisher(Topic::FluidField)?,
            finish: Inbox::new(e.subscription(Topic::Finish)?),
            endpoint: e,
        })
    }
}

/// Publishes `ours` every 100 ms until a Hello with role `want` arrives (and, for the DEM with
/// `wait_for_recorder`, a recorder's), then checks it; gives up when `stop()` says so.
pub fn handshake(
    out: &Publisher<Hello>,
    inbox: &mut Inbox<Hello>,
    ours: &Hello,
    want: Role,
    config: &TransportConfig,
    stop: &dyn Fn() -> bool,
) -> Result<Hello, TransportError> {
    let start = Instant::now();
    let mut need_recorder = config.wait_for_recorder && want == Role::Fluid;
    let mut partner: Option<Hello> = None;
    loop {
        if stop() {
            return Err(TransportError::Stopped);
        }
        publish(out, Topic::Hello, ours.clone())?;
        let until = Instant::now() + Duration::from_millis(100);
        while let Some(h) = inbox.take_until(until) {
            if Role::of(&h) == Some(Role::Recorder) && need_recorder {
                check_peer(&h, ours)?;
                tracing::info!("recorder matched");
                need_recorder = false;
            }
            if Role::of(&h) != Some(want) {
                continue;
            }
            check_peer(&h, ours)?;
            partner = Some(h);
        }
        if let Some(p) = partner.as_ref().filter(|_| !need_recorder) {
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

/// Refuses a peer of another contract version or scenario ([`crate::cosim::protocol::check_peer`]).
pub fn check_peer(h: &Hello, ours: &Hello) -> Result<(), TransportError> {
    Ok(crate::cosim::protocol::check_peer(h, ours)?)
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
    clock: Subscription<crate::cosim::messages::RosClock>,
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
    /// Creates the recorder's subscriptions (reliable keep-last 32 like the writers; `/clock`
    /// best-effort like its writer).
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
            clock,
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
                                if let Some(r) = $wrap(m) {
                                    f(r, source_ns(&info));
                                }
                            }
                            Ok(None) => {}
                            Err(e) => {
                                tracing::warn!("dropped a sample that could not be read: {e:?}")
                            }
                        }
                    };
                }
                take!(self.hello, |m| Some(Recorded::Hello(m)));
                take!(self.states, |m| Some(Recorded::GrainStates(m)));
                take!(self.samples, |m| Some(Recorded::FluidSamples(m)));
                take!(self.field, |m| Some(Recorded::FluidField(m)));
                take!(self.finish, |m| Some(Recorded::Finish(m)));
                take!(self.clock, |m| Some(Recorded::Clock(m)));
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
