//! Composite ten-node tetrahedron (P1-iso-P2 displacement, P1 nodal pressure): the
//! quadratic tetrahedron's 10 nodes split into 8 linear sub-tetrahedra, with a linear
//! volume ratio over the parent element continuous between elements of one material.
//! [`crate::solver::Tet10Formulation::Composite`].
//!
//! **Why.** A P2 displacement field with a positive lumped mass cannot balance an inertial
//! load by pressure alone: the load a pressure gradient balances is the consistent one
//! (−m/20 per corner, m/5 per mid-edge node for a uniform acceleration), the lumped inertia
//! is positive everywhere, so part of it is carried by the shear stiffness, slowly in
//! near-incompressible tissue ([`super::tet10`] module doc, "Limit under inertial loads").
//! On the piecewise-linear field of the sub-tetrahedra the row-sum lumped mass *is* the
//! consistent load (∫ N_I dV = V_k/4 on each sub-tetrahedron), and a pressure p linear
//! over the parent gives the nodal forces ∫ p ∇N_I dV = −∫ N_I ∇p dV + boundary terms =
//! −(m_I/ρ) ∇p + boundary terms: the hydrostatic state ∇p = −ρ a balances the lumped
//! inertia exactly, as in linear tetrahedra and hexahedra.
//!
//! **Sub-tetrahedra.** Node order as [`super::tet10`] (corners 0–3, mid-edge node 4 + i on
//! edge [`super::tet10::TET10_EDGES`]`[i]`). Four corner sub-tetrahedra, one per corner
//! with its three mid-edge nodes (half-size copies of the parent, same orientation), and
//! the inner octahedron of the six mid-edge nodes split into four around its shortest
//! diagonal (one of (4, 9), (5, 7), (6, 8)), each oriented to positive volume. Each
//! sub-tetrahedron k is a constant-strain element with reference gradients B0_kI (1/m) and
//! volume V0_k (m³), and its own material point state.
//!
//! **Pressure (P1 over the parent).** With L_k the parent's barycentric coordinates at the
//! centroid of sub-tetrahedron k (the mean of its nodes' parametric coordinates), the
//! corner volume shares are v_i = Σ_k L_ki v_k (current) and W_i = Σ_k L_ki V0_k
//! (reference), and the solver averages them per (corner node, material) into J_s =
//! Σ v_i / Σ W_i, exactly as for the P2/P1 element. Sub-tetrahedron k is evaluated at the
//! F-bar gradient F̄_k = (J̄_k/J_k)^{1/3} F_k, J̄_k = Σ_i L_ki J_s(i), and its nodal forces
//! are f_I = [V0_k J̄_k s̄_k + v_k (p̄_k − q_k) I] b_kI, b_kI = ∂v_k/∂x_I / v_k (current
//! gradients), s̄ and p̄ the deviator and mean of the Cauchy stress at F̄ and q the
//! bulk-viscous pressure of the sub-tetrahedron (on its own volume rate). At small strain
//! this is the variation of Σ_k V0_k Ψ_iso(F_k) + Σ_s W_s U(J_s) (as for P2/P1), and the
//! P1-iso-P2 / P1 pair is the inf–sup stable Bercovier–Pironneau element: no locking, no
//! spurious pressure modes.
//!
//! **Pressure on all 10 nodes** ([`PressureNodes::All`],
//! [`crate::solver::Tet10Formulation::CompositeNodal`]). The same with weights
//! w_kI = ¼ at sub-tetrahedron k's own 4 nodes instead of L_ki at the parent's corners:
//! v_I = Σ_k w_kI v_k and W_I = Σ_k w_kI V0_k (the row-sum lumped volumes), one slot per
//! (node, material) over corner and mid-edge nodes, J̄_k = ¼ Σ_{I∈k} J_s(I). This is the
//! average-nodal-pressure tetrahedron (Bonet & Burton 1998, LS-DYNA ELFORM 13) on the
//! sub-tetrahedra, i.e. on the linear mesh of twice the resolution that they form. In
//! general, with weights w_kI ≥ 0 summing to 1 over I, the small-strain forces are the
//! variation of Σ_k V0_k Ψ_iso(F_k) + Σ_s W_s U(J_s), J_s = Σ w_kI v_k / Σ w_kI V0_k, for
//! both spaces. The corner pressure has about 0.18 slots per element for 8
//! sub-tetrahedra, so the sub-tetrahedra can trade volume among themselves at no
//! volumetric cost, held by the shear stiffness alone; the all-node pressure has about 1.4
//! slots per element, the linear mesh's ratio, and holds them as a linear mesh is held. A
//! linear pressure over the parent is in both spaces, so both balance a hydrostatic field
//! exactly (tests/solver_fluid_sphere.rs).
//!
//! **Volume stabilisation** ([`crate::solver::SolverConfig::tet10_blend`], β ∈ [0, 1]).
//! The P1 pressure constrains only the slot sums Σ v_i of each (corner node, material),
//! so the sub-tetrahedra's own volumes may scatter about them at no volumetric cost,
//! resisted by the shear stiffness alone (the weak discrete incompressibility of the mixed
//! method). With β > 0 each sub-tetrahedron takes J̄_k = (1 − β) Σ_i L_ki J_s(i) + β J_k;
//! at small strain its force is V0_k K [(1 − β)(J̄^P1_k − 1) + β (J_k − 1)] ∂J_k/∂x, the
//! variation of (1 − β) Σ_s W_s U(J_s) + β Σ_k V0_k U(J_k): a fraction β of the bulk
//! modulus acts on every sub-tetrahedron's own volume (symmetric, conservative; β = 1 is
//! the plain, locking sub-tetrahedra). It is a trade-off, so the default is β = 0, the
//! pure mixed method. Measured (tests/solver_tet10.rs, Lamé cylinder at K/G = 26 000,
//! 4 × 8 cells): inner-wall displacement −2.61 % (β = 0), −2.95 % (β = 1e−4, β K = 2.6 G),
//! −5.96 % (β = 1e−3, 26 G), with the element-pressure scatter 14 %, 25 %, 109 % of the
//! exact value. On the paper's 6 mm mixed Nahum mesh with the corner pressure, a frontal
//! grey-matter element whose corner is shared with the skull (no CSF between them at that
//! node) loses volume as the brain moves against the skull, and its step falls; β = 1e−3
//! halves that fall (stable step 0.50 µs instead of 0.38 µs at 1.9 ms) but does not stop
//! it, because the distortion is driven by the relative motion. Variable mass scaling
//! ([`crate::solver::MassScaling::variable`]) keeps that run's step, but its composite
//! elements, CSF most of all, keep losing volume (the added mass rises from 1.09 % to
//! 2.42 % by 4.15 ms, and a frontal-sinus tetrahedron next to them inverts). With the
//! pressure on all 10 nodes ([`PressureNodes::All`], β = 0) the same run holds: the added
//! mass goes from 1.092 % to 1.104 % at 3.1 ms and 1.123 % at 8 ms (CSF 2.0 g in all).
//!
//! **Mass and step.** Row-sum lumping over the sub-tetrahedra, ρ V0_k / 4 to each of
//! their nodes (corners get m/32; mid-edge nodes m/16 from the corner sub-tetrahedra plus
//! their share of the inner ones). The element's stable step is the smallest of its
//! sub-tetrahedra's tet4 steps L_k / c (L_k the smallest altitude): the nodal pressure's
//! volumetric stiffness is bounded by the sub-tetrahedra's own (Cauchy–Schwarz, as for
//! P2/P1), so the sub-tetrahedra's tet4 bound holds.

