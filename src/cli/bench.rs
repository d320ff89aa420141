//! `dumpsim bench`: throughput figures to compare with the anchors of ../shared/bench/.

use clap::Subcommand;
use dumpsim::cosim::topics::Topic;
use dumpsim::coupling::FluidInput;
use std::time::Instant;

/// Which benchmark.
#[derive(Debug, Subcommand)]
pub enum BenchWhich {
    /// Dense hexagonal bed (the LAMMPS anchor of ../shared/bench/): particle-steps per second, for
    /// each thread count asked (one thread is the figure to hold against LAMMPS on one rank).
    Dem {
        /// Thread counts, comma-separated; each runs the same bed from the start.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        threads: Vec<usize>,
        /// Lattice cells along x (LAMMPS `nx`).
        #[arg(long, default_value_t = 200)]
        nx: usize,
        /// Lattice cells along z (LAMMPS `ny`).
        #[arg(long, default_value_t = 100)]
        ny: usize,
        /// Steps per timed segment (LAMMPS runs 3000).
        #[arg(long, default_value_t = 3000)]
        steps: u64,
        /// Number of timed segments (LAMMPS runs 2).
        #[arg(long, default_value_t = 2)]
        segments: usize,
    },
    /// The default barge dump (coupled, in process): wall time, real-time factor, DEM/fluid/coupling
    /// split; with `--nodes`, as two node processes (`dumpsim run`), with the time of the exchange.
    Dump {
        /// Water depths (m), comma-separated (default: the scenario's).
        #[arg(long, value_delimiter = ',')]
        depths: Vec<f64>,
        /// Scenario (default: the embedded default), e.g. recordings/large-10k.toml.
        #[arg(long)]
        scenario: Option<std::path::PathBuf>,
        /// Run the DEM and the fluid as two node processes over DDS (run it in a network namespace)
        /// and split the wall time into DEM, fluid, exchange, fill and other (start-up, discovery).
        #[arg(long)]
        nodes: bool,
        #[command(flatten)]
        overrides: crate::cli::common::Overrides,
        /// Threads of the solvers (default: every core).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Lockstep round trip over DDS (grain states out, fluid samples back) and the default dump's wall
    /// time as two node processes against one process. Run it inside a network namespace.
    Transport {
        /// Grain counts, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "300,10000,100000")]
        grains: Vec<usize>,
        /// Round trips per grain count.
        #[arg(long, default_value_t = 200)]
        rounds: usize,
        /// Skip the whole-dump comparison.
        #[arg(long)]
        no_dump: bool,
    },
    /// The recorder's cost: the default dump as two node processes without and with the recorder
    /// node (one after the other, `--repeat` times), the recording's size, and replay throughput
    /// (decode only, and decode + Rerun .rrd) in MB/s of MCAP. Run it inside a network namespace.
    Record {
        /// Pairs of runs (without, with).
        #[arg(long, default_value_t = 1)]
        repeat: usize,
        /// Scenario (default: the embedded default).
        #[arg(long)]
        scenario: Option<std::path::PathBuf>,
    },
    /// Lid-driven cavity at Re = 1000, lid CFL 0.5 (the OpenFOAM anchor), one thread: cell-steps per second.
    Fluid {
        /// Cells per side.
        #[arg(long, default_value_t = 256)]
        cells: usize,
        /// Steps (the OpenFOAM script runs 200).
        #[arg(long, default_value_t = 200)]
        steps: u64,
        /// Relative residual of the pressure solve.
        #[arg(long, default_value_t = 1e-8)]
        tolerance: f64,
        /// Also time the tank grid of the default dump at these water depths (m, comma-separated),
        /// under the dump's own flow: the coupled dump is run to `--at`, then the fluid is stepped
        /// alone with the grains' forcing of that moment held. Each tank is timed at `--tolerance`
        /// and at the scenario's tolerance, each time taking turns with `--steps` steps of the
        /// cavity solved to the same tolerance, so that the ratio compares the same solve on the
        /// two grids under the same speed of the machine.
        #[arg(long, value_delimiter = ',')]
        tank: Vec<f64>,
        /// Time after the release at which the tank's flow is taken (s).
        #[arg(long, default_value_t = 0.3)]
        at: f64,
        /// Coupling intervals timed on each tank.
        #[arg(long, default_value_t = 100)]
        intervals: u64,
    },
}

/// UDP datagrams received and dropped because a socket's receive buffer was full, from the
/// `Udp:` lines of `/proc/net/snmp` (counters of the network namespace, since its creation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct UdpCounters {
    received: u64,
    dropped_full_buffer: u64,
}

