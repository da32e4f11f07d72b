//! OpenSim 4.6's `WrapEllipsoid`: the wrap of one straight path segment over an ellipsoid,
//! reproducing OpenSim's numbers (its iterative tangent points, its sampled surface path), in
//! the ellipsoid's own frame: centred on the origin, semi-axes `radii` along x, y and z (OpenSim's
//! `dimensions`), in metres. On the 216 segments of `tests/golden/golden_wrap_ellipsoid.csv`
//! (tools/golden/gen_ellipsoid_golden.py: methods hybrid, midpoint and axial, quadrants all,
//! +x, -y and z, arm26's `TRIlonghh` posed) every decision agrees, lengths within 6e-17 m,
//! tangent points within 2e-17 m and surface lengths within 5e-17 m: OpenSim 4.6's binary runs
//! the source it was built from, and this module follows its arithmetic step by step (including
//! its 4×4 Gauss–Jordan inverse), so even its loose iterations are reproduced.
//!
//! # How OpenSim wraps a segment over an ellipsoid
//!
//! All coordinates are first scaled by `3 / (rx + ry + rz)` (so the ellipsoid's size is about 1).
//! A point inside (`Σ (x_i / r_i)² − 1 < −1e-4`) gives [`WrapOutcome::InsideRadius`]. The segment
//! is left straight ([`WrapOutcome::NoWrap`]) when `p` and `s` are seen in the same direction
//! from the centre (`unit(p) · unit(s) − 1` within 1e-4) or when its line does not enter the
//! ellipsoid at two parameters strictly inside the segment. Otherwise the wrap is always
//! *mandatory* ([`WrapOutcome::Mandatory`]), with or without a quadrant: a quadrant only
//! chooses the side. OpenSim then picks a point `c1` on the surface that fixes the wrapping
//! plane (the plane through `p`, `s` and `c1`), by the `PathWrap`'s `method`:
//! `midpoint`: the surface point closest to the middle of the chord the line cuts out of the
//! ellipsoid; `axial` ("Frans"): take the coordinate axis most parallel to the segment, the
//! chord's point where that coordinate is 0 and its closest surface point in that coordinate
//! plane (a 2-D point-to-ellipse problem); `hybrid` (the default): the axial point when the
//! segment is within ~26° of an axis (largest direction cosine `μ ≥ 0.9`), the "fan" below
//! `μ = 0.7073` (the average of the unit vectors from 298 chord points to their closest surface
//! points, added to the chord's middle and projected onto the surface), a linear blend of the
//! two in between (the axial point faded out when its chord point lies within 30 % of the
//! chord's ends or beyond). With a quadrant, a `c1` on the forbidden side is mirrored to the
//! allowed side (and, when the fan contributed, pulled towards the plane `axis = 0` by the fan's
//! weight and projected back onto the surface). Each tangent point starts at `c1` (`axial`:
//! at the chord's ends when the axial chord point is outside the chord) and is moved by a
//! damped Gauss–Newton (Levenberg–Marquardt) iteration until it lies in the plane, on the
//! surface and its tangent plane contains the end point, to a sum of squared residuals below
//! 1e-8 (at most 50 steps): OpenSim's tangent points are on the surface only to ~1e-4 relative
//! and the length depends on that iteration. The surface length is that of a polyline of
//! `⌊|t1 − t2| / 1 mm⌋` pieces (at most 499; the chord itself below 1 mm) whose points are cast
//! from a centre on the plane (where the plane meets the coordinate axis nearest its normal) at
//! evenly spaced angles from `t1` to `t2`, by the short angle; with a quadrant, if the first or
//! last piece turns back towards its end point, the long way round instead (angles stepping
//! through `−(2π − φ)`; the length stays positive, unlike OpenSim's far-side sphere wraps).
//!
//! The length is not an envelope: its finite-difference gradient in `p` differs from
//! `unit(p − t1)` by a median 1.5e-3 to 6e-3 and up to 0.8 per component in 200 random wrapping
//! segments per method (the loose tangent points, the polyline's piece count jumping). OpenSim's
//! moment arms and speeds use `unit(p − t1)` at its tangent points (crate::wrap, path level,
//! step 6), so path code should do the same for ellipsoids, not differentiate this length.
//!
//! # State
//!
//! OpenSim's `PathWrap` keeps the previous wrap's result and `WrapEllipsoid::wrapLine` copies
//! its `r1`, `r2`, `c1` and `sv` into the new result first, but every path that wraps overwrites
//! them before reading them, so the result is a function of the segment alone (checked:
//! gen_ellipsoid_golden.py re-evaluates every pair in reverse order and gets bit-identical
//! lengths). The one exception is unreachable in practice: when OpenSim's Newton iteration for
//! the closest surface point does not reach `|f| < 1e-9` in 64 steps it leaves its output
//! untouched, and for the `midpoint` method or the fan's final projection that output is the
//! previous wrap's `c1`. Here the last Newton iterate is used instead; no such case occurs in the
//! golden data (the test counts them).
//!
//! # Speed
//!
//! The fan's 298 closest-point solves (about six Newton steps each, each step bound by its one
//! division) are most of a hybrid wrap's cost. They run four samples at a time in lockstep
//! (`Ellipsoid::fan_sum`): each sample's arithmetic is OpenSim's, unchanged, and its unit
//! vector is added in sample order, so the result is the same to the bit (tested against the
//! one-at-a-time loop), while the four quotients go two to an SSE2 division. The full-body
//! model's muscle kinematics (eight humeral-head wraps at the benchmark pose) fell from 75 to
//! 50 µs (docs/benchmarks.md, session 11). A warm start of each solve from its neighbour's root
//! would halve the steps but moves OpenSim's loose tangent points by up to 4e-6 m, so it is not
//! used.
//!
//! # Where this differs from OpenSim 4.6 on purpose
//!
//! - A rounding-level `acos` argument outside `[−1, 1]` is clamped (OpenSim: NaN).
//! - Radii that are not finite and positive (OpenSim throws for negative ones and divides by
//!   zero for zero), or any non-finite result, give [`WrapOutcome::NoWrap`], never a NaN wrap.
//!
//! The `quadrant` test quirk: OpenSim's fan weight is `−∞` unless the fan ran, and its check
//! `EQUAL_WITHIN_ERROR(fanWeight, −∞)` is `|−∞ − (−∞)| ≤ 2e-13`, which is false (NaN), so a
//! mirrored `c1` from the axial or midpoint methods is never pulled towards the plane
//! (reproduced).

use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;
use thiserror::Error;

use crate::wrap::{Quadrant, WrapOutcome, Wrapped};

type A3 = [f64; 3];

