//! Stance edges re-planned from the residual ([`super::TransformOptions::stance_replans`], off by
//! default): the contact plan is detected on the capture and fixed for a pass, and where a
//! stance edge falls a frame early for the dynamics (a take-off, a landing) the residual peaks
//! there. After a pass, every contact point that is off in a frame beside one of its stance
//! frames, below [`REPLAN_HEIGHT`] in the result, in a frame whose residual is above
//! [`FEASIBLE_RESIDUAL_RMS`], is planted (holding the height of the stance it extends) and the
//! pass resumes from its result; repeated while `J` falls, at most the given number of times.
//! Measured in docs/validation.md (issue 13, "Session 8"): the CMU jump 6.12 → 2.49 N·m RMS.

use crate::spacetime::{FrameResults, Iterate, Observer, Problem, Solution, SpacetimeError, optimize};

use super::FEASIBLE_RESIDUAL_RMS;

/// Highest a contact point may be in the result for its stance to be extended to it \[m\].
pub const REPLAN_HEIGHT: f64 = 0.10;

/// The `(frame, point)` pairs to plant: off, beside a stance frame of the same point, low in
/// the result, in a frame with residual above the feasibility level.
fn candidates(plan: &[Vec<bool>], frames: &FrameResults) -> Vec<(usize, usize)> {
    let nf = plan.len();
    let mut extra = Vec::new();
    for i in 0..nf {
        let residual = (frames.tau_ext_sq[i] + frames.balance_sq[i]).sqrt();
        if residual <= FEASIBLE_RESIDUAL_RMS {
            continue;
        }
        for k in 0..plan[i].len() {
            let beside = (i > 0 && plan[i - 1][k]) || (i + 1 < nf && plan[i + 1][k]);
            if !plan[i][k] && beside && frames.contact_points[i][k][1] < REPLAN_HEIGHT {
                extra.push((i, k));
            }
        }
    }
    extra
}

/// Up to `rounds` re-plans after `first` (the pass's result, `frames` its per-frame results);
/// a round is kept only if its `J` is lower and it converged when the pass before had. Returns the pass's solution (iterations and
/// history over the rounds kept, evaluations and time over every round; the reason says what
/// was re-planned) and its frames; the problem keeps the plan of the last round kept.
///
/// # Errors
/// As [`optimize`] and [`Problem::frame_results`].
pub(super) fn replan_stance(
    problem: &mut Problem,
    first: Solution,
    frames: FrameResults,
    rounds: usize,
    observer: &mut dyn Observer,
) -> Result<(Solution, FrameResults), SpacetimeError> {
    let (mut best, mut best_frames) = (first, frames);
    let (mut iterations, mut evaluations, mut seconds) = (best.iterations, best.evaluations, best.seconds);
    let mut history = best.history.clone();
    let (mut kept, mut planted) = (0, 0);
    for _ in 0..rounds {
        if best.status == crate::spacetime::Status::Cancelled {
            break;
        }
        let extra = candidates(problem.plan(), &best_frames);
        if extra.is_empty() {
            break;
        }
        let backup = problem.extend_stance(&extra);
        // Iterations go on counting from the rounds before.
        let offset = iterations;
        let mut obs = |it: &Iterate| {
            let shifted = Iterate { iteration: it.iteration + offset, ..it.clone() };
            observer.observe(&shifted)
        };
        let next = optimize(problem, &best.x, &mut obs)?;
        evaluations += next.evaluations;
        seconds += next.seconds;
        // Kept only if J falls, and never trading a converged pass for one that is not.
        let converged = |s: &Solution| s.status == crate::spacetime::Status::Converged;
        let lower = next.after.j < best.after.j; // false for a NaN J too
        if !lower || (converged(&best) && !converged(&next)) {
            problem.restore_stance(backup);
            break;
        }
        // The iterations and history of the rounds kept (history[i] is iteration i's terms).
        iterations += next.iterations;
        history.extend(next.history.iter().skip(1).copied());
        kept += 1;
        planted += extra.len();
        best_frames = problem.frame_results(&next.x)?.1;
        best = Solution { before: best.before, ..next };
    }
    if kept > 0 {
        best.reason = format!("{}; stance re-planned {kept} times ({planted} point-frames planted)", best.reason);
    }
    Ok((Solution { iterations, evaluations, seconds, history, ..best }, best_frames))
}
