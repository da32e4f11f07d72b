//! What the subcommands share: argument parsers, the motion arguments, model loading, the
//! progress bar.

pub use std::path::PathBuf;

use anyhow::{Context, Result};

/// Arguments shared by the commands that read a motion.
#[derive(clap::Args)]
pub struct MotionArgs {
    /// A .osim file, a Sinew .json model, or `gait2392`.
    #[arg(long)]
    pub model: String,
    /// Coordinates over time (.mot/.sto: one column per coordinate).
    #[arg(long)]
    pub motion: PathBuf,
    /// Zero-phase low-pass cutoff for the coordinates [Hz] (OpenSim's ID tool uses 6).
    #[arg(long = "lowpass-hz")]
    pub lowpass_hz: Option<f64>,
    /// First time [s] (default: the motion's start).
    #[arg(long)]
    pub start: Option<f64>,
    /// Last time [s] (default: the motion's end).
    #[arg(long)]
    pub end: Option<f64>,
    /// Gravity in ground, `gx,gy,gz` [m/s²] (default: the model's).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub gravity: Option<[f64; 3]>,
}

/// clap value parser.
pub fn parse_strength(s: &str) -> Result<(String, f64), String> {
    let (name, factor) = s.split_once('=').ok_or_else(|| format!("expected GROUP=FACTOR, got `{s}`"))?;
    let f: f64 = factor.trim().parse().map_err(|e| format!("`{factor}`: {e}"))?;
    if !(f.is_finite() && f >= 0.0) {
        return Err(format!("strength factor must be a finite number >= 0, got {f}"));
    }
    Ok((name.trim().to_owned(), f))
}

/// clap value parser.
pub fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> =
        s.split(',').map(|x| x.trim().parse::<f64>().map_err(|e| format!("`{x}`: {e}"))).collect::<Result<_, _>>()?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!("expected three finite numbers gx,gy,gz, got `{s}`")),
    }
}

/// clap value parser.
pub fn parse_window(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("expected T0,T1, got `{s}`"))?;
    let a: f64 = a.trim().parse().map_err(|e| format!("`{a}`: {e}"))?;
    let b: f64 = b.trim().parse().map_err(|e| format!("`{b}`: {e}"))?;
    if !(a.is_finite() && b.is_finite() && a >= 0.0 && b > a) {
        return Err(format!("window needs 0 <= T0 < T1, got {a},{b}"));
    }
    Ok((a, b))
}

/// clap value parser.
pub fn parse_band(s: &str) -> Result<sinew::dynamics::ElasticBand, String> {
    let mut band = sinew::dynamics::ElasticBand {
        body: String::new(),
        attachment: [0.0; 3],
        anchor: [0.0; 3],
        stiffness: -1.0,
        rest_length: 0.0,
    };
    let mut anchor = false;
    let triple = |v: &str| -> Result<[f64; 3], String> { parse_vec3(&v.replace(':', ",")) };
    for part in s.split(',') {
        let (k, v) = part.split_once('=').ok_or_else(|| format!("`{part}`: expected KEY=VALUE in `{s}`"))?;
        match k.trim() {
            "body" => band.body = v.trim().to_owned(),
            "anchor" => {
                band.anchor = triple(v)?;
                anchor = true;
            }
            "at" => band.attachment = triple(v)?,
            "k" => band.stiffness = v.trim().parse().map_err(|e| format!("k `{v}`: {e}"))?,
            "rest" => band.rest_length = v.trim().parse().map_err(|e| format!("rest `{v}`: {e}"))?,
            other => return Err(format!("unknown band key `{other}` (body, anchor, at, k, rest)")),
        }
    }
    if band.body.is_empty() || !anchor || band.stiffness < 0.0 {
        return Err(format!("a band needs body=…, anchor=X:Y:Z and k=…, got `{s}`"));
    }
    Ok(band)
}

