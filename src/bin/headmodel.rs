//! The `headmodel` command line.

use clap::{Parser, Subcommand};

/// HeadModel: an image-based finite-element model of the human head.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Evaluate a material of the library (uniaxial, shear, volumetric, relaxation):
    /// writes the response curve as CSV and PNG.
    Material(headmodel::material::evaluate::MaterialArgs),
}

fn main() {
    let cli = Cli::parse();
    match cli.command {
        Command::Material(args) => match headmodel::material::evaluate::run_cli(&args) {
            Ok(report) => println!(
                "wrote {} ({} rows) and {}",
                report.csv.display(),
                report.curve.rows.len(),
                report.png.display()
            ),
            Err(e) => {
                eprintln!("headmodel material: {e}");
                std::process::exit(1);
            }
        },
    }
}
