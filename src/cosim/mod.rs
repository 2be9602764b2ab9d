//! Co-simulation facade: the head model behind the FMI 2.0 Co-Simulation interface, in
//! safe Rust with no FMI C types (the C ABI is the `headmodel-ffi` crate).
//!
//! - [`variables`]: the variable table (names, value references, types, causality,
//!   variability, initial, start, unit, bounds, description), units, log categories and
//!   the instantiation token derived from the table: the single source of truth for
//!   modelDescription.xml and the C ABI.
//! - [`fsm`]: the FMI 2.0 state machine as data (each function's allowed states) and the
//!   status escalation OK < Warning < Discard < Error < Fatal.
//! - [`resource`]: the fmuResourceLocation URI in all its legal forms → a directory.
//! - [`coupling`]: an impact by co-simulation, a rigid impactor with a lumped pad law
//!   outside the head, exchanging force and impact-site motion at communication points.
//! - [`simulation`]: [`HeadSimulation`], one FMU instance: parameters, inputs, meshing at
//!   exit of initialisation, `do_step`, outputs, versioned state snapshots.
//!
//! ```no_run
//! use headmodel::cosim::{vr, HeadSimulation};
//! let mut sim = HeadSimulation::new("head", None);
//! sim.set_reals(&[(vr::ELEMENT_SIZE, 0.012)]).unwrap();
//! sim.setup_experiment(0.0, Some(2e-3)).unwrap();
//! sim.enter_initialization_mode().unwrap();
//! sim.exit_initialization_mode().unwrap(); // meshes the default head at 12 mm
//! let mut t = 0.0;
//! while t < 2e-3 - 1e-12 {
//!     sim.set_reals(&[(vr::FORCE[1], -1000.0)]).unwrap();
//!     sim.do_step(t, 1e-4).unwrap();
//!     t += 1e-4;
//! }
//! println!("head CG acceleration y = {} m/s²", sim.get_real(vr::HEAD_ACCELERATION[1]).unwrap());
//! ```

pub mod coupling;
pub mod fsm;
pub mod resource;
pub mod simulation;
pub mod variables;

pub use fsm::{allowed, FmiFunction, FmiState, Status};
pub use simulation::{
    mesh_method, mesh_order, HeadSimulation, LogRecord, Parameters, Snapshot, COMM_TOLERANCE_STEPS,
};
pub use variables::{instantiation_token, vr, VarType, Variable, VARIABLES};

use thiserror::Error;

/// Errors of the co-simulation facade; each maps to an fmi2Status ([`CosimError::status`]).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CosimError {
    /// A function called in a state where the FMI 2.0 state machine does not allow it.
    #[error("{function}: illegal call sequence (called in state {state:?})")]
    IllegalCall {
        /// The function.
        function: FmiFunction,
        /// The state it was called in.
        state: FmiState,
    },
    /// A value reference that is not in the table for this type.
    #[error("unknown {ty:?} value reference {vr}")]
    UnknownVariable {
        /// The value reference.
        vr: u32,
        /// The type asked for.
        ty: VarType,
    },
    /// A variable that cannot be set now (an output, or a fixed parameter after
    /// initialisation).
    #[error("variable {name} cannot be set: {reason}")]
    NotSettable {
        /// Variable name.
        name: String,
        /// Why.
        reason: String,
    },
    /// A value that is NaN, infinite or outside the variable's bounds.
    #[error("variable {name}: value {value} is invalid: {reason}")]
    InvalidValue {
        /// Variable name.
        name: String,
        /// The value as text.
        value: String,
        /// What is expected.
        reason: String,
    },
    /// A resource or user file that is missing or unreadable.
    #[error("resource {path}: {reason}")]
    Resource {
        /// The path or URI.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// Meshing or solver set-up failed.
    #[error("model set-up failed: {0}")]
    Setup(String),
    /// fmi2DoStep arguments that do not fit (communication point, step size, stop time).
    #[error("fmi2DoStep: {0}")]
    Step(String),
    /// The solver failed inside fmi2DoStep (→ fmi2Discard).
    #[error("solver failure in the step from t = {from} s: {message}")]
    SolverFailed {
        /// Communication time at the start of the failed step (the last successful time).
        from: f64,
        /// The solver's error.
        message: String,
    },
    /// A state snapshot that cannot be restored or decoded.
    #[error("FMU state: {0}")]
    Snapshot(String),
    /// A function this FMU does not provide (its capability flag is false).
    #[error("{function}: not supported ({reason})")]
    Unsupported {
        /// The function.
        function: FmiFunction,
        /// Which capability flag says so.
        reason: String,
    },
}

impl CosimError {
    /// The fmi2Status of the error: Discard for a solver failure, Error otherwise.
    pub fn status(&self) -> Status {
        match self {
            CosimError::SolverFailed { .. } => Status::Discard,
            _ => Status::Error,
        }
    }
}
