//! Contract: `dumpsim replay --connect URL` streams into a running Rerun viewer and `--spawn` starts
//! one (`rerun` from PATH) and streams into it. The "viewer" here is Rerun's own CLI receiving on
//! gRPC and saving what it gets (`rerun --port P --save FILE`; for `--spawn`, a wrapper named `rerun`
//! first on PATH adds `--save`), so we can count what arrived. Inside an `unshare --net` namespace.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_dumpsim");

/// Gives the viewer (`$v`, the leader of its own process group: `setsid`) five seconds to finish
/// saving, then stops the whole group: the `rerun` on PATH is a Python launcher whose child is the
/// viewer itself, which a signal to the launcher alone leaves running.
const STOP_VIEWER: &str =
    "i=0; while kill -0 $v 2>/dev/null && [ $i -lt 50 ]; do sleep 0.1; i=$((i+1)); done; \
     kill -- -$v 2>/dev/null; true";

fn sample() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/sample.mcap")
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dumpsim-viewers-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn in_namespace(script: &str) -> String {
    common::require_rerun();
    let out = common::in_netns(&format!("export CI=1; {script}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    text
}

fn grain_rows(rrd: &Path) -> u64 {
    common::rrd_rows(rrd)
        .get(&("/world/grains".to_string(), "Points2D".to_string()))
        .copied()
        .unwrap_or(0)
}

#[test]
fn replay_connects_to_a_running_viewer() {
    let d = dir("connect");
    let got = d.join("received.rrd");
    let out = in_namespace(&format!(
        "setsid rerun --port 9877 --save {g} > {d}/viewer.log 2>&1 & v=$!; \
         i=0; while ! grep -q Listening {d}/viewer.log && [ $i -lt 100 ]; do sleep 0.1; i=$((i+1)); done; \
         {EXE} replay --quiet {s} --connect rerun+http://127.0.0.1:9877/proxy; \
         {STOP_VIEWER}",
        g = got.display(),
        d = d.display(),
        s = sample().display()
    ));
    assert!(
        out.contains("streamed into the viewer at rerun+http://127.0.0.1:9877/proxy"),
        "{out}"
    );
    assert_eq!(grain_rows(&got), 201, "{out}");
}

#[test]
fn replay_spawns_a_viewer_from_path() {
    let d = dir("spawn");
    let got = d.join("spawned.rrd");
    let real = String::from_utf8(
        Command::new("sh")
            .args(["-c", "command -v rerun"])
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap();
    let real = real.trim();
    assert!(
        !real.is_empty(),
        "the rerun CLI (pip install rerun-sdk==0.36.3) is on PATH"
    );
    let bin = d.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let wrapper = bin.join("rerun");
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/sh\nexec setsid sh -c 'echo $$ > {d}/viewer.pid; exec \"$0\" \"$@\" --save {g} > {d}/viewer.log 2>&1' {real} \"$@\"\n",
            d = d.display(),
            g = got.display()
        ),
    )
    .unwrap();
    Command::new("chmod")
        .arg("+x")
        .arg(&wrapper)
        .status()
        .unwrap();
    let out = in_namespace(&format!(
        "export PATH={b}:$PATH; {EXE} replay --quiet {s} --spawn; v=$(cat {d}/viewer.pid); \
         {STOP_VIEWER}",
        b = bin.display(),
        s = sample().display(),
        d = d.display()
    ));
    assert!(out.contains("streamed into the spawned viewer"), "{out}");
    assert_eq!(grain_rows(&got), 201, "{out}");
}
