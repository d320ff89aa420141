//! Contract (tier 4, real processes over DDS): the DEM node and the fluid node, run as separate
//! processes in a fresh network namespace that has only loopback, end a serial run in exactly the
//! state of the in-process run (bit-identical grain and fluid digests); a fluid node killed mid-run is
//! detected by the DEM node within its step time-out, which exits non-zero naming the peer and the
//! last step.
//!
//! The test process itself starts no DDS participant: each scenario runs inside
//! `unshare --net sh -c 'ip link set lo up; …'`, with its own ROS_DOMAIN_ID and namespace.

use crate::common;

use crate::common::in_netns as in_namespace;
use dumpsim::cosim::driver::{run_coupled, NoClock, Quiet};
use dumpsim::scenario::Scenario;

fn dir(name: &str) -> std::path::PathBuf {
    common::fresh_dir(&format!("dds-{name}"))
}

/// Runs scenario `text` as a DEM and a fluid node process (domain `domain`, namespace `/<name>`)
/// and checks that they end where the in-process run ends, bit for bit.
fn nodes_end_where_the_in_process_run_ends(name: &str, text: &str, domain: u32) {
    let d = dir(name);
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let s = Scenario::from_toml(text, "s.toml").unwrap();
    let reference = run_coupled(&s, &mut Quiet, &mut NoClock).unwrap();

    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let script = format!(
        "export ROS_DOMAIN_ID={domain}; {exe} node fluid --scenario {f} --namespace /{name} --out {d} > {d}/fluid.log 2>&1 & \
         {exe} node dem --scenario {f} --namespace /{name} --out {d} > {d}/dem.log 2>&1; rc=$?; wait; exit $rc",
        f = f.display(),
        d = d.display()
    );
    let out = in_namespace(&script);
    let log = |n: &str| std::fs::read_to_string(d.join(n)).unwrap_or_default();
    assert!(
        out.status.success(),
        "dem: {}\nfluid: {}\n{}",
        log("dem.log"),
        log("fluid.log"),
        String::from_utf8_lossy(&out.stderr)
    );
    let dem: serde_json::Value = serde_json::from_str(&log("dem.json")).unwrap();
    let fluid: serde_json::Value = serde_json::from_str(&log("fluid.json")).unwrap();
    assert_eq!(
        dem["dump"]["digest"].as_str().unwrap(),
        reference.dump.digest,
        "grain digest"
    );
    assert_eq!(
        fluid["fluid_digest"].as_str().unwrap(),
        reference.fluid_digest,
        "fluid digest"
    );
    assert_eq!(dem["intervals"].as_u64().unwrap(), reference.intervals);
    // RustDDS's shutdown message inside a network namespace is not shown to the user.
    for n in ["dem.log", "fluid.log"] {
        assert!(
            !log(n).contains("leave_multicast_group") && !log(n).contains("ERROR"),
            "{n}: {}",
            log(n)
        );
    }
}

#[test]
fn multi_process_run_ends_bit_identical_to_the_in_process_run() {
    let text = "name = \"dds-small\"\n[grains]\ncount = 60\n[run]\nend_time = 0.25\n";
    nodes_end_where_the_in_process_run_ends("same", text, 41);
}

#[test]
fn the_parallel_exchange_as_two_processes_ends_on_the_in_process_parallel_bits() {
    // The fluid advances beside the DEM, one interval late: the two processes must still do the
    // same operations in the same order as the in-process parallel run.
    let text = "name = \"dds-parallel\"\n[grains]\ncount = 60\n[run]\nend_time = 0.25\n[coupling]\nexchange = \"parallel\"\n";
    nodes_end_where_the_in_process_run_ends("parallel", text, 88);
}

#[test]
fn a_load_sent_in_several_parts_ends_bit_identical_to_the_in_process_run() {
    // The grain states and the samples of every step in two parts (900 and 100 grains), the
    // statics of step 0 in both.
    let text = &common::two_part_load("dds-parts", Some(0.02));
    nodes_end_where_the_in_process_run_ends("parts", text, 86);
}

