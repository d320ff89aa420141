//! Checkpoints: the whole state of one side of the lockstep at coupling step k, from which a run
//! goes on to the bits of the run that never stopped.
//!
//! **The cut.** A checkpoint of step k is taken where both sides stand between two intervals: the
//! DEM has advanced to t_k and its next command is `CheckEnd(k)` (it has not yet decided whether
//! the run ends there, nor published the states of step k); the fluid has answered the samples of
//! step k − 1 and awaits the grain states of step k (in serial and parallel exchange alike, see
//! [`super::protocol`]). Both sides are deterministic functions of their state and of what they
//! receive, so a DEM side restored from its checkpoint and given `CheckEnd(k)`, and a fluid side
//! restored from its checkpoint of the same step and awaiting step k, carry out exactly the
//! operations of the uninterrupted run from there on, and end on its digests.
//!
//! **What a side saves.** The DEM: every grain's state (positions, velocities, spins, masses, the
//! forces of the last step), the walls as the release left them, the neighbour list with each
//! pair's and each wall contact's tangential and rolling springs and the positions it was built at
//! (its rebuilds decide the order of the force sums), the fluid samples it holds, step and time
//! counters, the rest detector, the cloud's time series and the fill's report — all of the side's
//! state except the worker pool and per-grain constants that are recomputed bit for bit. The fluid:
//! every field with its ghosts, the pressure of the last solve (the next starts from it), the
//! predictor fields, time, step and the side's counters; grid, parameters and the pressure solver's
//! factors are rebuilt from the scenario. Nothing draws random numbers after the fill, so there is
//! no generator state to keep.
//!
//! **Encoding.** The payload is bincode 1 (little-endian, fixed-width integers; sequences as a u64
//! length and their elements) of the side's state types, so it is read back only by a build of the
//! same [`CHECKPOINT_FORMAT`] and physics: each checkpoint carries the format, the contract version,
//! [`physics_id`] (a digest of the committed golden physics digests, which change exactly when the
//! physics is meant to) and the scenario digest, and [`Checkpoint::check`] refuses a mismatch with
//! the reason. On the wire and in recordings a checkpoint travels as [`CheckpointPart`] messages on
//! `<ns>/checkpoint` (`msgs/msg/Checkpoint.msg`), each part at most [`CHECKPOINT_PART_BYTES`] of
//! payload, with the payload's size and FNV-1a digest in every part: [`CheckpointSet`] keeps only
//! checkpoints whose parts are all there and whose bytes match the digest, so a checkpoint cut
//! while it was written is never used (the one before it is).

use super::messages::CONTRACT_VERSION;
use super::wire::wire_message;
use crate::digest::Fnv64;
use crate::math::Real;
use crate::scenario::Scenario;
use bincode::Options;
use std::collections::BTreeMap;

/// Layout version of the checkpoint payloads (the state types as bincode writes them).
pub const CHECKPOINT_FORMAT: u32 = 1;

/// Payload bytes a [`CheckpointPart`] carries at most (one loopback datagram with its header).
pub const CHECKPOINT_PART_BYTES: usize = 60_000;

/// The digests of the committed physics (`tests/golden/default_scenario_first_steps.txt`).
const GOLDEN: &str = include_str!("../../tests/golden/default_scenario_first_steps.txt");

/// Digest of this build's physics: FNV-1a of the committed golden digests, the checkpoint format
/// and the contract version. A change meant to change the physics updates the golden file and so
/// this id; checkpoints of another id are refused.
pub fn physics_id() -> u64 {
    let mut h = Fnv64::new();
    h.bytes(GOLDEN.as_bytes());
    h.u64(CHECKPOINT_FORMAT as u64);
    h.u64(CONTRACT_VERSION as u64);
    h.finish()
}

/// Which side of the lockstep a checkpoint holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Side {
    /// The DEM.
    Dem,
    /// The fluid.
    Fluid,
}

impl crate::scenario::Choice for Side {
    const NAMES: &'static [(&'static str, Self)] = &[("dem", Side::Dem), ("fluid", Side::Fluid)];
}

impl Side {
    /// The `side` string on the wire.
    pub fn name(self) -> &'static str {
        crate::scenario::Choice::name(self)
    }
}

/// Whether a run that checkpoints every `every` coupling steps (0: never) writes one at the cut of
/// step `k`: at every multiple of `every` after step 0 (a run can start from the scenario there).
pub fn due(every: u64, k: u64) -> bool {
    every > 0 && k > 0 && k.is_multiple_of(every)
}

