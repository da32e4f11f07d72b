//! A window of a longer motion, transformed without distorting its ends.
//!
//! A window `[t0, t1]` is a piece of a longer motion: the body arrives at `t0` moving and
//! leaves at `t1` moving. Optimized on its own, the window's first and last frames are free,
//! so the optimizer moves them wherever the objective is cheapest (uphill, the trunk leans
//! back at both ends and forward in the middle). [`transform_window`] optimizes the window
//! with [`WINDOW_PADDING`] of the motion on each side and returns only the inner part: the
//! padding takes the free ends, and the window's ends are held by the motion around them.

use serde::{Deserialize, Serialize};
use sinew_model::{Model, ModelSpec};
use sinew_solver::motion::Motion;

use super::report::ResidualSummary;
use super::signature::signature;
use super::{Conditions, Progress, TransformError, TransformOptions, Transformed, problem_options, transform};
use crate::spacetime::{Control, FrameResults, SpacetimeError};

/// Default padding on each side of a window \[s\]: 0.25 s.
///
/// The padding must be long enough for the free ends of the padded problem to settle before
/// the window starts: at least a few control-point spacings (the default spacing is 0.05 s, so
/// 0.25 s is five spans; a control point influences four spans, so a free end cannot reach
/// past about 0.2 s of spline), and about a quarter of a gait cycle (a walking stride takes
/// about 1 s), so that the padding covers a part of the motion's own phase on each side
/// instead of a single pose. Longer padding costs time in proportion (the padded window is
/// optimized whole) for little change inside the window.
pub const WINDOW_PADDING: f64 = 0.25;

/// Where a window's result came from (in [`super::TransformReport::window`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindowReport {
    /// The window `[t0, t1]` the result covers \[s, in the time of the motion given\].
    pub window: [f64; 2],
    /// The span optimized, the window with its padding \[s, same time\].
    pub padded: [f64; 2],
    /// The padding asked for on each side \[s\] (a side gets less where the motion ends).
    pub padding: f64,
}

/// The span `[a, b]` \[s\] optimized for `window` of a motion of `duration` with `padding` on
/// each side: `[t0 − padding, t1 + padding]` clipped to `[0, duration]`, each side's padding
/// rounded to whole frames of the window at `sample_rate` (so that frames of the padded
/// problem fall on the window's ends). A side without room is not padded: a motion's own
/// start and end are ends (nothing came before them).
///
/// # Errors
/// A window outside `[0, duration]` or empty, a padding that is negative or not finite, a
/// sample rate that is not positive.
pub fn padded_span(
    duration: f64,
    window: (f64, f64),
    padding: f64,
    sample_rate: f64,
) -> Result<(f64, f64), TransformError> {
    let (t0, t1) = window;
    if !(t0.is_finite() && t1.is_finite() && t0 >= 0.0 && t1 > t0 && t1 <= duration + 1e-9) {
        return Err(SpacetimeError::Motion(format!(
            "window [{t0}, {t1}] s is not inside the motion's [0, {duration}] s"
        ))
        .into());
    }
    if !(padding.is_finite() && padding >= 0.0) {
        return Err(
            SpacetimeError::Options { field: "padding", value: padding, expected: "a finite padding >= 0 s" }.into()
        );
    }
    if !(sample_rate.is_finite() && sample_rate > 0.0) {
        return Err(SpacetimeError::Options {
            field: "sample_rate",
            value: sample_rate,
            expected: "a finite rate > 0 Hz",
        }
        .into());
    }
    let t1 = t1.min(duration);
    // The window's own frame step: the padded problem's frames fall on its ends when each
    // side's padding is a whole number of them.
    let h = (t1 - t0) / ((t1 - t0) * sample_rate).round().max(1.0);
    let frames = |room: f64| (padding / h).round().min((room / h + 1e-6).floor()).max(0.0);
    let a = (t0 - frames(t0) * h).max(0.0);
    let b = (t1 + frames(duration - t1) * h).min(duration);
    Ok((a, b))
}

