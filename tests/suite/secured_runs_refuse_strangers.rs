//! Contract: with DDS Security (an SROS2 keystore made by `dumpsim keystore create`), a run across
//! two hosts ends on the bits of the single-host run, and a stranger cannot join it: a fluid node
//! without the keystore, or with a keystore of its own, is refused by the secured DEM, which names
//! the refused participants and the reason; the run does not complete.
//!
//! What crosses the link is captured on the DEM's side (a raw packet socket, Python, started and
//! bound before the DEM starts): the topic names and message type names, which an open run sends in
//! plain text in its discovery, are not in it. The positive control: the same capture of an open run
//! holds them.
//!
//! The hosts are two network namespaces joined by a veth pair inside a namespace of the test's own
//! (tests/common `two_hosts`), with discovery over that link (`--discovery subnet`); each test has
//! its own ROS_DOMAIN_ID.

use crate::common;
use dumpsim::cosim::driver::{run_coupled, NoClock, Quiet};
use dumpsim::scenario::Scenario;

const SMALL: &str =
    "name = \"secured\"\n[grains]\ncount = 60\n[run]\nend_time = 0.3\n[fluid]\ncell_size = 0.01\n";

fn keystore(dir: &std::path::Path, name: &str) -> std::path::PathBuf {
    let k = dir.join(name);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dumpsim"))
        .args(["keystore", "create"])
        .arg(&k)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    k
}

/// Copies a keystore as a user would carry it to another host (without the CA's private key).
fn copy_public(from: &std::path::Path, to: &std::path::Path) {
    let status = std::process::Command::new("cp")
        .arg("-r")
        .arg(from.join("enclaves"))
        .arg(from.join("public"))
        .arg(to)
        .status()
        .unwrap();
    assert!(status.success());
}

fn node(domain: u32, kind: &str, dir: &std::path::Path, extra: &str, timeout: f64) -> String {
    format!(
        "env ROS_DOMAIN_ID={domain} {exe} node {kind} --discovery subnet --scenario {d}/s.toml --namespace /secured --start-timeout {timeout} --out {d}/{kind} {extra} > {d}/{kind}.log 2>&1",
        exe = env!("CARGO_BIN_EXE_dumpsim"),
        d = dir.display(),
    )
}

/// A packet capture: every frame on `iface` appended to `out` until `stop` exists; `out.ready` is
/// made once the socket is bound, so that the DEM starts only when the capture sees everything.
const SNIFF: &str = r#"
import os, socket, sys, time
iface, out, stop = sys.argv[1:4]
s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.ntohs(3))
s.bind((iface, 0))
s.settimeout(0.2)
open(out + ".ready", "w").close()
with open(out, "wb") as f:
    end = time.time() + 120
    while time.time() < end and not os.path.exists(stop):
        try:
            f.write(s.recv(65535))
        except socket.timeout:
            pass
"#;

fn read(dir: &std::path::Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_default()
}

/// The names an open run sends in plain text in its discovery.
const NAMES: [&str; 4] = ["grain_states", "fluid_samples", "dumpsim_msgs", "/secured"];

/// Runs SMALL across two hosts on `domain`, the DEM with `dem_extra` and the fluid with
/// `fluid_extra`, with a capture on the DEM's side of the link that is bound before the DEM starts.
/// Returns the output of the hosts, their logs in one text and the capture.
fn captured_run(
    d: &std::path::Path,
    domain: u32,
    dem_extra: &str,
    fluid_extra: &str,
) -> (String, String, Vec<u8>) {
    common::require("python3", "apt-get install python3");
    std::fs::write(d.join("sniff.py"), SNIFF).unwrap();
    let tag = std::process::id() % 100_000 + domain;
    let dem = format!(
        "python3 {d}/sniff.py va{tag} {d}/capture {d}/stop & sp=$!; \
         until [ -e {d}/capture.ready ] || ! kill -0 $sp 2>/dev/null; do sleep 0.02; done; \
         {}; st=$?; touch {d}/stop; wait $sp; exit $st",
        node(domain, "dem", d, dem_extra, 60.0),
        d = d.display()
    );
    let fluid = node(domain, "fluid", d, fluid_extra, 60.0);
    let out = common::two_hosts(tag, &dem, &fluid);
    let so = String::from_utf8_lossy(&out.stdout).to_string();
    let logs = format!(
        "{so}{}\ndem: {}\nfluid: {}",
        String::from_utf8_lossy(&out.stderr),
        read(d, "dem.log"),
        read(d, "fluid.log")
    );
    assert!(
        d.join("capture.ready").exists(),
        "the capture never started\n{logs}"
    );
    assert!(
        out.status.success()
            && common::printed::<i32>(&so, "a_status=") == 0
            && common::printed::<i32>(&so, "b_status=") == 0,
        "{logs}"
    );
    let capture = std::fs::read(d.join("capture")).unwrap();
    (so, logs, capture)
}

