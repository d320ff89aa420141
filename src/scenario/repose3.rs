//! The angle of repose under water in 3D: a conical heap of spheres (docs/model.md §6), the
//! calibration of μ_r for spheres, a value of its own (the 2D one is for a plane of disks).
//!
//! Set-up (the raining variant of the fixed-funnel method, under water): the scenario's grains
//! (sizes, density, contact law with μ_r set) are placed at random, without overlap, in a square
//! column `column` wide whose bottom is `drop` above the floor, and fall at t = 0 through still water
//! (drag, buoyancy, added mass; no fluid solver, as in 2D) onto a floor that stretches far beyond the
//! heap. The run ends when every sphere has been slower than the scenario's `run.rest_speed` for
//! `run.rest_duration`, or at `max_time`.
//!
//! Measurement: the heap's axis is the mean (x, y) of the spheres; the surface h(r) = max(z_i + r_i)
//! over rings of 1.5 mean diameters in the distance r from the axis; H the highest ring. A
//! least-squares line through the rings whose surface lies between 25 % and 75 % of H (clear of the
//! rounded apex and of the toe), as for each flank in 2D ([`super::repose`]); the angle atan |slope|.
//! Reference: 30–35° for coarse natural sand under water (Lane 1955, as in 2D).

use super::Scenario;
use crate::analysis::slope;
use crate::dem::spheres::{SphereParameters, SphereSet, SphereWorld, Wall3};
use crate::dem::wall::WallRole;
use crate::dem::DemError;
use crate::math::{vector3, Real, Vector3};
use crate::rng::SplitMix64;
use crate::work::SharedWorkers;

/// Geometry of the 3D heap test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Repose3Setup {
    /// Spheres in the load.
    pub grains: usize,
    /// Side of the square column they fall from (m).
    pub column: Real,
    /// Height of the column's bottom above the floor (m).
    pub drop: Real,
    /// Longest simulated time (s).
    pub max_time: Real,
}

impl Default for Repose3Setup {
    fn default() -> Self {
        Self {
            grains: 1000,
            column: 0.02,
            drop: 0.03,
            max_time: 3.0,
        }
    }
}

/// A finished 3D heap test.
#[derive(Debug, Clone)]
pub struct Repose3Run {
    /// The flank angle (degrees) and the height (m); `None` when too few rings lie in the band.
    pub heap: Option<(Real, Real)>,
    /// Simulated time until rest (or the longest time) (s).
    pub time: Real,
    /// Whether every sphere came to rest.
    pub rested: bool,
}

