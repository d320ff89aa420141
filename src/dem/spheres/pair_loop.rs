//! The 3D pair stage's loop: the law of [`super`] for every listed pair of a run of rows, in blocks
//! of [`BLOCK`] pairs and two passes.
//!
//! A pair's arithmetic is one long chain: the distance's square root, the normal's division, the
//! springs' turn onto the contact plane (a division each), the contact point's velocity, then the
//! law. Written pair after pair, the processor can hardly start the next pair's chain before this
//! one's ends. So a first pass sets aside the pairs apart (|d|² ≥ (r_i + r_j)², about half the
//! listed pairs of a packing under a skin of d/4), gathers the separations, velocities, spins and
//! stored springs of the next block of touching pairs into one array a quantity and computes, for
//! all of them at once (the compiler takes two pairs an instruction), everything up to the law's
//! branches: |d|, n, δ, the levers, v, v_n, v_t, the
//! rolling rate and the springs' turn ([`Turn`]) on its common path. The second pass, in pair
//! order, takes each pair's law (the slider, the no-tension joint, rolling) and hands on its result.
//! Every pair still takes the same IEEE operations on the same operands as
//! [`super::onto_contact_plane`] and [`super::contact`], in the same order (no fused multiply–add;
//! the passes only move independent operations earlier), so the bits are those of the plain law
//! (unit test `pair_loop_gives_the_bits_of_the_plain_law`).

use super::neighbours::{separation, PeriodicY};
use super::{contact_law_of, Constants, ContactMotion, History, PairOut};
use crate::dem::contact_law::ContactKinematics;
use crate::dem::pairs::Law;
use crate::math::{Real, Vector3};

/// The factors of a spring's turn onto the contact plane of normal n that need only the stored
/// spring h and n: |h|², h·n and x = (h·n)²/|h|² ([`super::onto_contact_plane`] in two halves).
#[derive(Debug, Clone, Copy)]
pub(super) struct Turn {
    before: Real,
    hn: Real,
    x: Real,
}

impl Turn {
    /// The factors of `h`'s turn onto the plane normal to `n` (x is NaN for h = 0, never used).
    #[inline(always)]
    pub(super) fn of(h: Vector3, n: Vector3) -> Self {
        let before = h.norm_squared();
        let hn = h.dot(&n);
        Self {
            before,
            hn,
            x: hn * hn / before,
        }
    }

    /// `h` turned onto the plane normal to `n` at the magnitude it had, `self` being
    /// `Turn::of(h, n)`: see [`super::onto_contact_plane`].
    #[inline(always)]
    pub(super) fn apply(self, h: Vector3, n: Vector3) -> Vector3 {
        self.finish(h, n, (h - self.hn * n) * near_plane_factor(self.x))
    }

    /// [`Turn::apply`] given `near`, the projection p = h − (h·n) n times [`near_plane_factor`]:
    /// the result on the common path (0 < x < 10⁻⁴).
    #[inline(always)]
    fn finish(self, h: Vector3, n: Vector3, near: Vector3) -> Vector3 {
        if self.before == 0.0 {
            return h;
        }
        if self.x < 1e-4 {
            return near;
        }
        let p = h - self.hn * n;
        let after = p.norm_squared();
        if after == 0.0 {
            return Vector3::zeros();
        }
        p * (self.before / after).sqrt()
    }
}

/// The factor that rescales the projection to the spring's magnitude for a small turn
/// x = (h·n)²/|h|² < 10⁻⁴: 1 + x/2 + 3x²/8 + 5x³/16 (see [`super::onto_contact_plane`]).
#[inline(always)]
fn near_plane_factor(x: Real) -> Real {
    1.0 + x * (0.5 + x * (0.375 + x * 0.3125))
}

/// The spheres' kinematics the pair law reads.
#[derive(Clone, Copy)]
pub(super) struct Kinematics<'a> {
    pub(super) position: &'a [Vector3],
    pub(super) velocity: &'a [Vector3],
    pub(super) omega: &'a [Vector3],
    pub(super) radius: &'a [Real],
}

/// The pairs of rows `rows` (pairs `start[rows.start]..start[rows.end]`, whose histories and
/// constants are `hist` and `constants`), each pair's result handed to `sink(l, i, j, out)`, `l`
/// counted from the first of these pairs: the pairs in contact in pair order, those apart (an
/// empty result) as they are met; returns the pairs carrying force.
///
/// Without rolling resistance (the law's `rolling` false: μ_r = 0) every rolling spring is zero and
/// stays zero (it starts at zero, its turn keeps zero, and nothing charges it): the loop then skips
/// the rolling spring's gather and turn, whose result would be that zero.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn pair_rows(
    law: &Law,
    periodic: Option<PeriodicY>,
    g: &Kinematics<'_>,
    start: &[usize],
    partner: &[u32],
    rows: std::ops::Range<usize>,
    constants: &[Constants],
    hist: &mut [History],
    sink: impl FnMut(usize, usize, usize, &PairOut),
) -> usize {
    if law.rolling {
        pair_rows_with::<true>(
            law, periodic, g, start, partner, rows, constants, hist, sink,
        )
    } else {
        pair_rows_with::<false>(
            law, periodic, g, start, partner, rows, constants, hist, sink,
        )
    }
}

