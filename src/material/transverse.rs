//! Transversely isotropic linear elasticity in a local frame, applied in the reference
//! configuration (St Venant–Kirchhoff form), so finite rotations are exact.
//!
//! Plane 1–2 is the plane of isotropy, axis 3 the symmetry axis (unit vector **a** per point,
//! [`super::PointState::axis`]). With the local frame Q = [e1 e2 a] (e1, e2 any orthonormal
//! completion, immaterial by the isotropy of plane 1–2):
//! E = (FᵀF − I)/2, E_loc = Qᵀ E Q, S_loc = C : E_loc (Voigt), S = Q S_loc Qᵀ, σ = F S Fᵀ/J,
//! U = ½ E:C:E (J/m³). C = 𝕊⁻¹ with the compliance (Voigt order 11, 22, 33, 23, 13, 12,
//! engineering shear strains)
//!
//! ```text
//!  1/E1     −ν12/E1  −ν13/E1   0      0      0
//! −ν12/E1    1/E1    −ν13/E1   0      0      0
//! −ν13/E1  −ν13/E1    1/E3     0      0      0
//!    0        0        0     1/G13    0      0
//!    0        0        0       0    1/G13    0
//!    0        0        0       0      0    1/G12
//! ```
//!
//! (ν13 = ν23: strain −ν13 σ1/E1 in direction 3 under stress σ1; G23 = G13.)
//!
//! With a Prony series the stress splits into a part that stays elastic and one that relaxes,
//! S_loc = C_v ε + C_d ε with C_v = c cᵀ / (1ᵀ C 1), c = C 1, 1 = (1, 1, 1, 0, 0, 0), and
//! C_d = C − C_v. C_v is the stiffness of the "volumetric" response (for an isotropic C,
//! c = 3K 1 and C_v ε = K tr ε I), C_d annihilates uniform dilatation and is positive
//! semi-definite (a Schur complement of the positive definite C), and tr(C_d ε) = 1ᵀ C_d ε = 0:
//! the relaxing stress is deviatoric and the mean stress stays elastic. Both parts are
//! symmetric, so the relaxed stiffness C_v + g∞ C_d and every Maxwell branch derive from
//! energies, and the element tangent stays symmetric at all times. (Splitting instead into
//! tr(S)/3 I and dev(S) gives the relaxed stiffness P_vol C + g∞ P_dev C, which is not
//! symmetric when C : I is not isotropic: 2.8 % of the diagonal for the skull tables,
//! tests/solver_symmetry.rs.)

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use super::error::{invalid, positive, MaterialError};
use super::linear::green_lagrange;
use super::tensor::{from_sym6, orthogonal_complement, sym_eigen3};
use super::viscoelastic::{ElasticBase, Pk2Split};
use super::Moduli;

/// Transversely isotropic elastic parameters and their stiffness (validated).
#[derive(Debug, Clone, PartialEq)]
pub struct TransverselyIsotropic {
    compliance: Matrix6<f64>,
    stiffness: Matrix6<f64>,
    /// c = C 1 (Pa, the stress of a unit dilatation, local Voigt).
    dilatation_stress: Vector6<f64>,
    /// 1 / (1ᵀ C 1) (1/Pa).
    inv_dilatation_modulus: f64,
    density: f64,
    wave_speed: f64,
}

/// Voigt index of the symmetric pair (i, j): 11→0, 22→1, 33→2, 23→3, 13→4, 12→5.
#[inline]
pub fn voigt(i: usize, j: usize) -> usize {
    match (i.min(j), i.max(j)) {
        (0, 0) => 0,
        (1, 1) => 1,
        (2, 2) => 2,
        (1, 2) => 3,
        (0, 2) => 4,
        _ => 5,
    }
}

/// The local frame Q = [e1 e2 a] (columns) for the unit symmetry axis `a`.
#[inline]
pub fn local_frame(axis: &[f64; 3]) -> Matrix3<f64> {
    let a = Vector3::new(axis[0], axis[1], axis[2]);
    let (u, v) = orthogonal_complement(&a);
    Matrix3::from_columns(&[u, v, a])
}