#[test]
fn a_killed_fluid_node_is_reported_by_the_dem_within_the_time_out() {
    let d = dir("kill");
    // A run that cannot end by rest (the dump would otherwise be at rest before the kill).
    let text =
        "name = \"dds-kill\"\n[grains]\ncount = 60\n[run]\nend_time = 30.0\nrest_speed = 1e-12\n";
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    // The fluid is killed on an event, not after a fixed delay: once the DEM has reported its first
    // coupled step (a `progress` line), so that on a slow day the kill still falls inside the dump.
    let script = format!(
        "export ROS_DOMAIN_ID=42; {exe} node fluid --scenario {f} --namespace /kill > {d}/fluid.log 2>&1 & fp=$!; \
         ( until grep -q '^progress' {d}/dem.out 2>/dev/null; do sleep 0.05; done; kill -9 $fp; date +%s.%N > {d}/killed ) & \
         {exe} node dem --progress --scenario {f} --namespace /kill --step-timeout 3 > {d}/dem.out 2> {d}/dem.log; \
         echo \"rc=$?\"; date +%s.%N > {d}/ended; wait; exit 0",
        f = f.display(),
        d = d.display()
    );
    let out = in_namespace(&script);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let dem = std::fs::read_to_string(d.join("dem.log")).unwrap_or_default();
    assert!(
        stdout.contains("rc=1"),
        "the DEM node must fail: {stdout}\n{dem}"
    );
    assert!(
        dem.contains("fluid node silent") && dem.contains("last step completed"),
        "{dem}"
    );
    let stamp = |n: &str| -> f64 {
        let t = std::fs::read_to_string(d.join(n)).unwrap_or_default();
        t.trim()
            .parse()
            .unwrap_or_else(|_| panic!("no time stamp in {n}: {t:?} ({stdout})"))
    };
    let detected = stamp("ended") - stamp("killed");
    // Detection takes the 3 s time-out; the bound leaves room for a re-send period, the exit and
    // a loaded machine, and catches a DEM that waits for ever or ignores its time-out.
    assert!(
        (2.5..3.0 + 10.0).contains(&detected),
        "the DEM stopped {detected:.1} s after the fluid was killed (time-out 3 s)"
    );
}

#[test]
fn two_runs_on_one_domain_with_different_namespaces_do_not_interfere() {
    let d = dir("pair");
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let mut refs = vec![];
    let mut script = String::from("export ROS_DOMAIN_ID=43; ");
    for (k, seed) in [(1, 3), (2, 4)] {
        let text = format!(
            "name = \"pair{k}\"\n[grains]\ncount = 50\nseed = {seed}\n[run]\nend_time = 0.2\n"
        );
        let f = d.join(format!("s{k}.toml"));
        std::fs::write(&f, &text).unwrap();
        refs.push(
            run_coupled(
                &Scenario::from_toml(&text, "s").unwrap(),
                &mut Quiet,
                &mut NoClock,
            )
            .unwrap(),
        );
        let o = d.join(format!("out{k}"));
        script += &format!(
            "{exe} node fluid --scenario {f} --namespace /pair{k} --out {o} > {d}/fluid{k}.log 2>&1 & pids=\"$pids $!\"; \
             {exe} node dem --scenario {f} --namespace /pair{k} --out {o} > {d}/dem{k}.log 2>&1 & pids=\"$pids $!\"; ",
            f = f.display(),
            o = o.display(),
            d = d.display()
        );
    }
    // Each node's own exit status: a bare `wait` would always return 0.
    script += "st=0; for p in $pids; do wait $p || st=$?; done; exit $st";
    let out = in_namespace(&script);
    assert!(
        out.status.success(),
        "a node of the two runs failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (k, r) in refs.iter().enumerate() {
        let o = d.join(format!("out{}", k + 1));
        let dem = std::fs::read_to_string(o.join("dem.json")).unwrap_or_else(|_| {
            panic!(
                "run {} wrote no result: {}",
                k + 1,
                std::fs::read_to_string(d.join(format!("dem{}.log", k + 1))).unwrap_or_default()
            )
        });
        let dem: serde_json::Value = serde_json::from_str(&dem).unwrap();
        let fluid: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(o.join("fluid.json")).unwrap()).unwrap();
        assert_eq!(
            dem["dump"]["digest"].as_str().unwrap(),
            r.dump.digest,
            "run {}",
            k + 1
        );
        assert_eq!(
            fluid["fluid_digest"].as_str().unwrap(),
            r.fluid_digest,
            "run {}",
            k + 1
        );
    }
}

#[test]
fn the_launcher_runs_both_nodes_and_writes_the_in_process_result() {
    let d = dir("launch");
    let text = "name = \"launch\"\n[grains]\ncount = 60\n[run]\nend_time = 0.2\n";
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let reference = run_coupled(
        &Scenario::from_toml(text, "s").unwrap(),
        &mut Quiet,
        &mut NoClock,
    )
    .unwrap();
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let o = d.join("out");
    let out = in_namespace(&format!(
        "export ROS_DOMAIN_ID=44; {exe} run --quiet --no-record --scenario {} --snapshots 0.1 --out {}",
        f.display(),
        o.display()
    ));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        v["outcome"]["dump"]["digest"].as_str().unwrap(),
        reference.dump.digest
    );
    assert_eq!(
        v["outcome"]["fluid_digest"].as_str().unwrap(),
        reference.fluid_digest
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("two ROS 2 node processes"));
}

#[test]
fn a_node_without_partner_says_what_it_waited_for() {
    let d = dir("fail");
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        "name = \"fail\"\n[grains]\ncount = 60\n[run]\nend_time = 0.2\n",
    )
    .unwrap();
    // No DEM node ever comes: the fluid node gives up after its 1 s start-up time-out.
    let out = in_namespace(&format!(
        "export ROS_DOMAIN_ID=45; {exe} node fluid --scenario {} --start-timeout 1",
        f.display()
    ));
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("DEM node silent") && err.contains("ROS_DOMAIN_ID 45"),
        "{err}"
    );
}

