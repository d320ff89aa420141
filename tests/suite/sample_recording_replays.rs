//! Contract: the sample recording in `recordings/` still decodes with the current messages and
//! scenario format, and replaying it logs the entities the README promises, with one log per
//! message that feeds them; Rerun's own CLI (`rerun rrd verify`, `rerun rrd print`, from the
//! `rerun-sdk` that `.ci/run` installs) accepts the `.rrd` and finds those entity paths in it.

use crate::common;

use dumpsim::record::{ReadItem, RecordingReader, Topic};
use dumpsim::scenario::Scenario;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

fn sample() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/sample.mcap")
}

fn counts() -> (BTreeMap<Topic, u64>, Option<Scenario>) {
    let mut r = RecordingReader::open(&sample()).unwrap();
    let mut n = BTreeMap::new();
    let mut scenario = None;
    while let Some(i) = r.next_item().unwrap() {
        match i {
            ReadItem::Message { message, .. } => *n.entry(message.topic()).or_insert(0) += 1,
            ReadItem::Attachment { name, data } if name == "scenario.toml" => {
                scenario = Some(
                    Scenario::from_toml(std::str::from_utf8(&data).unwrap(), "sample").unwrap(),
                )
            }
            _ => {}
        }
    }
    assert!(r.complete && r.truncated.is_none());
    (n, scenario)
}

#[test]
fn the_sample_recording_decodes_and_is_small() {
    let (n, scenario) = counts();
    assert!(scenario.is_some(), "no scenario attached");
    for k in Topic::ALL {
        assert!(
            n.get(&k).copied().unwrap_or(0) > 0,
            "no {k:?} in the sample"
        );
    }
    let size = std::fs::metadata(sample()).unwrap().len();
    assert!(size < 10_000_000, "{size} bytes");
}

#[test]
fn replaying_the_sample_logs_the_expected_entities() {
    let (n, _) = counts();
    let d = std::env::temp_dir().join(format!("dumpsim-sample-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let rrd = d.join("sample.rrd");
    let rep = d.join("report.json");
    let out = Command::new(env!("CARGO_BIN_EXE_dumpsim"))
        .args(["replay", "--quiet"])
        .arg(sample())
        .arg("--save")
        .arg(&rrd)
        .arg("--report")
        .arg(&rep)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&rep).unwrap()).unwrap();
    let e = &v["entities"];
    let states = n[&Topic::GrainStates];
    let fields = n[&Topic::FluidField];
    for (path, want) in [
        ("world/grains", states),
        ("plots/kinetic_energy", states),
        ("plots/moving", states),
        ("world/fluid/velocity", fields),
        ("world/fluid/solid_fraction", fields),
        ("world/tank", 1),
        ("world/water_surface", 1),
        ("scenario", 1),
        ("world/deposit_profile", 1),
        ("deposit/profile", 1),
    ] {
        assert_eq!(e[path].as_u64(), Some(want), "{path}: {e}");
    }
    for path in [
        "world/barge",
        "plots/front_depth",
        "plots/deposit_width/span95",
    ] {
        assert!(e[path].as_u64().unwrap_or(0) > 0, "{path}: {e}");
    }
    // Rerun's own reader (CI=1 keeps its analytics off).
    common::require_rerun();
    let verify = Command::new("rerun")
        .env("CI", "1")
        .args(["rrd", "verify"])
        .arg(&rrd)
        .output()
        .expect("the rerun CLI (pip install rerun-sdk==0.36.3) is on PATH");
    assert!(
        verify.status.success(),
        "rerun rrd verify: {}{}",
        String::from_utf8_lossy(&verify.stdout),
        String::from_utf8_lossy(&verify.stderr)
    );
    let rows = common::rrd_rows(&rrd);
    for (path, arch, want) in [
        ("/world/grains", "Points2D", states),
        ("/plots/kinetic_energy", "Scalars", states),
        ("/plots/moving", "Scalars", states),
        ("/world/fluid/velocity", "Arrows2D", fields),
        ("/world/fluid/solid_fraction", "Image", fields),
        ("/world/fluid/solid_fraction", "Transform3D", 1),
        ("/deposit/profile", "BarChart", 1),
        ("/world/tank", "LineStrips2D", 1),
    ] {
        assert_eq!(
            rows.get(&(path.to_string(), arch.to_string())).copied(),
            Some(want),
            "{path} {arch}"
        );
    }
}
