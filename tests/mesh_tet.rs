//! Route 2 (conforming tetrahedra on a BCC lattice): conformity, no straddling, positive
//! volumes, quality bounds, volume fidelity, membranes and the default head at 6 mm
//! (issue 3).

use std::collections::HashMap;

use headmodel::anatomy::{default_head, StructureTable};
use headmodel::image::{axis_aligned_affine, LabelVolume, Volume};
use headmodel::mesh::{
    build_mesh, tet4_quality, Mesh, MeshMethod, MeshOptions, MeshReport, Solids, TET4_FACES,
};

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

fn tet_opts(h: f64) -> MeshOptions {
    let mut o = MeshOptions::with_element_size(h);
    o.method = MeshMethod::Tet;
    o.membranes = Some(Vec::new());
    o
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Conformity, orientation, quality bounds and the facet lists of a tet mesh.
///
/// * every element positive and within the bounds (min dihedral ≥ `dmin`, in-out ≥
///   `rmin`);
/// * every face shared by at most two elements; the faces of one element are exactly the
///   exterior facets, the faces between two structures exactly the interface facets
///   (each once, on the lower id's side), with unit normals pointing out of the element;
/// * no element has a node set outside the node set of its structure.
fn check(m: &Mesh, dmin: f64, rmin: f64) {
    let Solids::Tet4(conn) = &m.solids else {
        panic!("tet route gives tet4")
    };
    assert_eq!(m.structure.len(), conn.len());
    for e in 0..conn.len() {
        let q = tet4_quality(&m.tet_corners(e));
        assert!(q.volume > 0.0, "element {e} inverted: {q:?}");
        assert!(q.min_dihedral_deg >= dmin, "element {e}: {q:?}");
        assert!(q.in_out_ratio >= rmin, "element {e}: {q:?}");
    }
    let mut faces: HashMap<[u32; 3], Vec<(u32, u8)>> = HashMap::new();
    for (e, c) in conn.iter().enumerate() {
        for (k, f) in TET4_FACES.iter().enumerate() {
            let mut key = f.map(|i| c[i]);
            key.sort_unstable();
            faces.entry(key).or_default().push((e as u32, k as u8));
        }
    }
    let mut exterior = Vec::new();
    let mut interface = Vec::new();
    for (_, v) in faces {
        assert!(v.len() <= 2, "face shared by {} elements", v.len());
        if v.len() == 1 {
            exterior.push(v[0]);
        } else {
            let (a, b) = (m.structure[v[0].0 as usize], m.structure[v[1].0 as usize]);
            if a != b {
                interface.push(if a < b { v[0] } else { v[1] });
            }
        }
    }
    exterior.sort_unstable();
    interface.sort_unstable();
    let mut ext: Vec<(u32, u8)> = m.exterior.iter().map(|f| (f.element, f.face)).collect();
    ext.sort_unstable();
    assert_eq!(ext, exterior, "exterior facets");
    let mut itf: Vec<(u32, u8)> = m
        .interfaces
        .iter()
        .flat_map(|s| s.facets.iter().map(|f| (f.element, f.face)))
        .collect();
    itf.sort_unstable();
    assert_eq!(itf, interface, "interface facets");
    for s in &m.interfaces {
        assert!(s.a < s.b);
        for f in &s.facets {
            assert_eq!(m.structure[f.element as usize], s.a);
        }
    }
    for f in m
        .exterior
        .iter()
        .chain(m.interfaces.iter().flat_map(|s| &s.facets))
    {
        let own = TET4_FACES[f.face as usize].map(|k| conn[f.element as usize][k]);
        assert_eq!(f.nodes.tri(), Some(own));
        let d = sub(
            f.nodes.centre(&m.nodes),
            m.element_centre(f.element as usize),
        );
        assert!(dot(d, f.normal) > 0.0, "facet points inward");
        assert!((dot(f.normal, f.normal) - 1.0).abs() < 1e-12);
        assert!(f.area > 0.0);
    }
    for s in &m.element_sets {
        let ns = m.node_set(&s.name).unwrap();
        for &e in &s.ids {
            for n in m.solids.nodes(e as usize) {
                assert!(ns.ids.binary_search(n).is_ok());
            }
        }
    }
}

/// A ball of radius `r` voxels (label `inner`) centred in an `n`³ box of `outer`, 1 mm.
fn ball_in_box(n: usize, r: f64, inner: u8, outer: u8) -> LabelVolume {
    let c = (n as f64 - 1.0) / 2.0;
    vol([n; 3], [0.0; 3], |i, j, k| {
        let d2 = (i as f64 - c).powi(2) + (j as f64 - c).powi(2) + (k as f64 - c).powi(2);
        if d2 <= r * r {
            inner
        } else {
            outer
        }
    })
}

fn mesh(labels: &LabelVolume, o: &MeshOptions) -> (Mesh, MeshReport) {
    build_mesh(labels, None, &table(), o).unwrap()
}

/// Unsnapped: the lattice tetrahedra reproduce the voxel volumes exactly (12 centroids per
/// voxel) and keep the BCC quality (60°, 0.9487).
#[test]
fn unsnapped_lattice_keeps_voxel_volumes_exactly() {
    let v = ball_in_box(12, 4.0, id("csf"), id("soft_tissue"));
    let mut o = tet_opts(MM);
    o.tet.snap_passes = 0;
    o.tet.smooth_passes = 0;
    let (m, rep) = mesh(&v, &o);
    assert_eq!(m.solids.len(), 12 * 12usize.pow(3));
    for s in &rep.structures {
        assert!(
            s.difference_percent.abs() < 1e-9,
            "{}: {}",
            s.key,
            s.difference_percent
        );
    }
    assert!((rep.quality.tet.as_ref().unwrap().min_dihedral_deg - 60.0).abs() < 1e-9);
    assert!((rep.quality.tet.as_ref().unwrap().min_in_out_ratio - 0.9f64.sqrt()).abs() < 1e-9);
    check(&m, 59.999, 0.948);
    // Every element of the box lies in it; all 12 per voxel for the outer label too.
    let csf = rep.structures.iter().find(|s| s.key == "csf").unwrap();
    assert_eq!(csf.elements, 12 * v.count(id("csf")));
}

/// Three materials (ball, shell, box) meshed at 2 mm from a 1 mm image: conforming,
/// bounded quality, no element straddling the analytic interfaces by more than an element,
/// interfaces pulled onto the smooth spheres, and every structure's volume within 5 % of
/// the resampled grid's (the unsnapped lattice mesh, exact to it) and within 8 % of the
/// 1 mm image (the resampling itself changes the shell by −6.3 %).
#[test]
fn three_material_balls_conform_and_keep_their_volume() {
    let n = 40;
    let c = (n as f64 - 1.0) / 2.0;
    let (r1, r2) = (8.0, 14.0);
    let (a, b, out) = (id("csf"), id("cerebrum_grey_matter"), id("soft_tissue"));
    let v = vol([n; 3], [0.0; 3], |i, j, k| {
        let d = ((i as f64 - c).powi(2) + (j as f64 - c).powi(2) + (k as f64 - c).powi(2)).sqrt();
        if d <= r1 {
            a
        } else if d <= r2 {
            b
        } else {
            out
        }
    });
    let h = 2.0 * MM;
    let (m, rep) = mesh(&v, &tet_opts(h));
    println!("{rep}");
    check(&m, 15.0, 0.2);
    assert!(
        rep.quality.tet.as_ref().unwrap().min_dihedral_deg >= 15.0
            && rep.quality.tet.as_ref().unwrap().min_in_out_ratio >= 0.2
    );
    let mut flat = tet_opts(h);
    flat.tet.snap_passes = 0;
    flat.tet.smooth_passes = 0;
    let (_, frep) = mesh(&v, &flat);
    for (s, f) in rep.structures.iter().zip(&frep.structures) {
        assert!(
            s.difference_percent.abs() < 8.0,
            "{}: {:+.2} %",
            s.key,
            s.difference_percent
        );
        let d = s.mesh_volume_m3 / f.mesh_volume_m3 - 1.0;
        assert!(
            d.abs() < 0.05,
            "{}: {:+.2} % of the resampled grid",
            s.key,
            100.0 * d
        );
    }
    // Centre of the ball in world metres (voxel centres at i mm).
    let centre = [c * MM; 3];
    let radius = |p: [f64; 3]| dot(sub(p, centre), sub(p, centre)).sqrt() / MM;
    // No straddling: each element lies on its own side of the analytic spheres, up to one
    // element size (2 mm, the resampling and lattice resolution).
    for e in 0..m.solids.len() {
        let rc = radius(m.element_centre(e));
        let l = m.structure[e];
        let (lo, hi) = if l == a {
            (0.0, r1)
        } else if l == b {
            (r1, r2)
        } else {
            (r2, f64::INFINITY)
        };
        assert!(
            rc > lo - 2.0 && rc < hi + 2.0,
            "element {e} ({l}) at r = {rc}"
        );
    }
    // Snapped interface nodes: the a|b interface lies within 0.75 mm of r1 on average.
    let s = m.interface(a, b).unwrap();
    let mean: f64 = s
        .facets
        .iter()
        .map(|f| (radius(f.nodes.centre(&m.nodes)) - (r1 + 0.5)).abs())
        .sum::<f64>()
        / s.facets.len() as f64;
    assert!(
        mean < 0.75,
        "mean distance of the interface from the sphere {mean} mm"
    );
    // Exterior: on the box faces (x = −0.5 mm or 39.5 mm on some axis), within h/2.
    for f in &m.exterior {
        let p = f.nodes.centre(&m.nodes).map(|x| x / MM);
        let d = p
            .iter()
            .map(|&x| (x + 0.5).abs().min((x - 39.5).abs()))
            .fold(f64::INFINITY, f64::min);
        assert!(d <= 1.0, "exterior facet at {p:?} mm");
    }
    // The box is 40 mm: total volume exact up to the snapped exterior (box faces are flat:
    // background | soft tissue nodes move along the face normal onto the box surface at
    // most, so the total volume stays within 1 %).
    let total: f64 = (0..m.solids.len()).map(|e| m.element_volume(e)).sum();
    assert!((total / (40.0 * MM).powi(3) - 1.0).abs() < 0.01, "{total}");
}

#[test]
fn membranes_are_triangles_on_the_interface() {
    // Eye ball in soft tissue: the sclera covers the eye.
    let v = ball_in_box(16, 5.0, id("eyes"), id("soft_tissue"));
    let mut o = tet_opts(MM);
    o.membranes = Some(vec!["sclera".into()]);
    let (m, rep) = mesh(&v, &o);
    check(&m, 15.0, 0.2);
    let set = m.shell_set("sclera").unwrap();
    assert_eq!(set.ids.len(), m.shells.len());
    let itf = m.interface(id("soft_tissue"), id("eyes")).unwrap();
    assert_eq!(m.shells.len(), itf.facets.len());
    let mut area = 0.0;
    for sh in &m.shells {
        assert_eq!(sh.nodes.len(), 3);
        assert_eq!(m.structure[sh.element_a as usize], id("eyes"));
        assert_eq!(
            m.structure[sh.element_b.unwrap() as usize],
            id("soft_tissue")
        );
        // Normal from the eye (a) outward.
        let (n, a) = sh.nodes.normal_area(&m.nodes);
        let d = sub(
            sh.nodes.centre(&m.nodes),
            m.element_centre(sh.element_a as usize),
        );
        assert!(dot(n, d) > 0.0);
        area += a;
    }
    let mb = &rep.membranes[0];
    assert_eq!(mb.quads, m.shells.len());
    assert!((mb.area_m2 - area).abs() < 1e-12 * area.max(1.0));
    // Sphere of radius ~5.5 mm: area 4π r² ≈ 380 mm²; the triangulated surface is within
    // 30 % of it (the voxel staircase itself has 1.5 times the area; nodes farther than
    // 0.4 h from the interface stay on the lattice).
    let expect = 4.0 * std::f64::consts::PI * 5.5f64.powi(2) * 1e-6;
    assert!((area / expect - 1.0).abs() < 0.30, "{area} vs {expect}");
}

#[test]
fn mirrored_affine_keeps_elements_positive() {
    let mut v = ball_in_box(10, 3.0, id("csf"), id("soft_tissue"));
    let mut a = *v.affine();
    a[(0, 0)] = -MM;
    v.set_affine(a).unwrap();
    let (m, _) = mesh(&v, &tet_opts(MM));
    check(&m, 15.0, 0.2);
}

#[test]
fn meshing_is_deterministic_for_any_thread_count() {
    let v = ball_in_box(20, 6.0, id("csf"), id("soft_tissue"));
    let o = tet_opts(2.0 * MM);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| mesh(&v, &o).0);
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| mesh(&v, &o).0);
    assert_eq!(one, two);
}

