//! Contract: bad dump input is refused before any time is spent (a depth that leaves no water below
//! the barge bottom, a load larger than the barge), and a run that blows up stops with the step, the
//! time and the grain id and keeps what it computed until then.

use dumpsim::cosim::driver::{run_coupled, run_released, CoupledError, NoClock, Quiet};
use dumpsim::math::vector;
use dumpsim::scenario::barge::BargeDump;
use dumpsim::scenario::barge::EndReason;
use dumpsim::scenario::Scenario;

#[test]
fn a_depth_without_water_below_the_barge_bottom_is_refused() {
    let mut s = Scenario::default();
    s.water.depth = 0.05;
    s.barge.bottom_height = -0.05;
    let e = s.validate().unwrap_err().to_string();
    assert!(
        e.contains("barge.bottom_height") && e.contains("water below"),
        "{e}"
    );
}

#[test]
fn a_load_larger_than_the_barge_is_refused_before_running() {
    let mut s = Scenario::default();
    s.grains.count = 3000;
    match run_coupled(&s, &mut Quiet, &mut NoClock) {
        Err(CoupledError::Dump(e)) => assert!(e.to_string().contains("grains.count"), "{e}"),
        other => panic!(
            "expected a scenario error, got {:?}",
            other.map(|o| o.dump.digest)
        ),
    }
}

#[test]
fn a_blow_up_names_step_time_and_grain_and_keeps_the_partial_outcome() {
    // A NaN appears in one grain's velocity mid-run (as an unstable set-up would produce).
    let mut s = Scenario::default();
    s.grains.count = 60;
    s.run.end_time = 1.0;
    let mut dump = BargeDump::new(&s).unwrap();
    let fill = dump.fill(&mut |_| {}).unwrap();
    dump.release();
    let id = dump.world.grains().id[7];
    dump.world.grains_mut().velocity[7] = vector(f64::NAN, 0.0);
    match run_released(dump, fill, &mut Quiet, &mut NoClock) {
        Err(CoupledError::Stopped { source, partial }) => {
            let m = source.to_string();
            assert!(
                m.contains("step")
                    && m.contains("t = ")
                    && m.contains(&format!("grain {id}"))
                    && m.contains("non-finite"),
                "{m}"
            );
            assert_eq!(partial.dump.ended_by, EndReason::Failed);
            assert_eq!(partial.dump.grains, 60);
        }
        Err(e) => panic!("expected a stop during the dump, got {e}"),
        Ok(o) => panic!("expected a blow-up, the run ended by {:?}", o.dump.ended_by),
    }
}
