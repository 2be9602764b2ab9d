//! Ogden membrane (plane stress) for the dura mater, falx cerebri and tentorium cerebelli.
//!
//! Same Abaqus Ogden energy as [`super::ogden`] (U = Σ 2μ_i/α_i² (Σ_a λ̄_a^α_i − 3) +
//! (J − 1)²/D1). The in-plane deformation F (2×2) gives the in-plane principal stretches
//! λ1, λ2 (eigenvalues of FᵀF) and directions n_a = F N_a/λ_a; the thickness stretch λ3 solves
//! the plane-stress condition τ3(λ3) = τ̄3 + J p = 0 (bracketed Newton on ln λ3 with the
//! analytic derivative). The in-plane Cauchy stress is σ = Σ_{a=1,2} (τ_a − τ_3)/J n_a⊗n_a
//! (= τ_a/J at τ_3 = 0), τ_a = τ̄_a + J p.

use nalgebra::{Matrix2, Vector2};

use super::error::MaterialError;
use super::ogden::Ogden;
use super::tensor::sym_eigen2;
use super::viscoelastic::ElasticBase;
use super::{plane_stress_modulus, MembraneMaterial, MembraneStress};

/// Ogden membrane (validated Ogden parameters).
#[derive(Debug, Clone, PartialEq)]
pub struct OgdenMembrane {
    ogden: Ogden,
}

/// Finds x with g(x) = 0 for an increasing g, given g and g' at x, by Newton's method
/// safeguarded by a bracket (bisection whenever a Newton step leaves the bracket). The
/// bracket is found by stepping from `x0` (steps 0.25, 0.5, 1, …). Converges when the step
/// is below 1e-14 or |g| ≤ `tol`.
pub fn bracketed_newton(
    what: &str,
    x0: f64,
    tol: f64,
    mut g: impl FnMut(f64) -> (f64, f64),
) -> Result<f64, MaterialError> {
    let (g0, _) = g(x0);
    if !g0.is_finite() {
        return Err(MaterialError::NoConvergence {
            what: what.to_string(),
            iterations: 0,
            residual: g0,
        });
    }
    if g0.abs() <= tol {
        return Ok(x0);
    }
    // Bracket [lo, hi] with g(lo) < 0 < g(hi).
    let (mut lo, mut hi);
    let mut step = 0.25;
    if g0 > 0.0 {
        hi = x0;
        lo = x0 - step;
        let mut k = 0;
        while g(lo).0 > 0.0 {
            step *= 2.0;
            hi = lo;
            lo -= step;
            k += 1;
            if k > 60 {
                return Err(MaterialError::NoConvergence {
                    what: format!("{what} (bracket)"),
                    iterations: k,
                    residual: g0,
                });
            }
        }
    } else {
        lo = x0;
        hi = x0 + step;
        let mut k = 0;
        while g(hi).0 < 0.0 {
            step *= 2.0;
            lo = hi;
            hi += step;
            k += 1;
            if k > 60 {
                return Err(MaterialError::NoConvergence {
                    what: format!("{what} (bracket)"),
                    iterations: k,
                    residual: g0,
                });
            }
        }
    }
    let mut x = 0.5 * (lo + hi);
    let mut last = f64::NAN;
    for it in 0..200 {
        let (gx, dg) = g(x);
        last = gx;
        if gx.abs() <= tol {
            return Ok(x);
        }
        if gx < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let newton = x - gx / dg;
        let next = if dg > 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if (next - x).abs() <= 1e-14 * (1.0 + x.abs()) || hi - lo <= 1e-15 * (1.0 + x.abs()) {
            return Ok(next);
        }
        x = next;
        if it == 199 {
            break;
        }
    }
    Err(MaterialError::NoConvergence {
        what: what.to_string(),
        iterations: 200,
        residual: last,
    })
}

impl OgdenMembrane {
    /// Wraps validated Ogden parameters.
    pub fn new(ogden: Ogden) -> Self {
        Self { ogden }
    }

