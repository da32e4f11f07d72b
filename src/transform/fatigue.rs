//! Fatigue between repetitions: per-muscle parameters and the integration of one repetition's
//! activations and the rest that follows.

use sinew_model::Model;
use sinew_model::fatigue::{FatigueState, PhParams, ThreeCompartmentParams, fatigue_step};

use super::conditions::Repetitions;
use crate::spacetime::FrameResults;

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

/// Integrates each muscle's fatigue state over one repetition (the activations the per-frame
/// problem chose at the frames of `frames`, `duration` seconds long), then the rest with zero
/// activation.
pub(super) fn integrate_repetition(
    fatigue: &mut [FatigueState],
    params: &[ThreeCompartmentParams],
    ph: &PhParams,
    reps: &Repetitions,
    frames: &FrameResults,
    duration: f64,
) {
    let nf = frames.time.len();
    #[allow(clippy::cast_precision_loss)]
    let dt = duration / (nf - 1) as f64;
    for (m, state) in fatigue.iter_mut().enumerate() {
        let mut s = *state;
        for f in 0..nf {
            s = fatigue_step(&s, &params[m], ph, reps.fatigability, frames.activations[f][m], dt);
        }
        if reps.rest > 0.0 {
            s = fatigue_step(&s, &params[m], ph, reps.fatigability, 0.0, reps.rest);
        }
        *state = s;
    }
}