/// [`pair_rows`], with the rolling spring's work (`ROLLING`) or without.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pair_rows_with<const ROLLING: bool>(
    law: &Law,
    periodic: Option<PeriodicY>,
    g: &Kinematics<'_>,
    start: &[usize],
    partner: &[u32],
    rows: std::ops::Range<usize>,
    constants: &[Constants],
    hist: &mut [History],
    mut sink: impl FnMut(usize, usize, usize, &PairOut),
) -> usize {
    let base = start[rows.start];
    let span = start[rows.end] - base;
    let partner = &partner[base..base + span];
    let constants = &constants[..span];
    let hist = &mut hist[..span];
    let mut rows_of = RowCursor {
        start,
        base,
        row: rows.start,
    };
    let mut active = 0;
    let mut b = Block::new();
    let mut m = 0;
    for l in 0..span {
        // The pair's separation and whether it is apart, here; a pair apart carries no force (its
        // history reset, its result empty) and is handed on at once, one that touches waits in
        // the block (the active pairs reach the sink in pair order).
        let (i, j) = (rows_of.row_of(l), partner[l] as usize);
        let d = separation(g.position[i], g.position[j], periodic);
        let (ri, rj) = (g.radius[i], g.radius[j]);
        let reach = ri + rj;
        let dist2 = d.norm_squared();
        if dist2 >= reach * reach {
            hist[l] = History::default();
            sink(l, i, j, &PairOut::default());
            continue;
        }
        let h = &hist[l];
        b.pair[m] = (l, i, j);
        b.ri[m] = ri;
        b.rj[m] = rj;
        b.dist2[m] = dist2;
        let (vi, vj, wi, wj) = (g.velocity[i], g.velocity[j], g.omega[i], g.omega[j]);
        for c in 0..3 {
            b.d[c][m] = d[c];
            b.vi[c][m] = vi[c];
            b.vj[c][m] = vj[c];
            b.wi[c][m] = wi[c];
            b.wj[c][m] = wj[c];
            b.spring[0][c][m] = h.shear[c];
            if ROLLING {
                b.spring[1][c][m] = h.roll[c];
            }
        }
        m += 1;
        if m == BLOCK {
            active += b.laws::<ROLLING>(m, law, constants, hist, &mut sink);
            m = 0;
        }
    }
    active + b.laws::<ROLLING>(m, law, constants, hist, &mut sink)
}

/// Pairs a block of [`pair_rows`] takes.
const BLOCK: usize = 32;

/// The row of the pairs the first pass reaches, which come in ascending order.
struct RowCursor<'a> {
    start: &'a [usize],
    base: usize,
    row: usize,
}

impl RowCursor<'_> {
    /// The row of pair `l` (counted from `base`), not below the last asked.
    #[inline(always)]
    fn row_of(&mut self, l: usize) -> usize {
        while self.start[self.row + 1] - self.base <= l {
            self.row += 1;
        }
        self.row
    }
}

/// Per-component lanes of a 3-vector quantity.
type Lanes3 = [[Real; BLOCK]; 3];

/// One block of touching pairs, one array a quantity ("lanes"), so that the compiler takes each operation
/// for several pairs at once. Inputs: d = x_j − x_i, the radii, velocities and spins, the stored
/// shear (`spring[0]`) and rolling (`spring[1]`) springs, and |d|² = (d_x² + d_y²) + d_z².
/// [`Block::lanes`] computes, in the order of [`super::contact`] and [`Turn`]: |d|, n = d (1/|d|), δ = r_i + r_j −
/// |d|, l = r − δ/2, v = (v_i − v_j) + (l_i ω_i + l_j ω_j) × n, v_n, v_t, the rolling rate and each
/// spring's turn factors with its common-path result.
struct Block {
    /// Each slot's pair (its index among the run's pairs) and spheres.
    pair: [(usize, usize, usize); BLOCK],
    d: Lanes3,
    ri: [Real; BLOCK],
    rj: [Real; BLOCK],
    vi: Lanes3,
    vj: Lanes3,
    wi: Lanes3,
    wj: Lanes3,
    spring: [Lanes3; 2],
    dist2: [Real; BLOCK],
    n: Lanes3,
    overlap: [Real; BLOCK],
    li: [Real; BLOCK],
    lj: [Real; BLOCK],
    vn: [Real; BLOCK],
    vt: Lanes3,
    rolling_rate: Lanes3,
    /// Per spring: |h|², h·n, x.
    turn: [Lanes3; 2],
    /// Per spring: the turn's common-path result (see [`Turn::finish`]).
    near: [Lanes3; 2],
}

