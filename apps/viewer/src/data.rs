//! What the viewer shows, computed by the facade: the opened motion and model, playback tracks
//! (poses, activations, balance overlay per frame) and the exports.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use nalgebra::Vector3;
use sinew::conditions::Conditions;
use sinew::dynamics::{Band, ContactThresholds};
use sinew::model::{Model, ModelSpec};
use sinew::motion_file::MotionFile;
use sinew::pipeline::MotionStates;
use sinew::solver::motion::{FitOptions, Motion};
use sinew::transform::Transformed;

use crate::scene::Overlay;

/// Where the opened motion came from (kept so that opening another model re-maps it).
#[derive(Debug, Clone)]
pub enum MotionSource {
    /// A Sinew motion (embedded or `.json`), with the name or path it was opened by.
    Sinew(Box<MotionFile>, String),
    /// A BVH clip, fitted to the model by IK on opening.
    Bvh(Box<sinew::io::bvh::Bvh>, PathBuf),
    /// An OpenSim `.mot`/`.sto` of the model's coordinates.
    Mot(Box<sinew::io::Storage>, PathBuf),
}

/// The opened motion on its model: the transformation's input.
#[derive(Debug, Clone)]
pub struct Input {
    /// Display name.
    pub name: String,
    /// The model as opened (unscaled), named `model_name`.
    pub model_spec: ModelSpec,
    /// Name or path of the model.
    pub model_name: String,
    /// The motion's own model (the opened model scaled to the motion): the transformation's base.
    pub base: ModelSpec,
    /// `base` compiled.
    pub model: Arc<Model>,
    /// The motion (B-spline).
    pub motion: Arc<Motion>,
    /// The source.
    pub source: MotionSource,
    /// For BVH sources: the import (rig fit) that BVH export carries the edit back through.
    pub bvh_import: Option<Arc<sinew::mocap::BvhImport>>,
    /// Sampling rate of the source \[Hz\].
    pub sample_rate: f64,
}

/// Loads a model by name (`gait2392`) or path (`.osim`, Sinew `.json`).
///
/// # Errors
/// Unreadable or invalid files, with the reason.
pub fn load_model_spec(name: &str) -> Result<ModelSpec> {
    let spec = sinew::load_model(name).with_context(|| format!("opening model `{name}`"))?;
    spec.compile().with_context(|| format!("compiling model `{name}`"))?;
    Ok(spec)
}

/// Whether `name` is a model (by extension or content) rather than a motion.
#[must_use]
pub fn is_model(name: &str) -> bool {
    let path = Path::new(name);
    match extension(path).as_deref() {
        Some("osim") => true,
        Some("json") => std::fs::read_to_string(path).is_ok_and(|t| !t.contains("\"sinew-motion\"")),
        _ => name == "gait2392",
    }
}

fn extension(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase)
}

/// Reads a motion source by embedded name (`walk`, `kick_front`, `kick_side`) or path
/// (`.json`, `.bvh`, `.mot`, `.sto`).
///
/// # Errors
/// An unknown name or extension, unreadable or malformed files.
pub fn read_motion_source(name: &str) -> Result<MotionSource> {
    if let Some(f) = sinew::motion_file::embedded(name) {
        return Ok(MotionSource::Sinew(Box::new(f), name.to_owned()));
    }
    let path = Path::new(name);
    match extension(path).as_deref() {
        Some("json") => {
            let f = MotionFile::read(path).with_context(|| format!("opening motion {name}"))?;
            Ok(MotionSource::Sinew(Box::new(f), name.to_owned()))
        }
        Some("bvh") => {
            let clip = sinew::io::bvh::read_bvh(path).with_context(|| format!("opening BVH {name}"))?;
            Ok(MotionSource::Bvh(Box::new(clip), path.to_owned()))
        }
        Some("mot" | "sto") => {
            let st = sinew::io::read_storage(path).with_context(|| format!("opening {name}"))?;
            Ok(MotionSource::Mot(Box::new(st), path.to_owned()))
        }
        _ => {
            bail!("`{name}`: unknown motion; expected walk, kick_front, kick_side, or a .json, .bvh, .mot or .sto file")
        }
    }
}

