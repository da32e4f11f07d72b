//! Muscle fatigue and recovery, two models behind one interface (`shared/docs/fatigue.md`).
//!
//! * [`FatigueModel::ThreeCompartment`] — Xia & Frey-Law (2008), with the rest-recovery
//!   multiplier `r` of Looft et al. (2018). Fractions of motor units active `MA`, resting `MR`,
//!   fatigued `MF` (`MA + MR + MF = 1`), driven by the demanded activation `TL`:
//!   `dMA/dt = C − F·MA`, `dMR/dt = −C + R_r·MF`, `dMF/dt = F·MA − R_r·MF`, with
//!   `C = LD (TL − MA)` if `MA < TL` and `MR > TL − MA`, `C = LD · MR` if `MA < TL` and
//!   `MR ≤ TL − MA`, `C = LR (TL − MA)` if `MA ≥ TL`, and `R_r = r·R` at rest (`TL ≤ 0.01`),
//!   `R` under load. Capacity `1 − MF`. Parameters \[1/s\] from Frey-Law, Looft & Heitsman
//!   (2012): knee `F = 0.0150, R = 0.00149`; ankle `0.00589, 0.00058`; trunk `0.00755,
//!   0.00075`; general `0.0097, 0.00091` (hip muscles); `r = 15`, `LD = LR = 10`.
//! * [`FatigueModel::Ph`] — the paper's Giat, Mizrahi & Levy (1993) pH model, *reconstructed*
//!   (its exact equations could not be found): `dpH/dt = −a (pH − pH_min)/τ_f + (1 − a)
//!   (pH_rest − pH)/τ_r`, capacity `c = clamp(c_min + (1 − c_min)(pH − pH_min)/(pH_rest −
//!   pH_min), c_min, 1)`; `pH_rest = 7.0`, `pH_min = 6.2`, `c_min = 0.27`, `τ_f = 30 s`,
//!   `τ_r = 50 s`. For a constant activation over a step it is solved exactly.
//!
//! Both scale only the active capacity: `f_max,fatigued = f_min + c · (f_max − f_min)`. The
//! documented **fatigability** factor multiplies `F` (three-compartment) or `1/τ_f` (pH);
//! published endurance parameters fatigue slowly, and the paper's visibly lower kick after 20
//! and 50 repetitions needs a factor above 1 — results must say which factor they used.

use serde::{Deserialize, Serialize};

/// Which fatigue model.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FatigueModel {
    /// Xia & Frey-Law three-compartment model (calibrated endurance parameters).
    #[default]
    ThreeCompartment,
    /// The paper's pH model (reconstructed).
    Ph,
}

/// Three-compartment parameters \[1/s\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThreeCompartmentParams {
    /// Fatigue rate F.
    pub fatigue: f64,
    /// Recovery rate R.
    pub recovery: f64,
    /// Rest-recovery multiplier r (dimensionless).
    pub rest_multiplier: f64,
    /// Development gain LD.
    pub development: f64,
    /// Relaxation gain LR.
    pub relaxation: f64,
}

impl ThreeCompartmentParams {
    const fn with(fatigue: f64, recovery: f64) -> Self {
        Self { fatigue, recovery, rest_multiplier: 15.0, development: 10.0, relaxation: 10.0 }
    }
    /// Knee muscles (Frey-Law et al. 2012).
    pub const KNEE: Self = Self::with(0.0150, 0.00149);
    /// Ankle muscles.
    pub const ANKLE: Self = Self::with(0.00589, 0.00058);
    /// Trunk muscles.
    pub const TRUNK: Self = Self::with(0.00755, 0.00075);
    /// General (used for hip muscles).
    pub const GENERAL: Self = Self::with(0.0097, 0.00091);

    /// Endurance time \[s\] of a sustained demand `tl ∈ (0, 1]`: `−ln(1 − R(1 − TL)/(F·TL))/R`,
    /// or `None` if the demand can be held forever (`TL < R/(F + R)`).
    #[must_use]
    pub fn endurance_time(&self, tl: f64) -> Option<f64> {
        let x = self.recovery * (1.0 - tl) / (self.fatigue * tl);
        (x < 1.0).then(|| -(1.0 - x).ln() / self.recovery)
    }
}

