//! The per-frame problem: at one state `(q, v, a)`, how much of the motion the muscles and the
//! ground can produce. Static optimization is a loop over it; the spacetime objective sums it
//! over the frames of a motion and differentiates it.
//!
//! Over all coordinates including the root's six:
//!
//! ```text
//! min  ‖τ_ext‖² + w_root ‖r_root‖² + ε Σ (fᵢ/(sᵢF0ᵢ))² + ε_c ‖λ‖²
//! s.t. τ_ID(q, v, a) = A(q) f + J_c(q)ᵀ E λ + [r_root; τ_ext],   f_min ≤ f ≤ f_max,   λ ≥ 0
//! ```
//!
//! `τ_ID` is the inverse dynamics (gravity in any direction, measured point loads, elastic
//! bands), `A` the moment-arm matrix (zero on the root rows), `f_min`/`f_max` the rigid-tendon
//! Hill capacity times the strength multipliers (by default the active part only: see
//! [`FrameOptions::passive_forces`]), `λ` the weights on the friction-cone edges `E` of the
//! contact points that may push (so the problem decides how the ground reaction splits between
//! the feet), `τ_ext` the torque the muscles cannot make and `r_root` the wrench the ground
//! cannot supply (the balance residual). With measured loads they enter `τ_ID` and `λ` drops
//! out. The QP is [`sinew_solver::qp::ActiveSetSolver`], warm-started from this workspace's
//! previous solve.
//!
//! One call runs the stages in order, each a method below: inverse dynamics (and its
//! derivatives when the gradient is wanted) → the paper's balance figures (root wrench, centre of
//! mass) → muscle columns (moment arms and capacities, reusing the dynamics' forward kinematics)
//! → contact columns → ZMP against the support polygon → the QP → the optimal value's
//! sensitivities (`sensitivity.rs`).

mod columns;
mod sensitivity;

use nalgebra::{DMatrix, DVector, Vector3};
use sinew_dynamics::contact::{ContactPointState, contact_states, point_jacobian};
use sinew_dynamics::muscle_derivatives::MuscleDerivativeData;
use sinew_dynamics::zmp::smooth_balance;
use sinew_dynamics::{
    ContactThresholds, DerivativeData, Environment, Force, FrictionCone, SupportPolygon, balance, momentum, rnea,
    rnea_derivatives,
};
use sinew_model::kinematics::body_point_in_world;
use sinew_model::{Model, muscle_capacity_posed};
use sinew_solver::qp::{ActiveSetSolver, BoxLsq, QpError, QpOptions, QpStatus};

use columns::{ContactColumns, fill_contact_columns, fill_muscle_columns};

/// Weights and settings of the per-frame problem.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameOptions {
    /// Effort weight ε on `Σ (f/(s F0))²`, `s` the strength multiplier (dimensionless
    /// activations at optimal length squared, in the units of
    /// `‖τ_ext‖²`, i.e. N²·m²). Default 1: small against reserve torques of 1 N·m, large enough
    /// to fix the redundant force distribution well.
    pub effort_weight: f64,
    /// Weight ε_c on `‖λ‖²` \[N⁻² in the units of the objective\]. Default 1e-6.
    pub contact_weight: f64,
    /// Weight `w_root` of the root residual rows. Default 1.
    pub root_weight: f64,
    /// Linearized friction cone of the contact points.
    pub cone: FrictionCone,
    /// Which contact points touch when they are detected from the state
    /// ([`Contacts::Detect`]).
    pub thresholds: ContactThresholds,
    /// Gravity in ground \[m/s²\] (static optimization; the spacetime problem passes its
    /// world's gravity in each [`FrameInput`]).
    pub gravity: Vector3<f64>,
    /// Include passive fiber force in the bounds (`f_min` = passive force, the paper's model)
    /// or not (`f_min = 0`, `f_max` = the active part only: OpenSim's Static Optimization
    /// convention). Default `false`: with a rigid tendon the fiber takes all of the
    /// musculotendon's stretch, and the exponential passive curve then produces forces no real
    /// muscle carries — in the subject01 walk at t = 1.441 s (knee flexed 59°) rectus femoris
    /// would be at 1.85 optimal fiber lengths with 6.2 kN of passive force, 263 N·m of knee
    /// extension torque that the other muscles must fight.
    pub passive_forces: bool,
    /// QP options.
    pub qp: QpOptions,
}

