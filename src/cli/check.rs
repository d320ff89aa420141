//! `dumpsim check-fluid-node`: runs our DEM node against a fluid node started by a command and
//! reports, point by point, whether that node follows the contract of `msgs/README.md`.

use anyhow::Context;
use clap::Args;
use dumpsim::cosim::messages::{Hello, MessageError};
use dumpsim::cosim::protocol::ProtocolError;
use dumpsim::nodes::PartnerWatch;
use dumpsim::transport::{Discovery, TransportConfig};
use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// Options of `dumpsim check-fluid-node`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The fluid node to check, run through `sh -c`. `{scenario}`, `{namespace}` and `{domain}` are
    /// replaced (and set in DUMPSIM_SCENARIO, DUMPSIM_NAMESPACE, ROS_DOMAIN_ID), e.g.
    /// "dumpsim node fluid --scenario {scenario} --namespace {namespace}".
    #[arg(long)]
    fluid_cmd: String,
    /// Scenario (default: the embedded default), run for --end-time only.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Simulated time after the release to run (s).
    #[arg(long, default_value_t = 0.1)]
    end_time: f64,
    /// Topic namespace of the check.
    #[arg(long, default_value = "/dumpsim_check")]
    namespace: String,
    /// Discovery range; default loopback only.
    #[arg(long, value_parser = crate::cli::common::choice::<Discovery>())]
    discovery: Option<Discovery>,
    /// Seconds the node may take to answer a step.
    #[arg(long, default_value_t = 3.0)]
    step_timeout: f64,
    /// Seconds the node may take to appear.
    #[arg(long, default_value_t = 30.0)]
    start_timeout: f64,
    /// Write the report as JSON here.
    #[arg(long)]
    report: Option<PathBuf>,
    #[command(flatten)]
    security: crate::cli::common::SecurityArgs,
}

#[derive(Default)]
struct Collector {
    peer: Option<Hello>,
    accepted: u64,
    repeats: u64,
    out_of_order: Vec<String>,
    lengths: Vec<String>,
    non_finite: Vec<String>,
    version: Vec<String>,
    acknowledged: bool,
}

impl PartnerWatch for Collector {
    fn handshake(&mut self, peer: &Hello) {
        self.peer = Some(peer.clone());
    }
    fn samples(&mut self, expected: u64, step: u64, v: &Result<(), ProtocolError>) {
        match v {
            Ok(()) if step == expected => self.accepted += 1,
            Ok(()) => self.repeats += 1,
            Err(e @ ProtocolError::OutOfOrder { .. }) => self.out_of_order.push(e.to_string()),
            Err(ProtocolError::Malformed { source, .. }) => {
                let s = source.to_string();
                match source {
                    MessageError::Length { .. }
                    | MessageError::PartRange { .. }
                    | MessageError::PartTotal { .. }
                    | MessageError::PartOverlap { .. } => self.lengths.push(s),
                    MessageError::Version { .. } => self.version.push(s),
                    _ => self.non_finite.push(s),
                }
            }
            Err(e) => self.out_of_order.push(e.to_string()),
        }
    }
    fn acknowledged(&mut self) {
        self.acknowledged = true;
    }
}

/// One point of the contract and its verdict.
#[derive(Debug, serde::Serialize)]
struct Point {
    point: &'static str,
    passed: bool,
    detail: String,
}

fn first(v: &[String]) -> String {
    match v.len() {
        0 => String::new(),
        1 => v[0].clone(),
        n => format!("{} (and {} more)", v[0], n - 1),
    }
}

/// A fluid node under test: started by a command on scenario `s` (written into a folder of its
/// own, with the node's output in `fluid.log` there). The folder is removed when the node passes
/// ([`NodeUnderTest::passed`]) and kept, for its log, when it fails.
struct NodeUnderTest {
    child: std::process::Child,
    cmd: String,
    dir: PathBuf,
    log: PathBuf,
}

