//! A rigid impactor with a pad: node-to-rigid-surface penalty contact on the exterior nodes.
//!
//! **Bodies.** The impactor is a rigid body of mass M (kg) with a face ([`ImpactorFace`]):
//! an infinite plane through the point X (m) with unit normal n pointing from the impactor
//! into the target ([`ImpactorFace::Flat`]), or a sphere of radius R centred at X
//! ([`ImpactorFace::Sphere`]). It translates only (no rotation): X(t), V(t).
//!
//! **Gap.** For each candidate node I (every node of the exterior facets) at the current
//! position x_I = X_I + u_I, the penetration into the pad face is
//! - flat: g_I = (X − x_I) · n, contact normal m_I = n;
//! - sphere: g_I = R − |x_I − X|, m_I = (x_I − X)/|x_I − X|;
//!
//! and the node is in contact when g_I > 0. The closing rate is ġ_I = (V − v_I) · m_I
//! (m/s, > 0 while the pad is compressed further).
//!
//! **Pad law** ([`PadLaw`]; a Hunt–Crossley spring–damper per unit area): the contact
//! pressure is p(g, ġ) = E (g/h)^k max(0, 1 + c ġ) (Pa) for g > 0 and 0 otherwise, E (Pa)
//! the pad modulus, h (m) its reference thickness, k ≥ 1 the exponent and c ≥ 0 (s/m) the
//! damping coefficient. The pressure is zero at first touch (no force jump), never adhesive,
//! and the damping part scales with the elastic one (Hunt & Crossley 1975), so the
//! restitution coefficient falls with the impact speed. The elastic energy stored per unit
//! area is e(g) = E h (g/h)^{k+1} / (k + 1) (J/m²).
//!
//! **Tributary area.** Node I carries the area vector S_I = Σ_{facets ∋ I} A_f ν_f / n_f
//! (n_f = 4 nodes of a quad facet, 3 of a triangle)
//! (m², ν_f the outward unit normal, reference geometry); on a mixed tet4/tet10 mesh
//! ([`Impactor::new_quadratic`]) a facet of a quadratic element gives its A_f ν_f in thirds
//! to its three mid-edge nodes and nothing to its corners, the consistent nodal load of a
//! uniform pressure on a straight 6-node triangle (∫ N_c dA = 0 at a corner, A/3 at a
//! mid-edge node; see `loads`), so that a pad pressing uniformly on a quadratic facet
//! loads its nodes as the pressure would, and a corner (lumped mass 1/36 of the element's,
//! against 4/27 for a mid-edge node) is not made a stiff contact spring. The candidates
//! are the nodes that carry some facet's area: the corners of quadratic facets take part
//! only where they are also a node of a linear facet. The pad presses on its area
//! projected on the contact normal, A_I = max(0, −S_I · m_I): for a smooth surface this is
//! the nodal area times cos θ, and for the voxel staircase it is the projected area of the
//! steps, i.e. that of the smooth surface they approximate (not √2–√3 times more). The
//! nodal contact force on the body is f_I = p_I A_I m_I (N); the total force on the body is
//! F = Σ_I f_I and the impactor feels −F.
//!
//! **Time integration** (with the solver's leapfrog; [`super::Model::step`]). At t_n the
//! forces use x^n and the half-step velocities v^{n−1/2}, V^{n−1/2} (v^0, V^0 on the first
//! step); then V^{n+1/2} = V^{n−1/2} − Δt_v F/M and X^{n+1} = X^n + Δt V^{n+1/2}, Δt_v = Δt
//! (Δt/2 on the first step), exactly as the nodes. The momentum of impactor plus body is
//! therefore conserved to round-off (the pair of forces is equal and opposite at every step).
//!
//! **Energy.** The work absorbed by the pad over a step is the negative of the work of the
//! contact forces on both bodies, ΔW_pad = Δt_v (Σ_I f_I · v̄_I − F · V̄), v̄ the mean of
//! the two half-step velocities ([`super::Energies::pad_work`]); with the impactor's
//! kinetic energy ½ M |V|² it closes the energy balance exactly, as the nodal terms do. The
//! elastic part stored at the last contact evaluation is Σ_I A_I e(g_I)
//! ([`ImpactorState::pad_stored`]); the rest of the pad work is dissipated by the damper
//! (and by the discrete time step, which is what the undamped tests measure).
//!
//! **Stability.** A contact node adds the stiffness dp/dg A_I to its mass m_I, which is
//! stable while dp/dg A_I ≤ (2/Δt)² m_I; [`Impactor::max_stable_stiffness_ratio`] reports
//! the largest ratio for a given penetration so that a pad can be checked against a mesh.
//!
//! **Impact site** ([`impact_site`]): the exterior node farthest along −d among those within
//! a tolerance of the line through the mass centre along the impact direction d.

use serde::{Deserialize, Serialize};

use super::loads::{bad, finite3, LoadError};
use crate::geom::{dot, norm, sub};
use crate::mesh::Facet;

/// Hunt–Crossley pad law per unit area: p(g, ġ) = E (g/h)^k max(0, 1 + c ġ) for g > 0
/// (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PadLaw {
    /// Pad modulus E (Pa): the pressure at g = h without damping.
    pub modulus: f64,
    /// Reference thickness h (m) normalising the penetration.
    pub thickness: f64,
    /// Exponent k ≥ 1 (1: linear spring per unit area).
    pub exponent: f64,
    /// Hunt–Crossley damping coefficient c ≥ 0 (s/m).
    pub damping: f64,
}

