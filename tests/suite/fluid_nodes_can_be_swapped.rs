//! Contract: a fluid node is replaceable. `dumpsim check-fluid-node` passes our MAC node and our
//! still-water node on every point and fails a deliberately broken node (examples/broken_fluid_node)
//! on the point it breaks, with the reason; `dumpsim run --fluid still` as two processes ends where
//! the one-process DEM-in-still-water run (`--coupling none`) ends, to the bit; `--fluid-cmd` runs
//! any command as the fluid node. The Python example passes a 3D run's check too.
//!
//! Each run is inside its own `unshare --net` namespace with its own ROS_DOMAIN_ID.

use crate::common;

use crate::common::{fresh_dir as dir, in_netns_domain as in_namespace};

use dumpsim::cosim::driver::{run_coupled, NoClock, Quiet};
use dumpsim::cosim::fluid_side::CouplingMode;
use dumpsim::scenario::Scenario;
use std::path::PathBuf;

const EXE: &str = env!("CARGO_BIN_EXE_dumpsim");
const SMALL: &str =
    "name = \"swap\"\n[grains]\ncount = 60\n[run]\nend_time = 0.3\n[fluid]\ncell_size = 0.01\n";

/// 60 spheres in 4 cm of water, a 1.2 cm periodic slice (3D).
const THREE_D: &str = "name = \"swap-3d\"\ndimensions = 3\n[water]\ndepth = 0.04\n[tank]\nwidth = 0.3\nlength = 0.012\n[barge]\ncenter = 0.15\n[grains]\ncount = 15\n";

fn broken() -> PathBuf {
    // Cargo builds the examples for `cargo test`, next to the binary.
    PathBuf::from(EXE)
        .parent()
        .unwrap()
        .join("examples/broken_fluid_node")
}

fn check(domain: u32, node: &str) -> (bool, String) {
    in_namespace(
        domain,
        &format!("{EXE} check-fluid-node --end-time 0.05 --fluid-cmd '{node} --scenario {{scenario}} --namespace {{namespace}}'"),
    )
}

/// The node's log as the check names it ("its output goes to LOG (removed if it passes)").
fn node_log(out: &str) -> PathBuf {
    let rest = out
        .split("its output goes to ")
        .nth(1)
        .unwrap_or_else(|| panic!("no log named in\n{out}"));
    PathBuf::from(rest.split(" (removed if it passes)").next().unwrap())
}

fn point(out: &str, name: &str) -> String {
    out.lines()
        .find(|l| l.contains(name) && (l.contains("PASS") || l.contains("FAIL")))
        .unwrap_or_else(|| panic!("no point `{name}` in\n{out}"))
        .to_string()
}

#[test]
fn our_mac_and_still_nodes_pass_every_point() {
    for (domain, node) in [
        (49, format!("{EXE} node fluid")),
        (50, format!("{EXE} node fluid --model still")),
    ] {
        let (ok, out) = check(domain, &node);
        assert!(ok, "{node}:\n{out}");
        assert!(out.contains("7 of 7 points passed"), "{out}");
        assert!(!out.contains("FAIL"), "{out}");
        // A pass leaves nothing behind: the node's folder (scenario, log) is gone.
        let folder = node_log(&out).parent().unwrap().to_path_buf();
        assert!(!folder.exists(), "{} left behind", folder.display());
    }
}

/// Runs the check (domain `domain`) on the broken node with `defect`; asserts that the run fails
/// and that point `name` fails giving `reason`; returns the whole report.
fn fails_on(domain: u32, defect: &str, name: &str, reason: &str) -> String {
    let (ok, out) = check(domain, &format!("{} --defect {defect}", broken().display()));
    assert!(!ok, "{out}");
    // A failure keeps the node's log that the report points to.
    assert!(node_log(&out).is_file(), "{out}");
    let p = point(&out, name);
    assert!(p.contains("FAIL") && p.contains(reason), "{p}");
    out
}

#[test]
fn a_broken_node_fails_on_the_point_it_breaks() {
    let b = broken();
    assert!(b.exists(), "{} not built", b.display());
    let length = "arrays of the right length";
    let out = fails_on(51, "short", length, "has 299 entries, expected 300");
    assert!(point(&out, "handshake").contains("PASS"), "{out}");
    assert!(point(&out, "finite values").contains("PASS"), "{out}");
    assert!(point(&out, "answers every step").contains("FAIL"), "{out}");
    assert!(out.contains("does not follow the contract"), "{out}");

    let out = fails_on(52, "nan", "finite values", "non-finite `u` at index 0");
    assert!(point(&out, length).contains("PASS"), "{out}");

    let out = fails_on(88, "overlap", length, "overlaps another part of the step");
    assert!(point(&out, "answers every step").contains("FAIL"), "{out}");
    assert!(point(&out, "finite values").contains("PASS"), "{out}");

    let (ok, out) = check(53, &format!("{} --defect no-ack", b.display()));
    assert!(!ok, "{out}");
    assert!(point(&out, "answers every step").contains("FAIL"), "{out}");
    assert!(
        point(&out, "acknowledges the final message").contains("FAIL"),
        "{out}"
    );
    assert!(point(&out, length).contains("PASS"), "{out}");
}

