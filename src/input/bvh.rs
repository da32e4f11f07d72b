//! Motion capture onto the musculoskeletal model: a BVH skeleton's joint centres and segment
//! rotations become targets of a per-frame inverse-kinematics fit of the (scaled) model, not
//! copied angles.
//!
//! Steps: convert the file's units and axes to Sinew's ground (X forward, Y up, Z right, as
//! OpenSim); measure the BVH segments in the calibration frame (frame 0, the CMU T-pose) and
//! scale the model's pelvis, thighs, shanks, feet and trunk to them; then, frame by frame,
//! fit the model's hip, knee, ankle, MTP and toe-tip centres to the BVH joints and the
//! pelvis and torso orientations to the BVH root and spine (relative to the calibration
//! frame), warm-started from the previous frame. The RMS joint-centre error is reported.

use nalgebra::{Matrix3, Vector3};
use sinew_io::bvh::Bvh;
use sinew_model::{Model, ModelSpec, ScaleSet};

use crate::input::ik::{IkSolver, OrientationTarget, PointTarget};

/// Names of the BVH joints Sinew maps (defaults: the CMU / cgspeed skeleton).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BvhJointNames {
    /// Root (pelvis) joint.
    pub hips: String,
    /// Spine joint whose rotation the torso follows.
    pub spine: String,
    /// Right hip, knee, ankle, ball-of-foot joints (their End Site is the toe tip).
    pub right: [String; 4],
    /// Left hip, knee, ankle, ball-of-foot joints.
    pub left: [String; 4],
}

impl Default for BvhJointNames {
    fn default() -> Self {
        let side = |s: &str| [format!("{s}UpLeg"), format!("{s}Leg"), format!("{s}Foot"), format!("{s}ToeBase")];
        Self { hips: "Hips".into(), spine: "Spine1".into(), right: side("Right"), left: side("Left") }
    }
}

/// How to read a BVH clip.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BvhImportOptions {
    /// Metres per file unit (CMU: 0.0254/0.45 = 0.056444).
    pub scale: f64,
    /// The file's up axis as a unit vector in file coordinates (CMU: +Y).
    pub up: [f64; 3],
    /// The file's forward axis (the direction the subject faces in the calibration frame;
    /// CMU: +Z).
    pub forward: [f64; 3],
    /// The calibration frame (a neutral standing pose; CMU: frame 0, the T-pose).
    pub calibration_frame: usize,
    /// The first frame of the motion (CMU: 1, skipping the synthetic T-pose).
    pub first_frame: usize,
    /// Joint names.
    pub joints: BvhJointNames,
}

impl BvhImportOptions {
    /// The CMU clips in cgspeed's BVH conversion (`shared/data/mocap/SOURCES.md`).
    #[must_use]
    pub fn cmu() -> Self {
        Self {
            scale: 0.0254 / 0.45,
            up: [0.0, 1.0, 0.0],
            forward: [0.0, 0.0, 1.0],
            calibration_frame: 0,
            first_frame: 1,
            joints: BvhJointNames::default(),
        }
    }
}

/// A clip mapped onto the model.
#[derive(Debug, Clone)]
pub struct BvhImport {
    /// The scale set applied to the base model (factors per body).
    pub scale: ScaleSet,
    /// The scaled model the motion was fitted to.
    pub model: ModelSpec,
    /// Frame times \[s\], the first motion frame at 0.
    pub time: Vec<f64>,
    /// Fitted coordinates per frame (model order, SI).
    pub q: Vec<Vec<f64>>,
    /// The fit.
    pub report: ImportReport,
}

/// How well the model follows the clip.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ImportReport {
    /// Frames fitted.
    pub frames: usize,
    /// RMS joint-centre error over all frames and joints \[m\].
    pub rms_joint_error: f64,
    /// Largest joint-centre error \[m\].
    pub max_joint_error: f64,
    /// RMS error per joint target (names like `knee_r`) \[m\].
    pub per_joint_rms: Vec<(String, f64)>,
    /// Segment scale factors applied (body, factor).
    pub scale_factors: Vec<(String, f64)>,
}

