//! The spacetime optimization (Komura & Shinagawa, step 6): the nearest motion a body can
//! perform.
//!
//! Unknowns: the control points of every coordinate's uniform cubic B-spline and (optionally)
//! the duration `T`, as `x = [P (column-major, n_control × nq); ln(T/T₀)]`. The motion is
//! sampled at `N` frames at fixed phases `σᵢ = i/(N−1)`, `tᵢ = σᵢ T`, and integrals use the
//! trapezoid rule on the *reference's* step, `hᵢ = cᵢ T₀/(N−1)`: each integral is the time
//! average times `T₀` (equal to the integral at `T = T₀`), so a shorter motion is not
//! rewarded merely for being shorter (with `hᵢ ∝ T` the optimizer shrinks `T` whenever the
//! integrand is dominated by static loads, e.g. tilted gravity). The objective is
//!
//! ```text
//! total = J + effort + tracking + plant + slide + ground + limits + tempo
//! J + effort = Σᵢ hᵢ V(qᵢ, q̇ᵢ, q̈ᵢ)         per-frame problem: ‖τ_ext‖² + ‖r_root‖² (= J)
//!                                        + ε Σ (f/F0)² + ε_c ‖λ‖² (= effort)
//! tracking   = w_t Σᵢ hᵢ ‖qᵢ − q_ref(σᵢ)‖²                      keep the motion's identity
//! plant      = w_p Σᵢ hᵢ Σ_{k planted at i} (y_k − y_k,ref)²      stance foot does not sink
//! slide      = w_s Σᵢ hᵢ Σ_{k planted at i, i+1} ‖Δ(x, z)_k / Δt‖²  nor slide (Δt = T/(N−1))
//! ground     = w_g Σᵢ hᵢ Σ_k min(0, y_k)²                         nothing below the ground
//! limits     = w_l Σᵢ hᵢ Σ_c dist(q_c, range_c)²                   joint ranges
//! tempo      = w_T ln²(T/T₀)                                       the duration
//! ```
//!
//! `J` is the paper's `∫ ‖τ_ext‖² + ‖s‖² dt` with `s = r_root`, the wrench the ground cannot
//! supply (see `../shared/docs/method.md`); the paper's own `s = τ₊` (ZMP against the support
//! polygon) is the option [`BalanceTerm::Zmp`], and the ZMP and `τ₊` are reported per frame
//! either way ([`FrameResults`]). The gradient is
//! exact (the per-frame chain is documented in `src/spacetime/frame.rs`); frames are evaluated
//! in parallel with one workspace per frame and summed in frame order, so results do not depend
//! on the thread count. L-BFGS (argmin, Moré–Thuente line search) minimizes the total.

mod frame;

/// The duration stays within `T₀ e^{±ρ}` (`T = T₀ exp(ρ tanh x_T)`), ρ = 0.5: from 0.61 to
/// 1.65 times the reference's.
const DURATION_RANGE: f64 = 0.5;

use std::sync::{Arc, Mutex};
use std::time::Instant;

use argmin::core::{CostFunction, Executor, Gradient, KV, State, observers::Observe, observers::ObserverMode};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use nalgebra::{DMatrix, DVector, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sinew_dynamics::{Band, ContactThresholds};
use sinew_model::Model;
use sinew_model::spec::MotionType;
use sinew_solver::motion::{FitOptions, Motion, SplineError, fit};

use crate::static_opt::SoOptions;
pub(crate) use frame::{ContactColumns, fill_contact_columns, fill_muscle_columns};
use frame::{FrameWork, FrameWorld};

/// Weights of the terms that keep the motion (all integrands, per second).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Weights {
    /// Tracking `w_t` \[N²·m² per rad² or m²\]: deviation from the reference pose.
    pub tracking: f64,
    /// Planted height `w_p` \[N²·m² per m²\].
    pub plant: f64,
    /// No slide `w_s` \[N²·m² per (m/s)²\].
    pub slide: f64,
    /// Below ground `w_g` \[N²·m² per m²\].
    pub ground: f64,
    /// Joint ranges `w_l` \[N²·m² per rad² or m²\].
    pub limits: f64,
    /// Tempo `w_T` \[N²·m²·s\]: `w_T ln²(T/T_ref)` keeps the duration near the reference's.
    pub tempo: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Self { tracking: 2.0e3, plant: 1.0e6, slide: 1.0e4, ground: 1.0e6, limits: 1.0e5, tempo: 1.0e4 }
    }
}

/// The balance part `s` of `J`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BalanceTerm {
    /// `s = r_root`, the wrench the planned contacts cannot supply (the per-frame problem
    /// chooses the ground reaction inside friction cones). Default.
    #[default]
    RootResidual,
    /// The paper's: `s = τ₊`, the moment the feet would need for the ZMP of the
    /// inverse-dynamics root wrench to lie in the support polygon (smooth form
    /// `f_y² dist²`); the per-frame problem then chooses no ground reaction and its root rows
    /// are left out (weight 1e-9), so the stance leg's torques are those of a body without
    /// ground forces, as in the paper.
    Zmp,
}

/// Root-row weight of the per-frame problem under [`BalanceTerm::Zmp`] (the rows must stay
/// in the problem, with a positive weight).
const ZMP_ROOT_WEIGHT: f64 = 1e-9;

