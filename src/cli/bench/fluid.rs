//! `dumpsim bench fluid`: the lid-driven cavity of the OpenFOAM anchor (`bench/openfoam_cavity.sh`),
//! cell-steps per second, then the default dump's tank grids.

use super::*;

/// The OpenFOAM anchor's case: the lid-driven cavity at Re = 1000, lid CFL 0.5.
struct Cavity {
    f: dumpsim::fluid::FluidWorld,
    dt: f64,
    cells: usize,
}

/// Time spent, pressure iterations and steps of some cavity steps.
#[derive(Default)]
struct CavityTally {
    secs: f64,
    momentum: f64,
    pressure: f64,
    iterations: usize,
    steps: u64,
    worst_factor: f64,
}

impl Cavity {
    fn new(cells: usize, tolerance: f64) -> anyhow::Result<Self> {
        let mut f = dumpsim::fluid::setups::cavity(1000.0, cells)?;
        f.params.tolerance = tolerance;
        let dt = 0.5 * f.grid.dx; // lid CFL 0.5 with U = 1
        let viscous = 0.8 / (2.0 * f.params.viscosity * 2.0 / (f.grid.dx * f.grid.dx));
        anyhow::ensure!(
            dt <= viscous,
            "--cells {cells}: the lid-CFL-0.5 step {dt:.3e} s is above the explicit viscous limit {viscous:.3e} s of the cavity at Re = 1000 (the step would blow up); use --cells {} or fewer",
            (cells as f64 * f.grid.dx / (2.5 * f.params.viscosity)).floor()
        );
        Ok(Self { f, dt, cells })
    }

    fn steps(&mut self, steps: u64, tally: &mut CavityTally) -> anyhow::Result<()> {
        let all = Instant::now();
        for _ in 0..steps {
            let t = Instant::now();
            self.f.fill_ghosts();
            self.f.momentum(self.dt);
            tally.momentum += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let s = self.f.project(self.dt)?;
            tally.pressure += t.elapsed().as_secs_f64();
            tally.iterations += s.iterations;
            tally.worst_factor = tally.worst_factor.max(s.factor_per_cycle());
        }
        tally.secs += all.elapsed().as_secs_f64();
        tally.steps += steps;
        Ok(())
    }

    fn rate(&self, tally: &CavityTally) -> f64 {
        (self.cells * self.cells) as f64 * tally.steps as f64 / tally.secs
    }
}

/// How the pressure was solved, for the benches: the direct solve alone, or MGPCG's iterations a step
/// (after the direct solve where that is used).
pub(super) fn pressure_label(direct: bool, iterations_a_step: f64) -> String {
    match (direct, iterations_a_step > 0.0) {
        (true, false) => "pressure by the direct solve, no MGPCG iteration".to_string(),
        (true, true) => {
            format!("direct solve then {iterations_a_step:.1} MGPCG iterations a step")
        }
        (false, _) => format!("{iterations_a_step:.1} MGPCG iterations a step"),
    }
}

/// Times `steps` steps of the cavity alone and prints its rate (the figure set against OpenFOAM).
pub(super) fn bench_fluid(cells: usize, steps: u64, tolerance: f64) -> anyhow::Result<()> {
    anyhow::ensure!(steps >= 1, "--steps must be at least 1");
    let mut c = Cavity::new(cells, tolerance)?;
    let mut tally = CavityTally::default();
    c.steps(steps, &mut tally)?;
    let rate = c.rate(&tally);
    println!("dumpsim bench fluid: cavity Re = 1000, {cells}x{cells} cells, lid CFL 0.5, {steps} steps, pressure to relative residual {tolerance:.0e}, one thread");
    println!(
        "  {steps} steps in {:.3} s = {:.3} M cell-steps/s; pressure {:.1} % of the time ({}); advection+diffusion {:.1} %",
        tally.secs,
        rate / 1e6,
        100.0 * tally.pressure / tally.secs,
        if tally.iterations == 0 {
            pressure_label(c.f.pressure_direct(), 0.0)
        } else {
            format!(
                "{}, worst convergence factor {:.3} per cycle, {} levels",
                pressure_label(c.f.pressure_direct(), tally.iterations as f64 / steps as f64),
                tally.worst_factor,
                c.f.multigrid_depth()
            )
        },
        100.0 * tally.momentum / tally.secs
    );
    Ok(())
}

