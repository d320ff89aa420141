//! Contract (docs/architecture.md, README "Architecture"): the physics core — `LAYERS[0]`: `math`,
//! `rng`, `digest`, `work`, `analysis`, `dem`, `fluid`, `coupling` — is pure and deterministic: it imports no DDS
//! (`rustdds`, `ros2_client`), no MCAP, no Rerun, no async runtime, no thread pool or threads, no
//! clock, no unseeded randomness, and nothing from the layers above it (`scenario`, `cosim`,
//! `threads`, `transport`, `record`, `replay`, `nodes`, `report`). Those come in from outside
//! (a `Workers` value, a `Clock`, a seed). The check reads the source with comments removed; it is
//! shown to catch such imports on modules that legitimately have them.
//!
//! Contract (README "Architecture"): every module of the library uses only modules of its own
//! layer or the layers below (`LAYERS`), and there is no import cycle (tests included); every
//! library module has a place in the order.
//!
//! `LAYERS` is the one list of the layers: the README's diagram, `docs/architecture.md`'s and the
//! library's own documentation (`src/lib.rs`) are checked against it.

use std::path::{Path, PathBuf};

const CORE: &[&str] = LAYERS[0];

/// What the core must not name: (pattern, what it is).
const FORBIDDEN: [(&str, &str); 21] = [
    ("rustdds", "DDS"),
    ("ros2_client", "ROS 2"),
    ("mcap::", "MCAP"),
    ("rerun::", "Rerun"),
    ("tokio", "an async runtime"),
    ("rayon", "a thread pool"),
    ("std::thread", "threads"),
    ("std::time", "the clock"),
    ("SystemTime", "the clock"),
    ("Instant", "the clock"),
    ("thread::spawn", "threads"),
    ("clap::", "the command line"),
    ("thread_rng", "unseeded randomness"),
    ("crate::scenario", "a higher layer"),
    ("crate::cosim", "a higher layer"),
    ("crate::threads", "a higher layer"),
    ("crate::transport", "a higher layer"),
    ("crate::record", "a higher layer"),
    ("crate::replay", "a higher layer"),
    ("crate::nodes", "a higher layer"),
    ("crate::report", "a higher layer"),
];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The `.rs` files of module `m` (a file, or a folder with its files).
fn files_of(m: &str) -> Vec<PathBuf> {
    let file = src().join(format!("{m}.rs"));
    let mut v = vec![];
    if file.exists() {
        v.push(file);
    }
    let dir = src().join(m);
    if dir.is_dir() {
        let mut stack = vec![dir];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.extension().is_some_and(|x| x == "rs") {
                    v.push(p);
                }
            }
        }
    }
    assert!(
        !v.is_empty(),
        "module {m} has no source under {}",
        src().display()
    );
    v
}

/// Source text without `//` comments (line and doc comments) and without `/* */` blocks. String
/// literals are kept; a forbidden word inside a string would be flagged, which is the safe side.
fn code_of(p: &Path) -> String {
    let text = std::fs::read_to_string(p).unwrap();
    let mut out = String::with_capacity(text.len());
    let mut in_block = false;
    for line in text.lines() {
        let mut l = line;
        loop {
            if in_block {
                match l.find("*/") {
                    Some(i) => {
                        l = &l[i + 2..];
                        in_block = false;
                    }
                    None => break,
                }
            }
            // Whichever comes first: a line comment ends the line, a block comment opens.
            match (l.find("//"), l.find("/*")) {
                (Some(a), b) if b.is_none_or(|b| a < b) => {
                    out.push_str(&l[..a]);
                    break;
                }
                (_, Some(b)) => {
                    out.push_str(&l[..b]);
                    l = &l[b + 2..];
                    in_block = true;
                }
                _ => {
                    out.push_str(l);
                    break;
                }
            }
        }
        out.push('\n');
    }
    out
}

/// Forbidden names found in module `m`: (file, pattern, what).
fn violations(m: &str) -> Vec<(String, &'static str, &'static str)> {
    let mut found = vec![];
    for f in files_of(m) {
        let code = code_of(&f);
        for (pat, what) in FORBIDDEN {
            if code.contains(pat) {
                let rel = f.strip_prefix(src()).unwrap().display().to_string();
                found.push((rel, pat, what));
            }
        }
    }
    found
}

#[test]
fn the_physics_core_names_no_transport_recording_clock_threads_or_higher_layer() {
    let mut all = vec![];
    for m in CORE {
        all.extend(violations(m));
    }
    assert!(
        all.is_empty(),
        "the physics core reaches outside itself:\n{}",
        all.iter()
            .map(|(f, p, w)| format!("  src/{f}: `{p}` ({w})"))
            .collect::<Vec<_>>()
            .join("\n")
    );
}

#[test]
fn the_check_sees_such_imports_where_they_belong() {
    // The same scan finds the thread pool in `threads`, DDS in `transport`, MCAP in `record`,
    // Rerun in `replay` and the wall clock in `nodes`: it would see them in the core too.
    let has = |m: &str, pat: &str| violations(m).iter().any(|(_, p, _)| *p == pat);
    assert!(has("threads", "rayon"));
    assert!(has("transport", "rustdds") || has("transport", "ros2_client"));
    assert!(has("record", "mcap::"));
    assert!(has("replay", "rerun::"));
    assert!(has("nodes", "std::time"));
    // Comments do not count: `work` names `crate::threads` in its module doc only; a `/*` inside a
    // line comment (transport's doc names `dumpsim_msgs/msg/*`) opens no block.
    let work = std::fs::read_to_string(src().join("work.rs")).unwrap();
    assert!(work.contains("crate::threads"));
    assert!(!code_of(&src().join("work.rs")).contains("crate::threads"));
}

