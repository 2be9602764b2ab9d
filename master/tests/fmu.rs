//! HeadModel.fmu driven by the master on the `fmi` crate: variable communication step
//! sizes, rollback with get/set FMU state (and serialize/deserialize, also into another
//! instance), two instances in two threads at once, and a tetrahedral mesh. All at 12 mm
//! on one solver thread per instance, over at most 1 ms.
//!
//! The FMU is `target/fmu/HeadModel.fmu` (built by `cargo run -p headmodel-fmu
//! --release`; tools/test.sh does so before `cargo test`), imported by each test (the
//! `fmi` crate unpacks it into a temporary folder, removed at the end of the test).
//! Without it these tests fail with a message saying how to build it.
//!
//! Why the comparisons are exact (`==` on f64, not a tolerance): the FMU's mass scaling
//! makes the solver step Δt exactly its target, 1 µs, so every communication step used
//! here (50, 100, 200 µs) is a whole number of solver steps; a DoStep performs those
//! steps with the input held, and the injury/sensor sampling is tied to the solver step
//! count, not to the communication grid. Two runs with the same held inputs therefore
//! perform the same floating-point operations in the same order, whatever the split of
//! the time line into communication steps, and agree bit for bit.

use std::sync::{Barrier, Once};

use headmodel_master::{default_fmu_path, run, HeadModelFmu, MasterError, Row, Setup, Step};

const H: f64 = 0.012;
/// Solver step Δt (s): the FMU's default mass-scaling target.
const DT: f64 = 1e-6;

/// The FMU, imported (unpacked into a temporary folder, removed when it is dropped) for
/// one test.
fn fmu() -> HeadModelFmu {
    static LOG: Once = Once::new();
    LOG.call_once(|| {
        if log::set_logger(&LOGGER).is_ok() {
            log::set_max_level(log::LevelFilter::Warn);
        }
    });
    match HeadModelFmu::load(&default_fmu_path()) {
        Ok(f) => f,
        Err(e @ MasterError::Missing { .. }) => panic!("{e}"),
        Err(e) => panic!("loading the FMU: {e}"),
    }
}

fn setup(mesh_method: i32) -> Setup {
    Setup {
        element_size: H,
        mesh_method,
        threads: 1,
        ..Setup::default()
    }
}

/// The outputs compared: head kinematics, the impact site, brain pressures, sensors,
/// injury, solver health, in this order.
const OUTPUTS: &[&str] = &[
    "head.acceleration.x",
    "head.acceleration.y",
    "head.velocity.y",
    "head.position.y",
    "impact.position.y",
    "impact.velocity.y",
    "brain.maxPressure",
    "brain.minPressure",
    "sensor.frontal.pressure",
    "sensor.parietal.pressure",
    "sensor.occipital.pressure",
    "sensor.posteriorFossa.pressure",
    "injury.pressureInjuredVolume",
    "injury.peakMPS",
    "injury.csdm15",
    "solver.energyError",
    "solver.time",
];

/// Column of `name` in [`OUTPUTS`].
fn col(name: &str) -> usize {
    OUTPUTS.iter().position(|n| *n == name).unwrap()
}

/// FMU log messages (the `fmi` crate passes them to the `log` facade) on stderr, so a
/// failing test shows why the FMU refused a call.
struct Stderr;

impl log::Log for Stderr {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        eprintln!("[{} {}] {}", r.level(), r.target(), r.args());
    }
    fn flush(&self) {}
}

static LOGGER: Stderr = Stderr;

fn outputs(f: &HeadModelFmu) -> Vec<u32> {
    f.vrs(OUTPUTS).unwrap()
}

/// A force in −y (N), piecewise constant on blocks of 200 µs: block `b` of time t.
fn block_force(b: usize) -> f64 {
    [-1500.0, -3200.0, -800.0, -2500.0, 0.0][b % 5]
}

/// A schedule from 0 to 1 ms: within each 200 µs block the steps of `split` (µs, summing
/// to 200), the block's force set before each step.
fn schedule(f: &HeadModelFmu, splits: &[&[u32]]) -> Vec<Step> {
    let fy = f.vr("impact.force.y").unwrap();
    let mut steps = Vec::new();
    for (b, split) in splits.iter().enumerate() {
        assert_eq!(split.iter().sum::<u32>(), 200);
        for &us in *split {
            steps.push(Step {
                h: us as f64 * 1e-6,
                inputs: vec![(fy, block_force(b))],
            });
        }
    }
    steps
}

/// The rows of a run indexed by the communication time in µs.
fn by_microsecond(rows: &[Row]) -> std::collections::BTreeMap<u64, Vec<f64>> {
    rows.iter()
        .map(|r| ((r.time * 1e6).round() as u64, r.values.clone()))
        .collect()
}