/// Settings of one optimization.
#[derive(Debug, Clone, PartialEq)]
pub struct SpacetimeOptions {
    /// Which balance term `J` uses. Default [`BalanceTerm::RootResidual`].
    pub balance: BalanceTerm,
    /// Frames per second of the objective's samples \[Hz\]. Default 100.
    pub sample_rate: f64,
    /// Control-point spacing of the optimized splines \[s\]. Default 0.05.
    pub spacing: f64,
    /// Term weights.
    pub weights: Weights,
    /// The per-frame problem's weights and cone (its `gravity` is replaced by the world's).
    pub so: SoOptions,
    /// Which contact points count as touching in the contact plan (detected on the reference).
    pub thresholds: ContactThresholds,
    /// Optimize the duration `T` too. Default true.
    pub optimize_duration: bool,
    /// L-BFGS iteration limit. Default 200.
    pub max_iterations: usize,
    /// Stop when `‖∇‖ / ‖∇₀‖` falls below this (relative to the start). Default 1e-5.
    pub gradient_tolerance: f64,
    /// Stop when an iteration changes the total by less than this fraction of the start's
    /// total. Default 1e-12.
    pub cost_tolerance: f64,
    /// L-BFGS memory. Default 20.
    pub memory: usize,
    /// Worker threads (0: rayon's default pool).
    pub threads: usize,
}

impl SpacetimeOptions {
    /// The per-frame problem's options in `world` (its gravity; the root rows' weight under
    /// the ZMP term).
    fn frame_options(&self, world: &World) -> SoOptions {
        let mut so = self.so.clone();
        so.gravity = world.gravity;
        if self.balance == BalanceTerm::Zmp {
            so.root_weight = ZMP_ROOT_WEIGHT;
        }
        so
    }

    /// Defaults for `model`.
    #[must_use]
    pub fn new(model: &Model) -> Self {
        Self {
            balance: BalanceTerm::RootResidual,
            sample_rate: 100.0,
            spacing: 0.05,
            weights: Weights::default(),
            so: SoOptions::new(model),
            thresholds: ContactThresholds::default(),
            optimize_duration: true,
            max_iterations: 200,
            gradient_tolerance: 1e-5,
            cost_tolerance: 1e-12,
            memory: 20,
            threads: 0,
        }
    }
}

/// The world a motion is optimized for.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// Gravity in ground \[m/s²\].
    pub gravity: Vector3<f64>,
    /// Elastic bands.
    pub bands: Vec<Band>,
    /// Per-muscle strength factors on the active force (fatigue included), `nm`.
    pub strength: Vec<f64>,
}

impl World {
    /// The model's gravity, no bands, full strength.
    #[must_use]
    pub fn default_for(model: &Model) -> Self {
        Self { gravity: model.gravity, bands: Vec::new(), strength: vec![1.0; model.nmuscles()] }
    }
}

/// The objective's terms (see the module docs) \[N²·m²·s\].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Terms {
    /// The paper's `J = ∫ ‖τ_ext‖² + ‖s‖² dt`.
    pub j: f64,
    /// Its joint part `∫ ‖τ_ext‖² dt`.
    pub j_joints: f64,
    /// Its balance part `∫ ‖s‖² dt` (`s = r_root`, or `τ₊` under [`BalanceTerm::Zmp`]).
    pub j_balance: f64,
    /// The per-frame problem's effort and contact regularization (and, under
    /// [`BalanceTerm::Zmp`], its nearly weightless root rows).
    pub effort: f64,
    /// Tracking.
    pub tracking: f64,
    /// Planted feet: height.
    pub plant: f64,
    /// Planted feet: slide.
    pub slide: f64,
    /// Below ground.
    pub ground: f64,
    /// Joint ranges.
    pub limits: f64,
    /// Tempo (duration change).
    pub tempo: f64,
    /// The sum.
    pub total: f64,
}

/// Why a problem could not be set up or evaluated.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SpacetimeError {
    /// The model has no contact points: no ground reaction, no balance.
    #[error("model has no contact points: the per-frame problem needs feet (add gait2392 foot contacts)")]
    NoContactPoints,
    /// The motion does not fit the model or is too short for the spline.
    #[error("motion: {0}")]
    Motion(String),
    /// A spline error.
    #[error("spline: {0}")]
    Spline(#[from] SplineError),
    /// Non-finite values reached the per-frame problem (frame index, message).
    #[error("frame {frame}: {message}")]
    Frame {
        /// Frame.
        frame: usize,
        /// What failed.
        message: String,
    },
    /// Options out of range.
    #[error("options: `{field}` = {value}: {expected}")]
    Options {
        /// The field.
        field: &'static str,
        /// The value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
}

/// The frames' results of one evaluation (for reports, fatigue and the viewer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameResults {
    /// Frame times \[s\].
    pub time: Vec<f64>,
    /// Coordinates per frame \[rad, m\].
    pub q: Vec<Vec<f64>>,
    /// Muscle activations per frame, `nm`.
    pub activations: Vec<Vec<f64>>,
    /// Muscle forces per frame \[N\].
    pub forces: Vec<Vec<f64>>,
    /// Residuals per frame (`r_root` on the root, `τ_ext` elsewhere) \[N·m or N\].
    pub residuals: Vec<Vec<f64>>,
    /// `‖τ_ext‖²` per frame \[N²·m²\].
    pub tau_ext_sq: Vec<f64>,
    /// The balance part of `J` per frame: `‖r_root‖²` \[N²·m² + N²\], or the paper's `s²`
    /// \[N²·m²\] under [`BalanceTerm::Zmp`].
    pub balance_sq: Vec<f64>,
    /// Total ground reaction per frame \[N\].
    pub grf: Vec<[f64; 3]>,
    /// Contact points per frame in ground \[m\].
    pub contact_points: Vec<Vec<[f64; 3]>>,
    /// Zero moment point of the inverse-dynamics root wrench per frame \[m\] (`None`: the
    /// ground would have to pull).
    pub zmp: Vec<Option<[f64; 3]>>,
    /// The paper's `‖τ₊‖²` per frame \[N²·m²\] (against the planned support polygon).
    pub tau_plus_sq: Vec<f64>,
    /// Centre of mass per frame \[m\].
    pub com: Vec<[f64; 3]>,
    /// The contact plan: which points may push, per frame.
    pub plan: Vec<Vec<bool>>,
}