impl PadLaw {
    /// A linear, undamped pad: p = (E/h) g (Pa), i.e. a spring of stiffness E A / h (N/m)
    /// per contact area A.
    pub fn linear(modulus: f64, thickness: f64) -> Self {
        Self {
            modulus,
            thickness,
            exponent: 1.0,
            damping: 0.0,
        }
    }

    /// The padded impactor of the Nahum experiment 37 (validation.md): 5.59 kg at
    /// 9.94 m/s onto the frontal bone of the default head, meant to give a force pulse of
    /// about 7.9 kN peak and 6–8 ms with an impulse of about 30 N·s (restitution ≈ 0.2 for
    /// the reduced mass of about 2.5 kg).
    ///
    /// Law and why: a linear pressure per unit area (k = 1) with E = 450 kPa over a
    /// reference thickness h = 25 mm (E/h = 18 MPa/m) and Hunt–Crossley damping
    /// c = 0.75 s/m. With a flat face on the curved forehead the contact area grows with
    /// the penetration δ, so the total force grows like δ² (as in a Hertz contact) while the
    /// pressure stays at a few hundred kPa (a foam pad); a purely linear total force with a
    /// 6 ms pulse would peak at about 13 kN. In Hunt–Crossley form the restitution depends
    /// on c v only (not on E): c v ≈ 7.5 at 9.94 m/s dissipates most of the ≈ 125 J of
    /// relative kinetic energy and gives the impulse of about 30 N·s (restitution ≈ 0.2);
    /// E then sets the peak and the duration. Tuned on the default head at 6 mm: taken as
    /// one rigid body the pulse would peak at 9.4 kN (impulse 30.2 N·s); the deformable
    /// head (scalp and skull compliance in series) gives 7.8 kN at 2.9 ms, 7.9 ms above
    /// 10 % of the peak (3.5 ms above half of it) and 32 N·s, restitution 0.21, over a
    /// loaded area of 97 cm² at the peak (examples/free_head_impact.rs prints both). A
    /// plausible pad, not the one of the experiment, whose properties are not documented
    /// here.
    pub fn nahum() -> Self {
        Self {
            modulus: 450.0e3,
            thickness: 0.025,
            exponent: 1.0,
            damping: 0.75,
        }
    }

    /// Checks E > 0, h > 0, k ≥ 1 and c ≥ 0 (all finite).
    pub fn validate(&self) -> Result<(), LoadError> {
        if !(self.modulus > 0.0 && self.modulus.is_finite()) {
            return Err(bad(
                "pad modulus",
                format!("{} Pa must be finite and > 0", self.modulus),
            ));
        }
        if !(self.thickness > 0.0 && self.thickness.is_finite()) {
            return Err(bad(
                "pad thickness",
                format!("{} m must be finite and > 0", self.thickness),
            ));
        }
        if !(self.exponent >= 1.0 && self.exponent.is_finite()) {
            return Err(bad(
                "pad exponent",
                format!("{} must be finite and ≥ 1", self.exponent),
            ));
        }
        if !(self.damping >= 0.0 && self.damping.is_finite()) {
            return Err(bad(
                "pad damping",
                format!("{} s/m must be finite and ≥ 0", self.damping),
            ));
        }
        Ok(())
    }

    /// Elastic pressure E (g/h)^k (Pa) at penetration g (m); 0 for g ≤ 0.
    #[inline]
    pub fn elastic_pressure(&self, g: f64) -> f64 {
        if g > 0.0 {
            let r = g / self.thickness;
            self.modulus
                * if self.exponent == 1.0 {
                    r
                } else {
                    r.powf(self.exponent)
                }
        } else {
            0.0
        }
    }

    /// Contact pressure p(g, ġ) = E (g/h)^k max(0, 1 + c ġ) (Pa) at penetration g (m) and
    /// closing rate ġ (m/s); 0 for g ≤ 0.
    #[inline]
    pub fn pressure(&self, g: f64, gdot: f64) -> f64 {
        self.elastic_pressure(g) * (1.0 + self.damping * gdot).max(0.0)
    }

    /// Stored elastic energy per unit area e(g) = E h (g/h)^{k+1} / (k + 1) (J/m²); 0 for
    /// g ≤ 0.
    #[inline]
    pub fn stored_energy(&self, g: f64) -> f64 {
        if g > 0.0 {
            self.elastic_pressure(g) * g / (self.exponent + 1.0)
        } else {
            0.0
        }
    }

    /// Tangent stiffness per unit area ∂p/∂g = k E (g/h)^{k−1} / h · max(0, 1 + c ġ)
    /// (Pa/m) at penetration g (m) and closing rate ġ (m/s); for g ≤ 0 the limit g → 0⁺.
    pub fn stiffness(&self, g: f64, gdot: f64) -> f64 {
        let r = (g.max(0.0) / self.thickness).powf(self.exponent - 1.0);
        self.exponent * self.modulus / self.thickness * r * (1.0 + self.damping * gdot).max(0.0)
    }
}

/// The shape of the impactor's face (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ImpactorFace {
    /// An infinite plane through the impactor's position with unit normal `normal`
    /// pointing from the impactor into the target (normalised on construction).
    Flat {
        /// Face normal (into the target).
        normal: [f64; 3],
    },
    /// A sphere of radius `radius` (m) centred at the impactor's position.
    Sphere {
        /// Radius R (m).
        radius: f64,
    },
}

