//! `dumpsim run`: the main job.

use crate::cli::common::{bar, choice, load_scenario, utc_stamp, WallClock};
use anyhow::Context;
use clap::Args;
use dumpsim::cosim::driver::{
    run_coupled_on, Clock, CoupledError, CoupledOutcome, DemSide, Observer,
};
use dumpsim::cosim::fluid_side::FluidSide;
use dumpsim::report::{ProfileCurve, Snapshot, SpeedField};
use dumpsim::scenario::barge::Progress;
use dumpsim::scenario::Scenario;
use dumpsim::scenario::{CouplingMode, FluidModel};
use indicatif::ProgressBar;
use serde::Serialize;
use std::path::PathBuf;

mod launch;
mod resume;
mod three;
pub(crate) use launch::node_report;

/// Options of `dumpsim run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Scenario file (TOML); default: the embedded paper 10 cm case (`dumpsim scenario show`).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Output folder; default `runs/<scenario name>-<UTC date and time>`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    #[command(flatten)]
    overrides: crate::cli::common::Overrides,
    /// Times after the release (s) at which to draw grains and flow arrows (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "0.1,0.3,1.0")]
    snapshots: Vec<f64>,
    /// Draw no snapshots.
    #[arg(long)]
    no_snapshots: bool,
    /// Run DEM and fluid in this process instead of as two ROS 2 node processes.
    #[arg(long)]
    in_process: bool,
    /// Topic namespace of the nodes; default `/dumpsim_<pid>`, unique per run.
    #[arg(long)]
    namespace: Option<String>,
    /// Discovery range of the nodes; default loopback only.
    #[arg(long, value_parser = choice::<dumpsim::transport::Discovery>())]
    discovery: Option<dumpsim::transport::Discovery>,
    /// Run the nodes with DDS Security on this SROS2 keystore (each in its enclave
    /// `/dumpsim/<role>`; make one with `dumpsim keystore create DIR`).
    #[arg(long, conflicts_with = "in_process")]
    keystore: Option<std::path::PathBuf>,
    /// Do not put the two nodes on one CPU when they run one thread each. (With the serial exchange
    /// they never compute at the same time, and sharing a core keeps their caches warm.)
    #[arg(long)]
    no_pin: bool,
    /// Memory limit (MiB) for the run's estimated size; default the memory available now. A
    /// scenario estimated above it is refused before anything starts.
    #[arg(long)]
    max_memory: Option<f64>,
    /// Threads of the DEM and the 3D fluid (default: every core; used by loads of more than 2,048
    /// grains — below that, or with 1, the two nodes share one CPU). The results are the same bits
    /// for any count.
    #[arg(long)]
    threads: Option<usize>,
    /// The fluid node: `mac` (the MAC solver) or `still` (quiescent water: the DEM-in-still-water
    /// baseline; in one process the same as `--coupling none`).
    #[arg(long, value_parser = choice::<FluidModel>(), default_value = "mac")]
    fluid: FluidModel,
    /// Run this command as the fluid node instead of ours (through `sh -c`). `{scenario}`,
    /// `{namespace}` and `{domain}` in it are replaced by the scenario file, the topic namespace and
    /// the ROS domain id, which are also in DUMPSIM_SCENARIO, DUMPSIM_NAMESPACE and ROS_DOMAIN_ID.
    #[arg(long, conflicts_with = "in_process")]
    fluid_cmd: Option<String>,
    /// Write no recording.
    #[arg(long)]
    no_record: bool,
    /// The recording (MCAP) to write; default `recordings/<scenario>-<UTC date and time>.mcap`.
    #[arg(long, conflicts_with = "no_record")]
    record: Option<PathBuf>,
    #[command(flatten)]
    recording: crate::cli::record::RecordArgs,
    /// Record a checkpoint of both sides every N coupling steps (0: none), from which
    /// `--resume` goes on. At the default 5 ms interval, 100 steps are 0.5 s of the dump: a
    /// checkpoint about every minute of a 3D run on two cores, a few per 2D run.
    #[arg(long, default_value_t = 100, value_name = "N")]
    checkpoint_every: u64,
    /// Go on with the run recorded in REC from its last complete checkpoint, to the bits of the
    /// run that never stopped, writing a new recording (a file cut short is read up to its last
    /// complete chunk). The scenario is the recording's unless `--scenario` is given; either way
    /// it must be the one the checkpoint was made with.
    /// (A fluid node of your own, `--fluid-cmd`, cannot be restored: resume a run of ours.)
    #[arg(long, value_name = "REC", conflicts_with = "fluid_cmd")]
    resume: Option<PathBuf>,
    /// With `--resume`: the last checkpoint at or before this simulated time (s) instead.
    #[arg(long, requires = "resume", value_name = "TIME")]
    at: Option<f64>,
}

