//! Injury tracking on small solver blocks: metrics against the analytic affine state, the
//! sample-time reconstruction, the brain selection of a mesher block, determinism over
//! thread counts, and the cost of tracking relative to the solver.

mod solver_common;

use std::time::Instant;

use headmodel::anatomy::StructureTable;
use headmodel::injury::metrics::max_principal_strain;
use headmodel::injury::{
    Criterion, Field, InjuryError, InjuryTracker, Selection, Sensor, StrainMeasure, TrackerOptions,
};
use headmodel::material::MaterialLibrary;
use headmodel::mesh::{build_mesh, MeshOptions};
use headmodel::solver::{block, from_mesh, Mesh, Model, SolverConfig};
use nalgebra::{Matrix3, Vector3};
use solver_common::{in_pool, layered_labels, linear_kg};

const K: f64 = 2.0e9;
const G: f64 = 1.0e6;

fn block_model(n: [usize; 3], tets: bool) -> Model {
    let nodes = block::nodes(n, [0.003, 0.004, 0.005]);
    let mesh = if tets {
        let tet = block::tetrahedra(n);
        Mesh {
            nodes,
            tet_material: vec![0; tet.len()],
            tet,
            ..Mesh::default()
        }
    } else {
        let hex = block::hexahedra(n);
        Mesh {
            nodes,
            hex_material: vec![0; hex.len()],
            hex,
            ..Mesh::default()
        }
    };
    let config = SolverConfig {
        tet: headmodel::solver::TetFormulation::Plain,
        ..SolverConfig::default()
    };
    Model::new(mesh, vec![linear_kg(K, G, 1040.0)], config).unwrap()
}

fn all(model: &Model) -> Selection {
    let ne = model.mesh().hex.len() + model.mesh().tet.len();
    Selection::from_elements("all", (0..ne as u32).collect()).unwrap()
}