use nalgebra::Matrix3;

/// Default volume stabilisation β of [`crate::solver::SolverConfig::tet10_blend`].
pub const DEFAULT_BLEND: f64 = 0.0;

use super::tet4;
use crate::material::tensor::{from_sym6, to_sym6};
use crate::material::{PointState, Solid, StepFactors};

/// Parametric (barycentric) coordinates of the 10 nodes: corners e_i, mid-edge nodes
/// ½ (e_a + e_b) for the edges of [`super::tet10::TET10_EDGES`].
fn node_barycentric(i: usize) -> [f64; 4] {
    let mut l = [0.0; 4];
    if i < 4 {
        l[i] = 1.0;
    } else {
        let [a, b] = super::tet10::TET10_EDGES[i - 4];
        l[a] += 0.5;
        l[b] += 0.5;
    }
    l
}

/// Corner sub-tetrahedra (local nodes): corner i with its three mid-edge nodes, in the
/// parent's vertex order (positive volume).
const CORNER_SUBS: [[u8; 4]; 4] = [[0, 4, 6, 7], [4, 1, 5, 8], [6, 5, 2, 9], [7, 8, 9, 3]];

/// The octahedron's diagonals (opposite mid-edge nodes) and, for each, its other four
/// vertices in cyclic order around it.
const DIAGONALS: [([u8; 2], [u8; 4]); 3] = [
    ([4, 9], [5, 6, 7, 8]),
    ([5, 7], [4, 6, 9, 8]),
    ([6, 8], [4, 5, 9, 7]),
];

