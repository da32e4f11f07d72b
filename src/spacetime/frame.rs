//! One frame of the spacetime objective: the per-frame problem at `(q, v, a)`, its optimal
//! value and the value's exact gradient with respect to `q`, `v` and `a`.
//!
//! With `τ = τ_ID(q, v, a)` (bands and tilted gravity included), `C = [A(q), J_c(q)ᵀ E]`,
//! bounds `l(q, v) ≤ x ≤ u(q, v)` and the optimum `x*`, `r* = τ − C x*`, the envelope theorem
//! gives (`g = 2 W r*`, `βⱼ` the bound sensitivities of [`QpSolution`]):
//!
//! ```text
//! dV = gᵀ dτ − gᵀ dC x* + Σⱼ βⱼ d(boundⱼ)
//!   gᵀ dτ        = gᵀ (∂τ/∂q dq + ∂τ/∂v dv + M da)              (rnea_derivatives)
//!   −gᵀ dA x*    = d/dq [Σₘ x*ₘ L̇ₘ(q, g)] · dq                  (A = −∂L/∂q)
//!   −gᵀ d(J_cᵀ f) = −gᵀ ∂(J_cᵀ f)/∂q dq, f = E λ*                 (add_contact_force_derivative)
//!   bounds of muscle m: functions of L(q) and L̇(q, v):
//!     ∂L/∂q = −A,  ∂L̇/∂v = −A,  ∂L̇/∂q = ∇_q L̇(q, v)             (add_muscle_speed_gradient)
//! ```
//!
//! Which contact points may push is fixed per frame by the caller (the contact plan), so the
//! problem's structure does not jump between evaluations.

use nalgebra::{DMatrix, DVector, Vector3};
use nalgebra::{Matrix6, Vector6};
use sinew_dynamics::Force;
use sinew_dynamics::contact::{add_contact_force_derivative, point_jacobian, same_joint_column_derivative};
use sinew_dynamics::muscle_derivatives::{MuscleDerivativeData, add_muscle_speed_gradient};
use sinew_dynamics::zmp::{smooth_balance, smooth_balance_polygon_gradient};
use sinew_dynamics::{Band, DerivativeData, Environment, SupportPolygon, balance, momentum, rnea_derivatives};
use sinew_model::kinematics::body_point_in_world;
use sinew_model::{Model, muscle_capacity};
use sinew_solver::qp::{ActiveSetSolver, BoundState, BoxLsq, QpError, QpStatus};

use crate::static_opt::SoOptions;

/// The world of one evaluation: gravity, bands and the per-muscle strength (fatigue included).
#[derive(Debug, Clone, Copy)]
pub(crate) struct FrameWorld<'a> {
    pub gravity: Vector3<f64>,
    pub bands: &'a [Band],
    pub strength: &'a [f64],
}

