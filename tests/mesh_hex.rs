//! Route 1 (voxel hexahedra): hand-checked small meshes, volumes, membranes, sets, errors,
//! determinism and the default head at 4 mm (issue 3).

use headmodel::anatomy::{default_head, StructureTable};
use headmodel::image::{axis_aligned_affine, LabelVolume, Volume};
use headmodel::mesh::{
    build_mesh, hex8_scaled_jacobian, write_vtu, Merge, Mesh, MeshError, MeshOptions, MeshReport,
    NamedRegion, NodeRegion, HEX8_FACES,
};
use nalgebra::Matrix4;
use std::sync::OnceLock;

const MM: f64 = 1e-3;

fn table() -> StructureTable {
    StructureTable::default_table()
}

fn id(key: &str) -> u8 {
    table().id(key).unwrap()
}

fn vol(dims: [usize; 3], origin: [f64; 3], f: impl Fn(usize, usize, usize) -> u8) -> LabelVolume {
    let mut v = Volume::new(dims, axis_aligned_affine([MM; 3], origin), 0u8).unwrap();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                v.set(i, j, k, f(i, j, k));
            }
        }
    }
    v
}

fn opts(h: f64) -> MeshOptions {
    let mut o = MeshOptions::with_element_size(h);
    o.membranes = Some(Vec::new());
    o
}

fn mesh(labels: &LabelVolume, o: &MeshOptions) -> (Mesh, MeshReport) {
    build_mesh(labels, None, &table(), o).unwrap()
}

/// The default head and its compartments, read once per test binary.
fn head() -> &'static (LabelVolume, LabelVolume) {
    static HEAD: OnceLock<(LabelVolume, LabelVolume)> = OnceLock::new();
    HEAD.get_or_init(|| default_head().unwrap())
}

/// The default head with compartments meshed at 4 mm with the default options, once per
/// test binary (two tests read it), and the wall time (s) of that meshing.
fn head_4mm() -> &'static (Mesh, MeshReport, f64) {
    static MESH: OnceLock<(Mesh, MeshReport, f64)> = OnceLock::new();
    MESH.get_or_init(|| {
        let (labels, comp) = head();
        let o = MeshOptions::with_element_size(4.0 * MM);
        let t0 = std::time::Instant::now();
        let (m, rep) = build_mesh(labels, Some(comp), &table(), &o).unwrap();
        (m, rep, t0.elapsed().as_secs_f64())
    })
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn facet_centre(m: &Mesh, nodes: [u32; 4]) -> [f64; 3] {
    let mut c = [0.0; 3];
    for n in nodes {
        for (ca, xa) in c.iter_mut().zip(m.nodes[n as usize]) {
            *ca += 0.25 * xa;
        }
    }
    c
}

/// Every exterior facet's normal is a unit vector pointing out of its element.
fn assert_outward(m: &Mesh) {
    for f in &m.exterior {
        let c = m.element_centre(f.element as usize);
        let fc = facet_centre(m, f.nodes.quad().unwrap());
        let d = [fc[0] - c[0], fc[1] - c[1], fc[2] - c[2]];
        assert!(dot(d, f.normal) > 0.0, "facet {f:?} points inward");
        assert!((dot(f.normal, f.normal) - 1.0).abs() < 1e-12);
        let own = HEX8_FACES[f.face as usize].map(|k| m.solids.nodes(f.element as usize)[k]);
        assert_eq!(own, f.nodes);
    }
}

