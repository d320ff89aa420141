//! `dumpsim calibrate repose`: the angle of repose under water against the rolling friction μ_r
//! (the calibration of the default μ_r, docs/model.md §1.1b; set-up in `dumpsim::scenario::repose`).

use crate::cli::common::{bar, load_scenario};
use crate::cli::jobs::parallel;
use anyhow::Context;
use clap::{Args, Subcommand};
use dumpsim::analysis::mean_sd;
use dumpsim::report::Snapshot;
use dumpsim::scenario::repose::{
    repose_scenario, run_repose, Heap, ReposeRun, ReposeSetup, NATURAL_SAND_REPOSE_DEG,
};
use std::path::PathBuf;

/// What to calibrate.
#[derive(Debug, Subcommand)]
pub enum CalibrateWhat {
    /// Angle of repose of a heap formed under water through a narrow opening, for each μ_r.
    Repose(ReposeArgs),
    /// Threshold of motion: the critical Shields number of a bed of spheres under a turbulent
    /// channel flow of known bed shear stress (docs/model.md §7).
    Shields(ShieldsArgs),
}

/// Options of `dumpsim calibrate shields`.
#[derive(Debug, Args)]
pub struct ShieldsArgs {
    /// Scenario whose grains, contact law and water are used; default the embedded one.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Shields numbers of the levels, ascending, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0.02,0.03,0.04,0.05,0.06,0.08,0.1,0.12"
    )]
    levels: Vec<f64>,
    /// How long each level is held (s); the flux is averaged over its second half. A fresh bed's
    /// loose grains move at first and then lock into pockets: shorter holds give lower thresholds
    /// (docs/model.md §7).
    #[arg(long, default_value_t = 4.0)]
    hold: f64,
    /// Side of the square bed patch (m), periodic along the flow, walled across it.
    #[arg(long, default_value_t = 0.03)]
    patch: f64,
    /// Bed thickness in grain diameters.
    #[arg(long, default_value_t = 4.0)]
    layers: f64,
    /// Clear water above the bed (m).
    #[arg(long, default_value_t = 0.04)]
    depth: f64,
    /// Beds (grain seeds) to run, from the scenario's seed on.
    #[arg(long, default_value_t = 1)]
    seeds: u64,
    /// The spheres' rolling friction μ_r instead of the scenario's (contact.rolling_friction_3d).
    #[arg(long)]
    rolling_friction: Option<f64>,
    /// Beds run at once (each on one thread).
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Write the runs as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// 3 only: the check needs a bed periodic along the flow, which the 2D DEM does not have.
    #[arg(long, default_value_t = 3)]
    dimensions: u8,
}

/// Options of `dumpsim calibrate repose`.
#[derive(Debug, Args)]
pub struct ReposeArgs {
    /// Scenario whose grains and contact law are used; default the embedded one.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Rolling friction values μ_r, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0,0.05,0.1,0.2,0.3")]
    rolling_friction: Vec<f64>,
    /// Grain seeds per value (the angle is given as mean ± sd over them).
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Grains in the heap.
    #[arg(long, default_value_t = 400)]
    grains: usize,
    /// Runs at once.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Draw the heap of each value's first seed into this folder (heap-mur0p25.svg/.png for μ_r = 0.25).
    #[arg(long)]
    figures: Option<PathBuf>,
    /// Write every run's heap as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// 2 (disks through a hopper, the calibration of the default μ_r) or 3 (spheres rained from a
    /// square column into a cone, docs/model.md §6; `--grains` defaults to 1500 there, `--figures`
    /// does not apply).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
    dimensions: u8,
}

fn draw_heap(dir: &std::path::Path, mu_r: f64, s: &dumpsim::scenario::Scenario, run: &ReposeRun) {
    if let Err(e) = std::fs::create_dir_all(dir) {
        tracing::warn!("cannot create {}: {e}", dir.display());
        return;
    }
    let c = s.barge.center;
    let snap = Snapshot {
        time: run.time,
        grains: &run.grains,
        arrows: &[],
        speed: None,
        window: (c - 0.15, c + 0.15, 0.0, 0.08),
        depth: s.water.depth,
    };
    let stem = dir.join(format!("heap-mur{}", format!("{mu_r}").replace('.', "p")));
    match dumpsim::report::snapshot(&snap, &stem) {
        Ok(files) => files
            .iter()
            .for_each(|f| println!("figure written to {}", f.display())),
        Err(e) => tracing::warn!("heap figure not written: {e}"),
    }
}

