//! Helpers every subcommand shares: loading the scenario with flag overrides, the wall clock, the
//! progress bar, the UTC stamp of default file names, the fluid-node command line, and the parser
//! that maps a flag onto a scenario choice.

use dumpsim::cosim::driver::Clock;
use dumpsim::scenario::{Choice, CouplingMode, Exchange, Scenario};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

/// DDS Security flags of a node (SROS2 conventions).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct SecurityArgs {
    /// Turn DDS Security on with this SROS2 keystore (make one with `dumpsim keystore create DIR`);
    /// without it, ROS_SECURITY_ENABLE=true and ROS_SECURITY_KEYSTORE do the same.
    #[arg(long)]
    pub keystore: Option<PathBuf>,
    /// The enclave of the keystore this node uses (default `/dumpsim/<role>`, or
    /// ROS_SECURITY_ENCLAVE_OVERRIDE).
    #[arg(long)]
    pub enclave: Option<String>,
}

impl SecurityArgs {
    /// Applies the flags to a transport configuration.
    pub fn apply(
        &self,
        c: dumpsim::transport::TransportConfig,
    ) -> anyhow::Result<dumpsim::transport::TransportConfig> {
        Ok(c.secured(self.keystore.as_deref(), self.enclave.as_deref())?)
    }
}

/// The parser of a flag that takes one of the names of a scenario choice (the names of the
/// scenario file; `--help` lists them).
pub fn choice<T: Choice + Clone + Send + Sync>() -> impl clap::builder::TypedValueParser<Value = T>
{
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(T::NAMES.iter().map(|(n, _)| *n))
        .try_map(|s: String| T::parse(&s))
}

/// The scenario's coupling choices as flags (`run`, `sweep`, `bench dump`).
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct Overrides {
    /// Override the scenario's coupling mode: `momentum` (default: the consistent two-way exchange),
    /// `density` (the paper's model: the mixture density drives the flow), `none` (still water).
    #[arg(long, value_parser = choice::<CouplingMode>())]
    pub coupling: Option<CouplingMode>,
    /// Override the scenario's exchange: `serial` (the default: the fluid advances with the grains
    /// of the end of each interval) or `parallel` (both advance at once, the fluid one interval
    /// late: at 50 cm depth the node run takes about half the time, but the deposits come out
    /// wider, at 30 cm by about 10 %; see the README).
    #[arg(long, value_parser = choice::<Exchange>())]
    pub exchange: Option<Exchange>,
    /// Override the scenario's dimensions: 2 (the paper's plane of disks) or 3 (spheres in a 3D
    /// flow; docs/model.md §6).
    #[arg(long, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dimensions: Option<u8>,
}

/// Loads the scenario named on the command line (or the embedded default) and applies overrides.
pub fn load_scenario(path: Option<&PathBuf>, o: &Overrides) -> anyhow::Result<Scenario> {
    let s = match path {
        Some(p) => Scenario::from_file(p)?,
        None => Scenario::default(),
    };
    overridden(s, o)
}

/// A scenario with the command line's overrides applied.
pub fn overridden(mut s: Scenario, o: &Overrides) -> anyhow::Result<Scenario> {
    if let Some(m) = o.coupling {
        s.coupling.mode = m;
    }
    if let Some(e) = o.exchange {
        s.coupling.exchange = e;
    }
    if let Some(d) = o.dimensions {
        s.dimensions = d;
        s.validate()?;
    }
    Ok(s)
}

/// UTC `YYYYmmdd-HHMMSS` from the system clock.
pub fn utc_stamp() -> String {
    let c = dumpsim::calendar::civil(dumpsim::calendar::now_unix());
    format!(
        "{:04}{:02}{:02}-{:02}{:02}{:02}",
        c.year, c.month, c.day, c.hour, c.minute, c.second
    )
}

/// A progress bar (hidden when `quiet`) of 1000 steps: phase, bar, message, elapsed time.
pub fn bar(quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(1000);
    pb.set_style(
        ProgressStyle::with_template("{prefix:>5} [{bar:40}] {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb
}

/// The wall clock (seconds since `start`), for the split of a run's time between DEM and fluid.
pub struct WallClock(Instant);

impl WallClock {
    /// Starts now.
    pub fn start() -> Self {
        Self(Instant::now())
    }
}

impl Clock for WallClock {
    fn now(&mut self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

/// A fluid-node command as the contract starts it: `sh -c CMD` with `{scenario}`, `{namespace}` and
/// `{domain}` replaced, and DUMPSIM_SCENARIO, DUMPSIM_NAMESPACE and ROS_DOMAIN_ID set. Returns the
/// command and the expanded text.
pub fn node_command(
    cmd: &str,
    scen: &std::path::Path,
    namespace: &str,
    domain: u16,
) -> (Command, String) {
    let expanded = cmd
        .replace("{scenario}", &scen.display().to_string())
        .replace("{namespace}", namespace)
        .replace("{domain}", &domain.to_string());
    let mut c = Command::new("sh");
    c.arg("-c")
        .arg(&expanded)
        .env("DUMPSIM_SCENARIO", scen)
        .env("DUMPSIM_NAMESPACE", namespace)
        .env("ROS_DOMAIN_ID", domain.to_string());
    (c, expanded)
}
