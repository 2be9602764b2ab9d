//! An impact reproduced by co-simulation: a rigid impactor with a pad, outside the head
//! model, exchanging force and impact-site motion with it at communication points (the
//! FMU's `impact.force.*` input and `impact.position.*` / `impact.velocity.*` outputs).
//!
//! **Master algorithm** ([`CoupledImpact::run`]): explicit, the force held over the step
//! (the FMU holds its inputs). At communication point t_k the head reports the impact-site
//! position x_k and velocity v_k (the force patch's area-weighted averages); the impactor
//! (mass M, position X_k, velocity V_k) computes the pad approach
//! δ_k = ((X_k − X_0) − (x_k − x_0)) · n and its rate δ̇_k = (V_k − v_k) · n (n the unit
//! direction of travel, the face normal, into the head), the pad force F_k = F(δ_k, δ̇_k)
//! (N) of the lumped law below, and sets the head's force input to F_k n. Then both advance:
//! the head by DoStep(t_k, H), the impactor exactly under the constant force −F_k n over
//! the time τ_k = t^s_{k+1} − t^s_k the head actually advanced (t^s its `solver.time`: a
//! communication step is rounded down to whole solver steps):
//! V_{k+1} = V_k − F_k n τ_k / M and X_{k+1} = X_k + V_k τ_k − ½ F_k n τ_k² / M.
//!
//! **Momentum.** The impulse delivered is I = Σ_k F_k n τ_k (N·s); the impactor loses
//! exactly I, and the head gains exactly I, since the FMU applies F_k n at every one of its
//! solver steps over τ_k (the solver's very first step is a half kick, harmless because
//! F_0 = 0: the face starts just touching, at zero penetration).
//!
//! **Lumped pad law** ([`LumpedPad`]). Inside the library ([`crate::solver::contact`]) the
//! pad presses on each exterior node I with the force p(g_I, ġ_I) A_I n, where
//! g_I = (X − x_I) · n is the penetration, A_I = max(0, −S_I · n) the node's tributary area
//! projected on n and p the Hunt–Crossley pressure of [`PadLaw`]. If the contact region
//! moved rigidly with the impact site, every node's gap would be g_I = δ − s_I, with
//! s_I = (X_I − X_0) · n ≥ 0 the node's reference offset behind the face when it first
//! touches, and ġ_I = δ̇, so the total force would be exactly
//!
//! F(δ, δ̇) = Σ_I A_I p(δ − s_I, δ̇)   (N, along n),
//!
//! a point-contact law made of the same nodes, areas and pad as the library's contact. The
//! approximation: the head's local deformation (scalp compression, skull flattening) moves
//! each node relative to the patch mean, which changes its gap and thus the force, and the
//! head receives the force spread over the FMU's patch (area-weighted, a uniform pressure)
//! rather than as the pad's pressure distribution, which is concentrated at the centre.
//!
//! **Patch radius** ([`LumpedPad::rigid_estimate`], [`LumpedPad::covering_radius`]): the
//! patch must cover the nodes the pad reaches. An a-priori bound of the approach comes from
//! the same law against a rigid head (the two-body problem in the relative coordinate,
//! μ δ̈ = −F(δ, δ̇), μ = M m / (M + m)); a deformable head is softer, so the pad's
//! compression, and with it the contact region, stays below this.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::variables::vr;
use super::{CosimError, HeadSimulation};
use crate::geom::{dist, dot, sub};
use crate::solver::{Impactor, ImpactorFace, PadLaw};

/// Errors of the coupled-impact set-up.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CouplingError {
    /// A parameter that is not finite or out of range.
    #[error("coupled impact: {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: String,
        /// Its value as text.
        value: String,
        /// What is expected.
        reason: String,
    },
    /// The impactor cannot be lumped (its face is not flat, or no node faces it).
    #[error("lumped pad law: {0}")]
    Impactor(String),
}

