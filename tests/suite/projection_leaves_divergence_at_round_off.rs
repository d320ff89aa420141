//! Contract: after every projection the discrete divergence ∇·u vanishes to round-off relative to
//! the velocity scale (pressure solved to a relative residual of 1e-13 here), in a cavity and in a
//! periodic channel.

use dumpsim::fluid::setups::{cavity, poiseuille};

#[test]
fn cavity_velocity_is_discretely_divergence_free_after_each_step() {
    let mut f = cavity(1000.0, 64).unwrap();
    f.params.tolerance = 1e-13;
    let dx = f.grid.dx;
    for _ in 0..50 {
        let r = f.step(0.5 * dx).unwrap();
        assert!(r.pressure.final_residual <= 1e-13);
        let worst = f.divergence().iter().fold(0.0f64, |m, d| m.max(d.abs()));
        // |∇·u| Δx / U: the fraction of the lid flux that does not balance in a cell.
        assert!(
            worst * dx < 1e-11,
            "max |div u| dx / U = {:.3e}",
            worst * dx
        );
    }
}

#[test]
fn periodic_channel_is_divergence_free() {
    let mut f = poiseuille(1.0, 16, 1.0, 8.0).unwrap();
    f.params.tolerance = 1e-13;
    for _ in 0..50 {
        f.step(1e-3).unwrap();
    }
    let worst = f.divergence().iter().fold(0.0f64, |m, d| m.max(d.abs()));
    assert!(worst * f.grid.dz < 1e-12, "{worst:.3e}");
}
