//! Benchmark: the Nahum case on the default head at 6 and 4 mm.
//!
//! `cargo bench --bench scenario [-- <simulated ms>]` (default 2 ms of the 20 ms case, so
//! that the two sizes take minutes, not hours). Prints, per element size and for 1 and 2
//! threads: elements, time step, steps, wall time of the stepping loop, element-cycles per
//! second (elements × steps / wall time) and per core, and the share of the loop spent on
//! injury sampling and output writing (the target: under 10 %). Each figure is the
//! median of 3 runs.

use headmodel::scenario::{run, RunOptions, ScenarioConfig};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let ms: f64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(2.0);
    println!("Nahum case, {ms} ms simulated, VTU frames every 1 ms, CSV rows every 0.1 ms, injury sampled every 10 µs");
    println!(
        "{:>5} {:>7} {:>8} {:>7} {:>7} {:>9} {:>12} {:>12} {:>10}",
        "h mm",
        "threads",
        "elements",
        "dt µs",
        "steps",
        "loop s",
        "Mcycles/s",
        "per core",
        "tracking %"
    );
    for h in [6.0, 4.0] {
        for threads in [1usize, 2] {
            let mut c = ScenarioConfig::nahum(h * 1e-3);
            c.end_time = ms * 1e-3;
            c.threads = threads;
            c.output.plots = false;
            let (mut wall, mut rate, mut share) = (vec![], vec![], vec![]);
            let mut last = None;
            for _ in 0..3 {
                let dir = tempfile::tempdir().expect("temp dir");
                let mut o = RunOptions::new(dir.path());
                o.quiet = true;
                let s = run(&c, &o).expect("the Nahum case runs");
                wall.push(s.wall_time_loop);
                rate.push(s.element_cycles_per_second);
                share.push(s.tracking_share_percent);
                last = Some(s);
            }
            let s = last.expect("three runs");
            let r = median(rate);
            println!(
                "{:>5.0} {:>7} {:>8} {:>7.4} {:>7} {:>9.2} {:>12.3} {:>12.3} {:>10.2}{}",
                h,
                threads,
                s.elements,
                s.dt * 1e6,
                s.steps,
                median(wall),
                r * 1e-6,
                r * 1e-6 / threads as f64,
                median(share),
                s.stopped
                    .map(|e| format!("  (stopped: {e})"))
                    .unwrap_or_default()
            );
        }
    }
}