/// Why an import failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MocapError {
    /// A joint the mapping needs is missing from the BVH skeleton.
    #[error("the BVH skeleton has no joint `{joint}` (needed for the {role}); set the joint names for this skeleton")]
    MissingJoint {
        /// The missing name.
        joint: String,
        /// What it is used for.
        role: &'static str,
    },
    /// The model lacks a body the mapping needs (not a gait2392-like model).
    #[error("the model has no body `{0}`: BVH import maps onto gait2392's pelvis, femur, tibia, talus, toes and torso")]
    MissingBody(String),
    /// Bad options or too few frames.
    #[error("{0}")]
    Invalid(String),
    /// Scaling the model failed.
    #[error(transparent)]
    Model(#[from] sinew_model::ModelError),
}

/// Rows are Sinew's ground axes (forward, up, right) in file coordinates.
fn axes(options: &BvhImportOptions) -> Result<Matrix3<f64>, MocapError> {
    let f = Vector3::from(options.forward);
    let u = Vector3::from(options.up);
    if (f.norm() - 1.0).abs() > 1e-9 || (u.norm() - 1.0).abs() > 1e-9 || f.dot(&u).abs() > 1e-9 {
        return Err(MocapError::Invalid("up and forward must be orthogonal unit vectors".into()));
    }
    let r = f.cross(&u);
    Ok(Matrix3::from_rows(&[f.transpose(), u.transpose(), r.transpose()]))
}

/// Per frame: joint origins in metres and ground axes (all joints), and rotations.
struct Converted {
    positions: Vec<Vector3<f64>>,
    rotations: Vec<Matrix3<f64>>,
    end_sites: Vec<Option<Vector3<f64>>>,
}

fn convert(
    bvh: &Bvh,
    frame: usize,
    m: &Matrix3<f64>,
    scale: f64,
    poses: &mut Vec<sinew_io::bvh::BvhPose>,
) -> Converted {
    bvh.joint_transforms(frame, poses);
    let positions = poses.iter().map(|p| m * Vector3::from(p.origin) * scale).collect();
    let rotations = poses
        .iter()
        .map(|p| {
            let r = &p.rotation;
            m * Matrix3::new(r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2])
                * m.transpose()
        })
        .collect();
    let end_sites =
        (0..bvh.joints.len()).map(|j| bvh.end_site_position(frame, j).map(|p| m * Vector3::from(p) * scale)).collect();
    Converted { positions, rotations, end_sites }
}

/// Maps a BVH clip onto `base` (a gait2392-like model): scales it to the skeleton, then fits
/// every motion frame by inverse kinematics.
///
/// # Errors
/// [`MocapError`] for a skeleton without the needed joints (a skeleton with no legs), a model
/// without gait2392's bodies, bad options, or too few frames.
pub fn import_bvh(bvh: &Bvh, base: &ModelSpec, options: &BvhImportOptions) -> Result<BvhImport, MocapError> {
    import_bvh_with_progress(bvh, base, options, &mut |_, _| {})
}

