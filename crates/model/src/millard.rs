//! OpenSim 4.6's Millard 2012 muscle curves: `ActiveForceLengthCurve`, `ForceVelocityCurve` and
//! `FiberForceLengthCurve`, the three curves of `Millard2012EquilibriumMuscle`, built from their
//! properties the way OpenSim's `SmoothSegmentedFunctionFactory` builds them and evaluated the
//! way its `SmoothSegmentedFunction` evaluates them.
//!
//! # The curves
//!
//! Each curve is a chain of quintic Bézier sections in the plane ([`SegmentedCurve`]): section
//! `i` is the point `(X_i(u), Y_i(u))`, `u ∈ [0, 1]`, of two quintic Bernstein polynomials with
//! six control points each. Every section is a *corner*: it runs from one point with a given
//! slope to another point with another slope, its control points lying on the two tangent
//! lines (the two inner pairs coincide, at the fraction `c = 0.1 + 0.8 · curviness` of the way
//! from each end point to the lines' intersection). Consecutive sections share their end
//! point and slope, so a curve is C¹ (and in general not C² at the joints). To evaluate `y(x)`
//! the section holding `x` is found, `X_i(u) = x` is solved for `u`, and `y = Y_i(u)`,
//! `dy/dx = Y_i'(u) / X_i'(u)`, `d²y/dx² = (Y_i'' X_i' − Y_i' X_i'') / X_i'³`. Outside its
//! domain a curve continues along its end tangent lines (linear extrapolation; zero second
//! derivative).
//!
//! * **Active force–length** ([`ActiveForceLengthParams`]), normalized fiber length
//!   `l̃ = l_m / l₀ᴹ` → force multiplier; five sections over
//!   `[min_norm_active_fiber_length, max_norm_active_fiber_length]`: the steep ascending limb,
//!   the shallow ascending limb of slope `shallow_ascending_slope` (from
//!   `transition_norm_fiber_length`), the plateau (value 1, slope 0 at `l̃ = 1`) and the
//!   descending limb; the value is `minimum_value` at both ends and outside. Curviness is fixed
//!   at 1 (`c = 0.9`), as in OpenSim.
//! * **Force–velocity** ([`ForceVelocityParams`]), normalized fiber velocity → force
//!   multiplier; four sections over `[−1, 1]` through `(−1, 0)`, `(−0.9, ·)`, `(0, 1)`,
//!   `(0.9, ·)` and `(1, max_eccentric_velocity_force_multiplier)`.
//! * **Fiber (passive) force–length** ([`FiberForceLengthParams`]), `l̃` → passive force
//!   multiplier; two sections over `[1 + strain_at_zero_force, 1 + strain_at_one_norm_force]`,
//!   zero (slope 0) below and slope `stiffness_at_one_norm_force` above.
//!
//! **Velocity convention.** The force–velocity argument is OpenSim's `normFiberVelocity`:
//! `ṽ = v_m / (v_max · l₀ᴹ)` with lengthening (eccentric) *positive*; `ṽ = −1` is the maximum
//! shortening velocity (force 0 with the default `concentric_slope_at_vmax = 0`), `ṽ = 0` is
//! isometric (force 1). This is the convention of [`crate::hill`] as well.
//!
//! Units: all arguments and values are dimensionless (lengths per optimal fiber length,
//! velocities per maximum contraction velocity, forces per maximum isometric force); slopes are
//! per unit of the normalized argument.
//!
//! # Agreement with OpenSim
//!
//! Against OpenSim 4.6 (`tests/golden/golden_millard_curves.csv`, written by
//! `tools/golden/gen_millard_golden.py`: seven parameter sets, namely the defaults, the set all
//! 80 muscles of Rajagopal 2016 share, three muscles of Rajagopal–Lai–Uhlrich 2023 and two
//! hand-picked sets, at 1267 points inside and outside the domains) values agree to 6.7e-14
//! and first derivatives to 2.7e-13. The construction (parameter checks and control points)
//! follows OpenSim's arithmetic operation for operation; the evaluation does not have to:
//! OpenSim solves `X(u) = x` by Newton's method from a cubic-spline guess and stops once
//! `|X(u) − x| ≤ 100 ε` (≈ 2.2e-14), then evaluates power-basis polynomials. Here a
//! safeguarded Newton iteration (bisection fallback inside the bracket `[0, 1]`, started from
//! linear interpolation) runs to full double precision and the Bernstein form is evaluated
//! directly. The remaining differences are OpenSim's error: at the four worst golden points
//! 40-digit arithmetic on the same control points puts this module within 1e-15 (values) and
//! 1.1e-14 (slopes) and OpenSim up to 6.6e-14 and 2.7e-13 away.
//!
//! Departures, all for inputs OpenSim does not handle well:
//! * a NaN argument gives NaN value and derivatives (OpenSim returns NaN for the value but the
//!   right-hand slope for the derivative); `±∞` gives the extrapolation line's value (the end
//!   value itself where the end slope is zero, where OpenSim's `0 · ∞` gives NaN);
//! * a section whose `x` control points are not non-decreasing (so that `y` is not a function
//!   of `x`; possible only for extreme parameters that OpenSim's own checks let through) is
//!   rejected when the curve is built, rather than evaluated to an iteration-dependent value.
//!
//! Invalid parameters (OpenSim throws from its constructors) are [`ModelError`]s here; NaN
//! parameters fail the same checks. Evaluation never allocates and never panics.
//!
//! ```
//! use sinew_model::millard::{
//!     ActiveForceLengthParams, FiberForceLengthParams, ForceVelocityParams, MillardCurves,
//! };
//!
//! let curves = MillardCurves::new(
//!     &ActiveForceLengthParams::default(),
//!     &ForceVelocityParams::default(),
//!     &FiberForceLengthParams::default(),
//! )
//! .unwrap();
//! assert!((curves.active_force_length(1.0).0 - 1.0).abs() < 1e-15);
//! assert!((curves.force_velocity(0.0).0 - 1.0).abs() < 1e-15);
//! assert_eq!(curves.force_velocity(-1.0).0, 0.0);
//! assert_eq!(curves.passive_force_length(1.0), (0.0, 0.0));
//! ```

use serde::{Deserialize, Serialize};

use crate::ModelError;

/// `sqrt(f64::EPSILON)`: OpenSim's `rootEPS`, used for the parallel-slope test of a corner and
/// the spacing test of the active force–length lengths.
const ROOT_EPS: f64 = 1.490_116_119_384_765_6e-8;

/// Maps OpenSim's `curviness ∈ [0, 1]` to the corner control-point fraction `c ∈ [0.1, 0.9]`.
#[inline]
fn scale_curviness(curviness: f64) -> f64 {
    0.1 + 0.8 * curviness
}

