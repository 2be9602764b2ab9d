//! The `headmodel simulate` subcommand: `nahum`, `blast` and `custom --config FILE`.

use std::path::PathBuf;

use super::config::{default_mass_scaling_dt, LoadSpec, ScenarioConfig, NAHUM_DIRECTION};
use super::run::{run, RunOptions, RunSummary};
use super::ScenarioError;
use crate::mesh::cli::{parse_length, parse_quadratic, MethodArg};
use crate::mesh::MeshMethod;
use crate::solver::Tet10Formulation;

/// Which case to run.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum CaseArg {
    /// Nahum experiment 37: the 5.59 kg padded impactor at 9.94 m/s on the frontal bone
    /// along (0, −cos 45°, −sin 45°), free head, 20 ms.
    Nahum {
        /// Replay a recorded force (CSV: time [s], Fx, Fy, Fz [N]) on a patch at the
        /// impact site instead of the impactor.
        #[arg(long)]
        force_csv: Option<PathBuf>,
        /// Patch radius for --force-csv, with unit.
        #[arg(long, default_value = "15mm")]
        patch_radius: String,
        /// Options shared by every case.
        #[command(flatten)]
        common: CommonArgs,
    },
    /// Frontal blast: a Friedlander wave (Ps 430 kPa, t⁺ 2.08 ms, b 4.31) travelling
    /// posteriorly at 727 m/s, 5 ms.
    Blast {
        /// Peak incident overpressure, kPa.
        #[arg(long, default_value_t = 430.0)]
        peak_kpa: f64,
        /// Positive-phase duration, with unit.
        #[arg(long, default_value = "2.08ms")]
        duration: String,
        /// Friedlander decay coefficient b.
        #[arg(long, default_value_t = 4.31)]
        decay: f64,
        /// Shock-front speed, m/s.
        #[arg(long, default_value_t = 727.0)]
        speed: f64,
        /// Reflection factor on the loaded facets.
        #[arg(long, default_value_t = 1.0)]
        reflection: f64,
        /// Options shared by every case.
        #[command(flatten)]
        common: CommonArgs,
    },
    /// Any case from a JSON configuration (the fields of `ScenarioConfig`, SI units); the
    /// common flags override it.
    Custom {
        /// The configuration file.
        #[arg(long)]
        config: PathBuf,
        /// Options shared by every case.
        #[command(flatten)]
        common: CommonArgs,
    },
}

/// `--tet10`: the quadratic tetrahedra's formulation ([`Tet10Formulation`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Tet10Arg {
    /// Composite, 8 linear sub-tetrahedra with a P1 pressure at the corners.
    Composite,
    /// Composite with the nodal pressure on all 10 nodes.
    CompositeNodal,
    /// P2 displacement, P1 nodal pressure (P2/P1).
    NodalPressure,
    /// P2 displacement, one pressure per element (P2/P0).
    ElementPressure,
}

/// Options shared by every case.
#[derive(Debug, Clone, clap::Args)]
pub struct CommonArgs {
    /// Element size with unit ("6mm").
    #[arg(long)]
    pub element_size: Option<String>,
    /// Meshing method: voxel hexahedra or conforming tetrahedra.
    #[arg(long, value_enum)]
    pub method: Option<MethodArg>,
    /// Quadratic tetrahedra (tet10) for "all" structures, the "paper"'s set (brain, CSF,
    /// eyes, …, §2.2) or comma-separated structure keys; implies `--method tet` unless a
    /// method is given. Replaces `mesh.quadratic` of a configuration file.
    #[arg(long)]
    pub quadratic: Option<String>,
    /// Simulated time with unit ("20ms").
    #[arg(long)]
    pub end_time: Option<String>,
    /// Interval of the CSV rows, with unit ("0.1ms").
    #[arg(long)]
    pub output_interval: Option<String>,
    /// Interval of the VTU frames with unit, or "none".
    #[arg(long)]
    pub vtu_interval: Option<String>,
    /// Selective mass scaling to this time step, with unit ("0.4us"); "none" for none.
    /// Default for `nahum` and `blast`: 0.55 µs × h / 6 mm.
    #[arg(long)]
    pub mass_scaling_dt: Option<String>,
    /// Scale masses once at set-up only (the step then falls as the mesh deforms) instead
    /// of re-scaling the elements whose step falls below the target during the run.
    #[arg(long)]
    pub mass_scaling_fixed: bool,
    /// Formulation of the quadratic tetrahedra (default: composite).
    #[arg(long, value_enum)]
    pub tet10: Option<Tet10Arg>,
    /// Worker threads (0: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output folder (default: out/<case name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress bar and no messages (the summary line is still printed).
    #[arg(long)]
    pub quiet: bool,
    /// Skip the PNG figures.
    #[arg(long)]
    pub no_plots: bool,
    /// Write the configuration JSON that would run (for `custom`) and exit.
    #[arg(long)]
    pub print_config: bool,
}

