//! The spacetime problem: variables, reference samples, contact plan, per-frame workspaces.

use std::sync::{Arc, Mutex};

use nalgebra::{DMatrix, DVector};
use sinew_dynamics::ContactThresholds;
use sinew_model::Model;
use sinew_model::spec::MotionType;
use sinew_solver::motion::{FitOptions, Motion, fit};

use super::SpacetimeError;
use super::options::{SpacetimeOptions, World};
use super::scaling::diagonal_scaling;
use crate::frame::{Availability, FrameProblem};

/// The duration stays within `T₀ e^{±ρ}` (`T = T₀ exp(ρ tanh x_T)`), ρ = 0.5: from 0.61 to
/// 1.65 times the reference's.
pub(super) const DURATION_RANGE: f64 = 0.5;

/// One frame's state and its per-frame problem (kept across evaluations: the QP's warm start is
/// this frame's previous solve, so results do not depend on which thread ran the frame).
#[derive(Debug, Clone)]
pub(super) struct FrameSlot {
    /// State of this frame \[rad, m; /s; /s²\].
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    pub problem: FrameProblem,
    /// This frame's part of the Gauss–Newton normal equations (made on first use).
    pub normal: Option<Box<super::normal::SlotNormal>>,
}

/// A spacetime problem: model, world, reference, contact plan and per-frame workspaces.
pub struct Problem {
    pub(super) model: Arc<Model>,
    pub(super) world: World,
    pub(super) options: SpacetimeOptions,
    pub(super) n_control: usize,
    pub(super) duration0: f64,
    /// Fixed phases `σᵢ = i/(N−1)` of the frames.
    pub(super) phases: Vec<f64>,
    /// The reference's coordinates at the phases.
    pub(super) reference: Vec<Vec<f64>>,
    pub(super) plan: Vec<Vec<bool>>,
    /// Per frame and contact point: whether it may push (on, off, or as available as it is low
    /// near the plan's stance edges; see [`SpacetimeOptions::contact_edge`]).
    pub(super) availability: Vec<Vec<Availability>>,
    /// Per frame and contact point: planted and away from a stance edge (the plant and slide
    /// terms hold these).
    pub(super) planted: Vec<Vec<bool>>,
    /// Height of each planted contact point in the reference \[m\].
    pub(super) plant_height: Vec<Vec<f64>>,
    /// Range of each coordinate the limits term holds.
    pub(super) limits: Vec<[f64; 2]>,
    pub(super) is_root: Vec<bool>,
    /// The speeds the boundary term holds at the first and the last frame (the starting
    /// motion's) \[rad/s, m/s\], and which coordinates it holds (all but the root's
    /// translations: the body may speed up or slow down).
    pub(super) boundary_speed: [Vec<f64>; 2],
    pub(super) boundary_held: Vec<bool>,
    /// Which coordinates' mean deviation is priced at [`super::Weights::posture`] (all but
    /// the heading and coupled coordinates, whose mean follows their independent one's; none
    /// when it is `None`).
    pub(super) posture_free: Vec<bool>,
    pub(super) frames: Mutex<Vec<FrameSlot>>,
    pub(super) pool: Option<rayon::ThreadPool>,
    x0: DVector<f64>,
    scaling: DVector<f64>,
}

impl std::fmt::Debug for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Problem")
            .field("frames", &self.phases.len())
            .field("n_control", &self.n_control)
            .field("duration0", &self.duration0)
            .finish_non_exhaustive()
    }
}

/// The reference sampled at the problem's frames.
struct Samples {
    phases: Vec<f64>,
    times: Vec<f64>,
    q: Vec<Vec<f64>>,
    spans: usize,
}

impl Problem {
    /// Sets up the problem: `reference` is both the start and the motion to track; the
    /// contact plan is detected on it (`options.thresholds`).
    ///
    /// # Errors
    /// [`SpacetimeError`] for a model without contact points, a motion of another model, a
    /// motion too short for the spline at `options.spacing`, or options out of range.
    pub fn new(
        model: Arc<Model>,
        world: World,
        reference: &Motion,
        options: SpacetimeOptions,
    ) -> Result<Self, SpacetimeError> {
        Self::with_plan(model, world, reference, None, options)
    }

