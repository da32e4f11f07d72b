//! One transformation named by strings and settings — a motion (embedded name or path), a
//! model, [`Conditions`], a window and the optimizer's settings — run the way `sinew transform`
//! runs it. The command line, `sinew batch`, the Python package and its Ray and Dask engines all
//! go through [`prepare`] and [`execute`], so the same job gives the same result everywhere.
//!
//! ```no_run
//! use sinew::job::{TransformJob, run};
//! let job: TransformJob = serde_json::from_str(
//!     r#"{"motion": "walk", "window": [0, 1.6], "conditions": {"strength": {"right_leg": 0.2}}}"#,
//! ).unwrap();
//! let outcome = run(&job, &mut |_| sinew::spacetime::Control::Continue).unwrap();
//! outcome.save(std::path::Path::new("limp.mot"), None).unwrap();
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::contact_plan::{ContactPlan, ContactSettings, ContactSettingsError, Treadmill, plan_contacts, sample_times};
use crate::input::{InputError, OpenOptions, OpenedMotion, Source, bvh::BvhImportOptions};
use crate::output::{Export, Format, OutputError, Rig};
use crate::spacetime::{BalanceTerm, Control, Status};
use crate::transform::{
    Conditions, ConditionsError, PassReport, Progress, TransformError, TransformOptions, Transformed, WINDOW_PADDING,
};

/// A transformation as a manifest row, a Python call or the command line names it. Parsed
/// strictly (unknown fields are errors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransformJob {
    /// The motion: `walk`, `kick_front`, `kick_side` (embedded), a Sinew motion `.json`, an
    /// OpenSim `.mot`/`.sto` (coordinates of `model`, low-passed at 6 Hz) or a `.bvh` clip
    /// (imported onto `model`, every convention detected).
    pub motion: String,
    /// The base model: `gait2392` (embedded), a `.osim` or a Sinew `.json`.
    #[serde(default = "default_model")]
    pub model: String,
    /// The changed body and world.
    #[serde(default)]
    pub conditions: Conditions,
    /// Only this part `[t0, t1]` of the motion \[s, from its first frame\]: the result is
    /// exactly this window, optimized with `window_padding` of the motion on each side.
    #[serde(default)]
    pub window: Option<[f64; 2]>,
    /// Motion optimized on each side of `window` and left out of the result \[s\].
    #[serde(default = "default_padding")]
    pub window_padding: f64,
    /// The optimizer's and the contact plan's settings.
    #[serde(default)]
    pub settings: JobSettings,
}

fn default_model() -> String {
    "gait2392".into()
}

fn default_padding() -> f64 {
    WINDOW_PADDING
}

impl TransformJob {
    /// A job on `motion` with every default (gait2392, base conditions, the whole motion).
    #[must_use]
    pub fn new(motion: &str) -> Self {
        Self {
            motion: motion.to_owned(),
            model: default_model(),
            conditions: Conditions::default(),
            window: None,
            window_padding: WINDOW_PADDING,
            settings: JobSettings::default(),
        }
    }
}

/// The optimizer's and the contact plan's settings of a [`TransformJob`] (the command line's
/// flags of the same names; `None`: the library's default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JobSettings {
    /// Objective sample rate \[Hz\], within (0, 1000].
    pub rate: f64,
    /// Iteration limit per pass, at most 100 000.
    pub iterations: usize,
    /// Weight of the first pass's tracking term \[N²·m² per rad²\].
    pub tracking_weight: Option<f64>,
    /// Weight of the boundary term \[N²·m²·s per (rad/s)²\].
    pub boundary_weight: Option<f64>,
    /// Stance edges \[s\] (0: the contact plan alone).
    pub contact_edge: Option<f64>,
    /// Re-plans of the stance edges from the residual, at most 20 (0: off;
    /// [`TransformOptions::stance_replans`]).
    pub stance_replans: usize,
    /// Refinements of the first pass where its residual is left or hides between its frames,
    /// at most 3 ([`TransformOptions::refinements`]; default 1).
    pub refinements: usize,
    /// Relaxations of the first pass's tracking weight while it is not feasible, at most 6
    /// ([`TransformOptions::relaxations`]; default 3).
    pub relaxations: usize,
    /// The balance term of `J`.
    pub balance: BalanceTerm,
    /// Which contact points may push: height \[m\], belt-relative speed \[m/s\], treadmill.
    pub contact: ContactSettings,
}