/// Where the composite element's nodal pressure lives (module doc, "Pressure").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PressureNodes {
    /// P1 over the parent: slots at the 4 corners, J̄_k = Σ_i L_ki J_s(i).
    #[default]
    Corners,
    /// P1-iso-P2: slots at all 10 nodes, J̄_k the mean of J_s over sub-tetrahedron k's 4
    /// nodes (average nodal pressure on the sub-tetrahedra).
    All,
}

impl PressureNodes {
    /// Local nodes 0..count carry the pressure (4 corners, or all 10).
    pub fn count(self) -> usize {
        match self {
            Self::Corners => 4,
            Self::All => 10,
        }
    }
}

/// Reference data of one composite element (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Local nodes (0..10) of the 8 sub-tetrahedra, positive volume.
    pub sub: [[u8; 4]; 8],
    /// Reference gradients B0_kI (1/m) of sub-tetrahedron k's nodes.
    pub b0: [[[f64; 3]; 4]; 8],
    /// Reference volumes V0_k (m³).
    pub v0: [f64; 8],
    /// Parent barycentric coordinates L_k at each sub-tetrahedron's centroid.
    pub lc: [[f64; 4]; 8],
    /// Pressure weights w_kI of the 10 nodes in each sub-tetrahedron (Σ_I w_kI = 1):
    /// L_ki at the corners and 0 at the mid-edge nodes ([`PressureNodes::Corners`]), or ¼
    /// at sub-tetrahedron k's own nodes ([`PressureNodes::All`]).
    pub pw: [[f64; 10]; 8],
}

impl Reference {
    /// The reference data of the element with nodes `x` (m) and the corner pressure
    /// ([`PressureNodes::Corners`]); `Err(k)` names the first sub-tetrahedron with a volume
    /// ≤ 0 or not finite.
    pub fn new(x: &[[f64; 3]; 10]) -> Result<Self, usize> {
        Self::with_pressure(x, PressureNodes::Corners)
    }

    /// The reference data of the element with nodes `x` (m) and its pressure on
    /// `pressure`; `Err(k)` as [`Self::new`].
    pub fn with_pressure(x: &[[f64; 3]; 10], pressure: PressureNodes) -> Result<Self, usize> {
        let len2 = |a: u8, b: u8| -> f64 {
            (0..3)
                .map(|c| (x[a as usize][c] - x[b as usize][c]).powi(2))
                .sum()
        };
        let (diag, ring) = DIAGONALS
            .iter()
            .min_by(|p, q| len2(p.0[0], p.0[1]).total_cmp(&len2(q.0[0], q.0[1])))
            .copied()
            .expect("three diagonals");
        let mut sub = [[0u8; 4]; 8];
        sub[..4].copy_from_slice(&CORNER_SUBS);
        for k in 0..4 {
            sub[4 + k] = [diag[0], diag[1], ring[k], ring[(k + 1) % 4]];
        }
        let mut b0 = [[[0.0; 3]; 4]; 8];
        let mut v0 = [0.0; 8];
        let mut lc = [[0.0; 4]; 8];
        let mut pw = [[0.0; 10]; 8];
        for k in 0..8 {
            let mut xs: [[f64; 3]; 4] = sub[k].map(|i| x[i as usize]);
            let (_, mut vol) = tet4::volume_derivatives(&xs);
            if vol < 0.0 && k >= 4 {
                // Orientation of an inner sub-tetrahedron: swap its last two nodes.
                sub[k].swap(2, 3);
                xs = sub[k].map(|i| x[i as usize]);
                vol = tet4::volume_derivatives(&xs).1;
            }
            if !(vol > 0.0 && vol.is_finite()) {
                return Err(k);
            }
            let (d, _) = tet4::volume_derivatives(&xs);
            b0[k] = d.map(|g| g.map(|c| c / vol));
            v0[k] = vol;
            for &i in &sub[k] {
                let l = node_barycentric(i as usize);
                for c in 0..4 {
                    lc[k][c] += 0.25 * l[c];
                }
            }
            match pressure {
                PressureNodes::Corners => pw[k][..4].copy_from_slice(&lc[k]),
                PressureNodes::All => {
                    for &i in &sub[k] {
                        pw[k][i as usize] = 0.25;
                    }
                }
            }
        }
        Ok(Self {
            sub,
            b0,
            v0,
            lc,
            pw,
        })
    }

