//! `ModelSpec`: the editable, serde-able description of a musculoskeletal model.
//!
//! Importers (OpenSim `.osim`, the project's own JSON) produce it, editors change it (scaling,
//! strength), and [`ModelSpec::compile`] turns it into an immutable [`Model`](crate::Model).
//! All quantities are SI: m, kg, kg·m², rad, N, s.

use serde::{Deserialize, Serialize};

use crate::function::FunctionSpec;
// The muscle-curve types belong to `hill` (which knows nothing of the spec); the Thelen
// parameters are re-exported here, where the spec has always offered them.
use crate::hill::CurveFamily;
pub use crate::hill::ThelenParams;

/// The name every model uses for the fixed world frame (OpenSim's `ground`).
pub const GROUND: &str = "ground";

/// A whole model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSpec {
    /// Model name.
    pub name: String,
    /// Authors and licence of the model (kept with every derived file).
    #[serde(default)]
    pub credits: String,
    /// Where the model came from (file, conversion), for provenance.
    #[serde(default)]
    pub source: String,
    /// Gravity in ground \[m/s²\]; OpenSim's convention is `(0, −9.80665, 0)`, Y up.
    pub gravity: [f64; 3],
    /// Rigid bodies (ground excluded).
    pub bodies: Vec<BodySpec>,
    /// Joints, one per body; each joint's child is a body, its parent a body or ground.
    pub joints: Vec<JointSpec>,
    /// Musculotendon actuators.
    pub muscles: Vec<MuscleSpec>,
    /// Named muscle groups (for strength and fatigue edits).
    #[serde(default)]
    pub groups: Vec<MuscleGroupSpec>,
    /// Foot contact points (used by the balance term).
    #[serde(default)]
    pub contact_points: Vec<ContactPointSpec>,
    /// Torque (or force) actuators on single coordinates: OpenSim's `CoordinateActuator`s,
    /// e.g. the torque-driven arms of Hamner 2010 and Rajagopal 2016.
    #[serde(default)]
    pub actuators: Vec<ActuatorSpec>,
    /// Coordinates that follow others (OpenSim's `CoordinateCouplerConstraint`s with a linear
    /// coupling function), e.g. a patella's angle that equals the knee's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub couplers: Vec<CouplerSpec>,
    /// Surfaces muscle paths wrap over (OpenSim's wrap objects), each fixed on a body.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wrap_objects: Vec<WrapObjectSpec>,
    /// Where wrapped paths touch cylinders: as OpenSim 4.6 computes it (the default) or on the
    /// exact shortest path.
    #[serde(default, skip_serializing_if = "WrapTangents::is_opensim")]
    pub wrap_tangents: WrapTangents,
}

/// How a path's tangent points on a wrap cylinder are placed along its axis (spheres are exact
/// either way; see [`crate::wrap::CylinderTangents`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WrapTangents {
    /// OpenSim 4.6's: an estimate of their heights, refined only in paths with two or more
    /// wraps. Lengths match OpenSim's, and so do moment arms, which OpenSim (and Sinew with
    /// it) computes as if the tangent points were fixed on the cylinder: up to a few tenths of
    /// a millimetre of length off the shortest path, and moment arms that are not quite the
    /// length's derivative.
    #[default]
    OpenSim,
    /// The shortest path (a helix on the cylinder): moment arms are exactly `−∂L/∂q`, so the
    /// spacetime gradient is exact on wrapped paths too; lengths differ from OpenSim's by its
    /// approximation.
    Geodesic,
}

impl WrapTangents {
    /// `true` for [`WrapTangents::OpenSim`].
    #[must_use]
    pub fn is_opensim(&self) -> bool {
        *self == WrapTangents::OpenSim
    }
}

/// The shape of a wrap object, in its own frame (a cylinder's axis is its z): the model's own
/// [`crate::wrap::WrapShape`] (serialized with a `type` tag: `cylinder`, `sphere`,
/// `ellipsoid`, `torus`); [`ModelSpec::compile`] checks its sizes are finite and positive (and a
/// torus's `outer_radius` above its `inner_radius`).
pub type WrapShapeSpec = crate::wrap::WrapShape;

