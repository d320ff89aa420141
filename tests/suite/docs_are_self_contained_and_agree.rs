//! Contract: the documentation a user's clone holds is complete and consistent — the README stays
//! short (at most about 450 lines), every relative link in it and in `docs/` leads to a file of the
//! repository, the benchmark figures are quoted from one block (the README's and
//! `docs/benchmarks.md`'s are the same text), and nothing in the repository refers to files outside
//! it (the steering folder beside the checkout, which a user's clone does not have).

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("cannot read {}: {e}", p.display()))
}

/// The targets of the Markdown links `[text](target)` in `text`.
fn link_targets(text: &str) -> Vec<String> {
    let mut out = vec![];
    let mut rest = text;
    while let Some(k) = rest.find("](") {
        rest = &rest[k + 2..];
        if let Some(end) = rest.find(')') {
            out.push(rest[..end].to_string());
            rest = &rest[end..];
        }
    }
    out
}

fn broken_links(file: &Path) -> Vec<String> {
    let dir = file.parent().unwrap();
    link_targets(&read(file))
        .into_iter()
        .filter(|t| !t.starts_with("http") && !t.starts_with('#') && !t.starts_with("mailto:"))
        .filter(|t| {
            let path = t.split('#').next().unwrap();
            !dir.join(path).exists()
        })
        .collect()
}

#[test]
fn readme_is_short_and_its_links_resolve() {
    let readme = root().join("README.md");
    let lines = read(&readme).lines().count();
    assert!(lines <= 450, "README.md has {lines} lines (at most 450)");
    let mut files = vec![readme];
    for e in std::fs::read_dir(root().join("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            files.push(p);
        }
    }
    for f in &files {
        let broken = broken_links(f);
        assert!(
            broken.is_empty(),
            "{}: links to missing files {broken:?}",
            f.display()
        );
    }
}

#[test]
fn link_check_finds_a_missing_file() {
    // The positive control of the test above: a link to a file that does not exist is reported.
    let dir = std::env::temp_dir().join(format!("dumpsim-links-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("x.md");
    std::fs::write(
        &f,
        "[here](x.md) [gone](nowhere.md#a) [web](https://example.org)",
    )
    .unwrap();
    assert_eq!(broken_links(&f), vec!["nowhere.md#a".to_string()]);
    std::fs::remove_dir_all(&dir).ok();
}

/// The text between `<!-- {name}:` and `<!-- /{name} -->`.
fn block(text: &str, name: &str, file: &str) -> String {
    let open = format!("<!-- {name}:");
    let close = format!("<!-- /{name} -->");
    let a = text
        .find(&open)
        .unwrap_or_else(|| panic!("{file} has no {open} block"));
    let b = text[a..]
        .find(&close)
        .unwrap_or_else(|| panic!("{file} has no {close}"));
    text[a..a + b].to_string()
}

#[test]
fn benchmark_figures_are_quoted_from_one_block() {
    let readme = read(&root().join("README.md"));
    let diary = read(&root().join("docs/benchmarks.md"));
    let a = block(&readme, "benchmarks", "README.md");
    let b = block(&diary, "benchmarks", "docs/benchmarks.md");
    assert_eq!(
        a, b,
        "the benchmarks block of README.md and docs/benchmarks.md differ"
    );
    // The results against Table 1 are quoted once, in the README.
    let results = block(&readme, "results", "README.md");
    let row = results
        .lines()
        .find(|l| l.starts_with("| 10 cm | momentum"))
        .expect("the results block has the 10 cm momentum row");
    for f in ["docs/guide.md", "docs/benchmarks.md", "docs/model.md"] {
        assert!(
            !read(&root().join(f)).contains(row),
            "{f} quotes the README's results row again"
        );
    }
}

fn files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries {
        let p = e.unwrap().path();
        if p.is_dir() {
            files_under(&p, out);
        } else if p.extension().and_then(|x| x.to_str()).is_some_and(|x| {
            ["rs", "md", "sh", "toml", "py", "txt", "in", "msg", "xml"].contains(&x)
        }) {
            out.push(p);
        }
    }
}

#[test]
fn nothing_refers_outside_the_repository() {
    let outside = concat!("..", "/shared");
    let mut files = vec![root().join("README.md"), root().join(".ci/run")];
    for d in [
        "src",
        "tests",
        "scripts",
        "docs",
        "msgs",
        "bench",
        "examples",
        "recordings",
    ] {
        files_under(&root().join(d), &mut files);
    }
    assert!(files.len() > 50, "only {} files found", files.len());
    let offending: Vec<_> = files
        .iter()
        .filter(|f| std::fs::read_to_string(f).is_ok_and(|t| t.contains(outside)))
        .map(|f| f.strip_prefix(root()).unwrap().display().to_string())
        .collect();
    assert!(
        offending.is_empty(),
        "files refer to {outside}: {offending:?}"
    );
    // The benchmark anchors' inputs are in the repository.
    for f in [
        "bench/lammps_bed2d.in",
        "bench/openfoam_cavity.sh",
        "docs/model.md",
    ] {
        assert!(root().join(f).is_file(), "{f} is missing");
    }
}
