//! Contract (docs/model.md §1.1b): the default rolling friction μ_r is calibrated on an independent
//! datum, not on the paper's Table 1 — a heap of the default grains formed under water through a
//! narrow opening stands at the angle of repose of coarse natural sand of this size, 30–35° (Lane
//! 1955; `dumpsim::scenario::repose`). And the calibration can tell: without rolling resistance the
//! disks keep rolling off the heap, which does not come to rest and is much flatter.

use dumpsim::scenario::repose::{
    repose_scenario, run_repose, ReposeSetup, NATURAL_SAND_REPOSE_DEG,
};
use dumpsim::scenario::Scenario;

/// Mean heap angle over seeds 1..=`seeds` (degrees) and how many of the heaps came to rest.
fn mean_angle(mu_r: f64, seeds: u64) -> (f64, u64) {
    let base = Scenario::default();
    let setup = ReposeSetup::default();
    let mut sum = 0.0;
    let mut rested = 0;
    for seed in 1..=seeds {
        let s = repose_scenario(&base, &setup, mu_r, seed);
        let run = run_repose(&s).expect("heap test runs");
        rested += run.rested as u64;
        let h = run.heap.expect("a heap forms");
        println!(
            "μ_r = {mu_r}, seed {seed}: {:.1}° (left {:.1}°, right {:.1}°), height {:.1} mm",
            h.angle_deg,
            h.left_deg,
            h.right_deg,
            h.height * 1e3
        );
        sum += h.angle_deg;
    }
    (sum / seeds as f64, rested)
}

#[test]
fn default_rolling_friction_gives_the_repose_angle_of_coarse_natural_sand() {
    let mu_r = Scenario::default().contact.rolling_friction;
    let (a, rested) = mean_angle(mu_r, 3);
    assert_eq!(rested, 3, "every default heap comes to rest");
    let (lo, hi) = NATURAL_SAND_REPOSE_DEG;
    assert!(
        a >= lo && a <= hi,
        "default μ_r = {mu_r}: heap angle {a:.1}° outside {lo}–{hi}°"
    );
    // Without rolling resistance the disks keep rolling off the heap: it does not come to rest in the
    // 8 s allowed and is far flatter.
    let (free, rested) = mean_angle(0.0, 1);
    assert_eq!(
        rested, 0,
        "without rolling resistance the heap came to rest"
    );
    assert!(
        free < lo - 5.0,
        "without rolling resistance the heap stands at {free:.1}°"
    );
}