    /// As [`Problem::new`] with an explicit contact plan (`plan[frame][point]`), e.g. the
    /// first pass's, or `None` to detect it on `reference`.
    ///
    /// # Errors
    /// As [`Problem::new`]; a plan of the wrong shape.
    pub fn with_plan(
        model: Arc<Model>,
        world: World,
        reference: &Motion,
        plan: Option<Vec<Vec<bool>>>,
        options: SpacetimeOptions,
    ) -> Result<Self, SpacetimeError> {
        validate(&model, &world, reference, &options)?;
        // The objective must not step where a coordinate leaves a spline's knots (OpenSim's
        // linear extrapolation makes inverse dynamics jump there).
        let model = if model.has_smooth_spline_ends() { model } else { Arc::new(model.with_smooth_spline_ends()) };
        let samples = sample_reference(reference, &options)?;
        let start = starting_motion(reference, &samples, &options)?;
        let n_frames = samples.phases.len();
        let plan = match plan {
            Some(p) => {
                if p.len() != n_frames || p.iter().any(|f| f.len() != model.contact_points().len()) {
                    return Err(SpacetimeError::Motion(format!(
                        "contact plan has {} frames, the problem {n_frames}",
                        p.len()
                    )));
                }
                p
            }
            None => detect_plan(&model, reference, &samples.times, &options.thresholds),
        };
        let plant_height = planted_heights(&model, &samples.q);
        let edge = stance_edge_frames(&options, n_frames, reference.duration);
        let (availability, planted) = stance_edges(&plan, edge);
        let nq = model.nq();
        let so = options.frame_options(&world);
        // One workspace built, the others copied (its model tables are the same per frame).
        let template = FrameProblem::new(&model, so);
        let frames = (0..n_frames)
            .map(|_| FrameSlot {
                q: vec![0.0; nq],
                v: vec![0.0; nq],
                a: vec![0.0; nq],
                problem: template.clone(),
                normal: None,
            })
            .collect();
        let pool = if options.threads > 0 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(options.threads)
                    .build()
                    .map_err(|e| SpacetimeError::Motion(format!("thread pool: {e}")))?,
            )
        } else {
            None
        };
        let n_control = start.n_control();
        let mut x0 = DVector::zeros(n_control * nq + usize::from(options.optimize_duration));
        x0.rows_mut(0, n_control * nq).copy_from_slice(start.control.as_slice());
        let scaling = diagonal_scaling(&model, &world, &start, &samples.phases, &options);
        let boundary_speed = [0.0, start.duration].map(|t| {
            let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
            start.eval(t, &mut q, &mut v, &mut a);
            v
        });
        let boundary_held = (0..nq)
            .map(|c| !(model.is_root_coordinate(c) && model.coordinates()[c].motion_type == MotionType::Translational))
            .collect();
        let posture_free = (0..nq)
            .map(|c| {
                options.weights.posture.is_some()
                    && !is_heading(&model, c)
                    && !model.couplers().iter().any(|k| k.dependent.index() == c)
            })
            .collect();
        Ok(Self {
            boundary_speed,
            boundary_held,
            posture_free,
            limits: limits(&model),
            is_root: (0..nq).map(|c| model.is_root_coordinate(c)).collect(),
            model,
            world,
            options,
            n_control,
            duration0: reference.duration,
            phases: samples.phases,
            reference: samples.q,
            plan,
            availability,
            planted,
            plant_height,
            frames: Mutex::new(frames),
            pool,
            x0,
            scaling,
        })
    }

    /// The starting point (the reference refitted).
    #[must_use]
    pub fn start(&self) -> &DVector<f64> {
        &self.x0
    }

    /// The optimizer's variable scaling `s` (it works on `y = x / s`): a diagonal
    /// Gauss–Newton estimate (masses from the motion's middle frame, the foot terms, tracking).
    #[must_use]
    pub fn scaling(&self) -> &DVector<f64> {
        &self.scaling
    }

    /// Number of frames.
    #[must_use]
    pub fn n_frames(&self) -> usize {
        self.phases.len()
    }

    /// The model the objective evaluates: the one given, with its splines continued smoothly
    /// beyond their knots ([`Model::with_smooth_spline_ends`]).
    #[must_use]
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The world.
    #[must_use]
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Replaces the per-muscle strength factors (fatigue between repetitions).
    ///
    /// # Errors
    /// A vector of the wrong length or with a negative or non-finite factor.
    pub fn set_strength(&mut self, strength: &[f64]) -> Result<(), SpacetimeError> {
        if strength.len() != self.model.nmuscles() {
            return Err(SpacetimeError::Motion(format!(
                "{} strength factors for {} muscles",
                strength.len(),
                self.model.nmuscles()
            )));
        }
        if let Some(s) = strength.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
            return Err(SpacetimeError::Options { field: "strength", value: *s, expected: "finite factors >= 0" });
        }
        self.world.strength.copy_from_slice(strength);
        Ok(())
    }

    /// The reference's duration `T₀` \[s\] (integrals are time averages times `T₀`).
    #[must_use]
    pub fn duration0(&self) -> f64 {
        self.duration0
    }

    /// The contact plan (`plan[frame][point]`).
    #[must_use]
    pub fn plan(&self) -> &[Vec<bool>] {
        &self.plan
    }

    /// Plants each `(frame, point)` of `extra` (indices into [`Problem::plan`]): the stance it
    /// borders grows by that frame, and the point is held at the planted height of the stance
    /// frame beside it. Returns the plan as it was, for [`Problem::restore_stance`].
    pub fn extend_stance(&mut self, extra: &[(usize, usize)]) -> StanceBackup {
        let backup = StanceBackup { plan: self.plan.clone(), plant_height: self.plant_height.clone() };
        let nf = self.plan.len();
        for &(i, k) in extra {
            let beside = [i.wrapping_sub(1), i + 1].into_iter().find(|&j| j < nf && backup.plan[j][k]);
            if let Some(j) = beside {
                self.plant_height[i][k] = backup.plant_height[j][k];
            }
        }
        for &(i, k) in extra {
            self.plan[i][k] = true;
        }
        self.replan_availability();
        backup
    }

    /// Puts back the plan an [`Problem::extend_stance`] changed.
    pub fn restore_stance(&mut self, backup: StanceBackup) {
        self.plan = backup.plan;
        self.plant_height = backup.plant_height;
        self.replan_availability();
    }

    /// The availability and planted frames from the plan and the stance-edge option.
    fn replan_availability(&mut self) {
        let edge = stance_edge_frames(&self.options, self.plan.len(), self.duration0);
        (self.availability, self.planted) = stance_edges(&self.plan, edge);
    }

    /// The motion encoded by `x`.
    ///
    /// # Errors
    /// A non-finite `x`.
    pub fn motion(&self, x: &DVector<f64>) -> Result<Motion, SpacetimeError> {
        let nq = self.model.nq();
        let mut control = DMatrix::from_column_slice(self.n_control, nq, &x.as_slice()[..self.n_control * nq]);
        // A coupled coordinate's control points follow its independent one's (B-spline weights
        // sum to one, so the curve is the same affine function of the other curve); its own
        // variables are unused.
        for k in self.model.couplers() {
            let (d, i) = (k.dependent.index(), k.independent.index());
            for r in 0..self.n_control {
                control[(r, d)] = k.slope * control[(r, i)] + k.intercept;
            }
        }
        let duration = if self.options.optimize_duration {
            self.duration0 * (DURATION_RANGE * x[self.n_control * nq].tanh()).exp()
        } else {
            self.duration0
        };
        Ok(Motion::new(duration, control)?)
    }

    /// The variables of `motion` (same control-point count as this problem).
    ///
    /// # Errors
    /// A motion of another shape.
    pub fn variables(&self, motion: &Motion) -> Result<DVector<f64>, SpacetimeError> {
        let nq = self.model.nq();
        if motion.n_control() != self.n_control || motion.n_coordinates() != nq {
            return Err(SpacetimeError::Motion(format!(
                "{} × {} control points, the problem has {} × {nq}",
                motion.n_control(),
                motion.n_coordinates(),
                self.n_control
            )));
        }
        let mut x = self.x0.clone();
        x.rows_mut(0, self.n_control * nq).copy_from_slice(motion.control.as_slice());
        if self.options.optimize_duration {
            let r = ((motion.duration / self.duration0).ln() / DURATION_RANGE).clamp(-0.999_999, 0.999_999);
            x[self.n_control * nq] = r.atanh();
        }
        Ok(x)
    }
}