fn invalid(name: &str, value: impl std::fmt::Display, reason: &str) -> CouplingError {
    CouplingError::InvalidParameter {
        name: name.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

fn positive(name: &str, x: f64) -> Result<(), CouplingError> {
    if x > 0.0 && x.is_finite() {
        Ok(())
    } else {
        Err(invalid(name, x, "must be finite and > 0"))
    }
}

/// One node of a [`LumpedPad`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PadNode {
    /// The mesh node.
    pub node: u32,
    /// Offset s_I = (X_I − X_0) · n ≥ 0 (m) behind the face at first touch.
    pub offset: f64,
    /// Projected tributary area A_I = max(0, −S_I · n) (m²).
    pub area: f64,
    /// Distance |X_I − x_site| (m) from the impact site (reference geometry).
    pub distance: f64,
}

/// The lumped pad law F(δ, δ̇) = Σ_I A_I p(δ − s_I, δ̇) (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct LumpedPad {
    pad: PadLaw,
    normal: [f64; 3],
    /// Nodes with A_I > 0, ascending offset.
    nodes: Vec<PadNode>,
}

/// The rigid-head bound of a [`LumpedPad`] impact ([`LumpedPad::rigid_estimate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidEstimate {
    /// Largest approach δ (m).
    pub max_approach: f64,
    /// Peak force (N).
    pub peak_force: f64,
    /// Time of the peak force (s).
    pub peak_time: f64,
    /// Contact duration (s): until the force returns to zero while separating (or the
    /// integration's end, 0.1 s).
    pub duration: f64,
}

impl LumpedPad {
    /// The lumped law of a library impactor with a flat face (its pad, normal n, initial
    /// face point X_0, candidate nodes and area vectors S_I) on a mesh with reference
    /// `nodes` (m); `site` (m) is the impact site the distances are measured from. Nodes
    /// with a zero projected area are left out. Errors: a spherical face, a node in front
    /// of the face by more than 1 nm at the start (the face must start touching), no node
    /// facing the face, a candidate node out of range.
    pub fn from_impactor(
        impactor: &Impactor,
        nodes: &[[f64; 3]],
        site: [f64; 3],
    ) -> Result<Self, CouplingError> {
        let ImpactorFace::Flat { normal } = impactor.face() else {
            return Err(CouplingError::Impactor(
                "only a flat face can be lumped (offsets along the normal); this impactor has a sphere".into(),
            ));
        };
        let x0 = impactor.position();
        let mut out = Vec::new();
        for (&n, s) in impactor.nodes().iter().zip(impactor.area_vectors()) {
            let x = *nodes.get(n as usize).ok_or_else(|| {
                CouplingError::Impactor(format!(
                    "candidate node {n} out of range ({} nodes)",
                    nodes.len()
                ))
            })?;
            let area = (-dot(*s, normal)).max(0.0);
            if area <= 0.0 {
                continue;
            }
            let offset = dot(sub(x, x0), normal);
            if offset < -1e-9 {
                return Err(CouplingError::Impactor(format!(
                    "node {n} is {:.3e} m inside the face at the start (the face must start touching)",
                    -offset
                )));
            }
            out.push(PadNode {
                node: n,
                offset: offset.max(0.0),
                area,
                distance: dist(x, site),
            });
        }
        if out.is_empty() {
            return Err(CouplingError::Impactor(
                "no exterior node faces the impactor".into(),
            ));
        }
        out.sort_by(|a, b| a.offset.total_cmp(&b.offset).then(a.node.cmp(&b.node)));
        Ok(Self {
            pad: impactor.pad(),
            normal,
            nodes: out,
        })
    }

