//! Contract: a single 3 mm grain released from rest in still water settles at the terminal speed of
//! the paper's drag law, w_t = sqrt(36ν²/d² + (2/3) R g d) − 6ν/d = 0.1782 m/s (docs/model.md §1.2),
//! within 1 %.

use dumpsim::coupling::drag::paper_terminal_speed;
use dumpsim::coupling::FluidInput;
use dumpsim::dem::grain_set::GrainSet;
use dumpsim::dem::wall::WallSet;
use dumpsim::dem::{DemParameters, DemWorld};
use dumpsim::math::vector;
use dumpsim::scenario::Scenario;

#[test]
fn three_millimetre_grain_settles_at_the_closed_form_speed() {
    let s = Scenario::default();
    let mut g = GrainSet::new();
    g.push(vector(0.5, 1.0), 0.003, 2650.0);
    let mut medium = s.medium();
    if let dumpsim::coupling::drag::Medium::Water(w) = &mut medium {
        w.surface = 2.0; // deep enough to fall for a second
    }
    let params = DemParameters {
        contact: s.contact_parameters(),
        gravity: 9.81,
        dt: s.dem_time_step(),
        skin: 0.00075,
        medium,
        domain: None,
    };
    let mut w = DemWorld::new(g, WallSet::default(), params).unwrap();
    while w.time() < 1.0 {
        w.step(FluidInput::Still).unwrap();
    }
    let closed = paper_terminal_speed(0.003, 2650.0, 998.2, 1.004e-6, 9.81);
    assert!((closed - 0.1782).abs() < 5e-5, "closed form {closed}");
    let v = -w.grains().velocity[0].y;
    assert!(
        (v / closed - 1.0).abs() < 0.01,
        "settling speed {v:.5} m/s, closed form {closed:.5} m/s"
    );
    assert!(w.grains().velocity[0].x.abs() < 1e-12);
}