// =================================================================================================
// Segmented quintic Bézier curve
// =================================================================================================

/// A C¹ curve `y(x)` made of `N` quintic Bézier sections (OpenSim's `SmoothSegmentedFunction`),
/// extended beyond its domain by its end tangent lines. Plain data (`Copy`, fixed-size arrays):
/// a muscle can hold it by value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentedCurve<const N: usize> {
    /// `x` control points of each section.
    px: [[f64; 6]; N],
    /// `y` control points of each section.
    py: [[f64; 6]; N],
    /// Domain start (the first section's first `x` control point).
    x0: f64,
    /// Domain end (the last section's last `x` control point).
    x1: f64,
    /// Value at `x0`, start of the left extrapolation line.
    y0: f64,
    /// Value at `x1`, start of the right extrapolation line.
    y1: f64,
    /// Slope of the left extrapolation line.
    dydx0: f64,
    /// Slope of the right extrapolation line.
    dydx1: f64,
}

/// Control points of one corner section: `x` and `y`, six each.
type Corner = ([f64; 6], [f64; 6]);

/// OpenSim's `calcQuinticBezierCornerControlPoints`: the section from `(x0, y0)` with slope
/// `dydx0` to `(x1, y1)` with slope `dydx1`, control-point fraction `c` (already scaled).
/// Fails when the tangent lines do not form a "C"-shaped corner (the distance between the two
/// points must exceed each point's distance to the lines' intersection).
fn corner(p0: (f64, f64, f64), p1: (f64, f64, f64), c: f64, element: &str) -> Result<Corner, ModelError> {
    let (x0, y0, dydx0) = p0;
    let (x1, y1, dydx1) = p1;
    let xc = if (dydx0 - dydx1).abs() > ROOT_EPS {
        (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    } else {
        (x1 + x0) / 2.0
    };
    let yc = (xc - x1) * dydx1 + y1;
    let (xcx0, ycy0, xcx1, ycy1) = (xc - x0, yc - y0, xc - x1, yc - y1);
    let (x0x1, y0y1) = (x1 - x0, y1 - y0);
    let a = xcx0 * xcx0 + ycy0 * ycy0;
    let b = xcx1 * xcx1 + ycy1 * ycy1;
    let d = x0x1 * x0x1 + y0y1 * y0y1;
    if !(d > a && d > b) {
        return Err(ModelError::InvalidFunction {
            element: element.to_string(),
            reason: format!(
                "the corner from ({x0}, {y0}) with slope {dydx0} to ({x1}, {y1}) with slope {dydx1} \
                 is not C-shaped (its tangent lines meet outside the two points' reach)"
            ),
        });
    }
    let (x0m, y0m) = (x0 + c * xcx0, y0 + c * ycy0);
    let (x1m, y1m) = (x1 + c * xcx1, y1 + c * ycy1);
    Ok(([x0, x0m, x0m, x1m, x1m, x1], [y0, y0m, y0m, y1m, y1m, y1]))
}

/// Bernstein basis of degree `n ≤ 5` at `u`, scaled by the binomial coefficients, in `out[..=n]`.
#[inline]
fn bernstein(u: f64, n: usize, out: &mut [f64; 6]) {
    const BINOM: [[f64; 6]; 6] = [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, 2.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 3.0, 3.0, 1.0, 0.0, 0.0],
        [1.0, 4.0, 6.0, 4.0, 1.0, 0.0],
        [1.0, 5.0, 10.0, 10.0, 5.0, 1.0],
    ];
    let v = 1.0 - u;
    let mut upow = [1.0; 6];
    let mut vpow = [1.0; 6];
    for k in 1..=n {
        upow[k] = upow[k - 1] * u;
        vpow[k] = vpow[k - 1] * v;
    }
    for k in 0..=n {
        out[k] = BINOM[n][k] * upow[k] * vpow[n - k];
    }
}

/// Value, first and second `u`-derivatives of the quintic Bézier polynomial with control
/// points `p` at `u`.
#[inline]
fn bezier(p: &[f64; 6], u: f64) -> (f64, f64, f64) {
    let mut b = [0.0; 6];
    bernstein(u, 5, &mut b);
    let mut val = 0.0;
    for k in 0..6 {
        val += b[k] * p[k];
    }
    bernstein(u, 4, &mut b);
    let mut d1 = 0.0;
    for k in 0..5 {
        d1 += b[k] * (p[k + 1] - p[k]);
    }
    bernstein(u, 3, &mut b);
    let mut d2 = 0.0;
    for k in 0..4 {
        d2 += b[k] * (p[k + 2] - 2.0 * p[k + 1] + p[k]);
    }
    (val, 5.0 * d1, 20.0 * d2)
}

/// Value and first `u`-derivative only (the solve's inner loop).
#[inline]
fn bezier_d1(p: &[f64; 6], u: f64) -> (f64, f64) {
    let mut b = [0.0; 6];
    bernstein(u, 5, &mut b);
    let mut val = 0.0;
    for k in 0..6 {
        val += b[k] * p[k];
    }
    bernstein(u, 4, &mut b);
    let mut d1 = 0.0;
    for k in 0..5 {
        d1 += b[k] * (p[k + 1] - p[k]);
    }
    (val, 5.0 * d1)
}

/// Solves `X(u) = x` for `u ∈ [0, 1]`, `X` non-decreasing with `X(0) ≤ x ≤ X(1)`: Newton's
/// method kept inside a shrinking bracket (bisection when a step would leave it or the slope
/// vanishes), to full double precision. At most 100 iterations (bisection alone reaches the
/// double spacing of `[0, 1]` in fewer), so it always terminates.
fn solve_u(p: &[f64; 6], x: f64) -> f64 {
    let (xa, xb) = (p[0], p[5]);
    if x <= xa {
        return 0.0;
    }
    if x >= xb {
        return 1.0;
    }
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    let mut u = (x - xa) / (xb - xa);
    for _ in 0..100 {
        let (xv, dx) = bezier_d1(p, u);
        let f = xv - x;
        if f == 0.0 {
            return u;
        }
        if f < 0.0 {
            lo = u;
        } else {
            hi = u;
        }
        let newton = u - f / dx;
        let next = if dx > 0.0 && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        if (next - u).abs() <= 2.0 * f64::EPSILON * u.abs().max(f64::MIN_POSITIVE) || hi - lo <= f64::EPSILON * hi {
            return next;
        }
        u = next;
    }
    u
}