/// Per-frame workspace and results (one per frame, kept across evaluations: the QP's warm start
/// is this frame's previous solve, so results do not depend on which thread ran the frame).
#[derive(Debug, Clone)]
pub(crate) struct FrameWork {
    deriv: DerivativeData,
    muscle: MuscleDerivativeData,
    solver: ActiveSetSolver,
    c: DMatrix<f64>,
    target: Vec<f64>,
    weight: Vec<f64>,
    reg: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    x: Vec<f64>,
    /// `g = ∂V/∂τ = 2 W r`.
    g: DVector<f64>,
    contact_d: DMatrix<f64>,
    dl: DVector<f64>,
    ds: DVector<f64>,
    tmp: DVector<f64>,
    /// State of this frame \[rad, m; /s; /s²\].
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    /// Gradient of this frame's integrand with respect to `q`, `v`, `a`.
    pub gq: DVector<f64>,
    pub gv: DVector<f64>,
    pub ga: DVector<f64>,
    /// Contact points in ground \[m\] and their Jacobians (rows `3k..3k+3`).
    pub points: Vec<Vector3<f64>>,
    pub point_jac: DMatrix<f64>,
    /// The QP value `V` (residual + effort) and its residual part `‖τ_ext‖² + ‖r_root‖²`.
    pub value: f64,
    pub residual_sq: f64,
    /// `Σ wᵢ rᵢ²` (the residual part of `V`).
    pub weighted_residual_sq: f64,
    /// The paper's smooth balance cost `s² = f_y² dist(ZMP, polygon)²` \[N²·m²\] when the ZMP
    /// term is on (0 otherwise); its gradient is in `gq`, `gv`, `ga`.
    pub balance_cost: f64,
    /// Muscle forces \[N\] (active part unless passive forces are included) and activations.
    pub forces: Vec<f64>,
    pub activations: Vec<f64>,
    /// Residual per coordinate (`r_root` on the root, `τ_ext` elsewhere) \[N·m or N\].
    pub residuals: Vec<f64>,
    /// Total ground reaction force chosen \[N\] and its moment about the origin \[N·m\].
    pub grf: Vector3<f64>,
    pub grf_moment: Vector3<f64>,
    /// Whether the QP proved optimality.
    pub optimal: bool,
    /// The paper's balance figures from the inverse-dynamics root wrench and the support
    /// polygon of the planned contact points: ZMP on the ground \[m\] (if any), `‖τ₊‖²`
    /// \[N²·m²\] (reported, not optimized), centre of mass \[m\].
    pub zmp: Option<Vector3<f64>>,
    pub tau_plus_sq: f64,
    pub com: Vector3<f64>,
    polygon: SupportPolygon,
}

impl FrameWork {
    pub fn new(model: &Model, options: &SoOptions) -> Self {
        let (nv, nm) = (model.nv(), model.nmuscles());
        let ncp = model.contact_points().len();
        let ncol = nm + ncp * options.cone.edges.len();
        let weight = (0..nv).map(|c| if model.is_root_coordinate(c) { options.root_weight } else { 1.0 }).collect();
        Self {
            deriv: DerivativeData::new(model),
            muscle: MuscleDerivativeData::new(model),
            solver: ActiveSetSolver::new(nv, ncol),
            c: DMatrix::zeros(nv, ncol),
            target: vec![0.0; nv],
            weight,
            reg: vec![0.0; ncol],
            lower: vec![0.0; ncol],
            upper: vec![0.0; ncol],
            x: vec![0.0; ncol],
            g: DVector::zeros(nv),
            contact_d: DMatrix::zeros(nv, nv),
            dl: DVector::zeros(nm),
            ds: DVector::zeros(nm),
            tmp: DVector::zeros(nv),
            q: vec![0.0; nv],
            v: vec![0.0; nv],
            a: vec![0.0; nv],
            gq: DVector::zeros(nv),
            gv: DVector::zeros(nv),
            ga: DVector::zeros(nv),
            points: vec![Vector3::zeros(); ncp],
            point_jac: DMatrix::zeros(3 * ncp, nv),
            value: 0.0,
            residual_sq: 0.0,
            weighted_residual_sq: 0.0,
            balance_cost: 0.0,
            forces: vec![0.0; nm],
            activations: vec![0.0; nm],
            residuals: vec![0.0; nv],
            grf: Vector3::zeros(),
            grf_moment: Vector3::zeros(),
            optimal: false,
            zmp: None,
            tau_plus_sq: 0.0,
            com: Vector3::zeros(),
            polygon: SupportPolygon::default(),
        }
    }