/// A progress bar over `passes` passes on a terminal (hidden otherwise).
pub fn progress_bar(passes: usize) -> indicatif::ProgressBar {
    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        indicatif::ProgressBar::new(passes as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed:>4} [{bar:30}] {pos}/{len} passes {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// Loads and compiles a model by name or path.
pub fn load(name: &str) -> Result<sinew::model::Model> {
    let spec = sinew::load_model(name).with_context(|| format!("loading model `{name}`"))?;
    spec.compile().with_context(|| format!("compiling model `{name}`"))
}

/// The parsed command line's own model loader for commands that take a base spec.
pub fn load_spec(name: &str) -> Result<sinew::model::ModelSpec> {
    sinew::load_model(name).with_context(|| format!("loading model `{name}`"))
}

/// How a BVH clip is read: everything is detected unless given here.
#[derive(clap::Args, Clone, Default)]
pub struct BvhArgs {
    /// Metres per BVH unit (default: detected from the leg length; CMU: 0.056444, cm: 0.01).
    #[arg(long = "unit-scale")]
    pub unit_scale: Option<f64>,
    /// The file's up axis `x,y,z` (default: detected; most files 0,1,0, some 0,0,1).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub up: Option<[f64; 3]>,
    /// The file's forward axis `x,y,z`, the way the subject faces in the calibration frame
    /// (default: detected from the hips).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub forward: Option<[f64; 3]>,
    /// The calibration frame, a neutral pose (default: a T-pose at frame 0, else the frame with
    /// the straightest legs).
    #[arg(long = "calibration-frame")]
    pub calibration_frame: Option<usize>,
    /// First motion frame (default: 1 after a T-pose frame 0 the motion leaves, else 0).
    #[arg(long = "first-frame")]
    pub first_frame: Option<usize>,
    /// A joint map `role = "JointName"` for a rig whose names are not recognized.
    #[arg(long)]
    pub joints: Option<PathBuf>,
    /// Where to write a starter joint map when the rig is not recognized.
    #[arg(long = "write-joint-map")]
    pub write_joint_map: Option<PathBuf>,
    /// Failed plausibility checks are errors, not warnings.
    #[arg(long)]
    pub strict: bool,
}

impl BvhArgs {
    /// The import options, reading the joint map if one is given.
    pub fn options(&self, clip: &sinew::io::bvh::Bvh) -> Result<sinew::input::bvh::BvhImportOptions> {
        let rig = match &self.joints {
            Some(p) => Some(sinew::input::rig::read_map(clip, p)?),
            None => None,
        };
        let overrides = sinew::input::detect::Overrides {
            unit_scale: self.unit_scale,
            up: self.up,
            forward: self.forward,
            calibration_frame: self.calibration_frame,
            first_frame: self.first_frame,
        };
        Ok(sinew::input::bvh::BvhImportOptions { overrides, rig })
    }

    /// Imports `clip` (read from `path`) onto `base`: prints the rig and the decisions, warns
    /// on every failed check (an error with `--strict`), and on an unrecognized rig writes the
    /// starter map if asked.
    pub fn import(
        &self,
        clip: &sinew::io::bvh::Bvh,
        path: &std::path::Path,
        base: &sinew::model::ModelSpec,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<sinew::input::bvh::BvhImport> {
        let options = self.options(clip)?;
        let imp = match sinew::input::bvh::import_bvh_with_progress(clip, base, &options, progress) {
            Ok(imp) => imp,
            Err(e @ sinew::input::bvh::MocapError::Rig(_)) => {
                if let Some(map) = &self.write_joint_map {
                    sinew::input::rig::write_starter_map(clip, map)?;
                    eprintln!("wrote a starter joint map to {} (fill it in, then pass --joints)", map.display());
                }
                return Err(anyhow::Error::new(e).context(format!("reading the rig of {}", path.display())));
            }
            Err(e) => return Err(anyhow::Error::new(e).context(format!("importing {}", path.display()))),
        };
        report_import(&imp, path, self.strict)?;
        Ok(imp)
    }
}

/// Prints the rig and the decisions in one line each, and every failed check as a warning
/// (an error when `strict`).
pub fn report_import(imp: &sinew::input::bvh::BvhImport, path: &std::path::Path, strict: bool) -> Result<()> {
    eprintln!("{}: {}", path.display(), imp.report.rig);
    eprintln!("{}: {}", path.display(), imp.report.decisions.summary());
    let failed: Vec<String> = imp.failed_checks().map(sinew::input::checks::Check::warning).collect();
    for w in &failed {
        eprintln!("warning: {}: {w}", path.display());
    }
    if strict && !failed.is_empty() {
        anyhow::bail!("{}: {} plausibility check(s) failed (--strict)", path.display(), failed.len());
    }
    Ok(())
}
