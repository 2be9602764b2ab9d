//! Rigid impactor with a pad (src/solver/contact.rs) against analytic spring–mass answers:
//! contact duration and peak force, momentum and energy conservation, snapshot and resume,
//! thread-count determinism; and the motion-aware load hook `Model::run_with`.

mod solver_common;

use headmodel::solver::loads::exterior_facets;
use headmodel::solver::{
    block, Impactor, ImpactorFace, Mesh, Model, PadLaw, SolverConfig, SolverState,
    VelocityConstraint,
};
use solver_common::*;

/// A block of `n` cells spanning `size` (m) of one material.
fn block_mesh(n: [usize; 3], size: [f64; 3]) -> Mesh {
    let hex = block::hexahedra(n);
    Mesh {
        nodes: block::nodes(n, size),
        hex_material: vec![0; hex.len()],
        hex,
        ..Mesh::default()
    }
}

/// A flat impactor of `mass` moving down (−z) at `speed` onto the top face of `mesh`,
/// touching it at t = 0.
fn flat_impactor(mesh: &Mesh, mass: f64, speed: f64, pad: PadLaw) -> Impactor {
    let facets = exterior_facets(mesh);
    Impactor::touching(
        mass,
        speed,
        [0.0, 0.0, -1.0],
        [0.0; 3],
        None,
        pad,
        &mesh.nodes,
        &facets,
    )
    .unwrap()
}

/// Per step: (t_n, contact force z on the body).
fn run_record(model: &Model, state: &mut SolverState, steps: u64) -> Vec<(f64, f64)> {
    let mut scratch = model.scratch();
    let mut out = Vec::new();
    for _ in 0..steps {
        let t = state.time();
        model.step(state, &mut scratch).unwrap();
        out.push((t, state.impactor.unwrap().force[2]));
    }
    model.check(state, &scratch).unwrap();
    out
}

/// (peak |F|, contact duration = time from the last zero before the contact to the first
/// zero after it).
fn pulse(history: &[(f64, f64)]) -> (f64, f64) {
    let peak = history.iter().map(|h| h.1.abs()).fold(0.0, f64::max);
    let first = history.iter().position(|h| h.1 != 0.0).unwrap();
    let last = history.iter().rposition(|h| h.1 != 0.0).unwrap();
    assert!(last + 1 < history.len(), "contact did not end");
    (peak, history[last + 1].0 - history[first - 1].0)
}

fn total_momentum(model: &Model, state: &SolverState) -> [f64; 3] {
    let imp = state.impactor.unwrap();
    let mm = model.config().impactor.as_ref().unwrap().mass();
    let mut p = imp.velocity.map(|c| mm * c);
    for (v, m) in state.velocity.iter().zip(model.mass()) {
        for (pc, vc) in p.iter_mut().zip(v) {
            *pc += m * vc;
        }
    }
    p
}

