//! Writing a recording (layout in [`super`]).

use super::{offered_qos_yaml, source_date_epoch_ns, stamp_ns, Recorded, Topic};
use crate::cosim::messages::{GrainStates, GrainStatics};
use crate::cosim::wire::WireMessage;
use crate::scenario::Scenario;
use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

/// Errors of the recorder.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file cannot be created (missing directory, not writable, ...).
    #[error("cannot create recording {path}: {source}")]
    Create {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// Writing failed part-way (disk full, I/O error); what was written up to the last complete
    /// chunk stays readable.
    #[error("cannot write recording {path}: {message}")]
    Write {
        /// The recording file.
        path: String,
        /// Cause.
        message: String,
    },
    /// A decimation specification that cannot be used.
    #[error("bad decimation `{0}`: expected TOPIC=N with TOPIC one of grain_states, fluid_samples, fluid_field and N >= 1")]
    Decimation(String),
}

/// Keep every N-th message of the stepped topics (1: all). Repeats do not count; for
/// `grain_states` and `fluid_samples`, which come every step, that is every N-th step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Decimation {
    /// `grain_states`.
    pub grain_states: u64,
    /// `fluid_samples`.
    pub fluid_samples: u64,
    /// `fluid_field` (on top of the fluid node's own `--field-every`).
    pub fluid_field: u64,
}

impl Default for Decimation {
    fn default() -> Self {
        Self {
            grain_states: 1,
            fluid_samples: 1,
            fluid_field: 1,
        }
    }
}

impl Decimation {
    /// Parses `grain_states=2,fluid_field=5` (unnamed topics keep every step).
    pub fn parse(spec: &str) -> Result<Self, RecordError> {
        let mut d = Decimation::default();
        for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let bad = || RecordError::Decimation(part.to_string());
            let (topic, n) = part.split_once('=').ok_or_else(bad)?;
            let n: u64 = n.trim().parse().ok().filter(|&n| n >= 1).ok_or_else(bad)?;
            match topic.trim() {
                "grain_states" => d.grain_states = n,
                "fluid_samples" => d.fluid_samples = n,
                "fluid_field" => d.fluid_field = n,
                _ => return Err(bad()),
            }
        }
        Ok(d)
    }

    /// N for a kind (1 for the unstepped ones).
    pub fn every(&self, kind: Topic) -> u64 {
        match kind {
            Topic::GrainStates => self.grain_states,
            Topic::FluidSamples => self.fluid_samples,
            Topic::FluidField => self.fluid_field,
            _ => 1,
        }
    }
}

/// What a finished recording holds.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RecordingSummary {
    /// File.
    pub path: String,
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
    /// Messages received per topic (before decimation and de-duplication).
    pub received: BTreeMap<String, u64>,
    /// Repeated steps dropped (the DEM re-sends a step until it is answered, and its final message
    /// until it is acknowledged).
    pub duplicates: u64,
    /// Steps of `grain_states` or `fluid_samples` never received (0 unless the recorder fell
    /// behind or started late).
    pub missed_steps: u64,
    /// Payload bytes written (CDR, before compression).
    pub payload_bytes: u64,
    /// Size of the file (bytes), once finished.
    pub file_bytes: u64,
    /// Last step recorded.
    pub last_step: Option<u64>,
}

struct Held {
    data: Vec<u8>,
    step: u64,
    log_time: u64,
    publish_time: u64,
}

#[derive(Default)]
struct TopicState {
    channel: u16,
    sequence: u32,
    last_seen: Option<u64>,
    /// Distinct steps seen so far (the decimation counts these).
    index: u64,
    held: Option<Held>,
    written: u64,
    received: u64,
}

/// Writes the messages of one run into an MCAP file.
pub struct McapRecorder<W: Write + Seek> {
    writer: Option<mcap::Writer<W>>,
    label: String,
    namespace: String,
    decimation: Decimation,
    topics: BTreeMap<Topic, TopicState>,
    summary: RecordingSummary,
    first_log: Option<u64>,
    last_log: u64,
    scenario_name: String,
    /// The grain ids, diameters and densities last seen, and whether a message written holds them.
    statics: Option<GrainStatics>,
    statics_written: bool,
    /// The run's steps travel in parts (the offered QoS of the parted topics).
    parted: bool,
}

impl McapRecorder<std::fs::File> {
    /// Creates `path` (an existing file is replaced) and writes the header, schemas, channels,
    /// scenario attachment and `dumpsim` metadata.
    pub fn create(
        path: &Path,
        scenario: &Scenario,
        namespace: &str,
        decimation: Decimation,
    ) -> Result<Self, RecordError> {
        Self::create_selected(path, scenario, namespace, decimation, &Topic::ALL, true)
    }

