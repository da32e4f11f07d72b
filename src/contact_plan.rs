//! Contact that fits the motion: which contact points may push at each frame (the contact
//! plan), the treadmill belt they stand on, and a check that the plan gives the body the
//! support its motion needs.
//!
//! One detection serves static optimization ([`crate::static_opt`]), the spacetime problem
//! and the program's `so` and `transform` commands, all under the same [`ContactSettings`]:
//!
//! 1. **Belt.** [`Treadmill::Off`] keeps the belt of the thresholds (zero: over ground);
//!    [`Treadmill::Auto`] estimates it from the stance feet ([`estimate_belt`]);
//!    [`Treadmill::Speed`] puts it at a given speed against the direction the motion faces.
//! 2. **Touching.** A point touches when it is at most `max_height` above `y = 0` and moves at
//!    most `max_speed` relative to the belt ([`ContactThresholds::touches`]).
//! 3. **Into flight.** Where no other point touches, a touch extends over the frames beside
//!    it while its point stays low: first as long as it moves at most
//!    [`ContactSettings::hold_factor`] times the speed limit (hysteresis), then up to
//!    [`ContactSettings::reach`] further while the motion needs support (an upward force above
//!    [`MISSING_STANCE_FRACTION`] of body weight). A landing foot decelerates and a pushing
//!    foot rolls off its toes faster than the limit once the capture is filtered (a `.mot` is
//!    low-passed at 6 Hz), so without this a run would lose tens of milliseconds of each
//!    stance, its loading and push-off, to flight. Where another point touches (double
//!    support, a walk's heel strike) nothing is extended: the plan there is the thresholds'.
//! 4. **Cleanup** per point, so that the plan fits the motion: gaps shorter than
//!    [`ContactSettings::min_gap`] inside a touch are filled (a heel strike's speed spike, a
//!    point flickering at the height limit), then touches shorter than
//!    [`ContactSettings::min_touch`] are dropped (a swing foot skimming the floor). Defaults
//!    0.035 s each: runs of one or two frames at 60 Hz, up to three at 100 Hz. Runs that reach
//!    the first or last frame are kept whatever their length (a stance the window cuts).
//!    Frames where no point touches are flight (runs, jumps, hops); a foot planted for seconds
//!    (a kick's stance) stays planted throughout.
//! 5. **Forefoot** ([`ContactSettings::forefoot`], on by default): while a toe point touches,
//!    the metatarsal heads of its foot may push wherever they are low, however fast they move
//!    (a capture's foot often turns about the toe tip where a real one rolls over its
//!    metatarsal heads; see `roll_forefoot`).
//! 6. **Support check** ([`missing_stance`]): a stretch longer than
//!    [`MISSING_STANCE_MIN_DURATION`] in which no point may push, yet the inverse dynamics of
//!    the motion needs an upward force above [`MISSING_STANCE_FRACTION`] of body weight (a body
//!    in flight needs none: its centre of mass falls at `g`), is a warning naming the check, the
//!    span, the figure and the likely fix.
//!
//! Against the instrumented treadmill of the Hamner run (`tests/it/contacts.rs`) the plan puts
//! a foot down exactly when its plate is loaded in 98 % of foot-frames (the filtered touchdown
//! a frame late), and in the subject01 treadmill walk in 96 %.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use sinew_dynamics::contact::point_velocity;
use sinew_dynamics::{ContactThresholds, Data, Environment, rnea};
use sinew_model::{BodyId, Model};
use sinew_solver::motion::Motion;

use crate::states::MotionStates;

/// Largest belt speed \[m/s\] of [`Treadmill::Speed`] and of a belt in the thresholds (a
/// sprint is about 10 m/s).
pub const MAX_BELT_SPEED: f64 = 20.0;
/// Largest contact threshold (height \[m\] or speed \[m/s\]), as the spacetime options'.
pub const MAX_THRESHOLD: f64 = 1000.0;
/// Largest number of frames [`sample_times`] makes (less one).
const MAX_SAMPLE_FRAMES: f64 = 1e6;
/// Largest [`ContactSettings::hold_factor`].
pub const MAX_HOLD_FACTOR: f64 = 10.0;
/// Largest duration of [`ContactSettings::reach`], [`ContactSettings::min_touch`] and
/// [`ContactSettings::min_gap`] \[s\].
pub const MAX_CLEANUP: f64 = 1.0;
/// Slowest belt \[m/s\] that [`estimate_belt`] calls a treadmill (slow treadmill walking is
/// about 0.5 m/s; stance feet over ground move at a few cm/s).
pub const TREADMILL_MIN_SPEED: f64 = 0.3;
/// On a treadmill the pelvis moves at most this fraction of the belt speed over the clip
/// (it stays roughly in place while the belt carries the stance feet).
pub const TREADMILL_MAX_DRIFT: f64 = 0.5;
/// Shortest low stretch of a point \[s\] that [`estimate_belt`] reads as a stance.
pub const STANCE_MIN_DURATION: f64 = 0.06;
/// Height band above a low stretch's lowest point \[m\] whose frames [`estimate_belt`] reads the
/// stance's velocity from: the foot's support, without its approach and lift-off.
pub const STANCE_CORE_BAND: f64 = 0.01;
/// Largest spread of a low stretch's horizontal velocity \[m/s\] (median absolute deviation
/// about its median) for [`estimate_belt`] to read it as a stance carried at one velocity.
pub const STANCE_MAX_SPREAD: f64 = 0.3;
/// Least stance time \[s\] (summed over points) for [`estimate_belt`] to decide.
pub const STANCE_MIN_TIME: f64 = 0.1;
/// Upward force, as a fraction of body weight, that the motion must need in a stretch
/// without contact for [`missing_stance`] to warn.
pub const MISSING_STANCE_FRACTION: f64 = 0.3;
/// Shortest stretch \[s\] that [`missing_stance`] reports.
pub const MISSING_STANCE_MIN_DURATION: f64 = 0.05;

