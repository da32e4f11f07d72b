//! Forward kinematics, muscle path kinematics (lengths, speeds, moment arms) and capacity.
//!
//! All results are written into a preallocated [`Data`]; nothing here allocates.

use nalgebra::{DMatrix, DVector, IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};

use crate::hill::Capacity;
use crate::model::{AxisDriver, BodyId, Model, PointKind};
use crate::rotation::axis_angle;

/// Value, first and second derivative of one transform axis at the current `q`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AxisValue {
    /// Angle \[rad\] or displacement \[m\].
    pub value: f64,
    /// Derivative with respect to its coordinate.
    pub d1: f64,
    /// Second derivative with respect to its coordinate.
    pub d2: f64,
}

/// Per-evaluation scratch and results for one [`Model`], one per thread.
///
/// Build it once with [`Data::new`] and reuse it: the algorithms never allocate.
#[derive(Debug, Clone)]
pub struct Data {
    nq: usize,
    nm: usize,
    /// Pose of every body in ground (index by [`BodyId`]; ground is the identity).
    pub world_from_body: Vec<IsometryMatrix3<f64>>,
    /// Pose of every joint's child offset frame `M` in ground (index by joint).
    pub world_from_joint_frame: Vec<IsometryMatrix3<f64>>,
    /// Pose of every joint's parent offset frame `F` in ground (index by joint).
    pub world_from_parent_frame: Vec<IsometryMatrix3<f64>>,
    /// Per joint: the three rotation axes expressed in `F` after the preceding rotations
    /// (`u1 = a1`, `u2 = R1 a2`, `u3 = R1 R2 a3`), unit vectors.
    pub joint_rotation_axes: Vec<[Vector3<f64>; 3]>,
    /// Per joint: the translation of `M`'s origin in `F` \[m\].
    pub joint_translation: Vec<Vector3<f64>>,
    /// Transform-axis values of every joint at the current `q` (index by joint, then axis).
    pub axis_values: Vec<[AxisValue; 6]>,
    /// Per coordinate: angular velocity of its joint's child per unit coordinate speed, in
    /// ground \[rad/s per unit speed\] (the angular part of the motion-subspace column).
    pub coord_angular: Vec<Vector3<f64>>,
    /// Per coordinate: velocity of the ground-fixed point at the origin, moving with the
    /// child, per unit coordinate speed \[m/s per unit speed\] (Plücker linear part). A point `p`
    /// moving with the joint's child has `∂p/∂q_c = ω_c × p + v0_c`.
    pub coord_linear0: Vec<Vector3<f64>>,
    /// Every path point in ground \[m\] (inactive conditional points included).
    pub point_in_world: Vec<Vector3<f64>>,
    /// Whether each path point is active.
    pub point_active: Vec<bool>,
    /// For moving points: derivative of the body-frame location component `i` with respect to
    /// its coordinate \[m per unit coordinate\].
    pub point_dlocal: Vec<[f64; 3]>,
    /// Musculotendon lengths \[m\], `nm`.
    pub mt_length: DVector<f64>,
    /// Musculotendon lengthening speeds \[m/s\], `nm`.
    pub mt_speed: DVector<f64>,
    /// Moment arms `r = −∂L/∂q` \[m or dimensionless for translations\], `nv × nm`
    /// (column = muscle). This is the matrix `A` that maps muscle forces to generalized forces.
    pub moment_arm: DMatrix<f64>,
    /// Capacity of every muscle (after strength multipliers), `nm`.
    pub capacity: Vec<Capacity>,
    /// Smallest force (passive) \[N\], `nm`.
    pub f_min: DVector<f64>,
    /// Largest force (full activation, after strength multipliers) \[N\], `nm`.
    pub f_max: DVector<f64>,
    /// Per muscle with wraps, its path as it runs at the current pose: active path points and
    /// the tangent points of the wraps that touch (empty for a muscle without wraps).
    pub wrapped_path: Vec<Vec<PathNode>>,
    active: Vec<usize>,
    /// The `q` of the last [`forward_kinematics`] (length `nq`), valid once `posed` is set: the
    /// `*_posed` functions check that they are called at the pose the data holds.
    posed_q: Vec<f64>,
    posed: bool,
}

