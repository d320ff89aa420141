//! Fluid force on a grain (paper eqs. 4–6, docs/model.md §1.2).
//!
//! With the grain velocity relative to the fluid `u' = v_p − u_f` and `Re = d |u'| / ν`:
//!
//! * drag `f_D = −½ C_D A ρw |u'| u'`; the paper's law is `C_D = 24/Re + C_D0` (C_D0 = 2.0), so
//!   `½ C_D A ρw |u'| = 3π ν d ρw + (π/8) C_D0 d² ρw |u'|`, finite at u' = 0;
//! * buoyancy `+ρ V g ẑ` and weight `−ρs V g ẑ` (ρ = ρw by default, or the local mixture density);
//! * added mass `m' = C_m ρw V` (C_m = 0.5) and added inertia `I' = c_I I` (c_I = 0).
//!
//! A grain whose centre is above the water surface (z > h) feels neither drag nor buoyancy and has no
//! added mass (there is no water there to accelerate).
//!
//! Terminal settling speed for the paper's law: `w_t = sqrt(36ν²/d² + (2/3) R g d) − 6ν/d` with
//! `R = ρs/ρw − 1` ([`DragLaw::terminal_speed`] solves the general balance).

use crate::math::{Real, Vector, Vector3};
use serde::{Deserialize, Serialize};

/// A drag correlation C_D(Re).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum DragLaw {
    /// The paper's `C_D = 24/Re + C_D0`.
    Paper {
        /// C_D0, the high-Reynolds-number limit (default 2.0, the paper's value).
        cd0: Real,
    },
    /// Schiller & Naumann (1933): `C_D = 24/Re (1 + 0.15 Re^0.687)` for Re < 1000, 0.44 above.
    SchillerNaumann,
    /// Ferguson & Church (2004, J. Sediment. Res. 74, 933), for natural grains:
    /// `C_D = (1/3) (sqrt(0.75 C2) + sqrt(0.75 C2 + 4 C1/Re))²`, the drag whose terminal speed is
    /// their `w = R g D²/(C1 ν + sqrt(0.75 C2 R g D³))`. C1 = 18 (Stokes), C2 = 1.0 for natural
    /// sand with sieve diameters (0.4 for smooth spheres, 1.2 for very angular grains): 3 mm quartz
    /// sand then settles at 0.247 m/s, against the paper's law's 0.178.
    FergusonChurch {
        /// C1, the viscous constant (18).
        c1: Real,
        /// C2, the limiting drag coefficient at high Re (1.0 for natural sand).
        c2: Real,
    },
}

impl Default for DragLaw {
    fn default() -> Self {
        DragLaw::Paper { cd0: 2.0 }
    }
}

impl DragLaw {
    /// `C_D |u'|` for a grain of diameter `d` moving at relative speed `speed` in a fluid of kinematic
    /// viscosity `nu`. Written so that it stays finite at zero speed.
    #[inline(always)]
    pub fn cd_times_speed(&self, d: Real, speed: Real, nu: Real) -> Real {
        self.cd_times_speed_with(stokes_term(d, nu), d, speed, nu)
    }

    /// [`DragLaw::cd_times_speed`] given the grain's Stokes term `24ν/d` ([`stokes_term`]), which
    /// depends on the grain and the fluid only (the same bits as computing it here).
    #[inline(always)]
    pub fn cd_times_speed_with(&self, stokes: Real, d: Real, speed: Real, nu: Real) -> Real {
        match *self {
            DragLaw::Paper { cd0 } => stokes + cd0 * speed,
            DragLaw::SchillerNaumann => {
                let re = d * speed / nu;
                if re < 1000.0 {
                    stokes * (1.0 + 0.15 * re.powf(0.687))
                } else {
                    0.44 * speed
                }
            }
            // C_D |u'| = (a sqrt(|u'|) + sqrt(a² |u'| + 4 C1 ν/d))²/3 with a = sqrt(0.75 C2): finite
            // at zero speed.
            DragLaw::FergusonChurch { c1, c2 } => {
                let a = (0.75 * c2).sqrt();
                let r = (a * a * speed + 4.0 * c1 * nu / d).sqrt();
                (a * speed.sqrt() + r).powi(2) / 3.0
            }
        }
    }

    /// Drag coefficient at Reynolds number `re` (> 0).
    pub fn coefficient(&self, re: Real) -> Real {
        match *self {
            DragLaw::Paper { cd0 } => 24.0 / re + cd0,
            DragLaw::SchillerNaumann => {
                if re < 1000.0 {
                    24.0 / re * (1.0 + 0.15 * re.powf(0.687))
                } else {
                    0.44
                }
            }
            DragLaw::FergusonChurch { c1, c2 } => {
                let a = (0.75 * c2).sqrt();
                (a + (a * a + 4.0 * c1 / re).sqrt()).powi(2) / 3.0
            }
        }
    }

