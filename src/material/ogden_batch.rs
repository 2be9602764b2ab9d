//! The Ogden + Prony stress of several points side by side ("lanes").
//!
//! One evaluation of [`Viscoelastic<Ogden>`] is a long chain of dependent operations (the
//! eigenvalues, a division, the logarithms, the exponentials, another division, the
//! synthesis, the Prony update, the push-forward): one point alone leaves most of the
//! processor idle. [`Viscoelastic::<Ogden>::cauchy_stress_sym6_lanes`] runs the same
//! operations for `L` points phase by phase, so the chains of the lanes overlap (and the
//! compiler may pack lanes into vector registers). Every lane performs exactly the
//! operations of the one-point path ([`SolidMaterial::cauchy_stress_sym6`], the
//! well-separated [`super::tensor::Spectral3`] case and the in-range branches of
//! [`super::fastmath`]), so the results are bit-identical to it; a lane that would leave
//! that path (J ≤ 0 or NaN, close principal stretches, an exponent out of range) is
//! recomputed by the one-point path, from its untouched state.

use nalgebra::Matrix3;

use super::fastmath::{exp_core, exp_in_range, ln_core, ln_in_range};
use super::ogden::Ogden;
use super::prony::MAX_PRONY_TERMS;
use super::tensor::{
    push_forward_sym6, right_cauchy_green, separated_parts, synthesize_separated, SeparatedParts,
    Sym6,
};

/// A placeholder to fill arrays of [`SeparatedParts`].
const EMPTY_PARTS: SeparatedParts = SeparatedParts {
    separated: false,
    eig: [0.0; 3],
    y: [0.0; 3],
    b: [0.0; 6],
    b2: [0.0; 6],
};
use super::viscoelastic::{prony_update, Viscoelastic};
use super::{PointState, SolidMaterial, StepFactors};