/// Options in range, a model with feet, a reference and a strength vector of its shape.
fn validate(
    model: &Model,
    world: &World,
    reference: &Motion,
    options: &SpacetimeOptions,
) -> Result<(), SpacetimeError> {
    use super::options::{MAX_CONTACT_THRESHOLD, MAX_FRAMES, MAX_ITERATIONS, MAX_MEMORY, MAX_SAMPLE_RATE, MIN_SPACING};
    let bad = |field, value, expected| Err(SpacetimeError::Options { field, value, expected });
    if !(options.sample_rate.is_finite() && options.sample_rate > 0.0 && options.sample_rate <= MAX_SAMPLE_RATE) {
        return bad("sample_rate", options.sample_rate, "a rate within (0, 1000] Hz");
    }
    if !(options.spacing.is_finite() && options.spacing >= MIN_SPACING) {
        return bad("spacing", options.spacing, "a finite spacing >= 0.001 s");
    }
    if !(options.contact_edge.is_finite() && (0.0..=10.0).contains(&options.contact_edge)) {
        return bad("contact_edge", options.contact_edge, "a finite half-width within [0, 10] s");
    }
    let frames = reference.duration * options.sample_rate;
    #[allow(clippy::cast_precision_loss)]
    if !(frames.is_finite() && frames <= MAX_FRAMES as f64) {
        return bad("sample_rate", options.sample_rate, "at most 200000 frames (duration × rate)");
    }
    let w = &options.weights;
    for (field, value) in [
        ("weights.tracking", w.tracking),
        ("weights.plant", w.plant),
        ("weights.slide", w.slide),
        ("weights.ground", w.ground),
        ("weights.limits", w.limits),
        ("weights.tempo", w.tempo),
        ("weights.boundary", w.boundary),
        ("weights.posture", w.posture.unwrap_or(0.0)),
        ("so.effort_weight", options.so.effort_weight),
        ("so.contact_weight", options.so.contact_weight),
        ("so.root_weight", options.so.root_weight),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return bad(field, value, "a finite weight >= 0");
        }
    }
    for (field, value) in [
        ("thresholds.max_height", options.thresholds.max_height),
        ("thresholds.max_speed", options.thresholds.max_speed),
        ("so.thresholds.max_height", options.so.thresholds.max_height),
        ("so.thresholds.max_speed", options.so.thresholds.max_speed),
    ] {
        if !(value.is_finite() && (0.0..=MAX_CONTACT_THRESHOLD).contains(&value)) {
            return bad(field, value, "a finite threshold within [0, 1000] (m or m/s)");
        }
    }
    let belt = options.thresholds.belt;
    if !belt.iter().all(|b| b.is_finite()) || belt.iter().map(|b| b * b).sum::<f64>().sqrt() > MAX_CONTACT_THRESHOLD {
        return bad("thresholds.belt", belt.iter().map(|b| b * b).sum::<f64>().sqrt(), "a finite belt velocity (m/s)");
    }
    #[allow(clippy::cast_precision_loss)]
    if options.max_iterations > MAX_ITERATIONS {
        return bad("max_iterations", options.max_iterations as f64, "at most 1000000 iterations");
    }
    #[allow(clippy::cast_precision_loss)]
    if !(1..=MAX_MEMORY).contains(&options.memory) {
        return bad("memory", options.memory as f64, "an L-BFGS memory within [1, 1000]");
    }
    for (field, value) in [
        ("gradient_tolerance", options.gradient_tolerance),
        ("cost_tolerance", options.cost_tolerance),
        ("decrement_tolerance", options.decrement_tolerance),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return bad(field, value, "a finite tolerance >= 0");
        }
    }
    if model.contact_points().is_empty() {
        return Err(SpacetimeError::NoContactPoints);
    }
    if reference.n_coordinates() != model.nq() {
        return Err(SpacetimeError::Motion(format!(
            "{} coordinates, the model has {}",
            reference.n_coordinates(),
            model.nq()
        )));
    }
    if world.strength.len() != model.nmuscles() {
        return Err(SpacetimeError::Motion(format!(
            "{} strength factors for {} muscles",
            world.strength.len(),
            model.nmuscles()
        )));
    }
    Ok(())
}

