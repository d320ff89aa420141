//! Broad phase: a Verlet neighbour list built from a uniform cell grid, O(N) per build.
//!
//! Grains are binned into square cells no smaller than the largest interaction distance
//! `2 r_max + skin` (counting sort, so the bins are in index order and the result is deterministic).
//! Each grain is compared with the grains of its own and the 8 surrounding cells and every pair with
//! `|x_j − x_i| < r_i + r_j + skin` is kept (i < j, rows sorted by j). The list stays valid until some
//! grain has moved more than `skin/2` since the build (then no pair can have closed from outside the
//! skin). The tangential and rolling springs of each pair (its contact history) live beside the pair and
//! are carried over to the new list by merging the sorted rows, so a rebuild never changes the physics.
//! Grain–wall candidates (distance < r + skin) are kept the same way with their own history.
//!
//! For the force stage each build also indexes the pairs by partner (`col_start`, `col_pair`: the
//! pairs in which grain j is the partner, ascending) and the wall candidates by grain (`wall_start`),
//! so that every grain can sum its own forces in a fixed order whatever thread computes them, and
//! notes each pair's row grain (`owner`), so that the pair loop needs no row bookkeeping.

use super::contact_law::{constants, ContactParameters, RollingConstants};
use super::grain_set::GrainSet;
use super::wall::WallSet;
use crate::math::{Real, Vector};

/// Pairs and grain–wall candidates with their contact history.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct NeighborList {
    /// Extra distance beyond contact kept in the list (m).
    pub skin: Real,
    /// CSR row starts: the pairs of grain i are `start[i]..start[i+1]`.
    pub start: Vec<u32>,
    /// Partner j (> i) of each pair.
    pub partner: Vec<u32>,
    /// Row grain i of each pair (`start[i] <= k < start[i+1]`).
    pub owner: Vec<u32>,
    /// Tangential spring e_s of each pair (N).
    pub shear: Vec<Real>,
    /// Rolling spring M_k of each pair (N m).
    pub roll: Vec<Real>,
    /// Whether each pair was in contact at the previous step.
    pub touching: Vec<bool>,
    /// sqrt(m_eff) of each pair (kg^½), for the dashpots.
    pub sqrt_meff: Vec<Real>,
    /// Grain of each grain–wall candidate (sorted by grain, then wall).
    pub wall_grain: Vec<u32>,
    /// Wall index of each candidate.
    pub wall_index: Vec<u32>,
    /// Tangential spring of each grain–wall candidate (N).
    pub wall_shear: Vec<Real>,
    /// Rolling spring of each grain–wall candidate (N m).
    pub wall_roll: Vec<Real>,
    /// Whether each grain–wall candidate was in contact at the previous step.
    pub wall_touching: Vec<bool>,
    /// CSR over the partners: the pairs whose partner is grain j are `col_pair[col_start[j]..col_start[j+1]]`.
    pub col_start: Vec<u32>,
    /// Pair indices ordered by partner, then by pair index.
    pub col_pair: Vec<u32>,
    /// CSR over the wall candidates: those of grain i are `wall_start[i]..wall_start[i+1]`.
    pub wall_start: Vec<u32>,
    /// The rolling law's constants of each pair ([`RollingConstants`] for the rolling radius
    /// R_r = r_i r_j/(r_i + r_j) and the effective moment of inertia about the contact,
    /// 1/I_r = 1/(I_i + m_i r_i²) + 1/(I_j + m_j r_j²)); `None` when a grain's rotation is locked
    /// (then no rolling moment). Empty without rolling resistance ([`NeighborList::with_rolling`]).
    pub rolling: Vec<Option<RollingConstants>>,
    /// The contact law whose rolling constants the pairs keep (None: no rolling resistance).
    rolling_law: Option<ContactParameters>,
    /// Whether the pairs keep their force for the reaction jobs (set once the force stage has run on
    /// several threads; until then the three arrays below stay empty).
    pub keep_pair_forces: bool,
    /// Scratch of the force stage: the force of each pair on its first grain (N).
    pub pair_force: Vec<Vector>,
    /// Scratch of the force stage: the tangential moment of each pair on its partner, r_j (e_s + d_s) (N m).
    pub pair_torque: Vec<Real>,
    /// Scratch of the force stage: the rolling moment of each pair on its first grain (N m).
    pub pair_rolling: Vec<Real>,
    /// Positions at the last build.
    reference: Vec<Vector>,
    /// False until built, and after anything that invalidates it (walls changed, grains added).
    valid: bool,
    /// Number of builds so far.
    pub builds: u64,
    // scratch for the cell grid
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
}