/// Below this `Σ (x_i / r_i)² − 1` a point is inside.
const INSIDE: f64 = -1e-4;
/// `|unit(p) · unit(s) − 1|` below this: `p` and `s` in one direction from the centre.
const COLLINEAR: f64 = 1e-4;
/// Within this of the surface (`|Σ (x_i / r_i)² − 1|`) an end point is its own tangent point.
const ON_SURFACE: f64 = 1e-4;
/// The tangent-point iteration stops below this sum of squared residuals.
const TINY: f64 = 1e-8;
/// Hybrid: at or below this direction cosine the fan alone; above, the axial point blends in.
const MU_BLEND_MIN: f64 = 0.7073;
/// Hybrid: at or above this direction cosine the axial point alone.
const MU_BLEND_MAX: f64 = 0.9;
/// The fan's chord samples: `i / FAN_SAMPLES` for `i` in `1..FAN_SAMPLES - 1`.
const FAN_SAMPLES: usize = 300;
/// The fan's closest-point solves run this many at a time (`Ellipsoid::fan_sum`).
const FAN_LANES: usize = 4;
/// Hybrid: the axial point fades out within this fraction of the chord's ends.
const SV_BOUNDARY_BLEND: f64 = 0.3;
/// The surface polyline's piece length \[m\], and its most pieces.
const SEGMENT_LENGTH: f64 = 0.001;
const MAX_SEGMENTS: usize = 499;
/// OpenSim's `ROUNDOFF_ERROR` (a coordinate this close to 0 is on a coordinate plane).
const ROUNDOFF_ERROR: f64 = 2e-13;
/// OpenSim's `rdMath::ZERO` (pivots in its 4×4 inverse).
const ZERO: f64 = 1e-14;

/// How OpenSim's `WrapEllipsoid` chooses its wrapping plane (the `PathWrap`'s `method`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum EllipsoidMethod {
    /// The axial point for segments near an axis, the fan otherwise, blended in between
    /// (OpenSim's default).
    #[default]
    Hybrid,
    /// The surface point closest to the middle of the chord.
    Midpoint,
    /// The axial ("Frans") point: the chord's point on the coordinate plane across the axis most
    /// parallel to the segment, projected onto the ellipse in that plane.
    Axial,
}

/// A method text OpenSim would reject.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error(
    "invalid wrap method `{text}`: OpenSim accepts hybrid, Hybrid, HYBRID, midpoint, Midpoint, \
     MIDPOINT, axial, Axial, AXIAL, Unassigned"
)]
pub struct ParseEllipsoidMethodError {
    /// The text that was given.
    pub text: String,
}

impl FromStr for EllipsoidMethod {
    type Err = ParseEllipsoidMethodError;

    /// OpenSim's spellings, surrounding whitespace ignored: `hybrid`, `Hybrid`, `HYBRID` and
    /// `Unassigned` (OpenSim's default, meaning hybrid); `midpoint`, `Midpoint`, `MIDPOINT`;
    /// `axial`, `Axial`, `AXIAL`.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text.trim() {
            "hybrid" | "Hybrid" | "HYBRID" | "Unassigned" => Ok(EllipsoidMethod::Hybrid),
            "midpoint" | "Midpoint" | "MIDPOINT" => Ok(EllipsoidMethod::Midpoint),
            "axial" | "Axial" | "AXIAL" => Ok(EllipsoidMethod::Axial),
            _ => Err(ParseEllipsoidMethodError { text: text.to_string() }),
        }
    }
}

impl fmt::Display for EllipsoidMethod {
    /// OpenSim's canonical spelling: "hybrid", "midpoint", "axial".
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            EllipsoidMethod::Hybrid => "hybrid",
            EllipsoidMethod::Midpoint => "midpoint",
            EllipsoidMethod::Axial => "axial",
        })
    }
}

/// Wraps the segment `p → s` (points in the ellipsoid's frame \[m\]) over the ellipsoid with
/// semi-axes `radii` as OpenSim 4.6 does (module documentation): [`WrapOutcome::InsideRadius`],
/// [`WrapOutcome::NoWrap`] or a [`WrapOutcome::Mandatory`] wrap (never
/// [`WrapOutcome::Wrapped`]). A pure function of its arguments (OpenSim's previous-wrap state
/// does not matter, see the module documentation). Allocates nothing and never panics; NaN
/// inputs and invalid radii give `NoWrap`.
pub(crate) fn wrap_ellipsoid(
    radii: [f64; 3],
    quadrant: Quadrant,
    method: EllipsoidMethod,
    p: &Vector3<f64>,
    s: &Vector3<f64>,
) -> WrapOutcome {
    wrap_counting(radii, quadrant, method, p, s, &mut 0)
}

/// [`wrap_ellipsoid`], counting in `unconverged` the closest-point solves that did not converge.
fn wrap_counting(
    radii: [f64; 3],
    quadrant: Quadrant,
    method: EllipsoidMethod,
    p: &Vector3<f64>,
    s: &Vector3<f64>,
    unconverged: &mut usize,
) -> WrapOutcome {
    if !radii.iter().all(|r| r.is_finite() && *r > 0.0) {
        return WrapOutcome::NoWrap;
    }
    let constraint = match quadrant {
        Quadrant::Positive(a) if a < 3 => Some((a, 1.0)),
        Quadrant::Negative(a) if a < 3 => Some((a, -1.0)),
        _ => None,
    };
    let mut e = Ellipsoid { dims: radii, a: [0.0; 3], unconverged: 0 };
    let outcome = e.wrap(constraint, method, &[p[0], p[1], p[2]], &[s[0], s[1], s[2]]);
    *unconverged += e.unconverged;
    match outcome.wrapped() {
        Some(w) if !([w.t1, w.t2].iter().all(|t| t.iter().all(|x| x.is_finite())) && w.surface_length.is_finite()) => {
            WrapOutcome::NoWrap
        }
        _ => outcome,
    }
}

fn scale_factor(radii: &A3) -> f64 {
    3.0 / (radii[0] + radii[1] + radii[2])
}

// ---------------------------------------------------------------------------------------------
// Small vector helpers, in OpenSim's order of operations.

fn sqr(x: f64) -> f64 {
    x * x
}

fn dot(a: &A3, b: &A3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: &A3) -> f64 {
    dot(a, a).sqrt()
}

fn sub(a: &A3, b: &A3) -> A3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: &A3, b: &A3) -> A3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// `v / |v|` as `1/|v| · v`; the zero vector stays zero (OpenSim's `Mtx::Normalize`).
fn normalize(v: &A3) -> A3 {
    let mag = norm(v);
    if mag == 0.0 {
        return [0.0; 3];
    }
    let r = 1.0 / mag;
    [r * v[0], r * v[1], r * v[2]]
}

/// `a + t·d`.
fn along(a: &A3, t: f64, d: &A3) -> A3 {
    [a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]]
}

/// `+1` for `a >= 0`, else `-1` (OpenSim's `DSIGN`).
fn dsign(a: f64) -> f64 {
    if a >= 0.0 { 1.0 } else { -1.0 }
}

fn near_zero(x: f64) -> bool {
    x.abs() <= ROUNDOFF_ERROR
}

fn is_zero(x: f64) -> bool {
    x > -ZERO && x < ZERO
}

// ---------------------------------------------------------------------------------------------

