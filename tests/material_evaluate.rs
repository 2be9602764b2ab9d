//! The `headmodel material` evaluation tool (issue 4): CSV with units and a PNG plot.

use headmodel::material::evaluate::{parse_range, parse_rate, run_cli, MaterialArgs, TestKind};

fn args(
    name: &str,
    test: TestKind,
    range: Option<&str>,
    rate: Option<&str>,
    out: &std::path::Path,
) -> MaterialArgs {
    MaterialArgs {
        name: name.into(),
        test,
        range: range.map(Into::into),
        rate: rate.map(Into::into),
        points: 41,
        out: out.to_path_buf(),
        library: None,
        amplitude: 0.05,
    }
}

fn read_csv(p: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("# "));
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn brain_grey_uniaxial_curve_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_cli(&args(
        "brain_grey",
        TestKind::Uniaxial,
        Some("0.7:1.3"),
        None,
        dir.path(),
    ))
    .unwrap();
    let (header, rows) = read_csv(&r.csv);
    assert_eq!(header[1], "stretch [-]");
    assert_eq!(header[2], "nominal_stress [Pa]");
    assert_eq!(rows.len(), 83);
    assert!((rows[0][1] - 0.7).abs() < 1e-12 && (rows[82][1] - 1.3).abs() < 1e-12);
    // Close to the incompressible closed form (K/μ ≈ 24 000 here).
    for row in &rows {
        let l: f64 = row[1];
        let p: f64 = [(77.27e3, 5.67), (12.47e3, 4.56)]
            .iter()
            .map(|&(m, a): &(f64, f64)| 2.0 * m / a * (l.powf(a - 1.0) - l.powf(-a / 2.0 - 1.0)))
            .sum();
        assert!(
            (row[2] - p).abs() < 1e-3 * p.abs().max(1e3),
            "λ {l}: {} vs {p}",
            row[2]
        );
    }
    let png = std::fs::read(&r.png).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(png.len() > 10_000);
}

#[test]
fn relaxation_curve_follows_g_r() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_cli(&args(
        "brain_white",
        TestKind::Relaxation,
        Some("1e-5:100"),
        None,
        dir.path(),
    ))
    .unwrap();
    let (header, rows) = read_csv(&r.csv);
    assert_eq!(header[2], "normalised_stress [-]");
    for row in rows {
        assert!((row[2] - row[3]).abs() < 1e-12, "{row:?}");
    }
    assert!(r.png.exists());
}

#[test]
fn rate_dependent_and_other_tests() {
    let dir = tempfile::tempdir().unwrap();
    // A slow uniaxial test relaxes: the stress is below the instantaneous one.
    let fast = run_cli(&args(
        "brain_grey",
        TestKind::Uniaxial,
        Some("1.0:1.2"),
        None,
        dir.path(),
    ))
    .unwrap();
    let slow = run_cli(&args(
        "brain_grey",
        TestKind::Uniaxial,
        Some("1.0:1.2"),
        Some("0.1/s"),
        dir.path(),
    ))
    .unwrap();
    let pf = fast.curve.rows.last().unwrap()[2];
    let ps = slow.curve.rows.last().unwrap()[2];
    assert!(ps < 0.5 * pf && ps > 0.0, "{ps} vs {pf}");
    // Gas under a shear rate: σ12 = η γ̇.
    let g = run_cli(&args(
        "air",
        TestKind::Shear,
        Some("0:0.1"),
        Some("100"),
        dir.path(),
    ))
    .unwrap();
    for row in &g.curve.rows[1..] {
        assert!((row[2] - 1.78e-5 * 100.0).abs() < 1e-9, "{row:?}");
    }
    // Volumetric: p = −K (J − 1) J-ish for the neo-Hookean CSF, K = 2/D1.
    let v = run_cli(&args(
        "csf",
        TestKind::Volumetric,
        Some("0.999:1.001"),
        None,
        dir.path(),
    ))
    .unwrap();
    for row in &v.curve.rows {
        let j = row[1];
        assert!((row[2] + 2.0 / 9.13e-10 * (j - 1.0)).abs() < 1e-6 * 2.0 / 9.13e-10 * 1e-3);
    }
    // Membranes and TI run; bad requests are errors.
    run_cli(&args(
        "membrane",
        TestKind::Uniaxial,
        Some("0.95:1.05"),
        None,
        dir.path(),
    ))
    .unwrap();
    run_cli(&args(
        "bridging_vein",
        TestKind::Uniaxial,
        Some("0.9:1.2"),
        None,
        dir.path(),
    ))
    .unwrap();
    run_cli(&args(
        "skull_table",
        TestKind::Uniaxial,
        Some("0.99:1.01"),
        None,
        dir.path(),
    ))
    .unwrap();
    assert!(run_cli(&args(
        "membrane",
        TestKind::Relaxation,
        None,
        None,
        dir.path()
    ))
    .is_err());
    assert!(run_cli(&args("csf", TestKind::Relaxation, None, None, dir.path())).is_err());
    assert!(run_cli(&args("nope", TestKind::Shear, None, None, dir.path())).is_err());
    assert!(run_cli(&args("air", TestKind::Uniaxial, None, None, dir.path())).is_err());
    assert!(run_cli(&args(
        "csf",
        TestKind::Uniaxial,
        Some("-1:2"),
        None,
        dir.path()
    ))
    .is_err());
}

#[test]
fn argument_parsing() {
    assert_eq!(parse_range("0.7:1.3").unwrap(), (0.7, 1.3));
    assert!(parse_range("1.3:0.7").is_err());
    assert!(parse_range("abc").is_err());
    assert_eq!(parse_rate("10").unwrap(), 10.0);
    assert_eq!(parse_rate("10/s").unwrap(), 10.0);
    assert_eq!(parse_rate("2.5 1/s").unwrap(), 2.5);
    assert_eq!(parse_rate("0.1/s").unwrap(), 0.1);
    assert!(parse_rate("-1").is_err());
}
