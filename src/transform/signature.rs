//! Figures a result is judged by, from the motion alone: foot heights, stance, knee and hip
//! angles, trunk lean and excursion, step length, travel; and finding a kick in a motion.

use serde::{Deserialize, Serialize};
use sinew_model::Model;
use sinew_solver::motion::Motion;

use crate::frame::foot_of;
use crate::spacetime::{SpacetimeError, SpacetimeOptions};

/// Reads a pair of numbers where JSON's `null` (how `serde_json` writes NaN) stands for NaN.
fn nan_from_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let pair = <[Option<f64>; 2]>::deserialize(d)?;
    Ok(pair.map(|v| v.unwrap_or(f64::NAN)))
}

/// Figures a result is judged by (all from the motion alone; ground `y = 0`, walking along +x).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Signature {
    /// Peak height of the ankle joint centre (talus origin) per foot \[m\] (index 0 right, 1 left).
    pub ankle_peak: [f64; 2],
    /// Lowest height of the raised foot's ankle while the other stands, per foot \[m\]: for a kick,
    /// how near the ground the kicking foot passes is `ankle_min_swing`. NaN for a foot that
    /// never swings while the other stands (written `null` in JSON, and read back as NaN).
    #[serde(deserialize_with = "nan_from_null")]
    pub ankle_min_swing: [f64; 2],
    /// The trunk's angular excursion: the largest rotation of the torso away from its
    /// orientation at the start of the motion \[rad\].
    pub trunk_excursion: f64,
    /// Range of the torso's tilt from vertical over the motion \[rad\].
    pub trunk_tilt_range: f64,
    /// Mean forward lean of the torso (tilt toward +x) \[rad\].
    pub trunk_lean: f64,
    /// Fraction of the motion each foot touches the ground (any contact point).
    pub stance_fraction: [f64; 2],
    /// Peak knee flexion per leg \[rad\].
    pub knee_flexion_peak: [f64; 2],
    /// Mean knee flexion per leg \[rad\].
    pub knee_flexion_mean: [f64; 2],
    /// Mean knee flexion of each leg while its foot is on the ground \[rad\].
    pub knee_flexion_stance: [f64; 2],
    /// Mean hip flexion per leg \[rad\] (thigh relative to the pelvis).
    pub hip_flexion_mean: [f64; 2],
    /// Mean hip flexion relative to the trunk per leg, `hip_flexion − lumbar_extension`
    /// \[rad\]: the hip angle of Delp's 1990 model, whose pelvis and trunk are one segment.
    pub hip_flexion_trunk_mean: [f64; 2],
    /// Largest distance the foot gets ahead of the other along x, per foot \[m\] (step length).
    pub step_length: [f64; 2],
    /// Distance the pelvis travels along x \[m\].
    pub travel: f64,
    /// Range of the pelvis's list (`pelvis_list`, its tilt about the walking direction)
    /// \[rad\]: with weak hip abductors the pelvis drops toward the swing side (Trendelenburg).
    #[serde(default)]
    pub pelvis_list_range: f64,
    /// Range of the torso's lateral tilt in the frontal plane (its long axis toward ±z, in
    /// ground) \[rad\]: the lean over the stance leg that compensates weak hip abductors.
    #[serde(default)]
    pub trunk_lateral_range: f64,
    /// Mean ankle angle of each foot while it swings (off the ground while the model's
    /// thresholds say so; `ankle_angle`, dorsiflexion positive) \[rad\]: foot drop lowers it.
    /// NaN for a foot that never swings.
    #[serde(default, deserialize_with = "nan_from_null")]
    pub ankle_swing_mean: [f64; 2],
    /// Peak knee flexion of each leg while its foot swings \[rad\] (steppage raises it).
    /// NaN for a foot that never swings.
    #[serde(default, deserialize_with = "nan_from_null")]
    pub knee_flexion_swing_peak: [f64; 2],
    /// Peak plantarflexion per foot, `−min ankle_angle` \[rad\]: in a walk it comes at
    /// push-off.
    #[serde(default)]
    pub plantarflexion_peak: [f64; 2],
    /// Duration \[s\].
    pub duration: f64,
}

