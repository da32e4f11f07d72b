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

use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use sinew_model::fatigue::{FatigueModel, FatigueState, PhParams, ThreeCompartmentParams, fatigue_step};
use sinew_model::{Model, ModelSpec};
use sinew_solver::motion::Motion;

use crate::conditions::{Conditions, ConditionsError};
use crate::spacetime::{
    Control, FrameResults, Iterate, Problem, Solution, SpacetimeError, SpacetimeOptions, Status, Terms, World, optimize,
};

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
        }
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
}

/// Figures a result is judged by (all from the motion alone; ground `y = 0`, walking along +x).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Signature {
    /// Peak height of the ankle joint centre (talus origin) per foot \[m\] (index 0 right, 1 left).
    pub ankle_peak: [f64; 2],
    /// Lowest height of the raised foot's ankle while the other stands, per foot \[m\]: for a kick,
    /// how near the ground the kicking foot passes is `ankle_min_swing`.
    pub ankle_min_swing: [f64; 2],
    /// The trunk's angular excursion: the largest rotation of the torso away from its
    /// orientation at the start of the motion \[rad\].
    pub trunk_excursion: f64,
    /// Range of the torso's tilt from vertical over the motion \[rad\].
    pub trunk_tilt_range: f64,
    /// Mean forward lean of the torso (tilt toward +x) \[rad\].
    pub trunk_lean: f64,
    /// Fraction of the motion each foot touches the ground (any contact point).
    pub stance_fraction: [f64; 2],
    /// Peak knee flexion per leg \[rad\].
    pub knee_flexion_peak: [f64; 2],
    /// Mean knee flexion per leg \[rad\].
    pub knee_flexion_mean: [f64; 2],
    /// Mean knee flexion of each leg while its foot is on the ground \[rad\].
    pub knee_flexion_stance: [f64; 2],
    /// Mean hip flexion per leg \[rad\] (thigh relative to the pelvis).
    pub hip_flexion_mean: [f64; 2],
    /// Mean hip flexion relative to the trunk per leg, `hip_flexion − lumbar_extension`
    /// \[rad\]: the hip angle of Delp's 1990 model, whose pelvis and trunk are one segment.
    pub hip_flexion_trunk_mean: [f64; 2],
    /// Largest distance the foot gets ahead of the other along x, per foot \[m\] (step length).
    pub step_length: [f64; 2],
    /// Distance the pelvis travels along x \[m\].
    pub travel: f64,
    /// Duration \[s\].
    pub duration: f64,
}

/// One optimization pass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PassReport {
    /// "first pass", "second pass" or "repetition k".
    pub name: String,
    /// Terms before.
    pub before: Terms,
    /// Terms after.
    pub after: Terms,
    /// Iterations.
    pub iterations: u64,
    /// Objective evaluations.
    pub evaluations: usize,
    /// How it ended.
    pub status: Status,
    /// Why.
    pub reason: String,
    /// Wall time \[s\].
    pub seconds: f64,
    /// `J` at every iteration.
    pub j_history: Vec<f64>,
    /// The result's signature.
    pub signature: Signature,
    /// Mean remaining active capacity over the muscles at the start of the pass (1 rested).
    pub mean_capacity: f64,
    /// Smallest remaining capacity of any muscle at the start of the pass.
    pub min_capacity: f64,
}

/// What a transformation reports (saved as JSON by `sinew transform --report`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformReport {
    /// The conditions.
    pub conditions: Conditions,
    /// Signature of the input motion.
    pub input: Signature,
    /// Every pass in order.
    pub passes: Vec<PassReport>,
    /// Total wall time \[s\].
    pub seconds: f64,
}

impl TransformReport {
    /// The first pass, if it ran.
    #[must_use]
    pub fn first_pass(&self) -> Option<&PassReport> {
        self.passes.iter().find(|p| p.name == "first pass")
    }

    /// The last pass (the result).
    #[must_use]
    pub fn last(&self) -> Option<&PassReport> {
        self.passes.last()
    }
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
/// # Errors
/// Bad conditions, a model without contact points, a motion too short.
#[allow(clippy::too_many_lines)]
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
    let resolved = conditions.resolve(base)?;
    let model = Arc::new(resolved.model);
    let nm = model.nmuscles();
    let reps = conditions.repetitions.clone();
    let n_second = reps.as_ref().map_or(1, |r| r.count);
    let n_passes = n_second + usize::from(!options.skip_first_pass);
    let mut stopped = false;
    let mut passes = Vec::new();
    let input_sig = signature(&model0, motion, &problem_options(&model0, options, options.first_pass_iterations))?;