impl<const N: usize> SegmentedCurve<N> {
    /// Assembles a curve from its sections and end data (OpenSim's `SmoothSegmentedFunction`
    /// constructor); checks that every section's `x` control points are non-decreasing.
    #[allow(clippy::too_many_arguments)]
    fn from_corners(
        corners: [Corner; N],
        x0: f64,
        x1: f64,
        y0: f64,
        y1: f64,
        dydx0: f64,
        dydx1: f64,
        element: &str,
    ) -> Result<Self, ModelError> {
        let mut px = [[0.0; 6]; N];
        let mut py = [[0.0; 6]; N];
        for (i, (cx, cy)) in corners.iter().enumerate() {
            if !(cx.windows(2).all(|w| w[0] <= w[1]) && cx[0] < cx[5]) {
                return Err(ModelError::InvalidFunction {
                    element: element.to_string(),
                    reason: format!(
                        "section {i} folds back in x (control points {cx:?}): the curve would not be a \
                         function of its argument"
                    ),
                });
            }
            px[i] = *cx;
            py[i] = *cy;
        }
        Ok(Self { px, py, x0, x1, y0, y1, dydx0, dydx1 })
    }

    /// The domain `[x0, x1]` covered by the Bézier sections (OpenSim's `getCurveDomain`);
    /// outside it the curve is linear.
    #[must_use]
    pub fn domain(&self) -> (f64, f64) {
        (self.x0, self.x1)
    }

    /// The sections' control points, `x` and `y`, one row of six per section (for plotting
    /// and inspection).
    #[must_use]
    pub fn control_points(&self) -> (&[[f64; 6]; N], &[[f64; 6]; N]) {
        (&self.px, &self.py)
    }

    /// Value `y(x)` and derivative `dy/dx` (OpenSim's `calcValue(x)` and
    /// `calcDerivative(x, 1)`). NaN in gives NaN out.
    #[inline]
    #[must_use]
    pub fn value_and_derivative(&self, x: f64) -> (f64, f64) {
        let (y, d1, _) = self.eval(x, false);
        (y, d1)
    }

    /// Value, first and second derivative (OpenSim's `calcDerivative(x, 2)` for the last).
    /// The second derivative is discontinuous where sections join and at the domain ends.
    #[inline]
    #[must_use]
    pub fn value_and_derivatives(&self, x: f64) -> (f64, f64, f64) {
        self.eval(x, true)
    }

    fn eval(&self, x: f64, second: bool) -> (f64, f64, f64) {
        if x.is_nan() || N == 0 {
            return (f64::NAN, f64::NAN, f64::NAN);
        }
        if x < self.x0 {
            return (line(self.y0, self.dydx0, x - self.x0), self.dydx0, 0.0);
        }
        if x > self.x1 {
            return (line(self.y1, self.dydx1, x - self.x1), self.dydx1, 0.0);
        }
        // OpenSim's calcIndex: the first section with x < its end (the last one at x1 itself).
        let mut i = N - 1;
        for (k, s) in self.px.iter().enumerate() {
            if x < s[5] {
                i = k;
                break;
            }
        }
        let u = solve_u(&self.px[i], x);
        if second {
            let (_, dx, ddx) = bezier(&self.px[i], u);
            let (y, dy, ddy) = bezier(&self.py[i], u);
            (y, dy / dx, (ddy * dx - dy * ddx) / (dx * dx * dx))
        } else {
            let (_, dx) = bezier_d1(&self.px[i], u);
            let (y, dy) = bezier_d1(&self.py[i], u);
            (y, dy / dx, 0.0)
        }
    }
}

/// `y + slope · dx`, with a zero slope giving `y` even for infinite `dx`.
#[inline]
fn line(y: f64, slope: f64, dx: f64) -> f64 {
    if slope == 0.0 { y } else { y + slope * dx }
}

// =================================================================================================
// Parameters and construction
// =================================================================================================

/// `ActiveForceLengthCurve`'s properties (OpenSim's names). Lengths are normalized fiber
/// lengths `l_m / l₀ᴹ`; the slope is per unit normalized length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActiveForceLengthParams {
    /// Where the steep ascending limb starts (the curve's domain start); `≥ 0`.
    pub min_norm_active_fiber_length: f64,
    /// Where the steep ascending limb turns into the shallow one.
    pub transition_norm_fiber_length: f64,
    /// Where the descending limb ends (the domain end).
    pub max_norm_active_fiber_length: f64,
    /// Slope of the shallow ascending limb; `0 ≤ slope < (1 − minimum_value)/(1 − transition)`.
    pub shallow_ascending_slope: f64,
    /// Value at both domain ends and beyond; `≥ 0`.
    pub minimum_value: f64,
}

impl Default for ActiveForceLengthParams {
    /// OpenSim 4.6's defaults: 0.47 − 0.0259, 0.73, 1.8123, 0.8616, 0.1.
    fn default() -> Self {
        Self {
            min_norm_active_fiber_length: 0.47 - 0.0259,
            transition_norm_fiber_length: 0.73,
            max_norm_active_fiber_length: 1.8123,
            shallow_ascending_slope: 0.8616,
            minimum_value: 0.1,
        }
    }
}

/// `ForceVelocityCurve`'s properties (OpenSim's names). Slopes are force multiplier per unit
/// normalized velocity `v_m / (v_max l₀ᴹ)` (lengthening positive).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ForceVelocityParams {
    /// Slope at `ṽ = −1` (and of the extrapolation below); `0 ≤ · < 1`.
    pub concentric_slope_at_vmax: f64,
    /// Slope at `ṽ = −0.9`; `concentric_slope_at_vmax < · ≤ 1`.
    pub concentric_slope_near_vmax: f64,
    /// Slope at `ṽ = 0`; `> 1`.
    pub isometric_slope: f64,
    /// Slope at `ṽ = 1` (and of the extrapolation above); `0 ≤ · < multiplier − 1`.
    pub eccentric_slope_at_vmax: f64,
    /// Slope at `ṽ = 0.9`; `eccentric_slope_at_vmax ≤ · < multiplier − 1`.
    pub eccentric_slope_near_vmax: f64,
    /// Force multiplier at `ṽ = 1`; `> 1`.
    pub max_eccentric_velocity_force_multiplier: f64,
    /// Curviness of the shortening half, `[0, 1]`.
    pub concentric_curviness: f64,
    /// Curviness of the lengthening half, `[0, 1]`.
    pub eccentric_curviness: f64,
}

impl Default for ForceVelocityParams {
    /// OpenSim 4.6's defaults: 0, 0.25, 5, 0, 0.15, 1.4, 0.6, 0.9.
    fn default() -> Self {
        Self {
            concentric_slope_at_vmax: 0.0,
            concentric_slope_near_vmax: 0.25,
            isometric_slope: 5.0,
            eccentric_slope_at_vmax: 0.0,
            eccentric_slope_near_vmax: 0.15,
            max_eccentric_velocity_force_multiplier: 1.4,
            concentric_curviness: 0.6,
            eccentric_curviness: 0.9,
        }
    }
}