impl Signature {
    /// Mean walking speed: `travel / duration` \[m/s\].
    #[must_use]
    pub fn speed(&self) -> f64 {
        self.travel / self.duration
    }
}

/// The [`Signature`] of `motion` on `model` (sampled at the options' rate; contact by its
/// thresholds).
///
/// # Errors
/// A model without the gait2392 bodies the figures use (talus, torso, calcn) or coordinates.
pub fn signature(model: &Model, motion: &Motion, options: &SpacetimeOptions) -> Result<Signature, SpacetimeError> {
    let body = |n: &str| model.body_id(n).ok_or_else(|| SpacetimeError::Motion(format!("model has no body `{n}`")));
    let coord = |n: &str| {
        model
            .coordinate_id(n)
            .map(|c| c.index())
            .ok_or_else(|| SpacetimeError::Motion(format!("model has no coordinate `{n}`")))
    };
    let talus = [body("talus_r")?, body("talus_l")?];
    let calcn = [body("calcn_r")?, body("calcn_l")?];
    let torso = body("torso")?;
    let knee = [coord("knee_angle_r")?, coord("knee_angle_l")?];
    let hip = [coord("hip_flexion_r")?, coord("hip_flexion_l")?];
    let pelvis_tx = coord("pelvis_tx")?;
    // A planar model (gait10dof18musc) has no list: its range is zero.
    let pelvis_list = model.coordinate_id("pelvis_list").map(|c| c.index());
    let ankle = [coord("ankle_angle_r")?, coord("ankle_angle_l")?];
    let lumbar = coord("lumbar_extension")?;
    let nq = model.nq();
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = ((motion.duration * options.sample_rate).round() as usize).max(2);
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let mut kin = sinew_model::Data::new(model);
    let mut states = Vec::new();
    let mut s = Signature { duration: motion.duration, ankle_min_swing: [f64::INFINITY; 2], ..Signature::default() };
    let (mut tilt_min, mut tilt_max, mut tilt_sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    let mut stance = [0usize; 2];
    let (mut list_min, mut list_max) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut lateral_min, mut lateral_max) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut plantar_min = [f64::INFINITY; 2];
    let mut knee_swing = [f64::NEG_INFINITY; 2];
    let mut tx = (0.0, 0.0);
    let mut torso0 = nalgebra::Rotation3::identity();
    for k in 0..=n {
        #[allow(clippy::cast_precision_loss)]
        let t = motion.duration * k as f64 / n as f64;
        motion.eval(t, &mut q, &mut v, &mut a);
        sinew_model::forward_kinematics(model, &mut kin, &q);
        sinew_dynamics::contact::contact_states(model, &kin, &v, &options.thresholds, &mut states);
        let mut touching = [false; 2];
        for (cp, st) in model.contact_points().iter().zip(&states) {
            if let Some(f) = foot_of(&cp.name) {
                touching[f] |= st.touching;
            }
        }
        let heights =
            [kin.world_from_body[talus[0].index()].translation.y, kin.world_from_body[talus[1].index()].translation.y];
        for f in 0..2 {
            s.ankle_peak[f] = s.ankle_peak[f].max(heights[f]);
            if touching[1 - f] && !touching[f] {
                s.ankle_min_swing[f] = s.ankle_min_swing[f].min(heights[f]);
            }
            stance[f] += usize::from(touching[f]);
            if touching[f] {
                s.knee_flexion_stance[f] += -q[knee[f]];
            } else {
                s.ankle_swing_mean[f] += q[ankle[f]];
                knee_swing[f] = knee_swing[f].max(-q[knee[f]]);
            }
            plantar_min[f] = plantar_min[f].min(q[ankle[f]]);
            s.knee_flexion_peak[f] = s.knee_flexion_peak[f].max(-q[knee[f]]);
            s.knee_flexion_mean[f] += -q[knee[f]];
            s.hip_flexion_mean[f] += q[hip[f]];
            s.hip_flexion_trunk_mean[f] += q[hip[f]] - q[lumbar];
        }
        let xr = kin.world_from_body[calcn[0].index()].translation.x;
        let xl = kin.world_from_body[calcn[1].index()].translation.x;
        s.step_length[0] = s.step_length[0].max(xr - xl);
        s.step_length[1] = s.step_length[1].max(xl - xr);
        let rot = kin.world_from_body[torso.index()].rotation;
        if k == 0 {
            torso0 = rot;
        }
        s.trunk_excursion = s.trunk_excursion.max((torso0.inverse() * rot).angle());
        let up = rot * nalgebra::Vector3::y();
        let tilt = up.y.clamp(-1.0, 1.0).acos();
        tilt_min = tilt_min.min(tilt);
        tilt_max = tilt_max.max(tilt);
        tilt_sum += up.x.atan2(up.y);
        let lateral = up.z.atan2(up.y);
        lateral_min = lateral_min.min(lateral);
        lateral_max = lateral_max.max(lateral);
        let list = pelvis_list.map_or(0.0, |c| q[c]);
        list_min = list_min.min(list);
        list_max = list_max.max(list);
        if k == 0 {
            tx.0 = q[pelvis_tx];
        }
        tx.1 = q[pelvis_tx];
    }
    #[allow(clippy::cast_precision_loss)]
    let count = (n + 1) as f64;
    for f in 0..2 {
        s.knee_flexion_mean[f] /= count;
        s.hip_flexion_mean[f] /= count;
        s.hip_flexion_trunk_mean[f] /= count;
        #[allow(clippy::cast_precision_loss)]
        let st = stance[f] as f64;
        s.stance_fraction[f] = st / count;
        s.knee_flexion_stance[f] /= st.max(1.0);
        #[allow(clippy::cast_precision_loss)]
        let swing = (n + 1 - stance[f]) as f64;
        s.ankle_swing_mean[f] = if swing > 0.0 { s.ankle_swing_mean[f] / swing } else { f64::NAN };
        s.knee_flexion_swing_peak[f] = if swing > 0.0 { knee_swing[f] } else { f64::NAN };
        s.plantarflexion_peak[f] = -plantar_min[f];
        if !s.ankle_min_swing[f].is_finite() {
            s.ankle_min_swing[f] = f64::NAN;
        }
    }
    s.trunk_tilt_range = tilt_max - tilt_min;
    s.trunk_lateral_range = lateral_max - lateral_min;
    s.pelvis_list_range = list_max - list_min;
    s.trunk_lean = tilt_sum / count;
    s.travel = tx.1 - tx.0;
    Ok(s)
}

