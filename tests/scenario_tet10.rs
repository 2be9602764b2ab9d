//! The scenario runner on mixed tet4/tet10 meshes (`mesh.quadratic`, paper §2.2), on a
//! small synthetic layered ball (brain, CSF, skull, scalp) so that each run takes seconds:
//! the force patch, the blast and the impactor with quadratic elements; energy balance,
//! impulse = momentum; the VTU series' cells; a uniform dilatation read back by the
//! tracker, the sensors and the kinematics; quadratic against linear sensor pressures.

use std::path::{Path, PathBuf};

use headmodel::anatomy::StructureTable;
use headmodel::image::{axis_aligned_affine, write_labels, LabelVolume, Volume};
use headmodel::injury::Field;
use headmodel::mesh::{MeshMethod, MeshOptions, Solids};
use headmodel::scenario::config::{
    HeadSource, LoadSpec, OutputSpec, PadSpec, SensorSpec, ThresholdSpec,
};
use headmodel::scenario::{run, Case, RunOptions, RunSummary, ScenarioConfig};
use headmodel::solver::from_mesh::mixed_element_index;
use headmodel::solver::ElementKind;

const MM: f64 = 1e-3;
/// Voxels per side of the synthetic volume (1 mm voxels).
const N: usize = 44;
/// Element size of the tests, m.
const H: f64 = 6e-3;

/// Centre of the ball, m (the centre of voxel 21.5).
fn centre() -> [f64; 3] {
    [21.5 * MM; 3]
}

/// A layered ball of radius 20 mm: brain (cerebrum grey matter) r < 11 mm, CSF to 13 mm,
/// skull table to 16.5 mm, scalp (soft tissue) to 20 mm; written as NIfTI in `dir`.
fn ball_head(dir: &Path) -> PathBuf {
    layered_ball(
        dir,
        &[
            (11.0, "cerebrum_grey_matter"),
            (13.0, "csf"),
            (16.5, "skull_table"),
            (20.0, "soft_tissue"),
        ],
    )
}

/// A ball of concentric `layers` (outer radius in mm, structure key), centre
/// [`centre`], written as NIfTI in `dir`.
fn layered_ball(dir: &Path, layers: &[(f64, &str)]) -> PathBuf {
    let t = StructureTable::default_table();
    let layers: Vec<(f64, u8)> = layers.iter().map(|&(r, k)| (r, t.id(k).unwrap())).collect();
    let mut v: LabelVolume =
        Volume::new([N; 3], axis_aligned_affine([MM; 3], [0.0; 3]), 0u8).unwrap();
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                let r = [i, j, k]
                    .iter()
                    .map(|&x| (x as f64 - 21.5).powi(2))
                    .sum::<f64>()
                    .sqrt();
                if let Some(&(_, l)) = layers.iter().find(|(rl, _)| r < *rl) {
                    v.set(i, j, k, l);
                }
            }
        }
    }
    let p = dir.join(format!("ball{}.nii.gz", layers.len()));
    write_labels(&p, &v).unwrap();
    p
}

fn at(offset: [f64; 3]) -> [f64; 3] {
    let c = centre();
    [0, 1, 2].map(|k| c[k] + offset[k] * MM)
}

/// A case on the ball with `quadratic` structures and `loads`, sensors at the centre and
/// 7 mm anterior/posterior, no mass scaling, no plots.
fn config(labels: &Path, quadratic: &[&str], loads: Vec<LoadSpec>, end: f64) -> ScenarioConfig {
    let mut mesh = MeshOptions::with_element_size(H);
    mesh.method = MeshMethod::Tet;
    mesh.quadratic = quadratic.iter().map(|s| s.to_string()).collect();
    ScenarioConfig {
        name: "ball".into(),
        head: HeadSource::Files {
            labels: labels.to_path_buf(),
            compartments: None,
        },
        mesh,
        loads,
        end_time: end,
        mass_scaling_dt: None,
        mass_scaling_variable: true,
        tet10: Default::default(),
        sensors: Some(vec![
            SensorSpec {
                name: "centre".into(),
                position: at([0.0; 3]),
            },
            SensorSpec {
                name: "front".into(),
                position: at([0.0, 7.0, 0.0]),
            },
            SensorSpec {
                name: "back".into(),
                position: at([0.0, -7.0, 0.0]),
            },
        ]),
        brain: Some(vec!["cerebrum_grey_matter".into()]),
        thresholds: ThresholdSpec::default(),
        output: OutputSpec {
            interval: 0.02e-3,
            vtu_interval: None,
            plots: false,
        },
        threads: 1,
    }
}

