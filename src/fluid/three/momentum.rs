//! The momentum stage of the 3D fluid (step 2 of [`super`]): for each face component q (u, v or w)
//!
//!   q* = q + Δt (−A(q) + ν L(q) + f),
//!   A(q) = Σ_a (F_a(far) − F_a(near))/Δ_a,   F_a = U_a · q_face(U_a),
//!   L(q) = Σ_a (q_{+1} − 2 q + q_{−1})/Δ_a²,
//!
//! with q_face van Leer's TVD face value (or first-order upwind) from the four nodes around the face
//! ([`crate::fluid::face_value`]), the advecting velocity U_a along the component's own axis the
//! average of the component's two neighbouring nodes, across it the other component averaged over
//! the two faces of the edge (Harlow & Welch 1965), f the applied acceleration plus, for w, the
//! buoyancy −(ρ̄ − ρw)/ρw g with ρ̄ the mean of the two cells the face separates.
//!
//! The stage runs row by row along x on slices (no bounds checks, no branches: the limiter is a
//! select), in jobs of whole z planes ([`crate::work`]), compiled for the build's baseline and with
//! AVX2 ([`crate::work::avx2`]). Every node does the same IEEE operations in the same order as the
//! node-by-node form of the equations (the test below keeps that form), so neither the jobs nor the
//! copy chosen changes a bit.

use super::{plane_pieces, Field3, Fluid3};
use crate::fluid::{face_value, Advection};
use crate::math::Real;
use crate::work::{self, Job};

/// The constants of one component's update.
#[derive(Debug, Clone, Copy)]
struct Coefficients {
    dt: Real,
    nu: Real,
    h: [Real; 3],
    h2: [Real; 3],
    a0: Real,
    g: Real,
    rho_w: Real,
}

