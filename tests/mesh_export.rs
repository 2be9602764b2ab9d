//! The Abaqus, Gmsh and LS-DYNA exports read back by small independent parsers: exact
//! counts, set names, the material blocks and the orientations (issue 3, exports).
//! (meshio reads the .msh and .inp in tests/python/test_mesh_exports.py; it has no
//! LS-DYNA reader, so the .k is checked here only.)

use std::collections::BTreeMap;

use headmodel::anatomy::StructureTable;
use headmodel::image::{axis_aligned_affine, LabelVolume, Volume};
use headmodel::material::{MaterialLibrary, MaterialSpec};
use headmodel::mesh::abaqus::write_inp_to;
use headmodel::mesh::gmsh::write_msh_to;
use headmodel::mesh::lsdyna::write_k_to;
use headmodel::mesh::{build_mesh, write_inp, write_k, write_msh, Mesh, MeshOptions};

const MM: f64 = 1e-3;

fn id(key: &str) -> u8 {
    StructureTable::default_table().id(key).unwrap()
}

/// 5×2×2 voxels of 1 mm along x: skull table | white matter | eyes | optic nerves |
/// venous sinuses, with the frontal sinus at (4, 1, 1); membranes sclera, dura mater and
/// venous-sinus walls.
fn sample() -> Mesh {
    let keys = [
        "skull_table",
        "cerebrum_white_matter",
        "eyes",
        "optic_nerves",
        "venous_sinuses",
    ];
    let ids: Vec<u8> = keys.iter().map(|k| id(k)).collect();
    let fs = id("frontal_sinus");
    let mut v: LabelVolume =
        Volume::new([5, 2, 2], axis_aligned_affine([MM; 3], [0.0; 3]), 0u8).unwrap();
    for k in 0..2 {
        for j in 0..2 {
            for (i, &si) in ids.iter().enumerate() {
                v.set(i, j, k, if (i, j, k) == (4, 1, 1) { fs } else { si });
            }
        }
    }
    let mut o = MeshOptions::with_element_size(MM);
    o.membranes = Some(vec![
        "sclera".into(),
        "dura_mater".into(),
        "venous_sinus_walls".into(),
    ]);
    let (m, _) = build_mesh(&v, None, &StructureTable::default_table(), &o).unwrap();
    m
}

/// Keyword blocks of an Abaqus file: (keyword line, data lines), comments dropped.
fn blocks(text: &str) -> Vec<(String, Vec<String>)> {
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    for line in text.lines() {
        if line.starts_with("**") {
            continue;
        }
        if line.starts_with('*') {
            out.push((line.to_string(), Vec::new()));
        } else if let Some(b) = out.last_mut() {
            b.1.push(line.to_string());
        }
    }
    out
}

fn nums(lines: &[String]) -> Vec<f64> {
    lines
        .iter()
        .flat_map(|l| l.split(',').map(|t| t.trim().to_string()))
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().unwrap())
        .collect()
}

fn param<'a>(kw: &'a str, name: &str) -> Option<&'a str> {
    kw.split(',')
        .map(str::trim)
        .find_map(|p| p.strip_prefix(&format!("{name}=")))
}

#[test]
fn sample_mesh_has_the_hand_counted_cells() {
    let m = sample();
    assert_eq!((m.nodes.len(), m.solids.len()), (54, 20));
    let n = |k: &str| m.shell_set(k).map_or(0, |s| s.ids.len());
    assert_eq!(
        (n("sclera"), n("dura_mater"), n("venous_sinus_walls")),
        (16, 4, 14)
    );
    assert_eq!(m.exterior.len(), 2 * 4 + 4 * 10);
}

