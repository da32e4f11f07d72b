//! What a BVH file does not say: its length unit, its up and forward axes, and which frame
//! shows the neutral pose. Each is found from the skeleton and the motion, and each can be
//! overridden ([`Overrides`]).
//!
//! - **Unit**: the leg (hip → knee → ankle joint centres, pose-independent) of an adult is
//!   about 0.82 m; of the candidate units (m, cm, mm, inch, CMU's 0.0254/0.45 m) the one that
//!   makes the leg nearest that length in ratio wins.
//! - **Up**: the file axis (±X, ±Y, ±Z) nearest the mean direction from the ankles to the chest
//!   over the motion.
//! - **Forward**: the way the body faces in the calibration frame, `up × right` with `right`
//!   from the left to the right hip, snapped to a file axis when within 15° of one.
//! - **Calibration**: the first frame when it is a T-pose (legs straight, upper arms
//!   horizontal), which is then left out of the motion if the next frame differs from it (CMU's
//!   synthetic frame 0); otherwise the frame with the straightest, most upright legs, and the
//!   motion starts at frame 0.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use sinew_io::bvh::{Bvh, BvhPose};

/// An adult's leg, hip to ankle joint centre \[m\] (de Leva 1996: thigh 0.425 + shank 0.435 m
/// for a 1.74 m male, rounded down for a population mean).
pub const LEG_LENGTH: f64 = 0.82;

/// Metres per CMU (cgspeed) BVH unit: 0.0254/0.45.
pub const CMU_UNIT: f64 = 0.0254 / 0.45;

/// The length units a file may use, with their names \[m per unit\].
pub const UNITS: [(&str, f64); 5] = [("m", 1.0), ("cm", 0.01), ("mm", 0.001), ("in", 0.0254), ("CMU", CMU_UNIT)];

/// The clip joints the detection looks at (indices into [`Bvh::joints`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeyJoints {
    /// The pelvis joint.
    pub hips: usize,
    /// A joint of the upper trunk (chest or neck).
    pub chest: usize,
    /// Hip, knee and ankle per side (0 right, 1 left).
    pub legs: [[usize; 3]; 2],
    /// Upper arm and forearm (elbow) per side, when the skeleton has arms.
    pub arms: Option<[[usize; 2]; 2]>,
}

/// Settings given by the user instead of detected (`None`: detect).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Overrides {
    /// Metres per file unit.
    pub unit_scale: Option<f64>,
    /// The file's up axis.
    pub up: Option<[f64; 3]>,
    /// The file's forward axis in the calibration frame.
    pub forward: Option<[f64; 3]>,
    /// The calibration frame.
    pub calibration_frame: Option<usize>,
    /// The first motion frame.
    pub first_frame: Option<usize>,
    /// The floor's height along up above the file's origin \[m\] (`Some(0.0)` keeps the file's
    /// floor; `None`: where the fitted feet rest, [`crate::input::bvh::estimate_floor`]).
    pub floor: Option<f64>,
    /// The sole pitch per side (right, left) \[rad\]: the clip's toe joint sits on the model's
    /// foot where the model's MTP joint is when turned about the ankle by it, toe down
    /// (`Some([0.0, 0.0])` aims the MTP at the toe joint, the clip's line; `None`: measured in
    /// the clip's flat stance, so that the model's foot stands flat where the clip's does, see
    /// [`crate::input::bvh::SOLE_STANCE_HEIGHT`]).
    #[serde(default)]
    pub sole_pitch: Option<[f64; 2]>,
}

/// What was decided about a clip, and how.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Decisions {
    /// Metres per file unit.
    pub unit_scale: f64,
    /// The unit's name (`m`, `cm`, `mm`, `in`, `CMU`, or `given`).
    pub unit: String,
    /// The file's up axis (unit vector, file coordinates).
    pub up: [f64; 3],
    /// The file's forward axis in the calibration frame (unit vector ⊥ up).
    pub forward: [f64; 3],
    /// The calibration frame (the neutral pose the model's default pose stands for).
    pub calibration_frame: usize,
    /// Whether the calibration frame is a T-pose.
    pub t_pose: bool,
    /// The first frame of the motion.
    pub first_frame: usize,
    /// The leg length the unit gives \[m\].
    pub leg_length: f64,
    /// The floor's height along up above the file's origin \[m\]: the fitted motion is lowered
    /// by it, so that the feet rest on `y = 0` (estimated from where the fitted feet rest, or
    /// given; 0 until the fit).
    #[serde(default)]
    pub floor: f64,
    /// The sole pitch per side (right, left) \[rad\]: the model's ankle → MTP pitch over its
    /// sole minus the clip's ankle → toe pitch in its flat stance (positive: the clip's toe
    /// joint sits lower on the foot), by which the fit's foot targets are placed so that the
    /// model's foot stands flat where the clip's does (0: not calibrated: a toe-less rig, no
    /// flat stance found, or given as 0).
    #[serde(default)]
    pub sole_pitch: [f64; 2],
    /// For a model whose root can neither turn about up nor move sideways in ground (a planar
    /// model such as gait10dof18musc): the turn about up \[rad, right-handed about +Y\] that points
    /// the clip's travel (its hips from the first motion frame to the last) along +X, and the
    /// sideways offset \[m, along Z after the turn\] removed (the hips' mean), so that the model
    /// walks in its plane; `None` for a model that follows the clip in 3-D.
    #[serde(default)]
    pub planar: Option<[f64; 2]>,
    /// Which of the above came from the user rather than the file.
    pub given: Vec<String>,
}

