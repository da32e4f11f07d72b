//! Active-set solver for bounded, regularized least squares:
//!
//! ```text
//! min_x  V(x) = Σᵢ wᵢ rᵢ² + Σⱼ dⱼ xⱼ²,   r = τ − C x,   l ≤ x ≤ u
//! ```
//!
//! `C` is `m × n` with `m ≪ n` (for gait2392: 23 generalized coordinates, 92 muscles plus the
//! contact-force weights), `w > 0` weights the residual rows, `d ≥ 0` regularizes the
//! variables (the effort term). The residual `r` is kept explicit: it is the torque the
//! muscles cannot make (`τ_ext`, and on the root rows the wrench the ground cannot supply), and
//! the value is computed from it, never from the expanded quadratic (whose optimum sits near
//! `−‖τ‖²`, where cancellation costs digits).
//!
//! ## Method
//!
//! A primal active-set method. Variables are free or held at a bound. For a free set `F` the
//! equality-constrained subproblem is solved in the *m-dimensional* dual form (Woodbury):
//!
//! ```text
//! K y = τ − C_B x_B,   K = W⁻¹ + Σ_{j∈F} cⱼ cⱼᵀ / dⱼ,   x_F = D_F⁻¹ C_Fᵀ y,   r = W⁻¹ y
//! ```
//!
//! so each step costs `O(m²)` plus `O(m·n)`, and a variable entering or leaving `F` is a rank-1
//! update or downdate of the Cholesky factor of `K` (refactored from scratch when a downdate
//! loses definiteness, every `refactor_every` changes, and at every new problem). Steps toward
//! the subproblem solution stop at the first blocking bound; at a subproblem optimum the bound
//! variable whose multiplier has the wrong sign by the largest margin is freed. The solve
//! ends when every multiplier has the right sign (an exact KKT point up to the tolerance) or
//! after `max_iterations` (returned with [`QpStatus::MaxIterations`] and the best iterate).
//! Warm starts reuse the previous active set: the previous solution is clamped into the new
//! bounds and iteration starts from there.
//!
//! `dⱼ = 0` (no effort term, `ε = 0`) makes the subproblem singular; such variables get
//! `dⱼ = δ · max_k ‖c_k‖²_W` with `δ = QpOptions::min_regularization` (default 1e-13): it selects
//! the least-norm solution among the (then non-unique) optimal ones and perturbs the value by a
//! relative amount of order `δ`.
//!
//! ## Sensitivities (envelope theorem)
//!
//! At the optimum, with `x*` and `r*` fixed: `∂V/∂τ = 2 W r`, `∂V/∂C_ij = −2 wᵢ rᵢ xⱼ`,
//! `∂V/∂lⱼ = gⱼ` for a variable at its lower bound and `∂V/∂uⱼ = gⱼ` at its upper bound, where
//! `gⱼ = 2 (dⱼ xⱼ − cⱼᵀ W r)` is the gradient (the bound multiplier up to sign); zero for free
//! variables. At `d = 0`, `W = I`: `∂V/∂τ = 2 τ_ext`.

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

/// A bounded least-squares problem (borrowed data; dimensions `m × n`).
#[derive(Debug, Clone, Copy)]
pub struct BoxLsq<'a> {
    /// `C`, `m × n`.
    pub c: &'a DMatrix<f64>,
    /// Target `τ`, length `m`.
    pub target: &'a [f64],
    /// Residual weights `w > 0`, length `m`.
    pub weight: &'a [f64],
    /// Regularization `d ≥ 0`, length `n`.
    pub regularization: &'a [f64],
    /// Lower bounds (may be `−∞`), length `n`.
    pub lower: &'a [f64],
    /// Upper bounds (may be `+∞`), length `n`, `lower ≤ upper`.
    pub upper: &'a [f64],
}

/// Solver options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpOptions {
    /// Iteration limit (each iteration changes the active set once). Default 1000.
    pub max_iterations: usize,
    /// Relative KKT tolerance on the multipliers' signs. Default 1e-11.
    pub tolerance: f64,
    /// Relative regularization given to variables with `d = 0` (see the module docs). Default 1e-13.
    pub min_regularization: f64,
    /// Refactor `K` from scratch after this many rank-1 changes. Default 24.
    pub refactor_every: usize,
    /// Start from the previous solve's active set (if the dimensions match). Default true.
    pub warm_start: bool,
}

