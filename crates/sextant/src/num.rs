//! Float-to-index rounding for the per-beam hot loops.
//!
//! Rust's `as` casts from float to integer saturate (NaN to 0, out-of-range values to the
//! bounds), which costs a dozen instructions per value and keeps the compiler from
//! vectorising a loop. The loops that run once per beam per particle (the beam-model sum,
//! the lookup-table read) instead round with float operations only, through
//! [`floor_index`].

/// 2⁵²: for y in [0, 2⁵¹], y + 2⁵² is y rounded to an integer, held in the low bits of
/// the sum's mantissa.
const TWO_52: f64 = 4_503_599_627_370_496.0;

/// ⌊y⌋ for 0 ≤ y < 2³¹ (the caller clamps; other inputs give an unspecified value below
/// 2³², never a panic), with float operations only: (y + 2⁵²) − 2⁵² is y rounded to the
/// nearest integer, one comparison turns that into the floor, and adding 2⁵² again puts
/// the floor in the low 32 bits of the sum.
#[inline]
pub(crate) fn floor_index(y: f64) -> u32 {
    let r = (y + TWO_52) - TWO_52;
    let floor = r - if r > y { 1.0 } else { 0.0 };
    (floor + TWO_52).to_bits() as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_of_ties_fractions_and_integers() {
        for (y, want) in [
            (0.0, 0),
            (-0.0, 0),
            (0.4999999999999999, 0),
            (0.5, 0),
            (0.5000000000000001, 0),
            (0.9999999999999999, 0),
            (1.0, 1),
            (1.5, 1),
            (2.5, 2),
            (3.5, 3),
            (199.99999999999997, 199),
            (200.0, 200),
            (2_147_483_647.0, 2_147_483_647),
            (2_147_483_646.5, 2_147_483_646),
        ] {
            assert_eq!(floor_index(y), want, "floor of {y}");
        }
        for k in 0..10_000u32 {
            let y = f64::from(k) * 0.37;
            assert_eq!(floor_index(y), y.floor() as u32, "floor of {y}");
        }
    }
}