impl NodeUnderTest {
    fn start(
        template: &str,
        s: &dumpsim::scenario::Scenario,
        config: &TransportConfig,
        tag: &str,
    ) -> anyhow::Result<Self> {
        let dir = std::env::temp_dir().join(format!("dumpsim-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let scen = dir.join("scenario.toml");
        std::fs::write(&scen, s.to_toml())
            .with_context(|| format!("cannot write {}", scen.display()))?;
        let log = dir.join("fluid.log");
        let file = std::fs::File::create(&log)
            .with_context(|| format!("cannot create {}", log.display()))?;
        let (mut c, cmd) =
            crate::cli::common::node_command(template, &scen, &config.namespace, config.domain);
        let child = c
            .stdin(Stdio::null())
            .stdout(file.try_clone()?)
            .stderr(file)
            .spawn()
            .with_context(|| format!("cannot start `{cmd}`"))?;
        Ok(Self {
            child,
            cmd,
            dir,
            log,
        })
    }

    /// The node passed: its folder (scenario and log) is not needed any more.
    fn passed(self) {
        if let Err(e) = std::fs::remove_dir_all(&self.dir) {
            tracing::warn!("cannot remove {}: {e}", self.dir.display());
        }
    }

    /// Gives the node a moment to exit by itself after the final message, then stops it.
    fn stop(&mut self) {
        stop_node(&mut self.child);
    }
}

/// The transport of the check: namespace, discovery, (step, start) time-outs, security flags.
fn config(
    namespace: &str,
    discovery: Option<Discovery>,
    (step_timeout, start_timeout): (f64, f64),
    security: &crate::cli::common::SecurityArgs,
) -> anyhow::Result<TransportConfig> {
    anyhow::ensure!(
        step_timeout > 0.0 && start_timeout > 0.0,
        "--step-timeout and --start-timeout must be positive"
    );
    let mut c = TransportConfig::from_env(namespace, discovery)?;
    c.step_timeout = step_timeout;
    c.start_timeout = start_timeout;
    security.apply(c)
}

/// Gives a node a moment to exit by itself after the final message, then stops it.
fn stop_node(child: &mut std::process::Child) {
    let until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < until {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    crate::cli::signals::terminate(child);
    let _ = child.wait();
}

/// Options of `dumpsim replay-node`.
#[derive(Debug, Args)]
pub struct ReplayNodeArgs {
    /// A recording with every step (made without --decimate), e.g. of a serial run.
    file: PathBuf,
    /// The fluid node, run through `sh -c` (placeholders as for check-fluid-node).
    #[arg(long)]
    fluid_cmd: String,
    /// Topic namespace.
    #[arg(long, default_value = "/dumpsim_replay")]
    namespace: String,
    /// Discovery range; default loopback only.
    #[arg(long, value_parser = crate::cli::common::choice::<Discovery>())]
    discovery: Option<Discovery>,
    /// Seconds the node may take to answer a step.
    #[arg(long, default_value_t = 5.0)]
    step_timeout: f64,
    /// Seconds the node may take to appear.
    #[arg(long, default_value_t = 30.0)]
    start_timeout: f64,
    /// Write the comparison as JSON here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Exit with an error unless every answer equals the recorded samples bit for bit.
    #[arg(long)]
    expect_identical: bool,
    #[command(flatten)]
    security: crate::cli::common::SecurityArgs,
}

/// `dumpsim replay-node`: feeds the recorded grain states to a fluid node and compares its
/// answers with the recorded samples.
pub fn replay_node(a: ReplayNodeArgs) -> anyhow::Result<()> {
    use dumpsim::record::{ReadItem, RecordingReader};
    let mut reader = RecordingReader::open(&a.file)?;
    let scenario = loop {
        match reader.next_item()? {
            Some(ReadItem::Attachment { name, data }) if name == "scenario.toml" => {
                let text = String::from_utf8(data)
                    .map_err(|_| anyhow::anyhow!("the scenario.toml attachment is not UTF-8"))?;
                break dumpsim::scenario::Scenario::from_toml(
                    &text,
                    "the recording's scenario.toml",
                )?;
            }
            Some(ReadItem::Message { .. }) | None => anyhow::bail!(
                "{} holds no scenario.toml attachment before its messages: not a dumpsim recording",
                a.file.display()
            ),
            Some(_) => {}
        }
    };
    let config = config(
        &a.namespace,
        a.discovery,
        (a.step_timeout, a.start_timeout),
        &a.security,
    )?;
    let mut node = NodeUnderTest::start(&a.fluid_cmd, &scenario, &config, "replay-node")?;
    println!(
        "feeding the grain states of {} (scenario {}) to `{}`; its output goes to {} (removed if it passes)",
        a.file.display(),
        scenario.name,
        node.cmd,
        node.log.display()
    );
    crate::cli::signals::install();
    let result = dumpsim::nodes::feed_fluid_node(
        &mut reader,
        &scenario,
        config,
        &crate::cli::signals::stop_requested,
    );
    node.stop();
    let r = result.with_context(|| format!("the node's output is in {}", node.log.display()))?;
    if let Some(w) = &reader.truncated {
        eprintln!("warning: {w}");
    }
    println!(
        "{} steps fed; {} answers bit-identical to the recording, {} steps had no recorded samples; final message {}",
        r.steps,
        r.identical,
        r.unrecorded,
        if r.acknowledged { "acknowledged" } else { "NOT acknowledged" }
    );
    for (field, d) in &r.max_abs_difference {
        println!("  largest |difference| in {field:<8} {d:.3e}");
    }
    if let Some((step, field, d)) = &r.first_difference {
        println!(
            "  first difference at step {step}, field {field} (largest |difference| there {d:.3e})"
        );
    }
    if let Some(p) = &a.report {
        std::fs::write(p, serde_json::to_string_pretty(&r)?)
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    if a.expect_identical && (r.identical != r.steps || r.steps == 0) {
        anyhow::bail!(
            "{} of {} answers differ from the recording (the node's output is in {})",
            r.steps - r.identical,
            r.steps,
            node.log.display()
        );
    }
    node.passed();
    Ok(())
}

/// `dumpsim check-fluid-node`.
pub fn check(a: CheckArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.end_time > 0.0, "--end-time must be positive");
    let mut s = crate::cli::common::load_scenario(a.scenario.as_ref(), &Default::default())?;
    s.run.end_time = s.run.end_time.min(a.end_time);
    let config = config(
        &a.namespace,
        a.discovery,
        (a.step_timeout, a.start_timeout),
        &a.security,
    )?;
    let mut node = NodeUnderTest::start(&a.fluid_cmd, &s, &config, "check")?;
    println!("checking the fluid node `{}`", node.cmd);
    println!(
        "  scenario {} for {} s, namespace {}, ROS_DOMAIN_ID {}; its output goes to {} (removed if it passes)",
        s.name,
        s.run.end_time,
        config.namespace,
        config.domain,
        node.log.display()
    );
    crate::cli::signals::install();
    let mut watch = Collector::default();
    let stop = &crate::cli::signals::stop_requested;
    let result = if s.dimensions == 3 {
        dumpsim::nodes::run_dem_node3(
            &s,
            config.clone(),
            dumpsim::work::serial(),
            &mut |_| {},
            stop,
            &mut watch,
            None,
        )
        .map(|o| o.intervals)
    } else {
        dumpsim::nodes::run_dem_node_watched(
            &s,
            config.clone(),
            dumpsim::work::serial(),
            &mut |_| {},
            stop,
            &mut watch,
            None,
        )
        .map(|o| o.intervals)
    };
    node.stop();
    let err = result.as_ref().err().map(|e| e.to_string());
    let intervals = result.as_ref().ok().copied();
    let w = &watch;
    let points = vec![
        Point {
            point: "handshake (Hello with role fluid, this contract version, same scenario)",
            passed: w.peer.is_some(),
            detail: match (&w.peer, &err) {
                (Some(p), _) => format!("scenario `{}`", p.scenario),
                (None, Some(e)) => e.clone(),
                (None, None) => "no Hello".into(),
            },
        },
        Point {
            point: "answers every step within the step time-out",
            passed: result.is_ok(),
            detail: match (&err, intervals) {
                (None, Some(k)) => {
                    format!("{} steps answered ({} repeats ignored)", k + 1, w.repeats)
                }
                (Some(e), _) => format!("{e} ({} steps answered before)", w.accepted),
                _ => String::new(),
            },
        },
        Point {
            point: "answers in order (each FluidSamples carries the step it answers)",
            passed: w.out_of_order.is_empty() && w.accepted > 0,
            detail: first(&w.out_of_order),
        },
        Point {
            point: "contract version in every message",
            passed: w.version.is_empty() && w.accepted > 0,
            detail: first(&w.version),
        },
        Point {
            point:
                "arrays of the right length (one entry per grain; parts that cover the step once)",
            passed: w.lengths.is_empty() && w.accepted > 0,
            detail: first(&w.lengths),
        },
        Point {
            point: "finite values",
            passed: w.non_finite.is_empty() && w.accepted > 0,
            detail: first(&w.non_finite),
        },
        Point {
            point: "acknowledges the final message (Hello with role fluid-done)",
            passed: w.acknowledged,
            detail: if w.acknowledged {
                String::new()
            } else if result.is_ok() {
                "no acknowledgement".into()
            } else {
                "not reached".into()
            },
        },
    ];
    for p in &points {
        println!(
            "  {}  {}{}",
            if p.passed { "PASS" } else { "FAIL" },
            p.point,
            if p.detail.is_empty() {
                String::new()
            } else {
                format!(": {}", p.detail)
            }
        );
    }
    let passed = points.iter().filter(|p| p.passed).count();
    println!("{passed} of {} points passed", points.len());
    if let Some(p) = &a.report {
        std::fs::write(p, serde_json::to_string_pretty(&points)?)
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    if passed < points.len() {
        let tail = std::fs::read_to_string(&node.log).unwrap_or_default();
        let lines: Vec<&str> = tail.lines().collect();
        eprintln!(
            "the end of the node's output ({}):\n{}",
            node.log.display(),
            lines[lines.len().saturating_sub(6)..].join("\n")
        );
        anyhow::bail!(
            "the fluid node does not follow the contract ({} of {} points failed)",
            points.len() - passed,
            points.len()
        );
    }
    node.passed();
    Ok(())
}
