//! Contract: recordings are readable by tools that are not ours — Python's `mcap` with
//! `mcap-ros2-support` decodes every message from the schema text in the file, and `rosbags`
//! opens the file as a rosbag2 MCAP and deserializes it — and they find the same topics, counts
//! and steps as our reader. (Installed by `.ci/run` from tests/python/requirements.txt.)

use crate::common;
use dumpsim::record::{ReadItem, Recorded, RecordingReader};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

fn ours(p: &Path) -> (BTreeMap<String, u64>, Vec<u64>) {
    let mut r = RecordingReader::open(p).unwrap();
    let mut counts = BTreeMap::new();
    let mut steps = vec![];
    while let Some(i) = r.next_item().unwrap() {
        if let ReadItem::Message { topic, message, .. } = i {
            *counts.entry(topic).or_insert(0) += 1;
            if let Recorded::GrainStates(g) = message {
                steps.push(g.step);
            }
        }
    }
    assert!(r.complete);
    (counts, steps)
}

fn theirs(p: &Path) -> serde_json::Value {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/python/check_recording.py"
    );
    common::require_python(
        &["mcap", "mcap_ros2", "rosbags"],
        "mcap==1.6.0 mcap-ros2-support==0.6.0 rosbags==0.11.9",
    );
    let out = Command::new("python3")
        .arg(script)
        .arg(p)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "the independent readers refused {}:\n{}",
        p.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn check(p: &Path) -> serde_json::Value {
    let (counts, steps) = ours(p);
    let v = theirs(p);
    let m = &v["mcap"];
    assert_eq!(m["profile"], "ros2");
    assert_eq!(m["grain_lengths_ok"], true);
    assert_eq!(
        m["statics_once_ok"], true,
        "ids, diameters and densities only in the first grain states"
    );
    assert_eq!(m["field_shapes_ok"], true);
    let their_steps: Vec<u64> = m["grain_steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();
    assert_eq!(their_steps, steps);
    for reader in ["mcap", "rosbags"] {
        let topics = v[reader]["topics"].as_object().unwrap();
        let theirs: BTreeMap<String, u64> = topics
            .iter()
            .map(|(k, t)| (k.clone(), t["count"].as_u64().unwrap()))
            .collect();
        assert_eq!(theirs, counts, "{reader}");
    }
    assert_eq!(v["rosbags"]["qos_ok"], true);
    assert_eq!(
        v["rosbags"]["last_grain_step"].as_u64(),
        steps.last().copied()
    );
    for s in m["schemas"].as_object().unwrap().values() {
        assert_eq!(s, "ros2msg");
    }
    assert!(m["metadata"]["rosbag2"]
        .as_array()
        .unwrap()
        .contains(&serde_json::json!("serialized_metadata")));
    assert!(m["attachments"]
        .as_array()
        .unwrap()
        .contains(&serde_json::json!("scenario.toml")));
    v
}

#[test]
fn an_in_process_recording_reads_the_same_in_python() {
    let d = std::env::temp_dir().join(format!("dumpsim-indep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let rec = common::record_in_process(
        &d,
        "name = \"indep\"\n[grains]\ncount = 50\n[run]\nend_time = 0.2\n[fluid]\ncell_size = 0.01\n",
    );
    check(&rec);
}

#[test]
fn a_cut_recording_after_recover_opens_in_every_reader_with_every_surviving_message() {
    let d = std::env::temp_dir().join(format!("dumpsim-recover-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let rec = common::record_in_process(
        &d,
        "name = \"cut\"\n[grains]\ncount = 50\n[run]\nend_time = 0.2\n[fluid]\ncell_size = 0.01\n",
    );
    // What a recorder killed mid-run leaves: the file ends inside a chunk, without its summary.
    let bytes = std::fs::read(&rec).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5]).unwrap();
    let mut r = RecordingReader::open(&cut).unwrap();
    let mut survived = 0u64;
    while let Some(i) = r.next_item().unwrap() {
        survived += matches!(i, ReadItem::Message { .. }) as u64;
    }
    let why = r.truncated.clone().expect("the cut is noticed");
    assert!(why.contains("dumpsim recover"), "{why}");
    assert!(survived > 10, "{survived} messages before the cut");
    let fixed = d.join("fixed.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_dumpsim"))
        .arg("recover")
        .arg(&cut)
        .arg("-o")
        .arg(&fixed)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains(&format!("recovered {survived} messages")),
        "{text}"
    );
    // Python's summary-based reader and rosbags read every recovered message, as ours does.
    let v = check(&fixed);
    let their_total: u64 = v["mcap"]["topics"]
        .as_object()
        .unwrap()
        .values()
        .map(|t| t["count"].as_u64().unwrap())
        .sum();
    assert_eq!(their_total, survived);
}

#[test]
fn recover_refuses_garbage_and_its_own_input_as_output_with_a_message() {
    let d = std::env::temp_dir().join(format!("dumpsim-recover-bad-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let junk = d.join("junk.mcap");
    std::fs::write(&junk, b"this is not a recording at all").unwrap();
    let run = |args: &[&std::ffi::OsStr]| {
        let o = Command::new(env!("CARGO_BIN_EXE_dumpsim"))
            .arg("recover")
            .args(args)
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let err = run(&[junk.as_os_str()]);
    assert!(
        err.contains("junk.mcap") && !err.contains("panicked"),
        "{err}"
    );
    let err = run(&[junk.as_os_str(), "-o".as_ref(), junk.as_os_str()]);
    assert!(err.contains("a path other than"), "{err}");
}

#[test]
fn the_sample_recording_of_a_node_run_reads_the_same_in_python() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/sample.mcap");
    let v = check(&p);
    // A node run carries the clock, decoded through the appended builtin_interfaces/Time.
    assert!(v["mcap"]["last_clock"].is_array(), "{}", v["mcap"]);
}