/// `FiberForceLengthCurve`'s properties (OpenSim's names). Strains are `l̃ − 1`; stiffnesses
/// are force multiplier per unit normalized length. The last three are OpenSim's optional
/// properties: set all three or none (then OpenSim's rule fills them, see
/// [`FiberForceLengthParams::in_use`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FiberForceLengthParams {
    /// Fiber strain where the passive force starts (the domain start is `1 + ·`).
    pub strain_at_zero_force: f64,
    /// Fiber strain where the passive force is one (the domain end is `1 + ·`).
    pub strain_at_one_norm_force: f64,
    /// Slope of the low-force "foot"; `0 < · < 1/(e₁ − e₀)`.
    #[serde(default)]
    pub stiffness_at_low_force: Option<f64>,
    /// Slope at one normalized force (and of the extrapolation above); `> 1/(e₁ − e₀)`.
    #[serde(default)]
    pub stiffness_at_one_norm_force: Option<f64>,
    /// Curviness, `[0, 1]`.
    #[serde(default)]
    pub curviness: Option<f64>,
}

impl Default for FiberForceLengthParams {
    /// OpenSim 4.6's defaults: strains 0 and 0.7, optional properties unset.
    fn default() -> Self {
        Self {
            strain_at_zero_force: 0.0,
            strain_at_one_norm_force: 0.7,
            stiffness_at_low_force: None,
            stiffness_at_one_norm_force: None,
            curviness: None,
        }
    }
}

/// `Err(InvalidValue)` unless `ok` (written so that NaN fails every check).
fn check(ok: bool, element: &str, field: &'static str, value: f64, expected: &'static str) -> Result<(), ModelError> {
    if ok { Ok(()) } else { Err(ModelError::InvalidValue { element: element.to_string(), field, value, expected }) }
}

const ACTIVE: &str = "ActiveForceLengthCurve";
const VELOCITY: &str = "ForceVelocityCurve";
const PASSIVE: &str = "FiberForceLengthCurve";

impl ActiveForceLengthParams {
    /// Builds the curve (`SmoothSegmentedFunctionFactory::createFiberActiveForceLengthCurve`
    /// with the optimal length 1 and curviness 1), checking OpenSim's conditions.
    ///
    /// # Errors
    /// [`ModelError::InvalidValue`] for lengths not increasing by more than `√ε` from
    /// `min ≥ 0` through `transition` and 1 to `max`, a negative `minimum_value` or a slope
    /// outside its range; [`ModelError::InvalidFunction`] if a section is not a proper corner.
    pub fn curve(&self) -> Result<SegmentedCurve<5>, ModelError> {
        let x0 = self.min_norm_active_fiber_length;
        let x1 = self.transition_norm_fiber_length;
        let x2 = 1.0;
        let x3 = self.max_norm_active_fiber_length;
        let ylow = self.minimum_value;
        let dydx = self.shallow_ascending_slope;
        // OpenSim checks the four lengths in one condition; split here to name the culprit.
        const ORDER: &str = "0 <= min_norm_active_fiber_length < transition_norm_fiber_length < 1 \
                             < max_norm_active_fiber_length, each step more than sqrt(eps)";
        check(x0 >= 0.0, ACTIVE, "min_norm_active_fiber_length", x0, ORDER)?;
        check(x1 > x0 + ROOT_EPS && x2 > x1 + ROOT_EPS, ACTIVE, "transition_norm_fiber_length", x1, ORDER)?;
        check(x3 > x2 + ROOT_EPS, ACTIVE, "max_norm_active_fiber_length", x3, ORDER)?;
        check(ylow >= 0.0, ACTIVE, "minimum_value", ylow, ">= 0")?;
        let upper = (1.0 - ylow) / (x2 - x1);
        check(
            dydx >= 0.0 && dydx < upper,
            ACTIVE,
            "shallow_ascending_slope",
            dydx,
            ">= 0 and < (1 - minimum_value)/(1 - transition_norm_fiber_length)",
        )?;
        let c = scale_curviness(1.0);
        // Shoulder half-width and the joints of the five corners.
        let x_delta = 0.05 * x2;
        let xs = x2 - x_delta;
        let y0 = 0.0;
        let y1 = 1.0 - dydx * (xs - x1);
        let dydx01 = 1.25 * (y1 - y0) / (x1 - x0);
        let x01 = x0 + 0.5 * (x1 - x0);
        let y01 = y0 + 0.5 * (y1 - y0);
        let x1s = x1 + 0.5 * (xs - x1);
        let y1s = y1 + 0.5 * (1.0 - y1);
        let (y2, y3) = (1.0, 0.0);
        let x23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta));
        let y23 = y2 + 0.5 * (y3 - y2);
        let dydx23 = (y3 - y2) / ((x3 - x_delta) - (x2 + x_delta));
        let corners = [
            corner((x0, ylow, 0.0), (x01, y01, dydx01), c, ACTIVE)?,
            corner((x01, y01, dydx01), (x1s, y1s, dydx), c, ACTIVE)?,
            corner((x1s, y1s, dydx), (x2, y2, 0.0), c, ACTIVE)?,
            corner((x2, y2, 0.0), (x23, y23, dydx23), c, ACTIVE)?,
            corner((x23, y23, dydx23), (x3, ylow, 0.0), c, ACTIVE)?,
        ];
        SegmentedCurve::from_corners(corners, x0, x3, ylow, ylow, 0.0, 0.0, ACTIVE)
    }
}

