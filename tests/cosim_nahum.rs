//! The Nahum impact reproduced by co-simulation on a coarse head (12 mm, 2 ms): the rigid
//! impactor of the `nahum` preset outside the head model, coupled through the FMU facade's
//! force input and impact-site outputs ([`headmodel::cosim::coupling`]), against the
//! in-library impactor contact of the same case on the same mesh.
//!
//! Checks: the coupled run conserves momentum (the impulse delivered equals the
//! impactor's momentum loss and the head's momentum gain, Σ m v over every node, to
//! round-off) at every communication step; the coupled force history converges as the
//! communication step shrinks (0.1 → 0.05 → 0.02 → 0.01 ms: its L1 distance to the finest
//! run falls monotonically, first order); and it stays within the measured modelling gap of
//! the lumped point contact from the library's contact (impulse over the window within
//! 35 %; at this size and window the coupled impulse is 25–29 % higher, because the pad's
//! first contact on a few scalp nodes that yield locally is seen through the patch mean,
//! which hardly moves: docs/cosimulation.md).

use headmodel::cosim::coupling::{CoupledImpact, LumpedPad, RigidImpactor};
use headmodel::cosim::{vr, HeadSimulation};
use headmodel::geom::norm;
use headmodel::scenario::{Case, ScenarioConfig};

const H: f64 = 0.012;
const DT: f64 = 1e-6;
const END: f64 = 2e-3;

