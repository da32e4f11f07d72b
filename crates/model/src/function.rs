//! Scalar functions of one coordinate, as OpenSim uses them in `CustomJoint` transform axes and
//! `MovingPathPoint` locations.
//!
//! * `Constant`, `LinearFunction` (`slope * x + intercept`),
//! * `SimmSpline`: an interpolating cubic spline with the end conditions of Forsythe, Malcolm &
//!   Moler ("Computer Methods for Mathematical Computations", 1977, routine SPLINE): the third
//!   derivative at each end matches that of the cubic through the four end knots. It is *not* a
//!   natural spline. Outside the knots it extends linearly with the end slope (OpenSim's
//!   behaviour), so its second derivative there is zero.
//! * `MultiplierFunction`: `scale * f(x)` (OpenSim's Scale tool wraps joint translations in it).

use serde::{Deserialize, Serialize};

use crate::ModelError;

/// An editable function description (part of [`ModelSpec`](crate::ModelSpec)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum FunctionSpec {
    /// `f(x) = value`.
    Constant {
        /// The value (unit of the driven quantity: rad or m).
        value: f64,
    },
    /// `f(x) = slope * x + intercept` (OpenSim `LinearFunction`, coefficients `[slope, intercept]`).
    Linear {
        /// Slope.
        slope: f64,
        /// Intercept.
        intercept: f64,
    },
    /// OpenSim `SimmSpline` through the knots `(x[i], y[i])`, `x` strictly increasing.
    SimmSpline {
        /// Knot abscissae (unit of the coordinate), strictly increasing, at least 2.
        x: Vec<f64>,
        /// Knot values.
        y: Vec<f64>,
    },
    /// OpenSim `PolynomialFunction`: `c[0] xⁿ + c[1] xⁿ⁻¹ + … + c[n]` (highest power first, as
    /// OpenSim orders its coefficients), at least one coefficient.
    Polynomial {
        /// Coefficients, highest power first.
        coefficients: Vec<f64>,
    },
    /// OpenSim `MultiplierFunction`: `scale * function(x)`.
    Multiplier {
        /// The factor.
        scale: f64,
        /// The wrapped function.
        function: Box<FunctionSpec>,
    },
}

impl FunctionSpec {
    /// `true` if the function does not depend on its argument.
    #[must_use]
    pub fn is_constant(&self) -> bool {
        match self {
            FunctionSpec::Constant { .. } => true,
            FunctionSpec::Linear { slope, .. } => *slope == 0.0,
            FunctionSpec::SimmSpline { .. } => false,
            FunctionSpec::Polynomial { coefficients } => coefficients.iter().rev().skip(1).all(|c| *c == 0.0),
            FunctionSpec::Multiplier { scale, function } => *scale == 0.0 || function.is_constant(),
        }
    }

    /// Multiplies the function by `factor` (wrapping it in, or updating, a multiplier), as
    /// OpenSim's Scale tool does for joint translations.
    pub fn scale_by(&mut self, factor: f64) {
        match self {
            FunctionSpec::Multiplier { scale, .. } => *scale *= factor,
            FunctionSpec::Constant { value } => *value *= factor,
            other => {
                let inner = std::mem::replace(other, FunctionSpec::Constant { value: 0.0 });
                *other = FunctionSpec::Multiplier { scale: factor, function: Box::new(inner) };
            }
        }
    }

    /// Compiles the description into an evaluable [`Function`], validating it.
    ///
    /// `element` names the owner for error messages.
    ///
    /// # Errors
    /// [`ModelError::InvalidFunction`] for a spline with fewer than two knots, mismatched
    /// lengths or non-increasing abscissae; [`ModelError::InvalidValue`] for non-finite numbers.
    pub fn compile(&self, element: &str) -> Result<Function, ModelError> {
        self.compile_scaled(element, 1.0)
    }

