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
enum Command {}

fn main() {
    let cli = Cli::parse();
    match cli.command {}
}