/// Which belt the feet stand on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Treadmill {
    /// The belt of [`ContactSettings::thresholds`] as it is (zero by default: over ground).
    #[default]
    Off,
    /// Estimated from the stance feet ([`estimate_belt`]); zero when the motion does not look
    /// like treadmill locomotion.
    Auto,
    /// A belt at `speed` \[m/s\] carrying the feet against `direction` (a ground direction,
    /// the way the subject moves relative to the belt; `None`: the way the motion faces, the
    /// root body's mean x axis on the ground). The belt velocity is `−speed · direction`.
    Speed {
        /// Belt speed \[m/s\], within [0, [`MAX_BELT_SPEED`]].
        speed: f64,
        /// The subject's direction of travel on the belt, in ground (its `y` is ignored).
        direction: Option<[f64; 3]>,
    },
}

impl std::str::FromStr for Treadmill {
    type Err = String;

    /// `off`, `auto`, `SPEED` or `SPEED,X:Y:Z` (m/s; the direction in ground, `y` ignored):
    /// the program's `--treadmill`.
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        match s.to_ascii_lowercase().as_str() {
            "off" | "none" => return Ok(Self::Off),
            "auto" => return Ok(Self::Auto),
            _ => {}
        }
        let (speed, direction) = match s.split_once(',') {
            Some((a, b)) => (a, Some(b)),
            None => (s, None),
        };
        let speed: f64 =
            speed.trim().parse().map_err(|e| format!("`{speed}`: {e} (expected auto, off, SPEED or SPEED,X:Y:Z)"))?;
        if !(speed.is_finite() && (0.0..=MAX_BELT_SPEED).contains(&speed)) {
            return Err(format!("treadmill speed must be within [0, {MAX_BELT_SPEED}] m/s, got {speed}"));
        }
        let direction = match direction {
            None => None,
            Some(d) => {
                let v: Vec<f64> = d
                    .split(':')
                    .map(|x| x.trim().parse::<f64>().map_err(|e| format!("`{x}`: {e}")))
                    .collect::<Result<_, _>>()?;
                let [x, y, z] = v.as_slice() else {
                    return Err(format!("treadmill direction must be X:Y:Z, got `{d}`"));
                };
                if !v.iter().all(|c| c.is_finite()) || x.hypot(*z) < 1e-9 {
                    return Err(format!("treadmill direction must be finite and not vertical, got `{d}`"));
                }
                Some([*x, *y, *z])
            }
        };
        Ok(Self::Speed { speed, direction })
    }
}

/// How contact is detected over a motion. Every field has a default (serde too).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSettings {
    /// Height and speed limits and the belt (replaced as [`ContactSettings::treadmill`] says).
    pub thresholds: ContactThresholds,
    /// Which belt the feet stand on. Default [`Treadmill::Off`].
    pub treadmill: Treadmill,
    /// Hysteresis on the speed test, within [1, [`MAX_HOLD_FACTOR`]]: where no other point
    /// touches, a touch lasts as long as its point stays low and moves at most
    /// `hold_factor × max_speed` relative to the belt (a foot decelerating into stance or
    /// rolling off its toes, smoothed by the capture's filtering). Default 2; 1: none.
    pub hold_factor: f64,
    /// Reach \[s\], within [0, [`MAX_CLEANUP`]]: beyond the hysteresis, a touch extends up to
    /// this far into the frames beside it in which no other point touches yet the motion needs
    /// support (an upward force above [`MISSING_STANCE_FRACTION`] of body weight), while its
    /// point stays low: a landing's impact, smeared over tens of milliseconds by the capture's
    /// filtering, begins while the filtered foot still moves fast. Default 0.035 (two frames
    /// at 60 Hz).
    pub reach: f64,
    /// Touches shorter than this are dropped \[s\], within [0, [`MAX_CLEANUP`]]. Default 0.035.
    pub min_touch: f64,
    /// Gaps shorter than this inside a touch are filled \[s\], within [0, [`MAX_CLEANUP`]].
    /// Default 0.035.
    pub min_gap: f64,
    /// Gravity in ground for the support check \[m/s²\] (`None`: the model's).
    pub gravity: Option<[f64; 3]>,
    /// The forefoot rolls (step 5 of the module): while a foot's toe point touches, the
    /// metatarsal-head points of the body its toes hang from may push wherever they are low,
    /// however fast they move. Default on.
    pub forefoot: bool,
}

impl Default for ContactSettings {
    fn default() -> Self {
        Self::new(ContactThresholds::default())
    }
}

impl From<ContactThresholds> for ContactSettings {
    fn from(thresholds: ContactThresholds) -> Self {
        Self::new(thresholds)
    }
}

/// A setting out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("contact setting {field} = {value}: expected {expected}")]
pub struct ContactSettingsError {
    /// Which setting.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What it must be.
    pub expected: &'static str,
}

impl ContactSettings {
    /// `thresholds` as they are (their belt), default cleanup, the model's gravity.
    #[must_use]
    pub fn new(thresholds: ContactThresholds) -> Self {
        Self {
            thresholds,
            treadmill: Treadmill::Off,
            hold_factor: 2.0,
            reach: 0.035,
            min_touch: 0.035,
            min_gap: 0.035,
            gravity: None,
            forefoot: true,
        }
    }

