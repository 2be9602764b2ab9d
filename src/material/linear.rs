//! Isotropic linear elasticity applied in the reference frame (St Venant–Kirchhoff), so that
//! large rotations are exact: E = (FᵀF − I)/2, S = K tr(E) I + 2G dev(E), σ = F S Fᵀ/J.
//! U = K/2 tr(E)² + G dev(E):dev(E) (J/m³). The Prony series (if any) relaxes 2G dev(E).

use nalgebra::Matrix3;

use super::error::{invalid, positive, MaterialError};
use super::tensor::dev;
use super::viscoelastic::{ElasticBase, Pk2Split};
use super::Moduli;

/// Isotropic linear elastic parameters (validated).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearElastic {
    bulk: f64,
    shear: f64,
    density: f64,
}

impl LinearElastic {
    /// Builds and validates for material `key`: Young's modulus E > 0 (Pa), Poisson's ratio
    /// −1 < ν < 0.5, ρ > 0. K = E/(3(1 − 2ν)), G = E/(2(1 + ν)).
    pub fn new(key: &str, young: f64, poisson: f64, density: f64) -> Result<Self, MaterialError> {
        positive(key, "young", young)?;
        if !(poisson > -1.0 && poisson < 0.5) {
            return Err(invalid(key, "poisson", poisson, "must be in (−1, 0.5)"));
        }
        positive(key, "density", density)?;
        Ok(Self {
            bulk: young / (3.0 * (1.0 - 2.0 * poisson)),
            shear: young / (2.0 * (1.0 + poisson)),
            density,
        })
    }
}

/// Green–Lagrange strain E = (FᵀF − I)/2.
#[inline]
pub fn green_lagrange(f: &Matrix3<f64>) -> Matrix3<f64> {
    0.5 * (f.transpose() * f - Matrix3::identity())
}

impl ElasticBase for LinearElastic {
    #[inline]
    fn pk2_split(&self, f: &Matrix3<f64>, _axis: &[f64; 3]) -> Pk2Split {
        let e = green_lagrange(f);
        Pk2Split {
            relaxed: 2.0 * self.shear * dev(&e),
            elastic: self.bulk * e.trace() * Matrix3::identity(),
            pressure: 0.0,
        }
    }
    fn energy(&self, f: &Matrix3<f64>, _axis: &[f64; 3]) -> f64 {
        let e = green_lagrange(f);
        let d = dev(&e);
        0.5 * self.bulk * e.trace().powi(2) + self.shear * d.dot(&d)
    }
    fn density(&self) -> f64 {
        self.density
    }
    fn initial_moduli(&self) -> Moduli {
        Moduli {
            bulk: self.bulk,
            shear: self.shear,
        }
    }
}
