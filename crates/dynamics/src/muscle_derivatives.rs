//! Exact configuration derivatives of muscle lengthening speeds: the weighted Hessian-vector
//! product of the musculotendon lengths, `∇_q Σ_m w_m L̇_m(q, u)`.
//!
//! The Hessian is symmetric, so `∇_q (∇_q L · u)` is the rate of `∇_q L` along `q̇ = u`: the
//! moment-arm formula differentiated in time, term by term. For a segment `p1 → p2` with length
//! `ℓ` and direction `e`, a coordinate `c` moving `p2` but not `p1` contributes `S_c · F` to
//! `∂L/∂q_c` (`S_c` its motion column, `F = (p2 × e, e)` the unit pull at `p2` as a wrench),
//! one moving `p1` only `−S_c · (p1 × e, e)`. Its rate is `Ṡ_c · F + S_c · Ḟ`, with
//! `ė = (I − eeᵀ)(ṗ2 − ṗ1)/ℓ` and `Ṡ_c = V_parent ×m S_c` plus the change of `S_c` inside its
//! own joint. A moving point adds `±e · R_b ∂local/∂q` and its rate.

use nalgebra::Vector3;
use sinew_model::model::{AxisDriver, PointKind};
use sinew_model::{BodyId, Model};

use crate::spatial::{Force, Motion};

/// Scratch for [`add_muscle_speed_gradient`], sized for one model (one per thread).
#[derive(Debug, Clone)]
pub struct MuscleDerivativeData {
    nq: usize,
    nm: usize,
    /// Spatial velocity of every body for the generalized velocity `u` (ground, at the origin).
    body_velocity: Vec<Motion>,
    /// Per coordinate `c` of joint `j`: `Ṡ_c = V(parent of j) ×m S_c + Σ_{k ∈ j} (∂S_c/∂q_k) u_k`.
    column_rate: Vec<Motion>,
    /// Joints that lie between the bodies of two points of one muscle (only their coordinates'
    /// column rates are used).
    crossed_joints: Vec<usize>,
    /// Per path point: its slot in `moving` if it is a moving point, else `NOT_MOVING`.
    moving_slot: Vec<usize>,
    /// The moving points' location-function derivatives at `q`.
    moving: Vec<MovingPoint>,
    /// Per coordinate: the muscles that cross it ([`Model::crossed_coordinates`]), ascending.
    crossing: Vec<Vec<usize>>,
    /// Scratch: a unit generalized velocity (`nv`).
    unit: Vec<f64>,
    /// Per muscle: whether its path wraps (its derivatives come from [`WrappedScratch`]).
    wrapped: Vec<bool>,
    /// Scratch for the wrapped muscles' derivatives (`None` for a model without wraps).
    fd: Option<Box<WrappedScratch>>,
}

/// The wrapped muscles' length Hessians come from central differences of their exact moment
/// arms (a named shortcut: the tangent points' motion on the surface is not differentiated a
/// second time): `H u = −(r(q + h u) − r(q − h u)) / 2h` with `q` moved by [`WRAPPED_STEP`].
#[derive(Debug, Clone)]
struct WrappedScratch {
    kin: sinew_model::Data,
    q: Vec<f64>,
    zero: Vec<f64>,
    /// The wrapped muscles' moment arms at `q + h u`, `nv` per wrapped muscle.
    plus: Vec<f64>,
    /// The wrapped muscles, ascending.
    muscles: Vec<usize>,
    /// Per coordinate: whether a wrapped muscle crosses it.
    crossed: Vec<bool>,
    /// Per coordinate: the wrapped muscles that cross it (ascending).
    crossing: Vec<Vec<usize>>,
    /// The muscles one central difference evaluates (capacity: all wrapped muscles).
    subset: Vec<usize>,
    /// Per muscle of the model: its slot in `muscles` (`NOT_WRAPPED` if it does not wrap).
    slot_of: Vec<usize>,
    /// Per muscle of the model: whether its path has more than one wrap (its lengthening speed
    /// is then not quite `−r·u`, see [`add_wrapped_speed_gradient`]).
    multi_wrap: Vec<bool>,
    /// Per slot: the coordinates the muscle crosses (ascending), the only ones its moment arms
    /// and their derivatives can be non-zero at.
    crossed_of: Vec<Vec<usize>>,
    /// Per slot: `∂r_b/∂q_a` over its crossed coordinates (`a`, `b` their positions in
    /// `crossed_of`, row-major), by central differences at `jacobian_at`.
    jacobian: Vec<Vec<f64>>,
    /// Per slot: `∂L/∂q_a` over its crossed coordinates by the same central differences (under
    /// OpenSim's tangents not quite `−r`).
    length_gradient: Vec<Vec<f64>>,
    /// Per slot: the length at the last `+h` step.
    plus_length: Vec<f64>,
    /// The pose the Jacobians were taken at, and per slot whether its Jacobian is taken there.
    jacobian_at: Vec<f64>,
    jacobian_taken: Vec<bool>,
}

const NOT_WRAPPED: usize = usize::MAX;

/// The largest change of a coordinate in the central differences of a wrapped path's moment
/// arms \[rad or m\]: small against the curvature of the path, large against rounding (the
/// error is about 1e-10 of the Hessian).
pub const WRAPPED_STEP: f64 = 1e-6;

const NOT_MOVING: usize = usize::MAX;

/// A moving point at the current `q`.
#[derive(Debug, Clone, Copy, Default)]
struct MovingPoint {
    /// Path point index.
    point: usize,
    /// Coordinate of each body-frame location component.
    coords: [usize; 3],
    /// First derivative of each component \[m per unit coordinate\].
    d1: [f64; 3],
    /// Second derivative of each component \[m per unit coordinate²\].
    d2: [f64; 3],
    /// Velocity of the location in its body for `u`, in ground axes \[m/s\].
    local_velocity: Vector3<f64>,
}

