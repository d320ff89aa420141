//! The DEM and fluid as separate ROS 2 nodes, each running its side of the lockstep protocol of
//! [`crate::cosim::protocol`] over the topics of [`crate::transport`]. Each node performs exactly the
//! operations of the in-process driver ([`crate::cosim::driver::run_released`]) for its side, in the
//! same order, so a serial multi-process run ends bit for bit where the in-process run ends.
//!
//! Start-up: the DEM fills and settles the load, then both nodes exchange `Hello` (contract version and
//! scenario digest must agree). Steps: the DEM publishes the grain states of step k (in parts of at
//! most 900 grains, contract version 3; each side puts the other's parts together) and re-sends them
//! (with its `Hello`) every 250 ms until the samples of step k arrive; the fluid answers a repeated
//! step with the samples it already computed. End: the DEM publishes its last states, waits for their
//! samples, then publishes `Finish` until the fluid acknowledges with a `Hello` of role `fluid-done`.
//! A partner silent for `step_timeout` seconds stops the node with an error naming it and the last
//! completed step.
//!
//! One file per node: [`dem`], [`fluid`], [`recorder`], [`replay`] (a recording fed to a fluid
//! node); this file holds what they share (errors, outcomes, the partner watch).

use crate::cosim::driver::CoupledError;
use crate::cosim::protocol::{ProtocolError, Role};
use crate::scenario::barge::{DumpError, DumpOutcome, FillReport};
use crate::transport::{Hello, TransportConfig, TransportError};
use serde::{Deserialize, Serialize};

mod dem;
mod fluid;
mod recorder;
mod replay;

pub use dem::{run_dem_node, run_dem_node3, run_dem_node_watched};
pub use fluid::{run_fluid_node, run_fluid_node3};
pub use recorder::{run_recorder_node, RecorderOptions};
pub use replay::{feed_fluid_node, FeedReport};

/// Fault injection for the tests of `dumpsim run --resume`: when the environment sets
/// `DUMPSIM_KILL_<ROLE>_AT_STEP=K` (ROLE `DEM`, `FLUID` or `RECORDER`), the node of that role
/// sends itself SIGKILL once it reaches coupling step K — no clean-up, no flushed file, as when
/// the machine kills it — at a point that does not depend on timing.
pub(crate) fn kill_point(role: Role, step: u64) {
    const NAMES: [&str; 3] = [
        "DUMPSIM_KILL_DEM_AT_STEP",
        "DUMPSIM_KILL_FLUID_AT_STEP",
        "DUMPSIM_KILL_RECORDER_AT_STEP",
    ];
    // Read once: this is asked at every coupling step.
    static AT: std::sync::OnceLock<[Option<u64>; 3]> = std::sync::OnceLock::new();
    let at =
        AT.get_or_init(|| NAMES.map(|n| std::env::var(n).ok().and_then(|v| v.trim().parse().ok())));
    let k = match role {
        Role::Dem => 0,
        Role::Fluid | Role::FluidDone => 1,
        Role::Recorder => 2,
    };
    if at[k].is_some_and(|at| step >= at) {
        tracing::warn!("{}: killing this node at step {step}", NAMES[k]);
        // SAFETY: kill(2) on this process with a valid signal number has no memory effects.
        unsafe {
            libc::kill(libc::getpid(), libc::SIGKILL);
        }
    }
}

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
    /// The DEM node stopped on request during the dump, with what it had computed until then.
    #[error("stopped on request after step {step}")]
    Stopped {
        /// The last coupling step sent.
        step: u64,
        /// The run up to the stop (its end reason `failed`).
        partial: Box<DemNodeOutcome>,
    },
    /// The 3D DEM node stopped on request during the dump, with what it had computed until then.
    #[error("stopped on request after step {step}")]
    Stopped3 {
        /// The last coupling step sent.
        step: u64,
        /// The run up to the stop (its end reason `failed`).
        partial: Box<DemNodeOutcome<crate::cosim::dump3::Dump3Outcome>>,
    },
}

pub use crate::cosim::messages::{RosClock, RosTime};

/// What the DEM node reports (`O`: the dump's outcome, [`DumpOutcome`] in 2D,
/// [`crate::cosim::dump3::Dump3Outcome`] in 3D).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DemNodeOutcome<O = DumpOutcome> {
    /// How the load settled in the closed barge before the release.
    pub fill: FillReport,
    /// The dump after the release: deposit, front speed, time series, digest.
    pub dump: O,
    /// Coupling intervals.
    pub intervals: u64,
    /// DEM sub-steps per interval.
    pub substeps: u64,
    /// Wall time spent advancing the DEM (s).
    pub compute_s: f64,
    /// Wall time spent waiting for the fluid's samples (s).
    pub wait_s: f64,
    /// Wall time of the fill, the load settling in the closed barge (s; 0 in reports written
    /// before it was kept).
    #[serde(default)]
    pub fill_s: f64,
}

/// What the fluid node reports.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FluidNodeOutcome {
    /// Grain-state steps answered with samples (repeats not counted).
    pub steps: u64,
    /// Steps, solver iterations, grid and digest of the fluid.
    #[serde(flatten)]
    pub report: crate::cosim::driver::FluidReport,
    /// Wall time spent depositing, advancing and sampling (s).
    pub compute_s: f64,
    /// Wall time from taking each step's grain states to publishing its samples (s): what the DEM
    /// waits for in the serial exchange, the exchange itself aside.
    #[serde(default)]
    pub answer_s: f64,
}

pub(super) fn silent(peer: Role, waited: f64, last: Option<u64>, c: &TransportConfig) -> NodeError {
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
    /// The samples of step `step` arrived whole, or a part of them was refused, while the DEM
    /// waited for step `expected`; `verdict` is `Ok` for an accepted answer or an ignored repeat,
    /// `Err` with the reason it was refused.
    fn samples(&mut self, _expected: u64, _step: u64, _verdict: &Result<(), ProtocolError>) {}
    /// The partner acknowledged the final message.
    fn acknowledged(&mut self) {}
}

/// Watches nothing.
pub struct NoWatch;
impl PartnerWatch for NoWatch {}
