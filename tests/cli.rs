//! The `headmodel` command line: the main job's output and its error paths.

use std::process::Command;

fn headmodel() -> Command {
    Command::new(env!("CARGO_BIN_EXE_headmodel"))
}

#[test]
fn inspect_default_head_prints_the_report_and_writes_the_montage() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("sub/montage.png");
    let out = headmodel()
        .args(["inspect", "--png"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "cerebrum_grey_matter",
        "head length",
        "head circumference",
        "brain volume",
        "intracranial volume",
        "head mass",
    ] {
        assert!(text.contains(needle), "missing {needle} in\n{text}");
    }
    assert!(
        !text.contains("no density"),
        "every structure needs a density:\n{text}"
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
}

#[test]
fn inspect_names_a_missing_or_corrupt_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.nii.gz");
    let out = headmodel()
        .arg("inspect")
        .arg("--labels")
        .arg(&missing)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("nope.nii.gz"), "{err}");
    let corrupt = dir.path().join("bad.nii");
    std::fs::write(&corrupt, b"this is not a NIfTI file").unwrap();
    let out = headmodel()
        .arg("inspect")
        .arg("--labels")
        .arg(&corrupt)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.nii") && err.contains("NIfTI"), "{err}");
}

#[test]
fn build_head_names_the_missing_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = headmodel()
        .arg("build-head")
        .arg("--inputs")
        .arg(dir.path())
        .arg("--out")
        .arg(dir.path().join("h.nii.gz"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("mni_t1.nii.gz") && err.contains("export_inputs.py"),
        "{err}"
    );
    let bad = headmodel()
        .args(["build-head", "--scale", "1,2"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("three comma-separated"));
}
