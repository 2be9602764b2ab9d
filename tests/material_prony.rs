//! Prony viscoelasticity (issue 4): step-strain relaxation against
//! g_R(t) = g_∞ + Σ g_i e^(−t/τ_i) for hold steps from dt ≪ τ to dt ≫ τ, exactness of the
//! recursive update for a linear ramp with any number of steps, stability for dt ≫ τ.

use headmodel::material::{
    Material, MaterialLibrary, MaterialSpec, PointState, Solid, SolidMaterial,
};
use nalgebra::{Matrix3, Vector3};

fn solid(key: &str) -> (Solid, MaterialSpec) {
    let lib = MaterialLibrary::builtin().unwrap();
    let Material::Solid(s) = lib.get(key).unwrap().clone() else {
        panic!("{key} is not a solid")
    };
    (s, lib.spec(key).unwrap().clone())
}

fn shear(g: f64) -> Matrix3<f64> {
    let mut f = Matrix3::identity();
    f[(0, 1)] = g;
    f
}

#[test]
fn step_strain_relaxation_matches_g_r_for_any_hold_step() {
    for key in [
        "brain_grey",
        "brain_white",
        "skin_soft_tissue",
        "muscle",
        "skull_table",
        "skull_diploe",
    ] {
        let (s, _) = solid(key);
        let prony = s.prony().unwrap().clone();
        let tmin = prony.tau.iter().copied().fold(f64::INFINITY, f64::min);
        let tmax = prony.tau.iter().copied().fold(0.0, f64::max);
        let f = shear(if key.starts_with("skull") { 1e-3 } else { 0.1 });
        let zero = Matrix3::zeros();
        for dt in [tmin / 100.0, tmin, tmax / 10.0, 10.0 * tmax, 1e3 * tmax] {
            let mut st = PointState::with_axis(Vector3::new(0.0, 0.0, 1.0)).unwrap();
            // Instantaneous step (Δt = 0), then hold with steps dt.
            let s0 = s.cauchy_stress(&f, &zero, &s.step_factors(0.0), &mut st);
            let step = s.step_factors(dt);
            for n in 1..=50 {
                let t = n as f64 * dt;
                let sig = s.cauchy_stress(&f, &zero, &step, &mut st);
                let g = prony.relaxation(t);
                assert!(sig.iter().all(|v| v.is_finite()));
                if let Solid::TransverselyIsotropic(ti) = &s {
                    // Reference frame: S = S_v + g_R S_d with the elastic part
                    // S_v = c (1ᵀ C ε)/(1ᵀ C 1), c = C 1 (local frame = global here: the
                    // axis is z and C_v is transversely isotropic); tr S stays (k_i = 0).
                    let pk2 = |m: &Matrix3<f64>| {
                        let fi = f.try_inverse().unwrap();
                        f.determinant() * fi * m * fi.transpose()
                    };
                    let (a, b) = (pk2(&sig), pk2(&s0));
                    let e = 0.5 * (f.transpose() * f - Matrix3::identity());
                    let eps = nalgebra::Vector6::new(
                        e[(0, 0)],
                        e[(1, 1)],
                        e[(2, 2)],
                        2.0 * e[(1, 2)],
                        2.0 * e[(0, 2)],
                        2.0 * e[(0, 1)],
                    );
                    let cm = ti.base().stiffness();
                    let c = cm * nalgebra::Vector6::new(1.0, 1.0, 1.0, 0.0, 0.0, 0.0);
                    let sv = cm * eps;
                    let v = c * ((sv[0] + sv[1] + sv[2]) / (c[0] + c[1] + c[2]));
                    let sv = Matrix3::new(v[0], v[5], v[4], v[5], v[1], v[3], v[4], v[3], v[2]);
                    assert!(
                        (a - sv - g * (b - sv)).norm() <= 1e-12 * (b - sv).norm(),
                        "{key} dt {dt} t {t}"
                    );
                    assert!((a.trace() - b.trace()).abs() <= 1e-12 * b.norm());
                } else {
                    // Isotropic: σ12 in simple shear is purely deviatoric.
                    let expect = g * s0[(0, 1)];
                    assert!(
                        (sig[(0, 1)] - expect).abs() <= 1e-12 * s0[(0, 1)].abs(),
                        "{key} dt {dt} t {t}: {} vs {expect}",
                        sig[(0, 1)]
                    );
                }
            }
        }
    }
}

