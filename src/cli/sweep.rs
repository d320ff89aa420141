//! `dumpsim sweep`: the dump over a list of water depths, beside the paper's Table 1, and
//! optionally over loads (`--loads`: the grain count times each factor, the barge walls raised to
//! hold the load) and fluid cell sizes (`--cell-sizes`: the smoothing kernel keeps its width in
//! grain diameters, docs/model.md §2.1).
//!
//! Writes `sweep.json` (every run), `sweep-table.json` (per case — depth, load, cell size — the mean
//! and the sample standard deviation, n − 1, of each width over the seeds, in m, at full
//! precision: the printed table) and `deposit-profiles.svg/.png`.

use crate::cli::common::{bar, load_scenario, utc_stamp, WallClock};
use crate::cli::jobs::parallel;
use anyhow::Context;
use clap::Args;
use dumpsim::analysis::mean_sd;
use dumpsim::cosim::driver::{run_coupled, Clock, CoupledOutcome, Quiet};
use dumpsim::report::ProfilePanel;
use dumpsim::scenario::barge::EndReason;
use std::path::PathBuf;

/// Options of `dumpsim sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Scenario file; default the embedded paper case. Only the water depth changes between runs.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Water depths (m), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0.10,0.30,0.50")]
    depths: Vec<f64>,
    /// Load factors, comma-separated: the scenario's grain count times each (the load per unit
    /// barge length scales with it; the barge walls are raised where the load needs it).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    loads: Vec<f64>,
    /// Fluid cell sizes (m), comma-separated; default the scenario's. The smoothing kernel keeps
    /// its width in grain diameters.
    #[arg(long, value_delimiter = ',')]
    cell_sizes: Vec<f64>,
    /// 3D only: tank lengths along the barge (m), comma-separated; default the scenario's
    /// `tank.length`. A spanning barge's load grows with the length (the same load per metre).
    #[arg(long, value_delimiter = ',')]
    lengths: Vec<f64>,
    #[command(flatten)]
    overrides: crate::cli::common::Overrides,
    /// Grain seeds per case (the scenario's seed and the next ones): one seed is one sample of a
    /// chaotic flow, so widths are given as mean ± standard deviation over them.
    #[arg(long, default_value_t = 4)]
    seeds: u64,
    /// Runs at once (each is single-threaded and independent; results do not depend on it).
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Output folder; default `runs/sweep-<UTC time>`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// 3D: run every case in 2D too (the same scenario with `dimensions = 2`: the same load per
    /// unit barge length, the 2D μ_r), printed and drawn beside the 3D one.
    #[arg(long)]
    beside_2d: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// One case of a sweep: everything but the seed.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Case {
    depth: f64,
    load: f64,
    cell: f64,
    /// The tank's length in y (3D; 0 in 2D).
    length: f64,
    /// 2 or 3.
    dims: u8,
}

impl Case {
    fn of(s: &dumpsim::scenario::Scenario, load: f64) -> Self {
        Self {
            depth: s.water.depth,
            load,
            cell: s.fluid.cell_size,
            length: if s.dimensions == 3 {
                s.tank.length
            } else {
                0.0
            },
            dims: s.dimensions,
        }
    }

    /// The label of the case in the figure and the run names: the depth, and the load, the cell
    /// size and the tank's length where they are swept (the dimension when both are run).
    fn label(&self, loads: bool, cells: bool, lengths: bool) -> String {
        let mut l = format!("h = {:.0} cm", self.depth * 100.0);
        if loads {
            l += &format!(", {}× load", self.load);
        }
        if cells {
            l += &format!(", {} mm cells", self.cell * 1e3);
        }
        if lengths && self.dims == 2 {
            l += ", 2D";
        } else if lengths {
            l += &format!(", 3D, L_y = {} cm", self.length * 100.0);
        }
        l
    }
}

/// What the sweep reads of a run, 2D or 3D, and the run's record for `sweep.json`.
struct Run {
    /// The profile across the barge (in 3D averaged along y).
    deposit: dumpsim::analysis::Deposit,
    ended_by: EndReason,
    simulated_time: f64,
    resting_99: Option<f64>,
    front_speed: Option<f64>,
    spheres: Option<usize>,
}