/// A spacetime problem: model, world, reference, contact plan and per-frame workspaces.
pub struct Problem {
    model: Arc<Model>,
    world: World,
    options: SpacetimeOptions,
    n_control: usize,
    duration0: f64,
    phases: Vec<f64>,
    reference: Vec<Vec<f64>>,
    plan: Vec<Vec<bool>>,
    plant_height: Vec<Vec<f64>>,
    limits: Vec<[f64; 2]>,
    is_root: Vec<bool>,
    frames: Mutex<Vec<FrameWork>>,
    pool: Option<rayon::ThreadPool>,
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
        let bad = |field, value, expected| Err(SpacetimeError::Options { field, value, expected });
        if !(options.sample_rate.is_finite() && options.sample_rate > 0.0) {
            return bad("sample_rate", options.sample_rate, "a rate > 0 Hz");
        }
        if !(options.spacing.is_finite() && options.spacing > 0.0) {
            return bad("spacing", options.spacing, "a spacing > 0 s");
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
        let t = reference.duration;
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let n_frames = (t * options.sample_rate).round() as usize + 1;
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let spans = (t / options.spacing).round() as usize;
        if n_frames < 8 || spans < 2 {
            return Err(SpacetimeError::Motion(format!(
                "{t:.3} s is too short: {n_frames} frames at {} Hz and {spans} spline spans of {} s (need 8 frames and 2 spans)",
                options.sample_rate, options.spacing
            )));
        }
        #[allow(clippy::cast_precision_loss)]
        let phases: Vec<f64> = (0..n_frames).map(|i| i as f64 / (n_frames - 1) as f64).collect();
        let nq = model.nq();
        let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
        let mut samples = Vec::with_capacity(n_frames);
        let times: Vec<f64> = phases.iter().map(|p| p * t).collect();
        for &ti in &times {
            reference.eval(ti, &mut q, &mut v, &mut a);
            samples.push(q.clone());
        }
        // The start: the reference itself when its knots are about the requested spacing (a
        // previous pass's result), else refitted at the optimization's spacing.
        #[allow(clippy::cast_precision_loss)]
        let ref_spacing = t / (reference.n_control() - 3) as f64;
        let start = if (ref_spacing / options.spacing - 1.0).abs() < 0.25 {
            reference.clone()
        } else {
            #[allow(clippy::cast_precision_loss)]
            let spacing = t / spans as f64;
            fit(&times, &samples, &FitOptions { spacing, smoothing: 1e-6 })?.0
        };
        let n_control = start.n_control();
        // Contact plan and planted heights from the reference.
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
            None => detect_plan(&model, reference, &times, &options.thresholds),
        };
        let mut kin = sinew_model::Data::new(&model);
        let mut plant_height = Vec::with_capacity(n_frames);
        for s in &samples {
            sinew_model::forward_kinematics(&model, &mut kin, s);
            plant_height.push(
                model
                    .contact_points()
                    .iter()
                    .map(|cp| sinew_model::kinematics::body_point_in_world(&kin, cp.body, &cp.location).y.max(0.0))
                    .collect(),
            );
        }
        let limits = model
            .coordinates()
            .iter()
            .map(|c| {
                if c.motion_type == MotionType::Rotational || c.range[1] - c.range[0] < 5.0 {
                    c.range
                } else {
                    [-1e9, 1e9]
                }
            })
            .collect();
        let is_root = (0..nq).map(|c| model.is_root_coordinate(c)).collect();
        let so = options.frame_options(&world);
        let frames = (0..n_frames).map(|_| FrameWork::new(&model, &so)).collect();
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
        let mut x0 = DVector::zeros(n_control * nq + usize::from(options.optimize_duration));
        x0.rows_mut(0, n_control * nq).copy_from_slice(start.control.as_slice());
        let scaling = diagonal_scaling(&model, &world, &start, &phases, &options);
        Ok(Self {
            model,
            world,
            options,
            n_control,
            duration0: t,
            phases,
            reference: samples,
            plan,
            plant_height,
            limits,
            is_root,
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

    /// The model.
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

    /// The contact plan (`plan[frame][point]`).
    #[must_use]
    pub fn plan(&self) -> &[Vec<bool>] {
        &self.plan
    }

    /// The motion encoded by `x`.
    ///
    /// # Errors
    /// A non-finite `x`.
    pub fn motion(&self, x: &DVector<f64>) -> Result<Motion, SpacetimeError> {
        let nq = self.model.nq();
        let control = DMatrix::from_column_slice(self.n_control, nq, &x.as_slice()[..self.n_control * nq]);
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

    /// The objective's terms at `x` and, with `grad`, its gradient (written, not added).
    ///
    /// # Errors
    /// [`SpacetimeError::Frame`] when a frame's problem gets non-finite data.
    #[allow(clippy::too_many_lines)]
    pub fn evaluate(&self, x: &DVector<f64>, grad: Option<&mut DVector<f64>>) -> Result<Terms, SpacetimeError> {
        let motion = self.motion(x)?;
        let model = &*self.model;
        let (nq, nf) = (model.nq(), self.phases.len());
        let ncp = model.contact_points().len();
        let w = self.options.weights;
        let want_grad = grad.is_some();
        let t = motion.duration;
        #[allow(clippy::cast_precision_loss)]
        let dt = t / (nf - 1) as f64;
        let mut frames = self.frames.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let world =
            FrameWorld { gravity: self.world.gravity, bands: &self.world.bands, strength: &self.world.strength };
        let so = self.options.frame_options(&self.world);
        let zmp = self.options.balance == BalanceTerm::Zmp;
        // Per frame, in parallel: the state, the per-frame problem and the frame-local terms.
        let run = |(i, fw): (usize, &mut FrameWork)| -> Result<[f64; 7], SpacetimeError> {
            motion.eval(self.phases[i] * t, &mut fw.q, &mut fw.v, &mut fw.a);
            fw.evaluate(model, &so, &world, &self.plan[i], zmp, want_grad)
                .map_err(|e| SpacetimeError::Frame { frame: i, message: e.to_string() })?;
            let mut tau_sq = 0.0;
            let mut root_sq = 0.0;
            for c in 0..nq {
                let r2 = fw.residuals[c] * fw.residuals[c];
                if self.is_root[c] {
                    root_sq += r2;
                } else {
                    tau_sq += r2;
                }
            }
            let effort = fw.value - fw.weighted_residual_sq;
            // The balance part: ‖r_root‖² (in V), or the paper's s² (V's root rows then carry
            // the tiny weight, counted with them).
            let (balance, extra) =
                if zmp { (fw.balance_cost, fw.weighted_residual_sq - tau_sq) } else { (root_sq, 0.0) };
            // Tracking and limits.
            let (mut tracking, mut limits) = (0.0, 0.0);
            for c in 0..nq {
                let d = fw.q[c] - self.reference[i][c];
                tracking += w.tracking * d * d;
                let [lo, hi] = self.limits[c];
                let out = if fw.q[c] < lo {
                    fw.q[c] - lo
                } else if fw.q[c] > hi {
                    fw.q[c] - hi
                } else {
                    0.0
                };
                limits += w.limits * out * out;
                if want_grad {
                    fw.gq[c] += 2.0 * (w.tracking * d + w.limits * out);
                }
            }
            // Planted height and ground.
            let (mut plant, mut ground) = (0.0, 0.0);
            for k in 0..ncp {
                let y = fw.points[k].y;
                let mut dy = 0.0;
                if self.plan[i][k] {
                    let e = y - self.plant_height[i][k];
                    plant += w.plant * e * e;
                    dy += 2.0 * w.plant * e;
                }
                if y < 0.0 {
                    ground += w.ground * y * y;
                    dy += 2.0 * w.ground * y;
                }
                if want_grad && dy != 0.0 {
                    for c in 0..nq {
                        fw.gq[c] += dy * fw.point_jac[(3 * k + 1, c)];
                    }
                }
            }
            Ok([tau_sq, balance, effort + extra, tracking, limits, plant, ground])
        };
        let slice: &mut [FrameWork] = &mut frames;
        let parts: Vec<Result<[f64; 7], SpacetimeError>> = match &self.pool {
            Some(pool) => pool.install(|| slice.par_iter_mut().enumerate().map(run).collect()),
            None => slice.par_iter_mut().enumerate().map(run).collect(),
        };
        // Sums in frame order (deterministic).
        let mut terms = Terms::default();
        // Quadrature on the reference's time step: the integrals are time averages scaled to
        // the reference duration, so shortening the motion is not rewarded by itself.
        #[allow(clippy::cast_precision_loss)]
        let dq = self.duration0 / (nf - 1) as f64;
        let h = |i: usize| if i == 0 || i == nf - 1 { 0.5 * dq } else { dq };
        for (i, p) in parts.into_iter().enumerate() {
            let p = p?;
            let hi = h(i);
            terms.j_joints += hi * p[0];
            terms.j_balance += hi * p[1];
            terms.effort += hi * p[2];
            terms.tracking += hi * p[3];
            terms.limits += hi * p[4];
            terms.plant += hi * p[5];
            terms.ground += hi * p[6];
        }
        terms.j = terms.j_joints + terms.j_balance;
        // Slide: consecutive planted frames of a point, ‖Δ(x, z)/Δt‖² (Δt the actual step).
        let mut slide = 0.0;
        for i in 0..nf - 1 {
            for k in 0..ncp {
                if !(self.plan[i][k] && self.plan[i + 1][k]) {
                    continue;
                }
                let d = frames[i + 1].points[k] - frames[i].points[k];
                let s = w.slide * dq * (d.x * d.x + d.z * d.z) / (dt * dt);
                slide += s;
                if want_grad {
                    for (row, comp) in [(0, d.x), (2, d.z)] {
                        let coef = 2.0 * w.slide * dq * comp / (dt * dt);
                        for c in 0..nq {
                            let (hi, lo) =
                                (frames[i + 1].point_jac[(3 * k + row, c)], frames[i].point_jac[(3 * k + row, c)]);
                            // Stored as ∂/∂q per frame, divided by hᵢ below (folded back in).
                            frames[i + 1].gq[c] += coef * hi / h(i + 1);
                            frames[i].gq[c] -= coef * lo / h(i);
                        }
                    }
                }
            }
        }
        terms.slide = slide;
        let log_ratio = (t / self.duration0).ln();
        terms.tempo = w.tempo * log_ratio * log_ratio;
        terms.total = terms.j
            + terms.effort
            + terms.tracking
            + terms.limits
            + terms.plant
            + terms.ground
            + terms.slide
            + terms.tempo;
        if let Some(g) = grad {
            g.fill(0.0);
            let n = self.n_control;
            let mut dt_sum = 0.0;
            for (i, fw) in frames.iter().enumerate() {
                let hi = h(i);
                let sw = motion.weights(self.phases[i]);
                let gs = g.as_mut_slice();
                for c in 0..nq {
                    let (gq, gv, ga) = (hi * fw.gq[c], hi * fw.gv[c], hi * fw.ga[c]);
                    for j in 0..4 {
                        gs[c * n + sw.first + j] += sw.value[j] * gq + sw.velocity[j] * gv + sw.acceleration[j] * ga;
                    }
                    let (dv, da) = motion.duration_sensitivity(fw.v[c], fw.a[c]);
                    dt_sum += gv * dv + ga * da;
                }
            }
            if self.options.optimize_duration {
                // ∂/∂T: the velocities and accelerations at fixed phase, and the slide speeds
                // (∝ 1/T²); T = T₀ exp(ρ tanh x_T).
                let d_total_dt = -2.0 * slide / t + dt_sum + 2.0 * w.tempo * log_ratio / t;
                let th = x[n * nq].tanh();
                g[n * nq] = d_total_dt * t * DURATION_RANGE * (1.0 - th * th);
            }
        }
        Ok(terms)
    }

    /// Per-frame results at `x` (one evaluation without the gradient).
    ///
    /// # Errors
    /// As [`Problem::evaluate`].
    pub fn frame_results(&self, x: &DVector<f64>) -> Result<(Terms, FrameResults), SpacetimeError> {
        let terms = self.evaluate(x, None)?;
        let motion = self.motion(x)?;
        let frames = self.frames.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let mut out = FrameResults {
            time: self.phases.iter().map(|p| p * motion.duration).collect(),
            q: Vec::new(),
            activations: Vec::new(),
            forces: Vec::new(),
            residuals: Vec::new(),
            tau_ext_sq: Vec::new(),
            balance_sq: Vec::new(),
            grf: Vec::new(),
            contact_points: Vec::new(),
            zmp: Vec::new(),
            tau_plus_sq: Vec::new(),
            com: Vec::new(),
            plan: self.plan.clone(),
        };
        for fw in frames.iter() {
            out.q.push(fw.q.clone());
            out.activations.push(fw.activations.clone());
            out.forces.push(fw.forces.clone());
            out.residuals.push(fw.residuals.clone());
            let (mut t2, mut b2) = (0.0, 0.0);
            for (c, r) in fw.residuals.iter().enumerate() {
                if self.is_root[c] {
                    b2 += r * r;
                } else {
                    t2 += r * r;
                }
            }
            out.tau_ext_sq.push(t2);
            out.balance_sq.push(if self.options.balance == BalanceTerm::Zmp { fw.balance_cost } else { b2 });
            out.grf.push([fw.grf.x, fw.grf.y, fw.grf.z]);
            out.contact_points.push(fw.points.iter().map(|p| [p.x, p.y, p.z]).collect());
            out.zmp.push(fw.zmp.map(|p| [p.x, p.y, p.z]));
            out.tau_plus_sq.push(fw.tau_plus_sq);
            out.com.push([fw.com.x, fw.com.y, fw.com.z]);
        }
        Ok((terms, out))
    }
}

/// Diagonal preconditioning: for control point `k` of coordinate `c`, `1/√H` with the
/// Gauss–Newton estimate `H = Σᵢ 2hᵢ (M_cc² (∂q̈/∂P)² + (w_t + φ_c) (∂q/∂P)²)` (`φ_c` the foot
/// terms' curvature, half the contact points planted; `M_cc` the joint-space
/// mass at the motion's middle frame: inverse dynamics dominates the curvature of `J`, and the
/// masses differ by six orders between the pelvis and the toes); the duration's likewise from
/// `∂τ/∂T ≈ −2 M q̈ / T`.
fn diagonal_scaling(
    model: &Model,
    world: &World,
    start: &Motion,
    phases: &[f64],
    options: &SpacetimeOptions,
) -> DVector<f64> {
    let nq = model.nq();
    let n = start.n_control();
    let t = start.duration;
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    start.eval(0.5 * t, &mut q, &mut v, &mut a);
    let mut d = sinew_dynamics::DerivativeData::new(model);
    let env = sinew_dynamics::Environment { gravity: world.gravity, loads: &[], bands: &world.bands };
    let (_, _, m) = sinew_dynamics::rnea_derivatives(model, &mut d, &q, &v, &a, &env);
    let mass: Vec<f64> = (0..nq).map(|c| m[(c, c)].abs().max(1e-6)).collect();
    // The foot terms' curvature per coordinate: Σ over contact points of the weight times the
    // squared Jacobian entries (vertical for plant and ground, horizontal for slide, whose
    // finite difference over Δt doubles and divides by Δt²).
    let nf = phases.len();
    #[allow(clippy::cast_precision_loss)]
    let dt = t / (nf - 1) as f64;
    let kin = &d.dynamics.kin;
    let mut jac = DMatrix::zeros(3, nq);
    let mut foot = vec![0.0; nq];
    let w = &options.weights;
    for cp in model.contact_points() {
        let p = sinew_model::kinematics::body_point_in_world(kin, cp.body, &cp.location);
        sinew_dynamics::contact::point_jacobian(model, kin, cp.body, &p, &mut jac, 0);
        for c in 0..nq {
            foot[c] += 0.5 * (w.plant + w.ground) * jac[(1, c)] * jac[(1, c)]
                + 0.5 * 4.0 * w.slide / (dt * dt) * (jac[(0, c)] * jac[(0, c)] + jac[(2, c)] * jac[(2, c)]);
        }
    }
    let mut h = DVector::zeros(n * nq + usize::from(options.optimize_duration));
    let mut h_t = 0.0;
    for (i, &p) in phases.iter().enumerate() {
        let hi = if i == 0 || i == nf - 1 { 0.5 * dt } else { dt };
        let sw = start.weights(p);
        start.eval(p * t, &mut q, &mut v, &mut a);
        for c in 0..nq {
            for j in 0..4 {
                let acc = mass[c] * sw.acceleration[j];
                h[c * n + sw.first + j] += 2.0 * hi * (acc * acc + (w.tracking + foot[c]) * sw.value[j] * sw.value[j]);
            }
            let dtau = mass[c] * 2.0 * a[c] / t;
            h_t += 2.0 * hi * dtau * dtau;
        }
    }
    if options.optimize_duration {
        // dT/dx_T = ρ T at x_T = 0.
        let dtdx = DURATION_RANGE * t;
        h[n * nq] = h_t * dtdx * dtdx;
    }
    h.map(|x| 1.0 / x.max(1e-12).sqrt())
}

/// Which contact points touch at each frame of `motion` (height and speed thresholds).
fn detect_plan(model: &Model, motion: &Motion, times: &[f64], thresholds: &ContactThresholds) -> Vec<Vec<bool>> {
    let nq = model.nq();
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let mut kin = sinew_model::Data::new(model);
    let mut states = Vec::new();
    times
        .iter()
        .map(|&t| {
            motion.eval(t, &mut q, &mut v, &mut a);
            sinew_model::forward_kinematics(model, &mut kin, &q);
            sinew_dynamics::contact::contact_states(model, &kin, &v, thresholds, &mut states);
            states.iter().map(|s| s.touching).collect()
        })
        .collect()
}

/// One L-BFGS iterate, as the observer sees it.
#[derive(Debug, Clone)]
pub struct Iterate {
    /// Iteration (0 = the start).
    pub iteration: u64,
    /// The terms at the iterate.
    pub terms: Terms,
    /// `‖∇ total‖`.
    pub gradient_norm: f64,
    /// The motion at the iterate.
    pub motion: Arc<Motion>,
}

/// What an observer asks the optimizer to do next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Go on.
    Continue,
    /// Stop now and return the best iterate.
    Stop,
}

/// Receives every iterate; may stop the run (the viewer's Cancel, a progress bar).
pub trait Observer {
    /// Called at the start and after every iteration.
    fn observe(&mut self, iterate: &Iterate) -> Control;
}

impl<F: FnMut(&Iterate) -> Control> Observer for F {
    fn observe(&mut self, iterate: &Iterate) -> Control {
        self(iterate)
    }
}

/// How an optimization ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// A tolerance was met.
    Converged,
    /// The iteration limit was reached.
    MaxIterations,
    /// The observer stopped the run.
    Cancelled,
    /// The solver failed (line search, non-finite values); the best iterate is returned.
    Failed,
}

/// The result: the best iterate, the terms before and after, and how it ended.
#[derive(Debug, Clone)]
pub struct Solution {
    /// Best variables found.
    pub x: DVector<f64>,
    /// The motion they encode.
    pub motion: Motion,
    /// Terms at the start.
    pub before: Terms,
    /// Terms at the best iterate.
    pub after: Terms,
    /// L-BFGS iterations.
    pub iterations: u64,
    /// Objective evaluations (each with its gradient).
    pub evaluations: usize,
    /// How it ended.
    pub status: Status,
    /// The reason in words (argmin's termination reason or the error).
    pub reason: String,
    /// Wall time \[s\].
    pub seconds: f64,
    /// Every iterate's terms (index = iteration).
    pub history: Vec<Terms>,
}

/// State shared between the objective (which argmin owns) and the iteration observer
/// (which argmin requires to be `'static`): recent evaluations, the best point, the iterates
/// not yet shown to the user's observer.
struct Shared {
    recent: Vec<(DVector<f64>, Terms, DVector<f64>)>,
    best_x: DVector<f64>,
    best: Terms,
    evaluations: usize,
    error: Option<String>,
    history: Vec<Terms>,
    pending: Vec<(u64, DVector<f64>)>,
    stopped: bool,
}

type SharedRef = Arc<Mutex<Shared>>;

fn lock(s: &SharedRef) -> std::sync::MutexGuard<'_, Shared> {
    s.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

struct Objective<'p, 'o> {
    problem: &'p Problem,
    scale: f64,
    shared: SharedRef,
    observer: Mutex<&'o mut dyn Observer>,
}

impl Objective<'_, '_> {
    /// Shows pending iterates to the user's observer; `Err` if it asks to stop.
    fn flush(&self) -> Result<(), argmin::core::Error> {
        let pending = std::mem::take(&mut lock(&self.shared).pending);
        for (iteration, y) in pending {
            let x = self.to_x(&y);
            let (terms, gnorm) = {
                let sh = lock(&self.shared);
                match sh.recent.iter().rev().find(|r| r.0 == x) {
                    Some(r) => (r.1, r.2.norm()),
                    None => continue,
                }
            };
            lock(&self.shared).history.push(terms);
            let motion = Arc::new(self.problem.motion(&x).map_err(|e| argmin::core::Error::msg(e.to_string()))?);
            let it = Iterate { iteration, terms, gradient_norm: gnorm, motion };
            let mut obs = self.observer.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            if obs.observe(&it) == Control::Stop {
                lock(&self.shared).stopped = true;
                return Err(argmin::core::Error::msg("stopped by the observer"));
            }
        }
        Ok(())
    }

