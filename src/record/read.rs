//! Reading a recording as a stream: the file is read in blocks through MCAP's sans-I/O linear
//! reader, so memory stays bounded by one chunk whatever the file size. A file that ends early
//! (its writer was killed, or it was cut) yields every message up to the cut and then reports the
//! truncation as a warning ([`RecordingReader::truncated`]), not as an error.

use super::{Recorded, StepAssembler, Topic};
use crate::cosim::wire::WireError;
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::{BTreeMap, HashMap};
use std::io::Read;

/// Errors reading a recording.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file cannot be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The recording file.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// Not an MCAP file.
    #[error("{path} is not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap {
        /// The recording file.
        path: String,
    },
    /// An MCAP file of another profile.
    #[error("{path} has MCAP profile `{profile}`, not `ros2`: it is not a ROS 2 recording")]
    Profile {
        /// The recording file.
        path: String,
        /// Its profile.
        profile: String,
    },
    /// A record that cannot be parsed.
    #[error("{path}: corrupt record at byte {offset}: {message}")]
    Corrupt {
        /// The recording file.
        path: String,
        /// Offset (approximate: bytes read so far).
        offset: u64,
        /// Cause.
        message: String,
    },
    /// A channel whose type dumpsim does not know.
    #[error(
        "{path}: topic {topic} has schema `{schema}`, which dumpsim does not know (known: {known})"
    )]
    UnknownSchema {
        /// The recording file.
        path: String,
        /// The topic the message or channel is on.
        topic: String,
        /// Its schema name.
        schema: String,
        /// The known ones.
        known: String,
    },
    /// A channel or schema in an encoding other than ROS 2's.
    #[error("{path}: topic {topic} uses {what} encoding `{got}`, expected `{expected}`")]
    Encoding {
        /// The recording file.
        path: String,
        /// The topic the message or channel is on.
        topic: String,
        /// "message" or "schema".
        what: &'static str,
        /// The encoding the file declares.
        got: String,
        /// The encoding ROS 2 uses (`cdr` for messages, `ros2msg` for schemas).
        expected: &'static str,
    },
    /// A message that does not decode.
    #[error("{path}: message {sequence} on {topic} does not decode: {source}")]
    Message {
        /// The recording file.
        path: String,
        /// The topic the message or channel is on.
        topic: String,
        /// Its sequence number.
        sequence: u32,
        /// Cause.
        source: WireError,
    },
    /// Grain states that cannot be made whole (contract version 2 sends ids, diameters and
    /// densities once; a recording must hold them before the grain states that lack them).
    #[error("{path}: message {sequence} on {topic}: {source}")]
    Grains {
        /// The recording file.
        path: String,
        /// The topic the message is on.
        topic: String,
        /// Its sequence number.
        sequence: u32,
        /// Cause.
        source: crate::cosim::messages::MessageError,
    },
    /// A message on a channel that was never declared.
    #[error("{path}: message on unknown channel {channel}")]
    UnknownChannel {
        /// The recording file.
        path: String,
        /// Channel id.
        channel: u16,
    },
}

/// One item of a recording, in file order. (Messages are by far the most frequent items, so the
/// large variant is not boxed: boxing would only add an allocation per message.)
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum ReadItem {
    /// A message.
    Message {
        /// The topic the message or channel is on.
        topic: String,
        /// Receive time (ns).
        log_time: u64,
        /// Send time (ns).
        publish_time: u64,
        /// Payload size (bytes).
        bytes: usize,
        /// The decoded message.
        message: Recorded,
    },
    /// An attachment (e.g. `scenario.toml`).
    Attachment {
        /// Attachment or metadata record name.
        name: String,
        /// The attachment's content.
        data: Vec<u8>,
    },
    /// A metadata record (e.g. `dumpsim`, `rosbag2`).
    Metadata {
        /// Attachment or metadata record name.
        name: String,
        /// Key-value pairs.
        entries: BTreeMap<String, String>,
    },
}

/// A channel as declared in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    /// Topic name, with its namespace.
    pub topic: String,
    /// Message kind.
    pub kind: Topic,
    /// Channel metadata.
    pub metadata: BTreeMap<String, String>,
}

struct SchemaInfo {
    name: String,
    encoding: String,
}