/// Why a checkpoint cannot be used.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum CheckpointError {
    /// Written by a build with another payload layout.
    #[error("checkpoint format {got}, this build reads format {CHECKPOINT_FORMAT}")]
    Format {
        /// Its format.
        got: u32,
    },
    /// Written under another contract version.
    #[error("checkpoint of contract version {got}, this build speaks version {CONTRACT_VERSION}")]
    Contract {
        /// Its version.
        got: u32,
    },
    /// Written by a build whose physics differs (another golden digest).
    #[error(
        "checkpoint written by a build with other physics (physics id {got:016x}, this build's \
         {ours:016x}): resuming would not give the bits of the run it came from"
    )]
    Physics {
        /// Its physics id.
        got: u64,
        /// This build's.
        ours: u64,
    },
    /// Of another scenario.
    #[error(
        "checkpoint of scenario digest {got:016x}, the scenario given has digest {ours:016x}: \
         resume with the scenario the run was started with"
    )]
    Scenario {
        /// Its scenario digest.
        got: u64,
        /// The given scenario's.
        ours: u64,
    },
    /// Of the other side or the other dimension.
    #[error("checkpoint of the {got} side in {got_dims}D where the {want} side in {want_dims}D was expected")]
    Kind {
        /// Its side.
        got: &'static str,
        /// Its dimensions.
        got_dims: u8,
        /// The side expected.
        want: &'static str,
        /// The dimensions expected.
        want_dims: u8,
    },
    /// The two sides' checkpoints are of different steps.
    #[error("the DEM's checkpoint is of step {dem}, the fluid's of step {fluid}: resume from a pair of one step")]
    Steps {
        /// The DEM's step.
        dem: u64,
        /// The fluid's step.
        fluid: u64,
    },
    /// The payload does not decode, or does not fit the side built from the scenario.
    #[error("checkpoint payload of the {side} side does not decode: {reason}")]
    Payload {
        /// Side.
        side: &'static str,
        /// What failed.
        reason: String,
    },
    /// The state could not be encoded.
    #[error("cannot encode the {side} side's checkpoint: {reason}")]
    Encode {
        /// Side.
        side: &'static str,
        /// What failed.
        reason: String,
    },
}

fn codec() -> impl Options {
    bincode::DefaultOptions::new()
        .with_fixint_encoding()
        .with_little_endian()
}

/// The payload of a side's state.
pub fn encode<T: serde::Serialize>(side: Side, state: &T) -> Result<Vec<u8>, CheckpointError> {
    codec()
        .serialize(state)
        .map_err(|e| CheckpointError::Encode {
            side: side.name(),
            reason: e.to_string(),
        })
}

/// A side's state from its payload (reading no more than the payload's bytes, so a corrupt length
/// cannot allocate beyond them).
pub fn decode<T: serde::de::DeserializeOwned>(
    side: Side,
    payload: &[u8],
) -> Result<T, CheckpointError> {
    codec()
        .with_limit(payload.len() as u64)
        .deserialize(payload)
        .map_err(|e| CheckpointError::Payload {
            side: side.name(),
            reason: e.to_string(),
        })
}

/// What a fluid side (2D or 3D) saves: its solver's [`crate::fluid::FluidState`] and its counters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FluidSideState {
    /// The solver's fields, time and step.
    pub fluid: crate::fluid::FluidState,
    /// Cells where φ was clipped at the last deposition.
    pub clipped: usize,
    /// Fluid steps taken.
    pub fluid_steps: u64,
    /// Pressure-solver iterations so far (0 for a direct solver).
    pub pressure_iterations: u64,
}

impl FluidSideState {
    /// Decodes a fluid side's payload, hands the solver's state to `restore` (which refuses one of
    /// another grid) and returns the counters: (clipped cells, fluid steps, pressure iterations).
    pub fn restore_with(
        payload: &[u8],
        restore: impl FnOnce(crate::fluid::FluidState) -> Result<(), String>,
    ) -> Result<(usize, u64, u64), CheckpointError> {
        let st: FluidSideState = decode(Side::Fluid, payload)?;
        restore(st.fluid).map_err(|reason| CheckpointError::Payload {
            side: "fluid",
            reason,
        })?;
        Ok((st.clipped, st.fluid_steps, st.pressure_iterations))
    }
}

