//! The explicit central-difference solver on plain arrays: mesh, model set-up, state,
//! scratch buffers, element loops and the time step.
//!
//! **Kinematics.** Total-Lagrangian deformation gradient from the reference mean gradients
//! B0_I (1/m): F = I + Σ_I u_I ⊗ B0_I; forces in the current configuration (updated
//! gradients): f^int_I = V σ b_I = σ ∂V/∂x_I (N), σ the Cauchy stress of the material at F,
//! V and b_I = (1/V) ∂V/∂x_I of the current element. The velocity gradient passed to the
//! material is L = Σ_I v_I ⊗ b_I with the last half-step velocities.
//!
//! **Tet4 average nodal pressure** (Bonet & Burton 1998; LS-DYNA ELFORM 13): every
//! (node, material) pair is a *slot* with the volumes V_s = Σ_e V_e/4 and V0_s = Σ_e V0_e/4
//! over the tetrahedra of that material only (so pressure is not smeared across
//! interfaces between materials), and J_s = V_s / V0_s. An element's averaged volume ratio is
//! J̄ = (1 − α) (1/4) Σ_corners J_s + α J_e, α the anti-checkerboard blend. The material is
//! evaluated at the F-bar gradient F̄ = (J̄/J_e)^{1/3} F, which keeps the isochoric part of F
//! and has det F̄ = J̄: its pressure is p(J̄) and its deviatoric Cauchy stress is
//! (J_e/J̄) times the element's own. At small strain this is exactly Bonet–Burton
//! (element pressure = mean of the nodal pressures K(J_s − 1)), an energy-consistent scheme
//! with one volumetric constraint per node instead of per element: no volumetric locking.
//! α = 0 is pure nodal averaging. Verified (tests/solver_locking.rs, Lamé cylinder at
//! K/G = 26 000): displacement within 2 % where plain tet4 is 26 % too stiff, and the mean
//! pressure level right to 4 %; but the element pressures oscillate about it (RMS ≈ 3× the
//! exact value; equal-order nodal pressure is not inf–sup stable), and the blend does not
//! cure it at this ratio: α K re-imposes the element constraint, so α = 0.2 locks again
//! (α must be ≪ G/K). A pressure stabilisation is not implemented.
//!
//! **Which materials take the averaged volume ratio.** Nodal pressure, and the F-bar of
//! the quadratic formulations below, apply to the materials that admit F-bar
//! ([`Solid::admits_f_bar`]); the transversely isotropic bone (skull tables, diploë,
//! vertebrae, K/G ≤ 12) keeps each element's (or point's) own J. Its volumetric strain
//! drives the anisotropic stress (C : I) tr ε / 3, so evaluating it at F̄ gives the tangent
//! Bᵀ C B + (1/3) Bᵀ (C : I) (m̄ − m)ᵀ, which is not symmetric: the internal forces are
//! not conservative, and the non-symmetric part (8 % of the diagonal for the vertebrae)
//! makes a flutter that grows at any time step (it broke the Nahum run on the paper's mixed
//! mesh near the neck). tests/solver_symmetry.rs checks that the tangent at rest, and the
//! relaxed one of the viscoelastic materials, is symmetric for every library material and
//! element formulation.
//!
//! **Mass and time step.** Row-sum lumped mass m_I = Σ_e ρ_e V0_e / n_e (kg). Element stable
//! step Δt_e = L_e / c_e (s), c = sqrt((K + 4G/3)/ρ) from the material, L the characteristic
//! length ([`hex8::characteristic_length`]: V/A_max capped by the Flanagan–Belytschko
//! eigenvalue bound; [`tet4::characteristic_length`]: the smallest altitude); Δt = safety ·
//! min_e Δt_e unless given. [`Model::stable_time_step`] gives the step of a deformed state;
//! [`Model::update_time_step`] (between chunks of steps; the scenario runner calls it after
//! every injury sample, the FMU after every DoStep) lowers Δt to safety × that step when the
//! mesh has deformed enough, and [`Model::set_time_step`] sets it. Time stays
//! exact: each change starts a constant-Δt segment at t_seg (the time reached), and
//! t_n = t_seg + (n − n_seg) Δt from the integer step counter ([`SolverState::time`]); the
//! first step of a segment advances the velocities by (Δt_old + Δt)/2 (variable-step
//! leapfrog), so momentum and the energy account stay exact.
//!
//! **Selective mass scaling** ([`SolverConfig::mass_scaling`], as Abaqus/Explicit variable
//! mass scaling or LS-DYNA DT2MS < 0). With c = sqrt(M/ρ) (M = K + 4G/3) the element step
//! is Δt_e = L_e sqrt(ρ_e/M_e), so scaling the density of one element to
//! ρ'_e = ρ_e (Δt*/(s Δt_e))² (s the safety factor, Δt* the target step) makes
//! s Δt'_e = Δt* exactly. This is done for every element with s Δt_e < Δt* and for no other;
//! the extra mass (ρ'_e − ρ_e) V0_e is lumped to the element's nodes by the same rule
//! (1/n_e each). Every element then meets the target, so the time step is **exactly Δt***
//! (unless [`SolverConfig::dt`] is given, which must then not exceed the scaled stable
//! step). The scaling is computed at set-up on the reference geometry and, with
//! [`MassScaling::variable`] (the default), renewed by [`Model::update_time_step`] for
//! the elements whose step has fallen below the target as the mesh deforms
//! ([`rescale`]: momentum kept, the removed kinetic energy in [`Energies::mass_scaling`],
//! the re-scaled elements and masses in the state); [`Model::stable_time_step`] uses the
//! scaled densities. Stresses do not depend on the density, so only the lumped masses
//! change; momentum and kinetic energy use the scaled masses. The added mass is reported
//! in a [`MassScalingReport`] ([`Model::mass_scaling`]), kept current during the run.
//!
//! **Central difference (leapfrog).** With v^{n−1/2} stored:
//! a^n = (f^ext,n − f^int,n)/m, v^{n+1/2} = v^{n−1/2} + Δt a^n (Δt/2 on the first step, from
//! v^0), prescribed velocities overwrite their components, u^{n+1} = u^n + Δt v^{n+1/2};
//! t_n = t0 + n Δt from the integer counter n (per constant-Δt segment, see above).
//!
//! **Energies** (J). Kinetic K^{n+1/2} = ½ Σ m |v^{n+1/2}|²; internal work
//! W_int += Δt_v v̄ · f^int,n and external work W_ext += Δt_v v̄ · (f^ext,n + r^n), v̄ the mean
//! of the two half-step velocities, r the reaction at prescribed components; then
//! K − K^0 = W_ext − W_int holds exactly (to round-off) for the leapfrog update, and the
//! balance error (%) measures round-off and constraint handling. The hourglass energy is the
//! stored ½ k Σ q² of the hexahedra (part of W_int). W_int includes the work of viscous
//! (Prony) stresses.
//!
//! **Impactor** ([`SolverConfig::impactor`], [`super::contact`]). A rigid impactor with a
//! pad is stepped inside [`Model::step`]: its contact forces at t_n (from u^n and the last
//! half-step velocities) join the external forces of the nodes, it is advanced by the same
//! leapfrog, and its state ([`super::ImpactorState`]: position, velocity, contact force) is
//! [`SolverState::impactor`], so a serde snapshot of the state carries it. The contact work
//! is kept out of W_ext: the energy balance reads K + K_imp + W_int + W_pad = W_ext + K0 +
//! K0_imp, W_pad the work absorbed by the pad ([`Energies::pad_work`]).
//!
//! **Bulk viscosity** ([`SolverConfig::bulk_viscosity`], off by default). Elements in
//! compression get the extra pressure q = ρ L (Q2 L ε̇_v² − Q1 c ε̇_v), ε̇_v = tr L < 0
//! ([`BulkViscosity`]); it enters the nodal forces as −q ∂V/∂x_I, so its work is part of
//! W_int and the balance stays exact; its dissipation Σ Δt q (−V ε̇_v) is reported in
//! [`Energies::bulk_viscous`]. The reported element stresses exclude q.
//!
//! **Membrane shells** ([`Model::with_membranes`], [`super::membrane`]). Triangles and
//! quads on the solid nodes with plane-stress membrane materials: their lumped masses
//! ρ t0 ∫N_I dA join the nodal masses, their stable steps the global one (and mass
//! scaling), their forces the gather (after the solids' blocks), so their work is in
//! W_int. A collapsed or folded shell is a [`SolverError::InvertedShell`].
//!
//! **Parallel, deterministic.** Element loops run with rayon over fixed chunks, each element
//! writing its own block of nodal forces; nodal forces are then gathered in a fixed order
//! (node → its element corners in mesh order), and energy sums are serial over nodes. The
//! result is bit-identical for any number of threads; run inside `ThreadPool::install` to
//! choose the pool. No allocation happens in [`Model::step`].
//!
//! **Quadratic tetrahedra and mid-side ties** ([`Mesh::tet10`]). Four formulations
//! ([`SolverConfig::tet10`]): the composite elements ([`super::tet10_composite`]: 8 linear
//! sub-tetrahedra with their own material states, row-sum lumped mass, each
//! sub-tetrahedron's tet4 step) with the nodal pressure on all 10 nodes (the default,
//! [`Tet10Formulation::CompositeNodal`]) or the P1 nodal pressure below
//! ([`Tet10Formulation::Composite`]),
//! and the P2 elements of [`super::tet10`] (P2/P0 mixed F-bar with 4 Gauss points, HRZ
//! lumped mass, an element eigenvalue bound for the stable step), whose HRZ inertia lags
//! under acceleration in near-incompressible tissue. With
//! [`Tet10Formulation::NodalPressure`] (P2/P1), and in the composite element, the volume
//! ratio is a continuous linear field instead: every (corner node, material) pair of the
//! quadratic elements is a slot with J_s = Σ_e v_e,i / Σ_e W_e,i, the current and
//! reference corner volume shares of its elements ([`tet10::corner_volumes`],
//! [`tet10::Reference::corner_weights`]: v_e,i = Σ_g w_g L_i(ξ_g) J_g), and each Gauss point
//! of an element is evaluated at F̄_g = (J̄_g/J_g)^{1/3} F_g with J̄_g = Σ_i L_i(ξ_g) J_s(i).
//! This is the variation of the nodal volumetric energy Σ_s W_s U(J_s) at small strain
//! (δ Σ_s W_s U(J_s) = Σ_e Σ_g w_g p̃_g δJ_g, p̃ the linear interpolation of the nodal
//! pressures U′(J_s)), so, unlike the element pressure, it puts pressure forces on the
//! corner nodes; the corners are slots of the quadratic elements only (a tet4 of the same
//! material keeps its own slots). Its stable-step bound uses the fully integrated
//! volumetric stiffness ([`tet10::eigenvalue_bound`] with `nodal`), which bounds the
//! assembled nodal one (by Cauchy–Schwarz, (Σ_e δv_e,i)² / Σ_e W_e,i ≤ Σ_e δv_e,i² / W_e,i
//! and δv_e,i² / W_e,i ≤ Σ_g w_g L_i δJ_g²); the composite element uses its sub-tetrahedra
//! centroids and volumes for the Gauss points and weights.
//! [`Tet10Formulation::CompositeNodal`] puts the composite element's slots on all 10
//! nodes instead (entries 10 e + I, J̄_k the mean of its sub-tetrahedron's 4 nodes,
//! [`tet10_composite`] module doc), the average nodal pressure of the linear tetrahedra
//! on the sub-tetrahedra; the same Cauchy–Schwarz bound holds. Their forces go to their own
//! blocks of the element force buffer (after the shells), their material states are
//! [`SolverState::tet10_points`] (4 per element; the composite element's inner
//! sub-tetrahedra [`SolverState::tet10_inner_points`]), their stresses
//! [`Scratch::tet10_stress`]; mass scaling ([`Model::tet10_added_mass`], counted with the
//! tetrahedra in [`MassScalingReport::scaled_tet`], lumped by the element's own mass
//! fractions) and bulk viscosity (q on the element volume rate V̇/V, length c Δt_e; per
//! sub-tetrahedron in the composite element) apply as to the other elements.
//! A tie ([`Mesh::ties`]) makes a mid-edge node m a slave of its edge ends a, b:
//! u_m = (u_a + u_b)/2, i.e. u = T û with T the ½, ½ rows. The explicit update works on
//! the masters only: the slave's force (internal, external, contact) goes ½ to each end
//! (Tᵀ f), its lumped mass likewise (row-sum lumping of TᵀMT: m_a += m_m/2, m_b += m_m/2,
//! m_m = 0 in [`Model::mass`]; done after mass scaling), and after every update, and
//! before every force evaluation, its displacement and velocity are set from the ends. So
//! momentum is exact, the energy account (over the masters, the slave carrying no mass)
//! stays exact, and the conforming interface reproduces linear fields. Stability: the
//! row-sum lumped TᵀMT dominates TᵀMT (their difference is a weighted graph Laplacian,
//! positive semi-definite), so the constrained system's highest frequency is at most the
//! unconstrained one's, bounded by the element steps. A velocity constraint on a slave has
//! no effect (it follows its ends; constrain the ends). A tie's ends must not be slaves.
//!
//! **Checks.** Every `check_interval` steps (and at the end of [`Model::run`]) the solver
//! returns the first inverted element (J ≤ 0 at any step since the start), the first element
//! with non-finite forces, or the first node with a non-finite displacement or velocity, as
//! a typed [`SolverError`] with the element index and the time. The state then holds what
//! the failing step produced.

use nalgebra::Matrix3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::contact::{Impactor, ImpactorState};
use super::error::{invalid, ElementKind, SolverError};
use super::hex_modal::{self, HexReference};
use super::kernel;
use super::membrane::{Membranes, ShellFailure, ShellModel, ShellRecord};
use super::{hex8, tet10, tet10_composite, tet4};
use crate::material::tensor::{from_sym6, Sym6};
use crate::material::{PointState, Solid, SolidMaterial, StepFactors};
use crate::mesh::MidsideTie;

pub mod rescale;

/// Hexahedra per side-by-side material call (see [`crate::material::ogden_batch`]).
const HEX_LANES: usize = 2;

/// The results of one hexahedron: (stored hourglass energy, J, forces finite, Cauchy stress,
/// bulk-viscous dissipation).
type HexResult = (f64, f64, bool, Sym6, f64);

/// The kinematics of one tetrahedron, between [`Model`]'s kinematic and force phases.
struct TetKinematics {
    /// Current volume derivatives ∂V/∂x_I (m²).
    d: [[f64; 3]; 4],
    /// Current volume (m³).
    vol: f64,
    /// J = V/V0.
    j: f64,
    /// Deformation gradient (F-bar scaled with the averaged J̄).
    f: Matrix3<f64>,
    /// Velocity gradient (1/s); zeros unless the material reads it.
    l: Matrix3<f64>,
    /// tr L (1/s).
    rate: f64,
    /// Material index.
    material: usize,
}

/// The kinematics of one hexahedron, between [`Model`]'s kinematic and force phases.
struct HexKinematics {
    /// Displacement modes ŝu (m).
    su: hex_modal::Modes,
    /// Mean displacement gradient G.
    g: [[f64; 3]; 3],
    /// Deformation gradient F = I + G.
    f: Matrix3<f64>,
    /// Current volume gradients E_k (m²).
    em: hex_modal::ModeVecs6,
    /// Current volume (m³).
    vol: f64,
    /// J = min(V/V0, det F).
    j: f64,
    /// Velocity gradient (1/s); zeros unless the material reads it.
    l: Matrix3<f64>,
    /// tr L (1/s).
    rate: f64,
    /// Material index.
    material: usize,
}