    /// The Ogden parameters.
    pub fn ogden(&self) -> &Ogden {
        &self.ogden
    }

    /// Principal Kirchhoff stresses (τ1, τ2, τ3) (Pa) and J at the principal stretches
    /// given by their logarithms.
    pub fn principal_kirchhoff(&self, ln_l: [f64; 3]) -> ([f64; 3], f64) {
        let ln_j = ln_l[0] + ln_l[1] + ln_l[2];
        let ln_bar = [
            ln_l[0] - ln_j / 3.0,
            ln_l[1] - ln_j / 3.0,
            ln_l[2] - ln_j / 3.0,
        ];
        let tb = self.ogden.principal_kirchhoff_iso(&ln_bar);
        let j = ln_j.exp();
        let jp = self.ogden.kirchhoff_pressure(j);
        ([tb[0] + jp, tb[1] + jp, tb[2] + jp], j)
    }

    /// Thickness stretch ln λ3 for in-plane stretches given by their logarithms.
    pub fn solve_thickness(&self, ln1: f64, ln2: f64) -> Result<f64, MaterialError> {
        let mu0: f64 = self.ogden.mu().iter().sum();
        let d1 = self.ogden.d1();
        let alpha = self.ogden.alpha();
        let mu = self.ogden.mu();
        bracketed_newton(
            "Ogden membrane thickness stretch",
            -(ln1 + ln2),
            1e-13 * mu0,
            |x| {
                let ln_j = ln1 + ln2 + x;
                let lb = [ln1 - ln_j / 3.0, ln2 - ln_j / 3.0, x - ln_j / 3.0];
                let mut t3 = 0.0;
                let mut dt3 = 0.0;
                for (&m, &a) in mu.iter().zip(alpha) {
                    let k = 2.0 * m / a;
                    let p = [(a * lb[0]).exp(), (a * lb[1]).exp(), (a * lb[2]).exp()];
                    t3 += k * (p[2] - (p[0] + p[1] + p[2]) / 3.0);
                    dt3 += k * a * (4.0 / 9.0 * p[2] + (p[0] + p[1]) / 9.0);
                }
                let j = ln_j.exp();
                let g = t3 + 2.0 / d1 * (j * j - j);
                let dg = dt3 + 2.0 / d1 * (2.0 * j * j - j);
                (g, dg)
            },
        )
    }
}

impl MembraneMaterial for OgdenMembrane {
    fn membrane_stress(&self, f: &Matrix2<f64>) -> Result<MembraneStress, MaterialError> {
        let c = f.transpose() * f;
        let (w, n) = sym_eigen2(&c);
        let det = f.determinant();
        if w[0].is_nan() || w[0] <= 0.0 || det.is_nan() || det <= 0.0 {
            return Err(MaterialError::NoConvergence {
                what: "Ogden membrane: in-plane deformation is degenerate or inverted".into(),
                iterations: 0,
                residual: f.determinant(),
            });
        }
        let ln1 = 0.5 * w[0].ln();
        let ln2 = 0.5 * w[1].ln();
        let x = self.solve_thickness(ln1, ln2)?;
        let (tau, j) = self.principal_kirchhoff([ln1, ln2, x]);
        // σ_a = (τ_a − τ_3)/J: identical to τ_a/J at the converged λ3, and free of the
        // residual of τ_3 (which the pressure amplifies by K/μ when nearly incompressible).
        let mut s = Matrix2::zeros();
        for (a, &ta) in tau.iter().take(2).enumerate() {
            let na: Vector2<f64> = f * n.column(a) / w[a].sqrt();
            s += ((ta - tau[2]) / j) * na * na.transpose();
        }
        Ok(MembraneStress {
            stress: s,
            thickness_stretch: x.exp(),
        })
    }
    fn density(&self) -> f64 {
        self.ogden.density()
    }
    fn plane_stress_modulus(&self) -> f64 {
        plane_stress_modulus(self.ogden.initial_moduli())
    }
}
