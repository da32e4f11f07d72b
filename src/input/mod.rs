//! Opening a motion on a model: every format through one function, [`open_motion`], that the
//! command line and the viewer share.
//!
//! | name or path | what it is | how it reaches the model |
//! |---|---|---|
//! | `walk`, `kick_front`, `kick_side` | the embedded CMU clips ([`motion_file::embedded`]) | their scale set applied to the base model |
//! | `*.json` | Sinew's motion format ([`motion_file`]) | likewise |
//! | `*.bvh` | a motion-capture clip | the base model scaled to the skeleton, inverse kinematics per frame ([`bvh`], [`ik`]) |
//! | `*.mot`, `*.sto` | OpenSim coordinates of the base model | low-passed ([`signal`], 6 Hz by default, as OpenSim's ID tool) |
//!
//! Every result is a B-spline [`Motion`] with its provenance ([`MotionFile`]) and the motion's
//! own model (the base model scaled).

pub mod bvh;
pub mod checks;
pub mod detect;
pub mod ik;
pub mod motion_file;
pub mod rig;
pub mod signal;

use std::path::{Path, PathBuf};

use sinew_model::{ModelSpec, ScaleSet};
use sinew_solver::motion::{FitOptions, Motion, SplineError, fit};

use crate::states::{StatesError, motion_states};
use bvh::{BvhImport, BvhImportOptions, MocapError};
use motion_file::{MotionFile, MotionFileError};

/// How [`open_motion`] reads and fits a motion.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenOptions {
    /// Zero-phase low-pass cutoff for `.mot`/`.sto` coordinates \[Hz\] (`None`: unfiltered).
    /// Default 6 Hz, as OpenSim's ID tool and the subject01 setup.
    pub lowpass_hz: Option<f64>,
    /// BVH import settings. Default: everything detected (rig, unit, axes, calibration).
    pub bvh: BvhImportOptions,
    /// Spline fit of sampled sources (BVH, `.mot`). Default: knots every 0.02 s, smoothing 1e-4.
    pub fit: FitOptions,
    /// Only the part `[t0, t1]` of the motion \[s from its start\] (`None`: all of it). A long
    /// clip is cut before it is fitted, so the cost follows the window, not the clip: a BVH
    /// fits only the window's frames, a `.mot` is filtered over the window and a margin of
    /// `max(2 s, 10/cutoff)` on each side (the filter's transient), a Sinew motion is cropped.
    pub window: Option<(f64, f64)>,
}

impl Default for OpenOptions {
    fn default() -> Self {
        Self {
            lowpass_hz: Some(6.0),
            bvh: BvhImportOptions::default(),
            fit: FitOptions { spacing: 0.02, smoothing: 1e-4 },
            window: None,
        }
    }
}