/// A rigid impactor with a pad against the exterior nodes of a mesh (module doc). Part of
/// [`super::SolverConfig::impactor`]; its evolving state is [`ImpactorState`], held in
/// [`super::SolverState::impactor`].
#[derive(Debug, Clone, PartialEq)]
pub struct Impactor {
    mass: f64,
    position: [f64; 3],
    velocity: [f64; 3],
    face: ImpactorFace,
    pad: PadLaw,
    /// Candidate nodes (every node of a facet), ascending.
    nodes: Vec<u32>,
    /// Area vector S_I = Σ A_f ν_f / n_f of each candidate node (m²).
    area: Vec<[f64; 3]>,
}

/// The evolving state of the impactor (serde; inside [`super::SolverState::impactor`], so a
/// snapshot of the solver state restores it bit-identically).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImpactorState {
    /// Position X (m) of the face reference point (flat: a point of the plane; sphere:
    /// the centre) at t_n.
    pub position: [f64; 3],
    /// Velocity V (m/s): V^0 before the first step, V^{n−1/2} after step n.
    pub velocity: [f64; 3],
    /// Position at t0 (m).
    pub initial_position: [f64; 3],
    /// Contact force F (N) on the body at the last step's t_n (the impactor feels −F).
    pub force: [f64; 3],
    /// Number of nodes in contact at the last evaluation.
    pub contact_nodes: u32,
    /// Loaded (projected) contact area Σ A_I (m²) at the last evaluation.
    pub contact_area: f64,
    /// Largest penetration max g_I (m) at the last evaluation (0 without contact).
    pub max_penetration: f64,
    /// Elastic energy stored in the pad Σ A_I e(g_I) (J) at the last evaluation.
    pub pad_stored: f64,
}

impl ImpactorState {
    /// Displacement X − X0 (m) of the impactor since t0.
    pub fn displacement(&self) -> [f64; 3] {
        sub(self.position, self.initial_position)
    }
}

impl Impactor {
    /// An impactor of `mass` (kg) with its face reference point at `position` (m; module
    /// doc), initial velocity `velocity` (m/s), face `face` and pad `pad`, against the
    /// exterior `facets` of a mesh with reference `nodes` (m). Errors name the parameter:
    /// mass ≤ 0, non-finite vectors, a zero face normal, a radius ≤ 0, a bad pad law, a
    /// facet node out of range, or no facet.
    pub fn new(
        mass: f64,
        position: [f64; 3],
        velocity: [f64; 3],
        face: ImpactorFace,
        pad: PadLaw,
        nodes: &[[f64; 3]],
        facets: &[Facet],
    ) -> Result<Self, LoadError> {
        Self::new_quadratic(mass, position, velocity, face, pad, nodes, facets, &[])
    }

    /// As [`Self::new`] on a mixed-order mesh: a facet with mid-edge nodes in `midsides`
    /// (from [`super::loads::facet_midsides`], facet order; missing entries are linear
    /// facets) gives its area vector in thirds to its mid-edge nodes, not to its corners
    /// (module doc). Errors as [`Self::new`], and for a mid-edge node out of range.
    #[allow(clippy::too_many_arguments)]
    pub fn new_quadratic(
        mass: f64,
        position: [f64; 3],
        velocity: [f64; 3],
        face: ImpactorFace,
        pad: PadLaw,
        nodes: &[[f64; 3]],
        facets: &[Facet],
        midsides: &[Option<[u32; 3]>],
    ) -> Result<Self, LoadError> {
        if !(mass > 0.0 && mass.is_finite()) {
            return Err(bad(
                "impactor mass",
                format!("{mass} kg must be finite and > 0"),
            ));
        }
        if !finite3(position) {
            return Err(bad(
                "impactor position",
                format!("{position:?} is not finite"),
            ));
        }
        if !finite3(velocity) {
            return Err(bad(
                "impactor velocity",
                format!("{velocity:?} is not finite"),
            ));
        }
        let face = match face {
            ImpactorFace::Flat { normal } => {
                let l = norm(normal);
                if !(l > 0.0 && l.is_finite()) {
                    return Err(bad(
                        "impactor face normal",
                        format!("{normal:?} has no direction"),
                    ));
                }
                ImpactorFace::Flat {
                    normal: normal.map(|c| c / l),
                }
            }
            ImpactorFace::Sphere { radius } => {
                if !(radius > 0.0 && radius.is_finite()) {
                    return Err(bad(
                        "impactor sphere radius",
                        format!("{radius} m must be finite and > 0"),
                    ));
                }
                face
            }
        };
        pad.validate()?;
        if facets.is_empty() {
            return Err(bad("impactor target", "the mesh has no exterior facet"));
        }
        let mut s = vec![[0.0; 3]; nodes.len()];
        let mut used = vec![false; nodes.len()];
        for (k, f) in facets.iter().enumerate() {
            // Each node of a facet takes an equal share: 1/4 of a quad, 1/3 of a triangle;
            // a quadratic triangle gives its thirds to its mid-edge nodes.
            let carriers = match midsides.get(k).copied().flatten() {
                Some(m) => crate::mesh::FaceNodes::Tri(m),
                None => f.nodes,
            };
            let share = 1.0 / carriers.len() as f64;
            for &n in carriers.iter() {
                let a = s.get_mut(n as usize).ok_or_else(|| {
                    bad(
                        format!("facet {k}"),
                        format!("node {n} out of range ({} nodes)", nodes.len()),
                    )
                })?;
                for (ac, nc) in a.iter_mut().zip(f.normal) {
                    *ac += share * f.area * nc;
                }
                used[n as usize] = true;
            }
        }
        let mut cand = Vec::new();
        let mut area = Vec::new();
        for (i, (&u, a)) in used.iter().zip(&s).enumerate() {
            if u {
                cand.push(i as u32);
                area.push(*a);
            }
        }
        Ok(Self {
            mass,
            position,
            velocity,
            face,
            pad,
            nodes: cand,
            area,
        })
    }