    /// `x = s ⊙ y`.
    fn to_x(&self, y: &DVector<f64>) -> DVector<f64> {
        y.component_mul(self.problem.scaling())
    }

    fn eval_y(&self, y: &DVector<f64>) -> Result<(f64, DVector<f64>), argmin::core::Error> {
        let (f, g) = self.eval(&self.to_x(y))?;
        Ok((f, g.component_mul(self.problem.scaling())))
    }

    fn eval(&self, x: &DVector<f64>) -> Result<(f64, DVector<f64>), argmin::core::Error> {
        self.flush()?;
        if let Some(r) = lock(&self.shared).recent.iter().rev().find(|r| r.0 == *x) {
            return Ok((r.1.total * self.scale, &r.2 * self.scale));
        }
        let mut g = DVector::zeros(x.len());
        let result = self.problem.evaluate(x, Some(&mut g));
        let mut sh = lock(&self.shared);
        match result {
            Ok(terms) if terms.total.is_finite() && g.iter().all(|v| v.is_finite()) => {
                sh.evaluations += 1;
                if terms.total < sh.best.total {
                    sh.best = terms;
                    sh.best_x.copy_from(x);
                }
                if sh.recent.len() >= 4 {
                    sh.recent.remove(0);
                }
                sh.recent.push((x.clone(), terms, g.clone()));
                Ok((terms.total * self.scale, g * self.scale))
            }
            Ok(terms) => {
                sh.error = Some(format!("non-finite objective or gradient (total {})", terms.total));
                Err(argmin::core::Error::msg("non-finite objective"))
            }
            Err(e) => {
                sh.error = Some(e.to_string());
                Err(argmin::core::Error::msg(e.to_string()))
            }
        }
    }
}

impl CostFunction for &Objective<'_, '_> {
    type Param = DVector<f64>;
    type Output = f64;
    fn cost(&self, y: &Self::Param) -> Result<f64, argmin::core::Error> {
        self.eval_y(y).map(|r| r.0)
    }
}

impl Gradient for &Objective<'_, '_> {
    type Param = DVector<f64>;
    type Gradient = DVector<f64>;
    fn gradient(&self, y: &Self::Param) -> Result<DVector<f64>, argmin::core::Error> {
        self.eval_y(y).map(|r| r.1)
    }
}

/// argmin's observer: queues every iterate for the objective to show to the user's observer.
struct Queue(SharedRef);

impl<I: State<Param = DVector<f64>, Float = f64>> Observe<I> for Queue {
    fn observe_iter(&mut self, state: &I, _kv: &KV) -> Result<(), argmin::core::Error> {
        if let Some(x) = state.get_param() {
            // argmin reports the iteration's index before counting it.
            lock(&self.0).pending.push((state.get_iter() + 1, x.clone()));
        }
        Ok(())
    }
}

/// Minimizes the problem's total from `x0` with L-BFGS; every iterate goes to `observer`.
/// Never fails: a run that cannot go on returns its best iterate with the reason.
///
/// # Errors
/// [`SpacetimeError`] only if the start itself cannot be evaluated.
pub fn optimize(problem: &Problem, x0: &DVector<f64>, observer: &mut dyn Observer) -> Result<Solution, SpacetimeError> {
    let start = Instant::now();
    let mut g0 = DVector::zeros(x0.len());
    let before = problem.evaluate(x0, Some(&mut g0))?;
    let first =
        Iterate { iteration: 0, terms: before, gradient_norm: g0.norm(), motion: Arc::new(problem.motion(x0)?) };
    if observer.observe(&first) == Control::Stop {
        return Ok(Solution {
            x: x0.clone(),
            motion: problem.motion(x0)?,
            before,
            after: before,
            iterations: 0,
            evaluations: 1,
            status: Status::Cancelled,
            reason: "stopped by the observer before the first iteration".into(),
            seconds: start.elapsed().as_secs_f64(),
            history: vec![before],
        });
    }
    let shared = Arc::new(Mutex::new(Shared {
        recent: vec![(x0.clone(), before, g0.clone())],
        best_x: x0.clone(),
        best: before,
        evaluations: 1,
        error: None,
        history: vec![before],
        pending: Vec::new(),
        stopped: false,
    }));
    let gy0 = g0.component_mul(problem.scaling());
    let scale = 1.0;
    let y0 = x0.component_div(problem.scaling());
    let objective = Objective { problem, scale, shared: shared.clone(), observer: Mutex::new(observer) };
    let o = &problem.options;
    let outcome = (|| -> Result<(String, bool), argmin::core::Error> {
        let linesearch = MoreThuenteLineSearch::new().with_c(1e-4, 0.9)?;
        let solver = LBFGS::new(linesearch, o.memory.max(1))
            .with_tolerance_grad(o.gradient_tolerance * gy0.norm())?
            .with_tolerance_cost(o.cost_tolerance * before.total.abs())?;
        let res = Executor::new(&objective, solver)
            .configure(|s| s.param(y0.clone()).max_iters(o.max_iterations as u64))
            .add_observer(Queue(shared.clone()), ObserverMode::Always)
            .run()?;
        let st = res.state();
        let reason = st.get_termination_reason().map_or_else(|| "unknown".to_string(), |r| r.text().to_string());
        let max_iters = st.get_termination_reason() == Some(&argmin::core::TerminationReason::MaxItersReached);
        Ok((reason, max_iters))
    })();
    // The last iterate(s) not shown yet.
    let _ = objective.flush();
    let sh = lock(&shared);
    let iterations = sh.history.len().saturating_sub(1) as u64;
    // An error raised inside the line search ends the run with a "line search terminated"
    // reason rather than an error: the flags say what happened.
    let (status, reason) = match outcome {
        _ if sh.stopped => (Status::Cancelled, "stopped by the observer".to_string()),
        _ if sh.error.is_some() => (Status::Failed, sh.error.clone().unwrap_or_default()),
        Ok((reason, true)) => (Status::MaxIterations, reason),
        Ok((reason, false)) if reason.starts_with("Line search terminated") => (Status::Failed, reason),
        Ok((reason, false)) => (Status::Converged, reason),
        Err(e) => (Status::Failed, e.to_string()),
    };
    Ok(Solution {
        motion: problem.motion(&sh.best_x)?,
        x: sh.best_x.clone(),
        before,
        after: sh.best,
        iterations,
        evaluations: sh.evaluations,
        status,
        reason,
        seconds: start.elapsed().as_secs_f64(),
        history: sh.history.clone(),
    })
}

/// Observer that never stops.
pub fn no_observer() -> impl Observer {
    |_: &Iterate| Control::Continue
}

/// The part `[t0, t1]` of `motion` \[s\] as a motion of its own (resampled at 200 Hz and
/// refitted with the same control-point density).
///
/// # Errors
/// A window outside the motion or too short for a spline.
pub fn crop(motion: &Motion, t0: f64, t1: f64) -> Result<Motion, SpacetimeError> {
    if !(t0.is_finite() && t1.is_finite() && t0 >= 0.0 && t1 > t0 && t1 <= motion.duration + 1e-9) {
        return Err(SpacetimeError::Motion(format!(
            "window [{t0}, {t1}] s is not inside the motion's [0, {}] s",
            motion.duration
        )));
    }
    let nq = motion.n_coordinates();
    #[allow(clippy::cast_precision_loss)]
    let spacing = motion.duration / (motion.n_control() - 3) as f64;
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = ((t1 - t0) * 200.0).round().max(8.0) as usize;
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let mut times = Vec::with_capacity(n + 1);
    let mut samples = Vec::with_capacity(n + 1);
    for k in 0..=n {
        #[allow(clippy::cast_precision_loss)]
        let t = t0 + (t1 - t0) * k as f64 / n as f64;
        motion.eval(t, &mut q, &mut v, &mut a);
        times.push(t - t0);
        samples.push(q.clone());
    }
    let (m, _) = fit(&times, &samples, &FitOptions { spacing, smoothing: 1e-6 })?;
    Ok(m)
}
