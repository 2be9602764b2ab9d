//! Selective mass scaling to a target time step: only the elements below the target get
//! mass, the step is the target, the added mass is Σ (ρ' − ρ) V0 by hand, momentum uses the
//! scaled masses, results are thread-count independent, and the report per structure.

mod solver_common;

use std::collections::BTreeMap;

use headmodel::anatomy::StructureTable;
use headmodel::image::LabelVolume;
use headmodel::material::{MaterialLibrary, Solid, SolidMaterial};
use headmodel::mesh::{build_mesh, MeshOptions};
use headmodel::solver::{
    added_mass_per_structure, block, from_mesh, hex8, tet4, MassScaling, Mesh, Model, SolverConfig,
    SolverError, SolverState, TetFormulation, VelocityConstraint,
};
use solver_common::*;

/// Hexahedra (perturbed 5 × 4 × 4 block, materials 0 and the stiff 1 on a few elements)
/// beside nodal-pressure tetrahedra (perturbed 3 × 3 × 3 block, material 2).
fn mixed_mesh() -> (Mesh, Vec<Solid>) {
    let nh = [5, 4, 4];
    let mut nodes = perturbed_block(nh, [0.02, 0.016, 0.016], 0.25, 31);
    let off = nodes.len() as u32;
    nodes.extend(
        perturbed_block([3, 3, 3], [0.012; 3], 0.25, 32)
            .into_iter()
            .map(|p| [p[0] + 0.03, p[1], p[2]]),
    );
    let hex = block::hexahedra(nh);
    let tet: Vec<[u32; 4]> = block::tetrahedra([3, 3, 3])
        .into_iter()
        .map(|t| t.map(|i| i + off))
        .collect();
    // Elements 7, 23 and 50 are 1000× stiffer (√1000 ≈ 32× the wave speed).
    let hex_material = (0..hex.len())
        .map(|e| u32::from([7, 23, 50].contains(&e)))
        .collect();
    let mesh = Mesh {
        nodes,
        hex_material,
        hex,
        tet_material: vec![2; tet.len()],
        tet,
        ..Mesh::default()
    };
    let mats = vec![
        linear(1e6, 0.3, 1000.0),
        linear(1e9, 0.3, 1000.0),
        linear(2e6, 0.3, 1200.0),
    ];
    (mesh, mats)
}

/// Unscaled steps L/c (s) of every element, hexahedra then tetrahedra, with (material,
/// V0, ρ).
fn natural_steps(mesh: &Mesh, mats: &[Solid]) -> Vec<(f64, usize, f64, f64)> {
    let mut out = Vec::new();
    for (e, conn) in mesh.hex.iter().enumerate() {
        let x = conn.map(|n| mesh.nodes[n as usize]);
        let (_, v) = hex8::volume_derivatives(&x);
        let m = mesh.hex_material[e] as usize;
        let c = mats[m].wave_speed();
        out.push((
            hex8::characteristic_length(&x, v) / c,
            m,
            v,
            mats[m].density(),
        ));
    }
    for (e, conn) in mesh.tet.iter().enumerate() {
        let x = conn.map(|n| mesh.nodes[n as usize]);
        let (_, v) = tet4::volume_derivatives(&x);
        let m = mesh.tet_material[e] as usize;
        let c = mats[m].wave_speed();
        out.push((
            tet4::characteristic_length(&x, v) / c,
            m,
            v,
            mats[m].density(),
        ));
    }
    out
}

/// The median of safety × the unscaled element steps (s).
fn median_step(mesh: &Mesh, mats: &[Solid]) -> f64 {
    let s = SolverConfig::default().safety;
    let mut sorted: Vec<f64> = natural_steps(mesh, mats).iter().map(|t| s * t.0).collect();
    sorted.sort_by(f64::total_cmp);
    sorted[sorted.len() / 2]
}

