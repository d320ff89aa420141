//! Contract: `dumpsim run` records by default; the recorder node records a multi-process run
//! message for message as the in-process run records itself (serial exchange: same bits), with no
//! step missing; SIGTERM finishes the file, SIGKILL leaves it readable up to its last complete
//! chunk, and `dumpsim recover` makes it a complete file that mcap's and rosbags' readers open; a
//! destination that cannot be written is an error at start.
//!
//! DDS tests run inside their own `unshare --net` namespace with their own ROS_DOMAIN_ID.

use crate::common;

use crate::common::{fresh_dir, in_netns as in_namespace};

use dumpsim::record::{ReadItem, Recorded, RecordingReader, Topic};
use std::path::{Path, PathBuf};
use std::process::Command;

fn dir(name: &str) -> PathBuf {
    fresh_dir(&format!("rec-{name}"))
}

const SMALL: &str = "name = \"rec-small\"\n[grains]\ncount = 80\n[run]\nend_time = 0.3\n[fluid]\ncell_size = 0.01\n";

struct Read {
    messages: Vec<Recorded>,
    complete: bool,
    truncated: Option<String>,
}

fn read(p: &Path) -> Read {
    let mut r = RecordingReader::open(p).unwrap();
    let mut messages = vec![];
    while let Some(i) = r.next_item().unwrap() {
        if let ReadItem::Message { message, .. } = i {
            messages.push(message);
        }
    }
    Read {
        messages,
        complete: r.complete,
        truncated: r.truncated,
    }
}

