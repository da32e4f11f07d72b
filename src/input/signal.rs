//! Coordinate filtering and differentiation as OpenSim 4.6's `InverseDynamicsTool` does it,
//! so that inverse dynamics from our q, q̇, q̈ can be compared with OpenSim's.
//!
//! The tool's steps (`InverseDynamicsTool::run`, with `lowpass_cutoff_frequency_for_coordinates`
//! ≥ 0), each implemented here:
//!
//! 1. `Storage::pad(n/2)`: every column, time included, is extended at both ends by
//!    `n/2` samples reflected through the end point (odd reflection, which keeps the value and
//!    slope continuous): [`pad_mirror`].
//! 2. `Storage::lowpassIIR(fc)`: if the padded time stamps are not uniform to machine
//!    precision (average step − smallest step > ε, true for times printed with 8 decimals),
//!    the data are first resampled at the smallest step from the first time on, through
//!    natural quintic splines (`Storage::resample`, `GCVSplineSet(5)`); then each column is
//!    filtered by a 3rd-order Butterworth low-pass run forward and backward (zero phase,
//!    effectively 6th order): [`lowpass_zero_phase`].
//! 3. Degrees → radians on the rotational columns if the file says `inDegrees=yes`.
//! 4. `GCVSplineSet(5)`: a natural quintic spline through every column ([`QuinticSpline`]),
//!    evaluated with its first and second derivatives at the (padded, resampled) grid's own
//!    time stamps between `findIndex(max(first, t0))` and `findIndex(min(last, t1))`.
//!
//! OpenSim's `GCVSpline` is Woltring's GCVSPL with error variance 0, i.e. the natural
//! interpolating spline (plus a 1e-15 relative smoothing that keeps its system regular), so
//! the plain natural spline reproduces it; see the test at the bottom for the numbers.
//!
//! ```
//! use sinew::input::signal::{QuinticSpline, lowpass_zero_phase, pad_mirror};
//!
//! // Odd reflection keeps a straight line straight.
//! assert_eq!(pad_mirror(&[1.0, 2.0, 3.0], 2), [-1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
//! // The low-pass passes a constant unchanged.
//! let c = lowpass_zero_phase(&[2.0; 50], 0.01, 6.0);
//! assert!(c.iter().all(|v| (v - 2.0).abs() < 1e-12));
//! // The natural quintic spline reproduces a parabola exactly.
//! let x: Vec<f64> = (0..40).map(|i| f64::from(i) * 0.1).collect();
//! let y: Vec<f64> = x.iter().map(|t| t * t).collect();
//! let s = QuinticSpline::new(&x, &y).unwrap();
//! let [v, d1, d2] = s.value_and_derivatives(2.05);
//! assert!((v - 2.05f64.powi(2)).abs() < 1e-12 && (d1 - 4.1).abs() < 1e-10 && (d2 - 2.0).abs() < 1e-8);
//! ```

use std::fmt;

use sinew_io::Storage;

/// Lowest low-pass cutoff [`filter_coordinates`] accepts \[Hz\] (below it the IIR
/// coefficients lose their precision: 0.006 Hz gave 2.9e6 N·m of torque).
pub const MIN_CUTOFF_HZ: f64 = 0.5;
/// Smallest time step between samples [`filter_coordinates`] accepts \[s\] (1 MHz).
pub const MIN_TIME_STEP: f64 = 1e-6;

/// Why coordinates could not be filtered.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum SignalError {
    /// Too few samples for the requested operation.
    TooFewSamples {
        /// Samples needed.
        needed: usize,
        /// Samples given.
        found: usize,
    },
    /// A cutoff frequency outside [[`MIN_CUTOFF_HZ`], Nyquist) (or not a number).
    InvalidCutoff {
        /// The cutoff \[Hz\].
        cutoff_hz: f64,
        /// The Nyquist frequency of the samples \[Hz\]: half the sampling rate of the grid
        /// the filter runs on (`0.5 / Δt_min`).
        nyquist_hz: f64,
    },
    /// Times that do not increase by at least [`MIN_TIME_STEP`] (or are not finite).
    InvalidTimeStep {
        /// Index of the later sample of the step.
        index: usize,
        /// The step \[s\].
        step: f64,
    },
    /// A requested time window that is empty, reversed, not finite, or outside the data.
    InvalidWindow {
        /// Requested start \[s\].
        t0: f64,
        /// Requested end \[s\].
        t1: f64,
        /// First time of the data \[s\].
        first: f64,
        /// Last time of the data \[s\].
        last: f64,
    },
    /// Knots that are not finite and strictly increasing, or values that are not finite.
    InvalidSamples {
        /// What is wrong.
        message: String,
    },
}