impl Data {
    /// Scratch sized for `model`.
    #[must_use]
    pub fn new(model: &Model) -> Self {
        let nb = model.nbodies();
        let nj = model.joints().len();
        let nq = model.nq();
        let nm = model.nmuscles();
        let np = model.path_points().len();
        Self {
            nq,
            nm,
            world_from_body: vec![IsometryMatrix3::identity(); nb],
            world_from_joint_frame: vec![IsometryMatrix3::identity(); nj],
            world_from_parent_frame: vec![IsometryMatrix3::identity(); nj],
            joint_rotation_axes: vec![[Vector3::zeros(); 3]; nj],
            joint_translation: vec![Vector3::zeros(); nj],
            axis_values: vec![[AxisValue::default(); 6]; nj],
            coord_angular: vec![Vector3::zeros(); nq],
            coord_linear0: vec![Vector3::zeros(); nq],
            point_in_world: vec![Vector3::zeros(); np],
            point_active: vec![true; np],
            point_dlocal: vec![[0.0; 3]; np],
            mt_length: DVector::zeros(nm),
            mt_speed: DVector::zeros(nm),
            moment_arm: DMatrix::zeros(nq, nm),
            capacity: vec![Capacity::default(); nm],
            f_min: DVector::zeros(nm),
            f_max: DVector::zeros(nm),
            active: Vec::with_capacity(model.max_points_per_muscle),
            wrapped_path: model
                .muscles()
                .iter()
                .map(|m| {
                    if m.wraps.is_empty() { Vec::new() } else { Vec::with_capacity(m.points.len() + 2 * m.wraps.len()) }
                })
                .collect(),
            posed_q: vec![0.0; nq],
            posed: false,
        }
    }

    /// The `q` the poses in this data were computed at (by the last [`forward_kinematics`]), or
    /// `None` before the first one.
    #[must_use]
    pub fn posed_q(&self) -> Option<&[f64]> {
        self.posed.then_some(self.posed_q.as_slice())
    }

    fn check(&self, model: &Model) {
        assert!(self.nq == model.nq() && self.nm == model.nmuscles(), "Data was built for another model");
    }

    /// Panics unless the poses were computed by [`forward_kinematics`] at exactly this `q`
    /// (bit for bit; at most `nq` comparisons).
    #[inline]
    fn assert_posed_at(&self, q: &[f64], caller: &str) {
        assert!(
            self.posed
                && q.len() == self.posed_q.len()
                && q.iter().zip(&self.posed_q).all(|(a, b)| a.to_bits() == b.to_bits()),
            "{caller} needs the poses of a forward_kinematics at the same q (as `sinew_dynamics::rnea` leaves in \
             its `kin`), but the data holds {}: call forward_kinematics first, or use the variant without `_posed`",
            if self.posed { "the poses of another q" } else { "no poses" }
        );
    }
}

/// Poses of all bodies in ground and the joints' motion-subspace columns at `q`.
///
/// # Panics
/// If `q.len() != model.nq()` or `data` belongs to another model (broken invariants).
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    data.check(model);
    assert_eq!(q.len(), model.nq(), "q has the wrong length");
    // Unmarked while the poses change (so that a panic in between leaves none marked),
    // recorded once they are those of `q`.
    data.posed = false;
    for (k, joint) in model.joints.iter().enumerate() {
        // Evaluate the six axis functions.
        let mut vals = [AxisValue::default(); 6];
        for (i, axis) in joint.axes.iter().enumerate() {
            vals[i] = match &axis.driver {
                AxisDriver::Constant(v) => AxisValue { value: *v, d1: 0.0, d2: 0.0 },
                AxisDriver::Coordinate { coordinate, function } => {
                    let (value, d1, d2) = function.eval(q[coordinate.0]);
                    AxisValue { value, d1, d2 }
                }
            };
        }
        data.axis_values[k] = vals;
        // Rotations in turn about axes in the rotating frame: R = R1 R2 R3 (a zero angle is
        // exactly the identity, so skipping it changes no bit).
        let r1 = if vals[0].value == 0.0 {
            Matrix3::identity()
        } else {
            axis_angle(&joint.axes[0].direction, vals[0].value)
        };
        let r12 = if vals[1].value == 0.0 { r1 } else { r1 * axis_angle(&joint.axes[1].direction, vals[1].value) };
        let r = if vals[2].value == 0.0 { r12 } else { r12 * axis_angle(&joint.axes[2].direction, vals[2].value) };
        // Translations along the parent offset frame's axes.
        let p = joint.axes[3].direction * vals[3].value
            + joint.axes[4].direction * vals[4].value
            + joint.axes[5].direction * vals[5].value;
        // Compose ground ← parent ← F ← M ← child.
        let world_from_f = data.world_from_body[joint.parent.0] * joint.parent_from_frame;
        let f_from_m = IsometryMatrix3::from_parts(Translation3::from(p), Rotation3::from_matrix_unchecked(r));
        let world_from_m = world_from_f * f_from_m;
        data.world_from_body[joint.child.0] = world_from_m * joint.frame_from_child;
        data.world_from_joint_frame[k] = world_from_m;
        data.world_from_parent_frame[k] = world_from_f;
        data.joint_translation[k] = p;
        // Motion-subspace columns in ground, one per coordinate of the joint.
        let world_r_f: &Matrix3<f64> = world_from_f.rotation.matrix();
        let rot_axes_in_f = [joint.axes[0].direction, r1 * joint.axes[1].direction, r12 * joint.axes[2].direction];
        data.joint_rotation_axes[k] = rot_axes_in_f;
        let origin_m = world_from_m.translation.vector;
        // One pass over the axes, summing each coordinate's column in F (in axis order), then
        // one transform to ground per coordinate.
        let coords = joint.q_start..joint.q_start + joint.nq;
        data.coord_angular[coords.clone()].fill(Vector3::zeros());
        data.coord_linear0[coords.clone()].fill(Vector3::zeros());
        for (i, axis) in joint.axes.iter().enumerate() {
            if let AxisDriver::Coordinate { coordinate, .. } = axis.driver {
                if i < 3 {
                    data.coord_angular[coordinate.0] += rot_axes_in_f[i] * vals[i].d1;
                } else {
                    data.coord_linear0[coordinate.0] += axis.direction * vals[i].d1;
                }
            }
        }
        for c in coords {
            let w_world = world_r_f * data.coord_angular[c];
            let v_world = world_r_f * data.coord_linear0[c];
            data.coord_angular[c] = w_world;
            data.coord_linear0[c] = v_world - w_world.cross(&origin_m);
        }
    }
    data.posed_q.copy_from_slice(q);
    data.posed = true;
}