/// A linear pad on a fixed block: the impactor is a mass on a spring k = E A / h (A the top
/// area): contact for π sqrt(M/k), peak force v0 sqrt(k M), rebound at −v0, and the pad
/// gives all its energy back.
#[test]
fn linear_pad_on_a_fixed_block_is_a_spring_mass_oscillator() {
    let mesh = block_mesh([2, 2, 1], [0.02, 0.02, 0.01]);
    let all: Vec<u32> = (0..mesh.nodes.len() as u32).collect();
    let (e_pad, h_pad, mass, v0) = (1e5, 0.01, 1.0, 1.0);
    let imp = flat_impactor(&mesh, mass, v0, PadLaw::linear(e_pad, h_pad));
    assert_eq!(imp.position()[2], 0.01);
    let config = SolverConfig {
        constraints: vec![VelocityConstraint::fixed(all)],
        impactor: Some(imp),
        ..SolverConfig::default()
    };
    let model = Model::new(mesh, vec![linear(1e7, 0.3, 1000.0)], config).unwrap();
    let k = e_pad * 0.02 * 0.02 / h_pad;
    let omega = (k / mass).sqrt();
    let duration = std::f64::consts::PI / omega;
    let steps = (1.2 * duration / model.dt()) as u64;
    assert!(steps > 1000, "{steps} steps resolve the contact");
    let mut state = model.initial_state();
    let h = run_record(&model, &mut state, steps);
    let (peak, dur) = pulse(&h);
    let peak_exact = v0 * (k * mass).sqrt();
    assert!(
        (peak / peak_exact - 1.0).abs() < 1e-3,
        "peak {peak} N vs {peak_exact} N"
    );
    // The duration is resolved to one step (the zero crossings fall between steps).
    assert!(
        (dur - duration).abs() <= 2.0 * model.dt(),
        "duration {dur} s vs {duration} s (dt {})",
        model.dt()
    );
    let ist = state.impactor.unwrap();
    assert!(
        (ist.velocity[2] - v0).abs() < 2e-3 * v0,
        "rebound {:?} m/s",
        ist.velocity
    );
    assert_eq!(ist.force, [0.0; 3]);
    let e = state.energies;
    let k0 = 0.5 * mass * v0 * v0;
    assert_eq!(e.initial_impactor_kinetic, k0);
    assert!(e.pad_work.abs() < 2e-3 * k0, "pad work {} J", e.pad_work);
    assert_eq!(e.pad_stored, 0.0);
    assert!(e.balance_error_percent() < 1e-9, "{e:?}");
    // The fixed block does not move and takes the whole force as a reaction.
    assert!(state.displacement.iter().all(|u| *u == [0.0; 3]));
}

/// A light stiff free block struck by an impactor of the same mass: the contact is the
/// two-mass oscillator with the reduced mass μ = M m/(M + m): duration π sqrt(μ/k), peak
/// v0 sqrt(k μ); total momentum is conserved to round-off and the velocities are exchanged
/// (equal masses, elastic pad).
#[test]
fn free_body_two_mass_contact_conserves_momentum_and_energy() {
    let mesh = block_mesh([2, 2, 1], [0.02, 0.02, 0.01]);
    let m_body = 1000.0 * 0.02 * 0.02 * 0.01;
    let (e_pad, h_pad, v0) = (1e5, 0.01, 1.0);
    let mass = m_body;
    let imp = flat_impactor(&mesh, mass, v0, PadLaw::linear(e_pad, h_pad));
    let config = SolverConfig {
        impactor: Some(imp),
        check_interval: 10,
        ..SolverConfig::default()
    };
    let model = Model::new(mesh, vec![linear(1e9, 0.3, 1000.0)], config).unwrap();
    let k = e_pad * 0.02 * 0.02 / h_pad;
    let mu = mass * m_body / (mass + m_body);
    let duration = std::f64::consts::PI * (mu / k).sqrt();
    let steps = (1.3 * duration / model.dt()) as u64;
    assert!(steps > 300, "{steps} steps");
    let mut state = model.initial_state();
    let p0 = total_momentum(&model, &state);
    let mut scratch = model.scratch();
    let mut h = Vec::new();
    for _ in 0..steps {
        let t = state.time();
        model.step(&mut state, &mut scratch).unwrap();
        h.push((t, state.impactor.unwrap().force[2]));
        let p = total_momentum(&model, &state);
        for c in 0..3 {
            assert!(
                (p[c] - p0[c]).abs() <= 1e-13 * mass * v0,
                "momentum {p:?} vs {p0:?}"
            );
        }
    }
    let (peak, dur) = pulse(&h);
    let peak_exact = v0 * (k * mu).sqrt();
    assert!(
        (peak / peak_exact - 1.0).abs() < 0.01,
        "peak {peak} N vs {peak_exact} N"
    );
    assert!(
        (dur / duration - 1.0).abs() < 0.02,
        "duration {dur} s vs {duration} s"
    );
    // Equal masses, elastic contact: the impactor stops and the block moves on at v0.
    let ist = state.impactor.unwrap();
    assert!(ist.velocity[2].abs() < 0.03 * v0, "{:?}", ist.velocity);
    let vz: f64 = state
        .velocity
        .iter()
        .zip(model.mass())
        .map(|(v, m)| m * v[2])
        .sum::<f64>()
        / m_body;
    assert!((vz + v0).abs() < 0.03 * v0, "block {vz} m/s");
    let e = state.energies;
    assert!(e.balance_error_percent() < 1e-9, "{e:?}");
    assert!(
        e.pad_work.abs() < 0.01 * e.initial_impactor_kinetic,
        "{e:?}"
    );
    assert!(e.kinetic > 0.9 * e.initial_impactor_kinetic, "{e:?}");
}