#[test]
fn bad_tet_options_are_named() {
    let v = ball_in_box(8, 2.0, id("csf"), id("soft_tissue"));
    let mut o = tet_opts(MM);
    o.tet.min_dihedral_deg = 75.0;
    let e = build_mesh(&v, None, &table(), &o).unwrap_err().to_string();
    assert!(e.contains("tet.min_dihedral_deg"), "{e}");
    let mut o = tet_opts(MM);
    o.max_memory_bytes = 1000;
    let e = build_mesh(&v, None, &table(), &o).unwrap_err().to_string();
    assert!(e.contains("too large"), "{e}");
}

/// The default head at 6 mm: quality bounds, conformity, every structure kept, volumes as
/// the hex route's within the stated tolerance, membranes as triangles, axes on the TI
/// parts.
#[test]
fn default_head_at_6_mm() {
    let (labels, comp) = default_head().unwrap();
    let mut o = MeshOptions::with_element_size(6.0 * MM);
    o.method = MeshMethod::Tet;
    let (m, rep) = build_mesh(&labels, Some(&comp), &table(), &o).unwrap();
    println!("{rep}");
    check(&m, 10.0, 0.10);
    assert!(rep.quality.tet.as_ref().unwrap().min_dihedral_deg >= 10.0);
    assert!(rep.quality.tet.as_ref().unwrap().min_in_out_ratio >= 0.10);
    let mut ho = MeshOptions::with_element_size(6.0 * MM);
    ho.membranes = o.membranes.clone();
    let (_, hrep) = build_mesh(&labels, Some(&comp), &table(), &ho).unwrap();
    // Same structures as the hex route, which meshes the resampled grid exactly; each tet
    // volume within 8 % of it, 15 % for the structures thinner than h (rescued by the
    // resampler: one-element layers whose both faces move).
    assert_eq!(rep.structures.len(), hrep.structures.len());
    let rescued: Vec<u8> = rep
        .resample
        .as_ref()
        .unwrap()
        .labels
        .iter()
        .filter(|c| c.rescued)
        .map(|c| c.label)
        .collect();
    for (t, hx) in rep.structures.iter().zip(&hrep.structures) {
        assert_eq!(t.key, hx.key);
        assert!(!t.vanished, "{} vanished", t.key);
        let d = t.mesh_volume_m3 / hx.mesh_volume_m3 - 1.0;
        let tol = if rescued.contains(&t.id) { 0.15 } else { 0.08 };
        println!("{:<26} tet/hex {:+6.1} %", t.key, 100.0 * d);
        assert!(d.abs() < tol, "{}: tet {:+.1} % of hex", t.key, 100.0 * d);
    }
    assert_eq!(rep.membranes.len(), 5);
    for mb in &rep.membranes {
        assert!(mb.quads > 0, "{} has no shells", mb.key);
    }
    assert!(m.shells.iter().all(|s| s.nodes.len() == 3));
    for e in 0..m.solids.len() {
        let k = table().by_id(m.structure[e]).unwrap().key.clone();
        let ti = [
            "skull_table",
            "skull_diploe",
            "mandible",
            "cervical_vertebrae",
        ]
        .contains(&k.as_str());
        assert_eq!(m.material_axis[e].is_some(), ti, "{k}");
    }
}

