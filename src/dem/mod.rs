//! Discrete Element Method for the grains (docs/model.md §1; paper eqs. 1–3, 7–9).
//!
//! Each step of [`DemWorld::step`] is a sequence of named stages:
//!
//! 1. [`DemWorld::update_neighbors`]: rebuild the Verlet list when a grain has moved > skin/2;
//! 2. [`DemWorld::pair_forces`]: the contact law of [`contact_law`] for every listed pair (each
//!    grain's row of partners j > i), with its rolling resistance (docs/model.md §1.1b) when μ_r > 0;
//!    each pair's force and moments are stored beside it;
//! 3. [`DemWorld::grain_stage`], per grain: the reactions of the pairs in which it is the partner, the
//!    same law against walls (immovable, infinite radius), then fluid force, gravity and buoyancy and
//!    symplectic Euler `v ← v + Δt F/(m + m')`, `ω ← ω + Δt M/(I + I')`, `x ← x + Δt v`, with the
//!    checks that a step moves no grain farther than its radius, leaves every value finite, and keeps
//!    grains in the domain.
//!
//! Stages 2 and 3 run as jobs over fixed chunks of [`GRAIN_CHUNK`] grains ([`crate::work`]): every
//! grain sums its own forces in a fixed order (its row, then the reactions in pair order, then its
//! walls), so the result is the same bits on any number of threads.
//!
//! The pair loop of stage 2 runs through the job's pairs in one pass (each pair knows its row grain,
//! so the loop has no row bookkeeping), as a pipeline of three stages: while pair l's law is
//! evaluated, pair l+1's normal is divided out and pair l+2's distance has its square root taken.
//! The two slowest operations of a pair, one waiting on the other, thus run beside the laws of the
//! two pairs before it instead of heading its own. On one thread each grain's row sum is kept beside
//! the reactions it receives and the two are added once the pass is over (the same terms in the
//! same order as the two passes of several threads).
//!
//! The pair loop of stage 2 and the update of stage 3 are compiled again with AVX2 (three-operand
//! forms, fewer register copies) and chosen at run time by [`crate::work::avx2`]; they perform the
//! same IEEE operations in the same order (Rust contracts no multiply–add on its own, and AVX2 does
//! not enable FMA), so the bits do not depend on the processor's instruction set. (An AVX-512 copy
//! was dropped: no machine of this project has AVX-512, so it ran untested.)
//!
//! The tangential spring increment uses the same velocity that moves the grains, so it equals the
//! relative tangential displacement of the step (Cundall & Strack 1979).

pub mod bench_bed;
pub mod broad_phase;
pub mod contact_law;
pub mod generation;
pub mod grain_set;
mod grain_stage;
mod integrator;
mod pairs;
pub mod spheres;
pub mod wall;

use crate::coupling::drag::{DragConstants, Medium};
use crate::coupling::FluidInput;
use crate::math::{div_by, perp, Real, Vector};
use crate::work::{self, SharedWorkers};
use broad_phase::NeighborList;
use contact_law::{
    ContactKinematics, ContactLaw, ContactParameters, RollingConstants, SpringDashpot,
};
use grain_set::GrainSet;
use grain_stage::*;
use integrator::*;
use pairs::*;
use wall::WallSet;

