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
//! so each step costs at most `O(m²)` plus `O(nnz(C))`, and a variable entering or leaving `F`
//! is a rank-1 update or downdate of the Cholesky factor of `K` (refactored from scratch when a
//! downdate loses definiteness, every `refactor_every` changes, and at every new problem). Steps toward
//! the subproblem solution stop at the first blocking bound; at a subproblem optimum the bound
//! variable whose multiplier has the wrong sign by the largest margin is freed. The solve
//! ends when every multiplier has the right sign (an exact KKT point up to the tolerance) or
//! after `max_iterations` (returned with [`QpStatus::MaxIterations`] and the best iterate).
//! Warm starts reuse the previous active set: the previous solution is clamped into the new
//! bounds and iteration starts from there.
//!
//! ## Implementation
//!
//! A muscle's moment arms are nonzero only on the few coordinates it crosses, so every solve
//! first compacts `C` to its nonzeros (kept by columns and by rows; when the nonzero pattern is
//! the previous solve's, as from frame to frame until a contact changes, only the values are
//! gathered). `K` is then built from the free columns' nonzeros, its factor tracks per column
//! a bound on its nonzero rows (coordinates no muscle couples stay zero), `Cᵀ y` and `C x` are
//! flat loops over the nonzeros, and the free and bound variables are kept in index lists.
//! Everything is allocated by [`ActiveSetSolver::new`]; a solve allocates nothing.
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

/// The nonzeros of `C`, loaded by every solve into buffers sized for a dense `C`, twice: by
/// columns (row indices ascending) and by rows (column indices ascending). A muscle's moment
/// arms are nonzero only on the few coordinates it crosses, so a column costs its nonzero count
/// instead of `m`, and the products with all of `C` run down the row-ordered list: `Cᵀ y` as
/// one flat loop (consecutive entries update different `zⱼ`), `C x` row by row in a register.
/// Each sum is still taken in ascending order, as with the dense columns.
#[derive(Debug, Clone)]
struct SparseColumns {
    /// Column `j` is entries `start[j]..start[j + 1]` of `row`, `col_of` and `val`.
    start: Vec<usize>,
    row: Vec<u32>,
    col_of: Vec<u32>,
    val: Vec<f64>,
    /// The same nonzeros by rows.
    t_row: Vec<u32>,
    t_col: Vec<u32>,
    t_val: Vec<f64>,
    /// The nonzeros' positions in the column-major matrix, in both orders (the pattern of the
    /// last load, reused while the matrix keeps it: from frame to frame only contacts change
    /// it).
    src: Vec<usize>,
    t_src: Vec<usize>,
    /// Per row, a counter for building the row order; after it, one past each row's last entry.
    row_next: Vec<usize>,
    /// `src` describes the current pattern.
    has_pattern: bool,
}

impl SparseColumns {
    fn new(m: usize, n: usize) -> Self {
        Self {
            start: vec![0; n + 1],
            row: vec![0; m * n],
            col_of: vec![0; m * n],
            val: vec![0.0; m * n],
            t_row: vec![0; m * n],
            t_col: vec![0; m * n],
            t_val: vec![0.0; m * n],
            src: vec![0; m * n],
            t_src: vec![0; m * n],
            row_next: vec![0; m + 1],
            has_pattern: false,
        }
    }