/// The frame count and spline spans of `options` on a reference of `duration` \[s\] (as
/// [`Problem::new`] samples it; a reference's own knots may replace the spans, see
/// [`SpacetimeOptions::reuse_reference_knots`]).
#[must_use]
#[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
pub(crate) fn layout(duration: f64, options: &SpacetimeOptions) -> (usize, usize) {
    ((duration * options.sample_rate).round() as usize + 1, (duration / options.spacing).round() as usize)
}

/// The frames' phases and times, the reference's coordinates there, and the spline spans.
fn sample_reference(reference: &Motion, options: &SpacetimeOptions) -> Result<Samples, SpacetimeError> {
    let t = reference.duration;
    let (n_frames, spans) = layout(t, options);
    if n_frames < 8 || spans < 2 {
        return Err(SpacetimeError::Motion(format!(
            "{t:.3} s is too short: {n_frames} frames at {} Hz and {spans} spline spans of {} s (need 8 frames and 2 spans)",
            options.sample_rate, options.spacing
        )));
    }
    #[allow(clippy::cast_precision_loss)]
    let phases: Vec<f64> = (0..n_frames).map(|i| i as f64 / (n_frames - 1) as f64).collect();
    let nq = reference.n_coordinates();
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let times: Vec<f64> = phases.iter().map(|p| p * t).collect();
    let mut samples = Vec::with_capacity(n_frames);
    for &ti in &times {
        reference.eval(ti, &mut q, &mut v, &mut a);
        samples.push(q.clone());
    }
    Ok(Samples { phases, times, q: samples, spans })
}

