//! Foot contact: where the contact points are, which touch the ground, their Jacobians, the
//! linearized friction cone, and the derivative of the contact generalized force.
//!
//! The ground is the plane `y = 0` with normal `+y` (OpenSim's convention), whatever the
//! direction of gravity.

use nalgebra::{DMatrix, Vector3};
use sinew_model::model::AxisDriver;
use sinew_model::{BodyId, Model};

use crate::spatial::Motion;

/// Thresholds that decide whether a contact point touches the ground.
///
/// A point touches when its height is at most `max_height` and its speed relative to the
/// ground surface, `|v_point − belt|`, at most `max_speed` (both must hold): a foot resting on
/// the floor is low and nearly still, a swinging foot passing close to the floor is fast.
/// Defaults: 6 cm, 0.5 m/s and a still floor (`belt` zero). Speed is the sharper test: in the
/// CMU walk mapped onto gait2392 the planted foot's points move at 0.02–0.25 m/s and the swing
/// foot's at 1.5–4 m/s, while the planted points sit 0–5.7 cm above `y = 0` (the capture floor,
/// marker placement and the foot model do not agree to the centimetre). On a treadmill the
/// belt carries the planted foot backwards at the running speed: give the belt's velocity
/// (`sinew::contact_plan` estimates it from the stance feet) rather than raising `max_speed`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactThresholds {
    /// Largest height above the ground \[m\].
    pub max_height: f64,
    /// Largest speed relative to the ground surface (the belt) \[m/s\].
    pub max_speed: f64,
    /// Velocity of the ground surface in ground \[m/s\]: a treadmill belt's (horizontal,
    /// `y = 0`), zero over ground. Optional in files (default zero).
    #[serde(default)]
    pub belt: [f64; 3],
}

impl Default for ContactThresholds {
    fn default() -> Self {
        Self { max_height: 0.06, max_speed: 0.5, belt: [0.0; 3] }
    }
}

impl ContactThresholds {
    /// The belt velocity as a vector in ground \[m/s\].
    #[must_use]
    pub fn belt_velocity(&self) -> Vector3<f64> {
        Vector3::from(self.belt)
    }

    /// Whether a point at `position` moving at `velocity` (ground \[m, m/s\]) touches: height
    /// at most `max_height`, speed relative to the belt at most `max_speed`.
    #[must_use]
    pub fn touches(&self, position: &Vector3<f64>, velocity: &Vector3<f64>) -> bool {
        position.y <= self.max_height && (velocity - self.belt_velocity()).norm() <= self.max_speed
    }
}

/// One contact point at the current state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPointState {
    /// Position in ground \[m\].
    pub position: Vector3<f64>,
    /// Velocity in ground \[m/s\].
    pub velocity: Vector3<f64>,
    /// Whether it touches the ground under the thresholds.
    pub touching: bool,
}

/// Position and velocity of every contact point of the model (after kinematics in `kin`) and
/// whether each touches. Writes into `out` (resized to the number of contact points).
pub fn contact_states(
    model: &Model,
    kin: &sinew_model::Data,
    v: &[f64],
    thresholds: &ContactThresholds,
    out: &mut Vec<ContactPointState>,
) {
    out.clear();
    for cp in model.contact_points() {
        let pose = &kin.world_from_body[cp.body.index()];
        let p = pose.rotation * cp.location + pose.translation.vector;
        let vel = point_velocity(model, kin, cp.body, &p, v);
        let touching = thresholds.touches(&p, &vel);
        out.push(ContactPointState { position: p, velocity: vel, touching });
    }
}

/// Velocity in ground \[m/s\] of the point `p` (ground) moving with `body`.
#[must_use]
pub fn point_velocity(
    model: &Model,
    kin: &sinew_model::Data,
    body: BodyId,
    p: &Vector3<f64>,
    v: &[f64],
) -> Vector3<f64> {
    let mut vel = Vector3::zeros();
    for j in model.joints_between(BodyId::GROUND, body) {
        let joint = &model.joints()[j.index()];
        for c in joint.q_start..joint.q_start + joint.nq {
            vel += (kin.coord_angular[c].cross(p) + kin.coord_linear0[c]) * v[c];
        }
    }
    vel
}

