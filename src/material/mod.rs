//! Constitutive models of the paper's Table A1 and the material library.
//!
//! Conventions (see `shared/design/materials.md`):
//! - Input kinematics is the deformation gradient **F** (and, for the gas, the velocity
//!   gradient **L**). Every solid model returns the **Cauchy stress σ** in Pa, in the same
//!   (global, current) frame as F. Membranes (shells) return the in-plane Cauchy stress.
//! - Internally the stress is formed as a second Piola–Kirchhoff stress **S** in the reference
//!   configuration and pushed forward, σ = F S Fᵀ / J, J = det F. Viscoelastic history is kept
//!   in that reference frame, so rigid rotations superposed on F rotate σ and create no stress.
//! - Abaqus forms of the energies (the paper ran Abaqus/Explicit). The hyperelastic constants
//!   are read as the *instantaneous* moduli (Abaqus `MODULI=INSTANTANEOUS`), which the Prony
//!   series relaxes to g_∞ times them. (This is a reading of the paper, which does not say;
//!   with g_∞ ≈ 0.03 for brain the long-term reading would give an instantaneous brain shear
//!   modulus of ≈ 3 MPa, far above the published range.)
//! - Parameters are immutable once built and validated ([`library::MaterialLibrary`]); the
//!   per-point history lives in [`PointState`], separate from the parameters.
//!
//! Families: [`SolidMaterial`] (3-D continuum: [`ogden::Ogden`], [`neo_hookean::NeoHookean`],
//! [`linear::LinearElastic`], [`transverse::TransverselyIsotropic`], all wrapped in
//! [`viscoelastic::Viscoelastic`], and [`gas::IdealGas`]) and [`MembraneMaterial`] (shells:
//! [`membrane::OgdenMembrane`], [`hgo::HgoMembrane`]). The enums [`Solid`] and [`Membrane`]
//! dispatch without trait objects; a solver matches the enum once per element block and then
//! runs the concrete, monomorphic update in its inner loop.

pub mod error;
pub mod evaluate;
pub mod fastmath;
pub mod gas;
pub mod hgo;
pub mod library;
pub mod linear;
pub mod membrane;
pub mod neo_hookean;
pub mod ogden;
pub mod ogden_batch;
pub mod prony;
pub mod spec;
pub mod tensor;
pub mod transverse;
pub mod viscoelastic;

pub use error::MaterialError;
pub use library::MaterialLibrary;
pub use prony::{PronySeries, StepFactors, MAX_PRONY_TERMS};
pub use spec::MaterialSpec;

use nalgebra::{Matrix2, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Small-strain (initial, instantaneous) moduli of a material, used for the wave speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moduli {
    /// Bulk modulus K (Pa).
    pub bulk: f64,
    /// Shear modulus G (Pa).
    pub shear: f64,
}

impl Moduli {
    /// P-wave (dilatational) modulus M = K + 4G/3 (Pa).
    pub fn p_wave(&self) -> f64 {
        self.bulk + 4.0 * self.shear / 3.0
    }
}

/// Per-integration-point state of a solid model: the Prony history and the local material
/// axis (used by the transversely isotropic model only).
///
/// The update is "commit on call": [`SolidMaterial::cauchy_stress`] advances the state from
/// step n to n+1 in place. A caller that may reject a step (or an FMU asked for
/// `fmi2GetFMUstate`) keeps a copy (the struct is `Clone` and serde-serialisable).
/// Size: (MAX_PRONY_TERMS + 1)·6 + 3 doubles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointState {
    /// History tensors h_i (reference configuration, Pa, [`tensor::Sym6`] order), one per
    /// Prony term; unused entries stay zero.
    pub history: [tensor::Sym6; MAX_PRONY_TERMS],
    /// The instantaneous relaxed part S0 of the 2nd Piola–Kirchhoff stress at the previous
    /// step (Pa, Sym6 order).
    pub s0_prev: tensor::Sym6,
    /// Local material axis 3 (unit vector in the reference configuration, global frame).
    /// Only the transversely isotropic model reads it; default +z.
    pub axis: [f64; 3],
}