    /// Borrowed slices (hot loops take these, so that the compiler need not reload the
    /// vectors' pointers after every store).
    #[inline]
    fn view(&self) -> ColumnsView<'_> {
        let nnz = self.start[self.start.len() - 1];
        ColumnsView {
            start: &self.start,
            row: &self.row[..nnz],
            val: &self.val[..nnz],
            t_row: &self.t_row[..nnz],
            t_col: &self.t_col[..nnz],
            t_val: &self.t_val[..nnz],
            t_end: &self.row_next[..self.row_next.len() - 1],
        }
    }

    /// Loads the column-major `m × n` matrix `c`. Returns `false` if a value is not finite.
    fn load(&mut self, c: &[f64], m: usize, n: usize) -> bool {
        // One branch-free pass (it vectorizes): the number of nonzeros (a non-finite value is
        // one of them).
        let nonzero = c.iter().map(|&v| usize::from(v != 0.0)).sum::<usize>();
        let total = self.start[n];
        // Same count and every old nonzero still nonzero: the pattern is unchanged, gather the
        // values.
        if self.has_pattern && nonzero == total {
            // (A non-finite value also takes the rebuild below, which reports it.)
            let mut same = true;
            for (v, &s) in self.val[..total].iter_mut().zip(&self.src[..total]) {
                *v = c[s];
                same &= (*v != 0.0) & (v.abs() < f64::INFINITY);
            }
            if same {
                for (v, &s) in self.t_val[..total].iter_mut().zip(&self.t_src[..total]) {
                    *v = c[s];
                }
                return true;
            }
        }
        // A new pattern: by columns, counting the entries of each row...
        self.row_next.fill(0);
        let mut k = 0;
        for j in 0..n {
            self.start[j] = k;
            for (i, &v) in c[j * m..(j + 1) * m].iter().enumerate() {
                if v != 0.0 {
                    self.row[k] = i as u32;
                    self.col_of[k] = j as u32;
                    self.val[k] = v;
                    self.src[k] = j * m + i;
                    self.row_next[i + 1] += 1;
                    k += 1;
                }
            }
        }
        self.start[n] = k;
        // ... then by rows (a counting sort: columns stay ascending within a row).
        for i in 0..m {
            self.row_next[i + 1] += self.row_next[i];
        }
        for k in 0..self.start[n] {
            let i = self.row[k] as usize;
            let t = self.row_next[i];
            self.row_next[i] += 1;
            (self.t_row[t], self.t_col[t], self.t_val[t], self.t_src[t]) =
                (self.row[k], self.col_of[k], self.val[k], self.src[k]);
        }
        let finite = self.val[..k].iter().all(|v| v.is_finite());
        self.has_pattern = true;
        finite
    }
}

/// [`SparseColumns`] as slices.
#[derive(Clone, Copy)]
struct ColumnsView<'a> {
    start: &'a [usize],
    row: &'a [u32],
    val: &'a [f64],
    t_row: &'a [u32],
    t_col: &'a [u32],
    t_val: &'a [f64],
    /// Row `i` of the row order ends at `t_end[i]` (and starts at `t_end[i − 1]`).
    t_end: &'a [usize],
}

impl<'a> ColumnsView<'a> {
    /// Column `j`: (row indices, values).
    #[inline]
    fn col(self, j: usize) -> (&'a [u32], &'a [f64]) {
        let (a, b) = (self.start[j], self.start[j + 1]);
        (&self.row[a..b], &self.val[a..b])
    }

    /// `out += a cⱼ`.
    #[inline]
    fn axpy(self, j: usize, a: f64, out: &mut [f64]) {
        let (rows, vals) = self.col(j);
        for (&i, &v) in rows.iter().zip(vals) {
            out[i as usize] += a * v;
        }
    }

    /// `r −= C x`, row by row in a register (each `rᵢ` in ascending column order, as column
    /// by column updates would be).
    #[inline]
    fn sub_mul(self, x: &[f64], r: &mut [f64]) {
        let mut t0 = 0;
        for (ri, &t1) in r.iter_mut().zip(self.t_end) {
            let mut acc = *ri;
            for (&j, &v) in self.t_col[t0..t1].iter().zip(&self.t_val[t0..t1]) {
                acc -= x[j as usize] * v;
            }
            *ri = acc;
            t0 = t1;
        }
    }

