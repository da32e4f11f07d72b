//! The 3D scene on the CPU: forward kinematics, muscle paths and the vertices of one frame
//! (segments as capsules with the volume of their mass, a head on the trunk, muscles as bands
//! whose thickness follows their strength, coloured by activation, ground grid, support
//! polygon, ZMP, centre-of-mass projection, force arrows, the ghost of the original motion).
//!
//! Everything here is plain data, shared by the window's paint callback, the offscreen
//! `--screenshot` renderer and the criterion bench. Positions are in ground \[m\], Y up.

use std::sync::Arc;

use nalgebra::Vector3;
use sinew::model::{Data, Model, forward_kinematics, muscle_kinematics};

/// One vertex: position in ground \[m\], normal (zero: unlit) and RGBA colour (gamma space).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// Position in ground \[m\].
    pub pos: [f32; 3],
    /// Unit normal in ground, or zero for unlit geometry (lines, markers).
    pub normal: [f32; 3],
    /// Colour, RGBA in 0..1 (gamma space, written to the target as is).
    pub color: [f32; 4],
}

/// The vertices of one frame, by draw pass.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SceneBuffers {
    /// Opaque triangles (bones, arrows, markers).
    pub opaque: Vec<Vertex>,
    /// Translucent triangles, drawn after the opaque ones without depth writes (the ghost).
    pub translucent: Vec<Vertex>,
    /// Line list (grid, muscles, support polygon).
    pub lines: Vec<Vertex>,
}

impl SceneBuffers {
    /// Empties all lists, keeping their capacity (no allocation once warm).
    pub fn clear(&mut self) {
        self.opaque.clear();
        self.translucent.clear();
        self.lines.clear();
    }

    /// Total number of vertices.
    #[must_use]
    pub fn len(&self) -> usize {
        self.opaque.len() + self.translucent.len() + self.lines.len()
    }

    /// Whether there is nothing to draw.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A line segment `a → b`.
    pub fn line(&mut self, a: Vector3<f64>, b: Vector3<f64>, color: [f32; 4]) {
        self.lines.push(vertex(a, Vector3::zeros(), color));
        self.lines.push(vertex(b, Vector3::zeros(), color));
    }

    /// An arrow from `from` to `to` as a square prism with a pyramid head (opaque, lit).
    pub fn arrow(&mut self, from: Vector3<f64>, to: Vector3<f64>, radius: f64, color: [f32; 4]) {
        let d = to - from;
        let len = d.norm();
        if !(len.is_finite() && len > 1e-6) {
            return;
        }
        let axis = d / len;
        let (u, w) = basis(&axis);
        let head = (radius * 4.0).min(0.4 * len);
        let neck = to - axis * head;
        let corner = |c: &Vector3<f64>, k: usize, r: f64| {
            let ang = std::f64::consts::FRAC_PI_2 * k as f64;
            c + (u * ang.cos() + w * ang.sin()) * r
        };
        for k in 0..4 {
            let (a0, a1) = (corner(&from, k, radius), corner(&from, k + 1, radius));
            let (b0, b1) = (corner(&neck, k, radius), corner(&neck, k + 1, radius));
            let n = ((a0 + a1) * 0.5 - from).normalize();
            tri(&mut self.opaque, [a0, a1, b1], n, color);
            tri(&mut self.opaque, [a0, b1, b0], n, color);
            let (h0, h1) = (corner(&neck, k, radius * 2.2), corner(&neck, k + 1, radius * 2.2));
            let nh = ((h0 + h1) * 0.5 - neck).normalize() + axis * 0.5;
            tri(&mut self.opaque, [h0, h1, to], nh.normalize(), color);
        }
    }

    /// A footprint: a flat quad on the ground from `heel` to `toe`, `width` wide \[m\], seen
    /// from above and below.
    pub fn footprint(&mut self, heel: Vector3<f64>, toe: Vector3<f64>, width: f64, color: [f32; 4]) {
        let lift = Vector3::new(0.0, 0.003, 0.0);
        let along = toe - heel;
        let side = Vector3::new(-along.z, 0.0, along.x).try_normalize(1e-9).unwrap_or_else(Vector3::z) * (0.5 * width);
        let (back, front) = (heel - 0.03 * along.normalize() + lift, toe + 0.04 * along.normalize() + lift);
        let c = [back - side, back + side, front + side, front - side];
        for n in [Vector3::y(), -Vector3::y()] {
            let (a, b) = if n.y > 0.0 { (1, 3) } else { (3, 1) };
            tri(&mut self.opaque, [c[0], c[a], c[2]], n, color);
            tri(&mut self.opaque, [c[0], c[2], c[b]], n, color);
        }
    }

