//! Contract: the sample recording in `recordings/` still decodes with the current messages and
//! scenario format, and replaying it logs the entities the README promises, with one log per
//! message that feeds them; Rerun's own CLI (`rerun rrd verify`, `rerun rrd print`, from the
//! `rerun-sdk` that `.ci/run` installs) accepts the `.rrd` and finds those entity paths in it.

use crate::common;

use dumpsim::record::{ReadItem, Recorded, RecordingReader, Topic};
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
    // The sample is a contract-version-3 recording made before checkpoints existed.
    for k in Topic::ALL.into_iter().filter(|&k| k != Topic::Checkpoint) {
        assert!(
            n.get(&k).copied().unwrap_or(0) > 0,
            "no {k:?} in the sample"
        );
    }
    let size = std::fs::metadata(sample()).unwrap().len();
    assert!(size < 10_000_000, "{size} bytes");
}

/// What the sample's messages say, read from the MCAP itself.
#[derive(Default)]
struct SampleMessages {
    /// Simulated times of the grain states, the fluid fields and the final message.
    grains: Vec<f64>,
    fields: Vec<f64>,
    finish: Option<f64>,
    /// (x, z) of every grain in every step.
    positions: Vec<(f64, f64)>,
}

fn message_times() -> SampleMessages {
    let mut r = RecordingReader::open(&sample()).unwrap();
    let mut m = SampleMessages::default();
    while let Some(i) = r.next_item().unwrap() {
        if let ReadItem::Message { message, .. } = i {
            match message {
                Recorded::GrainStates(g) => {
                    m.grains.push(g.time);
                    m.positions
                        .extend(g.x.iter().copied().zip(g.z.iter().copied()));
                }
                Recorded::FluidField(f) => m.fields.push(f.time),
                Recorded::Finish(f) => m.finish = Some(f.time),
                _ => {}
            }
        }
    }
    m
}

fn same_times(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: {got:?} against {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-9, "{what}: {got:?} against {want:?}");
    }
}

#[test]
fn replaying_the_sample_logs_the_expected_entities_at_their_times_with_its_layout() {
    let (n, scenario) = counts();
    let s = scenario.expect("a scenario");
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
        // Table 1 has the sample's 10 cm: its measured width, a line beside the model's.
        ("plots/deposit_width/table1_measured", states),
        ("world/fluid/speed", fields),
        ("world/fluid/velocity", fields),
        ("world/legend/flow_time", fields),
        ("world/tank", 1),
        ("world/water_surface", 1),
        ("world/legend/water_speed", 1),
        ("world/legend/grain_speed", 1),
        ("scenario", 1),
    ] {
        assert_eq!(e[path].as_u64(), Some(want), "{path}: {e}");
    }
    for path in [
        "world/barge",
        "plots/front_depth",
        "plots/deposit_width/span95",
        "deposit/profile",
        "deposit/span95",
        "deposit/table1_measured",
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
        ("/world/fluid/velocity", "Arrows2D", fields),
        ("/world/fluid/speed", "Image", fields),
        ("/world/fluid/speed", "Transform3D", 1),
        ("/world/tank", "LineStrips2D", 1),
        ("/viewport", "ViewportBlueprint", 1),
    ] {
        assert_eq!(
            rows.get(&(path.to_string(), arch.to_string())).copied(),
            Some(want),
            "{path} {arch}"
        );
    }
    // The layout: one 2D view with fixed bounds, four plots on one linked time axis, and the
    // recording named after its scenario.
    let arch_count = |a: &str| -> u64 {
        rows.iter()
            .filter(|((_, k), _)| k == a)
            .map(|(_, n)| n)
            .sum()
    };
    assert_eq!(arch_count("VisualBounds2D"), 1, "{rows:?}");
    assert_eq!(arch_count("TimeAxis"), 4, "{rows:?}");
    // At the times of the messages that feed them, read back from the .rrd.
    let m = message_times();
    for path in ["/world/grains", "/plots/moving"] {
        same_times(path, &common::rrd_sim_times(&rrd, path), &m.grains);
    }
    for path in ["/world/fluid/speed", "/world/legend/flow_time"] {
        same_times(path, &common::rrd_sim_times(&rrd, path), &m.fields);
    }
    // The profile at every grain step (empty until the first grain rests on the bed, which is
    // more than half-way through the sample's steps before the end), and once more at the end,
    // over every released grain.
    let widths = common::rrd_sim_times(&rrd, "/plots/deposit_width/span95");
    assert!(widths.len() > states as usize / 2, "{widths:?}");
    assert!(widths.len() < states as usize, "{widths:?}");
    let mut want = m.grains.clone();
    want.push(m.finish.expect("the sample ends with a Finish message"));
    want.sort_by(f64::total_cmp);
    same_times(
        "/deposit/profile",
        &common::rrd_sim_times(&rrd, "/deposit/profile"),
        &want,
    );
    // The fixed frame holds the barge and every grain of the dump, and is not the whole tank.
    let f = dumpsim::replay::Frame::of(&s);
    let b = &s.barge;
    assert!(f.contains(
        b.center - 0.5 * b.inner_width,
        s.water.depth + b.wall_height
    ));
    assert!(f.contains(
        b.center + 0.5 * b.inner_width,
        s.water.depth + b.wall_height
    ));
    for (x, z) in &m.positions {
        assert!(f.contains(*x, *z), "grain at ({x}, {z}) outside {f:?}");
    }
    assert!(f.x1 - f.x0 < 0.5 * s.tank.width, "{f:?}");
}
