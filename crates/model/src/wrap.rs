//! Wrap objects: the geometry of OpenSim 4.6's `WrapCylinder` and `WrapSphere`, one straight
//! path segment at a time, reproducing OpenSim's results: on the 250 segments of
//! `tests/golden/golden_wrap.csv` (tools/golden/gen_wrap_golden.py) every decision agrees,
//! lengths within 7e-13 m (the worst at a near-tangent segment, where the points are
//! ill-conditioned) and tangent points within 8.4e-14 m (the worst a refinement, below, that
//! runs 2 m along the axis, magnifying rounding); typically 1e-15.
//!
//! Everything here is in the wrap object's own frame (OpenSim's `translation` and
//! `xyz_body_rotation`, body-fixed XYZ, relative to the body that carries the object): the
//! sphere is centred on the origin, the cylinder's axis is the local z axis and its middle is
//! the origin. Units are metres.
//!
//! # One segment
//!
//! [`WrapGeometry::wrap`] takes the segment `p → s` and answers [`WrapOutcome::NoWrap`] (the
//! straight line is the path), [`WrapOutcome::InsideRadius`] (a point is inside; OpenSim then
//! leaves the segment straight) or [`WrapOutcome::Wrapped`] / [`WrapOutcome::Mandatory`] with
//! the tangent points `t1` (on `p`'s side) and `t2` and the length along the surface; the
//! segment then measures `|t1 − p| + surface_length + |s − t2|` ([`Wrapped::path_length`]).
//!
//! **Cylinder.** A point whose distance to the (infinite) axis is below the radius is
//! inside, wherever it is along the axis. Without a quadrant the segment wraps only when the
//! closest approach of its line to the axis line is nearer than the radius *and* lies strictly
//! inside the segment (then the wrap is *mandatory*, see below). With a quadrant (`+x` …, the
//! side the path must pass; `x` and `y` are the useful ones, `z` runs along the axis) and one
//! point on the allowed side: a crossing segment wraps (mandatory); otherwise it wraps
//! (not mandatory) if the two points are on opposite sides of the plane `axis = 0` and the
//! line's closest point to the axis is on the forbidden side, else no wrap. With both points
//! on the forbidden side the segment always wraps, round the allowed side. The tangent
//! points' positions round the axis are exact; their heights come from an estimate (a plane
//! through `p`, `s` and an "apex" on the surface), which is not the geodesic (see
//! [`CylinderTangents`]); for a line through the axis that plane is undefined and each tangent
//! point keeps its own end's height (within rounding of the axis OpenSim's heights are rounding
//! noise). The `length` property is used twice: its end points define the
//! axis line for the crossing test (only their direction matters; a zero length makes that
//! test fail, so an unconstrained zero-length cylinder never wraps), and when *both*
//! tangent points lie beyond `±length/2` along the axis the segment does not wrap; with one of
//! them inside, the wrap runs over the infinite cylinder.
//!
//! **Sphere.** A point nearer the centre than the radius is inside. The segment wraps only
//! when its line enters the sphere between `p` and `s` (both intersection parameters in
//! `(0, 1)`), with or without a quadrant: a quadrant only chooses the side. The wrap lies in
//! the plane through `p`, `s` and the centre (a great circle: exact). Without a quadrant the
//! wrap is *not* mandatory, although the segment crosses the sphere. With a quadrant and a point
//! on the allowed side it is mandatory if the line's closest point to the centre is less than
//! 1 m from `p` along the line (OpenSim compares this distance with 1 as if it were the
//! segment's parameter); beyond, it wraps only if `p` and `s` are on opposite sides of the
//! plane `axis = 0` and that closest point is on the forbidden side. With neither point on the
//! allowed side it wraps (not mandatory), round the allowed side. When the line passes
//! (almost) through the centre, `|unit(p − s) × unit(s)| < 1e-5`, OpenSim's tangent points are
//! NaN (it reuses the previous wrap's points times a scale factor that is NaN for spheres) and
//! its wrap is never mandatory, so its path logic never keeps it: [`WrapOutcome::NoWrap`] here
//! (checked on OpenSim 4.6, with and without a quadrant).
//!
//! # Where OpenSim 4.6 is approximate, or surprising (reproduced)
//!
//! - Cylinder heights: in a path with exactly one `PathWrap` (OpenSim's `singleWrap`, the
//!   usual case; visualization on or off) the tangent points' heights are the estimate,
//!   unrefined. In 300 random wrapping segments of a 5 cm cylinder (points within ±15 cm) the
//!   length exceeds the geodesic by up to 6.6e-4 m (the error grows with the height difference
//!   of `p` and `s`; at equal heights the estimate is exact), and the length's gradient differs
//!   from `unit(p − t1)` by up to 0.2 per component. In paths with two or more `PathWrap`s
//!   OpenSim slides the tangent points along the axis until the path is tangent to its sampled
//!   spiral within 0.1° (steps of 1.5 × the correction, at most 100, only when the surface path
//!   is at least 4 mm long): lengths within 6.3e-7 m of the geodesic, gradient errors up to 2e-3
//!   (the number of steps jumps with the pose, so the length is only piecewise smooth).
//!   [`CylinderTangents`] selects either behaviour, or the exact geodesic.
//! - Cylinder, quadrant, long way round: when the wrap goes more than half way round and the
//!   short arc from `t1` to `t2` runs clockwise seen from `+z`, OpenSim's surface length counts
//!   one full turn too many (`2π + θ` instead of `2π − θ`).
//! - Sphere, quadrant, far side: when the constrained wrap goes the long way round the sphere,
//!   OpenSim's surface length is *negative*, `−R (2π − θ)`, so the path is shorter than the
//!   straight line.
//! - Where a rounding-level argument of `acos` leaves `[−1, 1]` (OpenSim: NaN) it is clamped here.
//!
//! # Path level (OpenSim 4.6 `GeometryPath::applyWrapObjects`, `PathWrap`)
//!
//! 1. The current path is the path's *active* points in `PathPointSet` order (a
//!    `ConditionalPathPoint` outside its coordinate range is dropped; a `MovingPathPoint` is a
//!    point like any other). A path without `PathWrap`s is done.
//! 2. Each `PathWrap` names a wrap object and has `range = (start, end)`: 1-based, inclusive
//!    indices into the full `PathPointSet` (inactive points count); a value below 1 (the
//!    default `-1 -1`) means the first point for `start` and the last point for `end`. `start`
//!    is moved forward to the first active point in `[start, end]`, `end` backward to the last;
//!    if there is none, wrapping stops for the whole path (OpenSim returns from
//!    `applyWrapObjects`: the remaining `PathWrap`s and passes are skipped; wrap points
//!    inserted so far stay).
//! 3. A pass runs over the `PathWrap`s in `PathWrapSet` order. For each: first remove its own
//!    two wrap points from the current path (left by an earlier pass). If its object is not
//!    `active`, nothing more. Otherwise try, in path order, every segment of the current path
//!    from the `start` point to the `end` point, skipping a segment whose two ends are both wrap
//!    points of one same wrap object (a surface arc). The current path includes the wrap points
//!    inserted by earlier `PathWrap`s, so `p → t1` and `t2 → s` of another object are candidate
//!    segments, in that object's body frame. Each segment's ends are expressed in this
//!    object's frame and wrapped: the first *mandatory* wrap is taken at once (the scan
//!    stops); among non-mandatory wraps the one with the smallest length change
//!    `|t1 − p| + surface_length + |s − t2| − |s − p|` is kept (strictly smaller replaces; a
//!    NaN change is never kept; `p` and `s` here are the ends' cached locations, step 5); no
//!    wrap and inside-radius segments are passed over. If a wrap was kept, `t1` and `t2` are
//!    inserted between that segment's two points, fixed in the wrap object's body frame; later
//!    `PathWrap`s see them as ordinary path points.
//! 4. With one `PathWrap` there is one pass. With two or more, passes repeat (at most 8) until
//!    the path length differs by less than 0.0005 m from the previous pass's (so at least two
//!    passes run). After the first pass only, if `PathWrap` 0's result was no-wrap and
//!    `PathWrap` 1's was inside-radius, their order is swapped for the following passes and
//!    `PathWrap` 0's wrap points are removed; a `PathWrap`'s "result" is the outcome of the
//!    last segment it tried (the mandatory one if the scan stopped), no-wrap if it tried none.
//! 5. The length is the sum over consecutive current-path points of their distance, except
//!    between the two wrap points of one object, where it is the surface length (the last
//!    pass's). The distances use each point's location in ground as OpenSim 4.6 caches it: a
//!    `Point` computes its location in ground the first time it is asked at a pose and keeps
//!    it for that pose, and moving a wrap point (`PathWrapPoint::setLocation`, its location in
//!    its body) does not invalidate that cache. So a wrap point's cached location is where its
//!    wrap put it in the first pass that wrapped (the pass ends by measuring the path); a later
//!    pass that moves it changes what the wrap geometry of the following `PathWrap`s sees
//!    (`wrapPathSegment` reads the location in the body) and the surface length, while the
//!    distances, the length changes of step 3, the passes' convergence test and
//!    `getLocationInGround` keep the first placement. With one `PathWrap` the two agree; in
//!    Rajagopal2016's gasmed_r at the default pose (two `PathWrap`s, two passes) the shank
//!    wrap's `t1` is cached 6 mm from where the second pass puts it, and the length is 6.2 mm
//!    below that of the second pass's points. Sinew reproduces this
//!    (`kinematics::PathNode`'s `position`, the cached location, and `latest`), except with
//!    [`CylinderTangents::Exact`] (`WrapTangents::Geodesic`), whose points are never stale.
//! 6. OpenSim's lengthening speed and moment arms treat `t1` and `t2` as points fixed in the
//!    wrap object's body: each straight segment contributes its ends' relative velocity along
//!    it, a surface arc nothing. That is the envelope formula `∂L/∂p = unit(p − t1)`,
//!    `∂L/∂s = unit(s − t2)` evaluated at OpenSim's tangent points (checked: OpenSim 4.6's
//!    `computeMomentArm` equals it to 2e-16), exact for the sphere and for
//!    [`CylinderTangents::Exact`], not the derivative of OpenSim's cylinder length (that differs
//!    by up to 0.06 estimated, 1.5e-3 refined, in 20 random wrapping poses). Where a wrap point
//!    is stale (step 5) both take the segments' directions from the cached locations and the
//!    points' velocities from their locations in the body: `computeMomentArm` (unit tension
//!    along each segment between different bodies, applied at the points' body locations)
//!    then also gives the segment a moment arm about the joints that move both its ends, and
//!    `getLengtheningSpeed` (every consecutive pair's relative velocity along it) also counts
//!    the pairs on one body, surface arcs included, so it is not `−Σ r_i q̇_i`
//!    (gasmed_r at the default pose: `computeMomentArm` about the knee 0.0176 m, the
//!    lengthening speed at a unit knee speed −0.0157 m/s).
//! 7. `PathWrap`'s `method` (`hybrid`, the default, `midpoint`, `axial`) is read only by
//!    `WrapEllipsoid` (how it chooses its wrapping plane); `WrapCylinder`, `WrapSphere` and
//!    `WrapTorus` ignore it. (`WrapEllipsoid` and `WrapTorus` live in [`crate::wrap_ellipsoid`]
//!    and [`crate::wrap_torus`]; a torus's wraps are never mandatory.) OpenSim's `quadrant` also accepts `x` for `+x` and upper case (see
//!    [`Quadrant`]'s `FromStr`); a wrap object's `active = false` switches it off (step 3).