impl MuscleDerivativeData {
    /// Scratch sized for `model`.
    #[must_use]
    pub fn new(model: &Model) -> Self {
        let mut crossed = vec![false; model.joints().len()];
        let points = model.path_points();
        for (m, muscle) in model.muscles().iter().enumerate() {
            // Any two points of a muscle may become neighbours when conditional points switch.
            for a in &points[muscle.points.clone()] {
                for b in &points[muscle.points.clone()] {
                    for j in model.joints_between(a.body, b.body) {
                        crossed[j.index()] = true;
                    }
                }
            }
            let bodies = model.path_bodies(sinew_model::MuscleId(m));
            for &a in &bodies {
                for &b in &bodies {
                    for j in model.joints_between(a, b) {
                        crossed[j.index()] = true;
                    }
                }
            }
        }
        let mut moving_slot = vec![NOT_MOVING; points.len()];
        let mut moving = Vec::new();
        for (i, p) in points.iter().enumerate() {
            if matches!(p.kind, PointKind::Moving(_)) {
                moving_slot[i] = moving.len();
                moving.push(MovingPoint { point: i, ..MovingPoint::default() });
            }
        }
        let mut crossing = vec![Vec::new(); model.nq()];
        for m in 0..model.nmuscles() {
            for c in model.crossed_coordinates(sinew_model::MuscleId(m)) {
                crossing[c.index()].push(m);
            }
        }
        let wrapped: Vec<bool> = model.muscles().iter().map(|m| !m.wraps.is_empty()).collect();
        let fd = wrapped.iter().any(|w| *w).then(|| {
            let muscles: Vec<usize> = (0..wrapped.len()).filter(|&m| wrapped[m]).collect();
            // The coordinates a wrapped muscle's derivatives are differenced in: those it
            // crosses, and for a path with two or more wraps every coordinate above its bodies
            // too (under OpenSim's tangents such a path's first wrap sees the second's points
            // where they were cached, so its moment arms have micrometre-sized entries about the
            // hip and the root that the per-frame problem uses).
            let multi_wrap: Vec<bool> = model.muscles().iter().map(|m| m.wraps.len() > 1).collect();
            let crossed_of: Vec<Vec<usize>> = muscles
                .iter()
                .map(|&m| {
                    let id = sinew_model::MuscleId(m);
                    let mut c: Vec<usize> = model.crossed_coordinates(id).iter().map(|c| c.index()).collect();
                    if multi_wrap[m] {
                        // Rotations only: moving the whole path along a line changes none of
                        // its geometry.
                        for b in model.path_bodies(id) {
                            c.extend(model.coordinates_between(BodyId(0), b).iter().copied().filter(|&k| {
                                model.coordinates()[k].motion_type == sinew_model::spec::MotionType::Rotational
                            }));
                        }
                    }
                    c.sort_unstable();
                    c.dedup();
                    c
                })
                .collect();
            let mut crossed = vec![false; model.nv()];
            let mut crossing_wrapped = vec![Vec::new(); model.nv()];
            for (k, &m) in muscles.iter().enumerate() {
                for &c in &crossed_of[k] {
                    crossed[c] = true;
                    crossing_wrapped[c].push(m);
                }
            }
            let mut slot_of = vec![NOT_WRAPPED; wrapped.len()];
            for (k, &m) in muscles.iter().enumerate() {
                slot_of[m] = k;
            }
            Box::new(WrappedScratch {
                crossed,
                crossing: crossing_wrapped,
                subset: Vec::with_capacity(muscles.len()),
                slot_of,
                multi_wrap,
                jacobian: crossed_of.iter().map(|c| vec![0.0; c.len() * c.len()]).collect(),
                length_gradient: crossed_of.iter().map(|c| vec![0.0; c.len()]).collect(),
                plus_length: vec![0.0; muscles.len()],
                crossed_of,
                jacobian_at: vec![f64::NAN; model.nq()],
                jacobian_taken: vec![false; muscles.len()],
                kin: sinew_model::Data::new(model),
                q: vec![0.0; model.nq()],
                zero: vec![0.0; model.nv()],
                plus: vec![0.0; model.nv() * muscles.len()],
                muscles,
            })
        });
        Self {
            crossing,
            wrapped,
            fd,
            unit: vec![0.0; model.nv()],
            nq: model.nq(),
            nm: model.nmuscles(),
            body_velocity: vec![Motion::ZERO; model.nbodies()],
            column_rate: vec![Motion::ZERO; model.nq()],
            crossed_joints: (0..crossed.len()).filter(|&j| crossed[j]).collect(),
            moving_slot,
            moving,
        }
    }

    /// The muscles that cross coordinate `c` (ascending): the only ones whose lengths, and so
    /// whose length derivatives, depend on `q_c`.
    ///
    /// # Panics
    /// If `c` is not a coordinate of the model.
    #[must_use]
    pub fn muscles_crossing(&self, c: usize) -> &[usize] {
        &self.crossing[c]
    }
}

/// `∇_q Σ_m w_m · L̇_m(q, u)`, where `L̇_m(q, u) = (∂L_m/∂q) · u = −(A(q)ᵀ u)_m` is muscle `m`'s
/// lengthening speed \[m/s\] for the generalized velocity `u` (len nv, rad/s or m/s), with
/// weights `w` (len nm). Accumulates (adds) into `out` (len nv, `w`-units · m/s per rad or per
/// m); equivalently `out_i += Σ_m w_m Σ_j (∂²L_m/∂q_i∂q_j) u_j`. Exact and allocation-free
/// for unwrapped paths; a wrapped path's part comes from central differences of its lengthening
/// speed in each coordinate it crosses (two muscle-kinematics evaluations each, [`WRAPPED_STEP`]).
///
/// `kin` must hold [`sinew_model::muscle_kinematics`] at `q` (for any velocity); `q` is needed
/// again for the moving points' second derivatives. Conditional points keep their current
/// activity. Muscles with `w_m = 0` cost nothing.
///
/// # Panics
/// On wrong lengths of `q`, `u`, `w` or `out`, or a `data` built for another model.
pub fn add_muscle_speed_gradient(
    model: &Model,
    kin: &sinew_model::Data,
    data: &mut MuscleDerivativeData,
    q: &[f64],
    u: &[f64],
    w: &[f64],
    out: &mut [f64],
) {
    add_speed_gradient(model, kin, data, q, u, w, out, false);
}