    /// Checks every setting's range (a NaN limit would silently plan no contact at all).
    ///
    /// # Errors
    /// The first setting out of range.
    pub fn validate(&self) -> Result<(), ContactSettingsError> {
        let t = &self.thresholds;
        let bad = |field, value, expected| Err(ContactSettingsError { field, value, expected });
        for (field, value) in [("max_height", t.max_height), ("max_speed", t.max_speed)] {
            if !(value.is_finite() && (0.0..=MAX_THRESHOLD).contains(&value)) {
                return bad(field, value, "a finite threshold within [0, 1000] (m or m/s)");
            }
        }
        let belt = Vector3::from(t.belt);
        if !(belt.iter().all(|b| b.is_finite()) && belt.norm() <= MAX_BELT_SPEED) {
            return bad("belt", belt.norm(), "a finite belt velocity of at most 20 m/s");
        }
        if !(self.hold_factor.is_finite() && (1.0..=MAX_HOLD_FACTOR).contains(&self.hold_factor)) {
            return bad("hold_factor", self.hold_factor, "a factor within [1, 10]");
        }
        for (field, value) in [("reach", self.reach), ("min_touch", self.min_touch), ("min_gap", self.min_gap)] {
            if !(value.is_finite() && (0.0..=MAX_CLEANUP).contains(&value)) {
                return bad(field, value, "a duration within [0, 1] s");
            }
        }
        if let Treadmill::Speed { speed, direction } = self.treadmill {
            if !(speed.is_finite() && (0.0..=MAX_BELT_SPEED).contains(&speed)) {
                return bad("treadmill speed", speed, "a speed within [0, 20] m/s");
            }
            if let Some(d) = direction
                && !(d.iter().all(|c| c.is_finite()) && d[0].hypot(d[2]) > 1e-9)
            {
                return bad("treadmill direction", d[0].hypot(d[2]), "a finite, non-vertical direction");
            }
        }
        if let Some(g) = self.gravity
            && !g.iter().all(|c| c.is_finite())
        {
            return bad("gravity", Vector3::from(g).norm(), "finite gravity");
        }
        Ok(())
    }
}

/// The belt velocity read from the stance feet ([`estimate_belt`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BeltEstimate {
    /// The stance feet's horizontal velocity in ground \[m/s\] (`y` = 0): the median over the
    /// low, steady stretches, weighted by their duration. Near zero over ground.
    pub velocity: [f64; 3],
    /// Whether the motion looks like treadmill locomotion: stance feet carried at least
    /// [`TREADMILL_MIN_SPEED`] while the pelvis moves less than [`TREADMILL_MAX_DRIFT`] of it.
    pub treadmill: bool,
    /// The root body's mean horizontal velocity over the motion \[m/s\] (end minus start over
    /// the duration): the travel over ground, near zero on a treadmill.
    pub body_velocity: [f64; 3],
    /// The way the motion faces: the root body's mean x axis on the ground (unit; OpenSim's
    /// pelvis x is anterior).
    pub facing: [f64; 3],
    /// Summed duration of the stretches used \[s\].
    pub stance_time: f64,
    /// Number of stretches used.
    pub stretches: usize,
    /// Spread of the stretches' velocities about the estimate (duration-weighted median
    /// distance) \[m/s\].
    pub spread: f64,
}

impl BeltEstimate {
    /// The belt to use: the estimate on a treadmill, zero otherwise \[m/s\].
    #[must_use]
    pub fn belt(&self) -> [f64; 3] {
        if self.treadmill { self.velocity } else { [0.0; 3] }
    }

    /// The estimate's horizontal speed \[m/s\].
    #[must_use]
    pub fn speed(&self) -> f64 {
        self.velocity[0].hypot(self.velocity[2])
    }

    /// One line for the user: what was found and from what.
    #[must_use]
    pub fn summary(&self) -> String {
        let body = self.body_velocity[0].hypot(self.body_velocity[2]);
        let v = self.velocity;
        if self.treadmill {
            format!(
                "treadmill: belt {:.2} m/s ({:.2}, 0, {:.2}) from {} stance stretches ({:.2} s, spread {:.2} m/s); the pelvis moves {body:.2} m/s over ground",
                self.speed(),
                v[0],
                v[2],
                self.stretches,
                self.stance_time,
                self.spread
            )
        } else {
            format!(
                "over ground: the stance feet move {:.2} m/s ({} stretches, {:.2} s), the pelvis {body:.2} m/s",
                self.speed(),
                self.stretches,
                self.stance_time
            )
        }
    }
}

/// A finding of the support check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactWarning {
    /// The check's name (`missing_stance`).
    pub check: &'static str,
    /// Start of the span \[s, motion time\].
    pub t0: f64,
    /// End of the span \[s\].
    pub t1: f64,
    /// The figure: the largest upward force the motion needs in the span, as a fraction of
    /// body weight.
    pub figure: f64,
    /// What was found and the likely fix.
    pub message: String,
}

impl std::fmt::Display for ContactWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {:.3}–{:.3} s: {}", self.check, self.t0, self.t1, self.message)
    }
}