use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;
use thiserror::Error;

use crate::ModelError;
pub use crate::wrap_ellipsoid::EllipsoidMethod;

type V3 = Vector3<f64>;

/// OpenSim's tangency tolerance for refined cylinder wraps: 0.1° (its comment says 1°).
const TANGENCY_THRESHOLD: f64 = 0.1 * PI / 180.0;
/// OpenSim's cap on tangent-point refinements per wrap.
const MAX_REFINEMENTS: u32 = 100;
/// OpenSim samples the surface path every 2 mm; a refinement needs two samples.
const SURFACE_STEP: f64 = 0.002;
/// OpenSim's `LINE_EPSILON` (segment–plane intersection).
const LINE_EPSILON: f64 = 1e-5;
/// OpenSim's `ROUNDOFF_ERROR` (parallel lines).
const ROUNDOFF_ERROR: f64 = 2e-13;
/// Below this `|unit(p − s) × unit(s)|` OpenSim gives up on a sphere wrap.
const SPHERE_COLLINEAR: f64 = 1e-5;
/// The cylinder's axis: OpenSim's line through `(0, 0, -1)` along `+z`.
const AXIS_POINT: V3 = V3::new(0.0, 0.0, -1.0);
const AXIS: V3 = V3::new(0.0, 0.0, 1.0);

/// Which side a wrap must pass (OpenSim's `quadrant`: "all", "+x", "-x", "+y", "-y", "+z",
/// "-z").
///
/// `Positive(a)` / `Negative(a)`: the path must pass where coordinate `a` (0 = x, 1 = y,
/// 2 = z of the wrap object's frame) is positive / negative; a coordinate of exactly 0 counts as
/// positive (OpenSim's `DSIGN`). An axis above 2 is invalid ([`WrapGeometry::validate`]) and
/// [`WrapGeometry::wrap`] treats it as `All`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Quadrant {
    /// No constraint (OpenSim's "all"; also what an unassigned quadrant means).
    #[default]
    All,
    /// The positive side of axis 0, 1 or 2.
    Positive(usize),
    /// The negative side of axis 0, 1 or 2.
    Negative(usize),
}

impl Quadrant {
    /// `(axis, sign)` of a constraint, `None` for `All` or an invalid axis.
    pub(crate) fn constraint(self) -> Option<(usize, f64)> {
        match self {
            Quadrant::All => None,
            Quadrant::Positive(a) if a < 3 => Some((a, 1.0)),
            Quadrant::Negative(a) if a < 3 => Some((a, -1.0)),
            _ => None,
        }
    }
}

/// A quadrant text OpenSim would reject.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error(
    "invalid wrap quadrant `{text}`: OpenSim accepts all, ALL, All, Unassigned, \
     +x, x, -x, +y, y, -y, +z, z, -z (x, y, z also upper case)"
)]
pub struct ParseQuadrantError {
    /// The text that was given.
    pub text: String,
}

impl FromStr for Quadrant {
    type Err = ParseQuadrantError;

    /// OpenSim's spellings, surrounding whitespace ignored: `all`, `ALL`, `All` and
    /// `Unassigned` (OpenSim's default, meaning all) give [`Quadrant::All`]; `+x`, `x`, `+X`,
    /// `X` give `Positive(0)`, `-x`, `-X` give `Negative(0)`, likewise `y` (1) and `z` (2).
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let t = text.trim();
        let axis_of = |c: &str| match c {
            "x" | "X" => Some(0),
            "y" | "Y" => Some(1),
            "z" | "Z" => Some(2),
            _ => None,
        };
        let quadrant = match t {
            "all" | "ALL" | "All" | "Unassigned" => Some(Quadrant::All),
            _ => {
                if let Some(rest) = t.strip_prefix('-') {
                    axis_of(rest).map(Quadrant::Negative)
                } else {
                    axis_of(t.strip_prefix('+').unwrap_or(t)).map(Quadrant::Positive)
                }
            }
        };
        quadrant.ok_or_else(|| ParseQuadrantError { text: text.to_string() })
    }
}

impl fmt::Display for Quadrant {
    /// OpenSim's canonical spelling ("all", "+x", "-y", …); an invalid axis shows as `+?3`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = |a: usize| ["x", "y", "z"].get(a).copied();
        match *self {
            Quadrant::All => f.write_str("all"),
            Quadrant::Positive(a) => match name(a) {
                Some(n) => write!(f, "+{n}"),
                None => write!(f, "+?{a}"),
            },
            Quadrant::Negative(a) => match name(a) {
                Some(n) => write!(f, "-{n}"),
                None => write!(f, "-?{a}"),
            },
        }
    }
}

/// The shape of a wrap object, in its own frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum WrapShape {
    /// OpenSim's `WrapCylinder`: axis along local z, centred on the origin.
    Cylinder {
        /// Radius \[m\].
        radius: f64,
        /// OpenSim's `length` property \[m\] (see the module documentation for its two uses).
        length: f64,
    },
    /// OpenSim's `WrapSphere`, centred on the origin.
    Sphere {
        /// Radius \[m\].
        radius: f64,
    },
    /// OpenSim's `WrapEllipsoid`, centred on the origin, semi-axes along x, y, z (see
    /// [`crate::wrap_ellipsoid`]).
    Ellipsoid {
        /// Semi-axes \[m\] (OpenSim's `dimensions`).
        radii: [f64; 3],
    },
    /// OpenSim's `WrapTorus`, centred on the origin, its ring in the plane z = 0 (see
    /// [`crate::wrap_torus`]).
    Torus {
        /// The tube's radius \[m\] (OpenSim's `inner_radius`).
        inner_radius: f64,
        /// The ring's radius: from the centre to the tube's centre line \[m\] (OpenSim's
        /// `outer_radius`).
        outer_radius: f64,
    },
}

/// A wrap object: its shape and the side its wraps must pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WrapGeometry {
    /// Cylinder or sphere, in the wrap object's frame.
    pub shape: WrapShape,
    /// OpenSim's `quadrant`.
    pub quadrant: Quadrant,
}

/// The wrap of one straight segment `p → s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WrapOutcome {
    /// No wrap: the straight line is the path.
    NoWrap,
    /// The segment wraps over the object; OpenSim compares this wrap with those of the other
    /// segments in the `PathWrap`'s range and keeps the one that lengthens the path least.
    Wrapped(Wrapped),
    /// OpenSim's `mandatoryWrap`: the segment wraps and the path must take this wrap rather
    /// than any other segment's in the `PathWrap`'s range; the scan of the range stops here
    /// (path level, step 3). A cylinder's wrap is mandatory when the straight segment crosses
    /// it (with a quadrant: and a point is on the allowed side); a sphere's only with a quadrant
    /// and a point on the allowed side (module documentation).
    Mandatory(Wrapped),
    /// `p` or `s` is inside the object (a cylinder: nearer its infinite axis than the radius).
    /// OpenSim then leaves the segment straight, like [`WrapOutcome::NoWrap`]; the distinction
    /// only matters for OpenSim's reordering of the first two `PathWrap`s (module
    /// documentation, path level, step 4).
    InsideRadius,
    /// OpenSim reports the segment as wrapped but its tangent points are NaN, so its path logic
    /// never keeps the wrap (its length change is NaN): the segment stays straight, like
    /// [`WrapOutcome::NoWrap`], but for the reordering of the first two `PathWrap`s (path
    /// level, step 4) it counts as wrapped. A `WrapTorus` answers this whenever the cylinder it
    /// delegates to does not wrap (see [`crate::wrap_torus`]).
    Unplaced,
}