/// A wrap object fixed on a body (OpenSim's `WrapCylinder`, `WrapSphere`, `WrapEllipsoid`,
/// `WrapTorus`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WrapObjectSpec {
    /// Unique name among the wrap objects.
    pub name: String,
    /// The body it is fixed to (or [`GROUND`]).
    pub body: String,
    /// Origin of its frame in the body frame \[m\].
    pub translation: [f64; 3],
    /// Orientation relative to the body: body-fixed X-Y-Z Euler angles \[rad\] (OpenSim's
    /// `xyz_body_rotation`).
    pub orientation: [f64; 3],
    /// Shape and size.
    pub shape: WrapShapeSpec,
    /// The side a path must pass (OpenSim's `quadrant`: `all`, `+x`, `-x`, `+y`, `-y`, `+z`,
    /// `-z`).
    #[serde(default = "default_quadrant")]
    pub quadrant: String,
    /// OpenSim's `active`: an inactive object wraps nothing.
    #[serde(default = "default_true")]
    pub active: bool,
}

fn default_quadrant() -> String {
    "all".to_owned()
}

fn default_true() -> bool {
    true
}

/// A muscle path's use of a wrap object (OpenSim's `PathWrap`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathWrapSpec {
    /// The wrap object's name.
    pub object: String,
    /// OpenSim's `range`: the first and last path point (1-based, inclusive) whose segments
    /// may wrap; `None` (OpenSim's `-1 -1`) for the whole path.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[usize; 2]>,
    /// OpenSim's `method` (`hybrid`, `midpoint` or `axial`): how an ellipsoid chooses its
    /// wrapping plane (cylinders and spheres ignore it).
    #[serde(default = "default_method")]
    pub method: String,
}

fn default_method() -> String {
    "hybrid".to_owned()
}

/// A coordinate held as a linear function of another: `q_dependent = slope · q_independent +
/// intercept` (OpenSim's `CoordinateCouplerConstraint` with a `LinearFunction`, its scale factor
/// folded into both numbers). The dependent coordinate stays in the state (its joint moves its
/// body), but it is no degree of freedom: speeds and accelerations follow (`slope` times the
/// independent one's), the per-frame problem supplies its generalized force as the
/// constraint's, and the spacetime problem moves it with the independent one (a B-spline holds
/// a linear coupling exactly).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CouplerSpec {
    /// Name (OpenSim's constraint name).
    pub name: String,
    /// The coordinate that follows.
    pub dependent: String,
    /// The coordinate it follows.
    pub independent: String,
    /// `∂q_dependent/∂q_independent` (unit of the dependent per unit of the independent), finite.
    pub slope: f64,
    /// `q_dependent` at `q_independent = 0` (rad or m), finite.
    pub intercept: f64,
}

/// A rigid body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodySpec {
    /// Unique name.
    pub name: String,
    /// Mass \[kg\], ≥ 0.
    pub mass: f64,
    /// Centre of mass in the body frame \[m\].
    pub mass_center: [f64; 3],
    /// Inertia about the centre of mass in the body frame \[kg·m²\], OpenSim's order
    /// `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]`.
    pub inertia: [f64; 6],
}

/// A frame fixed on a body: OpenSim's `PhysicalOffsetFrame`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OffsetFrameSpec {
    /// The body it is attached to (or [`GROUND`]).
    pub body: String,
    /// Origin of the frame in the body frame \[m\].
    pub translation: [f64; 3],
    /// Orientation relative to the body: body-fixed X-Y-Z Euler angles \[rad\]
    /// (`R = Rx(o0)·Ry(o1)·Rz(o2)`, OpenSim's convention).
    pub orientation: [f64; 3],
}

/// Whether a coordinate is an angle or a distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionType {
    /// Unit rad.
    Rotational,
    /// Unit m.
    Translational,
}

/// A generalized coordinate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoordinateSpec {
    /// Unique name.
    pub name: String,
    /// Rotational \[rad\] or translational \[m\].
    pub motion_type: MotionType,
    /// Range `[min, max]` (rad or m).
    pub range: [f64; 2],
    /// Default value (rad or m).
    pub default_value: f64,
    /// Default speed (rad/s or m/s).
    #[serde(default)]
    pub default_speed: f64,
    /// OpenSim's `clamped` flag: the value should stay inside `range`.
    #[serde(default)]
    pub clamped: bool,
    /// OpenSim's `locked` flag: the value is held at `default_value`.
    #[serde(default)]
    pub locked: bool,
}

