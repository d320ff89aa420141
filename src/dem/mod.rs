//! Discrete Element Method for the grains (PHYSICS.md §1; paper eqs. 1–3, 7–9).
//!
//! Each step of [`DemWorld::step`] is a sequence of named stages:
//!
//! 1. [`DemWorld::update_neighbors`]: rebuild the Verlet list when a grain has moved > skin/2;
//! 2. [`DemWorld::pair_forces`]: the contact law of [`contact_law`] for every listed pair (each
//!    grain's row of partners j > i), with its rolling resistance (PHYSICS.md §1.1b) when μ_r > 0;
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
//! The pair loop of stage 2 and the update of stage 3 are compiled again with the widest
//! instructions the processor has (AVX-512: more registers, no spills; else AVX2: three-operand
//! forms, fewer register copies), chosen at run time; they perform the same IEEE operations in the
//! same order (Rust contracts no multiply–add on its own, and no FMA is enabled), so the bits do not
//! depend on the processor's instruction set.
//!
//! The tangential spring increment uses the same velocity that moves the grains, so it equals the
//! relative tangential displacement of the step (Cundall & Strack 1979).

pub mod bench_bed;
pub mod broad_phase;
pub mod contact_law;
pub mod generation;
pub mod grain_set;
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
use wall::WallSet;

/// Errors of a DEM run.
#[derive(Debug, thiserror::Error, PartialEq)]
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
#[derive(Debug, Clone, Copy, PartialEq)]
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
#[derive(Debug, Clone)]
pub struct DemWorld {
    /// The grains.
    pub grains: GrainSet,
    /// The walls.
    pub walls: WallSet,
    params: DemParameters,
    neighbors: NeighborList,
    time: Real,
    step: u64,
    contacts: usize,
    wall_drift: Real,
    workers: SharedWorkers,
    /// Whether the last pair stage added the reactions to the partners itself.
    reactions_added: bool,
    /// Scratch of the pair stage on one thread: each grain's sum of the reactions so far and of its
    /// own row. All zero between steps: the end of the pass takes every grain's sums and leaves zero
    /// behind.
    reaction_sum: Vec<ReactionSum>,
    /// Which instructions the pair stage may use.
    instructions: Instructions,
    /// Each grain's factors of the integration that depend on its mass, size and the medium only.
    step_constants: StepConstantArrays,
    /// The grain count and Δt (bits) `step_constants` were computed for.
    step_constants_for: Option<(usize, u64)>,
}

/// Which instructions the pair stage may use; the bits are the same either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Instructions {
    /// The widest the processor has (AVX-512 where present).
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

/// The contact law's constants for one step (grain pairs and walls differ in μ only).
struct Law {
    kn: Real,
    ks: Real,
    mu: Real,
    cn: Real,
    cs: Real,
    rolling: bool,
    dt: Real,
}

impl Law {
    fn new(c: &ContactParameters, mu: Real, dt: Real) -> Self {
        Self {
            kn: c.normal_stiffness,
            ks: c.tangential_stiffness,
            mu,
            cn: c.normal_damping_factor(),
            cs: c.tangential_damping_factor(),
            rolling: c.rolling_friction > 0.0,
            dt,
        }
    }

    /// The law's sub-models for a pair of effective mass m_eff, given `sm` = sqrt(m_eff)
    /// (η = 2ζ sqrt(K) · sqrt(m_eff)).
    #[inline(always)]
    fn law(&self, sm: Real) -> ContactLaw {
        ContactLaw {
            normal: SpringDashpot {
                stiffness: self.kn,
                damping: self.cn * sm,
            },
            tangential: SpringDashpot {
                stiffness: self.ks,
                damping: self.cs * sm,
            },
            friction: self.mu,
        }
    }
}

