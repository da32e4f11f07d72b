//! Motion capture onto the musculoskeletal model: a BVH skeleton's joint centres and segment
//! rotations become targets of a per-frame inverse-kinematics fit of the (scaled) model, not
//! copied angles.
//!
//! Steps: recognize the rig by its joint names ([`super::rig`]); decide the file's length unit,
//! up and forward axes and its calibration (neutral) frame from the skeleton and the motion
//! ([`super::detect`]; each can be given instead); convert to Sinew's ground (X forward, Y up,
//! Z right, as OpenSim); find where the clip's toe joints sit on a flat foot in its flat stance
//! ([`sole`]); measure the segments and scale the model's pelvis, thighs, shanks, feet
//! and trunk to them; then, frame by frame, fit the model's hip, knee, ankle, MTP and toe-tip
//! centres to the clip's joints and the pelvis, torso and heel orientations to the clip's
//! segments (relative to the calibration frame), warm-started from the previous frame. The RMS
//! joint-centre error and the plausibility checks ([`super::checks`]) are reported.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use sinew_io::bvh::Bvh;
use sinew_model::{Model, ModelSpec, ScaleSet};

use super::checks::{Check, check_motion};
use super::detect::{Decisions, KeyJoints, Overrides, detect};
use super::rig::{Rig, RigError, recognize};
use crate::input::ik::{IkSolver, OrientationTarget, PointTarget};

pub mod sole;
use sole::{FlatFoot, FootTracks, ModelFoot};
pub use sole::{
    MAX_SOLE_PITCH, SOLE_STANCE_DURATION, SOLE_STANCE_FRAMES, SOLE_STANCE_HEIGHT, SOLE_STANCE_PITCH_RATE,
    SOLE_STANCE_SPEED,
};

/// How to read a BVH clip. By default everything is found from the clip: the rig by its joint
/// names, the unit, axes and calibration frame from the skeleton and the motion.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BvhImportOptions {
    /// Settings given instead of detected.
    pub overrides: Overrides,
    /// The rig (`None`: recognized by the joint names).
    pub rig: Option<Rig>,
    /// Fit only the window `[t0, t1]` of the motion \[s from its first frame\] (a part of a
    /// long clip; `None`: every motion frame). Detection and calibration still look at the
    /// whole clip.
    pub window: Option<(f64, f64)>,
}