/// Stance per foot as a biomechanist measures it on a motion: the stretches of time \[s\]
/// during which any of the foot's contact points touches under `thresholds` (height and speed
/// relative to the belt), sampled at `rate` \[Hz\], gaps of less than 2.5 samples closed; index 0
/// the right foot, 1 the left (by the contact points' `_r`/`_l` names). A model without contact
/// points gives none.
#[must_use]
pub fn stance_spans(
    model: &Model,
    motion: &Motion,
    thresholds: &sinew_dynamics::ContactThresholds,
    rate: f64,
) -> [Vec<(f64, f64)>; 2] {
    let nq = model.nq();
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = ((motion.duration * rate).round() as usize).max(1);
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let mut kin = sinew_model::Data::new(model);
    let mut states = Vec::new();
    let mut spans: [Vec<(f64, f64)>; 2] = [Vec::new(), Vec::new()];
    let mut open: [Option<f64>; 2] = [None, None];
    let mut last = 0.0;
    for k in 0..=n {
        #[allow(clippy::cast_precision_loss)]
        let t = motion.duration * k as f64 / n as f64;
        motion.eval(t, &mut q, &mut v, &mut a);
        sinew_model::forward_kinematics(model, &mut kin, &q);
        sinew_dynamics::contact::contact_states(model, &kin, &v, thresholds, &mut states);
        let mut touching = [false; 2];
        for (cp, st) in model.contact_points().iter().zip(&states) {
            if let Some(f) = foot_of(&cp.name) {
                touching[f] |= st.touching;
            }
        }
        for f in 0..2 {
            match (open[f], touching[f]) {
                (None, true) => open[f] = Some(t),
                (Some(t0), false) => {
                    spans[f].push((t0, last));
                    open[f] = None;
                }
                _ => {}
            }
        }
        last = t;
    }
    for f in 0..2 {
        if let Some(t0) = open[f] {
            spans[f].push((t0, last));
        }
        // A foot that lifts for one or two samples has not left the ground: such gaps (a point
        // flickering at the height threshold) are closed.
        let gap = 2.5 / rate;
        let mut merged: Vec<(f64, f64)> = Vec::with_capacity(spans[f].len());
        for &(a, b) in &spans[f] {
            match merged.last_mut() {
                Some(prev) if a - prev.1 < gap => prev.1 = b,
                _ => merged.push((a, b)),
            }
        }
        spans[f] = merged;
    }
    spans
}