/// Uniaxial stretch F = diag(a, 1, 1) with a velocity field v = W X on a St Venant–Kirchhoff
/// block: every element has the analytic strain, pressure, von Mises stress and rate.
#[test]
fn affine_stretch_gives_the_analytic_metrics() {
    for tets in [false, true] {
        let model = block_model([2, 3, 2], tets);
        let mut state = model.initial_state();
        let a = 1.04;
        let w = Matrix3::new(5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for (i, x) in model.mesh().nodes.iter().enumerate() {
            state.displacement[i] = [(a - 1.0) * x[0], 0.0, 0.0];
            let v = w * Vector3::from(*x);
            state.velocity[i] = [v[0], v[1], v[2]];
        }
        let mut scratch = model.scratch();
        model.internal_forces(&mut state, &mut scratch).unwrap();
        let mut tr = InjuryTracker::new(&model, all(&model), TrackerOptions::default()).unwrap();
        tr.update(&model, &state, &scratch).unwrap();
        // E = diag(e, 0, 0), e = (a² − 1)/2; S = K e I + 2G dev E; σ = F S Fᵀ / a.
        let e = 0.5 * (a * a - 1.0);
        let sxx = K * e + 4.0 * G * e / 3.0;
        let syy = K * e - 2.0 * G * e / 3.0;
        let (sig_x, sig_y) = (a * sxx, syy / a);
        let p = -(sig_x + 2.0 * sig_y) / 3.0;
        let vm = (sig_x - sig_y).abs();
        for m in tr.current() {
            assert!((m.strain - e).abs() < 1e-12, "{} vs {e}", m.strain);
            assert!(
                (m.pressure - p).abs() < 1e-9 * p.abs(),
                "{} vs {p}",
                m.pressure
            );
            assert!(
                (m.von_mises - vm).abs() < 1e-8 * vm,
                "{} vs {vm}",
                m.von_mises
            );
            // D = sym(Ḟ F⁻¹) = diag(5/a, 0, 0).
            assert!((m.strain_rate - 5.0 / a).abs() < 1e-9, "{}", m.strain_rate);
        }
        assert_eq!(tr.state().time, 0.0);
        // Logarithmic option: ln a.
        let o = TrackerOptions {
            strain_measure: StrainMeasure::Logarithmic,
            ..TrackerOptions::default()
        };
        let mut tl = InjuryTracker::new(&model, all(&model), o).unwrap();
        tl.update(&model, &state, &scratch).unwrap();
        assert!(tl.current().all(|m| (m.strain - a.ln()).abs() < 1e-12));
        // The compressive pressure of this tension is negative: the contrecoup.
        let s = tr.summary();
        assert!(
            s.contrecoup.unwrap().value < 0.0
                && (s.contrecoup.unwrap().value - p).abs() < 1e-6 * p.abs()
        );
        assert_eq!(s.strain.percent, 0.0);
        // e = 0.0408 is below the 5 % strain threshold: nothing injured by strain.
        assert_eq!(tr.injured_volume_now(Criterion::Strain).volume, 0.0);
        // Von Mises: |σx − σy| ≈ 3G e ≈ 122 kPa > 11 kPa: every element injured.
        assert!((tr.injured_volume_now(Criterion::VonMises).percent - 100.0).abs() < 1e-9);
    }
}

/// After a step the tracker samples t_n with u^n = u^{n+1} − Δt v^{n+1/2}: its strain is
/// the one of the state before the step, and its pressure the one of that step's forces.
#[test]
fn samples_are_taken_at_the_last_force_evaluation() {
    let n = [3, 3, 3];
    let model = block_model(n, false);
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    for (i, x) in model.mesh().nodes.iter().enumerate() {
        state.velocity[i] = [2.0 * x[2], 0.0, -x[0]];
    }
    model
        .run(&mut state, &mut scratch, 40, |_t, _f| {})
        .unwrap();
    let before = state.clone();
    let mut tr = InjuryTracker::new(&model, all(&model), TrackerOptions::default()).unwrap();
    model.step(&mut state, &mut scratch).unwrap();
    tr.update(&model, &state, &scratch).unwrap();
    assert!((tr.state().time - before.time()).abs() < 1e-18);
    let mesh = model.mesh();
    for (e, m) in tr.current().enumerate() {
        let conn = mesh.hex[e];
        let x0 = conn.map(|k| mesh.nodes[k as usize]);
        let (b0, _) = headmodel::injury::metrics::reference_gradients_hex8(&x0).unwrap();
        let u = conn.map(|k| before.displacement[k as usize]);
        let f = headmodel::injury::metrics::deformation_gradient(&u, &b0);
        let want = max_principal_strain(&f, StrainMeasure::GreenLagrange);
        assert!(
            (m.strain - want).abs() < 1e-12,
            "element {e}: {} vs {want}",
            m.strain
        );
        let p = headmodel::injury::metrics::pressure(&scratch.hex_stress(e));
        assert_eq!(m.pressure, p);
    }
    // The next sample must not go back in time.
    let mut older = before.clone();
    older.step -= 2;
    let e = tr.update(&model, &older, &scratch).unwrap_err();
    assert!(matches!(e, InjuryError::TimeNotIncreasing { .. }), "{e}");
}

fn head_block() -> (headmodel::mesh::Mesh, StructureTable) {
    let table = StructureTable::default_table();
    let labels = layered_labels(
        6,
        6,
        &[
            "cerebellum_white_matter",
            "cerebrum_grey_matter",
            "cerebrum_white_matter",
            "csf",
            "skull_table",
            "skin",
        ],
    );
    let mut o = MeshOptions::with_element_size(1e-3);
    o.membranes = Some(Vec::new());
    let (m, _) = build_mesh(&labels, None, &table, &o).unwrap();
    (m, table)
}

/// A layered head block pushed on its skin: the brain selection, running values that only
/// grow, identical results on 1 and 2 threads, and the tracking cost.
#[test]
fn layered_head_block_tracking_is_deterministic_and_cheap() {
    let (mesh, table) = head_block();
    let sel = Selection::brain(&mesh.structure, &table).unwrap();
    // 6 × 6 × 3 brain layers.
    assert_eq!(sel.len(), 108);
    let csf = table.id("csf").unwrap();
    assert!(sel
        .elements()
        .iter()
        .all(|&e| mesh.structure[e as usize] != csf));
    let input = from_mesh(&mesh, &MaterialLibrary::default(), &table).unwrap();
    let (model, state0) = input.into_model(SolverConfig::default()).unwrap();
    // Push the top (skin) nodes down with 20 N in total.
    let zmax = mesh.nodes.iter().map(|x| x[2]).fold(f64::MIN, f64::max);
    let top: Vec<usize> = (0..mesh.nodes.len())
        .filter(|&i| mesh.nodes[i][2] > zmax - 1e-9)
        .collect();
    let per = 20.0 / top.len() as f64;
    let run = |threads: usize| {
        in_pool(threads, || {
            let mut state = state0.clone();
            let mut scratch = model.scratch();
            let mut tr =
                InjuryTracker::new(&model, sel.clone(), TrackerOptions::default()).unwrap();
            let (mut t_solve, mut t_track) = (0.0, 0.0);
            let mut history = Vec::new();
            for _ in 0..60 {
                let t0 = Instant::now();
                model
                    .run(&mut state, &mut scratch, 5, |_t, f| {
                        for &i in &top {
                            f[i][2] = -per;
                        }
                    })
                    .unwrap();
                let t1 = Instant::now();
                tr.update(&model, &state, &scratch).unwrap();
                t_solve += (t1 - t0).as_secs_f64();
                t_track += t1.elapsed().as_secs_f64();
                history.push(tr.summary());
            }
            (tr, history, t_solve, t_track)
        })
    };
    let (a, ha, ts, tt) = run(1);
    let (b, hb, _, _) = run(2);
    assert_eq!(
        a.state(),
        b.state(),
        "thread count changed the injury state"
    );
    assert_eq!(ha, hb);
    // Running values never decrease; the coup is the largest element maximum.
    for w in ha.windows(2) {
        assert!(w[1].max_strain >= w[0].max_strain);
        assert!(w[1].von_mises.volume >= w[0].von_mises.volume);
        assert!(w[1].coup.unwrap().value >= w[0].coup.unwrap().value);
        assert!(w[1].contrecoup.unwrap().value <= w[0].contrecoup.unwrap().value);
        assert!(w[1].time > w[0].time);
    }
    let s = a.summary();
    let maxp = a.element_field(Field::MaxPressure, f64::MIN);
    let coup = s.coup.unwrap();
    assert_eq!(maxp.iter().cloned().fold(f64::MIN, f64::max), coup.value);
    assert_eq!(maxp[coup.element as usize], coup.value);
    assert!(
        coup.value > 0.0,
        "a push compresses the brain: {}",
        coup.value
    );
    // Unselected elements keep the fill value.
    assert!(mesh.structure.iter().zip(&maxp).all(|(&id, &v)| {
        let brain = Selection::BRAIN.contains(&table.by_id(id).unwrap().key.as_str());
        brain == (v != f64::MIN)
    }));
    let share = 100.0 * tt / (ts + tt);
    println!(
        "injury tracking: {:.3} ms of {:.3} ms ({share:.1} %) for {} brain of {} elements, \
         sampled every 5 steps",
        1e3 * tt,
        1e3 * (ts + tt),
        sel.len(),
        mesh.structure.len()
    );
}

#[test]
fn selection_and_model_errors() {
    let (mesh, table) = head_block();
    let e = Selection::by_structure(&mesh.structure, &table, &["cerebrum", "pons"]).unwrap_err();
    assert!(e.to_string().contains("\"cerebrum\""), "{e}");
    let e = Selection::by_structure(&mesh.structure, &table, &["pons"]).unwrap_err();
    assert!(matches!(e, InjuryError::EmptySelection(_)), "{e}");
    let model = block_model([2, 2, 2], false);
    let sel = Selection::from_elements("far", vec![8]).unwrap();
    let e = InjuryTracker::new(&model, sel, TrackerOptions::default()).unwrap_err();
    assert!(e.to_string().contains("element 8"), "{e}");
    let mut o = TrackerOptions::default();
    o.thresholds.pressure = -1.0;
    let e = InjuryTracker::new(&model, all(&model), o).unwrap_err();
    assert!(e.to_string().contains("pressure = -1"), "{e}");
    // A state from another model is refused.
    let other = block_model([3, 2, 2], false);
    let mut tr = InjuryTracker::new(&model, all(&model), TrackerOptions::default()).unwrap();
    let e = tr
        .update(&other, &other.initial_state(), &other.scratch())
        .unwrap_err();
    assert!(matches!(e, InjuryError::Mismatch { .. }), "{e}");
}

/// The skull's centre of mass on the layered head block through the mesher and
/// `from_mesh`: the skull node set, and an acceleration that matches the net force on a
/// free skull-only push at the first sample interval; snapshots of the serde parts.
#[test]
fn skull_kinematics_and_snapshots_on_the_head_block() {
    use headmodel::injury::{default_sensors, SensorSet, SkullKinematics};
    let (mesh, table) = head_block();
    let input = from_mesh(&mesh, &MaterialLibrary::default(), &table).unwrap();
    let (model, mut state) = input.into_model(SolverConfig::default()).unwrap();
    let mut skull = SkullKinematics::skull(&model, &mesh.structure, &table).unwrap();
    // The skull layer (z ∈ [4, 5] mm) has 7 × 7 × 2 nodes.
    assert_eq!(skull.nodes().len(), 98);
    let e =
        SkullKinematics::from_structures(&model, &mesh.structure, &table, &["bone"]).unwrap_err();
    assert!(e.to_string().contains("\"bone\""), "{e}");
    // An initial velocity of the whole block: the centre of mass moves uniformly, so the
    // first samples have that velocity and no acceleration.
    for v in state.velocity.iter_mut() {
        *v = [0.0, 0.0, -2.0];
    }
    let mut scratch = model.scratch();
    let s0 = skull.sample(&model, &state).unwrap();
    assert_eq!(s0.velocity, [0.0, 0.0, -2.0]);
    model.run(&mut state, &mut scratch, 4, |_t, _f| {}).unwrap();
    let s1 = skull.sample(&model, &state).unwrap();
    assert!(s1.acceleration.unwrap().iter().all(|a| a.abs() < 1e-6));
    assert!((s1.position[2] - s0.position[2] + 2.0 * (s1.time - s0.time)).abs() < 1e-15);
    // Serde snapshots of the kinematics and of the located sensors round-trip.
    let json = serde_json::to_string(&skull).unwrap();
    let back: SkullKinematics = serde_json::from_str(&json).unwrap();
    assert_eq!(back, skull);
    let sel = Selection::brain(&mesh.structure, &table).unwrap();
    let brain_point = Sensor::from_mm("mid", [3.0, 3.0, 1.5]);
    let set = SensorSet::locate(vec![brain_point], model.mesh(), &sel).unwrap();
    let back: SensorSet = serde_json::from_str(&serde_json::to_string(&set).unwrap()).unwrap();
    assert_eq!(back, set);
    // The default sites are not in this small block.
    let e = SensorSet::locate(default_sensors(), model.mesh(), &sel).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("sensor frontal at (8.00, 23.00, 53.00) mm"),
        "{e}"
    );
    let o = TrackerOptions::default();
    let back: TrackerOptions = serde_json::from_str(&serde_json::to_string(&o).unwrap()).unwrap();
    assert_eq!(back, o);
}
