//! `dumpsim run` as two node processes (the default): start the recorder, fluid and DEM nodes as
//! children of this process, follow the DEM's progress, forward Ctrl-C, stop everything when one
//! child fails (naming it, with the end of its log), and build the run's outcome from what the
//! nodes wrote.

use super::{recording_path, RunArgs};
use crate::cli::common::{bar, node_command};
use anyhow::Context;
use dumpsim::cosim::driver::CoupledOutcome;
use dumpsim::nodes::{DemNodeOutcome, FluidNodeOutcome};
use dumpsim::record::RecordingSummary;
use dumpsim::scenario::{Choice, Scenario};
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

/// What a run of the nodes gives back (`O`: the run's outcome, [`CoupledOutcome`] in 2D).
pub(super) struct Launched<O = CoupledOutcome> {
    /// The run's outcome, from the nodes' reports.
    pub outcome: O,
    /// Wall time from the start of the nodes to their end (s).
    pub wall: f64,
    /// The recording, if one was made.
    pub recorded: anyhow::Result<Option<RecordingSummary>>,
    /// The topic namespace the nodes used.
    pub namespace: String,
}

/// Starts the nodes, supervises them to the end and reads their outcome (2D).
pub(super) fn launch(
    args: &RunArgs,
    scenario: &Scenario,
    out: &Path,
    resume: Option<&super::resume::Resume>,
) -> anyhow::Result<Launched> {
    launch_with(args, scenario, out, collect, resume)
}

/// Starts the nodes, supervises them to the end and reads their outcome with `collect`.
pub(super) fn launch_with<O>(
    args: &RunArgs,
    scenario: &Scenario,
    out: &Path,
    collect: fn(&RunArgs, &Scenario, &Path) -> anyhow::Result<O>,
    resume: Option<&super::resume::Resume>,
) -> anyhow::Result<Launched<O>> {
    let exe =
        std::env::current_exe().context("cannot find the dumpsim executable to start the nodes")?;
    let scen = out.join("scenario.toml");
    std::fs::write(&scen, scenario.to_toml())
        .with_context(|| format!("cannot write {}", scen.display()))?;
    let ns = args
        .namespace
        .clone()
        .unwrap_or_else(|| format!("/dumpsim_{}", std::process::id()));
    let mut common = node_args(args, &scen, &ns, out);
    common.extend([
        "--checkpoint-every".into(),
        args.checkpoint_every.to_string(),
    ]);
    if let Some(r) = resume {
        r.announce();
        common.extend([
            "--resume".into(),
            r.path.display().to_string(),
            "--resume-step".into(),
            r.dem.step.to_string(),
        ]);
    }
    let rec_path = recording_path(args, scenario);
    anyhow::ensure!(
        rec_path.is_some() || args.recording.rerun.is_none(),
        "--rerun shows the run through the recorder node: drop --no-record"
    );
    let mut nodes = Nodes::start(args, scenario, &exe, &common, &scen, &ns, out, &rec_path)?;
    tracing::info!(namespace = %ns, fluid = nodes.fluid.id(), dem = nodes.dem.id(), out = %out.display(), "started the fluid and DEM nodes");
    crate::cli::signals::install();
    let (progress, reader) = follow_progress(nodes.dem.stdout.take());
    let pb = bar(args.quiet);
    pb.set_prefix("dump");
    let clock = Instant::now();
    let supervised = nodes.supervise(&progress, &pb, &ns, out, &rec_path, scenario);
    pb.finish_and_clear();
    supervised?;
    let _ = reader.join();
    let wall = clock.elapsed().as_secs_f64();
    let recorded = finish_recorder(&mut nodes.recorder, out);
    Ok(Launched {
        outcome: collect(args, scenario, out)?,
        wall,
        recorded,
        namespace: ns,
    })
}

