//! Recordings of contract versions 1 to 3: decoded by their leading `version` into the current
//! types ([`decode_grain_states`], [`decode_fluid_samples`], [`decode_fluid_field`]). Versions 1
//! and 2 have no parts (a step is whole); versions 1 to 3 are 2D (no `y`, `vy`, spin vector,
//! `fluid_fy`, `v` and the field's `ny`, `dy`, `periodic_y`, `v`, which version 4 appends).

use super::messages::{FluidField, FluidSampleSet, GrainStates};
use super::wire::{CdrReader, WireError, WireMessage};

/// Reads the leading `version` of a CDR message (all messages of the contract begin with it).
fn leading_version(bytes: &[u8]) -> Result<u32, WireError> {
    CdrReader::new(bytes)?.u32("version")
}

/// Decodes grain states of any contract version: versions 1 and 2 have no `first` and `total`
/// (a whole step), version 3 has no 3D arrays, version 4 and later the layout of
/// `GrainStates.msg`.
pub fn decode_grain_states(bytes: &[u8]) -> Result<GrainStates, WireError> {
    let version = leading_version(bytes)?;
    if version >= 4 {
        return GrainStates::from_cdr(bytes);
    }
    let m = if version == 3 {
        layouts::GrainStates3::from_cdr(bytes)?
    } else {
        let m = layouts::GrainStates::from_cdr(bytes)?;
        layouts::GrainStates3 {
            version: m.version,
            step: m.step,
            time: m.time,
            first: 0,
            total: m.x.len() as u32,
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
        }
    };
    Ok(GrainStates {
        version: m.version,
        step: m.step,
        time: m.time,
        first: m.first,
        total: m.total,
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
        ..GrainStates::default()
    })
}

/// Decodes fluid samples of any contract version (versions 1 and 2: a whole step, no `first` and
/// `total`; versions 1 to 3: no `v`).
pub fn decode_fluid_samples(bytes: &[u8]) -> Result<FluidSampleSet, WireError> {
    let version = leading_version(bytes)?;
    if version >= 4 {
        return FluidSampleSet::from_cdr(bytes);
    }
    if version == 3 {
        let m = layouts::FluidSamples3::from_cdr(bytes)?;
        return Ok(FluidSampleSet {
            version: m.version,
            step: m.step,
            time: m.time,
            first: m.first,
            total: m.total,
            u: m.u,
            w: m.w,
            density: m.density,
            v: vec![],
        });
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
        v: vec![],
    })
}

/// Decodes a fluid field of any contract version (versions 1 to 3: 2D, without `ny`, `dy`,
/// `periodic_y` and `v`).
pub fn decode_fluid_field(bytes: &[u8]) -> Result<FluidField, WireError> {
    if leading_version(bytes)? >= 4 {
        return FluidField::from_cdr(bytes);
    }
    let m = layouts::FluidField::from_cdr(bytes)?;
    Ok(FluidField {
        version: m.version,
        step: m.step,
        time: m.time,
        nx: m.nx,
        nz: m.nz,
        dx: m.dx,
        dz: m.dz,
        u: m.u,
        w: m.w,
        pressure: m.pressure,
        density: m.density,
        ..FluidField::default()
    })
}

/// The layouts of contract versions 1 to 3, for reading old recordings.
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

    wire_message! {
        /// `GrainStates` of contract version 3 (2D only, in parts).
        #[derive(Debug, Clone, PartialEq, Default)]
        pub struct GrainStates3: "dumpsim_msgs/msg/GrainStates" {
            /// Contract version.
            pub version: u32,
            /// Coupling step index.
            pub step: u64,
            /// Simulated time (s).
            pub time: Real,
            /// Index of the part's first grain.
            pub first: u32,
            /// Grains of the step.
            pub total: u32,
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
        /// `FluidSamples` of contract version 3.
        #[derive(Debug, Clone, PartialEq, Default)]
        pub struct FluidSamples3: "dumpsim_msgs/msg/FluidSamples" {
            /// Contract version.
            pub version: u32,
            /// Coupling step index.
            pub step: u64,
            /// Simulated time (s).
            pub time: Real,
            /// Index of the part's first grain.
            pub first: u32,
            /// Grains of the step.
            pub total: u32,
            /// Fluid velocity x (m/s).
            pub u: Vec<Real>,
            /// Fluid velocity z (m/s).
            pub w: Vec<Real>,
            /// Mixture density (kg/m³).
            pub density: Vec<Real>,
        }
    }

    wire_message! {
        /// `FluidField` of contract versions 1 to 3 (2D).
        #[derive(Debug, Clone, PartialEq, Default)]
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
            /// u faces (m/s).
            pub u: Vec<Real>,
            /// w faces (m/s).
            pub w: Vec<Real>,
            /// Pressure (Pa).
            pub pressure: Vec<Real>,
            /// Mixture density (kg/m³).
            pub density: Vec<Real>,
        }
    }
}
