//! Free-head frontal impact on the default head (validation.md, Nahum experiment 37): the
//! default head meshed at 6 mm, no boundary conditions, impact direction
//! d = (0, −cos 45°, −sin 45°) (posterior–inferior, RAS) at the forehead site found by
//! [`impact_site`].
//!
//! - `impactor` (default): a rigid 5.59 kg impactor at 9.94 m/s with the padded flat face
//!   [`PadLaw::nahum`], just touching the head at t = 0; the force is an output.
//! - `patch`: the prescribed 7.9 kN, 6 ms half-sine force shared by the exterior nodes
//!   within `radius` of the site.
//!
//! Selective mass scaling to `dt` (µs) keeps the step; the run prints the time step, the
//! steps, the wall time, the contact force peak and its time, the pulse duration, the
//! impulse against the head's momentum, the energy account and its error, and the added
//! mass.
//!
//! `cargo run --release --example free_head_impact -- [impactor|patch] [ms=20] [h=6] [dt=0.55] [radius=15]`
//! (`ms` simulated milliseconds, `h` element size mm, `dt` target step µs, 0 for none,
//! `radius` patch radius mm; `pad_e=` (kPa) and `pad_c=` (s/m) override the pad's modulus and
//! damping; `retime=0` keeps the step fixed instead of lowering it, every 1 ms, to the
//! stable step of the deformed mesh when that falls below it).

use std::time::Instant;

use headmodel::anatomy::{default_head, StructureTable};
use headmodel::material::MaterialLibrary;
use headmodel::mesh::{build_mesh, MeshOptions};
use headmodel::solver::loads::{ForceHistory, ForcePatch};
use headmodel::solver::{
    added_mass_per_structure, from_mesh, hourglass_per_structure, impact_site, Impactor,
    MassScaling, Model, PadLaw, SolverConfig, SolverError, SolverState,
};