/// What the law gives for one listed pair.
enum PairContact {
    /// Apart; `opened`: the pair was touching until this step.
    Apart { opened: bool },
    /// Touching, but the no-tension joint is open: no force.
    Open,
    /// The force on i, the tangential force magnitude and the rolling moment on i (when the
    /// rolling law applies).
    Force {
        f: Vector,
        ftan: Real,
        moment: Option<Real>,
    },
}

/// One pair's history, updated in place.
struct PairHistory<'a> {
    shear: &'a mut Real,
    roll: &'a mut Real,
    touching: &'a mut bool,
}

/// One grain's kinematics for the pair stage's law: velocity, spin, radius (its position enters
/// through the pair's [`PairGeometry`]).
#[derive(Debug, Clone, Copy, Default)]
struct PairGrain {
    v: Vector,
    w: Real,
    r: Real,
}

/// A listed pair's geometry: overlap `δ = r_i + r_j − |d|` and unit normal `n = d/|d|` (from i
/// towards j, `d = x_j − x_i`), or apart (`|d|² ≥ (r_i + r_j)²`).
#[derive(Debug, Clone, Copy)]
struct PairGeometry {
    /// Overlap δ (m); −∞ when apart.
    overlap: Real,
    normal: Vector,
}

impl PairGeometry {
    #[inline(always)]
    fn is_apart(&self) -> bool {
        self.overlap == Real::NEG_INFINITY
    }
}

/// A listed pair's geometry up to its square root, the first of the two stages that give its
/// [`PairGeometry`] (the second is the normal's division): its grains `i` and `j`, `d = x_j − x_i`,
/// `|d|` and the overlap (−∞ when apart). The root and the division are taken whether or not the
/// grains touch (no branch to mispredict ahead of them).
#[derive(Debug, Clone, Copy)]
struct RootStage {
    d: Vector,
    dist: Real,
    overlap: Real,
    i: usize,
    j: usize,
}

impl RootStage {
    /// Stands for the pairs after a job's last (never evaluated).
    const NONE: Self = Self {
        d: Vector::new(0.0, 0.0),
        dist: 1.0,
        overlap: Real::NEG_INFINITY,
        i: 0,
        j: 0,
    };

    /// Listed pair `l`'s first stage.
    #[inline(always)]
    fn listed(g: &Kinematics<'_>, owner: &[u32], partner: &[u32], l: usize) -> Self {
        let i = owner[l] as usize;
        let j = partner[l] as usize;
        let d = g.pos[j] - g.pos[i];
        let sum = g.rad[i] + g.rad[j];
        let dist2 = d.norm_squared();
        let dist = dist2.sqrt();
        let overlap = if dist2 >= sum * sum {
            Real::NEG_INFINITY
        } else {
            sum - dist
        };
        Self {
            d,
            dist,
            overlap,
            i,
            j,
        }
    }

    /// The second stage: the normal's division.
    #[inline(always)]
    fn geometry(&self) -> PairGeometry {
        PairGeometry {
            overlap: self.overlap,
            normal: div_by(self.d, self.dist),
        }
    }
}

/// A grain's sums in the one-thread pair stage: the reactions it has received so far (`f`, `t`)
/// and its own row's forces (`row_f`, `row_t`), kept apart so that they are added in the order of
/// the two-pass path, `reactions + row`, once the pass is over.
///
/// The two forces first, so that neither of them straddles a cache line (48-byte elements).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C)]
struct ReactionSum {
    f: Vector,
    row_f: Vector,
    t: Real,
    row_t: Real,
}

/// The grains' kinematics, read by every job.
struct Kinematics<'a> {
    pos: &'a [Vector],
    vel: &'a [Vector],
    omg: &'a [Real],
    rad: &'a [Real],
}

impl Kinematics<'_> {
    /// Grain `j`'s kinematics, without a bounds check.
    ///
    /// # Safety
    /// `j` is below the common length of the four arrays.
    #[inline(always)]
    unsafe fn at_unchecked(&self, j: usize) -> PairGrain {
        // SAFETY: the caller's promise; the four arrays have one length.
        unsafe {
            PairGrain {
                v: *self.vel.get_unchecked(j),
                w: *self.omg.get_unchecked(j),
                r: *self.rad.get_unchecked(j),
            }
        }
    }
}

