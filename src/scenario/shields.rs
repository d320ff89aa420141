//! The threshold of motion: the critical Shields number of a bed of the scenario's grains under a
//! known bed shear stress (docs/model.md §7; `dumpsim calibrate shields`).
//!
//! Set-up: a bed of `layers` diameters of spheres (sizes, density and contact law of the scenario,
//! μ_r the spheres' value) on a patch periodic along the flow (y) between two side walls (x), rained
//! and settled in still water. Over it a channel of clear water `depth` deep to a free-slip lid,
//! driven along y by a uniform body force f, so that the momentum balance of the clear water gives
//! the shear stress at the top of the bed, τ_b = ρ f h. The flow is the turbulent column of
//! [`crate::fluid::column`] (a mixing length, Maurin et al. 2015; the MAC solver is laminar), kept at
//! equilibrium with the grains: every `interval` it is solved anew with the grains where they are,
//! and each sphere is given the mean flow over its volume; the DEM then runs the interval with the
//! fluid force of docs/model.md §1.2 on that velocity.
//!
//! Levels: the Shields number θ = τ_b / ((ρs − ρ) g d) at each of `levels` (d the mean diameter),
//! each held for `hold` on a fresh copy of the settled bed (so that no level inherits the grains a
//! lower one moved into safer pockets: on a bed carried over from level to level the few mobile
//! grains of a 3 cm patch lock and a higher level can show no transport at all). Response: the volumetric
//! bed-load flux per unit width q = Σ V_i v_y,i / (L_x L_y), averaged over the second half of each
//! hold, made dimensionless as q* = q / √((s − 1) g d³) and as Parker's W* = q* / θ^{3/2}.
//!
//! Criterion: the reference transport W* = 0.002 (Parker, Klingeman & McLean 1982, J. Hydraul. Div.
//! 108, 544; Wilcock 1988, Water Resour. Res. 24, 1127): θ_c is where W* crosses it, interpolated
//! linearly in θ on log W* between the two levels around the crossing (on W* itself when the lower
//! level's is not positive).
//!
//! References: Soulsby & Whitehouse (1997) θ_c = 0.30/(1 + 1.2 D*) + 0.055 (1 − e^{−0.020 D*}),
//! D* = d ((s − 1) g/ν²)^{1/3} (Soulsby 1997, Dynamics of Marine Sands, eq. 77): 0.046 for 3 mm
//! quartz (D* ≈ 76); above it the transport of Wong & Parker (2006, J. Hydraul. Eng. 132, 1159),
//! q* = 3.97 (θ − 0.0495)^{3/2}, printed beside the model's.

use super::Scenario;
use crate::coupling::drag::{DragConstants, Medium, WaterParameters};
use crate::coupling::three::FluidSamples3;
use crate::dem::spheres::{PeriodicY, SphereParameters, SphereSet, SphereWorld, Wall3};
use crate::dem::wall::WallRole;
use crate::dem::DemError;
use crate::fluid::column::{Column, ColumnError, ColumnGrain};
use crate::math::{sphere_area, sphere_volume, vector3, Real, Vector3};
use crate::rng::SplitMix64;
use crate::work::SharedWorkers;

/// Parker's reference transport W*_r.
pub const REFERENCE_TRANSPORT: Real = 0.002;

/// The band the issue asks the model's θ_c to lie in (around Soulsby & Whitehouse's 0.046).
pub const THRESHOLD_BAND: (Real, Real) = (0.03, 0.07);