/// Impactor of the Nahum experiment (validation.md).
const IMPACTOR_MASS: f64 = 5.59; // kg
const IMPACTOR_SPEED: f64 = 9.94; // m/s

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Pulse of the impactor against the head taken as one rigid body of mass `head_mass`
/// (the same contact code, all head nodes moving together): (peak force N, its time s,
/// contact duration s, impulse N·s).
fn rigid_estimate(
    imp: &Impactor,
    nodes: &[[f64; 3]],
    head_mass: f64,
    dt: f64,
) -> (f64, f64, f64, f64) {
    let mut st = imp.initial_state();
    let mut u = vec![[0.0; 3]; nodes.len()];
    let mut v = vec![[0.0; 3]; nodes.len()];
    let mut f = vec![[0.0; 3]; imp.nodes().len()];
    let (mut uh, mut vh) = ([0.0; 3], [0.0; 3]);
    let (mut peak, mut t_peak, mut first, mut last, mut impulse) = (0.0, 0.0, None, 0.0, 0.0);
    let d = imp.velocity().map(|c| c / norm(imp.velocity()));
    for n in 0..2_000_000u64 {
        let t = n as f64 * dt;
        for &k in imp.nodes() {
            u[k as usize] = uh;
            v[k as usize] = vh;
        }
        let force = imp.contact_forces(&mut st, nodes, &u, &v, &mut f);
        let fm = norm(force);
        let dtv = if n == 0 { 0.5 * dt } else { dt };
        impulse += dtv * dot(force, d);
        if fm > 0.0 {
            first.get_or_insert(t);
            last = t;
        } else if first.is_some() {
            break;
        }
        if fm > peak {
            (peak, t_peak) = (fm, t);
        }
        for c in 0..3 {
            vh[c] += dtv * force[c] / head_mass;
            uh[c] += dt * vh[c];
            st.velocity[c] -= dtv * force[c] / imp.mass();
            st.position[c] += dt * st.velocity[c];
        }
    }
    (peak, t_peak, last - first.unwrap_or(0.0), impulse)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut use_patch = false;
    let mut retime = true;
    let mut pad = PadLaw::nahum();
    let (mut t_end_ms, mut h_mm, mut dt_us, mut radius_mm) = (20.0, 6.0, 0.55, 15.0);
    for a in std::env::args().skip(1) {
        match a.split_once('=') {
            None if a == "patch" => use_patch = true,
            None if a == "impactor" => use_patch = false,
            Some(("ms", v)) => t_end_ms = v.parse()?,
            Some(("h", v)) => h_mm = v.parse()?,
            Some(("dt", v)) => dt_us = v.parse()?,
            Some(("radius", v)) => radius_mm = v.parse()?,
            Some(("retime", v)) => retime = v != "0",
            Some(("pad_e", v)) => pad.modulus = v.parse::<f64>()? * 1e3,
            Some(("pad_c", v)) => pad.damping = v.parse()?,
            _ => return Err(format!("unknown argument {a:?} (see the example's doc)").into()),
        }
    }
    let (h, t_end) = (h_mm * 1e-3, t_end_ms * 1e-3);
    let c45 = std::f64::consts::FRAC_1_SQRT_2;
    let dir = [0.0, -c45, -c45];

    let t0 = Instant::now();
    let table = StructureTable::default_table();
    let lib = MaterialLibrary::default();
    let (labels, compartments) = default_head()?;
    let (mesh, _report) = build_mesh(
        &labels,
        Some(&compartments),
        &table,
        &MeshOptions::with_element_size(h),
    )?;
    println!(
        "mesh at h = {h_mm} mm: {} hex8, {} nodes, {} exterior facets ({:.1} s)",
        mesh.solids.len(),
        mesh.nodes.len(),
        mesh.exterior.len(),
        t0.elapsed().as_secs_f64()
    );
    let input = from_mesh(&mesh, &lib, &table)?;
    println!(
        "  {} membrane shells simulated, {} skipped {:?}",
        input.summary.shell_count(),
        input.summary.skipped_shell_count(),
        input.summary.skip_reasons
    );
    let hex_structure = mesh.structure.clone();
    let mut config = SolverConfig::default();
    if dt_us > 0.0 {
        config.mass_scaling = Some(MassScaling::to_target(dt_us * 1e-6));
    }
    // The nodal masses (for the mass centre) from a model without the impactor.
    let (probe, _) = input.clone().into_model(config.clone())?;
    let head_mass: f64 = probe.mass().iter().sum();
    let site = impact_site(&mesh.nodes, &mesh.exterior, probe.mass(), dir, h)?;
    println!(
        "head mass {head_mass:.4} kg (with added mass); mass centre {:.1?} mm; impact site node {} at {:.1?} mm",
        site.centre.map(|c| c * 1e3),
        site.node,
        site.point.map(|c| c * 1e3)
    );
    let impactor = if use_patch {
        None
    } else {
        let imp = Impactor::touching(
            IMPACTOR_MASS,
            IMPACTOR_SPEED,
            dir,
            site.point,
            None,
            pad,
            &mesh.nodes,
            &mesh.exterior,
        )?;
        let pad = imp.pad();
        println!(
            "impactor {IMPACTOR_MASS} kg at {IMPACTOR_SPEED} m/s, flat face at {:.1?} mm; pad: p = E (g/h)^k max(0, 1 + c ġ), E = {} kPa, h = {} mm, k = {}, c = {} s/m",
            imp.position().map(|c| c * 1e3),
            pad.modulus * 1e-3,
            pad.thickness * 1e3,
            pad.exponent,
            pad.damping
        );
        let (peak, tp, dur, imp_r) = rigid_estimate(&imp, &mesh.nodes, head_mass, probe.dt());
        println!(
            "  rigid-head estimate: peak {:.3} kN at {:.3} ms, contact {:.3} ms, impulse {imp_r:.2} N·s",
            peak * 1e-3,
            tp * 1e3,
            dur * 1e3
        );
        Some(imp)
    };
    config.impactor = impactor;
    let (mut model, mut state) = input.into_model(config)?;
    let mass_total: f64 = model.mass().iter().sum();
    let dt = model.dt();
    match model.mass_scaling() {
        Some(r) => {
            println!(
                "mass scaling to dt = {:.4} µs (natural {:.4} µs): {} elements scaled, added {:.4} g = {:.4} % of {:.4} kg (max density ratio {:.2})",
                r.target_dt * 1e6,
                r.natural_dt * 1e6,
                r.scaled_elements(),
                r.added_mass * 1e3,
                100.0 * r.added_fraction,
                r.original_mass,
                r.max_density_ratio
            );
            let per = added_mass_per_structure(&mesh, &table, &model)?;
            let mut per: Vec<_> = per.into_iter().filter(|(_, m)| *m > 0.0).collect();
            per.sort_by(|a, b| b.1.total_cmp(&a.1));
            for (k, m) in per.iter().take(5) {
                println!("  added {:.4} g in {k}", m * 1e3);
            }
            for w in &r.warnings {
                println!("  warning: {w}");
            }
        }
        None => println!("dt = {:.4} µs (safety 0.9), no mass scaling", dt * 1e6),
    }
    if let Some(imp) = &model_impactor(&model) {
        println!(
            "  pad stability at g = h/2, ġ = v0: max dp/dg A Δt²/(4m) = {:.3e} (stable ≤ 1)",
            imp.max_stable_stiffness_ratio(
                model.mass(),
                dt,
                0.5 * imp.pad().thickness,
                IMPACTOR_SPEED
            )
        );
    }

    let patch = if use_patch {
        let history = ForceHistory::half_sine(dir.map(|c| 7.9e3 * c), 0.0, 6e-3)?;
        let p = ForcePatch::new(
            &mesh.nodes,
            &mesh.exterior,
            site.point,
            radius_mm * 1e-3,
            history,
        )?;
        println!(
            "force patch: 7.9 kN half-sine over 6 ms on {} nodes, {:.2} cm²",
            p.nodes.len(),
            p.area() * 1e4
        );
        Some(p)
    } else {
        None
    };

    let threads = rayon::current_num_threads();
    println!(
        "running to {:.3} ms with steps of {:.4} µs on {threads} threads",
        t_end * 1e3,
        dt * 1e6
    );
    let mut scratch = model.scratch();
    let mut impulse = [0.0; 3]; // leapfrog impulse Σ Δt_v F(t_n) on the head
    let (mut peak, mut t_peak, mut first, mut last) = (0.0, 0.0, None::<f64>, 0.0);
    let mut at_peak = (0u32, 0.0, 0.0); // contact nodes, area m², largest penetration m
    let mut history: Vec<(f64, f64)> = Vec::new(); // (t, |F|)
    let mut next_print = 0.0;
    let (mut hg_max, mut hg_max_t, mut hg_max_wint) = (0.0, 0.0, 0.0);
    let mut hg_structures = Vec::new();
    let mut min_stable = f64::INFINITY;
    let t_run = Instant::now();
    while state.time() < t_end - 0.5 * model.dt() {
        let dt = model.dt();
        let chunk = ((1e-4 / dt).round() as u64).max(1); // output every ~0.1 ms
        let left = ((t_end - state.time()) / dt - 0.5).ceil().max(1.0) as u64;
        let mut res = Ok(());
        for _ in 0..chunk.min(left) {
            // The step's velocity weight (variable-step leapfrog, see Model::step).
            let w = if state.step == 0 {
                0.5 * dt
            } else if state.step == state.segment_start {
                0.5 * (state.previous_dt + dt)
            } else {
                dt
            };
            let t = state.time();
            if let Some(p) = &patch {
                let fe = scratch.external_mut();
                fe.fill([0.0; 3]);
                p.apply(t, fe);
            }
            res = model.step(&mut state, &mut scratch);
            if res.is_err() {
                break;
            }
            let f = match &patch {
                Some(p) => p.history.value(t),
                None => state.impactor.map_or([0.0; 3], |i| i.force),
            };
            for c in 0..3 {
                impulse[c] += w * f[c];
            }
            let fm = norm(f);
            history.push((t, fm));
            if fm > 0.0 {
                first.get_or_insert(t);
                last = t;
            }
            if fm > peak {
                (peak, t_peak) = (fm, t);
                if let Some(i) = state.impactor {
                    at_peak = (i.contact_nodes, i.contact_area, i.max_penetration);
                }
            }
        }
        if let Err(e) = res.and_then(|_| model.check(&state, &scratch)) {
            let loaded: Vec<u32> = match (&patch, &model.config().impactor) {
                (Some(p), _) => p.nodes.clone(),
                (None, Some(i)) => i.nodes().to_vec(),
                (None, None) => Vec::new(),
            };
            report_failure(
                &e,
                &model,
                &hex_structure,
                &table,
                &loaded,
                t_run.elapsed().as_secs_f64(),
            );
            return Err(e.into());
        }
        if state.energies.hourglass > hg_max {
            (hg_max, hg_max_t, hg_max_wint) = (
                state.energies.hourglass,
                state.time(),
                state.energies.internal,
            );
            let mut per: Vec<(String, f64)> =
                hourglass_per_structure(&mesh, &table, &model, &scratch)?
                    .into_iter()
                    .collect();
            per.sort_by(|a, b| b.1.total_cmp(&a.1));
            hg_structures = per;
        }
        let done = state.time() >= t_end - 0.5 * model.dt();
        if state.time() + 0.5 * dt >= next_print || done {
            next_print += 1e-3;
            print_line(&state);
            // The stable step of the deformed mesh; lower the step when it fell below.
            let (stable, kind, element) = model.stable_time_step(&state.displacement);
            min_stable = min_stable.min(stable);
            if retime {
                let old = model.dt();
                let new = model.update_time_step(&mut state)?;
                if new < old {
                    println!(
                        "  step lowered to {:.4} µs (deformed {kind} element {element})",
                        new * 1e6
                    );
                }
            }
        }
    }
    let steps = state.step;
    let wall = t_run.elapsed().as_secs_f64();
    let ne = model.mesh().hex.len() as f64;
    println!(
        "wall {wall:.1} s for {steps} steps: {:.3} M element-cycles/s ({:.3} M per thread)",
        ne * steps as f64 / wall / 1e6,
        ne * steps as f64 / wall / 1e6 / threads as f64
    );
    let mut p = [0.0; 3];
    for (v, &m) in state.velocity.iter().zip(model.mass()) {
        for c in 0..3 {
            p[c] += m * v[c];
        }
    }
    if patch.is_none() {
        let ist = state.impactor.expect("impactor state");
        let p_imp = ist.velocity.map(|c| IMPACTOR_MASS * c);
        let p0 = IMPACTOR_SPEED * IMPACTOR_MASS;
        println!(
            "contact force peak {:.3} kN at {:.3} ms; contact from {:.3} to {:.3} ms: pulse {:.3} ms",
            peak * 1e-3,
            t_peak * 1e3,
            first.unwrap_or(0.0) * 1e3,
            last * 1e3,
            (last - first.unwrap_or(0.0)) * 1e3
        );
        println!(
            "  at the peak: {} nodes in contact, loaded area {:.2} cm² (mean pressure {:.1} kPa), largest pad penetration {:.2} mm",
            at_peak.0,
            at_peak.1 * 1e4,
            peak / at_peak.1.max(1e-12) * 1e-3,
            at_peak.2 * 1e3
        );
        for frac in [0.05, 0.1, 0.5] {
            let above: Vec<f64> = history
                .iter()
                .filter(|(_, f)| *f > frac * peak)
                .map(|(t, _)| *t)
                .collect();
            if let (Some(a), Some(b)) = (above.first(), above.last()) {
                println!(
                    "  force above {:.0} % of the peak from {:.3} to {:.3} ms: {:.3} ms",
                    100.0 * frac,
                    a * 1e3,
                    b * 1e3,
                    (b - a) * 1e3
                );
            }
        }
        println!(
            "impactor: displacement {:.2} mm along d, velocity {:.3} m/s along d (restitution {:.3} relative to the head's mean velocity)",
            dot(ist.displacement(), dir) * 1e3,
            dot(ist.velocity, dir),
            (dot(p, dir) / mass_total - dot(ist.velocity, dir)) / IMPACTOR_SPEED
        );
        println!(
            "momentum along d: impulse on the head {:.4} N·s, head {:.4} N·s, impactor lost {:.4} N·s; total (head + impactor) {:.6} vs initial {p0:.6} N·s (rel. {:.1e})",
            dot(impulse, dir),
            dot(p, dir),
            p0 - dot(p_imp, dir),
            dot(p, dir) + dot(p_imp, dir),
            (dot(p, dir) + dot(p_imp, dir) - p0).abs() / p0
        );
    } else {
        println!(
            "momentum along d: leapfrog impulse {:.5} N·s, head {:.5} N·s",
            dot(impulse, dir),
            dot(p, dir)
        );
    }
    let e = state.energies;
    println!(
        "energy account (J): head kinetic {:.4}, internal work {:.4} (hourglass stored {:.4}), external work {:.4}, impactor kinetic {:.4} of {:.4}, pad work {:.4} (stored {:.4}, dissipated {:.4}); balance error {:.2e} %",
        e.kinetic,
        e.internal,
        e.hourglass,
        e.external,
        e.impactor_kinetic,
        e.initial_impactor_kinetic,
        e.pad_work,
        e.pad_stored,
        e.pad_dissipated(),
        e.balance_error_percent()
    );
    println!(
        "hourglass energy: largest {hg_max:.4} J at {:.2} ms = {:.1} % of the internal work then; by structure: {}",
        hg_max_t * 1e3,
        100.0 * hg_max / hg_max_wint.max(1e-300),
        hg_structures
            .iter()
            .take(4)
            .map(|(k, e)| format!("{k} {e:.4} J"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "stable step of the deformed mesh: smallest {:.4} µs over the run (safety {} × that = {:.4} µs); step at the end {:.4} µs",
        min_stable * 1e6,
        model.config().safety,
        model.config().safety * min_stable * 1e6,
        model.dt() * 1e6
    );
    if let Some(r) = model.mass_scaling() {
        println!(
            "added mass {:.4} % ({:.3} g)",
            100.0 * r.added_fraction,
            r.added_mass * 1e3
        );
    }
    Ok(())
}

fn model_impactor(model: &Model) -> Option<Impactor> {
    model.config().impactor.clone()
}

fn print_line(state: &SolverState) {
    let e = state.energies;
    let (f, x) = state
        .impactor
        .map_or(([0.0; 3], [0.0; 3]), |i| (i.force, i.displacement()));
    println!(
        "  t = {:6.3} ms  F = {:7.3} kN  impactor Δx = {:6.2} mm  K = {:8.3} J  W_int = {:8.3} J  hg = {:7.3} J  K_imp = {:8.3} J  W_pad = {:8.3} J  error {:.1e} %",
        state.time() * 1e3,
        norm(f) * 1e-3,
        norm(x) * 1e3,
        e.kinetic,
        e.internal,
        e.hourglass,
        e.impactor_kinetic,
        e.pad_work,
        e.balance_error_percent()
    );
}

fn report_failure(
    e: &SolverError,
    model: &Model,
    hex_structure: &[u8],
    table: &StructureTable,
    loaded: &[u32],
    wall: f64,
) {
    if let SolverError::InvertedElement { element, .. }
    | SolverError::NonFiniteElement { element, .. } = e
    {
        let key = table
            .by_id(hex_structure[*element])
            .map(|s| s.key.clone())
            .unwrap_or_default();
        let conn = model.mesh().hex[*element];
        let touching = conn.iter().any(|n| loaded.binary_search(n).is_ok());
        println!(
            "  stopped: {e} (structure {key}, {} the loaded nodes) after {wall:.1} s",
            if touching { "touching" } else { "not touching" }
        );
    }
}