    /// A lumped law from explicit nodes (offsets ≥ 0, areas > 0, any order), pad and unit
    /// direction `normal` (normalised here). Errors: no node, a negative or non-finite
    /// offset, a non-positive area, a zero normal, a bad pad law.
    pub fn new(
        pad: PadLaw,
        normal: [f64; 3],
        mut nodes: Vec<PadNode>,
    ) -> Result<Self, CouplingError> {
        pad.validate()
            .map_err(|e| CouplingError::Impactor(e.to_string()))?;
        let l = crate::geom::norm(normal);
        if !(l > 0.0 && l.is_finite()) {
            return Err(invalid(
                "normal",
                format!("{normal:?}"),
                "must be a direction",
            ));
        }
        if nodes.is_empty() {
            return Err(CouplingError::Impactor("no node".into()));
        }
        for p in &nodes {
            if !(p.offset >= 0.0 && p.offset.is_finite()) {
                return Err(invalid(
                    &format!("offset of node {}", p.node),
                    p.offset,
                    "must be finite and ≥ 0",
                ));
            }
            positive(&format!("area of node {}", p.node), p.area)?;
        }
        nodes.sort_by(|a, b| a.offset.total_cmp(&b.offset).then(a.node.cmp(&b.node)));
        Ok(Self {
            pad,
            normal: normal.map(|c| c / l),
            nodes,
        })
    }

    /// The pad law p(g, ġ).
    pub fn pad(&self) -> PadLaw {
        self.pad
    }

    /// The unit direction n (into the head).
    pub fn normal(&self) -> [f64; 3] {
        self.normal
    }

    /// The nodes, ascending offset.
    pub fn nodes(&self) -> &[PadNode] {
        &self.nodes
    }

    /// The force F(δ, δ̇) = Σ_I A_I p(δ − s_I, δ̇) (N, pushing the head along n) at
    /// approach `approach` δ (m) and approach rate `rate` δ̇ (m/s); 0 for δ ≤ 0.
    pub fn force(&self, approach: f64, rate: f64) -> f64 {
        let mut f = 0.0;
        for p in &self.nodes {
            if p.offset >= approach {
                break;
            }
            f += p.area * self.pad.pressure(approach - p.offset, rate);
        }
        f
    }

    /// The nodes engaged at approach δ (m): their count and their total projected area (m²).
    pub fn engaged(&self, approach: f64) -> (usize, f64) {
        let k = self.nodes.partition_point(|p| p.offset < approach);
        (k, self.nodes[..k].iter().map(|p| p.area).sum())
    }

    /// The largest distance from the site (m) of a node engaged at approach δ (m), i.e. with
    /// s_I < δ; 0 when none is.
    pub fn covering_radius(&self, approach: f64) -> f64 {
        self.nodes
            .iter()
            .take_while(|p| p.offset < approach)
            .map(|p| p.distance)
            .fold(0.0, f64::max)
    }

    /// The impact of an impactor of mass `impactor_mass` (kg) at `speed` (m/s) on a free
    /// rigid head of mass `head_mass` (kg) under this law: μ δ̈ = −F(δ, δ̇),
    /// μ = M m / (M + m), δ(0) = 0, δ̇(0) = speed, integrated by semi-implicit Euler with
    /// step `dt` (s) until the force returns to zero while separating (at most 0.1 s).
    /// Errors on a non-positive or non-finite mass, speed or step.
    pub fn rigid_estimate(
        &self,
        impactor_mass: f64,
        head_mass: f64,
        speed: f64,
        dt: f64,
    ) -> Result<RigidEstimate, CouplingError> {
        positive("impactor mass", impactor_mass)?;
        positive("head mass", head_mass)?;
        positive("impact speed", speed)?;
        positive("integration step", dt)?;
        let mu = impactor_mass * head_mass / (impactor_mass + head_mass);
        let (mut d, mut v, mut t) = (0.0f64, speed, 0.0);
        let mut est = RigidEstimate {
            max_approach: 0.0,
            peak_force: 0.0,
            peak_time: 0.0,
            duration: 0.1,
        };
        let n = (0.1 / dt).ceil() as u64;
        for _ in 0..n {
            let f = self.force(d, v);
            if f > est.peak_force {
                est.peak_force = f;
                est.peak_time = t;
            }
            if v < 0.0 && f == 0.0 && t > 0.0 {
                est.duration = t;
                break;
            }
            v -= f / mu * dt;
            d += v * dt;
            t += dt;
            est.max_approach = est.max_approach.max(d);
        }
        Ok(est)
    }
}