/// Everything `summary.json` holds.
#[derive(Debug, Serialize)]
struct Summary<'a> {
    scenario: &'a str,
    depth_m: f64,
    outcome: &'a CoupledOutcome,
    wall_time_s: f64,
    real_time_factor: f64,
}

/// Progress bar plus snapshots written as the run goes.
pub struct Watch {
    bar: ProgressBar,
    snaps: Snapshots,
}

impl Watch {
    /// Shows progress on `bar` and draws snapshots at `times` into `out`.
    pub fn new(bar: ProgressBar, times: Vec<f64>, out: PathBuf) -> Self {
        Self {
            bar,
            snaps: Snapshots::new(times, out),
        }
    }
}

/// A fluid side that can draw a vertical section of the tank with the grains (x, z, r) over it.
pub trait DrawSection {
    /// Draws the section at `time` into `stem`.png and .svg.
    fn draw(
        &self,
        s: &Scenario,
        grains: &[(f64, f64, f64)],
        time: f64,
        stem: &std::path::Path,
    ) -> anyhow::Result<Vec<PathBuf>>;
}

impl DrawSection for FluidSide {
    fn draw(
        &self,
        s: &Scenario,
        grains: &[(f64, f64, f64)],
        time: f64,
        stem: &std::path::Path,
    ) -> anyhow::Result<Vec<PathBuf>> {
        draw_snapshot(s, grains, self, time, stem)
    }
}

/// Grains and flow arrows of the current state.
pub fn draw_snapshot(
    s: &Scenario,
    grains: &[(f64, f64, f64)],
    fluid: &FluidSide,
    time: f64,
    stem: &std::path::Path,
) -> anyhow::Result<Vec<PathBuf>> {
    let fl = &fluid.fluid;
    let centre = |i: usize, j: usize| {
        let (ii, jj) = (i as isize, j as isize);
        (
            0.5 * (fl.u.at(ii, jj) + fl.u.at(ii + 1, jj)),
            0.5 * (fl.w.at(ii, jj) + fl.w.at(ii, jj + 1)),
        )
    };
    draw_section(
        s,
        grains,
        (fl.grid.nx, fl.grid.nz),
        (fl.grid.dx, fl.grid.dz),
        centre,
        time,
        stem,
    )
}

