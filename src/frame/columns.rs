//! The columns of `C = [A, J_cᵀ E]`, their bounds and regularization: the muscle part and the
//! contact part of the per-frame problem.

use nalgebra::DMatrix;
use sinew_model::Model;

use super::FrameOptions;

/// The smallest strength multiplier the effort divides by: a muscle at zero strength has no
/// capacity (its bounds hold it at its passive force), and its effort weight stays finite.
const MIN_EFFORT_STRENGTH: f64 = 1e-2;

/// The parts of a frame's problem that contact columns fill.
pub(super) struct ContactColumns<'a> {
    pub c: &'a mut DMatrix<f64>,
    pub lower: &'a mut [f64],
    pub upper: &'a mut [f64],
    pub reg: &'a mut [f64],
}

/// Writes one contact point's cone-edge columns `J_cᵀ eₖ` (from rows `row..row + 3` of `jac`)
/// starting at column `base`, with bounds `0 ≤ λ < ∞` when it may push; zero columns fixed at
/// 0 otherwise.
pub(super) fn fill_contact_columns(
    cols: ContactColumns,
    jac: &DMatrix<f64>,
    row: usize,
    base: usize,
    options: &FrameOptions,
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
/// (after the muscle capacities) and the strength multipliers `strength`.
///
/// A muscle's effort is `ε (f / (s F0))²`: its force over the largest isometric force it has
/// left (strength or fatigue `s` applied), the activation it would need at its optimal length
/// (Crowninshield & Brand 1981 with exponent 2: muscle stress over a weakened cross-section).
/// So a weakened muscle costs more for the same force, and the optimum shifts load off it.
#[allow(clippy::too_many_arguments)]
pub(super) fn fill_muscle_columns(
    model: &Model,
    kin: &sinew_model::Data,
    strength: &[f64],
    options: &FrameOptions,
    c: &mut DMatrix<f64>,
    lower: &mut [f64],
    upper: &mut [f64],
    reg: &mut [f64],
) {
    let nm = model.nmuscles();
    c.columns_mut(0, nm).copy_from(&kin.moment_arm);
    for m in 0..nm {
        let f0 = model.muscles()[m].hill.max_isometric_force * strength[m].max(MIN_EFFORT_STRENGTH);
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
