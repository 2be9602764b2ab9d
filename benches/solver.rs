//! Element-cycles per second per core of the explicit solver with the brain material
//! (`brain_white`: Ogden-2 + Prony-3) on the default head meshed at 4 mm (hex8 route and
//! tet4 route, every element given the brain material), and on structured blocks of about
//! 100 000 elements (and a block of about 30 000 quadratic tetrahedra, tet10), for 1 and 2
//! threads, with the breakdown by stage (for tet10 the material stage covers its 4 Gauss
//! points per element, also for the composite formulation's 8 sub-tetrahedra). The tet10
//! block runs each formulation (P2/P0, P2/P1, composite) and prints its stable step Δt
//! and the simulated time per wall second per core, since their steps differ.
//!
//! Run: `cargo bench --bench solver [-- head|block] [hex|tet|tet10] [quick] [cpu] [<element size mm>]`
//! (default: head and block, 4 mm; `hex`/`tet`/`tet10` limit the block cases, `quick` runs 1 repeat
//! of 2 steps on 1 thread, for a profiler such as
//! `valgrind --tool=callgrind --toggle-collect='*Model::forces*'`). Element-cycles per second per core = elements × steps / wall time / threads.
//! Each figure is the median of 5 repeats of 10 steps. `cpu` times on the CPU clock of the
//! (one) worker thread instead of the wall clock, for a loaded machine. Stages (ms per step):
//! - internal force: [`Model::internal_forces`] (element kernels with the material, the
//!   nodal-pressure passes and the nodal gather);
//! - of which material: the material update alone, `Solid::cauchy_stress` of every element
//!   at its F and L of the current state, on copies of the point states (timed separately);
//! - update: the rest of [`Model::step`] (nodal leapfrog update, energies);
//! - loads: the load callback, a 20 mm force patch on the exterior with a half-sine force
//!   (the block has no patch: 0).

use std::time::Instant;

use headmodel::anatomy::{default_head, StructureTable};
use headmodel::material::{Material, MaterialLibrary, PointState, Solid, SolidMaterial};
use headmodel::mesh::{build_mesh, MeshMethod, MeshOptions};
use headmodel::solver::{
    block, from_mesh, hex8, tet10, tet4, ForceHistory, ForcePatch, Mesh, Model, SolverConfig,
    Tet10Formulation, TetFormulation,
};
use nalgebra::Matrix3;
use rayon::prelude::*;

const STEPS: u64 = 10;
const REPEATS: usize = 5;

/// `quick` on the command line: 1 repeat of 2 steps, 1 thread (for profilers).
fn quick() -> bool {
    std::env::args().any(|a| a == "quick")
}

/// `cpu` on the command line: 1 thread only, and every time is the CPU time of the
/// calling thread (Linux `/proc/thread-self/schedstat`, ns) instead of the wall time, so
/// that a loaded machine (time slicing) disturbs the figures less.
fn cpu_clock() -> bool {
    std::env::args().any(|a| a == "cpu")
}

/// A point in time (s): the wall clock, or with [`cpu_clock`] the thread's CPU time.
#[derive(Clone, Copy)]
enum Stamp {
    Wall(Instant),
    Cpu(f64),
}

/// CPU time of the calling thread (s), if the kernel reports it.
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

impl Stamp {
    fn now() -> Self {
        if cpu_clock() {
            Stamp::Cpu(thread_cpu_seconds().expect("/proc/thread-self/schedstat"))
        } else {
            Stamp::Wall(Instant::now())
        }
    }
    /// Seconds since this stamp, on the same clock.
    fn elapsed(&self) -> std::time::Duration {
        match self {
            Stamp::Wall(t) => t.elapsed(),
            Stamp::Cpu(t) => std::time::Duration::from_secs_f64(
                thread_cpu_seconds().expect("/proc/thread-self/schedstat") - t,
            ),
        }
    }
}

