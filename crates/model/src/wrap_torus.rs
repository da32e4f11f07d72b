//! OpenSim 4.6's `WrapTorus`: the wrap of one straight path segment over a torus, reproducing
//! OpenSim's numbers, in the torus's own frame: centred on the origin, its ring (the tube's
//! centre line, radius `outer_radius`) in the plane z = 0, the tube's radius `inner_radius`, in
//! metres. On the 156 segments of `tests/golden/golden_wrap_torus.csv`
//! (tools/golden/gen_torus_golden.py: two tori, quadrants all, +x and -y, a path with two
//! `PathWrap`s, a posed torus; 67 wrapped) every decision agrees, 112 lengths are bit-identical,
//! the worst length is 1.4e-13 m off (a refined wrap), tangent points within 6.5e-14 m and
//! surface lengths within 3.5e-14 m (near-tangent segments, as for plain cylinders).
//!
//! # How OpenSim wraps a segment over a torus
//!
//! OpenSim does not wrap over the torus's surface. It finds the point `c` of the ring nearest
//! the segment's line, puts a cylinder there, tangent to the ring, of the tube's radius, and
//! lets `WrapCylinder` wrap the segment (crate::wrap's cylinder, with all its approximations):
//!
//! 1. **The ring point.** A one-parameter Levenberg–Marquardt search (OpenSim's MINPACK port
//!    `lmdif_C`) for the parameter `u` (metres along the line, from its start) at which the
//!    derivative of the squared distance to the ring vanishes, run twice: from `p` towards `s`
//!    and from `s` towards `p`, both starting at `u = 0`. Its residual is not quite that
//!    derivative: the ring term carries a factor 2 too many, so the search actually finds a
//!    stationary point of the squared distance to a circle of radius `2 · outer_radius`
//!    (reproduced). Its settings are loose: relative tolerances 1e-4 on the sum of squares and
//!    on the step, a fixed forward-difference step of 1e-5 m for the derivative, an initial step
//!    bound of 0.2 m, at most 500 evaluations; OpenSim's copy also differs from MINPACK in
//!    that step (MINPACK scales it with `u`) and in resetting a first step bound below 1e-4 to
//!    0.2 (all reproduced: the search is ported operation by operation, specialised to one
//!    unknown). Of the two line points found, the one nearer the (true) ring is kept, as
//!    `sqrt(x² + y² + z² + R² − 2 R ρ)`; with a quadrant, the one on the allowed side of
//!    that coordinate (both: the nearer; neither: no wrap, the only [`WrapOutcome::NoWrap`]).
//!    `c` is that line point's direction from the axis, scaled to the ring: `(x, y) · R / ρ`.
//! 2. **The cylinder.** Its frame: x from `c` towards the torus's axis (`−c / |c|`), y along
//!    the torus's `−z`, z = x × y (tangent to the ring), origin at `c`; OpenSim builds the
//!    rotation from these rows through SimTK's `Rotation(Mat33)`, which re-orthonormalises it by
//!    a round trip through a quaternion (reproduced: it changes the last bits). The cylinder has
//!    the tube's radius, length 10 000 m (so its ends never matter), and is constrained to its
//!    `+x` side, the side facing the torus's axis: the path runs through the hole, over the
//!    tube's inner side. (OpenSim sets the cylinder's quadrant property to `+x` but never
//!    finalises the cylinder, so the property is not read; the cylinder is `+x` only because an
//!    unfinalised wrap object's side defaults to axis 0, sign +1.)
//! 3. **The result.** The cylinder's tangent points are taken back to the torus's frame; its
//!    surface length is the torus's. The wrap is never *mandatory* (OpenSim's `WrapTorus`
//!    answers `wrapped` whatever the cylinder said), so among the segments of a `PathWrap`'s
//!    range the wrap that lengthens the path least is kept. When the cylinder does not wrap
//!    (no wrap, a point inside it) OpenSim still answers `wrapped`, with tangent points that are
//!    NaN (the cylinder starts from its `PathWrap`'s previous wrap times a scale factor that is
//!    NaN for cylinders): the path never keeps such a wrap, but it is not a "no wrap" for the
//!    reordering of the first two `PathWrap`s; that is [`WrapOutcome::Unplaced`]. So is a line
//!    through the torus's axis or a zero-length segment (OpenSim's ring point is NaN).
//!
//! The cylinder's tangent points are placed as for any cylinder: estimated in a path with one
//! `PathWrap`, refined in a path with two or more ([`CylinderTangents::for_path`]; the
//! `tangents` argument of [`wrap_torus`]).
//!
//! # Consequences worth knowing (all OpenSim's)
//!
//! - A segment through the hole that does not touch the tube does not wrap; one that passes
//!   through the tube wraps round its inner side.
//! - A segment entirely outside the ring (both ends beyond the tube, on the far side of the
//!   cylinder from the axis) still wraps, round the tube's *inner* side: the constrained
//!   cylinder wraps a segment with both ends on its forbidden side round the allowed one. Such
//!   detours can be long.
//! - A point inside the tube, or anywhere within `inner_radius` of the cylinder's infinite axis
//!   (the tangent line to the ring at `c`), leaves the segment straight.
//! - The ring point depends on the loose search, and the cylinder's axis on the ring point, so
//!   the length is only piecewise smooth in the end points, at the level of the search's
//!   tolerance.
//!
//! # Where this differs from OpenSim on purpose
//!
//! A segment whose line passes within rounding of the cylinder's axis (for instance a line in
//! the ring's plane, once posed) gets tangent-point heights that are rounding noise in OpenSim
//! (crate::wrap, cylinder); those are not reproduced (the golden data avoid them: OpenSim's own
//! surface length for one such line moves from 0.040 m to 0.006 m when the line is moved by
//! 3e-17 m).
//!
//! Radii that OpenSim would refuse (not finite, `inner_radius ≤ 0`, `outer_radius ≤
//! inner_radius`) or non-finite end points give [`WrapOutcome::NoWrap`]; a cylinder result with
//! a non-finite number gives [`WrapOutcome::Unplaced`] (OpenSim's path never keeps a NaN wrap).

