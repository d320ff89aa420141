//! `dumpsim run --resume REC [--at TIME]`: the checkpoint pair a run goes on from
//! ([`dumpsim::cosim::checkpoint`]), the scenario it was made with, and the checks that refuse a
//! recording that cannot give the bits of its run.

use crate::cli::common::{overridden, Overrides};
use anyhow::Context;
use dumpsim::cosim::checkpoint::{Checkpoint, Side};
use dumpsim::scenario::Scenario;
use std::path::{Path, PathBuf};

/// What a resumed run starts from.
#[derive(Debug, Clone)]
pub struct Resume {
    /// The recording read.
    pub path: PathBuf,
    /// The scenario (the recording's, or the one given, checked against the checkpoint).
    pub scenario: Scenario,
    /// The DEM's checkpoint.
    pub dem: Checkpoint,
    /// The fluid's checkpoint of the same step.
    pub fluid: Checkpoint,
}

impl Resume {
    /// Says on the terminal where the run goes on from.
    pub fn announce(&self) {
        println!(
            "resuming {} from its checkpoint of step {} (t = {:.3} s after the release)",
            self.path.display(),
            self.dem.step,
            self.dem.time
        );
    }
}

impl Resume {
    /// Before a resumed run in one process: says where it goes on from, drops the snapshots due
    /// before the checkpoint and notes the origin in the new recording.
    pub fn begin_in_process(
        &self,
        snaps: &mut crate::cli::run::Snapshots,
        recorder: &mut crate::cli::record::InProcessRecorder,
    ) {
        self.announce();
        snaps.skip_before(self.dem.time);
        recorder.note_resumed(&self.path, self.dem.step, self.dem.time);
    }
}

/// Reads `rec` and picks its last complete checkpoint pair (at or before `at`), with the scenario
/// (`scenario`, or the recording's, either with the overrides `o`), refusing with the reason a
/// recording without one, or whose checkpoint this build cannot resume to the same bits.
pub fn prepare(
    rec: &Path,
    at: Option<f64>,
    scenario: Option<&PathBuf>,
    o: &Overrides,
) -> anyhow::Result<Resume> {
    if let Some(t) = at {
        anyhow::ensure!(
            t.is_finite() && t >= 0.0,
            "--at {t}: give a simulated time after the release, in seconds (0 or more)"
        );
    }
    let r = dumpsim::record::read::resumable(rec)
        .with_context(|| format!("cannot resume from {}", rec.display()))?;
    if let Some(t) = &r.truncated {
        tracing::warn!("{t}");
    }
    let scenario = match scenario {
        Some(p) => crate::cli::common::load_scenario(Some(p), o)?,
        None => {
            let text = r.scenario.as_deref().with_context(|| {
                format!(
                    "{} has no scenario.toml attachment: give the scenario with --scenario",
                    rec.display()
                )
            })?;
            let s = Scenario::from_toml(text, &format!("{} (scenario.toml)", rec.display()))?;
            overridden(s, o)?
        }
    };
    let Some((dem, fluid)) = r.checkpoints.latest(at) else {
        let incomplete = r.checkpoints.incomplete_steps();
        let whole = r.checkpoints.complete_steps();
        anyhow::bail!(
            "{} holds no complete checkpoint{}: {}{}",
            rec.display(),
            at.map_or(String::new(), |t| format!(" at or before t = {t} s")),
            if whole.is_empty() {
                "it was recorded with --checkpoint-every 0, ended before its first checkpoint, or \
                 with a fluid node that writes none"
                    .to_string()
            } else {
                format!(
                    "the first is at t = {:.3} s",
                    r.checkpoints
                        .get(whole[0], Side::Dem)
                        .map_or(0.0, |c| c.time)
                )
            },
            if incomplete.is_empty() {
                String::new()
            } else {
                format!(" (incomplete ones, cut while written or of one side only, at steps {incomplete:?})")
            }
        );
    };
    let dims = scenario.dimensions;
    dem.check(&scenario, Side::Dem, dims)
        .and_then(|()| fluid.check(&scenario, Side::Fluid, dims))
        .with_context(|| {
            format!(
                "cannot resume from the checkpoint of step {} in {}",
                dem.step,
                rec.display()
            )
        })?;
    Ok(Resume {
        path: rec.to_path_buf(),
        scenario,
        dem: dem.clone(),
        fluid: fluid.clone(),
    })
}

/// Adds to the run's `summary.json` where it resumed from: `resumed_from` (the recording, the
/// step and time of the checkpoint), and that its wall time covers only the part run after it.
pub fn note_in_summary(out: &Path, r: &Resume) -> anyhow::Result<()> {
    let p = out.join("summary.json");
    let text =
        std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
    let mut v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("cannot read {}", p.display()))?;
    if let Some(o) = v.as_object_mut() {
        o.insert(
            "resumed_from".into(),
            serde_json::json!({
                "recording": r.path.display().to_string(),
                "step": r.dem.step,
                "time_s": r.dem.time,
                "note": "wall_time_s and real_time_factor cover the part run after the checkpoint",
            }),
        );
    }
    std::fs::write(&p, serde_json::to_string_pretty(&v)?)
        .with_context(|| format!("cannot write {}", p.display()))
}
