//! Grain ↔ fluid coupling: the fluid force on a grain (drag laws, buoyancy, added mass) and the
//! per-grain fluid samples the DEM receives from whatever fluid source is in use.

pub mod deposition;
pub mod drag;
pub mod three;

use crate::math::{Real, Vector};

/// Fluid velocity and mixture density at each grain centre, in grain index order.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FluidSamples {
    /// Fluid velocity u_f interpolated at each grain (m/s).
    pub velocity: Vec<Vector>,
    /// Mixture density ρ interpolated at each grain (kg/m³).
    pub density: Vec<Real>,
}

impl FluidSamples {
    /// Still water for `n` grains: zero velocity, density `rho_w`.
    pub fn still(n: usize, rho_w: Real) -> Self {
        Self {
            velocity: vec![Vector::zeros(); n],
            density: vec![rho_w; n],
        }
    }

    /// Number of grains sampled.
    pub fn len(&self) -> usize {
        self.velocity.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.velocity.is_empty()
    }
}

/// Where the DEM takes the fluid state at the grains from during a step.
#[derive(Debug, Clone, Copy)]
pub enum FluidInput<'a> {
    /// Quiescent water everywhere (the default source).
    Still,
    /// Samples handed in by a fluid solver, one per grain.
    Samples(&'a FluidSamples),
}
