//! Static optimization: the per-frame problem ([`crate::frame`]) over every frame of a motion,
//! warm-started frame to frame, with measured loads applied or the ground reaction chosen.

use std::time::Instant;

use sinew_dynamics::Environment;
use sinew_model::Model;

use crate::contact_plan::{ContactSettings, plan_contacts_states};
use crate::frame::{BalanceMode, Contacts, FrameInput, FrameOptions, FrameProblem, FrameSolution, Request};
use crate::states::{MotionStates, StatesError, load_bodies, loads_at};

/// Static optimization over a motion: per-frame solutions and the time it took.
#[derive(Debug, Clone, PartialEq)]
pub struct SoRun {
    /// Frame times \[s\].
    pub time: Vec<f64>,
    /// Per-frame solutions.
    pub frames: Vec<FrameSolution>,
    /// Wall time of the solves (inverse dynamics, muscle kinematics, QPs) \[s\].
    pub seconds: f64,
}

/// Runs the per-frame problem over `states`; with `loads` the measured loads are applied and
/// no ground reaction is chosen, otherwise the contact points of the contact plan under
/// `options.thresholds` supply it ([`crate::contact_plan::plan_contacts_states`]: the height
/// and belt-relative speed tests with hysteresis and cleanup; the belt is the thresholds', so a
/// caller that wants `--treadmill auto` resolves it first and passes the resolved thresholds). `strength` holds one factor per muscle (`None`: full).
///
/// # Errors
/// A loads file that does not cover the frames or names unknown bodies, a strength vector of
/// the wrong length, or a frame with non-finite data.
pub fn static_optimization(
    model: &Model,
    states: &MotionStates,
    loads: Option<&sinew_io::ExternalLoads>,
    options: FrameOptions,
    strength: Option<&[f64]>,
) -> Result<SoRun, StatesError> {
    let bodies = match loads {
        Some(l) => load_bodies(model, l)?,
        None => Vec::new(),
    };
    let strength = strength.map_or_else(|| vec![1.0; model.nmuscles()], <[f64]>::to_vec);
    if strength.len() != model.nmuscles() {
        return Err(StatesError::InvalidArgument {
            what: "strength",
            message: format!("{} factors for {} muscles", strength.len(), model.nmuscles()),
        });
    }
    let t = &options.thresholds;
    if !(t.max_height.is_finite()
        && t.max_height >= 0.0
        && t.max_speed.is_finite()
        && t.max_speed >= 0.0
        && t.belt.iter().all(|b| b.is_finite()))
    {
        // NaN thresholds would silently turn every contact off.
        return Err(StatesError::InvalidArgument {
            what: "thresholds",
            message: format!(
                "contact thresholds must be finite and >= 0, got height {} m, speed {} m/s, belt {:?} m/s",
                t.max_height, t.max_speed, t.belt
            ),
        });
    }
    if !options.gravity.iter().all(|g| g.is_finite()) {
        return Err(StatesError::InvalidArgument {
            what: "gravity",
            message: format!("{:?} is not finite", options.gravity),
        });
    }
    let gravity = options.gravity;
    // The contact plan, for the frames without measured loads.
    let plan = if loads.is_some_and(|l| !l.forces().is_empty()) {
        None
    } else {
        let mut settings = ContactSettings::new(options.thresholds);
        settings.gravity = Some(gravity.into());
        Some(plan_contacts_states(model, states, &settings).plan)
    };
    let mut problem = FrameProblem::new(model, options);
    let mut frames = vec![FrameSolution::new(model); states.time.len()];
    let mut applied = Vec::new();
    let mut point_loads = Vec::with_capacity(bodies.len());
    let request = Request { gradient: false, balance: BalanceMode::Off };
    let start = Instant::now();
    let step = states.step();
    for (f, &t) in states.time.iter().enumerate() {
        loads_at(loads, &bodies, t, step, &mut applied, &mut point_loads)?;
        let input = FrameInput {
            q: &states.q[f],
            v: &states.v[f],
            a: &states.a[f],
            env: Environment { gravity, loads: &point_loads, bands: &[] },
            strength: &strength,
            contacts: match &plan {
                Some(p) if point_loads.is_empty() => Contacts::Plan(&p[f]),
                _ => Contacts::None,
            },
        };
        problem
            .solve(model, &input, request)
            .map_err(|e| StatesError::InvalidArgument { what: "frame state", message: format!("t = {t} s: {e}") })?;
        frames[f].clone_from(problem.solution());
    }
    Ok(SoRun { time: states.time.clone(), frames, seconds: start.elapsed().as_secs_f64() })
}