/// Streams the items of a recording from any reader.
pub struct RecordingReader<R: Read> {
    src: R,
    label: String,
    lr: LinearReader,
    schemas: HashMap<u16, SchemaInfo>,
    channels: HashMap<u16, ChannelInfo>,
    /// Bytes read from the source so far.
    pub bytes_read: u64,
    /// Messages yielded so far.
    pub messages: u64,
    /// Set when the file ended early (no summary, or cut inside a record); the reason.
    pub truncated: Option<String>,
    /// The header's profile, once read.
    pub profile: Option<String>,
    /// The footer was reached: the file was finished properly.
    pub complete: bool,
    done: bool,
    seen_header: bool,
    /// Per grain-states channel, the ids, diameters and densities of its first message.
    statics: HashMap<u16, Option<crate::cosim::messages::GrainStatics>>,
    /// Per channel, the parts of the steps not yet complete (contract version 3) and their bytes.
    parts: HashMap<u16, (StepAssembler, usize)>,
}

impl RecordingReader<std::io::BufReader<std::fs::File>> {
    /// Opens a file.
    pub fn open(path: &std::path::Path) -> Result<Self, ReadError> {
        let f = std::fs::File::open(path).map_err(|e| ReadError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        Ok(Self::new(
            std::io::BufReader::with_capacity(1 << 16, f),
            &path.display().to_string(),
        ))
    }
}

impl<R: Read> RecordingReader<R> {
    /// Reads from `src`; `label` names it in messages.
    /// The name the reader gives the recording in its errors (the file, as the user named it).
    pub fn label(&self) -> &str {
        &self.label
    }

    pub fn new(src: R, label: &str) -> Self {
        let opts = LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(1 << 30);
        Self {
            src,
            label: label.to_string(),
            lr: LinearReader::new_with_options(opts),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            bytes_read: 0,
            messages: 0,
            truncated: None,
            profile: None,
            complete: false,
            done: false,
            seen_header: false,
            statics: HashMap::new(),
            parts: HashMap::new(),
        }
    }

    /// The channels declared so far.
    pub fn channels(&self) -> impl Iterator<Item = &ChannelInfo> {
        self.channels.values()
    }

    /// The next item; `Ok(None)` at the end (check [`Self::truncated`]).
    pub fn next_item(&mut self) -> Result<Option<ReadItem>, ReadError> {
        loop {
            if self.done {
                return Ok(None);
            }
            let event = match self.lr.next_event() {
                None => {
                    self.done = true;
                    self.complete = true;
                    return Ok(None);
                }
                Some(Err(mcap::McapError::UnexpectedEof)) => {
                    self.done = true;
                    if !self.seen_header {
                        return Err(ReadError::NotMcap {
                            path: self.label.clone(),
                        });
                    }
                    self.truncated = Some(format!(
                        "{} ends after {} bytes without its summary (the recorder did not finish it: killed, or the file was cut); read {} messages up to the last complete record; `dumpsim recover {}` writes a complete copy that every MCAP reader opens",
                        self.label, self.bytes_read, self.messages, self.label
                    ));
                    return Ok(None);
                }
                Some(Err(mcap::McapError::BadMagic)) => {
                    self.done = true;
                    return Err(ReadError::NotMcap {
                        path: self.label.clone(),
                    });
                }
                Some(Err(e)) => {
                    self.done = true;
                    return Err(ReadError::Corrupt {
                        path: self.label.clone(),
                        offset: self.bytes_read,
                        message: e.to_string(),
                    });
                }
                Some(Ok(ev)) => ev,
            };
            match event {
                LinearReadEvent::ReadRequest(n) => {
                    let want = n.clamp(1 << 12, 1 << 20);
                    let buf = self.lr.insert(want);
                    let got = loop {
                        match self.src.read(buf) {
                            Ok(k) => break k,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                            Err(e) => {
                                return Err(ReadError::Io {
                                    path: self.label.clone(),
                                    source: e,
                                })
                            }
                        }
                    };
                    self.bytes_read += got as u64;
                    self.lr.notify_read(got);
                }
                LinearReadEvent::Record { data, opcode } => {
                    let rec = mcap::parse_record(opcode, data).map_err(|e| ReadError::Corrupt {
                        path: self.label.clone(),
                        offset: self.bytes_read,
                        message: e.to_string(),
                    })?;
                    let rec = rec.into_owned();
                    if let Some(item) = self.on_record(rec)? {
                        return Ok(Some(item));
                    }
                }
            }
        }
    }

