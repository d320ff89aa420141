//! Subcommands of `dumpsim`.

mod bench;
mod calibrate;
pub mod check;
mod common;
mod fluid;
mod jobs;
mod limits;
mod node;
mod record;
mod replay;
pub mod run;
mod signals;
mod sweep;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// dumpsim — soil dumped from a barge into water (DEM grains + MAC fluid).
#[derive(Debug, Parser)]
#[command(name = "dumpsim", version, about, long_about = None)]
struct Cli {
    /// Log filter (tracing env-filter syntax), e.g. `info`, `dumpsim=debug`. Default: RUST_LOG or `info`.
    #[arg(long, global = true)]
    log: Option<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a dump on a scenario (default: the embedded paper 10 cm case) and write its summary.
    Run(run::RunArgs),
    /// Run the dump over several water depths and compare the deposit widths with the paper's Table 1.
    Sweep(sweep::SweepArgs),
    /// Run one side of the coupling as a ROS 2 node (DDS, loopback unless asked otherwise).
    Node {
        #[command(subcommand)]
        kind: node::NodeKind,
    },
    /// Turn a recording (MCAP) into a Rerun view: a .rrd file, a spawned viewer, or a running one.
    Replay(replay::ReplayArgs),
    /// Write a complete copy of a recording that was cut (recorder killed, disk full) from the
    /// chunks that survived, with the summary and indexes every MCAP reader needs.
    Recover {
        /// The damaged recording.
        input: PathBuf,
        /// The copy to write (default: `<input stem>.recovered.mcap` beside it).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Check that a fluid node (ours or anyone's, started by a command) follows the contract.
    CheckFluidNode(check::CheckArgs),
    /// Feed the grain states of a recording to a fluid node and compare its answers with the
    /// recorded samples (to debug a swapped node).
    ReplayNode(check::ReplayNodeArgs),
    /// Create an SROS2 keystore for secured runs (`--keystore`), or add an enclave to one.
    Keystore {
        #[command(subcommand)]
        action: KeystoreAction,
    },
    /// Print or check scenario files.
    Scenario {
        #[command(subcommand)]
        action: ScenarioAction,
    },
    /// The fluid solver on its own: lid-driven cavity and lock exchange.
    Fluid {
        #[command(subcommand)]
        case: fluid::FluidCase,
    },
    /// Calibrations and checks on independent data (the angle of repose, the threshold of motion).
    Calibrate {
        #[command(subcommand)]
        what: calibrate::CalibrateWhat,
    },
    /// Benchmarks against the LAMMPS and OpenFOAM anchors (`bench dem`, `bench fluid`, …).
    Bench {
        #[command(subcommand)]
        which: bench::BenchWhich,
    },
}

#[derive(Debug, Subcommand)]
enum KeystoreAction {
    /// A new keystore: one certificate authority, governance, and an enclave per node role
    /// (`/dumpsim/dem`, `/dumpsim/fluid`, `/dumpsim/recorder`). Copy it to every host of the run;
    /// the `private/` folder holds the CA key, which only the host that adds enclaves needs.
    Create {
        /// The keystore folder (refused if it already holds one).
        dir: PathBuf,
        /// The enclaves to make, instead of the three default ones (repeatable).
        #[arg(long)]
        enclave: Vec<String>,
    },
    /// Add an enclave signed by the keystore's CA (e.g. for a swapped fluid node of your own).
    Add {
        /// The keystore folder.
        dir: PathBuf,
        /// The enclave, e.g. `/lab/fluid`.
        enclave: String,
    },
}

#[derive(Debug, Subcommand)]
enum ScenarioAction {
    /// Print the embedded default scenario, every key documented with its unit and default.
    Show,
    /// Check a scenario file and print it as dumpsim understands it.
    Check {
        /// The scenario file (TOML).
        file: PathBuf,
    },
}

fn init_logging(filter: Option<&str>) {
    use tracing_subscriber::filter::{EnvFilter, LevelFilter, Targets};
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    use tracing_subscriber::Layer;
    let f = match filter {
        Some(f) => EnvFilter::try_new(f).unwrap_or_else(|_| EnvFilter::new("info")),
        // RustDDS logs every discovery hiccup at warn level; keep it to errors unless asked, and
        // drop two "errors" that are none: leaving a multicast group on an interface that has gone
        // (every shutdown inside a network namespace), and the fragment-repair window being full
        // (large samples; the repair goes on). Under DDS Security a few more lines are no failure
        // (transport::NOISE: a stranger's packets, counted and reported with the refusals by
        // transport::RefusalLayer; messages before the keys are exchanged; shutdown).
        None => EnvFilter::try_from_default_env().unwrap_or_else(|_| {
            EnvFilter::new(
                "info,rustdds=error,ros2_client=error,rustdds::network::udp_listener=off,rustdds::structure::sequence_number=off",
            )
        }),
    };
    let quiet = filter.is_none();
    let refusals = Targets::new()
        .with_target("rustdds::discovery::secure_discovery", LevelFilter::INFO)
        .with_target("rustdds::rtps::message_receiver", LevelFilter::ERROR);
    let _ = tracing_subscriber::registry()
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(move || QuietStderr { quiet })
                .with_filter(f),
        )
        .with(dumpsim::transport::RefusalLayer.with_filter(refusals))
        .try_init();
}

