//! What the viewer shows, computed by the facade: the opened motion and model, playback tracks
//! (poses, activations, balance overlay per frame) and the exports.

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use nalgebra::Vector3;
use sinew::dynamics::{Band, ContactThresholds};
use sinew::input::bvh::BvhImport;
use sinew::input::motion_file::MotionFile;
use sinew::input::{InputError, OpenOptions, Source, map_source, read_source};
use sinew::model::{Model, ModelSpec};
use sinew::output::{Export, Format, Rig, export_motion};
use sinew::solver::motion::Motion;
use sinew::states::{MotionStates, states_of_motion};
use sinew::transform::{Conditions, Transformed};

use crate::scene::Overlay;

/// The opened motion on its model: the transformation's input, built from the facade's
/// [`OpenedMotion`](sinew::input::OpenedMotion). The [`Source`] stays with it, so that another
/// model re-maps the motion ([`Input::remap`]) without reading the file again.
#[derive(Debug, Clone)]
pub struct Input {
    /// Name or path of the model the motion is mapped onto.
    pub model_name: String,
    /// The motion as read.
    pub source: Arc<Source>,
    /// How it was opened (BVH import settings, `.mot` low-pass, spline fit).
    pub options: OpenOptions,
    /// Provenance (name, credits, scale set, the source's sampling rate).
    pub file: MotionFile,
    /// The motion's own model (the opened model scaled to the motion): the transformation's base.
    pub base: ModelSpec,
    /// `base` compiled.
    pub model: Arc<Model>,
    /// The motion (B-spline).
    pub motion: Arc<Motion>,
    /// For BVH sources: the import (rig fit) that BVH export carries the edit back through.
    pub bvh_import: Option<Arc<BvhImport>>,
}

impl Input {
    /// Maps `source` onto the model `model_spec` (named `model_name`) with `options`.
    ///
    /// # Errors
    /// A motion that does not fit the model, a failed IK or spline fit.
    pub fn new(source: Arc<Source>, model_spec: &ModelSpec, model_name: &str, options: OpenOptions) -> Result<Self> {
        let opened = map_source(&source, model_spec, model_name, &options)
            .with_context(|| format!("mapping {} onto {model_name}", source_name(&source)))?;
        let model = Arc::new(opened.spec.compile().with_context(|| format!("compiling {model_name}"))?);
        Ok(Self {
            model_name: model_name.to_owned(),
            source,
            options,
            file: opened.file,
            base: opened.spec,
            model,
            motion: Arc::new(opened.motion),
            bvh_import: opened.bvh.map(Arc::new),
        })
    }

    /// The same motion on another model (the source is not read again).
    ///
    /// # Errors
    /// As [`Input::new`].
    pub fn remap(&self, model_spec: &ModelSpec, model_name: &str) -> Result<Self> {
        Self::new(self.source.clone(), model_spec, model_name, self.options.clone())
    }

    /// Display name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.file.name
    }

    /// Sampling rate of the source \[Hz\].
    #[must_use]
    pub fn sample_rate(&self) -> f64 {
        self.file.sample_rate
    }

    /// The clip's rig, for BVH sources.
    #[must_use]
    pub fn rig(&self) -> Option<Rig<'_>> {
        match (&*self.source, &self.bvh_import) {
            (Source::Bvh(clip, _), Some(import)) => Some(Rig { clip, import }),
            _ => None,
        }
    }
}

/// Loads a model by name (`gait2392`, `fullbody`) or path (`.osim`, Sinew `.json`).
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
        _ => name == "gait2392" || name == "fullbody",
    }
}

fn extension(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase)
}

/// Reads a motion by embedded name (`walk`, `kick_front`, `kick_side`) or path (`.json`,
/// `.bvh`, `.mot`, `.sto`) with the facade's [`read_source`], without mapping it.
///
/// # Errors
/// An unknown name or extension, unreadable or malformed files (naming the file).
pub fn read_motion(name: &str) -> Result<Source> {
    match read_source(name) {
        Ok(source) => Ok(source),
        Err(e @ InputError::Unknown { .. }) => Err(e.into()),
        Err(e) => {
            let kind = if extension(Path::new(name)).as_deref() == Some("bvh") { "BVH" } else { "motion" };
            Err(anyhow::Error::new(e).context(format!("opening {kind} {name}")))
        }
    }
}