struct Ellipsoid {
    /// The unscaled semi-axes (OpenSim's `dimensions`, read by the closest-point special case).
    dims: A3,
    /// The scaled semi-axes.
    a: A3,
    /// Closest-point solves that did not converge.
    unconverged: usize,
}

impl Ellipsoid {
    /// OpenSim's `wrapLine`: inside, no wrap or a mandatory wrap.
    fn wrap(&mut self, constraint: Option<(usize, f64)>, method: EllipsoidMethod, pt1: &A3, pt2: &A3) -> WrapOutcome {
        let factor = scale_factor(&self.dims);
        let p1 = pt1.map(|x| x * factor);
        let p2 = pt2.map(|x| x * factor);
        self.a = self.dims.map(|x| x * factor);
        let a = self.a;
        let (mut p1e, mut p2e) = (-1.0, -1.0);
        for i in 0..3 {
            p1e += sqr(p1[i] / a[i]);
            p2e += sqr(p2[i] / a[i]);
        }
        // (a NaN fails every test below and ends in no wrap)
        if p1e < INSIDE || p2e < INSIDE {
            return WrapOutcome::InsideRadius;
        }
        let p1p2 = sub(&p1, &p2);
        let ppm = dot(&normalize(&p1), &normalize(&p2)) - 1.0;
        if ppm.abs() < COLLINEAR {
            return WrapOutcome::NoWrap;
        }
        // Where the line enters and leaves the ellipsoid.
        let f1: A3 = std::array::from_fn(|i| p1p2[i] / a[i]);
        let f2: A3 = std::array::from_fn(|i| p2[i] / a[i]);
        let aa = dot(&f1, &f1);
        let bb = 2.0 * dot(&f1, &f2);
        let cc = dot(&f2, &f2) - 1.0;
        let disc = sqr(bb) - 4.0 * aa * cc;
        if disc < 0.0 {
            return WrapOutcome::NoWrap;
        }
        let l1 = (-bb + disc.sqrt()) / (2.0 * aa);
        let l2 = (-bb - disc.sqrt()) / (2.0 * aa);
        let within = |l: f64| 0.0 < l && l < 1.0;
        if !(within(l1) && within(l2)) {
            return WrapOutcome::NoWrap;
        }
        let mut r1 = along(&p2, l1, &p1p2);
        let mut r2 = along(&p2, l2, &p1p2);

        // The wrapping plane's surface point c1.
        let r1r2 = sub(&r2, &r1);
        let mut mu = normalize(&p1p2).map(f64::abs);
        // Per axis: the chord's point where that coordinate is 0, and its closest point on the
        // ellipse in that coordinate plane. OpenSim reuses these arrays as scratch below; a
        // closest-point solve that does not converge leaves its output as it was.
        let mut t = [0.0; 3];
        let mut t_sv = [[0.0; 3]; 3];
        let mut t_c1 = [[0.0; 3]; 3];
        for i in 0..3 {
            t[i] = -r1[i] / r1r2[i];
            t_sv[i] = along(&r1, t[i], &r1r2);
            let sv = t_sv[i];
            self.closest_point(&sv, Some(i), &mut t_c1[i]);
        }
        let mut best = 0;
        for i in 1..3 {
            if mu[i] > mu[best] {
                best = i;
            }
        }
        let mut c1 = [f64::NAN; 3];
        let mut fan_weight = f64::NEG_INFINITY;
        match method {
            EllipsoidMethod::Hybrid | EllipsoidMethod::Axial => {
                if method == EllipsoidMethod::Hybrid && mu[best] > MU_BLEND_MIN {
                    // Fade the axial point out when its chord point is near or beyond the ends.
                    let tb = t[best];
                    #[allow(clippy::manual_range_contains)] // as OpenSim writes it (NaN: 1)
                    let fade = if tb < 0.0 || tb > 1.0 {
                        0.0
                    } else if tb < SV_BOUNDARY_BLEND {
                        tb / SV_BOUNDARY_BLEND
                    } else if tb > 1.0 - SV_BOUNDARY_BLEND {
                        (1.0 - tb) / SV_BOUNDARY_BLEND
                    } else {
                        1.0
                    };
                    if fade < 1.0 {
                        mu[best] = MU_BLEND_MIN + fade * (mu[best] - MU_BLEND_MIN);
                    }
                }
                if method == EllipsoidMethod::Axial || mu[best] > MU_BLEND_MIN {
                    c1 = t_c1[best];
                }
                if method == EllipsoidMethod::Hybrid && mu[best] < MU_BLEND_MAX {
                    // The fan: the mean direction from chord points to their surface points.
                    let mid = along(&r1, 0.5, &r1r2);
                    let sum = normalize(&self.fan_sum::<FAN_LANES>(&r1, &r1r2, &mut t_c1[0]));
                    t_c1[0] = std::array::from_fn(|i| mid[i] + sum[i]);
                    if mu[best] <= MU_BLEND_MIN {
                        let target = t_c1[0];
                        self.closest_point(&target, None, &mut c1);
                        fan_weight = 1.0;
                    } else {
                        let tt = (mu[best] - MU_BLEND_MIN) / (MU_BLEND_MAX - MU_BLEND_MIN);
                        let one_minus = 1.0 - tt;
                        let target = t_c1[0];
                        self.closest_point(&target, None, &mut t_c1[1]);
                        t_c1[2] = std::array::from_fn(|i| tt * c1[i] + one_minus * t_c1[1][i]);
                        let target = t_c1[2];
                        self.closest_point(&target, None, &mut c1);
                        fan_weight = one_minus;
                    }
                }
            }
            EllipsoidMethod::Midpoint => {
                let sv = along(&r1, 0.5, &sub(&r2, &r1));
                self.closest_point(&sv, None, &mut c1);
            }
        }
        // The tangent points start at c1 (axial: at the chord's ends when its axial chord point
        // is outside the chord).
        let use_c1 = method != EllipsoidMethod::Axial || (t[best] > 0.0 && t[best] < 1.0);
        if use_c1 {
            r1 = c1;
            r2 = c1;
        }
        if let Some((axis, sign)) = constraint
            && dsign(c1[axis]) != sign
        {
            // Mirror c1 to the allowed side; with the fan's weight, pull it towards the plane.
            c1[axis] = -c1[axis];
            r1 = c1;
            r2 = c1;
            // (OpenSim's test whether the weight is unset, `|w − (−∞)| ≤ 2e-13`, is never true.)
            let weight = if fan_weight > 1.0 { 1.0 } else { fan_weight };
            if weight > 0.0 {
                c1[axis] += weight * (0.0 - c1[axis]);
                let target = c1;
                self.closest_point(&target, None, &mut c1);
            }
        }

        // The wrapping plane vs · x + vs4 = 0 through p1, p2 and c1.
        let vs = normalize(&cross(&p1p2, &sub(&p1, &c1)));
        let vs4 = -dot(&vs, &c1);
        self.tangent_point(p1e, &mut r1, &p1, &vs, vs4);
        self.tangent_point(p2e, &mut r2, &p2, &vs, vs4);

        let mut surface = self.surface_path(&r1, &r2, &vs, vs4, false, factor);
        if constraint.is_some()
            && let Some((w1, w2)) = surface.inner_ends
        {
            // A first or last piece that turns back towards its end point: the wrong way round.
            let r1p1 = normalize(&sub(&p1, &r1));
            let r1w1 = normalize(&sub(&w1, &r1));
            let r2p2 = normalize(&sub(&p2, &r2));
            let r2w2 = normalize(&sub(&w2, &r2));
            if dot(&r1p1, &r1w1) > 0.0 || dot(&r2p2, &r2w2) > 0.0 {
                surface = self.surface_path(&r1, &r2, &vs, vs4, true, factor);
            }
        }
        let to_metres = |r: &A3| Vector3::new(r[0] / factor, r[1] / factor, r[2] / factor);
        WrapOutcome::Mandatory(Wrapped {
            t1: to_metres(&r1),
            t2: to_metres(&r2),
            surface_length: surface.length / factor,
        })
    }

