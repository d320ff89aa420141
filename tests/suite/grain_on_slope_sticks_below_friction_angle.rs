//! Contract: a non-rotating grain (a block) on a slope stays put below the friction angle atan μ and
//! slides above it with the Coulomb acceleration g (sin θ − μ cos θ); a free sphere rolls without
//! slip at (5/7) g sin θ (I = (2/5) m r², no slip while μ ≥ (2/7) tan θ). Closed forms of rigid-body
//! mechanics; the contact springs only add oscillations of the order of the overlap (~1e-8 m here).

use crate::common::*;
use dumpsim::coupling::FluidInput;
use dumpsim::dem::contact_law::DampingCalibration;
use dumpsim::dem::DemWorld;
use dumpsim::math::Real;

const G: Real = 9.81;

/// A grain resting on a slope of angle θ at its static overlap, its rotation locked or free.
fn on_slope(theta_deg: Real, locked: bool) -> (DemWorld, dumpsim::math::Vector) {
    let (mut w, down) = grain_on_slope(theta_deg, contact(0.3, DampingCalibration::Classic), G);
    if locked {
        w.grains_mut().lock_rotation(0);
    }
    (w, down)
}

/// Runs for `t` seconds; returns the distance travelled down the slope.
fn travel(w: &mut DemWorld, down: dumpsim::math::Vector, t: Real) -> Real {
    let x0 = w.grains().position[0];
    let n = (t / w.parameters().dt).round() as u64;
    for _ in 0..n {
        w.step(FluidInput::Still).unwrap();
    }
    (w.grains().position[0] - x0).dot(&down)
}

#[test]
fn block_stays_put_below_the_friction_angle() {
    // atan 0.5 = 26.57°.
    for theta in [10.0, 20.0, 24.5] {
        let (mut w, down) = on_slope(theta, true);
        let s = travel(&mut w, down, 0.2);
        // Free sliding would cover ½ g sin θ t² ≥ 3 cm; the spring creep is below a micrometre.
        assert!(s.abs() < 1e-6, "θ = {theta}°: block moved {s:.3e} m");
        assert!(
            w.grains().velocity[0].norm() < 1e-4,
            "θ = {theta}°: speed {}",
            w.grains().velocity[0].norm()
        );
    }
}

#[test]
fn block_slides_above_the_friction_angle_with_coulomb_acceleration() {
    for theta in [28.5, 35.0, 45.0] {
        let (mut w, down) = on_slope(theta, true);
        let t = 0.1;
        let s = travel(&mut w, down, t);
        let th: Real = Real::to_radians(theta);
        let a = G * (th.sin() - 0.5 * th.cos());
        let expected = 0.5 * a * t * t;
        assert!(
            (s / expected - 1.0).abs() < 0.01,
            "θ = {theta}°: slid {s:.5e} m, Coulomb gives {expected:.5e} m"
        );
    }
}

#[test]
fn sphere_rolls_without_slip_at_five_sevenths_g_sin_theta() {
    for theta in [10.0, 20.0] {
        let (mut w, down) = on_slope(theta, false);
        let t = 0.1;
        let s = travel(&mut w, down, t);
        let a = 5.0 / 7.0 * G * Real::to_radians(theta).sin();
        let expected = 0.5 * a * t * t;
        assert!(
            (s / expected - 1.0).abs() < 0.01,
            "θ = {theta}°: rolled {s:.5e} m, (5/7) g sin θ gives {expected:.5e} m"
        );
        // No slip: the contact point is at rest, v = −ω r along the slope (ω < 0 rolling to +x).
        let v = w.grains().velocity[0].dot(&down);
        let wr = -w.grains().angular_velocity[0] * 0.5 * D;
        assert!(
            (v - wr).abs() < 0.01 * v,
            "θ = {theta}°: v = {v:.5}, −ω r = {wr:.5}"
        );
    }
}
