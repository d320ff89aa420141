//! Contract: the same scenario and seed give bit-identical states (digest of every position,
//! velocity, spin and contact history), and another seed gives another state. Checked for the DEM in
//! still water (coupling `none`), through the same driver as the coupled run.

use dumpsim::cosim::driver::{run_released, NoClock, Quiet};
use dumpsim::cosim::fluid_side::CouplingMode;
use dumpsim::scenario::barge::BargeDump;
use dumpsim::scenario::Scenario;

fn scenario(seed: u64, count: usize, end: f64) -> Scenario {
    let mut s = Scenario::default();
    s.grains.seed = seed;
    s.grains.count = count;
    s.run.end_time = end;
    s.coupling.mode = CouplingMode::None;
    s
}

fn digest_after_release(seed: u64, end: f64) -> (String, String) {
    let s = scenario(seed, 120, end);
    let mut dump = BargeDump::new(&s).unwrap();
    let fill = dump.fill(&mut |_| {}).unwrap();
    let after_fill = format!("{:016x}", dump.world.digest());
    dump.release();
    let out = run_released(dump, fill, &mut Quiet, &mut NoClock).unwrap();
    (after_fill, out.dump.digest)
}

#[test]
fn same_seed_same_bits_other_seed_other_bits() {
    let a = digest_after_release(7, 0.15);
    let b = digest_after_release(7, 0.15);
    assert_eq!(a, b);
    let c = digest_after_release(8, 0.15);
    assert_ne!(a.0, c.0);
    assert_ne!(a.1, c.1);
}

#[test]
fn a_cloned_world_continues_bit_identically() {
    let s = scenario(1, 80, 0.05);
    let mut dump = BargeDump::new(&s).unwrap();
    let fill = dump.fill(&mut |_| {}).unwrap();
    dump.release();
    let twin = dump.clone();
    let a = run_released(dump, fill.clone(), &mut Quiet, &mut NoClock).unwrap();
    let b = run_released(twin, fill, &mut Quiet, &mut NoClock).unwrap();
    assert_eq!(a.dump.digest, b.dump.digest);
}
