//! One node's DDS participant (bound to the discovery range, secured when a keystore is given), its topics with the run's QoS, and
//! the inbox that waits for a message without spinning.

use super::{Discovery, TransportConfig, TransportError};
use crate::cosim::messages::{Assembler, MessageError, Parted};
use crate::cosim::topics::Topic;
use ros2_client::{
    qos::{Durability, History, WhenFull},
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use serde::{Deserialize, Serialize};
use std::net::{IpAddr, Ipv4Addr};
use std::time::{Duration, Instant};

/// Reliable, volatile, keep-last [`Topic::history_depth`] (`parted`:
/// [`TransportConfig::parted`]).
fn qos(topic: Topic, parted: bool) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_secs(2)))
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: topic.history_depth(parted),
        })
}

/// A writer's QoS: [`qos`], with the liveliness lease of [`Topic::liveliness_lease_ms`] (the
/// parted topics in parts: a 10 ms heartbeat, so a lost part is repaired within milliseconds).
fn writer_qos(topic: Topic, parted: bool) -> QosProfile {
    match topic.liveliness_lease_ms(parted) {
        Some(ms) => qos(topic, parted)
            .liveliness(ros2_client::qos::Liveliness::ManualByTopic)
            .liveliness_lease(Some(Duration::from_millis(ms))),
        None => qos(topic, parted),
    }
}

/// A DDS participant, context and node bound as configured.
pub struct Endpoint {
    /// Domain, namespace, discovery range and time-outs of this node.
    pub config: TransportConfig,
    // Fields drop in order: the authentication watcher, then the node, then the context that owns
    // the participant.
    _auth: Option<super::security::AuthWatch>,
    pub(super) node: Node,
    _context: Context,
}

pub(super) fn setup<E: std::fmt::Debug>(e: E) -> TransportError {
    TransportError::Setup(format!("{e:?}"))
}

impl Endpoint {
    /// Creates the participant (loopback-only unless configured otherwise) and a node `name`.
    pub fn new(config: TransportConfig, name: &str) -> Result<Self, TransportError> {
        let mut b = rustdds::DomainParticipantBuilder::new(config.domain);
        if config.discovery == Discovery::Localhost {
            b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        let secured = match &config.security {
            Some(s) => s.files(name)?,
            None => None,
        };
        let is_secured = secured.is_some();
        if let Some(files) = secured {
            b = b.builtin_security(files);
        }
        let dp = b.build().map_err(setup)?;
        let auth = is_secured.then(|| super::security::AuthWatch::start(dp.status_listener()));
        let context = Context::from_domain_participant(dp).map_err(setup)?;
        let node = context
            .new_node(
                NodeName::new(&config.namespace, name).map_err(setup)?,
                NodeOptions::new(),
            )
            .map_err(setup)?;
        Ok(Self {
            config,
            _auth: auth,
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
                &qos(topic, self.config.parted()),
            )
            .map_err(setup)
    }

    /// A reliable publisher on `<ns>/name` of type `dumpsim_msgs/msg/ty`.
    pub fn publisher<M: Serialize>(
        &mut self,
        topic: Topic,
    ) -> Result<Publisher<M>, TransportError> {
        let t = self.topic(topic)?;
        self.node
            .create_publisher(&t, Some(writer_qos(topic, self.config.parted())))
            .map_err(setup)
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
            .create_subscription(&t, Some(qos(topic, self.config.parted())))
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

/// An [`Inbox`] of a parted topic (contract version 3: grain states or fluid samples in parts):
/// hands out whole steps, put together by an [`Assembler`].
pub struct StepInbox<M: 'static> {
    inbox: Inbox<M>,
    assembler: Assembler<M>,
}

impl<M: 'static + Parted + for<'de> Deserialize<'de>> StepInbox<M> {
    /// Wraps a subscription.
    pub fn new(sub: Subscription<M>) -> Self {
        Self {
            inbox: Inbox::new(sub),
            assembler: Assembler::new(),
        }
    }

    /// Takes parts until one completes a step (its whole message) or is refused (its step and
    /// why), waiting until `deadline`; `None` on time-out.
    pub fn take_until(&mut self, deadline: Instant) -> Option<Result<M, (u64, MessageError)>> {
        loop {
            let part = self.inbox.take_until(deadline)?;
            let step = part.step();
            match self.assembler.push(part) {
                Ok(Some(whole)) => return Some(Ok(whole)),
                Ok(None) => {}
                Err(e) => return Some(Err((step, e))),
            }
        }
    }
}

/// Publishes the parts of one step in order, naming the topic in the error.
pub fn publish_parts<M: Serialize>(
    p: &Publisher<M>,
    topic: Topic,
    parts: Vec<M>,
) -> Result<(), TransportError> {
    parts.into_iter().try_for_each(|m| publish(p, topic, m))
}

/// Publishes, naming the topic in the error.
pub fn publish<M: Serialize>(p: &Publisher<M>, topic: Topic, m: M) -> Result<(), TransportError> {
    p.publish(m).map_err(|e| TransportError::Publish {
        topic: topic.short_name(),
        message: e.to_string(),
    })
}
