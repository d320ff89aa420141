//! Scenario files: every parameter of docs/model.md §1 and §4 with its unit and default.
//!
//! A scenario is TOML; [`DEFAULT_TOML`] (the paper's 10 cm case, embedded in the binary and printed by
//! `dumpsim scenario show`) documents every key with its unit and default. Unknown keys are refused by
//! serde (`deny_unknown_fields`), and [`Scenario::validate`] refuses impossible values with the key
//! and the allowed range. [`Scenario::default`] and the embedded file are the same scenario (a test
//! checks it), so the documentation cannot drift from the code.

pub mod barge;
pub mod barge3;
pub mod modes;
pub mod repose;
pub mod repose3;
pub mod resources;
mod sections;
pub mod shields;
mod validate;

pub use modes::{Choice, CouplingMode, Exchange, FluidModel};
pub use sections::*;
pub use validate::MAX_NAME_LEN;

use crate::coupling::drag::{Medium, WaterParameters};
use crate::dem::contact_law::{self, ContactParameters};
use crate::math::Real;
use serde::{Deserialize, Serialize};

/// The embedded default scenario (paper, 10 cm depth), with a comment on every key.
pub const DEFAULT_TOML: &str = include_str!("default.toml");

/// Errors reading or checking a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}: {source}")]
    Io {
        /// The scenario file as given.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// TOML syntax, an unknown key or a wrongly typed value.
    #[error("scenario {origin}: {message}")]
    Parse {
        /// Where the text came from.
        origin: String,
        /// The parser's message (names the key and the line).
        message: String,
    },
    /// A value outside its allowed range.
    #[error("scenario key `{key}` = {value}: {allowed}")]
    Invalid {
        /// Dotted key.
        key: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
}

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Name for output folders.
    pub name: String,
    /// 2: the paper's plane of disks in a plane flow; 3: spheres in a 3D flow (docs/model.md §6).
    pub dimensions: u8,
    /// Water and gravity.
    pub water: WaterSection,
    /// Tank width.
    pub tank: TankSection,
    /// Barge position, size and opening.
    pub barge: BargeSection,
    /// Load.
    pub grains: GrainSection,
    /// Grain contact law (docs/model.md §1.1).
    pub contact: ContactSection,
    /// Fluid force on grains.
    pub fluid_force: FluidForceSection,
    /// DEM time step and neighbour search.
    pub dem: DemSection,
    /// Settling the load in the closed barge before the release.
    pub fill: FillSection,
    /// End time, rest criterion and time-series sampling.
    pub run: RunSection,
    /// The MAC solver: cell size, advection, CFL, pressure tolerance.
    pub fluid: FluidSection,
    /// Coupling interval, mode and exchange order.
    pub coupling: CouplingSection,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "paper-10cm".into(),
            dimensions: 2,
            water: WaterSection::default(),
            tank: TankSection::default(),
            barge: BargeSection::default(),
            grains: GrainSection::default(),
            contact: ContactSection::default(),
            fluid_force: FluidForceSection::default(),
            dem: DemSection::default(),
            fill: FillSection::default(),
            run: RunSection::default(),
            fluid: FluidSection::default(),
            coupling: CouplingSection::default(),
        }
    }
}

impl Scenario {
    /// Parses TOML text; `origin` names it in messages.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        s.validate()?;
        if let Some(b) = s.coupling.bed_support {
            tracing::warn!(
                "scenario {origin}: coupling.bed_support = {b} is no longer used and is ignored: density coupling now loads the fluid with the part of each grain's weight that its contacts do not carry (docs/model.md §2.1)"
            );
        }
        Ok(s)
    }

    /// Reads and validates a scenario file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The scenario as TOML (without comments).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot serialise scenario: {e}\n"))
    }

    /// FNV-1a (64 bit) of [`Scenario::to_toml`]: what both nodes compare in their `Hello` and
    /// what a recording names in its metadata, so that two loads of the same scenario agree and any
    /// changed value (even one bit of a float) disagrees.
    pub fn digest(&self) -> u64 {
        let mut h = crate::digest::Fnv64::new();
        h.bytes(self.to_toml().as_bytes());
        h.finish()
    }

    /// Mass of the lightest grain the size distribution can produce (kg).
    pub fn min_grain_mass(&self) -> Real {
        self.grains.density * crate::math::sphere_volume(self.grains.size.min_diameter())
    }

    /// The contact law's parameters.
    pub fn contact_parameters(&self) -> ContactParameters {
        let c = &self.contact;
        let zeta = contact_law::damping_ratio(c.restitution, c.damping_calibration);
        ContactParameters {
            normal_stiffness: c.normal_stiffness,
            tangential_stiffness: c.normal_stiffness / (2.0 * (1.0 + c.poisson_ratio)),
            normal_damping_ratio: zeta,
            tangential_damping_ratio: zeta,
            friction: c.friction,
            wall_friction: c.wall_friction,
            rolling_friction: if self.dimensions == 3 {
                c.rolling_friction_3d
            } else {
                c.rolling_friction
            },
            rolling_damping_ratio: c.rolling_damping,
        }
    }

    /// The DEM time step (s): fixed, or t_c / fraction on the lightest pair.
    pub fn dem_time_step(&self) -> Real {
        match self.dem.time_step {
            TimeStep::Fixed(dt) => dt,
            TimeStep::Auto => {
                self.contact_parameters()
                    .contact_time(0.5 * self.min_grain_mass())
                    / self.dem.contact_time_fraction
            }
        }
    }

    /// The water and fluid-force model for the DEM.
    pub fn medium(&self) -> Medium {
        Medium::Water(WaterParameters {
            surface: self.water.depth,
            density: self.water.density,
            kinematic_viscosity: self.water.kinematic_viscosity,
            drag: self.fluid_force.drag,
            added_mass_coefficient: self.fluid_force.added_mass_coefficient,
            added_inertia_coefficient: self.fluid_force.added_inertia_coefficient,
            mixture_buoyancy: self.fluid_force.mixture_buoyancy,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_file_is_the_default_scenario() {
        let s = Scenario::from_toml(DEFAULT_TOML, "embedded").unwrap();
        assert_eq!(s, Scenario::default());
    }
}