    /// The fan's sum of unit vectors from the chord points `r1 + (i / 300) r1r2` (`i` in
    /// `1..299`) to their closest surface points, each solve writing into `scratch` as OpenSim's
    /// `findClosestPoint` does (an unconverged solve leaves it as it was). The samples' Newton
    /// iterations run `L` at a time in lockstep (each with OpenSim's arithmetic, unchanged: the
    /// chains are independent, so the processor overlaps them; the iteration is bound by the
    /// latency of each step, not by arithmetic), and the unit vectors are added in sample order:
    /// the same sum, bit for bit, for any `L` (test `fan_lanes_do_not_change_a_bit`).
    fn fan_sum<const L: usize>(&mut self, r1: &A3, r1r2: &A3, scratch: &mut A3) -> A3 {
        let [a, b, c] = self.a;
        let (a2, b2, c2) = (a * a, b * b, c * c);
        let mut sum = [0.0; 3];
        let mut i = 1;
        while i < FAN_SAMPLES - 1 {
            let lanes = L.min(FAN_SAMPLES - 1 - i);
            let mut sv = [[0.0; 3]; L];
            // Per lane: the converged point, or `None` (unconverged: `t_last`, the last iterate).
            let mut found: [Option<A3>; L] = [None; L];
            let mut t_last = [f64::NAN; L];
            let mut t = [0.0; L];
            let (mut a2u2, mut b2v2, mut c2w2) = ([0.0; L], [0.0; L], [0.0; L]);
            let mut done = [true; L];
            for l in 0..lanes {
                sv[l] = along(r1, (i + l) as f64 / FAN_SAMPLES as f64, r1r2);
                let [u, v, w] = sv[l];
                if sv[l].iter().any(|&x| near_zero(x)) {
                    // A coordinate plane's 2-D solve (always converges): the scalar path.
                    let mut out = [f64::NAN; 3];
                    self.closest_point(&sv[l], None, &mut out);
                    found[l] = Some(out);
                    continue;
                }
                (a2u2[l], b2v2[l], c2w2[l]) = (a2 * (u * u), b2 * (v * v), c2 * (w * w));
                t[l] = self.newton_start(&sv[l]);
                done[l] = false;
            }
            let point = |x: &A3, t: f64| [a2 * x[0] / (t + a2), b2 * x[1] / (t + b2), c2 * x[2] / (t + c2)];
            // Every lane's f and f' and their quotient are computed in straight loops over the
            // lanes (the compiler keeps them in SIMD registers: the division, which bounds this
            // iteration, then runs two lanes per instruction); a lane that is done keeps its `t`
            // and its numbers are not used.
            let (mut f, mut step) = ([0.0; L], [0.0; L]);
            for _ in 0..64 {
                if done.iter().all(|&d| d) {
                    break;
                }
                let mut fp = [1.0; L];
                for l in 0..L {
                    let tl = t[l];
                    let (p, q, r) = (tl + a2, tl + b2, tl + c2);
                    let (p2, q2, r2) = (p * p, q * q, r * r);
                    f[l] = p2 * q2 * r2 - a2u2[l] * q2 * r2 - b2v2[l] * p2 * r2 - c2w2[l] * p2 * q2;
                    let (pq, pr, qr) = (p * q, p * r, q * r);
                    let pqr = p * q * r;
                    fp[l] = 2.0
                        * (pqr * (qr + pr + pq)
                            - a2u2[l] * qr * (q + r)
                            - b2v2[l] * pr * (p + r)
                            - c2w2[l] * pq * (p + q));
                }
                for l in 0..L {
                    step[l] = f[l] / fp[l];
                }
                for l in 0..L {
                    if done[l] {
                        continue;
                    }
                    if f[l].abs() < 1e-9 {
                        found[l] = Some(point(&sv[l], t[l]));
                        done[l] = true;
                    } else {
                        t_last[l] = t[l];
                        t[l] -= step[l];
                    }
                }
            }
            for l in 0..lanes {
                match found[l] {
                    Some(out) => *scratch = out,
                    None => {
                        self.unconverged += 1;
                        if scratch.iter().any(|x| x.is_nan()) {
                            *scratch = point(&sv[l], t_last[l]);
                        }
                    }
                }
                let v = normalize(&sub(scratch, &sv[l]));
                for j in 0..3 {
                    sum[j] += v[j];
                }
            }
            i += lanes;
        }
        sum
    }

    /// Where OpenSim's closest-point Newton iteration starts for `x`: `t = 0` inside the
    /// ellipsoid, `max(a) |x|` outside.
    fn newton_start(&self, x: &A3) -> f64 {
        let [a, b, c] = self.a;
        let [u, v, w] = *x;
        if (u / a) * (u / a) + (v / b) * (v / b) + (w / c) * (w / c) < 1.0 {
            0.0
        } else {
            let mut max = a;
            if b > max {
                max = b;
            }
            if c > max {
                max = c;
            }
            max * (u * u + v * v + w * w).sqrt()
        }
    }