/// One of the six axes of a custom joint's spatial transform.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformAxisSpec {
    /// Axis direction (normalized at compile time). Rotation axes are in the rotating frame,
    /// translation axes in the parent offset frame.
    pub axis: [f64; 3],
    /// The coordinate driving the axis (one of the joint's), or `None` for a constant.
    pub coordinate: Option<String>,
    /// Rotation angle \[rad\] or translation \[m\] as a function of the coordinate.
    pub function: FunctionSpec,
}

/// OpenSim's `CustomJoint`: three rotations applied in turn about axes in the rotating frame,
/// then three translations along the parent offset frame's axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointSpec {
    /// Unique name.
    pub name: String,
    /// Parent offset frame `F`.
    pub parent: OffsetFrameSpec,
    /// Child offset frame `M` (on the child body).
    pub child: OffsetFrameSpec,
    /// The coordinates this joint owns, in order.
    pub coordinates: Vec<CoordinateSpec>,
    /// Rotations 1–3 then translations 1–3.
    pub axes: [TransformAxisSpec; 6],
}

/// Where a muscle path point sits and when it is active.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum PathPointKind {
    /// OpenSim `PathPoint`: fixed in its body.
    Fixed {
        /// Location in the body frame \[m\].
        location: [f64; 3],
    },
    /// OpenSim `ConditionalPathPoint`: active only while `coordinate ∈ [range0, range1]`.
    Conditional {
        /// Location in the body frame \[m\].
        location: [f64; 3],
        /// The coordinate deciding activity.
        coordinate: String,
        /// Active range (inclusive), unit of the coordinate.
        range: [f64; 2],
    },
    /// OpenSim `MovingPathPoint`: each location component a function of a coordinate.
    Moving {
        /// `(coordinate, function)` for x, y and z \[m\] in the body frame.
        location: [MovingComponent; 3],
    },
}

/// One component of a moving path point's location.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MovingComponent {
    /// The coordinate the component depends on.
    pub coordinate: String,
    /// Location component \[m\] as a function of the coordinate.
    pub function: FunctionSpec,
}

/// A muscle path point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathPointSpec {
    /// Name (OpenSim's, e.g. `vas_int_r-P4`).
    pub name: String,
    /// The body it is attached to.
    pub body: String,
    /// Fixed, conditional or moving.
    #[serde(flatten)]
    pub kind: PathPointKind,
}

/// A Hill-type musculotendon unit with a rigid tendon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MuscleSpec {
    /// Unique name.
    pub name: String,
    /// Peak isometric fiber force F₀ \[N\], > 0.
    pub max_isometric_force: f64,
    /// Optimal fiber length l₀ᴹ \[m\], > 0.
    pub optimal_fiber_length: f64,
    /// Tendon slack length lₛᵀ \[m\], ≥ 0.
    pub tendon_slack_length: f64,
    /// Pennation angle at optimal fiber length α₀ \[rad\], in `[0, π/2)`.
    pub pennation_angle_at_optimal: f64,
    /// Maximum contraction velocity \[optimal fiber lengths per second\], > 0.
    pub max_contraction_velocity: f64,
    /// Thelen 2003 curve parameters.
    pub thelen: ThelenParams,
    /// Activation time constant \[s\] (kept for export).
    #[serde(default)]
    pub activation_time_constant: f64,
    /// Deactivation time constant \[s\] (kept for export).
    #[serde(default)]
    pub deactivation_time_constant: f64,
    /// The curve family used for capacity.
    #[serde(default)]
    pub curves: CurveFamily,
    /// Path points from origin to insertion (straight segments between active points).
    pub path: Vec<PathPointSpec>,
    /// Wrap objects the path wraps over, applied in order (OpenSim's `PathWrapSet`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wraps: Vec<PathWrapSpec>,
    /// The curve parameters of a [`CurveFamily::Millard2012`] muscle (OpenSim's defaults when
    /// absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub millard: Option<MillardCurveParams>,
}

/// A Millard 2012 muscle's curve parameters (OpenSim's `ActiveForceLengthCurve`,
/// `ForceVelocityCurve` and `FiberForceLengthCurve` properties).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MillardCurveParams {
    /// Active force–length.
    pub active: crate::millard::ActiveForceLengthParams,
    /// Force–velocity.
    pub velocity: crate::millard::ForceVelocityParams,
    /// Passive (fiber) force–length.
    pub passive: crate::millard::FiberForceLengthParams,
}

