//! Mesh-convergence study of the Nahum case on the default head (validation.md: the peak
//! sensor pressures should change by less than a few percent between the two finest
//! meshes).
//!
//! `cargo run --release --example mesh_convergence [-- <sizes in mm, comma-separated> [<simulated ms>]]`
//! (default 10,8,6 mm and the full 20 ms). For each element size it runs the Nahum preset
//! (impactor, mass scaling 0.55 µs × h/6 mm, no VTU series or figures) and prints the
//! elements, time step, added mass, wall time, peak force and acceleration and the peak
//! pressure at each sensor, then the change of each peak between consecutive sizes (%).

use headmodel::scenario::{run, RunOptions, ScenarioConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let sizes: Vec<f64> = match args.first() {
        Some(s) => s
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()?,
        None => vec![10.0, 8.0, 6.0],
    };
    let ms: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(20.0);
    println!("Nahum case, {ms} ms, default head; peaks in kPa (sensors), kN, g");
    println!(
        "{:>5} {:>8} {:>7} {:>7} {:>7} {:>7} {:>6} {:>10} {:>10} {:>10} {:>10}",
        "h mm",
        "elements",
        "dt µs",
        "added%",
        "wall s",
        "F kN",
        "a g",
        "frontal+",
        "parietal+",
        "occip.−",
        "p.fossa−"
    );
    let mut rows: Vec<[f64; 6]> = Vec::new();
    for &h in &sizes {
        let mut c = ScenarioConfig::nahum(h * 1e-3);
        c.end_time = ms * 1e-3;
        c.output.vtu_interval = None;
        c.output.plots = false;
        let dir = tempfile::tempdir()?;
        let mut o = RunOptions::new(dir.path());
        o.quiet = true;
        let s = run(&c, &o)?;
        if let Some(why) = &s.stopped {
            println!("{h:>5} stopped: {why}");
            continue;
        }
        let peak = |name: &str, max: bool| {
            s.sensors
                .iter()
                .find(|p| p.name == name)
                .map_or(f64::NAN, |p| if max { p.max.0 } else { p.min.0 })
                * 1e-3
        };
        let r = [
            s.peak_force.0 * 1e-3,
            s.peak_acceleration.0 / headmodel::injury::kinematics::STANDARD_GRAVITY,
            peak("frontal", true),
            peak("parietal", true),
            peak("occipital", false),
            peak("posterior_fossa", false),
        ];
        println!(
            "{:>5.1} {:>8} {:>7.3} {:>7.3} {:>7.1} {:>7.2} {:>6.1} {:>10.1} {:>10.1} {:>10.1} {:>10.1}",
            h,
            s.elements,
            s.dt * 1e6,
            s.added_mass_percent,
            s.wall_time_total,
            r[0],
            r[1],
            r[2],
            r[3],
            r[4],
            r[5]
        );
        rows.push(r);
    }
    println!(
        "change between consecutive sizes (%): F, a, frontal, parietal, occipital, posterior fossa"
    );
    for w in rows.windows(2) {
        let d: Vec<String> = (0..6)
            .map(|k| format!("{:+.1}", 100.0 * (w[1][k] - w[0][k]) / w[0][k].abs()))
            .collect();
        println!("  {}", d.join("  "));
    }
    Ok(())
}