/// The library's layers from the bottom up (README "Architecture"); `cli`, the binary, is above all.
const LAYERS: [&[&str]; 4] = [
    &[
        "math", "rng", "digest", "work", "analysis", "dem", "fluid", "coupling",
    ],
    &["scenario", "report", "calendar"],
    &["cosim", "threads"],
    &["transport", "record", "replay", "nodes"],
];

fn layer_of(m: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&m))
}

/// The top-level modules that module `m` names through `crate::` paths (also inside
/// `use crate::{a::x, b}` groups), with the file that names each.
fn uses_of(m: &str) -> Vec<(String, String)> {
    let mut found = vec![];
    for f in files_of(m) {
        let code = code_of(&f);
        let rel = f.strip_prefix(src()).unwrap().display().to_string();
        for (at, _) in code.match_indices("crate::") {
            let rest = &code[at + "crate::".len()..];
            let names: Vec<&str> = if let Some(group) = rest.strip_prefix('{') {
                // The first name of each top-level item of the group.
                let end = group.find('}').unwrap_or(group.len());
                let mut depth = 0;
                let mut items = vec![];
                let mut start = 0;
                for (i, c) in group[..end].char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' => depth -= 1,
                        ',' if depth == 0 => {
                            items.push(&group[start..i]);
                            start = i + 1;
                        }
                        _ => {}
                    }
                }
                items.push(&group[start..end]);
                items.into_iter().map(first_name).collect()
            } else {
                vec![first_name(rest)]
            };
            for n in names {
                if !n.is_empty() && n != m && n != "self" && n != "super" {
                    found.push((n.to_string(), rel.clone()));
                }
            }
        }
    }
    found
}

fn first_name(s: &str) -> &str {
    let s = s.trim_start();
    let end = s
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

#[test]
fn every_module_uses_only_its_own_layer_and_below_and_no_two_use_each_other() {
    let lib = code_of(&src().join("lib.rs"));
    let modules: Vec<&str> = lib
        .lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod "))
        .map(|l| l.trim_end_matches(';'))
        .collect();
    assert!(modules.len() > 10, "{lib}");
    let unplaced: Vec<_> = modules.iter().filter(|m| layer_of(m).is_none()).collect();
    assert!(unplaced.is_empty(), "modules without a layer: {unplaced:?}");
    let mut wrong = vec![];
    let mut arrows = std::collections::BTreeSet::new();
    for &m in &modules {
        for (n, file) in uses_of(m) {
            arrows.insert((m.to_string(), n.clone()));
            if let (Some(a), Some(b)) = (layer_of(m), layer_of(&n)) {
                if b > a {
                    wrong.push(format!(
                        "  src/{file}: {m} (layer {a}) uses {n} (layer {b})"
                    ));
                }
            }
        }
    }
    // Which module reaches which through the arrows (Warshall's closure): a cycle is two modules
    // that reach each other.
    let idx = |m: &str| modules.iter().position(|x| *x == m);
    let n = modules.len();
    let mut reach = vec![vec![false; n]; n];
    for (a, b) in &arrows {
        if let (Some(i), Some(j)) = (idx(a), idx(b)) {
            reach[i][j] = true;
        }
    }
    for k in 0..n {
        for i in 0..n {
            if reach[i][k] {
                let via = reach[k].clone();
                for (r, v) in reach[i].iter_mut().zip(via) {
                    *r |= v;
                }
            }
        }
    }
    for i in 0..n {
        for j in i + 1..n {
            if reach[i][j] && reach[j][i] {
                wrong.push(format!(
                    "  {} and {} reach each other (an import cycle)",
                    modules[i], modules[j]
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "the layers are crossed:\n{}",
        wrong.join("\n")
    );
    // The scan sees the arrows that are there: the thread pool implements the core's `Workers`,
    // the nodes run on the transport, the protocol uses the scenario.
    for (a, b) in [
        ("threads", "work"),
        ("nodes", "transport"),
        ("cosim", "scenario"),
    ] {
        assert!(
            arrows.contains(&(a.into(), b.into())),
            "{a} -> {b} not seen"
        );
    }
}

/// The core as a line of the diagrams: `core: math rng digest …`.
fn core_line() -> String {
    format!("core: {}", LAYERS[0].join(" "))
}

#[test]
fn the_documents_name_the_layers_of_this_test() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for f in ["README.md", "docs/architecture.md", "src/lib.rs"] {
        let text = std::fs::read_to_string(root.join(f)).unwrap();
        assert!(
            text.contains(&core_line()),
            "{f} does not list the core as `{}`",
            core_line()
        );
        for layer in &LAYERS[1..] {
            let line = layer.join(" · ");
            assert!(text.contains(&line), "{f} does not list the layer `{line}`");
        }
    }
}
