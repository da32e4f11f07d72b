//! The compiled, immutable [`Model`] and its typed ids.

use nalgebra::{DVector, IsometryMatrix3, Matrix3, Point3, Rotation3, Translation3, Vector3};

use crate::ModelError;
use crate::function::Function;
use crate::hill::HillParams;
use crate::rotation::body_xyz;
use crate::spec::{
    CoordinateSpec, GROUND, JointSpec, ModelSpec, MotionType, MuscleSpec, OffsetFrameSpec, PathPointKind, PathPointSpec,
};

macro_rules! id_type {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub struct $name(pub usize);
        impl $name {
            /// The index into the model's flat arrays.
            #[inline]
            #[must_use]
            pub fn index(self) -> usize {
                self.0
            }
        }
    };
}

id_type!(
    /// A body; `BodyId(0)` is ground, bodies are numbered parent-first.
    BodyId
);
id_type!(
    /// A joint; joint `k` moves body `k + 1`.
    JointId
);
id_type!(
    /// A generalized coordinate: its index in `q` (and in `v`, since `nq == nv`).
    CoordinateId
);
id_type!(
    /// A muscle.
    MuscleId
);

impl BodyId {
    /// The ground body.
    pub const GROUND: BodyId = BodyId(0);
}

/// A compiled rigid body.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Name.
    pub name: String,
    /// Mass \[kg\] (0 for ground).
    pub mass: f64,
    /// Centre of mass in the body frame \[m\].
    pub mass_center: Vector3<f64>,
    /// Inertia about the centre of mass, body frame \[kg·m²\].
    pub inertia: Matrix3<f64>,
    /// Parent body (ground's parent is ground).
    pub parent: BodyId,
}

/// A compiled coordinate.
#[derive(Debug, Clone, PartialEq)]
pub struct Coordinate {
    /// Name.
    pub name: String,
    /// Rotational \[rad\] or translational \[m\].
    pub motion_type: MotionType,
    /// `[min, max]`.
    pub range: [f64; 2],
    /// Default value.
    pub default_value: f64,
    /// Default speed.
    pub default_speed: f64,
    /// OpenSim `clamped`.
    pub clamped: bool,
    /// OpenSim `locked`.
    pub locked: bool,
    /// The joint owning it.
    pub joint: JointId,
}

/// What drives a transform axis.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisDriver {
    /// A fixed value (rad or m).
    Constant(f64),
    /// A function of one of the joint's coordinates.
    Coordinate {
        /// The coordinate.
        coordinate: CoordinateId,
        /// The function.
        function: Function,
    },
}

/// A compiled transform axis.
#[derive(Debug, Clone, PartialEq)]
pub struct TransformAxis {
    /// Unit direction (zero for an unused constant-zero axis).
    pub direction: Vector3<f64>,
    /// Value source.
    pub driver: AxisDriver,
}

/// A compiled custom joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name.
    pub name: String,
    /// Parent body.
    pub parent: BodyId,
    /// Child body (`JointId(k)` moves `BodyId(k + 1)`).
    pub child: BodyId,
    /// Pose of the parent offset frame `F` in the parent body.
    pub parent_from_frame: IsometryMatrix3<f64>,
    /// Pose of the child body in the child offset frame `M` (inverse of the child offset).
    pub frame_from_child: IsometryMatrix3<f64>,
    /// Rotations 1–3, translations 1–3.
    pub axes: [TransformAxis; 6],
    /// First coordinate of this joint.
    pub q_start: usize,
    /// Number of coordinates of this joint.
    pub nq: usize,
}

/// Where a compiled path point sits.
#[derive(Debug, Clone, PartialEq)]
pub enum PointKind {
    /// Fixed in the body \[m\].
    Fixed(Vector3<f64>),
    /// Active while `coordinate ∈ range` (inclusive).
    Conditional {
        /// Location in the body \[m\].
        location: Vector3<f64>,
        /// Deciding coordinate.
        coordinate: CoordinateId,
        /// Active range.
        range: [f64; 2],
    },
    /// Location components as functions of coordinates.
    Moving(Box<[(CoordinateId, Function); 3]>),
}

/// A compiled path point.
#[derive(Debug, Clone, PartialEq)]
pub struct PathPoint {
    /// Body it is attached to.
    pub body: BodyId,
    /// Kind and location.
    pub kind: PointKind,
}

/// A compiled muscle.
#[derive(Debug, Clone, PartialEq)]
pub struct Muscle {
    /// Name.
    pub name: String,
    /// Capacity parameters.
    pub hill: HillParams,
    /// Range of this muscle's points in [`Model::path_points`].
    pub points: std::ops::Range<usize>,
    /// The wrap objects its path wraps over, in order (see [`crate::wrap`]).
    pub wraps: Vec<MuscleWrap>,
}

/// One wrap of a muscle path (OpenSim's `PathWrap`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleWrap {
    /// Index into [`Model::wrap_objects`].
    pub object: usize,
    /// The muscle's path points (0-based, inclusive, indices within the muscle) whose
    /// segments may wrap: OpenSim's `range` less one, the whole path for `-1 -1`.
    pub range: [usize; 2],
    /// OpenSim's `method` for an ellipsoid.
    pub method: crate::wrap::EllipsoidMethod,
}

/// A compiled wrap object: a surface fixed on a body.
#[derive(Debug, Clone, PartialEq)]
pub struct WrapObject {
    /// Name.
    pub name: String,
    /// The body it is fixed to.
    pub body: BodyId,
    /// Its frame in the body frame.
    pub body_from_wrap: IsometryMatrix3<f64>,
    /// Shape and side, in its own frame.
    pub geometry: crate::wrap::WrapGeometry,
    /// OpenSim's `active`.
    pub active: bool,
}

/// A compiled contact point.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactPoint {
    /// Name.
    pub name: String,
    /// Body.
    pub body: BodyId,
    /// Location in the body \[m\].
    pub location: Vector3<f64>,
}

