//! What the subcommands share: argument parsers, the motion arguments, model loading, the
//! progress bar, the output checks made before anything is computed, atomic writes.

pub use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// Arguments shared by the commands that read a motion.
#[derive(clap::Args)]
pub struct MotionArgs {
    /// A .osim file, a Sinew .json model, `gait2392` or `fullbody`.
    #[arg(long)]
    pub model: String,
    /// Coordinates over time (.mot/.sto: one column per coordinate).
    #[arg(long)]
    pub motion: PathBuf,
    /// Zero-phase low-pass cutoff for the coordinates [Hz] (OpenSim's ID tool uses 6), within [0.5, 1000].
    #[arg(long = "lowpass-hz", value_parser = parse_lowpass, allow_hyphen_values = true)]
    pub lowpass_hz: Option<f64>,
    /// First time [s] (default: the motion's start).
    #[arg(long, value_parser = parse_finite, allow_hyphen_values = true)]
    pub start: Option<f64>,
    /// Last time [s] (default: the motion's end).
    #[arg(long, value_parser = parse_finite, allow_hyphen_values = true)]
    pub end: Option<f64>,
    /// Gravity in ground, `gx,gy,gz` [m/s²] (default: the model's), magnitude at most 1000.
    #[arg(long, value_parser = parse_gravity, allow_hyphen_values = true)]
    pub gravity: Option<[f64; 3]>,
}

/// The contact settings shared by `so` and `transform` (`sinew::contact_plan`).
#[derive(clap::Args, Clone)]
pub struct ContactArgs {
    /// Contact: largest height of a touching point above the floor [m], within [0, 1000].
    #[arg(long = "contact-height", default_value_t = 0.06, value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub contact_height: f64,
    /// Contact: largest speed of a touching point relative to the floor or the treadmill belt
    /// [m/s], within [0, 1000].
    #[arg(long = "contact-speed", default_value_t = 0.5, value_parser = parse_nonneg, allow_hyphen_values = true)]
    pub contact_speed: f64,
    /// Treadmill belt: `auto` (estimated from the stance feet; over ground it comes out 0),
    /// `SPEED` [m/s] (the belt runs backwards, against the way the motion faces),
    /// `SPEED,X:Y:Z` (the subject runs along the ground direction X:Y:Z, the belt the other
    /// way), or `off` (a still floor; the default).
    #[arg(long, default_value = "off", value_parser = parse_treadmill, allow_hyphen_values = true)]
    pub treadmill: sinew::contact_plan::Treadmill,
}

impl ContactArgs {
    /// The settings (the model's gravity unless `gravity` is given), checked.
    pub fn settings(&self, gravity: Option<[f64; 3]>) -> Result<sinew::contact_plan::ContactSettings> {
        let mut s = sinew::contact_plan::ContactSettings::new(sinew::dynamics::ContactThresholds {
            max_height: self.contact_height,
            max_speed: self.contact_speed,
            belt: [0.0; 3],
        });
        s.treadmill = self.treadmill;
        s.gravity = gravity;
        s.validate().context("--contact-height, --contact-speed or --treadmill")?;
        Ok(s)
    }
}

/// Prints what the contact plan found: the belt when a treadmill was asked for, and every
/// warning of the support check (on stderr, prefixed by `what`, e.g. the motion's path; its
/// times shifted by `offset` [s], the plan's start in the clip).
pub fn report_contacts(
    plan: &sinew::contact_plan::ContactPlan,
    treadmill: sinew::contact_plan::Treadmill,
    what: &str,
    offset: f64,
) {
    use sinew::contact_plan::Treadmill;
    match treadmill {
        Treadmill::Off => {}
        Treadmill::Auto => eprintln!("{what}: {}", plan.estimate.summary()),
        Treadmill::Speed { .. } => {
            let b = plan.belt;
            eprintln!("{what}: treadmill belt {:.2} m/s ({:.2}, 0, {:.2}) as given", b[0].hypot(b[2]), b[0], b[2]);
        }
    }
    for w in &plan.warnings {
        let mut w = w.clone();
        w.t0 += offset;
        w.t1 += offset;
        eprintln!("warning: {what}: {w}");
    }
}