#[test]
fn coupled_nahum_conserves_momentum_and_converges_to_the_library_contact() {
    // The library case: the preset at 12 mm with a 1 µs mass-scaling target (a divisor of
    // every communication step below).
    let clock = std::time::Instant::now();
    let mut config = ScenarioConfig::nahum(H);
    config.end_time = END;
    config.mass_scaling_dt = Some(DT);
    let case = Case::prepare(&config).unwrap();
    assert!((case.model.dt() - DT).abs() < 1e-15, "{}", case.model.dt());
    let imp = case.model.config().impactor.clone().unwrap();
    let site = case.impact_site.unwrap();
    // Reference: the contact force evaluated at t_n = n Δt, every step.
    let mut state = case.state.clone();
    let mut scratch = case.model.scratch();
    let steps = (END / DT).round() as usize;
    let mut f_ref = Vec::with_capacity(steps);
    for _ in 0..steps {
        case.model
            .run(&mut state, &mut scratch, 1, |_, _| {})
            .unwrap();
        f_ref.push(norm(state.impactor.unwrap().force));
    }
    let f_max = f_ref.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "library: {} hexahedra, peak force in the window {f_max:.1} N at the end {:.1} N, {:.1} s",
        case.model.mesh().hex.len(),
        f_ref[steps - 1],
        clock.elapsed().as_secs_f64()
    );
    assert!(f_max > 1e3, "the 2 ms window reaches {f_max} N");

    // The lumped law from the same nodes, and a patch covering the rigid-head bound.
    let law = LumpedPad::from_impactor(&imp, &case.mesh.nodes, site).unwrap();
    let est = law
        .rigid_estimate(imp.mass(), case.mass, norm(imp.velocity()), 1e-7)
        .unwrap();
    let radius = law.covering_radius(est.max_approach) + H;
    eprintln!("rigid-head bound {est:?}, patch radius {radius} m");

    let mut sim = HeadSimulation::new("cosim", None);
    sim.set_reals(&[
        (vr::ELEMENT_SIZE, H),
        (vr::MASS_SCALING_TARGET, DT),
        (vr::IMPACT_SITE[0], site[0]),
        (vr::IMPACT_SITE[1], site[1]),
        (vr::IMPACT_SITE[2], site[2]),
        (vr::PATCH_RADIUS, radius),
    ])
    .unwrap();
    sim.setup_experiment(0.0, Some(END)).unwrap();
    sim.enter_initialization_mode().unwrap();
    sim.exit_initialization_mode().unwrap();
    // The same mesh and step as the library case.
    let model = sim.model().unwrap();
    assert_eq!(model.mesh().nodes.len(), case.model.mesh().nodes.len());
    assert_eq!(model.mesh().hex.len(), case.model.mesh().hex.len());
    assert_eq!(model.dt(), case.model.dt());
    assert_eq!(sim.patch().unwrap().2, site);
    let start = sim.get_fmu_state().unwrap();

    // The held force of each coupled run at every solver step, and its impulse.
    let mut held: Vec<Vec<f64>> = Vec::new();
    let steps_list = [1e-4, 5e-5, 2e-5, 1e-5];
    for comm in steps_list {
        sim.set_fmu_state(&start).unwrap();
        let impactor = RigidImpactor {
            mass: imp.mass(),
            position: imp.position(),
            velocity: imp.velocity(),
        };
        let coupled = CoupledImpact::new(law.clone(), impactor, 0.0, comm, END).unwrap();
        let run = coupled.run(&mut sim, |_, _| Ok(())).unwrap();
        assert_eq!(run.samples.len(), (END / comm).round() as usize + 1);
        // Momentum: the impulse, the impactor's loss and the head's gain agree.
        let model = sim.model().unwrap();
        let s = sim.solver_state().unwrap();
        let mut head = [0.0; 3];
        for (v, m) in s.velocity.iter().zip(model.mass()) {
            for c in 0..3 {
                head[c] += m * v[c];
            }
        }
        let i = run.impulse;
        let lost = run.impactor_momentum_lost();
        let scale = norm(i);
        assert!(scale > 1.0, "impulse {i:?} N s");
        for c in 0..3 {
            assert!((lost[c] - i[c]).abs() < 1e-12 * scale, "{lost:?} vs {i:?}");
            assert!((head[c] - i[c]).abs() < 1e-9 * scale, "{head:?} vs {i:?}");
        }
        let mut f = vec![0.0; steps];
        for w in run.samples.windows(2) {
            let a = (w[0].solver_time / DT).round() as usize;
            let b = (w[1].solver_time / DT).round() as usize;
            f[a..b].fill(w[0].force);
        }
        held.push(f);
    }
    // Impulses and L1 distances (N s) over the window.
    let impulse = |f: &[f64]| f.iter().sum::<f64>() * DT;
    let l1 = |f: &[f64], g: &[f64]| f.iter().zip(g).map(|(a, b)| (a - b).abs()).sum::<f64>() * DT;
    let i_lib = impulse(&f_ref);
    let finest = held.last().unwrap().clone();
    let mut to_finest = Vec::new();
    for (comm, f) in steps_list.iter().zip(&held) {
        let (i, d_lib, d_fine) = (impulse(f), l1(f, &f_ref), l1(f, &finest));
        eprintln!(
            "H = {:.3} ms: force at 2 ms {:.1} N (library {:.1} N), impulse {i:.4} N s (library {i_lib:.4}), \
             L1 distance to the library {:.1} %, to H = 0.01 ms {:.2} % of the library impulse",
            comm * 1e3,
            f[steps - 1],
            f_ref[steps - 1],
            100.0 * d_lib / i_lib,
            100.0 * d_fine / i_lib
        );
        to_finest.push(d_fine / i_lib);
        // The modelling gap of the lumped point contact on this coarse head (module doc):
        // the coupled impulse over the first 2 ms is 25–29 % above the library's.
        assert!(
            (i - i_lib).abs() < 0.35 * i_lib,
            "impulse {i} against {i_lib} N s"
        );
    }
    // Convergence in the communication step (first order: the distance to the finest
    // run falls about like H − 0.01 ms).
    for p in to_finest.windows(2) {
        assert!(
            p[1] < p[0],
            "the force history does not converge: {to_finest:?}"
        );
    }
    assert!(to_finest[2] < 0.5 * to_finest[0], "{to_finest:?}");
}
