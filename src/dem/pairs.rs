//! The pair stage's loop (docs/model.md §1.1, §1.1b): the contact law for every listed pair, as a
//! three-stage pipeline (pair l+2's square root and pair l+1's division beside pair l's law), the
//! one-thread path that adds each reaction to its partner at once and the chunked path that stores
//! each pair's force for the reaction jobs, and the choice of the compiled copy that runs it.

use super::*;

/// The contact law's constants for one step (grain pairs and walls differ in μ only).
pub(super) struct Law {
    pub(super) kn: Real,
    pub(super) ks: Real,
    pub(super) mu: Real,
    pub(super) cn: Real,
    pub(super) cs: Real,
    pub(super) rolling: bool,
    pub(super) dt: Real,
}

impl Law {
    pub(super) fn new(c: &ContactParameters, mu: Real, dt: Real) -> Self {
        Self {
            kn: c.normal_stiffness,
            ks: c.tangential_stiffness,
            mu,
            cn: c.normal_damping_factor(),
            cs: c.tangential_damping_factor(),
            rolling: c.rolling_friction > 0.0,
            dt,
        }
    }

    /// The law's sub-models for a pair of effective mass m_eff, given `sm` = sqrt(m_eff)
    /// (η = 2ζ sqrt(K) · sqrt(m_eff)).
    #[inline(always)]
    pub(super) fn law(&self, sm: Real) -> ContactLaw {
        ContactLaw {
            normal: SpringDashpot {
                stiffness: self.kn,
                damping: self.cn * sm,
            },
            tangential: SpringDashpot {
                stiffness: self.ks,
                damping: self.cs * sm,
            },
            friction: self.mu,
        }
    }
}

/// What the law gives for one listed pair.
pub(super) enum PairContact {
    /// Apart; `opened`: the pair was touching until this step.
    Apart { opened: bool },
    /// Touching, but the no-tension joint is open: no force.
    Open,
    /// The force on i, the tangential force magnitude and the rolling moment on i (when the
    /// rolling law applies).
    Force {
        f: Vector,
        ftan: Real,
        moment: Option<Real>,
    },
}

/// One pair's history, updated in place.
pub(super) struct PairHistory<'a> {
    pub(super) shear: &'a mut Real,
    pub(super) roll: &'a mut Real,
    pub(super) touching: &'a mut bool,
}

/// One grain's kinematics for the pair stage's law: velocity, spin, radius (its position enters
/// through the pair's [`PairGeometry`]).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PairGrain {
    pub(super) v: Vector,
    pub(super) w: Real,
    pub(super) r: Real,
}

/// A listed pair's geometry: overlap `δ = r_i + r_j − |d|` and unit normal `n = d/|d|` (from i
/// towards j, `d = x_j − x_i`), or apart (`|d|² ≥ (r_i + r_j)²`).
#[derive(Debug, Clone, Copy)]
pub(super) struct PairGeometry {
    /// Overlap δ (m); −∞ when apart.
    pub(super) overlap: Real,
    pub(super) normal: Vector,
}

impl PairGeometry {
    #[inline(always)]
    pub(super) fn is_apart(&self) -> bool {
        self.overlap == Real::NEG_INFINITY
    }
}

/// A listed pair's geometry up to its square root, the first of the two stages that give its
/// [`PairGeometry`] (the second is the normal's division): its grains `i` and `j`, `d = x_j − x_i`,
/// `|d|` and the overlap (−∞ when apart). The root and the division are taken whether or not the
/// grains touch (no branch to mispredict ahead of them).
#[derive(Debug, Clone, Copy)]
pub(super) struct RootStage {
    pub(super) d: Vector,
    pub(super) dist: Real,
    pub(super) overlap: Real,
    pub(super) i: usize,
    pub(super) j: usize,
}

impl RootStage {
    /// Stands for the pairs after a job's last (never evaluated).
    const NONE: Self = Self {
        d: Vector::new(0.0, 0.0),
        dist: 1.0,
        overlap: Real::NEG_INFINITY,
        i: 0,
        j: 0,
    };

