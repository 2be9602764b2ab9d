//! Prony-series viscoelasticity wrapping an elastic base (hyperviscoelasticity).
//!
//! The base supplies its instantaneous 2nd Piola–Kirchhoff stress split into a part that
//! relaxes, S0 (the isochoric/deviatoric part), and a part that does not, S_e (volumetric;
//! k_i = 0). With the history h_i of [`super::prony`], kept in the reference configuration,
//!
//! S(n+1) = S_e + g_∞ S0(n+1) + Σ_i h_i(n+1),
//! h_i(n+1) = e^(−Δt/τ_i) h_i(n) + g_i (1 − e^(−Δt/τ_i))/(Δt/τ_i) (S0(n+1) − S0(n)),
//!
//! and the Cauchy stress σ = F S Fᵀ / J + p I (Pa), where the hyperelastic volumetric part
//! J p C⁻¹ of S_e is added directly as its push-forward p I. This is the reference-configuration
//! formulation of Simo (1987) / Holzapfel (2000, §6.10) with the Abaqus time-domain Prony
//! series; Abaqus transports the history with the distortional F̄ (mixed form F̄⁻¹τF̄); the
//! two agree for a fixed deformation (relaxation) and at small strain. For a step strain held
//! constant the deviatoric Cauchy stress relaxes exactly as g_R(t) σ0_dev; the history
//! is rotation neutral (R·F leaves S and h unchanged).

use nalgebra::Matrix3;

use super::prony::{PronySeries, StepFactors, MAX_PRONY_TERMS};
use super::tensor::{from_sym6, push_forward_sym6, to_sym6, Sym6};
use super::{Moduli, PointState, SolidMaterial};

/// The instantaneous 2nd Piola–Kirchhoff stress of an elastic base, split for relaxation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pk2Split {
    /// Part relaxed by the Prony series, S0 (Pa): the isochoric (deviatoric) stress.
    pub relaxed: Matrix3<f64>,
    /// Part that does not relax, S_e (Pa), pushed forward as F S_e Fᵀ/J.
    pub elastic: Matrix3<f64>,
    /// Isotropic Cauchy stress added after the push-forward (Pa): the hyperelastic
    /// pressure p = dU_vol/dJ, whose PK2 form J p C⁻¹ pushes forward to exactly p I.
    pub pressure: f64,
}

/// [`Pk2Split`] in [`Sym6`] storage (the hot path of the solver).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pk2SplitSym6 {
    /// Relaxed part S0 (Pa).
    pub relaxed: Sym6,
    /// Elastic part S_e (Pa); `None` when it is zero (it is then skipped).
    pub elastic: Option<Sym6>,
    /// Isotropic Cauchy stress added after the push-forward (Pa).
    pub pressure: f64,
}

/// An elastic (hyperelastic) base model: strain energy and its 2nd Piola–Kirchhoff stress.
pub trait ElasticBase {
    /// S = 2 ∂U/∂C split into relaxed and elastic parts, at F; `axis` is the local material
    /// axis 3 (reference configuration, unit vector; isotropic models ignore it).
    fn pk2_split(&self, f: &Matrix3<f64>, axis: &[f64; 3]) -> Pk2Split;
    /// The same split in [`Sym6`] storage, given J = det F > 0 (`j`). The default converts
    /// [`Self::pk2_split`]; models override it to skip the matrix round trip.
    #[inline]
    fn pk2_split_sym6(&self, f: &Matrix3<f64>, axis: &[f64; 3], j: f64) -> Pk2SplitSym6 {
        let _ = j;
        let s = self.pk2_split(f, axis);
        Pk2SplitSym6 {
            relaxed: to_sym6(&s.relaxed),
            elastic: Some(to_sym6(&s.elastic)),
            pressure: s.pressure,
        }
    }
    /// Strain energy per unit reference volume U(F) (J/m³).
    fn energy(&self, f: &Matrix3<f64>, axis: &[f64; 3]) -> f64;
    /// Reference density (kg/m³).
    fn density(&self) -> f64;
    /// Initial small-strain moduli.
    fn initial_moduli(&self) -> Moduli;
    /// Dilatational wave speed (m/s); default sqrt((K + 4G/3)/ρ).
    fn wave_speed(&self) -> f64 {
        (self.initial_moduli().p_wave() / self.density()).sqrt()
    }
}