/// `−∇_q Σ_m w_m r_m(q)·u`, the gradient of the moment arms' work on `u` (len nv) with weights
/// `w` (len nm), added into `out` (len nv): [`add_muscle_speed_gradient`] for every path whose
/// lengthening speed is `−r·u` (all but those with two or more wraps under OpenSim's tangents,
/// whose speed is not quite that: here their moment arms' own central differences are taken,
/// the derivative of the columns `A = r` the per-frame problem uses).
///
/// # Panics
/// As [`add_muscle_speed_gradient`].
pub fn add_moment_arm_gradient(
    model: &Model,
    kin: &sinew_model::Data,
    data: &mut MuscleDerivativeData,
    q: &[f64],
    u: &[f64],
    w: &[f64],
    out: &mut [f64],
) {
    add_speed_gradient(model, kin, data, q, u, w, out, true);
}

#[allow(clippy::too_many_arguments)]
fn add_speed_gradient(
    model: &Model,
    kin: &sinew_model::Data,
    data: &mut MuscleDerivativeData,
    q: &[f64],
    u: &[f64],
    w: &[f64],
    out: &mut [f64],
    moment_arms: bool,
) {
    let nv = model.nv();
    check(model, data, q, w, nv);
    assert!(u.len() == nv && out.len() == nv, "u or out has the wrong length");
    prepare_pose(model, data, q);
    prepare_velocity(model, kin, data, u);
    if let Some(fd) = data.fd.as_deref_mut() {
        add_wrapped_speed_gradient(model, fd, q, u, w, out, moment_arms);
    }
    let data = &*data;
    for (m, &wm) in w.iter().enumerate() {
        if !data.wrapped[m] {
            add_muscle(model, kin, data, u, wm, m, out);
        }
    }
}

/// The wrapped muscles' part of [`add_muscle_speed_gradient`]: `out_i += Σ_m w_m ∂L̇_m(q, u)/∂q_i`.
/// A path with one wrap has `L̇ = −r(q)·u` exactly, so its part is `−w_m u·∂r_m/∂q_i` from the
/// moment arms' central differences ([`wrapped_jacobian`], shared with the length Hessian at the
/// same pose). A path with two or more wraps: central differences of the lengthening speed
/// itself in each coordinate it crosses (under OpenSim's tangents such a path's speed is not
/// quite `−r·u`: the derivative is that of the speed the capacities use).
fn add_wrapped_speed_gradient(
    model: &Model,
    fd: &mut WrappedScratch,
    q: &[f64],
    u: &[f64],
    w: &[f64],
    out: &mut [f64],
    moment_arms: bool,
) {
    let nv = model.nv();
    if !fd.muscles.iter().any(|&m| w[m] != 0.0) {
        return;
    }
    // From the moment arms' Jacobian: every wrapped muscle for `moment_arms`, else those whose
    // speed is `−r·u`.
    let by_jacobian = |fd: &WrappedScratch, m: usize| w[m] != 0.0 && (moment_arms || !fd.multi_wrap[m]);
    if fd.muscles.iter().any(|&m| by_jacobian(fd, m)) {
        // Taken out for the call (no copy: the closure reads it while `fd` is borrowed).
        let multi = std::mem::take(&mut fd.multi_wrap);
        wrapped_jacobian(model, fd, q, &|m| w[m] != 0.0 && (moment_arms || !multi[m]));
        fd.multi_wrap = multi;
        for (k, &m) in fd.muscles.iter().enumerate() {
            if !by_jacobian(fd, m) {
                continue;
            }
            let cross = &fd.crossed_of[k];
            let n = cross.len();
            let jac = &fd.jacobian[k];
            for (a, &i) in cross.iter().enumerate() {
                let d: f64 = cross.iter().enumerate().map(|(b, &c)| u[c] * jac[a * n + b]).sum();
                out[i] -= w[m] * d;
            }
        }
    }
    if moment_arms || !fd.muscles.iter().any(|&m| w[m] != 0.0 && fd.multi_wrap[m]) {
        return;
    }
    for i in 0..nv {
        if !fd.crossed[i] {
            continue;
        }
        // Only the weighted wrapped muscles that cross `q_i` have a speed that depends on it.
        fd.subset.clear();
        fd.subset.extend(fd.crossing[i].iter().copied().filter(|&m| w[m] != 0.0 && fd.multi_wrap[m]));
        if fd.subset.is_empty() {
            continue;
        }
        let mut sum = 0.0;
        for sign in [1.0, -1.0] {
            fd.q.copy_from_slice(q);
            fd.q[i] = q[i] + sign * WRAPPED_STEP;
            sinew_model::kinematics::wrapped_muscle_kinematics(model, &mut fd.kin, &fd.q, u, &fd.subset);
            sum += sign * fd.subset.iter().map(|&m| w[m] * fd.kin.mt_speed[m]).sum::<f64>();
        }
        out[i] += sum / (2.0 * WRAPPED_STEP);
    }
}