/// A compiled actuator on one coordinate (see [`crate::spec::ActuatorSpec`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    /// Name.
    pub name: String,
    /// The coordinate it drives.
    pub coordinate: CoordinateId,
    /// Generalized force per unit control \[N·m or N\].
    pub optimal_force: f64,
    /// Control bounds `[min, max]` (possibly infinite).
    pub control: [f64; 2],
}

/// A compiled coupler (see [`crate::spec::CouplerSpec`]):
/// `q[dependent] = slope · q[independent] + intercept`.
#[derive(Debug, Clone, PartialEq)]
pub struct Coupler {
    /// Name.
    pub name: String,
    /// The coordinate that follows.
    pub dependent: CoordinateId,
    /// The coordinate it follows.
    pub independent: CoordinateId,
    /// `∂q_dependent/∂q_independent`.
    pub slope: f64,
    /// `q_dependent` at `q_independent = 0` (rad or m).
    pub intercept: f64,
}

/// A compiled muscle group.
#[derive(Debug, Clone, PartialEq)]
pub struct MuscleGroup {
    /// Name.
    pub name: String,
    /// Members, sorted.
    pub muscles: Vec<MuscleId>,
}

/// An immutable, validated musculoskeletal model with flat, parent-first arrays.
///
/// Built by [`ModelSpec::compile`]; share it as `Arc<Model>`. Per-evaluation scratch lives in
/// [`Data`](crate::Data).
#[derive(Debug, Clone)]
pub struct Model {
    pub(crate) spec: ModelSpec,
    /// Gravity in ground \[m/s²\].
    pub gravity: Vector3<f64>,
    pub(crate) bodies: Vec<Body>,
    pub(crate) joints: Vec<Joint>,
    pub(crate) coordinates: Vec<Coordinate>,
    pub(crate) muscles: Vec<Muscle>,
    pub(crate) path_points: Vec<PathPoint>,
    pub(crate) groups: Vec<MuscleGroup>,
    pub(crate) contact_points: Vec<ContactPoint>,
    pub(crate) actuators: Vec<Actuator>,
    pub(crate) couplers: Vec<Coupler>,
    pub(crate) wrap_objects: Vec<WrapObject>,
    pub(crate) wrap_tangents: crate::spec::WrapTangents,
    /// Per coordinate: the coupler that makes it follow another, if any.
    pub(crate) coupler_of: Vec<Option<usize>>,
    /// For bodies `(a, b)`: the joints in `ancestors(b) \ ancestors(a)`, flattened.
    pub(crate) between_start: Vec<usize>,
    pub(crate) between_joints: Vec<JointId>,
    /// The same table flattened to the joints' coordinates (the moment-arm hot loop).
    pub(crate) between_coords_start: Vec<usize>,
    pub(crate) between_coords: Vec<usize>,
    /// Body of every path point, and whether it is a moving point (compact copies).
    pub(crate) point_body: Vec<usize>,
    pub(crate) point_moving: Vec<bool>,
    /// Per muscle: whether any of its points is conditional.
    pub(crate) muscle_has_conditional: Vec<bool>,
    pub(crate) max_points_per_muscle: usize,
    /// Whether the splines continue smoothly beyond their knots ([`Model::with_smooth_spline_ends`]).
    pub(crate) smooth_spline_ends: bool,
}

impl Model {
    /// The same model with every spline (joint functions, moving path points) continued
    /// smoothly beyond its knots instead of linearly as OpenSim does (see
    /// [`crate::SimmSpline`]): identical between the knots, and free of the jump OpenSim's
    /// extrapolation puts into inverse dynamics at the end knots. The spacetime optimization
    /// uses it (its objective must not step where a coordinate leaves a spline's knots, as a
    /// kicking or running knee leaves gait2392's −120°); comparisons with OpenSim use the
    /// model as compiled.
    #[must_use]
    pub fn with_smooth_spline_ends(&self) -> Model {
        let mut m = self.clone();
        for axis in m.joints.iter_mut().flat_map(|j| j.axes.iter_mut()) {
            if let AxisDriver::Coordinate { function, .. } = &mut axis.driver {
                function.set_smooth_ends(true);
            }
        }
        for p in &mut m.path_points {
            if let PointKind::Moving(comps) = &mut p.kind {
                for (_, f) in comps.iter_mut() {
                    f.set_smooth_ends(true);
                }
            }
        }
        m.smooth_spline_ends = true;
        m
    }

    /// Whether the splines continue smoothly beyond their knots ([`Model::with_smooth_spline_ends`]);
    /// `false` for a model as compiled (OpenSim's linear extrapolation).
    #[must_use]
    pub fn has_smooth_spline_ends(&self) -> bool {
        self.smooth_spline_ends
    }

