//! The library run of a co-simulation case, for comparing an FMU host against: reads the
//! input table (CSV: `t_s,fx_N,fy_N,fz_N,p_Pa`, one row per communication point
//! t_k = k h from 0), drives [`HeadSimulation`] through the same communication points as
//! fmpy's co-simulation loop (DoStep(t_k, t_{k+1} − t_k), inputs set before each step)
//! and prints the outputs at every point as CSV.
//!
//! `cargo run --release --example cosim_reference -- <input.csv> <element size m> <h s> <stop s>`

use headmodel::cosim::{vr, HeadSimulation, VarType, VARIABLES};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 5 {
        return Err("usage: cosim_reference <input.csv> <element size m> <h s> <stop s>".into());
    }
    let text = std::fs::read_to_string(&args[1])?;
    let mut rows: Vec<[f64; 5]> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 || line.trim().is_empty() {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .map(|s| s.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{} line {}: {e}", args[1], i + 1))?;
        if v.len() != 5 {
            return Err(format!("{} line {}: 5 columns expected", args[1], i + 1).into());
        }
        rows.push([v[0], v[1], v[2], v[3], v[4]]);
    }
    let h_elem: f64 = args[2].parse()?;
    let h: f64 = args[3].parse()?;
    let stop: f64 = args[4].parse()?;
    let outputs: Vec<_> = VARIABLES
        .iter()
        .filter(|v| v.causality == headmodel::cosim::variables::Causality::Output)
        .collect();
    let mut sim = HeadSimulation::new("reference", None);
    sim.set_reals(&[(vr::ELEMENT_SIZE, h_elem)])?;
    sim.setup_experiment(0.0, Some(stop))?;
    let set = |sim: &mut HeadSimulation, k: usize| -> Result<(), Box<dyn std::error::Error>> {
        let r = rows.get(k).ok_or_else(|| format!("no input row {k}"))?;
        sim.set_reals(&[
            (vr::FORCE[0], r[1]),
            (vr::FORCE[1], r[2]),
            (vr::FORCE[2], r[3]),
            (vr::BLAST_PRESSURE, r[4]),
        ])?;
        Ok(())
    };
    set(&mut sim, 0)?;
    sim.enter_initialization_mode()?;
    sim.exit_initialization_mode()?;
    let names: Vec<&str> = outputs.iter().map(|v| v.name).collect();
    println!("time,{}", names.join(","));
    let print = |sim: &mut HeadSimulation, t: f64| -> Result<(), Box<dyn std::error::Error>> {
        let mut line = format!("{t:e}");
        for v in &outputs {
            let x = match v.ty {
                VarType::Real => sim.get_real(v.vr)?,
                _ => sim.get_integer(v.vr)? as f64,
            };
            line.push_str(&format!(",{x:e}"));
        }
        println!("{line}");
        Ok(())
    };
    print(&mut sim, 0.0)?;
    let n = (stop / h).round() as usize;
    let mut t = 0.0;
    for k in 0..n {
        set(&mut sim, k)?;
        let next = (k + 1) as f64 * h;
        sim.do_step(t, next - t)?;
        t = next;
        print(&mut sim, t)?;
    }
    Ok(())
}
