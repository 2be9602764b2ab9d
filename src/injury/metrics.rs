//! Per-element injury metrics from the solver's state: pressure, von Mises stress, maximum
//! principal strain and maximum principal strain rate.
//!
//! **Stress measures** (σ the Cauchy stress, Pa, [`Sym6`] order `[xx, yy, zz, yz, xz, xy]`):
//! pressure p = −tr σ / 3 (Pa, positive in compression), von Mises stress
//! σ_vM = sqrt(3/2 s:s) with s = σ − (tr σ/3) I, i.e.
//! sqrt(½[(σxx − σyy)² + (σyy − σzz)² + (σzz − σxx)²] + 3(σyz² + σxz² + σxy²)) (Pa).
//!
//! **Deformation gradient.** As in the solver (total Lagrangian): F = I + Σ_I u_I ⊗ B0_I,
//! u_I the nodal displacements (m) and B0_I = (1/V0) ∂V/∂X_I (1/m) the reference gradients
//! of the element: for the hex8 the Flanagan–Belytschko mean (uniform-strain) gradient, so F
//! is the volume average of the trilinear field's gradient (exact for affine motions); for
//! the tet4 the exact constant gradient ([`reference_gradients_hex8`],
//! [`reference_gradients_tet4`]).
//!
//! **Maximum principal strain (MPS)**, dimensionless. Default [`StrainMeasure::GreenLagrange`]:
//! the largest eigenvalue of E = (FᵀF − I)/2 = (λ_max² − 1)/2, λ_max the largest principal
//! stretch. Option [`StrainMeasure::Logarithmic`]: ln λ_max = ½ ln(largest eigenvalue of
//! FᵀF). Both vanish for any rigid rotation; at small strain both equal the engineering
//! strain (a 5 % stretch gives 0.05125 Green–Lagrange and 0.04879 logarithmic).
//!
//! **Maximum principal strain rate** (1/s): the largest eigenvalue of the rate of
//! deformation D = sym(L), L = Ḟ F⁻¹ the spatial velocity gradient, Ḟ = Σ_I v_I ⊗ B0_I from
//! the nodal velocities v_I (m/s). D is the rate of the logarithmic strain in principal
//! axes that do not rotate (for F = diag(λ, 1, 1): D_max = λ̇/λ = d ln λ/dt), and it is zero
//! for a rigid spin.
//!
//! Eigenvalues of symmetric 3×3 tensors are the closed-form trigonometric solution of the
//! characteristic cubic ([`max_eigenvalue`]; no eigenvectors are formed).

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::material::tensor::{right_cauchy_green, to_sym6, Sym6};
use crate::solver::{hex8, tet4};

/// Which strain tensor the maximum principal strain is taken of (module doc).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrainMeasure {
    /// Green–Lagrange E = (FᵀF − I)/2: MPS = (λ_max² − 1)/2 (the default).
    #[default]
    GreenLagrange,
    /// Logarithmic (Hencky) strain: MPS = ln λ_max.
    Logarithmic,
}

/// The metrics of one element at one instant (module doc for the definitions).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ElementMetrics {
    /// Pressure p = −tr σ / 3 (Pa).
    pub pressure: f64,
    /// Von Mises stress (Pa).
    pub von_mises: f64,
    /// Maximum principal strain (dimensionless, of the chosen [`StrainMeasure`]).
    pub strain: f64,
    /// Maximum principal strain rate, largest eigenvalue of sym(Ḟ F⁻¹) (1/s).
    pub strain_rate: f64,
    /// det F (dimensionless); ≤ 0 for an inverted element (the strain rate is then NaN).
    pub jacobian: f64,
}

/// Pressure p = −(σxx + σyy + σzz)/3 (Pa) of the Cauchy stress `sigma` (Pa).
#[inline]
pub fn pressure(sigma: &Sym6) -> f64 {
    -(sigma[0] + sigma[1] + sigma[2]) / 3.0
}

/// Von Mises stress sqrt(3/2 s:s) (Pa) of the Cauchy stress `sigma` (Pa), s its deviator.
#[inline]
pub fn von_mises(sigma: &Sym6) -> f64 {
    let (a, b, c) = (
        sigma[0] - sigma[1],
        sigma[1] - sigma[2],
        sigma[2] - sigma[0],
    );
    let shear = sigma[3] * sigma[3] + sigma[4] * sigma[4] + sigma[5] * sigma[5];
    (0.5 * (a * a + b * b + c * c) + 3.0 * shear).sqrt()
}