/// Maps `source` onto the model `model_spec` (named `model_name`).
///
/// # Errors
/// A motion that does not fit the model, a failed IK or spline fit.
pub fn make_input(model_spec: &ModelSpec, model_name: &str, source: MotionSource) -> Result<Input> {
    let fit = FitOptions { spacing: 0.02, smoothing: 1e-4 };
    let (name, base, motion, import, rate) = match &source {
        MotionSource::Sinew(file, name) => {
            let base = file.scaled_model(model_spec).context("scaling the model to the motion")?;
            let model = base.compile()?;
            let motion = file.motion_for(&model, Path::new(name))?;
            (file.name.clone(), base, motion, None, file.sample_rate)
        }
        MotionSource::Bvh(clip, path) => {
            let options = sinew::mocap::BvhImportOptions::cmu();
            let imp = sinew::mocap::import_bvh(clip, model_spec, &options)
                .with_context(|| format!("fitting {} to the model", path.display()))?;
            let (motion, _) = sinew::solver::motion::fit(&imp.time, &imp.q, &fit).context("fitting a spline")?;
            let rate = (imp.time.len().max(2) - 1) as f64 / imp.time.last().copied().unwrap_or(1.0).max(1e-9);
            (stem(path), imp.model.clone(), motion, Some(Arc::new(imp)), rate)
        }
        MotionSource::Mot(st, path) => {
            let model = model_spec.compile()?;
            let states = sinew::pipeline::motion_states(&model, st, path, None, None, None)?;
            let t0 = states.time.first().copied().unwrap_or(0.0);
            let time: Vec<f64> = states.time.iter().map(|t| t - t0).collect();
            let (motion, _) = sinew::solver::motion::fit(&time, &states.q, &fit).context("fitting a spline")?;
            let rate = (time.len().max(2) - 1) as f64 / time.last().copied().unwrap_or(1.0).max(1e-9);
            (stem(path), model_spec.clone(), motion, None, rate)
        }
    };
    let model = Arc::new(base.compile()?);
    Ok(Input {
        name,
        model_spec: model_spec.clone(),
        model_name: model_name.to_owned(),
        base,
        model,
        motion: Arc::new(motion),
        source,
        bvh_import: import,
        sample_rate: rate,
    })
}

fn stem(path: &Path) -> String {
    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

/// A motion ready to play: the model, the motion, and per-frame data at `time`.
#[derive(Debug, Clone)]
pub struct Track {
    /// The model the motion moves.
    pub model: Arc<Model>,
    /// The motion.
    pub motion: Arc<Motion>,
    /// Frame times \[s\].
    pub time: Vec<f64>,
    /// Coordinates per frame (`nq`).
    pub q: Vec<Vec<f64>>,
    /// Muscle activations per frame (`nm`), when computed.
    pub activations: Option<Vec<Vec<f64>>>,
    /// Balance overlay per frame.
    pub overlay: Vec<Overlay>,
}

impl Track {
    /// Duration \[s\].
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.motion.duration
    }

    /// Index of the frame nearest `t` \[s\].
    #[must_use]
    pub fn frame_at(&self, t: f64) -> usize {
        let n = self.time.len();
        if n < 2 {
            return 0;
        }
        let dt = (self.time[n - 1] - self.time[0]) / (n - 1) as f64;
        let k = ((t - self.time[0]) / dt.max(1e-12)).round().max(0.0) as usize;
        k.min(n - 1)
    }
}

/// States of `motion` at `rate` Hz (0 to T).
fn states(motion: &Motion, rate: f64) -> MotionStates {
    let nq = motion.n_coordinates();
    let n = (motion.duration * rate).round().max(2.0) as usize;
    let mut st = MotionStates { time: Vec::new(), q: Vec::new(), v: Vec::new(), a: Vec::new() };
    for k in 0..=n {
        let t = motion.duration * k as f64 / n as f64;
        let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
        motion.eval(t, &mut q, &mut v, &mut a);
        st.time.push(t);
        st.q.push(q);
        st.v.push(v);
        st.a.push(a);
    }
    st
}

/// Balance overlay per frame of `states`: support polygon, ZMP and CoM from the facade's
/// `balance_over_motion` (gravity `gravity`), band forces, and the ground reaction (`grf`
/// per frame when given, else the vertical force the ground must supply).
fn overlays(
    model: &Model,
    states: &MotionStates,
    gravity: &Vector3<f64>,
    bands: &[Band],
    grf: Option<&[[f64; 3]]>,
) -> Vec<Overlay> {
    if model.contact_points().is_empty() {
        return vec![Overlay::default(); states.time.len()];
    }
    let frames = sinew::pipeline::balance_over_motion(model, states, gravity, &ContactThresholds::default());
    let mut polygon = sinew::dynamics::SupportPolygon::default();
    let mut kin = sinew::model::Data::new(model);
    frames
        .iter()
        .enumerate()
        .map(|(f, fb)| {
            polygon.hull_mut(fb.contacts.iter().filter(|c| c.touching).map(|c| c.position));
            let band_forces = if bands.is_empty() {
                Vec::new()
            } else {
                sinew::model::forward_kinematics(model, &mut kin, &states.q[f]);
                bands
                    .iter()
                    .map(|b| {
                        let p = (kin.world_from_body[b.body.index()] * nalgebra::Point3::from(b.attachment)).coords;
                        let force = b.force_at(&p);
                        ([p.x, p.y, p.z], [force.x, force.y, force.z])
                    })
                    .collect()
            };
            let ground = match grf {
                Some(g) => g.get(f).copied(),
                None => (fb.normal_force > 0.0).then_some([0.0, fb.normal_force, 0.0]),
            };
            Overlay {
                support: polygon.vertices.iter().map(|v| [v.x, v.y]).collect(),
                zmp: fb.balance.zmp.map(|z| [z.x, z.y, z.z]),
                com: Some([fb.com.x, fb.com.y, fb.com.z]),
                grf: ground,
                bands: band_forces,
            }
        })
        .collect()
}

