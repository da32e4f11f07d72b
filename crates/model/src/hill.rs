//! Hill-type muscle capacity with a rigid tendon (the paper's muscle model).
//!
//! A muscle's tendon-direction force is linear in activation `a ∈ [0, 1]`:
//!
//! ```text
//! f(a) = f_min + a · (f_max − f_min),
//! f_min = F₀ · f_PE(l̃) · cos α                (passive, a = 0)
//! f_max = F₀ · (f_L(l̃) · f_V(ṽ) + f_PE(l̃)) · cos α   (a = 1)
//! ```
//!
//! with the rigid tendon fixing the fiber length from the musculotendon length `l_mt`:
//! `l_m = √((l_mt − lₛᵀ)² + (l₀ᴹ sin α₀)²)` (constant fiber thickness), `cos α = (l_mt − lₛᵀ)/l_m`,
//! `l̃ = l_m / l₀ᴹ`, and the fiber velocity `v_m = v_mt cos α`, `ṽ = v_m / (v_max l₀ᴹ)`
//! (positive when lengthening).
//!
//! Two curve families:
//!
//! * [`CurveFamily::Thelen2003`] — Thelen, *J. Biomech. Eng.* 125:70–77 (2003), with the
//!   per-muscle shape factors that gait2392 sets (`KshapeActive`, `KshapePassive`,
//!   `FmaxMuscleStrain`, `Af`, `Flen`). Departures from the paper: (1) the tendon is rigid;
//!   (2) Thelen scales the maximum shortening velocity with activation, `(0.25 + 0.75 a) v_max`,
//!   which would make force nonlinear in `a`; we use the full-activation value `v_max` (so
//!   `f_max` is exactly Thelen's at `a = 1`, and intermediate activations interpolate
//!   linearly); (3) Thelen gives velocity as a function of force; we use its exact inverse,
//!   force as a function of velocity; (4) as in OpenSim's `Thelen2003Muscle`, passive force is
//!   zero below the optimal length. The curves have kinks (force–velocity at `ṽ = 0`, passive at
//!   `l̃ = 1`): they are C⁰ there, not C¹.
//! * [`CurveFamily::DeGroote2016`] — De Groote, Kinney, Rao & Fregly, *Ann. Biomed. Eng.*
//!   44:2922–2936 (2016): smooth (C^∞) curves, constants as OpenSim's `DeGrooteFregly2016Muscle`
//!   carries them. Departure: the force–velocity factor is clamped at zero below `ṽ ≈ −1`.
//!
//! Both families return the derivatives of `f_min` and `f_max` with respect to `l_mt` and
//! `v_mt`, which the spacetime optimizer chains with the moment arms.

use serde::{Deserialize, Serialize};

/// Shape parameters of the Thelen 2003 curves as OpenSim's `Thelen2003Muscle` stores them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThelenParams {
    /// `FmaxTendonStrain` (unused with the rigid tendon; kept for export).
    pub fmax_tendon_strain: f64,
    /// `FmaxMuscleStrain`: passive strain at which passive force equals `F0` (ε₀ᴹ).
    pub fmax_muscle_strain: f64,
    /// `KshapeActive`: width γ of the Gaussian active force–length curve.
    pub kshape_active: f64,
    /// `KshapePassive`: exponential shape factor kᴾᴱ of the passive curve.
    pub kshape_passive: f64,
    /// `Af`: force–velocity shape factor.
    pub af: f64,
    /// `Flen`: maximum normalized lengthening force.
    pub flen: f64,
}

impl Default for ThelenParams {
    /// OpenSim's defaults (also gait2392's values).
    fn default() -> Self {
        Self {
            fmax_tendon_strain: 0.033,
            fmax_muscle_strain: 0.6,
            kshape_active: 0.5,
            kshape_passive: 4.0,
            af: 0.3,
            flen: 1.8,
        }
    }
}

/// Which force–length–velocity curves a muscle uses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CurveFamily {
    /// Thelen 2003 with the model's shape factors (gait2392's own muscle model).
    #[default]
    Thelen2003,
    /// De Groote–Fregly 2016 smooth curves.
    DeGroote2016,
    /// OpenSim's `Millard2012EquilibriumMuscle` curves (quintic Bézier, from the muscle's curve
    /// parameters: [`crate::millard`]); the tendon is rigid here as for the others.
    Millard2012,
}

/// Thelen 2003 curves. Each returns `(value, derivative)`.
pub mod thelen {
    use super::ThelenParams;

