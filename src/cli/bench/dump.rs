//! `dumpsim bench dump`: the default dump's wall time and its split, in one process or as node
//! processes with the exchange.

use super::fluid::pressure_label;
use super::*;

/// The time from which 99 % of the grains rest, for the benches' first line.
fn resting_99(t: Option<f64>) -> String {
    t.map_or("-".to_string(), |t| format!("{t:.2} s"))
}

/// `bench dump --dimensions 3`: the 3D dump in one process per depth, its wall time split into the
/// fill, the DEM's sub-steps, the fluid's steps and the exchange (sampling, reaction, deposition).
pub(super) fn bench_dump3(
    scenario: &dumpsim::scenario::Scenario,
    depths: &[f64],
    threads: Option<usize>,
) -> anyhow::Result<()> {
    use dumpsim::cosim::driver::Clock;
    let workers = dumpsim::threads::workers(threads)?;
    for &d in depths {
        let mut s = scenario.clone();
        s.water.depth = d;
        s.validate()?;
        let mut clock = crate::cli::common::WallClock::start();
        let o = dumpsim::cosim::dump3::run_dump3(
            &s,
            workers.clone(),
            &mut dumpsim::cosim::driver::Quiet,
            &mut clock,
        )?;
        let wall = clock.now();
        let t = o.time;
        // The driver's clock runs from step 0: what comes before it is the fill.
        let fill = wall - t.dem - t.fluid - t.coupling;
        let [nx, ny, nz] = o.cells;
        println!(
            "dumpsim bench dump --dimensions 3: h = {d} m, {:?} coupling, {} thread(s), {} spheres, {nx} x {ny} x {nz} fluid cells: {:.3} s simulated ({:?}; 99 % at rest from {}) in {wall:.2} s wall, real-time factor {:.4}",
            s.coupling.mode, workers.count(), o.spheres, o.simulated_time, o.ended_by, resting_99(o.resting_99), o.simulated_time / wall
        );
        let pc = |x: f64| 100.0 * x / wall;
        println!(
            "  split: fill {fill:.2} s ({:.1} %), DEM {:.2} s ({:.1} %), fluid {:.2} s ({:.1} %), exchange {:.2} s ({:.1} %)",
            pc(fill), t.dem, pc(t.dem), t.fluid, pc(t.fluid), t.coupling, pc(t.coupling)
        );
        let fluid_steps = o.fluid_steps;
        println!(
            "  DEM: {} steps of {:.3e} s after the fill, {:.2} M particle-steps/s; fluid: {fluid_steps} steps, {:.3} M cell-steps/s; digests spheres {}, fluid {}",
            o.steps,
            o.dt,
            o.steps as f64 * o.spheres as f64 / t.dem.max(1e-12) / 1e6,
            fluid_steps as f64 * (nx * ny * nz) as f64 / t.fluid.max(1e-12) / 1e6,
            o.digest,
            o.fluid_digest
        );
    }
    Ok(())
}

pub(super) fn bench_dump(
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
pub(super) fn bench_dump_nodes(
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
        let dem = NodeRun::read(&out, s.dimensions)?;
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
        let (simulated, grains, steps) = (dem.simulated_time, dem.grains, dem.intervals);
        let pct = |x: f64| 100.0 * x / wall;
        println!(
            "dumpsim bench dump --nodes: h = {d} m, {grains} {}, two node processes: {simulated:.3} s simulated ({steps} coupling steps; 99 % at rest from {}) in {wall:.2} s wall, real-time factor {:.3}",
            if s.dimensions == 3 { "spheres (3D)" } else { "grains" },
            resting_99(dem.resting_99),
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
        println!(
            "  digests: grains {}, fluid {}",
            dem.digest, fluid.report.fluid_digest
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(())
}

/// What `bench dump --nodes` reads from the DEM node's `dem.json`, in 2D or 3D.
struct NodeRun {
    compute_s: f64,
    wait_s: f64,
    fill_s: f64,
    intervals: u64,
    simulated_time: f64,
    grains: usize,
    resting_99: Option<f64>,
    digest: String,
}

impl NodeRun {
    fn read(out: &std::path::Path, dimensions: u8) -> anyhow::Result<Self> {
        use crate::cli::run::node_report;
        use dumpsim::nodes::DemNodeOutcome;
        Ok(if dimensions == 3 {
            let d: DemNodeOutcome<dumpsim::cosim::dump3::Dump3Outcome> =
                node_report(out, "dem.json")?;
            NodeRun {
                compute_s: d.compute_s,
                wait_s: d.wait_s,
                fill_s: d.fill_s,
                intervals: d.intervals,
                simulated_time: d.dump.simulated_time,
                grains: d.dump.spheres,
                resting_99: d.dump.resting_99,
                digest: d.dump.digest,
            }
        } else {
            let d: DemNodeOutcome = node_report(out, "dem.json")?;
            NodeRun {
                compute_s: d.compute_s,
                wait_s: d.wait_s,
                fill_s: d.fill_s,
                intervals: d.intervals,
                simulated_time: d.dump.simulated_time,
                grains: d.dump.grains,
                resting_99: d.dump.resting_99,
                digest: d.dump.digest,
            }
        })
    }
}
