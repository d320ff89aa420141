//! The MAC-method fluid solver (docs/model.md §2; Harlow & Welch 1965; projection after Chorin 1968).
//!
//! Equations (Boussinesq, 2D, z up):
//!
//!   ∂u/∂t + (u·∇)u = −∇p/ρw + ν∇²u + ((ρ − ρw)/ρw) g + a,   ∇·u = 0,   g = (0, −g),
//!
//! with ρ a density field (from the grains, or advected as a scalar in the lock exchange) and `a` an
//! optional acceleration field (momentum coupling, or a uniform drive). Staggering in [`grid`].
//!
//! One step of Δt is the sequence of named stages of [`FluidWorld::step`]:
//! 1. [`FluidWorld::fill_ghosts`]: boundary conditions into the ghost layers — walls are impermeable;
//!    tangentially no-slip (ghost = 2 U_wall − inner value, U_wall the wall's tangential speed),
//!    free-slip (ghost = inner value), or periodic in x;
//! 2. [`FluidWorld::momentum`]: u* = uⁿ + Δt (−A(uⁿ) + ν L(uⁿ) + f), A the advection in flux form with
//!    van Leer's TVD reconstruction (second order away from extrema, `Advection::Upwind` first order),
//!    L the five-point Laplacian, f the buoyancy and applied accelerations;
//! 3. [`FluidWorld::advect_density`] (scalar mode only): ρ advected with the same TVD fluxes by uⁿ;
//! 4. [`FluidWorld::project`]: L ψ = ∇·u*/Δt by [`pressure`] (relative residual ≤ tolerance: the direct
//!    cosine-transform solve of [`direct`] where it applies, walls all round and few cells along z,
//!    otherwise MGPCG),
//!    uⁿ⁺¹ = u* − Δt ∇ψ, so that the discrete divergence vanishes to the solver tolerance; p = ρw ψ.
//!
//! Time step ([`FluidWorld::stable_dt`]): Δt ≤ CFL · min(Δx/|u|max, Δz/|w|max) and the explicit
//! viscous limit Δt ≤ 1/(2ν(1/Δx² + 1/Δz²)) (with a safety factor 0.8).

pub mod column;
pub mod direct;
pub mod grid;
pub mod pressure;
pub mod setups;
pub mod three;

use crate::math::Real;
use grid::{Field, Location, MacGrid, GHOST};
use pressure::{PressureError, PressureSolver, SolveStats};
use serde::{Deserialize, Serialize};

/// Errors of the fluid solver.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FluidError {
    /// A parameter is out of range.
    #[error("fluid parameter `{name}` = {value}: {allowed}")]
    Invalid {
        /// The fluid parameter (scenario key without `fluid.`).
        name: &'static str,
        /// Its value as set.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// Pressure solver failure.
    #[error(transparent)]
    Pressure(#[from] PressureError),
    /// A non-finite value appeared.
    #[error("fluid step {step}: non-finite {field} at cell (i = {i}, j = {j})")]
    NonFinite {
        /// Step index.
        step: u64,
        /// Which field.
        field: &'static str,
        /// Column.
        i: usize,
        /// Row.
        j: usize,
    },
}

/// Tangential condition of a wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wall {
    /// No slip at rest.
    NoSlip,
    /// No shear stress.
    FreeSlip,
    /// No slip, the wall moving tangentially at this speed (m/s; along +x for floor and lid, +z for
    /// side walls).
    Moving(Real),
}

impl Wall {
    /// Ghost value for the tangential component next to this wall.
    #[inline(always)]
    pub(crate) fn ghost(self, inner: Real) -> Real {
        match self {
            Wall::NoSlip => -inner,
            Wall::FreeSlip => inner,
            Wall::Moving(s) => 2.0 * s - inner,
        }
    }
}

/// The four sides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Boundaries {
    /// x = 0 (ignored when periodic).
    pub left: Wall,
    /// x = W (ignored when periodic).
    pub right: Wall,
    /// z = 0.
    pub bottom: Wall,
    /// z = H.
    pub top: Wall,
    /// Periodic in x.
    pub periodic_x: bool,
}

impl Boundaries {
    /// The barge-dump tank: no-slip floor and sides, free-slip rigid lid (docs/model.md §2.2).
    pub fn tank() -> Self {
        Self {
            left: Wall::NoSlip,
            right: Wall::NoSlip,
            bottom: Wall::NoSlip,
            top: Wall::FreeSlip,
            periodic_x: false,
        }
    }
}