/// Why a motion could not be opened. Each variant names the file to check.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// Neither an embedded motion nor a file of a known kind.
    #[error("`{name}`: unknown motion; expected walk, kick_front, kick_side, or a .json, .bvh, .mot or .sto file")]
    Unknown {
        /// The name given.
        name: String,
    },
    /// A Sinew motion file.
    #[error(transparent)]
    MotionFile(#[from] MotionFileError),
    /// A BVH or `.mot` file that could not be read.
    #[error(transparent)]
    Import(#[from] sinew_io::ImportError),
    /// A BVH clip that could not be mapped onto the model.
    #[error("{path}: {source}")]
    Bvh {
        /// The clip.
        path: PathBuf,
        /// The cause.
        source: MocapError,
    },
    /// A `.mot` that does not fit the model, or its filtering.
    #[error(transparent)]
    States(#[from] StatesError),
    /// The spline fit of the samples.
    #[error("{path}: fitting the motion's spline: {source}")]
    Spline {
        /// The motion.
        path: PathBuf,
        /// The cause.
        source: SplineError,
    },
    /// A time window outside the motion.
    #[error("window [{t0}, {t1}] s is not inside the motion's [0, {duration}] s")]
    Window {
        /// Start \[s\].
        t0: f64,
        /// End \[s\].
        t1: f64,
        /// The motion's duration \[s\].
        duration: f64,
    },
    /// A `.mot` read for one span ([`read_source_span`]) opened for a window outside it.
    #[error("{}: only {from:.3}–{to:.3} s of the file were read, and the window [{t0}, {t1}] s needs more (read it with `read_span_for` of this window)", path.display())]
    Unread {
        /// The file.
        path: PathBuf,
        /// The window asked for \[s from the file's start\].
        t0: f64,
        /// Its end \[s\].
        t1: f64,
        /// Start of the rows read \[s from the file's start\].
        from: f64,
        /// Their end \[s\].
        to: f64,
    },
    /// The base model scaled to the motion does not compile.
    #[error("the model scaled to `{name}`: {source}")]
    Model {
        /// The motion.
        name: String,
        /// The cause.
        source: sinew_model::ModelError,
    },
}

/// A motion file as read, before it is mapped onto a model (kept by the viewer, so that
/// another model re-maps it without reading the file again).
#[derive(Debug, Clone)]
pub enum Source {
    /// A Sinew motion (embedded or `.json`), with the name or path it was opened by.
    Sinew(Box<MotionFile>, String),
    /// A BVH clip.
    Bvh(Box<sinew_io::bvh::Bvh>, PathBuf),
    /// An OpenSim `.mot`/`.sto` of the model's coordinates: its rows (every row, or only those
    /// of a span: [`read_source_span`]) and where the file's rows lie in time.
    Mot(Box<sinew_io::Storage>, sinew_io::StorageExtent, PathBuf),
}

/// A motion on its model.
#[derive(Debug, Clone)]
pub struct OpenedMotion {
    /// Provenance and fit settings (name, credits, source, base model name, scale set, the
    /// source's sampling rate). For sampled sources it is the fit of the samples.
    pub file: MotionFile,
    /// The motion's own model: the base model scaled to the motion.
    pub spec: ModelSpec,
    /// The motion (coordinates of `spec`, from 0 to its duration).
    pub motion: Motion,
    /// For BVH sources: the rig fit, through which an edit goes back onto the clip.
    pub bvh: Option<BvhImport>,
}

/// Reads `name` (an embedded motion's name or a path) without mapping it.
///
/// # Errors
/// [`InputError::Unknown`] for an unknown name or extension; read and parse errors naming the
/// file.
pub fn read_source(name: &str) -> Result<Source, InputError> {
    read_source_span(name, None)
}

/// [`read_source`] that, for a `.mot`/`.sto`, keeps only the rows within `span` (`[from, to]`
/// \[s\] from the file's first row; the others are checked but not parsed), so that a window
/// of a long file costs what the window costs. `map_source` then needs a window within the
/// span, with the low-pass filter's margin ([`OpenOptions::window`]); [`read_span_for`] gives
/// one. Other kinds of motion are read whole.
///
/// # Errors
/// As [`read_source`]; a span with no row.
pub fn read_source_span(name: &str, span: Option<(f64, f64)>) -> Result<Source, InputError> {
    if let Some(f) = motion_file::embedded(name) {
        return Ok(Source::Sinew(Box::new(f), name.to_owned()));
    }
    let path = Path::new(name);
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("json") => Ok(Source::Sinew(Box::new(MotionFile::read(path)?), name.to_owned())),
        Some("bvh") => Ok(Source::Bvh(Box::new(sinew_io::bvh::read_bvh(path)?), path.to_owned())),
        Some("mot" | "sto") => {
            let (storage, extent) = sinew_io::read_storage_span(path, span)?;
            Ok(Source::Mot(Box::new(storage), extent, path.to_owned()))
        }
        _ => Err(InputError::Unknown { name: name.to_owned() }),
    }
}

/// Maps a read source onto `base` (named `base_name`, e.g. `gait2392` or the `.osim` path).
///
/// # Errors
/// A motion that does not fit the model, a failed IK or spline fit.
pub fn map_source(
    source: &Source,
    base: &ModelSpec,
    base_name: &str,
    options: &OpenOptions,
) -> Result<OpenedMotion, InputError> {
    match source {
        Source::Sinew(file, name) => {
            let spec = file.scaled_model(base).map_err(|source| InputError::Model { name: name.clone(), source })?;
            let model = spec.compile().map_err(|source| InputError::Model { name: name.clone(), source })?;
            let mut motion = file.motion_for(&model, Path::new(name))?;
            if let Some((t0, t1)) = options.window {
                motion = crop(&motion, t0, t1)?;
            }
            Ok(OpenedMotion { file: (**file).clone(), spec, motion, bvh: None })
        }
        Source::Bvh(clip, path) => {
            let mut bvh_options = options.bvh.clone();
            bvh_options.window = options.window;
            let imp = bvh::import_bvh(clip, base, &bvh_options)
                .map_err(|source| InputError::Bvh { path: path.clone(), source })?;
            let mut opened = from_samples(path, &imp.model, base_name, &imp.time, &imp.q, imp.scale.clone(), options)?;
            opened.file.capture = Some(imp.report.decisions.clone());
            opened.bvh = Some(imp);
            Ok(opened)
        }
        Source::Mot(storage, extent, path) => {
            let model = base.compile().map_err(|source| InputError::Model { name: stem(path), source })?;
            let (first, last) = (extent.start, extent.end);
            let time = storage.time();
            let (kept0, kept1) = (time.first().copied().unwrap_or(first), time.last().copied().unwrap_or(first));
            // Rows left unread for a span must not be needed.
            let partial = storage.nrows() != extent.rows;
            let (t0, t1, cut) = match options.window {
                Some((a, b)) => {
                    if !(a.is_finite() && b.is_finite() && a >= 0.0 && b > a && first + b <= last + 1e-9) {
                        return Err(InputError::Window { t0: a, t1: b, duration: last - first });
                    }
                    let margin = filter_margin(options);
                    let (lo, hi) = ((first + a - margin).max(first), (first + b + margin).min(last));
                    if partial && (lo < kept0 - 1e-9 || hi > kept1 + 1e-9) {
                        let (from, to) = (kept0 - first, kept1 - first);
                        return Err(InputError::Unread { path: path.clone(), t0: a, t1: b, from, to });
                    }
                    (Some(first + a), Some(first + b), Some(rows_between(storage, lo, hi)))
                }
                None if partial => {
                    let (from, to) = (kept0 - first, kept1 - first);
                    return Err(InputError::Unread { path: path.clone(), t0: 0.0, t1: last - first, from, to });
                }
                None => (None, None, None),
            };
            let st = match cut {
                Some(part) => motion_states(&model, &part, path, options.lowpass_hz, t0, t1)?,
                None => motion_states(&model, storage, path, options.lowpass_hz, None, None)?,
            };
            from_samples(path, base, base_name, &st.time, &st.q, ScaleSet::uniform(1.0, None), options)
        }
    }
}

/// The margin a `.mot` window is filtered with on each side \[s\]: `max(2 s, 10/cutoff)`.
fn filter_margin(options: &OpenOptions) -> f64 {
    options.lowpass_hz.map_or(0.0, |fc| (10.0 / fc).max(2.0))
}

/// The span of a `.mot` to read ([`read_source_span`]) for `window` \[s from its start\] padded
/// by `padding` \[s\] on each side and opened with `options` (its filter margin, and 1 s to
/// spare); `None` without a window.
#[must_use]
pub fn read_span_for(window: Option<(f64, f64)>, padding: f64, options: &OpenOptions) -> Option<(f64, f64)> {
    let (a, b) = window?;
    let extra = padding.max(0.0) + filter_margin(options) + 1.0;
    Some(((a - extra).max(0.0), b + extra))
}

/// The rows of `storage` with times in `[t0, t1]` (a copy of just that part).
fn rows_between(storage: &sinew_io::Storage, t0: f64, t1: f64) -> sinew_io::Storage {
    let time = storage.time();
    let i0 = time.partition_point(|&t| t < t0);
    let i1 = time.partition_point(|&t| t <= t1);
    let columns = storage.columns().iter().map(|c| c[i0..i1].to_vec()).collect();
    sinew_io::Storage::new(
        storage.name(),
        storage.labels().to_vec(),
        time[i0..i1].to_vec(),
        columns,
        storage.in_degrees(),
    )
}

/// Opens `name` (an embedded motion, a Sinew `.json`, a `.bvh` clip or a `.mot`/`.sto`) on
/// `base` (named `base_name`): [`read_source`] then [`map_source`].
///
/// ```
/// let base = sinew::gait2392();
/// let opened = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
/// assert!(opened.motion.duration > 2.0); // seconds
/// assert_eq!(opened.motion.n_coordinates(), 23);
/// ```
///
/// # Errors
/// As [`read_source`] and [`map_source`].
pub fn open_motion(
    name: &str,
    base: &ModelSpec,
    base_name: &str,
    options: &OpenOptions,
) -> Result<OpenedMotion, InputError> {
    map_source(&read_source(name)?, base, base_name, options)
}

/// A sampled motion (times from its first sample) fitted with its provenance.
fn from_samples(
    path: &Path,
    spec: &ModelSpec,
    base_name: &str,
    time: &[f64],
    q: &[Vec<f64>],
    scale: ScaleSet,
    options: &OpenOptions,
) -> Result<OpenedMotion, InputError> {
    let model = spec.compile().map_err(|source| InputError::Model { name: stem(path), source })?;
    let t0 = time.first().copied().unwrap_or(0.0);
    let time: Vec<f64> = time.iter().map(|t| t - t0).collect();
    let (mut file, motion) = MotionFile::from_samples(&model, &time, q, &options.fit)
        .map_err(|source| InputError::Spline { path: path.to_owned(), source })?;
    file.name = stem(path);
    file.source = path.display().to_string();
    file.model = base_name.to_owned();
    file.scale = scale;
    Ok(OpenedMotion { file, spec: spec.clone(), motion, bvh: None })
}

fn stem(path: &Path) -> String {
    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

/// The part `[t0, t1]` of `motion` \[s\] as a motion of its own (resampled at 200 Hz and
/// refitted with the same control-point density).
///
/// # Errors
/// A window outside the motion or too short for a spline.
pub fn crop(motion: &Motion, t0: f64, t1: f64) -> Result<Motion, InputError> {
    if !(t0.is_finite() && t1.is_finite() && t0 >= 0.0 && t1 > t0 && t1 <= motion.duration + 1e-9) {
        return Err(InputError::Window { t0, t1, duration: motion.duration });
    }
    let nq = motion.n_coordinates();
    #[allow(clippy::cast_precision_loss)]
    let spacing = motion.duration / (motion.n_control() - 3) as f64;
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = ((t1 - t0) * 200.0).round().max(8.0) as usize;
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let mut times = Vec::with_capacity(n + 1);
    let mut samples = Vec::with_capacity(n + 1);
    for k in 0..=n {
        #[allow(clippy::cast_precision_loss)]
        let t = t0 + (t1 - t0) * k as f64 / n as f64;
        motion.eval(t, &mut q, &mut v, &mut a);
        times.push(t - t0);
        samples.push(q.clone());
    }
    fit(&times, &samples, &FitOptions { spacing, smoothing: 1e-6 })
        .map(|(m, _)| m)
        .map_err(|source| InputError::Spline { path: PathBuf::from("(window)"), source })
}
