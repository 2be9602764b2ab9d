//! Holzapfel–Gasser–Ogden (HGO) model with two fibre families, Abaqus form, as a membrane
//! (plane stress) for the venous sinus and bridging-vein walls.
//!
//! U = C10 (Ī1 − 3) + (1/D)((J² − 1)/2 − ln J) + k1/(2k2) Σ_{α=1,2} (exp(k2 ⟨Ē_α⟩²) − 1),
//! Ē_α = κ (Ī1 − 3) + (1 − 3κ)(Ī4α − 1), Ī1 = J^(−2/3) tr C, Ī4α = J^(−2/3) a_α·C a_α,
//! with ⟨x⟩ = max(x, 0). The fibres a_α = (cos θ, ±sin θ, 0) lie in the membrane plane at
//! ±θ to the local axis 1. With κ = 0 a fibre family works only in tension (Ī4α > 1);
//! for κ > 0 the Macaulay bracket on Ē_α switches it off continuously (a switch on Ī4α
//! alone would make the energy jump when κ > 0; with the paper's κ = 0.3333 ≈ 1/3 the
//! fibres are almost isotropically dispersed and the fibre term acts through Ī1).
//! Units: C10, k1 in Pa, D in 1/Pa, k2 and κ dimensionless.
//!
//! S = 2 J^(−2/3) [ψ1 (I − I1/3 C⁻¹) + Σ_α ψ4α (a_α⊗a_α − I4α/3 C⁻¹)] + J U_vol'(J) C⁻¹,
//! ψ1 = C10 + κ Σ_α k1 ⟨Ē_α⟩ e^(k2 Ē_α²), ψ4α = (1 − 3κ) k1 ⟨Ē_α⟩ e^(k2 Ē_α²),
//! U_vol'(J) = (J − 1/J)/D. In the membrane, C = diag(C_m, λ3²); λ3 solves S33 = 0 (bracketed
//! Newton on ln λ3 with the analytic derivative, [`HgoMembrane::tau33`]), and the in-plane
//! Cauchy stress is F_m S_m F_mᵀ / J.

use nalgebra::{Matrix2, Matrix3, Vector3};

use super::error::{invalid, positive, MaterialError};
use super::membrane::bracketed_newton;
use super::{plane_stress_modulus, MembraneMaterial, MembraneStress, Moduli};

/// HGO parameters (validated) with the fibre directions.
#[derive(Debug, Clone, PartialEq)]
pub struct HgoMembrane {
    c10: f64,
    k1: f64,
    k2: f64,
    kappa: f64,
    d: f64,
    density: f64,
    fibres: [Vector3<f64>; 2],
}

