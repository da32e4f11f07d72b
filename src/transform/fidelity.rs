//! How far a result stays from the capture it came from: heading, hips and knees, coordinate
//! ranges, the height of the centre of mass's excursion and the trunk's swing (issue 13's
//! targets for a base transform).
//!
//! Both motions are sampled at **equal phase** `σ = k/N` (`t = σ T` on each motion's own
//! duration `T`), since a result may be shorter or longer than the capture; every time this
//! module reports is on the capture's clock, `σ T_capture` \[s\]. Coordinates are matched by
//! name, so the result may be on another model with the same coordinate names (a scaled one).
//!
//! Frames: ground with `up = −gravity/|gravity|` of each model (`+y` for gait2392 and OpenSim
//! models); the pelvis's forward axis is its body frame's `+x` and the trunk's long axis the
//! torso body's `+y` (OpenSim's conventions: x forward, y up, z to the right).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use sinew_model::spec::MotionType;
use sinew_model::{BodyId, Model};
use sinew_solver::motion::Motion;

/// Samples per second of the capture's duration (at least [`MIN_SAMPLES`] intervals).
pub const SAMPLE_RATE: f64 = 100.0;
/// Fewest sampling intervals over a motion.
pub const MIN_SAMPLES: usize = 20;
/// Largest number of sampling intervals (a 2000 s capture at [`SAMPLE_RATE`]).
pub const MAX_SAMPLES: usize = 200_000;

/// The hip and knee coordinates compared (gait2392 and OpenSim lower-limb names).
pub const HIPS_AND_KNEES: [&str; 8] = [
    "hip_flexion_r",
    "hip_flexion_l",
    "hip_adduction_r",
    "hip_adduction_l",
    "hip_rotation_r",
    "hip_rotation_l",
    "knee_angle_r",
    "knee_angle_l",
];

/// The largest change of one coordinate, result minus capture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoordinateChange {
    /// The coordinate's name.
    pub coordinate: String,
    /// `max |q_result − q_capture|` over the samples \[deg\].
    pub max_abs_deg: f64,
    /// When (capture's clock) \[s\].
    pub at_s: f64,
}

/// A coordinate outside its model range at some sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RangeExcess {
    /// The coordinate's name.
    pub coordinate: String,
    /// The largest distance outside `[min, max]` \[deg for rotational, m for translational\].
    pub excess: f64,
    /// Whether the coordinate is translational (then `excess` is in m).
    pub translational: bool,
    /// When (capture's clock) \[s\].
    pub at_s: f64,
}

/// A result compared with its capture (see the module docs for the sampling and frames).
/// "Change" figures are result minus capture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fidelity {
    /// Sampling intervals (`N + 1` samples at phases `k/N`).
    pub samples: usize,
    /// The capture's duration \[s\].
    pub capture_duration_s: f64,
    /// The result's duration \[s\].
    pub result_duration_s: f64,
    /// Largest heading difference `|h_result − h_capture|`, wrapped to (−180°, 180°] before the
    /// absolute value \[deg\]. Heading: the pelvis's forward axis projected onto the ground
    /// plane (from forward kinematics), measured about `up`.
    pub heading_max_deg: f64,
    /// When the heading differs most (capture's clock) \[s\].
    pub heading_at_s: f64,
    /// The capture's turn: its unwrapped heading's highest minus lowest value \[deg\].
    pub capture_turn_deg: f64,
    /// The capture's pelvis travel in the ground plane, last sample minus first \[m\].
    pub capture_travel_m: f64,
    /// Every hip and knee coordinate of [`HIPS_AND_KNEES`] that both models have.
    pub hips_knees: Vec<CoordinateChange>,
    /// The largest of `hips_knees` \[deg\] (0 when none).
    pub hips_knees_max_deg: f64,
    /// Which coordinate that is (empty when none).
    pub hips_knees_worst: String,
    /// When (capture's clock) \[s\].
    pub hips_knees_at_s: f64,
    /// The result's coordinates outside the result model's ranges (root coordinates excluded),
    /// worst first.
    pub out_of_range: Vec<RangeExcess>,
    /// The same for the capture on its model (a capture already out of range is not the
    /// result's fault).
    pub capture_out_of_range: Vec<RangeExcess>,
    /// The capture's centre-of-mass height excursion, highest minus lowest along `up` \[m\].
    pub capture_height_range_m: f64,
    /// The result's \[m\].
    pub result_height_range_m: f64,
    /// `result_height_range_m − capture_height_range_m` \[m\]: "the jump as high" when near 0.
    pub peak_height_change_m: f64,
    /// The capture's trunk swing: range (max − min) of the torso's sagittal inclination over
    /// the motion, unwrapped sample to sample \[deg\]. Inclination: the angle of the torso
    /// body's `+y` axis from `up` toward the pelvis's heading, `atan2(y·h, y·up)` with `h` the
    /// heading's unit vector in the ground plane (forward positive; it follows a turning body).
    pub capture_trunk_swing_deg: f64,
    /// The result's \[deg\].
    pub result_trunk_swing_deg: f64,
    /// `result_trunk_swing_deg − capture_trunk_swing_deg` \[deg\].
    pub trunk_swing_change_deg: f64,
}

