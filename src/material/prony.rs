//! Prony series (time domain, Abaqus convention) and its per-step integration factors.
//!
//! Relaxation function g_R(t) = 1 − Σ_i g_i (1 − e^(−t/τ_i)) = g_∞ + Σ_i g_i e^(−t/τ_i),
//! g_∞ = 1 − Σ g_i. The g_i apply to the instantaneous deviatoric stress only (k_i = 0, the
//! volumetric response stays elastic).
//!
//! Integration over a step Δt (exact for a stress history S0(t) linear within the step, hence
//! unconditionally stable for any Δt/τ_i):
//!
//! h_i(n+1) = a_i h_i(n) + b_i (S0(n+1) − S0(n)),  a_i = e^(−Δt/τ_i),
//! b_i = g_i (1 − e^(−Δt/τ_i)) / (Δt/τ_i)  (b_i = g_i for Δt = 0),
//!
//! and the relaxed stress is S = g_∞ S0 + Σ_i h_i.

use serde::{Deserialize, Serialize};

use super::error::{invalid, positive, MaterialError};

/// Largest number of Prony terms a material may have (fixed so the per-point state needs no
/// heap allocation).
pub const MAX_PRONY_TERMS: usize = 4;

/// Prony series parameters: relative moduli g_i (dimensionless) and relaxation times τ_i (s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PronySeries {
    /// Relative shear moduli g_i, each in [0, 1), Σ g_i < 1.
    pub g: Vec<f64>,
    /// Relaxation times τ_i > 0 (s).
    pub tau: Vec<f64>,
}

impl PronySeries {
    /// Checks the series for material `key`: equal lengths, at most [`MAX_PRONY_TERMS`]
    /// terms, 0 ≤ g_i, Σ g_i < 1, τ_i > 0.
    pub fn validate(&self, key: &str) -> Result<(), MaterialError> {
        if self.g.len() != self.tau.len() {
            return Err(invalid(
                key,
                "prony.tau",
                self.tau.len() as f64,
                &format!("needs as many entries as prony.g ({})", self.g.len()),
            ));
        }
        if self.g.len() > MAX_PRONY_TERMS {
            return Err(invalid(
                key,
                "prony.g",
                self.g.len() as f64,
                &format!("at most {MAX_PRONY_TERMS} Prony terms are supported"),
            ));
        }
        for (i, (&g, &t)) in self.g.iter().zip(&self.tau).enumerate() {
            if !(g.is_finite() && g >= 0.0) {
                return Err(invalid(
                    key,
                    &format!("prony.g[{i}]"),
                    g,
                    "must be finite and ≥ 0",
                ));
            }
            positive(key, &format!("prony.tau[{i}]"), t)?;
        }
        let sum: f64 = self.g.iter().sum();
        if sum >= 1.0 {
            return Err(invalid(
                key,
                "prony.g",
                sum,
                "the sum of the g_i must be < 1",
            ));
        }
        Ok(())
    }

    /// Number of terms.
    pub fn len(&self) -> usize {
        self.g.len()
    }

    /// True for an empty series (purely elastic).
    pub fn is_empty(&self) -> bool {
        self.g.is_empty()
    }

    /// Long-term ratio g_∞ = 1 − Σ g_i.
    pub fn g_infinity(&self) -> f64 {
        1.0 - self.g.iter().sum::<f64>()
    }

    /// Relaxation function g_R(t) = g_∞ + Σ g_i e^(−t/τ_i) (dimensionless).
    pub fn relaxation(&self, t: f64) -> f64 {
        self.g_infinity()
            + self
                .g
                .iter()
                .zip(&self.tau)
                .map(|(g, tau)| g * (-t / tau).exp())
                .sum::<f64>()
    }

    /// Integration factors a_i, b_i for a step `dt` (s), see the module doc.
    pub fn step_factors(&self, dt: f64) -> StepFactors {
        let mut s = StepFactors {
            dt,
            n: self.g.len(),
            g_inf: self.g_infinity(),
            decay: [0.0; MAX_PRONY_TERMS],
            gain: [0.0; MAX_PRONY_TERMS],
        };
        for i in 0..s.n.min(MAX_PRONY_TERMS) {
            let x = dt.max(0.0) / self.tau[i];
            s.decay[i] = (-x).exp();
            s.gain[i] = if x > 0.0 {
                self.g[i] * (-(-x).exp_m1()) / x
            } else {
                self.g[i]
            };
        }
        s
    }
}

/// Constants of one time step for one material (Prony factors); see [`PronySeries`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepFactors {
    /// Step Δt (s).
    pub dt: f64,
    /// Number of active Prony terms.
    pub n: usize,
    /// g_∞ = 1 − Σ g_i (1 for an elastic material).
    pub g_inf: f64,
    /// a_i = e^(−Δt/τ_i).
    pub decay: [f64; MAX_PRONY_TERMS],
    /// b_i = g_i (1 − a_i)/(Δt/τ_i).
    pub gain: [f64; MAX_PRONY_TERMS],
}

impl StepFactors {
    /// Factors of an elastic material (no Prony terms) for a step `dt`.
    pub fn elastic(dt: f64) -> Self {
        Self {
            dt,
            n: 0,
            g_inf: 1.0,
            decay: [0.0; MAX_PRONY_TERMS],
            gain: [0.0; MAX_PRONY_TERMS],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brain() -> PronySeries {
        PronySeries {
            g: vec![0.0087, 0.001, 0.965],
            tau: vec![7.38, 0.0572, 2.52e-4],
        }
    }

    #[test]
    fn relaxation_limits() {
        let p = brain();
        assert!((p.relaxation(0.0) - 1.0).abs() < 1e-15);
        assert!((p.relaxation(1e6) - p.g_infinity()).abs() < 1e-15);
        assert!((p.g_infinity() - 0.0253).abs() < 1e-12);
    }

    #[test]
    fn factors_limits() {
        let p = brain();
        let s = p.step_factors(0.0);
        assert_eq!(s.decay[..3], [1.0, 1.0, 1.0]);
        assert_eq!(s.gain[..3], [0.0087, 0.001, 0.965]);
        // Δt ≫ τ: decay → 0, gain → g τ/Δt.
        let s = p.step_factors(1.0);
        assert!(s.decay[2] < 1e-300);
        assert!((s.gain[2] - 0.965 * 2.52e-4).abs() < 1e-15);
        // Hand value: x = 0.5.
        let s = p.step_factors(0.5 * 0.0572);
        assert!((s.decay[1] - (-0.5f64).exp()).abs() < 1e-15);
        assert!((s.gain[1] - 0.001 * (1.0 - (-0.5f64).exp()) / 0.5).abs() < 1e-17);
    }

    #[test]
    fn validation_names_parameter() {
        let mut p = brain();
        p.g[2] = 0.995;
        let e = p.validate("brain_white").unwrap_err().to_string();
        assert!(e.contains("brain_white") && e.contains("prony.g"), "{e}");
        let mut p = brain();
        p.tau[1] = -1.0;
        let e = p.validate("x").unwrap_err().to_string();
        assert!(e.contains("prony.tau[1]"), "{e}");
        let p = PronySeries {
            g: vec![0.1],
            tau: vec![],
        };
        assert!(p.validate("x").is_err());
        assert!(brain().validate("brain_white").is_ok());
    }
}
