//! The resolution check of a pass: is its result as feasible between its frames as at them?
//!
//! The objective sees the motion only at its frames, and the motion is a cubic B-spline with
//! about three frames per knot span, so a result can look feasible at the frames while its
//! dynamics swing between them. On slow motions (walks) the difference is small; on fast ones
//! (runs, jumps, kicks) it is not: at the default 60 Hz and 0.05 s knots the over-ground run's
//! vertical root residual in flight swings ±10 N at the frames and −80 N between them, because
//! a swing knee accelerating by 270 rad/s² within one span has centripetal and Coriolis terms
//! the coarse spline cannot follow (docs/validation.md, "Session 13").
//!
//! [`between_frames_rms`] evaluates a result at twice its frame rate (its frames and the
//! midpoints between them, a midpoint planned where either neighbour is: a stance edge lies
//! somewhere between two frames) with the same spline, and [`refined`] gives the options of a
//! pass on knots and frames twice as dense (no denser than [`MIN_REFINED_SPACING`]), started
//! from the coarse result refined exactly ([`Motion::refined`]).

use std::sync::Arc;

use sinew_model::Model;
use sinew_solver::motion::Motion;

use crate::spacetime::{Problem, SpacetimeError, SpacetimeOptions, World, layout};

/// A pass is refined when its residual RMS at twice its frame rate exceeds
/// [`super::FEASIBLE_RESIDUAL_RMS`] and is this many times its residual at its frames: the
/// frames then hide a residual the spline's knots cannot remove.
pub const REFINE_RATIO: f64 = 1.25;

/// Densest knot spacing a refinement goes to \[s\]: knots every 0.025 s resolve motion up to
/// about 20 Hz, the band of human movement kinematics (running and kicking included). Finer
/// knots lowered the residual further by moving faster than the capture: on the over-ground
/// run at 0.0124 s the ankle's acceleration RMS rose to 384 rad/s² (capture 235, 240 at
/// 0.025 s) and the toes' to 439 (the capture's toes do not move); on the jump the knee's to
/// 139 (capture 48, 79 at 0.025 s) — docs/validation.md, "Session 13".
pub const MIN_REFINED_SPACING: f64 = 0.025;

/// Control points per coordinate of `options`' splines on a reference of `duration` \[s\].
#[must_use]
pub fn control_points(duration: f64, options: &SpacetimeOptions) -> usize {
    layout(duration, options).1 + 3
}

/// The residual RMS `√(J/T)` \[N·m and N\] of `result` (a motion of `problem`'s spline) at
/// twice `problem`'s frame rate: its frames and the midpoints between them, each midpoint
/// planned where either neighbour is (a stance edge lies somewhere between the two). `reference` and `options` are those `problem` was
/// built with.
///
/// # Errors
/// A result of another shape, or an evaluation that fails.
pub fn between_frames_rms(
    problem: &Problem,
    reference: &Motion,
    result: &Motion,
    options: &SpacetimeOptions,
) -> Result<f64, SpacetimeError> {
    let plan = problem.plan();
    let nf = plan.len();
    let mut dense = Vec::with_capacity(2 * nf - 1);
    for i in 0..nf {
        dense.push(plan[i].clone());
        if i + 1 < nf {
            dense.push(plan[i].iter().zip(&plan[i + 1]).map(|(a, b)| *a || *b).collect());
        }
    }
    let mut o = options.clone();
    #[allow(clippy::cast_precision_loss)]
    let rate = 2.0 * (nf - 1) as f64 / reference.duration;
    o.sample_rate = rate;
    let check = Problem::with_plan(problem.model().clone(), problem.world().clone(), reference, Some(dense), o)?;
    let x = check.variables(result)?;
    let terms = check.evaluate(&x, None)?;
    Ok((terms.j / reference.duration).sqrt())
}