/// clap value parser: `auto`, `off`, `SPEED` or `SPEED,X:Y:Z`.
pub fn parse_treadmill(s: &str) -> Result<sinew::contact_plan::Treadmill, String> {
    s.parse()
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

/// clap value parser: `R,L` or one figure in degrees within ±90, returned in radians.
pub fn parse_sole_pitch(s: &str) -> Result<[f64; 2], String> {
    let v: Vec<f64> = s.split(',').map(|x| within(x, -90.0, false, 90.0, " degrees")).collect::<Result<_, _>>()?;
    match v.as_slice() {
        [a] => Ok([a.to_radians(); 2]),
        [r, l] => Ok([r.to_radians(), l.to_radians()]),
        _ => Err(format!("expected one or two angles in degrees (right,left), got `{s}`")),
    }
}

/// A number as typed (the parsers below bound it).
fn number(s: &str) -> Result<f64, String> {
    s.trim().parse::<f64>().map_err(|e| format!("`{s}`: {e}"))
}

/// A number within `[lo, hi]` (`(lo, hi]` when `open_lo`), `unit` after the range in the error.
fn within(s: &str, lo: f64, open_lo: bool, hi: f64, unit: &str) -> Result<f64, String> {
    let x = number(s)?;
    let above = if open_lo { x > lo } else { x >= lo };
    if x.is_finite() && above && x <= hi {
        Ok(x)
    } else {
        Err(format!("must be within {}{lo}, {hi}]{unit}, got `{s}`", if open_lo { "(" } else { "[" }))
    }
}

/// An integer within `lo..=hi`.
fn count_within(s: &str, lo: usize, hi: usize) -> Result<usize, String> {
    let n: usize = s.trim().parse().map_err(|e| format!("`{s}`: {e}"))?;
    if (lo..=hi).contains(&n) { Ok(n) } else { Err(format!("must be within {lo}..={hi}, got {n}")) }
}

/// clap value parser: a finite number (no NaN, no infinity).
pub fn parse_finite(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if x.is_finite() { Ok(x) } else { Err(format!("must be a finite number, got `{s}`")) }
}

/// clap value parser: a finite number >= 0 (weights, factors, thresholds, stiffness, rest).
pub fn parse_nonneg(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if x.is_finite() && x >= 0.0 { Ok(x) } else { Err(format!("must be a finite number >= 0, got `{s}`")) }
}

/// clap value parser: a finite number > 0.
pub fn parse_positive(s: &str) -> Result<f64, String> {
    let x = number(s)?;
    if x.is_finite() && x > 0.0 { Ok(x) } else { Err(format!("must be a finite number > 0, got `{s}`")) }
}

/// clap value parser: a sample rate within (0, 1000] Hz.
pub fn parse_rate(s: &str) -> Result<f64, String> {
    within(s, 0.0, true, 1000.0, " Hz")
}

/// clap value parser: a low-pass cutoff within [0.5, 1000] Hz.
pub fn parse_lowpass(s: &str) -> Result<f64, String> {
    within(s, 0.5, false, 1000.0, " Hz")
}

/// clap value parser: a height factor within [0.3, 3].
pub fn parse_scale_height(s: &str) -> Result<f64, String> {
    within(s, 0.3, false, 3.0, "")
}

/// clap value parser: a body mass within (10, 500] kg.
pub fn parse_mass(s: &str) -> Result<f64, String> {
    within(s, 10.0, true, 500.0, " kg")
}

/// clap value parser: repetitions within 1..=1000.
pub fn parse_repetitions(s: &str) -> Result<usize, String> {
    count_within(s, 1, 1000)
}

/// clap value parser: iterations per pass within 0..=100000.
pub fn parse_iterations(s: &str) -> Result<usize, String> {
    count_within(s, 0, 100_000)
}

/// clap value parser: a step interval >= 1.
pub fn parse_step_interval(s: &str) -> Result<usize, String> {
    let n: usize = s.trim().parse().map_err(|e| format!("`{s}`: {e}"))?;
    if n >= 1 { Ok(n) } else { Err(format!("must be an integer >= 1, got {n}")) }
}

/// clap value parser: gravity `gx,gy,gz`, finite, magnitude at most 1000 m/s².
pub fn parse_gravity(s: &str) -> Result<[f64; 3], String> {
    let g = parse_vec3(s)?;
    let norm = g.iter().map(|c| c * c).sum::<f64>().sqrt();
    if norm <= 1000.0 {
        Ok(g)
    } else {
        Err(format!("magnitude must be within [0, 1000] m/s², got {norm:.4e} (`{s}`)"))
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
            "k" => band.stiffness = parse_nonneg(v).map_err(|e| format!("band k: {e}"))?,
            "rest" => band.rest_length = parse_nonneg(v).map_err(|e| format!("band rest: {e}"))?,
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
    #[arg(long = "unit-scale", value_parser = parse_positive, allow_hyphen_values = true)]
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
    /// The floor's height above the clip's origin along up [m] (0 keeps the clip's floor;
    /// default: where the fitted feet rest, the 5th percentile of the lowest foot point).
    #[arg(long = "floor", allow_hyphen_values = true)]
    pub floor: Option<f64>,
    /// The sole pitch [degrees], `R,L` or one figure for both: the clip's toe joint sits where
    /// the model's MTP is when turned about the ankle by it, toe down (0 aims the MTP at the
    /// toe joint; default: measured in the clip's flat stance so that the model's foot stands
    /// flat where the clip's does).
    #[arg(long = "sole-pitch", value_parser = parse_sole_pitch, allow_hyphen_values = true)]
    pub sole_pitch: Option<[f64; 2]>,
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
            floor: self.floor,
            sole_pitch: self.sole_pitch,
        };
        Ok(sinew::input::bvh::BvhImportOptions { overrides, rig, window: None })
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

/// Extensions of a motion output (`sinew::output::Format::of`).
pub const MOTION: &[&str] = &["mot", "sto", "glb", "json", "bvh"];
/// Extensions of an OpenSim table (static optimization, inverse dynamics).
pub const TABLE: &[&str] = &["sto", "mot"];
/// A CSV output.
pub const CSV: &[&str] = &["csv"];
/// A JSON output (reports, models).
pub const JSON: &[&str] = &["json"];
/// A joint map (`--write-joint-map`).
pub const JOINT_MAP: &[&str] = &["toml"];
/// An output folder (created if missing), not a file.
pub const FOLDER: &[&str] = &[];

/// Checks every output before anything is read or computed: no output is one of the `inputs`
/// or another output, each has an extension in its allowed list (a [`FOLDER`] output is a
/// folder), and its folder exists and is writable. Errors name the flag and the path.
pub fn check_outputs(inputs: &[&Path], outputs: &[(&str, &Path, &[&str])]) -> Result<()> {
    let inputs: Vec<(&Path, PathBuf)> = inputs.iter().map(|p| (*p, identity(p))).collect();
    let mut seen: Vec<(&str, PathBuf)> = Vec::new();
    for &(flag, path, allowed) in outputs {
        let id = identity(path);
        if let Some((input, _)) = inputs.iter().find(|(_, i)| *i == id) {
            anyhow::bail!(
                "{flag} {}: is the input {} (an output never overwrites an input; choose another path)",
                path.display(),
                input.display()
            );
        }
        if let Some((other, _)) = seen.iter().find(|(_, s)| *s == id) {
            anyhow::bail!("{flag} {}: is also the path of {other} (each output needs its own path)", path.display());
        }
        seen.push((flag, id));
        if allowed.is_empty() {
            check_folder_output(flag, path)?;
        } else {
            check_extension(flag, path, allowed)?;
            check_file_output(flag, path)?;
        }
    }
    Ok(())
}

/// The path as the file system sees it: canonical when it exists, else its folder's canonical
/// path joined with its name, else the absolute path.
fn identity(p: &Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(p) {
        return c;
    }
    let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_owned());
    match (abs.parent(), abs.file_name()) {
        (Some(dir), Some(name)) => std::fs::canonicalize(dir).map_or_else(|_| abs.clone(), |d| d.join(name)),
        _ => abs,
    }
}

fn check_extension(flag: &str, path: &Path, allowed: &[&str]) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if ext.as_deref().is_some_and(|e| allowed.contains(&e)) {
        return Ok(());
    }
    let list = allowed.iter().map(|e| format!(".{e}")).collect::<Vec<_>>().join(", ");
    match ext {
        Some(e) => anyhow::bail!("{flag} {}: unknown output extension `.{e}` (use {list})", path.display()),
        None => anyhow::bail!("{flag} {}: no file extension (use {list})", path.display()),
    }
}

