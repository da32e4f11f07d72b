//! Sole calibration: where on the model's foot the clip's toe joint and toe tip sit, so that
//! the model's foot stands flat where the clip's foot stands flat.
//!
//! Uncalibrated, the fit aims the model's ankle → MTP line along the clip's ankle → toe line.
//! Rigs place their ankle and toe joints at other heights above the sole than gait2392 does,
//! so the same line stands the model's foot pitched: the Bandai rigs' feet stood 20° toe-down
//! in every stance (the heel 7.6 cm up while the toe touched), CMU's 2–11° toe-up. The calibration
//! finds the frames where a foot stands still and low with a steady pitch (flat stance), and
//! measures there where the clip's toe joint and toe tip are in the foot's flat frame (forward
//! along the ground, up, right); the fit then aims the model's foot points that sit at those
//! places of the model's flat foot (on the calcaneus for the toe joint, on the toes for the
//! tip) at the clip's joints. The clip's joints are not moved: the toe joint a foot pivots
//! about at push-off stays the point that holds still (turning the clip's toe line about the
//! ankle instead made the Bandai run's stance feet slide at 0.3 m/s).

use nalgebra::{Matrix3, Rotation3, Vector3};
use sinew_model::Model;

use super::{Converted, Foot, GLITCH_SPEED, LEG_BODIES, RigJoints, bridge, percentile};

/// Height band above the lowest (5th percentile) height of the ankle and of the foot's end
/// within which a foot counts as on the ground for the calibration \[m\].
pub const SOLE_STANCE_HEIGHT: f64 = 0.03;

/// Largest speed of the ankle and of the foot's end in a flat stance frame \[m/s\].
pub const SOLE_STANCE_SPEED: f64 = 0.3;

/// Largest rate of the clip's ankle → foot-end pitch in a flat stance frame \[rad/s\] (30°/s): a
/// flat foot holds its pitch, a heel rising off the floor (ankle still low and slow, the foot's
/// end still) turns it, and those frames would bias the calibration toe-down.
pub const SOLE_STANCE_PITCH_RATE: f64 = 0.52;

/// Fewest flat stance frames per foot for a calibration, and their least duration \[s\].
pub const SOLE_STANCE_FRAMES: usize = 3;
/// See [`SOLE_STANCE_FRAMES`].
pub const SOLE_STANCE_DURATION: f64 = 0.05;

/// Largest sole pitch the calibration applies \[rad\] (35°): a larger one means the foot never
/// stood flat in the clip (a dancer on her toes), and the clip's line is kept.
pub const MAX_SOLE_PITCH: f64 = 0.61;

/// One frame of a foot in the clip (ground axes, metres).
#[derive(Debug, Clone, Copy)]
struct FootSample {
    /// The ankle joint's position (glitches bridged).
    ankle: Vector3<f64>,
    /// The foot end's position (glitches bridged).
    end: Vector3<f64>,
    /// Ankle to foot end as the clip has it (a glitch of the root's translation leaves it).
    line: Vector3<f64>,
    /// Ankle to the toe tip (the toe joint's End Site), if the rig has one.
    tip: Option<Vector3<f64>>,
}

/// Each foot's ankle and end through the clip.
pub(super) struct FootTracks {
    /// Per side, per frame (empty when the rig has no foot end on that side).
    sides: [Vec<FootSample>; 2],
    /// Seconds per frame.
    frame_time: f64,
}

impl FootTracks {
    /// Starts empty tracks for a clip of `frame_time` seconds per frame.
    pub(super) fn new(frame_time: f64) -> Self {
        Self { sides: [Vec::new(), Vec::new()], frame_time }
    }

    /// Appends frame `c`.
    pub(super) fn push(&mut self, rig: &RigJoints, c: &Converted) {
        for side in 0..2 {
            let ankle = rig.legs[side][2];
            if let Some((_, _, end)) = rig.foot_end(c, side) {
                let a = c.positions[ankle];
                let tip = match rig.toe[side] {
                    Foot::Toe(t) => c.end_sites[t].map(|p| p - a),
                    Foot::AnkleEndSite => None,
                };
                self.sides[side].push(FootSample { ankle: a, end, line: end - a, tip });
            }
        }
    }