/// Advection scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Advection {
    /// Van Leer TVD reconstruction (second order away from extrema).
    #[default]
    VanLeer,
    /// First-order donor cell.
    Upwind,
}

impl Advection {
    /// Van Leer's scheme when `van_leer`, else upwind (for the loops compiled once per scheme).
    #[inline(always)]
    pub(crate) const fn chosen(van_leer: bool) -> Self {
        if van_leer {
            Advection::VanLeer
        } else {
            Advection::Upwind
        }
    }
}

/// Physical and numerical parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidParameters {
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
    /// Pressure solver relative residual.
    pub tolerance: Real,
    /// Uniform applied acceleration (m/s²), x and z.
    pub acceleration: (Real, Real),
    /// Advect the density field as a scalar (lock exchange) instead of taking it from grains.
    pub advect_density: bool,
}

impl Default for FluidParameters {
    fn default() -> Self {
        Self {
            viscosity: 1.004e-6,
            density: 998.2,
            gravity: 9.81,
            cfl: 0.5,
            advection: Advection::VanLeer,
            tolerance: 1e-10,
            acceleration: (0.0, 0.0),
            advect_density: false,
        }
    }
}

/// The constants of the momentum update.
struct Coefficients {
    dt: Real,
    idx: Real,
    idz: Real,
    idx2: Real,
    idz2: Real,
    nu: Real,
}

/// A velocity component's neighbours along a row: the same `n` nodes shifted by −2..2 along x and
/// the rows −2..2 along z.
struct Stencil<'a> {
    west2: &'a [Real],
    west: &'a [Real],
    centre: &'a [Real],
    east: &'a [Real],
    east2: &'a [Real],
    south2: &'a [Real],
    south: &'a [Real],
    north: &'a [Real],
    north2: &'a [Real],
}

impl<'a> Stencil<'a> {
    /// The stencil of the `n` nodes from index `lo` of row `j` of `f`.
    #[inline(always)]
    fn of(f: &'a Field, j: usize, lo: isize, n: usize) -> Self {
        let q0 = row(f, j, 0);
        let along = |dj: isize| nodes(row(f, j, dj), lo, n);
        Self {
            west2: nodes(q0, lo - 2, n),
            west: nodes(q0, lo - 1, n),
            centre: nodes(q0, lo, n),
            east: nodes(q0, lo + 1, n),
            east2: nodes(q0, lo + 2, n),
            south2: along(-2),
            south: along(-1),
            north: along(1),
            north2: along(2),
        }
    }
}

/// The other component at the four corners, for the flux across: `(a + b)/2` on the far side,
/// `(c + d)/2` on the near side (north and south for u, east and west for w).
struct Across<'a> {
    a: &'a [Real],
    b: &'a [Real],
    c: &'a [Real],
    d: &'a [Real],
}

/// The provisional velocity of one row of `n = out.len()` nodes: `q + Δt(−adv + ν lap + f)` with
/// the advective fluxes along the row from the component itself and those across it advected by
/// the other component (`ALONG_X`: u, whose own flux is along x; else w, whose own is along z),
/// the limiter applied to every face. The terms and their order are those of the cell-by-cell
/// form; only the loop is written so that it has no bounds checks and no branches.
#[inline(always)]
fn momentum_row<const VAN_LEER: bool, const ALONG_X: bool>(
    k: &Coefficients,
    st: &Stencil<'_>,
    across: &Across<'_>,
    forcing: impl Fn(usize) -> Real,
    out: &mut [Real],
) {
    let n = out.len();
    let scheme = Advection::chosen(VAN_LEER);
    let (w2, w1, c0, e1, e2) = (
        &st.west2[..n],
        &st.west[..n],
        &st.centre[..n],
        &st.east[..n],
        &st.east2[..n],
    );
    let (s2, s1, n1, n2) = (
        &st.south2[..n],
        &st.south[..n],
        &st.north[..n],
        &st.north2[..n],
    );
    let (aa, ab, ac, ad) = (
        &across.a[..n],
        &across.b[..n],
        &across.c[..n],
        &across.d[..n],
    );
    for t in 0..n {
        let q = c0[t];
        // The advecting velocities at the faces i ± ½ and j ± ½: the component's own average
        // along its direction, the other component's across it.
        let (own_far, own_near) = if ALONG_X {
            (0.5 * (q + e1[t]), 0.5 * (w1[t] + q))
        } else {
            (0.5 * (q + n1[t]), 0.5 * (s1[t] + q))
        };
        let (other_far, other_near) = (0.5 * (aa[t] + ab[t]), 0.5 * (ac[t] + ad[t]));
        let ((a_e, a_w), (a_n, a_s)) = if ALONG_X {
            ((own_far, own_near), (other_far, other_near))
        } else {
            ((other_far, other_near), (own_far, own_near))
        };
        let fe = a_e * face_value(scheme, w1[t], q, e1[t], e2[t], a_e);
        let fw = a_w * face_value(scheme, w2[t], w1[t], q, e1[t], a_w);
        let f_n = a_n * face_value(scheme, s1[t], q, n1[t], n2[t], a_n);
        let f_s = a_s * face_value(scheme, s2[t], s1[t], q, n1[t], a_s);
        let adv = (fe - fw) * k.idx + (f_n - f_s) * k.idz;
        let lap = (e1[t] - 2.0 * q + w1[t]) * k.idx2 + (n1[t] - 2.0 * q + s1[t]) * k.idz2;
        let f = forcing(t);
        out[t] = q + k.dt * (-adv + k.nu * lap + f);
    }
}

