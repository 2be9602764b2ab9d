//! The FMI 2.0 Co-Simulation C ABI of HeadModel: exactly the 34 `fmi2*` functions, each a
//! thin shell around [`headmodel::cosim::HeadSimulation`]. This is the only crate with
//! `unsafe` code; every block says why it is sound.
//!
//! Every entry point: null checks of the instance and of the array arguments, then
//! `catch_unwind` (a panic becomes fmi2Fatal and the instance goes to Fatal; the host is
//! never aborted), then the state-machine check (inside the facade), then the facade.
//! Messages are formatted here, `%` escaped as `%%`, and passed to the host's logger as
//! the format string with no variadic arguments, filtered by the categories enabled with
//! fmi2SetDebugLogging (messages of status Error and Fatal are always passed); the
//! componentEnvironment is passed back unchanged. Strings returned by fmi2GetString (and
//! fmi2GetStringStatus) stay valid until the next fmi2GetString call on that instance.
//! There is no global mutable state: each instance owns its simulation and thread pool.
#![allow(non_snake_case)]
#![allow(clippy::missing_safety_doc)]
#![warn(missing_docs)]

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use headmodel::cosim::fsm::FmiFunction as F;
use headmodel::cosim::resource::resource_dir;
use headmodel::cosim::variables::LOG_CATEGORIES;
use headmodel::cosim::{instantiation_token, CosimError, HeadSimulation, Snapshot, Status};

/// fmi2Component.
pub type Fmi2Component = *mut c_void;
/// fmi2ComponentEnvironment.
pub type Fmi2ComponentEnvironment = *mut c_void;
/// fmi2FMUstate.
pub type Fmi2FmuState = *mut c_void;
/// fmi2ValueReference.
pub type Fmi2ValueReference = c_uint;
/// fmi2Status.
pub type Fmi2Status = c_int;
/// fmi2Boolean.
pub type Fmi2Boolean = c_int;
/// fmi2String.
pub type Fmi2String = *const c_char;

const OK: Fmi2Status = 0;
const ERROR: Fmi2Status = 3;
const FATAL: Fmi2Status = 4;
/// fmi2CoSimulation.
const FMI2_COSIMULATION: c_int = 1;
/// fmi2StatusKind values.
const FMI2_DO_STEP_STATUS: c_int = 0;
const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;
const FMI2_TERMINATED: c_int = 3;

/// fmi2CallbackLogger (variadic; called with the message as the format and no arguments).
pub type Fmi2CallbackLogger = Option<
    unsafe extern "C" fn(
        Fmi2ComponentEnvironment,
        Fmi2String,
        Fmi2Status,
        Fmi2String,
        Fmi2String,
        ...
    ),
>;

/// fmi2CallbackFunctions.
#[repr(C)]
pub struct Fmi2CallbackFunctions {
    /// Logger.
    pub logger: Fmi2CallbackLogger,
    /// allocateMemory (not used: canNotUseMemoryManagementFunctions).
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// freeMemory (not used).
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    /// stepFinished (not used: no asynchronous steps).
    pub step_finished: Option<unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2Status)>,
    /// componentEnvironment, passed back to the logger.
    pub component_environment: Fmi2ComponentEnvironment,
}

/// `%` → `%%` and interior NUL removed: the text is safe as a printf format.
fn format_safe(message: &str) -> CString {
    let s = message.replace('%', "%%").replace('\0', "");
    CString::new(s).unwrap_or_default()
}

struct Logger {
    callback: Fmi2CallbackLogger,
    env: Fmi2ComponentEnvironment,
    name: CString,
    enabled: Vec<bool>,
    /// Unit tests only (never in the library): every message that passed the filter, as
    /// (status, category, text) exactly as handed to the host's logger.
    #[cfg(test)]
    captured: std::cell::RefCell<Vec<(Status, String, String)>>,
}

impl Logger {
    fn enabled(&self, category: &str) -> bool {
        LOG_CATEGORIES
            .iter()
            .position(|c| c.name == category)
            .is_some_and(|k| self.enabled[k])
    }

    fn log(&self, status: Status, category: &str, message: &str) {
        if !(status >= Status::Error || self.enabled(category)) {
            return;
        }
        let msg = format_safe(message);
        let cat = format_safe(category);
        #[cfg(test)]
        self.captured.borrow_mut().push((
            status,
            cat.to_string_lossy().into_owned(),
            msg.to_string_lossy().into_owned(),
        ));
        let Some(cb) = self.callback else { return };
        // SAFETY: the logger is the host's fmi2CallbackLogger given to fmi2Instantiate;
        // every pointer passed is a valid NUL-terminated string owned here for the call,
        // and the message contains no conversion specification (every `%` is doubled), so
        // calling it with no variadic arguments reads none.
        unsafe {
            cb(
                self.env,
                self.name.as_ptr(),
                status.code(),
                cat.as_ptr(),
                msg.as_ptr(),
            )
        };
    }
}

