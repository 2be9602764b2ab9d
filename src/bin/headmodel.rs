//! The `headmodel` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use headmodel::anatomy::{
    build_default_head, default_head, inspect, write_montage, HeadInputs, HeadOptions,
    StructureTable,
};
use headmodel::image::{read_labels, write_labels};
use headmodel::material::MaterialLibrary;

/// HeadModel: an image-based finite-element model of the human head.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Build the default head from the public inputs (see tools/export_inputs.py).
    BuildHead {
        /// Directory with the exported inputs.
        #[arg(long, default_value = "build/inputs")]
        inputs: PathBuf,
        /// Output label volume (.nii or .nii.gz).
        #[arg(long, default_value = "resources/default_head.nii.gz")]
        out: PathBuf,
        /// Output compartment volume (.nii or .nii.gz).
        #[arg(long, default_value = "resources/default_head_compartments.nii.gz")]
        compartments: PathBuf,
        /// Anisotropic scale factors about the MNI origin, "sx,sy,sz".
        #[arg(long, value_parser = parse_scale)]
        scale: Option<[f64; 3]>,
    },
    /// Inspect a label volume: per-structure volumes and masses, head dimensions, brain and
    /// intracranial volume, head mass, and a PNG montage of mid-slices.
    Inspect {
        /// Label volume (.nii or .nii.gz); default: the embedded default head.
        #[arg(long)]
        labels: Option<PathBuf>,
        /// Compartment volume on the same grid (for the intracranial volume); default: the
        /// default head's when --labels is not given.
        #[arg(long)]
        compartments: Option<PathBuf>,
        /// Output PNG montage of axial, coronal and sagittal mid-slices.
        #[arg(long, default_value = "out/inspect.png")]
        png: PathBuf,
    },
    /// Evaluate a material of the library (uniaxial, shear, volumetric, relaxation):
    /// writes the response curve as CSV and PNG.
    Material(headmodel::material::evaluate::MaterialArgs),
    /// Mesh a label volume (default: the embedded head) into voxel hexahedra with
    /// membranes and sets; writes a VTU and prints the quality report.
    Mesh(headmodel::mesh::cli::MeshArgs),
}

fn parse_scale(s: &str) -> Result<[f64; 3], String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == 3 => Ok([v[0], v[1], v[2]]),
        _ => Err(format!("\"{s}\" is not three comma-separated numbers")),
    }
}

fn run(cli: Cli) -> Result<(), Box<dyn std::error::Error>> {
    match cli.command {
        Command::BuildHead {
            inputs,
            out,
            compartments,
            scale,
        } => {
            let inp = HeadInputs::load(&inputs)?;
            let mut opts = HeadOptions::default();
            if let Some(s) = scale {
                opts.scale = s;
            }
            let head = build_default_head(&inp, &opts)?;
            for (stage, t) in &head.timings {
                eprintln!("{stage:>20}: {:8.3} s", t.as_secs_f64());
            }
            write_labels(&out, &head.labels)?;
            write_labels(&compartments, &head.compartments)?;
            emit(&format!(
                "wrote {} and {}\n",
                out.display(),
                compartments.display()
            ))?;
        }
        Command::Inspect {
            labels,
            compartments,
            png,
        } => {
            let (lab, comp) = match labels {
                Some(p) => (
                    read_labels(&p)?,
                    compartments.map(|c| read_labels(&c)).transpose()?,
                ),
                None => {
                    let (l, c) = default_head()?;
                    (l, Some(c))
                }
            };
            let table = StructureTable::default_table();
            let lib = MaterialLibrary::default();
            let density = |key: &str| lib.get(key).ok().map(|m| m.density());
            let report = inspect(&lab, &table, &density, comp.as_ref())?;
            emit(&report.to_string())?;
            if let Some(dir) = png.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)?;
            }
            write_montage(&png, &lab, &table, 2)?;
            emit(&format!("montage: {}\n", png.display()))?;
        }
        Command::Material(args) => {
            let report = headmodel::material::evaluate::run_cli(&args)?;
            emit(&format!(
                "wrote {} ({} rows) and {}\n",
                report.csv.display(),
                report.curve.rows.len(),
                report.png.display()
            ))?;
        }
        Command::Mesh(args) => {
            let run = headmodel::mesh::cli::run_cli(&args)?;
            if args.report {
                emit(&run.report.to_string())?;
            } else {
                let q = &run.report.quality;
                emit(&format!(
                    "{} {} elements, {} nodes, {} shells; min scaled Jacobian {:.3}; {} warnings\n",
                    q.elements,
                    q.kind,
                    q.nodes,
                    q.shells,
                    q.min_scaled_jacobian,
                    run.report.warnings.len()
                ))?;
            }
            emit(&format!("wrote {}\n", run.out.display()))?;
        }
    }
    Ok(())
}

/// Write to standard output; a closed pipe (e.g. `| head`) ends the output quietly.
fn emit(text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        r => r,
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("headmodel: error: {e}");
            ExitCode::FAILURE
        }
    }
}