impl Default for QpOptions {
    fn default() -> Self {
        Self { max_iterations: 1000, tolerance: 1e-11, min_regularization: 1e-13, refactor_every: 24, warm_start: true }
    }
}

/// Where a variable sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundState {
    /// Strictly between its bounds (or unbounded).
    Free,
    /// At its lower bound.
    Lower,
    /// At its upper bound.
    Upper,
    /// `lower == upper`.
    Fixed,
}

/// How the solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// KKT conditions hold to the tolerance.
    Optimal,
    /// The iteration limit was reached; the returned point is feasible but not proven optimal.
    MaxIterations,
}

/// Invalid input (dimension mismatch, NaN, crossed bounds, non-positive weights).
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum QpError {
    /// A vector or matrix has the wrong size.
    #[error("{what} has length {found}, expected {expected}")]
    Dimension {
        /// Which input.
        what: &'static str,
        /// Its length.
        found: usize,
        /// The expected length.
        expected: usize,
    },
    /// A value is NaN (or an infinite value where it cannot be).
    #[error("{what}[{index}] = {value} is not allowed")]
    Invalid {
        /// Which input.
        what: &'static str,
        /// The index.
        index: usize,
        /// The value.
        value: f64,
    },
}

/// The result of a solve, borrowed from the solver.
#[derive(Debug, Clone, Copy)]
pub struct QpSolution<'s> {
    /// Optimal variables `x`, length `n`.
    pub x: &'s [f64],
    /// Residual `r = τ − C x`, length `m` (explicit).
    pub residual: &'s DVector<f64>,
    /// `W r`, length `m`: half the sensitivity `∂V/∂τ`.
    pub weighted_residual: &'s DVector<f64>,
    /// `gⱼ = ∂V/∂xⱼ = 2 (dⱼ xⱼ − cⱼᵀ W r)` (zero for free variables at the optimum), length `n`.
    pub gradient: &'s [f64],
    /// The active set.
    pub bounds: &'s [BoundState],
    /// Optimal value `V`, computed from the explicit residual.
    pub value: f64,
    /// Active-set iterations.
    pub iterations: usize,
    /// Largest KKT violation (free-variable stationarity, wrong-sign multipliers, infeasibility).
    pub kkt_residual: f64,
    /// How the solve ended.
    pub status: QpStatus,
}

impl QpSolution<'_> {
    /// `∂V/∂τ = 2 W r`.
    #[must_use]
    pub fn dvalue_dtarget(&self, i: usize) -> f64 {
        2.0 * self.weighted_residual[i]
    }

    /// `∂V/∂C_ij = −2 wᵢ rᵢ xⱼ`.
    #[must_use]
    pub fn dvalue_dc(&self, i: usize, j: usize) -> f64 {
        -2.0 * self.weighted_residual[i] * self.x[j]
    }

    /// `∂V/∂lⱼ`: the gradient for a variable at its lower bound (or fixed), else 0.
    #[must_use]
    pub fn dvalue_dlower(&self, j: usize) -> f64 {
        match self.bounds[j] {
            BoundState::Lower => self.gradient[j],
            // A fixed variable (l = u) moves with both bounds: split evenly is arbitrary, so
            // report the whole sensitivity on each (callers move them together).
            BoundState::Fixed => self.gradient[j],
            _ => 0.0,
        }
    }

    /// `∂V/∂uⱼ`: the gradient for a variable at its upper bound (or fixed), else 0.
    #[must_use]
    pub fn dvalue_dupper(&self, j: usize) -> f64 {
        match self.bounds[j] {
            BoundState::Upper | BoundState::Fixed => self.gradient[j],
            _ => 0.0,
        }
    }
}

/// The solver and its preallocated workspace (one per thread; reuse it across frames for warm
/// starts).
#[derive(Debug, Clone)]
pub struct ActiveSetSolver {
    m: usize,
    n: usize,
    state: Vec<BoundState>,
    x: Vec<f64>,
    xhat: Vec<f64>,
    d: Vec<f64>,
    gradient: Vec<f64>,
    /// Lower Cholesky factor of K (m × m).
    l: DMatrix<f64>,
    y: DVector<f64>,
    rhs: DVector<f64>,
    v: DVector<f64>,
    residual: DVector<f64>,
    weighted: DVector<f64>,
    /// `Cᵀ y`, length n.
    z: DVector<f64>,
    /// Column norms of C, length n.
    cnorm: Vec<f64>,