/// Opens `motion` (a name or path) on the model `model_spec` (named `model_name`) with the
/// facade's default [`OpenOptions`] (as the command line: `.mot`/`.sto` low-passed at 6 Hz).
///
/// # Errors
/// As [`read_motion`] and [`Input::new`].
pub fn open_input(motion: &str, model_spec: &ModelSpec, model_name: &str) -> Result<Input> {
    Input::new(Arc::new(read_motion(motion)?), model_spec, model_name, OpenOptions::default())
}

/// The name or path a source was read from.
fn source_name(source: &Source) -> String {
    match source {
        Source::Sinew(_, name) => name.clone(),
        Source::Bvh(_, path) | Source::Mot(_, _, path) => path.display().to_string(),
    }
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
    let frames = sinew::states::balance_over_motion(model, states, gravity, &ContactThresholds::default());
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
    let st = states_of_motion(&input.motion, 0.0, input.motion.duration, 60.0);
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
    let st = sinew::states::states_at(&motion, &frames.time);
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

    /// The facade's output format (`None`: the forces table, which the viewer writes itself).
    #[must_use]
    pub fn format(self) -> Option<Format> {
        match self {
            Self::Glb => Some(Format::Glb),
            Self::Bvh => Some(Format::Bvh),
            Self::Mot => Some(Format::Mot),
            Self::ForcesCsv => None,
        }
    }
}

/// Exports the shown motion (the result when there is one, else the input) to `path`: the
/// motion through the facade's [`export_motion`] (at the source's rate, 10 to 240 Hz; BVH on
/// the clip's rig), the muscle forces as CSV.
///
/// # Errors
/// A path whose extension is not the kind's, BVH without a BVH source, forces without a
/// result, write errors.
pub fn export(kind: ExportKind, path: &Path, input: &Input, result: Option<&Transformed>) -> Result<()> {
    let Some(format) = kind.format() else {
        let Some(r) = result else { bail!("no muscle forces yet: press Transform first") };
        return std::fs::write(path, forces_csv(&r.model, &r.frames.time, &r.frames.forces))
            .with_context(|| format!("writing {}", path.display()));
    };
    if Format::of(path).ok() != Some(format) {
        bail!("{}: a .{} export needs a path ending in .{}", path.display(), kind.extension(), kind.extension());
    }
    let rig = input.rig();
    if format == Format::Bvh && rig.is_none() {
        bail!("BVH export needs a motion opened from a .bvh file (its rig carries the edit)");
    }
    let (model, motion) = match result {
        Some(r) => (&*r.model, &r.motion),
        None => (&*input.model, &*input.motion),
    };
    let name = if result.is_some() { format!("{} (transformed)", input.name()) } else { input.name().to_owned() };
    let export = Export {
        model,
        motion,
        name: &name,
        rate: input.sample_rate().clamp(10.0, 240.0),
        provenance: Some(&input.file),
        rig,
    };
    export_motion(path, &export).with_context(|| format!("exporting {}", path.display()))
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

/// A footprint on the ground: where a foot stood during one stance (at its middle) \[m, ground\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// 0 right, 1 left.
    pub foot: usize,
    /// The heel (`calcn_*` origin) on the ground.
    pub heel: Vector3<f64>,
    /// The toes (`toes_*` origin) on the ground.
    pub toe: Vector3<f64>,
}

/// The footprints of `motion` on `model`, one per stance span of each foot (`spans[0]` right,
/// `spans[1]` left, from `sinew::transform::stance_spans`): the heel and toe bodies at the
/// span's middle, projected on the ground. None for a model without `calcn_*`/`toes_*`.
#[must_use]
pub fn footprints(model: &Model, motion: &Motion, spans: &[Vec<(f64, f64)>; 2]) -> Vec<Footprint> {
    let mut out = Vec::new();
    let mut data = sinew::model::Data::new(model);
    let nq = model.nq();
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    for (foot, side) in ["r", "l"].iter().enumerate() {
        let (Some(heel), Some(toe)) = (model.body_id(&format!("calcn_{side}")), model.body_id(&format!("toes_{side}")))
        else {
            continue;
        };
        for (t0, t1) in &spans[foot] {
            motion.eval((0.5 * (t0 + t1)).clamp(0.0, motion.duration), &mut q, &mut v, &mut a);
            sinew::model::forward_kinematics(model, &mut data, &q);
            let ground = |b: sinew::model::BodyId| {
                let p = data.world_from_body[b.index()].translation.vector;
                Vector3::new(p.x, 0.0, p.z)
            };
            out.push(Footprint { foot, heel: ground(heel), toe: ground(toe) });
        }
    }
    out
}
