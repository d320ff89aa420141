//! The 3D DEM: spheres (docs/model.md §6), under the same contact law, fluid force and integrator as
//! the 2D model.
//!
//! Each grain is a sphere with position x, velocity v and angular velocity ω as 3-vectors, mass
//! m = ρs π d³/6, moment of inertia I = m d²/10, volume V = π d³/6 and projected area A = π d²/4.
//! For grains i, j with unit normal n = (x_j − x_i)/|x_j − x_i| and overlap δ = r_i + r_j − |x_j − x_i|:
//!
//! * the contact point in the middle of the overlap, at l_i = r_i − δ/2 from centre i and
//!   l_j = r_j − δ/2 from j (as LAMMPS's `pair granular`; for a wall, of infinite radius, also
//!   l_i = r_i − δ/2). Since l_i + l_j = |x_j − x_i|, a pair's forces and moments have no net moment:
//!   a free collision conserves angular momentum to round-off. The 2D model's levers are r_i and r_j
//!   (the paper's); the two differ by δ/2, a few parts in 10⁴ of a radius at the default stiffness;
//! * relative velocity of i against j at the contact point, v = (v_i − v_j) + (l_i ω_i + l_j ω_j) × n;
//!   v_n = v·n (positive when approaching), slip v_t = v − v_n n;
//! * the tangential spring e_s and the rolling spring M_k are vectors kept per contact. Before each
//!   step's increment they are projected onto the current contact plane and rescaled to the magnitude
//!   they had (the history rotation of LAMMPS's `granular` pair styles, Luding 2008, Granular Matter 10,
//!   235: the spring turns with the contact instead of losing its tilted part);
//! * then the law of docs/model.md §1.1 and §1.1b in [`contact_law`](super::contact_law), written once
//!   for both dimensions ([`Tangent`]): e_n = K_n δ, d_n = η_n v_n, e_s ← e_s + K_s v_t Δt,
//!   d_s = η_s v_t, the slider |e_s| ≤ μ e_n, the no-tension joint, and the rolling spring
//!   M_k ← M_k − k_r ω_r Δt with ω_r the part of ω_i − ω_j in the contact plane, |M_k| ≤ μ_r R_r (e_n + d_n);
//! * force on i F_i = −(e_n + d_n) n − (e_s + d_s), on j −F_i; moments −l_i n × (e_s + d_s) on i and
//!   −l_j n × (e_s + d_s) on j, plus M = M_k + M_d on i and −M on j.
//!
//! Walls ([`Wall3`]) are immovable partners of infinite radius. The fluid force is §1.2's with the
//! sphere's A and V ([`DragConstants::force3`]), so a single grain settles at the same terminal speed as
//! in 2D. Symplectic Euler as in 2D: (m + m') v ← (m + m') v + Δt F, (I + I') ω ← (I + I') ω + Δt M,
//! x ← x + Δt v; a step that moves a grain farther than its radius is an error, and a Δt above the
//! stability limit of the stiffest contact ([`ContactParameters::stability_limit`], whose modes are
//! those of spheres with I = m d²/10) is refused.
//!
//! Deterministic for any number of threads: the stages run in jobs of a fixed number of spheres, each
//! pair's force is stored in its slot of the list, and each sphere sums its pairs' in an order the list
//! alone fixes (the pairs where it is the partner by row, then its own row); the rows are sorted.

pub mod bench_bed;
pub mod neighbours;
mod pair_loop;
pub mod walls;

use super::contact_law::{self, ContactKinematics, ContactParameters, RollingConstants, Tangent};
use super::pairs::Law;
use super::DemError;
use crate::coupling::drag::{DragConstants, Medium};
use crate::coupling::three::FluidSamples3;
use crate::math::{sphere_area, sphere_volume, Real, Vector3};
use crate::work::{self, SharedWorkers};
pub use neighbours::PeriodicY;
use neighbours::{separation, PairList};
use pair_loop::{Kinematics, Turn};
pub use walls::{Wall3, WallShape3};

/// The contact history of one pair or one sphere–wall contact.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct History {
    /// Tangential spring e_s (N), in the contact plane.
    pub shear: Vector3,
    /// Rolling spring M_k (N m), in the contact plane.
    pub roll: Vector3,
    /// Whether the pair was in contact at the last step.
    pub touching: bool,
}

/// `h` projected onto the plane normal to `n`, at the magnitude it had (zero stays zero).
///
/// The projection p = h − (h·n) n has |p|² = |h|² (1 − x) with x = (h·n)²/|h|², so the factor that
/// restores the magnitude is (1 − x)^(−1/2). A contact turns little in a step (x is the square of
/// the angle turned since the spring was last in the plane), and for x < 10⁻⁴ the series
/// 1 + x/2 + 3x²/8 + 5x³/16 gives that factor to within 35x⁴/128 < 3·10⁻¹⁷, below the rounding of
/// a double, without the square root; larger turns take the square root.
#[inline(always)]
pub fn onto_contact_plane(h: Vector3, n: Vector3) -> Vector3 {
    Turn::of(h, n).apply(h, n)
}

/// The spheres of a 3D simulation, one array per field.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct SphereSet {
    /// Stable identifier of each sphere.
    pub id: Vec<u32>,
    /// Centre position (m).
    pub position: Vec<Vector3>,
    /// Centre velocity (m/s).
    pub velocity: Vec<Vector3>,
    /// Angular velocity (rad/s).
    pub omega: Vec<Vector3>,
    /// Radius (m).
    pub radius: Vec<Real>,
    /// Mass m = ρs V (kg).
    pub mass: Vec<Real>,
    /// Moment of inertia I = m d²/10 (kg m²).
    pub inertia: Vec<Real>,
    /// Volume V = π d³/6 (m³).
    pub volume: Vec<Real>,
    /// Projected area A = π d²/4 (m²).
    pub area: Vec<Real>,
    /// Contact force of the last step (N).
    pub force: Vec<Vector3>,
    /// Contact moment of the last step (N m).
    pub torque: Vec<Vector3>,
}

