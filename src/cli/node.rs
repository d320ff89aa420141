//! `dumpsim node dem|fluid`: the two sides of the coupling as separate ROS 2 nodes.

use crate::cli::common::load_scenario;
use anyhow::Context;
use clap::{Args, Subcommand};
use dumpsim::transport::{Discovery, TransportConfig};
use std::path::PathBuf;

/// Options shared by the nodes.
#[derive(Debug, Args)]
pub struct NodeArgs {
    /// Scenario file (both nodes must load the same one); default the embedded paper case.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Topic namespace; two runs on one domain need different namespaces.
    #[arg(long, default_value = "/dumpsim")]
    namespace: String,
    /// Discovery range; default loopback only (or ROS_AUTOMATIC_DISCOVERY_RANGE / ROS_LOCALHOST_ONLY).
    #[arg(long, value_parser = crate::cli::common::choice::<Discovery>())]
    discovery: Option<Discovery>,
    /// Seconds of partner silence after which the node stops with an error.
    #[arg(long, default_value_t = 5.0)]
    step_timeout: f64,
    /// Seconds to wait for the partner to appear.
    #[arg(long, default_value_t = 60.0)]
    start_timeout: f64,
    /// Fluid: publish the whole field on `<ns>/fluid_field` every this many coupling steps (0: never).
    #[arg(long, default_value_t = 20)]
    field_every: u64,
    /// Folder for the node's summary (`dem.json` or `fluid.json`) and, for the fluid, snapshots.
    #[arg(long)]
    out: Option<PathBuf>,
    /// DEM: print `fill <t> <t_max>` lines while the load settles, then `progress <t> <t_end>` lines, on
    /// standard output (for the launcher).
    #[arg(long)]
    progress: bool,
    /// Fluid: times after the release (s) at which to draw grains and flow arrows into --out.
    #[arg(long, value_delimiter = ',')]
    snapshots: Vec<f64>,
    /// Fluid: the model — `mac` (the MAC solver) or `still` (quiescent water, the DEM-in-still-water
    /// baseline).
    #[arg(long, value_parser = crate::cli::common::choice::<dumpsim::scenario::FluidModel>(), default_value = "mac")]
    model: dumpsim::scenario::FluidModel,
    /// Wait for a recorder node (`dumpsim node recorder`) in the handshake, so that the recording
    /// holds the whole run (the DEM: before step 0; the fluid: so that its Hello is recorded).
    #[arg(long)]
    wait_for_recorder: bool,
    /// Memory limit (MiB) for the scenario's estimated size; default the memory available now.
    #[arg(long)]
    max_memory: Option<f64>,
    /// DEM and the 3D fluid: threads of the solver (default: every core; loads of more than 2,048
    /// grains use them). The results are the same bits for any count. The 2D fluid solver runs on
    /// one.
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    security: crate::cli::common::SecurityArgs,
    /// DEM and fluid: publish a checkpoint of the node's side on `<ns>/checkpoint` every N coupling
    /// steps (0: none). Both nodes of a run must use the same N.
    #[arg(long, default_value_t = 100, value_name = "N")]
    checkpoint_every: u64,
    /// Start the node's side from its checkpoint in this recording (with `--resume-step`) instead
    /// of from the scenario: a resumed run (`dumpsim run --resume` starts the nodes so).
    #[arg(long, requires = "resume_step", value_name = "REC")]
    resume: Option<PathBuf>,
    /// With `--resume`: the coupling step of the checkpoint.
    #[arg(long, requires = "resume", value_name = "K")]
    resume_step: Option<u64>,
}

/// Options of the recorder node.
#[derive(Debug, Args)]
pub struct RecorderArgs {
    #[command(flatten)]
    node: NodeArgs,
    /// The MCAP file to write; default `recordings/<scenario>-<UTC date and time>.mcap`.
    #[arg(long)]
    output: Option<PathBuf>,
    #[command(flatten)]
    record: crate::cli::record::RecordArgs,
    /// Finish the file after this many seconds without a message once the run has started
    /// (default: wait for the run's end, Ctrl-C or SIGTERM).
    #[arg(long)]
    idle_timeout: Option<f64>,
}

