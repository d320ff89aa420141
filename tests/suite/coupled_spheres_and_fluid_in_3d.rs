//! Contract (docs/model.md §2.4, §6): the in-process 3D momentum coupling gives the water exactly
//! the momentum the spheres lose to it. In a box periodic along y with free-slip walls nothing but
//! the coupling changes the water's y momentum, so spheres thrown along y through still water must
//! leave Σ m v_y + ρw Σ v ΔV where it started, to round-off, while the exchange itself is large; the
//! same holds in density mode with the horizontal drag reaction. In density mode a sphere loads the
//! water with the part of its submerged weight its contacts do not carry: all of it in free fall
//! (the mixture's excess mass is (ρs − ρw) V), none of it once resting on the floor.

use crate::common::*;
use dumpsim::cosim::side3::FluidSide3;
use dumpsim::cosim::three::Coupled3;
use dumpsim::coupling::drag::Medium;
use dumpsim::dem::contact_law::DampingCalibration;
use dumpsim::dem::spheres::{PeriodicY, SphereParameters, SphereSet, SphereWorld, Wall3};
use dumpsim::dem::wall::WallRole;
use dumpsim::fluid::three::{Fluid3, Fluid3Parameters, Grid3, Walls3};
use dumpsim::fluid::Wall;
use dumpsim::math::{vector3, Vector3};
use dumpsim::rng::SplitMix64;
use dumpsim::scenario::CouplingMode;

#[test]
fn water_gains_the_momentum_the_spheres_lose_to_it() {
    for (mode, drag) in [
        (CouplingMode::Momentum, false),
        (CouplingMode::Density, true),
    ] {
        thrown_through_still_water(mode, drag);
    }
}

fn thrown_through_still_water(mode: CouplingMode, density_drag: bool) {
    let grid = Grid3 {
        cells: [16, 8, 12],
        size: [0.005; 3],
        periodic_y: true,
    };
    let ly = 8.0 * 0.005;
    let walls = Walls3 {
        ends: [Wall::FreeSlip; 2],
        sides: [Wall::FreeSlip; 2],
        floor_lid: [Wall::FreeSlip; 2],
    };
    let fluid = Fluid3::new(grid, walls, Fluid3Parameters::default()).unwrap();
    let mut g = SphereSet::new();
    let mut r = SplitMix64::new(21);
    for _ in 0..16 {
        let p = vector3(
            r.range(0.025, 0.055),
            r.range(0.0, ly),
            r.range(0.035, 0.05),
        );
        let i = g.push(p, D, RHO_S) as usize;
        g.velocity[i] = vector3(0.0, 0.15, 0.0);
    }
    let c = contact(0.3, DampingCalibration::NoTension);
    let water = still_water(false);
    let params = SphereParameters {
        contact: c,
        gravity: 9.81,
        dt: c.stability_limit(0.5 * grain_mass()) / 20.0,
        skin: 0.25 * D,
        medium: Medium::Water(water),
        periodic_y: Some(PeriodicY {
            lo: 0.0,
            length: ly,
        }),
    };
    let dem = SphereWorld::new(g, vec![], params).unwrap();
    let p0: f64 = dem
        .grains
        .velocity
        .iter()
        .zip(&dem.grains.mass)
        .map(|(v, m)| m * v.y)
        .sum();
    let interval = 0.005;
    let dt = dem.params().dt;
    let mut side = FluidSide3::new(fluid, D, (interval / dt).round() * dt, water.surface);
    (side.mode, side.density_drag) = (mode, density_drag);
    let mut sys = Coupled3::new(dem, side);
    let mut given = 0.0;
    for _ in 0..8 {
        let j = sys.interval().unwrap();
        given += j.iter().map(|j| j.y).sum::<f64>();
    }
    let spheres: f64 = sys
        .dem
        .grains
        .velocity
        .iter()
        .zip(&sys.dem.grains.mass)
        .map(|(v, m)| m * v.y)
        .sum();
    let water_y = sys.fluid_momentum().y;
    // A large exchange: the spheres have given a good part of their momentum to the water.
    eprintln!(
        "{mode:?}: the spheres gave the water {:.1} % of their y momentum",
        -100.0 * given / p0
    );
    assert!(given < -0.3 * p0, "{mode:?}: exchanged {given} of {p0}");
    assert!(
        (spheres - (p0 + given)).abs() < 1e-12 * p0,
        "spheres {spheres} against {p0} + {given}"
    );
    assert!(
        (water_y + given).abs() < 1e-10 * p0,
        "water {water_y} against {}",
        -given
    );
    assert!(
        (spheres + water_y - p0).abs() < 1e-10 * p0,
        "total {} against {p0}",
        spheres + water_y
    );
}

/// One sphere in a walled tank under density coupling: its mixture excess mass after `intervals`.
fn excess_mass_of_one_sphere(z: f64, floor: bool, intervals: usize) -> (f64, f64) {
    let grid = Grid3 {
        cells: [12, 6, 12],
        size: [0.005; 3],
        periodic_y: false,
    };
    let fluid = Fluid3::new(grid, Walls3::tank(), Fluid3Parameters::default()).unwrap();
    let mut g = SphereSet::new();
    g.push(vector3(0.03, 0.015, z), D, RHO_S);
    let c = contact(0.3, DampingCalibration::NoTension);
    let params = SphereParameters {
        contact: c,
        gravity: 9.81,
        dt: c.stability_limit(0.5 * grain_mass()) / 20.0,
        skin: 0.25 * D,
        medium: Medium::Water(still_water(false)),
        periodic_y: None,
    };
    let walls = if floor {
        vec![Wall3::half_space(
            Vector3::zeros(),
            Vector3::z(),
            WallRole::TankFloor,
        )]
    } else {
        vec![]
    };
    let dem = SphereWorld::new(g, walls, params).unwrap();
    let dt = dem.params().dt;
    let mut side = FluidSide3::new(
        fluid,
        D,
        (0.005 / dt).round() * dt,
        still_water(false).surface,
    );
    side.mode = CouplingMode::Density;
    let mut sys = Coupled3::new(dem, side);
    for _ in 0..intervals {
        sys.interval().unwrap();
    }
    let cell: f64 = grid.size.iter().product();
    let excess: f64 = dumpsim::cosim::three::interior(&sys.fluid.fluid.rho)
        .iter()
        .map(|r| (r - 998.2) * cell)
        .sum();
    let free = (RHO_S - 998.2) * std::f64::consts::PI * D * D * D / 6.0;
    (excess, free)
}

#[test]
fn density_mode_loads_the_water_with_the_weight_no_contact_carries() {
    // Free fall in mid-water: the whole submerged weight.
    let (excess, free) = excess_mass_of_one_sphere(0.04, false, 1);
    assert!(
        (excess - free).abs() < 1e-12 * free,
        "falling: {excess} kg against {free}"
    );
    // Set on the floor and left 0.1 s to settle: its contact carries it, the water none of it.
    let (excess, free) = excess_mass_of_one_sphere(0.5 * D, true, 20);
    assert!(
        excess.abs() < 1e-3 * free,
        "resting: {excess} kg against {free} in free fall"
    );
}
