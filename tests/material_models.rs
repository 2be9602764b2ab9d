//! Verification of the constitutive models (issue 4): zero stress at rest, stress = dU/dF by
//! central finite differences, objectivity, closed-form uniaxial/shear/equibiaxial answers,
//! membrane plane stress against the 3-D model, HGO fibres in tension only, the gas law.

use headmodel::material::hgo::HgoMembrane;
use headmodel::material::membrane::OgdenMembrane;
use headmodel::material::ogden::Ogden;
use headmodel::material::viscoelastic::{ElasticBase, Viscoelastic};
use headmodel::material::{
    Material, MaterialLibrary, MaterialSpec, Membrane, MembraneMaterial, PointState, PronySeries,
    Solid, SolidMaterial,
};
use nalgebra::{Matrix2, Matrix3, Rotation3, Vector3};

fn lib() -> MaterialLibrary {
    MaterialLibrary::builtin().expect("embedded library loads")
}

fn stress_at_rest(m: &Solid, f: &Matrix3<f64>) -> Matrix3<f64> {
    let mut st = PointState::with_axis(Vector3::new(0.3, -0.4, 0.866)).unwrap();
    m.cauchy_stress(f, &Matrix3::zeros(), &m.step_factors(0.0), &mut st)
}

/// A general deformation with rotation, shear and a small volume change.
fn test_f(scale_j: f64) -> Matrix3<f64> {
    let u: Matrix3<f64> = Matrix3::new(1.12, 0.05, 0.02, 0.05, 0.93, -0.03, 0.02, -0.03, 0.98);
    let u = u / u.determinant().cbrt() * scale_j.cbrt();
    Rotation3::from_euler_angles(0.4, -0.2, 0.9).into_inner() * u
}

#[test]
fn zero_stress_at_identity_for_every_model() {
    let lib = lib();
    for key in lib.keys() {
        match lib.get(key).unwrap() {
            Material::Solid(s) => {
                let sig = stress_at_rest(s, &Matrix3::identity());
                assert!(sig.norm() < 1e-9, "{key}: σ(I) = {sig}");
            }
            Material::Membrane(m) => {
                let r = m.membrane_stress(&Matrix2::identity()).unwrap();
                assert!(r.stress.norm() < 1e-6, "{key}: {}", r.stress);
                assert!((r.thickness_stretch - 1.0).abs() < 1e-12, "{key}");
            }
        }
    }
}

/// First Piola–Kirchhoff P = J σ F⁻ᵀ against central differences of U(F).
fn check_fd<B: ElasticBase + Clone>(key: &str, base: &B, f: &Matrix3<f64>, axis: [f64; 3]) {
    let m = Viscoelastic::new(base.clone(), PronySeries::default());
    let mut st = PointState {
        axis,
        ..Default::default()
    };
    let sig = m.cauchy_stress(f, &Matrix3::zeros(), &m.step_factors(0.0), &mut st);
    let p = f.determinant() * sig * f.try_inverse().unwrap().transpose();
    let h = 1e-6;
    let mut p_fd = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            let mut fp = *f;
            fp[(i, j)] += h;
            let mut fm = *f;
            fm[(i, j)] -= h;
            p_fd[(i, j)] = (base.energy(&fp, &axis) - base.energy(&fm, &axis)) / (2.0 * h);
        }
    }
    let err = (p - p_fd).norm() / p.norm();
    assert!(
        err < 2e-6,
        "{key}: relative |P − P_fd| = {err:e}\nP {p}\nP_fd {p_fd}"
    );
}

#[test]
fn stress_is_the_derivative_of_the_energy() {
    let lib = lib();
    let axis = {
        let a = Vector3::new(0.2, 0.5, 0.84).normalize();
        [a.x, a.y, a.z]
    };
    for key in lib.keys() {
        let Material::Solid(s) = lib.get(key).unwrap() else {
            continue;
        };
        // Near-isochoric (the deviatoric part dominates) and with a volume change.
        for (jscale, f) in [(1.0 + 2e-5, test_f(1.0 + 2e-5)), (1.01, test_f(1.01))] {
            let _ = jscale;
            match s {
                Solid::Ogden(m) => check_fd(key, m.base(), &f, axis),
                Solid::NeoHookean(m) => check_fd(key, m.base(), &f, axis),
                Solid::LinearElastic(m) => check_fd(key, m.base(), &f, axis),
                Solid::TransverselyIsotropic(m) => check_fd(key, m.base(), &f, axis),
                Solid::IdealGas(_) => {}
            }
        }
    }
    // Large stretches with the paper's extreme exponents (α = −19.04 and 14.14, 21.28).
    let skin = Ogden::new("s", &[75.2e3, 511.87e3], &[-19.04, 14.14], 5.76e-8, 1200.0).unwrap();
    let f = Matrix3::new(1.25, 0.1, 0.0, 0.0, 0.85, 0.05, 0.0, 0.0, 0.95);
    check_fd("skin large", &skin, &f, [0.0, 0.0, 1.0]);
    let dura = Ogden::new("d", &[1.75e6], &[21.28], 2.28e-8, 1130.0).unwrap();
    check_fd("dura large", &dura, &f, [0.0, 0.0, 1.0]);
}

