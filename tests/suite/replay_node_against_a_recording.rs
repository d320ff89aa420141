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