/// Largest eigenvalue of the symmetric tensor `a` ([`Sym6`] order), closed form: with
/// q = tr a / 3, B = (a − q I)/p, p = sqrt(tr((a − qI)²)/6), the eigenvalues are
/// q + 2p cos(φ + 2πk/3), cos 3φ = det B / 2; the largest is k = 0. NaN if `a` has a NaN.
#[inline]
pub fn max_eigenvalue(a: &Sym6) -> f64 {
    let q = (a[0] + a[1] + a[2]) / 3.0;
    let (b0, b1, b2) = (a[0] - q, a[1] - q, a[2] - q);
    let off = a[3] * a[3] + a[4] * a[4] + a[5] * a[5];
    let p2 = (b0 * b0 + b1 * b1 + b2 * b2 + 2.0 * off) / 6.0;
    let scale = q.abs().max(p2.sqrt());
    if p2.is_nan() {
        return f64::NAN;
    }
    if p2 <= 1e-30 * scale * scale {
        // A multiple of the identity.
        return q;
    }
    let p = p2.sqrt();
    // det(a − qI) with a = [[b0, a5, a4], [a5, b1, a3], [a4, a3, b2]].
    let det = b0 * (b1 * b2 - a[3] * a[3]) - a[5] * (a[5] * b2 - a[3] * a[4])
        + a[4] * (a[5] * a[3] - b1 * a[4]);
    let r = (0.5 * det / (p * p2)).clamp(-1.0, 1.0);
    q + 2.0 * p * (r.acos() / 3.0).cos()
}

/// Maximum principal strain of the deformation gradient `f` in the measure `measure`
/// (dimensionless; module doc).
#[inline]
pub fn max_principal_strain(f: &Matrix3<f64>, measure: StrainMeasure) -> f64 {
    let c = right_cauchy_green(f);
    let c_max = max_eigenvalue(&c);
    match measure {
        StrainMeasure::GreenLagrange => 0.5 * (c_max - 1.0),
        StrainMeasure::Logarithmic => 0.5 * c_max.ln(),
    }
}

/// Maximum principal strain rate (1/s): the largest eigenvalue of D = sym(Ḟ F⁻¹), for the
/// deformation gradient `f` and its rate `f_dot` (1/s). `None` if F is singular or not
/// finite.
#[inline]
pub fn max_principal_strain_rate(f: &Matrix3<f64>, f_dot: &Matrix3<f64>) -> Option<f64> {
    let inv = f.try_inverse()?;
    let l = f_dot * inv;
    let r = max_eigenvalue(&to_sym6(&l));
    r.is_finite().then_some(r)
}

/// F = I + Σ_I u_I ⊗ B0_I (dimensionless) for nodal displacements `u` (m) and reference
/// gradients `b0` (1/m).
#[inline]
pub fn deformation_gradient<const N: usize>(u: &[[f64; 3]; N], b0: &[[f64; 3]; N]) -> Matrix3<f64> {
    let mut m = Matrix3::identity();
    for i in 0..N {
        for r in 0..3 {
            for c in 0..3 {
                m[(r, c)] += u[i][r] * b0[i][c];
            }
        }
    }
    m
}

/// Ḟ = Σ_I v_I ⊗ B0_I (1/s) for nodal velocities `v` (m/s) and reference gradients `b0`.
#[inline]
pub fn deformation_rate<const N: usize>(v: &[[f64; 3]; N], b0: &[[f64; 3]; N]) -> Matrix3<f64> {
    let mut m = Matrix3::zeros();
    for i in 0..N {
        for r in 0..3 {
            for c in 0..3 {
                m[(r, c)] += v[i][r] * b0[i][c];
            }
        }
    }
    m
}

/// Reference mean gradients B0_I = (1/V0) ∂V/∂X_I (1/m) and the volume V0 (m³) of a hex8
/// with reference corners `x0` (m, VTK order), as the solver computes them; `None` if V0 ≤ 0.
pub fn reference_gradients_hex8(x0: &[[f64; 3]; 8]) -> Option<([[f64; 3]; 8], f64)> {
    let (d, v) = hex8::volume_derivatives(x0);
    (v > 0.0).then(|| (d.map(|di| di.map(|c| c / v)), v))
}