    /// Solves the frame's problem at the stored `(q, v, a)` with the contact points marked in
    /// `touching`, and (with `gradient`) writes `∂V/∂q`, `∂V/∂v`, `∂V/∂a` into `gq`, `gv`, `ga`.
    /// Also fills the contact points' positions and Jacobians.
    pub fn evaluate(
        &mut self,
        model: &Model,
        options: &SoOptions,
        world: &FrameWorld,
        touching: &[bool],
        zmp_balance: bool,
        gradient: bool,
    ) -> Result<(), QpError> {
        let (nv, nm) = (model.nv(), model.nmuscles());
        let env = Environment { gravity: world.gravity, loads: &[], bands: world.bands };
        if gradient {
            rnea_derivatives(model, &mut self.deriv, &self.q, &self.v, &self.a, &env);
        } else {
            sinew_dynamics::rnea(model, &mut self.deriv.dynamics, &self.q, &self.v, &self.a, &env);
        }
        self.target.copy_from_slice(self.deriv.dynamics.tau.as_slice());
        let root = self.deriv.dynamics.root_wrench(model);
        self.com = momentum(model, &self.deriv.dynamics, &world.gravity).com;
        let kin = &mut self.deriv.dynamics.kin;
        muscle_capacity(model, kin, &self.q, &self.v, Some(world.strength));
        fill_muscle_columns(model, kin, options, &mut self.c, &mut self.lower, &mut self.upper, &mut self.reg);
        // Contact points: positions, Jacobians, and the columns of the touching ones.
        let ne = options.cone.edges.len();
        for (k, cp) in model.contact_points().iter().enumerate() {
            let p = body_point_in_world(kin, cp.body, &cp.location);
            self.points[k] = p;
            point_jacobian(model, kin, cp.body, &p, &mut self.point_jac, 3 * k);
            let cols =
                ContactColumns { c: &mut self.c, lower: &mut self.lower, upper: &mut self.upper, reg: &mut self.reg };
            // With the paper's ZMP term the ground reaction is not chosen by the problem.
            fill_contact_columns(cols, &self.point_jac, 3 * k, nm + k * ne, options, touching[k] && !zmp_balance);
        }
        // The paper's balance term, reported: ZMP of the root wrench against the polygon of
        // the planned contact points.
        let pts = &self.points;
        self.polygon.hull_mut(pts.iter().zip(touching).filter(|(_, t)| **t).map(|(p, _)| *p));
        let b = balance(&root, &self.polygon);
        self.zmp = b.zmp;
        self.tau_plus_sq = b.tau_plus.norm_squared();
        let (s_cost, s_grad) = if zmp_balance { smooth_balance(&root, &self.polygon) } else { (0.0, Force::ZERO) };
        self.balance_cost = s_cost;
        let problem = BoxLsq {
            c: &self.c,
            target: &self.target,
            weight: &self.weight,
            regularization: &self.reg,
            lower: &self.lower,
            upper: &self.upper,
        };
        let sol = self.solver.solve(&problem, &options.qp)?;
        self.value = sol.value;
        self.optimal = sol.status == QpStatus::Optimal;
        self.residual_sq = sol.residual.norm_squared();
        self.weighted_residual_sq = sol.residual.iter().zip(&self.weight).map(|(r, w)| w * r * r).sum();
        self.residuals.copy_from_slice(sol.residual.as_slice());
        self.x.copy_from_slice(sol.x);
        for i in 0..nv {
            self.g[i] = sol.dvalue_dtarget(i);
        }
        // Bound sensitivities, folded into ∂V/∂L and ∂V/∂L̇ per muscle.
        for m in 0..nm {
            let cap = &kin.capacity[m];
            let (dup_dl, dup_ds, dlo_dl) = if options.passive_forces {
                (cap.df_max_dlength, cap.df_max_dspeed, cap.df_min_dlength)
            } else {
                (cap.df_max_dlength - cap.df_min_dlength, cap.df_max_dspeed, 0.0)
            };
            let (b_up, b_lo) = match sol.bounds[m] {
                BoundState::Upper => (sol.gradient[m], 0.0),
                BoundState::Lower => (0.0, sol.gradient[m]),
                // l = u: with passive forces both move (with their own derivatives); without,
                // the lower bound is the constant 0 and only raising u can lower V.
                BoundState::Fixed if options.passive_forces => (sol.gradient[m], sol.gradient[m]),
                BoundState::Fixed => (sol.gradient[m].min(0.0), 0.0),
                BoundState::Free => (0.0, 0.0),
            };
            self.dl[m] = b_up * dup_dl + b_lo * dlo_dl;
            self.ds[m] = b_up * dup_ds;
            let f = self.x[m];
            self.forces[m] = f;
            let span = self.upper[m] - self.lower[m];
            self.activations[m] = if span > 0.0 { ((f - self.lower[m]) / span).clamp(0.0, 1.0) } else { 0.0 };
        }
        // Ground reaction chosen.
        self.grf = Vector3::zeros();
        self.grf_moment = Vector3::zeros();
        for k in 0..model.contact_points().len() {
            if !touching[k] {
                continue;
            }
            let mut f = Vector3::zeros();
            for (e, edge) in options.cone.edges.iter().enumerate() {
                f += edge * self.x[nm + k * ne + e];
            }
            self.grf += f;
            self.grf_moment += self.points[k].cross(&f);
        }
        if !gradient {
            return Ok(());
        }
        // gᵀ dτ.
        let d = &self.deriv;
        self.gq.gemv_tr(1.0, &d.dtau_dq, &self.g, 0.0);
        self.gv.gemv_tr(1.0, &d.dtau_dv, &self.g, 0.0);
        self.ga.gemv_tr(1.0, &d.dtau_da, &self.g, 0.0);
        let kin = &d.dynamics.kin;
        // Muscle columns: d/dq Σ x*ₘ L̇ₘ(q, g).
        add_muscle_speed_gradient(
            model,
            kin,
            &mut self.muscle,
            &self.q,
            self.g.as_slice(),
            &self.x[..nm],
            self.gq.as_mut_slice(),
        );
        // Bounds: through L (∂L/∂q = −A) and L̇ (∂L̇/∂v = −A, ∂L̇/∂q by the speed gradient).
        self.gq.gemv(-1.0, &kin.moment_arm, &self.dl, 1.0);
        self.gv.gemv(-1.0, &kin.moment_arm, &self.ds, 1.0);
        add_muscle_speed_gradient(
            model,
            kin,
            &mut self.muscle,
            &self.q,
            &self.v,
            self.ds.as_slice(),
            self.gq.as_mut_slice(),
        );
        // Contact columns: −gᵀ ∂(J_cᵀ f)/∂q.
        let mut any = false;
        self.contact_d.fill(0.0);
        for (k, cp) in model.contact_points().iter().enumerate() {
            if !touching[k] {
                continue;
            }
            let mut f = Vector3::zeros();
            for (e, edge) in options.cone.edges.iter().enumerate() {
                f += edge * self.x[nm + k * ne + e];
            }
            if f != Vector3::zeros() {
                add_contact_force_derivative(model, kin, cp.body, &self.points[k], &f, &mut self.contact_d);
                any = true;
            }
        }
        if any {
            self.tmp.gemv_tr(1.0, &self.contact_d, &self.g, 0.0);
            self.gq -= &self.tmp;
        }
        if zmp_balance && s_cost > 0.0 {
            self.add_balance_gradient(model, &root, &s_grad, touching);
        }
        Ok(())
    }
}

