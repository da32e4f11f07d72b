//! Recursive Newton–Euler inverse dynamics over OpenSim custom joints, in ground (world) frame.
//!
//! `τ = M(q) a + C(q, v) v + g(q) − Σ Jᵀ f_ext`. Custom joints have a configuration-dependent
//! motion subspace (rotation axes that turn with the preceding rotations, spline-coupled
//! translations); their velocity-product ("bias") acceleration includes the splines' second
//! derivatives and the turning of the axes, handled exactly.

use nalgebra::{DVector, Vector3};
use sinew_model::{Model, forward_kinematics, model::AxisDriver};

use crate::loads::Environment;
use crate::spatial::{Force, Inertia, Motion};

/// Per-evaluation scratch and results for the dynamics algorithms (one per thread).
#[derive(Debug, Clone)]
pub struct Data {
    /// Kinematics scratch (body poses, motion-subspace columns, muscle geometry).
    pub kin: sinew_model::Data,
    /// Spatial velocity of every body in ground (index by body; ground is zero).
    pub velocity: Vec<Motion>,
    /// Spatial acceleration of every body in ground, offset by −gravity (Featherstone's trick:
    /// ground "accelerates" upward at −g).
    pub acceleration: Vec<Motion>,
    /// Spatial inertia of every body in ground.
    pub inertia: Vec<Inertia>,
    /// Per body: the wrench its inbound joint transmits to it (whole subtree), in ground.
    pub joint_force: Vec<Force>,
    /// Per body: the external wrench on it this frame (loads and bands), in ground.
    pub external_force: Vec<Force>,
    /// Generalized forces, `nv` \[N·m for rotational, N for translational coordinates\].
    pub tau: DVector<f64>,
    nq: usize,
}

impl Data {
    /// Scratch sized for `model`.
    #[must_use]
    pub fn new(model: &Model) -> Self {
        let nb = model.nbodies();
        Self {
            kin: sinew_model::Data::new(model),
            velocity: vec![Motion::ZERO; nb],
            acceleration: vec![Motion::ZERO; nb],
            inertia: vec![Inertia { mass: 0.0, com: Vector3::zeros(), inertia_com: nalgebra::Matrix3::zeros() }; nb],
            joint_force: vec![Force::ZERO; nb],
            external_force: vec![Force::ZERO; nb],
            tau: DVector::zeros(model.nv()),
            nq: model.nq(),
        }
    }

    /// The wrench the root joint transmits from ground to the whole body \[N·m, N\] at the
    /// ground origin: what the environment must supply (after the external loads).
    #[must_use]
    pub fn root_wrench(&self, model: &Model) -> Force {
        let mut w = Force::ZERO;
        for j in model.joints().iter().filter(|j| j.parent.index() == 0) {
            w += self.joint_force[j.child.index()];
        }
        w
    }
}

/// Velocity and acceleration of `M` relative to `F` (in `F`, Plücker at `F`'s origin): the
/// joint's motion-subspace terms `S q̇`, `S q̈` plus its velocity-product ("bias") term, which
/// has the splines' `f'' q̇²` and the turning of axes 2 and 3 with the rotations before them.
/// Only the driven axes contribute.
#[inline]
fn joint_motion(model: &Model, data: &sinew_model::Data, k: usize, v: &[f64], a: &[f64]) -> (Motion, Motion) {
    let joint = &model.joints()[k];
    let vals = &data.axis_values[k];
    let u = &data.joint_rotation_axes[k];
    let mut omega = Vector3::zeros();
    let mut alpha = Vector3::zeros();
    let mut pdot = Vector3::zeros();
    let mut pddot = Vector3::zeros();
    for (i, axis) in joint.axes.iter().enumerate() {
        if let AxisDriver::Coordinate { coordinate, .. } = axis.driver {
            let c = coordinate.index();
            let qd = v[c];
            // θ̇ (or ṗ) = f' q̇ and θ̈ (or p̈) = f' q̈ + f'' q̇² of this axis.
            let rate = vals[i].d1 * qd;
            let accel = vals[i].d1 * a[c] + vals[i].d2 * qd * qd;
            if i < 3 {
                // Axis i turns with the rotations before it: α += ω_before × u_i θ̇_i.
                alpha += u[i] * accel + omega.cross(&u[i]) * rate;
                omega += u[i] * rate;
            } else {
                pdot += axis.direction * rate;
                pddot += axis.direction * accel;
            }
        }
    }
    let p = data.joint_translation[k];
    (
        Motion { w: omega, v: pdot - omega.cross(&p) },
        Motion { w: alpha, v: pddot - alpha.cross(&p) - omega.cross(&pdot) },
    )
}

/// Transforms a motion given in frame `F` (Plücker at `F`'s origin) to ground.
#[inline]
fn motion_to_world(f: &nalgebra::IsometryMatrix3<f64>, m: &Motion) -> Motion {
    let w = f.rotation * m.w;
    Motion { w, v: f.rotation * m.v + f.translation.vector.cross(&w) }
}

