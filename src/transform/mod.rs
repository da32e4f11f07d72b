//! Motion transformation end to end (the paper's two passes, fatigue over repetitions):
//!
//! 1. **First pass**: the captured motion made feasible for the default body (the motion's own
//!    model, its gravity, full strength).
//! 2. **Second pass**: the body and world of the [`Conditions`] (scaled, weakened or trained,
//!    tilted gravity, bands), starting from the first pass's result and tracking it. A changed
//!    height first retargets the reference: root translations scale with the height and the
//!    duration with its square root (equal Froude number, dynamic similarity).
//! 3. **Repetitions**: with [`Conditions::repetitions`], the second pass runs once per
//!    repetition; between them each muscle's fatigue state integrates the activations the
//!    per-frame problem chose, then the rest with zero activation, and scales the muscle's
//!    active capacity for the next repetition, which starts from the previous result.

pub mod conditions;
mod fatigue;
pub mod fidelity;
pub mod replan;
mod report;
pub mod resolution;
mod signature;
mod window;

use std::sync::Arc;
use std::time::Instant;

use sinew_model::fatigue::{FatigueModel, FatigueState, PhParams};
use sinew_model::{Model, ModelSpec};
use sinew_solver::motion::Motion;

pub use conditions::{
    Conditions, ConditionsError, DEFAULT_EFFORT_WEIGHT, DEFAULT_STYLE_WEIGHT, GRAVITY_TURN_TOLERANCE, Gravity,
    MAX_EFFORT_WEIGHT, Repetitions, TILTED_POSTURE_FRACTION, gravity_turned,
};
pub use fatigue::fatigue_params;
pub use report::{FEASIBLE_RESIDUAL_RMS, PassReport, ResidualSummary, Resolution, TransformReport, Verdict};
pub use signature::{Signature, kick_window, signature, stance_spans};
pub use window::{WINDOW_PADDING, WindowReport, padded_span, transform_window};

use crate::spacetime::{
    Control, FrameResults, Iterate, Problem, SpacetimeError, SpacetimeOptions, Status, World, optimize,
};
use report::pass_report;

