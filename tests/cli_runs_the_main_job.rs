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
    assert_eq!(o["grains"], 60);
    let widths = &o["deposit"]["widths"];
    let extent = widths["extent"].as_f64().unwrap();
    let span95 = widths["span95"].as_f64().unwrap();
    // 60 grains of 3 mm cannot cover less than their own row, and span95 lies inside the extent.
    assert!(extent >= 0.003 && span95 <= extent, "{widths}");
    assert!(v["wall_time_s"].as_f64().unwrap() > 0.0);
    assert!(std::fs::read_to_string(out_dir.join("scenario.toml"))
        .unwrap()
        .contains("count = 60"));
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
        let mut child = dumpsim()
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The read end closed at once: the first write finds no reader.
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(
            out.status.success() || out.status.signal() == Some(libc::SIGPIPE),
            "{args:?}: {:?}, {err}",
            out.status
        );
    }
}