#[test]
fn abaqus_elements_sets_surface_and_sections() {
    let m = sample();
    let lib = MaterialLibrary::default();
    let mut buf = Vec::new();
    write_inp_to(&mut buf, &m, &lib).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let b = blocks(&text);
    let node = b.iter().find(|(k, _)| k == "*NODE").unwrap();
    assert_eq!(node.1.len(), 54);
    // Node 1 at the corner of voxel 0 (centre at the origin): (−0.5, −0.5, −0.5) mm.
    assert_eq!(nums(&node.1[..1]), [1.0, -0.5e-3, -0.5e-3, -0.5e-3]);
    // Element blocks: type, set name and count.
    let mut elems: Vec<(String, String, usize)> = Vec::new();
    for (k, d) in &b {
        if k.starts_with("*ELEMENT,") {
            let ty = param(k, "TYPE").unwrap().to_string();
            let set = param(k, "ELSET").unwrap().to_string();
            elems.push((ty, set, d.len()));
        }
    }
    let want: Vec<(String, String, usize)> = [
        ("C3D8R", "skull_table", 4),
        ("C3D8R", "frontal_sinus", 1),
        ("C3D8R", "cerebrum_white_matter", 4),
        ("C3D8R", "eyes", 4),
        ("C3D8R", "optic_nerves", 4),
        ("C3D8R", "venous_sinuses", 3),
        ("M3D4R", "venous_sinus_walls", 14),
        ("M3D4R", "dura_mater", 4),
        ("M3D4R", "sclera", 16),
    ]
    .iter()
    .map(|(a, b, c)| (a.to_string(), b.to_string(), *c))
    .collect();
    assert_eq!(elems, want);
    // Node sets: one per structure and membrane, with the mesh's sizes.
    let nsets: BTreeMap<String, usize> = b
        .iter()
        .filter(|(k, _)| k.starts_with("*NSET"))
        .map(|(k, d)| (param(k, "NSET").unwrap().to_string(), nums(d).len()))
        .collect();
    assert_eq!(nsets.len(), 9);
    for s in &m.node_sets {
        assert_eq!(nsets[&s.name], s.ids.len(), "{}", s.name);
    }
    assert_eq!(nsets["eyes"], 18);
    // Exterior: 2·4 faces normal to x, 10 on each of the four other sides.
    let mut ext = BTreeMap::new();
    for (k, d) in &b {
        if let Some(s) = param(k, "ELSET").filter(|s| s.starts_with("exterior_S")) {
            if k.starts_with("*ELSET") {
                ext.insert(s.to_string(), nums(d).len());
            }
        }
    }
    let ext: Vec<usize> = (1..=6).map(|i| ext[&format!("exterior_S{i}")]).collect();
    assert_eq!(ext, [10, 10, 10, 4, 10, 4]);
    let surf = b.iter().find(|(k, _)| k.starts_with("*SURFACE")).unwrap();
    assert_eq!(param(&surf.0, "NAME"), Some("exterior"));
    assert_eq!(surf.1.len(), 6);
    assert_eq!(surf.1[2], "exterior_S3, S3");
    // Interface surfaces on the lower-id side: skull table | white matter on the +x faces
    // (S4) of the 4 skull elements; frontal sinus | venous sinuses on S3 and S1 of the one
    // sinus element.
    let surfaces: Vec<(String, Vec<String>)> = b
        .iter()
        .filter(|(k, _)| k.starts_with("*SURFACE"))
        .map(|(k, d)| (param(k, "NAME").unwrap().to_string(), d.clone()))
        .collect();
    let names: Vec<&str> = surfaces.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "exterior",
            "if_skull_table__cerebrum_white_matter",
            "if_frontal_sinus__optic_nerves",
            "if_frontal_sinus__venous_sinuses",
            "if_cerebrum_white_matter__eyes",
            "if_eyes__optic_nerves",
            "if_optic_nerves__venous_sinuses",
        ]
    );
    assert_eq!(
        surfaces[1].1,
        ["if_skull_table__cerebrum_white_matter_S4, S4"]
    );
    assert_eq!(
        surfaces[3].1,
        [
            "if_frontal_sinus__venous_sinuses_S1, S1",
            "if_frontal_sinus__venous_sinuses_S3, S3"
        ]
    );
    let elset = |name: &str| {
        b.iter()
            .find(|(k, _)| k.starts_with("*ELSET") && param(k, "ELSET") == Some(name))
            .map(|(_, d)| nums(d))
            .unwrap()
    };
    assert_eq!(elset("if_skull_table__cerebrum_white_matter_S4").len(), 4);
    assert_eq!(elset("if_optic_nerves__venous_sinuses_S4").len(), 3);
    let fs_el = m.element_set("frontal_sinus").unwrap().ids[0] as f64 + 1.0;
    assert_eq!(elset("if_frontal_sinus__optic_nerves_S6"), [fs_el]);
    // Solid sections: one per structure with its library material; the TI ones oriented.
    let sections: Vec<(String, String, Option<String>)> = b
        .iter()
        .filter(|(k, _)| k.starts_with("*SOLID SECTION"))
        .map(|(k, _)| {
            (
                param(k, "ELSET").unwrap().to_string(),
                param(k, "MATERIAL").unwrap().to_string(),
                param(k, "ORIENTATION").map(str::to_string),
            )
        })
        .collect();
    assert_eq!(sections.len(), 6);
    assert!(sections.contains(&(
        "skull_table".into(),
        "skull_table".into(),
        Some("ori_skull_table".into())
    )));
    assert!(sections.contains(&("cerebrum_white_matter".into(), "brain_white".into(), None)));
    assert!(sections.contains(&("frontal_sinus".into(), "air".into(), None)));
    // Membrane sections with the library thicknesses; the HGO walls split by normal axis
    // (x: 6, y: 4, z: 4 shells).
    let mem: BTreeMap<String, (String, f64)> = b
        .iter()
        .filter(|(k, _)| k.starts_with("*MEMBRANE SECTION"))
        .map(|(k, d)| {
            (
                param(k, "ELSET").unwrap().to_string(),
                (param(k, "MATERIAL").unwrap().to_string(), nums(d)[0]),
            )
        })
        .collect();
    assert_eq!(mem["sclera"], ("optic".to_string(), 0.0008));
    assert_eq!(mem["dura_mater"], ("membrane".to_string(), 0.001));
    for axis in ["x", "y", "z"] {
        assert_eq!(
            mem[&format!("venous_sinus_walls_n{axis}")],
            ("bridging_vein".to_string(), 0.0005)
        );
    }
    let split: Vec<usize> = ["x", "y", "z"]
        .iter()
        .map(|a| {
            let name = format!("venous_sinus_walls_n{a}");
            let set = b
                .iter()
                .find(|(k, _)| k.starts_with("*ELSET") && param(k, "ELSET") == Some(&name))
                .unwrap();
            nums(&set.1).len()
        })
        .collect();
    assert_eq!(split, [6, 4, 4]);
    // The skull-table distribution: one line per element, a × b = the material axis.
    let dist = b
        .iter()
        .find(|(k, _)| {
            k.starts_with("*DISTRIBUTION,") && param(k, "NAME") == Some("axes_skull_table")
        })
        .unwrap();
    assert_eq!(dist.1.len(), 1 + 4);
    for line in &dist.1[1..] {
        let v = nums(std::slice::from_ref(line));
        let e = v[0] as usize - 1;
        let (a, bb) = ([v[1], v[2], v[3]], [v[4], v[5], v[6]]);
        let c = [
            a[1] * bb[2] - a[2] * bb[1],
            a[2] * bb[0] - a[0] * bb[2],
            a[0] * bb[1] - a[1] * bb[0],
        ];
        let axis = m.material_axis[e].unwrap();
        for i in 0..3 {
            assert!((c[i] - axis[i]).abs() < 1e-12, "element {e}");
        }
    }
}