/// The neighbour list's rows and per-pair constants, read by every job.
struct Rows<'a> {
    partner: &'a [u32],
    owner: &'a [u32],
    sqrt_meff: &'a [Real],
    /// Each pair's rolling constants (empty without rolling resistance).
    rolling: &'a [Option<RollingConstants>],
}

/// What one job of the row pass writes: its grains' row sums and its pairs' state and forces.
struct RowOut<'a> {
    first: usize,
    first_pair: usize,
    /// One thread only: the reactions received by every grain (zero on entry).
    reaction_sum: &'a mut [ReactionSum],
    force: &'a mut [Vector],
    torque: &'a mut [Real],
    shear: &'a mut [Real],
    roll: &'a mut [Real],
    touching: &'a mut [bool],
    pair_force: &'a mut [Vector],
    pair_torque: &'a mut [Real],
    pair_rolling: &'a mut [Real],
}

impl Law {
    /// The row pass over the grains `first..first + rows_here` (pairs from `k0` on), handing each
    /// pair's result and each row's sum to `sink`; returns the number of pairs that carried a force.
    ///
    /// The job's pair arrays are cut to its pair count first, so that the pair loop indexes them
    /// without checks; a pair's grains are checked once, where its positions are read.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn rows_into<const ROLLING: bool, const SCATTER: bool>(
        &self,
        g: &Kinematics<'_>,
        rows: &Rows<'_>,
        first: usize,
        rows_here: usize,
        k0: usize,
        hist: (&mut [Real], &mut [Real], &mut [bool]),
        sink: &mut Sink<'_, SCATTER>,
    ) -> usize {
        let (shear, roll, touching) = hist;
        // The four kinematics arrays cut to one length, so that a partner index is checked once.
        let len = g.pos.len();
        let g = &Kinematics {
            pos: &g.pos[..len],
            vel: &g.vel[..len],
            omg: &g.omg[..len],
            rad: &g.rad[..len],
        };
        // On one thread, the partners' reaction sums cut to the same length, so that the partner's
        // index checked for its kinematics also serves its reaction.
        if SCATTER {
            let sums = std::mem::take(&mut sink.reaction_sum);
            sink.reaction_sum = &mut sums[..len];
        }
        // This job's pair arrays cut to one length, so that a pair's index is checked once.
        let span = shear.len();
        let partner_all = &rows.partner[k0..k0 + span];
        let meff_all = &rows.sqrt_meff[k0..k0 + span];
        let touching = &mut touching[..span];
        let (roll, rolling_all): (&mut [Real], &[Option<RollingConstants>]) = if ROLLING {
            (&mut roll[..span], &rows.rolling[k0..k0 + span])
        } else {
            (&mut [], &[])
        };
        let owner_all = &rows.owner[k0..k0 + span];
        let mut active = 0usize;
        // The job's pairs in one run, `l` in 0..span, each adding its force to its row grain's
        // sum. Before pair l's law come pair l+1's division (`root.geometry()`) and pair l+2's
        // square root (`stage(l + 2)`), so that the two slowest operations of a pair, one waiting
        // on the other, run beside the laws of the pairs before it.
        sink.start_rows(rows_here);
        let stage = |l: usize| {
            if l < span {
                RootStage::listed(g, owner_all, partner_all, l)
            } else {
                RootStage::NONE
            }
        };
        let first_root = stage(0);
        let (mut geo, mut i, mut j) = (first_root.geometry(), first_root.i, first_root.j);
        let mut root = stage(1);
        for l in 0..span {
            let root_after = stage(l + 2);
            let (next, i_next, j_next) = (root.geometry(), root.i, root.j);
            root = root_after;
            let o = i.wrapping_sub(first);
            // SAFETY: `i` and `j` indexed the positions (of the same length as the other
            // kinematics and, on one thread, the reaction sums) in `RootStage::listed`, which
            // panics on an index out of range, or are `RootStage::NONE`'s 0, which is never used
            // for a pair (it stands for the pairs after the last).
            let (gi, gj) = unsafe { (g.at_unchecked(i), g.at_unchecked(j)) };
            let mut unused = 0.0;
            let h = PairHistory {
                shear: &mut shear[l],
                roll: if ROLLING { &mut roll[l] } else { &mut unused },
                touching: &mut touching[l],
            };
            let rolling = if ROLLING { rolling_all[l] } else { None };
            match self.pair::<ROLLING>(gi, gj, geo, meff_all[l], rolling, h) {
                PairContact::Apart { opened: false } => {}
                PairContact::Apart { opened: true } | PairContact::Open => sink.clear::<ROLLING>(l),
                PairContact::Force { f, ftan, moment } => {
                    // SAFETY: as for `gi` and `gj` above.
                    unsafe {
                        sink.add_row(i, o, f, gi.r * ftan, moment);
                        sink.pair::<ROLLING>(l, j, f, gj.r * ftan, moment);
                    }
                    active += 1;
                }
            }
            geo = next;
            i = i_next;
            j = j_next;
        }
        sink.finish_rows(rows_here);
        active
    }

    /// [`Law::rows`] compiled for the widest instruction set this processor has (`wide`; else the
    /// build's baseline): with AVX-512 the pair loop keeps its sums and constants in the 32 vector
    /// registers instead of the stack; with AVX2 its three-operand forms save register copies. The
    /// arithmetic is the same IEEE operations in the same order (Rust never fuses a multiply and an
    /// add on its own, and FMA is not enabled), so the bits do not depend on the path.
    fn rows_here<const ROLLING: bool, const SCATTER: bool>(
        &self,
        g: &Kinematics<'_>,
        rows: &Rows<'_>,
        out: RowOut<'_>,
        wide: bool,
    ) -> usize {
        #[cfg(target_arch = "x86_64")]
        if wide
            && std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            // SAFETY: the processor has the features the function is compiled for (checked above).
            return unsafe { self.rows_avx512::<ROLLING, SCATTER>(g, rows, out) };
        }
        #[cfg(target_arch = "x86_64")]
        if wide && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has the features the function is compiled for (checked above).
            return unsafe { self.rows_avx2::<ROLLING, SCATTER>(g, rows, out) };
        }
        self.rows::<ROLLING, SCATTER>(g, rows, out)
    }

    /// [`Law::rows`] with AVX2 enabled (three-operand VEX forms: fewer register copies).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn rows_avx2<const ROLLING: bool, const SCATTER: bool>(
        &self,
        g: &Kinematics<'_>,
        rows: &Rows<'_>,
        out: RowOut<'_>,
    ) -> usize {
        self.rows::<ROLLING, SCATTER>(g, rows, out)
    }

    /// [`Law::rows`] with AVX-512 (F and VL) enabled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl")]
    fn rows_avx512<const ROLLING: bool, const SCATTER: bool>(
        &self,
        g: &Kinematics<'_>,
        rows: &Rows<'_>,
        out: RowOut<'_>,
    ) -> usize {
        self.rows::<ROLLING, SCATTER>(g, rows, out)
    }

    /// The row pass for the grains of `out`; returns the number of pairs that carried a force.
    /// `SCATTER`: all grains on one thread, each pair's reaction added to its partner's reaction
    /// sum at once (`−f` in pair order) and the row's own sum kept beside it, the two added at the
    /// end, reactions first: the terms and order of the two passes);
    /// otherwise one job of the two-pass path, each pair's force stored for the reaction jobs.
    #[inline(always)]
    fn rows<const ROLLING: bool, const SCATTER: bool>(
        &self,
        g: &Kinematics<'_>,
        rows: &Rows<'_>,
        out: RowOut<'_>,
    ) -> usize {
        let n = out.force.len();
        let mut sink = Sink::<SCATTER> {
            reaction_sum: out.reaction_sum,
            force: out.force,
            torque: out.torque,
            stored: Stored {
                force: out.pair_force,
                torque: out.pair_torque,
                rolling: out.pair_rolling,
            },
        };
        let hist = (out.shear, out.roll, out.touching);
        self.rows_into::<ROLLING, SCATTER>(g, rows, out.first, n, out.first_pair, hist, &mut sink)
    }

    /// The law for the listed pair of row grain `gi` and partner `gj` (`sm` = sqrt(m_eff), `rolling`
    /// = its rolling constants, `None` when a rotation is locked), updating the pair's history.
    #[inline(always)]
    fn pair<const ROLLING: bool>(
        &self,
        gi: PairGrain,
        gj: PairGrain,
        geo: PairGeometry,
        sm: Real,
        rolling: Option<RollingConstants>,
        h: PairHistory<'_>,
    ) -> PairContact {
        let rj = gj.r;
        if geo.is_apart() {
            // Apart: the history is reset once, when the pair opens.
            let opened = *h.touching;
            if opened {
                *h.shear = 0.0;
                *h.touching = false;
                if ROLLING {
                    *h.roll = 0.0;
                }
            }
            return PairContact::Apart { opened };
        }
        let nrm = geo.normal;
        let tan = perp(nrm);
        let v = (gi.v - gj.v) + (gi.w * gi.r + gj.w * rj) * tan;
        let kin = ContactKinematics {
            overlap: geo.overlap,
            normal_speed: v.dot(&nrm),
            tangential_speed: v.dot(&tan),
        };
        let first = !*h.touching;
        *h.touching = true;
        match self.law(sm).evaluate(kin, h.shear, self.dt, first) {
            Some((fnrm, ftan)) => {
                let f = -fnrm * nrm - ftan * tan;
                let moment = match rolling {
                    Some(k) if ROLLING => Some(contact_law::rolling_moment(
                        k.at(gi.w - gj.w),
                        h.roll,
                        fnrm,
                        self.dt,
                    )),
                    _ => None,
                };
                PairContact::Force { f, ftan, moment }
            }
            None => {
                if ROLLING {
                    *h.roll = 0.0;
                }
                PairContact::Open
            }
        }
    }
}

