//! Persisted settings (serde): the conditions as the panel edits them, optimizer settings,
//! playback and view options. Runtime state (models, results, the job) lives in `App`.

use serde::{Deserialize, Serialize};
use sinew::contact_plan::ContactSettings;
use sinew::dynamics::ElasticBand;
use sinew::model::fatigue::FatigueModel;
use sinew::spacetime::BalanceTerm;
use sinew::transform::{Conditions, Gravity, Repetitions, TransformOptions};

use crate::camera::OrbitCamera;

/// The strength groups the panel offers (names the importer adds to gait2392 and the full-body
/// model's arm groups; see `sinew::model::strength` and `sinew::model::fullbody`): each leg,
/// then hip flexors, hip extensors, knee extensors, plantarflexors, the targeted weaknesses'
/// hip abductors and dorsiflexors per side, then each arm and its elbow flexors. The panel
/// shows a group only when the opened model has it (or its factor is not 1).
pub const STRENGTH_GROUPS: [&str; 18] = [
    "right_leg",
    "left_leg",
    "hip_flexors_r",
    "hip_flexors_l",
    "hip_extensors_r",
    "hip_extensors_l",
    "knee_extensors_r",
    "knee_extensors_l",
    "plantarflexors_r",
    "plantarflexors_l",
    "hip_abductors_r",
    "hip_abductors_l",
    "dorsiflexors_r",
    "dorsiflexors_l",
    "right_arm",
    "left_arm",
    "elbow_flexors_r",
    "elbow_flexors_l",
];

/// The conditions panel's values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConditionsUi {
    /// Strength factor per group (0..2, 1 = unchanged), in [`STRENGTH_GROUPS`] order.
    pub strength: Vec<(String, f64)>,
    /// Gravity tilt \[deg\], −45..45 (positive: uphill).
    pub tilt_deg: f64,
    /// Repetitions with fatigue on.
    pub repetitions_on: bool,
    /// Number of repetitions, 1..100.
    pub repetitions: usize,
    /// Fatigability factor (1 = calibrated), 0.1..50.
    pub fatigability: f64,
    /// Fatigue model.
    pub fatigue_model: FatigueModel,
    /// Rest between repetitions \[s\].
    pub rest: f64,
    /// Body height factor, 0.7..1.3.
    pub height_factor: f64,
    /// Elastic band on.
    pub band_on: bool,
    /// Band stiffness \[N/m\], 10..1000.
    pub band_stiffness: f64,
    /// Effort weight of the changed body's passes ([`Conditions::effort_weight`]), 0.1..100.
    pub effort_weight: f64,
    /// Style (tracking) weight of the changed body's passes ([`Conditions::style_weight`])
    /// \[N²·m² per rad²\], 20..20000.
    pub style_weight: f64,
    /// Posture weight of the changed body's passes ([`Conditions::posture_weight`]; `None`:
    /// the default rule, a thousandth of the style under tilted gravity). No slider: kept
    /// from loaded conditions.
    pub posture_weight: Option<f64>,
}

impl Default for ConditionsUi {
    fn default() -> Self {
        Self {
            strength: STRENGTH_GROUPS.iter().map(|g| ((*g).to_owned(), 1.0)).collect(),
            tilt_deg: 0.0,
            repetitions_on: false,
            repetitions: 5,
            fatigability: 1.0,
            fatigue_model: FatigueModel::ThreeCompartment,
            rest: 1.0,
            height_factor: 1.0,
            band_on: false,
            band_stiffness: 100.0,
            effort_weight: sinew::transform::DEFAULT_EFFORT_WEIGHT,
            style_weight: sinew::transform::DEFAULT_STYLE_WEIGHT,
            posture_weight: None,
        }
    }
}

/// Where the band pulls: from the pelvis origin to an anchor behind the start, 1 m up.
const BAND_BODY: &str = "pelvis";
const BAND_ANCHOR: [f64; 3] = [-1.5, 1.0, 0.0];

