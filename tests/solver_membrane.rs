//! Membrane shells in the explicit solver: patch test, uniaxial and equibiaxial stretch
//! against the Ogden membrane directly, objectivity, the transverse vibration of a
//! pre-stretched square membrane on a rigid frame (analytic frequency), energy
//! conservation against the material's own strain energy, determinism across thread
//! counts, snapshot/resume, typed failures, and the conversion from a mesher mesh.

mod solver_common;

use headmodel::anatomy::StructureTable;
use headmodel::material::{Material, MaterialLibrary, Membrane, MembraneMaterial};
use headmodel::mesh::{build_mesh, FaceNodes, MeshOptions};
use headmodel::solver::{
    block, from_mesh, from_mesh_with, ConversionOptions, MassScaling, Membranes, Mesh, Model,
    SolverConfig, SolverError, SolverState, VelocityConstraint,
};
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Rotation3, Vector3};
use solver_common::*;

fn dura() -> Membrane {
    match MaterialLibrary::default().get("membrane").unwrap() {
        Material::Membrane(m) => m.clone(),
        Material::Solid(_) => panic!("membrane is a membrane material"),
    }
}

/// A planar n×n grid of side `a` (m) in the plane spanned by the columns of `frame`,
/// interior nodes moved randomly by up to `jitter` × the cell size; quads, or triangles
/// (each cell split along alternating diagonals). Returns nodes and shells.
fn grid(
    n: usize,
    a: f64,
    frame: &Matrix3x2<f64>,
    jitter: f64,
    tri: bool,
) -> (Vec<[f64; 3]>, Vec<FaceNodes>) {
    let h = a / n as f64;
    let mut r = Lcg(7);
    let mut nodes = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (mut p, mut q) = (i as f64 * h, j as f64 * h);
            if i > 0 && i < n && j > 0 && j < n {
                p += jitter * h * r.next();
                q += jitter * h * r.next();
            }
            let x = frame * nalgebra::Vector2::new(p, q);
            nodes.push([x.x, x.y, x.z]);
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut shells = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let c = [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)];
            if tri {
                if (i + j) % 2 == 0 {
                    shells.push(FaceNodes::Tri([c[0], c[1], c[2]]));
                    shells.push(FaceNodes::Tri([c[0], c[2], c[3]]));
                } else {
                    shells.push(FaceNodes::Tri([c[0], c[1], c[3]]));
                    shells.push(FaceNodes::Tri([c[1], c[2], c[3]]));
                }
            } else {
                shells.push(FaceNodes::Quad(c));
            }
        }
    }
    (nodes, shells)
}

fn membranes(shells: Vec<FaceNodes>, t0: f64) -> Membranes {
    let n = shells.len();
    Membranes {
        shells,
        material: vec![0; n],
        thickness: vec![t0; n],
        structure: vec![0; n],
        structure_keys: vec!["dura_mater".into()],
        materials: vec![dura()],
        material_keys: vec!["membrane".into()],
    }
}

fn membrane_model(nodes: Vec<[f64; 3]>, shells: Vec<FaceNodes>, config: SolverConfig) -> Model {
    let mesh = Mesh {
        nodes,
        ..Mesh::default()
    };
    Model::with_membranes(mesh, Vec::new(), membranes(shells, 1e-3), config).unwrap()
}

/// A tilted plane: the first two columns of a rotation.
fn tilted() -> Matrix3x2<f64> {
    let r = Rotation3::from_euler_angles(0.4, -0.3, 1.2);
    Matrix3x2::from_columns(&[r * Vector3::x(), r * Vector3::y()])
}

/// Displacements of the in-plane affine map (p, q) → H (p, q) in the plane `e`.
fn affine(nodes: &[[f64; 3]], e: &Matrix3x2<f64>, h: &Matrix2<f64>) -> Vec<[f64; 3]> {
    nodes
        .iter()
        .map(|x| {
            let pq = e.transpose() * Vector3::from(*x);
            let y = e * (h * pq);
            [y.x - x[0], y.y - x[1], y.z - x[2]]
        })
        .collect()
}

fn boundary(n: usize, node: usize) -> bool {
    let (i, j) = (node % (n + 1), node / (n + 1));
    i == 0 || j == 0 || i == n || j == n
}