    fn compile_scaled(&self, element: &str, factor: f64) -> Result<Function, ModelError> {
        let finite = |field: &'static str, v: f64| {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(ModelError::InvalidValue {
                    element: element.to_owned(),
                    field,
                    value: v,
                    expected: "a finite number",
                })
            }
        };
        match self {
            FunctionSpec::Constant { value } => Ok(Function::Constant(factor * finite("value", *value)?)),
            FunctionSpec::Linear { slope, intercept } => Ok(Function::Linear {
                slope: factor * finite("slope", *slope)?,
                intercept: factor * finite("intercept", *intercept)?,
            }),
            FunctionSpec::SimmSpline { x, y } => {
                for &v in x {
                    finite("x", v)?;
                }
                for &v in y {
                    finite("y", v)?;
                }
                let scaled: Vec<f64> = y.iter().map(|v| v * factor).collect();
                SimmSpline::new(x.clone(), scaled)
                    .map(Function::Spline)
                    .map_err(|reason| ModelError::InvalidFunction { element: element.to_owned(), reason })
            }
            FunctionSpec::Polynomial { coefficients } => {
                if coefficients.is_empty() {
                    return Err(ModelError::InvalidFunction {
                        element: element.to_owned(),
                        reason: "a polynomial needs at least one coefficient".to_owned(),
                    });
                }
                let mut scaled = Vec::with_capacity(coefficients.len());
                for &c in coefficients {
                    scaled.push(factor * finite("coefficients", c)?);
                }
                Ok(Function::Polynomial(scaled))
            }
            FunctionSpec::Multiplier { scale, function } => {
                let s = finite("scale", *scale)?;
                function.compile_scaled(element, factor * s)
            }
        }
    }

    /// The function as `slope · x + intercept` if it is affine (constant, linear, a polynomial
    /// of degree at most one, or a multiple of one of these), else `None`.
    #[must_use]
    pub fn as_affine(&self) -> Option<(f64, f64)> {
        match self {
            FunctionSpec::Constant { value } => Some((0.0, *value)),
            FunctionSpec::Linear { slope, intercept } => Some((*slope, *intercept)),
            FunctionSpec::SimmSpline { .. } => None,
            FunctionSpec::Polynomial { coefficients } => match coefficients.as_slice() {
                [c] => Some((0.0, *c)),
                [rest @ .., a, b] if rest.iter().all(|c| *c == 0.0) => Some((*a, *b)),
                _ => None,
            },
            FunctionSpec::Multiplier { scale, function } => function.as_affine().map(|(a, b)| (scale * a, scale * b)),
        }
    }
}

/// A compiled, evaluable function of one variable. Multipliers are folded in at compile time.
#[derive(Debug, Clone, PartialEq)]
pub enum Function {
    /// `f(x) = c`.
    Constant(f64),
    /// `f(x) = slope * x + intercept`.
    Linear {
        /// Slope.
        slope: f64,
        /// Intercept.
        intercept: f64,
    },
    /// A SimmSpline (see the module docs).
    Spline(SimmSpline),
    /// A polynomial, coefficients highest power first.
    Polynomial(Vec<f64>),
}

/// A polynomial's value and first three derivatives at `x` (Horner, coefficients highest power
/// first).
#[inline]
fn polynomial3(c: &[f64], x: f64) -> (f64, f64, f64, f64) {
    let (mut p, mut d1, mut d2, mut d3) = (0.0, 0.0, 0.0, 0.0);
    for &a in c {
        d3 = d3 * x + 3.0 * d2;
        d2 = d2 * x + 2.0 * d1;
        d1 = d1 * x + p;
        p = p * x + a;
    }
    (p, d1, d2, d3)
}

