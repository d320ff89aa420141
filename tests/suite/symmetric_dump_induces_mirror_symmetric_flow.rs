//! Contract (PAPER Fig. 4, docs/model.md §4.1): the flow induced by a symmetric dump is mirror-symmetric
//! about the release centre x = W/2: u(W/2 + s) = −u(W/2 − s) and w(W/2 + s) = w(W/2 − s).
//! The load is made exactly symmetric (the settled grains left of the centre and their mirror images).
//! Floating-point sums are not mirror-ordered, so grain motion departs from exact symmetry at round-off
//! (measured: 7e-9 of the flow after 30 ms), and collisions in the dense falling lump amplify that
//! chaotically, grain by grain. The large circulation of Fig. 4 is what must stay symmetric: the
//! antisymmetric part of the velocity field, in the L2 norm over the tank, must stay below 5 % of the
//! field's norm through 0.3 s after release (the time of Fig. 4), in density coupling (the paper's
//! Fig. 4 model). Momentum coupling forces the fluid grain by grain and so inherits more of the
//! grain-scale chaos (5.2 % when this test was first written); its bound is 10 %: the antisymmetric
//! part then holds at most 1 % of the kinetic energy, where a field with unrelated halves would hold
//! half of it (√½ ≈ 71 % of the norm).

use dumpsim::cosim::driver::DemSide;
use dumpsim::cosim::driver::{run_released, NoClock, Observer};
use dumpsim::cosim::fluid_side::{CouplingMode, FluidSide};
use dumpsim::dem::grain_set::GrainSet;
use dumpsim::math::vector;
use dumpsim::scenario::barge::BargeDump;
use dumpsim::scenario::Scenario;

#[derive(Default)]
struct Asymmetry {
    worst: f64,
    peak: f64,
}

impl Observer for Asymmetry {
    fn interval(&mut self, _k: u64, _dem: &DemSide, f: &FluidSide) {
        let fl = &f.fluid;
        let (nx, nz) = (fl.grid.nx as isize, fl.grid.nz as isize);
        let (mut peak, mut norm, mut anti): (f64, f64, f64) = (0.0, 0.0, 0.0);
        for j in 0..nz {
            for i in 0..=nx {
                let (a, b) = (fl.u.at(i, j), fl.u.at(nx - i, j));
                peak = peak.max(a.abs());
                norm += a * a;
                anti += 0.25 * (a + b) * (a + b);
            }
            for i in 0..nx {
                let (a, b) = (fl.w.at(i, j), fl.w.at(nx - 1 - i, j));
                peak = peak.max(a.abs());
                norm += a * a;
                anti += 0.25 * (a - b) * (a - b);
            }
        }
        self.peak = self.peak.max(peak);
        if norm > 0.0 {
            self.worst = self.worst.max((anti / norm).sqrt());
        }
    }
}

#[test]
fn flow_is_mirror_symmetric_about_the_release_centre() {
    for (mode, bound) in [
        (CouplingMode::Density, 0.05),
        (CouplingMode::Momentum, 0.10),
    ] {
        let mut s = Scenario::default();
        s.coupling.mode = mode;
        s.run.end_time = 0.3;
        let mut dump = BargeDump::new(&s).unwrap();
        let fill = dump.fill(&mut |_| {}).unwrap();
        let xc = s.barge.center;
        let g = &dump.world.grains();
        let mut sym = GrainSet::new();
        for i in 0..g.len() {
            let p = g.position[i];
            if p.x + g.radius[i] < xc {
                sym.push(p, g.diameter(i), g.density[i]);
                sym.push(vector(2.0 * xc - p.x, p.y), g.diameter(i), g.density[i]);
            }
        }
        *dump.world.grains_mut() = sym;
        dump.world.invalidate_neighbors();
        dump.release();
        let mut obs = Asymmetry::default();
        run_released(dump, fill, &mut obs, &mut NoClock).unwrap();
        println!("{mode:?}: largest velocity {:.4} m/s, antisymmetric part at most {:.3e} of the L2 norm", obs.peak, obs.worst);
        assert!(obs.peak > 0.01, "{mode:?}: no flow was induced");
        assert!(
            obs.worst < bound,
            "{mode:?}: antisymmetric part {:.3e} of the norm (bound {bound})",
            obs.worst
        );
    }
}
