//! Where a node talks: DDS domain, topic namespace, discovery range (loopback unless asked), and
//! the time-outs, from flags and the ROS environment variables.

use super::TransportError;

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
    /// Which interfaces DDS discovery uses (loopback unless asked).
    pub discovery: Discovery,
    /// How long to wait for the partner during the run (s).
    pub step_timeout: f64,
    /// How long to wait for the partner to appear (s).
    pub start_timeout: f64,
    /// The fluid publishes its field every this many coupling steps (0: never).
    pub field_every: u64,
    /// The handshake also waits for a recorder's `Hello` (role `recorder`): the DEM's before step 0,
    /// so that the recording starts at the first step; the fluid's so that its own `Hello` is
    /// recorded.
    pub wait_for_recorder: bool,
    /// DDS Security (SROS2 keystore and enclave); `None`: off.
    pub security: Option<super::Security>,
    /// Each node publishes a checkpoint of its side on `<ns>/checkpoint` every this many coupling
    /// steps (0: never; [`crate::cosim::checkpoint`]).
    pub checkpoint_every: u64,
}

impl TransportConfig {
    /// From the flags, falling back on `ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE`,
    /// `ROS_LOCALHOST_ONLY` and the `ROS_SECURITY_*` variables (see [`super::Security::resolve`];
    /// [`Self::secured`] applies the `--keystore` and `--enclave` flags).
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
            checkpoint_every: 0,
            security: super::Security::resolve(None, None)?,
        })
    }

    /// Whether a step's grain states and fluid samples travel in parts of
    /// [`crate::cosim::messages::PART_GRAINS`] grains with the writers' 10 ms heartbeat (contract
    /// version 3): on loopback discovery, where every datagram goes over 127.0.0.1 (MTU 65,536)
    /// and a part is one unfragmented datagram. With a wider range a step goes whole, keep-last 32,
    /// RustDDS's own heartbeat: over a 1,500-byte MTU RustDDS fragments every part anyway, and
    /// parts measured worse there than whole steps (README, "The nodes").
    pub fn parted(&self) -> bool {
        self.discovery == Discovery::Localhost
    }

    /// The most grains in one grain-states or samples message ([`Self::parted`]): a part of
    /// `per` grains (the message's [`crate::cosim::messages::GrainStates::part_size`]), or the
    /// whole step.
    pub fn part_grains(&self, per: usize) -> usize {
        if self.parted() {
            per
        } else {
            usize::MAX
        }
    }

    /// Applies the `--keystore` / `--enclave` flags: a keystore given turns security on (enforced);
    /// an enclave alone renames the enclave of security set by the environment
    /// ([`super::Security::resolve`]).
    pub fn secured(
        mut self,
        keystore: Option<&std::path::Path>,
        enclave: Option<&str>,
    ) -> Result<Self, TransportError> {
        self.security = super::Security::resolve(keystore, enclave)?;
        Ok(self)
    }
}