/// Elements per parallel work item.
const CHUNK: usize = 256;
/// Nodes per parallel work item.
const NODE_CHUNK: usize = 2048;

/// A mesh on plain arrays (SI units).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Reference node coordinates (m).
    pub nodes: Vec<[f64; 3]>,
    /// Hexahedra, VTK / Abaqus C3D8 node order (see [`hex8`]).
    pub hex: Vec<[u32; 8]>,
    /// Material index of each hexahedron into the material slice.
    pub hex_material: Vec<u32>,
    /// Tetrahedra, VTK / Abaqus C3D4 node order (see [`tet4`]).
    pub tet: Vec<[u32; 4]>,
    /// Material index of each tetrahedron.
    pub tet_material: Vec<u32>,
    /// Quadratic tetrahedra, VTK / Abaqus C3D10 order (see [`tet10`]).
    pub tet10: Vec<[u32; 10]>,
    /// Material index of each quadratic tetrahedron.
    pub tet10_material: Vec<u32>,
    /// Mid-edge nodes tied to the midpoints of their edges (slaves, module doc).
    pub ties: Vec<MidsideTie>,
}

impl Mesh {
    /// Number of solid elements: hexahedra, then linear, then quadratic tetrahedra (the
    /// global solid order of the scratch stresses and of the injury tracker).
    pub fn solid_count(&self) -> usize {
        self.hex.len() + self.tet.len() + self.tet10.len()
    }

    /// Corner nodes of global solid element `e` (global order as in [`Mesh::solid_count`]):
    /// the 8 of a hexahedron, the 4 of a tetrahedron, the 4 corners (not the mid-edge nodes)
    /// of a quadratic tetrahedron. Panics if `e ≥ solid_count()`.
    pub fn solid_corners(&self, e: usize) -> &[u32] {
        let (nh, nt) = (self.hex.len(), self.tet.len());
        if e < nh {
            &self.hex[e]
        } else if e < nh + nt {
            &self.tet[e - nh]
        } else {
            &self.tet10[e - nh - nt][..4]
        }
    }

    /// Centroid (m, reference configuration) of the corners of global solid element `e`;
    /// for the straight-sided quadratic tetrahedra this is the element's centroid.
    pub fn solid_centroid(&self, e: usize) -> [f64; 3] {
        let corners = self.solid_corners(e);
        let mut c = [0.0; 3];
        for &n in corners {
            for (ca, xa) in c.iter_mut().zip(self.nodes[n as usize]) {
                *ca += xa;
            }
        }
        c.map(|x| x / corners.len() as f64)
    }
}

/// How tetrahedra treat the volumetric response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TetFormulation {
    /// Plain constant-strain tetrahedron (locks for near-incompressible materials).
    Plain,
    /// Average nodal pressure per material with blend α ∈ [0, 1] of the element's own J
    /// (module doc).
    AverageNodalPressure {
        /// Blend factor α (0: pure nodal average).
        alpha: f64,
    },
}

/// How quadratic tetrahedra treat the volumetric response (module doc, [`tet10`]); in
/// JSON snake case (`"composite_nodal"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Tet10Formulation {
    /// P2/P0: one volume ratio J̄ = V/V0 per element ([`tet10`] module doc).
    ElementPressure,
    /// P2/P1 (Taylor–Hood-like) nodal pressure per material: J̄ interpolated linearly
    /// from corner values J_s = Σ_e v_e,i / Σ_e W_e,i over the quadratic elements of one
    /// material at that corner node (module doc). About a tenth of the P2/P0 pressure
    /// scatter in near-incompressible tissue (tests/solver_fluid_sphere.rs), but the
    /// continuous pressure smooths a compressible material's wave front (a 1-D front
    /// arrives 3.5 % late on 2 mm elements at ν = 0.3, tests/solver_tet10.rs).
    NodalPressure,
    /// Composite P1-iso-P2 / P1 ([`super::tet10_composite`]): 8 linear sub-tetrahedra on
    /// the 10 nodes with their own material states ([`SolverState::tet10_inner_points`]
    /// for the 4 inner ones), the P1 nodal pressure of [`Self::NodalPressure`] (slots at
    /// the corners) and row-sum lumped masses, so that a pressure gradient balances the
    /// lumped inertia (no shear-governed lag under inertial loads). With 4 slots per
    /// corner node against 8 sub-tetrahedra per element, the sub-tetrahedra trade volume
    /// among themselves at no volumetric cost; on the paper's 6 mm mixed head this lets
    /// CSF and brain elements collapse within 4 ms (README).
    Composite,
    /// The composite element with its nodal pressure on all 10 nodes instead of the
    /// corners ([`tet10_composite::PressureNodes::All`]): the average nodal pressure of
    /// [`TetFormulation::AverageNodalPressure`] on the sub-tetrahedra, one slot per (node,
    /// material) pair over corner and mid-edge nodes, J̄_k the mean of its 4 nodes' J_s.
    /// About 1.4 slots per element instead of 0.18, so the sub-tetrahedra trade no more
    /// volume than linear ANP tetrahedra on the same nodes (tests/solver_tet10.rs), and
    /// the inertial balance of [`Self::Composite`] is kept (a linear pressure is in both
    /// spaces). The default.
    #[default]
    CompositeNodal,
}

impl Tet10Formulation {
    /// Whether the elements are composite ([`super::tet10_composite`]).
    pub fn is_composite(self) -> bool {
        matches!(self, Self::Composite | Self::CompositeNodal)
    }

    /// The composite element's pressure nodes (corners unless [`Self::CompositeNodal`]).
    pub fn pressure_nodes(self) -> tet10_composite::PressureNodes {
        match self {
            Self::CompositeNodal => tet10_composite::PressureNodes::All,
            _ => tet10_composite::PressureNodes::Corners,
        }
    }
}

/// A node set whose selected velocity components are prescribed (m/s); zero velocity is a
/// fixed support. The first-step velocity update already applies them.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityConstraint {
    /// Node indices.
    pub nodes: Vec<u32>,
    /// Which components (x, y, z) are prescribed.
    pub dofs: [bool; 3],
    /// Prescribed velocity (m/s) of the selected components.
    pub velocity: [f64; 3],
}

impl VelocityConstraint {
    /// All three components of `nodes` fixed (zero velocity).
    pub fn fixed(nodes: Vec<u32>) -> Self {
        Self {
            nodes,
            dofs: [true; 3],
            velocity: [0.0; 3],
        }
    }
}

/// Solver parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverConfig {
    /// Time step Δt (s); `None`: `safety` × the stable step of the reference mesh, or
    /// exactly the target step with [`Self::mass_scaling`]. A given Δt must not exceed the
    /// (scaled) stable step.
    pub dt: Option<f64>,
    /// Safety factor on the stable step, in (0, 1] (default 0.9).
    pub safety: f64,
    /// Hexahedron hourglass coefficient κ ≥ 0 (default [`hex8::DEFAULT_HOURGLASS`]).
    pub hourglass: f64,
    /// Tetrahedron formulation (default: average nodal pressure, α = 0).
    pub tet: TetFormulation,
    /// Quadratic tetrahedron formulation (default: composite, P1-iso-P2 / P1).
    pub tet10: Tet10Formulation,
    /// Volume stabilisation β ∈ [0, 1] of the composite quadratic tetrahedron: each
    /// sub-tetrahedron takes J̄_k = (1 − β) Σ_i L_ki J_s(i) + β J_k
    /// ([`super::tet10_composite`] module doc, "Volume stabilisation"); default
    /// [`tet10_composite::DEFAULT_BLEND`].
    pub tet10_blend: f64,
    /// Steps between health checks, ≥ 1 (default 100).
    pub check_interval: u64,
    /// Start time t0 (s).
    pub t0: f64,
    /// Prescribed-velocity node sets (a later set overrides an earlier one on shared
    /// components).
    pub constraints: Vec<VelocityConstraint>,
    /// Selective mass scaling to a target time step (module doc); `None` (default): none.
    pub mass_scaling: Option<MassScaling>,
    /// A rigid impactor with a pad against the exterior nodes ([`super::contact`]); its
    /// state is [`SolverState::impactor`]. `None` (default): none.
    pub impactor: Option<Impactor>,
    /// Bulk viscosity (module doc); `None` (default): none.
    pub bulk_viscosity: Option<BulkViscosity>,
}

/// Linear + quadratic bulk viscosity (von Neumann–Richtmyer / LS-DYNA form): in an element
/// whose volume shrinks (ε̇_v = tr D < 0) the pressure is raised by
/// q = ρ L (Q2 L ε̇_v² − Q1 c ε̇_v) (Pa), ρ the material density, c its dilatational wave
/// speed and L the element's reference characteristic length (the one of the stable step);
/// q = 0 in expansion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BulkViscosity {
    /// Linear coefficient Q1 ≥ 0 (LS-DYNA default 0.06).
    pub linear: f64,
    /// Quadratic coefficient Q2 ≥ 0 (LS-DYNA default 1.5).
    pub quadratic: f64,
}

impl Default for BulkViscosity {
    /// Q1 = 0.06, Q2 = 1.5.
    fn default() -> Self {
        Self {
            linear: 0.06,
            quadratic: 1.5,
        }
    }
}

/// Selective (variable) mass scaling parameters: the density of each element whose step
/// safety × L/c is below `target_dt` is raised to ρ (target_dt / (safety L/c))².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassScaling {
    /// Target time step Δt* (s), finite and > 0.
    pub target_dt: f64,
    /// Warn when the added mass exceeds this fraction of the unscaled total mass (≥ 0;
    /// default [`MassScaling::DEFAULT_WARN_ABOVE`] = 0.01, i.e. 1 %).
    pub warn_above: f64,
    /// Re-scale during the run (default true): [`Model::update_time_step`] brings every
    /// element whose step has fallen below the target (the mesh deforms) back to it
    /// ([`rescale`] module doc), as Abaqus/Explicit variable mass scaling and LS-DYNA's
    /// DT2MS < 0 do. `false`: scaled once at set-up, and the step falls as the mesh
    /// deforms.
    pub variable: bool,
}

impl MassScaling {
    /// Default warning threshold: added mass above 1 % of the total.
    pub const DEFAULT_WARN_ABOVE: f64 = 0.01;
    /// Scaling to `target_dt` (s) with the default warning threshold, variable.
    pub fn to_target(target_dt: f64) -> Self {
        Self {
            target_dt,
            warn_above: Self::DEFAULT_WARN_ABOVE,
            variable: true,
        }
    }
}

/// What selective mass scaling did (masses in kg).
#[derive(Debug, Clone, PartialEq)]
pub struct MassScalingReport {
    /// Target time step Δt* (s).
    pub target_dt: f64,
    /// safety × min_e Δt_e of the unscaled reference mesh (s).
    pub natural_dt: f64,
    /// Total unscaled mass Σ_e ρ_e V0_e (kg).
    pub original_mass: f64,
    /// Total added mass Σ_e (ρ'_e − ρ_e) V0_e (kg).
    pub added_mass: f64,
    /// `added_mass / original_mass`.
    pub added_fraction: f64,
    /// Added mass per material index (kg).
    pub added_per_material: Vec<f64>,
    /// Number of scaled hexahedra.
    pub scaled_hex: usize,
    /// Number of scaled tetrahedra.
    pub scaled_tet: usize,
    /// Number of scaled membrane shells.
    pub scaled_shells: usize,
    /// Added mass per membrane material index (kg; [`Membranes::materials`]).
    pub added_per_membrane: Vec<f64>,
    /// Largest density ratio ρ'/ρ (1 when nothing was scaled).
    pub max_density_ratio: f64,
    /// Warnings (the added fraction above the threshold); the library does not print.
    pub warnings: Vec<String>,
}

impl MassScalingReport {
    /// Number of scaled elements (hexahedra, tetrahedra and shells).
    pub fn scaled_elements(&self) -> usize {
        self.scaled_hex + self.scaled_tet + self.scaled_shells
    }
    /// Added mass (kg) per material key, `keys[i]` naming material index i (e.g.
    /// [`super::SolverInput::material_keys`]); entries sharing a key are summed. Errors
    /// when `keys` does not have one entry per material.
    pub fn added_per_key(
        &self,
        keys: &[String],
    ) -> Result<std::collections::BTreeMap<String, f64>, SolverError> {
        if keys.len() != self.added_per_material.len() {
            return Err(invalid(
                "keys",
                format!(
                    "has {} entries for {} materials",
                    keys.len(),
                    self.added_per_material.len()
                ),
            ));
        }
        let mut out = std::collections::BTreeMap::new();
        for (k, &m) in keys.iter().zip(&self.added_per_material) {
            *out.entry(k.clone()).or_insert(0.0) += m;
        }
        Ok(out)
    }
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            dt: None,
            safety: 0.9,
            hourglass: hex8::DEFAULT_HOURGLASS,
            tet: TetFormulation::AverageNodalPressure { alpha: 0.0 },
            tet10: Tet10Formulation::default(),
            tet10_blend: tet10_composite::DEFAULT_BLEND,
            check_interval: 100,
            t0: 0.0,
            constraints: Vec::new(),
            mass_scaling: None,
            impactor: None,
            bulk_viscosity: None,
        }
    }
}

/// Energy account (J); see the module doc.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Energies {
    /// Kinetic energy at the last half step, ½ Σ m |v|².
    pub kinetic: f64,
    /// Kinetic energy of the initial velocities.
    pub initial_kinetic: f64,
    /// Work of the internal forces (strain energy + viscous dissipation + hourglass).
    pub internal: f64,
    /// Stored hourglass energy ½ Σ k q² at the last force evaluation.
    pub hourglass: f64,
    /// Work of the external forces and of the reactions at prescribed velocities (the
    /// impactor's contact forces are not in it: see [`Self::pad_work`]).
    pub external: f64,
    /// Kinetic energy ½ M |V|² of the impactor at the last half step (0 without one).
    #[serde(default)]
    pub impactor_kinetic: f64,
    /// Kinetic energy of the impactor's initial velocity.
    #[serde(default)]
    pub initial_impactor_kinetic: f64,
    /// Work absorbed by the impactor's pad, −(work of the contact forces on the body and
    /// on the impactor) ([`super::contact`]); stored + dissipated.
    #[serde(default)]
    pub pad_work: f64,
    /// Elastic energy stored in the pad at the last contact evaluation.
    #[serde(default)]
    pub pad_stored: f64,
    /// Energy dissipated by the bulk viscosity (part of [`Self::internal`]), accumulated
    /// from the element rates Δt q (−V̇) at the last half-step velocities.
    #[serde(default)]
    pub bulk_viscous: f64,
    /// Kinetic energy removed by re-scaling masses during the run, W_ms = Σ (K − K′) over
    /// the mass changes (J): the velocities keep the momentum, m v = m′ v′
    /// ([`rescale`] module doc).
    #[serde(default)]
    pub mass_scaling: f64,
}

