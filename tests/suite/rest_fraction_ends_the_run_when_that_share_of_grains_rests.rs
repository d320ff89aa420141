//! Contract: `run.rest_fraction` = f ends a dump by rest once ⌈f·N⌉ of its N grains have been slower
//! than `run.rest_speed` for `run.rest_duration`; f = 1 (the default) is docs/model.md §4's rule, every
//! grain. The rule only decides when to stop: the shorter run is the same bits as the longer one up
//! to its end, so its time series is a prefix of the longer run's.

use dumpsim::analysis::share_of;
use dumpsim::cosim::driver::{run_coupled, NoClock, Quiet};
use dumpsim::scenario::barge::EndReason;
use dumpsim::scenario::Scenario;

fn small(fraction: f64) -> Scenario {
    let mut s = Scenario::default();
    s.grains.count = 60;
    s.run.end_time = 3.0;
    s.run.rest_fraction = fraction;
    s
}

#[test]
fn a_dump_rests_once_the_asked_share_of_grains_has_rested_for_the_rest_duration() {
    let all = run_coupled(&small(1.0), &mut Quiet, &mut NoClock).unwrap();
    let most = run_coupled(&small(0.9), &mut Quiet, &mut NoClock).unwrap();
    let (a, m) = (&all.dump, &most.dump);
    assert_eq!(a.ended_by, EndReason::Rest, "every grain rests within 3 s");
    assert_eq!(m.ended_by, EndReason::Rest);
    // For this load the last few grains come to rest well after the others (0.795 s against
    // 0.890 s when measured), so the share ends the run strictly earlier.
    assert!(
        m.simulated_time < a.simulated_time,
        "{} s against {} s",
        m.simulated_time,
        a.simulated_time
    );
    // Up to the earlier end both runs are the same: the samples agree to the bit.
    assert!(m.series.len() <= a.series.len());
    for (x, y) in m.series.iter().zip(&a.series) {
        assert_eq!(x, y);
    }
    // Over the last rest_duration before the earlier end, at least ⌈0.9 · 60⌉ = 54 grains rest in
    // every sample (the rule is checked every coupling interval, the samples every 0.01 s).
    let end = m.simulated_time;
    let tail: Vec<_> = m
        .series
        .iter()
        .filter(|c| c.time > end - 0.1 + 1e-9 && c.time <= end + 1e-9)
        .collect();
    assert!(tail.len() >= 5, "{} samples in the last 0.1 s", tail.len());
    assert!(tail.iter().all(|c| c.resting >= 54), "{tail:?}");
    // With every grain asked for, the same holds for all 60.
    let end = a.simulated_time;
    assert!(a
        .series
        .iter()
        .filter(|c| c.time > end - 0.1 + 1e-9)
        .all(|c| c.resting == 60));
}

#[test]
fn the_needed_count_is_the_share_rounded_up_and_the_default_writes_nothing() {
    assert_eq!(Scenario::default().run.rest_fraction, 1.0);
    assert_eq!(share_of(1.0, 300), 300);
    assert_eq!(share_of(0.99, 300), 297);
    assert_eq!(share_of(0.99, 301), 298, "0.99 · 301 = 297.99, rounded up");
    // 0.07 · 100 is 7.000000000000001 in floating point: still 7 grains.
    assert!(std::hint::black_box(0.07) * 100.0 > 7.0);
    assert_eq!(share_of(0.07, 100), 7);
    assert_eq!(share_of(1e-6, 300), 1, "at least one grain");
    // The default is not written, so the scenario file (and its digest in the handshake) of a
    // default run is unchanged; another value is written and read back.
    assert!(!Scenario::default().to_toml().contains("rest_fraction"));
    let s = Scenario::from_toml("[run]\nrest_fraction = 0.99\n", "f.toml").unwrap();
    assert!(s.to_toml().contains("rest_fraction = 0.99"));
    assert_eq!(Scenario::from_toml(&s.to_toml(), "again.toml").unwrap(), s);
}

#[test]
fn a_rest_fraction_outside_zero_to_one_is_refused_with_the_range() {
    for bad in ["0.0", "1.5", "-0.2", "nan"] {
        let toml = format!("[run]\nrest_fraction = {bad}\n");
        let m = Scenario::from_toml(&toml, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(
            m.contains("run.rest_fraction") && m.contains("(0, 1]"),
            "{bad}: {m}"
        );
    }
}