impl Default for PointState {
    fn default() -> Self {
        Self {
            history: [[0.0; 6]; MAX_PRONY_TERMS],
            s0_prev: [0.0; 6],
            axis: [0.0, 0.0, 1.0],
        }
    }
}

impl PointState {
    /// A rest state (no history) with the local axis 3 set to `axis` (normalised here; a zero
    /// or non-finite vector gives an error naming it).
    pub fn with_axis(axis: Vector3<f64>) -> Result<Self, MaterialError> {
        let n = axis.norm();
        if !(n.is_finite() && n > 0.0) {
            return Err(MaterialError::InvalidAxis {
                axis: [axis.x, axis.y, axis.z],
            });
        }
        let a = axis / n;
        Ok(Self {
            axis: [a.x, a.y, a.z],
            ..Self::default()
        })
    }
}

/// A 3-D constitutive model: Cauchy stress from the deformation gradient.
pub trait SolidMaterial {
    /// Per-step constants for a time step `dt` (s), e.g. the Prony decay factors; compute once
    /// per step for all points of the material and pass to [`Self::cauchy_stress`].
    fn step_factors(&self, dt: f64) -> StepFactors;

    /// Cauchy stress σ (Pa) for the deformation gradient `f` (current over reference) and the
    /// velocity gradient `l` = ∂v/∂x (1/s; only the gas reads it), advancing `state` over the
    /// step described by `step`. J = det F ≤ 0 (an inverted element) gives a NaN stress and
    /// leaves the state untouched, to be caught by the solver's non-finite checkpoint.
    fn cauchy_stress(
        &self,
        f: &Matrix3<f64>,
        l: &Matrix3<f64>,
        step: &StepFactors,
        state: &mut PointState,
    ) -> Matrix3<f64>;

    /// [`Self::cauchy_stress`] in [`tensor::Sym6`] order `[xx, yy, zz, yz, xz, xy]` (Pa);
    /// the same values (σ is symmetric), without the matrix round trip where a model
    /// overrides it.
    #[inline]
    fn cauchy_stress_sym6(
        &self,
        f: &Matrix3<f64>,
        l: &Matrix3<f64>,
        step: &StepFactors,
        state: &mut PointState,
    ) -> tensor::Sym6 {
        tensor::to_sym6(&self.cauchy_stress(f, l, step, state))
    }

    /// Mass density ρ in the reference configuration (kg/m³).
    fn density(&self) -> f64;

    /// Initial (instantaneous, small-strain) moduli.
    fn initial_moduli(&self) -> Moduli;

    /// Dilatational wave speed c = sqrt((K + 4G/3)/ρ) (m/s) from the initial instantaneous
    /// moduli, for the stable time step Δt ≤ h/c. Anisotropic models override it with the
    /// fastest quasi-longitudinal wave over all directions.
    fn wave_speed(&self) -> f64 {
        (self.initial_moduli().p_wave() / self.density()).sqrt()
    }
}

/// Result of a membrane (plane-stress) stress evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MembraneStress {
    /// In-plane Cauchy stress (Pa) in the current in-plane frame of the input deformation.
    pub stress: Matrix2<f64>,
    /// Thickness stretch λ3 = h/h0 that makes the normal stress vanish.
    pub thickness_stretch: f64,
}

/// A membrane (shell, plane-stress) constitutive model.
pub trait MembraneMaterial {
    /// In-plane Cauchy stress for the in-plane deformation gradient `f` (2×2: current
    /// in-plane orthonormal frame over the reference one, whose axis 1 is the local material
    /// axis). λ3 is solved from σ33 = 0; failure to converge is an error.
    fn membrane_stress(&self, f: &Matrix2<f64>) -> Result<MembraneStress, MaterialError>;

    /// Mass density ρ (kg/m³).
    fn density(&self) -> f64;

