//! Contract: the physics bits of the default scenario do not change unnoticed. The default dump
//! (embedded scenario, its seed) is filled, released and run for its first 0.05 s (10 coupling
//! intervals, 1,000 DEM sub-steps); the digests of the filled load, of the final grains (every
//! position, velocity, spin and contact history) and of the final fluid state must equal the ones
//! committed in `tests/golden/default_scenario_first_steps.txt` (a snapshot test in the manner of
//! rapier's).
//!
//! The rule when it fails: a change that was *meant* to change the physics (a law, a default, the
//! order of a sum) updates the file by running this test with `DUMPSIM_BLESS=1` and commits it in
//! the same commit, whose message says why the bits changed; any other change that fails here has
//! changed the physics by accident. (The digests are of IEEE-754 bit patterns on this toolchain and
//! this machine's libm; a different libm may change the last bits of `exp`/`ln` and so the file.)

use dumpsim::cosim::driver::{run_released, NoClock, Quiet};
use dumpsim::scenario::barge::BargeDump;
use dumpsim::scenario::Scenario;

const GOLDEN: &str = "tests/golden/default_scenario_first_steps.txt";

fn measured() -> String {
    let mut s = Scenario::default();
    s.run.end_time = 0.05;
    let mut dump = BargeDump::new(&s).unwrap();
    let fill = dump.fill(&mut |_| {}).unwrap();
    let filled = format!("{:016x}", dump.world.digest());
    dump.release();
    let out = run_released(dump, fill, &mut Quiet, &mut NoClock).unwrap();
    format!(
        "scenario {:016x}\nfilled {filled}\ngrains {}\nfluid {}\nintervals {}\n",
        s.digest(),
        out.dump.digest,
        out.fluid_digest,
        out.intervals
    )
}

#[test]
fn default_scenario_first_steps_give_the_committed_bits() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(GOLDEN);
    let now = measured();
    if std::env::var_os("DUMPSIM_BLESS").is_some() {
        std::fs::write(&path, &now).unwrap();
        eprintln!("wrote {GOLDEN}:\n{now}");
        return;
    }
    let committed = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {GOLDEN} ({e}); create it with DUMPSIM_BLESS=1"));
    assert_eq!(
        now, committed,
        "the physics bits changed (left: now, right: {GOLDEN}); if that was meant, rerun with \
         DUMPSIM_BLESS=1 and commit the file with the reason"
    );
}