/// One side's state at the cut of coupling step `step`.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// Whose state.
    pub side: Side,
    /// 2 or 3.
    pub dimensions: u8,
    /// Coupling step of the cut.
    pub step: u64,
    /// Simulated time of the cut (s).
    pub time: Real,
    /// Digest of the scenario ([`Scenario::digest`]).
    pub scenario_digest: u64,
    /// [`physics_id`] of the build that wrote it.
    pub physics: u64,
    /// Contract version.
    pub version: u32,
    /// [`CHECKPOINT_FORMAT`] of the build that wrote it.
    pub format: u32,
    /// The side's state, encoded.
    pub payload: Vec<u8>,
}

impl Checkpoint {
    /// A checkpoint of this build of step `step` of a run of scenario `s` (its dimensions; the
    /// time of the step, k Δt_c, as both sides count it).
    pub fn new(side: Side, step: u64, s: &Scenario, payload: Vec<u8>) -> Self {
        Self {
            side,
            dimensions: s.dimensions,
            step,
            time: step as Real * s.coupling.interval,
            scenario_digest: s.digest(),
            physics: physics_id(),
            version: CONTRACT_VERSION,
            format: CHECKPOINT_FORMAT,
            payload,
        }
    }

    /// Refuses a checkpoint this build cannot resume `s` from as the `side` in `dims` dimensions.
    pub fn check(&self, s: &Scenario, side: Side, dims: u8) -> Result<(), CheckpointError> {
        if self.format != CHECKPOINT_FORMAT {
            return Err(CheckpointError::Format { got: self.format });
        }
        if self.version != CONTRACT_VERSION {
            return Err(CheckpointError::Contract { got: self.version });
        }
        if self.physics != physics_id() {
            return Err(CheckpointError::Physics {
                got: self.physics,
                ours: physics_id(),
            });
        }
        if self.scenario_digest != s.digest() {
            return Err(CheckpointError::Scenario {
                got: self.scenario_digest,
                ours: s.digest(),
            });
        }
        if self.side != side || self.dimensions != dims {
            return Err(CheckpointError::Kind {
                got: self.side.name(),
                got_dims: self.dimensions,
                want: side.name(),
                want_dims: dims,
            });
        }
        Ok(())
    }

    /// FNV-1a digest of the payload.
    pub fn payload_digest(&self) -> u64 {
        let mut h = Fnv64::new();
        h.bytes(&self.payload);
        h.finish()
    }

    /// The checkpoint as messages of at most `per` payload bytes each (one part at least).
    pub fn parts(&self, per: usize) -> Vec<CheckpointPart> {
        let per = per.max(1);
        let chunks: Vec<&[u8]> = if self.payload.is_empty() {
            vec![&[]]
        } else {
            self.payload.chunks(per).collect()
        };
        let digest = self.payload_digest();
        let parts = chunks.len() as u32;
        chunks
            .into_iter()
            .enumerate()
            .map(|(k, c)| CheckpointPart {
                version: self.version,
                format: self.format,
                side: self.side.name().into(),
                dimensions: self.dimensions,
                step: self.step,
                time: self.time,
                scenario_digest: self.scenario_digest,
                physics: self.physics,
                part: k as u32,
                parts,
                size: self.payload.len() as u64,
                digest,
                data: c.to_vec(),
            })
            .collect()
    }
}

wire_message! {
    /// One part of a checkpoint (`msgs/msg/Checkpoint.msg`): the header of the whole checkpoint
    /// and a slice of its payload.
    #[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
    pub struct CheckpointPart: "dumpsim_msgs/msg/Checkpoint" {
        /// Contract version.
        pub version: u32,
        /// Payload layout ([`CHECKPOINT_FORMAT`]).
        pub format: u32,
        /// `dem` or `fluid`.
        pub side: String,
        /// 2 or 3.
        pub dimensions: u8,
        /// Coupling step of the cut.
        pub step: u64,
        /// Simulated time of the cut (s).
        pub time: Real,
        /// Digest of the scenario.
        pub scenario_digest: u64,
        /// Physics id of the writing build.
        pub physics: u64,
        /// Index of this part.
        pub part: u32,
        /// Parts of the checkpoint.
        pub parts: u32,
        /// Payload bytes of the whole checkpoint.
        pub size: u64,
        /// FNV-1a 64 digest of the whole payload.
        pub digest: u64,
        /// This part's bytes of the payload.
        pub data: Vec<u8>,
    }
}

