//! `dumpsim run` of a 3D scenario (`dimensions = 3`): the coupled dump as two node processes (or in
//! one, `--in-process`; [`dumpsim::cosim::dump3`]), with the recording, `summary.json`, the
//! profile across the barge, the descent, the plan view of the deposit and vertical sections.

use super::{DrawSection, RunArgs};
use crate::cli::common::{bar, WallClock};
use anyhow::Context;
use dumpsim::cosim::driver::{Clock, DemPart, Observer, TimeSplit};
use dumpsim::cosim::dump3::{Dump3Error, Dump3Outcome};
use dumpsim::cosim::side3::{DemSide3, FluidSide3};
use dumpsim::nodes::{DemNodeOutcome, FluidNodeOutcome};
use dumpsim::report::{Descent, ProfileCurve};
use dumpsim::scenario::barge3::Progress;
use dumpsim::scenario::Scenario;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Everything the 3D `summary.json` holds.
#[derive(Debug, Serialize)]
struct Summary3<'a> {
    scenario: &'a str,
    dimensions: u8,
    depth_m: f64,
    tank_length_m: f64,
    barge_length_m: f64,
    /// Whether the run was stopped (Ctrl-C) before its end.
    stopped: bool,
    outcome: &'a Dump3Outcome,
    wall_time_s: f64,
    real_time_factor: f64,
}

/// Runs the 3D dump of `scenario` into `out`: as two node processes (the default, as in 2D) or
/// in one process (`--in-process`), recorded unless `--no-record`.
pub fn run(
    args: &RunArgs,
    scenario: &Scenario,
    out: &Path,
    resume: Option<&super::resume::Resume>,
) -> anyhow::Result<()> {
    let lb = dumpsim::scenario::barge3::barge_length(scenario);
    let spheres = dumpsim::scenario::barge3::sphere_count(scenario);
    if !args.in_process {
        tracing::info!(scenario = %scenario.name, spheres, out = %out.display(), "3D barge dump, as two nodes");
        let run = super::launch::launch_with(args, scenario, out, collect3, resume)?;
        let note = format!(
            "  (DEM and fluid ran as two ROS 2 node processes, namespace {}; logs dem.log and fluid.log)",
            run.namespace
        );
        let figures = super::launch::snapshot_files(out);
        return finish(
            scenario,
            &run.outcome,
            run.wall,
            out,
            figures,
            run.recorded,
            Some(&note),
            lb,
        );
    }
    tracing::info!(scenario = %scenario.name, spheres, out = %out.display(), "3D barge dump, in process");
    crate::cli::signals::install();
    let mut clock = WallClock::start();
    let mut obs = super::Watch::new(bar(args.quiet), args.snapshots.clone(), out.to_path_buf());
    let rec_path = super::recording_path(args, scenario);
    let mut recorder = crate::cli::record::InProcessRecorder::new(
        scenario,
        rec_path.as_deref(),
        &args.recording,
        20,
    )?
    .with_checkpoints(args.checkpoint_every);
    let workers = dumpsim::threads::workers(args.threads)?;
    let result = match resume {
        Some(r) => {
            r.begin_in_process(&mut obs.snaps, &mut recorder);
            dumpsim::cosim::dump3::resume_dump3(
                scenario,
                &r.dem,
                &r.fluid,
                workers,
                &mut crate::cli::record::Both(&mut obs, &mut recorder),
                &mut clock,
            )
        }
        None => dumpsim::cosim::dump3::run_dump3(
            scenario,
            workers,
            &mut crate::cli::record::Both(&mut obs, &mut recorder),
            &mut clock,
        ),
    };
    let recorded = recorder.finish();
    obs.bar.finish_and_clear();
    let outcome = match result {
        Ok(o) => o,
        Err(Dump3Error::Stopped { source, partial }) => {
            super::report_recording(&recorded);
            let path = write_summary(scenario, &partial, clock.now(), out, true, lb)?;
            anyhow::bail!(
                "the run stopped: {source}; what it computed until then is in {}",
                path.display()
            );
        }
        Err(e) => return Err(e.into()),
    };
    let figures = std::mem::take(&mut obs.snaps.written);
    finish(
        scenario,
        &outcome,
        clock.now(),
        out,
        figures,
        recorded,
        None,
        lb,
    )
}