#[test]
fn two_voxel_block_by_hand() {
    let (a, b) = (id("skin"), id("muscle"));
    let origin = [0.01, -0.02, 0.03];
    let v = vol([2, 1, 1], origin, |i, _, _| [a, b][i]);
    let (m, rep) = mesh(&v, &opts(MM));
    assert!(
        rep.resample.is_none(),
        "h = voxel size meshes the grid as it is"
    );
    // 3 × 2 × 2 grid nodes, 2 elements.
    assert_eq!(m.nodes.len(), 12);
    assert_eq!(m.solids.len(), 2);
    assert_eq!(m.structure, vec![a, b]);
    // Node 0 is the corner at voxel coordinate (−½, −½, −½), numbering x fastest.
    assert_eq!(
        m.nodes[0],
        [0.01 - 0.5 * MM, -0.02 - 0.5 * MM, 0.03 - 0.5 * MM]
    );
    assert!((m.nodes[2][0] - (0.01 + 1.5 * MM)).abs() < 1e-15);
    let e0 = m.solids.nodes(0).to_vec();
    let e1 = m.solids.nodes(1).to_vec();
    assert_eq!(e0, vec![0, 1, 4, 3, 6, 7, 10, 9]);
    assert_eq!(e1, vec![1, 2, 5, 4, 7, 8, 11, 10]);
    // The shared face: the +x face of element 0 is the −x face of element 1.
    let shared: Vec<u32> = e0.iter().copied().filter(|n| e1.contains(n)).collect();
    assert_eq!(shared, vec![1, 4, 7, 10]);
    // One interface facet, on the lower id's element, normal from a into b (+x).
    assert_eq!(m.interfaces.len(), 1);
    let s = m.interface(b, a).unwrap();
    assert_eq!((s.a, s.b, s.facets.len()), (a, b, 1));
    let f = &s.facets[0];
    assert_eq!((f.element, f.face), (0, 3));
    assert_eq!(f.normal, [1.0, 0.0, 0.0]);
    assert!((f.area - MM * MM).abs() < 1e-18);
    // Exterior: 12 faces − 2 shared sides = 10, all outward.
    assert_eq!(m.exterior.len(), 10);
    assert_outward(&m);
    let total: f64 = m.exterior.iter().map(|f| f.area).sum();
    assert!((total - 10.0 * MM * MM).abs() < 1e-17);
    // Sets.
    assert_eq!(m.element_set("skin").unwrap().ids, vec![0]);
    assert_eq!(m.element_set("muscle").unwrap().ids, vec![1]);
    assert_eq!(
        m.node_set("skin").unwrap().ids,
        vec![0, 1, 3, 4, 6, 7, 9, 10]
    );
    assert_eq!(m.node_set("muscle").unwrap().ids.len(), 8);
    // Quality and volume.
    for e in 0..2 {
        assert_eq!(hex8_scaled_jacobian(&m.hex_corners(e)), 1.0);
        assert!((m.element_volume(e) - 1e-9).abs() < 1e-22);
    }
    assert_eq!(rep.quality.min_scaled_jacobian, 1.0);
    // Edge lengths differ only by the rounding of the node coordinates.
    assert!((rep.quality.max_edge_aspect_ratio - 1.0).abs() < 1e-12);
    assert_eq!((rep.exterior_facets, rep.interface_facets), (10, 1));
    assert!(m.shells.is_empty() && m.compartment.is_none());
}

#[test]
fn mirrored_and_rotated_affines_give_positive_elements_and_outward_normals() {
    let (a, b) = (id("skin"), id("muscle"));
    // LAS: x axis flipped (negative determinant).
    let mut flip = axis_aligned_affine([MM; 3], [0.0; 3]);
    flip[(0, 0)] = -MM;
    // Rotated 30° about z.
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let mut rot = Matrix4::identity();
    rot[(0, 0)] = c * MM;
    rot[(1, 0)] = s * MM;
    rot[(0, 1)] = -s * MM;
    rot[(1, 1)] = c * MM;
    rot[(2, 2)] = MM;
    for aff in [flip, rot] {
        let data: Vec<u8> = (0..12).map(|n| if n % 3 == 0 { a } else { b }).collect();
        let v = Volume::from_vec([3, 2, 2], aff, data).unwrap();
        let (m, rep) = mesh(&v, &opts(MM));
        assert_eq!(m.solids.len(), 12);
        for e in 0..12 {
            assert!((m.element_volume(e) - 1e-9).abs() < 1e-20);
            assert!((hex8_scaled_jacobian(&m.hex_corners(e)) - 1.0).abs() < 1e-12);
        }
        assert!(rep.quality.min_scaled_jacobian > 1.0 - 1e-12);
        assert_eq!(m.exterior.len(), 2 * (4 + 6 + 6), "x, y and z faces");
        assert_outward(&m);
        // Interface normals point from the element of a into its b neighbour.
        for f in &m.interface(a, b).unwrap().facets {
            assert_eq!(m.structure[f.element as usize], a);
            let c = m.element_centre(f.element as usize);
            let fc = facet_centre(&m, f.nodes.quad().unwrap());
            assert!(dot([fc[0] - c[0], fc[1] - c[1], fc[2] - c[2]], f.normal) > 0.0);
        }
    }
}

fn sphere_in_box(n: usize, r: f64) -> LabelVolume {
    let c = (n as f64 - 1.0) / 2.0;
    let (inner, outer) = (id("csf"), id("soft_tissue"));
    vol([n; 3], [0.0; 3], |i, j, k| {
        let d2 = (i as f64 - c).powi(2) + (j as f64 - c).powi(2) + (k as f64 - c).powi(2);
        if d2 <= r * r {
            inner
        } else {
            outer
        }
    })
}

#[test]
fn sphere_in_box_keeps_volume_exactly_at_the_voxel_size() {
    let v = sphere_in_box(20, 6.0);
    let (m, rep) = mesh(&v, &opts(MM));
    assert_eq!(m.solids.len(), 8000);
    assert_eq!(m.nodes.len(), 21 * 21 * 21);
    for s in &rep.structures {
        assert!(
            s.difference_percent.abs() < 1e-9,
            "{}: {} %",
            s.key,
            s.difference_percent
        );
        assert!(!s.flagged);
    }
    let csf = rep.structures.iter().find(|s| s.key == "csf").unwrap();
    assert_eq!(csf.elements, v.count(id("csf")));
    // Every element is a perfect cube on an axis-aligned grid: scaled Jacobian exactly 1.
    assert!((0..m.solids.len()).all(|e| hex8_scaled_jacobian(&m.hex_corners(e)) == 1.0));
    assert_eq!(rep.quality.jacobian_histogram[5], 8000);
    // Exterior = the box faces only; the interface area equals the voxel-face count.
    assert_eq!(m.exterior.len(), 6 * 400);
    assert_outward(&m);
    let i = m.interface(id("csf"), id("soft_tissue")).unwrap();
    // Facets on the lower id's side (soft tissue, 3 < csf, 9).
    assert!(i
        .facets
        .iter()
        .all(|f| m.structure[f.element as usize] == id("soft_tissue")));
    assert_eq!(rep.interface_facets, i.facets.len());
}

