//! Contract (issue 39): a dump run as nodes whose DEM, fluid or recorder node is SIGKILLed part-way
//! resumes from its recording — `dumpsim recover`, then `dumpsim run --resume` — and ends on the
//! digests of the run that was never interrupted; the resumed recording says what it resumed from.
//! A recording cut inside its last checkpoint resumes from the one before, and never offers a
//! checkpoint that differs from the one written. A recording of another scenario is refused. A 3D
//! dump whose fluid node is killed resumes, as nodes, to the digests of the run in one process.

use dumpsim::cosim::checkpoint::Side;
use dumpsim::record::read::resumable;

/// 80 grains into 6 cm of water, 0.4 s after the release: 80 coupling steps.
const SCENARIO: &str = "name = \"killed\"\n[water]\ndepth = 0.06\n[tank]\nwidth = 0.3\n[barge]\ncenter = 0.15\ninner_width = 0.03\n[grains]\ncount = 80\n[run]\nend_time = 0.4\n";

fn digests(dir: &std::path::Path) -> (String, String) {
    let text = std::fs::read_to_string(dir.join("summary.json"))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let o = &v["outcome"];
    // 2D summaries hold the grains' digest under `dump`, 3D ones beside the fluid's.
    let grains = o["dump"]["digest"].as_str().or(o["digest"].as_str());
    (
        grains.unwrap().to_string(),
        o["fluid_digest"].as_str().unwrap().to_string(),
    )
}

