//! The material library (issue 4): every Table A1 entry, the structure mapping, thickness
//! defaults, user overrides with clear errors, TI stiffness = inverse compliance and PD.

use std::io::Write;

use headmodel::material::{Material, MaterialError, MaterialLibrary, Solid};
use nalgebra::Matrix6;

const TABLE_A1_KEYS: [&str; 14] = [
    "skin_soft_tissue",
    "muscle",
    "brain_white",
    "brain_grey",
    "csf",
    "membrane",
    "air",
    "skull_table",
    "skull_diploe",
    "mandible",
    "vertebra",
    "disc",
    "optic",
    "bridging_vein",
];

#[test]
fn every_table_a1_entry_is_present_and_valid() {
    let lib = MaterialLibrary::default();
    let keys: Vec<&str> = lib.keys().collect();
    for k in TABLE_A1_KEYS {
        assert!(keys.contains(&k), "missing {k}");
    }
    assert_eq!(keys.len(), TABLE_A1_KEYS.len());
    // Spot values (SI) from materials.md.
    assert_eq!(lib.get("brain_grey").unwrap().density(), 1040.0);
    assert_eq!(lib.get("skull_table").unwrap().density(), 1841.0);
    let Material::Solid(s) = lib.get("brain_white").unwrap() else {
        panic!()
    };
    let p = s.prony().unwrap();
    assert_eq!(p.g, vec![0.0087, 0.001, 0.965]);
    assert_eq!(p.tau, vec![7.38, 0.0572, 2.52e-4]);
}

#[test]
fn every_table1_structure_maps_to_a_material() {
    let lib = MaterialLibrary::default();
    let s = lib.structures();
    assert_eq!(s.len(), 33, "Table 1 lists 33 structures");
    for (structure, key) in s {
        assert!(lib.get(key).is_ok(), "{structure} → {key}");
    }
    assert_eq!(
        lib.material_for_structure("cerebrum_white_matter")
            .unwrap()
            .0,
        "brain_white"
    );
    assert_eq!(
        lib.material_for_structure("cerebellum_grey_matter")
            .unwrap()
            .0,
        "brain_grey"
    );
    assert_eq!(
        lib.material_for_structure("frontal_sinus").unwrap().0,
        "air"
    );
    assert_eq!(
        lib.material_for_structure("dura_mater").unwrap().0,
        "membrane"
    );
    assert!(lib.material_for_structure("nonexistent").is_err());
    // Shell thickness defaults (assumptions).
    assert_eq!(lib.membrane_thickness("dura_mater"), Some(1.0e-3));
    assert_eq!(lib.membrane_thickness("sclera"), Some(0.8e-3));
    assert_eq!(lib.membrane_thickness("venous_sinus_walls"), Some(0.5e-3));
    assert_eq!(lib.membrane_thickness("skin"), None);
    for s in lib.membrane_thicknesses().keys() {
        assert!(
            lib.structures().contains_key(s),
            "thickness for unknown structure {s}"
        );
    }
}

#[test]
fn ti_stiffness_is_the_inverse_compliance_and_positive_definite() {
    let lib = MaterialLibrary::default();
    for key in ["skull_table", "skull_diploe", "mandible", "vertebra"] {
        let Material::Solid(Solid::TransverselyIsotropic(m)) = lib.get(key).unwrap() else {
            panic!("{key}")
        };
        let c = m.base().stiffness();
        let s = m.base().compliance();
        let err = (c * s - Matrix6::identity()).norm();
        assert!(err < 1e-12, "{key}: |C S − I| = {err:e}");
        let w = c.symmetric_eigen().eigenvalues;
        assert!(w.iter().all(|&x| x > 0.0), "{key}: eigenvalues {w}");
        assert!((c - c.transpose()).norm() < 1e-9 * c.norm());
        // Transverse isotropy of the data: G12 = E1/(2(1 + ν12)) within 1 %.
        let e1 = 1.0 / s[(0, 0)];
        let nu12 = -s[(0, 1)] * e1;
        let g12 = 1.0 / s[(5, 5)];
        assert!(
            (g12 - e1 / (2.0 * (1.0 + nu12))).abs() < 0.01 * g12,
            "{key}"
        );
    }
}