/// Which node.
#[derive(Debug, Subcommand)]
pub enum NodeKind {
    /// The DEM: fills the barge, releases the load and publishes grain states each coupling step.
    Dem(NodeArgs),
    /// The MAC fluid: answers each step's grain states with fluid samples at the grains.
    Fluid(NodeArgs),
    /// Records every topic of a run into an MCAP file (rosbag2 layout); Ctrl-C finishes the file.
    Recorder(RecorderArgs),
}

fn config(a: &NodeArgs) -> anyhow::Result<TransportConfig> {
    anyhow::ensure!(
        a.step_timeout > 0.0 && a.start_timeout > 0.0,
        "--step-timeout and --start-timeout must be positive"
    );
    let mut c = TransportConfig::from_env(&a.namespace, a.discovery)?;
    c.step_timeout = a.step_timeout;
    c.start_timeout = a.start_timeout;
    c.field_every = a.field_every;
    c.wait_for_recorder = a.wait_for_recorder;
    c.checkpoint_every = a.checkpoint_every;
    a.security.apply(c)
}

/// The node's own checkpoint of `--resume REC --resume-step K`, if it was given.
fn resume_side(
    a: &NodeArgs,
    side: dumpsim::cosim::checkpoint::Side,
) -> anyhow::Result<Option<dumpsim::cosim::checkpoint::Checkpoint>> {
    let (Some(rec), Some(k)) = (&a.resume, a.resume_step) else {
        return Ok(None);
    };
    let r = dumpsim::record::read::resumable(rec)
        .with_context(|| format!("cannot resume from {}", rec.display()))?;
    let cp = r.checkpoints.get(k, side).with_context(|| {
        format!(
            "{} holds no complete {} checkpoint of step {k} (complete pairs at steps {:?})",
            rec.display(),
            side.name(),
            r.checkpoints.complete_steps()
        )
    })?;
    Ok(Some(cp.clone()))
}

fn write(out: &Option<PathBuf>, name: &str, json: String) -> anyhow::Result<()> {
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let p = dir.join(name);
        std::fs::write(&p, json).with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}

