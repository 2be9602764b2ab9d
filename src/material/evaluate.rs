//! "Evaluate" a material like Abaqus does: drive one material point through a standard test
//! and write the response curve as CSV (header with units) and a PNG plot.
//!
//! Tests (solids; membranes in brackets):
//! - `uniaxial`: stretch λ along x, the lateral stresses held at zero by solving the lateral
//!   stretches (Newton) — [in-plane uniaxial along axis 1, λ2 solved, λ3 from plane stress];
//!   output nominal stress P11 = J σ11/λ (force per reference area) and Cauchy σ11.
//! - `shear`: simple shear F = I + γ e_x⊗e_y; output σ12 (and the normal stresses).
//! - `volumetric`: F = J^(1/3) I; output the pressure p = −tr σ/3 — [equibiaxial λ].
//! - `relaxation`: a simple-shear step γ0 = `amplitude` applied instantaneously at t = 0 and
//!   held; output σ12(t), σ12/σ12(0⁺) and the analytic g_R(t); `range` is the time window (s).
//!
//! Transversely isotropic materials are evaluated with their symmetry axis along +z, so the
//! uniaxial and shear tests load the plane of isotropy.
//!
//! `range a:b` is the stretch (uniaxial, equibiaxial), shear γ, volume ratio J or time window.
//! The path always starts from the undeformed state and loads monotonically to each end of the
//! range. Without `rate` the response is the instantaneous one (every step with Δt = 0, no
//! relaxation, no gas viscosity); with `rate` (1/s: dλ/dt, dγ/dt or dJ/dt) the viscoelastic
//! history is integrated in time.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix2, Matrix3};

use super::error::MaterialError;
use super::membrane::bracketed_newton;
use super::MaterialLibrary;
use super::{Material, Membrane, MembraneMaterial, PointState, Solid, SolidMaterial};

/// The test to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TestKind {
    /// Uniaxial stress.
    Uniaxial,
    /// Simple shear.
    Shear,
    /// Pure volume change (membranes: equibiaxial).
    Volumetric,
    /// Shear stress relaxation after a step.
    Relaxation,
}

impl TestKind {
    fn name(self) -> &'static str {
        match self {
            TestKind::Uniaxial => "uniaxial",
            TestKind::Shear => "shear",
            TestKind::Volumetric => "volumetric",
            TestKind::Relaxation => "relaxation",
        }
    }
}

/// Arguments of `headmodel material`.
#[derive(Debug, Clone, clap::Args)]
pub struct MaterialArgs {
    /// Material key of the library (e.g. brain_grey).
    #[arg(long)]
    pub name: String,
    /// Test: uniaxial | shear | volumetric | relaxation.
    #[arg(long, value_enum)]
    pub test: TestKind,
    /// Range a:b of the driving variable (stretch, γ, J, or time in s for relaxation).
    #[arg(long)]
    pub range: Option<String>,
    /// Loading rate in 1/s (e.g. 10 or 10/s); omitted: instantaneous response.
    #[arg(long)]
    pub rate: Option<String>,
    /// Number of points per loading branch.
    #[arg(long, default_value_t = 61)]
    pub points: usize,
    /// Output directory for the CSV and PNG.
    #[arg(long, default_value = ".")]
    pub out: PathBuf,
    /// Optional user JSON overriding library entries.
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// Shear strain γ0 of the relaxation step.
    #[arg(long, default_value_t = 0.05)]
    pub amplitude: f64,
}

/// A response curve: named columns (with units) and rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Column headers, e.g. `stretch [-]`.
    pub columns: Vec<String>,
    /// Data rows (same length as `columns`).
    pub rows: Vec<Vec<f64>>,
    /// Column plotted on x.
    pub x: usize,
    /// Column plotted on y (scaled to kPa in the plot unless dimensionless).
    pub y: usize,
    /// Logarithmic x axis (relaxation).
    pub log_x: bool,
}

/// Files written by [`run_cli`].
#[derive(Debug, Clone)]
pub struct EvaluateReport {
    /// The CSV file.
    pub csv: PathBuf,
    /// The PNG file.
    pub png: PathBuf,
    /// The curve itself.
    pub curve: Curve,
}