impl ConditionsUi {
    /// The facade's conditions (only changed values appear).
    #[must_use]
    pub fn to_conditions(&self) -> Conditions {
        Conditions {
            strength: self.strength.iter().filter(|(_, f)| (*f - 1.0).abs() > 1e-9).cloned().collect(),
            gravity: if self.tilt_deg == 0.0 { Gravity::Model } else { Gravity::Tilt { degrees: self.tilt_deg } },
            bands: if self.band_on {
                vec![ElasticBand {
                    body: BAND_BODY.into(),
                    attachment: [0.0; 3],
                    anchor: BAND_ANCHOR,
                    stiffness: self.band_stiffness,
                    rest_length: 0.0,
                }]
            } else {
                Vec::new()
            },
            height_factor: self.height_factor,
            segment_factors: Vec::new(),
            mass: None,
            repetitions: self.repetitions_on.then_some(Repetitions {
                count: self.repetitions,
                rest: self.rest,
                model: self.fatigue_model,
                fatigability: self.fatigability,
            }),
            effort_weight: (self.effort_weight != sinew::transform::DEFAULT_EFFORT_WEIGHT)
                .then_some(self.effort_weight),
            style_weight: (self.style_weight != sinew::transform::DEFAULT_STYLE_WEIGHT).then_some(self.style_weight),
            posture_weight: self.posture_weight,
        }
    }

    /// The panel's values for saved conditions (strength entries on other names are kept).
    #[must_use]
    pub fn from_conditions(c: &Conditions) -> Self {
        let mut ui = Self::default();
        for (name, f) in &c.strength {
            match ui.strength.iter_mut().find(|(n, _)| n == name) {
                Some(e) => e.1 = *f,
                None => ui.strength.push((name.clone(), *f)),
            }
        }
        ui.tilt_deg = match c.gravity {
            Gravity::Tilt { degrees } => degrees,
            _ => 0.0,
        };
        if let Some(b) = c.bands.first() {
            ui.band_on = true;
            ui.band_stiffness = b.stiffness;
        }
        ui.height_factor = c.height_factor;
        ui.effort_weight = c.effort();
        ui.style_weight = c.style();
        ui.posture_weight = c.posture_weight;
        if let Some(r) = &c.repetitions {
            ui.repetitions_on = true;
            ui.repetitions = r.count;
            ui.fatigability = r.fatigability;
            ui.fatigue_model = r.model;
            ui.rest = r.rest;
        }
        ui
    }
}

/// Optimizer settings of the Transform button.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JobSettings {
    /// Frames per second of the objective \[Hz\].
    pub sample_rate: f64,
    /// Iteration limit of the first pass (Gauss–Newton steps).
    pub first_pass_iterations: usize,
    /// Iteration limit per second pass (per repetition).
    pub iterations: usize,
    /// Transform only the first `crop` seconds (`None`: the whole motion), optimized with
    /// [`sinew::transform::WINDOW_PADDING`] of the motion after them (see
    /// [`sinew::transform::transform_window`]).
    pub crop: Option<f64>,
    /// Re-run the transformation when a slider is released.
    pub auto_run: bool,
    /// Use the paper's ZMP balance term (`τ₊`, no chosen ground reaction) instead of the root
    /// residual.
    pub zmp_balance: bool,
    /// Which contact points may push: the facade's settings, as `sinew transform
    /// --contact-height/--contact-speed/--treadmill` (resolved on the motion when a job starts).
    pub contact: ContactSettings,
    /// Stance edges \[s\], as `sinew transform --contact-edge`: near a planned heel strike or
    /// toe-off a contact point may push as much as it is low, so stance timing can move (0: the
    /// plan alone).
    pub contact_edge: f64,
}

impl Default for JobSettings {
    fn default() -> Self {
        Self {
            sample_rate: 30.0,
            first_pass_iterations: 400,
            iterations: 400,
            crop: None,
            auto_run: false,
            zmp_balance: false,
            contact: ContactSettings::default(),
            contact_edge: 0.0,
        }
    }
}

impl JobSettings {
    /// The facade's options.
    #[must_use]
    pub fn options(&self) -> TransformOptions {
        TransformOptions {
            sample_rate: self.sample_rate,
            first_pass_iterations: self.first_pass_iterations,
            iterations: self.iterations,
            balance: if self.zmp_balance { BalanceTerm::Zmp } else { BalanceTerm::RootResidual },
            contact_edge: self.contact_edge,
            ..TransformOptions::default()
        }
    }
}

/// How the original motion is shown next to the result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum GhostMode {
    /// Not shown.
    Off,
    /// Translucent, over the result.
    Over,
    /// Translucent, 1 m to the side (−z, away from the default camera).
    Beside,
}