/// A damped (Hunt–Crossley) nonlinear pad dissipates: the pad work stays positive, the
/// rebound is slower than the approach, and the energy account (with the impactor's
/// kinetic energy and the pad's work) still closes.
#[test]
fn damped_pad_dissipates_and_the_balance_closes() {
    let mesh = block_mesh([2, 2, 1], [0.02, 0.02, 0.01]);
    let m_body = 1000.0 * 0.02 * 0.02 * 0.01;
    let pad = PadLaw {
        modulus: 1e5,
        thickness: 0.01,
        exponent: 1.5,
        damping: 0.5,
    };
    let imp = flat_impactor(&mesh, m_body, 2.0, pad);
    let config = SolverConfig {
        impactor: Some(imp),
        ..SolverConfig::default()
    };
    let model = Model::new(mesh, vec![linear(1e9, 0.3, 1000.0)], config).unwrap();
    let mut state = model.initial_state();
    let h = run_record(&model, &mut state, 4000);
    let e = state.energies;
    let ist = state.impactor.unwrap();
    assert!(h.iter().all(|x| x.1 <= 0.0), "the pad only pushes");
    assert_eq!(ist.force, [0.0; 3], "contact over");
    assert!(e.balance_error_percent() < 1e-9, "{e:?}");
    assert!(
        e.pad_dissipated() > 0.05 * e.initial_impactor_kinetic,
        "{e:?}"
    );
    assert!(e.pad_work > 0.0 && e.pad_stored == 0.0);
    // Relative separation speed below the approach speed (restitution < 1).
    let vz: f64 = state
        .velocity
        .iter()
        .zip(model.mass())
        .map(|(v, m)| m * v[2])
        .sum::<f64>()
        / m_body;
    let sep = ist.velocity[2] - vz;
    assert!(sep > 0.0 && sep < 0.95 * 2.0, "separation {sep} m/s");
}

/// A brain block struck by a spherical impactor: mid-contact, the serde snapshot (JSON)
/// restores the state exactly and the resumed run matches the continuous one bit for
/// bit; 1 and 2 threads give identical states.
#[test]
fn sphere_impact_snapshot_and_threads_are_bit_identical() {
    let n = [16, 16, 8];
    let mesh = block_mesh(n, [0.032, 0.032, 0.016]);
    let facets = exterior_facets(&mesh);
    let pad = PadLaw {
        modulus: 2e4,
        thickness: 0.01,
        exponent: 1.0,
        damping: 0.3,
    };
    let imp = Impactor::touching(
        0.2,
        3.0,
        [0.0, 0.0, -1.0],
        [0.016, 0.015, 0.016],
        Some(0.02),
        pad,
        &mesh.nodes,
        &facets,
    )
    .unwrap();
    assert_eq!(imp.face(), ImpactorFace::Sphere { radius: 0.02 });
    let config = SolverConfig {
        impactor: Some(imp),
        check_interval: 25,
        ..SolverConfig::default()
    };
    let model = Model::new(mesh, vec![brain()], config).unwrap();
    let run = |state: &mut SolverState, steps: u64| {
        let mut scratch = model.scratch();
        model.run(state, &mut scratch, steps, |_, _| {}).unwrap();
    };
    let mut a = model.initial_state();
    run(&mut a, 150);
    let mid = a.impactor.unwrap();
    assert!(mid.contact_nodes > 4, "in contact: {mid:?}");
    let json = serde_json::to_string(&a).unwrap();
    let mut b: SolverState = serde_json::from_str(&json).unwrap();
    assert_eq!(a, b);
    run(&mut a, 100);
    run(&mut b, 100);
    assert_eq!(a, b, "resumed run differs");
    let one = in_pool(1, || {
        let mut s = model.initial_state();
        run(&mut s, 250);
        s
    });
    let two = in_pool(2, || {
        let mut s = model.initial_state();
        run(&mut s, 250);
        s
    });
    assert_eq!(one, two, "1 and 2 threads differ");
    assert_eq!(one, a, "continuous run differs from the pooled one");
    let p0 = 0.2 * 3.0;
    let p = total_momentum(&model, &one);
    assert!((p[2] + p0).abs() < 1e-12 * p0, "{p:?}");
    assert!(p[0].abs() < 1e-12 * p0 && p[1].abs() < 1e-12 * p0, "{p:?}");
    assert!(one.energies.balance_error_percent() < 1e-9);
}