/// Most refinements a job may ask for ([`JobSettings::refinements`]: each doubles the frames
/// and knots).
pub const MAX_REFINEMENTS: usize = 3;

/// Most relaxations of the first pass's tracking a job may ask for ([`JobSettings::relaxations`]:
/// each halves the weight).
pub const MAX_RELAXATIONS: usize = 6;

/// Most re-plans of the stance edges a job may ask for ([`JobSettings::stance_replans`]).
pub const MAX_STANCE_REPLANS: usize = 20;

impl Default for JobSettings {
    fn default() -> Self {
        Self {
            rate: 60.0,
            iterations: 400,
            tracking_weight: None,
            boundary_weight: None,
            contact_edge: None,
            stance_replans: 0,
            refinements: 1,
            relaxations: 3,
            balance: BalanceTerm::RootResidual,
            contact: ContactSettings::default(),
        }
    }
}

impl JobSettings {
    /// Checks every setting's range; the error names the field.
    pub fn validate(&self) -> Result<(), JobError> {
        let bad =
            |field: &'static str, value: f64, expected: &'static str| Err(JobError::Setting { field, value, expected });
        if !(self.rate.is_finite() && self.rate > 0.0 && self.rate <= 1000.0) {
            return bad("settings.rate", self.rate, "a rate in (0, 1000] Hz");
        }
        if self.iterations > 100_000 {
            #[allow(clippy::cast_precision_loss)]
            return bad("settings.iterations", self.iterations as f64, "at most 100000");
        }
        if self.stance_replans > MAX_STANCE_REPLANS {
            #[allow(clippy::cast_precision_loss)]
            return bad("settings.stance_replans", self.stance_replans as f64, "at most 20");
        }
        if self.refinements > MAX_REFINEMENTS {
            #[allow(clippy::cast_precision_loss)]
            return bad("settings.refinements", self.refinements as f64, "at most 3");
        }
        if self.relaxations > MAX_RELAXATIONS {
            #[allow(clippy::cast_precision_loss)]
            return bad("settings.relaxations", self.relaxations as f64, "at most 6");
        }
        for (field, w) in [
            ("settings.tracking_weight", self.tracking_weight),
            ("settings.boundary_weight", self.boundary_weight),
            ("settings.contact_edge", self.contact_edge),
        ] {
            if let Some(w) = w.filter(|w| !(w.is_finite() && *w >= 0.0)) {
                return bad(field, w, "a finite value ≥ 0");
            }
        }
        self.contact.validate()?;
        Ok(())
    }

    /// The facade's options (the contact thresholds are set by [`prepare`] from the plan).
    #[must_use]
    pub fn options(&self) -> TransformOptions {
        let mut options = TransformOptions {
            sample_rate: self.rate,
            first_pass_iterations: self.iterations,
            iterations: self.iterations,
            balance: self.balance,
            ..Default::default()
        };
        if let Some(w) = self.boundary_weight {
            options.weights.boundary = w;
        }
        if let Some(e) = self.contact_edge {
            options.contact_edge = e;
        }
        options.stance_replans = self.stance_replans;
        options.refinements = self.refinements;
        options.relaxations = self.relaxations;
        if let Some(w) = self.tracking_weight {
            options.weights.tracking = w;
        }
        options
    }
}