fn config(target: Option<f64>) -> SolverConfig {
    SolverConfig {
        tet: TetFormulation::AverageNodalPressure { alpha: 0.0 },
        mass_scaling: target.map(MassScaling::to_target),
        ..SolverConfig::default()
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn only_the_stiff_elements_get_mass_and_the_step_is_the_target() {
    let (mesh, mats) = mixed_mesh();
    let s = SolverConfig::default().safety;
    let steps = natural_steps(&mesh, &mats);
    // The soft elements' smallest step; the stiff ones are about 32× below it.
    let soft_min = steps
        .iter()
        .filter(|t| t.1 != 1)
        .map(|t| s * t.0)
        .fold(f64::INFINITY, f64::min);
    let stiff_max = steps
        .iter()
        .filter(|t| t.1 == 1)
        .map(|t| s * t.0)
        .fold(0.0, f64::max);
    assert!(stiff_max < 0.1 * soft_min, "{stiff_max} vs {soft_min}");
    let target = 0.8 * soft_min;
    let plain = Model::new(mesh.clone(), mats.clone(), config(None)).unwrap();
    assert!(plain.mass_scaling().is_none());
    assert!(plain.dt() < 0.15 * target);
    let model = Model::new(mesh.clone(), mats.clone(), config(Some(target))).unwrap();
    let r = model.mass_scaling().expect("a report").clone();

    // Hand computation: ρ' = ρ (Δt*/(s Δt_e))² for s Δt_e < Δt*.
    let mut added = 0.0;
    let mut per_mat = [0.0; 3];
    let mut original = 0.0;
    for &(dte, m, v, rho) in &steps {
        original += rho * v;
        if s * dte < target {
            let rho2 = rho * (target / (s * dte)).powi(2);
            added += (rho2 - rho) * v;
            per_mat[m] += (rho2 - rho) * v;
        }
    }
    assert_eq!(r.scaled_hex, 3);
    assert_eq!(r.scaled_tet, 0);
    assert_eq!(r.scaled_elements(), 3);
    assert!(
        rel(r.added_mass, added) < 1e-12,
        "{} vs {added}",
        r.added_mass
    );
    assert!(rel(r.original_mass, original) < 1e-12);
    assert!(rel(r.added_fraction, added / original) < 1e-12);
    assert_eq!(r.added_per_material[0], 0.0);
    assert_eq!(r.added_per_material[2], 0.0);
    assert!(rel(r.added_per_material[1], per_mat[1]) < 1e-12);
    assert!(rel(r.natural_dt, plain.dt()) < 1e-12);
    // Per element: only 7, 23, 50 carry added mass.
    for (e, &dm) in model.hex_added_mass().iter().enumerate() {
        assert_eq!(dm > 0.0, [7, 23, 50].contains(&e), "hex {e}: {dm}");
    }
    assert!(model.tet_added_mass().iter().all(|&dm| dm == 0.0));

    // The step is exactly the target and the scaled stable step matches it.
    assert_eq!(model.dt(), target);
    let zero = vec![[0.0; 3]; mesh.nodes.len()];
    let (stable, _, _) = model.stable_time_step(&zero);
    assert!(
        rel(s * stable, target) < 1e-12,
        "{} vs {target}",
        s * stable
    );

    // Nodal masses: the unscaled ones plus dm/8 at each corner of a scaled hexahedron.
    let mut want = plain.mass().to_vec();
    for (e, &dm) in model.hex_added_mass().iter().enumerate() {
        for &n in &mesh.hex[e] {
            want[n as usize] += dm / 8.0;
        }
    }
    for (n, (&m, &w)) in model.mass().iter().zip(&want).enumerate() {
        assert!(rel(m, w) < 1e-13, "node {n}: {m} vs {w}");
    }
    let total: f64 = model.mass().iter().sum();
    assert!(rel(total, original + added) < 1e-12);
    // 3 stiff elements of 80 hexahedra and 162 tetrahedra at ρ'/ρ > 100: far above 1 %.
    assert!(r.added_fraction > 0.01);
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    assert!(r.warnings[0].contains("above"), "{}", r.warnings[0]);
    // With a higher threshold there is no warning.
    let quiet = SolverConfig {
        mass_scaling: Some(MassScaling {
            target_dt: target,
            warn_above: 10.0,
            variable: true,
        }),
        ..config(None)
    };
    let q = Model::new(mesh, mats, quiet).unwrap();
    assert!(q.mass_scaling().unwrap().warnings.is_empty());
    assert_eq!(q.mass(), model.mass());
}

#[test]
fn small_tetrahedra_are_scaled_too() {
    // One material; the target at the median step: about half the elements get mass.
    let (mut mesh, _) = mixed_mesh();
    mesh.hex_material.fill(0);
    let mats = vec![linear(1e6, 0.3, 1000.0), linear(1e6, 0.3, 1000.0), brain()];
    let s = SolverConfig::default().safety;
    let steps = natural_steps(&mesh, &mats);
    let mut sorted: Vec<f64> = steps.iter().map(|t| s * t.0).collect();
    sorted.sort_by(f64::total_cmp);
    let target = sorted[sorted.len() / 2];
    let model = Model::new(mesh.clone(), mats, config(Some(target))).unwrap();
    let r = model.mass_scaling().unwrap();
    let below = steps.iter().filter(|t| s * t.0 < target).count();
    assert_eq!(r.scaled_elements(), below);
    assert!(r.scaled_tet > 0 && r.scaled_hex + r.scaled_tet < steps.len());
    let added: f64 = steps
        .iter()
        .filter(|t| s * t.0 < target)
        .map(|&(dte, _, v, rho)| rho * ((target / (s * dte)).powi(2) - 1.0) * v)
        .sum();
    assert!(rel(r.added_mass, added) < 1e-12);
    let zero = vec![[0.0; 3]; mesh.nodes.len()];
    assert!(rel(s * model.stable_time_step(&zero).0, target) < 1e-12);
    assert_eq!(model.dt(), target);
}

#[test]
fn no_scaling_when_the_target_is_at_or_below_the_natural_step() {
    let (mesh, mats) = mixed_mesh();
    let plain = Model::new(mesh.clone(), mats.clone(), config(None)).unwrap();
    for f in [1.0, 0.5] {
        let target = f * plain.dt();
        let model = Model::new(mesh.clone(), mats.clone(), config(Some(target))).unwrap();
        let r = model.mass_scaling().unwrap();
        assert_eq!(r.added_mass, 0.0);
        assert_eq!(r.added_fraction, 0.0);
        assert_eq!(r.scaled_elements(), 0);
        assert_eq!(r.max_density_ratio, 1.0);
        assert!(r.warnings.is_empty());
        assert!(r.added_per_material.iter().all(|&m| m == 0.0));
        assert_eq!(model.mass(), plain.mass());
        assert_eq!(model.dt(), target);
        let zero = vec![[0.0; 3]; mesh.nodes.len()];
        assert_eq!(model.stable_time_step(&zero), plain.stable_time_step(&zero));
    }
}

#[test]
fn impulse_equals_momentum_with_the_scaled_mass() {
    let (mesh, mats) = mixed_mesh();
    let plain = Model::new(mesh.clone(), mats.clone(), config(None)).unwrap();
    // The target at the median step: the stiff and about half the soft elements get mass.
    let target = median_step(&mesh, &mats);
    let model = Model::new(mesh.clone(), mats, config(Some(target))).unwrap();
    let r = model.mass_scaling().unwrap();
    assert!(r.scaled_hex > 3 && r.scaled_tet > 0, "{r:?}");
    let dt = model.dt();
    let pulse = 40.0 * dt;
    let load = |t: f64, f: &mut [[f64; 3]]| {
        if t < pulse {
            let a = (std::f64::consts::PI * t / pulse).sin();
            f[0] = [2.0 * a, -a, 0.5 * a];
            f[130] = [0.0, 3.0 * a, 1.0 * a];
        }
    };
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    let mut impulse = [0.0; 3];
    let mut f = vec![[0.0; 3]; mesh.nodes.len()];
    for n in 0..120u64 {
        f.fill([0.0; 3]);
        load(state.time(), &mut f);
        let w = if n == 0 { 0.5 * dt } else { dt };
        for c in 0..3 {
            impulse[c] += w * (f[0][c] + f[130][c]);
        }
        model.run(&mut state, &mut scratch, 1, load).unwrap();
    }
    let mut p = [0.0; 3];
    let mut p_unscaled = [0.0; 3];
    for ((v, m), m0) in state.velocity.iter().zip(model.mass()).zip(plain.mass()) {
        for c in 0..3 {
            p[c] += m * v[c];
            p_unscaled[c] += m0 * v[c];
        }
    }
    let scale = impulse.iter().map(|x| x.abs()).fold(0.0, f64::max);
    for c in 0..3 {
        assert!(
            (p[c] - impulse[c]).abs() < 1e-10 * scale,
            "{p:?} vs {impulse:?}"
        );
    }
    // The unscaled masses do not balance: the scaled elements moved.
    let miss = (0..3)
        .map(|c| (p_unscaled[c] - impulse[c]).abs())
        .fold(0.0, f64::max);
    assert!(miss > 1e-6 * scale, "{p_unscaled:?} vs {impulse:?}");
    let e = state.energies;
    assert!(e.balance_error_percent() < 1e-6, "{e:?}");
}

fn run_in_pool(model: &Model, threads: usize) -> SolverState {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut state = model.initial_state();
        let mut r = Lcg(5);
        for v in &mut state.velocity {
            *v = [0.1 * r.next(), 0.1 * r.next(), 0.1 * r.next()];
        }
        let mut scratch = model.scratch();
        model
            .run(&mut state, &mut scratch, 60, |t, f| {
                f[3] = [1e3 * t, 0.0, 0.0]
            })
            .unwrap();
        state
    })
}

