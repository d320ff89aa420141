//! The sections of a scenario file, one struct per TOML table, each with its defaults (the
//! paper's 10 cm case; units in the field docs and in `default.toml`).

use crate::coupling::drag::DragLaw;
use crate::dem::contact_law::DampingCalibration;
use crate::dem::generation::SizeDistribution;
use crate::math::Real;
use serde::{Deserialize, Serialize};

use super::modes::{CouplingMode, Exchange};

/// Water and gravity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WaterSection {
    /// Water depth h (m).
    pub depth: Real,
    /// Water density ρw (kg/m³).
    pub density: Real,
    /// Kinematic viscosity ν (m²/s).
    pub kinematic_viscosity: Real,
    /// Gravitational acceleration g (m/s²).
    pub gravity: Real,
}

impl Default for WaterSection {
    fn default() -> Self {
        Self {
            depth: 0.10,
            density: 998.2,
            kinematic_viscosity: 1.004e-6,
            gravity: 9.81,
        }
    }
}

/// The tank.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TankSection {
    /// Tank width W (m).
    pub width: Real,
    /// 3D only: the tank's length L_y along the barge (m).
    pub length: Real,
    /// 3D only: what bounds the tank in y.
    pub sides: Sides,
}

impl Default for TankSection {
    fn default() -> Self {
        Self {
            width: 2.0,
            length: 0.025,
            sides: Sides::Periodic,
        }
    }
}

/// What bounds a 3D tank at y = 0 and y = L_y.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Sides {
    /// Periodic: a slice of a long barge in a long flume.
    #[default]
    Periodic,
    /// No-slip walls for the water, walls for the grains: a flume of that width.
    Walls,
}

/// How the barge bottom opens.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Opening {
    /// Removed at once at t = 0.
    #[default]
    Instant,
    /// Split in two halves that slide apart at `barge.opening_speed`.
    Sliding,
}

/// The barge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BargeSection {
    /// Inner width (m).
    pub inner_width: Real,
    /// x of the centre (m).
    pub center: Real,
    /// Side wall height above the bottom (m).
    pub wall_height: Real,
    /// Opening mode.
    pub opening: Opening,
    /// Speed at which each half of a sliding bottom moves outward (m/s).
    pub opening_speed: Real,
    /// Height of the barge bottom above the water surface (m); negative when it is submerged.
    pub bottom_height: Real,
    /// 3D only: the barge's length along y (m), centred in the tank; `None`: it spans the tank.
    pub length: Option<Real>,
}

impl Default for BargeSection {
    fn default() -> Self {
        Self {
            inner_width: 0.05,
            center: 1.0,
            wall_height: 0.15,
            opening: Opening::Instant,
            opening_speed: 0.1,
            bottom_height: 0.0,
            length: None,
        }
    }
}

/// The load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GrainSection {
    /// Number of grains.
    pub count: usize,
    /// Material density ρs (kg/m³).
    pub density: Real,
    /// Generation seed.
    pub seed: u64,
    /// Size distribution.
    pub size: SizeDistribution,
}

impl Default for GrainSection {
    fn default() -> Self {
        Self {
            count: 300,
            density: 2650.0,
            seed: 1,
            size: SizeDistribution::default(),
        }
    }
}

/// The default rolling friction μ_r: the value whose angle of repose under water lies in the band
/// of coarse natural sand (`dumpsim calibrate repose`; README, "Rolling resistance").
pub const DEFAULT_ROLLING_FRICTION: Real = 0.25;

/// The default rolling friction of spheres: the smallest μ_r whose 3D heap under water stands at
/// 30–35° (`dumpsim calibrate repose --dimensions 3`: 30.2 ± 0.6° at 0.3, 27.9 ± 0.9° at 0.2).
pub const DEFAULT_ROLLING_FRICTION_3D: Real = 0.3;

/// Contact law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSection {
    /// K_n (N/m).
    pub normal_stiffness: Real,
    /// ν_p, giving K_s = K_n / (2(1 + ν_p)).
    pub poisson_ratio: Real,
    /// Grain–grain μ.
    pub friction: Real,
    /// Grain–wall μ.
    pub wall_friction: Real,
    /// Restitution e.
    pub restitution: Real,
    /// ζ(e) calibration.
    pub damping_calibration: DampingCalibration,
    /// Rolling friction μ_r (docs/model.md §1.1b), grain–grain and grain–wall, of the disks (2D).
    pub rolling_friction: Real,
    /// Rolling friction μ_r of the spheres (3D), calibrated on the 3D angle of repose.
    pub rolling_friction_3d: Real,
    /// Damping ratio η_r of the rolling dashpot.
    pub rolling_damping: Real,
}

impl Default for ContactSection {
    fn default() -> Self {
        Self {
            normal_stiffness: 2.0e4,
            poisson_ratio: 0.25,
            friction: 0.5,
            wall_friction: 0.5,
            restitution: 0.3,
            damping_calibration: DampingCalibration::NoTension,
            rolling_friction: DEFAULT_ROLLING_FRICTION,
            rolling_friction_3d: DEFAULT_ROLLING_FRICTION_3D,
            rolling_damping: 0.3,
        }
    }
}

