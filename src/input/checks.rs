//! Plausibility checks of an imported motion, so that nonsense is never silent: a motion can
//! parse, fit with a small joint-centre error and still be wrong (centimetres read as metres, a
//! Z-up file read as Y-up, a foot upside down). Each check has a figure, the frames it failed
//! at and the likely cause with the flag that fixes it.

use serde::{Deserialize, Serialize};
use sinew_model::kinematics::body_point_in_world;
use sinew_model::spec::MotionType;
use sinew_model::{Data, Model, forward_kinematics};

/// One check of an imported motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Check {
    /// Short name (`standing_height`, `pelvis_above_feet`, `feet_reach_ground`,
    /// `soles_down_in_stance`, `coordinates_in_range`, `no_jumps`; a BVH import adds
    /// `clip_glitches`, `soles_calibrated` and, onto a planar model, `stays_in_plane`).
    pub name: String,
    /// Whether it holds.
    pub passed: bool,
    /// The figure it judged, in the unit of `unit`.
    pub figure: f64,
    /// The figure's unit and meaning.
    pub unit: String,
    /// What the figure must be.
    pub expected: String,
    /// Frames where it failed (first few, 0-based motion frames).
    pub frames: Vec<usize>,
    /// The likely cause and fix (empty when it holds).
    pub hint: String,
}

impl Check {
    /// `check 'NAME' failed: FIGURE UNIT (expected …) at frames …; HINT`.
    #[must_use]
    pub fn warning(&self) -> String {
        let frames = if self.frames.is_empty() {
            String::new()
        } else {
            let list: Vec<String> = self.frames.iter().take(8).map(ToString::to_string).collect();
            format!(" at frames {}{}", list.join(", "), if self.frames.len() > 8 { ", …" } else { "" })
        };
        format!(
            "check `{}` failed: {:.4} {} (expected {}){frames}; {}",
            self.name, self.figure, self.unit, self.expected, self.hint
        )
    }
}

/// The human range of standing height the checks accept \[m\] (a child to a tall adult).
pub const HEIGHT_RANGE: [f64; 2] = [1.0, 2.3];

/// gait2392's own standing height \[m\] (Delp's 1.8 m subject): the fitted body's height is this
/// times the mean of its thigh and shank scale factors.
pub const GAIT2392_HEIGHT: f64 = 1.8;

/// Runs every check on a fitted motion: `q` per frame on `model` (gait2392-like), `rate` its
/// frame rate \[Hz\], `leg_scale` the mean of the thigh and shank scale factors.
#[must_use]
pub fn check_motion(model: &Model, q: &[Vec<f64>], rate: f64, leg_scale: f64) -> Vec<Check> {
    let mut checks = vec![standing_height(leg_scale)];
    let Some(feet) = Feet::of(model) else { return checks };
    let heights = FrameHeights::measure(model, &feet, q);
    checks.push(pelvis_above_feet(&heights));
    checks.push(feet_reach_ground(&heights));
    checks.push(soles_down(&heights));
    checks.push(coordinates_in_range(model, q));
    checks.push(no_jumps(model, q, rate));
    checks
}

fn check(name: &str, passed: bool, figure: f64, unit: &str, expected: &str, frames: Vec<usize>, hint: &str) -> Check {
    Check {
        name: name.into(),
        passed,
        figure,
        unit: unit.into(),
        expected: expected.into(),
        frames,
        hint: if passed { String::new() } else { hint.into() },
    }
}