/// The inputs of one row of `n` nodes: the component's neighbours −2, −1, +1, +2 along each axis,
/// the node itself, for each axis across the component the other component at the far face's two
/// ends and the near face's two ends, the applied acceleration, and for w the densities below and
/// above the face.
struct Row<'a> {
    own: [[&'a [Real]; 4]; 3],
    centre: &'a [Real],
    across: [[&'a [Real]; 4]; 3],
    accel: &'a [Real],
    rho: [&'a [Real]; 2],
}

/// q* for one row: the equations of the module, in the node-by-node order of their terms.
#[inline(always)]
fn row_update<const C: usize, const VAN_LEER: bool>(
    k: &Coefficients,
    r: &Row<'_>,
    out: &mut [Real],
) {
    let n = out.len();
    let scheme = Advection::chosen(VAN_LEER);
    let centre = &r.centre[..n];
    let own = r.own.map(|s| s.map(|s| &s[..n]));
    let across = r.across.map(|s| s.map(|s| &s[..n]));
    let accel = &r.accel[..n];
    let (below, above) = (&r.rho[0][..n], &r.rho[1][..n]);
    for t in 0..n {
        let q0 = centre[t];
        let mut adv = 0.0;
        let mut lap = 0.0;
        for a in 0..3 {
            let (qm2, qm1, qp1, qp2) = (own[a][0][t], own[a][1][t], own[a][2][t], own[a][3][t]);
            let (far, near) = if a == C {
                (0.5 * (q0 + qp1), 0.5 * (qm1 + q0))
            } else {
                (
                    0.5 * (across[a][0][t] + across[a][1][t]),
                    0.5 * (across[a][2][t] + across[a][3][t]),
                )
            };
            let ff = far * face_value(scheme, qm1, q0, qp1, qp2, far);
            let fnr = near * face_value(scheme, qm2, qm1, q0, qp1, near);
            adv += (ff - fnr) / k.h[a];
            lap += (qp1 - 2.0 * q0 + qm1) / k.h2[a];
        }
        let mut f = k.a0 + accel[t];
        if C == 2 {
            let rho = 0.5 * (below[t] + above[t]);
            f -= (rho - k.rho_w) / k.rho_w * k.g;
        }
        out[t] = q0 + k.dt * (-adv + k.nu * lap + f);
    }
}

/// The rows (j, k) of one job of component `C`, `out` holding the job's z planes from `first`.
struct Planes<'a> {
    fluid: &'a Fluid3,
    k: Coefficients,
    /// The nodes along x updated in each row, and the rows along y.
    i: (usize, usize),
    j: (usize, usize),
    /// The job's planes and the flat index of its first node.
    planes: (usize, usize),
    first: usize,
}

impl Planes<'_> {
    #[inline(always)]
    fn run<const C: usize, const VAN_LEER: bool>(&self, out: &mut [Real]) {
        let f = self.fluid;
        let q = &f.vel[C];
        let n = self.i.1 - self.i.0;
        let s = [q.stride(0), q.stride(1), q.stride(2)];
        for kk in self.planes.0..self.planes.1 {
            for jj in self.j.0..self.j.1 {
                let (i, j, k) = (self.i.0 as isize, jj as isize, kk as isize);
                let m = q.idx(i, j, k);
                let line = |at: usize| &q.data[at..at + n];
                let own = s.map(|st| {
                    [
                        line(m - 2 * st),
                        line(m - st),
                        line(m + st),
                        line(m + 2 * st),
                    ]
                });
                let centre = line(m);
                let mut across = [[centre; 4]; 3];
                for (a, slot) in across.iter_mut().enumerate() {
                    if a == C {
                        continue;
                    }
                    let o = &f.vel[a];
                    let (sa, sc) = (o.stride(a), o.stride(C));
                    let mo = o.idx(i, j, k);
                    let l = |at: usize| &o.data[at..at + n];
                    *slot = [l(mo + sa), l(mo + sa - sc), l(mo), l(mo - sc)];
                }
                let accel = &f.accel[C].data[m..m + n];
                let rho = if C == 2 {
                    let (b, h) = (f.rho.idx(i, j, k - 1), f.rho.idx(i, j, k));
                    [&f.rho.data[b..b + n], &f.rho.data[h..h + n]]
                } else {
                    [centre; 2]
                };
                let r = Row {
                    own,
                    centre,
                    across,
                    accel,
                    rho,
                };
                let o = m - self.first;
                row_update::<C, VAN_LEER>(&self.k, &r, &mut out[o..o + n]);
            }
        }
    }

    fn dispatch<const C: usize>(&self, van_leer: bool, out: &mut [Real]) {
        #[cfg(target_arch = "x86_64")]
        if work::avx2(true) {
            // SAFETY: `work::avx2` returned true: the processor has AVX2, which the function is
            // compiled for.
            unsafe {
                if van_leer {
                    self.run_avx2::<C, true>(out)
                } else {
                    self.run_avx2::<C, false>(out)
                }
            }
            return;
        }
        if van_leer {
            self.run::<C, true>(out)
        } else {
            self.run::<C, false>(out)
        }
    }

    /// [`Planes::run`] with AVX2 enabled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2<const C: usize, const VAN_LEER: bool>(&self, out: &mut [Real]) {
        self.run::<C, VAN_LEER>(out)
    }
}

impl Fluid3 {
    /// The provisional component `c` into `out` (a field of its shape), ghosts filled before: the
    /// nodes the stage does not update (the walls' normal nodes, the ghosts) are copied from q.
    pub(super) fn momentum_into(&self, c: usize, dt: Real, out: &mut Field3) {
        let q = &self.vel[c];
        debug_assert_eq!(out.n, q.n);
        out.data.copy_from_slice(&q.data);
        let n = q.n;
        let walled_own = !(c == 1 && self.grid.periodic_y);
        let mut lo = [0; 3];
        let mut hi = n;
        if walled_own {
            lo[c] = 1;
            hi[c] = n[c] - 1;
        }
        let h = self.grid.size;
        let k = Coefficients {
            dt,
            nu: self.params.viscosity,
            h,
            h2: h.map(|h| h * h),
            a0: self.params.acceleration[c],
            g: self.params.gravity,
            rho_w: self.params.density,
        };
        let van_leer = self.params.advection == Advection::VanLeer;
        let jobs: Vec<Job<'_>> = plane_pieces(&mut out.data, q.stride(2), (lo[2], hi[2]))
            .into_iter()
            .map(|(piece, planes, first)| -> Job<'_> {
                let planes = Planes {
                    fluid: self,
                    k,
                    i: (lo[0], hi[0]),
                    j: (lo[1], hi[1]),
                    planes,
                    first,
                };
                Box::new(move || match c {
                    0 => planes.dispatch::<0>(van_leer, piece),
                    1 => planes.dispatch::<1>(van_leer, piece),
                    _ => planes.dispatch::<2>(van_leer, piece),
                })
            })
            .collect();
        self.workers.run(jobs);
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Fluid3Parameters, Grid3, Walls3};
    use super::*;
    use crate::fluid::Wall;

    /// The stage node by node, as the equations of the module are written.
    fn reference(f: &Fluid3, c: usize, dt: Real) -> Field3 {
        let q = &f.vel[c];
        let mut out = q.clone();
        let scheme = f.params.advection;
        let h = f.grid.size;
        let s = [q.stride(0), q.stride(1), q.stride(2)];
        let n = q.n;
        let walled_own = !(c == 1 && f.grid.periodic_y);
        let (lo, hi) = if walled_own { (1, n[c] - 1) } else { (0, n[c]) };
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let node = [i, j, k];
                    if node[c] < lo || node[c] >= hi {
                        continue;
                    }
                    let (ii, jj, kk) = (i as isize, j as isize, k as isize);
                    let m = q.idx(ii, jj, kk);
                    let d = &q.data;
                    let q0 = d[m];
                    let (mut adv, mut lap) = (0.0, 0.0);
                    for a in 0..3 {
                        let st = s[a];
                        let (qm2, qm1, qp1, qp2) =
                            (d[m - 2 * st], d[m - st], d[m + st], d[m + 2 * st]);
                        let (far, near) = if a == c {
                            (0.5 * (q0 + qp1), 0.5 * (qm1 + q0))
                        } else {
                            let o = &f.vel[a];
                            let mut at = [ii, jj, kk];
                            at[a] += 1;
                            let f0 = o.at(at[0], at[1], at[2]);
                            at[c] -= 1;
                            let f1 = o.at(at[0], at[1], at[2]);
                            let mut at = [ii, jj, kk];
                            let n0 = o.at(at[0], at[1], at[2]);
                            at[c] -= 1;
                            let n1 = o.at(at[0], at[1], at[2]);
                            (0.5 * (f0 + f1), 0.5 * (n0 + n1))
                        };
                        let ff = far * face_value(scheme, qm1, q0, qp1, qp2, far);
                        let fnr = near * face_value(scheme, qm2, qm1, q0, qp1, near);
                        adv += (ff - fnr) / h[a];
                        lap += (qp1 - 2.0 * q0 + qm1) / (h[a] * h[a]);
                    }
                    let mut force = f.params.acceleration[c] + f.accel[c].at(ii, jj, kk);
                    if c == 2 {
                        let rho = 0.5 * (f.rho.at(ii, jj, kk - 1) + f.rho.at(ii, jj, kk));
                        force -= (rho - f.params.density) / f.params.density * f.params.gravity;
                    }
                    out.data[m] = q0 + dt * (-adv + f.params.viscosity * lap + force);
                }
            }
        }
        out
    }

    #[test]
    fn momentum_rows_give_the_bits_of_the_node_by_node_equations() {
        let mut rng = crate::rng::SplitMix64::new(11);
        for (cells, periodic, scheme) in [
            ([7, 5, 6], false, Advection::VanLeer),
            ([6, 8, 5], true, Advection::VanLeer),
            ([5, 4, 9], false, Advection::Upwind),
        ] {
            let grid = Grid3 {
                cells,
                size: [0.011, 0.013, 0.007],
                periodic_y: periodic,
            };
            let walls = Walls3 {
                floor_lid: [Wall::NoSlip, Wall::Moving(0.3)],
                ..Walls3::tank()
            };
            let params = Fluid3Parameters {
                advection: scheme,
                acceleration: [0.1, -0.2, 0.05],
                ..Fluid3Parameters::default()
            };
            let mut f = Fluid3::new(grid, walls, params).unwrap();
            for c in 0..3 {
                f.vel[c]
                    .data
                    .iter_mut()
                    .for_each(|v| *v = rng.uniform() - 0.5);
                f.accel[c]
                    .data
                    .iter_mut()
                    .for_each(|v| *v = rng.uniform() - 0.5);
            }
            f.rho
                .data
                .iter_mut()
                .for_each(|v| *v = 998.0 + 30.0 * rng.uniform());
            f.fill_ghosts();
            for c in 0..3 {
                let mut out = f.vel[c].clone();
                out.data.fill(Real::NAN);
                f.momentum_into(c, 1e-3, &mut out);
                let want = reference(&f, c, 1e-3);
                let bits = |x: &Field3| x.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&out),
                    bits(&want),
                    "{cells:?} periodic {periodic} component {c}"
                );
            }
        }
    }
}