impl Function {
    /// Value, first and second derivative at `x`.
    #[inline]
    #[must_use]
    pub fn eval(&self, x: f64) -> (f64, f64, f64) {
        match self {
            Function::Constant(c) => (*c, 0.0, 0.0),
            Function::Linear { slope, intercept } => (slope * x + intercept, *slope, 0.0),
            Function::Spline(s) => s.eval(x),
            Function::Polynomial(c) => {
                let (p, d1, d2, _) = polynomial3(c, x);
                (p, d1, d2)
            }
        }
    }

    /// Value and first three derivatives at `x` (the third is what the derivatives of inverse
    /// dynamics need for `∂(f'' q̇²)/∂q`).
    #[inline]
    #[must_use]
    pub fn eval3(&self, x: f64) -> (f64, f64, f64, f64) {
        match self {
            Function::Constant(c) => (*c, 0.0, 0.0, 0.0),
            Function::Linear { slope, intercept } => (slope * x + intercept, *slope, 0.0, 0.0),
            Function::Spline(s) => s.eval3(x),
            Function::Polynomial(c) => polynomial3(c, x),
        }
    }

    /// For a spline: continue smoothly beyond its knots, or linearly as OpenSim does (see
    /// [`SimmSpline`]); other functions are smooth everywhere already.
    pub fn set_smooth_ends(&mut self, on: bool) {
        if let Function::Spline(s) = self {
            s.set_smooth_ends(on);
        }
    }

    /// Value at `x`.
    #[inline]
    #[must_use]
    pub fn value(&self, x: f64) -> f64 {
        self.eval(x).0
    }

    /// `true` if the function is a constant.
    #[must_use]
    pub fn is_constant(&self) -> bool {
        matches!(self, Function::Constant(_))
    }
}

/// OpenSim's `SimmSpline`: piecewise cubic `y_i + b_i d + c_i d² + e_i d³`, `d = x − x_i`,
/// with Forsythe–Malcolm–Moler end conditions; between the knots it is OpenSim's exactly.
///
/// **Beyond the knots** OpenSim extrapolates linearly (as this spline does by default), so the
/// second derivative drops from the end's curvature to zero at the end knot. Where a joint's
/// spatial function is a spline (gait2392's knee translations, defined on −120°…10°), inverse
/// dynamics carries that second derivative times the speed squared, and the torques jump there
/// (a kicking knee at −120°: 24 N on the pelvis, 11 N·m on the hip): no optimizer crosses such
/// a step, and motions that flex beyond a model's knots (kicks, runs) stall against it. With
/// [`SimmSpline::set_smooth_ends`] (what the spacetime optimization uses, see
/// `Model::with_smooth_spline_ends`) the spline goes on smoothly instead: over one
/// end-interval width `w` beyond each end knot the second derivative tapers linearly from the
/// end's curvature `k` to zero, then the curve is straight (`u` = distance past the knot,
/// signed):
/// `y = y_e + b_e u + k u² (½ − |u|/(6w))` for `|u| ≤ w`, linear beyond with slope
/// `b_e ± k w/2`. Value, slope and curvature are continuous everywhere; the value differs from
/// OpenSim's linear extrapolation by `k u²/2 − k|u|³/(6w)` inside the band and `k w (|u|/2 −
/// w/6)` beyond it (gait2392's knee: see `docs/validation.md`).
#[derive(Debug, Clone, PartialEq)]
pub struct SimmSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
    smooth_ends: bool,
}

impl SimmSpline {
    /// Builds the spline through `(x[i], y[i])`.
    ///
    /// # Errors
    /// A message if there are fewer than two knots, `x` and `y` differ in length, or `x` is not
    /// strictly increasing.
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Result<Self, String> {
        let n = x.len();
        if n != y.len() {
            return Err(format!("{} x values but {} y values", n, y.len()));
        }
        if n < 2 {
            return Err(format!("{n} knots; a spline needs at least 2"));
        }
        if let Some(i) = (1..n).find(|&i| x[i] <= x[i - 1]) {
            return Err(format!(
                "x must be strictly increasing, but x[{}] = {} follows x[{}] = {}",
                i,
                x[i],
                i - 1,
                x[i - 1]
            ));
        }
        let (b, c, d) = fmm_coefficients(&x, &y);
        Ok(Self { x, y, b, c, d, smooth_ends: false })
    }