    /// A small octahedron marker at `p` of half-size `r` (unlit).
    pub fn marker(&mut self, p: Vector3<f64>, r: f64, color: [f32; 4]) {
        let axes = [Vector3::x() * r, Vector3::y() * r, Vector3::z() * r];
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    let n = Vector3::new(sx, sy, sz).normalize();
                    tri(&mut self.opaque, [p + axes[0] * sx, p + axes[1] * sy, p + axes[2] * sz], n, color);
                }
            }
        }
    }
}

fn vertex(p: Vector3<f64>, n: Vector3<f64>, color: [f32; 4]) -> Vertex {
    Vertex { pos: [p.x as f32, p.y as f32, p.z as f32], normal: [n.x as f32, n.y as f32, n.z as f32], color }
}

fn tri(out: &mut Vec<Vertex>, p: [Vector3<f64>; 3], n: Vector3<f64>, color: [f32; 4]) {
    for q in p {
        out.push(vertex(q, n, color));
    }
}

/// Two unit vectors completing `axis` to an orthonormal basis.
fn basis(axis: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u = axis.cross(&helper).normalize();
    (u, axis.cross(&u))
}

/// Colour of a muscle at activation `a` (0 idle blue-grey, 0.5 yellow, 1 red); also the legend.
#[must_use]
pub fn activation_color(a: f64) -> [f32; 4] {
    let a = a.clamp(0.0, 1.0) as f32;
    let idle = [0.45, 0.55, 0.75];
    let mid = [0.98, 0.85, 0.2];
    let hot = [0.9, 0.1, 0.1];
    let (c0, c1, t) = if a < 0.5 { (idle, mid, a * 2.0) } else { (mid, hot, a * 2.0 - 1.0) };
    [c0[0] + (c1[0] - c0[0]) * t, c0[1] + (c1[1] - c0[1]) * t, c0[2] + (c1[2] - c0[2]) * t, 1.0]
}

/// Bone colour.
pub const BONE: [f32; 4] = [0.86, 0.84, 0.78, 1.0];
/// A bone that moves differently from the original (the difference colouring) at full tint.
pub const DIFFERENCE: [f32; 4] = [0.95, 0.25, 0.6, 1.0];
/// Ghost (original motion) colour, translucent.
pub const GHOST: [f32; 4] = [0.55, 0.75, 1.0, 0.28];
/// Ground-reaction arrow colour.
pub const GRF: [f32; 4] = [0.2, 0.8, 0.3, 1.0];
/// Elastic-band arrow colour.
pub const BAND: [f32; 4] = [0.85, 0.3, 0.85, 1.0];
/// ZMP marker colour.
pub const ZMP: [f32; 4] = [1.0, 0.25, 0.2, 1.0];
/// Centre-of-mass projection colour.
pub const COM: [f32; 4] = [1.0, 0.85, 0.1, 1.0];
/// Support polygon colour.
pub const SUPPORT: [f32; 4] = [0.1, 0.9, 0.5, 1.0];

/// Balance overlay of one frame (computed by the facade, drawn here).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overlay {
    /// Support polygon vertices `(x, z)` on the ground \[m\].
    pub support: Vec<[f64; 2]>,
    /// Zero moment point on the ground \[m\].
    pub zmp: Option<[f64; 3]>,
    /// Centre of mass in ground \[m\] (drawn with its ground projection).
    pub com: Option<[f64; 3]>,
    /// Total ground reaction \[N\], drawn at the ZMP (or the CoM projection).
    pub grf: Option<[f64; 3]>,
    /// Elastic bands: `(attachment in ground [m], force on the body [N])`.
    pub bands: Vec<([f64; 3], [f64; 3])>,
}

/// Arrow length per newton \[m/N\] (body weight ≈ 0.75 m).
pub const FORCE_SCALE: f64 = 1.0e-3;

/// Capsule mesh of one body in its own frame: triangle positions and normals.
#[derive(Debug, Clone, Default)]
struct BoneMesh {
    /// The segment with its volume (muscles hidden, and the ghost).
    points: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// The limbs as bones, [`BONE_FRACTION`] of that radius, for drawing under the muscle
    /// bands (which then give the limbs their volume); the trunk, neck and head as above.
    thin: Vec<(Vector3<f64>, Vector3<f64>)>,
}