    changes: usize,
    has_solution: bool,
}

impl ActiveSetSolver {
    /// A solver for problems with `m` rows and `n` variables.
    #[must_use]
    pub fn new(m: usize, n: usize) -> Self {
        Self {
            m,
            n,
            state: vec![BoundState::Free; n],
            x: vec![0.0; n],
            xhat: vec![0.0; n],
            d: vec![0.0; n],
            gradient: vec![0.0; n],
            l: DMatrix::zeros(m, m),
            y: DVector::zeros(m),
            rhs: DVector::zeros(m),
            v: DVector::zeros(m),
            residual: DVector::zeros(m),
            weighted: DVector::zeros(m),
            z: DVector::zeros(n),
            cnorm: vec![0.0; n],

            changes: 0,
            has_solution: false,
        }
    }

    /// Forgets the warm start.
    pub fn reset(&mut self) {
        self.has_solution = false;
    }

    fn validate(&self, p: &BoxLsq) -> Result<(), QpError> {
        let (m, n) = (self.m, self.n);
        let dims = [
            ("C rows", p.c.nrows(), m),
            ("C columns", p.c.ncols(), n),
            ("target", p.target.len(), m),
            ("weight", p.weight.len(), m),
            ("regularization", p.regularization.len(), n),
            ("lower", p.lower.len(), n),
            ("upper", p.upper.len(), n),
        ];
        for (what, found, expected) in dims {
            if found != expected {
                return Err(QpError::Dimension { what, found, expected });
            }
        }
        let check = |what: &'static str, v: &[f64], ok: &dyn Fn(f64) -> bool| -> Result<(), QpError> {
            match v.iter().position(|&x| !ok(x)) {
                Some(index) => Err(QpError::Invalid { what, index, value: v[index] }),
                None => Ok(()),
            }
        };
        check("target", p.target, &f64::is_finite)?;
        check("weight", p.weight, &|w| w.is_finite() && w > 0.0)?;
        check("regularization", p.regularization, &|d| d.is_finite() && d >= 0.0)?;
        check("C", p.c.as_slice(), &f64::is_finite)?;
        check("lower", p.lower, &|l| !l.is_nan() && l < f64::INFINITY)?;
        check("upper", p.upper, &|u| !u.is_nan() && u > f64::NEG_INFINITY)?;
        if let Some(j) = (0..n).find(|&j| p.lower[j] > p.upper[j]) {
            return Err(QpError::Invalid { what: "lower (above upper)", index: j, value: p.lower[j] });
        }
        Ok(())
    }

    /// Solves `p`, warm-started from the previous solve when `opts.warm_start`.
    ///
    /// # Errors
    /// [`QpError`] for inconsistent dimensions or invalid numbers; an iteration limit is not an
    /// error (see [`QpSolution::status`]).
    pub fn solve(&mut self, p: &BoxLsq, opts: &QpOptions) -> Result<QpSolution<'_>, QpError> {
        self.validate(p)?;
        let (m, n) = (self.m, self.n);
        // Effective regularization.
        let mut col_scale: f64 = 0.0;
        let wmax = p.weight.iter().fold(0.0_f64, |a, &b| a.max(b));
        for j in 0..n {
            let cj = &p.c.as_slice()[j * m..(j + 1) * m];
            let n2 = dot(cj, cj);
            self.cnorm[j] = n2.sqrt();
            col_scale = col_scale.max(wmax * n2);
        }
        let floor = opts.min_regularization * col_scale.max(f64::MIN_POSITIVE);
        for j in 0..n {
            self.d[j] = p.regularization[j].max(floor).max(f64::MIN_POSITIVE);
        }
        // Feasible start: warm (previous active set, clamped) or cold (lower bounds).
        let warm = opts.warm_start && self.has_solution;
        for j in 0..n {
            let (l, u) = (p.lower[j], p.upper[j]);
            let s = if l == u {
                BoundState::Fixed
            } else if warm {
                match self.state[j] {
                    BoundState::Lower if l.is_finite() => BoundState::Lower,
                    BoundState::Upper if u.is_finite() => BoundState::Upper,
                    BoundState::Fixed if l.is_finite() => BoundState::Lower,
                    _ => BoundState::Free,
                }
            } else if l.is_finite() {
                BoundState::Lower
            } else if u.is_finite() {
                BoundState::Upper
            } else {
                BoundState::Free
            };
            self.state[j] = s;
            self.x[j] = match s {
                BoundState::Lower | BoundState::Fixed => l,
                BoundState::Upper => u,
                BoundState::Free => {
                    if warm {
                        self.x[j].clamp(l, u)
                    } else {
                        0.0_f64.clamp(l, u)
                    }
                }
            };
        }
        self.factor(p);
        self.bound_rhs(p);
        let mut iterations = 0;
        let mut status = QpStatus::MaxIterations;
        while iterations < opts.max_iterations {
            iterations += 1;
            self.subproblem(p);
            // Ratio test toward the subproblem solution.
            let mut alpha = 1.0;
            let mut blocking = None;
            for j in 0..n {
                if self.state[j] != BoundState::Free {
                    continue;
                }
                let (xj, xh) = (self.x[j], self.xhat[j]);
                if xh < p.lower[j] && xh < xj {
                    let t = (p.lower[j] - xj) / (xh - xj);
                    if t < alpha {
                        alpha = t;
                        blocking = Some((j, BoundState::Lower));
                    }
                } else if xh > p.upper[j] && xh > xj {
                    let t = (p.upper[j] - xj) / (xh - xj);
                    if t < alpha {
                        alpha = t;
                        blocking = Some((j, BoundState::Upper));
                    }
                }
            }
            let alpha = alpha.max(0.0);
            for j in 0..n {
                if self.state[j] == BoundState::Free {
                    self.x[j] += alpha * (self.xhat[j] - self.x[j]);
                }
            }
            if let Some((j, s)) = blocking {
                self.state[j] = s;
                self.x[j] = if s == BoundState::Lower { p.lower[j] } else { p.upper[j] };
                // The newly bound variable now pushes on the right-hand side.
                if self.x[j] != 0.0 {
                    self.rhs.axpy(-self.x[j], &p.c.column(j), 1.0);
                }
                self.change(p, j, false, opts);
                continue;
            }
            // Subproblem optimum is feasible: check the multipliers of the bound variables and
            // free the one whose sign is wrong by the largest margin.
            let ynorm = self.y.norm();
            let mut worst = None;
            let mut worst_violation = 0.0;
            for j in 0..n {
                let s = self.state[j];
                if s == BoundState::Free || s == BoundState::Fixed {
                    continue;
                }
                let zj = dot(&p.c.as_slice()[j * m..(j + 1) * m], self.y.as_slice());
                self.z[j] = zj;
                let g = 2.0 * (self.d[j] * self.x[j] - zj);
                let scale = 2.0 * (self.cnorm[j] * ynorm + self.d[j] * self.x[j].abs()) + f64::MIN_POSITIVE;
                let violation = match s {
                    BoundState::Lower => -g / scale,
                    _ => g / scale,
                };
                if violation > opts.tolerance && violation > worst_violation {
                    worst_violation = violation;
                    worst = Some(j);
                }
            }
            match worst {
                Some(j) => {
                    self.state[j] = BoundState::Free;
                    // Its bound value leaves the right-hand side.
                    if self.x[j] != 0.0 {
                        self.rhs.axpy(self.x[j], &p.c.column(j), 1.0);
                    }
                    self.change(p, j, true, opts);
                }
                None => {
                    status = QpStatus::Optimal;
                    break;
                }
            }
        }
        if status == QpStatus::Optimal {
            // A clean final solve: the right-hand side from scratch (no drift from the
            // incremental updates), then one step of iterative refinement.
            self.bound_rhs(p);
            self.subproblem(p);
            for j in 0..n {
                if self.state[j] == BoundState::Free {
                    self.x[j] = self.xhat[j].clamp(p.lower[j], p.upper[j]);
                }
            }
            self.refine(p);
        }
        self.finish(p);
        self.has_solution = true;
        let kkt = self.kkt_residual(p);
        let value = (0..m).map(|i| p.weight[i] * self.residual[i] * self.residual[i]).sum::<f64>()
            + (0..n).map(|j| p.regularization[j] * self.x[j] * self.x[j]).sum::<f64>();
        Ok(QpSolution {
            x: &self.x,
            residual: &self.residual,
            weighted_residual: &self.weighted,
            gradient: &self.gradient,
            bounds: &self.state,
            value,
            iterations,
            kkt_residual: kkt,
            status,
        })
    }

    /// Builds K for the current free set and factors it.
    fn factor(&mut self, p: &BoxLsq) {
        let m = self.m;
        // Lower triangle of K = W⁻¹ + Σ_F cⱼ cⱼᵀ / dⱼ, column by column of C (contiguous).
        self.l.fill(0.0);
        for i in 0..m {
            self.l[(i, i)] = 1.0 / p.weight[i];
        }
        let c = p.c.as_slice();
        let k = self.l.as_mut_slice();
        for j in 0..self.n {
            if self.state[j] != BoundState::Free {
                continue;
            }
            let cj = &c[j * m..(j + 1) * m];
            let inv = 1.0 / self.d[j];
            for b in 0..m {
                let cb = cj[b] * inv;
                if cb == 0.0 {
                    continue;
                }
                let col = &mut k[b * m..(b + 1) * m];
                for a in b..m {
                    col[a] += cj[a] * cb;
                }
            }
        }
        cholesky_in_place(&mut self.l);
        self.changes = 0;
    }

    /// Adds (`enter`) or removes variable `j` from K's factor.
    fn change(&mut self, p: &BoxLsq, j: usize, enter: bool, opts: &QpOptions) {
        self.changes += 1;
        if self.changes >= opts.refactor_every {
            self.factor(p);
            return;
        }
        let s = 1.0 / self.d[j].sqrt();
        for i in 0..self.m {
            self.v[i] = p.c[(i, j)] * s;
        }
        let ok = if enter { rank1_update(&mut self.l, &mut self.v) } else { rank1_downdate(&mut self.l, &mut self.v) };
        if !ok {
            self.factor(p);
        }
    }

    /// `rhs = τ − C_B x_B` from scratch.
    fn bound_rhs(&mut self, p: &BoxLsq) {
        self.rhs.copy_from_slice(p.target);
        for j in 0..self.n {
            if self.state[j] != BoundState::Free && self.x[j] != 0.0 {
                self.rhs.axpy(-self.x[j], &p.c.column(j), 1.0);
            }
        }
    }

    /// Solves the equality subproblem for the current free set: `K y = τ − C_B x_B`, then
    /// `z = Cᵀ y` and `x̂_F = z_F / d_F`.
    fn subproblem(&mut self, p: &BoxLsq) {
        self.y.copy_from(&self.rhs);
        cholesky_solve(&self.l, &mut self.y);
        // Only the free columns need z now; bound ones are computed when multipliers are checked.
        for j in 0..self.n {
            if self.state[j] == BoundState::Free {
                let m = self.m;
                self.z[j] = dot(&p.c.as_slice()[j * m..(j + 1) * m], self.y.as_slice());
                self.xhat[j] = self.z[j] / self.d[j];
            }
        }
    }

    /// Iterative refinement of the free variables at the final active set: one correction of
    /// the dual system with the explicit residual (`e = τ − C x − W⁻¹ y`, `K δy = e`).
    fn refine(&mut self, p: &BoxLsq) {
        self.rhs.copy_from_slice(p.target);
        for j in 0..self.n {
            if self.x[j] != 0.0 {
                self.rhs.axpy(-self.x[j], &p.c.column(j), 1.0);
            }
        }
        for i in 0..self.m {
            self.rhs[i] -= self.y[i] / p.weight[i];
        }
        self.v.copy_from(&self.rhs);
        cholesky_solve(&self.l, &mut self.v);
        self.y += &self.v;
        for j in 0..self.n {
            if self.state[j] == BoundState::Free {
                let xj = p.c.column(j).dot(&self.y) / self.d[j];
                self.x[j] = xj.clamp(p.lower[j], p.upper[j]);
            }
        }
    }

    /// Explicit residual, weighted residual and gradient at the final point.
    fn finish(&mut self, p: &BoxLsq) {
        self.residual.copy_from_slice(p.target);
        for j in 0..self.n {
            if self.x[j] != 0.0 {
                self.residual.axpy(-self.x[j], &p.c.column(j), 1.0);
            }
        }
        for i in 0..self.m {
            self.weighted[i] = p.weight[i] * self.residual[i];
        }
        for j in 0..self.n {
            self.gradient[j] = 2.0 * (p.regularization[j] * self.x[j] - p.c.column(j).dot(&self.weighted));
        }
    }

    fn kkt_residual(&self, p: &BoxLsq) -> f64 {
        let cmax = self.cnorm.iter().fold(0.0_f64, |a, &b| a.max(b));
        let scale = 2.0 * self.weighted.norm() * cmax + 1.0;
        let mut worst: f64 = 0.0;
        for j in 0..self.n {
            let g = self.gradient[j] / scale;
            let (x, l, u) = (self.x[j], p.lower[j], p.upper[j]);
            let infeasible = (l - x).max(x - u).max(0.0) / (1.0 + x.abs());
            let v = match self.state[j] {
                // Free variables are stationary up to the regularization floor.
                BoundState::Free => {
                    if p.regularization[j] > 0.0 {
                        g.abs()
                    } else {
                        0.0
                    }
                }
                BoundState::Lower => (-g).max(0.0),
                BoundState::Upper => g.max(0.0),
                BoundState::Fixed => 0.0,
            };
            worst = worst.max(v).max(infeasible);
        }
        worst
    }
}