pub fn node(kind: NodeKind) -> anyhow::Result<()> {
    match kind {
        NodeKind::Dem(a) => {
            let s = load_scenario(a.scenario.as_ref(), &Default::default())?;
            crate::cli::limits::check(&s, a.max_memory)?;
            let c = config(&a)?;
            let resume = resume_side(&a, dumpsim::cosim::checkpoint::Side::Dem)?;
            tracing::info!(domain = c.domain, namespace = %c.namespace, discovery = ?c.discovery, dimensions = s.dimensions, "DEM node");
            crate::cli::signals::install();
            // `fill T MAX` while the load settles in the barge, `progress T END` during the dump.
            let (mut last_fill, mut last) = (-1.0, -1.0);
            let show = a.progress;
            let mut progress = |p: dumpsim::scenario::barge::Progress| {
                if !show {
                    return;
                }
                if p.phase == "fill" {
                    if p.time - last_fill >= 0.05 {
                        last_fill = p.time;
                        println!("fill {} {}", p.time, p.end);
                    }
                } else if p.time - last >= 0.05 {
                    last = p.time;
                    println!("progress {} {}", p.time, p.end);
                }
            };
            if s.dimensions == 3 {
                return dem_node3(&a, &s, c, &mut progress, resume.as_ref());
            }
            let o = match dumpsim::nodes::run_dem_node(
                &s,
                c,
                dumpsim::threads::workers(a.threads)?,
                &mut progress,
                &crate::cli::signals::stop_requested,
                resume.as_ref(),
            ) {
                Ok(o) => o,
                Err(dumpsim::nodes::NodeError::Stopped { step, partial }) => {
                    // What the run computed until the stop, for the launcher's partial summary.
                    write(
                        &a.out,
                        "dem-partial.json",
                        serde_json::to_string_pretty(&partial)?,
                    )?;
                    return Err(dumpsim::nodes::NodeError::Stopped { step, partial }.into());
                }
                Err(e) => return Err(e.into()),
            };
            println!(
                "dem node: {} grains, {} intervals, {:.3} s simulated, ended by {:?}; span95 {:.2} cm; DEM {:.2} s, waiting for the fluid {:.2} s; digest {}",
                o.dump.grains,
                o.intervals,
                o.dump.simulated_time,
                o.dump.ended_by,
                o.dump.deposit.widths.span95 * 100.0,
                o.compute_s,
                o.wait_s,
                o.dump.digest
            );
            write(&a.out, "dem.json", serde_json::to_string_pretty(&o)?)
        }
        NodeKind::Fluid(a) => {
            let s = load_scenario(a.scenario.as_ref(), &Default::default())?;
            crate::cli::limits::check(&s, a.max_memory)?;
            let c = config(&a)?;
            let resume = resume_side(&a, dumpsim::cosim::checkpoint::Side::Fluid)?;
            tracing::info!(domain = c.domain, namespace = %c.namespace, discovery = ?c.discovery, dimensions = s.dimensions, "fluid node");
            crate::cli::signals::install();
            let mut snaps = crate::cli::run::Snapshots::new(
                a.snapshots.clone(),
                a.out.clone().unwrap_or_else(|| PathBuf::from(".")),
            );
            if let Some(cp) = &resume {
                snaps.skip_before(cp.time);
            }
            let grains = |st: &dumpsim::cosim::messages::GrainStates| {
                (0..st.len())
                    .map(|i| (st.x[i], st.z[i], 0.5 * st.diameter[i]))
                    .collect()
            };
            let stop = &crate::cli::signals::stop_requested;
            let o = if s.dimensions == 3 {
                let mut observe =
                    |st: &dumpsim::cosim::messages::GrainStates,
                     f: &dumpsim::cosim::side3::FluidSide3| {
                        snaps.due(st.time, &s, || grains(st), f)
                    };
                dumpsim::nodes::run_fluid_node3(
                    &s,
                    c,
                    a.model,
                    dumpsim::threads::workers(a.threads)?,
                    &mut observe,
                    stop,
                    resume.as_ref(),
                )?
            } else {
                let mut observe =
                    |st: &dumpsim::cosim::messages::GrainStates,
                     f: &dumpsim::cosim::fluid_side::FluidSide| {
                        snaps.due(st.time, &s, || grains(st), f)
                    };
                dumpsim::nodes::run_fluid_node(&s, c, a.model, &mut observe, stop, resume.as_ref())?
            };
            for f in &snaps.written {
                println!("figure written to {}", f.display());
            }
            println!(
                "fluid node: {} steps answered, {} fluid steps, {:.2} s computing; digest {}",
                o.steps, o.report.fluid_steps, o.compute_s, o.report.fluid_digest
            );
            write(&a.out, "fluid.json", serde_json::to_string_pretty(&o)?)
        }
        NodeKind::Recorder(r) => {
            let a = &r.node;
            let s = load_scenario(a.scenario.as_ref(), &Default::default())?;
            let c = config(a)?;
            let path = r
                .output
                .clone()
                .unwrap_or_else(|| crate::cli::record::default_recording(&s));
            crate::cli::record::prepare(&path)?;
            if let Some(t) = r.idle_timeout {
                anyhow::ensure!(t > 0.0, "--idle-timeout must be positive");
            }
            let opts = dumpsim::nodes::RecorderOptions {
                path: path.clone(),
                decimation: dumpsim::record::Decimation::parse(&r.record.decimate)?,
                topics: dumpsim::record::Topic::parse_list(&r.record.topics)
                    .map_err(anyhow::Error::msg)?,
                idle_timeout: r.idle_timeout,
                resumed_from: match (&a.resume, a.resume_step) {
                    (Some(rec), Some(k)) => Some(dumpsim::record::ResumedFrom {
                        recording: rec.display().to_string(),
                        step: k,
                        time: k as f64 * s.coupling.interval,
                    }),
                    _ => None,
                },
            };
            tracing::info!(domain = c.domain, namespace = %c.namespace, discovery = ?c.discovery, "recorder node");
            crate::cli::signals::install();
            let mut view = match &r.record.rerun {
                Some(t) => {
                    let mut v = dumpsim::replay::View::new(
                        crate::cli::replay::RerunTarget::parse(t)?.open(&s.name)?,
                    );
                    v.set_scenario(s.clone())?;
                    Some(v)
                }
                None => None,
            };
            let mut live = |m: &dumpsim::record::Recorded| {
                if let Some(v) = view.as_mut() {
                    if let Err(e) = v.message(m) {
                        tracing::warn!("live view: {e}; closing it");
                        view = None;
                    }
                }
            };
            let summary = dumpsim::nodes::run_recorder_node(
                &s,
                c,
                &opts,
                &mut live,
                &crate::cli::signals::stop_requested,
            )?;
            if let Some(v) = view.take() {
                if let Err(e) = v.finish() {
                    tracing::warn!("live view: {e}");
                }
            }
            let total: u64 = summary.messages.values().sum();
            println!(
                "recorder node: {} messages ({:.1} MB of CDR) in {} ({:.1} MB), {} duplicates dropped, {} steps missed",
                total,
                summary.payload_bytes as f64 / 1e6,
                path.display(),
                summary.file_bytes as f64 / 1e6,
                summary.duplicates,
                summary.missed_steps
            );
            if summary.missed_steps > 0 {
                tracing::warn!("{} steps of the run are missing from the recording (the recorder started late or fell behind)", summary.missed_steps);
            }
            write(
                &a.out,
                "recorder.json",
                serde_json::to_string_pretty(&summary)?,
            )
        }
    }
}