/// Patch test: a uniform in-plane stretch with shear of an irregular patch (triangles and
/// quads, in a tilted plane) gives in every shell the material's plane-stress answer
/// σ = E σ_m(H) Eᵀ and the thickness stretch λ3 of OgdenMembrane at F = H, and zero
/// internal force at every interior node.
#[test]
fn patch_test_uniform_stress_and_zero_interior_forces() {
    let e = tilted();
    let h = Matrix2::new(1.04, 0.012, 0.018, 0.985);
    let ms = dura().membrane_stress(&h).unwrap();
    let want = e * ms.stress * e.transpose();
    let n = 6;
    for tri in [false, true] {
        let (nodes, shells) = grid(n, 0.03, &e, 0.3, tri);
        let ns = shells.len();
        let model = membrane_model(nodes.clone(), shells, SolverConfig::default());
        let mut state = model.initial_state();
        state.displacement = affine(&nodes, &e, &h);
        let mut scratch = model.scratch();
        model.internal_forces(&mut state, &mut scratch).unwrap();
        let smax = want.abs().max();
        for s in 0..ns {
            let got = scratch.shell_stress(s);
            let w = [
                want[(0, 0)],
                want[(1, 1)],
                want[(2, 2)],
                want[(1, 2)],
                want[(0, 2)],
                want[(0, 1)],
            ];
            for k in 0..6 {
                assert!(
                    (got[k] - w[k]).abs() < 1e-9 * smax,
                    "tri {tri} shell {s} component {k}: {} vs {}",
                    got[k],
                    w[k]
                );
            }
            for l in state.shell_thickness_stretch[s] {
                assert!((l - ms.thickness_stretch).abs() < 1e-12);
            }
        }
        let f = scratch.internal();
        let fmax = f.iter().flatten().fold(0.0f64, |a, &b| a.max(b.abs()));
        assert!(fmax > 0.0);
        for (i, fi) in f.iter().enumerate() {
            if !boundary(n, i) {
                let m = fi.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
                assert!(m < 1e-10 * fmax, "tri {tri} interior node {i}: {fi:?}");
            }
        }
    }
}

