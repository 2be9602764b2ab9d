//! The `headmodel` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use headmodel::anatomy::{
    build_default_head, default_head, inspect, write_montage, HeadInputs, HeadOptions,
    StructureTable, TEMPLATE_BREADTH, TEMPLATE_LENGTH,
};
use headmodel::image::{
    paint_mesh, read_labels, read_stl, write_labels, OverwriteRule, StlUnits, Transform,
};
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
        /// Anisotropic scale factors about the MNI origin, "sx,sy,sz" (default: scaled to a
        /// 50th-percentile male, length 197 mm and breadth 155 mm; "1,1,1" keeps the
        /// template's size).
        #[arg(long, value_parser = parse_scale, conflicts_with_all = ["length_mm", "breadth_mm"])]
        scale: Option<[f64; 3]>,
        /// Target head length in mm (glabella–opisthocranion, as `inspect` measures it).
        #[arg(long, requires = "breadth_mm")]
        length_mm: Option<f64>,
        /// Target head breadth in mm (maximum left–right width above the eyes).
        #[arg(long, requires = "length_mm")]
        breadth_mm: Option<f64>,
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
    /// Voxelise a closed STL surface (a helmet, a probe, a CAD part) into a label volume:
    /// placed by p' = R·(S·p) + t, painted where the overwrite rule allows (paper §2.1.3).
    PaintStl {
        /// Label volume to edit; default: the embedded default head.
        #[arg(long)]
        labels: Option<PathBuf>,
        /// The closed STL surface (ASCII or binary).
        #[arg(long)]
        stl: PathBuf,
        /// Length unit of the STL coordinates: m, cm, mm, um or in.
        #[arg(long, default_value = "mm")]
        units: String,
        /// Scale factors "sx,sy,sz" (or one factor), applied first.
        #[arg(long, default_value = "1")]
        scale: String,
        /// Rotation "rx,ry,rz" in degrees about x, then y, then z (R = Rz·Ry·Rx).
        #[arg(long, default_value = "0,0,0", allow_hyphen_values = true)]
        rotate_deg: String,
        /// Translation "tx,ty,tz" in millimetres (RAS), applied last.
        #[arg(long, default_value = "0,0,0", allow_hyphen_values = true)]
        translate_mm: String,
        /// Label to paint: a structure key of the table or a number 1–255.
        #[arg(long)]
        structure: String,
        /// What the part may overwrite: all, background, only:ID,ID… or except:ID,ID…
        #[arg(long, default_value = "background")]
        overwrite: String,
        /// Output label volume (.nii or .nii.gz).
        #[arg(long)]
        out: PathBuf,
    },
    /// Evaluate a material of the library (uniaxial, shear, volumetric, relaxation):
    /// writes the response curve as CSV and PNG.
    Material(headmodel::material::evaluate::MaterialArgs),
    /// Mesh a label volume (default: the embedded head) into voxel hexahedra with
    /// membranes and sets; writes a VTU and prints the quality report.
    Mesh(headmodel::mesh::cli::MeshArgs),
    /// Run a load case on the head (Nahum impact, frontal blast, or a JSON configuration)
    /// and write CSV histories, a VTU series, PNG figures, a summary and a report into a
    /// folder named at the end.
    Simulate {
        #[command(subcommand)]
        case: headmodel::scenario::cli::CaseArg,
    },
}

fn parse_triple(what: &str, s: &str) -> Result<[f64; 3], String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == 1 && what == "--scale" => Ok([v[0]; 3]),
        Ok(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => Ok([v[0], v[1], v[2]]),
        _ => Err(format!(
            "{what} \"{s}\" is not three comma-separated finite numbers"
        )),
    }
}

fn parse_ids(table: &StructureTable, list: &str) -> Result<Vec<u8>, String> {
    list.split(',')
        .map(|x| parse_label(table, x.trim()))
        .collect()
}

