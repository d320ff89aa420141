//! What crosses between the DEM and the fluid each coupling step (PHYSICS.md §3): flat arrays in
//! grain order, every message with the contract version, the step index and the simulated time.

use super::wire::{wire_message, CdrField, CdrReader, CdrWriter, WireError};
use crate::math::Real;

/// Version of the exchange contract; a peer speaking another one is refused.
pub const CONTRACT_VERSION: u32 = 1;

wire_message! {
    /// Grain states at the end of coupling interval `step` (t = step · Δt_f).
    #[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
    pub struct GrainStates: "dumpsim_msgs/msg/GrainStates" {
        /// Contract version.
        pub version: u32,
        /// Coupling step index.
        pub step: u64,
        /// Simulated time (s).
        pub time: Real,
        /// Stable grain ids.
        pub ids: Vec<u32>,
        /// Centre x (m).
        pub x: Vec<Real>,
        /// Centre z (m).
        pub z: Vec<Real>,
        /// Velocity x (m/s).
        pub vx: Vec<Real>,
        /// Velocity z (m/s).
        pub vz: Vec<Real>,
        /// Angular velocity (rad/s, anticlockwise).
        pub omega: Vec<Real>,
        /// Diameter (m).
        pub diameter: Vec<Real>,
        /// Material density (kg/m³).
        pub density: Vec<Real>,
        /// Fluid force on each grain averaged over the interval that ended, x (N).
        pub fluid_fx: Vec<Real>,
        /// Same, z (N).
        pub fluid_fz: Vec<Real>,
        /// Vertical contact force on each grain averaged over the interval that ended (N): how much of
        /// its weight rests on other grains and walls.
        pub contact_fz: Vec<Real>,
    }
}

wire_message! {
    /// Fluid velocity and mixture density at each grain, same order as the grain states of `step`.
    #[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
    pub struct FluidSampleSet: "dumpsim_msgs/msg/FluidSamples" {
        /// Contract version.
        pub version: u32,
        /// Coupling step index.
        pub step: u64,
        /// Simulated time (s).
        pub time: Real,
        /// Fluid velocity x at each grain (m/s).
        pub u: Vec<Real>,
        /// Fluid velocity z at each grain (m/s).
        pub w: Vec<Real>,
        /// Mixture density at each grain (kg/m³).
        pub density: Vec<Real>,
    }
}

wire_message! {
    /// The fluid field on the MAC grid (`dumpsim_msgs/msg/FluidField`), published at a lower rate for
    /// recording and viewing: u on vertical faces ((nx+1)·nz), w on horizontal faces (nx·(nz+1)),
    /// pressure and mixture density at cell centres (nx·nz), all row-major with x fastest.
    #[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
    pub struct FluidField: "dumpsim_msgs/msg/FluidField" {
        /// Contract version.
        pub version: u32,
        /// Coupling step index.
        pub step: u64,
        /// Simulated time (s).
        pub time: Real,
        /// Cells along x.
        pub nx: u32,
        /// Cells along z.
        pub nz: u32,
        /// Cell width (m).
        pub dx: Real,
        /// Cell height (m).
        pub dz: Real,
        /// Horizontal velocity on u faces (m/s).
        pub u: Vec<Real>,
        /// Vertical velocity on w faces (m/s).
        pub w: Vec<Real>,
        /// Pressure relative to hydrostatic (Pa).
        pub pressure: Vec<Real>,
        /// Mixture density (kg/m³).
        pub density: Vec<Real>,
    }
}