use nalgebra::{Matrix3, Vector3};

use crate::wrap::{CylinderTangents, Quadrant, WrapOutcome, Wrapped, cylinder, dsign, unit_or_zero};

type V3 = Vector3<f64>;

/// The length OpenSim gives the cylinder it wraps over \[m\].
pub const CYLINDER_LENGTH: f64 = 10000.0;
/// The search's relative tolerance on the sum of squares (MINPACK's `ftol`).
const SEARCH_FTOL: f64 = 1e-4;
/// The search's relative tolerance on the step (MINPACK's `xtol`).
const SEARCH_XTOL: f64 = 1e-4;
/// The search's cap on residual evaluations (MINPACK's `maxfev`, not counting the derivative's).
const SEARCH_MAX_EVALUATIONS: u32 = 500;
/// The initial step bound's factor (MINPACK's `factor`).
const SEARCH_STEP_FACTOR: f64 = 0.2;
/// OpenSim's fixed forward-difference step for the residual's derivative \[m\].
const SEARCH_DERIVATIVE_STEP: f64 = 1e-5;
/// A first step bound at most this is replaced by [`SEARCH_STEP_FACTOR`] (OpenSim's change).
const SEARCH_SMALL_DELTA: f64 = 1e-4;
/// MINPACK's machine precision as OpenSim's copy defines it.
const MACHEP: f64 = 1.2e-16;
/// MINPACK's smallest positive magnitude as OpenSim's copy defines it.
const DWARF: f64 = 1.0e-38;

/// Wraps the segment `p → s` (in the torus's frame \[m\]) over the torus of tube radius
/// `inner_radius` and ring radius `outer_radius` as OpenSim 4.6's `WrapTorus` does (module
/// documentation): [`WrapOutcome::NoWrap`] (only when a quadrant rejects both candidate ring
/// points, or for invalid input), [`WrapOutcome::Wrapped`] (never mandatory) or
/// [`WrapOutcome::Unplaced`]. `tangents` places the cylinder's tangent points
/// ([`CylinderTangents::for_path`] gives OpenSim's). Allocates nothing; never panics.
pub fn wrap_torus(
    inner_radius: f64,
    outer_radius: f64,
    quadrant: Quadrant,
    p: &V3,
    s: &V3,
    tangents: CylinderTangents,
) -> WrapOutcome {
    let valid =
        inner_radius.is_finite() && outer_radius.is_finite() && inner_radius > 0.0 && outer_radius > inner_radius;
    if !valid || !p.iter().chain(s.iter()).all(|x| x.is_finite()) {
        return WrapOutcome::NoWrap;
    }
    let Some(ring) = closest_ring_point(outer_radius, p, s, quadrant.constraint()) else {
        return WrapOutcome::NoWrap;
    };
    if !ring.iter().all(|x| x.is_finite()) {
        return WrapOutcome::Unplaced;
    }
    let frame = CylinderFrame::at(&ring);
    let (p_cyl, s_cyl) = (frame.to_cylinder(p), frame.to_cylinder(s));
    match cylinder(inner_radius, CYLINDER_LENGTH, &p_cyl, &s_cyl, Some((0, 1.0)), tangents) {
        WrapOutcome::Wrapped(w) | WrapOutcome::Mandatory(w) => {
            let wrapped =
                Wrapped { t1: frame.to_torus(&w.t1), t2: frame.to_torus(&w.t2), surface_length: w.surface_length };
            let finite = wrapped.t1.iter().chain(wrapped.t2.iter()).all(|x| x.is_finite());
            if finite && wrapped.surface_length.is_finite() {
                WrapOutcome::Wrapped(wrapped)
            } else {
                WrapOutcome::Unplaced
            }
        }
        WrapOutcome::NoWrap | WrapOutcome::InsideRadius | WrapOutcome::Unplaced => WrapOutcome::Unplaced,
    }
}