impl Block {
    fn new() -> Self {
        let z = [0.0; BLOCK];
        Self {
            pair: [(0, 0, 0); BLOCK],
            d: [z; 3],
            ri: z,
            rj: z,
            vi: [z; 3],
            vj: [z; 3],
            wi: [z; 3],
            wj: [z; 3],
            spring: [[z; 3]; 2],
            dist2: z,
            n: [z; 3],
            overlap: z,
            li: z,
            lj: z,
            vn: z,
            vt: [z; 3],
            rolling_rate: [z; 3],
            turn: [[z; 3]; 2],
            near: [[z; 3]; 2],
        }
    }

    /// The lanes of the first `m` slots (the rolling spring's turn only with `ROLLING`).
    #[inline(always)]
    fn lanes<const ROLLING: bool>(&mut self, m: usize) {
        for o in 0..m {
            let d = [self.d[0][o], self.d[1][o], self.d[2][o]];
            let dist = self.dist2[o].sqrt();
            let inv = 1.0 / dist;
            let n = [d[0] * inv, d[1] * inv, d[2] * inv];
            let reach = self.ri[o] + self.rj[o];
            let overlap = reach - dist;
            let (li, lj) = (self.ri[o] - 0.5 * overlap, self.rj[o] - 0.5 * overlap);
            let a = [0, 1, 2].map(|c| li * self.wi[c][o] + lj * self.wj[c][o]);
            let cross = [
                a[1] * n[2] - a[2] * n[1],
                a[2] * n[0] - a[0] * n[2],
                a[0] * n[1] - a[1] * n[0],
            ];
            let v = [0, 1, 2].map(|c| (self.vi[c][o] - self.vj[c][o]) + cross[c]);
            let vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
            let rate = [0, 1, 2].map(|c| self.wi[c][o] - self.wj[c][o]);
            let rn = rate[0] * n[0] + rate[1] * n[1] + rate[2] * n[2];
            self.overlap[o] = overlap;
            self.li[o] = li;
            self.lj[o] = lj;
            self.vn[o] = vn;
            for c in 0..3 {
                self.n[c][o] = n[c];
                self.vt[c][o] = v[c] - vn * n[c];
                self.rolling_rate[c][o] = rate[c] - rn * n[c];
            }
        }
        for s in 0..1 + ROLLING as usize {
            for o in 0..m {
                let h = [0, 1, 2].map(|c| self.spring[s][c][o]);
                let n = [self.n[0][o], self.n[1][o], self.n[2][o]];
                let before = h[0] * h[0] + h[1] * h[1] + h[2] * h[2];
                let hn = h[0] * n[0] + h[1] * n[1] + h[2] * n[2];
                let x = hn * hn / before;
                let f = near_plane_factor(x);
                self.turn[s][0][o] = before;
                self.turn[s][1][o] = hn;
                self.turn[s][2][o] = x;
                for c in 0..3 {
                    self.near[s][c][o] = (h[c] - hn * n[c]) * f;
                }
            }
        }
    }

    /// The first `m` slots' lanes, then their laws in pair order (constants and histories indexed
    /// by the pairs' indices), each result handed to `sink`; returns those carrying force.
    #[inline(always)]
    fn laws<const ROLLING: bool>(
        &mut self,
        m: usize,
        law: &Law,
        constants: &[Constants],
        hist: &mut [History],
        sink: &mut impl FnMut(usize, usize, usize, &PairOut),
    ) -> usize {
        self.lanes::<ROLLING>(m);
        let mut active = 0;
        for o in 0..m {
            let (l, i, j) = self.pair[o];
            let out = self.law::<ROLLING>(o, law, constants[l], &mut hist[l]);
            active += out.active as usize;
            sink(l, i, j, &out);
        }
        active
    }

    /// Slot `o`'s law (constants `k`), updating its history `h`.
    #[inline(always)]
    fn law<const ROLLING: bool>(
        &self,
        o: usize,
        law: &Law,
        k: Constants,
        h: &mut History,
    ) -> PairOut {
        let vec = |l: &Lanes3| Vector3::new(l[0][o], l[1][o], l[2][o]);
        let n = vec(&self.n);
        let turn = |s: usize| Turn {
            before: self.turn[s][0][o],
            hn: self.turn[s][1][o],
            x: self.turn[s][2][o],
        };
        let shear = turn(0).finish(h.shear, n, vec(&self.near[0]));
        // Without rolling resistance the spring is zero, and the turn of zero is that zero.
        let roll = if ROLLING {
            turn(1).finish(h.roll, n, vec(&self.near[1]))
        } else {
            h.roll
        };
        let motion = ContactMotion {
            kin: ContactKinematics {
                overlap: self.overlap[o],
                normal_speed: self.vn[o],
                tangential_speed: vec(&self.vt),
            },
            rolling_rate: vec(&self.rolling_rate),
        };
        match contact_law_of(law, h, n, motion, k, (shear, roll)) {
            Some((f, ft, moment)) => {
                let twist = n.cross(&ft);
                PairOut {
                    active: true,
                    force: f,
                    torque_row: moment - self.li[o] * twist,
                    torque_partner: self.lj[o] * twist + moment,
                }
            }
            None => PairOut::default(),
        }
    }
}