fn parse_label(table: &StructureTable, s: &str) -> Result<u8, String> {
    if let Ok(n) = s.parse::<u8>() {
        if n > 0 {
            return Ok(n);
        }
    }
    table
        .by_key(s)
        .map(|st| st.id)
        .ok_or_else(|| format!("\"{s}\" is neither a structure key nor a label 1–255"))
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
            length_mm,
            breadth_mm,
        } => {
            let inp = HeadInputs::load(&inputs)?;
            let mut opts = HeadOptions::default();
            if let Some(s) = scale {
                opts.scale = s;
            }
            if let (Some(l), Some(b)) = (length_mm, breadth_mm) {
                opts.scale =
                    HeadOptions::scale_to(TEMPLATE_LENGTH, TEMPLATE_BREADTH, l * 1e-3, b * 1e-3);
            }
            emit(&format!(
                "scale about the MNI origin: {:.4} × {:.4} × {:.4}\n",
                opts.scale[0], opts.scale[1], opts.scale[2]
            ))?;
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
        Command::PaintStl {
            labels,
            stl,
            units,
            scale,
            rotate_deg,
            translate_mm,
            structure,
            overwrite,
            out,
        } => {
            let table = StructureTable::default_table();
            let mut lab = match labels {
                Some(p) => read_labels(&p)?,
                None => default_head()?.0,
            };
            let units = match units.as_str() {
                "m" => StlUnits::Metre,
                "cm" => StlUnits::Centimetre,
                "mm" => StlUnits::Millimetre,
                "um" => StlUnits::Micrometre,
                "in" => StlUnits::Inch,
                u => return Err(format!("--units \"{u}\" is not one of m, cm, mm, um, in").into()),
            };
            let t = parse_triple("--translate-mm", &translate_mm)?;
            let transform = Transform::identity(units)
                .with_scale(parse_triple("--scale", &scale)?)
                .with_euler_xyz_deg(parse_triple("--rotate-deg", &rotate_deg)?)
                .with_translation([t[0] * 1e-3, t[1] * 1e-3, t[2] * 1e-3]);
            let id = parse_label(&table, &structure)?;
            let rule = match overwrite.as_str() {
                "all" => OverwriteRule::All,
                "background" => OverwriteRule::BackgroundOnly,
                o if o.starts_with("only:") => OverwriteRule::Only(parse_ids(&table, &o[5..])?),
                o if o.starts_with("except:") => {
                    OverwriteRule::AllExcept(parse_ids(&table, &o[7..])?)
                }
                o => {
                    return Err(format!(
                        "--overwrite \"{o}\" is not all, background, only:IDS or except:IDS"
                    )
                    .into())
                }
            };
            let mesh = read_stl(&stl)?;
            let n = paint_mesh(&mut lab, &mesh, &transform, id, &rule)?;
            write_labels(&out, &lab)?;
            let known = table
                .by_id(id)
                .map_or("not in the structure table", |s| s.key.as_str());
            emit(&format!(
                "painted {n} voxels ({:.2} mL) with label {id} ({known}) into {}\n",
                n as f64 * lab.voxel_volume() * 1e6,
                out.display()
            ))?;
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
                    "{} {} elements, {} nodes, {} shells; {}; {} warnings\n",
                    q.elements,
                    q.kind,
                    q.nodes,
                    q.shells,
                    q.headline(),
                    run.report.warnings.len()
                ))?;
            }
            emit(&format!("wrote {}\n", run.out.display()))?;
            if let Some((png, pic)) = &run.picture {
                emit(&format!(
                    "wrote {} ({} x {} px)\n",
                    png.display(),
                    pic.width,
                    pic.height
                ))?;
            }
        }
        Command::Simulate { case } => {
            if let Some(s) = headmodel::scenario::cli::run_cli(&case)? {
                let report = std::fs::read_to_string(s.out_dir.join("report.txt"))?;
                emit(&report)?;
                emit(&format!("results in {}\n", s.out_dir.display()))?;
                if let Some(why) = &s.stopped {
                    return Err(format!(
                        "the run stopped at {:.3} ms: {why} (outputs so far are in {})",
                        s.time * 1e3,
                        s.out_dir.display()
                    )
                    .into());
                }
            }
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
