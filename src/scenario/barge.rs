//! The barge-dump scenario (docs/model.md §4): a tank of width W filled to depth h, a barge of inner
//! width b centred at x_c with its bottom at the water surface, a load of grains rained in and
//! settled with the bottom closed, the bottom removed at t = 0, and the run until every grain rests
//! (speed below `run.rest_speed` for `run.rest_duration`) or `run.end_time`.
//!
//! Walls: tank floor z = 0 and sides x = 0, x = W as half-planes; barge sides as thin plates
//! x = x_c ± b/2 for h ≤ z ≤ h + wall_height; barge bottom as the plate z = h, |x − x_c| ≤ b/2.

use super::{Scenario, ScenarioError};
use crate::analysis::{self, CloudSample, Deposit};
use crate::coupling::FluidInput;
use crate::dem::generation::rain_positions;
use crate::dem::grain_set::GrainSet;
use crate::dem::wall::{WallRole, WallSet, WallShape};
use crate::dem::{DemError, DemParameters, DemWorld};
use crate::math::{vector, Real};
use crate::rng::SplitMix64;
use serde::{Deserialize, Serialize};

/// Errors of a dump.
#[derive(Debug, thiserror::Error)]
pub enum DumpError {
    /// Bad scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The DEM stopped.
    #[error("{phase}: {source}")]
    Dem {
        /// Fill or dump.
        phase: &'static str,
        /// Cause.
        source: DemError,
    },
    /// A grain overlaps a wall before anything moved.
    #[error("grain {id} at x = {x:.4} m, z = {z:.4} m overlaps the {wall} by {overlap:.3e} m at the start: check the barge and tank geometry")]
    OverlapAtStart {
        /// Grain id.
        id: u32,
        /// Position x (m).
        x: Real,
        /// Position z (m).
        z: Real,
        /// The wall the grain overlaps, by role.
        wall: String,
        /// Overlap (m).
        overlap: Real,
    },
    /// The load did not come to rest in the closed barge.
    #[error("the load did not settle in the closed barge within fill.max_time = {max_time} s (largest speed {speed:.3e} m/s > fill.rest_speed = {rest_speed} m/s); raise fill.max_time")]
    FillNotSettled {
        /// Allowed time (s).
        max_time: Real,
        /// Largest speed at the end (m/s).
        speed: Real,
        /// Threshold (m/s).
        rest_speed: Real,
    },
}

/// How the settled load looked at t = 0.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FillReport {
    /// Time the rain took to settle (s).
    pub settle_time: Real,
    /// Largest grain speed at the end (m/s).
    pub max_speed: Real,
    /// Largest overlap (m).
    pub max_overlap: Real,
    /// Height of the top of the load above the barge bottom (m).
    pub load_height: Real,
}

/// Why the run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// Every grain at rest.
    Rest,
    /// run.end_time reached.
    EndTime,
    /// The run stopped on an error (NaN, a grain escaping, …).
    Failed,
}

/// Result of a dump.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DumpOutcome {
    /// Grains in the load.
    pub grains: usize,
    /// Grains that left the barge.
    pub released: usize,
    /// Simulated time after release (s).
    pub simulated_time: Real,
    /// DEM steps after release.
    pub steps: u64,
    /// DEM time step (s).
    pub dt: Real,
    /// Why it stopped.
    pub ended_by: EndReason,
    /// The deposit (released grains).
    pub deposit: Deposit,
    /// Cloud time series.
    pub series: Vec<CloudSample>,
    /// Front speed fitted while the front is between 20 % and 80 % of the depth (m/s).
    pub front_speed: Option<Real>,
    /// Time after release from which 99 % of the grains are slower than `run.rest_speed` in
    /// every sample of the series (s); see [`analysis::resting_from`].
    #[serde(default)]
    pub resting_99: Option<Real>,
    /// Single-grain terminal speed of the drag law, for comparison (m/s).
    pub terminal_speed: Real,
    /// Digest of the final state.
    pub digest: String,
}

/// Progress of a phase.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// "fill" or "dump".
    pub phase: &'static str,
    /// Simulated time in the phase (s).
    pub time: Real,
    /// Largest time of the phase (s).
    pub end: Real,
}

/// The height above the barge bottom (m) of the column the load rains in as (every grain at the
/// largest diameter): the walls must be at least this tall.
pub fn load_column_height(s: &Scenario) -> Real {
    let dmax = s.grains.size.max_diameter();
    let half = 0.5 * s.barge.inner_width;
    let x0 = s.barge.center - half;
    let (_, top) = rain_positions(
        &vec![dmax; s.grains.count],
        x0,
        x0 + s.barge.inner_width,
        s.water.depth,
        &mut SplitMix64::new(0),
    );
    top + 0.5 * dmax - s.water.depth
}

/// Raises the barge walls, where the load's column would overtop them, to 1.1 times the column
/// (rounded up to a whole millimetre): a larger load fills the barge higher, not wider. Returns
/// whether the walls were raised. In 3D the column is the one of [`super::barge3`].
pub fn raise_walls_for_load(s: &mut Scenario) -> bool {
    let needed = if s.dimensions == 3 {
        super::barge3::load_column_height(s)
    } else {
        load_column_height(s)
    };
    if needed > s.barge.wall_height {
        s.barge.wall_height = (1.1 * needed * 1e3).ceil() / 1e3;
        true
    } else {
        false
    }
}