fn write_tmp(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::NamedTempFile::new().unwrap();
    f.write_all(text.as_bytes()).unwrap();
    f
}

#[test]
fn user_file_overrides_entries() {
    let f = write_tmp(
        r#"{ "materials": { "brain_grey": { "model": "neo_hookean", "density": 1050.0,
               "c10": 1000.0, "d1": 1e-9 },
             "my_gel": { "model": "linear_elastic", "density": 1000.0, "young": 5e3, "poisson": 0.45 } },
             "structures": { "eyes": "my_gel" },
             "membrane_thickness": { "values_m": { "dura_mater": 0.0007 } } }"#,
    );
    let lib = MaterialLibrary::from_file(f.path()).unwrap();
    assert_eq!(lib.get("brain_grey").unwrap().density(), 1050.0);
    assert_eq!(lib.spec("brain_grey").unwrap().model_name(), "neo_hookean");
    assert_eq!(lib.material_for_structure("eyes").unwrap().0, "my_gel");
    assert_eq!(lib.membrane_thickness("dura_mater"), Some(0.0007));
    // Untouched entries stay.
    assert_eq!(lib.get("brain_white").unwrap().density(), 1040.0);
    assert_eq!(lib.membrane_thickness("falx_cerebri"), Some(0.001));
}

#[test]
fn bad_user_input_names_file_entry_and_parameter() {
    let cases = [
        (
            r#"{ "materials": { "brain_grey": { "model": "ogden", "density": 1040.0, "mu": [1e3], "alpha": [2.0], "d1": 1e-9, "prony": { "g": [0.6, 0.5], "tau": [1.0, 2.0] } } } }"#,
            vec!["materials.brain_grey", "prony.g", "sum"],
        ),
        (
            r#"{ "materials": { "x": { "model": "ogden", "density": 1040.0, "mu": [1e3], "alpha": [2.0], "d1": -1.0 } } }"#,
            vec!["materials.x", "d1"],
        ),
        (
            r#"{ "materials": { "x": { "model": "ogden", "density": 1040.0, "mu": [1e3], "alpha": [0.0], "d1": 1e-9 } } }"#,
            vec!["alpha[0]"],
        ),
        (
            r#"{ "materials": { "bone": { "model": "transversely_isotropic", "density": 1800.0, "e1": 1e9, "e3": 1e9, "nu12": 0.3, "nu13": 0.9, "g12": 4e8, "g13": 4e8 } } }"#,
            vec!["materials.bone", "nu13", "positive definite"],
        ),
        (
            r#"{ "materials": { "x": { "model": "neo_hookean", "density": 1.0, "c10": 1.0, "d1": 1.0, "colour": "red" } } }"#,
            vec!["materials.x", "colour"],
        ),
        (
            r#"{ "materials": { "x": { "model": "plasticine", "density": 1.0 } } }"#,
            vec!["materials.x", "plasticine"],
        ),
        (
            r#"{ "structures": { "skin": "no_such_material" } }"#,
            vec!["structures.skin", "no_such_material"],
        ),
        (
            r#"{ "membrane_thickness": { "values_m": { "dura_mater": -1.0 } } }"#,
            vec!["dura_mater"],
        ),
        (r#"{ "materialz": {} }"#, vec!["materialz", "unknown"]),
        (r#"{ "materials": "#, vec!["<document>"]),
    ];
    for (text, needles) in cases {
        let f = write_tmp(text);
        let e = MaterialLibrary::from_file(f.path()).unwrap_err();
        let msg = e.to_string();
        let fname = f.path().display().to_string();
        assert!(msg.contains(&fname), "{msg} lacks the file name");
        for n in needles {
            assert!(msg.contains(n), "`{msg}` lacks `{n}`");
        }
    }
    let e = MaterialLibrary::from_file("/nonexistent/dir/m.json").unwrap_err();
    assert!(matches!(e, MaterialError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/dir/m.json"));
    let e = MaterialLibrary::default()
        .get("brain_gray")
        .unwrap_err()
        .to_string();
    assert!(e.contains("brain_gray") && e.contains("brain_grey"), "{e}");
}
