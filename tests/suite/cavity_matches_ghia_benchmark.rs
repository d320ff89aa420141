//! Contract: the lid-driven cavity reproduces the centre-line velocity profiles of Ghia, Ghia & Shin
//! (1982), tabulated in `tests/data/ghia1982_cavity.csv`: within 0.01 U at Re = 100 on 64 × 64 cells
//! and within 0.015 U at Re = 1000 on 128 × 128 cells. (Ghia's own values come from a 129 × 129
//! second-order solution; Botella & Peyret (1998) find them off by up to about 0.01 U at Re = 1000.)

use dumpsim::fluid::setups::{cavity, cavity_centrelines, interpolate, run_cavity};

struct Ghia {
    y: Vec<f64>,
    u: Vec<f64>,
    x: Vec<f64>,
    v: Vec<f64>,
}

fn ghia(re100: bool) -> Ghia {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/ghia1982_cavity.csv"
    ))
    .unwrap();
    let mut g = Ghia {
        y: vec![],
        u: vec![],
        x: vec![],
        v: vec![],
    };
    for line in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let c: Vec<f64> = line.split(',').map(|s| s.trim().parse().unwrap()).collect();
        g.y.push(c[0]);
        g.u.push(if re100 { c[1] } else { c[2] });
        g.x.push(c[3]);
        g.v.push(if re100 { c[4] } else { c[5] });
    }
    g
}

fn errors(re: f64, n: usize, end: f64) -> (f64, f64) {
    let mut f = cavity(re, n).unwrap();
    run_cavity(&mut f, end, 0.5).unwrap();
    let (u, w) = cavity_centrelines(&f);
    let g = ghia(re == 100.0);
    let eu =
        g.y.iter()
            .zip(&g.u)
            .map(|(&y, &r)| (interpolate(&u, y) - r).abs())
            .fold(0.0, f64::max);
    let ev =
        g.x.iter()
            .zip(&g.v)
            .map(|(&x, &r)| (interpolate(&w, x) - r).abs())
            .fold(0.0, f64::max);
    println!("Re {re}, {n}x{n}, t = {end}: max |u - Ghia| = {eu:.4}, max |v - Ghia| = {ev:.4}");
    (eu, ev)
}

#[test]
fn re100_centrelines_match_ghia_on_64_cells() {
    let (eu, ev) = errors(100.0, 64, 15.0);
    assert!(eu < 0.01 && ev < 0.01, "u error {eu}, v error {ev}");
}

#[test]
fn re1000_centrelines_match_ghia_on_128_cells() {
    let (eu, ev) = errors(1000.0, 128, 40.0);
    assert!(eu < 0.015 && ev < 0.015, "u error {eu}, v error {ev}");
}