#[test]
fn relaxed_deviatoric_stress_of_ogden_scales_by_g_r() {
    // A general fixed deformation: dev σ(t) = g_R(t) dev σ(0⁺), pressure unchanged.
    let (s, _) = solid("brain_grey");
    let prony = s.prony().unwrap().clone();
    let f = Matrix3::new(1.1, 0.05, 0.0, 0.02, 0.92, 0.03, 0.0, 0.01, 0.99);
    let mut st = PointState::default();
    let zero = Matrix3::zeros();
    let s0 = s.cauchy_stress(&f, &zero, &s.step_factors(0.0), &mut st);
    let dev = |m: &Matrix3<f64>| m - Matrix3::identity() * (m.trace() / 3.0);
    let dt = 1e-3;
    let step = s.step_factors(dt);
    for n in 1..=30 {
        let sig = s.cauchy_stress(&f, &zero, &step, &mut st);
        let g = prony.relaxation(n as f64 * dt);
        assert!((dev(&sig) - g * dev(&s0)).norm() < 1e-10 * dev(&s0).norm());
        assert!((sig.trace() - s0.trace()).abs() < 1e-9 * s0.trace().abs());
    }
}

#[test]
fn linear_ramp_is_integrated_exactly_with_any_step_count() {
    // Linear elastic disc + a Prony series: S12 = G γ(t) is linear in time for simple shear,
    // so the recursive update is exact; ramp to γ over T, the analytic response at T is
    // S12(T) = G γ/T [g_∞ T + Σ g_i τ_i (1 − e^(−T/τ_i))].
    let lib = MaterialLibrary::builtin().unwrap();
    let mut spec = lib.spec("disc").unwrap().clone();
    let prony = headmodel::material::PronySeries {
        g: vec![0.3, 0.5],
        tau: vec![0.01, 1e-4],
    };
    if let MaterialSpec::LinearElastic { prony: p, .. } = &mut spec {
        *p = prony.clone();
    }
    let Material::Solid(s) = spec.build("disc_visco").unwrap() else {
        panic!()
    };
    let gmod = 1e6 / (2.0 * 1.49);
    let gamma = 0.01;
    for t_end in [1e-6, 1e-4, 1e-2, 1.0] {
        let expect = gmod * gamma / t_end
            * (prony.g_infinity() * t_end
                + prony
                    .g
                    .iter()
                    .zip(&prony.tau)
                    .map(|(g, tau)| g * tau * (1.0 - (-t_end / tau).exp()))
                    .sum::<f64>());
        for steps in [1usize, 7, 200] {
            let dt = t_end / steps as f64;
            let step = s.step_factors(dt);
            let mut st = PointState::default();
            let mut sig = Matrix3::zeros();
            let mut f = Matrix3::identity();
            for n in 1..=steps {
                f = shear(gamma * n as f64 / steps as f64);
                sig = s.cauchy_stress(&f, &Matrix3::zeros(), &step, &mut st);
            }
            // Pull back to the 2nd Piola–Kirchhoff stress S = J F⁻¹ σ F⁻ᵀ.
            let finv = f.try_inverse().unwrap();
            let pk2 = f.determinant() * finv * sig * finv.transpose();
            assert!(
                (pk2[(0, 1)] - expect).abs() < 1e-9 * expect.abs(),
                "T {t_end} steps {steps}: {} vs {expect}",
                pk2[(0, 1)]
            );
        }
    }
}

#[test]
fn stable_for_steps_much_longer_than_tau() {
    // Oscillating shear with dt = 1000 s ≫ every τ_i: a_i ≈ 0 and b_i ≈ g_i τ_i/dt, so the
    // history is negligible and the stress is the fully relaxed one, g_∞ times the
    // instantaneous deviatoric stress (|error| ≤ Σ g_i τ_i/dt · |ΔS0| ≈ 2e-5 of the peak).
    let (s, _) = solid("brain_grey");
    let prony = s.prony().unwrap().clone();
    let step = s.step_factors(1000.0);
    let mut st = PointState::default();
    let zero = Matrix3::zeros();
    let mut st_e = PointState::default();
    let mut peak: f64 = 0.0;
    for n in 0..200 {
        let g = 0.3 * ((n as f64) * 0.7).sin();
        let sig = s.cauchy_stress(&shear(g), &zero, &step, &mut st)[(0, 1)];
        let inst = s.cauchy_stress(&shear(g), &zero, &s.step_factors(0.0), &mut st_e)[(0, 1)];
        peak = peak.max(inst.abs());
        assert!(sig.is_finite());
        assert!(
            (sig - prony.g_infinity() * inst).abs() <= 3e-5 * peak,
            "step {n}: {sig} vs {}",
            prony.g_infinity() * inst
        );
    }
}