/// One FMU instance behind an fmi2Component.
struct Instance {
    sim: HeadSimulation,
    logger: Logger,
    strings: Vec<CString>,
    serialized: Option<(usize, Vec<u8>)>,
}

impl Instance {
    fn flush(&mut self) {
        for r in self.sim.take_log() {
            self.logger.log(r.status, r.status.category(), &r.message);
        }
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

/// Runs `body` on the instance `c` (module doc): null check, catch_unwind, error logging.
fn with_instance(
    c: Fmi2Component,
    f: F,
    trace: impl FnOnce() -> String,
    body: impl FnOnce(&mut Instance) -> Result<Status, CosimError>,
) -> Fmi2Status {
    if c.is_null() {
        return ERROR;
    }
    // SAFETY: a non-null fmi2Component is, by the FMI contract, a pointer returned by
    // fmi2Instantiate (a leaked Box<Instance>) not yet freed, used by one thread at a time.
    let inst = unsafe { &mut *(c as *mut Instance) };
    if inst.logger.enabled("logCalls") {
        let t = trace();
        inst.logger.log(Status::Ok, "logCalls", &t);
    }
    let r = catch_unwind(AssertUnwindSafe(|| body(&mut *inst)));
    match r {
        Ok(Ok(s)) => {
            inst.flush();
            s.code()
        }
        Ok(Err(e)) => {
            inst.flush();
            let s = e.status();
            if s >= Status::Error {
                inst.sim.set_error();
            }
            inst.logger.log(s, s.category(), &format!("{f}: {e}"));
            s.code()
        }
        Err(p) => {
            inst.sim.set_fatal();
            inst.logger.log(
                Status::Fatal,
                "logStatusFatal",
                &format!("{f}: internal error (panic): {}", panic_text(&*p)),
            );
            FATAL
        }
    }
}

/// A slice from a C array; `None` when `n > 0` and the pointer is null.
///
/// # Safety
/// `p` must point to `n` readable elements when non-null.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the caller guarantees `n` readable elements at `p`.
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// A mutable slice from a C array; `None` when `n > 0` and the pointer is null.
///
/// # Safety
/// `p` must point to `n` writable elements when non-null.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the caller guarantees `n` writable elements at `p`, not aliased.
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

fn null_arg(f: F, what: &str) -> CosimError {
    CosimError::InvalidValue {
        name: format!("{f} argument {what}"),
        value: "NULL".into(),
        reason: "must not be a null pointer".into(),
    }
}

/// fmi2GetTypesPlatform: "default".
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// fmi2GetVersion: "2.0".
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// C string → &str (None for NULL or invalid UTF-8).
///
/// # Safety
/// `s` must be NULL or a valid NUL-terminated string.
unsafe fn text<'a>(s: *const c_char) -> Option<&'a str> {
    if s.is_null() {
        return None;
    }
    // SAFETY: the caller guarantees a NUL-terminated string.
    unsafe { CStr::from_ptr(s) }.to_str().ok()
}

/// fmi2Instantiate: NULL (with a logged reason) for a null or empty instance name, a
/// Model Exchange request, a wrong GUID, no callbacks, or a resource location that is not
/// a local file URI. An empty or NULL resource location uses the data embedded in the
/// library.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: Fmi2String,
    fmu_type: c_int,
    fmu_guid: Fmi2String,
    fmu_resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    let r = instantiate_guard(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-null, and by the FMI contract a valid fmi2CallbackFunctions that
        // outlives the instance.
        let fns = unsafe { &*functions };
        // SAFETY: the FMI contract: NULL or NUL-terminated strings.
        let name = unsafe { text(instance_name) }.unwrap_or("");
        let mut logger = Logger {
            callback: fns.logger,
            env: fns.component_environment,
            name: format_safe(name),
            enabled: vec![logging_on != 0; LOG_CATEGORIES.len()],
            #[cfg(test)]
            captured: Default::default(),
        };
        let refuse = |logger: &Logger, why: String| {
            logger.log(
                Status::Error,
                "logStatusError",
                &format!("fmi2Instantiate: {why}"),
            );
            std::ptr::null_mut()
        };
        if name.is_empty() {
            return refuse(&logger, "empty or missing instance name".into());
        }
        if fmu_type != FMI2_COSIMULATION {
            return refuse(
                &logger,
                format!("fmuType {fmu_type} requested; this FMU supports only Co-Simulation (1)"),
            );
        }
        let token = instantiation_token();
        // SAFETY: as above.
        let guid = unsafe { text(fmu_guid) };
        if guid != Some(token.as_str()) {
            return refuse(
                &logger,
                format!(
                    "GUID {guid:?} does not match this FMU's instantiation token {token} (modelDescription.xml from another build?)"
                ),
            );
        }
        // SAFETY: as above.
        let location = unsafe { text(fmu_resource_location) }.unwrap_or("");
        let resources = if location.is_empty() {
            None
        } else {
            match resource_dir(location) {
                Ok(d) => Some(d),
                Err(e) => return refuse(&logger, e.to_string()),
            }
        };
        logger.name = format_safe(name);
        let sim = HeadSimulation::new(name, resources.clone());
        let inst = Box::new(Instance {
            sim,
            logger,
            strings: Vec::new(),
            serialized: None,
        });
        inst.logger.log(
            Status::Ok,
            "logEvents",
            &format!("instantiated {name} with resources {resources:?}"),
        );
        Box::into_raw(inst) as Fmi2Component
    });
    r.unwrap_or_else(|message| {
        // A panic before an instance exists: NULL, and the message to the host's logger
        // when it gave one (Fatal messages pass every filter).
        let _ = catch_unwind(AssertUnwindSafe(|| {
            if functions.is_null() {
                return;
            }
            // SAFETY: non-null, the host's fmi2CallbackFunctions (as above).
            let fns = unsafe { &*functions };
            // SAFETY: the FMI contract: NULL or a NUL-terminated string.
            let name = unsafe { text(instance_name) }.unwrap_or("");
            let logger = Logger {
                callback: fns.logger,
                env: fns.component_environment,
                name: format_safe(name),
                enabled: vec![false; LOG_CATEGORIES.len()],
                #[cfg(test)]
                captured: Default::default(),
            };
            logger.log(Status::Fatal, "logStatusFatal", &message);
        }));
        std::ptr::null_mut()
    })
}

