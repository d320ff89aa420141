//! Contract: the cell-grid Verlet list finds every contact an O(N²) all-pairs search finds, lists
//! each pair once (a pair listed twice would double its contact force) and only pairs within the
//! list's reach, and a forced rebuild in the middle of a run changes no bit of the result (the contact history is
//! carried over).

use dumpsim::coupling::FluidInput;
use dumpsim::dem::bench_bed::hex_bed;
use dumpsim::math::Real;

#[test]
fn listed_pairs_cover_every_overlapping_pair() {
    let mut w = hex_bed(30, 15, 3).unwrap();
    for _ in 0..200 {
        w.step(FluidInput::Still).unwrap();
    }
    let g = &w.grains();
    let nl = w.neighbors();
    let mut pairs = vec![];
    for i in 0..g.len() {
        for k in nl.start[i] as usize..nl.start[i + 1] as usize {
            pairs.push((i, nl.partner[k] as usize));
        }
    }
    // Each pair once, as (i, j) with i < j: sorted, no two entries are equal.
    assert!(pairs.iter().all(|&(i, j)| i < j), "a pair listed as (j, i)");
    pairs.sort_unstable();
    if let Some(w) = pairs.windows(2).find(|w| w[0] == w[1]) {
        panic!("pair {:?} is listed twice", w[0]);
    }
    // Only pairs the list may hold: closer than the sum of radii plus the skin.
    let dmax = g.radius.iter().copied().fold(0.0, Real::max) * 2.0;
    for &(i, j) in &pairs {
        let d: Real = (g.position[j] - g.position[i]).norm();
        assert!(
            d < g.radius[i] + g.radius[j] + dmax,
            "pair ({i}, {j}) is {d} apart, beyond any skin"
        );
    }
    let listed: std::collections::BTreeSet<_> = pairs.iter().copied().collect();
    let mut touching = 0;
    for i in 0..g.len() {
        for j in i + 1..g.len() {
            let d: Real = (g.position[j] - g.position[i]).norm();
            if d < g.radius[i] + g.radius[j] {
                touching += 1;
                assert!(
                    listed.contains(&(i, j)),
                    "pair ({i}, {j}) overlaps but is not listed"
                );
            }
        }
    }
    assert!(
        touching > g.len(),
        "a dense bed has more contacts than grains: {touching}"
    );
}

#[test]
fn rebuilding_the_list_changes_no_bit() {
    let mut a = hex_bed(20, 10, 5).unwrap();
    let mut b = a.clone();
    for k in 0..300 {
        a.step(FluidInput::Still).unwrap();
        if k % 7 == 0 {
            b.invalidate_neighbors();
        }
        b.step(FluidInput::Still).unwrap();
    }
    assert!(b.neighbors().builds > a.neighbors().builds + 10);
    assert_eq!(a.digest(), b.digest());
}
