//! Helpers shared by the solver integration tests.
#![allow(dead_code)]

use headmodel::material::linear::LinearElastic;
use headmodel::material::neo_hookean::NeoHookean;
use headmodel::material::viscoelastic::Viscoelastic;
use headmodel::material::{Material, MaterialLibrary, PronySeries, Solid};
use headmodel::solver::block;

/// Linear elastic (St Venant–Kirchhoff) solid, E (Pa), ν, ρ (kg/m³).
pub fn linear(young: f64, poisson: f64, density: f64) -> Solid {
    Solid::LinearElastic(Viscoelastic::new(
        LinearElastic::new("test", young, poisson, density).unwrap(),
        PronySeries::default(),
    ))
}

/// Linear elastic solid from K and G (Pa).
pub fn linear_kg(bulk: f64, shear: f64, density: f64) -> Solid {
    let young = 9.0 * bulk * shear / (3.0 * bulk + shear);
    let poisson = (3.0 * bulk - 2.0 * shear) / (2.0 * (3.0 * bulk + shear));
    linear(young, poisson, density)
}

/// Neo-Hookean base and its solid.
pub fn neo(c10: f64, d1: f64, density: f64) -> (NeoHookean, Solid) {
    let b = NeoHookean::new("test", c10, d1, density).unwrap();
    (
        b.clone(),
        Solid::NeoHookean(Viscoelastic::new(b, PronySeries::default())),
    )
}

/// The library's brain white matter (Ogden-2 + Prony-3).
pub fn brain() -> Solid {
    match MaterialLibrary::default().get("brain_white").unwrap() {
        Material::Solid(s) => s.clone(),
        Material::Membrane(_) => panic!("brain_white is a solid"),
    }
}

/// Deterministic pseudo-random numbers in [−1, 1) (64-bit LCG).
pub struct Lcg(pub u64);
impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// Block nodes with the interior grid points moved randomly by up to `amount` × the cell
/// size (boundary nodes stay, so the outline is the box).
pub fn perturbed_block(n: [usize; 3], size: [f64; 3], amount: f64, seed: u64) -> Vec<[f64; 3]> {
    let mut x = block::nodes(n, size);
    let mut r = Lcg(seed);
    for k in 1..n[2] {
        for j in 1..n[1] {
            for i in 1..n[0] {
                let id = block::node_index(n, i, j, k) as usize;
                for c in 0..3 {
                    x[id][c] += amount * size[c] / n[c] as f64 * r.next();
                }
            }
        }
    }
    x
}

/// Interior node indices of a block.
pub fn interior(n: [usize; 3]) -> Vec<usize> {
    let mut out = Vec::new();
    for k in 1..n[2] {
        for j in 1..n[1] {
            for i in 1..n[0] {
                out.push(block::node_index(n, i, j, k) as usize);
            }
        }
    }
    out
}

/// Runs `f` on a rayon pool of `threads` threads.
pub fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// An `nx × ny × layers.len()` voxel (1 mm) label volume whose z-layer k is structure
/// `layers[k]` of the shipped table (head layers for the mesh → solver tests).
pub fn layered_labels(nx: usize, ny: usize, layers: &[&str]) -> headmodel::image::LabelVolume {
    use headmodel::image::{axis_aligned_affine, Volume};
    let t = headmodel::anatomy::StructureTable::default_table();
    let dims = [nx, ny, layers.len()];
    let mut v = Volume::new(dims, axis_aligned_affine([1e-3; 3], [0.0; 3]), 0u8).unwrap();
    for (k, layer) in layers.iter().enumerate() {
        let id = t.id(layer).unwrap();
        for j in 0..ny {
            for i in 0..nx {
                v.set(i, j, k, id);
            }
        }
    }
    v
}
