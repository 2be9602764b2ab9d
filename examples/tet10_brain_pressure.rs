//! Quadratic against linear tetrahedra on a quasi-static brain-pressure problem, through
//! the scenario runner (`mesh.quadratic`).
//!
//! A brain ball (r < 14 mm, cerebrum grey matter) bonded in a skull shell (to 20 mm) is
//! pushed along −y by a half-sine F(t) = F0 sin(π t / T), F0 = 300 N, T = 0.2 ms (or
//! `--duration`), spread area-weighted over the whole exterior (a patch radius larger than
//! the ball: a uniform traction, no local bending). The pulse is slow against the brain's wave transit
//! (≈ 20 µs), so the brain is in quasi-static equilibrium with the acceleration
//! a(t) = F(t)/M: the pressure difference between two sensors 14 mm apart along y is
//! Δp = ρ a(t) · 14 mm (an accelerated fluid-filled container), ρ = 1040 kg/m³.
//!
//! Prints Δp / (ρ a L) over time for the linear mesh and for the same mesh with every
//! element quadratic ("all"), each run's momentum against the impulse, and a probe: the
//! sensors' tracker reading against the solver's own element stresses −tr σ / 3 after
//! stepping the same case by hand.
//!
//! Last measured (element size 6 mm, 1764 elements), T = 0.2 ms, from 40 µs on: linear
//! 0.98–1.09; quadratic with the default tet10 (composite, nodal pressure on all 10 nodes)
//! 1.01–1.11, with the corner-pressure composite (`Tet10Formulation::Composite`, measured
//! earlier) 0.95–1.10; both momenta
//! equal the impulse to 0.3 %, and the tracker reads exactly the solver's −tr σ / 3. With
//! the P2/P0 tet10 (the default before the composite element, commit 4ecff32) the
//! quadratic brain read 0.64–0.69, and with `--duration 2` (T = 2 ms, to 1 ms) 0.656 at
//! 0.1 ms, 0.835 at 0.3 ms, 0.978 at 0.5 ms, then 1.000–1.013 (linear 0.999–1.005
//! throughout): right once settled, but late by about half a millisecond, because the
//! P2 element's HRZ-lumped inertia is partly carried by the shear stiffness, whose time
//! scale h / sqrt(G/ρ) is long in brain tissue (`solver::tet10` module doc, "Limit under
//! inertial loads"; the same lag in the fluid-filled sphere of
//! tests/solver_fluid_sphere.rs, which also shows the composite element without it).
//!
//! `cargo run --release --example tet10_brain_pressure [element size in mm] [--no-membranes]
//! [--duration T_ms]` (`--no-membranes`: no shells, hence no tied mid-edge nodes on the
//! interface; `--duration`: the pulse length in ms, default 0.2; the run goes to T/2).

use std::path::Path;

use headmodel::anatomy::StructureTable;
use headmodel::image::{axis_aligned_affine, write_labels, LabelVolume, Volume};
use headmodel::mesh::{MeshMethod, MeshOptions};
use headmodel::scenario::config::{HeadSource, LoadSpec, OutputSpec, SensorSpec, ThresholdSpec};
use headmodel::scenario::history::read_csv;
use headmodel::scenario::{run, Case, RunOptions, ScenarioConfig};