/// Errors of a DEM run.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum DemError {
    /// The time step exceeds the integrator's stability limit.
    #[error("DEM time step {dt:.3e} s is above the stability limit {limit:.3e} s of the integrator (stiffest contact); use at most {limit:.3e} s")]
    TimeStepTooLarge {
        /// Requested step (s).
        dt: Real,
        /// Limit (s).
        limit: Real,
    },
    /// A step would move a grain farther than its radius (tunnelling).
    #[error("step {step} (t = {time:.6} s): grain {id} moved {distance:.3e} m in one step, more than its radius {radius:.3e} m")]
    Tunnelling {
        /// Step index.
        step: u64,
        /// Simulated time (s).
        time: Real,
        /// Grain id.
        id: u32,
        /// Distance moved (m).
        distance: Real,
        /// Radius (m).
        radius: Real,
    },
    /// A non-finite value appeared.
    #[error("step {step} (t = {time:.6} s): grain {id} has a non-finite {what}")]
    NonFinite {
        /// Step index.
        step: u64,
        /// Simulated time (s).
        time: Real,
        /// Grain id.
        id: u32,
        /// Which quantity.
        what: &'static str,
    },
    /// A grain left the simulation domain.
    #[error("step {step} (t = {time:.6} s): grain {id} escaped the domain at x = {x:.4} m, z = {z:.4} m")]
    Escaped {
        /// Step index.
        step: u64,
        /// Simulated time (s).
        time: Real,
        /// Grain id.
        id: u32,
        /// Position x (m).
        x: Real,
        /// Position z (m).
        z: Real,
    },
    /// A periodic y range too short for the minimum-image convention.
    #[error("the periodic length in y, {length:.4} m, must exceed {needed:.4} m (two grain diameters plus two skins) so that each pair has one image")]
    PeriodTooShort {
        /// Period L_y (m).
        length: Real,
        /// Least period (m).
        needed: Real,
    },
    /// Fluid samples do not match the grains.
    #[error("fluid samples for {got} grains handed to a DEM with {expected} grains")]
    SampleCount {
        /// Grains in the DEM.
        expected: usize,
        /// Samples given.
        got: usize,
    },
}

/// Everything a DEM step needs besides the grains and walls.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DemParameters {
    /// Contact law.
    pub contact: ContactParameters,
    /// Gravitational acceleration g (m/s², acting along −z).
    pub gravity: Real,
    /// Time step Δt (s).
    pub dt: Real,
    /// Neighbour-list skin (m).
    pub skin: Real,
    /// Fluid around the grains.
    pub medium: Medium,
    /// Grains must stay inside [lo, hi] (x and z), or the run stops with [`DemError::Escaped`].
    pub domain: Option<(Vector, Vector)>,
}

/// The DEM façade: grains, walls, contact history, time.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct DemWorld {
    /// The grains: read through [`DemWorld::grains`], changed through [`DemWorld::grains_mut`],
    /// which marks the per-grain constants computed from them stale.
    grains: GrainSet,
    /// The walls.
    pub walls: WallSet,
    params: DemParameters,
    neighbors: NeighborList,
    time: Real,
    step: u64,
    contacts: usize,
    wall_drift: Real,
    #[serde(skip, default = "work::serial")]
    workers: SharedWorkers,
    /// Whether the last pair stage added the reactions to the partners itself.
    reactions_added: bool,
    /// Scratch of the pair stage on one thread: each grain's sum of the reactions so far and of its
    /// own row. All zero between steps: the end of the pass takes every grain's sums and leaves zero
    /// behind.
    #[serde(skip)]
    reaction_sum: Vec<ReactionSum>,
    /// Which instructions the pair stage may use.
    #[serde(skip)]
    instructions: Instructions,
    /// Each grain's factors of the integration that depend on its mass, size and the medium only.
    #[serde(skip)]
    step_constants: StepConstantArrays,
    /// The grain count and Δt (bits) `step_constants` were computed for.
    #[serde(skip)]
    step_constants_for: Option<(usize, u64)>,
}

/// Which instructions the pair stage may use; the bits are the same either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Instructions {
    /// The widest the processor has of those the loops are compiled for (AVX2 where present).
    #[default]
    Widest,
    /// The build's baseline (for checking that the bits do not depend on the choice).
    Baseline,
}

impl DemWorld {
    /// A world at t = 0. Refuses a time step above the stability limit of the lightest grain pair.
    pub fn new(grains: GrainSet, walls: WallSet, params: DemParameters) -> Result<Self, DemError> {
        if !grains.is_empty() {
            let limit = params.contact.stability_limit(0.5 * grains.min_mass());
            if params.dt > limit {
                return Err(DemError::TimeStepTooLarge {
                    dt: params.dt,
                    limit,
                });
            }
        }
        let neighbors = NeighborList::new(params.skin).with_rolling(&params.contact);
        Ok(Self {
            grains,
            walls,
            params,
            neighbors,
            time: 0.0,
            step: 0,
            contacts: 0,
            wall_drift: 0.0,
            workers: work::serial(),
            reactions_added: false,
            reaction_sum: Vec::new(),
            instructions: Instructions::default(),
            step_constants: StepConstantArrays::default(),
            step_constants_for: None,
        })
    }

