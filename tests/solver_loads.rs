//! Mesher mesh → solver input, and the surface loads (force patch, planar incident wave)
//! against hand-computed and analytic answers (issue 5).

mod solver_common;

use headmodel::anatomy::StructureTable;
use headmodel::image::LabelVolume;
use headmodel::material::{Material, MaterialLibrary, SolidMaterial};
use headmodel::mesh::{build_mesh, Facet, MeshOptions, Solids};
use headmodel::solver::loads::{
    exterior_facets, ForceHistory, ForcePatch, IncidentWave, PressureHistory, BLAST_WAVE_SPEED,
    FRIEDLANDER_DECAY, FRIEDLANDER_DURATION, FRIEDLANDER_PEAK,
};
use headmodel::solver::{block, from_mesh, Mesh, SolverConfig, SolverError};

const MM: f64 = 1e-3;

fn table() -> StructureTable {
    StructureTable::default_table()
}

/// A 6 × 6 × 8 voxel (1 mm) block in head layers along z: white matter (k 0–2), CSF (3),
/// skull table (4), diploë (5), skull table (6), skin (7).
fn head_layers() -> LabelVolume {
    solver_common::layered_labels(
        6,
        6,
        &[
            "cerebrum_white_matter",
            "cerebrum_white_matter",
            "cerebrum_white_matter",
            "csf",
            "skull_table",
            "skull_diploe",
            "skull_table",
            "skin",
        ],
    )
}