impl SphereSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a sphere of diameter `d` and density `rho_s` at rest at `x`; returns its id.
    pub fn push(&mut self, x: Vector3, d: Real, rho_s: Real) -> u32 {
        let id = self.id.len() as u32;
        let volume = sphere_volume(d);
        let mass = rho_s * volume;
        self.id.push(id);
        self.position.push(x);
        self.velocity.push(Vector3::zeros());
        self.omega.push(Vector3::zeros());
        self.radius.push(0.5 * d);
        self.mass.push(mass);
        self.inertia.push(mass * d * d / 10.0);
        self.volume.push(volume);
        self.area.push(sphere_area(d));
        self.force.push(Vector3::zeros());
        self.torque.push(Vector3::zeros());
        id
    }

    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Material density ρs of sphere `i`, m/V (kg/m³).
    pub fn density(&self, i: usize) -> Real {
        self.mass[i] / self.volume[i]
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// The lightest sphere's mass (infinite for an empty set).
    pub fn min_mass(&self) -> Real {
        self.mass.iter().copied().fold(Real::INFINITY, Real::min)
    }

    /// Total momentum Σ m v (kg m/s).
    pub fn momentum(&self) -> Vector3 {
        (0..self.len())
            .map(|i| self.mass[i] * self.velocity[i])
            .sum()
    }

    /// Total angular momentum about the origin, Σ (x × m v + I ω) (kg m²/s).
    pub fn angular_momentum(&self) -> Vector3 {
        (0..self.len())
            .map(|i| {
                self.position[i].cross(&(self.mass[i] * self.velocity[i]))
                    + self.inertia[i] * self.omega[i]
            })
            .sum()
    }

    /// Largest centre speed (m/s), as [`crate::dem::grain_set::GrainSet::max_speed`] in 2D.
    pub fn max_speed(&self) -> Real {
        self.velocity.iter().map(|v| v.norm()).fold(0.0, Real::max)
    }

    /// Total kinetic energy, translational and rotational (J).
    pub fn kinetic_energy(&self) -> Real {
        (0..self.len())
            .map(|i| {
                0.5 * self.mass[i] * self.velocity[i].norm_squared()
                    + 0.5 * self.inertia[i] * self.omega[i].norm_squared()
            })
            .sum()
    }
}

/// Everything a 3D DEM step needs besides the spheres and walls.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SphereParameters {
    /// Contact law (the same parameters as in 2D).
    pub contact: ContactParameters,
    /// Gravitational acceleration g (m/s², along −z).
    pub gravity: Real,
    /// Time step Δt (s).
    pub dt: Real,
    /// Neighbour-list skin (m).
    pub skin: Real,
    /// Fluid around the spheres (still water or none).
    pub medium: Medium,
    /// Periodic y, or `None` for side walls (which are then ordinary [`Wall3`]s).
    pub periodic_y: Option<PeriodicY>,
}

/// A wall contact's bookkeeping: which sphere and wall, and their history.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
struct WallContact {
    grain: u32,
    wall: u32,
    history: History,
}

/// The 3D DEM façade: spheres, walls, contact histories, time.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SphereWorld {
    /// The spheres.
    pub grains: SphereSet,
    /// The walls.
    pub walls: Vec<Wall3>,
    params: SphereParameters,
    pairs: PairList,
    /// Wall contacts in (grain, wall) order.
    wall_contacts: Vec<WallContact>,
    /// The walls within r + skin of each sphere when the lists were last built, ascending, sphere
    /// i's at `wall_candidates[wall_start[i]..wall_start[i + 1]]`: only these can touch it before
    /// the next build (it moves less than skin/2 before then, and walls rest).
    wall_candidates: Vec<u32>,
    /// Starts into `wall_candidates`, one more than the spheres; empty until the first build.
    wall_start: Vec<usize>,
    /// The walls the candidates were found among (a changed wall set rebuilds them).
    walls_at_build: Vec<Wall3>,
    time: Real,
    step: u64,
    contacts: usize,
    #[serde(skip, default = "work::serial")]
    workers: SharedWorkers,
    /// Each listed pair's constants of the law (they depend on the two spheres only), computed when
    /// the list is built.
    pair_constants: Vec<Constants>,
    /// Each sphere's constants against a wall, computed for the spheres the world was built with.
    wall_constants: Vec<Constants>,
    /// The fluid at the spheres (velocity and mixture density), or still water of density ρw.
    fluid: Option<FluidSamples3>,
    /// Each sphere's fluid impulse since the last [`SphereWorld::take_fluid_impulse`]: Σ Δt (drag −
    /// m' a), the momentum the fluid gave it through drag and added mass (§1.2), for the reaction.
    fluid_impulse: Vec<Vector3>,
    /// Each sphere's Σ Δt F_contact,z since the last [`SphereWorld::take_contact_impulse_z`] (walls
    /// included): what its contacts carried of its weight (the density coupling's weight rule).
    contact_impulse_z: Vec<Real>,
}

/// The factors of a contact's law that depend on its spheres only: sqrt(m_eff) and the rolling
/// constants (`None` without rolling resistance or when a rotation is locked).
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
struct Constants {
    sqrt_meff: Real,
    rolling: Option<RollingConstants>,
}