/// Each pair's stored force and moments, for the reactions pass.
struct Stored<'a> {
    force: &'a mut [Vector],
    torque: &'a mut [Real],
    rolling: &'a mut [Real],
}

impl Stored<'_> {
    #[inline(always)]
    fn clear<const ROLLING: bool>(&mut self, l: usize) {
        self.force[l] = Vector::zeros();
        self.torque[l] = 0.0;
        if ROLLING {
            self.rolling[l] = 0.0;
        }
    }
}

/// Where the row pass puts each pair's result and each row's sum: with `SCATTER`, each reaction is
/// added to the partner's reaction sum at once and each force to its row grain's row sum, the two
/// added once the pass is over (the one-thread path; a pair that stops carrying force clears its
/// stored force, if there are stored forces, so that the two-pass path finds it zero); otherwise
/// each pair's force is stored beside it and the row sum goes to the job's grain.
struct Sink<'a, const SCATTER: bool> {
    reaction_sum: &'a mut [ReactionSum],
    force: &'a mut [Vector],
    torque: &'a mut [Real],
    stored: Stored<'a>,
}

impl<const SCATTER: bool> Sink<'_, SCATTER> {
    /// Pair `l` carries no force (it opened, or its joint is open).
    #[inline(always)]
    fn clear<const ROLLING: bool>(&mut self, l: usize) {
        // Empty on one thread until the reaction jobs have been used.
        if !(SCATTER && self.stored.force.is_empty()) {
            self.stored.clear::<ROLLING>(l);
        }
    }

    /// Pair `l` with partner `j` carries the force `f` on its first grain, the tangential moment
    /// `tj` on the partner and the rolling moment `moment` on its first grain.
    ///
    /// # Safety
    /// With `SCATTER`, `j` is below the length of the reaction sums.
    #[inline(always)]
    unsafe fn pair<const ROLLING: bool>(
        &mut self,
        l: usize,
        j: usize,
        f: Vector,
        tj: Real,
        moment: Option<Real>,
    ) {
        if SCATTER {
            // SAFETY: the caller's promise.
            let s = unsafe { self.reaction_sum.get_unchecked_mut(j) };
            s.f -= f;
            s.t -= tj;
            if let Some(m) = moment {
                s.t -= m;
            }
        } else {
            self.stored.force[l] = f;
            self.stored.torque[l] = tj;
            if ROLLING {
                self.stored.rolling[l] = moment.unwrap_or(0.0);
            }
        }
    }

    /// Without `SCATTER`, the job's `n` row slots set to zero (with it, the row sums are kept
    /// beside the reactions, and left zero by the last step).
    #[inline(always)]
    fn start_rows(&mut self, n: usize) {
        if !SCATTER {
            self.force[..n].fill(Vector::zeros());
            self.torque[..n].fill(0.0);
        }
    }

    /// Pair of row grain `i` (the job's `o`-th) adds `f` to the row's force and `−ri_ftan`, then
    /// the rolling `moment`, to its torque.
    ///
    /// # Safety
    /// With `SCATTER`, `i` is below the length of the reaction sums.
    #[inline(always)]
    unsafe fn add_row(
        &mut self,
        i: usize,
        o: usize,
        f: Vector,
        ri_ftan: Real,
        moment: Option<Real>,
    ) {
        let (sf, st) = if SCATTER {
            // SAFETY: the caller's promise.
            let s = unsafe { self.reaction_sum.get_unchecked_mut(i) };
            (&mut s.row_f, &mut s.row_t)
        } else {
            (&mut self.force[o], &mut self.torque[o])
        };
        *sf += f;
        *st -= ri_ftan;
        if let Some(m) = moment {
            *st += m;
        }
    }

    /// With `SCATTER`, each of the `n` rows' reactions added to its row sum (both cleared for the
    /// next step).
    #[inline(always)]
    fn finish_rows(&mut self, n: usize) {
        if SCATTER {
            for ((s, f), t) in self.reaction_sum[..n]
                .iter_mut()
                .zip(self.force[..n].iter_mut())
                .zip(self.torque[..n].iter_mut())
            {
                let s = std::mem::take(s);
                *f = s.f + s.row_f;
                *t = s.t + s.row_t;
            }
        }
    }
}

