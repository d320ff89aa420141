//! `dumpsim bench transport`: the lockstep round trip over DDS, and the dump in two processes
//! against one.

use super::*;

pub(super) fn bench_transport(
    grains: &[usize],
    rounds: usize,
    no_dump: bool,
) -> anyhow::Result<()> {
    use dumpsim::cosim::messages::{FluidSampleSet, GrainStates, Parted, CONTRACT_VERSION};
    use dumpsim::cosim::wire::WireMessage;
    use dumpsim::transport::{publish_parts, DemLink, FluidLink, TransportConfig};
    use std::time::Duration;
    anyhow::ensure!(rounds >= 2, "--rounds must be at least 2");
    let ns = format!("/bench_{}", std::process::id());
    let cfg = TransportConfig::from_env(&ns, None)?;
    println!(
        "dumpsim bench transport: domain {}, namespace {ns}, discovery {:?}",
        cfg.domain, cfg.discovery
    );
    let mut dem = DemLink::new(cfg.clone())?;
    let per = cfg.part_grains(dumpsim::cosim::messages::PART_GRAINS);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop2 = stop.clone();
    let cfg2 = cfg.clone();
    let echo = std::thread::spawn(move || -> anyhow::Result<()> {
        let mut fl = FluidLink::new(cfg2)?;
        while !stop2.load(std::sync::atomic::Ordering::SeqCst) {
            if let Some(Ok(st)) = fl
                .states
                .take_until(Instant::now() + Duration::from_millis(50))
            {
                let n = st.len();
                let m = FluidSampleSet {
                    version: CONTRACT_VERSION,
                    step: st.step,
                    time: st.time,
                    first: 0,
                    total: n as u32,
                    u: vec![0.0; n],
                    w: vec![0.0; n],
                    density: vec![998.2; n],
                    v: vec![],
                };
                publish_parts(&fl.samples, Topic::FluidSamples, m.parts(per))?;
            }
        }
        Ok(())
    });
    let mut step = 0u64;
    for &n in grains {
        let v = vec![0.001; n];
        let mk = |k: u64| GrainStates {
            version: CONTRACT_VERSION,
            step: k,
            time: 0.0,
            first: 0,
            total: n as u32,
            ids: (0..n as u32).collect(),
            x: v.clone(),
            z: v.clone(),
            vx: v.clone(),
            vz: v.clone(),
            omega: v.clone(),
            diameter: v.clone(),
            density: v.clone(),
            fluid_fx: v.clone(),
            fluid_fz: v.clone(),
            contact_fz: v.clone(),
            ..GrainStates::default()
        };
        let mut rtt = vec![];
        let warm = 10;
        let udp = UdpCounters::now();
        for r in 0..rounds + warm {
            step += 1;
            let parts = mk(step).wire_parts(per);
            let t = Instant::now();
            publish_parts(&dem.states, Topic::GrainStates, parts)?;
            let deadline = t + Duration::from_secs(if r < warm { 10 } else { 5 });
            loop {
                match dem.samples.take_until(deadline) {
                    Some(Ok(m)) if m.step == step => break,
                    Some(Ok(_)) => continue,
                    Some(Err((k, e))) => {
                        anyhow::bail!("refused a part of the samples of step {k}: {e}")
                    }
                    None if r < warm => {
                        // Discovery may still be under way: send again.
                        publish_parts(&dem.states, Topic::GrainStates, mk(step).wire_parts(per))?;
                        continue;
                    }
                    None => anyhow::bail!(
                        "no answer to round {r} with {n} grains within 5 s ({}; a full receive \
                         buffer makes RustDDS repair fragmented samples: see `net.core.rmem_max`)",
                        udp_since(udp)
                    ),
                }
            }
            if r >= warm {
                rtt.push(t.elapsed().as_secs_f64());
            }
        }
        rtt.sort_by(|a, b| a.total_cmp(b));
        let med = rtt[rtt.len() / 2];
        let p99 = rtt[((rtt.len() as f64 * 0.99) as usize).min(rtt.len() - 1)];
        // As they travel after step 0: in parts, ids, diameters and densities empty.
        let wire = mk(1).wire_parts(per);
        let bytes: usize = wire.iter().map(|p| p.to_cdr().len()).sum();
        println!("  {n:>7} grains ({:.2} MB of grain states in {} parts): round trip median {:.3} ms, p99 {:.3} ms over {rounds} rounds ({})", bytes as f64 / 1e6, wire.len(), med * 1e3, p99 * 1e3, udp_since(udp));
    }
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    echo.join()
        .map_err(|_| anyhow::anyhow!("echo thread panicked"))??;
    if !no_dump {
        // Both as the same command, with the same outputs, one after the other.
        let exe = std::env::current_exe()?;
        let mut times = vec![];
        let mut digests = vec![];
        for in_process in [true, false] {
            let dir = std::env::temp_dir()
                .join(format!("dumpsim-bench-{}-{in_process}", std::process::id()));
            let mut cmd = std::process::Command::new(&exe);
            cmd.args(["run", "--quiet", "--no-snapshots", "--no-record", "--out"])
                .arg(&dir)
                .stdout(std::process::Stdio::null());
            if in_process {
                cmd.arg("--in-process");
            }
            let t = Instant::now();
            let st = cmd.status()?;
            times.push(t.elapsed().as_secs_f64());
            anyhow::ensure!(
                st.success(),
                "the run (in process: {in_process}) failed; see {}",
                dir.display()
            );
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json"))?)?;
            digests.push(
                v["outcome"]["dump"]["digest"]
                    .as_str()
                    .unwrap_or("")
                    .to_string(),
            );
            let _ = std::fs::remove_dir_all(&dir);
        }
        println!(
            "  default dump (`dumpsim run`): in process {:.2} s, two processes {:.2} s (ratio {:.3}, {:+.1} %); final states identical: {}",
            times[0],
            times[1],
            times[1] / times[0],
            100.0 * (times[1] / times[0] - 1.0),
            digests[0] == digests[1]
        );
    }
    Ok(())
}