#[test]
fn scaled_runs_are_deterministic_for_1_and_2_threads() {
    // 1000 hexahedra (4 chunks) with a brain material and stiff inclusions.
    let n = [10, 10, 10];
    let hex = block::hexahedra(n);
    let mesh = Mesh {
        nodes: perturbed_block(n, [0.01; 3], 0.2, 41),
        hex_material: (0..hex.len()).map(|e| u32::from(e % 37 == 0)).collect(),
        hex,
        ..Mesh::default()
    };
    let mats = vec![brain(), linear(1e9, 0.3, 2000.0)];
    let plain = Model::new(mesh.clone(), mats.clone(), config(None)).unwrap();
    let a = Model::new(mesh.clone(), mats.clone(), config(Some(3.0 * plain.dt()))).unwrap();
    let b = Model::new(mesh, mats, config(Some(3.0 * plain.dt()))).unwrap();
    assert!(a.mass_scaling().unwrap().scaled_elements() > 0);
    assert_eq!(a.mass(), b.mass());
    assert_eq!(a.mass_scaling(), b.mass_scaling());
    let s1 = run_in_pool(&a, 1);
    let s2 = run_in_pool(&a, 2);
    let s3 = run_in_pool(&b, 2);
    assert_eq!(s1, s2);
    assert_eq!(s2, s3);
    assert!(s1.energies.balance_error_percent() < 1e-6);
}