/// `a · b` over equal-length slices (written to vectorize).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let chunks = a.len() / 4;
    for k in 0..chunks {
        for l in 0..4 {
            acc[l] += a[4 * k + l] * b[4 * k + l];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for k in 4 * chunks..a.len() {
        s += a[k] * b[k];
    }
    s
}

/// In-place lower Cholesky factorization of an SPD matrix (upper triangle ignored and zeroed).
fn cholesky_in_place(a: &mut DMatrix<f64>) {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        let d = d.max(f64::MIN_POSITIVE).sqrt();
        a[(j, j)] = d;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
        for i in 0..j {
            a[(i, j)] = 0.0;
        }
    }
}

/// Solves `L Lᵀ x = b` in place (column-oriented, contiguous access of the column-major L).
fn cholesky_solve(l: &DMatrix<f64>, b: &mut DVector<f64>) {
    let n = l.nrows();
    let ls = l.as_slice();
    let bs = b.as_mut_slice();
    // L y = b.
    for k in 0..n {
        let col = &ls[k * n..(k + 1) * n];
        let yk = bs[k] / col[k];
        bs[k] = yk;
        for i in k + 1..n {
            bs[i] -= col[i] * yk;
        }
    }
    // Lᵀ x = y.
    for i in (0..n).rev() {
        let col = &ls[i * n..(i + 1) * n];
        let s = dot(&col[i + 1..], &bs[i + 1..]);
        bs[i] = (bs[i] - s) / col[i];
    }
}

