//! Contract (docs/model.md §7, `dumpsim calibrate shields`): a bed of the default 3 mm spheres
//! under a turbulent channel flow of known bed shear stress τ_b = ρ f h starts to move where sand
//! does. The independent value is Soulsby & Whitehouse's (1997) critical Shields number for 3 mm
//! quartz, θ_c ≈ 0.046 (D* ≈ 76), with the band 0.03–0.07 around it; the criterion is Parker's
//! reference transport W* = 0.002.
//!
//! Measured (`calibrate shields --seeds 2 --hold 4`, docs/model.md §7): without rolling resistance
//! the bed's θ_c lies in the band; with the default μ_r = 0.3 for spheres (calibrated on the angle of
//! repose) it lies above it, and the bed is still at rest at θ = 0.07. Both are asserted: the first
//! is the band, the second the finding that the rolling resistance is what holds the default bed.

use dumpsim::scenario::shields::{
    run_level, settle_bed, ShieldsLevel, ShieldsSetup, REFERENCE_TRANSPORT, THRESHOLD_BAND,
};
use dumpsim::scenario::Scenario;

/// W* at each θ of `levels` on one bed of seed 1 with rolling friction `mu_r`, the levels run two at
/// a time.
fn levels(mu_r: f64, levels: &[f64]) -> Vec<ShieldsLevel> {
    let s = Scenario::default();
    let setup = ShieldsSetup {
        levels: levels.to_vec(),
        rolling_friction: Some(mu_r),
        ..ShieldsSetup::default()
    };
    let serial = dumpsim::work::serial;
    let bed = settle_bed(&s, &setup, 1, serial()).expect("the bed settles");
    let run = |t: f64| {
        let (l, _) = run_level(&bed, &setup, t, serial()).expect("the level runs");
        println!(
            "mu_r = {mu_r}, theta {t}: q* {:.3e}, W* {:.3e}, moving {:.2} %, u(1d)/u* {:.2}",
            l.q_star,
            l.w_star,
            100.0 * l.moving,
            l.u_at_one_d
        );
        l
    };
    std::thread::scope(|sc| {
        let handles: Vec<_> = levels.iter().map(|&t| sc.spawn(move || run(t))).collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("level thread"))
            .collect()
    })
}

#[test]
fn a_bed_without_rolling_resistance_starts_to_move_inside_the_band_of_sand() {
    let (lo, hi) = THRESHOLD_BAND;
    let l = levels(0.0, &[lo, hi]);
    assert!(
        l[0].w_star < REFERENCE_TRANSPORT,
        "at theta = {lo} the bed should be below the reference transport: W* = {:.3e}",
        l[0].w_star
    );
    assert!(
        l[1].w_star > REFERENCE_TRANSPORT,
        "at theta = {hi} the bed should carry more than the reference transport: W* = {:.3e}",
        l[1].w_star
    );
}

#[test]
fn the_default_rolling_resistance_holds_the_bed_at_the_top_of_the_band() {
    let mu_r = Scenario::default().contact.rolling_friction_3d;
    let (_, hi) = THRESHOLD_BAND;
    let l = levels(mu_r, &[hi]);
    assert!(
        l[0].w_star < REFERENCE_TRANSPORT,
        "with mu_r = {mu_r} the bed was measured at rest at theta = {hi}: W* = {:.3e}",
        l[0].w_star
    );
}
