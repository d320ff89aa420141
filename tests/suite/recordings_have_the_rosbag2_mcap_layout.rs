//! Contract: a recording is an MCAP file laid out as rosbag2 writes one — profile `ros2`, one
//! `ros2msg` schema per type holding the `.msg` text (dependencies after 80 `=` and `MSG: pkg/Type`),
//! `cdr` channels with `offered_qos_profiles`, CDR payloads with the encapsulation header, zstd
//! chunks, the scenario attached, a `rosbag2` metadata record — and every message type comes back
//! from it unchanged. Decimation keeps every N-th message and the last one; repeated steps are dropped
//! and missing ones counted. The layout is read back with the `mcap` crate's own summary reader,
//! not with our reader.

use crate::common;

use dumpsim::cosim::messages::{
    Finish, FinishReason, FluidField, FluidSampleSet, GrainStates, Hello, RosClock, RosTime,
};
use dumpsim::cosim::wire::WireMessage;
use dumpsim::record::{Decimation, McapRecorder, ReadItem, Recorded, RecordingReader, Topic};
use dumpsim::scenario::Scenario;
use std::io::Cursor;

fn grains(step: u64, n: usize) -> GrainStates {
    let f = |k: usize| {
        (0..n)
            .map(|i| (i * 7 + k) as f64 * 0.001 + step as f64)
            .collect()
    };
    GrainStates {
        version: dumpsim::cosim::messages::CONTRACT_VERSION,
        step,
        time: step as f64 * 0.005,
        first: 0,
        total: n as u32,
        ids: (0..n as u32).collect(),
        x: f(1),
        z: f(2),
        vx: f(3),
        vz: f(4),
        omega: f(5),
        diameter: vec![0.003; n],
        density: vec![2650.0; n],
        fluid_fx: f(6),
        fluid_fz: f(7),
        contact_fz: f(8),
        ..Default::default()
    }
}

fn samples(step: u64, n: usize) -> FluidSampleSet {
    FluidSampleSet {
        version: dumpsim::cosim::messages::CONTRACT_VERSION,
        step,
        time: step as f64 * 0.005,
        first: 0,
        total: n as u32,
        u: vec![0.01 * step as f64; n],
        w: vec![-0.02; n],
        density: vec![1000.5; n],
        ..Default::default()
    }
}

fn field(step: u64) -> FluidField {
    let (nx, nz) = (4usize, 3usize);
    FluidField {
        version: dumpsim::cosim::messages::CONTRACT_VERSION,
        step,
        time: step as f64 * 0.005,
        nx: nx as u32,
        nz: nz as u32,
        dx: 0.005,
        dz: 0.005,
        u: (0..(nx + 1) * nz).map(|i| i as f64).collect(),
        w: (0..nx * (nz + 1)).map(|i| -(i as f64)).collect(),
        pressure: vec![1.5; nx * nz],
        density: vec![1001.0; nx * nz],
        ..Default::default()
    }
}

fn every_type() -> Vec<Recorded> {
    vec![
        Recorded::Hello(Hello {
            version: 1,
            role: "dem".into(),
            scenario: "paper-10cm".into(),
            scenario_digest: 0x0123_4567_89ab_cdef,
            grains: 5,
            interval: 0.005,
        }),
        Recorded::GrainStates(grains(0, 5)),
        Recorded::FluidSamples(samples(0, 5)),
        Recorded::FluidField(field(0)),
        Recorded::Clock(RosClock {
            clock: RosTime {
                sec: 1,
                nanosec: 250_000_000,
            },
        }),
        Recorded::Finish(Finish {
            version: 1,
            step: 0,
            time: 0.0,
            reason: FinishReason::EndTime,
        }),
        Recorded::Checkpoint(
            dumpsim::cosim::checkpoint::Checkpoint::new(
                dumpsim::cosim::checkpoint::Side::Fluid,
                20,
                &Scenario::default(),
                vec![1, 2, 3, 250],
            )
            .parts(60_000)
            .remove(0),
        ),
    ]
}

