//! Spheres ↔ 3D grid (docs/model.md §2.1 and §6): the 2D transfer of [`super::deposition`] on the
//! staggered box of [`crate::fluid::three`].
//!
//! * Trilinear interpolation B from the nodes of a staggered location (u, v or w faces, or cell
//!   centres, [`Location3`]; node (i, j, k) of a face component sits on the face of index i (j, k)
//!   along its own axis and at the cell middles across it): exact for fields linear in x, y and z
//!   inside the hull of the nodes; beyond it the nearest edge node's value along that axis. Along a
//!   periodic y the nodes wrap (v then has n_y nodes, not n_y + 1).
//! * Smoothing S: the separable tent of half-width m_a cells along each axis a, weights
//!   (m + 1 − |k|)/(m + 1)², m_a = max(1, ceil(1.5 d / Δ_a)), half-sample mirroring at walls and
//!   wrapping along a periodic y. S is symmetric and keeps the sum.
//! * Solid fraction φ = S Bᵀ(V_i)/(Δx Δy Δz) with V_i = π d_i³/6 (the spheres' own volumes: no slab
//!   in 3D), mixture density ρ = ρw + S Bᵀ((ρs,i − ρw) V_i)/(Δx Δy Δz); φ clipped at 0.64 with ρ
//!   scaled alike, the clipped cells counted.
//! * Spreading of per-sphere values f_i: S Bᵀ f, the exact transpose of B S, so
//!   ⟨spread f, g⟩ = ⟨f, interpolate_smoothed g⟩ to round-off.
//!
//! Fields here are plain arrays of a location's nodes, x fastest, then y, then z (no ghosts).

use super::deposition::{mirror, tent, Deposition};
use crate::fluid::three::Grid3;
use crate::math::{sphere_volume, Real, Vector3};

/// Fluid velocity and mixture density at each sphere centre, in sphere index order: what the 3D
/// DEM takes from the fluid, as [`super::FluidSamples`] in 2D.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FluidSamples3 {
    /// Fluid velocity u_f at each sphere (m/s).
    pub velocity: Vec<Vector3>,
    /// Mixture density ρ at each sphere (kg/m³).
    pub density: Vec<Real>,
}

impl FluidSamples3 {
    /// Uniform samples for `n` spheres: velocity `u`, density `rho`.
    pub fn uniform(n: usize, u: Vector3, rho: Real) -> Self {
        Self {
            velocity: vec![u; n],
            density: vec![rho; n],
        }
    }

    /// Number of spheres sampled.
    pub fn len(&self) -> usize {
        self.velocity.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.velocity.is_empty()
    }
}

/// Where the nodes of a 3D field sit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location3 {
    /// x faces (u).
    U,
    /// y faces (v).
    V,
    /// z faces (w).
    W,
    /// Cell centres (ρ, φ, p).
    Cell,
}

impl Location3 {
    /// The component index of [`Grid3::nodes`]: 0, 1, 2 for the faces, 3 for the centres.
    pub fn component(self) -> usize {
        match self {
            Location3::U => 0,
            Location3::V => 1,
            Location3::W => 2,
            Location3::Cell => 3,
        }
    }

    /// Every location.
    pub const ALL: [Location3; 4] = [Location3::U, Location3::V, Location3::W, Location3::Cell];
}

/// The grid side of the 3D coupling.
#[derive(Debug, Clone, PartialEq)]
pub struct GridCoupling3 {
    /// The fluid box.
    pub grid: Grid3,
    /// Tent half-widths along x, y, z (cells).
    pub half_width: [usize; 3],
}

/// One axis of a point's weights: the two nodes and the weight of the upper one.
#[inline(always)]
fn locate(s: Real, n: usize, periodic: bool) -> (usize, usize, Real) {
    if periodic {
        let lo = s.floor();
        let t = s - lo;
        let i0 = (lo as isize).rem_euclid(n as isize) as usize;
        (i0, (i0 + 1) % n, t)
    } else if n < 2 {
        (0, 0, 0.0)
    } else {
        let i0 = (s.floor().max(0.0) as usize).min(n - 2);
        (i0, i0 + 1, (s - i0 as Real).clamp(0.0, 1.0))
    }
}

impl GridCoupling3 {
    /// Coupling for spheres of (representative) diameter `d`.
    pub fn new(grid: Grid3, d: Real) -> Self {
        let m = |h: Real| ((1.5 * d / h).ceil() as usize).max(1);
        Self {
            grid,
            half_width: [m(grid.size[0]), m(grid.size[1]), m(grid.size[2])],
        }
    }