/// The folder of a file output exists and is writable, and the path is not a folder.
fn check_file_output(flag: &str, path: &Path) -> Result<()> {
    anyhow::ensure!(!path.is_dir(), "{flag} {}: is a folder, not a file", path.display());
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    anyhow::ensure!(dir.is_dir(), "{flag} {}: the folder {} does not exist", path.display(), dir.display());
    probe(flag, path, dir)
}

/// An output folder: an existing folder, or a path whose nearest existing ancestor is a
/// folder (it is created); writable either way.
fn check_folder_output(flag: &str, path: &Path) -> Result<()> {
    if path.exists() {
        anyhow::ensure!(path.is_dir(), "{flag} {}: exists and is not a folder", path.display());
        return probe(flag, path, path);
    }
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_owned());
    let Some(dir) = abs.ancestors().skip(1).find(|a| a.exists()) else {
        anyhow::bail!("{flag} {}: no existing folder above it", path.display());
    };
    anyhow::ensure!(dir.is_dir(), "{flag} {}: {} is not a folder", path.display(), dir.display());
    probe(flag, path, dir)
}

/// Creates and removes a probe file in `dir`.
fn probe(flag: &str, path: &Path, dir: &Path) -> Result<()> {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let p = dir.join(format!(".sinew-probe-{}-{n}", std::process::id()));
    match std::fs::OpenOptions::new().write(true).create_new(true).open(&p) {
        Ok(f) => {
            drop(f);
            let _ = std::fs::remove_file(&p);
            Ok(())
        }
        Err(e) => anyhow::bail!("{flag} {}: cannot write in the folder {}: {e}", path.display(), dir.display()),
    }
}

/// Writes `bytes` to `path` atomically (`sinew::io::write_atomic`: a temporary file beside
/// it, then a rename; a failed write leaves the old file).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(sinew::io::write_atomic(path, bytes)?)
}
