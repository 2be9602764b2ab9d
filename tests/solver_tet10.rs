//! Quadratic tetrahedra (tet10) and mixed tet4/tet10 meshes with mid-side ties: patch tests,
//! wave arrival, near-incompressible locking (Lamé cylinder, against tet4 ANP, hex8 and the
//! exact answer), free vibration, impulse–momentum, mass scaling, snapshot/resume,
//! 1 vs 2 threads, deformation-tracking time step.

mod solver_common;

use headmodel::material::SolidMaterial;
use headmodel::solver::block::{self, MixedBlock};
use headmodel::solver::{
    tet10, ForceHistory, MassScaling, Mesh, Model, SolverConfig, SolverState, Tet10Formulation,
    VelocityConstraint,
};
use nalgebra::{DMatrix, DVector};
use solver_common::*;

/// A mixed mesh of a perturbed block: Kuhn tetrahedra, element e quadratic where `q(e)`.
/// The formulations of the quadratic tetrahedron.
const FORMULATIONS: [Tet10Formulation; 4] = [
    Tet10Formulation::ElementPressure,
    Tet10Formulation::NodalPressure,
    Tet10Formulation::Composite,
    Tet10Formulation::CompositeNodal,
];

/// The default configuration with quadratic formulation `f`.
fn with(f: Tet10Formulation) -> SolverConfig {
    SolverConfig {
        tet10: f,
        ..SolverConfig::default()
    }
}

fn mixed(n: [usize; 3], size: [f64; 3], q: impl Fn(usize) -> bool) -> MixedBlock {
    let x = perturbed_block(n, size, 0.15, 7);
    block::tet4_to_mixed(&x, &block::tetrahedra(n), q)
}

fn solver_mesh(m: &MixedBlock, mat: u32) -> Mesh {
    Mesh {
        nodes: m.nodes.clone(),
        tet_material: vec![mat; m.tet.len()],
        tet: m.tet.clone(),
        tet10_material: vec![mat; m.tet10.len()],
        tet10: m.tet10.clone(),
        ties: m.ties.clone(),
        ..Mesh::default()
    }
}

fn on_boundary(p: [f64; 3], size: [f64; 3]) -> bool {
    (0..3).any(|k| p[k].abs() < 1e-12 || (p[k] - size[k]).abs() < 1e-12)
}

/// Linear field u = A X on every node; one step from rest: every interior master node has
/// zero acceleration (the assembled forces of a uniform stress vanish), slaves follow their
/// ends, and every element has the same stress.
fn patch(m: &MixedBlock, size: [f64; 3]) {
    for f in FORMULATIONS {
        patch_with(m, size, f);
    }
}

fn patch_with(m: &MixedBlock, size: [f64; 3], f: Tet10Formulation) {
    let mesh = solver_mesh(m, 0);
    let model = Model::new(mesh, vec![linear(2e5, 0.3, 1000.0)], with(f)).unwrap();
    let a = [
        [1e-3, 2e-4, -3e-4],
        [-1e-4, 5e-4, 2e-4],
        [3e-4, -2e-4, -4e-4],
    ];
    let mut state = model.initial_state();
    for (u, x) in state.displacement.iter_mut().zip(&m.nodes) {
        *u = std::array::from_fn(|r| (0..3).map(|c| a[r][c] * x[c]).sum());
    }
    let mut scratch = model.scratch();
    model.step(&mut state, &mut scratch).unwrap();
    let (mut vmax_b, mut vmax_i) = (0.0f64, 0.0f64);
    let slave: std::collections::HashSet<u32> = m.ties.iter().map(|t| t.node).collect();
    for (i, (v, x)) in state.velocity.iter().zip(&m.nodes).enumerate() {
        let s = v.iter().map(|c| c.abs()).fold(0.0, f64::max);
        if on_boundary(*x, size) {
            vmax_b = vmax_b.max(s);
        } else if !slave.contains(&(i as u32)) {
            vmax_i = vmax_i.max(s);
        }
    }
    assert!(vmax_b > 0.0);
    assert!(
        vmax_i < 1e-9 * vmax_b,
        "interior {vmax_i:e} vs boundary {vmax_b:e}"
    );
    for t in &m.ties {
        for d in 0..3 {
            let (va, vb) = (
                state.velocity[t.ends[0] as usize][d],
                state.velocity[t.ends[1] as usize][d],
            );
            assert_eq!(state.velocity[t.node as usize][d], 0.5 * (va + vb));
        }
    }
    let s0 = if m.tet10.is_empty() {
        scratch.tet_stress(0)
    } else {
        scratch.tet10_stress(0)
    };
    let smax = s0.iter().map(|c| c.abs()).fold(0.0, f64::max);
    assert!(smax > 0.0);
    let all = (0..m.tet10.len())
        .map(|e| scratch.tet10_stress(e))
        .chain((0..m.tet.len()).map(|e| scratch.tet_stress(e)));
    for s in all {
        for k in 0..6 {
            assert!((s[k] - s0[k]).abs() < 1e-9 * smax, "{s:?} vs {s0:?}");
        }
    }
}

#[test]
fn patch_test_tet10_alone_and_mixed_with_ties() {
    let n = [3, 3, 3];
    let size = [0.03, 0.03, 0.03];
    let all = mixed(n, size, |_| true);
    assert!(all.ties.is_empty() && all.tet.is_empty());
    patch(&all, size);
    // Alternate cells quadratic: every interface edge tied.
    let half = mixed(n, size, |e| (e / 6) % 2 == 0);
    assert!(!half.ties.is_empty() && !half.tet.is_empty() && !half.tet10.is_empty());
    patch(&half, size);
}

/// A uniaxial-strain bar of tet10 (50 cells of 2 mm, lateral velocities fixed), the x = 0 end
/// given a step velocity v0: the half-amplitude front reaches x = L/2 at t = L/(2c) within
/// 3 % with the element pressure; the nodal pressure's continuous J̄ smooths the front
/// of this compressible material (ν = 0.3), which arrives within 5 %.
#[test]
fn wave_arrival_time_in_a_tet10_bar() {
    for (f, tol) in [
        (Tet10Formulation::ElementPressure, 0.03),
        (Tet10Formulation::NodalPressure, 0.05),
        (Tet10Formulation::Composite, 0.05),
        (Tet10Formulation::CompositeNodal, 0.05),
    ] {
        wave_arrival(f, tol);
    }
}

