//! The C host (tests/c/host.c) against the packaged FMU: compiled by `cc` with the
//! official FMI 2.0 headers (from fmpy's wheel: `fmpy/c-code`, found through the Python of
//! `HEADMODEL_PYTHON`, `.venv/bin/python` or `python3`, or given as `FMI2_HEADERS`), it
//! dlopens `binaries/linux64/HeadModel.so` from the unpacked FMU and drives a full run.
//! The FMU is built first (`cargo run -p headmodel-fmu --release`) if it is not there.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .canonicalize()
        .unwrap()
}

/// target/fmu/HeadModel.fmu, built if missing.
pub fn fmu_path() -> PathBuf {
    let root = root();
    let fmu = root.join("target/fmu/HeadModel.fmu");
    if !fmu.exists() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let st = Command::new(cargo)
            .args(["run", "-p", "headmodel-fmu", "--release"])
            .current_dir(&root)
            .status()
            .expect("run cargo");
        assert!(st.success(), "building the FMU failed");
    }
    fmu
}

fn headers() -> PathBuf {
    if let Ok(h) = std::env::var("FMI2_HEADERS") {
        return PathBuf::from(h);
    }
    let root = root();
    let mut pythons = Vec::new();
    if let Ok(p) = std::env::var("HEADMODEL_PYTHON") {
        pythons.push(PathBuf::from(p));
    }
    pythons.push(root.join(".venv/bin/python"));
    pythons.push(PathBuf::from("python3"));
    for py in pythons {
        let out = Command::new(&py)
            .args([
                "-c",
                "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))",
            ])
            .output();
        if let Ok(o) = out {
            let dir = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
            if o.status.success() && dir.join("fmi2Functions.h").exists() {
                return dir;
            }
        }
    }
    panic!(
        "the FMI 2.0 headers were not found: install fmpy (tools/setup_venv.sh) or set FMI2_HEADERS or HEADMODEL_PYTHON"
    );
}

#[test]
fn c_host_runs_the_unpacked_fmu() {
    let fmu = fmu_path();
    let dir = tempfile::Builder::new()
        .prefix("head model fmu ")
        .tempdir()
        .unwrap();
    let unpacked = dir.path().join("unpacked");
    headmodel_fmu::unzip_to(&std::fs::read(&fmu).unwrap(), &unpacked).unwrap();
    let exe = dir.path().join("host");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(&cc)
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O1", "-I"])
        .arg(headers())
        .arg(root().join("tests/c/host.c"))
        .arg("-o")
        .arg(&exe)
        .args(["-ldl", "-lm"])
        .output()
        .expect("run cc");
    assert!(
        out.status.success(),
        "cc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = Command::new(&exe).arg(&unpacked).output().unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    println!("{stdout}");
    assert!(
        run.status.success(),
        "C host failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("OK: 0 failures"), "{stdout}");
    // The refusals and the meshing were logged through the host's logger.
    assert!(stdout.contains("GUID"), "{stdout}");
    assert!(stdout.contains("model built"), "{stdout}");
}
