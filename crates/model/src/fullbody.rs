//! Sinew's full-body model: a legs-and-trunk model (gait2392) with two muscle-driven arms built
//! from OpenSim's arm26 and de Leva's (1996) segment anthropometry.
//!
//! [`with_arms`] takes the two models as they are imported and returns one:
//!
//! - **Arm geometry and muscles** from arm26 (Holzbaur et al. 2005, simplified by the OpenSim
//!   team; CC BY 3.0): its humerus and forearm frames, elbow joint, the shoulder-elevation
//!   axis, the six muscles (triceps long, lateral and medial heads, biceps long and short
//!   heads, brachialis) with their path points and the four wrap objects. arm26's `base` (the
//!   thorax and scapula, fixed to its ground) becomes the legs model's torso: its points and
//!   wrap objects move by one translation, [`shoulder_offset`]. The right arm is arm26's; the
//!   left arm its mirror image in the torso's sagittal plane (z → −z), with rotation axes
//!   mirrored so that each coordinate means the same motion on both sides (flexion is flexion).
//! - **The shoulder** gets three rotations: arm26's elevation (`arm_flex`, its muscles' axis),
//!   then adduction (`arm_add`, about arm26's second rotation axis, near the torso's x) and
//!   internal rotation (`arm_rot`, about the humerus's long axis y), so at `arm_add = arm_rot =
//!   0` the arm is arm26's exactly. arm26's muscles were built for elevation only: the other
//!   two rotations get ideal torque actuators (as Rajagopal 2016's and Hamner 2010's arms).
//!   The forearm and hand are split at the wrist (a weld), so a motion capture's wrist can aim
//!   the forearm. The elbow is clamped to arm26's range (0 to 130°): it does not hyperextend.
//! - **Mass properties** from de Leva (1996, Table 4, males; [`DE_LEVA`]): each arm segment's
//!   mass as a fraction of the whole model's mass, its centre of mass along the segment and its
//!   radii of gyration, with segment lengths scaled by arm26's humerus over de Leva's upper arm.
//! - **The torso** gives up exactly what the arms add: gait2392's torso is the head, arms and
//!   trunk in one body (HAT), so the arms' mass, centre of mass and inertia at the default pose
//!   (arms hanging, elbows straight) are subtracted from it. The model's total mass is
//!   unchanged, and with the arms at their default pose the rest of the body's dynamics are
//!   gait2392's.
//! - **The shoulder's place** on the torso ([`SHOULDER_IN_TORSO`]): above the lumbar joint at
//!   the height Winter's segment proportions give (shoulder at 0.818 H, hip at 0.530 H; Drillis
//!   & Contini 1966, in Winter 2009, Fig. 4.1), arm26's own distance from the midline.
//!
//! Units: m, kg, kg·m², rad. Frames: OpenSim's (x forward, y up, z right).

use nalgebra::{Matrix3, Vector3};

use crate::ModelError;
use crate::spec::{
    ActuatorSpec, BodySpec, JointSpec, ModelSpec, MuscleGroupSpec, MuscleSpec, OffsetFrameSpec, PathPointKind,
    TransformAxisSpec, UNMUSCLED_ACTUATOR_OPTIMAL_FORCE,
};
use crate::wrap::Quadrant;
use crate::{Data, FunctionSpec, forward_kinematics, muscle_kinematics};

/// One segment's anthropometry (de Leva 1996, Table 4, males).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentAnthropometry {
    /// Mass as a fraction of the whole body's.
    pub mass_fraction: f64,
    /// Segment length \[m\] of de Leva's reference male (stature 1.741 m).
    pub length: f64,
    /// Centre of mass from the proximal joint centre, as a fraction of the length.
    pub mass_center: f64,
    /// Radii of gyration about the sagittal (antero-posterior, x), transverse (medio-lateral, z)
    /// and longitudinal (y) axes, as fractions of the length.
    pub gyration: [f64; 3],
}