/// An elastic base with an optional Prony series (empty series: purely elastic).
#[derive(Debug, Clone)]
pub struct Viscoelastic<B> {
    base: B,
    prony: PronySeries,
}

impl<B: ElasticBase> Viscoelastic<B> {
    /// Wraps `base` with a validated Prony series (see [`PronySeries::validate`]).
    pub fn new(base: B, prony: PronySeries) -> Self {
        Self { base, prony }
    }
    /// The elastic base.
    pub fn base(&self) -> &B {
        &self.base
    }
    /// The Prony series (empty if elastic).
    pub fn prony(&self) -> &PronySeries {
        &self.prony
    }
}

/// The Prony update of the module doc for `N` terms: the histories h_i of `state` advanced
/// with the increment S0(n+1) − S0(n) (`s0` the new relaxed stress), the total
/// S = S_e + g_∞ S0 + Σ_i h_i written to `s` (Pa, `e` = S_e), and `s0` stored as the new
/// previous value.
#[inline(always)]
pub(crate) fn prony_update<const N: usize>(
    step: &StepFactors,
    state: &mut PointState,
    e: &Sym6,
    s0: &Sym6,
    s: &mut Sym6,
) {
    // Increment of the relaxed stress over the step, shared by all terms.
    let mut ds = [0.0; 6];
    for k in 0..6 {
        s[k] = e[k] + step.g_inf * s0[k];
        ds[k] = s0[k] - state.s0_prev[k];
    }
    for t in 0..N {
        let (a, b) = (step.decay[t], step.gain[t]);
        let h = &mut state.history[t];
        for k in 0..6 {
            h[k] = a * h[k] + b * ds[k];
            s[k] += h[k];
        }
    }
    state.s0_prev = *s0;
}

impl<B: ElasticBase> SolidMaterial for Viscoelastic<B> {
    fn step_factors(&self, dt: f64) -> StepFactors {
        self.prony.step_factors(dt)
    }

    #[inline]
    fn cauchy_stress(
        &self,
        f: &Matrix3<f64>,
        l: &Matrix3<f64>,
        step: &StepFactors,
        state: &mut PointState,
    ) -> Matrix3<f64> {
        from_sym6(&self.cauchy_stress_sym6(f, l, step, state))
    }

    #[inline]
    fn cauchy_stress_sym6(
        &self,
        f: &Matrix3<f64>,
        _l: &Matrix3<f64>,
        step: &StepFactors,
        state: &mut PointState,
    ) -> Sym6 {
        // Inverted or degenerate element: non-finite stress, state untouched.
        let j = f.determinant();
        if j.is_nan() || j <= 0.0 {
            return [f64::NAN; 6];
        }
        let split = self.base.pk2_split_sym6(f, &state.axis, j);
        let n = step.n.min(self.prony.len());
        let e = split.elastic.unwrap_or([0.0; 6]);
        let s0 = split.relaxed;
        let mut s = [0.0; 6];
        if n == 0 {
            for k in 0..6 {
                s[k] = e[k] + s0[k];
            }
        } else {
            // The term count as a constant, so that the update unrolls (same operations).
            match n.min(MAX_PRONY_TERMS) {
                1 => prony_update::<1>(step, state, &e, &s0, &mut s),
                2 => prony_update::<2>(step, state, &e, &s0, &mut s),
                3 => prony_update::<3>(step, state, &e, &s0, &mut s),
                _ => prony_update::<MAX_PRONY_TERMS>(step, state, &e, &s0, &mut s),
            }
        }
        let mut sig = push_forward_sym6(f, &s, 1.0 / j);
        sig[0] += split.pressure;
        sig[1] += split.pressure;
        sig[2] += split.pressure;
        sig
    }

    fn density(&self) -> f64 {
        self.base.density()
    }
    fn initial_moduli(&self) -> Moduli {
        self.base.initial_moduli()
    }
    fn wave_speed(&self) -> f64 {
        self.base.wave_speed()
    }
}
