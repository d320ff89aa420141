//! Contract (docs/model.md §1.1b): the default rolling friction μ_r is calibrated on an independent
//! datum, not on the paper's Table 1 — a heap of the default grains formed under water through a
//! narrow opening stands at the angle of repose of coarse natural sand of this size, 30–35° (Lane
//! 1955; `dumpsim::scenario::repose`). And the calibration can tell: without rolling resistance the
//! disks keep rolling off the heap, which does not come to rest and is much flatter.
//!
//! One heap is one sample of a chaotic pile-up, and the samples have a heavy tail: seeds 1–12 of
//! the default gave 27.2–39.5° and one heap of 52.4° (seed 9; mean 35.4 ± 6.3°, median 33.75°,
//! measured 2026-12-22). The statistic is therefore the median of eight seeds, which one such heap
//! does not move out of the band, where the mean of three seeds (the test before) moved by a
//! degree with any round-off change of the physics.

use dumpsim::scenario::repose::{
    repose_scenario, run_repose, ReposeSetup, NATURAL_SAND_REPOSE_DEG,
};
use dumpsim::scenario::Scenario;

/// The heap angles of seeds 1..=`seeds` (degrees, in seed order) and how many of the heaps came
/// to rest; the heaps run two at a time (each is independent and single-threaded).
fn angles(mu_r: f64, seeds: u64) -> (Vec<f64>, u64) {
    let base = Scenario::default();
    let setup = ReposeSetup::default();
    let run = |seed: u64| {
        let s = repose_scenario(&base, &setup, mu_r, seed);
        let run = run_repose(&s).expect("heap test runs");
        let h = run.heap.expect("a heap forms");
        println!(
            "μ_r = {mu_r}, seed {seed}: {:.1}° (left {:.1}°, right {:.1}°), height {:.1} mm",
            h.angle_deg,
            h.left_deg,
            h.right_deg,
            h.height * 1e3
        );
        (h.angle_deg, run.rested as u64)
    };
    let all: Vec<(f64, u64)> = std::thread::scope(|sc| {
        let odd = sc.spawn(|| (1..=seeds).step_by(2).map(run).collect::<Vec<_>>());
        let even: Vec<_> = (2..=seeds).step_by(2).map(run).collect();
        let odd = odd.join().expect("heaps of the odd seeds");
        let mut v = vec![];
        for k in 0..odd.len().max(even.len()) {
            v.extend(odd.get(k));
            v.extend(even.get(k));
        }
        v
    });
    (
        all.iter().map(|a| a.0).collect(),
        all.iter().map(|a| a.1).sum(),
    )
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

#[test]
fn default_rolling_friction_gives_the_repose_angle_of_coarse_natural_sand() {
    let mu_r = Scenario::default().contact.rolling_friction;
    let (all, rested) = angles(mu_r, 8);
    assert_eq!(rested, 8, "every default heap comes to rest");
    let a = median(&all);
    let (lo, hi) = NATURAL_SAND_REPOSE_DEG;
    assert!(
        a >= lo && a <= hi,
        "default μ_r = {mu_r}: median heap angle {a:.1}° outside {lo}–{hi}° ({all:.1?})"
    );
    // Without rolling resistance the disks keep rolling off the heap: it does not come to rest in the
    // 8 s allowed and is far flatter.
    let (free, rested) = angles(0.0, 1);
    let free = free[0];
    assert_eq!(
        rested, 0,
        "without rolling resistance the heap came to rest"
    );
    assert!(
        free < lo - 5.0,
        "without rolling resistance the heap stands at {free:.1}°"
    );
}