/// Transforms the window `[t0, t1]` \[s\] of `motion` (the whole clip, or any longer part
/// around the window) as [`transform`] does, optimizing it with `padding` \[s\] of the motion on
/// each side (see [`padded_span`]; [`WINDOW_PADDING`] by default, 0 for the window alone) and
/// returning only the window.
///
/// The padded span is cropped from `motion` and transformed whole; the result is cut back to
/// the window at equal phase (the optimized duration may differ from the reference's, so `t0`
/// and `t1` are mapped by the ratio of the durations):
/// - `motion` and `first_pass` are the window's part of each pass's motion, from 0 to about
///   `t1 − t0` times the tempo change;
/// - `frames` and `first_frames` hold the frames inside the window, their times shifted so
///   that the window starts at 0;
/// - the report records the window and padding ([`WindowReport`]); the input's signature is
///   the window's, and the first and last passes' `residual` and `signature` are recomputed on
///   the window's frames and motion, so the residual RMS (and feasibility) is that of the
///   part asked for. Each pass's `J` and terms (`before`, `after`, `j_history`), iterations
///   and status stay those of the whole padded problem that was optimized, as do the
///   figures of repetitions between the first and the last (their frames are not kept).
///
/// A side of the window without room in `motion` (a window starting at 0) is not padded: a
/// motion's own start is an end. With repetitions, each repetition's fatigue integrates the
/// padded span's activations.
///
/// ```no_run
/// use sinew::transform::{Conditions, Gravity, TransformOptions, WINDOW_PADDING, transform_window};
/// let base = sinew::gait2392();
/// let walk = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
/// let uphill = Conditions { gravity: Gravity::Tilt { degrees: 30.0 }, ..Default::default() };
/// let result = transform_window(
///     &walk.spec,
///     &walk.motion,
///     (0.4, 1.4),
///     WINDOW_PADDING,
///     &uphill,
///     &TransformOptions::default(),
///     &mut |_| sinew::spacetime::Control::Continue,
/// )
/// .unwrap();
/// println!("{:.2} s of motion", result.motion.duration); // about 1 s: the window
/// ```
///
/// # Errors
/// A window outside the motion, a bad padding (see [`padded_span`]); as [`transform`].
pub fn transform_window(
    base: &ModelSpec,
    motion: &Motion,
    window: (f64, f64),
    padding: f64,
    conditions: &Conditions,
    options: &TransformOptions,
    observer: &mut dyn FnMut(&Progress) -> Control,
) -> Result<Transformed, TransformError> {
    let duration = motion.duration;
    let (a, b) = padded_span(duration, window, padding, options.sample_rate)?;
    let (t0, t1) = (window.0, window.1.min(duration));
    let whole = a <= 1e-9 && b >= duration - 1e-9;
    let padded = if whole { motion.clone() } else { crop(motion, a, b)? };
    // Every pass's signature is the window's (the phases of the window in the padded span),
    // also when the motion given is already the padded span (`whole`, as `sinew transform`
    // cuts it).
    let mut inner = options.clone();
    inner.signature_phase = Some([((t0 - a) / (b - a)).clamp(0.0, 1.0), ((t1 - a) / (b - a)).clamp(0.0, 1.0)]);
    let mut result = transform(base, &padded, conditions, &inner, observer)?;
    result.report.window = Some(WindowReport { window: [t0, t1], padded: [a, b], padding });
    // The window's phases in the padded span (every pass keeps the reference's phases).
    let (p0, p1) = (((t0 - a) / (b - a)).clamp(0.0, 1.0), ((t1 - a) / (b - a)).clamp(0.0, 1.0));
    if p0 <= 1e-9 && p1 >= 1.0 - 1e-9 {
        // Nothing was padded: the result is the window.
        return Ok(result);
    }
    let input = crop(motion, t0, t1)?;
    result.first_pass = crop_phase(&result.first_pass, p0, p1)?;
    result.first_frames = inner_frames(&result.first_frames, p0, p1)?;
    result.motion = crop_phase(&result.motion, p0, p1)?;
    result.frames = inner_frames(&result.frames, p0, p1)?;
    let model0 = result.reference_model.clone();
    let opts = |model: &Model| problem_options(model, options, options.iterations);
    result.report.input = signature(&model0, &input, &opts(&model0))?;
    let passes = &mut result.report.passes;
    let first = passes.iter().position(|p| p.name == "first pass");
    if let Some(k) = first {
        passes[k].residual = inner_residual(&result.first_frames, &model0);
        passes[k].signature = signature(&model0, &result.first_pass, &opts(&model0))?;
    }
    let last = passes.len().checked_sub(1).filter(|&k| Some(k) != first);
    if let Some(k) = last {
        passes[k].residual = inner_residual(&result.frames, &result.model);
        passes[k].signature = signature(&result.model, &result.motion, &opts(&result.model))?;
    }
    Ok(result)
}