#[test]
fn bad_parameters_are_named() {
    let (mesh, mats) = mixed_mesh();
    for t in [0.0, -1e-7, f64::NAN, f64::INFINITY] {
        let e = Model::new(mesh.clone(), mats.clone(), config(Some(t))).unwrap_err();
        assert!(
            matches!(&e, SolverError::InvalidInput { .. }) && e.to_string().contains("target_dt"),
            "{e}"
        );
    }
    let c = SolverConfig {
        mass_scaling: Some(MassScaling {
            target_dt: 1e-6,
            warn_above: -0.1,
            variable: true,
        }),
        ..config(None)
    };
    let e = Model::new(mesh.clone(), mats.clone(), c).unwrap_err();
    assert!(e.to_string().contains("warn_above"), "{e}");
    // A given Δt above the scaled stable step is refused.
    let plain = Model::new(mesh.clone(), mats.clone(), config(None)).unwrap();
    let target = 2.0 * plain.dt();
    let c = SolverConfig {
        dt: Some(1.5 * target),
        ..config(Some(target))
    };
    let e = Model::new(mesh.clone(), mats.clone(), c).unwrap_err();
    assert!(matches!(e, SolverError::UnstableTimeStep { .. }), "{e}");
    let c = SolverConfig {
        dt: Some(target),
        ..config(Some(target))
    };
    assert_eq!(Model::new(mesh, mats, c).unwrap().dt(), target);
}

