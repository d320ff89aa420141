//! The topics of the contract (`msgs/README.md`) in one table: each topic's name under the run's
//! namespace, its message type and `.msg` schema text (with nested definitions appended the way
//! rosbag2 stores them), and whether it is stepped (carries a coupling step and may be decimated).

use super::checkpoint::CheckpointPart;
use super::messages::{Finish, FluidField, FluidSampleSet, GrainStates, Hello, RosClock};
use super::wire::WireMessage;

/// The topics a run publishes: the one table of topic names, message types, `.msg` schemas and
/// decimation that transport, recorder, replay and benches use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    /// `<ns>/hello`.
    Hello,
    /// `<ns>/grain_states`.
    GrainStates,
    /// `<ns>/fluid_samples`.
    FluidSamples,
    /// `<ns>/fluid_field`.
    FluidField,
    /// `<ns>/finish`.
    Finish,
    /// `/clock`.
    Clock,
    /// `<ns>/checkpoint`.
    Checkpoint,
}

impl Topic {
    /// Every topic, in channel order.
    pub const ALL: [Topic; 7] = [
        Topic::Hello,
        Topic::GrainStates,
        Topic::FluidSamples,
        Topic::FluidField,
        Topic::Finish,
        Topic::Clock,
        Topic::Checkpoint,
    ];

    /// The topic under namespace `ns` (e.g. `/dumpsim`); `/clock` is global.
    pub fn topic(self, ns: &str) -> String {
        let ns = ns.trim_end_matches('/');
        match self {
            Topic::Hello => format!("{ns}/hello"),
            Topic::GrainStates => format!("{ns}/grain_states"),
            Topic::FluidSamples => format!("{ns}/fluid_samples"),
            Topic::FluidField => format!("{ns}/fluid_field"),
            Topic::Finish => format!("{ns}/finish"),
            Topic::Clock => "/clock".to_string(),
            Topic::Checkpoint => format!("{ns}/checkpoint"),
        }
    }

