//! Variable mass scaling during the run ([`super::MassScaling::variable`], as Abaqus/Explicit
//! variable mass scaling and LS-DYNA's DT2MS < 0).
//!
//! **Rule.** At set-up every element with s Δt_e < Δt* gets the time scale
//! q_e = Δt*/(s Δt_e) = sqrt(ρ′_e/ρ_e) (module doc of [`super`]). As the mesh deforms an
//! element's natural step Δt_e (its current characteristic length over its wave speed)
//! falls; [`Model::update_time_step`] then re-scales every element whose scaled step
//! s Δt_e q_e is below Δt* (1 − [`TOLERANCE`]) to q′_e = Δt*/(s Δt_e), exactly the target,
//! adding Δm_e = m0_e (q′_e² − q_e²) (m0_e = ρ_e V0_e, kg) to its nodes by the element's own
//! lumping rule (1/n for hexahedra and tetrahedra, the shell's and the quadratic
//! tetrahedron's mass fractions), the slave shares of mid-side ties going ½ to each end.
//! The time step therefore stays at Δt*. Mass is never removed.
//!
//! **Momentum.** A node whose mass goes from m to m′ = m + Δm keeps its momentum: the
//! free components of its half-step velocity become v′ = (m/m′) v (a prescribed component
//! keeps its value). The kinetic energy falls by ½ m |v|² (1 − m/m′) (it rises by ½ Δm v²
//! on a prescribed component); the sum over all changes is [`super::Energies::mass_scaling`],
//! and the energy balance reads K + K_imp + W_int + W_pad + W_ms = W_ext + K0 + K0_imp.
//! With the leapfrog's kinetic energy taken at the re-scaled velocities the balance stays
//! exact (the next step's work uses the new masses on both half-step velocities).
//!
//! **State.** The elements re-scaled so far and their q are [`SolverState::rescaled`]
//! (sorted by element in the scaling order: hexahedra, tetrahedra, shells, quadratic
//! tetrahedra) and the nodes whose mass changed, with that mass, are
//! [`SolverState::rescaled_nodes`], so a serde snapshot carries them;
//! [`Model::adopt_state`] rebuilds the masses of a restored snapshot from the set-up
//! scaling and these lists (the nodal masses bit for bit, so a resumed run repeats), and
//! [`Model::step`] refuses a state whose list differs from the model's. The
//! [`MassScalingReport`] ([`Model::mass_scaling`]) always describes the current masses:
//! its added mass, per-material shares, counts and largest density ratio include the
//! run-time additions, with one warning when the added fraction first exceeds the limit.

use rayon::prelude::*;

use super::{MassScalingReport, Model, SolverState};
use crate::material::SolidMaterial;
use crate::solver::error::{invalid, SolverError};

/// Relative shortfall of an element's scaled step below the target that triggers its
/// re-scaling (1e−3: smaller drifts are covered by the safety factor and start no mass
/// change).
pub const TOLERANCE: f64 = 1e-3;

/// The scaling at set-up, kept to rebuild the masses of a restored state.
#[derive(Debug, Clone)]
pub(super) struct Setup {
    pub(super) time_scale: Vec<f64>,
    pub(super) added_mass: Vec<f64>,
    pub(super) mass: Vec<f64>,
    pub(super) report: Option<MassScalingReport>,
}

/// What an element of the scaling order is.
pub(super) enum Owner {
    /// A solid of material index m.
    Solid(usize),
    /// A membrane shell of membrane material index m.
    Shell(usize),
}

impl Model {
    /// Number of elements in the scaling order (hexahedra, tetrahedra, shells, quadratic
    /// tetrahedra).
    pub(super) fn scaling_len(&self) -> usize {
        self.mesh.hex.len() + self.mesh.tet.len() + self.shells.len() + self.mesh.tet10.len()
    }

    /// Unscaled natural step (s) of element `g` of the scaling order at displacement `u`
    /// (0 for an inverted element).
    pub(super) fn natural_step_of(&self, g: usize, u: &[[f64; 3]]) -> f64 {
        let nh = self.mesh.hex.len();
        let ne = nh + self.mesh.tet.len();
        let ns = self.shells.len();
        if g < nh {
            self.hex_natural_step(g, u)
        } else if g < ne {
            self.tet_natural_step(g - nh, u)
        } else if g < ne + ns {
            self.shells.natural_step(g - ne, &self.mesh.nodes, u)
        } else {
            self.tet10_natural_step(g - ne - ns, u)
        }
    }