/// The wrapped muscles' moment-arm Jacobians `∂r_m/∂q` at `q` by central differences (two
/// evaluations per crossed coordinate, each moving it by [`WRAPPED_STEP`]), for the muscles
/// that `want` names whose Jacobian was not taken at this very pose yet: the speed gradients and
/// the length Hessian of one pose share them.
fn wrapped_jacobian(model: &Model, fd: &mut WrappedScratch, q: &[f64], want: &dyn Fn(usize) -> bool) {
    if fd.jacobian_at.as_slice() != q {
        fd.jacobian_taken.fill(false);
        fd.jacobian_at.copy_from_slice(q);
    }
    let needed = |fd: &WrappedScratch, m: usize| want(m) && !fd.jacobian_taken[fd.slot_of[m]];
    let nv = model.nv();
    for i in 0..nv {
        if !fd.crossed[i] {
            continue;
        }
        fd.subset.clear();
        for &m in &fd.crossing[i] {
            if needed(fd, m) {
                fd.subset.push(m);
            }
        }
        if fd.subset.is_empty() {
            continue;
        }
        for (sign, store) in [(1.0, true), (-1.0, false)] {
            fd.q.copy_from_slice(q);
            fd.q[i] = q[i] + sign * WRAPPED_STEP;
            sinew_model::kinematics::wrapped_muscle_kinematics(model, &mut fd.kin, &fd.q, &fd.zero, &fd.subset);
            for &m in &fd.subset {
                let k = fd.slot_of[m];
                let column = fd.kin.moment_arm.column(m);
                let plus = &mut fd.plus[k * nv..(k + 1) * nv];
                if store {
                    plus.copy_from_slice(column.as_slice());
                    fd.plus_length[k] = fd.kin.mt_length[m];
                    continue;
                }
                let cross = &fd.crossed_of[k];
                let n = cross.len();
                let Ok(a) = cross.binary_search(&i) else { continue };
                for (b, &c) in cross.iter().enumerate() {
                    fd.jacobian[k][a * n + b] = (plus[c] - column[c]) / (2.0 * WRAPPED_STEP);
                }
                fd.length_gradient[k][a] = (fd.plus_length[k] - fd.kin.mt_length[m]) / (2.0 * WRAPPED_STEP);
            }
        }
    }
    for (k, &m) in fd.muscles.iter().enumerate() {
        if want(m) {
            fd.jacobian_taken[k] = true;
        }
    }
}

/// The wrapped muscles' part of a length-Hessian column `j`: `out −= Σ_m w_m ∂r_m/∂q_j`, the
/// column of the torques' pose Jacobian at fixed forces (for a wrapped path under OpenSim's
/// tangents `∂r/∂q` is not quite symmetric, and this is the column that Jacobian needs), over
/// the wrapped muscles in `only` (ascending, those that cross `j`), from
/// [`wrapped_jacobian`] at `q`.
fn add_wrapped(
    model: &Model,
    fd: &mut WrappedScratch,
    q: &[f64],
    j: usize,
    w: &[f64],
    only: &[usize],
    out: &mut [f64],
) {
    if !only.iter().any(|&m| w[m] != 0.0 && fd.slot_of[m] != NOT_WRAPPED) {
        return;
    }
    wrapped_jacobian(model, fd, q, &|m| w[m] != 0.0);
    for &m in only {
        let k = fd.slot_of[m];
        if w[m] == 0.0 || k == NOT_WRAPPED {
            continue;
        }
        let cross = &fd.crossed_of[k];
        let n = cross.len();
        let Ok(a) = cross.binary_search(&j) else { continue };
        let jac = &fd.jacobian[k];
        for (b, &c) in cross.iter().enumerate() {
            out[c] -= w[m] * jac[a * n + b];
        }
    }
}

/// `out += Σ_m w_m (∂L_m/∂q + r_m)` over the wrapped muscles: what a wrapped length's gradient
/// adds to `−Σ_m w_m r_m`, the gradient through the lengths that takes `∂L/∂q = −r` (exact for
/// straight and shortest-path segments; under OpenSim's tangents the moment arms are not quite
/// the length's derivative — by micrometres over one wrap, by half about the knee for Rajagopal
/// 2016's gastrocnemii over two — and a capacity's length sensitivity then needs the length's
/// own). `∂L/∂q` comes from the central differences
/// the wrapped Jacobians take ([`WRAPPED_STEP`]), shared with them at the same pose. `kin`
/// must hold [`sinew_model::muscle_kinematics`] at `q`; `w` is per muscle (`nm`), `out` per
/// coordinate (`nv`).
///
/// # Panics
/// On wrong lengths of `q`, `w` or `out`, or a `data` built for another model.
pub fn add_wrapped_length_correction(
    model: &Model,
    kin: &sinew_model::Data,
    data: &mut MuscleDerivativeData,
    q: &[f64],
    w: &[f64],
    out: &mut [f64],
) {
    let Some(fd) = checked_wrapped(model, data, q, w, out) else { return };
    if !fd.muscles.iter().any(|&m| w[m] != 0.0) {
        return;
    }
    wrapped_jacobian(model, fd, q, &|m| w[m] != 0.0);
    for (k, &m) in fd.muscles.iter().enumerate() {
        if w[m] == 0.0 {
            continue;
        }
        for (a, &i) in fd.crossed_of[k].iter().enumerate() {
            out[i] += w[m] * (fd.length_gradient[k][a] + kin.moment_arm[(i, m)]);
        }
    }
}