/// Settings of a transformation.
#[derive(Debug, Clone, PartialEq)]
pub struct TransformOptions {
    /// Frames per second of the objective \[Hz\].
    pub sample_rate: f64,
    /// Control-point spacing \[s\].
    pub spacing: f64,
    /// L-BFGS iterations of the first pass.
    pub first_pass_iterations: usize,
    /// L-BFGS iterations of each second pass (per repetition).
    pub iterations: usize,
    /// Term weights.
    pub weights: crate::spacetime::Weights,
    /// The balance term of `J` (the root residual, or the paper's ZMP `τ₊`).
    pub balance: crate::spacetime::BalanceTerm,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Skip the first pass (the input is already feasible for the default body).
    pub skip_first_pass: bool,
    /// Fatigue state to start the repetitions from (`None`: rested), one per muscle.
    pub initial_fatigue: Option<Vec<FatigueState>>,
    /// Which contact points may push (height, belt-relative speed, the belt): the passes'
    /// contact plans ([`SpacetimeOptions::thresholds`]). A treadmill's belt is resolved
    /// before (`sinew::contact_plan`). Default: 6 cm, 0.5 m/s, a still floor.
    pub contact: sinew_dynamics::ContactThresholds,
    /// Half-width of the stance edges \[s\] ([`SpacetimeOptions::contact_edge`]): near a change
    /// of the plan a contact point may push as much as it is low. Default 0: the plan alone.
    pub contact_edge: f64,
    /// Re-plans of the first pass's stance edges from its residual, at most ([`replan`]):
    /// frames beside a stance where the residual stays high and the foot is low become stance.
    /// Default 0 (off); 5 lowers the CMU jump's residual RMS from 6.1 to 2.5 N·m.
    pub stance_replans: usize,
    /// The part of the motion every pass's [`Signature`] describes, as phases `[p0, p1]` of
    /// its duration (`None`: all of it). [`transform_window`] sets it to the window inside its
    /// padding, so that each repetition's signature, not only the last pass's, is the window's.
    pub signature_phase: Option<[f64; 2]>,
    /// Keep optimizing a result: start from where a transformation of the same motion,
    /// conditions and settings stopped ([`Transformed::resume`]) instead of from the capture.
    /// The first pass is not run again (its motion and report are taken as they were); the
    /// last pass goes on from its last iterate with a fresh iteration budget (`iterations`, or
    /// `first_pass_iterations` for a base transform, whose one pass is the first). Not with
    /// repetitions ([`TransformError::Resume`]). Default `None`.
    pub resume: Option<Resume>,
    /// Refinements of the first pass, at most ([`resolution`]): when it converged (or stalled)
    /// with a residual RMS above [`FEASIBLE_RESIDUAL_RMS`] at its frames, or feasible at its
    /// frames but above that and [`resolution::REFINE_RATIO`] times it at twice its frame rate
    /// (the dynamics swing between the frames: runs, jumps, kicks), the pass runs again on
    /// knots and frames twice as dense, from its result, and its result is kept if it is more
    /// feasible between its frames than the coarser one; the later passes keep the resolution
    /// kept, down to knots every [`resolution::MIN_REFINED_SPACING`] = 0.025 s. Default 1 (a
    /// walk is not refined; a run goes to 120 Hz and 0.025 s knots); 0 keeps `sample_rate` and
    /// `spacing` as given.
    pub refinements: usize,
    /// Relaxations of the first pass's tracking, at most: when the first pass (refined or not)
    /// ends by its own test (converged or stalled) but not feasible — residual RMS above
    /// [`FEASIBLE_RESIDUAL_RMS`] at its frames, or between them without being a matter of
    /// resolution ([`resolution::should_relax`]) — its tracking weight is halved and it goes on
    /// from its result, and the relaxed result is kept if it is more feasible (the larger of
    /// its residual at its frames and between them).
    /// The base transform's task is the nearest *feasible* motion; tracking only says how near,
    /// and a fast motion (a kick's snap, a run's touchdowns) may need to leave the capture more
    /// than the default weight lets it. Each relaxed pass is in the report ("first pass,
    /// tracking 2000 (relaxed)"). Default 3 (the weight down to an eighth); 0: off.
    pub relaxations: usize,
}

/// Where a transformation stopped, to keep optimizing from ([`TransformOptions::resume`]):
/// its first pass's motion and its last pass's, over the span the passes ran on (for
/// [`transform_window`], the padded span, not only the window that [`Transformed::motion`]
/// holds).
#[derive(Debug, Clone, PartialEq)]
pub struct Resume {
    /// The first pass's motion (the default body's feasible capture).
    pub first_pass: Motion,
    /// The last pass's motion (its best iterate).
    pub last: Motion,
    /// The first pass's report, repeated in the continued run's report so that its verdict
    /// still counts it (`None` for a base transform, whose one pass goes on).
    pub first_report: Option<PassReport>,
    /// The first pass's tracking weight where it ended (lower than the options' after
    /// [`TransformOptions::relaxations`]), which a resumed base transform goes on with
    /// (`None`: the options' weight).
    pub first_tracking: Option<f64>,
}

impl Default for TransformOptions {
    fn default() -> Self {
        Self {
            sample_rate: 60.0,
            spacing: 0.05,
            first_pass_iterations: 400,
            iterations: 400,
            weights: crate::spacetime::Weights::default(),
            balance: crate::spacetime::BalanceTerm::RootResidual,
            threads: 0,
            skip_first_pass: false,
            initial_fatigue: None,
            contact: sinew_dynamics::ContactThresholds::default(),
            contact_edge: 0.0,
            stance_replans: 0,
            signature_phase: None,
            resume: None,
            refinements: 1,
            relaxations: 3,
        }
    }
}

/// The signature of `motion`'s part `options.signature_phase` (all of it when `None`).
fn pass_signature(
    model: &Model,
    motion: &Motion,
    phase: Option<[f64; 2]>,
    options: &SpacetimeOptions,
) -> Result<Signature, TransformError> {
    match phase {
        Some([p0, p1]) if p0 > 1e-9 || p1 < 1.0 - 1e-9 => {
            let part = crate::input::crop(motion, p0 * motion.duration, (p1 * motion.duration).min(motion.duration))
                .map_err(|e| SpacetimeError::Motion(format!("the signature's part of the motion: {e}")))?;
            Ok(signature(model, &part, options)?)
        }
        _ => Ok(signature(model, motion, options)?),
    }
}