#[test]
fn resampling_to_twice_the_spacing_keeps_volumes_within_6_percent() {
    // A sphere of radius 8 mm in a 32 mm box, meshed at h = 2 mm.
    let v = sphere_in_box(32, 8.0);
    let (m, rep) = mesh(&v, &opts(2.0 * MM));
    assert_eq!(rep.grid_dims, [16, 16, 16]);
    assert_eq!(m.solids.len(), 16 * 16 * 16);
    assert!(rep.resample.is_some());
    for s in &rep.structures {
        assert!(
            s.difference_percent.abs() < 6.0,
            "{}: {:+.2} %",
            s.key,
            s.difference_percent
        );
    }
    // Total volume is exact (the box is preserved).
    let total: f64 = (0..m.solids.len()).map(|e| m.element_volume(e)).sum();
    assert!((total - (32.0 * MM).powi(3)).abs() < 1e-15);
    for e in 0..m.solids.len() {
        assert!((m.element_volume(e) - 8e-9).abs() < 1e-21);
    }
}

#[test]
fn falx_and_tentorium_lie_on_the_compartment_planes() {
    // All CSF; compartments: 3 below k = 3, above it 1 for i < 6 and 2 for i ≥ 6.
    let csf = id("csf");
    let labels = vol([12, 8, 8], [0.0; 3], |_, _, _| csf);
    let comp = vol([12, 8, 8], [0.0; 3], |i, _, k| {
        if k < 3 {
            3
        } else if i < 6 {
            1
        } else {
            2
        }
    });
    let mut o = opts(MM);
    o.membranes = Some(vec!["falx_cerebri".into(), "tentorium_cerebelli".into()]);
    let (m, rep) = build_mesh(&labels, Some(&comp), &table(), &o).unwrap();
    let falx = m.shell_set("falx_cerebri").unwrap();
    let tent = m.shell_set("tentorium_cerebelli").unwrap();
    assert_eq!(falx.ids.len(), 8 * 5);
    assert_eq!(tent.ids.len(), 12 * 8);
    assert_eq!(m.shells.len(), 40 + 96);
    for &s in &falx.ids {
        let sh = &m.shells[s as usize];
        assert_eq!(sh.structure, id("falx_cerebri"));
        for n in sh.nodes {
            assert_eq!(
                m.nodes[n as usize][0],
                5.5 * MM,
                "falx off the plane x = 5.5 mm"
            );
        }
        // From compartment 1 (a) to 2.
        let comp = m.compartment.as_ref().unwrap();
        assert_eq!(comp[sh.element_a as usize], 1);
        assert_eq!(comp[sh.element_b.unwrap() as usize], 2);
        let (n, a) = headmodel::mesh::quad_normal_area(
            sh.nodes.quad().unwrap().map(|i| m.nodes[i as usize]),
        );
        assert_eq!(n, [1.0, 0.0, 0.0]);
        assert!((a - 1e-6).abs() < 1e-18);
    }
    for &s in &tent.ids {
        let sh = &m.shells[s as usize];
        for n in sh.nodes {
            assert_eq!(m.nodes[n as usize][2], 2.5 * MM);
        }
        let (n, _) = headmodel::mesh::quad_normal_area(
            sh.nodes.quad().unwrap().map(|i| m.nodes[i as usize]),
        );
        assert_eq!(n, [0.0, 0.0, -1.0], "tentorium normal from {{1,2}} to 3");
    }
    let f = rep
        .membranes
        .iter()
        .find(|x| x.key == "falx_cerebri")
        .unwrap();
    assert_eq!(f.quads, 40);
    assert!((f.area_m2 - 40e-6).abs() < 1e-15);
    // Shells share the solid nodes: the membrane node sets are subsets of csf's.
    let csf_nodes = &m.node_set("csf").unwrap().ids;
    assert!(m
        .node_set("falx_cerebri")
        .unwrap()
        .ids
        .iter()
        .all(|n| csf_nodes.contains(n)));
    assert_eq!(m.node_set("falx_cerebri").unwrap().ids.len(), 9 * 6);
    // Not CSF on one side: no falx there.
    let mut l2 = labels.clone();
    for k in 0..8 {
        for j in 0..8 {
            l2.set(6, j, k, id("cerebrum_grey_matter"));
        }
    }
    let (m2, _) = build_mesh(&l2, Some(&comp), &table(), &o).unwrap();
    assert!(m2.shell_set("falx_cerebri").is_none());
}

