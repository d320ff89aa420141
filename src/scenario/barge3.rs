//! The barge dump in three dimensions (docs/model.md §6): the 2D tank ([`super::barge`]) given a
//! length L_y along the barge, and spheres for disks.
//!
//! Frame: x across the tank (0 ≤ x ≤ W), y along the barge (0 ≤ y ≤ L_y), z up from the floor. Walls:
//! the floor z = 0 and the ends x = 0, x = W as half-spaces; at y = 0 and y = L_y either side walls
//! (half-spaces, `tank.sides = "walls"`) or a period (`"periodic"`). The barge: side plates at
//! x = x_c ± b/2 for h ≤ z ≤ h + wall_height over its length L_b, a bottom plate at z = h, and, for
//! a barge shorter than the tank (`barge.length`), end plates at y = L_y/2 ± L_b/2. Without
//! `barge.length` the barge spans the tank: the flume experiment.
//!
//! The load: the 2D load per unit barge length, `grains.count` spheres per `fluid.slab_thickness`
//! of barge (docs/model.md §6), so N = round(count · L_b / b). The spheres are set on a lattice of
//! 1.1 d_max in the barge, layer by layer from its bottom, each moved at random by up to
//! ±0.05 d_max in x and y (no two overlap, none touches a wall), and settle in still water with the
//! bottom closed until every sphere is slower than `fill.rest_speed` for `fill.rest_duration`.
//! The bottom is removed at t = 0, or slides open in two halves as in 2D (`barge.opening`).
//!
//! The DEM step is the coupling interval over a whole number of steps, Δt = Δt_c / ⌈Δt_c / Δt_DEM⌉,
//! from the fill on (in 2D the fill takes Δt_DEM and the step changes at the release).
//!
//! Measured: the cloud as in 2D (front: 5th percentile of z of the spheres below the surface;
//! spread: 5–95 % of x), and the deposit by [`crate::analysis::deposit3`].

use super::{Opening, Scenario, ScenarioError, Sides};
use crate::analysis::{self, CloudSample, Deposit3};
use crate::dem::spheres::{PeriodicY, SphereParameters, SphereSet, SphereWorld, Wall3, WallShape3};
use crate::dem::wall::WallRole;
use crate::math::{vector3, Real, Vector3};
use crate::rng::SplitMix64;

pub use super::barge::{DumpError, FillReport, Progress};

/// The barge's length along y (m): `barge.length`, or the tank's length when it spans the tank.
pub fn barge_length(s: &Scenario) -> Real {
    s.barge.length.unwrap_or(s.tank.length)
}

/// Spheres in the load: the 2D load per unit barge length times the barge's length.
pub fn sphere_count(s: &Scenario) -> usize {
    ((s.grains.count as Real * barge_length(s) / s.fluid.slab_thickness).round() as usize).max(1)
}

/// The lattice the load starts on: sites across x, along y, the spacing (m) and the y of the first
/// site (m).
fn lattice(s: &Scenario) -> (usize, usize, Real, Real) {
    let dmax = s.grains.size.max_diameter();
    let a = 1.1 * dmax;
    let gap = 0.1 * dmax;
    let across = |span: Real| (((span - dmax - 2.0 * gap) / a).floor() as usize + 1).max(1);
    let nx = across(s.barge.inner_width);
    let lb = barge_length(s);
    let spans = s.barge.length.is_none() && s.tank.sides == Sides::Periodic;
    if spans {
        // No wall in y: the sites fill the period evenly.
        let ny = ((lb / a).floor() as usize).max(1);
        (nx, ny, a, 0.5 * lb / ny as Real)
    } else {
        let ny = across(lb);
        let y0 = 0.5 * s.tank.length - 0.5 * (ny - 1) as Real * a;
        (nx, ny, a, y0)
    }
}

/// Height (m) above the barge bottom of the column the load starts as: the walls must be taller.
pub fn load_column_height(s: &Scenario) -> Real {
    let (nx, ny, a, _) = lattice(s);
    let layers = sphere_count(s).div_ceil(nx * ny);
    let dmax = s.grains.size.max_diameter();
    0.1 * dmax + layers as Real * a
}

