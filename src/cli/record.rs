//! `dumpsim node recorder`, `dumpsim replay`, and the recording and live-view options of
//! `dumpsim run`.

use anyhow::Context;
use clap::Args;
use dumpsim::cosim::driver::{DemSide, Observer};
use dumpsim::cosim::fluid_side::FluidSide;
use dumpsim::cosim::messages::{Finish, FluidField, FluidSampleSet, GrainStates};
use dumpsim::record::{now_ns, Decimation, McapRecorder, RecordError, Recorded};
use dumpsim::replay::View;
use dumpsim::scenario::barge::Progress;
use dumpsim::scenario::Scenario;
use std::path::{Path, PathBuf};

/// Where a Rerun view goes.
#[derive(Debug, Clone, PartialEq)]
pub enum RerunTarget {
    /// An `.rrd` file.
    Save(PathBuf),
    /// A viewer started from `rerun` on PATH.
    Spawn,
    /// A running viewer (gRPC URL, e.g. `rerun+http://127.0.0.1:9876/proxy`).
    Connect(String),
}

impl RerunTarget {
    /// `spawn`, a URL (`rerun+http://…`, `http://…`), or a path ending in `.rrd`.
    pub fn parse(s: &str) -> anyhow::Result<Self> {
        if s == "spawn" {
            Ok(Self::Spawn)
        } else if s.starts_with("rerun+http")
            || s.starts_with("http://")
            || s.starts_with("https://")
        {
            Ok(Self::Connect(s.to_string()))
        } else if s.ends_with(".rrd") {
            Ok(Self::Save(PathBuf::from(s)))
        } else {
            anyhow::bail!("--rerun {s}: expected `spawn`, a viewer URL (rerun+http://HOST:PORT/proxy) or a file ending in .rrd")
        }
    }

    /// Opens a recording stream with the dumpsim blueprint.
    pub fn open(&self, name: &str) -> anyhow::Result<rerun::RecordingStream> {
        let b = rerun::RecordingStreamBuilder::new("dumpsim")
            .recording_name(name)
            .with_blueprint(dumpsim::replay::blueprint());
        Ok(match self {
            Self::Save(p) => {
                if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                    anyhow::ensure!(
                        dir.is_dir(),
                        "cannot write {}: folder {} does not exist",
                        p.display(),
                        dir.display()
                    );
                }
                b.save(p)
                    .with_context(|| format!("cannot write the Rerun file {}", p.display()))?
            }
            Self::Spawn => b.spawn().context(
                "cannot start a Rerun viewer: is `rerun` on PATH? (pip install rerun-sdk==0.36.3)",
            )?,
            Self::Connect(url) => b
                .connect_grpc_opts(url.clone())
                .with_context(|| format!("cannot connect to the Rerun viewer at {url}"))?,
        })
    }
}

/// Options of `dumpsim replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording (MCAP).
    file: PathBuf,
    /// Write the Rerun file here; default next to the input with extension `.rrd`.
    #[arg(long)]
    save: Option<PathBuf>,
    /// Start a Rerun viewer (`rerun` on PATH) and stream into it instead of saving.
    #[arg(long, conflicts_with_all = ["save", "connect"])]
    spawn: bool,
    /// Stream into a running viewer at this URL (e.g. rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, conflicts_with = "save")]
    connect: Option<String>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Write what the replay logged (entity paths and counts, bytes, truncation) as JSON here.
    #[arg(long)]
    report: Option<PathBuf>,
}

/// `dumpsim replay`.
pub fn replay(a: ReplayArgs) -> anyhow::Result<()> {
    let reader = dumpsim::record::RecordingReader::open(&a.file)?;
    let size = std::fs::metadata(&a.file).map(|m| m.len()).unwrap_or(0);
    let target = if a.spawn {
        RerunTarget::Spawn
    } else if let Some(url) = &a.connect {
        RerunTarget::Connect(url.clone())
    } else {
        RerunTarget::Save(
            a.save
                .clone()
                .unwrap_or_else(|| a.file.with_extension("rrd")),
        )
    };
    let name = a
        .file
        .file_stem()
        .map_or("recording".into(), |s| s.to_string_lossy().to_string());
    let rec = target.open(&name)?;
    let pb = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let pb = indicatif::ProgressBar::new(size.max(1));
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "replay [{bar:40}] {bytes}/{total_bytes} ({bytes_per_sec}, {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        pb
    };
    let start = std::time::Instant::now();
    let report = dumpsim::replay::replay(reader, rec, &mut |b| pb.set_position(b))?;
    pb.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    if let Some(w) = &report.truncated {
        eprintln!("warning: {w}");
    }
    println!(
        "replayed {} messages, {:.1} MB of MCAP in {:.2} s ({:.1} MB/s), last step {}",
        report.messages,
        report.bytes as f64 / 1e6,
        secs,
        report.bytes as f64 / 1e6 / secs.max(1e-9),
        report.last_step.map_or("none".into(), |s| s.to_string())
    );
    for (path, n) in &report.entities {
        println!("  {path:<32} {n}");
    }
    match &target {
        RerunTarget::Save(p) => println!(
            "Rerun file written to {} (open it with `rerun {}`)",
            p.display(),
            p.display()
        ),
        RerunTarget::Spawn => println!("streamed into the spawned viewer"),
        RerunTarget::Connect(u) => println!("streamed into the viewer at {u}"),
    }
    if let Some(p) = &a.report {
        std::fs::write(p, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}

/// Recording options of `dumpsim run` and `dumpsim node recorder`.
#[derive(Debug, Args, Clone)]
pub struct RecordArgs {
    /// Keep every N-th message of some topics, e.g. `grain_states=2,fluid_field=5` (for the grain
    /// states and samples that is every N-th step; the last one is always kept). Default: all.
    #[arg(long, default_value = "")]
    pub decimate: String,
    /// Record only these topics (names without the namespace, comma-separated: hello, grain_states,
    /// fluid_samples, fluid_field, finish, clock). Default: all.
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// Also show the run live in Rerun: `spawn` (default), a viewer URL, or a file ending in .rrd.
    #[arg(long, num_args = 0..=1, default_missing_value = "spawn")]
    pub rerun: Option<String>,
}

/// The default recording path: `recordings/<scenario>-<UTC stamp>.mcap`.
pub fn default_recording(s: &Scenario) -> PathBuf {
    PathBuf::from("recordings").join(format!("{}-{}.mcap", s.name, crate::cli::run::utc_stamp()))
}

/// Creates the folder of a recording file.
pub fn prepare(path: &Path) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the recordings folder {}", dir.display()))?;
    }
    Ok(())
}