impl ForceVelocityParams {
    /// Builds the curve (`SmoothSegmentedFunctionFactory::createFiberForceVelocityCurve`),
    /// checking OpenSim's conditions.
    ///
    /// # Errors
    /// [`ModelError::InvalidValue`] for a parameter outside the range its field documents;
    /// [`ModelError::InvalidFunction`] if a section is not a proper corner.
    pub fn curve(&self) -> Result<SegmentedCurve<4>, ModelError> {
        let fmax_e = self.max_eccentric_velocity_force_multiplier;
        let dydx_c = self.concentric_slope_at_vmax;
        let dydx_near_c = self.concentric_slope_near_vmax;
        let dydx_iso = self.isometric_slope;
        let dydx_e = self.eccentric_slope_at_vmax;
        let dydx_near_e = self.eccentric_slope_near_vmax;
        let (conc, ecc) = (self.concentric_curviness, self.eccentric_curviness);
        check(fmax_e > 1.0, VELOCITY, "max_eccentric_velocity_force_multiplier", fmax_e, "> 1")?;
        check((0.0..1.0).contains(&dydx_c), VELOCITY, "concentric_slope_at_vmax", dydx_c, ">= 0 and < 1")?;
        check(
            dydx_near_c > dydx_c && dydx_near_c <= 1.0,
            VELOCITY,
            "concentric_slope_near_vmax",
            dydx_near_c,
            "> concentric_slope_at_vmax and <= 1",
        )?;
        check(dydx_iso > 1.0, VELOCITY, "isometric_slope", dydx_iso, "> 1")?;
        check(
            dydx_e >= 0.0 && dydx_e < fmax_e - 1.0,
            VELOCITY,
            "eccentric_slope_at_vmax",
            dydx_e,
            ">= 0 and < max_eccentric_velocity_force_multiplier - 1",
        )?;
        check(
            dydx_near_e >= dydx_e && dydx_near_e < fmax_e - 1.0,
            VELOCITY,
            "eccentric_slope_near_vmax",
            dydx_near_e,
            ">= eccentric_slope_at_vmax and < max_eccentric_velocity_force_multiplier - 1",
        )?;
        check((0.0..=1.0).contains(&conc), VELOCITY, "concentric_curviness", conc, "in [0, 1]")?;
        check((0.0..=1.0).contains(&ecc), VELOCITY, "eccentric_curviness", ecc, "in [0, 1]")?;
        let (c_c, c_e) = (scale_curviness(conc), scale_curviness(ecc));
        let (xc, yc) = (-1.0, 0.0);
        let x_near_c = -0.9;
        let y_near_c = yc + 0.5 * dydx_near_c * (x_near_c - xc) + 0.5 * dydx_c * (x_near_c - xc);
        let (x_iso, y_iso) = (0.0, 1.0);
        let (xe, ye) = (1.0, fmax_e);
        let x_near_e = 0.9;
        let y_near_e = ye + 0.5 * dydx_near_e * (x_near_e - xe) + 0.5 * dydx_e * (x_near_e - xe);
        let corners = [
            corner((xc, yc, dydx_c), (x_near_c, y_near_c, dydx_near_c), c_c, VELOCITY)?,
            corner((x_near_c, y_near_c, dydx_near_c), (x_iso, y_iso, dydx_iso), c_c, VELOCITY)?,
            corner((x_iso, y_iso, dydx_iso), (x_near_e, y_near_e, dydx_near_e), c_e, VELOCITY)?,
            corner((x_near_e, y_near_e, dydx_near_e), (xe, ye, dydx_e), c_e, VELOCITY)?,
        ];
        SegmentedCurve::from_corners(corners, xc, xe, yc, ye, dydx_c, dydx_e, VELOCITY)
    }
}

impl FiberForceLengthParams {
    /// The optional properties OpenSim builds the curve with, `(stiffness_at_low_force,
    /// stiffness_at_one_norm_force, curviness)`: the set values when all three are set; when
    /// none is, OpenSim 4.6's fill rule `(0.2, 2/(e₁ − e₀), 0.75)` (`e` the two strains).
    ///
    /// # Errors
    /// [`ModelError::InvalidValue`] when only some of the three are set (OpenSim refuses that
    /// too).
    pub fn in_use(&self) -> Result<(f64, f64, f64), ModelError> {
        match (self.stiffness_at_low_force, self.stiffness_at_one_norm_force, self.curviness) {
            (Some(k_low), Some(k_iso), Some(c)) => Ok((k_low, k_iso, c)),
            (None, None, None) => Ok((0.2, 2.0 / (self.strain_at_one_norm_force - self.strain_at_zero_force), 0.75)),
            _ => Err(ModelError::InvalidValue {
                element: PASSIVE.to_string(),
                field: "stiffness_at_low_force/stiffness_at_one_norm_force/curviness",
                value: f64::NAN,
                expected: "all three optional properties set, or none",
            }),
        }
    }

    /// Builds the curve (`SmoothSegmentedFunctionFactory::createFiberForceLengthCurve` with
    /// the values of [`Self::in_use`]), checking OpenSim's conditions.
    ///
    /// # Errors
    /// [`ModelError::InvalidValue`] for strains not increasing, `k_iso ≤ 1/(e₁ − e₀)`,
    /// `k_low` outside `(0, 1/(e₁ − e₀))`, curviness outside `[0, 1]` or a partial set of
    /// optional properties; [`ModelError::InvalidFunction`] if a section is not a proper corner.
    pub fn curve(&self) -> Result<SegmentedCurve<2>, ModelError> {
        let (k_low, k_iso, curviness) = self.in_use()?;
        let e_zero = self.strain_at_zero_force;
        let e_iso = self.strain_at_one_norm_force;
        check(e_iso > e_zero, PASSIVE, "strain_at_one_norm_force", e_iso, "> strain_at_zero_force")?;
        check(
            k_iso > 1.0 / (e_iso - e_zero),
            PASSIVE,
            "stiffness_at_one_norm_force",
            k_iso,
            "> 1/(strain_at_one_norm_force - strain_at_zero_force)",
        )?;
        check(
            k_low > 0.0 && k_low < 1.0 / (e_iso - e_zero),
            PASSIVE,
            "stiffness_at_low_force",
            k_low,
            "> 0 and < 1/(strain_at_one_norm_force - strain_at_zero_force)",
        )?;
        check((0.0..=1.0).contains(&curviness), PASSIVE, "curviness", curviness, "in [0, 1]")?;
        let c = scale_curviness(curviness);
        let (x_zero, y_zero) = (1.0 + e_zero, 0.0);
        let (x_iso, y_iso) = (1.0 + e_iso, 1.0);
        // std::min(a, b) returns a unless b < a.
        let (da, db) = (0.1 * (1.0 / k_iso), 0.1 * (x_iso - x_zero));
        let delta_x = if db < da { db } else { da };
        let x_low = x_zero + delta_x;
        let x_foot = x_zero + 0.5 * (x_low - x_zero);
        let y_foot = 0.0;
        let y_low = y_foot + k_low * (x_low - x_foot);
        let corners = [
            corner((x_zero, y_zero, 0.0), (x_low, y_low, k_low), c, PASSIVE)?,
            corner((x_low, y_low, k_low), (x_iso, y_iso, k_iso), c, PASSIVE)?,
        ];
        SegmentedCurve::from_corners(corners, x_zero, x_iso, y_zero, y_iso, 0.0, k_iso, PASSIVE)
    }
}

// =================================================================================================
// A muscle's three curves
// =================================================================================================