/// Fluid force on grains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FluidForceSection {
    /// Drag law.
    pub drag: DragLaw,
    /// C_m.
    pub added_mass_coefficient: Real,
    /// I'/I.
    pub added_inertia_coefficient: Real,
    /// Mixture density in buoyancy.
    pub mixture_buoyancy: bool,
}

impl Default for FluidForceSection {
    fn default() -> Self {
        Self {
            drag: DragLaw::default(),
            added_mass_coefficient: 0.5,
            added_inertia_coefficient: 0.0,
            mixture_buoyancy: false,
        }
    }
}

/// The DEM time step: automatic or fixed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum TimeStep {
    /// t_c / contact_time_fraction on the lightest pair.
    #[default]
    Auto,
    /// A fixed step (s).
    Fixed(Real),
}

impl Serialize for TimeStep {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            TimeStep::Auto => s.serialize_str("auto"),
            TimeStep::Fixed(v) => s.serialize_f64(*v),
        }
    }
}

impl<'de> Deserialize<'de> for TimeStep {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = TimeStep;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"auto\" or a time step in seconds")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<TimeStep, E> {
                if v == "auto" {
                    Ok(TimeStep::Auto)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
                }
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<TimeStep, E> {
                Ok(TimeStep::Fixed(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<TimeStep, E> {
                Ok(TimeStep::Fixed(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// DEM numerics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DemSection {
    /// The DEM step Δt: `"auto"` (t_c / `contact_time_fraction`) or fixed seconds.
    pub time_step: TimeStep,
    /// t_c/Δt for the automatic step.
    pub contact_time_fraction: Real,
    /// Skin as a fraction of the largest diameter.
    pub skin: Real,
}

impl Default for DemSection {
    fn default() -> Self {
        Self {
            time_step: TimeStep::Auto,
            contact_time_fraction: 25.0,
            skin: 0.25,
        }
    }
}

/// Filling the barge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FillSection {
    /// Longest settling time (s).
    pub max_time: Real,
    /// Rest speed (m/s).
    pub rest_speed: Real,
    /// Rest duration (s).
    pub rest_duration: Real,
}

impl Default for FillSection {
    fn default() -> Self {
        Self {
            max_time: 3.0,
            rest_speed: 0.001,
            rest_duration: 0.05,
        }
    }
}

/// Running the dump.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSection {
    /// End time after release (s).
    pub end_time: Real,
    /// Rest speed (m/s).
    pub rest_speed: Real,
    /// Rest duration (s).
    pub rest_duration: Real,
    /// Share of the grains that must rest for the run to end by rest (0 < f ≤ 1; 1, the default,
    /// is docs/model.md §4's rule: every grain). Below 1 a dump ends once the deposit has formed
    /// instead of waiting for the last grains a vortex keeps aloft; those grains are left where
    /// they are. Not written when 1, so a default scenario file is unchanged.
    #[serde(skip_serializing_if = "every_grain")]
    pub rest_fraction: Real,
    /// Time-series interval (s).
    pub sample_interval: Real,
}

/// Whether `rest_fraction` asks for every grain (the default, not written).
fn every_grain(f: &Real) -> bool {
    *f == 1.0
}

impl Default for RunSection {
    fn default() -> Self {
        Self {
            end_time: 10.0,
            rest_speed: 0.001,
            rest_duration: 0.1,
            rest_fraction: 1.0,
            sample_interval: 0.01,
        }
    }
}

/// The fluid solver on the tank.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FluidSection {
    /// Cell size (m).
    pub cell_size: Real,
    /// Slab thickness b (m).
    pub slab_thickness: Real,
    /// Advection scheme.
    pub advection: crate::fluid::Advection,
    /// Pressure relative residual.
    pub pressure_tolerance: Real,
    /// CFL limit.
    pub cfl: Real,
}

impl Default for FluidSection {
    fn default() -> Self {
        Self {
            cell_size: 0.005,
            slab_thickness: 0.003,
            advection: crate::fluid::Advection::VanLeer,
            pressure_tolerance: 1e-10,
            cfl: 0.5,
        }
    }
}

/// The coupling in time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CouplingSection {
    /// How the grains drive the fluid.
    pub mode: CouplingMode,
    /// Serial or parallel exchange.
    pub exchange: Exchange,
    /// Coupling interval Δt_f (s).
    pub interval: Real,
    /// Density coupling: the fluid also receives the reaction of the horizontal fluid force on the
    /// grains (the mixture density carries only the vertical exchange).
    pub density_drag: bool,
    /// The threshold rule of earlier versions (a grain counted as bed once its contacts carried this
    /// fraction of its weight), replaced by the weight accounting of docs/model.md §2.1. Still read so
    /// that older scenario files and recordings load; ignored, with a warning.
    #[serde(default, skip_serializing)]
    pub bed_support: Option<Real>,
}

impl Default for CouplingSection {
    fn default() -> Self {
        Self {
            mode: Default::default(),
            exchange: Default::default(),
            interval: 0.005,
            density_drag: true,
            bed_support: None,
        }
    }
}
