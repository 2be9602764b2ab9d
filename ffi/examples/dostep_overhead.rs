//! Per-DoStep overhead of the FMU layer against the library called directly, at a 0.1 ms
//! communication step (100 solver steps of 1 µs) on the 12 mm head (or `-- <h m>`).
//!
//! FMU: fmi2SetReal (3 force components) + fmi2DoStep + fmi2GetReal (8 outputs) through the
//! C ABI of this crate. Library: the same model, `Model::step` with the same patch load
//! written into the external forces and the same injury tracker sampled every 10 steps
//! (the FMU's default `injury.sampleInterval`), so that the difference is the FMU layer:
//! the C ABI, the state checks, the input history and the outputs. Both run the same number of communication steps,
//! alternating in rounds so that machine noise hits both; printed are the totals and the
//! fastest round of each (the least disturbed by other load), and the overhead
//! (t_FMU − t_library) / t_library per DoStep for both.
//!
//! `cargo run -p headmodel-ffi --release --example dostep_overhead`

use std::ffi::CString;
use std::time::Instant;

use headmodel::anatomy::{default_head, StructureTable};
use headmodel::cosim::{instantiation_token, vr, HeadSimulation};
use headmodel::injury::{InjuryTracker, Selection, TrackerOptions};
use headmodel::mesh::{build_mesh, MeshOptions};
use HeadModel::*;

fn main() {
    let h: f64 = std::env::args()
        .nth(1)
        .map_or(0.012, |s| s.parse().expect("element size in m"));
    let comm = 1e-4;
    let rounds = 10;
    let per_round = 5;
    // FMU instance through the C ABI.
    let callbacks = Fmi2CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let name = CString::new("bench").unwrap();
    let guid = CString::new(instantiation_token()).unwrap();
    // SAFETY: valid NUL-terminated strings and callbacks that outlive the instance.
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            1,
            guid.as_ptr(),
            std::ptr::null(),
            &callbacks,
            0,
            0,
        )
    };
    assert!(!c.is_null());
    let one = [vr::ELEMENT_SIZE];
    // SAFETY: arrays of the given lengths.
    unsafe {
        assert_eq!(fmi2SetReal(c, one.as_ptr(), 1, [h].as_ptr()), 0);
    }
    assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
    assert_eq!(fmi2EnterInitializationMode(c), 0);
    assert_eq!(fmi2ExitInitializationMode(c), 0);
    // The library: the same model and patch, stepped directly.
    let mut lib = HeadSimulation::new("lib", None);
    lib.set_reals(&[(vr::ELEMENT_SIZE, h)]).unwrap();
    lib.enter_initialization_mode().unwrap();
    lib.exit_initialization_mode().unwrap();
    let model = lib.model().unwrap().clone();
    let (nodes, weights, _) = lib
        .patch()
        .map(|(n, w, s)| (n.to_vec(), w.to_vec(), s))
        .unwrap();
    let mut state = lib.solver_state().unwrap().clone();
    let mut scratch = model.scratch();
    let table = StructureTable::default_table();
    let (labels, compartments) = default_head().unwrap();
    let (mesh, _) = build_mesh(
        &labels,
        Some(&compartments),
        &table,
        &MeshOptions::with_element_size(h),
    )
    .unwrap();
    let selection = Selection::brain(&mesh.structure, &table).unwrap();
    let mut tracker = InjuryTracker::new(&model, selection, TrackerOptions::default()).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().build().unwrap();
    let steps = (comm / model.dt()).round() as usize;
    let force_vr = vr::FORCE;
    let out_vr = [
        vr::HEAD_ACCELERATION[1],
        vr::HEAD_VELOCITY[1],
        vr::HEAD_POSITION[1],
        vr::IMPACT_POSITION[1],
        vr::IMPACT_VELOCITY[1],
        vr::MAX_BRAIN_PRESSURE,
        vr::MIN_BRAIN_PRESSURE,
        vr::ENERGY_ERROR,
    ];
    let mut out = [0.0; 8];
    let (mut t_fmu, mut t_lib) = (0.0, 0.0);
    let (mut best_fmu, mut best_lib) = (f64::INFINITY, f64::INFINITY);
    let mut t = 0.0;
    for _ in 0..rounds {
        let s = Instant::now();
        for _ in 0..per_round {
            let f = [0.0, -1000.0, 0.0];
            // SAFETY: arrays of the given lengths.
            unsafe {
                assert_eq!(fmi2SetReal(c, force_vr.as_ptr(), 3, f.as_ptr()), 0);
                assert_eq!(fmi2DoStep(c, t, comm, 1), 0);
                assert_eq!(fmi2GetReal(c, out_vr.as_ptr(), 8, out.as_mut_ptr()), 0);
            }
            t += comm;
        }
        let dt_fmu = s.elapsed().as_secs_f64();
        t_fmu += dt_fmu;
        best_fmu = best_fmu.min(dt_fmu);
        let s = Instant::now();
        pool.install(|| {
            for _ in 0..per_round {
                for _ in 0..steps {
                    let fe = scratch.external_mut();
                    fe.fill([0.0; 3]);
                    for (&n, &w) in nodes.iter().zip(&weights) {
                        fe[n as usize][1] += w * -1000.0;
                    }
                    model.step(&mut state, &mut scratch).unwrap();
                    if state.step % 10 == 0 {
                        tracker.update(&model, &state, &scratch).unwrap();
                    }
                }
            }
        });
        let dt_lib = s.elapsed().as_secs_f64();
        t_lib += dt_lib;
        best_lib = best_lib.min(dt_lib);
    }
    let n = (rounds * per_round) as f64;
    println!(
        "h = {h} m, {} hexahedra, {steps} solver steps per 0.1 ms DoStep, {} threads",
        model.mesh().hex.len(),
        pool.current_num_threads()
    );
    println!(
        "per DoStep: FMU {:.3} ms, library {:.3} ms, overhead {:+.2} % (noise included)",
        t_fmu / n * 1e3,
        t_lib / n * 1e3,
        100.0 * (t_fmu - t_lib) / t_lib
    );
    println!(
        "fastest round per DoStep: FMU {:.3} ms, library {:.3} ms, overhead {:+.2} %",
        best_fmu / per_round as f64 * 1e3,
        best_lib / per_round as f64 * 1e3,
        100.0 * (best_fmu - best_lib) / best_lib
    );
    // SAFETY: the instance from fmi2Instantiate, freed once.
    unsafe { fmi2FreeInstance(c) };
}