/// Why two motions could not be compared.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum FidelityError {
    /// A model lacks a body the figures need (`pelvis`, or the root body, and `torso`).
    #[error("model `{model}` has no body `{body}`")]
    MissingBody {
        /// The model's name.
        model: String,
        /// The body.
        body: &'static str,
    },
    /// A motion with another number of coordinates than its model.
    #[error("the {which} motion has {found} coordinates, its model {expected}")]
    Coordinates {
        /// "capture" or "result".
        which: &'static str,
        /// The motion's.
        found: usize,
        /// The model's.
        expected: usize,
    },
    /// A duration that is not finite and positive \[s\].
    #[error("the {which} motion's duration {duration} s is not finite and positive")]
    Duration {
        /// "capture" or "result".
        which: &'static str,
        /// The duration \[s\].
        duration: f64,
    },
}

/// One motion sampled at the phases `k/N`: coordinates and the figures from kinematics.
struct Samples {
    q: Vec<Vec<f64>>,
    /// Heading about `up` \[rad\], in (−π, π].
    heading: Vec<f64>,
    /// Pelvis position projected onto the ground plane \[m\].
    ground_position: Vec<Vector3<f64>>,
    /// Centre-of-mass height along `up` \[m\].
    com_height: Vec<f64>,
    /// Trunk inclination toward the heading \[rad\].
    trunk: Vec<f64>,
}

fn sample(model: &Model, motion: &Motion, n: usize, which: &'static str) -> Result<Samples, FidelityError> {
    if motion.n_coordinates() != model.nq() {
        return Err(FidelityError::Coordinates { which, found: motion.n_coordinates(), expected: model.nq() });
    }
    if !(motion.duration.is_finite() && motion.duration > 0.0) {
        return Err(FidelityError::Duration { which, duration: motion.duration });
    }
    let missing = |body| FidelityError::MissingBody { model: model.name().to_owned(), body };
    // The pelvis by name, else the root body (joint 0 moves body 1).
    let pelvis = model.body_id("pelvis").map(BodyId::index).or_else(|| (model.bodies().len() > 1).then_some(1));
    let pelvis = pelvis.ok_or_else(|| missing("pelvis"))?;
    let torso = model.body_id("torso").ok_or_else(|| missing("torso"))?.index();
    let g = model.gravity.norm();
    let up = if g > 0.0 { -model.gravity / g } else { Vector3::y() };
    // A ground-plane basis (e1, e2) with e1 × e2 = up; headings are measured about `up` from
    // e1: for up = +y, e1 = +x and e2 = −z (a turn to the left is positive).
    let e1 = {
        let x = Vector3::x() - up * up.x;
        if x.norm() > 1e-6 { x.normalize() } else { (Vector3::z() - up * up.z).normalize() }
    };
    let e2 = up.cross(&e1);
    let total_mass = model.total_mass();
    let nq = model.nq();
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let mut kin = sinew_model::Data::new(model);
    let mut s = Samples {
        q: Vec::with_capacity(n + 1),
        heading: Vec::with_capacity(n + 1),
        ground_position: Vec::with_capacity(n + 1),
        com_height: Vec::with_capacity(n + 1),
        trunk: Vec::with_capacity(n + 1),
    };
    for k in 0..=n {
        #[allow(clippy::cast_precision_loss)]
        let t = motion.duration * k as f64 / n as f64;
        motion.eval(t, &mut q, &mut v, &mut a);
        sinew_model::forward_kinematics(model, &mut kin, &q);
        let pose = &kin.world_from_body[pelvis];
        let forward = pose.rotation * Vector3::x();
        let flat = forward - up * up.dot(&forward);
        s.heading.push(flat.dot(&e2).atan2(flat.dot(&e1)));
        let p = pose.translation.vector;
        s.ground_position.push(p - up * up.dot(&p));
        let mut com = Vector3::zeros();
        for (b, body) in model.bodies().iter().enumerate() {
            let w = &kin.world_from_body[b];
            com += (w.rotation * body.mass_center + w.translation.vector) * body.mass;
        }
        s.com_height.push(if total_mass > 0.0 { up.dot(&com) / total_mass } else { up.dot(&p) });
        let long = kin.world_from_body[torso].rotation * Vector3::y();
        let fwd = if flat.norm() > 1e-9 { flat.normalize() } else { e1 };
        s.trunk.push(long.dot(&fwd).atan2(long.dot(&up)));
        s.q.push(q.clone());
    }
    Ok(s)
}