/// Parses `a:b` into (a, b) with a < b.
pub fn parse_range(s: &str) -> Result<(f64, f64), MaterialError> {
    let bad = || MaterialError::Evaluate(format!("--range `{s}`: expected a:b with numbers a < b"));
    let (a, b) = s.split_once(':').ok_or_else(bad)?;
    let a: f64 = a.trim().parse().map_err(|_| bad())?;
    let b: f64 = b.trim().parse().map_err(|_| bad())?;
    if !(a.is_finite() && b.is_finite() && a < b) {
        return Err(bad());
    }
    Ok((a, b))
}

/// Parses a rate `10`, `10/s` or `10 1/s` into 1/s (> 0).
pub fn parse_rate(s: &str) -> Result<f64, MaterialError> {
    let t = s.trim();
    let t = t
        .strip_suffix(" 1/s")
        .or_else(|| t.strip_suffix("/s"))
        .unwrap_or(t);
    let v: f64 = t
        .trim()
        .parse()
        .map_err(|_| MaterialError::Evaluate(format!("--rate `{s}`: expected a number in 1/s")))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(MaterialError::Evaluate(format!(
            "--rate `{s}`: must be > 0"
        )));
    }
    Ok(v)
}

/// The CLI entry: loads the library, runs the test, writes `<out>/<name>_<test>.csv` and
/// `.png`, and returns what was written.
pub fn run_cli(args: &MaterialArgs) -> Result<EvaluateReport, MaterialError> {
    let lib = match &args.library {
        Some(p) => MaterialLibrary::from_file(p)?,
        None => MaterialLibrary::builtin()?,
    };
    let material = lib.get(&args.name)?;
    let range = args.range.as_deref().map(parse_range).transpose()?;
    let rate = args.rate.as_deref().map(parse_rate).transpose()?;
    if args.points < 2 || args.points > 100_000 {
        return Err(MaterialError::Evaluate(format!(
            "--points {}: must be in 2..=100000",
            args.points
        )));
    }
    let curve = evaluate(
        material,
        args.test,
        range,
        rate,
        args.points,
        args.amplitude,
    )?;
    std::fs::create_dir_all(&args.out).map_err(|source| MaterialError::Io {
        path: args.out.clone(),
        source,
    })?;
    let stem = format!("{}_{}", args.name, args.test.name());
    let csv = args.out.join(format!("{stem}.csv"));
    let png = args.out.join(format!("{stem}.png"));
    let rate_txt = rate.map_or("instantaneous (no rate)".to_string(), |r| {
        format!("{r} 1/s")
    });
    let title = format!(
        "{} ({}) — {} test, {}",
        args.name,
        lib.spec(&args.name)?.model_name(),
        args.test.name(),
        rate_txt
    );
    write_csv(&curve, &csv, &title)?;
    plot_png(&curve, &png, &title)?;
    Ok(EvaluateReport { csv, png, curve })
}

/// Runs `test` on `material`; see the module doc for the meaning of the arguments.
pub fn evaluate(
    material: &Material,
    test: TestKind,
    range: Option<(f64, f64)>,
    rate: Option<f64>,
    points: usize,
    amplitude: f64,
) -> Result<Curve, MaterialError> {
    let points = points.max(2);
    match material {
        Material::Solid(s) => match test {
            TestKind::Uniaxial if matches!(s, Solid::IdealGas(_)) => Err(MaterialError::Evaluate(
                "uniaxial stress is undefined for a gas (no shear stiffness): use the \
                 volumetric or the shear test (with --rate for the viscous stress)"
                    .into(),
            )),
            TestKind::Uniaxial => {
                let (a, b) = range.unwrap_or((0.7, 1.3));
                check_positive_range(a, "stretch")?;
                branches(a, b, 1.0, points, |t, n| uniaxial_branch(s, t, n, rate))
            }
            TestKind::Shear => {
                let (a, b) = range.unwrap_or((-0.5, 0.5));
                branches(a, b, 0.0, points, |t, n| shear_branch(s, t, n, rate))
            }
            TestKind::Volumetric => {
                let (a, b) = range.unwrap_or((0.9, 1.1));
                check_positive_range(a, "volume ratio J")?;
                branches(a, b, 1.0, points, |t, n| volumetric_branch(s, t, n, rate))
            }
            TestKind::Relaxation => relaxation(s, range, points, amplitude),
        },
        Material::Membrane(m) => match test {
            TestKind::Uniaxial => {
                let (a, b) = range.unwrap_or((0.9, 1.1));
                check_positive_range(a, "stretch")?;
                branches(a, b, 1.0, points, |t, n| {
                    membrane_branch(m, t, n, MembraneTest::Uniaxial)
                })
            }
            TestKind::Shear => {
                let (a, b) = range.unwrap_or((-0.2, 0.2));
                branches(a, b, 0.0, points, |t, n| {
                    membrane_branch(m, t, n, MembraneTest::Shear)
                })
            }
            TestKind::Volumetric => {
                let (a, b) = range.unwrap_or((0.9, 1.1));
                check_positive_range(a, "stretch")?;
                branches(a, b, 1.0, points, |t, n| {
                    membrane_branch(m, t, n, MembraneTest::Equibiaxial)
                })
            }
            TestKind::Relaxation => Err(MaterialError::Evaluate(
                "relaxation: membrane models have no Prony series".into(),
            )),
        },
    }
}