/// de Leva's (1996) adjustments of Zatsiorsky–Seluyanov's segment parameters, Table 4, males:
/// upper arm (shoulder to elbow joint centre), forearm (elbow to wrist joint centre), hand
/// (wrist joint centre to the third metacarpale; its radii relative to that length).
///
/// de Leva P. (1996) Adjustments to Zatsiorsky–Seluyanov's segment inertia parameters.
/// *J. Biomech.* 29(9):1223–1230.
pub const DE_LEVA: [SegmentAnthropometry; 3] = [
    SegmentAnthropometry {
        mass_fraction: 0.0271,
        length: 0.2817,
        mass_center: 0.5772,
        gyration: [0.285, 0.269, 0.158],
    },
    SegmentAnthropometry {
        mass_fraction: 0.0162,
        length: 0.2689,
        mass_center: 0.4574,
        gyration: [0.276, 0.265, 0.121],
    },
    SegmentAnthropometry {
        mass_fraction: 0.0061,
        length: 0.0862,
        mass_center: 0.7900,
        gyration: [0.628, 0.513, 0.401],
    },
];

/// The right shoulder joint centre in the legs model's torso frame \[m\] (gait2392's torso
/// origin is the lumbar joint centre): straight above the lumbar joint (x = 0), 0.370 m up and
/// arm26's 0.17 m to the right.
///
/// The height: Winter's proportions put the shoulder 0.818 H − 0.530 H = 0.288 H above the hip
/// joint, 0.518 m for the stature H = 1.797 m that arm26's humerus implies (its 0.2907 m over
/// de Leva's 0.2817 m for 1.741 m); gait2392's lumbar joint is 0.148 m above its hip joint
/// centres, which leaves 0.370 m.
pub const SHOULDER_IN_TORSO: [f64; 3] = [0.0, 0.370, 0.17];

/// Ranges of the shoulder's adduction and internal rotation \[rad\] (−120° … 90°, ±90°): the
/// anatomical ranges OpenSim's full-body models give these rotations. Elevation and the elbow
/// keep arm26's ranges.
pub const SHOULDER_RANGES: [[f64; 2]; 2] = [
    [-2.094_395_102_393_195, std::f64::consts::FRAC_PI_2],
    [-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2],
];

/// arm26's parts, found by their roles.
struct ArmParts<'a> {
    base: &'a str,
    humerus: &'a str,
    forearm: &'a str,
    shoulder: &'a JointSpec,
    elbow: &'a JointSpec,
}

fn assembly_error(reason: impl Into<String>) -> ModelError {
    ModelError::Topology { reason: format!("building the full-body model: {}", reason.into()) }
}

impl<'a> ArmParts<'a> {
    fn find(arm: &'a ModelSpec) -> Result<Self, ModelError> {
        let humerus = arm
            .bodies
            .iter()
            .find(|b| b.name.contains("humerus"))
            .ok_or_else(|| assembly_error("the arm model has no body named like `humerus`"))?;
        let shoulder = arm
            .joints
            .iter()
            .find(|j| j.child.body == humerus.name)
            .ok_or_else(|| assembly_error(format!("no joint moves `{}`", humerus.name)))?;
        let elbow = arm
            .joints
            .iter()
            .find(|j| j.parent.body == humerus.name)
            .ok_or_else(|| assembly_error(format!("no joint below `{}` (the elbow)", humerus.name)))?;
        for (j, n) in [(shoulder, 1), (elbow, 1)] {
            if j.coordinates.len() != n || j.axes[0].coordinate.as_deref() != Some(j.coordinates[0].name.as_str()) {
                return Err(assembly_error(format!(
                    "joint `{}`: expected one coordinate on its first rotation (arm26's layout)",
                    j.name
                )));
            }
            let frames_plain = j.child.translation == [0.0; 3]
                && j.child.orientation == [0.0; 3]
                && j.parent.orientation == [0.0; 3]
                && j.axes[1..].iter().all(|a| a.coordinate.is_none() && a.function.is_constant());
            let fixed_zero =
                j.axes[1..].iter().all(|a| matches!(a.function, FunctionSpec::Constant { value } if value == 0.0));
            if !frames_plain || !fixed_zero {
                return Err(assembly_error(format!(
                    "joint `{}`: expected arm26's plain frames (no child offset, no orientations, fixed axes at 0)",
                    j.name
                )));
            }
        }
        if arm
            .bodies
            .iter()
            .any(|b| b.name != shoulder.parent.body && b.name != humerus.name && b.name != elbow.child.body)
        {
            return Err(assembly_error("the arm model has bodies beyond base, humerus and forearm"));
        }
        Ok(Self { base: &shoulder.parent.body, humerus: &humerus.name, forearm: &elbow.child.body, shoulder, elbow })
    }
}

