//! Contract (docs/model.md §4, §4.1): the default dump ends at rest, not by the clock, and its deposit
//! looks like sand dumped through a barge — the floor under the release is covered, and the load is
//! not thrown to one side: over grain seeds the mass left and right of the release centre balances
//! within the seed-to-seed spread (the set-up is symmetric; one seed is one sample of a chaotic flow).
//! In still water (no induced flow) the dump is at rest within 3 s.

use dumpsim::cosim::driver::{run_coupled, CoupledOutcome, NoClock, Quiet};
use dumpsim::cosim::fluid_side::CouplingMode;
use dumpsim::scenario::barge::EndReason;
use dumpsim::scenario::Scenario;

fn run(mode: CouplingMode, seed: u64) -> CoupledOutcome {
    let mut s = Scenario::default();
    s.coupling.mode = mode;
    s.grains.seed = seed;
    run_coupled(&s, &mut Quiet, &mut NoClock).expect("the dump runs")
}

/// (right − left)/total deposited mass about the barge centre.
fn imbalance(o: &CoupledOutcome, center: f64) -> f64 {
    let d = &o.dump.deposit;
    let (mut l, mut r) = (0.0, 0.0);
    for (k, m) in d.mass.iter().enumerate() {
        let x = d.x0 + (k as f64 + 0.5) * d.bin_width;
        if x < center {
            l += m;
        } else {
            r += m;
        }
    }
    (r - l) / (r + l)
}

#[test]
fn default_dump_rests_covers_the_floor_under_the_release_and_is_balanced() {
    let s = Scenario::default();
    assert_eq!(
        s.coupling.mode,
        CouplingMode::Momentum,
        "momentum is the default"
    );
    let (xc, half) = (s.barge.center, 0.5 * s.barge.inner_width);
    let d = 0.003;
    let mut imb = vec![];
    for seed in 1..=4 {
        let o = run(s.coupling.mode, seed);
        assert_eq!(
            o.dump.ended_by,
            EndReason::Rest,
            "seed {seed}: still moving at {} s",
            o.dump.simulated_time
        );
        assert!(o.dump.simulated_time < s.run.end_time);
        let dep = &o.dump.deposit;
        // Covered: every bin of one diameter under the barge has a grain on it or beside it (a grain
        // resting on the floor has its top at d less its overlap of ~1e-8 m).
        let top = |k: usize| dep.thickness.get(k).copied().unwrap_or(0.0);
        let (first, last) = (dep.x0, dep.x0 + dep.thickness.len() as f64 * dep.bin_width);
        assert!(
            first < xc - half && last > xc + half,
            "seed {seed}: the deposit [{first:.3}, {last:.3}] m does not reach under the whole barge"
        );
        for k in 0..dep.thickness.len() {
            let x = dep.x0 + (k as f64 + 0.5) * dep.bin_width;
            if (x - xc).abs() <= half {
                let near = top(k.saturating_sub(1)).max(top(k)).max(top(k + 1));
                assert!(
                    near >= 0.9 * d,
                    "seed {seed}: bare floor under the barge at x = {x:.4} m"
                );
            }
        }
        imb.push(imbalance(&o, xc));
        println!(
            "seed {seed}: rest at {:.2} s, span95 {:.1} cm, imbalance {:+.3}",
            o.dump.simulated_time,
            dep.widths.span95 * 100.0,
            imb.last().unwrap()
        );
    }
    let n = imb.len() as f64;
    let mean = imb.iter().sum::<f64>() / n;
    let sd = (imb.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    assert!(
        mean.abs() <= 3.0 * sd / n.sqrt(),
        "mean imbalance {mean:+.3} is beyond three standard errors ({:.3}) of the seeds",
        sd / n.sqrt()
    );
    for (k, x) in imb.iter().enumerate() {
        assert!(
            x.abs() < 0.3,
            "seed {}: {x:+.3} of the mass thrown to one side",
            k + 1
        );
    }
}

#[test]
fn still_water_dump_rests_within_three_seconds() {
    let o = run(CouplingMode::None, 1);
    assert_eq!(o.dump.ended_by, EndReason::Rest);
    assert!(
        o.dump.simulated_time < 3.0,
        "still water: at rest only after {} s",
        o.dump.simulated_time
    );
}

#[test]
fn density_coupled_dump_rests_before_the_end_time() {
    let o = run(CouplingMode::Density, 1);
    assert_eq!(
        o.dump.ended_by,
        EndReason::Rest,
        "density coupling: still moving at {} s",
        o.dump.simulated_time
    );
}