impl fmt::Display for SignalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooFewSamples { needed, found } => {
                write!(f, "too few samples: {found}, but at least {needed} are needed")
            }
            Self::InvalidCutoff { cutoff_hz, nyquist_hz } => write!(
                f,
                "`lowpass_hz` = {cutoff_hz}: expected a cutoff within [{MIN_CUTOFF_HZ}, {nyquist_hz}) Hz \
                 (at least {MIN_CUTOFF_HZ} Hz and below the samples' Nyquist frequency), or no filtering"
            ),
            Self::InvalidTimeStep { index, step } => write!(
                f,
                "`time` step {step} s before row {index}: expected finite times increasing by at least \
                 {MIN_TIME_STEP} s"
            ),
            Self::InvalidWindow { t0, t1, first, last } => write!(
                f,
                "time window [{t0}, {t1}] s is empty, reversed or outside the data's range [{first}, {last}] s"
            ),
            Self::InvalidSamples { message } => write!(f, "invalid samples: {message}"),
        }
    }
}

impl std::error::Error for SignalError {}

/// Extends `samples` by `pad` values at each end, reflected through the end points (odd
/// reflection, OpenSim's `Signal::Pad`): before x₀ come 2x₀ − x_pad, …, 2x₀ − x₁, after
/// xₙ₋₁ come 2xₙ₋₁ − xₙ₋₂, …, 2xₙ₋₁ − xₙ₋₁₋pad. Length n + 2·pad. Applied to time stamps it
/// continues the sampling pattern backwards and forwards.
///
/// # Panics
/// If `pad >= samples.len()` (there are not enough samples to reflect; `pad == 0` returns a
/// copy of any input).
#[must_use]
pub fn pad_mirror(samples: &[f64], pad: usize) -> Vec<f64> {
    if pad == 0 {
        return samples.to_vec();
    }
    let n = samples.len();
    assert!(pad < n, "pad_mirror: pad {pad} needs at least {} samples, got {n}", pad + 1);
    let (x0, xn) = (samples[0], samples[n - 1]);
    let mut out = Vec::with_capacity(n + 2 * pad);
    out.extend((1..=pad).rev().map(|j| 2.0 * x0 - samples[j]));
    out.extend_from_slice(samples);
    out.extend((1..=pad).map(|k| 2.0 * xn - samples[n - 1 - k]));
    out
}

/// Zero-phase low-pass: a 3rd-order Butterworth IIR filter, bilinear transform with
/// pre-warping (ω_a = tan(π·f_c·Δt)), run forward, then backward over the result (OpenSim's
/// `Signal::LowpassIIR`). The double pass squares the magnitude response,
/// |H(f)|² = 1/(1 + (f/f_c)⁶)² in the analog prototype, so the −3 dB point of one pass
/// becomes −6 dB; there is no phase lag.
///
/// `dt` is the (uniform) sampling interval \[s\], `cutoff_hz` the cutoff \[Hz\]; a cutoff at or
/// above half the sampling rate is lowered to 0.49/dt, as OpenSim does. As in OpenSim, each
/// pass starts from its first three input samples (copied, not filtered), so pad the signal
/// ([`pad_mirror`]) to keep that start-up away from the samples you use. Signals with fewer
/// than 4 samples are returned unchanged.
///
/// # Panics
/// If `dt` or `cutoff_hz` is not positive and finite.
#[must_use]
pub fn lowpass_zero_phase(samples: &[f64], dt: f64, cutoff_hz: f64) -> Vec<f64> {
    assert!(dt > 0.0 && dt.is_finite(), "lowpass_zero_phase: dt = {dt} s must be positive");
    assert!(cutoff_hz > 0.0 && cutoff_hz.is_finite(), "lowpass_zero_phase: cutoff = {cutoff_hz} Hz must be positive");
    let n = samples.len();
    if n < 4 {
        return samples.to_vec();
    }

    // Coefficients: H(s) = 1/(s³ + 2s² + 2s + 1) with s = (z − 1)/(ω_a (z + 1)).
    let fc = if cutoff_hz >= 0.5 / dt { 0.49 / dt } else { cutoff_hz };
    let wa = (std::f64::consts::PI * fc * dt).tan();
    let (wa2, wa3) = (wa * wa, wa * wa * wa);
    let denom = (wa + 1.0) * (wa2 + wa + 1.0);
    let a = [wa3 / denom, 3.0 * wa3 / denom, 3.0 * wa3 / denom, wa3 / denom];
    let b = [
        1.0,
        (3.0 * wa3 + 2.0 * wa2 - 2.0 * wa - 3.0) / denom,
        (3.0 * wa3 - 2.0 * wa2 - 2.0 * wa + 3.0) / denom,
        (wa - 1.0) * (wa2 - wa + 1.0) / denom,
    ];
    let pass = |x: &[f64]| -> Vec<f64> {
        let mut y = x[..3].to_vec();
        y.reserve(x.len() - 3);
        for i in 3..x.len() {
            let v = a[0] * x[i] + a[1] * x[i - 1] + a[2] * x[i - 2] + a[3] * x[i - 3]
                - b[1] * y[i - 1]
                - b[2] * y[i - 2]
                - b[3] * y[i - 3];
            y.push(v);
        }
        y
    };

    // Forward, then backward on the reversed result.
    let forward = pass(samples);
    let reversed: Vec<f64> = forward.into_iter().rev().collect();
    let mut out = pass(&reversed);
    out.reverse();
    out
}