/// The contact plan of a motion.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactPlan {
    /// Frame times \[s\].
    pub time: Vec<f64>,
    /// `plan[frame][point]`: whether contact point `point` (model order) may push.
    pub plan: Vec<Vec<bool>>,
    /// `planted[frame][point]`: the part of `plan` that passes the thresholds themselves (with
    /// the same cleanup), without the extensions into flight, where the point may still move
    /// relative to the belt: where a planted-foot term may hold a point still.
    pub planted: Vec<Vec<bool>>,
    /// The thresholds used, with the resolved belt.
    pub thresholds: ContactThresholds,
    /// The belt velocity in ground \[m/s\].
    pub belt: [f64; 3],
    /// The belt estimate from the stance feet (made whatever the treadmill setting; it is the
    /// belt only with [`Treadmill::Auto`]).
    pub estimate: BeltEstimate,
    /// Per frame: the upward force the motion needs from its environment (inverse dynamics
    /// without external loads, the root's force along `+y`) as a fraction of body weight: 1
    /// standing still, about 0 in flight, up to 2–3 in a run's stance.
    pub support: Vec<f64>,
    /// The support check's findings.
    pub warnings: Vec<ContactWarning>,
}

impl ContactPlan {
    /// Whether no point may push at `frame` (flight).
    #[must_use]
    pub fn is_flight(&self, frame: usize) -> bool {
        !self.plan[frame].iter().any(|&t| t)
    }

    /// Number of flight frames.
    #[must_use]
    pub fn flight_frames(&self) -> usize {
        (0..self.plan.len()).filter(|&f| self.is_flight(f)).count()
    }

    /// The flight phases as frame ranges `[first, last]`.
    #[must_use]
    pub fn flights(&self) -> Vec<(usize, usize)> {
        runs(&(0..self.plan.len()).map(|f| self.is_flight(f)).collect::<Vec<_>>())
    }
}

/// Per frame of `states`: FK, every contact point's position and velocity, the root body's
/// origin and x axis.
struct Kinematics {
    /// `points[frame][point]`: position and velocity in ground \[m, m/s\].
    points: Vec<Vec<(Vector3<f64>, Vector3<f64>)>>,
    root: Vec<(Vector3<f64>, Vector3<f64>)>,
}

fn kinematics(model: &Model, states: &MotionStates) -> Kinematics {
    let mut kin = sinew_model::Data::new(model);
    let mut points = Vec::with_capacity(states.q.len());
    let mut root = Vec::with_capacity(states.q.len());
    for (q, v) in states.q.iter().zip(&states.v) {
        sinew_model::forward_kinematics(model, &mut kin, q);
        points.push(
            model
                .contact_points()
                .iter()
                .map(|cp| {
                    let pose = &kin.world_from_body[cp.body.index()];
                    let p = pose.rotation * cp.location + pose.translation.vector;
                    (p, point_velocity(model, &kin, cp.body, &p, v))
                })
                .collect(),
        );
        let r = if model.nbodies() > 1 { BodyId(1).index() } else { 0 };
        let pose = &kin.world_from_body[r];
        root.push((pose.translation.vector, pose.rotation * Vector3::x()));
    }
    Kinematics { points, root }
}

/// The mean time step of `time` \[s\] (0 with fewer than two frames).
fn time_step(time: &[f64]) -> f64 {
    match time {
        [first, .., last] => {
            #[allow(clippy::cast_precision_loss)]
            let n = (time.len() - 1) as f64;
            (last - first) / n
        }
        _ => 0.0,
    }
}

/// Runs of `true` as `[first, last]` frame ranges.
fn runs(flags: &[bool]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, &f) in flags.iter().enumerate() {
        match (f, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push((s, i - 1));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, flags.len() - 1));
    }
    out
}

/// Duration a run of `frames` frames stands for \[s\].
#[allow(clippy::cast_precision_loss)]
fn run_duration(frames: usize, dt: f64) -> f64 {
    frames as f64 * dt
}

/// The weighted median of `values` (weights > 0).
fn weighted_median(values: &mut [(f64, f64)]) -> f64 {
    values.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = values.iter().map(|v| v.1).sum();
    let mut acc = 0.0;
    for &(v, w) in values.iter() {
        acc += w;
        if acc >= 0.5 * total {
            return v;
        }
    }
    values.last().map_or(0.0, |v| v.0)
}

fn median(values: &mut [f64]) -> f64 {
    let mut w: Vec<(f64, f64)> = values.iter().map(|&v| (v, 1.0)).collect();
    weighted_median(&mut w)
}

/// The belt velocity from the stance feet of `motion` sampled at `times` \[s\]: see
/// [`estimate_belt_states`].
#[must_use]
pub fn estimate_belt(model: &Model, motion: &Motion, times: &[f64], thresholds: &ContactThresholds) -> BeltEstimate {
    estimate_belt_states(model, &crate::states::states_at(motion, times), thresholds)
}

/// The belt velocity from the stance feet of `states`.
///
/// A stance is a stretch of at least [`STANCE_MIN_DURATION`] in which a contact point stays
/// at most `thresholds.max_height` above the ground and, in its frames within
/// [`STANCE_CORE_BAND`] of its lowest, moves at one horizontal velocity (spread at most
/// [`STANCE_MAX_SPREAD`]); a swing foot skimming the floor changes speed too fast to count. The estimate is the duration-weighted median of the stances' median
/// velocities, per ground axis. It is a treadmill when the estimate is at least
/// [`TREADMILL_MIN_SPEED`] and the pelvis travels less than [`TREADMILL_MAX_DRIFT`] times as
/// fast (over ground the stance feet stand still while the pelvis travels; on a treadmill the
/// belt carries them while it stays), with at least [`STANCE_MIN_TIME`] of stance.
/// The speed limit of `thresholds` and its belt play no part.
#[must_use]
pub fn estimate_belt_states(model: &Model, states: &MotionStates, thresholds: &ContactThresholds) -> BeltEstimate {
    estimate_from(&kinematics(model, states), &states.time, thresholds.max_height)
}