    /// Runs the force and integration stages on `workers` (the bits do not depend on them).
    pub fn set_workers(&mut self, workers: SharedWorkers) {
        self.workers = workers;
    }

    /// Chooses the instructions of the pair stage (the bits do not depend on them).
    pub fn set_instructions(&mut self, instructions: Instructions) {
        self.instructions = instructions;
    }

    /// The workers the stages run on.
    pub fn workers(&self) -> SharedWorkers {
        self.workers.clone()
    }

    /// Advances `n` steps with the same fluid input, on the workers' threads (the hand-over to them
    /// is paid once for the `n` steps).
    pub fn steps(&mut self, n: u64, fluid: FluidInput<'_>) -> Result<(), DemError> {
        let workers = self.workers.clone();
        let mut result = Ok(());
        workers.install(&mut || {
            for _ in 0..n {
                if let Err(e) = self.step(fluid) {
                    result = Err(e);
                    return;
                }
            }
        });
        result
    }

    /// Parameters in use.
    pub fn parameters(&self) -> &DemParameters {
        &self.params
    }

    /// Simulated time (s).
    pub fn time(&self) -> Real {
        self.time
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Resets the clock (the barge dump starts t = 0 at the release).
    pub fn reset_clock(&mut self) {
        self.time = 0.0;
        self.step = 0;
    }

    /// Pairs and grain–wall contacts that carried a force in the last step.
    pub fn active_contacts(&self) -> usize {
        self.contacts
    }

    /// The neighbour list (for diagnostics).
    pub fn neighbors(&self) -> &NeighborList {
        &self.neighbors
    }

    /// Changes the time step (s), refusing one above the stability limit. Call with the clock reset.
    pub fn set_time_step(&mut self, dt: Real) -> Result<(), DemError> {
        let limit = self
            .params
            .contact
            .stability_limit(0.5 * self.grains.min_mass());
        if !(dt > 0.0 && dt <= limit) {
            return Err(DemError::TimeStepTooLarge { dt, limit });
        }
        self.params.dt = dt;
        Ok(())
    }

    /// Moves wall `index` (a sliding barge bottom); the neighbour list is rebuilt once the walls have
    /// moved half a skin since its last build.
    pub fn move_wall(&mut self, index: usize, shape: wall::WallShape, velocity: Vector) {
        self.wall_drift += self.walls.move_wall(index, shape, velocity);
        if self.wall_drift > 0.5 * self.params.skin {
            self.neighbors.invalidate();
            self.wall_drift = 0.0;
        }
    }

    /// The grains.
    pub fn grains(&self) -> &GrainSet {
        &self.grains
    }

    /// The grains, to change by hand (a mass, a radius, a velocity, a grain added): the neighbour
    /// list and each grain's integration constants are rebuilt before the next step, so that no
    /// step uses constants of the grains as they were. Bit-neutral: a rebuild changes no result.
    pub fn grains_mut(&mut self) -> &mut GrainSet {
        self.invalidate_neighbors();
        &mut self.grains
    }

    /// The fluid impulses and the vertical contact impulses accumulated on each grain since the
    /// last take, each reset to zero (what a coupling interval hands to the fluid).
    pub fn take_impulses(&mut self) -> (Vec<Vector>, Vec<Real>) {
        (
            self.grains.take_fluid_impulse(),
            self.grains.take_contact_impulse(),
        )
    }

    /// Call after changing walls or grains by hand: the neighbour list (and each grain's integration
    /// constants) are rebuilt before the next step.
    pub fn invalidate_neighbors(&mut self) {
        self.neighbors.invalidate();
        self.step_constants_for = None;
    }

    /// Each grain's [`StepConstants`], computed again when the grain count or Δt has changed.
    fn refresh_step_constants(&mut self) {
        let key = (self.grains.len(), self.params.dt.to_bits());
        if self.step_constants_for == Some(key) {
            return;
        }
        let p = &self.params;
        self.step_constants =
            StepConstantArrays::new(&p.medium, &p.contact, p.dt, -p.gravity, &self.grains);
        self.step_constants_for = Some(key);
    }

    /// Largest overlap (m) between two grains or a grain and a wall, over the current list.
    pub fn max_overlap(&self) -> Real {
        let g = &self.grains;
        let nl = &self.neighbors;
        let mut worst: Real = 0.0;
        for i in 0..g.len().min(nl.start.len().saturating_sub(1)) {
            for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                let j = nl.partner[k] as usize;
                let d = (g.position[j] - g.position[i]).norm();
                worst = worst.max(g.radius[i] + g.radius[j] - d);
            }
        }
        for (_, w) in self.walls.iter() {
            for k in 0..g.len() {
                let (d, _) = w.distance_and_normal(g.position[k]);
                worst = worst.max(g.radius[k] - d);
            }
        }
        worst
    }

