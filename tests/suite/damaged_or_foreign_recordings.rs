//! Contract: a recording cut short (a killed recorder, a copy that stopped) yields every message up
//! to the cut and a warning that the summary is missing; a file that is not ours — garbage bytes,
//! another profile, an unknown message type, a non-CDR channel, a non-`ros2msg` schema — is a
//! clear error naming what is wrong; `dumpsim replay` says the same and never panics.

use dumpsim::cosim::messages::GrainStates;
use dumpsim::record::{Decimation, McapRecorder, ReadError, ReadItem, Recorded, RecordingReader};
use dumpsim::scenario::Scenario;
use std::collections::BTreeMap;
use std::io::Cursor;
use std::process::Command;

fn grains(step: u64, n: usize) -> GrainStates {
    // Values that do not compress away, so a few hundred steps fill several chunks.
    let f = |k: u64| {
        (0..n)
            .map(|i| ((i as u64 * 2_654_435_761 + step * 97 + k) % 100_003) as f64 * 1e-5)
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
        ..GrainStates::default()
    }
}

fn recording(steps: u64) -> Vec<u8> {
    recording_of(steps, 300, |_, _| {})
}

/// A recording of `steps` grain states of `n` grains, each changed by `change(step, states)`.
fn recording_of(steps: u64, n: usize, change: impl Fn(u64, &mut GrainStates)) -> Vec<u8> {
    let s = Scenario::default();
    let mut rec = McapRecorder::new(
        Cursor::new(Vec::new()),
        "t.mcap",
        &s,
        "/dumpsim",
        Decimation::default(),
    )
    .unwrap();
    for k in 0..steps {
        let mut g = grains(k, n);
        change(k, &mut g);
        rec.record(&Recorded::GrainStates(g), k, k).unwrap();
    }
    rec.finish().unwrap().1.into_inner()
}

/// `dumpsim replay --quiet FILE --save RRD`.
fn replay(file: &std::path::Path, rrd: &std::path::Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dumpsim"))
        .args(["replay", "--quiet"])
        .arg(file)
        .arg("--save")
        .arg(rrd)
        .output()
        .unwrap()
}

fn read(bytes: &[u8]) -> Result<(Vec<u64>, Option<String>), ReadError> {
    let mut r = RecordingReader::new(Cursor::new(bytes), "cut.mcap");
    let mut steps = vec![];
    while let Some(i) = r.next_item()? {
        if let ReadItem::Message { message, .. } = i {
            steps.push(message.step().unwrap());
        }
    }
    Ok((steps, r.truncated))
}

#[test]
fn a_file_cut_inside_a_chunk_yields_what_precedes_the_cut_with_a_warning() {
    let bytes = recording(200);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunks = &summary.chunk_indexes;
    assert!(chunks.len() >= 4, "{} chunks", chunks.len());
    // Cut in the middle of the third chunk.
    let c = &chunks[2];
    let cut = (c.chunk_start_offset + c.chunk_length / 2) as usize;
    let before: u64 = chunks[..2].iter().map(|c| message_count(&bytes, c)).sum();
    let (steps, warning) = read(&bytes[..cut]).unwrap();
    let w = warning.expect("a cut file warns");
    assert!(w.contains("without its summary"), "{w}");
    // Every message of the complete chunks, in order, and nothing invented.
    assert!(steps.len() as u64 >= before, "{} < {before}", steps.len());
    assert_eq!(steps, (0..steps.len() as u64).collect::<Vec<_>>());
    assert!(steps.len() < 200);
    // A file cut exactly at a chunk boundary (what a killed recorder leaves) reads fully up to it.
    let (steps, warning) = read(&bytes[..c.chunk_start_offset as usize]).unwrap();
    assert_eq!(steps.len() as u64, before);
    assert!(warning.is_some());
}

/// Messages in one chunk, from its message index records.
fn message_count(bytes: &[u8], c: &mcap::records::ChunkIndex) -> u64 {
    let mut n = 0;
    let start = (c.chunk_start_offset + c.chunk_length) as usize;
    let end = start + c.message_index_length as usize;
    let mut pos = start;
    while pos < end {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if let Ok(mcap::records::Record::MessageIndex(mi)) =
            mcap::parse_record(op, &bytes[pos + 9..pos + 9 + len])
        {
            n += mi.records.len() as u64;
        }
        pos += 9 + len;
    }
    n
}