// ------------------------------------------------------------- through from_mesh

const MM: f64 = 1e-3;

/// A 4 × 4 × 6 voxel (1 mm) block in layers along z: white matter (k 0–1), skull table
/// (2), diploë (3), skull table (4), skin (5).
fn head_layers() -> LabelVolume {
    layered_labels(
        4,
        4,
        &[
            "cerebrum_white_matter",
            "cerebrum_white_matter",
            "skull_table",
            "skull_diploe",
            "skull_table",
            "skin",
        ],
    )
}

#[test]
fn added_mass_per_structure_and_material_key_through_from_mesh() {
    let table = StructureTable::default_table();
    let mut o = MeshOptions::with_element_size(MM);
    o.membranes = Some(Vec::new());
    let m = build_mesh(&head_layers(), None, &table, &o).unwrap().0;
    let lib = MaterialLibrary::default();
    let input = from_mesh(&m, &lib, &table).unwrap();
    let keys = input.material_keys.clone();
    let s = SolverConfig::default().safety;
    let steps = natural_steps(&input.mesh, &input.materials);
    // Target between the fastest and slowest materials.
    let (lo, hi) = steps.iter().fold((f64::INFINITY, 0.0f64), |(a, b), t| {
        (a.min(s * t.0), b.max(s * t.0))
    });
    assert!(lo < 0.9 * hi, "{lo} {hi}");
    let target = (lo * hi).sqrt();
    // By hand, per structure (mesher ids) and per material key.
    let mut by_structure: BTreeMap<String, f64> = BTreeMap::new();
    let mut by_key: BTreeMap<String, f64> = BTreeMap::new();
    for (e, &(dte, mat, v, rho)) in steps.iter().enumerate() {
        let key = table.by_id(m.structure[e]).unwrap().key.clone();
        let dm = if s * dte < target {
            rho * ((target / (s * dte)).powi(2) - 1.0) * v
        } else {
            0.0
        };
        *by_structure.entry(key).or_insert(0.0) += dm;
        *by_key.entry(keys[mat].clone()).or_insert(0.0) += dm;
    }
    let (model, _state) = input.into_model(config(Some(target))).unwrap();
    let r = model.mass_scaling().unwrap();
    assert!(r.scaled_elements() > 0 && r.scaled_elements() < steps.len());
    let got_s = added_mass_per_structure(&m, &table, &model).unwrap();
    let got_k = r.added_per_key(&keys).unwrap();
    assert_eq!(
        got_s.keys().collect::<Vec<_>>(),
        by_structure.keys().collect::<Vec<_>>()
    );
    assert_eq!(
        got_k.keys().collect::<Vec<_>>(),
        by_key.keys().collect::<Vec<_>>()
    );
    for (k, &w) in &by_structure {
        let g = got_s[k];
        assert!((g - w).abs() <= 1e-12 * r.added_mass, "{k}: {g} vs {w}");
    }
    for (k, &w) in &by_key {
        let g = got_k[k];
        assert!((g - w).abs() <= 1e-12 * r.added_mass, "{k}: {g} vs {w}");
    }
    let sum: f64 = got_s.values().sum();
    assert!(rel(sum, r.added_mass) < 1e-12);
    // Wrong key count and a model without scaling.
    assert!(r.added_per_key(&keys[1..]).is_err());
    let (plain, _) = from_mesh(&m, &lib, &table)
        .unwrap()
        .into_model(config(None))
        .unwrap();
    assert!(added_mass_per_structure(&m, &table, &plain)
        .unwrap()
        .is_empty());
}