/// `run_with` hands the load the displacements and velocities: a spring to ground
/// f_I = −m_I ω² u_I on every node of a free block moving at v0 gives the rigid
/// oscillation u = (v0/ω) sin ωt.
#[test]
fn run_with_sees_the_motion() {
    let mesh = block_mesh([3, 3, 3], [0.03; 3]);
    let model = Model::new(
        mesh,
        vec![linear(1e6, 0.3, 1000.0)],
        SolverConfig::default(),
    )
    .unwrap();
    let mass = model.mass().to_vec();
    let omega = 2.0 * std::f64::consts::PI * 5.0; // 5 Hz
    let v0 = 0.1;
    let mut state = model.initial_state();
    for v in &mut state.velocity {
        *v = [v0, 0.0, 0.0];
    }
    let mut scratch = model.scratch();
    let quarter = 0.25 / 5.0;
    let steps = (quarter / model.dt()).round() as u64;
    model
        .run_with(&mut state, &mut scratch, steps, |_t, u, _v, f| {
            for (i, fi) in f.iter_mut().enumerate() {
                for c in 0..3 {
                    fi[c] = -mass[i] * omega * omega * u[i][c];
                }
            }
        })
        .unwrap();
    let t = state.time();
    let exact = v0 / omega * (omega * t).sin();
    for u in &state.displacement {
        assert!((u[0] - exact).abs() < 1e-3 * exact, "{} vs {exact}", u[0]);
        assert!(u[1].abs() < 1e-12 && u[2].abs() < 1e-12);
    }
}

/// `with_impactor` adds the impactor to a built model and its state: the run is the same
/// as with the impactor in the configuration from the start.
#[test]
fn with_impactor_equals_the_configured_impactor() {
    let mesh = block_mesh([3, 3, 2], [0.03, 0.03, 0.02]);
    let imp = flat_impactor(&mesh, 0.05, 1.0, PadLaw::linear(1e5, 0.01));
    let mat = linear(1e6, 0.3, 1000.0);
    let a_model = Model::new(
        mesh.clone(),
        vec![mat.clone()],
        SolverConfig {
            impactor: Some(imp.clone()),
            ..SolverConfig::default()
        },
    )
    .unwrap();
    let mut a = a_model.initial_state();
    let plain = Model::new(mesh, vec![mat], SolverConfig::default()).unwrap();
    let mut b = plain.initial_state();
    assert!(b.impactor.is_none());
    let b_model = plain.with_impactor(imp.clone(), &mut b).unwrap();
    assert_eq!(a, b);
    for (m, s) in [(&a_model, &mut a), (&b_model, &mut b)] {
        let mut scratch = m.scratch();
        m.run(s, &mut scratch, 200, |_, _| {}).unwrap();
    }
    assert_eq!(a, b);
    // The impactor did hit the block (its velocity changed).
    assert_ne!(a.impactor.unwrap().velocity, imp.velocity());
    // Not after the first step.
    assert!(b_model.clone().with_impactor(imp, &mut b).is_err());
}