fn wave_arrival(f: Tet10Formulation, tol: f64) {
    let n = [50, 1, 1];
    let h = 2e-3;
    let x = block::nodes(n, [50.0 * h, h, h]);
    let m = block::tet4_to_mixed(&x, &block::tetrahedra(n), |_| true);
    let nodes = &m.nodes;
    let all: Vec<u32> = (0..nodes.len() as u32).collect();
    let end: Vec<u32> = (0..nodes.len() as u32)
        .filter(|&i| nodes[i as usize][0] == 0.0)
        .collect();
    let probe: Vec<usize> = (0..nodes.len())
        .filter(|&i| (nodes[i][0] - 0.05).abs() < 1e-9)
        .collect();
    assert!(probe.len() >= 4);
    let v0 = 0.01;
    let config = SolverConfig {
        constraints: vec![
            VelocityConstraint {
                nodes: all,
                dofs: [false, true, true],
                velocity: [0.0; 3],
            },
            VelocityConstraint {
                nodes: end,
                dofs: [true, false, false],
                velocity: [v0, 0.0, 0.0],
            },
        ],
        ..with(f)
    };
    let mat = linear(1e6, 0.3, 1000.0);
    let c = mat.wave_speed();
    let model = Model::new(solver_mesh(&m, 0), vec![mat], config).unwrap();
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    let (mut arrival, mut prev) = (None, 0.0);
    let t_end = 1.6 * 0.05 / c;
    while state.time() < t_end {
        let t0 = state.time();
        model.run(&mut state, &mut scratch, 1, |_, _| {}).unwrap();
        let vx = probe.iter().map(|&i| state.velocity[i][0]).sum::<f64>() / probe.len() as f64;
        if arrival.is_none() && vx >= 0.5 * v0 {
            let t1 = state.time();
            arrival = Some(t0 + (t1 - t0) * (0.5 * v0 - prev) / (vx - prev));
        }
        prev = vx;
    }
    let want = 0.05 / c;
    let got = arrival.expect("front arrived");
    println!(
        "tet10 bar ({f:?}): front at L/2 after {got:.4e} s, exact {want:.4e} s ({:+.2} %), \
         Δt = {:.3e} s (h/c = {:.3e} s)",
        100.0 * (got / want - 1.0),
        model.dt(),
        h / c
    );
    assert!((got / want - 1.0).abs() < tol, "{f:?}: {got} vs {want}");
}

// ---- Near-incompressible Lamé cylinder (see tests/solver_locking.rs).

const A: f64 = 0.02;
const B: f64 = 0.04;
const G: f64 = 1000.0;
const RATIO: f64 = 26_000.0;
const P: f64 = 10.0;
const T: f64 = 0.002;

fn lame_exact() -> f64 {
    let k = RATIO * G;
    let e = 9.0 * k * G / (3.0 * k + G);
    let nu = (3.0 * k - 2.0 * G) / (2.0 * (3.0 * k + G));
    (1.0 + nu) * P * A * A / (e * (B * B - A * A)) * ((1.0 - 2.0 * nu) * A + B * B / A)
}

fn annulus(nr: usize, nt: usize) -> Vec<[f64; 3]> {
    block::nodes([nr, nt, 1], [1.0, 1.0, 1.0])
        .into_iter()
        .map(|p| {
            let r = A + (B - A) * p[0];
            let th = std::f64::consts::FRAC_PI_2 * p[1];
            [r * th.cos(), r * th.sin(), T * p[2]]
        })
        .collect()
}

fn radius(p: [f64; 3]) -> f64 {
    (p[0] * p[0] + p[1] * p[1]).sqrt()
}

/// Static plane-strain solve (stiffness from central differences of the internal forces);
/// returns the mean inner-wall radial displacement and, from the elements' mean stress, its
/// mean and RMS deviation relative to the exact uniform value, and the RMS deviation of the
/// block-cell averages (6 tetrahedra; NaN for hexahedra).
fn lame_solve(mesh: Mesh, forces: Vec<f64>, f: Tet10Formulation) -> (f64, f64, f64, f64) {
    lame_solve_with(mesh, forces, with(f))
}

fn lame_solve_with(mesh: Mesh, forces: Vec<f64>, config: SolverConfig) -> (f64, f64, f64, f64) {
    let nodes = mesh.nodes.clone();
    let nn = nodes.len();
    let model = Model::new(mesh, vec![linear_kg(RATIO * G, G, 1000.0)], config).unwrap();
    let mut free = Vec::new();
    for (i, p) in nodes.iter().enumerate() {
        if p[0].abs() > 1e-12 {
            free.push(3 * i);
        }
        if p[1].abs() > 1e-12 {
            free.push(3 * i + 1);
        }
    }
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    let eps = 1e-9;
    let nf = free.len();
    let mut kmat = DMatrix::<f64>::zeros(nf, nf);
    let mut col = vec![0.0; 3 * nn];
    for (c, &dof) in free.iter().enumerate() {
        for s in [1.0, -1.0] {
            state.displacement[dof / 3][dof % 3] = s * eps;
            model.internal_forces(&mut state, &mut scratch).unwrap();
            for (m, fi) in scratch.internal().iter().enumerate() {
                for d in 0..3 {
                    if s > 0.0 {
                        col[3 * m + d] = fi[d];
                    } else {
                        col[3 * m + d] -= fi[d];
                    }
                }
            }
        }
        state.displacement[dof / 3][dof % 3] = 0.0;
        for (r, &row) in free.iter().enumerate() {
            kmat[(r, c)] = col[row] / (2.0 * eps);
        }
    }
    let rhs = DVector::from_iterator(nf, free.iter().map(|&d| forces[d]));
    let u = kmat.lu().solve(&rhs).expect("non-singular stiffness");
    let mut full = vec![0.0; 3 * nn];
    for (r, &d) in free.iter().enumerate() {
        full[d] = u[r];
    }
    let scale = 1e-4;
    for (m, u) in state.displacement.iter_mut().enumerate() {
        *u = [full[3 * m], full[3 * m + 1], full[3 * m + 2]].map(|c| c * scale);
    }
    model.internal_forces(&mut state, &mut scratch).unwrap();
    let k = RATIO * G;
    let nu = (3.0 * k - 2.0 * G) / (2.0 * (3.0 * k + G));
    let mean_exact = 2.0 * (1.0 + nu) * P * A * A / (B * B - A * A) / 3.0;
    let mesh = model.mesh();
    let stresses: Vec<f64> = (0..mesh.tet10.len())
        .map(|e| scratch.tet10_stress(e))
        .chain((0..mesh.tet.len()).map(|e| scratch.tet_stress(e)))
        .chain((0..mesh.hex.len()).map(|e| scratch.hex_stress(e)))
        .map(|s| (s[0] + s[1] + s[2]) / (3.0 * scale * mean_exact))
        .collect();
    let ne = stresses.len() as f64;
    let avg = stresses.iter().sum::<f64>() / ne;
    let rms = (stresses.iter().map(|s| (s - 1.0).powi(2)).sum::<f64>() / ne).sqrt();
    // The same measure on the cell averages (6 tetrahedra per block cell): what is left is
    // the smooth discretisation error, the rest is element-to-element oscillation.
    let crms = if mesh.hex.is_empty() {
        let cells: Vec<f64> = stresses
            .chunks(6)
            .map(|c| c.iter().sum::<f64>() / 6.0)
            .collect();
        (cells.iter().map(|s| (s - 1.0).powi(2)).sum::<f64>() / cells.len() as f64).sqrt()
    } else {
        f64::NAN
    };
    let (mut sum, mut cnt) = (0.0, 0.0);
    for (id, x) in nodes.iter().enumerate() {
        let r = radius(*x);
        if (r - A).abs() < 1e-9 {
            sum += (full[3 * id] * x[0] + full[3 * id + 1] * x[1]) / r;
            cnt += 1.0;
        }
    }
    (sum / cnt, avg, rms, crms)
}