/// Musculotendon lengths, lengthening speeds and the moment-arm matrix at `(q, v)`.
///
/// Runs [`forward_kinematics`] first, then [`muscle_kinematics_posed`]. Each muscle's length is
/// the sum of the straight segments between its active path points; `r = −∂L/∂q` is exact
/// (analytic) including moving points and spline-coupled joints; `L̇ = −rᵀ v`.
///
/// # Panics
/// If `q` or `v` has the wrong length, or `data` belongs to another model.
pub fn muscle_kinematics(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    assert_eq!(v.len(), model.nv(), "v has the wrong length");
    forward_kinematics(model, data, q);
    muscle_paths(model, data, q, v);
}

/// [`muscle_kinematics`] on the poses a [`forward_kinematics`] at the same `q` left in `data`
/// (for instance the one `sinew_dynamics::rnea` runs on its `kin`), without running it again.
/// The results are bit-identical to [`muscle_kinematics`]'s.
///
/// # Panics
/// If the last [`forward_kinematics`] on `data` was not at exactly this `q` (or there was none),
/// if `q` or `v` has the wrong length, or `data` belongs to another model.
pub fn muscle_kinematics_posed(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    data.check(model);
    assert_eq!(q.len(), model.nq(), "q has the wrong length");
    assert_eq!(v.len(), model.nv(), "v has the wrong length");
    data.assert_posed_at(q, "muscle_kinematics_posed");
    muscle_paths(model, data, q, v);
}

/// Capacity (`f_min`, `f_max` and their derivatives) of every muscle at `(q, v)`, with
/// per-muscle strength multipliers on the active part (`None` = all 1).
///
/// Runs [`muscle_kinematics`] first. `f_max = f_min + s · (f_max,Hill − f_min)`.
///
/// # Panics
/// On wrong lengths of `q`, `v` or `strength`, or a `data` of another model.
pub fn muscle_capacity(model: &Model, data: &mut Data, q: &[f64], v: &[f64], strength: Option<&[f64]>) {
    muscle_kinematics(model, data, q, v);
    muscle_forces(model, data, strength);
}

/// [`muscle_capacity`] on the poses a [`forward_kinematics`] at the same `q` left in `data`
/// (for instance the one `sinew_dynamics::rnea` runs on its `kin`): [`muscle_kinematics_posed`],
/// then the capacities. The results are bit-identical to [`muscle_capacity`]'s.
///
/// # Panics
/// If the last [`forward_kinematics`] on `data` was not at exactly this `q` (or there was none),
/// on wrong lengths of `q`, `v` or `strength`, or a `data` of another model.
pub fn muscle_capacity_posed(model: &Model, data: &mut Data, q: &[f64], v: &[f64], strength: Option<&[f64]>) {
    muscle_kinematics_posed(model, data, q, v);
    muscle_forces(model, data, strength);
}

/// The muscle part of [`muscle_kinematics`] on the poses in `data`: the path points, then the
/// lengths, speeds and moment arms.
#[inline(always)]
fn muscle_paths(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    path_points_in_world(model, data, q);
    lengths_and_moment_arms(model, data, v);
}