/// `out += Σ_m w_m (∂L̇_m/∂u + r_m)` over the paths with two or more wraps: what their speed's
/// own velocity coefficients add to `−Σ_m w_m r_m`, the gradient through the speeds that takes
/// `∂L̇/∂u = −r` (exact for every other path; under OpenSim's tangents such a path's speed is
/// not quite `−r·u`, by about 0.04 % on Rajagopal 2016's gastrocnemii). The speed is linear
/// in `u`, so its coefficient on coordinate `c` is the speed at the unit velocity of `c`, one
/// evaluation of the weighted paths per coordinate they are differenced in. `w` is per muscle
/// (`nm`), `out` per coordinate (`nv`).
///
/// # Panics
/// On wrong lengths of `q`, `w` or `out`, or a `data` built for another model.
pub fn add_wrapped_speed_correction(
    model: &Model,
    kin: &sinew_model::Data,
    data: &mut MuscleDerivativeData,
    q: &[f64],
    w: &[f64],
    out: &mut [f64],
) {
    let nv = model.nv();
    let Some(fd) = checked_wrapped(model, data, q, w, out) else { return };
    if !fd.muscles.iter().any(|&m| w[m] != 0.0 && fd.multi_wrap[m]) {
        return;
    }
    fd.q.copy_from_slice(q);
    for i in 0..nv {
        if !fd.crossed[i] {
            continue;
        }
        fd.subset.clear();
        fd.subset.extend(fd.crossing[i].iter().copied().filter(|&m| w[m] != 0.0 && fd.multi_wrap[m]));
        if fd.subset.is_empty() {
            continue;
        }
        fd.zero[i] = 1.0;
        sinew_model::kinematics::wrapped_muscle_kinematics(model, &mut fd.kin, &fd.q, &fd.zero, &fd.subset);
        fd.zero[i] = 0.0;
        for &m in &fd.subset {
            out[i] += w[m] * (fd.kin.mt_speed[m] + kin.moment_arm[(i, m)]);
        }
    }
}

/// The wrapped paths' scratch after the argument checks of the wrapped corrections (`None`
/// for a model without wraps).
fn checked_wrapped<'a>(
    model: &Model,
    data: &'a mut MuscleDerivativeData,
    q: &[f64],
    w: &[f64],
    out: &[f64],
) -> Option<&'a mut WrappedScratch> {
    let nv = model.nv();
    check(model, data, q, w, nv);
    assert_eq!(out.len(), nv, "out has the wrong length");
    data.fd.as_deref_mut()
}

/// `Σ_m w_m ∇²_q L_m(q)`, the weighted Hessian of the musculotendon lengths, added into `out`
/// (`nv × nv`, column-major: column `j` at `out[j·nv ..]`; units of `w` · m per rad², rad·m or
/// m²). Column `j` is [`add_muscle_speed_gradient`] for the unit velocity of coordinate `j`,
/// over the muscles that cross `j` only (every other muscle's length is independent of `q_j`);
/// the pose-only parts are computed once. Exact and allocation-free for unwrapped paths
/// (wrapped ones: central differences of their moment arms, two evaluations per column).
///
/// `kin` must hold [`sinew_model::muscle_kinematics`] at `q`. Conditional points keep their
/// current activity.
///
/// # Panics
/// On wrong lengths of `q`, `w` or `out` (at least `nv²`), or a `data` built for another model.
pub fn add_muscle_length_hessian(
    model: &Model,
    kin: &sinew_model::Data,
    data: &mut MuscleDerivativeData,
    q: &[f64],
    w: &[f64],
    out: &mut [f64],
) {
    let nv = model.nv();
    check(model, data, q, w, nv);
    assert!(out.len() >= nv * nv, "out has the wrong length");
    prepare_pose(model, data, q);
    // Taken out of `data` for the loop (prepare_velocity borrows `data` mutably).
    let mut unit = std::mem::take(&mut data.unit);
    for j in 0..nv {
        if data.crossing[j].iter().all(|&m| w[m] == 0.0) {
            continue;
        }
        unit[j] = 1.0;
        prepare_velocity(model, kin, data, &unit);
        let column = &mut out[j * nv..(j + 1) * nv];
        if let Some(mut fd) = data.fd.take() {
            add_wrapped(model, &mut fd, q, j, w, &data.crossing[j], column);
            data.fd = Some(fd);
        }
        let data = &*data;
        for &m in &data.crossing[j] {
            if !data.wrapped[m] {
                add_muscle(model, kin, data, &unit, w[m], m, column);
            }
        }
        unit[j] = 0.0;
    }
    data.unit = unit;
}

/// Checks the lengths of `q` and `w` and that `data` belongs to `model`.
fn check(model: &Model, data: &MuscleDerivativeData, q: &[f64], w: &[f64], nv: usize) {
    assert!(data.nq == model.nq() && data.nm == model.nmuscles(), "MuscleDerivativeData was built for another model");
    assert!(q.len() == nv, "q has the wrong length");
    assert_eq!(w.len(), model.nmuscles(), "w has the wrong length");
}

/// The moving points' location-function derivatives at `q`.
fn prepare_pose(model: &Model, data: &mut MuscleDerivativeData, q: &[f64]) {
    for mp in &mut data.moving {
        let PointKind::Moving(comps) = &model.path_points()[mp.point].kind else {
            unreachable!("slots hold moving points")
        };
        for (k, (c, f)) in comps.iter().enumerate() {
            let (_, d1, d2) = f.eval(q[c.index()]);
            mp.coords[k] = c.index();
            mp.d1[k] = d1;
            mp.d2[k] = d2;
        }
    }
}

/// Body velocities, column rates of the crossed joints and the moving points' local velocities
/// for the generalized velocity `u` (zero entries cost little).
fn prepare_velocity(model: &Model, kin: &sinew_model::Data, data: &mut MuscleDerivativeData, u: &[f64]) {
    for joint in model.joints() {
        let mut v = data.body_velocity[joint.parent.index()];
        for c in joint.q_start..joint.q_start + joint.nq {
            if u[c] != 0.0 {
                v += column(kin, c) * u[c];
            }
        }
        data.body_velocity[joint.child.index()] = v;
    }
    for &j in &data.crossed_joints {
        let joint = &model.joints()[j];
        let coords = joint.q_start..joint.q_start + joint.nq;
        if coords.clone().any(|c| u[c] != 0.0) {
            joint_column_rates(model, kin, j, u, &mut data.column_rate);
        } else {
            data.column_rate[coords.clone()].fill(Motion::ZERO);
        }
        let vp = data.body_velocity[joint.parent.index()];
        if vp != Motion::ZERO {
            for c in coords {
                data.column_rate[c] += vp.cross_motion(&column(kin, c));
            }
        }
    }
    for mp in &mut data.moving {
        let mut rate = Vector3::zeros();
        for k in 0..3 {
            rate[k] = mp.d1[k] * u[mp.coords[k]];
        }
        mp.local_velocity = if rate == Vector3::zeros() {
            rate
        } else {
            kin.world_from_body[model.path_points()[mp.point].body.index()].rotation * rate
        };
    }
}