    /// OpenSim's `findClosestPoint` (Eberly's Newton iteration on the scaled semi-axes): writes
    /// the surface point closest to `x` into `out`, leaving `out` unchanged if the iteration does
    /// not converge. `special`: solve in the coordinate plane across that axis; `None` detects a
    /// coordinate within 2e-13 of 0 (the narrowest such cross-section).
    fn closest_point(&mut self, x: &A3, special: Option<usize>, out: &mut A3) {
        let [a, b, c] = self.a;
        let [u, v, w] = *x;
        let mut axis = special;
        if axis.is_none() {
            let mut min_sum = f64::INFINITY;
            for i in 0..3 {
                if near_zero(x[i]) {
                    let mut sum = 0.0;
                    for j in 0..3 {
                        if j != i {
                            sum += self.dims[j];
                        }
                    }
                    if min_sum > sum {
                        axis = Some(i);
                        min_sum = sum;
                    }
                }
            }
        }
        match axis {
            Some(0) => {
                let (y, z) = closest_on_ellipse(b, c, v, w);
                *out = [u, y, z];
                return;
            }
            Some(1) => {
                let (z, x) = closest_on_ellipse(c, a, w, u);
                *out = [x, v, z];
                return;
            }
            Some(2) => {
                let (x, y) = closest_on_ellipse(a, b, u, v);
                *out = [x, y, w];
                return;
            }
            _ => {}
        }
        let (a2, b2, c2) = (a * a, b * b, c * c);
        let (a2u2, b2v2, c2w2) = (a2 * (u * u), b2 * (v * v), c2 * (w * w));
        let mut t = self.newton_start(x);
        // The point `[a² u / p, b² v / q, c² w / r]` is formed only where it is used (at the
        // root, or from the last iterate), not at every step as OpenSim does: the same numbers,
        // three divisions fewer per step (the fan runs ~1,800 steps per wrap).
        let point = |t: f64| [a2 * u / (t + a2), b2 * v / (t + b2), c2 * w / (t + c2)];
        let mut t_last = f64::NAN;
        for _ in 0..64 {
            let (p, q, r) = (t + a2, t + b2, t + c2);
            let (p2, q2, r2) = (p * p, q * q, r * r);
            let f = p2 * q2 * r2 - a2u2 * q2 * r2 - b2v2 * p2 * r2 - c2w2 * p2 * q2;
            t_last = t;
            if f.abs() < 1e-9 {
                *out = point(t);
                return;
            }
            let (pq, pr, qr) = (p * q, p * r, q * r);
            let pqr = p * q * r;
            let fp = 2.0 * (pqr * (qr + pr + pq) - a2u2 * qr * (q + r) - b2v2 * pr * (p + r) - c2w2 * pq * (p + q));
            t -= f / fp;
        }
        let last = point(t_last);
        self.unconverged += 1;
        // OpenSim leaves `out` untouched; where that would be the previous wrap's c1 (still
        // NaN here), take the last iterate.
        if out.iter().any(|x| x.is_nan()) {
            *out = last;
        }
    }

    /// OpenSim's `calcTangentPoint`: moves `r` (from c1) until it lies in the plane
    /// `vs · r + vs4 = 0`, on the surface, and its tangent plane contains `p`; `pe` is `p`'s
    /// `Σ (p_i / a_i)² − 1` (an end on the surface is its own tangent point).
    fn tangent_point(&self, pe: f64, r: &mut A3, p: &A3, vs: &A3, vs4: f64) {
        if pe.abs() < ON_SURFACE {
            *r = *p;
            return;
        }
        let a = self.a;
        let a2 = a.map(sqr);
        // The residuals: in the plane, on the surface, the tangent plane n · x + d through r
        // (d is a free unknown) and through p.
        let residuals = |r: &A3, d: f64| -> [f64; 4] {
            let n: A3 = std::array::from_fn(|i| 2.0 * r[i] / a2[i]);
            let mut on = -1.0;
            for i in 0..3 {
                on += sqr(r[i] / a[i]);
            }
            [dot(vs, r) + vs4, on, dot(&n, r) + d, dot(&n, p) + d]
        };
        let sum_sq = |e: &[f64; 4]| sqr(e[0]) + sqr(e[1]) + sqr(e[2]) + sqr(e[3]);
        let n: A3 = std::array::from_fn(|i| 2.0 * r[i] / a2[i]);
        let mut d = -dot(&n, r);
        let mut ee = residuals(r, d);
        let mut ssqo = sum_sq(&ee);
        let mut ssq = ssqo;
        let mut alpha = 0.01;
        let pm = normalize(p);
        let mut nit = 0;
        while ssq > TINY && nit < 50 {
            nit += 1;
            // The Jacobian, row k = unknown (r_x, r_y, r_z, d), column j = residual.
            let mut jac = [[0.0; 4]; 4];
            for i in 0..3 {
                jac[i] = [vs[i], 2.0 * r[i] / a2[i], 2.0 * (2.0 * r[i]) / a2[i], 2.0 * p[i] / a2[i]];
            }
            jac[3] = [0.0, 0.0, 1.0, 1.0];
            let pcos = dot(&normalize(&sub(p, r)), &pm);
            let damp = if pcos > 0.1 { 1.0 - pcos.powf(100.0) } else { 1.0 };
            let mut g = [0.0; 4];
            for i in 0..4 {
                for j in 0..4 {
                    g[i] -= jac[i][j] * ee[j];
                }
            }
            let mut jjt = [[0.0; 4]; 4];
            for i in 0..4 {
                for j in 0..4 {
                    for k in 0..4 {
                        jjt[i][j] += jac[i][k] * jac[j][k];
                    }
                }
            }
            let diag = [jjt[0][0], jjt[1][1], jjt[2][2], jjt[3][3]];
            let mut step = [0.0; 4];
            // Raise the damping until a step (accumulated, as OpenSim does) lowers the residual.
            let mut nit2 = 0;
            while ssq >= ssqo && nit2 < 1000 {
                for i in 0..4 {
                    jjt[i][i] = diag[i] * (1.0 + alpha);
                }
                let inv = invert4(&jjt);
                for i in 0..4 {
                    step[i] = 0.0;
                    for j in 0..4 {
                        step[i] += damp * inv[i][j] * g[j] / 16.0;
                    }
                }
                for i in 0..3 {
                    r[i] += step[i];
                }
                d += step[3];
                ee = residuals(r, d);
                ssqo = ssq;
                ssq = sum_sq(&ee);
                alpha *= 4.0;
                nit2 += 1;
            }
            alpha /= 8.0;
            // Then double the step while the residual keeps falling, and take back the last.
            let mut fakt = 0.5;
            nit2 = 0;
            while ssq <= ssqo && nit2 < 1000 {
                fakt *= 2.0;
                for i in 0..3 {
                    r[i] += step[i] * fakt;
                }
                d += step[3] * fakt;
                ee = residuals(r, d);
                ssqo = ssq;
                ssq = sum_sq(&ee);
                nit2 += 1;
            }
            for i in 0..3 {
                r[i] -= step[i] * fakt;
            }
            d -= step[3] * fakt;
            ee = residuals(r, d);
            ssq = sum_sq(&ee);
            ssqo = ssq;
        }
    }