/// Inner-wall pressure on the faces of the tetrahedra whose 3 corners lie on r = A
/// (consistent: [`tet10::face_pressure_forces`] for tet10, a third per corner for tet4).
fn tet_pressure(nodes: &[[f64; 3]], tet: &[[u32; 4]], tet10s: &[[u32; 10]]) -> Vec<f64> {
    let mut f = vec![0.0; 3 * nodes.len()];
    let inner = |n: u32| (radius(nodes[n as usize]) - A).abs() < 1e-9;
    for conn in tet10s {
        for k in 0..4 {
            let fl = tet10::face_nodes(k);
            if fl[..3].iter().all(|&i| inner(conn[i])) {
                let x: [[f64; 3]; 6] = fl.map(|i| nodes[conn[i] as usize]);
                for (i, fi) in fl.iter().zip(tet10::face_pressure_forces(&x)) {
                    for d in 0..3 {
                        f[3 * conn[*i] as usize + d] += P * fi[d];
                    }
                }
            }
        }
    }
    for conn in tet {
        for face in headmodel::mesh::TET4_FACES {
            if face.iter().all(|&i| inner(conn[i])) {
                let x: [[f64; 3]; 6] = std::array::from_fn(|i| nodes[conn[face[i % 3]] as usize]);
                let e1: [f64; 3] = std::array::from_fn(|d| x[1][d] - x[0][d]);
                let e2: [f64; 3] = std::array::from_fn(|d| x[2][d] - x[0][d]);
                let c = headmodel::geom::cross(e1, e2);
                for &i in &face {
                    for d in 0..3 {
                        f[3 * conn[i] as usize + d] -= P * c[d] / 6.0;
                    }
                }
            }
        }
    }
    f
}

