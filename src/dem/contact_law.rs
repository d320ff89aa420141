//! The grain contact law of Cundall & Strack (1979), as used by the paper (eqs. 1–3) and specified in
//! docs/model.md §1.1.
//!
//! For a pair with unit normal `n` (from i towards j), tangent `t = n` rotated +90°, overlap `δ`,
//! normal approach speed `v_n` and tangential slip speed `v_t` at the contact point:
//!
//! * normal spring `e_n = K_n δ`, normal dashpot `d_n = η_n v_n`;
//! * tangential spring accumulated over the contact's life, `e_s ← e_s + K_s v_t Δt` (in 2D a scalar
//!   along `t`, so it turns with the contact frame), tangential dashpot `d_s = η_s v_t`;
//! * friction slider: if `|e_s| > μ e_n` then `e_s = μ e_n sign(e_s)` and `d_s = 0`;
//! * no-tension joint: if `e_n + d_n ≤ 0` the pair carries no force;
//! * force on i: `F_i = −(e_n + d_n) n − (e_s + d_s) t`, moment on i `−r_i (e_s + d_s)`.
//!
//! Each line is a named sub-model with plain inputs and outputs, in the manner of LAMMPS's granular
//! sub-models: [`SpringDashpot`] (normal and tangential), [`friction_slider`], [`no_tension_joint`]
//! and, below, rolling resistance ([`Rolling`], [`rolling_moment`]); [`ContactLaw::evaluate`]
//! composes the first three in that order.
//!
//! Damping `η = 2ζ sqrt(m_eff K)` with the damping ratio ζ. docs/model.md derives ζ from a restitution
//! coefficient with the classical formula `ζ = −ln e / sqrt(π² + ln² e)`, which is exact for a linear
//! spring–dashpot whose contact ends when the overlap returns to zero. With the no-tension joint the
//! contact ends earlier, when the force returns to zero, and the rebound is livelier. Schwager & Pöschel
//! (2007, Phys. Rev. E 75, 051304) give that case in closed form; [`no_tension_restitution`] evaluates
//! it and [`DampingCalibration::NoTension`] inverts it so that the set `e` is what a collision returns.
//!
//! *Rolling resistance* (docs/model.md §1.1b; Ai, Chen, Rotter & Ooi 2011, Powder Technol. 206, 269–282,
//! model "type C", the elastic–plastic spring–dashpot). Disks without it roll like ball bearings; real
//! sand grains are angular and do not. With the relative rolling rate `ω_r = ω_i − ω_j` (ω_j = 0 for a
//! wall) and the rolling radius `R_r = r_i r_j/(r_i + r_j)` (r_i for a wall):
//!
//! * spring `M_k ← M_k − k_r ω_r Δt`, kept per contact like the tangential spring, with Ai et al.'s
//!   stiffness `k_r = 2.25 K_n μ_r² R_r²` (chosen over Iwashita & Oda's `K_s R_r²` because it ties the
//!   elastic rolling angle at full mobilisation, μ_r R_r F_n / k_r ≈ δ/(2.25 μ_r R_r), to the overlap —
//!   small for stiff grains — instead of letting it grow without bound as μ_r → 0);
//! * limit `|M_k| ≤ μ_r R_r (e_n + d_n)`: clipped there, with no dashpot while at the limit; below it
//!   the dashpot `M_d = −C_r ω_r`, `C_r = 2 η_r sqrt(I_r k_r)`, with `I_r` the effective moment of
//!   inertia about the contact point, `1/I_r = 1/(I_i + m_i r_i²) + 1/(I_j + m_j r_j²)` (Ai et al.
//!   eq. 22; the wall term drops);
//! * the moment `M = M_k + M_d` acts on i and `−M` on j; both terms oppose ω_r.
//!
//! On a floor tilted by θ a grain then stays at rest iff tan θ ≤ μ_r and above it rolls without slip
//! with `a = g (sin θ − μ_r cos θ)/(1 + I/(m r²))`; a grain spinning at ω₀ on a flat floor stops after
//! `I ω₀ / (μ_r r m g)`, whatever it slips on the way (the friction force passes through the contact
//! point, so only the rolling moment changes the angular momentum about it).
//!
//! *Contact onset.* The dashpot force jumps from 0 to η v_n when a contact opens, so an explicit step
//! that samples the force once per Δt quantises the onset: up to a step's worth of dashpot impulse is
//! gained or lost depending on where in the step the grains met, which scatters the rebound by several
//! per cent at Δt = t_c/25. On a contact's first step the dashpots are therefore weighted by
//! `w = ½ + τ/Δt`, with `τ = min(δ/v_n, Δt)` the time since the surfaces met: the sampled force of a
//! step stands for the interval [t − Δt/2, t + Δt/2], and w stretches it back to the true onset. This
//! changes the numerics only; the law is the same.