/// pH-model parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhParams {
    /// Resting pH.
    pub ph_rest: f64,
    /// pH at full fatigue.
    pub ph_min: f64,
    /// Capacity at `ph_min` (fraction).
    pub capacity_min: f64,
    /// Fatigue time constant τ_f \[s\].
    pub tau_fatigue: f64,
    /// Recovery time constant τ_r \[s\].
    pub tau_recovery: f64,
}

impl Default for PhParams {
    fn default() -> Self {
        Self { ph_rest: 7.0, ph_min: 6.2, capacity_min: 0.27, tau_fatigue: 30.0, tau_recovery: 50.0 }
    }
}

/// A muscle's fatigue state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum FatigueState {
    /// Three-compartment fractions.
    ThreeCompartment {
        /// Active fraction MA.
        active: f64,
        /// Resting fraction MR.
        resting: f64,
        /// Fatigued fraction MF.
        fatigued: f64,
    },
    /// Intracellular pH.
    Ph {
        /// pH.
        ph: f64,
    },
}

impl FatigueState {
    /// A fresh (rested) muscle.
    #[must_use]
    pub fn fresh(model: FatigueModel, ph: &PhParams) -> Self {
        match model {
            FatigueModel::ThreeCompartment => {
                FatigueState::ThreeCompartment { active: 0.0, resting: 1.0, fatigued: 0.0 }
            }
            FatigueModel::Ph => FatigueState::Ph { ph: ph.ph_rest },
        }
    }

    /// The fraction of the active capacity left (1 fresh).
    #[must_use]
    pub fn capacity(&self, ph: &PhParams) -> f64 {
        match *self {
            FatigueState::ThreeCompartment { fatigued, .. } => (1.0 - fatigued).clamp(0.0, 1.0),
            FatigueState::Ph { ph: p } => {
                let c = ph.capacity_min + (1.0 - ph.capacity_min) * (p - ph.ph_min) / (ph.ph_rest - ph.ph_min);
                c.clamp(ph.capacity_min, 1.0)
            }
        }
    }
}

fn three_compartment_rates(
    p: &ThreeCompartmentParams,
    fatigability: f64,
    ma: f64,
    mr: f64,
    mf: f64,
    tl: f64,
) -> [f64; 3] {
    let c = if ma < tl {
        if mr > tl - ma { p.development * (tl - ma) } else { p.development * mr }
    } else {
        p.relaxation * (tl - ma)
    };
    let r = if tl <= 0.01 { p.rest_multiplier * p.recovery } else { p.recovery };
    let f = p.fatigue * fatigability;
    [c - f * ma, -c + r * mf, f * ma - r * mf]
}

