//! Head kinematics: the skull's centre-of-mass motion and the Head Injury Criterion.
//!
//! **Centre of mass** of a node set S (the skull's nodes by default, [`SKULL_KEYS`]) with the
//! solver's lumped masses m_I (kg; they include any mass added by mass scaling, and a node on
//! the skull's boundary carries its whole lumped mass, shared with the neighbouring tissue):
//! M = Σ_S m_I, position x_c = Σ m_I x_I / M (m), velocity v_c = Σ m_I v_I / M (m/s).
//! After solver step n the state holds u^{n+1} and v^{n+1/2}; a [`SkullSample`] reports both
//! at the velocity's time t_{n+1/2} = `state.time()` − Δt/2, with the position rebuilt exactly
//! for the leapfrog update as x = X + u^{n+1} − (Δt/2) v^{n+1/2} (at step 0: X + u^0, v^0, t0).
//!
//! **Acceleration** is the central difference of the centre-of-mass velocity between two
//! consecutive samples: a_c = (v_c(t_b) − v_c(t_a)) / (t_b − t_a), the mean acceleration over
//! the interval (= Σ net nodal force / M averaged over it), reported at the midpoint
//! (t_a + t_b)/2. Sampling after every step gives the solver's own nodal accelerations
//! a^n = (v^{n+1/2} − v^{n−1/2})/Δt, mass-weighted, at t_n exactly; sampling every k steps
//! averages them over k steps.
//!
//! **HIC** ([`hic`]): for a sampled resultant acceleration a(t) in g (9.80665 m/s²),
//! HIC_w = max over sample pairs t_i < t_j with t_j − t_i ≤ w of
//! (t_j − t_i) [(1/(t_j − t_i)) ∫_{t_i}^{t_j} a dt]^2.5, the integral the cumulative
//! trapezoid rule on the samples (exact for the piecewise-linear history), w = 15 ms (HIC15)
//! or 36 ms (HIC36). Windows with a negative mean are skipped. The cost is O(n m), m the
//! samples per window: pass the history at an output interval (10 kHz, the usual rate of
//! filtered head-acceleration data, gives m = 150 for HIC15), not at every solver step.

use serde::{Deserialize, Serialize};

use super::InjuryError;
use crate::anatomy::StructureTable;
use crate::solver::{Model, SolverState};

/// Standard gravity (m/s²), the g of HIC.
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// Structure keys of the skull: inner/outer table and diploë.
pub const SKULL_KEYS: [&str; 2] = ["skull_table", "skull_diploe"];

/// One centre-of-mass sample (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SkullSample {
    /// Time of the position and velocity (s): t_{n+1/2}.
    pub time: f64,
    /// Centre-of-mass position (m).
    pub position: [f64; 3],
    /// Centre-of-mass velocity (m/s).
    pub velocity: [f64; 3],
    /// Mean acceleration since the previous sample (m/s²); `None` for the first sample.
    pub acceleration: Option<[f64; 3]>,
    /// Time the acceleration refers to (s): midway between the two samples' times.
    pub acceleration_time: f64,
}

impl SkullSample {
    /// |a| in g, if there is an acceleration.
    pub fn acceleration_g(&self) -> Option<f64> {
        self.acceleration
            .map(|a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt() / STANDARD_GRAVITY)
    }
}

/// Centre-of-mass tracker of a node set (serde: nodes, masses and the last sample).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkullKinematics {
    nodes: Vec<u32>,
    mass: Vec<f64>,
    total_mass: f64,
    last: Option<SkullSample>,
}

impl SkullKinematics {
    /// The centre of mass of the nodes `nodes` of `model` (sorted and deduplicated here).
    /// Errors: an empty set, a node out of range, a total mass that is not > 0.
    pub fn new(model: &Model, mut nodes: Vec<u32>) -> Result<Self, InjuryError> {
        nodes.sort_unstable();
        nodes.dedup();
        let nn = model.mass().len();
        if nodes.is_empty() {
            return Err(InjuryError::EmptySelection(
                "no node given for the skull kinematics".into(),
            ));
        }
        if let Some(&n) = nodes.last() {
            if n as usize >= nn {
                return Err(InjuryError::Mismatch {
                    what: format!("skull kinematics node {n}"),
                    reason: format!("out of range: the model has {nn} nodes"),
                });
            }
        }
        let mass: Vec<f64> = nodes.iter().map(|&n| model.mass()[n as usize]).collect();
        let total_mass: f64 = mass.iter().sum();
        if !(total_mass.is_finite() && total_mass > 0.0) {
            return Err(InjuryError::InvalidParameter {
                name: "skull mass".into(),
                value: total_mass,
                reason: "the node set's lumped mass must be finite and > 0 (kg)".into(),
            });
        }
        Ok(SkullKinematics {
            nodes,
            mass,
            total_mass,
            last: None,
        })
    }