#[test]
fn structure_membranes_with_star_include_the_exterior() {
    // A 3³ eye in the corner of a 5³ soft-tissue box: 27 faces on the grid boundary and
    // 27 against soft tissue.
    let (eye, soft) = (id("eyes"), id("soft_tissue"));
    let v = vol([5; 3], [0.0; 3], |i, j, k| {
        if i < 3 && j < 3 && k < 3 {
            eye
        } else {
            soft
        }
    });
    let mut o = opts(MM);
    o.membranes = Some(vec!["sclera".into()]);
    let (m, rep) = mesh(&v, &o);
    assert_eq!(m.shells.len(), 54);
    assert_eq!(
        m.shells.iter().filter(|s| s.element_b.is_none()).count(),
        27
    );
    for sh in &m.shells {
        assert_eq!(m.structure[sh.element_a as usize], eye);
        if let Some(b) = sh.element_b {
            assert_eq!(m.structure[b as usize], soft);
        }
        let (n, _) = headmodel::mesh::quad_normal_area(
            sh.nodes.quad().unwrap().map(|i| m.nodes[i as usize]),
        );
        let c = m.element_centre(sh.element_a as usize);
        let fc = facet_centre(&m, sh.nodes.quad().unwrap());
        assert!(dot([fc[0] - c[0], fc[1] - c[1], fc[2] - c[2]], n) > 0.0);
    }
    assert_eq!(rep.membranes[0].quads, 54);
    // Dura: skull | csf only, not csf | skin.
    let v = vol([3, 1, 1], [0.0; 3], |i, _, _| {
        [id("skull_table"), id("csf"), id("skin")][i]
    });
    o.membranes = Some(vec!["dura_mater".into()]);
    let (m, _) = mesh(&v, &o);
    assert_eq!(m.shells.len(), 1);
    assert_eq!((m.shells[0].element_a, m.shells[0].element_b), (0, Some(1)));
    // Default membranes without compartments: the compartment ones are skipped, with a
    // warning; the others are generated.
    let mut d = MeshOptions::with_element_size(MM);
    d.membranes = None;
    let (_, rep) = mesh(&v, &d);
    assert_eq!(rep.membranes.len(), 3);
    assert!(rep
        .warnings
        .iter()
        .any(|w| w.contains("falx_cerebri: skipped")));
    assert!(rep
        .warnings
        .iter()
        .any(|w| w.contains("sclera") && w.contains("no quads")));
}

#[test]
fn merges_relabel_before_meshing() {
    let (g, w) = (id("cerebrum_grey_matter"), id("cerebrum_white_matter"));
    let v = vol([4, 1, 1], [0.0; 3], |i, _, _| [g, w, g, id("csf")][i]);
    let mut o = opts(MM);
    o.merges = vec![Merge {
        from: vec!["cerebrum_grey_matter".into()],
        to: "cerebrum_white_matter".into(),
    }];
    let (m, rep) = mesh(&v, &o);
    assert_eq!(m.structure, vec![w, w, w, id("csf")]);
    assert!(m.element_set("cerebrum_grey_matter").is_none());
    assert_eq!(
        m.element_set("cerebrum_white_matter").unwrap().ids,
        vec![0, 1, 2]
    );
    assert_eq!(m.interfaces.len(), 1);
    let s = rep.structures.iter().find(|s| s.id == w).unwrap();
    assert!((s.image_volume_m3 - 3e-9).abs() < 1e-20);
}

#[test]
fn node_regions_and_structure_node_sets() {
    let v = vol([2, 2, 2], [0.0; 3], |_, _, _| id("skin"));
    let mut o = opts(MM);
    o.node_regions = vec![
        NamedRegion {
            name: "centre".into(),
            // The centre node at voxel coordinate (½, ½, ½) = (0.5, 0.5, 0.5) mm.
            region: NodeRegion::Sphere {
                centre: [0.5 * MM; 3],
                radius: 0.5 * MM,
            },
        },
        NamedRegion {
            name: "bottom".into(),
            region: NodeRegion::Box {
                lo: [-1.0, -1.0, -1.0],
                hi: [1.0, 1.0, -0.4 * MM],
            },
        },
        NamedRegion {
            name: "far".into(),
            region: NodeRegion::Sphere {
                centre: [1.0; 3],
                radius: 0.01,
            },
        },
    ];
    let (m, rep) = mesh(&v, &o);
    assert_eq!(m.nodes.len(), 27);
    let centre = m.node_set("centre").unwrap();
    assert_eq!(centre.ids, vec![13]);
    assert_eq!(m.nodes[13], [0.5 * MM; 3]);
    assert_eq!(
        m.node_set("bottom").unwrap().ids,
        (0..9).collect::<Vec<u32>>()
    );
    assert!(m.node_set("far").unwrap().ids.is_empty());
    assert!(rep.warnings.iter().any(|w| w.contains("node region far")));
    assert_eq!(m.node_set("skin").unwrap().ids.len(), 27);
}