pub fn calibrate(what: CalibrateWhat) -> anyhow::Result<()> {
    let args = match what {
        CalibrateWhat::Repose(args) => args,
        CalibrateWhat::Shields(args) => return shields(&args),
    };
    let base = load_scenario(args.scenario.as_ref(), &Default::default())?;
    anyhow::ensure!(
        !args.rolling_friction.is_empty(),
        "--rolling-friction needs at least one value"
    );
    anyhow::ensure!(args.seeds >= 1, "--seeds must be at least 1");
    for &m in &args.rolling_friction {
        anyhow::ensure!(
            m.is_finite() && m >= 0.0,
            "--rolling-friction {m}: each value must be finite and >= 0"
        );
    }
    if args.dimensions == 3 {
        return calibrate3(&base, &args);
    }
    let setup = ReposeSetup {
        grains: args.grains,
        ..ReposeSetup::default()
    };
    let mut runs = vec![];
    for &m in &args.rolling_friction {
        for k in 0..args.seeds {
            let s = repose_scenario(&base, &setup, m, base.grains.seed + k);
            s.validate()
                .with_context(|| format!("heap test for mu_r = {m}, seed {}", s.grains.seed))?;
            runs.push((m, s));
        }
    }
    let pb = bar(args.quiet);
    pb.set_length(runs.len() as u64);
    pb.set_position(0);
    pb.set_prefix("heaps");
    let results = parallel(&runs, args.jobs, &pb, |(_, s)| run_repose(s))?;
    pb.finish_and_clear();
    println!(
        "dumpsim calibrate repose — {} grains rained under water through a {:.0} mm opening from {:.0} cm; {} seeds each",
        setup.grains,
        setup.opening * 1e3,
        setup.drop * 1e2,
        args.seeds
    );
    print_header();
    let mut json = vec![];
    for &m in &args.rolling_friction {
        let mut angles = vec![];
        let mut each = vec![];
        let mut rested = 0;
        for ((mu, s), r) in runs.iter().zip(&results) {
            if *mu != m {
                continue;
            }
            let run = match r {
                Ok(run) => run,
                Err(e) => anyhow::bail!("heap test mu_r = {m}, seed {}: {e}", s.grains.seed),
            };
            let heap: Option<Heap> = run.heap;
            rested += run.rested as usize;
            if let (Some(dir), true) = (&args.figures, each.is_empty()) {
                draw_heap(dir, m, s, run);
            }
            match heap {
                Some(h) => {
                    angles.push(h.angle_deg);
                    each.push(format!("{:.1}", h.angle_deg));
                }
                None => each.push("no heap".into()),
            }
            json.push(serde_json::json!({
                "rolling_friction": m, "seed": s.grains.seed, "heap": heap,
                "rested": run.rested, "time_s": run.time,
            }));
        }
        print_row(m, &angles, &each, rested, args.seeds);
    }
    write_json(args.json.as_ref(), &json)
}