/// [`import_bvh`], calling `progress(frames done, frames total)` after each fitted frame.
///
/// The passes: check the options and find the mapped joints → scale the base model to the
/// skeleton's calibration frame → the IK targets (joint centres, toe tips, pelvis and torso
/// orientations) and their calibration offsets → a starting pose over the first frame → fit
/// every frame and measure the errors.
///
/// # Errors
/// As [`import_bvh`].
pub fn import_bvh_with_progress(
    bvh: &Bvh,
    base: &ModelSpec,
    options: &BvhImportOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<BvhImport, MocapError> {
    let m = axes(options)?;
    let rig = RigJoints::find(bvh, options)?;
    let mut poses = Vec::with_capacity(bvh.joints.len());
    let cal = convert(bvh, options.calibration_frame, &m, options.scale, &mut poses);
    let (scale, factors) = scale_to_skeleton(base, &rig, &cal)?;
    let spec = base.scaled(&scale)?;
    let model = spec.compile()?;
    let targets = Targets::new(&model, &rig, &cal)?;
    let mut solver = IkSolver::new(&model, targets.points.clone(), targets.orientations.clone());
    for name in ["subtalar_angle_r", "subtalar_angle_l", "mtp_angle_r", "mtp_angle_l"] {
        if let Some(c) = model.coordinate_id(name) {
            solver.regularization[c.index()] = 1e-4;
        }
    }
    let first = convert(bvh, options.first_frame, &m, options.scale, &mut poses);
    let q = starting_pose(&model, &rig, &first, &targets);
    let fitted = fit_frames(bvh, options, &m, &model, &rig, &targets, &mut solver, q, progress);
    Ok(BvhImport {
        scale,
        model: spec,
        time: fitted.time,
        q: fitted.q,
        report: ImportReport {
            frames: fitted.report.frames,
            rms_joint_error: fitted.report.rms_joint_error,
            max_joint_error: fitted.report.max_joint_error,
            per_joint_rms: fitted.report.per_joint_rms,
            scale_factors: factors,
        },
    })
}

/// The clip's joints the import maps: hips, spine, and per leg (0 right, 1 left) hip, knee,
/// ankle and ball of the foot.
struct RigJoints {
    hips: usize,
    spine: usize,
    legs: [[usize; 4]; 2],
}

impl RigJoints {
    /// Checks the options and the frame count, and finds the joints by the options' names.
    fn find(bvh: &Bvh, options: &BvhImportOptions) -> Result<Self, MocapError> {
        if !(options.scale.is_finite() && options.scale > 0.0) {
            return Err(MocapError::Invalid(format!(
                "scale {} must be a positive number of metres per unit",
                options.scale
            )));
        }
        if bvh.frames.len() <= options.first_frame.max(options.calibration_frame) {
            return Err(MocapError::Invalid(format!(
                "the clip has {} frames; it needs more than {}",
                bvh.frames.len(),
                options.first_frame.max(options.calibration_frame)
            )));
        }
        let joint = |name: &str, role: &'static str| {
            bvh.joint_index(name).ok_or_else(|| MocapError::MissingJoint { joint: name.to_owned(), role })
        };
        let names = &options.joints;
        let hips = joint(&names.hips, "pelvis")?;
        let spine = joint(&names.spine, "trunk")?;
        let roles = ["hip", "knee", "ankle", "ball of the foot"];
        let mut legs = [[0; 4]; 2];
        for (side, list) in [(0, &names.right), (1, &names.left)] {
            for k in 0..4 {
                legs[side][k] = joint(&list[k], roles[k])?;
            }
        }
        Ok(Self { hips, spine, legs })
    }
}

/// The leg bodies of gait2392 per side, in the order of [`RigJoints::legs`].
const LEG_BODIES: [[&str; 4]; 2] =
    [["femur_r", "tibia_r", "talus_r", "toes_r"], ["femur_l", "tibia_l", "talus_l", "toes_l"]];

/// Segment scale factors from the calibration frame: pelvis by hip width, thigh, shank and foot
/// by their joint-centre distances against the base model's, the torso by the legs' mean.
fn scale_to_skeleton(
    base: &ModelSpec,
    rig: &RigJoints,
    cal: &Converted,
) -> Result<(ScaleSet, Vec<(String, f64)>), MocapError> {
    let legs = &rig.legs;
    let dist = |a: usize, b: usize| (cal.positions[a] - cal.positions[b]).norm();
    let base_model = base.compile()?;
    let body = |n: &str| base_model.body_id(n).ok_or_else(|| MocapError::MissingBody(n.to_owned()));
    let mut kin = sinew_model::Data::new(&base_model);
    sinew_model::forward_kinematics(&base_model, &mut kin, base_model.default_q().as_slice());
    let origin =
        |n: &str| -> Result<Vector3<f64>, MocapError> { Ok(kin.world_from_body[body(n)?.index()].translation.vector) };
    let mut factors: Vec<(String, f64)> = Vec::new();
    let hip_width = dist(legs[0][0], legs[1][0]) / (origin("femur_r")? - origin("femur_l")?).norm();
    factors.push(("pelvis".into(), hip_width));
    let mut leg_factors = Vec::new();
    for side in 0..2 {
        let [femur, tibia, talus, toes] = LEG_BODIES[side];
        let thigh = dist(legs[side][0], legs[side][1]) / (origin(femur)? - origin(tibia)?).norm();
        let shank = dist(legs[side][1], legs[side][2]) / (origin(tibia)? - origin(talus)?).norm();
        let foot = dist(legs[side][2], legs[side][3]) / (origin(talus)? - origin(toes)?).norm();
        factors.push((femur.into(), thigh));
        factors.push((tibia.into(), shank));
        for b in [talus, toes, if side == 0 { "calcn_r" } else { "calcn_l" }] {
            factors.push((b.into(), foot));
        }
        leg_factors.extend([thigh, shank]);
    }
    #[allow(clippy::cast_precision_loss)]
    let trunk = leg_factors.iter().sum::<f64>() / leg_factors.len() as f64;
    factors.push(("torso".into(), trunk));
    let scale = ScaleSet {
        body_factors: factors.iter().map(|(b, f)| (b.clone(), [*f; 3])).collect(),
        default_factors: [1.0; 3],
        final_mass: None,
        preserve_mass_distribution: true,
    };
    Ok((scale, factors))
}

