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
//!   created, and the clash of its type with ROS 2's `rosgraph_msgs/msg/Clock` does not arise.
//! * QoS: reliable, volatile, keep-last 32 on both writers and readers (a reader's default is
//!   best-effort depth 1, which would lose samples under load). With loopback discovery the grain
//!   states and fluid samples travel in parts of at most 900 grains (contract version 3), with
//!   keep-last 512 and, on their writers, manual-by-topic liveliness with a 30 ms lease, which makes
//!   RustDDS heartbeat every 10 ms instead of every second, so that a lost part is repaired within
//!   milliseconds ([`crate::cosim::topics::Topic::history_depth`]); with a wider range they go whole
//!   ([`TransportConfig::parted`]). [`StepInbox`] puts each step back together.
//! * Matching is not delivery: the DEM re-sends the grain states of a step until the samples of that
//!   step arrive, and the fluid answers a repeated step with the samples it already computed; the
//!   protocol ignores the duplicates, so nothing is applied twice.
//!
//! * DDS Security (SROS2) when a keystore is given: `--keystore DIR` or `ROS_SECURITY_ENABLE` /
//!   `ROS_SECURITY_KEYSTORE`; each node uses the enclave `/dumpsim/<role>` of the keystore
//!   ([`Security`]), and [`keystore::create`] writes one.
//!
//! Files: [`config`] (domain, namespace, discovery), [`endpoint`] (participant, QoS, inbox),
//! [`links`] (each role's topics and the handshake), [`security`] (keystore and enclave of a
//! node, refusals), [`keystore`] (creating a keystore).

pub use crate::cosim::messages::Hello;

mod config;
mod endpoint;
pub mod keystore;
mod links;
mod security;

pub use config::{Discovery, TransportConfig};
use endpoint::setup;
pub use endpoint::{publish, publish_parts, Endpoint, Inbox, StepInbox};
pub use links::{handshake, DemLink, FluidLink, Greet, RecorderLink};
pub use security::{
    is_noise, refusal_report, refusals, unprotected_dropped, Refusal, RefusalLayer, Security,
    Strategy, ENCLAVE_FILES, NOISE,
};

/// Errors of the transport.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// DDS set-up failed.
    #[error("cannot set up DDS: {0}")]
    Setup(String),
    /// A bad environment value.
    #[error("{name}={value}: {allowed}")]
    Env {
        /// The environment variable.
        name: &'static str,
        /// Its value as set.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// DDS Security cannot be set up as asked (keystore, enclave).
    #[error("DDS security: {0}")]
    Security(String),
    /// Publishing failed.
    #[error("cannot publish on {topic}: {message}")]
    Publish {
        /// Topic name without the namespace.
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
        /// The ROS_DOMAIN_ID the node listens on.
        domain: u16,
        /// The topic namespace the node listens under.
        namespace: String,
    },
    /// Stopped on request (Ctrl-C or SIGTERM) before the partner appeared.
    #[error("stopped on request while waiting for the partner")]
    Stopped,
    /// The peer cannot be partnered (contract version, scenario).
    #[error(transparent)]
    Peer(#[from] crate::cosim::protocol::PeerError),
}