use super::grain_set::GrainSet;
use crate::math::{Real, Vector3};
use serde::{Deserialize, Serialize};
use std::ops::{Add, Sub};

/// What a tangential or rolling spring is in each dimension: in 2D a scalar along the contact's one
/// tangent (or about the one rotation axis), in 3D a vector in the contact plane (docs/model.md §6).
/// The law's sub-models are written once over this trait; for a scalar every operation is the one
/// the 2D code always did, so its bits do not change.
pub trait Tangent: Copy + Add<Output = Self> + Sub<Output = Self> {
    /// The zero spring.
    const ZERO: Self;
    /// `self · s`.
    fn scaled(self, s: Real) -> Self;
    /// Whether |self| > `limit` (`limit` ≥ 0): for a vector decided on the squares, without the
    /// square root.
    fn exceeds(self, limit: Real) -> bool;
    /// Whether |self| ≥ `limit` (`limit` ≥ 0), likewise.
    fn reaches(self, limit: Real) -> bool;
    /// The spring slipped back to magnitude `limit` in its own direction (`limit` ≥ 0, |self| >
    /// `limit`): `limit sign(e)` for a scalar, `e limit/|e|` for a vector.
    fn clipped(self, limit: Real) -> Self;
}

impl Tangent for Real {
    const ZERO: Self = 0.0;
    #[inline(always)]
    fn scaled(self, s: Real) -> Self {
        self * s
    }
    #[inline(always)]
    fn exceeds(self, limit: Real) -> bool {
        self.abs() > limit
    }
    #[inline(always)]
    fn reaches(self, limit: Real) -> bool {
        self.abs() >= limit
    }
    #[inline(always)]
    fn clipped(self, limit: Real) -> Self {
        limit.copysign(self)
    }
}

impl Tangent for Vector3 {
    const ZERO: Self = Vector3::new(0.0, 0.0, 0.0);
    #[inline(always)]
    fn scaled(self, s: Real) -> Self {
        self * s
    }
    #[inline(always)]
    fn exceeds(self, limit: Real) -> bool {
        self.norm_squared() > limit * limit
    }
    #[inline(always)]
    fn reaches(self, limit: Real) -> bool {
        self.norm_squared() >= limit * limit
    }
    #[inline(always)]
    fn clipped(self, limit: Real) -> Self {
        self * (limit / self.norm())
    }
}

/// How the damping ratio is derived from the restitution coefficient.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DampingCalibration {
    /// docs/model.md's formula ζ = −ln e / sqrt(π² + ln² e) (exact when the force may turn tensile).
    Classic,
    /// ζ solved so that the law *with* its no-tension joint returns exactly `e` (the default: a user
    /// who sets e = 0.3 gets 0.3).
    #[default]
    NoTension,
}

/// Plain inputs of the contact law; no grain data.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ContactParameters {
    /// Normal spring constant K_n (N/m).
    pub normal_stiffness: Real,
    /// Tangential spring constant K_s (N/m).
    pub tangential_stiffness: Real,
    /// Damping ratio ζ of the normal dashpot.
    pub normal_damping_ratio: Real,
    /// Damping ratio ζ of the tangential dashpot.
    pub tangential_damping_ratio: Real,
    /// Friction coefficient μ between grains.
    pub friction: Real,
    /// Friction coefficient μ between a grain and a wall.
    pub wall_friction: Real,
    /// Rolling friction coefficient μ_r (grain–grain and grain–wall); 0 switches rolling resistance off.
    pub rolling_friction: Real,
    /// Damping ratio η_r of the rolling dashpot.
    pub rolling_damping_ratio: Real,
}