/// The 3D DEM node: `dem.json` at the end, `dem-partial.json` when stopped during the dump.
fn dem_node3(
    a: &NodeArgs,
    s: &dumpsim::scenario::Scenario,
    c: TransportConfig,
    progress: &mut dyn FnMut(dumpsim::scenario::barge::Progress),
    resume: Option<&dumpsim::cosim::checkpoint::Checkpoint>,
) -> anyhow::Result<()> {
    let o = match dumpsim::nodes::run_dem_node3(
        s,
        c,
        dumpsim::threads::workers(a.threads)?,
        progress,
        &crate::cli::signals::stop_requested,
        &mut dumpsim::nodes::NoWatch,
        resume,
    ) {
        Ok(o) => o,
        Err(dumpsim::nodes::NodeError::Stopped3 { step, partial }) => {
            write(
                &a.out,
                "dem-partial.json",
                serde_json::to_string_pretty(&partial)?,
            )?;
            return Err(dumpsim::nodes::NodeError::Stopped3 { step, partial }.into());
        }
        Err(e) => return Err(e.into()),
    };
    println!(
        "dem node (3D): {} spheres, {} intervals, {:.3} s simulated, ended by {:?}; span95 {:.2} cm; DEM {:.2} s, waiting for the fluid {:.2} s; digest {}",
        o.dump.spheres,
        o.intervals,
        o.dump.simulated_time,
        o.dump.ended_by,
        o.dump.deposit.profile.widths.span95 * 100.0,
        o.compute_s,
        o.wait_s,
        o.dump.digest
    );
    write(&a.out, "dem.json", serde_json::to_string_pretty(&o)?)
}