/// The translational Jacobian `J_c = ∂p/∂q` (3 × nv) of the point `p` (ground) moving with
/// `body`, written into rows `row..row + 3` of `out` (other entries of those rows are zeroed).
pub fn point_jacobian(
    model: &Model,
    kin: &sinew_model::Data,
    body: BodyId,
    p: &Vector3<f64>,
    out: &mut DMatrix<f64>,
    row: usize,
) {
    for c in 0..model.nv() {
        for k in 0..3 {
            out[(row + k, c)] = 0.0;
        }
    }
    for j in model.joints_between(BodyId::GROUND, body) {
        let joint = &model.joints()[j.index()];
        for c in joint.q_start..joint.q_start + joint.nq {
            let col = kin.coord_angular[c].cross(p) + kin.coord_linear0[c];
            for k in 0..3 {
                out[(row + k, c)] = col[k];
            }
        }
    }
}

/// A linearized friction cone: `edges` unit directions `(μ cos θₖ, 1, μ sin θₖ)/√(1 + μ²)`,
/// `θₖ = 2πk/edges`, around the ground normal `+y`. A contact force is `Σ λₖ eₖ` with
/// `λₖ ≥ 0`, which keeps it inside the cone `|f_t| ≤ μ f_n` (inscribed pyramid).
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionCone {
    /// Friction coefficient μ (default 0.8, shoe on floor).
    pub mu: f64,
    /// Edge directions (unit, ground frame).
    pub edges: Vec<Vector3<f64>>,
}

impl FrictionCone {
    /// A cone with `n_edges ≥ 3` edges (default choice in Sinew: 4, the square pyramid).
    ///
    /// # Panics
    /// If `n_edges < 3` or `mu` is negative or not finite (a programming error, not user data:
    /// conditions are validated where they are read).
    #[must_use]
    pub fn new(mu: f64, n_edges: usize) -> Self {
        assert!(n_edges >= 3 && mu.is_finite() && mu >= 0.0, "friction cone needs >= 3 edges and mu >= 0");
        let norm = (1.0 + mu * mu).sqrt();
        let edges = (0..n_edges)
            .map(|k| {
                #[allow(clippy::cast_precision_loss)]
                let th = 2.0 * std::f64::consts::PI * k as f64 / n_edges as f64;
                Vector3::new(mu * th.cos(), 1.0, mu * th.sin()) / norm
            })
            .collect();
        Self { mu, edges }
    }
}

impl Default for FrictionCone {
    fn default() -> Self {
        Self::new(0.8, 4)
    }
}

/// Joint-internal derivative of a coordinate's motion-subspace column, `∂S_c/∂q_k` for `c` and
/// `k` of the same joint, in ground (Plücker at the origin).
pub fn same_joint_column_derivative(model: &Model, kin: &sinew_model::Data, jk: usize, c: usize, k: usize) -> Motion {
    let joint = &model.joints()[jk];
    let vals = &kin.axis_values[jk];
    let u = &kin.joint_rotation_axes[jk];
    let drives = |i: usize, coord: usize| matches!(joint.axes[i].driver, AxisDriver::Coordinate { coordinate, .. } if coordinate.index() == coord);
    // ∂u₂/∂q_k = f₁' [1 ∈ k] u₁ × u₂; ∂u₃/∂q_k = f₁' [1 ∈ k] u₁ × u₃ + f₂' [2 ∈ k] u₂ × u₃.
    let d1k = if drives(0, k) { vals[0].d1 } else { 0.0 };
    let d2k = if drives(1, k) { vals[1].d1 } else { 0.0 };
    let du = [Vector3::zeros(), u[0].cross(&u[1]) * d1k, u[0].cross(&u[2]) * d1k + u[1].cross(&u[2]) * d2k];
    let mut w = Vector3::zeros();
    let mut dw = Vector3::zeros();
    for i in 0..3 {
        if drives(i, c) {
            w += u[i] * vals[i].d1;
            dw += du[i] * vals[i].d1;
            if drives(i, k) {
                dw += u[i] * vals[i].d2;
            }
        }
    }
    let mut dvc = Vector3::zeros();
    let mut vk = Vector3::zeros();
    for i in 3..6 {
        let t = joint.axes[i].direction;
        if drives(i, c) && drives(i, k) {
            dvc += t * vals[i].d2;
        }
        if drives(i, k) {
            vk += t * vals[i].d1;
        }
    }
    let p = kin.joint_translation[jk];
    // S_c in F at F's origin: (w, v_c − w × p); differentiate, then move to ground.
    let dl = dvc - dw.cross(&p) - w.cross(&vk);
    let f = &kin.world_from_parent_frame[jk];
    let ww = f.rotation * dw;
    Motion { w: ww, v: f.rotation * dl + f.translation.vector.cross(&ww) }
}

