//! The recorder node: every topic of a run into one MCAP file, finished when the run ends.

use super::NodeError;
use crate::cosim::protocol::Role;
use crate::cosim::topics::Topic;
use crate::scenario::Scenario;
use crate::transport::{publish, Hello, TransportConfig};
use std::time::{Duration, Instant};

/// After a stop request: the quiet that ends the recording (what had arrived is written first).
const STOP_QUIET: Duration = Duration::from_millis(50);

/// After a stop request: the longest the recorder goes on writing what keeps arriving.
const STOP_GRACE: Duration = Duration::from_secs(1);

/// How the recorder node records.
#[derive(Debug, Clone)]
pub struct RecorderOptions {
    /// The MCAP file.
    pub path: std::path::PathBuf,
    /// Per-topic decimation.
    pub decimation: crate::record::Decimation,
    /// The topics to record.
    pub topics: Vec<crate::record::Topic>,
    /// Stop (and finish the file) after this many seconds without any message once the run has
    /// started; `None`: wait until the run ends or a signal.
    pub idle_timeout: Option<f64>,
    /// The run resumes from the checkpoint of this recording at this step and time: noted in the
    /// file (metadata `dumpsim_resumed`).
    pub resumed_from: Option<crate::record::ResumedFrom>,
}

/// Runs the recorder node: announces itself (so a DEM started with `wait_for_recorder` waits for
/// it), records every topic of the run into the MCAP file, and finishes the file when the run ends
/// (the `Finish` message, then half a second of quiet), on `stop()` (Ctrl-C, SIGTERM: once what
/// has arrived is written and 50 ms passed without a message) or after the idle time-out. Every
/// message it keeps is also handed to `live` (e.g. a Rerun view).
pub fn run_recorder_node(
    s: &Scenario,
    config: TransportConfig,
    opts: &RecorderOptions,
    live: &mut dyn FnMut(&crate::record::Recorded),
    stop: &dyn Fn() -> bool,
) -> Result<crate::record::RecordingSummary, NodeError> {
    use crate::record::{now_ns, McapRecorder, Recorded};
    let mut rec = McapRecorder::create_selected(
        &opts.path,
        s,
        &config.namespace,
        opts.decimation,
        &opts.topics,
        config.parted(),
    )?;
    if let Some(from) = &opts.resumed_from {
        rec.note_resumed(from)?;
    }
    let mut link = crate::transport::RecorderLink::new(config.clone())?;
    let hello = Hello::of(Role::Recorder, s, 0);
    tracing::info!(file = %opts.path.display(), namespace = %config.namespace, "recording");
    let mut started = false;
    let mut finished_at: Option<Instant> = None;
    let mut last_message = Instant::now();
    let mut last_hello = Instant::now() - Duration::from_secs(1);
    let mut failure: Option<NodeError> = None;
    // The ids, diameters and densities of step 0, to make later grain states whole for the view.
    let mut statics = None;
    let mut incomplete_warned = false;
    // When a stop was asked for: the recording ends once what has arrived is written and nothing
    // more came for STOP_QUIET (at the latest STOP_GRACE after the request).
    let mut stop_asked: Option<Instant> = None;
    loop {
        if stop_asked.is_none() && stop() {
            tracing::info!("stopped on request; finishing the recording");
            stop_asked = Some(Instant::now());
        }
        // Greets every 100 ms until the run starts, then every 500 ms until its final message: the
        // hello topic is volatile, and a fluid node that waits for the recorder may match the
        // recorder's writer only after the DEM's first grain states (seen: the fluid then waited
        // for a greeting that had stopped, and the DEM gave up after its step time-out).
        let every = Duration::from_millis(if started { 500 } else { 100 });
        if finished_at.is_none() && last_hello.elapsed() >= every {
            publish(&link.hello_out, Topic::Hello, hello.clone())?;
            last_hello = Instant::now();
        }
        let got = link.drain(Duration::from_millis(20), &mut |mut m, sent| {
            if failure.is_some() {
                return;
            }
            if let Recorded::GrainStates(g) = &mut m {
                if let Err(e) = g.complete(&mut statics) {
                    if !incomplete_warned {
                        tracing::warn!("{e}: recorded as received (the recorder started late)");
                        incomplete_warned = true;
                    }
                }
            }
            if let Recorded::Hello(h) = &m {
                if Role::of(h) == Some(Role::Recorder) {
                    return;
                }
                if let Err(e) = crate::cosim::protocol::check_peer(h, &hello) {
                    failure = Some(crate::transport::TransportError::from(e).into());
                    return;
                }
            }
            if let Recorded::GrainStates(g) = &m {
                started = true;
                super::kill_point(Role::Recorder, g.step);
            }
            if matches!(m, Recorded::Finish(_)) {
                finished_at = Some(Instant::now());
            }
            let t = now_ns();
            // A checkpoint's last part goes to disk at once, so that a kill after it keeps it.
            let last_part = matches!(&m, Recorded::Checkpoint(p) if p.part + 1 == p.parts);
            match rec.record(&m, t, sent.unwrap_or(t)) {
                Ok(true) if last_part => {
                    if let Err(e) = rec.flush() {
                        failure = Some(e.into());
                    }
                }
                Ok(true) => live(&m),
                Ok(false) => {}
                Err(e) => failure = Some(e.into()),
            }
        });
        if let Some(e) = failure.take() {
            // Finish what can be finished, then report the cause.
            if let Err(fe) = rec.finish() {
                tracing::warn!("{fe}");
            }
            return Err(e);
        }
        if got > 0 {
            last_message = Instant::now();
        }
        if stop_asked
            .is_some_and(|t| last_message.elapsed() > STOP_QUIET || t.elapsed() > STOP_GRACE)
        {
            break;
        }
        if finished_at.is_some() && last_message.elapsed() > Duration::from_millis(500) {
            break;
        }
        if let Some(idle) = opts.idle_timeout {
            if started && last_message.elapsed().as_secs_f64() > idle {
                tracing::warn!("no message for {idle} s; finishing the recording");
                break;
            }
        }
    }
    let (summary, _) = rec.finish()?;
    Ok(summary)
}