impl FrameOptions {
    /// Defaults for `model` (its gravity).
    #[must_use]
    pub fn new(model: &Model) -> Self {
        Self {
            effort_weight: 1.0,
            contact_weight: 1e-6,
            root_weight: 1.0,
            cone: FrictionCone::default(),
            thresholds: ContactThresholds::default(),
            gravity: model.gravity,
            passive_forces: false,
            qp: QpOptions::default(),
        }
    }
}

/// Which contact points may push at this frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contacts<'a> {
    /// Detected from the state: height and speed under [`FrameOptions::thresholds`].
    Detect,
    /// Given, one flag per contact point of the model (the spacetime problem's contact plan).
    Plan(&'a [bool]),
    /// Given per contact point as an [`Availability`]: on, off, or as available as the point
    /// is low (the spacetime problem's plan near its stance edges, so that heel strike and
    /// toe-off can move with the motion).
    Available(&'a [Availability]),
    /// None: measured loads supply the ground reaction.
    None,
}

/// Whether one contact point may push at a frame ([`Contacts::Available`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Availability {
    /// It may not push.
    Off,
    /// It may push any force in its friction cone.
    On,
    /// It may push as much as its height allows: each cone edge's weight is bounded by
    /// `α(y) ·` [`AVAILABLE_EDGE_FORCE`] body weights, with `α` a C¹ step from 1 at or below a
    /// third of [`FrameOptions::thresholds`]' `max_height` to 0 at or above it. The bound moves
    /// with the pose, and the value's gradient and Gauss–Newton curvature follow it.
    Height,
}

/// The bound on one cone edge's weight of a fully available point under
/// [`Availability::Height`], in body weights (never reached in stance: a foot's points have
/// 16 edges).
pub const AVAILABLE_EDGE_FORCE: f64 = 2.0;

/// `α(y)` of [`Availability::Height`] and its derivative `dα/dy` \[1/m\], for the height `y`
/// \[m\] and the contact threshold `max_height` \[m\] (a cubic smoothstep from 1 at
/// `max_height/3` to 0 at `max_height`).
#[must_use]
pub fn availability(y: f64, max_height: f64) -> (f64, f64) {
    let (y0, y1) = (max_height / 3.0, max_height);
    if y <= y0 {
        return (1.0, 0.0);
    }
    if y1.is_nan() || y1 <= y0 {
        // A zero (or invalid) threshold: a step at it.
        return (f64::from(u8::from(y <= y1)), 0.0);
    }
    if y >= y1 {
        return (0.0, 0.0);
    }
    let t = (y - y0) / (y1 - y0);
    (1.0 - t * t * (3.0 - 2.0 * t), -6.0 * t * (1.0 - t) / (y1 - y0))
}

/// How the paper's balance term takes part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BalanceMode {
    /// Not computed (static optimization).
    Off,
    /// ZMP, `τ₊` and centre of mass reported in [`FrameSolution::balance`]; the ground reaction
    /// is chosen by the problem.
    Report,
    /// The paper's objective: no ground reaction is chosen, and the smooth `s² = f_y² dist²` of
    /// the ZMP against the support polygon is the balance cost (with its gradient).
    Objective,
}

/// What one call computes besides the solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Request {
    /// The optimal value's gradient with respect to `q`, `v`, `a` ([`FrameProblem::gradient`]).
    pub gradient: bool,
    /// The balance figures.
    pub balance: BalanceMode,
}

/// The input of one frame.
#[derive(Debug, Clone, Copy)]
pub struct FrameInput<'a> {
    /// Coordinates \[rad, m\], `nq`.
    pub q: &'a [f64],
    /// Their speeds \[rad/s, m/s\], `nv`.
    pub v: &'a [f64],
    /// Their accelerations \[rad/s², m/s²\], `nv`.
    pub a: &'a [f64],
    /// Gravity, measured point loads and elastic bands of this frame.
    pub env: Environment<'a>,
    /// Strength factor per muscle on the active force (fatigue included), `nm`.
    pub strength: &'a [f64],
    /// Which contact points may push.
    pub contacts: Contacts<'a>,
}

/// The ground reaction the problem chose for one foot, in ground.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FootReaction {
    /// Total force \[N\].
    pub force: Vector3<f64>,
    /// Centre of pressure on the plane `y = 0` \[m\] (zero when the foot carries no weight).
    pub cop: Vector3<f64>,
    /// Free moment about the centre of pressure \[N·m\] (its vertical part is the twist).
    pub torque: Vector3<f64>,
}