    /// The nodes of the solid elements whose structure id (`structure[e]`, solver order:
    /// hexahedra, tetrahedra, quadratic tetrahedra, e.g. [`crate::solver::solver_structure`])
    /// is one of `keys` of `table`: the 8 of a hexahedron, the 4 of a tetrahedron, all 10
    /// of a quadratic tetrahedron. Errors: a structure slice not one per solid element, an
    /// unknown key, no such element.
    pub fn from_structures<S: AsRef<str>>(
        model: &Model,
        structure: &[u8],
        table: &StructureTable,
        keys: &[S],
    ) -> Result<Self, InjuryError> {
        let mesh = model.mesh();
        if structure.len() != mesh.solid_count() {
            return Err(InjuryError::Mismatch {
                what: "structure ids".into(),
                reason: format!(
                    "{} entries for a model of {} solid elements",
                    structure.len(),
                    mesh.solid_count()
                ),
            });
        }
        let sel = super::Selection::by_structure(structure, table, keys)?;
        let linear = mesh.hex.len() + mesh.tet.len();
        let mut nodes = Vec::new();
        for &e in sel.elements() {
            let e = e as usize;
            if e < linear {
                nodes.extend_from_slice(mesh.solid_corners(e));
            } else {
                // All 10 nodes: the mid-edge nodes carry 8/9 of the lumped mass.
                nodes.extend_from_slice(&mesh.tet10[e - linear]);
            }
        }
        Self::new(model, nodes)
    }

    /// The skull ([`SKULL_KEYS`]).
    pub fn skull(
        model: &Model,
        structure: &[u8],
        table: &StructureTable,
    ) -> Result<Self, InjuryError> {
        Self::from_structures(model, structure, table, &SKULL_KEYS)
    }

    /// The node set (ascending).
    pub fn nodes(&self) -> &[u32] {
        &self.nodes
    }
    /// Total lumped mass of the node set (kg).
    pub fn mass(&self) -> f64 {
        self.total_mass
    }
    /// The last sample, if any.
    pub fn last(&self) -> Option<&SkullSample> {
        self.last.as_ref()
    }

    /// Samples the centre of mass of `state` (module doc) and remembers it for the next
    /// acceleration. Errors: a state of another size, a time not after the previous sample
    /// (a repeated time is refused: it has no acceleration).
    pub fn sample(
        &mut self,
        model: &Model,
        state: &SolverState,
    ) -> Result<SkullSample, InjuryError> {
        let nn = model.mass().len();
        if state.displacement.len() != nn || state.velocity.len() != nn {
            return Err(InjuryError::Mismatch {
                what: "SkullKinematics::sample".into(),
                reason: format!(
                    "state with {} nodes for a model with {nn}",
                    state.displacement.len()
                ),
            });
        }
        // The half step t_n − Δt_{n−1}/2 of the last half-step velocities.
        let back = 0.5 * state.last_step();
        let time = state.time() - back;
        if let Some(prev) = &self.last {
            if time <= prev.time {
                return Err(InjuryError::TimeNotIncreasing {
                    time,
                    previous: prev.time,
                });
            }
        }
        let x0 = &model.mesh().nodes;
        let (mut mx, mut mv) = ([0.0; 3], [0.0; 3]);
        for (&n, &m) in self.nodes.iter().zip(&self.mass) {
            let n = n as usize;
            let (u, v) = (state.displacement[n], state.velocity[n]);
            for k in 0..3 {
                mx[k] += m * (x0[n][k] + u[k] - back * v[k]);
                mv[k] += m * v[k];
            }
        }
        let inv = 1.0 / self.total_mass;
        let position = mx.map(|c| c * inv);
        let velocity = mv.map(|c| c * inv);
        let (acceleration, acceleration_time) = match &self.last {
            Some(p) => {
                let dt = time - p.time;
                (
                    Some([0, 1, 2].map(|k| (velocity[k] - p.velocity[k]) / dt)),
                    0.5 * (time + p.time),
                )
            }
            None => (None, time),
        };
        let s = SkullSample {
            time,
            position,
            velocity,
            acceleration,
            acceleration_time,
        };
        self.last = Some(s);
        Ok(s)
    }
}

