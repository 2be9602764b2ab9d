//! Patch tests (uniform strain reproduced exactly on irregular meshes) and the hourglass
//! control of the one-point hexahedron.

mod solver_common;

use headmodel::material::{PointState, SolidMaterial, StepFactors};
use headmodel::solver::{block, hex8, tet4, Mesh, Model, SolverConfig, TetFormulation};
use nalgebra::{Matrix3, Rotation3, Vector3};
use solver_common::*;

const N: [usize; 3] = [3, 3, 3];
const SIZE: [f64; 3] = [0.01, 0.012, 0.009];

fn grad_a() -> Matrix3<f64> {
    Matrix3::new(2e-3, 1e-3, -5e-4, -3e-4, -1e-3, 8e-4, 6e-4, 2e-4, 1.5e-3)
}

/// Applies u = A X + c, evaluates the internal forces and checks: interior nodes in
/// equilibrium and every node carrying σ(I + A) ∂V/∂x_I of the whole patch (which holds only
/// if every element has the exact uniform stress).
fn check_patch(mesh: Mesh, config: SolverConfig) {
    let mat = linear(5e5, 0.3, 1000.0);
    let a = grad_a();
    let nodes = mesh.nodes.clone();
    let (hex, tet) = (mesh.hex.clone(), mesh.tet.clone());
    let model = Model::new(mesh, vec![mat.clone()], config).unwrap();
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    let c = Vector3::new(1e-4, -2e-4, 3e-5);
    for (u, x) in state.displacement.iter_mut().zip(&nodes) {
        let d = a * Vector3::from(*x) + c;
        *u = [d.x, d.y, d.z];
    }
    model.internal_forces(&mut state, &mut scratch).unwrap();
    let f = Matrix3::identity() + a;
    let sigma = mat.cauchy_stress(
        &f,
        &Matrix3::zeros(),
        &StepFactors::elastic(1e-6),
        &mut PointState::default(),
    );
    // ∂V/∂x_I of the deformed patch, from the element kernels.
    let cur: Vec<[f64; 3]> = nodes
        .iter()
        .zip(&state.displacement)
        .map(|(x, u)| [x[0] + u[0], x[1] + u[1], x[2] + u[2]])
        .collect();
    let mut dv = vec![[0.0; 3]; nodes.len()];
    for h in &hex {
        let (d, _) = hex8::volume_derivatives(&h.map(|i| cur[i as usize]));
        for (i, &n) in h.iter().enumerate() {
            for k in 0..3 {
                dv[n as usize][k] += d[i][k];
            }
        }
    }
    for t in &tet {
        let (d, _) = tet4::volume_derivatives(&t.map(|i| cur[i as usize]));
        for (i, &n) in t.iter().enumerate() {
            for k in 0..3 {
                dv[n as usize][k] += d[i][k];
            }
        }
    }
    // Every element carries the exact uniform stress.
    let want = headmodel::material::tensor::to_sym6(&sigma);
    let n_el = hex.len() + tet.len();
    for e in 0..n_el {
        let got = if e < hex.len() {
            scratch.hex_stress(e)
        } else {
            scratch.tet_stress(e - hex.len())
        };
        for k in 0..6 {
            assert!(
                (got[k] - want[k]).abs() < 1e-9 * sigma.norm(),
                "element {e}: {got:?} vs {want:?}"
            );
        }
    }
    let scale = sigma.norm() * SIZE[0] * SIZE[1] / 9.0;
    let fint = scratch.internal();
    for n in 0..nodes.len() {
        let want = sigma * Vector3::from(dv[n]);
        for k in 0..3 {
            assert!(
                (fint[n][k] - want[k]).abs() < 1e-9 * scale,
                "node {n} comp {k}: {} vs {}",
                fint[n][k],
                want[k]
            );
        }
    }
    for n in interior(N) {
        let m = Vector3::from(fint[n]).norm();
        assert!(
            m < 1e-9 * scale,
            "interior node {n} net force {m} (scale {scale})"
        );
    }
    assert!(scratch
        .hex_hourglass_energy()
        .iter()
        .all(|&e| e.abs() < 1e-25));
}

#[test]
fn hex8_patch_test() {
    let nodes = perturbed_block(N, SIZE, 0.25, 7);
    let hex = block::hexahedra(N);
    let mesh = Mesh {
        nodes,
        hex_material: vec![0; hex.len()],
        hex,
        ..Mesh::default()
    };
    let config = SolverConfig {
        hourglass: 0.1,
        ..SolverConfig::default()
    };
    check_patch(mesh, config);
}

