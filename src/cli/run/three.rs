//! `dumpsim run` of a 3D scenario (`dimensions = 3`): the coupled dump in one process
//! ([`dumpsim::cosim::dump3`]), with `summary.json`, the profile across the barge, the descent and
//! the plan view of the deposit.

use super::RunArgs;
use crate::cli::common::{bar, WallClock};
use anyhow::Context;
use dumpsim::cosim::driver::Clock;
use dumpsim::cosim::dump3::{Dump3, Dump3Outcome};
use dumpsim::report::{Descent, ProfileCurve};
use dumpsim::scenario::barge3::Progress;
use dumpsim::scenario::Scenario;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Everything the 3D `summary.json` holds.
#[derive(Debug, Serialize)]
struct Summary3<'a> {
    scenario: &'a str,
    dimensions: u8,
    depth_m: f64,
    tank_length_m: f64,
    barge_length_m: f64,
    /// Whether the run was stopped (Ctrl-C) before its end.
    stopped: bool,
    outcome: &'a Dump3Outcome,
    wall_time_s: f64,
    real_time_factor: f64,
}

/// Refuses the flags of a node run, which a 3D run does not have yet.
fn refuse_node_flags(args: &RunArgs) -> anyhow::Result<()> {
    let given = [
        ("--keystore", args.keystore.is_some()),
        ("--fluid-cmd", args.fluid_cmd.is_some()),
        ("--namespace", args.namespace.is_some()),
        ("--discovery", args.discovery.is_some()),
    ];
    if let Some((flag, _)) = given.iter().find(|g| g.1) {
        anyhow::bail!(
            "{flag} is a flag of the node run; a 3D scenario (dimensions = 3) runs in one process so far: leave it out"
        );
    }
    Ok(())
}

/// Runs the 3D dump of `scenario` into `out`.
pub fn run(args: &RunArgs, scenario: &Scenario, out: &Path) -> anyhow::Result<()> {
    refuse_node_flags(args)?;
    if !args.no_record {
        eprintln!(
            "note: a 3D run writes no recording yet (the 3D message contract is not defined); the summary and figures are in {}",
            out.display()
        );
    }
    let lb = dumpsim::scenario::barge3::barge_length(scenario);
    tracing::info!(scenario = %scenario.name, spheres = dumpsim::scenario::barge3::sphere_count(scenario), out = %out.display(), "3D barge dump, in process");
    crate::cli::signals::install();
    let mut clock = WallClock::start();
    let pb = bar(args.quiet);
    let mut progress = |p: Progress| {
        pb.set_prefix(p.phase);
        pb.set_position((p.time / p.end * 1000.0).min(1000.0) as u64);
        pb.set_message(format!("t = {:.3} s", p.time));
    };
    let workers = dumpsim::threads::workers(args.threads)?;
    let mut dump = Dump3::start(scenario, workers, &mut progress)?;
    let mut snaps: Vec<f64> = args.snapshots.clone();
    snaps.sort_by(|a, b| a.total_cmp(b));
    let mut written = Vec::new();
    let (outcome, stopped) = loop {
        let end = dump.advance()?;
        let t = dump.time();
        while snaps.first().is_some_and(|&next| t + 1e-9 >= next) {
            let next = snaps.remove(0);
            let stem = out.join(format!("snapshot-{:05}ms", (next * 1000.0).round() as u64));
            match snapshot(scenario, &dump, t, &stem) {
                Ok(f) => written.extend(f),
                Err(e) => tracing::warn!("snapshot at {next} s not written: {e:#}"),
            }
        }
        if let Some(reason) = end {
            break (dump.outcome(reason), false);
        }
        progress(Progress {
            phase: "dump",
            time: dump.time(),
            end: scenario.run.end_time,
        });
        if crate::cli::signals::stop_requested() {
            break (
                dump.outcome(dumpsim::scenario::barge::EndReason::EndTime),
                true,
            );
        }
    };
    pb.finish_and_clear();
    let wall = clock.now();
    let summary = Summary3 {
        scenario: &scenario.name,
        dimensions: 3,
        depth_m: scenario.water.depth,
        tank_length_m: scenario.tank.length,
        barge_length_m: lb,
        stopped,
        outcome: &outcome,
        wall_time_s: wall,
        real_time_factor: outcome.simulated_time / wall,
    };
    let name = if stopped {
        "summary-partial.json"
    } else {
        "summary.json"
    };
    let path = out.join(name);
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    std::fs::write(out.join("scenario.toml"), scenario.to_toml())
        .with_context(|| format!("cannot write the scenario into {}", out.display()))?;
    print_summary(&summary);
    println!("summary written to {}", path.display());
    written.extend(figures(scenario, &outcome, out));
    written.sort();
    for f in &written {
        println!("figure written to {}", f.display());
    }
    if stopped {
        anyhow::bail!(
            "the run was stopped at t = {:.3} s; what it computed until then is in {}",
            outcome.simulated_time,
            path.display()
        );
    }
    Ok(())
}

