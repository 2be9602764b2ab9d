//! The FMI 2.0 Co-Simulation state machine as data (FMI 2.0.4 §4.2.4): the states, the 34
//! functions, the states each function may be called in, and the status escalation.
//!
//! `fmi2Instantiate` is the only function called without an instance (state "start"); it
//! is not in [`allowed`]. A function called outside its states returns fmi2Error ("illegal
//! call sequence") and the instance goes to [`FmiState::Error`]; from there only
//! fmi2Reset, fmi2FreeInstance, the getters, the FMU-state functions and the logging and
//! version queries are allowed.

use std::fmt;

/// A state of an FMI 2.0 co-simulation slave.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum FmiState {
    /// After fmi2Instantiate or fmi2Reset: parameters and start values can be set.
    Instantiated,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    InitializationMode,
    /// Initialised, the last step (if any) completed: fmi2DoStep may be called.
    StepComplete,
    /// An asynchronous step is running (never entered: fmi2DoStep is synchronous).
    StepInProgress,
    /// fmi2DoStep returned fmi2Discard: outputs readable, the slave wants to terminate.
    StepFailed,
    /// fmi2CancelStep was called (never entered).
    StepCanceled,
    /// After fmi2Terminate.
    Terminated,
    /// A function returned fmi2Error.
    Error,
    /// A function returned fmi2Fatal: only fmi2FreeInstance is meaningful (and allowed
    /// only where the spec allows it; the instance is unusable).
    Fatal,
}

impl FmiState {
    const fn bit(self) -> u16 {
        1 << (self as u16)
    }
}

/// The 34 FMI 2.0 functions of a co-simulation FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum FmiFunction {
    GetTypesPlatform,
    GetVersion,
    SetDebugLogging,
    Instantiate,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
}

/// All 34 functions, in the order of the FMI 2.0 headers.
pub const ALL_FUNCTIONS: [FmiFunction; 34] = {
    use FmiFunction::*;
    [
        GetTypesPlatform,
        GetVersion,
        SetDebugLogging,
        Instantiate,
        FreeInstance,
        SetupExperiment,
        EnterInitializationMode,
        ExitInitializationMode,
        Terminate,
        Reset,
        GetReal,
        GetInteger,
        GetBoolean,
        GetString,
        SetReal,
        SetInteger,
        SetBoolean,
        SetString,
        GetFMUstate,
        SetFMUstate,
        FreeFMUstate,
        SerializedFMUstateSize,
        SerializeFMUstate,
        DeSerializeFMUstate,
        GetDirectionalDerivative,
        SetRealInputDerivatives,
        GetRealOutputDerivatives,
        DoStep,
        CancelStep,
        GetStatus,
        GetRealStatus,
        GetIntegerStatus,
        GetBooleanStatus,
        GetStringStatus,
    ]
};

impl FmiFunction {
    /// The C symbol, `fmi2` + the name.
    pub fn symbol(self) -> String {
        format!("fmi2{self:?}")
    }
}

impl fmt::Display for FmiFunction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "fmi2{self:?}")
    }
}

const fn mask(states: &[FmiState]) -> u16 {
    let mut m = 0;
    let mut i = 0;
    while i < states.len() {
        m |= states[i].bit();
        i += 1;
    }
    m
}

use FmiState::*;

const ALL_BUT_FATAL: u16 = mask(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepInProgress,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
]);
/// Everywhere except stepInProgress and fatal (FreeInstance, Reset, the FMU-state
/// functions).
const SETTLED: u16 = mask(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
]);
const GETTERS: u16 = mask(&[
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
]);
const SETTERS: u16 = mask(&[Instantiated, InitializationMode, StepComplete]);
const STATUS: u16 = mask(&[StepComplete, StepInProgress, StepFailed, Terminated]);

/// Bit mask of the states `f` may be called in (bit `s as u16`); 0 for fmi2Instantiate.
pub const fn allowed_mask(f: FmiFunction) -> u16 {
    use FmiFunction as F;
    match f {
        F::GetTypesPlatform | F::GetVersion | F::SetDebugLogging => ALL_BUT_FATAL,
        F::Instantiate => 0,
        F::FreeInstance | F::Reset => SETTLED,
        F::SetupExperiment | F::EnterInitializationMode => mask(&[Instantiated]),
        F::ExitInitializationMode => mask(&[InitializationMode]),
        F::Terminate => mask(&[StepComplete, StepFailed]),
        F::GetReal | F::GetInteger | F::GetBoolean | F::GetString => GETTERS,
        F::SetReal | F::SetInteger | F::SetBoolean | F::SetString => SETTERS,
        F::GetFMUstate
        | F::SetFMUstate
        | F::FreeFMUstate
        | F::SerializedFMUstateSize
        | F::SerializeFMUstate
        | F::DeSerializeFMUstate => SETTLED,
        F::GetDirectionalDerivative => GETTERS,
        F::SetRealInputDerivatives => SETTERS,
        F::GetRealOutputDerivatives => {
            mask(&[StepComplete, StepFailed, StepCanceled, Terminated, Error])
        }
        F::DoStep => mask(&[StepComplete]),
        F::CancelStep => mask(&[StepInProgress]),
        F::GetStatus
        | F::GetRealStatus
        | F::GetIntegerStatus
        | F::GetBooleanStatus
        | F::GetStringStatus => STATUS,
    }
}