fn estimate_from(kin: &Kinematics, time: &[f64], max_height: f64) -> BeltEstimate {
    let dt = time_step(time);
    let ncp = kin.points.first().map_or(0, Vec::len);
    // Stretches: (duration, median vx, median vz).
    let mut stretches: Vec<(f64, f64, f64)> = Vec::new();
    for k in 0..ncp {
        let low: Vec<bool> = kin.points.iter().map(|p| p[k].0.y <= max_height).collect();
        for (a, b) in runs(&low) {
            let duration = run_duration(b - a + 1, dt);
            if duration < STANCE_MIN_DURATION {
                continue;
            }
            // The stretch's support: its frames within STANCE_CORE_BAND of its lowest (a low
            // stretch of a 30 Hz run also holds the foot's approach and lift-off, which move).
            let lowest = (a..=b).map(|f| kin.points[f][k].0.y).fold(f64::INFINITY, f64::min);
            let core: Vec<usize> = (a..=b).filter(|&f| kin.points[f][k].0.y <= lowest + STANCE_CORE_BAND).collect();
            let mut vx: Vec<f64> = core.iter().map(|&f| kin.points[f][k].1.x).collect();
            let mut vz: Vec<f64> = core.iter().map(|&f| kin.points[f][k].1.z).collect();
            let (mx, mz) = (median(&mut vx), median(&mut vz));
            let mut dev: Vec<f64> =
                core.iter().map(|&f| (kin.points[f][k].1.x - mx).hypot(kin.points[f][k].1.z - mz)).collect();
            if median(&mut dev) <= STANCE_MAX_SPREAD {
                stretches.push((duration, mx, mz));
            }
        }
    }
    let stance_time: f64 = stretches.iter().map(|s| s.0).sum();
    let (vx, vz) = if stretches.is_empty() {
        (0.0, 0.0)
    } else {
        let mut xs: Vec<(f64, f64)> = stretches.iter().map(|s| (s.1, s.0)).collect();
        let mut zs: Vec<(f64, f64)> = stretches.iter().map(|s| (s.2, s.0)).collect();
        (weighted_median(&mut xs), weighted_median(&mut zs))
    };
    let spread = if stretches.is_empty() {
        0.0
    } else {
        let mut d: Vec<(f64, f64)> = stretches.iter().map(|s| ((s.1 - vx).hypot(s.2 - vz), s.0)).collect();
        weighted_median(&mut d)
    };
    let duration = match time {
        [first, .., last] => last - first,
        _ => 0.0,
    };
    let body = match (kin.root.first(), kin.root.last()) {
        (Some(a), Some(b)) if duration > 0.0 => (b.0 - a.0) / duration,
        _ => Vector3::zeros(),
    };
    let mut facing = kin.root.iter().fold(Vector3::zeros(), |acc, r| acc + Vector3::new(r.1.x, 0.0, r.1.z));
    facing = if facing.norm() > 1e-12 { facing.normalize() } else { Vector3::x() };
    let speed = vx.hypot(vz);
    let drift = body.x.hypot(body.z);
    let treadmill =
        speed >= TREADMILL_MIN_SPEED && drift <= TREADMILL_MAX_DRIFT * speed && stance_time >= STANCE_MIN_TIME;
    BeltEstimate {
        velocity: [vx, 0.0, vz],
        treadmill,
        body_velocity: [body.x, 0.0, body.z],
        facing: [facing.x, 0.0, facing.z],
        stance_time,
        stretches: stretches.len(),
        spread,
    }
}

/// Frame times from 0 to `duration` \[s\] at about `rate` \[Hz\], both ends included, as the
/// spacetime problem samples its frames (`round(duration · rate) + 1` frames, at least 2).
#[must_use]
pub fn sample_times(duration: f64, rate: f64) -> Vec<f64> {
    let frames = (duration * rate).round();
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = if frames.is_finite() && frames >= 1.0 { frames.min(MAX_SAMPLE_FRAMES) as usize + 1 } else { 2 };
    #[allow(clippy::cast_precision_loss)]
    (0..n).map(|i| duration * i as f64 / (n - 1) as f64).collect()
}

/// The contact plan of `motion` at `times` \[s\]: see [`plan_contacts_states`]. The spacetime
/// problem plans its frames with it.
#[must_use]
pub fn plan_contacts(model: &Model, motion: &Motion, times: &[f64], settings: &ContactSettings) -> ContactPlan {
    plan_contacts_states(model, &crate::states::states_at(motion, times), settings)
}

