//! The default sensors in the default head: each lies in the brain at 4 and 6 mm and within
//! 15 mm of the inner skull surface; and injury tracking on the 6 mm head, with its cost.

use std::borrow::Cow;
use std::sync::OnceLock;
use std::time::Instant;

use headmodel::anatomy::{default_head, StructureTable};
use headmodel::image::LabelVolume;
use headmodel::injury::{
    default_sensors, InjuryError, InjuryTracker, Selection, Sensor, SensorSet, SkullKinematics,
    TrackerOptions,
};
use headmodel::material::MaterialLibrary;
use headmodel::mesh::{build_mesh, MeshOptions};
use headmodel::solver::{from_mesh, Mesh, SolverConfig};

/// The default head's labels, read once per test binary.
fn labels() -> &'static LabelVolume {
    static LABELS: OnceLock<LabelVolume> = OnceLock::new();
    LABELS.get_or_init(|| default_head().unwrap().0)
}

/// The default head meshed at `h` without compartments and membranes; the 6 mm mesh, which
/// both tests read, is made once per test binary.
fn head_mesh(h: f64) -> Cow<'static, headmodel::mesh::Mesh> {
    let make = |h: f64| {
        let mut o = MeshOptions::with_element_size(h);
        o.membranes = Some(Vec::new());
        build_mesh(labels(), None, &StructureTable::default_table(), &o)
            .unwrap()
            .0
    };
    static MESH_6MM: OnceLock<headmodel::mesh::Mesh> = OnceLock::new();
    if h == 0.006 {
        Cow::Borrowed(MESH_6MM.get_or_init(|| make(h)))
    } else {
        Cow::Owned(make(h))
    }
}

fn solver_mesh(m: &headmodel::mesh::Mesh) -> Mesh {
    match &m.solids {
        headmodel::mesh::Solids::Hex8(hex) => Mesh {
            nodes: m.nodes.clone(),
            hex_material: vec![0; hex.len()],
            hex: hex.clone(),
            ..Mesh::default()
        },
        // Mixed-order tetrahedra by their corners (this test's meshes are hex8 or tet4).
        headmodel::mesh::Solids::Tet10(t) => Mesh {
            nodes: m.nodes.clone(),
            tet_material: vec![0; t.corners.len()],
            tet: t.corners.clone(),
            ..Mesh::default()
        },
        headmodel::mesh::Solids::Tet4(tet) => Mesh {
            nodes: m.nodes.clone(),
            tet_material: vec![0; tet.len()],
            tet: tet.clone(),
            ..Mesh::default()
        },
    }
}

fn label_at(labels: &LabelVolume, p: [f64; 3]) -> u8 {
    let v = labels.world_to_voxel(p).map(|c| c.round() as isize);
    if labels.contains(v[0], v[1], v[2]) {
        labels.at(v[0] as usize, v[1] as usize, v[2] as usize)
    } else {
        0
    }
}

/// Distance (m) from `p` to the nearest skull-table or diploë voxel centre within 20 mm.
fn skull_distance(labels: &LabelVolume, table: &StructureTable, p: [f64; 3]) -> f64 {
    let skull = [
        table.id("skull_table").unwrap(),
        table.id("skull_diploe").unwrap(),
    ];
    let c = labels.world_to_voxel(p).map(|c| c.round() as isize);
    let mut best = f64::INFINITY;
    for dk in -20..=20isize {
        for dj in -20..=20isize {
            for di in -20..=20isize {
                let (i, j, k) = (c[0] + di, c[1] + dj, c[2] + dk);
                if labels.contains(i, j, k)
                    && skull.contains(&labels.at(i as usize, j as usize, k as usize))
                {
                    let q = labels.voxel_to_world([i as f64, j as f64, k as f64]);
                    let d = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2))
                        .sqrt();
                    best = best.min(d);
                }
            }
        }
    }
    best
}