/// Solver smoke test: a two-material tet mesh (brain-like grey matter ball in soft tissue,
/// with the skull's transversely isotropic table as a layer) converted by `from_mesh` to
/// the solver's tet4 arrays, pushed on its top by a force patch for 60 steps: the impulse
/// equals the momentum change and the energy balances.
#[test]
fn tet_mesh_runs_in_the_solver_with_energy_balance() {
    use headmodel::material::MaterialLibrary;
    use headmodel::solver::{from_mesh, ForceHistory, ForcePatch, SolverConfig};
    let (g, s, t) = (
        id("cerebrum_grey_matter"),
        id("soft_tissue"),
        id("skull_table"),
    );
    let v = vol([8, 8, 8], [0.0; 3], |i, j, k| {
        if k >= 6 {
            t
        } else if (2..6).contains(&i) && (2..6).contains(&j) && (1..5).contains(&k) {
            g
        } else {
            s
        }
    });
    let (m, _) = mesh(&v, &tet_opts(2.0 * MM));
    check(&m, 15.0, 0.2);
    let input = from_mesh(&m, &MaterialLibrary::default(), &table()).unwrap();
    assert_eq!(input.mesh.tet.len(), m.solids.len());
    assert!(input.mesh.hex.is_empty() && input.hex_points.is_empty());
    assert_eq!(input.tet_points.len(), m.solids.len());
    // The skull table elements carry their axis into the point state.
    let n_table = m.structure.iter().filter(|&&l| l == t).count();
    assert!(n_table > 0 && input.summary.elements_with_axis == n_table);
    let vol_sum: f64 = input.summary.materials.iter().map(|x| x.2).sum();
    let mesh_vol: f64 = (0..m.solids.len()).map(|e| m.element_volume(e)).sum();
    assert!((vol_sum - mesh_vol).abs() < 1e-12 * mesh_vol);
    let (model, mut state) = input.into_model(SolverConfig::default()).unwrap();
    let dt = model.dt();
    let peak = [0.0, 0.0, -50.0];
    let hist = ForceHistory::table(vec![
        (0.0, [0.0; 3]),
        (20.0 * dt, peak),
        (40.0 * dt, [0.0; 3]),
    ])
    .unwrap();
    let impulse = hist.impulse();
    let top = [4.0 * MM, 4.0 * MM, 8.0 * MM];
    let patch = ForcePatch::new(&m.nodes, &m.exterior, top, 3.0 * MM, hist).unwrap();
    let mut scratch = model.scratch();
    model
        .run(&mut state, &mut scratch, 60, |t, f| patch.apply(t, f))
        .unwrap();
    let mut p = [0.0; 3];
    for (vel, &mi) in state.velocity.iter().zip(model.mass()) {
        for c in 0..3 {
            p[c] += mi * vel[c];
        }
    }
    assert!(
        (p[2] - impulse[2]).abs() < 1e-9 * impulse[2].abs(),
        "{p:?} vs {impulse:?}"
    );
    assert!(state.energies.external > 0.0 && state.energies.internal > 0.0);
    assert!(
        state.energies.balance_error_percent() < 1e-3,
        "{:?}",
        state.energies
    );
}