/// The discrete divergence `(u_{i+1} − u_i)/Δx + (w_{j+1} − w_j)/Δz` of each cell, row-major,
/// passed through `map` into `out`, row by row on slices.
#[inline(always)]
fn divergence_into(
    grid: &MacGrid,
    u: &Field,
    w: &Field,
    map: impl Fn(Real) -> Real,
    out: &mut [Real],
) {
    let (nx, nz) = (grid.nx, grid.nz);
    let (idx, idz) = (1.0 / grid.dx, 1.0 / grid.dz);
    for j in 0..nz {
        let ur = nodes(row(u, j, 0), GHOST as isize, nx + 1);
        let (wn, ws) = (
            nodes(row(w, j, 1), GHOST as isize, nx),
            nodes(row(w, j, 0), GHOST as isize, nx),
        );
        let o = &mut out[j * nx..(j + 1) * nx];
        for i in 0..nx {
            let d = (ur[i + 1] - ur[i]) * idx + (wn[i] - ws[i]) * idz;
            o[i] = map(d);
        }
    }
}

/// The `n` nodes of a row from index `from`.
#[inline(always)]
fn nodes(r: &[Real], from: isize, n: usize) -> &[Real] {
    &r[from as usize..][..n]
}

/// Row `j + dj` of a field, ghosts included: node i is at index i + GHOST.
#[inline(always)]
fn row(f: &Field, j: usize, dj: isize) -> &[Real] {
    let k = f.idx(-(GHOST as isize), j as isize + dj);
    &f.data[k..k + f.stride]
}

/// Van Leer TVD face value for velocity `a` across nodes q_{k−1}, q_k, q_{k+1}, q_{k+2}
/// (face between k and k+1): the upwind value plus the harmonic-mean limited slope.
#[inline(always)]
fn van_leer(qm: Real, q0: Real, qp: Real, qpp: Real, a: Real) -> Real {
    // Both sides computed and chosen by selects, not branches (the same operations on the chosen
    // values, so the same bits as choosing first).
    let forward = a >= 0.0;
    let up = if forward { q0 } else { qp };
    let d1 = if forward { q0 - qm } else { qp - qpp };
    let d2 = if forward { qp - q0 } else { q0 - qp };
    let pr = d1 * d2;
    let limited = up + pr / (d1 + d2);
    if pr > 0.0 {
        limited
    } else {
        up
    }
}

#[inline(always)]
pub(crate) fn face_value(
    scheme: Advection,
    qm: Real,
    q0: Real,
    qp: Real,
    qpp: Real,
    a: Real,
) -> Real {
    match scheme {
        Advection::VanLeer => van_leer(qm, q0, qp, qpp, a),
        Advection::Upwind => {
            if a >= 0.0 {
                q0
            } else {
                qp
            }
        }
    }
}

/// Report of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// Step taken (s).
    pub dt: Real,
    /// Pressure solve.
    pub pressure: SolveStats,
}

/// What a fluid carries from one step to the next, for a checkpoint: its arrays by name, time and
/// step. In 2D ([`FluidWorld::state`]) u, w, ρ, the applied accelerations, the two predictor
/// fields (the projection swaps them with u and w, so their ghosts are read again), the kinematic
/// pressure of the last solve (the next solve starts from it) and the right-hand side; in 3D
/// ([`three::Fluid3::state`]) u, v, w, ρ, the accelerations and ψ. Grids, parameters, boundaries
/// and the pressure solver's factors are rebuilt from the scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FluidState {
    /// The arrays (node values with their ghosts), in the order of the fluid's names for them.
    pub arrays: Vec<Vec<Real>>,
    /// Simulated time (s).
    pub time: Real,
    /// Steps taken.
    pub step: u64,
}