/// `x` wrapped to (−π, π].
fn wrap(x: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let y = (x + pi).rem_euclid(2.0 * pi) - pi;
    if y <= -pi { y + 2.0 * pi } else { y }
}

/// Angles \[rad\] unwrapped sample to sample (no step larger than π).
fn unwrap(x: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(x.len());
    for (k, &a) in x.iter().enumerate() {
        out.push(if k == 0 { a } else { out[k - 1] + wrap(a - x[k - 1]) });
    }
    out
}

fn range(x: &[f64]) -> f64 {
    let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if x.is_empty() { 0.0 } else { hi - lo }
}

/// Every non-root coordinate of `model` outside its range at some sample, worst first
/// (rotational excesses in degrees, translational in metres).
fn out_of_range(model: &Model, q: &[Vec<f64>], time: impl Fn(usize) -> f64) -> Vec<RangeExcess> {
    let mut out = Vec::new();
    for (c, coord) in model.coordinates().iter().enumerate() {
        if model.is_root_coordinate(c) {
            continue;
        }
        let translational = coord.motion_type == MotionType::Translational;
        let unit = if translational { 1.0 } else { 180.0 / std::f64::consts::PI };
        let [lo, hi] = coord.range;
        let (mut worst, mut at) = (0.0, 0);
        for (k, qk) in q.iter().enumerate() {
            let e = (lo - qk[c]).max(qk[c] - hi);
            if e > worst {
                (worst, at) = (e, k);
            }
        }
        if worst > 0.0 {
            out.push(RangeExcess {
                coordinate: coord.name.clone(),
                excess: worst * unit,
                translational,
                at_s: time(at),
            });
        }
    }
    out.sort_by(|a, b| b.excess.total_cmp(&a.excess));
    out
}