#[test]
fn abaqus_material_blocks_carry_the_library_values_exactly() {
    let m = sample();
    let lib = MaterialLibrary::default();
    let mut buf = Vec::new();
    write_inp_to(&mut buf, &m, &lib).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let b = blocks(&text);
    // Material blocks: from *MATERIAL to the next *MATERIAL or non-material keyword.
    let mut mats: BTreeMap<String, Vec<(String, Vec<f64>)>> = BTreeMap::new();
    let mut cur: Option<String> = None;
    for (k, d) in &b {
        if k.starts_with("*MATERIAL") {
            cur = param(k, "NAME").map(str::to_string);
            mats.insert(cur.clone().unwrap(), Vec::new());
        } else if k.starts_with("*SOLID")
            || k.starts_with("*DISTRIBUTION")
            || k.starts_with("*MEMBRANE")
            || k.starts_with("*ELSET")
            || k.starts_with("*ORIENTATION")
        {
            cur = None;
        } else if let Some(c) = &cur {
            mats.get_mut(c).unwrap().push((k.clone(), nums(d)));
        }
    }
    let keys: Vec<&str> = mats.keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "air",
            "brain_white",
            "bridging_vein",
            "csf",
            "membrane",
            "optic",
            "skull_table"
        ]
    );
    let MaterialSpec::Ogden {
        density,
        mu,
        alpha,
        d1,
        prony,
        ..
    } = lib.spec("brain_white").unwrap()
    else {
        panic!("brain_white is Ogden")
    };
    let bw = &mats["brain_white"];
    assert_eq!(bw[0], ("*DENSITY".to_string(), vec![*density]));
    assert_eq!(bw[1].0, "*HYPERELASTIC, OGDEN, N=2, MODULI=INSTANTANEOUS");
    assert_eq!(bw[1].1, [mu[0], alpha[0], mu[1], alpha[1], *d1, 0.0]);
    assert_eq!(bw[1].1, [35980.0, 1.15, 46900.0, 0.199, 9.13e-10, 0.0]);
    assert_eq!(bw[2].0, "*VISCOELASTIC, TIME=PRONY");
    let want: Vec<f64> = (0..3)
        .flat_map(|i| [prony.g[i], 0.0, prony.tau[i]])
        .collect();
    assert_eq!(bw[2].1, want);
    assert_eq!(
        bw[2].1,
        [0.0087, 0.0, 7.38, 0.001, 0.0, 0.0572, 0.965, 0.0, 2.52e-4]
    );
    assert_eq!(bw.len(), 3);
    // csf: neo-Hookean without Prony.
    assert_eq!(
        mats["csf"][1],
        (
            "*HYPERELASTIC, NEO HOOKE".to_string(),
            vec![11270.0, 9.13e-10]
        )
    );
    // optic: linear elastic.
    assert_eq!(mats["optic"][1], ("*ELASTIC".to_string(), vec![3e6, 0.49]));
    // skull table: engineering constants E1 E2 E3 ν12 ν13 ν23 G12 G13 G23 and Prony.
    let st = &mats["skull_table"];
    assert_eq!(st[1].0, "*ELASTIC, TYPE=ENGINEERING CONSTANTS");
    assert_eq!(
        st[1].1,
        [16.63e9, 16.63e9, 11.8e9, 0.31, 0.397, 0.397, 6.35e9, 4.23e9, 4.23e9]
    );
    assert_eq!(st[2].1, [0.0944, 0.0, 0.045, 0.514, 0.0, 6.4e-6]);
    // air: ideal gas R, p_A; c_v = R/(γ − 1); viscosity.
    let air = &mats["air"];
    assert_eq!(
        air[1],
        ("*EOS, TYPE=IDEAL GAS".to_string(), vec![287.058, 101325.0])
    );
    assert_eq!(
        air[2],
        ("*SPECIFIC HEAT".to_string(), vec![287.058 / (1.4 - 1.0)])
    );
    assert_eq!(air[3], ("*VISCOSITY".to_string(), vec![1.78e-5]));
    // Membrane: Ogden N=1 (no Prony, so no MODULI).
    assert_eq!(
        mats["membrane"][1],
        (
            "*HYPERELASTIC, OGDEN, N=1".to_string(),
            vec![1750000.0, 21.28, 2.28e-8]
        )
    );
    // Bridging vein: HGO C10, D, k1, k2, κ.
    assert_eq!(
        mats["bridging_vein"][1],
        (
            "*ANISOTROPIC HYPERELASTIC, HOLZAPFEL, LOCAL DIRECTIONS=2".to_string(),
            vec![7640.0, 1e-6, 996600.0, 524.6, 0.3333]
        )
    );
    // Its orientations: fibres at ±45° in the local 1-2 plane.
    let ori = b
        .iter()
        .find(|(k, _)| param(k, "NAME") == Some("ori_venous_sinus_walls_nz"))
        .unwrap();
    let v = nums(&ori.1);
    let c = std::f64::consts::FRAC_PI_4.cos();
    let s = std::f64::consts::FRAC_PI_4.sin();
    assert_eq!(
        v,
        [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 3.0, 0.0, c, s, 0.0, c, -s, 0.0]
    );
}

