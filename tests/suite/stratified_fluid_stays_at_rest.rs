//! Contract: a stably stratified fluid at rest stays at rest — the buoyancy of a density that varies
//! only with height is exactly a discrete gradient, which the projection removes.

use dumpsim::fluid::grid::MacGrid;
use dumpsim::fluid::{Boundaries, FluidParameters, FluidWorld};

#[test]
fn linear_stratification_at_rest_stays_at_rest() {
    let grid = MacGrid {
        nx: 64,
        nz: 32,
        dx: 0.01,
        dz: 0.01,
    };
    let params = FluidParameters {
        advect_density: true,
        tolerance: 1e-12,
        ..FluidParameters::default()
    };
    let mut f = FluidWorld::new(grid, params, Boundaries::tank()).unwrap();
    let rw = f.params.density;
    // 1 % heavier at the floor than at the lid, linear in z.
    f.rho
        .fill_with(|_, j| rw * (1.0 + 0.01 * (1.0 - (j as f64 + 0.5) / 32.0)));
    let rho0 = f.rho.clone();
    for _ in 0..200 {
        f.step(0.01).unwrap();
    }
    // Free fall of the excess over one step would reach g' Δt ≈ 1e-3 m/s.
    let vmax = f.u.max_abs().max(f.w.max_abs());
    assert!(vmax < 1e-12, "largest velocity {vmax:.3e} m/s");
    let drift = f
        .rho
        .interior()
        .iter()
        .zip(&rho0.interior())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(drift < 1e-9, "density changed by {drift:.3e}");
}