#[test]
fn bad_input_gives_named_errors() {
    let v = vol([4, 4, 4], [0.0; 3], |_, _, _| id("skin"));
    let t = table();
    let err = |o: &MeshOptions| build_mesh(&v, None, &t, o).unwrap_err().to_string();
    for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let e = err(&opts(h));
        assert!(e.contains("element_size"), "{h}: {e}");
    }
    // Larger than the 4 mm volume.
    let e = err(&opts(5.0 * MM));
    assert!(e.contains("element_size") && e.contains("extent"), "{e}");
    let empty = vol([4, 4, 4], [0.0; 3], |_, _, _| 0);
    let e = build_mesh(&empty, None, &t, &opts(MM)).unwrap_err();
    assert!(matches!(e, MeshError::Empty(_)), "{e}");
    // Memory: a limit of 1 kB refuses, stating the estimate.
    let mut o = opts(MM);
    o.max_memory_bytes = 1000;
    let e = build_mesh(&v, None, &t, &o).unwrap_err();
    match &e {
        MeshError::TooLarge {
            estimate_bytes,
            elements,
            ..
        } => {
            assert_eq!(*elements, 64);
            assert!(*estimate_bytes > 1000);
            assert!(e.to_string().contains(&estimate_bytes.to_string()), "{e}");
        }
        _ => panic!("{e}"),
    }
    // A tiny h on a 4 mm cube: refused before any resampling.
    let e = err(&opts(1e-6));
    assert!(e.contains("mesh too large") && e.contains("limit"), "{e}");
    // Unknown merge key, merging into a membrane, unknown membrane, volume as membrane.
    let mut o = opts(MM);
    o.merges = vec![Merge {
        from: vec!["brain_stuff".into()],
        to: "csf".into(),
    }];
    let e = err(&o);
    assert!(
        e.contains("\"brain_stuff\"") && e.contains("merges[0].from"),
        "{e}"
    );
    o.merges = vec![Merge {
        from: vec!["csf".into()],
        to: "dura_mater".into(),
    }];
    assert!(err(&o).contains("membrane"), "{}", err(&o));
    let mut o = opts(MM);
    o.membranes = Some(vec!["pia".into()]);
    assert!(err(&o).contains("\"pia\""));
    o.membranes = Some(vec!["skin".into()]);
    assert!(err(&o).contains("not a membrane"));
    o.membranes = Some(vec!["falx_cerebri".into()]);
    assert!(err(&o).contains("compartment"), "{}", err(&o));
    // A label that is not in the table, and a membrane id in the volume.
    let bad = vol([2, 1, 1], [0.0; 3], |i, _, _| [id("skin"), 200][i]);
    let e = build_mesh(&bad, None, &t, &opts(MM))
        .unwrap_err()
        .to_string();
    assert!(e.contains("id 200"), "{e}");
    let mem = vol([2, 1, 1], [0.0; 3], |i, _, _| [id("skin"), id("sclera")][i]);
    let e = build_mesh(&mem, None, &t, &opts(MM))
        .unwrap_err()
        .to_string();
    assert!(e.contains("membrane sclera"), "{e}");
    // Compartments on another grid.
    let other = vol([2, 2, 2], [0.0; 3], |_, _, _| 1);
    let e = build_mesh(&v, Some(&other), &t, &opts(MM))
        .unwrap_err()
        .to_string();
    assert!(e.contains("compartments"), "{e}");
}

#[test]
fn meshing_is_deterministic_for_any_thread_count() {
    let v = sphere_in_box(24, 7.0);
    let comp = vol([24; 3], [0.0; 3], |i, _, k| {
        if k < 8 {
            3
        } else if i < 12 {
            1
        } else {
            2
        }
    });
    let o = MeshOptions::with_element_size(2.0 * MM);
    let run = || build_mesh(&v, Some(&comp), &table(), &o).unwrap();
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let one = pool(1).install(run);
    let two = pool(2).install(run);
    let again = run();
    assert!(one == two && two == again);
    assert!(one.0.shell_set("falx_cerebri").is_some());
}

#[test]
fn skull_axis_follows_the_normal_and_vertebrae_the_spine() {
    // A spherical skull shell (radius 8–10 mm, down to one element thick at h = 2 mm) in
    // soft tissue, and a vertebra block.
    let c = 15.5;
    let (skull, soft, vert) = (
        id("skull_table"),
        id("soft_tissue"),
        id("cervical_vertebrae"),
    );
    let v = vol([32; 3], [0.0; 3], |i, j, k| {
        let r = ((i as f64 - c).powi(2) + (j as f64 - c).powi(2) + (k as f64 - c).powi(2)).sqrt();
        if (8.0..10.0).contains(&r) {
            skull
        } else if k < 2 && i < 4 {
            vert
        } else {
            soft
        }
    });
    for h in [MM, 2.0 * MM] {
        let (m, _) = mesh(&v, &opts(h));
        let centre = [c * MM; 3];
        let mut dots = Vec::new();
        for e in 0..m.solids.len() {
            let ax = m.material_axis[e];
            match m.structure[e] {
                l if l == skull => {
                    let a = ax.expect("skull elements have an axis");
                    assert!((dot(a, a) - 1.0).abs() < 1e-9);
                    let p = m.element_centre(e);
                    let r = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
                    dots.push(dot(a, r) / dot(r, r).sqrt());
                }
                l if l == vert => assert_eq!(ax, Some([0.0, 0.0, 1.0])),
                _ => assert_eq!(ax, None),
            }
        }
        let mean = dots.iter().sum::<f64>() / dots.len() as f64;
        let worst = dots.iter().cloned().fold(1.0, f64::min);
        assert!(
            mean > 0.97 && worst > 0.7,
            "h {h}: mean {mean}, worst {worst}"
        );
    }
}

