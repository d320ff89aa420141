//! Contracts of the coupled barge dump (docs/model.md §3, §4):
//! * the coupled run conserves every grain (count, ids and mass);
//! * with the fluid switched off (still water) the cloud front sinks at the single-grain settling
//!   speed w_t of the drag law as the load disperses (within 5 %: the front is the 5th percentile of
//!   grains that still collide);
//! * with two-way coupling the front sinks faster than w_t. The reason: a dense cloud is a negatively
//!   buoyant thermal — the grains drag the water inside the cloud down with them, so each grain settles
//!   relative to water that itself moves down (the convective phase of dumped sediment clouds,
//!   Rahimipour & Wilkinson 1992; Bühler & Papantoniou 2001). Both coupling modes must show it.
//! * the serial run is deterministic: same scenario, same digests of grains and fluid.

use dumpsim::cosim::driver::{run_coupled, NoClock, Quiet};
use dumpsim::cosim::fluid_side::CouplingMode;
use dumpsim::scenario::Scenario;

fn scenario(mode: CouplingMode, depth: f64, end: f64) -> Scenario {
    let mut s = Scenario::default();
    s.coupling.mode = mode;
    s.water.depth = depth;
    s.run.end_time = end;
    s
}

#[test]
fn coupled_run_conserves_every_grain() {
    for mode in [CouplingMode::Density, CouplingMode::Momentum] {
        let mut s = scenario(mode, 0.10, 0.6);
        s.grains.count = 150;
        let o = run_coupled(&s, &mut Quiet, &mut NoClock).unwrap();
        assert_eq!(o.dump.grains, 150, "{mode:?}");
        assert_eq!(
            o.dump.released, 150,
            "{mode:?}: every grain left the barge into the water"
        );
        let m: f64 = o.dump.deposit.mass.iter().sum();
        let expected = 150.0 * 2650.0 * std::f64::consts::PI * 0.003f64.powi(3) / 6.0;
        assert!(
            (m / expected - 1.0).abs() < 1e-12,
            "{mode:?}: deposited mass {m} vs {expected}"
        );
    }
}

#[test]
fn still_water_front_sinks_at_the_settling_speed_and_coupling_makes_it_faster() {
    let still = run_coupled(
        &scenario(CouplingMode::None, 0.30, 1.6),
        &mut Quiet,
        &mut NoClock,
    )
    .unwrap();
    let wt = still.dump.terminal_speed;
    let v0 = still.dump.front_speed.expect("front speed in still water");
    println!("still water: front {v0:.4} m/s, w_t {wt:.4} m/s");
    assert!(
        (v0 / wt - 1.0).abs() < 0.05,
        "still-water front {v0:.4} m/s vs w_t {wt:.4} m/s"
    );
    for mode in [CouplingMode::Density, CouplingMode::Momentum] {
        let o = run_coupled(&scenario(mode, 0.30, 1.6), &mut Quiet, &mut NoClock).unwrap();
        let v = o.dump.front_speed.expect("front speed");
        println!("{mode:?}: front {v:.4} m/s");
        assert!(
            v > 1.2 * wt,
            "{mode:?}: front {v:.4} m/s is not faster than w_t {wt:.4} m/s"
        );
    }
}

#[test]
fn serial_coupled_run_is_deterministic() {
    let mut s = scenario(CouplingMode::Density, 0.10, 0.3);
    s.grains.count = 100;
    let a = run_coupled(&s, &mut Quiet, &mut NoClock).unwrap();
    let b = run_coupled(&s, &mut Quiet, &mut NoClock).unwrap();
    assert_eq!(a.dump.digest, b.dump.digest);
    assert_eq!(a.fluid_digest, b.fluid_digest);
    s.grains.seed = 2;
    let c = run_coupled(&s, &mut Quiet, &mut NoClock).unwrap();
    assert_ne!(a.dump.digest, c.dump.digest);
}

#[test]
fn parallel_exchange_runs_deterministically_with_its_one_interval_lag() {
    use dumpsim::cosim::protocol::Exchange;
    let mut s = scenario(CouplingMode::Density, 0.10, 0.3);
    s.grains.count = 100;
    let serial = run_coupled(&s, &mut Quiet, &mut NoClock).unwrap();
    s.coupling.exchange = Exchange::Parallel;
    let a = run_coupled(&s, &mut Quiet, &mut NoClock).unwrap();
    let b = run_coupled(&s, &mut Quiet, &mut NoClock).unwrap();
    assert_eq!(a.dump.digest, b.dump.digest);
    assert_eq!(a.fluid_digest, b.fluid_digest);
    assert_eq!(a.dump.grains, 100);
    // The fluid sees the grains one interval late: a different trajectory, not the same bits.
    assert_ne!(a.fluid_digest, serial.fluid_digest);
}

#[test]
fn a_sliding_bottom_releases_the_load_later_than_an_instant_opening() {
    use dumpsim::scenario::Opening;
    let released_at = |opening: Opening| {
        let mut s = scenario(CouplingMode::None, 0.10, 0.6);
        s.grains.count = 150;
        s.barge.opening = opening;
        s.barge.opening_speed = 0.05; // each half clears the 5 cm barge in 0.5 s
        let o = run_coupled(&s, &mut Quiet, &mut NoClock).unwrap();
        let at = |t: f64| {
            o.dump
                .series
                .iter()
                .find(|c| c.time >= t - 1e-9)
                .map_or(0, |c| c.released)
        };
        (at(0.15), o.dump.released)
    };
    let (instant_early, instant_all) = released_at(Opening::Instant);
    let (sliding_early, sliding_all) = released_at(Opening::Sliding);
    assert_eq!(instant_all, 150);
    assert_eq!(
        sliding_all, 150,
        "the sliding bottom must release every grain once open"
    );
    assert!(sliding_early < instant_early, "at 0.15 s: {sliding_early} grains out with a sliding bottom, {instant_early} with an instant opening");
}