    /// Bridges glitch frames (a foot's ankle or end jumping faster than
    /// [`GLITCH_SPEED`] from the last good frame, as the fit does) by linear interpolation
    /// between the good frames around them, so that a glitch neither counts as a stance nor
    /// hides its neighbours' stance.
    pub(super) fn bridge_glitches(&mut self) {
        let dt = self.frame_time;
        for track in &mut self.sides {
            let mut glitches = Vec::new();
            let mut last: Option<usize> = None;
            for f in 0..track.len() {
                if let Some(g) = last {
                    #[allow(clippy::cast_precision_loss)]
                    let t = (f - g) as f64 * dt;
                    let jump = (track[f].ankle - track[g].ankle).norm().max((track[f].end - track[g].end).norm()) / t;
                    if jump > GLITCH_SPEED {
                        glitches.push(f);
                        continue;
                    }
                }
                last = Some(f);
            }
            // Positions only: the frame's own ankle → end line stays (a glitch of the root's
            // translation leaves it).
            bridge(track, &glitches, |sample, before, after, w| {
                sample.ankle = before.ankle.lerp(&after.ankle, w);
                sample.end = before.end.lerp(&after.end, w);
            });
        }
    }

    /// The frames in which foot `side` stands flat: the ankle and the foot end within
    /// [`SOLE_STANCE_HEIGHT`] of their lowest (5th percentile), both slower than
    /// [`SOLE_STANCE_SPEED`], the foot's pitch turning slower than [`SOLE_STANCE_PITCH_RATE`]
    /// (a foot pivoting on its heel, toe up, keeps its ankle low and slow: the CMU side kick's
    /// standing foot).
    fn stance(&self, side: usize) -> Vec<usize> {
        let track = &self.sides[side];
        if track.len() < 3 {
            return Vec::new();
        }
        let low = |height: &dyn Fn(&FootSample) -> f64| {
            let mut h: Vec<f64> = track.iter().map(height).collect();
            h.sort_by(f64::total_cmp);
            percentile(&h, 0.05)
        };
        let (low_ankle, low_end) = (low(&|s| s.ankle.y), low(&|s| s.end.y));
        let speed = |a: &Vector3<f64>, b: &Vector3<f64>| (b - a).norm() / (2.0 * self.frame_time);
        (1..track.len() - 1)
            .filter(|&f| {
                let (before, after) = (&track[f - 1], &track[f + 1]);
                track[f].ankle.y - low_ankle < SOLE_STANCE_HEIGHT
                    && track[f].end.y - low_end < SOLE_STANCE_HEIGHT
                    && speed(&before.ankle, &after.ankle) < SOLE_STANCE_SPEED
                    && speed(&before.end, &after.end) < SOLE_STANCE_SPEED
                    && (pitch(&after.line) - pitch(&before.line)).abs() / (2.0 * self.frame_time)
                        < SOLE_STANCE_PITCH_RATE
            })
            .collect()
    }

    /// Foot `side` in its flat stance: the toe joint and toe tip in the foot's flat frame
    /// (per component, the median over the flat frames), and the number of those frames;
    /// `None` with fewer than [`SOLE_STANCE_FRAMES`] (or [`SOLE_STANCE_DURATION`]) of them.
    pub(super) fn flat_foot(&self, side: usize) -> Option<(FlatFoot, usize)> {
        let stance = self.stance(side);
        #[allow(clippy::cast_precision_loss)]
        let seconds = stance.len() as f64 * self.frame_time;
        if stance.len() < SOLE_STANCE_FRAMES || seconds < SOLE_STANCE_DURATION {
            return None;
        }
        let track = &self.sides[side];
        let in_flat = |f: usize, p: &Vector3<f64>| flat_frame(&track[f].line).map(|m| m.transpose() * p);
        let median = |point: &dyn Fn(usize) -> Option<Vector3<f64>>| -> Option<Vector3<f64>> {
            let local: Vec<Vector3<f64>> = stance.iter().filter_map(|&f| point(f)).collect();
            if local.len() < stance.len() {
                return None;
            }
            let mut out = Vector3::zeros();
            for k in 0..3 {
                let mut v: Vec<f64> = local.iter().map(|p| p[k]).collect();
                v.sort_by(f64::total_cmp);
                out[k] = v[v.len() / 2];
            }
            Some(out)
        };
        let toe = median(&|f| in_flat(f, &track[f].line))?;
        let tip = median(&|f| track[f].tip.and_then(|t| in_flat(f, &t)));
        Some((FlatFoot { toe, tip }, stance.len()))
    }
}