/// Errors of the threshold test.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ShieldsError {
    /// A set-up value is out of range.
    #[error("shields test: {0}")]
    Invalid(String),
    /// The DEM failed.
    #[error("shields test, DEM: {0}")]
    Dem(#[from] DemError),
    /// The flow failed.
    #[error("shields test, flow: {0}")]
    Flow(#[from] ColumnError),
}

/// Geometry and schedule of the threshold test.
#[derive(Debug, Clone, PartialEq)]
pub struct ShieldsSetup {
    /// Side of the square patch (m).
    pub patch: Real,
    /// Bed thickness in mean diameters.
    pub layers: Real,
    /// Clear water above the bed's top (m).
    pub depth: Real,
    /// The Shields numbers of the levels, ascending.
    pub levels: Vec<Real>,
    /// How long each level is held (s).
    pub hold: Real,
    /// How often the flow is solved anew (s).
    pub interval: Real,
    /// Column cells per mean diameter.
    pub cells_per_diameter: usize,
    /// Longest settling of the bed before the first level (s).
    pub settle: Real,
    /// The spheres' rolling friction μ_r, if not the scenario's `contact.rolling_friction_3d`.
    pub rolling_friction: Option<Real>,
}

impl Default for ShieldsSetup {
    fn default() -> Self {
        Self {
            patch: 0.03,
            layers: 4.0,
            depth: 0.04,
            levels: vec![0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1, 0.12],
            hold: 4.0,
            interval: 1e-3,
            cells_per_diameter: 6,
            settle: 1.0,
            rolling_friction: None,
        }
    }
}

/// One level's response.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ShieldsLevel {
    /// Shields number θ.
    pub theta: Real,
    /// Bed shear stress τ_b (Pa).
    pub tau_b: Real,
    /// Shear velocity u* = √(τ_b/ρ) (m/s).
    pub u_star: Real,
    /// Body force f = τ_b/(ρ h) (m/s²).
    pub body_force: Real,
    /// Mean bed-load flux q (m²/s) over the second half of the hold.
    pub flux: Real,
    /// q* = q / √((s − 1) g d³).
    pub q_star: Real,
    /// W* = q* / θ^{3/2}.
    pub w_star: Real,
    /// Mean fraction of spheres faster than a tenth of u* (second half).
    pub moving: Real,
    /// The flow at one diameter above the bed's top, over u*.
    pub u_at_one_d: Real,
}

/// A finished threshold test.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ShieldsRun {
    /// Mean diameter d (m).
    pub diameter: Real,
    /// D* = d ((s − 1) g/ν²)^{1/3}.
    pub d_star: Real,
    /// Soulsby & Whitehouse's θ_c at that D*.
    pub soulsby_whitehouse: Real,
    /// Spheres in the bed.
    pub grains: usize,
    /// Height of the bed's top (m): where the solid fraction falls to half the bed's.
    pub bed_top: Real,
    /// The bed's solid fraction φ_max (mean over its lower middle).
    pub packing: Real,
    /// Each level.
    pub levels: Vec<ShieldsLevel>,
    /// The model's θ_c by the reference transport, if W* crosses it between two levels.
    pub theta_c: Option<Real>,
    /// One digest of the spheres at the end of every level (same seed, same bits).
    pub digest: u64,
}

/// Soulsby & Whitehouse's (1997) critical Shields number at D*.
pub fn soulsby_whitehouse(d_star: Real) -> Real {
    0.30 / (1.0 + 1.2 * d_star) + 0.055 * (1.0 - (-0.020 * d_star).exp())
}

/// D* = d ((s − 1) g/ν²)^{1/3}.
pub fn d_star(d: Real, s: Real, g: Real, nu: Real) -> Real {
    d * ((s - 1.0) * g / (nu * nu)).cbrt()
}

/// Wong & Parker's (2006) bed-load transport q* = 3.97 (θ − 0.0495)^{3/2} (zero below 0.0495).
pub fn wong_parker(theta: Real) -> Real {
    3.97 * (theta - 0.0495).max(0.0).powf(1.5)
}

/// θ where W* first crosses `REFERENCE_TRANSPORT` upwards between two levels: interpolated linearly
/// in θ on log W*, or on W* itself when the lower level's transport is not positive (creep and
/// noise about zero, whose logarithm means nothing).
pub fn reference_crossing(levels: &[ShieldsLevel]) -> Option<Real> {
    levels.windows(2).find_map(|w| {
        let (a, b) = (&w[0], &w[1]);
        if a.w_star < REFERENCE_TRANSPORT && b.w_star >= REFERENCE_TRANSPORT {
            let t = if a.w_star > 0.0 {
                let (la, lb) = (a.w_star.ln(), b.w_star.ln());
                (REFERENCE_TRANSPORT.ln() - la) / (lb - la)
            } else {
                (REFERENCE_TRANSPORT - a.w_star) / (b.w_star - a.w_star)
            };
            Some(a.theta + (b.theta - a.theta) * t)
        } else {
            None
        }
    })
}

/// A settled bed under its channel, ready for the levels.
#[derive(Debug, Clone)]
pub struct ShieldsBed {
    /// The spheres at rest.
    pub world: SphereWorld,
    column: Column,
    water: WaterParameters,
    /// Mean diameter d (m).
    pub diameter: Real,
    /// The bed's solid fraction φ_max.
    pub packing: Real,
    /// Height of the bed's top (m).
    pub bed_top: Real,
    /// Clear water above it, h (m).
    pub depth: Real,
    grain_density: Real,
    gravity: Real,
    per_interval: u64,
}