/// Every path point in ground, its activity and (moving points) its location's derivatives.
#[inline(always)]
fn path_points_in_world(model: &Model, data: &mut Data, q: &[f64]) {
    for (i, p) in model.path_points.iter().enumerate() {
        let pose = &data.world_from_body[p.body.0];
        let (local, active) = match &p.kind {
            PointKind::Fixed(loc) => (*loc, true),
            PointKind::Conditional { location, coordinate, range } => {
                let x = q[coordinate.0];
                (*location, x >= range[0] && x <= range[1])
            }
            PointKind::Moving(comps) => {
                let mut loc = Vector3::zeros();
                for (k, (c, f)) in comps.iter().enumerate() {
                    let (val, d1, _) = f.eval(q[c.0]);
                    loc[k] = val;
                    data.point_dlocal[i][k] = d1;
                }
                (loc, true)
            }
        };
        data.point_active[i] = active;
        data.point_in_world[i] = pose.rotation * local + pose.translation.vector;
    }
}

/// One node of a wrapped muscle path: an active path point or a wrap's tangent point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathNode {
    /// Position in ground \[m\] as the length and the segments' directions take it. For a path
    /// point, and for every tangent point with [`crate::spec::WrapTangents::Geodesic`], where
    /// it is ([`PathNode::latest`]). For a tangent point with
    /// [`crate::spec::WrapTangents::OpenSim`], where its wrap put it in the first pass that
    /// wrapped at this pose: OpenSim 4.6 caches a point's location in ground when first asked
    /// at a pose, and moving a `PathWrapPoint` does not invalidate that cache, so in a path with
    /// two or more `PathWrap`s a later pass moves the tangent point in its body (`latest`) while
    /// the length, the length changes that choose among a range's segments, the passes'
    /// convergence test and `getLocationInGround` keep this one (see [`crate::wrap`], path
    /// level, steps 5 and 6).
    pub position: Vector3<f64>,
    /// Where the node is in ground \[m\]: for a tangent point, where the last pass put it (what
    /// the wraps of the following passes wrap, and where OpenSim's moment arms and lengthening
    /// speed take the point's velocity); for a path point, `position`.
    pub latest: Vector3<f64>,
    /// The body it moves with (a tangent point: the wrap object's body).
    pub body: usize,
    /// The path point (index into [`Model::path_points`]), or `None` for a tangent point.
    pub point: Option<usize>,
    /// For a tangent point: the muscle's wrap (index into its `wraps`) it belongs to.
    pub wrap: Option<usize>,
    /// Length along the wrap surface from this node to the next \[m\] (nonzero from a wrap's
    /// first tangent point to its second; the last pass's).
    pub surface_after: f64,
}

/// OpenSim repeats the wraps of a path with several until its length changes by less than
/// this \[m\] (at most [`WRAP_PASSES`] passes).
pub const WRAP_LENGTH_TOLERANCE: f64 = 0.0005;
/// At most this many passes over a path's wraps (OpenSim's limit).
pub const WRAP_PASSES: usize = 8;