impl FluidState {
    /// Moves the arrays into `targets` (named `names`, in the same order), after checking that
    /// there are as many and each has the target's length; returns time and step.
    pub(crate) fn put_into(
        self,
        names: &[&str],
        targets: Vec<&mut Vec<Real>>,
    ) -> Result<(Real, u64), String> {
        if self.arrays.len() != targets.len() {
            return Err(format!(
                "{} fluid arrays, expected {} ({})",
                self.arrays.len(),
                targets.len(),
                names.join(", ")
            ));
        }
        for ((t, a), name) in targets.iter().zip(&self.arrays).zip(names) {
            if t.len() != a.len() {
                return Err(format!(
                    "fluid array `{name}` holds {} values, the grid {}",
                    a.len(),
                    t.len()
                ));
            }
        }
        for (t, a) in targets.into_iter().zip(self.arrays) {
            *t = a;
        }
        Ok((self.time, self.step))
    }
}

/// The fluid façade.
#[derive(Debug, Clone)]
pub struct FluidWorld {
    /// Geometry.
    pub grid: MacGrid,
    /// Parameters.
    pub params: FluidParameters,
    /// Boundary conditions.
    pub bounds: Boundaries,
    /// Horizontal velocity on u faces (m/s).
    pub u: Field,
    /// Vertical velocity on w faces (m/s).
    pub w: Field,
    /// Density at cell centres (kg/m³).
    pub rho: Field,
    /// Kinematic pressure ψ = p/ρw at cell centres (m²/s²), row-major without ghosts.
    pub psi: Vec<Real>,
    /// Applied acceleration on u faces (m/s²), e.g. the momentum-coupling reaction.
    pub force_u: Field,
    /// Applied acceleration on w faces (m/s²).
    pub force_w: Field,
    solver: PressureSolver,
    u_star: Field,
    w_star: Field,
    rhs: Vec<Real>,
    time: Real,
    step: u64,
}

impl FluidWorld {
    /// A fluid at rest with uniform density ρw.
    pub fn new(
        grid: MacGrid,
        params: FluidParameters,
        bounds: Boundaries,
    ) -> Result<Self, FluidError> {
        let check = |name: &'static str, v: Real, ok: bool, allowed: &'static str| {
            if ok && v.is_finite() {
                Ok(())
            } else {
                Err(FluidError::Invalid {
                    name,
                    value: v.to_string(),
                    allowed,
                })
            }
        };
        check("dx", grid.dx, grid.dx > 0.0, "must be positive")?;
        check("dz", grid.dz, grid.dz > 0.0, "must be positive")?;
        check(
            "viscosity",
            params.viscosity,
            params.viscosity > 0.0,
            "must be positive",
        )?;
        check(
            "density",
            params.density,
            params.density > 0.0,
            "must be positive",
        )?;
        check(
            "cfl",
            params.cfl,
            params.cfl > 0.0 && params.cfl <= 1.0,
            "must lie in (0, 1]",
        )?;
        check(
            "tolerance",
            params.tolerance,
            params.tolerance > 0.0 && params.tolerance < 1.0,
            "must lie in (0, 1)",
        )?;
        let solver =
            PressureSolver::new(grid.nx, grid.nz, grid.dx, grid.dz, bounds.periodic_x, None)?;
        let mut rho = grid.field(Location::Cell);
        rho.data.iter_mut().for_each(|v| *v = params.density);
        let mut solver = solver;
        solver.tolerance = params.tolerance;
        Ok(Self {
            grid,
            params,
            bounds,
            u: grid.field(Location::UFace),
            w: grid.field(Location::WFace),
            rho,
            psi: vec![0.0; grid.nx * grid.nz],
            force_u: grid.field(Location::UFace),
            force_w: grid.field(Location::WFace),
            solver,
            u_star: grid.field(Location::UFace),
            w_star: grid.field(Location::WFace),
            rhs: vec![0.0; grid.nx * grid.nz],
            time: 0.0,
            step: 0,
        })
    }

    /// The names of [`FluidWorld::state`]'s arrays, in order.
    const STATE: [&'static str; 9] = [
        "u", "w", "rho", "force_u", "force_w", "u_star", "w_star", "psi", "rhs",
    ];