/// A natural interpolating quintic spline: C⁴, quintic between knots, through every sample,
/// with s‴ = s⁗ = 0 at both end knots (so it continues as a parabola outside the knots). It
/// minimises ∫ (s‴)² dt among all interpolants (Schoenberg), and is what OpenSim's
/// `GCVSpline` of degree 5 with zero error variance computes (Woltring 1986).
///
/// Stored as value, slope and curvature at every knot; between knots it is the quintic
/// Hermite interpolant of those. Building it solves a banded 2n × 2n system (n knots) in
/// O(n).
#[derive(Debug, Clone, PartialEq)]
pub struct QuinticSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    d1: Vec<f64>,
    d2: Vec<f64>,
}

impl QuinticSpline {
    /// The spline through `(x[i], y[i])`.
    ///
    /// # Errors
    /// [`SignalError::TooFewSamples`] for fewer than 6 knots (GCVSPL's minimum, 2 × half-order
    /// 3), [`SignalError::InvalidSamples`] for different lengths, non-finite numbers or knots
    /// that do not strictly increase.
    pub fn new(x: &[f64], y: &[f64]) -> Result<Self, SignalError> {
        let fitter = QuinticFitter::new(x)?;
        fitter.fit(y)
    }

    /// The knots \[s\].
    #[must_use]
    pub fn knots(&self) -> &[f64] {
        &self.x
    }

    /// Value at `t`.
    #[must_use]
    pub fn value(&self, t: f64) -> f64 {
        self.value_and_derivatives(t)[0]
    }

    /// `[s(t), s′(t), s″(t)]`. Outside the knots the spline continues as the parabola of its
    /// end knot.
    #[must_use]
    pub fn value_and_derivatives(&self, t: f64) -> [f64; 3] {
        let n = self.x.len();
        // Outside: s = y + d1·u + d2·u²/2 about the end knot.
        for end in [0, n - 1] {
            let u = t - self.x[end];
            if (end == 0 && u < 0.0) || (end == n - 1 && u > 0.0) {
                let (y, d1, d2) = (self.y[end], self.d1[end], self.d2[end]);
                return [y + d1 * u + 0.5 * d2 * u * u, d1 + d2 * u, d2];
            }
        }
        // Inside interval i, with w = (t − x_i)/h ∈ [0, 1].
        let i = self.x.partition_point(|&k| k <= t).saturating_sub(1).min(n - 2);
        let h = self.x[i + 1] - self.x[i];
        let w = (t - self.x[i]) / h;
        let (p1, p2) = (self.d1[i] * h, self.d2[i] * h * h);
        let [a3, a4, a5] =
            hermite_high_coefficients(self.y[i + 1] - self.y[i], p1, p2, self.d1[i + 1] * h, self.d2[i + 1] * h * h);
        let value = self.y[i] + w * (p1 + w * (0.5 * p2 + w * (a3 + w * (a4 + w * a5))));
        let slope = p1 + w * (p2 + w * (3.0 * a3 + w * (4.0 * a4 + w * 5.0 * a5)));
        let curvature = p2 + w * (6.0 * a3 + w * (12.0 * a4 + w * 20.0 * a5));
        [value, slope / h, curvature / (h * h)]
    }
}

/// The w³, w⁴, w⁵ coefficients of the quintic Hermite interpolant on one interval in the
/// normalised variable w ∈ [0, 1], given Δy = y₁ − y₀ and the end slopes and curvatures
/// scaled by the interval length h (p1 = h·y′, p2 = h²·y″ at w = 0; q1, q2 at w = 1).
fn hermite_high_coefficients(dy: f64, p1: f64, p2: f64, q1: f64, q2: f64) -> [f64; 3] {
    let r0 = dy - p1 - 0.5 * p2;
    let r1 = q1 - p1 - p2;
    let r2 = q2 - p2;
    [10.0 * r0 - 4.0 * r1 + 0.5 * r2, -15.0 * r0 + 7.0 * r1 - r2, 6.0 * r0 - 3.0 * r1 + 0.5 * r2]
}

/// The factorised system of the natural quintic spline on fixed knots, reusable for many
/// columns of values.
///
/// Unknowns per knot: e1 = H·s′ and e2 = H²·s″ (H the mean knot spacing, for scaling).
/// Equations: s‴ and s⁗ continuous at interior knots, zero at the end knots; each is a linear
/// combination of the Hermite remainders r0, r1, r2 of one interval.
struct QuinticFitter {
    x: Vec<f64>,
    scale: f64,
    lu: BandLu,
}

/// Coefficients of s‴·H³ and s⁗·H⁴ at an interval's left and right ends on the remainders
/// (r0, r1, r2): rows s‴(0), s⁗(0), s‴(h), s⁗(h), times h³ resp. h⁴.
const END_DERIVATIVES: [[f64; 3]; 4] =
    [[60.0, -24.0, 3.0], [-360.0, 168.0, -24.0], [60.0, -36.0, 9.0], [360.0, -192.0, 36.0]];