    /// Terminal settling speed of an isolated sphere: the root of
    /// `½ C_D(Re) (π d²/4) ρw w² = (ρs − ρw) (π d³/6) g`, by bisection (monotone in w).
    pub fn terminal_speed(&self, d: Real, rho_s: Real, rho_w: Real, nu: Real, g: Real) -> Real {
        let excess = 4.0 / 3.0 * (rho_s - rho_w) / rho_w * g * d; // = C_D w² at balance
        let f = |w: Real| self.cd_times_speed(d, w, nu) * w - excess;
        let (mut lo, mut hi) = (0.0, 1.0);
        while f(hi) < 0.0 {
            hi *= 2.0;
        }
        for _ in 0..200 {
            let m = 0.5 * (lo + hi);
            if f(m) < 0.0 {
                lo = m;
            } else {
                hi = m;
            }
        }
        0.5 * (lo + hi)
    }
}

/// The paper's closed form for the terminal speed with `C_D = 24/Re + 2`:
/// `w_t = sqrt(36ν²/d² + (2/3) R g d) − 6ν/d` (docs/model.md §1.2).
pub fn paper_terminal_speed(d: Real, rho_s: Real, rho_w: Real, nu: Real, g: Real) -> Real {
    let r = rho_s / rho_w - 1.0;
    (36.0 * nu * nu / (d * d) + 2.0 / 3.0 * r * g * d).sqrt() - 6.0 * nu / d
}

/// Ferguson & Church's (2004) closed form of the settling speed of a natural grain:
/// `w = R g D²/(C1 ν + sqrt(0.75 C2 R g D³))`, R = ρs/ρw − 1.
pub fn ferguson_church_terminal_speed(
    d: Real,
    rho_s: Real,
    rho_w: Real,
    nu: Real,
    g: Real,
    (c1, c2): (Real, Real),
) -> Real {
    let r = rho_s / rho_w - 1.0;
    r * g * d * d / (c1 * nu + (0.75 * c2 * r * g * d * d * d).sqrt())
}

/// The medium the grains move in.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Medium {
    /// No fluid at all (verification of the contact law).
    Dry,
    /// Water filling z ≤ `surface`.
    Water(WaterParameters),
}

/// Water and the fluid-force model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WaterParameters {
    /// Water surface height h (m).
    pub surface: Real,
    /// Water density ρw (kg/m³).
    pub density: Real,
    /// Kinematic viscosity ν (m²/s).
    pub kinematic_viscosity: Real,
    /// Drag law.
    #[serde(with = "plain_drag")]
    pub drag: DragLaw,
    /// Added-mass coefficient C_m.
    pub added_mass_coefficient: Real,
    /// Added inertia as a fraction of I.
    pub added_inertia_coefficient: Real,
    /// Use the sampled mixture density instead of ρw in buoyancy.
    pub mixture_buoyancy: bool,
}

/// [`DragLaw`] as a plain (code, constant, constant) triple, for encodings that do not describe
/// themselves (a checkpoint's bincode cannot read the scenario file's tagged form): 0 the paper's
/// law (C_D0), 1 Schiller–Naumann, 2 Ferguson–Church (C1, C2).
mod plain_drag {
    use super::DragLaw;
    use crate::math::Real;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(d: &DragLaw, s: S) -> Result<S::Ok, S::Error> {
        let t: (u8, Real, Real) = match *d {
            DragLaw::Paper { cd0 } => (0, cd0, 0.0),
            DragLaw::SchillerNaumann => (1, 0.0, 0.0),
            DragLaw::FergusonChurch { c1, c2 } => (2, c1, c2),
        };
        t.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<DragLaw, D::Error> {
        let (code, a, b) = <(u8, Real, Real)>::deserialize(d)?;
        match code {
            0 => Ok(DragLaw::Paper { cd0: a }),
            1 => Ok(DragLaw::SchillerNaumann),
            2 => Ok(DragLaw::FergusonChurch { c1: a, c2: b }),
            c => Err(serde::de::Error::custom(format!(
                "unknown drag law code {c}"
            ))),
        }
    }
}

/// The Stokes term `24ν/d` of `C_D |u'|` (`24/Re · |u'|`) for a grain of diameter `d`.
#[inline(always)]
pub fn stokes_term(d: Real, nu: Real) -> Real {
    24.0 * nu / d
}

/// The drag on a submerged grain, `−½ C_D A ρw |u'| u'` ([`DragConstants::force`]), with the
/// factors that do not depend on its motion, `½ A ρw` and `24ν/d`, computed once so that a step
/// pays only for what the relative velocity changes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragConstants {
    /// `½ A ρw` (kg/m).
    pub half_area_density: Real,
    /// `24ν/d` (m/s).
    pub stokes: Real,
}

