//! The co-simulation facade against the library run directly: the same solver steps,
//! bit for bit; snapshots; the state machine; errors.

use headmodel::anatomy::StructureTable;
use headmodel::cosim::{vr, CosimError, FmiState, HeadSimulation, Snapshot, Status};
use headmodel::injury::sensors::{Sensor, SensorSet};
use headmodel::injury::{InjuryTracker, Selection, TrackerOptions};
use headmodel::mesh::{build_mesh, MeshMethod, MeshOptions};
use headmodel::solver::PressureHistory;

const H: f64 = 0.012;
const COMM: f64 = 5e-5;

fn initialised(threads: i32) -> HeadSimulation {
    let mut sim = HeadSimulation::new("t", None);
    sim.set_reals(&[(vr::ELEMENT_SIZE, H)]).unwrap();
    sim.set_integers(&[(vr::THREADS, threads)]).unwrap();
    sim.setup_experiment(0.0, Some(0.01)).unwrap();
    sim.enter_initialization_mode().unwrap();
    sim.exit_initialization_mode().unwrap();
    assert_eq!(sim.state(), FmiState::StepComplete);
    sim
}

fn run(sim: &mut HeadSimulation, from: usize, n: usize, input: impl Fn(usize) -> (f64, f64)) {
    for k in from..from + n {
        let (fy, p) = input(k);
        sim.set_reals(&[(vr::FORCE[1], fy), (vr::BLAST_PRESSURE, p)])
            .unwrap();
        sim.do_step(k as f64 * COMM, COMM).unwrap();
    }
}

/// Sensors at their default (Nahum) positions that lie in a brain element of the 12 mm
/// mesh read what the library's sensor set reads from `tracker`; the others were moved (and
/// logged). Every sensor reads a finite non-zero pressure. Returns the containing elements
/// of the sensors located at their positions.
fn library_sensors(
    sim: &mut HeadSimulation,
    model: &headmodel::solver::Model,
    tracker: &InjuryTracker,
) -> Vec<u32> {
    let mut located = Vec::new();
    for (k, name) in headmodel::cosim::variables::SENSOR_NAMES.iter().enumerate() {
        let pos = vr::SENSOR_POSITION[k].map(|r| sim.get_real(r).unwrap());
        let p = sim.get_real(vr::SENSOR_PRESSURE[k]).unwrap();
        assert!(p.is_finite() && p != 0.0, "{name}: {p}");
        if let Ok(set) = SensorSet::locate(
            vec![Sensor::new(*name, pos)],
            model.mesh(),
            tracker.selection(),
        ) {
            assert_eq!(set.pressures(tracker).unwrap()[0], p, "{name}");
            located.push(set.sensors()[0].element);
        }
    }
    located
}

fn pulse(k: usize) -> (f64, f64) {
    (-2000.0 * (k as f64 * 0.3).sin().abs(), 0.0)
}