impl UdpCounters {
    /// This namespace's counters now, where /proc is available.
    fn now() -> Option<Self> {
        Self::parse(&std::fs::read_to_string("/proc/net/snmp").ok()?)
    }

    /// From the text of `/proc/net/snmp`: a `Udp:` line of names, then one of values.
    fn parse(snmp: &str) -> Option<Self> {
        let mut udp = snmp.lines().filter(|l| l.starts_with("Udp:"));
        let (names, values) = (udp.next()?, udp.next()?);
        let field = |name: &str| -> Option<u64> {
            let i = names.split_whitespace().position(|n| n == name)?;
            values.split_whitespace().nth(i)?.parse().ok()
        };
        Some(Self {
            received: field("InDatagrams")?,
            dropped_full_buffer: field("RcvbufErrors")?,
        })
    }

    /// What changed from `before` to `now`, as a clause for the bench's lines.
    fn change(before: Option<Self>, now: Option<Self>) -> String {
        match (before, now) {
            (Some(b), Some(n)) => format!(
                "{} datagrams received, {} dropped for a full receive buffer",
                n.received.saturating_sub(b.received),
                n.dropped_full_buffer.saturating_sub(b.dropped_full_buffer)
            ),
            _ => "datagram counters unavailable".into(),
        }
    }
}

/// The datagram clause from `before` to now.
fn udp_since(before: Option<UdpCounters>) -> String {
    UdpCounters::change(before, UdpCounters::now())
}

/// Peak resident memory of this process (VmHWM, bytes), where /proc is available.
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

pub fn bench(which: BenchWhich) -> anyhow::Result<()> {
    match which {
        BenchWhich::Dem {
            threads,
            nx,
            ny,
            steps,
            segments,
        } => {
            for t in threads {
                bench_dem(nx, ny, steps, segments, t)?;
            }
            Ok(())
        }
        BenchWhich::Dump {
            depths,
            scenario,
            nodes,
            overrides,
            threads,
        } => {
            let s = crate::cli::common::load_scenario(scenario.as_ref(), &overrides)?;
            let depths = if depths.is_empty() {
                vec![s.water.depth]
            } else {
                depths
            };
            if nodes {
                bench_dump_nodes(&s, &depths, threads)
            } else {
                bench_dump(&s, &depths, threads)
            }
        }
        BenchWhich::Transport {
            grains,
            rounds,
            no_dump,
        } => bench_transport(&grains, rounds, no_dump),
        BenchWhich::Record { repeat, scenario } => bench_record(repeat, scenario),
        BenchWhich::Fluid {
            cells,
            steps,
            tolerance,
            tank,
            at,
            intervals,
        } => {
            bench_fluid(cells, steps, tolerance)?;
            for depth in tank {
                bench_tank(depth, at, intervals, cells, steps, tolerance)?;
            }
            Ok(())
        }
    }
}

