//! `dumpsim bench`: throughput figures to compare with the anchors of bench/.

mod dem;
mod dump;
mod fluid;
mod record;
mod transport;

use clap::Subcommand;
use dumpsim::cosim::topics::Topic;
use dumpsim::coupling::FluidInput;
use std::time::Instant;

/// Which benchmark.
#[derive(Debug, Subcommand)]
pub enum BenchWhich {
    /// Dense hexagonal bed (the LAMMPS anchor of bench/): particle-steps per second, for
    /// each thread count asked (one thread is the figure to hold against LAMMPS on one rank).
    Dem {
        /// Thread counts, comma-separated; each runs the same bed from the start.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        threads: Vec<usize>,
        /// Lattice cells along x (LAMMPS `nx`).
        #[arg(long, default_value_t = 200)]
        nx: usize,
        /// Lattice cells along z (LAMMPS `ny`).
        #[arg(long, default_value_t = 100)]
        ny: usize,
        /// Steps per timed segment (LAMMPS runs 3000).
        #[arg(long, default_value_t = 3000)]
        steps: u64,
        /// Number of timed segments (LAMMPS runs 2).
        #[arg(long, default_value_t = 2)]
        segments: usize,
        /// 2 (disks, `bench/lammps_bed2d.in`) or 3 (spheres, `bench/lammps_bed3d.in`: an fcc bed
        /// of `--cells` cells; `--nx`/`--ny` then do not apply).
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
        dimensions: u8,
        /// fcc cells of the 3D bed, as NXxNYxNZ (LAMMPS `nx`, `ny`, `nz`).
        #[arg(long, default_value = "22x22x21")]
        cells: String,
    },
    /// The default barge dump (coupled, in process): wall time, real-time factor, DEM/fluid/coupling
    /// split; with `--nodes`, as two node processes (`dumpsim run`), with the time of the exchange.
    Dump {
        /// Water depths (m), comma-separated (default: the scenario's).
        #[arg(long, value_delimiter = ',')]
        depths: Vec<f64>,
        /// Scenario (default: the embedded default), e.g. recordings/large-10k.toml.
        #[arg(long)]
        scenario: Option<std::path::PathBuf>,
        /// Run the DEM and the fluid as two node processes over DDS (run it in a network namespace)
        /// and split the wall time into DEM, fluid, exchange, fill and other (start-up, discovery).
        #[arg(long)]
        nodes: bool,
        #[command(flatten)]
        overrides: crate::cli::common::Overrides,
        /// Threads of the solvers (default: every core).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Lockstep round trip over DDS (grain states out, fluid samples back) and the default dump's wall
    /// time as two node processes against one process. Run it inside a network namespace.
    Transport {
        /// Grain counts, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "300,10000,100000")]
        grains: Vec<usize>,
        /// Round trips per grain count.
        #[arg(long, default_value_t = 200)]
        rounds: usize,
        /// Skip the whole-dump comparison.
        #[arg(long)]
        no_dump: bool,
    },
    /// The recorder's cost: the default dump as two node processes without the recorder node,
    /// with it but no checkpoints, and with it and a checkpoint every `--checkpoint-every` steps
    /// (one after the other, `--repeat` times), the recordings' sizes, and replay throughput
    /// (decode only, and decode + Rerun .rrd) in MB/s of MCAP. Run it inside a network namespace.
    Record {
        /// Rounds of the three runs.
        #[arg(long, default_value_t = 1)]
        repeat: usize,
        /// Scenario (default: the embedded default).
        #[arg(long)]
        scenario: Option<std::path::PathBuf>,
        /// Checkpoint interval of the third run (coupling steps; `dumpsim run`'s default).
        #[arg(long, default_value_t = 100)]
        checkpoint_every: u64,
    },
    /// Lid-driven cavity at Re = 1000, lid CFL 0.5 (the OpenFOAM anchor; the square on one thread, the cube on `--threads`): cell-steps per second.
    Fluid {
        /// Cells per side.
        #[arg(long, default_value_t = 256)]
        cells: usize,
        /// Steps (the OpenFOAM script runs 200).
        #[arg(long, default_value_t = 200)]
        steps: u64,
        /// Relative residual of the pressure solve.
        #[arg(long, default_value_t = 1e-8)]
        tolerance: f64,
        /// Also time the tank grid of the default dump at these water depths (m, comma-separated),
        /// under the dump's own flow: the coupled dump is run to `--at`, then the fluid is stepped
        /// alone with the grains' forcing of that moment held. Each tank is timed at `--tolerance`
        /// and at the scenario's tolerance, each time taking turns with `--steps` steps of the
        /// cavity solved to the same tolerance, so that the ratio compares the same solve on the
        /// two grids under the same speed of the machine.
        #[arg(long, value_delimiter = ',')]
        tank: Vec<f64>,
        /// Time after the release at which the tank's flow is taken (s).
        #[arg(long, default_value_t = 0.3)]
        at: f64,
        /// Coupling intervals timed on each tank.
        #[arg(long, default_value_t = 100)]
        intervals: u64,
        /// 2 (the square cavity) or 3 (the cube, N³ cells; `--tank` then does not apply).
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
        dimensions: u8,
        /// Thread counts of the 3D cube, comma-separated; each runs the cube from the start and
        /// prints its state digest, which does not depend on the count (the 2D cavity runs on one).
        #[arg(long, value_delimiter = ',', default_value = "1")]
        threads: Vec<usize>,
    },
}

/// UDP datagrams received and dropped because a socket's receive buffer was full, from the
/// `Udp:` lines of `/proc/net/snmp` (counters of the network namespace, since its creation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct UdpCounters {
    received: u64,
    dropped_full_buffer: u64,
}