/// Blocks in which the tank and the cavity take turns, so that a change of the machine's speed
/// during the measurement falls on both.
const TURNS: u64 = 10;

/// The fluid of the default dump at water depth `depth`, taken `at` seconds after the release and
/// stepped alone for `intervals` coupling intervals with the grains' forcing of that moment held,
/// at the cavity's tolerance and at the scenario's. At each tolerance the tank's intervals and
/// `cavity_steps` steps of a fresh cavity solved to the same tolerance are cut into [`TURNS`]
/// blocks, and the four runs take turns block by block, so each rate is measured over the same
/// stretch of the machine's time; the tank at the scenario's tolerance is also compared with the
/// cavity at the cavity's.
pub(super) fn bench_tank(
    depth: f64,
    at: f64,
    intervals: u64,
    cells: usize,
    cavity_steps: u64,
    tolerance: f64,
) -> anyhow::Result<()> {
    use dumpsim::cosim::driver::{run_coupled, DemSide, NoClock, Observer};
    use dumpsim::cosim::fluid_side::FluidSide;
    anyhow::ensure!(
        at > 0.0 && at.is_finite(),
        "--at must be positive, got {at}"
    );
    anyhow::ensure!(intervals >= 1, "--intervals must be at least 1");
    struct Capture(Option<FluidSide>);
    impl Observer for Capture {
        fn interval(&mut self, _step: u64, _dem: &DemSide, fluid: &FluidSide) {
            self.0 = Some(fluid.clone());
        }
    }
    let mut s = crate::cli::common::load_scenario(None, &Default::default())?;
    s.water.depth = depth;
    s.run.end_time = at;
    s.coupling.interval = s.coupling.interval.min(at);
    s.validate()?;
    let mut cap = Capture(None);
    run_coupled(&s, &mut cap, &mut NoClock)?;
    let start = cap
        .0
        .ok_or_else(|| anyhow::anyhow!("the dump ended before its first coupling interval"))?;
    let (nx, nz) = (start.fluid.grid.nx, start.fluid.grid.nz);
    println!(
        "dumpsim bench fluid --tank {depth}: {nx} x {nz} cells ({} levels, coarsest {:?}), the default dump's flow at t = {at} s, {intervals} intervals, one thread, in {TURNS} turns with {cavity_steps} steps of the {cells}x{cells} cavity at the same tolerance",
        start.fluid.multigrid_depth(),
        start.fluid.coarsest_cells(),
    );
    // Both tolerances' tanks and cavities take turns within each block of the measurement.
    struct Run {
        label: &'static str,
        tol: f64,
        tank: FluidSide,
        secs: f64,
        cavity: Cavity,
        tally: CavityTally,
    }
    let mut runs = vec![];
    let direct = start.fluid.pressure_direct();
    let mut cases = vec![
        ("at the cavity's tolerance", tolerance, false),
        (
            "at the scenario's tolerance",
            start.fluid.params.tolerance,
            false,
        ),
    ];
    if direct {
        cases.push((
            "MGPCG alone, at the scenario's tolerance",
            start.fluid.params.tolerance,
            true,
        ));
    }
    for (label, tol, multigrid_only) in cases {
        let mut tank = start.clone();
        tank.fluid.params.tolerance = tol;
        if multigrid_only {
            tank.fluid.use_multigrid_only();
        }
        runs.push(Run {
            label,
            tol,
            tank,
            secs: 0.0,
            cavity: Cavity::new(cells, tol)?,
            tally: CavityTally::default(),
        });
    }
    let (steps0, iters0) = (start.fluid_steps, start.pressure_iterations);
    for turn in 0..TURNS {
        let share = |total: u64| total * (turn + 1) / TURNS - total * turn / TURNS;
        for r in runs.iter_mut() {
            r.cavity.steps(share(cavity_steps), &mut r.tally)?;
            let t = Instant::now();
            for _ in 0..share(intervals) {
                r.tank.advance()?;
            }
            r.secs += t.elapsed().as_secs_f64();
        }
    }
    let own_cavity = runs[0].cavity.rate(&runs[0].tally);
    for r in &runs {
        let steps = r.tank.fluid_steps - steps0;
        let rate = (nx * nz) as f64 * steps as f64 / r.secs;
        let cavity_rate = r.cavity.rate(&r.tally);
        let against_own = if r.tol == tolerance {
            String::new()
        } else {
            format!(
                "; the cavity at {tolerance:.0e} / this tank = {:.2}",
                own_cavity / rate
            )
        };
        println!(
            "  {} {:.0e}: {steps} steps in {:.3} s = {:.3} M cell-steps/s ({}); the cavity beside it {:.3} M cell-steps/s ({}); cavity / tank = {:.2}{against_own}",
            r.label,
            r.tol,
            r.secs,
            rate / 1e6,
            pressure_label(
                r.tank.fluid.pressure_direct(),
                (r.tank.pressure_iterations - iters0) as f64 / steps.max(1) as f64
            ),
            cavity_rate / 1e6,
            pressure_label(
                r.cavity.f.pressure_direct(),
                r.tally.iterations as f64 / r.tally.steps.max(1) as f64
            ),
            cavity_rate / rate
        );
    }
    Ok(())
}