    /// Everything a later step reads of this fluid ([`FluidState`]), for a checkpoint.
    pub fn state(&self) -> FluidState {
        let fields = [
            &self.u,
            &self.w,
            &self.rho,
            &self.force_u,
            &self.force_w,
            &self.u_star,
            &self.w_star,
        ];
        let mut arrays: Vec<Vec<Real>> = fields.iter().map(|f| f.data.clone()).collect();
        arrays.extend([self.psi.clone(), self.rhs.clone()]);
        FluidState {
            arrays,
            time: self.time,
            step: self.step,
        }
    }

    /// Puts back a [`FluidWorld::state`] of a fluid built the same way (same grid); refuses one of
    /// other sizes, naming the array.
    pub fn restore(&mut self, st: FluidState) -> Result<(), String> {
        let fields = [
            &mut self.u,
            &mut self.w,
            &mut self.rho,
            &mut self.force_u,
            &mut self.force_w,
            &mut self.u_star,
            &mut self.w_star,
        ];
        let mut targets: Vec<&mut Vec<Real>> = fields.into_iter().map(|f| &mut f.data).collect();
        targets.extend([&mut self.psi, &mut self.rhs]);
        (self.time, self.step) = st.put_into(&Self::STATE, targets)?;
        Ok(())
    }