impl QuinticFitter {
    fn new(x: &[f64]) -> Result<Self, SignalError> {
        let n = x.len();
        if n < 6 {
            return Err(SignalError::TooFewSamples { needed: 6, found: n });
        }
        if !x.iter().all(|v| v.is_finite()) || !x.windows(2).all(|w| w[0] < w[1]) {
            return Err(SignalError::InvalidSamples {
                message: "the knots (times) must be finite and strictly increasing".to_owned(),
            });
        }
        let scale = (x[n - 1] - x[0]) / (n - 1) as f64;
        let mut a = BandMatrix::new(2 * n, 3, 3);
        for i in 0..n - 1 {
            // Remainders of interval i as linear forms in (e1_i, e2_i, e1_{i+1}, e2_{i+1}).
            let rho = (x[i + 1] - x[i]) / scale;
            let r =
                [[-rho, -0.5 * rho * rho, 0.0, 0.0], [-rho, -rho * rho, rho, 0.0], [0.0, -rho * rho, 0.0, rho * rho]];
            for (k, coef) in END_DERIVATIVES.iter().enumerate() {
                // Left-end rows belong to knot i (as the right side of a continuity equation,
                // hence the minus sign, except at knot 0 where they are the boundary condition).
                let (row, sign, power) = match k {
                    0 => (2 * i, if i == 0 { 1.0 } else { -1.0 }, 3),
                    1 => (2 * i + 1, if i == 0 { 1.0 } else { -1.0 }, 4),
                    2 => (2 * (i + 1), 1.0, 3),
                    _ => (2 * (i + 1) + 1, 1.0, 4),
                };
                let f = sign / rho.powi(power);
                for (u, col) in (2 * i..2 * i + 4).enumerate() {
                    let c = coef[0] * r[0][u] + coef[1] * r[1][u] + coef[2] * r[2][u];
                    a.add(row, col, f * c);
                }
            }
        }
        let lu = a.factor().ok_or_else(|| SignalError::InvalidSamples {
            message: "the spline system is singular (knots too unevenly spaced)".to_owned(),
        })?;
        Ok(Self { x: x.to_vec(), scale, lu })
    }

    fn fit(&self, y: &[f64]) -> Result<QuinticSpline, SignalError> {
        let n = self.x.len();
        if y.len() != n {
            return Err(SignalError::InvalidSamples { message: format!("{} values for {n} knots", y.len()) });
        }
        if !y.iter().all(|v| v.is_finite()) {
            return Err(SignalError::InvalidSamples { message: "a value is NaN or infinite".to_owned() });
        }
        // Right-hand side: minus the Δy terms (Δy enters only r0, with coefficient 1).
        let mut rhs = vec![0.0; 2 * n];
        for i in 0..n - 1 {
            let rho = (self.x[i + 1] - self.x[i]) / self.scale;
            let dy = y[i + 1] - y[i];
            for (k, coef) in END_DERIVATIVES.iter().enumerate() {
                let (row, sign, power) = match k {
                    0 => (2 * i, if i == 0 { 1.0 } else { -1.0 }, 3),
                    1 => (2 * i + 1, if i == 0 { 1.0 } else { -1.0 }, 4),
                    2 => (2 * (i + 1), 1.0, 3),
                    _ => (2 * (i + 1) + 1, 1.0, 4),
                };
                rhs[row] -= sign / rho.powi(power) * coef[0] * dy;
            }
        }
        self.lu.solve_mut(&mut rhs);
        let d1 = (0..n).map(|i| rhs[2 * i] / self.scale).collect();
        let d2 = (0..n).map(|i| rhs[2 * i + 1] / (self.scale * self.scale)).collect();
        Ok(QuinticSpline { x: self.x.clone(), y: y.to_vec(), d1, d2 })
    }
}

/// A square band matrix with `kl` sub- and `ku` superdiagonals, stored by rows with room for
/// the `kl` extra superdiagonals that partial pivoting fills in.
struct BandMatrix {
    n: usize,
    kl: usize,
    ku: usize,
    /// Row i holds columns i − kl ..= i + ku + kl at offsets 0 ..= 2kl + ku.
    rows: Vec<Vec<f64>>,
}

impl BandMatrix {
    fn new(n: usize, kl: usize, ku: usize) -> Self {
        Self { n, kl, ku, rows: vec![vec![0.0; 2 * kl + ku + 1]; n] }
    }

    fn idx(&self, i: usize, j: usize) -> usize {
        debug_assert!(j + self.kl >= i && j <= i + self.ku + self.kl, "({i}, {j}) outside the band");
        j + self.kl - i
    }

    fn add(&mut self, i: usize, j: usize, v: f64) {
        let k = self.idx(i, j);
        self.rows[i][k] += v;
    }

    fn get(&self, i: usize, j: usize) -> f64 {
        self.rows[i][self.idx(i, j)]
    }

    fn set(&mut self, i: usize, j: usize, v: f64) {
        let k = self.idx(i, j);
        self.rows[i][k] = v;
    }