/// The paper's balance figures of one frame (with [`BalanceMode::Report`] or
/// [`BalanceMode::Objective`]): the inverse-dynamics root wrench against the support polygon of
/// the contact points that may push.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BalanceFigures {
    /// Zero moment point on the ground \[m\] (`None`: the ground would have to pull).
    pub zmp: Option<Vector3<f64>>,
    /// `‖τ₊‖²` \[N²·m²\]: the moment the feet would need beyond the polygon.
    pub tau_plus_sq: f64,
    /// Centre of mass \[m\].
    pub com: Vector3<f64>,
    /// The smooth balance cost `s² = f_y² dist(ZMP, polygon)²` \[N²·m²\] under
    /// [`BalanceMode::Objective`] (0 otherwise).
    pub cost: f64,
}

/// The solution of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSolution {
    /// Muscle forces \[N\] (the active part unless passive forces are included), `nm`.
    pub forces: Vec<f64>,
    /// Generalized force of each of the model's actuators ([`Model::actuators`]) \[N·m or N\].
    pub actuators: Vec<f64>,
    /// Generalized force each locked coordinate's lock supplies, one per coordinate (zero on
    /// unlocked ones), and at a coupler's dependent coordinate its constraint force `λ` (the
    /// independent coordinate receives `−slope λ`) \[N·m or N\].
    pub locks: Vec<f64>,
    /// Activations `(f − f_min)/(f_max − f_min)` (0 where the two are equal), `nm`.
    pub activations: Vec<f64>,
    /// Residuals per coordinate, `nv`: `r_root` on the root coordinates, `τ_ext` elsewhere
    /// \[N·m or N\].
    pub residuals: Vec<f64>,
    /// Optimal value `V` of the QP (weighted residuals + effort).
    pub value: f64,
    /// `‖τ_ext‖² + ‖r_root‖²` (unweighted) \[N²·m², N²\].
    pub residual_sq: f64,
    /// `Σ wᵢ rᵢ²`: the residual part of `V`.
    pub weighted_residual_sq: f64,
    /// QP iterations (active-set changes).
    pub iterations: usize,
    /// Whether the QP proved optimality.
    pub optimal: bool,
    /// Chosen ground reaction per foot (index 0 right, 1 left; points named `*_r`, `*_l`).
    pub feet: [FootReaction; 2],
    /// Total ground reaction force chosen \[N\].
    pub grf: Vector3<f64>,
    /// Its moment about the ground origin \[N·m\].
    pub grf_moment: Vector3<f64>,
    /// Contact points in ground \[m\], one per contact point of the model.
    pub contact_points: Vec<Vector3<f64>>,
    /// Which contact points could push.
    pub touching: Vec<bool>,
    /// How available each contact point was: 1 where it could push freely, 0 where not, `α(y)`
    /// under [`Availability::Height`].
    pub availability: Vec<f64>,
    /// Balance figures (zero with [`BalanceMode::Off`]).
    pub balance: BalanceFigures,
}

impl FrameSolution {
    /// Zeroed solution for `model`.
    #[must_use]
    pub fn new(model: &Model) -> Self {
        let ncp = model.contact_points().len();
        Self {
            forces: vec![0.0; model.nmuscles()],
            actuators: vec![0.0; model.actuators().len()],
            locks: vec![0.0; model.nv()],
            activations: vec![0.0; model.nmuscles()],
            residuals: vec![0.0; model.nv()],
            value: 0.0,
            residual_sq: 0.0,
            weighted_residual_sq: 0.0,
            iterations: 0,
            optimal: false,
            feet: [FootReaction::default(); 2],
            grf: Vector3::zeros(),
            grf_moment: Vector3::zeros(),
            contact_points: vec![Vector3::zeros(); ncp],
            touching: vec![false; ncp],
            availability: vec![0.0; ncp],
            balance: BalanceFigures::default(),
        }
    }
}

/// Gradient of the frame's optimal value (plus what callers add to it) with respect to the
/// state, `nv` each.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameGradient {
    /// `∂/∂q`.
    pub dq: DVector<f64>,
    /// `∂/∂v`.
    pub dv: DVector<f64>,
    /// `∂/∂a`.
    pub da: DVector<f64>,
}