impl SphereWorld {
    /// A world at t = 0. Refuses a time step above the stability limit of the lightest pair, and a
    /// period in y too short for one image of each pair.
    pub fn new(
        grains: SphereSet,
        walls: Vec<Wall3>,
        params: SphereParameters,
    ) -> Result<Self, DemError> {
        if !grains.is_empty() {
            let limit = params.contact.stability_limit(0.5 * grains.min_mass());
            if params.dt > limit {
                return Err(DemError::TimeStepTooLarge {
                    dt: params.dt,
                    limit,
                });
            }
        }
        if let Some(p) = params.periodic_y {
            let r_max = grains.radius.iter().copied().fold(0.0, Real::max);
            let reach = 4.0 * r_max + 2.0 * params.skin;
            if p.length.partial_cmp(&reach) != Some(std::cmp::Ordering::Greater) {
                return Err(DemError::PeriodTooShort {
                    length: p.length,
                    needed: reach,
                });
            }
        }
        Ok(Self {
            grains,
            walls,
            params,
            pairs: PairList::default(),
            wall_contacts: Vec::new(),
            wall_candidates: Vec::new(),
            wall_start: Vec::new(),
            walls_at_build: Vec::new(),
            time: 0.0,
            step: 0,
            contacts: 0,
            workers: work::serial(),
            pair_constants: Vec::new(),
            wall_constants: Vec::new(),
            fluid: None,
            fluid_impulse: Vec::new(),
            contact_impulse_z: Vec::new(),
        })
    }

    /// The fluid at the spheres from now on (one sample per sphere, in index order), as in 2D:
    /// drag on the velocity relative to it, buoyancy from its mixture density when the water's
    /// `mixture_buoyancy` is set. `None`: still water of density ρw.
    pub fn set_fluid(&mut self, samples: Option<FluidSamples3>) -> Result<(), DemError> {
        if let Some(s) = &samples {
            if s.len() != self.grains.len() || s.density.len() != self.grains.len() {
                return Err(DemError::SampleCount {
                    expected: self.grains.len(),
                    got: s.len().min(s.density.len()),
                });
            }
        }
        self.fluid = samples;
        Ok(())
    }

    /// Each sphere's vertical contact impulse Σ Δt F_contact,z (N s) since the last call (zero at
    /// the start), and resets it.
    pub fn take_contact_impulse_z(&mut self) -> Vec<Real> {
        let n = self.grains.len();
        let mut out = std::mem::take(&mut self.contact_impulse_z);
        out.resize(n, 0.0);
        out
    }

    /// Each sphere's fluid impulse (N s) since the last call (zero at the start), and resets it.
    pub fn take_fluid_impulse(&mut self) -> Vec<Vector3> {
        let n = self.grains.len();
        let mut out = std::mem::take(&mut self.fluid_impulse);
        out.resize(n, Vector3::zeros());
        out
    }

    /// Sets who runs the stages' jobs (the bits do not depend on it).
    pub fn set_workers(&mut self, workers: SharedWorkers) {
        self.workers = workers;
    }