fn write(msgs: &[Recorded], d: Decimation) -> (Vec<u8>, dumpsim::record::RecordingSummary) {
    let s = Scenario::default();
    let mut rec =
        McapRecorder::new(Cursor::new(Vec::new()), "test.mcap", &s, "/dumpsim", d).unwrap();
    for (k, m) in msgs.iter().enumerate() {
        rec.record(m, 1_000 + k as u64, 900 + k as u64).unwrap();
    }
    let (summary, cur) = rec.finish().unwrap();
    (cur.into_inner(), summary)
}

fn read_all(bytes: &[u8]) -> (Vec<ReadItem>, RecordingReader<Cursor<&[u8]>>) {
    let mut r = RecordingReader::new(Cursor::new(bytes), "test.mcap");
    let mut items = vec![];
    while let Some(i) = r.next_item().unwrap() {
        items.push(i);
    }
    (items, r)
}

#[test]
fn every_message_type_comes_back_unchanged() {
    let msgs = every_type();
    let (bytes, summary) = write(&msgs, Decimation::default());
    let (items, r) = read_all(&bytes);
    assert!(r.complete && r.truncated.is_none());
    let back: Vec<Recorded> = items
        .iter()
        .filter_map(|i| match i {
            ReadItem::Message { message, .. } => Some(message.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(back, msgs);
    // Times as given, topics as named.
    let times: Vec<(u64, u64, String)> = items
        .iter()
        .filter_map(|i| match i {
            ReadItem::Message {
                log_time,
                publish_time,
                topic,
                ..
            } => Some((*log_time, *publish_time, topic.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(times[1], (1001, 901, "/dumpsim/grain_states".to_string()));
    assert_eq!(times[4].2, "/clock");
    assert_eq!(summary.messages.values().sum::<u64>(), msgs.len() as u64);
    // The scenario travels with the file.
    let scen = items.iter().find_map(|i| match i {
        ReadItem::Attachment { name, data } if name == "scenario.toml" => Some(data.clone()),
        _ => None,
    });
    let s = Scenario::from_toml(std::str::from_utf8(&scen.unwrap()).unwrap(), "att").unwrap();
    assert_eq!(s.to_toml(), Scenario::default().to_toml());
}

#[test]
fn the_file_has_the_ros2_profile_schemas_channels_and_metadata() {
    let (bytes, _) = write(&every_type(), Decimation::default());
    // Read with the mcap crate's summary and message stream (not our reader).
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("summary present");
    assert_eq!(summary.channels.len(), 7);
    for ch in summary.channels.values() {
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        let kind = Topic::from_type_name(&schema.name).expect("known type");
        assert_eq!(ch.message_encoding, "cdr");
        assert_eq!(schema.encoding, "ros2msg");
        assert!(schema.name.contains("/msg/"), "{}", schema.name);
        let text = std::str::from_utf8(&schema.data).unwrap();
        assert_eq!(text, kind.schema_text());
        let qos = &ch.metadata["offered_qos_profiles"];
        assert!(qos.contains("history: keep_last") && qos.contains("durability: volatile"));
        match kind {
            Topic::Clock => {
                assert_eq!(ch.topic, "/clock");
                assert!(qos.contains("reliability: best_effort"));
                // Dependency appended the rosbag2 way.
                let sep = format!("\n{}\nMSG: builtin_interfaces/Time\n", "=".repeat(80));
                assert!(text.contains(&sep), "{text}");
                assert!(text.starts_with("#") && text.contains("builtin_interfaces/Time clock"));
            }
            _ => {
                assert!(ch.topic.starts_with("/dumpsim/"), "{}", ch.topic);
                assert!(qos.contains("reliability: reliable"));
                // The parted topics (contract version 3): a deeper history and the 30 ms lease
                // that gives the writers their 10 ms heartbeat.
                // Checkpoints go in parts too (60 kB of payload each), with the same QoS.
                if matches!(
                    kind,
                    Topic::GrainStates | Topic::FluidSamples | Topic::Checkpoint
                ) {
                    assert!(qos.contains("depth: 512"), "{qos}");
                    assert!(
                        qos.contains("liveliness: manual_by_topic")
                            && qos.contains(
                                "liveliness_lease_duration:\n    sec: 0\n    nsec: 30000000\n"
                            ),
                        "{qos}"
                    );
                } else {
                    assert!(
                        qos.contains("depth: 32") && qos.contains("liveliness: automatic"),
                        "{qos}"
                    );
                }
                let file = format!(
                    "{}/msgs/msg/{}.msg",
                    env!("CARGO_MANIFEST_DIR"),
                    schema.name.rsplit('/').next().unwrap()
                );
                assert_eq!(text, std::fs::read_to_string(file).unwrap());
            }
        }
    }
    // Header profile, written right after the magic.
    assert_eq!(&bytes[..8], mcap::MAGIC);
    // The first record: opcode, u64 length, body.
    let len = u64::from_le_bytes(bytes[9..17].try_into().unwrap()) as usize;
    match mcap::parse_record(bytes[8], &bytes[17..17 + len]).unwrap() {
        mcap::records::Record::Header(h) => assert_eq!(h.profile, "ros2"),
        other => panic!("first record is not the header: {other:?}"),
    }
    // zstd chunks.
    assert!(!summary.chunk_indexes.is_empty());
    assert!(summary
        .chunk_indexes
        .iter()
        .all(|c| c.compression == "zstd"));
    // Every payload begins with the CDR little-endian encapsulation header.
    let mut n = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(&m.data[..4], &[0, 1, 0, 0]);
        n += 1;
    }
    assert_eq!(n, 7);
    // The rosbag2 metadata record with the bag information (version 9) and the dumpsim record.
    let (items, _) = read_all(&bytes);
    let meta: std::collections::BTreeMap<String, _> = items
        .iter()
        .filter_map(|i| match i {
            ReadItem::Metadata { name, entries } => Some((name.clone(), entries.clone())),
            _ => None,
        })
        .collect();
    let bag = &meta["rosbag2"]["serialized_metadata"];
    for needle in [
        "version: 9",
        "storage_identifier: mcap",
        "message_count: 7",
        "name: /dumpsim/grain_states",
        "type: dumpsim_msgs/msg/GrainStates",
        "serialization_format: cdr",
    ] {
        assert!(bag.contains(needle), "missing `{needle}` in\n{bag}");
    }
    assert_eq!(meta["dumpsim"]["scenario"], "paper-10cm");
    assert_eq!(
        meta["dumpsim"]["contract_version"],
        dumpsim::cosim::messages::CONTRACT_VERSION.to_string()
    );
}

#[test]
fn decimation_keeps_every_nth_message_and_the_last() {
    let mut msgs = vec![];
    for k in 0..=10 {
        msgs.push(Recorded::GrainStates(grains(k, 3)));
        msgs.push(Recorded::FluidSamples(samples(k, 3)));
        // The field comes every 2 steps (as with the fluid node's --field-every 2).
        if k % 2 == 0 {
            msgs.push(Recorded::FluidField(field(k)));
        }
    }
    msgs.push(Recorded::Finish(Finish {
        version: 1,
        step: 10,
        time: 0.05,
        reason: FinishReason::Rest,
    }));
    let d = Decimation::parse("grain_states=3, fluid_samples=4, fluid_field=2").unwrap();
    let (bytes, summary) = write(&msgs, d);
    let (items, _) = read_all(&bytes);
    let steps = |kind: Topic| -> Vec<u64> {
        items
            .iter()
            .filter_map(|i| match i {
                ReadItem::Message { message, .. } if message.topic() == kind => message.step(),
                _ => None,
            })
            .collect()
    };
    assert_eq!(steps(Topic::GrainStates), vec![0, 3, 6, 9, 10]);
    assert_eq!(steps(Topic::FluidSamples), vec![0, 4, 8, 10]);
    // Every 2nd field message (fields at steps 0, 2, …, 10), whatever its step number.
    assert_eq!(steps(Topic::FluidField), vec![0, 4, 8, 10]);
    // The final state comes before the final message.
    let last_kind = items.iter().rev().find_map(|i| match i {
        ReadItem::Message { message, .. } => Some(message.topic()),
        _ => None,
    });
    assert_eq!(last_kind, Some(Topic::Finish));
    assert_eq!(summary.received["/dumpsim/grain_states"], 11);
    assert_eq!(summary.messages["/dumpsim/grain_states"], 5);
    for bad in [
        "grain_states",
        "grain_states=0",
        "pressure=2",
        "fluid_field=x",
    ] {
        let e = Decimation::parse(bad).unwrap_err().to_string();
        assert!(e.contains("TOPIC=N"), "{bad}: {e}");
    }
}

#[test]
fn repeated_steps_and_final_messages_are_dropped_and_missing_steps_counted() {
    let msgs = vec![
        Recorded::GrainStates(grains(0, 2)),
        Recorded::GrainStates(grains(0, 2)), // a re-send
        Recorded::GrainStates(grains(1, 2)),
        Recorded::GrainStates(grains(4, 2)), // 2 and 3 never arrived
    ];
    let fin = Finish {
        version: 1,
        step: 4,
        time: 0.02,
        reason: FinishReason::Rest,
    };
    // The DEM repeats its final message until the fluid acknowledges it (every 100 ms): a slow
    // acknowledgement must not leave two ends in the recording.
    let msgs = [
        msgs,
        vec![
            Recorded::Finish(fin),
            Recorded::Finish(fin),
            Recorded::Finish(fin),
        ],
    ]
    .concat();
    let (bytes, summary) = write(&msgs, Decimation::default());
    assert_eq!(summary.duplicates, 3);
    assert_eq!(summary.missed_steps, 2);
    let (items, _) = read_all(&bytes);
    let kinds: Vec<Topic> = items
        .iter()
        .filter_map(|i| match i {
            ReadItem::Message { message, .. } => Some(message.topic()),
            _ => None,
        })
        .collect();
    assert_eq!(
        kinds,
        [
            Topic::GrainStates,
            Topic::GrainStates,
            Topic::GrainStates,
            Topic::Finish
        ]
    );
}

/// A writer that accepts `room` bytes and then fails like a full disk.
struct FullDisk {
    inner: Cursor<Vec<u8>>,
    room: usize,
}

impl std::io::Write for FullDisk {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        if self.inner.get_ref().len() + b.len() > self.room {
            return Err(std::io::Error::from_raw_os_error(28));
        }
        self.inner.write(b)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl std::io::Seek for FullDisk {
    fn seek(&mut self, p: std::io::SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(p)
    }
}

#[test]
fn a_full_disk_is_an_error_naming_the_file() {
    let s = Scenario::default();
    let w = FullDisk {
        inner: Cursor::new(Vec::new()),
        room: 200_000,
    };
    let mut rec = McapRecorder::new(w, "/data/run.mcap", &s, "/dumpsim", Decimation::default())
        .expect("the header fits");
    let mut err = None;
    for k in 0..400 {
        if let Err(e) = rec.record(&Recorded::GrainStates(grains(k, 300)), k, k) {
            err = Some(e);
            break;
        }
    }
    let e = err.expect("a 200 kB disk fills up").to_string();
    assert!(
        e.contains("/data/run.mcap") && e.contains("No space left on device"),
        "{e}"
    );
}

#[test]
fn a_topic_selection_records_only_those_topics() {
    let kinds = Topic::parse_list(&["grain_states".into(), "/finish".into()]).unwrap();
    let s = Scenario::default();
    let mut rec = McapRecorder::new_selected(
        Cursor::new(Vec::new()),
        "sel.mcap",
        &s,
        "/dumpsim",
        Decimation::default(),
        &kinds,
        true,
    )
    .unwrap();
    for m in every_type() {
        rec.record(&m, 1, 1).unwrap();
    }
    let bytes = rec.finish().unwrap().1.into_inner();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut topics: Vec<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
    topics.sort();
    assert_eq!(topics, ["/dumpsim/finish", "/dumpsim/grain_states"]);
    let (items, _) = read_all(&bytes);
    let kinds: Vec<Topic> = items
        .iter()
        .filter_map(|i| match i {
            ReadItem::Message { message, .. } => Some(message.topic()),
            _ => None,
        })
        .collect();
    assert_eq!(kinds, [Topic::GrainStates, Topic::Finish]);
    let e = Topic::parse_list(&["pressure".into()]).unwrap_err();
    assert!(
        e.contains("unknown topic `pressure`") && e.contains("fluid_field"),
        "{e}"
    );
}

#[test]
fn a_scenario_recorded_twice_with_source_date_epoch_gives_the_same_bytes() {
    // The reproducible-builds convention: with SOURCE_DATE_EPOCH every time stamp is that instant
    // plus the message's simulated time, so nothing of the wall clock reaches the file.
    let toml = "name = \"stamped\"\n[grains]\ncount = 30\n[run]\nend_time = 0.05\n[fluid]\ncell_size = 0.02\n";
    let base = std::env::temp_dir().join(format!("dumpsim-sde-{}", std::process::id()));
    let epoch = 1_765_800_000_u64;
    let a = std::fs::read(common::record_in_process_stamped(
        &base.join("a"),
        toml,
        Some(epoch),
    ))
    .unwrap();
    let b = std::fs::read(common::record_in_process_stamped(
        &base.join("b"),
        toml,
        Some(epoch),
    ))
    .unwrap();
    assert!(a == b, "two recordings of one scenario differ");
    let mut r = RecordingReader::new(std::io::Cursor::new(&a), "stamped");
    let mut times = vec![];
    while let Some(item) = r.next_item().unwrap() {
        if let ReadItem::Message {
            log_time, message, ..
        } = item
        {
            let t = message.sim_time().expect("stepped message");
            times.push((log_time, t));
        }
    }
    assert!(!times.is_empty());
    for (log, t) in times {
        assert_eq!(log, epoch * 1_000_000_000 + (t * 1e9).round() as u64);
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// The grain-states payloads as stored, decoded from the file's bytes with the mcap crate.
fn stored_grain_states(bytes: &[u8]) -> Vec<GrainStates> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic.ends_with("/grain_states"))
        .map(|m| GrainStates::from_cdr(&m.data).unwrap())
        .collect()
}

#[test]
fn grain_ids_diameters_and_densities_are_stored_once_and_read_back_in_every_message() {
    // As the DEM node sends them (contract version 2): whole at step 0, without statics later.
    let sent: Vec<GrainStates> = (0..=6)
        .map(|k| grains(k, 4).wire_parts(usize::MAX).remove(0))
        .collect();
    assert!(sent[0].carries_statics() && sent[1..].iter().all(|g| g.ids.is_empty()));
    let msgs: Vec<Recorded> = sent.iter().cloned().map(Recorded::GrainStates).collect();
    let d = Decimation::parse("grain_states=2").unwrap();
    let (bytes, _) = write(&msgs, d);
    let stored = stored_grain_states(&bytes);
    assert_eq!(
        stored.iter().map(|g| g.step).collect::<Vec<_>>(),
        vec![0, 2, 4, 6]
    );
    assert_eq!(stored[0].ids, vec![0, 1, 2, 3]);
    assert_eq!(stored[0].diameter, vec![0.003; 4]);
    assert!(stored[1..]
        .iter()
        .all(|g| g.ids.is_empty() && g.diameter.is_empty() && g.density.is_empty()));
    // Our reader hands every message back whole: equal to the grain states the DEM computed.
    let (items, _) = read_all(&bytes);
    let back: Vec<GrainStates> = items
        .into_iter()
        .filter_map(|i| match i {
            ReadItem::Message {
                message: Recorded::GrainStates(g),
                ..
            } => Some(g),
            _ => None,
        })
        .collect();
    let whole: Vec<GrainStates> = [0, 2, 4, 6].iter().map(|&k| grains(k, 4)).collect();
    assert_eq!(back, whole);

    // A recorder given whole messages (the in-process run) stores the statics once as well.
    let whole_msgs: Vec<Recorded> = (0..=3)
        .map(|k| Recorded::GrainStates(grains(k, 4)))
        .collect();
    let (bytes, _) = write(&whole_msgs, Decimation::default());
    let stored = stored_grain_states(&bytes);
    assert_eq!(
        stored.iter().map(|g| g.ids.len()).collect::<Vec<_>>(),
        vec![4, 0, 0, 0]
    );

    // A stream that never carried them (a recorder that missed step 0): the reader says so.
    let late: Vec<Recorded> = (3..=4)
        .map(|k| Recorded::GrainStates(grains(k, 4).without_statics()))
        .collect();
    let (bytes, _) = write(&late, Decimation::default());
    let mut r = RecordingReader::new(Cursor::new(&bytes[..]), "late.mcap");
    let e = loop {
        match r.next_item() {
            Ok(Some(_)) => continue,
            Ok(None) => panic!("a recording without grain ids read as whole"),
            Err(e) => break e.to_string(),
        }
    };
    assert!(
        e.contains("late.mcap") && e.contains("step 3") && e.contains("none came before"),
        "{e}"
    );
}

#[test]
fn a_recording_of_steps_in_parts_reads_back_as_whole_steps() {
    // As a generic rosbag2 recorder stores the topics (contract version 3): every part a message,
    // parts out of order and repeated; our recorder stores whole steps instead.
    use dumpsim::cosim::messages::{Parted, PART_GRAINS};
    use dumpsim::cosim::wire::WireMessage;
    let n = 2 * PART_GRAINS + 10;
    let mut w = mcap::Writer::with_options(
        Cursor::new(Vec::new()),
        mcap::WriteOptions::new().profile("ros2"),
    )
    .unwrap();
    let channel = |w: &mut mcap::Writer<Cursor<Vec<u8>>>, kind: Topic| {
        let sid = w
            .add_schema(kind.type_name(), "ros2msg", kind.schema_text().as_bytes())
            .unwrap();
        w.add_channel(sid, &kind.topic("/dumpsim"), "cdr", &Default::default())
            .unwrap()
    };
    let (gs, fs) = (
        channel(&mut w, Topic::GrainStates),
        channel(&mut w, Topic::FluidSamples),
    );
    let mut seq = 0;
    let mut put = |w: &mut mcap::Writer<Cursor<Vec<u8>>>, ch: u16, data: Vec<u8>| {
        seq += 1;
        let h = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: seq,
            log_time: seq as u64,
            publish_time: seq as u64,
        };
        w.write_to_known_channel(&h, &data).unwrap();
    };
    for k in 0..3 {
        let mut parts = grains(k, n).wire_parts(PART_GRAINS);
        assert_eq!(parts.len(), 3);
        parts.swap(0, 2);
        parts.push(parts[1].clone()); // a re-send
        for p in parts {
            put(&mut w, gs, p.to_cdr());
        }
        for p in samples(k, n).parts(PART_GRAINS).into_iter().rev() {
            put(&mut w, fs, p.to_cdr());
        }
    }
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let (items, _) = read_all(&bytes);
    let mut got = vec![];
    for i in items {
        if let ReadItem::Message { message, bytes, .. } = i {
            got.push((message, bytes));
        }
    }
    assert_eq!(got.len(), 6, "one message a step and topic");
    for k in 0..3u64 {
        let (g, b) = &got[2 * k as usize];
        assert_eq!(g, &Recorded::GrainStates(grains(k, n)), "step {k}");
        // The bytes of all four parts read (the re-send included).
        assert!(*b > 64 * n, "{b}");
        assert_eq!(
            got[2 * k as usize + 1].0,
            Recorded::FluidSamples(samples(k, n))
        );
    }
}

#[test]
fn a_recording_of_a_run_with_whole_steps_states_their_qos() {
    // A run over a wider discovery range sends each step whole (keep-last 32, automatic
    // liveliness); its recording says so, in the channels and in the bag information (both
    // outside the compressed chunks, so the lease's name would show in the bytes).
    let s = Scenario::default();
    let record = |parted: bool| {
        let mut rec = McapRecorder::new_selected(
            Cursor::new(Vec::new()),
            "wide.mcap",
            &s,
            "/dumpsim",
            Decimation::default(),
            &Topic::ALL,
            parted,
        )
        .unwrap();
        rec.record(&Recorded::GrainStates(grains(0, 3)), 1, 1)
            .unwrap();
        rec.finish().unwrap().1.into_inner()
    };
    let (whole, parted) = (record(false), record(true));
    let summary = mcap::Summary::read(&whole).unwrap().unwrap();
    let ch = summary
        .channels
        .values()
        .find(|c| c.topic == "/dumpsim/grain_states")
        .unwrap();
    let qos = &ch.metadata["offered_qos_profiles"];
    assert!(
        qos.contains("depth: 32") && qos.contains("liveliness: automatic"),
        "{qos}"
    );
    let mentions = |b: &[u8]| {
        String::from_utf8_lossy(b)
            .matches("manual_by_topic")
            .count()
    };
    assert_eq!(mentions(&whole), 0);
    // Channel records (summary) and bag information, grain states and fluid samples each.
    assert!(mentions(&parted) >= 4, "{}", mentions(&parted));
}

#[test]
fn three_dimensional_messages_come_back_unchanged() {
    // Contract version 4: the 3D arrays of the grain states, samples and field survive the file.
    let n = 4;
    let f = |k: usize| {
        (0..n)
            .map(|i| (i * 3 + k) as f64 * 1e-3)
            .collect::<Vec<f64>>()
    };
    let states = GrainStates {
        omega: vec![],
        y: f(11),
        vy: f(12),
        spin_x: f(13),
        spin_y: f(14),
        spin_z: f(15),
        fluid_fy: f(16),
        ..grains(0, n)
    };
    let smp = FluidSampleSet {
        v: f(17),
        ..samples(0, n)
    };
    let (nx, ny, nz) = (3usize, 2usize, 2usize);
    let fld = FluidField {
        version: dumpsim::cosim::messages::CONTRACT_VERSION,
        step: 0,
        time: 0.0,
        nx: nx as u32,
        nz: nz as u32,
        dx: 0.005,
        dz: 0.005,
        u: (0..(nx + 1) * ny * nz).map(|i| i as f64).collect(),
        w: (0..nx * ny * (nz + 1)).map(|i| -(i as f64)).collect(),
        pressure: vec![1.5; nx * ny * nz],
        density: vec![1001.0; nx * ny * nz],
        ny: ny as u32,
        dy: 0.005,
        periodic_y: 1,
        v: (0..nx * ny * nz).map(|i| 0.5 * i as f64).collect(),
    };
    let msgs = vec![
        Recorded::GrainStates(states),
        Recorded::FluidSamples(smp),
        Recorded::FluidField(fld),
    ];
    let (bytes, _) = write(&msgs, Decimation::default());
    let (items, r) = read_all(&bytes);
    assert!(r.complete && r.truncated.is_none());
    let back: Vec<Recorded> = items
        .into_iter()
        .filter_map(|i| match i {
            ReadItem::Message { message, .. } => Some(message),
            _ => None,
        })
        .collect();
    assert_eq!(back, msgs);
}