/// A rigid impactor translating under a force held constant over each step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigidImpactor {
    /// Mass M (kg).
    pub mass: f64,
    /// Position X (m) of the face reference point.
    pub position: [f64; 3],
    /// Velocity V (m/s).
    pub velocity: [f64; 3],
}

impl RigidImpactor {
    /// Advances by `tau` (s) under the constant force `force` (N, acting on the impactor):
    /// V ← V + F τ / M, X ← X + V τ + ½ F τ² / M (exact for a constant force).
    pub fn advance(&mut self, force: [f64; 3], tau: f64) {
        for ((x, v), f) in self
            .position
            .iter_mut()
            .zip(self.velocity.iter_mut())
            .zip(force)
        {
            let a = f / self.mass;
            *x += *v * tau + 0.5 * a * tau * tau;
            *v += a * tau;
        }
    }

    /// Momentum M V (N·s).
    pub fn momentum(&self) -> [f64; 3] {
        self.velocity.map(|c| self.mass * c)
    }
}

/// The head side of a coupled impact: an FMU instance, or the library facade
/// [`HeadSimulation`] (implemented below). All quantities SI.
pub trait ImpactSlave {
    /// The slave's error.
    type Error;
    /// Impact-site position (m) and velocity (m/s) at the current communication point.
    fn impact_site(&mut self) -> Result<([f64; 3], [f64; 3]), Self::Error>;
    /// The time the slave's solver has reached (s), its `solver.time`.
    fn solver_time(&mut self) -> Result<f64, Self::Error>;
    /// Sets the impact-force input (N) held over the next step.
    fn set_force(&mut self, force: [f64; 3]) -> Result<(), Self::Error>;
    /// DoStep from communication point `t` (s) over `h` (s).
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), Self::Error>;
}

impl ImpactSlave for HeadSimulation {
    type Error = CosimError;
    fn impact_site(&mut self) -> Result<([f64; 3], [f64; 3]), CosimError> {
        let mut p = [0.0; 3];
        let mut v = [0.0; 3];
        for c in 0..3 {
            p[c] = self.get_real(vr::IMPACT_POSITION[c])?;
            v[c] = self.get_real(vr::IMPACT_VELOCITY[c])?;
        }
        Ok((p, v))
    }
    fn solver_time(&mut self) -> Result<f64, CosimError> {
        self.get_real(vr::SOLVER_TIME)
    }
    fn set_force(&mut self, force: [f64; 3]) -> Result<(), CosimError> {
        self.set_reals(&[
            (vr::FORCE[0], force[0]),
            (vr::FORCE[1], force[1]),
            (vr::FORCE[2], force[2]),
        ])
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), CosimError> {
        HeadSimulation::do_step(self, t, h)
    }
}

/// The coupled state at one communication point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CouplingSample {
    /// Communication time t_k (s).
    pub time: f64,
    /// The slave's solver time (s).
    pub solver_time: f64,
    /// Approach δ_k (m).
    pub approach: f64,
    /// Approach rate δ̇_k (m/s).
    pub rate: f64,
    /// Pad force F_k (N) along n, applied over the next step.
    pub force: f64,
    /// Impactor position X_k (m).
    pub impactor_position: [f64; 3],
    /// Impactor velocity V_k (m/s).
    pub impactor_velocity: [f64; 3],
    /// Impact-site position x_k (m).
    pub site_position: [f64; 3],
    /// Impact-site velocity v_k (m/s).
    pub site_velocity: [f64; 3],
}

/// The result of [`CoupledImpact::run`].
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledRun {
    /// One sample per communication point, t_0 … t_K.
    pub samples: Vec<CouplingSample>,
    /// Impulse delivered to the head I = Σ F_k n τ_k (N·s).
    pub impulse: [f64; 3],
    /// The impactor at the start.
    pub initial: RigidImpactor,
    /// The impactor at the end.
    pub last: RigidImpactor,
}

