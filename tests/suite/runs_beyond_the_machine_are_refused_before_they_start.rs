//! Contract: a scenario whose estimated memory exceeds what the machine has (or `--max-memory`) is
//! refused before anything is written, with the estimate, the limit and the way round; one far
//! beyond the default is announced with its fluid cells and DEM steps; `scenario check` states what a
//! scenario will take.

use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_dumpsim");

fn scenario_with(name: &str, from: &str, to: &str) -> std::path::PathBuf {
    let text = dumpsim::scenario::DEFAULT_TOML.replace(from, to);
    assert!(
        from == to || text != dumpsim::scenario::DEFAULT_TOML,
        "`{from}` is in the default file"
    );
    let dir = std::env::temp_dir().join(format!("dumpsim-limits-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("s.toml");
    std::fs::write(&f, text).unwrap();
    f
}

#[test]
fn a_tank_too_large_for_the_machine_is_refused_before_anything_is_written() {
    let f = scenario_with("deep", "\ndepth = 0.10\n", "\ndepth = 1e9\n");
    let out = f.parent().unwrap().join("run");
    let o = Command::new(EXE)
        .args(["run", "--in-process", "--no-record", "--out"])
        .arg(&out)
        .arg("--scenario")
        .arg(&f)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("needs about")
            && err.contains("fluid cells")
            && err.contains("available")
            && err.contains("--max-memory"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written for a refused run");
}

#[test]
fn the_max_memory_flag_sets_the_limit_and_is_checked() {
    let o = Command::new(EXE)
        .args(["run", "--in-process", "--no-record", "--max-memory", "1"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("the --max-memory limit (1 MiB)"),
        "{err}"
    );
    let o = Command::new(EXE)
        .args(["run", "--in-process", "--no-record", "--max-memory", "0"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("--max-memory must be a positive"),
        "{err}"
    );
}

/// The number before " DEM steps" in a line.
fn dem_steps(text: &str) -> f64 {
    let i = text.find(" DEM steps").expect("a DEM step count");
    let head = &text[..i];
    head[head.rfind(' ').unwrap() + 1..].parse().unwrap()
}

#[test]
fn scenario_check_states_the_cost_and_the_dem_steps_scale_with_the_stiffness() {
    let check = |f: &std::path::Path| {
        let o = Command::new(EXE)
            .args(["scenario", "check"])
            .arg(f)
            .output()
            .unwrap();
        assert!(o.status.success());
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let default = check(&scenario_with("plain", "\nname = ", "\nname = "));
    let stiff = check(&scenario_with(
        "stiff",
        "normal_stiffness = 2.0e4",
        "normal_stiffness = 1e15",
    ));
    assert!(default.contains("8000 fluid cells"), "{default}");
    // Δt ∝ sqrt(m/K): 5e10 times the stiffness is sqrt(5e10) times the steps.
    let ratio = dem_steps(&stiff) / dem_steps(&default);
    let expected = (1e15_f64 / 2e4).sqrt();
    assert!(
        (ratio / expected - 1.0).abs() < 0.01,
        "{ratio} against {expected}"
    );
}

#[test]
fn a_run_far_beyond_the_default_is_announced_before_it_starts() {
    let f = scenario_with(
        "stiff-run",
        "normal_stiffness = 2.0e4",
        "normal_stiffness = 1e15",
    );
    // The refusal by --max-memory comes after the announcement, so nothing runs.
    let o = Command::new(EXE)
        .args([
            "run",
            "--in-process",
            "--no-record",
            "--max-memory",
            "0.001",
            "--scenario",
        ])
        .arg(&f)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("warning:")
            && err.contains("times the default run")
            && err.contains("5.045e11 DEM steps"),
        "{err}"
    );
    assert!(err.contains("needs about"), "{err}");
}

#[test]
fn a_3d_tank_is_estimated_on_its_cells_in_three_axes_and_refused_beyond_the_limit() {
    // The default 3D dump: 400 × 5 × 20 cells and 2,500 spheres, about 14 MiB; a tank 4 m long in
    // y has 160 times its cells and is refused under a 1 GiB limit before anything is written.
    let s = dumpsim::scenario::Scenario::from_toml("dimensions = 3\n", "3d").unwrap();
    let r = s.resources();
    assert_eq!((r.fluid_cells, r.grains), (40_000.0, 2500.0));
    let mib = r.bytes() / (1024.0 * 1024.0);
    assert!(mib > 10.0 && mib < 20.0, "{mib} MiB");
    let f = scenario_with("long3d", "\nlength = 0.025\n", "\nlength = 4.0\n");
    let text = std::fs::read_to_string(&f)
        .unwrap()
        .replace("\ndimensions = 2\n", "\ndimensions = 3\n");
    std::fs::write(&f, text).unwrap();
    let out = f.parent().unwrap().join("run");
    let o = Command::new(EXE)
        .args(["run", "--no-record", "--max-memory", "1024", "--out"])
        .arg(&out)
        .arg("--scenario")
        .arg(&f)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("needs about") && err.contains("6400000 fluid cells"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written for a refused run");
}