#[test]
fn tet4_patch_test_plain_and_nodal_pressure() {
    for tet in [
        TetFormulation::Plain,
        TetFormulation::AverageNodalPressure { alpha: 0.0 },
        TetFormulation::AverageNodalPressure { alpha: 0.3 },
    ] {
        let nodes = perturbed_block(N, SIZE, 0.25, 11);
        let t = block::tetrahedra(N);
        let mesh = Mesh {
            nodes,
            tet_material: vec![0; t.len()],
            tet: t,
            ..Mesh::default()
        };
        let config = SolverConfig {
            tet,
            ..SolverConfig::default()
        };
        check_patch(mesh, config);
    }
}

fn one_hex(distort: bool) -> Model {
    let mut nodes = block::nodes([1, 1, 1], [0.01, 0.01, 0.01]);
    if distort {
        let mut r = Lcg(3);
        for x in &mut nodes {
            for c in x.iter_mut() {
                *c += 1.5e-3 * r.next();
            }
        }
    }
    let mesh = Mesh {
        nodes,
        hex: block::hexahedra([1, 1, 1]),
        hex_material: vec![0],
        ..Mesh::default()
    };
    let config = SolverConfig {
        hourglass: 0.1,
        ..SolverConfig::default()
    };
    Model::new(mesh, vec![linear(1e6, 0.3, 1000.0)], config).unwrap()
}

#[test]
fn hourglass_resists_hourglass_mode_of_a_cube() {
    let model = one_hex(false);
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    let a = 1e-5;
    let conn = model.mesh().hex[0].map(|n| n as usize);
    for (i, &n) in conn.iter().enumerate() {
        state.displacement[n] = [a * hex8::HOURGLASS_BASE[0][i], 0.0, 0.0];
    }
    model.internal_forces(&mut state, &mut scratch).unwrap();
    // The mode is invisible to the centroid strain: F = I, σ = 0; only the hourglass
    // force k a h_1/8 with k = κ E 1.5 h (E = 1e6 Pa, h = 0.01 m, κ = 0.1) remains.
    let k = 0.1 * 1e6 * 1.5 * 0.01;
    let f = scratch.internal();
    for (i, &n) in conn.iter().enumerate() {
        let want = k * a * hex8::HOURGLASS_BASE[0][i] / 8.0;
        assert!(
            (f[n][0] - want).abs() < 1e-9 * want.abs(),
            "{} vs {want}",
            f[n][0]
        );
        assert!(f[n][1].abs() < 1e-9 * want.abs() && f[n][2].abs() < 1e-9 * want.abs());
    }
    let e = scratch.hex_hourglass_energy()[0];
    assert!((e - 0.5 * k * a * a).abs() < 1e-9 * e);
    // Restoring: the force does positive work against the mode.
    let w: f64 = (0..8).map(|i| f[i][0] * state.displacement[i][0]).sum();
    assert!(w > 0.0);
}

#[test]
fn no_hourglass_force_for_rigid_rotation_or_linear_field() {
    let model = one_hex(true);
    let x0 = model.mesh().nodes.clone();
    let mut scratch = model.scratch();
    // Large rigid rotation plus translation: no force at all (SVK is rotation invariant).
    let r = Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, -0.5)),
        0.6,
    );
    let mut state = model.initial_state();
    for (u, x) in state.displacement.iter_mut().zip(&x0) {
        let p = Vector3::from(*x);
        let d = r * p - p + Vector3::new(1e-3, 2e-3, -1e-3);
        *u = [d.x, d.y, d.z];
    }
    model.internal_forces(&mut state, &mut scratch).unwrap();
    let fmax = scratch
        .internal()
        .iter()
        .flat_map(|f| f.iter())
        .fold(0.0f64, |m, c| m.max(c.abs()));
    // Compare with the force of a 1e-3 strain on this element: E ε h² ≈ 1e6·1e-3·1e-4 = 0.1 N.
    assert!(fmax < 1e-10, "rigid motion force {fmax} N");
    assert!(scratch.hex_hourglass_energy()[0] < 1e-20);
    // Linear field on the distorted element: zero hourglass energy.
    let mut state = model.initial_state();
    let a = grad_a();
    for (u, x) in state.displacement.iter_mut().zip(&x0) {
        let d = a * Vector3::from(*x);
        *u = [d.x, d.y, d.z];
    }
    model.internal_forces(&mut state, &mut scratch).unwrap();
    assert!(scratch.hex_hourglass_energy()[0] < 1e-22);
    let fnorm = scratch
        .internal()
        .iter()
        .flat_map(|f| f.iter())
        .fold(0.0f64, |m, c| m.max(c.abs()));
    assert!(
        fnorm > 1e-3,
        "the linear field does load the element ({fnorm} N)"
    );
}