/// Compares `result` (coordinates of `result_model`) with `capture` (of `capture_model`) at
/// equal phase: heading, hips and knees, ranges, centre-of-mass height excursion and trunk
/// swing (see [`Fidelity`] and the module docs). Sampled at [`SAMPLE_RATE`] over the capture's
/// duration (at least [`MIN_SAMPLES`], at most [`MAX_SAMPLES`] intervals).
///
/// ```
/// use sinew::transform::fidelity::fidelity;
/// let base = sinew::gait2392();
/// let walk = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
/// let model = walk.spec.compile().unwrap();
/// let f = fidelity(&model, &walk.motion, &model, &walk.motion).unwrap();
/// assert!(f.heading_max_deg < 1e-9 && f.hips_knees_max_deg < 1e-9); // degrees
/// ```
///
/// # Errors
/// A model without a pelvis (or root body) or `torso` body; a motion whose coordinates do not
/// match its model; a duration that is not finite and positive.
pub fn fidelity(
    capture_model: &Model,
    capture: &Motion,
    result_model: &Model,
    result: &Motion,
) -> Result<Fidelity, FidelityError> {
    if !(capture.duration.is_finite() && capture.duration > 0.0) {
        return Err(FidelityError::Duration { which: "capture", duration: capture.duration });
    }
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = ((capture.duration * SAMPLE_RATE).round() as usize).clamp(MIN_SAMPLES, MAX_SAMPLES);
    let cap = sample(capture_model, capture, n, "capture")?;
    let res = sample(result_model, result, n, "result")?;
    #[allow(clippy::cast_precision_loss)]
    let time = |k: usize| capture.duration * k as f64 / n as f64;
    let deg = 180.0 / std::f64::consts::PI;

    let (mut heading_max, mut heading_at) = (0.0, 0);
    for k in 0..=n {
        let d = wrap(res.heading[k] - cap.heading[k]).abs();
        if d > heading_max {
            (heading_max, heading_at) = (d, k);
        }
    }

    let mut hips_knees = Vec::new();
    for name in HIPS_AND_KNEES {
        let (Some(cc), Some(rc)) = (capture_model.coordinate_id(name), result_model.coordinate_id(name)) else {
            continue;
        };
        let (cc, rc) = (cc.index(), rc.index());
        let (mut worst, mut at) = (0.0, 0);
        for k in 0..=n {
            let d = (res.q[k][rc] - cap.q[k][cc]).abs();
            if d > worst {
                (worst, at) = (d, k);
            }
        }
        hips_knees.push(CoordinateChange { coordinate: name.to_string(), max_abs_deg: worst * deg, at_s: time(at) });
    }
    let worst = hips_knees.iter().max_by(|a, b| a.max_abs_deg.total_cmp(&b.max_abs_deg));
    let (hips_knees_max_deg, hips_knees_worst, hips_knees_at_s) =
        worst.map_or((0.0, String::new(), 0.0), |w| (w.max_abs_deg, w.coordinate.clone(), w.at_s));

    let (capture_height, result_height) = (range(&cap.com_height), range(&res.com_height));
    let (capture_swing, result_swing) = (range(&unwrap(&cap.trunk)) * deg, range(&unwrap(&res.trunk)) * deg);
    Ok(Fidelity {
        samples: n,
        capture_duration_s: capture.duration,
        result_duration_s: result.duration,
        heading_max_deg: heading_max * deg,
        heading_at_s: time(heading_at),
        capture_turn_deg: range(&unwrap(&cap.heading)) * deg,
        capture_travel_m: (cap.ground_position[n] - cap.ground_position[0]).norm(),
        hips_knees,
        hips_knees_max_deg,
        hips_knees_worst,
        hips_knees_at_s,
        out_of_range: out_of_range(result_model, &res.q, time),
        capture_out_of_range: out_of_range(capture_model, &cap.q, time),
        capture_height_range_m: capture_height,
        result_height_range_m: result_height,
        peak_height_change_m: result_height - capture_height,
        capture_trunk_swing_deg: capture_swing,
        result_trunk_swing_deg: result_swing,
        trunk_swing_change_deg: result_swing - capture_swing,
    })
}

impl Fidelity {
    /// The worst range excess of the result, if any: `(coordinate, excess, at_s)` (excess in
    /// deg, or m for a translational coordinate).
    #[must_use]
    pub fn worst_out_of_range(&self) -> Option<(&str, f64, f64)> {
        self.out_of_range.first().map(|e| (e.coordinate.as_str(), e.excess, e.at_s))
    }
}