fn foreign(profile: &str, schema: (&str, &str), encoding: &str) -> Vec<u8> {
    let mut w = mcap::Writer::with_options(
        Cursor::new(Vec::new()),
        mcap::WriteOptions::new().profile(profile),
    )
    .unwrap();
    let sid = w.add_schema(schema.0, schema.1, b"int32 a\n").unwrap();
    let cid = w
        .add_channel(sid, "/other/topic", encoding, &BTreeMap::new())
        .unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: cid,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        },
        &[0, 1, 0, 0, 7, 0, 0, 0],
    )
    .unwrap();
    w.finish().unwrap();
    w.into_inner().into_inner()
}

fn error_of(bytes: &[u8]) -> String {
    match read(bytes) {
        Ok(r) => panic!("read without error: {r:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn foreign_files_are_refused_with_the_reason() {
    let e = error_of(b"this is not an mcap file at all, just text");
    assert!(e.contains("not an MCAP file"), "{e}");
    let e = error_of(&[]);
    assert!(e.contains("not an MCAP file"), "{e}");
    let e = error_of(&foreign(
        "ros1",
        ("dumpsim_msgs/msg/Hello", "ros2msg"),
        "cdr",
    ));
    assert!(e.contains("profile `ros1`"), "{e}");
    let e = error_of(&foreign(
        "ros2",
        ("geometry_msgs/msg/Point", "ros2msg"),
        "cdr",
    ));
    assert!(
        e.contains("/other/topic") && e.contains("geometry_msgs/msg/Point") && e.contains("known:"),
        "{e}"
    );
    let e = error_of(&foreign(
        "ros2",
        ("dumpsim_msgs/msg/Hello", "ros2msg"),
        "json",
    ));
    assert!(e.contains("message encoding `json`, expected `cdr`"), "{e}");
    let e = error_of(&foreign(
        "ros2",
        ("dumpsim_msgs/msg/Hello", "jsonschema"),
        "cdr",
    ));
    assert!(
        e.contains("schema encoding `jsonschema`, expected `ros2msg`"),
        "{e}"
    );
    // A known type whose payload does not decode.
    let e = error_of(&foreign(
        "ros2",
        ("dumpsim_msgs/msg/Hello", "ros2msg"),
        "cdr",
    ));
    assert!(e.contains("does not decode"), "{e}");
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dumpsim-damaged-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn replay_of_a_cut_file_warns_and_of_garbage_fails_cleanly() {
    let d = tmp("replay");
    let bytes = recording(200);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let c = &summary.chunk_indexes[2];
    let cut = d.join("cut.mcap");
    std::fs::write(
        &cut,
        &bytes[..(c.chunk_start_offset + c.chunk_length / 2) as usize],
    )
    .unwrap();
    let out = replay(&cut, &d.join("cut.rrd"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("without its summary"), "{err}");
    assert!(d.join("cut.rrd").exists());
    let junk = d.join("junk.mcap");
    std::fs::write(&junk, vec![0x42u8; 5000]).unwrap();
    let out = replay(&junk, &d.join("junk.rrd"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("not an MCAP file") && !err.contains("panicked"),
        "{err}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_dumpsim"))
        .args(["replay", "--quiet", "/nonexistent/x.mcap"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot read /nonexistent/x.mcap"), "{err}");
}

/// A recording of `good` well-formed steps followed by one step changed by `spoil`.
fn recording_with_a_spoiled_step(good: u64, spoil: impl Fn(&mut GrainStates)) -> Vec<u8> {
    recording_of(good + 1, 50, |k, g| {
        if k == good {
            spoil(g)
        }
    })
}

#[test]
fn replay_refuses_finite_grain_values_no_run_can_produce_and_names_the_grain() {
    // A damaged file can carry finite but absurd values (x = 1e300 m) that pass the contract's
    // finiteness check; analysing them used to ask for 10^300 deposit bins and abort.
    let d = tmp("absurd");
    type Spoil = fn(&mut GrainStates);
    let cases: [(&str, Spoil, &str); 3] = [
        ("far", |g| g.x[7] = 1e300, "grain 7 at (x, z) = (1e300"),
        ("deep", |g| g.z[3] = -5e3, "grain 3 at (x, z)"),
        (
            "wide",
            |g| g.diameter[11] = 2e9,
            "grain 11 has diameter 2e9 m",
        ),
    ];
    for (name, spoil, expect) in cases {
        let f = d.join(format!("{name}.mcap"));
        std::fs::write(&f, recording_with_a_spoiled_step(4, spoil)).unwrap();
        let out = replay(&f, &d.join(format!("{name}.rrd")));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains(expect) && err.contains("step 4") && !err.contains("panicked"),
            "{name}: {err}"
        );
    }
    // The same recording unspoiled replays.
    let f = d.join("good.mcap");
    std::fs::write(&f, recording_with_a_spoiled_step(4, |_| {})).unwrap();
    let out = replay(&f, &d.join("good.rrd"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