fn of_kind(m: &[Recorded], k: Topic) -> Vec<Recorded> {
    m.iter().filter(|x| x.topic() == k).cloned().collect()
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_run_records_by_default_into_recordings() {
    let d = dir("default");
    std::fs::write(d.join("s.toml"), SMALL).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_dumpsim"))
        .current_dir(&d)
        .args([
            "run",
            "--in-process",
            "--quiet",
            "--no-snapshots",
            "--scenario",
            "s.toml",
            "--out",
            "out",
        ])
        .output()
        .unwrap();
    let so = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let files: Vec<PathBuf> = std::fs::read_dir(d.join("recordings"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let name = files[0].file_name().unwrap().to_string_lossy().to_string();
    assert!(
        name.starts_with("rec-small-") && name.ends_with(".mcap"),
        "{name}"
    );
    assert!(so.contains("recording written to"), "{so}");
    let r = read(&files[0]);
    assert!(r.complete);
    let intervals = summary(&d.join("out"))["outcome"]["intervals"]
        .as_u64()
        .unwrap();
    let states = of_kind(&r.messages, Topic::GrainStates);
    // Steps 0 ..= intervals, each once, in order; the samples answer each; the run ends with Finish.
    let steps: Vec<u64> = states.iter().map(|m| m.step().unwrap()).collect();
    assert_eq!(steps, (0..=intervals).collect::<Vec<_>>());
    assert_eq!(
        of_kind(&r.messages, Topic::FluidSamples).len(),
        states.len()
    );
    assert!(matches!(r.messages.last(), Some(Recorded::Finish(_))));
    // The field every 20 steps.
    let fields = of_kind(&r.messages, Topic::FluidField);
    assert_eq!(fields.len() as u64, intervals / 20 + 1);
}

/// Records scenario `text` in process and as node processes with the recorder node (domain
/// `domain`), checks that the two recordings hold the same grain states, samples, fields and
/// final message, and returns the node run's recording.
fn recorder_node_records_what_the_in_process_run_records(
    name: &str,
    text: &str,
    domain: u32,
) -> std::path::PathBuf {
    let d = dir(name);
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let inproc = d.join("inproc.mcap");
    let out = Command::new(exe)
        .args([
            "run",
            "--in-process",
            "--quiet",
            "--no-snapshots",
            "--scenario",
        ])
        .arg(&f)
        .arg("--out")
        .arg(d.join("o1"))
        .arg("--record")
        .arg(&inproc)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dds = d.join("dds.mcap");
    let out = in_namespace(&format!(
        "export ROS_DOMAIN_ID={domain}; {exe} run --quiet --no-snapshots --scenario {} --out {} --record {}",
        f.display(),
        d.join("o2").display(),
        dds.display()
    ));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let a = read(&inproc);
    let b = read(&dds);
    assert!(a.complete && b.complete);
    for k in [
        Topic::GrainStates,
        Topic::FluidSamples,
        Topic::FluidField,
        Topic::Finish,
    ] {
        let (x, y) = (of_kind(&a.messages, k), of_kind(&b.messages, k));
        assert!(!x.is_empty(), "{k:?}");
        assert_eq!(x.len(), y.len(), "{k:?}");
        assert!(x == y, "{k:?} messages differ between the two recordings");
    }
    // Only the DDS run has the handshake and the clock.
    let hellos = of_kind(&b.messages, Topic::Hello);
    for role in ["dem", "fluid", "fluid-done"] {
        assert!(
            hellos
                .iter()
                .any(|m| matches!(m, Recorded::Hello(h) if h.role == role)),
            "no {role} hello"
        );
    }
    assert!(!of_kind(&b.messages, Topic::Clock).is_empty());
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o2").join("recorder.json")).unwrap())
            .unwrap();
    assert_eq!(rec["missed_steps"], 0);
    assert!(String::from_utf8_lossy(&out.stdout).contains("recording written to"));
    dds
}

#[test]
fn the_recorder_node_records_the_multi_process_run_as_the_in_process_run() {
    recorder_node_records_what_the_in_process_run_records("dds", SMALL, 46);
}

#[test]
fn the_recorder_node_puts_steps_sent_in_parts_back_together() {
    let text = &common::two_part_load("rec-parts", Some(0.03));
    let dds = recorder_node_records_what_the_in_process_run_records("parts", text, 89);
    // The run was in the parted mode: its recorder offered the parted topics' QoS (keep-last 512,
    // manual-by-topic liveliness). In that mode a step of more than PART_GRAINS grains goes in
    // parts, and the load has more (asserted at compile time in `common::two_part_load`), so the
    // comparison above was made on steps put back together from parts.
    let bytes = std::fs::read(&dds).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let ch = summary
        .channels
        .values()
        .find(|c| c.topic.ends_with("/grain_states"))
        .unwrap();
    let qos = &ch.metadata["offered_qos_profiles"];
    assert!(
        qos.contains("depth: 512") && qos.contains("liveliness: manual_by_topic"),
        "{qos}"
    );
}

#[test]
fn sigterm_finishes_the_file_and_sigkill_leaves_it_readable_and_recoverable() {
    let d = dir("signals");
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        "name = \"rec-signals\"\n[run]\nend_time = 3.0\n[fluid]\ncell_size = 0.01\n",
    )
    .unwrap();
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let (a, b) = (d.join("term.mcap"), d.join("kill.mcap"));
    let script = format!(
        "export ROS_DOMAIN_ID=47; cd {d}; \
         {exe} node recorder --scenario {f} --namespace /sig --output {a} > rec_a.log 2>&1 & ra=$!; \
         {exe} node recorder --scenario {f} --namespace /sig --output {b} > rec_b.log 2>&1 & rb=$!; \
         {exe} node fluid --scenario {f} --namespace /sig > fluid.log 2>&1 & fp=$!; \
         {exe} node dem --scenario {f} --namespace /sig --wait-for-recorder > dem.log 2>&1 & dp=$!; \
         i=0; while [ $(stat -c %s {b} 2>/dev/null || echo 0) -lt 400000 ] && [ $i -lt 1200 ]; do sleep 0.1; i=$((i+1)); done; \
         kill -KILL $rb; kill -TERM $ra; wait $ra; echo recorder_a_exit=$?; wait $dp; wait $fp; true",
        d = d.display(),
        f = f.display(),
        a = a.display(),
        b = b.display(),
    );
    let out = in_namespace(&script);
    let so = String::from_utf8_lossy(&out.stdout);
    let log = |n: &str| std::fs::read_to_string(d.join(n)).unwrap_or_default();
    assert!(
        so.contains("recorder_a_exit=0"),
        "{so}\nrecorder: {}\ndem: {}",
        log("rec_a.log"),
        log("dem.log")
    );
    let ra = read(&a);
    assert!(ra.complete && ra.truncated.is_none());
    assert!(!of_kind(&ra.messages, Topic::GrainStates).is_empty());
    let rb = read(&b);
    assert!(!rb.complete);
    assert!(rb.truncated.is_some());
    let steps: Vec<u64> = of_kind(&rb.messages, Topic::GrainStates)
        .iter()
        .map(|m| m.step().unwrap())
        .collect();
    assert!(!steps.is_empty(), "nothing readable after SIGKILL");
    assert_eq!(steps, (0..steps.len() as u64).collect::<Vec<_>>());
    // Replay says the summary is missing and goes on.
    let out = Command::new(exe)
        .args(["replay", "--quiet"])
        .arg(&b)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("without its summary"), "{err}");
    assert!(err.contains("dumpsim recover"), "{err}");
    assert!(b.with_extension("rrd").exists());
    // `recover` makes it a complete file with every surviving message, which the summary-based
    // readers open: Python's mcap make_reader and rosbags.
    let fixed = d.join("recovered.mcap");
    let out = Command::new(exe)
        .arg("recover")
        .arg(&b)
        .arg("-o")
        .arg(&fixed)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rf = read(&fixed);
    assert!(rf.complete && rf.truncated.is_none());
    assert_eq!(
        rf.messages, rb.messages,
        "every surviving message, in order"
    );
    common::require_python(
        &["mcap", "mcap_ros2", "rosbags"],
        "mcap==1.6.0 mcap-ros2-support==0.6.0 rosbags==0.11.9",
    );
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/python/check_recording.py"
    );
    let out = Command::new("python3")
        .arg(script)
        .arg(&fixed)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for reader in ["mcap", "rosbags"] {
        let n: u64 = v[reader]["topics"]
            .as_object()
            .unwrap()
            .values()
            .map(|t| t["count"].as_u64().unwrap())
            .sum();
        assert_eq!(n, rb.messages.len() as u64, "{reader}");
    }
}

