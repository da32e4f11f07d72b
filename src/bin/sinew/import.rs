//! Import a BVH clip onto the model (scaled to the skeleton, fitted by inverse kinematics).

use anyhow::Result;

use crate::args::*;

/// Arguments of `sinew import`.
#[derive(clap::Args)]
pub struct ImportArgs {
    /// The BVH file (its rig, unit and axes are detected; see the flags to state them).
    pub bvh: PathBuf,
    /// A .osim file, a Sinew .json model, `gait2392` or `fullbody`.
    #[arg(long, default_value = "gait2392")]
    pub model: String,
    /// Output: `.mot` (OpenSim, degrees) or `.json` (Sinew's motion format, B-spline).
    #[arg(long)]
    pub out: PathBuf,
    /// Optional JSON report of the fit (RMS joint-centre errors, scale factors).
    #[arg(long)]
    pub report: Option<PathBuf>,
    #[command(flatten)]
    pub clip: BvhArgs,
    /// Credit line of the data, recorded in a `.json` output (default: none).
    #[arg(long)]
    pub credit: Option<String>,
    /// Knot spacing of the spline fit for `.json` output [s].
    #[arg(long, default_value_t = 0.02, value_parser = parse_positive, allow_hyphen_values = true)]
    pub spacing: f64,
}

/// Runs `sinew import`.
pub fn run(args: ImportArgs) -> Result<()> {
    let ImportArgs { bvh, model, out, report, clip: clip_args, credit, spacing } = args;
    let mut inputs: Vec<&Path> = vec![&bvh, Path::new(&model)];
    inputs.extend(clip_args.joints.as_deref());
    let mut outputs: Vec<(&str, &Path, &[&str])> = vec![("--out", &out, &["mot", "sto", "json"])];
    if let Some(p) = &report {
        outputs.push(("--report", p, JSON));
    }
    if let Some(p) = &clip_args.write_joint_map {
        outputs.push(("--write-joint-map", p, JOINT_MAP));
    }
    check_outputs(&inputs, &outputs)?;
    let base = sinew::load_model(&model)?;
    let clip = sinew::io::bvh::read_bvh(&bvh)?;
    let start = std::time::Instant::now();
    // A progress bar on a terminal; indicatif draws nothing when stderr is not one.
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} frames").expect("valid template"),
    );
    bar.set_message("fitting");
    let imp = clip_args.import(&clip, &bvh, &base, &mut |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    let imp = imp?;
    let scaled = imp.model.compile()?;
    let name = bvh.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    if out.extension().is_some_and(|e| e.eq_ignore_ascii_case("json")) {
        let fit = sinew::solver::motion::FitOptions { spacing, smoothing: 1e-4 };
        let (mut file, _) = sinew::input::motion_file::MotionFile::from_samples(&scaled, &imp.time, &imp.q, &fit)?;
        file.name.clone_from(&name);
        file.credits = credit.unwrap_or_default();
        file.capture = Some(imp.report.decisions.clone());
        file.source = format!(
            "{} via `sinew import` (IK RMS joint-centre error {:.4} m)",
            bvh.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
            imp.report.rms_joint_error
        );
        file.model = model.clone();
        file.scale = imp.scale.clone();
        file.write(&out)?;
    } else {
        sinew::io::write_storage(&sinew::input::motion_file::mot_storage(&scaled, &name, &imp.time, &imp.q), &out)?;
    }
    if let Some(p) = report {
        write_atomic(&p, (serde_json::to_string_pretty(&imp.report)? + "\n").as_bytes())?;
    }
    eprintln!(
        "{} frames in {:.0} ms; RMS joint-centre error {:.4} m (max {:.4} m) -> {}",
        imp.report.frames,
        start.elapsed().as_secs_f64() * 1e3,
        imp.report.rms_joint_error,
        imp.report.max_joint_error,
        out.display()
    );
    Ok(())
}
