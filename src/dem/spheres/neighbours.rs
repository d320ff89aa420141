//! Neighbour search of the 3D model: a Verlet list built from cubic cells, with each pair's contact
//! history carried across rebuilds.
//!
//! A pair (i, j), i < j, is listed while its gap is below the skin: |x_j − x_i| < r_i + r_j + skin
//! (the separation in y taken as its minimum image when y is periodic). Cells are cubes of edge
//! 2 r_max + skin, so every listed pair lies in the same or an adjacent cell. The list is rebuilt
//! once some grain has travelled, summed over its steps since the last build, more than skin/2: then
//! no pair can have closed from outside the list (Allen & Tildesley, *Computer Simulation of
//! Liquids*, 2nd ed. 2017, §5.3). Each row is sorted by partner index, so the rebuilt list and the
//! histories it keeps (merged row by row from the old list) do not depend on how the cells were
//! walked.

use super::History;
use crate::math::{Real, Vector3};

/// The periodic y range `[lo, lo + length)`, if y is periodic.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PeriodicY {
    /// Lower end of the range (m).
    pub lo: Real,
    /// Period L_y (m).
    pub length: Real,
}

impl PeriodicY {
    /// The minimum image of a separation `dy`: dy − L round(dy/L). Separations of wrapped
    /// positions lie within one period, where the rounding is one of three branches (the same bits
    /// as the rounding, without its call).
    #[inline(always)]
    pub fn image(&self, dy: Real) -> Real {
        let x = dy / self.length;
        if (0.5..1.5).contains(&x) {
            dy - self.length
        } else if x <= -0.5 && x > -1.5 {
            dy + self.length
        } else if x.abs() < 0.5 {
            dy
        } else {
            dy - self.length * x.round()
        }
    }

    /// `y` wrapped into the range.
    #[inline(always)]
    pub fn wrap(&self, y: Real) -> Real {
        let s = (y - self.lo).rem_euclid(self.length);
        self.lo + s
    }
}

/// The separation x_j − x_i, with y's minimum image when periodic.
#[inline(always)]
pub fn separation(xi: Vector3, xj: Vector3, periodic: Option<PeriodicY>) -> Vector3 {
    let mut d = xj - xi;
    if let Some(p) = periodic {
        d.y = p.image(d.y);
    }
    d
}

/// The listed pairs in compressed rows: row i holds `partner[start[i]..start[i + 1]]` (all > i,
/// ascending) with their histories.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct PairList {
    /// Row starts, one more than the grains.
    pub start: Vec<usize>,
    /// Partner of each listed pair.
    pub partner: Vec<u32>,
    /// Contact history of each listed pair.
    pub history: Vec<History>,
    /// Distance travelled by each grain since the last build (an upper bound of its displacement).
    pub travelled: Vec<Real>,
    /// What the law gave each listed pair at the last step.
    pub out: Vec<super::PairOut>,
    /// For each grain, the listed pairs where it is the partner, by row: `incoming[incoming_start[j]
    /// ..incoming_start[j + 1]]`.
    pub incoming: Vec<u32>,
    /// Starts into `incoming`, one more than the grains.
    pub incoming_start: Vec<usize>,
    /// Number of builds so far.
    pub builds: u64,
}

impl PairList {
    /// Whether the list must be rebuilt before the next step for `n` grains and skin `skin`.
    pub fn stale(&self, n: usize, skin: Real) -> bool {
        if self.start.len() != n + 1 {
            return true;
        }
        let half = 0.5 * skin;
        self.travelled.iter().any(|&t| t > half)
    }

