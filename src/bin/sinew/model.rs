//! Model inspection and conversion.

use anyhow::{Context, Result};
use clap::Subcommand;

use crate::args::*;

/// `sinew model …`.
#[derive(Subcommand)]
pub enum ModelCommand {
    /// Bodies, coordinates, muscles, groups and mass of a model.
    Info {
        /// A .osim file, a Sinew .json model, `gait2392` or `fullbody`.
        model: String,
    },
    /// Convert a model (e.g. an .osim) into Sinew's own JSON format.
    Convert {
        /// A .osim file, a Sinew .json model, `gait2392` or `fullbody`.
        model: String,
        /// Output .json file.
        #[arg(long)]
        out: PathBuf,
    },
    /// Build Sinew's full-body model: a legs-and-trunk model (gait2392) with two arms from an
    /// arm26-like model (the right arm as given, the left its mirror image) and de Leva's
    /// segment masses; `assets/models/fullbody.json` is this command's output.
    WithArms {
        /// The legs and trunk: a .osim file, a Sinew .json model, or `gait2392`.
        #[arg(long, default_value = "gait2392")]
        legs: String,
        /// The arm: OpenSim's arm26.osim (or a model laid out as it is).
        #[arg(long)]
        arm: String,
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
        ModelCommand::WithArms { legs, arm, out } => {
            check_outputs(&[Path::new(&legs), Path::new(&arm)], &[("--out", &out, JSON)])?;
            let legs_spec = load_spec(&legs)?;
            let arm_spec = load_spec(&arm)?;
            let spec = sinew::model::fullbody::with_arms(&legs_spec, &arm_spec)
                .with_context(|| format!("attaching the arms of `{arm}` to `{legs}`"))?;
            let model = spec.compile().context("compiling the full-body model")?;
            sinew::io::write_model_json(&spec, &out)?;
            eprintln!(
                "wrote {} ({} coordinates, {} muscles, {} actuators)",
                out.display(),
                model.nq(),
                model.nmuscles(),
                spec.actuators.len()
            );
        }
    }
    Ok(())
}