    /// An impactor moving at `speed` (m/s) along the unit direction of `dir`, its face just
    /// touching the surface: flat (normal `dir`) with the plane through the candidate node
    /// farthest along −dir, or a sphere of `radius` through `site` (centre site − R d),
    /// moved back along d until no node is inside (it touches `site` when `site` is a
    /// surface node nothing else shadows, e.g. from [`impact_site`]). `radius: None` gives the
    /// flat face. Errors as [`Self::new`], and for a zero `dir` or a negative `speed`.
    #[allow(clippy::too_many_arguments)]
    pub fn touching(
        mass: f64,
        speed: f64,
        dir: [f64; 3],
        site: [f64; 3],
        radius: Option<f64>,
        pad: PadLaw,
        nodes: &[[f64; 3]],
        facets: &[Facet],
    ) -> Result<Self, LoadError> {
        let l = norm(dir);
        if !(l > 0.0 && l.is_finite()) {
            return Err(bad("impact direction", format!("{dir:?} has no direction")));
        }
        if !(speed >= 0.0 && speed.is_finite()) {
            return Err(bad(
                "impactor speed",
                format!("{speed} m/s must be finite and ≥ 0"),
            ));
        }
        if !finite3(site) {
            return Err(bad("impact site", format!("{site:?} is not finite")));
        }
        let d = dir.map(|c| c / l);
        let velocity = d.map(|c| speed * c);
        let face = match radius {
            None => ImpactorFace::Flat { normal: d },
            Some(radius) => ImpactorFace::Sphere { radius },
        };
        let mut imp = Self::new(mass, site, velocity, face, pad, nodes, facets)?;
        match face {
            ImpactorFace::Flat { .. } => {
                // Plane at min over the candidates of x · d.
                let mut best = f64::INFINITY;
                let mut at = site;
                for &n in &imp.nodes {
                    let x = nodes[n as usize];
                    let s = dot(x, d);
                    if s < best {
                        best = s;
                        at = x;
                    }
                }
                imp.position = at;
            }
            ImpactorFace::Sphere { radius } => {
                let mut lambda = radius;
                for _ in 0..100 {
                    let c = [0, 1, 2].map(|k| site[k] - lambda * d[k]);
                    let pen = imp
                        .nodes
                        .iter()
                        .map(|&n| radius - norm(sub(nodes[n as usize], c)))
                        .fold(f64::NEG_INFINITY, f64::max);
                    if pen <= 0.0 {
                        break;
                    }
                    lambda += pen;
                }
                imp.position = [0, 1, 2].map(|k| site[k] - lambda * d[k]);
            }
        }
        Ok(imp)
    }

    /// Mass M (kg).
    pub fn mass(&self) -> f64 {
        self.mass
    }
    /// Initial position X0 (m) of the face reference point.
    pub fn position(&self) -> [f64; 3] {
        self.position
    }
    /// Initial velocity V0 (m/s).
    pub fn velocity(&self) -> [f64; 3] {
        self.velocity
    }
    /// The face.
    pub fn face(&self) -> ImpactorFace {
        self.face
    }
    /// The pad law.
    pub fn pad(&self) -> PadLaw {
        self.pad
    }
    /// Candidate contact nodes (every exterior-facet node), ascending.
    pub fn nodes(&self) -> &[u32] {
        &self.nodes
    }
    /// Area vectors S_I (m²) of the candidate nodes (module doc).
    pub fn area_vectors(&self) -> &[[f64; 3]] {
        &self.area
    }

    /// The state at t0: initial position and velocity, no contact yet.
    pub fn initial_state(&self) -> ImpactorState {
        ImpactorState {
            position: self.position,
            velocity: self.velocity,
            initial_position: self.position,
            force: [0.0; 3],
            contact_nodes: 0,
            contact_area: 0.0,
            max_penetration: 0.0,
            pad_stored: 0.0,
        }
    }

    /// Checks that the candidate nodes exist in a mesh of `n_nodes` nodes.
    pub(crate) fn check_nodes(&self, n_nodes: usize) -> Result<(), LoadError> {
        match self.nodes.last() {
            Some(&n) if n as usize >= n_nodes => Err(bad(
                "impactor",
                format!("candidate node {n} out of range ({n_nodes} nodes)"),
            )),
            _ => Ok(()),
        }
    }

    /// Gap, contact normal and projected area of candidate `k` at current position `x`.
    #[inline]
    fn geometry(&self, k: usize, x: [f64; 3], at: [f64; 3]) -> (f64, [f64; 3], f64) {
        let (g, m) = match self.face {
            ImpactorFace::Flat { normal } => (dot(sub(at, x), normal), normal),
            ImpactorFace::Sphere { radius } => {
                let r = sub(x, at);
                let l = norm(r);
                if l > 0.0 {
                    (radius - l, r.map(|c| c / l))
                } else {
                    (0.0, [0.0; 3])
                }
            }
        };
        let a = (-dot(self.area[k], m)).max(0.0);
        (g, m, a)
    }