/// A posterior half-sine push (along −y) of `peak` N lasting `duration` s on a 9 mm patch
/// at the front of the ball.
fn push(peak: f64, duration: f64) -> LoadSpec {
    LoadSpec::Force {
        csv: None,
        peak: Some(peak),
        duration: Some(duration),
        direction: [0.0, -1.0, 0.0],
        radius: 9e-3,
        site: None,
    }
}

fn quiet(dir: &Path) -> RunOptions {
    let mut o = RunOptions::new(dir);
    o.quiet = true;
    o
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn peak(s: &RunSummary, name: &str) -> (f64, f64) {
    let p = s.sensors.iter().find(|p| p.name == name).unwrap();
    (p.max.0, p.min.0)
}

/// Cells and points of a VTU frame: (points, cells) from its Piece header.
fn piece(path: &Path) -> (usize, usize) {
    let doc = std::fs::read_to_string(path).unwrap();
    let num = |key: &str| -> usize {
        let at = doc.find(key).unwrap() + key.len() + 2;
        doc[at..at + doc[at..].find('"').unwrap()].parse().unwrap()
    };
    (num("NumberOfPoints"), num("NumberOfCells"))
}

#[test]
fn force_patch_on_quadratic_exterior_balances_impulse_energy_and_writes_tet10_cells() {
    let dir = tempfile::tempdir().unwrap();
    let labels = ball_head(dir.path());
    let (f0, t0) = (300.0, 0.1e-3);
    let mut c = config(&labels, &["all"], vec![push(f0, t0)], 0.12e-3);
    c.output.vtu_interval = Some(0.04e-3);
    let out = dir.path().join("run");
    let case = Case::prepare(&c).unwrap();
    let m = case.model.mesh();
    assert!(
        m.tet.is_empty() && !m.tet10.is_empty(),
        "every element quadratic"
    );
    // The patch loads the mid-edge nodes of the quadratic scalp facets only (mid-edge
    // nodes are numbered after all corner nodes).
    let Solids::Tet10(mixed) = &case.mesh.solids else {
        panic!("a mixed mesh");
    };
    let ncorner = mixed.corners.iter().flatten().max().unwrap() + 1;
    assert!(case.patches[0].nodes.iter().all(|&n| n >= ncorner));
    let s = run(&c, &quiet(&out)).unwrap();
    assert!(s.stopped.is_none(), "{:?}", s.stopped);
    // Impulse–momentum: Σ m v after the pulse equals ∫F dt = 2 F0 T / π along −y (the
    // solver's rectangle rule on a smooth pulse, exact to O(Δt²)).
    let j = 2.0 * f0 * t0 / std::f64::consts::PI;
    assert!(
        (s.momentum[1] + j).abs() < 1e-3 * j,
        "{:?} vs {j}",
        s.momentum
    );
    assert!(s.momentum[0].abs() < 1e-3 * j && s.momentum[2].abs() < 1e-3 * j);
    assert!(
        s.max_energy_error_percent < 1.0,
        "{}",
        s.max_energy_error_percent
    );
    // The VTU frames: every solver element and node (mid-edge nodes included).
    let frame = out.join("ball_0003.vtu");
    assert_eq!(piece(&frame), (m.nodes.len(), m.solid_count()));
    assert_eq!(s.elements, m.solid_count());
    // The coup sensor is compressed first.
    assert!(peak(&s, "front").0 > peak(&s, "back").0, "{:?}", s.sensors);
}

#[test]
fn blast_and_impactor_run_on_mixed_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let labels = ball_head(dir.path());
    // Blast on the "paper" set: quadratic brain and CSF under a linear skull and scalp.
    let blast = LoadSpec::Blast {
        peak: 100e3,
        duration: 1e-3,
        decay: 1.0,
        speed: 727.0,
        direction: [0.0, -1.0, 0.0],
        reflection: 1.0,
    };
    let c = config(&labels, &["paper"], vec![blast], 0.08e-3);
    let case = Case::prepare(&c).unwrap();
    let m = case.model.mesh();
    assert!(!m.tet.is_empty() && !m.tet10.is_empty() && !m.ties.is_empty());
    // Selections in solver order: the brain is the quadratic part, after the linear tets.
    assert!(case
        .tracker
        .selection()
        .elements()
        .iter()
        .all(|&e| e as usize >= m.tet.len()));
    let s = run(&c, &quiet(&dir.path().join("blast"))).unwrap();
    assert!(s.stopped.is_none(), "{:?}", s.stopped);
    assert!(s.momentum[1] < 0.0, "{:?}", s.momentum);
    assert!(s.max_energy_error_percent < 1.0);
    // The impactor on the quadratic exterior ("all"): the contact candidates include the
    // mid-edge nodes, the momentum lost by the impactor is the head's.
    let imp = LoadSpec::Impactor {
        mass: 0.5,
        speed: 5.0,
        direction: [0.0, -1.0, 0.0],
        pad: Some(PadSpec {
            modulus: 2e6,
            thickness: 5e-3,
            exponent: 1.0,
            damping: 0.0,
        }),
        sphere_radius: Some(0.03),
        site: None,
    };
    let c = config(&labels, &["all"], vec![imp], 0.1e-3);
    let case = Case::prepare(&c).unwrap();
    let Solids::Tet10(mixed) = &case.mesh.solids else {
        panic!("a mixed mesh");
    };
    let ncorner = mixed.corners.iter().flatten().max().unwrap() + 1;
    let imp_nodes = case.model.config().impactor.as_ref().unwrap().nodes();
    assert!(
        imp_nodes.iter().all(|&n| n >= ncorner),
        "mid-edge candidates"
    );
    let s = run(&c, &quiet(&dir.path().join("impactor"))).unwrap();
    assert!(s.stopped.is_none(), "{:?}", s.stopped);
    let (p, j) = (s.momentum, s.impulse);
    assert!(norm(j) > 2e-5, "the impactor must have struck: {j:?}");
    for k in 0..3 {
        assert!((p[k] - j[k]).abs() < 1e-6 * norm(j), "{p:?} vs {j:?}");
    }
    assert!(
        s.max_energy_error_percent < 2.0,
        "{}",
        s.max_energy_error_percent
    );
}