    /// The spec this model was compiled from.
    #[must_use]
    pub fn spec(&self) -> &ModelSpec {
        &self.spec
    }
    /// Model name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.spec.name
    }
    /// Bodies, ground first, parent-first.
    #[must_use]
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }
    /// Joints, parent-first (`joints()[k]` moves `bodies()[k + 1]`).
    #[must_use]
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }
    /// Coordinates in `q` order.
    #[must_use]
    pub fn coordinates(&self) -> &[Coordinate] {
        &self.coordinates
    }
    /// Muscles.
    #[must_use]
    pub fn muscles(&self) -> &[Muscle] {
        &self.muscles
    }
    /// All path points, muscle by muscle.
    #[must_use]
    pub fn path_points(&self) -> &[PathPoint] {
        &self.path_points
    }
    /// Muscle groups.
    #[must_use]
    pub fn groups(&self) -> &[MuscleGroup] {
        &self.groups
    }
    /// Contact points.
    #[must_use]
    pub fn contact_points(&self) -> &[ContactPoint] {
        &self.contact_points
    }
    /// Actuators on single coordinates (OpenSim's `CoordinateActuator`s).
    #[must_use]
    pub fn actuators(&self) -> &[Actuator] {
        &self.actuators
    }
    /// Wrap objects (see [`crate::wrap`]).
    #[must_use]
    pub fn wrap_objects(&self) -> &[WrapObject] {
        &self.wrap_objects
    }
    /// How wrapped paths touch cylinders ([`crate::spec::WrapTangents`]).
    #[must_use]
    pub fn wrap_tangents(&self) -> crate::spec::WrapTangents {
        self.wrap_tangents
    }
    /// Couplers: coordinates that follow others (patellae following knees).
    #[must_use]
    pub fn couplers(&self) -> &[Coupler] {
        &self.couplers
    }
    /// The coupler that makes coordinate `c` follow another, if any (`c` is then no degree of
    /// freedom of its own).
    #[inline]
    #[must_use]
    pub fn coupler_of(&self, c: usize) -> Option<&Coupler> {
        self.coupler_of.get(c).copied().flatten().map(|k| &self.couplers[k])
    }
    /// Sets every dependent coordinate of `q` from its independent one (values, rad or m).
    pub fn enforce_couplers(&self, q: &mut [f64]) {
        for c in &self.couplers {
            q[c.dependent.0] = c.slope * q[c.independent.0] + c.intercept;
        }
    }
    /// Sets every dependent entry of a rate (speeds or accelerations) from its independent one:
    /// `slope` times it (a linear coupling has no velocity-product term).
    pub fn enforce_coupler_rates(&self, rate: &mut [f64]) {
        for c in &self.couplers {
            rate[c.dependent.0] = c.slope * rate[c.independent.0];
        }
    }
    /// Folds a row vector over coordinates (a gradient `∂f/∂q`, or a moment-arm column
    /// `−∂L/∂q`) onto the independent coordinates: `g[i] += slope · g[d]`, `g[d] = 0`, the
    /// chain rule through the couplers (OpenSim's moment arm of a coupled coordinate).
    pub fn fold_couplers(&self, g: &mut [f64]) {
        for c in &self.couplers {
            let d = std::mem::take(&mut g[c.dependent.0]);
            g[c.independent.0] += c.slope * d;
        }
    }
    /// Number of generalized coordinates (dimension of `q`).
    #[must_use]
    pub fn nq(&self) -> usize {
        self.coordinates.len()
    }
    /// Number of generalized speeds (dimension of `v`; equals `nq` for custom joints).
    #[must_use]
    pub fn nv(&self) -> usize {
        self.coordinates.len()
    }
    /// Number of bodies including ground.
    #[must_use]
    pub fn nbodies(&self) -> usize {
        self.bodies.len()
    }
    /// Number of muscles.
    #[must_use]
    pub fn nmuscles(&self) -> usize {
        self.muscles.len()
    }
    /// Total mass \[kg\].
    #[must_use]
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }
    /// Looks a body up by name (`"ground"` is `BodyId(0)`).
    #[must_use]
    pub fn body_id(&self, name: &str) -> Option<BodyId> {
        self.bodies.iter().position(|b| b.name == name).map(BodyId)
    }
    /// Looks a coordinate up by name.
    #[must_use]
    pub fn coordinate_id(&self, name: &str) -> Option<CoordinateId> {
        self.coordinates.iter().position(|c| c.name == name).map(CoordinateId)
    }
    /// Looks a muscle up by name.
    #[must_use]
    pub fn muscle_id(&self, name: &str) -> Option<MuscleId> {
        self.muscles.iter().position(|m| m.name == name).map(MuscleId)
    }
    /// Looks a joint up by name.
    #[must_use]
    pub fn joint_id(&self, name: &str) -> Option<JointId> {
        self.joints.iter().position(|j| j.name == name).map(JointId)
    }
    /// Looks a group up by name.
    #[must_use]
    pub fn group(&self, name: &str) -> Option<&MuscleGroup> {
        self.groups.iter().find(|g| g.name == name)
    }
    /// The default configuration `q` (each coordinate's `default_value`).
    #[must_use]
    pub fn default_q(&self) -> DVector<f64> {
        DVector::from_iterator(self.nq(), self.coordinates.iter().map(|c| c.default_value))
    }
    /// Joints whose motion moves body `b` but not body `a` (`ancestors(b) \ ancestors(a)`),
    /// nearest to the common ancestor first.
    #[must_use]
    pub fn joints_between(&self, a: BodyId, b: BodyId) -> &[JointId] {
        let k = a.0 * self.bodies.len() + b.0;
        &self.between_joints[self.between_start[k]..self.between_start[k + 1]]
    }
    /// Whether coordinate `c` belongs to a joint attached to ground (the root: its
    /// generalized forces are the wrench the environment must supply).
    #[must_use]
    pub fn is_root_coordinate(&self, c: usize) -> bool {
        self.joints[self.coordinates[c].joint.0].parent.0 == 0
    }
    /// Coordinates of [`Model::joints_between`], flattened.
    #[inline]
    #[must_use]
    pub fn coordinates_between(&self, a: BodyId, b: BodyId) -> &[usize] {
        let k = a.0 * self.bodies.len() + b.0;
        &self.between_coords[self.between_coords_start[k]..self.between_coords_start[k + 1]]
    }

    /// The bodies a muscle's path touches: its path points' and its wrap objects', sorted,
    /// without repeats.
    #[must_use]
    pub fn path_bodies(&self, m: MuscleId) -> Vec<BodyId> {
        let muscle = &self.muscles[m.0];
        let mut out: Vec<BodyId> = self.path_points[muscle.points.clone()].iter().map(|p| p.body).collect();
        out.extend(muscle.wraps.iter().map(|w| self.wrap_objects[w.object].body));
        out.sort_unstable();
        out.dedup();
        out
    }

    /// The coordinates a muscle crosses: those of every joint on the tree path between any two
    /// bodies its path touches (path points and wrap objects), plus those driving moving
    /// points. Sorted.
    #[must_use]
    pub fn crossed_coordinates(&self, m: MuscleId) -> Vec<CoordinateId> {
        let points = &self.path_points[self.muscles[m.0].points.clone()];
        let mut out = Vec::new();
        let bodies = self.path_bodies(m);
        for &a in &bodies {
            for &b in &bodies {
                for j in self.joints_between(a, b) {
                    let joint = &self.joints[j.0];
                    out.extend((joint.q_start..joint.q_start + joint.nq).map(CoordinateId));
                }
            }
        }
        for p in points {
            if let PointKind::Moving(comps) = &p.kind {
                out.extend(comps.iter().map(|(c, _)| *c));
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }
}

/// A muscle's wraps resolved: object indices and 0-based point ranges.
fn compile_muscle_wraps(
    m: &crate::spec::MuscleSpec,
    objects: &[crate::spec::WrapObjectSpec],
) -> Result<Vec<MuscleWrap>, ModelError> {
    let n = m.path.len();
    m.wraps
        .iter()
        .map(|w| {
            let object =
                objects.iter().position(|o| o.name == w.object).ok_or_else(|| ModelError::UnknownReference {
                    referrer: format!("muscle `{}`, path wrap", m.name),
                    kind: "wrap object",
                    name: w.object.clone(),
                })?;
            let range = match w.range {
                None => [0, n - 1],
                Some([a, b]) if a >= 1 && a <= b => [a - 1, (b - 1).min(n - 1)],
                Some([a, b]) => {
                    return Err(ModelError::InvalidPath {
                        muscle: m.name.clone(),
                        reason: format!(
                            "path wrap over `{}`: range {a} {b} is not 1-based with first <= last",
                            w.object
                        ),
                    });
                }
            };
            let method = w.method.parse().map_err(|_| ModelError::InvalidPath {
                muscle: m.name.clone(),
                reason: format!(
                    "path wrap over `{}`: method `{}`: expected hybrid, midpoint or axial",
                    w.object, w.method
                ),
            })?;
            Ok(MuscleWrap { object, range, method })
        })
        .collect()
}

fn offset_isometry(f: &OffsetFrameSpec) -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(
        Translation3::new(f.translation[0], f.translation[1], f.translation[2]),
        Rotation3::from_matrix_unchecked(body_xyz(f.orientation)),
    )
}