    /// Unscaled mass ρ V0 (kg) and owner of element `g` of the scaling order.
    pub(super) fn element_mass0(&self, g: usize) -> (f64, Owner) {
        let nh = self.mesh.hex.len();
        let ne = nh + self.mesh.tet.len();
        let ns = self.shells.len();
        if g < nh {
            let m = self.mesh.hex_material[g] as usize;
            (
                self.materials[m].density() * self.hex_v0[g],
                Owner::Solid(m),
            )
        } else if g < ne {
            let m = self.mesh.tet_material[g - nh] as usize;
            (
                self.materials[m].density() * self.tet_v0[g - nh],
                Owner::Solid(m),
            )
        } else if g < ne + ns {
            let sh = g - ne;
            (self.shells.mass(sh), Owner::Shell(self.shells.material(sh)))
        } else {
            let e = g - ne - ns;
            let m = self.mesh.tet10_material[e] as usize;
            (
                self.materials[m].density() * self.tet10_v0[e],
                Owner::Solid(m),
            )
        }
    }

    /// Adds the mass `dm` (kg) of element `g` to `out` (per node) by the element's lumping
    /// rule, as at set-up.
    fn lump_added(&self, g: usize, dm: f64, out: &mut [f64]) {
        let nh = self.mesh.hex.len();
        let ne = nh + self.mesh.tet.len();
        let ns = self.shells.len();
        if g < nh {
            for &n in &self.mesh.hex[g] {
                out[n as usize] += dm / 8.0;
            }
        } else if g < ne {
            for &n in &self.mesh.tet[g - nh] {
                out[n as usize] += dm / 4.0;
            }
        } else if g < ne + ns {
            let sh = g - ne;
            for (&n, &w) in self.shells.nodes(sh).iter().zip(self.shells.fractions(sh)) {
                out[n as usize] += dm * w;
            }
        } else {
            let e = g - ne - ns;
            let m0 = self.element_mass0(g).0;
            for (&n, &mi) in self.mesh.tet10[e].iter().zip(&self.tet10_mass[e]) {
                out[n as usize] += dm * mi / m0;
            }
        }
    }

    /// Sets element `g`'s time scale to `q` (≥ its current one), adding its mass to
    /// `delta` (per node) and to the report; returns the added mass (kg).
    pub(super) fn raise_scale(&mut self, g: usize, q: f64, delta: &mut [f64]) -> f64 {
        let q0 = self.time_scale[g];
        let (m0, owner) = self.element_mass0(g);
        let dm = m0 * (q * q - q0 * q0);
        self.time_scale[g] = q;
        self.added_mass[g] += dm;
        self.lump_added(g, dm, delta);
        let nh = self.mesh.hex.len();
        let nt = self.mesh.tet.len();
        if let Some(r) = self.scaling_report.as_mut() {
            r.added_mass += dm;
            r.added_fraction = if r.original_mass > 0.0 {
                r.added_mass / r.original_mass
            } else {
                0.0
            };
            r.max_density_ratio = r.max_density_ratio.max(q * q);
            match owner {
                Owner::Solid(m) => r.added_per_material[m] += dm,
                Owner::Shell(m) => r.added_per_membrane[m] += dm,
            }
            if q0 == 1.0 {
                match g {
                    g if g < nh => r.scaled_hex += 1,
                    g if g < nh + nt => r.scaled_tet += 1,
                    g if g < nh + nt + self.shells.len() => r.scaled_shells += 1,
                    _ => r.scaled_tet += 1,
                }
            }
        }
        dm
    }

    /// The slave shares of `delta` (per node) to their tie ends, ½ each, in tie order.
    fn tie_shares(&self, delta: &mut [f64]) {
        for t in &self.mesh.ties {
            let d = std::mem::replace(&mut delta[t.node as usize], 0.0);
            delta[t.ends[0] as usize] += 0.5 * d;
            delta[t.ends[1] as usize] += 0.5 * d;
        }
    }