fn layered_mesh(membranes: bool) -> headmodel::mesh::Mesh {
    let mut o = MeshOptions::with_element_size(MM);
    if !membranes {
        o.membranes = Some(Vec::new());
    }
    build_mesh(&head_layers(), None, &table(), &o).unwrap().0
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sum_forces(f: &[[f64; 3]]) -> [f64; 3] {
    let mut s = [0.0; 3];
    for v in f {
        for c in 0..3 {
            s[c] += v[c];
        }
    }
    s
}

fn close3(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    let scale = b.iter().map(|x| x.abs()).fold(0.0, f64::max).max(1e-300);
    (0..3).all(|c| (a[c] - b[c]).abs() <= tol * scale)
}

// ---------------------------------------------------------------- from_mesh

#[test]
fn from_mesh_maps_structures_to_one_solid_per_material_key() {
    let m = layered_mesh(true);
    let lib = MaterialLibrary::default();
    let input = from_mesh(&m, &lib, &table()).unwrap();
    // Keys in order of first use (element order is x fastest, z slowest: bottom layer first).
    assert_eq!(
        input.material_keys,
        [
            "brain_white",
            "csf",
            "skull_table",
            "skull_diploe",
            "skin_soft_tissue"
        ]
    );
    assert_eq!(input.materials.len(), 5);
    let per_layer = 36;
    let counts: Vec<usize> = input.summary.materials.iter().map(|e| e.1).collect();
    assert_eq!(
        counts,
        [
            3 * per_layer,
            per_layer,
            2 * per_layer,
            per_layer,
            per_layer
        ]
    );
    for (key, _, vol) in &input.summary.materials {
        let n = input
            .summary
            .materials
            .iter()
            .find(|e| &e.0 == key)
            .unwrap()
            .1;
        assert!((vol - n as f64 * 1e-9).abs() < 1e-20, "{key}: {vol}");
    }
    assert_eq!(input.summary.structures["skull_table"], 2 * per_layer);
    // Element → material follows the layers; the solids are the library's.
    let Solids::Hex8(hex) = &m.solids else {
        panic!("the hex route gives hex8 solids")
    };
    for (e, &mi) in input.mesh.hex_material.iter().enumerate() {
        let tab = table();
        let key = &tab.by_id(m.structure[e]).unwrap().key;
        let (mk, Material::Solid(s)) = lib.material_for_structure(key).unwrap() else {
            panic!("solid")
        };
        assert_eq!(input.material_keys[mi as usize], mk);
        assert_eq!(input.materials[mi as usize].density(), s.density());
        assert_eq!(input.mesh.hex[e], hex[e]);
    }
    assert_eq!(input.mesh.nodes, m.nodes);
    // Transversely isotropic elements (the three skull layers) carry their axis.
    assert_eq!(input.summary.elements_with_axis, 3 * per_layer);
    for (e, p) in input.hex_points.iter().enumerate() {
        match m.material_axis[e] {
            Some(a) => {
                let n = dot(a, a).sqrt();
                assert!(close3(p.axis, a.map(|c| c / n), 1e-15));
            }
            None => assert_eq!(p.axis, [0.0, 0.0, 1.0]),
        }
        let is_ti = ["skull_table", "skull_diploe"]
            .contains(&input.material_keys[input.mesh.hex_material[e] as usize].as_str());
        assert_eq!(is_ti, m.material_axis[e].is_some(), "element {e}");
    }
    // Shells (the dura on the skull–CSF interface) are converted as membranes and
    // counted; their mass ρ t0 A joins the solids' below.
    assert!(!m.shells.is_empty());
    assert_eq!(input.summary.shell_count(), m.shells.len());
    assert_eq!(input.summary.shells["dura_mater"], 36);
    assert_eq!(input.summary.skipped_shell_count(), 0);
    let t0 = lib.membrane_thickness("dura_mater").unwrap();
    let shell_mass: f64 = m
        .shells
        .iter()
        .map(|s| s.nodes.normal_area(&m.nodes).1 * t0 * lib.get("membrane").unwrap().density())
        .sum();
    // The model: total lumped mass Σ ρ V, initial state with the axes.
    let dens: Vec<f64> = input.materials.iter().map(|s| s.density()).collect();
    let expect_mass: f64 = input
        .summary
        .materials
        .iter()
        .zip(&dens)
        .map(|(e, r)| r * e.2)
        .sum::<f64>()
        + shell_mass;
    let points = input.hex_points.clone();
    let (model, state) = input.into_model(SolverConfig::default()).unwrap();
    let mass: f64 = model.mass().iter().sum();
    assert!((mass / expect_mass - 1.0).abs() < 1e-12);
    assert_eq!(state.hex_points, points);
}

#[test]
fn from_mesh_errors_name_the_structure() {
    let m = layered_mesh(false);
    // skin mapped to the membrane material: a solid element cannot take it.
    let lib = MaterialLibrary::default()
        .with_overrides_from_str(r#"{"structures": {"skin": "membrane"}}"#, "override.json")
        .unwrap();
    let e = from_mesh(&m, &lib, &table()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("structure skin") && msg.contains("membrane"),
        "{msg}"
    );
    // A transversely isotropic element without an axis.
    let mut m2 = m.clone();
    let e0 = m2.material_axis.iter().position(Option::is_some).unwrap();
    m2.material_axis[e0] = None;
    let e = from_mesh(&m2, &MaterialLibrary::default(), &table()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("skull_table") && msg.contains("no material axis"),
        "{msg}"
    );
    // An id that is not in the table.
    let mut m3 = m.clone();
    m3.structure[3] = 250;
    let e = from_mesh(&m3, &MaterialLibrary::default(), &table()).unwrap_err();
    assert!(matches!(e, SolverError::InvalidInput { .. }));
    assert!(e.to_string().contains("element 3"), "{e}");
}

// ---------------------------------------------------------------- facets

fn unit_cube(n: usize) -> Mesh {
    let cells = [n; 3];
    let hex = block::hexahedra(cells);
    Mesh {
        nodes: block::nodes(cells, [1.0; 3]),
        hex_material: vec![0; hex.len()],
        hex,
        ..Mesh::default()
    }
}

fn facet_centre(nodes: &[[f64; 3]], f: &Facet) -> [f64; 3] {
    let mut c = [0.0; 3];
    for &n in &f.nodes {
        for a in 0..3 {
            c[a] += 0.25 * nodes[n as usize][a];
        }
    }
    c
}

#[test]
fn exterior_facets_of_a_cube_are_its_faces_with_outward_normals() {
    let mesh = unit_cube(4);
    let f = exterior_facets(&mesh);
    assert_eq!(f.len(), 6 * 16);
    let area: f64 = f.iter().map(|x| x.area).sum();
    assert!((area - 6.0).abs() < 1e-13);
    for x in &f {
        assert!((x.area - 1.0 / 16.0).abs() < 1e-15);
        let c = facet_centre(&mesh.nodes, x);
        // The outward normal points from the cube centre towards the facet.
        let d = [c[0] - 0.5, c[1] - 0.5, c[2] - 0.5];
        assert!((dot(d, x.normal) - 0.5).abs() < 1e-14, "{x:?}");
    }
}

// ---------------------------------------------------------------- force patch

#[test]
fn force_patch_sums_to_the_force_at_every_time() {
    let mesh = unit_cube(5);
    let facets = exterior_facets(&mesh);
    let hist = ForceHistory::table(vec![
        (0.0, [0.0; 3]),
        (1e-3, [300.0, -7900.0, 1250.0]),
        (3e-3, [0.0, 0.0, 0.0]),
    ])
    .unwrap();
    // A patch around an edge of the cube, so that facets of two faces share it.
    let patch = ForcePatch::new(&mesh.nodes, &facets, [1.0, 0.5, 1.0], 0.45, hist).unwrap();
    assert!(patch.nodes.len() > 10);
    let wsum: f64 = patch.weights.iter().sum();
    assert!((wsum - 1.0).abs() < 1e-15);
    let mut f = vec![[0.0; 3]; mesh.nodes.len()];
    for &t in &[0.0, 2.5e-4, 1e-3, 1.7e-3, 3e-3, 4e-3] {
        f.iter_mut().for_each(|v| *v = [0.0; 3]);
        patch.apply(t, &mut f);
        let s = sum_forces(&f);
        let want = patch.history.value(t);
        assert!(
            close3(s, want, 1e-14) || want == [0.0; 3] && s == [0.0; 3],
            "{t}: {s:?}"
        );
        // Only patch nodes are loaded.
        for (i, v) in f.iter().enumerate() {
            if !patch.nodes.contains(&(i as u32)) {
                assert_eq!(*v, [0.0; 3]);
            }
        }
    }
    assert_eq!(patch.history.value(1e-3), [300.0, -7900.0, 1250.0]);
}

#[test]
fn force_patch_weights_follow_the_attributed_area_on_a_graded_plate() {
    // A plate of 4 × 3 × 1 cells with graded spacing in x and y; the patch uses the top
    // facets only and covers the whole top face.
    let xs = [0.0, 1.0, 3.0, 4.0, 7.0];
    let ys = [0.0, 2.0, 2.5, 5.0];
    let n = [4, 3, 1];
    let mut nodes = block::nodes(n, [1.0; 3]);
    for k in 0..=1 {
        for j in 0..=3 {
            for i in 0..=4 {
                nodes[block::node_index(n, i, j, k) as usize] = [xs[i], ys[j], 0.5 * k as f64];
            }
        }
    }
    let hex = block::hexahedra(n);
    let mesh = Mesh {
        nodes,
        hex_material: vec![0; hex.len()],
        hex,
        ..Mesh::default()
    };
    let top: Vec<Facet> = exterior_facets(&mesh)
        .into_iter()
        .filter(|f| f.normal[2] > 0.5)
        .collect();
    assert_eq!(top.len(), 12);
    let f = [0.0, 0.0, -35.0];
    let hist = ForceHistory::table(vec![(0.0, f), (1.0, f)]).unwrap();
    let patch = ForcePatch::new(&mesh.nodes, &top, [3.5, 2.5, 0.5], 10.0, hist).unwrap();
    assert_eq!(patch.nodes.len(), 20);
    assert!((patch.area() - 35.0).abs() < 1e-12);
    // Hand answer: node (i, j) gets a quarter of each adjacent cell's area.
    let width = |c: &[f64], i: usize| {
        let l = if i > 0 { c[i] - c[i - 1] } else { 0.0 };
        let r = if i + 1 < c.len() {
            c[i + 1] - c[i]
        } else {
            0.0
        };
        (l, r)
    };
    for (&node, (&w, &a)) in patch
        .nodes
        .iter()
        .zip(patch.weights.iter().zip(&patch.areas))
    {
        let node = node as usize;
        let i = node % 5;
        let j = (node / 5) % 4;
        assert_eq!(node / 20, 1, "top nodes only");
        let (xl, xr) = width(&xs, i);
        let (yl, yr) = width(&ys, j);
        let expect = 0.25 * (xl + xr) * (yl + yr);
        assert!((a - expect).abs() < 1e-13, "node {node}: {a} vs {expect}");
        assert!((w - expect / 35.0).abs() < 1e-15);
    }
    let mut out = vec![[0.0; 3]; mesh.nodes.len()];
    patch.apply(0.5, &mut out);
    // Corner (0, 0): area 1 · 2 / 4 = 0.5 m² → 0.5/35 of the force.
    let c = block::node_index(n, 0, 0, 1) as usize;
    assert!((out[c][2] - (-35.0 * 0.5 / 35.0)).abs() < 1e-13);
    // Radius selection: a small radius about the corner takes that node only.
    let hist = ForceHistory::table(vec![(0.0, f)]).unwrap();
    let one = ForcePatch::new(&mesh.nodes, &top, [0.0, 0.0, 0.5], 0.5, hist).unwrap();
    assert_eq!(one.nodes, [c as u32]);
    assert_eq!(one.weights, [1.0]);
    let hist = ForceHistory::table(vec![(0.0, f)]).unwrap();
    assert!(ForcePatch::new(&mesh.nodes, &top, [0.0, 0.0, 9.0], 0.5, hist).is_err());
}

#[test]
fn impulse_equals_momentum_change_of_a_free_layered_block() {
    let m = layered_mesh(false);
    let input = from_mesh(&m, &MaterialLibrary::default(), &table()).unwrap();
    let (model, mut state) = input.into_model(SolverConfig::default()).unwrap();
    let dt = model.dt();
    // Triangle pulse with its corners on the step grid: the leapfrog impulse
    // Δt/2 F(t0) + Δt Σ_{n≥1} F(t_n) is then the exact integral.
    let peak = [40.0, -120.0, -250.0];
    let hist = ForceHistory::table(vec![
        (0.0, [0.0; 3]),
        (20.0 * dt, peak),
        (40.0 * dt, [0.0; 3]),
    ])
    .unwrap();
    let impulse = hist.impulse();
    for c in 0..3 {
        assert!((impulse[c] - 20.0 * dt * peak[c]).abs() < 1e-12 * peak[c].abs() * dt * 20.0);
    }
    let top = [3.0 * MM, 3.0 * MM, 8.0 * MM];
    let patch = ForcePatch::new(&m.nodes, &m.exterior, top, 2.5 * MM, hist).unwrap();
    let mut scratch = model.scratch();
    model
        .run(&mut state, &mut scratch, 60, |t, f| patch.apply(t, f))
        .unwrap();
    let mut p = [0.0; 3];
    for (v, &mi) in state.velocity.iter().zip(model.mass()) {
        for c in 0..3 {
            p[c] += mi * v[c];
        }
    }
    let scale = impulse.iter().map(|x| x.abs()).fold(0.0, f64::max);
    for c in 0..3 {
        assert!(
            (p[c] - impulse[c]).abs() < 1e-9 * scale,
            "momentum {p:?} vs impulse {impulse:?}"
        );
    }
    assert!(state.energies.balance_error_percent() < 1e-6);
    assert!(state.energies.external > 0.0);
}

// ---------------------------------------------------------------- incident wave

#[test]
fn normal_wave_loads_the_front_face_at_its_arrival_time() {
    let mesh = unit_cube(4);
    let facets = exterior_facets(&mesh);
    let c = BLAST_WAVE_SPEED;
    // Plane at x = −0.5 m travelling +x: the front face x = 0 is d = 0.5 m away.
    let wave = IncidentWave::new(
        &facets,
        &mesh.nodes,
        PressureHistory::default(),
        [-0.5, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        c,
        1.0,
    )
    .unwrap();
    assert_eq!(wave.loaded_facets(), 16);
    let arrival = 0.5 / c;
    for a in wave.arrival_times() {
        assert!((a - arrival).abs() < 1e-15);
    }
    let mut f = vec![[0.0; 3]; mesh.nodes.len()];
    let p = PressureHistory::default();
    for &tau in &[-1e-6, 0.0, 1e-4, 1e-3, 2.0e-3, 2.5e-3] {
        f.iter_mut().for_each(|v| *v = [0.0; 3]);
        let t = arrival + tau;
        wave.apply(t, &mut f);
        let s = sum_forces(&f);
        let want = p.value(t - arrival); // × A = 1 m², along +x
        assert!(
            (s[0] - want).abs() <= 1e-12 * FRIEDLANDER_PEAK,
            "τ = {tau}: {s:?}"
        );
        assert!(s[1].abs() < 1e-9 && s[2].abs() < 1e-9);
        // Only nodes of the front face x = 0 are loaded.
        for (x, v) in mesh.nodes.iter().zip(&f) {
            if x[0] > 0.0 {
                assert_eq!(*v, [0.0; 3]);
            }
        }
    }
    // Nothing before arrival.
    f.iter_mut().for_each(|v| *v = [0.0; 3]);
    wave.apply(arrival * (1.0 - 1e-9), &mut f);
    assert!(f.iter().all(|v| *v == [0.0; 3]));
    // Reflection factor scales the load.
    let reflected = IncidentWave::new(
        &facets,
        &mesh.nodes,
        PressureHistory::default(),
        [-0.5, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        c,
        4.2,
    )
    .unwrap();
    f.iter_mut().for_each(|v| *v = [0.0; 3]);
    reflected.apply(arrival, &mut f);
    assert!((sum_forces(&f)[0] - 4.2 * FRIEDLANDER_PEAK).abs() < 1e-9 * FRIEDLANDER_PEAK);
}

#[test]
fn oblique_wave_loads_each_facing_facet_from_its_own_arrival_time() {
    let mesh = unit_cube(4);
    let facets = exterior_facets(&mesh);
    let c = 727.0;
    let s2 = std::f64::consts::FRAC_1_SQRT_2;
    let n = [s2, s2, 0.0];
    let wave = IncidentWave::new(
        &facets,
        &mesh.nodes,
        PressureHistory::default(),
        [0.0; 3],
        [1.0, 1.0, 0.0],
        c,
        1.0,
    )
    .unwrap();
    // Faces x = 0 and y = 0 face the wave; x = 1, y = 1 face away; z faces are parallel.
    assert_eq!(wave.loaded_facets(), 32);
    let p = PressureHistory::default();
    // Hand answer: on x = 0 the facet centres are (0, yc, zc), d = yc/√2; on y = 0, d = xc/√2.
    let centres = [0.125, 0.375, 0.625, 0.875];
    let expect = |t: f64| {
        let mut fx = 0.0;
        let mut fy = 0.0;
        for &u in &centres {
            // 4 facets (over z) per centre coordinate, area 1/16 each.
            let load = 4.0 / 16.0 * p.value(t - u * s2 / c);
            fx += load; // face x = 0, normal −x: force +x
            fy += load; // face y = 0, normal −y: force +y
        }
        [fx, fy, 0.0]
    };
    let mut f = vec![[0.0; 3]; mesh.nodes.len()];
    for k in 0..40 {
        let t = k as f64 * 1e-4;
        f.iter_mut().for_each(|v| *v = [0.0; 3]);
        wave.apply(t, &mut f);
        let s = sum_forces(&f);
        let e = expect(t);
        assert!(
            (s[0] - e[0]).abs() < 1e-9 * FRIEDLANDER_PEAK
                && (s[1] - e[1]).abs() < 1e-9 * FRIEDLANDER_PEAK
                && s[2].abs() < 1e-9 * FRIEDLANDER_PEAK,
            "t = {t}: {s:?} vs {e:?}"
        );
        // Nodes of the faces facing away (and not on a loaded face) get nothing.
        for (x, v) in mesh.nodes.iter().zip(&f) {
            if x[0] > 0.0 && x[1] > 0.0 {
                assert_eq!(*v, [0.0; 3]);
            }
        }
    }
    // A facet at distance d gets nothing before d/c: check per facet just before and after.
    for fc in &facets {
        let cen = facet_centre(&mesh.nodes, fc);
        if dot(n, fc.normal) >= 0.0 {
            continue;
        }
        let d = dot(cen, n);
        let single = IncidentWave::new(
            std::slice::from_ref(fc),
            &mesh.nodes,
            PressureHistory::default(),
            [0.0; 3],
            n,
            c,
            1.0,
        )
        .unwrap();
        f.iter_mut().for_each(|v| *v = [0.0; 3]);
        single.apply(d / c * (1.0 - 1e-9) - 1e-15, &mut f);
        assert!(
            f.iter().all(|v| *v == [0.0; 3]),
            "facet at d = {d} loaded early"
        );
        single.apply(d / c + 1e-7, &mut f);
        let s = sum_forces(&f);
        let want = fc.normal.map(|v| -v * fc.area * p.value(1e-7));
        assert!(close3(s, want, 1e-9), "{s:?} vs {want:?}");
    }
}

#[test]
fn friedlander_impulse_through_the_wave_load_matches_the_closed_form() {
    let (ps, tp, b) = (FRIEDLANDER_PEAK, FRIEDLANDER_DURATION, FRIEDLANDER_DECAY);
    let closed = ps * tp * (b - 1.0 + (-b).exp()) / (b * b);
    let p = PressureHistory::default();
    assert!((p.impulse() / closed - 1.0).abs() < 1e-15);
    // Net x force on a 1 m² front face, sampled every t⁺/20 000, trapezoid rule, with the
    // plane on the face so that the wave arrives at t = 0.
    let mesh = unit_cube(2);
    let facets = exterior_facets(&mesh);
    let wave = IncidentWave::new(
        &facets,
        &mesh.nodes,
        p,
        [0.0; 3],
        [1.0, 0.0, 0.0],
        727.0,
        1.0,
    )
    .unwrap();
    let n = 20_000;
    let h = tp / n as f64;
    let mut f = vec![[0.0; 3]; mesh.nodes.len()];
    let mut integral = 0.0;
    for k in 0..=n + 100 {
        f.iter_mut().for_each(|v| *v = [0.0; 3]);
        wave.apply(k as f64 * h, &mut f);
        let w = if k == 0 { 0.5 } else { 1.0 };
        integral += w * h * sum_forces(&f)[0];
    }
    assert!(
        (integral / closed - 1.0).abs() < 1e-6,
        "impulse {integral} Pa·s·m² vs closed form {closed}"
    );
}