impl NeighborList {
    /// An empty list with the given skin.
    pub fn new(skin: Real) -> Self {
        Self {
            skin,
            ..Self::default()
        }
    }

    /// Keeps each pair's rolling constants under `law` (when its rolling friction is positive).
    pub fn with_rolling(mut self, law: &ContactParameters) -> Self {
        self.rolling_law = (law.rolling_friction > 0.0).then_some(*law);
        self
    }

    /// Forces a rebuild at the next [`NeighborList::update`].
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// Rebuilds if any grain has moved more than skin/2 since the last build; returns true if it did.
    pub fn update(&mut self, grains: &GrainSet, walls: &WallSet) -> bool {
        if self.valid && self.reference.len() == grains.len() {
            let half2 = 0.25 * self.skin * self.skin;
            // Every grain, without stopping at the first that moved: a loop without an exit
            // runs several grains at once (the list is kept far more often than rebuilt).
            let moved = grains
                .position
                .iter()
                .zip(&self.reference)
                .fold(false, |m, (p, r)| m | ((p - r).norm_squared() > half2));
            if !moved {
                return false;
            }
        }
        self.build(grains, walls);
        true
    }

    /// Builds the list from scratch, carrying the contact history over.
    pub fn build(&mut self, grains: &GrainSet, walls: &WallSet) {
        let n = grains.len();
        let (new_start, new_partner) = self.find_pairs(grains);
        // Carry the history over: both rows are sorted by partner.
        let mut new_shear = vec![0.0; new_partner.len()];
        let mut new_roll = vec![0.0; new_partner.len()];
        let mut new_touch = vec![false; new_partner.len()];
        let mut new_meff = Vec::with_capacity(new_partner.len());
        let mut new_owner = Vec::with_capacity(new_partner.len());
        let law = self.rolling_law;
        let mut rolling = Vec::with_capacity(if law.is_some() { new_partner.len() } else { 0 });
        let old_ok = self.start.len() == n + 1;
        for i in 0..n {
            let (a, b) = (new_start[i] as usize, new_start[i + 1] as usize);
            for &j in &new_partner[a..b] {
                let j = j as usize;
                new_meff.push(constants::pair_sqrt_meff(grains, i, j));
                new_owner.push(i as u32);
                if let Some(c) = &law {
                    rolling.push(constants::pair_rolling(c, grains, i, j));
                }
            }
            if old_ok {
                let (oa, ob) = (self.start[i] as usize, self.start[i + 1] as usize);
                let mut k = oa;
                for (m, &j) in new_partner[a..b].iter().enumerate() {
                    while k < ob && self.partner[k] < j {
                        k += 1;
                    }
                    if k < ob && self.partner[k] == j {
                        new_shear[a + m] = self.shear[k];
                        new_roll[a + m] = self.roll[k];
                        new_touch[a + m] = self.touching[k];
                    }
                }
            }
        }
        self.owner = new_owner;
        self.start = new_start;
        self.partner = new_partner;
        self.shear = new_shear;
        self.roll = new_roll;
        self.touching = new_touch;
        self.sqrt_meff = new_meff;
        self.rolling = rolling;
        // Pairs by partner: counting sort of the pair indices on j (stable, so ascending k).
        let pairs = self.partner.len();
        self.col_start.clear();
        self.col_start.resize(n + 1, 0);
        for &j in &self.partner {
            self.col_start[j as usize + 1] += 1;
        }
        for j in 0..n {
            self.col_start[j + 1] += self.col_start[j];
        }
        let mut fill = self.col_start.clone();
        self.col_pair.clear();
        self.col_pair.resize(pairs, 0);
        for (k, &j) in self.partner.iter().enumerate() {
            self.col_pair[fill[j as usize] as usize] = k as u32;
            fill[j as usize] += 1;
        }
        self.pair_force.clear();
        self.pair_torque.clear();
        self.pair_rolling.clear();
        if self.keep_pair_forces {
            self.keep_pair_forces(pairs);
        }

        // Grain–wall candidates.
        let mut wg = Vec::new();
        let mut wi = Vec::new();
        let mut ws = Vec::new();
        let mut wr = Vec::new();
        let mut wt = Vec::new();
        let mut wstart = Vec::with_capacity(n + 1);
        let mut k = 0;
        for i in 0..n {
            wstart.push(wg.len() as u32);
            for (w, wall) in walls.iter() {
                let (dist, _) = wall.distance_and_normal(grains.position[i]);
                if dist < grains.radius[i] + self.skin {
                    let key = (i as u32, w as u32);
                    while k < self.wall_grain.len()
                        && (self.wall_grain[k], self.wall_index[k]) < key
                    {
                        k += 1;
                    }
                    let (h, r, t) = if k < self.wall_grain.len()
                        && (self.wall_grain[k], self.wall_index[k]) == key
                    {
                        (self.wall_shear[k], self.wall_roll[k], self.wall_touching[k])
                    } else {
                        (0.0, 0.0, false)
                    };
                    wg.push(key.0);
                    wi.push(key.1);
                    ws.push(h);
                    wr.push(r);
                    wt.push(t);
                }
            }
        }
        wstart.push(wg.len() as u32);
        self.wall_start = wstart;
        self.wall_grain = wg;
        self.wall_index = wi;
        self.wall_shear = ws;
        self.wall_roll = wr;
        self.wall_touching = wt;
        self.reference.clear();
        self.reference.extend_from_slice(&grains.position);
        self.valid = true;
        self.builds += 1;
    }