/// A wrapped segment `p → t1 → (over the surface) → t2 → s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wrapped {
    /// The tangent point on `p`'s side, on the surface, in the wrap object's frame \[m\].
    pub t1: Vector3<f64>,
    /// The tangent point on `s`'s side, on the surface, in the wrap object's frame \[m\].
    pub t2: Vector3<f64>,
    /// Length along the surface between `t1` and `t2` \[m\] (OpenSim's; negative for a sphere's
    /// far-side wrap, see the module documentation).
    pub surface_length: f64,
}

impl Wrapped {
    /// The wrapped segment's length `|t1 − p| + surface_length + |s − t2|` \[m\].
    pub fn path_length(&self, p: &Vector3<f64>, s: &Vector3<f64>) -> f64 {
        (self.t1 - p).norm() + self.surface_length + (s - self.t2).norm()
    }
}

impl WrapOutcome {
    /// The wrap, mandatory or not; `None` when the segment stays straight.
    pub fn wrapped(&self) -> Option<&Wrapped> {
        match self {
            WrapOutcome::Wrapped(w) | WrapOutcome::Mandatory(w) => Some(w),
            WrapOutcome::NoWrap | WrapOutcome::InsideRadius | WrapOutcome::Unplaced => None,
        }
    }

    /// The segment's length: [`Wrapped::path_length`] if wrapped, else `|s − p|` \[m\].
    pub fn segment_length(&self, p: &Vector3<f64>, s: &Vector3<f64>) -> f64 {
        match self.wrapped() {
            Some(w) => w.path_length(p, s),
            None => (s - p).norm(),
        }
    }

    fn new(wrapped: Wrapped, mandatory: bool) -> Self {
        if mandatory { WrapOutcome::Mandatory(wrapped) } else { WrapOutcome::Wrapped(wrapped) }
    }
}

/// How a cylinder's tangent points are placed along its axis. The choice belongs to the path,
/// not to the cylinder: OpenSim 4.6 refines them only in paths with two or more `PathWrap`s
/// ([`CylinderTangents::for_path`]). Spheres are exact and ignore it.
///
/// All three make the same decisions (no wrap, inside, wrapped, mandatory) and put the tangent
/// points at the same places round the axis; they differ in the heights of `t1` and `t2` and so
/// in the length.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CylinderTangents {
    /// OpenSim 4.6 in a path with one `PathWrap`: the estimated heights, not refined. Lengths
    /// exceed the geodesic by up to ~7e-4 m in random cases (module documentation).
    #[default]
    Estimate,
    /// OpenSim 4.6 in a path with two or more `PathWrap`s: the estimate refined until tangent
    /// to within 0.1° (at most 100 steps, only for surface paths of 4 mm or more).
    Refined,
    /// Not OpenSim: the exact shortest path round the side of OpenSim's `t1` (the helix that
    /// unrolls to a straight line; `t2` is the tangent point from `s` that continues it, which is
    /// OpenSim's except in odd unconstrained cases where OpenSim pairs two points that do not
    /// continue each other). Its length's gradient is exactly `unit(p − t1)`, `unit(s − t2)`; it
    /// is shorter than OpenSim's length by OpenSim's approximation. The long way round is
    /// `2π − θ`, where OpenSim sometimes counts `2π + θ` (module documentation).
    Exact,
}

impl CylinderTangents {
    /// OpenSim 4.6's behaviour for a path holding `path_wraps` `PathWrap`s (active or not):
    /// [`Estimate`](CylinderTangents::Estimate) for 0 or 1, [`Refined`](CylinderTangents::Refined)
    /// from 2.
    pub fn for_path(path_wraps: usize) -> Self {
        if path_wraps >= 2 { CylinderTangents::Refined } else { CylinderTangents::Estimate }
    }
}