/// The end of a 3D run: `summary.json`, the summary on the terminal, the figures and the
/// recording.
#[allow(clippy::too_many_arguments)]
fn finish(
    scenario: &Scenario,
    outcome: &Dump3Outcome,
    wall: f64,
    out: &Path,
    mut written: Vec<PathBuf>,
    recorded: anyhow::Result<Option<dumpsim::record::RecordingSummary>>,
    note: Option<&str>,
    lb: f64,
) -> anyhow::Result<()> {
    let path = write_summary(scenario, outcome, wall, out, false, lb)?;
    std::fs::write(out.join("scenario.toml"), scenario.to_toml())
        .with_context(|| format!("cannot write the scenario into {}", out.display()))?;
    print_summary(scenario, outcome, wall, lb);
    if let Some(n) = note {
        println!("{n}");
    }
    println!("summary written to {}", path.display());
    written.extend(figures(scenario, outcome, out));
    written.sort();
    for f in &written {
        println!("figure written to {}", f.display());
    }
    super::report_recording(&recorded);
    recorded.map(|_| ())
}

/// Writes `summary.json` (or, for a run stopped before its end, `summary-partial.json`).
fn write_summary(
    scenario: &Scenario,
    outcome: &Dump3Outcome,
    wall: f64,
    out: &Path,
    stopped: bool,
    lb: f64,
) -> anyhow::Result<PathBuf> {
    let summary = Summary3 {
        scenario: &scenario.name,
        dimensions: 3,
        depth_m: scenario.water.depth,
        tank_length_m: scenario.tank.length,
        barge_length_m: lb,
        stopped,
        outcome,
        wall_time_s: wall,
        real_time_factor: outcome.simulated_time / wall,
    };
    let name = if stopped {
        "summary-partial.json"
    } else {
        "summary.json"
    };
    let path = out.join(name);
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

/// The 3D run's outcome from the nodes' `dem.json` and `fluid.json` (a user's fluid node
/// reports nothing): the DEM's, with the fluid's digest and steps, and the wall time split into
/// the DEM's computing, the fluid's and the exchange (what the DEM waited beyond the fluid's
/// answers).
fn collect3(args: &RunArgs, _s: &Scenario, out: &Path) -> anyhow::Result<Dump3Outcome> {
    let d: DemNodeOutcome<Dump3Outcome> = super::launch::node_report(out, "dem.json")?;
    let f: FluidNodeOutcome = match &args.fluid_cmd {
        None => super::launch::node_report(out, "fluid.json")?,
        Some(_) => super::launch::no_fluid_report(d.intervals, "n/a (external fluid node)"),
    };
    Ok(merged(d, f))
}

/// The DEM node's 3D outcome completed by the fluid node's report.
fn merged(d: DemNodeOutcome<Dump3Outcome>, f: FluidNodeOutcome) -> Dump3Outcome {
    let mut o = d.dump;
    o.fluid_digest = f.report.fluid_digest;
    o.fluid_steps = f.report.fluid_steps;
    o.time = TimeSplit {
        dem: d.compute_s,
        fluid: f.answer_s,
        coupling: (d.wait_s - f.answer_s).max(0.0),
    };
    o
}

/// After a stop of the nodes: `summary-partial.json` from the DEM node's `dem-partial.json`, or
/// `None` when the DEM stopped before the dump.
pub(super) fn partial_summary(scenario: &Scenario, out: &Path) -> Option<PathBuf> {
    let d: DemNodeOutcome<Dump3Outcome> =
        super::launch::node_report(out, "dem-partial.json").ok()?;
    let wall = d.fill_s + d.compute_s + d.wait_s;
    let f = super::launch::no_fluid_report(d.intervals, "n/a (the fluid node was stopped)");
    let lb = dumpsim::scenario::barge3::barge_length(scenario);
    match write_summary(scenario, &merged(d, f), wall, out, true, lb) {
        Ok(p) => Some(p),
        Err(e) => {
            tracing::warn!("partial summary not written: {e:#}");
            None
        }
    }
}

impl DrawSection for FluidSide3 {
    /// A vertical section: every sphere projected on x–z, and the flow (u, w) in the cells of the
    /// tank's middle in y, as the speed under the grains and arrows.
    fn draw(
        &self,
        s: &Scenario,
        grains: &[(f64, f64, f64)],
        t: f64,
        stem: &Path,
    ) -> anyhow::Result<Vec<PathBuf>> {
        let fl = &self.fluid;
        let [nx, ny, nz] = fl.grid.cells;
        let [dx, _, dz] = fl.grid.size;
        let j = (ny / 2) as isize;
        let centre = |i: usize, k: usize| {
            let (ii, kk) = (i as isize, k as isize);
            (
                0.5 * (fl.vel[0].at(ii, j, kk) + fl.vel[0].at(ii + 1, j, kk)),
                0.5 * (fl.vel[2].at(ii, j, kk) + fl.vel[2].at(ii, j, kk + 1)),
            )
        };
        super::draw_section(s, grains, (nx, nz), (dx, dz), centre, t, stem)
    }
}

impl Observer<DemSide3, FluidSide3> for super::Watch {
    fn interval(&mut self, step: u64, dem: &DemSide3, fluid: &FluidSide3) {
        let g = &dem.world.grains;
        let grains = || {
            (0..g.len())
                .map(|i| (g.position[i].x, g.position[i].z, g.radius[i]))
                .collect()
        };
        self.snaps
            .due(dem.time_of(step), dem.scenario(), grains, fluid);
    }

    fn stop_requested(&self) -> bool {
        crate::cli::signals::stop_requested()
    }

    fn progress(&mut self, p: Progress) {
        self.show(p);
    }
}

/// The profile, descent and plan-view figures (a figure that fails is a warning).
fn figures(s: &Scenario, o: &Dump3Outcome, out: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let label = format!(
        "3D, h = {} cm, L_y = {} cm, {} spheres",
        s.water.depth * 100.0,
        s.tank.length * 100.0,
        o.spheres
    );
    let curves = [ProfileCurve {
        label: format!("{label}, averaged along y"),
        deposit: &o.deposit.profile,
    }];
    let c = s.barge.center;
    let d = Descent {
        series: &o.series,
        depth: s.water.depth,
        terminal_speed: o.terminal_speed,
        label: format!("{}, {label}", s.name),
    };
    let title = format!("Deposit seen from above ({label})");
    for r in [
        dumpsim::report::deposit_profiles(&curves, c, &out.join("deposit-profile")),
        dumpsim::report::descent(&d, &out.join("descent")),
        dumpsim::report::deposit_map(&o.deposit, c, &title, &out.join("deposit-map")),
    ] {
        match r {
            Ok(f) => files.extend(f),
            Err(e) => tracing::warn!("figure not written: {e}"),
        }
    }
    files.sort();
    files
}

fn print_summary(sc: &Scenario, o: &Dump3Outcome, wall: f64, lb: f64) {
    let s = Summary3 {
        scenario: &sc.name,
        dimensions: 3,
        depth_m: sc.water.depth,
        tank_length_m: sc.tank.length,
        barge_length_m: lb,
        stopped: false,
        outcome: o,
        wall_time_s: wall,
        real_time_factor: o.simulated_time / wall,
    };
    let w = &o.deposit.profile.widths;
    println!(
        "dumpsim run — scenario {} in 3D (h = {} m, tank {} cm long in y, barge {} cm)",
        s.scenario,
        s.depth_m,
        s.tank_length_m * 100.0,
        s.barge_length_m * 100.0
    );
    println!(
        "  spheres           {} ({} released)",
        o.spheres, o.released
    );
    println!(
        "  load settled in   {:.3} s, height {:.1} mm",
        o.fill.settle_time,
        o.fill.load_height * 1e3
    );
    println!(
        "  simulated         {:.3} s after release: {} DEM steps of {:.3e} s, fluid on {}x{}x{} cells; ended by {:?}",
        o.simulated_time, o.steps, o.dt, o.cells[0], o.cells[1], o.cells[2], o.ended_by
    );
    println!(
        "  deposit extent    {:.2} cm (across the barge)",
        w.extent * 100.0
    );
    println!("  deposit span95    {:.2} cm", w.span95 * 100.0);
    println!(
        "  deposit span1d    {:.2} cm (on the profile averaged along y)",
        w.span1d * 100.0
    );
    if let Some(a) = o.deposit.along_y {
        println!(
            "  along the barge   extent {:.2} cm, span95 {:.2} cm, span1d {:.2} cm (on the crest line)",
            a.extent * 100.0,
            a.span95 * 100.0,
            a.span1d * 100.0
        );
    }
    println!(
        "  deposit height    {:.2} cm (averaged along y); highest cell {:.2} cm",
        o.deposit.profile.max_thickness * 100.0,
        o.deposit.map.iter().copied().fold(0.0, f64::max) * 100.0
    );
    match o.front_speed {
        Some(v) => println!(
            "  front speed       {:.4} m/s (single grain: {:.4} m/s)",
            v, o.terminal_speed
        ),
        None => println!("  front speed       n/a"),
    }
    match o.growth_rate {
        Some(a) => println!(
            "  growth rate       {a:.3} (the cloud's half-width against its front depth, front at 20-80 % of the depth)"
        ),
        None => println!("  growth rate       n/a"),
    }
    match o.resting_99 {
        Some(t) => println!("  99 % at rest      from {t:.2} s"),
        None => println!("  99 % at rest      not by the end"),
    }
    println!(
        "  wall time         {:.2} s (real-time factor {:.3})",
        s.wall_time_s, s.real_time_factor
    );
    println!(
        "  digest            spheres {}, fluid {}",
        o.digest, o.fluid_digest
    );
}