#[test]
fn vtu_lists_every_cell_and_array() {
    let (eye, soft) = (id("eyes"), id("soft_tissue"));
    let v = vol([5; 3], [0.0; 3], |i, j, k| {
        if i < 3 && j < 3 && k < 3 {
            eye
        } else {
            soft
        }
    });
    let mut o = opts(MM);
    o.membranes = Some(vec!["sclera".into()]);
    let (m, _) = mesh(&v, &o);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.vtu");
    write_vtu(&p, &m).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains("NumberOfPoints=\"216\" NumberOfCells=\"179\""));
    for name in [
        "kind",
        "structure",
        "scaled_jacobian",
        "material_axis",
        "connectivity",
    ] {
        assert!(text.contains(&format!("Name=\"{name}\"")), "{name}");
    }
    assert!(!text.contains("Name=\"compartment\""));
    let e = write_vtu(&dir.path().join("no/such/dir.vtu"), &m).unwrap_err();
    assert!(e.to_string().contains("dir.vtu"), "{e}");
}

/// The default head at 4 mm: every structure keeps its volume within the stated tolerance
/// (20 %, or a mean surface shift of h/4 for the thin ones); any flagged one must be among
/// the known thin set and warned.
#[test]
fn default_head_at_4_mm() {
    let (m, rep, _) = head_4mm();
    println!("{rep}");
    assert_eq!(m.solids.len(), rep.quality.elements);
    assert!(m.solids.len() > 50_000 && m.solids.len() < 90_000);
    assert_eq!(rep.quality.min_scaled_jacobian, 1.0);
    let thin = [
        "skin",
        "skull_table",
        "intervertebral_discs",
        "optic_nerves",
        "third_ventricle",
        "fourth_ventricle",
        "cerebral_aqueduct",
        "foramen_of_monro",
    ];
    let image_keys: Vec<&str> = rep.structures.iter().map(|s| s.key.as_str()).collect();
    for s in &rep.structures {
        if s.flagged {
            assert!(
                thin.contains(&s.key.as_str()),
                "{} flagged: {:+.1} %",
                s.key,
                s.difference_percent
            );
            assert!(
                rep.warnings.iter().any(|w| w.contains(&s.key)),
                "{} not warned",
                s.key
            );
        } else {
            // Within the stated tolerance: 20 %, or a mean surface shift of h/4.
            assert!(
                s.difference_percent.abs() <= 20.0 || s.surface_shift <= 0.25,
                "{}: {:+.1} %, shift {:.3} h",
                s.key,
                s.difference_percent,
                s.surface_shift
            );
        }
    }
    // Every solid structure of the image is in the report (28 volume structures).
    assert_eq!(image_keys.len(), 28);
    // Total head volume within 6 % (thin skin inflated by the rescue).
    let (vm, vi): (f64, f64) = rep.structures.iter().fold((0.0, 0.0), |(a, b), s| {
        (a + s.mesh_volume_m3, b + s.image_volume_m3)
    });
    assert!((vm / vi - 1.0).abs() < 0.06, "total {vm} vs {vi}");
    // All five membranes have shells.
    assert_eq!(rep.membranes.len(), 5);
    for mb in &rep.membranes {
        assert!(mb.quads > 0, "{} has no quads", mb.key);
    }
    // Skull and mandible elements carry a unit axis.
    for e in 0..m.solids.len() {
        let k = table().by_id(m.structure[e]).unwrap().key.clone();
        let has = m.material_axis[e].is_some();
        let ti = [
            "skull_table",
            "skull_diploe",
            "mandible",
            "cervical_vertebrae",
        ]
        .contains(&k.as_str());
        assert_eq!(has, ti, "{k}");
    }
    assert!(m.compartment.is_some());
}

/// RMS of `|x − c| − r` (m) over the nodes of the interface `a | b`.
fn sphere_rms(m: &Mesh, a: u8, b: u8, c: [f64; 3], r: f64) -> f64 {
    let mut ns: Vec<u32> = m
        .interface(a, b)
        .unwrap()
        .facets
        .iter()
        .flat_map(|f| f.nodes.as_slice().to_vec())
        .collect();
    ns.sort_unstable();
    ns.dedup();
    let s: f64 = ns
        .iter()
        .map(|&n| {
            let p = m.nodes[n as usize];
            let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
            (dot(d, d).sqrt() - r).powi(2)
        })
        .sum();
    (s / ns.len() as f64).sqrt()
}