/// Advances a fatigue state by `dt` \[s\] under the demanded activation `demand ∈ [0, 1]`
/// (the per-frame problem's activation; 0 at rest). The three-compartment model uses RK4
/// sub-steps of at most 0.02 s and renormalizes `MA + MR + MF = 1`; the pH model is solved
/// exactly for the constant demand.
#[must_use]
pub fn fatigue_step(
    state: &FatigueState,
    three: &ThreeCompartmentParams,
    ph: &PhParams,
    fatigability: f64,
    demand: f64,
    dt: f64,
) -> FatigueState {
    let tl = demand.clamp(0.0, 1.0);
    match *state {
        FatigueState::ThreeCompartment { active, resting, fatigued } => {
            let mut x = [active, resting, fatigued];
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let n = (dt / 0.02).ceil().max(1.0) as usize;
            #[allow(clippy::cast_precision_loss)]
            let h = dt / n as f64;
            for _ in 0..n {
                let k1 = three_compartment_rates(three, fatigability, x[0], x[1], x[2], tl);
                let y = |k: &[f64; 3], s: f64| [x[0] + s * k[0], x[1] + s * k[1], x[2] + s * k[2]];
                let x2 = y(&k1, h / 2.0);
                let k2 = three_compartment_rates(three, fatigability, x2[0], x2[1], x2[2], tl);
                let x3 = y(&k2, h / 2.0);
                let k3 = three_compartment_rates(three, fatigability, x3[0], x3[1], x3[2], tl);
                let x4 = y(&k3, h);
                let k4 = three_compartment_rates(three, fatigability, x4[0], x4[1], x4[2], tl);
                for i in 0..3 {
                    x[i] = (x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])).max(0.0);
                }
                let s = x[0] + x[1] + x[2];
                for v in &mut x {
                    *v /= s;
                }
            }
            FatigueState::ThreeCompartment { active: x[0], resting: x[1], fatigued: x[2] }
        }
        FatigueState::Ph { ph: p } => {
            let kf = tl * fatigability / ph.tau_fatigue;
            let kr = (1.0 - tl) / ph.tau_recovery;
            let k = kf + kr;
            if k <= 0.0 {
                return *state;
            }
            let target = (kf * ph.ph_min + kr * ph.ph_rest) / k;
            FatigueState::Ph { ph: target + (p - target) * (-k * dt).exp() }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sustained_load_fails_at_the_closed_form_endurance_time() {
        let p = ThreeCompartmentParams::GENERAL;
        let ph = PhParams::default();
        for tl in [0.3, 0.5, 0.8] {
            let et = p.endurance_time(tl).unwrap();
            // Hold the demand until the active fraction can no longer follow it.
            let mut s = FatigueState::fresh(FatigueModel::ThreeCompartment, &ph);
            let dt = 0.05;
            let mut t = 0.0;
            loop {
                s = fatigue_step(&s, &p, &ph, 1.0, tl, dt);
                t += dt;
                let FatigueState::ThreeCompartment { active, .. } = s else { unreachable!() };
                if t > 5.0 && active < tl - 1e-3 {
                    break;
                }
                assert!(t < 10.0 * et, "no failure");
            }
            assert!((t - et).abs() < 0.03 * et + 1.0, "TL {tl}: simulated {t} s, closed form {et} s");
            // Frey-Law & Avin (2010): ET = 21.92 TL^-1.98 (general); the model under-predicts at high loads.
            let empirical = 21.92 * tl.powf(-1.98);
            let ratio = et / empirical;
            assert!((0.6..1.5).contains(&ratio), "TL {tl}: model {et} s, empirical {empirical} s");
        }
        assert!(p.endurance_time(0.05).is_none(), "low demands hold forever");
    }

    #[test]
    fn states_stay_in_bounds_and_recover_at_rest() {
        let ph = PhParams::default();
        for model in [FatigueModel::ThreeCompartment, FatigueModel::Ph] {
            let mut s = FatigueState::fresh(model, &ph);
            assert_eq!(s.capacity(&ph), 1.0);
            for k in 0..2000 {
                let demand = if k % 10 < 4 { 0.9 } else { 0.0 };
                s = fatigue_step(&s, &ThreeCompartmentParams::KNEE, &ph, 5.0, demand, 0.1);
                let c = s.capacity(&ph);
                assert!((0.0..=1.0).contains(&c));
                if let FatigueState::ThreeCompartment { active, resting, fatigued } = s {
                    assert!(active >= 0.0 && resting >= 0.0 && fatigued >= 0.0);
                    assert!((active + resting + fatigued - 1.0).abs() < 1e-12);
                }
            }
            let tired = s.capacity(&ph);
            assert!(tired < 0.95, "{model:?} fatigues: {tired}");
            for _ in 0..3000 {
                s = fatigue_step(&s, &ThreeCompartmentParams::KNEE, &ph, 5.0, 0.0, 1.0);
            }
            assert!(s.capacity(&ph) > tired + 0.02, "{model:?} recovers");
        }
    }

    #[test]
    fn ph_step_is_exact_for_a_constant_demand() {
        let ph = PhParams::default();
        let s0 = FatigueState::Ph { ph: 7.0 };
        let one = fatigue_step(&s0, &ThreeCompartmentParams::GENERAL, &ph, 1.0, 0.6, 10.0);
        let mut many = s0;
        for _ in 0..100 {
            many = fatigue_step(&many, &ThreeCompartmentParams::GENERAL, &ph, 1.0, 0.6, 0.1);
        }
        let (FatigueState::Ph { ph: a }, FatigueState::Ph { ph: b }) = (one, many) else { unreachable!() };
        assert!((a - b).abs() < 1e-12);
    }
}