#[test]
fn inverted_elements_give_nan_and_keep_the_state() {
    let lib = lib();
    let inverted = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -0.5));
    for key in lib.keys() {
        let Material::Solid(s) = lib.get(key).unwrap() else {
            continue;
        };
        let mut st = PointState::default();
        let mut f = Matrix3::identity();
        f[(0, 1)] = 0.1;
        s.cauchy_stress(&f, &Matrix3::zeros(), &s.step_factors(1e-4), &mut st);
        let before = st;
        let sig = s.cauchy_stress(&inverted, &Matrix3::zeros(), &s.step_factors(1e-4), &mut st);
        assert!(sig.iter().all(|v| v.is_nan()), "{key}: {sig}");
        assert_eq!(st, before, "{key}");
    }
}

#[test]
fn repeated_principal_stretches_are_handled() {
    // Equibiaxial and uniaxial states (two equal eigenvalues), and near-equal ones: the stress
    // is finite, symmetric and continuous.
    let lib = lib();
    let Material::Solid(s) = lib.get("brain_grey").unwrap() else {
        panic!()
    };
    let base = stress_at_rest(
        s,
        &Matrix3::from_diagonal(&Vector3::new(1.1, 1.1, 1.0 / 1.21)),
    );
    for eps in [0.0, 1e-14, 1e-10, 1e-7] {
        let f = Matrix3::from_diagonal(&Vector3::new(1.1 + eps, 1.1, 1.0 / 1.21));
        let sig = stress_at_rest(s, &f);
        assert!((sig - sig.transpose()).norm() < 1e-9 * sig.norm());
        assert!(
            (sig - base).norm() <= 1e-6 * base.norm() + 2e10 * eps * base.norm(),
            "eps {eps}: {sig} vs {base}"
        );
    }
    // Equal in-plane stretches: σ11 = σ22 exactly, off-diagonals zero.
    assert!((base[(0, 0)] - base[(1, 1)]).abs() < 1e-9 * base.norm());
    assert!(base[(0, 1)].abs() < 1e-9 * base.norm());
}

#[test]
fn objectivity_rotated_history_gives_rotated_stress() {
    let lib = lib();
    let r = Rotation3::from_euler_angles(1.0, 0.5, -2.0).into_inner();
    for key in lib.keys() {
        let Material::Solid(s) = lib.get(key).unwrap() else {
            continue;
        };
        let dt = 1e-4;
        let step = s.step_factors(dt);
        let mut a = PointState::with_axis(Vector3::new(0.0, 0.6, 0.8)).unwrap();
        let mut b = a;
        for n in 1..=20 {
            let t = n as f64 * dt;
            let f = Matrix3::new(
                1.0 + 0.1 * t / 2e-3,
                0.05 * (t * 3e3).sin(),
                0.0,
                0.0,
                1.0,
                0.02,
                0.01,
                0.0,
                1.0 - 0.02 * t / 2e-3,
            );
            let l = Matrix3::new(3.0, 1.0, 0.0, 0.0, -1.0, 0.5, 0.0, 0.0, -2.0);
            let s1 = s.cauchy_stress(&f, &l, &step, &mut a);
            // Rotated motion: F' = R F, L' = R L Rᵀ (spin omitted, it does not enter dev D).
            let s2 = s.cauchy_stress(&(r * f), &(r * l * r.transpose()), &step, &mut b);
            let expect = r * s1 * r.transpose();
            assert!(
                (s2 - expect).norm() <= 1e-10 * s1.norm() + 1e-9,
                "{key} step {n}: {s2} vs {expect}"
            );
        }
    }
}