impl CoupledRun {
    /// Momentum lost by the impactor M (V_0 − V_K) (N·s).
    pub fn impactor_momentum_lost(&self) -> [f64; 3] {
        let (a, b) = (self.initial.momentum(), self.last.momentum());
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }

    /// Peak force max F_k (N) and its communication time (s).
    pub fn peak_force(&self) -> (f64, f64) {
        self.samples.iter().fold((0.0, 0.0), |a, s| {
            if s.force > a.0 {
                (s.force, s.time)
            } else {
                a
            }
        })
    }

    /// Largest approach max δ_k (m).
    pub fn max_approach(&self) -> f64 {
        self.samples.iter().map(|s| s.approach).fold(0.0, f64::max)
    }
}

/// A coupled impact: the lumped pad, the impactor and the communication grid (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledImpact {
    pad: LumpedPad,
    impactor: RigidImpactor,
    start: f64,
    step: f64,
    stop: f64,
}

impl CoupledImpact {
    /// The impactor `impactor` against the head through `pad`, communication points
    /// t_k = start + k `step` up to `stop` (s; the last step is shortened to end at `stop`).
    /// Errors: a non-positive or non-finite step or mass, `stop` before `start`, non-finite
    /// impactor vectors.
    pub fn new(
        pad: LumpedPad,
        impactor: RigidImpactor,
        start: f64,
        step: f64,
        stop: f64,
    ) -> Result<Self, CouplingError> {
        positive("communication step", step)?;
        positive("impactor mass", impactor.mass)?;
        if !start.is_finite() {
            return Err(invalid("start time", start, "must be finite"));
        }
        if !(stop >= start && stop.is_finite()) {
            return Err(invalid("stop time", stop, "must be finite and ≥ the start"));
        }
        if !impactor
            .position
            .iter()
            .chain(&impactor.velocity)
            .all(|c| c.is_finite())
        {
            return Err(invalid(
                "impactor",
                format!("{:?} / {:?}", impactor.position, impactor.velocity),
                "position and velocity must be finite",
            ));
        }
        Ok(Self {
            pad,
            impactor,
            start,
            step,
            stop,
        })
    }

    /// The lumped pad law.
    pub fn pad(&self) -> &LumpedPad {
        &self.pad
    }

    /// The communication points t_0 … t_K (s).
    pub fn points(&self) -> Vec<f64> {
        let k = ((self.stop - self.start) / self.step - 1e-9)
            .ceil()
            .max(0.0) as usize;
        (0..=k)
            .map(|i| (self.start + i as f64 * self.step).min(self.stop))
            .collect()
    }