    /// Same, recording only the topics of `kinds`; `parted`: the run's steps travel in parts
    /// (loopback discovery), which the channels' offered QoS states.
    pub fn create_selected(
        path: &Path,
        scenario: &Scenario,
        namespace: &str,
        decimation: Decimation,
        kinds: &[Topic],
        parted: bool,
    ) -> Result<Self, RecordError> {
        let f = std::fs::File::create(path).map_err(|e| RecordError::Create {
            path: path.to_path_buf(),
            source: e,
        })?;
        Self::new_selected(
            f,
            &path.display().to_string(),
            scenario,
            namespace,
            decimation,
            kinds,
            parted,
        )
    }
}

impl<W: Write + Seek> McapRecorder<W> {
    /// Starts a recording on `w`; `label` names it in errors.
    pub fn new(
        w: W,
        label: &str,
        scenario: &Scenario,
        namespace: &str,
        decimation: Decimation,
    ) -> Result<Self, RecordError> {
        Self::new_selected(w, label, scenario, namespace, decimation, &Topic::ALL, true)
    }

    /// Same, recording only the topics of `kinds` (the others get no channel and are ignored);
    /// `parted` as for [`McapRecorder::create_selected`].
    pub fn new_selected(
        w: W,
        label: &str,
        scenario: &Scenario,
        namespace: &str,
        decimation: Decimation,
        kinds: &[Topic],
        parted: bool,
    ) -> Result<Self, RecordError> {
        let err = |e: mcap::McapError| write_error(label, e);
        let opts = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("dumpsim/", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .disable_seeking(true)
            .chunk_size(Some(1024 * 1024));
        let mut writer = mcap::Writer::with_options(w, opts).map_err(err)?;
        let mut topics = BTreeMap::new();
        for kind in Topic::ALL.into_iter().filter(|k| kinds.contains(k)) {
            let schema = writer
                .add_schema(kind.type_name(), "ros2msg", kind.schema_text().as_bytes())
                .map_err(err)?;
            let mut meta = BTreeMap::new();
            meta.insert(
                "offered_qos_profiles".to_string(),
                offered_qos_yaml(kind, parted),
            );
            let channel = writer
                .add_channel(schema, &kind.topic(namespace), "cdr", &meta)
                .map_err(err)?;
            topics.insert(
                kind,
                TopicState {
                    channel,
                    ..Default::default()
                },
            );
        }
        let toml = scenario.to_toml();
        let t = stamp_ns(source_date_epoch_ns(), None);
        writer
            .attach(&mcap::Attachment {
                log_time: t,
                create_time: t,
                name: "scenario.toml".into(),
                media_type: "application/toml".into(),
                data: std::borrow::Cow::Borrowed(toml.as_bytes()),
            })
            .map_err(err)?;
        let mut meta = BTreeMap::new();
        meta.insert("scenario".into(), scenario.name.clone());
        meta.insert(
            "scenario_digest".into(),
            format!("{:016x}", scenario.digest()),
        );
        meta.insert(
            "contract_version".into(),
            crate::cosim::messages::CONTRACT_VERSION.to_string(),
        );
        meta.insert("namespace".into(), namespace.to_string());
        meta.insert(
            "decimation".into(),
            format!(
                "grain_states={},fluid_samples={},fluid_field={}",
                decimation.grain_states, decimation.fluid_samples, decimation.fluid_field
            ),
        );
        meta.insert("dumpsim_version".into(), env!("CARGO_PKG_VERSION").into());
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "dumpsim".into(),
                metadata: meta,
            })
            .map_err(err)?;
        Ok(Self {
            writer: Some(writer),
            label: label.to_string(),
            namespace: namespace.to_string(),
            decimation,
            topics,
            summary: RecordingSummary {
                path: label.to_string(),
                ..Default::default()
            },
            first_log: None,
            last_log: 0,
            scenario_name: scenario.name.clone(),
            statics: None,
            statics_written: false,
            parted,
        })
    }

    /// Records a message received at `log_time` (ns) and sent at `publish_time` (ns). Returns
    /// whether it was written now (decimated, duplicate and held-back messages are not).
    pub fn record(
        &mut self,
        m: &Recorded,
        log_time: u64,
        publish_time: u64,
    ) -> Result<bool, RecordError> {
        let m = &*m.in_this_contract();
        let kind = m.topic();
        if kind == Topic::Finish {
            // The final state first, then the end.
            self.flush_held()?;
        }
        let every = self.decimation.every(kind);
        let Some(st) = self.topics.get_mut(&kind) else {
            return Ok(false); // a topic not selected
        };
        st.received += 1;
        // A message of a step already recorded is a resend (the DEM repeats a step until it is
        // answered, and its final message until it is acknowledged): dropped, counted.
        if let Some(step) = m.step() {
            if st.last_seen.is_some_and(|l| step <= l) {
                self.summary.duplicates += 1;
                return Ok(false);
            }
            if matches!(kind, Topic::GrainStates | Topic::FluidSamples) {
                let expected = st.last_seen.map_or(0, |l| l + 1);
                self.summary.missed_steps += step - expected;
            }
            st.last_seen = Some(step);
        }
        let data = match m {
            Recorded::GrainStates(g) => self.grain_cdr(g),
            other => other.to_cdr(),
        };
        let st = self.topics.get_mut(&kind).expect("checked above");
        if kind.is_stepped() {
            let step = m.step().unwrap_or(0);
            let index = st.index;
            st.index += 1;
            self.summary.last_step = Some(self.summary.last_step.map_or(step, |l| l.max(step)));
            if !index.is_multiple_of(every) {
                st.held = Some(Held {
                    data,
                    step,
                    log_time,
                    publish_time,
                });
                return Ok(false);
            }
            st.held = None;
        }
        self.write(kind, &data, log_time, publish_time)?;
        Ok(true)
    }

    /// Grain states as recorded: the first written (and any whose grains changed) with the ids,
    /// diameters and densities — completed from those seen before when it came without them, as
    /// when decimation or a late start skipped step 0 — the others without (contract version 2).
    fn grain_cdr(&mut self, g: &GrainStates) -> Vec<u8> {
        let new = g.carries_statics()
            && !g.is_empty()
            && !self.statics.as_ref().is_some_and(|k| k.same_as(g));
        if new {
            self.statics = g.statics();
            self.statics_written = false;
        }
        if self.statics_written {
            return g.without_statics().to_cdr();
        }
        let mut whole = g.clone();
        if whole.complete(&mut self.statics).is_ok() && whole.carries_statics() {
            self.statics_written = true;
        }
        whole.to_cdr()
    }

    fn write(
        &mut self,
        kind: Topic,
        data: &[u8],
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), RecordError> {
        let st = self
            .topics
            .get_mut(&kind)
            .expect("every kind has a channel");
        let header = mcap::records::MessageHeader {
            channel_id: st.channel,
            sequence: st.sequence,
            log_time,
            publish_time,
        };
        st.sequence = st.sequence.wrapping_add(1);
        st.written += 1;
        self.summary.payload_bytes += data.len() as u64;
        self.first_log = Some(self.first_log.map_or(log_time, |f| f.min(log_time)));
        self.last_log = self.last_log.max(log_time);
        let label = &self.label;
        match self.writer.as_mut() {
            Some(w) => w
                .write_to_known_channel(&header, data)
                .map_err(|e| write_error(label, e)),
            None => Err(RecordError::Write {
                path: label.clone(),
                message: "the recording is already finished".into(),
            }),
        }
    }

    /// Writes the messages held back by decimation (the last step seen of each topic).
    fn flush_held(&mut self) -> Result<(), RecordError> {
        for kind in Topic::ALL {
            if let Some(h) = self.topics.get_mut(&kind).and_then(|s| s.held.take()) {
                tracing::debug!(topic = ?kind, step = h.step, "writing the last step held back");
                self.write(kind, &h.data, h.log_time, h.publish_time)?;
            }
        }
        Ok(())
    }

    /// Notes in the file (metadata record `dumpsim_resumed`) where this run resumed from.
    pub fn note_resumed(&mut self, from: &ResumedFrom) -> Result<(), RecordError> {
        // The recording starts at the checkpoint's step: the steps before it are not missing.
        for kind in [Topic::GrainStates, Topic::FluidSamples] {
            if let Some(st) = self.topics.get_mut(&kind) {
                st.last_seen = from.step.checked_sub(1);
            }
        }
        let meta = from.metadata();
        let label = &self.label;
        match self.writer.as_mut() {
            Some(w) => w
                .write_metadata(&mcap::records::Metadata {
                    name: "dumpsim_resumed".into(),
                    metadata: meta,
                })
                .map_err(|e| write_error(label, e)),
            None => Ok(()),
        }
    }

    /// Writes the chunk in progress (so that it survives a kill) without finishing the file.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        let label = &self.label;
        if let Some(w) = self.writer.as_mut() {
            w.flush().map_err(|e| write_error(label, e))?;
        }
        Ok(())
    }

    /// The summary so far.
    pub fn summary(&self) -> &RecordingSummary {
        &self.summary
    }

    /// Writes what was held back, the `rosbag2` metadata record and the summary; returns the
    /// summary and the underlying writer.
    pub fn finish(mut self) -> Result<(RecordingSummary, W), RecordError> {
        self.flush_held()?;
        for (&kind, st) in &self.topics {
            let topic = kind.topic(&self.namespace);
            self.summary.messages.insert(topic.clone(), st.written);
            self.summary.received.insert(topic, st.received);
        }
        let yaml = self.bag_yaml();
        let mut meta = BTreeMap::new();
        meta.insert("serialized_metadata".to_string(), yaml);
        meta.insert("ros_distro".to_string(), String::new());
        let label = self.label.clone();
        let err = |e: mcap::McapError| write_error(&label, e);
        let mut w = self.writer.take().expect("not yet finished");
        w.write_metadata(&mcap::records::Metadata {
            name: "rosbag2".into(),
            metadata: meta,
        })
        .map_err(err)?;
        w.finish().map_err(err)?;
        let mut inner = w.into_inner();
        inner
            .flush()
            .map_err(|e| write_error(&label, mcap::McapError::Io(e)))?;
        self.summary.file_bytes = inner
            .stream_position()
            .map_err(|e| write_error(&label, mcap::McapError::Io(e)))?;
        Ok((self.summary.clone(), inner))
    }

    /// The bag information YAML of rosbag2 (metadata version 9).
    fn bag_yaml(&self) -> String {
        let start = self.first_log.unwrap_or(0);
        let duration = self.last_log.saturating_sub(start);
        let total: u64 = self.topics.values().map(|s| s.written).sum();
        let file = Path::new(&self.label)
            .file_name()
            .map_or("recording.mcap".into(), |f| f.to_string_lossy().to_string());
        let mut y = String::new();
        y.push_str("version: 9\nstorage_identifier: mcap\n");
        y.push_str(&format!("duration:\n  nanoseconds: {duration}\n"));
        y.push_str(&format!(
            "starting_time:\n  nanoseconds_since_epoch: {start}\n"
        ));
        y.push_str(&format!(
            "message_count: {total}\ntopics_with_message_count:\n"
        ));
        for (&kind, st) in &self.topics {
            y.push_str(&format!(
                "  - topic_metadata:\n      name: {}\n      type: {}\n      serialization_format: cdr\n      offered_qos_profiles:\n",
                kind.topic(&self.namespace),
                kind.type_name()
            ));
            for line in offered_qos_yaml(kind, self.parted).lines() {
                y.push_str("        ");
                y.push_str(line);
                y.push('\n');
            }
            y.push_str("      type_description_hash: \"\"\n");
            y.push_str(&format!("    message_count: {}\n", st.written));
        }
        y.push_str("compression_format: \"\"\ncompression_mode: \"\"\n");
        y.push_str(&format!("relative_file_paths:\n  - {file}\n"));
        y.push_str(&format!(
            "files:\n  - path: {file}\n    starting_time:\n      nanoseconds_since_epoch: {start}\n    duration:\n      nanoseconds: {duration}\n    message_count: {total}\n"
        ));
        y.push_str(&format!(
            "custom_data:\n  dumpsim_scenario: \"{}\"\nros_distro: \"\"\n",
            self.scenario_name
                .replace('\\', "\\\\")
                .replace('"', "\\\"")
        ));
        y
    }
}

fn write_error(label: &str, e: mcap::McapError) -> RecordError {
    let message = match e {
        mcap::McapError::Io(io) => io.to_string(),
        other => other.to_string(),
    };
    RecordError::Write {
        path: label.to_string(),
        message,
    }
}

/// Where a resumed run went on from: the checkpoint of coupling step `step` (simulated time `time`,
/// s) of the recording `recording`; in a recording, the metadata record `dumpsim_resumed`.
#[derive(Debug, Clone, PartialEq)]
pub struct ResumedFrom {
    /// The recording resumed from, as the user named it.
    pub recording: String,
    /// The checkpoint's coupling step.
    pub step: u64,
    /// Its simulated time (s).
    pub time: f64,
}

impl ResumedFrom {
    /// The metadata record's entries.
    pub fn metadata(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            ("recording".to_string(), self.recording.clone()),
            ("step".to_string(), self.step.to_string()),
            ("time".to_string(), format!("{}", self.time)),
        ])
    }

    /// From the metadata record's entries; `None` if one is missing or does not read.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Option<Self> {
        Some(Self {
            recording: m.get("recording")?.clone(),
            step: m.get("step")?.parse().ok()?,
            time: m.get("time")?.parse().ok()?,
        })
    }
}