    /// LU factorisation with partial pivoting (LAPACK `gbtrf`'s scheme); `None` if singular.
    fn factor(mut self) -> Option<BandLu> {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        let mut pivots = vec![0; n];
        for k in 0..n {
            let last_row = (k + kl).min(n - 1);
            let last_col = (k + ku + kl).min(n - 1);
            // Pivot: the largest entry of column k on or below the diagonal.
            let p = (k..=last_row).max_by(|&a, &b| self.get(a, k).abs().total_cmp(&self.get(b, k).abs()))?;
            if self.get(p, k) == 0.0 {
                return None;
            }
            pivots[k] = p;
            if p != k {
                for j in k..=last_col {
                    let (vk, vp) = (self.get(k, j), self.get(p, j));
                    self.set(k, j, vp);
                    self.set(p, j, vk);
                }
            }
            // Eliminate below the pivot; keep the multipliers in place of the zeros.
            let pivot = self.get(k, k);
            for r in k + 1..=last_row {
                let l = self.get(r, k) / pivot;
                if l != 0.0 {
                    for j in k + 1..=last_col {
                        let v = self.get(r, j) - l * self.get(k, j);
                        self.set(r, j, v);
                    }
                }
                self.set(r, k, l);
            }
        }
        Some(BandLu { a: self, pivots })
    }
}

/// A factorised [`BandMatrix`]: P·A = L·U, row swaps in `pivots`.
struct BandLu {
    a: BandMatrix,
    pivots: Vec<usize>,
}

impl BandLu {
    /// Solves A·x = b in place (`b` becomes x).
    fn solve_mut(&self, b: &mut [f64]) {
        let (n, kl, ku) = (self.a.n, self.a.kl, self.a.ku);
        assert_eq!(b.len(), n, "BandLu::solve_mut: right-hand side of the wrong length");
        // Forward: swaps and L, in factorisation order.
        for k in 0..n {
            b.swap(k, self.pivots[k]);
            for r in k + 1..=(k + kl).min(n - 1) {
                b[r] -= self.a.get(r, k) * b[k];
            }
        }
        // Backward: U.
        for i in (0..n).rev() {
            let mut v = b[i];
            for j in i + 1..=(i + ku + kl).min(n - 1) {
                v -= self.a.get(i, j) * b[j];
            }
            b[i] = v / self.a.get(i, i);
        }
    }
}

/// Filtered coordinates with their derivatives at the output times, in SI.
#[derive(Debug, Clone, PartialEq)]
pub struct FilteredMotion {
    /// Output times \[s\]: the processed grid's own time stamps in the window (see
    /// [`filter_coordinates`]), strictly increasing.
    pub time: Vec<f64>,
    /// Column labels, in the storage's order.
    pub labels: Vec<String>,
    /// Values per label, per time: q \[rad\] for rotational labels, \[m\] (file units) otherwise.
    pub q: Vec<Vec<f64>>,
    /// First derivatives q̇ per label, per time \[rad/s\] or \[m/s\].
    pub qdot: Vec<Vec<f64>>,
    /// Second derivatives q̈ per label, per time \[rad/s²\] or \[m/s²\].
    pub qddot: Vec<Vec<f64>>,
    /// The splines, one per label, for evaluation at other times.
    pub splines: Vec<QuinticSpline>,
}

impl FilteredMotion {
    /// Index of `label` into [`FilteredMotion::labels`], `q`, `qdot`, `qddot`.
    #[must_use]
    pub fn index(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }
}

/// Largest index whose time is ≤ t (0 if t is before the first): OpenSim's
/// `Storage::findIndex`.
fn find_index(time: &[f64], t: f64) -> usize {
    time.partition_point(|&x| x <= t).saturating_sub(1)
}

