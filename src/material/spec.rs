//! Serde form of a material entry of `resources/materials.json` and its validation/build.
//!
//! Every entry carries `"model"` (the tag below) and its parameters in SI units
//! (Pa, 1/Pa, kg/m³, s, K, J/(kg·K), Pa·s); `note` is free text. Unknown fields are errors.

use serde::{Deserialize, Serialize};

use super::error::MaterialError;
use super::gas::{GasProcess, IdealGas};
use super::hgo::HgoMembrane;
use super::linear::LinearElastic;
use super::membrane::OgdenMembrane;
use super::neo_hookean::NeoHookean;
use super::ogden::Ogden;
use super::prony::PronySeries;
use super::transverse::TransverselyIsotropic;
use super::viscoelastic::Viscoelastic;
use super::{Material, Membrane, Solid};

/// Where the local symmetry axis 3 of a transversely isotropic material comes from (a hint
/// for the model builder, which sets [`super::PointState::axis`] per point).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AxisSource {
    /// The local outward surface normal (skull tables and diploë).
    #[default]
    SurfaceNormal,
    /// The local direction of the spinal column (vertebrae).
    SpinalColumn,
    /// The global +z axis (superior).
    GlobalZ,
}

fn default_gamma() -> f64 {
    1.4
}
fn default_temperature() -> f64 {
    310.0
}
fn is_empty_prony(p: &PronySeries) -> bool {
    p.is_empty()
}

/// One material entry (internally tagged by `"model"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum MaterialSpec {
    /// Ogden-N (+ Prony): `mu` (Pa), `alpha`, `d1` (1/Pa).
    Ogden {
        /// ρ (kg/m³).
        density: f64,
        /// μ_i (Pa).
        mu: Vec<f64>,
        /// α_i.
        alpha: Vec<f64>,
        /// D1 (1/Pa).
        d1: f64,
        /// Optional Prony series.
        #[serde(default, skip_serializing_if = "is_empty_prony")]
        prony: PronySeries,
        /// Free text.
        #[serde(default, skip_serializing_if = "String::is_empty")]
        note: String,
    },
    /// Neo-Hookean (+ Prony): `c10` (Pa), `d1` (1/Pa).
    NeoHookean {
        /// ρ (kg/m³).
        density: f64,
        /// C10 (Pa).
        c10: f64,
        /// D1 (1/Pa).
        d1: f64,
        /// Optional Prony series.
        #[serde(default, skip_serializing_if = "is_empty_prony")]
        prony: PronySeries,
        /// Free text.
        #[serde(default, skip_serializing_if = "String::is_empty")]
        note: String,
    },
    /// Isotropic linear elastic (+ Prony): `young` (Pa), `poisson`.
    LinearElastic {
        /// ρ (kg/m³).
        density: f64,
        /// E (Pa).
        young: f64,
        /// ν.
        poisson: f64,
        /// Optional Prony series.
        #[serde(default, skip_serializing_if = "is_empty_prony")]
        prony: PronySeries,
        /// Free text.
        #[serde(default, skip_serializing_if = "String::is_empty")]
        note: String,
    },
    /// Transversely isotropic linear elastic (+ Prony), axis 3 = symmetry axis.
    TransverselyIsotropic {
        /// ρ (kg/m³).
        density: f64,
        /// E1 = E2 (Pa).
        e1: f64,
        /// E3 (Pa).
        e3: f64,
        /// ν12.
        nu12: f64,
        /// ν13 = ν23.
        nu13: f64,
        /// G12 (Pa).
        g12: f64,
        /// G13 = G23 (Pa).
        g13: f64,
        /// Where axis 3 comes from.
        #[serde(default)]
        axis: AxisSource,
        /// Optional Prony series.
        #[serde(default, skip_serializing_if = "is_empty_prony")]
        prony: PronySeries,
        /// Free text.
        #[serde(default, skip_serializing_if = "String::is_empty")]
        note: String,
    },
    /// Ideal gas with viscosity.
    IdealGas {
        /// ρ0 (kg/m³).
        density: f64,
        /// Specific gas constant R (J/(kg·K)).
        gas_constant: f64,
        /// Gas temperature T (K); default 310 K (body temperature).
        #[serde(default = "default_temperature")]
        temperature: f64,
        /// Ambient pressure (Pa), informative.
        ambient_pressure: f64,
        /// Dynamic viscosity η (Pa·s).
        viscosity: f64,
        /// Isothermal (default) or adiabatic.
        #[serde(default)]
        process: GasProcess,
        /// Ratio of specific heats γ for the adiabatic process (default 1.4).
        #[serde(default = "default_gamma")]
        gamma: f64,
        /// The printed specific heat (J/(kg·K)); stored, not used (see [`super::gas`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        specific_heat_as_printed: Option<f64>,
        /// Free text.
        #[serde(default, skip_serializing_if = "String::is_empty")]
        note: String,
    },
    /// Ogden membrane (plane stress), shells.
    OgdenMembrane {
        /// ρ (kg/m³).
        density: f64,
        /// μ_i (Pa).
        mu: Vec<f64>,
        /// α_i.
        alpha: Vec<f64>,
        /// D1 (1/Pa).
        d1: f64,
        /// Free text.
        #[serde(default, skip_serializing_if = "String::is_empty")]
        note: String,
    },
    /// Holzapfel–Gasser–Ogden membrane, shells.
    HgoMembrane {
        /// ρ (kg/m³).
        density: f64,
        /// C10 (Pa).
        c10: f64,
        /// k1 (Pa).
        k1: f64,
        /// k2 (dimensionless).
        k2: f64,
        /// Dispersion κ ∈ [0, 1/3].
        kappa: f64,
        /// D (1/Pa).
        d: f64,
        /// Fibre angle ±θ to the local axis 1 (degrees).
        fibre_angle_deg: f64,
        /// Free text.
        #[serde(default, skip_serializing_if = "String::is_empty")]
        note: String,
    },
}

