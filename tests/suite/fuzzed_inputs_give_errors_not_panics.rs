//! Contract: damaged inputs give an error that names what was wrong, never a panic. Seeded and
//! bounded (a few seconds): damaged MCAP files (cut, bit flips, zeroed blocks, a damaged footer or
//! summary) into the reader that `replay` and `replay-node` use, into `replay` itself and into
//! `recover`; random and mutated scenario files into the scenario reader of `scenario check`;
//! malformed CDR into the decoders and both protocol endpoints.

use crate::common;

use dumpsim::cosim::messages::{FluidSampleSet, GrainStates, CONTRACT_VERSION};
use dumpsim::cosim::protocol::{DemEndpoint, FluidEndpoint};
use dumpsim::cosim::wire::WireMessage;
use dumpsim::record::{ReadItem, RecordingReader};
use dumpsim::rng::SplitMix64;
use dumpsim::scenario::{Scenario, DEFAULT_TOML};
use std::panic::{catch_unwind, AssertUnwindSafe};

fn small_recording(dir: &std::path::Path) -> Vec<u8> {
    let toml =
        "name = \"fuzz\"\n[grains]\ncount = 30\n[run]\nend_time = 0.1\n[fluid]\ncell_size = 0.02\n";
    // Stamped from SOURCE_DATE_EPOCH, so that the file, and with it every damaged copy, is the
    // same on every run: a failing case can be rerun from its seed.
    std::fs::read(common::record_in_process_stamped(
        dir,
        toml,
        Some(1_765_800_000),
    ))
    .unwrap()
}

/// One damaged copy of `b`: cut, bit flips, a zeroed block, a damaged footer or summary.
fn damage(b: &[u8], rng: &mut SplitMix64, case: usize) -> Vec<u8> {
    let mut v = b.to_vec();
    let n = v.len();
    let at = |rng: &mut SplitMix64, lo: usize, hi: usize| {
        lo + (rng.next_u64() as usize) % (hi - lo).max(1)
    };
    match case % 5 {
        0 => v.truncate(at(rng, 0, n)),
        1 => {
            for _ in 0..1 + rng.next_u64() % 8 {
                let i = at(rng, 0, n);
                v[i] ^= 1 << (rng.next_u64() % 8);
            }
        }
        2 => {
            let i = at(rng, 0, n);
            let len = (64 + rng.next_u64() as usize % 4096).min(n - i);
            v[i..i + len].fill(0);
        }
        3 => {
            // The footer and the end magic.
            for x in v[n.saturating_sub(40)..].iter_mut() {
                *x ^= rng.next_u64() as u8;
            }
        }
        _ => {
            // Somewhere in the summary section (the last tenth).
            for _ in 0..4 {
                let i = at(rng, n - n / 10, n);
                v[i] = rng.next_u64() as u8;
            }
        }
    }
    v
}