    /// Nodes of a location along x, y, z.
    pub fn nodes(&self, loc: Location3) -> [usize; 3] {
        self.grid.nodes(loc.component())
    }

    /// Number of nodes of a location.
    pub fn len(&self, loc: Location3) -> usize {
        self.nodes(loc).iter().product()
    }

    /// The eight trilinear weights of point `p` on the nodes of `loc`: (index, weight).
    #[inline(always)]
    pub fn weights(&self, loc: Location3, p: Vector3) -> [(usize, Real); 8] {
        let n = self.nodes(loc);
        let c = loc.component();
        let mut ax = [(0usize, 0usize, 0.0); 3];
        for (a, slot) in ax.iter_mut().enumerate() {
            let offset = if c == a { 0.0 } else { 0.5 };
            let s = p[a] / self.grid.size[a] - offset;
            *slot = locate(s, n[a], a == 1 && self.grid.periodic_y);
        }
        let mut out = [(0usize, 0.0); 8];
        for (q, o) in out.iter_mut().enumerate() {
            let pick = |a: usize| -> (usize, Real) {
                let (i0, i1, t) = ax[a];
                if (q >> a) & 1 == 1 {
                    (i1, t)
                } else {
                    (i0, 1.0 - t)
                }
            };
            let ((i, wx), (j, wy), (k, wz)) = (pick(0), pick(1), pick(2));
            *o = (i + n[0] * (j + n[1] * k), wx * wy * wz);
        }
        out
    }

    /// B: trilinear interpolation of a field at `loc` to point `p`.
    pub fn interpolate(&self, loc: Location3, f: &[Real], p: Vector3) -> Real {
        self.weights(loc, p).iter().map(|&(k, w)| w * f[k]).sum()
    }

    /// Applies S in place to a field at `loc`: the tent along x, then y, then z.
    pub fn smooth(&self, loc: Location3, f: &mut [Real]) {
        let n = self.nodes(loc);
        let stride = [1, n[0], n[0] * n[1]];
        let mut tmp = vec![0.0; f.len()];
        for a in 0..3 {
            let m = self.half_width[a];
            let w = tent(m);
            let periodic = a == 1 && self.grid.periodic_y;
            let na = n[a];
            for (idx, t) in tmp.iter_mut().enumerate() {
                let i = (idx / stride[a]) % na;
                let base = idx - i * stride[a];
                let mut s = 0.0;
                for (k, wk) in w.iter().enumerate() {
                    let r = i as isize + k as isize - m as isize;
                    let r = if periodic {
                        r.rem_euclid(na as isize) as usize
                    } else {
                        mirror(r, na)
                    };
                    s += wk * f[base + r * stride[a]];
                }
                *t = s;
            }
            f.copy_from_slice(&tmp);
        }
    }

    /// B S: interpolation through the smoothing, the adjoint of [`GridCoupling3::spread`].
    pub fn interpolate_smoothed(
        &self,
        loc: Location3,
        f: &[Real],
        points: &[Vector3],
    ) -> Vec<Real> {
        let mut g = f.to_vec();
        self.smooth(loc, &mut g);
        points
            .iter()
            .map(|&p| self.interpolate(loc, &g, p))
            .collect()
    }

    /// S Bᵀ: spreads per-point values onto the nodes of `loc` (sums, not densities).
    pub fn spread(&self, loc: Location3, points: &[Vector3], values: &[Real]) -> Vec<Real> {
        let mut f = vec![0.0; self.len(loc)];
        for (&p, &v) in points.iter().zip(values) {
            for (k, w) in self.weights(loc, p) {
                f[k] += w * v;
            }
        }
        self.smooth(loc, &mut f);
        f
    }

    /// Solid fraction and mixture density on the cells from sphere centres, diameters and
    /// densities.
    pub fn deposit(
        &self,
        positions: &[Vector3],
        diameters: &[Real],
        densities: &[Real],
        rho_w: Real,
    ) -> Deposition {
        let cell: Real = self.grid.size.iter().product();
        let volumes: Vec<Real> = diameters.iter().map(|&d| sphere_volume(d)).collect();
        let phi = self.spread(Location3::Cell, positions, &volumes);
        let excess: Vec<Real> = volumes
            .iter()
            .zip(densities)
            .map(|(v, r)| v * (r - rho_w))
            .collect();
        let rho = self.spread(Location3::Cell, positions, &excess);
        Deposition::from_spread(phi, rho, cell, rho_w)
    }
}