    /// Simulated time (s).
    pub fn time(&self) -> Real {
        self.time
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Whether the pressure solves start with the direct solve ([`direct`]; otherwise MGPCG alone).
    pub fn pressure_direct(&self) -> bool {
        self.solver.is_direct()
    }

    /// Drops the direct solve: MGPCG alone from now on (for comparing the two).
    pub fn use_multigrid_only(&mut self) {
        self.solver = self.solver.clone().without_direct();
    }

    /// Multigrid levels of the pressure solver.
    pub fn multigrid_depth(&self) -> usize {
        self.solver.depth()
    }

    /// Cells of the pressure solver's coarsest level (solved directly).
    pub fn coarsest_cells(&self) -> (usize, usize) {
        self.solver.coarsest_cells()
    }

    /// Largest stable step for the current velocities (s); `None` limit if the fluid is at rest and
    /// inviscid limits do not apply.
    pub fn stable_dt(&self) -> Real {
        let g = &self.grid;
        let umax = self.u.max_abs();
        let wmax = self.w.max_abs();
        let mut dt =
            0.8 / (2.0 * self.params.viscosity * (1.0 / (g.dx * g.dx) + 1.0 / (g.dz * g.dz)));
        if umax > 0.0 {
            dt = dt.min(self.params.cfl * g.dx / umax);
        }
        if wmax > 0.0 {
            dt = dt.min(self.params.cfl * g.dz / wmax);
        }
        dt
    }

    /// Advances by `dt`.
    pub fn step(&mut self, dt: Real) -> Result<StepReport, FluidError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(FluidError::Invalid {
                name: "dt",
                value: dt.to_string(),
                allowed: "must be positive and finite",
            });
        }
        self.check_finite()?;
        self.fill_ghosts();
        self.momentum(dt);
        if self.params.advect_density {
            self.advect_density(dt);
        }
        let stats = self.project(dt)?;
        self.step += 1;
        self.time += dt;
        self.check_finite()?;
        Ok(StepReport {
            dt,
            pressure: stats,
        })
    }

    fn check_finite(&self) -> Result<(), FluidError> {
        let fields = [
            ("u", &self.u),
            ("w", &self.w),
            ("density", &self.rho),
            ("force_u", &self.force_u),
            ("force_w", &self.force_w),
        ];
        for (name, f) in fields {
            if let Some((i, j)) = f.first_non_finite() {
                return Err(FluidError::NonFinite {
                    step: self.step,
                    field: name,
                    i,
                    j,
                });
            }
        }
        Ok(())
    }

    /// Stage 1: boundary conditions into the ghost layers of u, w and ρ.
    pub fn fill_ghosts(&mut self) {
        let b = self.bounds;
        let (nx, nz) = (self.grid.nx as isize, self.grid.nz as isize);
        let gh = grid::GHOST as isize;
        // u: normal to the side walls, tangential to floor and lid.
        let u = &mut self.u;
        for j in 0..nz {
            if b.periodic_x {
                let v0 = u.at(0, j);
                u.set(nx, j, v0);
                for k in 1..=gh {
                    let a = u.at(nx - k, j);
                    let c = u.at(k, j);
                    u.set(-k, j, a);
                    u.set(nx + k, j, c);
                }
            } else {
                u.set(0, j, 0.0);
                u.set(nx, j, 0.0);
                for k in 1..=gh {
                    let a = -u.at(k, j);
                    let c = -u.at(nx - k, j);
                    u.set(-k, j, a);
                    u.set(nx + k, j, c);
                }
            }
        }
        for i in -gh..=nx + gh {
            for k in 1..=gh {
                let a = b.bottom.ghost(u.at(i, k - 1));
                let c = b.top.ghost(u.at(i, nz - k));
                u.set(i, -k, a);
                u.set(i, nz - 1 + k, c);
            }
        }
        // w: normal to floor and lid, tangential to the side walls.
        let w = &mut self.w;
        for i in 0..nx {
            w.set(i, 0, 0.0);
            w.set(i, nz, 0.0);
            for k in 1..=gh {
                let a = -w.at(i, k);
                let c = -w.at(i, nz - k);
                w.set(i, -k, a);
                w.set(i, nz + k, c);
            }
        }
        for j in -gh..=nz + gh {
            for k in 1..=gh {
                if b.periodic_x {
                    let a = w.at(nx - k, j);
                    let c = w.at(k - 1, j);
                    w.set(-k, j, a);
                    w.set(nx - 1 + k, j, c);
                } else {
                    let a = b.left.ghost(w.at(k - 1, j));
                    let c = b.right.ghost(w.at(nx - k, j));
                    w.set(-k, j, a);
                    w.set(nx - 1 + k, j, c);
                }
            }
        }
        // ρ: zero gradient at walls, periodic wrap.
        let r = &mut self.rho;
        for j in 0..nz {
            for k in 1..=gh {
                let (a, c) = if b.periodic_x {
                    (r.at(nx - k, j), r.at(k - 1, j))
                } else {
                    (r.at(k - 1, j), r.at(nx - k, j))
                };
                r.set(-k, j, a);
                r.set(nx - 1 + k, j, c);
            }
        }
        for i in -gh..nx + gh {
            for k in 1..=gh {
                let a = r.at(i, k - 1);
                let c = r.at(i, nz - k);
                r.set(i, -k, a);
                r.set(i, nz - 1 + k, c);
            }
        }
    }

    /// Stage 2: the provisional velocity u* (advection, diffusion, buoyancy, applied forces).
    ///
    /// Row by row on slices of the fields, the advection scheme chosen once per call, so that the
    /// loops carry no bounds checks and no branches (the limiter's choices are selects) and the
    /// compiler vectorises them; compiled a second time for AVX2 and chosen at run time where the
    /// processor has it. Either way the same IEEE operations in the same order (Rust never fuses
    /// a multiply and an add on its own): the same bits.
    pub fn momentum(&mut self, dt: Real) {
        let van_leer = self.params.advection == Advection::VanLeer;
        #[cfg(target_arch = "x86_64")]
        if crate::work::avx2(true) {
            // SAFETY: `work::avx2` returned true: the processor has AVX2, which the functions are
            // compiled for.
            unsafe {
                if van_leer {
                    self.momentum_avx2::<true>(dt)
                } else {
                    self.momentum_avx2::<false>(dt)
                }
            }
            return;
        }
        if van_leer {
            self.momentum_with::<true>(dt)
        } else {
            self.momentum_with::<false>(dt)
        }
    }

    /// [`FluidWorld::momentum_with`] with AVX2 enabled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn momentum_avx2<const VAN_LEER: bool>(&mut self, dt: Real) {
        self.momentum_with::<VAN_LEER>(dt)
    }

    /// [`FluidWorld::momentum`] with van Leer's scheme (`VAN_LEER`) or first-order upwind.
    #[inline(always)]
    fn momentum_with<const VAN_LEER: bool>(&mut self, dt: Real) {
        let (nx, nz) = (self.grid.nx, self.grid.nz);
        let (dx, dz) = (self.grid.dx, self.grid.dz);
        let (idx, idz) = (1.0 / dx, 1.0 / dz);
        let (idx2, idz2) = (idx * idx, idz * idz);
        let nu = self.params.viscosity;
        let (ax, az) = self.params.acceleration;
        let (u, w) = (&self.u, &self.w);
        // u faces: interior ones (all when periodic).
        let (i0, i1) = if self.bounds.periodic_x {
            (0, nx)
        } else {
            (1, nx)
        };
        let k = Coefficients {
            dt,
            idx,
            idz,
            idx2,
            idz2,
            nu,
        };
        let us = &mut self.u_star;
        us.data.iter_mut().for_each(|v| *v = 0.0);
        let (lo, n) = ((i0 + GHOST) as isize, i1 - i0);
        let cut = |r, off| nodes(r, lo + off, n);
        for j in 0..nz {
            let (wn, ws) = (row(w, j, 1), row(w, j, 0));
            let st = Stencil::of(u, j, lo, n);
            // u is advected across z by w averaged over the two cells at the corners j ± ½.
            let across = Across {
                a: cut(wn, -1),
                b: cut(wn, 0),
                c: cut(ws, -1),
                d: cut(ws, 0),
            };
            let fu = cut(row(&self.force_u, j, 0), 0);
            let o = us.idx(-(GHOST as isize), j as isize);
            let out = &mut us.data[o + lo as usize..][..n];
            momentum_row::<VAN_LEER, true>(&k, &st, &across, |t| ax + fu[t], out);
        }
        if self.bounds.periodic_x {
            for j in 0..nz as isize {
                let v = us.at(0, j);
                us.set(nx as isize, j, v);
            }
        }
        // w faces: interior rows j = 1..nz−1.
        let g = self.params.gravity;
        let rw = self.params.density;
        let rho = &self.rho;
        let w_star = &mut self.w_star;
        w_star.data.iter_mut().for_each(|v| *v = 0.0);
        let (lo, n) = (GHOST as isize, nx);
        let cut = |r, off| nodes(r, lo + off, n);
        for j in 1..nz {
            let (u0, u_south) = (row(u, j, 0), row(u, j, -1));
            let st = Stencil::of(w, j, lo, n);
            // w is advected across x by u averaged over the two cells at the corners i ± ½.
            let across = Across {
                a: cut(u_south, 1),
                b: cut(u0, 1),
                c: cut(u_south, 0),
                d: cut(u0, 0),
            };
            let (r0, rs) = (cut(row(rho, j, 0), 0), cut(row(rho, j, -1), 0));
            let fw = cut(row(&self.force_w, j, 0), 0);
            let o = w_star.idx(-(GHOST as isize), j as isize);
            let out = &mut w_star.data[o + lo as usize..][..n];
            let forcing = |t: usize| {
                let rho_face = 0.5 * (rs[t] + r0[t]);
                let buoy = -g * (rho_face - rw) / rw;
                az + buoy + fw[t]
            };
            momentum_row::<VAN_LEER, false>(&k, &st, &across, forcing, out);
        }
    }

    /// Stage 3 (scalar mode): advects ρ with uⁿ by the same TVD fluxes (conservative form).
    pub fn advect_density(&mut self, dt: Real) {
        let (nx, nz) = (self.grid.nx as isize, self.grid.nz as isize);
        let (idx, idz) = (1.0 / self.grid.dx, 1.0 / self.grid.dz);
        let sch = self.params.advection;
        let r = &self.rho;
        let mut out = r.clone();
        for j in 0..nz {
            for i in 0..nx {
                let q = |di: isize, dj: isize| r.at(i + di, j + dj);
                let a_e = self.u.at(i + 1, j);
                let a_w = self.u.at(i, j);
                let a_n = self.w.at(i, j + 1);
                let a_s = self.w.at(i, j);
                let f_e = a_e * face_value(sch, q(-1, 0), q(0, 0), q(1, 0), q(2, 0), a_e);
                let f_w = a_w * face_value(sch, q(-2, 0), q(-1, 0), q(0, 0), q(1, 0), a_w);
                let f_n = a_n * face_value(sch, q(0, -1), q(0, 0), q(0, 1), q(0, 2), a_n);
                let f_s = a_s * face_value(sch, q(0, -2), q(0, -1), q(0, 0), q(0, 1), a_s);
                out.set(i, j, q(0, 0) - dt * ((f_e - f_w) * idx + (f_n - f_s) * idz));
            }
        }
        self.rho = out;
    }

    /// Discrete divergence of (u, w) at each cell, row-major (1/s).
    pub fn divergence_of(&self, u: &Field, w: &Field) -> Vec<Real> {
        let mut d = vec![0.0; self.grid.nx * self.grid.nz];
        divergence_into(&self.grid, u, w, |v| v, &mut d);
        d
    }

    /// Discrete divergence of the current velocity.
    pub fn divergence(&self) -> Vec<Real> {
        self.divergence_of(&self.u, &self.w)
    }

    /// Stage 4: pressure projection of u* onto divergence-free fields.
    pub fn project(&mut self, dt: Real) -> Result<SolveStats, FluidError> {
        let (nx, nz) = (self.grid.nx, self.grid.nz);
        let (idx, idz) = (1.0 / self.grid.dx, 1.0 / self.grid.dz);
        divergence_into(
            &self.grid,
            &self.u_star,
            &self.w_star,
            |d| -d / dt,
            &mut self.rhs,
        );
        self.solver.tolerance = self.params.tolerance;
        let stats = self.solver.solve(&mut self.rhs, &mut self.psi)?;
        let psi = &self.psi;
        std::mem::swap(&mut self.u, &mut self.u_star);
        std::mem::swap(&mut self.w, &mut self.w_star);
        let periodic = self.bounds.periodic_x;
        // Row slices (no bounds checks in the loops): u faces 1..nx of a row take the cells on
        // either side, w faces of row j the cells of rows j − 1 and j.
        for j in 0..nz {
            let p = &psi[j * nx..(j + 1) * nx];
            let o = self.u.idx(0, j as isize);
            let row = &mut self.u.data[o..o + nx + 1];
            if periodic {
                let g = (p[0] - p[nx - 1]) * idx;
                row[0] -= dt * g;
            }
            let (faces, east, west) = (&mut row[1..nx], &p[1..nx], &p[..nx - 1]);
            for ((v, e), w) in faces.iter_mut().zip(east).zip(west) {
                let g = (e - w) * idx;
                *v -= dt * g;
            }
            if periodic {
                row[nx] = row[0];
            }
        }
        for j in 1..nz {
            let (north, south) = (&psi[j * nx..(j + 1) * nx], &psi[(j - 1) * nx..j * nx]);
            let o = self.w.idx(0, j as isize);
            let faces = &mut self.w.data[o..o + nx];
            for ((v, n), s) in faces.iter_mut().zip(north).zip(south) {
                let g = (n - s) * idz;
                *v -= dt * g;
            }
        }
        Ok(stats)
    }

    /// Total kinetic energy per unit slab thickness, ½ ρw ∫ |u|² dA (J/m).
    pub fn kinetic_energy(&self) -> Real {
        let a = self.grid.dx * self.grid.dz;
        let mut e = 0.0;
        for j in 0..self.grid.nz as isize {
            for i in 0..self.grid.nx as isize {
                let uc = 0.5 * (self.u.at(i, j) + self.u.at(i + 1, j));
                let wc = 0.5 * (self.w.at(i, j) + self.w.at(i, j + 1));
                e += uc * uc + wc * wc;
            }
        }
        0.5 * self.params.density * e * a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn momentum_gives_the_same_bits_on_the_baseline_and_the_avx2_paths() {
        // Where the processor has no AVX2 both calls take the baseline path.
        for periodic_x in [false, true] {
            for advection in [Advection::VanLeer, Advection::Upwind] {
                let grid = MacGrid {
                    nx: 37,
                    nz: 23,
                    dx: 0.005,
                    dz: 0.004,
                };
                let bounds = Boundaries {
                    periodic_x,
                    ..Boundaries::tank()
                };
                let params = FluidParameters {
                    advection,
                    ..Default::default()
                };
                let mut f = FluidWorld::new(grid, params, bounds).unwrap();
                let mut rng = crate::rng::SplitMix64::new(7);
                for v in f.u.data.iter_mut().chain(f.w.data.iter_mut()) {
                    *v = rng.normal();
                }
                for v in f.rho.data.iter_mut() {
                    *v = 998.2 + 10.0 * rng.normal();
                }
                for v in f.force_u.data.iter_mut().chain(f.force_w.data.iter_mut()) {
                    *v = rng.normal();
                }
                f.fill_ghosts();
                let mut base = f.clone();
                f.momentum(1e-3);
                match advection {
                    Advection::VanLeer => base.momentum_with::<true>(1e-3),
                    Advection::Upwind => base.momentum_with::<false>(1e-3),
                }
                let same = |a: &Field, b: &Field| {
                    a.data
                        .iter()
                        .zip(&b.data)
                        .all(|(x, y)| x.to_bits() == y.to_bits())
                };
                let case = format!("periodic {periodic_x}, {advection:?}");
                assert!(same(&f.u_star, &base.u_star), "u*: {case}");
                assert!(same(&f.w_star, &base.w_star), "w*: {case}");
                // The update did something (a field of zeros would compare equal too).
                assert!(f.u_star.data.iter().any(|v| *v != 0.0), "{case}");
            }
        }
    }
}