#[test]
fn damaged_recordings_give_errors_that_name_the_file_in_the_reader_replay_and_recover() {
    let dir = std::env::temp_dir().join(format!("dumpsim-fuzz-{}", std::process::id()));
    let good = small_recording(&dir);
    let mut rng = SplitMix64::new(20261215);
    let (mut errors, mut cut, mut whole) = (0, 0, 0);
    for case in 0..60 {
        let bad = damage(&good, &mut rng, case);
        let label = format!("fuzz-{case}.mcap");
        // The reader of replay and replay-node.
        let result = catch_unwind(AssertUnwindSafe(|| {
            let mut r = RecordingReader::new(std::io::Cursor::new(&bad), &label);
            loop {
                match r.next_item() {
                    Ok(Some(ReadItem::Message { .. })) | Ok(Some(_)) => {}
                    Ok(None) => return Ok(r.truncated.is_some()),
                    Err(e) => return Err(e.to_string()),
                }
            }
        }));
        match result.unwrap_or_else(|_| panic!("case {case}: the reader panicked")) {
            Ok(true) => cut += 1,
            Ok(false) => whole += 1,
            Err(e) => {
                assert!(e.contains(&label), "case {case}: {e}");
                errors += 1;
            }
        }
        // recover, on a file.
        let path = dir.join(&label);
        std::fs::write(&path, &bad).unwrap();
        let out = dir.join(format!("fixed-{case}.mcap"));
        let r = catch_unwind(|| dumpsim::record::recover::recover(&path, &out))
            .unwrap_or_else(|_| panic!("case {case}: recover panicked"));
        if let Err(e) = r {
            assert!(e.to_string().contains(&label), "case {case}: {e}");
        }
        // replay into a Rerun file, for a few cases (it is the slowest).
        if case % 6 == 0 {
            let stream = rerun::RecordingStreamBuilder::new("fuzz")
                .save(dir.join(format!("fuzz-{case}.rrd")))
                .unwrap();
            let reader = RecordingReader::new(std::io::Cursor::new(bad.clone()), &label);
            let r = catch_unwind(AssertUnwindSafe(|| {
                dumpsim::replay::replay(reader, stream, &mut |_| {}).map(|_| ())
            }))
            .unwrap_or_else(|_| panic!("case {case}: replay panicked"));
            if let Err(e) = r {
                let m = format!("{e:#}");
                assert!(
                    m.contains(&label),
                    "case {case}: replay's error names no file: {m}"
                );
            }
        }
    }
    println!("60 damaged files: {errors} refused, {cut} read up to a cut, {whole} read whole");
    assert!(errors > 0 && cut > 0, "the damage reached both outcomes");
}

#[test]
fn random_and_mutated_scenario_files_are_refused_by_name_never_with_a_panic() {
    let mut rng = SplitMix64::new(7);
    let tokens = [
        "-1",
        "0",
        "1e309",
        "nan",
        "inf",
        "\"x\"",
        "[",
        "]",
        "{",
        "true",
        "99999999999999999999",
        "\"../../x\"",
        "= =",
        "\u{0}",
        "[[a]]",
        "-0.0",
        "1e-320",
    ];
    let lines: Vec<&str> = DEFAULT_TOML.lines().collect();
    let mut refused = 0;
    for case in 0..400 {
        let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        for _ in 0..1 + rng.next_u64() % 3 {
            let i = (rng.next_u64() as usize) % l.len();
            match rng.next_u64() % 4 {
                0 => {
                    // Replace a value.
                    if let Some((k, _)) = l[i].split_once('=') {
                        let t = tokens[(rng.next_u64() as usize) % tokens.len()];
                        l[i] = format!("{k}= {t}");
                    }
                }
                1 => {
                    let d = l[i].clone();
                    l.insert(i, d);
                }
                2 => {
                    l.remove(i);
                }
                _ => {
                    // Random bytes in a line.
                    let junk: String = (0..8)
                        .map(|_| char::from(32 + (rng.next_u64() % 95) as u8))
                        .collect();
                    l[i].push_str(&junk);
                }
            }
        }
        let text = l.join("\n");
        let origin = format!("fuzz-{case}.toml");
        let r = catch_unwind(|| Scenario::from_toml(&text, &origin))
            .unwrap_or_else(|_| panic!("case {case}: the scenario reader panicked on\n{text}"));
        if let Err(e) = r {
            let m = e.to_string();
            // A file that does not parse names the file; a value out of range names its key.
            assert!(
                m.contains(&origin) || m.contains("key `"),
                "case {case}: {m}"
            );
            refused += 1;
        }
    }
    println!("400 mutated scenarios: {refused} refused");
    assert!(refused > 100);
}

/// An endpoint's refusal names a field (in backquotes), the contract version or the step.
fn names_what_was_wrong(m: &str) -> bool {
    m.contains('`') || m.contains("contract version") || m.contains("for step")
}