/// An owned copy of one frame's QP (see [`BoxLsq`] for the meaning of the fields).
#[derive(Debug, Clone, PartialEq)]
pub struct QpProblemData {
    /// `C = [A, J_cᵀ E]`, `nv × (nm + contact weights)`.
    pub c: DMatrix<f64>,
    /// Inverse-dynamics generalized forces.
    pub target: Vec<f64>,
    /// Row weights.
    pub weight: Vec<f64>,
    /// Effort and contact regularization.
    pub regularization: Vec<f64>,
    /// Lower bounds.
    pub lower: Vec<f64>,
    /// Upper bounds.
    pub upper: Vec<f64>,
}

impl QpProblemData {
    /// Zeroed problem of `nv` rows and `ncol` columns.
    fn zeros(nv: usize, ncol: usize) -> Self {
        Self {
            c: DMatrix::zeros(nv, ncol),
            target: vec![0.0; nv],
            weight: vec![0.0; nv],
            regularization: vec![0.0; ncol],
            lower: vec![0.0; ncol],
            upper: vec![0.0; ncol],
        }
    }

    /// The problem as the solver takes it.
    #[must_use]
    pub fn view(&self) -> BoxLsq<'_> {
        BoxLsq {
            c: &self.c,
            target: &self.target,
            weight: &self.weight,
            regularization: &self.regularization,
            lower: &self.lower,
            upper: &self.upper,
        }
    }
}

/// The per-frame problem's workspace (one per thread, or one per frame to keep warm starts
/// frame-local): dynamics and derivative scratch, the QP and its data, the results.
#[derive(Debug, Clone)]
pub struct FrameProblem {
    options: FrameOptions,
    deriv: DerivativeData,
    muscle: MuscleDerivativeData,
    solver: ActiveSetSolver,
    qp: QpProblemData,
    /// The QP's optimum `x* = [f; λ]`.
    x: Vec<f64>,
    /// `g = ∂V/∂τ = 2 W r`.
    g: DVector<f64>,
    /// Bound sensitivities folded per muscle into `∂V/∂L` and `∂V/∂L̇`.
    dl: DVector<f64>,
    ds: DVector<f64>,
    contact_d: DMatrix<f64>,
    tmp: DVector<f64>,
    contacts: Vec<ContactPointState>,
    foot_of_point: Vec<Option<usize>>,
    point_jac: DMatrix<f64>,
    polygon: SupportPolygon,
    /// The inverse-dynamics root wrench and the balance cost's gradient with respect to it.
    root: Force,
    root_grad: Force,
    solution: FrameSolution,
    gradient: FrameGradient,
    /// The QP's active set at the last solve.
    bounds: Vec<sinew_solver::qp::BoundState>,
    /// Per contact point under [`Availability::Height`]: `dα/dy` \[1/m\] and `∂V/∂α` (zero
    /// elsewhere).
    dalpha: Vec<f64>,
    dv_dalpha: Vec<f64>,
    /// The bound of one cone edge at `α = 1` \[N\] ([`AVAILABLE_EDGE_FORCE`] body weights).
    edge_force: f64,
    /// Gauss–Newton scratch and result (see [`FrameProblem::gauss_newton`]).
    gn: sensitivity::GaussNewton,
}