/// Whether `f` may be called in state `s`.
pub fn allowed(f: FmiFunction, s: FmiState) -> bool {
    allowed_mask(f) & s.bit() != 0
}

/// The states `f` may be called in.
pub fn allowed_states(f: FmiFunction) -> Vec<FmiState> {
    [
        Instantiated,
        InitializationMode,
        StepComplete,
        StepInProgress,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
        Fatal,
    ]
    .into_iter()
    .filter(|&s| allowed(f, s))
    .collect()
}

/// fmi2Status, ordered by severity: OK < Warning < Discard < Error < Fatal (Pending, for
/// asynchronous steps, is never returned by this FMU and sits apart).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Status {
    /// fmi2OK = 0.
    Ok = 0,
    /// fmi2Warning = 1.
    Warning = 1,
    /// fmi2Discard = 2.
    Discard = 2,
    /// fmi2Error = 3.
    Error = 3,
    /// fmi2Fatal = 4.
    Fatal = 4,
}

impl Status {
    /// The more severe of two statuses (escalation).
    pub fn escalate(self, other: Status) -> Status {
        self.max(other)
    }
    /// The fmi2Status integer value.
    pub fn code(self) -> i32 {
        self as i32
    }
    /// The log category of messages with this status.
    pub fn category(self) -> &'static str {
        match self {
            Status::Ok => "logEvents",
            Status::Warning => "logStatusWarning",
            Status::Discard => "logStatusDiscard",
            Status::Error => "logStatusError",
            Status::Fatal => "logStatusFatal",
        }
    }
    /// The state the instance goes to when `f` returns this status in state `s`:
    /// Error → [`FmiState::Error`], Fatal → [`FmiState::Fatal`], Discard from fmi2DoStep
    /// → [`FmiState::StepFailed`]; otherwise `success` (the function's own transition).
    pub fn next_state(self, f: FmiFunction, s: FmiState, success: FmiState) -> FmiState {
        match self {
            Status::Fatal => Fatal,
            Status::Error => Error,
            Status::Discard if f == FmiFunction::DoStep => StepFailed,
            Status::Discard => s,
            Status::Ok | Status::Warning => success,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escalation_order() {
        assert!(Status::Ok < Status::Warning && Status::Warning < Status::Discard);
        assert!(Status::Discard < Status::Error && Status::Error < Status::Fatal);
        assert_eq!(Status::Warning.escalate(Status::Discard), Status::Discard);
        assert_eq!(Status::Fatal.escalate(Status::Ok), Status::Fatal);
        assert_eq!(Status::Error.code(), 3);
    }

    #[test]
    fn table_matches_the_spec_rows() {
        use FmiFunction as F;
        assert_eq!(ALL_FUNCTIONS.len(), 34);
        assert_eq!(allowed_states(F::DoStep), vec![StepComplete]);
        assert_eq!(allowed_states(F::SetupExperiment), vec![Instantiated]);
        assert_eq!(
            allowed_states(F::ExitInitializationMode),
            vec![InitializationMode]
        );
        assert_eq!(allowed_states(F::Terminate), vec![StepComplete, StepFailed]);
        assert!(!allowed(F::GetReal, Instantiated));
        assert!(allowed(F::GetReal, Error) && allowed(F::GetReal, StepFailed));
        assert!(allowed(F::SetReal, StepComplete) && !allowed(F::SetReal, Terminated));
        assert!(!allowed(F::SetReal, Error));
        // After Error: Reset, FreeInstance, getters, SetFMUstate; no DoStep, no setters.
        for f in [
            F::Reset,
            F::FreeInstance,
            F::GetString,
            F::SetFMUstate,
            F::GetVersion,
        ] {
            assert!(allowed(f, Error), "{f}");
        }
        for f in [
            F::DoStep,
            F::SetReal,
            F::EnterInitializationMode,
            F::Terminate,
        ] {
            assert!(!allowed(f, Error), "{f}");
        }
        // Fatal: nothing.
        assert!(ALL_FUNCTIONS.iter().all(|&f| !allowed(f, Fatal)));
        assert_eq!(F::DoStep.symbol(), "fmi2DoStep");
        assert_eq!(
            F::DeSerializeFMUstate.to_string(),
            "fmi2DeSerializeFMUstate"
        );
    }

    #[test]
    fn next_state_rules() {
        use FmiFunction as F;
        assert_eq!(
            Status::Discard.next_state(F::DoStep, StepComplete, StepComplete),
            StepFailed
        );
        assert_eq!(
            Status::Error.next_state(F::SetReal, Instantiated, Instantiated),
            Error
        );
        assert_eq!(
            Status::Ok.next_state(F::EnterInitializationMode, Instantiated, InitializationMode),
            InitializationMode
        );
        assert_eq!(
            Status::Fatal.next_state(F::GetReal, StepComplete, StepComplete),
            Fatal
        );
    }
}
