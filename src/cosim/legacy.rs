//! Recordings of contract versions 1 and 2: decoded by their leading `version` into the current
//! types ([`decode_grain_states`], [`decode_fluid_samples`]); such steps are always whole.

use super::messages::{FluidSampleSet, GrainStates};
use super::wire::{CdrReader, WireError, WireMessage};

/// Reads the leading `version` of a CDR message (all messages of the contract begin with it).
fn leading_version(bytes: &[u8]) -> Result<u32, WireError> {
    CdrReader::new(bytes)?.u32("version")
}

/// Decodes grain states of any contract version: versions 1 and 2 have no `first` and `total`
/// (a whole step), version 3 and later the layout of `GrainStates.msg`.
pub fn decode_grain_states(bytes: &[u8]) -> Result<GrainStates, WireError> {
    if leading_version(bytes)? >= 3 {
        return GrainStates::from_cdr(bytes);
    }
    let m = layouts::GrainStates::from_cdr(bytes)?;
    let total = m.x.len() as u32;
    Ok(GrainStates {
        version: m.version,
        step: m.step,
        time: m.time,
        first: 0,
        total,
        ids: m.ids,
        x: m.x,
        z: m.z,
        vx: m.vx,
        vz: m.vz,
        omega: m.omega,
        diameter: m.diameter,
        density: m.density,
        fluid_fx: m.fluid_fx,
        fluid_fz: m.fluid_fz,
        contact_fz: m.contact_fz,
    })
}

/// Decodes fluid samples of any contract version (versions 1 and 2: a whole step, no `first` and
/// `total`).
pub fn decode_fluid_samples(bytes: &[u8]) -> Result<FluidSampleSet, WireError> {
    if leading_version(bytes)? >= 3 {
        return FluidSampleSet::from_cdr(bytes);
    }
    let m = layouts::FluidSamples::from_cdr(bytes)?;
    Ok(FluidSampleSet {
        version: m.version,
        step: m.step,
        time: m.time,
        first: 0,
        total: m.u.len() as u32,
        u: m.u,
        w: m.w,
        density: m.density,
    })
}

/// The layouts of contract versions 1 and 2, for reading old recordings.
mod layouts {
    use super::super::wire::wire_message;
    use crate::math::Real;

    wire_message! {
        /// `GrainStates` of contract versions 1 and 2 (no `first`, `total`).
        #[derive(Debug, Clone, PartialEq, Default)]
        pub struct GrainStates: "dumpsim_msgs/msg/GrainStates" {
            /// Contract version.
            pub version: u32,
            /// Coupling step index.
            pub step: u64,
            /// Simulated time (s).
            pub time: Real,
            /// Grain ids.
            pub ids: Vec<u32>,
            /// Centre x (m).
            pub x: Vec<Real>,
            /// Centre z (m).
            pub z: Vec<Real>,
            /// Velocity x (m/s).
            pub vx: Vec<Real>,
            /// Velocity z (m/s).
            pub vz: Vec<Real>,
            /// Angular velocity (rad/s).
            pub omega: Vec<Real>,
            /// Diameter (m).
            pub diameter: Vec<Real>,
            /// Material density (kg/m³).
            pub density: Vec<Real>,
            /// Fluid force x (N).
            pub fluid_fx: Vec<Real>,
            /// Fluid force z (N).
            pub fluid_fz: Vec<Real>,
            /// Vertical contact force (N).
            pub contact_fz: Vec<Real>,
        }
    }

    wire_message! {
        /// `FluidSamples` of contract versions 1 and 2 (no `first`, `total`).
        #[derive(Debug, Clone, PartialEq, Default)]
        pub struct FluidSamples: "dumpsim_msgs/msg/FluidSamples" {
            /// Contract version.
            pub version: u32,
            /// Coupling step index.
            pub step: u64,
            /// Simulated time (s).
            pub time: Real,
            /// Fluid velocity x (m/s).
            pub u: Vec<Real>,
            /// Fluid velocity z (m/s).
            pub w: Vec<Real>,
            /// Mixture density (kg/m³).
            pub density: Vec<Real>,
        }
    }
}