/// Times `steps` steps of the 3D cavity at Re = 1000 (N³ cells, the lid along x, lid CFL 0.5), the
/// figure set against OpenFOAM's icoFoam on the same cube (`bench/openfoam_cavity3d.sh`).
pub(super) fn bench_fluid3(cells: usize, steps: u64, threads: usize) -> anyhow::Result<()> {
    use dumpsim::fluid::three::setups::cavity3;
    anyhow::ensure!(steps >= 1, "--steps must be at least 1");
    anyhow::ensure!(cells >= 4, "--cells must be at least 4 for --dimensions 3");
    let mut f = cavity3(1000.0, [cells; 3], false)?;
    f.set_workers(dumpsim::threads::workers(Some(threads))?);
    let dt = 0.5 * f.grid.size[0];
    let viscous = f.stable_dt();
    anyhow::ensure!(
        dt <= viscous,
        "--cells {cells}: the lid-CFL-0.5 step {dt:.3e} s is above the explicit viscous limit {viscous:.3e} s of the cube at Re = 1000"
    );
    let (mut worst_div, mut worst_res): (f64, f64) = (0.0, 0.0);
    let t = Instant::now();
    for _ in 0..steps {
        let r = f.step_checked(dt)?;
        worst_div = worst_div.max(r.divergence);
        worst_res = worst_res.max(r.residual);
    }
    let secs = t.elapsed().as_secs_f64();
    let n = (cells * cells * cells) as f64;
    println!("dumpsim bench fluid --dimensions 3: cube cavity Re = 1000, {cells}^3 cells, lid CFL 0.5, {steps} steps, direct pressure solve, {threads} thread(s)");
    println!(
        "  {steps} steps in {secs:.3} s = {:.3} M cell-steps/s; after each projection max |div u| <= {worst_div:.2e} 1/s, relative residual <= {worst_res:.1e}; state digest {:016x}",
        n * steps as f64 / secs / 1e6,
        f.digest()
    );
    if let Some(b) = peak_rss_bytes() {
        println!(
            "  peak resident memory {:.1} MiB ({:.0} bytes per cell)",
            b as f64 / 1048576.0,
            b as f64 / n
        );
    }
    Ok(())
}