fn bench_dem(
    nx: usize,
    ny: usize,
    steps: u64,
    segments: usize,
    threads: usize,
) -> anyhow::Result<()> {
    anyhow::ensure!(nx >= 2 && ny >= 2, "--nx and --ny must be at least 2");
    anyhow::ensure!(
        steps >= 1 && segments >= 1,
        "--steps and --segments must be at least 1"
    );
    let t0 = Instant::now();
    let mut world = dumpsim::dem::bench_bed::hex_bed(nx, ny, 4_928_459)?;
    world.set_workers(dumpsim::threads::workers(Some(threads))?);
    let n = world.grains.len();
    println!("dumpsim bench dem: hexagonal bed {nx} x {ny} cells, {n} grains, dt = 1e-4, {threads} thread(s) (set-up {:.2} s)", t0.elapsed().as_secs_f64());
    for seg in 0..segments {
        let builds0 = world.neighbors().builds;
        let t = Instant::now();
        world.steps(steps, FluidInput::Still)?;
        let secs = t.elapsed().as_secs_f64();
        let rate = n as f64 * steps as f64 / secs;
        println!(
            "  segment {}: {steps} steps in {secs:.3} s = {:.2} M particle-steps/s ({} contacts active, {} list builds, {} pairs listed)",
            seg + 1,
            rate / 1e6,
            world.active_contacts(),
            world.neighbors().builds - builds0,
            world.neighbors().pair_count()
        );
    }
    println!("  state digest {:016x}", world.digest());
    if let Some(b) = peak_rss_bytes() {
        println!(
            "  peak resident memory {:.1} MiB ({:.0} bytes per grain)",
            b as f64 / 1048576.0,
            b as f64 / n as f64
        );
    }
    Ok(())
}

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
fn pressure_label(direct: bool, iterations_a_step: f64) -> String {
    match (direct, iterations_a_step > 0.0) {
        (true, false) => "pressure by the direct solve, no MGPCG iteration".to_string(),
        (true, true) => {
            format!("direct solve then {iterations_a_step:.1} MGPCG iterations a step")
        }
        (false, _) => format!("{iterations_a_step:.1} MGPCG iterations a step"),
    }
}