impl Decisions {
    /// The decisions in one line, as the command line prints them.
    #[must_use]
    pub fn summary(&self) -> String {
        let axis = |v: &[f64; 3]| {
            let names = ["X", "Y", "Z"];
            match (0..3).find(|&k| (v[k].abs() - 1.0).abs() < 1e-9) {
                Some(k) => format!("{}{}", if v[k] < 0.0 { "-" } else { "+" }, names[k]),
                None => format!("({:.3}, {:.3}, {:.3})", v[0], v[1], v[2]),
            }
        };
        let given = if self.given.is_empty() { String::new() } else { format!(" [given: {}]", self.given.join(", ")) };
        let planar = self.planar.map_or(String::new(), |[turn, offset]| {
            format!(
                ", planar model: the clip turned {:+.1}° about up to travel along +X and moved {:+.3} m sideways onto its plane (out-of-plane motion dropped)",
                turn.to_degrees(),
                -offset
            )
        });
        format!(
            "unit {} ({} m; leg {:.3} m), up {}, forward {}, calibration frame {}{}, motion from frame {}, floor {:+.3} m, soles {:+.1}°/{:+.1}°{planar}{given}",
            self.unit,
            self.unit_scale,
            self.leg_length,
            axis(&self.up),
            axis(&self.forward),
            self.calibration_frame,
            if self.t_pose { " (T-pose)" } else { "" },
            self.first_frame,
            self.floor,
            self.sole_pitch[0].to_degrees(),
            self.sole_pitch[1].to_degrees(),
        )
    }
}

/// Joint centres of one frame in file units and axes.
fn positions(bvh: &Bvh, frame: usize, poses: &mut Vec<BvhPose>) -> Vec<Vector3<f64>> {
    bvh.joint_transforms(frame, poses);
    poses.iter().map(|p| Vector3::from(p.origin)).collect()
}

/// Decides unit, axes and calibration for `bvh` (at least one frame) with the user's
/// `overrides`.
#[must_use]
pub fn detect(bvh: &Bvh, joints: &KeyJoints, overrides: &Overrides) -> Decisions {
    let mut poses = Vec::with_capacity(bvh.joints.len());
    let mut given = Vec::new();
    // Unit from the leg length at frame 0 (segment lengths do not depend on the pose).
    let p0 = positions(bvh, 0, &mut poses);
    let leg_units = (0..2)
        .map(|s| {
            let [h, k, a] = joints.legs[s];
            (p0[h] - p0[k]).norm() + (p0[k] - p0[a]).norm()
        })
        .sum::<f64>()
        / 2.0;
    let (unit, unit_scale) = match overrides.unit_scale {
        Some(s) => {
            given.push("unit".to_owned());
            ("given".to_owned(), s)
        }
        None => {
            let best = UNITS
                .iter()
                .min_by(|a, b| {
                    let da = (leg_units * a.1 / LEG_LENGTH).ln().abs();
                    let db = (leg_units * b.1 / LEG_LENGTH).ln().abs();
                    da.total_cmp(&db)
                })
                .copied()
                .unwrap_or(("m", 1.0));
            (best.0.to_owned(), best.1)
        }
    };
    // Up: ankles → chest over (a sample of) the motion.
    let up = match overrides.up {
        Some(u) => {
            given.push("up".to_owned());
            normalized(u)
        }
        None => {
            let mut sum = Vector3::zeros();
            let step = (bvh.frames.len() / 50).max(1);
            for f in (0..bvh.frames.len()).step_by(step) {
                let p = positions(bvh, f, &mut poses);
                let ankles = (p[joints.legs[0][2]] + p[joints.legs[1][2]]) / 2.0;
                sum += p[joints.chest] - ankles;
            }
            snap_axis(&sum)
        }
    };
    let up_v = Vector3::from(up);
    // Calibration frame: a T-pose at frame 0, or the straightest upright legs.
    let (calibration_frame, t_pose) = match overrides.calibration_frame {
        Some(c) => {
            given.push("calibration frame".to_owned());
            (
                c.min(bvh.frames.len() - 1),
                is_t_pose(&positions(bvh, c.min(bvh.frames.len() - 1), &mut poses), joints, &up_v),
            )
        }
        None => {
            if is_t_pose(&p0, joints, &up_v) {
                (0, true)
            } else {
                (straightest_frame(bvh, joints, &up_v, &mut poses), false)
            }
        }
    };
    let first_frame = match overrides.first_frame {
        Some(f) => {
            given.push("first frame".to_owned());
            f
        }
        // A T-pose frame 0 that the motion jumps away from is not part of the motion.
        None if t_pose && calibration_frame == 0 && bvh.frames.len() > 1 => {
            let p1 = positions(bvh, 1, &mut poses);
            let moved = joints.arms.is_some_and(|arms| {
                (0..2).any(|s| {
                    let d0 = (p0[arms[s][1]] - p0[arms[s][0]]).normalize();
                    let d1 = (p1[arms[s][1]] - p1[arms[s][0]]).normalize();
                    d0.dot(&d1) < 20f64.to_radians().cos()
                })
            });
            usize::from(moved)
        }
        None => 0,
    };
    // Forward: the facing in the calibration frame.
    let forward = match overrides.forward {
        Some(f) => {
            given.push("forward".to_owned());
            normalized(f)
        }
        None => {
            let p = positions(bvh, calibration_frame, &mut poses);
            let right = p[joints.legs[0][0]] - p[joints.legs[1][0]];
            let right = right - up_v * up_v.dot(&right);
            let f = up_v.cross(&right);
            let snapped = snap_axis(&f);
            if Vector3::from(snapped).dot(&f.normalize()) > 15f64.to_radians().cos() {
                snapped
            } else {
                let n = f.normalize();
                [n.x, n.y, n.z]
            }
        }
    };
    Decisions {
        unit_scale,
        unit,
        up,
        forward,
        calibration_frame,
        t_pose,
        first_frame,
        leg_length: leg_units * unit_scale,
        floor: 0.0,
        sole_pitch: [0.0; 2],
        planar: None,
        given,
    }
}

