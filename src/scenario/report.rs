//! The figures and the text report of a run, with the literature values of the Nahum
//! experiment 37 (validation.md; approximate sanity targets, not curves to fit) and the
//! physics checks every impact must pass.

use std::fmt::Write as _;
use std::path::PathBuf;

use super::plots::{injury_maps, line_plot, Curve, Cut, MapClass, Reference};
use super::run::{Case, RunSummary};
use super::ScenarioError;
use crate::injury::{Criterion, Field};

/// Literature peak values of the Nahum experiment 37 as commonly reported (validation.md).
pub mod nahum_literature {
    /// Peak impact force, N (≈ 7.9 kN, pulse 6–8 ms).
    pub const PEAK_FORCE: f64 = 7.9e3;
    /// Peak head acceleration, m/s² (≈ 200 g).
    pub const PEAK_ACCELERATION: f64 = 200.0 * crate::injury::kinematics::STANDARD_GRAVITY;
    /// Frontal (coup) pressure peak, Pa (≈ +140 kPa).
    pub const FRONTAL: f64 = 140e3;
    /// Occipital (contrecoup) pressure peak, Pa (≈ −60 kPa).
    pub const OCCIPITAL: f64 = -60e3;
}

/// Brain density used in the ρ·a·L check, kg/m³: that of the first structure of the
/// injury selection (Table A1; 1040 kg/m³ for grey and white matter).
fn brain_density(case: &Case) -> f64 {
    let lib = crate::material::MaterialLibrary::default();
    case.tracker
        .selection()
        .keys()
        .first()
        .and_then(|k| lib.material_for_structure(k).ok())
        .map_or(f64::NAN, |(_, m)| m.density())
}

fn is_nahum(case: &Case) -> bool {
    case.config.name == "nahum"
}