    /// Simulated time (s).
    pub fn time(&self) -> Real {
        self.time
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// The parameters.
    pub fn params(&self) -> &SphereParameters {
        &self.params
    }

    /// Contacts carrying force at the last step (pairs and walls).
    pub fn contacts(&self) -> usize {
        self.contacts
    }

    /// Neighbour-list builds so far.
    pub fn list_builds(&self) -> u64 {
        self.pairs.builds
    }

    /// The history of the listed pair of spheres `i` < `j`, if listed.
    pub fn pair_history(&self, i: usize, j: usize) -> Option<History> {
        let row = *self.pairs.start.get(i)?..*self.pairs.start.get(i + 1)?;
        let k = self.pairs.partner[row.clone()]
            .binary_search(&(j as u32))
            .ok()?;
        Some(self.pairs.history[row.start + k])
    }

    /// FNV-1a digest of the state's bits: step, time, every sphere's position, velocity and spin,
    /// and every contact history.
    pub fn digest(&self) -> u64 {
        let mut h = crate::digest::Fnv64::new();
        h.u64(self.step);
        h.f64(self.time);
        let g = &self.grains;
        for i in 0..g.len() {
            h.u64(g.id[i] as u64);
            for v in [g.position[i], g.velocity[i], g.omega[i]] {
                v.iter().for_each(|&x| h.f64(x));
            }
        }
        let histories = self.pairs.history.iter();
        for hist in histories.chain(self.wall_contacts.iter().map(|c| &c.history)) {
            hist.shear
                .iter()
                .chain(hist.roll.iter())
                .for_each(|&x| h.f64(x));
            h.u64(hist.touching as u64);
        }
        h.finish()
    }

    /// Sets the clock to t = 0 and the step count to 0 (after the fill, as in 2D).
    pub fn reset_clock(&mut self) {
        self.time = 0.0;
        self.step = 0;
    }

    /// The largest overlap (m) of a listed pair or a sphere with a wall; 0 when none overlaps.
    pub fn max_overlap(&self) -> Real {
        let g = &self.grains;
        let p = &self.pairs;
        let mut worst: Real = 0.0;
        for i in 0..g.len().min(p.start.len().saturating_sub(1)) {
            for &j in &p.partner[p.start[i]..p.start[i + 1]] {
                let j = j as usize;
                let d = separation(g.position[i], g.position[j], self.params.periodic_y).norm();
                worst = worst.max(g.radius[i] + g.radius[j] - d);
            }
        }
        for w in &self.walls {
            for k in 0..g.len() {
                worst = worst.max(g.radius[k] - w.distance_and_normal(g.position[k]).0);
            }
        }
        worst
    }

    /// Removes every wall of `role` (the barge bottom at the release) with its contacts' histories;
    /// the remaining walls keep theirs. Returns how many were removed.
    pub fn remove_walls(&mut self, role: crate::dem::wall::WallRole) -> usize {
        let keep: Vec<bool> = self.walls.iter().map(|w| w.role != role).collect();
        let mut new_index = Vec::with_capacity(keep.len());
        let mut next = 0u32;
        for &k in &keep {
            new_index.push(next);
            next += k as u32;
        }
        let removed = keep.len() - next as usize;
        self.walls.retain(|w| w.role != role);
        self.wall_contacts.retain_mut(|c| {
            let w = c.wall as usize;
            c.wall = new_index[w];
            keep[w]
        });
        removed
    }

    /// Listed pairs.
    pub fn listed_pairs(&self) -> usize {
        self.pairs.partner.len()
    }

    /// Advances `n` steps.
    pub fn steps(&mut self, n: u64) -> Result<(), DemError> {
        // Handed to the workers once (as the 2D DEM side does): each stage's jobs then start on
        // the pool's own threads instead of being sent to them from this one, stage by stage.
        let workers = self.workers.clone();
        let mut result = Ok(());
        workers.install(&mut || {
            for _ in 0..n {
                if let Err(e) = self.step() {
                    result = Err(e);
                    return;
                }
            }
        });
        result
    }

    /// Finds each sphere's wall candidates: the walls closer than its radius plus the skin.
    fn rebuild_wall_candidates(&mut self) {
        let g = &self.grains;
        let reach = self.params.skin;
        self.wall_candidates.clear();
        self.wall_start.clear();
        self.wall_start.push(0);
        for i in 0..g.len() {
            for (w, wall) in self.walls.iter().enumerate() {
                if wall.distance_and_normal(g.position[i]).0 < g.radius[i] + reach {
                    self.wall_candidates.push(w as u32);
                }
            }
            self.wall_start.push(self.wall_candidates.len());
        }
        self.walls_at_build = self.walls.clone();
    }

    /// Advances one step of Δt in still water (or dry).
    pub fn step(&mut self) -> Result<(), DemError> {
        let n = self.grains.len();
        let moving_walls = self.walls.iter().any(|w| w.velocity != Vector3::zeros());
        let pairs_stale = self.pairs.stale(n, self.params.skin);
        if pairs_stale
            || moving_walls
            || self.wall_start.len() != n + 1
            || self.walls != self.walls_at_build
        {
            self.rebuild_wall_candidates();
        }
        if pairs_stale {
            let g = &self.grains;
            self.pairs.rebuild(
                &g.position,
                &g.radius,
                self.params.skin,
                self.params.periodic_y,
            );
            let c = &self.params.contact;
            let of = |k: usize| (g.mass[k], g.radius[k], g.inertia[k]);
            let p = &self.pairs;
            self.pair_constants.clear();
            for i in 0..n {
                for &j in &p.partner[p.start[i]..p.start[i + 1]] {
                    let j = j as usize;
                    self.pair_constants.push(Constants {
                        sqrt_meff: contact_law::constants::sqrt_meff(g.mass[i], g.mass[j]),
                        rolling: (c.rolling_friction > 0.0)
                            .then(|| contact_law::constants::rolling_of_pair(c, of(i), of(j)))
                            .flatten(),
                    });
                }
            }
        }
        if self.wall_constants.len() != n {
            let (g, c) = (&self.grains, &self.params.contact);
            self.wall_constants = (0..n)
                .map(|i| Constants {
                    sqrt_meff: g.mass[i].sqrt(),
                    rolling: (c.rolling_friction > 0.0)
                        .then(|| {
                            contact_law::constants::rolling_of_wall(
                                c,
                                (g.mass[i], g.radius[i], g.inertia[i]),
                            )
                        })
                        .flatten(),
                })
                .collect();
        }
        let c = &self.params.contact;
        let dt = self.params.dt;
        let pair_law = Law::new(c, c.friction, dt);
        let wall_law = Law::new(c, c.wall_friction, dt);
        let serial = self.workers.count() <= 1;
        let pairs = if serial {
            self.pair_stage_serial(&pair_law)
        } else {
            self.pair_stage(&pair_law)
        };
        let walls = self.sphere_stage(&wall_law, !serial)?;
        self.contacts = pairs + walls;
        self.step += 1;
        self.time = self.step as Real * dt;
        Ok(())
    }

    /// The law for every listed pair, rows cut into jobs of [`chunk`] grains: each pair's force on
    /// its row grain and moments on both go to the pair's slot; returns the pairs carrying force.
    fn pair_stage(&mut self, law: &Law) -> usize {
        let g = &self.grains;
        let kin = Kinematics {
            position: &g.position,
            velocity: &g.velocity,
            omega: &g.omega,
            radius: &g.radius,
        };
        let periodic = self.params.periodic_y;
        let constants = &self.pair_constants;
        let p = &mut self.pairs;
        let rows = work::chunk_bounds(g.len(), chunk(g.len()));
        let offsets: Vec<usize> = rows.iter().map(|&r| p.start[r]).collect();
        p.out.resize(p.partner.len(), PairOut::default());
        let (start, partner) = (&p.start, &p.partner);
        let histories = work::split_at_bounds(&mut p.history, &offsets);
        let outs = work::split_at_bounds(&mut p.out, &offsets);
        let mut counts = vec![0usize; histories.len()];
        {
            let kin = &kin;
            let jobs: Vec<work::Job<'_>> = histories
                .into_iter()
                .zip(outs)
                .zip(counts.iter_mut())
                .zip(rows.windows(2))
                .map(|(((hist, out), count), r)| -> work::Job<'_> {
                    let (r0, r1) = (r[0], r[1]);
                    Box::new(move || {
                        let k0 = start[r0];
                        *count = pair_loop::pair_rows(
                            law,
                            periodic,
                            kin,
                            start,
                            partner,
                            r0..r1,
                            &constants[k0..],
                            hist,
                            |l, _, _, o| out[l] = *o,
                        );
                    })
                })
                .collect();
            self.workers.run(jobs);
        }
        counts.iter().sum()
    }

    /// The pair stage and the reactions in one pass on one thread, without the pairs' slots: each
    /// pair's force and moments are added to its two spheres as the rows are walked. A sphere then
    /// receives, in this order, the pairs where it is the partner (rows before its own, by row) and
    /// then its own row — the order of [`SphereWorld::sphere_stage`], with the same operations, so the
    /// same bits as on several threads.
    fn pair_stage_serial(&mut self, law: &Law) -> usize {
        let g = &mut self.grains;
        let kin = Kinematics {
            position: &g.position,
            velocity: &g.velocity,
            omega: &g.omega,
            radius: &g.radius,
        };
        let (force, torque) = (&mut g.force, &mut g.torque);
        let p = &mut self.pairs;
        p.out = Vec::new();
        force.iter_mut().for_each(|f| *f = Vector3::zeros());
        torque.iter_mut().for_each(|t| *t = Vector3::zeros());
        pair_loop::pair_rows(
            law,
            self.params.periodic_y,
            &kin,
            &p.start,
            &p.partner,
            0..kin.position.len(),
            &self.pair_constants,
            &mut p.history,
            |_, i, j, o| {
                if o.active {
                    force[j] -= o.force;
                    torque[j] -= o.torque_partner;
                    force[i] += o.force;
                    torque[i] += o.torque_row;
                }
            },
        )
    }