/// Why a transformation could not run.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum TransformError {
    /// Conditions out of range or naming what the model lacks.
    #[error(transparent)]
    Conditions(#[from] ConditionsError),
    /// The problem could not be set up.
    #[error(transparent)]
    Spacetime(#[from] SpacetimeError),
    /// A model that does not compile.
    #[error("model: {0}")]
    Model(String),
    /// An initial fatigue state of the wrong length.
    #[error("initial fatigue has {found} states, the model has {expected} muscles")]
    FatigueLength {
        /// Given.
        found: usize,
        /// Needed.
        expected: usize,
    },
    /// [`TransformOptions::resume`] that cannot be honoured (the reason).
    #[error("cannot keep optimizing: {0}")]
    Resume(String),
}

/// The result of a transformation.
#[derive(Debug, Clone)]
pub struct Transformed {
    /// The report.
    pub report: TransformReport,
    /// The model of the changed body.
    pub model: Arc<Model>,
    /// The first pass's motion (on the default body's model, `reference_model`).
    pub first_pass: Motion,
    /// The default body's model.
    pub reference_model: Arc<Model>,
    /// The transformed motion (on `model`).
    pub motion: Motion,
    /// Per-frame results of the transformed motion.
    pub frames: FrameResults,
    /// Per-frame results of the first pass.
    pub first_frames: FrameResults,
    /// Fatigue states at the end (one per muscle; rested when no repetitions ran).
    pub fatigue: Vec<FatigueState>,
    /// Where the passes stopped, over the span they ran on: hand it to
    /// [`TransformOptions::resume`] to keep optimizing.
    pub resume: Resume,
}

/// Progress of a transformation, as its observer sees it: which pass and the iterate.
#[derive(Debug, Clone)]
pub struct Progress<'a> {
    /// Pass index (0 = first pass) and its name.
    pub pass: usize,
    /// Pass name.
    pub name: &'a str,
    /// Number of passes planned.
    pub passes: usize,
    /// The iterate.
    pub iterate: &'a Iterate,
}