/// The path of wrapped muscle `m` at the current poses into `data.wrapped_path[m]` (OpenSim's
/// `GeometryPath::applyWrapObjects`, see [`crate::wrap`]); returns its length \[m\].
/// Allocates nothing: the path and the parked tangent points (below) together never hold more
/// than the muscle's points and two per wrap, the node Vec's capacity.
fn wrap_path(model: &Model, data: &mut Data, m: usize) -> f64 {
    use crate::wrap::WrapOutcome;
    let muscle = &model.muscles[m];
    let mut nodes = std::mem::take(&mut data.wrapped_path[m]);
    nodes.clear();
    for i in muscle.points.clone() {
        if data.point_active[i] {
            let p = data.point_in_world[i];
            nodes.push(PathNode {
                position: p,
                latest: p,
                body: model.point_body[i],
                point: Some(i),
                wrap: None,
                surface_after: 0.0,
            });
        }
    }
    let passes = if muscle.wraps.len() < 2 { 1 } else { WRAP_PASSES };
    let (tangents, stale) = match model.wrap_tangents {
        crate::spec::WrapTangents::OpenSim => (crate::wrap::CylinderTangents::for_path(muscle.wraps.len()), true),
        crate::spec::WrapTangents::Geodesic => (crate::wrap::CylinderTangents::Exact, false),
    };
    // The path is `nodes[..len]`. Behind it are parked, in pairs, the tangent points of the
    // wraps that have been placed during these passes but are off the path now: under OpenSim's
    // behaviour their `position` is kept for when the wrap touches again.
    let mut len = nodes.len();
    // Moves wrap `k`'s tangent points, if on the path, behind it.
    let park = |nodes: &mut Vec<PathNode>, len: &mut usize, k: usize| {
        if let Some(at) = nodes[..*len].iter().position(|n| n.wrap == Some(k)) {
            nodes[at..].rotate_left(2);
            *len -= 2;
        }
    };
    let mut last = f64::INFINITY;
    let mut length = path_length(&nodes[..len]);
    // OpenSim swaps the first two wraps after the first pass if the first wrapped nothing and
    // the second found a point inside it.
    let mut swapped = false;
    'passes: for pass in 0..passes {
        let mut outcome = [Outcome::NoWrap; 2];
        for slot in 0..muscle.wraps.len() {
            let k = if swapped && slot < 2 { 1 - slot } else { slot };
            let w = &muscle.wraps[k];
            // This wrap's tangent points from the last pass go first.
            park(&mut nodes, &mut len, k);
            let object = &model.wrap_objects[w.object];
            if !object.active {
                continue;
            }
            // The segments between the first active point at or after the range's start and
            // the last at or before its end (tangent points of other wraps included).
            let first = muscle.points.start + w.range[0];
            let last_point = muscle.points.start + w.range[1];
            let in_range = |n: &PathNode| n.point.is_some_and(|i| i >= first && i <= last_point);
            // No active point in the range: OpenSim stops wrapping the path.
            let (Some(start), Some(end)) =
                (nodes[..len].iter().position(in_range), nodes[..len].iter().rposition(in_range))
            else {
                // (OpenSim returns from `applyWrapObjects`: the length is the path's as it is.)
                length = path_length(&nodes[..len]);
                break 'passes;
            };
            let world_from_wrap = data.world_from_body[object.body.0] * object.body_from_wrap;
            let to_wrap = |x: &Vector3<f64>| world_from_wrap.inverse_transform_point(&(*x).into()).coords;
            let mut best: Option<(usize, crate::wrap::Wrapped)> = None;
            let mut best_change = f64::INFINITY;
            for a in start..end {
                let (n1, n2) = (nodes[a], nodes[a + 1]);
                if n1.wrap.is_some() && n1.wrap == n2.wrap {
                    continue;
                }
                let result =
                    object.geometry.wrap_segment(&to_wrap(&n1.latest), &to_wrap(&n2.latest), tangents, w.method);
                if slot < 2 {
                    outcome[slot] = match result {
                        WrapOutcome::NoWrap => Outcome::NoWrap,
                        WrapOutcome::InsideRadius => Outcome::Inside,
                        // (a torus's unplaced wrap: OpenSim's `wrapped`)
                        WrapOutcome::Wrapped(_) | WrapOutcome::Mandatory(_) | WrapOutcome::Unplaced => Outcome::Wrapped,
                    };
                }
                match result {
                    WrapOutcome::Mandatory(wr) => {
                        best = Some((a, wr));
                        break;
                    }
                    WrapOutcome::Wrapped(wr) => {
                        // The change is measured from the ends' `position`s.
                        let (p, q) = (to_wrap(&n1.position), to_wrap(&n2.position));
                        let change = wr.path_length(&p, &q) - (q - p).norm();
                        if change < best_change {
                            best_change = change;
                            best = Some((a, wr));
                        }
                    }
                    WrapOutcome::NoWrap | WrapOutcome::InsideRadius | WrapOutcome::Unplaced => {}
                }
            }
            let Some((a, wr)) = best else { continue };
            let t1 = world_from_wrap.transform_point(&wr.t1.into()).coords;
            let t2 = world_from_wrap.transform_point(&wr.t2.into()).coords;
            let body = object.body.0;
            let node = |latest, surface_after| PathNode {
                position: latest,
                latest,
                body,
                point: None,
                wrap: Some(k),
                surface_after,
            };
            let placed = [node(t1, wr.surface_length), node(t2, 0.0)];
            if let Some(at) = nodes[len..].iter().position(|n| n.wrap == Some(k)).map(|i| len + i) {
                // Placed earlier in these passes: back onto the path, keeping its `position`
                // under OpenSim's behaviour.
                for (n, new) in nodes[at..at + 2].iter_mut().zip(placed) {
                    *n = PathNode { position: if stale { n.position } else { new.position }, ..new };
                }
                nodes[a + 1..at + 2].rotate_right(2);
            } else {
                nodes.insert(a + 1, placed[0]);
                nodes.insert(a + 2, placed[1]);
            }
            len += 2;
        }
        length = path_length(&nodes[..len]);
        if (length - last).abs() < WRAP_LENGTH_TOLERANCE {
            break;
        }
        last = length;
        if pass == 0 && muscle.wraps.len() > 1 && outcome == [Outcome::NoWrap, Outcome::Inside] {
            swapped = true;
            park(&mut nodes, &mut len, 0);
        }
    }
    nodes.truncate(len);
    data.wrapped_path[m] = nodes;
    length
}