fn normalized(v: [f64; 3]) -> [f64; 3] {
    let n = Vector3::from(v).normalize();
    [n.x, n.y, n.z]
}

/// The signed file axis nearest `v`.
fn snap_axis(v: &Vector3<f64>) -> [f64; 3] {
    let k = (0..3).max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs())).unwrap_or(1);
    let mut out = [0.0; 3];
    out[k] = v[k].signum();
    if out[k] == 0.0 {
        out[k] = 1.0;
    }
    out
}

/// The bend at each knee (0 straight) and how far each thigh leans from down \[rad\].
fn leg_angles(p: &[Vector3<f64>], joints: &KeyJoints, up: &Vector3<f64>) -> ([f64; 2], [f64; 2]) {
    let mut bend = [0.0; 2];
    let mut lean = [0.0; 2];
    for s in 0..2 {
        let [h, k, a] = joints.legs[s];
        let thigh = (p[k] - p[h]).normalize();
        let shank = (p[a] - p[k]).normalize();
        bend[s] = thigh.dot(&shank).clamp(-1.0, 1.0).acos();
        lean[s] = (-thigh.dot(up)).clamp(-1.0, 1.0).acos();
    }
    (bend, lean)
}

/// A T-pose: both legs straight and hanging within 12°, both upper arms within 20° of
/// horizontal (a skeleton without arms is never taken for one).
fn is_t_pose(p: &[Vector3<f64>], joints: &KeyJoints, up: &Vector3<f64>) -> bool {
    let Some(arms) = joints.arms else { return false };
    let (bend, lean) = leg_angles(p, joints, up);
    let legs = (0..2).all(|s| bend[s] < 12f64.to_radians() && lean[s] < 12f64.to_radians());
    let arms_level = (0..2).all(|s| {
        let d = (p[arms[s][1]] - p[arms[s][0]]).normalize();
        d.dot(up).abs() < 20f64.to_radians().sin()
    });
    legs && arms_level
}

/// The frame whose legs are straightest and closest to hanging down with both feet on the
/// ground (a foot 10 % of the leg above its lowest costs like 0.1 rad of bend).
fn straightest_frame(bvh: &Bvh, joints: &KeyJoints, up: &Vector3<f64>, poses: &mut Vec<BvhPose>) -> usize {
    // Two passes over the frames (memory independent of the clip's length): the lowest ankle,
    // then the score.
    let ankle = |p: &[Vector3<f64>], s: usize| p[joints.legs[s][2]].dot(up);
    let mut lowest = f64::INFINITY;
    for f in 0..bvh.frames.len() {
        let p = positions(bvh, f, poses);
        lowest = lowest.min(ankle(&p, 0).min(ankle(&p, 1)));
    }
    let leg = {
        let p = positions(bvh, 0, poses);
        let [h, k, a] = joints.legs[0];
        ((p[h] - p[k]).norm() + (p[k] - p[a]).norm()).max(1e-9)
    };
    let mut best = (f64::INFINITY, 0);
    for f in 0..bvh.frames.len() {
        let p = positions(bvh, f, poses);
        let (bend, lean) = leg_angles(&p, joints, up);
        let lift = (ankle(&p, 0) - lowest + ankle(&p, 1) - lowest) / leg;
        let score = bend[0] + bend[1] + lean[0] + lean[1] + lift;
        if score < best.0 {
            best = (score, f);
        }
    }
    best.1
}