impl FrameProblem {
    /// A workspace for `model` with `options` (row weights and cone are fixed here).
    #[must_use]
    pub fn new(model: &Model, options: FrameOptions) -> Self {
        let (nv, nm) = (model.nv(), model.nmuscles());
        let ncp = model.contact_points().len();
        let base = nm + ncp * options.cone.edges.len();
        let ncol = base + actuator_columns(model).count();
        let mut qp = QpProblemData::zeros(nv, ncol);
        for (c, w) in qp.weight.iter_mut().enumerate() {
            *w = if model.is_root_coordinate(c) { options.root_weight } else { 1.0 };
        }
        // Actuator and lock columns do not depend on the state: written once.
        for (k, column) in actuator_columns(model).enumerate() {
            let j = base + k;
            qp.c[(column.coordinate, j)] = 1.0;
            if let Some((other, entry)) = column.coupled {
                qp.c[(other, j)] = entry;
            }
            qp.lower[j] = column.lower;
            qp.upper[j] = column.upper;
            qp.regularization[j] = column.cost * options.effort_weight;
        }
        let foot_of_point = model.contact_points().iter().map(|p| foot_of(&p.name)).collect();
        Self {
            deriv: DerivativeData::new(model),
            muscle: MuscleDerivativeData::new(model),
            solver: ActiveSetSolver::new(nv, ncol),
            qp,
            x: vec![0.0; ncol],
            g: DVector::zeros(nv),
            dl: DVector::zeros(nm),
            ds: DVector::zeros(nm),
            contact_d: DMatrix::zeros(nv, nv),
            tmp: DVector::zeros(nv),
            contacts: Vec::with_capacity(ncp),
            foot_of_point,
            point_jac: DMatrix::zeros(3 * ncp, nv),
            polygon: SupportPolygon::default(),
            root: Force::ZERO,
            root_grad: Force::ZERO,
            solution: FrameSolution::new(model),
            gradient: FrameGradient { dq: DVector::zeros(nv), dv: DVector::zeros(nv), da: DVector::zeros(nv) },
            bounds: vec![sinew_solver::qp::BoundState::Free; ncol],
            dalpha: vec![0.0; ncp],
            dv_dalpha: vec![0.0; ncp],
            edge_force: AVAILABLE_EDGE_FORCE * model.total_mass() * options.gravity.norm(),
            gn: sensitivity::GaussNewton::new(nv, ncol),
            options,
        }
    }

    /// The options.
    #[must_use]
    pub fn options(&self) -> &FrameOptions {
        &self.options
    }

    /// Solves the frame at `input` and, as `request` asks, computes the balance figures and the
    /// gradient of the optimal value. Results: [`FrameProblem::solution`] and
    /// [`FrameProblem::gradient`].
    ///
    /// # Errors
    /// [`QpError`] for non-finite input (a NaN state).
    ///
    /// # Panics
    /// On inputs of the wrong length for the model (a programming error).
    pub fn solve(&mut self, model: &Model, input: &FrameInput, request: Request) -> Result<(), QpError> {
        self.assemble(model, input, request);
        self.solve_assembled(model)?;
        if request.gradient {
            self.sensitivities(model, input, request.balance == BalanceMode::Objective);
        }
        Ok(())
    }

    /// Builds the frame's QP (inverse dynamics, balance figures, muscle and contact columns)
    /// without solving it; [`FrameProblem::snapshot`] copies it.
    ///
    /// # Panics
    /// On inputs of the wrong length for the model (a programming error).
    pub fn assemble(&mut self, model: &Model, input: &FrameInput, request: Request) {
        assert_eq!(input.strength.len(), model.nmuscles(), "strength has the wrong length");
        self.inverse_dynamics(model, input, request.gradient);
        if request.balance != BalanceMode::Off {
            self.root = self.deriv.dynamics.root_wrench(model);
            self.solution.balance.com = momentum(model, &self.deriv.dynamics, &input.env.gravity).com;
        }
        self.muscle_columns(model, input);
        self.contact_columns(model, input, request);
        if request.balance != BalanceMode::Off {
            self.support_balance(request.balance == BalanceMode::Objective);
        }
    }

    /// `τ_ID(q, v, a)` into the QP's target (with `∂τ/∂q`, `∂τ/∂v`, `M` for the gradient).
    fn inverse_dynamics(&mut self, model: &Model, input: &FrameInput, derivatives: bool) {
        if derivatives {
            rnea_derivatives(model, &mut self.deriv, input.q, input.v, input.a, &input.env);
        } else {
            rnea(model, &mut self.deriv.dynamics, input.q, input.v, input.a, &input.env);
        }
        self.qp.target.copy_from_slice(self.deriv.dynamics.tau.as_slice());
    }

    /// Moment arms, capacities (strength applied) and effort weights into the muscle columns, on
    /// the poses the inverse dynamics computed (forward kinematics runs once per frame).
    fn muscle_columns(&mut self, model: &Model, input: &FrameInput) {
        let kin = &mut self.deriv.dynamics.kin;
        muscle_capacity_posed(model, kin, input.q, input.v, Some(input.strength));
        let qp = &mut self.qp;
        fill_muscle_columns(
            model,
            kin,
            input.strength,
            &self.options,
            &mut qp.c,
            &mut qp.lower,
            &mut qp.upper,
            &mut qp.regularization,
        );
    }