/// Draws the figures of a run into its folder: sensor pressures, injured volumes, force,
/// acceleration, injury maps. Returns the files written.
pub(crate) fn figures(
    case: &Case,
    h: &super::run::Histories,
    s: &RunSummary,
) -> Result<Vec<PathBuf>, ScenarioError> {
    let dir = &s.out_dir;
    let mut files = Vec::new();
    let ms: Vec<f64> = h.sensors.times().iter().map(|t| t * 1e3).collect();
    if ms.len() < 2 {
        return Ok(files);
    }
    // Sensor pressures (kPa), literature peaks marked for the Nahum case.
    let cols: Vec<(String, Vec<f64>)> = h
        .sensors
        .columns()
        .iter()
        .skip(1)
        .map(|c| {
            let v = h.sensors.column(&c.name).unwrap_or_default();
            (
                c.name.replace("pressure ", ""),
                v.iter().map(|p| p * 1e-3).collect(),
            )
        })
        .collect();
    let curves: Vec<Curve<'_>> = cols
        .iter()
        .map(|(n, v)| Curve {
            label: n.clone(),
            values: v,
        })
        .collect();
    let mut refs = Vec::new();
    if is_nahum(case) {
        for (i, (n, _)) in cols.iter().enumerate() {
            if n == "frontal" {
                refs.push(Reference {
                    label: "frontal, Nahum (≈ +140 kPa)".into(),
                    value: nahum_literature::FRONTAL * 1e-3,
                    curve: i,
                });
            }
            if n == "occipital" {
                refs.push(Reference {
                    label: "occipital, Nahum (≈ −60 kPa)".into(),
                    value: nahum_literature::OCCIPITAL * 1e-3,
                    curve: i,
                });
            }
        }
    }
    let p = dir.join("pressures.png");
    line_plot(
        &p,
        &format!("{}: intracranial pressure at the sensors", case.config.name),
        "pressure [kPa]",
        &ms,
        &curves,
        &refs,
    )?;
    files.push(p);
    // Injured volume (%), as the paper's Figure 9(c).
    let names = ["injured pressure", "injured strain", "injured von_mises"];
    let th = &case.config.thresholds;
    let labels = [
        format!("pressure > {:.0} kPa", th.pressure * 1e-3),
        format!("MPS > {:.0} %", th.strain * 1e2),
        format!("von Mises > {:.0} kPa", th.von_mises * 1e-3),
    ];
    let vols: Vec<Vec<f64>> = names
        .iter()
        .map(|n| h.injury.column(n).unwrap_or_default())
        .collect();
    let curves: Vec<Curve<'_>> = vols
        .iter()
        .zip(&labels)
        .map(|(v, l)| Curve {
            label: l.clone(),
            values: v,
        })
        .collect();
    let p = dir.join("injured_volume.png");
    line_plot(
        &p,
        &format!("{}: cumulative injured brain volume", case.config.name),
        "injured volume [% of brain]",
        &ms,
        &curves,
        &[],
    )?;
    files.push(p);
    // Force on the head (kN).
    let f: Vec<f64> = h
        .loads
        .column("force")
        .unwrap_or_default()
        .iter()
        .map(|x| x * 1e-3)
        .collect();
    let refs = if is_nahum(case) {
        vec![Reference {
            label: "Nahum peak (≈ 7.9 kN)".into(),
            value: nahum_literature::PEAK_FORCE * 1e-3,
            curve: 0,
        }]
    } else {
        vec![]
    };
    let p = dir.join("force.png");
    line_plot(
        &p,
        &format!("{}: resultant force on the head", case.config.name),
        "force [kN]",
        &ms,
        &[Curve {
            label: "|F|".into(),
            values: &f,
        }],
        &refs,
    )?;
    files.push(p);
    // Skull acceleration (g).
    let a = h
        .kinematics
        .column("skull cg acceleration")
        .unwrap_or_default();
    let refs = if is_nahum(case) {
        vec![Reference {
            label: "Nahum peak (≈ 200 g)".into(),
            value: 200.0,
            curve: 0,
        }]
    } else {
        vec![]
    };
    let p = dir.join("acceleration.png");
    line_plot(
        &p,
        &format!("{}: skull centre-of-mass acceleration", case.config.name),
        "acceleration [g]",
        &ms,
        &[Curve {
            label: "|a|".into(),
            values: &a,
        }],
        &refs,
    )?;
    files.push(p);
    // Injury maps (cumulative), sagittal through the mid-plane, axial through the brain.
    let nel = case.model.mesh().solid_count();
    let sel = case.tracker.selection().elements();
    let classes: Vec<Vec<MapClass>> = Criterion::ALL
        .iter()
        .map(|&c| {
            let inj = case.tracker.element_field(Field::Injured(c), 0.0);
            let mut v = vec![0u8; nel];
            for &e in sel {
                v[e as usize] = if inj[e as usize] > 0.5 { 2 } else { 1 };
            }
            v
        })
        .collect();
    let (cx, cz) = brain_centre(case);
    let hsz = case.config.mesh.element_size;
    let cuts = [Cut::Sagittal(cx + 0.25 * hsz), Cut::Axial(cz + 0.25 * hsz)];
    let crit: Vec<(&str, &[MapClass])> = labels
        .iter()
        .map(|l| l.as_str())
        .zip(classes.iter().map(|v| v.as_slice()))
        .collect();
    let p = dir.join("injury_maps.png");
    injury_maps(&p, case.model.mesh(), &crit, &cuts, (hsz / 3.0).max(0.5e-3))?;
    files.push(p);
    Ok(files)
}

/// Volume-weighted centre (x, z) of the brain selection, m.
fn brain_centre(case: &Case) -> (f64, f64) {
    let m = case.model.mesh();
    let (mut sx, mut sz, mut n) = (0.0, 0.0, 0.0);
    for &e in case.tracker.selection().elements() {
        for &k in m.solid_corners(e as usize) {
            sx += m.nodes[k as usize][0];
            sz += m.nodes[k as usize][2];
            n += 1.0;
        }
    }
    if n > 0.0 {
        (sx / n, sz / n)
    } else {
        (0.0, 0.0)
    }
}