/// A vertical section at time `t`: every sphere projected on x–z, and the flow (u, w) in the cells
/// of the tank's middle in y, as the speed under the grains and arrows.
fn snapshot(s: &Scenario, dump: &Dump3, t: f64, stem: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let fl = &dump.system.fluid;
    let g = &dump.system.dem.grains;
    let grains: Vec<(f64, f64, f64)> = (0..g.len())
        .map(|i| (g.position[i].x, g.position[i].z, g.radius[i]))
        .collect();
    let [nx, ny, nz] = fl.grid.cells;
    let [dx, _, dz] = fl.grid.size;
    let j = (ny / 2) as isize;
    let centre = |i: usize, k: usize| {
        let (ii, kk) = (i as isize, k as isize);
        (
            0.5 * (fl.vel[0].at(ii, j, kk) + fl.vel[0].at(ii + 1, j, kk)),
            0.5 * (fl.vel[2].at(ii, j, kk) + fl.vel[2].at(ii, j, kk + 1)),
        )
    };
    super::draw_section(s, &grains, (nx, nz), (dx, dz), centre, t, stem)
}

/// The profile, descent and plan-view figures (a figure that fails is a warning).
fn figures(s: &Scenario, o: &Dump3Outcome, out: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let label = format!(
        "3D, h = {} cm, L_y = {} cm, {} spheres",
        s.water.depth * 100.0,
        s.tank.length * 100.0,
        o.spheres
    );
    let curves = [ProfileCurve {
        label: format!("{label}, averaged along y"),
        deposit: &o.deposit.profile,
    }];
    let c = s.barge.center;
    let d = Descent {
        series: &o.series,
        depth: s.water.depth,
        terminal_speed: o.terminal_speed,
        label: format!("{}, {label}", s.name),
    };
    let title = format!("Deposit seen from above ({label})");
    for r in [
        dumpsim::report::deposit_profiles(&curves, c, &out.join("deposit-profile")),
        dumpsim::report::descent(&d, &out.join("descent")),
        dumpsim::report::deposit_map(&o.deposit, c, &title, &out.join("deposit-map")),
    ] {
        match r {
            Ok(f) => files.extend(f),
            Err(e) => tracing::warn!("figure not written: {e}"),
        }
    }
    files.sort();
    files
}

fn print_summary(s: &Summary3) {
    let o = s.outcome;
    let w = &o.deposit.profile.widths;
    println!(
        "dumpsim run — scenario {} in 3D (h = {} m, tank {} cm long in y, barge {} cm)",
        s.scenario,
        s.depth_m,
        s.tank_length_m * 100.0,
        s.barge_length_m * 100.0
    );
    println!(
        "  spheres           {} ({} released)",
        o.spheres, o.released
    );
    println!(
        "  load settled in   {:.3} s, height {:.1} mm",
        o.fill.settle_time,
        o.fill.load_height * 1e3
    );
    println!(
        "  simulated         {:.3} s after release: {} DEM steps of {:.3e} s, fluid on {}x{}x{} cells; ended by {:?}",
        o.simulated_time, o.steps, o.dt, o.cells[0], o.cells[1], o.cells[2], o.ended_by
    );
    println!(
        "  deposit extent    {:.2} cm (across the barge)",
        w.extent * 100.0
    );
    println!("  deposit span95    {:.2} cm", w.span95 * 100.0);
    println!(
        "  deposit span1d    {:.2} cm (on the profile averaged along y)",
        w.span1d * 100.0
    );
    if let Some(a) = o.deposit.along_y {
        println!(
            "  along the barge   extent {:.2} cm, span95 {:.2} cm, span1d {:.2} cm (on the crest line)",
            a.extent * 100.0,
            a.span95 * 100.0,
            a.span1d * 100.0
        );
    }
    println!(
        "  deposit height    {:.2} cm (averaged along y); highest cell {:.2} cm",
        o.deposit.profile.max_thickness * 100.0,
        o.deposit.map.iter().copied().fold(0.0, f64::max) * 100.0
    );
    match o.front_speed {
        Some(v) => println!(
            "  front speed       {:.4} m/s (single grain: {:.4} m/s)",
            v, o.terminal_speed
        ),
        None => println!("  front speed       n/a"),
    }
    match o.growth_rate {
        Some(a) => println!(
            "  growth rate       {a:.3} (the cloud's half-width against its front depth, front at 20-80 % of the depth)"
        ),
        None => println!("  growth rate       n/a"),
    }
    match o.resting_99 {
        Some(t) => println!("  99 % at rest      from {t:.2} s"),
        None => println!("  99 % at rest      not by the end"),
    }
    println!(
        "  wall time         {:.2} s (real-time factor {:.3})",
        s.wall_time_s, s.real_time_factor
    );
    println!(
        "  digest            spheres {}, fluid {}",
        o.digest, o.fluid_digest
    );
}