/// Under the muscle bands a limb segment is drawn at this fraction of its volume's radius.
const BONE_FRACTION: f64 = 0.35;

/// Builds a frame's vertices for one model: owns the model's kinematics workspace and the
/// bodies' capsule meshes (built once per model).
pub struct SkeletonScene {
    model: Arc<Model>,
    data: Data,
    v: Vec<f64>,
    bones: Vec<BoneMesh>,
    tint: Vec<f32>,
    /// Each muscle's band radius at full strength \[m\] ([`muscle_radius`]).
    full_radius: Vec<f64>,
    /// The radii drawn: `full_radius` times the square root of the strength set.
    radius: Vec<f64>,
    /// Whether [`SkeletonScene::add`] draws the muscles.
    muscles: bool,
}

/// Specific tension for the muscles' drawn thickness \[Pa\]: a muscle of peak force `F₀` has
/// the physiological cross-section `F₀ / σ` (σ ≈ 0.25 MPa, within the 0.2–0.35 MPa measured;
/// e.g. Maganaris 2001), drawn at half its equivalent radius so the bands do not hide the bones.
const SPECIFIC_TENSION: f64 = 250e3;

/// The drawn radius of a muscle band of peak force `f0` \[N\] at `strength` (1 = unchanged)
/// \[m\]: half the radius of a circle of area `strength · f0 / σ` (σ = 0.25 MPa), at
/// least 2 mm. A muscle at a fifth of its strength is drawn at 45 % of its thickness.
#[must_use]
pub fn muscle_radius(f0: f64, strength: f64) -> f64 {
    (0.5 * (f0.max(0.0) * strength.max(0.0) / (std::f64::consts::PI * SPECIFIC_TENSION)).sqrt()).max(0.002)
}

impl SkeletonScene {
    /// Prepares `model`: capsules from each body's origin toward its children's joints (or
    /// through its centre of mass for a leaf), measured in the default pose.
    #[must_use]
    pub fn new(model: Arc<Model>) -> Self {
        let mut data = Data::new(&model);
        let q = model.default_q();
        forward_kinematics(&model, &mut data, q.as_slice());
        let bones = (0..model.bodies().len())
            .map(|b| {
                if b == 0 {
                    BoneMesh::default()
                } else {
                    BoneMesh {
                        points: bone_mesh(&model, &data, b, 1.0),
                        thin: bone_mesh(&model, &data, b, BONE_FRACTION),
                    }
                }
            })
            .collect();
        let v = vec![0.0; model.nv()];
        let tint = vec![0.0; model.bodies().len()];
        let full_radius: Vec<f64> =
            model.muscles().iter().map(|m| muscle_radius(m.hill.max_isometric_force, 1.0)).collect();
        let radius = full_radius.clone();
        Self { model, data, v, bones, tint, full_radius, radius, muscles: true }
    }

    /// The muscles' strength factors for the next [`SkeletonScene::add`] (`nm`, 1 = unchanged;
    /// a shorter slice leaves the rest at 1): their bands are drawn thinner, with the radius of
    /// the cross-section left. No allocation.
    pub fn set_strength(&mut self, strength: &[f64]) {
        for (m, r) in self.radius.iter_mut().enumerate() {
            let s = strength.get(m).copied().unwrap_or(1.0);
            *r = if s == 1.0 {
                self.full_radius[m]
            } else {
                muscle_radius(self.model.muscles()[m].hill.max_isometric_force, s)
            };
        }
    }

    /// Whether the next [`SkeletonScene::add`] draws the muscles (default `true`).
    pub fn show_muscles(&mut self, show: bool) {
        self.muscles = show;
    }

    /// The band radius of each muscle in the next [`SkeletonScene::add`] \[m\].
    #[must_use]
    pub fn muscle_radii(&self) -> &[f64] {
        &self.radius
    }

    /// Tints each body by how far its joint's rotations at `q` are from `reference` (both
    /// `nq`, the same model): the largest difference of the joint's rotational coordinates over
    /// `full` \[rad\], capped at 1 (translations are left out). No allocation.
    pub fn tint_by_difference(&mut self, q: &[f64], reference: &[f64], full: f64) {
        let model = &*self.model;
        self.tint.iter_mut().for_each(|t| *t = 0.0);
        for joint in model.joints() {
            let mut w: f64 = 0.0;
            for c in joint.q_start..joint.q_start + joint.nq {
                if model.coordinates()[c].motion_type == sinew::model::spec::MotionType::Rotational {
                    w = w.max((q[c] - reference[c]).abs() / full);
                }
            }
            #[allow(clippy::cast_possible_truncation)]
            let w = w.min(1.0) as f32;
            self.tint[joint.child.index()] = w;
        }
    }