/// The guard of fmi2Instantiate: `body`'s component, or, when it panics, the message to
/// log ("fmi2Instantiate: internal error (panic): …"); the host gets NULL then.
fn instantiate_guard(body: impl FnOnce() -> Fmi2Component) -> Result<Fmi2Component, String> {
    catch_unwind(AssertUnwindSafe(body)).map_err(|p| {
        format!(
            "fmi2Instantiate: internal error (panic): {}",
            panic_text(&*p)
        )
    })
}

/// fmi2FreeInstance: frees the instance (NULL is safe), in any state.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(|| {
        // SAFETY: a non-null component is a Box<Instance> from fmi2Instantiate, freed
        // exactly once here (the host must not use it afterwards).
        drop(unsafe { Box::from_raw(c as *mut Instance) });
    });
}

/// fmi2SetDebugLogging: `n = 0` applies `on` to every category, else to the listed ones;
/// an unknown category is an error.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    n: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    with_instance(
        c,
        F::SetDebugLogging,
        || format!("fmi2SetDebugLogging(on = {logging_on}, n = {n})"),
        |inst| {
            inst.sim.check_call(F::SetDebugLogging)?;
            let on = logging_on != 0;
            if n == 0 {
                inst.logger.enabled.iter_mut().for_each(|e| *e = on);
                return Ok(Status::Ok);
            }
            // SAFETY: the FMI contract: `n` category strings.
            let cats = unsafe { slice(categories, n) }
                .ok_or_else(|| null_arg(F::SetDebugLogging, "categories"))?;
            let mut idx = Vec::with_capacity(n);
            for &s in cats {
                // SAFETY: each entry is NULL or a NUL-terminated string.
                let name = unsafe { text(s) }.unwrap_or("");
                let k = LOG_CATEGORIES
                    .iter()
                    .position(|c| c.name == name)
                    .ok_or_else(|| CosimError::InvalidValue {
                        name: "log category".into(),
                        value: name.into(),
                        reason: format!(
                            "not one of {}",
                            LOG_CATEGORIES
                                .iter()
                                .map(|c| c.name)
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    })?;
                idx.push(k);
            }
            for k in idx {
                inst.logger.enabled[k] = on;
            }
            Ok(Status::Ok)
        },
    )
}

/// fmi2SetupExperiment (the tolerance is not used: the explicit solver has no error
/// control).
#[no_mangle]
pub extern "C" fn fmi2SetupExperiment(
    c: Fmi2Component,
    tolerance_defined: Fmi2Boolean,
    tolerance: f64,
    start_time: f64,
    stop_time_defined: Fmi2Boolean,
    stop_time: f64,
) -> Fmi2Status {
    with_instance(
        c,
        F::SetupExperiment,
        || {
            format!("fmi2SetupExperiment(toleranceDefined = {tolerance_defined}, tolerance = {tolerance}, startTime = {start_time}, stopTimeDefined = {stop_time_defined}, stopTime = {stop_time})")
        },
        |inst| {
            inst.sim
                .setup_experiment(start_time, (stop_time_defined != 0).then_some(stop_time))?;
            Ok(Status::Ok)
        },
    )
}