/// The parts of one checkpoint gathered so far: its first part's header (without data) and the
/// data by part index.
#[derive(Debug, Clone)]
struct Gathering {
    header: CheckpointPart,
    data: BTreeMap<u32, Vec<u8>>,
}

/// Whether two parts belong to the same checkpoint: every header field but the part index agrees.
fn same_checkpoint(a: &CheckpointPart, b: &CheckpointPart) -> bool {
    (a.version, a.format, &a.side, a.dimensions, a.step)
        == (b.version, b.format, &b.side, b.dimensions, b.step)
        && a.time.to_bits() == b.time.to_bits()
        && (a.scenario_digest, a.physics, a.parts, a.size, a.digest)
            == (b.scenario_digest, b.physics, b.parts, b.size, b.digest)
}

/// Checkpoints put together from their parts, in any order; repeats ignored. A checkpoint is
/// complete once its parts are all there, agree on the header, and its bytes have the size and
/// digest they announce; it is put together and checked once, when its last part arrives.
#[derive(Debug, Clone, Default)]
pub struct CheckpointSet {
    gathering: BTreeMap<(u64, Side), Gathering>,
    complete: BTreeMap<(u64, Side), Checkpoint>,
    /// Parts that could not belong to any checkpoint (unknown side, part index beyond the count,
    /// a header that disagrees with the checkpoint's other parts), and checkpoints whose bytes did
    /// not match their digest.
    pub refused: usize,
}