    /// The tint per body (0 to 1) of the next [`SkeletonScene::add`].
    #[must_use]
    pub fn tint(&self) -> &[f32] {
        &self.tint
    }

    /// How much each body's bone is tinted toward [`DIFFERENCE`] in the next (non-ghost)
    /// [`SkeletonScene::add`], 0 to 1 per body (zeros: the bone colour). Shorter slices leave
    /// the rest untinted.
    pub fn set_tint(&mut self, tint: &[f32]) {
        for (t, v) in self.tint.iter_mut().zip(tint.iter().chain(std::iter::repeat(&0.0))) {
            *t = v.clamp(0.0, 1.0);
        }
    }

    /// The model.
    #[must_use]
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// Kinematics of the last [`SkeletonScene::add`].
    #[must_use]
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// Adds the body at `q` (`nq`): capsules (opaque, or translucent for a `ghost`) and, unless
    /// a ghost, every muscle as a polyline through its active path points, coloured by
    /// `activations` (`nm`; `None` draws them idle). `offset` shifts everything \[m\].
    ///
    /// # Panics
    /// If `q` or `activations` have the wrong length.
    pub fn add(
        &mut self,
        out: &mut SceneBuffers,
        q: &[f64],
        activations: Option<&[f64]>,
        offset: Vector3<f64>,
        ghost: bool,
    ) {
        let model = &*self.model;
        if ghost {
            forward_kinematics(model, &mut self.data, q);
        } else {
            muscle_kinematics(model, &mut self.data, q, &self.v);
        }
        // Bones.
        let target = if ghost { &mut out.translucent } else { &mut out.opaque };
        for (b, mesh) in self.bones.iter().enumerate().skip(1) {
            let color = if ghost {
                GHOST
            } else {
                let w = self.tint[b];
                std::array::from_fn(|i| BONE[i] * (1.0 - w) + DIFFERENCE[i] * w)
            };
            let pose = &self.data.world_from_body[b];
            let r = pose.rotation.matrix();
            let t = pose.translation.vector + offset;
            let points = if self.muscles && !ghost { &mesh.thin } else { &mesh.points };
            for (p, n) in points {
                target.push(vertex(r * p + t, r * n, color));
            }
        }
        if ghost {
            return;
        }
        if !self.muscles {
            return;
        }
        // Muscles through their active path points, as bands.
        if let Some(a) = activations {
            assert_eq!(a.len(), model.nmuscles(), "one activation per muscle");
        }
        for (m, muscle) in model.muscles().iter().enumerate() {
            let color = activation_color(activations.map_or(0.0, |a| a[m]));
            let radius = self.radius[m];
            let mut prev: Option<Vector3<f64>> = None;
            // A wrapped path runs through its tangent points (the arc between two drawn as its
            // chord).
            if !self.data.wrapped_path[m].is_empty() {
                for n in &self.data.wrapped_path[m] {
                    let p = n.position + offset;
                    if let Some(a) = prev {
                        band(&mut out.opaque, a, p, radius, color);
                    }
                    prev = Some(p);
                }
                continue;
            }
            for i in muscle.points.clone() {
                if !self.data.point_active[i] {
                    continue;
                }
                let p = self.data.point_in_world[i] + offset;
                if let Some(a) = prev {
                    band(&mut out.opaque, a, p, radius, color);
                }
                prev = Some(p);
            }
        }
    }

    /// Ground position of the pelvis (body 1) after the last [`SkeletonScene::add`] \[m\].
    #[must_use]
    pub fn root_position(&self) -> Vector3<f64> {
        self.data.world_from_body.get(1).map_or_else(Vector3::zeros, |p| p.translation.vector)
    }
}

