//! Recordings: the messages of a run in one MCAP file laid out the way rosbag2 writes them, and a
//! streaming reader for them.
//!
//! Layout (MCAP spec, "ros2" profile; rosbag2_storage_mcap):
//! * header profile `ros2`; one schema per message type, named `pkg/msg/Type`, encoding `ros2msg`,
//!   whose text is the `.msg` definition followed, for each nested type, by a line of 80 `=`, a line
//!   `MSG: pkg/Type` and that type's definition;
//! * one channel per topic, message encoding `cdr`, metadata `offered_qos_profiles` (a YAML list,
//!   enums as strings, as rosbag2 metadata version 9 writes them);
//! * message data: CDR with its 4-byte encapsulation header ([`crate::cosim::wire`]); `log_time` is
//!   when the recorder received the message and `publish_time` when it was sent (ns since the Unix
//!   epoch); `sequence` counts per channel;
//! * chunks compressed with zstd; each chunk is written whole (no seeking back), so a file whose
//!   writer was killed is readable up to its last complete chunk;
//! * an attachment `scenario.toml` (the scenario run, so that the file explains itself) and a
//!   metadata record `dumpsim` (scenario name and digest, contract version, decimation) at the start;
//!   at the end a metadata record `rosbag2` whose key `serialized_metadata` holds the bag information
//!   YAML (version 9, storage `mcap`, counts, start and duration), as `ros2 bag info` reads it.
//!
//! Decimation keeps every N-th message of a topic (repeats not counted: for the grain states and
//! samples, every N-th step) and always the last one seen, so a recording ends on the final state.

pub mod read;
pub mod recover;
pub mod write;

use crate::cosim::checkpoint::CheckpointPart;
use crate::cosim::messages::{
    decode_fluid_field, decode_fluid_samples, decode_grain_states, Assembler, Finish, FluidField,
    FluidSampleSet, GrainStates, Hello, MessageError, RosClock,
};
pub use crate::cosim::topics::{with_dependencies, Topic};
use crate::cosim::wire::{WireError, WireMessage};

pub use read::{ReadError, ReadItem, RecordingReader};
pub use write::{Decimation, McapRecorder, RecordError, RecordingSummary, ResumedFrom};

/// A decoded message of a recording or of a live run.
// The grain states are 18 vector headers (440 bytes) whose data is on the heap already; a box would
// add an allocation per message and save only the copy of the headers.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Recorded {
    /// Handshake.
    Hello(Hello),
    /// The grains of one coupling step (positions, velocities, forces).
    GrainStates(GrainStates),
    /// Fluid samples at the grains.
    FluidSamples(FluidSampleSet),
    /// The fluid field.
    FluidField(FluidField),
    /// The end of the run.
    Finish(Finish),
    /// Simulated time.
    Clock(RosClock),
    /// A part of a checkpoint.
    Checkpoint(CheckpointPart),
}

impl Recorded {
    /// Its topic.
    pub fn topic(&self) -> Topic {
        match self {
            Recorded::Hello(_) => Topic::Hello,
            Recorded::GrainStates(_) => Topic::GrainStates,
            Recorded::FluidSamples(_) => Topic::FluidSamples,
            Recorded::FluidField(_) => Topic::FluidField,
            Recorded::Finish(_) => Topic::Finish,
            Recorded::Clock(_) => Topic::Clock,
            Recorded::Checkpoint(_) => Topic::Checkpoint,
        }
    }

    /// The coupling step it belongs to, if it has one.
    pub fn step(&self) -> Option<u64> {
        match self {
            Recorded::GrainStates(m) => Some(m.step),
            Recorded::FluidSamples(m) => Some(m.step),
            Recorded::FluidField(m) => Some(m.step),
            Recorded::Finish(m) => Some(m.step),
            // Parts of a checkpoint share its step: not a step of their own (never a resend).
            Recorded::Hello(_) | Recorded::Clock(_) | Recorded::Checkpoint(_) => None,
        }
    }

    /// The simulated time the message carries (s); `None` for `Hello`.
    pub fn sim_time(&self) -> Option<f64> {
        match self {
            Recorded::GrainStates(m) => Some(m.time),
            Recorded::FluidSamples(m) => Some(m.time),
            Recorded::FluidField(m) => Some(m.time),
            Recorded::Finish(m) => Some(m.time),
            Recorded::Clock(c) => Some(c.clock.seconds()),
            Recorded::Checkpoint(c) => Some(c.time),
            Recorded::Hello(_) => None,
        }
    }