impl CheckpointSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes one part.
    pub fn add(&mut self, p: CheckpointPart) {
        let Ok(side) = <Side as crate::scenario::Choice>::parse(&p.side) else {
            self.refused += 1;
            return;
        };
        let key = (p.step, side);
        if p.part >= p.parts || self.complete.contains_key(&key) {
            self.refused += usize::from(p.part >= p.parts);
            return;
        }
        let g = self.gathering.entry(key).or_insert_with(|| Gathering {
            header: CheckpointPart {
                data: Vec::new(),
                ..p.clone()
            },
            data: BTreeMap::new(),
        });
        if !same_checkpoint(&g.header, &p) {
            self.refused += 1;
            return;
        }
        g.data.entry(p.part).or_insert(p.data);
        if g.data.len() < g.header.parts as usize {
            return;
        }
        let Some(g) = self.gathering.remove(&key) else {
            return;
        };
        let h = g.header;
        let c = Checkpoint {
            side,
            dimensions: h.dimensions,
            step: h.step,
            time: h.time,
            scenario_digest: h.scenario_digest,
            physics: h.physics,
            version: h.version,
            format: h.format,
            payload: g.data.into_values().flatten().collect(),
        };
        if c.payload.len() as u64 == h.size && c.payload_digest() == h.digest {
            self.complete.insert(key, c);
        } else {
            self.refused += 1;
        }
    }

    /// The complete checkpoint of `side` at `step`, if there is one.
    pub fn get(&self, step: u64, side: Side) -> Option<&Checkpoint> {
        self.complete.get(&(step, side))
    }

    /// The steps with a complete checkpoint of both sides, ascending.
    pub fn complete_steps(&self) -> Vec<u64> {
        self.complete
            .keys()
            .filter(|(k, side)| *side == Side::Dem && self.get(*k, Side::Fluid).is_some())
            .map(|(k, _)| *k)
            .collect()
    }

    /// Steps with some part of a checkpoint but not a complete pair (cut while written, or one side
    /// never wrote it), ascending.
    pub fn incomplete_steps(&self) -> Vec<u64> {
        let complete = self.complete_steps();
        let mut steps: Vec<u64> = (self.gathering.keys())
            .chain(self.complete.keys())
            .map(|(k, _)| *k)
            .filter(|k| !complete.contains(k))
            .collect();
        steps.sort_unstable();
        steps.dedup();
        steps
    }

    /// The latest complete pair (DEM, fluid) at a simulated time no later than `at` (any time when
    /// `None`).
    pub fn latest(&self, at: Option<Real>) -> Option<(&Checkpoint, &Checkpoint)> {
        self.complete_steps().into_iter().rev().find_map(|k| {
            let d = self.get(k, Side::Dem)?;
            if at.is_some_and(|t| d.time > t + 1e-12) {
                return None;
            }
            Some((d, self.get(k, Side::Fluid)?))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checkpoint of the default scenario (5 ms steps: step 20 is at 0.1 s).
    fn sample(payload: Vec<u8>, side: Side, step: u64) -> Checkpoint {
        Checkpoint::new(side, step, &Scenario::default(), payload)
    }

    #[test]
    fn a_checkpoint_cut_into_parts_comes_back_whole_in_any_order() {
        let bytes: Vec<u8> = (0..250_000u32).map(|k| (k * 7 % 251) as u8).collect();
        let c = sample(bytes, Side::Dem, 40);
        let f = sample(vec![1, 2, 3], Side::Fluid, 40);
        let mut parts = c.parts(CHECKPOINT_PART_BYTES);
        assert_eq!(parts.len(), 5);
        parts.reverse();
        let mut set = CheckpointSet::new();
        for p in parts.iter().chain(f.parts(CHECKPOINT_PART_BYTES).iter()) {
            set.add(p.clone());
            set.add(p.clone());
        }
        assert_eq!(set.get(40, Side::Dem), Some(&c));
        assert_eq!(set.latest(None), Some((&c, &f)));
        assert_eq!(set.refused, 0);
    }

    #[test]
    fn a_checkpoint_missing_a_part_or_with_altered_bytes_is_not_used() {
        let early = sample(vec![9; 1000], Side::Dem, 20);
        let early_f = sample(vec![8; 10], Side::Fluid, 20);
        let late = sample(vec![7; 1000], Side::Dem, 40);
        let late_f = sample(vec![6; 10], Side::Fluid, 40);
        let mut set = CheckpointSet::new();
        for c in [&early, &early_f, &late_f] {
            for p in c.parts(300) {
                set.add(p);
            }
        }
        // The late DEM checkpoint cut while it was written: its last part never arrived.
        let mut late_parts = late.parts(300);
        late_parts.pop();
        for p in late_parts.clone() {
            set.add(p);
        }
        assert_eq!(set.complete_steps(), vec![20]);
        assert_eq!(set.incomplete_steps(), vec![40]);
        assert_eq!(set.latest(None).map(|(d, _)| d.step), Some(20));
        // Every part there, but one byte changed: the digest refuses it.
        let mut all = late.parts(300);
        all[1].data[5] ^= 1;
        let mut set2 = CheckpointSet::new();
        for p in all.into_iter().chain(late_f.parts(300)) {
            set2.add(p);
        }
        assert_eq!(set2.latest(None), None);
        assert_eq!(set2.refused, 1);
        // `at` picks an earlier checkpoint.
        for p in late.parts(300) {
            set.add(p);
        }
        assert_eq!(set.latest(None).map(|(d, _)| d.step), Some(40));
        assert_eq!(set.latest(Some(0.15)).map(|(d, _)| d.step), Some(20));
        assert_eq!(set.latest(Some(0.05)), None);
    }

    #[test]
    fn checkpoints_of_another_scenario_side_physics_contract_or_format_are_refused() {
        let s = Scenario::default();
        let c = sample(vec![], Side::Dem, 1);
        assert_eq!(c.check(&s, Side::Dem, 2), Ok(()));
        let mut other = s.clone();
        other.grains.seed += 1;
        assert!(matches!(
            c.check(&other, Side::Dem, 2),
            Err(CheckpointError::Scenario { .. })
        ));
        assert!(matches!(
            c.check(&s, Side::Fluid, 2),
            Err(CheckpointError::Kind { .. })
        ));
        assert!(matches!(
            c.check(&s, Side::Dem, 3),
            Err(CheckpointError::Kind { .. })
        ));
        let mut p = c.clone();
        p.physics ^= 1;
        assert!(matches!(
            p.check(&s, Side::Dem, 2),
            Err(CheckpointError::Physics { .. })
        ));
        let mut v = c.clone();
        v.version -= 1;
        assert!(matches!(
            v.check(&s, Side::Dem, 2),
            Err(CheckpointError::Contract { .. })
        ));
        let mut f = c.clone();
        f.format += 1;
        assert!(matches!(
            f.check(&s, Side::Dem, 2),
            Err(CheckpointError::Format { .. })
        ));
        let garbage: Result<Vec<Real>, _> = decode(Side::Dem, &[0xff; 16]);
        assert!(matches!(garbage, Err(CheckpointError::Payload { .. })));
    }
}