/// Incompressible Ogden uniaxial nominal stress P = Σ 2μ_i/α_i (λ^(α_i−1) − λ^(−α_i/2−1)).
fn ogden_uniaxial_closed_form(mu: &[f64], alpha: &[f64], lam: f64) -> f64 {
    mu.iter()
        .zip(alpha)
        .map(|(m, a)| 2.0 * m / a * (lam.powf(a - 1.0) - lam.powf(-a / 2.0 - 1.0)))
        .sum()
}

fn nearly_incompressible(key: &str) -> Material {
    let lib = lib();
    let mut spec = lib.spec(key).unwrap().clone();
    match &mut spec {
        MaterialSpec::Ogden { d1, prony, .. } | MaterialSpec::NeoHookean { d1, prony, .. } => {
            *d1 = 1e-14;
            *prony = PronySeries::default();
        }
        _ => panic!(),
    }
    spec.build(key).unwrap()
}

#[test]
fn uniaxial_ogden_and_neo_hookean_match_closed_form() {
    use headmodel::material::evaluate::{evaluate, TestKind};
    for key in ["brain_grey", "brain_white", "skin_soft_tissue", "muscle"] {
        let m = nearly_incompressible(key);
        let c = evaluate(&m, TestKind::Uniaxial, Some((0.7, 1.3)), None, 30, 0.0).unwrap();
        let (mu, alpha) = match lib().spec(key).unwrap() {
            MaterialSpec::Ogden { mu, alpha, .. } => (mu.clone(), alpha.clone()),
            _ => unreachable!(),
        };
        for r in &c.rows {
            let lam = r[1];
            let p = ogden_uniaxial_closed_form(&mu, &alpha, lam);
            let scale = mu.iter().sum::<f64>();
            assert!(
                (r[2] - p).abs() < 1e-5 * scale,
                "{key} λ {lam}: P {} vs closed form {p}",
                r[2]
            );
            // Lateral stretch of an incompressible, isotropic material.
            assert!((r[4] - lam.powf(-0.5)).abs() < 1e-8, "{key}: {}", r[4]);
        }
        assert!(c.rows.len() >= 59);
    }
    // Neo-Hookean: P = 2 C10 (λ − λ⁻²).
    let m = nearly_incompressible("csf");
    let c = evaluate(&m, TestKind::Uniaxial, Some((0.6, 1.5)), None, 20, 0.0).unwrap();
    for r in &c.rows {
        let lam = r[1];
        let p = 2.0 * 11.27e3 * (lam - lam.powi(-2));
        assert!(
            (r[2] - p).abs() < 1e-5 * 22.54e3,
            "λ {lam}: {} vs {p}",
            r[2]
        );
    }
}

#[test]
fn simple_shear_neo_hookean_closed_form() {
    // F = I + γ e1⊗e2, J = 1: σ12 = 2C10 γ, σ11 = 4C10 γ²/3, σ22 = σ33 = −2C10 γ²/3.
    let lib = lib();
    let Material::Solid(s) = lib.get("csf").unwrap() else {
        panic!()
    };
    let c10 = 11.27e3;
    for g in [-0.8, -0.1, 0.05, 0.5, 1.2] {
        let mut f = Matrix3::identity();
        f[(0, 1)] = g;
        let sig = stress_at_rest(s, &f);
        let tol = 1e-9 * c10;
        assert!((sig[(0, 1)] - 2.0 * c10 * g).abs() < tol, "{sig}");
        assert!((sig[(0, 0)] - 4.0 * c10 * g * g / 3.0).abs() < tol);
        assert!((sig[(1, 1)] + 2.0 * c10 * g * g / 3.0).abs() < tol);
        assert!((sig[(2, 2)] + 2.0 * c10 * g * g / 3.0).abs() < tol);
    }
}

#[test]
fn simple_shear_ogden_closed_form() {
    // Simple shear, J = 1: principal stretches λ1,2 = √(1 + γ²/4) ± γ/2, λ3 = 1, and
    // σ12 = (τ1 − τ2) sin 2θ / 2 with tan 2θ = 2/γ; for an incompressible Ogden solid
    // σ12 = Σ 2μ_i/α_i (λ1^α_i − λ2^α_i)/(λ1 + λ2) (since sin 2θ = 2/(λ1 + λ2)).
    let m = nearly_incompressible("brain_grey");
    let Material::Solid(s) = &m else { panic!() };
    let (mu, alpha) = ([77.27e3, 12.47e3], [5.67, 4.56]);
    for g in [0.1, 0.4, 1.0] {
        let mut f = Matrix3::identity();
        f[(0, 1)] = g;
        let sig = stress_at_rest(s, &f);
        let l1 = (1.0 + g * g / 4.0f64).sqrt() + g / 2.0;
        let l2 = 1.0 / l1;
        let expect: f64 = mu
            .iter()
            .zip(alpha)
            .map(|(m, a)| 2.0 * m / a * (l1.powf(a) - l2.powf(a)) / (l1 + l2))
            .sum();
        assert!(
            (sig[(0, 1)] - expect).abs() < 1e-8 * expect.abs(),
            "{} vs {expect}",
            sig[(0, 1)]
        );
    }
}

