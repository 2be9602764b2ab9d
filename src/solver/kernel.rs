//! Node-lane (structure-of-arrays) helpers of the hexahedron kernel: the eight nodes of one
//! element are the lanes of `[f64; 8]` arrays, one array per Cartesian component, so that
//! the loops over nodes of the element kernel auto-vectorise (plain loops over fixed
//! arrays; no `unsafe`, no platform intrinsics).
//!
//! The formulas are those of [`super::hex8`] (same mean gradient, same hourglass vectors);
//! only the order of the floating-point operations differs (sums over the nodes are formed
//! pairwise, divisions by constants are multiplications by their reciprocals), so results
//! agree with the scalar forms to rounding.

// Index loops over lanes are the point here (they auto-vectorise, iterators need not).
#![allow(clippy::needless_range_loop)]

use nalgebra::Matrix3;

use super::hex8::VOLUME_STENCIL;

/// One Cartesian component of the eight nodes of a hexahedron.
pub type Lanes8 = [f64; 8];
/// The three components (x, y, z) of the eight nodes: `soa[c][i]` = component c of node i.
pub type Soa8 = [Lanes8; 3];

/// Σ_i a_i, summed pairwise ((a0 + a4) + (a2 + a6)) + ((a1 + a5) + (a3 + a7)).
#[inline(always)]
pub fn sum8(a: &Lanes8) -> f64 {
    let mut h = [0.0; 4];
    for j in 0..4 {
        h[j] = a[j] + a[j + 4];
    }
    (h[0] + h[2]) + (h[1] + h[3])
}

/// Σ_i a_i b_i, summed as [`sum8`].
#[inline(always)]
pub fn dot8(a: &Lanes8, b: &Lanes8) -> f64 {
    let mut h = [0.0; 4];
    for j in 0..4 {
        h[j] = a[j] * b[j] + a[j + 4] * b[j + 4];
    }
    (h[0] + h[2]) + (h[1] + h[3])
}

/// Nodal array (`[[f64; 3]; 8]`, node-major) to node lanes.
#[inline(always)]
pub fn to_soa(a: &[[f64; 3]; 8]) -> Soa8 {
    let mut s = [[0.0; 8]; 3];
    for (i, ai) in a.iter().enumerate() {
        for c in 0..3 {
            s[c][i] = ai[c];
        }
    }
    s
}

/// Volume derivatives ∂V/∂x_I (m², lanes) and the volume V (m³) of the trilinear
/// hexahedron with node lanes `x` (m): the closed form of [`super::hex8::volume_derivatives`],
/// ∂V/∂x_I = (1/12)[(p1 + p2) × (p0 + p1) + (p0 + p4) × (p3 + p4) − (p2 + p5) × (p3 + p5)]
/// with p_k the coordinates (relative to node 0) of the stencil nodes
/// [`VOLUME_STENCIL`]`[I]`, evaluated for all eight nodes at once, and
/// V = (1/3) Σ_I (x_I − x_0) · ∂V/∂x_I.
#[inline(always)]
pub fn hex_volume_derivatives(x: &Soa8) -> (Soa8, f64) {
    const TWELFTH: f64 = 1.0 / 12.0;
    const ST: [[usize; 6]; 8] = VOLUME_STENCIL;
    let mut p = [[0.0; 8]; 3];
    for c in 0..3 {
        for i in 0..8 {
            p[c][i] = x[c][i] - x[c][0];
        }
    }
    // Lanes of p_a + p_b over the stencils (a, b: stencil positions).
    #[inline(always)]
    fn pair(pc: &Lanes8, a: usize, b: usize) -> Lanes8 {
        let mut o = [0.0; 8];
        for i in 0..8 {
            o[i] = pc[ST[i][a]] + pc[ST[i][b]];
        }
        o
    }
    // sums[c][k]: the six stencil sums (p1 + p2, p0 + p1, p0 + p4, p3 + p4, p2 + p5, p3 + p5)
    // of component c (built without a zeroed scratch array).
    #[inline(always)]
    fn sums(pc: &Lanes8) -> [Lanes8; 6] {
        [
            pair(pc, 1, 2),
            pair(pc, 0, 1),
            pair(pc, 0, 4),
            pair(pc, 3, 4),
            pair(pc, 2, 5),
            pair(pc, 3, 5),
        ]
    }
    let sc = [sums(&p[0]), sums(&p[1]), sums(&p[2])];
    let mut d = [[0.0; 8]; 3];
    for c in 0..3 {
        let (c1, c2) = ((c + 1) % 3, (c + 2) % 3);
        for i in 0..8 {
            // Component c of a × b is a_c1 b_c2 − a_c2 b_c1.
            let (s1, s2) = (&sc[c1], &sc[c2]);
            let a = s1[0][i] * s2[1][i] - s2[0][i] * s1[1][i];
            let b = s1[2][i] * s2[3][i] - s2[2][i] * s1[3][i];
            let e = s1[4][i] * s2[5][i] - s2[4][i] * s1[5][i];
            d[c][i] = (a + b - e) * TWELFTH;
        }
    }
    let mut pd = [0.0; 8];
    for i in 0..8 {
        pd[i] = p[0][i] * d[0][i] + p[1][i] * d[1][i] + p[2][i] * d[2][i];
    }
    (d, sum8(&pd) * (1.0 / 3.0))
}