/// A muscle band from `a` to `b`: a lit hexagonal prism of `radius` \[m\] (12 triangles).
fn band(out: &mut Vec<Vertex>, a: Vector3<f64>, b: Vector3<f64>, radius: f64, color: [f32; 4]) {
    let d = b - a;
    let len = d.norm();
    if len < 1e-9 {
        return;
    }
    let (u, w) = basis(&(d / len));
    const SIDES: usize = 6;
    let ring = |k: usize| {
        let ang = std::f64::consts::TAU * k as f64 / SIDES as f64;
        u * ang.cos() + w * ang.sin()
    };
    for k in 0..SIDES {
        let (n0, n1) = (ring(k), ring(k + 1));
        let (a0, a1, b0, b1) = (a + n0 * radius, a + n1 * radius, b + n0 * radius, b + n1 * radius);
        for (p, n) in [(a0, n0), (a1, n1), (b1, n1), (a0, n0), (b1, n1), (b0, n0)] {
            out.push(vertex(p, n, color));
        }
    }
}

/// Density of the drawn segments \[kg/m³\] (a body is about as dense as water).
const SEGMENT_DENSITY: f64 = 1000.0;

/// Names of bodies that are the trunk (it gets a head unless the model has one).
fn is_trunk(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    ["torso", "thorax", "trunk", "hat"].iter().any(|t| n == *t || n.starts_with(&format!("{t}_")))
}

/// A segment's mesh in the body frame: a capsule from its origin toward its children's joints
/// (or through twice its centre of mass for a leaf) whose radius gives a cylinder of the
/// segment's mass at [`SEGMENT_DENSITY`] (between 1.5 and 13 cm, at most 0.45 of its length;
/// times `limb_fraction` for any segment but the trunk, at least 1.2 cm), measured in the
/// default pose. A trunk (`torso`, `thorax`, ...) ends at shoulder height
/// (its children's joints, or 0.58 of twice its centre of mass for a leaf: gait2392's HAT)
/// and carries a neck and a head (centre 1.62 times that height, radius 0.27 of it: for
/// gait2392's 1.8 m body 0.60 m above the lumbar joint and 0.10 m) unless the model has a head
/// of its own; a body whose children sit far apart side
/// to side (a pelvis, a torso with arms) gets a bar between its outermost children.
fn bone_mesh(model: &Model, data: &Data, b: usize, limb_fraction: f64) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let inv = data.world_from_body[b].inverse();
    let body = &model.bodies()[b];
    let children: Vec<Vector3<f64>> = model
        .joints()
        .iter()
        .filter(|j| j.parent.index() == b)
        .map(|j| (inv * nalgebra::Point3::from(data.world_from_body[j.child.index()].translation.vector)).coords)
        .collect();
    let trunk = is_trunk(&body.name);
    let mut end = if children.is_empty() {
        body.mass_center * 2.0
    } else {
        let n = children.len() as f64;
        children.iter().sum::<Vector3<f64>>() / n
    };
    if trunk && children.is_empty() {
        end *= 0.58;
    }
    let len = end.norm();
    let radius = (body.mass / (SEGMENT_DENSITY * std::f64::consts::PI * len.max(0.05)))
        .sqrt()
        .clamp(0.015, 0.13)
        .min((0.45 * len).max(0.015));
    let radius = if trunk { radius } else { (radius * limb_fraction).max(0.012) };
    let mut points = capsule(Vector3::zeros(), end, radius);
    if trunk && !model.bodies().iter().any(|o| o.name.to_ascii_lowercase().contains("head")) && len > 1e-3 {
        let head = end * 1.62;
        points.extend(capsule(end, end * 1.4, 0.3 * radius));
        points.extend(capsule(head, head, 0.27 * len));
    }
    // A girdle: a body whose children sit far apart side to side gets a bar between its
    // outermost children, so that the legs hang from hips and the arms from shoulders.
    if children.len() >= 2 {
        let (lo, hi) = children.iter().fold((children[0], children[0]), |(lo, hi), c| {
            (if c.z < lo.z { *c } else { lo }, if c.z > hi.z { *c } else { hi })
        });
        if hi.z - lo.z > GIRDLE_WIDTH {
            points.extend(capsule(lo, hi, (0.5 * radius).max(0.03 * limb_fraction.sqrt())));
        }
    }
    points
}

/// The smallest side-to-side spread of a body's child joints \[m\] for a girdle bar.
const GIRDLE_WIDTH: f64 = 0.1;

