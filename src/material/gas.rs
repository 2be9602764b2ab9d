//! Ideal gas with Newtonian viscosity, for the air of the frontal and maxillary sinuses.
//!
//! Equation of state (absolute pressure): p_abs = ρ R T with ρ = ρ0/J (isothermal, T fixed
//! at body temperature, 310 K by default), or p_abs = ρ0 R T (ρ/ρ0)^γ (adiabatic option,
//! γ = 1.4), with the reference state ρ0 R T. The stress acting in the model is relative to
//! the reference (initial) state, which is in equilibrium with its surroundings:
//!
//! σ = −(p_abs(J) − p_abs(1)) I + 2η dev(D),  D = sym(L),
//!
//! so F = I (and L = 0) is stress free. Energy of the isothermal EOS per reference volume:
//! W(J) = p_ref (J − 1 − ln J), with dW/dJ = −p_gauge = −p_ref (1/J − 1).
//!
//! The printed "specific heat c = 1.75 J/(kg·K)" is not used: an isothermal gas needs no
//! energy equation, and the adiabatic option uses γ = c_p/c_v = 1.4 of air directly (c_v of
//! air is ≈ 718 J/(kg·K); 1.75 is not plausible as a specific heat of air). Note also that
//! the printed ρ0 = 1.2541 kg/m³ with R = 287.058 J/(kg·K) and T = 310 K gives
//! p_ref = 111.6 kPa, about 10 % above the printed ambient 101.325 kPa (that pair belongs
//! to T ≈ 281.5 K); only pressure differences act on the tissue, and the stiffness is
//! K = p_ref (isothermal) or γ p_ref (adiabatic).

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use super::error::{positive, MaterialError};
use super::prony::StepFactors;
use super::tensor::{dev, sym};
use super::{Moduli, PointState, SolidMaterial};

/// Thermodynamic process of the gas.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GasProcess {
    /// T constant: p_abs = ρ R T.
    #[default]
    Isothermal,
    /// Isentropic from the reference state: p_abs = p_ref (ρ/ρ0)^γ.
    Adiabatic,
}

/// Ideal gas parameters (validated).
#[derive(Debug, Clone, PartialEq)]
pub struct IdealGas {
    density: f64,
    gas_constant: f64,
    temperature: f64,
    ambient_pressure: f64,
    viscosity: f64,
    process: GasProcess,
    gamma: f64,
}

impl IdealGas {
    /// Builds and validates for material `key`: ρ0 > 0 (kg/m³), R > 0 (J/(kg·K)), T > 0 (K),
    /// ambient pressure > 0 (Pa, informative), η ≥ 0 (Pa·s), γ > 1 (adiabatic only).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        key: &str,
        density: f64,
        gas_constant: f64,
        temperature: f64,
        ambient_pressure: f64,
        viscosity: f64,
        process: GasProcess,
        gamma: f64,
    ) -> Result<Self, MaterialError> {
        positive(key, "density", density)?;
        positive(key, "gas_constant", gas_constant)?;
        positive(key, "temperature", temperature)?;
        positive(key, "ambient_pressure", ambient_pressure)?;
        if !(viscosity.is_finite() && viscosity >= 0.0) {
            return Err(super::error::invalid(
                key,
                "viscosity",
                viscosity,
                "must be ≥ 0",
            ));
        }
        if process == GasProcess::Adiabatic && !(gamma.is_finite() && gamma > 1.0) {
            return Err(super::error::invalid(key, "gamma", gamma, "must be > 1"));
        }
        Ok(Self {
            density,
            gas_constant,
            temperature,
            ambient_pressure,
            viscosity,
            process,
            gamma,
        })
    }

    /// Absolute pressure of the reference state p_ref = ρ0 R T (Pa).
    pub fn reference_pressure(&self) -> f64 {
        self.density * self.gas_constant * self.temperature
    }

    /// The printed ambient pressure (Pa), kept for reporting.
    pub fn ambient_pressure(&self) -> f64 {
        self.ambient_pressure
    }

    /// Absolute pressure (Pa) at volume ratio J: ρ R T (isothermal) or p_ref J^(−γ).
    pub fn absolute_pressure(&self, j: f64) -> f64 {
        match self.process {
            GasProcess::Isothermal => self.density / j * self.gas_constant * self.temperature,
            GasProcess::Adiabatic => self.reference_pressure() * j.powf(-self.gamma),
        }
    }

    /// Pressure relative to the reference state, p_abs(J) − p_abs(1) (Pa).
    pub fn gauge_pressure(&self, j: f64) -> f64 {
        self.absolute_pressure(j) - self.reference_pressure()
    }
}

impl SolidMaterial for IdealGas {
    fn step_factors(&self, dt: f64) -> StepFactors {
        StepFactors::elastic(dt)
    }
    #[inline]
    fn cauchy_stress(
        &self,
        f: &Matrix3<f64>,
        l: &Matrix3<f64>,
        _step: &StepFactors,
        _state: &mut PointState,
    ) -> Matrix3<f64> {
        let j = f.determinant();
        if j.is_nan() || j <= 0.0 {
            return Matrix3::repeat(f64::NAN);
        }
        let p = self.gauge_pressure(j);
        2.0 * self.viscosity * dev(&sym(l)) - p * Matrix3::identity()
    }
    fn density(&self) -> f64 {
        self.density
    }
    /// K = p_ref (isothermal) or γ p_ref (adiabatic), G = 0.
    fn initial_moduli(&self) -> Moduli {
        let k = match self.process {
            GasProcess::Isothermal => self.reference_pressure(),
            GasProcess::Adiabatic => self.gamma * self.reference_pressure(),
        };
        Moduli {
            bulk: k,
            shear: 0.0,
        }
    }
}