    fn on_record(&mut self, rec: Record<'static>) -> Result<Option<ReadItem>, ReadError> {
        let path = || self.label.clone();
        match rec {
            Record::Header(h) => {
                self.seen_header = true;
                if h.profile != "ros2" {
                    return Err(ReadError::Profile {
                        path: path(),
                        profile: h.profile,
                    });
                }
                self.profile = Some(h.profile);
            }
            Record::Schema { header, .. } => {
                self.schemas.insert(
                    header.id,
                    SchemaInfo {
                        name: header.name,
                        encoding: header.encoding,
                    },
                );
            }
            Record::Channel(c) => {
                if c.message_encoding != "cdr" {
                    return Err(ReadError::Encoding {
                        path: path(),
                        topic: c.topic,
                        what: "message",
                        got: c.message_encoding,
                        expected: "cdr",
                    });
                }
                let schema = self.schemas.get(&c.schema_id);
                let name = schema.map_or(String::new(), |s| s.name.clone());
                if let Some(s) = schema.filter(|s| s.encoding != "ros2msg") {
                    return Err(ReadError::Encoding {
                        path: path(),
                        topic: c.topic,
                        what: "schema",
                        got: s.encoding.clone(),
                        expected: "ros2msg",
                    });
                }
                let Some(kind) = Topic::from_type_name(&name) else {
                    return Err(ReadError::UnknownSchema {
                        path: path(),
                        topic: c.topic,
                        schema: if name.is_empty() {
                            "(none)".into()
                        } else {
                            name
                        },
                        known: Topic::ALL.map(|k| k.type_name()).join(", "),
                    });
                };
                self.channels.insert(
                    c.id,
                    ChannelInfo {
                        topic: c.topic,
                        kind,
                        metadata: c.metadata,
                    },
                );
            }
            Record::Message { header, data } => {
                let Some(ch) = self.channels.get(&header.channel_id) else {
                    return Err(ReadError::UnknownChannel {
                        path: path(),
                        channel: header.channel_id,
                    });
                };
                let message =
                    Recorded::from_cdr(ch.kind, &data).map_err(|e| ReadError::Message {
                        path: path(),
                        topic: ch.topic.clone(),
                        sequence: header.sequence,
                        source: e,
                    })?;
                let grains = |source| ReadError::Grains {
                    path: path(),
                    topic: ch.topic.clone(),
                    sequence: header.sequence,
                    source,
                };
                // Contract version 3: a step may come in parts; a message is handed out once
                // its step is whole (and holds the bytes of all its parts).
                let (parts, held) = self.parts.entry(header.channel_id).or_default();
                *held += data.len();
                let whole = parts.push(message).map_err(grains)?;
                let Some(mut message) = whole else {
                    return Ok(None);
                };
                let bytes = std::mem::take(held);
                if let Recorded::GrainStates(g) = &mut message {
                    // Contract version 2: the statics come once; every message read is whole.
                    g.complete(self.statics.entry(header.channel_id).or_default())
                        .map_err(grains)?;
                }
                self.messages += 1;
                return Ok(Some(ReadItem::Message {
                    topic: ch.topic.clone(),
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    bytes,
                    message,
                }));
            }
            Record::Attachment { header, data, .. } => {
                return Ok(Some(ReadItem::Attachment {
                    name: header.name,
                    data: data.into_owned(),
                }))
            }
            Record::Metadata(m) => {
                return Ok(Some(ReadItem::Metadata {
                    name: m.name,
                    entries: m.metadata,
                }))
            }
            _ => {}
        }
        Ok(None)
    }
}

impl<R: Read> Iterator for RecordingReader<R> {
    type Item = Result<ReadItem, ReadError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_item().transpose()
    }
}

/// What a recording offers to resume its run from ([`resumable`]).
#[derive(Debug, Clone)]
pub struct Resumable {
    /// The scenario it ran (its `scenario.toml` attachment), if the file has it.
    pub scenario: Option<String>,
    /// Its checkpoints (whole or not).
    pub checkpoints: crate::cosim::checkpoint::CheckpointSet,
    /// Set when the file was cut short (it is read up to its last complete record).
    pub truncated: Option<String>,
    /// Where the recorded run resumed from (metadata record `dumpsim_resumed`), if it did.
    pub resumed_from: Option<super::ResumedFrom>,
}

/// Reads a recording for what resuming needs: the scenario and the checkpoints. A file whose
/// writer was killed is read up to its last complete chunk (no need to `recover` it first), so a
/// checkpoint cut while it was written stays incomplete and is not used.
pub fn resumable(path: &std::path::Path) -> Result<Resumable, ReadError> {
    let mut r = RecordingReader::open(path)?;
    let mut out = Resumable {
        scenario: None,
        checkpoints: Default::default(),
        truncated: None,
        resumed_from: None,
    };
    while let Some(item) = r.next_item()? {
        match item {
            ReadItem::Message {
                message: Recorded::Checkpoint(p),
                ..
            } => out.checkpoints.add(p),
            ReadItem::Attachment { name, data } if name == "scenario.toml" => {
                out.scenario = Some(String::from_utf8_lossy(&data).into_owned());
            }
            ReadItem::Metadata { name, entries } if name == "dumpsim_resumed" => {
                out.resumed_from = super::ResumedFrom::from_metadata(&entries);
            }
            _ => {}
        }
    }
    out.truncated = r.truncated.clone();
    Ok(out)
}
