//! Dimension-dependent types in one place (the rapier/parry convention).
//!
//! The model is a vertical 2D plane: `x` horizontal, `z` up (PHYSICS.md §0). Every other module
//! names [`Real`] and [`Vector`] instead of a concrete dimension, so a 3D variant would be a change
//! of these aliases plus the few functions below, not a copy of the solvers.

/// Floating-point type of the whole physics core (SI units throughout).
pub type Real = f64;

/// A vector in the x–z plane: component 0 is x (horizontal), component 1 is z (up).
pub type Vector = nalgebra::Vector2<Real>;

/// Builds a vector from its x and z components.
#[inline(always)]
pub fn vector(x: Real, z: Real) -> Vector {
    Vector::new(x, z)
}

/// The vector rotated by +90° (anticlockwise): the contact tangent of PHYSICS.md §1.1.
#[inline(always)]
pub fn perp(v: Vector) -> Vector {
    Vector::new(-v.y, v.x)
}

/// `v / s`: both components divided by one packed SSE2 instruction on x86-64 (SSE2 is part of that
/// architecture's baseline), two scalar divisions elsewhere. Each lane is the IEEE quotient, so the
/// bits are those of `v / s`; the divider (shared with the square root) is busy once instead of twice.
#[inline(always)]
pub fn div_by(v: Vector, s: Real) -> Vector {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{
            _mm_cvtsd_f64, _mm_div_pd, _mm_set1_pd, _mm_set_pd, _mm_unpackhi_pd,
        };
        // SAFETY: SSE2 is enabled on every x86-64 target, and these intrinsics touch registers only.
        unsafe {
            let q = _mm_div_pd(_mm_set_pd(v.y, v.x), _mm_set1_pd(s));
            Vector::new(_mm_cvtsd_f64(q), _mm_cvtsd_f64(_mm_unpackhi_pd(q, q)))
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        v / s
    }
}

/// Scalar cross product a × b (the y-component of the 3D cross product with this orientation).
#[inline(always)]
pub fn cross(a: Vector, b: Vector) -> Real {
    a.x * b.y - a.y * b.x
}

/// Volume of a sphere of diameter `d`: π d³ / 6.
#[inline(always)]
pub fn sphere_volume(d: Real) -> Real {
    std::f64::consts::PI * d * d * d / 6.0
}

/// Projected (frontal) area of a sphere of diameter `d`: π d² / 4.
#[inline(always)]
pub fn sphere_area(d: Real) -> Real {
    std::f64::consts::PI * d * d / 4.0
}

#[cfg(test)]
mod tests {
    use super::{div_by, vector, Real};
    use crate::rng::SplitMix64;

    /// `div_by` returns, bit for bit, the two quotients of scalar IEEE division, for random operands
    /// over the whole range of exponents and for the special values (±0, subnormals, ±∞, NaN).
    #[test]
    fn packed_division_gives_the_bits_of_scalar_division() {
        let special = [
            0.0,
            -0.0,
            Real::MIN_POSITIVE / 8.0,
            -Real::MIN_POSITIVE,
            1.0,
            -3.0,
            Real::MAX,
            Real::INFINITY,
            Real::NEG_INFINITY,
            Real::NAN,
        ];
        let mut rng = SplitMix64::new(11);
        let mut values: Vec<Real> = special.to_vec();
        for _ in 0..2000 {
            values.push(Real::from_bits(rng.next_u64()));
        }
        let bits = |x: Real| if x.is_nan() { u64::MAX } else { x.to_bits() };
        for w in values.windows(3) {
            let (v, s) = (vector(w[0], w[1]), w[2]);
            let q = div_by(v, s);
            assert_eq!(bits(q.x), bits(v.x / s), "{} / {}", v.x, s);
            assert_eq!(bits(q.y), bits(v.y / s), "{} / {}", v.y, s);
        }
    }
}