/// The contact plan of `states` under `settings` (see the module's steps): the belt, which
/// points may push at each frame after the cleanup, and the support check's warnings.
/// Settings out of range ([`ContactSettings::validate`]) give a plan without contact, which
/// the support check then reports; they never panic.
#[must_use]
pub fn plan_contacts_states(model: &Model, states: &MotionStates, settings: &ContactSettings) -> ContactPlan {
    let kin = kinematics(model, states);
    let estimate = estimate_from(&kin, &states.time, settings.thresholds.max_height);
    let mut thresholds = settings.thresholds;
    thresholds.belt = match settings.treadmill {
        Treadmill::Off => settings.thresholds.belt,
        Treadmill::Auto => estimate.belt(),
        Treadmill::Speed { speed, direction } => {
            let d = direction
                .map(|d| Vector3::new(d[0], 0.0, d[2]))
                .filter(|d| d.norm() > 1e-9 && d.iter().all(|c| c.is_finite()))
                .map_or_else(|| Vector3::from(estimate.facing), |d| d.normalize());
            (-speed * d).into()
        }
    };
    let dt = time_step(&states.time);
    let ncp = model.contact_points().len();
    let nf = states.time.len();
    let mut hold_limits = thresholds;
    hold_limits.max_speed *= settings.hold_factor.max(1.0);
    let gravity = settings.gravity.map_or(model.gravity, Vector3::from);
    let needed = needed_support(model, states, &gravity);
    let touches =
        |f: usize, k: usize, limits: &ContactThresholds| limits.touches(&kin.points[f][k].0, &kin.points[f][k].1);
    let mut tracks: Vec<Vec<bool>> = (0..ncp).map(|k| (0..nf).map(|f| touches(f, k, &thresholds)).collect()).collect();
    let mut planted = tracks.clone();
    for track in &mut planted {
        clean(track, dt, settings.min_touch, settings.min_gap);
    }
    // Into flight only: a touch extends over the frames beside it in which no other point
    // touches, while its point stays low: first as far as it stays within the held speed
    // limit, then up to `reach` further while the motion needs support.
    let flight: Vec<Vec<bool>> =
        (0..ncp).map(|k| (0..nf).map(|f| (0..ncp).all(|j| j == k || !tracks[j][f])).collect()).collect();
    let low = |f: usize, k: usize| kin.points[f][k].0.y <= thresholds.max_height;
    for (k, track) in tracks.iter_mut().enumerate() {
        let held = |f: usize| flight[k][f] && low(f, k) && touches(f, k, &hold_limits);
        extend(track, &held, nf);
        let before = track.clone();
        let reached = |f: usize| flight[k][f] && low(f, k) && needed[f] > MISSING_STANCE_FRACTION;
        extend(track, &reached, nf);
        // At most `reach` beyond the held touch.
        for (a, b) in runs(&track.clone()) {
            for f in a..=b {
                if !before[f] {
                    track[f] = (a..=b)
                        .filter(|&g| before[g])
                        .any(|g| (states.time[f] - states.time[g]).abs() <= settings.reach + 1e-9);
                }
            }
        }
        clean(track, dt, settings.min_touch, settings.min_gap);
    }
    if settings.forefoot {
        roll_forefoot(model, &mut tracks, &low);
    }
    let plan: Vec<Vec<bool>> = (0..nf).map(|f| tracks.iter().map(|t| t[f]).collect()).collect();
    let planted: Vec<Vec<bool>> = (0..nf).map(|f| (0..ncp).map(|k| planted[k][f] && tracks[k][f]).collect()).collect();
    let warnings = missing_stance_from(model, states, &kin, &plan, &needed, &thresholds, &estimate);
    ContactPlan {
        time: states.time.clone(),
        plan,
        planted,
        belt: thresholds.belt,
        thresholds,
        estimate,
        support: needed,
        warnings,
    }
}

/// Step 5, the forefoot's roll ([`ContactSettings::forefoot`]): wherever a toe point (a
/// contact point on a body whose parent carries metatarsal-head points, named `met…`, joined to
/// it by a joint with an unlocked coordinate: toes that bend) touches,
/// those points may push too while they are low (`low(frame, point)`). A foot rolls off over
/// its metatarsal heads, which stay on the ground while the heel rises and the toes bend; a
/// capture whose toes are marked poorly or not at all (a rig without toe motion, CMU's toe
/// segment) shows the foot turning about the toe tip instead, so the heads rise a few
/// centimetres and move, fail the speed test, and the toe alone would carry the push-off across
/// the MTP joint (gait2392's MTP has only the two long toe flexors). The slide term then holds
/// the heads still, so the result rolls over them. Measured in docs/validation.md (issue 13,
/// "Session 14": the jump's residual 2.58 → 1.77 N·m RMS).
fn roll_forefoot(model: &Model, tracks: &mut [Vec<bool>], low: &dyn Fn(usize, usize) -> bool) {
    let points = model.contact_points();
    for toe in 0..points.len() {
        let toes = points[toe].body;
        let foot = model.bodies()[toes.index()].parent;
        // Only toes that bend: with the MTP locked (Hamner's and Rajagopal's models) the foot
        // cannot roll over its heads while its toe stays down.
        let bends = toes.index() > 0 && {
            let joint = &model.joints()[toes.index() - 1];
            (joint.q_start..joint.q_start + joint.nq).any(|c| !model.coordinates()[c].locked)
        };
        if foot == toes || !bends {
            continue;
        }
        for head in (0..points.len()).filter(|&j| points[j].body == foot && points[j].name.starts_with("met")) {
            for f in 0..tracks[toe].len() {
                if tracks[toe][f] && low(f, head) {
                    tracks[head][f] = true;
                }
            }
        }
    }
}

/// Extends every run of `track` (`n` frames) over the frames beside it for which `ok` holds.
fn extend(track: &mut [bool], ok: &dyn Fn(usize) -> bool, n: usize) {
    for (a, b) in runs(track) {
        let mut f = a;
        while f > 0 && !track[f - 1] && ok(f - 1) {
            f -= 1;
            track[f] = true;
        }
        let mut f = b;
        while f + 1 < n && !track[f + 1] && ok(f + 1) {
            f += 1;
            track[f] = true;
        }
    }
}

