//! Bulk viscosity (linear + quadratic, compression only) on a 1-D shock: a piston drives
//! a laterally confined bar at constant speed, the front carries the jump σ = −ρ c v_p.
//! Without bulk viscosity the central-difference front overshoots; the viscosity damps the
//! overshoot, dissipates energy (reported, and the balance closes), and does nothing in
//! expansion.

mod solver_common;

use headmodel::solver::{
    block, BulkViscosity, Mesh, Model, SolverConfig, SolverState, VelocityConstraint,
};
use solver_common::*;

const N: usize = 60;
const H: f64 = 1e-3;

/// The bar, its wave speed and a run of `steps` with the piston at speed `vp` (m/s, > 0
/// compresses): (peak compressive stress over time and elements / (ρ c |v_p|), state).
fn shock(bv: Option<BulkViscosity>, vp: f64, frac: f64) -> (f64, SolverState, f64) {
    let n = [1, 1, N];
    let hex = block::hexahedra(n);
    let mesh = Mesh {
        nodes: block::nodes(n, [H, H, N as f64 * H]),
        hex_material: vec![0; hex.len()],
        hex,
        ..Mesh::default()
    };
    let all: Vec<u32> = (0..mesh.nodes.len() as u32).collect();
    let bottom: Vec<u32> = (0..4).collect();
    let (e, nu, rho) = (1e7, 0.3, 1000.0);
    let config = SolverConfig {
        constraints: vec![
            VelocityConstraint {
                nodes: all,
                dofs: [true, true, false],
                velocity: [0.0; 3],
            },
            VelocityConstraint {
                nodes: bottom,
                dofs: [false, false, true],
                velocity: [0.0, 0.0, vp],
            },
        ],
        bulk_viscosity: bv,
        ..SolverConfig::default()
    };
    let model = Model::new(mesh, vec![linear(e, nu, rho)], config).unwrap();
    let m = e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let c = (m / rho).sqrt();
    // Until the front is at `frac` of the bar.
    let steps = (frac * N as f64 * H / c / model.dt()) as u64;
    let mut state = model.initial_state();
    let mut scratch = model.scratch();
    let mut peak: f64 = 0.0;
    for _ in 0..steps {
        model.run(&mut state, &mut scratch, 1, |_, _| {}).unwrap();
        for el in 0..N {
            peak = peak.max(-scratch.hex_stress(el)[2]);
        }
    }
    (peak / (rho * c * vp.abs()), state, c)
}

#[test]
fn bulk_viscosity_damps_the_shock_and_closes_the_balance() {
    let vp = 0.5; // m/s, strain v_p / c ≈ 4e-3
    let (plain, s0, c) = shock(None, vp, 0.7);
    let (dflt, s1, _) = shock(Some(BulkViscosity::default()), vp, 0.7);
    let strong = BulkViscosity {
        linear: 0.5,
        quadratic: 1.5,
    };
    let (damped, s2, _) = shock(Some(strong), vp, 0.7);
    println!("peak / (ρ c v_p): plain {plain:.4}, default {dflt:.4}, Q1 = 0.5 {damped:.4}");
    // The jump itself is reached (within the small-strain nonlinearity of the material).
    assert!(plain > 1.0 && damped > 0.97, "{plain} {damped}");
    // The overshoot of the undamped front is cut down.
    assert!(dflt < plain, "default {dflt} vs plain {plain}");
    assert!(damped - 1.0 < 0.5 * (plain - 1.0), "{damped} vs {plain}");
    assert_eq!(s0.energies.bulk_viscous, 0.0);
    for s in [&s1, &s2] {
        let e = s.energies;
        assert!(e.bulk_viscous > 0.0 && e.bulk_viscous < e.internal, "{e:?}");
        assert!(e.balance_error_percent() < 1e-9, "{e:?}");
    }
    assert!(s2.energies.bulk_viscous > s1.energies.bulk_viscous);
    // The damped front dissipates a part of the piston work.
    let e = s2.energies;
    assert!(e.bulk_viscous > 1e-3 * e.external, "{e:?}");
    assert!(c > 0.0);
}

/// One cube of side h in uniform uniaxial strain rate ε̇ (all z velocities prescribed
/// v_z = ε̇ z): after one step the dissipation is Δt q (−ε̇) V with
/// q = ρ L (Q2 L ε̇² − Q1 c ε̇), L = h/√3 the cube's characteristic length, in compression,
/// and exactly 0 in expansion.
#[test]
fn homogeneous_rate_gives_the_formula_in_compression_and_nothing_in_expansion() {
    let n = [1, 1, 1];
    let mesh = Mesh {
        nodes: block::nodes(n, [H; 3]),
        hex: block::hexahedra(n),
        hex_material: vec![0],
        ..Mesh::default()
    };
    let (e, nu, rho): (f64, f64, f64) = (1e7, 0.3, 1000.0);
    let c = (e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu)) / rho).sqrt();
    let bv = BulkViscosity {
        linear: 0.06,
        quadratic: 1.5,
    };
    for rate in [-50.0, 50.0] {
        let top: Vec<u32> = (4..8).collect();
        let config = SolverConfig {
            constraints: vec![
                VelocityConstraint::fixed((0..4).collect()),
                VelocityConstraint {
                    nodes: top.clone(),
                    dofs: [true; 3],
                    velocity: [0.0, 0.0, rate * H],
                },
            ],
            bulk_viscosity: Some(bv),
            ..SolverConfig::default()
        };
        let model = Model::new(mesh.clone(), vec![linear(e, nu, rho)], config).unwrap();
        let mut state = model.initial_state();
        for &i in &top {
            state.velocity[i as usize] = [0.0, 0.0, rate * H];
        }
        let mut scratch = model.scratch();
        model.run(&mut state, &mut scratch, 1, |_, _| {}).unwrap();
        let got = state.energies.bulk_viscous;
        if rate < 0.0 {
            let l = H / 3f64.sqrt();
            let q = rho * l * (bv.quadratic * l * rate * rate - bv.linear * c * rate);
            let want = model.dt() * q * (-rate) * H * H * H;
            assert!((got / want - 1.0).abs() < 1e-10, "{got} vs {want}");
        } else {
            assert_eq!(got, 0.0);
        }
    }
}

#[test]
fn bad_coefficients_are_rejected() {
    let mesh = Mesh {
        nodes: block::nodes([1, 1, 1], [H; 3]),
        hex: block::hexahedra([1, 1, 1]),
        hex_material: vec![0],
        ..Mesh::default()
    };
    for bv in [
        BulkViscosity {
            linear: -0.1,
            quadratic: 1.5,
        },
        BulkViscosity {
            linear: 0.06,
            quadratic: f64::NAN,
        },
    ] {
        let config = SolverConfig {
            bulk_viscosity: Some(bv),
            ..SolverConfig::default()
        };
        let e = Model::new(mesh.clone(), vec![linear(1e7, 0.3, 1000.0)], config).unwrap_err();
        assert!(e.to_string().contains("bulk_viscosity"), "{e}");
    }
}
