//! The recording and live-view options of `dumpsim run` and `dumpsim node recorder`, and the
//! in-process recorder (`dumpsim replay` is in `replay.rs`).

use crate::cli::replay::RerunTarget;
use anyhow::Context;
use clap::Args;
use dumpsim::cosim::checkpoint::{Checkpoint, CHECKPOINT_PART_BYTES};
use dumpsim::cosim::driver::Observer;
use dumpsim::cosim::messages::{Finish, FluidField, FluidSampleSet, GrainStates};
use dumpsim::record::{
    source_date_epoch_ns, stamp_ns, Decimation, McapRecorder, RecordError, Recorded,
};
use dumpsim::replay::View;
use dumpsim::scenario::barge::Progress;
use dumpsim::scenario::Scenario;
use std::path::{Path, PathBuf};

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
    PathBuf::from("recordings").join(format!(
        "{}-{}.mcap",
        s.name,
        crate::cli::common::utc_stamp()
    ))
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
    /// A checkpoint every this many coupling steps (0: none).
    checkpoint_every: u64,
    /// `SOURCE_DATE_EPOCH` as read when the recording started.
    epoch: Option<u64>,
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
        let kinds = dumpsim::record::Topic::parse_list(&args.topics).map_err(anyhow::Error::msg)?;
        let rec = match path {
            Some(p) => {
                prepare(p)?;
                // In process: recorded as a default (loopback) node run offers its topics.
                Some(McapRecorder::create_selected(
                    p, s, "/dumpsim", decimation, &kinds, true,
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
            checkpoint_every: 0,
            epoch: source_date_epoch_ns(),
        })
    }

    /// Records a checkpoint of both sides every `every` coupling steps (0: none), each written
    /// out at once so that a kill after it keeps it.
    pub fn with_checkpoints(mut self, every: u64) -> Self {
        if self.rec.is_some() {
            self.checkpoint_every = every;
        }
        self
    }

    /// Notes in the recording that the run resumed from step `step` of the recording `from`.
    pub fn note_resumed(&mut self, from: &Path, step: u64, time: f64) {
        if let Some(r) = self.rec.as_mut() {
            let from = dumpsim::record::ResumedFrom {
                recording: from.display().to_string(),
                step,
                time,
            };
            if let Err(e) = r.note_resumed(&from) {
                tracing::error!("{e}; the run goes on without recording");
                self.error = Some(e);
            }
        }
    }

    fn put(&mut self, m: Recorded) {
        if let Some(r) = self.rec.as_mut().filter(|_| self.error.is_none()) {
            let t = stamp_ns(self.epoch, m.sim_time());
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

impl<D, F> Observer<D, F> for InProcessRecorder {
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
    fn checkpoint_every(&self) -> u64 {
        self.checkpoint_every
    }
    fn checkpoint(&mut self, dem: &Checkpoint, fluid: &Checkpoint) {
        for c in [dem, fluid] {
            for p in c.parts(CHECKPOINT_PART_BYTES) {
                self.put(Recorded::Checkpoint(p));
            }
        }
        if let Some(r) = self.rec.as_mut().filter(|_| self.error.is_none()) {
            if let Err(e) = r.flush() {
                tracing::error!("{e}; the run goes on without recording");
                self.error = Some(e);
            }
        }
    }
}

/// Two observers in turn.
pub struct Both<'a, A, B>(pub &'a mut A, pub &'a mut B);

impl<D, F, A: Observer<D, F>, B: Observer<D, F>> Observer<D, F> for Both<'_, A, B> {
    fn interval(&mut self, step: u64, dem: &D, fluid: &F) {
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
    fn stop_requested(&self) -> bool {
        self.0.stop_requested() || self.1.stop_requested()
    }
    fn checkpoint_every(&self) -> u64 {
        self.0.checkpoint_every().max(self.1.checkpoint_every())
    }
    fn checkpoint(&mut self, dem: &Checkpoint, fluid: &Checkpoint) {
        self.0.checkpoint(dem, fluid);
        self.1.checkpoint(dem, fluid);
    }
}