/// The fitted body's standing height in the human range.
fn standing_height(leg_scale: f64) -> Check {
    let h = GAIT2392_HEIGHT * leg_scale;
    let ok = (HEIGHT_RANGE[0]..=HEIGHT_RANGE[1]).contains(&h);
    let hint = if h > 5.0 * HEIGHT_RANGE[1] {
        format!(
            "a {h:.1} m body: the lengths look like millimetres or centimetres read as metres (pass --unit-scale 0.001 or 0.01)"
        )
    } else if h > HEIGHT_RANGE[1] {
        format!("a {h:.2} m body: the length unit looks too large (check --unit-scale: 0.0254 for inches, 0.01 for cm)")
    } else if h < 0.1 {
        format!("a {h:.3} m body: the lengths look like metres read as centimetres (pass --unit-scale 1)")
    } else {
        format!("a {h:.2} m body: the length unit looks too small (check --unit-scale)")
    };
    check(
        "standing_height",
        ok,
        h,
        "m (fitted body)",
        &format!("{} to {} m", HEIGHT_RANGE[0], HEIGHT_RANGE[1]),
        Vec::new(),
        &hint,
    )
}

/// The model's pelvis and feet bodies.
struct Feet {
    pelvis: sinew_model::BodyId,
    calcn: [sinew_model::BodyId; 2],
    toes: [sinew_model::BodyId; 2],
}

impl Feet {
    fn of(model: &Model) -> Option<Self> {
        Some(Self {
            pelvis: model.body_id("pelvis")?,
            calcn: [model.body_id("calcn_r")?, model.body_id("calcn_l")?],
            toes: [model.body_id("toes_r")?, model.body_id("toes_l")?],
        })
    }
}

/// Per frame: pelvis height, each foot's lowest point (heel or toe origin) and how upright
/// its sole is (the heel frame's y axis against world up: 1 flat, −1 upside down).
struct FrameHeights {
    pelvis: Vec<f64>,
    foot_low: Vec<[f64; 2]>,
    sole_up: Vec<[f64; 2]>,
}

impl FrameHeights {
    fn measure(model: &Model, feet: &Feet, q: &[Vec<f64>]) -> Self {
        let mut kin = Data::new(model);
        let mut out = Self {
            pelvis: Vec::with_capacity(q.len()),
            foot_low: Vec::with_capacity(q.len()),
            sole_up: Vec::with_capacity(q.len()),
        };
        let zero = nalgebra::Vector3::zeros();
        for qf in q {
            forward_kinematics(model, &mut kin, qf);
            out.pelvis.push(kin.world_from_body[feet.pelvis.index()].translation.y);
            let mut low = [0.0; 2];
            let mut up = [0.0; 2];
            for s in 0..2 {
                let heel = body_point_in_world(&kin, feet.calcn[s], &zero).y;
                let toe = body_point_in_world(&kin, feet.toes[s], &zero).y;
                low[s] = heel.min(toe);
                up[s] = (kin.world_from_body[feet.calcn[s].index()].rotation * nalgebra::Vector3::y()).y;
            }
            out.foot_low.push(low);
            out.sole_up.push(up);
        }
        out
    }
}

/// The pelvis above both feet in (nearly) every frame.
fn pelvis_above_feet(h: &FrameHeights) -> Check {
    let frames: Vec<usize> =
        (0..h.pelvis.len()).filter(|&f| h.pelvis[f] < h.foot_low[f][0].min(h.foot_low[f][1]) + 0.2).collect();
    #[allow(clippy::cast_precision_loss)]
    let fraction = frames.len() as f64 / h.pelvis.len().max(1) as f64;
    check(
        "pelvis_above_feet",
        fraction <= 0.02,
        fraction,
        "of frames with the pelvis less than 0.2 m above the lower foot",
        "at most 0.02",
        frames,
        "the body is upside down or lying: the up axis looks wrong (pass --up 0,0,1 for a Z-up file, 0,1,0 for Y-up)",
    )
}

/// Some foot near the ground in some frame (the clip's floor is the model's).
fn feet_reach_ground(h: &FrameHeights) -> Check {
    let lowest = h.foot_low.iter().map(|l| l[0].min(l[1])).fold(f64::INFINITY, f64::min);
    check(
        "feet_reach_ground",
        (-0.08..=0.08).contains(&lowest),
        lowest,
        "m (lowest heel or toe over the motion)",
        "within 0.08 m of the floor",
        Vec::new(),
        "the feet never reach the floor (y = 0): the clip's floor is elsewhere, or its units or up axis are wrong",
    )
}

