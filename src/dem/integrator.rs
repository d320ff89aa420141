//! The integrator (symplectic Euler: v ← v + Δt F/(m + m'), ω ← ω + Δt M/(I + I'), x ← x + Δt v)
//! and each grain's constants of it — the factors that depend only on its mass and size, Δt and the
//! medium (docs/model.md §1.2), computed when the grains or Δt change instead of every step.

use super::*;

/// One step's integration constants.
pub(super) struct Integrator<'a> {
    pub(super) dt: Real,
    pub(super) gz: Real,
    pub(super) medium: &'a Medium,
    pub(super) fluid: FluidInput<'a>,
    pub(super) step: u64,
    pub(super) time: Real,
    /// Whether the update may use the widest instructions (the bits are the same either way).
    pub(super) wide: bool,
}

/// Grain properties the grain stage reads.
pub(super) struct GrainConstants<'a> {
    pub(super) id: &'a [u32],
    pub(super) radius: &'a [Real],
    pub(super) inertia: &'a [Real],
    pub(super) volume: &'a [Real],
    pub(super) external_torque: &'a [Real],
    pub(super) step: &'a [StepConstants],
    pub(super) wet: &'a [WetConstants],
    pub(super) wall: &'a [WallConstants],
}

/// The factors of one grain's update that depend only on its mass and size, Δt and the medium,
/// computed once instead of at every step (each is the same expression, so the same bits, as in the
/// update). Divisions and square roots are the slowest arithmetic of the step (one divider serves
/// both): three of a submerged grain's four divisions are here, and the square root of its mass
/// that each of its wall contacts needs.
///
/// Kept in three arrays by who reads them, so that a grain above the water or without a wall
/// contact does not pull the others' cache lines through the grain stage: [`StepConstants`] (every
/// grain), [`WetConstants`] (a submerged grain) and [`WallConstants`] (a wall contact).
#[derive(Debug, Clone, Default)]
pub(super) struct StepConstantArrays {
    pub(super) step: Vec<StepConstants>,
    pub(super) wet: Vec<WetConstants>,
    pub(super) wall: Vec<WallConstants>,
}

/// The factors every grain's update reads.
#[derive(Debug, Clone, Copy)]
pub(super) struct StepConstants {
    /// Weight `m g_z` (N).
    pub(super) weight: Real,
    /// `Δt/m` above the water.
    pub(super) dt_over_mass: Real,
}

/// The factors a submerged grain's update reads.
#[derive(Debug, Clone, Copy)]
pub(super) struct WetConstants {
    /// `Δt/(m + m')` in the water.
    pub(super) wet_dt_over_mass: Real,
    /// `m'/(m + m')` in the water (the added-mass share of the force).
    pub(super) added_share: Real,
    /// The drag's constant factors.
    pub(super) drag: DragConstants,
}

/// The factors a grain's wall contacts read.
#[derive(Debug, Clone, Copy)]
pub(super) struct WallConstants {
    /// `sqrt(m)`, the wall contacts' sqrt(m_eff) (a wall's mass is infinite).
    pub(super) sqrt_mass: Real,
    /// The rolling constants of its wall contacts (R_r = r, I_r = I + m r²: a wall neither moves nor
    /// turns); `None` when its rotation is locked.
    pub(super) wall_rolling: Option<RollingConstants>,
}

impl StepConstantArrays {
    /// The factors of every grain of `g`.
    pub(super) fn new(
        medium: &Medium,
        c: &ContactParameters,
        dt: Real,
        gz: Real,
        g: &GrainSet,
    ) -> Self {
        let mut a = Self::default();
        for i in 0..g.len() {
            let (step, wet, wall) = Self::grain(medium, c, dt, gz, g, i);
            a.step.push(step);
            a.wet.push(wet);
            a.wall.push(wall);
        }
        a
    }

    /// Grain `i`'s factors: for every grain, in the water, and for its wall contacts.
    pub(super) fn grain(
        medium: &Medium,
        c: &ContactParameters,
        dt: Real,
        gz: Real,
        g: &GrainSet,
        i: usize,
    ) -> (StepConstants, WetConstants, WallConstants) {
        let mass = g.mass[i];
        let wall_rolling = contact_law::constants::wall_rolling(c, g, i);
        let (wet_mass, added, drag) = match medium {
            Medium::Water(w) => {
                let added = w.added_mass_coefficient * w.density * g.volume[i];
                let drag = DragConstants::new(w, 2.0 * g.radius[i], g.area[i]);
                (mass + added, added, drag)
            }
            Medium::Dry => (
                mass,
                0.0,
                DragConstants {
                    half_area_density: 0.0,
                    stokes: 0.0,
                },
            ),
        };
        (
            StepConstants {
                weight: mass * gz,
                dt_over_mass: dt / mass,
            },
            WetConstants {
                wet_dt_over_mass: dt / wet_mass,
                added_share: added / wet_mass,
                drag,
            },
            WallConstants {
                sqrt_mass: contact_law::constants::wall_sqrt_mass(g, i),
                wall_rolling,
            },
        )
    }
}

