//! Per-DoStep overhead of the FMU layer against the library called directly, at a 0.1 ms
//! communication step (100 solver steps of 1 µs) on the 12 mm head (or `-- <h m>`).
//!
//! FMU: fmi2SetReal (3 force components) + fmi2DoStep + fmi2GetReal (8 outputs) through the
//! C ABI of this crate. Library: the same model, `Model::step` with the same patch load
//! written into the external forces and the same injury tracker sampled every 10 steps
//! (the FMU's default `injury.sampleInterval`), so that the difference is the FMU layer:
//! the C ABI, the state checks, the input history and the outputs. Both follow the same
//! trajectory (the same force input F(t) at the same times; their step counts are checked
//! equal at the end).
//!
//! **Noise-robust timing** (a shared 2-core machine): rounds of `per_round` DoSteps,
//! interleaved FMU/library (ABBA: the order alternates between rounds, so a slow-down that
//! builds up over a pair hits both sides equally often first), each round timed on its
//! own. Each round pair gives a ratio r_i = t_FMU,i / t_lib,i, which cancels the load of
//! the moment common to both halves; the overhead is the median of r_i − 1, printed with
//! its interquartile range and the extremes, besides the ratio of the totals and of the
//! fastest rounds.
//!
//! **Instruction counts** (`--callgrind`, deterministic): the example runs itself under
//! `valgrind --tool=callgrind` four times, each side with 1 and with 1 + k DoSteps on one
//! thread, and prints the instructions per DoStep of each side, (I(1 + k) − I(1)) / k
//! (meshing and set-up cancel), and their ratio.
//!
//! Threads: 1 by default (a single thread is far less disturbed by other load than two
//! that must both be scheduled at every parallel step); `0` = available parallelism.
//!
//! `cargo run -p headmodel-ffi --release --example dostep_overhead [-- <h m> [rounds [threads]]]`
//! `cargo run -p headmodel-ffi --release --example dostep_overhead -- --callgrind [<h m> [k]]`

use std::ffi::CString;
use std::time::Instant;

use headmodel::anatomy::{default_head, StructureTable};
use headmodel::cosim::{instantiation_token, vr, HeadSimulation};
use headmodel::injury::{InjuryTracker, Selection, TrackerOptions};
use headmodel::mesh::{build_mesh, MeshOptions};
use headmodel::solver::{Model, Scratch, SolverState};
use HeadModel::*;

const COMM: f64 = 1e-4;

/// The force input at communication time t (N): a 1 kN half-sine over 2 ms along −y,
/// repeated; the same for both sides.
fn force(t: f64) -> [f64; 3] {
    [
        0.0,
        -1000.0 * (std::f64::consts::PI * t / 2e-3).sin().abs(),
        0.0,
    ]
}

const OUT_VR: [u32; 8] = [
    vr::HEAD_ACCELERATION[1],
    vr::HEAD_VELOCITY[1],
    vr::HEAD_POSITION[1],
    vr::IMPACT_POSITION[1],
    vr::IMPACT_VELOCITY[1],
    vr::MAX_BRAIN_PRESSURE,
    vr::MIN_BRAIN_PRESSURE,
    vr::ENERGY_ERROR,
];

/// The FMU side: an initialised instance through the C ABI.
struct FmuSide {
    c: Fmi2Component,
    t: f64,
}

