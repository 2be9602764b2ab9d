//! Nanoseconds per stress update for every model of the material library.
//!
//! Run: `cargo bench --bench material`. Each model updates the stress of one material point
//! for a cycle of 64 different deformation gradients (moderate finite strains with
//! rotation), 200 000 updates per repeat, 9 repeats; the median is printed. Single thread.
//! Membranes use 20 000 updates per repeat.

use std::hint::black_box;
use std::time::Instant;

use headmodel::material::{
    Material, MaterialLibrary, MembraneMaterial, PointState, Solid, SolidMaterial,
};
use nalgebra::{Matrix2, Matrix3, Rotation3};

const UPDATES: usize = 200_000;
const REPEATS: usize = 9;

fn deformations() -> Vec<Matrix3<f64>> {
    (0..64)
        .map(|k| {
            let t = k as f64 / 64.0;
            let r = Rotation3::from_euler_angles(0.3 * t, -0.2 * t, 0.5 * t).into_inner();
            let u = Matrix3::new(
                1.0 + 0.05 * (6.0 * t).sin(),
                0.02 * t,
                0.01,
                0.02 * t,
                1.0 - 0.03 * (4.0 * t).cos(),
                0.015 * t,
                0.01,
                0.015 * t,
                1.0 + 0.01 * t,
            );
            r * u
        })
        .collect()
}

/// (median, minimum) of the repeats.
fn median(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    (v[v.len() / 2], v[0])
}

fn bench_solid<M: SolidMaterial>(m: &M, fs: &[Matrix3<f64>]) -> (f64, f64) {
    let step = m.step_factors(1e-6);
    let l = Matrix3::new(10.0, 1.0, 0.0, 0.0, -5.0, 0.0, 0.0, 2.0, -5.0);
    let mut state = PointState::default();
    let mut times = Vec::with_capacity(REPEATS);
    let mut acc = 0.0;
    for _ in 0..REPEATS {
        let t0 = Instant::now();
        for i in 0..UPDATES {
            let f = &fs[i & 63];
            let s = m.cauchy_stress(black_box(f), &l, &step, &mut state);
            acc += s[(0, 1)];
        }
        times.push(t0.elapsed().as_secs_f64() * 1e9 / UPDATES as f64);
    }
    black_box(acc);
    median(times)
}

fn bench_membrane<M: MembraneMaterial>(m: &M) -> (f64, f64) {
    let fs: Vec<Matrix2<f64>> = (0..64)
        .map(|k| {
            let t = k as f64 / 64.0;
            Matrix2::new(1.0 + 0.04 * t, 0.02 * t, 0.01, 1.0 - 0.01 * t)
        })
        .collect();
    let n = UPDATES / 10;
    let mut times = Vec::with_capacity(REPEATS);
    let mut acc = 0.0;
    for _ in 0..REPEATS {
        let t0 = Instant::now();
        for i in 0..n {
            if let Ok(r) = m.membrane_stress(black_box(&fs[i & 63])) {
                acc += r.stress[(0, 1)];
            }
        }
        times.push(t0.elapsed().as_secs_f64() * 1e9 / n as f64);
    }
    black_box(acc);
    median(times)
}

fn main() {
    let lib = MaterialLibrary::builtin().expect("embedded library");
    let fs = deformations();
    println!("material bench: ns per stress update (median of {REPEATS} repeats, 1 thread)");
    println!(
        "{:<18} {:<34} {:>10} {:>10}",
        "key", "model", "median", "min"
    );
    for key in lib.keys() {
        let m = lib.get(key).expect("key from keys()");
        let (label, ns) = match m {
            Material::Solid(s) => match s {
                Solid::Ogden(x) => (
                    format!("ogden-{} + prony-{}", x.base().mu().len(), x.prony().len()),
                    bench_solid(x, &fs),
                ),
                Solid::NeoHookean(x) => (
                    format!("neo-hookean + prony-{}", x.prony().len()),
                    bench_solid(x, &fs),
                ),
                Solid::LinearElastic(x) => (
                    format!("linear elastic + prony-{}", x.prony().len()),
                    bench_solid(x, &fs),
                ),
                Solid::TransverselyIsotropic(x) => (
                    format!("transv. isotropic + prony-{}", x.prony().len()),
                    bench_solid(x, &fs),
                ),
                Solid::IdealGas(x) => ("ideal gas + viscosity".to_string(), bench_solid(x, &fs)),
            },
            Material::Membrane(mm) => ("membrane (plane stress)".to_string(), bench_membrane(mm)),
        };
        println!("{key:<18} {label:<34} {:>10.1} {:>10.1}", ns.0, ns.1);
    }
    // The same brain model through the enum (one match per update).
    if let Ok(Material::Solid(s)) = lib.get("brain_grey") {
        let (med, min) = bench_solid(s, &fs);
        println!(
            "{:<18} {:<34} {med:>10.1} {min:>10.1}",
            "brain_grey", "(via enum Solid dispatch)"
        );
    }
    components();
}

/// Timings of the building blocks (one repeat each), for orientation.
fn components() {
    println!("components (ns per call):");
    use headmodel::material::tensor::sym_eigen3;
    use headmodel::material::viscoelastic::ElasticBase;
    let fs = deformations();
    let cs: Vec<Matrix3<f64>> = fs.iter().map(|f| f.transpose() * f).collect();
    let mut acc = 0.0;
    let t0 = Instant::now();
    for i in 0..UPDATES {
        let (w, v) = sym_eigen3(black_box(&cs[i & 63]));
        acc += w[0] + v[(0, 1)];
    }
    println!(
        "  sym_eigen3 (robust, eigenvectors) {:.1}",
        t0.elapsed().as_secs_f64() * 1e9 / UPDATES as f64
    );
    let t0 = Instant::now();
    for i in 0..UPDATES {
        let e = black_box(&cs[i & 63]).symmetric_eigen();
        acc += e.eigenvalues[0];
    }
    println!(
        "  nalgebra symmetric_eigen          {:.1}",
        t0.elapsed().as_secs_f64() * 1e9 / UPDATES as f64
    );
    let t0 = Instant::now();
    for i in 0..UPDATES {
        let x = black_box(1.0 + (i & 63) as f64 * 1e-3);
        acc += (x * 5.67).exp() + x.ln();
    }
    println!(
        "  exp + ln                           {:.1}",
        t0.elapsed().as_secs_f64() * 1e9 / UPDATES as f64
    );
    let lib = MaterialLibrary::builtin().expect("embedded library");
    if let Ok(Material::Solid(Solid::Ogden(o))) = lib.get("brain_grey") {
        let t0 = Instant::now();
        for i in 0..UPDATES {
            let s = o.base().pk2_split(black_box(&fs[i & 63]), &[0.0, 0.0, 1.0]);
            acc += s.relaxed[(0, 1)];
        }
        println!(
            "  Ogden-2 pk2_split (no Prony)       {:.1}",
            t0.elapsed().as_secs_f64() * 1e9 / UPDATES as f64
        );
    }
    black_box(acc);
}