/// The three curves of one `Millard2012EquilibriumMuscle`: 1200 bytes of plain data, no heap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MillardCurves {
    active: SegmentedCurve<5>,
    velocity: SegmentedCurve<4>,
    passive: SegmentedCurve<2>,
}

impl MillardCurves {
    /// Builds the three curves from their OpenSim properties.
    ///
    /// # Errors
    /// The first error of [`ActiveForceLengthParams::curve`], [`ForceVelocityParams::curve`]
    /// and [`FiberForceLengthParams::curve`], in that order.
    pub fn new(
        active: &ActiveForceLengthParams,
        velocity: &ForceVelocityParams,
        passive: &FiberForceLengthParams,
    ) -> Result<Self, ModelError> {
        Ok(Self { active: active.curve()?, velocity: velocity.curve()?, passive: passive.curve()? })
    }

    /// Active force–length multiplier and its derivative with respect to the normalized fiber
    /// length `l̃ = l_m / l₀ᴹ` (OpenSim's `ActiveForceLengthCurve::calcValue` and
    /// `calcDerivative(l̃, 1)`). NaN in gives NaN out.
    #[inline]
    #[must_use]
    pub fn active_force_length(&self, norm_length: f64) -> (f64, f64) {
        self.active.value_and_derivative(norm_length)
    }

    /// Force–velocity multiplier and its derivative with respect to the normalized fiber
    /// velocity `ṽ = v_m / (v_max l₀ᴹ)`, lengthening positive, `−1` at maximum shortening
    /// (OpenSim's `ForceVelocityCurve`). NaN in gives NaN out.
    #[inline]
    #[must_use]
    pub fn force_velocity(&self, norm_velocity: f64) -> (f64, f64) {
        self.velocity.value_and_derivative(norm_velocity)
    }

    /// Passive (fiber) force–length multiplier and its derivative with respect to `l̃`
    /// (OpenSim's `FiberForceLengthCurve`). NaN in gives NaN out.
    #[inline]
    #[must_use]
    pub fn passive_force_length(&self, norm_length: f64) -> (f64, f64) {
        self.passive.value_and_derivative(norm_length)
    }

    /// The active force–length curve (for second derivatives and its domain).
    #[must_use]
    pub fn active(&self) -> &SegmentedCurve<5> {
        &self.active
    }

    /// The force–velocity curve.
    #[must_use]
    pub fn velocity(&self) -> &SegmentedCurve<4> {
        &self.velocity
    }

    /// The passive force–length curve.
    #[must_use]
    pub fn passive(&self) -> &SegmentedCurve<2> {
        &self.passive
    }
}