/// A wrap's result in a pass, as OpenSim's reordering of the first two wraps reads it: the
/// outcome of the last segment it tried.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    NoWrap,
    Inside,
    Wrapped,
}

/// Length of a node path: straight segments between the nodes' `position`s, and the surface
/// between a wrap's tangent points.
fn path_length(nodes: &[PathNode]) -> f64 {
    nodes
        .windows(2)
        .map(|w| {
            if w[0].wrap.is_some() && w[0].wrap == w[1].wrap {
                w[0].surface_after
            } else {
                (w[1].position - w[0].position).norm()
            }
        })
        .sum()
}

/// Adds the moment arms `−∂ℓ/∂q` of one straight segment `p1 → p2` (bodies `b1`, `b2`; a
/// moving path point's location derivatives where `moving*` names it) into `column`, as
/// OpenSim's `computeMomentArm` does: a unit force along `p1 → p2` applied at `x1` and `x2`, the
/// points' [`PathNode::latest`] (the same as `p1`, `p2` unless a tangent point is stale).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn segment_moment_arms(
    model: &Model,
    data: &Data,
    column: &mut [f64],
    (p1, x1, b1, moving1): (Vector3<f64>, Vector3<f64>, usize, Option<usize>),
    (p2, x2, b2, moving2): (Vector3<f64>, Vector3<f64>, usize, Option<usize>),
) -> f64 {
    let nb = model.nbodies();
    let d = p2 - p1;
    let seg = d.norm();
    if seg <= 0.0 || (b1 == b2 && moving1.is_none() && moving2.is_none()) {
        return seg;
    }
    let u = d / seg;
    // Joints moving the far point but not the near one (and vice versa): r = −∂L/∂q,
    // with ∂p/∂q_c = ω_c × p + v0_c and u·(ω × p) = ω·(p × u).
    let p2xu = x2.cross(&u);
    for &c in
        &model.between_coords[model.between_coords_start[b1 * nb + b2]..model.between_coords_start[b1 * nb + b2 + 1]]
    {
        column[c] -= data.coord_angular[c].dot(&p2xu) + data.coord_linear0[c].dot(&u);
    }
    let p1xu = x1.cross(&u);
    for &c in
        &model.between_coords[model.between_coords_start[b2 * nb + b1]..model.between_coords_start[b2 * nb + b1 + 1]]
    {
        column[c] += data.coord_angular[c].dot(&p1xu) + data.coord_linear0[c].dot(&u);
    }
    // Joints moving both ends: nothing unless the levers are off the line (a stale tangent
    // point, see `PathNode::position`).
    if x1 != p1 || x2 != p2 {
        let k = (x2 - x1).cross(&u);
        let only1 = &model.between_coords
            [model.between_coords_start[b2 * nb + b1]..model.between_coords_start[b2 * nb + b1 + 1]];
        // (ground is body 0: these are all the coordinates moving b1)
        for &c in &model.between_coords[model.between_coords_start[b1]..model.between_coords_start[b1 + 1]] {
            if !only1.contains(&c) {
                column[c] -= data.coord_angular[c].dot(&k);
            }
        }
    }
    // Moving points: their body-frame location depends on a coordinate.
    for (idx, body, sign) in [(moving2, b2, -1.0), (moving1, b1, 1.0)] {
        let Some(idx) = idx else { continue };
        if let PointKind::Moving(comps) = &model.path_points[idx].kind {
            let u_body = data.world_from_body[body].rotation.inverse_transform_vector(&u);
            for (k, (c, _)) in comps.iter().enumerate() {
                column[c.0] += sign * u_body[k] * data.point_dlocal[idx][k];
            }
        }
    }
    seg
}

