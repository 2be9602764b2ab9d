//! Small helpers shared by the element kernels: the velocity gradient from summed outer
//! products, node-major outer sums, and a fast cube root. (The hexahedron's own kernel is
//! in [`super::hex_modal`].)

use nalgebra::Matrix3;

/// The velocity gradient L = (1/V) Σ_I v_I ⊗ ∂V/∂x_I from the summed outer products
/// `lv` = Σ_I v_I ⊗ ∂V/∂x_I (1/s · m³) and `inv_vol` = 1/V (1/m³).
pub fn velocity_gradient(lv: &[[f64; 3]; 3], inv_vol: f64) -> Matrix3<f64> {
    Matrix3::new(
        lv[0][0] * inv_vol,
        lv[0][1] * inv_vol,
        lv[0][2] * inv_vol,
        lv[1][0] * inv_vol,
        lv[1][1] * inv_vol,
        lv[1][2] * inv_vol,
        lv[2][0] * inv_vol,
        lv[2][1] * inv_vol,
        lv[2][2] * inv_vol,
    )
}

/// The deformation gradient F = I + G from the displacement gradient `g` = Σ_I u_I ⊗ B0_I
/// (G_rc = g[r][c], dimensionless): 1 + g on the diagonal, the same sums.
#[inline(always)]
pub fn identity_plus(g: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::new(
        g[0][0] + 1.0,
        g[0][1],
        g[0][2],
        g[1][0],
        g[1][1] + 1.0,
        g[1][2],
        g[2][0],
        g[2][1],
        g[2][2] + 1.0,
    )
}

/// tr L = Σ_r d_r · `inv_vol` for the diagonal d_r of Σ_I v_I ⊗ ∂V/∂x_I (1/s), with the
/// same rounding as `velocity_gradient(lv, inv_vol).trace()`.
#[inline(always)]
pub fn rate_of_volume(d: &[f64; 3], inv_vol: f64) -> f64 {
    d[0] * inv_vol + d[1] * inv_vol + d[2] * inv_vol
}

/// The diagonal of [`outer_sum_nodes`], Σ_I a_I[r] b_I[r] (the same sums in the same order).
#[inline(always)]
pub fn outer_diagonal_nodes<const N: usize>(a: &[[f64; 3]; N], b: &[[f64; 3]; N]) -> [f64; 3] {
    let mut d = [0.0; 3];
    for i in 0..N {
        for r in 0..3 {
            d[r] += a[i][r] * b[i][r];
        }
    }
    d
}

/// Σ_I a_I ⊗ b_I (N nodes, node-major arrays), summed in node order, as a matrix.
#[inline(always)]
pub fn outer_sum_nodes<const N: usize>(a: &[[f64; 3]; N], b: &[[f64; 3]; N]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..N {
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] += a[i][r] * b[i][c];
            }
        }
    }
    m
}

/// Cube root x^(1/3) of a positive finite `x` (the F-bar factor (J̄/J)^(1/3)); other
/// inputs (0, negative, NaN, ∞) go to [`f64::cbrt`].
///
/// A start from the exponent bits (the biased exponent divided by 3, relative error
/// ≤ 6 %), then Halley steps y ← y (y³ + 2x)/(2y³ + x) (cubic convergence: 6e-2 → 2e-4 →
/// 1e-11 → rounding), three of them; the result is within 1 ulp of the correctly rounded
/// root (checked in the tests).
#[inline]
pub fn cbrt(x: f64) -> f64 {
    if !(x > 0.0 && x < f64::INFINITY) || x < f64::MIN_POSITIVE {
        return x.cbrt();
    }
    // bits(x)/3 + (1023 − 1023/3)·2^52 ≈ bits(x^(1/3)), minus a bias that centres the error.
    let mut y = f64::from_bits(x.to_bits() / 3 + 0x2A9F_7893_782D_A1CE);
    for _ in 0..2 {
        let y3 = y * y * y;
        y *= (y3 + 2.0 * x) / (2.0 * y3 + x);
    }
    // A last Newton step as a small correction: y − (y³ − x)/(3y²).
    let y2 = y * y;
    y - (y2 * y - x) / (3.0 * y2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cube_root_within_one_ulp() {
        let mut worst: f64 = 0.0;
        for k in 0..200_001 {
            // 1e-6 … 1e6, denser near 1 (the F-bar factor).
            let t = (k as f64 - 100_000.0) / 100_000.0;
            for x in [10f64.powf(6.0 * t), 1.0 + 0.1 * t, 1.0 + 1e-4 * t] {
                let want = x.cbrt();
                let got = cbrt(x);
                let ulp = (want.to_bits() as i64 - got.to_bits() as i64).abs();
                assert!(ulp <= 1, "x = {x:e}: {got:e} vs {want:e}");
                worst = worst.max(((got - want) / want).abs());
            }
        }
        assert!(worst < 2.3e-16, "{worst:e}");
        assert_eq!(cbrt(8.0), 2.0);
        assert_eq!(cbrt(1.0), 1.0);
        assert_eq!(cbrt(0.0), 0.0);
        assert!(cbrt(f64::NAN).is_nan());
        assert_eq!(cbrt(-8.0), -2.0);
    }
}