    /// Continue smoothly beyond the knots (`true`) or linearly as OpenSim does (`false`, the
    /// default); see [`SimmSpline`].
    pub fn set_smooth_ends(&mut self, on: bool) {
        self.smooth_ends = on;
    }

    /// Whether the spline continues smoothly beyond its knots (see [`SimmSpline`]).
    #[must_use]
    pub fn smooth_ends(&self) -> bool {
        self.smooth_ends
    }

    /// Knot abscissae.
    #[must_use]
    pub fn knots_x(&self) -> &[f64] {
        &self.x
    }

    /// Knot values.
    #[must_use]
    pub fn knots_y(&self) -> &[f64] {
        &self.y
    }

    /// Value, first and second derivative at `t`.
    #[inline]
    #[must_use]
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let n = self.x.len();
        if t < self.x[0] || t > self.x[n - 1] {
            if !self.smooth_ends {
                // OpenSim's linear extrapolation.
                let (xe, ye, be) = if t < self.x[0] {
                    (self.x[0], self.y[0], self.b[0])
                } else {
                    (self.x[n - 1], self.y[n - 1], self.b[n - 1])
                };
                return (ye + be * (t - xe), be, 0.0);
            }
            let (v, d1, d2, _) = self.continuation(t);
            return (v, d1, d2);
        }
        // Interval k with x[k] <= t (the last knot maps onto the last interval's end).
        let k = match self.x.partition_point(|&xi| xi <= t) {
            0 => 0,
            p => (p - 1).min(n - 2),
        };
        let dx = t - self.x[k];
        let (b, c, d) = (self.b[k], self.c[k], self.d[k]);
        let value = self.y[k] + dx * (b + dx * (c + dx * d));
        let d1 = b + dx * (2.0 * c + 3.0 * d * dx);
        let d2 = 2.0 * c + 6.0 * d * dx;
        (value, d1, d2)
    }

    /// Value and first three derivatives at `t`: [`SimmSpline::eval`] plus the third
    /// derivative, `6 d_k` on interval `k`, zero beyond the knots (with smooth ends `∓k/w` in
    /// the continuation's bands, zero beyond them). It is piecewise constant, so it jumps at
    /// the knots; at a knot it takes the value of the interval `eval` uses.
    #[inline]
    #[must_use]
    pub fn eval3(&self, t: f64) -> (f64, f64, f64, f64) {
        let n = self.x.len();
        if t < self.x[0] || t > self.x[n - 1] {
            if !self.smooth_ends {
                let (value, d1, d2) = self.eval(t);
                return (value, d1, d2, 0.0);
            }
            return self.continuation(t);
        }
        let (value, d1, d2) = self.eval(t);
        let k = match self.x.partition_point(|&xi| xi <= t) {
            0 => 0,
            p => (p - 1).min(n - 2),
        };
        (value, d1, d2, 6.0 * self.d[k])
    }
}

impl SimmSpline {
    /// The smooth continuation beyond the end knots (see [`SimmSpline`]): value and three
    /// derivatives at `t` outside `[x₀, x_{n−1}]`.
    fn continuation(&self, t: f64) -> (f64, f64, f64, f64) {
        let n = self.x.len();
        // The end knot, its value, slope and curvature (from the end interval's cubic), and the
        // band's width (that interval's).
        let (xe, ye, be, k, w) = if t < self.x[0] {
            (self.x[0], self.y[0], self.b[0], 2.0 * self.c[0], self.x[1] - self.x[0])
        } else {
            let h = self.x[n - 1] - self.x[n - 2];
            (self.x[n - 1], self.y[n - 1], self.b[n - 1], 2.0 * self.c[n - 2] + 6.0 * self.d[n - 2] * h, h)
        };
        let u = t - xe;
        let side = u.signum();
        let a = u.abs();
        if a <= w {
            let value = ye + be * u + k * u * u * (0.5 - a / (6.0 * w));
            let d1 = be + k * u * (1.0 - a / (2.0 * w));
            let d2 = k * (1.0 - a / w);
            (value, d1, d2, -side * k / w)
        } else {
            let slope = be + side * k * w / 2.0;
            let at_w = ye + side * be * w + k * w * w / 3.0;
            (at_w + slope * (u - side * w), slope, 0.0, 0.0)
        }
    }
}