const MM: f64 = 1e-3;
const N: usize = 44;
const F0: f64 = 300.0;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let h: f64 = std::env::args()
        .nth(1)
        .filter(|a| !a.starts_with("--"))
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(6.0)
        * MM;
    let no_membranes = std::env::args().any(|a| a == "--no-membranes");
    let args: Vec<String> = std::env::args().collect();
    let t_pulse: f64 = match args.iter().position(|a| a == "--duration") {
        Some(i) => {
            let v = args.get(i + 1).ok_or("--duration needs a value in ms")?;
            v.parse::<f64>()
                .map_err(|e| format!("--duration {v:?}: {e}"))?
                * 1e-3
        }
        None => 0.2e-3,
    };
    let dir = tempfile::tempdir()?;
    let labels = dir.path().join("ball.nii.gz");
    write_ball(&labels)?;
    let c = 21.5 * MM;
    for (name, quadratic) in [
        ("linear", vec![]),
        ("quadratic all", vec!["all".to_string()]),
    ] {
        let mut mesh = MeshOptions::with_element_size(h);
        mesh.method = MeshMethod::Tet;
        mesh.quadratic = quadratic;
        if no_membranes {
            mesh.membranes = Some(Vec::new());
        }
        let sensor = |n: &str, dy: f64| SensorSpec {
            name: n.into(),
            position: [c, c + dy * MM, c],
        };
        let config = ScenarioConfig {
            name: "ball".into(),
            head: HeadSource::Files {
                labels: labels.clone(),
                compartments: None,
            },
            mesh,
            loads: vec![LoadSpec::Force {
                csv: None,
                peak: Some(F0),
                duration: Some(t_pulse),
                direction: [0.0, -1.0, 0.0],
                radius: 0.045,
                site: None,
            }],
            end_time: 0.5 * t_pulse,
            mass_scaling_dt: None,
            mass_scaling_variable: true,
            tet10: Default::default(),
            sensors: Some(vec![sensor("front", 7.0), sensor("back", -7.0)]),
            brain: Some(vec!["cerebrum_grey_matter".into()]),
            thresholds: ThresholdSpec::default(),
            output: OutputSpec {
                interval: 0.05 * t_pulse,
                vtu_interval: None,
                plots: false,
            },
            threads: 1,
        };
        let out = dir.path().join(name.replace(' ', "_"));
        let mut opts = RunOptions::new(&out);
        opts.quiet = true;
        let t = std::time::Instant::now();
        let s = run(&config, &opts)?;
        let pi = std::f64::consts::PI;
        let j = F0 * t_pulse / pi * (1.0 - (pi * s.time / t_pulse).cos());
        println!(
            "{name}: {} ({} solver elements), dt {:.3e} s, {:.1} s; momentum y {:.6e} vs impulse {:.6e} N s",
            s.mesh,
            s.elements,
            s.dt,
            t.elapsed().as_secs_f64(),
            -s.momentum[1],
            j
        );
        // Probe: the sensors' tracker reading against the solver's own element stresses
        // −tr σ / 3 (same weights) after stepping the same case to the end time.
        let mut case = Case::prepare(&config)?;
        let mut scratch = case.model.scratch();
        let steps = (config.end_time / case.model.dt()).ceil() as u64;
        let patches = case.patches.clone();
        case.model
            .run(&mut case.state, &mut scratch, steps, |t, f| {
                patches.iter().for_each(|p| p.apply(t, f))
            })?;
        case.tracker.update(&case.model, &case.state, &scratch)?;
        let read = case.sensors.pressures(&case.tracker)?;
        let m = case.model.mesh();
        let (nh, nt) = (m.hex.len(), m.tet.len());
        for (l, r) in case.sensors.sensors().iter().zip(&read) {
            let p: f64 = l
                .weights
                .iter()
                .map(|&(_, e, w)| {
                    let e = e as usize;
                    let st = if e < nh {
                        scratch.hex_stress(e)
                    } else if e < nh + nt {
                        scratch.tet_stress(e - nh)
                    } else {
                        scratch.tet10_stress(e - nh - nt)
                    };
                    -w * (st[0] + st[1] + st[2]) / 3.0
                })
                .sum();
            println!(
                "  probe {} at t = {:.1} µs: tracker {r:.0} Pa, solver −tr σ/3 {p:.0} Pa",
                l.sensor.name,
                case.state.time() * 1e6
            );
        }
        let (_, rows) = read_csv(&out.join("sensors.csv"))?;
        for r in rows.iter().skip(1) {
            let a = F0 * (pi * r[0] / t_pulse).sin() / s.mass;
            println!(
                "  t = {:6.1} µs  Δp = {:9.0} Pa  ρaL = {:9.0} Pa  ratio {:.3}",
                r[0] * 1e6,
                r[1] - r[2],
                1040.0 * a * 14e-3,
                (r[1] - r[2]) / (1040.0 * a * 14e-3)
            );
        }
    }
    Ok(())
}

/// The ball on 44³ voxels of 1 mm centred at voxel 21.5: brain r < 14 mm, skull to 20 mm.
fn write_ball(path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let t = StructureTable::default_table();
    let (brain, skull) = (t.id("cerebrum_grey_matter")?, t.id("skull_table")?);
    let mut v: LabelVolume = Volume::new([N; 3], axis_aligned_affine([MM; 3], [0.0; 3]), 0u8)?;
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                let r = [i, j, k]
                    .iter()
                    .map(|&x| (x as f64 - 21.5).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let l = if r < 14.0 {
                    brain
                } else if r < 20.0 {
                    skull
                } else {
                    0
                };
                v.set(i, j, k, l);
            }
        }
    }
    write_labels(path, &v)?;
    Ok(())
}
