//! Export a Sinew motion (`.json`, or an embedded one: walk, kick_front, kick_side) as `.mot`,
//! `.glb` (glTF binary with the bodies as animated boxes), or `.bvh` on the original clip's
//! skeleton (`--bvh`).

use anyhow::{Context, Result};

use crate::args::*;

/// Arguments of `sinew export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The motion.
    pub motion: String,
    /// Output `.mot` (coordinates in degrees), `.glb` or `.bvh`.
    #[arg(long)]
    pub out: PathBuf,
    /// For `.bvh` output: the clip the motion was imported from (its rig carries the edit).
    #[arg(long)]
    pub bvh: Option<PathBuf>,
    /// Sampling rate [Hz] (default: the source's).
    #[arg(long)]
    pub rate: Option<f64>,
}

/// Runs `sinew export`.
pub fn run(args: ExportArgs) -> Result<()> {
    let ExportArgs { motion, out, bvh, rate } = args;
    let file = match sinew::input::motion_file::embedded(&motion) {
        Some(f) => f,
        None => sinew::input::motion_file::MotionFile::read(std::path::Path::new(&motion))?,
    };
    let base_name = if file.model.is_empty() { "gait2392" } else { &file.model };
    let base = load_spec(base_name)?;
    let model = file.scaled_model(&base)?.compile()?;
    let m = file.motion_for(&model, std::path::Path::new(&motion))?;
    // For `.bvh`: the clip the motion came from, imported again for its rig.
    let clip = match (&bvh, sinew::output::Format::of(&out)?) {
        (Some(p), sinew::output::Format::Bvh) => Some((p, sinew::io::bvh::read_bvh(p)?)),
        (None, sinew::output::Format::Bvh) => {
            anyhow::bail!("`.bvh` output needs --bvh ORIGINAL.bvh (the clip the motion came from)")
        }
        _ => None,
    };
    let options = sinew::input::bvh::BvhImportOptions::cmu();
    let import = clip.as_ref().map(|(_, c)| sinew::input::bvh::import_bvh(c, &base, &options)).transpose()?;
    let rig = match (&clip, &import) {
        (Some((_, c)), Some(i)) => Some(sinew::output::Rig { clip: c, options: &options, import: i }),
        _ => None,
    };
    let export = sinew::output::Export {
        model: &model,
        motion: &m,
        name: &file.name,
        rate: rate.unwrap_or(file.sample_rate),
        provenance: Some(&file),
        rig,
    };
    sinew::output::export_motion(&out, &export).with_context(|| format!("exporting {motion}"))?;
    match &clip {
        Some((p, _)) => eprintln!("the edit on the rig of {} -> {}", p.display(), out.display()),
        None => eprintln!("{} -> {}", motion, out.display()),
    }
    Ok(())
}
