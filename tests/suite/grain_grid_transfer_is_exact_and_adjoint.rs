//! Contract (docs/model.md §2.4, §5): interpolation reproduces linear fields exactly; spreading is the
//! exact transpose of interpolation, ⟨spread f, g⟩ = ⟨f, interp g⟩; the deposited solid fraction
//! integrates to the grains' volume.

use dumpsim::coupling::deposition::GridCoupling;
use dumpsim::fluid::grid::{Location, MacGrid};
use dumpsim::math::{vector, Vector};
use dumpsim::rng::SplitMix64;

fn setup() -> (GridCoupling, Vec<Vector>) {
    let grid = MacGrid {
        nx: 40,
        nz: 20,
        dx: 0.005,
        dz: 0.005,
    };
    let c = GridCoupling::new(grid, 0.003, 0.003);
    let mut r = SplitMix64::new(9);
    let pts = (0..300)
        .map(|_| vector(r.range(0.0, 0.2), r.range(0.0, 0.1)))
        .collect();
    (c, pts)
}

#[test]
fn bilinear_interpolation_is_exact_for_linear_fields() {
    let (c, pts) = setup();
    for loc in [Location::UFace, Location::WFace, Location::Cell] {
        let (ni, nj) = c.grid.nodes(loc);
        let (ox, oz) = c.grid.origin(loc);
        let lin = |x: f64, z: f64| 3.0 + 2.0 * x - 5.0 * z;
        let mut f = vec![0.0; ni * nj];
        for j in 0..nj {
            for i in 0..ni {
                f[j * ni + i] = lin(ox + i as f64 * c.grid.dx, oz + j as f64 * c.grid.dz);
            }
        }
        let (x1, z1) = (
            ox + (ni - 1) as f64 * c.grid.dx,
            oz + (nj - 1) as f64 * c.grid.dz,
        );
        for p in pts
            .iter()
            .filter(|p| p.x >= ox && p.x <= x1 && p.y >= oz && p.y <= z1)
        {
            let v = c.interpolate(loc, &f, *p);
            assert!((v - lin(p.x, p.y)).abs() < 1e-13, "{loc:?} at {p:?}");
        }
    }
}

#[test]
fn spreading_is_the_transpose_of_interpolation() {
    let (c, pts) = setup();
    let mut r = SplitMix64::new(4);
    for loc in [Location::UFace, Location::WFace, Location::Cell] {
        let (ni, nj) = c.grid.nodes(loc);
        let f: Vec<f64> = pts.iter().map(|_| r.range(-1.0, 1.0)).collect();
        let g: Vec<f64> = (0..ni * nj).map(|_| r.range(-1.0, 1.0)).collect();
        let sf = c.spread(loc, &pts, &f);
        let ig = c.interpolate_smoothed(loc, &g, &pts);
        let lhs: f64 = sf.iter().zip(&g).map(|(a, b)| a * b).sum();
        let rhs: f64 = f.iter().zip(&ig).map(|(a, b)| a * b).sum();
        assert!(
            (lhs - rhs).abs() < 1e-12 * lhs.abs().max(1.0),
            "{loc:?}: {lhs} vs {rhs}"
        );
    }
}

#[test]
fn solid_fraction_integrates_to_the_grain_volume() {
    let (c, pts) = setup();
    let d: f64 = 0.003;
    let v = std::f64::consts::PI * d.powi(3) / 6.0;
    let vols = vec![v; pts.len()];
    let dens = vec![2650.0; pts.len()];
    let dep = c.deposit(&pts, &vols, &dens, 998.2);
    assert_eq!(dep.clipped, 0);
    let integral: f64 = dep.solid_fraction.iter().sum::<f64>() * c.grid.dx * c.grid.dz * c.slab;
    let total = v * pts.len() as f64;
    assert!(
        (integral / total - 1.0).abs() < 1e-12,
        "{integral} vs {total}"
    );
    // ρ = ρw + (ρs − ρw) φ cell by cell for a single grain density.
    for (p, r) in dep.solid_fraction.iter().zip(&dep.density) {
        assert!((r - (998.2 + (2650.0 - 998.2) * p)).abs() < 1e-9);
    }
}

#[test]
fn one_grain_crossing_a_face_changes_phi_smoothly() {
    // The bare cloud-in-cell kernel would change φ of a cell by ~0.19 per cell of travel; the
    // smoothed kernel spreads it over ≥ 3 diameters, so the peak φ of one grain stays far below.
    let (c, _) = setup();
    let d: f64 = 0.003;
    let v = std::f64::consts::PI * d.powi(3) / 6.0;
    let bare = v / (c.grid.dx * c.grid.dz * c.slab);
    let dep = c.deposit(&[vector(0.1025, 0.05)], &[v], &[2650.0], 998.2);
    let peak = dep.solid_fraction.iter().fold(0.0f64, |m, &p| m.max(p));
    assert!(peak < 0.5 * bare, "peak φ {peak:.3}, bare CIC {bare:.3}");
}
