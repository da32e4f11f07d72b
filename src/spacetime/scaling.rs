//! Diagonal preconditioning of the spacetime variables.

use nalgebra::{DMatrix, DVector};
use sinew_model::Model;
use sinew_solver::motion::Motion;

use super::options::{SpacetimeOptions, World};
use super::problem::DURATION_RANGE;

/// Diagonal preconditioning: for control point `k` of coordinate `c`, `1/√H` with the
/// Gauss–Newton estimate `H = Σᵢ 2hᵢ (M_cc² (∂q̈/∂P)² + (w_t + φ_c) (∂q/∂P)²)` (`φ_c` the foot
/// terms' curvature, half the contact points planted; `M_cc` the joint-space
/// mass at the motion's middle frame: inverse dynamics dominates the curvature of `J`, and the
/// masses differ by six orders between the pelvis and the toes); the duration's likewise from
/// `∂τ/∂T ≈ −2 M q̈ / T`.
pub(super) fn diagonal_scaling(
    model: &Model,
    world: &World,
    start: &Motion,
    phases: &[f64],
    options: &SpacetimeOptions,
) -> DVector<f64> {
    let nq = model.nq();
    let n = start.n_control();
    let t = start.duration;
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    start.eval(0.5 * t, &mut q, &mut v, &mut a);
    let mut d = sinew_dynamics::DerivativeData::new(model);
    let env = sinew_dynamics::Environment { gravity: world.gravity, loads: &[], bands: &world.bands };
    let (_, _, m) = sinew_dynamics::rnea_derivatives(model, &mut d, &q, &v, &a, &env);
    let mass: Vec<f64> = (0..nq).map(|c| m[(c, c)].abs().max(1e-6)).collect();
    // The foot terms' curvature per coordinate: Σ over contact points of the weight times the
    // squared Jacobian entries (vertical for plant and ground, horizontal for slide, whose
    // finite difference over Δt doubles and divides by Δt²).
    let nf = phases.len();
    #[allow(clippy::cast_precision_loss)]
    let dt = t / (nf - 1) as f64;
    let kin = &d.dynamics.kin;
    let mut jac = DMatrix::zeros(3, nq);
    let mut foot = vec![0.0; nq];
    let w = &options.weights;
    for cp in model.contact_points() {
        let p = sinew_model::kinematics::body_point_in_world(kin, cp.body, &cp.location);
        sinew_dynamics::contact::point_jacobian(model, kin, cp.body, &p, &mut jac, 0);
        for c in 0..nq {
            foot[c] += 0.5 * (w.plant + w.ground) * jac[(1, c)] * jac[(1, c)]
                + 0.5 * 4.0 * w.slide / (dt * dt) * (jac[(0, c)] * jac[(0, c)] + jac[(2, c)] * jac[(2, c)]);
        }
    }
    let mut h = DVector::zeros(n * nq + usize::from(options.optimize_duration));
    let mut h_t = 0.0;
    for (i, &p) in phases.iter().enumerate() {
        let hi = if i == 0 || i == nf - 1 { 0.5 * dt } else { dt };
        let sw = start.weights(p);
        start.eval(p * t, &mut q, &mut v, &mut a);
        for c in 0..nq {
            for j in 0..4 {
                let acc = mass[c] * sw.acceleration[j];
                h[c * n + sw.first + j] += 2.0 * hi * (acc * acc + (w.tracking + foot[c]) * sw.value[j] * sw.value[j]);
            }
            let dtau = mass[c] * 2.0 * a[c] / t;
            h_t += 2.0 * hi * dtau * dtau;
        }
    }
    if options.optimize_duration {
        // dT/dx_T = ρ T at x_T = 0.
        let dtdx = DURATION_RANGE * t;
        h[n * nq] = h_t * dtdx * dtdx;
    }
    h.map(|x| 1.0 / x.max(1e-12).sqrt())
}
