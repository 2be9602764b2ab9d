//! Compressible Ogden-N hyperelasticity, Abaqus form.
//!
//! U = Σ_i 2μ_i/α_i² (λ̄1^α_i + λ̄2^α_i + λ̄3^α_i − 3) + (1/D1)(J − 1)²,
//! λ̄_a = J^(−1/3) λ_a, λ_a² the eigenvalues of C = FᵀF, J = det F (energy in J/m³).
//! Initial shear modulus μ0 = Σ μ_i, bulk modulus K0 = 2/D1.
//!
//! Stress: principal isochoric Kirchhoff stresses
//! τ̄_a = Σ_i (2μ_i/α_i) (λ̄_a^α_i − ⅓ Σ_b λ̄_b^α_i), pressure p = (2/D1)(J − 1), and
//! S = Σ_a (τ̄_a/λ_a²) N_a⊗N_a + J p C⁻¹ (N_a the eigenvectors of C), σ = F S Fᵀ/J =
//! Σ_a τ̄_a/J n_a⊗n_a + p I. The isochoric part is synthesised with [`Spectral3`]
//! (Sylvester's formula for distinct stretches, eigenvectors for (nearly) equal ones). Powers are formed as exp(α ln λ̄) for accuracy at |α| ≈ 20.

use nalgebra::{Matrix3, Vector3};

use super::error::{invalid, positive, MaterialError};
use super::fastmath;
use super::tensor::{from_sym6, right_cauchy_green, sym_eigen3, Spectral3};
use super::viscoelastic::{ElasticBase, Pk2Split, Pk2SplitSym6};
use super::Moduli;

/// Ogden-N parameters (validated).
#[derive(Debug, Clone, PartialEq)]
pub struct Ogden {
    mu: Vec<f64>,
    alpha: Vec<f64>,
    /// 2μ_i/α_i, precomputed.
    coef: Vec<f64>,
    /// α_i/6, precomputed.
    alpha_sixth: Vec<f64>,
    d1: f64,
    density: f64,
}

impl Ogden {
    /// Builds and validates an Ogden model for material `key`: μ_i (Pa) and α_i (–) of equal
    /// length ≥ 1, α_i ≠ 0, μ0 = Σ μ_i > 0, D1 > 0 (1/Pa), ρ > 0 (kg/m³).
    pub fn new(
        key: &str,
        mu: &[f64],
        alpha: &[f64],
        d1: f64,
        density: f64,
    ) -> Result<Self, MaterialError> {
        if mu.is_empty() || mu.len() != alpha.len() {
            return Err(invalid(
                key,
                "alpha",
                alpha.len() as f64,
                &format!("needs ≥ 1 term and as many entries as mu ({})", mu.len()),
            ));
        }
        for (i, (&m, &a)) in mu.iter().zip(alpha).enumerate() {
            if !m.is_finite() {
                return Err(invalid(key, &format!("mu[{i}]"), m, "must be finite"));
            }
            if !(a.is_finite() && a != 0.0) {
                return Err(invalid(
                    key,
                    &format!("alpha[{i}]"),
                    a,
                    "must be finite and ≠ 0",
                ));
            }
        }
        let mu0: f64 = mu.iter().sum();
        if mu0 <= 0.0 {
            return Err(invalid(
                key,
                "mu",
                mu0,
                "the initial shear modulus Σ mu_i must be > 0",
            ));
        }
        positive(key, "d1", d1)?;
        positive(key, "density", density)?;
        Ok(Self {
            coef: mu.iter().zip(alpha).map(|(m, a)| 2.0 * m / a).collect(),
            alpha_sixth: alpha.iter().map(|a| a / 6.0).collect(),
            mu: mu.to_vec(),
            alpha: alpha.to_vec(),
            d1,
            density,
        })
    }

    /// Shear moduli μ_i (Pa).
    pub fn mu(&self) -> &[f64] {
        &self.mu
    }
    /// Exponents α_i.
    pub fn alpha(&self) -> &[f64] {
        &self.alpha
    }
    /// Compressibility D1 (1/Pa).
    pub fn d1(&self) -> f64 {
        self.d1
    }

    /// The precomputed per-term constants (α_i/6, 2μ_i/α_i) of the stress.
    pub(crate) fn stress_terms(&self) -> (&[f64], &[f64]) {
        (&self.alpha_sixth, &self.coef)
    }

    /// Principal isochoric Kirchhoff stresses τ̄_a (Pa) for the logarithms of the deviatoric
    /// principal stretches ln λ̄_a.
    #[inline]
    pub fn principal_kirchhoff_iso(&self, ln_bar: &[f64; 3]) -> [f64; 3] {
        let mut tau = [0.0; 3];
        for (&a, &k) in self.alpha.iter().zip(&self.coef) {
            let p0 = (a * ln_bar[0]).exp();
            let p1 = (a * ln_bar[1]).exp();
            let p2 = (a * ln_bar[2]).exp();
            let mean = (p0 + p1 + p2) * (1.0 / 3.0);
            tau[0] += k * (p0 - mean);
            tau[1] += k * (p1 - mean);
            tau[2] += k * (p2 - mean);
        }
        tau
    }