/// Why a job could not run (each names the field or file).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum JobError {
    /// The model could not be loaded.
    #[error("loading model `{name}`: {source}")]
    Model {
        /// As given.
        name: String,
        /// Why.
        source: sinew_io::ImportError,
    },
    /// The motion could not be read or opened.
    #[error("opening `{name}`: {source}")]
    Motion {
        /// As given.
        name: String,
        /// Why.
        source: InputError,
    },
    /// The opened motion's model does not compile.
    #[error("compiling the model of `{name}`: {source}")]
    Compile {
        /// The motion.
        name: String,
        /// Why.
        source: sinew_model::ModelError,
    },
    /// A setting out of range.
    #[error("{field} = {value}: expected {expected}")]
    Setting {
        /// The field, e.g. `settings.rate`.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        expected: &'static str,
    },
    /// A contact setting out of range.
    #[error("settings.contact: {0}")]
    Contact(#[from] ContactSettingsError),
    /// Conditions out of range.
    #[error(transparent)]
    Conditions(#[from] ConditionsError),
    /// `.bvh` output of a window or a resized body.
    #[error("`.bvh` output needs the whole motion on the clip's body (no window, no height factor) ({path})")]
    BvhOutput {
        /// The output.
        path: std::path::PathBuf,
    },
    /// The transformation could not be set up.
    #[error("the transformation failed: {0}")]
    Transform(#[from] TransformError),
    /// The result could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A file of the job (a `.bvh` clip for `.bvh` output) could not be read.
    #[error(transparent)]
    Io(#[from] sinew_io::ImportError),
}

/// A job ready to run: the model, the opened motion (its window and padding only), the contact
/// plan and the facade's options.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The job.
    pub job: TransformJob,
    /// The base model (before the motion's scale set).
    pub base: sinew_model::ModelSpec,
    /// The motion opened (from `offset` of the clip: the padded window's start).
    pub opened: OpenedMotion,
    /// Where the opened motion starts in the clip \[s\].
    pub offset: f64,
    /// The window inside the opened motion \[s\] (`None`: the whole motion).
    pub inner: Option<(f64, f64)>,
    /// The contact plan of the opened motion at the objective's rate.
    pub plan: ContactPlan,
    /// The facade's options (contact thresholds from the plan).
    pub options: TransformOptions,
}

impl Prepared {
    /// What the contact plan found, one line each, in the clip's time: the belt when a
    /// treadmill was asked for, then every warning of the support check.
    #[must_use]
    pub fn contact_messages(&self) -> Vec<String> {
        let mut out = Vec::new();
        match self.job.settings.contact.treadmill {
            Treadmill::Off => {}
            Treadmill::Auto => out.push(self.plan.estimate.summary()),
            Treadmill::Speed { .. } => {
                let b = self.plan.belt;
                out.push(format!("treadmill belt {:.2} m/s ({:.2}, 0, {:.2}) as given", b[0].hypot(b[2]), b[0], b[2]));
            }
        }
        for w in &self.plan.warnings {
            let mut w = w.clone();
            w.t0 += self.offset;
            w.t1 += self.offset;
            out.push(format!("warning: {w}"));
        }
        out
    }
}

/// Opens the job's model and motion (only its window and padding), checks its settings and
/// plans the contacts. `bvh`: how a `.bvh` clip is read (`None`: everything detected).
pub fn prepare(job: &TransformJob, bvh: Option<BvhImportOptions>) -> Result<Prepared, JobError> {
    prepare_source(job, &read_source(job)?, bvh)
}

/// Reads the job's motion: of a long `.mot`, only the rows of its window with the padding and
/// the filter's margin are parsed ([`crate::input::read_source_span`]).
///
/// # Errors
/// [`JobError::Motion`] when it cannot be read.
pub fn read_source(job: &TransformJob) -> Result<Source, JobError> {
    let window = job.window.map(|[a, b]| (a, b));
    let span = crate::input::read_span_for(window, job.window_padding, &OpenOptions::default());
    crate::input::read_source_span(&job.motion, span)
        .map_err(|source| JobError::Motion { name: job.motion.clone(), source })
}

/// [`prepare`] for a motion already read (`source` is the job's `motion`).
pub fn prepare_source(
    job: &TransformJob,
    source: &Source,
    bvh: Option<BvhImportOptions>,
) -> Result<Prepared, JobError> {
    check(job)?;
    let motion_err = |source| JobError::Motion { name: job.motion.clone(), source };
    let base = crate::load_model(&job.model).map_err(|source| JobError::Model { name: job.model.clone(), source })?;
    let window = job.window.map(|[a, b]| (a, b));
    let mut open = OpenOptions { window, ..Default::default() };
    if let Source::Bvh(..) = source {
        open.bvh = bvh.unwrap_or_default();
    }
    let rate = job.settings.rate;
    let span = window.and_then(|w| {
        let duration = source_duration(source, &open.bvh);
        crate::transform::padded_span(duration, w, job.window_padding, rate).ok()
    });
    if span.is_some() {
        open.window = span;
    }
    let opened = crate::input::map_source(source, &base, &job.model, &open).map_err(motion_err)?;
    let (offset, inner) = match (window, span) {
        (Some((t0, t1)), Some((a, _))) => (a, Some((t0 - a, (t1 - a).min(opened.motion.duration)))),
        _ => (0.0, None),
    };
    finish(job, base, opened, offset, inner)
}

/// [`prepare`] for a motion already opened in memory (e.g. from arrays): `job.motion` only
/// names it; its window is cut from `opened` with the padding, as a Sinew motion's is.
pub fn prepare_opened(
    job: &TransformJob,
    base: sinew_model::ModelSpec,
    opened: OpenedMotion,
) -> Result<Prepared, JobError> {
    check(job)?;
    let motion_err = |source| JobError::Motion { name: job.motion.clone(), source };
    let Some([t0, t1]) = job.window else { return finish(job, base, opened, 0.0, None) };
    let (a, b) = crate::transform::padded_span(opened.motion.duration, (t0, t1), job.window_padding, job.settings.rate)
        .map_err(JobError::Transform)?;
    let motion = crate::input::crop(&opened.motion, a, b).map_err(motion_err)?;
    let inner = Some((t0 - a, (t1 - a).min(motion.duration)));
    finish(job, base, OpenedMotion { motion, ..opened }, a, inner)
}

/// The job's settings, conditions and padding in range.
fn check(job: &TransformJob) -> Result<(), JobError> {
    job.settings.validate()?;
    job.conditions.validate()?;
    if !(job.window_padding.is_finite() && job.window_padding >= 0.0) {
        return Err(JobError::Setting { field: "window_padding", value: job.window_padding, expected: "≥ 0 s" });
    }
    Ok(())
}

/// What a panic carried, as text (for a failure message instead of a crash).
#[must_use]
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| (*s).to_owned()))
        .unwrap_or_else(|| "unknown panic".into())
}

