//! L-BFGS over the spacetime variables (argmin, Moré–Thuente line search), with an observer
//! that sees every iterate and may stop the run.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use argmin::core::{
    CostFunction, Executor, Gradient, KV, State, TerminationReason, observers::Observe, observers::ObserverMode,
};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use nalgebra::DVector;
use serde::{Deserialize, Serialize};
use sinew_solver::motion::Motion;

use super::SpacetimeError;
use super::objective::Terms;
use super::problem::Problem;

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
    /// No step lowers the objective although the Gauss–Newton model still promises a decrease:
    /// the objective is not smooth at this point (a muscle's force–velocity curve at zero speed,
    /// a muscle or contact switching between free and bounded). Not converged; the best iterate
    /// is returned.
    Stalled,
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

/// Minimizes the problem's total from `x0` with the optimizer of its options
/// ([`super::Method`]: Gauss–Newton by default, or L-BFGS); every iterate goes to `observer`.
/// Never fails: a run that cannot go on returns its best iterate with the reason.
///
/// # Errors
/// [`SpacetimeError`] only if the start itself cannot be evaluated.
pub fn optimize(problem: &Problem, x0: &DVector<f64>, observer: &mut dyn Observer) -> Result<Solution, SpacetimeError> {
    match problem.options.method {
        super::Method::GaussNewton => super::gauss_newton::optimize(problem, x0, observer),
        super::Method::Lbfgs => optimize_lbfgs(problem, x0, observer),
    }
}

/// L-BFGS on the diagonally scaled variables.
fn optimize_lbfgs(
    problem: &Problem,
    x0: &DVector<f64>,
    observer: &mut dyn Observer,
) -> Result<Solution, SpacetimeError> {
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
    let outcome = (|| -> Result<Option<TerminationReason>, argmin::core::Error> {
        let linesearch = MoreThuenteLineSearch::new().with_c(1e-4, 0.9)?;
        let solver = LBFGS::new(linesearch, o.memory.max(1))
            .with_tolerance_grad(o.gradient_tolerance * gy0.norm())?
            .with_tolerance_cost(o.cost_tolerance * before.total.abs())?;
        let res = Executor::new(&objective, solver)
            .configure(|s| s.param(y0.clone()).max_iters(o.max_iterations as u64))
            .add_observer(Queue(shared.clone()), ObserverMode::Always)
            .run()?;
        Ok(res.state().get_termination_reason().cloned())
    })();
    // The last iterate(s) not shown yet.
    let _ = objective.flush();
    let sh = lock(&shared);
    let iterations = sh.history.len().saturating_sub(1) as u64;
    // An error raised inside the objective ends the run through the line search; the shared
    // flags say what really happened, and argmin's typed reason the rest.
    let (status, reason) = match outcome {
        _ if sh.stopped => (Status::Cancelled, "stopped by the observer".to_string()),
        _ if sh.error.is_some() => (Status::Failed, sh.error.clone().unwrap_or_default()),
        Ok(Some(r)) => (status_of(&r), r.text().to_string()),
        Ok(None) => (Status::Failed, "the solver ended without a reason".to_string()),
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

/// How an argmin termination reason reads as a [`Status`]: L-BFGS exits on its own
/// (`SolverExit`) only when the line search fails.
fn status_of(reason: &TerminationReason) -> Status {
    match reason {
        TerminationReason::SolverConverged | TerminationReason::TargetCostReached => Status::Converged,
        TerminationReason::MaxItersReached | TerminationReason::Timeout => Status::MaxIterations,
        TerminationReason::Interrupt => Status::Cancelled,
        TerminationReason::SolverExit(_) => Status::Failed,
    }
}

/// Observer that never stops.
pub fn no_observer() -> impl Observer {
    |_: &Iterate| Control::Continue
}
