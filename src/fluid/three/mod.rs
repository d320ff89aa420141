//! The 3D MAC fluid (docs/model.md §2 and §6): the 2D solver's equations and stages on a staggered
//! box, x along the tank, y along the barge, z up.
//!
//!   ∂u/∂t + (u·∇)u = −∇p/ρw + ν∇²u + ((ρ − ρw)/ρw) g + a,   ∇·u = 0,   g = (0, 0, −g).
//!
//! Staggering (Harlow & Welch 1965): u on the x faces, v on the y faces, w on the z faces, ρ and p
//! at the cell centres; node (i, j, k) of a face component is the face with index i (j, k) along its
//! own axis, so u(i, j, k) sits at x = i Δx, y = (j + ½) Δy, z = (k + ½) Δz. Every field carries
//! [`G3`] ghost layers on each side.
//!
//! One step of Δt, as in 2D:
//! 1. ghosts: walls impermeable (the normal component zero on the wall, odd about it); tangentially
//!    no-slip (ghost = 2 U_wall − mirror value), free-slip (ghost = mirror value), or periodic in y.
//!    A [`Wall::Moving`] speed is along x on the walls normal to y and z (the cavity's lid), along z
//!    on the walls normal to x;
//! 2. momentum: u* = uⁿ + Δt (−A(uⁿ) + ν L(uⁿ) + f), A in flux form with van Leer's TVD face values
//!    (the 2D [`face_value`]) along all three axes — along its own axis a component advects itself
//!    with the average of its two neighbours, across it with the other component averaged over the
//!    two faces of the edge — L the seven-point Laplacian, f buoyancy and applied accelerations
//!    (row by row, in `momentum.rs`);
//! 3. density advected with the same TVD fluxes (scalar mode only);
//! 4. projection: T ψ = −∇·u*/Δt by the direct solve of [`direct`], uⁿ⁺¹ = u* − Δt ∇ψ, so that the
//!    discrete divergence vanishes to round-off; p = ρw ψ.
//!
//! Stages 2 and 4 run as jobs of whole z planes or lines on the fluid's workers
//! ([`Fluid3::set_workers`]), cut by the grid alone, so the bits do not depend on the thread count.
//!
//! Δt ≤ CFL · min(Δx/|u|, Δy/|v|, Δz/|w|) and ≤ 0.5/(2ν(1/Δx² + 1/Δy² + 1/Δz²)) ([`VISCOUS_SAFETY`];
//! 0.8 in 2D).

pub mod direct;
mod momentum;
pub mod setups;

use super::{face_value, Advection, FluidError, Wall};
use crate::math::Real;
use crate::work::{Job, SharedWorkers};
use direct::DirectSolver3;

/// The fraction of the explicit viscous limit 1/(2ν Σ 1/Δ²) a step may take. 0.8, the 2D solver's,
/// let an antisymmetric mode grow in the lid-driven cube at Re 100 (28³ and 32³ cells, lid CFL 0.5,
/// the step capped by the viscous limit): the departure from mirror symmetry about y = ½ rose from
/// round-off to 4e-6 by t = 8 L/U, about 30-fold every 2 L/U. At 0.5 it stays at round-off on 28³,
/// 32³ and 40³ (measured to t = 8).
pub const VISCOUS_SAFETY: Real = 0.5;

/// Ghost layers of every 3D field (van Leer's stencil reaches two nodes upwind).
pub const G3: usize = 2;

/// A field of `n[0] × n[1] × n[2]` nodes with [`G3`] ghosts on every side, x fastest.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Field3 {
    /// Nodes along x, y, z (ghosts excluded).
    pub n: [usize; 3],
    /// Values, ghosts included.
    pub data: Vec<Real>,
    stride: [usize; 3],
}

impl Field3 {
    /// A zero field.
    pub fn new(n: [usize; 3]) -> Self {
        let sx = 1;
        let sy = n[0] + 2 * G3;
        let sz = sy * (n[1] + 2 * G3);
        Self {
            n,
            data: vec![0.0; sz * (n[2] + 2 * G3)],
            stride: [sx, sy, sz],
        }
    }