    /// Contact forces at t_n (module doc): from the reference `nodes` (m), displacements
    /// `u` (m) and velocities `v` (m/s, the last half step), writes f_I = p_I A_I m_I (N)
    /// into `force[k]` for candidate k (zero when not in contact) and the total F, the
    /// contact count, area, largest penetration and stored energy into `state`. Returns F.
    pub fn contact_forces(
        &self,
        state: &mut ImpactorState,
        nodes: &[[f64; 3]],
        u: &[[f64; 3]],
        v: &[[f64; 3]],
        force: &mut [[f64; 3]],
    ) -> [f64; 3] {
        let mut total = [0.0; 3];
        let (mut count, mut area, mut gmax, mut stored) = (0u32, 0.0, 0.0f64, 0.0);
        for (k, (&n, fk)) in self.nodes.iter().zip(force.iter_mut()).enumerate() {
            let n = n as usize;
            let x0 = nodes[n];
            let x = [x0[0] + u[n][0], x0[1] + u[n][1], x0[2] + u[n][2]];
            let (g, m, a) = self.geometry(k, x, state.position);
            if g > 0.0 && a > 0.0 {
                let gdot = dot(sub(state.velocity, v[n]), m);
                let p = self.pad.pressure(g, gdot);
                let f = m.map(|c| p * a * c);
                for c in 0..3 {
                    total[c] += f[c];
                }
                *fk = f;
                count += 1;
                area += a;
                gmax = gmax.max(g);
                stored += a * self.pad.stored_energy(g);
            } else {
                *fk = [0.0; 3];
            }
        }
        state.force = total;
        state.contact_nodes = count;
        state.contact_area = area;
        state.max_penetration = gmax;
        state.pad_stored = stored;
        total
    }

    /// Largest ratio dp/dg A_I Δt² / (4 m_I) over the candidate nodes at a uniform
    /// penetration `g` (m) and closing rate `gdot` (m/s), with the nodal masses `mass`
    /// (kg) and step `dt` (s): the contact is stable while it is ≤ 1 (module doc). The area
    /// is the projected A_I of the flat face, or |S_I| (the largest) for the sphere.
    pub fn max_stable_stiffness_ratio(&self, mass: &[f64], dt: f64, g: f64, gdot: f64) -> f64 {
        let kp = self.pad.stiffness(g, gdot);
        let mut worst: f64 = 0.0;
        for (k, &n) in self.nodes.iter().enumerate() {
            let a = match self.face {
                ImpactorFace::Flat { normal } => (-dot(self.area[k], normal)).max(0.0),
                ImpactorFace::Sphere { .. } => norm(self.area[k]),
            };
            if let Some(&m) = mass.get(n as usize) {
                worst = worst.max(kp * a * dt * dt / (4.0 * m));
            }
        }
        worst
    }
}

/// An impact site found by [`impact_site`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpactSite {
    /// The exterior node chosen.
    pub node: u32,
    /// Its reference position (m).
    pub point: [f64; 3],
    /// The mass centre c = Σ m_I X_I / Σ m_I (m).
    pub centre: [f64; 3],
}

