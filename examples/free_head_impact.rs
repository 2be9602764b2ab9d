//! Free-head frontal impact on the default head (validation.md, Nahum experiment 37 as a
//! prescribed force): the default head meshed at 6 mm, a half-sine force pulse of 7.9 kN
//! peak over 6 ms, direction (0, −cos 45°, −sin 45°) (posterior–inferior, RAS), shared by
//! the exterior nodes within 15 mm of the impact site (a 30 mm patch) on the forehead; no
//! boundary conditions. Runs the first 2 ms (the stable step of the voxel hexahedra is
//! small) and prints the time step, the number of steps, the wall time, the energy account
//! and the head's momentum against the delivered impulse.
//!
//! `cargo run --release --example free_head_impact [-- <simulated ms> <element mm> <patch radius mm>]`

use std::time::Instant;

use headmodel::anatomy::{default_head, StructureTable};
use headmodel::material::MaterialLibrary;
use headmodel::mesh::{build_mesh, MeshOptions};
use headmodel::solver::loads::{ForceHistory, ForcePatch};
use headmodel::solver::{from_mesh, SolverConfig, SolverError};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let t_end_ms: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(2.0);
    let h_mm: f64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(6.0);
    let (h, t_end) = (h_mm * 1e-3, t_end_ms * 1e-3);
    let peak = 7.9e3; // N
    let duration = 6e-3; // s
    let radius = args
        .get(3)
        .map(|s| s.parse::<f64>())
        .transpose()?
        .unwrap_or(15.0)
        * 1e-3;
    let c45 = std::f64::consts::FRAC_1_SQRT_2;
    let dir = [0.0, -c45, -c45];

    let t0 = Instant::now();
    let table = StructureTable::default_table();
    let lib = MaterialLibrary::default();
    let (labels, compartments) = default_head()?;
    let (mesh, report) = build_mesh(
        &labels,
        Some(&compartments),
        &table,
        &MeshOptions::with_element_size(h),
    )?;
    println!(
        "mesh at h = {h_mm} mm: {} hex8, {} nodes, {} exterior facets, {} shells ({:.1} s)",
        mesh.solids.len(),
        mesh.nodes.len(),
        mesh.exterior.len(),
        mesh.shells.len(),
        t0.elapsed().as_secs_f64()
    );
    for w in &report.warnings {
        println!("  mesh warning: {w}");
    }
    let input = from_mesh(&mesh, &lib, &table)?;
    println!("materials:");
    for ((key, n, vol), s) in input.summary.materials.iter().zip(&input.materials) {
        use headmodel::material::SolidMaterial;
        println!(
            "  {key:<18} {n:>7} elements  {:>9.2} cm³  {:>7.4} kg  c = {:>7.1} m/s",
            vol * 1e6,
            vol * s.density(),
            s.wave_speed()
        );
    }
    println!(
        "  {} elements with a material axis; {} shells skipped (no shell element yet): {:?}",
        input.summary.elements_with_axis,
        input.summary.skipped_shell_count(),
        input.summary.skipped_shells
    );
    let hex_structure = mesh.structure.clone();
    let (model, mut state) = input.into_model(SolverConfig::default())?;
    let mass_total: f64 = model.mass().iter().sum();
    let (stable, kind, element) = model.stable_time_step(&state.displacement);
    let crit = table
        .by_id(hex_structure[element])
        .map(|s| s.key.clone())
        .unwrap_or_default();
    let dt = model.dt();
    println!(
        "head mass {mass_total:.4} kg; stable step {:.4} µs ({kind} element {element}, {crit}); dt = {:.4} µs (safety 0.9), no mass scaling",
        stable * 1e6,
        dt * 1e6
    );

    // Impact site: the exterior node farthest along −dir among those within h of the line
    // through the mass centre along dir (the forehead, frontal bone).
    let mut centre = [0.0; 3];
    for (x, m) in mesh.nodes.iter().zip(model.mass()) {
        for c in 0..3 {
            centre[c] += m * x[c] / mass_total;
        }
    }
    let mut on_surface = vec![false; mesh.nodes.len()];
    for f in &mesh.exterior {
        for &n in &f.nodes {
            on_surface[n as usize] = true;
        }
    }
    let mut site = None::<([f64; 3], f64)>;
    for (x, _) in mesh.nodes.iter().zip(&on_surface).filter(|(_, &s)| s) {
        let r = [x[0] - centre[0], x[1] - centre[1], x[2] - centre[2]];
        let s = -(r[0] * dir[0] + r[1] * dir[1] + r[2] * dir[2]);
        let off = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2] - s * s)
            .max(0.0)
            .sqrt();
        if off <= h && s > site.map_or(f64::NEG_INFINITY, |v| v.1) {
            site = Some((*x, s));
        }
    }
    let (site, _) = site.ok_or("no exterior node on the impact line")?;
    let history = ForceHistory::half_sine(dir.map(|c| peak * c), 0.0, duration)?;
    let patch = ForcePatch::new(&mesh.nodes, &mesh.exterior, site, radius, history)?;
    println!(
        "mass centre {:.1?} mm; impact site {:.1?} mm; patch {} nodes, {:.2} cm²",
        centre.map(|c| c * 1e3),
        site.map(|c| c * 1e3),
        patch.nodes.len(),
        patch.area() * 1e4
    );

    let steps = (t_end / dt).ceil() as u64;
    let threads = rayon::current_num_threads();
    println!(
        "running {steps} steps to {:.3} ms on {threads} threads",
        steps as f64 * dt * 1e3
    );
    let mut scratch = model.scratch();
    let mut impulse = [0.0; 3]; // leapfrog impulse Σ Δt_v F(t_n)
    let chunk = (steps / 10).max(1);
    let t_run = Instant::now();
    let mut done = 0;
    while done < steps {
        let n = chunk.min(steps - done);
        let res = model.run(&mut state, &mut scratch, n, |t, f| {
            patch.apply(t, f);
            let w = if t == 0.0 { 0.5 * dt } else { dt };
            let ft = patch.history.value(t);
            for c in 0..3 {
                impulse[c] += w * ft[c];
            }
        });
        if let Err(e) = res {
            if let SolverError::InvertedElement { element, .. }
            | SolverError::NonFiniteElement { element, .. } = &e
            {
                let key = table
                    .by_id(hex_structure[*element])
                    .map(|s| s.key.clone())
                    .unwrap_or_default();
                let near = patch
                    .nodes
                    .iter()
                    .any(|n| model.mesh().hex[*element].contains(n));
                println!(
                    "  stopped: {e} (structure {key}, {} the patch) after {:.1} s",
                    if near { "touching" } else { "not touching" },
                    t_run.elapsed().as_secs_f64()
                );
            }
            return Err(e.into());
        }
        done += n;
        let e = state.energies;
        println!(
            "  t = {:.3} ms  K = {:.4e} J  W_int = {:.4e} J  hourglass = {:.3e} J  W_ext = {:.4e} J  balance error {:.2e} %",
            state.time() * 1e3,
            e.kinetic,
            e.internal,
            e.hourglass,
            e.external,
            e.balance_error_percent()
        );
    }
    let wall = t_run.elapsed().as_secs_f64();
    let ne = model.mesh().hex.len() as f64;
    println!(
        "wall {wall:.2} s: {:.3} M element-cycles/s ({:.3} M per thread)",
        ne * steps as f64 / wall / 1e6,
        ne * steps as f64 / wall / 1e6 / threads as f64
    );
    let mut p = [0.0; 3];
    let mut umax: f64 = 0.0;
    let mut imax = 0;
    for (i, ((v, u), &m)) in state
        .velocity
        .iter()
        .zip(&state.displacement)
        .zip(model.mass())
        .enumerate()
    {
        for c in 0..3 {
            p[c] += m * v[c];
        }
        let un = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
        if un > umax {
            (umax, imax) = (un, i);
        }
    }
    // Closed form ∫_0^t F0 sin(π s/T) ds = F0 T/π (1 − cos(π t/T)) at the last half step.
    let t_half = state.time() - 0.5 * dt;
    let closed = peak * duration / std::f64::consts::PI
        * (1.0 - (std::f64::consts::PI * t_half / duration).cos());
    let pn = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    let inorm =
        (impulse[0] * impulse[0] + impulse[1] * impulse[1] + impulse[2] * impulse[2]).sqrt();
    println!(
        "momentum {:.6?} N·s (|p| {pn:.6e}); leapfrog impulse {:.6?} (|I| {inorm:.6e}); relative difference {:.2e}; closed-form |∫F dt| to t − Δt/2 = {closed:.6e}",
        p,
        impulse,
        ((p[0] - impulse[0]).powi(2) + (p[1] - impulse[1]).powi(2) + (p[2] - impulse[2]).powi(2))
            .sqrt()
            / inorm
    );
    println!(
        "rigid-body estimate: head velocity {:.4} m/s along the force; mean acceleration at the end F/M = {:.1} g; max displacement {:.3} mm",
        pn / mass_total,
        peak * (std::f64::consts::PI * state.time() / duration).sin() / mass_total / 9.81,
        umax * 1e3
    );
    let x = mesh.nodes[imax];
    let dist =
        ((x[0] - site[0]).powi(2) + (x[1] - site[1]).powi(2) + (x[2] - site[2]).powi(2)).sqrt();
    let mut near: Vec<&str> = mesh
        .node_sets
        .iter()
        .filter(|s| s.ids.binary_search(&(imax as u32)).is_ok())
        .map(|s| s.name.as_str())
        .collect();
    near.dedup();
    println!(
        "max displacement at node {imax} ({} the patch, {:.1} mm from the site, in {near:?}); mean displacement of the patch nodes {:.3} mm",
        if patch.nodes.contains(&(imax as u32)) { "in" } else { "outside" },
        dist * 1e3,
        patch
            .nodes
            .iter()
            .map(|&n| {
                let u = state.displacement[n as usize];
                (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt()
            })
            .sum::<f64>()
            / patch.nodes.len() as f64
            * 1e3
    );
    Ok(())
}