/// Spline coefficients after Forsythe, Malcolm & Moler (1977), routine SPLINE: a tridiagonal
/// system for the second derivatives, end conditions from third divided differences.
fn fmm_coefficients(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = x.len();
    let mut b = vec![0.0; n];
    let mut c = vec![0.0; n];
    let mut d = vec![0.0; n];
    // Two knots: a straight line.
    if n == 2 {
        let slope = (y[1] - y[0]) / (x[1] - x[0]);
        b.fill(slope);
        return (b, c, d);
    }
    let last = n - 1;
    // Tridiagonal system: b = diagonal, d = off-diagonal (interval widths), c = right side.
    d[0] = x[1] - x[0];
    c[1] = (y[1] - y[0]) / d[0];
    for i in 1..last {
        d[i] = x[i + 1] - x[i];
        b[i] = 2.0 * (d[i - 1] + d[i]);
        c[i + 1] = (y[i + 1] - y[i]) / d[i];
        c[i] = c[i + 1] - c[i];
    }
    // End conditions: match the third derivative of the cubic through the end knots.
    b[0] = -d[0];
    b[last] = -d[last - 1];
    c[0] = 0.0;
    c[last] = 0.0;
    if n > 3 {
        c[0] = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0]);
        c[last] = c[last - 1] / (x[last] - x[n - 3]) - c[n - 3] / (x[last - 1] - x[n - 4]);
        c[0] = c[0] * d[0] * d[0] / (x[3] - x[0]);
        c[last] = -c[last] * d[last - 1] * d[last - 1] / (x[last] - x[n - 4]);
    }
    // Forward elimination.
    for i in 1..n {
        let t = d[i - 1] / b[i - 1];
        b[i] -= t * d[i - 1];
        c[i] -= t * c[i - 1];
    }
    // Back substitution.
    c[last] /= b[last];
    for i in (0..last).rev() {
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i];
    }
    // Polynomial coefficients.
    b[last] = (y[last] - y[last - 1]) / d[last - 1] + d[last - 1] * (c[last - 1] + 2.0 * c[last]);
    for i in 0..last {
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i]);
        d[i] = (c[i + 1] - c[i]) / d[i];
        c[i] *= 3.0;
    }
    c[last] *= 3.0;
    d[last] = d[last - 1];
    (b, c, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_polynomial_and_its_derivatives_match_its_expansion() {
        // OpenSim orders coefficients highest power first: 2x³ − x² + 0.5x − 3.
        let f = FunctionSpec::Polynomial { coefficients: vec![2.0, -1.0, 0.5, -3.0] }.compile("p").unwrap();
        for x in [-1.3, 0.0, 0.4, 2.1] {
            let (v, d1, d2, d3) = f.eval3(x);
            assert!((v - (2.0 * x * x * x - x * x + 0.5 * x - 3.0)).abs() < 1e-13);
            assert!((d1 - (6.0 * x * x - 2.0 * x + 0.5)).abs() < 1e-13);
            assert!((d2 - (12.0 * x - 2.0)).abs() < 1e-13);
            assert!((d3 - 12.0).abs() < 1e-13);
        }
        let affine = FunctionSpec::Multiplier {
            scale: 2.0,
            function: Box::new(FunctionSpec::Polynomial { coefficients: vec![0.0, 1.5, -0.25] }),
        };
        assert_eq!(affine.as_affine(), Some((3.0, -0.5)));
        assert_eq!(FunctionSpec::Polynomial { coefficients: vec![1.0, 0.0, 0.0] }.as_affine(), None);
        assert!(FunctionSpec::Polynomial { coefficients: vec![] }.compile("p").is_err());
    }

    #[test]
    fn spline_interpolates_its_knots() {
        let x = vec![-2.0, -1.0, 0.0, 0.5, 2.0];
        let y = vec![1.0, -1.0, 0.3, 0.2, 4.0];
        let s = SimmSpline::new(x.clone(), y.clone()).unwrap();
        for (xi, yi) in x.iter().zip(&y) {
            assert!((s.eval(*xi).0 - yi).abs() < 1e-14);
        }
    }

    #[test]
    fn spline_reproduces_a_cubic_exactly() {
        // FMM end conditions are exact for cubics (a natural spline is not).
        let f = |t: f64| 0.5 * t * t * t - t * t + 2.0 * t - 1.0;
        let x: Vec<f64> = vec![-1.0, -0.4, 0.3, 1.1, 2.0, 2.5];
        let y = x.iter().map(|&t| f(t)).collect();
        let s = SimmSpline::new(x, y).unwrap();
        for i in 0..=30 {
            let t = -1.0 + 3.5 * f64::from(i) / 30.0;
            assert!((s.eval(t).0 - f(t)).abs() < 1e-12, "t = {t}");
            let d1 = 1.5 * t * t - 2.0 * t + 2.0;
            assert!((s.eval(t).1 - d1).abs() < 1e-11);
        }
    }

    #[test]
    fn spline_extrapolates_linearly() {
        let s = SimmSpline::new(vec![0.0, 1.0, 2.0, 3.0], vec![0.0, 1.0, 8.0, 27.0]).unwrap();
        let (v0, d0, _) = s.eval(0.0);
        let (v, d, dd) = s.eval(-0.5);
        assert!((v - (v0 - 0.5 * d0)).abs() < 1e-14);
        assert_eq!(d, d0);
        assert_eq!(dd, 0.0);
        let (v3, d3, _) = s.eval(3.0);
        assert_eq!(s.eval3(4.0), (v3 + d3, d3, 0.0, 0.0));
    }

    /// With smooth ends the spline goes on beyond its knots with value, slope and curvature
    /// continuous (OpenSim's linear extrapolation drops the curvature at the knot: inverse
    /// dynamics jumps there), its curvature tapering to zero over one end interval, and
    /// straight beyond that; between the knots it is unchanged.
    #[test]
    fn spline_continues_smoothly_beyond_its_knots() {
        // y = x³ on 0..3: curvature 6x, 0 at the left end, 18 at the right.
        let linear = SimmSpline::new(vec![0.0, 1.0, 2.0, 3.0], vec![0.0, 1.0, 8.0, 27.0]).unwrap();
        let mut s = linear.clone();
        s.set_smooth_ends(true);
        for t in [0.0, 0.3, 1.0, 2.5, 3.0] {
            assert_eq!(s.eval3(t), linear.eval3(t));
        }
        for &(xe, inward) in &[(0.0, 1.0), (3.0, -1.0)] {
            let inside = s.eval(xe + inward * 1e-12);
            let outside = s.eval(xe - inward * 1e-12);
            for (a, b) in [(inside.0, outside.0), (inside.1, outside.1), (inside.2, outside.2)] {
                assert!((a - b).abs() < 1e-9 * (1.0 + a.abs()), "at {xe}: {inside:?} vs {outside:?}");
            }
        }
        assert!((s.eval(3.0).2 - 18.0).abs() < 1e-9);
        // Tapering over one interval (w = 1), straight beyond, with the slope the band ends at.
        assert!((s.eval(3.5).2 - 9.0).abs() < 1e-9);
        let (v2, d2, dd2) = s.eval(5.0);
        let (v1, d1, _) = s.eval(4.0);
        assert_eq!(dd2, 0.0);
        assert!((d2 - d1).abs() < 1e-12 && (v2 - (v1 + d1)).abs() < 1e-12);
        assert!((d1 - (s.eval(3.0).1 + 18.0 / 2.0)).abs() < 1e-9);
        // The continuation's derivatives are its own (finite differences on both sides).
        let h = 1e-6;
        for t in [-1.7, -0.6, -0.1, 3.2, 3.9, 4.4, 6.0] {
            let (_, a1, a2, a3) = s.eval3(t);
            let fd1 = (s.eval(t + h).0 - s.eval(t - h).0) / (2.0 * h);
            let fd2 = (s.eval(t + h).1 - s.eval(t - h).1) / (2.0 * h);
            let fd3 = (s.eval(t + h).2 - s.eval(t - h).2) / (2.0 * h);
            assert!((a1 - fd1).abs() < 1e-6 && (a2 - fd2).abs() < 1e-5 && (a3 - fd3).abs() < 1e-4, "t = {t}");
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let s = SimmSpline::new(vec![-2.0, -1.2, 0.0, 0.7, 2.0], vec![0.1, 0.4, -0.2, 0.0, 0.3]).unwrap();
        let h = 1e-6;
        for i in 0..40 {
            let t = -1.95 + 3.9 * f64::from(i) / 40.0;
            let (_, d1, d2) = s.eval(t);
            let fd1 = (s.eval(t + h).0 - s.eval(t - h).0) / (2.0 * h);
            let fd2 = (s.eval(t + h).1 - s.eval(t - h).1) / (2.0 * h);
            assert!((d1 - fd1).abs() < 1e-7, "t = {t}");
            assert!((d2 - fd2).abs() < 1e-5, "t = {t}");
        }
    }

    #[test]
    fn third_derivative_matches_finite_differences() {
        let s = SimmSpline::new(vec![-2.0, -1.2, 0.0, 0.7, 2.0], vec![0.1, 0.4, -0.2, 0.0, 0.3]).unwrap();
        let f = Function::Spline(s.clone());
        let h = 1e-6;
        for i in 0..40 {
            // Midpoints of a uniform grid stay off the knots, where d3 jumps.
            let t = -2.4 + 4.8 * (f64::from(i) + 0.5) / 40.0;
            let (v, d1, d2, d3) = f.eval3(t);
            assert_eq!((v, d1, d2), s.eval(t));
            let fd3 = (s.eval(t + h).2 - s.eval(t - h).2) / (2.0 * h);
            assert!((d3 - fd3).abs() < 1e-5, "t = {t}: {d3} vs {fd3}");
        }
        assert_eq!(Function::Linear { slope: 2.0, intercept: 1.0 }.eval3(3.0), (7.0, 2.0, 0.0, 0.0));
    }

    #[test]
    fn bad_splines_are_errors() {
        assert!(SimmSpline::new(vec![0.0], vec![1.0]).is_err());
        assert!(SimmSpline::new(vec![0.0, 1.0], vec![1.0]).is_err());
        assert!(SimmSpline::new(vec![0.0, 0.0, 1.0], vec![1.0, 2.0, 3.0]).is_err());
        let nan = FunctionSpec::Linear { slope: f64::NAN, intercept: 0.0 };
        assert!(matches!(nan.compile("t"), Err(ModelError::InvalidValue { .. })));
    }

    #[test]
    fn multiplier_folds_into_the_function() {
        let f = FunctionSpec::Multiplier {
            scale: 2.0,
            function: Box::new(FunctionSpec::Linear { slope: 3.0, intercept: 1.0 }),
        };
        assert_eq!(f.compile("t").unwrap().eval(1.0), (8.0, 6.0, 0.0));
    }
}