/// The translation that takes arm26's `base` frame onto the torso's \[m\]: the shoulder's place
/// in the torso ([`SHOULDER_IN_TORSO`]) less its place in `base`.
#[must_use]
pub fn shoulder_offset(arm_shoulder_in_base: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|k| SHOULDER_IN_TORSO[k] - arm_shoulder_in_base[k])
}

/// Mirror in the sagittal plane (z → −z) or not.
#[derive(Clone, Copy)]
struct Side {
    suffix: &'static str,
    mirror: bool,
}

impl Side {
    fn point(self, p: [f64; 3]) -> [f64; 3] {
        if self.mirror { [p[0], p[1], -p[2]] } else { p }
    }
    /// A rotation axis: a pseudo-vector, so mirrored as `−M a` (the same coordinate then turns
    /// the mirrored body the mirrored way).
    fn rotation_axis(self, a: [f64; 3]) -> [f64; 3] {
        if self.mirror { [-a[0], -a[1], a[2]] } else { a }
    }
    /// Body-fixed XYZ Euler angles of `M R M`.
    fn orientation(self, o: [f64; 3]) -> [f64; 3] {
        if self.mirror { [-o[0], -o[1], o[2]] } else { o }
    }
    fn inertia(self, i: [f64; 6]) -> [f64; 6] {
        if self.mirror { [i[0], i[1], i[2], i[3], -i[4], -i[5]] } else { i }
    }
    fn name(self, n: &str) -> String {
        format!("{n}_{}", self.suffix)
    }
}

const SIDES: [Side; 2] = [Side { suffix: "r", mirror: false }, Side { suffix: "l", mirror: true }];

fn fixed_axis(axis: [f64; 3]) -> TransformAxisSpec {
    TransformAxisSpec { axis, coordinate: None, function: FunctionSpec::Constant { value: 0.0 } }
}

fn rotation(axis: [f64; 3], coordinate: &str) -> TransformAxisSpec {
    TransformAxisSpec {
        axis,
        coordinate: Some(coordinate.to_owned()),
        function: FunctionSpec::Linear { slope: 1.0, intercept: 0.0 },
    }
}

/// A segment's body from de Leva's figures: mass `fraction × total`, centre of mass at
/// `mass_center × distal` (the distal joint centre in the body frame), principal axes along
/// the body frame.
fn segment(name: String, a: &SegmentAnthropometry, total_mass: f64, distal: Vector3<f64>, length: f64) -> BodySpec {
    let mass = a.mass_fraction * total_mass;
    let c = distal * a.mass_center;
    let [sag, trans, long] = a.gyration.map(|r| mass * (r * length).powi(2));
    BodySpec { name, mass, mass_center: [c.x, c.y, c.z], inertia: [sag, long, trans, 0.0, 0.0, 0.0] }
}