fn check_finite(element: &str, field: &'static str, v: f64) -> Result<f64, ModelError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ModelError::InvalidValue { element: element.to_owned(), field, value: v, expected: "a finite number" })
    }
}

fn check_all(element: &str, field: &'static str, vs: &[f64]) -> Result<(), ModelError> {
    for &v in vs {
        check_finite(element, field, v)?;
    }
    Ok(())
}

fn check_unique<'a>(kind: &'static str, names: impl Iterator<Item = &'a str>) -> Result<(), ModelError> {
    let mut seen = std::collections::HashSet::new();
    for n in names {
        if !seen.insert(n) {
            return Err(ModelError::DuplicateName { kind, name: n.to_owned() });
        }
    }
    Ok(())
}

impl ModelSpec {
    /// Validates the spec and compiles it into an immutable [`Model`].
    ///
    /// Orders bodies and joints parent-first, assigns coordinate indices, folds function
    /// multipliers, normalizes axes and precomputes the body-pair tables the moment arms use.
    ///
    /// # Errors
    /// A [`ModelError`] naming the element: duplicate names, unknown bodies or coordinates,
    /// non-finite or out-of-bounds parameters, malformed splines, a joint graph that is not a
    /// tree rooted at ground, muscle paths with fewer than two points.
    pub fn compile(&self) -> Result<Model, ModelError> {
        self.check_names()?;
        let gravity = Vector3::from(self.gravity);
        check_all("model", "gravity", &self.gravity)?;
        self.check_joint_graph()?;
        let order = self.parent_first_order()?;
        let bodies = self.compile_bodies(&order)?;
        let (coordinates, joints) = self.compile_joints(&order, &bodies)?;
        let (muscles, path_points) = self.compile_muscles(&bodies, &coordinates)?;
        let groups = self.compile_groups(&muscles)?;
        let contact_points = self.compile_contact_points(&bodies)?;
        let actuators = self.compile_actuators(&coordinates)?;
        let couplers = self.compile_couplers(&coordinates, &joints)?;
        let wrap_objects = self.compile_wrap_objects(&bodies)?;
        let mut coupler_of = vec![None; coordinates.len()];
        for (k, c) in couplers.iter().enumerate() {
            coupler_of[c.dependent.0] = Some(k);
        }
        let pairs = BodyPairTables::new(&bodies, &joints);
        let points = PointTables::new(&muscles, &path_points);
        Ok(Model {
            spec: self.clone(),
            gravity,
            bodies,
            joints,
            coordinates,
            muscles,
            path_points,
            groups,
            contact_points,
            actuators,
            couplers,
            wrap_objects,
            wrap_tangents: self.wrap_tangents,
            coupler_of,
            between_start: pairs.between_start,
            between_joints: pairs.between_joints,
            between_coords_start: pairs.between_coords_start,
            between_coords: pairs.between_coords,
            point_body: points.point_body,
            point_moving: points.point_moving,
            muscle_has_conditional: points.muscle_has_conditional,
            max_points_per_muscle: points.max_points_per_muscle,
            smooth_spline_ends: false,
        })
    }

    /// Names: unique per kind, and no body called [`GROUND`].
    fn check_names(&self) -> Result<(), ModelError> {
        check_unique("body", self.bodies.iter().map(|b| b.name.as_str()))?;
        check_unique("joint", self.joints.iter().map(|j| j.name.as_str()))?;
        check_unique("coordinate", self.coordinate_names().into_iter())?;
        check_unique("muscle", self.muscles.iter().map(|m| m.name.as_str()))?;
        check_unique("group", self.groups.iter().map(|g| g.name.as_str()))?;
        check_unique("actuator", self.actuators.iter().map(|a| a.name.as_str()))?;
        if self.bodies.iter().any(|b| b.name == GROUND) {
            return Err(ModelError::DuplicateName { kind: "body", name: GROUND.to_owned() });
        }
        Ok(())
    }