#[test]
fn force_steps_equal_the_library_loop_bit_for_bit() {
    let mut sim = initialised(2);
    let model = sim.model().unwrap().clone();
    let mut state = sim.solver_state().unwrap().clone();
    let (nodes, weights) = sim
        .patch()
        .map(|(n, w, _)| (n.to_vec(), w.to_vec()))
        .unwrap();
    assert!((weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let dt = model.dt();
    assert_eq!(dt, 1e-6, "mass scaling makes the step exactly the target");
    let per = (COMM / dt).round() as usize;
    run(&mut sim, 0, 6, pulse);
    // The library by hand: the same model, the same held force on the patch.
    let mut scratch = model.scratch();
    // The injury tracker of the library over the brain of the same mesh, every 10 steps.
    let table = StructureTable::default_table();
    let (labels, compartments) = headmodel::anatomy::default_head().unwrap();
    let (mesh, _) = build_mesh(
        &labels,
        Some(&compartments),
        &table,
        &MeshOptions::with_element_size(H),
    )
    .unwrap();
    let selection = Selection::brain(&mesh.structure, &table).unwrap();
    let mut tracker = InjuryTracker::new(&model, selection, TrackerOptions::default()).unwrap();
    for k in 0..6 {
        let fy = pulse(k).0;
        for _ in 0..per {
            let fe = scratch.external_mut();
            fe.fill([0.0; 3]);
            for (&n, &w) in nodes.iter().zip(&weights) {
                fe[n as usize][1] += w * fy;
            }
            model.step(&mut state, &mut scratch).unwrap();
            if state.step % 10 == 0 {
                tracker.update(&model, &state, &scratch).unwrap();
            }
        }
    }
    let sum = tracker.summary();
    assert_eq!(
        sim.get_real(vr::INJURED_PRESSURE).unwrap(),
        sum.pressure.percent
    );
    assert_eq!(
        sim.get_real(vr::INJURED_STRAIN).unwrap(),
        sum.strain.percent
    );
    assert_eq!(
        sim.get_real(vr::INJURED_VON_MISES).unwrap(),
        sum.von_mises.percent
    );
    assert_eq!(sim.get_real(vr::PEAK_MPS).unwrap(), sum.max_strain);
    assert_eq!(sim.get_real(vr::CSDM15).unwrap(), sum.csdm[0]);
    assert!(sum.max_strain > 0.0 && sum.samples == 6 * per as u64 / 10);
    assert!(!library_sensors(&mut sim, &model, &tracker).is_empty());
    let s = sim.solver_state().unwrap();
    assert_eq!(s.step, 6 * per as u64);
    assert_eq!(s, &state, "facade and library differ");
    // Outputs: patch velocity is the weighted mean of the library's velocities.
    let mut v = 0.0;
    for (&n, &w) in nodes.iter().zip(&weights) {
        v += w * state.velocity[n as usize][1];
    }
    assert_eq!(sim.get_real(vr::IMPACT_VELOCITY[1]).unwrap(), v);
    assert!(v < 0.0, "pushed towards −y: {v}");
    // Momentum: Σ m v_y equals the leapfrog impulse Σ Δt_v F (first step half).
    let p: f64 = model
        .mass()
        .iter()
        .zip(&state.velocity)
        .map(|(m, v)| m * v[1])
        .sum();
    let mut imp = 0.0;
    for k in 0..6 {
        imp += pulse(k).0 * dt * per as f64;
    }
    imp -= 0.5 * dt * pulse(0).0;
    assert!((p - imp).abs() < 1e-9 * imp.abs(), "{p} vs {imp}");
    assert_eq!(sim.get_real(vr::TIME_STEP).unwrap(), 1e-6);
    assert!(sim.get_real(vr::ENERGY_ERROR).unwrap() < 1e-6);
    assert!((sim.get_real(vr::SOLVER_TIME).unwrap() - 6.0 * COMM).abs() < 1e-15);
}

#[test]
fn blast_steps_equal_the_library_wave_and_restores_are_bit_identical() {
    let mut sim = initialised(1);
    let model = sim.model().unwrap().clone();
    let wave = sim.wave().unwrap().clone();
    let mut state = sim.solver_state().unwrap().clone();
    let p0 = 2.0e4;
    let blast = |_k: usize| (0.0, p0);
    run(&mut sim, 0, 3, blast);
    let snap = sim.get_fmu_state().unwrap();
    let bytes = snap.to_bytes().unwrap();
    run(&mut sim, 3, 3, blast);
    // Library: the same wave with a constant table history from τ = 0.
    let table = PressureHistory::table(vec![(0.0, p0), (1.0, p0)]).unwrap();
    let mut scratch = model.scratch();
    let steps = (6.0 * COMM / model.dt()).round() as u64;
    model
        .run(&mut state, &mut scratch, steps, |t, f| {
            wave.apply_with(t, |tau| table.value(tau), f)
        })
        .unwrap();
    assert_eq!(
        sim.solver_state().unwrap(),
        &state,
        "facade and library differ"
    );
    let pmax = sim.get_real(vr::MAX_BRAIN_PRESSURE).unwrap();
    assert!(pmax > 0.0, "blast compresses the brain: {pmax}");
    let after = sim.get_fmu_state().unwrap();
    // Restore in place, rerun: identical.
    sim.set_fmu_state(&snap).unwrap();
    assert_eq!(sim.time(), 3.0 * COMM);
    run(&mut sim, 3, 3, blast);
    assert_eq!(sim.get_fmu_state().unwrap(), after);
    // Deserialise in a fresh instance that was never initialised: it rebuilds the model.
    let mut other = HeadSimulation::new("other", None);
    let s = other.deserialize_fmu_state(&bytes).unwrap();
    other.set_fmu_state(&s).unwrap();
    assert_eq!(other.state(), FmiState::StepComplete);
    run(&mut other, 3, 3, blast);
    assert_eq!(other.get_fmu_state().unwrap(), after);
    // Truncated and corrupted blobs.
    for cut in [0, 10, bytes.len() / 2, bytes.len() - 1] {
        let e = Snapshot::from_bytes(&bytes[..cut]).unwrap_err();
        assert!(matches!(e, CosimError::Snapshot(_)), "{e}");
    }
    let mut bad = bytes.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 1;
    assert!(Snapshot::from_bytes(&bad)
        .unwrap_err()
        .to_string()
        .contains("checksum"));
    let e = other.deserialize_fmu_state(&bytes[..100]).unwrap_err();
    assert!(e.to_string().contains("truncated"), "{e}");
    assert_eq!(other.state(), FmiState::Error);
}

#[test]
fn state_machine_and_setter_errors() {
    let mut sim = HeadSimulation::new("t", None);
    // Getters are not allowed before initialisation mode.
    let e = sim.get_real(vr::ELEMENT_SIZE).unwrap_err();
    assert!(e.to_string().contains("illegal call sequence"), "{e}");
    assert_eq!(sim.state(), FmiState::Error);
    // After Error: setters and DoStep refused, Reset works.
    assert!(sim.set_reals(&[(vr::ELEMENT_SIZE, H)]).is_err());
    assert!(sim.do_step(0.0, 1e-4).is_err());
    sim.reset().unwrap();
    assert_eq!(sim.state(), FmiState::Instantiated);
    // Setter errors: nothing applied, Error state.
    for (vals, what) in [
        (vec![(vr::ELEMENT_SIZE, 0.01), (999, 1.0)], "unknown"),
        (
            vec![(vr::ELEMENT_SIZE, 0.01), (vr::FORCE[0], f64::NAN)],
            "finite",
        ),
        (
            vec![(vr::ELEMENT_SIZE, 0.01), (vr::FORCE[0], f64::INFINITY)],
            "finite",
        ),
        (
            vec![(vr::ELEMENT_SIZE, 0.01), (vr::HEAD_POSITION[0], 1.0)],
            "output",
        ),
        (vec![(vr::ELEMENT_SIZE, 1.0)], "outside"),
    ] {
        sim.reset().unwrap();
        let e = sim.set_reals(&vals).unwrap_err();
        assert!(e.to_string().contains(what), "{what}: {e}");
        assert_eq!(e.status(), Status::Error);
        assert_eq!(sim.state(), FmiState::Error);
        sim.reset().unwrap();
        sim.enter_initialization_mode().unwrap();
        assert_eq!(
            sim.get_real(vr::ELEMENT_SIZE).unwrap(),
            0.006,
            "{what}: not applied"
        );
    }
    for bad in [0, 3] {
        sim.reset().unwrap();
        let e = sim.set_integers(&[(vr::MESH_METHOD, bad)]).unwrap_err();
        assert!(e.to_string().contains("mesh.method"), "{e}");
    }
    assert!(headmodel::cosim::mesh_method(3)
        .unwrap_err()
        .to_string()
        .contains("1 (voxel hexahedra) or 2 (conforming tetrahedra)"));
    sim.reset().unwrap();
    assert!(sim.set_strings(&[(vr::LABEL_VOLUME + 1, "x")]).is_err());
    // A missing user label volume: Error naming the path at exit of initialisation.
    sim.reset().unwrap();
    sim.set_strings(&[(vr::LABEL_VOLUME, "/nonexistent/labels.nii.gz")])
        .unwrap();
    sim.enter_initialization_mode().unwrap();
    let e = sim.exit_initialization_mode().unwrap_err();
    assert!(e.to_string().contains("/nonexistent/labels.nii.gz"), "{e}");
    assert_eq!(sim.state(), FmiState::Error);
    // A missing resources folder.
    let mut r = HeadSimulation::new("r", Some("/nonexistent/resources".into()));
    r.enter_initialization_mode().unwrap();
    let e = r.exit_initialization_mode().unwrap_err();
    assert!(
        e.to_string()
            .contains("/nonexistent/resources/structures.json"),
        "{e}"
    );
}

#[test]
fn do_step_checks_and_solver_failure_is_a_discard() {
    let mut sim = initialised(2);
    let good = sim.get_fmu_state().unwrap();
    // A fixed parameter after initialisation: error; a restore recovers.
    let e = sim.set_reals(&[(vr::ELEMENT_SIZE, 0.01)]).unwrap_err();
    assert!(e.to_string().contains("fixed parameter"), "{e}");
    assert_eq!(sim.state(), FmiState::Error);
    sim.set_fmu_state(&good).unwrap();
    assert_eq!(sim.get_real(vr::ELEMENT_SIZE).unwrap(), H);
    for (t, h, what) in [
        (1e-3, 1e-4, "not the instance's time"),
        (0.0, 0.0, "> 0"),
        (0.0, -1e-4, "> 0"),
        (0.0, f64::NAN, "> 0"),
        (0.0, 0.02, "stop time"),
    ] {
        let e = sim.do_step(t, h).unwrap_err();
        assert!(e.to_string().contains(what), "{what}: {e}");
        assert_eq!(sim.state(), FmiState::Error);
        sim.set_fmu_state(&good).unwrap();
        assert_eq!(sim.state(), FmiState::StepComplete);
    }
    // Jitter of 1e-12 s in the communication point and the step size is accepted.
    let mut t = 0.0;
    for k in 0..4 {
        let jitter = if k % 2 == 0 { 1e-12 } else { -1e-12 };
        sim.do_step(t + jitter, COMM - jitter).unwrap();
        t += COMM;
    }
    assert_eq!(sim.solver_state().unwrap().step, 200);
    // Variable step sizes, also below one solver step: the solver time rounds down.
    sim.do_step(t, 0.4e-6).unwrap();
    assert_eq!(sim.solver_state().unwrap().step, 200);
    t += 0.4e-6;
    sim.do_step(t, 0.7e-6).unwrap();
    t += 0.7e-6;
    assert_eq!(sim.solver_state().unwrap().step, 201);
    let before = sim.outputs().head_velocity;
    // A crushing force inverts elements: Discard, terminate requested, outputs kept.
    sim.set_reals(&[(vr::FORCE[1], -1e10)]).unwrap();
    let e = sim.do_step(t, 1e-4).unwrap_err();
    assert_eq!(e.status(), Status::Discard, "{e}");
    assert_eq!(sim.state(), FmiState::StepFailed);
    assert!(sim.terminate_requested());
    assert_eq!(sim.last_successful_time(), t);
    assert_eq!(sim.outputs().head_velocity, before);
    assert_eq!(sim.get_real(vr::HEAD_VELOCITY[0]).unwrap(), before[0]);
    // Roll back: continues.
    sim.set_fmu_state(&good).unwrap();
    sim.do_step(0.0, COMM).unwrap();
    sim.terminate().unwrap();
    assert_eq!(sim.state(), FmiState::Terminated);
}

#[test]
fn instances_in_threads_agree_for_any_thread_count() {
    let outs: Vec<_> = [1, 3]
        .into_iter()
        .map(|threads| {
            std::thread::spawn(move || {
                let mut sim = initialised(threads);
                run(&mut sim, 0, 4, pulse);
                (sim.solver_state().unwrap().clone(), *sim.outputs())
            })
        })
        .collect::<Vec<_>>()
        .into_iter()
        .map(|h| h.join().unwrap())
        .collect();
    assert!(outs[0] == outs[1], "1 and 3 threads differ");
}

/// `mesh.method` = 2: the head meshed with conforming BCC tetrahedra (tet4, average nodal
/// pressure) at 12 mm; force steps equal the library's loop on the same model bit for bit,
/// the brain pressure extremes are those of the brain tetrahedra, and a restore reruns
/// identically.
#[test]
fn tet_mesh_steps_equal_the_library_loop() {
    let mut sim = HeadSimulation::new("tet", None);
    sim.set_reals(&[(vr::ELEMENT_SIZE, H)]).unwrap();
    sim.set_integers(&[(vr::MESH_METHOD, 2), (vr::THREADS, 2)])
        .unwrap();
    sim.setup_experiment(0.0, Some(0.01)).unwrap();
    sim.enter_initialization_mode().unwrap();
    sim.exit_initialization_mode().unwrap();
    assert_eq!(sim.get_integer(vr::MESH_METHOD).unwrap(), 2);
    let model = sim.model().unwrap().clone();
    assert!(model.mesh().hex.is_empty());
    // The library's tet mesh of the same head and size: the model is built from it.
    let table = StructureTable::default_table();
    let (labels, compartments) = headmodel::anatomy::default_head().unwrap();
    let mut options = MeshOptions::with_element_size(H);
    options.method = MeshMethod::Tet;
    let (mesh, _) = build_mesh(&labels, Some(&compartments), &table, &options).unwrap();
    assert_eq!(model.mesh().tet.len(), mesh.solids.len());
    assert_eq!(model.mesh().nodes, mesh.nodes);
    assert!(mesh.solids.len() > 1000, "{} tets", mesh.solids.len());
    let mut state = sim.solver_state().unwrap().clone();
    let (nodes, weights) = sim
        .patch()
        .map(|(n, w, _)| (n.to_vec(), w.to_vec()))
        .unwrap();
    let per = (COMM / model.dt()).round() as usize;
    assert_eq!(model.dt(), 1e-6);
    run(&mut sim, 0, 4, pulse);
    let after = sim.get_fmu_state().unwrap();
    run(&mut sim, 4, 2, pulse);
    let mut scratch = model.scratch();
    for k in 0..6 {
        let fy = pulse(k).0;
        for _ in 0..per {
            let fe = scratch.external_mut();
            fe.fill([0.0; 3]);
            for (&n, &w) in nodes.iter().zip(&weights) {
                fe[n as usize][1] += w * fy;
            }
            model.step(&mut state, &mut scratch).unwrap();
        }
    }
    assert_eq!(
        sim.solver_state().unwrap(),
        &state,
        "facade and library differ"
    );
    // Brain pressure extremes over the brain tetrahedra of the library's scratch.
    let brain = mesh
        .element_sets
        .iter()
        .filter(|s| headmodel::anatomy::inspect::BRAIN_KEYS.contains(&s.name.as_str()))
        .flat_map(|s| s.ids.iter().copied());
    let (mut pmax, mut pmin) = (f64::NEG_INFINITY, f64::INFINITY);
    for e in brain {
        let p = headmodel::injury::metrics::pressure(&scratch.tet_stress(e as usize));
        pmax = pmax.max(p);
        pmin = pmin.min(p);
    }
    assert_eq!(sim.get_real(vr::MAX_BRAIN_PRESSURE).unwrap(), pmax);
    assert_eq!(sim.get_real(vr::MIN_BRAIN_PRESSURE).unwrap(), pmin);
    assert!(pmax > 0.0 && pmin < 0.0, "{pmin} .. {pmax}");
    for k in 0..4 {
        let p = sim.get_real(vr::SENSOR_PRESSURE[k]).unwrap();
        assert!(p.is_finite() && p != 0.0, "sensor {k}: {p}");
    }
    assert!(sim.get_real(vr::ENERGY_ERROR).unwrap() < 1e-6);
    assert!(sim.get_real(vr::PEAK_MPS).unwrap() > 0.0);
    // Roll back to 4 steps and rerun the last two: the same state.
    let end = sim.get_fmu_state().unwrap();
    sim.set_fmu_state(&after).unwrap();
    run(&mut sim, 4, 2, pulse);
    assert_eq!(sim.get_fmu_state().unwrap(), end);
}

/// `mesh.order` = 2 (with `mesh.method` = 2): the paper's hybrid mesh, quadratic tetrahedra
/// in the brain, CSF, sinuses and eyes tied to linear ones elsewhere, at 12 mm. The facade's
/// patch and wave are the library's quadratic ones, a force pulse with a blast pressure
/// steps equal the library's loop bit for bit, the brain pressure extremes are those of the
/// brain's linear and quadratic elements, the injury outputs and the sensors read what the
/// library's tracker and sensor set read, and a restore reruns identically.
#[test]
fn quadratic_mesh_steps_equal_the_library_loop() {
    use headmodel::solver::{
        facet_midsides, from_mesh, solver_element_index, solver_structure, ElementKind,
        ForceHistory, ForcePatch, IncidentWave,
    };
    let mut sim = HeadSimulation::new("tet10", None);
    sim.set_reals(&[(vr::ELEMENT_SIZE, H)]).unwrap();
    sim.set_integers(&[(vr::MESH_METHOD, 2), (vr::MESH_ORDER, 2), (vr::THREADS, 2)])
        .unwrap();
    sim.setup_experiment(0.0, Some(0.01)).unwrap();
    sim.enter_initialization_mode().unwrap();
    sim.exit_initialization_mode().unwrap();
    assert_eq!(sim.get_integer(vr::MESH_ORDER).unwrap(), 2);
    let mut model = sim.model().unwrap().clone();
    // The library's mixed mesh of the same head: the model is built from it.
    let table = StructureTable::default_table();
    let (labels, compartments) = headmodel::anatomy::default_head().unwrap();
    let mut options = MeshOptions::with_element_size(H);
    options.method = MeshMethod::Tet;
    let library = headmodel::material::MaterialLibrary::default();
    options.quadratic =
        headmodel::solver::gas_free_quadratic(&["paper".into()], &table, &library).0;
    // The paper's set less the air sinuses (a gas).
    assert_eq!(
        options.quadratic.len(),
        headmodel::mesh::PAPER_QUADRATIC_STRUCTURES.len() - 2
    );
    assert!(!options.quadratic.iter().any(|k| k.ends_with("_sinus")));
    let (mesh, _) = build_mesh(&labels, Some(&compartments), &table, &options).unwrap();
    let headmodel::mesh::Solids::Tet10(mixed) = &mesh.solids else {
        panic!("not a mixed mesh")
    };
    let input = from_mesh(
        &mesh,
        &headmodel::material::MaterialLibrary::default(),
        &table,
    )
    .unwrap();
    assert_eq!(model.mesh(), &input.mesh);
    let (nl, nq) = (model.mesh().tet.len(), model.mesh().tet10.len());
    assert!(nl > 1000 && nq > 1000, "{nl} linear, {nq} quadratic");
    assert!(model.mesh().hex.is_empty() && !model.mesh().ties.is_empty());
    // Loads: the quadratic patch and wave of the library on the same exterior.
    let midsides = facet_midsides(&mesh.exterior, mixed).unwrap();
    let (nodes, weights, site) = sim
        .patch()
        .map(|(n, w, s)| (n.to_vec(), w.to_vec(), s))
        .unwrap();
    let patch = ForcePatch::new_quadratic(
        &mesh.nodes,
        &mesh.exterior,
        &midsides,
        site,
        0.015,
        ForceHistory::table(vec![(0.0, [0.0; 3])]).unwrap(),
    )
    .unwrap();
    assert_eq!(
        (patch.nodes, patch.weights),
        (nodes.clone(), weights.clone())
    );
    let upstream = mesh
        .nodes
        .iter()
        .copied()
        .min_by(|a, b| (-a[1]).total_cmp(&-b[1]))
        .unwrap();
    let lib_wave = IncidentWave::new_quadratic(
        &mesh.exterior,
        &midsides,
        &mesh.nodes,
        PressureHistory::default(),
        upstream,
        [0.0, -1.0, 0.0],
        727.0,
        1.0,
    )
    .unwrap();
    let wave = sim.wave().unwrap().clone();
    assert_eq!(wave, lib_wave);
    // Force pulse and a constant blast pressure from the first step.
    let p0 = 1.5e4;
    let input_at = |k: usize| (pulse(k).0, p0);
    let mut state = sim.solver_state().unwrap().clone();
    let per = (COMM / model.dt()).round() as usize;
    assert_eq!(model.dt(), 1e-6);
    run(&mut sim, 0, 4, input_at);
    let after = sim.get_fmu_state().unwrap();
    run(&mut sim, 4, 2, input_at);
    let blast = PressureHistory::table(vec![(0.0, p0), (1.0, p0)]).unwrap();
    let selection = Selection::brain(&solver_structure(&mesh), &table).unwrap();
    let mut tracker = InjuryTracker::new(&model, selection, TrackerOptions::default()).unwrap();
    let mut scratch = model.scratch();
    // The leapfrog impulse Σ Δt_v F_y of the applied loads (the first step a half step).
    let mut impulse = 0.0;
    for k in 0..6 {
        let fy = pulse(k).0;
        for _ in 0..per {
            let first = state.step == 0;
            model
                .run(&mut state, &mut scratch, 1, |t, fe| {
                    for (&n, &w) in nodes.iter().zip(&weights) {
                        fe[n as usize][1] += w * fy;
                    }
                    wave.apply_with(t, |tau| blast.value(tau), fe);
                    let total: f64 = fe.iter().map(|f| f[1]).sum();
                    impulse += if first { 0.5 } else { 1.0 } * model.dt() * total;
                })
                .unwrap();
            if state.step % 10 == 0 {
                tracker.update(&model, &state, &scratch).unwrap();
            }
        }
        // As the FMU after every DoStep: the step (and variable mass scaling) of the
        // deformed mesh.
        model.update_time_step(&mut state).unwrap();
    }
    assert_eq!(
        sim.solver_state().unwrap(),
        &state,
        "facade and library differ"
    );
    // Momentum Σ m v_y (tied mid-edge nodes carry no mass of their own) equals the impulse.
    let momentum: f64 = model
        .mass()
        .iter()
        .zip(&state.velocity)
        .map(|(m, v)| m * v[1])
        .sum();
    assert!(impulse < 0.0);
    assert!(
        (momentum - impulse).abs() < 1e-9 * impulse.abs(),
        "{momentum} vs {impulse}"
    );
    // Brain pressure extremes over the brain's elements, each read by its own kind.
    let to_solver = solver_element_index(&mesh);
    let kinds = headmodel::solver::from_mesh::mixed_element_index(&mesh);
    let (mut pmax, mut pmin) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut quadratic_brain = 0;
    for e in mesh
        .element_sets
        .iter()
        .filter(|s| headmodel::anatomy::inspect::BRAIN_KEYS.contains(&s.name.as_str()))
        .flat_map(|s| s.ids.iter().copied())
    {
        let (kind, i) = kinds[e as usize];
        let sigma = match kind {
            ElementKind::Tet10 => {
                quadratic_brain += 1;
                assert_eq!(to_solver[e as usize] as usize, nl + i as usize);
                scratch.tet10_stress(i as usize)
            }
            _ => scratch.tet_stress(i as usize),
        };
        let p = headmodel::injury::metrics::pressure(&sigma);
        pmax = pmax.max(p);
        pmin = pmin.min(p);
    }
    assert!(
        quadratic_brain > 1000,
        "{quadratic_brain} quadratic brain elements"
    );
    assert_eq!(sim.get_real(vr::MAX_BRAIN_PRESSURE).unwrap(), pmax);
    assert_eq!(sim.get_real(vr::MIN_BRAIN_PRESSURE).unwrap(), pmin);
    assert!(pmax > 0.0 && pmin < 0.0, "{pmin} .. {pmax}");
    // Injury outputs and sensors as the library's tracker reads them.
    let sum = tracker.summary();
    assert!(sum.samples == 6 * per as u64 / 10 && sum.max_strain > 0.0);
    assert_eq!(sim.get_real(vr::PEAK_MPS).unwrap(), sum.max_strain);
    assert_eq!(sim.get_real(vr::CSDM15).unwrap(), sum.csdm[0]);
    assert_eq!(
        sim.get_real(vr::INJURED_PRESSURE).unwrap(),
        sum.pressure.percent
    );
    let located = library_sensors(&mut sim, &model, &tracker);
    assert!(
        located.iter().any(|&e| e as usize >= nl),
        "no sensor read a quadratic element: {located:?}"
    );
    assert!(sim.get_real(vr::ENERGY_ERROR).unwrap().abs() < 1e-3);
    // Roll back to 4 steps and rerun the last two: the same state.
    let end = sim.get_fmu_state().unwrap();
    sim.set_fmu_state(&after).unwrap();
    run(&mut sim, 4, 2, input_at);
    assert_eq!(sim.get_fmu_state().unwrap(), end);
}

/// `mesh.order` = 2 needs the tetrahedral route; other orders are out of bounds.
#[test]
fn quadratic_order_needs_tetrahedra() {
    let mut sim = HeadSimulation::new("order", None);
    sim.set_reals(&[(vr::ELEMENT_SIZE, H)]).unwrap();
    sim.set_integers(&[(vr::MESH_ORDER, 2)]).unwrap();
    sim.enter_initialization_mode().unwrap();
    let e = sim.exit_initialization_mode().unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("mesh.order") && msg.contains("mesh.method = 2"),
        "{msg}"
    );
    assert_eq!(sim.state(), FmiState::Error);
    for bad in [0, 3] {
        sim.reset().unwrap();
        let e = sim.set_integers(&[(vr::MESH_ORDER, bad)]).unwrap_err();
        assert!(e.to_string().contains("mesh.order"), "{e}");
    }
    assert!(!headmodel::cosim::mesh_order(1, 1).unwrap());
    assert!(headmodel::cosim::mesh_order(2, 2).unwrap());
}

/// With every element mass-scaled to one step (a 40 µs target on the 12 mm mesh), a hard
/// push compresses the scalp under the patch and the elements' stable steps fall: variable
/// mass scaling re-scales them after each DoStep, so Δt stays at the target (output
/// `solver.dt`) while the added mass (output `solver.addedMass`) rises; the solver time
/// stays within one step of the communication time, and a restored FMU state brings its
/// own masses back, so the steps after it repeat bit for bit.
#[test]
fn variable_mass_scaling_keeps_the_step_and_restores_with_the_state() {
    let mut sim = HeadSimulation::new("t", None);
    sim.set_reals(&[(vr::ELEMENT_SIZE, H), (vr::MASS_SCALING_TARGET, 4e-5)])
        .unwrap();
    sim.set_integers(&[(vr::THREADS, 2)]).unwrap();
    sim.setup_experiment(0.0, Some(0.01)).unwrap();
    sim.enter_initialization_mode().unwrap();
    sim.exit_initialization_mode().unwrap();
    let dt0 = sim.get_real(vr::TIME_STEP).unwrap();
    let added0 = sim.get_real(vr::ADDED_MASS).unwrap();
    assert_eq!(dt0, 4e-5);
    sim.set_reals(&[(vr::FORCE[1], -500.0)]).unwrap();
    let mut t = 0.0;
    let mut saved = None;
    let mut added = Vec::new();
    for k in 0..20 {
        if k == 5 {
            saved = Some((sim.get_fmu_state().unwrap(), t));
        }
        sim.do_step(t, COMM).unwrap();
        t += COMM;
        let dt = sim.get_real(vr::TIME_STEP).unwrap();
        let ts = sim.get_real(vr::SOLVER_TIME).unwrap();
        assert!(ts <= t + 1e-9 * t && t - ts < dt + 1e-12, "{ts} vs {t}");
        assert_eq!(dt, dt0, "the step stays at the target");
        added.push(sim.get_real(vr::ADDED_MASS).unwrap());
    }
    println!("added mass {added0} % → {added:?} %");
    assert!(*added.last().unwrap() > added0, "{added:?}");
    assert!(
        added.windows(2).all(|w| w[1] >= w[0]),
        "never lowered: {added:?}"
    );
    let end = sim.solver_state().unwrap().clone();
    assert!(!end.rescaled.is_empty());
    // Back to k = 5: that state's masses, and the same steps again.
    let (state, t5) = saved.unwrap();
    sim.set_fmu_state(&state).unwrap();
    assert_eq!(sim.get_real(vr::ADDED_MASS).unwrap(), added[4]);
    let mut t = t5;
    for _ in 5..20 {
        sim.do_step(t, COMM).unwrap();
        t += COMM;
    }
    let again = sim.solver_state().unwrap();
    assert_eq!(again.step, end.step);
    assert_eq!(again.rescaled_nodes, end.rescaled_nodes);
    for (a, b) in again.displacement.iter().zip(&end.displacement) {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
    // The report's sum is rebuilt from the element list on restore (equal to rounding).
    let a = sim.get_real(vr::ADDED_MASS).unwrap();
    assert!(
        (a - added[19]).abs() <= 1e-12 * added[19],
        "{a} vs {}",
        added[19]
    );
}
