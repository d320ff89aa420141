//! Contract: the rolling resistance of docs/model.md §1.1b (Ai et al. 2011, elastic–plastic
//! spring–dashpot) follows the closed forms of rigid-body mechanics with a limit moment μ_r r F_n:
//! * on a floor tilted by θ (μ > tan θ) a sphere stays at rest iff tan θ ≤ μ_r, and above that rolls
//!   without slip with a = g (sin θ − μ_r cos θ)/(1 + I/(m r²));
//! * a sphere spinning at ω₀ set on a flat floor stops after t = I ω₀/(μ_r r m g): only the rolling
//!   moment changes its angular momentum about the contact point, whatever it slips on the way;
//! * under a steady external moment below the limit it neither creeps nor oscillates; above it, it
//!   rolls with (I + m r²) α = T − μ_r r m g.
//!
//! Dry grains (no fluid force), so the closed forms hold exactly up to the contact springs.

use crate::common::*;
use dumpsim::coupling::FluidInput;
use dumpsim::dem::contact_law::{ContactParameters, DampingCalibration};
use dumpsim::dem::DemWorld;
use dumpsim::math::{Real, Vector};

const G: Real = 9.81;
const R: Real = 0.5 * D;

fn law(mu_r: Real) -> ContactParameters {
    ContactParameters {
        rolling_friction: mu_r,
        rolling_damping_ratio: 0.3,
        ..contact(0.3, DampingCalibration::NoTension)
    }
}

/// A grain at its static overlap on a floor tilted by θ; the world and the unit vector down the slope.
fn on_floor(theta_deg: Real, mu_r: Real) -> (DemWorld, Vector) {
    grain_on_slope(theta_deg, law(mu_r), G)
}

fn run(w: &mut DemWorld, t: Real, mut each: impl FnMut(&DemWorld)) {
    let n = (t / w.parameters().dt).round() as u64;
    for _ in 0..n {
        w.step(FluidInput::Still).unwrap();
        each(w);
    }
}

#[test]
fn sphere_on_a_tilted_floor_rests_iff_tan_theta_is_at_most_mu_r() {
    let mu_r = 0.2; // atan 0.2 = 11.31°
    for theta in [5.0, 8.0, 10.5] {
        let (mut w, down) = on_floor(theta, mu_r);
        let x0 = w.grains().position[0];
        run(&mut w, 0.2, |_| {});
        let x1 = w.grains().position[0];
        run(&mut w, 0.1, |_| {});
        let s = (w.grains().position[0] - x0).dot(&down);
        // Free rolling would cover (5/14) g sin θ t² ≥ 14 mm in 0.3 s; set down at once, the grain
        // swings through its elastic rolling angle (~1e-5 rad, 1e-7 m) and then stays.
        assert!(s.abs() < 1e-6, "θ = {theta}°: moved {s:.3e} m");
        let late = (w.grains().position[0] - x1).norm();
        assert!(
            late < 1e-10,
            "θ = {theta}°: crept {late:.3e} m in the last 0.1 s"
        );
        assert!(w.grains().angular_velocity[0].abs() < 1e-5);
    }
    for theta in [12.5, 16.0, 22.0] {
        let (mut w, down) = on_floor(theta, mu_r);
        let x0 = w.grains().position[0];
        let t = 0.1;
        run(&mut w, t, |_| {});
        let s = (w.grains().position[0] - x0).dot(&down);
        let th: Real = Real::to_radians(theta);
        let a = G * (th.sin() - mu_r * th.cos()) / 1.4;
        let expected = 0.5 * a * t * t;
        assert!(
            (s / expected - 1.0).abs() < 0.02,
            "θ = {theta}°: rolled {s:.5e} m, closed form {expected:.5e} m"
        );
        let v = w.grains().velocity[0].dot(&down);
        let wr = -w.grains().angular_velocity[0] * R;
        assert!(
            (v - wr).abs() < 0.01 * v,
            "θ = {theta}°: slips, v = {v}, −ω r = {wr}"
        );
    }
}

/// First time (s) at which |ω| of a grain spun at ω₀ on the flat floor falls below 1e-3 ω₀, within
/// `t_max`; None if it does not.
fn stop_time(mu_r: Real, omega0: Real, t_max: Real) -> Option<Real> {
    let (mut w, _) = on_floor(0.0, mu_r);
    w.grains_mut().angular_velocity[0] = omega0;
    let mut stopped = None;
    run(&mut w, t_max, |w| {
        if stopped.is_none() && w.grains().angular_velocity[0].abs() < 1e-3 * omega0.abs() {
            stopped = Some(w.time());
        }
    });
    stopped
}

