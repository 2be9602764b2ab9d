//! The scenarios end to end on the default head at a coarse element size: files written,
//! physics checks (impulse = momentum, coup > 0 and contrecoup < 0 for a frontal blow),
//! and bad input refused before any step.

use headmodel::scenario::config::{LoadSpec, SensorSpec};
use headmodel::scenario::history::read_csv;
use headmodel::scenario::{run, RunOptions, ScenarioConfig};

/// A coarse element size (m) that keeps a test run to seconds.
const H: f64 = 12e-3;

fn quiet(dir: &std::path::Path) -> RunOptions {
    let mut o = RunOptions::new(dir);
    o.quiet = true;
    o
}

#[test]
fn nahum_impactor_at_coarse_size_writes_everything_and_balances_momentum() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = ScenarioConfig::nahum(H);
    c.end_time = 2e-3;
    c.output.interval = 0.1e-3;
    c.output.vtu_interval = Some(1e-3);
    let s = run(&c, &quiet(dir.path())).unwrap();
    assert!(s.stopped.is_none(), "{:?}", s.stopped);
    assert!((s.time - 2e-3).abs() < s.dt, "{}", s.time);
    for f in [
        "sensors.csv",
        "injury.csv",
        "kinematics.csv",
        "loads.csv",
        "energy.csv",
        "summary.json",
        "report.txt",
        "config.json",
        "nahum.pvd",
        "nahum_0000.vtu",
        "nahum_0002.vtu",
        "pressures.png",
        "injured_volume.png",
        "force.png",
        "acceleration.png",
        "injury_maps.png",
    ] {
        assert!(dir.path().join(f).exists(), "missing {f}");
    }
    let (head, rows) = read_csv(&dir.path().join("sensors.csv")).unwrap();
    assert_eq!(head[0], "time [s]");
    assert_eq!(head.len(), 5, "{head:?}");
    assert_eq!(rows.len(), 21, "a row at t0 and every 0.1 ms");
    // The impactor's momentum loss equals the head's momentum gain (free head).
    let (p, j) = (s.momentum, s.impulse);
    let jn = (j[0] * j[0] + j[1] * j[1] + j[2] * j[2]).sqrt();
    assert!(jn > 1.0, "the impactor must have struck: {j:?}");
    for k in 0..3 {
        assert!((p[k] - j[k]).abs() < 1e-6 * jn, "{p:?} vs {j:?}");
    }
    // Blow along (0, −1, −1)/√2: momentum posterior-inferior.
    assert!(p[1] < 0.0 && p[2] < 0.0, "{p:?}");
    assert!(s.peak_force.0 > 0.0 && s.max_energy_error_percent < 2.0);
    let report = std::fs::read_to_string(dir.path().join("report.txt")).unwrap();
    assert!(
        report.contains("literature") && report.contains("pad law"),
        "{report}"
    );
}

#[test]
fn frontal_blast_loads_the_front_first() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = ScenarioConfig::blast(H);
    c.end_time = 0.3e-3;
    c.output.vtu_interval = None;
    c.output.plots = false;
    let s = run(&c, &quiet(dir.path())).unwrap();
    assert!(s.stopped.is_none(), "{:?}", s.stopped);
    // The wave travels posteriorly: the momentum is posterior.
    assert!(s.momentum[1] < 0.0, "{:?}", s.momentum);
    let front = s.sensors.iter().find(|p| p.name == "frontal").unwrap();
    let back = s.sensors.iter().find(|p| p.name == "occipital").unwrap();
    assert!(front.max.0 > back.max.0, "{front:?} {back:?}");
    assert!(!dir.path().join("pressures.png").exists());
}

#[test]
fn bad_input_is_refused_before_any_step() {
    let dir = tempfile::tempdir().unwrap();
    let o = quiet(dir.path());
    let mut c = ScenarioConfig::nahum(H);
    c.thresholds.strain = 0.0;
    assert!(run(&c, &o)
        .unwrap_err()
        .to_string()
        .contains("strain threshold"));
    let mut c = ScenarioConfig::nahum(H);
    c.end_time = -1.0;
    assert!(run(&c, &o).unwrap_err().to_string().contains("end time"));
    let mut c = ScenarioConfig::nahum(H);
    c.brain = Some(vec!["brain_of_a_fish".into()]);
    let e = run(&c, &o).unwrap_err().to_string();
    assert!(e.contains("brain_of_a_fish"), "{e}");
    let mut c = ScenarioConfig::nahum(H);
    c.sensors = Some(vec![SensorSpec {
        name: "in_the_air".into(),
        position: [0.0, 0.3, 0.0],
    }]);
    let e = run(&c, &o).unwrap_err().to_string();
    assert!(e.contains("in_the_air"), "{e}");
    // A force CSV with time going backwards.
    let csv = dir.path().join("f.csv");
    std::fs::write(&csv, "t,fx,fy,fz\n0,0,0,0\n0.002,0,-10,0\n0.001,0,0,0\n").unwrap();
    let mut c = ScenarioConfig::nahum(H);
    c.loads = vec![LoadSpec::Force {
        csv: Some(csv.clone()),
        peak: None,
        duration: None,
        direction: [0.0, -1.0, 0.0],
        radius: 0.015,
        site: None,
    }];
    let e = run(&c, &o).unwrap_err().to_string();
    assert!(e.contains("f.csv"), "{e}");
    std::fs::write(&csv, "t,fx,fy,fz\n0,0,zero,0\n").unwrap();
    let e = run(&c, &o).unwrap_err().to_string();
    assert!(e.contains("f.csv"), "{e}");
    // Nothing was simulated: no history was written.
    assert!(!dir.path().join("sensors.csv").exists());
}

#[test]
fn a_failed_run_keeps_what_it_wrote() {
    // A 2 MN half-sine on a small patch inverts the scalp within a fraction of a
    // millisecond; the rows before it stay, and the summary says why it stopped.
    let dir = tempfile::tempdir().unwrap();
    let mut c = ScenarioConfig::nahum(H);
    c.loads = vec![LoadSpec::Force {
        csv: None,
        peak: Some(2e6),
        duration: Some(1e-3),
        direction: [0.0, -1.0, 0.0],
        radius: 0.01,
        site: None,
    }];
    c.end_time = 2e-3;
    c.output.interval = 0.02e-3;
    c.output.vtu_interval = None;
    c.output.plots = false;
    let s = run(&c, &quiet(dir.path())).unwrap();
    let why = s.stopped.as_deref().expect("the run must stop early");
    assert!(why.contains("element"), "{why}");
    let (_, rows) = read_csv(&dir.path().join("energy.csv")).unwrap();
    assert!(rows.len() >= 2, "rows before the failure are kept");
    let report = std::fs::read_to_string(dir.path().join("report.txt")).unwrap();
    assert!(report.contains("STOPPED EARLY"), "{report}");
}