    /// Flat index of node (i, j, k), ghosts at −G3..0 and n..n + G3.
    #[inline(always)]
    pub fn idx(&self, i: isize, j: isize, k: isize) -> usize {
        let g = G3 as isize;
        ((k + g) as usize) * self.stride[2] + ((j + g) as usize) * self.stride[1] + (i + g) as usize
    }

    /// Value at node (i, j, k).
    #[inline(always)]
    pub fn at(&self, i: isize, j: isize, k: isize) -> Real {
        self.data[self.idx(i, j, k)]
    }

    /// Sets node (i, j, k).
    #[inline(always)]
    pub fn set(&mut self, i: isize, j: isize, k: isize, v: Real) {
        let n = self.idx(i, j, k);
        self.data[n] = v;
    }

    /// The stride of one node along `axis`.
    #[inline(always)]
    pub fn stride(&self, axis: usize) -> usize {
        self.stride[axis]
    }

    /// Largest |value| over the interior nodes.
    pub fn max_abs(&self) -> Real {
        let mut m: Real = 0.0;
        for k in 0..self.n[2] as isize {
            for j in 0..self.n[1] as isize {
                for i in 0..self.n[0] as isize {
                    m = m.max(self.at(i, j, k).abs());
                }
            }
        }
        m
    }
}

/// Nodes a job of a stage over z planes covers at least: enough to amortise its hand-out, few
/// enough that the 3D tanks make several jobs.
const JOB_NODES: usize = 16384;

/// The planes `k_lo..k_hi` (interior indices) of a field's `data` (plane stride `sz`) cut into jobs
/// of whole planes of at least [`JOB_NODES`] nodes, cut by the grid alone: each piece with its
/// planes and the flat index of its first node.
pub(crate) fn plane_pieces(
    data: &mut [Real],
    sz: usize,
    (k_lo, k_hi): (usize, usize),
) -> Vec<(&mut [Real], (usize, usize), usize)> {
    let per_job = (JOB_NODES / sz.max(1)).max(1);
    let bounds = crate::work::chunk_bounds(k_hi - k_lo, per_job);
    let mut cuts: Vec<usize> = vec![0];
    cuts.extend(bounds.iter().map(|b| (b + k_lo + G3) * sz));
    cuts.push(data.len());
    let mut pieces = crate::work::split_at_bounds(data, &cuts);
    pieces.pop();
    pieces
        .into_iter()
        .skip(1)
        .zip(bounds.windows(2))
        .map(|(piece, w)| (piece, (w[0] + k_lo, w[1] + k_lo), (w[0] + k_lo + G3) * sz))
        .collect()
}

/// The box: cells, sizes and the y boundaries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid3 {
    /// Cells along x, y, z.
    pub cells: [usize; 3],
    /// Cell sizes Δx, Δy, Δz (m).
    pub size: [Real; 3],
    /// Whether y is periodic (else walls at y = 0 and y = L_y).
    pub periodic_y: bool,
}

impl Grid3 {
    /// Nodes of face component `c` (0: u, 1: v, 2: w) or, for `c = 3`, of a centred field.
    pub fn nodes(&self, c: usize) -> [usize; 3] {
        let mut n = self.cells;
        if c < 3 && !(c == 1 && self.periodic_y) {
            n[c] += 1;
        }
        n
    }
}

/// The walls of the box, each with its tangential condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Walls3 {
    /// x = 0 and x = L_x.
    pub ends: [Wall; 2],
    /// y = 0 and y = L_y (ignored when y is periodic).
    pub sides: [Wall; 2],
    /// z = 0 (floor) and z = H (rigid lid).
    pub floor_lid: [Wall; 2],
}

impl Walls3 {
    /// The tank: no-slip floor, ends and sides, free-slip lid (docs/model.md §2.2).
    pub fn tank() -> Self {
        Self {
            ends: [Wall::NoSlip; 2],
            sides: [Wall::NoSlip; 2],
            floor_lid: [Wall::NoSlip, Wall::FreeSlip],
        }
    }