    /// Listed pair `l`'s first stage.
    #[inline(always)]
    pub(super) fn listed(g: &Kinematics<'_>, owner: &[u32], partner: &[u32], l: usize) -> Self {
        let i = owner[l] as usize;
        let j = partner[l] as usize;
        let d = g.pos[j] - g.pos[i];
        let sum = g.rad[i] + g.rad[j];
        let dist2 = d.norm_squared();
        let dist = dist2.sqrt();
        let overlap = if dist2 >= sum * sum {
            Real::NEG_INFINITY
        } else {
            sum - dist
        };
        Self {
            d,
            dist,
            overlap,
            i,
            j,
        }
    }

    /// The second stage: the normal's division.
    #[inline(always)]
    pub(super) fn geometry(&self) -> PairGeometry {
        PairGeometry {
            overlap: self.overlap,
            normal: div_by(self.d, self.dist),
        }
    }
}

/// A grain's sums in the one-thread pair stage: the reactions it has received so far (`f`, `t`)
/// and its own row's forces (`row_f`, `row_t`), kept apart so that they are added in the order of
/// the two-pass path, `reactions + row`, once the pass is over.
///
/// The two forces first, so that neither of them straddles a cache line (48-byte elements).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C)]
pub(super) struct ReactionSum {
    pub(super) f: Vector,
    pub(super) row_f: Vector,
    pub(super) t: Real,
    pub(super) row_t: Real,
}

/// The grains' kinematics, read by every job.
pub(super) struct Kinematics<'a> {
    pub(super) pos: &'a [Vector],
    pub(super) vel: &'a [Vector],
    pub(super) omg: &'a [Real],
    pub(super) rad: &'a [Real],
}

impl Kinematics<'_> {
    /// Grain `j`'s kinematics, without a bounds check.
    ///
    /// # Safety
    /// `j` is below the common length of the four arrays.
    #[inline(always)]
    pub(super) unsafe fn at_unchecked(&self, j: usize) -> PairGrain {
        crate::checked_assert!(
            j < self.vel.len() && j < self.omg.len() && j < self.rad.len(),
            "grain {j} outside the kinematics"
        );
        // SAFETY: the caller's promise; the four arrays have one length.
        unsafe {
            PairGrain {
                v: *self.vel.get_unchecked(j),
                w: *self.omg.get_unchecked(j),
                r: *self.rad.get_unchecked(j),
            }
        }
    }
}

/// The neighbour list's rows and per-pair constants, read by every job.
pub(super) struct Rows<'a> {
    pub(super) partner: &'a [u32],
    pub(super) owner: &'a [u32],
    pub(super) sqrt_meff: &'a [Real],
    /// Each pair's rolling constants (empty without rolling resistance).
    pub(super) rolling: &'a [Option<RollingConstants>],
}

/// What one job of the row pass writes: its grains' row sums and its pairs' state and forces.
pub(super) struct RowOut<'a> {
    pub(super) first: usize,
    pub(super) first_pair: usize,
    /// One thread only: the reactions received by every grain (zero on entry).
    pub(super) reaction_sum: &'a mut [ReactionSum],
    pub(super) force: &'a mut [Vector],
    pub(super) torque: &'a mut [Real],
    pub(super) shear: &'a mut [Real],
    pub(super) roll: &'a mut [Real],
    pub(super) touching: &'a mut [bool],
    pub(super) pair_force: &'a mut [Vector],
    pub(super) pair_torque: &'a mut [Real],
    pub(super) pair_rolling: &'a mut [Real],
}