#[test]
fn malformed_cdr_is_refused_by_field_in_the_decoders_and_both_endpoints() {
    let mut rng = SplitMix64::new(99);
    let n = 5;
    let states = GrainStates {
        version: CONTRACT_VERSION,
        step: 0,
        time: 0.0,
        first: 0,
        total: n as u32,
        ids: (0..n as u32).collect(),
        x: vec![0.5; n],
        z: vec![0.1; n],
        vx: vec![0.0; n],
        vz: vec![0.0; n],
        omega: vec![0.0; n],
        diameter: vec![0.003; n],
        density: vec![2650.0; n],
        fluid_fx: vec![0.0; n],
        fluid_fz: vec![0.0; n],
        contact_fz: vec![0.0; n],
        ..GrainStates::default()
    };
    let samples = FluidSampleSet {
        version: CONTRACT_VERSION,
        step: 0,
        time: 0.0,
        first: 0,
        total: n as u32,
        u: vec![0.0; n],
        w: vec![0.0; n],
        density: vec![998.2; n],
        v: vec![],
    };
    let mutate = |b: &[u8], rng: &mut SplitMix64| -> Vec<u8> {
        let mut v = b.to_vec();
        match rng.next_u64() % 3 {
            0 => v.truncate((rng.next_u64() as usize) % v.len()),
            1 => {
                for _ in 0..1 + rng.next_u64() % 4 {
                    let i = (rng.next_u64() as usize) % v.len();
                    v[i] = rng.next_u64() as u8;
                }
            }
            _ => {
                // A huge sequence length where a length may be.
                let i = 4 + 4 * ((rng.next_u64() as usize) % ((v.len() - 4) / 4));
                v[i..i + 4].copy_from_slice(&u32::MAX.to_le_bytes());
            }
        }
        v
    };
    let (mut refused, mut decoded) = (0, 0);
    for case in 0..500 {
        let bad = mutate(&states.to_cdr(), &mut rng);
        let r = catch_unwind(|| {
            GrainStates::from_cdr(&bad).map(|m| {
                let mut fe = FluidEndpoint::new(dumpsim::cosim::protocol::Exchange::Serial);
                fe.on_states(m.step, || m.validate())
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            })
        })
        .unwrap_or_else(|_| panic!("case {case}: decoding grain states panicked"));
        match r {
            Err(e) => {
                let m = e.to_string();
                assert!(
                    m.contains("field `") || m.contains("encapsulation") || m.contains("left over"),
                    "case {case}: {m}"
                );
                refused += 1;
            }
            Ok(Err(protocol)) => {
                // A message that decodes but is refused names what was wrong in it: a field (in
                // backquotes), the contract version, or the step it came for.
                assert!(
                    names_what_was_wrong(&protocol),
                    "case {case}: the endpoint's refusal names nothing: {protocol}"
                );
                refused += 1
            }
            Ok(Ok(())) => decoded += 1,
        }
        let bad = mutate(&samples.to_cdr(), &mut rng);
        let r = catch_unwind(|| {
            FluidSampleSet::from_cdr(&bad).map(|m| {
                let mut de = DemEndpoint::new();
                de.on_samples(m.step, || m.validate(n, 2))
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            })
        })
        .unwrap_or_else(|_| panic!("case {case}: decoding samples panicked"));
        match r {
            Err(e) => {
                let m = e.to_string();
                assert!(
                    m.contains("field `") || m.contains("encapsulation") || m.contains("left over"),
                    "case {case}: {m}"
                );
            }
            Ok(Err(protocol)) => assert!(
                names_what_was_wrong(&protocol),
                "case {case}: the endpoint's refusal names nothing: {protocol}"
            ),
            Ok(Ok(())) => {}
        }
    }
    println!("500 damaged grain-state messages: {refused} refused, {decoded} accepted");
    assert!(refused > 250);
}

#[test]
fn an_infinite_grain_diameter_is_refused_under_its_own_key() {
    // Found by the mutations above: the barge-bottom bound, which uses the largest diameter, was
    // checked before the diameter itself and blamed `barge.bottom_height`.
    let text = DEFAULT_TOML.replace("diameter = 0.003", "diameter = inf");
    let e = Scenario::from_toml(&text, "inf.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("grains.size.diameter"), "{e}");
}