/// A vertical section of the tank at `time`: the grains (x, z, r) over the flow of `cells` (nx, nz)
/// cells of `size` (dx, dz), `centre(i, k)` giving the velocity (u, w) at a cell's centre; the speed
/// under the grains in every cell of the window, arrows every 2 cm (closer in shallow water, ten
/// rows over the depth at least).
pub fn draw_section(
    s: &Scenario,
    grains: &[(f64, f64, f64)],
    cells: (usize, usize),
    size: (f64, f64),
    centre: impl Fn(usize, usize) -> (f64, f64),
    time: f64,
    stem: &std::path::Path,
) -> anyhow::Result<Vec<PathBuf>> {
    let ((nx, nz), (dx, dz)) = (cells, size);
    let half = (1.5 * s.water.depth).max(0.25).min(0.5 * s.tank.width);
    let (x0, x1) = (s.barge.center - half, s.barge.center + half);
    let spacing = (s.water.depth / 10.0).min(0.02);
    let stride = ((spacing / dx).round() as usize).max(1);
    let (i0, i1) = (
        ((x0 / dx).floor().max(0.0) as usize).min(nx),
        ((x1 / dx).ceil().max(0.0) as usize).min(nx),
    );
    let mut speed = Vec::with_capacity((i1 - i0) * nz);
    let mut arrows = vec![];
    for j in 0..nz {
        for i in i0..i1 {
            let (u, w) = centre(i, j);
            speed.push((u * u + w * w).sqrt());
            let (x, z) = ((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dz);
            let on_lattice = i % stride == stride / 2 && j % stride == stride / 2;
            if on_lattice && (x0..=x1).contains(&x) {
                arrows.push((x, z, u, w));
            }
        }
    }
    let snap = Snapshot {
        time,
        grains,
        arrows: &arrows,
        speed: Some(SpeedField {
            origin: (i0 as f64 * dx, 0.0),
            cell: (dx, dz),
            nx: i1 - i0,
            speed: &speed,
        }),
        window: (x0, x1, 0.0, s.water.depth + 0.08),
        depth: s.water.depth,
    };
    Ok(dumpsim::report::snapshot(&snap, stem)?)
}

pub struct Snapshots {
    times: Vec<f64>,
    out: PathBuf,
    /// Files written.
    pub written: Vec<PathBuf>,
}

impl Snapshots {
    /// Draws at `times` (s after release) into `out`.
    pub fn new(mut times: Vec<f64>, out: PathBuf) -> Self {
        times.sort_by(|a, b| a.total_cmp(b));
        Self {
            times,
            out,
            written: vec![],
        }
    }

    /// Drops the snapshots before time `t` (a resumed run starts there and cannot draw them).
    pub fn skip_before(&mut self, t: f64) {
        self.times.retain(|&next| next + 1e-9 >= t);
    }

    /// Draws every snapshot due at time `t`; `grains` (centre x, z and radius) is called only then.
    pub fn due(
        &mut self,
        t: f64,
        s: &Scenario,
        grains: impl Fn() -> Vec<(f64, f64, f64)>,
        fluid: &dyn DrawSection,
    ) {
        if self.times.first().is_none_or(|&next| t + 1e-9 < next) {
            return;
        }
        let grains = grains();
        while let Some(&next) = self.times.first() {
            if t + 1e-9 < next {
                break;
            }
            self.times.remove(0);
            let stem = self
                .out
                .join(format!("snapshot-{:05}ms", (next * 1000.0).round() as u64));
            match fluid.draw(s, &grains, t, &stem) {
                Ok(files) => self.written.extend(files),
                Err(e) => tracing::warn!("snapshot at {next} s not written: {e:#}"),
            }
        }
    }
}

impl Observer for Watch {
    fn interval(&mut self, step: u64, dem: &DemSide, fluid: &FluidSide) {
        let g = &dem.dump.world.grains();
        let grains = || {
            (0..g.len())
                .map(|i| (g.position[i].x, g.position[i].y, g.radius[i]))
                .collect()
        };
        self.snaps
            .due(dem.time_of(step), dem.dump.scenario(), grains, fluid);
    }

    fn stop_requested(&self) -> bool {
        crate::cli::signals::stop_requested()
    }

    fn progress(&mut self, p: Progress) {
        self.show(p);
    }
}

impl Watch {
    /// Shows the fill's or the dump's progress on the bar.
    fn show(&mut self, p: Progress) {
        self.bar.set_prefix(p.phase);
        self.bar
            .set_position((p.time / p.end * 1000.0).min(1000.0) as u64);
        self.bar.set_message(format!("t = {:.3} s", p.time));
    }
}

/// The deposit-profile figure of one run.
fn profile_figure(
    scenario: &Scenario,
    outcome: &CoupledOutcome,
    out: &std::path::Path,
) -> Result<Vec<PathBuf>, dumpsim::report::ReportError> {
    let curves = [ProfileCurve {
        label: format!("h = {} m", scenario.water.depth),
        deposit: &outcome.dump.deposit,
    }];
    dumpsim::report::deposit_profiles(&curves, scenario.barge.center, &out.join("deposit-profile"))
}

/// The descent figure of one run (front depth and spread against time; the paper's Fig. 3).
fn descent_figure(
    scenario: &Scenario,
    outcome: &CoupledOutcome,
    out: &std::path::Path,
) -> Result<Vec<PathBuf>, dumpsim::report::ReportError> {
    let d = dumpsim::report::Descent {
        series: &outcome.dump.series,
        depth: scenario.water.depth,
        terminal_speed: outcome.dump.terminal_speed,
        label: format!(
            "{}, h = {} cm, {} coupling",
            scenario.name,
            scenario.water.depth * 100.0,
            dumpsim::scenario::Choice::name(scenario.coupling.mode)
        ),
    };
    dumpsim::report::descent(&d, &out.join("descent"))
}

/// Writes `summary.json` (or another name) for an outcome.
fn write_summary<'a>(
    scenario: &'a Scenario,
    outcome: &'a CoupledOutcome,
    wall: f64,
    path: &std::path::Path,
) -> anyhow::Result<(Summary<'a>, PathBuf)> {
    let summary = Summary {
        scenario: &scenario.name,
        depth_m: scenario.water.depth,
        outcome,
        wall_time_s: wall,
        real_time_factor: outcome.dump.simulated_time / wall,
    };
    std::fs::write(path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok((summary, path.to_path_buf()))
}

/// Runs the dump and writes the summary.
pub fn run(mut args: RunArgs) -> anyhow::Result<()> {
    if args.no_snapshots {
        args.snapshots.clear();
    }
    let resume = match &args.resume {
        Some(rec) => Some(resume::prepare(
            rec,
            args.at,
            args.scenario.as_ref(),
            &args.overrides,
        )?),
        None => None,
    };
    let mut scenario = match &resume {
        Some(r) => r.scenario.clone(),
        None => load_scenario(args.scenario.as_ref(), &args.overrides)?,
    };
    if args.in_process && args.fluid == FluidModel::Still {
        scenario.coupling.mode = CouplingMode::None;
    }
    crate::cli::limits::check(&scenario, args.max_memory)?;
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", scenario.name, utc_stamp()))
    });
    std::fs::create_dir_all(&out)
        .with_context(|| format!("cannot create output folder {}", out.display()))?;
    run_in(&args, &scenario, &out, resume.as_ref())?;
    if let Some(r) = &resume {
        resume::note_in_summary(&out, r)?;
    }
    Ok(())
}

