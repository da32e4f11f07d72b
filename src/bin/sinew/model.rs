//! Model inspection and conversion.

use anyhow::{Context, Result};
use clap::Subcommand;

use crate::args::*;

/// `sinew model …`.
#[derive(Subcommand)]
pub enum ModelCommand {
    /// Bodies, coordinates, muscles, groups and mass of a model.
    Info {
        /// A .osim file, a Sinew .json model, or `gait2392`.
        model: String,
    },
    /// Convert a model (e.g. an .osim) into Sinew's own JSON format.
    Convert {
        /// A .osim file, a Sinew .json model, or `gait2392`.
        model: String,
        /// Output .json file.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Runs `sinew model …`.
pub fn run(command: ModelCommand) -> Result<()> {
    match command {
        ModelCommand::Info { model } => {
            // An imported model's notes (what was approximated or left out) come first.
            if Path::new(&model).extension().is_some_and(|e| e.eq_ignore_ascii_case("osim")) {
                let import =
                    sinew::io::read_osim(Path::new(&model)).with_context(|| format!("loading model `{model}`"))?;
                for note in &import.notes {
                    eprintln!("note: {note}");
                }
                let compiled = import.spec.compile().with_context(|| format!("compiling model `{model}`"))?;
                print!("{}", sinew::output::tables::model_info(&compiled));
            } else {
                print!("{}", sinew::output::tables::model_info(&load(&model)?));
            }
        }
        ModelCommand::Convert { model, out } => {
            check_outputs(&[Path::new(&model)], &[("--out", &out, JSON)])?;
            let spec = if std::path::Path::new(&model).extension().is_some_and(|e| e == "osim") {
                let import = sinew::io::read_osim(std::path::Path::new(&model))?;
                for note in &import.notes {
                    eprintln!("note: {note}");
                }
                import.spec
            } else {
                sinew::load_model(&model)?
            };
            sinew::io::write_model_json(&spec, &out)?;
            eprintln!("wrote {}", out.display());
        }
    }
    Ok(())
}