#[test]
fn the_fmu_declares_what_the_master_needs() {
    let f = fmu();
    let md = f.model_description();
    assert_eq!(md.model_name, "HeadModel");
    let cs = md.co_simulation.as_ref().unwrap();
    assert_eq!(cs.model_identifier, "HeadModel");
    assert_eq!(cs.can_handle_variable_communication_step_size, Some(true));
    // Every compared output is an output of the model description.
    for name in OUTPUTS {
        let v = md.model_variable_by_name(name).unwrap();
        assert_eq!(
            format!("{:?}", v.causality),
            "Output",
            "{name} is not an output"
        );
    }
    let e = f.vr("no.such.variable").unwrap_err();
    assert!(e.to_string().contains("no.such.variable"), "{e}");
}

/// Variable communication step sizes (50, 100 and 200 µs mixed within each 200 µs block)
/// against uniform 50 µs and uniform 200 µs steps, the same held force: at every common
/// communication point all outputs are bit-identical (module doc: the same solver steps).
#[test]
fn variable_step_sizes_equal_uniform_steps_bit_for_bit() {
    let f = fmu();
    let out = outputs(&f);
    let uniform50: &[u32] = &[50, 50, 50, 50];
    let mixed = schedule(
        &f,
        &[&[50, 100, 50], &[200], &[100, 100], &[50, 50, 100], &[200]],
    );
    let fine = schedule(&f, &[uniform50; 5]);
    let block: &[u32] = &[200];
    let coarse = schedule(&f, &[block; 5]);
    let mut rows = Vec::new();
    for (k, steps) in [&mixed, &fine, &coarse].into_iter().enumerate() {
        let mut s = f.instantiate(&format!("steps{k}"), &setup(1)).unwrap();
        rows.push(by_microsecond(&run(&mut s, steps, &out).unwrap()));
        assert!((s.time() - 1e-3).abs() < 1e-15);
        s.terminate().unwrap();
    }
    let (mixed, fine, coarse) = (&rows[0], &rows[1], &rows[2]);
    assert_eq!(mixed.len(), 10);
    assert_eq!(fine.len(), 20);
    assert_eq!(coarse.len(), 5);
    for (t, v) in mixed {
        assert_eq!(Some(v), fine.get(t), "mixed vs 50 µs at {t} µs");
        // No lag: the solver is at the communication time (whole 1 µs steps).
        let ts = v[col("solver.time")];
        assert!(
            (ts - *t as f64 * DT).abs() < 1e-15,
            "solver time {ts} at {t} µs"
        );
    }
    for (t, v) in coarse {
        assert_eq!(Some(v), mixed.get(t), "200 µs vs mixed at {t} µs");
    }
    // The run did something: the head moves in −y, the brain is loaded.
    let end = &fine[&1000];
    let vy = end[col("head.velocity.y")];
    assert!(vy < 0.0, "head velocity y {vy}");
    let (pmax, pmin) = (end[col("brain.maxPressure")], end[col("brain.minPressure")]);
    assert!(pmax > 0.0 && pmin < 0.0, "brain pressures {pmin} .. {pmax}");
}

/// Rollback: a state got at t1 = 300 µs, steps to t2 = 600 µs with a force history, the
/// state set back, the same steps again: bit-identical outputs at every point. The state
/// serialized through the crate and deserialized, in the same instance and in a fresh
/// one, continues identically too; a truncated blob is refused.
#[test]
fn rollback_and_serialized_states_rerun_bit_for_bit() {
    let f = fmu();
    let out = outputs(&f);
    let fy = f.vr("impact.force.y").unwrap();
    let step = |k: u32| Step {
        h: 1e-4,
        inputs: vec![(fy, -500.0 * f64::from(k + 1))],
    };
    let first: Vec<Step> = (0..3).map(step).collect();
    let second: Vec<Step> = (3..6).map(step).collect();
    let mut a = f.instantiate("rollback", &setup(1)).unwrap();
    let at_t1 = run(&mut a, &first, &out).unwrap();
    let s1 = a.get_state().unwrap();
    assert!((s1.time() - 3e-4).abs() < 1e-15);
    let original = run(&mut a, &second, &out).unwrap();
    assert!((a.time() - 6e-4).abs() < 1e-15);
    // Back to t1: the outputs are those of t1 again, then the same future.
    a.set_state(&s1).unwrap();
    assert_eq!(a.time(), s1.time());
    assert_eq!(a.get_reals(&out).unwrap(), at_t1.last().unwrap().values);
    assert_eq!(run(&mut a, &second, &out).unwrap(), original);
    // Serialized and deserialized in the same instance.
    let blob = a.serialize_state(&s1).unwrap();
    assert!(blob.bytes.len() > 1000);
    let back = a.deserialize_state(&blob).unwrap();
    a.set_state(&back).unwrap();
    assert_eq!(run(&mut a, &second, &out).unwrap(), original);
    // And in a fresh instance that never stepped.
    let mut b = f.instantiate("restored", &setup(1)).unwrap();
    let s = b.deserialize_state(&blob).unwrap();
    b.set_state(&s).unwrap();
    assert_eq!(b.time(), s1.time());
    assert_eq!(run(&mut b, &second, &out).unwrap(), original);
    // A truncated blob: fmi2Error from fmi2DeSerializeFMUstate.
    let mut cut = blob.clone();
    cut.bytes.truncate(blob.bytes.len() / 2);
    let e = b.deserialize_state(&cut).unwrap_err();
    assert!(e.to_string().contains("fmi2DeSerializeFMUstate"), "{e}");
}

