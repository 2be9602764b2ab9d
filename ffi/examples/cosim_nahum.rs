//! Nahum's impact reproduced by co-simulation through the FMU's C ABI, against the
//! in-library `simulate nahum` run of the same case (issue 7's coupled example).
//!
//! The impactor is a separate model here ([`headmodel::cosim::coupling`]): a rigid 5.59 kg
//! mass at 9.94 m/s along the preset's Nahum direction with the pad law of
//! `PadLaw::nahum()`, lumped into a point-contact law F(δ, δ̇) = Σ A_I p(δ − s_I, δ̇) from
//! the same mesh's exterior nodes (their projected tributary areas A_I and offsets s_I
//! behind the face; exact if the contact region moved rigidly). At every communication
//! point it reads the FMU's `impact.position.*` / `impact.velocity.*`, sets
//! `impact.force.*` (held over the step) and integrates its own motion under the reaction
//! over the time the FMU advanced (`solver.time`). The FMU is driven through the `fmi2*`
//! functions of the `HeadModel` library (the same `extern "C"` entry points the packaged
//! `HeadModel.so` exports, linked in rather than dlopened: no FMU unpacking and no
//! dynamic-loading crate; fmpy and the C host test drive the packaged `.so`), with the
//! embedded default head (NULL resource location), so both sides mesh the same head.
//!
//! The reference is the library scenario ([`headmodel::scenario::run`]) of
//! `ScenarioConfig::nahum(h)` with the same mesh and mass scaling, CSV rows every 10 µs.
//! Both use a mass-scaling target of 10 µs / ⌈10 µs / (0.55 µs · h / 6 mm)⌉ (0.714 µs at
//! 8 mm instead of the preset's 0.733 µs) so that every communication step is a whole
//! number of solver steps and the FMU's injury samples (`injury.sampleInterval`) fall on
//! the library's rows. The patch radius covers the nodes the pad reaches in a rigid-head
//! bound of the same law (plus one element).
//!
//! Printed for each communication step: peak force, peak skull acceleration (from the
//! skull CG velocity at consecutive communication points, as the library's from its
//! samples), frontal and occipital peak pressures, their differences (%) against the
//! library run, and against the library run sampled at the same communication points only
//! (which separates the coupling from the coarser sampling); the impulse and the
//! impactor's momentum loss.
//!
//! `cargo run -p headmodel-ffi --release --example cosim_nahum -- [h m] [end s] [steps s,…]`
//! (defaults 0.008, 0.01, 1e-5,2e-5,5e-5,1e-4,2e-4). Writes the library run into
//! `out/cosim_nahum/`.

use std::ffi::CString;
use std::time::Instant;

use headmodel::cosim::coupling::{CoupledImpact, ImpactSlave, LumpedPad, RigidImpactor};
use headmodel::cosim::{instantiation_token, vr};
use headmodel::geom::norm;
use headmodel::injury::kinematics::STANDARD_GRAVITY;
use headmodel::scenario::config::default_mass_scaling_dt;
use headmodel::scenario::{run, Case, RunOptions, ScenarioConfig};
use HeadModel::*;

/// One FMU instance through the C ABI.
struct Fmu {
    c: Fmi2Component,
}

fn check(status: Fmi2Status, what: &str) -> Result<(), String> {
    if status == 0 {
        Ok(())
    } else {
        Err(format!("{what}: fmi2Status {status}"))
    }
}