impl FrameWork {
    /// Adds the gradient of the smooth balance cost `s²(W, polygon)` (`W` the root wrench of
    /// the inverse dynamics, the polygon from the planned contact points).
    ///
    /// The root joint's generalized forces are `τ_root = Sᵀ W` (`S`: its six motion columns),
    /// so `W = S⁻ᵀ τ_root`, `dW = S⁻ᵀ (dτ_root − dSᵀ W)` and with `u = S⁻¹ ∂s²/∂W`:
    /// `ds² = uᵀ dτ_root − Σ_c u_c (∂S_c/∂q · W) dq` (the root columns depend on the root's own
    /// coordinates only). The polygon's vertices are contact points: `∂s²/∂(x, z)` times their
    /// Jacobians' x and z rows.
    fn add_balance_gradient(&mut self, model: &Model, root: &Force, grad: &Force, touching: &[bool]) {
        let kin = &self.deriv.dynamics.kin;
        let Some(j0) = model.joints().iter().position(|j| j.parent.index() == 0) else { return };
        let joint = &model.joints()[j0];
        let (c0, nc) = (joint.q_start, joint.nq);
        if nc != 6 {
            return; // a root that is not a free joint: no 6×6 map between W and τ_root
        }
        let mut s = Matrix6::zeros();
        for c in 0..6 {
            let w = kin.coord_angular[c0 + c];
            let v = kin.coord_linear0[c0 + c];
            for r in 0..3 {
                s[(r, c)] = w[r];
                s[(r + 3, c)] = v[r];
            }
        }
        let g = Vector6::new(grad.n.x, grad.n.y, grad.n.z, grad.f.x, grad.f.y, grad.f.z);
        let Some(u) = s.lu().solve(&g) else { return };
        let d = &self.deriv;
        for c in 0..6 {
            let uc = u[c];
            for j in 0..model.nv() {
                self.gq[j] += uc * d.dtau_dq[(c0 + c, j)];
                self.gv[j] += uc * d.dtau_dv[(c0 + c, j)];
                self.ga[j] += uc * d.dtau_da[(c0 + c, j)];
            }
            for k in 0..6 {
                let ds = same_joint_column_derivative(model, kin, j0, c0 + c, c0 + k);
                self.gq[c0 + k] -= uc * ds.dot(root);
            }
        }
        // The polygon's vertices: which planned contact point each is.
        for (vi, gv) in smooth_balance_polygon_gradient(root, &self.polygon) {
            if gv == nalgebra::Vector2::zeros() {
                continue;
            }
            let vert = self.polygon.vertices[vi];
            let Some(k) = (0..self.points.len())
                .find(|&k| touching[k] && self.points[k].x == vert.x && self.points[k].z == vert.y)
            else {
                continue;
            };
            for j in 0..model.nv() {
                self.gq[j] += gv.x * self.point_jac[(3 * k, j)] + gv.y * self.point_jac[(3 * k + 2, j)];
            }
        }
    }
}