impl Integrator<'_> {
    /// Symplectic Euler for the grains of `out`, stopping at the first that fails a check;
    /// compiled for AVX2 where the processor has it (the same operations, so the same bits).
    pub(super) fn grains(
        &self,
        g: &GrainConstants<'_>,
        out: GrainChunk<'_>,
    ) -> Result<(), DemError> {
        #[cfg(target_arch = "x86_64")]
        if work::avx2(self.wide) {
            // SAFETY: `work::avx2` returned true: the processor has AVX2, which the function is
            // compiled for.
            return unsafe { self.grains_avx2(g, out) };
        }
        self.update(g, out)
    }

    /// [`Integrator::update`] with AVX2 enabled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) fn grains_avx2(
        &self,
        g: &GrainConstants<'_>,
        out: GrainChunk<'_>,
    ) -> Result<(), DemError> {
        self.update(g, out)
    }

    /// Symplectic Euler for the grains of `out`, stopping at the first that fails a check.
    #[inline(always)]
    pub(super) fn update(
        &self,
        g: &GrainConstants<'_>,
        out: GrainChunk<'_>,
    ) -> Result<(), DemError> {
        let (dt, gz, step, time) = (self.dt, self.gz, self.step, self.time);
        // Every array cut to this chunk's n grains, so that the loop indexes them without checks.
        let n = out.position.len();
        let span = out.first..out.first + n;
        let (id, radius, inertia0) = (
            &g.id[span.clone()],
            &g.radius[span.clone()],
            &g.inertia[span.clone()],
        );
        let (volume, external_torque, constants, wet) = (
            &g.volume[span.clone()],
            &g.external_torque[span.clone()],
            &g.step[span.clone()],
            &g.wet[span.clone()],
        );
        let samples = match self.fluid {
            FluidInput::Still => None,
            FluidInput::Samples(s) => Some((&s.velocity[span.clone()], &s.density[span])),
        };
        let (force, torque) = (&out.force[..n], &out.torque[..n]);
        let (position, velocity, omega) = (
            &mut out.position[..n],
            &mut out.velocity[..n],
            &mut out.omega[..n],
        );
        let (fluid_impulse, contact_impulse_z) =
            (&mut out.fluid_impulse[..n], &mut out.contact_impulse_z[..n]);
        for o in 0..n {
            let k = &constants[o];
            let mut f = force[o];
            contact_impulse_z[o] += f.y * dt;
            let mut dt_over_mass = k.dt_over_mass;
            let mut inertia = inertia0[o];
            f.y += k.weight;
            if let Medium::Water(w) = self.medium {
                if position[o].y <= w.surface {
                    let (uf, rho) = match samples {
                        None => (Vector::zeros(), w.density),
                        Some((u, d)) => (u[o], d[o]),
                    };
                    let rel = velocity[o] - uf;
                    let kw = &wet[o];
                    let drag = kw.drag.force(w, 2.0 * radius[o], rel);
                    f += drag;
                    let rho_b = if w.mixture_buoyancy { rho } else { w.density };
                    f.y -= rho_b * volume[o] * gz;
                    dt_over_mass = kw.wet_dt_over_mass;
                    inertia *= 1.0 + w.added_inertia_coefficient;
                    // Fluid impulse of the step: drag plus the added-mass force −m' a, a = f/(m + m').
                    fluid_impulse[o] += (drag - f * kw.added_share) * dt;
                }
            }
            let v = velocity[o] + f * dt_over_mass;
            let om = omega[o] + (torque[o] + external_torque[o]) * dt / inertia;
            let dx = v * dt;
            let moved2 = dx.norm_squared();
            let r = radius[o];
            if moved2 >= r * r || moved2.is_nan() {
                let id = id[o];
                if !moved2.is_finite() {
                    return Err(DemError::NonFinite {
                        step,
                        time,
                        id,
                        what: "velocity",
                    });
                }
                return Err(DemError::Tunnelling {
                    step,
                    time,
                    id,
                    distance: moved2.sqrt(),
                    radius: r,
                });
            }
            if !om.is_finite() {
                return Err(DemError::NonFinite {
                    step,
                    time,
                    id: id[o],
                    what: "angular velocity",
                });
            }
            velocity[o] = v;
            omega[o] = om;
            position[o] += dx;
        }
        Ok(())
    }
}