/// The run of `scenario` into `out`, fresh or resumed.
fn run_in(
    args: &RunArgs,
    scenario: &Scenario,
    out: &std::path::Path,
    resume: Option<&resume::Resume>,
) -> anyhow::Result<()> {
    if scenario.dimensions == 3 {
        return three::run(args, scenario, out, resume);
    }
    if !args.in_process {
        let run = launch::launch(args, scenario, out, resume)?;
        let note = format!(
            "  (DEM and fluid ran as two ROS 2 node processes, namespace {}; logs dem.log and fluid.log)",
            run.namespace
        );
        let figures = launch::snapshot_files(out);
        return report(
            scenario,
            &run.outcome,
            run.wall,
            out,
            figures,
            run.recorded,
            Some(&note),
        );
    }
    tracing::info!(scenario = %scenario.name, out = %out.display(), mode = ?scenario.coupling.mode, "coupled barge dump, in process");
    // Ctrl-C and SIGTERM stop the run after the interval under way, with a partial summary.
    crate::cli::signals::install();
    let mut clock = WallClock::start();
    let mut obs = Watch::new(bar(args.quiet), args.snapshots.clone(), out.to_path_buf());
    let rec_path = recording_path(args, scenario);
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
            dumpsim::cosim::driver::resume_coupled(
                scenario,
                &r.dem,
                &r.fluid,
                &mut crate::cli::record::Both(&mut obs, &mut recorder),
                &mut clock,
                workers,
            )
        }
        None => run_coupled_on(
            scenario,
            &mut crate::cli::record::Both(&mut obs, &mut recorder),
            &mut clock,
            workers,
        ),
    };
    let recorded = recorder.finish();
    let outcome = match result {
        Ok(o) => o,
        Err(CoupledError::Stopped { source, partial }) => {
            obs.bar.finish_and_clear();
            report_recording(&recorded);
            let (_, path) = write_summary(
                scenario,
                &partial,
                clock.now(),
                &out.join("summary-partial.json"),
            )?;
            anyhow::bail!(
                "the run stopped: {source}; what it computed until then is in {}",
                path.display()
            );
        }
        Err(e) => return Err(e.into()),
    };
    obs.bar.finish_and_clear();
    std::fs::write(out.join("scenario.toml"), scenario.to_toml())
        .with_context(|| format!("cannot write the scenario into {}", out.display()))?;
    let figures = std::mem::take(&mut obs.snaps.written);
    report(
        scenario,
        &outcome,
        clock.now(),
        out,
        figures,
        recorded,
        None,
    )
}