/// fmi2EnterInitializationMode.
#[no_mangle]
pub extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
    with_instance(
        c,
        F::EnterInitializationMode,
        || "fmi2EnterInitializationMode()".into(),
        |inst| {
            inst.sim.enter_initialization_mode()?;
            Ok(Status::Ok)
        },
    )
}

/// fmi2ExitInitializationMode: meshes and builds the solver model.
#[no_mangle]
pub extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
    with_instance(
        c,
        F::ExitInitializationMode,
        || "fmi2ExitInitializationMode()".into(),
        |inst| {
            inst.sim.exit_initialization_mode()?;
            Ok(Status::Ok)
        },
    )
}

/// fmi2Terminate.
#[no_mangle]
pub extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
    with_instance(
        c,
        F::Terminate,
        || "fmi2Terminate()".into(),
        |inst| {
            inst.sim.terminate()?;
            Ok(Status::Ok)
        },
    )
}

/// fmi2Reset.
#[no_mangle]
pub extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
    with_instance(
        c,
        F::Reset,
        || "fmi2Reset()".into(),
        |inst| {
            inst.sim.reset()?;
            Ok(Status::Ok)
        },
    )
}

macro_rules! getter {
    ($fname:ident, $func:expr, $ty:ty, $get:ident, $conv:expr) => {
        /// fmi2Get* of `nvr` value references into `value`.
        #[no_mangle]
        pub unsafe extern "C" fn $fname(
            c: Fmi2Component,
            vr: *const Fmi2ValueReference,
            nvr: usize,
            value: *mut $ty,
        ) -> Fmi2Status {
            with_instance(
                c,
                $func,
                || format!("{}(nvr = {nvr})", $func),
                |inst| {
                    // SAFETY: the FMI contract: `nvr` references and `nvr` values.
                    let refs = unsafe { slice(vr, nvr) }.ok_or_else(|| null_arg($func, "vr"))?;
                    // SAFETY: as above.
                    let out =
                        unsafe { slice_mut(value, nvr) }.ok_or_else(|| null_arg($func, "value"))?;
                    inst.sim.check_call($func)?;
                    for (o, &r) in out.iter_mut().zip(refs) {
                        let v = inst.sim.$get(r)?;
                        *o = $conv(v);
                    }
                    Ok(Status::Ok)
                },
            )
        }
    };
}

getter!(fmi2GetReal, F::GetReal, f64, get_real, |v: f64| v);
getter!(
    fmi2GetInteger,
    F::GetInteger,
    c_int,
    get_integer,
    |v: i32| v
);
getter!(
    fmi2GetBoolean,
    F::GetBoolean,
    Fmi2Boolean,
    get_boolean,
    |v: bool| v as c_int
);

/// fmi2GetString: the strings stay valid until the next fmi2GetString on this instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2String,
) -> Fmi2Status {
    with_instance(
        c,
        F::GetString,
        || format!("fmi2GetString(nvr = {nvr})"),
        |inst| {
            // SAFETY: the FMI contract: `nvr` references and `nvr` values.
            let refs = unsafe { slice(vr, nvr) }.ok_or_else(|| null_arg(F::GetString, "vr"))?;
            // SAFETY: as above.
            let out =
                unsafe { slice_mut(value, nvr) }.ok_or_else(|| null_arg(F::GetString, "value"))?;
            inst.sim.check_call(F::GetString)?;
            inst.strings.clear();
            for (o, &r) in out.iter_mut().zip(refs) {
                let s = inst.sim.get_string(r)?;
                let cs = CString::new(s.replace('\0', "")).unwrap_or_default();
                *o = cs.as_ptr();
                inst.strings.push(cs);
            }
            Ok(Status::Ok)
        },
    )
}

macro_rules! setter {
    ($fname:ident, $func:expr, $ty:ty, $set:ident, $conv:expr) => {
        /// fmi2Set* of `nvr` values (all checked before any is applied).
        #[no_mangle]
        pub unsafe extern "C" fn $fname(
            c: Fmi2Component,
            vr: *const Fmi2ValueReference,
            nvr: usize,
            value: *const $ty,
        ) -> Fmi2Status {
            with_instance(
                c,
                $func,
                || format!("{}(nvr = {nvr})", $func),
                |inst| {
                    // SAFETY: the FMI contract: `nvr` references and `nvr` values.
                    let refs = unsafe { slice(vr, nvr) }.ok_or_else(|| null_arg($func, "vr"))?;
                    // SAFETY: as above.
                    let vals =
                        unsafe { slice(value, nvr) }.ok_or_else(|| null_arg($func, "value"))?;
                    let pairs: Vec<_> = refs
                        .iter()
                        .zip(vals)
                        .map(|(&r, &v)| (r, $conv(v)))
                        .collect();
                    inst.sim.$set(&pairs)?;
                    Ok(Status::Ok)
                },
            )
        }
    };
}