impl Energies {
    /// Energy balance error 100 |E| / max(K, |W_int|, |W_ext|, K0, K_imp, K0_imp,
    /// |W_pad|, |W_ms|) (%) with E = K + K_imp + W_int + W_pad + W_ms − W_ext − K0 −
    /// K0_imp (impactor terms zero without one); 0 when nothing moved.
    pub fn balance_error_percent(&self) -> f64 {
        let e = self.kinetic
            + self.impactor_kinetic
            + self.internal
            + self.pad_work
            + self.mass_scaling
            - self.external
            - self.initial_kinetic
            - self.initial_impactor_kinetic;
        let s = self
            .kinetic
            .max(self.internal.abs())
            .max(self.external.abs())
            .max(self.initial_kinetic)
            .max(self.impactor_kinetic)
            .max(self.initial_impactor_kinetic)
            .max(self.pad_work.abs())
            .max(self.mass_scaling.abs());
        if s > 0.0 {
            100.0 * e.abs() / s
        } else {
            0.0
        }
    }

    /// Energy dissipated by the pad, W_pad − stored (J).
    pub fn pad_dissipated(&self) -> f64 {
        self.pad_work - self.pad_stored
    }
}

/// Everything a run needs to continue bit-identically (serde): counters, nodal fields,
/// material point states and the energy account.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolverState {
    /// Start time t0 (s) of the current constant-Δt segment (the run's start time until
    /// [`Model::set_time_step`] changes the step).
    pub t0: f64,
    /// Time step Δt (s).
    pub dt: f64,
    /// Completed steps n; the displacement is at t_n = t0 + (n − segment_start) Δt.
    pub step: u64,
    /// Step count at which the current constant-Δt segment began (0 for a single segment).
    #[serde(default)]
    pub segment_start: u64,
    /// Time step of the previous segment (s); used on the first step of a new segment.
    #[serde(default)]
    pub previous_dt: f64,
    /// Nodal displacement u = x − X at t_n (m).
    pub displacement: Vec<[f64; 3]>,
    /// Nodal velocity (m/s): v^0 at t0 before the first step (set it for an initial
    /// velocity), v^{n−1/2} after step n ≥ 1.
    pub velocity: Vec<[f64; 3]>,
    /// Material state of each hexahedron (one integration point).
    pub hex_points: Vec<PointState>,
    /// Material state of each tetrahedron.
    pub tet_points: Vec<PointState>,
    /// Material states of each quadratic tetrahedron, one per Gauss point.
    #[serde(default)]
    pub tet10_points: Vec<[PointState; 4]>,
    /// Material states of the 4 inner sub-tetrahedra of each quadratic tetrahedron with
    /// a composite formulation ([`Tet10Formulation::is_composite`]; its corner sub-tetrahedra use
    /// [`Self::tet10_points`]); empty otherwise.
    #[serde(default)]
    pub tet10_inner_points: Vec<[PointState; 4]>,
    /// Membrane shells: thickness stretch λ3 = t/t0 at each integration point of the last
    /// force evaluation (a triangle's one point repeated), see [`super::membrane`].
    #[serde(default)]
    pub shell_thickness_stretch: Vec<[f64; 4]>,
    /// Energy account.
    pub energies: Energies,
    /// State of the impactor ([`SolverConfig::impactor`]): position, velocity, contact
    /// force; `None` without one.
    #[serde(default)]
    pub impactor: Option<ImpactorState>,
    /// Elements re-scaled during the run with their time scales q = sqrt(ρ′/ρ), sorted by
    /// element in the scaling order (hexahedra, tetrahedra, shells, quadratic tetrahedra;
    /// [`rescale`] module doc); empty when nothing was re-scaled. A restored state brings
    /// its masses to the model with [`Model::adopt_state`].
    #[serde(default)]
    pub rescaled: Vec<(u32, f64)>,
    /// Nodes whose lumped mass changed during the run, with that mass (kg), sorted by node
    /// ([`rescale`] module doc).
    #[serde(default)]
    pub rescaled_nodes: Vec<(u32, f64)>,
}

impl SolverState {
    /// Time t_n = t0 + (n − segment_start) Δt (s) of the displacement: exact multiples
    /// of Δt from the start of the current constant-Δt segment (integer counter).
    pub fn time(&self) -> f64 {
        self.t0 + (self.step - self.segment_start) as f64 * self.dt
    }