/// A HIC value with its window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hic {
    /// HIC (s · g^2.5, reported as the customary dimensionless number).
    pub value: f64,
    /// Window start (s).
    pub t1: f64,
    /// Window end (s).
    pub t2: f64,
}

/// HIC over windows of at most `window` (s) of the resultant acceleration `accel_g` (g,
/// normally ≥ 0) sampled at `time` (s, strictly increasing); see the module doc. Errors
/// name the sample: unequal lengths, fewer than 2 samples, a non-finite value, time not
/// strictly increasing, a window not > 0. A history that never has a positive mean gives
/// HIC 0 at its first sample.
pub fn hic(time: &[f64], accel_g: &[f64], window: f64) -> Result<Hic, InjuryError> {
    let what = "acceleration history";
    if !(window.is_finite() && window > 0.0) {
        return Err(InjuryError::InvalidParameter {
            name: "HIC window".into(),
            value: window,
            reason: "must be finite and > 0 (s)".into(),
        });
    }
    if time.len() != accel_g.len() {
        return Err(InjuryError::BadHistory {
            what: what.into(),
            index: time.len().min(accel_g.len()),
            reason: format!(
                "{} times for {} acceleration values",
                time.len(),
                accel_g.len()
            ),
        });
    }
    if time.len() < 2 {
        return Err(InjuryError::BadHistory {
            what: what.into(),
            index: time.len(),
            reason: "HIC needs at least 2 samples".into(),
        });
    }
    for (i, (&t, &a)) in time.iter().zip(accel_g).enumerate() {
        if !t.is_finite() || !a.is_finite() {
            return Err(InjuryError::BadHistory {
                what: what.into(),
                index: i,
                reason: format!("non-finite value (t = {t} s, a = {a} g)"),
            });
        }
        if i > 0 && t <= time[i - 1] {
            return Err(InjuryError::BadHistory {
                what: what.into(),
                index: i,
                reason: format!(
                    "time {t} s is not after the previous sample's {} s",
                    time[i - 1]
                ),
            });
        }
    }
    // Cumulative trapezoid integral (g·s).
    let mut cum = Vec::with_capacity(time.len());
    cum.push(0.0);
    for i in 1..time.len() {
        let c = cum[i - 1] + 0.5 * (accel_g[i] + accel_g[i - 1]) * (time[i] - time[i - 1]);
        cum.push(c);
    }
    let mut best = Hic {
        value: 0.0,
        t1: time[0],
        t2: time[0],
    };
    // A tiny slack so that a window of exactly `window` on a sampled grid is included.
    let limit = window * (1.0 + 1e-12);
    for i in 0..time.len() {
        for j in i + 1..time.len() {
            let d = time[j] - time[i];
            if d > limit {
                break;
            }
            let mean = (cum[j] - cum[i]) / d;
            if mean > 0.0 {
                let h = d * mean.powf(2.5);
                if h > best.value {
                    best = Hic {
                        value: h,
                        t1: time[i],
                        t2: time[j],
                    };
                }
            }
        }
    }
    Ok(best)
}

/// HIC15: [`hic`] with a 15 ms window.
pub fn hic15(time: &[f64], accel_g: &[f64]) -> Result<Hic, InjuryError> {
    hic(time, accel_g, 0.015)
}