#[test]
fn near_incompressible_lame_cylinder_tet10_does_not_lock() {
    let ur = lame_exact();
    // tet10 on 4 × 8 cells: the same node count as tet4 / hex8 on 8 × 16.
    let coarse = block::tet4_to_mixed(&annulus(4, 8), &block::tetrahedra([4, 8, 1]), |_| true);
    let f10 = tet_pressure(&coarse.nodes, &[], &coarse.tet10);
    let (q, q_avg, q_rms, q_crms) = lame_solve(
        solver_mesh(&coarse, 0),
        f10.clone(),
        Tet10Formulation::ElementPressure,
    );
    let (n, n_avg, n_rms, n_crms) = lame_solve(
        solver_mesh(&coarse, 0),
        f10.clone(),
        Tet10Formulation::NodalPressure,
    );
    // The composite with the corner pressure, then with the pressure on all 10 nodes.
    let mut composite = Vec::new();
    for (name, f) in [
        ("composite", Tet10Formulation::Composite),
        ("composite nodal", Tet10Formulation::CompositeNodal),
    ] {
        let (c, c_avg, c_rms, c_crms) = lame_solve(solver_mesh(&coarse, 0), f10.clone(), f);
        println!(
            "Lamé cylinder, tet10 {name} (4×8): {c:.6e} ({:+.2} %), element mean stress / \
             exact: mean {c_avg:.3} RMS dev {:.1} % (cell averages {:.1} %)",
            100.0 * (c / ur - 1.0),
            100.0 * c_rms,
            100.0 * c_crms
        );
        assert!(
            (c / ur - 1.0).abs() < 0.03,
            "tet10 {name} {c} vs exact {ur}"
        );
        assert!((c_avg - 1.0).abs() < 0.05, "tet10 {name} mean {c_avg}");
        assert!(c_crms < 0.05, "tet10 {name} cell averages {c_crms}");
        composite.push((c, c_rms));
    }
    let (c, c_rms) = composite[0];
    // The composite's volume stabilisation β (SolverConfig::tet10_blend) puts β K on each
    // sub-tetrahedron's own volume: β K = 2.6 G costs little, β K = 26 G locks and
    // scatters the element pressures (why the default is β = 0).
    let mut blended = Vec::new();
    for beta in [1e-4, 1e-3] {
        let (b, b_avg, b_rms, _) = lame_solve_with(
            solver_mesh(&coarse, 0),
            tet_pressure(&coarse.nodes, &[], &coarse.tet10),
            SolverConfig {
                tet10_blend: beta,
                ..with(Tet10Formulation::Composite)
            },
        );
        println!(
            "Lamé cylinder, tet10 composite β = {beta:e} (β K/G = {:.1}): {b:.6e} ({:+.2} %), \
             element mean stress / exact: mean {b_avg:.3} RMS dev {:.1} %",
            beta * RATIO,
            100.0 * (b / ur - 1.0),
            100.0 * b_rms
        );
        blended.push((b, b_rms));
    }
    assert!(
        blended[0].0 < c && blended[1].0 < blended[0].0,
        "{blended:?} vs {c}"
    );
    assert!((blended[0].0 / ur - 1.0).abs() < 0.04, "{blended:?}");
    assert!(blended[1].1 > 3.0 * c_rms, "{blended:?} vs {c_rms}");
    let fine_nodes = annulus(8, 16);
    let tets = block::tetrahedra([8, 16, 1]);
    let f4 = tet_pressure(&fine_nodes, &tets, &[]);
    let (anp, anp_avg, anp_rms, anp_crms) = lame_solve(
        Mesh {
            nodes: fine_nodes.clone(),
            tet_material: vec![0; tets.len()],
            tet: tets.clone(),
            ..Mesh::default()
        },
        f4.clone(),
        Tet10Formulation::default(),
    );
    let hexes = block::hexahedra([8, 16, 1]);
    let (hex, _, _, _) = lame_solve(
        Mesh {
            nodes: fine_nodes.clone(),
            hex_material: vec![0; hexes.len()],
            hex: hexes,
            ..Mesh::default()
        },
        f4,
        Tet10Formulation::default(),
    );
    println!(
        "Lamé cylinder, tet10 nodal pressure (4×8): {n:.6e} ({:+.2} %), element mean stress / \
         exact: mean {n_avg:.3} RMS dev {:.1} % (cell averages {:.1} %)",
        100.0 * (n / ur - 1.0),
        100.0 * n_rms,
        100.0 * n_crms
    );
    assert!((n / ur - 1.0).abs() < 0.03, "tet10 P2/P1 {n} vs exact {ur}");
    assert!((n_avg - 1.0).abs() < 0.05, "tet10 P2/P1 mean {n_avg}");
    // The continuous (P1) pressure has no element-to-element oscillation: its scatter is
    // that of the cell averages.
    assert!(n_rms < 0.05, "tet10 P2/P1 pressure RMS deviation {n_rms}");
    assert!(
        n_rms < 0.2 * q_rms,
        "P2/P1 scatter {n_rms} vs P2/P0 {q_rms}"
    );
    println!(
        "Lamé cylinder, K/G = {RATIO}: exact u_r(a) = {ur:.6e} m; tet10 (4×8) {q:.6e} ({:+.2} %), \
         tet4 ANP (8×16) {anp:.6e} ({:+.2} %), hex8 (8×16) {hex:.6e} ({:+.2} %); \
         element mean stress / exact: \
         tet10 mean {q_avg:.3} RMS dev {:.1} % (cell averages {:.1} %), tet4 ANP mean \
         {anp_avg:.3} RMS dev {:.0} % (cell averages {:.1} %)",
        100.0 * (q / ur - 1.0),
        100.0 * (anp / ur - 1.0),
        100.0 * (hex / ur - 1.0),
        100.0 * q_rms,
        100.0 * q_crms,
        100.0 * anp_rms,
        100.0 * anp_crms
    );
    assert!((q / ur - 1.0).abs() < 0.03, "tet10 {q} vs exact {ur}");
    assert!(
        (q_avg - 1.0).abs() < 0.05,
        "tet10 mean pressure level {q_avg}"
    );
    // The element pressures scatter about the exact uniform value an order of magnitude
    // less than the nodal-pressure tet4's (which checkerboards at ~3× the exact value); the
    // scatter is an element-to-element oscillation within the block cells (P2/P0 in 3-D is
    // not free of spurious pressure modes on this Kuhn pattern), the cell averages are
    // right to a few per cent.
    assert!(q_rms < 0.5, "tet10 pressure RMS deviation {q_rms}");
    assert!(
        q_crms < 0.05,
        "tet10 cell-averaged pressure RMS deviation {q_crms}"
    );
    assert!(
        q_rms < 0.15 * anp_rms,
        "tet10 {q_rms} vs tet4 ANP {anp_rms}"
    );
    assert!((anp / ur - 1.0).abs() < 0.05 && (hex / ur - 1.0).abs() < 0.05);
}

/// A free mixed block (neo-Hookean, ties across every other cell) set vibrating by an
/// initial velocity: the energy balance closes and the energy does not drift.
#[test]
fn free_vibration_energy_is_conserved() {
    for f in FORMULATIONS {
        free_vibration(f);
    }
}

fn free_vibration(f: Tet10Formulation) {
    let n = [3, 3, 3];
    let size = [0.03; 3];
    let m = mixed(n, size, |e| (e / 6) % 2 == 1);
    let (_, mat) = neo(500.0, 2.0 / 2e6, 1040.0);
    let model = Model::new(solver_mesh(&m, 0), vec![mat], with(f)).unwrap();
    let mut state = model.initial_state();
    for (v, x) in state.velocity.iter_mut().zip(&m.nodes) {
        // A bending-like field with zero mean.
        let s = x.map(|c| c / 0.03 - 0.5);
        *v = [
            0.05 * s[1] * s[2],
            -0.04 * s[0] * s[2],
            0.03 * (s[0] * s[0] - s[1] * s[1]),
        ];
    }
    let mut scratch = model.scratch();
    let steps = 3000;
    let mut kmax: f64 = 0.0;
    let mut worst: f64 = 0.0;
    for _ in 0..steps / 100 {
        model.run(&mut state, &mut scratch, 100, |_, _| {}).unwrap();
        kmax = kmax.max(state.energies.kinetic);
        worst = worst.max(state.energies.balance_error_percent());
    }
    let e = state.energies;
    println!(
        "free vibration ({f:?}, {} tet10, {} tet4, {} ties, {steps} steps): K0 = {:.4e} J, K = {:.4e} J, \
         W_int = {:.4e} J, balance error {worst:.2e} %",
        m.tet10.len(),
        m.tet.len(),
        m.ties.len(),
        e.initial_kinetic,
        e.kinetic,
        e.internal
    );
    assert!(e.initial_kinetic > 0.0 && e.internal > 0.01 * e.initial_kinetic);
    assert!(worst < 1.0, "{worst} %");
    assert!(
        kmax <= 1.01 * e.initial_kinetic,
        "{kmax} vs {}",
        e.initial_kinetic
    );
}