/// Refuses a load that cannot rain into the barge below the top of its walls.
pub fn check_load_fits(s: &Scenario) -> Result<(), ScenarioError> {
    let needed = load_column_height(s);
    if needed > s.barge.wall_height {
        return Err(ScenarioError::Invalid {
            key: "grains.count",
            value: s.grains.count.to_string(),
            allowed: format!(
                "the load rains into the barge as a column {needed:.4} m tall, above its walls (barge.wall_height = {} m): use fewer grains, a wider barge or taller walls",
                s.barge.wall_height
            ),
        });
    }
    Ok(())
}

/// The fill's rule, in 2D and 3D: `advance` moves the load on by about a millisecond and says the
/// time and the largest speed; the load has settled once every grain has been slower than
/// `fill.rest_speed` for `fill.rest_duration` ([`super::repose::RestWatch`]), and
/// [`DumpError::FillNotSettled`] is the answer at `fill.max_time`.
pub(super) fn settle(
    f: &super::FillSection,
    progress: &mut dyn FnMut(Progress),
    mut advance: impl FnMut() -> Result<(Real, Real), DumpError>,
) -> Result<(), DumpError> {
    let mut watch = super::repose::RestWatch::new(f.rest_speed, f.rest_duration);
    loop {
        let (t, vmax) = advance()?;
        if watch.rested(t, vmax) {
            return Ok(());
        }
        if t >= f.max_time {
            return Err(DumpError::FillNotSettled {
                max_time: f.max_time,
                speed: vmax,
                rest_speed: f.rest_speed,
            });
        }
        progress(Progress {
            phase: "fill",
            time: t,
            end: f.max_time,
        });
    }
}

/// The end of a dump, in 2D and 3D (docs/model.md §4): the share `run.rest_fraction` of the grains
/// slower than `run.rest_speed` for `run.rest_duration`, or `run.end_time`; checked after each
/// coupling interval.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct RunEnd {
    since: Option<Real>,
}

impl RunEnd {
    /// Why the run ends at time `t` (s) with `slow` of its `grains` below the rest speed, if it does.
    pub fn check(
        &mut self,
        r: &super::RunSection,
        t: Real,
        slow: usize,
        grains: usize,
    ) -> Option<EndReason> {
        if slow >= analysis::share_of(r.rest_fraction, grains) {
            let since = *self.since.get_or_insert(t);
            if t - since >= r.rest_duration - 1e-12 {
                return Some(EndReason::Rest);
            }
        } else {
            self.since = None;
        }
        (t >= r.end_time - 1e-12).then_some(EndReason::EndTime)
    }
}

/// The barge dump: the DEM world and the scenario that built it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct BargeDump {
    /// The DEM.
    pub world: DemWorld,
    /// Not in a checkpoint's payload: the scenario is checked by its digest and handed back.
    #[serde(skip)]
    scenario: Scenario,
    /// Indices of the two sliding bottom halves while a sliding opening is under way.
    sliding: Option<(usize, usize)>,
}

impl BargeDump {
    /// Hands back the scenario a checkpoint's payload leaves out (checked by its digest).
    pub(crate) fn set_scenario(&mut self, s: Scenario) {
        self.scenario = s;
    }

