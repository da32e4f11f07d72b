//! Writing a motion out: one [`export_motion`] for every format the command line and the
//! viewer write, and the text and CSV tables of the other commands ([`tables`]).
//!
//! | extension | what is written |
//! |---|---|
//! | `.mot` | OpenSim coordinates (degrees for rotations, `inDegrees=yes`) |
//! | `.glb` | glTF binary: the bodies as animated boxes, for Blender and the like |
//! | `.json` | Sinew's motion format (B-spline refit with the provenance's settings) |
//! | `.bvh` | the edit carried back onto the clip's own rig (needs the clip it came from) |

pub mod tables;

use std::path::{Path, PathBuf};

use sinew_io::bvh::Bvh;
use sinew_model::Model;
use sinew_solver::motion::{FitOptions, Motion, SplineError};

use crate::input::bvh::{BvhImport, MocapError, transfer_edit};
use crate::input::motion_file::{MotionFile, MotionFileError, mot_storage};

/// An output format, chosen by the file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// OpenSim `.mot`.
    Mot,
    /// glTF binary `.glb`.
    Glb,
    /// Sinew motion `.json`.
    Json,
    /// BVH on the clip's rig `.bvh`.
    Bvh,
}

impl Format {
    /// The format of `path` by its extension (case-insensitive; `.sto` writes a `.mot` table).
    ///
    /// # Errors
    /// [`OutputError::UnknownFormat`] for any other extension.
    pub fn of(path: &Path) -> Result<Self, OutputError> {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("mot" | "sto") => Ok(Self::Mot),
            Some("glb") => Ok(Self::Glb),
            Some("json") => Ok(Self::Json),
            Some("bvh") => Ok(Self::Bvh),
            _ => Err(OutputError::UnknownFormat { path: path.to_owned() }),
        }
    }
}

/// Why a motion could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// An extension no writer knows.
    #[error("unknown output format: use .mot, .sto, .glb, .json or .bvh ({path})")]
    UnknownFormat {
        /// The output.
        path: PathBuf,
    },
    /// `.bvh` output without the clip the motion came from.
    #[error("`.bvh` output needs the clip the motion was imported from (its rig carries the edit) ({path})")]
    NeedsRig {
        /// The output.
        path: PathBuf,
    },
    /// Writing failed.
    #[error("cannot write the file: {source} ({path})")]
    Io {
        /// The output.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A table writer failed.
    #[error(transparent)]
    Table(#[from] sinew_io::ImportError),
    /// Sampling or refitting the motion failed (a rate that is not positive, too few samples).
    #[error("{path}: {source}")]
    Spline {
        /// The output.
        path: PathBuf,
        /// The cause.
        source: SplineError,
    },
    /// The Sinew motion writer failed.
    #[error(transparent)]
    MotionFile(#[from] MotionFileError),
    /// The edit could not be carried onto the rig.
    #[error("{path}: {source}")]
    Rig {
        /// The output.
        path: PathBuf,
        /// The cause.
        source: MocapError,
    },
}

/// The clip a motion was imported from, through which `.bvh` output carries the edit back.
#[derive(Debug, Clone, Copy)]
pub struct Rig<'a> {
    /// The clip as read.
    pub clip: &'a Bvh,
    /// The import (the fitted original motion on the scaled model).
    pub import: &'a BvhImport,
}

/// What [`export_motion`] writes.
#[derive(Debug, Clone, Copy)]
pub struct Export<'a> {
    /// The model the motion moves.
    pub model: &'a Model,
    /// The motion.
    pub motion: &'a Motion,
    /// Its name (in the `.mot` header, the glTF scene, the `.json`).
    pub name: &'a str,
    /// Sampling rate of `.mot`, `.glb` and of the `.json` refit \[Hz\].
    pub rate: f64,
    /// Provenance for `.json` (credits, source, base model name, scale set, fit settings).
    pub provenance: Option<&'a MotionFile>,
    /// The clip's rig, for `.bvh`; the motion is sampled at the clip's frame times stretched to
    /// its duration.
    pub rig: Option<Rig<'a>>,
}

/// Writes `export` to `path` in the format of its extension.
///
/// ```
/// let base = sinew::gait2392();
/// let walk = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
/// let model = walk.spec.compile().unwrap();
/// let out = std::env::temp_dir().join("sinew-doc-walk.mot");
/// let export = sinew::output::Export {
///     model: &model,
///     motion: &walk.motion,
///     name: "walk",
///     rate: 60.0, // Hz
///     provenance: Some(&walk.file),
///     rig: None,
/// };
/// sinew::output::export_motion(&out, &export).unwrap();
/// assert!(std::fs::read_to_string(&out).unwrap().contains("inDegrees=yes"));
/// ```
///
/// # Errors
/// An unknown extension, `.bvh` without a rig, a non-positive rate, or a failed write (each
/// naming the file).
pub fn export_motion(path: &Path, export: &Export) -> Result<(), OutputError> {
    let spline = |source| OutputError::Spline { path: path.to_owned(), source };
    match Format::of(path)? {
        Format::Mot => {
            let (time, q) = export.motion.resample(export.rate).map_err(spline)?;
            sinew_io::write_storage(&mot_storage(export.model, export.name, &time, &q), path)?;
        }
        Format::Glb => {
            let (time, q) = export.motion.resample(export.rate).map_err(spline)?;
            let bytes = sinew_io::glb::glb_bytes(export.model, export.name, &time, &q);
            sinew_io::write_atomic(path, &bytes)?;
        }
        Format::Json => {
            let (time, q) = export.motion.resample(export.rate).map_err(spline)?;
            let fit = export.provenance.map_or(FitOptions { spacing: 0.02, smoothing: 1e-4 }, |p| FitOptions {
                spacing: p.spacing,
                smoothing: p.smoothing,
            });
            let (mut file, _) = MotionFile::from_samples(export.model, &time, &q, &fit).map_err(spline)?;
            file.name = export.name.to_owned();
            if let Some(p) = export.provenance {
                file.credits.clone_from(&p.credits);
                file.source.clone_from(&p.source);
                file.model.clone_from(&p.model);
                file.scale = p.scale.clone();
            }
            file.write(path)?;
        }
        Format::Bvh => {
            let rig = export.rig.ok_or_else(|| OutputError::NeedsRig { path: path.to_owned() })?;
            let imp = rig.import;
            let clip_duration = imp.time.last().copied().unwrap_or(0.0);
            let stretch = if clip_duration > 0.0 { export.motion.duration / clip_duration } else { 1.0 };
            let times: Vec<f64> = imp.time.iter().map(|t| t * stretch).collect();
            let edited = export.motion.sample_at(&times);
            let rig_err = |source| OutputError::Rig { path: path.to_owned(), source };
            let model = imp.model.compile().map_err(|e| rig_err(MocapError::Model(e)))?;
            let out = transfer_edit(rig.clip, imp, &model, &edited).map_err(rig_err)?;
            sinew_io::bvh::write_bvh(&out, path)?;
        }
    }
    Ok(())
}