/// A clip's foot in its flat stance: the toe joint and the toe tip from the ankle, in the
/// foot's flat frame (x forward along the ground toward the toe joint, y up, z right) \[m\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FlatFoot {
    /// The toe joint.
    pub(super) toe: Vector3<f64>,
    /// The toe tip, if the rig has one.
    pub(super) tip: Option<Vector3<f64>>,
}

impl FlatFoot {
    /// The ankle → toe joint pitch above the ground \[rad\] (negative: the toe joint lower).
    pub(super) fn pitch(&self) -> f64 {
        pitch(&self.toe)
    }

    /// The flat foot the model's own points make (the MTP joint, and the toe tip `tip` metres
    /// ahead of it along the toes), turned about the ankle by `angle` toe down: a sole pitch
    /// given instead of measured.
    pub(super) fn of_model(foot: &ModelFoot, tip: Option<f64>, angle: f64) -> Self {
        let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), -angle);
        let local = |p: Vector3<f64>| turn * (foot.flat.transpose() * (p - foot.ankle));
        let tip = tip.map(|l| local(foot.toes_origin + foot.toes_rotation * Vector3::new(l, 0.0, 0.0)));
        Self { toe: local(foot.toes_origin), tip }
    }
}

/// The foot's flat frame for an ankle → toe line (columns: forward along the ground, up,
/// right), `None` for a vertical line.
fn flat_frame(line: &Vector3<f64>) -> Option<Matrix3<f64>> {
    let forward = Vector3::new(line.x, 0.0, line.z).try_normalize(1e-9)?;
    let up = Vector3::y();
    Some(Matrix3::from_columns(&[forward, up, forward.cross(&up)]))
}

/// The model's foot in its default pose, its sole taken as the ground.
pub(super) struct ModelFoot {
    /// The ankle (talus origin) \[m, ground\].
    pub(super) ankle: Vector3<f64>,
    /// The foot's flat frame: forward toward the MTP joint along the sole, up from the sole
    /// (the calcaneus frame's y: gait2392's contact points lie 1 cm below its x–z plane), right.
    pub(super) flat: Matrix3<f64>,
    /// The toes' origin (the MTP joint) and rotation.
    pub(super) toes_origin: Vector3<f64>,
    /// See `toes_origin`.
    pub(super) toes_rotation: Matrix3<f64>,
}

impl ModelFoot {
    /// The model's foot on `side` (0 right) in `kin` (forward kinematics of the default pose),
    /// `None` without gait2392's foot bodies.
    pub(super) fn new(model: &Model, kin: &sinew_model::Data, side: usize) -> Option<Self> {
        let calcn = model.body_id(if side == 0 { "calcn_r" } else { "calcn_l" })?;
        let talus = model.body_id(LEG_BODIES[side][2])?;
        let toes = model.body_id(LEG_BODIES[side][3])?;
        let pose = |b: sinew_model::BodyId| {
            let t = &kin.world_from_body[b.index()];
            (t.translation.vector, *t.rotation.matrix())
        };
        let ankle = pose(talus).0;
        let (toes_origin, toes_rotation) = pose(toes);
        let up = pose(calcn).1 * Vector3::y();
        let line = toes_origin - ankle;
        let forward = (line - up * up.dot(&line)).try_normalize(1e-9)?;
        let flat = Matrix3::from_columns(&[forward, up, forward.cross(&up)]);
        Some(Self { ankle, flat, toes_origin, toes_rotation })
    }

    /// The ankle → MTP pitch over the sole \[rad\]: the pitch the clip's ankle → toe line has
    /// in a flat stance when the rig's toe joint sits where the model's MTP does.
    pub(super) fn pitch(&self) -> f64 {
        pitch(&(self.flat.transpose() * (self.toes_origin - self.ankle)))
    }

    /// A point of a flat clip foot (`local`, from the ankle in the flat frame) on the model's
    /// flat foot \[m, ground, default pose\].
    pub(super) fn place(&self, local: &Vector3<f64>) -> Vector3<f64> {
        self.ankle + self.flat * local
    }
}

/// The pitch of `v` above the x–z plane \[rad\].
fn pitch(v: &Vector3<f64>) -> f64 {
    v.y.atan2(v.x.hypot(v.z))
}