impl Viscoelastic<Ogden> {
    /// [`SolidMaterial::cauchy_stress_sym6`] of `L` points at once: the Cauchy stresses
    /// (Pa, Sym6 order) for the deformation gradients `f`, advancing the `states` over the
    /// step `step` (see the module doc; bit-identical to `L` one-point calls).
    #[inline]
    pub fn cauchy_stress_sym6_lanes<const L: usize>(
        &self,
        f: &[Matrix3<f64>; L],
        step: &StepFactors,
        states: &mut [PointState; L],
    ) -> [Sym6; L] {
        let base = self.base();
        let (alpha_sixth, coef) = base.stress_terms();
        // Arrays filled in place, lane by lane within each phase (closures building arrays
        // of structs cost copies).
        // J and C; the spectral parts of C.
        let mut j = [0.0; L];
        let mut parts = [EMPTY_PARTS; L];
        let mut ok = [false; L];
        for i in 0..L {
            j[i] = f[i].determinant();
            parts[i] = separated_parts(&right_cauchy_green(&f[i]));
            ok[i] = !(j[i].is_nan() || j[i] <= 0.0) && parts[i].separated;
        }
        // τ̄_a from the eigenvalues x_a (Ogden::kirchhoff_iso_from_eigenvalues).
        let mut inv_w = [[0.0; 3]; L];
        let mut ratio = [[0.0; 2]; L];
        for i in 0..L {
            let w = &parts[i].eig;
            inv_w[i] = [1.0 / w[0], 1.0 / w[1], 1.0 / w[2]];
            ratio[i] = [w[0] * inv_w[i][1], w[1] * inv_w[i][2]];
            ok[i] &= ln_in_range(ratio[i][0]) && ln_in_range(ratio[i][1]);
        }
        let mut l01 = [[0.0; 2]; L];
        for i in 0..L {
            let u = ln_core(ratio[i][0]);
            let v = ln_core(ratio[i][1]);
            l01[i] = [2.0 * u + v, v - u];
        }
        let mut tau = [[0.0; 3]; L];
        for (&a6, &k) in alpha_sixth.iter().zip(coef) {
            let mut x = [[0.0; 2]; L];
            for i in 0..L {
                x[i] = [a6 * l01[i][0], a6 * l01[i][1]];
                ok[i] &= exp_in_range(x[i][0]) && exp_in_range(x[i][1]);
            }
            for i in 0..L {
                let p0 = exp_core(x[i][0]);
                let p1 = exp_core(x[i][1]);
                let p2 = 1.0 / (p0 * p1);
                let mean = (p0 + p1 + p2) * (1.0 / 3.0);
                tau[i][0] += k * (p0 - mean);
                tau[i][1] += k * (p1 - mean);
                tau[i][2] += k * (p2 - mean);
            }
        }
        // S0 = Σ_a (τ̄_a/x_a) P_a.
        let mut s0 = [[0.0; 6]; L];
        for i in 0..L {
            let t = &tau[i];
            let w = [t[0] * inv_w[i][0], t[1] * inv_w[i][1], t[2] * inv_w[i][2]];
            s0[i] = synthesize_separated(&parts[i], &w);
        }
        let d1 = base.d1();
        let n = step.n.min(self.prony().len());
        let mut out = [[0.0; 6]; L];
        for i in 0..L {
            if !ok[i] {
                out[i] = self.cauchy_stress_sym6(&f[i], &Matrix3::zeros(), step, &mut states[i]);
                continue;
            }
            let e = [0.0; 6];
            let mut s = [0.0; 6];
            if n == 0 {
                for k in 0..6 {
                    s[k] = e[k] + s0[i][k];
                }
            } else {
                let st = &mut states[i];
                match n.min(MAX_PRONY_TERMS) {
                    1 => prony_update::<1>(step, st, &e, &s0[i], &mut s),
                    2 => prony_update::<2>(step, st, &e, &s0[i], &mut s),
                    3 => prony_update::<3>(step, st, &e, &s0[i], &mut s),
                    _ => prony_update::<MAX_PRONY_TERMS>(step, st, &e, &s0[i], &mut s),
                }
            }
            let pressure = 2.0 / d1 * (j[i] - 1.0);
            let mut sig = push_forward_sym6(&f[i], &s, 1.0 / j[i]);
            sig[0] += pressure;
            sig[1] += pressure;
            sig[2] += pressure;
            out[i] = sig;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::PronySeries;

    /// A small deterministic generator (xorshift) for reproducible random F.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    fn materials() -> Vec<Viscoelastic<Ogden>> {
        let brain = PronySeries {
            g: vec![0.0087, 0.001, 0.965],
            tau: vec![7.38, 0.0572, 2.52e-4],
        };
        vec![
            Viscoelastic::new(
                Ogden::new("brain", &[-4.8e2, 9.6e2], &[-20.0, 20.0], 4.9e-10, 1040.0).unwrap(),
                brain.clone(),
            ),
            Viscoelastic::new(
                Ogden::new("o1", &[1.2e3], &[6.3], 1e-8, 1000.0).unwrap(),
                PronySeries::default(),
            ),
            Viscoelastic::new(
                Ogden::new(
                    "o4",
                    &[1.0e3, -2.0e2, 50.0, 10.0],
                    &[2.0, -2.0, 9.0, 19.5],
                    1e-9,
                    1000.0,
                )
                .unwrap(),
                PronySeries {
                    g: vec![0.2, 0.1, 0.05, 0.3],
                    tau: vec![1e-3, 1e-2, 1e-1, 1.0],
                },
            ),
        ]
    }

    /// F = R diag(λ) Qᵀ-like: random rotation-ish shear of a stretch state, with the
    /// principal stretches made close (`close`), equal, or far apart.
    fn random_f(rng: &mut Rng, kind: usize) -> Matrix3<f64> {
        let rot = |rng: &mut Rng| {
            nalgebra::Rotation3::from_euler_angles(
                3.0 * rng.next(),
                3.0 * rng.next(),
                3.0 * rng.next(),
            )
            .into_inner()
        };
        let base = 1.0 + 0.3 * rng.next();
        let lam = match kind {
            0 => [base, 1.0 + 0.3 * rng.next(), 1.0 + 0.3 * rng.next()],
            1 => [
                base,
                base * (1.0 + 1e-4 * rng.next()),
                1.0 + 0.2 * rng.next(),
            ],
            2 => [base, base, 1.0 + 0.2 * rng.next()],
            3 => [
                base,
                base * (1.0 + 1e-9 * rng.next()),
                base * (1.0 + 1e-9 * rng.next()),
            ],
            4 => [
                1.0 + 1e-6 * rng.next(),
                1.0 + 1e-6 * rng.next(),
                1.0 + 1e-6 * rng.next(),
            ],
            // Large stretch: |α ln λ̄| beyond the fast exponential's range for α = ±20.
            5 => [1e-9 + 0.01 * rng.next().abs(), 30.0, 1.0],
            _ => [-base, 1.0, 1.0], // inverted
        };
        rot(rng) * Matrix3::from_diagonal(&nalgebra::Vector3::from(lam)) * rot(rng).transpose()
    }

    fn check_lanes<const L: usize>(m: &Viscoelastic<Ogden>, rng: &mut Rng, steps: usize) {
        let step = m.step_factors(1e-6);
        let mut one: [PointState; L] = [PointState::default(); L];
        let mut many = one;
        for s in 0..steps {
            let f: [Matrix3<f64>; L] = std::array::from_fn(|i| random_f(rng, (s * L + i) % 7));
            let got = m.cauchy_stress_sym6_lanes(&f, &step, &mut many);
            for i in 0..L {
                let want = m.cauchy_stress_sym6(&f[i], &Matrix3::zeros(), &step, &mut one[i]);
                for k in 0..6 {
                    assert!(
                        got[i][k].to_bits() == want[k].to_bits()
                            || (got[i][k].is_nan() && want[k].is_nan()),
                        "lane {i} step {s}: {:?} vs {want:?}",
                        got[i]
                    );
                }
                assert_eq!(many[i], one[i], "lane {i} step {s}");
            }
        }
    }

    /// A straightforward evaluation of the first step from rest: eigenvectors of C, the
    /// library exp/ln, S0 = Σ_a τ̄_a/x_a N_a⊗N_a, S = (g_∞ + Σ b_i) S0 and
    /// σ = F S Fᵀ/J + p I.
    fn reference(m: &Viscoelastic<Ogden>, f: &Matrix3<f64>, step: &StepFactors) -> Matrix3<f64> {
        let o = m.base();
        let c = f.transpose() * f;
        let (x, n) = crate::material::tensor::sym_eigen3(&c);
        let j = f.determinant();
        let ln_j3 = j.ln() / 3.0;
        let ln_bar = [
            0.5 * x[0].ln() - ln_j3,
            0.5 * x[1].ln() - ln_j3,
            0.5 * x[2].ln() - ln_j3,
        ];
        let tau = o.principal_kirchhoff_iso(&ln_bar);
        let mut s0 = Matrix3::zeros();
        for a in 0..3 {
            let na = n.column(a);
            s0 += (tau[a] / x[a]) * na * na.transpose();
        }
        let factor = step.g_inf + step.gain[..step.n].iter().sum::<f64>();
        let p = 2.0 / o.d1() * (j - 1.0);
        f * (factor * s0) * f.transpose() / j + Matrix3::identity() * p
    }

    #[test]
    fn fast_stress_matches_a_straightforward_evaluation() {
        let mut rng = Rng(0x2545_F491_4F6C_DD1D);
        let mut worst: f64 = 0.0;
        for m in &materials() {
            let step = m.step_factors(1e-6);
            for s in 0..3000 {
                // Stretches 0.7 … 1.3: distinct, close, equal, nearly triple, nearly 1.
                let f = random_f(&mut rng, s % 5);
                let want = reference(m, &f, &step);
                let mut state = PointState::default();
                let got = crate::material::tensor::from_sym6(&m.cauchy_stress_sym6(
                    &f,
                    &Matrix3::zeros(),
                    &step,
                    &mut state,
                ));
                // Relative to the deviatoric and the volumetric scale of this point.
                let p = 2.0 / m.base().d1() * (f.determinant() - 1.0);
                let scale = (want - Matrix3::identity() * p).norm() + p.abs();
                let err = (got - want).norm() / scale;
                assert!(err < 1e-12, "kind {}: {err:e}\n{got}\n{want}", s % 5);
                worst = worst.max(err);
            }
        }
        assert!(worst > 0.0 && worst < 1e-12, "{worst:e}");
    }

    #[test]
    fn lanes_are_bit_identical_to_one_point_calls() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        for m in &materials() {
            check_lanes::<1>(m, &mut rng, 50);
            check_lanes::<2>(m, &mut rng, 200);
            check_lanes::<4>(m, &mut rng, 100);
        }
    }
}