#[test]
fn spinning_sphere_on_a_flat_floor_stops_when_the_limit_moment_has_taken_its_angular_momentum() {
    for (mu_r, omega0) in [(0.1, 50.0), (0.2, -80.0), (0.3, 120.0)] {
        // L0 = I ω0 about the contact point, taken at the rate μ_r r m g: t = 0.4 r |ω0| / (μ_r g).
        let expected = 0.4 * R * Real::abs(omega0) / (mu_r * G);
        let t = stop_time(mu_r, omega0, 3.0 * expected).expect("the grain stops");
        // |ω| < 1e-3 ω0 is reached when L has fallen to 0.0035 L0 (L = 1.4 m r² ω while rolling).
        assert!(
            (t / expected - 1.0).abs() < 0.02,
            "μ_r = {mu_r}, ω0 = {omega0}: stopped after {t:.5} s, closed form {expected:.5} s"
        );
    }
    // Without rolling resistance it rolls on at (I ω0)/(I + m r²) r = (2/7) ω0 r.
    assert_eq!(stop_time(0.0, 50.0, 0.2), None);
}

/// A grain on the flat floor under a steady external moment `t_ext`; returns its centre positions
/// and spins sampled every step over `t`.
fn under_moment(mu_r: Real, t_ext: Real, t: Real) -> (Vec<Real>, Vec<Real>, DemWorld) {
    let (mut w, _) = on_floor(0.0, mu_r);
    w.grains_mut().external_torque[0] = t_ext;
    let (mut x, mut om) = (vec![], vec![]);
    run(&mut w, t, |w| {
        x.push(w.grains().position[0].x);
        om.push(w.grains().angular_velocity[0]);
    });
    (x, om, w)
}

#[test]
fn steady_moment_below_the_limit_neither_creeps_nor_oscillates() {
    let mu_r = 0.15;
    let limit = mu_r * R * grain_mass() * G;
    for frac in [0.3, 0.9] {
        let (x, om, _) = under_moment(mu_r, frac * limit, 0.3);
        let n = x.len();
        let late = &x[2 * n / 3..];
        let drift = late.iter().fold(Real::NEG_INFINITY, |a, &b| a.max(b))
            - late.iter().fold(Real::INFINITY, |a, &b| a.min(b));
        assert!(
            drift < 1e-10,
            "T = {frac} limit: the centre crept {drift:.3e} m in the last 0.1 s"
        );
        let wmax = om[2 * n / 3..]
            .iter()
            .fold(0.0 as Real, |a, &b| a.max(b.abs()));
        assert!(
            wmax < 1e-5,
            "T = {frac} limit: still spinning at up to {wmax:.3e} rad/s"
        );
    }
    // Above the limit it rolls: (I + m r²) α = T − limit, α = (T − limit)/(1.4 m r²).
    let t = 0.05;
    let (_, om, _) = under_moment(mu_r, 1.5 * limit, t);
    let alpha = 0.5 * limit / (1.4 * grain_mass() * R * R);
    let got = om.last().copied().unwrap_or(0.0);
    assert!(
        (got / (alpha * t) - 1.0).abs() < 0.02,
        "T = 1.5 limit: ω = {got:.4} rad/s after {t} s, closed form {:.4}",
        alpha * t
    );
}

#[test]
fn rolling_stiffness_enters_the_time_step_limit() {
    // With a large μ_r the rolling spring is the stiffest spring on a grain's spin: the limit falls
    // below the one without rolling resistance, a world at that old step is refused, and at the new
    // limit a grain resting on the floor, kicked into spin, stays bounded.
    let free = law(0.0).stability_limit(0.5 * grain_mass());
    let stiff = law(3.0);
    let limit = stiff.stability_limit(0.5 * grain_mass());
    assert!(
        limit < 0.5 * free,
        "limit {limit:.3e} s vs {free:.3e} s without rolling"
    );
    let (w, _) = on_floor(0.0, 3.0);
    let (grains, walls, mut params) = (w.grains().clone(), w.walls.clone(), *w.parameters());
    params.dt = 0.9 * free;
    assert!(DemWorld::new(grains.clone(), walls.clone(), params).is_err());
    params.dt = 0.999 * limit;
    let mut w = DemWorld::new(grains, walls, params).unwrap();
    w.grains_mut().angular_velocity[0] = 1e-3;
    // Bounded: the spin does not grow from the first half of the run to the second (an unstable step
    // grows it exponentially: a first version of this bound, which took the larger damping ratio
    // instead of the sum of the dashpots, let it grow 580-fold in 2000 steps).
    let mut spins = vec![];
    run(&mut w, 4000.0 * limit, |w| {
        spins.push(w.grains().angular_velocity[0].abs())
    });
    let peak = |s: &[Real]| s.iter().fold(0.0 as Real, |a, &b| a.max(b));
    let (early, late) = (peak(&spins[..2000]), peak(&spins[2000..]));
    assert!(
        late.is_finite() && late <= 1.05 * early && early < 2e-3,
        "spin peaks {early:.3e} then {late:.3e} rad/s"
    );
}