/// Exact gradients B0_I (1/m) and the volume V0 (m³) of a tet4 with reference corners `x0`
/// (m); `None` if V0 ≤ 0.
pub fn reference_gradients_tet4(x0: &[[f64; 3]; 4]) -> Option<([[f64; 3]; 4], f64)> {
    let (d, v) = tet4::volume_derivatives(x0);
    (v > 0.0).then(|| (d.map(|di| di.map(|c| c / v)), v))
}

/// All metrics of one element from its Cauchy stress `sigma` (Pa), nodal displacements `u`
/// (m), nodal velocities `v` (m/s) and reference gradients `b0` (1/m). An inverted element
/// (det F ≤ 0) gets a NaN strain rate.
#[inline]
pub fn element_metrics<const N: usize>(
    sigma: &Sym6,
    u: &[[f64; 3]; N],
    v: &[[f64; 3]; N],
    b0: &[[f64; 3]; N],
    measure: StrainMeasure,
) -> ElementMetrics {
    // F and Ḟ in one pass on plain arrays (the same sums as [`deformation_gradient`] and
    // [`deformation_rate`]).
    let mut f = [[0.0; 3]; 3];
    let mut fd = [[0.0; 3]; 3];
    for i in 0..N {
        let (ui, vi, bi) = (u[i], v[i], b0[i]);
        for r in 0..3 {
            for c in 0..3 {
                f[r][c] += ui[r] * bi[c];
                fd[r][c] += vi[r] * bi[c];
            }
        }
    }
    for (k, row) in f.iter_mut().enumerate() {
        row[k] += 1.0;
    }
    // Cofactors: F⁻¹ = adj(F)/det F, adj(F)_{ij} = cof(F)_{ji}.
    let cof =
        |r0: usize, r1: usize, c0: usize, c1: usize| f[r0][c0] * f[r1][c1] - f[r0][c1] * f[r1][c0];
    let adj = [
        [cof(1, 2, 1, 2), -cof(0, 2, 1, 2), cof(0, 1, 1, 2)],
        [-cof(1, 2, 0, 2), cof(0, 2, 0, 2), -cof(0, 1, 0, 2)],
        [cof(1, 2, 0, 1), -cof(0, 2, 0, 1), cof(0, 1, 0, 1)],
    ];
    let jacobian = f[0][0] * adj[0][0] + f[0][1] * adj[1][0] + f[0][2] * adj[2][0];
    let strain_rate = if jacobian > 0.0 {
        // L = Ḟ F⁻¹, D = sym L.
        let inv_j = 1.0 / jacobian;
        let l = |r: usize, c: usize| {
            (fd[r][0] * adj[0][c] + fd[r][1] * adj[1][c] + fd[r][2] * adj[2][c]) * inv_j
        };
        let d = [
            l(0, 0),
            l(1, 1),
            l(2, 2),
            0.5 * (l(1, 2) + l(2, 1)),
            0.5 * (l(0, 2) + l(2, 0)),
            0.5 * (l(0, 1) + l(1, 0)),
        ];
        max_eigenvalue(&d)
    } else {
        f64::NAN
    };
    // C = FᵀF: C_ab = Σ_k F_ka F_kb.
    let c = |a: usize, b: usize| f[0][a] * f[0][b] + f[1][a] * f[1][b] + f[2][a] * f[2][b];
    let c_max = max_eigenvalue(&[c(0, 0), c(1, 1), c(2, 2), c(1, 2), c(0, 2), c(0, 1)]);
    let strain = match measure {
        StrainMeasure::GreenLagrange => 0.5 * (c_max - 1.0),
        StrainMeasure::Logarithmic => 0.5 * c_max.ln(),
    };
    ElementMetrics {
        pressure: pressure(sigma),
        von_mises: von_mises(sigma),
        strain,
        strain_rate,
        jacobian,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::tensor::sym_eigen3;
    use crate::solver::block;

    fn close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() <= tol * (1.0 + b.abs()), "{a} vs {b}");
    }

    fn rotation(axis: [f64; 3], angle: f64) -> Matrix3<f64> {
        let a = nalgebra::Unit::new_normalize(nalgebra::Vector3::from(axis));
        *nalgebra::Rotation3::from_axis_angle(&a, angle).matrix()
    }

    #[test]
    fn pressure_and_von_mises_hand_cases() {
        // Hydrostatic compression of 100 kPa: p = 100 kPa, no deviator.
        let s = [-1e5, -1e5, -1e5, 0.0, 0.0, 0.0];
        close(pressure(&s), 1e5, 1e-15);
        assert_eq!(von_mises(&s), 0.0);
        // Uniaxial tension 30 kPa: p = −10 kPa, σ_vM = 30 kPa.
        let s = [3e4, 0.0, 0.0, 0.0, 0.0, 0.0];
        close(pressure(&s), -1e4, 1e-15);
        close(von_mises(&s), 3e4, 1e-15);
        // Pure shear τ = 5 kPa in any plane: σ_vM = √3 τ, p = 0.
        for k in 3..6 {
            let mut s = [0.0; 6];
            s[k] = 5e3;
            assert_eq!(pressure(&s), 0.0);
            close(von_mises(&s), 3f64.sqrt() * 5e3, 1e-15);
        }
    }

    #[test]
    fn max_eigenvalue_matches_the_full_solver() {
        let cases: [Sym6; 6] = [
            [1.0, 2.0, 3.0, 0.0, 0.0, 0.0],
            [3.0, 2.0, 1.0, 0.0, 0.0, 0.0],
            [2.0, 2.0, 2.0, 0.0, 0.0, 0.0],
            [1.0, 1.0, 5.0, 0.3, -0.2, 0.7],
            [-4.0, 0.5, 0.1, 1e-3, 2.0, -1.5],
            [1e-9, 2e-9, 1e-9, 1e-10, 0.0, 3e-10],
        ];
        for a in cases {
            let (w, _) = sym_eigen3(&crate::material::tensor::from_sym6(&a));
            close(max_eigenvalue(&a), w[2], 1e-12);
        }
        assert!(max_eigenvalue(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]).is_nan());
    }

    #[test]
    fn uniaxial_stretch() {
        let f = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.1, 1.0, 1.0));
        close(
            max_principal_strain(&f, StrainMeasure::GreenLagrange),
            0.105,
            1e-14,
        );
        close(
            max_principal_strain(&f, StrainMeasure::Logarithmic),
            1.1f64.ln(),
            1e-14,
        );
        // Compression only: the largest principal strain is that of the unstretched axes, 0.
        let f = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.9, 1.0, 1.0));
        close(
            max_principal_strain(&f, StrainMeasure::GreenLagrange),
            0.0,
            1e-14,
        );
        // Rate: λ = 1.1, λ̇ = 22 /s → D_max = λ̇/λ = 20 /s.
        let f = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.1, 1.0, 1.0));
        let fd = Matrix3::from_diagonal(&nalgebra::Vector3::new(22.0, 0.0, 0.0));
        close(max_principal_strain_rate(&f, &fd).unwrap(), 20.0, 1e-13);
    }

    #[test]
    fn simple_shear() {
        // F = I + γ e1⊗e2: C eigenvalues 1 + γ²/2 ± γ sqrt(1 + γ²/4), and 1.
        let g: f64 = 0.3;
        let mut f = Matrix3::identity();
        f[(0, 1)] = g;
        let c_max = 1.0 + 0.5 * g * g + g * (1.0 + 0.25 * g * g).sqrt();
        close(
            max_principal_strain(&f, StrainMeasure::GreenLagrange),
            0.5 * (c_max - 1.0),
            1e-14,
        );
        close(
            max_principal_strain(&f, StrainMeasure::Logarithmic),
            0.5 * c_max.ln(),
            1e-14,
        );
        // Shear rate γ̇ at γ = 0: D = γ̇/2 (e1⊗e2 + e2⊗e1), largest eigenvalue γ̇/2.
        let mut fd = Matrix3::zeros();
        fd[(0, 1)] = 40.0;
        close(
            max_principal_strain_rate(&Matrix3::identity(), &fd).unwrap(),
            20.0,
            1e-14,
        );
    }

    #[test]
    fn rotation_gives_zero_strain_and_spin_zero_rate() {
        for (axis, angle) in [([0.0, 0.0, 1.0], 0.7), ([1.0, 2.0, -0.5], 2.5)] {
            let r = rotation(axis, angle);
            for m in [StrainMeasure::GreenLagrange, StrainMeasure::Logarithmic] {
                assert!(max_principal_strain(&r, m).abs() < 1e-14);
            }
            // A rigid spin ω about the axis: Ḟ = Ṙ = ω [n]× R, L = ω [n]× skew → D = 0.
            let n = nalgebra::Vector3::from(axis).normalize();
            let rdot = 30.0 * n.cross_matrix() * r;
            assert!(max_principal_strain_rate(&r, &rdot).unwrap().abs() < 1e-12);
            // A stretch followed by a rotation has the stretch's strain.
            let u = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.08, 0.97));
            close(
                max_principal_strain(&(r * u), StrainMeasure::GreenLagrange),
                0.5 * (1.08f64 * 1.08 - 1.0),
                1e-13,
            );
        }
        let singular = Matrix3::zeros();
        assert!(max_principal_strain_rate(&singular, &Matrix3::identity()).is_none());
    }

    #[test]
    fn element_gradients_reproduce_affine_motion() {
        // Hex8 and its six Kuhn tets from a unit-ish cell, moved by x = A X + c with a
        // velocity field v = W X: F = A, Ḟ = W exactly (patch property).
        let n = [1, 1, 1];
        let x0 = block::nodes(n, [0.002, 0.003, 0.0025]);
        let a = Matrix3::new(1.05, 0.02, 0.0, -0.01, 0.98, 0.03, 0.0, 0.01, 1.01);
        let w = Matrix3::new(10.0, 0.0, 5.0, 0.0, -3.0, 0.0, 2.0, 0.0, 1.0);
        let disp = |x: [f64; 3]| {
            let xv = nalgebra::Vector3::from(x);
            let y = a * xv - xv + nalgebra::Vector3::new(1e-3, -2e-3, 5e-4);
            [y[0], y[1], y[2]]
        };
        let vel = |x: [f64; 3]| {
            let y = w * nalgebra::Vector3::from(x);
            [y[0], y[1], y[2]]
        };
        let h = block::hexahedra(n)[0];
        let xh = h.map(|i| x0[i as usize]);
        let (b0, v0) = reference_gradients_hex8(&xh).unwrap();
        close(v0, 0.002 * 0.003 * 0.0025, 1e-12);
        let u = xh.map(disp);
        let v = xh.map(vel);
        let f = deformation_gradient(&u, &b0);
        let fd = deformation_rate(&v, &b0);
        assert!((f - a).norm() < 1e-12 && (fd - w).norm() < 1e-9);
        let sigma = [1.0, 2.0, 3.0, 0.0, 0.0, 0.0];
        let m = element_metrics(&sigma, &u, &v, &b0, StrainMeasure::GreenLagrange);
        close(m.pressure, -2.0, 1e-15);
        close(m.jacobian, a.determinant(), 1e-12);
        let want_rate = max_eigenvalue(&to_sym6(&(w * a.try_inverse().unwrap())));
        close(m.strain_rate, want_rate, 1e-10);
        close(
            m.strain,
            0.5 * (max_eigenvalue(&right_cauchy_green(&a)) - 1.0),
            1e-12,
        );
        for t in block::tetrahedra(n) {
            let xt = t.map(|i| x0[i as usize]);
            let (b0, _) = reference_gradients_tet4(&xt).unwrap();
            let f = deformation_gradient(&xt.map(disp), &b0);
            let fd = deformation_rate(&xt.map(vel), &b0);
            assert!((f - a).norm() < 1e-12 && (fd - w).norm() < 1e-9);
        }
        // The fused kernel equals the separate matrix functions on a general state.
        let ug: [[f64; 3]; 8] = std::array::from_fn(|i| {
            [
                1e-4 * (i as f64).sin(),
                2e-4 * (i as f64 * 1.7).cos(),
                1e-4 * i as f64,
            ]
        });
        let vg: [[f64; 3]; 8] = std::array::from_fn(|i| {
            [
                (i as f64 * 0.3).cos(),
                0.5 * (i as f64).sin(),
                -0.2 * i as f64,
            ]
        });
        for measure in [StrainMeasure::GreenLagrange, StrainMeasure::Logarithmic] {
            let m = element_metrics(&sigma, &ug, &vg, &b0, measure);
            let f = deformation_gradient(&ug, &b0);
            let fd = deformation_rate(&vg, &b0);
            close(m.jacobian, f.determinant(), 1e-13);
            close(m.strain, max_principal_strain(&f, measure), 1e-10);
            close(
                m.strain_rate,
                max_principal_strain_rate(&f, &fd).unwrap(),
                1e-10,
            );
        }
        // Inverted (reflected) reference geometry is refused.
        let mut bad = xh;
        bad.swap(0, 1);
        bad.swap(2, 3);
        bad.swap(4, 5);
        bad.swap(6, 7);
        assert!(reference_gradients_hex8(&bad).is_none());
    }
}