/// The start: the reference itself when its knots are about the requested spacing (a previous
/// pass's result), else refitted at the optimization's spacing.
fn starting_motion(
    reference: &Motion,
    samples: &Samples,
    options: &SpacetimeOptions,
) -> Result<Motion, SpacetimeError> {
    let t = reference.duration;
    #[allow(clippy::cast_precision_loss)]
    let ref_spacing = t / (reference.n_control() - 3) as f64;
    if options.reuse_reference_knots && (ref_spacing / options.spacing - 1.0).abs() < 0.25 {
        return Ok(reference.clone());
    }
    #[allow(clippy::cast_precision_loss)]
    let spacing = t / samples.spans as f64;
    Ok(fit(&samples.times, &samples.q, &FitOptions { spacing, smoothing: 1e-6 })?.0)
}

/// Height of every contact point in the reference per frame \[m\] (at least 0): where a
/// planted point must stay.
fn planted_heights(model: &Model, samples: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut kin = sinew_model::Data::new(model);
    samples
        .iter()
        .map(|s| {
            sinew_model::forward_kinematics(model, &mut kin, s);
            model
                .contact_points()
                .iter()
                .map(|cp| sinew_model::kinematics::body_point_in_world(&kin, cp.body, &cp.location).y.max(0.0))
                .collect()
        })
        .collect()
}

/// How far beyond a model's unclamped range the soft limit lies \[rad\]: 30°.
///
/// OpenSim enforces a coordinate's range only where the model clamps it; an unclamped range
/// (all 23 of gait2392's) is the range its authors fitted the model over, not an anatomical stop,
/// and real motion leaves it: the CMU front kick flexes the knee to 152° and the hip to 132°
/// (gait2392: 120° each). The soft limit there is the range widened by 30° on each side (0.1 m
/// for translations), which still stops a result that folds a joint through itself.
pub const UNCLAMPED_RANGE_MARGIN: f64 = std::f64::consts::PI / 6.0;
/// [`UNCLAMPED_RANGE_MARGIN`] for translational coordinates \[m\].
pub const UNCLAMPED_TRANSLATION_MARGIN: f64 = 0.1;