fn holds(capture: &[u8], name: &str) -> bool {
    capture.windows(name.len()).any(|w| w == name.as_bytes())
}

#[test]
fn a_secured_run_across_two_hosts_ends_on_the_single_host_bits() {
    let d = common::fresh_dir("secured-run");
    std::fs::write(d.join("s.toml"), SMALL).unwrap();
    let k = keystore(&d, "keys");
    let k2 = d.join("keys-on-b");
    std::fs::create_dir_all(&k2).unwrap();
    copy_public(&k, &k2);
    let reference = run_coupled(
        &Scenario::from_toml(SMALL, "s").unwrap(),
        &mut Quiet,
        &mut NoClock,
    )
    .unwrap();
    let (so, logs, capture) = captured_run(
        &d,
        61,
        &format!("--keystore {}", k.display()),
        &format!("--keystore {}", k2.display()),
    );
    let json = |p: &str| -> serde_json::Value {
        serde_json::from_str(&read(&d, p)).unwrap_or_else(|e| panic!("{p}: {e}\n{logs}"))
    };
    assert_eq!(
        json("dem/dem.json")["dump"]["digest"].as_str().unwrap(),
        reference.dump.digest
    );
    assert_eq!(
        json("fluid/fluid.json")["fluid_digest"].as_str().unwrap(),
        reference.fluid_digest
    );
    // Both sides said that security was on, and nobody was refused.
    for log in ["dem.log", "fluid.log"] {
        let l = read(&d, log);
        assert!(l.contains("DDS security on"), "{log}: {l}");
        assert!(!l.contains("refused"), "{log}: {l}");
    }
    // The exchange went over the link: 60 grains × 10 arrays × 8 bytes a step, encrypted.
    let steps = json("dem/dem.json")["intervals"].as_u64().unwrap();
    assert!(
        common::printed::<u64>(&so, "tx_bytes=") > steps * 60 * 10 * 8,
        "{so}"
    );
    // The capture holds that traffic, and none of the names an open run shows.
    assert!(
        capture.len() as u64 > steps * 60 * 10 * 8,
        "{} bytes captured",
        capture.len()
    );
    for plain in NAMES {
        assert!(
            !holds(&capture, plain),
            "`{plain}` crossed the link in plain text"
        );
    }
}

#[test]
fn an_open_run_captured_the_same_way_shows_the_names() {
    // The positive control of the capture above: without security the same capture sees every
    // name, so their absence there is the encryption's doing, not a capture that missed discovery.
    let d = common::fresh_dir("secured-control");
    std::fs::write(d.join("s.toml"), SMALL).unwrap();
    let (_, _, capture) = captured_run(&d, 64, "", "");
    for plain in NAMES {
        assert!(
            holds(&capture, plain),
            "`{plain}` not in the capture of an open run ({} bytes)",
            capture.len()
        );
    }
}

#[test]
fn strangers_without_the_keystore_are_refused_and_named() {
    let d = common::fresh_dir("secured-stranger");
    std::fs::write(d.join("s.toml"), SMALL).unwrap();
    let k = keystore(&d, "keys");
    // Two strangers on the second host: a fluid node with no security, and one with a keystore
    // (a CA) of its own.
    let own = keystore(&d, "strangers-keys");
    // Events, not a fixed time-out: the DEM (which would wait 300 s) is stopped once it has named
    // the stranger without security and the stranger with a CA of its own has been told it is not
    // signed by this keystore's CA; then the strangers are stopped.
    let dem = node(62, "dem", &d, &format!("--keystore {}", k.display()), 300.0);
    let plain = node(62, "fluid", &d, "", 300.0);
    let foreign = node(
        62,
        "fluid",
        &d,
        &format!("--keystore {}", own.display()),
        300.0,
    )
    .replace("/fluid ", "/fluid-foreign ")
    .replace("fluid.log", "fluid-foreign.log");
    let dd = d.display();
    let host_a = format!(
        "{dem} & dp=$!; i=0; \
         until grep -q \"DDS security: refused participant\" {dd}/dem.log 2>/dev/null \
           && grep -q \"not signed by this keystore\" {dd}/fluid-foreign.log 2>/dev/null \
           || [ $i -ge 3000 ]; do sleep 0.1; i=$((i+1)); done; \
         kill -TERM $dp; wait $dp; st=$?; touch {dd}/strangers-stop; exit $st"
    );
    let host_b = format!(
        "{plain} & p1=$!; {foreign} & p2=$!; \
         until [ -e {dd}/strangers-stop ]; do sleep 0.1; done; kill -TERM $p1 $p2; wait"
    );
    let out = common::two_hosts(std::process::id() % 100_000, &host_a, &host_b);
    let so = String::from_utf8_lossy(&out.stdout).to_string();
    let dem_log = read(&d, "dem.log");
    let logs = format!(
        "{so}{}\ndem: {dem_log}\nfluid: {}\nforeign fluid: {}",
        String::from_utf8_lossy(&out.stderr),
        read(&d, "fluid.log"),
        read(&d, "fluid-foreign.log")
    );
    // The run did not complete: the DEM never heard a fluid node (it was stopped while waiting for
    // one) and wrote no result.
    assert_ne!(common::printed::<i32>(&so, "a_status="), 0, "{logs}");
    assert!(
        dem_log.contains("stopped on request while waiting for the partner"),
        "{logs}"
    );
    assert!(!d.join("dem/dem.json").exists(), "{logs}");
    // The DEM named both strangers, with their reasons.
    let refused: usize = dem_log
        .lines()
        .find_map(|l| l.strip_prefix("DDS security refused "))
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no refusal report\n{logs}"));
    assert_eq!(refused, 2, "{logs}");
    assert!(dem_log.contains("no DDS security"), "{logs}");
    assert!(dem_log.contains("authentication never completed"), "{logs}");
    // The stranger with a CA of its own was told why, by name.
    assert!(
        read(&d, "fluid-foreign.log").contains("not signed by this keystore's CA"),
        "{logs}"
    );
}

