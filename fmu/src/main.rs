//! `cargo run -p headmodel-fmu --release`: builds the cdylib (`cargo build -p
//! headmodel-ffi --release`) and packages `target/fmu/HeadModel.fmu`.
//!
//! Options: `--so PATH` packages that library instead of building it; `--out PATH` writes
//! the FMU there; `--write-model-description` rewrites the committed
//! `modeldescription/modelDescription.xml` from the variable table and exits.

use std::path::PathBuf;
use std::process::Command;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let root = root.canonicalize()?;
    let mut args = std::env::args().skip(1);
    let mut so = None;
    let mut out = root.join("target/fmu/HeadModel.fmu");
    while let Some(a) = args.next() {
        match a.as_str() {
            "--so" => so = Some(PathBuf::from(args.next().ok_or("--so needs a path")?)),
            "--out" => out = PathBuf::from(args.next().ok_or("--out needs a path")?),
            "--write-model-description" => {
                let p = root.join("modeldescription/modelDescription.xml");
                std::fs::write(&p, headmodel_modeldescription::model_description())?;
                println!("wrote {}", p.display());
                return Ok(());
            }
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let so = match so {
        Some(p) => p,
        None => {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let status = Command::new(cargo)
                .args(["build", "-p", "headmodel-ffi", "--release"])
                .current_dir(&root)
                .status()?;
            if !status.success() {
                return Err("cargo build -p headmodel-ffi --release failed".into());
            }
            let target = std::env::var("CARGO_TARGET_DIR")
                .map(PathBuf::from)
                .unwrap_or_else(|_| root.join("target"));
            target.join("release/libHeadModel.so")
        }
    };
    let entries = headmodel_fmu::fmu_entries(&root, &so)?;
    let bytes = headmodel_fmu::zip(&entries)?;
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&out, &bytes)?;
    println!(
        "wrote {} ({} bytes, {} files)",
        out.display(),
        bytes.len(),
        entries.len()
    );
    for (name, data) in &entries {
        println!("  {name} ({} bytes)", data.len());
    }
    Ok(())
}