#[test]
fn gmsh_blocks_and_physical_groups() {
    let m = sample();
    let mut buf = Vec::new();
    write_msh_to(&mut buf, &m).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(&lines[..3], ["$MeshFormat", "4.1 0 8", "$EndMeshFormat"]);
    let at = |s: &str| lines.iter().position(|l| *l == s).unwrap();
    let p = at("$PhysicalNames");
    let np: usize = lines[p + 1].parse().unwrap();
    assert_eq!(np, 9);
    let names: Vec<&str> = lines[p + 2..p + 2 + np].to_vec();
    assert!(names.contains(&"3 4 \"skull_table\""));
    assert!(names.contains(&"2 33 \"sclera\""));
    let e = at("$Entities");
    assert_eq!(lines[e + 1], "0 0 3 6");
    // Nodes: blocks on volume entities covering every node once.
    let n = at("$Nodes");
    let head: Vec<usize> = lines[n + 1]
        .split(' ')
        .map(|t| t.parse().unwrap())
        .collect();
    assert_eq!(&head[1..], [54, 1, 54]);
    let mut i = n + 2;
    let mut seen = [false; 54];
    for _ in 0..head[0] {
        let h: Vec<usize> = lines[i].split(' ').map(|t| t.parse().unwrap()).collect();
        assert_eq!((h[0], h[2]), (3, 0));
        for t in &lines[i + 1..i + 1 + h[3]] {
            let t: usize = t.parse().unwrap();
            assert!(!seen[t - 1]);
            seen[t - 1] = true;
        }
        i += 1 + 2 * h[3];
    }
    assert!(seen.iter().all(|&s| s));
    assert_eq!(lines[i], "$EndNodes");
    // Elements: one block per structure and membrane.
    let el = at("$Elements");
    assert_eq!(lines[el + 1], "9 54 1 54");
    let mut i = el + 2;
    let mut got = Vec::new();
    for _ in 0..9 {
        let h: Vec<usize> = lines[i].split(' ').map(|t| t.parse().unwrap()).collect();
        got.push((h[0], h[1], h[2], h[3]));
        let per = if h[2] == 5 { 9 } else { 5 };
        assert!(lines[i + 1..i + 1 + h[3]]
            .iter()
            .all(|l| l.split(' ').count() == per));
        i += 1 + h[3];
    }
    assert_eq!(lines[i], "$EndElements");
    let (st, wm, ey, on, vs, fs) = (
        id("skull_table") as usize,
        id("cerebrum_white_matter") as usize,
        id("eyes") as usize,
        id("optic_nerves") as usize,
        id("venous_sinuses") as usize,
        id("frontal_sinus") as usize,
    );
    assert_eq!(
        got,
        [
            (3, st, 5, 4),
            (3, fs, 5, 1),
            (3, wm, 5, 4),
            (3, ey, 5, 4),
            (3, on, 5, 4),
            (3, vs, 5, 3),
            (2, 31, 3, 14),
            (2, 32, 3, 4),
            (2, 33, 3, 16)
        ]
    );
}