/// The contact plan and the options of an opened motion.
fn finish(
    job: &TransformJob,
    base: sinew_model::ModelSpec,
    opened: OpenedMotion,
    offset: f64,
    inner: Option<(f64, f64)>,
) -> Result<Prepared, JobError> {
    let model = opened.spec.compile().map_err(|source| JobError::Compile { name: job.motion.clone(), source })?;
    let mut options = job.settings.options();
    let times = sample_times(opened.motion.duration, job.settings.rate);
    let plan = plan_contacts(&model, &opened.motion, &times, &job.settings.contact);
    options.contact = plan.thresholds;
    Ok(Prepared { job: job.clone(), base, opened, offset, inner, plan, options })
}

/// Runs a prepared job: [`crate::transform::transform`], or
/// [`crate::transform::transform_window`] for a window (the report's window in the clip's time).
pub fn execute(
    prepared: &Prepared,
    observer: &mut dyn FnMut(&Progress) -> Control,
) -> Result<Transformed, TransformError> {
    let p = prepared;
    let motion = &p.opened.motion;
    match p.inner {
        Some(inner) => {
            let mut result = crate::transform::transform_window(
                &p.opened.spec,
                motion,
                inner,
                p.job.window_padding,
                &p.job.conditions,
                &p.options,
                observer,
            )?;
            if let (Some(w), Some([t0, t1])) = (&mut result.report.window, p.job.window) {
                w.window = [t0, t1];
                w.padded = [w.padded[0] + p.offset, w.padded[1] + p.offset];
            }
            Ok(result)
        }
        None => crate::transform::transform(&p.opened.spec, motion, &p.job.conditions, &p.options, observer),
    }
}

/// A finished job.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The job as prepared.
    pub prepared: Prepared,
    /// The result.
    pub transformed: Transformed,
}

/// [`prepare`] and [`execute`] with every `.bvh` convention detected.
pub fn run(job: &TransformJob, observer: &mut dyn FnMut(&Progress) -> Control) -> Result<Outcome, JobError> {
    let prepared = prepare(job, None)?;
    let transformed = execute(&prepared, observer)?;
    Ok(Outcome { prepared, transformed })
}

/// The passes that failed (status `Failed` or `Cancelled`, or non-finite terms), one message
/// each. With `require_feasible`, also an unconverged pass and an infeasible result.
#[must_use]
pub fn failures(passes: &[PassReport], require_feasible: bool) -> Vec<String> {
    let mut failures = Vec::new();
    for p in passes {
        let finite = p.after.j.is_finite() && p.after.total.is_finite();
        match p.status {
            Status::Failed | Status::Cancelled => failures.push(format!("{}: {:?}: {}", p.name, p.status, p.reason)),
            _ if !finite => {
                failures.push(format!("{}: non-finite terms (J {}, total {})", p.name, p.after.j, p.after.total));
            }
            Status::MaxIterations | Status::Stalled if require_feasible => {
                failures.push(format!("{}: not converged", p.name));
            }
            _ => {}
        }
    }
    if let Some(last) = passes.last().filter(|p| require_feasible && !p.residual.feasible) {
        failures.push(format!("{}: residual RMS {:.3} N·m, not feasible", last.name, last.residual.rms));
    }
    failures
}