#[test]
fn interface_smoothing_brings_a_voxel_sphere_closer_to_the_sphere() {
    // A csf ball of radius 7 mm in soft tissue, 1 mm voxels, meshed as it is.
    let (n, r) = (24, 7.0);
    let v = sphere_in_box(n, r);
    let c = [(n as f64 - 1.0) / 2.0 * MM; 3];
    let mut o = opts(MM);
    let (m0, rep0) = mesh(&v, &o);
    assert!(rep0.hex_smoothing.is_none());
    o.hex_smoothing.enabled = true;
    let (m1, rep1) = mesh(&v, &o);
    // Labels, connectivity and facet lists unchanged; only nodes moved.
    assert_eq!(m0.solids, m1.solids);
    assert_eq!(m0.structure, m1.structure);
    assert_eq!(m0.nodes.len(), m1.nodes.len());
    assert_eq!(m0.exterior.len(), m1.exterior.len());
    assert_eq!(rep0.interface_facets, rep1.interface_facets);
    // No hexahedron below the bound (0.3 by default).
    let sm = rep1.hex_smoothing.as_ref().unwrap();
    assert_eq!(sm.min_scaled_jacobian_bound, 0.3);
    assert_eq!(sm.min_scaled_jacobian_before, 1.0);
    assert!((0..m1.solids.len()).all(|e| hex8_scaled_jacobian(&m1.hex_corners(e)) >= 0.3));
    assert!(rep1.quality.min_scaled_jacobian >= 0.3);
    assert_eq!(
        sm.min_scaled_jacobian_after,
        rep1.quality.min_scaled_jacobian
    );
    assert!(sm.interface_moved > 0 && sm.interface_moved <= sm.interface_nodes);
    // The radius error of the interface nodes shrinks.
    let (csf, soft) = (id("csf"), id("soft_tissue"));
    let (e0, e1) = (
        sphere_rms(&m0, soft, csf, c, r * MM),
        sphere_rms(&m1, soft, csf, c, r * MM),
    );
    eprintln!(
        "sphere radius RMS error: {:.4} mm -> {:.4} mm",
        e0 * 1e3,
        e1 * 1e3
    );
    assert!(e1 < 0.5 * e0, "{e0} -> {e1}");
    // The ball's volume moves toward 4/3 π r³.
    let exact = 4.0 / 3.0 * std::f64::consts::PI * (r * MM).powi(3);
    let vol = |rep: &MeshReport| {
        rep.structures
            .iter()
            .find(|s| s.id == csf)
            .unwrap()
            .mesh_volume_m3
    };
    eprintln!(
        "ball volume: voxels {:.1} mm³, smoothed {:.1} mm³, exact {:.1} mm³",
        vol(&rep0) * 1e9,
        vol(&rep1) * 1e9,
        exact * 1e9
    );
    assert!((vol(&rep1) - exact).abs() < 0.02 * exact);
    // Resampled to h = 2 mm: the nodes move toward the boundary of the 1 mm image, and
    // the radius error and ball volume error shrink there too.
    let mut o2 = opts(2.0 * MM);
    let (m20, rep20) = mesh(&v, &o2);
    o2.hex_smoothing.enabled = true;
    let (m21, rep21) = mesh(&v, &o2);
    let (e20, e21) = (
        sphere_rms(&m20, soft, csf, c, r * MM),
        sphere_rms(&m21, soft, csf, c, r * MM),
    );
    let image = rep20
        .structures
        .iter()
        .find(|s| s.id == csf)
        .unwrap()
        .image_volume_m3;
    eprintln!(
        "h = 2 mm: radius RMS error {:.4} mm -> {:.4} mm; ball volume {:+.2} % -> {:+.2} % of the image",
        e20 * 1e3,
        e21 * 1e3,
        100.0 * (vol(&rep20) / image - 1.0),
        100.0 * (vol(&rep21) / image - 1.0)
    );
    assert!(e21 < 0.7 * e20, "{e20} -> {e21}");
    assert!((vol(&rep21) - image).abs() < (vol(&rep20) - image).abs());
    // Deterministic; the report prints the before/after table.
    let (m2, _) = mesh(&v, &o);
    assert_eq!(m1.nodes, m2.nodes);
    let text = rep1.to_string();
    assert!(
        text.contains("interface smoothing") && text.contains("diff_before"),
        "{text}"
    );
}

