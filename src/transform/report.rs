//! What a transformation reports: every pass with its terms, iterations, status and the
//! result's signature (saved as JSON by `sinew transform --report`).

use serde::{Deserialize, Serialize};

use super::conditions::Conditions;
use super::signature::Signature;
use crate::spacetime::{Solution, Status, Terms};

/// One optimization pass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PassReport {
    /// "first pass", "second pass" or "repetition k".
    pub name: String,
    /// Terms before.
    pub before: Terms,
    /// Terms after.
    pub after: Terms,
    /// Iterations.
    pub iterations: u64,
    /// Objective evaluations.
    pub evaluations: usize,
    /// How it ended.
    pub status: Status,
    /// Why.
    pub reason: String,
    /// Wall time \[s\].
    pub seconds: f64,
    /// `J` at every iteration.
    pub j_history: Vec<f64>,
    /// The result's signature.
    pub signature: Signature,
    /// Mean remaining active capacity over the muscles at the start of the pass (1 rested).
    pub mean_capacity: f64,
    /// Smallest remaining capacity of any muscle at the start of the pass.
    pub min_capacity: f64,
}

/// What a transformation reports (saved as JSON by `sinew transform --report`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformReport {
    /// The conditions.
    pub conditions: Conditions,
    /// Signature of the input motion.
    pub input: Signature,
    /// Every pass in order.
    pub passes: Vec<PassReport>,
    /// Total wall time \[s\].
    pub seconds: f64,
}

impl TransformReport {
    /// The first pass, if it ran.
    #[must_use]
    pub fn first_pass(&self) -> Option<&PassReport> {
        self.passes.iter().find(|p| p.name == "first pass")
    }

    /// The last pass (the result).
    #[must_use]
    pub fn last(&self) -> Option<&PassReport> {
        self.passes.last()
    }
}

pub(super) fn pass_report(
    name: &str,
    sol: &Solution,
    signature: Signature,
    mean_capacity: f64,
    min_capacity: f64,
) -> PassReport {
    PassReport {
        name: name.to_string(),
        before: sol.before,
        after: sol.after,
        iterations: sol.iterations,
        evaluations: sol.evaluations,
        status: sol.status.clone(),
        reason: sol.reason.clone(),
        seconds: sol.seconds,
        j_history: sol.history.iter().map(|t| t.j).collect(),
        signature,
        mean_capacity,
        min_capacity,
    }
}