/// Rains and settles the bed of `s`'s grains (grain seed `seed`) for the test `setup`, on
/// `workers`.
pub fn settle_bed(
    s: &Scenario,
    setup: &ShieldsSetup,
    seed: u64,
    workers: SharedWorkers,
) -> Result<ShieldsBed, ShieldsError> {
    check(setup)?;
    let Medium::Water(mut water) = s.medium() else {
        return Err(ShieldsError::Invalid("needs water".into()));
    };
    let mut rng = SplitMix64::new(seed);
    let (lx, ly) = (setup.patch, setup.patch);
    let area = lx * ly;
    // Enough spheres for `layers` diameters at a packing of about 0.6.
    let probe = s.grains.size.sample(64, &mut SplitMix64::new(seed));
    let d_mean = probe.iter().sum::<Real>() / probe.len() as Real;
    let count = (0.6 * setup.layers * d_mean * area / sphere_volume(d_mean)).round() as usize;
    let sizes = s.grains.size.sample(count, &mut rng);
    let d_max = sizes.iter().copied().fold(0.0, Real::max);
    let d = sizes.iter().sum::<Real>() / sizes.len() as Real;
    // A loose cubic lattice with jitter, rained from just above the floor.
    let a = 1.15 * d_max;
    let (nx, ny) = ((lx / a).floor() as usize, (ly / a).floor() as usize);
    if nx < 3 || ny < 3 {
        return Err(ShieldsError::Invalid(format!(
            "a patch of {:.1} mm holds fewer than three grains of {:.1} mm a side",
            lx * 1e3,
            d_max * 1e3
        )));
    }
    let mut g = SphereSet::new();
    for (k, &dk) in sizes.iter().enumerate() {
        let (layer, site) = (k / (nx * ny), k % (nx * ny));
        let (i, j) = (site % nx, site / nx);
        let jitter = 0.07 * d_max;
        let p = vector3(
            (i as Real + 0.5) * lx / nx as Real + jitter * (2.0 * rng.uniform() - 1.0),
            (j as Real + 0.5) * ly / ny as Real + jitter * (2.0 * rng.uniform() - 1.0),
            0.5 * a + layer as Real * a + 0.2 * d_max * rng.uniform(),
        );
        g.push(p, dk, s.grains.density);
    }
    let top = g.position.iter().map(|p| p.z).fold(0.0, Real::max);
    water.surface = top + setup.depth + 1.0;
    let params = SphereParameters {
        contact: {
            let mut c = s.contact_parameters();
            c.rolling_friction = setup
                .rolling_friction
                .unwrap_or(s.contact.rolling_friction_3d);
            c
        },
        gravity: s.water.gravity,
        dt: {
            let dt = s.dem_time_step();
            setup.interval / (setup.interval / dt).ceil()
        },
        skin: s.dem.skin * d_max,
        medium: Medium::Water(water),
        periodic_y: Some(PeriodicY {
            lo: 0.0,
            length: ly,
        }),
    };
    let walls = vec![
        Wall3::half_space(Vector3::zeros(), Vector3::z(), WallRole::TankFloor),
        Wall3::half_space(Vector3::zeros(), Vector3::x(), WallRole::TankSide),
        Wall3::half_space(vector3(lx, 0.0, 0.0), -Vector3::x(), WallRole::TankSide),
    ];
    let mut world = SphereWorld::new(g, walls, params)?;
    world.set_workers(workers);
    let per_interval = (setup.interval / world.params().dt).round() as u64;
    let mut watch = super::repose::RestWatch::new(s.run.rest_speed, s.run.rest_duration);
    while world.time() < setup.settle {
        world.steps(per_interval)?;
        let fastest = world.grains.max_speed();
        if watch.rested(world.time(), fastest) {
            break;
        }
    }
    // The bed: its packing and top, from a column as fine as the flow's.
    let bed_height = world
        .grains
        .position
        .iter()
        .zip(&world.grains.radius)
        .map(|(p, r)| p.z + r)
        .fold(0.0, Real::max);
    let dz = d / setup.cells_per_diameter as Real;
    let cells = ((bed_height + setup.depth) / dz).ceil() as usize;
    let height = cells as Real * dz;
    let mut column = Column::new(height, cells, water.kinematic_viscosity, area)?;
    column.set_bed(&placed(&world));
    let (packing, bed_top) = bed_packing_and_top(column.solid_fraction(), dz, d);
    Ok(ShieldsBed {
        world,
        column,
        water,
        diameter: d,
        packing,
        bed_top,
        depth: height - bed_top,
        grain_density: s.grains.density,
        gravity: s.water.gravity,
        per_interval,
    })
}