/// Standard error for the log, leaving out the lines RustDDS writes that are no failure
/// (`transport::NOISE`) unless `--log` asked for everything. The formatter writes one event per
/// `write`, so a line is dropped or written whole.
struct QuietStderr {
    quiet: bool,
}

impl std::io::Write for QuietStderr {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.quiet && dumpsim::transport::is_noise(&String::from_utf8_lossy(buf)) {
            return Ok(buf.len());
        }
        std::io::stderr().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

/// Entry point: runs the command and turns an error into a message and exit code 1.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.log.as_deref());
    if !matches!(
        cli.command,
        Command::Run(_)
            | Command::Node { .. }
            | Command::CheckFluidNode(_)
            | Command::ReplayNode(_)
    ) {
        signals::default_sigpipe();
    }
    let result = match cli.command {
        Command::Run(args) => run::run(args),
        Command::Scenario { action } => scenario(action),
        Command::Keystore { action } => keystore(action),
        Command::Fluid { case } => fluid::fluid(case),
        Command::Sweep(args) => sweep::sweep(args),
        Command::Node { kind } => node::node(kind),
        Command::Bench { which } => bench::bench(which),
        Command::Calibrate { what } => calibrate::calibrate(what),
        Command::Replay(args) => replay::replay(args),
        Command::Recover { input, output } => recover(&input, output),
        Command::CheckFluidNode(args) => check::check(args),
        Command::ReplayNode(args) => check::replay_node(args),
    };
    for line in dumpsim::transport::refusal_report() {
        eprintln!("{line}");
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes as one line, `outer: cause: …`, leaving out a cause whose text the line
/// already holds (an error that displays its source would otherwise say it twice).
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if text.is_empty() {
            text = c;
        } else if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}

fn recover(input: &std::path::Path, output: Option<PathBuf>) -> anyhow::Result<()> {
    let output = output.unwrap_or_else(|| {
        let stem = input
            .file_stem()
            .map_or("recording".into(), |s| s.to_string_lossy());
        input.with_file_name(format!("{stem}.recovered.mcap"))
    });
    anyhow::ensure!(
        output != input,
        "recover writes a new file: give -o a path other than {}",
        input.display()
    );
    let r = dumpsim::record::recover::recover(input, &output)?;
    match &r.cut {
        Some(why) => println!("{why}"),
        None => println!("{} was complete; copied all the same", input.display()),
    }
    let total: u64 = r.messages.values().sum();
    println!("recovered {total} messages into {}:", output.display());
    for (topic, n) in &r.messages {
        println!("  {topic:<28} {n}");
    }
    if !r.dropped_attachments.is_empty() {
        println!(
            "not carried over: attachments {}",
            r.dropped_attachments.join(", ")
        );
    }
    Ok(())
}

fn keystore(action: KeystoreAction) -> anyhow::Result<()> {
    use dumpsim::transport::keystore;
    match action {
        KeystoreAction::Create { dir, enclave } => {
            let names: Vec<&str> = if enclave.is_empty() {
                keystore::DEFAULT_ENCLAVES.to_vec()
            } else {
                enclave.iter().map(String::as_str).collect()
            };
            let made = keystore::create(&dir, &names)?;
            println!(
                "keystore {} (CA in public/ and private/):",
                made.root.display()
            );
            for (name, d) in names.iter().zip(&made.enclaves) {
                println!("  enclave {name:<20} {}", d.display());
            }
            println!(
                "run secured with `dumpsim run --keystore {}` or `dumpsim node … --keystore {}` on every host",
                dir.display(),
                dir.display()
            );
        }
        KeystoreAction::Add { dir, enclave } => {
            let d = keystore::add_enclave(&dir, &enclave)?;
            println!("enclave {enclave} {}", d.display());
        }
    }
    Ok(())
}

fn scenario(action: ScenarioAction) -> anyhow::Result<()> {
    use dumpsim::scenario::{Scenario, DEFAULT_TOML};
    match action {
        ScenarioAction::Show => print!("{DEFAULT_TOML}"),
        ScenarioAction::Check { file } => {
            let s = Scenario::from_file(&file)?;
            println!("# {} is valid; as dumpsim reads it:", file.display());
            println!("# it takes {}", s.resources().describe());
            print!("{}", s.to_toml());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[derive(Debug, thiserror::Error)]
    #[error("{source}")]
    struct Repeats {
        source: std::io::Error,
    }

    #[test]
    fn an_error_that_displays_its_source_is_said_once() {
        let inner = std::io::Error::other("message truncated: field `omega` needs 8 bytes");
        let e = anyhow::Error::new(Repeats { source: inner }).context("reading run.mcap");
        assert_eq!(
            super::error_text(&e),
            "reading run.mcap: message truncated: field `omega` needs 8 bytes"
        );
        let plain = anyhow::anyhow!("disk full").context("writing x");
        assert_eq!(super::error_text(&plain), "writing x: disk full");
    }
}
