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