/// A force pulse on a tied node and a mid-edge node of a free body: the momentum gained
/// equals the impulse, and the centre of mass moves accordingly.
#[test]
fn impulse_momentum_with_ties() {
    let n = [3, 2, 2];
    let size = [0.03, 0.02, 0.02];
    let m = mixed(n, size, |e| e % 3 != 0);
    let slave = m.ties[0].node as usize;
    let mid = m
        .tet10
        .iter()
        .flat_map(|t| t[4..].iter())
        .map(|&n| n as usize)
        .find(|&n| m.ties.iter().all(|t| t.node as usize != n))
        .expect("an untied mid-edge node");
    for f in FORMULATIONS {
        impulse_momentum(&m, slave, mid, f);
    }
}

fn impulse_momentum(m: &MixedBlock, slave: usize, mid: usize, f: Tet10Formulation) {
    let model = Model::new(solver_mesh(m, 0), vec![brain()], with(f)).unwrap();
    let dt = model.dt();
    let pulse = ForceHistory::half_sine([2.0, -1.0, 0.5], 0.0, 200.0 * dt).unwrap();
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    model
        .run(&mut state, &mut scratch, 400, |t, f| {
            let p = pulse.value(t);
            f[slave] = p;
            f[mid] = p.map(|c| -0.5 * c);
        })
        .unwrap();
    // Leapfrog impulse: Σ_n Δt_v F(t_n), with Δt/2 on the first step.
    let mut imp = [0.0; 3];
    for k in 0..400u64 {
        let w = if k == 0 { 0.5 * dt } else { dt };
        let p = pulse.value(k as f64 * dt);
        for d in 0..3 {
            imp[d] += 0.5 * w * p[d];
        }
    }
    let mass = model.mass();
    assert_eq!(mass[slave], 0.0, "a slave carries no mass");
    let total: f64 = mass.iter().sum();
    let rho = brain().density();
    let vol: f64 = model.tet_reference_volume().iter().sum::<f64>()
        + model.tet10_reference_volume().iter().sum::<f64>();
    assert!((total / (rho * vol) - 1.0).abs() < 1e-12);
    let mut p = [0.0; 3];
    for (v, mi) in state.velocity.iter().zip(mass) {
        for d in 0..3 {
            p[d] += mi * v[d];
        }
    }
    for d in 0..3 {
        assert!(
            (p[d] - imp[d]).abs() < 1e-9 * imp[0].abs(),
            "{p:?} vs {imp:?}"
        );
    }
    assert!(state.energies.balance_error_percent() < 1e-6);
}

/// Selective mass scaling to twice the natural step: only elements below the target are
/// scaled, the added mass is reported and lands in the nodal masses, and Δt is the target.
#[test]
fn mass_scaling_reports_added_mass() {
    let n = [3, 2, 2];
    let m = mixed(n, [0.03, 0.02, 0.02], |e| e % 2 == 0);
    let plain = Model::new(solver_mesh(&m, 0), vec![brain()], SolverConfig::default()).unwrap();
    let (natural, kind, _) = plain.stable_time_step(&vec![[0.0; 3]; m.nodes.len()]);
    let target = 2.0 * 0.9 * natural;
    let config = SolverConfig {
        mass_scaling: Some(MassScaling::to_target(target)),
        ..SolverConfig::default()
    };
    let model = Model::new(solver_mesh(&m, 0), vec![brain()], config).unwrap();
    let r = model.mass_scaling().unwrap();
    assert_eq!(model.dt(), target);
    assert!(r.added_mass > 0.0 && r.scaled_tet > 0);
    let sum10: f64 = model.tet10_added_mass().iter().sum();
    let sum4: f64 = model.tet_added_mass().iter().sum();
    assert_eq!(model.tet10_added_mass().len(), m.tet10.len());
    assert!(sum10 > 0.0);
    assert!(((sum10 + sum4) / r.added_mass - 1.0).abs() < 1e-12);
    let total: f64 = model.mass().iter().sum();
    let base: f64 = plain.mass().iter().sum();
    assert!(((total - base) / r.added_mass - 1.0).abs() < 1e-9);
    assert!(((r.original_mass) / base - 1.0).abs() < 1e-12);
    let (scaled, _, _) = model.stable_time_step(&vec![[0.0; 3]; m.nodes.len()]);
    assert!(0.9 * scaled >= target * (1.0 - 1e-12));
    println!(
        "mass scaling to {target:.3e} s (natural {natural:.3e} s, critical {kind}): added \
         {:.3e} kg = {:.2} % ({} tetrahedra scaled)",
        r.added_mass,
        100.0 * r.added_fraction,
        r.scaled_tet
    );
}

fn dyn_model(f: Tet10Formulation) -> (MixedBlock, Model) {
    // 480 tetrahedra, 2/3 quadratic: more than one parallel chunk of each kind.
    let m = mixed([5, 4, 4], [0.05, 0.04, 0.04], |e| e % 3 != 0);
    let config = SolverConfig {
        check_interval: 10,
        bulk_viscosity: Some(Default::default()),
        ..with(f)
    };
    let model = Model::new(
        solver_mesh(&m, 0),
        vec![brain(), linear(1e6, 0.45, 1100.0)],
        config,
    )
    .unwrap();
    (m, model)
}

fn start(model: &Model) -> SolverState {
    let mut s = model.initial_state();
    let mut r = Lcg(5);
    for v in &mut s.velocity {
        *v = [0.5 * r.next(), 0.5 * r.next(), 0.5 * r.next()];
    }
    s
}

fn go(model: &Model, state: &mut SolverState, steps: u64) {
    let mut scratch = model.scratch();
    model
        .run(state, &mut scratch, steps, |t, f| {
            f[3] = [100.0 * (1e5 * t).sin(), 0.0, -50.0];
        })
        .unwrap();
}