    fn along(&self, axis: usize) -> [Wall; 2] {
        match axis {
            0 => self.ends,
            1 => self.sides,
            _ => self.floor_lid,
        }
    }
}

/// Physical and numerical parameters of the 3D fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fluid3Parameters {
    /// Kinematic viscosity ν (m²/s).
    pub viscosity: Real,
    /// Reference density ρw (kg/m³).
    pub density: Real,
    /// Gravity g (m/s², along −z).
    pub gravity: Real,
    /// CFL limit (≤ 1).
    pub cfl: Real,
    /// Advection scheme.
    pub advection: Advection,
    /// Uniform applied acceleration (m/s²), x, y, z.
    pub acceleration: [Real; 3],
    /// Advect the density field as a scalar (lock exchange).
    pub advect_density: bool,
}

impl Default for Fluid3Parameters {
    fn default() -> Self {
        Self {
            viscosity: 1.004e-6,
            density: 998.2,
            gravity: 9.81,
            cfl: 0.5,
            advection: Advection::VanLeer,
            acceleration: [0.0; 3],
            advect_density: false,
        }
    }
}

/// The 3D fluid: grid, fields, time.
#[derive(Debug, Clone)]
pub struct Fluid3 {
    /// The box.
    pub grid: Grid3,
    /// Walls.
    pub walls: Walls3,
    /// Parameters.
    pub params: Fluid3Parameters,
    /// Velocity components u, v, w.
    pub vel: [Field3; 3],
    /// Density at the centres (kg/m³).
    pub rho: Field3,
    /// Kinematic pressure ψ = p/ρw of the last projection (cell index (k ny + j) nx + i).
    pub psi: Vec<Real>,
    /// Applied acceleration per face (momentum coupling), one field per component; zero unless set.
    pub accel: [Field3; 3],
    solver: DirectSolver3,
    /// The momentum stage's output, swapped with `vel` each step (no state of its own).
    star: [Field3; 3],
    /// Where the momentum stage and the pressure solve run their jobs ([`crate::work`]).
    workers: SharedWorkers,
    time: Real,
    step: u64,
}

/// Report of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Step3Report {
    /// Largest |∇·u| after the projection (1/s).
    pub divergence: Real,
    /// Relative residual of the pressure solve.
    pub residual: Real,
}

impl Fluid3 {
    /// A fluid at rest with uniform density ρw.
    pub fn new(grid: Grid3, walls: Walls3, params: Fluid3Parameters) -> Result<Self, FluidError> {
        for (a, &n) in grid.cells.iter().enumerate() {
            if n < 2 {
                return Err(FluidError::Invalid {
                    name: ["cells_x", "cells_y", "cells_z"][a],
                    value: n.to_string(),
                    allowed: "at least 2 cells along each axis",
                });
            }
        }
        for (a, &h) in grid.size.iter().enumerate() {
            if !(h > 0.0 && h.is_finite()) {
                return Err(FluidError::Invalid {
                    name: ["dx", "dy", "dz"][a],
                    value: h.to_string(),
                    allowed: "a positive cell size",
                });
            }
        }
        if !(params.viscosity >= 0.0 && params.cfl > 0.0 && params.cfl <= 1.0) {
            return Err(FluidError::Invalid {
                name: "cfl",
                value: format!("{} (viscosity {})", params.cfl, params.viscosity),
                allowed: "0 < cfl ≤ 1 and a viscosity ≥ 0",
            });
        }
        let vel = [
            Field3::new(grid.nodes(0)),
            Field3::new(grid.nodes(1)),
            Field3::new(grid.nodes(2)),
        ];
        let accel = vel.clone();
        let star = vel.clone();
        let mut rho = Field3::new(grid.nodes(3));
        rho.data.fill(params.density);
        let [nx, ny, nz] = grid.cells;
        let [dx, dy, dz] = grid.size;
        let solver = DirectSolver3::new((nx, ny, nz), (dx, dy, dz), grid.periodic_y);
        Ok(Self {
            grid,
            walls,
            params,
            vel,
            rho,
            psi: vec![0.0; nx * ny * nz],
            accel,
            solver,
            star,
            workers: crate::work::serial(),
            time: 0.0,
            step: 0,
        })
    }