/// The warnings a user must see about a result: each pass that stopped at its iteration limit
/// or stalled, and an infeasible result (with where and on what).
#[must_use]
pub fn warnings(passes: &[PassReport]) -> Vec<String> {
    let mut out = Vec::new();
    for p in passes {
        match p.status {
            Status::Stalled => out.push(format!(
                "{}: not converged after {} iterations, J {:.4e}: {} (the result is the best iterate)",
                p.name, p.iterations, p.after.j, p.reason
            )),
            Status::MaxIterations => out.push(format!(
                "{}: not converged after {} iterations, J {:.4e} ({}): the result is the best iterate so far (raise the iteration limit)",
                p.name, p.iterations, p.after.j, p.reason
            )),
            _ => {}
        }
    }
    if let Some(last) = passes.last().filter(|p| !p.residual.feasible) {
        out.push(format!("{}: {}", last.name, last.residual.describe()));
    }
    out
}

impl Outcome {
    /// The motion file's name of the result.
    #[must_use]
    pub fn name(&self) -> String {
        format!("{} (transformed)", self.prepared.opened.file.name)
    }

    /// Writes the result in the format of `path`'s extension (`.mot`, `.sto`, `.glb`, `.json`
    /// with the body's scale set, `.bvh` onto the clip's own rig), atomically. `rig`: for
    /// `.bvh`, the clip and its import (`None`: the job's motion when it is a `.bvh`).
    pub fn save(&self, path: &Path, rig: Option<Rig>) -> Result<(), JobError> {
        let p = &self.prepared;
        let cond = &p.job.conditions;
        let file = &p.opened.file;
        // Provenance of a `.json`: the file's scale set times the height factor (per body axis).
        let mut provenance = file.clone();
        provenance.source = format!("sinew transform of {}", file.source);
        for f in &mut provenance.scale.default_factors {
            *f *= cond.height_factor;
        }
        for (_, f) in &mut provenance.scale.body_factors {
            for x in f.iter_mut() {
                *x *= cond.height_factor;
            }
        }
        if cond.mass.is_some() {
            provenance.scale.final_mass = cond.mass;
        }
        let format = Format::of(path)?;
        let clip;
        let rig = match (rig, format) {
            (Some(r), _) => Some(r),
            (None, Format::Bvh) => {
                let (Some(import), true) = (&p.opened.bvh, p.job.motion.to_ascii_lowercase().ends_with(".bvh")) else {
                    return Err(OutputError::NeedsRig { path: path.to_owned() }.into());
                };
                clip = sinew_io::bvh::read_bvh(Path::new(&p.job.motion))?;
                Some(Rig { clip: &clip, import })
            }
            _ => None,
        };
        if format == Format::Bvh && (p.job.window.is_some() || cond.height_factor != 1.0) {
            return Err(JobError::BvhOutput { path: path.to_owned() });
        }
        let name = self.name();
        let export = Export {
            model: &self.transformed.model,
            motion: &self.transformed.motion,
            name: &name,
            rate: file.sample_rate.min(120.0),
            provenance: Some(&provenance),
            rig,
        };
        crate::output::export_motion(path, &export)?;
        Ok(())
    }
}

/// The duration of `source`'s motion as the opener sees it \[s\]: a BVH clip from its first
/// motion frame (frame 1 when not given, as after a T-pose: at most one frame short), a
/// `.mot` from its first row.
#[must_use]
pub fn source_duration(source: &Source, bvh: &BvhImportOptions) -> f64 {
    match source {
        Source::Sinew(file, _) => file.duration,
        Source::Bvh(clip, _) => {
            let first = bvh.overrides.first_frame.unwrap_or(1).min(clip.frames.len());
            #[allow(clippy::cast_precision_loss)]
            let frames = clip.frames.len().saturating_sub(first + 1) as f64;
            frames * clip.frame_time
        }
        Source::Mot(_, extent, _) => extent.end - extent.start,
    }
}
