//! Inline exponential and logarithm for the material hot path (the Ogden powers λ̄^α).
//!
//! The library functions `f64::exp` and `f64::ln` are calls into the C library; in the
//! Ogden update four exponentials and two logarithms per point are a large part of the time,
//! and each call also spills the caller's live floating-point registers. These versions are
//! short, branch-light and inline, so the compiler interleaves the independent evaluations.
//! Both are accurate to about 1 ulp (checked in the tests against the library functions
//! over the whole range the materials use, |x| ≤ 700 for [`exp`]); arguments outside their
//! fast range (and NaN, ±∞, 0, negative or subnormal inputs of [`ln`]) go to the library
//! functions, so the special values are the same.
//!
//! **exp.** x = (32 n + j) ln2/32 + r with n, j integers, 0 ≤ j < 32 and |r| ≤ ln2/64
//! (Cody–Waite reduction with ln2/32 split in a 32-bit head and a tail, exact for
//! |n| < 2^20), then e^x = 2^n · 2^(j/32) · e^r, 2^(j/32) from a table of the 32 correctly
//! rounded values and e^r − 1 = r + r²/2 + … + r⁶/720 (truncation ≤ r⁷/5040 < 4e-18).
//!
//! **ln.** x = 2^k m with m ∈ [√½, √2), s = (m − 1)/(m + 1) (|s| ≤ 0.172, m − 1 exact), and
//! ln m = 2 atanh s = 2s + s p, p = Σ_{i≥1} 2 s^(2i)/(2i+1) summed to i = 10 (truncation
//! < 1e-18 relative), formed as f − s (f − p) with f = m − 1; ln x = k ln2 + ln m with ln2
//! in a head and a tail.

/// 2^(j/32), j = 0..31, correctly rounded.
const EXP2_32: [f64; 32] = [
    f64::from_bits(0x3FF0000000000000),
    f64::from_bits(0x3FF059B0D3158574),
    f64::from_bits(0x3FF0B5586CF9890F),
    f64::from_bits(0x3FF11301D0125B51),
    f64::from_bits(0x3FF172B83C7D517B),
    f64::from_bits(0x3FF1D4873168B9AA),
    f64::from_bits(0x3FF2387A6E756238),
    f64::from_bits(0x3FF29E9DF51FDEE1),
    f64::from_bits(0x3FF306FE0A31B715),
    f64::from_bits(0x3FF371A7373AA9CB),
    f64::from_bits(0x3FF3DEA64C123422),
    f64::from_bits(0x3FF44E086061892D),
    f64::from_bits(0x3FF4BFDAD5362A27),
    f64::from_bits(0x3FF5342B569D4F82),
    f64::from_bits(0x3FF5AB07DD485429),
    f64::from_bits(0x3FF6247EB03A5585),
    f64::from_bits(0x3FF6A09E667F3BCD),
    f64::from_bits(0x3FF71F75E8EC5F74),
    f64::from_bits(0x3FF7A11473EB0187),
    f64::from_bits(0x3FF82589994CCE13),
    f64::from_bits(0x3FF8ACE5422AA0DB),
    f64::from_bits(0x3FF93737B0CDC5E5),
    f64::from_bits(0x3FF9C49182A3F090),
    f64::from_bits(0x3FFA5503B23E255D),
    f64::from_bits(0x3FFAE89F995AD3AD),
    f64::from_bits(0x3FFB7F76F2FB5E47),
    f64::from_bits(0x3FFC199BDD85529C),
    f64::from_bits(0x3FFCB720DCEF9069),
    f64::from_bits(0x3FFD5818DCFBA487),
    f64::from_bits(0x3FFDFC97337B9B5F),
    f64::from_bits(0x3FFEA4AFA2A490DA),
    f64::from_bits(0x3FFF50765B6E4540),
];

/// 32/ln 2.
const INV_LN2_32: f64 = 46.166_241_308_446_83;
/// Head of ln2/32 (32 significant bits, so that n · head is exact for |n| < 2^21).
const LN2_32_HI: f64 = f64::from_bits(0x3F96_2E42_FEE0_0000);
/// Tail ln2/32 − head.
const LN2_32_LO: f64 = 5.963_171_653_970_586_6e-12;
/// Head of ln 2 (32 significant bits).
const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
/// Tail ln 2 − head.
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
/// 1.5 · 2^52: adding it rounds a double of magnitude < 2^51 to an integer (ties to even),
/// held in the low bits of the sum.
const ROUND_SHIFT: f64 = 6_755_399_441_055_744.0;

/// e^x, within about 1 ulp of the exact value (see the module doc); |x| ≥ 700, NaN and ±∞
/// go to [`f64::exp`].
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    if !exp_in_range(x) {
        return x.exp();
    }
    exp_core(x)
}

/// True where [`exp`] uses [`exp_core`] (|x| < 700).
#[inline(always)]
pub fn exp_in_range(x: f64) -> bool {
    x.abs() < 700.0
}