/// The cleanup of one point's touches (frames `dt` apart): gaps shorter than `min_gap`
/// between two touches are filled, then touches shorter than `min_touch` that reach neither
/// end are dropped (a run of `n` frames lasts `n·dt`).
fn clean(track: &mut [bool], dt: f64, min_touch: f64, min_gap: f64) {
    let n = track.len();
    let gaps: Vec<bool> = track.iter().map(|t| !t).collect();
    for (a, b) in runs(&gaps) {
        if a > 0 && b + 1 < n && run_duration(b - a + 1, dt) < min_gap {
            track[a..=b].fill(true);
        }
    }
    for (a, b) in runs(track) {
        if a > 0 && b + 1 < n && run_duration(b - a + 1, dt) < min_touch {
            track[a..=b].fill(false);
        }
    }
}

/// The support check over `states` under `plan` (`plan[frame][point]`, e.g.
/// [`ContactPlan::plan`]): stretches longer than [`MISSING_STANCE_MIN_DURATION`] in which no
/// point may push while the inverse dynamics (no external loads, `gravity` in ground \[m/s²\])
/// needs an upward root force above [`MISSING_STANCE_FRACTION`] of body weight. Each warning
/// says where the feet were and what to change (`--treadmill`, `--contact-speed`,
/// `--contact-height`).
#[must_use]
pub fn missing_stance(
    model: &Model,
    states: &MotionStates,
    plan: &[Vec<bool>],
    thresholds: &ContactThresholds,
    gravity: &Vector3<f64>,
) -> Vec<ContactWarning> {
    let kin = kinematics(model, states);
    let estimate = estimate_from(&kin, &states.time, thresholds.max_height);
    let needed = needed_support(model, states, gravity);
    missing_stance_from(model, states, &kin, plan, &needed, thresholds, &estimate)
}

/// Per frame: the upward force the environment must supply for the motion (inverse dynamics
/// without external loads, root force along `+y`), as a fraction of body weight (0 for a
/// massless model or zero gravity).
fn needed_support(model: &Model, states: &MotionStates, gravity: &Vector3<f64>) -> Vec<f64> {
    let weight = model.total_mass() * gravity.norm();
    if !(weight > 0.0 && weight.is_finite()) || model.nbodies() < 2 {
        return vec![0.0; states.time.len()];
    }
    let mut data = Data::new(model);
    let env = Environment::gravity(*gravity);
    (0..states.time.len())
        .map(|f| {
            rnea(model, &mut data, &states.q[f], &states.v[f], &states.a[f], &env);
            data.root_wrench(model).f.y / weight
        })
        .collect()
}

