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

/// A 10 mm cube as ASCII STL with corners at (0,0,0) and (10,10,10) mm.
fn cube_stl(path: &std::path::Path) {
    let v = |i: usize| {
        [
            (i & 1) as f64 * 10.0,
            ((i >> 1) & 1) as f64 * 10.0,
            ((i >> 2) & 1) as f64 * 10.0,
        ]
    };
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut s = String::from("solid cube\n");
    for q in quads {
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            s.push_str("facet normal 0 0 0\nouter loop\n");
            for i in t {
                let p = v(i);
                s.push_str(&format!("vertex {} {} {}\n", p[0], p[1], p[2]));
            }
            s.push_str("endloop\nendfacet\n");
        }
    }
    s.push_str("endsolid cube\n");
    std::fs::write(path, s).unwrap();
}

#[test]
fn paint_stl_places_a_cad_part_by_the_overwrite_rule() {
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("cube.stl");
    cube_stl(&stl);
    let out = dir.path().join("edited.nii.gz");
    // Centred on voxel centres around the MNI origin: exactly 10³ voxel centres inside.
    let run = |overwrite: &str| {
        headmodel()
            .args(["paint-stl", "--stl"])
            .arg(&stl)
            .args(["--translate-mm", "-4.5,-4.5,-4.5", "--structure", "40"])
            .args(["--overwrite", overwrite, "--out"])
            .arg(&out)
            .output()
            .unwrap()
    };
    let all = run("all");
    assert!(
        all.status.success(),
        "{}",
        String::from_utf8_lossy(&all.stderr)
    );
    let text = String::from_utf8_lossy(&all.stdout);
    assert!(text.contains("painted 1000 voxels"), "{text}");
    let lab = headmodel::image::read_labels(&out).unwrap();
    assert_eq!(lab.count(40), 1000);
    // The origin is brain: a background-only part paints nothing there.
    let bg = run("background");
    assert!(String::from_utf8_lossy(&bg.stdout).contains("painted 0 voxels"));
    let bad = run("sometimes");
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--overwrite \"sometimes\""));
}

#[test]
fn simulate_refuses_bad_flags_and_prints_a_config() {
    let out = headmodel()
        .args(["simulate", "nahum", "--end-time=-1ms"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--end-time"), "{err}");
    let out = headmodel()
        .args([
            "simulate",
            "blast",
            "--element-size",
            "8mm",
            "--print-config",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let cfg = headmodel::scenario::ScenarioConfig::from_json(&text, "stdout").unwrap();
    assert_eq!(cfg.mesh.element_size, 8e-3);
    assert_eq!(cfg.name, "blast");
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("case.json");
    std::fs::write(&bad, text.replace("\"end_time\"", "\"end_tim\"")).unwrap();
    let out = headmodel()
        .args(["simulate", "custom", "--config"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("case.json") && err.contains("end_tim"),
        "{err}"
    );
}