/// The legs model with both arms (see the module's documentation).
///
/// `legs` must have a body `torso` (gait2392's: its origin the lumbar joint); `arm` must be
/// laid out as arm26 (a base body, a humerus moved by a one-coordinate shoulder, a forearm
/// moved by a one-coordinate elbow, plain joint frames).
///
/// # Errors
/// [`ModelError::Topology`] when either model is not laid out as expected, or when the torso
/// cannot give up the arms' mass and inertia (a torso lighter than the arms, or an inertia
/// that would not be physical).
pub fn with_arms(legs: &ModelSpec, arm: &ModelSpec) -> Result<ModelSpec, ModelError> {
    const TORSO: &str = "torso";
    let parts = ArmParts::find(arm)?;
    if !legs.bodies.iter().any(|b| b.name == TORSO) {
        return Err(assembly_error("the legs model has no body `torso`"));
    }
    let total_mass: f64 = legs.bodies.iter().map(|b| b.mass).sum();
    let offset = shoulder_offset(parts.shoulder.parent.translation);
    // Segment lengths: de Leva's, scaled by arm26's humerus over de Leva's upper arm.
    let elbow_at = Vector3::from(parts.elbow.parent.translation);
    let scale = elbow_at.norm() / DE_LEVA[0].length;
    let forearm_length = DE_LEVA[1].length * scale;
    let hand_length = DE_LEVA[2].length * scale;
    let wrist_at = Vector3::new(0.0, -forearm_length, 0.0);
    let hand_end = Vector3::new(0.0, -hand_length, 0.0);

    let mut spec = legs.clone();
    spec.name = format!("{} with arms ({})", legs.name, arm.name);
    spec.source = format!(
        "sinew_model::fullbody::with_arms: legs and trunk from `{}`, arms from `{}` (mirrored for the left), \
         de Leva (1996) segment mass properties",
        legs.source, arm.source
    );
    spec.credits = format!(
        "Legs and trunk: {}\n\nArms (geometry, muscles, wrapping; mirrored for the left arm): {}\n\nArm segment masses, \
         centres of mass and inertias: de Leva P. (1996) Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters. \
         J. Biomech. 29(9):1223-1230. Assembled by Sinew (see sinew_model::fullbody).",
        legs.credits.trim(),
        arm.credits.trim()
    );
    let map = ArmMap { parts: &parts, offset };
    let flex_axis = parts.shoulder.axes[0].axis;
    let dominant = |k: usize| {
        parts.shoulder.axes[1..3]
            .iter()
            .map(|a| a.axis)
            .max_by(|a, b| a[k].abs().total_cmp(&b[k].abs()))
            .expect("two axes")
    };
    let (add_axis, rot_axis) = (dominant(0), dominant(1));
    let arm_coordinate = &parts.shoulder.coordinates[0];
    let elbow_coordinate = &parts.elbow.coordinates[0];

    for side in SIDES {
        let humerus = segment(side.name("humerus"), &DE_LEVA[0], total_mass, elbow_at, elbow_at.norm());
        let ulna = segment(side.name("ulna"), &DE_LEVA[1], total_mass, wrist_at, forearm_length);
        let hand = segment(side.name("hand"), &DE_LEVA[2], total_mass, hand_end, hand_length);
        for mut b in [humerus, ulna, hand] {
            b.mass_center = side.point(b.mass_center);
            b.inertia = side.inertia(b.inertia);
            spec.bodies.push(b);
        }
        let coordinate = |name: String, range: [f64; 2], clamped: bool| crate::spec::CoordinateSpec {
            name,
            range,
            clamped,
            default_value: 0.0,
            default_speed: 0.0,
            locked: false,
            motion_type: crate::spec::MotionType::Rotational,
        };
        let (flex, add, rot) = (side.name("arm_flex"), side.name("arm_add"), side.name("arm_rot"));
        spec.joints.push(JointSpec {
            name: side.name("shoulder"),
            parent: OffsetFrameSpec {
                body: TORSO.to_owned(),
                translation: map.place(side, parts.base, parts.shoulder.parent.translation),
                orientation: [0.0; 3],
            },
            child: OffsetFrameSpec { body: side.name("humerus"), translation: [0.0; 3], orientation: [0.0; 3] },
            coordinates: vec![
                coordinate(flex.clone(), arm_coordinate.range, arm_coordinate.clamped),
                coordinate(add.clone(), SHOULDER_RANGES[0], false),
                coordinate(rot.clone(), SHOULDER_RANGES[1], false),
            ],
            axes: [
                rotation(side.rotation_axis(flex_axis), &flex),
                rotation(side.rotation_axis(add_axis), &add),
                rotation(side.rotation_axis(rot_axis), &rot),
                fixed_axis([1.0, 0.0, 0.0]),
                fixed_axis([0.0, 1.0, 0.0]),
                fixed_axis([0.0, 0.0, 1.0]),
            ],
        });
        let e = parts.elbow;
        let mut elbow_axes = e.axes.clone();
        for (k, a) in elbow_axes.iter_mut().enumerate() {
            a.axis = if k < 3 { side.rotation_axis(a.axis) } else { side.point(a.axis) };
            a.coordinate = a.coordinate.as_deref().map(|c| map.coordinate(side, c));
        }
        spec.joints.push(JointSpec {
            name: side.name("elbow"),
            parent: OffsetFrameSpec {
                body: side.name("humerus"),
                translation: side.point(e.parent.translation),
                orientation: [0.0; 3],
            },
            child: OffsetFrameSpec { body: side.name("ulna"), translation: [0.0; 3], orientation: [0.0; 3] },
            // Clamped (arm26's is not): an elbow does not bend backwards, and a capture whose
            // forearm direction could be met either way (elbow ±θ, humerus turned half round)
            // must not fit it hyperextended.
            coordinates: vec![coordinate(side.name("elbow_flex"), elbow_coordinate.range, true)],
            axes: elbow_axes,
        });
        spec.joints.push(JointSpec {
            name: side.name("wrist"),
            parent: OffsetFrameSpec {
                body: side.name("ulna"),
                translation: side.point([wrist_at.x, wrist_at.y, wrist_at.z]),
                orientation: [0.0; 3],
            },
            child: OffsetFrameSpec { body: side.name("hand"), translation: [0.0; 3], orientation: [0.0; 3] },
            coordinates: Vec::new(),
            axes: [
                fixed_axis([1.0, 0.0, 0.0]),
                fixed_axis([0.0, 1.0, 0.0]),
                fixed_axis([0.0, 0.0, 1.0]),
                fixed_axis([1.0, 0.0, 0.0]),
                fixed_axis([0.0, 1.0, 0.0]),
                fixed_axis([0.0, 0.0, 1.0]),
            ],
        });
        for w in &arm.wrap_objects {
            let mut w = w.clone();
            w.translation = map.place(side, &w.body, w.translation);
            w.body = map.body(side, &w.body);
            w.name = side.name(&w.name);
            w.orientation = side.orientation(w.orientation);
            if side.mirror {
                let q: Quadrant = w.quadrant.parse().map_err(|e| assembly_error(format!("wrap `{}`: {e}", w.name)))?;
                w.quadrant = match q {
                    Quadrant::Positive(2) => Quadrant::Negative(2),
                    Quadrant::Negative(2) => Quadrant::Positive(2),
                    other => other,
                }
                .to_string();
            }
            spec.wrap_objects.push(w);
        }
        for m in &arm.muscles {
            spec.muscles.push(map.muscle(m, side)?);
        }
        for c in [add, rot] {
            spec.actuators.push(ActuatorSpec {
                name: format!("{c}_torque"),
                coordinate: c,
                optimal_force: UNMUSCLED_ACTUATOR_OPTIMAL_FORCE,
                min_control: -1.0,
                max_control: 1.0,
            });
        }
    }
    take_arms_from_torso(&mut spec, TORSO)?;
    add_arm_groups(&mut spec)?;
    Ok(spec)
}