/// A uniform dilatation u = ε (x − c) is exact in both element orders: every brain element
/// of the tracker, every sensor reads the same pressure on the quadratic and the linear
/// mesh, and a rigid translation moves the skull's centre of mass by exactly it.
#[test]
fn a_uniform_state_is_read_alike_on_quadratic_and_linear_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let labels = ball_head(dir.path());
    let eps = -1e-4;
    let read = |quadratic: &[&str]| {
        let c = config(&labels, quadratic, vec![push(1.0, 1e-4)], 1e-4);
        let mut case = Case::prepare(&c).unwrap();
        // Rigid translation a: the skull's centre of mass moves by exactly a.
        let a = [1e-4, -2e-4, 3e-4];
        let k0 = case.kinematics.sample(&case.model, &case.state).unwrap();
        let mut st = case.state.clone();
        st.displacement.iter_mut().for_each(|u| *u = a);
        st.step += 1;
        let k1 = case.kinematics.sample(&case.model, &st).unwrap();
        let moved = [0, 1, 2].map(|k| k1.position[k] - k0.position[k] - a[k]);
        // The dilatation.
        let x0 = case.model.mesh().nodes.clone();
        let cc = centre();
        for (u, x) in case.state.displacement.iter_mut().zip(&x0) {
            *u = [0, 1, 2].map(|k| eps * (x[k] - cc[k]));
        }
        let mut scratch = case.model.scratch();
        case.model
            .internal_forces(&mut case.state, &mut scratch)
            .unwrap();
        case.tracker
            .update(&case.model, &case.state, &scratch)
            .unwrap();
        let p = case.tracker.element_field(Field::Pressure, f64::NAN);
        let sel: Vec<f64> = case
            .tracker
            .selection()
            .elements()
            .iter()
            .map(|&e| p[e as usize])
            .collect();
        let sensors = case.sensors.pressures(&case.tracker).unwrap();
        (sel, sensors, moved)
    };
    let (sq, pq, mq) = read(&["all"]);
    let (sl, pl, ml) = read(&[]);
    let p0 = sl[0];
    assert!(
        p0 > 0.0,
        "a compression must read a positive pressure: {p0}"
    );
    for v in sq.iter().chain(&sl).chain(&pq).chain(&pl) {
        assert!((v - p0).abs() < 1e-6 * p0, "{v} vs {p0}");
    }
    for k in 0..3 {
        assert!(mq[k].abs() < 1e-15 && ml[k].abs() < 1e-15, "{mq:?} {ml:?}");
    }
}