    /// Advances one step of Δt with the given fluid state at the grains.
    pub fn step(&mut self, fluid: FluidInput<'_>) -> Result<(), DemError> {
        if let FluidInput::Samples(s) = fluid {
            if s.len() != self.grains.len() || s.density.len() != self.grains.len() {
                return Err(DemError::SampleCount {
                    expected: self.grains.len(),
                    got: s.len().min(s.density.len()),
                });
            }
        }
        self.update_neighbors();
        self.contacts = 0;
        self.pair_forces();
        self.grain_stage(fluid)?;
        self.step += 1;
        self.time = self.step as Real * self.params.dt;
        Ok(())
    }

    /// Stage 1: rebuild the neighbour list if needed.
    pub fn update_neighbors(&mut self) {
        self.neighbors.update(&self.grains, &self.walls);
    }

    /// Stage 2: grain–grain contact forces; sets `force` and `torque` to the pairs' sum.
    ///
    /// Two passes over fixed chunks of [`GRAIN_CHUNK`] grains: each grain evaluates the pairs of its
    /// row (partners j > i), keeping their sum and storing each pair's force and moments; then each
    /// grain subtracts the reactions of the pairs in which it is the partner, in pair order. The
    /// sums are the same bits whether the chunks run on one thread or several.
    pub fn pair_forces(&mut self) {
        let g = &mut self.grains;
        let nl = &mut self.neighbors;
        let c = &self.params.contact;
        let dt = self.params.dt;
        let n = g.len();
        let bounds = work::chunk_bounds(n, GRAIN_CHUNK);
        let one_thread = bounds.len() == 2 || self.workers.count() == 1;
        if !one_thread && (!nl.keep_pair_forces || nl.pair_force.len() != nl.partner.len()) {
            nl.keep_pair_forces(nl.partner.len());
        }
        let pair_bounds: Vec<usize> = bounds.iter().map(|&b| nl.start[b] as usize).collect();
        let law = Law::new(c, c.friction, dt);
        let wide = self.instructions == Instructions::Widest;
        let kin = Kinematics {
            pos: &g.position,
            vel: &g.velocity,
            omg: &g.angular_velocity,
            rad: &g.radius,
        };
        let rows = Rows {
            partner: &nl.partner,
            owner: &nl.owner,
            sqrt_meff: &nl.sqrt_meff,
            rolling: &nl.rolling,
        };
        if one_thread {
            // On this thread: each pair adds its reaction to the partner as it goes, which sums the
            // same terms in the same order as the two passes below (the same bits, less traffic).
            if self.reaction_sum.len() != n {
                self.reaction_sum.clear();
                self.reaction_sum.resize(n, ReactionSum::default());
            }
            let out = RowOut {
                first: 0,
                first_pair: 0,
                reaction_sum: &mut self.reaction_sum,
                force: &mut g.force,
                torque: &mut g.torque,
                shear: &mut nl.shear,
                roll: &mut nl.roll,
                touching: &mut nl.touching,
                pair_force: &mut nl.pair_force,
                pair_torque: &mut nl.pair_torque,
                pair_rolling: &mut nl.pair_rolling,
            };
            self.contacts += if law.rolling {
                law.rows_here::<true, true>(&kin, &rows, out, wide)
            } else {
                law.rows_here::<false, true>(&kin, &rows, out, wide)
            };
            self.reactions_added = true;
            return;
        }
        self.reactions_added = false;
        let mut force = work::split_at_bounds(&mut g.force, &bounds);
        let mut torque = work::split_at_bounds(&mut g.torque, &bounds);
        let mut shear = work::split_at_bounds(&mut nl.shear, &pair_bounds);
        let mut roll = work::split_at_bounds(&mut nl.roll, &pair_bounds);
        let mut touching = work::split_at_bounds(&mut nl.touching, &pair_bounds);
        let mut pf = work::split_at_bounds(&mut nl.pair_force, &pair_bounds);
        let mut pt = work::split_at_bounds(&mut nl.pair_torque, &pair_bounds);
        let mut pr = work::split_at_bounds(&mut nl.pair_rolling, &pair_bounds);
        let jobs = bounds.len() - 1;
        let mut active = vec![0usize; jobs];
        {
            let (law, kin, rows) = (&law, &kin, &rows);
            let list: Vec<work::Job<'_>> = active
                .iter_mut()
                .enumerate()
                .rev()
                .map(|(c, act)| {
                    let out = RowOut {
                        first: bounds[c],
                        first_pair: pair_bounds[c],
                        reaction_sum: &mut [],
                        force: force.pop().expect("one piece a chunk"),
                        torque: torque.pop().expect("one piece a chunk"),
                        shear: shear.pop().expect("one piece a chunk"),
                        roll: roll.pop().expect("one piece a chunk"),
                        touching: touching.pop().expect("one piece a chunk"),
                        pair_force: pf.pop().expect("one piece a chunk"),
                        pair_torque: pt.pop().expect("one piece a chunk"),
                        pair_rolling: pr.pop().expect("one piece a chunk"),
                    };
                    Box::new(move || {
                        *act = if law.rolling {
                            law.rows_here::<true, false>(kin, rows, out, wide)
                        } else {
                            law.rows_here::<false, false>(kin, rows, out, wide)
                        }
                    }) as work::Job<'_>
                })
                .collect();
            run_jobs(&*self.workers, list);
        }
        self.contacts += active.iter().sum::<usize>();
    }