/// How arm26's names and places map onto the full body's, per side.
struct ArmMap<'a, 'b> {
    parts: &'b ArmParts<'a>,
    /// [`shoulder_offset`]: arm26's base frame → the torso's \[m\].
    offset: [f64; 3],
}

impl ArmMap<'_, '_> {
    /// A body of arm26 → the full body's on `side`.
    fn body(&self, side: Side, b: &str) -> String {
        if b == self.parts.base {
            "torso".to_owned()
        } else if b == self.parts.humerus {
            side.name("humerus")
        } else if b == self.parts.forearm {
            side.name("ulna")
        } else {
            b.to_owned()
        }
    }

    /// A point of arm26's body `b` → the full body's on `side` \[m\].
    fn place(&self, side: Side, b: &str, p: [f64; 3]) -> [f64; 3] {
        let o = if b == self.parts.base { self.offset } else { [0.0; 3] };
        side.point([p[0] + o[0], p[1] + o[1], p[2] + o[2]])
    }

    /// A coordinate of arm26 → the full body's on `side`.
    fn coordinate(&self, side: Side, c: &str) -> String {
        if c == self.parts.shoulder.coordinates[0].name {
            side.name("arm_flex")
        } else if c == self.parts.elbow.coordinates[0].name {
            side.name("elbow_flex")
        } else {
            c.to_owned()
        }
    }