/// View options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViewSettings {
    /// The camera.
    pub camera: OrbitCamera,
    /// The camera follows the pelvis.
    pub follow: bool,
    /// Ghost of the original motion.
    pub ghost: GhostMode,
    /// Draw the muscles.
    pub muscles: bool,
    /// Draw support polygon, ZMP, CoM.
    pub balance: bool,
    /// Draw force arrows.
    pub forces: bool,
    /// Draw the footprints of the original and the result (once there is a result).
    pub footprints: bool,
    /// Tint the result's bones by how far their joints are from the original's.
    pub difference: bool,
    /// The joint angle plotted.
    pub plot_coordinate: String,
}

impl Default for ViewSettings {
    fn default() -> Self {
        Self {
            camera: OrbitCamera::default(),
            follow: true,
            ghost: GhostMode::Beside,
            muscles: true,
            balance: true,
            forces: true,
            footprints: true,
            difference: true,
            plot_coordinate: "knee_angle_r".into(),
        }
    }
}

/// Playback options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Playback {
    /// Speed factor, 0.05..4.
    pub speed: f64,
    /// Loop at the end.
    pub looping: bool,
}

impl Default for Playback {
    fn default() -> Self {
        Self { speed: 1.0, looping: true }
    }
}

/// Everything persisted between runs.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// The conditions panel.
    pub conditions: ConditionsUi,
    /// Optimizer settings.
    pub job: JobSettings,
    /// View options.
    pub view: ViewSettings,
    /// Playback.
    pub playback: Playback,
    /// Files opened, newest last (at most [`MAX_RECENT`]).
    pub recent: Vec<String>,
}

/// How many recent files are kept.
pub const MAX_RECENT: usize = 10;

/// A saved session: what was opened, the conditions and the optimizer settings, and the result
/// shown when it was saved (if any), so that loading shows it again without optimizing.
/// Unknown fields (here and in the conditions and job settings) are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Session {
    /// Always `sinew-session`.
    pub format: String,
    /// Motion name or path.
    pub motion: String,
    /// Model name or path.
    pub model: String,
    /// The facade's conditions.
    pub conditions: Conditions,
    /// Optimizer settings.
    pub job: JobSettings,
    /// The result shown when the session was saved (`None`: none; older sessions have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub result: Option<SessionResult>,
}

/// A result kept in a session: where its passes stopped (`sinew::transform::Resume`) and its
/// report. Loading evaluates the stored iterates again (no iteration: the same control points,
/// the duration and per-frame results to rounding) and shows the stored report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionResult {
    /// The conditions it was computed for.
    pub conditions: Conditions,
    /// The part of the input it transformed \[s\] (`None`: all of it).
    pub window: Option<(f64, f64)>,
    /// The first pass's motion over the span the passes ran on.
    pub first_pass: StoredMotion,
    /// The last pass's motion over that span.
    pub last: StoredMotion,
    /// The transformation's report.
    pub report: sinew::transform::TransformReport,
    /// The first pass's tracking weight where it ended (lower than the settings' after a
    /// relaxation: `sinew::transform::Resume::first_tracking`), so that keep optimizing a
    /// restored result goes on at it (older sessions: none, the settings' weight).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_tracking: Option<f64>,
}

/// A motion's B-spline in a session: its duration \[s\] and control points (rows; one column
/// per coordinate, rad or m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoredMotion {
    /// Duration \[s\].
    pub duration: f64,
    /// Control points, one row per point.
    pub control: Vec<Vec<f64>>,
}

impl StoredMotion {
    /// The spline's numbers.
    #[must_use]
    pub fn of(motion: &sinew::solver::motion::Motion) -> Self {
        let c = &motion.control;
        Self {
            duration: motion.duration,
            control: (0..c.nrows()).map(|r| c.row(r).iter().copied().collect()).collect(),
        }
    }

    /// The motion again.
    ///
    /// # Errors
    /// Rows of different lengths, too few control points or a bad duration.
    pub fn motion(&self) -> anyhow::Result<sinew::solver::motion::Motion> {
        let cols = self.control.first().map_or(0, Vec::len);
        anyhow::ensure!(
            self.control.iter().all(|r| r.len() == cols),
            "the stored control points' rows differ in length"
        );
        let m = nalgebra::DMatrix::from_fn(self.control.len(), cols, |r, c| self.control[r][c]);
        Ok(sinew::solver::motion::Motion::new(self.duration, m)?)
    }
}

/// The `format` tag of sessions.
pub const SESSION_FORMAT: &str = "sinew-session";