    /// The index in `self.bodies` of the body called `name`.
    fn body_spec_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// Joint frames on known bodies, never ground as a child, and exactly one inbound joint per
    /// body.
    fn check_joint_graph(&self) -> Result<(), ModelError> {
        for j in &self.joints {
            for (frame, what) in [(&j.parent, "parent frame"), (&j.child, "child frame")] {
                if frame.body != GROUND && self.body_spec_index(&frame.body).is_none() {
                    return Err(ModelError::UnknownReference {
                        referrer: format!("joint `{}`, {what}", j.name),
                        kind: "body",
                        name: frame.body.clone(),
                    });
                }
            }
            if j.child.body == GROUND {
                return Err(ModelError::Topology { reason: format!("joint `{}` has ground as its child", j.name) });
            }
        }
        for b in &self.bodies {
            let n = self.joints.iter().filter(|j| j.child.body == b.name).count();
            if n != 1 {
                return Err(ModelError::Topology {
                    reason: format!("body `{}` is the child of {n} joints; every body needs exactly one", b.name),
                });
            }
        }
        Ok(())
    }

    /// The joint spec indices in parent-first order: breadth-first from ground over the joints.
    fn parent_first_order(&self) -> Result<Vec<usize>, ModelError> {
        let mut order: Vec<usize> = Vec::with_capacity(self.joints.len());
        let mut placed: Vec<&str> = vec![GROUND];
        let mut frontier = 0;
        while frontier < placed.len() {
            let parent = placed[frontier];
            for (k, j) in self.joints.iter().enumerate() {
                if j.parent.body == parent && !order.contains(&k) {
                    order.push(k);
                    placed.push(j.child.body.as_str());
                }
            }
            frontier += 1;
        }
        if order.len() != self.joints.len() {
            return Err(ModelError::Topology {
                reason: "some joints are not connected to ground (a cycle or a detached chain)".to_owned(),
            });
        }
        Ok(order)
    }