fn check_positive_range(a: f64, what: &str) -> Result<(), MaterialError> {
    if a <= 0.0 {
        Err(MaterialError::Evaluate(format!(
            "--range: the {what} must stay > 0 (got {a})"
        )))
    } else {
        Ok(())
    }
}

/// Runs the branch from `neutral` to each end of [a, b] lying beyond it and keeps the rows
/// whose driving variable (column 1) is within [a, b], sorted by it.
fn branches(
    a: f64,
    b: f64,
    neutral: f64,
    points: usize,
    mut run: impl FnMut(f64, usize) -> Result<Curve, MaterialError>,
) -> Result<Curve, MaterialError> {
    let mut out: Option<Curve> = None;
    for target in [a, b] {
        if (target - neutral).abs() < 1e-15 {
            continue;
        }
        let c = run(target, points)?;
        match &mut out {
            None => out = Some(c),
            Some(o) => o.rows.extend(c.rows.into_iter().skip(1)),
        }
    }
    let mut c = out.ok_or_else(|| MaterialError::Evaluate("empty --range".into()))?;
    let tol = 1e-12 * (b - a).abs();
    c.rows.retain(|r| r[1] >= a - tol && r[1] <= b + tol);
    c.rows.sort_by(|p, q| p[1].total_cmp(&q[1]));
    Ok(c)
}

/// Velocity gradient L = Ḟ F⁻¹ by a backward difference.
fn velocity_gradient(f: &Matrix3<f64>, f_prev: &Matrix3<f64>, dt: f64) -> Matrix3<f64> {
    if dt > 0.0 {
        let finv = f.try_inverse().unwrap_or(Matrix3::zeros());
        (f - f_prev) / dt * finv
    } else {
        Matrix3::zeros()
    }
}