/// `calibrate repose --dimensions 3`: the cone of spheres for each μ_r and seed.
fn calibrate3(base: &dumpsim::scenario::Scenario, args: &ReposeArgs) -> anyhow::Result<()> {
    use dumpsim::scenario::repose3::{run_repose3, Repose3Setup};
    anyhow::ensure!(
        args.figures.is_none(),
        "--figures applies to the 2D heap only"
    );
    let grains = if args.grains == 400 {
        1500
    } else {
        args.grains
    };
    anyhow::ensure!(grains >= 100, "--grains must be at least 100 for a cone");
    let setup = Repose3Setup {
        grains,
        column: 0.04,
        ..Repose3Setup::default()
    };
    let runs: Vec<(f64, u64)> = args
        .rolling_friction
        .iter()
        .flat_map(|&m| (0..args.seeds).map(move |k| (m, k)))
        .collect();
    let pb = bar(args.quiet);
    pb.set_length(runs.len() as u64);
    pb.set_position(0);
    pb.set_prefix("cones");
    let results = parallel(&runs, args.jobs, &pb, |&(m, k)| {
        run_repose3(
            base,
            &setup,
            m,
            base.grains.seed + k,
            dumpsim::work::serial(),
        )
    })?;
    pb.finish_and_clear();
    println!(
        "dumpsim calibrate repose --dimensions 3 — {} spheres rained under water from a {:.0} mm square column {:.0} cm above the floor; {} seeds each",
        setup.grains,
        setup.column * 1e3,
        setup.drop * 1e2,
        args.seeds
    );
    print_header();
    let mut json = vec![];
    for &m in &args.rolling_friction {
        let (mut angles, mut each, mut rested) = (vec![], vec![], 0);
        for (&(mu, k), r) in runs.iter().zip(&results) {
            if mu != m {
                continue;
            }
            let run = r.as_ref().map_err(|e| {
                anyhow::anyhow!("cone mu_r = {m}, seed {}: {e}", base.grains.seed + k)
            })?;
            rested += run.rested as usize;
            match run.heap {
                Some((a, _)) => {
                    angles.push(a);
                    each.push(format!("{a:.1}"));
                }
                None => each.push("no heap".into()),
            }
            json.push(serde_json::json!({
                "dimensions": 3, "rolling_friction": m, "seed": base.grains.seed + k,
                "angle_deg": run.heap.map(|h| h.0), "height_m": run.heap.map(|h| h.1),
                "rested": run.rested, "time_s": run.time,
            }));
        }
        print_row(m, &angles, &each, rested, args.seeds);
    }
    write_json(args.json.as_ref(), &json)
}

/// The table's header, with the band of natural sand.
fn print_header() {
    let (lo, hi) = NATURAL_SAND_REPOSE_DEG;
    println!("coarse natural sand of 2-4 mm under water: {lo:.0}-{hi:.0} degrees");
    println!(
        "{:>8} | {:>16} | {:>28} | {:>9}",
        "mu_r", "angle (deg)", "each seed (deg)", "at rest"
    );
}

/// One μ_r's row: mean ± sd of the angles (starred inside the natural-sand band), each seed's, and
/// how many runs came to rest.
fn print_row(m: f64, angles: &[f64], each: &[String], rested: usize, seeds: u64) {
    let (lo, hi) = NATURAL_SAND_REPOSE_DEG;
    let (mean, sd) = mean_sd(angles);
    let mark = if mean >= lo && mean <= hi { " *" } else { "" };
    let angle = if angles.is_empty() {
        "no heap".to_string()
    } else {
        format!("{mean:.1} ± {sd:.1}")
    };
    println!(
        "{:>8} | {angle:>14}{mark:2} | {:>28} | {:>4}/{:<4}",
        m,
        each.join(" "),
        rested,
        seeds
    );
}

/// Writes every run as JSON to `path`, if given.
fn write_json(path: Option<&PathBuf>, json: &[serde_json::Value]) -> anyhow::Result<()> {
    if let Some(p) = path {
        std::fs::write(p, serde_json::to_string_pretty(json)?)
            .with_context(|| format!("cannot write {}", p.display()))?;
        println!("runs written to {}", p.display());
    }
    Ok(())
}