    /// Runs the master loop (module doc) on `slave`, which must be initialised at
    /// `start`. `observe(slave, sample)` is called at every communication point after the
    /// force is computed and before it is set (the place to read the slave's other
    /// outputs). Slave errors are passed through.
    pub fn run<S: ImpactSlave>(
        &self,
        slave: &mut S,
        mut observe: impl FnMut(&mut S, &CouplingSample) -> Result<(), S::Error>,
    ) -> Result<CoupledRun, S::Error> {
        let n = self.pad.normal;
        let points = self.points();
        let mut imp = self.impactor;
        let x_imp0 = imp.position;
        let (x0, _) = slave.impact_site()?;
        let mut ts = slave.solver_time()?;
        let mut impulse = [0.0; 3];
        let mut samples = Vec::with_capacity(points.len());
        for (k, &t) in points.iter().enumerate() {
            let (x, v) = slave.impact_site()?;
            let rel = [0, 1, 2].map(|c| (imp.position[c] - x_imp0[c]) - (x[c] - x0[c]));
            let approach = dot(rel, n);
            let rate = dot(sub(imp.velocity, v), n);
            let force = self.pad.force(approach, rate);
            let s = CouplingSample {
                time: t,
                solver_time: ts,
                approach,
                rate,
                force,
                impactor_position: imp.position,
                impactor_velocity: imp.velocity,
                site_position: x,
                site_velocity: v,
            };
            observe(slave, &s)?;
            samples.push(s);
            let Some(&next) = points.get(k + 1) else {
                break;
            };
            let f = n.map(|c| force * c);
            slave.set_force(f)?;
            slave.do_step(t, next - t)?;
            let ts_next = slave.solver_time()?;
            let tau = ts_next - ts;
            imp.advance(f.map(|c| -c), tau);
            for c in 0..3 {
                impulse[c] += f[c] * tau;
            }
            ts = ts_next;
        }
        Ok(CoupledRun {
            samples,
            impulse,
            initial: self.impactor,
            last: imp,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(node: u32, offset: f64, area: f64) -> PadNode {
        PadNode {
            node,
            offset,
            area,
            distance: offset,
        }
    }

    #[test]
    fn lumped_force_sums_the_engaged_nodes() {
        // E/h = 1e5/0.01 = 1e7 Pa/m, c = 0.5 s/m.
        let pad = PadLaw {
            modulus: 1e5,
            thickness: 0.01,
            exponent: 1.0,
            damping: 0.5,
        };
        let law = LumpedPad::new(
            pad,
            [0.0, 0.0, -2.0],
            vec![
                node(2, 0.002, 2e-4),
                node(1, 0.0, 1e-4),
                node(3, 0.01, 5e-4),
            ],
        )
        .unwrap();
        assert_eq!(law.normal(), [0.0, 0.0, -1.0]);
        assert_eq!(law.nodes()[0].node, 1);
        // δ = 3 mm, δ̇ = 2 m/s: node 1 g = 3 mm, node 2 g = 1 mm, node 3 not engaged.
        // F = (1e-4 · 3e4 + 2e-4 · 1e4) · (1 + 0.5 · 2) = (3 + 2) · 2 = 10 N.
        let f = law.force(0.003, 2.0);
        assert!((f - 10.0).abs() < 1e-12, "{f}");
        assert_eq!(law.force(0.0, 5.0), 0.0);
        assert_eq!(law.force(-1.0, 5.0), 0.0);
        // Separating fast: the Hunt–Crossley factor clamps at 0 (no adhesion).
        assert_eq!(law.force(0.003, -3.0), 0.0);
        let (k, a) = law.engaged(0.003);
        assert_eq!(k, 2);
        assert!((a - 3e-4).abs() < 1e-18);
        assert_eq!(law.covering_radius(0.003), 0.002);
        assert_eq!(law.covering_radius(0.0), 0.0);
        assert!(LumpedPad::new(pad, [0.0; 3], vec![node(1, 0.0, 1.0)]).is_err());
        assert!(LumpedPad::new(pad, [1.0, 0.0, 0.0], vec![node(1, -1e-3, 1.0)]).is_err());
        assert!(LumpedPad::new(pad, [1.0, 0.0, 0.0], vec![node(1, 0.0, 0.0)]).is_err());
        assert!(LumpedPad::new(pad, [1.0, 0.0, 0.0], vec![]).is_err());
    }

    #[test]
    fn lumped_law_of_a_flat_impactor_on_a_cube_face() {
        // A unit-area square facet at z = 0 facing −z (outward normal −z), the impactor
        // travelling +z just touching it: each of the 4 nodes has A = 1/4, offset 0; a
        // facet at z = 0.01 facing −z adds 4 nodes with offset 0.01.
        use crate::mesh::{FaceNodes, Facet};
        let nodes = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [2.0, 0.0, 0.01],
            [3.0, 0.0, 0.01],
            [3.0, 1.0, 0.01],
            [2.0, 1.0, 0.01],
        ];
        let facets = vec![
            Facet {
                element: 0,
                face: 0,
                nodes: FaceNodes::Quad([0, 1, 2, 3]),
                normal: [0.0, 0.0, -1.0],
                area: 1.0,
            },
            Facet {
                element: 1,
                face: 0,
                nodes: FaceNodes::Quad([4, 5, 6, 7]),
                normal: [0.0, 0.0, -1.0],
                area: 1.0,
            },
        ];
        let pad = PadLaw::linear(1e3, 0.1);
        let imp = Impactor::touching(
            1.0,
            1.0,
            [0.0, 0.0, 1.0],
            [0.5, 0.5, 0.0],
            None,
            pad,
            &nodes,
            &facets,
        )
        .unwrap();
        let law = LumpedPad::from_impactor(&imp, &nodes, [0.5, 0.5, 0.0]).unwrap();
        assert_eq!(law.nodes().len(), 8);
        for p in &law.nodes()[..4] {
            assert!(p.offset.abs() < 1e-15 && (p.area - 0.25).abs() < 1e-15);
        }
        for p in &law.nodes()[4..] {
            assert!((p.offset - 0.01).abs() < 1e-15);
        }
        // δ = 0.02: F = 1 m² · 1e4 Pa/m · 0.02 + 1 m² · 1e4 · 0.01 = 300 N.
        assert!((law.force(0.02, 0.0) - 300.0).abs() < 1e-9);
        let sphere = Impactor::touching(
            1.0,
            1.0,
            [0.0, 0.0, 1.0],
            [0.5, 0.5, 0.0],
            Some(0.1),
            pad,
            &nodes,
            &facets,
        )
        .unwrap();
        assert!(LumpedPad::from_impactor(&sphere, &nodes, [0.5; 3]).is_err());
    }

    #[test]
    fn rigid_estimate_matches_the_two_body_spring() {
        // One node, linear undamped pad: a spring K = E A / h between M and m.
        let (e, h, a) = (1e5, 0.02, 0.01);
        let law =
            LumpedPad::new(PadLaw::linear(e, h), [1.0, 0.0, 0.0], vec![node(0, 0.0, a)]).unwrap();
        let (m1, m2, v0) = (5.0, 4.0, 10.0);
        let k = e * a / h;
        let mu = m1 * m2 / (m1 + m2);
        let r = law.rigid_estimate(m1, m2, v0, 1e-7).unwrap();
        let w = (k / mu).sqrt();
        let rel = |x: f64, y: f64| (x - y).abs() / y;
        assert!(rel(r.max_approach, v0 / w) < 1e-4, "{r:?}");
        assert!(rel(r.peak_force, v0 * (k * mu).sqrt()) < 1e-4, "{r:?}");
        assert!(rel(r.duration, std::f64::consts::PI / w) < 1e-4, "{r:?}");
        assert!(
            rel(r.peak_time, 0.5 * std::f64::consts::PI / w) < 1e-3,
            "{r:?}"
        );
        assert!(law.rigid_estimate(0.0, m2, v0, 1e-7).is_err());
        assert!(law.rigid_estimate(m1, m2, v0, f64::NAN).is_err());
    }

    #[test]
    fn impactor_advance_is_exact_for_a_constant_force() {
        let mut i = RigidImpactor {
            mass: 2.0,
            position: [0.0; 3],
            velocity: [1.0, 0.0, 0.0],
        };
        i.advance([-4.0, 2.0, 0.0], 0.5);
        // a = (−2, 1, 0): x = 1·0.5 − 0.25 = 0.25, y = 0.125; v = (0, 0.5, 0).
        assert_eq!(i.position, [0.25, 0.125, 0.0]);
        assert_eq!(i.velocity, [0.0, 0.5, 0.0]);
        assert_eq!(i.momentum(), [0.0, 1.0, 0.0]);
    }

    /// A free rigid point mass m as the head: its site is itself; it advances exactly under
    /// the held force, and rounds a step down to whole multiples of `dt` like the FMU.
    struct PointMass {
        m: f64,
        x: f64,
        v: f64,
        f: f64,
        dt: f64,
        steps: u64,
        t: f64,
    }

    impl ImpactSlave for PointMass {
        type Error = String;
        fn impact_site(&mut self) -> Result<([f64; 3], [f64; 3]), String> {
            Ok(([self.x, 0.0, 0.0], [self.v, 0.0, 0.0]))
        }
        fn solver_time(&mut self) -> Result<f64, String> {
            Ok(self.steps as f64 * self.dt)
        }
        fn set_force(&mut self, force: [f64; 3]) -> Result<(), String> {
            self.f = force[0];
            Ok(())
        }
        fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
            if (t - self.t).abs() > 1e-12 {
                return Err(format!("communication point {t} is not {}", self.t));
            }
            self.t = t + h;
            let target = (self.t / self.dt + 1e-3).floor() as u64;
            let tau = (target - self.steps) as f64 * self.dt;
            self.steps = target;
            let a = self.f / self.m;
            self.x += self.v * tau + 0.5 * a * tau * tau;
            self.v += a * tau;
            Ok(())
        }
    }

    #[test]
    fn coupled_spring_conserves_momentum_and_converges_to_the_analytic_pulse() {
        // Linear undamped spring K between M (impactor) and m (head): a half-sine force
        // F(t) = v0 sqrt(K μ) sin(ω t), ω = sqrt(K/μ), over π/ω.
        let (e, h, a) = (1e5, 0.02, 0.01);
        let law =
            LumpedPad::new(PadLaw::linear(e, h), [1.0, 0.0, 0.0], vec![node(0, 0.0, a)]).unwrap();
        let (big_m, m, v0) = (5.0, 4.0, 10.0);
        let k = e * a / h;
        let mu = big_m * m / (big_m + m);
        let w = (k / mu).sqrt();
        let stop = std::f64::consts::PI / w; // ≈ 0.0447 s
        let mut errors = Vec::new();
        for step in [4e-3, 2e-3, 1e-3, 5e-4] {
            let imp = RigidImpactor {
                mass: big_m,
                position: [0.0; 3],
                velocity: [v0, 0.0, 0.0],
            };
            let c = CoupledImpact::new(law.clone(), imp, 0.0, step, 0.5 * stop).unwrap();
            let mut head = PointMass {
                m,
                x: 0.0,
                v: 0.0,
                f: 0.0,
                dt: 1.7e-5, // not a divisor of the step: τ_k ≠ H
                steps: 0,
                t: 0.0,
            };
            let mut seen = 0;
            let run = c
                .run(&mut head, |_, _| {
                    seen += 1;
                    Ok(())
                })
                .unwrap();
            assert_eq!(seen, run.samples.len());
            assert_eq!(run.samples.len(), c.points().len());
            // Momentum: impulse = impactor's loss = head's gain, to round-off.
            let lost = run.impactor_momentum_lost();
            assert!((lost[0] - run.impulse[0]).abs() < 1e-12 * v0 * big_m);
            assert!((head.m * head.v - run.impulse[0]).abs() < 1e-12 * v0 * big_m);
            let mut e2: f64 = 0.0;
            for s in &run.samples {
                let exact = v0 * (k * mu).sqrt() * (w * s.solver_time).sin();
                e2 = e2.max((s.force - exact).abs());
            }
            errors.push(e2 / (v0 * (k * mu).sqrt()));
        }
        // First order in the communication step: halving it about halves the error
        // (the held force lags by about H/2: error ≈ ω H / 2 of the peak; ω H = 0.075 at
        // the finest step).
        for p in errors.windows(2) {
            assert!(p[1] < 0.6 * p[0] && p[1] > 0.4 * p[0], "{errors:?}");
        }
        assert!(errors[3] < 0.04, "{errors:?}");
        // Bad set-ups.
        let imp = RigidImpactor {
            mass: 1.0,
            position: [0.0; 3],
            velocity: [1.0, 0.0, 0.0],
        };
        assert!(CoupledImpact::new(law.clone(), imp, 0.0, 0.0, 1.0).is_err());
        assert!(CoupledImpact::new(law.clone(), imp, 1.0, 0.1, 0.5).is_err());
        let c = CoupledImpact::new(law, imp, 0.0, 0.3, 1.0).unwrap();
        assert_eq!(c.points(), vec![0.0, 0.3, 0.6, 0.8999999999999999, 1.0]);
    }
}