/// The range the limits term holds per coordinate. The root's coordinates have none: a heading,
/// a tilt of the whole body or its place in the room is no joint (gait2392's ±90° on
/// `pelvis_rotation` would turn a turning walk back). A clamped coordinate keeps its model range
/// (as OpenSim does); an unclamped one the range widened by [`UNCLAMPED_RANGE_MARGIN`] as an
/// anatomical soft limit. A locked coordinate is held at its default value (the range shrinks
/// to that point; its lock supplies its generalized force in the per-frame problem).
fn limits(model: &Model) -> Vec<[f64; 2]> {
    model
        .coordinates()
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let rotational = c.motion_type == MotionType::Rotational;
            let free = model.is_root_coordinate(i) || (!rotational && c.range[1] - c.range[0] >= 5.0);
            if c.locked && !model.is_root_coordinate(i) {
                [c.default_value, c.default_value]
            } else if free {
                [-1e9, 1e9]
            } else if c.clamped {
                c.range
            } else {
                let m = if rotational { UNCLAMPED_RANGE_MARGIN } else { UNCLAMPED_TRANSLATION_MARGIN };
                [c.range[0] - m, c.range[1] + m]
            }
        })
        .collect()
}

/// A plan as it was before [`Problem::extend_stance`].
#[derive(Debug, Clone)]
pub struct StanceBackup {
    plan: Vec<Vec<bool>>,
    plant_height: Vec<Vec<f64>>,
}

/// The stance edges' half-width in frames (none under the ZMP balance term).
fn stance_edge_frames(options: &SpacetimeOptions, n_frames: usize, duration: f64) -> usize {
    if options.balance == super::options::BalanceTerm::Zmp {
        0
    } else {
        #[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let frames = (options.contact_edge * (n_frames - 1) as f64 / duration).round() as usize;
        frames
    }
}

/// The availability of each point at each frame from the plan: on where planted, off where
/// not, and [`Availability::Height`] within `edge` frames of a change of the point's plan (both
/// sides), so that the stance can begin or end earlier or later with the motion; and which
/// frames are planted away from an edge.
fn stance_edges(plan: &[Vec<bool>], edge: usize) -> (Vec<Vec<Availability>>, Vec<Vec<bool>>) {
    let nf = plan.len();
    let np = plan.first().map_or(0, Vec::len);
    let mut availability = vec![vec![Availability::Off; np]; nf];
    let mut planted = vec![vec![false; np]; nf];
    for k in 0..np {
        for i in 0..nf {
            let near_change =
                edge > 0 && (i.saturating_sub(edge)..(i + edge + 1).min(nf)).any(|j| plan[j][k] != plan[i][k]);
            availability[i][k] = if near_change {
                Availability::Height
            } else if plan[i][k] {
                Availability::On
            } else {
                Availability::Off
            };
            planted[i][k] = plan[i][k] && !near_change;
        }
    }
    (availability, planted)
}

/// Whether coordinate `c` turns the root about the vertical (ground's `y`): the heading, whose
/// offset is never cheap (under tilted gravity a turned body would walk across the slope).
fn is_heading(model: &Model, c: usize) -> bool {
    let coordinate = &model.coordinates()[c];
    if !model.is_root_coordinate(c) || coordinate.motion_type != MotionType::Rotational {
        return false;
    }
    let joint = &model.joints()[coordinate.joint.0];
    joint.axes[..3].iter().any(|axis| match &axis.driver {
        sinew_model::model::AxisDriver::Coordinate { coordinate: id, .. } if id.index() == c => {
            (joint.parent_from_frame.rotation * axis.direction).y.abs() > 0.9
        }
        _ => false,
    })
}

/// Which contact points touch at each frame of `motion` (height and speed thresholds).
fn detect_plan(model: &Model, motion: &Motion, times: &[f64], thresholds: &ContactThresholds) -> Vec<Vec<bool>> {
    crate::contact_plan::plan_contacts(model, motion, times, &(*thresholds).into()).plan
}
