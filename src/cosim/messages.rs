//! What crosses between the DEM and the fluid each coupling step (docs/model.md §3): flat arrays in
//! grain order, every message with the contract version, the step index and the simulated time.
//!
//! Contract version 2: what does not change during a run — the grain ids, diameters and densities
//! ([`GrainStatics`]) — travels once, in the grain states of step 0 (every copy of them); the later
//! grain states leave those three arrays empty and a consumer keeps the ones it received
//! ([`GrainStates::complete`]). That is 20 of the 84 bytes a grain each step (version 1 sent them
//! every step).
//!
//! Contract version 3: the grain states and the fluid samples of a step travel in parts of at most
//! [`PART_GRAINS`] grains, each carrying `first` (the index of its first grain in the step's grain
//! order) and `total` (the step's grain count); a consumer assembles the parts of a step
//! ([`Assembler`]) and uses the step once it holds all `total` grains. A part after step 0 is then
//! 64 bytes a grain, at most 57.6 kB: on loopback (MTU 65,536) one UDP datagram, which RustDDS
//! sends unfragmented (it fragments a payload above the interface MTU less 128 bytes of headers),
//! and a lost part is repaired alone instead of the whole step (the version-2 grain states of
//! 100,000 grains were one 6.4 MB sample in about 100 datagrams). Over a 1,500-byte MTU path
//! RustDDS fragments every part, and there parts measured worse than whole steps, so the nodes part
//! only with loopback discovery ([`crate::transport::TransportConfig::parted`]). A whole step in one
//! message (`first` 0, all `total` grains) is a valid part, so a producer may also send it whole.
//! Recordings of versions 1 and 2 are decoded by their leading `version` ([`decode_grain_states`],
//! [`decode_fluid_samples`]): they are whole steps.

use super::wire::{wire_message, CdrField, CdrReader, CdrWriter, WireError};
use crate::math::Real;

pub use super::legacy::{decode_fluid_field, decode_fluid_samples, decode_grain_states};
pub use super::parts::{Assembler, Parted, ASSEMBLING_STEPS};

/// Version of the exchange contract; a peer speaking another one is refused.
pub const CONTRACT_VERSION: u32 = 4;

/// The most spheres in one part of a 3D step (contract version 4): 600 spheres of the 104 bytes
/// a sphere after step 0 (13 arrays) are 62.4 kB, one UDP datagram on loopback as in 2D.
pub const PART_GRAINS_3D: usize = 600;

/// The most grains in one part of a step's grain states or fluid samples (contract version 3):
/// 900 grains of 64 bytes (the grain states after step 0) are 57.6 kB, under the 64 kB of one UDP
/// datagram with the RTPS and CDR headers.
pub const PART_GRAINS: usize = 900;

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
        /// Index of this part's first grain in the step's grain order (contract version 3).
        pub first: u32,
        /// Grains of the whole step, all parts together.
        pub total: u32,
        /// Stable grain ids (step 0 only; empty later: [`GrainStatics`]).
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
        /// Diameter (m) (step 0 only).
        pub diameter: Vec<Real>,
        /// Material density (kg/m³) (step 0 only).
        pub density: Vec<Real>,
        /// Fluid force on each grain averaged over the interval that ended, x (N).
        pub fluid_fx: Vec<Real>,
        /// Same, z (N).
        pub fluid_fz: Vec<Real>,
        /// Vertical contact force on each grain averaged over the interval that ended (N): how much of
        /// its weight rests on other grains and walls.
        pub contact_fz: Vec<Real>,
        /// Centre y (m), 3D runs only (contract version 4; empty in 2D).
        pub y: Vec<Real>,
        /// Velocity y (m/s), 3D only.
        pub vy: Vec<Real>,
        /// Angular velocity vector, x component (rad/s, right-handed), 3D only (`omega` is then
        /// empty).
        pub spin_x: Vec<Real>,
        /// Same, y component, 3D only.
        pub spin_y: Vec<Real>,
        /// Same, z component, 3D only.
        pub spin_z: Vec<Real>,
        /// Fluid force on each grain averaged over the interval that ended, y (N), 3D only.
        pub fluid_fy: Vec<Real>,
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
        /// Index of this part's first grain in the step's grain order (contract version 3).
        pub first: u32,
        /// Grains of the whole step, all parts together.
        pub total: u32,
        /// Fluid velocity x at each grain (m/s).
        pub u: Vec<Real>,
        /// Fluid velocity z at each grain (m/s).
        pub w: Vec<Real>,
        /// Mixture density at each grain (kg/m³).
        pub density: Vec<Real>,
        /// Fluid velocity y at each grain (m/s), 3D only (contract version 4; empty in 2D).
        pub v: Vec<Real>,
    }
}