/// The coordinate processing of OpenSim 4.6's `InverseDynamicsTool` (module docs): with
/// `cutoff_hz = Some(fc)`, pad by n/2 samples, resample uniformly if needed, low-pass at
/// `fc` \[Hz\] (zero phase); then degrees → radians for the labels where `rotational(label)`
/// (only if `storage.in_degrees()`); then natural quintic splines, evaluated with q̇ and q̈.
/// With `None`, no padding, resampling or filtering (OpenSim's negative cutoff).
///
/// Output times are the processed grid's own stamps from the last one at or before
/// max(first, `t0`) to the last one at or before min(last, `t1`); with padding the grid is
/// not the file's (for subject01 it starts at 0.39999934 s, with samples before the data's
/// first time 0.5 s).
///
/// # Errors
/// [`SignalError::InvalidCutoff`] for a cutoff outside [[`MIN_CUTOFF_HZ`], Nyquist) = [0.5 Hz,
/// half the (resampled) sampling rate);
/// [`SignalError::InvalidTimeStep`] for times that are not finite or do not increase by at
/// least [`MIN_TIME_STEP`] (1e-6 s);
/// [`SignalError::InvalidWindow`] if `t0 > t1`, either is NaN, or the window misses the
/// processed grid (the padded one when filtering);
/// [`SignalError::TooFewSamples`] for fewer than 6 rows.
pub fn filter_coordinates(
    storage: &Storage,
    rotational: &dyn Fn(&str) -> bool,
    cutoff_hz: Option<f64>,
    t0: f64,
    t1: f64,
) -> Result<FilteredMotion, SignalError> {
    let n = storage.nrows();
    if n < 6 {
        return Err(SignalError::TooFewSamples { needed: 6, found: n });
    }
    let raw_time = storage.time();
    if !raw_time[0].is_finite() {
        return Err(SignalError::InvalidTimeStep { index: 0, step: raw_time[0] });
    }
    for (k, w) in raw_time.windows(2).enumerate() {
        let step = w[1] - w[0];
        if !(step.is_finite() && step >= MIN_TIME_STEP) {
            return Err(SignalError::InvalidTimeStep { index: k + 1, step });
        }
    }
    if t0.is_nan() || t1.is_nan() || t0 > t1 {
        return Err(SignalError::InvalidWindow { t0, t1, first: raw_time[0], last: raw_time[n - 1] });
    }

    // 1–2. Pad, resample to a uniform grid if needed, low-pass.
    let (time, mut columns) = match cutoff_hz {
        None => (raw_time.to_vec(), storage.columns().to_vec()),
        Some(fc) => {
            // Odd padding repeats the steps, so the smallest step (the resampled grid's) is
            // the raw data's.
            let dt_min = raw_time.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
            if !(fc.is_finite() && fc >= MIN_CUTOFF_HZ && fc < 0.5 / dt_min) {
                return Err(SignalError::InvalidCutoff { cutoff_hz: fc, nyquist_hz: 0.5 / dt_min });
            }
            let pad = n / 2;
            let time = pad_mirror(raw_time, pad);
            let columns: Vec<Vec<f64>> = storage.columns().iter().map(|c| pad_mirror(c, pad)).collect();
            let grid = resample_if_nonuniform(time, columns)?;
            let nyquist_hz = 0.5 / grid.dt;
            if fc >= nyquist_hz {
                return Err(SignalError::InvalidCutoff { cutoff_hz: fc, nyquist_hz });
            }
            let filtered = grid.columns.iter().map(|c| lowpass_zero_phase(c, grid.dt, fc)).collect();
            (grid.time, filtered)
        }
    };

    // 3. Degrees → radians.
    if storage.in_degrees() {
        for (label, column) in storage.labels().iter().zip(&mut columns) {
            if rotational(label) {
                for v in column.iter_mut() {
                    *v = v.to_radians();
                }
            }
        }
    }

    // 4. Splines, evaluated at the grid's stamps in the window (which may reach into the
    // padding, as in OpenSim).
    let (first, last) = (time[0], time[time.len() - 1]);
    if t1 < first || t0 > last {
        return Err(SignalError::InvalidWindow { t0, t1, first, last });
    }
    let fitter = QuinticFitter::new(&time)?;
    let splines = columns.iter().map(|c| fitter.fit(c)).collect::<Result<Vec<_>, _>>()?;
    let (start, end) = (first.max(t0), last.min(t1));
    let (i0, i1) = (find_index(&time, start), find_index(&time, end));
    let out_time = time[i0..=i1].to_vec();
    let mut q = Vec::with_capacity(splines.len());
    let mut qdot = Vec::with_capacity(splines.len());
    let mut qddot = Vec::with_capacity(splines.len());
    for s in &splines {
        let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
        for &t in &out_time {
            let [v, d1, d2] = s.value_and_derivatives(t);
            a.push(v);
            b.push(d1);
            c.push(d2);
        }
        q.push(a);
        qdot.push(b);
        qddot.push(c);
    }
    Ok(FilteredMotion { time: out_time, labels: storage.labels().to_vec(), q, qdot, qddot, splines })
}

/// OpenSim's `Storage::lowpassIIR` preamble: with Δt_min the smallest time step, if the mean
/// step exceeds it by more than machine ε, resample every column at Δt_min (at most 100 000
/// steps) from the first time, stepping t += Δt_min while t ≤ last, through natural quintic
/// splines (`Storage::resample(dtmin, 5)`).
fn resample_if_nonuniform(time: Vec<f64>, columns: Vec<Vec<f64>>) -> Result<UniformGrid, SignalError> {
    let n = time.len();
    let (first, last) = (time[0], time[n - 1]);
    let dt_min = time.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
    let dt_mean = (last - first) / (n - 1) as f64;
    if dt_mean - dt_min <= f64::EPSILON {
        return Ok(UniformGrid { time, columns, dt: dt_min });
    }
    let dt = if (last - first) / dt_min > 100_000.0 { (last - first) / 100_000.0 } else { dt_min };

    // The new grid, accumulated as OpenSim does (x += dt).
    let mut grid = Vec::new();
    let mut t = first;
    while t <= last {
        grid.push(t);
        t += dt;
    }
    let fitter = QuinticFitter::new(&time)?;
    let mut resampled = Vec::with_capacity(columns.len());
    for c in &columns {
        let s = fitter.fit(c)?;
        resampled.push(grid.iter().map(|&t| s.value(t)).collect());
    }
    Ok(UniformGrid { time: grid, columns: resampled, dt })
}

/// Samples on a uniform grid: what the low-pass filter needs.
struct UniformGrid {
    /// Time stamps \[s\], step `dt`.
    time: Vec<f64>,
    /// Columns of values at those times.
    columns: Vec<Vec<f64>>,
    /// The step \[s\].
    dt: f64,
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;
    use std::path::Path;

    use sinew_io::table::read_csv;
    use sinew_model::spec::MotionType;

    use super::*;

    #[test]
    fn pad_mirror_reflects_through_the_end_points() {
        assert_eq!(pad_mirror(&[0.0, 1.0, 4.0, 9.0], 2), [-4.0, -1.0, 0.0, 1.0, 4.0, 9.0, 14.0, 17.0]);
        assert_eq!(pad_mirror(&[3.0], 0), [3.0]);
    }