/// A brain ball (r < 14 mm) bonded in a skull shell (to 20 mm), pushed along −y by a
/// half-sine F(t) = F0 sin(π t / T), T = 0.2 ms, spread area-weighted over the whole
/// exterior (a patch radius larger than the ball: a uniform traction, no local bending).
/// The pulse is slow against the brain's wave transit (≈ 20 µs), so the brain is in
/// quasi-static equilibrium with the skull's acceleration a(t) = F(t)/M: the pressure
/// difference between sensors 14 mm apart along y is ρ a(t) · 14 mm (fluid-filled
/// accelerated container), with ρ = 1040 kg/m³ (the brain). Returns the run and the
/// sampled (t, Δp_measured / Δp_quasi-static) after the first 50 µs (2.5 wave transits;
/// at 40 µs the transient still reads 1.09 on the linear mesh and 1.12 on the composite
/// one, whose transversely isotropic skull takes plain kinematics).
fn accelerated_brain(quadratic: &[&str], dir: &Path) -> (RunSummary, Vec<(f64, f64)>) {
    let labels = layered_ball(
        dir,
        &[(14.0, "cerebrum_grey_matter"), (20.0, "skull_table")],
    );
    let (f0, t0) = (300.0, 0.2e-3);
    let mut c = config(
        &labels,
        quadratic,
        vec![LoadSpec::Force {
            csv: None,
            peak: Some(f0),
            duration: Some(t0),
            direction: [0.0, -1.0, 0.0],
            radius: 0.045,
            site: None,
        }],
        0.1e-3,
    );
    c.mesh.element_size = 6e-3;
    let out = dir.join(format!("q{}", quadratic.len()));
    let s = run(&c, &quiet(&out)).unwrap();
    assert!(s.stopped.is_none(), "{:?}", s.stopped);
    let (head, rows) = headmodel::scenario::history::read_csv(&out.join("sensors.csv")).unwrap();
    let col = |n: &str| head.iter().position(|h| h.contains(n)).unwrap();
    let (fr, bk) = (col("front"), col("back"));
    let ratio = rows
        .iter()
        .filter(|r| r[0] >= 50e-6)
        .map(|r| {
            let a = f0 * (std::f64::consts::PI * r[0] / t0).sin() / s.mass;
            (r[0], (r[fr] - r[bk]) / (1040.0 * a * 14e-3))
        })
        .collect();
    (s, ratio)
}

/// The impulse of the push of [`accelerated_brain`] up to `t`: ∫0^t F dt =
/// F0 T/π (1 − cos(π t/T)) (N s); the solver's left-point sum differs by about F0 Δt / 2
/// near the pulse's peak (0.3 % at most here).
fn impulse_to(t: f64) -> f64 {
    let pi = std::f64::consts::PI;
    300.0 * 0.2e-3 / pi * (1.0 - (pi * t / 0.2e-3).cos())
}

/// [`accelerated_brain`] with `quadratic` reproduces the quasi-static pressure gradient
/// ρ a L to 12 % from 50 µs on, at H = 6 mm, and its momentum is the impulse.
fn brain_gradient_follows_the_push(quadratic: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let (s, ratio) = accelerated_brain(quadratic, dir.path());
    for (t, r) in &ratio {
        println!("{quadratic:?}: t = {:.1} µs, Δp / ρaL = {r:.4}", t * 1e6);
    }
    for (t, r) in &ratio {
        assert!(
            (r - 1.0).abs() < 0.12,
            "{quadratic:?}, t = {t:e}: Δp / ρaL = {r}"
        );
    }
    let j = impulse_to(s.time);
    assert!(
        (s.momentum[1] + j).abs() < 5e-3 * j,
        "{:?} vs {j}",
        s.momentum
    );
}