    /// Contact points in ground, which may push, their Jacobians and the cone-edge columns.
    fn contact_columns(&mut self, model: &Model, input: &FrameInput, request: Request) {
        let kin = &self.deriv.dynamics.kin;
        let sol = &mut self.solution;
        let ncp = model.contact_points().len();
        match input.contacts {
            Contacts::Detect => {
                contact_states(model, kin, input.v, &self.options.thresholds, &mut self.contacts);
                for k in 0..ncp {
                    sol.contact_points[k] = self.contacts[k].position;
                    sol.touching[k] = self.contacts[k].touching;
                }
            }
            Contacts::Plan(plan) => {
                assert_eq!(plan.len(), ncp, "contact plan has the wrong length");
                for (k, cp) in model.contact_points().iter().enumerate() {
                    sol.contact_points[k] = body_point_in_world(kin, cp.body, &cp.location);
                    sol.touching[k] = plan[k];
                }
            }
            Contacts::Available(av) => {
                assert_eq!(av.len(), ncp, "contact availability has the wrong length");
                for (k, cp) in model.contact_points().iter().enumerate() {
                    sol.contact_points[k] = body_point_in_world(kin, cp.body, &cp.location);
                    sol.touching[k] = av[k] != Availability::Off;
                }
            }
            Contacts::None => {
                for (k, cp) in model.contact_points().iter().enumerate() {
                    sol.contact_points[k] = body_point_in_world(kin, cp.body, &cp.location);
                    sol.touching[k] = false;
                }
            }
        }
        // With the paper's ZMP term the ground reaction is not chosen by the problem.
        let push = request.balance != BalanceMode::Objective;
        let nm = model.nmuscles();
        let ne = self.options.cone.edges.len();
        for (k, cp) in model.contact_points().iter().enumerate() {
            let touching = sol.touching[k];
            // The gradient needs every point's Jacobian (the foot terms of the spacetime
            // objective); the columns only the touching ones'.
            if touching || request.gradient {
                point_jacobian(model, kin, cp.body, &sol.contact_points[k], &mut self.point_jac, 3 * k);
            }
            let qp = &mut self.qp;
            let cols = ContactColumns {
                c: &mut qp.c,
                lower: &mut qp.lower,
                upper: &mut qp.upper,
                reg: &mut qp.regularization,
            };
            fill_contact_columns(cols, &self.point_jac, 3 * k, nm + k * ne, &self.options, touching && push);
            // A point as available as it is low: its edges' bound follows its height.
            let height_bound =
                push && matches!(input.contacts, Contacts::Available(av) if av[k] == Availability::Height);
            self.dalpha[k] = 0.0;
            sol.availability[k] = f64::from(u8::from(sol.touching[k] && push));
            if height_bound {
                let (alpha, dalpha) = availability(sol.contact_points[k].y, self.options.thresholds.max_height);
                self.dalpha[k] = dalpha;
                sol.availability[k] = alpha;
                for e in 0..ne {
                    self.qp.upper[nm + k * ne + e] = alpha * self.edge_force;
                }
            }
        }
    }

    /// The paper's balance figures: ZMP of the root wrench against the polygon of the points
    /// that may push, `‖τ₊‖²`, and (for the objective) the smooth cost and its wrench gradient.
    fn support_balance(&mut self, objective: bool) {
        let sol = &mut self.solution;
        self.polygon.hull_mut(sol.contact_points.iter().zip(&sol.touching).filter(|(_, t)| **t).map(|(p, _)| *p));
        let b = balance(&self.root, &self.polygon);
        sol.balance.zmp = b.zmp;
        sol.balance.tau_plus_sq = b.tau_plus.norm_squared();
        let (cost, grad) = if objective { smooth_balance(&self.root, &self.polygon) } else { (0.0, Force::ZERO) };
        sol.balance.cost = cost;
        self.root_grad = grad;
    }