    /// `z = Cᵀ y`, row by row (each `zⱼ` in ascending row order, as a column's dot product
    /// would be).
    #[inline]
    fn tr_mul(self, y: &[f64], z: &mut [f64]) {
        z.fill(0.0);
        for ((&i, &j), &v) in self.t_row.iter().zip(self.t_col).zip(self.t_val) {
            z[j as usize] += v * y[i as usize];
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
    /// `free[..nfree]`: the free variables, ascending.
    free: Vec<usize>,
    nfree: usize,
    /// `bound[..nbound]`: the variables at a bound (`Lower` or `Upper`, not `Fixed`), ascending.
    bound: Vec<usize>,
    nbound: usize,
    x: Vec<f64>,
    xhat: Vec<f64>,
    /// `Cᵀ y` (or `Cᵀ W r` at the end), length n.
    z: Vec<f64>,
    /// Effective regularization and its reciprocal.
    d: Vec<f64>,
    dinv: Vec<f64>,
    gradient: Vec<f64>,
    /// Cholesky factor of K.
    l: Factor,
    y: Vec<f64>,
    rhs: Vec<f64>,
    v: Vec<f64>,
    residual: DVector<f64>,
    weighted: DVector<f64>,
    /// Column norms of C, length n, and the largest.
    cnorm: Vec<f64>,
    cmax: f64,
    /// The columns of C of the current problem.
    cols: SparseColumns,
    pairs: PairTable,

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
            free: vec![0; n],
            nfree: 0,
            bound: vec![0; n],
            nbound: 0,
            x: vec![0.0; n],
            xhat: vec![0.0; n],
            z: vec![0.0; n],
            d: vec![0.0; n],
            dinv: vec![0.0; n],
            gradient: vec![0.0; n],
            l: Factor::new(m),
            y: vec![0.0; m],
            rhs: vec![0.0; m],
            v: vec![0.0; m],
            residual: DVector::zeros(m),
            weighted: DVector::zeros(m),
            cnorm: vec![0.0; n],
            cmax: 0.0,
            cols: SparseColumns::new(m, n),
            pairs: PairTable::new(m),

            changes: 0,
            has_solution: false,
        }
    }

    /// Forgets the warm start.
    pub fn reset(&mut self) {
        self.has_solution = false;
    }