impl UdpCounters {
    /// This namespace's counters now, where /proc is available.
    fn now() -> Option<Self> {
        Self::parse(&std::fs::read_to_string("/proc/net/snmp").ok()?)
    }

    /// From the text of `/proc/net/snmp`: a `Udp:` line of names, then one of values.
    fn parse(snmp: &str) -> Option<Self> {
        let mut udp = snmp.lines().filter(|l| l.starts_with("Udp:"));
        let (names, values) = (udp.next()?, udp.next()?);
        let field = |name: &str| -> Option<u64> {
            let i = names.split_whitespace().position(|n| n == name)?;
            values.split_whitespace().nth(i)?.parse().ok()
        };
        Some(Self {
            received: field("InDatagrams")?,
            dropped_full_buffer: field("RcvbufErrors")?,
        })
    }

    /// What changed from `before` to `now`, as a clause for the bench's lines.
    fn change(before: Option<Self>, now: Option<Self>) -> String {
        match (before, now) {
            (Some(b), Some(n)) => format!(
                "{} datagrams received, {} dropped for a full receive buffer",
                n.received.saturating_sub(b.received),
                n.dropped_full_buffer.saturating_sub(b.dropped_full_buffer)
            ),
            _ => "datagram counters unavailable".into(),
        }
    }
}

/// The datagram clause from `before` to now.
fn udp_since(before: Option<UdpCounters>) -> String {
    UdpCounters::change(before, UdpCounters::now())
}

/// Peak resident memory of this process (VmHWM, bytes), where /proc is available.
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

pub fn bench(which: BenchWhich) -> anyhow::Result<()> {
    match which {
        BenchWhich::Dem {
            threads,
            nx,
            ny,
            steps,
            segments,
            dimensions,
            cells,
        } => {
            if dimensions == 3 {
                let n = dem::parse_cells(&cells)?;
                for t in threads {
                    dem::bench_dem3(n, steps, segments, t)?;
                }
                return Ok(());
            }
            for t in threads {
                dem::bench_dem(nx, ny, steps, segments, t)?;
            }
            Ok(())
        }
        BenchWhich::Dump {
            depths,
            scenario,
            nodes,
            overrides,
            threads,
        } => {
            let s = crate::cli::common::load_scenario(scenario.as_ref(), &overrides)?;
            let depths = if depths.is_empty() {
                vec![s.water.depth]
            } else {
                depths
            };
            if s.dimensions == 3 && !nodes {
                return dump::bench_dump3(&s, &depths, threads);
            }
            if nodes {
                dump::bench_dump_nodes(&s, &depths, threads)
            } else {
                dump::bench_dump(&s, &depths, threads)
            }
        }
        BenchWhich::Transport {
            grains,
            rounds,
            no_dump,
        } => transport::bench_transport(&grains, rounds, no_dump),
        BenchWhich::Record {
            repeat,
            scenario,
            checkpoint_every,
        } => record::bench_record(repeat, scenario, checkpoint_every),
        BenchWhich::Fluid {
            cells,
            steps,
            tolerance,
            tank,
            at,
            intervals,
            dimensions,
            threads,
        } => {
            if dimensions == 3 {
                anyhow::ensure!(tank.is_empty(), "--tank applies to 2D only");
                for t in threads {
                    fluid::bench_fluid3(cells, steps, t)?;
                }
                return Ok(());
            }
            anyhow::ensure!(
                threads == [1],
                "--threads applies to --dimensions 3 only (the 2D cavity runs on one thread)"
            );
            fluid::bench_fluid(cells, steps, tolerance)?;
            for depth in tank {
                fluid::bench_tank(depth, at, intervals, cells, steps, tolerance)?;
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::UdpCounters;

    /// The `Udp:` lines as Linux 6 prints them (names, then values), with `UdpLite:` after.
    const SNMP: &str = "Ip: Forwarding DefaultTTL\nIp: 1 64\n\
        Udp: InDatagrams NoPorts InErrors OutDatagrams RcvbufErrors SndbufErrors InCsumErrors IgnoredMulti MemErrors\n\
        Udp: 431502 170 148411 580077 148405 0 0 0 0\n\
        UdpLite: InDatagrams NoPorts InErrors OutDatagrams RcvbufErrors SndbufErrors InCsumErrors IgnoredMulti MemErrors\n\
        UdpLite: 7 0 0 0 9 0 0 0 0\n";

    #[test]
    fn datagram_counters_are_read_by_name_from_the_udp_lines() {
        let c = UdpCounters::parse(SNMP).expect("counters");
        assert_eq!(
            c,
            UdpCounters {
                received: 431_502,
                dropped_full_buffer: 148_405
            }
        );
        let before = UdpCounters {
            received: 31_000,
            dropped_full_buffer: 5,
        };
        assert_eq!(
            UdpCounters::change(Some(before), Some(c)),
            "400502 datagrams received, 148400 dropped for a full receive buffer"
        );
        assert_eq!(
            UdpCounters::change(None, Some(c)),
            "datagram counters unavailable"
        );
    }

    #[test]
    fn datagram_counters_are_absent_without_a_udp_line_of_values() {
        assert_eq!(UdpCounters::parse("Ip: Forwarding\nIp: 1\n"), None);
        assert_eq!(UdpCounters::parse("Udp: InDatagrams RcvbufErrors\n"), None);
        assert_eq!(
            UdpCounters::parse("Udp: InDatagrams NoPorts\nUdp: 3 4\n"),
            None
        );
    }
}