#[test]
fn ogden_membrane_is_plane_stress_of_the_3d_model() {
    let lib = lib();
    let Material::Membrane(Membrane::Ogden(mem)) = lib.get("membrane").unwrap() else {
        panic!()
    };
    let base = mem.ogden();
    for f2 in [
        Matrix2::new(1.05, 0.02, -0.01, 0.98),
        Matrix2::new(1.02, 0.0, 0.0, 1.02),
        Matrix2::new(0.97, 0.03, 0.0, 1.01),
    ] {
        let r = mem.membrane_stress(&f2).unwrap();
        let l3 = r.thickness_stretch;
        let f3 = Matrix3::new(
            f2[(0, 0)],
            f2[(0, 1)],
            0.0,
            f2[(1, 0)],
            f2[(1, 1)],
            0.0,
            0.0,
            0.0,
            l3,
        );
        let v = Viscoelastic::new(base.clone(), PronySeries::default());
        let mut st = PointState::default();
        let sig = v.cauchy_stress(&f3, &Matrix3::zeros(), &v.step_factors(0.0), &mut st);
        let scale = sig.norm().max(1.0);
        assert!(
            sig[(2, 2)].abs() < 1e-6 * scale,
            "σ33 = {} (scale {scale})",
            sig[(2, 2)]
        );
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    (sig[(i, j)] - r.stress[(i, j)]).abs() < 1e-6 * scale,
                    "{i}{j}: {} vs {}",
                    sig[(i, j)],
                    r.stress[(i, j)]
                );
            }
        }
    }
    // Equibiaxial, nearly incompressible: σ = Σ 2μ_i/α_i (λ^α_i − λ^(−2α_i)), λ3 = λ⁻².
    let stiff = OgdenMembrane::new(Ogden::new("m", &[1.75e6], &[21.28], 1e-13, 1130.0).unwrap());
    for lam in [0.98, 1.01, 1.04] {
        let r = stiff
            .membrane_stress(&Matrix2::new(lam, 0.0, 0.0, lam))
            .unwrap();
        let expect = 2.0 * 1.75e6 / 21.28 * (lam.powf(21.28) - lam.powf(-2.0 * 21.28));
        assert!(
            (r.stress[(0, 0)] - expect).abs() < 1e-5 * expect.abs(),
            "{} vs {expect}",
            r.stress[(0, 0)]
        );
        assert!((r.thickness_stretch - lam.powi(-2)).abs() < 1e-7);
    }
}