/// Refuses a load that does not fit below the top of the barge's walls.
pub fn check_load_fits(s: &Scenario) -> Result<(), ScenarioError> {
    let needed = load_column_height(s);
    if needed > s.barge.wall_height {
        return Err(ScenarioError::Invalid {
            key: "grains.count",
            value: s.grains.count.to_string(),
            allowed: format!(
                "the {} spheres start as a column {needed:.4} m tall in the barge, above its walls (barge.wall_height = {} m): use fewer grains, a wider or longer barge or taller walls",
                sphere_count(s),
                s.barge.wall_height
            ),
        });
    }
    Ok(())
}

/// The DEM step of a 3D dump: the coupling interval over a whole number of steps (s).
pub fn time_step(s: &Scenario) -> Real {
    let n = (s.coupling.interval / s.dem_time_step()).ceil().max(1.0);
    s.coupling.interval / n
}

/// The 3D barge dump: the sphere world and the scenario that built it.
#[derive(Debug, Clone)]
pub struct BargeDump3 {
    /// The DEM.
    pub world: SphereWorld,
    scenario: Scenario,
}

impl BargeDump3 {
    /// Builds the tank, the barge and the load on its lattice (not yet settled).
    pub fn new(s: &Scenario) -> Result<Self, DumpError> {
        s.validate()?;
        let mut rng = SplitMix64::new(s.grains.seed);
        let n = sphere_count(s);
        let diameters = s.grains.size.sample(n, &mut rng);
        let dmax = s.grains.size.max_diameter();
        let h = s.water.depth + s.barge.bottom_height;
        let b = &s.barge;
        let (x0, x1) = (
            b.center - 0.5 * b.inner_width,
            b.center + 0.5 * b.inner_width,
        );
        let (nx, ny, a, y0) = lattice(s);
        let mut grains = SphereSet::new();
        for (k, &d) in diameters.iter().enumerate() {
            let (layer, site) = (k / (nx * ny), k % (nx * ny));
            let (i, j) = (site % nx, site / nx);
            let jitter = 0.05 * dmax;
            let p = vector3(
                b.center - 0.5 * (nx - 1) as Real * a
                    + i as Real * a
                    + jitter * (2.0 * rng.uniform() - 1.0),
                y0 + j as Real * a + jitter * (2.0 * rng.uniform() - 1.0),
                h + 0.1 * dmax + 0.5 * a + layer as Real * a,
            );
            grains.push(p, d, s.grains.density);
        }
        let (w, l) = (s.tank.width, s.tank.length);
        let mut walls = vec![
            Wall3::half_space(Vector3::zeros(), Vector3::z(), WallRole::TankFloor),
            Wall3::half_space(Vector3::zeros(), Vector3::x(), WallRole::TankSide),
            Wall3::half_space(vector3(w, 0.0, 0.0), -Vector3::x(), WallRole::TankSide),
        ];
        let periodic_y = match s.tank.sides {
            Sides::Periodic => Some(PeriodicY { lo: 0.0, length: l }),
            Sides::Walls => {
                walls.push(Wall3::half_space(
                    Vector3::zeros(),
                    Vector3::y(),
                    WallRole::TankSide,
                ));
                walls.push(Wall3::half_space(
                    vector3(0.0, l, 0.0),
                    -Vector3::y(),
                    WallRole::TankSide,
                ));
                None
            }
        };
        let lb = barge_length(s);
        let yc = 0.5 * l;
        let half_h = 0.5 * b.wall_height;
        for x in [x0, x1] {
            walls.push(Wall3::plate(
                vector3(x, yc, h + half_h),
                Vector3::y(),
                Vector3::z(),
                0.5 * lb,
                half_h,
                WallRole::BargeSide,
            ));
        }
        if s.barge.length.is_some() {
            for y in [yc - 0.5 * lb, yc + 0.5 * lb] {
                walls.push(Wall3::plate(
                    vector3(b.center, y, h + half_h),
                    Vector3::x(),
                    Vector3::z(),
                    0.5 * b.inner_width,
                    half_h,
                    WallRole::BargeSide,
                ));
            }
        }
        walls.push(Wall3::plate(
            vector3(b.center, yc, h),
            Vector3::x(),
            Vector3::y(),
            0.5 * b.inner_width,
            0.5 * lb,
            WallRole::BargeBottom,
        ));
        for i in 0..grains.len() {
            for wall in &walls {
                let (dist, _) = wall.distance_and_normal(grains.position[i]);
                if dist < grains.radius[i] {
                    return Err(DumpError::OverlapAtStart {
                        id: grains.id[i],
                        x: grains.position[i].x,
                        z: grains.position[i].z,
                        wall: format!("{:?}", wall.role),
                        overlap: grains.radius[i] - dist,
                    });
                }
            }
        }
        let params = SphereParameters {
            contact: s.contact_parameters(),
            gravity: s.water.gravity,
            dt: time_step(s),
            skin: s.dem.skin * dmax,
            medium: s.medium(),
            periodic_y,
        };
        let world = SphereWorld::new(grains, walls, params).map_err(|e| DumpError::Dem {
            phase: "set-up",
            source: e,
        })?;
        Ok(Self {
            world,
            scenario: s.clone(),
        })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Height of the barge bottom (m).
    pub fn bottom(&self) -> Real {
        self.scenario.water.depth + self.scenario.barge.bottom_height
    }

    /// Lets the load settle in the closed barge in still water; the clock is reset to 0 after.
    pub fn fill(&mut self, progress: &mut dyn FnMut(Progress)) -> Result<FillReport, DumpError> {
        let every = ((1e-3 / self.world.params().dt).round() as u64).max(1);
        let fill_err = |e| DumpError::Dem {
            phase: "fill",
            source: e,
        };
        self.world.set_fluid(None).map_err(fill_err)?;
        let world = &mut self.world;
        super::barge::settle(&self.scenario.fill, progress, || {
            world.steps(every).map_err(fill_err)?;
            Ok((world.time(), world.grains.max_speed()))
        })?;
        let g = &self.world.grains;
        let bottom = self.bottom();
        let load_height = (0..g.len())
            .map(|i| g.position[i].z + g.radius[i])
            .fold(bottom, Real::max)
            - bottom;
        let report = FillReport {
            settle_time: self.world.time(),
            max_speed: self.world.grains.max_speed(),
            max_overlap: self.world.max_overlap(),
            load_height,
        };
        self.world.reset_clock();
        Ok(report)
    }

    /// Opens the bottom (t = 0): removed at once, or, for `barge.opening = "sliding"`, split in
    /// two halves that slide apart along x as in 2D ([`move_opening`]).
    pub fn release(&mut self) {
        let bottom = self
            .world
            .walls
            .iter()
            .find(|w| w.role == WallRole::BargeBottom)
            .copied();
        self.world.remove_walls(WallRole::BargeBottom);
        if let (Opening::Sliding, Some(bottom)) = (self.scenario.barge.opening, bottom) {
            if let WallShape3::Plate {
                centre,
                u,
                v,
                half_u,
                half_v,
            } = bottom.shape
            {
                for side in [-1.0, 1.0] {
                    let c = centre + side * 0.5 * half_u * u;
                    self.world.walls.push(Wall3::plate(
                        c,
                        u,
                        v,
                        0.5 * half_u,
                        half_v,
                        WallRole::BargeBottom,
                    ));
                }
                move_opening(&mut self.world, &self.scenario);
            }
        }
    }

    /// The cloud now, as in 2D.
    pub fn sample(&self) -> CloudSample {
        cloud_sample(&self.world, &self.scenario)
    }

    /// The deposit of the spheres below the water surface.
    pub fn deposit(&self) -> Deposit3 {
        deposit(&self.world, &self.scenario)
    }

    /// The world, for the coupled run.
    pub fn into_world(self) -> SphereWorld {
        self.world
    }
}

/// Moves a sliding bottom's two halves to where they are at the world's time t: each slides
/// outward along x at v = `barge.opening_speed`, by v t from its place at the release, so the
/// opening at the centre is 2 v t wide; both are removed once v t reaches half the barge's inner
/// width (the 2D rule, docs/model.md §2). Returns whether the bottom is still opening (nothing to
/// do for an instant opening, or once open).
pub fn move_opening(world: &mut SphereWorld, s: &Scenario) -> bool {
    let b = &s.barge;
    if b.opening != Opening::Sliding || !world.walls.iter().any(|w| w.role == WallRole::BargeBottom)
    {
        return false;
    }
    let shift = b.opening_speed * world.time();
    if shift >= 0.5 * b.inner_width {
        world.remove_walls(WallRole::BargeBottom);
        return false;
    }
    let quarter = 0.25 * b.inner_width;
    for w in world
        .walls
        .iter_mut()
        .filter(|w| w.role == WallRole::BargeBottom)
    {
        if let WallShape3::Plate { centre, .. } = &mut w.shape {
            let side = if centre.x < b.center { -1.0 } else { 1.0 };
            centre.x = b.center + side * (quarter + shift);
            w.velocity = vector3(side * b.opening_speed, 0.0, 0.0);
        }
    }
    true
}

/// The cloud of `world`'s spheres, as in 2D.
pub fn cloud_sample(world: &SphereWorld, s: &Scenario) -> CloudSample {
    let g = &world.grains;
    let h = s.water.depth;
    let below: Vec<_> = g
        .position
        .iter()
        .filter(|p| p.z < h)
        .map(|p| crate::math::vector(p.x, p.z))
        .collect();
    let (front, spread) = if below.is_empty() {
        (h, 0.0)
    } else {
        analysis::cloud_front_and_spread(&below)
    };
    let rest = s.run.rest_speed;
    CloudSample {
        time: world.time(),
        released: below.len(),
        front_depth: h - front,
        spread,
        kinetic_energy: g.kinetic_energy(),
        resting: g.velocity.iter().filter(|v| v.norm() < rest).count(),
    }
}

/// The deposit of `world`'s spheres below the water surface, on bins of one mean diameter.
pub fn deposit(world: &SphereWorld, s: &Scenario) -> Deposit3 {
    let g = &world.grains;
    let h = s.water.depth;
    let released: Vec<(Vector3, Real, Real)> = (0..g.len())
        .filter(|&i| g.position[i].z < h)
        .map(|i| (g.position[i], g.radius[i], g.mass[i]))
        .collect();
    let mean_d = 2.0 * g.radius.iter().sum::<Real>() / g.len().max(1) as Real;
    let mut d = analysis::deposit3(&released, mean_d, s.tank.length);
    if s.barge.length.is_none() && s.tank.sides == Sides::Periodic {
        // A slice of a long barge: along y the deposit is the period.
        d.along_y = None;
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(toml: &str) -> Scenario {
        Scenario::from_toml(&format!("dimensions = 3\n{toml}"), "test").unwrap()
    }

    #[test]
    fn the_load_per_unit_barge_length_is_the_2d_one() {
        // 300 grains per 3 mm of slab: 100 spheres per mm of barge.
        let s = scenario("");
        assert_eq!(sphere_count(&s), 2500);
        let s = scenario("[tank]\nlength = 0.05\n[barge]\nlength = 0.02\n");
        assert_eq!(sphere_count(&s), 2000);
        let s = scenario("[grains]\ncount = 600\n[barge]\nwall_height = 0.3\n");
        assert_eq!(sphere_count(&s), 5000);
    }

    #[test]
    fn the_load_starts_inside_the_barge_without_overlaps() {
        for toml in [
            "",
            "[tank]\nsides = \"walls\"\n",
            "[tank]\nlength = 0.03\n[barge]\nlength = 0.015\n",
        ] {
            let s = scenario(&format!("[grains]\ncount = 30\n{toml}"));
            let d = BargeDump3::new(&s).unwrap();
            let g = &d.world.grains;
            assert_eq!(g.len(), sphere_count(&s));
            assert_eq!(d.world.max_overlap(), 0.0, "{toml}");
            // Widths along y only where the deposit can end along y.
            let spans = s.barge.length.is_none() && s.tank.sides == Sides::Periodic;
            assert_eq!(d.deposit().along_y.is_none(), spans, "{toml}");
            let lb = barge_length(&s);
            let (y0, y1) = (0.5 * (s.tank.length - lb), 0.5 * (s.tank.length + lb));
            for p in &g.position {
                assert!((p.x - s.barge.center).abs() < 0.5 * s.barge.inner_width);
                assert!(p.y > y0 && p.y < y1 && p.z > s.water.depth, "{toml}: {p:?}");
            }
        }
    }
}