/// OpenSim's `WrapTorus::findClosestPoint`: the ring point (z = 0) OpenSim takes as nearest the
/// line `p1 → p2`; `None` when a quadrant rejects both candidates. May be NaN (a line through
/// the axis, `p1 = p2`).
fn closest_ring_point(radius: f64, p1: &V3, p2: &V3, constraint: Option<(usize, f64)>) -> Option<V3> {
    // First pass from p1 towards p2, second from p2 towards p1.
    let a1 = line_point(radius, p1, p2);
    let a2 = line_point(radius, p2, p1);
    let distance = |a: &V3| {
        let (x, y, z) = (a[0], a[1], a[2]);
        (x * x + y * y + z * z + radius * radius - 2.0 * radius * (x * x + y * y).sqrt()).sqrt()
    };
    let (distance1, distance2) = (distance(&a1), distance(&a2));
    let first = match constraint {
        Some((axis, sign)) => {
            let (ok1, ok2) = (dsign(a1[axis]) == sign, dsign(a2[axis]) == sign);
            match (ok1, ok2) {
                (true, true) => distance1 < distance2,
                (true, false) => true,
                (false, true) => false,
                (false, false) => return None,
            }
        }
        None => distance1 < distance2,
    };
    let a = if first { a1 } else { a2 };
    let mag = (a[0] * a[0] + a[1] * a[1]).sqrt();
    Some(V3::new(a[0] * radius / mag, a[1] * radius / mag, 0.0))
}

/// One pass of the search: the point of the line from `from` towards `to` where OpenSim's
/// residual ([`circle_residual`]) vanishes, starting at `from`.
fn line_point(radius: f64, from: &V3, to: &V3) -> V3 {
    let u = lmdif_1(|u| circle_residual(radius, from, to, u), 0.0);
    let d = to - from;
    let mag = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let n = V3::new(d[0] / mag, d[1] / mag, d[2] / mag);
    V3::new(from[0] + u * n[0], from[1] + u * n[1], from[2] + u * n[2])
}

/// OpenSim's `WrapTorus::calcCircleResids` at `u` metres along the line from `p1` towards
/// `p2`: `d/du |x(u)|² − 4 r d/du ρ(u)` (the ring term twice the derivative of `−2 r ρ`; see
/// the module documentation), `ρ` the distance from the z axis.
fn circle_residual(r: f64, p1: &V3, p2: &V3, u: f64) -> f64 {
    let d = p2 - p1;
    let mag = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let (nx, ny, nz) = (d[0] / mag, d[1] / mag, d[2] / mag);
    let c2 = 2.0 * (p1[0] * nx + p1[1] * ny + p1[2] * nz);
    let c3 = p1[0] * nx + p1[1] * ny;
    let c4 = nx * nx + ny * ny;
    let c5 = p1[0] * p1[0] + p1[1] * p1[1];
    c2 + 2.0 * u - 2.0 * r * (2.0 * c4 * u + 2.0 * c3) / (u * u * c4 + 2.0 * c3 * u + c5).sqrt()
}

// ---------------------------------------------------------------------------------------------
// OpenSim's MINPACK `lmdif` (Common/Lmdif.cpp), for one residual of one unknown, as
// `findClosestPoint` calls it (mode 1, no printing, `gtol` 0). The arrays of length 1 are plain
// numbers; each operation is OpenSim's, in its order (a Euclidean norm of one number is its
// absolute value: `sqrt(x·x) = |x|` exactly in binary floating point).