/// The linear mesh.
#[test]
fn linear_brain_pressure_gradient_is_rho_a_l() {
    brain_gradient_follows_the_push(&[]);
}

/// Every element quadratic (the default tet10, composite with the nodal pressure on all
/// 10 nodes): the gradient follows the push
/// as on the linear mesh (the P2/P0 element read two thirds of it here, its lumped inertia
/// partly carried by the shear stiffness: tests/solver_fluid_sphere.rs).
#[test]
fn quadratic_brain_pressure_gradient_is_rho_a_l() {
    brain_gradient_follows_the_push(&["all"]);
}

/// A 2 MN push on a 5 mm patch inverts a quadratic scalp element within microseconds: the
/// run stops cleanly and names the element's structure, looked up in solver order (only
/// the scalp is quadratic, so its tet10 index is not its mesher index).
#[test]
fn a_failed_quadratic_run_names_the_structure() {
    let dir = tempfile::tempdir().unwrap();
    let labels = ball_head(dir.path());
    let mut c = config(&labels, &["soft_tissue"], vec![push(2e6, 1e-4)], 0.05e-3);
    c.loads = vec![LoadSpec::Force {
        csv: None,
        peak: Some(2e6),
        duration: Some(1e-4),
        direction: [0.0, -1.0, 0.0],
        radius: 5e-3,
        site: None,
    }];
    let s = run(&c, &quiet(&dir.path().join("x"))).unwrap();
    let why = s.stopped.as_deref().expect("the run must stop early");
    assert!(
        why.contains("tet10 element") && why.contains("(structure soft_tissue)"),
        "{why}"
    );
    // Independently: the mesher element that became tet10 number k is scalp.
    let k: usize = why
        .split("tet10 element ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    let case = Case::prepare(&c).unwrap();
    let soft = StructureTable::default_table().id("soft_tissue").unwrap();
    let e = mixed_element_index(&case.mesh)
        .iter()
        .position(|&(kind, i)| kind == ElementKind::Tet10 && i as usize == k)
        .unwrap();
    assert_eq!(case.mesh.structure[e], soft, "element {k}");
}

/// A gas-filled layer (the frontal sinus's air) stays linear under `mesh.quadratic` =
/// "all" (a quadratic gas region is a mechanism), with a note in the mesh report; every
/// other structure is quadratic.
#[test]
fn gas_structures_stay_linear_under_all() {
    let dir = tempfile::tempdir().unwrap();
    let labels = layered_ball(
        dir.path(),
        &[
            (11.0, "cerebrum_grey_matter"),
            (13.0, "frontal_sinus"),
            (16.5, "skull_table"),
            (20.0, "soft_tissue"),
        ],
    );
    let c = config(&labels, &["all"], vec![push(50.0, 0.2e-3)], 0.01e-3);
    let case = Case::prepare(&c).unwrap();
    assert!(
        case.mesh_report
            .iter()
            .any(|l| l.contains("kept linear") && l.contains("frontal_sinus")),
        "{:?}",
        case.mesh_report
    );
    let t = StructureTable::default_table();
    let sinus = t.id("frontal_sinus").unwrap();
    let Solids::Tet10(mixed) = &case.mesh.solids else {
        panic!("not a mixed mesh")
    };
    let (mut gas, mut other_linear) = (0, 0);
    for (e, m) in mixed.midside.iter().enumerate() {
        let is_sinus = case.mesh.structure[e] == sinus;
        gas += usize::from(is_sinus);
        assert_eq!(m.is_some(), !is_sinus, "element {e}");
        other_linear += usize::from(!is_sinus && m.is_none());
    }
    assert!(gas > 0 && other_linear == 0, "{gas} gas elements");
}

/// A ball of scalp (a bone core for the skull kinematics; every element mass-scaled to
/// one step, so that any compression lowers the stable step) pushed by 100 N on a 10 mm
/// patch. With mass scaling fixed at set-up, as the scalp under the push compresses, the
/// runner lowers Δt (summary, report, energy rows; never raised), rows follow at whole
/// steps of the current Δt, the energy account stays exact and the run ends at the end
/// time. With variable mass scaling (the default) Δt stays at the target and the added
/// mass rises instead (summary, report, energy rows; never lowered).
#[test]
fn the_step_falls_with_the_deformed_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let labels = layered_ball(dir.path(), &[(8.0, "skull_table"), (20.0, "skin")]);
    let mut c = config(
        &labels,
        &[],
        vec![LoadSpec::Force {
            csv: None,
            peak: Some(100.0),
            duration: Some(1e-3),
            direction: [0.0, -1.0, 0.0],
            radius: 0.01,
            site: None,
        }],
        0.5e-3,
    );
    c.output.interval = 0.05e-3;
    c.brain = Some(vec!["skin".into()]);
    c.mass_scaling_dt = Some(5e-6);
    c.sensors = Some(vec![SensorSpec {
        name: "scalp".into(),
        position: at([0.0, 14.0, 0.0]),
    }]);
    // Variable mass scaling: the step stays, the added mass rises.
    let vdir = tempfile::tempdir().unwrap();
    let v = run(&c, &quiet(vdir.path())).unwrap();
    println!(
        "variable: dt {:e} -> {:e} s, added mass {:.5} % -> {:.5} %",
        v.dt, v.dt_end, v.added_mass_percent_setup, v.added_mass_percent
    );
    assert!(v.stopped.is_none(), "{:?}", v.stopped);
    assert!(
        v.dt_changes == 0 && v.dt_end == v.dt && v.dt == 5e-6,
        "{v:?}"
    );
    assert!(v.added_mass_percent > v.added_mass_percent_setup, "{v:?}");
    let (head, rows) =
        headmodel::scenario::history::read_csv(&vdir.path().join("energy.csv")).unwrap();
    let col = |n: &str| head.iter().position(|h| h.contains(n)).unwrap();
    let (cm, ce) = (col("added mass"), col("balance"));
    assert!(
        rows.windows(2).all(|w| w[1][cm] >= w[0][cm]),
        "never lowered"
    );
    // The last row precedes the run's last re-scaling.
    let last = rows.last().unwrap()[cm];
    assert!(
        last > rows[0][cm] && last <= v.added_mass_percent + 1e-9,
        "{last}"
    );
    assert!(rows.iter().all(|r| r[ce].abs() < 1e-9), "energy balance");
    let report = std::fs::read_to_string(vdir.path().join("report.txt")).unwrap();
    assert!(report.contains("variable mass scaling"), "{report}");
    assert!(report.contains("added mass by structure"), "{report}");
    // Fixed at set-up: the step falls.
    c.mass_scaling_variable = false;
    let s = run(&c, &quiet(dir.path())).unwrap();
    println!(
        "dt {:e} -> {:e} s in {} changes, t = {:e} s, {} steps",
        s.dt, s.dt_end, s.dt_changes, s.time, s.steps
    );
    assert!(s.stopped.is_none(), "{:?}", s.stopped);
    assert!(s.dt_changes > 0 && s.dt_end < 0.99 * s.dt, "{s:?}");
    assert!(s.time >= 0.5e-3 - 1e-6 * s.dt_end && s.time < 0.5e-3 + s.dt_end);
    let (head, rows) =
        headmodel::scenario::history::read_csv(&dir.path().join("energy.csv")).unwrap();
    let col = |n: &str| head.iter().position(|h| h.contains(n)).unwrap();
    let (ct, ce) = (col("time step"), col("balance"));
    for w in rows.windows(2) {
        println!("t = {:e} s: dt = {:e} s", w[1][0], w[1][ct]);
        assert!(w[1][0] > w[0][0] && w[1][ct] <= w[0][ct], "{w:?}");
    }
    let last = rows.last().unwrap();
    assert!((last[ct] - s.dt_end).abs() <= 1e-9 * s.dt_end);
    assert!(rows.iter().all(|r| r[ce].abs() < 1e-9), "energy balance");
    let report = std::fs::read_to_string(dir.path().join("report.txt")).unwrap();
    assert!(report.contains("lowered"), "{report}");
}