fn uniaxial_branch(
    s: &Solid,
    target: f64,
    n: usize,
    rate: Option<f64>,
) -> Result<Curve, MaterialError> {
    let m = s.initial_moduli();
    let tol = 1e-9 * m.shear + 1e-15 * m.bulk;
    let mut state = PointState::default();
    let mut u = [0.0f64; 2];
    let mut f_prev = Matrix3::identity();
    let dt = rate.map_or(0.0, |r| (target - 1.0).abs() / n as f64 / r);
    let step = s.step_factors(dt);
    let mut rows = vec![vec![0.0, 1.0, 0.0, 0.0, 1.0, 1.0]];
    let eval = |lam: f64, u: &[f64; 2], st: &PointState, f_prev: &Matrix3<f64>| {
        let f = Matrix3::from_diagonal(&nalgebra::Vector3::new(lam, u[0].exp(), u[1].exp()));
        let l = velocity_gradient(&f, f_prev, dt);
        let mut st2 = *st;
        let sig = s.cauchy_stress(&f, &l, &step, &mut st2);
        (sig, st2, f)
    };
    for k in 1..=n {
        let lam = 1.0 + (target - 1.0) * k as f64 / n as f64;
        let mut converged = false;
        let mut res = f64::NAN;
        for _ in 0..50 {
            let (sig, _, _) = eval(lam, &u, &state, &f_prev);
            let r = [sig[(1, 1)], sig[(2, 2)]];
            res = r[0].abs().max(r[1].abs());
            if !res.is_finite() {
                break;
            }
            if res <= tol {
                converged = true;
                break;
            }
            let h = 1e-7;
            let mut jac = nalgebra::Matrix2::zeros();
            for c in 0..2 {
                let mut up = u;
                up[c] += h;
                let mut um = u;
                um[c] -= h;
                let (sp, _, _) = eval(lam, &up, &state, &f_prev);
                let (sm, _, _) = eval(lam, &um, &state, &f_prev);
                jac[(0, c)] = (sp[(1, 1)] - sm[(1, 1)]) / (2.0 * h);
                jac[(1, c)] = (sp[(2, 2)] - sm[(2, 2)]) / (2.0 * h);
            }
            let Some(inv) = jac.try_inverse() else { break };
            let du = inv * nalgebra::Vector2::new(r[0], r[1]);
            // Limit the step to keep the iteration in a sane region.
            let scale = (du.amax() / 0.2).max(1.0);
            u[0] -= du[0] / scale;
            u[1] -= du[1] / scale;
        }
        if !converged {
            return Err(MaterialError::NoConvergence {
                what: format!("uniaxial lateral stretch at λ = {lam}"),
                iterations: 50,
                residual: res,
            });
        }
        let (sig, st, f) = eval(lam, &u, &state, &f_prev);
        state = st;
        f_prev = f;
        let j = f.determinant();
        rows.push(vec![
            k as f64 * dt,
            lam,
            j * sig[(0, 0)] / lam,
            sig[(0, 0)],
            u[0].exp(),
            u[1].exp(),
        ]);
    }
    Ok(Curve {
        columns: cols(&[
            "time [s]",
            "stretch [-]",
            "nominal_stress [Pa]",
            "cauchy_stress_xx [Pa]",
            "lateral_stretch_y [-]",
            "lateral_stretch_z [-]",
        ]),
        rows,
        x: 1,
        y: 2,
        log_x: false,
    })
}

fn cols(c: &[&str]) -> Vec<String> {
    c.iter().map(|s| s.to_string()).collect()
}

fn shear_branch(
    s: &Solid,
    target: f64,
    n: usize,
    rate: Option<f64>,
) -> Result<Curve, MaterialError> {
    let dt = rate.map_or(0.0, |r| target.abs() / n as f64 / r);
    let step = s.step_factors(dt);
    let mut state = PointState::default();
    let mut f_prev = Matrix3::identity();
    let mut rows = vec![vec![0.0; 6]];
    for k in 1..=n {
        let g = target * k as f64 / n as f64;
        let mut f = Matrix3::identity();
        f[(0, 1)] = g;
        let l = velocity_gradient(&f, &f_prev, dt);
        let sig = s.cauchy_stress(&f, &l, &step, &mut state);
        f_prev = f;
        rows.push(vec![
            k as f64 * dt,
            g,
            sig[(0, 1)],
            sig[(0, 0)],
            sig[(1, 1)],
            sig[(2, 2)],
        ]);
    }
    Ok(Curve {
        columns: cols(&[
            "time [s]",
            "shear_strain [-]",
            "cauchy_stress_xy [Pa]",
            "cauchy_stress_xx [Pa]",
            "cauchy_stress_yy [Pa]",
            "cauchy_stress_zz [Pa]",
        ]),
        rows,
        x: 1,
        y: 2,
        log_x: false,
    })
}

fn volumetric_branch(
    s: &Solid,
    target: f64,
    n: usize,
    rate: Option<f64>,
) -> Result<Curve, MaterialError> {
    let dt = rate.map_or(0.0, |r| (target - 1.0).abs() / n as f64 / r);
    let step = s.step_factors(dt);
    let mut state = PointState::default();
    let mut f_prev = Matrix3::identity();
    let mut rows = vec![vec![0.0, 1.0, 0.0]];
    for k in 1..=n {
        let j = 1.0 + (target - 1.0) * k as f64 / n as f64;
        let f = Matrix3::identity() * j.cbrt();
        let l = velocity_gradient(&f, &f_prev, dt);
        let sig = s.cauchy_stress(&f, &l, &step, &mut state);
        f_prev = f;
        rows.push(vec![k as f64 * dt, j, -sig.trace() / 3.0]);
    }
    Ok(Curve {
        columns: cols(&["time [s]", "volume_ratio_J [-]", "pressure [Pa]"]),
        rows,
        x: 1,
        y: 2,
        log_x: false,
    })
}