    /// OpenSim's `CalcDistanceOnEllipsoid`: the polyline over the surface from `r1` to `r2` in
    /// the wrapping plane (scaled frame).
    fn surface_path(&self, r1: &A3, r2: &A3, vs: &A3, vs4: f64, far_side: bool, factor: f64) -> Surface {
        let a = self.a;
        let len = norm(&sub(r1, r2)) / factor;
        if len < SEGMENT_LENGTH {
            return Surface { length: len * factor, inner_ends: None };
        }
        // (`as` saturates; a NaN length gives 0 pieces, OpenSim's early return)
        let segments = ((len / SEGMENT_LENGTH) as usize).min(MAX_SEGMENTS);
        if segments == 0 {
            return Surface { length: len, inner_ends: None };
        }
        // The centre: where the plane meets the coordinate axis nearest its normal.
        let mut imax = 0;
        for i in 1..3 {
            if vs[i].abs() > vs[imax].abs() {
                imax = i;
            }
        }
        let mut a0 = [0.0; 3];
        a0[imax] = -vs4 / vs[imax];
        let ar1 = normalize(&sub(r1, &a0));
        let ar2 = normalize(&sub(r2, &a0));
        let phi0 = dot(&ar1, &ar2).clamp(-1.0, 1.0).acos();
        let dphi = if far_side { -(2.0 * PI - phi0) / segments as f64 } else { phi0 / segments as f64 };
        let vsz = normalize(&cross(&ar1, &ar2));
        let vsy = cross(&vsz, &ar1);
        let f2: A3 = std::array::from_fn(|j| a0[j] / a[j]);
        let mut length = 0.0;
        let mut prev = *r1;
        let mut first = None;
        for i in 0..segments - 1 {
            let phi = (i + 1) as f64 * dphi;
            let (sin, cos) = phi.sin_cos();
            let ray: A3 = std::array::from_fn(|j| ar1[j] * cos + vsy[j] * sin);
            let f1: A3 = std::array::from_fn(|j| ray[j] / a[j]);
            let aa = dot(&f1, &f1);
            let bb = 2.0 * dot(&f1, &f2);
            let cc = dot(&f2, &f2) - 1.0;
            let mu3 = (-bb + (sqr(bb) - 4.0 * aa * cc).sqrt()) / (2.0 * aa);
            let point = along(&a0, mu3, &ray);
            length += norm(&sub(&point, &prev));
            first.get_or_insert(point);
            prev = point;
        }
        length += norm(&sub(r2, &prev));
        Surface { length, inner_ends: first.map(|w1| (w1, prev)) }
    }
}

/// The surface polyline: its length (scaled frame) and its second and second-to-last points
/// (`None` without interior points).
struct Surface {
    length: f64,
    inner_ends: Option<(A3, A3)>,
}

/// OpenSim's `closestPointToEllipse` (Eberly): the point of `(x/a)² + (y/b)² = 1` closest to
/// `(u, v)`, with its special cases for points within 2e-13 of an axis.
fn closest_on_ellipse(a: f64, b: f64, u: f64, v: f64) -> (f64, f64) {
    let (a2, b2) = (a * a, b * b);
    let (a2u2, b2v2) = (a2 * (u * u), b2 * (v * v));
    let (near_x, near_y) = (near_zero(u), near_zero(v));
    if near_x && near_y {
        return if a < b { (if u < 0.0 { -a } else { a }, v) } else { (u, if v < 0.0 { -b } else { b }) };
    }
    if near_x {
        if a >= b || v.abs() >= b - a2 / b {
            return (u, if v >= 0.0 { b } else { -b });
        }
        let y = b2 * v / (b2 - a2);
        let ydb = y / b;
        return (a * (1.0 - ydb * ydb).abs().sqrt(), y);
    }
    if near_y {
        if b >= a || u.abs() >= a - b2 / a {
            return (if u >= 0.0 { a } else { -a }, v);
        }
        let x = a2 * u / (a2 - b2);
        let xda = x / a;
        return (x, b * (1.0 - xda * xda).abs().sqrt());
    }
    let mut t = if (u / a) * (u / a) + (v / b) * (v / b) < 1.0 {
        0.0
    } else {
        let max = if b > a { b } else { a };
        max * (u * u + v * v).sqrt()
    };
    let (mut p, mut q) = (t + a2, t + b2);
    for _ in 0..64 {
        p = t + a2;
        let p2 = p * p;
        q = t + b2;
        let q2 = q * q;
        let f = p2 * q2 - a2u2 * q2 - b2v2 * p2;
        if f.abs() < 1e-9 {
            break;
        }
        let fp = 2.0 * (p * q * (p + q) - a2u2 * q - b2v2 * p);
        t -= f / fp;
    }
    (a2 * u / p, b2 * v / q)
}

/// OpenSim's `Mtx::Invert` for a 4×4 matrix: Gauss–Jordan without pivoting except on (near)
/// zero pivots (`|x| < 1e-14`). A singular matrix leaves the partly reduced result, as OpenSim
/// does (it ignores the error code).
fn invert4(m: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut m = *m;
    let mut inv = [[0.0; 4]; 4];
    for r in 0..4 {
        inv[r][r] = 1.0;
    }
    // OpenSim swaps the rows of m by pointer and those of the inverse by value.
    let mut row = [0, 1, 2, 3];
    for r in 0..3 {
        if is_zero(m[row[r]][r]) {
            let Some(i) = (r + 1..4).find(|&i| !is_zero(m[row[i]][r])) else {
                return inv;
            };
            row.swap(r, i);
            inv.swap(r, i);
        }
        for i in r + 1..4 {
            if is_zero(m[row[i]][r]) {
                continue;
            }
            let d = m[row[i]][r] / m[row[r]][r];
            m[row[i]][r] = 0.0;
            for j in r + 1..4 {
                m[row[i]][j] -= m[row[r]][j] * d;
            }
            for j in 0..4 {
                inv[i][j] -= inv[r][j] * d;
            }
        }
    }
    if is_zero(m[row[3]][3]) {
        return inv;
    }
    let d = 1.0 / m[row[3]][3];
    m[row[3]][3] = 1.0;
    for j in 0..4 {
        inv[3][j] *= d;
    }
    let mut r = 3;
    while r > 0 {
        for i in (0..r).rev() {
            if is_zero(m[row[i]][r]) {
                continue;
            }
            let d = m[row[i]][r];
            m[row[i]][r] = 0.0;
            for j in 0..4 {
                inv[i][j] -= inv[r][j] * d;
            }
        }
        r -= 1;
        let d = 1.0 / m[row[r]][r];
        m[row[r]][r] = 1.0;
        for j in 0..4 {
            inv[r][j] *= d;
        }
    }
    inv
}

#[cfg(test)]
mod tests {
    use super::*;

    type V3 = Vector3<f64>;

    fn v(x: f64, y: f64, z: f64) -> V3 {
        V3::new(x, y, z)
    }

    struct GoldenRow {
        case: String,
        radii: [f64; 3],
        quadrant: Quadrant,
        method: EllipsoidMethod,
        p: V3,
        s: V3,
        length: f64,
        wrapped: Option<(f64, V3, V3)>,
    }

