//! Contract: the binary's subcommands behave as the README says — `scenario show` prints a file
//! that `scenario check` accepts, `run` writes a summary whose numbers are consistent, and bad input
//! is an error message with a non-zero exit, never a panic.

use std::process::Command;

fn dumpsim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dumpsim"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dumpsim-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn scenario_show_prints_a_file_that_check_accepts() {
    let out = dumpsim().args(["scenario", "show"]).output().unwrap();
    assert!(out.status.success());
    let d = tmp("show");
    let f = d.join("s.toml");
    std::fs::write(&f, &out.stdout).unwrap();
    let chk = dumpsim()
        .args(["scenario", "check"])
        .arg(&f)
        .output()
        .unwrap();
    assert!(
        chk.status.success(),
        "{}",
        String::from_utf8_lossy(&chk.stderr)
    );
}

/// Runs a 60-grain scenario that ends at `end_time` in one process, with the flags `extra`, into
/// `d/name`; returns the output folder and its summary.
fn run_small(
    d: &std::path::Path,
    name: &str,
    end_time: f64,
    extra: &[&str],
) -> (std::path::PathBuf, serde_json::Value) {
    let f = d.join(format!("{name}.toml"));
    std::fs::write(
        &f,
        format!("name = \"small\"\n[grains]\ncount = 60\n[run]\nend_time = {end_time}\n"),
    )
    .unwrap();
    let out_dir = d.join(name);
    let out = dumpsim()
        .args(["run", "--in-process", "--quiet", "--no-record"])
        .args(extra)
        .arg("--scenario")
        .arg(&f)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(out_dir.join("summary.json")).unwrap();
    (out_dir, serde_json::from_str(&text).unwrap())
}

#[test]
fn run_writes_a_consistent_summary() {
    let (out_dir, v) = run_small(&tmp("run"), "out", 0.6, &[]);
    let o = &v["outcome"]["dump"];
    let num = |x: &serde_json::Value| {
        x.as_f64()
            .unwrap_or_else(|| panic!("not a number: {x} in {o}"))
    };
    assert_eq!(o["grains"], 60);
    let released = o["released"].as_u64().unwrap();
    assert!(released > 0 && released <= 60, "{released} released");
    let widths = &o["deposit"]["widths"];
    let extent = num(&widths["extent"]);
    let span95 = num(&widths["span95"]);
    // 60 grains of 3 mm cannot cover less than their own row, and span95 lies inside the extent.
    assert!(extent >= 0.003 && span95 <= extent, "{widths}");
    // The deposit's mass is the released grains' mass: 2650 kg/m³ × π d³/6 each (d = 3 mm).
    let grain_mass = 2650.0 * std::f64::consts::PI * 0.003f64.powi(3) / 6.0;
    let d = &o["deposit"];
    let mass: f64 = d["mass"].as_array().unwrap().iter().map(num).sum();
    let in_water = d["grains"].as_u64().unwrap() as f64;
    assert!(
        (mass - in_water * grain_mass).abs() < 1e-9 * mass.max(1e-12) && in_water > 0.0,
        "deposit mass {mass} kg for {in_water} grains of {grain_mass} kg"
    );
    // The extent is the span of the profile's occupied bins, to a bin on each side.
    let (x0, bin) = (num(&d["x0"]), num(&d["bin_width"]));
    let thick: Vec<f64> = d["thickness"].as_array().unwrap().iter().map(num).collect();
    let first = thick.iter().position(|&t| t > 0.0).unwrap();
    let last = thick.iter().rposition(|&t| t > 0.0).unwrap();
    let span = (last + 1 - first) as f64 * bin;
    assert!(
        (span - extent).abs() <= 2.0 * bin,
        "profile bins span {span} m, extent {extent} m (x0 {x0})"
    );
    // Time: steps × dt is the simulated time, which the run's end time bounds, and the series ends
    // there.
    let (t, steps, dt) = (num(&o["simulated_time"]), num(&o["steps"]), num(&o["dt"]));
    assert!(t > 0.0 && t <= 0.6 + 1e-9, "simulated {t} s");
    let series = o["series"].as_array().unwrap();
    let last_t = num(&series.last().unwrap()["time"]);
    assert!(
        (last_t - t).abs() <= 0.01 + 1e-9,
        "series ends at {last_t}, run at {t}"
    );
    assert!(steps * dt >= t - 1e-9, "{steps} steps of {dt} s for {t} s");
    // The single grain's settling speed of the paper's drag law, in closed form (docs/model.md
    // §1.2): w_t = sqrt(36ν²/d² + (2/3) R g d) − 6ν/d.
    let (nu, dd, r): (f64, f64, f64) = (1.004e-6, 0.003, 2650.0 / 998.2 - 1.0);
    let wt = (36.0 * nu * nu / (dd * dd) + 2.0 / 3.0 * r * 9.81 * dd).sqrt() - 6.0 * nu / dd;
    assert!(
        (num(&o["terminal_speed"]) - wt).abs() < 1e-9,
        "terminal speed {} against {wt}",
        o["terminal_speed"]
    );
    let wall = num(&v["wall_time_s"]);
    assert!(wall > 0.0);
    assert!((num(&v["real_time_factor"]) - t / wall).abs() < 1e-9 * (t / wall));
    assert!(std::fs::read_to_string(out_dir.join("scenario.toml"))
        .unwrap()
        .contains("count = 60"));
    // The figures a run writes, the descent among them.
    for f in ["deposit-profile.png", "descent.png", "snapshot-00100ms.png"] {
        assert!(out_dir.join(f).is_file(), "{f} not written");
    }
}