impl Law {
    /// The row pass over the grains `first..first + rows_here` (pairs from `k0` on), handing each
    /// pair's result and each row's sum to `sink`; returns the number of pairs that carried a force.
    ///
    /// The job's pair arrays are cut to its pair count first, so that the pair loop indexes them
    /// without checks; a pair's grains are checked once, where its positions are read.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn rows_into<const ROLLING: bool, const SCATTER: bool>(
        &self,
        g: &Kinematics<'_>,
        rows: &Rows<'_>,
        first: usize,
        rows_here: usize,
        k0: usize,
        hist: (&mut [Real], &mut [Real], &mut [bool]),
        sink: &mut Sink<'_, SCATTER>,
    ) -> usize {
        let (shear, roll, touching) = hist;
        // The four kinematics arrays cut to one length, so that a partner index is checked once.
        let len = g.pos.len();
        let g = &Kinematics {
            pos: &g.pos[..len],
            vel: &g.vel[..len],
            omg: &g.omg[..len],
            rad: &g.rad[..len],
        };
        // On one thread, the partners' reaction sums cut to the same length, so that the partner's
        // index checked for its kinematics also serves its reaction.
        if SCATTER {
            let sums = std::mem::take(&mut sink.reaction_sum);
            sink.reaction_sum = &mut sums[..len];
        }
        // This job's pair arrays cut to one length, so that a pair's index is checked once.
        let span = shear.len();
        let partner_all = &rows.partner[k0..k0 + span];
        let meff_all = &rows.sqrt_meff[k0..k0 + span];
        let touching = &mut touching[..span];
        let (roll, rolling_all): (&mut [Real], &[Option<RollingConstants>]) = if ROLLING {
            (&mut roll[..span], &rows.rolling[k0..k0 + span])
        } else {
            (&mut [], &[])
        };
        let owner_all = &rows.owner[k0..k0 + span];
        let mut active = 0usize;
        // The job's pairs in one run, `l` in 0..span, each adding its force to its row grain's
        // sum. Before pair l's law come pair l+1's division (`root.geometry()`) and pair l+2's
        // square root (`stage(l + 2)`), so that the two slowest operations of a pair, one waiting
        // on the other, run beside the laws of the pairs before it.
        sink.start_rows(rows_here);
        let stage = |l: usize| {
            if l < span {
                RootStage::listed(g, owner_all, partner_all, l)
            } else {
                RootStage::NONE
            }
        };
        let first_root = stage(0);
        let (mut geo, mut i, mut j) = (first_root.geometry(), first_root.i, first_root.j);
        let mut root = stage(1);
        for l in 0..span {
            let root_after = stage(l + 2);
            let (next, i_next, j_next) = (root.geometry(), root.i, root.j);
            root = root_after;
            let o = i.wrapping_sub(first);
            // SAFETY: `i` and `j` indexed the positions (of the same length as the other
            // kinematics and, on one thread, the reaction sums) in `RootStage::listed`, which
            // panics on an index out of range, or are `RootStage::NONE`'s 0, which is never used
            // for a pair (it stands for the pairs after the last).
            let (gi, gj) = unsafe { (g.at_unchecked(i), g.at_unchecked(j)) };
            let mut unused = 0.0;
            let h = PairHistory {
                shear: &mut shear[l],
                roll: if ROLLING { &mut roll[l] } else { &mut unused },
                touching: &mut touching[l],
            };
            let rolling = if ROLLING { rolling_all[l] } else { None };
            match self.pair::<ROLLING>(gi, gj, geo, meff_all[l], rolling, h) {
                PairContact::Apart { opened: false } => {}
                PairContact::Apart { opened: true } | PairContact::Open => sink.clear::<ROLLING>(l),
                PairContact::Force { f, ftan, moment } => {
                    // SAFETY: as for `gi` and `gj` above.
                    unsafe {
                        sink.add_row(i, o, f, gi.r * ftan, moment);
                        sink.pair::<ROLLING>(l, j, f, gj.r * ftan, moment);
                    }
                    active += 1;
                }
            }
            geo = next;
            i = i_next;
            j = j_next;
        }
        sink.finish_rows(rows_here);
        active
    }

    /// [`Law::rows`] compiled for the widest instruction set this processor has (`wide`; else the
    /// build's baseline), chosen by [`work::avx2`]: with AVX2 its three-operand forms save register
    /// copies. The arithmetic is the same IEEE operations in the same order (Rust never fuses a
    /// multiply and an add on its own, and AVX2 does not enable FMA), so the bits do not depend on
    /// the path.
    pub(super) fn rows_here<const ROLLING: bool, const SCATTER: bool>(
        &self,
        g: &Kinematics<'_>,
        rows: &Rows<'_>,
        out: RowOut<'_>,
        wide: bool,
    ) -> usize {
        #[cfg(target_arch = "x86_64")]
        if work::avx2(wide) {
            #[cfg(test)]
            super::tests::ran(super::tests::Path::Avx2);
            // SAFETY: `work::avx2` returned true: the processor has AVX2, which the function is
            // compiled for.
            return unsafe { self.rows_avx2::<ROLLING, SCATTER>(g, rows, out) };
        }
        #[cfg(test)]
        super::tests::ran(super::tests::Path::Baseline);
        self.rows::<ROLLING, SCATTER>(g, rows, out)
    }

    /// [`Law::rows`] with AVX2 enabled (three-operand VEX forms: fewer register copies).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) fn rows_avx2<const ROLLING: bool, const SCATTER: bool>(
        &self,
        g: &Kinematics<'_>,
        rows: &Rows<'_>,
        out: RowOut<'_>,
    ) -> usize {
        self.rows::<ROLLING, SCATTER>(g, rows, out)
    }

    /// The row pass for the grains of `out`; returns the number of pairs that carried a force.
    /// `SCATTER`: all grains on one thread, each pair's reaction added to its partner's reaction
    /// sum at once (`−f` in pair order) and the row's own sum kept beside it, the two added at the
    /// end, reactions first: the terms and order of the two passes);
    /// otherwise one job of the two-pass path, each pair's force stored for the reaction jobs.
    #[inline(always)]
    pub(super) fn rows<const ROLLING: bool, const SCATTER: bool>(
        &self,
        g: &Kinematics<'_>,
        rows: &Rows<'_>,
        out: RowOut<'_>,
    ) -> usize {
        let n = out.force.len();
        let mut sink = Sink::<SCATTER> {
            reaction_sum: out.reaction_sum,
            force: out.force,
            torque: out.torque,
            stored: Stored {
                force: out.pair_force,
                torque: out.pair_torque,
                rolling: out.pair_rolling,
            },
        };
        let hist = (out.shear, out.roll, out.touching);
        self.rows_into::<ROLLING, SCATTER>(g, rows, out.first, n, out.first_pair, hist, &mut sink)
    }

    /// The law for the listed pair of row grain `gi` and partner `gj` (`sm` = sqrt(m_eff), `rolling`
    /// = its rolling constants, `None` when a rotation is locked), updating the pair's history.
    #[inline(always)]
    pub(super) fn pair<const ROLLING: bool>(
        &self,
        gi: PairGrain,
        gj: PairGrain,
        geo: PairGeometry,
        sm: Real,
        rolling: Option<RollingConstants>,
        h: PairHistory<'_>,
    ) -> PairContact {
        let rj = gj.r;
        if geo.is_apart() {
            // Apart: the history is reset once, when the pair opens.
            let opened = *h.touching;
            if opened {
                *h.shear = 0.0;
                *h.touching = false;
                if ROLLING {
                    *h.roll = 0.0;
                }
            }
            return PairContact::Apart { opened };
        }
        let nrm = geo.normal;
        let tan = perp(nrm);
        let v = (gi.v - gj.v) + (gi.w * gi.r + gj.w * rj) * tan;
        let kin = ContactKinematics {
            overlap: geo.overlap,
            normal_speed: v.dot(&nrm),
            tangential_speed: v.dot(&tan),
        };
        let first = !*h.touching;
        *h.touching = true;
        match self.law(sm).evaluate(kin, h.shear, self.dt, first) {
            Some((fnrm, ftan)) => {
                let f = -fnrm * nrm - ftan * tan;
                let moment = match rolling {
                    Some(k) if ROLLING => Some(contact_law::rolling_moment(
                        k.at(gi.w - gj.w),
                        h.roll,
                        fnrm,
                        self.dt,
                    )),
                    _ => None,
                };
                PairContact::Force { f, ftan, moment }
            }
            None => {
                if ROLLING {
                    *h.roll = 0.0;
                }
                PairContact::Open
            }
        }
    }
}

