//! Contract: `math::div_by`, the contact normal's packed division, returns bit for bit the two
//! quotients of scalar IEEE division, for random operands over the whole range of exponents and for
//! the special values (±0, subnormals, ±∞, NaN). (Here rather than in `math`'s unit tests so that
//! `math`, the bottom of the module graph, uses no other module of the crate, not even in tests.)

use dumpsim::math::{div_by, vector, Real};
use dumpsim::rng::SplitMix64;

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