    /// Ground, then each joint's child body in `order`, with its mass properties checked.
    fn compile_bodies(&self, order: &[usize]) -> Result<Vec<Body>, ModelError> {
        let mut bodies = vec![Body {
            name: GROUND.to_owned(),
            mass: 0.0,
            mass_center: Vector3::zeros(),
            inertia: Matrix3::zeros(),
            parent: BodyId::GROUND,
        }];
        for &k in order {
            let j = &self.joints[k];
            let b = &self.bodies[self.body_spec_index(&j.child.body).expect("checked above")];
            let element = format!("body `{}`", b.name);
            check_finite(&element, "mass", b.mass)?;
            if b.mass < 0.0 {
                return Err(ModelError::InvalidValue { element, field: "mass", value: b.mass, expected: "mass >= 0" });
            }
            check_all(&element, "mass_center", &b.mass_center)?;
            check_all(&element, "inertia", &b.inertia)?;
            let [ixx, iyy, izz, ixy, ixz, iyz] = b.inertia;
            let parent = body_index(&bodies, &j.parent.body).expect("parent placed before child");
            bodies.push(Body {
                name: b.name.clone(),
                mass: b.mass,
                mass_center: Vector3::from(b.mass_center),
                inertia: Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz),
                parent,
            });
        }
        Ok(bodies)
    }

    /// The joints in `order` with their coordinates (numbered joint by joint) and compiled
    /// transform axes.
    fn compile_joints(&self, order: &[usize], bodies: &[Body]) -> Result<(Vec<Coordinate>, Vec<Joint>), ModelError> {
        let mut coordinates = Vec::new();
        let mut joints = Vec::with_capacity(order.len());
        for (jk, &k) in order.iter().enumerate() {
            let j = &self.joints[k];
            let q_start = coordinates.len();
            for c in &j.coordinates {
                coordinates.push(compile_coordinate(c, JointId(jk))?);
            }
            let axes = [
                compile_axis(j, q_start, 0)?,
                compile_axis(j, q_start, 1)?,
                compile_axis(j, q_start, 2)?,
                compile_axis(j, q_start, 3)?,
                compile_axis(j, q_start, 4)?,
                compile_axis(j, q_start, 5)?,
            ];
            for (frame, field) in [(&j.parent, "parent frame"), (&j.child, "child frame")] {
                let element = format!("joint `{}`, {field}", j.name);
                check_all(&element, "translation", &frame.translation)?;
                check_all(&element, "orientation", &frame.orientation)?;
            }
            joints.push(Joint {
                name: j.name.clone(),
                parent: body_index(bodies, &j.parent.body).expect("checked"),
                child: BodyId(jk + 1),
                parent_from_frame: offset_isometry(&j.parent),
                frame_from_child: offset_isometry(&j.child).inverse(),
                axes,
                q_start,
                nq: j.coordinates.len(),
            });
        }
        Ok((coordinates, joints))
    }

    /// The muscles, their parameters checked, and all their path points (muscle by muscle).
    fn compile_muscles(
        &self,
        bodies: &[Body],
        coordinates: &[Coordinate],
    ) -> Result<(Vec<Muscle>, Vec<PathPoint>), ModelError> {
        let mut muscles = Vec::with_capacity(self.muscles.len());
        let mut path_points = Vec::new();
        for m in &self.muscles {
            let alpha = check_muscle_parameters(m)?;
            if m.path.len() < 2 {
                return Err(ModelError::InvalidPath {
                    muscle: m.name.clone(),
                    reason: format!("{} path points; a path needs at least 2", m.path.len()),
                });
            }
            let start = path_points.len();
            for p in &m.path {
                path_points.push(compile_path_point(m, p, bodies, coordinates)?);
            }
            let mut hill = HillParams::new(
                m.max_isometric_force,
                m.optimal_fiber_length,
                m.tendon_slack_length,
                alpha,
                m.max_contraction_velocity,
                m.thelen,
                m.curves,
            );
            if m.curves == crate::hill::CurveFamily::Millard2012 {
                let p = m.millard.unwrap_or_default();
                let curves = crate::millard::MillardCurves::new(&p.active, &p.velocity, &p.passive).map_err(|e| {
                    ModelError::InvalidPath { muscle: m.name.clone(), reason: format!("Millard curves: {e}") }
                })?;
                hill = hill.with_millard(curves);
            }
            muscles.push(Muscle {
                name: m.name.clone(),
                hill,
                points: start..path_points.len(),
                wraps: compile_muscle_wraps(m, &self.wrap_objects)?,
            });
        }
        Ok((muscles, path_points))
    }

    /// The groups, their members resolved to sorted, deduplicated muscle ids.
    fn compile_groups(&self, muscles: &[Muscle]) -> Result<Vec<MuscleGroup>, ModelError> {
        let mut groups = Vec::with_capacity(self.groups.len());
        for g in &self.groups {
            let mut members = Vec::with_capacity(g.muscles.len());
            for name in &g.muscles {
                let id = muscles.iter().position(|m| &m.name == name).map(MuscleId).ok_or_else(|| {
                    ModelError::UnknownReference {
                        referrer: format!("group `{}`", g.name),
                        kind: "muscle",
                        name: name.clone(),
                    }
                })?;
                members.push(id);
            }
            members.sort_unstable();
            members.dedup();
            groups.push(MuscleGroup { name: g.name.clone(), muscles: members });
        }
        Ok(groups)
    }

    /// The contact points on their bodies.
    fn compile_contact_points(&self, bodies: &[Body]) -> Result<Vec<ContactPoint>, ModelError> {
        let mut contact_points = Vec::with_capacity(self.contact_points.len());
        for c in &self.contact_points {
            let referrer = format!("contact point `{}`", c.name);
            check_all(&referrer, "location", &c.location)?;
            contact_points.push(ContactPoint {
                name: c.name.clone(),
                body: find_body(bodies, &referrer, &c.body)?,
                location: Vector3::from(c.location),
            });
        }
        Ok(contact_points)
    }

    fn compile_wrap_objects(&self, bodies: &[Body]) -> Result<Vec<WrapObject>, ModelError> {
        use crate::wrap::{WrapGeometry, WrapShape};
        check_unique("wrap object", self.wrap_objects.iter().map(|w| w.name.as_str()))?;
        let mut out = Vec::with_capacity(self.wrap_objects.len());
        for w in &self.wrap_objects {
            let element = format!("wrap object `{}`", w.name);
            let body = body_index(bodies, &w.body).ok_or_else(|| ModelError::UnknownReference {
                referrer: element.clone(),
                kind: "body",
                name: w.body.clone(),
            })?;
            check_all(&element, "translation", &w.translation)?;
            check_all(&element, "xyz_body_rotation", &w.orientation)?;
            let positive = |field: &'static str, v: f64| {
                if v.is_finite() && v > 0.0 {
                    Ok(v)
                } else {
                    Err(ModelError::InvalidValue {
                        element: element.clone(),
                        field,
                        value: v,
                        expected: "finite and > 0 [m]",
                    })
                }
            };
            let shape = match w.shape {
                WrapShape::Cylinder { radius, length } => {
                    WrapShape::Cylinder { radius: positive("radius", radius)?, length: positive("length", length)? }
                }
                WrapShape::Sphere { radius } => WrapShape::Sphere { radius: positive("radius", radius)? },
                WrapShape::Ellipsoid { radii } => WrapShape::Ellipsoid {
                    radii: [
                        positive("dimensions", radii[0])?,
                        positive("dimensions", radii[1])?,
                        positive("dimensions", radii[2])?,
                    ],
                },
                WrapShape::Torus { inner_radius, outer_radius } => {
                    let (inner_radius, outer_radius) =
                        (positive("inner_radius", inner_radius)?, positive("outer_radius", outer_radius)?);
                    // OpenSim refuses a ring no larger than its tube.
                    if outer_radius <= inner_radius {
                        return Err(ModelError::InvalidValue {
                            element: element.clone(),
                            field: "outer_radius",
                            value: outer_radius,
                            expected: "> inner_radius [m]",
                        });
                    }
                    WrapShape::Torus { inner_radius, outer_radius }
                }
            };
            let quadrant = w.quadrant.parse().map_err(|_| ModelError::InvalidPath {
                muscle: element.clone(),
                reason: format!("quadrant `{}`: expected all, +x, -x, +y, -y, +z or -z", w.quadrant),
            })?;
            out.push(WrapObject {
                name: w.name.clone(),
                body,
                body_from_wrap: offset_isometry(&OffsetFrameSpec {
                    body: w.body.clone(),
                    translation: w.translation,
                    orientation: w.orientation,
                }),
                geometry: WrapGeometry { shape, quadrant },
                active: w.active,
            });
        }
        Ok(out)
    }

    fn compile_couplers(&self, coordinates: &[Coordinate], joints: &[Joint]) -> Result<Vec<Coupler>, ModelError> {
        let mut out: Vec<Coupler> = Vec::with_capacity(self.couplers.len());
        let find = |element: &str, name: &str| -> Result<usize, ModelError> {
            coordinates.iter().position(|c| c.name == name).ok_or_else(|| ModelError::UnknownReference {
                referrer: element.to_owned(),
                kind: "coordinate",
                name: name.to_owned(),
            })
        };
        for c in &self.couplers {
            let element = format!("coupler `{}`", c.name);
            let d = find(&element, &c.dependent)?;
            let i = find(&element, &c.independent)?;
            check_finite(&element, "slope", c.slope)?;
            check_finite(&element, "intercept", c.intercept)?;
            let root = |k: usize| joints[coordinates[k].joint.0].parent.0 == 0;
            let invalid = |reason: &str| ModelError::Topology { reason: format!("{element}: {reason}") };
            if d == i {
                return Err(invalid("a coordinate cannot follow itself"));
            }
            if root(d) {
                return Err(invalid(
                    "the dependent coordinate belongs to the root joint (a floating base follows nothing)",
                ));
            }
            if coordinates[d].locked {
                return Err(invalid("the dependent coordinate is locked"));
            }
            if out.iter().any(|o| o.dependent.0 == d) {
                return Err(invalid("the dependent coordinate already follows another coupler"));
            }
            if out.iter().any(|o| o.dependent.0 == i || o.independent.0 == d)
                || self.couplers.iter().any(|o| o.dependent == c.independent)
            {
                return Err(invalid("couplers may not chain (a dependent coordinate followed by another)"));
            }
            out.push(Coupler {
                name: c.name.clone(),
                dependent: CoordinateId(d),
                independent: CoordinateId(i),
                slope: c.slope,
                intercept: c.intercept,
            });
        }
        Ok(out)
    }

    /// The actuators on their coordinates.
    fn compile_actuators(&self, coordinates: &[Coordinate]) -> Result<Vec<Actuator>, ModelError> {
        let mut out = Vec::with_capacity(self.actuators.len());
        for a in &self.actuators {
            let element = format!("actuator `{}`", a.name);
            let Some(c) = coordinates.iter().position(|c| c.name == a.coordinate) else {
                return Err(ModelError::UnknownReference {
                    referrer: element,
                    kind: "coordinate",
                    name: a.coordinate.clone(),
                });
            };
            if !(a.optimal_force.is_finite() && a.optimal_force > 0.0) {
                return Err(ModelError::InvalidValue {
                    element,
                    field: "optimal_force",
                    value: a.optimal_force,
                    expected: "finite and > 0 (N·m or N per unit control)",
                });
            }
            for (field, v) in [("min_control", a.min_control), ("max_control", a.max_control)] {
                if v.is_nan() {
                    return Err(ModelError::InvalidValue {
                        element,
                        field,
                        value: v,
                        expected: "a number (±inf allowed)",
                    });
                }
            }
            if a.min_control > a.max_control {
                return Err(ModelError::InvalidValue {
                    element,
                    field: "min_control",
                    value: a.min_control,
                    expected: "at most max_control",
                });
            }
            out.push(Actuator {
                name: a.name.clone(),
                coordinate: CoordinateId(c),
                optimal_force: a.optimal_force,
                control: [a.min_control, a.max_control],
            });
        }
        Ok(out)
    }
}

