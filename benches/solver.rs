//! Element-cycles per second per core of the explicit solver with the brain material
//! (`brain_white`: Ogden-2 + Prony-3) on structured blocks of about 100 000 elements:
//! hexahedra (one-point, stiffness hourglass) and tetrahedra (average nodal pressure), on 1
//! and 2 threads. Prints the breakdown into internal forces (element kernels with the
//! material, nodal-pressure passes and the gather) and the nodal update.
//!
//! Run: `cargo bench --bench solver`. Element-cycles per second per core =
//! elements × steps / wall time / threads. Median of 5 repeats of 10 steps.

use std::time::Instant;

use headmodel::material::{Material, MaterialLibrary};
use headmodel::solver::{block, Mesh, Model, SolverConfig, TetFormulation};

const STEPS: u64 = 10;
const REPEATS: usize = 5;

fn brain() -> headmodel::material::Solid {
    match MaterialLibrary::default().get("brain_white").unwrap() {
        Material::Solid(s) => s.clone(),
        Material::Membrane(_) => unreachable!("brain_white is a solid"),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn bench(name: &str, mesh: Mesh, n_elem: usize) {
    let config = SolverConfig {
        tet: TetFormulation::AverageNodalPressure { alpha: 0.0 },
        check_interval: 1000,
        ..SolverConfig::default()
    };
    let model = Model::new(mesh, vec![brain()], config).unwrap();
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (step_t, force_t) = pool.install(|| {
            let mut state = model.initial_state();
            let mut scratch = model.scratch();
            for (i, v) in state.velocity.iter_mut().enumerate() {
                let s = (i as f64 * 0.37).sin();
                *v = [0.1 * s, -0.05 * s, 0.02];
            }
            model.run(&mut state, &mut scratch, 2, |_, _| {}).unwrap();
            let mut steps = Vec::new();
            let mut forces = Vec::new();
            for _ in 0..REPEATS {
                let t0 = Instant::now();
                model
                    .run(&mut state, &mut scratch, STEPS, |_, _| {})
                    .unwrap();
                steps.push(t0.elapsed().as_secs_f64() / STEPS as f64);
                let t0 = Instant::now();
                for _ in 0..STEPS {
                    model.internal_forces(&mut state, &mut scratch).unwrap();
                }
                forces.push(t0.elapsed().as_secs_f64() / STEPS as f64);
            }
            (median(steps), median(forces))
        });
        let rate = n_elem as f64 / step_t / threads as f64;
        println!(
            "{name:<28} threads {threads}: {:>7.3} M element-cycles/s/core | step {:>8.2} ms \
             (internal forces {:>8.2} ms, nodal update {:>6.2} ms)",
            rate / 1e6,
            step_t * 1e3,
            force_t * 1e3,
            (step_t - force_t).max(0.0) * 1e3
        );
    }
}

fn main() {
    let nh = [46, 46, 46];
    let hex = block::hexahedra(nh);
    let n = hex.len();
    bench(
        &format!("hex8 brain_white ({n})"),
        Mesh {
            nodes: block::nodes(nh, [0.046; 3]),
            hex_material: vec![0; n],
            hex,
            ..Mesh::default()
        },
        n,
    );
    let nt = [25, 25, 26];
    let tet = block::tetrahedra(nt);
    let n = tet.len();
    bench(
        &format!("tet4 ANP brain_white ({n})"),
        Mesh {
            nodes: block::nodes(nt, [0.025, 0.025, 0.026]),
            tet_material: vec![0; n],
            tet,
            ..Mesh::default()
        },
        n,
    );
}