    /// Merges the sorted `new` entries into the sorted `list` (a new value replaces an
    /// old one of the same index).
    fn merge(list: &mut Vec<(u32, f64)>, new: &[(u32, f64)]) {
        let old = std::mem::take(list);
        list.reserve(old.len() + new.len());
        let (mut a, mut b) = (old.iter().peekable(), new.iter().peekable());
        loop {
            match (a.peek(), b.peek()) {
                (Some(x), Some(y)) if x.0 < y.0 => list.push(*a.next().unwrap()),
                (Some(x), Some(y)) if x.0 == y.0 => {
                    a.next();
                    list.push(*b.next().unwrap());
                }
                (_, Some(_)) => list.push(*b.next().unwrap()),
                (Some(_), None) => list.push(*a.next().unwrap()),
                (None, None) => break,
            }
        }
    }

    /// Variable mass scaling at the state's displacement (module doc); nothing without it.
    /// Returns the stable step min_e Δt_e q_e (s) after the re-scaling (as
    /// [`Model::stable_time_step`], from the same scan; 0 with an inverted element), or
    /// `None` without variable mass scaling.
    pub(super) fn rescale_masses(&mut self, state: &mut SolverState) -> Option<f64> {
        let ms = self.config.mass_scaling.filter(|ms| ms.variable)?;
        let s = self.config.safety;
        let limit = ms.target_dt * (1.0 - TOLERANCE);
        let u = &state.displacement;
        // One scan: the elements to re-scale (in element order) and the smallest scaled
        // step after re-scaling.
        type Acc = (f64, Vec<(usize, f64)>);
        let (stable, mut low): Acc = (0..self.scaling_len())
            .into_par_iter()
            .fold(
                || (f64::INFINITY, Vec::new()),
                |(m, mut v): Acc, g| {
                    let nat = self.natural_step_of(g, u);
                    let q = self.time_scale[g];
                    if !(nat > 0.0 && nat.is_finite()) {
                        return (0.0, v);
                    }
                    if s * nat * q < limit {
                        let q1 = ms.target_dt / (s * nat);
                        v.push((g, q1));
                        (m.min(nat * q1), v)
                    } else {
                        (m.min(nat * q), v)
                    }
                },
            )
            .reduce(
                || (f64::INFINITY, Vec::new()),
                |(m1, mut v1): Acc, (m2, v2): Acc| {
                    v1.extend(v2);
                    (m1.min(m2), v1)
                },
            );
        low.sort_unstable_by_key(|&(g, _)| g);
        if low.is_empty() {
            return Some(stable);
        }
        let mut delta = vec![0.0; self.mass.len()];
        let before = self
            .scaling_report
            .as_ref()
            .map_or(0.0, |r| r.added_fraction);
        for &(g, q) in &low {
            self.raise_scale(g, q, &mut delta);
        }
        let new: Vec<(u32, f64)> = low.iter().map(|&(g, q)| (g as u32, q)).collect();
        Self::merge(&mut self.rescaled, &new);
        self.tie_shares(&mut delta);
        let mut removed = 0.0;
        let mut nodes = Vec::new();
        for (n, &dm) in delta.iter().enumerate() {
            if dm <= 0.0 {
                continue;
            }
            let m = self.mass[n];
            let m1 = m + dm;
            let v = &mut state.velocity[n];
            for (d, vd) in v.iter_mut().enumerate() {
                let k0 = 0.5 * m * *vd * *vd;
                if self.bc_mask[n] & (1 << d) == 0 {
                    *vd *= m / m1;
                }
                removed += k0 - 0.5 * m1 * *vd * *vd;
            }
            self.mass[n] = m1;
            nodes.push((n as u32, m1));
        }
        Self::merge(&mut self.rescaled_nodes, &nodes);
        state.energies.mass_scaling += removed;
        state.energies.kinetic -= removed;
        state.rescaled.clone_from(&self.rescaled);
        state.rescaled_nodes.clone_from(&self.rescaled_nodes);
        self.warn_if_crossed(before, state.time());
        Some(stable)
    }

