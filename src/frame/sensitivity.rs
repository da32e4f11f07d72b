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
//! A wrapped path under OpenSim's tangents breaks two of these identities, as OpenSim does: its
//! moment arms are not quite its length's derivative (Rajagopal 2016's gastrocnemii, with two
//! wraps, by half about the knee), and with two wraps its speed is not quite `−A·v`. So the
//! columns' derivative differences the moment arms themselves (`add_moment_arm_gradient`), and
//! the bounds add what the length's and the speed's own derivatives differ from `−A` by
//! (`add_wrapped_length_correction`, `add_wrapped_speed_correction`): the gradient is that of
//! the value the per-frame problem computes.
//!
//! Which contact points may push is fixed by the caller (the contact plan), so the problem's
//! structure does not jump between evaluations; a point under `Availability::Height` has its
//! edges' upper bound `α(y) F` move with its height, which adds `Σⱼ βⱼ F α′ ∂y/∂q`. Under the paper's ZMP balance term the smooth
//! cost `s²(W, polygon)` adds its own chain (see [`FrameProblem::add_balance_gradient`]).

use nalgebra::{DMatrix, DVector, Matrix6, Vector2, Vector3, Vector6};
use sinew_dynamics::contact::{add_contact_force_derivative, same_joint_column_derivative};
use sinew_dynamics::muscle_derivatives::{
    add_moment_arm_gradient, add_muscle_length_hessian, add_muscle_speed_gradient, add_wrapped_length_correction,
    add_wrapped_speed_correction,
};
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
        // Muscle columns: −d/dq Σ x*ₘ rₘ(q)·g (= d/dq Σ x*ₘ L̇ₘ(q, g) where L̇ = −r·u).
        add_moment_arm_gradient(
            model,
            kin,
            &mut self.muscle,
            input.q,
            self.g.as_slice(),
            &self.x[..nm],
            grad.dq.as_mut_slice(),
        );
        // Bounds: through L (∂L/∂q = −A, and a wrapped length's own gradient where it differs)
        // and L̇ (∂L̇/∂v = −A, ∂L̇/∂q by the speed gradient).
        grad.dq.gemv(-1.0, &kin.moment_arm, &self.dl, 1.0);
        add_wrapped_length_correction(
            model,
            kin,
            &mut self.muscle,
            input.q,
            self.dl.as_slice(),
            grad.dq.as_mut_slice(),
        );
        grad.dv.gemv(-1.0, &kin.moment_arm, &self.ds, 1.0);
        add_wrapped_speed_correction(model, kin, &mut self.muscle, input.q, self.ds.as_slice(), grad.dv.as_mut_slice());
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
        // Points as available as they are low: ∂V/∂α · dα/dy · ∂y/∂q.
        for k in 0..model.contact_points().len() {
            let c = self.dv_dalpha[k] * self.dalpha[k];
            if c != 0.0 {
                for j in 0..model.nv() {
                    grad.dq[j] += c * self.point_jac[(3 * k + 1, j)];
                }
            }
        }
        self.gn.balance_cost = 0.0;
        let cost = self.solution.balance.cost;
        if zmp_objective && cost > 0.0 {
            // The balance cost's own state gradient, kept for its Gauss–Newton term.
            let nv = model.nv();
            let g = &self.gradient;
            self.gn.balance.rows_mut(0, nv).copy_from(&g.dq);
            self.gn.balance.rows_mut(nv, nv).copy_from(&g.dv);
            self.gn.balance.rows_mut(2 * nv, nv).copy_from(&g.da);
            self.add_balance_gradient(model);
            let g = &self.gradient;
            for c in 0..nv {
                self.gn.balance[c] = g.dq[c] - self.gn.balance[c];
                self.gn.balance[nv + c] = g.dv[c] - self.gn.balance[nv + c];
                self.gn.balance[2 * nv + c] = g.da[c] - self.gn.balance[2 * nv + c];
            }
            self.gn.balance_cost = cost;
        }
    }

    /// The Gauss–Newton curvature of the frame's optimal value `V` in the state
    /// `s = (q, v, a)` (`3 nv × 3 nv`), after a solve with the gradient:
    ///
    /// ```text
    /// H = D̃ᵀ ∇²_τ V D̃,   ∇²_τ V = 2 (W⁻¹ + C_F E_F⁻¹ C_Fᵀ)⁻¹,   D̃ = [∂τ/∂q − ∂(J_cᵀ f)/∂q, ∂τ/∂v, M]
    /// ```
    ///
    /// `∇²_τ V` is exact for the QP's active set (free columns `F`; Woodbury's identity turns the
    /// projection `W − W C_F (C_Fᵀ W C_F + E_F)⁻¹ C_Fᵀ W` into this small form). Left out, as in any
    /// Gauss–Newton model: the second derivatives of `τ_ID`, the capacities' change with the
    /// pose, and the forces' own response to the moment arms (a term proportional to the
    /// residual); the gradient keeps them all exactly. Under the paper's ZMP term the
    /// smooth cost `s²` adds its rank-one Gauss–Newton term `∇s² ∇s²ᵀ / (2 s²)`.
    pub fn gauss_newton(&mut self, model: &Model, q: &[f64]) -> &mut DMatrix<f64> {
        let nv = model.nv();
        let nm = model.nmuscles();
        let gn = &mut self.gn;
        // M = W⁻¹ + C_F E_F⁻¹ C_Fᵀ = W⁻¹ + SᵀS with the rows of S the free columns of C scaled
        // by 1/√e.
        // S is stored transposed (`nv × ncol`, column k = the k-th free column of C scaled), so
        // M's entries are dot products of contiguous rows of C restricted to the free columns.
        let ncol = self.qp.c.ncols();
        let mut nf = 0;
        for j in 0..ncol {
            if self.bounds[j] != BoundState::Free {
                continue;
            }
            let scale = 1.0 / self.qp.regularization[j].max(1e-12).sqrt();
            let src = self.qp.c.column(j);
            let dst = &mut gn.scaled.as_mut_slice()[nf * nv..(nf + 1) * nv];
            for (d, c) in dst.iter_mut().zip(src.iter()) {
                *d = scale * c;
            }
            nf += 1;
        }
        // M = Σₖ sₖ sₖᵀ as rank-one updates of its lower triangle (rows contiguous).
        let rows = &mut gn.lower;
        rows.fill(0.0);
        for k in 0..nf {
            let col = &gn.scaled.as_slice()[k * nv..(k + 1) * nv];
            for a in 0..nv {
                let ca = col[a];
                if ca == 0.0 {
                    continue;
                }
                for (r, cb) in rows[a * nv..a * nv + a + 1].iter_mut().zip(&col[..=a]) {
                    *r += ca * cb;
                }
            }
        }
        for a in 0..nv {
            for b in 0..=a {
                let v = rows[a * nv + b];
                gn.m[(a, b)] = v;
                gn.m[(b, a)] = v;
            }
        }
        for i in 0..nv {
            gn.m[(i, i)] += 1.0 / self.qp.weight[i];
        }
        let d = &self.deriv;
        for r in 0..nv {
            for c in 0..nv {
                gn.d[(r, c)] = d.dtau_dq[(r, c)] - self.contact_d[(r, c)];
                gn.d[(r, nv + c)] = d.dtau_dv[(r, c)];
                gn.d[(r, 2 * nv + c)] = d.dtau_da[(r, c)];
            }
        }
        // The muscles' part of the pose Jacobian at fixed forces: −∂(A f)/∂q = Σₘ fₘ ∇²Lₘ,
        // into the first nv columns of D̃ (column-major, so the first nv² entries).
        add_muscle_length_hessian(model, &d.dynamics.kin, &mut self.muscle, q, &self.x[..nm], gn.d.as_mut_slice());
        // Muscles held at a bound that moves with the pose: r = τ − Aₘ bₘ(L, L̇) − …, so
        // ∂r/∂q = b′_L Aₘ Aₘᵀ and ∂r/∂q̇ = b′_L̇ Aₘ Aₘᵀ (∂L/∂q = ∂L̇/∂q̇ = −Aₘᵀ; the bound's
        // change through ∂L̇/∂q is left out).
        let kin = &d.dynamics.kin;
        for m in 0..nm {
            let cap = &kin.capacity[m];
            let (b_l, b_s) = match self.bounds[m] {
                BoundState::Upper if self.options.passive_forces => (cap.df_max_dlength, cap.df_max_dspeed),
                BoundState::Upper => (cap.df_max_dlength - cap.df_min_dlength, cap.df_max_dspeed),
                BoundState::Lower if self.options.passive_forces => (cap.df_min_dlength, 0.0),
                _ => continue,
            };
            let a = kin.moment_arm.column(m);
            for c in 0..nv {
                let ac = a[c];
                if ac == 0.0 {
                    continue;
                }
                for r in 0..nv {
                    gn.d[(r, c)] += b_l * a[r] * ac;
                    gn.d[(r, nv + c)] += b_s * a[r] * ac;
                }
            }
        }
        // Cone edges held at a bound that follows the point's height (α(y)·F): r = τ − cⱼ α F − …,
        // so ∂r/∂q = −cⱼ F α′ ∂y/∂q.
        let ne = self.options.cone.edges.len();
        for k in 0..model.contact_points().len() {
            if self.dalpha[k] == 0.0 {
                continue;
            }
            let scale = self.edge_force * self.dalpha[k];
            for e in 0..ne {
                let j = nm + k * ne + e;
                if self.bounds[j] != BoundState::Upper {
                    continue;
                }
                for c in 0..nv {
                    let jy = self.point_jac[(3 * k + 1, c)];
                    if jy == 0.0 {
                        continue;
                    }
                    for r in 0..nv {
                        gn.d[(r, c)] -= self.qp.c[(r, j)] * scale * jy;
                    }
                }
            }
        }
        gn.x.copy_from(&gn.d);
        // H = 2 D̃ᵀ M⁻¹ D̃ = 2 (L⁻¹ D̃)ᵀ (L⁻¹ D̃) with M = L Lᵀ.
        if cholesky_in_place(&mut gn.m) && gn.m.solve_lower_triangular_mut(&mut gn.x) {
            symmetric_gram(&gn.x, 2.0, &mut gn.hessian);
        } else {
            gn.hessian.fill(0.0);
        }
        if gn.balance_cost > 1e-300 {
            let k = 0.5 / gn.balance_cost;
            gn.hessian.ger(k, &gn.balance, &gn.balance, 1.0);
        }
        &mut gn.hessian
    }

    /// Where [`FrameProblem::gauss_newton`] writes (for callers that took it out to add their
    /// own terms and put it back).
    pub fn gauss_newton_storage(&mut self) -> &mut DMatrix<f64> {
        &mut self.gn.hessian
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

/// Scratch and result of [`FrameProblem::gauss_newton`].
#[derive(Debug, Clone)]
pub(super) struct GaussNewton {
    /// `W⁻¹ + C_F E_F⁻¹ C_Fᵀ`, then its Cholesky factor (`nv × nv`).
    m: DMatrix<f64>,
    /// The free columns of `C` scaled by `1/√e`, packed (`nv × ncol`, the first ones used).
    scaled: DMatrix<f64>,
    /// `M`'s lower triangle row by row while it is summed (`nv²`).
    lower: Vec<f64>,
    /// `D̃` (`nv × 3nv`).
    d: DMatrix<f64>,
    /// `M⁻¹ D̃`.
    x: DMatrix<f64>,
    /// The curvature (`3nv × 3nv`).
    hessian: DMatrix<f64>,
    /// `∇_s s²` of the ZMP balance cost (`3nv`) and the cost.
    balance: DVector<f64>,
    balance_cost: f64,
}

impl GaussNewton {
    pub(super) fn new(nv: usize, ncol: usize) -> Self {
        Self {
            m: DMatrix::zeros(nv, nv),
            scaled: DMatrix::zeros(nv, ncol),
            lower: vec![0.0; nv * nv],
            d: DMatrix::zeros(nv, 3 * nv),
            x: DMatrix::zeros(nv, 3 * nv),
            hessian: DMatrix::zeros(3 * nv, 3 * nv),
            balance: DVector::zeros(3 * nv),
            balance_cost: 0.0,
        }
    }
}

/// Cholesky factor of a small SPD matrix in place (lower triangle; the upper is left as is);
/// `false` if it is not positive definite. No allocation.
fn cholesky_in_place(m: &mut DMatrix<f64>) -> bool {
    let n = m.nrows();
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= m[(j, k)] * m[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        m[(j, j)] = d;
        for i in j + 1..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= m[(i, k)] * m[(j, k)];
            }
            m[(i, j)] = s / d;
        }
    }
    true
}

/// `out = α XᵀX` for a column-major `x` (`m × n`, columns contiguous), using the symmetry:
/// `n (n + 1) / 2` dot products of length `m`. No allocation.
fn symmetric_gram(x: &DMatrix<f64>, alpha: f64, out: &mut DMatrix<f64>) {
    let (m, n) = x.shape();
    let xs = x.as_slice();
    for i in 0..n {
        let ci = &xs[i * m..(i + 1) * m];
        for j in 0..=i {
            let cj = &xs[j * m..(j + 1) * m];
            let v = alpha * sinew_solver::band::dot(ci, cj);
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
}