    /// Everything after the pair stage, sphere by sphere, in jobs of [`chunk`] spheres (one pass
    /// over the spheres instead of three, so one wait for the slowest job instead of three):
    ///
    /// 1. with `reactions` (the pair stage stored each pair's force in its slot), the sphere's sum
    ///    of its pairs' forces and moments, in an order fixed by the list alone — first the pairs
    ///    where it is the partner, by row, then its own row — whatever the jobs; on one thread
    ///    the pair stage has summed them already, in the same order;
    /// 2. the law of its wall contacts, added to those sums;
    /// 3. symplectic Euler (docs/model.md §1.2 with the sphere's A and V).
    ///
    /// Each sphere reads only its own state and writes only its own, so the jobs may run at once.
    /// Returns the wall contacts carrying force; the first sphere (by index) that fails a check of
    /// the integrator is the error.
    fn sphere_stage(&mut self, wall_law: &Law, reactions: bool) -> Result<usize, DemError> {
        let (dt, gz) = (self.params.dt, -self.params.gravity);
        let (step, time) = (self.step, self.time);
        let (medium, periodic) = (&self.params.medium, self.params.periodic_y);
        let g = &mut self.grains;
        let n = g.len();
        let bounds = work::chunk_bounds(n, chunk(n));
        let fluid = self.fluid.as_ref();
        let walls = &self.walls;
        let (candidates, wall_start) = (&self.wall_candidates, &self.wall_start);
        let wall_constants = &self.wall_constants;
        let old = std::mem::take(&mut self.wall_contacts);
        // Each job's share of last step's wall contacts (they are in sphere order).
        let cut: Vec<usize> = bounds
            .iter()
            .map(|&b| old.partition_point(|k| (k.grain as usize) < b))
            .collect();
        if self.fluid_impulse.len() != n {
            self.fluid_impulse.resize(n, Vector3::zeros());
        }
        if self.contact_impulse_z.len() != n {
            self.contact_impulse_z.resize(n, 0.0);
        }
        let p = &mut self.pairs;
        let (out, incoming, incoming_start, start) =
            (&p.out, &p.incoming, &p.incoming_start, &p.start);
        let (id, radius, mass, inertia) = (&g.id, &g.radius, &g.mass, &g.inertia);
        let (volume, area) = (&g.volume, &g.area);
        let impulses = work::split_at_bounds(&mut self.fluid_impulse, &bounds);
        let carried = work::split_at_bounds(&mut self.contact_impulse_z, &bounds);
        let forces = work::split_at_bounds(&mut g.force, &bounds);
        let torques = work::split_at_bounds(&mut g.torque, &bounds);
        let positions = work::split_at_bounds(&mut g.position, &bounds);
        let velocities = work::split_at_bounds(&mut g.velocity, &bounds);
        let omegas = work::split_at_bounds(&mut g.omega, &bounds);
        let travelled = work::split_at_bounds(&mut p.travelled, &bounds);
        type JobResult = Result<(Vec<WallContact>, usize), DemError>;
        let mut results: Vec<JobResult> = vec![Ok((Vec::new(), 0)); positions.len()];
        {
            let old = &old;
            let jobs: Vec<work::Job<'_>> =
                positions
                    .into_iter()
                    .zip(velocities)
                    .zip(omegas)
                    .zip(forces.into_iter().zip(torques))
                    .zip(travelled.into_iter().zip(impulses).zip(carried))
                    .zip(results.iter_mut())
                    .enumerate()
                    .map(
                        |(
                            job,
                            (((((pos, vel), om), (force, torque)), ((trav, imp), cz)), result),
                        )|
                         -> work::Job<'_> {
                            let first = bounds[job];
                            let mine = &old[cut[job]..cut[job + 1]];
                            Box::new(move || {
                                let mut kept = mine.iter().peekable();
                                let (mut list, mut active) = (Vec::new(), 0);
                                for o in 0..pos.len() {
                                    let i = first + o;
                                    // 1. The pairs' sum.
                                    if reactions {
                                        let (mut fs, mut ts) = (Vector3::zeros(), Vector3::zeros());
                                        for &k in
                                            &incoming[incoming_start[i]..incoming_start[i + 1]]
                                        {
                                            let q = &out[k as usize];
                                            if q.active {
                                                fs -= q.force;
                                                ts -= q.torque_partner;
                                            }
                                        }
                                        for q in &out[start[i]..start[i + 1]] {
                                            if q.active {
                                                fs += q.force;
                                                ts += q.torque_row;
                                            }
                                        }
                                        force[o] = fs;
                                        torque[o] = ts;
                                    }
                                    // 2. The walls.
                                    for &w in &candidates[wall_start[i]..wall_start[i + 1]] {
                                        let (w, wall) = (w as usize, &walls[w as usize]);
                                        let (dist, n) = wall.distance_and_normal(pos[o]);
                                        let ri = radius[i];
                                        // The history of this contact at the last step, if it had one.
                                        while kept.peek().is_some_and(|k| {
                                            (k.grain as usize, k.wall as usize) < (i, w)
                                        }) {
                                            kept.next();
                                        }
                                        if dist >= ri {
                                            continue;
                                        }
                                        let mut h = match kept.peek() {
                                            Some(k)
                                                if (k.grain as usize, k.wall as usize)
                                                    == (i, w) =>
                                            {
                                                k.history
                                            }
                                            _ => History::default(),
                                        };
                                        let overlap = ri - dist;
                                        let li = ri - 0.5 * overlap;
                                        let v = vel[o] - wall.velocity + (li * om[o]).cross(&n);
                                        if let Some((f, ft, moment)) = contact(
                                            wall_law,
                                            &mut h,
                                            n,
                                            overlap,
                                            v,
                                            om[o],
                                            wall_constants[i],
                                        ) {
                                            force[o] += f;
                                            torque[o] += moment - li * n.cross(&ft);
                                            active += 1;
                                        }
                                        list.push(WallContact {
                                            grain: i as u32,
                                            wall: w as u32,
                                            history: h,
                                        });
                                    }
                                    // 3. Symplectic Euler.
                                    let mut f = force[o];
                                    cz[o] += f.z * dt;
                                    let mut f_over = dt / mass[i];
                                    let mut inertia = inertia[i];
                                    f.z += mass[i] * gz;
                                    if let Medium::Water(w) = medium {
                                        if pos[o].z <= w.surface {
                                            let d = 2.0 * radius[i];
                                            let (uf, rho) = fluid
                                                .map_or((Vector3::zeros(), w.density), |s| {
                                                    (s.velocity[i], s.density[i])
                                                });
                                            let drag = DragConstants::new(w, d, area[i]).force3(
                                                w,
                                                d,
                                                vel[o] - uf,
                                            );
                                            f += drag;
                                            let rho_b =
                                                if w.mixture_buoyancy { rho } else { w.density };
                                            f.z -= rho_b * volume[i] * gz;
                                            let added =
                                                w.added_mass_coefficient * w.density * volume[i];
                                            f_over = dt / (mass[i] + added);
                                            inertia *= 1.0 + w.added_inertia_coefficient;
                                            // Drag plus the added-mass force −m' a, a = f/(m + m').
                                            imp[o] += (drag - f * (added / (mass[i] + added))) * dt;
                                        }
                                    }
                                    let v = vel[o] + f * f_over;
                                    let w_new = om[o] + torque[o] * (dt / inertia);
                                    let dx = v * dt;
                                    let moved2 = dx.norm_squared();
                                    let r = radius[i];
                                    let id = id[i];
                                    let failed = if !moved2.is_finite() {
                                        Some(DemError::NonFinite {
                                            step,
                                            time,
                                            id,
                                            what: "velocity",
                                        })
                                    } else if moved2 >= r * r {
                                        Some(DemError::Tunnelling {
                                            step,
                                            time,
                                            id,
                                            distance: moved2.sqrt(),
                                            radius: r,
                                        })
                                    } else if !w_new.iter().all(|x| x.is_finite()) {
                                        Some(DemError::NonFinite {
                                            step,
                                            time,
                                            id,
                                            what: "angular velocity",
                                        })
                                    } else {
                                        None
                                    };
                                    if let Some(e) = failed {
                                        *result = Err(e);
                                        return;
                                    }
                                    vel[o] = v;
                                    om[o] = w_new;
                                    let mut x = pos[o] + dx;
                                    if let Some(p) = periodic {
                                        x.y = p.wrap(x.y);
                                    }
                                    pos[o] = x;
                                    trav[o] += moved2.sqrt();
                                }
                                *result = Ok((list, active));
                            })
                        },
                    )
                    .collect();
            self.workers.run(jobs);
        }
        let mut active = 0;
        for r in results {
            let (list, count) = r?;
            self.wall_contacts.extend(list);
            active += count;
        }
        Ok(active)
    }
}