/// Uniaxial (lateral stretch λ2 free, found with σ22 = 0 from OgdenMembrane) and
/// equibiaxial stretch of a rectangle W × W: the shells' σ11 and σ22 are the material's,
/// and the edge x = λW carries the resultant t0 λ3 (λ2 W) σ11 (stress × current thickness ×
/// current width), equal and opposite to the edge x = 0.
#[test]
fn uniaxial_and_equibiaxial_stretch_against_the_material() {
    let mat = dura();
    let lam = 1.04;
    // σ22(λ, λ2) = 0 by bisection on λ2.
    let (mut lo, mut hi) = (0.8, 1.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        let s22 = mat
            .membrane_stress(&Matrix2::new(lam, 0.0, 0.0, mid))
            .unwrap()
            .stress[(1, 1)];
        if s22 > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let lam2 = 0.5 * (lo + hi);
    let e = Matrix3x2::from_columns(&[Vector3::x(), Vector3::y()]);
    let (n, w) = (4, 0.02);
    for tri in [false, true] {
        for (l1, l2) in [(lam, lam2), (lam, lam)] {
            let ms = mat
                .membrane_stress(&Matrix2::new(l1, 0.0, 0.0, l2))
                .unwrap();
            let (nodes, shells) = grid(n, w, &e, 0.0, tri);
            let ns = shells.len();
            let model = membrane_model(nodes.clone(), shells, SolverConfig::default());
            let mut state = model.initial_state();
            state.displacement = affine(&nodes, &e, &Matrix2::new(l1, 0.0, 0.0, l2));
            let mut scratch = model.scratch();
            model.internal_forces(&mut state, &mut scratch).unwrap();
            let s11 = ms.stress[(0, 0)];
            for s in 0..ns {
                let got = scratch.shell_stress(s);
                assert!((got[0] / s11 - 1.0).abs() < 1e-10);
                assert!((got[1] - ms.stress[(1, 1)]).abs() < 1e-9 * s11);
            }
            if l2 == lam2 {
                assert!(ms.stress[(1, 1)].abs() < 1e-9 * s11, "uniaxial σ22 = 0");
            } else {
                assert!((ms.stress[(1, 1)] / s11 - 1.0).abs() < 1e-12, "equibiaxial");
            }
            let resultant = 1e-3 * ms.thickness_stretch * l2 * w * s11;
            let (mut right, mut left) = (0.0, 0.0);
            for (i, f) in scratch.internal().iter().enumerate() {
                if i % (n + 1) == n {
                    right += f[0];
                } else if i % (n + 1) == 0 {
                    left += f[0];
                }
            }
            // The internal forces equal the external ones that hold the stretch
            // (m a = f_ext − f_int = 0): +resultant on x = λW, −resultant on x = 0.
            assert!(
                (right / resultant - 1.0).abs() < 1e-10,
                "{right} vs {resultant}"
            );
            assert!((-left / resultant - 1.0).abs() < 1e-10);
        }
    }
}

/// Objectivity: a rigid rotation Q of a stretched irregular patch rotates the internal
/// forces (f → Q f) and the stresses (σ → Q σ Qᵀ), and a rotation alone gives no force.
#[test]
fn rigid_rotation_gives_no_stress() {
    let e = tilted();
    let q = Rotation3::from_euler_angles(2.1, 0.9, -0.6).into_inner();
    for tri in [false, true] {
        let (nodes, shells) = grid(4, 0.02, &e, 0.3, tri);
        let ns = shells.len();
        let model = membrane_model(nodes.clone(), shells, SolverConfig::default());
        let mut scratch = model.scratch();
        let run = |u: Vec<[f64; 3]>, scratch: &mut headmodel::solver::Scratch| {
            let mut state = model.initial_state();
            state.displacement = u;
            model.internal_forces(&mut state, scratch).unwrap();
        };
        let rot = |x: &[f64; 3], y: [f64; 3]| {
            let r = q * Vector3::from(y);
            [r.x - x[0], r.y - x[1], r.z - x[2]]
        };
        // Rotation alone.
        run(nodes.iter().map(|x| rot(x, *x)).collect(), &mut scratch);
        let fmax = scratch
            .internal()
            .iter()
            .flatten()
            .fold(0.0f64, |a, &b| a.max(b.abs()));
        assert!(fmax < 1e-10, "rotation gave forces up to {fmax} N");
        // Stretch, then stretch and rotation.
        let h = Matrix2::new(1.03, 0.01, 0.0, 1.01);
        let u = affine(&nodes, &e, &h);
        run(u.clone(), &mut scratch);
        let f0 = scratch.internal().to_vec();
        let s0: Vec<_> = (0..ns).map(|s| scratch.shell_stress(s)).collect();
        let ur: Vec<[f64; 3]> = nodes
            .iter()
            .zip(&u)
            .map(|(x, d)| rot(x, [x[0] + d[0], x[1] + d[1], x[2] + d[2]]))
            .collect();
        run(ur, &mut scratch);
        let f0max = f0.iter().flatten().fold(0.0f64, |a, &b| a.max(b.abs()));
        for (a, b) in f0.iter().zip(scratch.internal()) {
            let qa = q * Vector3::from(*a);
            assert!((qa - Vector3::from(*b)).amax() < 1e-10 * f0max);
        }
        let sym = |v: [f64; 6]| Matrix3::new(v[0], v[5], v[4], v[5], v[1], v[3], v[4], v[3], v[2]);
        for (s, s0s) in s0.iter().enumerate() {
            let want = q * sym(*s0s) * q.transpose();
            let got = sym(scratch.shell_stress(s));
            assert!((want - got).amax() < 1e-9 * want.amax());
        }
    }
}

/// The Ogden membrane's strain energy per reference volume at principal stretches
/// (λ1, λ2, λ3) (J/m³): Σ 2μ/α² (Σ λ̄^α − 3) + (J − 1)²/D1.
fn ogden_energy(l: [f64; 3]) -> f64 {
    let Membrane::Ogden(m) = dura() else {
        panic!("the dura is an Ogden membrane")
    };
    let o = m.ogden();
    let lnj = l.iter().map(|x| x.ln()).sum::<f64>();
    let lb = l.map(|x| x.ln() - lnj / 3.0);
    o.energy_iso(&lb) + (lnj.exp() - 1.0).powi(2) / o.d1()
}

/// Strain energy Σ t0 A0 W of a triangle mesh at displacement `u` (J), with the in-plane
/// stretches from the metric G⁻¹g of the edges and λ3 from the state.
fn triangle_energy(nodes: &[[f64; 3]], shells: &[FaceNodes], state: &SolverState, t0: f64) -> f64 {
    let mut total = 0.0;
    for (s, sh) in shells.iter().enumerate() {
        let c = sh.tri().unwrap().map(|i| i as usize);
        let xr = c.map(|i| Vector3::from(nodes[i]));
        let xc = c.map(|i| Vector3::from(nodes[i]) + Vector3::from(state.displacement[i]));
        let (d1, d2) = (xr[1] - xr[0], xr[2] - xr[0]);
        let (e1, e2) = (xc[1] - xc[0], xc[2] - xc[0]);
        let gm = Matrix2::new(d1.dot(&d1), d1.dot(&d2), d1.dot(&d2), d2.dot(&d2));
        let gc = Matrix2::new(e1.dot(&e1), e1.dot(&e2), e1.dot(&e2), e2.dot(&e2));
        let a0 = 0.5 * d1.cross(&d2).norm();
        let m = gm.try_inverse().unwrap() * gc;
        // Eigenvalues of G⁻¹g (real, positive): λ1², λ2².
        let (tr, det) = (m.trace(), m.determinant());
        let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
        let (q1, q2) = (0.5 * tr + disc, 0.5 * tr - disc);
        let l3 = state.shell_thickness_stretch[s][0];
        total += t0 * a0 * ogden_energy([q1.sqrt(), q2.sqrt(), l3]);
    }
    total
}

/// A square membrane of side a0 pre-stretched equibiaxially by λ and held on a rigid
/// frame vibrates in its (1,1) mode at ω = π √2 c / (λ a0), c² = T/ρ_s with the tension
/// T = σ t0 λ3 (per current length) and the mass ρ t0 / λ² per current area:
/// c² = σ λ3 λ² / ρ (σ, λ3 from OgdenMembrane at F = λ I). The discrete frequency is
/// within 1 % (quads and triangles, 16 × 16 cells). Energy: K + U (U the material's strain
/// energy of the shells, computed here independently) stays within 1 % of the vibration
/// energy (both at t_n: K from the mean of the half-step velocities), and the solver's
/// internal work W_int equals U − U0 (at t_n + Δt/2) to the same accuracy.
#[test]
fn prestretched_square_membrane_vibrates_at_the_analytic_frequency() {
    let mat = dura();
    let (a0, t0, lam, n) = (0.02, 1e-3, 1.03, 16);
    let ms = mat
        .membrane_stress(&Matrix2::new(lam, 0.0, 0.0, lam))
        .unwrap();
    let sigma = ms.stress[(0, 0)];
    let c = (sigma * ms.thickness_stretch * lam * lam / mat.density()).sqrt();
    let omega = std::f64::consts::PI * 2f64.sqrt() * c / (lam * a0);
    let e = Matrix3x2::from_columns(&[Vector3::x(), Vector3::y()]);
    for tri in [false, true] {
        let (nodes, shells) = grid(n, a0, &e, 0.0, tri);
        let frame: Vec<u32> = (0..nodes.len())
            .filter(|&i| boundary(n, i))
            .map(|i| i as u32)
            .collect();
        // Safety 0.8 on the step of the unstretched state: the pre-stretched dura's wave
        // speed is ≈ 1.06 times its initial one (checked below).
        let config = SolverConfig {
            safety: 0.8,
            constraints: vec![VelocityConstraint::fixed(frame)],
            ..SolverConfig::default()
        };
        let model = membrane_model(nodes.clone(), shells.clone(), config);
        let mut state = model.initial_state();
        state.displacement = affine(&nodes, &e, &Matrix2::new(lam, 0.0, 0.0, lam));
        // The stable step of the pre-stretched state (the dura stiffens with stretch).
        let (stable, _, _) = model.stable_time_step(&state.displacement);
        // Stretched: L grows by λ, c by sqrt((M1 + σ1)/(4μ)) of the incompressible Ogden
        // membrane (M1 + σ1 = 2μ(λ^α + λ^−2α) + (2μ/α)(λ^α − λ^−2α)), ≈ 1.057 at λ = 1.03.
        let (rest, _, _) = model.stable_time_step(&vec![[0.0; 3]; nodes.len()]);
        let al: f64 = 21.28;
        let (p, q) = (lam.powf(al), lam.powf(-2.0 * al));
        let c_ratio = ((2.0 * (p + q) + 2.0 / al * (p - q)) / 4.0).sqrt();
        assert!(model.dt() <= stable, "{} vs {stable}", model.dt());
        assert!(
            (stable / rest / (lam / c_ratio) - 1.0).abs() < 0.02,
            "{stable} vs {rest}: ratio {} against {}",
            stable / rest,
            lam / c_ratio
        );
        // Initial transverse velocity in the (1,1) mode, amplitude v0/ω ≈ a0/1000.
        let v0 = 1e-3 * a0 * omega;
        let pi = std::f64::consts::PI;
        for (v, x) in state.velocity.iter_mut().zip(&nodes) {
            v[2] = v0 * (pi * x[0] / a0).sin() * (pi * x[1] / a0).sin();
        }
        let centre = (n / 2) * (n + 1) + n / 2;
        let mut scratch = model.scratch();
        let steps = (2.6 * 2.0 * pi / omega / model.dt()).ceil() as u64;
        let mut zc = Vec::new();
        let mut prev = 0.0;
        let mut t_prev = 0.0;
        let u0 = if tri {
            // Strain energy of the pre-stretch: needs the thickness stretches of a force
            // evaluation at the pre-stretched state.
            let mut s = state.clone();
            model.internal_forces(&mut s, &mut scratch).unwrap();
            triangle_energy(&nodes, &shells, &s, t0)
        } else {
            0.0
        };
        let k0 = state
            .velocity
            .iter()
            .zip(model.mass())
            .map(|(v, m)| 0.5 * m * v[2] * v[2])
            .sum::<f64>();
        let mut max_drift: f64 = 0.0;
        let mut max_work_gap: f64 = 0.0;
        for _ in 0..steps {
            // Every 10 steps, the energy at t_n: the state before the step gives u^n and
            // v^{n−1/2}; after it, v^{n+1/2}, λ3 at u^n, and W_int up to t_n.
            let before = (tri && state.step % 10 == 0 && state.step > 0).then(|| state.clone());
            model.run(&mut state, &mut scratch, 1, |_, _| {}).unwrap();
            let t = state.time();
            let z = state.displacement[centre][2];
            if state.step > 1 && prev > 0.0 && z <= 0.0 || prev < 0.0 && z >= 0.0 {
                zc.push(t_prev + (t - t_prev) * prev / (prev - z));
            }
            prev = z;
            t_prev = t;
            if let Some(mut b) = before {
                b.shell_thickness_stretch = state.shell_thickness_stretch.clone();
                let u = triangle_energy(&nodes, &shells, &b, t0) - u0;
                let k: f64 = b
                    .velocity
                    .iter()
                    .zip(&state.velocity)
                    .zip(model.mass())
                    .map(|((a, c), m)| {
                        (0..3)
                            .map(|d| 0.5 * m * (0.5 * (a[d] + c[d])).powi(2))
                            .sum::<f64>()
                    })
                    .sum();
                max_drift = max_drift.max((k + u - k0).abs() / k0);
                // W_int sums f^k · v̄^k Δt up to t_n + Δt/2: compare with U there (the mean of
                // U(u^n) and U(u^{n+1})).
                let mut a = state.clone();
                a.shell_thickness_stretch = b.shell_thickness_stretch.clone();
                let u_next = triangle_energy(&nodes, &shells, &a, t0) - u0;
                let gap = (state.energies.internal - 0.5 * (u + u_next)).abs() / k0;
                max_work_gap = max_work_gap.max(gap);
            }
        }
        assert!(zc.len() >= 5, "{} zero crossings", zc.len());
        eprintln!(
            "tri {tri}: {} steps of {:e} s, {} crossings, drift {max_drift:e}, W_int gap {max_work_gap:e}",
            steps,
            model.dt(),
            zc.len()
        );
        let period = 2.0 * (zc[zc.len() - 1] - zc[0]) / (zc.len() - 1) as f64;
        let w = 2.0 * pi / period;
        eprintln!("tri {tri}: ω = {w} rad/s, analytic {omega} rad/s");
        assert!(
            (w / omega - 1.0).abs() < 0.01,
            "tri {tri}: ω = {w} rad/s vs analytic {omega} rad/s"
        );
        assert!(state.energies.balance_error_percent() < 1e-6);
        if tri {
            assert!(max_drift < 0.01, "energy drift {max_drift}");
            assert!(max_work_gap < 0.01, "W_int vs U − U0: {max_work_gap}");
        }
    }
}

/// A hex block with quad membranes on its top face (sharing the nodes), pushed by a force:
/// the state after 60 steps is bit-identical for 1 and 2 threads, and a serde snapshot
/// taken after 30 steps resumes bit-identically.
#[test]
fn determinism_and_snapshot_with_shells() {
    let n = [20, 20, 2];
    let hex = block::hexahedra(n);
    let nodes = block::nodes(n, [0.02, 0.02, 0.002]);
    let mut shells = Vec::new();
    let id = |i: usize, j: usize| (2 * 21 * 21 + j * 21 + i) as u32;
    for j in 0..20 {
        for i in 0..20 {
            shells.push(FaceNodes::Quad([
                id(i, j),
                id(i + 1, j),
                id(i + 1, j + 1),
                id(i, j + 1),
            ]));
        }
    }
    assert!(nodes[id(3, 4) as usize][2] == 0.002);
    let mesh = Mesh {
        nodes,
        hex_material: vec![0; hex.len()],
        hex,
        ..Mesh::default()
    };
    let model = Model::with_membranes(
        mesh,
        vec![brain()],
        membranes(shells, 1e-3),
        SolverConfig::default(),
    )
    .unwrap();
    let run = |threads: usize, split: Option<u64>| -> SolverState {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut state = model.initial_state();
            let mut scratch = model.scratch();
            let load = |_t: f64, f: &mut [[f64; 3]]| {
                f[id(10, 10) as usize] = [0.3, 0.1, -2.0];
                f[id(3, 15) as usize] = [-0.2, 0.4, 1.0];
            };
            match split {
                None => model.run(&mut state, &mut scratch, 60, load).unwrap(),
                Some(k) => {
                    model.run(&mut state, &mut scratch, k, load).unwrap();
                    let text = serde_json::to_string(&state).unwrap();
                    let mut resumed: SolverState = serde_json::from_str(&text).unwrap();
                    let mut fresh = model.scratch();
                    model.run(&mut resumed, &mut fresh, 60 - k, load).unwrap();
                    state = resumed;
                }
            }
            state
        })
    };
    let one = run(1, None);
    let two = run(2, None);
    assert!(one.displacement.iter().flatten().any(|&c| c != 0.0));
    assert_eq!(one, two);
    assert_eq!(run(2, Some(30)), one);
    assert!(one
        .shell_thickness_stretch
        .iter()
        .flatten()
        .any(|&l| l != 1.0));
}