/// Each pair's stored force and moments, for the reactions pass.
pub(super) struct Stored<'a> {
    pub(super) force: &'a mut [Vector],
    pub(super) torque: &'a mut [Real],
    pub(super) rolling: &'a mut [Real],
}

impl Stored<'_> {
    #[inline(always)]
    pub(super) fn clear<const ROLLING: bool>(&mut self, l: usize) {
        self.force[l] = Vector::zeros();
        self.torque[l] = 0.0;
        if ROLLING {
            self.rolling[l] = 0.0;
        }
    }
}

/// Where the row pass puts each pair's result and each row's sum: with `SCATTER`, each reaction is
/// added to the partner's reaction sum at once and each force to its row grain's row sum, the two
/// added once the pass is over (the one-thread path; a pair that stops carrying force clears its
/// stored force, if there are stored forces, so that the two-pass path finds it zero); otherwise
/// each pair's force is stored beside it and the row sum goes to the job's grain.
pub(super) struct Sink<'a, const SCATTER: bool> {
    pub(super) reaction_sum: &'a mut [ReactionSum],
    pub(super) force: &'a mut [Vector],
    pub(super) torque: &'a mut [Real],
    pub(super) stored: Stored<'a>,
}

impl<const SCATTER: bool> Sink<'_, SCATTER> {
    /// Pair `l` carries no force (it opened, or its joint is open).
    #[inline(always)]
    pub(super) fn clear<const ROLLING: bool>(&mut self, l: usize) {
        // Empty on one thread until the reaction jobs have been used.
        if !(SCATTER && self.stored.force.is_empty()) {
            self.stored.clear::<ROLLING>(l);
        }
    }

    /// Pair `l` with partner `j` carries the force `f` on its first grain, the tangential moment
    /// `tj` on the partner and the rolling moment `moment` on its first grain.
    ///
    /// # Safety
    /// With `SCATTER`, `j` is below the length of the reaction sums.
    #[inline(always)]
    pub(super) unsafe fn pair<const ROLLING: bool>(
        &mut self,
        l: usize,
        j: usize,
        f: Vector,
        tj: Real,
        moment: Option<Real>,
    ) {
        if SCATTER {
            crate::checked_assert!(j < self.reaction_sum.len(), "partner {j} outside the sums");
            // SAFETY: the caller's promise.
            let s = unsafe { self.reaction_sum.get_unchecked_mut(j) };
            s.f -= f;
            s.t -= tj;
            if let Some(m) = moment {
                s.t -= m;
            }
        } else {
            self.stored.force[l] = f;
            self.stored.torque[l] = tj;
            if ROLLING {
                self.stored.rolling[l] = moment.unwrap_or(0.0);
            }
        }
    }

    /// Without `SCATTER`, the job's `n` row slots set to zero (with it, the row sums are kept
    /// beside the reactions, and left zero by the last step).
    #[inline(always)]
    pub(super) fn start_rows(&mut self, n: usize) {
        if !SCATTER {
            self.force[..n].fill(Vector::zeros());
            self.torque[..n].fill(0.0);
        }
    }

    /// Pair of row grain `i` (the job's `o`-th) adds `f` to the row's force and `−ri_ftan`, then
    /// the rolling `moment`, to its torque.
    ///
    /// # Safety
    /// With `SCATTER`, `i` is below the length of the reaction sums.
    #[inline(always)]
    pub(super) unsafe fn add_row(
        &mut self,
        i: usize,
        o: usize,
        f: Vector,
        ri_ftan: Real,
        moment: Option<Real>,
    ) {
        let (sf, st) = if SCATTER {
            crate::checked_assert!(
                i < self.reaction_sum.len(),
                "row grain {i} outside the sums"
            );
            // SAFETY: the caller's promise.
            let s = unsafe { self.reaction_sum.get_unchecked_mut(i) };
            (&mut s.row_f, &mut s.row_t)
        } else {
            (&mut self.force[o], &mut self.torque[o])
        };
        *sf += f;
        *st -= ri_ftan;
        if let Some(m) = moment {
            *st += m;
        }
    }

    /// With `SCATTER`, each of the `n` rows' reactions added to its row sum (both cleared for the
    /// next step).
    #[inline(always)]
    pub(super) fn finish_rows(&mut self, n: usize) {
        if SCATTER {
            for ((s, f), t) in self.reaction_sum[..n]
                .iter_mut()
                .zip(self.force[..n].iter_mut())
                .zip(self.torque[..n].iter_mut())
            {
                let s = std::mem::take(s);
                *f = s.f + s.row_f;
                *t = s.t + s.row_t;
            }
        }
    }
}