/// LS-DYNA keyword export of a tet mesh: solids as `n1 n2 n3 n4 n4 n4 n4 n4` with
/// ELFORM 13, triangle shells and exterior segments repeating their third node.
#[test]
fn lsdyna_writes_tets_as_degenerate_solids() {
    use headmodel::material::MaterialLibrary;
    use headmodel::mesh::lsdyna::write_k_to;
    let v = ball_in_box(8, 2.5, id("eyes"), id("soft_tissue"));
    let mut o = tet_opts(MM);
    o.membranes = Some(vec!["sclera".into()]);
    let (m, _) = mesh(&v, &o);
    let mut buf = Vec::new();
    write_k_to(&mut buf, &m, &MaterialLibrary::default()).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let mut kw: Vec<(String, Vec<String>)> = Vec::new();
    for line in text.lines().filter(|l| !l.starts_with('$')) {
        if line.starts_with('*') {
            kw.push((line.to_string(), Vec::new()));
        } else if let Some(k) = kw.last_mut() {
            k.1.push(line.to_string());
        }
    }
    let block = |name: &str| &kw.iter().find(|(k, _)| k == name).unwrap().1;
    let ints = |l: &str, w: usize| -> Vec<u64> {
        (0..l.len().div_ceil(w))
            .map(|i| l[i * w..((i + 1) * w).min(l.len())].trim().parse().unwrap())
            .collect()
    };
    let Solids::Tet4(conn) = &m.solids else {
        panic!("tet4")
    };
    let solids = block("*ELEMENT_SOLID");
    assert_eq!(solids.len(), conn.len());
    for l in solids {
        let f = ints(l, 8);
        let e = f[0] as usize - 1;
        let want: Vec<u64> = (0..8).map(|k| conn[e][k.min(3)] as u64 + 1).collect();
        assert_eq!(&f[2..], &want[..]);
        assert_eq!(f[1], m.structure[e] as u64);
    }
    let shells = block("*ELEMENT_SHELL");
    assert_eq!(shells.len(), m.shells.len());
    for l in shells {
        let f = ints(l, 8);
        let s = &m.shells[f[0] as usize - 1 - conn.len()];
        let n: Vec<u64> = s.nodes.iter().map(|&x| x as u64 + 1).collect();
        assert_eq!(&f[2..], &[n[0], n[1], n[2], n[2]]);
    }
    assert_eq!(block("*SECTION_SOLID")[0], format!("{:>10}{:>10}", 1, 13));
    let seg = block("*SET_SEGMENT_TITLE");
    assert_eq!(seg.len() - 2, m.exterior.len());
    for (l, f) in seg[2..].iter().zip(&m.exterior) {
        let n: Vec<u64> = f.nodes.iter().map(|&x| x as u64 + 1).collect();
        assert_eq!(ints(l, 10), [n[0], n[1], n[2], n[2]]);
    }
}