/// Runs the heap test with the grains and contact law of `s`, rolling friction `mu_r` and grain
/// seed `seed`, on `workers`.
pub fn run_repose3(
    s: &Scenario,
    setup: &Repose3Setup,
    mu_r: Real,
    seed: u64,
    workers: SharedWorkers,
) -> Result<Repose3Run, DemError> {
    let mut rng = SplitMix64::new(seed);
    let sizes = s.grains.size.sample(setup.grains, &mut rng);
    let d_max = sizes.iter().copied().fold(0.0, Real::max);
    let mut g = SphereSet::new();
    // Random sequential placement in the column, rising layer by layer as it fills.
    let area = setup.column * setup.column;
    let per_layer = ((area / (d_max * d_max)) * 0.5).max(1.0) as usize;
    for (k, &d) in sizes.iter().enumerate() {
        let layer = (k / per_layer) as Real;
        let z0 = setup.drop + 0.5 * d_max + 1.2 * d_max * layer;
        let mut placed = None;
        for _ in 0..200 {
            let p = vector3(
                (rng.uniform() - 0.5) * (setup.column - d),
                (rng.uniform() - 0.5) * (setup.column - d),
                z0 + 0.2 * d_max * rng.uniform(),
            );
            let free = (0..g.len())
                .rev()
                .take(4 * per_layer)
                .all(|o| (g.position[o] - p).norm() >= g.radius[o] + 0.5 * d + 1e-6);
            if free {
                placed = Some(p);
                break;
            }
        }
        let p = placed.unwrap_or_else(|| vector3(0.0, 0.0, z0 + 0.6 * d_max));
        g.push(p, d, s.grains.density);
    }
    let top = g.position.iter().map(|p| p.z).fold(0.0, Real::max);
    let mut contact = s.contact_parameters();
    contact.rolling_friction = mu_r;
    let mut medium = s.medium();
    if let crate::coupling::drag::Medium::Water(w) = &mut medium {
        w.surface = top + 0.05;
    }
    let params = SphereParameters {
        contact,
        gravity: s.water.gravity,
        dt: s.dem_time_step(),
        skin: s.dem.skin * d_max,
        medium,
        periodic_y: None,
    };
    let floor = Wall3::half_space(Vector3::zeros(), Vector3::z(), WallRole::TankFloor);
    let mut world = SphereWorld::new(g, vec![floor], params)?;
    world.set_workers(workers);
    let every = ((1e-3 / world.params().dt).round() as u64).max(1);
    let mut watch = super::repose::RestWatch::new(s.run.rest_speed, s.run.rest_duration);
    let mut rested = false;
    while world.time() < setup.max_time {
        world.steps(every)?;
        let fastest = world.grains.max_speed();
        if watch.rested(world.time(), fastest) {
            rested = true;
            break;
        }
    }
    let gs = &world.grains;
    let n = gs.len() as Real;
    let (cx, cy) = gs
        .position
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.x / n, b + p.y / n));
    let mean_d = 2.0 * gs.radius.iter().sum::<Real>() / n;
    let tops: Vec<(Real, Real)> = (0..gs.len())
        .map(|i| {
            let p = gs.position[i];
            (
                ((p.x - cx).powi(2) + (p.y - cy).powi(2)).sqrt(),
                p.z + gs.radius[i],
            )
        })
        .collect();
    Ok(Repose3Run {
        heap: cone_angle(&tops, 1.5 * mean_d),
        time: world.time(),
        rested,
    })
}

/// The flank angle (degrees) and height of a cone given its grains' tops `(r, z + radius)`, on rings
/// of width `bin`: the surface is the highest top in each ring, the fit runs through the rings
/// between 25 % and 75 % of the highest. `None` with fewer than three rings in the band.
pub fn cone_angle(tops: &[(Real, Real)], bin: Real) -> Option<(Real, Real)> {
    if tops.is_empty() || bin <= 0.0 {
        return None;
    }
    let hi = tops.iter().map(|t| t.0).fold(0.0, Real::max);
    let nb = ((hi / bin) as usize) + 1;
    let mut surf = vec![0.0 as Real; nb];
    for &(r, z) in tops {
        let k = ((r / bin) as usize).min(nb - 1);
        surf[k] = surf[k].max(z);
    }
    let (apex, &height) = surf.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    let pts: Vec<(Real, Real)> = (apex + 1..nb)
        .filter(|&k| surf[k] >= 0.25 * height && surf[k] <= 0.75 * height)
        .map(|k| ((k as Real + 0.5) * bin, surf[k]))
        .collect();
    if pts.len() < 3 {
        return None;
    }
    slope(&pts).map(|m| (m.abs().atan().to_degrees(), height))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_angle_of_a_cone_of_known_slope() {
        // A cone of 32° and height 3 cm sampled on a disc of points.
        let (h, t) = (0.03, Real::to_radians(32.0).tan());
        let mut tops = vec![];
        for i in 0..4000 {
            let r = 0.06 * i as Real / 4000.0;
            tops.push((r, (h - r * t).max(0.001)));
        }
        let (a, height) = cone_angle(&tops, 0.006).unwrap();
        assert!((a - 32.0).abs() < 0.5, "{a}");
        assert!((height - h).abs() < 0.006 * t + 1e-9);
    }
}