/// MINPACK's `dmax1`: `a` unless `b` is larger (a NaN `b` wins, a NaN `a` loses).
fn dmax1(a: f64, b: f64) -> f64 {
    if a >= b { a } else { b }
}

/// MINPACK's `dmin1`.
fn dmin1(a: f64, b: f64) -> f64 {
    if a <= b { a } else { b }
}

/// Minimises `f(x)²` from `x0` as OpenSim's `lmdif_C` does with `findClosestPoint`'s settings;
/// returns the final `x`. Terminates: every inner iteration evaluates `f` once and counts it.
fn lmdif_1(f: impl Fn(f64) -> f64, x0: f64) -> f64 {
    let mut x = x0;
    let mut fvec = f(x);
    let mut nfev: u32 = 1;
    let mut fnorm = fvec.abs();
    let mut par = 0.0;
    let mut iter = 1;
    let (mut delta, mut xnorm, mut diag) = (0.0, 0.0, 0.0);
    loop {
        // The derivative, by OpenSim's fixed forward difference.
        let fjac = (f(x + SEARCH_DERIVATIVE_STEP) - fvec) / SEARCH_DERIVATIVE_STEP;
        // qrfac of the 1×1 "matrix": `r` (stored back in fjac) is minus the signed norm, the
        // Householder vector's first element is 2 (1 for a zero column is not formed).
        let acnorm = fjac.abs();
        let (householder, rdiag) = if acnorm == 0.0 {
            (fjac, -acnorm)
        } else {
            let ajnorm = if fjac < 0.0 { -acnorm } else { acnorm };
            (fjac / ajnorm + 1.0, -ajnorm)
        };
        if iter == 1 {
            diag = if acnorm == 0.0 { 1.0 } else { acnorm };
            xnorm = (diag * x).abs();
            delta = SEARCH_STEP_FACTOR * xnorm;
            if delta.abs() <= SEARCH_SMALL_DELTA {
                delta = SEARCH_STEP_FACTOR;
            }
        }
        // (Q transpose) f.
        let mut qtf = fvec;
        if householder != 0.0 {
            let sum = 0.0 + householder * qtf;
            let temp = -sum / householder;
            qtf += householder * temp;
        }
        let r = rdiag;
        // The scaled gradient's norm; gtol = 0 stops only at a zero gradient.
        let mut gnorm = 0.0;
        if fnorm != 0.0 && acnorm != 0.0 {
            let sum = 0.0 + r * (qtf / fnorm);
            gnorm = dmax1(gnorm, (sum / acnorm).abs());
        }
        if gnorm <= 0.0 {
            return x;
        }
        diag = dmax1(diag, acnorm);
        loop {
            let step = lmpar_1(r, diag, qtf, delta, &mut par);
            let p = -step;
            let trial = x + p;
            let pnorm = (diag * p).abs();
            if iter == 1 {
                delta = dmin1(delta, pnorm);
            }
            let ftrial = f(trial);
            nfev += 1;
            let fnorm1 = ftrial.abs();
            let mut actred = -1.0;
            if 0.1 * fnorm1 < fnorm {
                let temp = fnorm1 / fnorm;
                actred = 1.0 - temp * temp;
            }
            let wa3 = 0.0 + r * p;
            let temp1 = wa3.abs() / fnorm;
            let temp2 = (par.sqrt() * pnorm) / fnorm;
            let prered = temp1 * temp1 + (temp2 * temp2) / 0.5;
            let dirder = -(temp1 * temp1 + temp2 * temp2);
            let mut ratio = 0.0;
            if prered != 0.0 {
                ratio = actred / prered;
            }
            if ratio <= 0.25 {
                let mut temp = if actred >= 0.0 { 0.5 } else { 0.5 * dirder / (dirder + 0.5 * actred) };
                if 0.1 * fnorm1 >= fnorm || temp < 0.1 {
                    temp = 0.1;
                }
                delta = temp * dmin1(delta, pnorm / 0.1);
                par /= temp;
            } else if par == 0.0 || ratio >= 0.75 {
                delta = pnorm / 0.5;
                par *= 0.5;
            }
            if ratio >= 1e-4 {
                x = trial;
                xnorm = (diag * x).abs();
                fvec = ftrial;
                fnorm = fnorm1;
                iter += 1;
            }
            let reduced = actred.abs() <= SEARCH_FTOL && prered <= SEARCH_FTOL && 0.5 * ratio <= 1.0;
            if reduced || delta <= SEARCH_XTOL * xnorm {
                return x;
            }
            let stuck = actred.abs() <= MACHEP && prered <= MACHEP && 0.5 * ratio <= 1.0;
            if nfev >= SEARCH_MAX_EVALUATIONS || stuck || delta <= MACHEP * xnorm || gnorm <= MACHEP {
                return x;
            }
            if ratio >= 1e-4 {
                break;
            }
        }
    }
}