/// Per muscle: length and moment arms over its active segments, then its lengthening speed.
#[inline(always)]
fn lengths_and_moment_arms(model: &Model, data: &mut Data, v: &[f64]) {
    let nq = model.nq();
    let nb = model.nbodies();
    for m in 0..model.muscles.len() {
        if !model.muscles[m].wraps.is_empty() {
            wrapped_muscle(model, data, v, m);
        }
    }
    let arms = data.moment_arm.as_mut_slice();
    for (m, muscle) in model.muscles.iter().enumerate() {
        if !muscle.wraps.is_empty() {
            continue;
        }
        data.active.clear();
        if model.muscle_has_conditional[m] {
            data.active.extend(muscle.points.clone().filter(|&i| data.point_active[i]));
        } else {
            data.active.extend(muscle.points.clone());
        }
        let column = &mut arms[m * nq..(m + 1) * nq];
        column.fill(0.0);
        let mut length = 0.0;
        for w in data.active.windows(2) {
            let (i1, i2) = (w[0], w[1]);
            let (p1, p2) = (data.point_in_world[i1], data.point_in_world[i2]);
            let d = p2 - p1;
            let seg = d.norm();
            length += seg;
            let (b1, b2) = (model.point_body[i1], model.point_body[i2]);
            let (moving1, moving2) = (model.point_moving[i1], model.point_moving[i2]);
            if seg <= 0.0 || (b1 == b2 && !moving1 && !moving2) {
                continue;
            }
            let u = d / seg;
            // Joints moving the far point but not the near one (and vice versa): r = −∂L/∂q,
            // with ∂p/∂q_c = ω_c × p + v0_c and u·(ω × p) = ω·(p × u).
            let p2xu = p2.cross(&u);
            for &c in &model.between_coords
                [model.between_coords_start[b1 * nb + b2]..model.between_coords_start[b1 * nb + b2 + 1]]
            {
                column[c] -= data.coord_angular[c].dot(&p2xu) + data.coord_linear0[c].dot(&u);
            }
            let p1xu = p1.cross(&u);
            for &c in &model.between_coords
                [model.between_coords_start[b2 * nb + b1]..model.between_coords_start[b2 * nb + b1 + 1]]
            {
                column[c] += data.coord_angular[c].dot(&p1xu) + data.coord_linear0[c].dot(&u);
            }
            // Moving points: their body-frame location depends on a coordinate.
            for (idx, body, sign, moving) in [(i2, b2, -1.0, moving2), (i1, b1, 1.0, moving1)] {
                if !moving {
                    continue;
                }
                if let PointKind::Moving(comps) = &model.path_points[idx].kind {
                    let u_body = data.world_from_body[body].rotation.inverse_transform_vector(&u);
                    for (k, (c, _)) in comps.iter().enumerate() {
                        column[c.0] += sign * u_body[k] * data.point_dlocal[idx][k];
                    }
                }
            }
        }
        data.mt_length[m] = length;
        data.mt_speed[m] = -column.iter().zip(v).map(|(r, vi)| r * vi).sum::<f64>();
    }
}

/// Length, lengthening speed and moment arms of wrapped muscle `m` (on the path points in
/// ground that `data` holds).
fn wrapped_muscle(model: &Model, data: &mut Data, v: &[f64], m: usize) {
    let nq = model.nq();
    // A wrapped path: its tangent points are points of the wrap object's body as far as
    // first derivatives go (the length is stationary in where they touch).
    let length = wrap_path(model, data, m);
    let nodes = std::mem::take(&mut data.wrapped_path[m]);
    let mut column = std::mem::take(&mut data.moment_arm);
    let col = &mut column.as_mut_slice()[m * nq..(m + 1) * nq];
    col.fill(0.0);
    // OpenSim's lengthening speed (every consecutive pair's relative velocity along it)
    // also counts the pairs on one body, surface arcs included, when a stale tangent point
    // puts their levers off their line: `−Σ r_i v_i` misses that.
    let mut same_body_speed = 0.0;
    for w in nodes.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let d = b.position - a.position;
        if a.body == b.body && (a.latest != a.position || b.latest != b.position) && d.norm() > 0.0 {
            let k = (b.latest - a.latest).cross(&(d / d.norm()));
            for &c in &model.between_coords[model.between_coords_start[a.body]..model.between_coords_start[a.body + 1]]
            {
                same_body_speed += v[c] * data.coord_angular[c].dot(&k);
            }
        }
        if a.wrap.is_some() && a.wrap == b.wrap {
            continue;
        }
        let moving = |n: &PathNode| n.point.filter(|&i| model.point_moving[i]);
        segment_moment_arms(
            model,
            data,
            col,
            (a.position, a.latest, a.body, moving(a)),
            (b.position, b.latest, b.body, moving(b)),
        );
    }
    data.mt_length[m] = length;
    data.mt_speed[m] = same_body_speed - col.iter().zip(v).map(|(r, vi)| r * vi).sum::<f64>();
    data.moment_arm = column;
    data.wrapped_path[m] = nodes;
}

/// [`muscle_kinematics`] of the wrapped muscles in `muscles` alone (indices of muscles with
/// wraps; others are skipped): the poses, every path point in ground, then these muscles'
/// lengths, speeds and moment arms, bit-identical to [`muscle_kinematics`]'s. Every other
/// muscle's entries in `data` are left as they were. For the central differences of wrapped
/// paths (`sinew_dynamics::muscle_derivatives`), which need a few muscles at many poses.
///
/// # Panics
/// As [`muscle_kinematics`]; a muscle index out of range.
pub fn wrapped_muscle_kinematics(model: &Model, data: &mut Data, q: &[f64], v: &[f64], muscles: &[usize]) {
    assert_eq!(v.len(), model.nv(), "v has the wrong length");
    forward_kinematics(model, data, q);
    path_points_in_world(model, data, q);
    for &m in muscles {
        if !model.muscles[m].wraps.is_empty() {
            wrapped_muscle(model, data, v, m);
        }
    }
}