impl WrapGeometry {
    /// Checks the dimensions as OpenSim does (radius and length finite and not negative; a
    /// torus's radii positive, its `outer_radius` above its `inner_radius`) and that a
    /// quadrant's axis is 0, 1 or 2.
    pub fn validate(&self) -> Result<(), ModelError> {
        let invalid = |element: &str, field, value, expected| ModelError::InvalidValue {
            element: element.to_string(),
            field,
            value,
            expected,
        };
        let (element, radius) = match self.shape {
            WrapShape::Cylinder { radius, length } => {
                if !(length.is_finite() && length >= 0.0) {
                    return Err(invalid("wrap cylinder", "length", length, "finite and >= 0 [m]"));
                }
                ("wrap cylinder", radius)
            }
            WrapShape::Sphere { radius } => ("wrap sphere", radius),
            WrapShape::Ellipsoid { radii } => ("wrap ellipsoid", radii[0].min(radii[1]).min(radii[2])),
            WrapShape::Torus { inner_radius, outer_radius } => {
                // OpenSim: both radii positive, the ring's larger than the tube's.
                if !(inner_radius.is_finite() && inner_radius > 0.0) {
                    return Err(invalid("wrap torus", "inner_radius", inner_radius, "finite and > 0 [m]"));
                }
                if !(outer_radius.is_finite() && outer_radius > inner_radius) {
                    return Err(invalid("wrap torus", "outer_radius", outer_radius, "finite and > inner_radius [m]"));
                }
                ("wrap torus", inner_radius)
            }
        };
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(invalid(element, "radius", radius, "finite and >= 0 [m]"));
        }
        if let Quadrant::Positive(a) | Quadrant::Negative(a) = self.quadrant
            && a > 2
        {
            return Err(invalid(element, "quadrant", a as f64, "axis 0, 1 or 2"));
        }
        Ok(())
    }

    /// Wraps the segment `p → s` (points in the wrap object's frame \[m\]) as OpenSim 4.6 does in
    /// a path with a single `PathWrap` ([`CylinderTangents::Estimate`]). Allocates nothing.
    pub fn wrap(&self, p: &Vector3<f64>, s: &Vector3<f64>) -> WrapOutcome {
        self.wrap_with(p, s, CylinderTangents::Estimate)
    }

    /// Wraps the segment `p → s` with the given placement of a cylinder's tangent points
    /// ([`CylinderTangents::for_path`] gives OpenSim's for a path), an ellipsoid by OpenSim's
    /// default `hybrid` method. Allocates nothing.
    pub fn wrap_with(&self, p: &Vector3<f64>, s: &Vector3<f64>, tangents: CylinderTangents) -> WrapOutcome {
        self.wrap_segment(p, s, tangents, EllipsoidMethod::Hybrid)
    }

    /// [`WrapGeometry::wrap_with`] with the `PathWrap`'s `method` for an ellipsoid (cylinders and
    /// spheres ignore it). Allocates nothing.
    pub fn wrap_segment(
        &self,
        p: &Vector3<f64>,
        s: &Vector3<f64>,
        tangents: CylinderTangents,
        method: EllipsoidMethod,
    ) -> WrapOutcome {
        let constraint = self.quadrant.constraint();
        match self.shape {
            WrapShape::Cylinder { radius, length } => cylinder(radius, length, p, s, constraint, tangents),
            WrapShape::Sphere { radius } => sphere(radius, p, s, constraint),
            WrapShape::Ellipsoid { radii } => crate::wrap_ellipsoid::wrap_ellipsoid(radii, self.quadrant, method, p, s),
            WrapShape::Torus { inner_radius, outer_radius } => {
                crate::wrap_torus::wrap_torus(inner_radius, outer_radius, self.quadrant, p, s, tangents)
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// OpenSim's small geometric helpers (WrapMath), with its conventions.

/// `+1` for `a >= 0`, else `-1` (NaN gives `-1`), OpenSim's `DSIGN`.
pub(crate) fn dsign(a: f64) -> f64 {
    if a >= 0.0 { 1.0 } else { -1.0 }
}

/// The unit vector and the norm; the zero vector below machine epsilon.
pub(crate) fn unit_or_zero(v: &V3) -> (V3, f64) {
    let mag = v.norm();
    if mag >= f64::EPSILON { (v * (1.0 / mag), mag) } else { (V3::zeros(), mag) }
}

/// `v / |v|` (SimTK's `UnitVec3` from a vector: NaN for the zero vector).
fn unit(v: &V3) -> V3 {
    v / v.norm()
}

/// `acos` with the argument clamped to `[-1, 1]` (NaN stays NaN).
fn acos(x: f64) -> f64 {
    x.clamp(-1.0, 1.0).acos()
}

/// The point of the line through `line_point` along `line` closest to `point`, and its
/// parameter along `line` (in units of `|line|`). A zero `line` gives `line_point`.
fn closest_on_line(point: &V3, line_point: &V3, line: &V3) -> (V3, f64) {
    let (v1, mag) = unit_or_zero(&(point - line_point));
    let (v2, mag2) = unit_or_zero(line);
    let t = v1.dot(&v2) * mag;
    (line_point + v2 * t, t / mag2)
}

fn det3(r0: &V3, r1: &V3, r2: &V3) -> f64 {
    r0[0] * (r1[1] * r2[2] - r1[2] * r2[1]) - r0[1] * (r1[0] * r2[2] - r1[2] * r2[0])
        + r0[2] * (r1[0] * r2[1] - r1[1] * r2[0])
}

/// Closest points of the lines `p1 → p2` and `p3 → p4`: `(on the first, its parameter
/// (0 at p1, 1 at p2), on the second)`; `None` when parallel.
fn intersect_lines(p1: &V3, p2: &V3, p3: &V3, p4: &V3) -> Option<(V3, f64, V3)> {
    let (v1, mag1) = unit_or_zero(&(p2 - p1));
    let (v2, _) = unit_or_zero(&(p4 - p3));
    let cross = v1.cross(&v2);
    let denom = cross.norm_squared();
    if denom.abs() <= ROUNDOFF_ERROR {
        return None;
    }
    let d = p3 - p1;
    let t = det3(&d, &v1, &cross) / denom;
    let on_second = p3 + v2 * t;
    let s = det3(&d, &v2, &cross) / denom;
    let on_first = p1 + v1 * s;
    Some((on_first, s / mag1, on_second))
}

/// Where the segment `a → b` meets the plane `normal · x + d = 0` (with OpenSim's tolerances).
fn intersect_segment_plane(a: &V3, b: &V3, normal: &V3, d: f64) -> Option<V3> {
    let v = b - a;
    let dot = v.dot(normal);
    if dot.abs() < LINE_EPSILON {
        return None;
    }
    let t = (-d - normal[0] * a[0] - normal[1] * a[1] - normal[2] * a[2]) / dot;
    // Written as OpenSim does, so that a NaN `t` (an undefined plane) passes.
    #[allow(clippy::manual_range_contains)]
    if t < -LINE_EPSILON || t > 1.0 + LINE_EPSILON {
        return None;
    }
    Some(a + v * t)
}

/// The point of the cylinder's axis closest to `point`, as OpenSim's projection onto its axis
/// line gives it: `(0, 0, z)` within 1e-15 m, which is exact enough unless `z` is that near 0,
/// where a decision may depend on the sign or size of the rounded height (a `±z` quadrant's
/// side, whether `p22` is the origin): there OpenSim's projection itself.
fn axis_foot(point: &V3) -> V3 {
    if point[2].abs() > 1e-14 { V3::new(0.0, 0.0, point[2]) } else { closest_on_line(point, &AXIS_POINT, &AXIS).0 }
}

/// Squared distance of `point` to the cylinder's axis.
fn distance_squared_to_axis(point: &V3) -> f64 {
    // (OpenSim's distance to its axis line, the same to the last bit: that runs along z.)
    point[0] * point[0] + point[1] * point[1]
}

// ---------------------------------------------------------------------------------------------
// Cylinder

/// The two tangent points from `p` to the cylinder in the horizontal plane of `p` (`a`
/// anticlockwise from `p`'s direction seen from `+z`, `b` clockwise) and `p`'s distance to
/// the axis; `foot` is the axis point closest to `p`.
fn cylinder_candidates(p: &V3, foot: &V3, radius: f64) -> (V3, V3, f64) {
    let (dir, dist) = unit_or_zero(&(p - foot));
    let sin_theta = radius / dist;
    let along = radius * sin_theta;
    let base = foot + dir * along;
    let across = (radius * radius - along * along).sqrt();
    let side = AXIS.cross(&dir);
    (base + side * across, base - side * across, dist)
}

/// OpenSim 4.6's `WrapCylinder::wrapLine` for the segment `p1 → p2` in the cylinder's frame;
/// `constraint` is the quadrant's `(axis, sign)`, `None` for all. (`WrapTorus` calls it too.)
pub(crate) fn cylinder(
    radius: f64,
    length: f64,
    p1: &V3,
    p2: &V3,
    constraint: Option<(usize, f64)>,
    tangents: CylinderTangents,
) -> WrapOutcome {
    let r_squared = radius * radius;
    if distance_squared_to_axis(p1) < r_squared || distance_squared_to_axis(p2) < r_squared {
        return WrapOutcome::InsideRadius;
    }
    // Closest approach of the segment's line and the axis line (the axis through the
    // cylinder's end points).
    let cyl_start = V3::new(0.0, 0.0, -0.5 * length);
    let cyl_end = V3::new(0.0, 0.0, 0.5 * length);
    let (near12, t12, near00) =
        intersect_lines(p1, p2, &cyl_start, &cyl_end).unwrap_or((V3::repeat(f64::NAN), f64::NAN, V3::repeat(f64::NAN)));
    let crosses = (near12 - near00).norm_squared() < r_squared && t12 > 0.0 && t12 < 1.0;

    let mut mandatory = false;
    if constraint.is_none() {
        if crosses {
            mandatory = true;
        } else {
            return WrapOutcome::NoWrap;
        }
    }

    let (p11, p22) = (axis_foot(p1), axis_foot(p2));
    let (r1a, r1b, p11_dist) = cylinder_candidates(p1, &p11, radius);
    let (r2a, r2b, p22_dist) = cylinder_candidates(p2, &p22, radius);

    // Choose t1, t2 among the candidates: (r1, r2, r1 is the anticlockwise candidate).
    let (mut r1, mut r2, r1_is_a, far_side, long_wrap);
    if let Some((axis, sign)) = constraint {
        if dsign(p1[axis]) == sign || dsign(p2[axis]) == sign {
            if crosses {
                mandatory = true;
            } else if !(dsign(p1[axis]) != dsign(p2[axis]) && dsign(near12[axis]) != sign) {
                return WrapOutcome::NoWrap;
            }
        }
        let (r1am, r1bm, r2am, r2bm) = (r1a - p11, r1b - p11, r2a - p22, r2b - p22);
        // OpenSim compares the angles of the two pairings, `alpha > beta`, the `acos` of these
        // (clamped): as `acos` decreases, that is `cos_alpha < cos_beta`.
        let cos_alpha = (r1am.dot(&r2bm) / (r1am.norm() * r2bm.norm())).clamp(-1.0, 1.0);
        let cos_beta = (r1bm.dot(&r2am) / (r1bm.norm() * r2am.norm())).clamp(-1.0, 1.0);
        let on = |v: &V3| dsign(v[axis]) == sign;
        let gt = cos_alpha < cos_beta;
        // (true: r1a with r2b, false: r1b with r2a), far side
        let (a_pair, far) = match (on(&r1a), on(&r1b)) {
            (true, true) => {
                if on(&r2a) {
                    (false, !gt)
                } else {
                    (true, gt)
                }
            }
            (true, false) => (true, gt),
            (false, true) => (false, !gt),
            (false, false) => {
                if on(&r2a) {
                    (false, !gt)
                } else if on(&r2b) {
                    (true, gt)
                } else {
                    // none of the four on the allowed side
                    (gt, true)
                }
            }
        };
        (r1, r2) = if a_pair { (r1a, r2b) } else { (r1b, r2a) };
        r1_is_a = a_pair;
        far_side = far;
        let sum_musc = (r1 - p1) + (r2 - p2);
        let sum_r = (r1 - p11) + (r2 - p22);
        long_wrap = sum_r.dot(&sum_musc) < 0.0;
    } else {
        let (r1am, _) = unit_or_zero(&(r1a - p11));
        let (r1bm, _) = unit_or_zero(&(r1b - p11));
        let (r2am, _) = unit_or_zero(&(r2a - p22));
        let (r2bm, _) = unit_or_zero(&(r2b - p22));
        let dot1 = r1am.dot(&r2am);
        let dot2 = r1am.dot(&r2bm);
        let dot3 = r1bm.dot(&r2am);
        let dot4 = r1bm.dot(&r2bm);
        (r1, r2, r1_is_a) = if dot1 > dot2 && dot1 > dot3 && dot1 > dot4 {
            (r1a, r2a, true)
        } else if dot2 > dot3 && dot2 > dot4 {
            (r1a, r2b, true)
        } else if dot3 > dot4 {
            (r1b, r2a, false)
        } else {
            (r1b, r2b, false)
        };
        far_side = false;
        long_wrap = false;
    }

    // Estimate the heights: the plane through p1, p2 and an apex on the surface below the
    // point of the segment that divides it in the ratio of the points' distances to the axis.
    let t = p11_dist / (p11_dist + p22_dist);
    let mpt = p1 + (p2 - p1) * t;
    // (OpenSim's projection onto the axis, not `axis_foot`: the estimate magnifies its
    // rounding, below 1e-15 m in height, up to 1e-14 m in the tangent points' heights.)
    let (axis_pt, _) = closest_on_line(&mpt, &AXIS_POINT, &AXIS);
    let (l1, _) = unit_or_zero(&(p1 - axis_pt));
    let (l2, _) = unit_or_zero(&(p2 - axis_pt));
    let (normal, _) = unit_or_zero(&unit(&l1.cross(&l2)));
    let (vert1, _) = unit_or_zero(&AXIS.cross(&normal));
    // (OpenSim's `unit_or_zero(normal × AXIS)`, the same to the last bit.)
    let vert2 = -vert1;
    let apex1 = axis_pt + vert1 * radius;
    let apex2 = axis_pt + vert2 * radius;
    let nearer1 = (mpt - apex1).norm_squared() < (mpt - apex2).norm_squared();
    let apex = if nearer1 != far_side { apex1 } else { apex2 };
    let (u, _) = unit_or_zero(&(p1 - apex));
    let (v, _) = unit_or_zero(&(p2 - apex));
    let normal = unit(&u.cross(&v));
    let d = -p1[0] * normal[0] - p1[1] * normal[1] - p1[2] * normal[2];
    let r1p = intersect_segment_plane(&(r1 - AXIS * 10.0), &(r1 + AXIS * 10.0), &normal, d);
    let r2p = intersect_segment_plane(&(r2 - AXIS * 10.0), &(r2 + AXIS * 10.0), &normal, d);
    // OpenSim projects onto the line through p11 along the *point* p22 (the axis, where the
    // projection is the foot, unless p22 is the origin, within `f64::EPSILON`: then it is p11)
    // and keeps the new point if it is nearer p22 (p11) than p11 (p22) is.
    let projected = |q: &V3| if p22[2].abs() >= f64::EPSILON { axis_foot(q) } else { p11 };
    if let Some(r1p) = r1p {
        let x = projected(&r1p);
        if (x - p22).norm_squared() < (p11 - p22).norm_squared() {
            r1 = r1p;
        }
    }
    if let Some(r2p) = r2p {
        let x = projected(&r2p);
        if (x - p11).norm_squared() < (p22 - p11).norm_squared() {
            r2 = r2p;
        }
    }

    let half = length / 2.0;
    let beyond = |z: f64| z < -half || z > half;
    if beyond(r1[2]) && beyond(r2[2]) {
        return WrapOutcome::NoWrap;
    }

    let surface_length = match tangents {
        CylinderTangents::Estimate => spiral(p1, p2, &mut r1, &mut r2, radius, long_wrap, false),
        CylinderTangents::Refined => spiral(p1, p2, &mut r1, &mut r2, radius, long_wrap, true),
        CylinderTangents::Exact => {
            let t2_xy = if r1_is_a { r2b } else { r2a };
            exact_helix(p1, p2, &mut r1, &mut r2, &t2_xy, radius, r1_is_a)
        }
    };
    WrapOutcome::new(Wrapped { t1: r1, t2: r2, surface_length }, mandatory)
}

/// OpenSim 4.6's surface path between the tangent points (a helix piece): its length, after
/// refining the points' heights if `refine`.
///
/// OpenSim recomputes the whole spiral at every refinement, but a refinement only slides `t1`
/// and `t2` along the axis: their offsets from the axis, the angle `θ` between those offsets
/// and the horizontal positions of the two surface samples a step aims at (which depend on
/// the number of samples only) stay as they are. So those are computed once, the samples'
/// again when their number changes, and each step works on the two heights alone, with
/// OpenSim's formulas reduced to them: the same values to rounding (which a refinement that
/// runs away along the axis magnifies, as it does OpenSim's).
fn spiral(p1: &V3, p2: &V3, r1: &mut V3, r2: &mut V3, radius: f64, long_wrap: bool, refine: bool) -> f64 {
    // The points' offsets from their axis points, over the radius: horizontal. (As OpenSim
    // computes it: near 0 and π, `acos` magnifies any rounding of its argument.)
    let u = V3::new(r1[0], r1[1], 0.0) / radius;
    let v = V3::new(r2[0], r2[1], 0.0) / radius;
    let short = acos(u.dot(&v) / (u.norm() * v.norm()));
    // OpenSim 4.6 measures the angle about +z: negative when the short arc runs clockwise, and
    // the long way round is 2π minus that signed angle.
    let signed = if u[0] * v[1] - u[1] * v[0] >= 0.0 { short } else { -short };
    let theta = if long_wrap { 2.0 * PI - signed } else { signed };
    let x = radius * theta;
    if refine {
        // OpenSim's surface samples turn `u` by a fraction of `turn`.
        let turn = if long_wrap { -theta } else { theta };
        (r1[2], r2[2]) = refined_heights(p1, p2, r1, r2, &(u * radius), turn, x);
    }
    let rise = r2[2] - r1[2];
    (x * x + rise * rise).sqrt()
}

/// OpenSim 4.6's refinement of the heights of `t1` and `t2` (`r1`, `r2`; `offset`: `t1`'s
/// offset from the axis, `turn`: the signed angle by which the surface path turns it, `x`: the
/// unrolled surface path's width): the new heights.
fn refined_heights(p1: &V3, p2: &V3, r1: &V3, r2: &V3, offset: &V3, turn: f64, x: f64) -> (f64, f64) {
    let (mut z1, mut z2) = (r1[2], r2[2]);
    // OpenSim's number of samples of the surface path, `⌊length / SURFACE_STEP⌋` and at least
    // 1, and the squared lengths that are sure to give it: those 1e-9 (far beyond rounding)
    // inside its bounds, for which the square root is not needed.
    let mut samples = 0;
    let mut sure = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut step, mut first, mut second) = (0.0, Tangency::default(), Tangency::default());
    for _ in 0..MAX_REFINEMENTS {
        // The axial distance, before t1 moves (OpenSim's `axial` of this step).
        let rise = z2 - z1;
        let length2 = x * x + rise * rise;
        if !(sure.0 <= length2 && length2 <= sure.1) {
            let n = ((length2.sqrt() / SURFACE_STEP) as u32).max(1);
            if n < 2 {
                break;
            }
            let edge = |n: f64| (n * SURFACE_STEP).powi(2);
            sure = (edge(f64::from(n)) * (1.0 + 1e-9), edge(f64::from(n) + 1.0) * (1.0 - 1e-9));
            if n != samples {
                // The surface path's second sample from each end, as OpenSim 4.6 places them:
                // their horizontal positions.
                samples = n;
                step = 1.0 / f64::from(n);
                first = Tangency::new(p1, r1, &rotate_z(offset, step * turn));
                second = Tangency::new(p2, r2, &rotate_z(offset, (1.0 - step) * turn));
            }
        }
        // The samples' heights: a fraction `step` of the way from t1 to t2, and `1 − step` of
        // `rise` above t1 *after* t1's refinement (as OpenSim places the one near t2).
        let moved1 = first.step(z1, (1.0 - step) * z1 + step * z2);
        if let Some(z) = moved1 {
            z1 = z;
        }
        let moved2 = second.step(z2, z1 + rise * (1.0 - step));
        if let Some(z) = moved2 {
            z2 = z;
        }
        if moved1.is_none() && moved2.is_none() {
            break;
        }
    }
    (z1, z2)
}

fn rotate_z(v: &V3, angle: f64) -> V3 {
    let (s, c) = angle.sin_cos();
    V3::new(c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])
}

/// OpenSim's refinement of a tangent point `r` reached from `p` and continued towards a surface
/// sample `w` (its tangency check and step), for `r` and `w` that move along the axis only:
/// what does not depend on their heights.
#[derive(Clone, Copy, Debug, Default)]
struct Tangency {
    /// The height of `p`.
    p_z: f64,
    /// `|r − p|` horizontally.
    in_h: f64,
    /// `|w − r|` horizontally.
    out_h: f64,
    /// Whether either is below `f64::EPSILON`, so that a direction may be a zero vector.
    short: bool,
    /// `in_h cos T`, for OpenSim's tolerance `T` ([`TANGENCY_THRESHOLD`]).
    in_cos: f64,
    /// `out_h cos T`.
    out_cos: f64,
    /// `in_h out_h sin T`.
    both_sin: f64,
    /// OpenSim takes the line `p → w` for parallel to the axis when `(w − p)²` vertically
    /// reaches this, `h² / ROUNDOFF_ERROR − h²` for `h = |w − p|` horizontally (its test is
    /// `h² ≤ ROUNDOFF_ERROR |w − p|²`).
    parallel: f64,
    /// `1.5 at`, where `at` is where the line `p → w` passes nearest the vertical through `r`,
    /// as a fraction of `w − p` (their common perpendicular is horizontal, so that is where the
    /// line's horizontal projection passes nearest `r`'s).
    toward_w: f64,
    /// `1.5 (1 − at) p_z`.
    from_p: f64,
}

impl Tangency {
    /// For the points `p`, `r` and `w` (the heights of `r` and `w` are not used).
    fn new(p: &V3, r: &V3, w: &V3) -> Self {
        let horizontal = |a: &V3, b: &V3| (b[0] - a[0], b[1] - a[1]);
        let (pr, rw, pw) = (horizontal(p, r), horizontal(r, w), horizontal(p, w));
        let chord_h2 = pw.0 * pw.0 + pw.1 * pw.1;
        let at = (pr.0 * pw.0 + pr.1 * pw.1) / chord_h2;
        let (in_h, out_h) = ((pr.0 * pr.0 + pr.1 * pr.1).sqrt(), (rw.0 * rw.0 + rw.1 * rw.1).sqrt());
        let (threshold_sin, threshold_cos) = TANGENCY_THRESHOLD.sin_cos();
        Tangency {
            p_z: p[2],
            in_h,
            out_h,
            short: in_h < f64::EPSILON || out_h < f64::EPSILON,
            in_cos: in_h * threshold_cos,
            out_cos: out_h * threshold_cos,
            both_sin: in_h * out_h * threshold_sin,
            parallel: chord_h2 / ROUNDOFF_ERROR - chord_h2,
            toward_w: 1.5 * at,
            from_p: 1.5 * (1.0 - at) * p[2],
        }
    }

    /// OpenSim's step for `r` at height `z` and `w` at `w_z`: if the angles of `r − p` and
    /// `w − r` to the axis differ by more than 0.1°, `r`'s new height, 1.5 times the way to
    /// where the line `p → w` passes it; `None` if `r` stays.
    fn step(&self, z: f64, w_z: f64) -> Option<f64> {
        // The directions `r − p` and `w − r` as (horizontal, vertical) lengths, `(in_h, v1)`
        // and `(out_h, v2)`: OpenSim's angles to the axis are their `atan2(h, v)`, which differ
        // by more than `T` when `|h1 v2 − v1 h2| cos T > (v1 v2 + h1 h2) sin T` (the
        // difference's sine and cosine times the two lengths). OpenSim (the `acos` of a unit
        // vector's z) gives a zero vector the angle π/2, a horizontal direction's.
        let (v1, v2) = (z - self.p_z, w_z - z);
        let off = if self.short {
            let direction =
                |h: f64, v: f64| if h * h + v * v < f64::EPSILON * f64::EPSILON { (1.0, 0.0) } else { (h, v) };
            let ((h1, v1), (h2, v2)) = (direction(self.in_h, v1), direction(self.out_h, v2));
            let (sin_t, cos_t) = TANGENCY_THRESHOLD.sin_cos();
            (h1 * v2 - v1 * h2).abs() * cos_t > (v1 * v2 + h1 * h2) * sin_t
        } else {
            // (No zero vector: the same with the horizontal lengths' products made once.)
            (self.in_cos * v2 - v1 * self.out_cos).abs() > v1 * v2 * TANGENCY_THRESHOLD.sin() + self.both_sin
        };
        if !off {
            return None;
        }
        // OpenSim intersects the line p → w with the vertical through r; it finds none (and
        // leaves r) when they are parallel or p and w are at one height (it then reads an
        // unset vector; this includes p = w).
        let rise = w_z - self.p_z;
        if rise * rise >= self.parallel || rise.abs() < f64::EPSILON {
            return None;
        }
        // There, at `q = p_z + at (w_z − p_z)`, the line passes; `z + 1.5 (q − z)`, written so
        // that `w_z` enters through one product and one sum.
        Some((self.from_p - 0.5 * z) + self.toward_w * w_z)
    }
}

/// The exact geodesic round the side of `t1`'s candidate (`anticlockwise`: travelling
/// anticlockwise seen from `+z`), ending at the candidate `t2_xy`: sets both heights, returns
/// the surface length.
fn exact_helix(p1: &V3, p2: &V3, r1: &mut V3, r2: &mut V3, t2_xy: &V3, radius: f64, anticlockwise: bool) -> f64 {
    let h1 = ((p1[0] - r1[0]).powi(2) + (p1[1] - r1[1]).powi(2)).sqrt();
    let h2 = ((p2[0] - t2_xy[0]).powi(2) + (p2[1] - t2_xy[1]).powi(2)).sqrt();
    let cross = r1[0] * t2_xy[1] - r1[1] * t2_xy[0];
    let dot = r1[0] * t2_xy[0] + r1[1] * t2_xy[1];
    let mut phi = cross.atan2(dot);
    if !anticlockwise {
        phi = -phi;
    }
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let arc = radius * phi;
    let total = h1 + arc + h2;
    let dz = p2[2] - p1[2];
    *r1 = V3::new(r1[0], r1[1], p1[2] + dz * h1 / total);
    *r2 = V3::new(t2_xy[0], t2_xy[1], p1[2] + dz * (h1 + arc) / total);
    arc.hypot(dz * arc / total)
}

// ---------------------------------------------------------------------------------------------
// Sphere

/// The two tangent points from `pt` to the sphere in the plane with normal `n` through the
/// centre.
fn sphere_candidates(pt: &V3, n: &V3, radius: f64) -> (V3, V3) {
    let (y, _) = unit_or_zero(&(-pt));
    let z = n.cross(&y);
    let dist = pt.norm();
    let a = (radius / dist).asin();
    let (s, c) = a.sin_cos();
    let along = |col: V3| pt + (col * dist) * c;
    (along(y * c - z * s), along(y * c + z * s))
}

fn sphere(radius: f64, p1: &V3, p2: &V3, constraint: Option<(usize, f64)>) -> WrapOutcome {
    if p1.norm() < radius || p2.norm() < radius {
        return WrapOutcome::InsideRadius;
    }
    let ri = p1 - p2;
    let mp = -p2;
    let a = ri.dot(&ri);
    let b = -2.0 * mp.dot(&ri);
    let c = mp.dot(&mp) - radius * radius;
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return WrapOutcome::NoWrap;
    }
    let l1 = (-b + disc.sqrt()) / (2.0 * a);
    let l2 = (-b - disc.sqrt()) / (2.0 * a);
    // (a NaN parameter, from p = s, is outside)
    let within = |l: f64| 0.0 < l && l < 1.0;
    if !within(l1) || !within(l2) || l1 < l2 {
        return WrapOutcome::NoWrap;
    }
    let (p1p2, _) = unit_or_zero(&(p1 - p2));
    let (np2, _) = unit_or_zero(p2);
    let hp2 = p1p2.cross(&np2);
    if hp2.norm() < SPHERE_COLLINEAR {
        return WrapOutcome::NoWrap;
    }
    let (n, _) = unit_or_zero(&hp2);
    let (r1a, r1b) = sphere_candidates(p1, &n, radius);
    let (r2a, r2b) = sphere_candidates(p2, &n, radius);
    let (r1am, _) = unit_or_zero(&r1a);
    let (r1bm, _) = unit_or_zero(&r1b);
    let (r2am, _) = unit_or_zero(&r2a);
    let (r2bm, _) = unit_or_zero(&r2b);
    let j1 = r1am.dot(&r2am);
    let j2 = r1am.dot(&r2bm);
    let j3 = r1bm.dot(&r2am);
    let j4 = r1bm.dot(&r2bm);
    let (mut r1, mut r2) = if j1 > j2 && j1 > j3 && j1 > j4 {
        (r1a, r2a)
    } else if j2 > j3 && j2 > j4 {
        (r1a, r2b)
    } else if j3 > j4 {
        (r1b, r2a)
    } else {
        (r1b, r2b)
    };
    let mut mandatory = false;
    let mut far_side = false;
    if let Some((axis, sign)) = constraint {
        if dsign(p1[axis]) == sign || dsign(p2[axis]) == sign {
            let (mm, tt) = closest_on_line(&V3::zeros(), p1, &p1p2);
            // OpenSim compares this distance along the unit direction [m] with 1.
            let tt = -tt;
            if mm.norm_squared() < radius * radius && tt > 0.0 && tt < 1.0 {
                mandatory = true;
            } else if !(dsign(p1[axis]) != dsign(p2[axis]) && dsign(mm[axis]) != sign) {
                return WrapOutcome::NoWrap;
            }
        }
        if dsign(p1[axis]) != sign || dsign(p2[axis]) != sign {
            let mut wrap_axis = V3::zeros();
            wrap_axis[axis] = sign;
            let (towards, _) = unit_or_zero(&(-p1 - p2));
            // (chosen, the other candidate) for each end
            let (c1, r11) = if r1am.dot(&towards) > r1bm.dot(&towards) { (r1a, r1b) } else { (r1b, r1a) };
            let (c2, r22) = if r2am.dot(&towards) > r2bm.dot(&towards) { (r2a, r2b) } else { (r2b, r2a) };
            (r1, r2) = (c1, c2);
            let (sum_musc, _) = unit_or_zero(&((r1 - p1) + (r2 - p2)));
            if sum_musc.dot(&wrap_axis) < 0.0 {
                (r1, r2) = (r11, r22);
            }
            let sum_musc = (r1 - p1) + (r2 - p2);
            let sum_r = r1 + r2;
            far_side = sum_r.dot(&sum_musc) < 0.0;
        }
    }
    let (r1n, _) = unit_or_zero(&r1);
    let (r2n, _) = unit_or_zero(&r2);
    let mut angle = acos(r1n.dot(&r2n));
    if far_side {
        angle = -(2.0 * PI - angle);
    }
    WrapOutcome::new(Wrapped { t1: r1, t2: r2, surface_length: radius * angle }, mandatory)
}