/// Variable mass scaling: the hexahedral block is squeezed along x by its end faces
/// (prescribed velocities ±0.2 m/s) by 8 %. With re-scaling the step stays at the
/// target, the added mass grows (nodal sum = original + reported added mass), the
/// momentum across the squeeze (y, z) is exact (each mass change keeps m v) and the
/// energy balance closes with the removed kinetic energy; the fixed-scaling twin's step
/// falls instead. A snapshot taken halfway and adopted by a freshly built model resumes
/// bit for bit, and a model that has not adopted it refuses it.
#[test]
fn variable_scaling_keeps_the_step_and_the_momentum_as_the_mesh_deforms() {
    let (mesh, mats) = mixed_mesh();
    let s = SolverConfig::default().safety;
    let target = median_step(&mesh, &mats);
    // The end faces x = 0 and x = 0.02 m of the 5 × 4 × 4 hexahedral block move inwards.
    let nh = [5, 4, 4];
    let face = |i: usize| -> Vec<u32> {
        let mut v = Vec::new();
        for k in 0..=nh[2] {
            for j in 0..=nh[1] {
                v.push(block::node_index(nh, i, j, k));
            }
        }
        v
    };
    let speed = 0.2;
    let squeeze = |ms: MassScaling| SolverConfig {
        mass_scaling: Some(ms),
        constraints: vec![
            VelocityConstraint {
                nodes: face(0),
                dofs: [true, false, false],
                velocity: [speed, 0.0, 0.0],
            },
            VelocityConstraint {
                nodes: face(nh[0]),
                dofs: [true, false, false],
                velocity: [-speed, 0.0, 0.0],
            },
        ],
        ..config(None)
    };
    let variable = squeeze(MassScaling::to_target(target));
    let fixed_cfg = squeeze(MassScaling {
        variable: false,
        ..MassScaling::to_target(target)
    });
    let mut model = Model::new(mesh.clone(), mats.clone(), variable.clone()).unwrap();
    let mut fixed = Model::new(mesh.clone(), mats.clone(), fixed_cfg).unwrap();
    let rep0 = model.mass_scaling().unwrap().clone();
    let momentum = |m: &Model, st: &SolverState| -> [f64; 2] {
        let mut p = [0.0; 2];
        for (v, mi) in st.velocity.iter().zip(m.mass()) {
            p[0] += mi * v[1];
            p[1] += mi * v[2];
        }
        p
    };
    let dt = model.dt();
    assert_eq!(dt, target);
    let steps = (0.5 * 0.08 * 0.02 / speed / dt).ceil() as u64;
    let chunk = 5;
    let mut st = model.initial_state();
    let mut sf = fixed.initial_state();
    let (mut sc, mut scf) = (model.scratch(), fixed.scratch());
    let mut half = None;
    let mut pscale: f64 = 0.0;
    while st.step < steps {
        if half.is_none() && st.step >= steps / 2 {
            half = Some(st.clone());
        }
        model.run(&mut st, &mut sc, chunk, |_, _| {}).unwrap();
        fixed.run(&mut sf, &mut scf, chunk, |_, _| {}).unwrap();
        let p = momentum(&model, &st);
        pscale = pscale.max(
            model
                .mass()
                .iter()
                .zip(&st.velocity)
                .map(|(m, v)| m * (v[1].abs() + v[2].abs()))
                .sum(),
        );
        model.update_time_step(&mut st).unwrap();
        fixed.update_time_step(&mut sf).unwrap();
        let q = momentum(&model, &st);
        for c in 0..2 {
            assert!((p[c] - q[c]).abs() <= 1e-13 * pscale, "{p:?} → {q:?}");
        }
        assert_eq!(st.dt, target, "the step stays at the target");
        // Every element is back at (or above) the target, to the re-scaling tolerance.
        let stable = model.stable_time_step(&st.displacement).0;
        assert!(s * stable >= target * (1.0 - 1e-3), "{stable} vs {target}");
    }
    let rep = model.mass_scaling().unwrap();
    println!(
        "squeeze over {} steps: variable Δt {:e} s, added mass {:e} → {:e} kg ({} → {} \
         elements scaled, {} re-scaled, density ratio up to {:.3}), kinetic energy removed \
         {:e} J; fixed Δt {:e} s",
        st.step,
        st.dt,
        rep0.added_mass,
        rep.added_mass,
        rep0.scaled_hex + rep0.scaled_tet,
        rep.scaled_hex + rep.scaled_tet,
        st.rescaled.len(),
        rep.max_density_ratio,
        st.energies.mass_scaling,
        sf.dt
    );
    assert!(st.step > 40, "{} steps", st.step);
    assert!(
        sf.dt < 0.98 * target,
        "the fixed twin's step falls: {}",
        sf.dt
    );
    assert!(rep.added_mass > rep0.added_mass && !st.rescaled.is_empty());
    assert!(rep.scaled_hex > rep0.scaled_hex, "{rep:?}");
    let total: f64 = model.mass().iter().sum();
    assert!(rel(total, rep.original_mass + rep.added_mass) < 1e-12);
    let e = st.energies;
    assert!(e.mass_scaling != 0.0, "{e:?}");
    assert!(e.balance_error_percent() < 1e-6, "{e:?}");
    // Halfway snapshot: a fresh model refuses it until it adopts it, then repeats the run.
    let mut mid = half.unwrap();
    assert!(!mid.rescaled.is_empty(), "re-scaled before halfway");
    let mut again = Model::new(mesh.clone(), mats.clone(), variable).unwrap();
    let mut sa = again.scratch();
    let err = again.step(&mut mid.clone(), &mut sa).unwrap_err();
    assert!(err.to_string().contains("state.rescaled"), "{err}");
    again.adopt_state(&mut mid).unwrap();
    while mid.step < st.step {
        again.run(&mut mid, &mut sa, chunk, |_, _| {}).unwrap();
        again.update_time_step(&mut mid).unwrap();
    }
    assert_eq!(mid.rescaled, st.rescaled);
    assert_eq!(again.mass(), model.mass());
    let (ra, rm) = (again.mass_scaling().unwrap(), model.mass_scaling().unwrap());
    assert!(
        rel(ra.added_mass, rm.added_mass) < 1e-12,
        "{ra:?} vs {rm:?}"
    );
    assert_eq!(
        (ra.scaled_hex, ra.scaled_tet, ra.max_density_ratio),
        (rm.scaled_hex, rm.scaled_tet, rm.max_density_ratio)
    );
    for (a, b) in mid.velocity.iter().zip(&st.velocity) {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
    assert_eq!(mid.energies, st.energies);
    // Back to the start: the set-up masses again.
    let mut fresh = again.initial_state();
    again.adopt_state(&mut fresh).unwrap();
    assert_eq!(again.mass_scaling(), Some(&rep0));
    // A list that does not fit is named.
    let mut bad = st.clone();
    bad.rescaled.push((u32::MAX, 2.0));
    let e = again.adopt_state(&mut bad).unwrap_err();
    assert!(e.to_string().contains("state.rescaled"), "{e}");
}