/// MINPACK's `lmpar` for one unknown: the Levenberg–Marquardt step for `r·x = qtb` within the
/// bound `delta` on `|diag·x|`, updating `par`; returns the step (`x`).
fn lmpar_1(r: f64, diag: f64, qtb: f64, delta: f64, par: &mut f64) -> f64 {
    let nonsingular = r != 0.0;
    let mut x = if nonsingular { qtb / r } else { 0.0 };
    let mut dxnorm = (diag * x).abs();
    let mut fp = dxnorm - delta;
    if fp <= 0.1 * delta {
        // The Gauss–Newton step is acceptable (OpenSim: no iteration, par = 0).
        *par = 0.0;
        return x;
    }
    let mut parl = 0.0;
    if nonsingular {
        let wa1 = (diag * ((diag * x) / dxnorm) - 0.0) / r;
        let temp = wa1.abs();
        parl = ((fp / delta) / temp) / temp;
    }
    let gnorm = ((0.0 + r * qtb) / diag).abs();
    let mut paru = gnorm / delta;
    if paru == 0.0 {
        paru = DWARF / dmin1(delta, 0.1);
    }
    *par = dmax1(*par, parl);
    *par = dmin1(*par, paru);
    if *par == 0.0 {
        *par = gnorm / dxnorm;
    }
    let mut iter = 0;
    loop {
        iter += 1;
        if *par == 0.0 {
            *par = dmax1(DWARF, 0.001 * paru);
        }
        let (solution, sdiag) = qrsolv_1(r, par.sqrt() * diag, qtb);
        x = solution;
        let wa2 = diag * x;
        dxnorm = wa2.abs();
        let previous = fp;
        fp = dxnorm - delta;
        if fp.abs() <= 0.1 * delta || (parl == 0.0 && fp <= previous && previous < 0.0) || iter == 10 {
            return x;
        }
        let wa1 = (diag * (wa2 / dxnorm)) / sdiag;
        let temp = wa1.abs();
        let parc = ((fp / delta) / temp) / temp;
        if fp > 0.0 {
            parl = dmax1(parl, *par);
        }
        if fp < 0.0 {
            paru = dmin1(paru, *par);
        }
        *par = dmax1(parl, *par + parc);
    }
}

/// MINPACK's `qrsolv` for one unknown: the least-squares solution of `r·x = qtb`, `d·x = 0`
/// (one Givens rotation) and the rotated diagonal `s`.
fn qrsolv_1(r: f64, d: f64, qtb: f64) -> (f64, f64) {
    let mut wa = qtb;
    let mut sdiag = r;
    if d != 0.0 {
        let (sin, cos) = if r.abs() < d.abs() {
            let cotan = r / d;
            let sin = 0.5 / (0.25 + 0.25 * cotan * cotan).sqrt();
            (sin, sin * cotan)
        } else {
            let tan = d / r;
            let cos = 0.5 / (0.25 + 0.25 * tan * tan).sqrt();
            (cos * tan, cos)
        };
        sdiag = cos * r + sin * d;
        wa = cos * wa + sin * 0.0;
    }
    let x = if sdiag == 0.0 { 0.0 } else { (wa - 0.0) / sdiag };
    (x, sdiag)
}

// ---------------------------------------------------------------------------------------------
// The cylinder's frame

/// OpenSim's `cylinderToTorus` transform: `x_cyl = R x_torus + P`.
struct CylinderFrame {
    rotation: Matrix3<f64>,
    origin: V3,
}

impl CylinderFrame {
    /// The frame OpenSim builds at the ring point `ring`.
    fn at(ring: &V3) -> Self {
        let toward_axis = -ring;
        let (x_axis, _) = unit_or_zero(&toward_axis);
        let y_axis = V3::new(0.0, 0.0, -1.0);
        let z_axis = x_axis.cross(&y_axis);
        let rotation =
            orthonormalised(&Matrix3::from_rows(&[x_axis.transpose(), y_axis.transpose(), z_axis.transpose()]));
        let origin = mat_vec(&rotation, &toward_axis);
        CylinderFrame { rotation, origin }
    }