/// A triangle squashed flat is an InvertedShell naming the shell, its structure and the
/// time; a folded quad likewise. The reference data are checked at set-up.
#[test]
fn collapsed_shell_is_a_typed_error() {
    let l = 0.01;
    let nodes = vec![[0.0, 0.0, 0.0], [l, 0.0, 0.0], [0.0, l, 0.0], [l, l, 0.0]];
    let shells = vec![FaceNodes::Tri([0, 1, 3]), FaceNodes::Tri([0, 3, 2])];
    let config = SolverConfig {
        t0: 0.25,
        ..SolverConfig::default()
    };
    let mut m = membranes(shells, 1e-3);
    m.structure = vec![0, 1];
    m.structure_keys = vec!["dura_mater".into(), "falx_cerebri".into()];
    let mesh = Mesh {
        nodes,
        ..Mesh::default()
    };
    let model = Model::with_membranes(mesh, Vec::new(), m, config).unwrap();
    let mut state = model.initial_state();
    // Node 2 moved onto the diagonal 0–3: shell 1 (falx) has zero area.
    state.displacement[2] = [0.5 * l, -0.5 * l, 0.0];
    let mut scratch = model.scratch();
    let err = model
        .run(&mut state, &mut scratch, 1, |_, _| {})
        .unwrap_err();
    match &err {
        SolverError::InvertedShell {
            shell,
            structure,
            time,
            area_ratio,
        } => {
            assert_eq!(*shell, 1);
            assert_eq!(structure, "falx_cerebri");
            assert_eq!(*time, 0.25);
            assert!(*area_ratio <= 1e-12, "{area_ratio}");
        }
        other => panic!("expected InvertedShell, got {other:?}"),
    }
    let msg = err.to_string();
    assert!(msg.contains("shell 1") && msg.contains("falx_cerebri") && msg.contains("0.25"));
    // Node index out of range at set-up.
    let mesh = Mesh {
        nodes: vec![[0.0; 3], [l, 0.0, 0.0], [0.0, l, 0.0]],
        ..Mesh::default()
    };
    let e = Model::with_membranes(
        mesh,
        Vec::new(),
        membranes(vec![FaceNodes::Tri([0, 1, 7])], 1e-3),
        SolverConfig::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("shell 0 (dura_mater) node 2") && e.contains("out of range"),
        "{e}"
    );
}