setter!(fmi2SetReal, F::SetReal, f64, set_reals, |v: f64| v);
setter!(
    fmi2SetInteger,
    F::SetInteger,
    c_int,
    set_integers,
    |v: c_int| v
);
setter!(
    fmi2SetBoolean,
    F::SetBoolean,
    Fmi2Boolean,
    set_booleans,
    |v: c_int| v != 0
);

/// fmi2SetString (NULL strings and invalid UTF-8 are errors).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2String,
) -> Fmi2Status {
    with_instance(
        c,
        F::SetString,
        || format!("fmi2SetString(nvr = {nvr})"),
        |inst| {
            // SAFETY: the FMI contract: `nvr` references and `nvr` values.
            let refs = unsafe { slice(vr, nvr) }.ok_or_else(|| null_arg(F::SetString, "vr"))?;
            // SAFETY: as above.
            let vals =
                unsafe { slice(value, nvr) }.ok_or_else(|| null_arg(F::SetString, "value"))?;
            let mut pairs = Vec::with_capacity(nvr);
            for (&r, &p) in refs.iter().zip(vals) {
                // SAFETY: each value is NULL or a NUL-terminated string.
                let s = unsafe { text(p) }.ok_or_else(|| CosimError::InvalidValue {
                    name: format!("value reference {r}"),
                    value: "NULL or invalid UTF-8".into(),
                    reason: "a String value must be a UTF-8 C string".into(),
                })?;
                pairs.push((r, s));
            }
            inst.sim.set_strings(&pairs)?;
            Ok(Status::Ok)
        },
    )
}

/// fmi2GetFMUstate: a new state, or the host's existing one overwritten.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    with_instance(
        c,
        F::GetFMUstate,
        || "fmi2GetFMUstate()".into(),
        |inst| {
            if state.is_null() {
                return Err(null_arg(F::GetFMUstate, "FMUstate"));
            }
            let snap = inst.sim.get_fmu_state()?;
            // SAFETY: `state` is non-null and points to the host's fmi2FMUstate variable; a
            // non-null value there is a Box<Snapshot> from this FMU.
            unsafe {
                let old = *state as *mut Snapshot;
                if old.is_null() {
                    *state = Box::into_raw(Box::new(snap)) as Fmi2FmuState;
                } else {
                    *old = snap;
                }
            }
            Ok(Status::Ok)
        },
    )
}

/// fmi2SetFMUstate.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Fmi2Component, state: Fmi2FmuState) -> Fmi2Status {
    with_instance(
        c,
        F::SetFMUstate,
        || "fmi2SetFMUstate()".into(),
        |inst| {
            if state.is_null() {
                return Err(null_arg(F::SetFMUstate, "FMUstate"));
            }
            // SAFETY: a non-null FMUstate is a Box<Snapshot> made by this FMU, not yet freed.
            let snap = unsafe { &*(state as *const Snapshot) };
            inst.sim.set_fmu_state(snap)?;
            Ok(Status::Ok)
        },
    )
}

/// fmi2FreeFMUstate: frees the state and sets it to NULL (NULL is a no-op).
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: Fmi2Component,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    with_instance(
        c,
        F::FreeFMUstate,
        || "fmi2FreeFMUstate()".into(),
        |inst| {
            inst.sim.check_call(F::FreeFMUstate)?;
            if state.is_null() {
                return Ok(Status::Ok);
            }
            // SAFETY: `state` points to the host's variable; a non-null value is a
            // Box<Snapshot> of this FMU, freed once here and replaced by NULL.
            unsafe {
                let p = *state as *mut Snapshot;
                if !p.is_null() {
                    if inst
                        .serialized
                        .as_ref()
                        .is_some_and(|(k, _)| *k == p as usize)
                    {
                        inst.serialized = None;
                    }
                    drop(Box::from_raw(p));
                    *state = std::ptr::null_mut();
                }
            }
            Ok(Status::Ok)
        },
    )
}

fn serialized(inst: &mut Instance, f: F, state: Fmi2FmuState) -> Result<&[u8], CosimError> {
    if state.is_null() {
        return Err(null_arg(f, "FMUstate"));
    }
    let key = state as usize;
    if inst.serialized.as_ref().is_none_or(|(k, _)| *k != key) {
        // SAFETY: a non-null FMUstate is a Box<Snapshot> of this FMU, not yet freed.
        let snap = unsafe { &*(state as *const Snapshot) };
        let bytes = inst.sim.serialize_fmu_state(f, snap)?;
        inst.serialized = Some((key, bytes));
    } else {
        inst.sim.check_call(f)?;
    }
    Ok(&inst.serialized.as_ref().expect("set above").1)
}