fn bits(s: &SolverState) -> Vec<u64> {
    let mut out: Vec<u64> = s
        .displacement
        .iter()
        .chain(&s.velocity)
        .flat_map(|v| v.iter().map(|c| c.to_bits()))
        .collect();
    for p in s
        .tet_points
        .iter()
        .chain(s.tet10_points.iter().flatten())
        .chain(s.tet10_inner_points.iter().flatten())
    {
        out.extend(p.history.iter().flatten().map(|c| c.to_bits()));
        out.extend(p.s0_prev.iter().map(|c| c.to_bits()));
    }
    let e = s.energies;
    out.extend([e.kinetic, e.internal, e.external, e.bulk_viscous].map(f64::to_bits));
    out
}

#[test]
fn one_and_two_threads_are_bit_identical_and_snapshot_resumes() {
    for f in FORMULATIONS {
        threads_and_snapshot(f);
    }
}

fn threads_and_snapshot(f: Tet10Formulation) {
    let (_, m) = dyn_model(f);
    let a = in_pool(1, || {
        let mut s = start(&m);
        go(&m, &mut s, 40);
        s
    });
    let b = in_pool(2, || {
        let mut s = start(&m);
        go(&m, &mut s, 40);
        s
    });
    assert!(a.energies.kinetic > 0.0 && a.energies.internal.abs() > 0.0);
    assert!(a
        .tet10_points
        .iter()
        .flatten()
        .any(|p| p.history[0][0] != 0.0));
    assert_eq!(bits(&a), bits(&b));
    // Snapshot at 20 steps, resume to 40.
    let mut half = start(&m);
    go(&m, &mut half, 20);
    let json = serde_json::to_string(&half).unwrap();
    let mut resumed: SolverState = serde_json::from_str(&json).unwrap();
    assert_eq!(bits(&resumed), bits(&half));
    go(&m, &mut resumed, 20);
    assert_eq!(resumed.step, 40);
    assert_eq!(bits(&resumed), bits(&a));
}

/// The stable step follows the deformation: compressing the block along x halves the
/// element lengths in x and lowers the step; an inverted state gives no usable step.
#[test]
fn time_step_tracks_deformation() {
    let m = mixed([2, 2, 2], [0.02; 3], |_| true);
    let model = Model::new(solver_mesh(&m, 0), vec![brain()], SolverConfig::default()).unwrap();
    let zero = vec![[0.0; 3]; m.nodes.len()];
    let (dt0, _, _) = model.stable_time_step(&zero);
    let squash: Vec<[f64; 3]> = m.nodes.iter().map(|x| [-0.5 * x[0], 0.0, 0.0]).collect();
    let (dt1, _, _) = model.stable_time_step(&squash);
    println!("stable step at rest {dt0:.4e} s, squashed to half in x {dt1:.4e} s");
    // Only the x gradients double (the y, z ones stay): λ grows by between 1 and 4.
    assert!(dt1 < 0.8 * dt0 && dt1 > 0.45 * dt0, "{dt1} vs {dt0}");
    assert!((model.dt() - 0.9 * dt0).abs() < 1e-15 * dt0);
    // The step lies below the P-wave estimate h/c of the smallest altitude (quadratic
    // elements are stiffer per node than linear ones).
    let c = brain().wave_speed();
    assert!(dt0 < 0.02 / 2.0 / c);
}

/// Set-up errors name the element or tie.
#[test]
fn bad_input_is_rejected_with_names() {
    let m = mixed([1, 1, 1], [0.01; 3], |e| e < 3);
    let mut mesh = solver_mesh(&m, 0);
    // Mirror element 1 (corners 1 ↔ 2 with their mid-edge nodes): inverted everywhere.
    let t = &mut mesh.tet10[1];
    t.swap(1, 2);
    t.swap(4, 6);
    t.swap(8, 9);
    let e = Model::new(mesh, vec![brain()], SolverConfig::default()).unwrap_err();
    assert!(e.to_string().contains("tet10 1"), "{e}");
    let mut mesh = solver_mesh(&m, 0);
    let t0 = mesh.ties[0];
    mesh.ties.push(t0);
    let e = Model::new(mesh, vec![brain()], SolverConfig::default()).unwrap_err();
    assert!(e.to_string().contains("tied twice"), "{e}");
    let mut mesh = solver_mesh(&m, 0);
    mesh.ties[0].ends[1] = mesh.ties[1].node;
    let e = Model::new(mesh, vec![brain()], SolverConfig::default()).unwrap_err();
    assert!(e.to_string().contains("slave"), "{e}");
}