fn relaxation(
    s: &Solid,
    range: Option<(f64, f64)>,
    points: usize,
    gamma: f64,
) -> Result<Curve, MaterialError> {
    let prony = s.prony().ok_or_else(|| {
        MaterialError::Evaluate("relaxation: this material has no Prony series".into())
    })?;
    if !(gamma.is_finite() && gamma != 0.0) {
        return Err(MaterialError::Evaluate(format!(
            "--amplitude {gamma}: must be ≠ 0"
        )));
    }
    let tmin = prony.tau.iter().copied().fold(f64::INFINITY, f64::min);
    let tmax = prony.tau.iter().copied().fold(0.0, f64::max);
    let (t0, t1) = range.unwrap_or((tmin / 10.0, tmax * 10.0));
    if t0 <= 0.0 {
        return Err(MaterialError::Evaluate(
            "relaxation --range: times must be > 0".into(),
        ));
    }
    let mut f = Matrix3::identity();
    f[(0, 1)] = gamma;
    let mut state = PointState::default();
    let zero = Matrix3::zeros();
    // Instantaneous step (Δt = 0), then hold.
    let s0 = s.cauchy_stress(&f, &zero, &s.step_factors(0.0), &mut state)[(0, 1)];
    let mut t = 0.0;
    let mut rows = Vec::with_capacity(points);
    for k in 0..points {
        let tk = t0 * (t1 / t0).powf(k as f64 / (points - 1) as f64);
        let sig = s.cauchy_stress(&f, &zero, &s.step_factors(tk - t), &mut state)[(0, 1)];
        t = tk;
        rows.push(vec![t, sig, sig / s0, prony.relaxation(t)]);
    }
    Ok(Curve {
        columns: cols(&[
            "time [s]",
            "cauchy_stress_xy [Pa]",
            "normalised_stress [-]",
            "g_R_analytic [-]",
        ]),
        rows,
        x: 0,
        y: 2,
        log_x: true,
    })
}

#[derive(Clone, Copy)]
enum MembraneTest {
    Uniaxial,
    Shear,
    Equibiaxial,
}

fn membrane_branch(
    m: &Membrane,
    target: f64,
    n: usize,
    test: MembraneTest,
) -> Result<Curve, MaterialError> {
    let mut rows = Vec::new();
    let mut u = 0.0f64;
    for k in 0..=n {
        let v = match test {
            MembraneTest::Shear => target * k as f64 / n as f64,
            _ => 1.0 + (target - 1.0) * k as f64 / n as f64,
        };
        match test {
            MembraneTest::Uniaxial => {
                let fmat = |u: f64| Matrix2::new(v, 0.0, 0.0, u.exp());
                let mut err = None;
                let s22 = |u: f64| match m.membrane_stress(&fmat(u)) {
                    Ok(r) => r.stress[(1, 1)],
                    Err(e) => {
                        err = Some(e);
                        f64::NAN
                    }
                };
                let mut g = s22;
                let h = 1e-7;
                let tol = 1e-9 * m.plane_stress_modulus();
                u = bracketed_newton("membrane uniaxial lateral stretch", u, tol, |x| {
                    (g(x), (g(x + h) - g(x - h)) / (2.0 * h))
                })?;
                let r = m.membrane_stress(&fmat(u))?;
                rows.push(vec![
                    v,
                    r.stress[(0, 0)] * u.exp() * r.thickness_stretch,
                    r.stress[(0, 0)],
                    u.exp(),
                    r.thickness_stretch,
                ]);
            }
            MembraneTest::Shear => {
                let r = m.membrane_stress(&Matrix2::new(1.0, v, 0.0, 1.0))?;
                rows.push(vec![
                    v,
                    r.stress[(0, 1)],
                    r.stress[(0, 0)],
                    r.stress[(1, 1)],
                    r.thickness_stretch,
                ]);
            }
            MembraneTest::Equibiaxial => {
                let r = m.membrane_stress(&Matrix2::new(v, 0.0, 0.0, v))?;
                rows.push(vec![v, r.stress[(0, 0)], r.thickness_stretch]);
            }
        }
    }
    // Put a dummy time column first so column 1 is the driving variable.
    for r in &mut rows {
        r.insert(0, 0.0);
    }
    let columns = match test {
        MembraneTest::Uniaxial => cols(&[
            "time [s]",
            "stretch [-]",
            "nominal_stress [Pa]",
            "cauchy_stress_11 [Pa]",
            "lateral_stretch_2 [-]",
            "thickness_stretch [-]",
        ]),
        MembraneTest::Shear => cols(&[
            "time [s]",
            "shear_strain [-]",
            "cauchy_stress_12 [Pa]",
            "cauchy_stress_11 [Pa]",
            "cauchy_stress_22 [Pa]",
            "thickness_stretch [-]",
        ]),
        MembraneTest::Equibiaxial => cols(&[
            "time [s]",
            "equibiaxial_stretch [-]",
            "cauchy_stress_11 [Pa]",
            "thickness_stretch [-]",
        ]),
    };
    Ok(Curve {
        columns,
        rows,
        x: 1,
        y: 2,
        log_x: false,
    })
}