    /// Checks the input and loads `C`'s nonzeros (the only state it changes, so a failed solve
    /// keeps the warm start).
    fn validate(&mut self, p: &BoxLsq) -> Result<(), QpError> {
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
        fn check(what: &'static str, v: &[f64], ok: impl Fn(f64) -> bool) -> Result<(), QpError> {
            // A branch-free pass first (it vectorizes); the position only on failure.
            if v.iter().fold(true, |all, &x| all & ok(x)) {
                return Ok(());
            }
            match v.iter().position(|&x| !ok(x)) {
                Some(index) => Err(QpError::Invalid { what, index, value: v[index] }),
                None => Ok(()),
            }
        }
        // (Written as plain comparisons, false for NaN, which vectorize: `is_finite` compiles to
        // 64-bit integer compares.)
        let finite = |x: f64| x > f64::NEG_INFINITY && x < f64::INFINITY;
        check("target", p.target, finite)?;
        check("weight", p.weight, |w| w > 0.0 && w < f64::INFINITY)?;
        check("regularization", p.regularization, |d| (0.0..f64::INFINITY).contains(&d))?;
        if !self.cols.load(p.c.as_slice(), m, n) {
            check("C", p.c.as_slice(), finite)?;
        }
        check("lower", p.lower, |l| l < f64::INFINITY)?;
        check("upper", p.upper, |u| u > f64::NEG_INFINITY)?;
        if p.lower.iter().zip(p.upper).fold(false, |any, (l, u)| any | (l > u))
            && let Some(j) = (0..n).find(|&j| p.lower[j] > p.upper[j])
        {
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
        self.regularize(p, opts);
        self.start_active_set(p, opts.warm_start && self.has_solution);
        self.factor(p.weight);
        self.bound_rhs(p.target);
        let (iterations, status) = self.iterate(p, opts);
        if status == QpStatus::Optimal {
            self.polish(p);
        }
        let (value, kkt) = self.finish(p);
        self.has_solution = true;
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

    /// Column norms of `C` and the effective regularization `d` (with its reciprocals): the
    /// floor is δ · max_j w_max ‖c_j‖² = δ · w_max max_j ‖c_j‖² (rounding keeps the order), and
    /// max_j ‖c_j‖ = sqrt(max_j ‖c_j‖²).
    #[inline]
    fn regularize(&mut self, p: &BoxLsq, opts: &QpOptions) {
        let n = self.n;
        let wmax = p.weight.iter().fold(0.0_f64, |a, &b| a.max(b));
        // ‖c_j‖² down the row-ordered nonzeros (a flat loop; each sum in ascending row order).
        let (cols, cnorm) = (self.cols.view(), &mut self.cnorm[..n]);
        cnorm.fill(0.0);
        for (&j, &v) in cols.t_col.iter().zip(cols.t_val) {
            cnorm[j as usize] += v * v;
        }
        let mut max_n2: f64 = 0.0;
        for &n2 in cnorm.iter() {
            if n2 > max_n2 {
                max_n2 = n2;
            }
        }
        for c in cnorm {
            *c = c.sqrt();
        }
        self.cmax = max_n2.sqrt();
        let floor = opts.min_regularization * (wmax * max_n2).max(f64::MIN_POSITIVE);
        for ((d, dinv), &r) in self.d.iter_mut().zip(&mut self.dinv).zip(p.regularization) {
            *d = r.max(floor).max(f64::MIN_POSITIVE);
            *dinv = 1.0 / *d;
        }
    }

    /// A feasible start: `warm`, the previous active set with the previous point clamped into
    /// the new bounds; cold, every variable at its lower bound (else its upper, else free at 0).
    /// Builds the free and bound index lists.
    #[inline]
    fn start_active_set(&mut self, p: &BoxLsq, warm: bool) {
        let n = self.n;
        let (lower, upper) = (&p.lower[..n], &p.upper[..n]);
        let (state, x) = (&mut self.state[..n], &mut self.x[..n]);
        let (free, bound) = (&mut self.free[..n], &mut self.bound[..n]);
        let (mut nfree, mut nbound) = (0, 0);
        for j in 0..n {
            let (l, u) = (lower[j], upper[j]);
            let s = if l == u {
                BoundState::Fixed
            } else if warm {
                match state[j] {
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
            state[j] = s;
            x[j] = match s {
                BoundState::Lower | BoundState::Fixed => l,
                BoundState::Upper => u,
                BoundState::Free => {
                    if warm {
                        x[j].clamp(l, u)
                    } else {
                        0.0_f64.clamp(l, u)
                    }
                }
            };
            // Branch-free list building: write, then count.
            free[nfree] = j;
            bound[nbound] = j;
            nfree += usize::from(s == BoundState::Free);
            nbound += usize::from(matches!(s, BoundState::Lower | BoundState::Upper));
        }
        (self.nfree, self.nbound) = (nfree, nbound);
    }

    /// The active-set iterations: solve the subproblem, step toward it until a bound blocks
    /// (that variable becomes bound), or at a feasible subproblem optimum free the bound variable
    /// with the most wrong-signed multiplier; optimal when there is none. Returns the iteration
    /// count and how it ended.
    #[inline]
    fn iterate(&mut self, p: &BoxLsq, opts: &QpOptions) -> (usize, QpStatus) {
        let mut iterations = 0;
        while iterations < opts.max_iterations {
            iterations += 1;
            self.subproblem(false);
            if let Some((j, s)) = self.step_to_first_block(p) {
                self.bind(p, j, s, opts);
                continue;
            }
            match self.most_violated_bound(opts.tolerance) {
                Some(j) => self.release(p, j, opts),
                None => return (iterations, QpStatus::Optimal),
            }
        }
        (iterations, QpStatus::MaxIterations)
    }

    /// Ratio test: moves the free variables toward the subproblem solution `x̂`, stopping at the
    /// first bound in the way; returns that variable and the bound it hit, if any.
    #[inline]
    fn step_to_first_block(&mut self, p: &BoxLsq) -> Option<(usize, BoundState)> {
        let n = self.n;
        let (lower, upper) = (&p.lower[..n], &p.upper[..n]);
        let (x, xhat, free) = (&mut self.x[..n], &self.xhat[..n], &self.free[..self.nfree]);
        let mut alpha = 1.0;
        let mut blocking = None;
        for &j in free {
            let (xj, xh) = (x[j], xhat[j]);
            if xh < lower[j] && xh < xj {
                let t = (lower[j] - xj) / (xh - xj);
                if t < alpha {
                    alpha = t;
                    blocking = Some((j, BoundState::Lower));
                }
            } else if xh > upper[j] && xh > xj {
                let t = (upper[j] - xj) / (xh - xj);
                if t < alpha {
                    alpha = t;
                    blocking = Some((j, BoundState::Upper));
                }
            }
        }
        let alpha = alpha.max(0.0);
        for &j in free {
            x[j] += alpha * (xhat[j] - x[j]);
        }
        blocking
    }

    /// Variable `j` becomes bound at bound `s`: it now pushes on the right-hand side, and
    /// leaves `K`.
    #[inline]
    fn bind(&mut self, p: &BoxLsq, j: usize, s: BoundState, opts: &QpOptions) {
        self.state[j] = s;
        remove_sorted(&mut self.free, &mut self.nfree, j);
        insert_sorted(&mut self.bound, &mut self.nbound, j);
        let xj = if s == BoundState::Lower { p.lower[j] } else { p.upper[j] };
        self.x[j] = xj;
        if xj != 0.0 {
            self.cols.view().axpy(j, -xj, &mut self.rhs);
        }
        self.change(p.weight, j, false, opts);
    }

    /// At a feasible subproblem optimum: the bound variable whose multiplier has the wrong sign
    /// by the largest margin beyond `tolerance` (relative), if any.
    #[inline]
    fn most_violated_bound(&self, tolerance: f64) -> Option<usize> {
        let n = self.n;
        let ynorm = dot(&self.y, &self.y).sqrt();
        let (x, d, cnorm, state, z) = (&self.x[..n], &self.d[..n], &self.cnorm[..n], &self.state[..n], &self.z[..n]);
        let mut worst = None;
        let mut worst_violation = 0.0;
        for &j in &self.bound[..self.nbound] {
            // g = 2 (dⱼ xⱼ − cⱼᵀ y), its sign flipped at a lower bound: positive is wrong.
            let g = 2.0 * (d[j] * x[j] - z[j]);
            let wrong = if state[j] == BoundState::Lower { -g } else { g };
            // (The scale is positive: a multiplier of the right sign is below any
            // non-negative tolerance without the division.)
            if wrong > 0.0 || tolerance < 0.0 {
                let scale = 2.0 * (cnorm[j] * ynorm + d[j] * x[j].abs()) + f64::MIN_POSITIVE;
                let violation = wrong / scale;
                if violation > tolerance && violation > worst_violation {
                    worst_violation = violation;
                    worst = Some(j);
                }
            }
        }
        worst
    }

    /// Bound variable `j` becomes free: its bound value leaves the right-hand side, and it
    /// enters `K`.
    #[inline]
    fn release(&mut self, p: &BoxLsq, j: usize, opts: &QpOptions) {
        self.state[j] = BoundState::Free;
        remove_sorted(&mut self.bound, &mut self.nbound, j);
        insert_sorted(&mut self.free, &mut self.nfree, j);
        let xj = self.x[j];
        if xj != 0.0 {
            self.cols.view().axpy(j, xj, &mut self.rhs);
        }
        self.change(p.weight, j, true, opts);
    }

    /// A clean final solve at the optimal active set: the right-hand side from scratch (no drift
    /// from the incremental updates), then one step of iterative refinement. When the
    /// incremental right-hand side is the same to the bit (bound values at zero), so is the last
    /// subproblem's `y` and `z = Cᵀ y`, and only `x̂` is recomputed.
    #[inline]
    fn polish(&mut self, p: &BoxLsq) {
        let n = self.n;
        self.v.copy_from_slice(&self.rhs);
        self.bound_rhs(p.target);
        if self.rhs.iter().zip(&self.v).all(|(a, b)| a.to_bits() == b.to_bits()) {
            let (z, d, xhat) = (&self.z[..n], &self.d[..n], &mut self.xhat[..n]);
            for &j in &self.free[..self.nfree] {
                xhat[j] = z[j] / d[j];
            }
        } else {
            self.subproblem(true);
        }
        let (x, xhat) = (&mut self.x[..n], &self.xhat[..n]);
        for &j in &self.free[..self.nfree] {
            x[j] = xhat[j].clamp(p.lower[j], p.upper[j]);
        }
        self.refine(p);
    }

    /// Builds K for the current free set and factors it.
    fn factor(&mut self, weight: &[f64]) {
        let m = self.m;
        // Lower triangle of K = W⁻¹ + Σ_F cⱼ cⱼᵀ / dⱼ over the nonzeros of each free column.
        let (cols, dinv) = (self.cols.view(), &self.dinv[..self.n]);
        let (k, end) = (&mut self.l.a[..m * m], &mut self.l.end[..m]);
        k.fill(0.0);
        for i in 0..m {
            k[i * m + i] = 1.0 / weight[i];
        }
        for (i, e) in end.iter_mut().enumerate() {
            *e = i + 1;
        }
        // Each column's pairs (a ≤ b of its nonzeros) come from a table by nonzero count, so
        // there is one loop per column (short loops of varying length mispredict).
        let pairs = &self.pairs;
        for &j in &self.free[..self.nfree] {
            let (rows, vals) = cols.col(j);
            let p = rows.len();
            let inv = dinv[j];
            for &(a, b) in &pairs.list[pairs.start[p]..pairs.start[p + 1]] {
                let (ra, rb) = (rows[a as usize] as usize, rows[b as usize] as usize);
                k[ra * m + rb] += vals[b as usize] * (vals[a as usize] * inv);
            }
            if let Some(&last) = rows.last() {
                for &r in rows {
                    end[r as usize] = end[r as usize].max(last as usize + 1);
                }
            }
        }
        self.l.factor();
        self.changes = 0;
    }

    /// Adds (`enter`) or removes variable `j` from K's factor.
    fn change(&mut self, weight: &[f64], j: usize, enter: bool, opts: &QpOptions) {
        self.changes += 1;
        if self.changes >= opts.refactor_every {
            self.factor(weight);
            return;
        }
        let (rows, vals) = self.cols.view().col(j);
        // A zero column leaves K unchanged.
        let (Some(&first), Some(&last)) = (rows.first(), rows.last()) else { return };
        let s = 1.0 / self.d[j].sqrt();
        let v = &mut self.v[..self.m];
        v.fill(0.0);
        for (&i, &c) in rows.iter().zip(vals) {
            v[i as usize] = c * s;
        }
        let (k0, end) = (first as usize, last as usize + 1);
        let ok = if enter { self.l.update(v, k0, end) } else { self.l.downdate(v, k0, end) };
        if !ok {
            self.factor(weight);
        }
    }

    /// `rhs = τ − C_B x_B` from scratch.
    fn bound_rhs(&mut self, target: &[f64]) {
        let (cols, x, state, rhs) = (self.cols.view(), &self.x[..self.n], &self.state[..self.n], &mut self.rhs[..]);
        rhs.copy_from_slice(target);
        for j in 0..self.n {
            if state[j] != BoundState::Free && x[j] != 0.0 {
                cols.axpy(j, -x[j], rhs);
            }
        }
    }

    /// Solves the equality subproblem for the current free set: `K y = τ − C_B x_B`, then
    /// `z = Cᵀ y` and `x̂_F = z_F / d_F`. During the iterations `x̂` is only a direction and
    /// multiplies by `1 / dⱼ`; the `exact` solve divides.
    fn subproblem(&mut self, exact: bool) {
        self.y.copy_from_slice(&self.rhs);
        self.l.solve(&mut self.y);
        self.cols.view().tr_mul(&self.y, &mut self.z);
        let (z, xhat, free) = (&self.z[..self.n], &mut self.xhat[..self.n], &self.free[..self.nfree]);
        if exact {
            let d = &self.d[..self.n];
            for &j in free {
                xhat[j] = z[j] / d[j];
            }
        } else {
            let dinv = &self.dinv[..self.n];
            for &j in free {
                xhat[j] = z[j] * dinv[j];
            }
        }
    }

    /// Iterative refinement of the free variables at the final active set: one correction of
    /// the dual system with the explicit residual (`e = τ − C x − W⁻¹ y`, `K δy = e`).
    fn refine(&mut self, p: &BoxLsq) {
        let (m, n) = (self.m, self.n);
        let cols = self.cols.view();
        let rhs = &mut self.rhs[..m];
        rhs.copy_from_slice(p.target);
        cols.sub_mul(&self.x, rhs);
        let y = &mut self.y[..m];
        for i in 0..m {
            rhs[i] -= y[i] / p.weight[i];
        }
        let v = &mut self.v[..m];
        v.copy_from_slice(rhs);
        self.l.solve(v);
        for (y, v) in y.iter_mut().zip(v.iter()) {
            *y += v;
        }
        cols.tr_mul(y, &mut self.z);
        let (x, z, d) = (&mut self.x[..n], &self.z[..n], &self.d[..n]);
        for &j in &self.free[..self.nfree] {
            x[j] = (z[j] / d[j]).clamp(p.lower[j], p.upper[j]);
        }
    }

    /// Explicit residual, weighted residual and gradient at the final point; returns the
    /// value (from the explicit residual) and the KKT residual.
    fn finish(&mut self, p: &BoxLsq) -> (f64, f64) {
        let (m, n) = (self.m, self.n);
        let cols = self.cols.view();
        let residual = &mut self.residual.as_mut_slice()[..m];
        residual.copy_from_slice(p.target);
        cols.sub_mul(&self.x, residual);
        let weighted = &mut self.weighted.as_mut_slice()[..m];
        for i in 0..m {
            weighted[i] = p.weight[i] * residual[i];
        }
        let residual_value = (0..m).map(|i| p.weight[i] * residual[i] * residual[i]).sum::<f64>();
        cols.tr_mul(weighted, &mut self.z);
        let (gradient, x, z, state) = (&mut self.gradient[..n], &self.x[..n], &self.z[..n], &self.state[..n]);
        let (lower, upper, reg) = (&p.lower[..n], &p.upper[..n], &p.regularization[..n]);
        // One pass for the gradient, the effort term of the value (summed in the same order as
        // a separate sum) and the KKT residual: largest violation of free-variable
        // stationarity, multiplier sign and feasibility. The gradient terms are all divided by
        // the same `scale > 0`, and rounding keeps the order, so the largest is divided once
        // at the end.
        let mut effort = 0.0;
        let mut worst_g: f64 = 0.0;
        let mut worst: f64 = 0.0;
        for j in 0..n {
            let g = 2.0 * (reg[j] * x[j] - z[j]);
            gradient[j] = g;
            effort += reg[j] * x[j] * x[j];
            let v = match state[j] {
                // Free variables are stationary up to the regularization floor.
                BoundState::Free => {
                    if reg[j] > 0.0 {
                        g.abs()
                    } else {
                        0.0
                    }
                }
                BoundState::Lower => -g,
                BoundState::Upper => g,
                BoundState::Fixed => 0.0,
            };
            // (No NaN here: a plain comparison, not `f64::max`, keeps the loop free of a
            // dependency chain.)
            if v > worst_g {
                worst_g = v;
            }
            let over = (lower[j] - x[j]).max(x[j] - upper[j]);
            if over > 0.0 {
                worst = worst.max(over / (1.0 + x[j].abs()));
            }
        }
        let scale = 2.0 * self.weighted.norm() * self.cmax + 1.0;
        (residual_value + effort, worst.max(worst_g / scale))
    }
}

/// For every count `p ≤ m` of nonzeros in a column, the index pairs `(a, b)`, `a ≤ b < p`
/// (ordered by `b`, then `a`, so that consecutive pairs touch different entries).
#[derive(Debug, Clone)]
struct PairTable {
    /// Count `p` is `list[start[p]..start[p + 1]]`.
    start: Vec<usize>,
    list: Vec<(u32, u32)>,
}

impl PairTable {
    fn new(m: usize) -> Self {
        let mut start = Vec::with_capacity(m + 2);
        let mut list = Vec::with_capacity((0..=m).map(|p| p * (p + 1) / 2).sum());
        for p in 0..=m {
            start.push(list.len());
            for b in 0..p {
                for a in 0..=b {
                    list.push((a as u32, b as u32));
                }
            }
        }
        start.push(list.len());
        Self { start, list }
    }
}

/// Removes `j` from the ascending `list[..*len]`.
fn remove_sorted(list: &mut [usize], len: &mut usize, j: usize) {
    if let Ok(k) = list[..*len].binary_search(&j) {
        list.copy_within(k + 1..*len, k);
        *len -= 1;
    }
}

/// Inserts `j` into the ascending `list[..*len]` (`list` has room for every variable).
fn insert_sorted(list: &mut [usize], len: &mut usize, j: usize) {
    if let Err(k) = list[..*len].binary_search(&j) {
        list.copy_within(k..*len, k + 1);
        list[k] = j;
        *len += 1;
    }
}

/// `a · b` over equal-length slices (written to vectorize).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let (ac, bc) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ar, br) = (ac.remainder(), bc.remainder());
    for (x, y) in ac.zip(bc) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ar.iter().zip(br) {
        s += x * y;
    }
    s
}

/// A lower Cholesky factor `L` (`n × n`, column-major; the upper triangle is unused) with the
/// reciprocals of its diagonal and, per column, a bound on its nonzero rows. K is sparse for a
/// musculoskeletal model (coordinates no muscle or contact couples), and so is `L`: every
/// loop over a column stops at `end`.
#[derive(Debug, Clone)]
struct Factor {
    n: usize,
    a: Vec<f64>,
    /// `1 / L_kk`.
    inv_diag: Vec<f64>,
    /// `L_ik = 0` for `i ≥ end[k]` (`end[k] > k`).
    end: Vec<usize>,
}

impl Factor {
    fn new(n: usize) -> Self {
        Self { n, a: vec![0.0; n * n], inv_diag: vec![0.0; n], end: (1..=n).collect() }
    }

    /// Factors in place the SPD matrix held in `a`'s lower triangle (with `end` bounding its
    /// columns' nonzeros). Right-looking, so every access is down a column; a zero multiplier
    /// skips its column update.
    fn factor(&mut self) {
        let n = self.n;
        let (a, inv_diag, ends) = (&mut self.a[..n * n], &mut self.inv_diag[..n], &mut self.end[..n]);
        for j in 0..n {
            let (left, right) = a.split_at_mut((j + 1) * n);
            let colj = &mut left[j * n..];
            let end = ends[j];
            let d = colj[j].max(f64::MIN_POSITIVE).sqrt();
            let inv = 1.0 / d;
            colj[j] = d;
            inv_diag[j] = inv;
            for x in &mut colj[j + 1..end] {
                *x *= inv;
            }
            let colj = &colj[..end];
            for (k, colk) in (j + 1..end).zip(right.chunks_exact_mut(n)) {
                let akj = colj[k];
                if akj == 0.0 {
                    continue;
                }
                for (x, &l) in colk[k..end].iter_mut().zip(&colj[k..]) {
                    *x -= l * akj;
                }
                ends[k] = ends[k].max(end);
            }
        }
    }

    /// Solves `L Lᵀ x = b` in place.
    fn solve(&self, b: &mut [f64]) {
        let n = self.n;
        let (a, inv, ends, b) = (&self.a[..n * n], &self.inv_diag[..n], &self.end[..n], &mut b[..n]);
        // L y = b.
        for k in 0..n {
            let yk = b[k] * inv[k];
            b[k] = yk;
            let end = ends[k];
            let col = &a[k * n + k + 1..k * n + end];
            for (x, &c) in b[k + 1..end].iter_mut().zip(col) {
                *x -= c * yk;
            }
        }
        // Lᵀ x = y.
        for i in (0..n).rev() {
            let end = ends[i];
            let col = &a[i * n + i + 1..i * n + end];
            let mut s = 0.0;
            for (&c, &x) in col.iter().zip(&b[i + 1..end]) {
                s += c * x;
            }
            b[i] = (b[i] - s) * inv[i];
        }
    }

    /// `L Lᵀ + v vᵀ` (v is overwritten; its nonzeros lie in `k0..end`).
    fn update(&mut self, v: &mut [f64], k0: usize, end: usize) -> bool {
        self.rotate(v, k0, end, 1.0)
    }

    /// `L Lᵀ − v vᵀ` (v is overwritten; its nonzeros lie in `k0..end`); `false` if the result
    /// would not be positive definite.
    fn downdate(&mut self, v: &mut [f64], k0: usize, end: usize) -> bool {
        self.rotate(v, k0, end, -1.0)
    }

    /// The rank-1 update (`sign = 1`) or downdate (`sign = −1`).
    fn rotate(&mut self, v: &mut [f64], k0: usize, mut vend: usize, sign: f64) -> bool {
        let n = self.n;
        let mut k = k0;
        // Past `vend` v is zero: the remaining rotations are identities.
        while k < vend {
            let vk = v[k];
            // A zero entry is an identity rotation.
            if vk == 0.0 {
                k += 1;
                continue;
            }
            let col = &mut self.a[k * n..(k + 1) * n];
            let lkk = col[k];
            let r2 = lkk * lkk + sign * (vk * vk);
            if sign < 0.0 && r2 <= 1e-14 * lkk * lkk {
                return false;
            }
            let r = r2.sqrt();
            // One division per column: 1 / L_kk is kept.
            let (inv_lkk, inv_r) = (self.inv_diag[k], 1.0 / r);
            let c = r * inv_lkk;
            let s = vk * inv_lkk;
            let cinv = lkk * inv_r;
            let ss = sign * s;
            col[k] = r;
            self.inv_diag[k] = inv_r;
            let end = self.end[k].max(vend);
            self.end[k] = end;
            vend = end;
            for (x, vi) in col[k + 1..end].iter_mut().zip(&mut v[k + 1..end]) {
                let lik = (*x + ss * *vi) * cinv;
                *x = lik;
                *vi = c * *vi - s * lik;
            }
            k += 1;
        }
        true
    }
}