wire_message! {
    /// The fluid field on the MAC grid (`dumpsim_msgs/msg/FluidField`), published at a lower rate for
    /// recording and viewing: u on vertical faces ((nx+1)·nz), w on horizontal faces (nx·(nz+1)),
    /// pressure and mixture density at cell centres (nx·nz), all row-major with x fastest.
    /// In 3D (contract version 4, `ny` > 0) every array runs x fastest, then y, then z:
    /// u (nx+1)·ny·nz, v nx·ny_v·nz (ny_v = ny when y is periodic, ny + 1
    /// between side walls), w nx·ny·(nz+1), pressure and density nx·ny·nz.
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
        /// Cells along y; 0 for a 2D field (contract version 4).
        pub ny: u32,
        /// Cell length along y (m); 0 in 2D.
        pub dy: Real,
        /// Whether the field is periodic in y (3D): then v has ny planes, else ny + 1.
        pub periodic_y: u8,
        /// Velocity y on v faces (m/s), 3D only.
        pub v: Vec<Real>,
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
    /// Grain states without ids, diameters and densities, and none received before.
    #[error("grain states of step {step} carry no ids, diameters and densities and none came before (they travel in the grain states of step 0)")]
    NoStatics {
        /// Coupling step of the message.
        step: u64,
    },
    /// Grain states whose grain count differs from that of the ids, diameters and densities kept.
    #[error("grain states of step {step} hold {got} grains, the ids, diameters and densities of step 0 {expected}")]
    StaticsCount {
        /// Coupling step of the message.
        step: u64,
        /// Grains of the statics kept.
        expected: usize,
        /// Grains of the message.
        got: usize,
    },
    /// A part that does not fit its step, or an empty part of a step with grains.
    #[error("step {step}: a part of {count} grains from grain {first} does not fit a step of {total} grains")]
    PartRange {
        /// Coupling step of the part.
        step: u64,
        /// Index of its first grain.
        first: u32,
        /// Its grains.
        count: usize,
        /// Grains of the step, as the part says.
        total: u32,
    },
    /// Parts of one step that disagree on the step's grain count.
    #[error("step {step}: a part says the step has {got} grains, an earlier one {expected}")]
    PartTotal {
        /// Coupling step of the part.
        step: u64,
        /// The count of the parts held.
        expected: u32,
        /// The count of this part.
        got: u32,
    },
    /// A part overlapping one held, and not a repeat of it.
    #[error("step {step}: a part of {count} grains from grain {first} overlaps another part of the step")]
    PartOverlap {
        /// Coupling step of the part.
        step: u64,
        /// Index of its first grain.
        first: u32,
        /// Its grains.
        count: usize,
    },
    /// Grain states of a 2D run in a 3D one, or the other way round.
    #[error("step {step}: {got}D grain states in a {expected}D run (the scenarios' `dimensions` differ)")]
    Dimensions {
        /// Coupling step of the message.
        step: u64,
        /// The run's dimensions.
        expected: u8,
        /// The message's.
        got: u8,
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

/// The grain data that does not change during a run: ids, diameters (m), densities (kg/m³), in
/// grain order. Sent once, in the grain states of step 0.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GrainStatics {
    /// Stable grain ids.
    pub ids: Vec<u32>,
    /// Diameter (m).
    pub diameter: Vec<Real>,
    /// Material density (kg/m³).
    pub density: Vec<Real>,
}

impl GrainStatics {
    /// True when `m` carries exactly these ids, diameters and densities.
    pub fn same_as(&self, m: &GrainStates) -> bool {
        self.ids == m.ids && self.diameter == m.diameter && self.density == m.density
    }
}

impl GrainStates {
    /// Number of grains.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// True when the message carries ids, diameters and densities (those of step 0 do).
    pub fn carries_statics(&self) -> bool {
        !self.ids.is_empty() || self.x.is_empty()
    }

    /// The message as it travels (contract version 3): parts of at most `per` grains (e.g.
    /// [`PART_GRAINS`]; `usize::MAX`: whole), with the statics only at step 0.
    pub fn wire_parts(&self, per: usize) -> Vec<GrainStates> {
        let mut parts = self.parts(per);
        if self.step != 0 {
            for p in &mut parts {
                p.ids = vec![];
                p.diameter = vec![];
                p.density = vec![];
            }
        }
        parts
    }

    /// The same message with empty ids, diameters and densities.
    pub fn without_statics(&self) -> GrainStates {
        let mut m = self.clone();
        m.ids = vec![];
        m.diameter = vec![];
        m.density = vec![];
        m
    }

    /// Every `float64[]` array of the message, in `.msg` order (the per-grain ones and the statics).
    pub fn arrays(&self) -> [&Vec<Real>; 16] {
        [
            &self.x,
            &self.z,
            &self.vx,
            &self.vz,
            &self.omega,
            &self.diameter,
            &self.density,
            &self.fluid_fx,
            &self.fluid_fz,
            &self.contact_fz,
            &self.y,
            &self.vy,
            &self.spin_x,
            &self.spin_y,
            &self.spin_z,
            &self.fluid_fy,
        ]
    }

    /// [`GrainStates::arrays`], mutable.
    pub fn arrays_mut(&mut self) -> [&mut Vec<Real>; 16] {
        [
            &mut self.x,
            &mut self.z,
            &mut self.vx,
            &mut self.vz,
            &mut self.omega,
            &mut self.diameter,
            &mut self.density,
            &mut self.fluid_fx,
            &mut self.fluid_fz,
            &mut self.contact_fz,
            &mut self.y,
            &mut self.vy,
            &mut self.spin_x,
            &mut self.spin_y,
            &mut self.spin_z,
            &mut self.fluid_fy,
        ]
    }

    /// 3 when the message carries the 3D arrays (`y` filled), 2 otherwise.
    pub fn dimensions(&self) -> u8 {
        if self.y.is_empty() {
            2
        } else {
            3
        }
    }

    /// Refuses grain states of the other dimension than the run's `dims` (a message without
    /// grains fits both).
    pub fn check_dimensions(&self, dims: u8) -> Result<(), MessageError> {
        if !self.x.is_empty() && self.dimensions() != dims {
            return Err(MessageError::Dimensions {
                step: self.step,
                expected: dims,
                got: self.dimensions(),
            });
        }
        Ok(())
    }

    /// The most grains in one part of this message as it travels with parts (contract versions 3
    /// and 4): [`PART_GRAINS`] in 2D, [`PART_GRAINS_3D`] in 3D.
    pub fn part_size(&self) -> usize {
        if self.dimensions() == 3 {
            PART_GRAINS_3D
        } else {
            PART_GRAINS
        }
    }

    /// The statics this message carries, if any.
    pub fn statics(&self) -> Option<GrainStatics> {
        (self.carries_statics() && !self.x.is_empty()).then(|| GrainStatics {
            ids: self.ids.clone(),
            diameter: self.diameter.clone(),
            density: self.density.clone(),
        })
    }

    /// Makes the message whole: a message with statics replaces `kept` with them (copied only when
    /// they differ); one without gets those of `kept`. Errors when there are none to fill in, or
    /// their grain count differs.
    pub fn complete(&mut self, kept: &mut Option<GrainStatics>) -> Result<(), MessageError> {
        if self.carries_statics() {
            if !kept.as_ref().is_some_and(|k| k.same_as(self)) {
                *kept = self.statics();
            }
            return Ok(());
        }
        let s = kept
            .as_ref()
            .ok_or(MessageError::NoStatics { step: self.step })?;
        if s.ids.len() != self.x.len() {
            return Err(MessageError::StaticsCount {
                step: self.step,
                expected: s.ids.len(),
                got: self.x.len(),
            });
        }
        self.ids.clone_from(&s.ids);
        self.diameter.clone_from(&s.diameter);
        self.density.clone_from(&s.density);
        Ok(())
    }

    /// Checks version, lengths and finiteness (of a message with or without statics).
    pub fn validate(&self) -> Result<(), MessageError> {
        if self.version != CONTRACT_VERSION {
            return Err(MessageError::Version {
                expected: CONTRACT_VERSION,
                got: self.version,
            });
        }
        self.validate_arrays()
    }

    /// [`Self::validate`] for a recording: versions 1 (the statics in every grain states, which
    /// reads the same once made whole) up to this one are accepted (versions 1 and 2 decoded by
    /// [`decode_grain_states`]).
    pub fn validate_recorded(&self) -> Result<(), MessageError> {
        if !(1..=CONTRACT_VERSION).contains(&self.version) {
            return Err(MessageError::Version {
                expected: CONTRACT_VERSION,
                got: self.version,
            });
        }
        self.validate_arrays()
    }

    fn validate_arrays(&self) -> Result<(), MessageError> {
        let n = self.x.len();
        let statics = if self.carries_statics() { n } else { 0 };
        if self.ids.len() != statics {
            return Err(MessageError::Length {
                step: self.step,
                field: "ids",
                expected: statics,
                got: self.ids.len(),
            });
        }
        check_arrays(
            self.step,
            statics,
            &[("diameter", &self.diameter), ("density", &self.density)],
        )
        .and_then(|()| {
            let three = !self.y.is_empty();
            let (n2, n3) = if three { (0, n) } else { (n, 0) };
            check_arrays(
                self.step,
                n,
                &[
                    ("x", &self.x),
                    ("z", &self.z),
                    ("vx", &self.vx),
                    ("vz", &self.vz),
                    ("fluid_fx", &self.fluid_fx),
                    ("fluid_fz", &self.fluid_fz),
                    ("contact_fz", &self.contact_fz),
                ],
            )?;
            check_arrays(self.step, n2, &[("omega", &self.omega)])?;
            check_arrays(
                self.step,
                n3,
                &[
                    ("y", &self.y),
                    ("vy", &self.vy),
                    ("spin_x", &self.spin_x),
                    ("spin_y", &self.spin_y),
                    ("spin_z", &self.spin_z),
                    ("fluid_fy", &self.fluid_fy),
                ],
            )
        })
        .map_err(|e| match e {
            // Named by id when the message carries the ids; by index otherwise.
            MessageError::NonFinite { step, field, index } if index < self.ids.len() => {
                MessageError::NonFiniteGrain {
                    step,
                    time: self.time,
                    field,
                    id: self.ids[index],
                }
            }
            other => other,
        })
    }
}

impl FluidSampleSet {
    /// Checks version, lengths (against `n` grains of a run in `dims` dimensions: `v` is filled in
    /// 3D and empty in 2D) and finiteness.
    pub fn validate(&self, n: usize, dims: u8) -> Result<(), MessageError> {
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
        )?;
        check_arrays(self.step, if dims == 3 { n } else { 0 }, &[("v", &self.v)])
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
    use crate::cosim::wire::WireMessage;

    fn states(step: u64, n: usize) -> GrainStates {
        let f = |k: usize| (0..n).map(|i| (i * 3 + k) as Real * 1e-3).collect();
        GrainStates {
            version: CONTRACT_VERSION,
            step,
            time: step as Real * 0.005,
            first: 0,
            total: n as u32,
            ids: (10..10 + n as u32).collect(),
            x: f(1),
            z: f(2),
            vx: f(3),
            vz: f(4),
            omega: f(5),
            diameter: vec![0.003; n],
            density: vec![2650.0; n],
            fluid_fx: f(6),
            fluid_fz: f(7),
            contact_fz: f(8),
            ..GrainStates::default()
        }
    }

    /// A 3D message: the 2D one with `y`, `vy`, the spin vector and `fluid_fy`, no `omega`.
    fn states3(step: u64, n: usize) -> GrainStates {
        let f = |k: usize| (0..n).map(|i| (i * 5 + k) as Real * 1e-3).collect();
        GrainStates {
            omega: vec![],
            y: f(11),
            vy: f(12),
            spin_x: f(13),
            spin_y: f(14),
            spin_z: f(15),
            fluid_fy: f(16),
            ..states(step, n)
        }
    }

    #[test]
    fn three_dimensional_states_travel_in_datagram_sized_parts_and_keep_every_array() {
        let whole = states3(9, 1500);
        assert_eq!((whole.dimensions(), whole.validate()), (3, Ok(())));
        let parts = whole.wire_parts(whole.part_size());
        assert_eq!(parts.len(), 3, "1,500 spheres in parts of {PART_GRAINS_3D}");
        let largest = parts.iter().map(|p| p.to_cdr().len()).max().unwrap();
        assert!(largest <= 65_536 - 48 - 32 - 48, "{largest} bytes");
        let mut a = Assembler::new();
        let mut got = None;
        for p in parts.into_iter().rev() {
            assert_eq!(p.validate(), Ok(()));
            got = a.push(GrainStates::from_cdr(&p.to_cdr()).unwrap()).unwrap();
        }
        assert_eq!(got, Some(whole.without_statics()));
        // A 3D message without its spin, or with a 2D spin, is malformed.
        let mut no_spin = states3(9, 4);
        no_spin.spin_z.clear();
        assert!(matches!(
            no_spin.validate(),
            Err(MessageError::Length {
                field: "spin_z",
                ..
            })
        ));
        let mut both = states3(9, 4);
        both.omega = vec![0.0; 4];
        assert!(matches!(
            both.validate(),
            Err(MessageError::Length {
                field: "omega",
                expected: 0,
                ..
            })
        ));
        // Each run takes only its own dimension's states.
        assert_eq!(states3(2, 4).check_dimensions(3), Ok(()));
        assert_eq!(
            states(2, 4).check_dimensions(3),
            Err(MessageError::Dimensions {
                step: 2,
                expected: 3,
                got: 2
            })
        );
        // Samples: `v` in 3D, none in 2D.
        let smp = |v: Vec<Real>| FluidSampleSet {
            version: CONTRACT_VERSION,
            step: 2,
            time: 0.01,
            first: 0,
            total: 2,
            u: vec![0.0; 2],
            w: vec![0.0; 2],
            density: vec![1000.0; 2],
            v,
        };
        assert_eq!(smp(vec![0.1, 0.2]).validate(2, 3), Ok(()));
        assert_eq!(smp(vec![]).validate(2, 2), Ok(()));
        assert!(matches!(
            smp(vec![]).validate(2, 3),
            Err(MessageError::Length { field: "v", .. })
        ));
    }

    #[test]
    fn statics_travel_at_step_zero_only_and_completion_restores_the_message() {
        let first = states(0, 3);
        assert_eq!(first.wire_parts(usize::MAX), vec![first.clone()]);
        let later = states(7, 3);
        let wire = later.wire_parts(usize::MAX).remove(0);
        assert!(wire.ids.is_empty() && wire.diameter.is_empty() && wire.density.is_empty());
        assert_eq!(
            (wire.len(), wire.x, wire.contact_fz.clone()),
            (3, later.x.clone(), later.contact_fz.clone())
        );
        // Both forms are valid messages of the contract.
        assert_eq!(first.validate(), Ok(()));
        assert_eq!(later.wire_parts(usize::MAX)[0].validate(), Ok(()));
        // A consumer keeps the statics of step 0 and makes the later messages whole.
        let mut kept = None;
        let mut m0 = first.clone();
        m0.complete(&mut kept).unwrap();
        assert_eq!(m0, first);
        let mut m7 = later.wire_parts(usize::MAX).remove(0);
        m7.complete(&mut kept).unwrap();
        assert_eq!(m7, later);
    }

    #[test]
    fn grain_states_without_statics_to_fill_in_are_refused() {
        let wire = states(4, 3).without_statics();
        assert_eq!(
            wire.clone().complete(&mut None),
            Err(MessageError::NoStatics { step: 4 })
        );
        let mut kept = states(0, 2).statics();
        assert_eq!(
            wire.clone().complete(&mut kept),
            Err(MessageError::StaticsCount {
                step: 4,
                expected: 2,
                got: 3
            })
        );
        // Statics half there: a malformed message.
        let mut half = states(5, 3).without_statics();
        half.diameter = vec![0.003; 3];
        assert!(matches!(
            half.validate(),
            Err(MessageError::Length {
                field: "diameter",
                expected: 0,
                got: 3,
                ..
            })
        ));
        // A non-finite value is named by grain id when the ids travel, by index when they do not.
        let mut bad = states(6, 3);
        bad.vz[1] = Real::NAN;
        assert!(matches!(
            bad.validate(),
            Err(MessageError::NonFiniteGrain {
                id: 11,
                field: "vz",
                ..
            })
        ));
        assert_eq!(
            bad.without_statics().validate(),
            Err(MessageError::NonFinite {
                step: 6,
                field: "vz",
                index: 1
            })
        );
        let mut short = states(0, 3);
        short.density.pop();
        assert!(matches!(
            short.validate(),
            Err(MessageError::Length {
                field: "density",
                ..
            })
        ));
    }

    #[test]
    fn parts_of_a_step_in_any_order_and_repeated_assemble_to_the_whole_step() {
        let whole = states(7, 2000);
        let parts = whole.wire_parts(PART_GRAINS);
        assert_eq!(
            parts
                .iter()
                .map(|p| (p.first, p.total, p.len()))
                .collect::<Vec<_>>(),
            vec![(0, 2000, 900), (900, 2000, 900), (1800, 2000, 200)]
        );
        assert!(parts
            .iter()
            .all(|p| p.ids.is_empty() && p.validate() == Ok(())));
        let mut a = Assembler::new();
        assert_eq!(a.push(parts[2].clone()), Ok(None));
        assert_eq!(a.push(parts[0].clone()), Ok(None));
        assert_eq!(a.push(parts[2].clone()), Ok(None), "a repeat is ignored");
        let got = a.push(parts[1].clone()).unwrap().expect("complete");
        assert_eq!(got, whole.without_statics());
        assert_eq!(a.unfinished(), 0);
        // Step 0 carries the statics in every part and assembles to the message the DEM made.
        let zero = states(0, 1801);
        let mut a = Assembler::new();
        let mut out = None;
        for p in zero.wire_parts(PART_GRAINS).into_iter().rev() {
            assert!(p.carries_statics());
            out = a.push(p).unwrap();
        }
        assert_eq!(out, Some(zero));
        // A step that fits one part is handed out at once; so is a step without grains.
        let small = states(3, 5);
        assert_eq!(Assembler::new().push(small.clone()), Ok(Some(small)));
        let empty = states(4, 0).wire_parts(PART_GRAINS);
        assert_eq!(empty.len(), 1);
        assert_eq!(
            Assembler::new().push(empty[0].clone()),
            Ok(Some(empty[0].clone()))
        );
        // Fluid samples the same way, and a completed step drops an unfinished older one.
        let f = FluidSampleSet {
            version: CONTRACT_VERSION,
            step: 9,
            time: 0.045,
            first: 0,
            total: 1000,
            u: (0..1000).map(|i| i as Real).collect(),
            w: vec![0.5; 1000],
            density: vec![1000.0; 1000],
            v: vec![],
        };
        let fp = f.parts(PART_GRAINS);
        let mut a = Assembler::new();
        let mut old = f.clone();
        old.step = 8;
        assert_eq!(a.push(old.parts(PART_GRAINS).remove(0)), Ok(None));
        assert_eq!(a.push(fp[1].clone()), Ok(None));
        assert_eq!(a.unfinished(), 2);
        assert_eq!(a.push(fp[0].clone()), Ok(Some(f)));
        assert_eq!(a.unfinished(), 0);
    }

    #[test]
    fn parts_that_do_not_fit_their_step_disagree_or_overlap_are_refused() {
        let parts = states(5, 1000).wire_parts(PART_GRAINS);
        let mut beyond = parts[1].clone();
        beyond.first = 901;
        assert_eq!(
            Assembler::new().push(beyond),
            Err(MessageError::PartRange {
                step: 5,
                first: 901,
                count: 100,
                total: 1000
            })
        );
        let mut empty = parts[1].clone();
        empty.x.clear();
        assert!(matches!(
            Assembler::new().push(empty),
            Err(MessageError::PartRange { count: 0, .. })
        ));
        let mut a = Assembler::new();
        a.push(parts[0].clone()).unwrap();
        let mut other_total = parts[1].clone();
        other_total.total = 1001;
        assert_eq!(
            a.push(other_total),
            Err(MessageError::PartTotal {
                step: 5,
                expected: 1000,
                got: 1001
            })
        );
        // Shifted into the part held (from grain 899), or a longer part from the same grain.
        let shifted = states(5, 1000).slice(0, 101);
        let mut shifted = shifted;
        shifted.place(899, 1000);
        assert_eq!(
            a.push(shifted),
            Err(MessageError::PartOverlap {
                step: 5,
                first: 899,
                count: 101
            })
        );
        let mut longer = states(5, 1000).without_statics().slice(0, 950);
        longer.place(0, 1000);
        assert!(matches!(
            a.push(longer),
            Err(MessageError::PartOverlap { first: 0, .. })
        ));
        // Refusals leave what was held: the right part still completes the step.
        assert!(a.push(parts[1].clone()).unwrap().is_some());
    }

    #[test]
    fn a_part_after_step_zero_travels_unfragmented_on_loopback() {
        // RustDDS sends a payload unfragmented when it fits the interface MTU less the IPv4, UDP
        // and RTPS headers (48), a heartbeat (32) and the DATA submessage (48): on loopback
        // (MTU 65,536) 65,408 bytes.
        let parts = states(5, 100_000).wire_parts(PART_GRAINS);
        assert_eq!(parts.len(), 100_000usize.div_ceil(PART_GRAINS));
        let largest = parts.iter().map(|p| p.to_cdr().len()).max().unwrap();
        assert!(largest <= 65_536 - 48 - 32 - 48, "{largest} bytes");
        assert!(largest > 64 * PART_GRAINS, "{largest} bytes");
    }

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
