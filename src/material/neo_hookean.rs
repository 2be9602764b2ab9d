//! Compressible neo-Hookean hyperelasticity, Abaqus form.
//!
//! U = C10 (Ī1 − 3) + (1/D1)(J − 1)², Ī1 = J^(−2/3) tr C (J/m³); μ0 = 2 C10, K0 = 2/D1.
//! S = 2 C10 J^(−2/3) (I − (tr C/3) C⁻¹) + J p C⁻¹, p = (2/D1)(J − 1);
//! σ = F S Fᵀ/J = (2 C10/J) dev(b̄) + p I.

use nalgebra::Matrix3;

use super::error::{positive, MaterialError};
use super::viscoelastic::{ElasticBase, Pk2Split};
use super::Moduli;

/// Neo-Hookean parameters (validated).
#[derive(Debug, Clone, PartialEq)]
pub struct NeoHookean {
    c10: f64,
    d1: f64,
    density: f64,
}

impl NeoHookean {
    /// Builds and validates for material `key`: C10 > 0 (Pa), D1 > 0 (1/Pa), ρ > 0.
    pub fn new(key: &str, c10: f64, d1: f64, density: f64) -> Result<Self, MaterialError> {
        positive(key, "c10", c10)?;
        positive(key, "d1", d1)?;
        positive(key, "density", density)?;
        Ok(Self { c10, d1, density })
    }
    /// C10 (Pa).
    pub fn c10(&self) -> f64 {
        self.c10
    }
}

impl ElasticBase for NeoHookean {
    #[inline]
    fn pk2_split(&self, f: &Matrix3<f64>, _axis: &[f64; 3]) -> Pk2Split {
        let c = f.transpose() * f;
        let j = f.determinant();
        let finv = f.try_inverse().unwrap_or(Matrix3::repeat(f64::NAN));
        let cinv = finv * finv.transpose();
        let j23 = j.powf(-2.0 / 3.0);
        let i1 = c.trace();
        Pk2Split {
            relaxed: 2.0 * self.c10 * j23 * (Matrix3::identity() - (i1 / 3.0) * cinv),
            elastic: Matrix3::zeros(),
            pressure: 2.0 / self.d1 * (j - 1.0),
        }
    }

    fn energy(&self, f: &Matrix3<f64>, _axis: &[f64; 3]) -> f64 {
        let j = f.determinant();
        let i1 = (f.transpose() * f).trace();
        self.c10 * (j.powf(-2.0 / 3.0) * i1 - 3.0) + (j - 1.0).powi(2) / self.d1
    }

    fn density(&self) -> f64 {
        self.density
    }

    fn initial_moduli(&self) -> Moduli {
        Moduli {
            bulk: 2.0 / self.d1,
            shear: 2.0 * self.c10,
        }
    }
}