/// Times `steps` steps of the cavity alone and prints its rate (the figure set against OpenFOAM).
fn bench_fluid(cells: usize, steps: u64, tolerance: f64) -> anyhow::Result<()> {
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
fn bench_tank(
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

/// The time from which 99 % of the grains rest, for the benches' first line.
fn resting_99(t: Option<f64>) -> String {
    t.map_or("-".to_string(), |t| format!("{t:.2} s"))
}

fn bench_dump(
    scenario: &dumpsim::scenario::Scenario,
    depths: &[f64],
    threads: Option<usize>,
) -> anyhow::Result<()> {
    use dumpsim::cosim::driver::{run_coupled_on, Clock, Quiet};
    let workers = dumpsim::threads::workers(threads)?;
    for &d in depths {
        let mut s = scenario.clone();
        s.water.depth = d;
        s.validate()?;
        let mut clock = crate::cli::common::WallClock::start();
        let o = run_coupled_on(&s, &mut Quiet, &mut clock, workers.clone())?;
        let wall = clock.now();
        let t = o.time;
        let fill = wall - t.dem - t.fluid - t.coupling;
        println!(
            "dumpsim bench dump: h = {d} m, {:?} coupling, {} thread(s), {} grains, {} x {} fluid cells: {:.3} s simulated ({:?}; 99 % at rest from {}) in {wall:.2} s wall, real-time factor {:.3}",
            o.mode, workers.count(), o.dump.grains, o.fluid_cells.0, o.fluid_cells.1, o.dump.simulated_time, o.dump.ended_by, resting_99(o.dump.resting_99), o.dump.simulated_time / wall
        );
        println!(
            "  split: fill {fill:.2} s ({:.1} %), DEM {:.2} s ({:.1} %), fluid {:.2} s ({:.1} %), coupling and bookkeeping {:.2} s ({:.1} %)",
            100.0 * fill / wall, t.dem, 100.0 * t.dem / wall, t.fluid, 100.0 * t.fluid / wall, t.coupling, 100.0 * t.coupling / wall
        );
        let dem_steps = o.intervals * o.substeps;
        let (nx, nz) = o.fluid_cells;
        println!(
            "  DEM: {dem_steps} steps of {:.3e} s, {:.2} M particle-steps/s; fluid: {} steps, {:.3} M cell-steps/s, {}",
            s.dem_time_step(),
            o.dump.grains as f64 * dem_steps as f64 / t.dem.max(1e-9) / 1e6,
            o.fluid_steps,
            (nx * nz) as f64 * o.fluid_steps as f64 / t.fluid.max(1e-9) / 1e6,
            pressure_label(
                dumpsim::fluid::pressure::solves_directly(nz, false),
                o.mean_pressure_iterations
            )
        );
    }
    Ok(())
}

/// `bench dump --nodes`: each depth as `dumpsim run` (two node processes), the wall time split
/// from the nodes' own accounts (`dem.json`, `fluid.json`): DEM = its advancing, fluid = its
/// commands, exchange = the DEM's waiting for samples less the fluid's time from taking the grain
/// states to publishing the samples (serial exchange: the DEM waits while the fluid answers),
/// fill = the DEM node's fill (the load settling in the closed barge), other = the rest (start-up,
/// discovery, output).
fn bench_dump_nodes(
    scenario: &dumpsim::scenario::Scenario,
    depths: &[f64],
    threads: Option<usize>,
) -> anyhow::Result<()> {
    use crate::cli::run::node_report;
    use anyhow::Context;
    let exe = std::env::current_exe()?;
    for &d in depths {
        let mut s = scenario.clone();
        s.water.depth = d;
        s.validate()?;
        let dir =
            std::env::temp_dir().join(format!("dumpsim-bench-dump-{}-{d}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let file = dir.join("scenario.toml");
        std::fs::write(&file, s.to_toml())?;
        let out = dir.join("run");
        let mut cmd = std::process::Command::new(&exe);
        cmd.args([
            "run",
            "--quiet",
            "--no-snapshots",
            "--no-record",
            "--scenario",
        ])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::null());
        if let Some(t) = threads {
            cmd.args(["--threads", &t.to_string()]);
        }
        let udp = UdpCounters::now();
        let t0 = Instant::now();
        let st = cmd.status().context("cannot start `dumpsim run`")?;
        let wall = t0.elapsed().as_secs_f64();
        anyhow::ensure!(
            st.success(),
            "the run at h = {d} m failed; see {}",
            out.display()
        );
        let dem: dumpsim::nodes::DemNodeOutcome = node_report(&out, "dem.json")?;
        let fluid: dumpsim::nodes::FluidNodeOutcome = node_report(&out, "fluid.json")?;
        let (dem_s, wait_s, fluid_s, answer_s) =
            (dem.compute_s, dem.wait_s, fluid.compute_s, fluid.answer_s);
        // The split partitions the DEM node's wall time: advancing, waiting for the samples (the
        // fluid answering, then the exchange: the rest of the wait), the fill, and the rest
        // (start-up, discovery, output). The fluid's work after publishing its samples (the
        // fields) overlaps the DEM's next interval and is shown apart. On one shared CPU the
        // fluid's clock can also run while the DEM holds the CPU, so its answering is capped at
        // the DEM's wait.
        let fluid_answer = answer_s.min(wait_s);
        let exchange = wait_s - fluid_answer;
        let fill_s = dem.fill_s;
        let other = (wall - dem_s - wait_s - fill_s).max(0.0);
        let overlapped = (fluid_s - answer_s).max(0.0);
        let (simulated, grains, steps) = (dem.dump.simulated_time, dem.dump.grains, dem.intervals);
        let pct = |x: f64| 100.0 * x / wall;
        println!(
            "dumpsim bench dump --nodes: h = {d} m, {grains} grains, two node processes: {simulated:.3} s simulated ({steps} coupling steps; 99 % at rest from {}) in {wall:.2} s wall, real-time factor {:.3}",
            resting_99(dem.dump.resting_99),
            simulated / wall
        );
        println!(
            "  node accounts: DEM advancing {dem_s:.3} s, waiting for samples {wait_s:.3} s; fluid from grain states to samples {answer_s:.3} s, computing {fluid_s:.3} s"
        );
        println!(
            "  split: DEM {dem_s:.3} s ({:.1} %), fluid {fluid_answer:.3} s ({:.1} %), exchange {exchange:.3} s ({:.1} %, {:.2} ms a step), fill {fill_s:.3} s ({:.1} %), other {other:.3} s ({:.1} %: start-up, discovery, output); the fluid's work after its answers (fields) {overlapped:.3} s, overlapping the DEM",
            pct(dem_s),
            pct(fluid_answer),
            pct(exchange),
            1e3 * exchange / (steps + 1) as f64,
            pct(fill_s),
            pct(other)
        );
        println!("  network: {}", udp_since(udp));
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(())
}

fn bench_transport(grains: &[usize], rounds: usize, no_dump: bool) -> anyhow::Result<()> {
    use dumpsim::cosim::messages::{FluidSampleSet, GrainStates, Parted, CONTRACT_VERSION};
    use dumpsim::cosim::wire::WireMessage;
    use dumpsim::transport::{publish_parts, DemLink, FluidLink, TransportConfig};
    use std::time::Duration;
    anyhow::ensure!(rounds >= 2, "--rounds must be at least 2");
    let ns = format!("/bench_{}", std::process::id());
    let cfg = TransportConfig::from_env(&ns, None)?;
    println!(
        "dumpsim bench transport: domain {}, namespace {ns}, discovery {:?}",
        cfg.domain, cfg.discovery
    );
    let mut dem = DemLink::new(cfg.clone())?;
    let per = cfg.part_grains();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop2 = stop.clone();
    let cfg2 = cfg.clone();
    let echo = std::thread::spawn(move || -> anyhow::Result<()> {
        let mut fl = FluidLink::new(cfg2)?;
        while !stop2.load(std::sync::atomic::Ordering::SeqCst) {
            if let Some(Ok(st)) = fl
                .states
                .take_until(Instant::now() + Duration::from_millis(50))
            {
                let n = st.len();
                let m = FluidSampleSet {
                    version: CONTRACT_VERSION,
                    step: st.step,
                    time: st.time,
                    first: 0,
                    total: n as u32,
                    u: vec![0.0; n],
                    w: vec![0.0; n],
                    density: vec![998.2; n],
                };
                publish_parts(&fl.samples, Topic::FluidSamples, m.parts(per))?;
            }
        }
        Ok(())
    });
    let mut step = 0u64;
    for &n in grains {
        let v = vec![0.001; n];
        let mk = |k: u64| GrainStates {
            version: CONTRACT_VERSION,
            step: k,
            time: 0.0,
            first: 0,
            total: n as u32,
            ids: (0..n as u32).collect(),
            x: v.clone(),
            z: v.clone(),
            vx: v.clone(),
            vz: v.clone(),
            omega: v.clone(),
            diameter: v.clone(),
            density: v.clone(),
            fluid_fx: v.clone(),
            fluid_fz: v.clone(),
            contact_fz: v.clone(),
        };
        let mut rtt = vec![];
        let warm = 10;
        let udp = UdpCounters::now();
        for r in 0..rounds + warm {
            step += 1;
            let parts = mk(step).wire_parts(per);
            let t = Instant::now();
            publish_parts(&dem.states, Topic::GrainStates, parts)?;
            let deadline = t + Duration::from_secs(if r < warm { 10 } else { 5 });
            loop {
                match dem.samples.take_until(deadline) {
                    Some(Ok(m)) if m.step == step => break,
                    Some(Ok(_)) => continue,
                    Some(Err((k, e))) => {
                        anyhow::bail!("refused a part of the samples of step {k}: {e}")
                    }
                    None if r < warm => {
                        // Discovery may still be under way: send again.
                        publish_parts(&dem.states, Topic::GrainStates, mk(step).wire_parts(per))?;
                        continue;
                    }
                    None => anyhow::bail!(
                        "no answer to round {r} with {n} grains within 5 s ({}; a full receive \
                         buffer makes RustDDS repair fragmented samples: see `net.core.rmem_max`)",
                        udp_since(udp)
                    ),
                }
            }
            if r >= warm {
                rtt.push(t.elapsed().as_secs_f64());
            }
        }
        rtt.sort_by(|a, b| a.total_cmp(b));
        let med = rtt[rtt.len() / 2];
        let p99 = rtt[((rtt.len() as f64 * 0.99) as usize).min(rtt.len() - 1)];
        // As they travel after step 0: in parts, ids, diameters and densities empty.
        let wire = mk(1).wire_parts(per);
        let bytes: usize = wire.iter().map(|p| p.to_cdr().len()).sum();
        println!("  {n:>7} grains ({:.2} MB of grain states in {} parts): round trip median {:.3} ms, p99 {:.3} ms over {rounds} rounds ({})", bytes as f64 / 1e6, wire.len(), med * 1e3, p99 * 1e3, udp_since(udp));
    }
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    echo.join()
        .map_err(|_| anyhow::anyhow!("echo thread panicked"))??;
    if !no_dump {
        // Both as the same command, with the same outputs, one after the other.
        let exe = std::env::current_exe()?;
        let mut times = vec![];
        let mut digests = vec![];
        for in_process in [true, false] {
            let dir = std::env::temp_dir()
                .join(format!("dumpsim-bench-{}-{in_process}", std::process::id()));
            let mut cmd = std::process::Command::new(&exe);
            cmd.args(["run", "--quiet", "--no-snapshots", "--no-record", "--out"])
                .arg(&dir)
                .stdout(std::process::Stdio::null());
            if in_process {
                cmd.arg("--in-process");
            }
            let t = Instant::now();
            let st = cmd.status()?;
            times.push(t.elapsed().as_secs_f64());
            anyhow::ensure!(
                st.success(),
                "the run (in process: {in_process}) failed; see {}",
                dir.display()
            );
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json"))?)?;
            digests.push(
                v["outcome"]["dump"]["digest"]
                    .as_str()
                    .unwrap_or("")
                    .to_string(),
            );
            let _ = std::fs::remove_dir_all(&dir);
        }
        println!(
            "  default dump (`dumpsim run`): in process {:.2} s, two processes {:.2} s (ratio {:.3}, {:+.1} %); final states identical: {}",
            times[0],
            times[1],
            times[1] / times[0],
            100.0 * (times[1] / times[0] - 1.0),
            digests[0] == digests[1]
        );
    }
    Ok(())
}

fn bench_record(repeat: usize, scenario: Option<std::path::PathBuf>) -> anyhow::Result<()> {
    let exe = std::env::current_exe()?;
    let base = std::env::temp_dir().join(format!("dumpsim-bench-record-{}", std::process::id()));
    std::fs::create_dir_all(&base)?;
    let (mut without, mut with) = (vec![], vec![]);
    let mut last_recording = None;
    for r in 0..repeat.max(1) {
        for record in [false, true] {
            let dir = base.join(format!("{r}-{record}"));
            let rec = dir.join("run.mcap");
            let mut cmd = std::process::Command::new(&exe);
            cmd.args(["run", "--quiet", "--no-snapshots", "--out"])
                .arg(&dir)
                .stdout(std::process::Stdio::null());
            if let Some(s) = &scenario {
                cmd.arg("--scenario").arg(s);
            }
            if record {
                cmd.arg("--record").arg(&rec);
            } else {
                cmd.arg("--no-record");
            }
            let t = Instant::now();
            let st = cmd.status()?;
            let secs = t.elapsed().as_secs_f64();
            anyhow::ensure!(st.success(), "the run failed; see {}", dir.display());
            println!(
                "run {r} {}: {secs:.2} s wall",
                if record {
                    "with recorder   "
                } else {
                    "without recorder"
                }
            );
            if record {
                with.push(secs);
                last_recording = Some(rec);
            } else {
                without.push(secs);
            }
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (a, b) = (mean(&without), mean(&with));
    println!(
        "default dump, two node processes: {a:.2} s without, {b:.2} s with the recorder: {:+.1} %",
        100.0 * (b - a) / a
    );
    let rec = last_recording.expect("at least one recorded run");
    let size = std::fs::metadata(&rec)?.len();
    // Decode only.
    let t = Instant::now();
    let mut reader = dumpsim::record::RecordingReader::open(&rec)?;
    let mut n = 0u64;
    while reader.next_item()?.is_some() {
        n += 1;
    }
    let decode = t.elapsed().as_secs_f64();
    // Decode and write a Rerun file.
    let rrd = rec.with_extension("rrd");
    let t = Instant::now();
    let stream = rerun::RecordingStreamBuilder::new("dumpsim")
        .with_blueprint(dumpsim::replay::blueprint())
        .save(&rrd)?;
    let report = dumpsim::replay::replay(
        dumpsim::record::RecordingReader::open(&rec)?,
        stream,
        &mut |_| {},
    )?;
    let full = t.elapsed().as_secs_f64();
    let mb = size as f64 / 1e6;
    println!(
        "recording {}: {mb:.1} MB, {} messages ({n} items)",
        rec.display(),
        report.messages
    );
    println!(
        "replay: decode only {:.2} s ({:.1} MB/s); to Rerun {:.2} s ({:.1} MB/s), .rrd {:.1} MB",
        decode,
        mb / decode,
        full,
        mb / full,
        std::fs::metadata(&rrd)?.len() as f64 / 1e6
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::UdpCounters;

    /// The `Udp:` lines as Linux 6 prints them (names, then values), with `UdpLite:` after.
    const SNMP: &str = "Ip: Forwarding DefaultTTL\nIp: 1 64\n\
        Udp: InDatagrams NoPorts InErrors OutDatagrams RcvbufErrors SndbufErrors InCsumErrors IgnoredMulti MemErrors\n\
        Udp: 431502 170 148411 580077 148405 0 0 0 0\n\
        UdpLite: InDatagrams NoPorts InErrors OutDatagrams RcvbufErrors SndbufErrors InCsumErrors IgnoredMulti MemErrors\n\
        UdpLite: 7 0 0 0 9 0 0 0 0\n";

    #[test]
    fn datagram_counters_are_read_by_name_from_the_udp_lines() {
        let c = UdpCounters::parse(SNMP).expect("counters");
        assert_eq!(
            c,
            UdpCounters {
                received: 431_502,
                dropped_full_buffer: 148_405
            }
        );
        let before = UdpCounters {
            received: 31_000,
            dropped_full_buffer: 5,
        };
        assert_eq!(
            UdpCounters::change(Some(before), Some(c)),
            "400502 datagrams received, 148400 dropped for a full receive buffer"
        );
        assert_eq!(
            UdpCounters::change(None, Some(c)),
            "datagram counters unavailable"
        );
    }

    #[test]
    fn datagram_counters_are_absent_without_a_udp_line_of_values() {
        assert_eq!(UdpCounters::parse("Ip: Forwarding\nIp: 1\n"), None);
        assert_eq!(UdpCounters::parse("Udp: InDatagrams RcvbufErrors\n"), None);
        assert_eq!(
            UdpCounters::parse("Udp: InDatagrams NoPorts\nUdp: 3 4\n"),
            None
        );
    }
}