/// Hill capacity of every muscle at the lengths and speeds in `data`, strength applied.
#[inline(always)]
fn muscle_forces(model: &Model, data: &mut Data, strength: Option<&[f64]>) {
    if let Some(s) = strength {
        assert_eq!(s.len(), model.nmuscles(), "strength has the wrong length");
    }
    for (m, muscle) in model.muscles.iter().enumerate() {
        let mut c = muscle.hill.capacity(data.mt_length[m], data.mt_speed[m]);
        if let Some(s) = strength {
            let s = s[m];
            c.f_max = c.f_min + s * (c.f_max - c.f_min);
            c.df_max_dlength = c.df_min_dlength + s * (c.df_max_dlength - c.df_min_dlength);
            c.df_max_dspeed *= s;
        }
        data.f_min[m] = c.f_min;
        data.f_max[m] = c.f_max;
        data.capacity[m] = c;
    }
}

/// Position of a body-fixed point in ground after [`forward_kinematics`].
#[must_use]
pub fn body_point_in_world(data: &Data, body: BodyId, local: &Vector3<f64>) -> Vector3<f64> {
    let pose = &data.world_from_body[body.0];
    pose.rotation * local + pose.translation.vector
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing;

    /// A pose away from the defaults, with every coordinate moving.
    fn state(model: &Model) -> (Vec<f64>, Vec<f64>) {
        let q = model.default_q().iter().enumerate().map(|(i, x)| x + 0.1 + 0.05 * i as f64).collect();
        let v = (0..model.nv()).map(|i| 0.3 - 0.2 * i as f64).collect();
        (q, v)
    }

    fn assert_same_bits(a: &Data, b: &Data) {
        let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(a.mt_length.as_slice()), bits(b.mt_length.as_slice()));
        assert_eq!(bits(a.mt_speed.as_slice()), bits(b.mt_speed.as_slice()));
        assert_eq!(bits(a.moment_arm.as_slice()), bits(b.moment_arm.as_slice()));
        assert_eq!(bits(a.f_min.as_slice()), bits(b.f_min.as_slice()));
        assert_eq!(bits(a.f_max.as_slice()), bits(b.f_max.as_slice()));
        assert_eq!(a.point_active, b.point_active);
        for (ca, cb) in a.capacity.iter().zip(&b.capacity) {
            let c = |c: &Capacity| {
                bits(&[c.f_min, c.f_max, c.df_min_dlength, c.df_max_dlength, c.df_max_dspeed, c.norm_fiber_length])
            };
            assert_eq!(c(ca), c(cb));
        }
    }

    #[test]
    fn posed_variants_equal_the_full_ones_bitwise() {
        for spec in [testing::two_link_arm(), testing::pendulum()] {
            let model = spec.compile().unwrap();
            let (q, v) = state(&model);
            let strength: Vec<f64> = (0..model.nmuscles()).map(|m| 0.5 + 0.25 * m as f64).collect();
            for s in [None, Some(strength.as_slice())] {
                let mut full = Data::new(&model);
                muscle_capacity(&model, &mut full, &q, &v, s);
                // A data whose poses come from a separate forward kinematics at the same q.
                let mut posed = Data::new(&model);
                forward_kinematics(&model, &mut posed, &q);
                assert_eq!(posed.posed_q(), Some(q.as_slice()));
                muscle_capacity_posed(&model, &mut posed, &q, &v, s);
                assert_same_bits(&full, &posed);
                muscle_kinematics_posed(&model, &mut posed, &q, &v);
                muscle_kinematics(&model, &mut full, &q, &v);
                assert_same_bits(&full, &posed);
            }
        }
    }

    #[test]
    #[should_panic(expected = "needs the poses of a forward_kinematics at the same q")]
    fn posed_variant_panics_on_another_q() {
        let model = testing::two_link_arm().compile().unwrap();
        let (q, v) = state(&model);
        let mut data = Data::new(&model);
        forward_kinematics(&model, &mut data, &q);
        let mut other = q.clone();
        other[0] += 1e-9;
        muscle_kinematics_posed(&model, &mut data, &other, &v);
    }

    #[test]
    #[should_panic(expected = "no poses")]
    fn posed_variant_panics_without_forward_kinematics() {
        let model = testing::two_link_arm().compile().unwrap();
        let (q, v) = state(&model);
        let mut data = Data::new(&model);
        assert_eq!(data.posed_q(), None);
        muscle_capacity_posed(&model, &mut data, &q, &v, None);
    }
}