impl FmuSide {
    fn new(h: f64, threads: i32) -> Self {
        let callbacks = Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        };
        let name = CString::new("bench").unwrap();
        let guid = CString::new(instantiation_token()).unwrap();
        // SAFETY: valid NUL-terminated strings and callbacks that outlive the call.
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
        // SAFETY: arrays of the given lengths.
        unsafe {
            assert_eq!(
                fmi2SetReal(c, [vr::ELEMENT_SIZE].as_ptr(), 1, [h].as_ptr()),
                0
            );
            assert_eq!(
                fmi2SetInteger(c, [vr::THREADS].as_ptr(), 1, [threads].as_ptr()),
                0
            );
        }
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(c), 0);
        assert_eq!(fmi2ExitInitializationMode(c), 0);
        Self { c, t: 0.0 }
    }

    /// `n` DoSteps: SetReal of the force, DoStep, GetReal of 8 outputs.
    #[inline(never)]
    fn block(&mut self, n: usize) -> f64 {
        let mut out = [0.0; 8];
        let mut sum = 0.0;
        for _ in 0..n {
            let f = force(self.t);
            // SAFETY: arrays of the given lengths.
            unsafe {
                assert_eq!(fmi2SetReal(self.c, vr::FORCE.as_ptr(), 3, f.as_ptr()), 0);
                assert_eq!(fmi2DoStep(self.c, self.t, COMM, 1), 0);
                assert_eq!(fmi2GetReal(self.c, OUT_VR.as_ptr(), 8, out.as_mut_ptr()), 0);
            }
            self.t += COMM;
            sum += out[1];
        }
        sum
    }

    fn steps(&self) -> i32 {
        let mut n = 0;
        // SAFETY: arrays of one element.
        unsafe { assert_eq!(fmi2GetInteger(self.c, [vr::STEPS].as_ptr(), 1, &mut n), 0) };
        n
    }
}

impl Drop for FmuSide {
    fn drop(&mut self) {
        // SAFETY: the instance from fmi2Instantiate, freed once.
        unsafe { fmi2FreeInstance(self.c) };
    }
}

/// The library side: the same model and patch, stepped directly.
struct LibSide {
    model: Model,
    state: SolverState,
    scratch: Scratch,
    nodes: Vec<u32>,
    weights: Vec<f64>,
    tracker: InjuryTracker,
    pool: rayon::ThreadPool,
    steps: usize,
    t: f64,
}

impl LibSide {
    fn new(h: f64, threads: usize) -> Self {
        let mut lib = HeadSimulation::new("lib", None);
        lib.set_reals(&[(vr::ELEMENT_SIZE, h)]).unwrap();
        lib.enter_initialization_mode().unwrap();
        lib.exit_initialization_mode().unwrap();
        let model = lib.model().unwrap().clone();
        let (nodes, weights, _) = lib
            .patch()
            .map(|(n, w, s)| (n.to_vec(), w.to_vec(), s))
            .unwrap();
        let state = lib.solver_state().unwrap().clone();
        let scratch = model.scratch();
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
        let tracker = InjuryTracker::new(&model, selection, TrackerOptions::default()).unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let steps = (COMM / model.dt()).round() as usize;
        Self {
            model,
            state,
            scratch,
            nodes,
            weights,
            tracker,
            pool,
            steps,
            t: 0.0,
        }
    }