impl BvhImportOptions {
    /// The CMU clips in cgspeed's BVH conversion (`shared/data/mocap/SOURCES.md`), stated rather
    /// than detected: 0.0254/0.45 m per unit, Y up, facing +Z in the T-pose of frame 0, the
    /// motion from frame 1.
    #[must_use]
    pub fn cmu() -> Self {
        Self {
            overrides: Overrides {
                unit_scale: Some(super::detect::CMU_UNIT),
                up: Some([0.0, 1.0, 0.0]),
                forward: Some([0.0, 0.0, 1.0]),
                calibration_frame: Some(0),
                first_frame: Some(1),
                floor: None,
                sole_pitch: None,
            },
            rig: None,
            window: None,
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
    /// The rig the clip was read with.
    pub rig: Rig,
    /// The fit, the decisions and the checks.
    pub report: ImportReport,
}

impl BvhImport {
    /// The checks that failed.
    pub fn failed_checks(&self) -> impl Iterator<Item = &Check> {
        self.report.checks.iter().filter(|c| !c.passed)
    }
}

/// How well the model follows the clip, and what was decided about it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImportReport {
    /// The rig in one line (convention and joints).
    pub rig: String,
    /// Unit, axes and calibration.
    pub decisions: Decisions,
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
    /// Every plausibility check with its figure.
    pub checks: Vec<Check>,
}

/// Why an import failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MocapError {
    /// The rig could not be recognized (or the joint map is wrong).
    #[error(transparent)]
    Rig(#[from] RigError),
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

/// Rows are Sinew's ground axes (forward, up, right) in file coordinates, turned about up by
/// the planar model's turn ([`Decisions::planar`]) if any.
fn axes(d: &Decisions) -> Result<Matrix3<f64>, MocapError> {
    let f = Vector3::from(d.forward);
    let u = Vector3::from(d.up);
    if (f.norm() - 1.0).abs() > 1e-9 || (u.norm() - 1.0).abs() > 1e-9 || f.dot(&u).abs() > 1e-9 {
        return Err(MocapError::Invalid("up and forward must be orthogonal unit vectors".into()));
    }
    let r = f.cross(&u);
    let m = Matrix3::from_rows(&[f.transpose(), u.transpose(), r.transpose()]);
    Ok(match d.planar {
        Some([turn, _]) => *Rotation3::from_axis_angle(&Vector3::y_axis(), turn).matrix() * m,
        None => m,
    })
}

/// From file coordinates to Sinew's ground: the axes ([`axes`]), the unit, and a planar model's
/// sideways offset ([`Decisions::planar`]).
struct Ground {
    m: Matrix3<f64>,
    scale: f64,
    offset: Vector3<f64>,
}

impl Ground {
    fn of(d: &Decisions) -> Result<Self, MocapError> {
        let offset = Vector3::new(0.0, 0.0, d.planar.map_or(0.0, |p| p[1]));
        Ok(Self { m: axes(d)?, scale: d.unit_scale, offset })
    }
}

/// Whether `model` needs its clips turned into its plane: its root joint has no rotation about
/// up or no translation sideways (ground Z) at the default pose.
fn is_planar(model: &Model) -> bool {
    let Some(root) = model.joints().first() else { return false };
    let axis_along = |range: std::ops::Range<usize>, k: usize| {
        root.axes[range].iter().any(|axis| {
            matches!(axis.driver, sinew_model::model::AxisDriver::Coordinate { .. })
                && (root.parent_from_frame.rotation * axis.direction)[k].abs() > 0.9
        })
    };
    !(axis_along(0..3, 1) && axis_along(3..6, 2))
}

/// How far the hips of a clip turned into a planar model's plane may stray from it, RMS \[m\]
/// (check `stays_in_plane`): a walk's own sway is a few centimetres, a turn's path metres.
pub const MAX_PLANE_DEVIATION: f64 = 0.10;

/// The turn about up that points the clip's travel (its hips from `frames.start` to the last
/// frame, in the ground of `m` and `scale`) along +X, the hips' mean sideways position after it
/// (no turn when the hips travel less than 0.2 m: a kick in place keeps its facing), and the
/// hips' RMS sideways distance from that mean \[m\].
fn planar_alignment(
    bvh: &Bvh,
    hips: usize,
    m: &Matrix3<f64>,
    scale: f64,
    frames: std::ops::Range<usize>,
) -> ([f64; 2], f64) {
    let mut poses = Vec::with_capacity(bvh.joints.len());
    let mut hip = |f: usize| {
        bvh.joint_transforms(f, &mut poses);
        m * Vector3::from(poses[hips].origin) * scale
    };
    let (Some(first), Some(last)) = (frames.clone().next(), frames.clone().last()) else { return ([0.0, 0.0], 0.0) };
    let travel = hip(last) - hip(first);
    let along = (travel.x * travel.x + travel.z * travel.z).sqrt();
    // Turning by θ about +Y maps (x, z) to (x cos θ + z sin θ, −x sin θ + z cos θ).
    let turn = if along < 0.2 { 0.0 } else { travel.z.atan2(travel.x) };
    let r = Rotation3::from_axis_angle(&Vector3::y_axis(), turn);
    #[allow(clippy::cast_precision_loss)]
    let n = frames.len().max(1) as f64;
    let sideways: Vec<f64> = frames.map(|f| (r * hip(f)).z).collect();
    let offset = sideways.iter().sum::<f64>() / n;
    let rms = (sideways.iter().map(|z| (z - offset).powi(2)).sum::<f64>() / n).sqrt();
    ([turn, offset], rms)
}

/// The check on a clip turned into a planar model's plane: its hips' RMS distance from it.
fn plane_check(deviation: f64) -> Check {
    let passed = deviation <= MAX_PLANE_DEVIATION;
    Check {
        name: "stays_in_plane".into(),
        passed,
        figure: deviation,
        unit: "m RMS (the clip's hips from the planar model's plane)".into(),
        expected: format!("at most {MAX_PLANE_DEVIATION} m"),
        frames: Vec::new(),
        hint: if passed {
            String::new()
        } else {
            "the clip leaves the plane of this planar model (a turn or a sidestep?): the model walks its \
             projection, with large joint errors; use a 3-D model (gait2392) or a straight stretch (--window)"
                .into()
        },
    }
}

/// Per frame: joint origins in metres and ground axes (all joints), and rotations.
struct Converted {
    positions: Vec<Vector3<f64>>,
    rotations: Vec<Matrix3<f64>>,
    end_sites: Vec<Option<Vector3<f64>>>,
}

fn convert(bvh: &Bvh, frame: usize, g: &Ground, poses: &mut Vec<sinew_io::bvh::BvhPose>) -> Converted {
    let (m, scale) = (&g.m, g.scale);
    bvh.joint_transforms(frame, poses);
    let positions = poses.iter().map(|p| m * Vector3::from(p.origin) * scale - g.offset).collect();
    let rotations = poses
        .iter()
        .map(|p| {
            let r = &p.rotation;
            m * Matrix3::new(r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2])
                * m.transpose()
        })
        .collect();
    let end_sites = bvh
        .joints
        .iter()
        .zip(poses.iter())
        .map(|(j, pose)| j.end_site.map(|site| m * Vector3::from(pose.transform_point(site)) * scale - g.offset))
        .collect();
    Converted { positions, rotations, end_sites }
}

/// Maps a BVH clip onto `base` (a gait2392-like model): scales it to the skeleton, then fits
/// every motion frame by inverse kinematics.
///
/// # Errors
/// [`MocapError`] for a skeleton whose rig is not recognized (the message lists its joints), a
/// model without gait2392's bodies, bad options, or too few frames.
pub fn import_bvh(bvh: &Bvh, base: &ModelSpec, options: &BvhImportOptions) -> Result<BvhImport, MocapError> {
    import_bvh_with_progress(bvh, base, options, &mut |_, _| {})
}

/// [`import_bvh`], calling `progress(frames done, frames total)` after each fitted frame.
///
/// The passes: the rig and the decisions (unit, axes, calibration) → the soles (where the
/// clip's toe joints sit on the model's flat foot, from the whole clip's flat stances) → scale the base model to
/// the skeleton's calibration frame → the IK targets (joint centres, toe tips, pelvis, torso and
/// heel orientations) and their calibration offsets → a starting pose over the first frame →
/// fit every frame and measure the errors → the plausibility checks.
///
/// # Errors
/// As [`import_bvh`].
pub fn import_bvh_with_progress(
    bvh: &Bvh,
    base: &ModelSpec,
    options: &BvhImportOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<BvhImport, MocapError> {
    let rig = match &options.rig {
        Some(r) => r.clone(),
        None => recognize(bvh)?,
    };
    let joints = RigJoints::of(&rig);
    let decisions = detect(bvh, &joints.key(&rig), &options.overrides);
    joints.check(bvh, &decisions)?;
    let mut decisions = decisions;
    let mut planar_check = None;
    if is_planar(&base.compile()?) {
        let m = axes(&decisions)?;
        // The frames the fit covers (a window of a long clip), not the whole clip.
        let frames = frame_range(bvh, &decisions, options.window)?;
        let (alignment, deviation) = planar_alignment(bvh, rig.hips.index, &m, decisions.unit_scale, frames);
        decisions.planar = Some(alignment);
        planar_check = Some(plane_check(deviation));
    }
    let g = Ground::of(&decisions)?;
    let mut poses = Vec::with_capacity(bvh.joints.len());
    let (soles, sole_check) = calibrate_soles(bvh, base, &joints, &g, &mut decisions, options.overrides.sole_pitch)?;
    let cal = convert(bvh, decisions.calibration_frame, &g, &mut poses);
    let (scale, factors) = scale_to_skeleton(base, &joints, &cal)?;
    let spec = base.scaled(&scale)?;
    let model = spec.compile()?;
    let targets = Targets::new(&model, &joints, &cal, !decisions.t_pose, &soles)?;
    let mut solver = IkSolver::new(&model, targets.points.clone(), targets.orientations.clone());
    for name in ["subtalar_angle_r", "subtalar_angle_l", "mtp_angle_r", "mtp_angle_l"] {
        if let Some(c) = model.coordinate_id(name) {
            solver.regularization[c.index()] = 1e-4;
        }
    }
    let range = frame_range(bvh, &decisions, options.window)?;
    let first = convert(bvh, range.start, &g, &mut poses);
    let q = starting_pose(&model, &joints, &first, &targets);
    let mut fitted = fit_frames(bvh, &decisions, range, &g, &model, &targets, &mut solver, q, progress);
    unwrap_angles(&model, &mut fitted.q);
    // A model whose root cannot move along up keeps the clip's floor (nothing to lower).
    let vertical = vertical_root_translation(&model);
    decisions.floor = match (options.overrides.floor, vertical) {
        (Some(f), _) if !f.is_finite() => {
            return Err(MocapError::Invalid(format!("floor {f}: a finite height in metres")));
        }
        (_, None) => 0.0,
        (Some(f), Some(_)) => {
            decisions.given.push("floor".to_owned());
            f
        }
        (None, Some(_)) => estimate_floor(&model, &fitted.q).unwrap_or(0.0),
    };
    if let Some((c, sign)) = vertical {
        for qf in &mut fitted.q {
            qf[c] -= sign * decisions.floor;
        }
    }
    let leg_scale =
        factors.iter().filter(|(b, _)| b.starts_with("femur") || b.starts_with("tibia")).map(|(_, f)| f).sum::<f64>()
            / 4.0;
    let mut checks = check_motion(&model, &fitted.q, 1.0 / bvh.frame_time, leg_scale);
    checks.push(glitch_check(bvh, &fitted));
    checks.push(sole_check);
    checks.extend(planar_check);
    Ok(BvhImport {
        scale,
        model: spec,
        time: fitted.time,
        q: fitted.q,
        report: ImportReport {
            rig: rig.to_string(),
            decisions,
            frames: fitted.frames,
            rms_joint_error: fitted.rms,
            max_joint_error: fitted.max,
            per_joint_rms: fitted.per_joint_rms,
            scale_factors: factors,
            checks,
        },
        rig,
    })
}

/// How the clip's foot end sits on the model's foot (see [`sole`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum SoleMap {
    /// Measured in the clip's flat stance.
    Measured(FlatFoot),
    /// The model's own foot points turned about the ankle by this angle toe down \[rad\]
    /// (given by the user).
    Given(f64),
}

/// The sole calibration (see [`sole`]) per side, recorded in `decisions.sole_pitch` (the
/// model's ankle → MTP pitch over its sole minus the clip's ankle → toe pitch in its flat
/// stance); `given` (per side \[rad\]) instead when the user gave it, 0 for none. A side without
/// a toe joint, a flat stance, or within [`MAX_SOLE_PITCH`] keeps the clip's line (`None`); the
/// check `soles_calibrated` says so for a foot with a toe joint.
fn calibrate_soles(
    bvh: &Bvh,
    base: &ModelSpec,
    rig: &RigJoints,
    g: &Ground,
    decisions: &mut Decisions,
    given: Option<[f64; 2]>,
) -> Result<([Option<SoleMap>; 2], Check), MocapError> {
    let mut check = Check {
        name: "soles_calibrated".into(),
        passed: true,
        figure: 0.0,
        unit: "flat stance frames (fewest of a foot with a toe joint)".into(),
        expected: format!(
            "at least {SOLE_STANCE_FRAMES} ({SOLE_STANCE_DURATION} s), and a sole pitch within {:.0} deg",
            MAX_SOLE_PITCH.to_degrees()
        ),
        frames: Vec::new(),
        hint: String::new(),
    };
    if let Some(g) = given {
        if g.iter().any(|a| !a.is_finite() || a.abs() > std::f64::consts::FRAC_PI_2) {
            return Err(MocapError::Invalid(format!("sole pitch {g:?}: angles within ±π/2 rad")));
        }
        decisions.given.push("sole_pitch".to_owned());
        decisions.sole_pitch = g;
        return Ok((g.map(|a| (a != 0.0).then_some(SoleMap::Given(a))), check));
    }
    let model = base.compile()?;
    let mut kin = sinew_model::Data::new(&model);
    sinew_model::forward_kinematics(&model, &mut kin, model.default_q().as_slice());
    let mut poses = Vec::with_capacity(bvh.joints.len());
    let mut tracks = FootTracks::new(bvh.frame_time);
    for f in decisions.first_frame..bvh.frames.len() {
        tracks.push(rig, &convert(bvh, f, g, &mut poses));
    }
    tracks.bridge_glitches();
    let mut maps = [None; 2];
    let mut fewest: Option<usize> = None;
    let mut problems = Vec::new();
    for side in 0..2 {
        // A toe-less rig's foot ends at the ankle's End Site, the toe tip: it is aimed at the
        // model's toe point and the MTP bends between, so a flat stance does not fix where it
        // sits (on the CMU walk without toes, a turn of its line by 4.9° moved the fitted
        // stance pitch by 15°). It keeps the clip's line.
        let Some(foot) = ModelFoot::new(&model, &kin, side).filter(|_| rig.toe[side] != Foot::AnkleEndSite) else {
            continue;
        };
        let name = if side == 0 { "right" } else { "left" };
        let Some((flat, frames)) = tracks.flat_foot(side) else {
            fewest = Some(0);
            problems.push(format!("no flat stance of the {name} foot"));
            continue;
        };
        fewest = Some(fewest.map_or(frames, |f| f.min(frames)));
        let pitch = foot.pitch() - flat.pitch();
        if pitch.abs() <= MAX_SOLE_PITCH {
            maps[side] = Some(SoleMap::Measured(flat));
            decisions.sole_pitch[side] = pitch;
        } else {
            problems.push(format!("the {name} foot's sole pitch {:+.0} deg", pitch.to_degrees()));
        }
    }
    #[allow(clippy::cast_precision_loss)]
    {
        check.figure = fewest.unwrap_or(0) as f64;
    }
    if !problems.is_empty() {
        check.passed = false;
        check.hint = format!(
            "{}: the model's foot keeps the clip's ankle → toe line and may stand pitched in stance; \
             --sole-pitch DEG[,DEG] gives the pitch (the model's ankle → MTP pitch over its sole minus the \
             clip's ankle → toe pitch where the foot stands flat)",
            problems.join(", ")
        );
    }
    Ok((maps, check))
}

/// Fraction of the frames whose lowest contact point lies below the floor
/// [`estimate_floor`] finds: a low percentile of the lowest point per frame, so that one frame
/// of a foot dipping through the floor does not set it, and a motion mostly in flight still
/// finds its stances.
pub const FLOOR_PERCENTILE: f64 = 0.05;

/// Largest floor [`estimate_floor`] returns \[m\]: feet resting further from the file's floor
/// are not standing on anything the clip shows, and the `feet_on_floor` check reports them.
pub const MAX_FLOOR: f64 = 0.15;

/// Where the feet of `q` (poses of `model`) rest, along up \[m\]: the [`FLOOR_PERCENTILE`]
/// percentile over the frames of each frame's lowest contact point. The joint centres fit the
/// clip's skeleton, but the model's soles need not sit where the clip's floor is (the rig's
/// ankle may be higher or lower above its sole than the model's): CMU 01_01's feet rest 4.1 cm
/// above its floor, which the contact plan's 6 cm height test then barely tells from a swing.
/// `None` for a model without contact points, no frames, or a floor beyond [`MAX_FLOOR`].
#[must_use]
pub fn estimate_floor(model: &Model, q: &[Vec<f64>]) -> Option<f64> {
    if model.contact_points().is_empty() || q.is_empty() {
        return None;
    }
    let mut data = sinew_model::Data::new(model);
    let mut lowest: Vec<f64> = q
        .iter()
        .map(|qf| {
            sinew_model::forward_kinematics(model, &mut data, qf);
            model
                .contact_points()
                .iter()
                .map(|cp| sinew_model::kinematics::body_point_in_world(&data, cp.body, &cp.location).y)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    lowest.sort_by(f64::total_cmp);
    let floor = percentile(&lowest, FLOOR_PERCENTILE);
    (floor.is_finite() && floor.abs() <= MAX_FLOOR).then_some(floor)
}

/// The root coordinate that translates along ground `y` (identity function), and the sign of
/// its axis along `y`, if any.
fn vertical_root_translation(model: &Model) -> Option<(usize, f64)> {
    let root = model.joints().first()?;
    root.axes[3..].iter().find_map(|axis| match &axis.driver {
        sinew_model::model::AxisDriver::Coordinate {
            coordinate,
            function: sinew_model::Function::Linear { slope, intercept },
        } if *slope == 1.0 && *intercept == 0.0 => {
            let y = (root.parent_from_frame.rotation * axis.direction).y;
            (y.abs() > 1.0 - 1e-9).then(|| (coordinate.index(), y.signum()))
        }
        _ => None,
    })
}

/// The check on the clip itself: frames whose joints jump, with their lines in the file.
fn glitch_check(bvh: &Bvh, fitted: &Fitted) -> Check {
    let lines: Vec<String> = fitted
        .glitches
        .iter()
        .take(8)
        .map(|&f| bvh.frame_lines.get(f).map_or_else(|| format!("frame {f}"), |l| format!("frame {f} (line {l})")))
        .collect();
    let passed = fitted.glitches.is_empty();
    Check {
        name: "clip_glitches".into(),
        passed,
        figure: fitted.glitch_speed,
        unit: "m/s (fastest jump of a joint centre between frames)".into(),
        expected: format!("at most {GLITCH_SPEED} m/s"),
        frames: fitted.glitches.clone(),
        hint: if passed {
            String::new()
        } else {
            format!(
                "the clip jumps at {}{}: those frames were bridged from their neighbours, not fitted; check the capture there",
                lines.join(", "),
                if fitted.glitches.len() > 8 { ", …" } else { "" }
            )
        },
    }
}

/// The clip's joints the import maps: hips, the chest (the torso follows it), and per leg
/// (0 right, 1 left) hip, knee, ankle and the foot's end: the toe joint, or the ankle's End
/// Site on a toe-less rig.
struct RigJoints {
    hips: usize,
    chest: usize,
    legs: [[usize; 3]; 2],
    toe: [Foot; 2],
    /// Per side (0 right, 1 left) shoulder, elbow and wrist, when the rig has all three.
    arms: [Option<[usize; 3]>; 2],
}

/// What ends a foot in the clip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Foot {
    /// A toe (ball of the foot) joint; its End Site, if any, is the toe tip.
    Toe(usize),
    /// No toe joint; the ankle's End Site (if any; else the foot's length comes from the
    /// body's proportions) stands for the ball of the foot.
    AnkleEndSite,
}

impl RigJoints {
    fn of(rig: &Rig) -> Self {
        let side = |s: &super::rig::SideJoints| [s.hip.index, s.knee.index, s.ankle.index];
        let toe = |s: &super::rig::SideJoints| s.toe.as_ref().map_or(Foot::AnkleEndSite, |t| Foot::Toe(t.index));
        let arm = |s: &super::rig::SideJoints| {
            Some([s.upper_arm.as_ref()?.index, s.elbow.as_ref()?.index, s.wrist.as_ref()?.index])
        };
        Self {
            hips: rig.hips.index,
            chest: rig.chest.index,
            legs: [side(&rig.right), side(&rig.left)],
            toe: [toe(&rig.right), toe(&rig.left)],
            arms: [arm(&rig.right), arm(&rig.left)],
        }
    }

    /// The joints the detection looks at.
    fn key(&self, rig: &Rig) -> KeyJoints {
        let arm = |s: &super::rig::SideJoints| Some([s.upper_arm.as_ref()?.index, s.elbow.as_ref()?.index]);
        let arms = match (arm(&rig.right), arm(&rig.left)) {
            (Some(r), Some(l)) => Some([r, l]),
            _ => None,
        };
        let upper = rig.neck.as_ref().map_or(self.chest, |n| n.index);
        KeyJoints { hips: self.hips, chest: upper, legs: self.legs, arms }
    }

    /// Checks the decisions against the clip: a positive unit, frames enough.
    fn check(&self, bvh: &Bvh, d: &Decisions) -> Result<(), MocapError> {
        if !(d.unit_scale.is_finite() && d.unit_scale > 0.0) {
            return Err(MocapError::Invalid(format!(
                "unit scale {} must be a positive number of metres per unit",
                d.unit_scale
            )));
        }
        if bvh.frames.len() <= d.first_frame.max(d.calibration_frame) {
            return Err(MocapError::Invalid(format!(
                "the clip has {} frames; it needs more than {}",
                bvh.frames.len(),
                d.first_frame.max(d.calibration_frame)
            )));
        }
        Ok(())
    }

    /// Where the foot's end is in a converted frame (`None` when the rig has no foot end), and
    /// whether it is an End Site.
    fn foot_end(&self, c: &Converted, side: usize) -> Option<(usize, bool, Vector3<f64>)> {
        match self.toe[side] {
            Foot::Toe(t) => Some((t, false, c.positions[t])),
            Foot::AnkleEndSite => {
                let a = self.legs[side][2];
                c.end_sites[a].map(|p| (a, true, p))
            }
        }
    }
}

/// The arm bodies of OpenSim's full-body models (Hamner 2010, Rajagopal 2016) per side: each
/// one's joint centre is the shoulder, elbow and wrist.
const ARM_BODIES: [[&str; 3]; 2] = [["humerus_r", "ulna_r", "hand_r"], ["humerus_l", "ulna_l", "hand_l"]];

/// The weight of an arm's elbow and wrist targets in the arms' own fit (the second stage of
/// each frame, with the rest of the body held).
const ARM_TARGET_WEIGHT: f64 = 1.0;

/// The regularization that holds every coordinate but the arms' at the first stage's pose in
/// the arms' fit.
const ARM_STAGE_HOLD: f64 = 1e8;

/// The arms' own pull toward their warm start (the previous frames' motion carried on) in
/// their fit \[per rad²\]: two points per arm leave the humerus's twist and the forearm's
/// rotation undetermined when the elbow is nearly straight, and unregularized they flip between
/// frames (the CMU kick on Hamner: up to 10,700°/s).
const ARM_REGULARIZATION: f64 = 1e-3;

/// The arms' pull toward the default pose in their fit \[per rad²\] (beside
/// [`ARM_REGULARIZATION`]'s toward the warm start): without it a twist the points do not fix
/// drifts to its range's end and flips back (the kick: 7,100°/s).
const ARM_DEFAULT_PULL: f64 = 3e-4;

/// The second stage of each frame's fit when the arms have targets: the elbows and wrists alone,
/// every other coordinate held at the first stage's pose (weights, regularization and
/// reference swapped in place: no allocation per frame).
///
/// The targets are the clip's arm directions, not its joint positions: a clip's shoulders sit
/// elsewhere on its torso than the model's, and its bones have other lengths (the CMU rigs'
/// forearms are 0.18 m, a third shorter than an anatomical forearm), so the elbow is aimed from
/// the model's shoulder along the clip's upper arm, the wrist from there along its forearm, at
/// the model's segment lengths. Aimed at the clip's positions, the CMU kick's elbows missed by
/// 0.14–0.17 m RMS on the full-body model (0.19–0.22 m on Rajagopal 2016).
struct ArmStage {
    /// Per arm: the shoulder, elbow and wrist point targets and the model's upper-arm and
    /// forearm lengths (shoulder to elbow, elbow to wrist joint centre) \[m\].
    chains: Vec<([usize; 3], [f64; 2])>,
    /// Forward kinematics of the first stage's pose (the model's shoulders).
    kin: sinew_model::Data,
    /// Point weights of the first stage (arms 0) and of the second (arms only).
    first: Vec<f64>,
    second: Vec<f64>,
    /// Orientation weights of the first stage (0 in the second).
    orientations: Vec<f64>,
    /// Regularization of the first stage and of the second (the body held).
    regularization: Vec<f64>,
    hold: Vec<f64>,
    /// The first stage's reference pose.
    reference: Vec<f64>,
}

impl ArmStage {
    fn new(model: &Model, solver: &IkSolver, arm_points: &[usize], arm_chains: &[[usize; 3]]) -> Option<Self> {
        if arm_points.is_empty() {
            return None;
        }
        let first: Vec<f64> = solver.points.iter().map(|p| p.weight).collect();
        let aimed = |k: usize| arm_chains.iter().any(|c| c[1] == k || c[2] == k);
        let second = (0..first.len()).map(|k| if aimed(k) { ARM_TARGET_WEIGHT } else { 0.0 }).collect();
        let mut kin = sinew_model::Data::new(model);
        sinew_model::forward_kinematics(model, &mut kin, model.default_q().as_slice());
        let at = |k: usize| {
            let p = &solver.points[k];
            sinew_model::kinematics::body_point_in_world(&kin, p.body, &p.local)
        };
        let chains =
            arm_chains.iter().map(|c| (*c, [(at(c[1]) - at(c[0])).norm(), (at(c[2]) - at(c[1])).norm()])).collect();
        // The arms' coordinates: those of the joints below a humerus.
        let humeri: Vec<_> = ARM_BODIES.iter().filter_map(|b| model.body_id(b[0])).collect();
        let below_humerus = |mut b: sinew_model::BodyId| loop {
            if humeri.contains(&b) {
                return true;
            }
            if b.index() == 0 {
                return false;
            }
            b = model.joints()[b.index() - 1].parent;
        };
        let mut hold = vec![ARM_STAGE_HOLD; model.nq()];
        for j in model.joints() {
            if below_humerus(j.child) {
                for c in j.q_start..j.q_start + j.nq {
                    hold[c] = solver.regularization[c].max(ARM_REGULARIZATION);
                }
            }
        }
        Some(Self {
            chains,
            kin,
            first,
            second,
            orientations: solver.orientations.iter().map(|o| o.weight).collect(),
            regularization: solver.regularization.clone(),
            hold,
            reference: solver.reference.clone(),
        })
    }

    /// Fits the arms from the first stage's `q`, then restores the first stage's settings.
    /// The elbow and wrist entries of `positions` are replaced by the aimed targets (the fit's
    /// errors are measured against them; a shoulder's entry stays the clip's, so its error is
    /// how far the clip's shoulder sits from the model's).
    fn solve(
        &mut self,
        model: &Model,
        solver: &mut IkSolver,
        q: &mut [f64],
        positions: &mut [Vector3<f64>],
        rotations: &[Matrix3<f64>],
    ) {
        sinew_model::forward_kinematics(model, &mut self.kin, q);
        for ([s, e, w], [upper, fore]) in &self.chains {
            let p = &solver.points[*s];
            let shoulder = sinew_model::kinematics::body_point_in_world(&self.kin, p.body, &p.local);
            let (clip_upper, clip_fore) = (positions[*e] - positions[*s], positions[*w] - positions[*e]);
            if let (Some(u), Some(f)) = (clip_upper.try_normalize(1e-9), clip_fore.try_normalize(1e-9)) {
                positions[*e] = shoulder + u * *upper;
                positions[*w] = positions[*e] + f * *fore;
            }
        }
        for (p, w) in solver.points.iter_mut().zip(&self.second) {
            p.weight = *w;
        }
        for o in &mut solver.orientations {
            o.weight = 0.0;
        }
        solver.regularization.copy_from_slice(&self.hold);
        // Held at the first stage's pose; the arms pulled weakly toward their warm start (the
        // last frames' motion carried on), which keeps an undetermined twist continuous, and
        // more weakly toward the default pose, which keeps it from running off: the two pulls
        // as one, toward their weighted mean.
        solver.reference.copy_from_slice(q);
        let w = ARM_REGULARIZATION + ARM_DEFAULT_PULL;
        for (c, h) in self.hold.iter().enumerate() {
            if *h < ARM_STAGE_HOLD {
                solver.reference[c] = (ARM_REGULARIZATION * q[c] + ARM_DEFAULT_PULL * self.reference[c]) / w;
                solver.regularization[c] = (self.regularization[c] - ARM_REGULARIZATION).max(0.0) + w;
            }
        }
        solver.solve(model, q, positions, rotations);
        for (p, w) in solver.points.iter_mut().zip(&self.first) {
            p.weight = *w;
        }
        for (o, w) in solver.orientations.iter_mut().zip(&self.orientations) {
            o.weight = *w;
        }
        solver.regularization.copy_from_slice(&self.regularization);
        solver.reference.copy_from_slice(&self.reference);
    }
}

/// The leg bodies of gait2392 per side: femur, tibia, talus (ankle), toes (MTP).
const LEG_BODIES: [[&str; 4]; 2] =
    [["femur_r", "tibia_r", "talus_r", "toes_r"], ["femur_l", "tibia_l", "talus_l", "toes_l"]];

/// Segment scale factors from the calibration frame: pelvis by hip width, thigh, shank and foot
/// by their joint-centre distances against the base model's (a rig without a foot end keeps
/// the shank's factor for the foot), the torso by the legs' mean.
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
        let foot = match rig.foot_end(cal, side) {
            Some((_, false, p)) => (p - cal.positions[legs[side][2]]).norm() / (origin(talus)? - origin(toes)?).norm(),
            // A toe-less rig's End Site is the toe tip: against the model's toe contact point.
            Some((_, true, p)) => {
                let tip = toe_point(&base_model, side).map_or(Ok(origin(toes)?), |(b, local)| {
                    Ok::<_, MocapError>(sinew_model::kinematics::body_point_in_world(&kin, b, &local))
                })?;
                (p - cal.positions[legs[side][2]]).norm() / (origin(talus)? - tip).norm()
            }
            None => shank,
        };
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

/// Where a point target's position comes from in the clip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Source {
    /// A joint centre.
    Joint(usize),
    /// A joint's End Site.
    EndSite(usize),
}

/// The IK targets on the scaled model and where each comes from in the clip.
struct Targets {
    points: Vec<PointTarget>,
    orientations: Vec<OrientationTarget>,
    /// Per point target: its source and name; joint centres count in the RMS error.
    sources: Vec<(Source, bool, String)>,
    /// Per orientation target: the clip joint it follows and the rotation from that joint's
    /// frame to the body's (the calibration frame stands for the model's default pose).
    orientation_sources: Vec<(usize, Matrix3<f64>)>,
    /// The point targets of the arms (fitted in a second stage, weight 0 in the first).
    arm_points: Vec<usize>,
    /// Per arm, its shoulder, elbow and wrist point targets: the elbow and wrist are aimed
    /// from the model's shoulder along the clip's upper arm and forearm (see [`ArmStage`]).
    arm_chains: Vec<[usize; 3]>,
}

impl Targets {
    /// Joint centres (body origins), toe tips (from the end sites), pelvis, torso and heel
    /// orientations with their calibration offsets. In a calibration frame that is not a
    /// T-pose, the body faces where its hips face: the default pose is turned to that heading.
    fn new(
        model: &Model,
        rig: &RigJoints,
        cal: &Converted,
        turn_to_heading: bool,
        soles: &[Option<SoleMap>; 2],
    ) -> Result<Self, MocapError> {
        let legs = &rig.legs;
        let bid = |n: &str| model.body_id(n).ok_or_else(|| MocapError::MissingBody(n.to_owned()));
        let mut kin = sinew_model::Data::new(model);
        sinew_model::forward_kinematics(model, &mut kin, model.default_q().as_slice());
        let mut points = Vec::new();
        let mut sources = Vec::new();
        // Per side, where the clip's toe joint sits on the model in the default pose (the MTP
        // joint uncalibrated) \[m, ground\].
        let mut toe_on_model = [None; 2];
        let side_name = |side: usize| if side == 0 { "r" } else { "l" };
        for side in 0..2 {
            for (k, label) in ["hip", "knee", "ankle"].iter().enumerate() {
                points.push(PointTarget { body: bid(LEG_BODIES[side][k])?, local: Vector3::zeros(), weight: 1.0 });
                sources.push((Source::Joint(legs[side][k]), true, format!("{label}_{}", side_name(side))));
            }
            match rig.foot_end(cal, side) {
                Some((t, false, p)) => {
                    let toes = bid(LEG_BODIES[side][3])?;
                    let toe_length = cal.end_sites[t].map(|tip| (tip - p).norm());
                    // The calibrated foot: the toe joint on the calcaneus, the tip on the toes,
                    // where the clip's flat foot has them.
                    let calibrated = match (soles[side], ModelFoot::new(model, &kin, side)) {
                        (Some(map), Some(foot)) => {
                            let flat = match map {
                                SoleMap::Measured(flat) => flat,
                                SoleMap::Given(angle) => FlatFoot::of_model(&foot, toe_length, angle),
                            };
                            Some((foot.place(&flat.toe), flat.tip.map(|t| foot.place(&t))))
                        }
                        _ => None,
                    };
                    let local = |body: sinew_model::BodyId, world: Vector3<f64>| {
                        kin.world_from_body[body.index()].inverse_transform_point(&world.into()).coords
                    };
                    let (toe_target, tip_local) = match calibrated {
                        Some((toe, tip)) => {
                            let calcn = bid(if side == 0 { "calcn_r" } else { "calcn_l" })?;
                            toe_on_model[side] = Some(toe);
                            (
                                PointTarget { body: calcn, local: local(calcn, toe), weight: 1.0 },
                                tip.map(|w| local(toes, w)),
                            )
                        }
                        None => (PointTarget { body: toes, local: Vector3::zeros(), weight: 1.0 }, None),
                    };
                    points.push(toe_target);
                    sources.push((Source::Joint(t), true, format!("mtp_{}", side_name(side))));
                    if let Some(toe_length) = toe_length {
                        let local = tip_local.unwrap_or(Vector3::new(toe_length, 0.0, 0.0));
                        points.push(PointTarget { body: toes, local, weight: 0.25 });
                        sources.push((Source::EndSite(t), false, format!("toe_tip_{}", side_name(side))));
                    }
                }
                Some((a, true, _)) => {
                    // A toe-less rig: the ankle's End Site is the toe tip (the model's toe
                    // contact point).
                    let (body, local) = toe_point(model, side).unwrap_or((bid(LEG_BODIES[side][3])?, Vector3::zeros()));
                    points.push(PointTarget { body, local, weight: 0.5 });
                    sources.push((Source::EndSite(a), false, format!("toe_tip_{}", side_name(side))));
                }
                _ => {}
            }
        }
        // Arms, where both the model and the rig have them: the elbow and wrist centres (each
        // the centre of the joint that moves the body, in that body), fitted in a second stage
        // with the rest of the body held (`ArmStage`), so that a clip's shoulders, placed
        // differently on its torso than the model's, cannot tilt the trunk. They do not count
        // in the fit's RMS error, which measures the legs and the pelvis.
        let mut arm_points = Vec::new();
        let mut arm_chains = Vec::new();
        for side in 0..2 {
            let bodies = ARM_BODIES[side].map(|n| model.body_id(n));
            let (Some(joints), [Some(humerus), Some(elbow), Some(hand)]) = (rig.arms[side], bodies) else { continue };
            let mut chain = [0; 3];
            for (k, (body, joint, label)) in
                [(humerus, joints[0], "shoulder"), (elbow, joints[1], "elbow"), (hand, joints[2], "wrist")]
                    .into_iter()
                    .enumerate()
            {
                let local = model.joints()[body.index() - 1].frame_from_child.inverse().translation.vector;
                chain[k] = points.len();
                arm_points.push(points.len());
                points.push(PointTarget { body, local, weight: 0.0 });
                sources.push((Source::Joint(joint), false, format!("{label}_{}", side_name(side))));
            }
            arm_chains.push(chain);
        }
        // Orientations: pelvis and torso from the hips and chest; each heel from its ankle, so
        // that a foot stays the right way up (three nearly collinear points do not fix its roll).
        let heading = if turn_to_heading {
            let right = cal.positions[legs[0][0]] - cal.positions[legs[1][0]];
            Rotation3::from_axis_angle(&Vector3::y_axis(), right.x.atan2(right.z)).into_inner()
        } else {
            Matrix3::identity()
        };
        let mut orientations = Vec::new();
        let mut orientation_sources = Vec::new();
        let follow = [
            ("pelvis", rig.hips, 0.01),
            ("torso", rig.chest, 0.01),
            ("calcn_r", legs[0][2], 0.01),
            ("calcn_l", legs[1][2], 0.01),
        ];
        for (k, (name, joint, weight)) in follow.into_iter().enumerate() {
            let body = bid(name)?;
            let mut default = heading * kin.world_from_body[body.index()].rotation.matrix();
            // A heel: the model's foot turned onto the clip's foot direction at calibration
            // (ankle to the foot's end), keeping its roll: the calibration foot need not be flat.
            if k >= 2 {
                let side = k - 2;
                let ankle = kin.world_from_body[bid(LEG_BODIES[side][2])?.index()].translation.vector;
                let model_end = match rig.foot_end(cal, side) {
                    Some((_, true, _)) => {
                        toe_point(model, side).map(|(b, l)| sinew_model::kinematics::body_point_in_world(&kin, b, &l))
                    }
                    _ => toe_on_model[side]
                        .or(Some(kin.world_from_body[bid(LEG_BODIES[side][3])?.index()].translation.vector)),
                };
                if let (Some(end), Some((_, _, p))) = (model_end, rig.foot_end(cal, side)) {
                    let from = heading * (end - ankle);
                    let to = p - cal.positions[legs[side][2]];
                    if let Some(r) = Rotation3::rotation_between(&from, &to) {
                        default = r.matrix() * default;
                    }
                }
            }
            orientations.push(OrientationTarget { body, weight });
            orientation_sources.push((joint, cal.rotations[joint].transpose() * default));
        }
        Ok(Self { points, orientations, sources, orientation_sources, arm_points, arm_chains })
    }