fn missing_stance_from(
    model: &Model,
    states: &MotionStates,
    kin: &Kinematics,
    plan: &[Vec<bool>],
    needed: &[f64],
    thresholds: &ContactThresholds,
    estimate: &BeltEstimate,
) -> Vec<ContactWarning> {
    let nf = states.time.len().min(plan.len()).min(needed.len());
    if nf == 0 || model.contact_points().is_empty() {
        return Vec::new();
    }
    let dt = time_step(&states.time);
    let unsupported: Vec<bool> =
        (0..nf).map(|f| !plan[f].iter().any(|&t| t) && needed[f] > MISSING_STANCE_FRACTION).collect();
    let belt = thresholds.belt_velocity();
    let mut out = Vec::new();
    for (a, b) in runs(&unsupported) {
        if run_duration(b - a + 1, dt) <= MISSING_STANCE_MIN_DURATION {
            continue;
        }
        let peak = needed[a..=b].iter().copied().fold(f64::MIN, f64::max);
        let mean = needed[a..=b].iter().sum::<f64>() / run_duration(b - a + 1, 1.0);
        // The lowest point of each frame: how high, and how fast relative to the belt.
        let (mut heights, mut speeds): (Vec<f64>, Vec<f64>) = (a..=b)
            .map(|f| {
                let (p, v) = kin.points[f].iter().min_by(|x, y| x.0.y.total_cmp(&y.0.y)).expect("contact points");
                (p.y, (v - belt).norm())
            })
            .unzip();
        let (height, speed) = (median(&mut heights), median(&mut speeds));
        let found = format!(
            "no contact point may push for {:.0} ms, yet the motion needs an upward force of up to {:.0} % of body \
             weight (mean {:.0} %; a body in flight needs none)",
            run_duration(b - a + 1, dt) * 1e3,
            peak * 100.0,
            mean * 100.0
        );
        let fix = if height <= thresholds.max_height {
            let on_belt = belt.norm() > 0.0;
            if estimate.treadmill && !on_belt {
                format!(
                    "the lowest foot point is on the floor ({:.1} cm) but moves at {speed:.2} m/s, and the stance feet \
                     move at {:.2} m/s while the pelvis stays in place: a treadmill? pass --treadmill auto or \
                     --treadmill SPEED",
                    height * 100.0,
                    estimate.speed()
                )
            } else if on_belt {
                format!(
                    "the lowest foot point is on the floor ({:.1} cm) but moves at {speed:.2} m/s relative to the belt \
                     ({:.2} m/s): check the belt (--treadmill auto or SPEED), or raise --contact-speed above {speed:.2}",
                    height * 100.0,
                    belt.norm()
                )
            } else {
                format!(
                    "the lowest foot point is on the floor ({:.1} cm) but moves at {speed:.2} m/s: a treadmill? pass \
                     --treadmill auto or --treadmill SPEED; a sliding or pivoting foot? raise --contact-speed above \
                     {speed:.2}",
                    height * 100.0
                )
            }
        } else {
            format!(
                "the feet are at least {:.1} cm above the floor (limit {:.1} cm): raise --contact-height to {:.2} \
                 m, or check the floor height of the capture",
                height * 100.0,
                thresholds.max_height * 100.0,
                (height + 0.01).max(thresholds.max_height)
            )
        };
        out.push(ContactWarning {
            check: "missing_stance",
            t0: states.time[a],
            t1: states.time[b],
            figure: peak,
            message: format!("{found}; {fix}"),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn treadmill_settings_parse() {
        assert_eq!("auto".parse::<Treadmill>(), Ok(Treadmill::Auto));
        assert_eq!("off".parse::<Treadmill>(), Ok(Treadmill::Off));
        assert_eq!("3.5".parse::<Treadmill>(), Ok(Treadmill::Speed { speed: 3.5, direction: None }));
        assert_eq!(
            "2,1:0:0".parse::<Treadmill>(),
            Ok(Treadmill::Speed { speed: 2.0, direction: Some([1.0, 0.0, 0.0]) })
        );
        for bad in ["-1", "nan", "30", "2,0:1:0", "2,1:0", "fast", "2,a:b:c"] {
            assert!(bad.parse::<Treadmill>().is_err(), "{bad}");
        }
    }

    #[test]
    fn settings_out_of_range_are_named() {
        assert!(ContactSettings::default().validate().is_ok());
        let mut s = ContactSettings::default();
        s.thresholds.max_speed = f64::NAN;
        assert_eq!(s.validate().unwrap_err().field, "max_speed");
        let mut s = ContactSettings::default();
        s.thresholds.belt = [f64::INFINITY, 0.0, 0.0];
        assert_eq!(s.validate().unwrap_err().field, "belt");
        let s = ContactSettings { min_touch: -0.1, ..Default::default() };
        assert_eq!(s.validate().unwrap_err().field, "min_touch");
        let s = ContactSettings { treadmill: Treadmill::Speed { speed: 50.0, direction: None }, ..Default::default() };
        assert_eq!(s.validate().unwrap_err().field, "treadmill speed");
        // Older settings files without the new fields still read; unknown fields do not.
        let s: ContactSettings = serde_json::from_str(r#"{"treadmill":"auto"}"#).unwrap();
        assert_eq!(s.treadmill, Treadmill::Auto);
        assert_eq!(s.min_touch, ContactSettings::default().min_touch);
        let s: ContactSettings =
            serde_json::from_str(r#"{"treadmill":{"speed":{"speed":3.0,"direction":null}}}"#).unwrap();
        assert_eq!(s.treadmill, Treadmill::Speed { speed: 3.0, direction: None });
        assert!(serde_json::from_str::<ContactSettings>(r#"{"belt":1}"#).is_err());
    }

    #[test]
    fn cleanup_fills_short_gaps_and_drops_blips() {
        let dt = 1.0 / 60.0;
        let parse = |s: &str| s.chars().map(|c| c == '#').collect::<Vec<bool>>();
        let show = |t: &[bool]| t.iter().map(|&b| if b { '#' } else { '.' }).collect::<String>();
        // One- and two-frame blips go; three frames (50 ms) stay; a one-frame gap in a stance
        // is filled, a three-frame gap is kept; runs at the ends stay whatever their length.
        let mut t = parse("#....#...##...###....######.####...####...#");
        clean(&mut t, dt, 0.035, 0.035);
        assert_eq!(show(&t), "#.............###....###########...####...#");
        // Zero durations change nothing.
        let mut t = parse("#.#..#");
        clean(&mut t, dt, 0.0, 0.0);
        assert_eq!(show(&t), "#.#..#");
    }

    #[test]
    fn runs_and_medians() {
        assert_eq!(runs(&[true, true, false, true]), vec![(0, 1), (3, 3)]);
        assert!(runs(&[false, false]).is_empty());
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        // The weight decides: one long stance outweighs two blips.
        assert_eq!(weighted_median(&mut [(5.0, 0.1), (0.0, 1.0), (-5.0, 0.1)]), 0.0);
    }

    /// A synthetic model-free check of the estimator: two feet on a 3 m/s belt, the pelvis in
    /// place, against the same feet still on the floor with the pelvis travelling.
    #[test]
    fn estimator_tells_a_belt_from_a_floor() {
        let dt = 0.01;
        let time: Vec<f64> = (0..200).map(|i| f64::from(i) * dt).collect();
        let make = |belt: f64, body: f64| {
            let points = time
                .iter()
                .map(|&t| {
                    // Left stance for 0.5 s, then right, alternately; the swing foot is high.
                    let phase = (t / 0.5).floor() as i64 % 2;
                    (0..2)
                        .map(|k| {
                            if i64::from(k) == phase {
                                (Vector3::new(0.0, 0.01, 0.0), Vector3::new(belt, 0.0, 0.0))
                            } else {
                                (Vector3::new(0.0, 0.2, 0.0), Vector3::new(2.0 - belt, 0.5, 0.0))
                            }
                        })
                        .collect()
                })
                .collect();
            let root = time.iter().map(|&t| (Vector3::new(body * t, 1.0, 0.0), Vector3::x())).collect();
            Kinematics { points, root }
        };
        let tread = estimate_from(&make(-3.0, 0.05), &time, 0.06);
        assert!(tread.treadmill, "{tread:?}");
        assert!((tread.velocity[0] + 3.0).abs() < 1e-12, "{tread:?}");
        assert_eq!(tread.belt(), tread.velocity);
        let ground = estimate_from(&make(0.0, 1.3), &time, 0.06);
        assert!(!ground.treadmill, "{ground:?}");
        assert_eq!(ground.belt(), [0.0; 3]);
        // A moving walkway (feet and body both carried) is not a treadmill either.
        let walkway = estimate_from(&make(-3.0, 2.0), &time, 0.06);
        assert!(!walkway.treadmill, "{walkway:?}");
    }
}