/// The flags every node gets: scenario, namespace, output folder, threads, memory limit, discovery,
/// keystore.
fn node_args(args: &RunArgs, scen: &Path, ns: &str, out: &Path) -> Vec<String> {
    let mut common: Vec<String> = vec![
        "--scenario".into(),
        scen.display().to_string(),
        "--namespace".into(),
        ns.into(),
        "--out".into(),
        out.display().to_string(),
    ];
    if let Some(t) = args.threads {
        common.extend(["--threads".into(), t.to_string()]);
    }
    if let Some(m) = args.max_memory {
        common.extend(["--max-memory".into(), m.to_string()]);
    }
    if let Some(d) = args.discovery {
        common.extend(["--discovery".into(), d.name().into()]);
    }
    if let Some(k) = &args.keystore {
        common.extend(["--keystore".into(), k.display().to_string()]);
    }
    common
}

/// A log file in the run folder for a child's output.
fn log_file(out: &Path, name: &str) -> anyhow::Result<std::fs::File> {
    let p = out.join(name);
    std::fs::File::create(&p).with_context(|| format!("cannot create {}", p.display()))
}

/// The last `n` lines of a log file, for error reports.
fn tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// The running children.
struct Nodes {
    dem: Child,
    fluid: Child,
    recorder: Option<Child>,
}

impl Nodes {
    /// Starts the recorder (if recording), the fluid node (ours or the user's command) and the DEM
    /// node; a child that cannot start stops the ones already started.
    #[allow(clippy::too_many_arguments)]
    fn start(
        args: &RunArgs,
        scenario: &Scenario,
        exe: &Path,
        common: &[String],
        scen: &Path,
        ns: &str,
        out: &Path,
        rec_path: &Option<PathBuf>,
    ) -> anyhow::Result<Self> {
        let mut recorder = match rec_path {
            Some(p) => Some(start_recorder(args, exe, common, p, out)?),
            None => None,
        };
        let mut fluid_cmd = fluid_command(args, exe, common, scen, ns, recorder.is_some())?;
        let fluid_log = log_file(out, "fluid.log")?;
        fluid_cmd.stdout(fluid_log.try_clone()?).stderr(fluid_log);
        let pin = pinned_cpu(args, scenario);
        if let Some(cpu) = pin {
            crate::cli::signals::pin_to_cpu(&mut fluid_cmd, cpu);
        }
        let mut fluid = match fluid_cmd.spawn() {
            Ok(c) => c,
            Err(e) => {
                stop_child(&mut recorder);
                return Err(anyhow::Error::new(e).context("cannot start the fluid node"));
            }
        };
        let mut dem_cmd = Command::new(exe);
        dem_cmd
            .args(["node", "dem", "--progress"])
            .args(common)
            .args(recorder.is_some().then_some("--wait-for-recorder"))
            .stdout(Stdio::piped())
            .stderr(log_file(out, "dem.log")?);
        if let Some(cpu) = pin {
            crate::cli::signals::pin_to_cpu(&mut dem_cmd, cpu);
        }
        let dem = match dem_cmd.spawn() {
            Ok(c) => c,
            Err(e) => {
                crate::cli::signals::terminate(&mut fluid);
                let _ = fluid.wait();
                stop_child(&mut recorder);
                return Err(anyhow::Error::new(e).context("cannot start the DEM node"));
            }
        };
        tracing::debug!(cpu = ?pin, "nodes pinned");
        Ok(Self {
            dem,
            fluid,
            recorder,
        })
    }

    /// Stops the DEM and fluid nodes and the recorder.
    fn stop_all(&mut self) {
        crate::cli::signals::terminate(&mut self.dem);
        crate::cli::signals::terminate(&mut self.fluid);
        stop_process(&mut self.dem);
        stop_process(&mut self.fluid);
        stop_child(&mut self.recorder);
    }