    #[test]
    fn lowpass_passes_low_and_stops_high_frequencies() {
        let dt = 0.001;
        let wave = |f: f64| -> Vec<f64> {
            (0..4000).map(|i| (2.0 * std::f64::consts::PI * f * f64::from(i) * dt).sin()).collect()
        };
        let gain = |f: f64| {
            let y = lowpass_zero_phase(&wave(f), dt, 6.0);
            y[1000..3000].iter().fold(0.0f64, |m, v| m.max(v.abs()))
        };
        // Two passes of a 3rd-order Butterworth: 1/2 at the cutoff (bilinear-warped exactly).
        assert!((gain(6.0) - 0.5).abs() < 2e-3, "gain at fc {}", gain(6.0));
        assert!(gain(0.5) > 0.999);
        assert!(gain(60.0) < 1e-5);
    }

    #[test]
    fn quintic_spline_is_natural_and_interpolates() {
        let x: Vec<f64> = (0..30).map(|i| f64::from(i).powf(1.1) * 0.05).collect();
        let y: Vec<f64> = x.iter().map(|t| (3.0 * t).sin()).collect();
        let s = QuinticSpline::new(&x, &y).unwrap();
        for (xi, yi) in x.iter().zip(&y) {
            assert!((s.value(*xi) - yi).abs() < 1e-13);
        }
        // Interior accuracy for a smooth function, and C² at a knot from both sides.
        let t = 0.77;
        let [v, d1, d2] = s.value_and_derivatives(t);
        assert!((v - (3.0 * t).sin()).abs() < 1e-6 && (d1 - 3.0 * (3.0 * t).cos()).abs() < 1e-4, "{v} {d1}");
        assert!((d2 + 9.0 * (3.0 * t).sin()).abs() < 1e-2, "{d2}");
        let k = x[10];
        let (l, r) = (s.value_and_derivatives(k - 1e-9), s.value_and_derivatives(k + 1e-9));
        assert!((l[2] - r[2]).abs() < 1e-5);
        // Natural: s‴ = s⁗ = 0 at the ends, so s″ is flat there (unlike in the interior).
        let e = 1e-4;
        let c = |t: f64| s.value_and_derivatives(t)[2];
        let end_slope = (c(x[0] + e) - c(x[0])) / e;
        let mid_slope = (c(x[15] + e) - c(x[15])) / e;
        assert!(end_slope.abs() < 1e-3 && mid_slope.abs() > 1.0, "s‴ at the end {end_slope}, inside {mid_slope}");
        assert!(matches!(QuinticSpline::new(&x[..5], &y[..5]), Err(SignalError::TooFewSamples { .. })));
    }

    #[test]
    fn filter_coordinates_converts_and_differentiates() {
        // q = 10 + 20 t + 30 t² degrees (a parabola: the natural quintic spline is exact).
        let time: Vec<f64> = (0..20).map(|i| 0.5 + f64::from(i) / 60.0).collect();
        let deg: Vec<f64> = time.iter().map(|t| 10.0 + 20.0 * t + 30.0 * t * t).collect();
        let x: Vec<f64> = time.iter().map(|t| 0.1 * t).collect();
        let s = Storage::new("m", vec!["knee".into(), "tx".into()], time.clone(), vec![deg, x], true);
        let rot = |l: &str| l == "knee";
        let m = filter_coordinates(&s, &rot, None, 0.6, 0.7).unwrap();
        assert_eq!(m.time.first(), Some(&time[6]));
        assert_eq!(m.time.last(), Some(&time[12]));
        for (k, &t) in m.time.iter().enumerate() {
            let r = std::f64::consts::PI / 180.0;
            assert!((m.q[0][k] - (10.0 + 20.0 * t + 30.0 * t * t) * r).abs() < 1e-13);
            assert!((m.qdot[0][k] - (20.0 + 60.0 * t) * r).abs() < 1e-10);
            assert!((m.qddot[0][k] - 60.0 * r).abs() < 1e-7);
            assert!((m.qdot[1][k] - 0.1).abs() < 1e-11, "translations stay in m");
        }
        // Filtering keeps a straight line (odd padding, unit DC gain) once the filter's
        // start-up (3 copied samples, at the ends of the padding) has died out.
        let long: Vec<f64> = (0..200).map(|i| f64::from(i) / 60.0).collect();
        let line =
            Storage::new("m", vec!["tx".into()], long.clone(), vec![long.iter().map(|t| 0.1 * t).collect()], false);
        let f = filter_coordinates(&line, &rot, Some(6.0), 1.0, 2.0).unwrap();
        assert_eq!(f.time.len(), 61);
        assert!(f.q[0].iter().zip(&f.time).all(|(q, t)| (q - 0.1 * t).abs() < 1e-12), "{:?}", f.q[0]);
        assert!(f.qdot[0].iter().all(|v| (v - 0.1).abs() < 1e-10), "{:?}", f.qdot[0]);
        // Errors.
        let e = filter_coordinates(&s, &rot, Some(-1.0), 0.6, 0.7).unwrap_err();
        assert!(matches!(e, SignalError::InvalidCutoff { .. }), "{e}");
        assert!(matches!(filter_coordinates(&s, &rot, None, 0.7, 0.6), Err(SignalError::InvalidWindow { .. })));
        assert!(matches!(filter_coordinates(&s, &rot, None, 2.0, 3.0), Err(SignalError::InvalidWindow { .. })));
    }

