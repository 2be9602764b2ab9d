//! Benchmark: time of each stage of the default-head build (median of 3 runs).
//!
//! `cargo bench --bench default_head` (needs the exported inputs in `build/inputs`, or
//! `HEADMODEL_INPUTS`).

use std::path::PathBuf;
use std::time::Instant;

use headmodel::anatomy::{build_default_head, HeadInputs, HeadOptions};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let dir = std::env::var_os("HEADMODEL_INPUTS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("build/inputs"));
    let t = Instant::now();
    let inputs = match HeadInputs::load(&dir) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("default_head bench: {e}");
            std::process::exit(2);
        }
    };
    let load = t.elapsed().as_secs_f64();
    let runs = 3;
    let mut stages: Vec<(&'static str, Vec<f64>)> = Vec::new();
    let mut totals = Vec::new();
    for _ in 0..runs {
        let t = Instant::now();
        let head = build_default_head(&inputs, &HeadOptions::default()).expect("build");
        totals.push(t.elapsed().as_secs_f64());
        for (n, (name, d)) in head.timings.iter().enumerate() {
            if stages.len() <= n {
                stages.push((name, Vec::new()));
            }
            stages[n].1.push(d.as_secs_f64());
        }
    }
    println!(
        "default head build, {} threads, median of {runs} runs",
        rayon::current_num_threads()
    );
    println!("{:<22} {:>9}", "stage", "s");
    println!("{:<22} {:>9.3}", "load inputs (once)", load);
    for (name, v) in stages {
        println!("{:<22} {:>9.3}", name, median(v));
    }
    println!("{:<22} {:>9.3}", "total build", median(totals));
}