/// `∂(J_cᵀ f)/∂q` (nv × nv) for a force `f` (ground, held fixed) applied at the point of
/// `body` currently at `p` (ground): the configuration dependence of a contact's generalized
/// force for fixed contact weights. Entry `(c, k)` is `f · ∂J_c(p)/∂q_k`; it is non-zero only
/// where both coordinates move the body. Accumulates into `out`.
pub fn add_contact_force_derivative(
    model: &Model,
    kin: &sinew_model::Data,
    body: BodyId,
    p: &Vector3<f64>,
    f: &Vector3<f64>,
    out: &mut DMatrix<f64>,
) {
    let chain = model.joints_between(BodyId::GROUND, body);
    for (ic, jc) in chain.iter().enumerate() {
        let joint_c = &model.joints()[jc.index()];
        for c in joint_c.q_start..joint_c.q_start + joint_c.nq {
            let sc = Motion { w: kin.coord_angular[c], v: kin.coord_linear0[c] };
            for (ik, jk) in chain.iter().enumerate() {
                let joint_k = &model.joints()[jk.index()];
                for k in joint_k.q_start..joint_k.q_start + joint_k.nq {
                    let sk = Motion { w: kin.coord_angular[k], v: kin.coord_linear0[k] };
                    // How S_c changes with q_k: ancestors turn it, the own joint changes it.
                    let dsc = match ik.cmp(&ic) {
                        std::cmp::Ordering::Less => sk.cross_motion(&sc),
                        std::cmp::Ordering::Equal => same_joint_column_derivative(model, kin, jk.index(), c, k),
                        std::cmp::Ordering::Greater => Motion::ZERO,
                    };
                    // The point moves with every joint of the chain.
                    let dp = sk.at_point(p);
                    let d = dsc.at_point(p) + sc.w.cross(&dp);
                    out[(c, k)] += f.dot(&d);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_edges_are_unit_and_on_the_cone() {
        let cone = FrictionCone::new(0.7, 6);
        for e in &cone.edges {
            assert!((e.norm() - 1.0).abs() < 1e-15);
            let tangential = (e.x * e.x + e.z * e.z).sqrt();
            assert!((tangential / e.y - 0.7).abs() < 1e-14);
        }
    }

    #[test]
    fn the_speed_test_is_relative_to_the_belt() {
        let still = ContactThresholds::default();
        let belt = ContactThresholds { belt: [-3.0, 0.0, 0.0], ..still };
        let low = Vector3::new(0.1, 0.02, 0.0);
        let carried = Vector3::new(-3.1, 0.05, 0.0);
        // A foot carried backwards by a 3 m/s belt is planted on the belt, not on a floor.
        assert!(!still.touches(&low, &carried));
        assert!(belt.touches(&low, &carried));
        // A foot still in the room slides on the belt.
        assert!(still.touches(&low, &Vector3::zeros()));
        assert!(!belt.touches(&low, &Vector3::zeros()));
        // Height still decides.
        assert!(!belt.touches(&Vector3::new(0.0, 0.07, 0.0), &carried));
    }

    #[test]
    fn files_without_a_belt_still_read_and_unknown_fields_do_not() {
        let t: ContactThresholds = serde_json::from_str(r#"{"max_height":0.05,"max_speed":0.4}"#).unwrap();
        assert_eq!(t, ContactThresholds { max_height: 0.05, max_speed: 0.4, belt: [0.0; 3] });
        let t: ContactThresholds =
            serde_json::from_str(r#"{"max_height":0.05,"max_speed":0.4,"belt":[-2.5,0,0]}"#).unwrap();
        assert_eq!(t.belt, [-2.5, 0.0, 0.0]);
        assert!(serde_json::from_str::<ContactThresholds>(r#"{"max_height":0.05,"max_speed":0.4,"x":1}"#).is_err());
    }
}