    /// Principal isochoric Kirchhoff stresses τ̄_a (Pa) from the eigenvalues x_a = λ_a² of C
    /// (same result as [`Self::principal_kirchhoff_iso`], with fewer transcendentals).
    ///
    /// With ln J = Σ ln λ_a (consistent with the eigenvalues, so that the ln λ̄_a sum to zero
    /// exactly) and u = ln(x0/x1), v = ln(x1/x2): ln λ̄_0 = (2u + v)/6, ln λ̄_1 = (v − u)/6,
    /// ln λ̄_2 = −(u + 2v)/6, hence λ̄_2^α = 1/(λ̄_0^α λ̄_1^α): two logarithms and two
    /// exponentials per term instead of three and three, the inline [`fastmath`] ones (within
    /// about 1 ulp of the library functions). `inv_w` holds 1/x_a.
    #[inline]
    fn kirchhoff_iso_from_eigenvalues(
        &self,
        w: &Vector3<f64>,
        inv_w: &Vector3<f64>,
    ) -> Vector3<f64> {
        let u = fastmath::ln(w[0] * inv_w[1]);
        let v = fastmath::ln(w[1] * inv_w[2]);
        // 6 ln λ̄_0 and 6 ln λ̄_1 (the factor 1/6 is folded into α_i/6).
        let l0 = 2.0 * u + v;
        let l1 = v - u;
        let mut tau = [0.0; 3];
        for (&a6, &k) in self.alpha_sixth.iter().zip(&self.coef) {
            let p0 = fastmath::exp(a6 * l0);
            let p1 = fastmath::exp(a6 * l1);
            let p2 = 1.0 / (p0 * p1);
            let mean = (p0 + p1 + p2) * (1.0 / 3.0);
            tau[0] += k * (p0 - mean);
            tau[1] += k * (p1 - mean);
            tau[2] += k * (p2 - mean);
        }
        Vector3::from(tau)
    }

    /// Isochoric energy Σ 2μ_i/α_i² (Σ_a λ̄_a^α_i − 3) from ln λ̄_a (J/m³).
    pub fn energy_iso(&self, ln_bar: &[f64; 3]) -> f64 {
        self.alpha
            .iter()
            .zip(&self.coef)
            .map(|(&a, &k)| {
                k / a
                    * ((a * ln_bar[0]).exp() + (a * ln_bar[1]).exp() + (a * ln_bar[2]).exp() - 3.0)
            })
            .sum()
    }

    /// Volumetric Kirchhoff pressure J p = J (2/D1)(J − 1) (Pa).
    #[inline]
    pub fn kirchhoff_pressure(&self, j: f64) -> f64 {
        j * 2.0 / self.d1 * (j - 1.0)
    }
}

impl ElasticBase for Ogden {
    #[inline]
    fn pk2_split(&self, f: &Matrix3<f64>, _axis: &[f64; 3]) -> Pk2Split {
        let sp = Spectral3::from_sym6(&right_cauchy_green(f));
        let w = sp.eigenvalues();
        let j = f.determinant();
        // S_iso = Σ_a (τ̄_a/x_a) N_a⊗N_a; the reciprocals 1/x_a do not wait for τ̄.
        let inv_w = Vector3::new(1.0 / w[0], 1.0 / w[1], 1.0 / w[2]);
        let tau = self.kirchhoff_iso_from_eigenvalues(&w, &inv_w);
        let s_iso = sp.synthesize_sym6(&tau.component_mul(&inv_w));
        Pk2Split {
            relaxed: from_sym6(&s_iso),
            elastic: Matrix3::zeros(),
            pressure: 2.0 / self.d1 * (j - 1.0),
        }
    }

    #[inline]
    fn pk2_split_sym6(&self, f: &Matrix3<f64>, _axis: &[f64; 3], j: f64) -> Pk2SplitSym6 {
        let sp = Spectral3::from_sym6(&right_cauchy_green(f));
        let w = sp.eigenvalues();
        let inv_w = Vector3::new(1.0 / w[0], 1.0 / w[1], 1.0 / w[2]);
        let tau = self.kirchhoff_iso_from_eigenvalues(&w, &inv_w);
        Pk2SplitSym6 {
            relaxed: sp.synthesize_sym6(&tau.component_mul(&inv_w)),
            elastic: None,
            pressure: 2.0 / self.d1 * (j - 1.0),
        }
    }

    fn energy(&self, f: &Matrix3<f64>, _axis: &[f64; 3]) -> f64 {
        let c = f.transpose() * f;
        let (w, _) = sym_eigen3(&c);
        let j = f.determinant();
        let ln_j3 = j.ln() / 3.0;
        let ln_bar = [
            0.5 * w[0].ln() - ln_j3,
            0.5 * w[1].ln() - ln_j3,
            0.5 * w[2].ln() - ln_j3,
        ];
        self.energy_iso(&ln_bar) + (j - 1.0).powi(2) / self.d1
    }

    fn density(&self) -> f64 {
        self.density
    }

    fn initial_moduli(&self) -> Moduli {
        Moduli {
            bulk: 2.0 / self.d1,
            shear: self.mu.iter().sum(),
        }
    }
}