/// The end of every run: the deposit-profile figure, `summary.json`, the summary on the terminal,
/// the figures and the recording written (`note`: a line on how the run ran).
fn report(
    scenario: &Scenario,
    outcome: &CoupledOutcome,
    wall: f64,
    out: &std::path::Path,
    mut figures: Vec<PathBuf>,
    recorded: anyhow::Result<Option<dumpsim::record::RecordingSummary>>,
    note: Option<&str>,
) -> anyhow::Result<()> {
    match profile_figure(scenario, outcome, out) {
        Ok(files) => figures.extend(files),
        Err(e) => tracing::warn!("deposit profile figure not written: {e}"),
    }
    match descent_figure(scenario, outcome, out) {
        Ok(files) => figures.extend(files),
        Err(e) => tracing::warn!("descent figure not written: {e}"),
    }
    figures.sort();
    let (summary, path) = write_summary(scenario, outcome, wall, &out.join("summary.json"))?;
    print_summary(&summary);
    if let Some(n) = note {
        println!("{n}");
    }
    println!("summary written to {}", path.display());
    for f in &figures {
        println!("figure written to {}", f.display());
    }
    report_recording(&recorded);
    recorded.map(|_| ())
}

/// The recording file of a run, or `None` with `--no-record`.
pub(super) fn recording_path(args: &RunArgs, s: &Scenario) -> Option<PathBuf> {
    (!args.no_record).then(|| {
        args.record
            .clone()
            .unwrap_or_else(|| crate::cli::record::default_recording(s))
    })
}

pub(super) fn report_recording(r: &anyhow::Result<Option<dumpsim::record::RecordingSummary>>) {
    match r {
        Ok(Some(s)) => print_recording(s),
        Ok(None) => {}
        Err(e) => eprintln!("error: the recording failed: {e:#}"),
    }
}

fn print_recording(s: &dumpsim::record::RecordingSummary) {
    let total: u64 = s.messages.values().sum();
    println!(
        "recording written to {} ({:.1} MB, {} messages; replay it with `dumpsim replay {}`)",
        s.path,
        s.file_bytes as f64 / 1e6,
        total,
        s.path
    );
    if s.missed_steps > 0 {
        eprintln!(
            "warning: {} steps of the run are missing from the recording",
            s.missed_steps
        );
    }
}

fn print_summary(s: &Summary) {
    let c = s.outcome;
    let o = &c.dump;
    let w = &o.deposit.widths;
    println!(
        "dumpsim run — scenario {} (h = {} m, coupling {:?})",
        s.scenario, s.depth_m, c.mode
    );
    println!("  grains            {} ({} released)", o.grains, o.released);
    println!(
        "  load settled in   {:.3} s, height {:.1} mm",
        c.fill.settle_time,
        c.fill.load_height * 1e3
    );
    println!(
        "  simulated         {:.3} s after release: {} intervals x {} DEM steps of {:.3e} s, {} fluid steps on {}x{} cells; ended by {:?}",
        o.simulated_time, c.intervals, c.substeps, o.dt, c.fluid_steps, c.fluid_cells.0, c.fluid_cells.1, o.ended_by
    );
    println!("  deposit extent    {:.2} cm", w.extent * 100.0);
    println!("  deposit span95    {:.2} cm", w.span95 * 100.0);
    println!("  deposit span1d    {:.2} cm", w.span1d * 100.0);
    println!(
        "  deposit height    {:.2} cm",
        o.deposit.max_thickness * 100.0
    );
    match o.front_speed {
        Some(v) => println!(
            "  front speed       {:.4} m/s (single grain: {:.4} m/s)",
            v, o.terminal_speed
        ),
        None => println!("  front speed       n/a"),
    }
    match o.resting_99 {
        Some(t) => println!(
            "  99 % at rest      from {t:.2} s (99 % of the grains below the rest speed in every later sample)"
        ),
        None => println!("  99 % at rest      not by the end"),
    }
    let t = &c.time;
    if t.dem + t.fluid + t.coupling == 0.0 {
        println!(
            "  wall time         {:.2} s (real-time factor {:.3})",
            s.wall_time_s, s.real_time_factor
        );
    } else {
        println!(
            "  wall time         {:.2} s (real-time factor {:.3}): DEM {:.2} s, fluid {:.2} s, coupling {:.2} s ({:.1} %)",
            s.wall_time_s,
            s.real_time_factor,
            t.dem,
            t.fluid,
            t.coupling,
            100.0 * t.coupling / s.wall_time_s.max(1e-9)
        );
    }
    println!(
        "  digest            grains {}, fluid {}",
        o.digest, c.fluid_digest
    );
}