// =================================================================================================
// Tests
// =================================================================================================

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/golden/golden_millard_curves.csv");

    /// One parameter set of the fixture: the three parameter structs and OpenSim's passive
    /// values in use.
    struct Set {
        active: ActiveForceLengthParams,
        velocity: ForceVelocityParams,
        passive: FiberForceLengthParams,
        passive_in_use: (f64, f64, f64),
    }

    struct Golden {
        sets: BTreeMap<String, Set>,
        /// (set, curve, x, value, derivative)
        rows: Vec<(String, String, f64, f64, f64)>,
    }

    fn num(s: &str) -> f64 {
        s.parse().unwrap_or_else(|_| panic!("bad number `{s}`"))
    }

    fn opt(s: &str) -> Option<f64> {
        if s.is_empty() { None } else { Some(num(s)) }
    }

    fn golden() -> Golden {
        let text = std::fs::read_to_string(GOLDEN).expect("tests/golden/golden_millard_curves.csv");
        let mut params: BTreeMap<String, BTreeMap<String, Vec<String>>> = BTreeMap::new();
        let mut rows = Vec::new();
        for line in text.lines() {
            let f: Vec<&str> = line.split(',').collect();
            if f[0] == "#params" {
                let v = f[3..].iter().map(|s| s.to_string()).collect();
                params.entry(f[1].to_string()).or_default().insert(f[2].to_string(), v);
            } else if line.starts_with('#') || f[0] == "set" {
                continue;
            } else {
                rows.push((f[0].to_string(), f[1].to_string(), num(f[2]), num(f[3]), num(f[4])));
            }
        }
        let sets = params
            .into_iter()
            .map(|(name, p)| {
                let a: Vec<f64> = p["active"].iter().map(|s| num(s)).collect();
                let v: Vec<f64> = p["velocity"].iter().map(|s| num(s)).collect();
                let q = &p["passive"];
                let set = Set {
                    active: ActiveForceLengthParams {
                        min_norm_active_fiber_length: a[0],
                        transition_norm_fiber_length: a[1],
                        max_norm_active_fiber_length: a[2],
                        shallow_ascending_slope: a[3],
                        minimum_value: a[4],
                    },
                    velocity: ForceVelocityParams {
                        concentric_slope_at_vmax: v[0],
                        concentric_slope_near_vmax: v[1],
                        isometric_slope: v[2],
                        eccentric_slope_at_vmax: v[3],
                        eccentric_slope_near_vmax: v[4],
                        max_eccentric_velocity_force_multiplier: v[5],
                        concentric_curviness: v[6],
                        eccentric_curviness: v[7],
                    },
                    passive: FiberForceLengthParams {
                        strain_at_zero_force: num(&q[0]),
                        strain_at_one_norm_force: num(&q[1]),
                        stiffness_at_low_force: opt(&q[2]),
                        stiffness_at_one_norm_force: opt(&q[3]),
                        curviness: opt(&q[4]),
                    },
                    passive_in_use: (num(&q[5]), num(&q[6]), num(&q[7])),
                };
                (name, set)
            })
            .collect();
        Golden { sets, rows }
    }

    fn curves(s: &Set) -> MillardCurves {
        MillardCurves::new(&s.active, &s.velocity, &s.passive).expect("valid golden parameters")
    }

    #[test]
    fn root_eps_is_sqrt_eps_and_the_curves_are_small() {
        assert_eq!(ROOT_EPS, f64::EPSILON.sqrt());
        assert_eq!(std::mem::size_of::<MillardCurves>(), 1200);
    }

    #[test]
    fn defaults_are_opensims() {
        let g = golden();
        let d = &g.sets["default"];
        assert_eq!(d.active, ActiveForceLengthParams::default());
        assert_eq!(d.velocity, ForceVelocityParams::default());
        assert_eq!(d.passive, FiberForceLengthParams::default());
    }

    #[test]
    fn passive_fill_rule_matches_opensim() {
        for (name, s) in &golden().sets {
            assert_eq!(s.passive.in_use().unwrap(), s.passive_in_use, "{name}");
        }
    }

    #[test]
    fn matches_opensim_golden() {
        let g = golden();
        let built: BTreeMap<&str, MillardCurves> = g.sets.iter().map(|(k, s)| (k.as_str(), curves(s))).collect();
        // Worst absolute errors per curve: (value, its set and x, derivative, its set and x).
        let mut worst: BTreeMap<&str, (f64, String, f64, String)> = BTreeMap::new();
        for (set, curve, x, value, derivative) in &g.rows {
            let c = &built[set.as_str()];
            let (y, dy) = match curve.as_str() {
                "active" => c.active_force_length(*x),
                "velocity" => c.force_velocity(*x),
                "passive" => c.passive_force_length(*x),
                other => panic!("unknown curve {other}"),
            };
            let (ev, ed) = ((y - value).abs(), (dy - derivative).abs());
            // Reached: 6.7e-14 (values) and 2.7e-13 (slopes), OpenSim's own rounding error (see
            // `worst_golden_points_against_high_precision`); the target was 1e-12.
            assert!(ev <= 1e-13, "{set} {curve} x={x}: value {y} vs OpenSim {value} ({ev:e})");
            assert!(ed <= 5e-13, "{set} {curve} x={x}: derivative {dy} vs OpenSim {derivative} ({ed:e})");
            let w = worst.entry(curve.as_str()).or_default();
            if ev > w.0 {
                (w.0, w.1) = (ev, format!("{set} x={x}"));
            }
            if ed > w.2 {
                (w.2, w.3) = (ed, format!("{set} x={x}"));
            }
        }
        assert!(g.rows.len() > 1000);
        for (curve, (ev, at_v, ed, at_d)) in &worst {
            println!("{curve:9} max |value − OpenSim| {ev:.2e} ({at_v}), max |derivative − OpenSim| {ed:.2e} ({at_d})");
        }
    }

    /// Derivatives against central differences, away from the domain ends and the section
    /// joints (where the second derivative jumps).
    #[test]
    fn derivatives_match_central_differences() {
        let g = golden();
        for (name, s) in &g.sets {
            let c = curves(s);
            let check_curve = |curve: &dyn Fn(f64) -> (f64, f64, f64), knots: &[f64], lo: f64, hi: f64| {
                for k in 0..=400 {
                    let x = lo - 0.1 + (hi - lo + 0.2) * f64::from(k) / 400.0;
                    if knots.iter().any(|&t| (x - t).abs() < 1e-4) {
                        continue;
                    }
                    let h = 1e-6;
                    let (_, d1, d2) = curve(x);
                    let (yp, d1p, _) = curve(x + h);
                    let (ym, d1m, _) = curve(x - h);
                    let fd1 = (yp - ym) / (2.0 * h);
                    let fd2 = (d1p - d1m) / (2.0 * h);
                    assert!((fd1 - d1).abs() < 1e-8 * (1.0 + d1.abs()), "{name} x={x}: d1 {d1} vs {fd1}");
                    assert!((fd2 - d2).abs() < 1e-5 * (1.0 + d2.abs()), "{name} x={x}: d2 {d2} vs {fd2}");
                }
            };
            macro_rules! run {
                ($curve:expr) => {{
                    let cv = $curve;
                    let (px, _) = cv.control_points();
                    let mut knots: Vec<f64> = px.iter().map(|p| p[0]).collect();
                    knots.push(px[px.len() - 1][5]);
                    let (lo, hi) = cv.domain();
                    check_curve(&|x| cv.value_and_derivatives(x), &knots, lo, hi);
                }};
            }
            run!(c.active());
            run!(c.velocity());
            run!(c.passive());
        }
    }

    #[test]
    fn continuous_at_section_joints_and_domain_ends() {
        for s in golden().sets.values() {
            let c = curves(s);
            macro_rules! run {
                ($curve:expr) => {{
                    let cv = $curve;
                    let (px, _) = cv.control_points();
                    for p in px.iter() {
                        for t in [p[0], p[5]] {
                            let (a, da) = cv.value_and_derivative(t - 1e-13);
                            let (b, db) = cv.value_and_derivative(t + 1e-13);
                            let (m, dm) = cv.value_and_derivative(t);
                            let tol = 3e-13 * (1.0 + dm.abs());
                            assert!((a - m).abs() < tol && (b - m).abs() < tol, "value jumps at {t}");
                            assert!((da - dm).abs() < 1e-9 && (db - dm).abs() < 1e-9, "slope jumps at {t}");
                        }
                    }
                }};
            }
            run!(c.active());
            run!(c.velocity());
            run!(c.passive());
        }
    }

    #[test]
    fn key_points_of_the_defaults() {
        let c = MillardCurves::new(
            &ActiveForceLengthParams::default(),
            &ForceVelocityParams::default(),
            &FiberForceLengthParams::default(),
        )
        .unwrap();
        let (y, dy) = c.active_force_length(1.0);
        assert!((y - 1.0).abs() < 1e-15 && dy.abs() < 1e-14);
        assert_eq!(c.active_force_length(0.2), (0.1, 0.0));
        assert_eq!(c.active_force_length(2.5), (0.1, 0.0));
        let (y, dy) = c.force_velocity(0.0);
        assert!((y - 1.0).abs() < 1e-15 && (dy - 5.0).abs() < 1e-13);
        // OpenSim too gives 2.8e-16 for the slope at -1: the corner's rounding.
        let (y, dy) = c.force_velocity(-1.0);
        assert!(y == 0.0 && dy.abs() < 1e-15);
        assert_eq!(c.force_velocity(-3.0), (0.0, 0.0));
        assert!((c.force_velocity(1.0).0 - 1.4).abs() < 1e-15);
        assert_eq!(c.force_velocity(5.0), (1.4, 0.0));
        assert_eq!(c.passive_force_length(0.5), (0.0, 0.0));
        let (y, dy) = c.passive_force_length(1.7);
        assert!((y - 1.0).abs() < 1e-15 && (dy - 2.0 / 0.7).abs() < 1e-13);
        let (y, dy) = c.passive_force_length(2.7);
        assert!((y - (1.0 + 2.0 / 0.7)).abs() < 1e-13 && (dy - 2.0 / 0.7).abs() < 1e-13);
        assert_eq!(c.active().domain(), (0.47 - 0.0259, 1.8123));
        assert_eq!(c.velocity().domain(), (-1.0, 1.0));
        assert_eq!(c.passive().domain(), (1.0, 1.7));
    }

    #[test]
    fn non_finite_arguments() {
        let c = MillardCurves::new(
            &ActiveForceLengthParams::default(),
            &ForceVelocityParams::default(),
            &FiberForceLengthParams::default(),
        )
        .unwrap();
        for f in
            [MillardCurves::active_force_length, MillardCurves::force_velocity, MillardCurves::passive_force_length]
        {
            let (y, dy) = f(&c, f64::NAN);
            assert!(y.is_nan() && dy.is_nan());
        }
        let (y, _, d2) = c.active().value_and_derivatives(f64::NAN);
        assert!(y.is_nan() && d2.is_nan());
        assert_eq!(c.active_force_length(f64::INFINITY), (0.1, 0.0));
        assert_eq!(c.active_force_length(f64::NEG_INFINITY), (0.1, 0.0));
        assert_eq!(c.force_velocity(f64::NEG_INFINITY), (0.0, 0.0));
        assert_eq!(c.force_velocity(f64::INFINITY), (1.4, 0.0));
        assert_eq!(c.passive_force_length(f64::NEG_INFINITY), (0.0, 0.0));
        assert_eq!(c.passive_force_length(f64::INFINITY).0, f64::INFINITY);
        // Tiny steps around every control point: finite, no panic.
        for x in [0.4441, 0.44410000000000005, 1.0 - 1e-300, 1.8123, -1.0, 1.0, 1.7, 1.0 + 1e-17] {
            let (y, dy) = c.active_force_length(x);
            let (v, dv) = c.force_velocity(x);
            let (p, dp) = c.passive_force_length(x);
            assert!([y, dy, v, dv, p, dp].iter().all(|t| t.is_finite()));
        }
    }

    #[test]
    fn invalid_parameters_are_errors() {
        let a = ActiveForceLengthParams::default();
        let v = ForceVelocityParams::default();
        let p = FiberForceLengthParams::default();
        let bad_a = [
            ActiveForceLengthParams { min_norm_active_fiber_length: -0.1, ..a },
            ActiveForceLengthParams { transition_norm_fiber_length: 0.4, ..a },
            ActiveForceLengthParams { transition_norm_fiber_length: 1.0, ..a },
            ActiveForceLengthParams { max_norm_active_fiber_length: 1.0, ..a },
            ActiveForceLengthParams { minimum_value: -0.01, ..a },
            ActiveForceLengthParams { shallow_ascending_slope: 4.0, ..a },
            ActiveForceLengthParams { shallow_ascending_slope: -0.1, ..a },
            ActiveForceLengthParams { shallow_ascending_slope: f64::NAN, ..a },
            ActiveForceLengthParams { min_norm_active_fiber_length: f64::NAN, ..a },
        ];
        for b in &bad_a {
            assert!(b.curve().is_err(), "{b:?}");
        }
        let bad_v = [
            ForceVelocityParams { max_eccentric_velocity_force_multiplier: 1.0, ..v },
            ForceVelocityParams { concentric_slope_at_vmax: 1.0, ..v },
            ForceVelocityParams { concentric_slope_near_vmax: 0.0, ..v },
            ForceVelocityParams { concentric_slope_near_vmax: 1.5, ..v },
            ForceVelocityParams { isometric_slope: 1.0, ..v },
            ForceVelocityParams { eccentric_slope_at_vmax: 0.4, ..v },
            ForceVelocityParams { eccentric_slope_near_vmax: 0.45, ..v },
            ForceVelocityParams { concentric_curviness: 1.1, ..v },
            ForceVelocityParams { eccentric_curviness: -0.1, ..v },
            ForceVelocityParams { isometric_slope: f64::NAN, ..v },
        ];
        for b in &bad_v {
            assert!(b.curve().is_err(), "{b:?}");
        }
        let bad_p = [
            FiberForceLengthParams { strain_at_one_norm_force: 0.0, ..p },
            FiberForceLengthParams { strain_at_zero_force: f64::NAN, ..p },
            FiberForceLengthParams { stiffness_at_low_force: Some(0.2), ..p },
            FiberForceLengthParams {
                stiffness_at_low_force: Some(0.2),
                stiffness_at_one_norm_force: Some(1.0),
                curviness: Some(0.5),
                ..p
            },
            FiberForceLengthParams {
                stiffness_at_low_force: Some(0.0),
                stiffness_at_one_norm_force: Some(3.0),
                curviness: Some(0.5),
                ..p
            },
            FiberForceLengthParams {
                stiffness_at_low_force: Some(0.2),
                stiffness_at_one_norm_force: Some(3.0),
                curviness: Some(1.5),
                ..p
            },
        ];
        for b in &bad_p {
            assert!(b.curve().is_err(), "{b:?}");
        }
        assert!(MillardCurves::new(&bad_a[0], &v, &p).is_err());
    }

    #[test]
    fn solve_is_exact_to_rounding() {
        let c = ForceVelocityParams::default().curve().unwrap();
        let (px, _) = c.control_points();
        for p in px.iter() {
            for k in 0..=1000 {
                let u = f64::from(k) / 1000.0;
                let (x, _) = bezier_d1(p, u);
                let us = solve_u(p, x);
                let (xs, _) = bezier_d1(p, us);
                assert!((xs - x).abs() <= 4.0 * f64::EPSILON, "u={u}: X(solved) − x = {}", xs - x);
            }
        }
    }

    /// Where the golden differences are largest, OpenSim is the one off: 40-digit evaluations
    /// (mpmath) of the same Bézier sections, solved for `u` exactly, against this module.
    /// OpenSim's errors at these points are 1.2e-14/2.7e-13, 1.3e-15/2.2e-13, 2.0e-15/1.2e-13
    /// and 6.6e-14/7.4e-14 (value/slope).
    #[test]
    fn worst_golden_points_against_high_precision() {
        let g = golden();
        // (set, curve, x, value, slope), the last two the doubles nearest the 40-digit results.
        let cases = [
            ("hand_a", "passive", 1.5865853658536586, 0.946_624_582_491_698_6, 3.934_618_771_877_944_6),
            ("hand_b", "velocity", -0.9024390243902439, 0.047_843_398_961_466_346, 0.744_113_020_367_710_3),
            ("hand_a", "active", 1.5463414634146342, 0.070_182_818_234_800_33, -1.321_360_917_534_681),
            ("rlu2023_gasmed_r", "passive", 1.5311235963967618, 0.902_514_627_885_668_2, 4.987_804_887_134_773),
        ];
        for (set, curve, x, value, slope) in cases {
            let c = curves(&g.sets[set]);
            let (y, dy) = match curve {
                "active" => c.active_force_length(x),
                "velocity" => c.force_velocity(x),
                _ => c.passive_force_length(x),
            };
            assert!((y - value).abs() < 1e-15, "{set} {curve} {x}: {y} vs {value}");
            assert!((dy - slope).abs() < 2e-14, "{set} {curve} {x}: {dy} vs {slope}");
        }
    }
}