#[test]
fn the_still_node_run_is_the_dem_in_still_water() {
    let d = dir("swap-still");
    let f = d.join("s.toml");
    std::fs::write(&f, SMALL).unwrap();
    let mut s = Scenario::from_toml(SMALL, "s").unwrap();
    s.coupling.mode = CouplingMode::None;
    let reference = run_coupled(&s, &mut Quiet, &mut NoClock).unwrap();
    let o = d.join("out");
    let (ok, out) = in_namespace(
        54,
        &format!(
            "{EXE} run --quiet --no-record --no-snapshots --fluid still --scenario {} --out {}",
            f.display(),
            o.display()
        ),
    );
    assert!(ok, "{out}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        v["outcome"]["dump"]["digest"].as_str().unwrap(),
        reference.dump.digest
    );
    // And the coupled run differs: the still node really is another fluid.
    let coupled = run_coupled(
        &Scenario::from_toml(SMALL, "s").unwrap(),
        &mut Quiet,
        &mut NoClock,
    )
    .unwrap();
    assert_ne!(coupled.dump.digest, reference.dump.digest);
}

#[test]
fn any_command_can_be_the_fluid_node() {
    let d = dir("swap-cmd");
    let f = d.join("s.toml");
    std::fs::write(&f, SMALL).unwrap();
    let reference = run_coupled(
        &Scenario::from_toml(SMALL, "s").unwrap(),
        &mut Quiet,
        &mut NoClock,
    )
    .unwrap();
    let o = d.join("out");
    let (ok, out) = in_namespace(
        55,
        &format!(
            "{EXE} run --quiet --no-record --no-snapshots --scenario {} --out {} --fluid-cmd '{EXE} node fluid --scenario {{scenario}} --namespace {{namespace}}'",
            f.display(),
            o.display()
        ),
    );
    assert!(ok, "{out}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        v["outcome"]["dump"]["digest"].as_str().unwrap(),
        reference.dump.digest
    );
    assert_eq!(
        v["outcome"]["fluid_digest"].as_str().unwrap(),
        "n/a (external fluid node)"
    );
}

fn python_node() -> String {
    common::require_python(&["cyclonedds"], "cyclonedds==11.0.1");
    format!(
        "python3 {}/examples/still_fluid_node.py",
        env!("CARGO_MANIFEST_DIR")
    )
}

#[test]
fn the_python_example_node_passes_and_runs_the_dump() {
    // The conformance check, point by point.
    let (ok, out) = check(56, &python_node());
    assert!(ok, "{out}");
    assert!(out.contains("7 of 7 points passed"), "{out}");
    // A load sent in two parts a step (1,000 grains, contract version 3), answered part by part.
    let d = dir("python-parts");
    let f = d.join("parts.toml");
    std::fs::write(&f, common::two_part_load("parts", None)).unwrap();
    let (ok, out) = in_namespace(
        87,
        &format!(
            "{EXE} check-fluid-node --scenario {} --end-time 0.02 --fluid-cmd '{} --scenario {{scenario}} --namespace {{namespace}}'",
            f.display(),
            python_node()
        ),
    );
    assert!(ok && out.contains("7 of 7 points passed"), "{out}");
    // A 3D run (contract version 4: the states carry y, the answers v), point by point.
    let f3 = d.join("three.toml");
    std::fs::write(&f3, THREE_D).unwrap();
    let (ok, out) = in_namespace(
        77,
        &format!(
            "{EXE} check-fluid-node --scenario {} --end-time 0.02 --fluid-cmd '{} --scenario {{scenario}} --namespace {{namespace}}'",
            f3.display(),
            python_node()
        ),
    );
    assert!(ok && out.contains("7 of 7 points passed"), "{out}");
    // In place of ours: still water in Python gives the same bits as our still-water run.
    let d = dir("swap-python");
    let f = d.join("s.toml");
    std::fs::write(&f, SMALL).unwrap();
    let mut s = Scenario::from_toml(SMALL, "s").unwrap();
    s.coupling.mode = CouplingMode::None;
    let reference = run_coupled(&s, &mut Quiet, &mut NoClock).unwrap();
    let o = d.join("out");
    let (ok, out) = in_namespace(
        57,
        &format!(
            "{EXE} run --quiet --no-record --no-snapshots --scenario {} --out {} --fluid-cmd '{} --scenario {{scenario}} --namespace {{namespace}}'",
            f.display(),
            o.display(),
            python_node()
        ),
    );
    assert!(ok, "{out}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        v["outcome"]["dump"]["digest"].as_str().unwrap(),
        reference.dump.digest
    );
}