/// A motion's kick: the window around the first clear peak of the higher-kicking ankle, from
/// the last moment the foot was near the ground before it to the first after it, padded by
/// `pad` seconds. Returns `(t0, t1, kicking foot: 0 right / 1 left)`.
///
/// # Errors
/// A model without the talus bodies, or a motion without a kick (no ankle rises 15 cm).
pub fn kick_window(model: &Model, motion: &Motion, pad: f64) -> Result<(f64, f64, usize), SpacetimeError> {
    let talus = [
        model.body_id("talus_r").ok_or_else(|| SpacetimeError::Motion("model has no body `talus_r`".into()))?,
        model.body_id("talus_l").ok_or_else(|| SpacetimeError::Motion("model has no body `talus_l`".into()))?,
    ];
    let nq = model.nq();
    let rate = 100.0;
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = (motion.duration * rate).round() as usize;
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let mut kin = sinew_model::Data::new(model);
    let mut h = [Vec::with_capacity(n + 1), Vec::with_capacity(n + 1)];
    for k in 0..=n {
        #[allow(clippy::cast_precision_loss)]
        let t = motion.duration * k as f64 / n as f64;
        motion.eval(t, &mut q, &mut v, &mut a);
        sinew_model::forward_kinematics(model, &mut kin, &q);
        for f in 0..2 {
            h[f].push(kin.world_from_body[talus[f].index()].translation.y);
        }
    }
    let range = |x: &[f64]| {
        let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let (r0, r1) = (range(&h[0]), range(&h[1]));
    let foot = usize::from(r1.1 - r1.0 > r0.1 - r0.0);
    let (lo, hi) = if foot == 0 { r0 } else { r1 };
    if hi - lo < 0.15 {
        return Err(SpacetimeError::Motion(format!("no kick: the ankles rise at most {:.3} m", hi - lo)));
    }
    let x = &h[foot];
    let high = lo + 0.6 * (hi - lo);
    let low = lo + 0.1 * (hi - lo);
    let first_high = x.iter().position(|&y| y > high).unwrap_or(0);
    // The peak of that excursion.
    let mut peak = first_high;
    while peak + 1 < x.len() && x[peak + 1] >= x[peak] {
        peak += 1;
    }
    let before = (0..peak).rev().find(|&i| x[i] < low).unwrap_or(0);
    let after = (peak..x.len()).find(|&i| x[i] < low).unwrap_or(x.len() - 1);
    #[allow(clippy::cast_precision_loss)]
    let t = |i: usize| motion.duration * i as f64 / n as f64;
    Ok(((t(before) - pad).max(0.0), (t(after) + pad).min(motion.duration), foot))
}