/// fmi2SerializedFMUstateSize.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: Fmi2Component,
    state: Fmi2FmuState,
    size: *mut usize,
) -> Fmi2Status {
    with_instance(
        c,
        F::SerializedFMUstateSize,
        || "fmi2SerializedFMUstateSize()".into(),
        |inst| {
            if size.is_null() {
                return Err(null_arg(F::SerializedFMUstateSize, "size"));
            }
            // The bytes are kept for the fmi2SerializeFMUstate call that follows.
            inst.serialized = None;
            let n = serialized(inst, F::SerializedFMUstateSize, state)?.len();
            // SAFETY: `size` is non-null and points to the host's size_t.
            unsafe { *size = n };
            Ok(Status::Ok)
        },
    )
}

/// fmi2SerializeFMUstate: `size` must be at least fmi2SerializedFMUstateSize.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: Fmi2Component,
    state: Fmi2FmuState,
    bytes: *mut c_char,
    size: usize,
) -> Fmi2Status {
    with_instance(
        c,
        F::SerializeFMUstate,
        || format!("fmi2SerializeFMUstate(size = {size})"),
        |inst| {
            let data = serialized(inst, F::SerializeFMUstate, state)?;
            if size < data.len() {
                return Err(CosimError::Snapshot(format!(
                    "buffer of {size} bytes for a serialized state of {} bytes",
                    data.len()
                )));
            }
            // SAFETY: the host provides `size` ≥ data.len() writable bytes at `bytes`.
            let out = unsafe { slice_mut(bytes as *mut u8, data.len()) }
                .ok_or_else(|| null_arg(F::SerializeFMUstate, "serializedState"))?;
            out.copy_from_slice(data);
            Ok(Status::Ok)
        },
    )
}

/// fmi2DeSerializeFMUstate: a truncated or foreign blob is an error.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: Fmi2Component,
    bytes: *const c_char,
    size: usize,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    with_instance(
        c,
        F::DeSerializeFMUstate,
        || format!("fmi2DeSerializeFMUstate(size = {size})"),
        |inst| {
            if state.is_null() {
                return Err(null_arg(F::DeSerializeFMUstate, "FMUstate"));
            }
            // SAFETY: the host provides `size` readable bytes.
            let data = unsafe { slice(bytes as *const u8, size) }
                .ok_or_else(|| null_arg(F::DeSerializeFMUstate, "serializedState"))?;
            let snap = inst.sim.deserialize_fmu_state(data)?;
            // SAFETY: `state` points to the host's fmi2FMUstate variable; a non-null value
            // there is a Box<Snapshot> of this FMU, overwritten in place.
            unsafe {
                let old = *state as *mut Snapshot;
                if old.is_null() {
                    *state = Box::into_raw(Box::new(snap)) as Fmi2FmuState;
                } else {
                    *old = snap;
                }
            }
            Ok(Status::Ok)
        },
    )
}

/// fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative = false).
#[no_mangle]
pub extern "C" fn fmi2GetDirectionalDerivative(
    c: Fmi2Component,
    _unknown: *const Fmi2ValueReference,
    _n_unknown: usize,
    _known: *const Fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const f64,
    _dv_unknown: *mut f64,
) -> Fmi2Status {
    with_instance(
        c,
        F::GetDirectionalDerivative,
        || "fmi2GetDirectionalDerivative()".into(),
        |inst| {
            inst.sim.unsupported(
                F::GetDirectionalDerivative,
                "providesDirectionalDerivative is false",
            )?;
            Ok(Status::Ok)
        },
    )
}

/// fmi2SetRealInputDerivatives: not provided (canInterpolateInputs = false).
#[no_mangle]
pub extern "C" fn fmi2SetRealInputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const c_int,
    _value: *const f64,
) -> Fmi2Status {
    with_instance(
        c,
        F::SetRealInputDerivatives,
        || "fmi2SetRealInputDerivatives()".into(),
        |inst| {
            inst.sim.unsupported(
                F::SetRealInputDerivatives,
                "canInterpolateInputs is false: inputs are held over the step",
            )?;
            Ok(Status::Ok)
        },
    )
}

/// fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder = 0).
#[no_mangle]
pub extern "C" fn fmi2GetRealOutputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const c_int,
    _value: *mut f64,
) -> Fmi2Status {
    with_instance(
        c,
        F::GetRealOutputDerivatives,
        || "fmi2GetRealOutputDerivatives()".into(),
        |inst| {
            inst.sim
                .unsupported(F::GetRealOutputDerivatives, "maxOutputDerivativeOrder is 0")?;
            Ok(Status::Ok)
        },
    )
}