    /// Shows the DEM's progress until both nodes have exited; on Ctrl-C, or when a child fails,
    /// stops the others and says which and why.
    fn supervise(
        &mut self,
        progress: &Receiver<ProgressLine>,
        pb: &indicatif::ProgressBar,
        ns: &str,
        out: &Path,
        rec_path: &Option<PathBuf>,
        scenario: &Scenario,
    ) -> anyhow::Result<()> {
        let (mut dem_status, mut fluid_status) = (None, None);
        loop {
            while let Ok((fill, t, e)) = progress.try_recv() {
                if fill {
                    // The fill's end is a limit, not a schedule: the bar stays empty.
                    pb.set_message(format!(
                        "filling the barge: t = {t:.2} s (the load settles within {e} s)"
                    ));
                    continue;
                }
                pb.set_position((t / e * 1000.0).min(1000.0) as u64);
                pb.set_message(format!("t = {t:.3} s (two processes, namespace {ns})"));
            }
            if dem_status.is_none() {
                dem_status = self.dem.try_wait()?;
            }
            if fluid_status.is_none() {
                fluid_status = self.fluid.try_wait()?;
            }
            if crate::cli::signals::stop_requested() {
                self.stop_all();
                let partial = partial_summary(scenario, out);
                anyhow::bail!(
                    "interrupted: the nodes were told to stop; their logs are in {}{}{}",
                    out.display(),
                    partial.map_or(String::new(), |p| format!(
                        "; what the DEM computed until then is in {}",
                        p.display()
                    )),
                    rec_path.as_ref().map_or(String::new(), |p| format!(
                        "; the recording up to the stop is in {}",
                        p.display()
                    ))
                );
            }
            if let Some(st) = self
                .recorder
                .as_mut()
                .and_then(|r| r.try_wait().ok().flatten())
                .filter(|s| !s.success())
            {
                self.stop_all();
                anyhow::bail!(
                    "the recorder node failed ({st}), so the run was stopped; the end of {}:\n{}",
                    out.join("recorder.log").display(),
                    tail(&out.join("recorder.log"), 8)
                );
            }
            for (name, st, log) in [
                ("DEM", dem_status, "dem.log"),
                ("fluid", fluid_status, "fluid.log"),
            ] {
                if let Some(st) = st.filter(|s| !s.success()) {
                    self.stop_all();
                    anyhow::bail!(
                        "the {name} node failed ({st}); the end of {}:\n{}",
                        out.join(log).display(),
                        tail(&out.join(log), 8)
                    );
                }
            }
            if dem_status.is_some() && fluid_status.is_some() {
                return Ok(());
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

/// The recorder node, logging to `recorder.log`.
fn start_recorder(
    args: &RunArgs,
    exe: &Path,
    common: &[String],
    path: &Path,
    out: &Path,
) -> anyhow::Result<Child> {
    crate::cli::record::prepare(path)?;
    let rlog = log_file(out, "recorder.log")?;
    let mut c = Command::new(exe);
    c.args(["node", "recorder"])
        .args(common)
        .arg("--output")
        .arg(path)
        .stdout(rlog.try_clone()?)
        .stderr(rlog);
    if !args.recording.decimate.is_empty() {
        c.arg("--decimate").arg(&args.recording.decimate);
    }
    if !args.recording.topics.is_empty() {
        c.arg("--topics").arg(args.recording.topics.join(","));
    }
    if let Some(r) = &args.recording.rerun {
        c.arg("--rerun").arg(r);
    }
    c.spawn().context("cannot start the recorder node")
}

/// Our fluid node with the chosen model and snapshots, or the user's `--fluid-cmd`.
fn fluid_command(
    args: &RunArgs,
    exe: &Path,
    common: &[String],
    scen: &Path,
    ns: &str,
    recording: bool,
) -> anyhow::Result<Command> {
    if let Some(cmd) = &args.fluid_cmd {
        let domain = dumpsim::transport::TransportConfig::from_env(ns, None)?.domain;
        let (c, expanded) = node_command(cmd, scen, ns, domain);
        tracing::info!(command = %expanded, "external fluid node");
        return Ok(c);
    }
    let mut c = Command::new(exe);
    // The DEM greets only once its load has settled in the barge, which takes minutes for a large
    // load; the launcher watches both nodes (a failed DEM stops the fluid), so the fluid waits as
    // long as the fill takes instead of the 60 s a node started by hand waits.
    c.args(["node", "fluid"])
        .args(common)
        .args(["--start-timeout", "86400"])
        .arg("--model")
        .arg(args.fluid.name());
    if recording {
        // Our fluid node greets the recorder too, so that its Hello is in the recording.
        c.arg("--wait-for-recorder");
    }
    if !args.snapshots.is_empty() {
        let snaps: Vec<String> = args.snapshots.iter().map(|t| t.to_string()).collect();
        c.arg("--snapshots").arg(snaps.join(","));
    }
    Ok(c)
}

/// The CPU both nodes share, when they should. Threads pay only for loads of more than one chunk of
/// grains (the 2D fluid runs on one); otherwise the two nodes share one CPU, which keeps the caches
/// warm across the serial hand-overs.
fn pinned_cpu(args: &RunArgs, scenario: &Scenario) -> Option<usize> {
    let threads = args.threads.unwrap_or_else(dumpsim::threads::available);
    let grains = if scenario.dimensions == 3 {
        dumpsim::scenario::barge3::sphere_count(scenario)
    } else {
        scenario.grains.count
    };
    let uses_threads = threads > 1 && grains > dumpsim::dem::GRAIN_CHUNK;
    (!args.no_pin
        && !uses_threads
        && scenario.coupling.exchange == dumpsim::scenario::Exchange::Serial)
        .then(crate::cli::signals::first_allowed_cpu)
}

/// One progress line of the DEM: `(is_fill, T, END)`.
type ProgressLine = (bool, f64, f64);

/// Reads the DEM's `progress T END` and `fill T MAX` lines from its stdout on a thread; the other
/// lines are kept and returned when the stream ends.
fn follow_progress(
    stdout: Option<std::process::ChildStdout>,
) -> (Receiver<ProgressLine>, std::thread::JoinHandle<Vec<String>>) {
    let (tx, rx) = std::sync::mpsc::channel::<ProgressLine>();
    let reader = std::thread::spawn(move || {
        let mut other = vec![];
        if let Some(so) = stdout {
            for line in std::io::BufReader::new(so).lines().map_while(Result::ok) {
                let mut it = line.split_whitespace();
                match (
                    it.next(),
                    it.next().and_then(|v| v.parse().ok()),
                    it.next().and_then(|v| v.parse().ok()),
                ) {
                    (Some("progress"), Some(t), Some(e)) => {
                        let _ = tx.send((false, t, e));
                    }
                    (Some("fill"), Some(t), Some(e)) => {
                        let _ = tx.send((true, t, e));
                    }
                    _ => other.push(line),
                }
            }
        }
        other
    });
    (rx, reader)
}

/// After a stop: `summary-partial.json` from the DEM node's `dem-partial.json` (the fluid node
/// reports nothing when stopped), or `None` when the DEM stopped before the dump.
fn partial_summary(scenario: &Scenario, out: &Path) -> Option<PathBuf> {
    if scenario.dimensions == 3 {
        return super::three::partial_summary(scenario, out);
    }
    let d: DemNodeOutcome = node_report(out, "dem-partial.json").ok()?;
    let wall = d.fill_s + d.compute_s + d.wait_s;
    let f = no_fluid_report(d.intervals, "n/a (the fluid node was stopped)");
    let outcome = coupled(scenario, d, f);
    match super::write_summary(scenario, &outcome, wall, &out.join("summary-partial.json")) {
        Ok((_, p)) => Some(p),
        Err(e) => {
            tracing::warn!("partial summary not written: {e:#}");
            None
        }
    }
}

/// What stands in for the fluid node's report when there is none (a user's node, a stopped one).
pub(super) fn no_fluid_report(steps: u64, why: &str) -> FluidNodeOutcome {
    FluidNodeOutcome {
        steps,
        report: dumpsim::cosim::driver::FluidReport {
            fluid_steps: 0,
            mean_pressure_iterations: 0.0,
            cells: vec![],
            clipped_cells: 0,
            fluid_digest: why.into(),
        },
        compute_s: 0.0,
        answer_s: 0.0,
    }
}

/// The run's outcome from the two nodes' reports.
fn coupled(scenario: &Scenario, d: DemNodeOutcome, f: FluidNodeOutcome) -> CoupledOutcome {
    CoupledOutcome {
        fill: d.fill,
        dump: d.dump,
        mode: scenario.coupling.mode,
        intervals: d.intervals,
        substeps: d.substeps,
        fluid_steps: f.report.fluid_steps,
        mean_pressure_iterations: f.report.mean_pressure_iterations,
        fluid_cells: match f.report.cells[..] {
            [nx, nz] => (nx, nz),
            _ => (0, 0),
        },
        clipped_cells: f.report.clipped_cells,
        fluid_digest: f.report.fluid_digest,
        time: Default::default(),
    }
}

/// The run's outcome from `dem.json` and `fluid.json` (a user's fluid node reports nothing).
fn collect(args: &RunArgs, scenario: &Scenario, out: &Path) -> anyhow::Result<CoupledOutcome> {
    let d: DemNodeOutcome = node_report(out, "dem.json")?;
    let f: FluidNodeOutcome = match &args.fluid_cmd {
        None => node_report(out, "fluid.json")?,
        Some(_) => no_fluid_report(d.intervals, "n/a (external fluid node)"),
    };
    Ok(coupled(scenario, d, f))
}

/// A node's own account of its run (`dem.json`, `fluid.json`) in the run folder `out`.
pub(crate) fn node_report<T: serde::de::DeserializeOwned>(
    out: &Path,
    name: &str,
) -> anyhow::Result<T> {
    let p = out.join(name);
    let t = std::fs::read_to_string(&p)
        .with_context(|| format!("the node wrote no {}", p.display()))?;
    serde_json::from_str(&t).with_context(|| format!("cannot read {}", p.display()))
}

/// The snapshot figures the fluid node drew into the run folder.
pub(super) fn snapshot_files(out: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(out)
        .map(|r| {
            r.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with("snapshot-"))
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Stops a child (SIGTERM: the recorder finishes its file) and waits for it.
fn stop_child(c: &mut Option<Child>) {
    if let Some(ch) = c.as_mut() {
        stop_process(ch);
    }
}

/// SIGTERM, up to 10 s to exit, then SIGKILL; waits for the child.
fn stop_process(ch: &mut Child) {
    crate::cli::signals::terminate(ch);
    let until = Instant::now() + Duration::from_secs(10);
    while Instant::now() < until {
        if let Ok(Some(_)) = ch.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    tracing::warn!(
        pid = ch.id(),
        "a node did not stop within 10 s of SIGTERM; killing it"
    );
    let _ = ch.kill();
    let _ = ch.wait();
}

/// Tells the recorder to finish, the DEM and fluid nodes having exited: what they sent has arrived
/// or waits in its queues, so it writes that and stops after 50 ms without a message, instead of
/// the half second of quiet after the final message it waits for on its own. Then reads what it
/// recorded.
fn finish_recorder(c: &mut Option<Child>, out: &Path) -> anyhow::Result<Option<RecordingSummary>> {
    let Some(ch) = c.as_mut() else {
        return Ok(None);
    };
    crate::cli::signals::terminate(ch);
    let until = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(st) = ch.try_wait()? {
            break st;
        }
        if Instant::now() > until {
            tracing::warn!("the recorder did not finish within 10 s of being told to; killing it");
            let _ = ch.kill();
            break ch.wait()?;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let log = out.join("recorder.log");
    anyhow::ensure!(
        status.success(),
        "the recorder node failed ({status}); the end of {}:\n{}",
        log.display(),
        tail(&log, 8)
    );
    let p = out.join("recorder.json");
    let text = std::fs::read_to_string(&p)
        .with_context(|| format!("the recorder wrote no {}", p.display()))?;
    Ok(Some(
        serde_json::from_str(&text).with_context(|| format!("cannot read {}", p.display()))?,
    ))
}