/// The track of an opened motion (60 Hz, the model's gravity, no activations).
#[must_use]
pub fn input_track(input: &Input) -> Track {
    let st = states(&input.motion, 60.0);
    let overlay = overlays(&input.model, &st, &input.model.gravity, &[], None);
    Track {
        model: input.model.clone(),
        motion: input.motion.clone(),
        time: st.time,
        q: st.q,
        activations: None,
        overlay,
    }
}

/// The track of a transformation's result: its frames (activations, ground reactions) and the
/// balance overlay under the conditions' gravity and bands.
///
/// # Errors
/// Conditions that do not resolve on `base`.
pub fn result_track(base: &ModelSpec, conditions: &Conditions, result: &Transformed) -> Result<Track> {
    let resolved = conditions.resolve(base)?;
    let motion = Arc::new(result.motion.clone());
    let frames = &result.frames;
    let nq = motion.n_coordinates();
    // States at the result's frame times.
    let mut st = MotionStates { time: Vec::new(), q: Vec::new(), v: Vec::new(), a: Vec::new() };
    for &t in &frames.time {
        let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
        motion.eval(t.clamp(0.0, motion.duration), &mut q, &mut v, &mut a);
        st.time.push(t);
        st.q.push(q);
        st.v.push(v);
        st.a.push(a);
    }
    let overlay = overlays(&result.model, &st, &resolved.gravity, &resolved.bands, Some(frames.grf.as_slice()));
    Ok(Track {
        model: result.model.clone(),
        motion,
        time: st.time,
        q: st.q,
        activations: Some(frames.activations.clone()),
        overlay,
    })
}

/// What to export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportKind {
    /// glTF binary (bodies as animated boxes).
    Glb,
    /// BVH on the original clip's rig (BVH sources only).
    Bvh,
    /// OpenSim `.mot` (degrees).
    Mot,
    /// CSV of muscle forces per frame \[N\] (results only).
    ForcesCsv,
}

impl ExportKind {
    /// File extension.
    #[must_use]
    pub fn extension(self) -> &'static str {
        match self {
            Self::Glb => "glb",
            Self::Bvh => "bvh",
            Self::Mot => "mot",
            Self::ForcesCsv => "csv",
        }
    }
}

/// Exports the shown motion (the result when there is one, else the input) to `path`.
///
/// # Errors
/// BVH without a BVH source, forces without a result, I/O errors.
pub fn export(kind: ExportKind, path: &Path, input: &Input, result: Option<&Transformed>) -> Result<()> {
    let (model, motion) = match result {
        Some(r) => (r.model.clone(), r.motion.clone()),
        None => (input.model.clone(), (*input.motion).clone()),
    };
    let name = if result.is_some() { format!("{} (transformed)", input.name) } else { input.name.clone() };
    let rate = input.sample_rate.clamp(10.0, 240.0);
    match kind {
        ExportKind::Glb => {
            let (time, q) = motion.resample(rate)?;
            let bytes = sinew::io::glb::glb_bytes(&model, &name, &time, &q);
            std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))?;
        }
        ExportKind::Mot => {
            let (time, q) = motion.resample(rate)?;
            sinew::io::write_storage(&sinew::motion_file::mot_storage(&model, &name, &time, &q), path)?;
        }
        ExportKind::Bvh => {
            let (MotionSource::Bvh(clip, _), Some(imp)) = (&input.source, &input.bvh_import) else {
                bail!("BVH export needs a motion opened from a .bvh file (its rig carries the edit)");
            };
            let options = sinew::mocap::BvhImportOptions::cmu();
            let edited = motion.sample_at(&imp.time);
            let out = sinew::mocap::transfer_edit(clip, &options, &imp.model.compile()?, &imp.q, &edited)?;
            sinew::io::bvh::write_bvh(&out, path)?;
        }
        ExportKind::ForcesCsv => {
            let Some(r) = result else { bail!("no muscle forces yet: press Transform first") };
            std::fs::write(path, forces_csv(&r.model, &r.frames.time, &r.frames.forces))
                .with_context(|| format!("writing {}", path.display()))?;
        }
    }
    Ok(())
}

/// CSV `time,<muscle names>` with one row of forces \[N\] per frame.
#[must_use]
pub fn forces_csv(model: &Model, time: &[f64], forces: &[Vec<f64>]) -> String {
    let mut s = String::from("time");
    for m in model.muscles() {
        s.push(',');
        s.push_str(&m.name);
    }
    s.push('\n');
    for (t, row) in time.iter().zip(forces) {
        s.push_str(&format!("{t:.6}"));
        for f in row {
            s.push_str(&format!(",{f:.6}"));
        }
        s.push('\n');
    }
    s
}