/// About the spheres a job of the pair, reaction, wall and integration stages takes ([`chunk`]).
const CHUNK: usize = 1024;

/// Spheres a job takes for `n` spheres: [`CHUNK`], evened out so that a load of several chunks
/// makes a multiple of four equal jobs (2,500 spheres: four jobs of 625, not 1,024 + 1,024 + 452,
/// where one of two threads waited for the other a third of each stage). The jobs depend on the
/// sphere count only, never on the number of threads, so neither do the bits.
fn chunk(n: usize) -> usize {
    let jobs = n.div_ceil(CHUNK);
    if jobs <= 1 {
        return CHUNK;
    }
    n.div_ceil(jobs.div_ceil(4) * 4)
}

/// What the law gave one listed pair: the force on its row sphere (−force on the partner) and the
/// moments on each.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct PairOut {
    /// Whether the pair carried force this step.
    pub active: bool,
    /// Force on the row sphere i (N).
    pub force: Vector3,
    /// Moment on i (N m).
    pub torque_row: Vector3,
    /// Moment on the partner j, negated (N m): j takes −`torque_partner`.
    pub torque_partner: Vector3,
}

/// The motion at one contact that its law needs: overlap, v_n and v_t, and the rolling rate (the
/// part of ω_i − ω_j in the contact plane).
#[derive(Debug, Clone, Copy)]
struct ContactMotion {
    kin: ContactKinematics<Vector3>,
    rolling_rate: Vector3,
}

impl ContactMotion {
    /// For unit normal `n`, overlap `overlap`, relative velocity `v` at the contact point and
    /// relative spin `rate`.
    #[inline(always)]
    fn of(n: Vector3, overlap: Real, v: Vector3, rate: Vector3) -> Self {
        let vn = v.dot(&n);
        Self {
            kin: ContactKinematics {
                overlap,
                normal_speed: vn,
                tangential_speed: v - vn * n,
            },
            rolling_rate: rate - rate.dot(&n) * n,
        }
    }
}

/// The law of one contact with unit normal `n` (from the sphere towards its partner), overlap
/// `overlap`, relative velocity `v` at the contact point and relative spin `rate` (ω_i − ω_j), under
/// `law` with the contact's constants `k`: turns the history onto the contact plane, evaluates the
/// law and returns the force on the sphere, the tangential force e_s + d_s and the rolling moment
/// on it, or `None` when the no-tension joint is open.
#[inline(always)]
fn contact(
    law: &Law,
    h: &mut History,
    n: Vector3,
    overlap: Real,
    v: Vector3,
    rate: Vector3,
    k: Constants,
) -> Option<(Vector3, Vector3, Vector3)> {
    let turned = (
        onto_contact_plane(h.shear, n),
        onto_contact_plane(h.roll, n),
    );
    contact_law_of(law, h, n, ContactMotion::of(n, overlap, v, rate), k, turned)
}