/// What one job of the grain stage writes: its grains' forces and motion.
struct GrainChunk<'a> {
    first: usize,
    force: &'a mut [Vector],
    torque: &'a mut [Real],
    position: &'a mut [Vector],
    velocity: &'a mut [Vector],
    omega: &'a mut [Real],
    fluid_impulse: &'a mut [Vector],
    contact_impulse_z: &'a mut [Real],
}

/// The wall candidates of one chunk's grains with their history.
struct WallCandidates<'a> {
    grain: &'a [u32],
    wall: &'a [u32],
    shear: &'a mut [Real],
    roll: &'a mut [Real],
    touching: &'a mut [bool],
}

/// The pairs' stored forces and the index of the pairs by partner.
struct Reactions<'a> {
    col_start: &'a [u32],
    col_pair: &'a [u32],
    pair_force: &'a [Vector],
    pair_torque: &'a [Real],
    pair_rolling: &'a [Real],
    rolling: bool,
}

impl Reactions<'_> {
    /// Adds to each grain of `chunk` (which holds its row sums) the reactions of the pairs in which
    /// it is the partner, summed in pair order before the row sum.
    fn add(&self, chunk: &mut GrainChunk<'_>) {
        for (o, (f, t)) in chunk
            .force
            .iter_mut()
            .zip(chunk.torque.iter_mut())
            .enumerate()
        {
            let j = chunk.first + o;
            let (a, b) = (self.col_start[j] as usize, self.col_start[j + 1] as usize);
            let (mut fj, mut tj) = (Vector::zeros(), 0.0);
            for &k in &self.col_pair[a..b] {
                let k = k as usize;
                fj -= self.pair_force[k];
                tj -= self.pair_torque[k];
                if self.rolling {
                    tj -= self.pair_rolling[k];
                }
            }
            *f += fj;
            *t += tj;
        }
    }
}