/// Transforms `motion` (coordinates of `base`'s model, for which it was captured) under
/// `conditions`. `observer` sees every iterate of every pass and may stop the run (the best
/// iterate so far is then the result).
///
/// ```no_run
/// use sinew::transform::{Conditions, TransformOptions, transform};
/// let base = sinew::gait2392();
/// let walk = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
/// let window = sinew::input::crop(&walk.motion, 0.0, 1.6).unwrap();
/// let mut limp = Conditions::default();
/// limp.strength.push(("right_leg".into(), 0.2));
/// let result = transform(&walk.spec, &window, &limp, &TransformOptions::default(), &mut |_| {
///     sinew::spacetime::Control::Continue
/// })
/// .unwrap();
/// println!("J after: {:.3}", result.report.last().unwrap().after.j);
/// ```
///
/// # Errors
/// Bad conditions, a model without contact points, a motion too short.
pub fn transform(
    base: &ModelSpec,
    motion: &Motion,
    conditions: &Conditions,
    options: &TransformOptions,
    observer: &mut dyn FnMut(&Progress) -> Control,
) -> Result<Transformed, TransformError> {
    let start = Instant::now();
    conditions.validate()?;
    let model0 = Arc::new(base.compile().map_err(|e| TransformError::Model(e.to_string()))?);
    // Unchanged conditions ask for the first pass alone (a base transform): a second pass on
    // the same body and world would repeat it.
    let base_only = conditions.is_base() && !options.skip_first_pass;
    let n_second = if base_only { 0 } else { conditions.repetitions.as_ref().map_or(1, |r| r.count) };
    let n_passes = n_second + usize::from(!options.skip_first_pass);
    let input = signature(&model0, motion, &problem_options(&model0, options, options.first_pass_iterations))?;
    // Resolved before any pass runs, so that bad conditions cost nothing.
    let resolved = conditions.resolve(base)?;
    if options.resume.is_some() && n_second > 1 {
        return Err(TransformError::Resume(format!(
            "the {n_second} repetitions depend on each other's fatigue; transform them again with more iterations"
        )));
    }
    let resume = options.resume.as_ref().map(|r| (r, base_only));
    let mut passes = Vec::new();
    let first = first_pass(&model0, motion, options, resume, n_passes, &mut passes, observer)?;
    // The later passes run at the first pass's resolution (refined or as given).
    let options = &first.options;
    let second = if base_only {
        SecondPasses {
            model: model0.clone(),
            motion: first.motion.clone(),
            frames: first.frames.clone(),
            fatigue: vec![
                FatigueState::fresh(FatigueModel::ThreeCompartment, &PhParams::default());
                base.muscles.len()
            ],
        }
    } else {
        second_passes(
            resolved,
            &model0,
            &first.motion,
            &first.plan,
            conditions,
            options,
            n_passes,
            &mut passes,
            first.stopped,
            options.resume.as_ref().map(|r| &r.last),
            observer,
        )?
    };
    let first_report = if base_only { None } else { passes.iter().find(|p| p.name == "first pass").cloned() };
    Ok(Transformed {
        resume: Resume {
            first_pass: first.motion.clone(),
            last: second.motion.clone(),
            first_report,
            first_tracking: Some(first.options.weights.tracking),
        },
        report: TransformReport {
            conditions: conditions.clone(),
            input,
            passes,
            seconds: start.elapsed().as_secs_f64(),
            window: None,
        },
        model: second.model,
        first_pass: first.motion,
        reference_model: model0,
        motion: second.motion,
        frames: second.frames,
        first_frames: first.frames,
        fatigue: second.fatigue,
    })
}

/// The first pass's outcome.
struct FirstPass {
    motion: Motion,
    frames: FrameResults,
    /// The contact plan it ran with (the second pass keeps it when its frames match).
    plan: Vec<Vec<bool>>,
    stopped: bool,
    /// The options with the frame rate and knot spacing it ended at (refined or as given).
    options: TransformOptions,
}

/// The first pass's problem options, at the resolution of the motion to resume from when
/// that is one of the refinements of `options`' (a refined result kept optimizing).
fn first_pass_options(
    model0: &Model,
    motion: &Motion,
    options: &TransformOptions,
    resume: Option<(&Resume, bool)>,
) -> SpacetimeOptions {
    let opts = problem_options(model0, options, options.first_pass_iterations);
    let Some((r, base)) = resume else { return opts };
    let wanted = if base { r.last.n_control() } else { r.first_pass.n_control() };
    let mut o = opts.clone();
    for _ in 0..=options.refinements {
        if resolution::control_points(motion.duration, &o) == wanted {
            return o;
        }
        match resolution::refined(motion.duration, &o) {
            Some(fine) => o = fine,
            None => break,
        }
    }
    opts
}