    /// Active force–length: `f_L = exp(−(l̃ − 1)² / γ)`, γ = `KshapeActive`.
    #[inline]
    #[must_use]
    pub fn active_force_length(norm_length: f64, p: &ThelenParams) -> (f64, f64) {
        let x = norm_length - 1.0;
        let f = (-x * x / p.kshape_active).exp();
        (f, -2.0 * x / p.kshape_active * f)
    }

    /// Passive force–length: `f_PE = (exp(kᴾᴱ (l̃ − 1)/ε₀) − 1) / (exp(kᴾᴱ) − 1)` for `l̃ > 1`,
    /// zero below.
    #[inline]
    #[must_use]
    pub fn passive_force_length(norm_length: f64, p: &ThelenParams) -> (f64, f64) {
        if norm_length <= 1.0 {
            return (0.0, 0.0);
        }
        let k = p.kshape_passive;
        let e = (k * (norm_length - 1.0) / p.fmax_muscle_strain).exp();
        let denom = k.exp() - 1.0;
        ((e - 1.0) / denom, k / p.fmax_muscle_strain * e / denom)
    }

    /// Force–velocity at full activation, the inverse of Thelen's velocity equation.
    /// `norm_velocity` = fiber velocity / (`v_max` · l₀), positive lengthening.
    /// Shortening: `(1 + ṽ)/(1 − ṽ/A_f)` (zero at and below `ṽ = −1`); lengthening:
    /// `(F_len(1 + k) − 1)/(F_len − 1 + k)`, `k = ṽ (2 + 2/A_f)`, tending to `F_len`.
    #[inline]
    #[must_use]
    pub fn force_velocity(norm_velocity: f64, p: &ThelenParams) -> (f64, f64) {
        let v = norm_velocity;
        if v <= -1.0 {
            (0.0, 0.0)
        } else if v <= 0.0 {
            let den = 1.0 - v / p.af;
            ((1.0 + v) / den, (1.0 + 1.0 / p.af) / (den * den))
        } else {
            let g = 2.0 + 2.0 / p.af;
            let k = v * g;
            let den = p.flen - 1.0 + k;
            let f = (p.flen * (1.0 + k) - 1.0) / den;
            let df = g * (p.flen - 1.0) * (p.flen - 1.0) / (den * den);
            (f, df)
        }
    }
}

/// De Groote–Fregly 2016 curves. Each returns `(value, derivative)`.
pub mod degroote {
    /// Active force–length coefficients `(b1, b2, b3, b4)` of the three Gaussian-like terms
    /// (De Groote et al. 2016, supplementary material).
    const B: [[f64; 4]; 3] = [
        [0.815_067_113_424_354_2, 1.055_033_428_970_575, 0.162_384_573_599_574, 0.063_303_448_465_465],
        [0.433_004_984_392_647, 0.716_775_413_397_76, -0.029_947_116_970_696, 0.200_356_847_296_188],
        [0.1, 1.0, 0.353_553_390_593_274, 0.0],
    ];
    /// Passive curve exponent shape.
    const KPE: f64 = 4.0;
    /// Passive strain at one normalized force.
    const E0: f64 = 0.6;
    /// Normalized length at which the passive force is zero.
    const MIN_NORM_LENGTH: f64 = 0.2;
    /// Force–velocity constants `d1..d4`.
    const D: [f64; 4] = [-0.321_134_612_798_980_8, -8.149, -0.374, 0.882_532_773_324_991_2];

    /// Active force–length: `Σᵢ b1ᵢ exp(−½ ((l̃ − b2ᵢ)/(b3ᵢ + b4ᵢ l̃))²)`.
    #[inline]
    #[must_use]
    pub fn active_force_length(norm_length: f64) -> (f64, f64) {
        let mut f = 0.0;
        let mut df = 0.0;
        for [b1, b2, b3, b4] in B {
            let den = b3 + b4 * norm_length;
            let u = (norm_length - b2) / den;
            let g = b1 * (-0.5 * u * u).exp();
            let du = (b3 + b4 * b2) / (den * den);
            f += g;
            df -= g * u * du;
        }
        (f, df)
    }

