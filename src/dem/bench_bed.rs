//! The dense hexagonal bed of the LAMMPS benchmark anchor (`bench/lammps_bed2d.in`).
//!
//! LAMMPS `lattice hex 1.16` in 2D reduced units has a rectangular unit cell a × a√3 with basis atoms
//! (0, 0) and (½, ½), where the reduced density 2/(a²√3) = 1.16 gives a = 0.99773: disks of diameter 1
//! overlap their six neighbours by 1 − a ≈ 0.0023. The box spans `nx` × `ny` unit cells and atoms fill
//! the region from ½ to n − ½ cells (boundaries included): 39,701 disks for 200 × 100. Walls: floor
//! y = 0 and sides x = 0 and x = nx·a. Contact law `gran/hooke/history 2e5 NULL 50.0 NULL 0.5 0`:
//! K_n = 2e5, K_t = (2/7) K_n, normal damping force m_eff γ_n v_n with γ_n = 50, μ = 0.5, and no
//! tangential dashpot: the last argument is LAMMPS's `dampflag`, and 0 sets γ_t = 0 (its
//! `PairGranHookeHistory::settings`; the `NULL` before it, γ_t = γ_n/2, is then overridden; the walls'
//! `fix wall/gran` takes the same six arguments). Δt = 1e-4, gravity 1, skin 0.2, initial Gaussian
//! velocities at temperature 0.1.
//! LAMMPS gives a 2D sphere the mass ρ π r² (ρ = 1), and I = 0.4 m r² as here.

use super::contact_law::ContactParameters;
use super::grain_set::GrainSet;
use super::wall::WallSet;
use super::{DemError, DemParameters, DemWorld};
use crate::coupling::drag::Medium;
use crate::math::{vector, Real};
use crate::rng::SplitMix64;

/// Lattice constant of LAMMPS's 2D hex lattice at reduced density `rho`: a = sqrt(2/(ρ√3)).
pub fn hex_lattice_constant(rho: Real) -> Real {
    (2.0 / (rho * 3.0_f64.sqrt())).sqrt()
}

/// Builds the benchmark bed of `nx` × `ny` unit cells.
pub fn hex_bed(nx: usize, ny: usize, seed: u64) -> Result<DemWorld, DemError> {
    let a = hex_lattice_constant(1.16);
    let b = a * 3.0_f64.sqrt();
    let (xlo, xhi) = (0.5 * a, (nx as Real - 0.5) * a);
    let (ylo, yhi) = (0.5 * b, (ny as Real - 0.5) * b);
    let eps = 1e-9;
    // Mass ρπr² with r = ½: a sphere of diameter 1 and density 1.5 has the same mass π/4.
    let density = 1.5;
    let mut grains = GrainSet::new();
    for j in 0..ny {
        for (bx, by) in [(0.0, 0.0), (0.5, 0.5)] {
            for i in 0..nx {
                let x = (i as Real + bx) * a;
                let y = (j as Real + by) * b;
                if x >= xlo - eps && x <= xhi + eps && y >= ylo - eps && y <= yhi + eps {
                    grains.push(vector(x, y), 1.0, density);
                }
            }
        }
    }
    // Gaussian velocities at temperature 0.1 (2 degrees of freedom), zero net momentum.
    let mut rng = SplitMix64::new(seed);
    let n = grains.len();
    let m = grains.mass[0];
    let s = (0.1 / m).sqrt();
    let mut mean = vector(0.0, 0.0);
    for v in grains.velocity.iter_mut() {
        *v = vector(s * rng.normal(), s * rng.normal());
        mean += *v;
    }
    mean /= n as Real;
    for v in grains.velocity.iter_mut() {
        *v -= mean;
    }
    let walls = WallSet::tank(nx as Real * a);
    DemWorld::new(grains, walls, bed_parameters(m))
}

/// The anchor's contact law and integration for disks of mass `m`: `gran/hooke/history 2e5 NULL 50.0
/// NULL 0.5 0`, Δt = 1e-4, gravity 1, skin 0.2.
pub fn bed_parameters(m: Real) -> DemParameters {
    let kn = 2e5;
    let kt = 2.0 / 7.0 * kn;
    let meff = 0.5 * m;
    // η = m_eff γ = 2 ζ sqrt(m_eff K)  ⇒  ζ = γ sqrt(m_eff) / (2 sqrt K), for the grain pair.
    let zeta_n = 50.0 * meff.sqrt() / (2.0 * Real::sqrt(kn));
    // dampflag = 0: no tangential dashpot.
    let zeta_t = 0.0;
    DemParameters {
        contact: ContactParameters {
            normal_stiffness: kn,
            tangential_stiffness: kt,
            normal_damping_ratio: zeta_n,
            tangential_damping_ratio: zeta_t,
            friction: 0.5,
            wall_friction: 0.5,
            rolling_friction: 0.0,
            rolling_damping_ratio: 0.0,
        },
        gravity: 1.0,
        dt: 1e-4,
        skin: 0.2,
        medium: Medium::Dry,
        domain: None,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn bed_has_the_lammps_atom_count() {
        // LAMMPS reports 39,701 atoms for nx = 200, ny = 100 (bench/README.md).
        let w = super::hex_bed(200, 100, 1).unwrap();
        assert_eq!(w.grains().len(), 39_701);
    }

    #[test]
    fn bed_law_has_the_dashpots_of_lammps_with_dampflag_0() {
        // LAMMPS's gran/hooke/history damps the normal force by m_eff γ_n v_n (γ_n = 50) and, with
        // dampflag = 0, has no tangential dashpot (γ_t = 0); K_t = 2/7 K_n for the NULL, μ = 0.5.
        let w = super::hex_bed(4, 3, 1).unwrap();
        let m = w.grains().mass[0];
        let c = super::bed_parameters(m).contact;
        let meff = 0.5 * m;
        let eta_n = c.normal_damping_factor() * meff.sqrt();
        assert!((eta_n - 50.0 * meff).abs() <= 1e-12 * eta_n, "η_n {eta_n}");
        assert_eq!(c.tangential_damping_factor() * meff.sqrt(), 0.0);
        assert!((c.tangential_stiffness - 2e5 * 2.0 / 7.0).abs() <= 1e-9);
        assert_eq!((c.normal_stiffness, c.friction), (2e5, 0.5));
    }
}