wire_message! {
    /// The handshake message (`dumpsim_msgs/msg/Hello`).
    #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
    pub struct Hello: "dumpsim_msgs/msg/Hello" {
        /// Contract version.
        pub version: u32,
        /// "dem", "fluid", or "fluid-done" (the fluid's acknowledgement of the final message).
        pub role: String,
        /// Scenario name.
        pub scenario: String,
        /// FNV-1a digest of the scenario both sides run.
        pub scenario_digest: u64,
        /// Grains (from the DEM).
        pub grains: u32,
        /// Coupling interval (s).
        pub interval: f64,
    }
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct RosTime {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

impl RosTime {
    /// The time `t` (s, ≥ 0) as whole seconds and nanoseconds.
    pub fn from_seconds(t: f64) -> Self {
        RosTime {
            sec: t.floor() as i32,
            nanosec: ((t - t.floor()) * 1e9).round().min(999_999_999.0) as u32,
        }
    }

    /// The time in seconds.
    pub fn seconds(self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

wire_message! {
    /// `rosgraph_msgs/msg/Clock`: the simulated time, for ROS tools with `use_sim_time`.
    #[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize, PartialEq)]
    pub struct RosClock: "rosgraph_msgs/msg/Clock" {
        /// Simulated time.
        pub clock: RosTime,
    }
}

/// Why a run ended. On the wire its `u8` code (serde through [`FinishReason::code`] and
/// [`FinishReason::from_code`], so an unknown code fails to deserialise).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(into = "u8", try_from = "u8")]
pub enum FinishReason {
    /// Every grain at rest.
    Rest,
    /// End time reached.
    EndTime,
    /// Stopped on request or on an error.
    Aborted,
}

impl From<crate::scenario::barge::EndReason> for FinishReason {
    /// How a dump's end is told to the partner: at rest, at the end time, or aborted when it failed.
    fn from(r: crate::scenario::barge::EndReason) -> Self {
        use crate::scenario::barge::EndReason;
        match r {
            EndReason::Rest => FinishReason::Rest,
            EndReason::EndTime => FinishReason::EndTime,
            EndReason::Failed => FinishReason::Aborted,
        }
    }
}

impl From<FinishReason> for u8 {
    fn from(r: FinishReason) -> u8 {
        r.code()
    }
}

impl TryFrom<u8> for FinishReason {
    type Error = String;
    /// Fails for a code the contract does not define, naming it.
    fn try_from(code: u8) -> Result<Self, String> {
        FinishReason::from_code(code).ok_or_else(|| {
            format!("unknown finish reason code {code} (0 rest, 1 end time, 2 aborted)")
        })
    }
}

impl FinishReason {
    /// The `reason` codes of `Finish.msg`: 0 rest, 1 end time, 2 aborted. The only place they are
    /// spelled; the CDR codec and the serde form both go through [`FinishReason::code`] and
    /// [`FinishReason::from_code`].
    const CODES: [(u8, FinishReason); 3] = [
        (0, FinishReason::Rest),
        (1, FinishReason::EndTime),
        (2, FinishReason::Aborted),
    ];

    /// The code on the wire.
    pub fn code(self) -> u8 {
        Self::CODES
            .iter()
            .find(|(_, r)| *r == self)
            .map_or(u8::MAX, |(c, _)| *c)
    }

    /// The reason of a code, `None` for a code the contract does not define.
    pub fn from_code(code: u8) -> Option<Self> {
        Self::CODES
            .iter()
            .find(|(c, _)| *c == code)
            .map(|(_, r)| *r)
    }
}

wire_message! {
    /// The explicit end of a run, sent by the DEM after its last grain states.
    #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
    pub struct Finish: "dumpsim_msgs/msg/Finish" {
        /// Contract version.
        pub version: u32,
        /// Last coupling step.
        pub step: u64,
        /// Simulated time (s).
        pub time: Real,
        /// Why.
        pub reason: FinishReason,
    }
}

/// A message that cannot be used.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum MessageError {
    /// Another contract version.
    #[error("peer speaks contract version {got}, this node version {expected}")]
    Version {
        /// The contract version this node speaks.
        expected: u32,
        /// The contract version the message carries.
        got: u32,
    },
    /// Array lengths disagree.
    #[error("step {step}: array `{field}` has {got} entries, expected {expected}")]
    Length {
        /// Coupling step of the message.
        step: u64,
        /// The message field, as named in the `.msg` file.
        field: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A non-finite grain value.
    #[error("step {step} (t = {time:.6} s): grain {id} has a non-finite `{field}`")]
    NonFiniteGrain {
        /// Coupling step of the message.
        step: u64,
        /// Simulated time (s).
        time: Real,
        /// The message field, as named in the `.msg` file.
        field: &'static str,
        /// Grain id.
        id: u32,
    },
    /// A non-finite value.
    #[error("step {step}: non-finite `{field}` at index {index}")]
    NonFinite {
        /// Coupling step of the message.
        step: u64,
        /// The message field, as named in the `.msg` file.
        field: &'static str,
        /// Position of the bad value in the array.
        index: usize,
    },
}

fn check_arrays(
    step: u64,
    n: usize,
    arrays: &[(&'static str, &[Real])],
) -> Result<(), MessageError> {
    for (name, a) in arrays {
        if a.len() != n {
            return Err(MessageError::Length {
                step,
                field: name,
                expected: n,
                got: a.len(),
            });
        }
        if let Some(index) = a.iter().position(|v| !v.is_finite()) {
            return Err(MessageError::NonFinite {
                step,
                field: name,
                index,
            });
        }
    }
    Ok(())
}

impl GrainStates {
    /// Number of grains.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Checks version, lengths and finiteness.
    pub fn validate(&self) -> Result<(), MessageError> {
        if self.version != CONTRACT_VERSION {
            return Err(MessageError::Version {
                expected: CONTRACT_VERSION,
                got: self.version,
            });
        }
        let n = self.ids.len();
        let r = check_arrays(
            self.step,
            n,
            &[
                ("x", &self.x),
                ("z", &self.z),
                ("vx", &self.vx),
                ("vz", &self.vz),
                ("omega", &self.omega),
                ("diameter", &self.diameter),
                ("density", &self.density),
                ("fluid_fx", &self.fluid_fx),
                ("fluid_fz", &self.fluid_fz),
                ("contact_fz", &self.contact_fz),
            ],
        );
        match r {
            Err(MessageError::NonFinite { step, field, index }) => {
                Err(MessageError::NonFiniteGrain {
                    step,
                    time: self.time,
                    field,
                    id: self.ids[index],
                })
            }
            other => other,
        }
    }
}

impl FluidSampleSet {
    /// Checks version, lengths (against `n` grains) and finiteness.
    pub fn validate(&self, n: usize) -> Result<(), MessageError> {
        if self.version != CONTRACT_VERSION {
            return Err(MessageError::Version {
                expected: CONTRACT_VERSION,
                got: self.version,
            });
        }
        check_arrays(
            self.step,
            n,
            &[("u", &self.u), ("w", &self.w), ("density", &self.density)],
        )
    }
}

impl CdrField for FinishReason {
    const ROS_TYPE: &'static str = "uint8";
    fn write(&self, w: &mut CdrWriter) {
        w.u8(self.code());
    }
    fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, WireError> {
        let code = r.u8(field)?;
        FinishReason::from_code(code).ok_or(WireError::BadValue {
            field,
            value: code as u64,
        })
    }
}

impl CdrField for RosTime {
    const ROS_TYPE: &'static str = "builtin_interfaces/Time";
    fn write(&self, w: &mut CdrWriter) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }
    fn read(r: &mut CdrReader<'_>, _field: &'static str) -> Result<Self, WireError> {
        Ok(RosTime {
            sec: r.i32("sec")?,
            nanosec: r.u32("nanosec")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_time_splits_seconds_as_builtin_interfaces_documents() {
        // builtin_interfaces/Time: 1.7 s is {sec: 1, nanosec: 7e8}.
        let t = RosTime::from_seconds(1.7);
        assert_eq!((t.sec, t.nanosec), (1, 700_000_000));
        assert!((t.seconds() - 1.7).abs() < 1e-9);
        // Rounding never carries into a nanosecond field of 1e9.
        assert_eq!(RosTime::from_seconds(2.999_999_999_9).nanosec, 999_999_999);
    }
}