/// Writes the curve as CSV: a `# title` comment line, the header with units, the rows.
pub fn write_csv(curve: &Curve, path: &Path, title: &str) -> Result<(), MaterialError> {
    use std::fmt::Write as _;
    let mut text = format!("# {title}\n{}\n", curve.columns.join(","));
    for r in &curve.rows {
        let line: Vec<String> = r.iter().map(|v| format!("{v:.9e}")).collect();
        let _ = writeln!(text, "{}", line.join(","));
    }
    std::fs::write(path, text).map_err(|source| MaterialError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Draws the curve's y column against its x column as an 900×600 PNG (stress in kPa).
pub fn plot_png(curve: &Curve, path: &Path, title: &str) -> Result<(), MaterialError> {
    use plotters::prelude::*;
    let perr = |e: &dyn std::fmt::Display| MaterialError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    if !crate::plot::ensure_font() {
        return Err(perr(&"embedded font could not be registered"));
    }
    let ylabel = &curve.columns[curve.y];
    let is_pa = ylabel.ends_with("[Pa]");
    let scale = if is_pa { 1e-3 } else { 1.0 };
    let ylabel = if is_pa {
        ylabel.replace("[Pa]", "[kPa]")
    } else {
        ylabel.clone()
    };
    let pts: Vec<(f64, f64)> = curve
        .rows
        .iter()
        .map(|r| (r[curve.x], r[curve.y] * scale))
        .collect();
    if pts.len() < 2 || pts.iter().any(|p| !p.0.is_finite() || !p.1.is_finite()) {
        return Err(perr(&"curve has fewer than 2 points or non-finite values"));
    }
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in &pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if y1 - y0 < 1e-12 * (1.0 + y1.abs()) {
        y0 -= 1.0;
        y1 += 1.0;
    }
    let pad = 0.05 * (y1 - y0);
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| perr(&e))?;
    let xlabel = curve.columns[curve.x].clone();
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80);
    if curve.log_x {
        let mut chart = builder
            .build_cartesian_2d((x0..x1).log_scale(), (y0 - pad)..(y1 + pad))
            .map_err(|e| perr(&e))?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc(ylabel)
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| perr(&e))?;
        chart
            .draw_series(LineSeries::new(pts, BLUE.stroke_width(2)))
            .map_err(|e| perr(&e))?;
    } else {
        let mut chart = builder
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
            .map_err(|e| perr(&e))?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc(ylabel)
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| perr(&e))?;
        chart
            .draw_series(LineSeries::new(pts, BLUE.stroke_width(2)))
            .map_err(|e| perr(&e))?;
    }
    root.present().map_err(|e| perr(&e))?;
    Ok(())
}