/// The capture made feasible for the default body (or, with `skip_first_pass`, taken as is),
/// refined where its residual hides between its frames ([`TransformOptions::refinements`]).
fn first_pass(
    model0: &Arc<Model>,
    motion: &Motion,
    options: &TransformOptions,
    resume: Option<(&Resume, bool)>,
    n_passes: usize,
    passes: &mut Vec<PassReport>,
    observer: &mut dyn FnMut(&Progress) -> Control,
) -> Result<FirstPass, TransformError> {
    let mut opts = first_pass_options(model0, motion, options, resume);
    let effective = |o: &SpacetimeOptions| TransformOptions {
        sample_rate: o.sample_rate,
        spacing: o.spacing,
        weights: o.weights,
        ..options.clone()
    };
    let world = World::default_for(model0);
    let mut problem = Problem::new(model0.clone(), world.clone(), motion, opts.clone())?;
    if options.skip_first_pass {
        let x = problem.start().clone();
        let (_, frames) = problem.frame_results(&x)?;
        return Ok(FirstPass {
            motion: problem.motion(&x)?,
            frames,
            plan: problem.plan().to_vec(),
            stopped: false,
            options: effective(&opts),
        });
    }
    let mut x0 = match resume {
        // A base transform's one pass goes on from its last iterate, at the tracking weight it
        // ended with.
        Some((r, true)) => {
            if let Some(w) = r.first_tracking.filter(|&w| w != opts.weights.tracking) {
                opts.weights.tracking = w;
                problem = Problem::with_plan(
                    model0.clone(),
                    world.clone(),
                    motion,
                    Some(problem.plan().to_vec()),
                    opts.clone(),
                )?;
            }
            problem.variables(&r.last).map_err(not_this_transform)?
        }
        // The first pass of a changed body's transform is taken as it was (at the tracking
        // weight it ended with, which the continued run reports again).
        Some((r, false)) => {
            if let Some(w) = r.first_tracking {
                opts.weights.tracking = w;
            }
            let x = problem.variables(&r.first_pass).map_err(not_this_transform)?;
            let (_, frames) = problem.frame_results(&x)?;
            passes.extend(r.first_report.clone());
            return Ok(FirstPass {
                motion: r.first_pass.clone(),
                frames,
                plan: problem.plan().to_vec(),
                stopped: false,
                options: effective(&opts),
            });
        }
        None => problem.start().clone(),
    };
    let name = "first pass";
    let mut refinements = if resume.is_none() { options.refinements } else { 0 };
    let mut relaxations = if resume.is_none() { options.relaxations } else { 0 };
    // The pass a relaxation started from, kept unless the relaxed one is more feasible.
    let mut tighter: Option<(FirstPass, PassReport, f64)> = None;
    // The coarser pass a refinement started from, kept unless the refinement lowers the
    // residual between the frames.
    let mut coarser: Option<(FirstPass, PassReport, f64)> = None;
    loop {
        let mut obs = |it: &Iterate| observer(&Progress { pass: 0, name, passes: n_passes, iterate: it });
        let sol = optimize(&problem, &x0, &mut obs)?;
        let (_, frames) = problem.frame_results(&sol.x)?;
        let (sol, frames) = if options.stance_replans > 0 && resume.is_none() {
            replan::replan_stance(&mut problem, sol, frames, options.stance_replans, &mut obs)?
        } else {
            (sol, frames)
        };
        let stopped = sol.status == Status::Cancelled;
        let sig = pass_signature(model0, &sol.motion, options.signature_phase, &opts)?;
        let mut report = pass_report(name, &sol, sig, 1.0, 1.0, &frames, model0, problem.duration0());
        let res = resolution::of_pass(&problem, motion, &sol.motion, &opts, stopped)?;
        let between = res.between_frames_rms;
        report.resolution = Some(res);
        let pass = FirstPass {
            stopped,
            motion: sol.motion.clone(),
            frames,
            plan: problem.plan().to_vec(),
            options: effective(&opts),
        };
        // A relaxed pass is kept only if it is more feasible (the larger of its residual at
        // its frames and between them) than the pass it started from.
        let infeasibility = report.residual.rms.max(between.unwrap_or(0.0));
        if let Some((tight, tight_report, tight_infeasibility)) = tighter.take() {
            if stopped || infeasibility >= tight_infeasibility {
                let why =
                    format!("first pass, tracking {:.0} (relaxed): not kept, not more feasible", opts.weights.tracking);
                return Ok(not_kept(passes, report, why, tight, tight_report, stopped));
            }
            passes.push(tight_report);
        }
        // A refinement is kept only if its result is more feasible between its frames than the
        // coarser one's (the finer knots may fit the frames better and swing more between them).
        if let Some((coarse, coarse_report, coarse_between)) = coarser.take() {
            if stopped || between.is_none_or(|b| b >= coarse_between) {
                let why = format!(
                    "first pass, refined ({:.0} Hz): not kept, its residual between its frames is not lower",
                    opts.sample_rate
                );
                return Ok(not_kept(passes, report, why, coarse, coarse_report, stopped));
            }
            passes.push(coarse_report);
        }
        let fine = match between {
            // Only a pass that ended by its own test (not its iteration limit) says what the
            // resolution can do.
            Some(b)
                if refinements > 0
                    && matches!(sol.status, Status::Converged | Status::Stalled)
                    && resolution::should_refine(report.residual.rms, b) =>
            {
                resolution::refined(motion.duration, &opts).map(|f| (f, b))
            }
            _ => None,
        };
        let Some((fine, b)) = fine else {
            let relax = relaxations > 0
                && matches!(sol.status, Status::Converged | Status::Stalled)
                && resolution::should_relax(report.residual.rms, between);
            if !relax {
                passes.push(report);
                return Ok(pass);
            }
            // Not feasible at this tracking weight: halve it and go on from the result, on the
            // same frames, knots and contact plan.
            report.name = format!("first pass, tracking {:.0}", opts.weights.tracking);
            report.superseded = true;
            opts.weights.tracking *= 0.5;
            let p = Problem::with_plan(model0.clone(), world.clone(), motion, Some(pass.plan.clone()), opts.clone())?;
            x0 = p.variables(&sol.motion)?;
            problem = p;
            tighter = Some((pass, report, infeasibility));
            relaxations -= 1;
            refinements = 0;
            continue;
        };
        // The coarse pass stays in the report under its own name; the refined one becomes the
        // first pass if it is kept.
        report.name = format!("first pass, coarse ({:.0} Hz)", opts.sample_rate);
        report.superseded = true;
        let (p, x) = resolution::refined_problem(model0, &world, motion, &sol.motion, fine.clone())?;
        coarser = Some((pass, report, b));
        (problem, x0, opts) = (p, x, fine);
        refinements -= 1;
    }
}

