//! The project's own motion format: a model-mapped motion as B-spline control points (JSON).
//!
//! ```json
//! { "format": "sinew-motion", "version": 1, "name": "...", "credits": "...", "source": "...",
//!   "model": "gait2392", "scale": { ...ScaleSet... }, "coordinates": ["pelvis_tilt", ...],
//!   "duration": 2.858, "sample_rate": 120.0, "spacing": 0.02, "smoothing": 1e-4,
//!   "fit_rms": [...], "control_points": [[...coordinate 0...], ...] }
//! ```
//!
//! Coordinates are in SI (rad, m), in the listed order (the model's). `scale` rebuilds the
//! model the motion was fitted to from the named base model.

use std::path::Path;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use sinew_model::{Model, ModelSpec, ScaleSet};
use sinew_solver::motion::{FitOptions, Motion, fit};

/// The `format` tag of Sinew motion files.
pub const MOTION_FORMAT: &str = "sinew-motion";

/// Largest source sampling rate of a motion file \[Hz\].
pub const MAX_SAMPLE_RATE: f64 = 10_000.0;
/// Largest duration of a motion file \[s\] (24 h).
pub const MAX_DURATION: f64 = 86_400.0;
/// Range of the knot spacing of a motion file \[s\].
pub const SPACING_RANGE: [f64; 2] = [1e-3, 10.0];
/// Largest number of control-point values (coordinates × control points) in a motion file.
pub const MAX_CONTROL_VALUES: usize = 10_000_000;

/// A motion file's content. Unknown fields are errors; [`MotionFile::from_json`] also checks
/// the ranges ([`MotionFile::validate`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionFile {
    /// Always [`MOTION_FORMAT`].
    pub format: String,
    /// Format version (1).
    pub version: u32,
    /// Name of the motion.
    pub name: String,
    /// Credit line of the data.
    pub credits: String,
    /// Where it came from and how it was converted.
    pub source: String,
    /// The base model (`gait2392` for the embedded one).
    pub model: String,
    /// The scaling applied to the base model.
    pub scale: ScaleSet,
    /// Coordinate names, one spline each.
    pub coordinates: Vec<String>,
    /// Duration \[s\], within (0, [`MAX_DURATION`]] = (0, 86 400] s (24 h).
    pub duration: f64,
    /// The sampling rate of the source \[Hz\], within (0, [`MAX_SAMPLE_RATE`]] =
    /// (0, 10 000] Hz.
    pub sample_rate: f64,
    /// Knot spacing of the fit \[s\], within [`SPACING_RANGE`] = [0.001, 10] s.
    pub spacing: f64,
    /// Second-difference penalty of the fit (finite, ≥ 0).
    pub smoothing: f64,
    /// RMS fit error per coordinate \[rad or m\] (finite).
    pub fit_rms: Vec<f64>,
    /// Control points, one list per coordinate (finite), each of the same length: at least 4
    /// and at most `round(duration / spacing) + 4` (the fit's spans plus 3), at most
    /// [`MAX_CONTROL_VALUES`] = 10 million values in all.
    pub control_points: Vec<Vec<f64>>,
    /// For a motion imported from a capture: the unit, axes and calibration it was read with
    /// (so that an edit goes back onto the clip's rig the way it came).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture: Option<crate::input::detect::Decisions>,
}