#[test]
fn lsdyna_nodes_elements_parts_sets_and_linear_materials() {
    let m = sample();
    let lib = MaterialLibrary::default();
    let mut buf = Vec::new();
    write_k_to(&mut buf, &m, &lib).unwrap();
    let text = String::from_utf8(buf).unwrap();
    assert!(text.starts_with("*KEYWORD\n") && text.ends_with("*END\n"));
    let mut kw: Vec<(String, Vec<String>)> = Vec::new();
    for line in text.lines() {
        if line.starts_with('$') {
            continue;
        }
        if line.starts_with('*') {
            kw.push((line.to_string(), Vec::new()));
        } else {
            kw.last_mut().unwrap().1.push(line.to_string());
        }
    }
    // Fixed fields of width `w`.
    let fields = |l: &str, w: usize| -> Vec<String> {
        (0..l.len().div_ceil(w))
            .map(|i| l[i * w..((i + 1) * w).min(l.len())].trim().to_string())
            .collect()
    };
    let nodes = &kw.iter().find(|(k, _)| k == "*NODE").unwrap().1;
    assert_eq!(nodes.len(), 54);
    let f0 = fields(&nodes[0][8..], 16);
    assert_eq!(&nodes[0][..8], "       1");
    let x: Vec<f64> = f0.iter().map(|s| s.parse().unwrap()).collect();
    assert_eq!(x, [-0.5e-3; 3]);
    let solids = &kw.iter().find(|(k, _)| k == "*ELEMENT_SOLID").unwrap().1;
    let shells = &kw.iter().find(|(k, _)| k == "*ELEMENT_SHELL").unwrap().1;
    let mut by_pid: BTreeMap<u32, usize> = BTreeMap::new();
    for l in solids {
        let f = fields(l, 8);
        assert_eq!(f.len(), 10);
        *by_pid.entry(f[1].parse().unwrap()).or_default() += 1;
    }
    for l in shells {
        let f = fields(l, 8);
        assert_eq!(f.len(), 6);
        *by_pid.entry(f[1].parse().unwrap()).or_default() += 1;
    }
    let want: BTreeMap<u32, usize> = [
        (id("skull_table") as u32, 4),
        (id("frontal_sinus") as u32, 1),
        (id("cerebrum_white_matter") as u32, 4),
        (id("eyes") as u32, 4),
        (id("optic_nerves") as u32, 4),
        (id("venous_sinuses") as u32, 3),
        (31, 14),
        (32, 4),
        (33, 16),
    ]
    .into_iter()
    .collect();
    assert_eq!(by_pid, want);
    // Parts: heading = key; PID SECID MID.
    let parts: Vec<(String, Vec<String>)> = kw
        .iter()
        .filter(|(k, _)| k == "*PART")
        .map(|(_, d)| (d[0].clone(), fields(&d[1], 10)))
        .collect();
    assert_eq!(parts.len(), 9);
    let optic = parts.iter().find(|(n, _)| n == "optic_nerves").unwrap();
    let sclera = parts.iter().find(|(n, _)| n == "sclera").unwrap();
    assert_eq!(
        optic.1[..2],
        [id("optic_nerves").to_string(), "1".to_string()]
    );
    assert_eq!(sclera.1[..2], ["33".to_string(), "1033".to_string()]);
    assert_eq!(optic.1[2], sclera.1[2], "both use material optic");
    // The one linear material: *MAT_ELASTIC with optic's MID, ρ, E, ν.
    let mats: Vec<&Vec<String>> = kw
        .iter()
        .filter(|(k, _)| k == "*MAT_ELASTIC")
        .map(|(_, d)| d)
        .collect();
    assert_eq!(mats.len(), 1);
    let f = fields(&mats[0][0], 10);
    assert_eq!(f[0], optic.1[2]);
    let v: Vec<f64> = f[1..4].iter().map(|s| s.parse().unwrap()).collect();
    assert_eq!(v, [1130.0, 3e6, 0.49]);
    // The others are listed as not exported.
    for k in [
        "brain_white",
        "skull_table",
        "air",
        "csf",
        "membrane",
        "bridging_vein",
    ] {
        assert!(
            text.lines()
                .any(|l| l.starts_with("$   MID") && l.contains(&format!("= {k} ("))),
            "{k}"
        );
    }
    // Shell sections: thickness of each membrane.
    let secs: Vec<(Vec<String>, Vec<String>)> = kw
        .iter()
        .filter(|(k, _)| k == "*SECTION_SHELL")
        .map(|(_, d)| (fields(&d[0], 10), fields(&d[1], 10)))
        .collect();
    let sc = secs.iter().find(|(a, _)| a[0] == "1033").unwrap();
    assert_eq!(sc.0[1], "5");
    assert!(sc.1.iter().all(|t| t.parse::<f64>().unwrap() == 0.0008));
    // Node sets: title, SID, ids.
    let sets: BTreeMap<String, usize> = kw
        .iter()
        .filter(|(k, _)| k == "*SET_NODE_LIST_TITLE")
        .map(|(_, d)| {
            let n: usize = d[2..].iter().map(|l| fields(l, 10).len()).sum();
            (d[0].clone(), n)
        })
        .collect();
    // The exterior segment set: one segment per exterior facet, outward node order.
    let seg = &kw
        .iter()
        .find(|(k, _)| k == "*SET_SEGMENT_TITLE")
        .unwrap()
        .1;
    assert_eq!((seg[0].as_str(), seg[1].trim()), ("exterior", "1"));
    assert_eq!(seg.len() - 2, 48);
    for (l, f) in seg[2..].iter().zip(&m.exterior) {
        let ids: Vec<u32> = fields(l, 10).iter().map(|s| s.parse().unwrap()).collect();
        assert_eq!(ids, f.nodes.quad().unwrap().map(|n| n + 1));
        let (nrm, _) =
            headmodel::mesh::quad_normal_area(f.nodes.quad().unwrap().map(|i| m.nodes[i as usize]));
        assert_eq!(nrm, f.normal);
    }
    assert_eq!(sets.len(), m.node_sets.len());
    for s in &m.node_sets {
        assert_eq!(sets[&s.name], s.ids.len(), "{}", s.name);
    }
}