impl std::fmt::Display for Fidelity {
    /// One line: heading, hips and knees, ranges, height, trunk swing.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "heading {:.1}° at {:.2} s; hips/knees {:.1}° ({} at {:.2} s); ",
            self.heading_max_deg,
            self.heading_at_s,
            self.hips_knees_max_deg,
            self.hips_knees_worst,
            self.hips_knees_at_s
        )?;
        match self.worst_out_of_range() {
            Some((c, e, t)) => write!(f, "out of range: {} ({c} by {e:.2} at {t:.2} s); ", self.out_of_range.len())?,
            None => write!(f, "all in range; ")?,
        }
        write!(
            f,
            "CoM height range {:.3} m vs {:.3} m (Δ {:+.3} m); trunk swing {:.1}° vs {:.1}° (Δ {:+.1}°)",
            self.result_height_range_m,
            self.capture_height_range_m,
            self.peak_height_change_m,
            self.result_trunk_swing_deg,
            self.capture_trunk_swing_deg,
            self.trunk_swing_change_deg
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walk() -> (Model, Motion) {
        let base = crate::gait2392();
        let walk = crate::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
        let motion = crate::input::crop(&walk.motion, 0.0, 1.6).unwrap();
        (walk.spec.compile().unwrap(), motion)
    }

    fn column(model: &Model, name: &str) -> usize {
        model.coordinate_id(name).unwrap().index()
    }

    #[test]
    fn a_motion_compared_with_itself_gives_zeros() {
        let (model, m) = walk();
        let f = fidelity(&model, &m, &model, &m).unwrap();
        assert_eq!(f.samples, 160);
        assert_eq!(f.heading_max_deg, 0.0);
        assert_eq!(f.hips_knees.len(), 8);
        assert!(f.hips_knees.iter().all(|c| c.max_abs_deg == 0.0));
        assert_eq!(f.hips_knees_max_deg, 0.0);
        assert_eq!(f.peak_height_change_m, 0.0);
        assert_eq!(f.trunk_swing_change_deg, 0.0);
        assert_eq!(f.out_of_range, f.capture_out_of_range);
        // The walk goes forward along +x with its trunk swinging a few degrees.
        assert!((0.5..3.0).contains(&f.capture_travel_m), "{}", f.capture_travel_m);
        assert!(f.capture_trunk_swing_deg > 0.5 && f.capture_trunk_swing_deg < 30.0, "{f}");
        assert!(f.capture_height_range_m > 0.005 && f.capture_height_range_m < 0.2, "{f}");
        // Equal phase: the same motion 20 % slower compares as itself.
        let mut slow = m.clone();
        slow.duration *= 1.2;
        let g = fidelity(&model, &m, &model, &slow).unwrap();
        assert!(g.heading_max_deg < 1e-9 && g.hips_knees_max_deg < 1e-9, "{g}");
        assert!((g.result_duration_s - 1.2 * g.capture_duration_s).abs() < 1e-12);
        let json = serde_json::to_string(&g).unwrap();
        let back: Fidelity = serde_json::from_str(&json).unwrap();
        assert_eq!((back.samples, back.hips_knees.len()), (g.samples, g.hips_knees.len()));
        assert!((back.capture_trunk_swing_deg - g.capture_trunk_swing_deg).abs() < 1e-9);
    }

    #[test]
    fn a_heading_offset_of_20_degrees_is_measured_as_20() {
        let (model, mut m) = walk();
        // Level pelvis (no tilt or list), so that pelvis_rotation is the heading itself.
        for name in ["pelvis_tilt", "pelvis_list"] {
            m.control.column_mut(column(&model, name)).fill(0.0);
        }
        let mut turned = m.clone();
        turned.control.column_mut(column(&model, "pelvis_rotation")).add_scalar_mut(20f64.to_radians());
        let f = fidelity(&model, &m, &model, &turned).unwrap();
        assert!((f.heading_max_deg - 20.0).abs() < 1e-9, "{f}");
        // Across ±180°: a result turned by 350° is 10° off, not 350°.
        let mut around = m.clone();
        around.control.column_mut(column(&model, "pelvis_rotation")).add_scalar_mut(350f64.to_radians());
        let g = fidelity(&model, &m, &model, &around).unwrap();
        assert!((g.heading_max_deg - 10.0).abs() < 1e-9, "{g}");
        // The heading is no joint: neither comparison changes the hips or knees.
        assert!(f.hips_knees_max_deg < 1e-12 && g.hips_knees_max_deg < 1e-12);
    }

    #[test]
    fn a_knee_offset_is_measured_as_that_offset() {
        let (model, m) = walk();
        let mut bent = m.clone();
        bent.control.column_mut(column(&model, "knee_angle_r")).add_scalar_mut(-12f64.to_radians());
        let f = fidelity(&model, &m, &model, &bent).unwrap();
        assert!((f.hips_knees_max_deg - 12.0).abs() < 1e-9, "{f}");
        assert_eq!(f.hips_knees_worst, "knee_angle_r");
        let left = f.hips_knees.iter().find(|c| c.coordinate == "knee_angle_l").unwrap();
        assert!(left.max_abs_deg < 1e-12);
        assert!(f.heading_max_deg < 1e-12);
        // Far beyond the knee's range [−120°, 10°]: reported with its excess.
        let mut over = m.clone();
        over.control.column_mut(column(&model, "knee_angle_r")).add_scalar_mut(-150f64.to_radians());
        let g = fidelity(&model, &m, &model, &over).unwrap();
        let e = g.out_of_range.iter().find(|e| e.coordinate == "knee_angle_r").expect("knee out of range");
        assert!(e.excess > 20.0 && !e.translational, "{g}");
        assert!(g.capture_out_of_range.iter().all(|e| e.coordinate != "knee_angle_r"));
    }
}
