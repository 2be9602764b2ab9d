//! Near-incompressible locking: the thick-walled cylinder under internal pressure (Lamé), in
//! plane strain, K/G = 26 000 (the brain's ratio). The exact solution is nearly isochoric and
//! not linear, the classic volumetric-locking benchmark. The static stiffness of the
//! discretisation is assembled column by column from the solver's internal forces (central
//! differences at small strain, where the SVK material is linear) and solved densely.
//!
//! Exact inner-wall displacement (plane strain, ν = (3K − 2G)/(2(3K + G))):
//! u_r(a) = (1 + ν) p a² / (E (b² − a²)) · [(1 − 2ν) a + b²/a].

mod solver_common;

use headmodel::solver::{block, Mesh, Model, SolverConfig, TetFormulation};
use nalgebra::{DMatrix, DVector};
use solver_common::*;

const A: f64 = 0.02;
const B: f64 = 0.04;
const G: f64 = 1000.0;
const RATIO: f64 = 26_000.0;
const P: f64 = 10.0;
const NR: usize = 8;
const NT: usize = 16;
const T: f64 = 0.002;
const ALPHA: f64 = 0.2;

fn exact() -> f64 {
    let k = RATIO * G;
    let e = 9.0 * k * G / (3.0 * k + G);
    let nu = (3.0 * k - 2.0 * G) / (2.0 * (3.0 * k + G));
    (1.0 + nu) * P * A * A / (e * (B * B - A * A)) * ((1.0 - 2.0 * nu) * A + B * B / A)
}

/// Quarter annulus r ∈ [A, B], θ ∈ [0, π/2], z ∈ [0, T], mapped from a block.
fn annulus_nodes() -> Vec<[f64; 3]> {
    let n = [NR, NT, 1];
    block::nodes(n, [1.0, 1.0, 1.0])
        .into_iter()
        .map(|p| {
            let r = A + (B - A) * p[0];
            let th = std::f64::consts::FRAC_PI_2 * p[1];
            [r * th.cos(), r * th.sin(), T * p[2]]
        })
        .collect()
}

