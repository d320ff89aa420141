//! Contract: the MGPCG pressure solver reaches a relative residual of 1e-8 with a convergence factor
//! per cycle that does not grow with the grid, so the iteration count stays bounded and the cost of a
//! solve is linear in the number of cells (each cycle is O(N)). Also on the elongated tank grids of
//! the dump and on odd, non-power-of-two and periodic grids: each coarsens down to a coarsest level
//! of a few dozen cells (a thin strip for extreme aspect ratios) (solved directly) and converges at the rate of the square grids.

use dumpsim::fluid::pressure::PressureSolver;

fn solve(nx: usize, nz: usize) -> (usize, f64) {
    solve_with(nx, nz, false)
}

fn solve_with(nx: usize, nz: usize, periodic: bool) -> (usize, f64) {
    let (dx, dz) = (1.0 / nx as f64, 1.0 / nx as f64);
    // The multigrid itself, also on the grids where solves start with the direct solve.
    let mut s = PressureSolver::new(nx, nz, dx, dz, periodic, None)
        .unwrap()
        .without_direct();
    // Coarsened down to a strip at most 2 cells wide (its banded factor costs O(cells)); the default
    // tanks and any grid of aspect ratio up to 16 end at a few dozen cells.
    let (cx, cz) = s.coarsest_cells();
    let aspect = nx.max(nz) as f64 / nx.min(nz) as f64;
    assert!(
        cx.min(cz) <= 2 && (aspect > 16.0 || cx * cz <= 64),
        "{nx}x{nz}: coarsest level {cx}x{cz}"
    );
    s.tolerance = 1e-8;
    // A smooth right-hand side plus a point source: all scales present.
    let mut b: Vec<f64> = (0..nx * nz)
        .map(|k| {
            let (i, j) = (k % nx, k / nx);
            ((i as f64 + 0.5) * dx * 7.0).sin() * ((j as f64 + 0.5) * dz * 3.0).cos()
        })
        .collect();
    b[nx * nz / 3] += 100.0;
    let mut x = vec![0.0; nx * nz];
    let st = s.solve(&mut b, &mut x).unwrap();
    assert!(st.final_residual <= 1e-8);
    (st.iterations, st.factor_per_cycle())
}

#[test]
fn iterations_and_convergence_factor_do_not_grow_with_the_grid() {
    let mut its = vec![];
    for n in [32, 64, 128, 256, 512] {
        let (it, factor) = solve(n, n);
        println!("{n}x{n}: {it} iterations, factor {factor:.3} per cycle");
        assert!(factor < 0.2, "{n}x{n}: factor {factor:.3}");
        its.push(it);
    }
    assert!(
        its.iter().max().unwrap() - its.iter().min().unwrap() <= 2,
        "iterations {its:?}"
    );
}

#[test]
fn tank_odd_and_periodic_grids_converge_like_square_ones() {
    let (square_its, square_factor) = solve(256, 256);
    // The tanks of 10, 30 and 50 cm at 5 mm cells, odd and prime sizes, a thin strip, periodic
    // channels of odd and even width.
    for (nx, nz, periodic) in [
        (400, 20, false),
        (400, 60, false),
        (400, 100, false),
        (401, 101, false),
        (333, 77, false),
        (1009, 13, false),
        (97, 300, false),
        (4, 128, true),
        (255, 64, true),
    ] {
        let (it, factor) = solve_with(nx, nz, periodic);
        println!("{nx}x{nz} periodic {periodic}: {it} iterations, factor {factor:.3} per cycle (256x256: {square_its}, {square_factor:.3})");
        assert!(
            factor < 0.2 && it <= square_its + 2,
            "{nx}x{nz}: {it} iterations, factor {factor:.3}"
        );
    }
}