/// Mass: a membrane-only model's total mass is ρ t0 A; mass scaling to a step above the
/// shells' stable step scales every shell to exactly the target and reports the added
/// mass ρ t0 A ((Δt*/(s Δt_e))² − 1).
#[test]
fn shell_mass_and_mass_scaling() {
    let e = Matrix3x2::from_columns(&[Vector3::x(), Vector3::y()]);
    let (a0, n) = (0.02, 4);
    let (nodes, shells) = grid(n, a0, &e, 0.0, false);
    let rho = dura().density();
    let model = membrane_model(nodes.clone(), shells.clone(), SolverConfig::default());
    let total: f64 = model.mass().iter().sum();
    assert!((total / (rho * 1e-3 * a0 * a0) - 1.0).abs() < 1e-12);
    // Corner nodes carry a quarter of a cell, edge nodes a half, interior nodes a whole.
    let cell = rho * 1e-3 * (a0 / n as f64).powi(2);
    assert!((model.mass()[0] / (0.25 * cell) - 1.0).abs() < 1e-12);
    assert!((model.mass()[1] / (0.5 * cell) - 1.0).abs() < 1e-12);
    assert!((model.mass()[n + 2] / cell - 1.0).abs() < 1e-12);
    let (stable, kind, _) = model.stable_time_step(&vec![[0.0; 3]; nodes.len()]);
    assert_eq!(kind, headmodel::solver::ElementKind::MembraneQuad4);
    let h = a0 / n as f64;
    let l = h / 2f64.sqrt();
    assert!((stable / (l / dura().wave_speed()) - 1.0).abs() < 1e-5);
    let target = 2.0 * 0.9 * stable;
    let config = SolverConfig {
        mass_scaling: Some(MassScaling::to_target(target)),
        ..SolverConfig::default()
    };
    let scaled = membrane_model(nodes, shells, config);
    assert_eq!(scaled.dt(), target);
    let r = scaled.mass_scaling().unwrap();
    assert_eq!(r.scaled_shells, n * n);
    assert!((r.added_mass / (3.0 * rho * 1e-3 * a0 * a0) - 1.0).abs() < 1e-9);
    assert!((r.added_per_membrane[0] / r.added_mass - 1.0).abs() < 1e-12);
    assert_eq!(scaled.shell_added_mass().len(), n * n);
    let total: f64 = scaled.mass().iter().sum();
    assert!((total / (4.0 * rho * 1e-3 * a0 * a0) - 1.0).abs() < 1e-9);
}