impl ContactParameters {
    /// `2ζ sqrt(K_n)`: multiply by sqrt(m_eff) to get η_n.
    #[inline(always)]
    pub fn normal_damping_factor(&self) -> Real {
        2.0 * self.normal_damping_ratio * self.normal_stiffness.sqrt()
    }

    /// `2ζ sqrt(K_s)`: multiply by sqrt(m_eff) to get η_s.
    #[inline(always)]
    pub fn tangential_damping_factor(&self) -> Real {
        2.0 * self.tangential_damping_ratio * self.tangential_stiffness.sqrt()
    }

    /// Contact time of the linear spring–dashpot for effective mass `m_eff`:
    /// t_c = π sqrt(m_eff / K_n) / sqrt(1 − ζ²) (infinite at or above critical damping).
    pub fn contact_time(&self, m_eff: Real) -> Real {
        let z = self.normal_damping_ratio;
        if z >= 1.0 {
            return Real::INFINITY;
        }
        std::f64::consts::PI * (m_eff / self.normal_stiffness).sqrt() / (1.0 - z * z).sqrt()
    }

    /// The largest stable step of the explicit integrator for the stiffest single contact.
    ///
    /// Symplectic Euler on ẍ + β ẋ + ω² x = 0 (x_{n+1} = (2 − βΔt − ω²Δt²) x_n − (1 − βΔt) x_{n−1}) is
    /// stable for ω²Δt² + 2βΔt ≤ 4, i.e. Δt ≤ (sqrt(β² + 4ω²) − β)/ω², which is
    /// (2/ω)(sqrt(1 + ζ²) − ζ) for β = 2ζω (Belytschko & Hughes, *Computational Methods for Transient
    /// Analysis*, 1983, §2.4). Two modes are checked, each with ω² and β bounded by the traces of
    /// M⁻¹K and M⁻¹C (the dashpots act on the springs' rates but not in proportion to the coupled
    /// stiffness):
    /// * normal: ω² = K_n/m_eff, β = η_n/m_eff = 2ζ_n sqrt(K_n/m_eff);
    /// * tangential and rolling, with both grains free to spin (I = m d²/10): the tangential spring
    ///   gives K_s (1/m_i + 1/m_j + r_i²/I_i + r_j²/I_j) = 3.5 K_s/m_eff and its dashpot
    ///   β = 7 ζ_s sqrt(K_s/m_eff); the rolling spring k_r (1/I_i + 1/I_j), largest against a wall
    ///   (R_r = r, m = 2 m_eff): ω_r² = 2.8125 μ_r² K_n/m_eff, its dashpot
    ///   β = C_r/I = 2 η_r sqrt(I_r/I) ω_r = 2 sqrt(3.5) η_r ω_r.
    pub fn stability_limit(&self, m_eff: Real) -> Real {
        let limit = |w2: Real, beta: Real| ((beta * beta + 4.0 * w2).sqrt() - beta) / w2;
        let (kn, ks) = (self.normal_stiffness, self.tangential_stiffness);
        let normal = limit(
            kn / m_eff,
            2.0 * self.normal_damping_ratio * (kn / m_eff).sqrt(),
        );
        let mut w2 = 3.5 * ks / m_eff;
        let mut beta = 7.0 * self.tangential_damping_ratio * (ks / m_eff).sqrt();
        if self.rolling_friction > 0.0 {
            let wr2 = 2.8125 * self.rolling_friction.powi(2) * kn / m_eff;
            w2 += wr2;
            beta += 2.0 * 3.5_f64.sqrt() * self.rolling_damping_ratio * wr2.sqrt();
        }
        normal.min(limit(w2, beta))
    }

    /// Rolling stiffness k_r = 2.25 K_n μ_r² R_r² (Ai et al. 2011) for rolling radius `rr`.
    #[inline(always)]
    pub fn rolling_stiffness(&self, rr: Real) -> Real {
        2.25 * self.normal_stiffness * (self.rolling_friction * rr).powi(2)
    }
}