/// `calibrate shields`: the bed's response at each Shields number, and θ_c by the reference
/// transport, against Soulsby & Whitehouse.
fn shields(args: &ShieldsArgs) -> anyhow::Result<()> {
    use dumpsim::scenario::shields::{
        run_level, settle_bed, summarize, wong_parker, ShieldsSetup, REFERENCE_TRANSPORT,
    };
    anyhow::ensure!(
        args.dimensions == 3,
        "calibrate shields runs in 3D only (--dimensions 3): it needs a bed periodic along the flow, and the 2D DEM has no periodic axis"
    );
    anyhow::ensure!(args.seeds >= 1, "--seeds must be at least 1");
    let base = load_scenario(args.scenario.as_ref(), &Default::default())?;
    let setup = ShieldsSetup {
        patch: args.patch,
        layers: args.layers,
        depth: args.depth,
        levels: args.levels.clone(),
        hold: args.hold,
        rolling_friction: args.rolling_friction,
        ..ShieldsSetup::default()
    };
    let seeds: Vec<u64> = (0..args.seeds).map(|k| base.grains.seed + k).collect();
    let pb = bar(args.quiet);
    pb.set_length(seeds.len() as u64);
    pb.set_position(0);
    pb.set_prefix("beds");
    let beds = parallel(&seeds, args.jobs, &pb, |&seed| {
        settle_bed(&base, &setup, seed, dumpsim::work::serial())
    })?;
    let beds = seeds
        .iter()
        .zip(beds)
        .map(|(seed, b)| b.map_err(|e| anyhow::anyhow!("bed of seed {seed}: {e}")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    // Every level of every bed is a run of its own, from a fresh copy of the settled bed.
    let runs: Vec<(usize, f64)> = (0..beds.len())
        .flat_map(|b| setup.levels.iter().map(move |&t| (b, t)))
        .collect();
    pb.set_length(runs.len() as u64);
    pb.set_position(0);
    pb.set_prefix("levels");
    let results = parallel(&runs, args.jobs, &pb, |&(b, theta)| {
        run_level(&beds[b], &setup, theta, dumpsim::work::serial())
    })?;
    pb.finish_and_clear();
    let mut per_bed: Vec<Vec<_>> = beds.iter().map(|_| vec![]).collect();
    for (&(b, theta), r) in runs.iter().zip(results) {
        let level =
            r.map_err(|e| anyhow::anyhow!("bed of seed {}, theta {theta}: {e}", seeds[b]))?;
        per_bed[b].push(level);
    }
    println!(
        "dumpsim calibrate shields — a bed of {} diameters on a {:.0} mm patch (periodic along the flow), {:.0} mm of water to a free-slip lid, mixing-length flow; each level held {} s on a fresh copy of the settled bed",
        setup.layers,
        setup.patch * 1e3,
        setup.depth * 1e3,
        setup.hold
    );
    let mut json = vec![];
    let mut found = vec![];
    for ((seed, bed), levels) in seeds.iter().zip(&beds).zip(per_bed) {
        let run = summarize(bed, levels);
        println!(
            "seed {seed}: {} spheres of d = {:.2} mm, packing {:.3}, bed top {:.1} mm; D* = {:.1}, Soulsby & Whitehouse theta_c = {:.4}",
            run.grains,
            run.diameter * 1e3,
            run.packing,
            run.bed_top * 1e3,
            run.d_star,
            run.soulsby_whitehouse
        );
        println!(
            "{:>7} | {:>8} | {:>8} | {:>10} | {:>10} | {:>10} | {:>7} | {:>8}",
            "theta", "tau_b Pa", "u* cm/s", "q*", "W*", "Wong-Parker", "moving", "u(1d)/u*"
        );
        for l in &run.levels {
            println!(
                "{:>7.3} | {:>8.3} | {:>8.2} | {:>10.3e} | {:>10.3e} | {:>10.3e} | {:>6.1}% | {:>8.2}",
                l.theta,
                l.tau_b,
                l.u_star * 1e2,
                l.q_star,
                l.w_star,
                wong_parker(l.theta),
                l.moving * 1e2,
                l.u_at_one_d
            );
        }
        match run.theta_c {
            Some(t) => {
                println!("theta_c (W* = {REFERENCE_TRANSPORT}): {t:.4}");
                found.push(t);
            }
            None => println!(
                "theta_c: W* does not cross {REFERENCE_TRANSPORT} between the levels; widen --levels"
            ),
        }
        json.push(serde_json::json!({ "seed": seed, "run": run }));
    }
    if found.len() > 1 {
        let (m, sd) = mean_sd(&found);
        println!("theta_c over {} beds: {m:.4} ± {sd:.4}", found.len());
    }
    write_json(args.json.as_ref(), &json)
}