#[test]
fn default_sensors_lie_in_the_brain_near_the_inner_skull() {
    let labels = labels();
    let table = StructureTable::default_table();
    let brain = |id: u8| Selection::BRAIN.contains(&table.by_id(id).unwrap().key.as_str());
    let sensors = default_sensors();
    let r = std::f64::consts::FRAC_1_SQRT_2;
    let c = [0.0, -0.0206, 0.0091];
    for s in &sensors {
        let p = s.position;
        let id = label_at(labels, p);
        assert!(
            brain(id),
            "{} is in {}",
            s.name,
            table.by_id(id).map_or("background", |x| &x.key)
        );
        let d = skull_distance(labels, &table, p);
        assert!(d <= 0.015, "{}: {:.1} mm from the skull", s.name, d * 1e3);
        // Where the sites should be.
        let rel = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
        match s.name.as_str() {
            "frontal" => assert!(rel[1] * r + rel[2] * r > 0.05 && p[0].abs() <= 0.010),
            "parietal" => assert!(p[0] > 0.03 && p[2] > 0.04 && p[1] < 0.0),
            "occipital" => assert!(rel[1] < -0.06 && p[0].abs() <= 0.010),
            "posterior_fossa" => {
                assert!(-rel[1] * r - rel[2] * r > 0.05 && p[0].abs() <= 0.010);
                assert!(table.by_id(id).unwrap().key.starts_with("cerebellum"));
            }
            other => panic!("unexpected sensor {other}"),
        }
    }
    for h in [0.004, 0.006] {
        let m = head_mesh(h);
        let sel = Selection::brain(&m.structure, &table).unwrap();
        let set = SensorSet::locate(sensors.clone(), &solver_mesh(&m), &sel)
            .unwrap_or_else(|e| panic!("h = {h}: {e}"));
        for l in set.sensors() {
            let key = &table.by_id(m.structure[l.element as usize]).unwrap().key;
            assert!(
                Selection::BRAIN.contains(&key.as_str()),
                "{}: {key}",
                l.sensor.name
            );
        }
        // A linear pressure field given at the element centres is read exactly at a site
        // whose element's 27 neighbours (around its 8 nodes) are all brain, and to first
        // order (well within |∇p| h) where some of them are CSF.
        let grad = [3.0e6, -1.5e6, 0.8e6];
        let f = |p: [f64; 3]| 2.0e4 + grad[0] * p[0] + grad[1] * p[1] + grad[2] * p[2];
        let gnorm = (grad[0] * grad[0] + grad[1] * grad[1] + grad[2] * grad[2]).sqrt();
        let mut exact = 0;
        let values: Vec<f64> = sel
            .elements()
            .iter()
            .map(|&e| f(m.element_centre(e as usize)))
            .collect();
        let read = set.interpolate(&values).unwrap();
        for (l, r) in set.sensors().iter().zip(&read) {
            let want = f(l.sensor.position);
            if l.weights.len() == 27 {
                assert!(
                    (r - want).abs() < 1e-9 * want.abs(),
                    "{}: {r} vs {want}",
                    l.sensor.name
                );
                exact += 1;
            } else {
                assert!(
                    (r - want).abs() < 0.1 * gnorm * h,
                    "{}: {r} vs {want}",
                    l.sensor.name
                );
            }
        }
        if h == 0.004 {
            // Parietal and occipital are fully surrounded by brain at 4 mm.
            assert!(exact >= 2, "{exact} sites with all neighbours in the brain");
        }
        // A point in the skull and one outside the head are refused by name and in mm.
        let e = SensorSet::locate(
            vec![Sensor::from_mm("vertex", [0.0, -20.0, 200.0])],
            &solver_mesh(&m),
            &sel,
        )
        .unwrap_err();
        assert!(matches!(e, InjuryError::SensorOutside { .. }));
        assert!(
            e.to_string()
                .contains("sensor vertex at (0.00, -20.00, 200.00) mm"),
            "{e}"
        );
    }
}

/// A 6 mm default head with the Table A1 materials pushed on the forehead: tracking the
/// brain and the skull, the sensors read the tracker's pressures, and the cost of tracking
/// every 10 steps is printed.
#[test]
fn tracking_the_default_head_at_6_mm() {
    let table = StructureTable::default_table();
    let m = head_mesh(0.006);
    let input = from_mesh(&m, &MaterialLibrary::default(), &table).unwrap();
    let (model, mut state) = input.into_model(SolverConfig::default()).unwrap();
    let mut scratch = model.scratch();
    let sel = Selection::brain(&m.structure, &table).unwrap();
    let sensors = SensorSet::locate(default_sensors(), model.mesh(), &sel).unwrap();
    let mut tracker = InjuryTracker::new(&model, sel, TrackerOptions::default()).unwrap();
    let mut skull = SkullKinematics::skull(&model, &m.structure, &table).unwrap();
    // 500 N over the exterior nodes of the frontal quarter, along the impact direction.
    let r = std::f64::consts::FRAC_1_SQRT_2;
    let ymax = m.nodes.iter().map(|x| x[1]).fold(f64::MIN, f64::max);
    let front: Vec<usize> = m
        .exterior
        .iter()
        .flat_map(|f| f.nodes)
        .map(|n| n as usize)
        .filter(|&n| m.nodes[n][1] > ymax - 0.02 && m.nodes[n][2] > 0.03)
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    assert!(!front.is_empty());
    let per = 500.0 / front.len() as f64;
    let (mut t_solve, mut t_track) = (0.0, 0.0);
    let mut accel = Vec::new();
    for _ in 0..20 {
        let t0 = Instant::now();
        model
            .run(&mut state, &mut scratch, 10, |_t, f| {
                for &n in &front {
                    f[n] = [0.0, -per * r, -per * r];
                }
            })
            .unwrap();
        let t1 = Instant::now();
        tracker.update(&model, &state, &scratch).unwrap();
        let _ = sensors.pressures(&tracker).unwrap();
        let s = skull.sample(&model, &state).unwrap();
        t_solve += (t1 - t0).as_secs_f64();
        t_track += t1.elapsed().as_secs_f64();
        if let Some(a) = s.acceleration {
            accel.push(a);
        }
    }
    let p = sensors.pressures(&tracker).unwrap();
    // Under a push along (0, −r, −r) the frontal brain is compressed first.
    assert!(p[0] > 0.0, "frontal {p:?}");
    let sum = tracker.summary();
    assert!(sum.coup.unwrap().value >= p[0]);
    // The skull accelerates along the push (posterior-inferior).
    let a = accel.last().unwrap();
    assert!(a[1] < 0.0 && a[2] < 0.0, "{a:?}");
    let (per_step, per_sample) = (t_solve / 200.0, t_track / 20.0);
    println!(
        "6 mm head: {} elements, {} in the brain; solver {:.2} ms/step, tracking + sensors + \
         skull {:.2} ms/sample: {:.1} % of the run sampled every 10 steps, {:.1} % every step",
        m.structure.len(),
        tracker.selection().len(),
        1e3 * per_step,
        1e3 * per_sample,
        100.0 * per_sample / (10.0 * per_step + per_sample),
        100.0 * per_sample / (per_step + per_sample)
    );
}