/// Damping ratio from a restitution coefficient by the classical formula
/// ζ = −ln e / sqrt(π² + ln² e). `e = 0` gives critical damping (ζ = 1).
pub fn classic_damping_ratio(e: Real) -> Real {
    if e <= 0.0 {
        return 1.0;
    }
    let l = e.ln();
    -l / (std::f64::consts::PI * std::f64::consts::PI + l * l).sqrt()
}

/// Restitution coefficient and contact duration of the linear spring–dashpot *with* the no-tension
/// joint (the contact ends when the force K_n δ + η_n v_n first returns to zero).
///
/// Returns `(e, ω t_e)` with ω = sqrt(K_n/m_eff). With λ the roots of λ² + 2ζωλ + ω² = 0,
/// δ(t) ∝ e^{λ₁t} − e^{λ₂t} and the force ∝ ω²δ + 2ζωδ̇ ∝ −λ₁² e^{λ₁t} + λ₂² e^{λ₂t}, which vanishes
/// at `e^{(λ₁−λ₂) t_e} = λ₂²/λ₁²` (Schwager & Pöschel 2007). Evaluated separately for the under-,
/// critically and over-damped cases.
pub fn no_tension_restitution(zeta: Real) -> (Real, Real) {
    let z = zeta;
    if z < 1.0 - 1e-9 {
        let s = (1.0 - z * z).sqrt();
        // ω_d t_e = π − atan(2ζ s / (1 − 2ζ²)), continued through ζ = 1/√2 by atan2.
        let th = std::f64::consts::PI - (2.0 * z * s).atan2(1.0 - 2.0 * z * z);
        let t = th / s;
        let e = -(-z * t).exp() * (th.cos() - z / s * th.sin());
        (e, t)
    } else if z <= 1.0 + 1e-9 {
        // δ = v₀ t e^{−ωt}: force ∝ (2 − ωt), zero at ωt = 2, where δ̇ = −v₀ e^{−2}.
        ((-2.0 as Real).exp(), 2.0)
    } else {
        let s = (z * z - 1.0).sqrt();
        let l1 = -z + s; // slow root (per unit ω)
        let l2 = -z - s; // fast root
        let t = 2.0 * (l2.abs() / l1.abs()).ln() / (l1 - l2);
        let v = (l1 * (l1 * t).exp() - l2 * (l2 * t).exp()) / (l1 - l2);
        (-v, t)
    }
}