/// The IK targets on the scaled model and where each comes from in the clip.
struct Targets {
    points: Vec<PointTarget>,
    orientations: Vec<OrientationTarget>,
    /// Per point target: the clip joint, whether it is that joint's end site, and its name.
    sources: Vec<(usize, bool, String)>,
    /// Rotations from the clip's hips and spine to the pelvis and torso (the calibration frame
    /// is the model's default pose).
    offsets: [Matrix3<f64>; 2],
}

impl Targets {
    /// Joint centres (body origins), toe tips (from the end sites), pelvis and torso
    /// orientations, with the calibration offsets.
    fn new(model: &Model, rig: &RigJoints, cal: &Converted) -> Result<Self, MocapError> {
        let legs = &rig.legs;
        let bid = |n: &str| model.body_id(n).ok_or_else(|| MocapError::MissingBody(n.to_owned()));
        let mut points = Vec::new();
        let mut sources = Vec::new();
        let labels = ["hip", "knee", "ankle", "mtp"];
        for side in 0..2 {
            for k in 0..4 {
                points.push(PointTarget { body: bid(LEG_BODIES[side][k])?, local: Vector3::zeros(), weight: 1.0 });
                sources.push((legs[side][k], false, format!("{}_{}", labels[k], if side == 0 { "r" } else { "l" })));
            }
            if let Some(tip) = cal.end_sites[legs[side][3]] {
                let toe_length = (tip - cal.positions[legs[side][3]]).norm();
                points.push(PointTarget {
                    body: bid(LEG_BODIES[side][3])?,
                    local: Vector3::new(toe_length, 0.0, 0.0),
                    weight: 0.25,
                });
                sources.push((legs[side][3], true, format!("toe_tip_{}", if side == 0 { "r" } else { "l" })));
            }
        }
        let pelvis = bid("pelvis")?;
        let torso = bid("torso")?;
        let orientations =
            vec![OrientationTarget { body: pelvis, weight: 0.01 }, OrientationTarget { body: torso, weight: 0.01 }];
        // Calibration: the model's default-pose orientations correspond to the calibration frame.
        let mut kin = sinew_model::Data::new(model);
        sinew_model::forward_kinematics(model, &mut kin, model.default_q().as_slice());
        let default_rot = |b: sinew_model::BodyId| *kin.world_from_body[b.index()].rotation.matrix();
        let offsets = [
            cal.rotations[rig.hips].transpose() * default_rot(pelvis),
            cal.rotations[rig.spine].transpose() * default_rot(torso),
        ];
        Ok(Self { points, orientations, sources, offsets })
    }
}

/// The first frame's start: the default pose with the pelvis over the hip centres, facing the
/// clip root's yaw.
fn starting_pose(model: &Model, rig: &RigJoints, first: &Converted, targets: &Targets) -> Vec<f64> {
    let mut q: Vec<f64> = model.default_q().iter().copied().collect();
    let mid = (first.positions[rig.legs[0][0]] + first.positions[rig.legs[1][0]]) / 2.0;
    for (name, value) in [("pelvis_tx", mid.x), ("pelvis_ty", mid.y + 0.07), ("pelvis_tz", mid.z)] {
        if let Some(c) = model.coordinate_id(name) {
            q[c.index()] = value;
        }
    }
    let r = first.rotations[rig.hips] * targets.offsets[0];
    if let Some(c) = model.coordinate_id("pelvis_rotation") {
        q[c.index()] = (-r[(2, 0)]).atan2(r[(0, 0)]);
    }
    q
}

/// The fitted frames and their errors.
struct Fitted {
    time: Vec<f64>,
    q: Vec<Vec<f64>>,
    report: ImportReport,
}

