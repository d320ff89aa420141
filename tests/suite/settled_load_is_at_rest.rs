//! Contract: the load rained into the closed barge settles at rest, keeps every grain (inside the
//! barge, mass unchanged), and its overlaps stay below 1 % of the diameter.
//! Independent estimate: the deepest grain carries at most the weight of its column, ~20 grains ×
//! m g ≈ 7e-3 N, an overlap of F/K_n ≈ 4e-7 m = 0.01 % of d — well inside the bound.

use dumpsim::scenario::barge::BargeDump;
use dumpsim::scenario::Scenario;

#[test]
fn rained_in_load_settles_at_rest_without_losing_grains_or_deep_overlaps() {
    let s = Scenario::default();
    let mut dump = BargeDump::new(&s).unwrap();
    let mass0 = dump.world.grains().total_mass();
    let report = dump.fill(&mut |_| {}).unwrap();
    let g = &dump.world.grains();
    assert_eq!(g.len(), s.grains.count);
    assert_eq!(g.total_mass(), mass0);
    assert!(
        report.max_speed < s.fill.rest_speed,
        "largest speed {}",
        report.max_speed
    );
    let d = 0.003;
    assert!(
        report.max_overlap < 0.01 * d,
        "largest overlap {:.3e} m",
        report.max_overlap
    );
    let (x0, x1) = (
        s.barge.center - 0.5 * s.barge.inner_width,
        s.barge.center + 0.5 * s.barge.inner_width,
    );
    for i in 0..g.len() {
        let p = g.position[i];
        assert!(
            p.x - g.radius[i] > x0 - 1e-4 && p.x + g.radius[i] < x1 + 1e-4,
            "grain {} at x = {}",
            g.id[i],
            p.x
        );
        assert!(
            p.y - g.radius[i] > s.water.depth - 1e-4,
            "grain {} below the bottom",
            g.id[i]
        );
    }
    // Ids stay unique and stable.
    let mut ids = g.id.clone();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), g.len());
}