    /// Reference volume Σ_k V0_k (m³).
    pub fn volume(&self) -> f64 {
        self.v0.iter().sum()
    }

    /// Row-sum lumped mass fractions of the 10 nodes (Σ = 1): Σ_k V0_k/4 over the
    /// sub-tetrahedra containing the node, over the volume.
    pub fn mass_fractions(&self) -> [f64; 10] {
        let mut m = [0.0; 10];
        for (s, &v) in self.sub.iter().zip(&self.v0) {
            for &i in s {
                m[i as usize] += 0.25 * v;
            }
        }
        let total = self.volume();
        m.map(|x| x / total)
    }

    /// Reference pressure-node volume shares W_I = Σ_k w_kI V0_k (m³); zero at the
    /// mid-edge nodes with [`PressureNodes::Corners`].
    pub fn pressure_weights(&self) -> [f64; 10] {
        std::array::from_fn(|i| (0..8).map(|k| self.pw[k][i] * self.v0[k]).sum())
    }

    /// Volume-averaged reference gradients b_I = Σ_k V0_k B0_kI / V0 (1/m) of the 10
    /// nodes: F = I + Σ_I u_I ⊗ b_I is the element's mean deformation gradient.
    pub fn mean_gradients(&self) -> [[f64; 3]; 10] {
        let v0 = self.volume();
        let mut b = [[0.0; 3]; 10];
        for ((s, g), &v) in self.sub.iter().zip(&self.b0).zip(&self.v0) {
            for (&i, gi) in s.iter().zip(g) {
                for c in 0..3 {
                    b[i as usize][c] += v * gi[c] / v0;
                }
            }
        }
        b
    }

    /// Smallest altitude (m) of the sub-tetrahedra at displacements `ue` (m) from
    /// reference nodes `x0` (m); 0 when one is inverted.
    pub fn characteristic_length(&self, x0: &[[f64; 3]; 10], ue: &[[f64; 3]; 10]) -> f64 {
        let mut l = f64::INFINITY;
        for s in &self.sub {
            let xs = current(s, x0, ue);
            let (_, v) = tet4::volume_derivatives(&xs);
            if v.is_nan() || v <= 0.0 {
                return 0.0;
            }
            l = l.min(tet4::characteristic_length(&xs, v));
        }
        l
    }
}

/// Current coordinates x = X + u (m) of the nodes `sub` of one sub-tetrahedron, from the
/// element's reference nodes `x0` and displacements `ue` (m).
#[inline]
fn current(sub: &[u8; 4], x0: &[[f64; 3]; 10], ue: &[[f64; 3]; 10]) -> [[f64; 3]; 4] {
    sub.map(|i| {
        let i = i as usize;
        [0, 1, 2].map(|c| x0[i][c] + ue[i][c])
    })
}