    /// Initial in-plane P-wave modulus of the membrane under plane stress,
    /// E/(1 − ν²) = 4G(3K + G)/(3K + 4G) (Pa).
    fn plane_stress_modulus(&self) -> f64;

    /// In-plane dilatational wave speed sqrt(E/((1 − ν²)ρ)) (m/s).
    fn wave_speed(&self) -> f64 {
        (self.plane_stress_modulus() / self.density()).sqrt()
    }
}

/// Plane-stress modulus E/(1 − ν²) = 4G(3K + G)/(3K + 4G) from K and G (Pa).
pub fn plane_stress_modulus(m: Moduli) -> f64 {
    4.0 * m.shear * (3.0 * m.bulk + m.shear) / (3.0 * m.bulk + 4.0 * m.shear)
}

/// Any built solid model (serde-free; build it from a [`MaterialSpec`]).
// One value per material (not per point), so the size difference of the variants is
// immaterial; keeping them unboxed keeps the hot path free of indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Solid {
    /// Ogden-N (+ optional Prony).
    Ogden(viscoelastic::Viscoelastic<ogden::Ogden>),
    /// Neo-Hookean (+ optional Prony).
    NeoHookean(viscoelastic::Viscoelastic<neo_hookean::NeoHookean>),
    /// Isotropic linear elastic in the reference frame (+ optional Prony).
    LinearElastic(viscoelastic::Viscoelastic<linear::LinearElastic>),
    /// Transversely isotropic linear elastic in the reference frame (+ optional Prony).
    TransverselyIsotropic(viscoelastic::Viscoelastic<transverse::TransverselyIsotropic>),
    /// Ideal gas with Newtonian viscosity.
    IdealGas(gas::IdealGas),
}

macro_rules! solid_dispatch {
    ($self:ident, $m:ident => $e:expr) => {
        match $self {
            Solid::Ogden($m) => $e,
            Solid::NeoHookean($m) => $e,
            Solid::LinearElastic($m) => $e,
            Solid::TransverselyIsotropic($m) => $e,
            Solid::IdealGas($m) => $e,
        }
    };
}

impl SolidMaterial for Solid {
    fn step_factors(&self, dt: f64) -> StepFactors {
        solid_dispatch!(self, m => m.step_factors(dt))
    }
    fn cauchy_stress(
        &self,
        f: &Matrix3<f64>,
        l: &Matrix3<f64>,
        step: &StepFactors,
        state: &mut PointState,
    ) -> Matrix3<f64> {
        solid_dispatch!(self, m => m.cauchy_stress(f, l, step, state))
    }
    #[inline]
    fn cauchy_stress_sym6(
        &self,
        f: &Matrix3<f64>,
        l: &Matrix3<f64>,
        step: &StepFactors,
        state: &mut PointState,
    ) -> tensor::Sym6 {
        solid_dispatch!(self, m => m.cauchy_stress_sym6(f, l, step, state))
    }
    fn density(&self) -> f64 {
        solid_dispatch!(self, m => m.density())
    }
    fn initial_moduli(&self) -> Moduli {
        solid_dispatch!(self, m => m.initial_moduli())
    }
    fn wave_speed(&self) -> f64 {
        solid_dispatch!(self, m => m.wave_speed())
    }
}

impl Solid {
    /// True if the stress depends on the velocity gradient L (the gas's viscosity); the
    /// other models ignore the `l` argument of [`SolidMaterial::cauchy_stress`], so a solver
    /// may pass zeros for them and skip forming L.
    #[inline]
    pub fn reads_velocity_gradient(&self) -> bool {
        matches!(self, Solid::IdealGas(_))
    }