impl MaterialSpec {
    /// The model tag as in the JSON.
    pub fn model_name(&self) -> &'static str {
        match self {
            MaterialSpec::Ogden { .. } => "ogden",
            MaterialSpec::NeoHookean { .. } => "neo_hookean",
            MaterialSpec::LinearElastic { .. } => "linear_elastic",
            MaterialSpec::TransverselyIsotropic { .. } => "transversely_isotropic",
            MaterialSpec::IdealGas { .. } => "ideal_gas",
            MaterialSpec::OgdenMembrane { .. } => "ogden_membrane",
            MaterialSpec::HgoMembrane { .. } => "hgo_membrane",
        }
    }

    /// Validates the parameters and builds the model; errors name `key` and the parameter.
    pub fn build(&self, key: &str) -> Result<Material, MaterialError> {
        Ok(match self {
            MaterialSpec::Ogden {
                density,
                mu,
                alpha,
                d1,
                prony,
                ..
            } => {
                prony.validate(key)?;
                let base = Ogden::new(key, mu, alpha, *d1, *density)?;
                Material::Solid(Solid::Ogden(Viscoelastic::new(base, prony.clone())))
            }
            MaterialSpec::NeoHookean {
                density,
                c10,
                d1,
                prony,
                ..
            } => {
                prony.validate(key)?;
                let base = NeoHookean::new(key, *c10, *d1, *density)?;
                Material::Solid(Solid::NeoHookean(Viscoelastic::new(base, prony.clone())))
            }
            MaterialSpec::LinearElastic {
                density,
                young,
                poisson,
                prony,
                ..
            } => {
                prony.validate(key)?;
                let base = LinearElastic::new(key, *young, *poisson, *density)?;
                Material::Solid(Solid::LinearElastic(Viscoelastic::new(base, prony.clone())))
            }
            MaterialSpec::TransverselyIsotropic {
                density,
                e1,
                e3,
                nu12,
                nu13,
                g12,
                g13,
                prony,
                ..
            } => {
                prony.validate(key)?;
                let base =
                    TransverselyIsotropic::new(key, *e1, *e3, *nu12, *nu13, *g12, *g13, *density)?;
                Material::Solid(Solid::TransverselyIsotropic(Viscoelastic::new(
                    base,
                    prony.clone(),
                )))
            }
            MaterialSpec::IdealGas {
                density,
                gas_constant,
                temperature,
                ambient_pressure,
                viscosity,
                process,
                gamma,
                ..
            } => Material::Solid(Solid::IdealGas(IdealGas::new(
                key,
                *density,
                *gas_constant,
                *temperature,
                *ambient_pressure,
                *viscosity,
                *process,
                *gamma,
            )?)),
            MaterialSpec::OgdenMembrane {
                density,
                mu,
                alpha,
                d1,
                ..
            } => Material::Membrane(Membrane::Ogden(OgdenMembrane::new(Ogden::new(
                key, mu, alpha, *d1, *density,
            )?))),
            MaterialSpec::HgoMembrane {
                density,
                c10,
                k1,
                k2,
                kappa,
                d,
                fibre_angle_deg,
                ..
            } => Material::Membrane(Membrane::Hgo(HgoMembrane::new(
                key,
                *c10,
                *k1,
                *k2,
                *kappa,
                *d,
                *density,
                *fibre_angle_deg,
            )?)),
        })
    }
}