impl Fmu {
    fn new(name: &str) -> Result<Self, String> {
        let callbacks = Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        };
        let name = CString::new(name).map_err(|e| e.to_string())?;
        let guid = CString::new(instantiation_token()).map_err(|e| e.to_string())?;
        // SAFETY: NUL-terminated strings and callbacks valid for the call (the FMU copies
        // what it keeps); a NULL resource location selects the embedded data.
        let c = unsafe {
            fmi2Instantiate(
                name.as_ptr(),
                1,
                guid.as_ptr(),
                std::ptr::null(),
                &callbacks,
                0,
                0,
            )
        };
        if c.is_null() {
            return Err("fmi2Instantiate returned NULL".into());
        }
        Ok(Self { c })
    }

    fn set(&self, values: &[(u32, f64)]) -> Result<(), String> {
        let (r, v): (Vec<u32>, Vec<f64>) = values.iter().copied().unzip();
        // SAFETY: two arrays of r.len() elements.
        check(
            unsafe { fmi2SetReal(self.c, r.as_ptr(), r.len(), v.as_ptr()) },
            "fmi2SetReal",
        )
    }

    fn set_int(&self, r: u32, v: i32) -> Result<(), String> {
        // SAFETY: arrays of one element.
        check(
            unsafe { fmi2SetInteger(self.c, [r].as_ptr(), 1, [v].as_ptr()) },
            "fmi2SetInteger",
        )
    }

    fn get(&self, r: &[u32]) -> Result<Vec<f64>, String> {
        let mut out = vec![0.0; r.len()];
        // SAFETY: two arrays of r.len() elements.
        check(
            unsafe { fmi2GetReal(self.c, r.as_ptr(), r.len(), out.as_mut_ptr()) },
            "fmi2GetReal",
        )?;
        Ok(out)
    }

    /// Parameters, experiment and initialisation (meshing at exit).
    fn initialise(&self, params: &[(u32, f64)], sample: i32, stop: f64) -> Result<(), String> {
        self.set(params)?;
        self.set_int(vr::INJURY_SAMPLE_INTERVAL, sample)?;
        check(
            fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 1, stop),
            "fmi2SetupExperiment",
        )?;
        check(
            fmi2EnterInitializationMode(self.c),
            "fmi2EnterInitializationMode",
        )?;
        check(
            fmi2ExitInitializationMode(self.c),
            "fmi2ExitInitializationMode",
        )
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        // SAFETY: the instance from fmi2Instantiate, freed once.
        unsafe { fmi2FreeInstance(self.c) };
    }
}

impl ImpactSlave for Fmu {
    type Error = String;
    fn impact_site(&mut self) -> Result<([f64; 3], [f64; 3]), String> {
        let v = self.get(&[
            vr::IMPACT_POSITION[0],
            vr::IMPACT_POSITION[1],
            vr::IMPACT_POSITION[2],
            vr::IMPACT_VELOCITY[0],
            vr::IMPACT_VELOCITY[1],
            vr::IMPACT_VELOCITY[2],
        ])?;
        Ok(([v[0], v[1], v[2]], [v[3], v[4], v[5]]))
    }
    fn solver_time(&mut self) -> Result<f64, String> {
        Ok(self.get(&[vr::SOLVER_TIME])?[0])
    }
    fn set_force(&mut self, f: [f64; 3]) -> Result<(), String> {
        self.set(&[
            (vr::FORCE[0], f[0]),
            (vr::FORCE[1], f[1]),
            (vr::FORCE[2], f[2]),
        ])
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        check(fmi2DoStep(self.c, t, h, 1), "fmi2DoStep")
    }
}

/// A CSV written by the scenario: header `name [unit],…`, then numbers.
struct Csv {
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn read(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut lines = text.lines();
        let names = lines
            .next()
            .ok_or_else(|| format!("{}: empty", path.display()))?
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        let rows = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| l.split(',').map(|s| s.trim().parse::<f64>()).collect())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Self { names, rows })
    }

    fn column(&self, name: &str) -> Result<Vec<f64>, String> {
        let k = self
            .names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| format!("no column '{name}' in {:?}", self.names))?;
        Ok(self.rows.iter().map(|r| r[k]).collect())
    }
}

/// Peaks: force (N), skull acceleration (m/s²), frontal max and occipital min (Pa).
#[derive(Clone, Copy, Debug)]
struct Peaks {
    force: f64,
    acceleration: f64,
    frontal: f64,
    occipital: f64,
}

/// Peaks of histories sampled at times `t` (s): force, skull CG velocity, pressures. The
/// acceleration is |Δv|/Δt between consecutive samples.
fn peaks(t: &[f64], force: &[f64], vel: &[[f64; 3]], front: &[f64], occ: &[f64]) -> Peaks {
    let mut acc: f64 = 0.0;
    for k in 1..t.len() {
        let dv = [0, 1, 2].map(|c| vel[k][c] - vel[k - 1][c]);
        acc = acc.max(norm(dv) / (t[k] - t[k - 1]));
    }
    Peaks {
        force: force.iter().copied().fold(0.0, f64::max),
        acceleration: acc,
        frontal: front.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        occipital: occ.iter().copied().fold(f64::INFINITY, f64::min),
    }
}