impl Run {
    fn from_2d(o: &CoupledOutcome) -> Self {
        Self {
            deposit: o.dump.deposit.clone(),
            ended_by: o.dump.ended_by,
            simulated_time: o.dump.simulated_time,
            resting_99: o.dump.resting_99,
            front_speed: o.dump.front_speed,
            spheres: None,
        }
    }

    fn from_3d(o: &dumpsim::cosim::dump3::Dump3Outcome) -> Self {
        Self {
            deposit: o.deposit.profile.clone(),
            ended_by: o.ended_by,
            simulated_time: o.simulated_time,
            resting_99: o.resting_99,
            front_speed: o.front_speed,
            spheres: Some(o.spheres),
        }
    }
}

pub fn sweep(args: SweepArgs) -> anyhow::Result<()> {
    let base = load_scenario(args.scenario.as_ref(), &args.overrides)?;
    anyhow::ensure!(
        base.dimensions == 3 || args.lengths.is_empty(),
        "--lengths sweeps the tank's length of a 3D scenario: give --dimensions 3 (or a scenario with dimensions = 3)"
    );
    anyhow::ensure!(
        base.dimensions == 3 || !args.beside_2d,
        "--beside-2d runs a 3D sweep's cases in 2D too: give --dimensions 3 (or a scenario with dimensions = 3)"
    );
    anyhow::ensure!(
        args.lengths.iter().all(|c| c.is_finite() && *c > 0.0),
        "--lengths takes positive lengths in m, e.g. 0.0125,0.025,0.05"
    );
    let lengths = if args.lengths.is_empty() {
        vec![base.tank.length]
    } else {
        args.lengths.clone()
    };
    // Beside 2D, the label says which is which (as the length column of the table does).
    let sweeps_lengths = lengths.len() > 1 || args.beside_2d;
    anyhow::ensure!(!args.depths.is_empty(), "--depths needs at least one depth");
    anyhow::ensure!(args.seeds >= 1, "--seeds must be at least 1");
    anyhow::ensure!(
        !args.loads.is_empty() && args.loads.iter().all(|f| f.is_finite() && *f > 0.0),
        "--loads takes positive factors, e.g. 0.5,1,2,4"
    );
    anyhow::ensure!(
        args.cell_sizes.iter().all(|c| c.is_finite() && *c > 0.0),
        "--cell-sizes takes positive sizes in m, e.g. 0.005,0.0035,0.0025"
    );
    let cells = if args.cell_sizes.is_empty() {
        vec![base.fluid.cell_size]
    } else {
        args.cell_sizes.clone()
    };
    let (sweeps_loads, sweeps_cells) = (args.loads.len() > 1, cells.len() > 1);
    let mut scenarios = vec![];
    let mut cases: Vec<Case> = vec![];
    for &d in &args.depths {
        for &f in &args.loads {
            for (&c, &len) in cells
                .iter()
                .flat_map(|c| lengths.iter().map(move |l| (c, l)))
            {
                let mut s0 = base.clone();
                s0.water.depth = d;
                s0.fluid.cell_size = c;
                s0.tank.length = len;
                s0.grains.count = ((base.grains.count as f64 * f).round() as usize).max(1);
                dumpsim::scenario::barge::raise_walls_for_load(&mut s0);
                let mut both = vec![s0.clone()];
                if args.beside_2d && len == lengths[0] {
                    let mut flat = s0.clone();
                    flat.dimensions = 2;
                    dumpsim::scenario::barge::raise_walls_for_load(&mut flat);
                    both.push(flat);
                }
                for s0 in both {
                    let case = Case::of(&s0, f);
                    cases.push(case);
                    for k in 0..args.seeds {
                        let mut s = s0.clone();
                        s.grains.seed = base.grains.seed + k;
                        s.name = format!(
                            "{}-{}-seed{}",
                            base.name,
                            case.label(sweeps_loads, sweeps_cells, sweeps_lengths)
                                .replace([' ', ',', '='], "")
                                .replace('×', "x"),
                            s.grains.seed
                        );
                        s.validate().with_context(|| {
                            case.label(sweeps_loads, sweeps_cells, sweeps_lengths)
                        })?;
                        scenarios.push((case, s));
                    }
                }
            }
        }
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("sweep-{}", utc_stamp())));
    std::fs::create_dir_all(&out)
        .with_context(|| format!("cannot create output folder {}", out.display()))?;
    let pb = bar(args.quiet);
    pb.set_length(scenarios.len() as u64);
    pb.set_position(0);
    pb.set_prefix("sweep");
    let results = parallel(&scenarios, args.jobs, &pb, |(_, s)| {
        let mut clock = WallClock::start();
        if s.dimensions == 3 {
            let one = dumpsim::threads::workers(Some(1))?;
            dumpsim::cosim::dump3::run_dump3(
                s,
                one,
                &mut dumpsim::cosim::driver::Quiet,
                &mut dumpsim::cosim::driver::NoClock,
            )
            .map(|o| (Run::from_3d(&o), serde_json::to_value(&o), clock.now()))
            .map_err(anyhow::Error::from)
        } else {
            run_coupled(s, &mut Quiet, &mut clock)
                .map(|o| {
                    (
                        Run::from_2d(&o),
                        serde_json::to_value(&o.dump.deposit),
                        clock.now(),
                    )
                })
                .map_err(anyhow::Error::from)
        }
    })?;
    pb.finish_and_clear();
    let mut rows = vec![];
    for ((case, s), r) in scenarios.iter().zip(results) {
        let (o, record, wall) = r.with_context(|| {
            format!(
                "run {}, seed {}",
                case.label(sweeps_loads, sweeps_cells, sweeps_lengths),
                s.grains.seed
            )
        })?;
        rows.push((*case, s.grains.seed, o, wall, s.grains.count, record?));
    }
    println!(
        "dumpsim sweep — {}, coupling {:?}, {} exchange, {} grains × load, {} m cells unless given, one parameter set for every case, {} seeds (mean ± sd)",
        if base.dimensions == 3 {
            format!("3D (spheres; {} grains per {} m of barge), tank {} m long in y unless given", base.grains.count, base.fluid.slab_thickness, base.tank.length)
        } else {
            "2D".to_string()
        },
        base.coupling.mode,
        dumpsim::scenario::Choice::name(base.coupling.exchange),
        base.grains.count,
        base.fluid.cell_size,
        args.seeds
    );
    println!(
        "{:>7} {:>5} {:>7} {:>7} | {:>15} {:>15} {:>15} | {:>11} {:>9} | {:>6} {:>13} {:>13} {:>7}",
        "depth",
        "load",
        "cell",
        "L_y",
        "extent",
        "span95",
        "span1d",
        "paper comp.",
        "measured",
        "rest",
        "t_rest",
        "t_99%",
        "wall"
    );
    let mut json = vec![];
    let mut table = vec![];
    let mut panels = vec![];
    for case in &cases {
        let d = case.depth;
        let runs: Vec<_> = rows.iter().filter(|r| r.0 == *case).collect();
        let grains = runs.first().map_or(0, |r| r.4);
        let stat = |f: &dyn Fn(&Run) -> f64| {
            mean_sd(&runs.iter().map(|r| f(&r.2) * 100.0).collect::<Vec<_>>())
        };
        let ext = stat(&|o| o.deposit.widths.extent);
        let s95 = stat(&|o| o.deposit.widths.span95);
        let s1d = stat(&|o| o.deposit.widths.span1d);
        let rested: Vec<f64> = runs
            .iter()
            .filter(|r| r.2.ended_by == EndReason::Rest)
            .map(|r| r.2.simulated_time)
            .collect();
        let (tr, trsd) = mean_sd(&rested);
        let settled: Vec<f64> = runs.iter().filter_map(|r| r.2.resting_99).collect();
        let (t99, t99sd) = mean_sd(&settled);
        let paper = dumpsim::analysis::table1_row(d);
        let comp = paper.map_or("-".to_string(), |p| format!("{:.2} cm", p.1 * 100.0));
        let meas = paper
            .and_then(|p| p.2)
            .map_or("-".to_string(), |m| format!("~{:.0} cm", m * 100.0));
        let pm = |(m, s): (f64, f64)| format!("{m:6.2} ± {s:5.2}");
        let wall: f64 = runs.iter().map(|r| r.3).sum();
        println!(
            "{:>5.0}cm {:>4}× {:>5.1}mm {:>7} | {:>15} {:>15} {:>15} | {:>11} {:>9} | {:>2}/{:<3} {:>13} {:>13} {:>5.0} s",
            d * 100.0,
            case.load,
            case.cell * 1e3,
            if case.dims == 3 {
                format!("{:.2}cm", case.length * 100.0)
            } else {
                "2D".to_string()
            },
            pm(ext),
            pm(s95),
            pm(s1d),
            comp,
            meas,
            rested.len(),
            runs.len(),
            if rested.is_empty() {
                "-".to_string()
            } else {
                format!("{tr:.2} ± {trsd:.2} s")
            },
            match settled.len() {
                0 => "-".to_string(),
                k if k < runs.len() => format!("{k}/{}: {t99:.2} s", runs.len()),
                _ => format!("{t99:.2} ± {t99sd:.2} s"),
            },
            wall
        );
        let cm = |(m, sd): (f64, f64)| serde_json::json!({ "mean": m / 100.0, "sd": sd / 100.0 });
        table.push(serde_json::json!({
            "depth_m": d, "load_factor": case.load, "grains": grains, "cell_size_m": case.cell,
            "dimensions": case.dims, "tank_length_m": (case.dims == 3).then_some(case.length),
            "runs": runs.len(), "at_rest": rested.len(),
            "extent_m": cm(ext), "span95_m": cm(s95), "span1d_m": cm(s1d),
            "time_to_rest_s": (!rested.is_empty()).then(|| serde_json::json!({ "mean": tr, "sd": trsd })),
            "resting_99_s": (!settled.is_empty()).then(|| serde_json::json!({ "mean": t99, "sd": t99sd })),
            "paper_computed_m": paper.map(|p| p.1), "paper_measured_m": paper.and_then(|p| p.2),
        }));
        for (_, seed, o, wall, n, record) in &runs {
            json.push(serde_json::json!({
                "depth_m": d, "load_factor": case.load, "grains": n, "cell_size_m": case.cell, "seed": seed, "widths_m": o.deposit.widths,
                "dimensions": case.dims, "tank_length_m": (case.dims == 3).then_some(case.length), "spheres": o.spheres,
                "max_thickness_m": o.deposit.max_thickness,
                "paper_computed_m": paper.map(|p| p.1), "paper_measured_m": paper.and_then(|p| p.2),
                "simulated_time_s": o.simulated_time, "ended_by": o.ended_by, "wall_time_s": wall,
                "resting_99_s": o.resting_99,
                "front_speed_m_per_s": o.front_speed,
                if case.dims == 3 { "outcome" } else { "deposit" }: record,
            }));
        }
        panels.push(ProfilePanel {
            label: case.label(sweeps_loads, sweeps_cells, sweeps_lengths),
            deposits: runs.iter().map(|r| &r.2.deposit).collect(),
            marks: paper
                .map(|p| {
                    let mut m = vec![("paper computed".to_string(), p.1)];
                    if let Some(x) = p.2 {
                        m.push(("measured".to_string(), x));
                    }
                    m
                })
                .unwrap_or_default(),
        });
    }
    let path = out.join("sweep.json");
    std::fs::write(&path, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    println!("every run written to {}", path.display());
    let path = out.join("sweep-table.json");
    std::fs::write(&path, serde_json::to_string_pretty(&table)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    println!(
        "the table (mean and sample standard deviation per case) written to {}",
        path.display()
    );
    match dumpsim::report::deposit_panels(
        &panels,
        base.barge.center,
        &format!("{:?} coupling", base.coupling.mode),
        &out.join("deposit-profiles"),
    ) {
        Ok(files) => files
            .iter()
            .for_each(|f| println!("figure written to {}", f.display())),
        Err(e) => tracing::warn!("deposit profile figure not written: {e}"),
    }
    Ok(())
}
