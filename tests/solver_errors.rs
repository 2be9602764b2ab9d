//! Typed errors: inverted elements, bad input.

mod solver_common;

use headmodel::solver::{
    block, ElementKind, Mesh, Model, SolverConfig, SolverError, VelocityConstraint,
};
use solver_common::*;

fn two_hex_mesh() -> Mesh {
    let hex = block::hexahedra([2, 1, 1]);
    Mesh {
        nodes: block::nodes([2, 1, 1], [0.02, 0.01, 0.01]),
        hex_material: vec![0; 2],
        hex,
        ..Mesh::default()
    }
}

#[test]
fn inverted_hexahedron_is_named_with_its_time() {
    let mesh = two_hex_mesh();
    // Drive the top far corner of the second hex (node (2,1,1)) down through its element.
    let corner = block::node_index([2, 1, 1], 2, 1, 1);
    let v = -50.0;
    // All other nodes fixed, so that only the second hex deforms.
    let others: Vec<u32> = (0..12).filter(|&n| n != corner).collect();
    let config = SolverConfig {
        constraints: vec![
            VelocityConstraint::fixed(others),
            VelocityConstraint {
                nodes: vec![corner],
                dofs: [true, true, true],
                velocity: [0.0, 0.0, v],
            },
        ],
        check_interval: 5,
        ..SolverConfig::default()
    };
    let model = Model::new(mesh, vec![linear(1e5, 0.3, 1000.0)], config).unwrap();
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    let err = model
        .run(&mut state, &mut scratch, 100_000, |_, _| {})
        .unwrap_err();
    match err {
        SolverError::InvertedElement {
            kind,
            element,
            time,
            jacobian,
        } => {
            assert_eq!(kind, ElementKind::Hex8);
            assert_eq!(element, 1);
            assert!(jacobian <= 0.0);
            // The corner has moved at least ~ the element height by then.
            assert!(
                time * v.abs() > 0.005 && time < state.time() + 1e-12,
                "t = {time}"
            );
            println!("{err}");
        }
        e => panic!("unexpected {e:?}"),
    }
}

#[test]
fn inverted_tetrahedron_is_named() {
    // Two tetrahedra sharing the face (0, 1, 2); the apex of the second is driven through it.
    let nodes = vec![
        [0.0, 0.0, 0.0],
        [0.01, 0.0, 0.0],
        [0.0, 0.01, 0.0],
        [0.0, 0.0, -0.01],
        [0.003, 0.003, 0.01],
    ];
    let mesh = Mesh {
        nodes,
        tet: vec![[0, 2, 1, 3], [0, 1, 2, 4]],
        tet_material: vec![0, 0],
        ..Mesh::default()
    };
    let config = SolverConfig {
        constraints: vec![
            VelocityConstraint::fixed(vec![0, 1, 2, 3]),
            VelocityConstraint {
                nodes: vec![4],
                dofs: [true; 3],
                velocity: [0.0, 0.0, -20.0],
            },
        ],
        check_interval: 7,
        ..SolverConfig::default()
    };
    let model = Model::new(mesh, vec![linear(1e5, 0.3, 1000.0)], config).unwrap();
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    let err = model
        .run(&mut state, &mut scratch, 100_000, |_, _| {})
        .unwrap_err();
    let SolverError::InvertedElement {
        kind,
        element,
        time,
        jacobian,
    } = err
    else {
        panic!("unexpected {err:?}")
    };
    assert_eq!((kind, element), (ElementKind::Tet4, 1));
    assert!(jacobian <= 0.0);
    // J = 1 − 20 t / 0.01 reaches 0 at t = 0.5 ms: found at the first step past it.
    assert!(
        time >= 5e-4 - 1e-12 && time < 5e-4 + 2.0 * model.dt(),
        "t = {time}"
    );
}

#[test]
fn bad_input_is_named() {
    let mat = || vec![linear(1e5, 0.3, 1000.0)];
    let mut m = two_hex_mesh();
    m.hex[1][3] = 99;
    let e = Model::new(m, mat(), SolverConfig::default()).unwrap_err();
    assert!(e.to_string().contains("hex 1 node 3"), "{e}");

    let mut m = two_hex_mesh();
    m.hex[0].swap(0, 4);
    m.hex[0].swap(1, 5);
    m.hex[0].swap(2, 6);
    m.hex[0].swap(3, 7);
    let e = Model::new(m, mat(), SolverConfig::default()).unwrap_err();
    assert!(
        e.to_string().contains("hex 0") && e.to_string().contains("volume"),
        "{e}"
    );

    let mut m = two_hex_mesh();
    m.hex_material[1] = 4;
    let e = Model::new(m, mat(), SolverConfig::default()).unwrap_err();
    assert!(e.to_string().contains("hex 1 material"), "{e}");

    let e = Model::new(
        two_hex_mesh(),
        mat(),
        SolverConfig {
            dt: Some(1.0),
            ..SolverConfig::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, SolverError::UnstableTimeStep { .. }), "{e}");

    let mut m = two_hex_mesh();
    m.nodes.push([1.0, 1.0, 1.0]);
    let e = Model::new(m, mat(), SolverConfig::default()).unwrap_err();
    assert!(e.to_string().contains("node 12"), "{e}");
}