#[test]
fn hgo_stress_derivative_and_tension_only_fibres() {
    let m = HgoMembrane::new("v", 7.64e3, 996.6e3, 524.6, 0.0, 1e-6, 1000.0, 30.0).unwrap();
    // S = 2 ∂U/∂C by central differences, with fibres active.
    let f = Matrix3::new(1.08, 0.03, 0.0, 0.01, 1.04, 0.0, 0.0, 0.0, 0.9);
    let c = f.transpose() * f;
    let s = m.pk2(&c);
    assert!(m.fibre_strain(&c).iter().all(|&e| e > 0.0));
    let h = 1e-7;
    for i in 0..3 {
        for j in 0..3 {
            let mut d = Matrix3::zeros();
            d[(i, j)] += 0.5 * h;
            d[(j, i)] += 0.5 * h;
            let fd = 2.0 * (m.energy(&(c + d)) - m.energy(&(c - d))) / (2.0 * h);
            assert!(
                (s[(i, j)] - fd).abs() < 1e-5 * s.norm(),
                "S{i}{j} {} vs {fd}",
                s[(i, j)]
            );
        }
    }
    // Tension only: compare with the fibre-free matrix (k1 = 0).
    let matrix = HgoMembrane::new("v", 7.64e3, 0.0, 524.6, 0.0, 1e-6, 1000.0, 30.0).unwrap();
    // Stretch along axis 1 (both fibres at ±30° are stretched): fibres stiffen.
    let ft = Matrix2::new(1.1, 0.0, 0.0, 1.0);
    let with = m.membrane_stress(&ft).unwrap().stress[(0, 0)];
    let without = matrix.membrane_stress(&ft).unwrap().stress[(0, 0)];
    assert!(with > 2.0 * without && without > 0.0, "{with} vs {without}");
    // Compression along axis 1 (both fibres shorten): identical to the matrix.
    let fc = Matrix2::new(0.9, 0.0, 0.0, 1.0);
    let with = m.membrane_stress(&fc).unwrap();
    let without = matrix.membrane_stress(&fc).unwrap();
    assert!((with.stress - without.stress).norm() < 1e-9 * without.stress.norm());
    assert!(with.stress[(0, 0)] < 0.0);
    // Plane stress: the 3-D stress at C = diag(C_m, λ3²) has S33 = 0 and the same in-plane
    // Cauchy stress; the analytic dτ33/d ln λ3 matches a central difference.
    for (mm, f2) in [
        (&m, Matrix2::new(1.1, 0.05, 0.0, 1.02)),
        (&m, Matrix2::new(0.95, 0.02, 0.01, 1.03)),
        (&matrix, Matrix2::new(1.1, 0.05, 0.0, 1.02)),
    ] {
        let r = mm.membrane_stress(&f2).unwrap();
        let l3 = r.thickness_stretch;
        let f3 = Matrix3::new(
            f2[(0, 0)],
            f2[(0, 1)],
            0.0,
            f2[(1, 0)],
            f2[(1, 1)],
            0.0,
            0.0,
            0.0,
            l3,
        );
        let s3 = mm.pk2(&(f3.transpose() * f3));
        let sig = f3 * s3 * f3.transpose() / f3.determinant();
        assert!(sig[(2, 2)].abs() < 1e-8 * sig.norm(), "{sig}");
        for i in 0..2 {
            for j in 0..2 {
                assert!((sig[(i, j)] - r.stress[(i, j)]).abs() < 1e-9 * sig.norm());
            }
        }
        let cm = f2.transpose() * f2;
        let i4 = [0, 1].map(|k| {
            let a = mm.fibres()[k].fixed_rows::<2>(0).into_owned();
            a.dot(&(cm * a))
        });
        let x = 0.03;
        let h = 1e-6;
        let (_, d) = mm.tau33(x, f2.determinant(), cm.trace(), &i4);
        let fd = (mm.tau33(x + h, f2.determinant(), cm.trace(), &i4).0
            - mm.tau33(x - h, f2.determinant(), cm.trace(), &i4).0)
            / (2.0 * h);
        assert!((d - fd).abs() < 1e-6 * d.abs(), "{d} vs {fd}");
        // τ33 agrees with λ3² S33 of the 3-D model.
        let l3 = f64::exp(x);
        let f3 = Matrix3::new(
            f2[(0, 0)],
            f2[(0, 1)],
            0.0,
            f2[(1, 0)],
            f2[(1, 1)],
            0.0,
            0.0,
            0.0,
            l3,
        );
        let s33 = mm.pk2(&(f3.transpose() * f3))[(2, 2)];
        let t = mm.tau33(x, f2.determinant(), cm.trace(), &i4).0;
        assert!(
            (t - l3 * l3 * s33).abs() < 1e-9 * t.abs().max(1.0),
            "{t} vs {}",
            l3 * l3 * s33
        );
    }
    // Table entry (κ = 0.3333): zero at rest, plane stress holds, stiffer in tension.
    let lib = lib();
    let Material::Membrane(t) = lib.get("bridging_vein").unwrap() else {
        panic!()
    };
    let r = t
        .membrane_stress(&Matrix2::new(1.1, 0.0, 0.0, 1.0))
        .unwrap();
    assert!(r.stress[(0, 0)] > 0.0 && r.thickness_stretch < 1.0);
}