impl TransverselyIsotropic {
    /// Builds and validates for material `key`: E1 = E2, E3, G12, G13 = G23 > 0 (Pa), ν12,
    /// ν13 = ν23, ρ > 0; the compliance must be positive definite.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        key: &str,
        e1: f64,
        e3: f64,
        nu12: f64,
        nu13: f64,
        g12: f64,
        g13: f64,
        density: f64,
    ) -> Result<Self, MaterialError> {
        positive(key, "e1", e1)?;
        positive(key, "e3", e3)?;
        positive(key, "g12", g12)?;
        positive(key, "g13", g13)?;
        positive(key, "density", density)?;
        if !nu12.is_finite() || nu12.abs() >= 1.0 {
            return Err(invalid(key, "nu12", nu12, "must be finite with |nu12| < 1"));
        }
        if !nu13.is_finite() {
            return Err(invalid(key, "nu13", nu13, "must be finite"));
        }
        let mut s = Matrix6::zeros();
        s[(0, 0)] = 1.0 / e1;
        s[(1, 1)] = 1.0 / e1;
        s[(2, 2)] = 1.0 / e3;
        s[(0, 1)] = -nu12 / e1;
        s[(1, 0)] = -nu12 / e1;
        for k in 0..2 {
            s[(k, 2)] = -nu13 / e1;
            s[(2, k)] = -nu13 / e1;
        }
        s[(3, 3)] = 1.0 / g13;
        s[(4, 4)] = 1.0 / g13;
        s[(5, 5)] = 1.0 / g12;
        // Positive definiteness of the normal block (the shear block is diagonal, > 0).
        // Leading minors: 1/E1 > 0, (1 − ν12²)/E1² > 0, det > 0.
        let det = s.fixed_view::<3, 3>(0, 0).determinant();
        if det.is_nan() || det <= 0.0 || nalgebra::Cholesky::new(s).is_none() {
            return Err(invalid(
                key,
                "nu13",
                nu13,
                &format!(
                    "compliance not positive definite (needs 1 − ν12 − 2ν13² E3/E1 > 0; \
                     here {:.4})",
                    1.0 - nu12 - 2.0 * nu13 * nu13 * e3 / e1
                ),
            ));
        }
        let stiffness = s
            .try_inverse()
            .ok_or_else(|| invalid(key, "nu13", nu13, "compliance is singular"))?;
        let c = stiffness * Vector6::new(1.0, 1.0, 1.0, 0.0, 0.0, 0.0);
        let mut m = Self {
            compliance: s,
            stiffness,
            dilatation_stress: c,
            inv_dilatation_modulus: 1.0 / (c[0] + c[1] + c[2]),
            density,
            wave_speed: 0.0,
        };
        m.wave_speed = m.max_quasi_p_speed();
        Ok(m)
    }

    /// Compliance matrix 𝕊 (1/Pa, Voigt, engineering shear).
    pub fn compliance(&self) -> &Matrix6<f64> {
        &self.compliance
    }
    /// Stiffness matrix C = 𝕊⁻¹ (Pa).
    pub fn stiffness(&self) -> &Matrix6<f64> {
        &self.stiffness
    }

    /// C_ijkl in the local frame (Pa).
    pub fn c4(&self, i: usize, j: usize, k: usize, l: usize) -> f64 {
        self.stiffness[(voigt(i, j), voigt(k, l))]
    }

    /// Fastest quasi-longitudinal phase velocity over all propagation directions n (m/s):
    /// max over n of sqrt(λ_max(Γ(n))/ρ), Γ_ik = C_ijkl n_j n_l, sampled every 0.5° from the
    /// axis to the plane of isotropy (the other angle is immaterial by symmetry).
    fn max_quasi_p_speed(&self) -> f64 {
        let mut best: f64 = 0.0;
        for s in 0..=180 {
            let th = (s as f64) * std::f64::consts::FRAC_PI_2 / 180.0;
            let n = [th.sin(), 0.0, th.cos()];
            let mut g = Matrix3::zeros();
            for i in 0..3 {
                for k in 0..3 {
                    let mut acc = 0.0;
                    for j in 0..3 {
                        for l in 0..3 {
                            acc += self.c4(i, j, k, l) * n[j] * n[l];
                        }
                    }
                    g[(i, k)] = acc;
                }
            }
            let (w, _) = sym_eigen3(&g);
            best = best.max(w[2]);
        }
        (best / self.density).sqrt()
    }

    /// Local PK2 stress and the local strain vector for F and the axis.
    #[inline]
    fn local_response(
        &self,
        f: &Matrix3<f64>,
        axis: &[f64; 3],
    ) -> (Matrix3<f64>, Vector6<f64>, Vector6<f64>) {
        let q = local_frame(axis);
        let el = q.transpose() * green_lagrange(f) * q;
        let eps = Vector6::new(
            el[(0, 0)],
            el[(1, 1)],
            el[(2, 2)],
            2.0 * el[(1, 2)],
            2.0 * el[(0, 2)],
            2.0 * el[(0, 1)],
        );
        let s = self.stiffness * eps;
        let s_loc = from_sym6(&[s[0], s[1], s[2], s[3], s[4], s[5]]);
        (q * s_loc * q.transpose(), eps, s)
    }
}

impl ElasticBase for TransverselyIsotropic {
    #[inline]
    fn pk2_split(&self, f: &Matrix3<f64>, axis: &[f64; 3]) -> Pk2Split {
        let q = local_frame(axis);
        let (s, _, sv) = self.local_response(f, axis);
        // Elastic part C_v ε = c (1ᵀ C ε) / (1ᵀ C 1) (module doc), rotated like S.
        let c = self.dilatation_stress * ((sv[0] + sv[1] + sv[2]) * self.inv_dilatation_modulus);
        let se = q * from_sym6(&[c[0], c[1], c[2], c[3], c[4], c[5]]) * q.transpose();
        Pk2Split {
            relaxed: s - se,
            elastic: se,
            pressure: 0.0,
        }
    }
    fn energy(&self, f: &Matrix3<f64>, axis: &[f64; 3]) -> f64 {
        let (_, eps, s) = self.local_response(f, axis);
        0.5 * eps.dot(&s)
    }
    fn density(&self) -> f64 {
        self.density
    }
    /// Voigt averages: K = (1/9) Σ_{i,j≤3} C_ij, G = (C11 + C22 + C33 − C12 − C13 − C23
    /// + 3(C44 + C55 + C66))/15.
    fn initial_moduli(&self) -> Moduli {
        let c = &self.stiffness;
        let mut k = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                k += c[(i, j)];
            }
        }
        let g = (c[(0, 0)] + c[(1, 1)] + c[(2, 2)] - c[(0, 1)] - c[(0, 2)] - c[(1, 2)]
            + 3.0 * (c[(3, 3)] + c[(4, 4)] + c[(5, 5)]))
            / 15.0;
        Moduli {
            bulk: k / 9.0,
            shear: g,
        }
    }
    fn wave_speed(&self) -> f64 {
        self.wave_speed
    }
}