/// `L Lᵀ + v vᵀ` (v is overwritten).
fn rank1_update(l: &mut DMatrix<f64>, v: &mut DVector<f64>) -> bool {
    let n = l.nrows();
    for k in 0..n {
        let lkk = l[(k, k)];
        let r = (lkk * lkk + v[k] * v[k]).sqrt();
        let c = r / lkk;
        let s = v[k] / lkk;
        l[(k, k)] = r;
        for i in k + 1..n {
            l[(i, k)] = (l[(i, k)] + s * v[i]) / c;
            v[i] = c * v[i] - s * l[(i, k)];
        }
    }
    true
}

/// `L Lᵀ − v vᵀ` (v is overwritten); `false` if the result would not be positive definite.
fn rank1_downdate(l: &mut DMatrix<f64>, v: &mut DVector<f64>) -> bool {
    let n = l.nrows();
    for k in 0..n {
        let lkk = l[(k, k)];
        let r2 = lkk * lkk - v[k] * v[k];
        if r2 <= 1e-14 * lkk * lkk {
            return false;
        }
        let r = r2.sqrt();
        let c = r / lkk;
        let s = v[k] / lkk;
        l[(k, k)] = r;
        for i in k + 1..n {
            l[(i, k)] = (l[(i, k)] - s * v[i]) / c;
            v[i] = c * v[i] - s * l[(i, k)];
        }
    }
    true
}