#[test]
fn ideal_gas_law_and_viscosity() {
    let lib = lib();
    let Material::Solid(Solid::IdealGas(g)) = lib.get("air").unwrap() else {
        panic!()
    };
    let (rho0, r, t) = (1.2541, 287.058, 310.0);
    let p_ref = rho0 * r * t;
    assert!((g.reference_pressure() - p_ref).abs() < 1e-9 * p_ref);
    for j in [0.5, 0.9, 1.0, 1.2, 2.0] {
        // Gas law p = ρ R T with ρ = ρ0/J.
        let p = rho0 / j * r * t;
        assert!((g.absolute_pressure(j) - p).abs() < 1e-9 * p);
        let f = Matrix3::identity() * j.cbrt();
        let mut st = PointState::default();
        let sig = g.cauchy_stress(&f, &Matrix3::zeros(), &g.step_factors(0.0), &mut st);
        let expect = -(p - p_ref);
        for k in 0..3 {
            assert!((sig[(k, k)] - expect).abs() < 1e-9 * p_ref);
        }
    }
    // Newtonian viscous stress: simple shear rate γ̇ gives σ12 = η γ̇, no normal stress.
    let mut l = Matrix3::zeros();
    l[(0, 1)] = 1000.0;
    let mut st = PointState::default();
    let sig = g.cauchy_stress(&Matrix3::identity(), &l, &g.step_factors(0.0), &mut st);
    assert!((sig[(0, 1)] - 1.78e-5 * 1000.0).abs() < 1e-15);
    assert!(sig[(0, 0)].abs() < 1e-15);
    // Wave speed sqrt(p_ref/ρ0) (isothermal).
    assert!((g.wave_speed() - (p_ref / rho0).sqrt()).abs() < 1e-9);
}

#[test]
fn wave_speeds() {
    let lib = lib();
    // Isotropic linear: c = sqrt((K + 4G/3)/ρ).
    let (e, nu, rho): (f64, f64, f64) = (1e6, 0.49, 549.0);
    let k = e / (3.0 * (1.0 - 2.0 * nu));
    let g = e / (2.0 * (1.0 + nu));
    let c = ((k + 4.0 * g / 3.0) / rho).sqrt();
    assert!((lib.get("disc").unwrap().wave_speed() - c).abs() < 1e-9 * c);
    // Ogden brain: K = 2/D1, G = Σμ.
    let c = ((2.0 / 9.13e-10 + 4.0 * (77.27e3 + 12.47e3) / 3.0) / 1040.0f64).sqrt();
    assert!((lib.get("brain_grey").unwrap().wave_speed() - c).abs() < 1e-9 * c);
    // TI: at least the speeds along the axis and in the plane of isotropy.
    for key in ["skull_table", "skull_diploe", "mandible", "vertebra"] {
        let Material::Solid(Solid::TransverselyIsotropic(m)) = lib.get(key).unwrap() else {
            panic!()
        };
        let st = m.base().stiffness();
        let rho = m.density();
        let lower = (st[(0, 0)].max(st[(2, 2)]) / rho).sqrt();
        let w = m.wave_speed();
        assert!(
            w >= lower * (1.0 - 1e-12) && w < 1.2 * lower,
            "{key}: {w} vs {lower}"
        );
    }
}

#[test]
fn transverse_isotropy_about_the_axis() {
    // Rotating the deformation about the symmetry axis rotates the stress (the completion
    // of the local frame is immaterial); a small strain along the axis gives σ_aa ≈ C33 ε.
    let lib = lib();
    let Material::Solid(s) = lib.get("mandible").unwrap() else {
        panic!()
    };
    let a = Vector3::new(0.3, -0.5, 0.81).normalize();
    let q = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a), 0.77).into_inner();
    let f = Matrix3::new(
        1.001, 0.0005, 0.0, 0.0002, 0.999, 0.0003, 0.0, 0.0001, 1.0004,
    );
    let step = s.step_factors(0.0);
    let mut st = PointState::with_axis(a).unwrap();
    let s1 = s.cauchy_stress(&f, &Matrix3::zeros(), &step, &mut st);
    let mut st = PointState::with_axis(a).unwrap();
    let s2 = s.cauchy_stress(&(q * f * q.transpose()), &Matrix3::zeros(), &step, &mut st);
    assert!((s2 - q * s1 * q.transpose()).norm() < 1e-9 * s1.norm());
    let eps = 1e-6;
    let f = Matrix3::identity() + eps * a * a.transpose();
    let mut st = PointState::with_axis(a).unwrap();
    let sig = s.cauchy_stress(&f, &Matrix3::zeros(), &step, &mut st);
    let Solid::TransverselyIsotropic(m) = s else {
        panic!()
    };
    let c33 = m.base().stiffness()[(2, 2)];
    let saa = a.dot(&(sig * a));
    assert!(
        (saa - c33 * eps).abs() < 1e-5 * c33 * eps,
        "{saa} vs {}",
        c33 * eps
    );
}