    /// The message as this contract writes it: the encoder always writes this contract's layout,
    /// so a message decoded from a recording of an older version (e.g. by `recover`) takes this
    /// contract's version, or its bytes would not decode; every field keeps its value.
    pub fn in_this_contract(&self) -> std::borrow::Cow<'_, Recorded> {
        use crate::cosim::messages::CONTRACT_VERSION as V;
        use std::borrow::Cow;
        match self {
            Recorded::GrainStates(m) if m.version != V => {
                Cow::Owned(Recorded::GrainStates(GrainStates {
                    version: V,
                    ..m.clone()
                }))
            }
            Recorded::FluidSamples(m) if m.version != V => {
                Cow::Owned(Recorded::FluidSamples(FluidSampleSet {
                    version: V,
                    ..m.clone()
                }))
            }
            Recorded::FluidField(m) if m.version != V => {
                Cow::Owned(Recorded::FluidField(FluidField {
                    version: V,
                    ..m.clone()
                }))
            }
            other => Cow::Borrowed(other),
        }
    }

    /// CDR bytes with the encapsulation header.
    pub fn to_cdr(&self) -> Vec<u8> {
        match self {
            Recorded::Hello(m) => m.to_cdr(),
            Recorded::GrainStates(m) => m.to_cdr(),
            Recorded::FluidSamples(m) => m.to_cdr(),
            Recorded::FluidField(m) => m.to_cdr(),
            Recorded::Finish(m) => m.to_cdr(),
            Recorded::Clock(m) => m.to_cdr(),
            Recorded::Checkpoint(m) => m.to_cdr(),
        }
    }

    /// Decodes CDR bytes of a message of `topic` (grain states and fluid samples of any contract
    /// version, by their leading `version`).
    pub fn from_cdr(topic: Topic, bytes: &[u8]) -> Result<Self, WireError> {
        Ok(match topic {
            Topic::Hello => Recorded::Hello(Hello::from_cdr(bytes)?),
            Topic::GrainStates => Recorded::GrainStates(decode_grain_states(bytes)?),
            Topic::FluidSamples => Recorded::FluidSamples(decode_fluid_samples(bytes)?),
            Topic::FluidField => Recorded::FluidField(decode_fluid_field(bytes)?),
            Topic::Finish => Recorded::Finish(Finish::from_cdr(bytes)?),
            Topic::Clock => Recorded::Clock(RosClock::from_cdr(bytes)?),
            Topic::Checkpoint => Recorded::Checkpoint(CheckpointPart::from_cdr(bytes)?),
        })
    }
}

/// Puts the grain states and fluid samples of a stream back into whole steps (contract version 3:
/// a step may travel in parts); every other message passes through.
#[derive(Debug, Default)]
pub struct StepAssembler {
    states: Assembler<GrainStates>,
    samples: Assembler<FluidSampleSet>,
}

impl StepAssembler {
    /// Takes one message: `Some` with the message, or the step it completes, `None` while a step
    /// lacks parts (or for a repeated part).
    pub fn push(&mut self, m: Recorded) -> Result<Option<Recorded>, MessageError> {
        Ok(match m {
            Recorded::GrainStates(g) => self.states.push(g)?.map(Recorded::GrainStates),
            Recorded::FluidSamples(f) => self.samples.push(f)?.map(Recorded::FluidSamples),
            other => Some(other),
        })
    }
}

/// The QoS a topic is offered with, steps in parts (`parted`: loopback discovery, the default) or
/// whole (a wider range: keep-last 32, automatic liveliness), as the `offered_qos_profiles` YAML of
/// rosbag2 (version 9: enums as lower-case strings; durations as sec/nsec, "infinite" as rmw's
/// maximum).
pub fn offered_qos_yaml(topic: Topic, parted: bool) -> String {
    let reliability = match topic {
        Topic::Clock => "best_effort",
        _ => "reliable",
    };
    let depth = topic.history_depth(parted);
    let inf = "\n    sec: 9223372036\n    nsec: 854775807";
    let (liveliness, lease) = match topic.liveliness_lease_ms(parted) {
        Some(ms) => (
            "manual_by_topic",
            format!(
                "\n    sec: {}\n    nsec: {}",
                ms / 1000,
                (ms % 1000) * 1_000_000
            ),
        ),
        None => ("automatic", inf.to_string()),
    };
    format!(
        "- history: keep_last\n  depth: {depth}\n  reliability: {reliability}\n  durability: volatile\n  deadline:{inf}\n  lifespan:{inf}\n  liveliness: {liveliness}\n  liveliness_lease_duration:{lease}\n  avoid_ros_namespace_conventions: false"
    )
}

/// The instant `SOURCE_DATE_EPOCH` names (ns since the Unix epoch), if it is set to whole seconds:
/// the reproducible-builds convention for "stamp with this time, not the clock".
pub fn source_date_epoch_ns() -> Option<u64> {
    let v = std::env::var("SOURCE_DATE_EPOCH").ok()?;
    match v.trim().parse::<u64>() {
        Ok(s) => s.checked_mul(1_000_000_000),
        Err(_) => {
            tracing::warn!(
                "SOURCE_DATE_EPOCH={v} is not whole seconds since 1970; using the clock"
            );
            None
        }
    }
}

/// The time stamp (ns since the Unix epoch) of a record made in process: the wall clock, or with
/// an `epoch` ([`source_date_epoch_ns`], read once per recording) that instant plus the simulated
/// time `sim_time` (s), so that the same scenario recorded twice gives the same bytes. (The recorder
/// node stamps arrival times and stays on the clock.)
pub fn stamp_ns(epoch: Option<u64>, sim_time: Option<f64>) -> u64 {
    match epoch {
        Some(epoch) => epoch + (sim_time.unwrap_or(0.0).max(0.0) * 1e9).round() as u64,
        None => now_ns(),
    }
}

/// Nanoseconds since the Unix epoch now (0 if the clock is before it).
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}
