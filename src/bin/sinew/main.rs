//! The `sinew` command-line program: one module per subcommand, each a thin layer over the
//! library.

// ImportError carries file, line and element context; errors are cold.
#![allow(clippy::result_large_err)]

mod args;
mod balance;
mod batch;
mod demo;
mod export;
mod id;
mod import;
mod kinematics;
mod model;
mod so;
mod transform;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// Sinew: physiologically based motion editing with a musculoskeletal model.
#[derive(Parser)]
#[command(name = "sinew", version, about)]
struct Cli {
    /// On an error, print its backtrace too (captured when `RUST_BACKTRACE=1` is set).
    #[arg(short, long, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Model inspection and conversion.
    Model {
        #[command(subcommand)]
        command: model::ModelCommand,
    },
    /// Musculotendon lengths and moment arms (and body poses) at given poses.
    Kinematics(kinematics::KinematicsArgs),
    /// Inverse dynamics: generalized forces of a motion (`--motion`) or of prescribed states (`--states`).
    Id(id::IdArgs),
    /// Static optimization: muscle forces, activations and residuals per frame.
    So(so::SoArgs),
    /// Import a BVH clip onto the model (scaled to the skeleton, fitted by inverse kinematics).
    Import(import::ImportArgs),
    /// Export a Sinew motion (`.json`, or an embedded one: walk, kick_front, kick_side, walk_fullbody, kick_front_fullbody) as `.mot`,
    /// `.glb` (glTF binary with the bodies as animated boxes), `.json`, or `.bvh` on the original
    /// clip's skeleton (`--bvh`).
    Export(export::ExportArgs),
    /// Transform a motion: the nearest motion the changed body (or world) can perform
    /// (first pass: the capture made feasible for the default body; second pass: the conditions).
    Transform(Box<transform::TransformArgs>),
    /// Run one of the paper's experiments on the embedded assets: motions, summary.json, plot.png.
    Demo(demo::DemoArgs),
    /// Balance per frame: zero moment point, centre of mass, touching contact points, tau_plus.
    Balance(balance::BalanceArgs),
    /// Transform every item of a manifest (clips × conditions), several at once, resumable:
    /// one motion and report per item and a summary table.
    Batch(batch::BatchArgs),
}

/// Errors print as their message chain, one cause a line; a backtrace only with `-v` (not
/// because `RUST_BACKTRACE` is set in a developer's environment).
fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            if cli.verbose {
                eprintln!("\n{}", e.backtrace());
            }
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Model { command } => model::run(command),
        Command::Kinematics(a) => kinematics::run(a),
        Command::Id(a) => id::run(a),
        Command::So(a) => so::run(a),
        Command::Import(a) => import::run(a),
        Command::Export(a) => export::run(a),
        Command::Transform(a) => transform::run(*a),
        Command::Demo(a) => demo::run(a),
        Command::Balance(a) => balance::run(a),
        Command::Batch(a) => batch::run(a),
    }
}