    /// Tolerance scale from `SINEW_TOL_SCALE` (default 1; 0 prints without asserting).
    fn tol_scale() -> f64 {
        std::env::var("SINEW_TOL_SCALE").ok().and_then(|s| s.parse().ok()).unwrap_or(1.0)
    }

    /// OpenSim 4.6's ID-tool kinematics (`tests/golden/golden_id_walk_states.csv`) from
    /// `subject01_walk1_ik.mot` with the shipped setup: 6 Hz, t = 0.4 … 1.6 s.
    #[test]
    fn golden_subject01_walk_states_match_opensim() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let ik = root.join("../shared/data/opensim/subject01_walk1/subject01_walk1_ik.mot");
        if !ik.exists() {
            // In CI the shared data must be there (the same rule as tests/support/shared_data.rs).
            let ci = std::env::var("CI").unwrap_or_default();
            assert!(ci.is_empty(), "{} is absent, but CI={ci:?} is set: CI must have ../shared", ik.display());
            println!("SKIPPED golden_subject01_walk_states_match_opensim: {} is absent", ik.display());
            return;
        }
        let storage = sinew_io::read_storage(&ik).unwrap();
        let model = crate::gait2392().compile().unwrap();
        let rotational = |label: &str| {
            model.coordinates().iter().any(|c| c.name == label && c.motion_type == MotionType::Rotational)
        };
        let m = filter_coordinates(&storage, &rotational, Some(6.0), 0.4, 1.6).unwrap();

        // Times.
        let times = read_csv(&root.join("tests/golden/golden_id_walk_times.csv")).unwrap();
        assert_eq!(m.time.len(), times.rows.len());
        let dt = (0..times.rows.len()).map(|r| (m.time[r] - times.number(r, 1).unwrap()).abs()).fold(0.0, f64::max);
        println!("times: {} states, max |Δt| = {dt:.2e} s", m.time.len());

        // States, per coordinate: interior, and the first and last 7 (the first 6 lie in the
        // padding before the data's first time 0.5 s).
        let states = read_csv(&root.join("tests/golden/golden_id_walk_states.csv")).unwrap();
        let mut worst: HashMap<String, [[f64; 3]; 2]> = HashMap::new();
        for r in 0..states.rows.len() {
            let sid: usize = states.rows[r][0].parse().unwrap();
            let name = &states.rows[r][1];
            let j = m.index(name).unwrap_or_else(|| panic!("no column {name}"));
            let ours = [m.q[j][sid], m.qdot[j][sid], m.qddot[j][sid]];
            let w = worst.entry(name.clone()).or_default();
            let at_end = sid <= 6 || sid + 7 >= m.time.len();
            for k in 0..3 {
                let e = (ours[k] - states.number(r, 2 + k).unwrap()).abs();
                let slot = usize::from(at_end);
                w[slot][k] = w[slot][k].max(e);
            }
        }
        let mut names: Vec<&String> = worst.keys().collect();
        names.sort_by_key(|n| m.index(n));
        let mut overall = [0.0f64; 3];
        println!(
            "{:<18} {:>10} {:>10} {:>10}   {:>10} {:>10} {:>10}",
            "coordinate", "|Δq|", "|Δq̇|", "|Δq̈|", "ends: |Δq|", "|Δq̇|", "|Δq̈|"
        );
        for n in names {
            let [mid, ends] = worst[n];
            println!(
                "{n:<18} {:>10.2e} {:>10.2e} {:>10.2e}   {:>10.2e} {:>10.2e} {:>10.2e}",
                mid[0], mid[1], mid[2], ends[0], ends[1], ends[2]
            );
            for k in 0..3 {
                overall[k] = overall[k].max(mid[k]).max(ends[k]);
            }
        }
        println!(
            "max over all: |Δq| {:.2e}, |Δq̇| {:.2e}, |Δq̈| {:.2e} (rad or m, /s, /s²)",
            overall[0], overall[1], overall[2]
        );

        // Tolerances. OpenSim and Sinew compute the same natural quintic splines (GCVSPL's
        // 1e-15 relative smoothing aside) on the same grid, so only rounding separates them:
        // measured 0 s on the times, 2.7e-15 on q, 6.1e-14 on q̇, 5.0e-12 on q̈ (rounding grows
        // ~1/Δt per derivative, Δt = 1/60 s). The tolerances are ~20–40× those, for other
        // platforms' libm and summation orders. Goals were 1e-5, 1e-3 and 0.05.
        let scale = tol_scale();
        if scale > 0.0 {
            assert!(dt <= 1e-13 * scale, "times differ by {dt:e} s");
            let tol = [1e-13, 1e-12, 1e-10];
            for k in 0..3 {
                assert!(overall[k] <= tol[k] * scale, "derivative {k}: {:.2e} > {:.0e}", overall[k], tol[k] * scale);
            }
        }
    }
}
