//! Contract: `dumpsim replay-node` feeds the grain states of a recording to a fluid node in lockstep
//! and compares its answers with the recorded samples: our MAC node answers the (serial, two-process)
//! sample recording bit for bit; the still-water node does not, and the first difference is named;
//! a decimated recording is refused with the reason.
//!
//! Each run is inside its own `unshare --net` namespace with its own ROS_DOMAIN_ID.

use crate::common::in_netns_domain as in_namespace;

use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_dumpsim");

fn replay(domain: u32, file: &str, node: &str) -> (bool, String) {
    in_namespace(
        domain,
        &format!("{EXE} replay-node {file} --expect-identical --fluid-cmd '{node} --scenario {{scenario}} --namespace {{namespace}}'"),
    )
}

fn sample() -> String {
    format!("{}/recordings/sample.mcap", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn our_mac_node_answers_the_sample_recording_bit_for_bit() {
    let (ok, out) = replay(66, &sample(), &format!("{EXE} node fluid"));
    assert!(ok, "{out}");
    assert!(
        out.contains("201 steps fed; 201 answers bit-identical to the recording"),
        "{out}"
    );
    assert!(out.contains("final message acknowledged"), "{out}");
}

#[test]
fn another_fluid_is_caught_at_its_first_difference() {
    let (ok, out) = replay(67, &sample(), &format!("{EXE} node fluid --model still"));
    assert!(!ok, "{out}");
    assert!(out.contains("first difference at step"), "{out}");
    assert!(out.contains("answers differ from the recording"), "{out}");
}

#[test]
fn a_decimated_recording_is_refused() {
    let d = std::env::temp_dir().join(format!("dumpsim-feed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(
        d.join("s.toml"),
        "name = \"feed\"\n[grains]\ncount = 40\n[run]\nend_time = 0.1\n[fluid]\ncell_size = 0.01\n",
    )
    .unwrap();
    let rec = d.join("dec.mcap");
    let out = Command::new(EXE)
        .args([
            "run",
            "--in-process",
            "--quiet",
            "--no-snapshots",
            "--scenario",
        ])
        .arg(d.join("s.toml"))
        .arg("--out")
        .arg(d.join("out"))
        .arg("--record")
        .arg(&rec)
        .args(["--decimate", "grain_states=2"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (ok, out) = replay(68, &rec.display().to_string(), &format!("{EXE} node fluid"));
    assert!(!ok, "{out}");
    assert!(
        out.contains("jumps from step 0 to step 2") && out.contains("no --decimate"),
        "{out}"
    );
}

#[test]
fn samples_recorded_after_the_next_steps_states_are_still_compared() {
    // The recorder hears the DEM and the fluid on two writers, so a step's samples can land in the
    // file after the grain states of the next step: the sample with the samples of step 5 moved
    // behind the states of step 6 still answers bit for bit, every step compared.
    use dumpsim::record::{Decimation, McapRecorder, ReadItem, Recorded, RecordingReader};
    let d = crate::common::fresh_dir("feed-late");
    let mut r = RecordingReader::open(std::path::Path::new(&sample())).unwrap();
    let (mut items, mut scenario) = (vec![], None);
    while let Some(i) = r.next_item().unwrap() {
        match i {
            ReadItem::Message {
                message,
                log_time,
                publish_time,
                ..
            } => items.push((message, log_time, publish_time)),
            ReadItem::Attachment { name, data } if name == "scenario.toml" => {
                let text = String::from_utf8(data).unwrap();
                scenario = Some(dumpsim::scenario::Scenario::from_toml(&text, "sample").unwrap());
            }
            _ => {}
        }
    }
    let at = |items: &[(Recorded, u64, u64)], f: &dyn Fn(&Recorded) -> bool| {
        items.iter().position(|(m, _, _)| f(m)).unwrap()
    };
    let late = items.remove(at(
        &items,
        &|m| matches!(m, Recorded::FluidSamples(s) if s.step == 5),
    ));
    let six = at(
        &items,
        &|m| matches!(m, Recorded::GrainStates(g) if g.step == 6),
    );
    items.insert(six + 1, late);
    let path = d.join("late.mcap");
    let mut rec =
        McapRecorder::create(&path, &scenario.unwrap(), "/dumpsim", Decimation::default()).unwrap();
    for (m, l, p) in &items {
        rec.record(m, *l, *p).unwrap();
    }
    rec.finish().unwrap();
    let (ok, out) = replay(
        113,
        &path.display().to_string(),
        &format!("{EXE} node fluid"),
    );
    assert!(ok, "{out}");
    assert!(
        out.contains("201 steps fed; 201 answers bit-identical to the recording"),
        "{out}"
    );
}