impl Law {
    /// The wall contacts of one chunk's grains, added to their force and torque; returns the number
    /// that carried a force.
    fn candidates(
        &self,
        g: &GrainConstants<'_>,
        walls: &WallSet,
        chunk: &mut GrainChunk<'_>,
        cand: WallCandidates<'_>,
    ) -> usize {
        let WallCandidates {
            grain,
            wall: wall_index,
            shear,
            roll,
            touching,
        } = cand;
        // Every array cut to its loop's length (the candidates' m, the chunk's n grains), so that
        // each index is checked once.
        let m = grain.len();
        let (wall_index, shear, roll, touching) = (
            &wall_index[..m],
            &mut shear[..m],
            &mut roll[..m],
            &mut touching[..m],
        );
        let n = chunk.position.len();
        let span = chunk.first..chunk.first + n;
        let (radius, step) = (&g.radius[span.clone()], &g.wall[span]);
        let (position, velocity, omega) = (
            &chunk.position[..n],
            &chunk.velocity[..n],
            &chunk.omega[..n],
        );
        let (force, torque) = (&mut chunk.force[..n], &mut chunk.torque[..n]);
        let mut active = 0;
        for l in 0..m {
            let o = grain[l] as usize - chunk.first;
            let Some(wall) = walls.get(wall_index[l] as usize) else {
                shear[l] = 0.0;
                roll[l] = 0.0;
                touching[l] = false;
                continue;
            };
            let (dist, nrm) = wall.distance_and_normal(position[o]);
            let ri = radius[o];
            if dist >= ri {
                shear[l] = 0.0;
                roll[l] = 0.0;
                touching[l] = false;
                continue;
            }
            let tan = perp(nrm);
            let v = velocity[o] - wall.velocity + omega[o] * ri * tan;
            let kin = ContactKinematics {
                overlap: ri - dist,
                normal_speed: v.dot(&nrm),
                tangential_speed: v.dot(&tan),
            };
            let sm = step[o].sqrt_mass;
            if let Some((fnrm, ftan)) =
                self.law(sm)
                    .evaluate(kin, &mut shear[l], self.dt, !touching[l])
            {
                force[o] += -fnrm * nrm - ftan * tan;
                torque[o] -= ri * ftan;
                if let (true, Some(k)) = (self.rolling, step[o].wall_rolling) {
                    let r = k.at(omega[o]);
                    torque[o] += contact_law::rolling_moment(r, &mut roll[l], fnrm, self.dt);
                }
                active += 1;
            } else {
                roll[l] = 0.0;
            }
            touching[l] = true;
        }
        active
    }
}