fn pct(a: f64, b: f64) -> f64 {
    100.0 * (a - b) / b.abs()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let h: f64 = args.get(1).map_or(Ok(0.008), |s| s.parse())?;
    let end: f64 = args.get(2).map_or(Ok(0.01), |s| s.parse())?;
    let steps: Vec<f64> = match args.get(3) {
        Some(s) => s.split(',').map(|x| x.parse()).collect::<Result<_, _>>()?,
        None => vec![1e-5, 2e-5, 5e-5, 1e-4, 2e-4],
    };
    let row = 1e-5;
    let dt = row / (row / default_mass_scaling_dt(h)).ceil();
    let per_row = (row / dt).round() as i32;
    for &s in &steps {
        let m = s / row;
        if (m - m.round()).abs() > 1e-9 || m < 1.0 {
            return Err(format!("communication step {s} s is not a multiple of 10 µs").into());
        }
    }

    // The library run.
    let mut config = ScenarioConfig::nahum(h);
    config.end_time = end;
    config.mass_scaling_dt = Some(dt);
    config.output.interval = row;
    config.output.vtu_interval = None;
    config.output.plots = false;
    let out = std::path::PathBuf::from("out/cosim_nahum");
    let clock = Instant::now();
    let lib = run(
        &config,
        &RunOptions {
            quiet: true,
            sample_interval: row,
            ..RunOptions::new(&out)
        },
    )?;
    let wall_lib = clock.elapsed().as_secs_f64();
    if let Some(why) = &lib.stopped {
        return Err(format!("the library run stopped: {why}").into());
    }
    let sensors = Csv::read(&out.join("sensors.csv"))?;
    let loads = Csv::read(&out.join("loads.csv"))?;
    let kin = Csv::read(&out.join("kinematics.csv"))?;
    let t_lib = sensors.column("time [s]")?;
    let f_lib = loads.column("force [N]")?;
    let front_lib = sensors.column("pressure frontal [Pa]")?;
    let occ_lib = sensors.column("pressure occipital [Pa]")?;
    let (vx, vy, vz) = (
        kin.column("skull cg vx [m/s]")?,
        kin.column("skull cg vy [m/s]")?,
        kin.column("skull cg vz [m/s]")?,
    );
    let v_lib: Vec<[f64; 3]> = (0..vx.len()).map(|k| [vx[k], vy[k], vz[k]]).collect();
    let sensor_peak = |name: &str| {
        lib.sensors
            .iter()
            .find(|s| s.name == name)
            .map(|s| (s.max.0, s.min.0))
            .ok_or_else(|| format!("no sensor {name} in the library run"))
    };
    let reference = Peaks {
        force: lib.peak_force.0,
        acceleration: lib.peak_acceleration.0,
        frontal: sensor_peak("frontal")?.0,
        occipital: sensor_peak("occipital")?.1,
    };

    // The impactor and the lumped law from the same case (mesh, placement, pad).
    let case = Case::prepare(&config)?;
    let imp = case
        .model
        .config()
        .impactor
        .clone()
        .ok_or("the nahum case has no impactor")?;
    let site = case
        .impact_site
        .ok_or("the nahum case has no impact site")?;
    let law = LumpedPad::from_impactor(&imp, &case.mesh.nodes, site)?;
    let est = law.rigid_estimate(imp.mass(), case.mass, norm(imp.velocity()), 1e-7)?;
    let radius = law.covering_radius(est.max_approach) + h;

    let mut fmu = Fmu::new("cosim_nahum")?;
    let params = [
        (vr::ELEMENT_SIZE, h),
        (vr::MASS_SCALING_TARGET, dt),
        (vr::IMPACT_SITE[0], site[0]),
        (vr::IMPACT_SITE[1], site[1]),
        (vr::IMPACT_SITE[2], site[2]),
        (vr::PATCH_RADIUS, radius),
    ];
    println!(
        "Nahum by co-simulation at h = {} mm: {} hexahedra, dt = {:.4} µs (mass scaling, added {:.3} %), end {} ms",
        h * 1e3,
        case.model.mesh().hex.len(),
        dt * 1e6,
        lib.added_mass_percent,
        end * 1e3
    );
    println!(
        "lumped pad: {} facing nodes; rigid-head bound: approach {:.1} mm, peak {:.2} kN; patch radius {:.1} mm",
        law.nodes().len(),
        est.max_approach * 1e3,
        est.peak_force * 1e-3,
        radius * 1e3
    );
    println!(
        "library (simulate nahum, rows every 10 µs, {:.0} s): peak force {:.3} kN, skull acceleration {:.1} g, frontal {:+.1} kPa, occipital {:+.1} kPa, impulse {:.3} N s",
        wall_lib,
        reference.force * 1e-3,
        reference.acceleration / STANDARD_GRAVITY,
        reference.frontal * 1e-3,
        reference.occipital * 1e-3,
        norm(lib.impulse)
    );
    println!();
    println!("| H (ms) | peak force (kN) | Δ % | peak accel. (g) | Δ % | frontal (kPa) | Δ % | occipital (kPa) | Δ % | Δ % vs library at the same points (F / a / fr / occ) | impulse (N s) | max approach (mm) | wall (s) |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut first = true;
    for &comm in &steps {
        if !first {
            check(fmi2Reset(fmu.c), "fmi2Reset")?;
        }
        first = false;
        // Same parameters: the built model is reused (no second meshing).
        fmu.initialise(&params, per_row, end)?;
        let got_dt = fmu.get(&[vr::TIME_STEP])?[0];
        if (got_dt - dt).abs() > 1e-12 * dt {
            return Err(format!("the FMU's step {got_dt} s is not the library's {dt} s").into());
        }
        let impactor = RigidImpactor {
            mass: imp.mass(),
            position: imp.position(),
            velocity: imp.velocity(),
        };
        let coupled = CoupledImpact::new(law.clone(), impactor, 0.0, comm, end)?;
        let (mut t, mut vel, mut front, mut occ) = (vec![], vec![], vec![], vec![]);
        let clock = Instant::now();
        let result = coupled.run(&mut fmu, |f, s| {
            let v = f.get(&[
                vr::HEAD_VELOCITY[0],
                vr::HEAD_VELOCITY[1],
                vr::HEAD_VELOCITY[2],
                vr::SENSOR_PRESSURE[0],
                vr::SENSOR_PRESSURE[2],
            ])?;
            t.push(s.solver_time);
            vel.push([v[0], v[1], v[2]]);
            front.push(v[3]);
            occ.push(v[4]);
            Ok(())
        });
        let wall = clock.elapsed().as_secs_f64();
        let run = result?;
        let force: Vec<f64> = run.samples.iter().map(|s| s.force).collect();
        let co = peaks(&t, &force, &vel, &front, &occ);
        // The library sampled at the same communication points (every m-th row).
        let m = (comm / row).round() as usize;
        let idx: Vec<usize> = (0..t_lib.len()).step_by(m).collect();
        let pick = |v: &[f64]| idx.iter().map(|&k| v[k]).collect::<Vec<f64>>();
        let same = peaks(
            &pick(&t_lib),
            &pick(&f_lib),
            &idx.iter().map(|&k| v_lib[k]).collect::<Vec<_>>(),
            &pick(&front_lib),
            &pick(&occ_lib),
        );
        let lost = run.impactor_momentum_lost();
        let mom_err = norm([0, 1, 2].map(|c| lost[c] - run.impulse[c])) / norm(run.impulse);
        println!(
            "| {:.2} | {:.3} | {:+.1} | {:.1} | {:+.1} | {:+.1} | {:+.1} | {:+.1} | {:+.1} | {:+.1} / {:+.1} / {:+.1} / {:+.1} | {:.3} | {:.1} | {:.0} |",
            comm * 1e3,
            co.force * 1e-3,
            pct(co.force, reference.force),
            co.acceleration / STANDARD_GRAVITY,
            pct(co.acceleration, reference.acceleration),
            co.frontal * 1e-3,
            pct(co.frontal, reference.frontal),
            co.occipital * 1e-3,
            pct(co.occipital, reference.occipital),
            pct(co.force, same.force),
            pct(co.acceleration, same.acceleration),
            pct(co.frontal, same.frontal),
            pct(co.occipital, same.occipital),
            norm(run.impulse),
            run.max_approach() * 1e3,
            wall
        );
        if mom_err > 1e-12 {
            return Err(format!("impactor momentum loss and impulse differ by {mom_err:e}").into());
        }
        let reach = law.covering_radius(run.max_approach());
        if reach > radius {
            println!(
                "  warning: the pad reached nodes {:.1} mm from the site, beyond the patch radius",
                reach * 1e3
            );
        }
    }
    Ok(())
}