/// The compiled body called `name`.
fn body_index(bodies: &[Body], name: &str) -> Option<BodyId> {
    bodies.iter().position(|b| b.name == name).map(BodyId)
}

/// The compiled body called `name`, or an error naming `referrer`.
fn find_body(bodies: &[Body], referrer: &str, name: &str) -> Result<BodyId, ModelError> {
    body_index(bodies, name).ok_or_else(|| ModelError::UnknownReference {
        referrer: referrer.to_owned(),
        kind: "body",
        name: name.to_owned(),
    })
}

/// The compiled coordinate called `name`, or an error naming `referrer`.
fn find_coordinate(coordinates: &[Coordinate], referrer: &str, name: &str) -> Result<CoordinateId, ModelError> {
    coordinates.iter().position(|c| c.name == name).map(CoordinateId).ok_or_else(|| ModelError::UnknownReference {
        referrer: referrer.to_owned(),
        kind: "coordinate",
        name: name.to_owned(),
    })
}

/// One coordinate of joint `joint`, its range and defaults checked.
fn compile_coordinate(c: &CoordinateSpec, joint: JointId) -> Result<Coordinate, ModelError> {
    let element = format!("coordinate `{}`", c.name);
    check_all(&element, "range", &c.range)?;
    check_finite(&element, "default_value", c.default_value)?;
    check_finite(&element, "default_speed", c.default_speed)?;
    if c.range[0] > c.range[1] {
        return Err(ModelError::InvalidValue {
            element,
            field: "range",
            value: c.range[0],
            expected: "range[0] <= range[1]",
        });
    }
    Ok(Coordinate {
        name: c.name.clone(),
        motion_type: c.motion_type,
        range: c.range,
        default_value: c.default_value,
        default_speed: c.default_speed,
        clamped: c.clamped,
        locked: c.locked,
        joint,
    })
}

/// Transform axis `i` of joint `j` (whose coordinates start at `q_start`): its function
/// compiled (a constant one becomes [`AxisDriver::Constant`]) and its direction normalized.
fn compile_axis(j: &JointSpec, q_start: usize, i: usize) -> Result<TransformAxis, ModelError> {
    let a = &j.axes[i];
    let element = format!("joint `{}`, transform axis {}", j.name, i + 1);
    check_all(&element, "axis", &a.axis)?;
    let dir = Vector3::from(a.axis);
    let function = a.function.compile(&element)?;
    let driver = match &a.coordinate {
        None => AxisDriver::Constant(function.value(0.0)),
        Some(name) => {
            let local =
                j.coordinates.iter().position(|c| &c.name == name).ok_or_else(|| ModelError::UnknownReference {
                    referrer: element.clone(),
                    kind: "coordinate of this joint",
                    name: name.clone(),
                })?;
            if function.is_constant() {
                AxisDriver::Constant(function.value(0.0))
            } else {
                AxisDriver::Coordinate { coordinate: CoordinateId(q_start + local), function }
            }
        }
    };
    let unused = matches!(driver, AxisDriver::Constant(v) if v == 0.0);
    let norm = dir.norm();
    if norm < 1e-12 && !unused {
        return Err(ModelError::InvalidValue { element, field: "axis", value: norm, expected: "a non-zero axis" });
    }
    let direction = if norm < 1e-12 { Vector3::zeros() } else { dir / norm };
    Ok(TransformAxis { direction, driver })
}