/// Inverse dynamics: the generalized forces that produce accelerations `a` at `(q, v)` under
/// `env` (gravity, point loads, bands). Results (also velocities, accelerations, joint
/// wrenches) stay in `data`; the return value is `data.tau`.
///
/// The first six entries for gait2392 are the pelvis coordinates: the wrench the environment
/// must supply, in generalized coordinates (`Data::root_wrench` gives it as a spatial force).
///
/// # Panics
/// On wrong lengths of `q`, `v`, `a` or a `data` of another model (broken invariants).
pub fn rnea<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    env: &Environment,
) -> &'d DVector<f64> {
    assert!(data.nq == model.nq(), "Data was built for another model");
    assert!(v.len() == model.nv() && a.len() == model.nv(), "v or a has the wrong length");
    forward_kinematics(model, &mut data.kin, q);
    compute_external(model, data, env);
    data.velocity[0] = Motion::ZERO;
    data.acceleration[0] = Motion { w: Vector3::zeros(), v: -env.gravity };
    // Forward pass: velocities, accelerations, body wrenches.
    for (k, joint) in model.joints().iter().enumerate() {
        let (p, b) = (joint.parent.index(), joint.child.index());
        let kin = &data.kin;
        // Relative motion of the joint, to ground; the parent's velocity turns it (v_p × S q̇).
        let (dv_f, da_f) = joint_motion(model, kin, k, v, a);
        let world_from_f = &kin.world_from_parent_frame[k];
        let dv = motion_to_world(world_from_f, &dv_f);
        let vp = data.velocity[p];
        let vb = vp + dv;
        let ab = data.acceleration[p] + motion_to_world(world_from_f, &da_f) + vp.cross_motion(&dv);
        data.velocity[b] = vb;
        data.acceleration[b] = ab;
        // Body inertia in ground.
        let body = &model.bodies()[b];
        let pose = &kin.world_from_body[b];
        let r = pose.rotation.matrix();
        let inertia = Inertia {
            mass: body.mass,
            com: pose.rotation * body.mass_center + pose.translation.vector,
            inertia_com: r * body.inertia * r.transpose(),
        };
        data.inertia[b] = inertia;
        data.joint_force[b] = inertia.apply(&ab) + vb.cross_force(&inertia.apply(&vb)) - data.external_force[b];
    }
    // Backward pass: project onto the joint columns, accumulate into the parent.
    for (k, joint) in model.joints().iter().enumerate().rev() {
        let b = joint.child.index();
        let fb = data.joint_force[b];
        for c in joint.q_start..joint.q_start + joint.nq {
            let s = Motion { w: data.kin.coord_angular[c], v: data.kin.coord_linear0[c] };
            data.tau[c] = s.dot(&fb);
        }
        let p = joint.parent.index();
        if p != 0 {
            data.joint_force[p] += fb;
        }
        let _ = k;
    }
    &data.tau
}

/// External wrenches per body from the environment (after `forward_kinematics`).
fn compute_external(model: &Model, data: &mut Data, env: &Environment) {
    data.external_force.fill(Force::ZERO);
    for l in env.loads {
        data.external_force[l.body.index()] += Force::at_point(&l.force, &l.point, &l.torque);
    }
    for band in env.bands {
        let p = sinew_model::kinematics::body_point_in_world(&data.kin, band.body, &band.attachment);
        let f = band.force_at(&p);
        data.external_force[band.body.index()] += Force::at_point(&f, &p, &Vector3::zeros());
    }
    let _ = model;
}

/// Centre of mass, momentum and their rates after [`rnea`] (true accelerations, gravity
/// offset removed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Momentum {
    /// Total mass \[kg\].
    pub mass: f64,
    /// Centre of mass in ground \[m\].
    pub com: Vector3<f64>,
    /// Centre-of-mass velocity \[m/s\].
    pub com_velocity: Vector3<f64>,
    /// Linear momentum \[kg·m/s\].
    pub linear: Vector3<f64>,
    /// Angular momentum about the centre of mass \[kg·m²/s\].
    pub angular: Vector3<f64>,
    /// Rate of linear momentum \[N\].
    pub linear_rate: Vector3<f64>,
    /// Rate of angular momentum about the centre of mass \[N·m\].
    pub angular_rate: Vector3<f64>,
}

/// Momentum quantities from the velocities and accelerations [`rnea`] left in `data`.
#[must_use]
pub fn momentum(model: &Model, data: &Data, gravity: &Vector3<f64>) -> Momentum {
    let mut mass = 0.0;
    let mut mc = Vector3::zeros();
    let mut h = Force::ZERO;
    let mut hdot = Force::ZERO;
    let offset = Motion { w: Vector3::zeros(), v: -gravity };
    for b in 1..model.nbodies() {
        let i = &data.inertia[b];
        mass += i.mass;
        mc += i.com * i.mass;
        let vb = data.velocity[b];
        h += i.apply(&vb);
        hdot += i.apply(&(data.acceleration[b] - offset)) + vb.cross_force(&i.apply(&vb));
    }
    let com = if mass > 0.0 { mc / mass } else { Vector3::zeros() };
    Momentum {
        mass,
        com,
        com_velocity: if mass > 0.0 { h.f / mass } else { Vector3::zeros() },
        linear: h.f,
        angular: h.moment_about(&com),
        linear_rate: hdot.f,
        angular_rate: hdot.moment_about(&com),
    }
}
