//! Contract: the DEM cuts its work into chunks of grains fixed by the problem, never
//! by the thread count, so a run gives the same bits on one thread, on two and on more than the
//! machine has: the DEM of a bed of several chunks (with and without rolling resistance, and with
//! the count changed mid-run), the 3D bed of spheres, a coupled dump run on the pool, and the 3D
//! fluid, whose momentum stage and pressure solve cut their jobs by planes of the grid.

use dumpsim::cosim::driver::{run_coupled_on, NoClock, Quiet};
use dumpsim::coupling::FluidInput;
use dumpsim::scenario::Scenario;

fn bed_digest(threads: usize) -> u64 {
    // 150 x 60 lattice cells: about 9,000 grains, five chunks of the force stage.
    let mut w = dumpsim::dem::bench_bed::hex_bed(150, 60, 4_928_459).unwrap();
    assert!(w.grains().len() > 2 * dumpsim::dem::GRAIN_CHUNK);
    w.set_workers(dumpsim::threads::workers(Some(threads)).unwrap());
    for _ in 0..300 {
        w.step(FluidInput::Still).unwrap();
    }
    assert!(
        w.active_contacts() > w.grains().len(),
        "a dense bed in contact"
    );
    w.digest()
}

#[test]
fn dem_bed_gives_the_same_bits_on_one_two_and_three_threads() {
    let one = bed_digest(1);
    for t in [2, 3] {
        assert_eq!(bed_digest(t), one, "{t} threads");
    }
    let mut serial = dumpsim::dem::bench_bed::hex_bed(150, 60, 4_928_459).unwrap();
    for _ in 0..300 {
        serial.step(FluidInput::Still).unwrap();
    }
    assert_eq!(serial.digest(), one, "the default serial workers");
}

#[test]
fn changing_the_thread_count_mid_run_changes_no_bits() {
    let mut switched = dumpsim::dem::bench_bed::hex_bed(150, 60, 11).unwrap();
    for t in [2, 1, 3] {
        switched.set_workers(dumpsim::threads::workers(Some(t)).unwrap());
        switched.steps(150, FluidInput::Still).unwrap();
    }
    let mut serial = dumpsim::dem::bench_bed::hex_bed(150, 60, 11).unwrap();
    serial.steps(450, FluidInput::Still).unwrap();
    assert_eq!(switched.digest(), serial.digest());
}

#[test]
fn dem_bed_with_rolling_resistance_gives_the_same_bits_on_one_and_two_threads() {
    let base = dumpsim::dem::bench_bed::hex_bed(150, 60, 7).unwrap();
    let mut params = *base.parameters();
    params.contact.rolling_friction = 0.25;
    params.contact.rolling_damping_ratio = 0.3;
    params.dt = 0.5e-4;
    let run = |t: usize| {
        let mut w =
            dumpsim::dem::DemWorld::new(base.grains().clone(), base.walls.clone(), params).unwrap();
        w.set_workers(dumpsim::threads::workers(Some(t)).unwrap());
        w.steps(300, FluidInput::Still).unwrap();
        w.digest()
    };
    assert_eq!(run(2), run(1));
}

/// The default load is one chunk, so this does not compare two ways of summing (the bed tests do):
/// it checks that a coupled run handed to the pool once per interval (`install`) ends on the bits
/// of the one-thread run.
#[test]
fn a_coupled_dump_on_the_pool_ends_on_the_one_thread_bits() {
    let mut s = Scenario::default();
    s.run.end_time = 0.3;
    s.water.depth = 0.3;
    let run = |t: usize| {
        let w = dumpsim::threads::workers(Some(t)).unwrap();
        let o = run_coupled_on(&s, &mut Quiet, &mut NoClock, w).unwrap();
        (o.dump.digest, o.fluid_digest, o.fluid_steps)
    };
    let one = run(1);
    assert!(one.2 > 0, "the fluid stepped");
    assert_eq!(run(2), one);
}

#[test]
fn zero_threads_is_refused_with_the_flag_name() {
    let e = dumpsim::threads::workers(Some(0)).unwrap_err();
    assert!(e.to_string().contains("--threads"), "{e}");
}

#[test]
fn sphere_bed_gives_the_same_bits_on_one_two_and_three_threads() {
    // 3D: 9 x 9 x 8 fcc cells, about 2,600 spheres in three chunks; rolling resistance on.
    let run = |threads: Option<usize>| {
        let w = dumpsim::dem::spheres::bench_bed::fcc_bed([9, 9, 8], 3).unwrap();
        let mut params = *w.params();
        params.contact.rolling_friction = 0.25;
        params.contact.rolling_damping_ratio = 0.3;
        params.dt = 0.5e-4;
        let mut w =
            dumpsim::dem::spheres::SphereWorld::new(w.grains.clone(), w.walls.clone(), params)
                .unwrap();
        assert!(w.grains.len() > 2 * 1024);
        if let Some(t) = threads {
            w.set_workers(dumpsim::threads::workers(Some(t)).unwrap());
        }
        w.steps(300).unwrap();
        assert!(w.contacts() > w.grains.len(), "a dense bed in contact");
        w.digest()
    };
    let serial = run(None);
    for t in [1, 2, 3] {
        assert_eq!(run(Some(t)), serial, "{t} threads");
    }
}

fn cube_digest(threads: Option<usize>, periodic: bool) -> u64 {
    // Walls, or periodic in y; 48 x 24 x 40 cells: two to four jobs in each stage.
    let mut f = dumpsim::fluid::three::setups::cavity3(400.0, [48, 24, 40], periodic).unwrap();
    if let Some(t) = threads {
        f.set_workers(dumpsim::threads::workers(Some(t)).unwrap());
    }
    for _ in 0..30 {
        f.step(0.01).unwrap();
    }
    assert!(f.kinetic_energy() > 0.0, "the lid drives a flow");
    f.digest()
}

#[test]
fn fluid_in_3d_gives_the_same_bits_on_one_two_and_three_threads() {
    for periodic in [false, true] {
        let serial = cube_digest(None, periodic);
        for t in [1, 2, 3] {
            assert_eq!(
                cube_digest(Some(t), periodic),
                serial,
                "{t} threads, periodic {periodic}"
            );
        }
    }
}