    /// Rebuilds the rows for the spheres at `position` with radii `radius`, keeping the history of
    /// every pair that stays listed.
    pub fn rebuild(
        &mut self,
        position: &[Vector3],
        radius: &[Real],
        skin: Real,
        periodic: Option<PeriodicY>,
    ) {
        let n = position.len();
        let mut rows: Vec<Vec<u32>> = vec![Vec::new(); n];
        let r_max = radius.iter().copied().fold(0.0, Real::max);
        let edge = 2.0 * r_max + skin;
        let within = |i: usize, j: usize| {
            let d = separation(position[i], position[j], periodic);
            let reach = radius[i] + radius[j] + skin;
            d.norm_squared() < reach * reach
        };
        if n > 0 && edge > 0.0 {
            let grid = CellGrid::new(position, edge, periodic);
            let mut candidates = Vec::with_capacity(27);
            for i in 0..n {
                grid.neighbour_cells(grid.cell_of(position[i]), &mut candidates);
                for &c in &candidates {
                    for &j in grid.members(c) {
                        let j = j as usize;
                        if j > i && within(i, j) {
                            rows[i].push(j as u32);
                        }
                    }
                }
                rows[i].sort_unstable();
            }
        }
        let mut start = Vec::with_capacity(n + 1);
        let mut partner = Vec::new();
        let mut history = Vec::new();
        start.push(0);
        for (i, row) in rows.iter().enumerate() {
            // Merge with the old row i (both ascending) to keep the surviving histories.
            let old = if i + 1 < self.start.len() {
                self.start[i]..self.start[i + 1]
            } else {
                0..0
            };
            let mut k = old.start;
            for &j in row {
                while k < old.end && self.partner[k] < j {
                    k += 1;
                }
                let kept = (k < old.end && self.partner[k] == j).then(|| self.history[k]);
                partner.push(j);
                history.push(kept.unwrap_or_default());
            }
            start.push(partner.len());
        }
        // The transpose: for each grain the pairs (in row order) where it is the partner.
        let mut incoming_start = vec![0usize; n + 1];
        for &j in &partner {
            incoming_start[j as usize + 1] += 1;
        }
        for j in 0..n {
            incoming_start[j + 1] += incoming_start[j];
        }
        let mut fill = incoming_start.clone();
        let mut incoming = vec![0u32; partner.len()];
        for (k, &j) in partner.iter().enumerate() {
            incoming[fill[j as usize]] = k as u32;
            fill[j as usize] += 1;
        }
        self.incoming = incoming;
        self.incoming_start = incoming_start;
        self.start = start;
        self.partner = partner;
        self.history = history;
        self.travelled = vec![0.0; n];
        self.builds += 1;
    }
}

/// Spheres binned in cells of edge at least 2 r_max + skin over their bounding box (y over the
/// period when periodic, in a whole number of cells).
struct CellGrid {
    lo: Vector3,
    size: [Real; 3],
    dims: [usize; 3],
    periodic: bool,
    /// Cell starts into `members`, one more than the cells.
    start: Vec<usize>,
    members: Vec<u32>,
}

impl CellGrid {
    fn new(position: &[Vector3], edge: Real, periodic: Option<PeriodicY>) -> Self {
        let mut lo = Vector3::repeat(Real::INFINITY);
        let mut hi = Vector3::repeat(Real::NEG_INFINITY);
        for p in position {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let mut dims = [1usize; 3];
        let mut size = [edge; 3];
        for a in 0..3 {
            dims[a] = ((hi[a] - lo[a]) / edge).floor() as usize + 1;
        }
        if let Some(p) = periodic {
            lo.y = p.lo;
            dims[1] = ((p.length / edge).floor() as usize).max(1);
            size[1] = p.length / dims[1] as Real;
        }
        let mut grid = Self {
            lo,
            size,
            dims,
            periodic: periodic.is_some(),
            start: Vec::new(),
            members: Vec::new(),
        };
        let cells = dims[0] * dims[1] * dims[2];
        let cell: Vec<usize> = position.iter().map(|&p| grid.cell_of(p)).collect();
        let mut count = vec![0usize; cells + 1];
        for &c in &cell {
            count[c + 1] += 1;
        }
        for c in 0..cells {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut members = vec![0u32; position.len()];
        for (i, &c) in cell.iter().enumerate() {
            members[fill[c]] = i as u32;
            fill[c] += 1;
        }
        grid.start = count;
        grid.members = members;
        grid
    }

    /// The cell holding `p` (clamped to the grid).
    fn cell_of(&self, p: Vector3) -> usize {
        let mut idx = [0usize; 3];
        for a in 0..3 {
            let k = ((p[a] - self.lo[a]) / self.size[a]).floor();
            idx[a] = (k.max(0.0) as usize).min(self.dims[a] - 1);
        }
        (idx[2] * self.dims[1] + idx[1]) * self.dims[0] + idx[0]
    }

    /// The cells adjacent to `c` and `c` itself, each once (y wraps when periodic).
    fn neighbour_cells(&self, c: usize, out: &mut Vec<usize>) {
        out.clear();
        let [nx, ny, nz] = self.dims;
        let (ix, iy, iz) = (c % nx, (c / nx) % ny, c / (nx * ny));
        for dz in -1i64..=1 {
            let z = iz as i64 + dz;
            if z < 0 || z >= nz as i64 {
                continue;
            }
            for dy in -1i64..=1 {
                let mut y = iy as i64 + dy;
                if self.periodic {
                    y = y.rem_euclid(ny as i64);
                } else if y < 0 || y >= ny as i64 {
                    continue;
                }
                for dx in -1i64..=1 {
                    let x = ix as i64 + dx;
                    if x < 0 || x >= nx as i64 {
                        continue;
                    }
                    out.push(((z as usize * ny) + y as usize) * nx + x as usize);
                }
            }
        }
        // A period of fewer than three cells reaches the same cell twice.
        out.sort_unstable();
        out.dedup();
    }

    fn members(&self, c: usize) -> &[u32] {
        &self.members[self.start[c]..self.start[c + 1]]
    }
}
