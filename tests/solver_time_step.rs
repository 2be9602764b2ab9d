//! Changing the time step during a run (constant-Δt segments): the variable-step leapfrog
//! keeps a uniformly accelerated body exact, the time is t_seg + k Δt with integer k, the
//! energy balance closes, a snapshot across a change resumes bit-identically, and the step
//! recomputed from the deformed mesh falls when an element is crushed.

mod solver_common;

use headmodel::solver::{block, Mesh, Model, SolverConfig, SolverError, SolverState};
use solver_common::*;

fn block_model() -> Model {
    let n = [3, 2, 2];
    let hex = block::hexahedra(n);
    let mesh = Mesh {
        nodes: block::nodes(n, [0.03, 0.02, 0.02]),
        hex_material: vec![0; hex.len()],
        hex,
        ..Mesh::default()
    };
    Model::new(
        mesh,
        vec![linear(1e6, 0.3, 1000.0)],
        SolverConfig::default(),
    )
    .unwrap()
}

/// Uniform body force f_I = m_I a on a free block: rigid motion u = ½ a t², which the
/// leapfrog reproduces exactly, also across step changes.
#[test]
fn segments_keep_uniform_acceleration_exact_and_time_counted() {
    let mut model = block_model();
    let mass = model.mass().to_vec();
    let a = [2.0, -1.0, 0.5];
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    let dt0 = model.dt();
    let load = |_t: f64, f: &mut [[f64; 3]]| {
        for (fi, m) in f.iter_mut().zip(&mass) {
            *fi = a.map(|c| m * c);
        }
    };
    let mut t_expect = 0.0;
    for (k, (factor, steps)) in [(1.0, 40u64), (0.37, 55), (0.8, 30)].iter().enumerate() {
        if k > 0 {
            model.set_time_step(factor * dt0, &mut state).unwrap();
            assert_eq!(state.segment_start, state.step);
            assert_eq!(state.t0, t_expect);
        }
        model.run(&mut state, &mut scratch, *steps, load).unwrap();
        // Time: the segment start plus an integer count of the segment's step.
        t_expect += *steps as f64 * (factor * dt0);
        assert!(
            (state.time() - t_expect).abs() < 1e-15,
            "{} vs {t_expect}",
            state.time()
        );
        let t = state.time();
        let th = t - 0.5 * state.dt; // the velocity is at the last half step
        for (u, v) in state.displacement.iter().zip(&state.velocity) {
            for c in 0..3 {
                let ue = 0.5 * a[c] * t * t;
                assert!(
                    (u[c] - ue).abs() < 1e-11 * ue.abs().max(1e-12),
                    "{u:?} vs {ue}"
                );
                assert!(
                    (v[c] - a[c] * th).abs() < 1e-11 * (a[c] * th).abs(),
                    "{v:?}"
                );
            }
        }
    }
    assert!(state.energies.balance_error_percent() < 1e-9);
}

#[test]
fn snapshot_across_a_step_change_resumes_bit_identically() {
    let mut model = block_model();
    let mut state = model.initial_state();
    let mut r = Lcg(5);
    for v in &mut state.velocity {
        *v = [r.next(), r.next(), r.next()].map(|c| 0.01 * c);
    }
    let mut scratch = model.scratch();
    model.run(&mut state, &mut scratch, 30, |_, _| {}).unwrap();
    model.set_time_step(0.5 * model.dt(), &mut state).unwrap();
    model.run(&mut state, &mut scratch, 10, |_, _| {}).unwrap();
    let json = serde_json::to_string(&state).unwrap();
    let mut restored: SolverState = serde_json::from_str(&json).unwrap();
    // A model rebuilt from the configuration has the original step: align it.
    let mut fresh = block_model();
    let mut s2 = fresh.scratch();
    assert!(fresh.run(&mut restored, &mut s2, 1, |_, _| {}).is_err());
    let mut restored: SolverState = serde_json::from_str(&json).unwrap();
    fresh.set_time_step(restored.dt, &mut restored).unwrap();
    assert_eq!(restored, state);
    model.run(&mut state, &mut scratch, 50, |_, _| {}).unwrap();
    fresh.run(&mut restored, &mut s2, 50, |_, _| {}).unwrap();
    assert_eq!(restored, state);
    assert!(state.energies.balance_error_percent() < 1e-9);
}

#[test]
fn recomputed_step_falls_when_an_element_is_crushed() {
    let mut model = block_model();
    let mut state = model.initial_state();
    let dt0 = model.dt();
    // Undeformed: nothing changes.
    assert_eq!(model.update_time_step(&mut state).unwrap(), dt0);
    assert_eq!(state.segment_start, 0);
    // Squeeze the top layer to a third of its height.
    for (u, x) in state.displacement.iter_mut().zip(&model.mesh().nodes) {
        if x[2] > 0.015 {
            u[2] = -(x[2] - 0.01) * (2.0 / 3.0);
        }
    }
    let (stable, _, _) = model.stable_time_step(&state.displacement);
    let dt = model.update_time_step(&mut state).unwrap();
    assert!(dt < 0.6 * dt0, "{dt} vs {dt0}");
    assert_eq!(dt, model.config().safety * stable);
    assert_eq!(model.dt(), dt);
    // Too large or bad steps are refused.
    assert!(matches!(
        model.set_time_step(2.0 * stable, &mut state),
        Err(SolverError::UnstableTimeStep { .. })
    ));
    assert!(model.set_time_step(-1.0, &mut state).is_err());
}
