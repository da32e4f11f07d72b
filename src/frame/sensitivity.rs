//! The exact gradient of a frame's optimal value with respect to `q`, `v` and `a`.
//!
//! With `τ = τ_ID(q, v, a)` (bands and tilted gravity included), `C = [A(q), J_c(q)ᵀ E]`,
//! bounds `l(q, v) ≤ x ≤ u(q, v)` and the optimum `x*`, `r* = τ − C x*`, the envelope theorem
//! gives (`g = 2 W r*`, `βⱼ` the bound sensitivities of the QP's solution):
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
//! Which contact points may push is fixed by the caller (the contact plan), so the problem's
//! structure does not jump between evaluations. Under the paper's ZMP balance term the smooth
//! cost `s²(W, polygon)` adds its own chain (see [`FrameProblem::add_balance_gradient`]).

use nalgebra::{Matrix6, Vector2, Vector3, Vector6};
use sinew_dynamics::contact::{add_contact_force_derivative, same_joint_column_derivative};
use sinew_dynamics::muscle_derivatives::add_muscle_speed_gradient;
use sinew_dynamics::zmp::smooth_balance_polygon_gradient;
use sinew_model::Model;
use sinew_solver::qp::{BoundState, QpSolution};

use super::{FrameInput, FrameOptions, FrameProblem};

/// Folds the QP's bound sensitivities into `∂V/∂L` (`dl`) and `∂V/∂L̇` (`ds`) per muscle, from
/// the capacities' length and speed derivatives in `kin`.
pub(super) fn bound_sensitivities(
    kin: &sinew_model::Data,
    options: &FrameOptions,
    sol: &QpSolution,
    nm: usize,
    dl: &mut [f64],
    ds: &mut [f64],
) {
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
        dl[m] = b_up * dup_dl + b_lo * dlo_dl;
        ds[m] = b_up * dup_ds;
    }
}

impl FrameProblem {
    /// Writes `∂V/∂q`, `∂V/∂v`, `∂V/∂a` of the last solve into the gradient (after an
    /// [`FrameProblem::assemble`] with derivatives).
    pub(super) fn sensitivities(&mut self, model: &Model, input: &FrameInput, zmp_objective: bool) {
        let nm = model.nmuscles();
        let ne = self.options.cone.edges.len();
        let grad = &mut self.gradient;
        // gᵀ dτ.
        let d = &self.deriv;
        grad.dq.gemv_tr(1.0, &d.dtau_dq, &self.g, 0.0);
        grad.dv.gemv_tr(1.0, &d.dtau_dv, &self.g, 0.0);
        grad.da.gemv_tr(1.0, &d.dtau_da, &self.g, 0.0);
        let kin = &d.dynamics.kin;
        // Muscle columns: d/dq Σ x*ₘ L̇ₘ(q, g).
        add_muscle_speed_gradient(
            model,
            kin,
            &mut self.muscle,
            input.q,
            self.g.as_slice(),
            &self.x[..nm],
            grad.dq.as_mut_slice(),
        );
        // Bounds: through L (∂L/∂q = −A) and L̇ (∂L̇/∂v = −A, ∂L̇/∂q by the speed gradient).
        grad.dq.gemv(-1.0, &kin.moment_arm, &self.dl, 1.0);
        grad.dv.gemv(-1.0, &kin.moment_arm, &self.ds, 1.0);
        add_muscle_speed_gradient(
            model,
            kin,
            &mut self.muscle,
            input.q,
            input.v,
            self.ds.as_slice(),
            grad.dq.as_mut_slice(),
        );
        // Contact columns: −gᵀ ∂(J_cᵀ f)/∂q.
        let mut any = false;
        self.contact_d.fill(0.0);
        let sol = &self.solution;
        for (k, cp) in model.contact_points().iter().enumerate() {
            if !sol.touching[k] {
                continue;
            }
            let mut f = Vector3::zeros();
            for (e, edge) in self.options.cone.edges.iter().enumerate() {
                f += edge * self.x[nm + k * ne + e];
            }
            if f != Vector3::zeros() {
                add_contact_force_derivative(model, kin, cp.body, &sol.contact_points[k], &f, &mut self.contact_d);
                any = true;
            }
        }
        if any {
            self.tmp.gemv_tr(1.0, &self.contact_d, &self.g, 0.0);
            grad.dq -= &self.tmp;
        }
        if zmp_objective && sol.balance.cost > 0.0 {
            self.add_balance_gradient(model);
        }
    }

    /// Adds the gradient of the smooth balance cost `s²(W, polygon)` (`W` the root wrench of
    /// the inverse dynamics, the polygon from the contact points that may push).
    ///
    /// The root joint's generalized forces are `τ_root = Sᵀ W` (`S`: its six motion columns),
    /// so `W = S⁻ᵀ τ_root`, `dW = S⁻ᵀ (dτ_root − dSᵀ W)` and with `u = S⁻¹ ∂s²/∂W`:
    /// `ds² = uᵀ dτ_root − Σ_c u_c (∂S_c/∂q · W) dq` (the root columns depend on the root's own
    /// coordinates only). The polygon's vertices are contact points: `∂s²/∂(x, z)` times their
    /// Jacobians' x and z rows.
    fn add_balance_gradient(&mut self, model: &Model) {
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
        let grad = &self.root_grad;
        let g = Vector6::new(grad.n.x, grad.n.y, grad.n.z, grad.f.x, grad.f.y, grad.f.z);
        let Some(u) = s.lu().solve(&g) else { return };
        let d = &self.deriv;
        let out = &mut self.gradient;
        for c in 0..6 {
            let uc = u[c];
            for j in 0..model.nv() {
                out.dq[j] += uc * d.dtau_dq[(c0 + c, j)];
                out.dv[j] += uc * d.dtau_dv[(c0 + c, j)];
                out.da[j] += uc * d.dtau_da[(c0 + c, j)];
            }
            for k in 0..6 {
                let ds = same_joint_column_derivative(model, kin, j0, c0 + c, c0 + k);
                out.dq[c0 + k] -= uc * ds.dot(&self.root);
            }
        }
        // The polygon's vertices: which contact point that may push each is.
        let sol = &self.solution;
        for (vi, gv) in smooth_balance_polygon_gradient(&self.root, &self.polygon) {
            if gv == Vector2::zeros() {
                continue;
            }
            let vert = self.polygon.vertices[vi];
            let points = &sol.contact_points;
            let Some(k) =
                (0..points.len()).find(|&k| sol.touching[k] && points[k].x == vert.x && points[k].z == vert.y)
            else {
                continue;
            };
            for j in 0..model.nv() {
                out.dq[j] += gv.x * self.point_jac[(3 * k, j)] + gv.y * self.point_jac[(3 * k + 2, j)];
            }
        }
    }
}