    /// Length Δt_{n−1} = t_n − t_{n−1} (s) of the last step taken: Δt in a segment, the
    /// previous segment's step right after a change, 0 before the first step.
    pub fn last_step(&self) -> f64 {
        if self.step == 0 {
            0.0
        } else if self.step > self.segment_start {
            self.dt
        } else {
            self.previous_dt
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Fail {
    step: u64,
    jacobian: f64,
    inverted: bool,
}

const NO_FAIL: Fail = Fail {
    step: u64::MAX,
    jacobian: 1.0,
    inverted: false,
};

/// Per-element record of the last force evaluation: first failure, Cauchy stress.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ElemRecord {
    fail: Fail,
    stress: Sym6,
    /// Bulk-viscous dissipation Δt q (−V̇) of the last step (J).
    bulk: f64,
}

/// Buffers reused by every step (allocated once by [`Model::scratch`]; not part of the state).
#[derive(Debug, Clone)]
pub struct Scratch {
    elem_force: Vec<[f64; 3]>,
    internal: Vec<[f64; 3]>,
    external: Vec<[f64; 3]>,
    hex_hourglass: Vec<f64>,
    elem: Vec<ElemRecord>,
    tet_volume: Vec<f64>,
    slot_volume: Vec<f64>,
    /// Current pressure-node volume shares v_e,i of each quadratic tetrahedron (P2/P1:
    /// corners 0–3; composite: [`tet10_composite::pressure_volumes`]).
    tet10_corner: Vec<[f64; 10]>,
    /// Volume ratio J_s of each quadratic (node, material) slot (P2/P1).
    slot10_ratio: Vec<f64>,
    node_energy: Vec<[f64; 4]>,
    /// Contact force of each impactor candidate node (N).
    contact_candidate: Vec<[f64; 3]>,
    /// Contact force per node (N); empty without an impactor.
    contact: Vec<[f64; 3]>,
    /// Membrane shells: failure and stress of the last evaluation.
    shell: Vec<ShellRecord>,
}

impl Scratch {
    /// External nodal forces (N) used by the next [`Model::step`]; [`Model::run`] zeroes
    /// them and lets its load callback fill them every step.
    pub fn external_mut(&mut self) -> &mut [[f64; 3]] {
        &mut self.external
    }
    /// Internal nodal forces f^int (N) of the last force evaluation.
    pub fn internal(&self) -> &[[f64; 3]] {
        &self.internal
    }
    /// Cauchy stress σ (Pa, [`Sym6`] order `[xx, yy, zz, yz, xz, xy]`) of hexahedron `e` at
    /// the last force evaluation (zero for an inverted element).
    pub fn hex_stress(&self, e: usize) -> Sym6 {
        self.elem[e].stress
    }
    /// Cauchy stress σ (Pa, [`Sym6`] order) of tetrahedron `e` at the last force evaluation;
    /// with nodal pressure it is the stress at F̄ (its pressure is the averaged one).
    pub fn tet_stress(&self, e: usize) -> Sym6 {
        self.elem[self.hex_hourglass.len() + e].stress
    }
    /// Volume-averaged Cauchy stress σ (Pa, [`Sym6`] order) of quadratic tetrahedron `e` at
    /// the last force evaluation: Σ_g V_g σ̄_g / V over its Gauss points (F-bar stresses,
    /// bulk viscosity excluded; zero for an inverted element).
    pub fn tet10_stress(&self, e: usize) -> Sym6 {
        self.elem[self.hex_hourglass.len() + self.tet_volume.len() + e].stress
    }
    /// Cauchy stress σ (Pa, [`Sym6`] order) of global solid element `e` (hexahedra, then
    /// linear, then quadratic tetrahedra, as [`Mesh::solid_corners`]): the value of
    /// [`Self::hex_stress`], [`Self::tet_stress`] or [`Self::tet10_stress`] for its kind.
    pub fn solid_stress(&self, e: usize) -> Sym6 {
        self.elem[e].stress
    }
    /// Stored hourglass energy ½ k Σ q² (J) of each hexahedron at the last evaluation.
    pub fn hex_hourglass_energy(&self) -> &[f64] {
        &self.hex_hourglass
    }
    /// Impactor contact force per node (N) of the last step (empty without an impactor).
    pub fn contact_forces(&self) -> &[[f64; 3]] {
        &self.contact
    }
    /// Area-weighted mean Cauchy stress σ (Pa, global frame, [`Sym6`] order; in the shell's
    /// tangent plane) of membrane shell `s` at the last force evaluation.
    pub fn shell_stress(&self, s: usize) -> Sym6 {
        self.shell[s].stress
    }
}

/// A set-up model: mesh, materials, reference geometry, masses, assembly tables.
#[derive(Debug, Clone)]
pub struct Model {
    mesh: Mesh,
    materials: Vec<Solid>,
    config: SolverConfig,
    dt: f64,
    step_factors: Vec<StepFactors>,
    wave_speed: Vec<f64>,
    mass: Vec<f64>,
    /// Reference modal data of the hexahedra (coordinate modes, mean gradients:
    /// [`hex_modal`]).
    hex_ref: Vec<HexReference>,
    hex_v0: Vec<f64>,
    hex_k0: Vec<f64>,
    tet_b0: Vec<[[f64; 3]; 4]>,
    tet_v0: Vec<f64>,
    /// Reference characteristic lengths (m), hexahedra then tetrahedra (bulk viscosity).
    elem_len0: Vec<f64>,
    density: Vec<f64>,
    gather_ptr: Vec<u32>,
    gather_idx: Vec<u32>,
    /// Average-nodal-pressure slots of the tetrahedra (entries 4e + corner).
    slots: CornerSlots<4>,
    bc_mask: Vec<u8>,
    bc_velocity: Vec<[f64; 3]>,
    /// Per element sqrt(ρ'/ρ) (hexahedra, tetrahedra, then shells); empty: no scaling.
    time_scale: Vec<f64>,
    /// Per element added mass (kg), hexahedra, tetrahedra, then shells; empty: no scaling.
    added_mass: Vec<f64>,
    scaling_report: Option<MassScalingReport>,
    /// The scaling at set-up (time scales, added masses, nodal masses, report), kept for
    /// [`Model::adopt_state`] with variable mass scaling; `None` otherwise.
    scaling_setup: Option<Box<rescale::Setup>>,
    /// The run-time re-scaling these masses carry (as [`SolverState::rescaled`] and
    /// [`SolverState::rescaled_nodes`]).
    rescaled: Vec<(u32, f64)>,
    rescaled_nodes: Vec<(u32, f64)>,
    /// Membrane shells ([`super::membrane`]).
    shells: ShellModel,
    /// Quadratic tetrahedra: reference Gauss data, V0, element lumped masses (kg, unscaled)
    /// and reference lengths c Δt_e (m, bulk viscosity).
    tet10_ref: Vec<tet10::Reference>,
    tet10_v0: Vec<f64>,
    tet10_mass: Vec<[f64; 10]>,
    tet10_len0: Vec<f64>,
    /// Per material (K, μ) of the tet10 step bound: K = ρc² − 4μ/3, μ the initial shear
    /// modulus (Pa).
    bound_moduli: Vec<(f64, f64)>,
    /// Nodal-pressure slots of the quadratic tetrahedra's pressure nodes (entries 10 e + i;
    /// corners, or all 10 nodes with [`Tet10Formulation::CompositeNodal`]; W_s = Σ W_e,i).
    slots10: CornerSlots<10>,
    /// Composite sub-tetrahedra of every quadratic tetrahedron
    /// ([`Tet10Formulation::is_composite`]; empty otherwise).
    composite: Vec<tet10_composite::Reference>,
    /// Per material: whether its elements take the averaged volume ratio (F-bar; nodal
    /// pressure, P2/P0, P2/P1, composite) or their own J ([`Solid::admits_f_bar`]).
    f_bar: Vec<bool>,
}

/// Nodal-pressure slots: one per (node, material) pair of element nodes (N per element),
/// in ascending (node, material) order. `of[e][c]` is the slot of node c of element e (0
/// for a node that is not a pressure node), `entry` (CSR by `ptr`) the entries N e + c of
/// each slot ascending, `w0` the sum of the entries' reference weights (m³).
#[derive(Debug, Clone, Default)]
struct CornerSlots<const N: usize> {
    of: Vec<[u32; N]>,
    ptr: Vec<u32>,
    entry: Vec<u32>,
    w0: Vec<f64>,
}

impl<const N: usize> CornerSlots<N> {
    /// The slots of `corners` (node, material, entry N e + c) of `n_elem` elements, with
    /// reference weight `weight(entry)` (m³).
    fn new(
        corners: impl Iterator<Item = (u32, u32, u32)>,
        n_elem: usize,
        weight: impl Fn(usize) -> f64,
    ) -> Self {
        let mut corners: Vec<(u32, u32, u32)> = corners.collect();
        corners.sort_unstable();
        let mut out = Self {
            of: vec![[0u32; N]; n_elem],
            ptr: vec![0u32],
            entry: Vec::with_capacity(corners.len()),
            w0: Vec::new(),
        };
        let mut i = 0;
        while i < corners.len() {
            let (n, m, _) = corners[i];
            let s = out.w0.len() as u32;
            let mut w0 = 0.0;
            while i < corners.len() && corners[i].0 == n && corners[i].1 == m {
                let entry = corners[i].2 as usize;
                out.entry.push(entry as u32);
                w0 += weight(entry);
                out.of[entry / N][entry % N] = s;
                i += 1;
            }
            out.w0.push(w0);
            out.ptr.push(out.entry.len() as u32);
        }
        out
    }

    /// Volume ratio of every slot into `out`: Σ_entries `current(entry)` / W_s, summed in
    /// entry order (parallel over fixed chunks of slots: deterministic).
    fn ratios(&self, out: &mut [f64], current: impl Fn(usize) -> f64 + Sync) {
        out.par_chunks_mut(NODE_CHUNK)
            .enumerate()
            .for_each(|(c, sc)| {
                for (k, r) in sc.iter_mut().enumerate() {
                    let s = c * NODE_CHUNK + k;
                    let mut acc = 0.0;
                    for &i in &self.entry[self.ptr[s] as usize..self.ptr[s + 1] as usize] {
                        acc += current(i as usize);
                    }
                    *r = acc / self.w0[s];
                }
            });
    }
}

#[inline(always)]
fn gather<const N: usize>(conn: &[u32; N], a: &[[f64; 3]]) -> [[f64; 3]; N] {
    std::array::from_fn(|i| a[conn[i] as usize])
}

/// Current nodal coordinates x = X + u of an element: reference `nodes` plus the element's
/// gathered displacements `ue`.
#[inline(always)]
fn current<const N: usize>(
    conn: &[u32; N],
    nodes: &[[f64; 3]],
    ue: &[[f64; 3]; N],
) -> [[f64; 3]; N] {
    let mut x = gather(conn, nodes);
    for (xi, ui) in x.iter_mut().zip(ue) {
        for k in 0..3 {
            xi[k] += ui[k];
        }
    }
    x
}

#[inline]
fn stress_forces<const N: usize>(s: &Matrix3<f64>, d: &[[f64; 3]; N], out: &mut [[f64; 3]]) {
    for i in 0..N {
        for r in 0..3 {
            out[i][r] = s[(r, 0)] * d[i][0] + s[(r, 1)] * d[i][1] + s[(r, 2)] * d[i][2];
        }
    }
}

/// x > 0 and not NaN.
#[inline]
fn is_positive(x: f64) -> bool {
    x > 0.0
}

fn finite_block(f: &[[f64; 3]]) -> bool {
    f.iter().all(|v| v.iter().all(|c| c.is_finite()))
}

impl Model {
    /// Validates the mesh, materials and configuration and precomputes the reference
    /// geometry (B0, V0), the lumped masses, the assembly tables and the time step. Errors
    /// name the element, node or parameter (e.g. a node index out of range, a reference
    /// volume ≤ 0, a node in no element, Δt above the stable step).
    pub fn new(
        mesh: Mesh,
        materials: Vec<Solid>,
        config: SolverConfig,
    ) -> Result<Self, SolverError> {
        Self::with_membranes(mesh, materials, Membranes::default(), config)
    }

    /// As [`Self::new`], with the membrane shells `membranes` on the mesh's nodes
    /// ([`super::membrane`]): their lumped masses, stable steps, mass scaling and forces
    /// join the solids'. Errors also name a bad shell (node out of range, repeated node,
    /// thickness ≤ 0, degenerate reference shell, material index out of range).
    pub fn with_membranes(
        mesh: Mesh,
        materials: Vec<Solid>,
        membranes: Membranes,
        config: SolverConfig,
    ) -> Result<Self, SolverError> {
        let nn = mesh.nodes.len();
        for (i, x) in mesh.nodes.iter().enumerate() {
            if !x.iter().all(|c| c.is_finite()) {
                return Err(invalid(
                    format!("node {i}"),
                    format!("coordinates {x:?} are not finite"),
                ));
            }
        }
        if mesh.hex_material.len() != mesh.hex.len() {
            return Err(invalid(
                "mesh.hex_material",
                format!(
                    "has {} entries for {} hexahedra",
                    mesh.hex_material.len(),
                    mesh.hex.len()
                ),
            ));
        }
        if mesh.tet_material.len() != mesh.tet.len() {
            return Err(invalid(
                "mesh.tet_material",
                format!(
                    "has {} entries for {} tetrahedra",
                    mesh.tet_material.len(),
                    mesh.tet.len()
                ),
            ));
        }
        if !(config.safety > 0.0 && config.safety <= 1.0) {
            return Err(invalid(
                "config.safety",
                format!("{} is not in (0, 1]", config.safety),
            ));
        }
        if !(config.hourglass >= 0.0 && config.hourglass.is_finite()) {
            return Err(invalid(
                "config.hourglass",
                format!("{} must be finite and ≥ 0", config.hourglass),
            ));
        }
        if let TetFormulation::AverageNodalPressure { alpha } = config.tet {
            if !(0.0..=1.0).contains(&alpha) {
                return Err(invalid(
                    "config.tet.alpha",
                    format!("{alpha} is not in [0, 1]"),
                ));
            }
        }
        if !(0.0..=1.0).contains(&config.tet10_blend) {
            return Err(invalid(
                "config.tet10_blend",
                format!("{} is not in [0, 1]", config.tet10_blend),
            ));
        }
        if config.check_interval == 0 {
            return Err(invalid("config.check_interval", "must be ≥ 1"));
        }
        if !config.t0.is_finite() {
            return Err(invalid("config.t0", format!("{} is not finite", config.t0)));
        }
        if let Some(ms) = &config.mass_scaling {
            if !(ms.target_dt > 0.0 && ms.target_dt.is_finite()) {
                return Err(invalid(
                    "config.mass_scaling.target_dt",
                    format!("{} s must be finite and > 0", ms.target_dt),
                ));
            }
            if !(ms.warn_above >= 0.0 && ms.warn_above.is_finite()) {
                return Err(invalid(
                    "config.mass_scaling.warn_above",
                    format!("{} must be finite and ≥ 0", ms.warn_above),
                ));
            }
        }
        if let Some(imp) = &config.impactor {
            imp.check_nodes(nn)
                .map_err(|e| invalid("config.impactor", e.to_string()))?;
        }
        let nm = materials.len();
        let check_conn =
            |kind: &str, e: usize, conn: &[u32], mat: u32| -> Result<(), SolverError> {
                for (c, &n) in conn.iter().enumerate() {
                    if n as usize >= nn {
                        return Err(invalid(
                            format!("{kind} {e} node {c}"),
                            format!("index {n} out of range ({nn} nodes)"),
                        ));
                    }
                }
                if mat as usize >= nm {
                    return Err(invalid(
                        format!("{kind} {e} material"),
                        format!("index {mat} out of range ({nm} materials)"),
                    ));
                }
                Ok(())
            };
        let mut mass = vec![0.0; nn];
        let mut hex_ref = Vec::with_capacity(mesh.hex.len());
        let mut hex_v0 = Vec::with_capacity(mesh.hex.len());
        let mut hex_k0 = Vec::with_capacity(mesh.hex.len());
        // Hourglass modulus: the initial Young's modulus, or the bulk modulus for a material
        // without shear stiffness (a gas: E = 0 would leave its hourglass modes free).
        let young: Vec<f64> = materials
            .iter()
            .map(|m| {
                let mo = m.initial_moduli();
                if mo.shear > 0.0 {
                    9.0 * mo.bulk * mo.shear / (3.0 * mo.bulk + mo.shear)
                } else {
                    mo.bulk
                }
            })
            .collect();
        for (e, conn) in mesh.hex.iter().enumerate() {
            check_conn("hex", e, conn, mesh.hex_material[e])?;
            let x = gather(conn, &mesh.nodes);
            let (d, v) = hex8::volume_derivatives(&x);
            if !is_positive(v) {
                return Err(invalid(
                    format!("hex {e}"),
                    format!("reference volume {v} m³ ≤ 0 (node order must be VTK/C3D8)"),
                ));
            }
            hex_ref.push(HexReference::new(&x));
            hex_k0.push(hex8::hourglass_stiffness(
                &d,
                v,
                young[mesh.hex_material[e] as usize],
                config.hourglass,
            ));
            hex_v0.push(v);
            let m = materials[mesh.hex_material[e] as usize].density() * v / 8.0;
            for &n in conn {
                mass[n as usize] += m;
            }
        }
        let mut tet_b0 = Vec::with_capacity(mesh.tet.len());
        let mut tet_v0 = Vec::with_capacity(mesh.tet.len());
        for (e, conn) in mesh.tet.iter().enumerate() {
            check_conn("tet", e, conn, mesh.tet_material[e])?;
            let x = gather(conn, &mesh.nodes);
            let (d, v) = tet4::volume_derivatives(&x);
            if !is_positive(v) {
                return Err(invalid(
                    format!("tet {e}"),
                    format!("reference volume {v} m³ ≤ 0 (node order must be VTK/C3D4)"),
                ));
            }
            tet_b0.push(d.map(|di| di.map(|c| c / v)));
            tet_v0.push(v);
            let m = materials[mesh.tet_material[e] as usize].density() * v / 4.0;
            for &n in conn {
                mass[n as usize] += m;
            }
        }
        if mesh.tet10_material.len() != mesh.tet10.len() {
            return Err(invalid(
                "mesh.tet10_material",
                format!(
                    "has {} entries for {} quadratic tetrahedra",
                    mesh.tet10_material.len(),
                    mesh.tet10.len()
                ),
            ));
        }
        let mut tet10_ref = Vec::with_capacity(mesh.tet10.len());
        let mut tet10_v0 = Vec::with_capacity(mesh.tet10.len());
        let mut tet10_mass = Vec::with_capacity(mesh.tet10.len());
        let mut composite = Vec::new();
        for (e, conn) in mesh.tet10.iter().enumerate() {
            check_conn("tet10", e, conn, mesh.tet10_material[e])?;
            let x = gather(conn, &mesh.nodes);
            let r = tet10::Reference::new(&x).map_err(|g| {
                invalid(
                    format!("tet10 {e}"),
                    format!(
                        "reference Jacobian ≤ 0 at Gauss point {g} (node order must be VTK/C3D10, mid-edge nodes near their edges)"
                    ),
                )
            })?;
            let v = r.volume();
            let m = materials[mesh.tet10_material[e] as usize].density() * v;
            let me = if config.tet10.is_composite() {
                let c =
                    tet10_composite::Reference::with_pressure(&x, config.tet10.pressure_nodes())
                        .map_err(|k| {
                            invalid(
                                format!("tet10 {e}"),
                                format!("composite sub-tetrahedron {k} has a volume ≤ 0"),
                            )
                        })?;
                let f = c.mass_fractions();
                composite.push(c);
                f.map(|f| f * m)
            } else {
                tet10::mass_fractions(&x).map(|f| f * m)
            };
            for (&n, &mi) in conn.iter().zip(&me) {
                mass[n as usize] += mi;
            }
            tet10_ref.push(r);
            tet10_v0.push(v);
            tet10_mass.push(me);
        }
        // Membrane shells: reference data and lumped masses.
        let shells = ShellModel::new(membranes, &mesh.nodes)?;
        for s in 0..shells.len() {
            let m = shells.mass(s);
            for (&n, &w) in shells.nodes(s).iter().zip(shells.fractions(s)) {
                mass[n as usize] += m * w;
            }
        }
        if let Some(n) = mass.iter().position(|&m| !is_positive(m)) {
            return Err(invalid(
                format!("node {n}"),
                "belongs to no element (zero mass)",
            ));
        }
        let mut is_slave = vec![false; nn];
        for (t, tie) in mesh.ties.iter().enumerate() {
            for &n in [tie.node].iter().chain(&tie.ends) {
                if n as usize >= nn {
                    return Err(invalid(
                        format!("tie {t}"),
                        format!("node {n} out of range ({nn} nodes)"),
                    ));
                }
            }
            if tie.ends[0] == tie.ends[1] || tie.ends.contains(&tie.node) {
                return Err(invalid(
                    format!("tie {t}"),
                    format!(
                        "node {} with ends {:?}: three distinct nodes needed",
                        tie.node, tie.ends
                    ),
                ));
            }
            if std::mem::replace(&mut is_slave[tie.node as usize], true) {
                return Err(invalid(
                    format!("tie {t}"),
                    format!("node {} is tied twice", tie.node),
                ));
            }
        }
        for (t, tie) in mesh.ties.iter().enumerate() {
            if let Some(&n) = tie.ends.iter().find(|&&n| is_slave[n as usize]) {
                return Err(invalid(
                    format!("tie {t}"),
                    format!("end node {n} is itself a tied (slave) node"),
                ));
            }
        }
        // Gather table: node → entries of the element force buffer, in mesh order.
        let nh = mesh.hex.len();
        let mut count = vec![0u32; nn + 1];
        for conn in &mesh.hex {
            for &n in conn {
                count[n as usize + 1] += 1;
            }
        }
        for conn in &mesh.tet {
            for &n in conn {
                count[n as usize + 1] += 1;
            }
        }
        for s in 0..shells.len() {
            for &n in shells.nodes(s) {
                count[n as usize + 1] += 1;
            }
        }
        for conn in &mesh.tet10 {
            for &n in conn {
                count[n as usize + 1] += 1;
            }
        }
        for i in 0..nn {
            count[i + 1] += count[i];
        }
        let gather_ptr = count.clone();
        let mut fill = count;
        let mut gather_idx = vec![0u32; gather_ptr[nn] as usize];
        for (e, conn) in mesh.hex.iter().enumerate() {
            for (c, &n) in conn.iter().enumerate() {
                gather_idx[fill[n as usize] as usize] = (8 * e + c) as u32;
                fill[n as usize] += 1;
            }
        }
        for (e, conn) in mesh.tet.iter().enumerate() {
            for (c, &n) in conn.iter().enumerate() {
                gather_idx[fill[n as usize] as usize] = (8 * nh + 4 * e + c) as u32;
                fill[n as usize] += 1;
            }
        }
        // Shell s writes its corner c at 8 nh + 4 nt + 4 s + c (after the solids).
        let shell_base = 8 * nh + 4 * mesh.tet.len();
        for s in 0..shells.len() {
            for (c, &n) in shells.nodes(s).iter().enumerate() {
                gather_idx[fill[n as usize] as usize] = (shell_base + 4 * s + c) as u32;
                fill[n as usize] += 1;
            }
        }
        // Quadratic tetrahedron e writes its node c at 8 nh + 4 nt + 4 ns + 10 e + c.
        let tet10_base = shell_base + 4 * shells.len();
        for (e, conn) in mesh.tet10.iter().enumerate() {
            for (c, &n) in conn.iter().enumerate() {
                gather_idx[fill[n as usize] as usize] = (tet10_base + 10 * e + c) as u32;
                fill[n as usize] += 1;
            }
        }
        // ANP slots: one per (node, material) pair used by tetrahedra.
        let slots = CornerSlots::new(
            mesh.tet.iter().enumerate().flat_map(|(e, conn)| {
                let m = mesh.tet_material[e];
                conn.iter()
                    .enumerate()
                    .map(move |(c, &n)| (n, m, (4 * e + c) as u32))
            }),
            mesh.tet.len(),
            |entry| 0.25 * tet_v0[entry / 4],
        );
        // P2/P1 and composite slots: one per (pressure node, material) pair of the
        // quadratic tetrahedra (the corners, or all 10 nodes with the all-node composite).
        let pressure_nodes = config.tet10.pressure_nodes().count();
        let slots10 = CornerSlots::<10>::new(
            mesh.tet10.iter().enumerate().flat_map(|(e, conn)| {
                let m = mesh.tet10_material[e];
                conn[..pressure_nodes]
                    .iter()
                    .enumerate()
                    .map(move |(c, &n)| (n, m, (10 * e + c) as u32))
            }),
            mesh.tet10.len(),
            |entry| match composite.get(entry / 10) {
                Some(c) => c.pressure_weights()[entry % 10],
                None => tet10_ref[entry / 10].corner_weights()[entry % 10],
            },
        );
        // Constraints.
        let mut bc_mask = vec![0u8; nn];
        let mut bc_velocity = vec![[0.0; 3]; nn];
        for (ci, c) in config.constraints.iter().enumerate() {
            if !c.velocity.iter().all(|v| v.is_finite()) {
                return Err(invalid(
                    format!("constraint {ci}"),
                    format!("velocity {:?} is not finite", c.velocity),
                ));
            }
            for &n in &c.nodes {
                if n as usize >= nn {
                    return Err(invalid(
                        format!("constraint {ci}"),
                        format!("node {n} out of range ({nn} nodes)"),
                    ));
                }
                for (k, (&on, &vel)) in c.dofs.iter().zip(&c.velocity).enumerate() {
                    if on {
                        bc_mask[n as usize] |= 1 << k;
                        bc_velocity[n as usize][k] = vel;
                    }
                }
            }
        }
        let wave_speed: Vec<f64> = materials.iter().map(|m| m.wave_speed()).collect();
        let bound_moduli: Vec<(f64, f64)> = materials
            .iter()
            .zip(&wave_speed)
            .map(|(m, c)| {
                let mu = m.initial_moduli().shear.max(0.0);
                ((m.density() * c * c - 4.0 * mu / 3.0).max(0.0), mu)
            })
            .collect();
        let density = materials.iter().map(|m| m.density()).collect();
        let mut elem_len0 = Vec::with_capacity(mesh.hex.len() + mesh.tet.len());
        for (conn, &v) in mesh.hex.iter().zip(&hex_v0) {
            elem_len0.push(hex8::characteristic_length(&gather(conn, &mesh.nodes), v));
        }
        for (conn, &v) in mesh.tet.iter().zip(&tet_v0) {
            elem_len0.push(tet4::characteristic_length(&gather(conn, &mesh.nodes), v));
        }
        if let Some(bv) = &config.bulk_viscosity {
            if !(bv.linear >= 0.0 && bv.linear.is_finite()) {
                return Err(invalid(
                    "config.bulk_viscosity.linear",
                    format!("{} must be finite and ≥ 0", bv.linear),
                ));
            }
            if !(bv.quadratic >= 0.0 && bv.quadratic.is_finite()) {
                return Err(invalid(
                    "config.bulk_viscosity.quadratic",
                    format!("{} must be finite and ≥ 0", bv.quadratic),
                ));
            }
        }
        let zero = vec![[0.0; 3]; nn];
        let f_bar = materials.iter().map(Solid::admits_f_bar).collect();
        let mut model = Self {
            mesh,
            materials,
            config,
            dt: 0.0,
            step_factors: Vec::new(),
            wave_speed,
            mass,
            hex_ref,
            hex_v0,
            hex_k0,
            tet_b0,
            tet_v0,
            elem_len0,
            density,
            gather_ptr,
            gather_idx,
            slots,
            bc_mask,
            bc_velocity,
            time_scale: Vec::new(),
            added_mass: Vec::new(),
            scaling_report: None,
            scaling_setup: None,
            rescaled: Vec::new(),
            rescaled_nodes: Vec::new(),
            shells,
            tet10_ref,
            tet10_v0,
            tet10_mass,
            tet10_len0: Vec::new(),
            bound_moduli,
            slots10,
            composite,
            f_bar,
        };
        model.tet10_len0 = (0..model.mesh.tet10.len())
            .map(|e| {
                model.tet10_natural_step(e, &zero)
                    * model.wave_speed[model.mesh.tet10_material[e] as usize]
            })
            .collect();
        if let Some(ms) = model.config.mass_scaling {
            model.scale_masses(ms, &zero);
        }
        // Ties: the slave's lumped mass to its ends (after mass scaling).
        for tie in &model.mesh.ties {
            let m = std::mem::replace(&mut model.mass[tie.node as usize], 0.0);
            model.mass[tie.ends[0] as usize] += 0.5 * m;
            model.mass[tie.ends[1] as usize] += 0.5 * m;
        }
        if model.config.mass_scaling.is_some_and(|ms| ms.variable) {
            model.scaling_setup = Some(Box::new(rescale::Setup {
                time_scale: model.time_scale.clone(),
                added_mass: model.added_mass.clone(),
                mass: model.mass.clone(),
                report: model.scaling_report.clone(),
            }));
        }
        let (stable, kind, element) = model.stable_time_step(&zero);
        let dt = match model.config.dt {
            Some(dt) => {
                if !(dt > 0.0 && dt.is_finite()) {
                    return Err(invalid(
                        "config.dt",
                        format!("{dt} s must be finite and > 0"),
                    ));
                }
                if dt > stable {
                    return Err(SolverError::UnstableTimeStep {
                        dt,
                        stable,
                        kind,
                        element,
                    });
                }
                dt
            }
            None => match model.config.mass_scaling {
                // Every element meets the target after scaling (module doc).
                Some(ms) => ms.target_dt,
                None => model.config.safety * stable,
            },
        };
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(invalid(
                "stable time step",
                format!("{stable} s is not usable (check the materials' wave speeds)"),
            ));
        }
        model.dt = dt;
        model.step_factors = model.materials.iter().map(|m| m.step_factors(dt)).collect();
        Ok(model)
    }

    /// The time step Δt (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Changes the time step to `dt` (s) for the following steps (e.g. after
    /// [`Self::stable_time_step`] of the deformed mesh fell), for this model and `state`.
    /// Time stays exact: a new constant-Δt segment starts at t_seg = the state's current
    /// time, and t = t_seg + k Δt with the integer k counted from there
    /// ([`SolverState::segment_start`]); the first step of the segment advances the
    /// velocities by (Δt_old + Δt)/2, the variable-step leapfrog, which keeps the momentum
    /// and energy accounts exact. The material step factors (Prony) are recomputed. With
    /// the state's own Δt it only aligns a model rebuilt for a restored snapshot. Errors
    /// when dt is not finite and > 0 or exceeds the stable step of the current geometry
    /// (with the scaled masses), or on a state of another model.
    pub fn set_time_step(&mut self, dt: f64, state: &mut SolverState) -> Result<(), SolverError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(invalid("dt", format!("{dt} s must be finite and > 0")));
        }
        if state.displacement.len() != self.mesh.nodes.len() {
            return Err(invalid("state", "sizes do not match this model"));
        }
        let (stable, kind, element) = self.stable_time_step(&state.displacement);
        if dt > stable {
            return Err(SolverError::UnstableTimeStep {
                dt,
                stable,
                kind,
                element,
            });
        }
        if dt != state.dt {
            state.t0 = state.time();
            state.previous_dt = state.dt;
            state.segment_start = state.step;
            state.dt = dt;
        }
        self.dt = dt;
        self.step_factors = self.materials.iter().map(|m| m.step_factors(dt)).collect();
        Ok(())
    }

    /// Recomputes the step from the deformed mesh: Δt' = safety × [`Self::stable_time_step`]
    /// at the state's displacement, applied with [`Self::set_time_step`] when it is smaller
    /// than Δt by more than 1 % (the safety factor covers the rest, and the tiny drifts of
    /// the mass-scaled elements, which sit at the target step, start no new segments);
    /// returns the step in use. An inverted element (no positive stable step) leaves Δt
    /// as it is: the next [`Self::check`] reports it. With variable mass scaling
    /// ([`MassScaling::variable`]) the elements whose step fell below the target are
    /// re-scaled first ([`rescale`] module doc), so Δt stays at the target.
    pub fn update_time_step(&mut self, state: &mut SolverState) -> Result<f64, SolverError> {
        if state.displacement.len() != self.mesh.nodes.len() {
            return Err(invalid("state", "sizes do not match this model"));
        }
        self.check_rescaled(state)?;
        let stable = match self.rescale_masses(state) {
            Some(stable) => stable,
            None => self.stable_time_step(&state.displacement).0,
        };
        if !(stable > 0.0 && stable.is_finite()) {
            // An inverted element (no stable step): the next check names it.
            return Ok(state.dt);
        }
        let dt = self.config.safety * stable;
        if dt < 0.99 * state.dt {
            self.set_time_step(dt, state)?;
        }
        Ok(state.dt)
    }

    /// The configuration the model was built with.
    pub fn config(&self) -> &SolverConfig {
        &self.config
    }

    /// The same model with `impactor` as [`SolverConfig::impactor`] (replacing any), and
    /// `state` (at rest, step 0) given its initial impactor state; e.g. after
    /// [`super::impact_site`] has used this model's masses. Make the [`Scratch`] after this
    /// call. Errors when the state has already been stepped or the impactor's nodes are
    /// out of range.
    pub fn with_impactor(
        mut self,
        impactor: Impactor,
        state: &mut SolverState,
    ) -> Result<Self, SolverError> {
        if state.step != 0 {
            return Err(invalid(
                "state.step",
                format!(
                    "{} steps taken; add the impactor before the first",
                    state.step
                ),
            ));
        }
        impactor
            .check_nodes(self.mesh.nodes.len())
            .map_err(|e| invalid("impactor", e.to_string()))?;
        state.impactor = Some(impactor.initial_state());
        self.config.impactor = Some(impactor);
        Ok(self)
    }
    /// Lumped nodal masses (kg).
    pub fn mass(&self) -> &[f64] {
        &self.mass
    }
    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }
    /// Reference volumes V0 of the hexahedra (m³).
    pub fn hex_reference_volume(&self) -> &[f64] {
        &self.hex_v0
    }
    /// Reference volumes V0 of the tetrahedra (m³).
    pub fn tet_reference_volume(&self) -> &[f64] {
        &self.tet_v0
    }

    /// The mass-scaling report (`None` when [`SolverConfig::mass_scaling`] is `None`).
    pub fn mass_scaling(&self) -> Option<&MassScalingReport> {
        self.scaling_report.as_ref()
    }
    /// Mass (kg) added to each hexahedron by mass scaling (empty without scaling).
    pub fn hex_added_mass(&self) -> &[f64] {
        &self.added_mass[..self.added_mass.len().min(self.mesh.hex.len())]
    }
    /// Mass (kg) added to each tetrahedron by mass scaling (empty without scaling).
    pub fn tet_added_mass(&self) -> &[f64] {
        let nh = self.mesh.hex.len();
        let end = (nh + self.mesh.tet.len()).min(self.added_mass.len());
        &self.added_mass[nh.min(end)..end]
    }
    /// Mass (kg) added to each membrane shell by mass scaling (empty without scaling).
    pub fn shell_added_mass(&self) -> &[f64] {
        let start = (self.mesh.hex.len() + self.mesh.tet.len()).min(self.added_mass.len());
        let end = (start + self.shells.len()).min(self.added_mass.len());
        &self.added_mass[start..end]
    }
    /// Mass (kg) added to each quadratic tetrahedron by mass scaling (empty without
    /// scaling).
    pub fn tet10_added_mass(&self) -> &[f64] {
        let start = (self.mesh.hex.len() + self.mesh.tet.len() + self.shells.len())
            .min(self.added_mass.len());
        &self.added_mass[start..]
    }
    /// Reference volumes V0 of the quadratic tetrahedra (m³).
    pub fn tet10_reference_volume(&self) -> &[f64] {
        &self.tet10_v0
    }
    /// HRZ lumped masses (kg, unscaled) of the nodes of each quadratic tetrahedron
    /// ([`tet10::mass_fractions`] × ρ V0).
    pub fn tet10_element_mass(&self) -> &[[f64; 10]] {
        &self.tet10_mass
    }
    /// The membrane shells of the model (empty without them).
    pub fn membranes(&self) -> &Membranes {
        &self.shells.set
    }
    /// Reference areas A0 of the membrane shells (m²).
    pub fn shell_reference_area(&self) -> Vec<f64> {
        (0..self.shells.len())
            .map(|s| self.shells.area0(s))
            .collect()
    }

    /// Stored hourglass energy ½ k Σ q² (J) per material index at the last force evaluation
    /// in `scratch` (the sum of [`Scratch::hex_hourglass_energy`] over the hexahedra of each
    /// material); its total is [`Energies::hourglass`].
    pub fn hourglass_per_material(&self, scratch: &Scratch) -> Vec<f64> {
        let mut out = vec![0.0; self.materials.len()];
        for (&m, &e) in self
            .mesh
            .hex_material
            .iter()
            .zip(scratch.hex_hourglass_energy())
        {
            out[m as usize] += e;
        }
        out
    }

    /// Selective mass scaling (module doc): per-element density ratios, added nodal masses
    /// and the report, from the unscaled element steps at displacement `u`; one loop over
    /// the scaling order with the rules of [`rescale`] (mass, lumping, report).
    fn scale_masses(&mut self, ms: MassScaling, u: &[[f64; 3]]) {
        let s = self.config.safety;
        let n = self.scaling_len();
        self.time_scale = vec![1.0; n];
        self.added_mass = vec![0.0; n];
        self.scaling_report = Some(MassScalingReport {
            target_dt: ms.target_dt,
            natural_dt: f64::INFINITY,
            original_mass: 0.0,
            added_mass: 0.0,
            added_fraction: 0.0,
            added_per_material: vec![0.0; self.materials.len()],
            scaled_hex: 0,
            scaled_tet: 0,
            scaled_shells: 0,
            added_per_membrane: vec![0.0; self.shells.set.materials.len()],
            max_density_ratio: 1.0,
            warnings: Vec::new(),
        });
        let (mut original, mut natural) = (0.0, f64::INFINITY);
        let mut delta = vec![0.0; self.mass.len()];
        for g in 0..n {
            let dte = self.natural_step_of(g, u);
            original += self.element_mass0(g).0;
            natural = natural.min(s * dte);
            if s * dte < ms.target_dt {
                self.raise_scale(g, ms.target_dt / (s * dte), &mut delta);
            }
        }
        for (m, d) in self.mass.iter_mut().zip(&delta) {
            *m += d;
        }
        let r = self.scaling_report.as_mut().expect("set above");
        r.natural_dt = natural;
        r.original_mass = original;
        r.added_fraction = if original > 0.0 {
            r.added_mass / original
        } else {
            0.0
        };
        if r.added_fraction > ms.warn_above {
            r.warnings.push(format!(
                "mass scaling to Δt = {:e} s added {:e} kg, {:.4} % of the model's {:e} kg \
                 (above the {:.4} % limit; {} elements scaled, density ratio up to {:.4})",
                ms.target_dt,
                r.added_mass,
                100.0 * r.added_fraction,
                original,
                100.0 * ms.warn_above,
                r.scaled_hex + r.scaled_tet + r.scaled_shells,
                r.max_density_ratio
            ));
        }
    }

    /// Unscaled stable step L_e / c_e (s) of hexahedron `e` at displacement `u`.
    fn hex_natural_step(&self, e: usize, u: &[[f64; 3]]) -> f64 {
        let conn = &self.mesh.hex[e];
        let x = current(conn, &self.mesh.nodes, &gather(conn, u));
        let (_, v) = hex8::volume_derivatives(&x);
        hex8::characteristic_length(&x, v) / self.wave_speed[self.mesh.hex_material[e] as usize]
    }

    /// Unscaled stable step L_e / c_e (s) of tetrahedron `e` at displacement `u`.
    fn tet_natural_step(&self, e: usize, u: &[[f64; 3]]) -> f64 {
        let conn = &self.mesh.tet[e];
        let x = current(conn, &self.mesh.nodes, &gather(conn, u));
        let (_, v) = tet4::volume_derivatives(&x);
        tet4::characteristic_length(&x, v) / self.wave_speed[self.mesh.tet_material[e] as usize]
    }

    /// Unscaled stable step 2/sqrt(λ̂) (s) of quadratic tetrahedron `e` at displacement `u`,
    /// λ̂ the eigenvalue bound of [`tet10::eigenvalue_bound`] (0 for an inverted element).
    fn tet10_natural_step(&self, e: usize, u: &[[f64; 3]]) -> f64 {
        let ue = gather(&self.mesh.tet10[e], u);
        if let Some(c) = self.composite.get(e) {
            let x0 = gather(&self.mesh.tet10[e], &self.mesh.nodes);
            let m = self.mesh.tet10_material[e] as usize;
            return c.characteristic_length(&x0, &ue) / self.wave_speed[m];
        }
        let Some((b, vg)) = tet10::current_gradients(&self.tet10_ref[e], &ue) else {
            return 0.0;
        };
        let m = self.mesh.tet10_material[e] as usize;
        let (k, mu) = self.bound_moduli[m];
        // The fully integrated volumetric bound also covers a point's own J (no F-bar).
        let nodal = self.config.tet10 == Tet10Formulation::NodalPressure || !self.f_bar[m];
        let lam =
            tet10::eigenvalue_bound(&b, &vg, self.tet10_v0[e], &self.tet10_mass[e], k, mu, nodal);
        2.0 / lam.sqrt()
    }

    /// Smallest element stable step min_e L_e / c_e (s) for the nodal displacements `u` (m),
    /// with the critical element's kind and index (no safety factor). With mass scaling, c_e
    /// is that of the scaled density (Δt'_e = Δt_e sqrt(ρ'_e/ρ_e)).
    pub fn stable_time_step(&self, u: &[[f64; 3]]) -> (f64, ElementKind, usize) {
        let nh = self.mesh.hex.len();
        let ne = nh + self.mesh.tet.len();
        let base10 = ne + self.shells.len();
        let scale = |e: usize| self.time_scale.get(e).copied().unwrap_or(1.0);
        // In parallel; the smallest (Δt, element) of each group wins and the groups are
        // taken in the order hexahedra, tetrahedra, quadratic tetrahedra, shells, so ties
        // go to the first element of a serial scan, for any number of threads.
        let smallest = |n: usize, step: &(dyn Fn(usize) -> f64 + Sync)| {
            (0..n).into_par_iter().map(|e| (step(e), e)).reduce(
                || (f64::INFINITY, usize::MAX),
                |a, b| if b < a || a.0.is_nan() { b } else { a },
            )
        };
        let shell_kind = |sh: usize| {
            if self.shells.nodes(sh).len() == 3 {
                ElementKind::MembraneTri3
            } else {
                ElementKind::MembraneQuad4
            }
        };
        let candidates = [
            (
                ElementKind::Hex8,
                smallest(nh, &|e| self.hex_natural_step(e, u) * scale(e)),
            ),
            (
                ElementKind::Tet4,
                smallest(self.mesh.tet.len(), &|e| {
                    self.tet_natural_step(e, u) * scale(nh + e)
                }),
            ),
            (
                ElementKind::Tet10,
                smallest(self.mesh.tet10.len(), &|e| {
                    self.tet10_natural_step(e, u) * scale(base10 + e)
                }),
            ),
        ];
        let mut best = (f64::INFINITY, ElementKind::Hex8, 0);
        for (kind, (dt, e)) in candidates {
            if dt < best.0 {
                best = (dt, kind, e);
            }
        }
        let (dt, sh) = smallest(self.shells.len(), &|sh| {
            self.shells.natural_step(sh, &self.mesh.nodes, u) * scale(ne + sh)
        });
        if dt < best.0 {
            best = (dt, shell_kind(sh), sh);
        }
        best
    }

    /// A state at rest at t0: zero displacement and velocity, fresh material states.
    pub fn initial_state(&self) -> SolverState {
        let nn = self.mesh.nodes.len();
        SolverState {
            t0: self.config.t0,
            dt: self.dt,
            step: 0,
            segment_start: 0,
            previous_dt: 0.0,
            displacement: vec![[0.0; 3]; nn],
            velocity: vec![[0.0; 3]; nn],
            hex_points: vec![PointState::default(); self.mesh.hex.len()],
            tet_points: vec![PointState::default(); self.mesh.tet.len()],
            tet10_points: vec![[PointState::default(); 4]; self.mesh.tet10.len()],
            tet10_inner_points: vec![[PointState::default(); 4]; self.composite.len()],
            shell_thickness_stretch: vec![[1.0; 4]; self.shells.len()],
            energies: Energies::default(),
            impactor: self.config.impactor.as_ref().map(|i| i.initial_state()),
            rescaled: Vec::new(),
            rescaled_nodes: Vec::new(),
        }
    }

    /// Buffers for [`Self::step`], allocated once.
    pub fn scratch(&self) -> Scratch {
        let nn = self.mesh.nodes.len();
        let (nh, nt) = (self.mesh.hex.len(), self.mesh.tet.len());
        Scratch {
            elem_force: vec![
                [0.0; 3];
                8 * nh + 4 * nt + 4 * self.shells.len() + 10 * self.mesh.tet10.len()
            ],
            internal: vec![[0.0; 3]; nn],
            external: vec![[0.0; 3]; nn],
            hex_hourglass: vec![0.0; nh],
            elem: vec![
                ElemRecord {
                    fail: NO_FAIL,
                    stress: [0.0; 6],
                    bulk: 0.0,
                };
                nh + nt + self.mesh.tet10.len()
            ],
            tet_volume: vec![0.0; nt],
            slot_volume: vec![0.0; self.slots.w0.len()],
            tet10_corner: vec![[0.0; 10]; self.mesh.tet10.len()],
            slot10_ratio: vec![0.0; self.slots10.w0.len()],
            node_energy: vec![[0.0; 4]; nn],
            contact_candidate: vec![
                [0.0; 3];
                self.config.impactor.as_ref().map_or(0, |i| i.nodes().len())
            ],
            contact: if self.config.impactor.is_some() {
                vec![[0.0; 3]; nn]
            } else {
                Vec::new()
            },
            shell: vec![ShellRecord::default(); self.shells.len()],
        }
    }

    fn check_sizes(&self, state: &SolverState, scratch: &Scratch) -> Result<(), SolverError> {
        let nn = self.mesh.nodes.len();
        let ok = state.displacement.len() == nn
            && state.velocity.len() == nn
            && state.hex_points.len() == self.mesh.hex.len()
            && state.tet_points.len() == self.mesh.tet.len()
            && state.tet10_points.len() == self.mesh.tet10.len()
            && state.tet10_inner_points.len() == self.composite.len()
            && scratch.elem.len()
                == self.mesh.hex.len() + self.mesh.tet.len() + self.mesh.tet10.len()
            && scratch.internal.len() == nn
            && scratch.external.len() == nn
            && scratch.elem_force.len()
                == 8 * self.mesh.hex.len()
                    + 4 * self.mesh.tet.len()
                    + 4 * self.shells.len()
                    + 10 * self.mesh.tet10.len()
            && state.shell_thickness_stretch.len() == self.shells.len()
            && scratch.shell.len() == self.shells.len()
            && scratch.slot_volume.len() == self.slots.w0.len()
            && scratch.tet10_corner.len() == self.mesh.tet10.len()
            && scratch.slot10_ratio.len() == self.slots10.w0.len()
            && state.impactor.is_some() == self.config.impactor.is_some()
            && scratch.contact.len()
                == if self.config.impactor.is_some() {
                    nn
                } else {
                    0
                };
        if !ok {
            return Err(invalid("state/scratch", "sizes do not match this model"));
        }
        if state.dt != self.dt {
            return Err(invalid(
                "state.dt",
                format!("{} s differs from the model's {} s", state.dt, self.dt),
            ));
        }
        Ok(())
    }

    /// Hexahedron kernel: forces of element `e` into `out` (8 blocks), returns (stored
    /// hourglass energy, J = the smaller of V/V0 and det F, finite flag, Cauchy stress,
    /// bulk-viscous dissipation). Kinematics and forces in the modal basis of
    /// [`hex_modal`] (the same operators as [`hex8`], to rounding).
    #[inline]
    fn hex_element(
        &self,
        e: usize,
        u: &[[f64; 3]],
        v: &[[f64; 3]],
        point: &mut PointState,
        out: &mut [[f64; 3]],
    ) -> (f64, f64, bool, Sym6, f64) {
        let k = self.hex_kinematics(e, u, v);
        if !is_positive(k.j) {
            out.fill([0.0; 3]);
            return (0.0, k.j, true, [0.0; 6], 0.0);
        }
        let m = k.material;
        let sig6 = self.materials[m].cauchy_stress_sym6(&k.f, &k.l, &self.step_factors[m], point);
        self.hex_finish(e, &k, sig6, out)
    }

    /// The kinematics of hexahedron `e` ([`Self::hex_element`] before the material): modes,
    /// F, volume gradients, J (possibly ≤ 0: the caller checks) and L or its trace.
    #[inline(always)]
    fn hex_kinematics(&self, e: usize, u: &[[f64; 3]], v: &[[f64; 3]]) -> HexKinematics {
        let conn = &self.mesh.hex[e];
        let r = &self.hex_ref[e];
        let su = hex_modal::gather_modes(conn, u);
        let sv = hex_modal::gather_modes(conn, v);
        let g = r.displacement_gradient(&su);
        let f = kernel::identity_plus(&g);
        // W = 192 V and the volume gradients of the current coordinate modes.
        let (em, w) = hex_modal::volume_modes(&r.current_modes(&su));
        let vol = w * (1.0 / 192.0);
        let j = (vol / self.hex_v0[e]).min(f.determinant());
        // L = (1/V) Σ_I v_I ⊗ ∂V/∂x_I = (1/W) Σ_k ŝv_k ⊗ E_k; only its trace (the same
        // sums) unless the material reads L.
        let material = self.mesh.hex_material[e] as usize;
        let (l, rate) = if self.materials[material].reads_velocity_gradient() {
            let lv = hex_modal::mode_outer_sum(&sv, &em);
            let l = kernel::velocity_gradient(&lv, 1.0 / w);
            (l, l.trace())
        } else {
            let d = hex_modal::mode_outer_diagonal(&sv, &em);
            (Matrix3::zeros(), kernel::rate_of_volume(&d, 1.0 / w))
        };
        HexKinematics {
            su,
            g,
            f,
            em,
            vol,
            j,
            l,
            rate,
            material,
        }
    }

    /// The rest of [`Self::hex_element`] after the material returned the Cauchy stress
    /// `sig6`: bulk viscosity, nodal forces into `out`, and the element's results.
    #[inline(always)]
    fn hex_finish(
        &self,
        e: usize,
        k: &HexKinematics,
        sig6: Sym6,
        out: &mut [[f64; 3]],
    ) -> (f64, f64, bool, Sym6, f64) {
        let (q, bulk) = self.bulk_pressure_rate(k.rate, k.material, self.elem_len0[e], k.vol);
        let s = from_sym6(&sig6) - Matrix3::identity() * q;
        let kq = if self.config.hourglass > 0.0 {
            self.hex_k0[e] * (1.0 / 64.0)
        } else {
            0.0
        };
        let (ehg, finite) =
            hex_modal::nodal_forces(&self.hex_ref[e], &k.su, &k.g, &k.em, &s, kq, out);
        (ehg, k.j, finite, sig6, bulk)
    }

    /// [`Self::hex_element`] of the `HEX_LANES` elements from `e0` (their point states
    /// `points`, forces `out`, 8 blocks each), with one side-by-side material call when they
    /// share the material and none is inverted; `None` (nothing written) otherwise. The
    /// results are bit-identical to one element at a time.
    #[inline]
    fn hex_lanes(
        &self,
        e0: usize,
        u: &[[f64; 3]],
        v: &[[f64; 3]],
        points: &mut [PointState; HEX_LANES],
        out: &mut [[f64; 3]],
    ) -> Option<[HexResult; HEX_LANES]> {
        // Written out for two lanes: arrays of the large kinematics built by closures cost
        // copies.
        let k0 = self.hex_kinematics(e0, u, v);
        let k1 = self.hex_kinematics(e0 + 1, u, v);
        let m = k0.material;
        if !(k1.material == m && is_positive(k0.j) && is_positive(k1.j)) {
            return None;
        }
        let f = [k0.f, k1.f];
        let l = [k0.l, k1.l];
        let sig = self.materials[m].cauchy_stress_sym6_lanes(&f, &l, &self.step_factors[m], points);
        let (o0, o1) = out.split_at_mut(8);
        Some([
            self.hex_finish(e0, &k0, sig[0], o0),
            self.hex_finish(e0 + 1, &k1, sig[1], o1),
        ])
    }

    /// Bulk-viscous pressure q (Pa) and the step's dissipation Δt q (−V̇) (J) of an element
    /// of material `m`, reference length `len` (m) and volume `vol` (m³) with velocity
    /// gradient `l` (see [`BulkViscosity`]); (0, 0) in expansion or when off.
    #[inline]
    fn bulk_pressure(&self, l: &Matrix3<f64>, m: usize, len: f64, vol: f64) -> (f64, f64) {
        self.bulk_pressure_rate(l.trace(), m, len, vol)
    }

    /// [`Self::bulk_pressure`] from the volumetric strain rate `rate` = tr L (1/s).
    #[inline]
    fn bulk_pressure_rate(&self, rate: f64, m: usize, len: f64, vol: f64) -> (f64, f64) {
        match self.config.bulk_viscosity {
            Some(bv) if rate < 0.0 => {
                let q = self.density[m]
                    * len
                    * (bv.quadratic * len * rate * rate - bv.linear * self.wave_speed[m] * rate);
                (q, -self.dt * q * rate * vol)
            }
            _ => (0.0, 0.0),
        }
    }

    /// Current coordinates, displacements and velocities of tetrahedron `e`.
    #[inline(always)]
    fn tet_fields(&self, e: usize, u: &[[f64; 3]], v: &[[f64; 3]]) -> [[[f64; 3]; 4]; 3] {
        let conn = &self.mesh.tet[e];
        let ue = gather(conn, u);
        let ve = gather(conn, v);
        let x = current(conn, &self.mesh.nodes, &ue);
        [x, ue, ve]
    }

    /// Tetrahedron kernel; `jbar` is the averaged volume ratio (None: plain element).
    #[inline]
    fn tet_element(
        &self,
        e: usize,
        u: &[[f64; 3]],
        v: &[[f64; 3]],
        jbar: Option<f64>,
        point: &mut PointState,
        out: &mut [[f64; 3]],
    ) -> (f64, bool, Sym6, f64) {
        match self.tet_kinematics(e, u, v, jbar) {
            Err(j) => {
                out.fill([0.0; 3]);
                (j, true, [0.0; 6], 0.0)
            }
            Ok(k) => {
                let m = k.material;
                let sig6 =
                    self.materials[m].cauchy_stress_sym6(&k.f, &k.l, &self.step_factors[m], point);
                self.tet_finish(e, &k, sig6, out)
            }
        }
    }

    /// The kinematics of tetrahedron `e` ([`Self::tet_element`] before the material), or
    /// `Err(min(J, J̄))` for an inverted element (J or J̄ ≤ 0).
    #[inline(always)]
    fn tet_kinematics(
        &self,
        e: usize,
        u: &[[f64; 3]],
        v: &[[f64; 3]],
        jbar: Option<f64>,
    ) -> Result<TetKinematics, f64> {
        let [x, ue, ve] = self.tet_fields(e, u, v);
        let (d, vol) = tet4::volume_derivatives(&x);
        let j = vol / self.tet_v0[e];
        let jb = jbar.unwrap_or(j);
        if !is_positive(j) || !is_positive(jb) {
            return Err(j.min(jb));
        }
        let g = kernel::outer_sum_nodes(&ue, &self.tet_b0[e]);
        let mut f = kernel::identity_plus(&g);
        if jbar.is_some() {
            f *= kernel::cbrt(jb / j);
        }
        // L = Σ_I v_I ⊗ b_I with b_I = (1/V) ∂V/∂x_I; only its trace (the same sums) unless
        // the material reads L.
        let inv_vol = 1.0 / vol;
        let material = self.mesh.tet_material[e] as usize;
        let (l, rate) = if self.materials[material].reads_velocity_gradient() {
            let lv = kernel::outer_sum_nodes(&ve, &d);
            let l = kernel::velocity_gradient(&lv, inv_vol);
            (l, l.trace())
        } else {
            let dg = kernel::outer_diagonal_nodes(&ve, &d);
            (Matrix3::zeros(), kernel::rate_of_volume(&dg, inv_vol))
        };
        Ok(TetKinematics {
            d,
            vol,
            j,
            f,
            l,
            rate,
            material,
        })
    }

    /// The rest of [`Self::tet_element`] after the material returned `sig6`.
    #[inline(always)]
    fn tet_finish(
        &self,
        e: usize,
        k: &TetKinematics,
        sig6: Sym6,
        out: &mut [[f64; 3]],
    ) -> (f64, bool, Sym6, f64) {
        let sigma = from_sym6(&sig6);
        let nh = self.mesh.hex.len();
        let (q, bulk) = self.bulk_pressure_rate(k.rate, k.material, self.elem_len0[nh + e], k.vol);
        if q != 0.0 {
            stress_forces(&(sigma - Matrix3::identity() * q), &k.d, out);
        } else {
            stress_forces(&sigma, &k.d, out);
        }
        (k.j, finite_block(out), sig6, bulk)
    }

    /// [`Self::tet_element`] of the two tetrahedra `e0`, `e0 + 1` (averaged volume ratios
    /// `jbar`, states `points`, forces `out`, 4 blocks each) with one side-by-side material
    /// call when they share the material and neither is inverted; `None` (nothing written)
    /// otherwise. Bit-identical to one element at a time.
    #[inline]
    fn tet_lanes(
        &self,
        e0: usize,
        u: &[[f64; 3]],
        v: &[[f64; 3]],
        jbar: [Option<f64>; 2],
        points: &mut [PointState; 2],
        out: &mut [[f64; 3]],
    ) -> Option<[(f64, bool, Sym6, f64); 2]> {
        let k0 = self.tet_kinematics(e0, u, v, jbar[0]).ok()?;
        let k1 = self.tet_kinematics(e0 + 1, u, v, jbar[1]).ok()?;
        let m = k0.material;
        if k1.material != m {
            return None;
        }
        let f = [k0.f, k1.f];
        let l = [k0.l, k1.l];
        let sig = self.materials[m].cauchy_stress_sym6_lanes(&f, &l, &self.step_factors[m], points);
        let (o0, o1) = out.split_at_mut(4);
        Some([
            self.tet_finish(e0, &k0, sig[0], o0),
            self.tet_finish(e0 + 1, &k1, sig[1], o1),
        ])
    }

    /// Quadratic tetrahedron kernel ([`tet10::element_forces`]) of element `e`.
    #[inline]
    fn tet10_element(
        &self,
        e: usize,
        u: &[[f64; 3]],
        v: &[[f64; 3]],
        volume: tet10::VolumeRatio,
        points: &mut [PointState; 4],
        out: &mut [[f64; 3]],
    ) -> tet10::ElementEval {
        let conn = &self.mesh.tet10[e];
        let (ue, ve) = (gather(conn, u), gather(conn, v));
        let m = self.mesh.tet10_material[e] as usize;
        let len = self.tet10_len0[e];
        tet10::element_forces(
            &self.tet10_ref[e],
            self.tet10_v0[e],
            &ue,
            &ve,
            &self.materials[m],
            &self.step_factors[m],
            points,
            volume,
            |rate, vol| {
                self.bulk_pressure(&Matrix3::from_diagonal_element(rate / 3.0), m, len, vol)
            },
            out,
        )
    }

    /// Composite quadratic tetrahedron `e` ([`tet10_composite::element_forces`]) with its
    /// corner volume ratios `corner_j`; bulk viscosity per sub-tetrahedron with the
    /// element's reference length.
    #[allow(clippy::too_many_arguments)]
    fn composite_element(
        &self,
        e: usize,
        u: &[[f64; 3]],
        v: &[[f64; 3]],
        corner_j: Option<&[f64; 10]>,
        corner: &mut [PointState; 4],
        inner: &mut [PointState; 4],
        out: &mut [[f64; 3]],
    ) -> tet10::ElementEval {
        let conn = &self.mesh.tet10[e];
        let (ue, ve) = (gather(conn, u), gather(conn, v));
        let m = self.mesh.tet10_material[e] as usize;
        let len = self.tet10_len0[e];
        tet10_composite::element_forces(
            &self.composite[e],
            &gather(conn, &self.mesh.nodes),
            &ue,
            &ve,
            &self.materials[m],
            &self.step_factors[m],
            corner,
            inner,
            corner_j.map(|c| (c, self.config.tet10_blend)),
            |rate, vol| self.bulk_pressure_rate(rate, m, len, vol),
            out,
        )
    }

    /// Slaves of the mid-side ties: u_m = (u_a + u_b)/2, v_m = (v_a + v_b)/2.
    fn apply_ties(&self, state: &mut SolverState) {
        for t in &self.mesh.ties {
            let (a, b, m) = (t.ends[0] as usize, t.ends[1] as usize, t.node as usize);
            for d in 0..3 {
                state.displacement[m][d] =
                    0.5 * (state.displacement[a][d] + state.displacement[b][d]);
                state.velocity[m][d] = 0.5 * (state.velocity[a][d] + state.velocity[b][d]);
            }
        }
    }

    /// Membrane shell loop ([`super::membrane`]): shell s writes its corner forces into
    /// `out[4 s..4 s + 4]` (gathered with the solids' blocks), its thickness stretches and
    /// its record (first failure, mean stress).
    fn shell_forces(
        &self,
        n_step: u64,
        u: &[[f64; 3]],
        out: &mut [[f64; 3]],
        stretch: &mut [[f64; 4]],
        records: &mut [ShellRecord],
    ) {
        out.par_chunks_mut(4 * CHUNK)
            .zip(stretch.par_chunks_mut(CHUNK))
            .zip(records.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, ((fc, lc), rc))| {
                for (k, l) in lc.iter_mut().enumerate() {
                    let s = c * CHUNK + k;
                    let ev =
                        self.shells
                            .element(s, &self.mesh.nodes, u, l, &mut fc[4 * k..4 * k + 4]);
                    let rec = &mut rc[k];
                    rec.stress = ev.stress;
                    if rec.step == u64::MAX && ev.cause.is_some() {
                        rec.step = n_step;
                        rec.area_ratio = ev.area_ratio;
                        rec.cause = ev.cause;
                    }
                }
            });
    }

    /// Internal nodal forces f^int (N) at the state's displacement (into
    /// [`Scratch::internal`]), advancing the material point states by one step. Marks
    /// inverted and non-finite elements for the next check.
    pub fn internal_forces(
        &self,
        state: &mut SolverState,
        scratch: &mut Scratch,
    ) -> Result<(), SolverError> {
        self.check_sizes(state, scratch)?;
        self.forces(state, scratch);
        Ok(())
    }

    fn forces(&self, state: &mut SolverState, scratch: &mut Scratch) {
        let n_step = state.step;
        let nh = self.mesh.hex.len();
        let u = &state.displacement[..];
        let v = &state.velocity[..];
        let (hex_force, tet_force) = scratch.elem_force.split_at_mut(8 * nh);
        let (tet_force, shell_force) = tet_force.split_at_mut(4 * self.mesh.tet.len());
        let (shell_force, tet10_force) = shell_force.split_at_mut(4 * self.shells.len());
        let (hex_fail, tet_fail) = scratch.elem.split_at_mut(nh);
        let (tet_fail, tet10_fail) = tet_fail.split_at_mut(self.mesh.tet.len());
        let mark = |rec: &mut ElemRecord, j: f64, finite: bool, stress: Sym6, bulk: f64| {
            rec.stress = stress;
            rec.bulk = bulk;
            let fl = &mut rec.fail;
            if fl.step == u64::MAX && (!is_positive(j) || !finite) {
                *fl = Fail {
                    step: n_step,
                    jacobian: j,
                    inverted: !is_positive(j),
                };
            }
        };
        hex_force
            .par_chunks_mut(8 * CHUNK)
            .zip(state.hex_points.par_chunks_mut(CHUNK))
            .zip(scratch.hex_hourglass.par_chunks_mut(CHUNK))
            .zip(hex_fail.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (((fc, pc), hc), flc))| {
                // Groups of HEX_LANES elements share one side-by-side material call where
                // they can (same results), else one element at a time.
                let mut k = 0;
                while k < pc.len() {
                    if k + HEX_LANES <= pc.len() {
                        let pts: &mut [PointState; HEX_LANES] = (&mut pc[k..k + HEX_LANES])
                            .try_into()
                            .expect("HEX_LANES states");
                        let block = &mut fc[8 * k..8 * (k + HEX_LANES)];
                        if let Some(res) = self.hex_lanes(c * CHUNK + k, u, v, pts, block) {
                            for (i, (ehg, j, finite, st, bulk)) in res.into_iter().enumerate() {
                                hc[k + i] = ehg;
                                mark(&mut flc[k + i], j, finite, st, bulk);
                            }
                            k += HEX_LANES;
                            continue;
                        }
                    }
                    let e = c * CHUNK + k;
                    let (ehg, j, finite, st, bulk) =
                        self.hex_element(e, u, v, &mut pc[k], &mut fc[8 * k..8 * k + 8]);
                    hc[k] = ehg;
                    mark(&mut flc[k], j, finite, st, bulk);
                    k += 1;
                }
            });
        match self.config.tet {
            TetFormulation::Plain => {
                tet_force
                    .par_chunks_mut(4 * CHUNK)
                    .zip(state.tet_points.par_chunks_mut(CHUNK))
                    .zip(tet_fail.par_chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(|(c, ((fc, pc), flc))| {
                        for (k, p) in pc.iter_mut().enumerate() {
                            let e = c * CHUNK + k;
                            let (j, finite, st, bulk) =
                                self.tet_element(e, u, v, None, p, &mut fc[4 * k..4 * k + 4]);
                            mark(&mut flc[k], j, finite, st, bulk);
                        }
                    });
            }
            TetFormulation::AverageNodalPressure { alpha } => {
                scratch
                    .tet_volume
                    .par_chunks_mut(CHUNK)
                    .enumerate()
                    .for_each(|(c, vc)| {
                        for (k, vol) in vc.iter_mut().enumerate() {
                            let conn = &self.mesh.tet[c * CHUNK + k];
                            let x = current(conn, &self.mesh.nodes, &gather(conn, u));
                            *vol = tet4::volume_derivatives(&x).1;
                        }
                    });
                let tv = &scratch.tet_volume[..];
                self.slots
                    .ratios(&mut scratch.slot_volume, |i| 0.25 * tv[i / 4]);
                let sj = &scratch.slot_volume[..];
                tet_force
                    .par_chunks_mut(4 * CHUNK)
                    .zip(state.tet_points.par_chunks_mut(CHUNK))
                    .zip(tet_fail.par_chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(|(c, ((fc, pc), flc))| {
                        let jbar = |e: usize| {
                            if !self.f_bar[self.mesh.tet_material[e] as usize] {
                                return None;
                            }
                            let s = &self.slots.of[e];
                            let javg = 0.25
                                * (sj[s[0] as usize]
                                    + sj[s[1] as usize]
                                    + sj[s[2] as usize]
                                    + sj[s[3] as usize]);
                            Some((1.0 - alpha) * javg + alpha * tv[e] / self.tet_v0[e])
                        };
                        // Pairs share one side-by-side material call where they can (same
                        // results), else one element at a time.
                        let mut k = 0;
                        while k < pc.len() {
                            let e = c * CHUNK + k;
                            if k + 2 <= pc.len() {
                                let pts: &mut [PointState; 2] =
                                    (&mut pc[k..k + 2]).try_into().expect("two states");
                                let jb = [jbar(e), jbar(e + 1)];
                                let block = &mut fc[4 * k..4 * k + 8];
                                if let Some(res) = self.tet_lanes(e, u, v, jb, pts, block) {
                                    for (i, (j, finite, st, bulk)) in res.into_iter().enumerate() {
                                        mark(&mut flc[k + i], j, finite, st, bulk);
                                    }
                                    k += 2;
                                    continue;
                                }
                            }
                            let (j, finite, st, bulk) = self.tet_element(
                                e,
                                u,
                                v,
                                jbar(e),
                                &mut pc[k],
                                &mut fc[4 * k..4 * k + 4],
                            );
                            mark(&mut flc[k], j, finite, st, bulk);
                            k += 1;
                        }
                    });
            }
        }
        self.shell_forces(
            n_step,
            u,
            shell_force,
            &mut state.shell_thickness_stretch,
            &mut scratch.shell,
        );
        let nodal = self.config.tet10 != Tet10Formulation::ElementPressure;
        if nodal {
            scratch
                .tet10_corner
                .par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, vc)| {
                    for (k, vol) in vc.iter_mut().enumerate() {
                        let e = c * CHUNK + k;
                        let conn = &self.mesh.tet10[e];
                        let ue = gather(conn, u);
                        *vol = match self.composite.get(e) {
                            Some(r) => tet10_composite::pressure_volumes(
                                r,
                                &gather(conn, &self.mesh.nodes),
                                &ue,
                            ),
                            None => {
                                let c = tet10::corner_volumes(&self.tet10_ref[e], &ue);
                                std::array::from_fn(|i| if i < 4 { c[i] } else { 0.0 })
                            }
                        };
                    }
                });
            let cv = &scratch.tet10_corner[..];
            self.slots10
                .ratios(&mut scratch.slot10_ratio, |i| cv[i / 10][i % 10]);
        }
        let sj = &scratch.slot10_ratio[..];
        if !self.composite.is_empty() {
            tet10_force
                .par_chunks_mut(10 * CHUNK)
                .zip(state.tet10_points.par_chunks_mut(CHUNK))
                .zip(state.tet10_inner_points.par_chunks_mut(CHUNK))
                .zip(tet10_fail.par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(|(c, (((fc, pc), ic), flc))| {
                    for (k, (p, q)) in pc.iter_mut().zip(ic.iter_mut()).enumerate() {
                        let e = c * CHUNK + k;
                        let corner_j = self.f_bar[self.mesh.tet10_material[e] as usize]
                            .then(|| self.slots10.of[e].map(|s| sj[s as usize]));
                        let ev = self.composite_element(
                            e,
                            u,
                            v,
                            corner_j.as_ref(),
                            p,
                            q,
                            &mut fc[10 * k..10 * k + 10],
                        );
                        mark(&mut flc[k], ev.jacobian, ev.finite, ev.stress, ev.bulk);
                    }
                });
        } else {
            tet10_force
                .par_chunks_mut(10 * CHUNK)
                .zip(state.tet10_points.par_chunks_mut(CHUNK))
                .zip(tet10_fail.par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(|(c, ((fc, pc), flc))| {
                    for (k, p) in pc.iter_mut().enumerate() {
                        let e = c * CHUNK + k;
                        let corner_j = nodal.then(|| {
                            let s = &self.slots10.of[e];
                            [0, 1, 2, 3].map(|i| sj[s[i] as usize])
                        });
                        let volume = if !self.f_bar[self.mesh.tet10_material[e] as usize] {
                            tet10::VolumeRatio::Own
                        } else if let Some(c) = &corner_j {
                            tet10::VolumeRatio::Corners(c)
                        } else {
                            tet10::VolumeRatio::Element
                        };
                        let ev =
                            self.tet10_element(e, u, v, volume, p, &mut fc[10 * k..10 * k + 10]);
                        mark(&mut flc[k], ev.jacobian, ev.finite, ev.stress, ev.bulk);
                    }
                });
        }
        let ef = &scratch.elem_force[..];
        scratch
            .internal
            .par_chunks_mut(NODE_CHUNK)
            .enumerate()
            .for_each(|(c, fc)| {
                for (k, f) in fc.iter_mut().enumerate() {
                    let n = c * NODE_CHUNK + k;
                    let mut acc = [0.0; 3];
                    for &i in &self.gather_idx
                        [self.gather_ptr[n] as usize..self.gather_ptr[n + 1] as usize]
                    {
                        let g = ef[i as usize];
                        acc[0] += g[0];
                        acc[1] += g[1];
                        acc[2] += g[2];
                    }
                    *f = acc;
                }
            });
    }

    /// One central-difference step from t_n to t_{n+1} with the external forces in
    /// [`Scratch::external_mut`] (N, at t_n); see the module doc. Runs the health check when
    /// the new step count is a multiple of `check_interval`.
    pub fn step(&self, state: &mut SolverState, scratch: &mut Scratch) -> Result<(), SolverError> {
        self.check_sizes(state, scratch)?;
        self.check_rescaled(state)?;
        if state.step == 0 {
            state.energies.initial_kinetic = state
                .velocity
                .iter()
                .zip(&self.mass)
                .map(|(v, m)| 0.5 * m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))
                .sum();
            if let (Some(imp), Some(ist)) = (&self.config.impactor, &state.impactor) {
                let v = ist.velocity;
                state.energies.initial_impactor_kinetic =
                    0.5 * imp.mass() * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
            }
        }
        self.apply_ties(state);
        self.forces(state, scratch);
        let dt = self.dt;
        // Velocity step: Δt/2 from v^0; the mean of the two steps on the first step of a new
        // segment (variable-step leapfrog); Δt otherwise.
        let dtv = if state.step == 0 {
            0.5 * dt
        } else if state.step == state.segment_start {
            0.5 * (state.previous_dt + dt)
        } else {
            dt
        };
        // Impactor contact at t_n from u^n and the last half-step velocities.
        let contact_total = match (&self.config.impactor, &mut state.impactor) {
            (Some(imp), Some(ist)) => {
                let total = imp.contact_forces(
                    ist,
                    &self.mesh.nodes,
                    &state.displacement,
                    &state.velocity,
                    &mut scratch.contact_candidate,
                );
                for (&n, f) in imp.nodes().iter().zip(&scratch.contact_candidate) {
                    scratch.contact[n as usize] = *f;
                }
                Some(total)
            }
            _ => None,
        };
        // Ties: the slave's forces to its ends (Tᵀ f), ½ each, in tie order.
        for t in &self.mesh.ties {
            let (a, b, m) = (t.ends[0] as usize, t.ends[1] as usize, t.node as usize);
            for buf in [
                &mut scratch.internal,
                &mut scratch.external,
                &mut scratch.contact,
            ] {
                if buf.is_empty() {
                    continue;
                }
                let f = std::mem::replace(&mut buf[m], [0.0; 3]);
                for d in 0..3 {
                    buf[a][d] += 0.5 * f[d];
                    buf[b][d] += 0.5 * f[d];
                }
            }
        }
        let fi = &scratch.internal[..];
        let fe = &scratch.external[..];
        let fc = &scratch.contact[..];
        state
            .displacement
            .par_chunks_mut(NODE_CHUNK)
            .zip(state.velocity.par_chunks_mut(NODE_CHUNK))
            .zip(scratch.node_energy.par_chunks_mut(NODE_CHUNK))
            .enumerate()
            .for_each(|(c, ((uc, vc), ec))| {
                for k in 0..uc.len() {
                    let n = c * NODE_CHUNK + k;
                    let m = self.mass[n];
                    if m == 0.0 {
                        // A tied (slave) node: set from its ends below.
                        ec[k] = [0.0; 4];
                        continue;
                    }
                    let mask = self.bc_mask[n];
                    let fcn = fc.get(n).copied().unwrap_or([0.0; 3]);
                    let (mut wi, mut we, mut ke, mut wc) = (0.0, 0.0, 0.0, 0.0);
                    for d in 0..3 {
                        let vo = vc[k][d];
                        let vn = if mask & (1 << d) != 0 {
                            self.bc_velocity[n][d]
                        } else {
                            vo + dtv * (fe[n][d] + fcn[d] - fi[n][d]) / m
                        };
                        let vbar = 0.5 * (vo + vn);
                        wi += vbar * dtv * fi[n][d];
                        let w_contact = vbar * dtv * fcn[d];
                        wc += w_contact;
                        we += if mask & (1 << d) != 0 {
                            vbar * (m * (vn - vo) + dtv * fi[n][d]) - w_contact
                        } else {
                            vbar * dtv * fe[n][d]
                        };
                        ke += 0.5 * m * vn * vn;
                        vc[k][d] = vn;
                        uc[k][d] += dt * vn;
                    }
                    ec[k] = [wi, we, ke, wc];
                }
            });
        self.apply_ties(state);
        let (mut wi, mut we, mut ke, mut wc) = (0.0, 0.0, 0.0, 0.0);
        for e in &scratch.node_energy {
            wi += e[0];
            we += e[1];
            ke += e[2];
            wc += e[3];
        }
        state.energies.internal += wi;
        state.energies.external += we;
        state.energies.kinetic = ke;
        state.energies.hourglass = scratch.hex_hourglass.iter().sum();
        if self.config.bulk_viscosity.is_some() {
            state.energies.bulk_viscous += scratch.elem.iter().map(|r| r.bulk).sum::<f64>();
        }
        if let (Some(imp), Some(ist), Some(f)) =
            (&self.config.impactor, &mut state.impactor, contact_total)
        {
            // The impactor's leapfrog: V^{n+1/2} = V^{n−1/2} − Δt_v F/M, X^{n+1} = X^n + Δt V.
            let (mut w_imp, mut k_imp) = (0.0, 0.0);
            for (d, fd) in f.iter().enumerate() {
                let vo = ist.velocity[d];
                let vn = vo - dtv * fd / imp.mass();
                w_imp -= 0.5 * (vo + vn) * dtv * fd;
                k_imp += 0.5 * imp.mass() * vn * vn;
                ist.velocity[d] = vn;
                ist.position[d] += dt * vn;
            }
            state.energies.pad_work -= wc + w_imp;
            state.energies.impactor_kinetic = k_imp;
            state.energies.pad_stored = ist.pad_stored;
        }
        state.step += 1;
        if state.step % self.config.check_interval == 0 {
            self.check(state, scratch)?;
        }
        Ok(())
    }

    /// Health check: the first (earliest step, then lowest index, hexahedra before
    /// tetrahedra before membrane shells) inverted or non-finite element or shell since the
    /// start, else the first node with a non-finite displacement or velocity.
    pub fn check(&self, state: &SolverState, scratch: &Scratch) -> Result<(), SolverError> {
        let nh = self.mesh.hex.len();
        let mut first: Option<(usize, Fail)> = None;
        for (i, f) in scratch.elem.iter().map(|r| &r.fail).enumerate() {
            if f.step != u64::MAX && first.is_none_or(|(_, g)| f.step < g.step) {
                first = Some((i, *f));
            }
        }
        // Membrane shells: the earliest failure, after the solids on a tie.
        let mut first_shell: Option<(usize, &ShellRecord)> = None;
        for (i, r) in scratch.shell.iter().enumerate() {
            if r.step != u64::MAX && first_shell.is_none_or(|(_, g)| r.step < g.step) {
                first_shell = Some((i, r));
            }
        }
        if let Some((sh, r)) = first_shell {
            if first.is_none_or(|(_, f)| r.step < f.step) {
                let time = state.t0 + r.step.saturating_sub(state.segment_start) as f64 * self.dt;
                let structure = self.shells.set.structure_key(sh).to_string();
                return Err(match r.cause {
                    Some(ShellFailure::Folded) => SolverError::InvertedShell {
                        shell: sh,
                        structure,
                        time,
                        area_ratio: r.area_ratio,
                    },
                    Some(ShellFailure::Material) => SolverError::NonFiniteShell {
                        shell: sh,
                        structure,
                        time,
                        reason: "the membrane material's thickness solve failed".into(),
                    },
                    _ => SolverError::NonFiniteShell {
                        shell: sh,
                        structure,
                        time,
                        reason: "non-finite forces".into(),
                    },
                });
            }
        }
        if let Some((i, f)) = first {
            let nt = self.mesh.tet.len();
            let (kind, element) = if i < nh {
                (ElementKind::Hex8, i)
            } else if i < nh + nt {
                (ElementKind::Tet4, i - nh)
            } else {
                (ElementKind::Tet10, i - nh - nt)
            };
            let time = state.t0 + f.step.saturating_sub(state.segment_start) as f64 * self.dt;
            return Err(if f.inverted {
                SolverError::InvertedElement {
                    kind,
                    element,
                    time,
                    jacobian: f.jacobian,
                }
            } else {
                SolverError::NonFiniteElement {
                    kind,
                    element,
                    time,
                }
            });
        }
        let time = state.time();
        if let Some(ist) = &state.impactor {
            let ok = |a: [f64; 3]| a.iter().all(|c| c.is_finite());
            if !(ok(ist.position) && ok(ist.velocity) && ok(ist.force)) {
                return Err(SolverError::NonFiniteImpactor { time });
            }
        }
        for (node, (u, v)) in state.displacement.iter().zip(&state.velocity).enumerate() {
            if !u.iter().all(|c| c.is_finite()) {
                return Err(SolverError::NonFiniteNode {
                    node,
                    quantity: "displacement",
                    time,
                });
            }
            if !v.iter().all(|c| c.is_finite()) {
                return Err(SolverError::NonFiniteNode {
                    node,
                    quantity: "velocity",
                    time,
                });
            }
        }
        Ok(())
    }

    /// Runs `steps` steps; before each, the external forces are zeroed and `load(t_n, f)`
    /// fills them (N). Ends with a health check. (Same as [`Self::run_with`] with a load
    /// that ignores the motion.)
    pub fn run<L: FnMut(f64, &mut [[f64; 3]])>(
        &self,
        state: &mut SolverState,
        scratch: &mut Scratch,
        steps: u64,
        mut load: L,
    ) -> Result<(), SolverError> {
        self.run_with(state, scratch, steps, |t, _u, _v, f| load(t, f))
    }

    /// Runs `steps` steps; before each, the external forces are zeroed and
    /// `load(t_n, u, v, f)` fills them (N) from the time t_n (s), the displacements u^n (m)
    /// and the last half-step velocities v^{n−1/2} (m/s; v^0 before the first step), e.g.
    /// for a follower or contact load. The impactor of [`SolverConfig::impactor`] is applied
    /// by [`Self::step`] itself, not through `load`. Ends with a health check.
    pub fn run_with<L>(
        &self,
        state: &mut SolverState,
        scratch: &mut Scratch,
        steps: u64,
        mut load: L,
    ) -> Result<(), SolverError>
    where
        L: FnMut(f64, &[[f64; 3]], &[[f64; 3]], &mut [[f64; 3]]),
    {
        for _ in 0..steps {
            scratch.external.fill([0.0; 3]);
            load(
                state.time(),
                &state.displacement,
                &state.velocity,
                &mut scratch.external,
            );
            self.step(state, scratch)?;
        }
        self.check(state, scratch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{Material, MaterialLibrary};
    use crate::solver::block;

    fn brain() -> Solid {
        match MaterialLibrary::default().get("brain_white").unwrap() {
            Material::Solid(s) => s.clone(),
            Material::Membrane(_) => unreachable!("brain_white is a solid"),
        }
    }

    /// A smooth shear and volume change with a rough part (m, m/s), so that neighbouring
    /// elements see distinct stretches and both compress and expand.
    fn motion(x: &[[f64; 3]]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let rough = |i: usize, k: f64| ((i as f64 + 1.0) * k).sin();
        let u = x
            .iter()
            .enumerate()
            .map(|(i, p)| {
                [
                    0.05 * p[1] + 2e-4 * rough(i, 0.37),
                    -0.03 * p[2] + 2e-4 * rough(i, 1.3),
                    0.02 * p[0] + 2e-4 * rough(i, 2.1),
                ]
            })
            .collect();
        let v = x
            .iter()
            .enumerate()
            .map(|(i, p)| [3.0 * p[2] + rough(i, 0.7), -2.0 * p[0], 0.5 * rough(i, 1.9)])
            .collect();
        (u, v)
    }

    #[test]
    fn element_pairs_match_single_elements() {
        let n = [5, 3, 3];
        let hex = block::hexahedra(n);
        let nh = hex.len();
        let mesh = Mesh {
            nodes: block::nodes(n, [0.05, 0.03, 0.03]),
            hex_material: vec![0; nh],
            hex,
            ..Mesh::default()
        };
        let model = Model::new(mesh, vec![brain()], SolverConfig::default()).unwrap();
        let (u, v) = motion(&model.mesh().nodes);
        let mut points = model.initial_state().hex_points;
        let mut pairs = 0;
        // Twice, so that the second pass starts from a Prony history.
        for _ in 0..2 {
            for e in (0..nh - 1).step_by(2) {
                let mut p1 = [points[e], points[e + 1]];
                let mut p2 = p1;
                let (mut o1, mut o2) = ([[0.0; 3]; 16], [[0.0; 3]; 16]);
                let got = model
                    .hex_lanes(e, &u, &v, &mut p1, &mut o1)
                    .expect("a pair");
                let (a, b) = o2.split_at_mut(8);
                let want = [
                    model.hex_element(e, &u, &v, &mut p2[0], a),
                    model.hex_element(e + 1, &u, &v, &mut p2[1], b),
                ];
                assert_eq!(got, want, "hexahedra {e}, {}", e + 1);
                assert_eq!(o1, o2);
                assert_eq!(p1, p2);
                assert_ne!(p1[0].s0_prev, [0.0; 6]);
                points[e] = p1[0];
                points[e + 1] = p1[1];
                pairs += 1;
            }
        }
        assert!(pairs > 10);

        let tet = block::tetrahedra([3, 3, 2]);
        let nt = tet.len();
        let mesh = Mesh {
            nodes: block::nodes([3, 3, 2], [0.03, 0.03, 0.02]),
            tet_material: vec![0; nt],
            tet,
            ..Mesh::default()
        };
        let model = Model::new(mesh, vec![brain()], SolverConfig::default()).unwrap();
        let (u, v) = motion(&model.mesh().nodes);
        let mut points = model.initial_state().tet_points;
        for pass in 0..2 {
            for e in (0..nt - 1).step_by(2) {
                let jb = [Some(1.0 + 1e-3 * pass as f64), Some(0.999)];
                let mut p1 = [points[e], points[e + 1]];
                let mut p2 = p1;
                let (mut o1, mut o2) = ([[0.0; 3]; 8], [[0.0; 3]; 8]);
                let got = model
                    .tet_lanes(e, &u, &v, jb, &mut p1, &mut o1)
                    .expect("a pair");
                let (a, b) = o2.split_at_mut(4);
                let want = [
                    model.tet_element(e, &u, &v, jb[0], &mut p2[0], a),
                    model.tet_element(e + 1, &u, &v, jb[1], &mut p2[1], b),
                ];
                assert_eq!(got, want, "tetrahedra {e}, {}", e + 1);
                assert_eq!(o1, o2);
                assert_eq!(p1, p2);
                points[e] = p1[0];
                points[e + 1] = p1[1];
            }
        }
    }
}