#[test]
fn file_writers_name_the_path_on_error_and_match_the_streams() {
    let m = sample();
    let lib = MaterialLibrary::default();
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("no/such");
    for (e, name) in [
        (write_msh(&bad.join("a.msh"), &m).unwrap_err(), "a.msh"),
        (
            write_inp(&bad.join("a.inp"), &m, &lib).unwrap_err(),
            "a.inp",
        ),
        (write_k(&bad.join("a.k"), &m, &lib).unwrap_err(), "a.k"),
    ] {
        assert!(e.to_string().contains(name), "{e}");
    }
    let p = dir.path().join("m.inp");
    write_inp(&p, &m, &lib).unwrap();
    let mut buf = Vec::new();
    write_inp_to(&mut buf, &m, &lib).unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), buf);
    // A thickness override of the library reaches the membrane section.
    let mut lib2 = lib.clone();
    lib2 = lib2
        .with_overrides_from_str(
            r#"{"membrane_thickness": {"values_m": {"sclera": 0.001}}}"#,
            "test",
        )
        .unwrap();
    let mut buf = Vec::new();
    write_inp_to(&mut buf, &m, &lib2).unwrap();
    assert!(String::from_utf8(buf)
        .unwrap()
        .contains("*MEMBRANE SECTION, ELSET=sclera, MATERIAL=optic\n1e-3\n"));
}