    /// Builds tank, barge and the rained-in (not yet settled) load.
    pub fn new(s: &Scenario) -> Result<Self, DumpError> {
        s.validate()?;
        let mut rng = SplitMix64::new(s.grains.seed);
        let diameters = s.grains.size.sample(s.grains.count, &mut rng);
        let h = s.water.depth + s.barge.bottom_height;
        let (w, b) = (s.tank.width, &s.barge);
        let x0 = b.center - 0.5 * b.inner_width;
        let x1 = b.center + 0.5 * b.inner_width;
        let (pos, _) = rain_positions(&diameters, x0, x1, h, &mut rng);
        let mut grains = GrainSet::new();
        for (p, d) in pos.iter().zip(&diameters) {
            grains.push(*p, *d, s.grains.density);
        }
        let mut walls = WallSet::tank(w);
        let top = h + b.wall_height;
        walls.add(
            WallShape::Segment {
                a: vector(x0, h),
                b: vector(x0, top),
            },
            WallRole::BargeSide,
        );
        walls.add(
            WallShape::Segment {
                a: vector(x1, h),
                b: vector(x1, top),
            },
            WallRole::BargeSide,
        );
        walls.add(
            WallShape::Segment {
                a: vector(x0, h),
                b: vector(x1, h),
            },
            WallRole::BargeBottom,
        );
        for i in 0..grains.len() {
            for (_, wall) in walls.iter() {
                let (dist, _) = wall.distance_and_normal(grains.position[i]);
                if dist < grains.radius[i] {
                    return Err(DumpError::OverlapAtStart {
                        id: grains.id[i],
                        x: grains.position[i].x,
                        z: grains.position[i].y,
                        wall: format!("{:?}", wall.role),
                        overlap: grains.radius[i] - dist,
                    });
                }
            }
        }
        let dmax = s.grains.size.max_diameter();
        let params = DemParameters {
            contact: s.contact_parameters(),
            gravity: s.water.gravity,
            dt: s.dem_time_step(),
            skin: s.dem.skin * dmax,
            medium: s.medium(),
            domain: Some((
                vector(-0.5 * dmax, -0.5 * dmax),
                vector(w + 0.5 * dmax, top + 1.0),
            )),
        };
        let world = DemWorld::new(grains, walls, params).map_err(|e| DumpError::Dem {
            phase: "set-up",
            source: e,
        })?;
        Ok(Self {
            world,
            scenario: s.clone(),
            sliding: None,
        })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Steps per ~1 ms of simulated time (the check interval).
    fn check_every(&self) -> u64 {
        ((1e-3 / self.world.parameters().dt).round() as u64).max(1)
    }

    /// Lets the rained-in load settle in the closed barge; the clock is reset to 0 afterwards.
    pub fn fill(&mut self, progress: &mut dyn FnMut(Progress)) -> Result<FillReport, DumpError> {
        let every = self.check_every();
        let world = &mut self.world;
        settle(&self.scenario.fill, progress, || {
            for _ in 0..every {
                world.step(FluidInput::Still).map_err(|e| DumpError::Dem {
                    phase: "fill",
                    source: e,
                })?;
            }
            Ok((world.time(), world.grains().max_speed()))
        })?;
        let g = &self.world.grains();
        let bottom = self.bottom();
        let load_height = (0..g.len())
            .map(|i| g.position[i].y + g.radius[i])
            .fold(bottom, Real::max)
            - bottom;
        let report = FillReport {
            settle_time: self.world.time(),
            max_speed: g.max_speed(),
            max_overlap: self.world.max_overlap(),
            load_height,
        };
        self.world.reset_clock();
        Ok(report)
    }

    /// Height of the barge bottom (m).
    pub fn bottom(&self) -> Real {
        self.scenario.water.depth + self.scenario.barge.bottom_height
    }

    /// Left edge, centre and right edge of the barge bottom, and its height (m).
    fn bottom_edges(&self) -> (Real, Real, Real, Real) {
        let b = &self.scenario.barge;
        (
            b.center - 0.5 * b.inner_width,
            b.center,
            b.center + 0.5 * b.inner_width,
            self.bottom(),
        )
    }

    /// Opens the bottom (t = 0): removed at once, or split in two halves that slide apart.
    pub fn release(&mut self) {
        self.world.walls.remove_role(WallRole::BargeBottom);
        if self.scenario.barge.opening == super::Opening::Sliding {
            let (x0, xc, x1, z) = self.bottom_edges();
            let l = self.world.walls.add(
                WallShape::Segment {
                    a: vector(x0, z),
                    b: vector(xc, z),
                },
                WallRole::BargeBottom,
            );
            let r = self.world.walls.add(
                WallShape::Segment {
                    a: vector(xc, z),
                    b: vector(x1, z),
                },
                WallRole::BargeBottom,
            );
            self.sliding = Some((l, r));
        }
        self.world.invalidate_neighbors();
    }

    /// Moves a sliding bottom to where it is at the current time; removes it once fully open.
    fn update_opening(&mut self) {
        let Some((l, r)) = self.sliding else { return };
        let (x0, xc, x1, z) = self.bottom_edges();
        let b = &self.scenario.barge;
        let s = b.opening_speed * self.world.time();
        if s >= 0.5 * b.inner_width {
            self.world.walls.remove_role(WallRole::BargeBottom);
            self.world.invalidate_neighbors();
            self.sliding = None;
            return;
        }
        let v = b.opening_speed;
        self.world.move_wall(
            l,
            WallShape::Segment {
                a: vector(x0 - s, z),
                b: vector(xc - s, z),
            },
            vector(-v, 0.0),
        );
        self.world.move_wall(
            r,
            WallShape::Segment {
                a: vector(xc + s, z),
                b: vector(x1 + s, z),
            },
            vector(v, 0.0),
        );
    }

    /// One DEM step of the dump with the given fluid state, moving an opening bottom first.
    pub fn step(&mut self, fluid: FluidInput<'_>) -> Result<(), DumpError> {
        self.update_opening();
        self.world.step(fluid).map_err(|e| DumpError::Dem {
            phase: "dump",
            source: e,
        })
    }

    /// The cloud's state now.
    pub fn sample(&self) -> CloudSample {
        let g = &self.world.grains();
        let h = self.scenario.water.depth;
        let below: Vec<_> = g.position.iter().filter(|p| p.y < h).copied().collect();
        let (front, spread) = if below.is_empty() {
            (h, 0.0)
        } else {
            analysis::cloud_front_and_spread(&below)
        };
        CloudSample {
            time: self.world.time(),
            released: below.len(),
            front_depth: h - front,
            spread,
            kinetic_energy: g.kinetic_energy(),
            resting: g.count_slower_than(self.scenario.run.rest_speed),
        }
    }
}
