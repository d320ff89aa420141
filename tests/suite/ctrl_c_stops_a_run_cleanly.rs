//! Contract: Ctrl-C (SIGINT) on `dumpsim run` stops the run cleanly. In one process the run ends
//! with an error that says it stopped and leaves what it computed in `summary-partial.json`. As
//! node processes the launcher tells its nodes, the DEM node stops on request and sends the final
//! message with the reason `ABORTED` (it is in the recording, which the recorder finishes), and the
//! launcher says the run was interrupted, where the logs are, and writes `summary-partial.json`
//! from what the DEM node computed until the stop. The signal is sent on an event —
//! the 0.1 s snapshot written, so the dump is under way — not after a fixed delay.

use crate::common;
use dumpsim::cosim::messages::FinishReason;
use dumpsim::record::{ReadItem, Recorded, RecordingReader};
use std::process::Command;
use std::time::{Duration, Instant};

/// A dump that cannot end by rest before it is stopped (rest speed 1e-12 m/s), with coarse cells.
const LONG: &str = "name = \"ctrlc\"\n[grains]\ncount = 60\n[run]\nend_time = 10.0\nrest_speed = 1e-12\n[fluid]\ncell_size = 0.01\n";

/// `summary-partial.json` in `out` ends inside the dump: after the 0.1 s at which the signal was
/// sent, before the run's end time.
fn partial_summary_ends_in_the_dump(out: &std::path::Path, logs: &str) {
    let partial: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary-partial.json"))
            .unwrap_or_else(|e| panic!("no summary-partial.json ({e}): {logs}")),
    )
    .unwrap();
    let t = partial["outcome"]["dump"]["simulated_time"]
        .as_f64()
        .unwrap();
    assert!(
        (0.1..10.0).contains(&t),
        "the partial summary ends at {t} s"
    );
}

#[test]
fn ctrl_c_on_an_in_process_run_leaves_a_partial_summary() {
    let d = common::fresh_dir("ctrlc-inproc");
    std::fs::write(d.join("s.toml"), LONG).unwrap();
    let out = d.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_dumpsim"))
        .args([
            "run",
            "--in-process",
            "--quiet",
            "--no-record",
            "--snapshots",
            "0.1",
        ])
        .arg("--scenario")
        .arg(d.join("s.toml"))
        .arg("--out")
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let until = Instant::now() + Duration::from_secs(300);
    while !out.join("snapshot-00100ms.png").exists() {
        assert!(
            Instant::now() < until && child.try_wait().unwrap().is_none(),
            "the run never reached 0.1 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: kill(2) on our own child, which has not been waited for.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "an interrupted run must fail: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("the run stopped"), "{err}");
    partial_summary_ends_in_the_dump(&out, &err);
    assert!(
        !out.join("summary.json").exists(),
        "a complete summary was written"
    );
}

#[test]
fn ctrl_c_on_a_node_run_stops_the_nodes_and_the_dem_sends_aborted() {
    let d = common::fresh_dir("ctrlc-nodes");
    std::fs::write(d.join("s.toml"), LONG).unwrap();
    let (out, rec) = (d.join("out"), d.join("r.mcap"));
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let o = common::in_netns(&format!(
        "export ROS_DOMAIN_ID=91; {exe} run --quiet --snapshots 0.1 --scenario {s} --out {o} --record {r} 2> {d}/run.err & rp=$!; \
         i=0; until [ -e {o}/snapshot-00100ms.png ] || [ $i -ge 6000 ]; do sleep 0.05; i=$((i+1)); done; \
         kill -INT $rp; wait $rp; echo rc=$?",
        s = d.join("s.toml").display(),
        o = out.display(),
        r = rec.display(),
        d = d.display()
    ));
    let so = String::from_utf8_lossy(&o.stdout).to_string();
    let err = std::fs::read_to_string(d.join("run.err")).unwrap_or_default();
    let dem = std::fs::read_to_string(out.join("dem.log")).unwrap_or_default();
    let logs = format!("{so}\nrun: {err}\ndem: {dem}");
    assert!(
        out.join("snapshot-00100ms.png").exists(),
        "the run never reached 0.1 s: {logs}"
    );
    assert!(so.contains("rc=1"), "an interrupted run must fail: {logs}");
    assert!(!err.contains("panicked"), "{logs}");
    assert!(
        err.contains("interrupted: the nodes were told to stop"),
        "{logs}"
    );
    assert!(dem.contains("stopped on request"), "{logs}");
    // What the DEM computed until the stop, as the launcher's partial summary.
    partial_summary_ends_in_the_dump(&out, &logs);
    assert!(err.contains("summary-partial.json"), "{logs}");
    // The DEM's final message, ABORTED, is in the recording the recorder finished.
    let file = std::fs::File::open(&rec).unwrap_or_else(|e| panic!("no recording ({e}): {logs}"));
    let mut r = RecordingReader::new(std::io::BufReader::new(file), "r.mcap");
    let mut finish = vec![];
    while let Some(item) = r.next_item().unwrap() {
        if let ReadItem::Message {
            message: Recorded::Finish(f),
            ..
        } = item
        {
            finish.push(f.reason);
        }
    }
    assert!(
        r.truncated.is_none(),
        "the recorder did not finish its file"
    );
    assert!(
        finish.contains(&FinishReason::Aborted),
        "no ABORTED final message in the recording: {finish:?}\n{logs}"
    );
}
