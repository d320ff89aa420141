//! Grains as a structure of arrays with stable ids.
//!
//! Each grain is a sphere of diameter d whose centre moves in the x–z plane and which spins about y
//! (docs/model.md §1): mass m = ρs π d³/6, moment of inertia I = m d²/10, volume V = π d³/6, projected
//! area A = π d²/4. Indices may be reordered internally; `id` never changes.

use crate::math::{sphere_area, sphere_volume, Real, Vector};

/// The grains of a simulation, one array per field.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct GrainSet {
    /// Stable identifier of each grain.
    pub id: Vec<u32>,
    /// Centre position (m).
    pub position: Vec<Vector>,
    /// Centre velocity (m/s).
    pub velocity: Vec<Vector>,
    /// Angular velocity about +y, anticlockwise in the x–z plane (rad/s).
    pub angular_velocity: Vec<Real>,
    /// Radius (m).
    pub radius: Vec<Real>,
    /// Material density ρs (kg/m³).
    pub density: Vec<Real>,
    /// Mass m = ρs V (kg).
    pub mass: Vec<Real>,
    /// Moment of inertia I = m d²/10 (kg m²); infinite for a grain whose rotation is locked.
    pub inertia: Vec<Real>,
    /// Volume V (m³).
    pub volume: Vec<Real>,
    /// Projected area A (m²).
    pub area: Vec<Real>,
    /// Contact force of the last step (N).
    pub force: Vec<Vector>,
    /// Contact moment of the last step (N m).
    pub torque: Vec<Real>,
    /// A constant external moment applied to each grain (N m), 0 unless set (verification set-ups).
    pub external_torque: Vec<Real>,
    /// Impulse of the fluid force on each grain — drag plus the added-mass reaction −m' dv/dt —
    /// accumulated since the last [`GrainSet::take_fluid_impulse`] (N s). Its reaction drives the
    /// fluid in momentum coupling.
    pub fluid_impulse: Vec<Vector>,
    /// Impulse of the vertical contact force on each grain since the last take (N s).
    pub contact_impulse_z: Vec<Real>,
    next_id: u32,
}

impl GrainSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of grains.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// True when there are no grains.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Adds a grain at rest; its id is the next free integer. Returns its index.
    pub fn push(&mut self, position: Vector, diameter: Real, density: Real) -> usize {
        let id = self.next_id;
        self.next_id += 1;
        let mass = density * sphere_volume(diameter);
        self.id.push(id);
        self.position.push(position);
        self.velocity.push(Vector::zeros());
        self.angular_velocity.push(0.0);
        self.radius.push(0.5 * diameter);
        self.density.push(density);
        self.mass.push(mass);
        self.inertia.push(mass * diameter * diameter / 10.0);
        self.volume.push(sphere_volume(diameter));
        self.area.push(sphere_area(diameter));
        self.force.push(Vector::zeros());
        self.torque.push(0.0);
        self.external_torque.push(0.0);
        self.fluid_impulse.push(Vector::zeros());
        self.contact_impulse_z.push(0.0);
        self.len() - 1
    }

    /// Returns the accumulated fluid impulses and resets them to zero.
    pub fn take_fluid_impulse(&mut self) -> Vec<Vector> {
        let out = self.fluid_impulse.clone();
        self.fluid_impulse
            .iter_mut()
            .for_each(|v| *v = Vector::zeros());
        out
    }

    /// Returns the accumulated vertical contact impulses and resets them to zero.
    pub fn take_contact_impulse(&mut self) -> Vec<Real> {
        let out = self.contact_impulse_z.clone();
        self.contact_impulse_z.iter_mut().for_each(|v| *v = 0.0);
        out
    }

    /// Locks the rotation of grain `i` (infinite moment of inertia): a sliding block.
    pub fn lock_rotation(&mut self, i: usize) {
        self.inertia[i] = Real::INFINITY;
        self.angular_velocity[i] = 0.0;
    }

    /// Diameter of grain `i`.
    pub fn diameter(&self, i: usize) -> Real {
        2.0 * self.radius[i]
    }

    /// Arithmetic mean diameter (0 for an empty set).
    pub fn mean_diameter(&self) -> Real {
        if self.is_empty() {
            return 0.0;
        }
        2.0 * self.radius.iter().sum::<Real>() / self.len() as Real
    }

    /// Largest radius (0 for an empty set).
    pub fn max_radius(&self) -> Real {
        self.radius.iter().copied().fold(0.0, Real::max)
    }

    /// Smallest mass (infinite for an empty set).
    pub fn min_mass(&self) -> Real {
        self.mass.iter().copied().fold(Real::INFINITY, Real::min)
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> Real {
        self.mass.iter().sum()
    }

    /// Translational plus rotational kinetic energy (J), dry masses.
    pub fn kinetic_energy(&self) -> Real {
        (0..self.len())
            .map(|i| {
                let rot = if self.inertia[i].is_finite() {
                    self.inertia[i] * self.angular_velocity[i].powi(2)
                } else {
                    0.0
                };
                0.5 * (self.mass[i] * self.velocity[i].norm_squared() + rot)
            })
            .sum()
    }

    /// Largest centre speed (m/s).
    pub fn max_speed(&self) -> Real {
        self.velocity.iter().map(|v| v.norm()).fold(0.0, Real::max)
    }

    /// Grains whose centre speed is below `speed` (m/s).
    pub fn count_slower_than(&self, speed: Real) -> usize {
        self.velocity.iter().filter(|v| v.norm() < speed).count()
    }
}
