//! The gradient's last link: from each frame's `∂/∂(q, v, a)` to the spline control points and
//! the duration variable.

use nalgebra::DVector;
use sinew_solver::motion::Motion;

use super::problem::{DURATION_RANGE, FrameSlot, Problem};

impl Problem {
    /// Writes `∂ total/∂x` into `g`: each frame's state gradient (times its quadrature weight)
    /// through the B-spline weights of the four control points that frame touches, and for the
    /// duration the velocities and accelerations at fixed phase, the slide speeds (`slide_t` =
    /// `Σ w_s h r·(r + b)`, so `∂slide/∂T = −2 slide_t / T`) and the tempo term, through
    /// `T = T₀ exp(ρ tanh x_T)`.
    pub(super) fn chain_to_variables(
        &self,
        x: &DVector<f64>,
        motion: &Motion,
        frames: &[FrameSlot],
        slide_t: f64,
        log_ratio: f64,
        g: &mut DVector<f64>,
    ) {
        let nq = self.model.nq();
        let n = self.n_control;
        let t = motion.duration;
        g.fill(0.0);
        let mut dt_sum = 0.0;
        for (i, slot) in frames.iter().enumerate() {
            let hi = self.quadrature(i);
            let sw = motion.weights(self.phases[i]);
            let fg = slot.problem.gradient();
            let gs = g.as_mut_slice();
            for c in 0..nq {
                let (gq, gv, ga) = (hi * fg.dq[c], hi * fg.dv[c], hi * fg.da[c]);
                for j in 0..4 {
                    gs[c * n + sw.first + j] += sw.value[j] * gq + sw.velocity[j] * gv + sw.acceleration[j] * ga;
                }
                let (dv, da) = motion.duration_sensitivity(slot.v[c], slot.a[c]);
                dt_sum += gv * dv + ga * da;
            }
        }
        // A coupled coordinate's control points are `slope` times its independent one's.
        for k in self.model.couplers() {
            let (d, i) = (k.dependent.index(), k.independent.index());
            for r in 0..n {
                let gd = std::mem::take(&mut g[d * n + r]);
                g[i * n + r] += k.slope * gd;
            }
        }
        if self.options.optimize_duration {
            let w_tempo = self.options.weights.tempo;
            let d_total_dt = -2.0 * slide_t / t + dt_sum + 2.0 * w_tempo * log_ratio / t;
            let th = x[n * nq].tanh();
            g[n * nq] = d_total_dt * t * DURATION_RANGE * (1.0 - th * th);
        }
    }
}