    fn golden_rows() -> Vec<GoldenRow> {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/golden/golden_wrap_ellipsoid.csv");
        let text =
            std::fs::read_to_string(path).expect("golden_wrap_ellipsoid.csv (tools/golden/gen_ellipsoid_golden.py)");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("column {name}"));
        let f = |fields: &[&str], name: &str| -> f64 { fields[col(name)].parse().unwrap_or_else(|_| panic!("{name}")) };
        let v3 = |fields: &[&str], a: &str, b: &str, c: &str| V3::new(f(fields, a), f(fields, b), f(fields, c));
        lines
            .map(|line| {
                let fields: Vec<&str> = line.split(',').collect();
                let wrapped = (fields[col("wrapped")] == "1").then(|| {
                    (f(&fields, "surface_length"), v3(&fields, "t1x", "t1y", "t1z"), v3(&fields, "t2x", "t2y", "t2z"))
                });
                GoldenRow {
                    case: fields[col("case")].to_string(),
                    radii: [f(&fields, "rx"), f(&fields, "ry"), f(&fields, "rz")],
                    quadrant: fields[col("quadrant")].parse().expect("quadrant"),
                    method: fields[col("method")].parse().expect("method"),
                    p: v3(&fields, "px", "py", "pz"),
                    s: v3(&fields, "sx", "sy", "sz"),
                    length: f(&fields, "path_length"),
                    wrapped,
                }
            })
            .collect()
    }

    /// `Σ (t_i / r_i)² − 1`.
    fn surface_residual(radii: &[f64; 3], t: &V3) -> f64 {
        (0..3).map(|i| (t[i] / radii[i]).powi(2)).sum::<f64>() - 1.0
    }

    #[test]
    fn matches_opensim_4_6() {
        let rows = golden_rows();
        assert!(rows.len() >= 200, "{} rows", rows.len());
        let (mut worst_length, mut worst_point, mut worst_surface, mut worst_on) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
        let mut worst_row = 0;
        let (mut wrapped, mut inside, mut unconverged) = (0, 0, 0);
        for (i, row) in rows.iter().enumerate() {
            let outcome = wrap_counting(row.radii, row.quadrant, row.method, &row.p, &row.s, &mut unconverged);
            assert_eq!(outcome, wrap_ellipsoid(row.radii, row.quadrant, row.method, &row.p, &row.s));
            let ours = outcome.segment_length(&row.p, &row.s);
            let err = (ours - row.length).abs();
            if err > worst_length {
                worst_length = err;
                worst_row = i;
            }
            match (outcome.wrapped(), &row.wrapped) {
                (Some(w), Some((surface, t1, t2))) => {
                    assert!(matches!(outcome, WrapOutcome::Mandatory(_)));
                    wrapped += 1;
                    worst_point = worst_point.max((w.t1 - t1).amax()).max((w.t2 - t2).amax());
                    worst_surface = worst_surface.max((w.surface_length - surface).abs());
                    for t in [w.t1, w.t2] {
                        worst_on = worst_on.max(surface_residual(&row.radii, &t).abs());
                    }
                }
                (None, None) => inside += usize::from(outcome == WrapOutcome::InsideRadius),
                _ => panic!(
                    "row {i} ({}): decision {outcome:?} vs OpenSim wrapped = {}",
                    row.case,
                    row.wrapped.is_some()
                ),
            }
        }
        println!(
            "golden_wrap_ellipsoid: {} rows, {wrapped} wrapped, {inside} inside; worst length {worst_length:.2e} m \
             (row {worst_row}, {}), tangent point {worst_point:.2e} m, surface {worst_surface:.2e} m; tangent points \
             on the surface to |Σ(t/r)² − 1| <= {worst_on:.2e}; {unconverged} unconverged closest-point solves",
            rows.len(),
            rows[worst_row].case
        );
        assert!(worst_length < 1e-9, "row {worst_row} ({}): length error {worst_length:e}", rows[worst_row].case);
        assert!(worst_point < 1e-9 && worst_surface < 1e-9);
        // OpenSim stops its tangent-point iteration at a squared residual of 1e-8.
        assert!(worst_on <= 1e-4, "{worst_on:e}");
        assert_eq!(unconverged, 0);
        assert!(inside > 0 && wrapped > 100);
    }

    #[test]
    fn method_parses_opensim_spellings() {
        for (text, m) in [
            ("hybrid", EllipsoidMethod::Hybrid),
            ("HYBRID", EllipsoidMethod::Hybrid),
            ("Unassigned", EllipsoidMethod::Hybrid),
            (" Midpoint ", EllipsoidMethod::Midpoint),
            ("MIDPOINT", EllipsoidMethod::Midpoint),
            ("axial", EllipsoidMethod::Axial),
            ("Axial", EllipsoidMethod::Axial),
        ] {
            assert_eq!(text.parse::<EllipsoidMethod>(), Ok(m), "{text}");
        }
        for bad in ["", "hYbrid", "mid", "all"] {
            let err = bad.parse::<EllipsoidMethod>().expect_err(bad);
            assert_eq!(err.text, bad);
            assert!(err.to_string().contains("invalid wrap method"));
        }
        for m in [EllipsoidMethod::Hybrid, EllipsoidMethod::Midpoint, EllipsoidMethod::Axial] {
            assert_eq!(m.to_string().parse::<EllipsoidMethod>(), Ok(m));
        }
    }

    const R: [f64; 3] = [0.035, 0.02, 0.02];

    #[test]
    fn simple_decisions_and_bad_input() {
        let all = Quadrant::All;
        let hybrid = EllipsoidMethod::Hybrid;
        let w = |p: V3, s: V3| wrap_ellipsoid(R, all, hybrid, &p, &s);
        assert_eq!(w(v(0.01, 0.0, 0.0), v(0.1, 0.05, 0.0)), WrapOutcome::InsideRadius);
        assert_eq!(w(v(-0.1, 0.03, 0.0), v(0.1, 0.03, 0.0)), WrapOutcome::NoWrap);
        // stops short of the ellipsoid
        assert_eq!(w(v(-0.2, 0.01, 0.0), v(-0.1, 0.01, 0.0)), WrapOutcome::NoWrap);
        assert!(matches!(w(v(-0.1, 0.01, 0.003), v(0.1, 0.012, -0.002)), WrapOutcome::Mandatory(_)));
        // p = s, NaN, infinities, bad radii: no wrap, no panic
        assert_eq!(w(v(0.1, 0.1, 0.1), v(0.1, 0.1, 0.1)), WrapOutcome::NoWrap);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(w(v(bad, 0.0, 0.0), v(0.1, 0.0, 0.0)), WrapOutcome::NoWrap);
            assert_eq!(w(v(-0.1, 0.01, 0.0), v(0.1, bad, 0.0)), WrapOutcome::NoWrap);
        }
        for radii in [[0.0, 0.02, 0.02], [-0.03, 0.02, 0.02], [f64::NAN, 0.02, 0.02], [f64::INFINITY, 0.02, 0.02]] {
            for m in [EllipsoidMethod::Hybrid, EllipsoidMethod::Midpoint, EllipsoidMethod::Axial] {
                assert_eq!(wrap_ellipsoid(radii, all, m, &v(-0.1, 0.01, 0.0), &v(0.1, 0.01, 0.0)), WrapOutcome::NoWrap);
            }
        }
        // an invalid quadrant axis constrains nothing
        let (p, s) = (v(-0.1, 0.01, 0.0), v(0.1, 0.01, 0.0));
        assert_eq!(wrap_ellipsoid(R, Quadrant::Positive(7), hybrid, &p, &s), w(p, s));
    }

    /// Segments through the centre and along the axes (degenerate planes) never panic and give
    /// either no wrap or finite numbers.
    #[test]
    fn degenerate_segments_do_not_panic() {
        let cases = [
            (v(-0.1, 0.0, 0.0), v(0.1, 0.0, 0.0)),
            (v(0.0, -0.1, 0.0), v(0.0, 0.1, 0.0)),
            (v(0.0, 0.0, -0.1), v(0.0, 0.0, 0.1)),
            (v(-0.1, 0.0, 0.0), v(0.1, 1e-14, 0.0)),
            (v(-0.1, 0.001, 0.0), v(0.1, 0.001, 0.0)),
            (v(0.035, -0.1, 0.0), v(0.035, 0.1, 0.0)),
        ];
        for q in ["all", "+x", "-y", "z"] {
            for m in [EllipsoidMethod::Hybrid, EllipsoidMethod::Midpoint, EllipsoidMethod::Axial] {
                for (p, s) in cases {
                    let out = wrap_ellipsoid(R, q.parse().expect("quadrant"), m, &p, &s);
                    if let Some(w) = out.wrapped() {
                        assert!(w.path_length(&p, &s).is_finite(), "{q} {m}: {out:?}");
                    }
                }
            }
        }
    }

    /// A xorshift generator of uniform numbers in `[lo, hi)` from `seed` (its output scrambled
    /// by `multiplier`), the same sequence on every machine.
    fn uniform_source(seed: u64, multiplier: u64) -> impl FnMut(f64, f64) -> f64 {
        let mut state = seed;
        move |lo, hi| {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            let x = (state.wrapping_mul(multiplier) >> 11) as f64 / (1u64 << 53) as f64;
            lo + (hi - lo) * x
        }
    }

    /// Random segments, all methods and quadrants: no panic, finite numbers, and a wrapped
    /// path is never shorter than the straight line (the surface path is a polyline).
    #[test]
    fn random_segments_are_finite_and_not_shorter() {
        let mut uniform = uniform_source(0x9e37_79b9_7f4a_7c15, 0x2545_f491_4f6c_dd1d);
        let mut wrapped = 0;
        for k in 0..3000 {
            let radii = [uniform(0.005, 0.05), uniform(0.005, 0.05), uniform(0.005, 0.05)];
            let q = ["all", "+x", "-x", "+y", "-y", "+z", "-z"][k % 7].parse().expect("quadrant");
            let m = [EllipsoidMethod::Hybrid, EllipsoidMethod::Midpoint, EllipsoidMethod::Axial][k % 3];
            let h = 0.15;
            let p = v(uniform(-h, h), uniform(-h, h), uniform(-h, h));
            let s = v(uniform(-h, h), uniform(-h, h), uniform(-h, h));
            let out = wrap_ellipsoid(radii, q, m, &p, &s);
            assert!(!matches!(out, WrapOutcome::Wrapped(_)));
            if let Some(w) = out.wrapped() {
                wrapped += 1;
                let length = w.path_length(&p, &s);
                assert!(length.is_finite() && w.surface_length >= 0.0, "{out:?}");
                assert!(length >= (s - p).norm() - 1e-15, "{q} {m}: {length} < {}", (s - p).norm());
            }
        }
        assert!(wrapped > 100, "{wrapped}");
    }

    /// The fan's lockstep solves against OpenSim's one-at-a-time loop (`closest_point` per
    /// sample): the same sum, bit for bit, on random chords of random ellipsoids, including
    /// chords through a coordinate plane (the 2-D special case) and unconverged solves.
    #[test]
    fn fan_lanes_do_not_change_a_bit() {
        let mut uniform = uniform_source(0x2545_f491_4f6c_dd1d, 0x9e37_79b9_7f4a_7c15);
        let mut unconverged = 0;
        for k in 0..500 {
            let dims = [uniform(0.3, 1.5), uniform(0.3, 1.5), uniform(0.3, 1.5)];
            let mut e = Ellipsoid { dims, a: dims, unconverged: 0 };
            let mut r1 = [uniform(-1.0, 1.0), uniform(-1.0, 1.0), uniform(-1.0, 1.0)];
            let mut r2 = [uniform(-1.0, 1.0), uniform(-1.0, 1.0), uniform(-1.0, 1.0)];
            if k % 5 == 0 {
                // a chord in the plane z = 0: every sample takes the 2-D solve
                r1[2] = 0.0;
                r2[2] = 0.0;
            }
            if k % 7 == 1 {
                // far outside: |f| < 1e-9 is out of reach for f ~ t⁶, every solve unconverged
                r1 = r1.map(|x| x * 1e3);
                r2 = r2.map(|x| x * 1e3);
            }
            let r1r2 = sub(&r2, &r1);
            let start = [uniform(-1.0, 1.0), f64::NAN, 0.5];
            let mut reference = [0.0; 3];
            let mut scratch = start;
            for i in 1..FAN_SAMPLES - 1 {
                let sv = along(&r1, i as f64 / FAN_SAMPLES as f64, &r1r2);
                e.closest_point(&sv, None, &mut scratch);
                let v = normalize(&sub(&scratch, &sv));
                for j in 0..3 {
                    reference[j] += v[j];
                }
            }
            let expected_unconverged = e.unconverged;
            for lanes in [1, 3, 4] {
                e.unconverged = 0;
                let mut scratch = start;
                let sum = match lanes {
                    1 => e.fan_sum::<1>(&r1, &r1r2, &mut scratch),
                    3 => e.fan_sum::<3>(&r1, &r1r2, &mut scratch),
                    _ => e.fan_sum::<4>(&r1, &r1r2, &mut scratch),
                };
                assert_eq!(sum.map(f64::to_bits), reference.map(f64::to_bits), "chord {k}, {lanes} lanes");
                assert_eq!(e.unconverged, expected_unconverged);
            }
            unconverged += expected_unconverged;
        }
        assert!(unconverged > 1000, "{unconverged}");
    }

    /// With a quadrant the wrap passes the allowed side: the tangent points' coordinate has the
    /// allowed sign.
    #[test]
    fn quadrant_sends_the_wrap_round_the_allowed_side() {
        let (p, s) = (v(-0.1, -0.005, 0.002), v(0.1, -0.004, -0.001));
        for m in [EllipsoidMethod::Hybrid, EllipsoidMethod::Midpoint, EllipsoidMethod::Axial] {
            let WrapOutcome::Mandatory(free) = wrap_ellipsoid(R, Quadrant::All, m, &p, &s) else { panic!("{m}") };
            let WrapOutcome::Mandatory(up) = wrap_ellipsoid(R, Quadrant::Positive(1), m, &p, &s) else { panic!("{m}") };
            assert!(free.t1[1] < 0.0 && free.t2[1] < 0.0, "{m}: {free:?}");
            assert!(up.t1[1] > 0.0 && up.t2[1] > 0.0, "{m}: {up:?}");
            assert!(up.surface_length > free.surface_length);
            for t in [up.t1, up.t2, free.t1, free.t2] {
                assert!(surface_residual(&R, &t).abs() < 1e-4);
            }
        }
    }
}