/// `[t0, t1]` of `motion` as a motion of its own.
fn crop(motion: &Motion, t0: f64, t1: f64) -> Result<Motion, TransformError> {
    crate::input::crop(motion, t0, t1.min(motion.duration))
        .map_err(|e| SpacetimeError::Motion(format!("cropping the window: {e}")).into())
}

/// The phases `[p0, p1]` of `motion`.
fn crop_phase(motion: &Motion, p0: f64, p1: f64) -> Result<Motion, TransformError> {
    crop(motion, p0 * motion.duration, p1 * motion.duration)
}

/// The frames with phases in `[p0, p1]` (their times over the frames' duration), times
/// shifted so that phase `p0` is at 0.
fn inner_frames(frames: &FrameResults, p0: f64, p1: f64) -> Result<FrameResults, TransformError> {
    let n = frames.time.len();
    let duration = frames.time.last().copied().unwrap_or(0.0);
    // Frames land on the window's ends up to rounding (see `padded_span`); one in a thousand
    // of a frame step either side is the same frame.
    #[allow(clippy::cast_precision_loss)]
    let tol = 1e-3 / (n.max(2) - 1) as f64;
    let idx: Vec<usize> = (0..n)
        .filter(|&i| {
            let p = if duration > 0.0 { frames.time[i] / duration } else { 0.0 };
            p >= p0 - tol && p <= p1 + tol
        })
        .collect();
    if idx.len() < 2 {
        return Err(SpacetimeError::Motion(format!(
            "the window holds {} of the {n} frames: too short for the sample rate",
            idx.len()
        ))
        .into());
    }
    let (start, end) = (p0 * duration, (p1 - p0) * duration);
    Ok(FrameResults {
        time: idx.iter().map(|&i| (frames.time[i] - start).clamp(0.0, end)).collect(),
        q: idx.iter().map(|&i| frames.q[i].clone()).collect(),
        activations: idx.iter().map(|&i| frames.activations[i].clone()).collect(),
        forces: idx.iter().map(|&i| frames.forces[i].clone()).collect(),
        actuators: idx.iter().filter_map(|&i| frames.actuators.get(i).cloned()).collect(),
        availability: idx.iter().filter_map(|&i| frames.availability.get(i).cloned()).collect(),
        residuals: idx.iter().map(|&i| frames.residuals[i].clone()).collect(),
        tau_ext_sq: idx.iter().map(|&i| frames.tau_ext_sq[i]).collect(),
        balance_sq: idx.iter().map(|&i| frames.balance_sq[i]).collect(),
        grf: idx.iter().map(|&i| frames.grf[i]).collect(),
        contact_points: idx.iter().map(|&i| frames.contact_points[i].clone()).collect(),
        zmp: idx.iter().map(|&i| frames.zmp[i]).collect(),
        tau_plus_sq: idx.iter().map(|&i| frames.tau_plus_sq[i]).collect(),
        com: idx.iter().map(|&i| frames.com[i]).collect(),
        plan: if frames.plan.len() == n {
            idx.iter().map(|&i| frames.plan[i].clone()).collect()
        } else {
            frames.plan.clone()
        },
    })
}

/// The residual summary of the window's frames: `J` of the window (the trapezoid rule over
/// the frames' times, as the objective integrates) over its duration.
fn inner_residual(frames: &FrameResults, model: &Model) -> ResidualSummary {
    let t = &frames.time;
    let f = |i: usize| frames.tau_ext_sq[i] + frames.balance_sq[i];
    let j: f64 = (1..t.len()).map(|i| 0.5 * (t[i] - t[i - 1]) * (f(i) + f(i - 1))).sum();
    let span = t.last().copied().unwrap_or(0.0) - t.first().copied().unwrap_or(0.0);
    ResidualSummary::of(frames, model, j, span.max(f64::MIN_POSITIVE))
}