    // First pass.
    let (first, first_frames) = {
        let opts = problem_options(&model0, options, options.first_pass_iterations);
        let problem = Problem::new(model0.clone(), World::default_for(&model0), motion, opts.clone())?;
        if options.skip_first_pass {
            let x = problem.start().clone();
            let (_, frames) = problem.frame_results(&x)?;
            (problem.motion(&x)?, frames)
        } else {
            let name = "first pass";
            let mut obs = |it: &Iterate| observer(&Progress { pass: 0, name, passes: n_passes, iterate: it });
            let sol = optimize(&problem, problem.start(), &mut obs)?;
            stopped |= sol.status == Status::Cancelled;
            let (_, frames) = problem.frame_results(&sol.x)?;
            let sig = signature(&model0, &sol.motion, &opts)?;
            passes.push(pass_report(name, &sol, sig, 1.0, 1.0));
            (sol.motion, frames)
        }
    };

    // Second pass(es): the changed body tracks the (retargeted) first pass.
    let reference = retarget(&model0, &first, conditions.height_factor);
    let opts = problem_options(&model, options, options.iterations);
    let world = World {
        gravity: resolved.gravity,
        bands: resolved.bands.clone(),
        strength: resolved.strength.factors().to_vec(),
    };
    let mut problem = Problem::new(model.clone(), world.clone(), &reference, opts.clone())?;
    let ph = PhParams::default();
    let fatigue_model = reps.as_ref().map_or(FatigueModel::ThreeCompartment, |r| r.model);
    let mut fatigue = match &options.initial_fatigue {
        Some(f) if f.len() != nm => return Err(TransformError::FatigueLength { found: f.len(), expected: nm }),
        Some(f) => f.clone(),
        None => vec![FatigueState::fresh(fatigue_model, &ph); nm],
    };
    let params = fatigue_params(&model);
    let mut x = problem.start().clone();
    let mut result = (problem.motion(&x)?, None::<FrameResults>);
    for k in 0..n_second {
        if stopped {
            break;
        }
        let caps: Vec<f64> = fatigue.iter().map(|s| s.capacity(&ph)).collect();
        let strength: Vec<f64> = world.strength.iter().zip(&caps).map(|(s, c)| s * c).collect();
        problem.set_strength(&strength)?;
        let name = if reps.is_some() { format!("repetition {}", k + 1) } else { "second pass".to_string() };
        let pass = passes.len();
        let mut obs = |it: &Iterate| observer(&Progress { pass, name: &name, passes: n_passes, iterate: it });
        let sol = optimize(&problem, &x, &mut obs)?;
        stopped |= sol.status == Status::Cancelled;
        let (_, frames) = problem.frame_results(&sol.x)?;
        let sig = signature(&model, &sol.motion, &opts)?;
        let mean_cap = caps.iter().sum::<f64>() / nm.max(1) as f64;
        let min_cap = caps.iter().copied().fold(1.0, f64::min);
        passes.push(pass_report(&name, &sol, sig, mean_cap, min_cap));
        // Fatigue over the repetition, then the rest.
        if let Some(r) = &reps {
            let nf = frames.time.len();
            let dt = sol.motion.duration / (nf - 1) as f64;
            for m in 0..nm {
                let mut s = fatigue[m];
                for f in 0..nf {
                    s = fatigue_step(&s, &params[m], &ph, r.fatigability, frames.activations[f][m], dt);
                }
                if r.rest > 0.0 {
                    s = fatigue_step(&s, &params[m], &ph, r.fatigability, 0.0, r.rest);
                }
                fatigue[m] = s;
            }
        }
        x = sol.x.clone();
        result = (sol.motion, Some(frames));
    }
    let frames = match result.1 {
        Some(f) => f,
        None => problem.frame_results(&x)?.1,
    };
    Ok(Transformed {
        report: TransformReport {
            conditions: conditions.clone(),
            input: input_sig,
            passes,
            seconds: start.elapsed().as_secs_f64(),
        },
        model,
        first_pass: first,
        reference_model: model0,
        motion: result.0,
        frames,
        first_frames,
        fatigue,
    })
}

fn problem_options(model: &Model, options: &TransformOptions, iterations: usize) -> SpacetimeOptions {
    let mut o = SpacetimeOptions::new(model);
    o.sample_rate = options.sample_rate;
    o.spacing = options.spacing;
    o.weights = options.weights;
    o.balance = options.balance;
    o.max_iterations = iterations;
    o.threads = options.threads;
    o
}