/// Each sphere's (z, r).
fn placed(w: &SphereWorld) -> Vec<(Real, Real)> {
    w.grains
        .position
        .iter()
        .zip(&w.grains.radius)
        .map(|(p, &r)| (p.z, r))
        .collect()
}

/// Holds a fresh copy of `bed` at Shields number `theta` for `setup.hold`: the level's response
/// and the spheres' digest at its end.
pub fn run_level(
    bed: &ShieldsBed,
    setup: &ShieldsSetup,
    theta: Real,
    workers: SharedWorkers,
) -> Result<(ShieldsLevel, u64), ShieldsError> {
    check(setup)?;
    let mut world = bed.world.clone();
    world.set_workers(workers);
    let mut column = bed.column.clone();
    let water = bed.water;
    let (rho, d) = (water.density, bed.diameter);
    let drag: Vec<DragConstants> = world
        .grains
        .radius
        .iter()
        .map(|&r| DragConstants::new(&water, 2.0 * r, sphere_area(2.0 * r)))
        .collect();
    let volume: Vec<Real> = world
        .grains
        .radius
        .iter()
        .map(|&r| sphere_volume(2.0 * r))
        .collect();
    let area = setup.patch * setup.patch;
    let tau_b = theta * (bed.grain_density - rho) * bed.gravity * d;
    let u_star = (tau_b / rho).sqrt();
    let f = tau_b / (rho * bed.depth);
    let one_d_cell =
        (((bed.bed_top + d) / column.dz()) as usize).min(column.solid_fraction().len() - 1);
    let steps = (setup.hold / setup.interval).round() as usize;
    let (mut flux, mut moving, mut n_avg, mut u1) = (0.0, 0.0, 0usize, 0.0);
    let mut u = vec![];
    for k in 0..steps {
        column.set_bed(&placed(&world));
        let grains: Vec<ColumnGrain> = (0..world.grains.len())
            .map(|i| {
                let v = world.grains.velocity[i];
                ColumnGrain {
                    z: world.grains.position[i].z,
                    radius: world.grains.radius[i],
                    velocity: v.y,
                    cross_speed_sq: v.x * v.x + v.z * v.z,
                }
            })
            .collect();
        column.solve(
            f,
            bed.packing,
            &grains,
            |i, speed| drag[i].factor(&water, 2.0 * grains[i].radius, speed),
            rho,
            &mut u,
        )?;
        let samples = FluidSamples3 {
            velocity: (0..grains.len())
                .map(|i| vector3(0.0, column.seen_by(i, &u), 0.0))
                .collect(),
            density: vec![rho; grains.len()],
        };
        world.set_fluid(Some(samples))?;
        world.steps(bed.per_interval)?;
        if 2 * k >= steps {
            let q: Real = (0..world.grains.len())
                .map(|i| volume[i] * world.grains.velocity[i].y)
                .sum::<Real>()
                / area;
            let fast = world
                .grains
                .velocity
                .iter()
                .filter(|v| v.norm() > 0.1 * u_star)
                .count();
            flux += q;
            moving += fast as Real / world.grains.len() as Real;
            u1 += u[one_d_cell] / u_star;
            n_avg += 1;
        }
    }
    let n_avg = n_avg.max(1) as Real;
    let flux = flux / n_avg;
    let s_rel = bed.grain_density / rho;
    let q_star = flux / ((s_rel - 1.0) * bed.gravity * d.powi(3)).sqrt();
    Ok((
        ShieldsLevel {
            theta,
            tau_b,
            u_star,
            body_force: f,
            flux,
            q_star,
            w_star: q_star / theta.powf(1.5),
            moving: moving / n_avg,
            u_at_one_d: u1 / n_avg,
        },
        world.digest(),
    ))
}

