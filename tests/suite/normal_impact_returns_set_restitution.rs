//! Contract: a head-on impact — two grains, or a grain on a wall — rebounds with the restitution
//! coefficient that the contact law's damping was set for, and the contact lasts the analytic time.
//!
//! Independent values: the linear spring–dashpot ODE m_eff δ̈ + η δ̇ + K δ = 0 solved in closed
//! form. With the *no-tension joint* of docs/model.md the contact ends when the force K δ + η δ̇ returns
//! to zero (Schwager & Pöschel 2007), not when δ does; `no_tension_restitution` is that closed form.
//! So: with `damping_calibration = "no_tension"` the set e comes back; with the `classic` formula of
//! docs/model.md (exact for a contact that may pull) the rebound is the closed-form e_nt(ζ) > e.
//!
//! The explicit integrator is first order in the dashpot: its relative error on e is of order
//! ζ ω Δt (one step's worth of dashpot impulse against the momentum exchanged), plus 0.2 % for the
//! second-order terms that remain when ζ → 0. The law is checked at Δt = (π/ω)/200 against that
//! bound, and the default Δt ≈ t_c/25 is checked to converge to the closed form at first order.

use crate::common::*;
use dumpsim::coupling::FluidInput;
use dumpsim::dem::contact_law::{no_tension_restitution, DampingCalibration};
use dumpsim::dem::grain_set::GrainSet;
use dumpsim::dem::wall::{WallRole, WallSet, WallShape};
use dumpsim::math::{vector, Real};

/// Runs a head-on impact at Δt = (undamped t_c)/`fraction`; returns (measured restitution,
/// contact duration, closed-form no-tension restitution, closed-form duration, Δt).
fn impact(
    e: Real,
    cal: DampingCalibration,
    on_wall: bool,
    fraction: Real,
) -> (Real, Real, Real, Real, Real) {
    let c = contact(e, cal);
    let v0 = 0.1;
    let mut g = GrainSet::new();
    let mut walls = WallSet::default();
    // A gap of 0.1 d that is no whole number of steps: the contact opens inside a step.
    if on_wall {
        g.push(vector(0.0, 0.5 * D + 0.1 * D), D, RHO_S);
        g.velocity[0] = vector(0.0, -v0);
        walls.add(
            WallShape::HalfPlane {
                point: vector(0.0, 0.0),
                normal: vector(0.0, 1.0),
            },
            WallRole::Other,
        );
    } else {
        g.push(vector(0.0, 0.0), D, RHO_S);
        g.push(vector(D * 1.1, 0.0), D, RHO_S);
        g.velocity[0] = vector(v0, 0.0);
        g.velocity[1] = vector(-v0, 0.0);
    }
    let mut w = dry_world(g, walls, c, 0.0, fraction);
    let dt = w.parameters().dt;
    let mut in_contact_steps = 0u64;
    let mut touched = false;
    for _ in 0..1_000_000 {
        w.step(FluidInput::Still).unwrap();
        if w.active_contacts() > 0 {
            in_contact_steps += 1;
            touched = true;
        } else if touched {
            break;
        }
    }
    assert!(touched, "the grains never met");
    let (rebound, approach) = if on_wall {
        (w.grains().velocity[0].y, v0)
    } else {
        (
            w.grains().velocity[1].x - w.grains().velocity[0].x,
            2.0 * v0,
        )
    };
    let m_eff = if on_wall {
        grain_mass()
    } else {
        0.5 * grain_mass()
    };
    let omega = (c.normal_stiffness / m_eff).sqrt();
    let (e_exact, wt) = no_tension_restitution(c.normal_damping_ratio);
    (
        rebound / approach,
        in_contact_steps as Real * dt,
        e_exact,
        wt / omega,
        dt,
    )
}

fn expected(e: Real, e_exact: Real, cal: DampingCalibration) -> Real {
    match cal {
        DampingCalibration::NoTension => e,
        DampingCalibration::Classic => e_exact,
    }
}

fn check(e: Real, cal: DampingCalibration, on_wall: bool) {
    let (measured, duration, e_exact, t_exact, dt) = impact(e, cal, on_wall, 200.0);
    let want = expected(e, e_exact, cal);
    let zeta = contact(e, cal).normal_damping_ratio;
    let m_eff = if on_wall {
        grain_mass()
    } else {
        0.5 * grain_mass()
    };
    let omega_dt = (contact(e, cal).normal_stiffness / m_eff).sqrt() * dt;
    let tol = zeta * omega_dt + 0.002;
    assert!(
        (measured / want - 1.0).abs() < tol,
        "e = {e} ({cal:?}, wall {on_wall}): rebound {measured:.4}, expected {want:.4} (tolerance {:.2} %)",
        tol * 100.0
    );
    // The duration is counted in whole steps: within one step of each end, plus 1 %.
    assert!(
        (duration - t_exact).abs() < 0.01 * t_exact + 2.0 * dt,
        "e = {e}: contact lasted {duration:.4e} s, closed form {t_exact:.4e} s"
    );
}

#[test]
fn two_grains_rebound_with_the_set_restitution_under_no_tension_calibration() {
    for e in [0.1, 0.3, 0.5, 0.7, 0.9] {
        check(e, DampingCalibration::NoTension, false);
    }
}

#[test]
fn grain_on_wall_rebounds_with_the_set_restitution_under_no_tension_calibration() {
    for e in [0.1, 0.3, 0.5, 0.7, 0.9] {
        check(e, DampingCalibration::NoTension, true);
    }
}

#[test]
fn classic_calibration_rebounds_with_the_closed_form_of_the_no_tension_law() {
    // e = 0 is critical damping (Kiyama et al.): the closed form gives e^-2.
    for e in [0.0, 0.3, 0.5, 0.9] {
        check(e, DampingCalibration::Classic, false);
        check(e, DampingCalibration::Classic, true);
    }
}

#[test]
fn classic_calibration_returns_e_only_in_the_elastic_limit() {
    let (m, ..) = impact(0.98, DampingCalibration::Classic, false, 200.0);
    assert!((m - 0.98).abs() < 0.01 * 0.98, "{m}");
    let (m, ..) = impact(0.3, DampingCalibration::Classic, false, 200.0);
    assert!(
        m > 0.35,
        "classic ζ(0.3) must rebound above 0.3 with the no-tension joint: {m}"
    );
}

#[test]
fn default_step_converges_to_the_closed_form_at_first_order() {
    for (e, cal) in [
        (0.3, DampingCalibration::Classic),
        (0.3, DampingCalibration::NoTension),
        (0.1, DampingCalibration::NoTension),
    ] {
        for wall in [false, true] {
            let (m25, _, ex, ..) = impact(e, cal, wall, 25.0);
            let (m100, ..) = impact(e, cal, wall, 100.0);
            let want = expected(e, ex, cal);
            let (e25, e100) = ((m25 - want).abs(), (m100 - want).abs());
            let ratio = e25 / e100;
            assert!(
                (2.5..8.0).contains(&ratio),
                "e = {e} {cal:?} wall {wall}: error {e25:.2e} at t_c/25, {e100:.2e} at t_c/100 (ratio {ratio:.2}, first order gives 4)"
            );
        }
    }
}