    /// The names of [`Fluid3::state`]'s arrays, in order.
    const STATE: [&'static str; 8] = ["u", "v", "w", "rho", "accel_u", "accel_v", "accel_w", "psi"];

    /// Everything a later step reads of this fluid, for a checkpoint
    /// ([`crate::fluid::FluidState`]).
    pub fn state(&self) -> crate::fluid::FluidState {
        let [u, v, w] = &self.vel;
        let [au, av, aw] = &self.accel;
        let mut arrays: Vec<Vec<Real>> = [u, v, w, &self.rho, au, av, aw]
            .iter()
            .map(|f| f.data.clone())
            .collect();
        arrays.push(self.psi.clone());
        crate::fluid::FluidState {
            arrays,
            time: self.time,
            step: self.step,
        }
    }

    /// Puts back a [`Fluid3::state`] of a fluid built the same way; refuses one of other sizes.
    pub fn restore(&mut self, st: crate::fluid::FluidState) -> Result<(), String> {
        let [u, v, w] = &mut self.vel;
        let [au, av, aw] = &mut self.accel;
        let mut targets: Vec<&mut Vec<Real>> = [u, v, w, &mut self.rho, au, av, aw]
            .into_iter()
            .map(|f| &mut f.data)
            .collect();
        targets.push(&mut self.psi);
        (self.time, self.step) = st.put_into(&Self::STATE, targets)?;
        Ok(())
    }

    /// Runs the momentum stage and the pressure solve on `workers`; the bits do not depend on them.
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

    /// FNV-1a digest of the state's bits: step, time, every node of u, v, w and ρ (ghosts included).
    pub fn digest(&self) -> u64 {
        let mut h = crate::digest::Fnv64::new();
        h.u64(self.step);
        h.f64(self.time);
        for f in self.vel.iter().chain(std::iter::once(&self.rho)) {
            f.data.iter().for_each(|&x| h.f64(x));
        }
        h.finish()
    }

    /// The largest stable step (s).
    pub fn stable_dt(&self) -> Real {
        let mut dt = Real::INFINITY;
        for c in 0..3 {
            let m = self.vel[c].max_abs();
            if m > 0.0 {
                dt = dt.min(self.params.cfl * self.grid.size[c] / m);
            }
        }
        let inv: Real = self.grid.size.iter().map(|h| 1.0 / (h * h)).sum();
        if self.params.viscosity > 0.0 {
            dt = dt.min(VISCOUS_SAFETY / (2.0 * self.params.viscosity * inv));
        }
        dt
    }

    /// One step of Δt = `dt`.
    pub fn step(&mut self, dt: Real) -> Result<(), FluidError> {
        self.advance(dt, false).map(|_| ())
    }

    /// [`Fluid3::step`], then the projection's check: the divergence left and the relative
    /// residual of the pressure solve (one more divergence of the field; the benches and tests
    /// ask for it, the dump does not).
    pub fn step_checked(&mut self, dt: Real) -> Result<Step3Report, FluidError> {
        self.advance(dt, true)
            .map(|r| r.expect("a checked step reports"))
    }

    fn advance(&mut self, dt: Real, check: bool) -> Result<Option<Step3Report>, FluidError> {
        self.fill_ghosts();
        let mut star = std::mem::take(&mut self.star);
        for (c, out) in star.iter_mut().enumerate() {
            self.momentum_into(c, dt, out);
        }
        if self.params.advect_density {
            self.advect_density(dt);
        }
        std::mem::swap(&mut self.vel, &mut star);
        self.star = star;
        let rhs = self.apply_projection(dt);
        let report = check.then(|| self.projection_report(rhs, dt));
        self.step += 1;
        self.time += dt;
        let first_bad = crate::work::map(self.workers.as_ref(), 3, |c| {
            self.vel[c].data.iter().position(|v| !v.is_finite())
        });
        for (c, f) in self.vel.iter().enumerate() {
            if let Some(m) = first_bad[c] {
                let (sy, sz) = (f.stride(1), f.stride(2));
                return Err(FluidError::NonFinite {
                    step: self.step,
                    field: ["u", "v", "w"][c],
                    i: (m % sy).saturating_sub(G3),
                    j: (m / sz).saturating_sub(G3),
                });
            }
        }
        Ok(report)
    }

    /// Fills the ghost layers of every field from the boundary conditions.
    pub fn fill_ghosts(&mut self) {
        let periodic = self.grid.periodic_y;
        let walls = &self.walls;
        // One job a field: each field's ghosts depend on that field alone.
        let [u, v, w] = &mut self.vel;
        let fields: [(&mut Field3, Option<usize>); 4] = [
            (u, Some(0)),
            (v, Some(1)),
            (w, Some(2)),
            (&mut self.rho, None),
        ];
        let jobs: Vec<Job<'_>> = fields
            .into_iter()
            .map(|(f, c)| -> Job<'_> { Box::new(move || fill_field(f, c, walls, periodic)) })
            .collect();
        self.workers.run(jobs);
    }

    /// Advects the density as a scalar with the TVD fluxes of the current velocity.
    fn advect_density(&mut self, dt: Real) {
        let r = &self.rho;
        let mut out = r.clone();
        let scheme = self.params.advection;
        let h = self.grid.size;
        let n = r.n;
        for k in 0..n[2] as isize {
            for j in 0..n[1] as isize {
                for i in 0..n[0] as isize {
                    let m = r.idx(i, j, k);
                    let d = &r.data;
                    let mut div = 0.0;
                    for a in 0..3 {
                        let st = r.stride(a);
                        let o = &self.vel[a];
                        let mut at = [i, j, k];
                        let near = o.at(at[0], at[1], at[2]);
                        at[a] += 1;
                        let far = o.at(at[0], at[1], at[2]);
                        let ff = far
                            * face_value(scheme, d[m - st], d[m], d[m + st], d[m + 2 * st], far);
                        let fnr = near
                            * face_value(scheme, d[m - 2 * st], d[m - st], d[m], d[m + st], near);
                        div += (ff - fnr) / h[a];
                    }
                    out.data[m] = d[m] - dt * div;
                }
            }
        }
        self.rho = out;
    }

    /// The discrete divergence of each cell, index (k ny + j) nx + i.
    pub fn divergence(&self) -> Vec<Real> {
        let [nx, ny, nz] = self.grid.cells;
        let mut out = vec![0.0; nx * ny * nz];
        self.divergence_into(&mut out);
        out
    }

    /// [`Fluid3::divergence`] into `out`, row by row:
    /// `(u_{i+1} − u_i)/Δx + (v_{j+1} − v_j)/Δy + (w_{k+1} − w_k)/Δz`, summed in that order from 0,
    /// v_{n_y} read as v_0 when y is periodic.
    fn divergence_into(&self, out: &mut [Real]) {
        let [nx, ny, _] = self.grid.cells;
        let h = self.grid.size;
        let [u, v, w] = &self.vel;
        let periodic = self.grid.periodic_y;
        fn line(f: &Field3, j: usize, k: usize, n: usize) -> &[Real] {
            let m = f.idx(0, j as isize, k as isize);
            &f.data[m..m + n]
        }
        let plane = nx * ny;
        let per_job = (JOB_NODES / plane.max(1)).max(1);
        crate::work::for_blocks(self.workers.as_ref(), out, plane, per_job, |k0, part| {
            for (r, o) in part.chunks_exact_mut(nx).enumerate() {
                let (j, k) = (r % ny, k0 + r / ny);
                let ur = line(u, j, k, nx + 1);
                let jn = if periodic && j + 1 == ny { 0 } else { j + 1 };
                let (vs, vn) = (line(v, j, k, nx), line(v, jn, k, nx));
                let (wb, wt) = (line(w, j, k, nx), line(w, j, k + 1, nx));
                for i in 0..nx {
                    let mut d = 0.0;
                    d += (ur[i + 1] - ur[i]) / h[0];
                    d += (vn[i] - vs[i]) / h[1];
                    d += (wt[i] - wb[i]) / h[2];
                    o[i] = d;
                }
            }
        });
    }

    /// Projects the velocity onto the divergence-free fields and reports the divergence left.
    pub fn project(&mut self, dt: Real) -> Step3Report {
        let rhs = self.apply_projection(dt);
        self.projection_report(rhs, dt)
    }

    /// The projection; returns its right-hand side −∇·u*/Δt.
    fn apply_projection(&mut self, dt: Real) -> Vec<Real> {
        let [nx, ny, nz] = self.grid.cells;
        let h = self.grid.size;
        let mut rhs = vec![0.0; nx * ny * nz];
        self.divergence_into(&mut rhs);
        rhs.iter_mut().for_each(|d| *d = -*d / dt);
        let mut psi = std::mem::take(&mut self.psi);
        self.solver.solve(&rhs, &mut psi, self.workers.as_ref());
        let psi_line = |j: usize, k: usize| &psi[(k * ny + j) * nx..][..nx];
        let psi_line = &psi_line;
        let periodic = self.grid.periodic_y;
        let mut jobs: Vec<Job<'_>> = Vec::new();
        for (c, f) in self.vel.iter_mut().enumerate() {
            let n = f.n;
            let walled = !(c == 1 && periodic);
            let (k_lo, k_hi) = if c == 2 { (1, n[2] - 1) } else { (0, n[2]) };
            let (sy, sz) = (f.stride(1), f.stride(2));
            for (piece, planes, first) in plane_pieces(&mut f.data, sz, (k_lo, k_hi)) {
                jobs.push(Box::new(move || {
                    for k in planes.0..planes.1 {
                        for j in 0..n[1] {
                            if c == 1 && walled && (j == 0 || j == n[1] - 1) {
                                continue;
                            }
                            // ψ on either side of the faces of this row.
                            let (here, below, i0) = match c {
                                0 => (&psi_line(j, k)[1..], &psi_line(j, k)[..nx - 1], 1),
                                1 => (psi_line(j % ny, k), psi_line((j + ny - 1) % ny, k), 0),
                                _ => (psi_line(j, k), psi_line(j, k - 1), 0),
                            };
                            let m = (k + G3) * sz + (j + G3) * sy + i0 + G3 - first;
                            let row = &mut piece[m..m + here.len()];
                            for ((q, a), b) in row.iter_mut().zip(here).zip(below) {
                                *q -= dt * ((a - b) / h[c]);
                            }
                        }
                    }
                }));
            }
        }
        self.workers.run(jobs);
        self.psi = psi;
        rhs
    }

    /// The largest |∇·u| after a projection of right-hand side `rhs`, and the solve's relative
    /// residual |∇·u/Δt| / |rhs|.
    fn projection_report(&self, rhs: Vec<Real>, dt: Real) -> Step3Report {
        let norm = rhs.iter().map(|v| v * v).sum::<Real>().sqrt();
        let mut div = rhs;
        self.divergence_into(&mut div);
        let residual = if norm > 0.0 {
            div.iter().map(|d| (d / dt).powi(2)).sum::<Real>().sqrt() / norm
        } else {
            0.0
        };
        Step3Report {
            divergence: div.iter().fold(0.0, |m: Real, d| m.max(d.abs())),
            residual,
        }
    }

    /// Kinetic energy per unit density, ½ Σ |u|² ΔV over the faces (m⁵/s²).
    pub fn kinetic_energy(&self) -> Real {
        let dv: Real = self.grid.size.iter().product();
        let mut e = 0.0;
        for f in &self.vel {
            for k in 0..f.n[2] as isize {
                for j in 0..f.n[1] as isize {
                    for i in 0..f.n[0] as isize {
                        e += 0.5 * f.at(i, j, k).powi(2) * dv;
                    }
                }
            }
        }
        e
    }

    /// Velocity interpolated at `p` = (x, y, z) (m), trilinear on each component's own nodes.
    pub fn velocity_at(&self, p: [Real; 3]) -> [Real; 3] {
        let mut out = [0.0; 3];
        for (c, o) in out.iter_mut().enumerate() {
            *o = self.sample(&self.vel[c], Some(c), p);
        }
        out
    }

    /// Trilinear interpolation of a field whose nodes sit on the faces of axis `face` (or at the
    /// centres), clamped to the box.
    fn sample(&self, f: &Field3, face: Option<usize>, p: [Real; 3]) -> Real {
        let mut base = [0isize; 3];
        let mut frac = [0.0; 3];
        for a in 0..3 {
            let h = self.grid.size[a];
            let offset = if face == Some(a) { 0.0 } else { 0.5 };
            let s = p[a] / h - offset;
            let lo = if a == 1 && self.grid.periodic_y {
                s.floor()
            } else {
                s.floor().clamp(0.0, (f.n[a] - 2) as Real)
            };
            base[a] = lo as isize;
            frac[a] = (s - lo).clamp(0.0, 1.0);
        }
        let mut v = 0.0;
        for dz in 0..2 {
            for dy in 0..2 {
                for dx in 0..2 {
                    let w = (if dx == 1 { frac[0] } else { 1.0 - frac[0] })
                        * (if dy == 1 { frac[1] } else { 1.0 - frac[1] })
                        * (if dz == 1 { frac[2] } else { 1.0 - frac[2] });
                    let mut j = base[1] + dy;
                    if self.grid.periodic_y {
                        j = j.rem_euclid(f.n[1] as isize);
                    }
                    v += w * f.at(base[0] + dx, j, base[2] + dz);
                }
            }
        }
        v
    }
}

/// Fills the ghosts of one field: `component` is the velocity component it holds (`None` for a
/// centred scalar, mirrored with zero gradient).
fn fill_field(f: &mut Field3, component: Option<usize>, walls: &Walls3, periodic_y: bool) {
    let n = f.n;
    let g = G3 as isize;
    for a in 0..3 {
        // Over the full extent of the axes already filled (so that edges and corners agree).
        let range = |b: usize| -> (isize, isize) {
            if b < a {
                (-g, n[b] as isize + g)
            } else {
                (0, n[b] as isize)
            }
        };
        let others: Vec<usize> = (0..3).filter(|&b| b != a).collect();
        let (r1, r2) = (range(others[0]), range(others[1]));
        let na = n[a] as isize;
        let wall = walls.along(a);
        for p in r1.0..r1.1 {
            for q in r2.0..r2.1 {
                let stride = f.stride;
                let idx = |t: isize| {
                    let mut at = [0isize; 3];
                    at[a] = t;
                    at[others[0]] = p;
                    at[others[1]] = q;
                    (0..3)
                        .map(|d| (at[d] + g) as usize * stride[d])
                        .sum::<usize>()
                };
                for m in 1..=g {
                    let (lo, hi) = if a == 1 && periodic_y {
                        (f.data[idx(na - m)], f.data[idx(m - 1)])
                    } else if component == Some(a) {
                        // The normal component: zero on the wall node, odd about it.
                        (-f.data[idx(m)], -f.data[idx(na - 1 - m)])
                    } else if let Some(c) = component {
                        // A tangential component: the wall's condition about the wall between
                        // node 0 and ghost −1.
                        let moving = |w: Wall| match w {
                            Wall::Moving(s) if moving_component(a) == c => Wall::Moving(s),
                            Wall::Moving(_) => Wall::NoSlip,
                            other => other,
                        };
                        (
                            moving(wall[0]).ghost(f.data[idx(m - 1)]),
                            moving(wall[1]).ghost(f.data[idx(na - m)]),
                        )
                    } else {
                        (f.data[idx(m - 1)], f.data[idx(na - m)])
                    };
                    let (il, ih) = (idx(-m), idx(na - 1 + m));
                    f.data[il] = lo;
                    f.data[ih] = hi;
                }
                if component == Some(a) && !(a == 1 && periodic_y) {
                    let (i0, i1) = (idx(0), idx(na - 1));
                    f.data[i0] = 0.0;
                    f.data[i1] = 0.0;
                }
            }
        }
    }
}

/// The velocity component a moving wall normal to `axis` drives: x on the walls normal to y and z,
/// z on those normal to x.
fn moving_component(axis: usize) -> usize {
    if axis == 0 {
        2
    } else {
        0
    }
}