/// A dump that ends by rest (every grain below `run.rest_speed` for `run.rest_duration`, checked on
/// the largest speed) has every grain counted as resting in its last samples, and the summary's
/// `resting_99` is where the last unbroken run of samples with 99 % of the grains resting begins.
#[test]
fn a_dump_ended_by_rest_counts_every_grain_resting_and_resting_99_starts_the_last_run() {
    let (_, v) = run_small(&tmp("rest"), "out", 3.0, &["--no-snapshots"]);
    let o = &v["outcome"]["dump"];
    assert_eq!(o["ended_by"], "rest", "{o}");
    let end = o["simulated_time"].as_f64().unwrap();
    let series = o["series"].as_array().unwrap();
    let resting = |s: &serde_json::Value| s["resting"].as_u64().unwrap();
    let time = |s: &serde_json::Value| s["time"].as_f64().unwrap();
    // The last rest_duration (0.1 s) of the run: every grain below the rest speed.
    let tail: Vec<_> = series
        .iter()
        .filter(|s| time(s) > end - 0.1 + 1e-9)
        .collect();
    assert!(tail.len() >= 5, "{} samples in the last 0.1 s", tail.len());
    assert!(tail.iter().all(|s| resting(s) == 60), "{tail:?}");
    // 99 % of 60 grains is all 60: every sample from resting_99 on, and not the one before it.
    let t99 = o["resting_99"].as_f64().unwrap();
    assert!(t99 <= end, "resting_99 {t99} after the end {end}");
    let k = series.iter().position(|s| time(s) == t99).unwrap();
    assert!(series[k..].iter().all(|s| resting(s) == 60));
    assert!(k == 0 || resting(&series[k - 1]) < 60);
    // The grains settled in the barge count as resting before the release.
    assert_eq!(resting(&series[0]), 60);
}