/// Parses a time with unit (`s`, `ms`, `us`/`µs`; a bare number is seconds).
pub fn parse_time(s: &str, flag: &str) -> Result<f64, ScenarioError> {
    let t = s.trim();
    let (num, scale) = if let Some(n) = t.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix("us").or_else(|| t.strip_suffix("µs")) {
        (n, 1e-6)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1.0)
    } else {
        (t, 1.0)
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| ScenarioError::InvalidOption {
            name: flag.into(),
            reason: format!("\"{s}\" is not a time with an optional unit s, ms or us"),
        })?;
    let v = v * scale;
    if !(v > 0.0 && v.is_finite()) {
        return Err(ScenarioError::InvalidOption {
            name: flag.into(),
            reason: format!("\"{s}\" must be finite and > 0"),
        });
    }
    Ok(v)
}

fn length(s: &str, flag: &str) -> Result<f64, ScenarioError> {
    parse_length(s).map_err(|e| ScenarioError::InvalidOption {
        name: flag.into(),
        reason: e.to_string(),
    })
}

/// The default element size of the ready-made cases, m: at 8 mm the 20 ms Nahum case runs
/// in about two minutes on a 2-core workstation (6 mm: about ten; the sensor peaks of the
/// two differ by 4–20 %, see the README).
pub const DEFAULT_ELEMENT_SIZE: f64 = 8e-3;

/// Builds the configuration a command line asks for (nothing is run).
pub fn config_from_args(case: &CaseArg) -> Result<(ScenarioConfig, CommonArgs), ScenarioError> {
    let (mut cfg, common) = match case {
        CaseArg::Nahum {
            force_csv,
            patch_radius,
            common,
        } => {
            let mut c = ScenarioConfig::nahum(DEFAULT_ELEMENT_SIZE);
            if let Some(path) = force_csv {
                c.loads = vec![LoadSpec::Force {
                    csv: Some(path.clone()),
                    peak: None,
                    duration: None,
                    direction: NAHUM_DIRECTION,
                    radius: length(patch_radius, "--patch-radius")?,
                    site: None,
                }];
            }
            (c, common)
        }
        CaseArg::Blast {
            peak_kpa,
            duration,
            decay,
            speed,
            reflection,
            common,
        } => {
            let mut c = ScenarioConfig::blast(DEFAULT_ELEMENT_SIZE);
            c.loads = vec![LoadSpec::Blast {
                peak: peak_kpa * 1e3,
                duration: parse_time(duration, "--duration")?,
                decay: *decay,
                speed: *speed,
                direction: [0.0, -1.0, 0.0],
                reflection: *reflection,
            }];
            (c, common)
        }
        CaseArg::Custom { config, common } => {
            let text = std::fs::read_to_string(config).map_err(|e| ScenarioError::io(config, e))?;
            (
                ScenarioConfig::from_json(&text, &config.display().to_string())?,
                common,
            )
        }
    };
    if let Some(h) = &common.element_size {
        cfg.mesh.element_size = length(h, "--element-size")?;
        if !matches!(case, CaseArg::Custom { .. }) {
            // The ready-made cases scale their mass-scaling target with the element size.
            cfg.mass_scaling_dt = Some(default_mass_scaling_dt(cfg.mesh.element_size));
        }
    }
    if let Some(m) = common.method {
        cfg.mesh.method = match m {
            MethodArg::Hex => MeshMethod::Hex,
            MethodArg::Tet => MeshMethod::Tet,
        };
    }
    if let Some(q) = &common.quadratic {
        cfg.mesh.quadratic = parse_quadratic(q)?;
        if common.method.is_none() {
            // Quadratic elements are made on the tet route.
            cfg.mesh.method = MeshMethod::Tet;
        }
    }
    if let Some(t) = &common.end_time {
        cfg.end_time = parse_time(t, "--end-time")?;
    }
    if let Some(t) = &common.output_interval {
        cfg.output.interval = parse_time(t, "--output-interval")?;
    }
    if let Some(t) = &common.vtu_interval {
        cfg.output.vtu_interval = if t.trim() == "none" {
            None
        } else {
            Some(parse_time(t, "--vtu-interval")?)
        };
    }
    if let Some(t) = &common.mass_scaling_dt {
        cfg.mass_scaling_dt = if t.trim() == "none" {
            None
        } else {
            Some(parse_time(t, "--mass-scaling-dt")?)
        };
    }
    if common.mass_scaling_fixed {
        cfg.mass_scaling_variable = false;
    }
    if let Some(f) = common.tet10 {
        cfg.tet10 = match f {
            Tet10Arg::Composite => Tet10Formulation::Composite,
            Tet10Arg::CompositeNodal => Tet10Formulation::CompositeNodal,
            Tet10Arg::NodalPressure => Tet10Formulation::NodalPressure,
            Tet10Arg::ElementPressure => Tet10Formulation::ElementPressure,
        };
    }
    if let Some(n) = common.threads {
        cfg.threads = n;
    }
    if common.no_plots {
        cfg.output.plots = false;
    }
    cfg.validate()?;
    Ok((cfg, common.clone()))
}

