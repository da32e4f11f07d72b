//! Musculotendon lengths and moment arms (and body poses) at given poses.

use anyhow::Result;

use crate::args::*;

/// Arguments of `sinew kinematics`.
#[derive(clap::Args)]
pub struct KinematicsArgs {
    /// A .osim file, a Sinew .json model, `gait2392` or `fullbody`.
    #[arg(long)]
    pub model: String,
    /// CSV `pose_id,<coordinate names...>` in SI units (rad, m); missing coordinates take defaults.
    #[arg(long)]
    pub poses: PathBuf,
    /// Output CSV `pose_id,muscle,quantity,coordinate,value`.
    #[arg(long)]
    pub out: PathBuf,
    /// Optional output CSV of body poses in ground.
    #[arg(long)]
    pub bodies: Option<PathBuf>,
}

/// Runs `sinew kinematics`.
pub fn run(args: KinematicsArgs) -> Result<()> {
    let KinematicsArgs { model, poses, out, bodies } = args;
    let mut outputs: Vec<(&str, &Path, &[&str])> = vec![("--out", &out, CSV)];
    if let Some(p) = &bodies {
        outputs.push(("--bodies", p, CSV));
    }
    check_outputs(&[&poses, Path::new(&model)], &outputs)?;
    let model = load(&model)?;
    let table = sinew::io::table::read_csv(&poses)?;
    let poses = sinew::output::tables::read_poses(&model, &table)?;
    let (csv, body_csv) = sinew::output::tables::kinematics_csv(&model, &poses, bodies.is_some());
    write_atomic(&out, csv.as_bytes())?;
    if let (Some(path), Some(text)) = (bodies, body_csv) {
        write_atomic(&path, text.as_bytes())?;
    }
    Ok(())
}