    /// Passive force–length: `(exp(kᴾᴱ(l̃ − 1)/ε₀) − c)/(exp(kᴾᴱ) − c)`, `c` making it zero at
    /// `l̃ = 0.2`.
    #[inline]
    #[must_use]
    pub fn passive_force_length(norm_length: f64) -> (f64, f64) {
        let offset = (KPE * (MIN_NORM_LENGTH - 1.0) / E0).exp();
        let denom = KPE.exp() - offset;
        let e = (KPE * (norm_length - 1.0) / E0).exp();
        ((e - offset) / denom, KPE / E0 * e / denom)
    }

    /// Force–velocity: `d1 ln(s + √(s² + 1)) + d4`, `s = d2 ṽ + d3`, clamped at zero.
    #[inline]
    #[must_use]
    pub fn force_velocity(norm_velocity: f64) -> (f64, f64) {
        let s = D[1] * norm_velocity + D[2];
        let r = (s * s + 1.0).sqrt();
        let f = D[0] * (s + r).ln() + D[3];
        if f <= 0.0 { (0.0, 0.0) } else { (f, D[0] * D[1] / r) }
    }
}

/// The parameters of one compiled muscle that capacity needs.
#[derive(Debug, Clone, PartialEq)]
pub struct HillParams {
    /// Peak isometric force F₀ \[N\].
    pub max_isometric_force: f64,
    /// Optimal fiber length l₀ᴹ \[m\].
    pub optimal_fiber_length: f64,
    /// Tendon slack length lₛᵀ \[m\].
    pub tendon_slack_length: f64,
    /// Pennation at optimal length α₀ \[rad\].
    pub pennation_angle_at_optimal: f64,
    /// Maximum contraction velocity \[l₀/s\].
    pub max_contraction_velocity: f64,
    /// Thelen shape factors.
    pub thelen: ThelenParams,
    /// Curve family.
    pub curves: CurveFamily,
    /// The Millard curves when `curves` is [`CurveFamily::Millard2012`] (boxed: 1.2 kB).
    pub millard: Option<Box<crate::millard::MillardCurves>>,
    /// Fiber thickness `l₀ᴹ sin α₀` \[m\], constant under the pennation model (derived: set
    /// by [`HillParams::new`]).
    pub fiber_height: f64,
}

/// What a muscle can do at one length and velocity, in the tendon direction.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Capacity {
    /// Force at zero activation (passive) \[N\].
    pub f_min: f64,
    /// Force at full activation \[N\], ≥ `f_min`.
    pub f_max: f64,
    /// ∂f_min/∂l_mt \[N/m\].
    pub df_min_dlength: f64,
    /// ∂f_max/∂l_mt \[N/m\].
    pub df_max_dlength: f64,
    /// ∂f_max/∂v_mt \[N·s/m\] (f_min does not depend on velocity).
    pub df_max_dspeed: f64,
    /// Normalized fiber length l̃ (dimensionless).
    pub norm_fiber_length: f64,
    /// Normalized fiber velocity ṽ (dimensionless, positive lengthening).
    pub norm_fiber_velocity: f64,
}

impl HillParams {
    /// Parameters with the derived fiber height computed.
    #[must_use]
    pub fn new(
        max_isometric_force: f64,
        optimal_fiber_length: f64,
        tendon_slack_length: f64,
        pennation_angle_at_optimal: f64,
        max_contraction_velocity: f64,
        thelen: ThelenParams,
        curves: CurveFamily,
    ) -> Self {
        Self {
            max_isometric_force,
            optimal_fiber_length,
            tendon_slack_length,
            pennation_angle_at_optimal,
            max_contraction_velocity,
            thelen,
            curves,
            millard: None,
            fiber_height: optimal_fiber_length * pennation_angle_at_optimal.sin(),
        }
    }

    /// The same parameters with the Millard curves of a [`CurveFamily::Millard2012`] muscle.
    #[must_use]
    pub fn with_millard(mut self, curves: crate::millard::MillardCurves) -> Self {
        self.millard = Some(Box::new(curves));
        self
    }