/// From a mesher mesh: the dura between a skull layer and a brain layer (4 × 4 voxels of
/// 1 mm) becomes 16 quads of the library's `membrane` material with the library's 1 mm
/// thickness, in the model's mass (ρ t0 A added to the nodes); the sclera around an eye
/// layer maps to a solid material (`optic`) and is skipped with its reason; and
/// `membranes: false` skips them all and reports it.
#[test]
fn from_mesh_converts_membranes_with_library_thickness() {
    let table = StructureTable::default_table();
    let lib = MaterialLibrary::default();
    let labels = layered_labels(
        4,
        4,
        &[
            "eyes",
            "cerebrum_white_matter",
            "cerebrum_white_matter",
            "skull_table",
            "skull_table",
        ],
    );
    let o = MeshOptions::with_element_size(1e-3);
    let mesh = build_mesh(&labels, None, &table, &o).unwrap().0;
    let input = from_mesh(&mesh, &lib, &table).unwrap();
    assert_eq!(
        input.summary.shells.get("dura_mater"),
        Some(&16),
        "{:?}",
        input.summary
    );
    assert!(input
        .summary
        .skipped_shells
        .get("sclera")
        .is_some_and(|&k| k > 0));
    assert!(input.summary.skip_reasons["sclera"].contains("optic"));
    let simulated = input.summary.shell_count();
    assert_eq!(
        simulated + input.summary.skipped_shell_count(),
        mesh.shells.len()
    );
    assert_eq!(input.membranes.len(), simulated);
    for (s, &t) in input.membranes.thickness.iter().enumerate() {
        let key = input.membranes.structure_key(s).to_string();
        assert_eq!(Some(t), lib.membrane_thickness(&key), "{key}");
    }
    let off = from_mesh_with(&mesh, &lib, &table, ConversionOptions { membranes: false }).unwrap();
    assert!(off.membranes.is_empty());
    assert_eq!(off.summary.skipped_shell_count(), mesh.shells.len());
    {
        let area: f64 = input
            .membranes
            .shells
            .iter()
            .zip(&input.membranes.thickness)
            .map(|(s, t)| s.normal_area(&mesh.nodes).1 * t * 1130.0)
            .sum();
        let (with, _) = input.into_model(SolverConfig::default()).unwrap();
        let (without, _) = off.into_model(SolverConfig::default()).unwrap();
        let dm: f64 = with.mass().iter().sum::<f64>() - without.mass().iter().sum::<f64>();
        assert!((dm / area - 1.0).abs() < 1e-9, "{dm} vs {area}");
    }
}

