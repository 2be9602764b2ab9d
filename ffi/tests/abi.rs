//! The C ABI called from Rust: refusals of fmi2Instantiate, null arguments, the resource
//! URI forms against the repository's resources folder, and two instances in parallel
//! threads giving identical results.

use std::ffi::{c_char, CString};
use std::ptr::{null, null_mut};

use headmodel::cosim::{instantiation_token, vr};
use HeadModel::*;

const OK: i32 = 0;
const ERROR: i32 = 3;

fn callbacks() -> Fmi2CallbackFunctions {
    Fmi2CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: null_mut(),
    }
}

fn instantiate(
    name: &str,
    guid: &str,
    uri: Option<&str>,
    cb: &Fmi2CallbackFunctions,
) -> Fmi2Component {
    let name = CString::new(name).unwrap();
    let guid = CString::new(guid).unwrap();
    let uri = uri.map(|u| CString::new(u).unwrap());
    let up: *const c_char = uri.as_ref().map_or(null(), |u| u.as_ptr());
    // SAFETY: valid C strings and callbacks that outlive the call (and, for a returned
    // instance, its use in the test).
    unsafe { fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), up, cb, 0, 0) }
}

fn resources_uri(form: &str) -> String {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../resources")
        .canonicalize()
        .unwrap();
    let d = dir.display().to_string().replace(' ', "%20");
    format!("{form}{d}/")
}

#[test]
fn refusals_and_null_arguments() {
    let cb = callbacks();
    let token = instantiation_token();
    assert!(instantiate("x", "{0}", None, &cb).is_null());
    assert!(instantiate("", &token, None, &cb).is_null());
    assert!(instantiate("x", &token, Some("http://host/r"), &cb).is_null());
    // SAFETY: a null callback struct is refused, not dereferenced.
    let c = unsafe { fmi2Instantiate(c"x".as_ptr(), 1, c"g".as_ptr(), null(), null(), 0, 0) };
    assert!(c.is_null());
    // SAFETY: NULL is legal for FreeInstance.
    unsafe { fmi2FreeInstance(null_mut()) };
    assert_eq!(fmi2DoStep(null_mut(), 0.0, 1e-4, 1), ERROR);
    let c = instantiate("x", &token, None, &cb);
    assert!(!c.is_null());
    let r = [vr::ELEMENT_SIZE];
    // SAFETY: null value array with nvr = 1 must be refused; nvr = 0 with nulls is OK.
    unsafe {
        assert_eq!(fmi2SetReal(c, r.as_ptr(), 1, null()), ERROR);
        // The refusal put the instance into Error: setters are illegal until a reset.
        assert_eq!(fmi2SetReal(c, null(), 0, null()), ERROR);
        assert_eq!(fmi2Reset(c), OK);
        assert_eq!(fmi2SetReal(c, null(), 0, null()), OK);
    }
    assert_eq!(fmi2Reset(c), OK);
    // SAFETY: valid arrays; getters are illegal before initialisation mode.
    let mut v = [0.0];
    unsafe { assert_eq!(fmi2GetReal(c, r.as_ptr(), 1, v.as_mut_ptr()), ERROR) };
    assert_eq!(fmi2Reset(c), OK);
    assert_eq!(fmi2EnterInitializationMode(c), OK);
    // SAFETY: as above.
    unsafe { assert_eq!(fmi2GetReal(c, r.as_ptr(), 1, v.as_mut_ptr()), OK) };
    assert_eq!(v[0], 0.006);
    // SAFETY: the instance from fmi2Instantiate, freed once.
    unsafe { fmi2FreeInstance(c) };
}

fn run(uri: Option<String>, threads: i32) -> Vec<f64> {
    let cb = callbacks();
    let c = instantiate("t", &instantiation_token(), uri.as_deref(), &cb);
    assert!(!c.is_null(), "{uri:?}");
    let (rh, rt) = ([vr::ELEMENT_SIZE], [vr::THREADS]);
    // SAFETY: arrays of the given lengths on a live instance.
    unsafe {
        assert_eq!(fmi2SetReal(c, rh.as_ptr(), 1, [0.012].as_ptr()), OK);
        assert_eq!(fmi2SetInteger(c, rt.as_ptr(), 1, [threads].as_ptr()), OK);
    }
    assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
    assert_eq!(fmi2EnterInitializationMode(c), OK);
    assert_eq!(fmi2ExitInitializationMode(c), OK, "{uri:?}");
    let outs = [
        vr::HEAD_VELOCITY[2],
        vr::IMPACT_VELOCITY[2],
        vr::MAX_BRAIN_PRESSURE,
        vr::PEAK_MPS,
    ];
    let mut y = vec![0.0; 4];
    for k in 0..5 {
        // SAFETY: as above.
        unsafe {
            assert_eq!(
                fmi2SetReal(c, [vr::FORCE[2]].as_ptr(), 1, [-2000.0].as_ptr()),
                OK
            );
            assert_eq!(fmi2DoStep(c, k as f64 * 1e-4, 1e-4, 1), OK);
            assert_eq!(fmi2GetReal(c, outs.as_ptr(), 4, y.as_mut_ptr()), OK);
        }
    }
    assert_eq!(fmi2Terminate(c), OK);
    // SAFETY: freed once.
    unsafe { fmi2FreeInstance(c) };
    y
}

#[test]
fn resource_forms_and_parallel_instances_agree() {
    let a = std::thread::spawn(|| run(Some(resources_uri("file://")), 1));
    let b = std::thread::spawn(|| run(Some(resources_uri("file://localhost")), 2));
    let (a, b) = (a.join().unwrap(), b.join().unwrap());
    assert_eq!(a, b);
    assert!(a[0] < 0.0 && a[1] < a[0], "{a:?}");
    // A missing resources folder: exit of initialisation fails naming the path.
    let cb = callbacks();
    let c = instantiate(
        "m",
        &instantiation_token(),
        Some("file:/nonexistent/res"),
        &cb,
    );
    assert!(!c.is_null());
    assert_eq!(fmi2EnterInitializationMode(c), OK);
    assert_eq!(fmi2ExitInitializationMode(c), ERROR);
    // SAFETY: freed once.
    unsafe { fmi2FreeInstance(c) };
}