/// The triangles (position, normal; body frame) of a capsule of `radius` from `from` to `to`.
fn capsule(from: Vector3<f64>, to: Vector3<f64>, radius: f64) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let end = to - from;
    let len = end.norm();
    let axis = if len > 1e-6 { end / len } else { Vector3::new(0.0, -1.0, 0.0) };
    let (u, w) = basis(&axis);
    let mut points = Vec::new();
    const SEG: usize = 10;
    const RINGS: usize = 3;
    // Rings of the capsule from the bottom pole to the top pole: (centre along the axis, radius, normal axial part).
    let mut rings: Vec<(f64, f64, f64)> = Vec::new();
    for k in 0..=RINGS {
        let phi = std::f64::consts::FRAC_PI_2 * (1.0 - k as f64 / RINGS as f64);
        rings.push((-radius * phi.sin(), radius * phi.cos(), -phi.sin()));
    }
    for k in 0..=RINGS {
        let phi = std::f64::consts::FRAC_PI_2 * (k as f64 / RINGS as f64);
        rings.push((len + radius * phi.sin(), radius * phi.cos(), phi.sin()));
    }
    let at = |ring: (f64, f64, f64), s: usize| {
        let ang = std::f64::consts::TAU * s as f64 / SEG as f64;
        let radial = u * ang.cos() + w * ang.sin();
        let axial_n = ring.2;
        let n = (radial * (1.0 - axial_n * axial_n).max(0.0).sqrt() + axis * axial_n).normalize();
        (from + axis * ring.0 + radial * ring.1, n)
    };
    for r in 0..rings.len() - 1 {
        for s in 0..SEG {
            let a0 = at(rings[r], s);
            let a1 = at(rings[r], s + 1);
            let b0 = at(rings[r + 1], s);
            let b1 = at(rings[r + 1], s + 1);
            points.extend_from_slice(&[a0, a1, b1, a0, b1, b0]);
        }
    }
    points
}

/// Adds the ground grid: 0.5 m cells over `x ∈ [x0, x1]`, `z ∈ [-3, 3]`, with a darker axis.
pub fn add_grid(out: &mut SceneBuffers, x0: f64, x1: f64) {
    let color = [0.45, 0.47, 0.5, 1.0];
    let axis = [0.65, 0.3, 0.3, 1.0];
    let (z0, z1) = (-3.0, 3.0);
    let step = 0.5;
    let (i0, i1) = ((x0 / step).floor() as i64, (x1 / step).ceil() as i64);
    for i in i0..=i1 {
        let x = i as f64 * step;
        out.line(Vector3::new(x, 0.0, z0), Vector3::new(x, 0.0, z1), if i == 0 { axis } else { color });
    }
    for k in -6..=6 {
        let z = f64::from(k) * step;
        let c = if k == 0 { axis } else { color };
        out.line(Vector3::new(i0 as f64 * step, 0.0, z), Vector3::new(i1 as f64 * step, 0.0, z), c);
    }
}

/// Adds the balance overlay: support polygon, ZMP, CoM and its projection, force arrows.
pub fn add_overlay(out: &mut SceneBuffers, overlay: &Overlay, offset: Vector3<f64>) {
    let lift = Vector3::new(0.0, 0.004, 0.0) + offset;
    let n = overlay.support.len();
    for k in 0..n {
        let a = overlay.support[k];
        let b = overlay.support[(k + 1) % n];
        out.line(Vector3::new(a[0], 0.0, a[1]) + lift, Vector3::new(b[0], 0.0, b[1]) + lift, SUPPORT);
    }
    let com = overlay.com.map(Vector3::from);
    if let Some(c) = com {
        let ground = Vector3::new(c.x, 0.0, c.z) + lift;
        out.marker(ground, 0.02, COM);
        out.marker(c + offset, 0.025, COM);
        out.line(c + offset, ground, COM);
    }
    let zmp = overlay.zmp.map(Vector3::from);
    if let Some(z) = zmp {
        out.marker(z + lift, 0.025, ZMP);
    }
    if let Some(f) = overlay.grf {
        let origin = zmp.or_else(|| com.map(|c| Vector3::new(c.x, 0.0, c.z)));
        if let Some(o) = origin {
            out.arrow(o + lift, o + lift + clamp_len(Vector3::from(f) * FORCE_SCALE, 1.2), 0.008, GRF);
        }
    }
    for (p, f) in &overlay.bands {
        let p = Vector3::from(*p) + offset;
        out.arrow(p, p + clamp_len(Vector3::from(*f) * FORCE_SCALE * 4.0, 1.2), 0.006, BAND);
    }
}

/// `v` shortened to at most `max` \[m\] (arrows of huge forces stay on screen).
fn clamp_len(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max { v * (max / n) } else { v }
}