impl HgoMembrane {
    /// Builds and validates for material `key`: C10 > 0, k1 ≥ 0 (Pa), k2 > 0, 0 ≤ κ ≤ 1/3,
    /// D > 0 (1/Pa), ρ > 0, fibre angle θ (degrees from the local axis 1, finite).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        key: &str,
        c10: f64,
        k1: f64,
        k2: f64,
        kappa: f64,
        d: f64,
        density: f64,
        fibre_angle_deg: f64,
    ) -> Result<Self, MaterialError> {
        positive(key, "c10", c10)?;
        if !(k1.is_finite() && k1 >= 0.0) {
            return Err(invalid(key, "k1", k1, "must be finite and ≥ 0"));
        }
        positive(key, "k2", k2)?;
        if !(0.0..=1.0 / 3.0).contains(&kappa) {
            return Err(invalid(key, "kappa", kappa, "must be in [0, 1/3]"));
        }
        positive(key, "d", d)?;
        positive(key, "density", density)?;
        if !fibre_angle_deg.is_finite() {
            return Err(invalid(
                key,
                "fibre_angle_deg",
                fibre_angle_deg,
                "must be finite",
            ));
        }
        let (s, c) = fibre_angle_deg.to_radians().sin_cos();
        Ok(Self {
            c10,
            k1,
            k2,
            kappa,
            d,
            density,
            fibres: [Vector3::new(c, s, 0.0), Vector3::new(c, -s, 0.0)],
        })
    }

    /// The two reference fibre directions (unit, in the plane 1–2).
    pub fn fibres(&self) -> &[Vector3<f64>; 2] {
        &self.fibres
    }

    /// Ē_α (before the Macaulay bracket) for the right Cauchy–Green tensor `c`.
    pub fn fibre_strain(&self, c: &Matrix3<f64>) -> [f64; 2] {
        let j23 = c.determinant().powf(-1.0 / 3.0);
        let i1b = j23 * c.trace();
        let mut e = [0.0; 2];
        for (ea, a) in e.iter_mut().zip(&self.fibres) {
            let i4b = j23 * a.dot(&(c * a));
            *ea = self.kappa * (i1b - 3.0) + (1.0 - 3.0 * self.kappa) * (i4b - 1.0);
        }
        e
    }

    /// Strain energy U(C) per reference volume (J/m³).
    pub fn energy(&self, c: &Matrix3<f64>) -> f64 {
        let j = c.determinant().sqrt();
        let i1b = j.powf(-2.0 / 3.0) * c.trace();
        let mut u = self.c10 * (i1b - 3.0) + ((j * j - 1.0) / 2.0 - j.ln()) / self.d;
        for e in self.fibre_strain(c) {
            let ep = e.max(0.0);
            u += self.k1 / (2.0 * self.k2) * ((self.k2 * ep * ep).exp() - 1.0);
        }
        u
    }

    /// 2nd Piola–Kirchhoff stress S = 2 ∂U/∂C (Pa) for the 3-D C.
    pub fn pk2(&self, c: &Matrix3<f64>) -> Matrix3<f64> {
        let cinv = c.try_inverse().unwrap_or(Matrix3::repeat(f64::NAN));
        let j = c.determinant().sqrt();
        let j23 = j.powf(-2.0 / 3.0);
        let i1 = c.trace();
        let e = self.fibre_strain(c);
        let mut psi1 = self.c10;
        let mut s = Matrix3::zeros();
        for (ea, a) in e.iter().zip(&self.fibres) {
            let ep = ea.max(0.0);
            let w = self.k1 * ep * (self.k2 * ep * ep).exp();
            psi1 += self.kappa * w;
            let psi4 = (1.0 - 3.0 * self.kappa) * w;
            if psi4 != 0.0 {
                let i4 = a.dot(&(c * a));
                s += 2.0 * j23 * psi4 * (a * a.transpose() - (i4 / 3.0) * cinv);
            }
        }
        s += 2.0 * j23 * psi1 * (Matrix3::identity() - (i1 / 3.0) * cinv);
        s += (j * j - 1.0) / self.d * cinv;
        s
    }

    /// Normal Kirchhoff stress τ33 = λ3² S33 (Pa) of the membrane state C = diag(C_m, λ3²)
    /// and its derivative with respect to x = ln λ3, for J_m = det F_m, tr C_m and the
    /// in-plane fibre invariants I4α = a_α·C_m a_α:
    /// τ33 = 2[ψ1 (λ̄3² − Ī1/3) − Σ_α ψ4α Ī4α/3] + (J² − 1)/D, λ̄3² = J^(−2/3) λ3².
    pub fn tau33(&self, x: f64, jm: f64, tr_m: f64, i4: &[f64; 2]) -> (f64, f64) {
        let l3sq = (2.0 * x).exp();
        let j = jm * x.exp();
        let j23 = j.powf(-2.0 / 3.0);
        let a = j23 * l3sq;
        let i1b = j23 * (tr_m + l3sq);
        let di1b = -2.0 / 3.0 * i1b + 2.0 * a;
        let (mut psi1, mut dpsi1) = (self.c10, 0.0);
        let mut fib = 0.0;
        let mut dfib = 0.0;
        let m = 1.0 - 3.0 * self.kappa;
        for &i4a in i4 {
            let i4b = j23 * i4a;
            let di4b = -2.0 / 3.0 * i4b;
            let e = self.kappa * (i1b - 3.0) + m * (i4b - 1.0);
            if e > 0.0 {
                let ex = (self.k2 * e * e).exp();
                let w = self.k1 * e * ex;
                let dw =
                    self.k1 * ex * (1.0 + 2.0 * self.k2 * e * e) * (self.kappa * di1b + m * di4b);
                psi1 += self.kappa * w;
                dpsi1 += self.kappa * dw;
                fib += m * w * i4b;
                dfib += m * (dw * i4b + w * di4b);
            }
        }
        let t = 2.0 * (psi1 * (a - i1b / 3.0) - fib / 3.0) + (j * j - 1.0) / self.d;
        let dt = 2.0 * (dpsi1 * (a - i1b / 3.0) + psi1 * (4.0 / 3.0 * a - di1b / 3.0) - dfib / 3.0)
            + 2.0 * j * j / self.d;
        (t, dt)
    }

    /// Initial moduli: G = 2 C10, K = 2/D (the fibres carry no stress at rest).
    pub fn initial_moduli(&self) -> Moduli {
        Moduli {
            bulk: 2.0 / self.d,
            shear: 2.0 * self.c10,
        }
    }
}

/// C = diag(C_m, λ3²) as a 3×3 matrix.
fn block(cm: &Matrix2<f64>, l3: f64) -> Matrix3<f64> {
    Matrix3::new(
        cm[(0, 0)],
        cm[(0, 1)],
        0.0,
        cm[(1, 0)],
        cm[(1, 1)],
        0.0,
        0.0,
        0.0,
        l3 * l3,
    )
}

impl MembraneMaterial for HgoMembrane {
    fn membrane_stress(&self, f: &Matrix2<f64>) -> Result<MembraneStress, MaterialError> {
        let jm = f.determinant();
        if jm.is_nan() || jm <= 0.0 {
            return Err(MaterialError::NoConvergence {
                what: "HGO membrane: in-plane deformation is degenerate or inverted".into(),
                iterations: 0,
                residual: jm,
            });
        }
        let cm = f.transpose() * f;
        let i4: [f64; 2] = [
            self.fibres[0]
                .fixed_rows::<2>(0)
                .dot(&(cm * self.fibres[0].fixed_rows::<2>(0))),
            self.fibres[1]
                .fixed_rows::<2>(0)
                .dot(&(cm * self.fibres[1].fixed_rows::<2>(0))),
        ];
        let tr_m = cm.trace();
        let x = bracketed_newton(
            "HGO membrane thickness stretch",
            -jm.ln(),
            1e-13 * self.c10,
            |x| self.tau33(x, jm, tr_m, &i4),
        )?;
        let l3 = x.exp();
        let s = self.pk2(&block(&cm, l3));
        let sm = s.fixed_view::<2, 2>(0, 0).into_owned();
        let j = jm * l3;
        Ok(MembraneStress {
            stress: f * sm * f.transpose() / j,
            thickness_stretch: l3,
        })
    }
    fn density(&self) -> f64 {
        self.density
    }
    /// Plane-stress modulus of the isotropic matrix plus the fibres' initial tension-side
    /// stiffness 2·4 k1 (1 − 3κ)² along the fibres (an upper bound for the time step).
    fn plane_stress_modulus(&self) -> f64 {
        plane_stress_modulus(self.initial_moduli())
            + 8.0 * self.k1 * (1.0 - 3.0 * self.kappa).powi(2)
    }
}