/// The branch-free part of [`exp`], for x with [`exp_in_range`] (meaningless elsewhere,
/// but never panics).
#[inline(always)]
pub fn exp_core(x: f64) -> f64 {
    let shifted = x * INV_LN2_32 + ROUND_SHIFT;
    let nf = shifted - ROUND_SHIFT;
    let n = (shifted.to_bits() as i64).wrapping_sub(ROUND_SHIFT.to_bits() as i64);
    let r = (x - nf * LN2_32_HI) - nf * LN2_32_LO;
    // e^r − 1, Estrin-like: r + r² (1/2 + r/6 + r² (1/24 + r/120 + r²/720)).
    let r2 = r * r;
    let q = r + r2
        * ((0.5 + r * (1.0 / 6.0)) + r2 * ((1.0 / 24.0 + r * (1.0 / 120.0)) + r2 * (1.0 / 720.0)));
    // 2^(n >> 5) · 2^(j/32) by adding to the exponent field (|n >> 5| ≤ 1010: normal).
    let t = EXP2_32[(n & 31) as usize];
    let scale = f64::from_bits((t.to_bits() as i64).wrapping_add((n >> 5) << 52) as u64);
    scale + scale * q
}

/// ln x, within about 1 ulp of the exact value (see the module doc); x ≤ 0, subnormal x,
/// NaN and +∞ go to [`f64::ln`].
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    if !ln_in_range(x) {
        return x.ln();
    }
    ln_core(x)
}

/// True where [`ln`] uses [`ln_core`] (normal positive finite x).
#[inline(always)]
pub fn ln_in_range(x: f64) -> bool {
    (f64::MIN_POSITIVE..f64::INFINITY).contains(&x)
}

/// The branch-free part of [`ln`], for x with [`ln_in_range`] (meaningless elsewhere, but
/// never panics).
#[inline(always)]
pub fn ln_core(x: f64) -> f64 {
    let bits = x.to_bits();
    let m1 = f64::from_bits((bits & 0x000F_FFFF_FFFF_FFFF) | 0x3FF0_0000_0000_0000);
    let high = m1 > std::f64::consts::SQRT_2;
    let k = ((bits >> 52) as i64) - 1023 + high as i64;
    let m = if high { 0.5 * m1 } else { m1 };
    let f = m - 1.0;
    let s = f / (m + 1.0);
    let z = s * s;
    let z2 = z * z;
    let z4 = z2 * z2;
    // Σ_{i=1..10} 2 z^i/(2i + 1), Estrin's scheme.
    let p = z
        * ((2.0 / 3.0 + z * (2.0 / 5.0))
            + z2 * (2.0 / 7.0 + z * (2.0 / 9.0))
            + z4 * ((2.0 / 11.0 + z * (2.0 / 13.0))
                + z2 * (2.0 / 15.0 + z * (2.0 / 17.0))
                + z4 * (2.0 / 19.0 + z * (2.0 / 21.0))));
    // ln m = 2s + s p = f − s (f − p) (since 2s = f − s f): f is exact and the correction
    // is small, so the result carries little more than its final rounding; the head of
    // k ln2 is added to f first (exact for k = −1 by Sterbenz's lemma).
    let kf = k as f64;
    (kf * LN2_HI + f) + (kf * LN2_LO - s * (f - p))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place of `want`.
    fn ulps(got: f64, want: f64) -> f64 {
        let ulp = f64::from_bits(want.abs().to_bits() + 1) - want.abs();
        (got - want).abs() / ulp
    }

    #[test]
    fn table_is_two_to_the_j_over_32() {
        for (j, &t) in EXP2_32.iter().enumerate() {
            assert!(ulps(t, (j as f64 / 32.0).exp2()) <= 0.5, "j = {j}");
        }
        assert_eq!(LN2_32_HI + LN2_32_LO, std::f64::consts::LN_2 / 32.0);
        assert_eq!(LN2_HI + LN2_LO, std::f64::consts::LN_2);
        assert_eq!(INV_LN2_32, 32.0 / std::f64::consts::LN_2);
    }

    #[test]
    fn exp_matches_the_library_function() {
        let mut worst: f64 = 0.0;
        // The Ogden range (|α ln λ̄| up to tens), denser near 0, and the full fast range.
        for k in 0..400_001 {
            let t = (k as f64 - 200_000.0) / 200_000.0;
            for x in [699.999 * t, 40.0 * t, 1e-3 * t, 1e-9 * t, 0.7 * t * t * t] {
                let u = ulps(exp(x), x.exp());
                assert!(u <= 1.0, "x = {x:e}: {} vs {}", exp(x), x.exp());
                worst = worst.max(u);
            }
        }
        assert!(worst <= 1.0, "{worst}");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(1.0), std::f64::consts::E);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(800.0), f64::INFINITY);
        assert_eq!(exp(-750.0), (-750f64).exp());
    }

    #[test]
    fn ln_matches_the_library_function() {
        let mut worst: f64 = 0.0;
        for k in 0..400_001 {
            let t = (k as f64 - 200_000.0) / 200_000.0;
            // Ratios of principal stretches (near 1), wide range, and near √2 (the split).
            for x in [
                1.0 + 0.5 * t,
                1.0 + 1e-6 * t,
                10f64.powf(300.0 * t),
                std::f64::consts::SQRT_2 * (1.0 + 1e-9 * t),
                0.5 * std::f64::consts::SQRT_2 * (1.0 + 1e-9 * t),
            ] {
                let u = ulps(ln(x), x.ln());
                assert!(u <= 1.0, "x = {x:e}: {} vs {}", ln(x), x.ln());
                worst = worst.max(u);
            }
        }
        assert!(worst <= 1.0, "{worst}");
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(ln(2.0), std::f64::consts::LN_2);
        assert!(ln(-1.0).is_nan() && ln(f64::NAN).is_nan());
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
        assert_eq!(ln(f64::INFINITY), f64::INFINITY);
        assert_eq!(ln(1e-310), (1e-310f64).ln());
    }
}
