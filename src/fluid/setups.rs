//! Verification set-ups of the fluid solver on its own (docs/model.md §2.2): the lid-driven cavity,
//! the lock exchange, and plane Poiseuille flow in a periodic channel.

use super::grid::MacGrid;
use super::{Advection, Boundaries, FluidError, FluidParameters, FluidWorld, Wall};
use crate::math::Real;

/// Lid-driven unit cavity (L = 1 m, lid speed 1 m/s, ν = 1/Re) with `n` × `n` cells.
pub fn cavity(re: Real, n: usize) -> Result<FluidWorld, FluidError> {
    if !(re > 0.0 && re.is_finite()) {
        return Err(FluidError::Invalid {
            name: "reynolds",
            value: re.to_string(),
            allowed: "must be positive",
        });
    }
    let h = 1.0 / n as Real;
    let grid = MacGrid {
        nx: n,
        nz: n,
        dx: h,
        dz: h,
    };
    let params = FluidParameters {
        viscosity: 1.0 / re,
        density: 1.0,
        gravity: 0.0,
        cfl: 0.5,
        advection: Advection::VanLeer,
        tolerance: 1e-10,
        acceleration: (0.0, 0.0),
        advect_density: false,
    };
    let b = Boundaries {
        left: Wall::NoSlip,
        right: Wall::NoSlip,
        bottom: Wall::NoSlip,
        top: Wall::Moving(1.0),
        periodic_x: false,
    };
    FluidWorld::new(grid, params, b)
}

/// A sampled profile: (coordinate, value) pairs in increasing coordinate.
pub type Profile = Vec<(Real, Real)>;

/// Centre-line profiles of a cavity: (z, u) on x = ½ and (x, w) on z = ½, walls included.
pub fn cavity_centrelines(f: &FluidWorld) -> (Profile, Profile) {
    let g = f.grid;
    let (nx, nz) = (g.nx as isize, g.nz as isize);
    let lid = match f.bounds.top {
        Wall::Moving(s) => s,
        _ => 0.0,
    };
    let mut u = vec![(0.0, 0.0)];
    // u faces at x = ½ exist when nx is even; otherwise average the two nearest.
    for j in 0..nz {
        let v = if nx % 2 == 0 {
            f.u.at(nx / 2, j)
        } else {
            0.5 * (f.u.at(nx / 2, j) + f.u.at(nx / 2 + 1, j))
        };
        u.push(((j as Real + 0.5) * g.dz, v));
    }
    u.push((g.height(), lid));
    let mut w = vec![(0.0, 0.0)];
    for i in 0..nx {
        let v = if nz % 2 == 0 {
            f.w.at(i, nz / 2)
        } else {
            0.5 * (f.w.at(i, nz / 2) + f.w.at(i, nz / 2 + 1))
        };
        w.push(((i as Real + 0.5) * g.dx, v));
    }
    w.push((g.width(), 0.0));
    (u, w)
}

/// Linear interpolation in a sorted table of (x, y).
pub fn interpolate(table: &[(Real, Real)], x: Real) -> Real {
    if x <= table[0].0 {
        return table[0].1;
    }
    for k in 1..table.len() {
        if x <= table[k].0 {
            let (x0, y0) = table[k - 1];
            let (x1, y1) = table[k];
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0);
        }
    }
    table[table.len() - 1].1
}

/// Runs a cavity to `end` with the lid CFL number `cfl` (Δt = cfl Δx / U, capped by stability).
pub fn run_cavity(f: &mut FluidWorld, end: Real, cfl: Real) -> Result<(), FluidError> {
    let dt_lid = cfl * f.grid.dx;
    while f.time() < end - 1e-12 {
        let dt = dt_lid.min(f.stable_dt()).min(end - f.time());
        f.step(dt)?;
    }
    Ok(())
}