    /// A point of the torus's frame in the cylinder's (SimTK's `shiftFrameStationToBase`).
    fn to_cylinder(&self, x: &V3) -> V3 {
        let v = mat_vec(&self.rotation, x);
        V3::new(self.origin[0] + v[0], self.origin[1] + v[1], self.origin[2] + v[2])
    }

    /// A point of the cylinder's frame in the torus's (SimTK's `shiftBaseStationToFrame`).
    fn to_torus(&self, x: &V3) -> V3 {
        let d = x - self.origin;
        let m = &self.rotation;
        V3::new(
            m[(0, 0)] * d[0] + m[(1, 0)] * d[1] + m[(2, 0)] * d[2],
            m[(0, 1)] * d[0] + m[(1, 1)] * d[1] + m[(2, 1)] * d[2],
            m[(0, 2)] * d[0] + m[(1, 2)] * d[1] + m[(2, 2)] * d[2],
        )
    }
}

/// `m · v`, each row's dot product summed left to right (SimTK's order).
fn mat_vec(m: &Matrix3<f64>, v: &V3) -> V3 {
    V3::new(
        m[(0, 0)] * v[0] + m[(0, 1)] * v[1] + m[(0, 2)] * v[2],
        m[(1, 0)] * v[0] + m[(1, 1)] * v[1] + m[(1, 2)] * v[2],
        m[(2, 0)] * v[0] + m[(2, 1)] * v[1] + m[(2, 2)] * v[2],
    )
}