/// fmi2DoStep: Discard on a solver failure (then fmi2GetBooleanStatus(fmi2Terminated) is
/// true and fmi2GetRealStatus(fmi2LastSuccessfulTime) the start of the failed step).
#[no_mangle]
pub extern "C" fn fmi2DoStep(
    c: Fmi2Component,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior: Fmi2Boolean,
) -> Fmi2Status {
    with_instance(
        c,
        F::DoStep,
        || {
            format!("fmi2DoStep(currentCommunicationPoint = {current_communication_point}, communicationStepSize = {communication_step_size})")
        },
        |inst| {
            inst.sim
                .do_step(current_communication_point, communication_step_size)?;
            Ok(Status::Ok)
        },
    )
}

/// fmi2CancelStep: only legal during an asynchronous step, which this FMU never runs.
#[no_mangle]
pub extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
    with_instance(
        c,
        F::CancelStep,
        || "fmi2CancelStep()".into(),
        |inst| {
            inst.sim
                .unsupported(F::CancelStep, "canRunAsynchronuously is false")?;
            Ok(Status::Ok)
        },
    )
}

fn status_query(
    c: Fmi2Component,
    f: F,
    kind: c_int,
    body: impl FnOnce(&mut Instance) -> Option<()>,
) -> Fmi2Status {
    // A kind that is not available is fmi2Discard (not an error, the state is kept).
    with_instance(
        c,
        f,
        || format!("{f}(kind = {kind})"),
        |inst| {
            inst.sim.check_call(f)?;
            Ok(match body(inst) {
                Some(()) => Status::Ok,
                None => Status::Discard,
            })
        },
    )
}

/// fmi2GetStatus: fmi2DoStepStatus is fmi2OK in stepComplete (steps are synchronous);
/// other kinds are not available (fmi2Discard).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Status,
) -> Fmi2Status {
    if value.is_null() {
        return ERROR;
    }
    status_query(c, F::GetStatus, kind, |_| {
        (kind == FMI2_DO_STEP_STATUS).then(|| {
            // SAFETY: non-null pointer to the host's fmi2Status.
            unsafe { *value = OK };
        })
    })
}

/// fmi2GetRealStatus: fmi2LastSuccessfulTime.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: Fmi2Component,
    kind: c_int,
    value: *mut f64,
) -> Fmi2Status {
    if value.is_null() {
        return ERROR;
    }
    status_query(c, F::GetRealStatus, kind, |inst| {
        (kind == FMI2_LAST_SUCCESSFUL_TIME).then(|| {
            // SAFETY: non-null pointer to the host's fmi2Real.
            unsafe { *value = inst.sim.last_successful_time() };
        })
    })
}

/// fmi2GetIntegerStatus: no integer status kinds (fmi2Discard).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: Fmi2Component,
    kind: c_int,
    value: *mut c_int,
) -> Fmi2Status {
    if value.is_null() {
        return ERROR;
    }
    status_query(c, F::GetIntegerStatus, kind, |_| None)
}

/// fmi2GetBooleanStatus: fmi2Terminated (true after a solver failure).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    if value.is_null() {
        return ERROR;
    }
    status_query(c, F::GetBooleanStatus, kind, |inst| {
        (kind == FMI2_TERMINATED).then(|| {
            // SAFETY: non-null pointer to the host's fmi2Boolean.
            unsafe { *value = inst.sim.terminate_requested() as c_int };
        })
    })
}