#[test]
fn default_head_at_4_mm_with_interface_smoothing() {
    // Prints the quality table with the smoothing block (min scaled Jacobian before and
    // after, per-structure volume difference before and after):
    // `cargo test --test mesh_hex default_head_at_4_mm_with -- --nocapture`.
    let (labels, comp) = head();
    let (m0, _, wall0) = head_4mm();
    let mut o = MeshOptions::with_element_size(4.0 * MM);
    o.hex_smoothing.enabled = true;
    let t0 = std::time::Instant::now();
    let (m, rep) = build_mesh(labels, Some(comp), &table(), &o).unwrap();
    let wall = t0.elapsed().as_secs_f64();
    println!("{rep}");
    let sm = rep.hex_smoothing.as_ref().unwrap();
    println!("meshed in {wall0:.2} s without, {wall:.2} s with interface smoothing");
    assert_eq!(m0.solids, m.solids);
    assert_eq!(m0.structure, m.structure);
    // The picture of both (sagittal and axial cuts), kept in the test's target folder.
    let t = table();
    for (name, mesh) in [("head_4mm", m0), ("head_4mm_smoothed", &m)] {
        let planes = [0, 2].map(|k| headmodel::mesh::CutPlane::through_centre(mesh, k).unwrap());
        let p = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}.png"));
        let pic = headmodel::mesh::write_mesh_png(&p, mesh, Some(&t), &planes, None, true).unwrap();
        assert!(pic.legend.len() > 20, "{:?}", pic.legend);
        println!("wrote {}", p.display());
    }
    assert!(rep.quality.min_scaled_jacobian >= 0.3);
    assert!((0..m.solids.len()).all(|e| hex8_scaled_jacobian(&m.hex_corners(e)) >= 0.3));
    assert!(sm.interface_moved > sm.interface_nodes / 2, "{sm:?}");
    let summed = |rep: &MeshReport| {
        let sm = rep.hex_smoothing.as_ref().unwrap();
        let mut err = (0.0, 0.0);
        for (id, before) in &sm.volume_before_m3 {
            let s = rep.structures.iter().find(|s| s.id == *id).unwrap();
            err.0 += (before - s.image_volume_m3).abs();
            err.1 += (s.mesh_volume_m3 - s.image_volume_m3).abs();
        }
        err
    };
    let err = summed(&rep);
    println!(
        "summed |V_mesh - V_image|: {:.2} cm³ before, {:.2} cm³ after smoothing (thin layers protected)",
        err.0 * 1e6,
        err.1 * 1e6
    );
    // Without the thin-layer protection every two-label node moves: the summed volume
    // error shrinks at 4 mm (the resampler's inflated one-element skin is thinned).
    o.hex_smoothing.protect_thin_layers = false;
    let (m2, rep2) = build_mesh(labels, Some(comp), &table(), &o).unwrap();
    let err2 = summed(&rep2);
    let sm2 = rep2.hex_smoothing.as_ref().unwrap();
    println!(
        "unprotected: {} of {} interface nodes moved; summed |V_mesh - V_image|: {:.2} cm³ before, {:.2} cm³ after",
        sm2.interface_moved,
        sm2.interface_nodes,
        err2.0 * 1e6,
        err2.1 * 1e6
    );
    for s in &rep2.structures {
        println!(
            "  unprotected {:<24} {:+7.2} %",
            s.key, s.difference_percent
        );
    }
    assert!(rep2.quality.min_scaled_jacobian >= 0.3);
    assert_eq!(m2.structure, m.structure);
    assert!(err2.1 < err2.0, "{err2:?}");
}

/// A slab of `thick` 1 mm voxels of skin between soft tissue and csf, its planes tilted by
/// `tilt` (z rises `tilt` voxels per voxel in x).
fn slab(thick: usize, tilt: f64) -> LabelVolume {
    let (a, b, c) = (id("soft_tissue"), id("skin"), id("csf"));
    vol([40; 3], [0.0; 3], |i, _, k| {
        let z = k as f64 - tilt * i as f64;
        if z < 15.0 {
            a
        } else if z < 15.0 + thick as f64 {
            b
        } else if z < 30.0 {
            c
        } else {
            0
        }
    })
}

#[test]
fn thin_layer_protection_keeps_a_one_element_slab_and_still_smooths_a_thick_one() {
    let skin = id("skin");
    let diff = |v: &LabelVolume, smooth: bool, protect: bool| {
        let mut o = opts(2.0 * MM);
        o.hex_smoothing.enabled = smooth;
        o.hex_smoothing.protect_thin_layers = protect;
        let (_, rep) = mesh(v, &o);
        assert!(rep.quality.min_scaled_jacobian >= 0.3);
        rep.structures
            .iter()
            .find(|s| s.id == skin)
            .unwrap()
            .difference_percent
    };
    // A 2 mm slab tilted 0.3 at h = 2 mm: a staircase one element thick.
    let thin = slab(2, 0.3);
    let (plain, unprotected, protected) = (
        diff(&thin, false, true),
        diff(&thin, true, false),
        diff(&thin, true, true),
    );
    eprintln!("thin slab: {plain:+.2} % plain, {unprotected:+.2} % unprotected, {protected:+.2} % protected");
    assert!(unprotected < plain - 10.0, "{unprotected} vs {plain}");
    assert!(protected.abs() < unprotected.abs());
    // A 6 mm slab (three elements), tilted 0.3, and a flat 3 mm slab whose resampled layer
    // is too thin: smoothing brings both volumes closer to the image.
    for (t, tilt) in [(6, 0.3), (3, 0.0)] {
        let v = slab(t, tilt);
        let (plain, smoothed) = (diff(&v, false, true), diff(&v, true, true));
        eprintln!("{t} mm slab, tilt {tilt}: {plain:+.2} % -> {smoothed:+.2} %");
        assert!(smoothed.abs() < 0.5 * plain.abs(), "{plain} -> {smoothed}");
    }
}