/// A refined or relaxed first pass that is not kept: its report goes in superseded, named
/// `why`, then the earlier pass it started from, which is the first pass again.
fn not_kept(
    passes: &mut Vec<PassReport>,
    mut report: PassReport,
    why: String,
    earlier: FirstPass,
    mut earlier_report: PassReport,
    stopped: bool,
) -> FirstPass {
    report.name = why;
    report.superseded = true;
    passes.push(report);
    earlier_report.name = "first pass".to_string();
    earlier_report.superseded = false;
    passes.push(earlier_report);
    FirstPass { stopped, ..earlier }
}

/// The second passes' outcome: the changed body, its motion and frames, the fatigue left.
struct SecondPasses {
    model: Arc<Model>,
    motion: Motion,
    frames: FrameResults,
    fatigue: Vec<FatigueState>,
}

/// The changed body tracks the (retargeted) first pass, once, or once per repetition with the
/// fatigue of the repetitions before.
#[allow(clippy::too_many_arguments)]
fn second_passes(
    resolved: conditions::Resolved,
    model0: &Model,
    first: &Motion,
    first_plan: &[Vec<bool>],
    conditions: &Conditions,
    options: &TransformOptions,
    n_passes: usize,
    passes: &mut Vec<PassReport>,
    mut stopped: bool,
    start: Option<&Motion>,
    observer: &mut dyn FnMut(&Progress) -> Control,
) -> Result<SecondPasses, TransformError> {
    let model = Arc::new(resolved.model);
    let nm = model.nmuscles();
    let reps = conditions.repetitions.as_ref();
    let n_second = reps.map_or(1, |r| r.count);
    let reference = retarget(model0, first, conditions.height_factor);
    let mut opts = problem_options(&model, options, options.iterations);
    opts.so.effort_weight = conditions.effort();
    opts.weights.tracking = conditions.style();
    opts.weights.posture = conditions.posture_for(model0.gravity);
    // A belt runs at the retargeted speed: lengths × f, times × √f (same Froude number).
    for b in &mut opts.thresholds.belt {
        *b *= conditions.height_factor.sqrt();
    }
    let world =
        World { gravity: resolved.gravity, bands: resolved.bands, strength: resolved.strength.factors().to_vec() };
    // The first pass's contact plan when the frames match (same duration): its result has
    // the feet where that plan put them, and detecting again on it would move stance edges.
    let plan = (conditions.height_factor == 1.0).then(|| first_plan.to_vec());
    let mut problem = match Problem::with_plan(model.clone(), world.clone(), &reference, plan, opts.clone()) {
        Ok(p) => p,
        Err(_) => Problem::new(model.clone(), world.clone(), &reference, opts.clone())?,
    };
    let ph = PhParams::default();
    let fatigue_model = reps.map_or(FatigueModel::ThreeCompartment, |r| r.model);
    let mut fatigue = match &options.initial_fatigue {
        Some(f) if f.len() != nm => return Err(TransformError::FatigueLength { found: f.len(), expected: nm }),
        Some(f) => f.clone(),
        None => vec![FatigueState::fresh(fatigue_model, &ph); nm],
    };
    let params = fatigue_params(&model);
    let mut x = match start {
        Some(m) => problem.variables(m).map_err(not_this_transform)?,
        None => problem.start().clone(),
    };
    let mut result = (problem.motion(&x)?, None::<FrameResults>);
    for k in 0..n_second {
        if stopped {
            break;
        }
        // The strength left after the repetitions before.
        let caps: Vec<f64> = fatigue.iter().map(|s| s.capacity(&ph)).collect();
        let strength: Vec<f64> = world.strength.iter().zip(&caps).map(|(s, c)| s * c).collect();
        problem.set_strength(&strength)?;
        let name = if reps.is_some() { format!("repetition {}", k + 1) } else { "second pass".to_string() };
        let pass = passes.len();
        let mut obs = |it: &Iterate| observer(&Progress { pass, name: &name, passes: n_passes, iterate: it });
        let sol = optimize(&problem, &x, &mut obs)?;
        stopped |= sol.status == Status::Cancelled;
        let (_, frames) = problem.frame_results(&sol.x)?;
        let sig = pass_signature(&model, &sol.motion, options.signature_phase, &opts)?;
        #[allow(clippy::cast_precision_loss)]
        let mean_cap = caps.iter().sum::<f64>() / nm.max(1) as f64;
        let min_cap = caps.iter().copied().fold(1.0, f64::min);
        let mut report = pass_report(&name, &sol, sig, mean_cap, min_cap, &frames, &model, problem.duration0());
        report.resolution = Some(resolution::of_pass(&problem, &reference, &sol.motion, &opts, stopped)?);
        passes.push(report);
        if let Some(r) = reps {
            fatigue::integrate_repetition(&mut fatigue, &params, &ph, r, &frames, sol.motion.duration);
        }
        x = sol.x.clone();
        result = (sol.motion, Some(frames));
    }
    let frames = match result.1 {
        Some(f) => f,
        None => problem.frame_results(&x)?.1,
    };
    Ok(SecondPasses { model, motion: result.0, frames, fatigue })
}