/// HIC36: [`hic`] with a 36 ms window.
pub fn hic36(time: &[f64], accel_g: &[f64]) -> Result<Hic, InjuryError> {
    hic(time, accel_g, 0.036)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{block, Mesh, SolverConfig};

    fn grid(t_end: f64, n: usize) -> Vec<f64> {
        (0..=n).map(|i| t_end * i as f64 / n as f64).collect()
    }

    #[test]
    fn constant_acceleration() {
        // 80 g for 10 ms: every window fits, HIC = a^2.5 T.
        let t = grid(0.010, 200);
        let a = vec![80.0; t.len()];
        let h = hic15(&t, &a).unwrap();
        let want = 80f64.powf(2.5) * 0.010;
        assert!(
            (h.value - want).abs() < 1e-9 * want,
            "{} vs {want}",
            h.value
        );
        assert!(h.t1 == 0.0 && (h.t2 - 0.010).abs() < 1e-15);
        // 80 g for 20 ms: HIC15 is capped by the window, HIC36 takes the whole pulse.
        let t = grid(0.020, 400);
        let a = vec![80.0; t.len()];
        let h15 = hic15(&t, &a).unwrap();
        assert!((h15.value - 80f64.powf(2.5) * 0.015).abs() < 1e-9 * h15.value);
        assert!((h15.t2 - h15.t1 - 0.015).abs() < 1e-12);
        let h36 = hic36(&t, &a).unwrap();
        assert!((h36.value - 80f64.powf(2.5) * 0.020).abs() < 1e-9 * h36.value);
    }

    /// Brute-force HIC of A sin(πt/T) on [0, T] over a fine grid of (t1, t2), with the exact
    /// mean A T/(π d) (cos(π t1/T) − cos(π t2/T)).
    fn half_sine_reference(amp: f64, period: f64, window: f64) -> f64 {
        let n = 1000;
        let mut best: f64 = 0.0;
        for i in 0..=n {
            let t1 = period * i as f64 / n as f64;
            for j in i + 1..=n {
                let t2 = period * j as f64 / n as f64;
                let d = t2 - t1;
                if d > window {
                    break;
                }
                let pi = std::f64::consts::PI;
                let mean =
                    amp * period / (pi * d) * ((pi * t1 / period).cos() - (pi * t2 / period).cos());
                best = best.max(d * mean.powf(2.5));
            }
        }
        best
    }

    #[test]
    fn half_sine_against_brute_force() {
        let (amp, period) = (150.0, 0.012);
        let t = grid(period, 600);
        let a: Vec<f64> = t
            .iter()
            .map(|&x| amp * (std::f64::consts::PI * x / period).sin())
            .collect();
        for w in [0.015, 0.036, 0.005] {
            let h = hic(&t, &a, w).unwrap();
            let r = half_sine_reference(amp, period, w);
            assert!(
                (h.value - r).abs() < 2e-3 * r,
                "window {w}: {} vs reference {r}",
                h.value
            );
            // The best window of a symmetric pulse is centred.
            assert!((h.t1 + h.t2 - period).abs() < 2.1 * period / 600.0);
        }
        // The full pulse fits 15 ms: HIC15 = HIC36.
        assert_eq!(hic15(&t, &a).unwrap(), hic36(&t, &a).unwrap());
    }

    #[test]
    fn bad_histories_are_refused() {
        let e = hic(&[0.0, 2e-3, 1e-3], &[1.0, 2.0, 3.0], 0.015).unwrap_err();
        assert!(e.to_string().contains("sample 2"), "{e}");
        assert!(e.to_string().contains("not after"), "{e}");
        assert!(hic(&[0.0, 0.0], &[1.0, 1.0], 0.015).is_err());
        assert!(hic(&[0.0, 1e-3], &[1.0], 0.015).is_err());
        assert!(hic(&[0.0], &[1.0], 0.015).is_err());
        assert!(hic(&[0.0, 1e-3], &[1.0, f64::NAN], 0.015).is_err());
        assert!(hic(&[0.0, 1e-3], &[1.0, 1.0], 0.0).is_err());
        // Negative only: HIC 0.
        assert_eq!(hic(&[0.0, 1e-3], &[-5.0, -5.0], 0.015).unwrap().value, 0.0);
    }

    #[test]
    fn structures_of_a_mixed_mesh_take_every_node_of_their_quadratic_elements() {
        // Two Kuhn-split cubes: the first cube's 6 tetrahedra quadratic and "skull", the
        // second's linear and "scalp". The skull probe holds every node of its tet10s
        // (mid-edge ones included), none of the scalp's own nodes, and their whole mass.
        let n = [2, 1, 1];
        let x = block::nodes(n, [0.02, 0.01, 0.01]);
        let tet = block::tetrahedra(n);
        let first = |e: usize| {
            let c: [f64; 3] = std::array::from_fn(|k| {
                tet[e].iter().map(|&i| x[i as usize][k]).sum::<f64>() / 4.0
            });
            c[0] < 0.01
        };
        let mixed = block::tet4_to_mixed(&x, &tet, first);
        let mesh = Mesh {
            nodes: mixed.nodes.clone(),
            tet_material: vec![0; mixed.tet.len()],
            tet: mixed.tet.clone(),
            tet10_material: vec![0; mixed.tet10.len()],
            tet10: mixed.tet10.clone(),
            ties: mixed.ties.clone(),
            ..Mesh::default()
        };
        let model = Model::new(
            mesh,
            vec![crate::material::Solid::LinearElastic(
                crate::material::viscoelastic::Viscoelastic::new(
                    crate::material::linear::LinearElastic::new("t", 1e6, 0.3, 1000.0).unwrap(),
                    Default::default(),
                ),
            )],
            SolverConfig::default(),
        )
        .unwrap();
        let table = StructureTable::default_table();
        let id = |k: &str| table.by_key(k).unwrap().id;
        let (skull, scalp) = (id("skull_table"), id("skin"));
        let structure: Vec<u8> = (0..model.mesh().solid_count())
            .map(|e| if e < mixed.tet.len() { scalp } else { skull })
            .collect();
        let k = SkullKinematics::skull(&model, &structure, &table).unwrap();
        let mut want: Vec<u32> = mixed.tet10.iter().flatten().copied().collect();
        want.sort_unstable();
        want.dedup();
        assert_eq!(want.len(), 27, "3 × 3 × 3 nodes of a quadratic cube");
        assert_eq!(k.nodes(), &want[..]);
        let m: f64 = want.iter().map(|&i| model.mass()[i as usize]).sum();
        assert!((k.mass() - m).abs() < 1e-15 * m && m > 0.0);
        // A structure slice of the mesher's length (not one per solver element) is refused.
        assert!(SkullKinematics::skull(&model, &structure[1..], &table).is_err());
    }

    #[test]
    fn centre_of_mass_of_a_pushed_block() {
        // A free block under a constant total force F: the centre of mass accelerates at
        // F/M exactly (the solver conserves momentum), whatever the internal waves.
        let n = [3, 3, 3];
        let hex = block::hexahedra(n);
        let mesh = Mesh {
            nodes: block::nodes(n, [0.01; 3]),
            hex_material: vec![0; hex.len()],
            hex,
            ..Mesh::default()
        };
        let solid = match crate::material::MaterialLibrary::default().get("brain_white") {
            Ok(crate::material::Material::Solid(s)) => s.clone(),
            _ => unreachable!("brain_white is a solid"),
        };
        let model = Model::new(mesh, vec![solid], SolverConfig::default()).unwrap();
        let all: Vec<u32> = (0..model.mass().len() as u32).collect();
        let mut k = SkullKinematics::new(&model, all).unwrap();
        let m_total: f64 = model.mass().iter().sum();
        assert!((k.mass() - m_total).abs() < 1e-15 * m_total);
        let mut state = model.initial_state();
        let mut scratch = model.scratch();
        let first = k.sample(&model, &state).unwrap();
        assert!(first.acceleration.is_none());
        assert!((first.position[0] - 0.005).abs() < 1e-15);
        let force = 2.0; // N on node 0, +y
        let mut samples = Vec::new();
        for _ in 0..20 {
            model
                .run(&mut state, &mut scratch, 3, |_t, f| {
                    f[0] = [0.0, force, 0.0]
                })
                .unwrap();
            samples.push(k.sample(&model, &state).unwrap());
        }
        let dt = model.dt();
        // Every interval has the full force: also the first one, from t0 (v^0 = 0) to
        // t_{5/2}, since v^{5/2} = F (Δt/2 + 2Δt)/M holds the half first kick.
        for s in &samples {
            let a = s.acceleration.unwrap();
            assert!(
                (a[1] - force / m_total).abs() < 1e-9 * force / m_total,
                "{a:?}"
            );
            assert!(a[0].abs() < 1e-9 && a[2].abs() < 1e-9);
        }
        let last = samples.last().unwrap();
        assert!((last.time - (state.time() - 0.5 * dt)).abs() < 1e-18);
        // v_c(t_{n+1/2}) = F t_{n+1/2} / M and x_c = x0 + F t²/(2M) + O(Δt²).
        let t = last.time;
        assert!((last.velocity[1] - force * t / m_total).abs() < 1e-9 * last.velocity[1]);
        let dx = last.position[1] - 0.005;
        assert!(
            (dx - 0.5 * force * t * t / m_total).abs() < 0.02 * dx,
            "{dx}"
        );
        assert!(last.acceleration_g().unwrap() > 0.0);
        // The same state again has no new time: refused.
        assert!(k.sample(&model, &state).is_err());
        assert!(SkullKinematics::new(&model, vec![]).is_err());
        assert!(SkullKinematics::new(&model, vec![10_000]).is_err());
    }
}