/// Blast and patch loads on a mixed mesh: the quadratic facets load their mid-edge nodes
/// (A/3 each, corners nothing), with the same total force as the corner-lumped load.
#[test]
fn quadratic_facets_load_their_mid_edge_nodes() {
    use headmodel::mesh::{tri_normal_area, FaceNodes, Facet, MixedTets, TET4_FACES};
    use headmodel::solver::{facet_midsides, ForcePatch, IncidentWave, PressureHistory};
    let n = [2, 2, 2];
    let x = block::nodes(n, [0.02; 3]);
    let tets = block::tetrahedra(n);
    let quad = |e: usize| e < 24;
    let m = block::tet4_to_mixed(&x, &tets, quad);
    let mut midside = vec![None; tets.len()];
    for (q, &src) in m.tet10.iter().zip(&m.tet10_source) {
        midside[src] = Some(std::array::from_fn(|i| q[4 + i]));
    }
    let mixed = MixedTets {
        corners: tets.clone(),
        midside,
    };
    // Exterior facets: faces used once.
    let mut faces: Vec<([u32; 3], u32, u8)> = Vec::new();
    for (e, t) in tets.iter().enumerate() {
        for (k, f) in TET4_FACES.iter().enumerate() {
            let mut key = f.map(|i| t[i]);
            key.sort_unstable();
            faces.push((key, e as u32, k as u8));
        }
    }
    faces.sort_unstable();
    let mut facets = Vec::new();
    for (i, f) in faces.iter().enumerate() {
        let dup =
            (i > 0 && faces[i - 1].0 == f.0) || (i + 1 < faces.len() && faces[i + 1].0 == f.0);
        if !dup {
            let nodes = TET4_FACES[f.2 as usize].map(|c| tets[f.1 as usize][c]);
            let (normal, area) = tri_normal_area(nodes.map(|k| x[k as usize]));
            facets.push(Facet {
                element: f.1,
                face: f.2,
                nodes: FaceNodes::Tri(nodes),
                normal,
                area,
            });
        }
    }
    let mids = facet_midsides(&facets, &mixed).unwrap();
    assert!(mids.iter().any(|m| m.is_some()) && mids.iter().any(|m| m.is_none()));
    let hist = PressureHistory::table(vec![(0.0, 1000.0), (1.0, 1000.0)]).unwrap();
    let dir = [1.0, 0.3, 0.2];
    let lin = IncidentWave::new(
        &facets,
        &m.nodes,
        hist.clone(),
        [-1.0, 0.0, 0.0],
        dir,
        300.0,
        2.0,
    )
    .unwrap();
    let quadw = IncidentWave::new_quadratic(
        &facets,
        &mids,
        &m.nodes,
        hist,
        [-1.0, 0.0, 0.0],
        dir,
        300.0,
        2.0,
    )
    .unwrap();
    let (mut fl, mut fq) = (vec![[0.0; 3]; m.nodes.len()], vec![[0.0; 3]; m.nodes.len()]);
    lin.apply(1.0, &mut fl);
    quadw.apply(1.0, &mut fq);
    let total =
        |f: &[[f64; 3]]| -> [f64; 3] { std::array::from_fn(|d| f.iter().map(|v| v[d]).sum()) };
    let (tl, tq) = (total(&fl), total(&fq));
    let scale = tl.iter().map(|c| c.abs()).fold(0.0, f64::max);
    assert!(scale > 0.0);
    for d in 0..3 {
        assert!((tl[d] - tq[d]).abs() < 1e-12 * scale, "{tl:?} vs {tq:?}");
    }
    // A corner touched only by quadratic facets gets nothing; their mid nodes get A/3 p.
    let mut lin_facet_node = vec![false; m.nodes.len()];
    for (f, md) in facets.iter().zip(&mids) {
        if md.is_none() {
            for &k in &f.nodes {
                lin_facet_node[k as usize] = true;
            }
        }
    }
    for (f, md) in facets.iter().zip(&mids) {
        if let Some(md) = md {
            for &k in &f.nodes {
                if !lin_facet_node[k as usize] {
                    assert_eq!(fq[k as usize], [0.0; 3]);
                }
            }
            let facing = (0..3).map(|d| dir[d] * f.normal[d]).sum::<f64>() < 0.0;
            if facing {
                assert!(md.iter().all(|&k| fq[k as usize] != [0.0; 3]));
            }
        }
    }
    let hf = ForceHistory::half_sine([1.0, 0.0, 0.0], 0.0, 1.0).unwrap();
    let patch =
        ForcePatch::new_quadratic(&m.nodes, &facets, &mids, [0.0, 0.01, 0.01], 0.015, hf).unwrap();
    assert!((patch.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let all_area: f64 = facets.iter().map(|f| f.area).sum();
    assert!(patch.area() > 0.0 && patch.area() <= all_area * (1.0 + 1e-12));
    assert!(
        patch.nodes.iter().any(|&k| k as usize >= x.len()),
        "mid nodes in the patch"
    );
}

/// A confined fluid column under gravity, quadratic tetrahedra only: a 10 × 40 × 10 mm
/// block on rollers (u_x = 0 on the x faces, u_z = 0 on the z faces, u_y = 0 at the
/// bottom) under a body force −m_I a on every node (a ramped over 2 ms, then held). The
/// static answer is hydrostatic, p = ρ a (L − y); the element pressures −tr σ/3, averaged
/// over 3–4 ms (the column rings about it), fit a slope within 1 % of −ρa and each is
/// within 2 % of ρ a L of the exact value at its centroid, for a near-incompressible
/// neo-Hookean (K/G = 2190) and for the brain (Ogden-2 + Prony-3, K/G ≈ 26 000 at rest).
#[test]
fn confined_fluid_column_carries_the_hydrostatic_gradient() {
    let size = [0.01, 0.04, 0.01];
    let n = [2, 8, 2];
    let x = block::nodes(n, size);
    let m = block::tet4_to_mixed(&x, &block::tetrahedra(n), |_| true);
    let on = |p: [f64; 3], k: usize| p[k].abs() < 1e-12 || (p[k] - size[k]).abs() < 1e-12;
    let sel = |f: &dyn Fn([f64; 3]) -> bool| -> Vec<u32> {
        (0..m.nodes.len() as u32)
            .filter(|&i| f(m.nodes[i as usize]))
            .collect()
    };
    let roller = |nodes: Vec<u32>, k: usize| VelocityConstraint {
        nodes,
        dofs: std::array::from_fn(|c| c == k),
        velocity: [0.0; 3],
    };
    let (rho, a, ramp) = (1040.0, 1000.0, 2e-3);
    for (name, mat, f) in [
        (
            "neo-Hookean",
            neo(5e5, 2.0 / 2.19e9, rho).1,
            Tet10Formulation::ElementPressure,
        ),
        ("brain", brain(), Tet10Formulation::ElementPressure),
        (
            "brain, nodal pressure",
            brain(),
            Tet10Formulation::NodalPressure,
        ),
        ("brain, composite", brain(), Tet10Formulation::Composite),
        (
            "brain, composite nodal",
            brain(),
            Tet10Formulation::CompositeNodal,
        ),
    ] {
        let config = SolverConfig {
            constraints: vec![
                roller(sel(&|p| on(p, 0)), 0),
                roller(sel(&|p| on(p, 2)), 2),
                roller(sel(&|p| p[1].abs() < 1e-12), 1),
            ],
            bulk_viscosity: Some(Default::default()),
            ..with(f)
        };
        let model = Model::new(solver_mesh(&m, 0), vec![mat], config).unwrap();
        let mass = model.mass().to_vec();
        let mut state = model.initial_state();
        let mut scratch = model.scratch();
        let ne = model.mesh().solid_count();
        let (mut sum, mut count) = (vec![0.0; ne], 0);
        while state.time() < 4e-3 {
            model
                .run(&mut state, &mut scratch, 1, |t, f| {
                    let g = a * (t / ramp).min(1.0);
                    for (fi, mi) in f.iter_mut().zip(&mass) {
                        fi[1] -= mi * g;
                    }
                })
                .unwrap();
            if state.time() > 3e-3 {
                for (e, s) in sum.iter_mut().enumerate() {
                    let sigma = scratch.solid_stress(e);
                    *s -= (sigma[0] + sigma[1] + sigma[2]) / 3.0;
                }
                count += 1;
            }
        }
        let scale = rho * a * size[1];
        let (mut sy, mut sp, mut syy, mut syp, mut worst) = (0.0, 0.0, 0.0, 0.0, 0.0f64);
        for (e, s) in sum.iter().enumerate() {
            let y = model.mesh().solid_centroid(e)[1];
            let p = s / count as f64;
            worst = worst.max((p - rho * a * (size[1] - y)).abs() / scale);
            (sy, sp, syy, syp) = (sy + y, sp + p, syy + y * y, syp + y * p);
        }
        let k = ne as f64;
        let slope = (k * syp - sy * sp) / (k * syy - sy * sy) / (-rho * a);
        eprintln!("{name}: slope / (−ρa) = {slope:.4}, worst error {worst:.4} ρaL");
        assert!((slope - 1.0).abs() < 0.01, "{name}: slope {slope}");
        assert!(worst < 0.02, "{name}: worst {worst}");
    }
}

/// Volume traded between linear simplices (the composite's sub-tetrahedra, or linear
/// tetrahedra). A block of a fluid-like solid (K = 10⁵ G, as CSF), its boundary fixed,
/// under random interior nodal forces: the static response of the continuum is isochoric
/// to O(G/K). Measured: the ratio of the RMS volumetric strain to the RMS deviatoric
/// strain of the simplices (volume-weighted).
fn traded_volume(m: &MixedBlock, size: [f64; 3], f: Tet10Formulation) -> f64 {
    use headmodel::solver::{tet10_composite::Reference, tet4};
    let nn = m.nodes.len();
    let g = 1e3;
    let free: Vec<usize> = (0..nn)
        .filter(|&i| !on_boundary(m.nodes[i], size))
        .flat_map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    let mut r = Lcg(3);
    let load: Vec<f64> = free.iter().map(|_| r.next()).collect();
    let model = Model::new(
        solver_mesh(m, 0),
        vec![linear_kg(1e5 * g, g, 1000.0)],
        with(f),
    )
    .unwrap();
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    let eps = 1e-9;
    let nf = free.len();
    let mut kmat = DMatrix::<f64>::zeros(nf, nf);
    for (c, &dof) in free.iter().enumerate() {
        let mut col = vec![0.0; 3 * nn];
        for s in [1.0, -1.0] {
            state.displacement[dof / 3][dof % 3] = s * eps;
            model.internal_forces(&mut state, &mut scratch).unwrap();
            for (i, fi) in scratch.internal().iter().enumerate() {
                for d in 0..3 {
                    col[3 * i + d] += s * fi[d];
                }
            }
        }
        state.displacement[dof / 3][dof % 3] = 0.0;
        for (row, &d) in free.iter().enumerate() {
            kmat[(row, c)] = col[d] / (2.0 * eps);
        }
    }
    let u = kmat
        .lu()
        .solve(&DVector::from_column_slice(&load))
        .expect("non-singular stiffness");
    let mut full = vec![[0.0; 3]; nn];
    for (row, &d) in free.iter().enumerate() {
        full[d / 3][d % 3] = u[row];
    }
    // Linear simplices: global nodes, reference gradients B0 (1/m), volume V0 (m³).
    let mut simplices: Vec<([u32; 4], [[f64; 3]; 4], f64)> = Vec::new();
    for conn in &m.tet10 {
        let re = Reference::new(&conn.map(|i| m.nodes[i as usize])).unwrap();
        for k in 0..8 {
            simplices.push((re.sub[k].map(|i| conn[i as usize]), re.b0[k], re.v0[k]));
        }
    }
    for conn in &m.tet {
        let (d, v) = tet4::volume_derivatives(&conn.map(|i| m.nodes[i as usize]));
        simplices.push((*conn, d.map(|g| g.map(|c| c / v)), v));
    }
    let (mut vol, mut dev) = (0.0, 0.0);
    for (nodes, b0, v0) in &simplices {
        let mut h = nalgebra::Matrix3::<f64>::zeros();
        for (&i, b) in nodes.iter().zip(b0) {
            h += nalgebra::Vector3::from(full[i as usize]) * nalgebra::RowVector3::from(*b);
        }
        let tr = h.trace();
        let d2 =
            (0.5 * (h + h.transpose()) - nalgebra::Matrix3::identity() * (tr / 3.0)).norm_squared();
        vol += v0 * tr * tr;
        dev += v0 * d2;
    }
    (vol / dev).sqrt()
}

/// The composite's sub-tetrahedra trade volume among themselves: with the corner pressure
/// (4 slots per interior corner against 8 sub-tetrahedra per element) more than with the
/// pressure on all 10 nodes, which matches the linear ANP tetrahedra on the grid of the
/// same nodes ([`traded_volume`]).
#[test]
fn all_node_pressure_holds_the_sub_tetrahedra_volumes() {
    let size = [6e-3; 3];
    let quad = block::tet4_to_mixed(
        &perturbed_block([3; 3], size, 0.15, 5),
        &block::tetrahedra([3; 3]),
        |_| true,
    );
    let lin = block::tet4_to_mixed(
        &perturbed_block([6; 3], size, 0.15, 5),
        &block::tetrahedra([6; 3]),
        |_| false,
    );
    assert_eq!(quad.nodes.len(), lin.nodes.len());
    let corner = traded_volume(&quad, size, Tet10Formulation::Composite);
    let nodal = traded_volume(&quad, size, Tet10Formulation::CompositeNodal);
    let anp = traded_volume(&lin, size, Tet10Formulation::default());
    println!(
        "volume traded (RMS volumetric / deviatoric strain, K/G = 1e5): composite corner \
         pressure {corner:.3e}, all-node pressure {nodal:.3e}; tet4 ANP on the same nodes \
         {anp:.3e}"
    );
    assert!(nodal < 0.8 * corner, "{nodal} vs {corner}");
    assert!(nodal < 1.1 * anp, "{nodal} vs {anp}");
}