/// While a foot is low (within 3 cm of the lowest), its sole is not upside down (a heel
/// strike or a push-off tilts it by up to about 70°; beyond 100° it faces up).
fn soles_down(h: &FrameHeights) -> Check {
    let lowest = h.foot_low.iter().map(|l| l[0].min(l[1])).fold(f64::INFINITY, f64::min);
    let mut frames = Vec::new();
    let mut worst = 1.0_f64;
    for f in 0..h.foot_low.len() {
        for s in 0..2 {
            if h.foot_low[f][s] < lowest + 0.03 {
                worst = worst.min(h.sole_up[f][s]);
                if h.sole_up[f][s] < 100f64.to_radians().cos() {
                    frames.push(f);
                }
            }
        }
    }
    frames.dedup();
    check(
        "soles_down_in_stance",
        frames.is_empty(),
        worst.clamp(-1.0, 1.0).acos().to_degrees(),
        "deg (largest tilt of a standing foot's sole from flat)",
        "at most 100 deg",
        frames,
        "a standing foot is tilted or upside down: the ankle or toe joints are mapped wrong (check --joints) or the forward axis is reversed (--forward)",
    )
}

/// Coordinates the model clamps stay in range; other rotations may leave their range by up to
/// 35° (a kick's knee flexes past gait2392's 120°) but not more (knees bent backwards).
fn coordinates_in_range(model: &Model, q: &[Vec<f64>]) -> Check {
    let margin = 35f64.to_radians();
    let mut frames = Vec::new();
    let mut worst = 0.0_f64;
    let mut worst_name = String::new();
    for (f, qf) in q.iter().enumerate() {
        for (c, coord) in model.coordinates().iter().enumerate() {
            if model.is_root_coordinate(c) || coord.motion_type != MotionType::Rotational {
                continue;
            }
            let [lo, hi] = coord.range;
            let out = (lo - qf[c]).max(qf[c] - hi).max(0.0);
            let allowed = if coord.clamped { 1e-9 } else { margin };
            if out > allowed {
                if frames.last() != Some(&f) {
                    frames.push(f);
                }
                if out > worst {
                    worst = out;
                    worst_name.clone_from(&coord.name);
                }
            }
        }
    }
    check(
        "coordinates_in_range",
        frames.is_empty(),
        worst.to_degrees(),
        &format!("deg beyond the model's range ({})", if worst_name.is_empty() { "none" } else { &worst_name }),
        "within the range (clamped coordinates) or 35 deg of it",
        frames,
        "a joint bends beyond its range (knees backwards): left and right may be swapped, or the forward axis reversed (--forward)",
    )
}

/// No implausible jumps between consecutive frames (a glitch or a wrap).
fn no_jumps(model: &Model, q: &[Vec<f64>], rate: f64) -> Check {
    // Speeds above these are not human: 60 rad/s for a joint (a kick's knee peaks near 30), 20 m/s
    // for the pelvis.
    let mut frames = Vec::new();
    let mut worst = 0.0_f64;
    for f in 1..q.len() {
        for (c, coord) in model.coordinates().iter().enumerate() {
            let limit = if coord.motion_type == MotionType::Rotational { 60.0 } else { 20.0 };
            let speed = (q[f][c] - q[f - 1][c]).abs() * rate;
            worst = worst.max(speed / limit);
            if speed > limit && frames.last() != Some(&f) {
                frames.push(f);
            }
        }
    }
    check(
        "no_jumps",
        frames.is_empty(),
        worst,
        "of the largest human speed (60 rad/s, 20 m/s) between frames",
        "at most 1",
        frames,
        "the motion jumps between frames: a glitch in the capture, or a frame time that is wrong",
    )
}