/// A named set of muscles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MuscleGroupSpec {
    /// Group name, e.g. `right_leg`, `hip_flexors_r`, or OpenSim's `R_hip_flex`.
    pub name: String,
    /// Member muscle names.
    pub muscles: Vec<String>,
}

/// A point on a body that can touch the ground (heel, metatarsal heads, toe tip).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactPointSpec {
    /// Name, e.g. `heel_r`.
    pub name: String,
    /// Body it is fixed to.
    pub body: String,
    /// Location in the body frame \[m\].
    pub location: [f64; 3],
}

/// An ideal actuator on one coordinate (OpenSim's `CoordinateActuator`): generalized force
/// `u · optimal_force` with the control `u` within `[min_control, max_control]`. In the
/// per-frame problem it is a bounded column beside the muscles, with the effort `ε u²` a muscle
/// pays for its activation squared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActuatorSpec {
    /// Unique name among the actuators.
    pub name: String,
    /// The coordinate it drives.
    pub coordinate: String,
    /// Generalized force per unit control \[N·m for a rotational coordinate, N for a
    /// translational one\], finite and > 0.
    pub optimal_force: f64,
    /// Smallest control (may be −∞).
    pub min_control: f64,
    /// Largest control (may be +∞), ≥ `min_control`.
    pub max_control: f64,
}

/// Optimal force of the actuators [`ModelSpec::drive_unmuscled_coordinates`] adds \[N·m\]:
/// OpenSim's default `CoordinateActuator` in Hamner 2010's and Rajagopal 2016's model files.
pub const UNMUSCLED_ACTUATOR_OPTIMAL_FORCE: f64 = 300.0;

impl ModelSpec {
    /// Adds an ideal torque actuator (optimal force [`UNMUSCLED_ACTUATOR_OPTIMAL_FORCE`],
    /// controls within ±1) on every coordinate that no muscle spans and no actuator drives,
    /// except the root joint's (a floating base has no actuator: its residual is the balance
    /// term) and locked coordinates. This is how Hamner 2010 drives the arms of its running
    /// model, which has no arm muscles. Returns the names of the coordinates it drove.
    ///
    /// A muscle spans a coordinate as [`crate::Model::crossed_coordinates`] says. A spec that
    /// does not compile is left alone (its errors come from [`ModelSpec::compile`]).
    pub fn drive_unmuscled_coordinates(&mut self) -> Vec<String> {
        let Ok(model) = self.compile() else { return Vec::new() };
        let mut spanned: Vec<bool> = (0..model.nq())
            .map(|c| model.is_root_coordinate(c) || model.coordinates()[c].locked || model.coupler_of(c).is_some())
            .collect();
        for a in &self.actuators {
            if let Some(id) = model.coordinate_id(&a.coordinate) {
                spanned[id.0] = true;
            }
        }
        for m in 0..model.nmuscles() {
            for c in model.crossed_coordinates(crate::MuscleId(m)) {
                spanned[c.0] = true;
            }
        }
        let mut driven = Vec::new();
        for (c, coordinate) in model.coordinates().iter().enumerate() {
            if spanned[c] {
                continue;
            }
            let mut name = format!("{}_torque", coordinate.name);
            while self.actuators.iter().any(|a| a.name == name) {
                name.push('_');
            }
            self.actuators.push(ActuatorSpec {
                name,
                coordinate: coordinate.name.clone(),
                optimal_force: UNMUSCLED_ACTUATOR_OPTIMAL_FORCE,
                min_control: -1.0,
                max_control: 1.0,
            });
            driven.push(coordinate.name.clone());
        }
        driven
    }

    /// Sets the capacity curve family of every muscle.
    pub fn set_curve_family(&mut self, family: CurveFamily) {
        for m in &mut self.muscles {
            m.curves = family;
        }
    }

    /// Total mass \[kg\].
    #[must_use]
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }

    /// Names of all coordinates in joint order.
    #[must_use]
    pub fn coordinate_names(&self) -> Vec<&str> {
        self.joints.iter().flat_map(|j| j.coordinates.iter().map(|c| c.name.as_str())).collect()
    }
}