    /// The topic name without the namespace (`grain_states`, …, `clock`).
    pub fn short_name(self) -> &'static str {
        match self {
            Topic::Hello => "hello",
            Topic::GrainStates => "grain_states",
            Topic::FluidSamples => "fluid_samples",
            Topic::FluidField => "fluid_field",
            Topic::Finish => "finish",
            Topic::Clock => "clock",
            Topic::Checkpoint => "checkpoint",
        }
    }

    /// Parses a comma-separated list of short topic names; empty means every topic.
    pub fn parse_list(names: &[String]) -> Result<Vec<Topic>, String> {
        if names.is_empty() {
            return Ok(Topic::ALL.to_vec());
        }
        names
            .iter()
            .map(|n| {
                let n = n.trim().trim_start_matches('/');
                Topic::ALL
                    .into_iter()
                    .find(|k| k.short_name() == n)
                    .ok_or_else(|| {
                        format!(
                            "unknown topic `{n}`: expected some of {}",
                            Topic::ALL.map(|k| k.short_name()).join(", ")
                        )
                    })
            })
            .collect()
    }

    /// The message type without its package (`GrainStates`, …), as DDS names it under
    /// `dumpsim_msgs` (`Clock` is `rosgraph_msgs`).
    pub fn type_short_name(self) -> &'static str {
        let t = self.type_name();
        t.rsplit('/').next().unwrap_or(t)
    }

    /// ROS 2 type name `pkg/msg/Type`.
    pub fn type_name(self) -> &'static str {
        match self {
            Topic::Hello => Hello::TYPE_NAME,
            Topic::GrainStates => GrainStates::TYPE_NAME,
            Topic::FluidSamples => FluidSampleSet::TYPE_NAME,
            Topic::FluidField => FluidField::TYPE_NAME,
            Topic::Finish => Finish::TYPE_NAME,
            Topic::Clock => RosClock::TYPE_NAME,
            Topic::Checkpoint => CheckpointPart::TYPE_NAME,
        }
    }

    /// The message's field table (type, name), as [`WireMessage::FIELDS`] derives it.
    pub fn fields(self) -> &'static [(&'static str, &'static str)] {
        match self {
            Topic::Hello => Hello::FIELDS,
            Topic::GrainStates => GrainStates::FIELDS,
            Topic::FluidSamples => FluidSampleSet::FIELDS,
            Topic::FluidField => FluidField::FIELDS,
            Topic::Finish => Finish::FIELDS,
            Topic::Clock => RosClock::FIELDS,
            Topic::Checkpoint => CheckpointPart::FIELDS,
        }
    }

    /// The topic of a type name.
    pub fn from_type_name(name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|k| k.type_name() == name)
    }

    /// The schema text: the `.msg` definition with its dependencies appended.
    pub fn schema_text(self) -> String {
        match self {
            Topic::Hello => include_str!("../../msgs/msg/Hello.msg").to_string(),
            Topic::GrainStates => include_str!("../../msgs/msg/GrainStates.msg").to_string(),
            Topic::FluidSamples => include_str!("../../msgs/msg/FluidSamples.msg").to_string(),
            Topic::FluidField => include_str!("../../msgs/msg/FluidField.msg").to_string(),
            Topic::Finish => include_str!("../../msgs/msg/Finish.msg").to_string(),
            Topic::Checkpoint => include_str!("../../msgs/msg/Checkpoint.msg").to_string(),
            Topic::Clock => {
                with_dependencies(CLOCK_MSG, &[("builtin_interfaces/Time", BUILTIN_TIME_MSG)])
            }
        }
    }

    /// Whether this topic's messages are parts of a step (contract version 3: grain states and
    /// fluid samples, at most [`super::messages::PART_GRAINS`] grains a message).
    pub fn is_parted(self) -> bool {
        matches!(self, Topic::GrainStates | Topic::FluidSamples)
    }

    /// The keep-last history depth of the topic's writers and readers, when the steps travel in
    /// parts (`parted`, loopback discovery) or whole. The parted topics then keep [`PARTED_DEPTH`]
    /// samples: a reliable writer waits once that many are unacknowledged, so a step's parts go
    /// out without waiting up to `PARTED_DEPTH / 2` parts (230,400 grains), a step and its repeat
    /// in flight. `/clock` keeps 1 (best effort), the others 32.
    pub fn history_depth(self, parted: bool) -> usize {
        match self {
            Topic::Clock => 1,
            t if parted && (t.is_parted() || t == Topic::Checkpoint) => PARTED_DEPTH,
            _ => 32,
        }
    }

    /// The liveliness lease the topic's writers offer, when not automatic with an infinite lease:
    /// with the steps in parts, the parted topics offer manual-by-topic liveliness with
    /// [`PARTED_LEASE_MS`]. RustDDS's reliable writer then sends its periodic heartbeat every
    /// lease / 3 (10 ms) instead of every 1 s, so a lost part is noticed and repaired within about
    /// 10 ms; each part written asserts the liveliness, and between steps it may lapse (nothing in
    /// the contract depends on it).
    pub fn liveliness_lease_ms(self, parted: bool) -> Option<u64> {
        (parted && (self.is_parted() || self == Topic::Checkpoint)).then_some(PARTED_LEASE_MS)
    }

    /// Whether this topic is decimated (carries a step and may be thinned).
    pub fn is_stepped(self) -> bool {
        matches!(
            self,
            Topic::GrainStates | Topic::FluidSamples | Topic::FluidField
        )
    }
}

/// History depth of the parted topics ([`Topic::history_depth`]).
pub const PARTED_DEPTH: usize = 512;

/// Liveliness lease of the parted topics' writers, ms ([`Topic::liveliness_lease_ms`]).
pub const PARTED_LEASE_MS: u64 = 30;

/// `rosgraph_msgs/msg/Clock` as ROS 2 defines it.
const CLOCK_MSG: &str = "# This message communicates the current time.\n\
#\n\
# For more information, see https://design.ros2.org/articles/clock_and_time.html.\n\
builtin_interfaces/Time clock\n";

/// `builtin_interfaces/msg/Time` as ROS 2 defines it.
const BUILTIN_TIME_MSG: &str = "# This message communicates ROS Time defined here:\n\
# https://design.ros2.org/articles/clock_and_time.html\n\
\n\
# The seconds component, valid over all int32 values.\n\
int32 sec\n\
\n\
# The nanoseconds component, valid in the range [0, 1e9), to be added to the seconds component.\n\
# e.g.\n\
# The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}\n\
# The time 1.7 seconds is represented as {sec: 1, nanosec: 7e8}\n\
uint32 nanosec\n";

/// A definition followed by its dependencies, each after a line of 80 `=` and `MSG: pkg/Type`.
pub fn with_dependencies(main: &str, deps: &[(&str, &str)]) -> String {
    let mut s = main.trim_end().to_string();
    for (name, text) in deps {
        s.push('\n');
        s.push_str(&"=".repeat(80));
        s.push_str("\nMSG: ");
        s.push_str(name);
        s.push('\n');
        s.push_str(text.trim_end());
    }
    s.push('\n');
    s
}
