//! Export a motion (a Sinew `.json`, an embedded one, an OpenSim `.mot`/`.sto` with `--model`, or
//! a `.bvh` clip) as `.mot`, `.glb` (glTF binary with the bodies as animated boxes), `.json`, or
//! `.bvh` on the original clip's rig (`--bvh`, in the clip's own unit and axes).

use anyhow::{Context, Result};

use crate::args::*;

/// Arguments of `sinew export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The motion: `walk`, `kick_front`, `kick_side` (`walk_fullbody`, `kick_front_fullbody` on `fullbody`), a Sinew `.json`, an OpenSim `.mot`/`.sto`
    /// (coordinates of `--model`, unfiltered) or a `.bvh` clip.
    pub motion: String,
    /// The model of a `.mot`/`.sto`, the base model of a `.bvh` (default: the motion's own, or
    /// gait2392).
    #[arg(long)]
    pub model: Option<String>,
    /// Output `.mot` (coordinates in degrees), `.glb`, `.json` or `.bvh`.
    #[arg(long)]
    pub out: PathBuf,
    /// For `.bvh` output: the clip the motion was imported from (its rig carries the edit;
    /// default: the motion itself when it is a `.bvh`).
    #[arg(long)]
    pub bvh: Option<PathBuf>,
    /// Sampling rate [Hz] (default: the source's), within (0, 1000].
    #[arg(long, value_parser = parse_rate, allow_hyphen_values = true)]
    pub rate: Option<f64>,
    #[command(flatten)]
    pub clip: BvhArgs,
}

/// Runs `sinew export`.
pub fn run(args: ExportArgs) -> Result<()> {
    let mut inputs: Vec<&Path> = vec![Path::new(&args.motion)];
    inputs.extend(args.model.as_deref().map(Path::new));
    inputs.extend(args.bvh.as_deref());
    inputs.extend(args.clip.joints.as_deref());
    let mut outputs: Vec<(&str, &Path, &[&str])> = vec![("--out", &args.out, MOTION)];
    if let Some(p) = &args.clip.write_joint_map {
        outputs.push(("--write-joint-map", p, JOINT_MAP));
    }
    check_outputs(&inputs, &outputs)?;
    let format = sinew::output::Format::of(&args.out)?;
    // The base model: given, or the one a Sinew motion names.
    let embedded = sinew::input::motion_file::embedded(&args.motion);
    let named = match (&args.model, &embedded) {
        (Some(m), _) => m.clone(),
        (None, Some(f)) if !f.model.is_empty() => f.model.clone(),
        _ if args.motion.to_ascii_lowercase().ends_with(".json") => {
            let f = sinew::input::motion_file::MotionFile::read(std::path::Path::new(&args.motion))?;
            if f.model.is_empty() { "gait2392".to_owned() } else { f.model }
        }
        _ => "gait2392".to_owned(),
    };
    let base = load_spec(&named)?;
    let source = sinew::input::read_source(&args.motion)?;
    let mut open = sinew::input::OpenOptions { lowpass_hz: None, ..Default::default() };
    if let sinew::input::Source::Bvh(clip, _) = &source {
        open.bvh = args.clip.options(clip)?;
    }
    let opened = sinew::input::map_source(&source, &base, &named, &open)
        .with_context(|| format!("opening `{}`", args.motion))?;
    if let Some(imp) = &opened.bvh {
        report_import(imp, std::path::Path::new(&args.motion), args.clip.strict)?;
    }
    let model = opened.spec.compile()?;
    // `.bvh`: the clip's rig, read the way the motion was (its recorded capture decisions).
    let clip_path = match (&args.bvh, format) {
        (Some(p), _) => Some(p.clone()),
        (None, sinew::output::Format::Bvh) if matches!(source, sinew::input::Source::Bvh(..)) => {
            Some(PathBuf::from(&args.motion))
        }
        (None, sinew::output::Format::Bvh) => {
            anyhow::bail!("`.bvh` output needs --bvh ORIGINAL.bvh (the clip the motion came from)")
        }
        _ => None,
    };
    let rig_clip = match &clip_path {
        Some(p) if format == sinew::output::Format::Bvh => Some(sinew::io::bvh::read_bvh(p)?),
        _ => None,
    };
    let import = match (&rig_clip, &opened.bvh) {
        (Some(_), Some(imp)) if args.bvh.is_none() => Some(imp.clone()),
        (Some(c), _) => Some(import_like(c, &base, &opened.file, &args.clip)?),
        _ => None,
    };
    let rig = match (&rig_clip, &import) {
        (Some(c), Some(i)) => Some(sinew::output::Rig { clip: c, import: i }),
        _ => None,
    };
    let export = sinew::output::Export {
        model: &model,
        motion: &opened.motion,
        name: &opened.file.name,
        rate: args.rate.unwrap_or(opened.file.sample_rate),
        provenance: Some(&opened.file),
        rig,
    };
    sinew::output::export_motion(&args.out, &export).with_context(|| format!("exporting {}", args.motion))?;
    match &clip_path {
        Some(p) => eprintln!("the edit on the rig of {} -> {}", p.display(), args.out.display()),
        None => eprintln!("{} -> {}", args.motion, args.out.display()),
    }
    Ok(())
}

/// Imports the clip a motion came from, with the unit, axes and calibration the motion file
/// recorded (else the flags).
pub fn import_like(
    clip: &sinew::io::bvh::Bvh,
    base: &sinew::model::ModelSpec,
    file: &sinew::input::motion_file::MotionFile,
    flags: &BvhArgs,
) -> Result<sinew::input::bvh::BvhImport> {
    let mut options = flags.options(clip)?;
    if let Some(d) = &file.capture {
        options.overrides = sinew::input::detect::Overrides {
            unit_scale: Some(d.unit_scale),
            up: Some(d.up),
            forward: Some(d.forward),
            calibration_frame: Some(d.calibration_frame),
            first_frame: Some(d.first_frame),
            floor: Some(d.floor),
            // Measured again from the same clip (the same calibration), unless it was given.
            sole_pitch: d.given.iter().any(|g| g == "sole_pitch").then_some(d.sole_pitch),
        };
    }
    Ok(sinew::input::bvh::import_bvh(clip, base, &options)?)
}