impl DragConstants {
    /// The constants of a grain of diameter `diameter` and projected area `area` in water `w`.
    #[inline(always)]
    pub fn new(w: &WaterParameters, diameter: Real, area: Real) -> Self {
        Self {
            half_area_density: 0.5 * area * w.density,
            stokes: stokes_term(diameter, w.kinematic_viscosity),
        }
    }

    /// The drag `−½ C_D A ρw |u'| u'` at relative velocity `rel`.
    #[inline(always)]
    pub fn force(&self, w: &WaterParameters, diameter: Real, rel: Vector) -> Vector {
        -self.factor(w, diameter, rel.norm()) * rel
    }

    /// The drag on a sphere of the 3D model (docs/model.md §6: the same law, the same A and V), at
    /// relative velocity `rel`.
    #[inline(always)]
    pub fn force3(&self, w: &WaterParameters, diameter: Real, rel: Vector3) -> Vector3 {
        -self.factor(w, diameter, rel.norm()) * rel
    }

    /// `½ C_D A ρw |u'|` at relative speed `speed`: the drag is this times −u'.
    #[inline(always)]
    pub fn factor(&self, w: &WaterParameters, diameter: Real, speed: Real) -> Real {
        self.half_area_density
            * w.drag
                .cd_times_speed_with(self.stokes, diameter, speed, w.kinematic_viscosity)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_closed_form_matches_the_bisection_of_the_force_balance() {
        let law = DragLaw::default();
        let a = paper_terminal_speed(0.003, 2650.0, 998.2, 1.004e-6, 9.81);
        let b = law.terminal_speed(0.003, 2650.0, 998.2, 1.004e-6, 9.81);
        assert!((a - 0.1782).abs() < 5e-5, "{a}");
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }

    #[test]
    fn ferguson_church_law_settles_at_their_closed_form() {
        // The bisection of the force balance with the law's C_D against their formula, over sizes
        // from silt to gravel; 3 mm quartz sand at about 0.25 m/s (the figure 0.247).
        let law = DragLaw::FergusonChurch { c1: 18.0, c2: 1.0 };
        for d in [1e-4, 5e-4, 0.003, 0.00338, 0.01] {
            let a = ferguson_church_terminal_speed(d, 2650.0, 998.2, 1.004e-6, 9.81, (18.0, 1.0));
            let b = law.terminal_speed(d, 2650.0, 998.2, 1.004e-6, 9.81);
            assert!((a - b).abs() < 1e-12 * a, "d = {d}: {a} vs {b}");
        }
        let w3 = ferguson_church_terminal_speed(0.003, 2650.0, 998.2, 1.004e-6, 9.81, (18.0, 1.0));
        assert!((w3 - 0.247).abs() < 5e-4, "{w3}");
        // Stokes's limit: C_D → 24/Re when C1 = 18.
        let re = 1e-6;
        assert!((law.coefficient(re) * re / 24.0 - 1.0).abs() < 1e-2);
    }

    #[test]
    fn schiller_naumann_law_settles_at_the_root_of_its_balance() {
        // For Re < 1000 (a 1 mm grain: Re ≈ 150) the balance C_D(Re) w² = (4/3) R g d, solved for w
        // by Newton's method on the closed form of C_D, against the law's bisection.
        let (d, rs, rw, nu, g) = (0.001, 2650.0, 998.2, 1.004e-6, 9.81);
        let law = DragLaw::SchillerNaumann;
        let rhs = 4.0 / 3.0 * (rs / rw - 1.0) * g * d;
        let f = |w: Real| 24.0 * nu / d * (1.0 + 0.15 * (w * d / nu).powf(0.687)) * w - rhs;
        let mut w: Real = 0.2;
        for _ in 0..50 {
            let h = 1e-7;
            w -= f(w) / ((f(w + h) - f(w - h)) / (2.0 * h));
        }
        let b = law.terminal_speed(d, rs, rw, nu, g);
        assert!(w * d / nu < 1000.0);
        assert!((w - b).abs() < 1e-9, "{w} vs {b}");
    }

    #[test]
    fn cd_times_speed_agrees_with_the_coefficient() {
        for law in [
            DragLaw::default(),
            DragLaw::SchillerNaumann,
            DragLaw::FergusonChurch { c1: 18.0, c2: 1.0 },
        ] {
            for &w in &[0.01, 0.1, 0.5, 2.0] {
                let re = 0.003 * w / 1.004e-6;
                let a = law.cd_times_speed(0.003, w, 1.004e-6);
                assert!((a - law.coefficient(re) * w).abs() < 1e-12 * a.max(1.0));
            }
        }
    }
}