/// Damping ratio for which the law with its no-tension joint returns restitution `e` (bisection on
/// the monotone [`no_tension_restitution`]). `e = 1` gives ζ = 0.
pub fn no_tension_damping_ratio(e: Real) -> Real {
    if e >= 1.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    while no_tension_restitution(hi).0 > e {
        hi *= 2.0;
        if hi > 1e6 {
            return hi;
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if no_tension_restitution(mid).0 > e {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Damping ratio for restitution `e` under the chosen calibration.
pub fn damping_ratio(e: Real, calibration: DampingCalibration) -> Real {
    match calibration {
        DampingCalibration::Classic => classic_damping_ratio(e),
        DampingCalibration::NoTension => no_tension_damping_ratio(e),
    }
}

/// Inputs of one contact evaluation; `T` is [`Real`] in 2D, [`Vector3`] in 3D ([`Tangent`]).
#[derive(Debug, Clone, Copy)]
pub struct ContactKinematics<T = Real> {
    /// Overlap δ (m), positive in contact.
    pub overlap: Real,
    /// Normal approach speed v_n (m/s), positive when approaching.
    pub normal_speed: Real,
    /// Tangential slip velocity v_t (m/s) at the contact point: a speed along t in 2D, the slip
    /// vector in the contact plane in 3D.
    pub tangential_speed: T,
}

/// Dashpot weight on a contact's first step: `½ + min(δ/v_n, Δt)/Δt` (1 when not approaching).
#[inline(always)]
pub fn onset_weight(overlap: Real, normal_speed: Real, dt: Real) -> Real {
    if normal_speed > 0.0 {
        0.5 + (overlap / (normal_speed * dt)).min(1.0)
    } else {
        1.0
    }
}

/// Sub-model 1, the normal spring–dashpot: `e_n = K_n δ`, `d_n = w η_n v_n` (w: [`onset_weight`]).
/// Also the tangential spring–dashpot, whose spring is accumulated:
/// `e_s ← e_s + K_s v_t Δt`, `d_s = w η_s v_t`.
#[derive(Debug, Clone, Copy)]
pub struct SpringDashpot {
    /// Spring constant K (N/m).
    pub stiffness: Real,
    /// Dashpot coefficient η = 2ζ sqrt(m_eff K) (N s/m).
    pub damping: Real,
}

impl SpringDashpot {
    /// Normal spring and dashpot forces `(e_n, d_n)` for overlap `δ` and approach speed `v_n`.
    #[inline(always)]
    pub fn normal(&self, overlap: Real, speed: Real, w: Real) -> (Real, Real) {
        (self.stiffness * overlap, w * self.damping * speed)
    }

    /// Tangential spring (the stored `spring` advanced by one step of slip speed `v_t`) and dashpot
    /// forces `(e_s, d_s)`, before the friction slider.
    #[inline(always)]
    pub fn tangential<T: Tangent>(&self, spring: T, speed: T, dt: Real, w: Real) -> (T, T) {
        // speed·K·Δt and speed·(w η): products in the order the scalar law always took them.
        (
            spring + speed.scaled(self.stiffness).scaled(dt),
            speed.scaled(w * self.damping),
        )
    }
}

/// Sub-model 2, the Coulomb friction slider: when `|e_s| > limit` (= μ e_n) the spring slips to the
/// limit, `e_s = μ e_n e_s/|e_s|` (`sign(e_s)` in 2D), and the dashpot is off (`d_s = 0`); otherwise
/// both pass unchanged.
#[inline(always)]
pub fn friction_slider<T: Tangent>(e_s: T, d_s: T, limit: Real) -> (T, T) {
    if e_s.exceeds(limit) {
        (e_s.clipped(limit), T::ZERO)
    } else {
        (e_s, d_s)
    }
}

/// Sub-model 3, the no-tension joint: the pair carries the normal force `e_n + d_n` only while it
/// pushes the grains apart; `None` (no force at all) when `e_n + d_n ≤ 0`.
#[inline(always)]
pub fn no_tension_joint(e_n: Real, d_n: Real) -> Option<Real> {
    let normal = e_n + d_n;
    (normal > 0.0).then_some(normal)
}

/// The normal and tangential sub-models of one pair with its friction coefficient; rolling
/// resistance (sub-model 4) is [`rolling_moment`], applied by the caller to the normal force this
/// returns.
#[derive(Debug, Clone, Copy)]
pub struct ContactLaw {
    /// Normal spring–dashpot (K_n, η_n).
    pub normal: SpringDashpot,
    /// Tangential spring–dashpot (K_s, η_s).
    pub tangential: SpringDashpot,
    /// Friction coefficient μ of the slider.
    pub friction: Real,
}

impl ContactLaw {
    /// Evaluates the law for one contact (`first`: the contact opened this step), updating the
    /// tangential spring `shear` in place (it is stored even when the joint is open).
    ///
    /// Returns the normal and tangential force magnitudes `(e_n + d_n, e_s + d_s)` that enter
    /// `F_i = −(e_n + d_n) n − (e_s + d_s) t`, or `None` when the no-tension joint is open.
    #[inline(always)]
    pub fn evaluate<T: Tangent>(
        &self,
        k: ContactKinematics<T>,
        shear: &mut T,
        dt: Real,
        first: bool,
    ) -> Option<(Real, T)> {
        if first {
            self.evaluate_weighted(k, shear, dt, onset_weight(k.overlap, k.normal_speed, dt))
        } else {
            // w = 1: the compiler drops the multiplications by it, which are exact.
            self.evaluate_weighted(k, shear, dt, 1.0)
        }
    }

    /// [`ContactLaw::evaluate`] with the dashpots weighted by `w`.
    #[inline(always)]
    fn evaluate_weighted<T: Tangent>(
        &self,
        k: ContactKinematics<T>,
        shear: &mut T,
        dt: Real,
        w: Real,
    ) -> Option<(Real, T)> {
        let (e_n, d_n) = self.normal.normal(k.overlap, k.normal_speed, w);
        let (e_s, d_s) = self
            .tangential
            .tangential(*shear, k.tangential_speed, dt, w);
        let (e_s, d_s) = friction_slider(e_s, d_s, self.friction * e_n);
        *shear = e_s;
        let normal = no_tension_joint(e_n, d_n)?;
        Some((normal, e_s + d_s))
    }
}

/// Sub-model 4, rolling resistance: the per-contact inputs of the rolling law (`T` as in
/// [`ContactKinematics`]).
#[derive(Debug, Clone, Copy)]
pub struct Rolling<T = Real> {
    /// Relative rolling rate ω_r = ω_i − ω_j (rad/s); in 3D its part in the contact plane.
    pub rate: T,
    /// Rolling stiffness k_r (N m/rad).
    pub stiffness: Real,
    /// Dashpot coefficient C_r (N m s/rad).
    pub damping: Real,
    /// Limit μ_r R_r (N m per N of normal force).
    pub arm: Real,
}

impl Rolling {
    /// Rolling of a contact with rolling radius `rr`, relative rate `rate` and effective moment of
    /// inertia `ir` about the contact (kg m²), under `c`.
    #[inline(always)]
    pub fn new(c: &ContactParameters, rr: Real, ir: Real, rate: Real) -> Rolling {
        RollingConstants::new(c, rr, ir).at(rate)
    }
}

/// The factors of [`Rolling`] that depend on the contact's grains and the law only (k_r, C_r,
/// μ_r R_r), computed once per contact instead of every step: the same expressions, so the same
/// bits as [`Rolling::new`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RollingConstants {
    /// Rolling stiffness k_r (N m/rad).
    pub stiffness: Real,
    /// Dashpot coefficient C_r (N m s/rad).
    pub damping: Real,
    /// Limit μ_r R_r (N m per N of normal force).
    pub arm: Real,
}

/// The per-contact constants of the law, built here and nowhere else: what the neighbour list keeps
/// beside each listed pair and the integrator beside each grain's wall contacts, computed when they
/// are built instead of every step.
pub mod constants {
    use super::{ContactParameters, GrainSet, Real, RollingConstants};

    /// √m_eff of grains `i` and `j` (m_eff = m_i m_j/(m_i + m_j)): the dashpots' η = 2ζ √K √m_eff.
    #[inline]
    pub fn pair_sqrt_meff(g: &GrainSet, i: usize, j: usize) -> Real {
        sqrt_meff(g.mass[i], g.mass[j])
    }

    /// √m_eff of two masses, m_eff = m_i m_j/(m_i + m_j).
    #[inline(always)]
    pub fn sqrt_meff(mi: Real, mj: Real) -> Real {
        (mi * mj / (mi + mj)).sqrt()
    }

    /// The rolling constants of two grains given as (mass, radius, moment of inertia): rolling
    /// radius r_i r_j/(r_i + r_j), effective moment of inertia about the contact
    /// 1/(1/(I_i + m_i r_i²) + 1/(I_j + m_j r_j²)); `None` when either rotation is locked.
    #[inline(always)]
    pub fn rolling_of_pair(
        c: &ContactParameters,
        (mi, ri, ii): (Real, Real, Real),
        (mj, rj, ij): (Real, Real, Real),
    ) -> Option<RollingConstants> {
        let about = |m: Real, r: Real, i: Real| 1.0 / (i + m * r.powi(2));
        let turns = ii.is_finite() && ij.is_finite();
        turns.then(|| {
            RollingConstants::new(
                c,
                ri * rj / (ri + rj),
                1.0 / (about(mi, ri, ii) + about(mj, rj, ij)),
            )
        })
    }

    /// The rolling constants of a grain (mass, radius, moment of inertia) against a wall: rolling
    /// radius r, moment of inertia about the contact I + m r²; `None` when its rotation is locked.
    #[inline(always)]
    pub fn rolling_of_wall(
        c: &ContactParameters,
        (m, r, i): (Real, Real, Real),
    ) -> Option<RollingConstants> {
        i.is_finite()
            .then(|| RollingConstants::new(c, r, i + m * r * r))
    }

    /// The rolling constants of the contact of grains `i` and `j` under `c`: rolling radius
    /// r_i r_j/(r_i + r_j) and the effective moment of inertia about the contact,
    /// 1/(1/(I_i + m_i r_i²) + 1/(I_j + m_j r_j²)). `None` when either grain's rotation is locked
    /// (infinite inertia): such a pair takes no rolling moment.
    #[inline]
    pub fn pair_rolling(
        c: &ContactParameters,
        g: &GrainSet,
        i: usize,
        j: usize,
    ) -> Option<RollingConstants> {
        let of = |k: usize| (g.mass[k], g.radius[k], g.inertia[k]);
        rolling_of_pair(c, of(i), of(j))
    }

    /// √m of grain `i`: a wall is an immovable partner, so m_eff = m.
    #[inline]
    pub fn wall_sqrt_mass(g: &GrainSet, i: usize) -> Real {
        g.mass[i].sqrt()
    }

    /// The rolling constants of grain `i` against a wall (infinite radius and inertia): rolling
    /// radius r_i, moment of inertia about the contact I_i + m_i r_i². `None` when the grain's
    /// rotation is locked.
    #[inline]
    pub fn wall_rolling(c: &ContactParameters, g: &GrainSet, i: usize) -> Option<RollingConstants> {
        rolling_of_wall(c, (g.mass[i], g.radius[i], g.inertia[i]))
    }
}

impl RollingConstants {
    /// The constants of a contact with rolling radius `rr` and effective moment of inertia `ir`
    /// about the contact (kg m²), under `c`.
    #[inline(always)]
    pub fn new(c: &ContactParameters, rr: Real, ir: Real) -> Self {
        let k = c.rolling_stiffness(rr);
        Self {
            stiffness: k,
            damping: 2.0 * c.rolling_damping_ratio * (ir * k).sqrt(),
            arm: c.rolling_friction * rr,
        }
    }

    /// The contact rolling at relative rate `rate` (rad/s).
    #[inline(always)]
    pub fn at<T: Tangent>(self, rate: T) -> Rolling<T> {
        Rolling {
            rate,
            stiffness: self.stiffness,
            damping: self.damping,
            arm: self.arm,
        }
    }
}

/// The elastic–plastic rolling moment on i (−M on j) for a contact carrying the normal force
/// `normal` (> 0), updating the rolling spring `spring` in place: `M_k ← M_k − k_r ω_r Δt`, clipped
/// to `|M_k| = μ_r R_r · normal` (no dashpot there), else `M = M_k − C_r ω_r`.
#[inline(always)]
pub fn rolling_moment<T: Tangent>(r: Rolling<T>, spring: &mut T, normal: Real, dt: Real) -> T {
    let mk = *spring - r.rate.scaled(r.stiffness).scaled(dt);
    let limit = r.arm * normal;
    if mk.reaches(limit) {
        let mk = mk.clipped(limit);
        *spring = mk;
        mk
    } else {
        *spring = mk;
        mk - r.rate.scaled(r.damping)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classic_formula_inverts_the_exponential_decay() {
        for e in [0.1, 0.3, 0.5, 0.9] {
            let z: Real = classic_damping_ratio(e);
            let back = (-z * std::f64::consts::PI / (1.0 - z * z).sqrt()).exp();
            assert!((back - e).abs() < 1e-12);
        }
    }

    #[test]
    fn no_tension_restitution_is_continuous_through_critical_damping() {
        let below = no_tension_restitution(1.0 - 1e-6).0;
        let at = no_tension_restitution(1.0).0;
        let above = no_tension_restitution(1.0 + 1e-6).0;
        assert!((below - at).abs() < 1e-5 && (above - at).abs() < 1e-5);
        assert!((no_tension_restitution(0.0).0 - 1.0).abs() < 1e-12);
    }

    fn law() -> ContactLaw {
        ContactLaw {
            normal: SpringDashpot {
                stiffness: 1e5,
                damping: 2.0,
            },
            tangential: SpringDashpot {
                stiffness: 5e4,
                damping: 1.0,
            },
            friction: 0.5,
        }
    }

    fn kin(overlap: Real, normal_speed: Real, tangential_speed: Real) -> ContactKinematics {
        ContactKinematics {
            overlap,
            normal_speed,
            tangential_speed,
        }
    }

    #[test]
    fn sustained_slip_carries_exactly_mu_times_the_normal_spring_force() {
        // Coulomb's law: once sliding, |F_t| = μ K_n δ, and the slider stores that limit.
        let k = kin(1e-4, 0.0, 0.3);
        let mut shear = 0.0;
        let mut last = (0.0, 0.0);
        for _ in 0..1000 {
            last = law().evaluate(k, &mut shear, 1e-5, false).expect("pushing");
        }
        let coulomb = 0.5 * 1e5 * 1e-4;
        assert!((last.0 - 10.0).abs() < 1e-12, "normal {}", last.0);
        assert!((last.1 - coulomb).abs() < 1e-12, "tangential {}", last.1);
        assert_eq!(shear, coulomb);
    }

    #[test]
    fn stuck_contact_below_the_limit_carries_spring_plus_dashpot() {
        // Below μ e_n the tangential force is the accumulated spring K_s v_t Δt plus η_s v_t.
        let k = kin(1e-3, 0.0, 0.01);
        let mut shear = 0.0;
        let (_, ft) = law().evaluate(k, &mut shear, 1e-5, false).unwrap();
        assert!((shear - 5e4 * 0.01 * 1e-5).abs() < 1e-15);
        assert!((ft - (shear + 1.0 * 0.01)).abs() < 1e-15);
    }

    #[test]
    fn separating_faster_than_the_spring_pushes_opens_the_no_tension_joint() {
        // K_n δ + η_n v_n ≤ 0 ⇔ v_n ≤ −K_n δ/η_n = −5 m/s here: no force, shear still stored.
        let at = |v: Real| kin(1e-4, v, 0.1);
        let mut shear = 0.0;
        assert!(law()
            .evaluate(at(-5.001), &mut shear, 1e-5, false)
            .is_none());
        assert!(shear != 0.0);
        assert!(law()
            .evaluate(at(-4.999), &mut shear, 1e-5, false)
            .is_some());
    }

    #[test]
    fn no_tension_calibration_round_trips() {
        for e in [0.05, 0.2, 0.3, 0.6, 0.95] {
            let z = no_tension_damping_ratio(e);
            assert!((no_tension_restitution(z).0 - e).abs() < 1e-10, "e = {e}");
        }
    }

    #[test]
    fn rolling_constants_are_ai_et_al_stiffness_damping_and_limit_arm() {
        // docs/model.md §1.1b: k_r = 2.25 K_n μ_r² R_r², C_r = 2 η_r sqrt(I_r k_r), limit arm μ_r R_r.
        let c = ContactParameters {
            normal_stiffness: 4.0e4,
            tangential_stiffness: 1.0e4,
            normal_damping_ratio: 0.2,
            tangential_damping_ratio: 0.2,
            friction: 0.5,
            wall_friction: 0.5,
            rolling_friction: 0.3,
            rolling_damping_ratio: 0.25,
        };
        let (rr, ir) = (7.5e-4, 2.0e-9);
        let k = RollingConstants::new(&c, rr, ir);
        let kr = 2.25 * 4.0e4 * 0.09 * rr * rr;
        assert!((k.stiffness - kr).abs() <= 1e-12 * kr, "{}", k.stiffness);
        let cr = 2.0 * 0.25 * (ir * kr).sqrt();
        assert!((k.damping - cr).abs() <= 1e-12 * cr, "{}", k.damping);
        assert!((k.arm - 0.3 * rr).abs() <= 1e-15, "{}", k.arm);
        // The per-step view carries the rate and the same constants.
        let r = k.at(-3.0);
        assert_eq!(
            (r.rate, r.stiffness, r.damping, r.arm),
            (-3.0, k.stiffness, k.damping, k.arm)
        );
    }
}