/// Records an in-process run (no DDS) with the same layout as the recorder node, and optionally
/// shows it live.
pub struct InProcessRecorder {
    rec: Option<McapRecorder<std::fs::File>>,
    view: Option<View>,
    /// The first error; the run goes on, and the error is reported at its end.
    pub error: Option<RecordError>,
    field_every: u64,
}

impl InProcessRecorder {
    /// Starts recording into `path` (if given) and viewing into `rerun` (if given).
    pub fn new(
        s: &Scenario,
        path: Option<&Path>,
        args: &RecordArgs,
        field_every: u64,
    ) -> anyhow::Result<Self> {
        let decimation = Decimation::parse(&args.decimate)?;
        let kinds = dumpsim::record::Kind::parse_list(&args.topics).map_err(anyhow::Error::msg)?;
        let rec = match path {
            Some(p) => {
                prepare(p)?;
                Some(McapRecorder::create_selected(
                    p, s, "/dumpsim", decimation, &kinds,
                )?)
            }
            None => None,
        };
        let view = match &args.rerun {
            Some(t) => {
                let mut v = View::new(RerunTarget::parse(t)?.open(&s.name)?);
                v.set_scenario(s.clone())?;
                Some(v)
            }
            None => None,
        };
        Ok(Self {
            rec,
            view,
            error: None,
            field_every,
        })
    }

    fn put(&mut self, m: Recorded) {
        if let Some(r) = self.rec.as_mut().filter(|_| self.error.is_none()) {
            let t = now_ns();
            if let Err(e) = r.record(&m, t, t) {
                tracing::error!("{e}; the run goes on without recording");
                self.error = Some(e);
            }
        }
        if let Some(v) = self.view.as_mut() {
            if let Err(e) = v.message(&m) {
                tracing::warn!("live view: {e}; closing it");
                self.view = None;
            }
        }
    }

    /// Finishes the file and the view.
    pub fn finish(mut self) -> anyhow::Result<Option<dumpsim::record::RecordingSummary>> {
        if let Some(v) = self.view.take() {
            if let Err(e) = v.finish() {
                tracing::warn!("live view: {e}");
            }
        }
        if let Some(e) = self.error.take() {
            return Err(e.into());
        }
        match self.rec.take() {
            Some(r) => Ok(Some(r.finish()?.0)),
            None => Ok(None),
        }
    }
}

impl Observer for InProcessRecorder {
    fn states(&mut self, m: &GrainStates) {
        self.put(Recorded::GrainStates(m.clone()));
    }
    fn samples(&mut self, m: &FluidSampleSet) {
        self.put(Recorded::FluidSamples(m.clone()));
    }
    fn field_every(&self) -> u64 {
        self.field_every
    }
    fn field(&mut self, m: &FluidField) {
        self.put(Recorded::FluidField(m.clone()));
    }
    fn finished(&mut self, m: &Finish) {
        self.put(Recorded::Finish(*m));
    }
}

/// Two observers in turn.
pub struct Both<'a, A: Observer, B: Observer>(pub &'a mut A, pub &'a mut B);

impl<A: Observer, B: Observer> Observer for Both<'_, A, B> {
    fn interval(&mut self, step: u64, dem: &DemSide, fluid: &FluidSide) {
        self.0.interval(step, dem, fluid);
        self.1.interval(step, dem, fluid);
    }
    fn progress(&mut self, p: Progress) {
        self.0.progress(p);
        self.1.progress(p);
    }
    fn states(&mut self, m: &GrainStates) {
        self.0.states(m);
        self.1.states(m);
    }
    fn samples(&mut self, m: &FluidSampleSet) {
        self.0.samples(m);
        self.1.samples(m);
    }
    fn field_every(&self) -> u64 {
        self.0.field_every().max(self.1.field_every())
    }
    fn field(&mut self, m: &FluidField) {
        self.0.field(m);
        self.1.field(m);
    }
    fn finished(&mut self, m: &Finish) {
        self.0.finished(m);
        self.1.finished(m);
    }
}