/// Current pressure-node volume shares v_I = Σ_k w_kI v_k (m³), v_k the current volume
/// of sub-tetrahedron k, from reference nodes `x0` and displacements `ue` (m).
pub fn pressure_volumes(r: &Reference, x0: &[[f64; 3]; 10], ue: &[[f64; 3]; 10]) -> [f64; 10] {
    let mut out = [0.0; 10];
    for (s, w) in r.sub.iter().zip(&r.pw) {
        let xs = current(s, x0, ue);
        let v = tet4::volume_derivatives(&xs).1;
        for (o, l) in out.iter_mut().zip(w) {
            *o += l * v;
        }
    }
    out
}

/// Nodal forces (N, into `out`, 10 blocks) of one composite element (module doc) from its
/// reference data `r`, reference nodes `x0` (m), nodal displacements `ue` (m) and
/// velocities `ve` (m/s), the material `mat` with its step factors, the 8 point states
/// (`corner` for sub-tetrahedra 0–3, `inner` for 4–7) and the volume ratios of its
/// pressure-node slots (all 10 entries; the mid-edge ones unused with
/// [`PressureNodes::Corners`]) with the volume stabilisation β, `corner_j = Some((J_s, β))` (`None`:
/// each sub-tetrahedron at its own J, plain kinematics for a material that does not admit
/// F-bar, [`Solid::admits_f_bar`]); `bulk(ε̇_v, V)` gives
/// the bulk-viscous pressure q (Pa) and dissipation (J) of a sub-tetrahedron with volume rate ε̇_v (1/s) and volume V (m³). An
/// inverted element (some J_k or J̄_k ≤ 0) gets zero forces and leaves its states
/// untouched.
#[allow(clippy::too_many_arguments)]
pub fn element_forces<B>(
    r: &Reference,
    x0: &[[f64; 3]; 10],
    ue: &[[f64; 3]; 10],
    ve: &[[f64; 3]; 10],
    mat: &Solid,
    step: &StepFactors,
    corner: &mut [PointState; 4],
    inner: &mut [PointState; 4],
    corner_j: Option<(&[f64; 10], f64)>,
    bulk: B,
    out: &mut [[f64; 3]],
) -> super::tet10::ElementEval
where
    B: Fn(f64, f64) -> (f64, f64),
{
    // Kinematics of every sub-tetrahedron first, so that an inverted element leaves its
    // states untouched.
    let mut d = [[[0.0; 3]; 4]; 8];
    let mut vol = [0.0; 8];
    let mut jk = [0.0; 8];
    let mut jb = [0.0; 8];
    let mut jm = f64::INFINITY;
    for k in 0..8 {
        let xs = current(&r.sub[k], x0, ue);
        let (dk, v) = tet4::volume_derivatives(&xs);
        d[k] = dk;
        vol[k] = v;
        jk[k] = v / r.v0[k];
        jb[k] = match corner_j {
            Some((c, beta)) => {
                let nodal: f64 = r.pw[k].iter().zip(c).map(|(w, j)| w * j).sum();
                nodal + beta * (jk[k] - nodal)
            }
            None => jk[k],
        };
        jm = jm.min(jk[k]).min(jb[k]);
    }
    out[..10].fill([0.0; 3]);
    if jm.is_nan() || jm <= 0.0 {
        return super::tet10::ElementEval {
            jacobian: jm,
            finite: true,
            stress: [0.0; 6],
            bulk: 0.0,
        };
    }
    // F̄_k and L_k of every sub-tetrahedron, then the material in two groups of four
    // (side by side for the Ogden model; the same results as one point at a time).
    let mut fbar = [Matrix3::<f64>::identity(); 8];
    let mut lk = [Matrix3::<f64>::zeros(); 8];
    for k in 0..8 {
        let s = &r.sub[k];
        let us: [[f64; 3]; 4] = s.map(|i| ue[i as usize]);
        let vs: [[f64; 3]; 4] = s.map(|i| ve[i as usize]);
        let g = super::kernel::outer_sum_nodes(&us, &r.b0[k]);
        let f = super::kernel::identity_plus(&g);
        let lv = super::kernel::outer_sum_nodes(&vs, &d[k]);
        lk[k] = super::kernel::velocity_gradient(&lv, 1.0 / vol[k]);
        fbar[k] = if corner_j.is_some() {
            f * super::kernel::cbrt(jb[k] / jk[k])
        } else {
            f
        };
    }
    let half = |a: &[Matrix3<f64>; 8], h: usize| -> [Matrix3<f64>; 4] {
        std::array::from_fn(|i| a[4 * h + i])
    };
    let s0 = mat.cauchy_stress_sym6_lanes(&half(&fbar, 0), &half(&lk, 0), step, corner);
    let s1 = mat.cauchy_stress_sym6_lanes(&half(&fbar, 1), &half(&lk, 1), step, inner);
    let mut avg = Matrix3::<f64>::zeros();
    let mut diss = 0.0;
    let mut total = 0.0;
    for k in 0..8 {
        let sig = from_sym6(if k < 4 { &s0[k] } else { &s1[k - 4] });
        let (q, dq) = bulk(lk[k].trace(), vol[k]);
        diss += dq;
        avg += sig * vol[k];
        total += vol[k];
        let p = sig.trace() / 3.0;
        let dev = sig - Matrix3::identity() * p;
        // Forces through b = d / v: [V0 J̄ s̄ + v (p − q) I] b = (J̄/J) s̄ d + (p − q) d.
        let st = dev * (jb[k] / jk[k]) + Matrix3::identity() * (p - q);
        for (a, &i) in r.sub[k].iter().enumerate() {
            let dd = d[k][a];
            let o = &mut out[i as usize];
            for rr in 0..3 {
                o[rr] += st[(rr, 0)] * dd[0] + st[(rr, 1)] * dd[1] + st[(rr, 2)] * dd[2];
            }
        }
    }
    let finite = out[..10]
        .iter()
        .all(|v| v[0].is_finite() && v[1].is_finite() && v[2].is_finite());
    super::tet10::ElementEval {
        jacobian: jm,
        finite,
        stress: to_sym6(&(avg / total)),
        bulk: diss,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(c: [[f64; 3]; 4]) -> [[f64; 3]; 10] {
        let mut x = [[0.0; 3]; 10];
        x[..4].copy_from_slice(&c);
        for (k, e) in super::super::tet10::TET10_EDGES.iter().enumerate() {
            x[4 + k] = std::array::from_fn(|i| 0.5 * (c[e[0]][i] + c[e[1]][i]));
        }
        x
    }

    fn shape() -> [[f64; 3]; 10] {
        straight([
            [0.1, 0.2, -0.1],
            [1.3, 0.1, 0.2],
            [0.2, 1.1, 0.05],
            [0.3, 0.4, 0.9],
        ])
    }

    /// The sub-tetrahedra tile the parent: positive, summing to its volume, corner ones
    /// an eighth each; corners get m/32; the corner weights sum to V.
    #[test]
    fn sub_tetrahedra_tile_the_parent() {
        let x = shape();
        let r = Reference::new(&x).unwrap();
        let c: [[f64; 3]; 4] = std::array::from_fn(|i| x[i]);
        let v = tet4::volume_derivatives(&c).1;
        assert!((r.volume() - v).abs() < 1e-14 * v);
        for k in 0..4 {
            assert!((r.v0[k] - v / 8.0).abs() < 1e-14 * v);
        }
        for k in 4..8 {
            assert!(r.v0[k] > 0.0);
        }
        let m = r.mass_fractions();
        assert!((m.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        for mi in &m[..4] {
            assert!((mi - 1.0 / 32.0).abs() < 1e-14, "{m:?}");
        }
        let w = r.pressure_weights();
        assert!((w.iter().sum::<f64>() - v).abs() < 1e-14 * v);
        assert!(w[4..].iter().all(|&wi| wi == 0.0));
        // All-node pressure: the weights are the row-sum lumped volumes.
        let a = Reference::with_pressure(&x, PressureNodes::All).unwrap();
        for (wi, mi) in a.pressure_weights().iter().zip(a.mass_fractions()) {
            assert!((wi - mi * v).abs() < 1e-14 * v);
        }
        // Every sub-tetrahedron's centroid from its coordinates L_k matches the geometry.
        for k in 0..8 {
            let xc: [f64; 3] = std::array::from_fn(|d| {
                r.sub[k].iter().map(|&i| x[i as usize][d]).sum::<f64>() / 4.0
            });
            let xl: [f64; 3] = std::array::from_fn(|d| (0..4).map(|i| r.lc[k][i] * c[i][d]).sum());
            for d in 0..3 {
                assert!((xc[d] - xl[d]).abs() < 1e-14);
            }
        }
    }

    /// The mean gradients reproduce a linear field's gradient and sum to zero.
    #[test]
    fn mean_gradients_reproduce_a_linear_field() {
        let x = shape();
        let r = Reference::new(&x).unwrap();
        let b = r.mean_gradients();
        let a = [[0.1, -0.2, 0.3], [0.05, 0.4, -0.1], [0.2, 0.0, -0.3]];
        for (rr, ar) in a.iter().enumerate() {
            for c in 0..3 {
                let g: f64 = (0..10)
                    .map(|i| (0..3).map(|k| ar[k] * x[i][k]).sum::<f64>() * b[i][c])
                    .sum();
                assert!((g - ar[c]).abs() < 1e-12, "row {rr}: {g} vs {}", ar[c]);
            }
        }
    }

    /// β = 1 is plain kinematics (bit for bit); β = 0 gives every sub-tetrahedron its P1
    /// corner value, and a β in between its own J in that proportion (the stress of a
    /// sub-tetrahedron whose J differs from the P1 value moves by β K (J_k − J̄^P1_k)).
    #[test]
    fn the_blend_moves_the_volume_ratio_from_the_corners_to_the_sub_tetrahedra() {
        use crate::material::{Material, MaterialLibrary, SolidMaterial};
        let mat = match MaterialLibrary::default().get("brain_grey").unwrap() {
            Material::Solid(s) => s.clone(),
            Material::Membrane(_) => unreachable!("brain_grey is a solid"),
        };
        let x = shape();
        let r = Reference::new(&x).unwrap();
        // A non-uniform displacement: a mid-edge node pushed in.
        let mut ue = [[0.0; 3]; 10];
        ue[5] = [-2e-3, 1e-3, 3e-3];
        let ve = [[0.0; 3]; 10];
        let step = mat.step_factors(1e-7);
        let run = |cj: Option<(&[f64; 10], f64)>| {
            let mut corner: [PointState; 4] = Default::default();
            let mut inner: [PointState; 4] = Default::default();
            let mut out = [[0.0; 3]; 10];
            element_forces(
                &r,
                &x,
                &ue,
                &ve,
                &mat,
                &step,
                &mut corner,
                &mut inner,
                cj,
                |_, _| (0.0, 0.0),
                &mut out,
            );
            out
        };
        let c = [1.0; 10];
        let plain = run(None);
        assert_eq!(run(Some((&c, 1.0))), plain);
        let pure = run(Some((&c, 0.0)));
        let half = run(Some((&c, 0.5)));
        let mut diff: f64 = 0.0;
        for i in 0..10 {
            for d in 0..3 {
                // The pressure is linear in J̄ at this strain, so β = ½ is the mean.
                let mid = 0.5 * (pure[i][d] + plain[i][d]);
                let scale = plain[i][d].abs().max(pure[i][d].abs());
                assert!((half[i][d] - mid).abs() <= 1e-3 * scale + 1e-9, "{i} {d}");
                diff = diff.max((plain[i][d] - pure[i][d]).abs());
            }
        }
        assert!(diff > 1.0, "the blend must change something: {diff}");
    }

    /// Under a uniform dilatation the pressure-node volumes are J W_I, for both pressure
    /// spaces.
    #[test]
    fn pressure_volumes_of_a_uniform_dilatation() {
        let x = shape();
        for pressure in [PressureNodes::Corners, PressureNodes::All] {
            let r = Reference::with_pressure(&x, pressure).unwrap();
            let eps = 0.02;
            let ue = x.map(|p| p.map(|c| eps * c));
            let v = pressure_volumes(&r, &x, &ue);
            let j = (1.0 + eps).powi(3);
            for (vi, wi) in v.iter().zip(r.pressure_weights()) {
                assert!((vi - j * wi).abs() < 1e-13 * r.volume(), "{v:?}");
            }
        }
    }
}