    /// The point targets' positions in a converted frame.
    fn positions(&self, c: &Converted, out: &mut [Vector3<f64>]) {
        for (k, (src, _, _)) in self.sources.iter().enumerate() {
            out[k] = match *src {
                Source::Joint(j) => c.positions[j],
                Source::EndSite(j) => c.end_sites[j].unwrap_or(c.positions[j]),
            };
        }
    }

    /// The orientation targets' rotations in a converted frame.
    fn rotations(&self, c: &Converted, out: &mut [Matrix3<f64>]) {
        for (k, (j, offset)) in self.orientation_sources.iter().enumerate() {
            out[k] = c.rotations[*j] * offset;
        }
    }
}

/// The model's toe contact point on side `side` (0 right): its body and location there.
fn toe_point(model: &Model, side: usize) -> Option<(sinew_model::BodyId, Vector3<f64>)> {
    let name = if side == 0 { "toe_r" } else { "toe_l" };
    model.contact_points().iter().find(|c| c.name == name).map(|c| (c.body, c.location))
}

/// The first frame's start: the default pose with the pelvis over the hip centres, facing the
/// clip pelvis's yaw.
fn starting_pose(model: &Model, rig: &RigJoints, first: &Converted, targets: &Targets) -> Vec<f64> {
    let mut q: Vec<f64> = model.default_q().iter().copied().collect();
    let mid = (first.positions[rig.legs[0][0]] + first.positions[rig.legs[1][0]]) / 2.0;
    for (name, value) in [("pelvis_tx", mid.x), ("pelvis_ty", mid.y + 0.07), ("pelvis_tz", mid.z)] {
        if let Some(c) = model.coordinate_id(name) {
            q[c.index()] = value;
        }
    }
    let r = first.rotations[rig.hips] * targets.orientation_sources[0].1;
    if let Some(c) = model.coordinate_id("pelvis_rotation") {
        q[c.index()] = (-r[(2, 0)]).atan2(r[(0, 0)]);
    }
    q
}

/// The clip frames to fit: every motion frame, or those of the window `[t0, t1]` \[s from the
/// first motion frame\].
fn frame_range(bvh: &Bvh, d: &Decisions, window: Option<(f64, f64)>) -> Result<std::ops::Range<usize>, MocapError> {
    let all = d.first_frame..bvh.frames.len();
    let Some((t0, t1)) = window else { return Ok(all) };
    #[allow(clippy::cast_precision_loss)]
    let duration = all.len().saturating_sub(1) as f64 * bvh.frame_time;
    if !(t0.is_finite() && t1.is_finite() && t0 >= 0.0 && t1 > t0 && t1 <= duration + 1e-9) {
        return Err(MocapError::Invalid(format!("window [{t0}, {t1}] s is not inside the motion's [0, {duration}] s")));
    }
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let (a, b) = ((t0 / bvh.frame_time + 1e-9).floor() as usize, (t1 / bvh.frame_time - 1e-9).ceil() as usize + 1);
    Ok(all.start + a..(all.start + b).min(all.end))
}

/// The fitted frames and their errors.
struct Fitted {
    time: Vec<f64>,
    q: Vec<Vec<f64>>,
    frames: usize,
    rms: f64,
    max: f64,
    per_joint_rms: Vec<(String, f64)>,
    /// Clip frames taken as glitches (bridged, not fitted), and the fastest of their jumps.
    glitches: Vec<usize>,
    glitch_speed: f64,
}

/// Fits every motion frame by IK, each from the previous frames' poses, and measures the
/// per-target errors.
#[allow(clippy::too_many_arguments)]
fn fit_frames(
    bvh: &Bvh,
    d: &Decisions,
    range: std::ops::Range<usize>,
    g: &Ground,
    model: &Model,
    targets: &Targets,
    solver: &mut IkSolver,
    mut q: Vec<f64>,
    progress: &mut dyn FnMut(usize, usize),
) -> Fitted {
    let sources = &targets.sources;
    let nframes = range.len();
    let start = range.start;
    let mut poses = Vec::with_capacity(bvh.joints.len());
    let mut time = Vec::with_capacity(nframes);
    let mut qs = Vec::with_capacity(nframes);
    let mut sum2 = vec![0.0; sources.len()];
    let mut max_err = 0.0_f64;
    let mut positions = vec![Vector3::zeros(); sources.len()];
    let mut rotations = vec![Matrix3::identity(); targets.orientation_sources.len()];
    let mut kin_err = sinew_model::Data::new(model);
    let mut arms = ArmStage::new(model, solver, &targets.arm_points, &targets.arm_chains);
    // A window starts its fit up to 2 s early (not recorded), so that it settles into the pose
    // the whole clip's fit would have reached there.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let preroll = (2.0 / bvh.frame_time).round() as usize;
    let warm = start.saturating_sub(preroll).max(d.first_frame);
    // Glitches: a frame whose joints jump faster than any body moves is bridged from its
    // neighbours instead of fitted, so that it cannot pull the later frames off.
    let mut last_good: Option<(usize, Vec<Vector3<f64>>)> = None;
    let mut glitches = Vec::new();
    let mut glitch_speed = 0.0_f64;
    for f in warm..range.end {
        let c = convert(bvh, f, g, &mut poses);
        targets.positions(&c, &mut positions);
        targets.rotations(&c, &mut rotations);
        if let Some((g, prev)) = &last_good {
            #[allow(clippy::cast_precision_loss)]
            let dt = (f - g) as f64 * bvh.frame_time;
            let speed = prev.iter().zip(&positions).map(|(a, b)| (b - a).norm()).fold(0.0, f64::max) / dt;
            if speed > GLITCH_SPEED {
                glitch_speed = glitch_speed.max(speed);
                glitches.push(f);
                // Held for now; bridged below once the next good frame is known.
                qs.push(q.clone());
                if f >= start {
                    #[allow(clippy::cast_precision_loss)]
                    time.push((f - start) as f64 * bvh.frame_time);
                    progress(qs.len() - (start - warm), nframes);
                }
                continue;
            }
        }
        last_good = Some((f, positions.clone()));
        // Warm start: the last frame's pose moved on by its last step (fewer IK iterations).
        if let [.., a, b] = qs.as_slice() {
            let (a, b): (&Vec<f64>, &Vec<f64>) = (a, b);
            for k in 0..q.len() {
                q[k] = 2.0 * b[k] - a[k];
            }
        }
        solver.solve(model, &mut q, &positions, &rotations);
        if let Some(a) = &mut arms {
            a.solve(model, solver, &mut q, &mut positions, &rotations);
        }
        if f < start {
            qs.push(q.clone()); // for the warm start only; dropped below
            continue;
        }
        // Per-target errors.
        sinew_model::forward_kinematics(model, &mut kin_err, &q);
        for (k, t) in solver.points.iter().enumerate() {
            let p = sinew_model::kinematics::body_point_in_world(&kin_err, t.body, &t.local);
            let e = (p - positions[k]).norm();
            sum2[k] += e * e;
            if !targets.arm_points.contains(&k) {
                max_err = max_err.max(e);
            }
        }
        #[allow(clippy::cast_precision_loss)]
        time.push((f - start) as f64 * bvh.frame_time);
        qs.push(q.clone());
        progress(qs.len() - (start - warm), nframes);
    }
    bridge(&mut qs, &glitches.iter().map(|f| f - warm).collect::<Vec<_>>(), |q, before, after, w| {
        for (k, v) in q.iter_mut().enumerate() {
            *v = before[k] + w * (after[k] - before[k]);
        }
    });
    qs.drain(..start - warm);
    #[allow(clippy::cast_precision_loss)]
    let n = nframes as f64;
    // The RMS joint-centre error counts the joint centres (not the toe tips and end sites).
    let joints: Vec<usize> = (0..sources.len()).filter(|&k| sources[k].1).collect();
    #[allow(clippy::cast_precision_loss)]
    let rms = (joints.iter().map(|&k| sum2[k]).sum::<f64>() / (n * joints.len() as f64)).sqrt();
    let per_joint_rms = sources.iter().zip(&sum2).map(|((_, _, name), s)| (name.clone(), (s / n).sqrt())).collect();
    let glitches: Vec<usize> = glitches.into_iter().filter(|&f| f >= start).collect();
    Fitted { time, q: qs, frames: nframes, rms, max: max_err, per_joint_rms, glitches, glitch_speed }
}

/// Speed above which a frame's joint centres have jumped rather than moved \[m/s\] (a kicking
/// foot peaks near 15 m/s; a glitch in a 120 Hz capture moves a joint by a metre or more).
pub const GLITCH_SPEED: f64 = 40.0;

/// Fills the held frames `glitches` (indices into `values`, ascending) from the good frames
/// around each run of them: `fill(frame, before, after, w)` sets a held frame from its good
/// neighbours at weight `w` toward `after` (at a clip's end both are the one good neighbour,
/// `w` 0).
fn bridge<T: Clone>(values: &mut [T], glitches: &[usize], fill: impl Fn(&mut T, &T, &T, f64)) {
    let mut k = 0;
    while k < glitches.len() {
        // A run of consecutive glitch frames.
        let first = glitches[k];
        let mut last = first;
        while k + 1 < glitches.len() && glitches[k + 1] == last + 1 {
            k += 1;
            last = glitches[k];
        }
        k += 1;
        let (before, after) = (first.checked_sub(1), (last + 1 < values.len()).then_some(last + 1));
        let (b, a) = match (before, after) {
            (Some(b), Some(a)) => (b, a),
            (Some(b), None) => (b, b),
            (None, Some(a)) => (a, a),
            (None, None) => continue,
        };
        let (vb, va) = (values[b].clone(), values[a].clone());
        for i in first..=last {
            #[allow(clippy::cast_precision_loss)]
            let w = if a == b { 0.0 } else { (i - b) as f64 / (a - b) as f64 };
            fill(&mut values[i], &vb, &va, w);
        }
    }
}

/// The `p` quantile (0–1) of `sorted` (ascending, not empty): its element at `p` of its length.
fn percentile(sorted: &[f64], p: f64) -> f64 {
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss)]
    let k = ((sorted.len() as f64 * p) as usize).min(sorted.len() - 1);
    sorted[k]
}

