//! `recover`: a complete recording from one that was cut (recorder killed, disk full), as
//! `mcap recover` does: every message of the chunks that survived whole is written again, in file
//! order, into a new file with its summary, statistics, chunk indexes, the scenario attachment and
//! the `dumpsim` and `rosbag2` metadata records, so that summary-based readers (which seek to the
//! footer) open it. What could not be kept is reported.

use super::read::{ReadError, ReadItem, RecordingReader};
use super::write::{Decimation, McapRecorder, RecordError};
use super::Topic;
use crate::scenario::Scenario;
use std::collections::BTreeMap;
use std::path::Path;

/// Errors of a recovery.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    /// Reading the damaged file.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// Writing the new file.
    #[error(transparent)]
    Write(#[from] RecordError),
    /// Nothing to recover from.
    #[error("cannot recover {path}: {reason}")]
    Unrecoverable {
        /// The damaged file.
        path: String,
        /// Why.
        reason: String,
    },
}

/// What a recovery kept and lost.
#[derive(Debug, Clone, PartialEq)]
pub struct RecoverReport {
    /// Messages written, per topic.
    pub messages: BTreeMap<String, u64>,
    /// Why the input was incomplete (`None`: it was complete; it is copied all the same).
    pub cut: Option<String>,
    /// Attachments of the input other than the scenario, which are not carried over.
    pub dropped_attachments: Vec<String>,
}

/// The namespace of a topic of `kind` (`/dumpsim/grain_states` → `/dumpsim`).
fn namespace_of(topic: &str, kind: Topic) -> Option<String> {
    let suffix = format!("/{}", kind.short_name());
    topic.strip_suffix(&suffix).map(str::to_string)
}

/// Writes a complete copy of `input` to `output` from what can be read of it.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport, RecoverError> {
    let label = input.display().to_string();
    // Pass 1: the scenario and the namespace.
    let mut scenario: Option<Scenario> = None;
    let mut namespace: Option<String> = None;
    let mut dropped = vec![];
    // A resumed run's note of where it came from, carried over.
    let mut resumed: Option<super::ResumedFrom> = None;
    let mut r = RecordingReader::open(input)?;
    while let Some(item) = r.next_item()? {
        match item {
            ReadItem::Attachment { name, data } if name == "scenario.toml" => {
                let text = String::from_utf8_lossy(&data);
                scenario = Some(
                    Scenario::from_toml(&text, &format!("{label} (scenario.toml)")).map_err(
                        |e| RecoverError::Unrecoverable {
                            path: label.clone(),
                            reason: format!("its scenario attachment does not read: {e}"),
                        },
                    )?,
                );
            }
            ReadItem::Attachment { name, .. } => dropped.push(name),
            ReadItem::Metadata { name, entries } if name == "dumpsim_resumed" => {
                resumed = super::ResumedFrom::from_metadata(&entries);
            }
            ReadItem::Message { topic, message, .. } if namespace.is_none() => {
                namespace = namespace_of(&topic, message.topic());
            }
            _ => {}
        }
    }
    let scenario = scenario.ok_or_else(|| RecoverError::Unrecoverable {
        path: label.clone(),
        reason: "no scenario attachment survived (the file was cut before its first records)"
            .into(),
    })?;
    let namespace = namespace.unwrap_or_else(|| "/dumpsim".to_string());
    // Pass 2: every message, in file order.
    let mut rec = McapRecorder::create(output, &scenario, &namespace, Decimation::default())?;
    if let Some(from) = &resumed {
        rec.note_resumed(from)?;
    }
    let mut r = RecordingReader::open(input)?;
    while let Some(item) = r.next_item()? {
        if let ReadItem::Message {
            log_time,
            publish_time,
            message,
            ..
        } = item
        {
            rec.record(&message, log_time, publish_time)?;
        }
    }
    let cut = r.truncated.clone();
    let (summary, _) = rec.finish()?;
    if summary.messages.values().all(|&n| n == 0) {
        let _ = std::fs::remove_file(output);
        return Err(RecoverError::Unrecoverable {
            path: label,
            reason: "no message survived whole".into(),
        });
    }
    Ok(RecoverReport {
        messages: summary.messages,
        cut,
        dropped_attachments: dropped,
    })
}