/// Checks a muscle's Hill and Thelen parameters; returns its pennation angle at optimal length.
fn check_muscle_parameters(m: &MuscleSpec) -> Result<f64, ModelError> {
    let element = format!("muscle `{}`", m.name);
    let positive = |field: &'static str, v: f64| -> Result<f64, ModelError> {
        check_finite(&element, field, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(ModelError::InvalidValue { element: element.clone(), field, value: v, expected: "a positive number" })
        }
    };
    positive("max_isometric_force", m.max_isometric_force)?;
    positive("optimal_fiber_length", m.optimal_fiber_length)?;
    positive("max_contraction_velocity", m.max_contraction_velocity)?;
    positive("KshapeActive", m.thelen.kshape_active)?;
    positive("KshapePassive", m.thelen.kshape_passive)?;
    positive("FmaxMuscleStrain", m.thelen.fmax_muscle_strain)?;
    positive("Af", m.thelen.af)?;
    check_finite(&element, "FmaxTendonStrain", m.thelen.fmax_tendon_strain)?;
    check_finite(&element, "tendon_slack_length", m.tendon_slack_length)?;
    if m.tendon_slack_length < 0.0 {
        return Err(ModelError::InvalidValue {
            element,
            field: "tendon_slack_length",
            value: m.tendon_slack_length,
            expected: "tendon_slack_length >= 0",
        });
    }
    check_finite(&element, "Flen", m.thelen.flen)?;
    if m.thelen.flen <= 1.0 {
        return Err(ModelError::InvalidValue { element, field: "Flen", value: m.thelen.flen, expected: "Flen > 1" });
    }
    let alpha = check_finite(&element, "pennation_angle_at_optimal", m.pennation_angle_at_optimal)?;
    if !(0.0..std::f64::consts::FRAC_PI_2).contains(&alpha) {
        return Err(ModelError::InvalidValue {
            element,
            field: "pennation_angle_at_optimal",
            value: alpha,
            expected: "0 <= angle < pi/2",
        });
    }
    Ok(alpha)
}

/// One path point of muscle `m`, on its body, with its coordinates and functions resolved.
fn compile_path_point(
    m: &MuscleSpec,
    p: &PathPointSpec,
    bodies: &[Body],
    coordinates: &[Coordinate],
) -> Result<PathPoint, ModelError> {
    let referrer = format!("muscle `{}`, path point `{}`", m.name, p.name);
    let body = find_body(bodies, &referrer, &p.body)?;
    let kind = match &p.kind {
        PathPointKind::Fixed { location } => {
            check_all(&referrer, "location", location)?;
            PointKind::Fixed(Vector3::from(*location))
        }
        PathPointKind::Conditional { location, coordinate, range } => {
            check_all(&referrer, "location", location)?;
            check_all(&referrer, "range", range)?;
            PointKind::Conditional {
                location: Vector3::from(*location),
                coordinate: find_coordinate(coordinates, &referrer, coordinate)?,
                range: *range,
            }
        }
        PathPointKind::Moving { location } => {
            let comp = |i: usize| -> Result<(CoordinateId, Function), ModelError> {
                let c = &location[i];
                Ok((find_coordinate(coordinates, &referrer, &c.coordinate)?, c.function.compile(&referrer)?))
            };
            PointKind::Moving(Box::new([comp(0)?, comp(1)?, comp(2)?]))
        }
    };
    Ok(PathPoint { body, kind })
}

/// The body-pair tables of [`Model::joints_between`] and [`Model::coordinates_between`]: for
/// bodies `(a, b)`, the joints in `ancestors(b) \ ancestors(a)` (root side first), and the
/// same flattened to those joints' coordinates.
struct BodyPairTables {
    between_start: Vec<usize>,
    between_joints: Vec<JointId>,
    between_coords_start: Vec<usize>,
    between_coords: Vec<usize>,
}

impl BodyPairTables {
    /// The tables of the parent-first `bodies` and their `joints`.
    fn new(bodies: &[Body], joints: &[Joint]) -> Self {
        let nb = bodies.len();
        let ancestors = |b: BodyId| {
            let mut chain = Vec::new();
            let mut cur = b;
            while cur != BodyId::GROUND {
                chain.push(JointId(cur.0 - 1));
                cur = bodies[cur.0].parent;
            }
            chain.reverse();
            chain
        };
        let mut between_start = Vec::with_capacity(nb * nb + 1);
        let mut between_joints = Vec::new();
        for a in 0..nb {
            let anc_a = ancestors(BodyId(a));
            for b in 0..nb {
                between_start.push(between_joints.len());
                between_joints.extend(ancestors(BodyId(b)).into_iter().filter(|j| !anc_a.contains(j)));
            }
        }
        between_start.push(between_joints.len());
        let mut between_coords_start = Vec::with_capacity(nb * nb + 1);
        let mut between_coords = Vec::new();
        for k in 0..nb * nb {
            between_coords_start.push(between_coords.len());
            for j in &between_joints[between_start[k]..between_start[k + 1]] {
                let joint = &joints[j.0];
                between_coords.extend(joint.q_start..joint.q_start + joint.nq);
            }
        }
        between_coords_start.push(between_coords.len());
        Self { between_start, between_joints, between_coords_start, between_coords }
    }
}

/// Compact per-point and per-muscle copies for the moment-arm hot loop.
struct PointTables {
    /// Body of every path point.
    point_body: Vec<usize>,
    /// Whether every path point is a moving point.
    point_moving: Vec<bool>,
    /// Per muscle: whether any of its points is conditional.
    muscle_has_conditional: Vec<bool>,
    /// The most path points of one muscle.
    max_points_per_muscle: usize,
}

impl PointTables {
    /// The tables of `muscles` and their `path_points`.
    fn new(muscles: &[Muscle], path_points: &[PathPoint]) -> Self {
        Self {
            point_body: path_points.iter().map(|p| p.body.0).collect(),
            point_moving: path_points.iter().map(|p| matches!(p.kind, PointKind::Moving(_))).collect(),
            muscle_has_conditional: muscles
                .iter()
                .map(|m| path_points[m.points.clone()].iter().any(|p| matches!(p.kind, PointKind::Conditional { .. })))
                .collect(),
            max_points_per_muscle: muscles.iter().map(|m| m.points.len()).max().unwrap_or(0),
        }
    }
}

/// Transforms a body-frame point to ground.
#[inline]
#[must_use]
pub fn point_in_world(world_from_body: &IsometryMatrix3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
    (world_from_body * Point3::from(*p)).coords
}