/// One step's integration constants.
struct Integrator<'a> {
    dt: Real,
    gz: Real,
    medium: &'a Medium,
    fluid: FluidInput<'a>,
    step: u64,
    time: Real,
    /// Whether the update may use the widest instructions (the bits are the same either way).
    wide: bool,
}

/// Grain properties the grain stage reads.
struct GrainConstants<'a> {
    id: &'a [u32],
    radius: &'a [Real],
    inertia: &'a [Real],
    volume: &'a [Real],
    external_torque: &'a [Real],
    step: &'a [StepConstants],
    wet: &'a [WetConstants],
    wall: &'a [WallConstants],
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
struct StepConstantArrays {
    step: Vec<StepConstants>,
    wet: Vec<WetConstants>,
    wall: Vec<WallConstants>,
}

/// The factors every grain's update reads.
#[derive(Debug, Clone, Copy)]
struct StepConstants {
    /// Weight `m g_z` (N).
    weight: Real,
    /// `Δt/m` above the water.
    dt_over_mass: Real,
}

/// The factors a submerged grain's update reads.
#[derive(Debug, Clone, Copy)]
struct WetConstants {
    /// `Δt/(m + m')` in the water.
    wet_dt_over_mass: Real,
    /// `m'/(m + m')` in the water (the added-mass share of the force).
    added_share: Real,
    /// The drag's constant factors.
    drag: DragConstants,
}

