//! Contract (docs/model.md §2.1, momentum coupling): the reaction the fluid receives is the exact
//! opposite of the fluid forces on the grains. The face accelerations a that the fluid side spreads
//! from grain forces F_i, times the mass of water each face carries (ρw Δx Δz b), sum to −Σ F_i in
//! each direction, to round-off: a wrong factor (ρw, b, a cell area, a sign) fails here. In density
//! coupling with the drag reaction only the horizontal part is spread.

use dumpsim::cosim::fluid_side::FluidSide;
use dumpsim::cosim::messages::{GrainStates, CONTRACT_VERSION};
use dumpsim::scenario::{CouplingMode, Scenario};

/// Grain states of `n` grains inside the tank, well away from its walls, with fluid forces of
/// different sizes and signs (N).
fn states(n: usize) -> GrainStates {
    let f = |k: usize, a: f64| a * (1.0 + k as f64) * if k.is_multiple_of(2) { 1.0 } else { -0.7 };
    GrainStates {
        version: CONTRACT_VERSION,
        step: 1,
        time: 0.005,
        first: 0,
        total: n as u32,
        ids: (0..n as u32).collect(),
        x: (0..n).map(|k| 0.93 + 0.0137 * k as f64).collect(),
        z: (0..n).map(|k| 0.021 + 0.0061 * k as f64).collect(),
        vx: vec![0.0; n],
        vz: vec![0.0; n],
        omega: vec![0.0; n],
        diameter: vec![0.003; n],
        density: vec![2650.0; n],
        fluid_fx: (0..n).map(|k| f(k, 1.3e-5)).collect(),
        fluid_fz: (0..n).map(|k| f(k + 1, 2.1e-4)).collect(),
        contact_fz: vec![0.0; n],
        ..Default::default()
    }
}

/// Σ a ρw Δx Δz b over the u faces and the w faces: the momentum the fluid receives per second.
fn received(side: &FluidSide) -> (f64, f64) {
    let g = side.fluid.grid;
    let mass = side.fluid.params.density * g.dx * g.dz * side.transfer.slab;
    let sum = |v: Vec<f64>| v.iter().sum::<f64>() * mass;
    (
        sum(side.fluid.force_u.interior()),
        sum(side.fluid.force_w.interior()),
    )
}

#[test]
fn the_spread_reaction_is_minus_the_sum_of_the_fluid_forces() {
    let s = Scenario::default();
    assert_eq!(s.coupling.mode, CouplingMode::Momentum);
    let mut side = FluidSide::from_scenario(&s).unwrap();
    let st = states(7);
    side.deposit(&st);
    let (px, pz) = received(&side);
    let (fx, fz): (f64, f64) = (st.fluid_fx.iter().sum(), st.fluid_fz.iter().sum());
    let scale = st.fluid_fz.iter().map(|f| f.abs()).sum::<f64>();
    assert!(
        (px + fx).abs() < 1e-12 * scale,
        "x: the fluid receives {px:e} N, the grains feel {fx:e} N"
    );
    assert!(
        (pz + fz).abs() < 1e-12 * scale,
        "z: the fluid receives {pz:e} N, the grains feel {fz:e} N"
    );
    // Not trivially zero: the forces do not cancel among themselves.
    assert!(fx.abs() > 1e-6 && fz.abs() > 1e-5, "{fx} {fz}");
}

#[test]
fn density_coupling_spreads_only_the_horizontal_reaction() {
    let mut s = Scenario::default();
    s.coupling.mode = CouplingMode::Density;
    assert!(s.coupling.density_drag);
    let mut side = FluidSide::from_scenario(&s).unwrap();
    let st = states(5);
    side.deposit(&st);
    let (px, pz) = received(&side);
    let fx: f64 = st.fluid_fx.iter().sum();
    assert!(
        (px + fx).abs() < 1e-12 * st.fluid_fx.iter().map(|f| f.abs()).sum::<f64>(),
        "x: the fluid receives {px:e} N, the grains feel {fx:e} N"
    );
    assert_eq!(pz, 0.0, "the vertical exchange is the mixture density's");
}