/// Rotational coordinates made continuous: a step of more than π between frames is a wrap by
/// a multiple of 2π (the warm-started fit does not wrap; this guards the first frame's yaw).
fn unwrap_angles(model: &Model, q: &mut [Vec<f64>]) {
    use std::f64::consts::{PI, TAU};
    for (c, coord) in model.coordinates().iter().enumerate() {
        if coord.motion_type != sinew_model::spec::MotionType::Rotational {
            continue;
        }
        for f in 1..q.len() {
            let d = q[f][c] - q[f - 1][c];
            if d.abs() > PI {
                q[f][c] -= TAU * (d / TAU).round();
            }
        }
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

/// Carries an edit of a motion back to the animator's rig: the BVH clip `bvh` was imported as
/// `import` (its rig, unit, axes and fitted motion, on the model `model`); `edited` is the
/// changed motion at the same frames. The clip's own unit and axes are kept, so the hips stay
/// at the clip's height and the feet on its floor. Each mapped BVH segment (hips ← pelvis, up-legs ← femurs,
/// legs ← tibias, feet ← calcanei, toes ← toes, spine ← torso) is turned by the rotation that
/// turns its model segment from the original to the edited pose; the root moves with the
/// pelvis; unmapped joints (arms, head) keep their local rotations. Returns the new clip
/// (calibration frames before `first_frame` unchanged).
///
/// # Errors
/// [`MocapError`] if the frames do not match, a needed joint is missing, or a mapped joint's
/// rotation channels are not three distinct axes.
pub fn transfer_edit(bvh: &Bvh, import: &BvhImport, model: &Model, edited: &[Vec<f64>]) -> Result<Bvh, MocapError> {
    let d = &import.report.decisions;
    let m = axes(d)?;
    let original = &import.q;
    if original.len() != edited.len() || original.len() + d.first_frame != bvh.frames.len() {
        return Err(MocapError::Invalid(format!(
            "{} original and {} edited frames, but the clip has {} motion frames",
            original.len(),
            edited.len(),
            bvh.frames.len().saturating_sub(d.first_frame)
        )));
    }
    let rig = &import.rig;
    let body = |n: &str| model.body_id(n).ok_or_else(|| MocapError::MissingBody(n.to_owned()));
    let mut map: Vec<(usize, sinew_model::BodyId)> =
        vec![(rig.hips.index, body("pelvis")?), (rig.chest.index, body("torso")?)];
    for (limbs, side) in [(&rig.right, "r"), (&rig.left, "l")] {
        map.push((limbs.hip.index, body(&format!("femur_{side}"))?));
        map.push((limbs.knee.index, body(&format!("tibia_{side}"))?));
        map.push((limbs.ankle.index, body(&format!("calcn_{side}"))?));
        if let Some(t) = &limbs.toe {
            map.push((t.index, body(&format!("toes_{side}"))?));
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
        let f = k + d.first_frame;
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
            / d.unit_scale;
        let root = &bvh.joints[0];
        for (c, ch) in root.channels.iter().enumerate() {
            if !ch.is_rotation() {
                row[root.first_channel + c] += shift[ch.axis()];
            }
        }
    }
    Ok(out)
}