/// The finished test of `bed` from its levels (in ascending θ) and their digests.
pub fn summarize(bed: &ShieldsBed, levels: Vec<(ShieldsLevel, u64)>) -> ShieldsRun {
    let rho = bed.water.density;
    let ds = d_star(
        bed.diameter,
        bed.grain_density / rho,
        bed.gravity,
        bed.water.kinematic_viscosity,
    );
    let mut h = crate::digest::Fnv64::new();
    levels.iter().for_each(|(_, d)| h.u64(*d));
    let digest = h.finish();
    let levels: Vec<ShieldsLevel> = levels.into_iter().map(|l| l.0).collect();
    ShieldsRun {
        diameter: bed.diameter,
        d_star: ds,
        soulsby_whitehouse: soulsby_whitehouse(ds),
        grains: bed.world.grains.len(),
        bed_top: bed.bed_top,
        packing: bed.packing,
        theta_c: reference_crossing(&levels),
        levels,
        digest,
    }
}

/// The bed's packing (the mean solid fraction between one diameter above the floor and half the
/// height of its densest part) and its top (the lowest height above that where the fraction falls
/// below half the packing), from the solid fraction of cells of `dz` and the mean diameter `d`.
pub fn bed_packing_and_top(phi: &[Real], dz: Real, d: Real) -> (Real, Real) {
    let last = phi.iter().rposition(|&p| p > 0.3).unwrap_or(0);
    let (lo, hi) = (((d / dz) as usize).min(last), (last / 2).max(1));
    let band = if hi > lo { &phi[lo..hi] } else { &phi[..=last] };
    let packing = band.iter().sum::<Real>() / band.len() as Real;
    let top = phi
        .iter()
        .enumerate()
        .skip(lo)
        .find(|(_, &p)| p < 0.5 * packing)
        .map(|(c, _)| c as Real * dz)
        .unwrap_or(phi.len() as Real * dz);
    (packing, top)
}

fn check(setup: &ShieldsSetup) -> Result<(), ShieldsError> {
    let bad = |what: &str| Err(ShieldsError::Invalid(what.to_string()));
    let pos = |x: Real| x.is_finite() && x > 0.0;
    if !pos(setup.patch) || !pos(setup.depth) || !pos(setup.hold) || !pos(setup.interval) {
        return bad("patch, depth, hold and interval must be positive");
    }
    if !(setup.layers >= 2.0 && setup.layers <= 20.0) {
        return bad("the bed needs 2 to 20 diameters of layers");
    }
    if setup.levels.is_empty()
        || setup.levels.iter().any(|t| !pos(*t))
        || setup.levels.windows(2).any(|w| w[1] <= w[0])
    {
        return bad("the Shields levels must be positive and ascending");
    }
    if setup
        .rolling_friction
        .is_some_and(|m| !(m.is_finite() && m >= 0.0))
    {
        return bad("the rolling friction must be finite and >= 0");
    }
    if setup.cells_per_diameter < 2 {
        return bad("the flow needs at least 2 cells per diameter");
    }
    if setup.hold < 2.0 * setup.interval {
        return bad("each level must be held for at least two intervals");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn soulsby_whitehouse_gives_0_046_for_3_mm_quartz() {
        let ds = d_star(0.003, 2.65, 9.81, 1.0e-6);
        assert!((ds - 75.9).abs() < 0.2, "{ds}");
        let t = soulsby_whitehouse(ds);
        assert!((t - 0.046).abs() < 0.001, "{t}");
    }

    #[test]
    fn the_reference_crossing_interpolates_on_log_transport() {
        let level = |theta: Real, w: Real| ShieldsLevel {
            theta,
            tau_b: 0.0,
            u_star: 0.0,
            body_force: 0.0,
            flux: 0.0,
            q_star: 0.0,
            w_star: w,
            moving: 0.0,
            u_at_one_d: 0.0,
        };
        // 2e-4 at 0.04 and 2e-2 at 0.06: the reference (geometric middle) at 0.05.
        let l = [level(0.02, 1e-5), level(0.04, 2e-4), level(0.06, 2e-2)];
        let t = reference_crossing(&l).unwrap();
        assert!((t - 0.05).abs() < 1e-12, "{t}");
        assert_eq!(reference_crossing(&l[..2]), None);
        // Below zero the crossing is linear in W*: from −2e-3 to 6e-3, a half of the way.
        let l = [level(0.03, -2e-3), level(0.05, 6e-3)];
        assert!((reference_crossing(&l).unwrap() - 0.04).abs() < 1e-12);
    }

    #[test]
    fn packing_and_top_of_a_step_profile() {
        let dz = 0.0005;
        let mut phi = vec![0.6; 24];
        phi.extend(vec![0.0; 40]);
        let (p, top) = bed_packing_and_top(&phi, dz, 0.003);
        assert!((p - 0.6).abs() < 1e-12);
        assert!((top - 24.0 * dz).abs() < 1e-12);
    }
}
