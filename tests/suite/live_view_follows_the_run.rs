//! Contract: `dumpsim run --rerun TARGET` shows the run live — in one process and through the
//! recorder node — with the same entities as a replay of its recording; here the target is an
//! `.rrd` file, which Rerun's own CLI must accept (`rerun rrd verify`; CI=1 keeps its analytics off).
//! The DDS run is inside its own `unshare --net` namespace with its own ROS_DOMAIN_ID.

use crate::common;

use crate::common::fresh_dir;

use std::path::{Path, PathBuf};
use std::process::Command;

fn dir(name: &str) -> PathBuf {
    fresh_dir(&format!("live-{name}"))
}

const SMALL: &str =
    "name = \"live\"\n[grains]\ncount = 60\n[run]\nend_time = 0.2\n[fluid]\ncell_size = 0.01\n";

/// The data entity paths (with their archetypes) of an `.rrd` file, as Rerun's CLI reads it back;
/// the blueprint's (`/container/<uuid>`, `/view/<uuid>`, new ids in every file) are left out.
fn entities(rrd: &Path) -> std::collections::BTreeSet<(String, String)> {
    common::rrd_rows(rrd)
        .into_keys()
        .filter(|(path, arch)| {
            !path.starts_with("/container/")
                && !path.starts_with("/view/")
                && !arch.ends_with("Blueprint")
        })
        .collect()
}

/// Replays the run's recording `mcap` into an `.rrd` beside the live one and checks that the live
/// view holds every entity (and archetype) of that replay.
fn live_view_holds_the_replays_entities(live: &Path, mcap: &Path) {
    let replayed = live.with_file_name("replayed.rrd");
    let out = Command::new(env!("CARGO_BIN_EXE_dumpsim"))
        .args(["replay", "--quiet"])
        .arg(mcap)
        .arg("--save")
        .arg(&replayed)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (live_set, replay_set) = (entities(live), entities(&replayed));
    // A replay of a real run logs the grains, the flow, the plots and the deposit: more than a few.
    assert!(
        replay_set.len() >= 8,
        "the replay logged only {replay_set:?}"
    );
    let missing: Vec<_> = replay_set.difference(&live_set).collect();
    assert!(
        missing.is_empty(),
        "the live view lacks entities of the replay: {missing:?}"
    );
}

fn verified_entities(rrd: &Path) -> String {
    assert!(rrd.exists(), "{} not written", rrd.display());
    common::require_rerun();
    let v = Command::new("rerun")
        .env("CI", "1")
        .args(["rrd", "verify"])
        .arg(rrd)
        .output()
        .expect("the rerun CLI (pip install rerun-sdk==0.36.3) is on PATH");
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let p = Command::new("rerun")
        .env("CI", "1")
        .args(["rrd", "print"])
        .arg(rrd)
        .output()
        .unwrap();
    String::from_utf8_lossy(&p.stdout).to_string()
}

#[test]
fn an_in_process_run_can_be_watched_live() {
    let d = dir("inproc");
    std::fs::write(d.join("s.toml"), SMALL).unwrap();
    let rrd = d.join("live.rrd");
    let out = Command::new(env!("CARGO_BIN_EXE_dumpsim"))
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
        .arg(d.join("r.mcap"))
        .arg("--rerun")
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = verified_entities(&rrd);
    assert!(text.contains("/world/grains"), "{text}");
    live_view_holds_the_replays_entities(&rrd, &d.join("r.mcap"));
}

#[test]
fn a_node_run_can_be_watched_live_through_the_recorder() {
    let d = dir("nodes");
    std::fs::write(d.join("s.toml"), SMALL).unwrap();
    let rrd = d.join("live.rrd");
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let out = common::in_netns(&format!(
                "export ROS_DOMAIN_ID=48; {exe} run --quiet --no-snapshots --scenario {} --out {} --record {} --rerun {}",
                d.join("s.toml").display(),
                d.join("out").display(),
                d.join("r.mcap").display(),
                rrd.display()
            ));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = verified_entities(&rrd);
    assert!(text.contains("/world/grains"), "{text}");
    live_view_holds_the_replays_entities(&rrd, &d.join("r.mcap"));
}