    /// True if an element may evaluate this material at an F-bar gradient
    /// F̄ = (J̄/J)^{1/3} F (an averaged volume ratio J̄: nodal pressure, mixed elements) and
    /// keep its internal forces conservative. That holds when the stress separates into a
    /// pressure p(J) and an isochoric part (Ogden, neo-Hookean, the gas) and, at small
    /// strain, for isotropic linear elasticity, where F̄ changes only the pressure
    /// K (J̄ − 1) and the tangent stays symmetric. It fails for the transversely isotropic
    /// model: its volumetric strain drives the anisotropic stress C : I tr(ε)/3, which is not
    /// a pressure, so the F-bar tangent (1/3) Bᵀ (C : I) (m̄ − m)ᵀ is not symmetric (8 % of
    /// its diagonal for the vertebrae, tests/solver_symmetry.rs). Such a tangent has
    /// complex eigenvalue pairs, a flutter that grows at any time step; the solver gives
    /// those elements their own J (plain kinematics); the library's bone is compressible
    /// enough (Voigt K/G ≤ 12) and strains little, so that locks little.
    #[inline]
    pub fn admits_f_bar(&self) -> bool {
        !matches!(self, Solid::TransverselyIsotropic(_))
    }

    /// [`SolidMaterial::cauchy_stress_sym6`] of `L` points of this material at once (the
    /// same results; the Ogden model runs the lanes side by side, see [`ogden_batch`], the
    /// others one after the other).
    #[inline]
    pub fn cauchy_stress_sym6_lanes<const L: usize>(
        &self,
        f: &[Matrix3<f64>; L],
        l: &[Matrix3<f64>; L],
        step: &StepFactors,
        states: &mut [PointState; L],
    ) -> [tensor::Sym6; L] {
        match self {
            Solid::Ogden(m) => m.cauchy_stress_sym6_lanes(f, step, states),
            _ => {
                std::array::from_fn(|i| self.cauchy_stress_sym6(&f[i], &l[i], step, &mut states[i]))
            }
        }
    }

    /// The Prony series of the model, if it has one with at least one term.
    pub fn prony(&self) -> Option<&PronySeries> {
        let p = match self {
            Solid::Ogden(m) => m.prony(),
            Solid::NeoHookean(m) => m.prony(),
            Solid::LinearElastic(m) => m.prony(),
            Solid::TransverselyIsotropic(m) => m.prony(),
            Solid::IdealGas(_) => return None,
        };
        (!p.is_empty()).then_some(p)
    }
}

/// Any built membrane (shell) model.
#[derive(Debug, Clone)]
pub enum Membrane {
    /// Ogden membrane (dura, falx, tentorium).
    Ogden(membrane::OgdenMembrane),
    /// Holzapfel–Gasser–Ogden membrane (vessel walls).
    Hgo(hgo::HgoMembrane),
}

impl MembraneMaterial for Membrane {
    fn membrane_stress(&self, f: &Matrix2<f64>) -> Result<MembraneStress, MaterialError> {
        match self {
            Membrane::Ogden(m) => m.membrane_stress(f),
            Membrane::Hgo(m) => m.membrane_stress(f),
        }
    }
    fn density(&self) -> f64 {
        match self {
            Membrane::Ogden(m) => m.density(),
            Membrane::Hgo(m) => m.density(),
        }
    }
    fn plane_stress_modulus(&self) -> f64 {
        match self {
            Membrane::Ogden(m) => m.plane_stress_modulus(),
            Membrane::Hgo(m) => m.plane_stress_modulus(),
        }
    }
}

/// A built material of the library: a 3-D solid or a membrane.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Material {
    /// 3-D continuum model.
    Solid(Solid),
    /// Shell (membrane) model.
    Membrane(Membrane),
}

impl Material {
    /// Mass density ρ (kg/m³).
    pub fn density(&self) -> f64 {
        match self {
            Material::Solid(s) => s.density(),
            Material::Membrane(m) => m.density(),
        }
    }
    /// Dilatational wave speed (m/s) for the stable time step.
    pub fn wave_speed(&self) -> f64 {
        match self {
            Material::Solid(s) => s.wave_speed(),
            Material::Membrane(m) => m.wave_speed(),
        }
    }
}