/// Adds muscle `m`'s `wm · ∇_q L̇_m` (its active segments) to `out`.
#[inline]
fn add_muscle(
    model: &Model,
    kin: &sinew_model::Data,
    data: &MuscleDerivativeData,
    u: &[f64],
    wm: f64,
    m: usize,
    out: &mut [f64],
) {
    if wm == 0.0 {
        return;
    }
    let mut prev = None;
    for i in model.muscles()[m].points.clone() {
        if !kin.point_active[i] {
            continue;
        }
        if let Some(i1) = prev {
            add_segment(model, kin, data, u, wm, i1, i, out);
        }
        prev = Some(i);
    }
}

/// Motion-subspace column of coordinate `c` (ground, at the origin).
#[inline]
fn column(kin: &sinew_model::Data, c: usize) -> Motion {
    Motion { w: kin.coord_angular[c], v: kin.coord_linear0[c] }
}

/// Adds one segment's `wm · ∇_q L̇` to `out`.
#[allow(clippy::too_many_arguments)]
#[inline]
fn add_segment(
    model: &Model,
    kin: &sinew_model::Data,
    data: &MuscleDerivativeData,
    u: &[f64],
    wm: f64,
    i1: usize,
    i2: usize,
    out: &mut [f64],
) {
    let points = model.path_points();
    let (b1, b2) = (points[i1].body, points[i2].body);
    let (s1, s2) = (data.moving_slot[i1], data.moving_slot[i2]);
    if b1 == b2 && s1 == NOT_MOVING && s2 == NOT_MOVING {
        return;
    }
    let (p1, p2) = (kin.point_in_world[i1], kin.point_in_world[i2]);
    let d = p2 - p1;
    let len = d.norm();
    if len <= 0.0 {
        return;
    }
    let inv_len = 1.0 / len;
    let e = d * inv_len;
    let velocity = |b: BodyId, p: &Vector3<f64>, slot: usize| {
        let v = data.body_velocity[b.index()].at_point(p);
        if slot == NOT_MOVING { v } else { v + data.moving[slot].local_velocity }
    };
    let v1 = velocity(b1, &p1, s1);
    let v2 = velocity(b2, &p2, s2);
    let dv = v2 - v1;
    let de = (dv - e * e.dot(&dv)) * inv_len;
    for (p, v, slot, body, sign, coords) in [
        (p2, v2, s2, b2, wm, model.coordinates_between(b1, b2)),
        (p1, v1, s1, b1, -wm, model.coordinates_between(b2, b1)),
    ] {
        // d/dt (S_c · F) = Ṡ_c · F + S_c · Ḟ.
        let f = Force { n: p.cross(&e), f: e };
        let df = Force { n: v.cross(&e) + p.cross(&de), f: de };
        for &c in coords {
            out[c] += sign * (data.column_rate[c].dot(&f) + column(kin, c).dot(&df));
        }
        // d/dt (e · R_b ∂local/∂q_k) with Ṙ_b = ω_b × R_b.
        if slot != NOT_MOVING {
            let mp = &data.moving[slot];
            let rot = &kin.world_from_body[body.index()].rotation;
            let x = rot.inverse_transform_vector(&(de + e.cross(&data.body_velocity[body.index()].w)));
            let eb = rot.inverse_transform_vector(&e);
            for k in 0..3 {
                out[mp.coords[k]] += sign * (mp.d1[k] * x[k] + mp.d2[k] * u[mp.coords[k]] * eb[k]);
            }
        }
    }
}