#[test]
fn security_settings_that_cannot_work_are_refused_with_the_fix() {
    let d = common::fresh_dir("secured-bad");
    std::fs::write(d.join("s.toml"), SMALL).unwrap();
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let run = |envs: &[(&str, &str)], args: &[String]| {
        let mut c = std::process::Command::new(exe);
        c.args(args)
            .env_remove("ROS_SECURITY_ENABLE")
            .env_remove("ROS_SECURITY_KEYSTORE")
            .env_remove("ROS_SECURITY_STRATEGY")
            .env_remove("ROS_SECURITY_ENCLAVE_OVERRIDE")
            .env("ROS_DOMAIN_ID", "63");
        for (k, v) in envs {
            c.env(k, v);
        }
        let o = c.output().unwrap();
        (
            o.status.success(),
            format!(
                "{}{}",
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            ),
        )
    };
    let scen = d.join("s.toml").display().to_string();
    let words = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let fluid = |extra: &[&str]| {
        let mut a = words(&["node", "fluid", "--scenario", &scen, "--start-timeout", "1"]);
        a.extend(words(extra));
        a
    };
    let call = |envs: &[(&str, &str)], a: Vec<String>| run(envs, &a);
    // A keystore folder that holds no keystore: the missing files and the command that makes one.
    let missing = d.join("nokeys").display().to_string();
    let (ok, out) = call(&[], fluid(&["--keystore", &missing]));
    assert!(!ok, "{out}");
    assert!(
        out.contains("cert.pem") && out.contains("dumpsim keystore create"),
        "{out}"
    );
    // The same through ROS 2's variables with the Enforce strategy.
    let (ok, out) = call(
        &[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_KEYSTORE", &missing),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
        ],
        fluid(&[]),
    );
    assert!(!ok && out.contains("permissions.p7s"), "{out}");
    // Permissive (ROS 2's default): the node says loudly that it runs without security.
    let (_, out) = call(
        &[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_KEYSTORE", &missing),
        ],
        fluid(&[]),
    );
    assert!(out.contains("running WITHOUT DDS security"), "{out}");
    // Enabled without a keystore, and values ROS 2 does not define.
    let (ok, out) = call(&[("ROS_SECURITY_ENABLE", "true")], fluid(&[]));
    assert!(
        !ok && out.contains("ROS_SECURITY_KEYSTORE is not set"),
        "{out}"
    );
    let (ok, out) = call(&[("ROS_SECURITY_ENABLE", "yes")], fluid(&[]));
    assert!(
        !ok && out.contains("ROS_SECURITY_ENABLE=yes: must be true or false"),
        "{out}"
    );
    let (ok, out) = call(
        &[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_KEYSTORE", &missing),
            ("ROS_SECURITY_STRATEGY", "Strict"),
        ],
        fluid(&[]),
    );
    assert!(
        !ok && out.contains("must be Enforce or Permissive"),
        "{out}"
    );
    // An enclave name that is not a path of plain components.
    let (ok, out) = call(&[], fluid(&["--keystore", &missing, "--enclave", "../x"]));
    assert!(!ok && out.contains("enclave name `../x`"), "{out}");
    // A keystore is never overwritten.
    let k = keystore(&d, "keys");
    let ks = k.display().to_string();
    let (ok, out) = run(&[], &words(&["keystore", "create", &ks]));
    assert!(!ok && out.contains("already holds a keystore"), "{out}");
    // An enclave added later is signed by the same CA and lands where --enclave looks.
    let (ok, out) = run(&[], &words(&["keystore", "add", &ks, "/lab/fluid"]));
    assert!(ok, "{out}");
    for f in dumpsim::transport::ENCLAVE_FILES {
        assert!(k.join("enclaves/lab/fluid").join(f).is_file(), "{f}");
    }
}