    /// `n` communication steps of the same work done directly.
    #[inline(never)]
    fn block(&mut self, n: usize) {
        let Self {
            model,
            state,
            scratch,
            nodes,
            weights,
            tracker,
            pool,
            steps,
            t,
        } = self;
        pool.install(|| {
            for _ in 0..n {
                let f = force(*t);
                for _ in 0..*steps {
                    let fe = scratch.external_mut();
                    fe.fill([0.0; 3]);
                    for (&n, &w) in nodes.iter().zip(weights.iter()) {
                        for c in 0..3 {
                            fe[n as usize][c] += w * f[c];
                        }
                    }
                    model.step(state, scratch).unwrap();
                    if state.step % 10 == 0 {
                        tracker.update(model, state, scratch).unwrap();
                    }
                }
                *t += COMM;
            }
        });
    }
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let x = q * (sorted.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x - x.floor());
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

fn timing(h: f64, rounds: usize, threads: usize) {
    let per_round = 2;
    let mut fmu = FmuSide::new(h, threads as i32);
    let mut lib = LibSide::new(h, threads);
    let threads = lib.pool.current_num_threads();
    // Warm-up round (caches, page faults, thread start-up), not counted.
    fmu.block(1);
    lib.block(1);
    let mut ratios = Vec::with_capacity(rounds);
    let (mut t_fmu, mut t_lib) = (0.0, 0.0);
    let (mut best_fmu, mut best_lib) = (f64::INFINITY, f64::INFINITY);
    let mut sink = 0.0;
    for i in 0..rounds {
        let mut time_fmu = |fmu: &mut FmuSide| {
            let s = Instant::now();
            sink += fmu.block(per_round);
            s.elapsed().as_secs_f64()
        };
        let time_lib = |lib: &mut LibSide| {
            let s = Instant::now();
            lib.block(per_round);
            s.elapsed().as_secs_f64()
        };
        let (a, b) = if i % 2 == 0 {
            let a = time_fmu(&mut fmu);
            (a, time_lib(&mut lib))
        } else {
            let b = time_lib(&mut lib);
            (time_fmu(&mut fmu), b)
        };
        ratios.push(a / b);
        t_fmu += a;
        t_lib += b;
        best_fmu = best_fmu.min(a);
        best_lib = best_lib.min(b);
    }
    assert_eq!(
        fmu.steps() as u64,
        lib.state.step,
        "the two sides did not take the same solver steps"
    );
    std::hint::black_box(sink);
    ratios.sort_by(f64::total_cmp);
    let n = (rounds * per_round) as f64;
    let over = |r: f64| 100.0 * (r - 1.0);
    println!(
        "h = {h} m, {} hexahedra, {} solver steps per 0.1 ms DoStep, {threads} threads, {rounds} round pairs of {per_round} DoSteps (ABBA)",
        lib.model.mesh().hex.len(),
        lib.steps,
    );
    println!(
        "per DoStep: FMU {:.3} ms, library {:.3} ms (means)",
        t_fmu / n * 1e3,
        t_lib / n * 1e3
    );
    println!(
        "overhead, median of paired ratios: {:+.2} % (IQR {:+.2} … {:+.2} %, range {:+.2} … {:+.2} %)",
        over(quantile(&ratios, 0.5)),
        over(quantile(&ratios, 0.25)),
        over(quantile(&ratios, 0.75)),
        over(ratios[0]),
        over(ratios[ratios.len() - 1])
    );
    println!(
        "overhead of the totals {:+.2} %, of the fastest rounds {:+.2} %",
        over(t_fmu / t_lib),
        over(best_fmu / best_lib)
    );
}

/// Child of `--callgrind`: set-up, then `n` DoSteps of one side, on one thread.
fn child(side: &str, h: f64, n: usize) {
    match side {
        "fmu" => {
            let mut f = FmuSide::new(h, 1);
            std::hint::black_box(f.block(n));
        }
        _ => {
            let mut l = LibSide::new(h, 1);
            l.block(n);
        }
    }
}

/// Instructions of a callgrind run of the child (the "Collected" total).
fn instructions(side: &str, h: f64, n: usize) -> u64 {
    let exe = std::env::current_exe().expect("current executable");
    let out = std::process::Command::new("valgrind")
        .args(["--tool=callgrind", "--callgrind-out-file=/dev/null"])
        .arg(&exe)
        .args(["--child", side, &h.to_string(), &n.to_string()])
        .output()
        .expect("valgrind could not be started (is it installed?)");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "valgrind failed: {err}");
    err.lines()
        .find_map(|l| l.split("Collected :").nth(1))
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| panic!("no 'Collected' line in valgrind's output: {err}"))
}

fn callgrind(h: f64, k: usize) {
    println!("callgrind, h = {h} m, 1 thread, instructions per 0.1 ms DoStep = (I(1 + {k}) − I(1)) / {k}:");
    let per = |side: &str| {
        let (a, b) = (instructions(side, h, 1), instructions(side, h, 1 + k));
        let d = (b as f64 - a as f64) / k as f64;
        println!("  {side}: I(1) = {a}, I(1 + {k}) = {b}, per DoStep {d:.0}");
        d
    };
    let (f, l) = (per("fmu"), per("lib"));
    println!(
        "instruction overhead per DoStep: {:+.3} %",
        100.0 * (f - l) / l
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("--child") => child(&args[1], args[2].parse().unwrap(), args[3].parse().unwrap()),
        Some("--callgrind") => {
            let h = args
                .get(1)
                .map_or(0.012, |s| s.parse().expect("element size in m"));
            let k = args.get(2).map_or(3, |s| s.parse().expect("DoSteps"));
            callgrind(h, k);
        }
        _ => {
            let h = args
                .first()
                .map_or(0.012, |s| s.parse().expect("element size in m"));
            let rounds = args.get(1).map_or(41, |s| s.parse().expect("rounds"));
            let threads = args.get(2).map_or(1, |s| s.parse().expect("threads"));
            timing(h, rounds, threads);
        }
    }
}