/// An icosphere of radius `r` (m), `levels` midpoint subdivisions of the icosahedron,
/// triangles counter-clockwise seen from outside.
fn icosphere(r: f64, levels: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<Vector3<f64>> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vector3::from(*p).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut cache = std::collections::HashMap::new();
        let mut mid = |a: u32, b: u32, v: &mut Vec<Vector3<f64>>| -> u32 {
            let key = (a.min(b), a.max(b));
            *cache.entry(key).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                (v.len() - 1) as u32
            })
        };
        let mut g = Vec::with_capacity(4 * f.len());
        for [a, b, c] in f {
            let (ab, bc, ca) = (mid(a, b, &mut v), mid(b, c, &mut v), mid(c, a, &mut v));
            g.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = g;
    }
    (v.iter().map(|p| [r * p.x, r * p.y, r * p.z]).collect(), f)
}

/// Laplace's law for a spherical balloon: a triangulated sphere of radius R inflated
/// uniformly to r = λR (every flat triangle then has the equibiaxial stretch λ exactly)
/// holds the pressure p = 2 σ t / r, σ and t = λ3 t0 from OgdenMembrane at F = λ I: the
/// internal nodal forces balance the nodal pressure loads p Σ A n / 3 of the facets, in
/// total (the ratio of Σ f·x̂ to Σ (A n/3)·x̂) within 0.5 % on a 1 280-triangle icosphere,
/// and closer than on the 320-triangle one (facet-angle error of order (h/r)²). (Node by
/// node the two lumpings differ by up to ≈ 15 % at the icosphere's irregular valence-5
/// nodes, so only the total is checked.)
#[test]
fn inflated_sphere_obeys_laplace_law() {
    let mat = dura();
    let (r0, t0, lam) = (0.05, 1e-3, 1.04);
    let ms = mat
        .membrane_stress(&Matrix2::new(lam, 0.0, 0.0, lam))
        .unwrap();
    let (sigma, r) = (ms.stress[(0, 0)], lam * r0);
    let p = 2.0 * sigma * t0 * ms.thickness_stretch / r;
    let mut errors = Vec::new();
    for level in [2, 3] {
        let (nodes, tris) = icosphere(r0, level);
        let shells: Vec<FaceNodes> = tris.iter().map(|t| FaceNodes::Tri(*t)).collect();
        let model = membrane_model(nodes.clone(), shells, SolverConfig::default());
        let mut state = model.initial_state();
        state.displacement = nodes.iter().map(|x| x.map(|c| (lam - 1.0) * c)).collect();
        let mut scratch = model.scratch();
        model.internal_forces(&mut state, &mut scratch).unwrap();
        // Nodal pressure loads per unit pressure: Σ over the node's facets of A n / 3.
        let mut area = vec![Vector3::zeros(); nodes.len()];
        for t in &tris {
            let x: Vec<Vector3<f64>> = t
                .iter()
                .map(|&i| Vector3::from(nodes[i as usize]) * lam)
                .collect();
            let an = (x[1] - x[0]).cross(&(x[2] - x[0])) * 0.5;
            for &i in t {
                area[i as usize] += an / 3.0;
            }
        }
        let (mut fr, mut ar) = (0.0, 0.0);
        for (i, (f, a)) in scratch.internal().iter().zip(&area).enumerate() {
            let xhat = Vector3::from(nodes[i]).normalize();
            let fi = Vector3::from(*f).dot(&xhat);
            assert!(
                fi > 0.0,
                "node {i}: the membrane holds the pressure outward"
            );
            fr += fi;
            ar += a.dot(&xhat);
        }
        let p_num = fr / ar;
        eprintln!(
            "Laplace, {} triangles: p = {p_num} Pa vs 2σt/r = {p} Pa",
            tris.len()
        );
        errors.push((p_num / p - 1.0).abs());
    }
    assert!(errors[1] < 5e-3, "{errors:?}");
    assert!(errors[1] < errors[0], "{errors:?}");
}