/// The number printed right after `key` in `line`.
fn number_after(line: &str, key: &str) -> Option<f64> {
    line.split(key)
        .nth(1)?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

#[test]
fn bench_dump_as_nodes_reports_the_run_and_splits_its_wall_time() {
    let d = dir("bench-dump");
    let text = "name = \"bench-nodes\"\n[grains]\ncount = 60\n[run]\nend_time = 0.05\n";
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let out = in_namespace(&format!(
        "export ROS_DOMAIN_ID=49; {exe} bench dump --nodes --scenario {}",
        f.display()
    ));
    let text_out = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text_out}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The run it made: 60 grains, 0.05 s at the 5 ms interval = 10 coupling steps, ended while
    // the load is still falling out of the barge, so never 99 % at rest.
    assert!(
        text_out.contains("60 grains, two node processes")
            && text_out.contains("0.050 s simulated (10 coupling steps; 99 % at rest from -)"),
        "{text_out}"
    );
    // The five parts of the split, each a share of the wall time.
    let split = text_out
        .lines()
        .find(|l| l.trim_start().starts_with("split:"))
        .unwrap_or_else(|| panic!("no split in {text_out}"));
    for part in ["DEM", "fluid", "exchange", "fill", "other"] {
        assert!(split.contains(&format!("{part} ")), "{split}");
    }
    // Both nodes' own accounts were read: each advanced for some time.
    let seconds = |key: &str| number_after(split, key).unwrap_or(-1.0);
    assert!(seconds("DEM ") > 0.0 && seconds("fluid ") > 0.0, "{split}");
    // The split partitions the wall time: the DEM node's own accounts (advancing, waiting for the
    // samples) fit inside the run's wall time, and no part is negative.
    let wall: f64 = text_out
        .split(" s wall")
        .next()
        .and_then(|h| h.rsplit(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no wall time in {text_out}"));
    let accounts = text_out
        .lines()
        .find(|l| l.trim_start().starts_with("node accounts:"))
        .unwrap_or_else(|| panic!("no node accounts in {text_out}"));
    let after = |key: &str| number_after(accounts, key).unwrap_or(f64::NAN);
    let (advancing, waiting) = (after("DEM advancing "), after("waiting for samples "));
    // The fill ran (60 grains rained in and settled) and, with the DEM's accounts, fits the wall.
    let fill = seconds("fill ");
    assert!(fill > 0.0, "{split}");
    assert!(
        advancing + waiting + fill <= wall + 0.01,
        "{accounts}; {split} in {wall} s"
    );
    for p in ["DEM ", "fluid ", "exchange ", "fill ", "other "] {
        assert!(seconds(p) >= 0.0, "{split}");
    }
}

#[test]
fn the_dem_node_reports_the_fill_then_the_dump_to_its_launcher() {
    let d = dir("progress");
    let text = "name = \"progress\"\n[grains]\ncount = 60\n[run]\nend_time = 0.1\n";
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let out = in_namespace(&format!(
        "export ROS_DOMAIN_ID=50; {exe} node fluid --scenario {f} --namespace /progress --out {d} > {d}/fluid.log 2>&1 & \
         {exe} node dem --progress --scenario {f} --namespace /progress --out {d} 2> {d}/dem.log; rc=$?; wait; exit $rc",
        f = f.display(),
        d = d.display()
    ));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<(&str, f64, f64)> = stdout
        .lines()
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            Some((w.next()?, w.next()?.parse().ok()?, w.next()?.parse().ok()?))
        })
        .filter(|(k, _, _)| *k == "fill" || *k == "progress")
        .collect();
    // Every fill line comes before the first dump line, times rising, under the fill's limit (3 s).
    let first_dump = lines
        .iter()
        .position(|l| l.0 == "progress")
        .expect("no dump progress");
    assert!(first_dump > 0, "no fill progress: {stdout}");
    assert!(
        lines[first_dump..].iter().all(|l| l.0 == "progress"),
        "{stdout}"
    );
    let fill: Vec<f64> = lines[..first_dump].iter().map(|l| l.1).collect();
    assert!(
        fill.windows(2).all(|w| w[1] > w[0]) && lines[0].2 == 3.0,
        "{stdout}"
    );
    // The last fill line is within one reporting step (0.05 s) of the settle time the node reports.
    let dem: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("dem.json")).unwrap()).unwrap();
    let settle = dem["fill"]["settle_time"].as_f64().unwrap();
    let last = *fill.last().unwrap();
    assert!(
        last <= settle && settle - last <= 0.05 + 1e-3,
        "last fill line {last} s, settled at {settle} s"
    );
    // The dump's lines run to its end time (0.1 s): the last within one reporting step of it.
    let (_, t_last, end) = *lines.last().unwrap();
    assert!(
        end == 0.1 && t_last <= end && end - t_last <= 0.05 + 1e-9,
        "last dump line at {t_last} s of {end} s: {stdout}"
    );
}