/// fmi2GetStringStatus: fmi2PendingStatus is not available (no asynchronous steps).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2String,
) -> Fmi2Status {
    if value.is_null() {
        return ERROR;
    }
    status_query(c, F::GetStringStatus, kind, |_| None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_are_printf_safe() {
        assert_eq!(
            format_safe("100 % of %s\0x").to_str().unwrap(),
            "100 %% of %%sx"
        );
    }

    #[test]
    fn categories_filter_all_but_errors() {
        let l = Logger {
            callback: None,
            env: std::ptr::null_mut(),
            name: CString::new("n").unwrap(),
            enabled: LOG_CATEGORIES
                .iter()
                .map(|c| c.name == "logEvents")
                .collect(),
            captured: Default::default(),
        };
        assert!(l.enabled("logEvents"));
        assert!(!l.enabled("logCalls"));
        assert!(!l.enabled("noSuchCategory"));
    }

    /// fmi2Instantiate's guard: a panicking body gives the message to log (and NULL to the
    /// host), a normal one its component.
    #[test]
    fn a_panic_in_instantiate_is_a_logged_null() {
        let e = instantiate_guard(|| panic!("no {}", "memory")).unwrap_err();
        assert_eq!(e, "fmi2Instantiate: internal error (panic): no memory");
        let mut x = 0u8;
        let p = &mut x as *mut u8 as Fmi2Component;
        assert_eq!(instantiate_guard(|| p), Ok(p));
    }

    /// An instance as fmi2Instantiate makes it (no resources: the embedded head), with no
    /// host logger and every category off; the messages are read from `captured`.
    fn instance() -> Fmi2Component {
        let inst = Box::new(Instance {
            sim: HeadSimulation::new("panicky", None),
            logger: Logger {
                callback: None,
                env: std::ptr::null_mut(),
                name: CString::new("panicky").unwrap(),
                enabled: vec![false; LOG_CATEGORIES.len()],
                captured: Default::default(),
            },
            strings: Vec::new(),
            serialized: None,
        });
        Box::into_raw(inst) as Fmi2Component
    }

    /// The instance behind `c`.
    ///
    /// # Safety
    /// `c` from [`instance`], not yet freed, not used elsewhere during the borrow.
    unsafe fn inner<'a>(c: Fmi2Component) -> &'a mut Instance {
        // SAFETY: the caller's contract.
        unsafe { &mut *(c as *mut Instance) }
    }

    /// A panic inside the entry guard every fmi2 function uses becomes fmi2Fatal with a
    /// logged message (always passed: Fatal is not filtered), the instance goes to Fatal
    /// and stays there: every later call (a step, a getter, Reset, SetFMUstate) is refused
    /// with fmi2Error "illegal call sequence" and only fmi2FreeInstance works. The test
    /// process itself is not aborted (it goes on to the checks).
    #[test]
    fn a_panic_in_an_entry_is_fatal_logged_and_final() {
        let c = instance();
        // Real entries first, to show the instance works before the panic.
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        let vr = [headmodel::cosim::vr::ELEMENT_SIZE];
        let mut h = [0.0];
        // SAFETY: one reference, one value.
        assert_eq!(
            unsafe { fmi2GetReal(c, vr.as_ptr(), 1, h.as_mut_ptr()) },
            OK
        );
        assert_eq!(h[0], 0.006);
        // The guard with a panicking body (a String payload, as panic! with arguments).
        let mut ran = false;
        let status = with_instance(
            c,
            F::DoStep,
            || "trace".into(),
            |inst| {
                ran = true;
                assert_eq!(
                    inst.sim.state(),
                    headmodel::cosim::FmiState::InitializationMode
                );
                panic!("forced panic number {}", 7)
            },
        );
        assert!(ran);
        assert_eq!(status, FATAL);
        // SAFETY: `c` is live and not borrowed elsewhere.
        let inst = unsafe { inner(c) };
        assert_eq!(inst.sim.state(), headmodel::cosim::FmiState::Fatal);
        {
            let log = inst.logger.captured.borrow();
            assert_eq!(log.len(), 1, "{log:?}");
            assert_eq!(log[0].0, Status::Fatal);
            assert_eq!(log[0].1, "logStatusFatal");
            assert_eq!(
                log[0].2,
                "fmi2DoStep: internal error (panic): forced panic number 7"
            );
        }
        // A &str payload too, from a second panic through the guard of another function.
        assert_eq!(
            with_instance(c, F::GetReal, String::new, |_| panic!("static text")),
            FATAL
        );
        assert_eq!(
            inst.logger.captured.borrow().last().unwrap().2,
            "fmi2GetReal: internal error (panic): static text"
        );
        // Fatal is final: each of these is refused and leaves the instance Fatal.
        let mut state: Fmi2FmuState = std::ptr::null_mut();
        let refused = [
            fmi2DoStep(c, 0.0, 1e-4, 1),
            // SAFETY: as above.
            unsafe { fmi2GetReal(c, vr.as_ptr(), 1, h.as_mut_ptr()) },
            fmi2Reset(c),
            // SAFETY: a valid pointer to a null state.
            unsafe { fmi2GetFMUstate(c, &mut state) },
            fmi2Terminate(c),
            fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
        ];
        assert_eq!(refused, [ERROR; 6]);
        assert!(state.is_null());
        // SAFETY: as above.
        let inst = unsafe { inner(c) };
        assert_eq!(inst.sim.state(), headmodel::cosim::FmiState::Fatal);
        let log = inst.logger.captured.borrow();
        assert_eq!(log.len(), 2 + refused.len());
        for (s, cat, m) in &log[2..] {
            assert_eq!((*s, cat.as_str()), (Status::Error, "logStatusError"));
            assert!(m.contains("illegal call sequence"), "{m}");
            assert!(m.contains("Fatal"), "{m}");
        }
        drop(log);
        // SAFETY: `c` came from Box::into_raw and is freed once.
        unsafe { fmi2FreeInstance(c) };
    }
}