    /// Stages 2b–4, per fixed chunk of grains in one job each: the reactions of the pairs in which a
    /// grain is the partner (in pair order), its wall contacts (in wall order), then fluid force,
    /// gravity, buoyancy and the symplectic Euler update with the checks. The error reported is that
    /// of the first failing grain.
    pub fn grain_stage(&mut self, fluid: FluidInput<'_>) -> Result<(), DemError> {
        self.refresh_step_constants();
        let g = &mut self.grains;
        let nl = &mut self.neighbors;
        let c = &self.params.contact;
        let n = g.len();
        let bounds = work::chunk_bounds(n, GRAIN_CHUNK);
        let wb: Vec<usize> = bounds.iter().map(|&b| nl.wall_start[b] as usize).collect();
        let wall_law = Law::new(c, c.wall_friction, self.params.dt);
        let integrator = Integrator {
            dt: self.params.dt,
            gz: -self.params.gravity,
            medium: &self.params.medium,
            fluid,
            step: self.step,
            time: self.time,
            wide: self.instructions == Instructions::Widest,
        };
        let fixed = GrainConstants {
            id: &g.id,
            radius: &g.radius,
            inertia: &g.inertia,
            volume: &g.volume,
            external_torque: &g.external_torque,
            step: &self.step_constants.step,
            wet: &self.step_constants.wet,
            wall: &self.step_constants.wall,
        };
        let reactions = Reactions {
            col_start: &nl.col_start,
            col_pair: &nl.col_pair,
            pair_force: &nl.pair_force,
            pair_torque: &nl.pair_torque,
            pair_rolling: &nl.pair_rolling,
            rolling: wall_law.rolling,
        };
        let walls = &self.walls;
        let (wall_grain, wall_index) = (&nl.wall_grain, &nl.wall_index);
        if bounds.len() == 2 || self.workers.count() == 1 {
            // On this thread, without cutting anything.
            let mut chunk = GrainChunk {
                first: 0,
                force: &mut g.force,
                torque: &mut g.torque,
                position: &mut g.position,
                velocity: &mut g.velocity,
                omega: &mut g.angular_velocity,
                fluid_impulse: &mut g.fluid_impulse,
                contact_impulse_z: &mut g.contact_impulse_z,
            };
            let contacts = WallCandidates {
                grain: wall_grain,
                wall: wall_index,
                shear: &mut nl.wall_shear,
                roll: &mut nl.wall_roll,
                touching: &mut nl.wall_touching,
            };
            if !self.reactions_added {
                reactions.add(&mut chunk);
            }
            self.contacts += wall_law.candidates(&fixed, walls, &mut chunk, contacts);
            integrator.grains(&fixed, chunk)?;
            return self.domain_check();
        }
        let mut force = work::split_at_bounds(&mut g.force, &bounds);
        let mut torque = work::split_at_bounds(&mut g.torque, &bounds);
        let mut position = work::split_at_bounds(&mut g.position, &bounds);
        let mut velocity = work::split_at_bounds(&mut g.velocity, &bounds);
        let mut omega = work::split_at_bounds(&mut g.angular_velocity, &bounds);
        let mut impulse = work::split_at_bounds(&mut g.fluid_impulse, &bounds);
        let mut contact_z = work::split_at_bounds(&mut g.contact_impulse_z, &bounds);
        let mut shear = work::split_at_bounds(&mut nl.wall_shear, &wb);
        let mut roll = work::split_at_bounds(&mut nl.wall_roll, &wb);
        let mut touching = work::split_at_bounds(&mut nl.wall_touching, &wb);
        let jobs = bounds.len() - 1;
        let mut results: Vec<Result<usize, DemError>> = (0..jobs).map(|_| Ok(0)).collect();
        {
            let (wall_law, integrator, fixed, reactions) =
                (&wall_law, &integrator, &fixed, &reactions);
            let added = self.reactions_added;
            let list: Vec<work::Job<'_>> = results
                .iter_mut()
                .enumerate()
                .rev()
                .map(|(c, res)| {
                    let mut chunk = GrainChunk {
                        first: bounds[c],
                        force: force.pop().expect("one piece a chunk"),
                        torque: torque.pop().expect("one piece a chunk"),
                        position: position.pop().expect("one piece a chunk"),
                        velocity: velocity.pop().expect("one piece a chunk"),
                        omega: omega.pop().expect("one piece a chunk"),
                        fluid_impulse: impulse.pop().expect("one piece a chunk"),
                        contact_impulse_z: contact_z.pop().expect("one piece a chunk"),
                    };
                    let contacts = WallCandidates {
                        grain: &wall_grain[wb[c]..wb[c + 1]],
                        wall: &wall_index[wb[c]..wb[c + 1]],
                        shear: shear.pop().expect("one piece a chunk"),
                        roll: roll.pop().expect("one piece a chunk"),
                        touching: touching.pop().expect("one piece a chunk"),
                    };
                    Box::new(move || {
                        if !added {
                            reactions.add(&mut chunk);
                        }
                        let active = wall_law.candidates(fixed, walls, &mut chunk, contacts);
                        *res = integrator.grains(fixed, chunk).map(|()| active);
                    }) as work::Job<'_>
                })
                .collect();
            run_jobs(&*self.workers, list);
        }
        for r in results {
            self.contacts += r?;
        }
        self.domain_check()
    }