/// The resolution `problem`'s pass ran at and its `result`'s residual between its frames
/// ([`between_frames_rms`]; not checked for a cancelled pass).
///
/// # Errors
/// As [`between_frames_rms`].
pub fn of_pass(
    problem: &Problem,
    reference: &Motion,
    result: &Motion,
    options: &SpacetimeOptions,
    cancelled: bool,
) -> Result<super::Resolution, SpacetimeError> {
    let between = if cancelled { None } else { Some(between_frames_rms(problem, reference, result, options)?) };
    Ok(super::Resolution { sample_rate: options.sample_rate, spacing: options.spacing, between_frames_rms: between })
}

/// The options of a pass on knots and frames twice as dense as `options`' on a reference of
/// `duration` \[s\]: the knot spacing exactly halved (so that a coarse result refined by
/// [`Motion::refined`] is a point of the finer problem), and the same whole number of frame
/// steps in every span (the coarse pass's average, rounded: three at 60 Hz and 0.05 s), or
/// `None` when the knots would be denser than [`MIN_REFINED_SPACING`] or the frames beyond
/// the options' limits. Alignment matters: on the over-ground run the refined result's
/// residual between its frames was 3.44 with frames drifting against the knots and 2.04 with
/// three per span.
#[must_use]
pub fn refined(duration: f64, options: &SpacetimeOptions) -> Option<SpacetimeOptions> {
    let (nf, spans) = layout(duration, options);
    // The same whole number of frame steps per knot span as the coarse pass has on average
    // (three at 60 Hz and 0.05 s), so that every span is sampled alike: a span with fewer
    // frames than its neighbours leaves the motion free to swing between them.
    #[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let per_span = ((nf - 1) as f64 / spans as f64).round().max(2.0) as usize;
    let steps = per_span * 2 * spans;
    #[allow(clippy::cast_precision_loss)]
    let (spacing, rate) = (duration / (2 * spans) as f64, steps as f64 / duration);
    // (Halving 0.05 s gives T/(2 spans), a little off 0.025 s: 10 % of slack.)
    if spacing < 0.9 * MIN_REFINED_SPACING || rate > crate::spacetime::MAX_SAMPLE_RATE {
        return None;
    }
    let mut o = options.clone();
    o.spacing = spacing;
    o.sample_rate = rate;
    o.reuse_reference_knots = false;
    Some(o)
}

/// Whether a pass with residual RMS `at_frames` at its frames and `between` at twice its rate
/// should be refined: it is not feasible at its frames (the residual left may be one the
/// coarse knots cannot remove: a jump's take-off), or its frames hide a residual between them
/// (see [`REFINE_RATIO`]).
#[must_use]
pub fn should_refine(at_frames: f64, between: f64) -> bool {
    let feasible = super::FEASIBLE_RESIDUAL_RMS;
    at_frames > feasible || (between > feasible && between > REFINE_RATIO * at_frames)
}

/// Whether a first pass that ended by its own test should relax its tracking
/// ([`super::TransformOptions::relaxations`]): its residual RMS at its frames is above
/// [`super::FEASIBLE_RESIDUAL_RMS`], or between them (`between`, when checked) without being
/// [`REFINE_RATIO`] times the figure at its frames (that is a motion faster than its frames:
/// refinement's matter, which tracking does not change).
#[must_use]
pub fn should_relax(at_frames: f64, between: Option<f64>) -> bool {
    let feasible = super::FEASIBLE_RESIDUAL_RMS;
    at_frames > feasible || between.is_some_and(|b| b > feasible && b <= REFINE_RATIO * at_frames)
}

/// A refined pass's problem and start: the finer problem on `reference` (its plan detected
/// at its own rate; `options` from [`refined`]) and the coarse `result` on its knots.
///
/// # Errors
/// As [`Problem::new`].
pub fn refined_problem(
    model: &Arc<Model>,
    world: &World,
    reference: &Motion,
    result: &Motion,
    options: SpacetimeOptions,
) -> Result<(Problem, nalgebra::DVector<f64>), SpacetimeError> {
    let problem = Problem::new(model.clone(), world.clone(), reference, options)?;
    // The refined options refit the reference at their own knots (no reuse of its knots), so
    // the refined result has the problem's control points.
    let x = problem.variables(&result.refined())?;
    Ok((problem, x))
}