/// Mean inner-wall radial displacement of the static solution, and the RMS deviation of the
/// tetrahedra's mean stress from the exact, uniform plane-strain value 2(1 + ν)A/3,
/// A = p a²/(b² − a²), relative to it (the checkerboard measure).
fn solve(mesh: Mesh, config: SolverConfig) -> (f64, f64, f64) {
    let n = [NR, NT, 1];
    let nodes = mesh.nodes.clone();
    let model = Model::new(mesh, vec![linear_kg(RATIO * G, G, 1000.0)], config).unwrap();
    let nn = nodes.len();
    // Free dofs: no u_z; u_y = 0 on θ = 0; u_x = 0 on θ = π/2.
    let mut free = Vec::new();
    for k in 0..=1 {
        for j in 0..=NT {
            for i in 0..=NR {
                let id = block::node_index(n, i, j, k) as usize;
                if j != NT {
                    free.push(3 * id);
                }
                if j != 0 {
                    free.push(3 * id + 1);
                }
            }
        }
    }
    // Pressure on the inner wall: each facet's force p · area · n, a quarter to each node.
    let mut f = vec![0.0; 3 * nn];
    for j in 0..NT {
        let ids = [
            block::node_index(n, 0, j, 0),
            block::node_index(n, 0, j + 1, 0),
            block::node_index(n, 0, j, 1),
            block::node_index(n, 0, j + 1, 1),
        ];
        let (p0, p1) = (nodes[ids[0] as usize], nodes[ids[1] as usize]);
        // Outward (away from the axis) normal of the chord times its length and T.
        let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
        let force = [P * dy * T, -P * dx * T];
        for id in ids {
            f[3 * id as usize] += 0.25 * force[0];
            f[3 * id as usize + 1] += 0.25 * force[1];
        }
    }
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    let eps = 1e-9;
    let nf = free.len();
    let mut kmat = DMatrix::<f64>::zeros(nf, nf);
    let mut col = vec![0.0; 3 * nn];
    for (c, &dof) in free.iter().enumerate() {
        for (s, sign) in [(1.0, 1.0), (-1.0, -1.0)] {
            state.displacement[dof / 3][dof % 3] = s * eps;
            model.internal_forces(&mut state, &mut scratch).unwrap();
            for (m, fi) in scratch.internal().iter().enumerate() {
                for d in 0..3 {
                    if sign > 0.0 {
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
    let rhs = DVector::from_iterator(nf, free.iter().map(|&d| f[d]));
    let u = kmat.lu().solve(&rhs).expect("non-singular stiffness");
    let mut full = vec![0.0; 3 * nn];
    for (r, &d) in free.iter().enumerate() {
        full[d] = u[r];
    }
    // Stresses of the linearised problem: evaluate at a scaled-down copy of the solution
    // (the SVK material adds K·O(|∇u|²) to the pressure at full size) and scale back.
    let scale = 1e-4;
    for (m, u) in state.displacement.iter_mut().enumerate() {
        *u = [full[3 * m], full[3 * m + 1], full[3 * m + 2]].map(|c| c * scale);
    }
    model.internal_forces(&mut state, &mut scratch).unwrap();
    let k = RATIO * G;
    let nu = (3.0 * k - 2.0 * G) / (2.0 * (3.0 * k + G));
    let mean_exact = 2.0 * (1.0 + nu) * P * A * A / (B * B - A * A) / 3.0;
    let nt = model.mesh().tet.len();
    let dev = (0..nt)
        .map(|e| {
            let s = scratch.tet_stress(e);
            ((s[0] + s[1] + s[2]) / (3.0 * scale) - mean_exact).powi(2)
        })
        .sum::<f64>();
    let avg = (0..nt)
        .map(|e| {
            let s = scratch.tet_stress(e);
            (s[0] + s[1] + s[2]) / (3.0 * scale)
        })
        .sum::<f64>()
        / nt.max(1) as f64;
    let rms = if nt > 0 {
        (dev / nt as f64).sqrt() / mean_exact
    } else {
        0.0
    };
    let mut sum = 0.0;
    let mut cnt = 0.0;
    for k in 0..=1 {
        for j in 0..=NT {
            let id = block::node_index(n, 0, j, k) as usize;
            let x = nodes[id];
            let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
            sum += (full[3 * id] * x[0] + full[3 * id + 1] * x[1]) / r;
            cnt += 1.0;
        }
    }
    (sum / cnt, rms, avg / mean_exact)
}

fn tet_mesh() -> Mesh {
    let t = block::tetrahedra([NR, NT, 1]);
    Mesh {
        nodes: annulus_nodes(),
        tet_material: vec![0; t.len()],
        tet: t,
        ..Mesh::default()
    }
}

#[test]
fn nodal_pressure_tet4_does_not_lock_plain_tet4_does() {
    let ur = exact();
    let (anp, anp_rms, anp_avg) = solve(
        tet_mesh(),
        SolverConfig {
            tet: TetFormulation::AverageNodalPressure { alpha: 0.0 },
            ..SolverConfig::default()
        },
    );
    let (blend, blend_rms, _) = solve(
        tet_mesh(),
        SolverConfig {
            tet: TetFormulation::AverageNodalPressure { alpha: ALPHA },
            ..SolverConfig::default()
        },
    );
    let (plain, plain_rms, plain_avg) = solve(
        tet_mesh(),
        SolverConfig {
            tet: TetFormulation::Plain,
            ..SolverConfig::default()
        },
    );
    let (hex, _, _) = {
        let h = block::hexahedra([NR, NT, 1]);
        solve(
            Mesh {
                nodes: annulus_nodes(),
                hex_material: vec![0; h.len()],
                hex: h,
                ..Mesh::default()
            },
            SolverConfig::default(),
        )
    };
    println!(
        "Lamé cylinder, K/G = {RATIO}: exact u_r(a) = {ur:.6e} m; ANP tet4 {anp:.6e} ({:.2} %), \
         plain tet4 {plain:.6e} ({:.2} %), hex8 one-point {hex:.6e} ({:.2} %)",
        100.0 * (anp / ur - 1.0),
        100.0 * (plain / ur - 1.0),
        100.0 * (hex / ur - 1.0)
    );
    println!(
        "  ANP α = {ALPHA}: {blend:.6e} ({:.2} %); element mean stress: average / exact = \
         {anp_avg:.3} (ANP), {plain_avg:.3} (plain); RMS deviation / exact: ANP {:.0} %, \
         ANP α = {ALPHA} {:.0} %, plain {:.0} %",
        100.0 * (blend / ur - 1.0),
        100.0 * anp_rms,
        100.0 * blend_rms,
        100.0 * plain_rms
    );
    assert!(
        (anp / ur - 1.0).abs() < 0.05,
        "ANP tet4 {anp} vs exact {ur}"
    );
    // The pressure level is right with nodal pressure, wrong with plain tet4; element
    // pressures still oscillate around it (equal-order nodal pressure is not inf–sup
    // stable), less than with plain tet4. This is reported, not hidden.
    assert!(
        (anp_avg - 1.0).abs() < 0.1,
        "ANP mean pressure level {anp_avg}"
    );
    assert!(
        plain_rms > 3.0 * anp_rms,
        "plain {plain_rms} vs ANP {anp_rms}"
    );
    // The blend puts α K back on the element's own volume change: at K/G = 26 000 even
    // α = 0.2 locks again (α must be ≪ G/K to keep the benefit).
    assert!(blend < anp, "blend {blend} vs ANP {anp}");
    // Plain tet4 is too stiff by an order of magnitude more than ANP on this mesh (26 % here;
    // the Kuhn pattern leaves it some volume-preserving modes, so it does not lock fully).
    assert!(plain < 0.85 * ur, "plain tet4 should lock: {plain} vs {ur}");
    assert!((plain / ur - 1.0).abs() > 10.0 * (anp / ur - 1.0).abs());
    assert!((hex / ur - 1.0).abs() < 0.05, "hex8 {hex} vs exact {ur}");
}
