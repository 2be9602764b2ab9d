//! Hourglass energy per material and per structure: a checkerboard hourglass pattern on a
//! layered voxel block has, in every 1 mm cube, the stored energy ½ k0 a² with
//! k0 = κ E V Σ b² = 1.5 κ E h (E the material's initial Young's modulus), and the sums per
//! material and per structure are those of the elements.

mod solver_common;

use std::collections::BTreeMap;

use headmodel::anatomy::StructureTable;
use headmodel::material::{MaterialLibrary, SolidMaterial};
use headmodel::mesh::{build_mesh, MeshOptions};
use headmodel::solver::{from_mesh, hourglass_per_structure, SolverConfig};
use solver_common::*;

#[test]
fn hourglass_energy_per_material_and_structure() {
    let table = StructureTable::default_table();
    let labels = layered_labels(
        4,
        4,
        &[
            "cerebrum_white_matter",
            "cerebrum_white_matter",
            "skull_table",
            "skull_diploe",
            "skull_table",
            "skin",
        ],
    );
    let mut o = MeshOptions::with_element_size(1e-3);
    o.membranes = Some(Vec::new());
    let mesh = build_mesh(&labels, None, &table, &o).unwrap().0;
    let input = from_mesh(&mesh, &MaterialLibrary::default(), &table).unwrap();
    let young: Vec<f64> = input
        .materials
        .iter()
        .map(|m| {
            let mo = m.initial_moduli();
            9.0 * mo.bulk * mo.shear / (3.0 * mo.bulk + mo.shear)
        })
        .collect();
    let hex_material = input.mesh.hex_material.clone();
    let config = SolverConfig::default();
    let kappa = config.hourglass;
    let (model, mut state) = input.into_model(config).unwrap();
    // u_z = a (−1)^{i+j}: the ξη hourglass mode of every cube, amplitude a.
    let a = 1e-6;
    for (u, x) in state.displacement.iter_mut().zip(&model.mesh().nodes) {
        let (i, j) = ((x[0] / 1e-3).floor() as i64, (x[1] / 1e-3).floor() as i64);
        u[2] = if (i + j) % 2 == 0 { a } else { -a };
    }
    let mut scratch = model.scratch();
    model.step(&mut state, &mut scratch).unwrap();
    let per_elem = scratch.hex_hourglass_energy();
    for (e, (&eh, &m)) in per_elem.iter().zip(&hex_material).enumerate() {
        let want = 0.5 * 1.5 * kappa * young[m as usize] * 1e-3 * a * a;
        assert!(
            (eh / want - 1.0).abs() < 1e-9,
            "element {e}: {eh} vs {want}"
        );
    }
    let per_mat = model.hourglass_per_material(&scratch);
    assert_eq!(per_mat.len(), young.len());
    let mut by_hand = vec![0.0; young.len()];
    for (&eh, &m) in per_elem.iter().zip(&hex_material) {
        by_hand[m as usize] += eh;
    }
    assert_eq!(per_mat, by_hand);
    let total: f64 = per_mat.iter().sum();
    assert!((total / state.energies.hourglass - 1.0).abs() < 1e-12);
    let per_s = hourglass_per_structure(&mesh, &table, &model, &scratch).unwrap();
    let mut want: BTreeMap<String, f64> = BTreeMap::new();
    for (e, &eh) in per_elem.iter().enumerate() {
        let k = table.by_id(mesh.structure[e]).unwrap().key.clone();
        *want.entry(k).or_insert(0.0) += eh;
    }
    assert_eq!(per_s, want);
    assert_eq!(per_s.len(), 4, "{per_s:?}");
    // The skull table (stiff) holds more than the skin per element.
    assert!(per_s["skull_table"] > per_s["skin"]);
}

/// A gas (no shear stiffness) still resists hourglass modes: its hourglass stiffness uses
/// the bulk modulus K in place of Young's modulus, ½ k0 a² = 0.75 κ K h a² for a cube.
#[test]
fn gas_hourglass_uses_the_bulk_modulus() {
    use headmodel::material::gas::{GasProcess, IdealGas};
    use headmodel::material::Solid;
    use headmodel::solver::{block, Mesh, Model};
    let gas = IdealGas::new(
        "air",
        1.2,
        287.05,
        293.15,
        101_325.0,
        0.0,
        GasProcess::Isothermal,
        1.4,
    )
    .unwrap();
    let k = gas.initial_moduli().bulk;
    assert!(k > 9e4 && gas.initial_moduli().shear == 0.0);
    let h = 0.006;
    let n = [1, 1, 1];
    let mesh = Mesh {
        nodes: block::nodes(n, [h; 3]),
        hex: block::hexahedra(n),
        hex_material: vec![0],
        ..Mesh::default()
    };
    let config = SolverConfig::default();
    let kappa = config.hourglass;
    let model = Model::new(mesh, vec![Solid::IdealGas(gas)], config).unwrap();
    let mut state = model.initial_state();
    let a = 1e-5;
    for (u, x) in state.displacement.iter_mut().zip(&model.mesh().nodes) {
        let (i, j) = ((x[0] / h).round() as i64, (x[1] / h).round() as i64);
        u[2] = if (i + j) % 2 == 0 { a } else { -a };
    }
    let mut scratch = model.scratch();
    model.step(&mut state, &mut scratch).unwrap();
    let want = 0.75 * kappa * k * h * a * a;
    let got = state.energies.hourglass;
    assert!((got / want - 1.0).abs() < 1e-9, "{got} vs {want}");
}