/// The single-instance run of the thread test: 8 steps of 100 µs with a force pulse
/// (`which` = 0) or a blast overpressure (`which` = 1).
fn thread_run(f: &HeadModelFmu, which: usize, barrier: Option<&Barrier>) -> Vec<Row> {
    let vr = if which == 0 {
        f.vr("impact.force.y").unwrap()
    } else {
        f.vr("blast.overpressure").unwrap()
    };
    let steps: Vec<Step> = (0..8)
        .map(|k| Step {
            h: 1e-4,
            inputs: vec![(
                vr,
                if which == 0 {
                    -3000.0 * (0.4 * k as f64).sin().abs()
                } else {
                    2.0e4
                },
            )],
        })
        .collect();
    let mut s = f.instantiate(&format!("thread{which}"), &setup(1)).unwrap();
    if let Some(b) = barrier {
        b.wait();
    }
    run(&mut s, &steps, &outputs(f)).unwrap()
}

/// Two instances stepping at once in two threads (after a barrier, so the steps overlap),
/// one with a force and one with a blast input: each equals its single-instance run.
#[test]
fn two_instances_in_two_threads_equal_single_runs() {
    let f = fmu();
    let single = [thread_run(&f, 0, None), thread_run(&f, 1, None)];
    assert_ne!(single[0], single[1]);
    let barrier = Barrier::new(2);
    let parallel: Vec<Vec<Row>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..2)
            .map(|w| {
                let (f, b) = (&f, &barrier);
                scope.spawn(move || thread_run(f, w, Some(b)))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(parallel[0], single[0], "force instance");
    assert_eq!(parallel[1], single[1], "blast instance");
}

/// `mesh.method` = 2 through the FMU: the head as conforming tetrahedra at 12 mm, stepped
/// with a force; the outputs move, the energy balance holds, and variable steps equal
/// uniform ones as for hexahedra. With `mesh.order` = 2 (the paper's hybrid, quadratic
/// tetrahedra in the brain, CSF, sinuses and eyes) the FMU meshes and runs the same load
/// with sound outputs (the facade's bit-for-bit test against the library is
/// tests/cosim.rs::quadratic_mesh_steps_equal_the_library_loop).
#[test]
fn tetrahedral_mesh_steps_through_the_fmu() {
    let f = fmu();
    let out = outputs(&f);
    let mixed = schedule(&f, &[&[50, 150], &[200]]);
    let uniform = schedule(&f, &[&[100, 100], &[100, 100]]);
    let mut rows = Vec::new();
    let ints = f
        .vrs(&["mesh.method", "mesh.order", "solver.steps"])
        .unwrap();
    for (k, (steps, order)) in [(&mixed, 1), (&uniform, 1), (&uniform, 2)]
        .into_iter()
        .enumerate()
    {
        let setup = Setup {
            mesh_order: order,
            ..setup(2)
        };
        let mut s = f.instantiate(&format!("tet{k}"), &setup).unwrap();
        assert_eq!(s.get_integers(&ints).unwrap(), [2, order, 0]);
        rows.push(by_microsecond(&run(&mut s, steps, &out).unwrap()));
        // 400 steps of the 1 µs mass-scaling target; the quadratic mesh may take more,
        // its step lowered after a DoStep as its sub-tetrahedra deform.
        let [method, o, n] = s.get_integers(&ints).unwrap()[..] else {
            panic!("three integers")
        };
        assert_eq!([method, o], [2, order]);
        if order == 1 {
            assert_eq!(n, 400);
        } else {
            assert!(n >= 400, "{n} steps");
        }
    }
    assert_eq!(rows[0][&200], rows[1][&200]);
    assert_eq!(rows[0][&400], rows[1][&400]);
    for (order, end) in [(1, &rows[0][&400]), (2, &rows[2][&400])] {
        let vy = end[col("head.velocity.y")];
        assert!(vy < 0.0, "order {order}: head velocity y {vy}");
        let (pmax, pmin) = (end[col("brain.maxPressure")], end[col("brain.minPressure")]);
        assert!(
            pmax > 0.0 && pmin < 0.0,
            "order {order}: brain pressures {pmin} .. {pmax}"
        );
        let err = end[col("solver.energyError")];
        assert!(err.abs() < 1e-6, "order {order}: energy error {err} %");
        for name in ["sensor.frontal.pressure", "injury.peakMPS"] {
            let x = end[col(name)];
            assert!(x.is_finite() && x != 0.0, "order {order}: {name} = {x}");
        }
    }
}