    /// Every grain inside the domain, or the first that left it.
    fn domain_check(&self) -> Result<(), DemError> {
        let g = &self.grains;
        if let Some((lo, hi)) = self.params.domain {
            for i in 0..g.len() {
                let p = g.position[i];
                if p.x < lo.x || p.x > hi.x || p.y < lo.y || p.y > hi.y {
                    return Err(DemError::Escaped {
                        step: self.step,
                        time: self.time,
                        id: g.id[i],
                        x: p.x,
                        z: p.y,
                    });
                }
            }
        }
        Ok(())
    }

    /// FNV-1a 64-bit digest of the full dynamic state (ids, positions, velocities, spins, contact
    /// history, time): equal digests mean bit-identical states.
    pub fn digest(&self) -> u64 {
        let mut h = crate::digest::Fnv64::new();
        h.u64(self.step);
        h.f64(self.time);
        let g = &self.grains;
        for i in 0..g.len() {
            h.u64(g.id[i] as u64);
            h.f64(g.position[i].x);
            h.f64(g.position[i].y);
            h.f64(g.velocity[i].x);
            h.f64(g.velocity[i].y);
            h.f64(g.angular_velocity[i]);
        }
        for &s in &self.neighbors.shear {
            h.f64(s);
        }
        for &s in &self.neighbors.wall_shear {
            h.f64(s);
        }
        for &s in self.neighbors.roll.iter().chain(&self.neighbors.wall_roll) {
            h.f64(s);
        }
        h.finish()
    }
}