    fn find_pairs(&mut self, grains: &GrainSet) -> (Vec<u32>, Vec<u32>) {
        let n = grains.len();
        let mut start = Vec::with_capacity(n + 1);
        start.push(0u32);
        if n == 0 {
            return (start, Vec::new());
        }
        let reach = 2.0 * grains.max_radius() + self.skin;
        let (mut lo, mut hi) = (grains.position[0], grains.position[0]);
        for p in &grains.position {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        // Cell size at least `reach`; enlarged if the bounding box would need more than ~4N cells.
        let mut cell = reach.max(1e-12);
        let ext = hi - lo;
        loop {
            let cx = (ext.x / cell) as usize + 1;
            let cz = (ext.y / cell) as usize + 1;
            if (cx as u128) * (cz as u128) <= 4 * n as u128 + 64 {
                break;
            }
            cell *= 1.5;
        }
        let nx = (ext.x / cell) as usize + 1;
        let nz = (ext.y / cell) as usize + 1;
        let inv = 1.0 / cell;
        let cell_of = |p: &Vector| -> (usize, usize) {
            let ix = (((p.x - lo.x) * inv) as usize).min(nx - 1);
            let iz = (((p.y - lo.y) * inv) as usize).min(nz - 1);
            (ix, iz)
        };
        // Counting sort of grain indices into cells.
        self.cell_start.clear();
        self.cell_start.resize(nx * nz + 1, 0);
        for p in &grains.position {
            let (ix, iz) = cell_of(p);
            self.cell_start[iz * nx + ix + 1] += 1;
        }
        for c in 0..nx * nz {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_items.clear();
        self.cell_items.resize(n, 0);
        let mut fill = self.cell_start.clone();
        for (i, p) in grains.position.iter().enumerate() {
            let (ix, iz) = cell_of(p);
            let c = iz * nx + ix;
            self.cell_items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        let mut partner = Vec::with_capacity(4 * n);
        let mut row: Vec<u32> = Vec::with_capacity(16);
        for i in 0..n {
            row.clear();
            let p = grains.position[i];
            let ri = grains.radius[i];
            let (ix, iz) = cell_of(&p);
            for jz in iz.saturating_sub(1)..=(iz + 1).min(nz - 1) {
                for jx in ix.saturating_sub(1)..=(ix + 1).min(nx - 1) {
                    let c = jz * nx + jx;
                    for &j in &self.cell_items
                        [self.cell_start[c] as usize..self.cell_start[c + 1] as usize]
                    {
                        if (j as usize) <= i {
                            continue;
                        }
                        let q = grains.position[j as usize];
                        let cut = ri + grains.radius[j as usize] + self.skin;
                        if (q - p).norm_squared() < cut * cut {
                            row.push(j);
                        }
                    }
                }
            }
            row.sort_unstable();
            partner.extend_from_slice(&row);
            start.push(partner.len() as u32);
        }
        (start, partner)
    }

    /// Gives every pair a stored force of zero (a pair that is touching gets its force at the next
    /// force stage; one that is not keeps zero).
    pub fn keep_pair_forces(&mut self, pairs: usize) {
        self.keep_pair_forces = true;
        self.pair_force.resize(pairs, Vector::zeros());
        self.pair_torque.resize(pairs, 0.0);
        self.pair_rolling.resize(pairs, 0.0);
    }

    /// Number of grain pairs in the list.
    pub fn pair_count(&self) -> usize {
        self.partner.len()
    }
}