#[test]
fn a_run_whose_dem_fluid_or_recorder_is_killed_resumes_to_the_uninterrupted_digests() {
    let d = crate::common::fresh_dir("killed-runs");
    std::fs::write(d.join("s.toml"), SCENARIO).unwrap();
    let b = env!("CARGO_BIN_EXE_dumpsim");
    // Each victim kills itself at step 50; checkpoints every 20 steps (20 and 40 come before).
    let script = format!(
        "cd {dir}; B={b}; \
         $B run --quiet --no-snapshots --scenario s.toml --out whole --record whole.mcap \
           --checkpoint-every 20 > whole.txt 2>&1; echo whole=$?; \
         for v in DEM FLUID RECORDER; do \
           env DUMPSIM_KILL_${{v}}_AT_STEP=50 $B run --quiet --no-snapshots --scenario s.toml \
             --out k_$v --record k_$v.mcap --checkpoint-every 20 > k_$v.txt 2>&1; echo killed_$v=$?; \
           $B recover k_$v.mcap --output r_$v.mcap > rec_$v.txt 2>&1; echo recovered_$v=$?; \
           $B run --quiet --no-snapshots --resume r_$v.mcap --out res_$v --record res_$v.mcap \
             --checkpoint-every 20 > res_$v.txt 2>&1; echo resumed_$v=$?; \
         done",
        dir = d.display()
    );
    let (ok, text) = crate::common::in_netns_domain(104, &script);
    assert!(ok, "{text}");
    let log = |name: &str| std::fs::read_to_string(d.join(name)).unwrap_or_default();
    assert!(text.contains("whole=0"), "{text}\n{}", log("whole.txt"));
    let whole = digests(&d.join("whole"));
    for v in ["DEM", "FLUID", "RECORDER"] {
        assert!(
            !text.contains(&format!("killed_{v}=0")),
            "the run with the {v} killed succeeded:\n{}",
            log(&format!("k_{v}.txt"))
        );
        assert!(
            text.contains(&format!("recovered_{v}=0")),
            "{}",
            log(&format!("rec_{v}.txt"))
        );
        assert!(
            text.contains(&format!("resumed_{v}=0")),
            "{}",
            log(&format!("res_{v}.txt"))
        );
        // Killed at step 50: the last whole checkpoint is that of step 40 (or 20 if the 40's did
        // not reach the recorder before the kill).
        let out = log(&format!("res_{v}.txt"));
        assert!(
            out.contains("from its checkpoint of step 40") || out.contains("of step 20"),
            "{v}: {out}"
        );
        assert_eq!(
            digests(&d.join(format!("res_{v}"))),
            whole,
            "{v} killed, then resumed"
        );
        let r = resumable(&d.join(format!("res_{v}.mcap"))).unwrap();
        let from = r
            .resumed_from
            .expect("the resumed recording names its origin");
        assert!(from.recording.ends_with(&format!("r_{v}.mcap")), "{from:?}");
        assert!(matches!(from.step, 20 | 40), "{from:?}");
        // The resumed recording holds the checkpoints it passed, whole, so it resumes in turn.
        assert!(r.checkpoints.complete_steps().contains(&60), "{v}");
    }
    // A recovered copy of a resumed recording still names its origin.
    let o = std::process::Command::new(b)
        .arg("recover")
        .arg(d.join("res_DEM.mcap"))
        .arg("--output")
        .arg(d.join("res_DEM.recovered.mcap"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let copy = resumable(&d.join("res_DEM.recovered.mcap")).unwrap();
    let original = resumable(&d.join("res_DEM.mcap")).unwrap();
    assert!(copy.resumed_from.is_some(), "the origin was dropped");
    assert_eq!(copy.resumed_from, original.resumed_from);
}

#[test]
fn a_recording_cut_inside_a_checkpoint_resumes_from_the_one_before() {
    let d = crate::common::fresh_dir("cut-checkpoint");
    std::fs::write(d.join("s.toml"), SCENARIO).unwrap();
    let b = env!("CARGO_BIN_EXE_dumpsim");
    let run = |args: &[&str]| {
        let o = std::process::Command::new(b)
            .current_dir(&d)
            .args(["run", "--in-process", "--quiet", "--no-snapshots"])
            .args(args)
            .output()
            .unwrap();
        (
            o.status.success(),
            format!(
                "{}{}",
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            ),
        )
    };
    let (ok, text) = run(&[
        "--scenario",
        "s.toml",
        "--out",
        "whole",
        "--record",
        "whole.mcap",
        "--checkpoint-every",
        "20",
    ]);
    assert!(ok, "{text}");
    let full = resumable(&d.join("whole.mcap")).unwrap();
    assert_eq!(full.checkpoints.complete_steps(), vec![20, 40, 60, 80]);
    let bytes = std::fs::read(d.join("whole.mcap")).unwrap();
    // Cut the file at every 1/400 of its length: whatever survives of a checkpoint is either
    // whole and equal to the one written, or not offered.
    let mut lost_last = None;
    for k in 1..400 {
        let len = bytes.len() * k / 400;
        let p = d.join("cut.mcap");
        std::fs::write(&p, &bytes[..len]).unwrap();
        let Ok(cut) = resumable(&p) else { continue };
        let steps = cut.checkpoints.complete_steps();
        for &s in &steps {
            for side in [Side::Dem, Side::Fluid] {
                assert_eq!(
                    cut.checkpoints.get(s, side),
                    full.checkpoints.get(s, side),
                    "cut at {len} bytes, step {s}"
                );
            }
        }
        if steps == [20, 40] && lost_last.is_none() {
            lost_last = Some(len);
        }
    }
    let len = lost_last.expect("some cut keeps the checkpoints of steps 20 and 40 only");
    std::fs::write(d.join("cut.mcap"), &bytes[..len]).unwrap();
    let (ok, text) = run(&["--resume", "cut.mcap", "--out", "resumed", "--no-record"]);
    assert!(ok, "{text}");
    assert!(text.contains("from its checkpoint of step 40"), "{text}");
    assert_eq!(digests(&d.join("resumed")), digests(&d.join("whole")));
    // Another scenario is refused, with the reason.
    std::fs::write(
        d.join("other.toml"),
        SCENARIO.replace("count = 80", "count = 81"),
    )
    .unwrap();
    let (ok, text) = run(&[
        "--resume",
        "whole.mcap",
        "--scenario",
        "other.toml",
        "--out",
        "other",
        "--no-record",
    ]);
    assert!(
        !ok && text.contains("resume with the scenario the run was started with"),
        "{text}"
    ); // A time before the release, and a file that is no recording, are refused with the reason.
    let (ok, text) = run(&[
        "--resume",
        "whole.mcap",
        "--at=-1",
        "--out",
        "neg",
        "--no-record",
    ]);
    assert!(!ok && text.contains("--at -1"), "{text}");
    let (ok, text) = run(&["--resume", "s.toml", "--out", "toml", "--no-record"]);
    assert!(!ok && text.contains("not an MCAP file"), "{text}");
}

/// 60 spheres into 4 cm of water, periodic in y, 0.4 s after the release (80 coupling steps).
const TINY_3D: &str = "name = \"killed-3d\"\ndimensions = 3\n[water]\ndepth = 0.04\n[tank]\nwidth = 0.3\nlength = 0.012\n[barge]\ncenter = 0.15\n[grains]\ncount = 15\n[run]\nend_time = 0.4\n";

#[test]
fn a_3d_run_whose_fluid_node_is_killed_resumes_to_the_digests_of_one_process() {
    let d = crate::common::fresh_dir("killed-3d");
    std::fs::write(d.join("s.toml"), TINY_3D).unwrap();
    let b = env!("CARGO_BIN_EXE_dumpsim");
    let script = format!(
        "cd {dir}; B={b}; \
         $B run --in-process --quiet --no-snapshots --no-record --scenario s.toml --out whole \
           > whole.txt 2>&1; echo whole=$?; \
         env DUMPSIM_KILL_FLUID_AT_STEP=50 $B run --quiet --no-snapshots --scenario s.toml \
           --out killed --record killed.mcap --checkpoint-every 20 > killed.txt 2>&1; echo killed=$?; \
         $B run --quiet --no-snapshots --resume killed.mcap --out resumed --no-record \
           > resumed.txt 2>&1; echo resumed=$?",
        dir = d.display()
    );
    let (ok, text) = crate::common::in_netns_domain(105, &script);
    let log = |name: &str| std::fs::read_to_string(d.join(name)).unwrap_or_default();
    assert!(ok && text.contains("whole=0"), "{text}{}", log("whole.txt"));
    assert!(!text.contains("killed=0"), "{}", log("killed.txt"));
    assert!(text.contains("resumed=0"), "{}", log("resumed.txt"));
    let out = log("resumed.txt");
    assert!(
        out.contains("from its checkpoint of step 40") || out.contains("of step 20"),
        "{out}"
    );
    assert_eq!(digests(&d.join("resumed")), digests(&d.join("whole")));
    // Its summary says where it resumed from.
    let v: serde_json::Value =
        serde_json::from_str(&log("resumed/summary.json")).expect("summary.json");
    let step = v["resumed_from"]["step"].as_u64();
    assert!(matches!(step, Some(40 | 20)), "{}", v["resumed_from"]);
}