fn pct(a: f64, b: f64) -> String {
    if b == 0.0 {
        "—".into()
    } else {
        format!("{:+.0} %", 100.0 * (a - b) / b.abs())
    }
}

/// The text report: the run, the sensor peaks, the injury metrics, the physics checks and,
/// for the Nahum case, the comparison with the literature values.
pub fn text_report(case: &Case, s: &RunSummary) -> String {
    use crate::geom::{dot, norm, sub};
    let mut r = String::new();
    let _ = writeln!(r, "HeadModel — {} — report", s.name);
    let _ = writeln!(r, "=====================================");
    let _ = writeln!(r, "mesh: {}", s.mesh);
    for l in case.mesh_report.iter().skip(1) {
        let _ = writeln!(r, "  {l}");
    }
    let _ = writeln!(
        r,
        "solver: dt = {:.4} µs{}, {} steps, {:.3} of {:.3} ms simulated; head mass {:.3} kg, added mass {:.3} %",
        s.dt * 1e6,
        if s.dt_changes > 0 {
            format!(
                " (lowered {} times, to {:.4} µs, as the deformed mesh's stable step fell)",
                s.dt_changes,
                s.dt_end * 1e6
            )
        } else {
            String::new()
        },
        s.steps,
        s.time * 1e3,
        s.end_time * 1e3,
        s.mass,
        s.added_mass_percent
    );
    if s.added_mass_percent > s.added_mass_percent_setup {
        let _ = writeln!(
            r,
            "  variable mass scaling: the added mass rose from {:.4} % at set-up to {:.4} % \
             (elements whose step fell below the target as the mesh deformed were re-scaled; \
             kinetic energy removed {:.4e} J)",
            s.added_mass_percent_setup, s.added_mass_percent, case.state.energies.mass_scaling
        );
    }
    if let Ok(per) = crate::solver::added_mass_per_structure(&case.mesh, &case.table, &case.model) {
        let mut per: Vec<_> = per.into_iter().filter(|(_, m)| *m > 0.0).collect();
        per.sort_by(|a, b| b.1.total_cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
        if !per.is_empty() {
            let list: Vec<String> = per
                .iter()
                .take(5)
                .map(|(k, m)| format!("{k} {:.3} g", m * 1e3))
                .collect();
            let _ = writeln!(
                r,
                "  added mass by structure (largest {} of {}): {}",
                list.len(),
                per.len(),
                list.join(", ")
            );
        }
    }
    if let Some(ms) = case.model.mass_scaling() {
        for w in &ms.warnings {
            if !case.mesh_report.iter().any(|l| l.contains(w.as_str())) {
                let _ = writeln!(r, "  mass scaling warning: {w}");
            }
        }
    }
    let _ = writeln!(
        r,
        "wall time: {:.1} s stepping ({:.2} M element-cycles/s on {} threads; injury sampling and output {:.1} % of it), {:.1} s in all",
        s.wall_time_loop,
        s.element_cycles_per_second * 1e-6,
        s.threads,
        s.tracking_share_percent,
        s.wall_time_total
    );
    match &s.stopped {
        None => {
            let _ = writeln!(r, "status: completed");
        }
        Some(e) => {
            let _ = writeln!(r, "status: STOPPED EARLY — {e}");
            let _ = writeln!(
                r,
                "        (every output up to {:.3} ms was written)",
                s.time * 1e3
            );
        }
    }
    let _ = writeln!(
        r,
        "largest energy balance error: {:.3} %",
        s.max_energy_error_percent
    );
    if let Some(LoadLine(l)) = load_line(case) {
        let _ = writeln!(r, "{l}");
    }
    let _ = writeln!(r, "\nsensors (pressure, kPa; position mm RAS):");
    for p in &s.sensors {
        let _ = writeln!(
            r,
            "  {:<16} ({:>6.1}, {:>6.1}, {:>6.1})  max {:>8.1} at {:>6.3} ms   min {:>8.1} at {:>6.3} ms",
            p.name,
            p.position[0] * 1e3,
            p.position[1] * 1e3,
            p.position[2] * 1e3,
            p.max.0 * 1e-3,
            p.max.1 * 1e3,
            p.min.0 * 1e-3,
            p.min.1 * 1e3
        );
    }
    let i = &s.injury;
    let _ = writeln!(
        r,
        "\ninjury (cumulative, brain volume {:.1} mL):",
        i.selection_volume * 1e6
    );
    let th = &case.config.thresholds;
    for (name, v, t) in [
        (
            "pressure",
            i.pressure,
            format!("{:.0} kPa", th.pressure * 1e-3),
        ),
        (
            "max principal strain",
            i.strain,
            format!("{:.1} %", th.strain * 1e2),
        ),
        (
            "von Mises",
            i.von_mises,
            format!("{:.0} kPa", th.von_mises * 1e-3),
        ),
    ] {
        let _ = writeln!(
            r,
            "  {name:<22} > {t:<9} {:>7.3} %  {:>8.2} mL",
            v.percent, v.millilitres
        );
    }
    let _ = writeln!(
        r,
        "  CSDM15 {:.4}  CSDM25 {:.4}  MPS95 {:.4}  max MPS {:.4}  max von Mises {:.1} kPa",
        // (+ 0.0 prints a negative zero as 0)
        i.csdm[0] + 0.0,
        i.csdm[1] + 0.0,
        i.mps95,
        i.max_strain,
        i.max_von_mises * 1e-3
    );
    if let Some(c) = i.coup {
        let _ = writeln!(
            r,
            "  peak coup pressure {:.1} kPa (element {}, {:.3} ms)",
            c.value * 1e-3,
            c.element,
            c.time * 1e3
        );
    }
    if let Some(c) = i.contrecoup {
        let _ = writeln!(
            r,
            "  peak contrecoup pressure {:.1} kPa (element {}, {:.3} ms)",
            c.value * 1e-3,
            c.element,
            c.time * 1e3
        );
    }
    let _ = writeln!(
        r,
        "\nkinematics: peak skull acceleration {:.1} g at {:.3} ms; HIC15 {:.1}, HIC36 {:.1}",
        s.peak_acceleration.0 / crate::injury::kinematics::STANDARD_GRAVITY,
        s.peak_acceleration.1 * 1e3,
        s.hic.0,
        s.hic.1
    );
    let _ = writeln!(r, "\nphysics checks:");
    let imp = norm(s.impulse);
    let dm = norm(sub(s.momentum, s.impulse));
    let _ = writeln!(
        r,
        "  impulse delivered {:.3} N·s, head momentum {:.3} N·s: difference {:.2e} N·s ({:.3} %) [{}]",
        imp,
        norm(s.momentum),
        dm,
        if imp > 0.0 { 100.0 * dm / imp } else { 0.0 },
        if imp > 0.0 && dm <= 0.02 * imp { "pass" } else { "check" }
    );
    let find = |n: &str| s.sensors.iter().find(|p| p.name == n);
    let coup = find("frontal");
    let contre = find("posterior_fossa").or_else(|| find("occipital"));
    if let (Some(c), Some(k)) = (coup, contre) {
        let _ = writeln!(
            r,
            "  coup (frontal) peak {:+.1} kPa > 0 [{}]",
            c.max.0 * 1e-3,
            if c.max.0 > 0.0 { "pass" } else { "FAIL" }
        );
        let _ = writeln!(
            r,
            "  contrecoup ({}) peak {:+.1} kPa < 0 [{}]",
            k.name,
            k.min.0 * 1e-3,
            if k.min.0 < 0.0 { "pass" } else { "FAIL" }
        );
        if let Some(d) = case.impact_direction {
            let l = dot(sub(k.position, c.position), d).abs();
            let rho = brain_density(case);
            let expected = rho * s.peak_acceleration.0 * l;
            let got = c.max.0 - k.min.0;
            let _ = writeln!(
                r,
                "  coup − contrecoup {:.1} kPa against ρ·a·L = {:.0} kg/m³ × {:.0} m/s² × {:.1} mm = {:.1} kPa ({})",
                got * 1e-3,
                rho,
                s.peak_acceleration.0,
                l * 1e3,
                expected * 1e-3,
                pct(got, expected)
            );
        }
    }
    if is_nahum(case) {
        let _ = writeln!(r, "\nNahum experiment 37, literature values (approximate, validation.md) against this run:");
        let _ = writeln!(
            r,
            "  {:<28} {:>12} {:>12} {:>8}",
            "quantity", "literature", "this run", "diff"
        );
        let mut row = |q: &str, lit: f64, got: f64, unit: &str, scale: f64| {
            let _ = writeln!(
                r,
                "  {q:<28} {:>9.1} {unit:<2} {:>9.1} {unit:<2} {:>8}",
                lit * scale,
                got * scale,
                pct(got, lit)
            );
        };
        row(
            "peak impact force",
            nahum_literature::PEAK_FORCE,
            s.peak_force.0,
            "kN",
            1e-3,
        );
        row(
            "peak head acceleration",
            nahum_literature::PEAK_ACCELERATION,
            s.peak_acceleration.0,
            "g",
            1.0 / crate::injury::kinematics::STANDARD_GRAVITY,
        );
        if let Some(c) = coup {
            row(
                "frontal (coup) peak",
                nahum_literature::FRONTAL,
                c.max.0,
                "kPa",
                1e-3,
            );
        }
        if let Some(o) = find("occipital") {
            row(
                "occipital (contrecoup) peak",
                nahum_literature::OCCIPITAL,
                o.min.0,
                "kPa",
                1e-3,
            );
        }
        if let Some(p) = find("parietal") {
            let _ = writeln!(r, "  parietal peak: literature positive, well below the frontal one; this run {:+.1} kPa", p.max.0 * 1e-3);
        }
        if let Some(p) = find("posterior_fossa") {
            let _ = writeln!(r, "  posterior fossa: literature negative, largest contrecoup magnitude; this run {:+.1} kPa", p.min.0 * 1e-3);
        }
        let _ = writeln!(r, "  pad law: {}", pad_line(case));
    }
    let _ = writeln!(r, "\nfiles:");
    for f in &s.files {
        let _ = writeln!(r, "  {}", f.display());
    }
    r
}

struct LoadLine(String);

fn load_line(case: &Case) -> Option<LoadLine> {
    let site = case.impact_site?;
    let d = case.impact_direction.unwrap_or([0.0; 3]);
    Some(LoadLine(format!(
        "impact site ({:.1}, {:.1}, {:.1}) mm, direction ({:.3}, {:.3}, {:.3})",
        site[0] * 1e3,
        site[1] * 1e3,
        site[2] * 1e3,
        d[0],
        d[1],
        d[2]
    )))
}

fn pad_line(case: &Case) -> String {
    match &case.model.config().impactor {
        Some(i) => {
            let p = i.pad();
            format!(
                "Hunt–Crossley p = E (g/h)^k (1 + c ġ) per unit area, E = {:.0} kPa, h = {:.0} mm, k = {}, c = {} s/m (solver::contact::PadLaw::nahum documents why)",
                p.modulus * 1e-3,
                p.thickness * 1e3,
                p.exponent,
                p.damping
            )
        }
        None => "no impactor (prescribed force)".into(),
    }
}