#[test]
fn bad_input_is_a_message_not_a_panic() {
    let d = tmp("bad");
    let f = d.join("bad.toml");
    std::fs::write(&f, "[grains]\ncount = -3\n").unwrap();
    let out = dumpsim()
        .args([
            "run",
            "--in-process",
            "--quiet",
            "--no-record",
            "--scenario",
        ])
        .arg(&f)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("error:") && err.contains("count") && !err.contains("panicked"),
        "{err}"
    );
    let out = dumpsim()
        .args(["run", "--in-process", "--scenario", "/nonexistent/x.toml"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read scenario file"));
    let out = dumpsim()
        .args(["bench", "dem", "--nx", "1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    // A cavity so fine that the bench's fixed step breaks the explicit viscous limit
    // (dt = 0.5/N against 0.2/(N² ν), ν = 1e-3: N ≤ 400) is refused before it blows up.
    let out = dumpsim()
        .args(["bench", "fluid", "--cells", "512", "--steps", "1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("viscous limit") && err.contains("--cells 400 or fewer"),
        "{err}"
    );
    let out = dumpsim()
        .args(["bench", "dem", "--threads", "0", "--steps", "1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--threads must be at least 1"));
}

/// `bench fluid --dimensions 3 --threads 1,2` times the cube once per count, each with the same
/// state digest (the jobs are cut by the grid, not by the threads); `--threads` on the 2D cavity,
/// which runs on one, is refused by name.
#[test]
fn cube_bench_prints_one_digest_for_every_thread_count() {
    let out = dumpsim()
        .args([
            "bench",
            "fluid",
            "--dimensions",
            "3",
            "--cells",
            "24",
            "--steps",
            "5",
            "--threads",
            "1,2",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let digests: Vec<&str> = text
        .lines()
        .filter_map(|l| l.split("state digest ").nth(1))
        .collect();
    assert_eq!(digests.len(), 2, "{text}");
    assert_eq!(digests[0], digests[1], "{text}");
    assert!(
        text.contains("1 thread(s)") && text.contains("2 thread(s)"),
        "{text}"
    );
    let out = dumpsim()
        .args(["bench", "fluid", "--threads", "2", "--steps", "1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--threads applies to --dimensions 3 only"),
        "{err}"
    );
}

/// `--exchange parallel` reaches the run: the scenario the run writes names it, and the fluid,
/// which then sees the grains one interval late, ends on other bits than with the serial exchange.
#[test]
fn exchange_flag_changes_the_run_it_names() {
    let d = tmp("exchange");
    let run = |exchange: &str| {
        let (out_dir, v) = run_small(
            &d,
            exchange,
            0.3,
            &["--no-snapshots", "--exchange", exchange],
        );
        let toml = std::fs::read_to_string(out_dir.join("scenario.toml")).unwrap();
        assert!(
            toml.contains(&format!("exchange = \"{exchange}\"")),
            "{toml}"
        );
        v["outcome"]["fluid_digest"].as_str().unwrap().to_string()
    };
    assert_ne!(run("serial"), run("parallel"));
}

/// `bench fluid --tank` times the tank at the cavity's tolerance and at the scenario's, each beside
/// a cavity solved to the same tolerance (and the scenario's also against the cavity's own); the
/// tighter tolerance takes at least as many iterations on both grids, and the dump's flow at 0.3 s
/// needs some.
#[test]
fn bench_fluid_tank_compares_both_tolerances_with_the_cavity_at_each() {
    // A cavity one cell taller than the direct solve takes, so that it runs MGPCG.
    let cells = (dumpsim::fluid::direct::DIRECT_MAX_NZ + 1).to_string();
    let out = dumpsim()
        .args([
            "bench",
            "fluid",
            "--cells",
            &cells,
            "--steps",
            "2",
            "--tank",
            "0.1",
            "--at",
            "0.3",
            "--intervals",
            "2",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("pressure to relative residual 1e-8"),
        "no cavity: {text}"
    );
    // The iterations a step in a part of a line ("… cell-steps/s (N MGPCG iterations a step)").
    let iterations = |part: &str| -> f64 {
        part.split_once("cell-steps/s (")
            .and_then(|(_, r)| r.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no iterations in {part}: {text}"))
    };
    // The line of `label`: the tank's part and the cavity's iterations a step.
    let line = |label: &str| -> (String, f64) {
        let line = text
            .lines()
            .find(|l| l.contains(label))
            .unwrap_or_else(|| panic!("no line with {label}: {text}"));
        let (tank, cavity) = line
            .split_once("the cavity beside it")
            .unwrap_or_else(|| panic!("no cavity on {line}"));
        (tank.to_string(), iterations(cavity))
    };
    let (loose, tight, multigrid) = (
        line("at the cavity's tolerance 1e-8"),
        line("at the scenario's tolerance 1e-10"),
        line("MGPCG alone, at the scenario's tolerance 1e-10"),
    );
    // The 10 cm tank (400 x 20 cells) takes the direct solve at either tolerance, MGPCG alone
    // iterates on it; the cavity, too tall for the direct solve, iterates more at the tighter one.
    for tank in [&loose.0, &tight.0] {
        assert!(
            tank.contains("pressure by the direct solve, no MGPCG iteration"),
            "tank: {text}"
        );
    }
    assert!(iterations(&multigrid.0) > 0.0, "tank, MGPCG alone: {text}");
    assert!(loose.1 > 0.0 && tight.1 >= loose.1, "cavity: {text}");
    assert!(text.contains("the cavity at 1e-8 / this tank = "), "{text}");
}

/// `dumpsim scenario show | head -1`: the reader closes the pipe before the command has written
/// its output; the command ends as `cat` would (by SIGPIPE, or quietly), not with a panic.
#[test]
fn output_into_a_closed_pipe_ends_the_command_without_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    for args in [
        &["scenario", "show"][..],
        &[
            "bench",
            "dem",
            "--nx",
            "4",
            "--ny",
            "3",
            "--steps",
            "1",
            "--segments",
            "1",
        ][..],
    ] {
        // The read end is closed before the command starts, so its first write finds no reader
        // whatever the timing (with a piped stdout dropped after the spawn, a quick command could
        // write before the drop and pass without the fix).
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = dumpsim()
            .args(args)
            .stdout(writer)
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(
            out.status.signal(),
            Some(libc::SIGPIPE),
            "{args:?} must end by SIGPIPE, as cat does: {:?}, {err}",
            out.status
        );
    }
}
