//! Conservative internal forces: the tangent stiffness K = ∂f_int/∂u at rest is symmetric
//! for every element formulation and every library material (a non-symmetric K has
//! complex eigenvalue pairs, a flutter that grows at any time step).

mod solver_common;

use headmodel::material::{Material, MaterialLibrary, Solid};
use headmodel::solver::block::{self, MixedBlock};
use headmodel::solver::{Mesh, Model, SolverConfig, Tet10Formulation, TetFormulation};
use nalgebra::DMatrix;
use solver_common::*;

fn library_solid(key: &str) -> Solid {
    match MaterialLibrary::default().get(key).unwrap() {
        Material::Solid(s) => s.clone(),
        Material::Membrane(_) => panic!("{key} is a membrane"),
    }
}

fn mixed(n: [usize; 3], size: [f64; 3], q: impl Fn(usize) -> bool) -> MixedBlock {
    let x = perturbed_block(n, size, 0.15, 7);
    block::tet4_to_mixed(&x, &block::tetrahedra(n), q)
}

/// Tangent at rest by central differences over the master dofs (ties applied, slave
/// forces to their ends), after the displacement has been held for `hold` further steps
/// (the relaxed tangent of a viscoelastic material); returns max |K_ij − K_ji| / max |K_ii|.
fn asymmetry(model: &Model, hold: usize) -> f64 {
    let mesh = model.mesh();
    let nn = mesh.nodes.len();
    let slave: Vec<bool> = (0..nn)
        .map(|n| mesh.ties.iter().any(|t| t.node as usize == n))
        .collect();
    let masters: Vec<usize> = (0..nn).filter(|&n| !slave[n]).collect();
    let nd = 3 * masters.len();
    let mut k = DMatrix::<f64>::zeros(nd, nd);
    let mut scratch = model.scratch();
    let h = 1e-9;
    for (j, &n) in masters.iter().enumerate() {
        for d in 0..3 {
            let mut fpm = Vec::new();
            for s in [1.0, -1.0] {
                let mut st = model.initial_state();
                st.displacement[n][d] = s * h;
                for t in &mesh.ties {
                    let (a, b) = (
                        st.displacement[t.ends[0] as usize],
                        st.displacement[t.ends[1] as usize],
                    );
                    st.displacement[t.node as usize] = [0, 1, 2].map(|c| 0.5 * (a[c] + b[c]));
                }
                for _ in 0..=hold {
                    model.internal_forces(&mut st, &mut scratch).unwrap();
                }
                let mut f = scratch.internal().to_vec();
                for t in &mesh.ties {
                    let m = std::mem::replace(&mut f[t.node as usize], [0.0; 3]);
                    for e in t.ends {
                        for c in 0..3 {
                            f[e as usize][c] += 0.5 * m[c];
                        }
                    }
                }
                fpm.push(f);
            }
            for (i, &m) in masters.iter().enumerate() {
                for c in 0..3 {
                    k[(3 * i + c, 3 * j + d)] = (fpm[0][m][c] - fpm[1][m][c]) / (2.0 * h);
                }
            }
        }
    }
    let kmax = k.diagonal().amax();
    (&k - k.transpose()).amax() / kmax
}

#[test]
fn tangent_is_symmetric_for_every_element_and_material() {
    let lib = MaterialLibrary::default();
    let keys: Vec<String> = lib
        .keys()
        .filter(|k| matches!(lib.get(k), Ok(Material::Solid(_))))
        .map(str::to_string)
        .collect();
    let n = [2, 2, 2];
    let size = [0.006; 3];
    let mut worst = Vec::new();
    for key in &keys {
        let mat = library_solid(key);
        // tet4 ANP and plain
        for tet in [
            TetFormulation::AverageNodalPressure { alpha: 0.0 },
            TetFormulation::Plain,
        ] {
            let m = mixed(n, size, |_| false);
            let mesh = Mesh {
                nodes: m.nodes.clone(),
                tet_material: vec![0; m.tet.len()],
                tet: m.tet.clone(),
                ..Mesh::default()
            };
            let cfg = SolverConfig {
                tet,
                ..SolverConfig::default()
            };
            let model = Model::new(mesh, vec![mat.clone()], cfg).unwrap();
            let a = asymmetry(&model, 0);
            println!("{key:>18} tet4 {tet:?}: {a:.3e}");
            worst.push((a, format!("{key} tet4 {tet:?}")));
        }
        for f in [
            Tet10Formulation::ElementPressure,
            Tet10Formulation::NodalPressure,
            Tet10Formulation::Composite,
            Tet10Formulation::CompositeNodal,
        ] {
            let m = mixed(n, size, |e| e % 2 == 1);
            let mesh = Mesh {
                nodes: m.nodes.clone(),
                tet_material: vec![0; m.tet.len()],
                tet: m.tet.clone(),
                tet10_material: vec![0; m.tet10.len()],
                tet10: m.tet10.clone(),
                ties: m.ties.clone(),
                ..Mesh::default()
            };
            let cfg = SolverConfig {
                tet10: f,
                ..SolverConfig::default()
            };
            let model = Model::new(mesh, vec![mat.clone()], cfg).unwrap();
            let a = asymmetry(&model, 0);
            println!("{key:>18} mixed {f:?}: {a:.3e}");
            worst.push((a, format!("{key} mixed {f:?}")));
        }
    }
    for (a, what) in &worst {
        assert!(*a < 1e-4, "{what}: asymmetry {a:.3e}");
    }
}

/// The relaxed tangent (displacement held for 20 times the shortest Prony relaxation time)
/// of the viscoelastic skull tables and diploë (TI + Prony-2) and of the scalp is symmetric
/// too: every Maxwell branch derives from an energy.
#[test]
fn relaxed_tangent_is_symmetric_for_viscoelastic_bone() {
    for key in ["skull_table", "skull_diploe", "skin_soft_tissue"] {
        let m = mixed([1, 1, 1], [0.006; 3], |_| false);
        let mesh = Mesh {
            nodes: m.nodes.clone(),
            tet_material: vec![0; m.tet.len()],
            tet: m.tet.clone(),
            ..Mesh::default()
        };
        let mat = library_solid(key);
        let tau = mat
            .prony()
            .unwrap()
            .tau
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let model = Model::new(mesh, vec![mat], SolverConfig::default()).unwrap();
        let hold = (20.0 * tau / model.dt()).ceil() as usize;
        let a = asymmetry(&model, hold);
        println!("{key:>18} relaxed after {hold} steps: {a:.3e}");
        assert!(a < 1e-4, "{key}: relaxed asymmetry {a:.3e}");
    }
}
