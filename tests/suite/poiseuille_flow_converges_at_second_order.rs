//! Contract: plane Poiseuille flow driven by a uniform acceleration G between no-slip plates matches
//! the parabola u(z) = G z (H − z)/(2ν), and the error falls at second order under refinement
//! (the ghost-cell no-slip condition is second-order accurate).

use dumpsim::fluid::setups::poiseuille;

fn max_error(nz: usize) -> f64 {
    let (h, nu, g) = (1.0, 1.0, 8.0);
    let mut f = poiseuille(h, nz, nu, g).unwrap();
    let dt = 0.5 * f.stable_dt();
    // The slowest mode decays as exp(−π² ν t / H²): t = 4 leaves e^−39.
    while f.time() < 4.0 {
        f.step(dt).unwrap();
    }
    let mut e: f64 = 0.0;
    for j in 0..nz {
        let z = (j as f64 + 0.5) * h / nz as f64;
        let exact = g * z * (h - z) / (2.0 * nu);
        for i in 0..4 {
            e = e.max((f.u.at(i, j as isize) - exact).abs());
        }
    }
    e
}

#[test]
fn parabolic_profile_with_second_order_convergence() {
    let e: Vec<f64> = [8, 16, 32].iter().map(|&n| max_error(n)).collect();
    println!("Poiseuille max errors (u_max = 1): {e:?}");
    assert!(e[2] < 2e-3, "error on 32 cells {:.3e}", e[2]);
    for k in 0..2 {
        let order = (e[k] / e[k + 1]).log2();
        assert!(
            (1.8..2.3).contains(&order),
            "observed order {order:.2} between refinements"
        );
    }
}