#[cfg(test)]
mod tests {
    use super::*;

    const CYL: WrapShape = WrapShape::Cylinder { radius: 0.05, length: 0.3 };
    const SPH: WrapShape = WrapShape::Sphere { radius: 0.05 };

    fn v(x: f64, y: f64, z: f64) -> V3 {
        V3::new(x, y, z)
    }

    /// A small deterministic generator (xorshift64*), uniform in `[lo, hi)`.
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let x = (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64;
            lo + (hi - lo) * x
        }
        fn point(&mut self, half: f64) -> V3 {
            v(self.uniform(-half, half), self.uniform(-half, half), self.uniform(-half, half))
        }
    }

    fn geometry(shape: WrapShape, quadrant: &str) -> WrapGeometry {
        WrapGeometry { shape, quadrant: quadrant.parse().expect("test quadrant") }
    }

    /// Random segments that wrap, with their outcome.
    fn wrapping_cases(g: &WrapGeometry, tangents: CylinderTangents, n: usize, seed: u64) -> Vec<(V3, V3, Wrapped)> {
        let mut rng = Rng(seed);
        let mut out = Vec::new();
        while out.len() < n {
            let (p, s) = (rng.point(0.15), rng.point(0.15));
            if let Some(w) = g.wrap_with(&p, &s, tangents).wrapped() {
                out.push((p, s, *w));
            }
        }
        out
    }

    #[test]
    fn quadrant_parses_opensim_spellings() {
        for (text, q) in [
            ("all", Quadrant::All),
            ("ALL", Quadrant::All),
            ("All", Quadrant::All),
            ("Unassigned", Quadrant::All),
            ("+x", Quadrant::Positive(0)),
            ("x", Quadrant::Positive(0)),
            ("X", Quadrant::Positive(0)),
            (" +X ", Quadrant::Positive(0)),
            ("-x", Quadrant::Negative(0)),
            ("-Y", Quadrant::Negative(1)),
            ("y", Quadrant::Positive(1)),
            ("+z", Quadrant::Positive(2)),
            ("-z", Quadrant::Negative(2)),
        ] {
            assert_eq!(text.parse::<Quadrant>(), Ok(q), "{text}");
        }
        for bad in ["", "aLL", "+w", "--x", "x+", "+-x", "xy", "none"] {
            let err = bad.parse::<Quadrant>().expect_err(bad);
            assert_eq!(err.text, bad);
            assert!(err.to_string().contains("invalid wrap quadrant"));
        }
        for q in [Quadrant::All, Quadrant::Positive(1), Quadrant::Negative(2)] {
            assert_eq!(q.to_string().parse::<Quadrant>(), Ok(q));
        }
    }

    #[test]
    fn validate_rejects_bad_dimensions_and_axes() {
        assert!(geometry(CYL, "+y").validate().is_ok());
        let bad = [
            WrapGeometry { shape: WrapShape::Sphere { radius: -0.1 }, quadrant: Quadrant::All },
            WrapGeometry { shape: WrapShape::Cylinder { radius: 0.1, length: f64::NAN }, quadrant: Quadrant::All },
            WrapGeometry { shape: SPH, quadrant: Quadrant::Negative(3) },
        ];
        for g in bad {
            assert!(g.validate().is_err(), "{g:?}");
        }
        // An invalid axis does not panic: it constrains nothing.
        let g = WrapGeometry { shape: CYL, quadrant: Quadrant::Positive(7) };
        assert_eq!(
            g.wrap(&v(-0.1, 0.01, 0.0), &v(0.1, 0.01, 0.0)),
            geometry(CYL, "all").wrap(&v(-0.1, 0.01, 0.0), &v(0.1, 0.01, 0.0))
        );
    }

    #[test]
    fn simple_decisions() {
        let cyl = geometry(CYL, "all");
        // inside the radius: also far beyond the cylinder's end
        assert_eq!(cyl.wrap(&v(0.01, 0.0, 2.0), &v(0.2, 0.0, 0.0)), WrapOutcome::InsideRadius);
        // the line misses, or the closest approach is outside the segment
        assert_eq!(cyl.wrap(&v(-0.1, 0.06, 0.0), &v(0.1, 0.06, 0.0)), WrapOutcome::NoWrap);
        assert_eq!(cyl.wrap(&v(0.1, 0.01, 0.0), &v(0.3, 0.01, 0.0)), WrapOutcome::NoWrap);
        // crossing: mandatory
        let WrapOutcome::Mandatory(w) = cyl.wrap(&v(-0.1, 0.01, 0.0), &v(0.1, 0.01, 0.0)) else { panic!() };
        assert!(w.t1[1] > 0.0 && w.t2[1] > 0.0);
        // both tangent points beyond the ends: no wrap
        assert_eq!(cyl.wrap(&v(-0.1, 0.01, 0.2), &v(0.1, 0.01, 0.21)), WrapOutcome::NoWrap);
        let sph = geometry(SPH, "all");
        assert_eq!(sph.wrap(&v(0.0, 0.0, 0.01), &v(0.2, 0.0, 0.0)), WrapOutcome::InsideRadius);
        assert_eq!(sph.wrap(&v(-0.1, 0.06, 0.0), &v(0.1, 0.06, 0.0)), WrapOutcome::NoWrap);
        // the segment ends before it reaches the sphere
        assert_eq!(sph.wrap(&v(-0.2, 0.01, 0.0), &v(-0.1, 0.01, 0.0)), WrapOutcome::NoWrap);
        // an unconstrained sphere's wrap is never mandatory, though the segment crosses it
        assert!(matches!(sph.wrap(&v(-0.1, 0.01, 0.0), &v(0.1, 0.01, 0.0)), WrapOutcome::Wrapped(_)));
        // through the centre: left straight (OpenSim: NaN points it never selects)
        assert_eq!(sph.wrap(&v(-0.1, 0.0, 0.0), &v(0.1, 0.0, 0.0)), WrapOutcome::NoWrap);
    }

    /// A line through the cylinder's axis: the estimate's plane is undefined and OpenSim keeps
    /// each tangent point at its own end's height (values from OpenSim 4.6).
    #[test]
    fn cylinder_line_through_axis_as_opensim() {
        let (p, s) = (v(-0.1, 0.0, 0.01), v(0.1, 0.0, 0.02));
        let WrapOutcome::Mandatory(w) = geometry(CYL, "all").wrap(&p, &s) else { panic!() };
        assert!((w.t1[2] - 0.01).abs() < 1e-16 && (w.t2[2] - 0.02).abs() < 1e-16, "{:?} {:?}", w.t1, w.t2);
        assert!((w.t1 - v(-0.025, 0.04330127018922194, 0.01)).norm() < 1e-16, "{:?}", w.t1);
        assert!((w.path_length(&p, &s) - 0.22651133534375945).abs() < 1e-15);
    }

    /// Points on the surface; p → t1 and t2 → s perpendicular to the surface normal.
    #[test]
    fn tangent_points_on_surface_and_tangent() {
        for (shape, q) in [(CYL, "all"), (CYL, "+x"), (CYL, "-y"), (SPH, "all"), (SPH, "+y"), (SPH, "-z")] {
            let g = geometry(shape, q);
            for tangents in [CylinderTangents::Estimate, CylinderTangents::Refined, CylinderTangents::Exact] {
                for (p, s, w) in wrapping_cases(&g, tangents, 200, 11) {
                    let normal = |t: &V3| match shape {
                        WrapShape::Cylinder { .. } => v(t[0], t[1], 0.0),
                        WrapShape::Sphere { .. } | WrapShape::Ellipsoid { .. } | WrapShape::Torus { .. } => *t,
                    };
                    for (t, from) in [(w.t1, p), (w.t2, s)] {
                        let n = normal(&t);
                        assert!((n.norm() - 0.05).abs() < 1e-15, "{q} {tangents:?}: |n| = {}", n.norm());
                        let d = (t - from).normalize().dot(&n.normalize());
                        assert!(d.abs() < 1e-12, "{q} {tangents:?}: not tangent, cos = {d:e}");
                    }
                }
            }
        }
    }

    /// Central differences of the segment's length, h = 1e-6.
    fn gradient(g: &WrapGeometry, tangents: CylinderTangents, p: &V3, s: &V3, at_p: bool) -> Option<V3> {
        let h = 1e-6;
        let mut grad = V3::zeros();
        for k in 0..3 {
            let mut e = V3::zeros();
            e[k] = h;
            let (pp, pm, sp, sm) = if at_p { (p + e, p - e, *s, *s) } else { (*p, *p, s + e, s - e) };
            let (a, b) = (g.wrap_with(&pp, &sp, tangents), g.wrap_with(&pm, &sm, tangents));
            a.wrapped()?;
            b.wrapped()?;
            grad[k] = (a.segment_length(&pp, &sp) - b.segment_length(&pm, &sm)) / (2.0 * h);
        }
        Some(grad)
    }

    /// Worst `|FD gradient − unit(p − t1)|` and `|… − unit(s − t2)|` over wrapping cases.
    fn envelope_error(g: &WrapGeometry, tangents: CylinderTangents, skip_far_sphere: bool) -> (f64, usize) {
        let mut worst: f64 = 0.0;
        let mut checked = 0;
        for (p, s, w) in wrapping_cases(g, tangents, 300, 5) {
            // A point within 1 cm of its tangent point: the length's third derivative grows like
            // 1/|p − t1|^4 there and the differences' truncation error (∝ h², measured) passes
            // 1e-7 at 5 mm.
            if (skip_far_sphere && w.surface_length < 0.0) || (p - w.t1).norm() < 0.01 || (s - w.t2).norm() < 0.01 {
                continue;
            }
            let (Some(gp), Some(gs)) = (gradient(g, tangents, &p, &s, true), gradient(g, tangents, &p, &s, false))
            else {
                continue;
            };
            worst = worst.max((gp - (p - w.t1).normalize()).amax()).max((gs - (s - w.t2).normalize()).amax());
            checked += 1;
        }
        (worst, checked)
    }

    /// The envelope property where it holds: OpenSim's sphere (except a far-side wrap, whose
    /// negative surface length is not a length) and the exact cylinder.
    #[test]
    fn length_gradient_is_unit_vector_to_tangent_point() {
        for (shape, q, tangents) in [
            (SPH, "all", CylinderTangents::Estimate),
            (SPH, "+y", CylinderTangents::Estimate),
            (CYL, "all", CylinderTangents::Exact),
            (CYL, "+x", CylinderTangents::Exact),
            (CYL, "-y", CylinderTangents::Exact),
        ] {
            let (worst, checked) = envelope_error(&geometry(shape, q), tangents, true);
            assert!(checked > 200, "{q}: only {checked} cases");
            assert!(worst < 1e-7, "{shape:?} {q} {tangents:?}: gradient error {worst:e}");
        }
    }

    /// OpenSim's cylinder lengths are not an envelope: their gradient differs from
    /// `unit(p − t1)` (by up to ~0.17 for the estimate, ~0.003 refined, in these cases).
    #[test]
    fn opensim_cylinder_gradient_is_approximate() {
        let g = geometry(CYL, "all");
        let (estimate, _) = envelope_error(&g, CylinderTangents::Estimate, false);
        let (refined, _) = envelope_error(&g, CylinderTangents::Refined, false);
        println!("cylinder envelope error: estimate {estimate:.3e}, refined {refined:.3e}");
        assert!(estimate > 1e-3 && estimate < 0.5, "estimate {estimate:e}");
        assert!(refined < estimate, "refined {refined:e}");
    }

    /// The exact cylinder is never longer than OpenSim's, and the three agree when p and s are
    /// at the same height.
    #[test]
    fn exact_cylinder_is_shortest() {
        let g = geometry(CYL, "all");
        let mut worst_excess = [0.0_f64; 2];
        for (p, s, exact) in wrapping_cases(&g, CylinderTangents::Exact, 300, 3) {
            for (k, tangents) in [CylinderTangents::Estimate, CylinderTangents::Refined].into_iter().enumerate() {
                let w = *g.wrap_with(&p, &s, tangents).wrapped().expect("same decision");
                let excess = w.path_length(&p, &s) - exact.path_length(&p, &s);
                assert!(excess > -1e-15, "{tangents:?} shorter than exact by {:e}", -excess);
                worst_excess[k] = worst_excess[k].max(excess);
            }
            let (p, s) = (v(p[0], p[1], 0.02), v(s[0], s[1], 0.02));
            let lengths: Vec<f64> = [CylinderTangents::Estimate, CylinderTangents::Refined, CylinderTangents::Exact]
                .iter()
                .map(|&t| g.wrap_with(&p, &s, t).segment_length(&p, &s))
                .collect();
            // (OpenSim's acos of a tiny angle is good to ~1e-14 m)
            assert!((lengths[0] - lengths[2]).abs() < 1e-13 && (lengths[1] - lengths[2]).abs() < 1e-13);
        }
        println!(
            "OpenSim's cylinder length exceeds the geodesic by up to {:.3e} m (estimate), {:.3e} m (refined)",
            worst_excess[0], worst_excess[1]
        );
        assert!(worst_excess[0] < 1e-3 && worst_excess[1] < 1e-5);
    }

    /// A line on the forbidden side wraps round the allowed side, as OpenSim does.
    #[test]
    fn quadrant_sends_the_wrap_round_the_allowed_side() {
        let r: f64 = 0.05;
        // Cylinder -x, the segment at x = +0.02 (crosses the cylinder on its +x half), both
        // points on the forbidden side: the wrap goes round -x.
        let (p, s) = (v(0.02, -0.2, 0.0), v(0.02, 0.2, 0.0));
        let WrapOutcome::Mandatory(free) = geometry(CYL, "all").wrap(&p, &s) else { panic!() };
        let WrapOutcome::Wrapped(w) = geometry(CYL, "-x").wrap(&p, &s) else { panic!() };
        assert!(free.t1[0] > 0.0 && free.t2[0] > 0.0);
        assert!(w.t1[0] < 0.0 && w.t2[0] < 0.0);
        // Independently, in the plane z = 0: the tangent points from a point at distance rho
        // and angle psi lie at psi ± acos(r / rho); t1 is the one on the left (x < 0), t2 its
        // mirror image in y, and the arc between them sweeps through x < 0.
        let rho = p.xy().norm();
        let t1_angle = p[1].atan2(p[0]) - (r / rho).acos();
        let t1 = v(r * t1_angle.cos(), r * t1_angle.sin(), 0.0);
        assert!((w.t1 - t1).norm() < 1e-15 && (w.t2 - v(t1[0], -t1[1], 0.0)).norm() < 1e-15, "{:?}", w.t1);
        let sweep = 2.0 * (PI - t1_angle.abs());
        let expected = 2.0 * (rho * rho - r * r).sqrt() + r * sweep;
        assert!((w.path_length(&p, &s) - expected).abs() < 1e-15, "{} vs {expected}", w.path_length(&p, &s));
        // Sphere +y, the segment crosses below the centre: the wrap goes over the top (not
        // mandatory: neither point is on the allowed side).
        let (p, s) = (v(-0.1, -0.01, 0.0), v(0.1, -0.01, 0.0));
        let WrapOutcome::Wrapped(free) = geometry(SPH, "all").wrap(&p, &s) else { panic!() };
        let WrapOutcome::Wrapped(w) = geometry(SPH, "+y").wrap(&p, &s) else { panic!() };
        assert!(free.t1[1] < 0.0 && free.t2[1] < 0.0);
        assert!(w.t1[1] > 0.0 && w.t2[1] > 0.0);
        assert!(w.surface_length > free.surface_length);
        // with p on the allowed side the same kind of wrap is mandatory
        let p_up = v(-0.1, 0.005, 0.0);
        assert!(matches!(geometry(SPH, "+y").wrap(&p_up, &s), WrapOutcome::Mandatory(w) if w.t1[1] > 0.0));
        // a quadrant never makes a sphere wrap a segment that misses it
        assert_eq!(geometry(SPH, "-y").wrap(&v(-0.1, 0.06, 0.0), &v(0.1, 0.06, 0.0)), WrapOutcome::NoWrap);
    }

    // ------------------------------------------------------------------------------------------
    // Against OpenSim 4.6 (tools/golden/gen_wrap_golden.py)

    struct GoldenRow {
        object: String,
        geometry: WrapGeometry,
        path_wraps: usize,
        p: V3,
        s: V3,
        length: f64,
        wrapped: Option<(f64, V3, V3)>,
    }

    fn golden_rows() -> Vec<GoldenRow> {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/golden/golden_wrap.csv");
        let text = std::fs::read_to_string(path).expect("golden_wrap.csv (tools/golden/gen_wrap_golden.py)");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("column {name}"));
        let f = |fields: &[&str], name: &str| -> f64 { fields[col(name)].parse().unwrap_or_else(|_| panic!("{name}")) };
        let v3 = |fields: &[&str], a: &str, b: &str, c: &str| V3::new(f(fields, a), f(fields, b), f(fields, c));
        lines
            .map(|line| {
                let fields: Vec<&str> = line.split(',').collect();
                let radius = f(&fields, "radius");
                let shape = match fields[col("shape")] {
                    "cylinder" => WrapShape::Cylinder { radius, length: f(&fields, "cylinder_length") },
                    "sphere" => WrapShape::Sphere { radius },
                    other => panic!("shape {other}"),
                };
                let quadrant = fields[col("quadrant")].parse().expect("quadrant");
                let wrapped = (fields[col("wrapped")] == "1").then(|| {
                    (f(&fields, "surface_length"), v3(&fields, "t1x", "t1y", "t1z"), v3(&fields, "t2x", "t2y", "t2z"))
                });
                GoldenRow {
                    object: fields[col("object")].to_string(),
                    geometry: WrapGeometry { shape, quadrant },
                    path_wraps: fields[col("path_wraps")].parse().expect("path_wraps"),
                    p: v3(&fields, "px", "py", "pz"),
                    s: v3(&fields, "sx", "sy", "sz"),
                    length: f(&fields, "path_length"),
                    wrapped,
                }
            })
            .collect()
    }

    #[test]
    fn matches_opensim_4_6() {
        let rows = golden_rows();
        assert!(rows.len() >= 250, "{} rows", rows.len());
        let (mut worst_length, mut worst_point, mut worst_surface) = (0.0_f64, 0.0_f64, 0.0_f64);
        let mut worst_row = 0;
        let (mut wrapped, mut inside, mut far_sphere, mut long_cylinder, mut refined) = (0, 0, 0, 0, 0);
        for (i, row) in rows.iter().enumerate() {
            let tangents = CylinderTangents::for_path(row.path_wraps);
            let outcome = row.geometry.wrap_with(&row.p, &row.s, tangents);
            let ours = outcome.segment_length(&row.p, &row.s);
            if tangents == CylinderTangents::Refined {
                let estimate = row.geometry.wrap(&row.p, &row.s).segment_length(&row.p, &row.s);
                refined += usize::from((estimate - ours).abs() > 1e-9);
            }
            let err = (ours - row.length).abs();
            assert!(err < 1e-9, "row {i} ({}): length {ours} vs OpenSim {} ({err:e})", row.object, row.length);
            if err > worst_length {
                worst_length = err;
                worst_row = i;
            }
            match (outcome.wrapped(), &row.wrapped) {
                (Some(w), Some((surface, t1, t2))) => {
                    wrapped += 1;
                    worst_point = worst_point.max((w.t1 - t1).amax()).max((w.t2 - t2).amax());
                    worst_surface = worst_surface.max((w.surface_length - surface).abs());
                    far_sphere += usize::from(*surface < 0.0);
                    long_cylinder += usize::from(*surface > 2.0 * PI * 0.046875);
                }
                (None, None) => inside += usize::from(outcome == WrapOutcome::InsideRadius),
                _ => panic!(
                    "row {i} ({}): decision {outcome:?} vs OpenSim wrapped = {}",
                    row.object,
                    row.wrapped.is_some()
                ),
            }
        }
        println!(
            "golden_wrap: {} rows, {wrapped} wrapped, {inside} inside; worst length {worst_length:.2e} m (row {worst_row}, {}), \
             tangent point {worst_point:.2e} m, surface {worst_surface:.2e} m; {far_sphere} far-side sphere \
             wraps (negative), {long_cylinder} cylinder wraps over a full turn, {refined} refined cylinder wraps \
             whose refinement changed the length",
            rows.len(),
            rows[worst_row].object
        );
        assert!(worst_point < 1e-9 && worst_surface < 1e-9);
        assert!(inside > 0 && wrapped > 100 && far_sphere > 0 && long_cylinder > 0 && refined > 10);
    }
}