/// Runs the case of the command line; prints the configuration instead with
/// `--print-config`. Returns the summary (`None` after `--print-config`).
pub fn run_cli(case: &CaseArg) -> Result<Option<RunSummary>, ScenarioError> {
    let (cfg, common) = config_from_args(case)?;
    if common.print_config {
        let text = serde_json::to_string_pretty(&cfg)
            .map_err(|e| ScenarioError::Internal(e.to_string()))?;
        println!("{text}");
        return Ok(None);
    }
    let out = common
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&cfg.name));
    let mut opts = RunOptions::new(out);
    opts.quiet = common.quiet;
    run(&cfg, &opts).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_with_units() {
        assert_eq!(parse_time("20ms", "x").unwrap(), 20e-3);
        assert!((parse_time("0.5us", "x").unwrap() - 0.5e-6).abs() < 1e-18);
        assert_eq!(parse_time("2", "x").unwrap(), 2.0);
        assert!(parse_time("-1ms", "--end-time")
            .unwrap_err()
            .to_string()
            .contains("--end-time"));
        assert!(parse_time("abc", "x").is_err());
    }

    fn nahum_with(args: &[&str]) -> Result<ScenarioConfig, ScenarioError> {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(subcommand)]
            case: CaseArg,
        }
        let cli = Cli::try_parse_from(["x", "nahum"].iter().chain(args))
            .map_err(|e| ScenarioError::Internal(e.to_string()))?;
        config_from_args(&cli.case).map(|(c, _)| c)
    }

    #[test]
    fn quadratic_flag_sets_the_tet_route() {
        let c = nahum_with(&["--quadratic", "paper"]).unwrap();
        assert_eq!(c.mesh.quadratic, ["paper"]);
        assert_eq!(c.mesh.method, MeshMethod::Tet);
        let c = nahum_with(&["--quadratic", "eyes, csf"]).unwrap();
        assert_eq!(c.mesh.quadratic, ["eyes", "csf"]);
        // An explicit hex route is kept, and refused with the option named.
        let e = nahum_with(&["--quadratic", "all", "--method", "hex"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("quadratic"), "{e}");
        assert!(nahum_with(&[]).unwrap().mesh.quadratic.is_empty());
    }

    #[test]
    fn tet10_flag_picks_the_formulation() {
        assert_eq!(nahum_with(&[]).unwrap().tet10, Tet10Formulation::default());
        for (arg, f) in [
            ("composite", Tet10Formulation::Composite),
            ("composite-nodal", Tet10Formulation::CompositeNodal),
            ("nodal-pressure", Tet10Formulation::NodalPressure),
            ("element-pressure", Tet10Formulation::ElementPressure),
        ] {
            let c = nahum_with(&["--quadratic", "paper", "--tet10", arg]).unwrap();
            assert_eq!(c.tet10, f);
            // The JSON spelling round-trips.
            let json = serde_json::to_string(&c).unwrap();
            assert_eq!(ScenarioConfig::from_json(&json, "x").unwrap().tet10, f);
        }
        let e = nahum_with(&["--tet10", "p3"]).unwrap_err().to_string();
        assert!(e.contains("--tet10"), "{e}");
    }
}