#[test]
fn an_unwritable_destination_is_an_error_at_start() {
    let d = dir("unwritable");
    std::fs::write(d.join("s.toml"), SMALL).unwrap();
    for (dest, expect) in [
        ("/dev/full", "No space left on device"),
        (
            "/etc/hostname/x.mcap",
            "cannot create the recordings folder /etc/hostname",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_dumpsim"))
            .current_dir(&d)
            .args([
                "run",
                "--in-process",
                "--quiet",
                "--scenario",
                "s.toml",
                "--out",
                "out",
                "--record",
                dest,
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{dest}: {err}");
        assert!(
            err.contains(expect) && err.contains(dest.split('/').nth(2).unwrap()),
            "{dest}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        // Refused before the simulation starts: no summary.
        assert!(!d.join("out").join("summary.json").exists());
    }
}

#[test]
fn a_recorder_that_cannot_write_stops_the_node_run_with_its_reason() {
    let d = dir("nodes-full");
    std::fs::write(d.join("s.toml"), SMALL).unwrap();
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let out = in_namespace(&format!(
        "export ROS_DOMAIN_ID=70; {exe} run --quiet --no-snapshots --scenario {} --out {} --record /dev/full",
        d.join("s.toml").display(),
        d.join("out").display()
    ));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the recorder node failed") && err.contains("No space left on device"),
        "{err}"
    );
    // The nodes were stopped before they ran the dump.
    assert!(!d.join("out").join("summary.json").exists());
    assert!(!d.join("out").join("dem.json").exists());
}