/// Fits every motion frame by IK, each from the previous frame's pose, and measures the
/// per-target errors.
#[allow(clippy::too_many_arguments)]
fn fit_frames(
    bvh: &Bvh,
    options: &BvhImportOptions,
    m: &Matrix3<f64>,
    model: &Model,
    rig: &RigJoints,
    targets: &Targets,
    solver: &mut IkSolver,
    mut q: Vec<f64>,
    progress: &mut dyn FnMut(usize, usize),
) -> Fitted {
    let sources = &targets.sources;
    let nframes = bvh.frames.len() - options.first_frame;
    let mut poses = Vec::with_capacity(bvh.joints.len());
    let mut time = Vec::with_capacity(nframes);
    let mut qs = Vec::with_capacity(nframes);
    let mut sum2 = vec![0.0; sources.len()];
    let mut max_err = 0.0_f64;
    let mut positions = vec![Vector3::zeros(); sources.len()];
    let mut kin_err = sinew_model::Data::new(model);
    for f in options.first_frame..bvh.frames.len() {
        let c = convert(bvh, f, m, options.scale, &mut poses);
        for (k, (j, tip, _)) in sources.iter().enumerate() {
            positions[k] = if *tip { c.end_sites[*j].unwrap_or(c.positions[*j]) } else { c.positions[*j] };
        }
        let rotations = [c.rotations[rig.hips] * targets.offsets[0], c.rotations[rig.spine] * targets.offsets[1]];
        solver.solve(model, &mut q, &positions, &rotations);
        // Per-target errors.
        sinew_model::forward_kinematics(model, &mut kin_err, &q);
        for (k, t) in solver.points.iter().enumerate() {
            let p = sinew_model::kinematics::body_point_in_world(&kin_err, t.body, &t.local);
            let e = (p - positions[k]).norm();
            sum2[k] += e * e;
            max_err = max_err.max(e);
        }
        #[allow(clippy::cast_precision_loss)]
        time.push((f - options.first_frame) as f64 * bvh.frame_time);
        qs.push(q.clone());
        progress(qs.len(), nframes);
    }
    #[allow(clippy::cast_precision_loss)]
    let n = nframes as f64;
    // The RMS joint-centre error counts the joint centres (not the toe tips).
    let joints: Vec<usize> = (0..sources.len()).filter(|&k| !sources[k].1).collect();
    #[allow(clippy::cast_precision_loss)]
    let rms = (joints.iter().map(|&k| sum2[k]).sum::<f64>() / (n * joints.len() as f64)).sqrt();
    let per_joint_rms = sources.iter().zip(&sum2).map(|((_, _, name), s)| (name.clone(), (s / n).sqrt())).collect();
    Fitted {
        time,
        q: qs,
        report: ImportReport {
            frames: nframes,
            rms_joint_error: rms,
            max_joint_error: max_err,
            per_joint_rms,
            scale_factors: Vec::new(),
        },
    }
}

/// The imported coordinates as model states (q only; derivatives by fitting a spline).
#[must_use]
pub fn model_for(import: &BvhImport) -> Option<Model> {
    import.model.compile().ok()
}

/// `R = R_i(α) R_j(β) R_k(γ)` for distinct axes `(i, j, k)`: the angles \[rad\].
fn euler_angles(r: &Matrix3<f64>, order: [usize; 3]) -> [f64; 3] {
    let [i, j, k] = order;
    let cyclic = (j + 3 - i) % 3 == 1;
    let s = if cyclic { 1.0 } else { -1.0 };
    let beta = (s * r[(i, k)]).clamp(-1.0, 1.0).asin();
    let alpha = (-s * r[(j, k)]).atan2(r[(k, k)]);
    let gamma = (-s * r[(i, j)]).atan2(r[(i, i)]);
    [alpha, beta, gamma]
}

fn to_matrix(r: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::new(r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2])
}