/// For every coordinate `c` of joint `j`: `Σ_{k ∈ j} (∂S_c/∂q_k) u_k`, the joint-internal rate
/// of its motion-subspace column (ground, at the origin), written into `out[c]`.
fn joint_column_rates(model: &Model, kin: &sinew_model::Data, j: usize, u: &[f64], out: &mut [Motion]) {
    let joint = &model.joints()[j];
    let vals = &kin.axis_values[j];
    let ax = &kin.joint_rotation_axes[j];
    // Each axis's coordinate and rate ḟ_i = f_i' u_coord.
    let mut coord = [usize::MAX; 6];
    let mut rate = [0.0; 6];
    for (i, axis) in joint.axes.iter().enumerate() {
        if let AxisDriver::Coordinate { coordinate, .. } = &axis.driver {
            coord[i] = coordinate.index();
            rate[i] = vals[i].d1 * u[coord[i]];
        }
    }
    // Rates of the rotation axes in F (u₁ fixed, u₂ = R₁a₂, u₃ = R₁R₂a₃) and of the translation.
    let dax = [Vector3::zeros(), ax[0].cross(&ax[1]) * rate[0], (ax[0] * rate[0] + ax[1] * rate[1]).cross(&ax[2])];
    let mut pdot = Vector3::zeros();
    for i in 3..6 {
        pdot += joint.axes[i].direction * rate[i];
    }
    let p = kin.joint_translation[j];
    let frame = &kin.world_from_parent_frame[j];
    for c in joint.q_start..joint.q_start + joint.nq {
        let uc = u[c];
        let (mut w, mut dw, mut dv) = (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
        for i in 0..3 {
            if coord[i] == c {
                w += ax[i] * vals[i].d1;
                dw += dax[i] * vals[i].d1 + ax[i] * (vals[i].d2 * uc);
            }
        }
        for i in 3..6 {
            if coord[i] == c {
                dv += joint.axes[i].direction * (vals[i].d2 * uc);
            }
        }
        // S_c in F at F's origin is (w, v − w × p); differentiate, then move to ground.
        let dl = dv - dw.cross(&p) - w.cross(&pdot);
        let ww = frame.rotation * dw;
        out[c] = Motion { w: ww, v: frame.rotation * dl + frame.translation.vector.cross(&ww) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sinew_model::spec::PathPointKind;
    use sinew_model::{ModelSpec, muscle_kinematics, testing};

    /// SplitMix64, uniform in `[lo, hi)`.
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            #[allow(clippy::cast_precision_loss)]
            let x = (z >> 11) as f64 / (1u64 << 53) as f64;
            lo + (hi - lo) * x
        }
    }

    /// `Σ_m w_m L̇_m(q, u)`.
    fn weighted_speed(model: &Model, kin: &mut sinew_model::Data, q: &[f64], u: &[f64], w: &[f64]) -> f64 {
        muscle_kinematics(model, kin, q, u);
        kin.mt_speed.iter().zip(w).map(|(s, w)| s * w).sum()
    }

    /// Whether a coordinate is within `margin` of a conditional point's switch or of a spline
    /// knot of a function it drives (central differences of the spline's derivative lose their
    /// order across a knot, where the third derivative jumps; gait2392's knee knots are dense).
    fn near_kink(model: &Model, q: &[f64], margin: f64) -> bool {
        let near = |x: f64, knots: &[f64]| knots.iter().any(|k| (x - k).abs() < margin);
        let spline_knots = |f: &sinew_model::Function| match f {
            sinew_model::Function::Spline(s) => s.knots_x().to_vec(),
            _ => Vec::new(),
        };
        let joints = model.joints().iter().flat_map(|j| &j.axes).any(|axis| match &axis.driver {
            AxisDriver::Coordinate { coordinate, function } => near(q[coordinate.index()], &spline_knots(function)),
            AxisDriver::Constant(_) => false,
        });
        joints
            || model.path_points().iter().any(|p| match &p.kind {
                PointKind::Conditional { coordinate, range, .. } => near(q[coordinate.index()], range),
                PointKind::Moving(comps) => comps.iter().any(|(c, f)| near(q[c.index()], &spline_knots(f))),
                PointKind::Fixed(_) => false,
            })
    }

    /// Relative error `|g − g_fd| / |g|` of the analytic gradient against central differences,
    /// and the analytic gradient.
    fn check(model: &Model, q: &[f64], u: &[f64], w: &[f64]) -> (f64, Vec<f64>) {
        let nv = model.nv();
        let mut kin = sinew_model::Data::new(model);
        let mut data = MuscleDerivativeData::new(model);
        muscle_kinematics(model, &mut kin, q, u);
        // Accumulates: start from a known offset.
        let mut g = vec![0.25; nv];
        add_muscle_speed_gradient(model, &kin, &mut data, q, u, w, &mut g);
        g.iter_mut().for_each(|x| *x -= 0.25);
        let h = 1e-6;
        let mut qq = q.to_vec();
        let mut diff2 = 0.0;
        for i in 0..nv {
            qq[i] = q[i] + h;
            let fp = weighted_speed(model, &mut kin, &qq, u, w);
            qq[i] = q[i] - h;
            let fm = weighted_speed(model, &mut kin, &qq, u, w);
            qq[i] = q[i];
            let fd = (fp - fm) / (2.0 * h);
            diff2 += (g[i] - fd).powi(2);
        }
        let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(norm > 0.0, "zero gradient: the check would be vacuous");
        (diff2.sqrt() / norm, g)
    }

    fn random_pose(model: &Model, rng: &mut Rng) -> Vec<f64> {
        loop {
            let q: Vec<f64> = model.coordinates().iter().map(|c| rng.uniform(c.range[0], c.range[1])).collect();
            if !near_kink(model, &q, 1e-4) {
                return q;
            }
        }
    }

    #[test]
    fn gait2392_matches_central_differences() {
        let model = sinew_io::gait2392().compile().unwrap();
        let mut rng = Rng(7);
        let mut worst: f64 = 0.0;
        let knee = ["knee_angle_r", "knee_angle_l"].map(|n| model.coordinate_id(n).unwrap().index());
        // Random poses over the full ranges, then bent knees (moving points, knee splines and
        // the vasti's conditional points active at deep flexion).
        for trial in 0..16 {
            let mut q = random_pose(&model, &mut rng);
            if trial >= 8 {
                let angle = [-1.9, -1.6, -1.1, -0.7, -0.4, -0.15, 0.05, 0.12][trial - 8];
                q[knee[0]] = angle;
                q[knee[1]] = -0.5 * angle - 0.83;
                assert!(!near_kink(&model, &q, 1e-4));
            }
            let u: Vec<f64> = (0..model.nv()).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let w: Vec<f64> = (0..model.nmuscles()).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let (err, _) = check(&model, &q, &u, &w);
            worst = worst.max(err);
            assert!(err <= 1e-6, "pose {trial}: relative error {err:e}");
        }
        println!("gait2392 muscle speed gradient: max relative error vs central differences {worst:.2e}");
    }

    #[test]
    fn the_length_hessian_is_the_speed_gradient_of_each_unit_velocity_and_symmetric() {
        // Column j of Σ w ∇²L (crossing muscles only) against the speed gradient of all
        // muscles for u = e_j: a muscle left out because it does not cross j must contribute
        // nothing, so the two agree to rounding; and the Hessian is symmetric.
        let model = sinew_io::gait2392().compile().unwrap();
        let nv = model.nv();
        let mut rng = Rng(11);
        let mut kin = sinew_model::Data::new(&model);
        let mut data = MuscleDerivativeData::new(&model);
        let (mut worst_col, mut worst_sym, mut scale) = (0.0_f64, 0.0_f64, 0.0_f64);
        for _ in 0..4 {
            let q = random_pose(&model, &mut rng);
            let w: Vec<f64> = (0..model.nmuscles()).map(|_| rng.uniform(0.0, 1000.0)).collect();
            muscle_kinematics(&model, &mut kin, &q, &vec![0.0; nv]);
            let mut h = vec![0.5; nv * nv];
            add_muscle_length_hessian(&model, &kin, &mut data, &q, &w, &mut h);
            h.iter_mut().for_each(|x| *x -= 0.5);
            for j in 0..nv {
                let mut u = vec![0.0; nv];
                u[j] = 1.0;
                let mut col = vec![0.0; nv];
                add_muscle_speed_gradient(&model, &kin, &mut data, &q, &u, &w, &mut col);
                for i in 0..nv {
                    scale = scale.max(col[i].abs());
                    worst_col = worst_col.max((h[j * nv + i] - col[i]).abs());
                    worst_sym = worst_sym.max((h[j * nv + i] - h[i * nv + j]).abs());
                }
            }
        }
        assert!(scale > 1.0, "a vacuous check: largest entry {scale}");
        assert!(worst_col <= 1e-9 * scale, "columns differ by {worst_col:e} (largest entry {scale:e})");
        assert!(worst_sym <= 1e-9 * scale, "not symmetric by {worst_sym:e} (largest entry {scale:e})");
    }

    #[test]
    fn knee_crossing_muscles_with_moving_points() {
        // The quadriceps end on moving points on the tibia driven by the knee angle; with only
        // the knee moving, their speed gradient comes from the knee (rotation, translation
        // splines) and the moving point's location splines.
        let model = sinew_io::gait2392().compile().unwrap();
        let knee = model.coordinate_id("knee_angle_r").unwrap().index();
        let knee_l = model.coordinate_id("knee_angle_l").unwrap().index();
        let mut worst: f64 = 0.0;
        for name in ["vas_int_r", "vas_lat_r", "rect_fem_r"] {
            let m = model.muscle_id(name).unwrap().index();
            for angle in [-1.95, -1.7, -1.2, -0.8, -0.3, 0.1] {
                let mut q: Vec<f64> = model.default_q().iter().copied().collect();
                q[knee] = angle;
                q[knee_l] = -0.4; // off the spline knot at 0
                assert!(!near_kink(&model, &q, 1e-4));
                let mut u = vec![0.0; model.nv()];
                u[knee] = 1.3;
                let mut w = vec![0.0; model.nmuscles()];
                w[m] = 1.0;
                let (err, g) = check(&model, &q, &u, &w);
                worst = worst.max(err);
                assert!(err <= 1e-6, "{name} at knee {angle}: relative error {err:e}");
                // Only the knee row is non-zero for a muscle from femur to tibia.
                if name != "rect_fem_r" {
                    assert!(g.iter().enumerate().all(|(i, x)| i == knee || *x == 0.0), "{name}: {g:?}");
                }
            }
        }
        println!("quadriceps (moving points): max relative error {worst:.2e}");
    }

    #[test]
    fn segment_on_one_body_moves_only_through_its_moving_point() {
        // Both biceps points on the forearm: the length changes only through the moving
        // point's location functions of the elbow angle.
        let mut spec: ModelSpec = testing::two_link_arm();
        spec.muscles[0].path[0].body = "forearm".to_owned();
        spec.muscles[0].path[0].kind = PathPointKind::Fixed { location: [0.01, -0.2, 0.01] };
        let model = spec.compile().unwrap();
        let mut rng = Rng(3);
        let mut worst: f64 = 0.0;
        for _ in 0..10 {
            let q = random_pose(&model, &mut rng);
            let u: Vec<f64> = (0..model.nv()).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let (err, g) = check(&model, &q, &u, &[1.0, 0.0]);
            worst = worst.max(err);
            assert!(err <= 1e-6, "relative error {err:e}");
            assert!(g[0] == 0.0 && g[1] != 0.0, "{g:?}");
        }
        println!("one-body segment (moving point only): max relative error {worst:.2e}");
    }

    #[test]
    fn two_link_arm_matches_central_differences() {
        let model = testing::two_link_arm().compile().unwrap();
        let mut rng = Rng(11);
        for _ in 0..20 {
            let q = random_pose(&model, &mut rng);
            let u: Vec<f64> = (0..model.nv()).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let w: Vec<f64> = (0..model.nmuscles()).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let (err, _) = check(&model, &q, &u, &w);
            assert!(err <= 1e-6, "relative error {err:e}");
        }
    }

    #[test]
    fn joint_column_rates_match_pairwise_derivatives() {
        let model = sinew_io::gait2392().compile().unwrap();
        let mut kin = sinew_model::Data::new(&model);
        let mut rng = Rng(5);
        let q = random_pose(&model, &mut rng);
        let u: Vec<f64> = (0..model.nv()).map(|_| rng.uniform(-2.0, 2.0)).collect();
        sinew_model::forward_kinematics(&model, &mut kin, &q);
        let mut rates = vec![Motion::ZERO; model.nv()];
        for (j, joint) in model.joints().iter().enumerate() {
            joint_column_rates(&model, &kin, j, &u, &mut rates);
            let coords = joint.q_start..joint.q_start + joint.nq;
            for c in coords.clone() {
                let mut expected = Motion::ZERO;
                for k in coords.clone() {
                    expected += crate::contact::same_joint_column_derivative(&model, &kin, j, c, k) * u[k];
                }
                let err = (rates[c].w - expected.w).norm() + (rates[c].v - expected.v).norm();
                assert!(err < 1e-13, "joint {}, coordinate {c}: {err:e}", joint.name);
            }
        }
    }
}
