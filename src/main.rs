//! The `sinew` command-line program.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

/// Sinew: physiologically based motion editing with a musculoskeletal model.
#[derive(Parser)]
#[command(name = "sinew", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Model inspection and conversion.
    Model {
        #[command(subcommand)]
        command: ModelCommand,
    },
    /// Musculotendon lengths and moment arms (and body poses) at given poses.
    Kinematics {
        /// A .osim file, a Sinew .json model, or `gait2392`.
        #[arg(long)]
        model: String,
        /// CSV `pose_id,<coordinate names...>` in SI units (rad, m); missing coordinates take defaults.
        #[arg(long)]
        poses: PathBuf,
        /// Output CSV `pose_id,muscle,quantity,coordinate,value`.
        #[arg(long)]
        out: PathBuf,
        /// Optional output CSV of body poses in ground.
        #[arg(long)]
        bodies: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum ModelCommand {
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

fn load(name: &str) -> Result<sinew::model::Model> {
    let spec = sinew::load_model(name).with_context(|| format!("loading model `{name}`"))?;
    spec.compile().with_context(|| format!("compiling model `{name}`"))
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Model { command: ModelCommand::Info { model } } => {
            print!("{}", sinew::report::model_info(&load(&model)?));
        }
        Command::Model { command: ModelCommand::Convert { model, out } } => {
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
        Command::Kinematics { model, poses, out, bodies } => {
            let model = load(&model)?;
            let table = sinew::io::table::read_csv(&poses)?;
            let poses = sinew::report::read_poses(&model, &table)?;
            let (csv, body_csv) = sinew::report::kinematics_csv(&model, &poses, bodies.is_some());
            std::fs::write(&out, csv).with_context(|| format!("writing {}", out.display()))?;
            if let (Some(path), Some(text)) = (bodies, body_csv) {
                std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            }
        }
    }
    Ok(())
}