    /// One of arm26's muscles on one side: renamed with the side's suffix, its points on the new
    /// bodies (mirrored on the left), its wraps on the side's wrap objects.
    fn muscle(&self, m: &MuscleSpec, side: Side) -> Result<MuscleSpec, ModelError> {
        let mut m = m.clone();
        m.name = side.name(&m.name);
        for p in &mut m.path {
            p.name = side.name(&p.name);
            match &mut p.kind {
                PathPointKind::Fixed { location } => *location = self.place(side, &p.body, *location),
                PathPointKind::Conditional { location, coordinate, .. } => {
                    *location = self.place(side, &p.body, *location);
                    *coordinate = self.coordinate(side, coordinate);
                }
                PathPointKind::Moving { location } => {
                    if p.body == self.parts.base {
                        return Err(assembly_error(format!(
                            "muscle `{}`: a moving path point on the arm model's base is not supported",
                            m.name
                        )));
                    }
                    for (k, c) in location.iter_mut().enumerate() {
                        if side.mirror && k == 2 {
                            c.function.scale_by(-1.0);
                        }
                        c.coordinate = self.coordinate(side, &c.coordinate);
                    }
                }
            }
            p.body = self.body(side, &p.body);
        }
        for w in &mut m.wraps {
            w.object = side.name(&w.object);
        }
        Ok(m)
    }
}