/// Carries an edit of a motion back to the animator's rig: the BVH clip `bvh` was imported
/// with `options` onto `model` giving `original` (per motion frame, model order); `edited` is
/// the changed motion (same frames). Each mapped BVH segment (hips ← pelvis, up-legs ← femurs,
/// legs ← tibias, feet ← calcanei, toes ← toes, spine ← torso) is turned by the rotation that
/// turns its model segment from the original to the edited pose; the root moves with the
/// pelvis; unmapped joints (arms, head) keep their local rotations. Returns the new clip
/// (calibration frames before `first_frame` unchanged).
///
/// # Errors
/// [`MocapError`] if the frames do not match, a needed joint is missing, or a mapped joint's
/// rotation channels are not three distinct axes.
#[allow(clippy::too_many_lines)]
pub fn transfer_edit(
    bvh: &Bvh,
    options: &BvhImportOptions,
    model: &Model,
    original: &[Vec<f64>],
    edited: &[Vec<f64>],
) -> Result<Bvh, MocapError> {
    let m = axes(options)?;
    if original.len() != edited.len() || original.len() + options.first_frame != bvh.frames.len() {
        return Err(MocapError::Invalid(format!(
            "{} original and {} edited frames, but the clip has {} motion frames",
            original.len(),
            edited.len(),
            bvh.frames.len().saturating_sub(options.first_frame)
        )));
    }
    let names = &options.joints;
    let joint = |name: &str, role: &'static str| {
        bvh.joint_index(name).ok_or_else(|| MocapError::MissingJoint { joint: name.to_owned(), role })
    };
    let body = |n: &str| model.body_id(n).ok_or_else(|| MocapError::MissingBody(n.to_owned()));
    let mut map: Vec<(usize, sinew_model::BodyId)> =
        vec![(joint(&names.hips, "pelvis")?, body("pelvis")?), (joint(&names.spine, "trunk")?, body("torso")?)];
    for (list, side) in [(&names.right, "r"), (&names.left, "l")] {
        for (k, b) in ["femur", "tibia", "calcn", "toes"].iter().enumerate() {
            map.push((joint(&list[k], "leg")?, body(&format!("{b}_{side}"))?));
        }
    }
    // Rotation channel orders of the mapped joints.
    let mut orders = Vec::with_capacity(map.len());
    for &(j, _) in &map {
        let rots: Vec<usize> = bvh.joints[j].channels.iter().filter(|c| c.is_rotation()).map(|c| c.axis()).collect();
        if rots.len() != 3 || rots[0] == rots[1] || rots[1] == rots[2] || rots[0] == rots[2] {
            return Err(MocapError::Invalid(format!(
                "joint `{}` needs three distinct rotation channels to carry an edit",
                bvh.joints[j].name
            )));
        }
        orders.push([rots[0], rots[1], rots[2]]);
    }
    let pelvis = body("pelvis")?;
    let mut out = bvh.clone();
    let (mut ko, mut ke) = (sinew_model::Data::new(model), sinew_model::Data::new(model));
    let mut poses = Vec::with_capacity(bvh.joints.len());
    let mut new_world: Vec<Matrix3<f64>> = vec![Matrix3::identity(); bvh.joints.len()];
    for (k, (qo, qe)) in original.iter().zip(edited).enumerate() {
        let f = k + options.first_frame;
        sinew_model::forward_kinematics(model, &mut ko, qo);
        sinew_model::forward_kinematics(model, &mut ke, qe);
        bvh.joint_transforms(f, &mut poses);
        // New world rotations (file axes), parents first.
        for (i, jt) in bvh.joints.iter().enumerate() {
            let g = to_matrix(&poses[i].rotation);
            let mapped = map.iter().position(|&(j, _)| j == i);
            new_world[i] = match (mapped, jt.parent) {
                (Some(mi), _) => {
                    let b = map[mi].1.index();
                    let delta =
                        ke.world_from_body[b].rotation.matrix() * ko.world_from_body[b].rotation.matrix().transpose();
                    m.transpose() * delta * m * g
                }
                (None, Some(p)) => new_world[p] * (to_matrix(&poses[p].rotation).transpose() * g),
                (None, None) => g,
            };
        }
        // Local rotations into the mapped joints' channels, unwrapped toward the old values.
        let row = &mut out.frames[f];
        for (mi, &(j, _)) in map.iter().enumerate() {
            let jt = &bvh.joints[j];
            let parent = jt.parent.map_or(Matrix3::identity(), |p| new_world[p]);
            let local = parent.transpose() * new_world[j];
            let angles = euler_angles(&local, orders[mi]);
            let mut r = 0;
            for (c, ch) in jt.channels.iter().enumerate() {
                if ch.is_rotation() {
                    let old = bvh.frames[f][jt.first_channel + c];
                    let mut v = angles[r].to_degrees();
                    v += 360.0 * ((old - v) / 360.0).round();
                    row[jt.first_channel + c] = v;
                    r += 1;
                }
            }
        }
        // The root follows the pelvis origin.
        let shift = m.transpose()
            * (ke.world_from_body[pelvis.index()].translation.vector
                - ko.world_from_body[pelvis.index()].translation.vector)
            / options.scale;
        let root = &bvh.joints[0];
        for (c, ch) in root.channels.iter().enumerate() {
            if !ch.is_rotation() {
                row[root.first_channel + c] += shift[ch.axis()];
            }
        }
    }
    Ok(out)
}