/// SimTK's `Rotation(Mat33)`: the matrix to a quaternion (Spurrier's method, as SimTK writes it,
/// normalised and with a non-negative scalar part) and back.
fn orthonormalised(m: &Matrix3<f64>) -> Matrix3<f64> {
    let r = |i: usize, j: usize| m[(i, j)];
    let tr = r(0, 0) + r(1, 1) + r(2, 2);
    let q = if tr >= r(0, 0) && tr >= r(1, 1) && tr >= r(2, 2) {
        [1.0 + tr, r(2, 1) - r(1, 2), r(0, 2) - r(2, 0), r(1, 0) - r(0, 1)]
    } else if r(0, 0) >= r(1, 1) && r(0, 0) >= r(2, 2) {
        [r(2, 1) - r(1, 2), 1.0 - (tr - 2.0 * r(0, 0)), r(0, 1) + r(1, 0), r(0, 2) + r(2, 0)]
    } else if r(1, 1) >= r(2, 2) {
        [r(0, 2) - r(2, 0), r(0, 1) + r(1, 0), 1.0 - (tr - 2.0 * r(1, 1)), r(1, 2) + r(2, 1)]
    } else {
        [r(1, 0) - r(0, 1), r(0, 2) + r(2, 0), r(1, 2) + r(2, 1), 1.0 - (tr - 2.0 * r(2, 2))]
    };
    let mut scale = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if q[0] < 0.0 {
        scale = -scale;
    }
    let q = [q[0] / scale, q[1] / scale, q[2] / scale, q[3] / scale];
    let (q00, q11, q22, q33) = (q[0] * q[0], q[1] * q[1], q[2] * q[2], q[3] * q[3]);
    let (q01, q02, q03) = (q[0] * q[1], q[0] * q[2], q[0] * q[3]);
    let (q12, q13, q23) = (q[1] * q[2], q[1] * q[3], q[2] * q[3]);
    let (q00mq11, q22mq33) = (q00 - q11, q22 - q33);
    Matrix3::new(
        q00 + q11 - q22 - q33,
        2.0 * (q12 - q03),
        2.0 * (q13 + q02),
        2.0 * (q12 + q03),
        q00mq11 + q22mq33,
        2.0 * (q23 - q01),
        2.0 * (q13 - q02),
        2.0 * (q23 + q01),
        q00mq11 - q22mq33,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> V3 {
        V3::new(x, y, z)
    }

    struct GoldenRow {
        case: String,
        inner: f64,
        outer: f64,
        quadrant: Quadrant,
        path_wraps: usize,
        p: V3,
        s: V3,
        length: f64,
        wrapped: Option<(f64, V3, V3)>,
    }

    fn golden_rows() -> Vec<GoldenRow> {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/golden/golden_wrap_torus.csv");
        let text = std::fs::read_to_string(path).expect("golden_wrap_torus.csv (tools/golden/gen_torus_golden.py)");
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
                    inner: f(&fields, "inner_radius"),
                    outer: f(&fields, "outer_radius"),
                    quadrant: fields[col("quadrant")].parse().expect("quadrant"),
                    path_wraps: fields[col("path_wraps")].parse().expect("path_wraps"),
                    p: v3(&fields, "px", "py", "pz"),
                    s: v3(&fields, "sx", "sy", "sz"),
                    length: f(&fields, "path_length"),
                    wrapped,
                }
            })
            .collect()
    }

    /// Every decision agrees with OpenSim 4.6; lengths, surface lengths and tangent points
    /// agree to rounding.
    #[test]
    fn matches_opensim_4_6() {
        let rows = golden_rows();
        assert!(rows.len() >= 150, "{} rows", rows.len());
        let (mut worst_length, mut worst_point, mut worst_surface) = (0.0_f64, 0.0_f64, 0.0_f64);
        let mut worst_row = 0;
        let (mut wrapped, mut unplaced, mut refined_rows, mut exact) = (0, 0, 0, 0);
        for (i, row) in rows.iter().enumerate() {
            let tangents = CylinderTangents::for_path(row.path_wraps);
            refined_rows += usize::from(tangents == CylinderTangents::Refined);
            let outcome = wrap_torus(row.inner, row.outer, row.quadrant, &row.p, &row.s, tangents);
            assert!(!matches!(outcome, WrapOutcome::Mandatory(_) | WrapOutcome::InsideRadius), "row {i}: {outcome:?}");
            unplaced += usize::from(outcome == WrapOutcome::Unplaced);
            let ours = outcome.segment_length(&row.p, &row.s);
            let err = (ours - row.length).abs();
            exact += usize::from(err == 0.0);
            if err > worst_length {
                worst_length = err;
                worst_row = i;
            }
            match (outcome.wrapped(), &row.wrapped) {
                (Some(w), Some((surface, t1, t2))) => {
                    wrapped += 1;
                    worst_point = worst_point.max((w.t1 - t1).amax()).max((w.t2 - t2).amax());
                    worst_surface = worst_surface.max((w.surface_length - surface).abs());
                }
                (None, None) => {}
                _ => panic!(
                    "row {i} ({}): decision {outcome:?} vs OpenSim wrapped = {}",
                    row.case,
                    row.wrapped.is_some()
                ),
            }
        }
        println!(
            "golden_wrap_torus: {} rows, {wrapped} wrapped, {unplaced} unplaced, {refined_rows} in two-PathWrap paths, \
             {exact} lengths bit-identical; worst length {worst_length:.2e} m (row {worst_row}, {}), tangent point {worst_point:.2e} m, \
             surface {worst_surface:.2e} m",
            rows.len(),
            rows[worst_row].case
        );
        assert!(wrapped > 50 && unplaced > 50 && refined_rows > 0);
        // The worst rows are near-tangent segments (a surface path of 5e-7 m, where the cylinder's
        // `acos` of an argument near 1 magnifies rounding) and a refined wrap, as for plain
        // cylinders (crate::wrap).
        assert!(worst_length < 2e-13 && worst_point < 1e-13 && worst_surface < 1e-13);
    }

    #[test]
    fn degenerate_input_does_not_panic() {
        let (p, s) = (v(0.05, 0.0, 0.1), v(0.05, 0.0, -0.1));
        let all = Quadrant::All;
        let t = CylinderTangents::Estimate;
        for (inner, outer) in
            [(0.0, 0.06), (-0.02, 0.06), (0.02, 0.02), (0.02, 0.01), (f64::NAN, 0.06), (0.02, f64::INFINITY)]
        {
            assert_eq!(wrap_torus(inner, outer, all, &p, &s, t), WrapOutcome::NoWrap, "{inner} {outer}");
        }
        assert_eq!(wrap_torus(0.02, 0.06, all, &v(f64::NAN, 0.0, 0.0), &s, t), WrapOutcome::NoWrap);
        assert_eq!(wrap_torus(0.02, 0.06, all, &p, &v(0.0, f64::INFINITY, 0.0), t), WrapOutcome::NoWrap);
        for q in
            [Quadrant::All, Quadrant::Positive(0), Quadrant::Negative(1), Quadrant::Positive(2), Quadrant::Positive(9)]
        {
            for tangents in [CylinderTangents::Estimate, CylinderTangents::Refined, CylinderTangents::Exact] {
                // zero length, along the axis, through the centre in the ring's plane, huge
                for (a, b) in [
                    (p, p),
                    (v(0.0, 0.0, 0.1), v(0.0, 0.0, -0.1)),
                    (v(-0.1, 0.0, 0.0), v(0.1, 0.0, 0.0)),
                    (v(1e300, 0.0, 1.0), v(-1e300, 1.0, 0.0)),
                    (v(1e-300, 0.0, 1e-300), v(0.0, 1e-300, 0.0)),
                ] {
                    let outcome = wrap_torus(0.02, 0.06, q, &a, &b, tangents);
                    if let Some(w) = outcome.wrapped() {
                        assert!(w.path_length(&a, &b).is_finite(), "{q:?} {a:?} {b:?}: {w:?}");
                    }
                }
            }
        }
    }

    /// Random segments: the result is finite and never shorter than the straight line; the
    /// tangent points lie on the cylinder OpenSim places (distance `inner_radius` from a line
    /// tangent to the ring), on the tube's side facing the axis.
    #[test]
    fn random_segments_are_finite_and_not_shorter() {
        let mut state: u64 = 0x5eed_70f5;
        let mut rand = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (inner, outer) = (0.02, 0.06);
        let mut wrapped = 0;
        for k in 0..2000 {
            let p = v(0.15 * rand(), 0.15 * rand(), 0.15 * rand());
            let s = v(0.15 * rand(), 0.15 * rand(), 0.15 * rand());
            let q = [Quadrant::All, Quadrant::Positive(0), Quadrant::Negative(1)][k % 3];
            let tangents = [CylinderTangents::Estimate, CylinderTangents::Refined][k % 2];
            let outcome = wrap_torus(inner, outer, q, &p, &s, tangents);
            let length = outcome.segment_length(&p, &s);
            assert!(length.is_finite(), "{p:?} {s:?}: {outcome:?}");
            assert!(length >= (s - p).norm() - 1e-15, "{p:?} {s:?}: {length} < {}", (s - p).norm());
            if let Some(w) = outcome.wrapped() {
                wrapped += 1;
                assert!(w.surface_length >= 0.0);
                // Each tangent point is `inner` from the cylinder's axis, which lies in the ring's
                // plane: so it is at most `inner` from that plane.
                for t in [w.t1, w.t2] {
                    assert!(t[2].abs() <= inner + 1e-12, "{t:?}");
                }
            }
        }
        assert!(wrapped > 200, "{wrapped} wrapped");
    }

    /// A segment through the tube wraps round its side facing the axis; one through the hole
    /// clear of the tube does not; one beyond the ring wraps round the inner side too.
    #[test]
    fn sides() {
        let (inner, outer) = (0.02, 0.06);
        let t = CylinderTangents::Estimate;
        let WrapOutcome::Wrapped(w) =
            wrap_torus(inner, outer, Quadrant::All, &v(0.05, 0.0, 0.1), &v(0.05, 0.0, -0.1), t)
        else {
            panic!()
        };
        assert!(w.t1[0] < 0.05 && w.t2[0] < 0.05 && w.t1[0] >= outer - inner - 1e-15, "{w:?}");
        let clear = wrap_torus(inner, outer, Quadrant::All, &v(0.03, 0.0, 0.1), &v(0.03, 0.0, -0.1), t);
        assert_eq!(clear, WrapOutcome::Unplaced);
        let beyond = wrap_torus(inner, outer, Quadrant::All, &v(0.1, 0.0, 0.1), &v(0.1, 0.0, -0.1), t);
        let w = beyond.wrapped().expect("beyond the ring: OpenSim wraps round the inner side");
        assert!(w.t1[0] < outer && w.t2[0] < outer, "{w:?}");
        // Inside the tube: straight.
        let inside = wrap_torus(inner, outer, Quadrant::All, &v(0.065, 0.0, 0.005), &v(0.0, 0.0, -0.1), t);
        assert_eq!(inside, WrapOutcome::Unplaced);
    }

    #[test]
    fn orthonormalised_keeps_a_rotation() {
        let c = 0.6_f64;
        let x = v(-c, -0.8, 0.0);
        let y = v(0.0, 0.0, -1.0);
        let z = x.cross(&y);
        let m = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        let r = orthonormalised(&m);
        assert!((r - m).amax() < 1e-15, "{r} vs {m}");
    }
}