/// Σ_I a_I ⊗ b_I (row r, column c: Σ_I a_rI b_cI) of two node-lane fields.
#[inline(always)]
pub fn outer_sum(a: &Soa8, b: &Soa8) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            m[r][c] = dot8(&a[r], &b[c]);
        }
    }
    m
}

/// Stiffness hourglass forces (N, lanes, added to `f`) and the stored energy ½ k Σ q² (J):
/// q_αc = Σ_I γ_αI u_cI, f_cI += k q_αc γ_αI (see [`super::hex8::hourglass_force`]).
#[inline(always)]
pub fn hourglass_force(gamma: &[[f64; 8]; 4], u: &Soa8, k: f64, f: &mut Soa8) -> f64 {
    let mut fh = [[0.0; 8]; 3];
    let mut energy = 0.0;
    for g in gamma {
        let q = [dot8(g, &u[0]), dot8(g, &u[1]), dot8(g, &u[2])];
        energy += q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
        for c in 0..3 {
            let kq = k * q[c];
            for i in 0..8 {
                fh[c][i] += kq * g[i];
            }
        }
    }
    for c in 0..3 {
        for i in 0..8 {
            f[c][i] += fh[c][i];
        }
    }
    0.5 * k * energy
}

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
    use super::super::hex8;
    use super::*;

    fn distorted() -> [[f64; 3]; 8] {
        let pert = [
            [0.05, -0.02, 0.03],
            [-0.04, 0.06, -0.01],
            [0.02, 0.03, 0.07],
            [-0.06, -0.01, 0.02],
            [0.03, 0.05, -0.04],
            [-0.02, -0.07, 0.01],
            [0.08, 0.02, -0.03],
            [-0.01, 0.04, 0.05],
        ];
        std::array::from_fn(|i| {
            std::array::from_fn(|k| {
                10.0 + 0.5 * (hex8::HEX8_NATURAL[i][k] + 1.0) * [1.0, 1.3, 0.8][k] + pert[i][k]
            })
        })
    }

    #[test]
    fn lanes_match_scalar_forms() {
        let x = distorted();
        let (d, v) = hex8::volume_derivatives(&x);
        let (ds, vs) = hex_volume_derivatives(&to_soa(&x));
        assert!((v - vs).abs() < 1e-14 * v, "{v} vs {vs}");
        for i in 0..8 {
            for c in 0..3 {
                assert!((d[i][c] - ds[c][i]).abs() < 1e-14, "{i} {c}");
            }
        }
        // Unit cube of side h: ∂V/∂x_I = ξ_I h²/4, V = h³.
        let h = 2e-3;
        let cube: [[f64; 3]; 8] =
            std::array::from_fn(|i| hex8::HEX8_NATURAL[i].map(|c| 0.5 * (c + 1.0) * h));
        let (dc, vc) = hex_volume_derivatives(&to_soa(&cube));
        assert!((vc - h * h * h).abs() < 1e-24);
        for i in 0..8 {
            for c in 0..3 {
                assert!((dc[c][i] - hex8::HEX8_NATURAL[i][c] * h * h / 4.0).abs() < 1e-20);
            }
        }
        // Hourglass forces against the scalar form.
        let b: [[f64; 3]; 8] = std::array::from_fn(|i| d[i].map(|c| c / v));
        let g = hex8::hourglass_vectors(&x, &b);
        let u: [[f64; 3]; 8] = std::array::from_fn(|i| {
            [
                1e-4 * (i as f64 * 0.7).sin(),
                -2e-4 * (i as f64 * 1.3).cos(),
                3e-4 * ((i * i) as f64).sin(),
            ]
        });
        let mut f = [[0.0; 3]; 8];
        let e = hex8::hourglass_force(&g, &u, 2.5e3, &mut f);
        let mut fs = [[0.0; 8]; 3];
        let es = hourglass_force(&g, &to_soa(&u), 2.5e3, &mut fs);
        assert!((e - es).abs() < 1e-14 * e);
        for i in 0..8 {
            for c in 0..3 {
                assert!((f[i][c] - fs[c][i]).abs() < 1e-14 * 2.5e3 * 1e-3);
            }
        }
        // Σ_I u_I ⊗ b_I of a linear field u = A X is A.
        let a = [[0.1, -0.2, 0.05], [0.3, 0.02, -0.1], [0.0, 0.15, -0.07]];
        let ul: [[f64; 3]; 8] = std::array::from_fn(|i| {
            std::array::from_fn(|r| (0..3).map(|c| a[r][c] * x[i][c]).sum())
        });
        let bs: Soa8 = std::array::from_fn(|c| std::array::from_fn(|i| ds[c][i] / vs));
        let m = outer_sum(&to_soa(&ul), &bs);
        for r in 0..3 {
            for c in 0..3 {
                assert!((m[r][c] - a[r][c]).abs() < 1e-12, "{r}{c}: {}", m[r][c]);
            }
        }
        assert_eq!(sum8(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]), 36.0);
        assert_eq!(dot8(&[1.0; 8], &[0.5; 8]), 4.0);
    }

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