    /// Solves the QP last built by [`FrameProblem::assemble`] (warm-started from the previous
    /// solve) and writes [`FrameProblem::solution`].
    ///
    /// # Errors
    /// [`QpError`] for non-finite input (a NaN state).
    pub fn solve_assembled(&mut self, model: &Model) -> Result<(), QpError> {
        let nm = model.nmuscles();
        let ne = self.options.cone.edges.len();
        let qp = &self.qp;
        let problem = BoxLsq {
            c: &qp.c,
            target: &qp.target,
            weight: &qp.weight,
            regularization: &qp.regularization,
            lower: &qp.lower,
            upper: &qp.upper,
        };
        let sol = self.solver.solve(&problem, &self.options.qp)?;
        let out = &mut self.solution;
        // Value, residuals and the sensitivity to the target, g = ∂V/∂τ.
        out.value = sol.value;
        out.iterations = sol.iterations;
        out.optimal = sol.status == QpStatus::Optimal;
        out.residual_sq = sol.residual.norm_squared();
        out.weighted_residual_sq = sol.residual.iter().zip(&qp.weight).map(|(r, w)| w * r * r).sum();
        out.residuals.copy_from_slice(sol.residual.as_slice());
        self.x.copy_from_slice(sol.x);
        self.bounds.copy_from_slice(sol.bounds);
        for i in 0..model.nv() {
            self.g[i] = sol.dvalue_dtarget(i);
        }
        // Actuator and lock forces.
        let base = nm + model.contact_points().len() * ne;
        out.locks.fill(0.0);
        for (k, column) in actuator_columns(model).enumerate() {
            match column.actuator {
                Some(a) => out.actuators[a] = self.x[base + k],
                None => out.locks[column.coordinate] = self.x[base + k],
            }
        }
        // Muscle forces, activations, and the bound sensitivities per muscle.
        for m in 0..nm {
            let f = self.x[m];
            out.forces[m] = f;
            let span = qp.upper[m] - qp.lower[m];
            out.activations[m] = if span > 0.0 { ((f - qp.lower[m]) / span).clamp(0.0, 1.0) } else { 0.0 };
        }
        sensitivity::bound_sensitivities(
            &self.deriv.dynamics.kin,
            &self.options,
            &sol,
            nm,
            self.dl.as_mut_slice(),
            self.ds.as_mut_slice(),
        );
        // ∂V/∂α of the points whose availability follows their height: each edge's bound is
        // α·F, and only raising a bound lowers V (a point at α = 0 has both bounds 0).
        for k in 0..model.contact_points().len() {
            self.dv_dalpha[k] = 0.0;
            if self.dalpha[k] == 0.0 {
                continue;
            }
            for e in 0..ne {
                let j = nm + k * ne + e;
                self.dv_dalpha[k] += match sol.bounds[j] {
                    sinew_solver::qp::BoundState::Upper => sol.gradient[j],
                    sinew_solver::qp::BoundState::Fixed => sol.gradient[j].min(0.0),
                    _ => 0.0,
                } * self.edge_force;
            }
        }
        // Ground reaction chosen: in total over the points that may push, and per foot with
        // its centre of pressure.
        out.grf = Vector3::zeros();
        out.grf_moment = Vector3::zeros();
        out.feet = [FootReaction::default(); 2];
        let mut foot_moment = [Vector3::zeros(); 2];
        for k in 0..model.contact_points().len() {
            let mut f = Vector3::zeros();
            for (e, edge) in self.options.cone.edges.iter().enumerate() {
                f += edge * self.x[nm + k * ne + e];
            }
            let p = out.contact_points[k];
            if out.touching[k] {
                out.grf += f;
                out.grf_moment += p.cross(&f);
            }
            if let Some(foot) = self.foot_of_point[k] {
                out.feet[foot].force += f;
                foot_moment[foot] += p.cross(&f);
            }
        }
        for (foot, m) in out.feet.iter_mut().zip(foot_moment) {
            let fy = foot.force.y;
            if fy > 1e-9 {
                foot.cop = Vector3::new(m.z / fy, 0.0, -m.x / fy);
                foot.torque = m - foot.cop.cross(&foot.force);
            }
        }
        Ok(())
    }

    /// The last solve's results.
    #[must_use]
    pub fn solution(&self) -> &FrameSolution {
        &self.solution
    }

    /// The last solve's gradient (with [`Request::gradient`]).
    #[must_use]
    pub fn gradient(&self) -> &FrameGradient {
        &self.gradient
    }

    /// The gradient, for callers that add their own terms of the same state to it.
    pub fn gradient_mut(&mut self) -> &mut FrameGradient {
        &mut self.gradient
    }

    /// The solution, the contact points' Jacobians and the gradient to add to, at once.
    pub fn parts_mut(&mut self) -> (&FrameSolution, &DMatrix<f64>, &mut FrameGradient) {
        (&self.solution, &self.point_jac, &mut self.gradient)
    }