    /// Capacity at musculotendon length `mt_length` \[m\] and lengthening speed `mt_speed` \[m/s\].
    ///
    /// If the musculotendon is shorter than the tendon slack length the fiber cannot carry
    /// force along the tendon and both bounds are zero.
    #[must_use]
    pub fn capacity(&self, mt_length: f64, mt_speed: f64) -> Capacity {
        let l0 = self.optimal_fiber_length;
        let w = mt_length - self.tendon_slack_length;
        if w <= 0.0 {
            return Capacity::default();
        }
        // Fiber geometry under the constant-thickness pennation model.
        let h = self.fiber_height;
        let lm = (w * w + h * h).sqrt();
        let cos_a = w / lm;
        let dcos_dw = (1.0 - cos_a * cos_a) / lm;
        let norm_length = lm / l0;
        let dnl_dl = cos_a / l0;
        let vscale = 1.0 / (self.max_contraction_velocity * l0);
        let norm_velocity = mt_speed * cos_a * vscale;
        let dnv_dl = mt_speed * dcos_dw * vscale;
        let dnv_dv = cos_a * vscale;
        // Curves.
        let ((fl, dfl), (fpe, dfpe), (fv, dfv)) = match self.curves {
            CurveFamily::Thelen2003 => (
                thelen::active_force_length(norm_length, &self.thelen),
                thelen::passive_force_length(norm_length, &self.thelen),
                thelen::force_velocity(norm_velocity, &self.thelen),
            ),
            CurveFamily::DeGroote2016 => (
                degroote::active_force_length(norm_length),
                degroote::passive_force_length(norm_length),
                degroote::force_velocity(norm_velocity),
            ),
            CurveFamily::Millard2012 => match &self.millard {
                Some(c) => (
                    c.active_force_length(norm_length),
                    c.passive_force_length(norm_length),
                    c.force_velocity(norm_velocity),
                ),
                // Compiled models always carry them; a hand-built parameter set without them
                // takes De Groote's curves.
                None => (
                    degroote::active_force_length(norm_length),
                    degroote::passive_force_length(norm_length),
                    degroote::force_velocity(norm_velocity),
                ),
            },
        };
        // Forces along the tendon and their derivatives.
        let f0 = self.max_isometric_force;
        let f_min = f0 * fpe * cos_a;
        let gain = f0 * fl * fv * cos_a;
        let df_min_dlength = f0 * (dfpe * dnl_dl * cos_a + fpe * dcos_dw);
        let dgain_dl = f0 * (dfl * dnl_dl * fv * cos_a + fl * dfv * dnv_dl * cos_a + fl * fv * dcos_dw);
        let dgain_dv = f0 * fl * dfv * dnv_dv * cos_a;
        Capacity {
            f_min,
            f_max: f_min + gain,
            df_min_dlength,
            df_max_dlength: df_min_dlength + dgain_dl,
            df_max_dspeed: dgain_dv,
            norm_fiber_length: norm_length,
            norm_fiber_velocity: norm_velocity,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(curves: CurveFamily) -> HillParams {
        let p = HillParams::new(1000.0, 0.1, 0.2, 0.2, 10.0, ThelenParams::default(), curves);
        if curves == CurveFamily::Millard2012 {
            let d = crate::spec::MillardCurveParams::default();
            p.with_millard(crate::millard::MillardCurves::new(&d.active, &d.velocity, &d.passive).unwrap())
        } else {
            p
        }
    }

    #[test]
    fn thelen_key_points() {
        let p = ThelenParams::default();
        assert_eq!(thelen::active_force_length(1.0, &p), (1.0, 0.0));
        assert!((thelen::active_force_length(1.5, &p).0 - (-0.5_f64).exp()).abs() < 1e-15);
        assert_eq!(thelen::passive_force_length(1.0, &p).0, 0.0);
        // At the strain FmaxMuscleStrain the passive force equals one F0.
        assert!((thelen::passive_force_length(1.6, &p).0 - 1.0).abs() < 1e-14);
        assert_eq!(thelen::force_velocity(0.0, &p).0, 1.0);
        assert_eq!(thelen::force_velocity(-1.0, &p).0, 0.0);
        assert!(thelen::force_velocity(1e6, &p).0 < p.flen);
        assert!((thelen::force_velocity(1e9, &p).0 - p.flen).abs() < 1e-6);
    }

    #[test]
    fn thelen_velocity_inverts_thelens_equation() {
        // Thelen's equation at a = f_L = 1 gives velocity from force; check the round trip.
        let p = ThelenParams::default();
        for &v in &[-0.9, -0.5, -0.1, 0.05, 0.3, 0.8] {
            let f = thelen::force_velocity(v, &p).0;
            let b = if f <= 1.0 { 1.0 + f / p.af } else { (2.0 + 2.0 / p.af) * (p.flen - f) / (p.flen - 1.0) };
            assert!(((f - 1.0) / b - v).abs() < 1e-14, "v = {v}");
        }
    }

    #[test]
    fn degroote_key_points() {
        assert!((degroote::force_velocity(0.0).0 - 1.0).abs() < 1e-4);
        assert!(degroote::force_velocity(-1.0).0 < 1e-3);
        assert!(degroote::passive_force_length(0.2).0.abs() < 1e-15);
        let (fl, _) = degroote::active_force_length(1.0);
        assert!((fl - 1.0).abs() < 0.01, "f_L(1) = {fl}");
    }

    #[test]
    fn curve_derivatives_match_finite_differences() {
        let p = ThelenParams::default();
        let h = 1e-7;
        let check = |f: &dyn Fn(f64) -> (f64, f64), x: f64| {
            let fd = (f(x + h).0 - f(x - h).0) / (2.0 * h);
            assert!((f(x).1 - fd).abs() < 1e-6 * (1.0 + fd.abs()), "x = {x}: {} vs {fd}", f(x).1);
        };
        for &x in &[0.5, 0.8, 1.05, 1.3, 1.7] {
            check(&|l| thelen::active_force_length(l, &p), x);
            check(&|l| thelen::passive_force_length(l, &p), x);
            check(&degroote::active_force_length, x);
            check(&degroote::passive_force_length, x);
        }
        for &v in &[-0.8, -0.3, -0.01, 0.01, 0.4, 2.0] {
            check(&|x| thelen::force_velocity(x, &p), v);
            check(&degroote::force_velocity, v);
        }
    }

    #[test]
    fn capacity_is_ordered_and_its_derivatives_are_right() {
        for curves in [CurveFamily::Thelen2003, CurveFamily::DeGroote2016, CurveFamily::Millard2012] {
            let m = params(curves);
            // Away from Thelen's force–velocity kink at v = 0, where no derivative exists.
            for &(l, v) in &[(0.28, 0.02), (0.31, -0.3), (0.33, 0.2), (0.36, -0.05)] {
                let c = m.capacity(l, v);
                assert!(c.f_max >= c.f_min && c.f_min >= 0.0);
                let h = 1e-7;
                let fd_l = (m.capacity(l + h, v).f_max - m.capacity(l - h, v).f_max) / (2.0 * h);
                let fd_lmin = (m.capacity(l + h, v).f_min - m.capacity(l - h, v).f_min) / (2.0 * h);
                let fd_v = (m.capacity(l, v + h).f_max - m.capacity(l, v - h).f_max) / (2.0 * h);
                assert!((c.df_max_dlength - fd_l).abs() < 1e-4 * (1.0 + fd_l.abs()));
                assert!((c.df_min_dlength - fd_lmin).abs() < 1e-4 * (1.0 + fd_lmin.abs()));
                assert!((c.df_max_dspeed - fd_v).abs() < 1e-4 * (1.0 + fd_v.abs()));
            }
        }
    }

    /// A Millard muscle's capacity uses its own curves: at optimal length and rest the active
    /// curve is 1 and OpenSim's default passive curve 0 (it starts at a strain of 0).
    #[test]
    fn a_millard_muscle_uses_opensim_s_curves() {
        let m = params(CurveFamily::Millard2012);
        let l_mt = m.tendon_slack_length + m.optimal_fiber_length * m.pennation_angle_at_optimal.cos();
        let c = m.capacity(l_mt, 0.0);
        assert!((c.f_max - 1000.0 * 0.2_f64.cos()).abs() < 1e-9, "{}", c.f_max);
        assert!(c.f_min.abs() < 1e-12);
        // At 1.3 optimal lengths OpenSim's default Millard curve differs from De Groote's.
        let l = m.tendon_slack_length + 1.3 * m.optimal_fiber_length;
        let (mil, dg) = (m.capacity(l, 0.0), params(CurveFamily::DeGroote2016).capacity(l, 0.0));
        assert!((mil.f_max - mil.f_min - (dg.f_max - dg.f_min)).abs() > 10.0, "{mil:?} {dg:?}");
    }

    #[test]
    fn isometric_capacity_at_optimal_length_is_f0_cos_alpha0() {
        let m = params(CurveFamily::Thelen2003);
        let l_mt = m.tendon_slack_length + m.optimal_fiber_length * m.pennation_angle_at_optimal.cos();
        let c = m.capacity(l_mt, 0.0);
        assert!((c.norm_fiber_length - 1.0).abs() < 1e-14);
        assert!((c.f_max - 1000.0 * 0.2_f64.cos()).abs() < 1e-9);
        assert_eq!(c.f_min, 0.0);
        assert_eq!(m.capacity(0.1, 0.0), Capacity::default());
    }
}