/// Why a motion file could not be read or used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MotionFileError {
    /// The file could not be read or written.
    #[error("cannot access the file: {source} ({path})")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The JSON is malformed or not a Sinew motion.
    #[error("line {line}, column {column}: {message} ({path})")]
    Json {
        /// The file.
        path: std::path::PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// The content is inconsistent (or does not fit the model).
    #[error("{message} ({path})")]
    Invalid {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl MotionFile {
    /// Checks the ranges and shapes documented on the fields.
    ///
    /// # Errors
    /// [`MotionFileError::Invalid`] naming `path`, the field, the value and the range.
    pub fn validate(&self, path: &Path) -> Result<(), MotionFileError> {
        let bad = |field: &str, value: f64, expected: &str| {
            Err(MotionFileError::Invalid {
                path: path.to_owned(),
                message: format!("`{field}` = {value}: expected {expected}"),
            })
        };
        if !(self.sample_rate.is_finite() && self.sample_rate > 0.0 && self.sample_rate <= MAX_SAMPLE_RATE) {
            return bad("sample_rate", self.sample_rate, "a rate within (0, 10000] Hz");
        }
        if !(self.duration.is_finite() && self.duration > 0.0 && self.duration <= MAX_DURATION) {
            return bad("duration", self.duration, "a duration within (0, 86400] s (24 h)");
        }
        if !(self.spacing.is_finite() && (SPACING_RANGE[0]..=SPACING_RANGE[1]).contains(&self.spacing)) {
            return bad("spacing", self.spacing, "a spacing within [0.001, 10] s");
        }
        if !(self.smoothing.is_finite() && self.smoothing >= 0.0) {
            return bad("smoothing", self.smoothing, "a finite penalty >= 0");
        }
        if let Some(x) = self.fit_rms.iter().find(|x| !x.is_finite()) {
            return bad("fit_rms", *x, "finite values");
        }
        #[allow(clippy::cast_precision_loss)]
        if self.control_points.len() != self.coordinates.len() {
            return bad(
                "control_points",
                self.control_points.len() as f64,
                "one list per coordinate (as many as `coordinates`)",
            );
        }
        let n = self.control_points.first().map_or(0, Vec::len);
        #[allow(clippy::cast_precision_loss)]
        if let Some(c) = self.control_points.iter().find(|c| c.len() != n) {
            return bad("control_points", c.len() as f64, "the same number of control points per coordinate");
        }
        // The fit has round(duration / spacing) spans (fewer for few samples), n = spans + 3.
        #[allow(clippy::cast_precision_loss)]
        let most = (self.duration / self.spacing).round() + 4.0;
        #[allow(clippy::cast_precision_loss)]
        if !self.control_points.is_empty() && (n < 4 || n as f64 > most) {
            return bad(
                "control_points",
                n as f64,
                "between 4 and round(duration / spacing) + 4 control points per coordinate",
            );
        }
        #[allow(clippy::cast_precision_loss)]
        if n.saturating_mul(self.control_points.len()) > MAX_CONTROL_VALUES {
            return bad("control_points", (n * self.control_points.len()) as f64, "at most 10000000 values in all");
        }
        if let Some(x) = self.control_points.iter().flatten().find(|x| !x.is_finite()) {
            return bad("control_points", *x, "finite values");
        }
        Ok(())
    }

    /// Fits samples `q[k]` (model order) at `time[k]` and wraps them with their provenance.
    ///
    /// # Errors
    /// A fit error (too few samples, non-finite values).
    pub fn from_samples(
        model: &Model,
        time: &[f64],
        q: &[Vec<f64>],
        options: &FitOptions,
    ) -> Result<(Self, Motion), sinew_solver::motion::SplineError> {
        let (motion, report) = fit(time, q, options)?;
        #[allow(clippy::cast_precision_loss)]
        let rate = (time.len() - 1) as f64 / (time[time.len() - 1] - time[0]);
        let control_points =
            (0..motion.n_coordinates()).map(|c| motion.control.column(c).iter().copied().collect()).collect();
        Ok((
            Self {
                format: MOTION_FORMAT.into(),
                version: 1,
                name: String::new(),
                credits: String::new(),
                source: String::new(),
                model: String::new(),
                scale: ScaleSet::uniform(1.0, None),
                coordinates: model.coordinates().iter().map(|c| c.name.clone()).collect(),
                duration: motion.duration,
                sample_rate: rate,
                spacing: options.spacing,
                smoothing: options.smoothing,
                fit_rms: report.rms,
                control_points,
                capture: None,
            },
            motion,
        ))
    }

    /// The spline motion, with columns in the order of `model`'s coordinates.
    ///
    /// # Errors
    /// [`MotionFileError::Invalid`] if a model coordinate is missing or the splines are malformed.
    pub fn motion_for(&self, model: &Model, path: &Path) -> Result<Motion, MotionFileError> {
        let invalid = |message: String| MotionFileError::Invalid { path: path.to_owned(), message };
        let n = self.control_points.first().map_or(0, Vec::len);
        if self.control_points.len() != self.coordinates.len() || self.control_points.iter().any(|c| c.len() != n) {
            return Err(invalid("every coordinate needs the same number of control points".into()));
        }
        let mut control = DMatrix::zeros(n, model.nq());
        for (c, coord) in model.coordinates().iter().enumerate() {
            let k = self.coordinates.iter().position(|x| *x == coord.name).ok_or_else(|| {
                let hint = if self.model.is_empty() {
                    String::new()
                } else {
                    format!(
                        " (the motion was fitted to `{}`; open it on that model, or import the clip onto this one{})",
                        self.model,
                        if EMBEDDED.contains(&format!("{}_fullbody", path.display()).as_str()) {
                            format!(": `{}_fullbody` is this clip on the full-body model", path.display())
                        } else {
                            String::new()
                        }
                    )
                };
                invalid(format!("no spline for model coordinate `{}`{hint}", coord.name))
            })?;
            for (i, v) in self.control_points[k].iter().enumerate() {
                control[(i, c)] = *v;
            }
        }
        Motion::new(self.duration, control).map_err(|e| invalid(e.to_string()))
    }

    /// The model this motion was fitted to: `base` scaled by [`MotionFile::scale`].
    ///
    /// # Errors
    /// A scaling error.
    pub fn scaled_model(&self, base: &ModelSpec) -> Result<ModelSpec, sinew_model::ModelError> {
        base.scaled(&self.scale)
    }

    /// Serializes to JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a MotionFile always serializes") + "\n"
    }

    /// Parses JSON (`path` for messages).
    ///
    /// # Errors
    /// [`MotionFileError::Json`] with line and column (an unknown field by name), or `Invalid`
    /// for a wrong format tag or a value out of range ([`MotionFile::validate`]).
    pub fn from_json(text: &str, path: &Path) -> Result<Self, MotionFileError> {
        let m: MotionFile = serde_json::from_str(text).map_err(|e| MotionFileError::Json {
            path: path.to_owned(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        if m.format != MOTION_FORMAT {
            return Err(MotionFileError::Invalid {
                path: path.to_owned(),
                message: format!("format is `{}`, expected `{MOTION_FORMAT}`", m.format),
            });
        }
        m.validate(path)?;
        Ok(m)
    }

    /// Reads a motion file.
    ///
    /// # Errors
    /// I/O or parse errors naming the file.
    pub fn read(path: &Path) -> Result<Self, MotionFileError> {
        let text = sinew_io::read_text(path, sinew_io::MAX_INPUT_BYTES)
            .map_err(|e| MotionFileError::Invalid { path: path.to_owned(), message: e.to_string() })?;
        Self::from_json(&text, path)
    }

    /// Writes a motion file.
    ///
    /// # Errors
    /// I/O errors naming the file.
    pub fn write(&self, path: &Path) -> Result<(), MotionFileError> {
        sinew_io::write_atomic(path, self.to_json().as_bytes())
            .map_err(|e| MotionFileError::Invalid { path: path.to_owned(), message: e.to_string() })
    }
}

/// Credit line of the CMU clips.
pub const CMU_CREDIT: &str = "Motion data from the CMU Graphics Lab Motion Capture Database (mocap.cs.cmu.edu), created with funding from NSF EIA-0196217.";

/// The names of the embedded motions ([`embedded`]).
pub const EMBEDDED: &[&str] = &["walk", "kick_front", "kick_side", "walk_fullbody", "kick_front_fullbody"];

/// Whether `name` is an embedded motion's (without parsing it, unlike [`embedded`]).
#[must_use]
pub fn is_embedded(name: &str) -> bool {
    EMBEDDED.contains(&name)
}

/// The embedded motions (converted from the CMU clips by `sinew import`; see
/// `assets/motions/CREDITS.md`): `walk`, `kick_front`, `kick_side` on gait2392, and
/// `walk_fullbody`, `kick_front_fullbody` on the full-body model (arms included).
#[must_use]
pub fn embedded(name: &str) -> Option<MotionFile> {
    let text = match name {
        "walk" => include_str!("../../assets/motions/walk.json"),
        "kick_front" => include_str!("../../assets/motions/kick_front.json"),
        "kick_side" => include_str!("../../assets/motions/kick_side.json"),
        "walk_fullbody" => include_str!("../../assets/motions/walk_fullbody.json"),
        "kick_front_fullbody" => include_str!("../../assets/motions/kick_front_fullbody.json"),
        _ => return None,
    };
    Some(MotionFile::from_json(text, Path::new(name)).expect("embedded motions are valid"))
}

/// Coordinates as an OpenSim `.mot` (degrees for rotational coordinates, `inDegrees=yes`).
#[must_use]
pub fn mot_storage(model: &Model, name: &str, time: &[f64], q: &[Vec<f64>]) -> sinew_io::Storage {
    let labels = model.coordinates().iter().map(|c| c.name.clone()).collect();
    let columns = model
        .coordinates()
        .iter()
        .enumerate()
        .map(|(k, c)| {
            q.iter()
                .map(|row| {
                    if c.motion_type == sinew_model::spec::MotionType::Rotational {
                        row[k].to_degrees()
                    } else {
                        row[k]
                    }
                })
                .collect()
        })
        .collect();
    sinew_io::Storage::new(name, labels, time.to_vec(), columns, true)
}