/// The factors a grain's wall contacts read.
#[derive(Debug, Clone, Copy)]
struct WallConstants {
    /// `sqrt(m)`, the wall contacts' sqrt(m_eff) (a wall's mass is infinite).
    sqrt_mass: Real,
    /// The rolling constants of its wall contacts (R_r = r, I_r = I + m r²: a wall neither moves nor
    /// turns); `None` when its rotation is locked.
    wall_rolling: Option<RollingConstants>,
}

impl StepConstantArrays {
    /// The factors of every grain of `g`.
    fn new(medium: &Medium, c: &ContactParameters, dt: Real, gz: Real, g: &GrainSet) -> Self {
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
    fn grain(
        medium: &Medium,
        c: &ContactParameters,
        dt: Real,
        gz: Real,
        g: &GrainSet,
        i: usize,
    ) -> (StepConstants, WetConstants, WallConstants) {
        let mass = g.mass[i];
        let ri = g.radius[i];
        let wall_rolling = g.inertia[i].is_finite().then(|| {
            let ir = g.inertia[i] + mass * ri * ri;
            RollingConstants::new(c, ri, ir)
        });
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
                sqrt_mass: mass.sqrt(),
                wall_rolling,
            },
        )
    }
}

impl Integrator<'_> {
    /// Symplectic Euler for the grains of `out`, stopping at the first that fails a check;
    /// compiled for AVX2 where the processor has it (the same operations, so the same bits).
    fn grains(&self, g: &GrainConstants<'_>, out: GrainChunk<'_>) -> Result<(), DemError> {
        #[cfg(target_arch = "x86_64")]
        if self.wide && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has the features the function is compiled for (checked above).
            return unsafe { self.grains_avx2(g, out) };
        }
        self.update(g, out)
    }

    /// [`Integrator::update`] with AVX2 enabled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn grains_avx2(&self, g: &GrainConstants<'_>, out: GrainChunk<'_>) -> Result<(), DemError> {
        self.update(g, out)
    }

    /// Symplectic Euler for the grains of `out`, stopping at the first that fails a check.
    #[inline(always)]
    fn update(&self, g: &GrainConstants<'_>, out: GrainChunk<'_>) -> Result<(), DemError> {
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

#[cfg(test)]
mod tests {
    use super::{bench_bed, Instructions};
    use crate::coupling::FluidInput;

    /// The digest of the benchmark bed after `steps` steps with the given instructions, with or
    /// without rolling resistance.
    fn bed_digest(instructions: Instructions, rolling: bool, steps: u64) -> u64 {
        let mut w = bench_bed::hex_bed(30, 12, 7).expect("bed");
        if rolling {
            let mut p = *w.parameters();
            p.contact.rolling_friction = 0.3;
            p.contact.rolling_damping_ratio = 0.3;
            w = super::DemWorld::new(w.grains.clone(), w.walls.clone(), p).expect("bed");
        }
        w.set_instructions(instructions);
        w.steps(steps, FluidInput::Still).expect("steps");
        w.digest()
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