/// Lock exchange: a channel of `length` × `depth` with `nx` × `nz` cells, dense fluid
/// ρw (1 + `drho`) left of the gate at x = length/2, no-slip floor, free-slip lid and end walls.
pub fn lock_exchange(
    drho: Real,
    depth: Real,
    length: Real,
    nx: usize,
    nz: usize,
) -> Result<FluidWorld, FluidError> {
    if !(drho > 0.0 && drho < 1.0) {
        return Err(FluidError::Invalid {
            name: "density_difference",
            value: drho.to_string(),
            allowed: "relative density difference must lie in (0, 1)",
        });
    }
    if !(depth > 0.0 && length > 0.0) {
        return Err(FluidError::Invalid {
            name: "depth/length",
            value: format!("{depth}/{length}"),
            allowed: "must be positive",
        });
    }
    let grid = MacGrid {
        nx,
        nz,
        dx: length / nx as Real,
        dz: depth / nz as Real,
    };
    let params = FluidParameters {
        advect_density: true,
        ..FluidParameters::default()
    };
    let b = Boundaries {
        left: Wall::FreeSlip,
        right: Wall::FreeSlip,
        bottom: Wall::NoSlip,
        top: Wall::FreeSlip,
        periodic_x: false,
    };
    let mut f = FluidWorld::new(grid, params, b)?;
    let rw = f.params.density;
    f.rho.fill_with(|i, _| {
        if (i as Real + 0.5) * grid.dx < 0.5 * length {
            rw * (1.0 + drho)
        } else {
            rw
        }
    });
    Ok(f)
}

/// Position of the bottom front of the dense current: the farthest x (m) right of the gate where the
/// bottom row of cells holds at least half the density excess, interpolated between cells.
pub fn lock_front(f: &FluidWorld, drho: Real) -> Real {
    let rw = f.params.density;
    let half = rw * (1.0 + 0.5 * drho);
    let g = f.grid;
    let mut x = 0.0;
    for i in 0..g.nx as isize - 1 {
        let (a, b) = (f.rho.at(i, 0), f.rho.at(i + 1, 0));
        if a >= half && b < half {
            let t = (a - half) / (a - b);
            x = (i as Real + 0.5 + t) * g.dx;
        }
    }
    x - 0.5 * g.width()
}

/// Plane Poiseuille flow: a channel periodic in x, of height `h` with `nz` cells (and 4 columns),
/// no-slip floor and lid, driven by a uniform acceleration `gx`; steady u(z) = gx z (h − z)/(2ν).
pub fn poiseuille(h: Real, nz: usize, nu: Real, gx: Real) -> Result<FluidWorld, FluidError> {
    let dz = h / nz as Real;
    let grid = MacGrid {
        nx: 4,
        nz,
        dx: dz,
        dz,
    };
    let params = FluidParameters {
        viscosity: nu,
        density: 1.0,
        gravity: 0.0,
        acceleration: (gx, 0.0),
        ..FluidParameters::default()
    };
    let b = Boundaries {
        left: Wall::NoSlip,
        right: Wall::NoSlip,
        bottom: Wall::NoSlip,
        top: Wall::NoSlip,
        periodic_x: true,
    };
    FluidWorld::new(grid, params, b)
}

/// Runs a lock exchange to `end`; returns the bottom-front positions (time, x from the gate).
/// Δt is the stable step, capped at half a cell per buoyancy velocity sqrt(g′H) while the fluid is
/// still at rest.
pub fn run_lock_exchange(
    f: &mut FluidWorld,
    drho: Real,
    end: Real,
) -> Result<Vec<(Real, Real)>, FluidError> {
    let scale = (f.params.gravity * drho * f.grid.height()).sqrt();
    let mut front = vec![(f.time(), lock_front(f, drho))];
    while f.time() < end - 1e-12 {
        let dt = f
            .stable_dt()
            .min(0.5 * f.grid.dx.min(f.grid.dz) / scale)
            .min(end - f.time());
        f.step(dt)?;
        front.push((f.time(), lock_front(f, drho)));
    }
    Ok(front)
}

/// Front speed (m/s) over the constant-speed phase: after the front has travelled one depth and
/// before it comes within one depth of the end wall; `None` if it never got that far.
pub fn lock_front_speed(front: &[(Real, Real)], depth: Real, length: Real) -> Option<Real> {
    let pts: Vec<(Real, Real)> = front
        .iter()
        .copied()
        .filter(|p| p.1 > depth && p.1 < 0.5 * length - depth)
        .collect();
    crate::analysis::slope(&pts)
}