/// Counts the bytes written.
struct Count(usize);

impl std::io::Write for Count {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0 += b.len();
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// 512 000 hexahedra (80³ voxels: a skull-table shell around white matter): each export
/// streams through a `BufWriter` well within a generous bound (the timings are printed;
/// run with `--nocapture` to see them).
#[test]
fn exports_of_half_a_million_elements_stream_quickly() {
    let n = 80;
    let (st, wm) = (id("skull_table"), id("cerebrum_white_matter"));
    let mut v: LabelVolume =
        Volume::new([n; 3], axis_aligned_affine([MM; 3], [0.0; 3]), 0u8).unwrap();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let edge = [i, j, k].iter().any(|&c| c < 3 || c >= n - 3);
                v.set(i, j, k, if edge { st } else { wm });
            }
        }
    }
    let mut o = MeshOptions::with_element_size(MM);
    o.membranes = Some(vec!["dura_mater".into()]);
    let (m, _) = build_mesh(&v, None, &StructureTable::default_table(), &o).unwrap();
    assert_eq!(m.solids.len(), 512_000);
    assert_eq!(m.shells.len(), 6 * 74 * 74);
    let lib = MaterialLibrary::default();
    for fmt in ["msh", "inp", "k"] {
        let t = std::time::Instant::now();
        let mut w = std::io::BufWriter::new(Count(0));
        match fmt {
            "msh" => write_msh_to(&mut w, &m).unwrap(),
            "inp" => write_inp_to(&mut w, &m, &lib).unwrap(),
            _ => write_k_to(&mut w, &m, &lib).unwrap(),
        }
        let bytes = w.into_inner().map_err(|_| ()).unwrap().0;
        let s = t.elapsed().as_secs_f64();
        println!("{fmt}: {:.1} MB in {s:.2} s", bytes as f64 / 1e6);
        // At least the connectivity: 8 node ids of ≥ 1 digit and a separator per hex.
        assert!(bytes > 512_000 * 16, "{fmt}: {bytes}");
        assert!(s < 30.0, "{fmt}: {s} s");
    }
}

#[test]
fn region_names_that_are_not_abaqus_labels_are_refused() {
    let mut m = sample();
    m.region_node_sets.push(headmodel::mesh::NamedSet {
        name: "top region".into(),
        ids: vec![0],
    });
    let e = write_inp_to(&mut Vec::new(), &m, &MaterialLibrary::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("\"top region\"") && e.contains("Abaqus label"),
        "{e}"
    );
    m.region_node_sets[0].name = "top_region".into();
    let mut buf = Vec::new();
    write_inp_to(&mut buf, &m, &MaterialLibrary::default()).unwrap();
    assert!(String::from_utf8(buf)
        .unwrap()
        .contains("*NSET, NSET=top_region\n1\n"));
}
