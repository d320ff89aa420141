//! The grain stage's inputs: a job's grains and their wall contacts (the same law against an
//! immovable partner of infinite radius, docs/model.md §1.1), and the reactions of the pairs in
//! which a grain is the partner, summed in pair order.

use super::*;

/// What one job of the grain stage writes: its grains' forces and motion.
pub(super) struct GrainChunk<'a> {
    pub(super) first: usize,
    pub(super) force: &'a mut [Vector],
    pub(super) torque: &'a mut [Real],
    pub(super) position: &'a mut [Vector],
    pub(super) velocity: &'a mut [Vector],
    pub(super) omega: &'a mut [Real],
    pub(super) fluid_impulse: &'a mut [Vector],
    pub(super) contact_impulse_z: &'a mut [Real],
}

/// The wall candidates of one chunk's grains with their history.
pub(super) struct WallCandidates<'a> {
    pub(super) grain: &'a [u32],
    pub(super) wall: &'a [u32],
    pub(super) shear: &'a mut [Real],
    pub(super) roll: &'a mut [Real],
    pub(super) touching: &'a mut [bool],
}

/// The pairs' stored forces and the index of the pairs by partner.
pub(super) struct Reactions<'a> {
    pub(super) col_start: &'a [u32],
    pub(super) col_pair: &'a [u32],
    pub(super) pair_force: &'a [Vector],
    pub(super) pair_torque: &'a [Real],
    pub(super) pair_rolling: &'a [Real],
    pub(super) rolling: bool,
}

impl Reactions<'_> {
    /// Adds to each grain of `chunk` (which holds its row sums) the reactions of the pairs in which
    /// it is the partner, summed in pair order before the row sum.
    pub(super) fn add(&self, chunk: &mut GrainChunk<'_>) {
        for (o, (f, t)) in chunk
            .force
            .iter_mut()
            .zip(chunk.torque.iter_mut())
            .enumerate()
        {
            let j = chunk.first + o;
            let (a, b) = (self.col_start[j] as usize, self.col_start[j + 1] as usize);
            let (mut fj, mut tj) = (Vector::zeros(), 0.0);
            for &k in &self.col_pair[a..b] {
                let k = k as usize;
                fj -= self.pair_force[k];
                tj -= self.pair_torque[k];
                if self.rolling {
                    tj -= self.pair_rolling[k];
                }
            }
            *f += fj;
            *t += tj;
        }
    }
}

impl Law {
    /// The wall contacts of one chunk's grains, added to their force and torque; returns the number
    /// that carried a force.
    pub(super) fn candidates(
        &self,
        g: &GrainConstants<'_>,
        walls: &WallSet,
        chunk: &mut GrainChunk<'_>,
        cand: WallCandidates<'_>,
    ) -> usize {
        let WallCandidates {
            grain,
            wall: wall_index,
            shear,
            roll,
            touching,
        } = cand;
        // Every array cut to its loop's length (the candidates' m, the chunk's n grains), so that
        // each index is checked once.
        let m = grain.len();
        let (wall_index, shear, roll, touching) = (
            &wall_index[..m],
            &mut shear[..m],
            &mut roll[..m],
            &mut touching[..m],
        );
        let n = chunk.position.len();
        let span = chunk.first..chunk.first + n;
        let (radius, step) = (&g.radius[span.clone()], &g.wall[span]);
        let (position, velocity, omega) = (
            &chunk.position[..n],
            &chunk.velocity[..n],
            &chunk.omega[..n],
        );
        let (force, torque) = (&mut chunk.force[..n], &mut chunk.torque[..n]);
        let mut active = 0;
        for l in 0..m {
            let o = grain[l] as usize - chunk.first;
            let Some(wall) = walls.get(wall_index[l] as usize) else {
                shear[l] = 0.0;
                roll[l] = 0.0;
                touching[l] = false;
                continue;
            };
            let (dist, nrm) = wall.distance_and_normal(position[o]);
            let ri = radius[o];
            if dist >= ri {
                shear[l] = 0.0;
                roll[l] = 0.0;
                touching[l] = false;
                continue;
            }
            let tan = perp(nrm);
            let v = velocity[o] - wall.velocity + omega[o] * ri * tan;
            let kin = ContactKinematics {
                overlap: ri - dist,
                normal_speed: v.dot(&nrm),
                tangential_speed: v.dot(&tan),
            };
            let sm = step[o].sqrt_mass;
            if let Some((fnrm, ftan)) =
                self.law(sm)
                    .evaluate(kin, &mut shear[l], self.dt, !touching[l])
            {
                force[o] += -fnrm * nrm - ftan * tan;
                torque[o] -= ri * ftan;
                if let (true, Some(k)) = (self.rolling, step[o].wall_rolling) {
                    let r = k.at(omega[o]);
                    torque[o] += contact_law::rolling_moment(r, &mut roll[l], fnrm, self.dt);
                }
                active += 1;
            } else {
                roll[l] = 0.0;
            }
            touching[l] = true;
        }
        active
    }
}