/// A [`Resume`] whose motions do not fit the problem (another motion, window or rate).
fn not_this_transform(e: SpacetimeError) -> TransformError {
    TransformError::Resume(format!(
        "the result to continue is not one of this motion, window and frame rate ({e}); transform it anew"
    ))
}

fn problem_options(model: &Model, options: &TransformOptions, iterations: usize) -> SpacetimeOptions {
    let mut o = SpacetimeOptions::new(model);
    o.sample_rate = options.sample_rate;
    o.spacing = options.spacing;
    o.weights = options.weights;
    o.balance = options.balance;
    o.max_iterations = iterations;
    o.threads = options.threads;
    o.thresholds = options.contact;
    o.contact_edge = options.contact_edge;
    o
}

/// The first pass's motion for a body `factor` times as tall: root translations scaled by
/// `factor`, duration by `√factor` (same Froude number); joint angles unchanged.
#[must_use]
pub fn retarget(model: &Model, motion: &Motion, factor: f64) -> Motion {
    if factor == 1.0 {
        return motion.clone();
    }
    let mut m = motion.clone();
    for (c, coord) in model.coordinates().iter().enumerate() {
        let root = model.is_root_coordinate(c);
        if root && coord.motion_type == sinew_model::spec::MotionType::Translational {
            m.control.column_mut(c).scale_mut(factor);
        }
    }
    m.duration *= factor.sqrt();
    m
}