    /// The contact points' Jacobians in ground, rows `3k..3k + 3` for point `k`, `nv` columns
    /// (every point's after a solve with the gradient, the touching ones' otherwise).
    #[must_use]
    pub fn point_jacobians(&self) -> &DMatrix<f64> {
        &self.point_jac
    }

    /// A copy of the QP last built (for benchmarks, tests and debugging).
    #[must_use]
    pub fn snapshot(&self) -> QpProblemData {
        self.qp.clone()
    }
}

/// One column of the per-frame problem beside the muscles and contacts: an actuator's, a locked
/// coordinate's lock, or a coupler's constraint force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorColumn {
    /// The coordinate it acts on (a coupler's: its dependent coordinate, entry 1).
    pub coordinate: usize,
    /// A coupler's second entry: its independent coordinate and `−slope` (the constraint
    /// `q_d − slope q_i = const` pushes both: the column is `e_d − slope e_i`).
    pub coupled: Option<(usize, f64)>,
    /// The actuator (`None`: a lock).
    pub actuator: Option<usize>,
    /// Bounds on its generalized force \[N·m or N\].
    pub lower: f64,
    /// Upper bound \[N·m or N\].
    pub upper: f64,
    /// Its effort per unit of [`FrameOptions::effort_weight`] and squared force: `1/F0²` for
    /// an actuator (its control squared, as a muscle's activation), 0 for a lock.
    pub cost: f64,
}

/// The columns the per-frame problem adds for the model's actuators (each drives its
/// coordinate with `u·F0`, `u` within its control bounds, at the effort `ε u²`), for its
/// locked coordinates (OpenSim's `locked`: the lock supplies whatever generalized force the
/// coordinate needs, free of cost, so a locked coordinate never leaves a residual) and for its
/// couplers (the constraint force `λ (e_d − slope e_i)`, unbounded and free: a dependent
/// coordinate is no degree of freedom), in that order.
pub fn actuator_columns(model: &Model) -> impl Iterator<Item = ActuatorColumn> + '_ {
    let actuators = model.actuators().iter().enumerate().map(|(a, act)| ActuatorColumn {
        coordinate: act.coordinate.0,
        coupled: None,
        actuator: Some(a),
        lower: act.control[0] * act.optimal_force,
        upper: act.control[1] * act.optimal_force,
        cost: 1.0 / (act.optimal_force * act.optimal_force),
    });
    let locks =
        model.coordinates().iter().enumerate().filter(|(c, co)| co.locked && !model.is_root_coordinate(*c)).map(
            |(c, _)| ActuatorColumn {
                coordinate: c,
                coupled: None,
                actuator: None,
                lower: f64::NEG_INFINITY,
                upper: f64::INFINITY,
                cost: 0.0,
            },
        );
    let couplers = model.couplers().iter().map(|k| ActuatorColumn {
        coordinate: k.dependent.0,
        coupled: Some((k.independent.0, -k.slope)),
        actuator: None,
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        cost: 0.0,
    });
    actuators.chain(locks).chain(couplers)
}

/// Which foot a contact point belongs to by its name (`*_r` right = 0, `*_l` left = 1).
#[must_use]
pub fn foot_of(name: &str) -> Option<usize> {
    if name.ends_with("_r") {
        Some(0)
    } else if name.ends_with("_l") {
        Some(1)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::availability;

    /// `α` is 1 below a third of the threshold, 0 above it, C¹ between, and its derivative is
    /// the central difference of its value.
    #[test]
    fn availability_is_a_c1_step() {
        let h = 0.06;
        assert_eq!(availability(0.0, h), (1.0, 0.0));
        assert_eq!(availability(0.02, h), (1.0, 0.0));
        assert_eq!(availability(0.07, h), (0.0, 0.0));
        assert_eq!(availability(0.01, 0.0).0, 0.0);
        assert_eq!(availability(0.0, 0.0).0, 1.0);
        for k in 1..40 {
            let y = 0.02 + 0.04 * f64::from(k) / 40.0;
            let (a, da) = availability(y, h);
            assert!((0.0..=1.0).contains(&a));
            let e = 1e-7;
            let fd = (availability(y + e, h).0 - availability(y - e, h).0) / (2.0 * e);
            assert!((fd - da).abs() < 1e-5 * (1.0 + da.abs()), "y {y}: {da} vs {fd}");
        }
        // Continuous slope at both ends.
        assert!(availability(0.020_001, h).1.abs() < 1e-2 && availability(0.059_999, h).1.abs() < 1e-2);
    }
}