/// The impact site for a blow along `dir` (normalised here): among the nodes of `facets`
/// within `tolerance` (m) of the line through the mass centre (from the nodal `mass`, kg, and
/// reference `nodes`, m) along `dir`, the one farthest along −dir, i.e. maximising
/// −(X_I − c) · d (the first surface point the blow meets on that line). Ties go to the
/// lowest node index. Errors on a zero `dir`, a tolerance ≤ 0, mismatched lengths, a facet
/// node out of range, or no node within the tolerance.
pub fn impact_site(
    nodes: &[[f64; 3]],
    facets: &[Facet],
    mass: &[f64],
    dir: [f64; 3],
    tolerance: f64,
) -> Result<ImpactSite, LoadError> {
    let l = norm(dir);
    if !(l > 0.0 && l.is_finite()) {
        return Err(bad("impact direction", format!("{dir:?} has no direction")));
    }
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(bad(
            "impact site tolerance",
            format!("{tolerance} m must be finite and > 0"),
        ));
    }
    if mass.len() != nodes.len() {
        return Err(bad(
            "impact site masses",
            format!("{} masses for {} nodes", mass.len(), nodes.len()),
        ));
    }
    let d = dir.map(|c| c / l);
    let total: f64 = mass.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        return Err(bad(
            "impact site masses",
            format!("total {total} kg must be finite and > 0"),
        ));
    }
    let mut centre = [0.0; 3];
    for (x, &m) in nodes.iter().zip(mass) {
        for c in 0..3 {
            centre[c] += m * x[c];
        }
    }
    centre = centre.map(|c| c / total);
    let mut on_surface = vec![false; nodes.len()];
    for (k, f) in facets.iter().enumerate() {
        for &n in &f.nodes {
            *on_surface.get_mut(n as usize).ok_or_else(|| {
                bad(
                    format!("facet {k}"),
                    format!("node {n} out of range ({} nodes)", nodes.len()),
                )
            })? = true;
        }
    }
    let mut best: Option<(u32, f64)> = None;
    for (i, x) in nodes.iter().enumerate() {
        if !on_surface[i] {
            continue;
        }
        let r = sub(*x, centre);
        let s = -dot(r, d);
        let off = (dot(r, r) - s * s).max(0.0).sqrt();
        if off <= tolerance && best.is_none_or(|(_, b)| s > b) {
            best = Some((i as u32, s));
        }
    }
    let (node, _) = best.ok_or_else(|| {
        bad(
            "impact site",
            format!(
                "no exterior node within {tolerance} m of the line through the mass centre \
                 {centre:?} m along {d:?}"
            ),
        )
    })?;
    Ok(ImpactSite {
        node,
        point: nodes[node as usize],
        centre,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::block;
    use crate::solver::explicit::Mesh;
    use crate::solver::loads::exterior_facets;

    /// One 0.02 × 0.03 × 0.01 m hexahedron: nodes and exterior facets.
    fn brick() -> (Vec<[f64; 3]>, Vec<Facet>) {
        let n = [1, 1, 1];
        let mesh = Mesh {
            nodes: block::nodes(n, [0.02, 0.03, 0.01]),
            hex: block::hexahedra(n),
            hex_material: vec![0],
            ..Mesh::default()
        };
        let f = exterior_facets(&mesh);
        (mesh.nodes, f)
    }

    #[test]
    fn pad_law_values() {
        let lin = PadLaw::linear(2e5, 0.01);
        assert_eq!(lin.pressure(0.002, 0.0), 2e5 * 0.2);
        assert_eq!(lin.pressure(-0.001, 5.0), 0.0);
        assert_eq!(lin.pressure(0.0, 5.0), 0.0);
        assert!((lin.stored_energy(0.002) - 0.5 * 2e7 * 0.002 * 0.002).abs() < 1e-12);
        assert_eq!(lin.stiffness(0.004, 0.0), 2e7);
        let hc = PadLaw {
            modulus: 1e5,
            thickness: 0.02,
            exponent: 1.5,
            damping: 0.4,
        };
        let g = 0.005;
        let pe = 1e5 * 0.25f64.powf(1.5);
        assert!((hc.pressure(g, 2.0) - pe * 1.8).abs() < 1e-9 * pe);
        // Opening fast enough: 1 + c ġ < 0 gives no (adhesive) pressure.
        assert_eq!(hc.pressure(g, -3.0), 0.0);
        assert!((hc.pressure(g, -1.0) - pe * 0.6).abs() < 1e-9 * pe);
        // Stored energy is the integral of the elastic pressure (Simpson, fine).
        let n = 2000;
        let mut int = 0.0;
        for i in 0..n {
            let (a, b) = (g * i as f64 / n as f64, g * (i + 1) as f64 / n as f64);
            int += (b - a) / 6.0
                * (hc.elastic_pressure(a)
                    + 4.0 * hc.elastic_pressure(0.5 * (a + b))
                    + hc.elastic_pressure(b));
        }
        assert!((hc.stored_energy(g) - int).abs() < 1e-9 * int);
        // Stiffness is the derivative of the pressure.
        let d = 1e-7;
        let num = (hc.pressure(g + d, 1.0) - hc.pressure(g - d, 1.0)) / (2.0 * d);
        assert!((hc.stiffness(g, 1.0) / num - 1.0).abs() < 1e-6);
        PadLaw::nahum().validate().unwrap();
        for bad_law in [
            PadLaw::linear(0.0, 0.01),
            PadLaw::linear(1e5, -1.0),
            PadLaw {
                exponent: 0.5,
                ..PadLaw::linear(1e5, 0.01)
            },
            PadLaw {
                damping: f64::NAN,
                ..PadLaw::linear(1e5, 0.01)
            },
        ] {
            assert!(bad_law.validate().is_err(), "{bad_law:?}");
        }
    }

    /// A pad pressed uniformly (penetration g everywhere) on the bottom facet of one
    /// straight tet10 loads it as a uniform pressure p = E g / h on a 6-node triangle
    /// would: p A / 3 on each mid-edge node, nothing on the corners (a corner-only contact
    /// would put p A / 3 on the corners instead).
    #[test]
    fn a_quadratic_facet_is_pressed_through_its_mid_edge_nodes() {
        use crate::mesh::{FaceNodes, MixedTets, TET10_EDGES};
        use crate::solver::loads::facet_midsides;
        let l = 0.01;
        let mut nodes = vec![[0.0, 0.0, 0.0], [l, 0.0, 0.0], [0.0, l, 0.0], [0.0, 0.0, l]];
        for [a, b] in TET10_EDGES {
            nodes.push([0, 1, 2].map(|c| 0.5 * (nodes[a][c] + nodes[b][c])));
        }
        let mixed = MixedTets {
            corners: vec![[0, 1, 2, 3]],
            midside: vec![Some([4, 5, 6, 7, 8, 9])],
        };
        let area = 0.5 * l * l;
        // The bottom face z = 0, counter-clockwise seen from below (outward normal −z).
        let facets = vec![Facet {
            element: 0,
            face: 0,
            nodes: FaceNodes::Tri([0, 2, 1]),
            normal: [0.0, 0.0, -1.0],
            area,
        }];
        let mid = facet_midsides(&facets, &mixed).unwrap();
        assert_eq!(mid, vec![Some([6, 5, 4])]);
        let pad = PadLaw::linear(1e5, 0.01);
        let g = 1e-3;
        let face = ImpactorFace::Flat {
            normal: [0.0, 0.0, 1.0],
        };
        let imp = Impactor::new_quadratic(
            1.0,
            [0.0, 0.0, g],
            [0.0; 3],
            face,
            pad,
            &nodes,
            &facets,
            &mid,
        )
        .unwrap();
        assert_eq!(imp.nodes(), &[4, 5, 6]);
        let mut st = imp.initial_state();
        let zero = vec![[0.0; 3]; nodes.len()];
        let mut f = vec![[0.0; 3]; imp.nodes().len()];
        let total = imp.contact_forces(&mut st, &nodes, &zero, &zero, &mut f);
        let p = 1e5 * g / 0.01;
        for fk in &f {
            assert!((fk[2] - p * area / 3.0).abs() < 1e-12 * p * area, "{fk:?}");
            assert_eq!((fk[0], fk[1]), (0.0, 0.0));
        }
        assert!((total[2] - p * area).abs() < 1e-12 * p * area);
        assert!((st.contact_area - area).abs() < 1e-15);
        // The linear form of the same facet presses its corners.
        let lin = Impactor::new(1.0, [0.0, 0.0, g], [0.0; 3], face, pad, &nodes, &facets).unwrap();
        assert_eq!(lin.nodes(), &[0, 1, 2]);
    }

    #[test]
    fn projected_areas_and_flat_contact_forces() {
        let (nodes, facets) = brick();
        let pad = PadLaw::linear(1e5, 0.01);
        let imp = Impactor::new(
            2.0,
            [0.0, 0.0, 0.0105],
            [0.0, 0.0, -1.0],
            ImpactorFace::Flat {
                normal: [0.0, 0.0, -2.0],
            },
            pad,
            &nodes,
            &facets,
        )
        .unwrap();
        assert_eq!(imp.nodes(), &[0, 1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(
            imp.face(),
            ImpactorFace::Flat {
                normal: [0.0, 0.0, -1.0]
            }
        );
        // Area vectors: (±a_yz/4, ±a_xz/4, ±a_xy/4) for a corner node.
        let s6 = imp.area_vectors()[7]; // node 7 = (0.02, 0.03, 0.01)
        let want = [0.03 * 0.01 / 4.0, 0.02 * 0.01 / 4.0, 0.02 * 0.03 / 4.0];
        for c in 0..3 {
            assert!((s6[c] - want[c]).abs() < 1e-15, "{s6:?}");
        }
        // Plane 0.5 mm below the top, top nodes (z = 0.01) penetrate by 0.5 mm; the top
        // nodes move down at 0.2 m/s (closing rate 0.8 m/s, undamped: no effect).
        let mut st = imp.initial_state();
        st.position = [0.0, 0.0, 0.0095];
        let u = vec![[0.0; 3]; 8];
        let mut v = vec![[0.0; 3]; 8];
        for vi in v.iter_mut().skip(4) {
            *vi = [0.0, 0.0, -0.2];
        }
        let mut f = vec![[0.0; 3]; 8];
        let total = imp.contact_forces(&mut st, &nodes, &u, &v, &mut f);
        let a = 0.02 * 0.03;
        let fz = -1e5 * 0.05 * a;
        assert!((total[2] - fz).abs() < 1e-12 * fz.abs(), "{total:?}");
        assert_eq!(total[0], 0.0);
        for (i, fi) in f.iter().enumerate() {
            if i < 4 {
                assert_eq!(*fi, [0.0; 3]);
            } else {
                assert!((fi[2] - 0.25 * fz).abs() < 1e-12);
            }
        }
        assert_eq!(st.contact_nodes, 4);
        assert!((st.contact_area - a).abs() < 1e-15);
        assert!((st.max_penetration - 0.0005).abs() < 1e-15);
        assert!((st.pad_stored / (a * pad.stored_energy(0.0005)) - 1.0).abs() < 1e-12);
        assert_eq!(st.force, total);
        // Stability ratio: E/h A_I Δt² / (4 m).
        let mass = vec![1e-3; 8];
        let r = imp.max_stable_stiffness_ratio(&mass, 1e-5, 0.001, 0.0);
        assert!((r - 1e7 * a / 4.0 * 1e-10 / 4e-3).abs() < 1e-15);
    }

    #[test]
    fn sphere_contact_pushes_radially() {
        let (nodes, facets) = brick();
        let pad = PadLaw::linear(1e5, 0.01);
        // Centre 9 mm above top corner node 7 (0.02, 0.03, 0.01), radius 10 mm.
        let c = [0.02, 0.03, 0.019];
        let imp = Impactor::new(
            1.0,
            c,
            [0.0; 3],
            ImpactorFace::Sphere { radius: 0.01 },
            pad,
            &nodes,
            &facets,
        )
        .unwrap();
        let mut st = imp.initial_state();
        let z = vec![[0.0; 3]; 8];
        let mut f = vec![[0.0; 3]; 8];
        let total = imp.contact_forces(&mut st, &nodes, &z, &z, &mut f);
        assert_eq!(st.contact_nodes, 1);
        // g = 1 mm, normal −z, projected area a_xy/4.
        let fz = -1e7 * 0.001 * (0.02 * 0.03 / 4.0);
        assert!((total[2] - fz).abs() < 1e-12, "{total:?}");
        assert!(total[0].abs() < 1e-15 && total[1].abs() < 1e-15);
        assert_eq!(f[7], total);
        // Off-axis: the force points from the centre to the node.
        let imp2 = Impactor::new(
            1.0,
            [0.015, 0.03, 0.015],
            [0.0; 3],
            ImpactorFace::Sphere { radius: 0.01 },
            pad,
            &nodes,
            &facets,
        )
        .unwrap();
        let mut st2 = imp2.initial_state();
        imp2.contact_forces(&mut st2, &nodes, &z, &z, &mut f);
        let m = [0.005, 0.0, -0.005].map(|x: f64| x / 0.005f64.hypot(0.005));
        let f6 = f[7];
        let l = norm(f6);
        assert!(l > 0.0);
        for k in 0..3 {
            assert!((f6[k] / l - m[k]).abs() < 1e-12, "{f6:?}");
        }
    }

    #[test]
    fn touching_places_the_face_on_the_surface() {
        let (nodes, facets) = brick();
        let pad = PadLaw::linear(1e5, 0.01);
        let d = [0.0, -1.0, -1.0];
        let flat = Impactor::touching(1.0, 2.0, d, [0.01; 3], None, pad, &nodes, &facets).unwrap();
        // The first nodes met along d = −(y + z)/√2 are (·, 0.03, 0.01): node 6 (x = 0) first.
        assert_eq!(flat.position(), [0.0, 0.03, 0.01]);
        let s = std::f64::consts::FRAC_1_SQRT_2;
        assert!((flat.velocity()[1] + 2.0 * s).abs() < 1e-15);
        let mut st = flat.initial_state();
        let z = vec![[0.0; 3]; 8];
        let mut f = vec![[0.0; 3]; 8];
        assert_eq!(
            flat.contact_forces(&mut st, &nodes, &z, &z, &mut f),
            [0.0; 3]
        );
        let sph = Impactor::touching(
            1.0,
            2.0,
            [0.0, 0.0, -1.0],
            [0.02, 0.03, 0.01],
            Some(0.05),
            pad,
            &nodes,
            &facets,
        )
        .unwrap();
        let c = sph.position();
        assert!((c[0] - 0.02).abs() + (c[1] - 0.03).abs() + (c[2] - 0.06).abs() < 1e-15);
        // Touches node 7 without penetration.
        let min = nodes
            .iter()
            .map(|x| norm(sub(*x, c)))
            .fold(f64::INFINITY, f64::min);
        assert!((0.05..0.05 + 1e-9).contains(&min), "{min}");
        assert!(Impactor::touching(1.0, -1.0, d, [0.0; 3], None, pad, &nodes, &facets).is_err());
        assert!(
            Impactor::touching(1.0, 1.0, [0.0; 3], [0.0; 3], None, pad, &nodes, &facets).is_err()
        );
    }

    #[test]
    fn bad_impactors_are_rejected() {
        let (nodes, facets) = brick();
        let pad = PadLaw::linear(1e5, 0.01);
        let flat = ImpactorFace::Flat {
            normal: [0.0, 0.0, -1.0],
        };
        let mk = |m: f64, x: [f64; 3], face: ImpactorFace, f: &[Facet]| {
            Impactor::new(m, x, [0.0; 3], face, pad, &nodes, f)
        };
        assert!(mk(0.0, [0.0; 3], flat, &facets).is_err());
        assert!(mk(1.0, [f64::NAN, 0.0, 0.0], flat, &facets).is_err());
        assert!(mk(
            1.0,
            [0.0; 3],
            ImpactorFace::Flat { normal: [0.0; 3] },
            &facets
        )
        .is_err());
        assert!(mk(
            1.0,
            [0.0; 3],
            ImpactorFace::Sphere { radius: -1.0 },
            &facets
        )
        .is_err());
        assert!(mk(1.0, [0.0; 3], flat, &[]).is_err());
        let mut f = facets.clone();
        let mut n = f[0].nodes.as_slice().to_vec();
        n[0] = 99;
        f[0].nodes = crate::mesh::FaceNodes::Quad([n[0], n[1], n[2], n[3]]);
        let e = mk(1.0, [0.0; 3], flat, &f).unwrap_err().to_string();
        assert!(e.contains("facet 0") && e.contains("99"), "{e}");
    }

    #[test]
    fn impact_site_on_a_block() {
        // 4 × 4 × 2 block of 10 mm cells; uniform masses: the centre is the box centre.
        let n = [4, 4, 2];
        let mesh = Mesh {
            nodes: block::nodes(n, [0.04, 0.04, 0.02]),
            hex: block::hexahedra(n),
            hex_material: vec![0; 32],
            ..Mesh::default()
        };
        let facets = exterior_facets(&mesh);
        let mass = vec![1.0; mesh.nodes.len()];
        // A blow downwards meets the top face at the centre column first.
        let s = impact_site(&mesh.nodes, &facets, &mass, [0.0, 0.0, -3.0], 0.001).unwrap();
        assert_eq!(s.node, block::node_index(n, 2, 2, 2));
        assert_eq!(s.point, [0.02, 0.02, 0.02]);
        for c in 0..3 {
            assert!((s.centre[c] - [0.02, 0.02, 0.01][c]).abs() < 1e-15);
        }
        // Diagonal blow from +x+z: within 8 mm of the line, the top edge x = 0.04 wins.
        let s = impact_site(&mesh.nodes, &facets, &mass, [-1.0, 0.0, -1.0], 0.008).unwrap();
        assert_eq!(s.point, [0.04, 0.02, 0.02]);
        // Heavier nodes at x = 0 move the centre.
        let mut m2 = mass.clone();
        for (i, x) in mesh.nodes.iter().enumerate() {
            if x[0] == 0.0 {
                m2[i] = 3.0;
            }
        }
        let s = impact_site(&mesh.nodes, &facets, &m2, [0.0, 0.0, -1.0], 0.006).unwrap();
        assert!((s.centre[0] - 0.1 / 7.0).abs() < 1e-12, "{:?}", s.centre);
        assert_eq!(s.point, [0.01, 0.02, 0.02]);
        assert!(impact_site(&mesh.nodes, &facets, &mass, [0.0; 3], 0.001).is_err());
        assert!(impact_site(&mesh.nodes, &facets, &mass, [0.0, 0.0, 1.0], 0.0).is_err());
        assert!(impact_site(&mesh.nodes, &facets, &mass[1..], [0.0, 0.0, 1.0], 0.01).is_err());
        // No exterior node within 1 µm of this line (it leaves through x = 0 and x = 0.04
        // at (0, 0.014, 0.008) and (0.04, 0.026, 0.012), no grid points).
        let e = impact_site(&mesh.nodes, &facets, &mass, [1.0, 0.3, 0.1], 1e-6).unwrap_err();
        assert!(e.to_string().contains("no exterior node"), "{e}");
    }
}