/// The parts of a frame's problem that contact columns fill.
pub(crate) struct ContactColumns<'a> {
    pub c: &'a mut DMatrix<f64>,
    pub lower: &'a mut [f64],
    pub upper: &'a mut [f64],
    pub reg: &'a mut [f64],
}

/// Writes one contact point's cone-edge columns `J_cᵀ eₖ` (from rows `row..row + 3` of `jac`)
/// starting at column `base`, with bounds `0 ≤ λ < ∞` when it touches; zero columns fixed at 0
/// otherwise. Shared with [`crate::static_opt::StaticOptimization`].
pub(crate) fn fill_contact_columns(
    cols: ContactColumns,
    jac: &DMatrix<f64>,
    row: usize,
    base: usize,
    options: &SoOptions,
    touching: bool,
) {
    let nv = cols.c.nrows();
    for (e, edge) in options.cone.edges.iter().enumerate() {
        let col = base + e;
        if touching {
            for r in 0..nv {
                cols.c[(r, col)] = jac[(row, r)] * edge.x + jac[(row + 1, r)] * edge.y + jac[(row + 2, r)] * edge.z;
            }
            cols.upper[col] = f64::INFINITY;
        } else {
            cols.c.column_mut(col).fill(0.0);
            cols.upper[col] = 0.0;
        }
        cols.lower[col] = 0.0;
        cols.reg[col] = options.contact_weight;
    }
}

/// Writes the muscle columns of `C = [A, …]`, their bounds and effort weights from `kin`
/// (after [`muscle_capacity`]): the per-frame problem's muscle part, shared with
/// [`crate::static_opt::StaticOptimization`].
pub(crate) fn fill_muscle_columns(
    model: &Model,
    kin: &sinew_model::Data,
    options: &SoOptions,
    c: &mut DMatrix<f64>,
    lower: &mut [f64],
    upper: &mut [f64],
    reg: &mut [f64],
) {
    let nm = model.nmuscles();
    c.columns_mut(0, nm).copy_from(&kin.moment_arm);
    for m in 0..nm {
        let f0 = model.muscles()[m].hill.max_isometric_force;
        reg[m] = options.effort_weight / (f0 * f0);
        if options.passive_forces {
            lower[m] = kin.f_min[m];
            upper[m] = kin.f_max[m];
        } else {
            lower[m] = 0.0;
            upper[m] = kin.f_max[m] - kin.f_min[m];
        }
    }
}