/// Grains per job of the force and integration stages: fixed, so that the chunks and hence the bits
/// do not depend on the number of threads.
pub const GRAIN_CHUNK: usize = 2048;

/// Runs the jobs on the workers (on this thread when there is one job).
fn run_jobs(workers: &dyn work::Workers, mut list: Vec<work::Job<'_>>) {
    if list.len() == 1 {
        (list.pop().expect("one job"))();
    } else {
        workers.run(list);
    }
}

#[cfg(test)]
mod tests {
    use super::{bench_bed, Instructions};
    use crate::coupling::FluidInput;
    use std::cell::Cell;

    /// Which copy of the pair loop ran.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub(super) enum Path {
        Avx2,
        Baseline,
    }

    thread_local! {
        /// Calls of the pair loop's AVX2 and baseline copies on this thread.
        static RAN: Cell<(u64, u64)> = const { Cell::new((0, 0)) };
    }

    /// Counts a call of the pair loop's copy `p` (unit-test builds only).
    pub(super) fn ran(p: Path) {
        RAN.with(|r| {
            let (a, b) = r.get();
            r.set(if p == Path::Avx2 {
                (a + 1, b)
            } else {
                (a, b + 1)
            });
        });
    }

    /// The calls of each copy while `f` runs (on this thread: serial workers).
    fn calls(f: impl FnOnce()) -> (u64, u64) {
        RAN.with(|r| r.set((0, 0)));
        f();
        RAN.with(|r| r.get())
    }

    /// The digest of the benchmark bed of `nx` × `ny` lattice cells after `steps` steps with the
    /// given instructions, with or without rolling resistance, on `threads` (1: the one-thread path
    /// of the pair stage; more: its chunked two-pass path, the jobs run one after the other here).
    fn bed_digest_of(
        (nx, ny): (usize, usize),
        instructions: Instructions,
        rolling: bool,
        steps: u64,
        threads: usize,
    ) -> u64 {
        let mut w = bench_bed::hex_bed(nx, ny, 7).expect("bed");
        if rolling {
            let mut p = *w.parameters();
            p.contact.rolling_friction = 0.3;
            p.contact.rolling_damping_ratio = 0.3;
            w = super::DemWorld::new(w.grains.clone(), w.walls.clone(), p).expect("bed");
        }
        if threads > 1 {
            w.set_workers(std::sync::Arc::new(SerialAsMany(threads)));
        }
        w.set_instructions(instructions);
        w.steps(steps, FluidInput::Still).expect("steps");
        w.digest()
    }

    fn bed_digest(instructions: Instructions, rolling: bool, steps: u64) -> u64 {
        bed_digest_of((30, 12), instructions, rolling, steps, 1)
    }

    /// Grains of the bench bed's law in a row far apart (no contacts, no walls); grains `out`
    /// start just inside the domain's left edge moving out of it.
    fn leaving(n: usize, out: &[usize], threads: usize) -> Result<(), super::DemError> {
        use crate::math::vector;
        let base = bench_bed::hex_bed(2, 2, 1).expect("bed");
        let mut g = super::grain_set::GrainSet::new();
        for k in 0..n {
            g.push(vector(2.0 + 2.0 * k as crate::math::Real, 10.0), 1.0, 1.5);
        }
        for (h, &k) in out.iter().enumerate() {
            g.position[k] = vector(-0.95, 10.0 + 2.0 * h as crate::math::Real);
            g.velocity[k] = vector(-10.0, 0.0);
        }
        let mut p = *base.parameters();
        p.domain = Some((
            vector(-1.0, -100.0),
            vector(4.0 * n as crate::math::Real, 100.0),
        ));
        let mut w = super::DemWorld::new(g, super::wall::WallSet::default(), p).expect("world");
        if threads > 1 {
            w.set_workers(std::sync::Arc::new(SerialAsMany(threads)));
        }
        w.steps(1000, FluidInput::Still)
    }

    /// Workers that report `n` threads but run the jobs one after the other here: the chunked
    /// path of the stages, without threads in the physics core.
    #[derive(Debug)]
    struct SerialAsMany(usize);

    impl crate::work::Workers for SerialAsMany {
        fn count(&self) -> usize {
            self.0
        }
        fn run<'a>(&self, jobs: Vec<crate::work::Job<'a>>) {
            jobs.into_iter().for_each(|j| j());
        }
    }

    #[test]
    fn a_grain_leaving_the_domain_stops_the_run_naming_the_first_in_index_order() {
        // One chunk on one thread, and several chunks as for two threads (the escape is in the
        // last chunk).
        for (n, threads) in [(5, 1), (3 * super::GRAIN_CHUNK, 2)] {
            let (a, b) = (n - 2, n - 1);
            match leaving(n, &[b, a], threads) {
                Err(super::DemError::Escaped { id, x, step, .. }) => {
                    assert_eq!(id as usize, a, "{n} grains");
                    assert!(x < -1.0, "{x}");
                    // 0.05 at 10 per unit time with Δt = 1e-4: out in the 50th step (index 49
                    // or 50, as the position's round-off falls).
                    assert!((49..=50).contains(&step), "{n} grains: step {step}");
                }
                other => panic!("{n} grains: {other:?}"),
            }
        }
        assert!(leaving(5, &[], 1).is_ok(), "no grain leaves");
    }

    #[test]
    #[cfg(any(debug_assertions, feature = "checked"))]
    #[should_panic(expected = "outside the kinematics")]
    fn an_unchecked_read_out_of_range_is_caught_in_checked_builds() {
        // The suite builds with the `checked` feature: the bound that the SAFETY argument of the
        // pair loop's unchecked reads rests on is asserted before the read.
        use crate::math::Vector;
        let (p, v) = (vec![Vector::zeros(); 2], vec![Vector::zeros(); 2]);
        let (o, r) = (vec![0.0; 2], vec![0.0; 2]);
        let k = super::pairs::Kinematics {
            pos: &p,
            vel: &v,
            omg: &o,
            rad: &r,
        };
        // SAFETY: none on purpose: index 2 is out of range, and the checked build panics first.
        let _ = unsafe { k.at_unchecked(2) };
    }

    #[test]
    fn the_chunked_pair_stage_gives_the_one_thread_bits_on_either_instruction_set() {
        // More than two chunks of grains, so that the two-pass path (each pair's force stored, the
        // reactions summed by the partner's job) runs, against the one-thread path.
        let size = (70, 40);
        let one = bed_digest_of(size, Instructions::Baseline, true, 150, 1);
        let w = bench_bed::hex_bed(size.0, size.1, 7).expect("bed");
        assert!(
            w.grains.len() > 2 * super::GRAIN_CHUNK,
            "{} grains",
            w.grains.len()
        );
        for instructions in [Instructions::Baseline, Instructions::Widest] {
            assert_eq!(
                bed_digest_of(size, instructions, true, 150, 2),
                one,
                "{instructions:?}"
            );
        }
    }

    #[test]
    fn the_widest_instructions_run_the_avx2_copy_exactly_where_the_processor_has_avx2() {
        #[cfg(target_arch = "x86_64")]
        let has = std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let has = false;
        let (avx2, base) = calls(|| {
            bed_digest(Instructions::Widest, false, 5);
        });
        assert!(avx2 + base > 0, "the pair loop never ran");
        assert_eq!(
            (avx2 > 0, base > 0),
            (has, !has),
            "widest: {avx2} AVX2, {base} baseline"
        );
        let (avx2, base) = calls(|| {
            bed_digest(Instructions::Baseline, false, 5);
        });
        assert_eq!(
            (avx2, base > 0),
            (0, true),
            "baseline: {avx2} AVX2, {base} baseline"
        );
    }

    #[test]
    fn pair_stage_gives_the_same_bits_with_the_widest_and_the_baseline_instructions() {
        for rolling in [false, true] {
            let wide = bed_digest(Instructions::Widest, rolling, 400);
            let base = bed_digest(Instructions::Baseline, rolling, 400);
            assert_eq!(wide, base, "rolling resistance {rolling}");
            // The bed moved: the digest is not that of the initial state.
            assert_ne!(wide, bed_digest(Instructions::Baseline, rolling, 0));
        }
    }
}