/// [`contact`] given the contact's motion and its two springs already turned onto the contact
/// plane.
#[inline(always)]
fn contact_law_of(
    law: &Law,
    h: &mut History,
    n: Vector3,
    motion: ContactMotion,
    k: Constants,
    (shear, roll): (Vector3, Vector3),
) -> Option<(Vector3, Vector3, Vector3)> {
    let first = !h.touching;
    h.touching = true;
    h.shear = shear;
    h.roll = roll;
    let dt = law.dt;
    let Some((fn_, ft)) = law
        .law(k.sqrt_meff)
        .evaluate(motion.kin, &mut h.shear, dt, first)
    else {
        h.roll = Vector3::ZERO;
        return None;
    };
    let moment = match k.rolling {
        Some(r) => contact_law::rolling_moment(r.at(motion.rolling_rate), &mut h.roll, fn_, dt),
        None => Vector3::ZERO,
    };
    Some((-fn_ * n - ft, ft, moment))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vector3;

    #[test]
    fn jobs_of_several_chunks_come_in_fours_of_equal_size_and_cover_every_sphere() {
        for n in [1usize, 60, 1024, 1025, 2500, 5000, 77_777, 1_000_000] {
            let bounds = work::chunk_bounds(n, chunk(n));
            let sizes: Vec<usize> = bounds.windows(2).map(|w| w[1] - w[0]).collect();
            assert_eq!(sizes.iter().sum::<usize>(), n, "n = {n}");
            if n > CHUNK {
                assert_eq!(sizes.len() % 4, 0, "n = {n}: {} jobs", sizes.len());
                let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
                // Equal but for the last job's remainder, and never much above a chunk.
                assert!(
                    hi - lo < sizes.len() && *hi <= CHUNK + 4,
                    "n = {n}: {lo}..{hi}"
                );
            } else {
                assert_eq!(sizes.len(), 1, "n = {n}");
            }
        }
        assert_eq!(
            work::chunk_bounds(2500, chunk(2500)),
            vec![0, 625, 1250, 1875, 2500]
        );
    }

    #[test]
    fn history_turned_onto_the_contact_plane_keeps_its_magnitude() {
        let h = vector3(0.3, -0.4, 1.2);
        let n = vector3(1.0, 2.0, 2.0) / 3.0;
        let p = onto_contact_plane(h, n);
        assert!(p.dot(&n).abs() < 1e-15, "left the plane: {}", p.dot(&n));
        assert!((p.norm() - h.norm()).abs() < 1e-15);
        // Already in the plane: unchanged up to rounding; along the normal: no tangential part left.
        let q = onto_contact_plane(p, n);
        assert!((q - p).norm() < 1e-15);
        // A small turn, on the series branch: the magnitude kept to rounding.
        let tilted = (n + 3e-3 * p.normalize()).normalize();
        let r = onto_contact_plane(p, tilted);
        assert!(r.dot(&tilted).abs() < 1e-15);
        assert!(
            (r.norm() - p.norm()).abs() < 4e-16 * p.norm(),
            "{}",
            r.norm() - p.norm()
        );
        assert!(onto_contact_plane(0.7 * n, n).norm() < 1e-15);
    }

    #[test]
    fn pair_list_equals_every_pair_within_reach_and_keeps_histories() {
        // A random cloud, periodic in y over six cells, and over two (each cell its own neighbour twice).
        let mut rng = crate::rng::SplitMix64::new(7);
        for (length, skin) in [(0.04, 0.001), (0.0131, 0.0005)] {
            let periodic = Some(PeriodicY { lo: 0.0, length });
            let n = 300;
            let (mut x, mut r) = (vec![], vec![]);
            for _ in 0..n {
                x.push(vector3(
                    0.05 * rng.uniform(),
                    length * rng.uniform(),
                    0.03 * rng.uniform(),
                ));
                r.push(0.001 + 0.002 * rng.uniform());
            }
            let mut list = PairList::default();
            list.rebuild(&x, &r, skin, periodic);
            let mut brute = vec![];
            for i in 0..n {
                for j in i + 1..n {
                    let d = separation(x[i], x[j], periodic);
                    if d.norm() < r[i] + r[j] + skin {
                        brute.push((i as u32, j as u32));
                    }
                }
            }
            let mut listed = vec![];
            for i in 0..n {
                for k in list.start[i]..list.start[i + 1] {
                    listed.push((i as u32, list.partner[k]));
                }
            }
            assert_eq!(listed, brute, "period {length}");
            assert!(!listed.is_empty());
            // Mark every history, move one sphere away and rebuild: the others keep theirs.
            for (k, h) in list.history.iter_mut().enumerate() {
                h.shear = vector3(k as Real, 0.0, 0.0);
            }
            let before = list.clone();
            x[0].z += 1.0;
            list.rebuild(&x, &r, skin, periodic);
            for i in 0..n {
                for k in list.start[i]..list.start[i + 1] {
                    let j = list.partner[k];
                    let old = (before.start[i]..before.start[i + 1])
                        .find(|&m| before.partner[m] == j)
                        .expect("no new pairs appear");
                    assert_eq!(list.history[k], before.history[old]);
                    assert_ne!(i, 0);
                }
            }
        }
    }

    /// The plain law of listed pair (i, j): one pair after the other, each quantity from the one
    /// before, as the loop was before its blocks (the reference of the test below).
    fn plain_pair(
        law: &Law,
        k: Constants,
        periodic: Option<PeriodicY>,
        g: &SphereSet,
        (i, j): (usize, usize),
        h: &mut History,
    ) -> PairOut {
        let d = separation(g.position[i], g.position[j], periodic);
        let (ri, rj) = (g.radius[i], g.radius[j]);
        let reach = ri + rj;
        let dist2 = d.norm_squared();
        if dist2 >= reach * reach {
            *h = History::default();
            return PairOut::default();
        }
        let dist = dist2.sqrt();
        let n = d * (1.0 / dist);
        let overlap = reach - dist;
        let (li, lj) = (ri - 0.5 * overlap, rj - 0.5 * overlap);
        let v = (g.velocity[i] - g.velocity[j]) + (li * g.omega[i] + lj * g.omega[j]).cross(&n);
        let rate = g.omega[i] - g.omega[j];
        match contact(law, h, n, overlap, v, rate, k) {
            Some((f, ft, moment)) => {
                let twist = n.cross(&ft);
                PairOut {
                    active: true,
                    force: f,
                    torque_row: moment - li * twist,
                    torque_partner: lj * twist + moment,
                }
            }
            None => PairOut::default(),
        }
    }

    #[test]
    fn pair_loop_gives_the_bits_of_the_plain_law() {
        // A dense random cloud, periodic in y, with springs of every kind: none, in the plane,
        // turned a little (the series) and far out of it (the square root); sliding and sticking
        // pairs, pairs apart, opening joints; rolling resistance on, then off (the loop's path
        // without the rolling spring).
        let mut rng = crate::rng::SplitMix64::new(11);
        let periodic = Some(PeriodicY {
            lo: 0.0,
            length: 6.0,
        });
        let mut g = SphereSet::new();
        for _ in 0..400 {
            let x = vector3(
                6.0 * rng.uniform(),
                6.0 * rng.uniform(),
                6.0 * rng.uniform(),
            );
            let k = g.push(x, 0.8 + 0.4 * rng.uniform(), 1.0) as usize;
            g.velocity[k] = vector3(rng.normal(), rng.normal(), rng.normal());
            g.omega[k] = vector3(rng.normal(), rng.normal(), rng.normal());
        }
        for rolling in [true, false] {
            let c = ContactParameters {
                normal_stiffness: 2e5,
                tangential_stiffness: 2e5 * 2.0 / 7.0,
                normal_damping_ratio: 0.3,
                tangential_damping_ratio: 0.2,
                friction: 0.5,
                wall_friction: 0.5,
                rolling_friction: if rolling { 0.3 } else { 0.0 },
                rolling_damping_ratio: 0.3,
            };
            let law = Law::new(&c, c.friction, 1e-4);
            let mut list = PairList::default();
            list.rebuild(&g.position, &g.radius, 0.2, periodic);
            let of = |k: usize| (g.mass[k], g.radius[k], g.inertia[k]);
            let mut constants = Vec::new();
            for i in 0..g.len() {
                for &j in &list.partner[list.start[i]..list.start[i + 1]] {
                    let j = j as usize;
                    constants.push(Constants {
                        sqrt_meff: contact_law::constants::sqrt_meff(g.mass[i], g.mass[j]),
                        rolling: rolling
                            .then(|| contact_law::constants::rolling_of_pair(&c, of(i), of(j)))
                            .flatten(),
                    });
                }
            }
            let mut kinds = [0usize; 4];
            for h in list.history.iter_mut() {
                let kind = (rng.uniform() * 4.0) as usize;
                kinds[kind] += 1;
                let a = vector3(rng.normal(), rng.normal(), rng.normal());
                let scale = [0.0, 1e-3, 1e3, 1e5][kind];
                h.shear = a * scale;
                // Without rolling resistance no rolling spring is ever charged.
                h.roll = vector3(rng.normal(), rng.normal(), rng.normal()) * scale * 1e-4;
                if !rolling {
                    h.roll = Vector3::zeros();
                }
                h.touching = kind != 0;
            }
            assert!(kinds.iter().all(|&k| k > 20), "{kinds:?}");
            let kin = Kinematics {
                position: &g.position,
                velocity: &g.velocity,
                omega: &g.omega,
                radius: &g.radius,
            };
            let bits = |o: &PairOut| {
                let v = [o.force, o.torque_row, o.torque_partner];
                (o.active, v.map(|x| x.map(|c| c.to_bits())))
            };
            let hbits = |h: &History| {
                (
                    h.touching,
                    [h.shear, h.roll].map(|x| x.map(|c| c.to_bits())),
                )
            };
            // The whole list, and a job's rows in the middle of it.
            for rows in [0..g.len(), 57..203] {
                let (k0, k1) = (list.start[rows.start], list.start[rows.end]);
                let mut plain = list.history[k0..k1].to_vec();
                let mut expected = Vec::new();
                let mut k = k0;
                for i in rows.clone() {
                    for &j in &list.partner[list.start[i]..list.start[i + 1]] {
                        let h = &mut plain[k - k0];
                        expected.push(plain_pair(
                            &law,
                            constants[k],
                            periodic,
                            &g,
                            (i, j as usize),
                            h,
                        ));
                        k += 1;
                    }
                }
                let mut hist = list.history[k0..k1].to_vec();
                let mut got = vec![None; expected.len()];
                let active = pair_loop::pair_rows(
                    &law,
                    periodic,
                    &kin,
                    &list.start,
                    &list.partner,
                    rows.clone(),
                    &constants[k0..],
                    &mut hist,
                    |l, _, _, o| {
                        assert!(got[l].is_none(), "pair {l} handed on twice");
                        got[l] = Some(*o);
                    },
                );
                let got: Vec<PairOut> = got.into_iter().map(|o| o.expect("every pair")).collect();
                assert_eq!(active, expected.iter().filter(|o| o.active).count());
                let (touching, open) = (
                    plain.iter().filter(|h| h.touching).count(),
                    expected.iter().filter(|o| !o.active).count(),
                );
                assert!(
                    touching > 0 && open > 0 && active > 100,
                    "{touching} {open} {active}"
                );
                for (a, b) in got.iter().zip(&expected) {
                    assert_eq!(bits(a), bits(b));
                }
                for (a, b) in hist.iter().zip(&plain) {
                    assert_eq!(hbits(a), hbits(b));
                }
            }
        }
    }
}