fn brain() -> Solid {
    match MaterialLibrary::default().get("brain_white").unwrap() {
        Material::Solid(s) => s.clone(),
        Material::Membrane(_) => unreachable!("brain_white is a solid"),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// F and L of every element (hexahedra then tetrahedra) at displacement `u` and velocity `v`.
fn kinematics(mesh: &Mesh, u: &[[f64; 3]], v: &[[f64; 3]]) -> Vec<(Matrix3<f64>, Matrix3<f64>)> {
    fn fl<const N: usize>(
        conn: &[u32; N],
        x0: &[[f64; 3]],
        u: &[[f64; 3]],
        v: &[[f64; 3]],
        dv: impl Fn(&[[f64; 3]; N]) -> ([[f64; 3]; N], f64),
    ) -> (Matrix3<f64>, Matrix3<f64>) {
        let xr: [[f64; 3]; N] = std::array::from_fn(|i| x0[conn[i] as usize]);
        let xc: [[f64; 3]; N] = std::array::from_fn(|i| {
            let (a, b) = (x0[conn[i] as usize], u[conn[i] as usize]);
            [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
        });
        let (d0, v0) = dv(&xr);
        let (d, vol) = dv(&xc);
        let (mut f, mut l) = (Matrix3::identity(), Matrix3::zeros());
        for i in 0..N {
            let (ui, vi) = (u[conn[i] as usize], v[conn[i] as usize]);
            for r in 0..3 {
                for c in 0..3 {
                    f[(r, c)] += ui[r] * d0[i][c] / v0;
                    l[(r, c)] += vi[r] * d[i][c] / vol;
                }
            }
        }
        (f, l)
    }
    let mut out: Vec<_> = mesh
        .hex
        .par_iter()
        .map(|c| fl(c, &mesh.nodes, u, v, hex8::volume_derivatives))
        .collect();
    out.par_extend(
        mesh.tet
            .par_iter()
            .map(|c| fl(c, &mesh.nodes, u, v, tet4::volume_derivatives)),
    );
    // Quadratic tetrahedra: F and (reference-gradient) L at each of the 4 Gauss points.
    out.par_extend(mesh.tet10.par_iter().flat_map_iter(|c| {
        let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[c[i] as usize]);
        let r = tet10::Reference::new(&x).expect("valid tet10");
        (0..4).map(move |g| {
            let (mut f, mut l) = (Matrix3::identity(), Matrix3::zeros());
            for i in 0..10 {
                let (ui, vi) = (u[c[i] as usize], v[c[i] as usize]);
                for rr in 0..3 {
                    for cc in 0..3 {
                        f[(rr, cc)] += ui[rr] * r.b0[g][i][cc];
                        l[(rr, cc)] += vi[rr] * r.b0[g][i][cc];
                    }
                }
            }
            (f, l)
        })
    }));
    out
}

fn bench(name: &str, mesh: Mesh, patch: Option<ForcePatch>, tet10: Tet10Formulation) {
    let n_elem = mesh.hex.len() + mesh.tet.len() + mesh.tet10.len();
    let config = SolverConfig {
        tet: TetFormulation::AverageNodalPressure { alpha: 0.0 },
        tet10,
        check_interval: 1000,
        ..SolverConfig::default()
    };
    let model = Model::new(mesh, vec![brain()], config).unwrap();
    let material = brain();
    let factors = material.step_factors(model.dt());
    let (steps_n, repeats, thread_counts) = if quick() {
        (2, 1, &[1usize][..])
    } else if cpu_clock() {
        (STEPS, REPEATS, &[1usize][..])
    } else {
        (STEPS, REPEATS, &[1usize, 2][..])
    };
    for &threads in thread_counts {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let [step_t, force_t, mat_t, load_t] = pool.install(|| {
            let mut state = model.initial_state();
            let mut scratch = model.scratch();
            let x = &model.mesh().nodes;
            for (i, v) in state.velocity.iter_mut().enumerate() {
                // A smooth motion with shear and volume change (m/s), so that the material
                // sees finite, distinct stretches.
                let p = x[i];
                let s = (i as f64 * 0.37).sin();
                *v = [
                    0.1 * s + 20.0 * p[1],
                    -0.05 * s + 10.0 * p[2],
                    0.02 + 5.0 * p[0],
                ];
            }
            let load = |t: f64, f: &mut [[f64; 3]], acc: &mut f64| {
                if let Some(p) = &patch {
                    let t0 = Stamp::now();
                    p.apply(t, f);
                    *acc += t0.elapsed().as_secs_f64();
                }
            };
            let mut sink = 0.0;
            model
                .run(&mut state, &mut scratch, 2 * steps_n, |t, f| {
                    load(t, f, &mut sink)
                })
                .unwrap();
            let (mut steps, mut forces, mut mats, mut loads) = (vec![], vec![], vec![], vec![]);
            for _ in 0..repeats {
                let mut lt = 0.0;
                let t0 = Stamp::now();
                model
                    .run(&mut state, &mut scratch, steps_n, |t, f| {
                        load(t, f, &mut lt)
                    })
                    .unwrap();
                steps.push(t0.elapsed().as_secs_f64() / steps_n as f64);
                loads.push(lt / steps_n as f64);
                let t0 = Stamp::now();
                for _ in 0..steps_n {
                    model.internal_forces(&mut state, &mut scratch).unwrap();
                }
                forces.push(t0.elapsed().as_secs_f64() / steps_n as f64);
                let kin = kinematics(model.mesh(), &state.displacement, &state.velocity);
                let mut points: Vec<PointState> = state
                    .hex_points
                    .iter()
                    .chain(&state.tet_points)
                    .chain(state.tet10_points.iter().flatten())
                    .copied()
                    .collect();
                let t0 = Stamp::now();
                let s: f64 = points
                    .par_iter_mut()
                    .zip(&kin)
                    .map(|(p, (f, l))| material.cauchy_stress(f, l, &factors, p)[(0, 1)])
                    .sum();
                mats.push(t0.elapsed().as_secs_f64());
                assert!(s.is_finite());
            }
            [median(steps), median(forces), median(mats), median(loads)]
        });
        let rate = n_elem as f64 / step_t / threads as f64;
        if !model.mesh().tet10.is_empty() {
            println!(
                "    Δt = {:.4e} s, {:.3} µs simulated per wall second per core",
                model.dt(),
                1e6 * model.dt() / step_t / threads as f64
            );
        }
        println!(
            "{name:<34} {threads} | {:>7.3} | {:>8.2} | {:>8.2} ({:>5.2}) | {:>6.2} | {:>6.3}",
            rate / 1e6,
            step_t * 1e3,
            force_t * 1e3,
            mat_t * 1e3,
            (step_t - force_t - load_t).max(0.0) * 1e3,
            load_t * 1e3,
        );
    }
}

/// The default head meshed at `h` (m) by `method`, every element given material 0, and a
/// 20 mm force patch at the most anterior exterior node.
fn head(h: f64, method: MeshMethod) -> (Mesh, ForcePatch) {
    let (labels, compartments) = default_head().expect("default head");
    let table = StructureTable::default_table();
    let mut options = MeshOptions::with_element_size(h);
    options.method = method;
    let (fe, _) = build_mesh(&labels, Some(&compartments), &table, &options).expect("mesh");
    let input = from_mesh(&fe, &MaterialLibrary::default(), &table).expect("conversion");
    let mut mesh = input.mesh;
    mesh.hex_material.iter_mut().for_each(|m| *m = 0);
    mesh.tet_material.iter_mut().for_each(|m| *m = 0);
    let facets = &fe.exterior;
    let front = facets
        .iter()
        .flat_map(|f| f.nodes.iter())
        .map(|&n| mesh.nodes[n as usize])
        .max_by(|a, b| a[1].total_cmp(&b[1]))
        .expect("exterior");
    let history = ForceHistory::half_sine([0.0, -5000.0, 0.0], 0.0, 6e-3).unwrap();
    let patch = ForcePatch::new(&mesh.nodes, facets, front, 0.02, history).expect("patch");
    (mesh, patch)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let want =
        |w: &str| !args.iter().any(|a| a == "head" || a == "block") || args.iter().any(|a| a == w);
    let h_mm: f64 = args.iter().find_map(|a| a.parse().ok()).unwrap_or(4.0);
    println!(
        "brain_white (Ogden-2 + Prony-3) on every element; ms per step, medians of {REPEATS} × {STEPS} steps"
    );
    println!(
        "{:<34} T | Mcyc/s/core | step ms | internal force (material) ms | update | loads",
        "case (elements)"
    );
    if want("head") {
        for (kind, method) in [("hex8", MeshMethod::Hex), ("tet4 ANP", MeshMethod::Tet)] {
            let (mesh, patch) = head(h_mm * 1e-3, method);
            let n = mesh.hex.len() + mesh.tet.len();
            bench(
                &format!("head {h_mm} mm {kind} ({n})"),
                mesh,
                Some(patch),
                Tet10Formulation::default(),
            );
        }
    }
    let only10 = args.iter().any(|a| a == "tet10");
    if want("block") && !only10 {
        let nh = [46, 46, 46];
        let hex = block::hexahedra(nh);
        let n = hex.len();
        if !args.iter().any(|a| a == "tet") {
            bench(
                &format!("block hex8 ({n})"),
                Mesh {
                    nodes: block::nodes(nh, [0.046; 3]),
                    hex_material: vec![0; n],
                    hex,
                    ..Mesh::default()
                },
                None,
                Tet10Formulation::default(),
            );
        }
        if args.iter().any(|a| a == "hex") {
            return;
        }
        let nt = [25, 25, 26];
        let tet = block::tetrahedra(nt);
        let n = tet.len();
        bench(
            &format!("block tet4 ANP ({n})"),
            Mesh {
                nodes: block::nodes(nt, [0.025, 0.025, 0.026]),
                tet_material: vec![0; n],
                tet,
                ..Mesh::default()
            },
            None,
            Tet10Formulation::default(),
        );
    }
    if want("block") && !args.iter().any(|a| a == "hex" || a == "tet") {
        // About 30 000 quadratic tetrahedra (Kuhn cells of a 17³ block, all quadratic).
        let nq = [17, 17, 17];
        let x = block::nodes(nq, [0.017; 3]);
        let m = block::tet4_to_mixed(&x, &block::tetrahedra(nq), |_| true);
        let n = m.tet10.len();
        let mesh = Mesh {
            nodes: m.nodes,
            tet10_material: vec![0; n],
            tet10: m.tet10,
            ..Mesh::default()
        };
        for (label, f) in [
            ("P2/P0", Tet10Formulation::ElementPressure),
            ("P2/P1", Tet10Formulation::NodalPressure),
            ("composite", Tet10Formulation::Composite),
            ("composite nodal", Tet10Formulation::CompositeNodal),
        ] {
            bench(&format!("block tet10 {label} ({n})"), mesh.clone(), None, f);
        }
    }
}
