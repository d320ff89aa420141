//! A deliberately broken fluid node, the test fixture of `dumpsim check-fluid-node`: it speaks the
//! contract but breaks one point of it, chosen by `--defect`:
//! * `short` — from step 2 on its samples have one entry fewer than there are grains;
//! * `nan` — from step 2 on the first grain's `u` is NaN;
//! * `no-ack` — answers every step but never acknowledges the final message;
//! * `overlap` — from step 2 on its samples come in two parts that both hold the middle grain.
//!
//! Usage: `broken_fluid_node --defect short --scenario FILE --namespace NS` (ROS_DOMAIN_ID from the
//! environment; loopback-only discovery).

use dumpsim::cosim::messages::{FluidSampleSet, Hello, Parted, CONTRACT_VERSION};
use dumpsim::cosim::protocol::Role;
use dumpsim::cosim::topics::Topic;
use dumpsim::transport::{publish, FluidLink, Greet, TransportConfig};
use std::time::{Duration, Instant};

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() -> anyhow::Result<()> {
    let defect = arg("--defect").unwrap_or_else(|| "short".into());
    let scenario = match arg("--scenario") {
        Some(p) => dumpsim::scenario::Scenario::from_file(std::path::Path::new(&p))?,
        None => dumpsim::scenario::Scenario::default(),
    };
    let ns = arg("--namespace").unwrap_or_else(|| "/dumpsim".into());
    let config = TransportConfig::from_env(&ns, None)?;
    let mut link = FluidLink::new(config.clone())?;
    let hello = Hello::of(Role::Fluid, &scenario, 0);
    link.handshake(&hello, &|| false)?;
    let rw = scenario.water.density;
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(60) {
        if link.finish.take_until(Instant::now()).is_some() {
            if defect != "no-ack" {
                let done = Hello {
                    role: Role::FluidDone.name().into(),
                    ..hello.clone()
                };
                publish(&link.hello_out, Topic::Hello, done)?;
            }
            std::thread::sleep(Duration::from_millis(200));
            return Ok(());
        }
        let Some(got) = link
            .states
            .take_until(Instant::now() + Duration::from_millis(100))
        else {
            publish(&link.hello_out, Topic::Hello, hello.clone())?;
            continue;
        };
        let Ok(s) = got else { continue };
        let mut n = s.len();
        if defect == "short" && s.step >= 2 {
            n -= 1;
        }
        let mut m = FluidSampleSet {
            version: CONTRACT_VERSION,
            step: s.step,
            time: s.time,
            first: 0,
            total: n as u32,
            u: vec![0.0; n],
            w: vec![0.0; n],
            density: vec![rw; n],
            // A 3D run's samples carry v too.
            v: if s.dimensions() == 3 {
                vec![0.0; n]
            } else {
                vec![]
            },
        };
        if defect == "nan" && s.step >= 2 {
            m.u[0] = f64::NAN;
        }
        if defect == "overlap" && s.step >= 2 && n >= 2 {
            // Grains 0..=n/2 and n/2..n: the middle grain twice.
            let mut first = m.slice(0, n / 2 + 1);
            first.place(0, n as u32);
            let mut second = m.slice(n / 2, n);
            second.place((n / 2) as u32, n as u32);
            publish(&link.samples, Topic::FluidSamples, first)?;
            publish(&link.samples, Topic::FluidSamples, second)?;
            continue;
        }
        publish(&link.samples, Topic::FluidSamples, m)?;
    }
    Ok(())
}