    /// One report warning when the added fraction has just crossed the limit (from
    /// `before`), at time `time` (s).
    fn warn_if_crossed(&mut self, before: f64, time: f64) {
        let Some(ms) = self.config.mass_scaling else {
            return;
        };
        if let Some(r) = self.scaling_report.as_mut() {
            if before <= ms.warn_above && r.added_fraction > ms.warn_above {
                r.warnings.push(format!(
                    "variable mass scaling to Δt = {:e} s raised the added mass to {:e} kg, \
                     {:.4} % of the model's {:e} kg at t = {:e} s (above the {:.4} % limit; \
                     density ratio up to {:.4})",
                    ms.target_dt,
                    r.added_mass,
                    100.0 * r.added_fraction,
                    r.original_mass,
                    time,
                    100.0 * ms.warn_above,
                    r.max_density_ratio
                ));
            }
        }
    }

    /// Errors when `state` carries a run-time re-scaling other than this model's masses.
    pub(super) fn check_rescaled(&self, state: &SolverState) -> Result<(), SolverError> {
        if state.rescaled.len() != self.rescaled.len()
            || state.rescaled_nodes.len() != self.rescaled_nodes.len()
            || state.rescaled != self.rescaled
        {
            return Err(invalid(
                "state.rescaled",
                format!(
                    "the state's run-time mass scaling ({} elements) is not this model's ({} \
                     elements): call Model::adopt_state after restoring a snapshot",
                    state.rescaled.len(),
                    self.rescaled.len()
                ),
            ));
        }
        Ok(())
    }

    /// Brings this model to `state` after a snapshot was restored (or a model was rebuilt
    /// for one): the masses of its run-time mass scaling ([`SolverState::rescaled`],
    /// rebuilt from the set-up scaling; the report follows them) and its time step
    /// ([`Self::set_time_step`] with the state's Δt). Errors name a re-scaled element out
    /// of range or with a time scale below its set-up value or not finite, a list on a
    /// model without variable mass scaling, or a Δt above the stable step.
    pub fn adopt_state(&mut self, state: &mut SolverState) -> Result<(), SolverError> {
        if state.rescaled != self.rescaled || state.rescaled_nodes != self.rescaled_nodes {
            let Some(setup) = self.scaling_setup.clone() else {
                return Err(invalid(
                    "state.rescaled",
                    format!(
                        "{} re-scaled elements, but this model has no variable mass scaling",
                        state.rescaled.len()
                    ),
                ));
            };
            let n = self.scaling_len();
            let mut prev = None;
            for &(g, q) in &state.rescaled {
                let g = g as usize;
                if g >= n || prev.is_some_and(|p| p >= g) {
                    return Err(invalid(
                        "state.rescaled",
                        format!("element {g} is out of range or out of order ({n} elements)"),
                    ));
                }
                if !(q.is_finite() && q >= setup.time_scale[g]) {
                    return Err(invalid(
                        "state.rescaled",
                        format!(
                            "element {g}: time scale {q} is not finite or below its set-up \
                             value {}",
                            setup.time_scale[g]
                        ),
                    ));
                }
                prev = Some(g);
            }
            let nn = self.mass.len();
            let mut prev = None;
            for &(n, m) in &state.rescaled_nodes {
                let n = n as usize;
                if n >= nn || prev.is_some_and(|p| p >= n) {
                    return Err(invalid(
                        "state.rescaled_nodes",
                        format!("node {n} is out of range or out of order ({nn} nodes)"),
                    ));
                }
                if !(m.is_finite() && m >= setup.mass[n]) {
                    return Err(invalid(
                        "state.rescaled_nodes",
                        format!(
                            "node {n}: mass {m} kg is not finite or below its set-up value {} kg",
                            setup.mass[n]
                        ),
                    ));
                }
                prev = Some(n);
            }
            self.time_scale.clone_from(&setup.time_scale);
            self.added_mass.clone_from(&setup.added_mass);
            self.mass.clone_from(&setup.mass);
            self.scaling_report.clone_from(&setup.report);
            // The report and the element scales from the list (the report's sums to
            // rounding); the nodal masses exactly as the state carries them.
            let mut delta = vec![0.0; self.mass.len()];
            for &(g, q) in &state.rescaled {
                self.raise_scale(g as usize, q, &mut delta);
            }
            for &(n, m) in &state.rescaled_nodes {
                self.mass[n as usize] = m;
            }
            self.rescaled.clone_from(&state.rescaled);
            self.rescaled_nodes.clone_from(&state.rescaled_nodes);
            let before = setup.report.as_ref().map_or(0.0, |r| r.added_fraction);
            self.warn_if_crossed(before, state.time());
        }
        self.set_time_step(state.dt, state)
    }
}