/// Subtracts the arm bodies' mass, centre of mass and inertia (at the default pose, in the
/// torso frame) from the torso's.
fn take_arms_from_torso(spec: &mut ModelSpec, torso: &str) -> Result<(), ModelError> {
    let model = spec.compile()?;
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, model.default_q().as_slice());
    let t = model.body_id(torso).expect("the torso exists");
    let torso_from_world = data.world_from_body[t.index()].inverse();
    // Mass, first moment and inertia about the torso origin, in the torso frame.
    let about_origin =
        |m: f64, c: Vector3<f64>, i_c: Matrix3<f64>| i_c + m * (c.dot(&c) * Matrix3::identity() - c * c.transpose());
    let (mut m_arms, mut first_arms, mut i_arms) = (0.0, Vector3::zeros(), Matrix3::zeros());
    for (b, body) in model.bodies().iter().enumerate() {
        let arm = ["humerus_", "ulna_", "hand_"].iter().any(|p| body.name.starts_with(p));
        if !arm {
            continue;
        }
        let pose = torso_from_world * data.world_from_body[b];
        let r = pose.rotation.matrix();
        let c = pose.transform_point(&body.mass_center.into()).coords;
        m_arms += body.mass;
        first_arms += body.mass * c;
        i_arms += about_origin(body.mass, c, r * body.inertia * r.transpose());
    }
    let tb = spec.bodies.iter_mut().find(|b| b.name == torso).expect("the torso exists");
    let i = tb.inertia;
    let i_torso = Matrix3::new(i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2]);
    let c_torso = Vector3::from(tb.mass_center);
    let m = tb.mass - m_arms;
    if m <= 0.0 {
        return Err(assembly_error(format!("the torso ({} kg) is lighter than the arms ({m_arms} kg)", tb.mass)));
    }
    let c = (tb.mass * c_torso - first_arms) / m;
    let i_origin = about_origin(tb.mass, c_torso, i_torso) - i_arms;
    let i_c = i_origin - m * (c.dot(&c) * Matrix3::identity() - c * c.transpose());
    let eig = i_c.symmetric_eigenvalues();
    let (a, b, cc) = (eig[0], eig[1], eig[2]);
    if !(a > 0.0 && b > 0.0 && cc > 0.0 && a + b >= cc && a + cc >= b && b + cc >= a) {
        return Err(assembly_error(format!(
            "the torso's inertia less the arms' is not physical (principal moments {a:.4}, {b:.4}, {cc:.4} kg·m²)"
        )));
    }
    tb.mass = m;
    tb.mass_center = [c.x, c.y, c.z];
    tb.inertia = [i_c[(0, 0)], i_c[(1, 1)], i_c[(2, 2)], i_c[(0, 1)], i_c[(0, 2)], i_c[(1, 2)]];
    Ok(())
}

/// The arm groups: `right_arm` / `left_arm` (every arm muscle of the side) and, by the sign of
/// their moment arms at the default pose with the elbow at 90°, `elbow_flexors_r`,
/// `elbow_extensors_r`, `shoulder_flexors_r`, `shoulder_extensors_r` (and `_l`).
fn add_arm_groups(spec: &mut ModelSpec) -> Result<(), ModelError> {
    let model = spec.compile()?;
    let mut data = Data::new(&model);
    let mut q = model.default_q();
    for side in SIDES {
        let e = model.coordinate_id(&side.name("elbow_flex")).expect("the elbow exists");
        q[e.index()] = std::f64::consts::FRAC_PI_2;
    }
    muscle_kinematics(&model, &mut data, q.as_slice(), &vec![0.0; model.nv()]);
    for side in SIDES {
        let arm: Vec<String> = spec
            .muscles
            .iter()
            .filter(|m| m.path.iter().any(|p| p.body == side.name("humerus") || p.body == side.name("ulna")))
            .map(|m| m.name.clone())
            .collect();
        let mut groups =
            vec![(side.name("arm").replace("arm_r", "right_arm").replace("arm_l", "left_arm"), arm.clone())];
        for (joint, coordinate) in [("elbow", "elbow_flex"), ("shoulder", "arm_flex")] {
            let c = model.coordinate_id(&side.name(coordinate)).expect("the coordinate exists");
            let sign = |name: &String| data.moment_arm[(c.index(), model.muscle_id(name).expect("a muscle").index())];
            let flexors = arm.iter().filter(|n| sign(n) > 1e-4).cloned().collect();
            let extensors = arm.iter().filter(|n| sign(n) < -1e-4).cloned().collect();
            groups.push((side.name(&format!("{joint}_flexors")), flexors));
            groups.push((side.name(&format!("{joint}_extensors")), extensors));
        }
        for (name, muscles) in groups {
            if spec.groups.iter().any(|g| g.name == name) {
                return Err(ModelError::DuplicateName { kind: "group", name });
            }
            if !muscles.is_empty() {
                spec.groups.push(MuscleGroupSpec { name, muscles });
            }
        }
    }
    Ok(())
}