fn pass_report(name: &str, sol: &Solution, signature: Signature, mean_capacity: f64, min_capacity: f64) -> PassReport {
    PassReport {
        name: name.to_string(),
        before: sol.before,
        after: sol.after,
        iterations: sol.iterations,
        evaluations: sol.evaluations,
        status: sol.status.clone(),
        reason: sol.reason.clone(),
        seconds: sol.seconds,
        j_history: sol.history.iter().map(|t| t.j).collect(),
        signature,
        mean_capacity,
        min_capacity,
    }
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

/// Three-compartment parameters per muscle (Frey-Law et al. 2012 by joint): muscles crossing
/// the knee use the knee's, else the ankle's (ankle, subtalar, toes), else the trunk's
/// (lumbar), else the general ones (hip).
#[must_use]
pub fn fatigue_params(model: &Model) -> Vec<ThreeCompartmentParams> {
    model
        .muscles()
        .iter()
        .map(|m| {
            let (first, last) = (m.points.start, m.points.end - 1);
            let b1 = model.path_points()[first].body;
            let b2 = model.path_points()[last].body;
            let names: Vec<&str> =
                model.coordinates_between(b1, b2).iter().map(|&c| model.coordinates()[c].name.as_str()).collect();
            let has = |s: &str| names.iter().any(|n| n.contains(s));
            if has("knee") {
                ThreeCompartmentParams::KNEE
            } else if has("ankle") || has("subtalar") || has("mtp") {
                ThreeCompartmentParams::ANKLE
            } else if has("lumbar") {
                ThreeCompartmentParams::TRUNK
            } else {
                ThreeCompartmentParams::GENERAL
            }
        })
        .collect()
}

/// The [`Signature`] of `motion` on `model` (sampled at the options' rate; contact by its
/// thresholds).
///
/// # Errors
/// A model without the gait2392 bodies the figures use (talus, torso, calcn) or coordinates.
pub fn signature(model: &Model, motion: &Motion, options: &SpacetimeOptions) -> Result<Signature, SpacetimeError> {
    let body = |n: &str| model.body_id(n).ok_or_else(|| SpacetimeError::Motion(format!("model has no body `{n}`")));
    let coord = |n: &str| {
        model
            .coordinate_id(n)
            .map(|c| c.index())
            .ok_or_else(|| SpacetimeError::Motion(format!("model has no coordinate `{n}`")))
    };
    let talus = [body("talus_r")?, body("talus_l")?];
    let calcn = [body("calcn_r")?, body("calcn_l")?];
    let torso = body("torso")?;
    let knee = [coord("knee_angle_r")?, coord("knee_angle_l")?];
    let hip = [coord("hip_flexion_r")?, coord("hip_flexion_l")?];
    let pelvis_tx = coord("pelvis_tx")?;
    let lumbar = coord("lumbar_extension")?;
    let nq = model.nq();
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = ((motion.duration * options.sample_rate).round() as usize).max(2);
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let mut kin = sinew_model::Data::new(model);
    let mut states = Vec::new();
    let mut s = Signature { duration: motion.duration, ankle_min_swing: [f64::INFINITY; 2], ..Signature::default() };
    let (mut tilt_min, mut tilt_max, mut tilt_sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    let mut stance = [0usize; 2];
    let mut tx = (0.0, 0.0);
    let mut torso0 = nalgebra::Rotation3::identity();
    let feet_of = |name: &str| {
        if name.ends_with("_r") {
            Some(0)
        } else if name.ends_with("_l") {
            Some(1)
        } else {
            None
        }
    };
    for k in 0..=n {
        #[allow(clippy::cast_precision_loss)]
        let t = motion.duration * k as f64 / n as f64;
        motion.eval(t, &mut q, &mut v, &mut a);
        sinew_model::forward_kinematics(model, &mut kin, &q);
        sinew_dynamics::contact::contact_states(model, &kin, &v, &options.thresholds, &mut states);
        let mut touching = [false; 2];
        for (cp, st) in model.contact_points().iter().zip(&states) {
            if let Some(f) = feet_of(&cp.name) {
                touching[f] |= st.touching;
            }
        }
        let heights =
            [kin.world_from_body[talus[0].index()].translation.y, kin.world_from_body[talus[1].index()].translation.y];
        for f in 0..2 {
            s.ankle_peak[f] = s.ankle_peak[f].max(heights[f]);
            if touching[1 - f] && !touching[f] {
                s.ankle_min_swing[f] = s.ankle_min_swing[f].min(heights[f]);
            }
            stance[f] += usize::from(touching[f]);
            if touching[f] {
                s.knee_flexion_stance[f] += -q[knee[f]];
            }
            s.knee_flexion_peak[f] = s.knee_flexion_peak[f].max(-q[knee[f]]);
            s.knee_flexion_mean[f] += -q[knee[f]];
            s.hip_flexion_mean[f] += q[hip[f]];
            s.hip_flexion_trunk_mean[f] += q[hip[f]] - q[lumbar];
        }
        let xr = kin.world_from_body[calcn[0].index()].translation.x;
        let xl = kin.world_from_body[calcn[1].index()].translation.x;
        s.step_length[0] = s.step_length[0].max(xr - xl);
        s.step_length[1] = s.step_length[1].max(xl - xr);
        let rot = kin.world_from_body[torso.index()].rotation;
        if k == 0 {
            torso0 = rot;
        }
        s.trunk_excursion = s.trunk_excursion.max((torso0.inverse() * rot).angle());
        let up = rot * nalgebra::Vector3::y();
        let tilt = up.y.clamp(-1.0, 1.0).acos();
        tilt_min = tilt_min.min(tilt);
        tilt_max = tilt_max.max(tilt);
        tilt_sum += up.x.atan2(up.y);
        if k == 0 {
            tx.0 = q[pelvis_tx];
        }
        tx.1 = q[pelvis_tx];
    }
    #[allow(clippy::cast_precision_loss)]
    let count = (n + 1) as f64;
    for f in 0..2 {
        s.knee_flexion_mean[f] /= count;
        s.hip_flexion_mean[f] /= count;
        s.hip_flexion_trunk_mean[f] /= count;
        #[allow(clippy::cast_precision_loss)]
        let st = stance[f] as f64;
        s.stance_fraction[f] = st / count;
        s.knee_flexion_stance[f] /= st.max(1.0);
        if !s.ankle_min_swing[f].is_finite() {
            s.ankle_min_swing[f] = f64::NAN;
        }
    }
    s.trunk_tilt_range = tilt_max - tilt_min;
    s.trunk_lean = tilt_sum / count;
    s.travel = tx.1 - tx.0;
    Ok(s)
}

/// A motion's kick: the window around the first clear peak of the higher-kicking ankle, from
/// the last moment the foot was near the ground before it to the first after it, padded by
/// `pad` seconds. Returns `(t0, t1, kicking foot: 0 right / 1 left)`.
///
/// # Errors
/// A model without the talus bodies, or a motion without a kick (no ankle rises 15 cm).
pub fn kick_window(model: &Model, motion: &Motion, pad: f64) -> Result<(f64, f64, usize), SpacetimeError> {
    let talus = [
        model.body_id("talus_r").ok_or_else(|| SpacetimeError::Motion("model has no body `talus_r`".into()))?,
        model.body_id("talus_l").ok_or_else(|| SpacetimeError::Motion("model has no body `talus_l`".into()))?,
    ];
    let nq = model.nq();
    let rate = 100.0;
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = (motion.duration * rate).round() as usize;
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let mut kin = sinew_model::Data::new(model);
    let mut h = [Vec::with_capacity(n + 1), Vec::with_capacity(n + 1)];
    for k in 0..=n {
        #[allow(clippy::cast_precision_loss)]
        let t = motion.duration * k as f64 / n as f64;
        motion.eval(t, &mut q, &mut v, &mut a);
        sinew_model::forward_kinematics(model, &mut kin, &q);
        for f in 0..2 {
            h[f].push(kin.world_from_body[talus[f].index()].translation.y);
        }
    }
    let range = |x: &[f64]| {
        let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let (r0, r1) = (range(&h[0]), range(&h[1]));
    let foot = usize::from(r1.1 - r1.0 > r0.1 - r0.0);
    let (lo, hi) = if foot == 0 { r0 } else { r1 };
    if hi - lo < 0.15 {
        return Err(SpacetimeError::Motion(format!("no kick: the ankles rise at most {:.3} m", hi - lo)));
    }
    let x = &h[foot];
    let high = lo + 0.6 * (hi - lo);
    let low = lo + 0.1 * (hi - lo);
    let first_high = x.iter().position(|&y| y > high).unwrap_or(0);
    // The peak of that excursion.
    let mut peak = first_high;
    while peak + 1 < x.len() && x[peak + 1] >= x[peak] {
        peak += 1;
    }
    let before = (0..peak).rev().find(|&i| x[i] < low).unwrap_or(0);
    let after = (peak..x.len()).find(|&i| x[i] < low).unwrap_or(x.len() - 1);
    #[allow(clippy::cast_precision_loss)]
    let t = |i: usize| motion.duration * i as f64 / n as f64;
    Ok(((t(before) - pad).max(0.0), (t(after) + pad).min(motion.duration), foot))
}
