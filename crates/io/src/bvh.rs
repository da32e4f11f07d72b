//! Biovision hierarchy (`.bvh`) motion capture: reading, writing, and forward kinematics on the
//! file's own skeleton.
//!
//! The format: a `HIERARCHY` section with one or more `ROOT` joints, each a `{ … }` block
//! holding an `OFFSET x y z` (from the parent joint, in file length units), a
//! `CHANNELS n c₁ … cₙ` line (0–6 of `Xposition Yposition Zposition Xrotation Yrotation
//! Zrotation`, in any order), child `JOINT` blocks and at most one `End Site { OFFSET x y z }`;
//! then a `MOTION` section: `Frames: N`, `Frame Time: dt` (seconds) and `N` lines holding every
//! joint's channel values in file order (positions in file units, rotations in degrees).
//!
//! Kinematics ([`Bvh::joint_transforms`]), in file units and file axes:
//! `G_joint = G_parent · T(t) · R_local`, with `R_local` the product of the joint's rotation
//! channels in the order listed (so `Zrotation Yrotation Xrotation` gives `Rz·Ry·Rx` on column
//! vectors: X is applied first), and `t` the OFFSET, except that an axis with a position channel
//! takes that channel's value instead (a root with three position channels is at
//! `T(position) · R`, whatever its OFFSET). Roots have `G_parent = I`.
//!
//! The CMU clips in `shared/data/mocap/` (see its `SOURCES.md`) use Z Y X rotation channels
//! everywhere, Y up, 1 unit = [`CMU_METRES_PER_UNIT`] m, and a synthetic T-pose as frame 0 that
//! motion processing should skip.
//!
//! ```
//! use std::path::Path;
//! use sinew_io::bvh::{Channel, bvh_to_string, parse_bvh};
//!
//! let text = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition \
//!             Zrotation Yrotation Xrotation\n\tJOINT Knee\n\t{\n\t\tOFFSET 0 -10 0\n\t\tCHANNELS 1 \
//!             Xrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 -10 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\n\
//!             Frame Time: .0083333\n0 20 0 0 0 0 0\n0 20 0 0 0 0 90\n";
//! let bvh = parse_bvh(text, Path::new("leg.bvh")).unwrap();
//! assert_eq!(bvh.joints[1].channels, [Channel::Xrotation]);
//! assert_eq!(bvh.joints[1].first_channel, 6);
//! // Frame 1 turns the knee by +90° about X (right-handed): the shank swings from −Y to −Z.
//! let foot = bvh.end_site_position(1, 1).unwrap();
//! assert!((foot[1] - 10.0).abs() < 1e-12 && (foot[2] + 10.0).abs() < 1e-12);
//! assert_eq!(parse_bvh(&bvh_to_string(&bvh), Path::new("copy.bvh")).unwrap(), bvh);
//! ```

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};

use crate::ImportError;

/// Metres per length unit in the CMU motion-capture BVH files (`:units length 0.45` in the
/// ASF: 1 unit = 1/0.45 in = 0.0254/0.45 m ≈ 0.056444 m).
pub const CMU_METRES_PER_UNIT: f64 = 0.0254 / 0.45;

/// The most channels a joint can have (three positions and three rotations).
pub const MAX_CHANNELS_PER_JOINT: usize = 6;

/// The most frame lines a BVH file may hold: 2²² = 4 194 304, over 9 hours at 120 Hz. Frames
/// are stored as they are read (the `Frames: N` count sizes nothing); this bounds the memory of
/// a file of many tiny frame lines.
pub const MAX_FRAMES: usize = 1 << 22;

/// The most joints a BVH hierarchy may have (2²⁰; real skeletons have tens to a few hundred).
pub const MAX_JOINTS: usize = 1 << 20;

/// One animated degree of freedom of a joint, as named in a `CHANNELS` line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Translation along the parent's x axis \[file units\].
    Xposition,
    /// Translation along the parent's y axis \[file units\].
    Yposition,
    /// Translation along the parent's z axis \[file units\].
    Zposition,
    /// Rotation about the local x axis \[deg\], right-handed.
    Xrotation,
    /// Rotation about the local y axis \[deg\], right-handed.
    Yrotation,
    /// Rotation about the local z axis \[deg\], right-handed.
    Zrotation,
}

impl Channel {
    /// All channels, positions first.
    pub const ALL: [Channel; 6] = [
        Channel::Xposition,
        Channel::Yposition,
        Channel::Zposition,
        Channel::Xrotation,
        Channel::Yrotation,
        Channel::Zrotation,
    ];

    /// The name used in `CHANNELS` lines, e.g. `Zrotation`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// The channel named `name` (ASCII case-insensitive, so `XROTATION` works too).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Channel> {
        Channel::ALL.into_iter().find(|c| c.name().eq_ignore_ascii_case(name))
    }

    /// The axis: 0 for x, 1 for y, 2 for z.
    #[must_use]
    pub fn axis(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }

    /// Whether this is a rotation channel (value in degrees) rather than a position channel
    /// (value in file length units).
    #[must_use]
    pub fn is_rotation(self) -> bool {
        matches!(self, Channel::Xrotation | Channel::Yrotation | Channel::Zrotation)
    }
}

impl std::fmt::Display for Channel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One joint of a BVH skeleton (a `ROOT` or `JOINT` block).
#[derive(Debug, Clone, PartialEq)]
pub struct BvhJoint {
    /// The joint's name, unique in the file (non-empty, no line breaks).
    pub name: String,
    /// Index of the parent joint in [`Bvh::joints`] (always smaller than this joint's index);
    /// `None` for a root.
    pub parent: Option<usize>,
    /// The joint's origin in the parent joint's frame \[file units\] (the `OFFSET` line). Zero
    /// for joints that sit on their parent.
    pub offset: [f64; 3],
    /// The joint's channels in file order (0 to [`MAX_CHANNELS_PER_JOINT`], each at most once).
    pub channels: Vec<Channel>,
    /// Index of the first of this joint's values in a frame row of [`Bvh::frames`]; channel `k`
    /// is at `first_channel + k`.
    pub first_channel: usize,
    /// The `End Site` offset in this joint's frame \[file units\], if the joint has one (a segment
    /// tip such as a toe or the top of the head).
    pub end_site: Option<[f64; 3]>,
}

/// A BVH file: a skeleton and its motion.
///
/// Invariants (the parser guarantees them; code that builds or edits a `Bvh` must keep them):
/// joint names are unique, non-empty and free of line breaks; a parent comes before its
/// children; the joints' channel ranges `first_channel .. first_channel + channels.len()` tile
/// `0 .. channel_count()`; every frame row has [`Bvh::channel_count`] finite values; and
/// `frame_time` is finite and positive.
#[derive(Debug, Clone)]
pub struct Bvh {
    /// The joints, parents before children, in file (depth-first) order.
    pub joints: Vec<BvhJoint>,
    /// Time between frames \[s\] (`Frame Time:`), finite and > 0; frame `k` is at
    /// `t = k · frame_time`.
    pub frame_time: f64,
    /// One row per frame, each with all channel values in file order: positions in file units,
    /// rotations in degrees. Dimension: frames × [`Bvh::channel_count`].
    pub frames: Vec<Vec<f64>>,
    /// The file line (1-based) of each frame, for messages about a frame; empty for a clip
    /// built in memory.
    pub frame_lines: Vec<usize>,
}

/// Two clips are equal when their skeletons, frame times and frames are (where their frames
/// stood in a file does not count).
impl PartialEq for Bvh {
    fn eq(&self, other: &Self) -> bool {
        self.joints == other.joints && self.frame_time == other.frame_time && self.frames == other.frames
    }
}

/// A joint's pose in the file's world frame, in file units and file axes:
/// `point_in_world = rotation · point_in_joint + origin`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BvhPose {
    /// The joint frame's orientation in the world, row-major (`rotation[i][j]` is row `i`,
    /// column `j`); its columns are the joint's axes in world coordinates.
    pub rotation: [[f64; 3]; 3],
    /// The joint's origin (the joint centre) in the world \[file units\].
    pub origin: [f64; 3],
}

impl BvhPose {
    /// The world frame itself.
    pub const IDENTITY: BvhPose = BvhPose { rotation: IDENTITY, origin: [0.0; 3] };

    /// `point` (in this joint's frame, file units) in the world \[file units\].
    #[must_use]
    pub fn transform_point(&self, point: [f64; 3]) -> [f64; 3] {
        add(mat_vec(&self.rotation, point), self.origin)
    }

    /// The same pose as a nalgebra isometry (`world_from_joint`).
    #[must_use]
    pub fn world_from_joint(&self) -> IsometryMatrix3<f64> {
        let r = &self.rotation;
        let m = Matrix3::new(r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2]);
        IsometryMatrix3::from_parts(Translation3::from(Vector3::from(self.origin)), Rotation3::from_matrix_unchecked(m))
    }
}

impl Bvh {
    /// Number of values in each frame row (the sum of the joints' channel counts).
    #[must_use]
    pub fn channel_count(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// Index in [`Bvh::joints`] of the joint named `name` (exact match).
    #[must_use]
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Index into a frame row of joint `joint`'s `channel`, if the joint has that channel.
    ///
    /// # Panics
    /// If `joint` is out of range.
    #[must_use]
    pub fn channel_index(&self, joint: usize, channel: Channel) -> Option<usize> {
        let j = &self.joints[joint];
        j.channels.iter().position(|&c| c == channel).map(|k| j.first_channel + k)
    }

    /// The time of the last frame \[s\], with frame 0 at t = 0: `(frames − 1) · frame_time`
    /// (0 for fewer than two frames). For the CMU clips, whose frame 0 is a synthetic T-pose,
    /// this is also the length of the captured motion (frames 1 … N−1, one frame time each).
    #[must_use]
    pub fn duration(&self) -> f64 {
        // Frame counts are far below 2^53, so the conversion is exact.
        let n = self.frames.len().saturating_sub(1) as f64;
        n * self.frame_time
    }

    /// Forward kinematics: every joint's pose in the world at frame `frame`, in file units and
    /// axes, written into `out` (cleared first, then one pose per joint, indexed like
    /// [`Bvh::joints`]). Allocation-free when `out` already has the capacity.
    ///
    /// `G_joint = G_parent · T(t) · R_local`, with `R_local` the rotation channels composed in
    /// file order (`Zrotation Yrotation Xrotation` → `Rz·Ry·Rx`, X applied first) and `t` the
    /// OFFSET with each position channel replacing its axis (see the module docs).
    ///
    /// # Panics
    /// If `frame` is out of range, or the `Bvh` breaks its invariants (a parent after its
    /// child, a row too short for a joint's channels).
    pub fn joint_transforms(&self, frame: usize, out: &mut Vec<BvhPose>) {
        assert!(frame < self.frames.len(), "Bvh::joint_transforms: frame {frame} of {}", self.frames.len());
        let row = &self.frames[frame];
        out.clear();
        for (i, joint) in self.joints.iter().enumerate() {
            let (rotation, translation) = local_transform(joint, row);
            let pose = match joint.parent {
                None => BvhPose { rotation, origin: translation },
                Some(p) => {
                    assert!(p < i, "Bvh: joint `{}` must come after its parent", joint.name);
                    let parent = &out[p];
                    BvhPose {
                        rotation: mat_mul(&parent.rotation, &rotation),
                        origin: parent.transform_point(translation),
                    }
                }
            };
            out.push(pose);
        }
    }

    /// Where joint `joint`'s End Site is in the world at frame `frame` \[file units\], or `None`
    /// if the joint has no End Site. Walks up the chain to the root; allocates nothing.
    ///
    /// # Panics
    /// If `frame` or `joint` is out of range, or the `Bvh` breaks its invariants.
    #[must_use]
    pub fn end_site_position(&self, frame: usize, joint: usize) -> Option<[f64; 3]> {
        let site = self.joints[joint].end_site?;
        Some(self.point_in_world(frame, joint, site))
    }

    /// `point` given in joint `joint`'s frame \[file units\], in the world at frame `frame`
    /// \[file units\]. Walks up the chain to the root; allocates nothing.
    ///
    /// # Panics
    /// If `frame` or `joint` is out of range, or the `Bvh` breaks its invariants.
    #[must_use]
    pub fn point_in_world(&self, frame: usize, joint: usize, point: [f64; 3]) -> [f64; 3] {
        assert!(frame < self.frames.len(), "Bvh::point_in_world: frame {frame} of {}", self.frames.len());
        let row = &self.frames[frame];
        let mut p = point;
        let mut j = Some(joint);
        // p ← T(t) · R_local · p, from the joint up to its root.
        while let Some(i) = j {
            let joint = &self.joints[i];
            let (rotation, translation) = local_transform(joint, row);
            p = add(mat_vec(&rotation, p), translation);
            if let Some(parent) = joint.parent {
                assert!(parent < i, "Bvh: joint `{}` must come after its parent", joint.name);
            }
            j = joint.parent;
        }
        p
    }
}

/// A joint's `R_local` and translation `t` (see [`Bvh::joint_transforms`]) from a frame row.
fn local_transform(joint: &BvhJoint, row: &[f64]) -> ([[f64; 3]; 3], [f64; 3]) {
    let values = &row[joint.first_channel..joint.first_channel + joint.channels.len()];
    let mut rotation = IDENTITY;
    let mut translation = joint.offset;
    for (&channel, &v) in joint.channels.iter().zip(values) {
        if channel.is_rotation() {
            rotation = mat_mul(&rotation, &axis_rotation(channel.axis(), v.to_radians()));
        } else {
            translation[channel.axis()] = v;
        }
    }
    (rotation, translation)
}

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The right-handed rotation by `angle` \[rad\] about coordinate axis `axis` (0, 1, 2).
fn axis_rotation(axis: usize, angle: f64) -> [[f64; 3]; 3] {
    let (s, c) = angle.sin_cos();
    match axis {
        0 => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        1 => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        _ => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    }
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

fn mat_vec(a: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Reads a `.bvh` file (a regular file of at most [`crate::MAX_INPUT_BYTES`]).
///
/// # Errors
/// [`ImportError::Io`] if the file cannot be read (or is not UTF-8), [`ImportError::NotAFile`]
/// / [`ImportError::TooLarge`] as [`crate::read_text`], otherwise as [`parse_bvh`].
pub fn read_bvh(path: &Path) -> Result<Bvh, ImportError> {
    let text = crate::read_text(path, crate::MAX_INPUT_BYTES)?;
    parse_bvh(&text, path)
}

/// Writes `bvh` to `path` in the format of [`bvh_to_string`], atomically
/// ([`crate::write_atomic`]). The clip is checked first, so this never panics.
///
/// # Errors
/// [`ImportError::InvalidData`] naming the file (and the joint channel, frame and value where
/// they apply) for a clip that breaks the [`Bvh`] invariants: a NaN or infinite value or
/// offset, a `frame_time` that is not finite and positive, a frame row of the wrong length,
/// channel ranges that do not tile the row, a repeated channel or more than
/// [`MAX_CHANNELS_PER_JOINT`], a parent not before its child, or a joint name that is empty,
/// repeated, or would not read back (line breaks, braces, runs of spaces). Nothing is written
/// then. [`ImportError::Io`] if the file cannot be written.
pub fn write_bvh(bvh: &Bvh, path: &Path) -> Result<(), ImportError> {
    check_writable(bvh, path)?;
    crate::write_atomic(path, bvh_to_string(bvh).as_bytes())
}

/// The [`Bvh`] invariants that [`bvh_to_string`] and [`parse_bvh`] rely on.
fn check_writable(bvh: &Bvh, path: &Path) -> Result<(), ImportError> {
    let invalid = |column: Option<String>, row: Option<usize>, value: Option<f64>, message: String| {
        ImportError::InvalidData { path: Some(path.to_owned()), column, row, value, message }
    };
    if !(bvh.frame_time.is_finite() && bvh.frame_time > 0.0) {
        return Err(invalid(None, None, Some(bvh.frame_time), "the frame time must be finite and positive".to_owned()));
    }
    let n = bvh.channel_count();
    let mut covered = vec![false; n];
    let mut names = HashMap::with_capacity(bvh.joints.len());
    for (i, joint) in bvh.joints.iter().enumerate() {
        let name = &joint.name;
        let readable = !name.is_empty()
            && !name.contains(['{', '}'])
            && name.split_whitespace().collect::<Vec<_>>().join(" ") == *name;
        if !readable {
            return Err(invalid(
                Some(name.clone()),
                None,
                None,
                format!(
                    "joint {i}: the name `{}` is empty or would not read back (line breaks, braces, \
                     or spaces other than single ones between words)",
                    name.escape_debug()
                ),
            ));
        }
        if let Some(other) = names.insert(name.as_str(), i) {
            return Err(invalid(Some(name.clone()), None, None, format!("joints {other} and {i} have the same name")));
        }
        if joint.parent.is_some_and(|p| p >= i) {
            return Err(invalid(Some(name.clone()), None, None, format!("joint {i} does not come after its parent")));
        }
        if let Some(v) = joint.offset.iter().chain(joint.end_site.iter().flatten()).find(|v| !v.is_finite()) {
            return Err(invalid(Some(name.clone()), None, Some(*v), "an OFFSET value is NaN or infinite".to_owned()));
        }
        if joint.channels.len() > MAX_CHANNELS_PER_JOINT
            || joint.channels.iter().enumerate().any(|(k, c)| joint.channels[..k].contains(c))
        {
            return Err(invalid(
                Some(name.clone()),
                None,
                None,
                format!("more than {MAX_CHANNELS_PER_JOINT} channels, or a channel listed twice"),
            ));
        }
        let range = joint.first_channel..joint.first_channel.saturating_add(joint.channels.len());
        if range.end > n || covered[range.clone()].iter().any(|&c| c) {
            return Err(invalid(
                Some(name.clone()),
                None,
                None,
                format!(
                    "channels {}..{} overlap another joint's or lie outside the frame row of {n} values",
                    range.start, range.end
                ),
            ));
        }
        covered[range].iter_mut().for_each(|c| *c = true);
    }
    for (k, row) in bvh.frames.iter().enumerate() {
        if row.len() != n {
            return Err(invalid(
                None,
                Some(k),
                None,
                format!("the frame has {} values, but the joints have {n} channels", row.len()),
            ));
        }
        if let Some(c) = row.iter().position(|v| !v.is_finite()) {
            return Err(invalid(
                Some(channel_at(&bvh.joints, c).replace('`', "")),
                Some(k),
                Some(row[c]),
                "the value is NaN or infinite".to_owned(),
            ));
        }
    }
    Ok(())
}

/// The text of a `.bvh` file: the hierarchy with tab indentation (one tab per level, at most
/// 32), then `MOTION`, `Frames:`, `Frame Time:` and one line per frame, every number in Rust's
/// shortest round-trip form (`{}`, no exponent), so that [`parse_bvh`] gives back an equal
/// [`Bvh`]. Joints are written depth-first (children in
/// index order), with each joint's values taken from its own `first_channel` range, so a `Bvh`
/// whose joints are not in depth-first order still writes a valid file (parsed back in
/// depth-first order).
///
/// # Panics
/// If `bvh` breaks its invariants (a parent index not before its child, a frame row of the
/// wrong length or a channel range outside it).
#[must_use]
pub fn bvh_to_string(bvh: &Bvh) -> String {
    let n = bvh.channel_count();
    let nj = bvh.joints.len();
    for (i, joint) in bvh.joints.iter().enumerate() {
        assert!(joint.parent.is_none_or(|p| p < i), "bvh_to_string: joint `{}` comes before its parent", joint.name);
        assert!(joint.first_channel + joint.channels.len() <= n, "bvh_to_string: joint `{}`'s channels", joint.name);
    }
    for (k, row) in bvh.frames.iter().enumerate() {
        assert_eq!(row.len(), n, "bvh_to_string: frame {k} has the wrong number of values");
    }

    // Depth-first order, children in index order; an explicit stack (hierarchies can be deep).
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); nj];
    for (i, joint) in bvh.joints.iter().enumerate() {
        if let Some(p) = joint.parent {
            children[p].push(i);
        }
    }
    let mut s = String::with_capacity(256 + 64 * nj + bvh.frames.len() * (n * 9 + 1));
    s.push_str("HIERARCHY\n");
    let mut order = Vec::with_capacity(nj);
    // (joint, next child to visit)
    let mut stack: Vec<(usize, usize)> = Vec::new();
    for root in (0..nj).filter(|&i| bvh.joints[i].parent.is_none()) {
        write_joint_head(&mut s, &bvh.joints[root], 0);
        order.push(root);
        stack.push((root, 0));
        while let Some(&(joint, next)) = stack.last() {
            if let Some(&child) = children[joint].get(next) {
                if let Some(top) = stack.last_mut() {
                    top.1 += 1;
                }
                write_joint_head(&mut s, &bvh.joints[child], stack.len());
                order.push(child);
                stack.push((child, 0));
            } else {
                stack.pop();
                let depth = stack.len();
                if let Some(site) = bvh.joints[joint].end_site {
                    indent(&mut s, depth + 1);
                    s.push_str("End Site\n");
                    indent(&mut s, depth + 1);
                    s.push_str("{\n");
                    indent(&mut s, depth + 2);
                    write_offset(&mut s, site);
                    indent(&mut s, depth + 1);
                    s.push_str("}\n");
                }
                indent(&mut s, depth);
                s.push_str("}\n");
            }
        }
    }

    // Motion: values in the order the joints were written.
    let _ = write!(s, "MOTION\nFrames: {}\nFrame Time: {}\n", bvh.frames.len(), bvh.frame_time);
    for row in &bvh.frames {
        let mut first = true;
        for &j in &order {
            let joint = &bvh.joints[j];
            for &v in &row[joint.first_channel..joint.first_channel + joint.channels.len()] {
                if !first {
                    s.push(' ');
                }
                first = false;
                let _ = write!(s, "{v}");
            }
        }
        s.push('\n');
    }
    s
}

/// Indentation stops growing at this nesting depth, so that the text stays linear in the
/// number of joints for pathologically deep hierarchies (real skeletons are far shallower).
const MAX_INDENT: usize = 32;

fn indent(s: &mut String, depth: usize) {
    for _ in 0..depth.min(MAX_INDENT) {
        s.push('\t');
    }
}

fn write_offset(s: &mut String, v: [f64; 3]) {
    let _ = writeln!(s, "OFFSET {} {} {}", v[0], v[1], v[2]);
}

/// `ROOT name {`/`JOINT name {`, OFFSET and CHANNELS of a joint at nesting depth `depth`.
fn write_joint_head(s: &mut String, joint: &BvhJoint, depth: usize) {
    indent(s, depth);
    let _ = writeln!(s, "{} {}", if joint.parent.is_none() { "ROOT" } else { "JOINT" }, joint.name);
    indent(s, depth);
    s.push_str("{\n");
    indent(s, depth + 1);
    write_offset(s, joint.offset);
    indent(s, depth + 1);
    let _ = write!(s, "CHANNELS {}", joint.channels.len());
    for c in &joint.channels {
        s.push(' ');
        s.push_str(c.name());
    }
    s.push('\n');
}

/// Whitespace-separated tokens of the text, each with its 1-based line, plus look-ahead within
/// the current line (names, OFFSET and CHANNELS arguments end with their line).
struct Lexer<'a> {
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    line: usize,
    tokens: std::str::SplitWhitespace<'a>,
}

impl<'a> Lexer<'a> {
    fn new(text: &'a str) -> Self {
        Lexer { lines: text.lines().enumerate(), line: 0, tokens: "".split_whitespace() }
    }

    /// The next token and its line, crossing line breaks.
    fn next(&mut self) -> Option<(usize, &'a str)> {
        loop {
            if let Some(t) = self.tokens.next() {
                return Some((self.line, t));
            }
            let (i, l) = self.lines.next()?;
            self.line = i + 1;
            self.tokens = l.split_whitespace();
        }
    }

    /// The next token if it is on the current line, without consuming it.
    fn peek_on_line(&self) -> Option<&'a str> {
        self.tokens.clone().next()
    }

    /// The next token if it is on the current line and is not `stop` (then it stays).
    fn next_on_line_unless(&mut self, stop: &str) -> Option<&'a str> {
        let mut ahead = self.tokens.clone();
        let t = ahead.next().filter(|&t| t != stop)?;
        self.tokens = ahead;
        Some(t)
    }
}

/// An open joint block: its joint (index into the joint list) and what it has had so far.
struct JointBlock {
    index: usize,
    line: usize,
    has_offset: bool,
    has_channels: bool,
    has_children: bool,
}

/// An open End Site block of joint `joint`.
struct EndSiteBlock {
    joint: usize,
    line: usize,
    offset: Option<[f64; 3]>,
}

/// A block being parsed: a joint or an End Site of a joint.
enum Block {
    Joint(JointBlock),
    EndSite(EndSiteBlock),
}

/// How a message becomes an [`ImportError`] at a line of the file.
type LineError<'e> = dyn Fn(usize, String) -> ImportError + 'e;

/// Parses the text of a `.bvh` file; `path` is used in messages.
///
/// Tokens are separated by any whitespace, and `{` and `}` are tokens of their own, so blocks may
/// also be written on one line (`End Site { OFFSET 0 0 1 }`). Keywords and channel names are
/// matched ASCII case-insensitively. A joint name is the words after `ROOT`/`JOINT` up to a `{`
/// or the end of the line, joined by single spaces; `OFFSET` and `CHANNELS` take their values
/// from the rest of their line, up to a `}`. Blank lines between frame lines are skipped.
///
/// # Errors
/// [`ImportError::Bvh`] naming the line for: a file not starting with `HIERARCHY`; an unknown
/// keyword; a missing `{` or `}`; a joint without a name, `OFFSET` or `CHANNELS`; a repeated
/// `OFFSET`, `CHANNELS` or `End Site`, or one after a child joint; an `OFFSET` without three
/// numbers; a channel count that is not 0–6 or disagrees with the channels listed; an unknown
/// or repeated channel; a duplicate joint name; no `MOTION` section, `Frames:` or
/// `Frame Time:` line (a truncated file); more than [`MAX_JOINTS`] joints or [`MAX_FRAMES`]
/// frame lines; a `Frame Time` that is not positive; fewer or more
/// frame lines than `Frames:` says; a frame line with the wrong number of values; and any
/// value that is not a number or is NaN/infinite.
pub fn parse_bvh(text: &str, path: &Path) -> Result<Bvh, ImportError> {
    let err = |line: usize, message: String| ImportError::Bvh { path: path.to_owned(), line: line.max(1), message };
    let last_line = text.lines().count();
    let mut lex = Lexer::new(text);
    expect_hierarchy(&mut lex, last_line, &err)?;
    let (hierarchy, motion_line) = Hierarchy::parse(&mut lex, last_line, &err)?;
    // After MOTION: whole lines (blank ones skipped, unless there are no channels and so frames
    // are blank).
    let channel_count = hierarchy.channel_count;
    let mut lines = lex.lines.map(|(i, l)| (i + 1, l)).filter(|(_, l)| channel_count == 0 || !l.trim().is_empty());
    let header = MotionHeader::parse(&mut lines, motion_line, last_line, &err)?;
    let (frames, frame_lines) = frame_rows(lines, &hierarchy, &header, last_line, &err)?;
    Ok(Bvh { joints: hierarchy.joints, frame_time: header.frame_time, frames, frame_lines })
}

/// The first token: `HIERARCHY`.
fn expect_hierarchy(lex: &mut Lexer<'_>, last_line: usize, err: &LineError<'_>) -> Result<(), ImportError> {
    match lex.next() {
        Some((_, t)) if t.eq_ignore_ascii_case("HIERARCHY") => Ok(()),
        Some((line, t)) => Err(err(line, format!("found `{t}`: a BVH file starts with `HIERARCHY`"))),
        None => Err(err(last_line, "empty file: a BVH file starts with `HIERARCHY`".to_owned())),
    }
}

/// The joints of the `HIERARCHY` section, as parsed so far.
struct Hierarchy {
    joints: Vec<BvhJoint>,
    /// Joint name → its line, for the duplicate check.
    names: HashMap<String, usize>,
    /// The channels of all joints so far (the length of a frame row).
    channel_count: usize,
}

impl Hierarchy {
    /// The joint blocks up to `MOTION`, parsed with an explicit stack (no recursion on nesting
    /// depth). Returns them and the line of `MOTION`.
    fn parse(lex: &mut Lexer<'_>, last_line: usize, err: &LineError<'_>) -> Result<(Self, usize), ImportError> {
        let mut h = Hierarchy { joints: Vec::new(), names: HashMap::new(), channel_count: 0 };
        let mut stack: Vec<Block> = Vec::new();
        loop {
            let Some((line, tok)) = lex.next() else {
                return Err(h.truncated(stack.last(), last_line, err));
            };
            let keyword = tok.to_ascii_uppercase();
            match (keyword.as_str(), stack.last_mut()) {
                // A new joint: ROOT at the top level, JOINT inside a joint.
                ("ROOT", None) => {
                    let joint = h.open_joint(lex, None, line, tok, err)?;
                    stack.push(Block::Joint(joint));
                }
                ("JOINT", Some(Block::Joint(parent))) => {
                    let joint = h.open_joint(lex, Some(parent), line, tok, err)?;
                    stack.push(Block::Joint(joint));
                }
                ("END", Some(Block::Joint(joint))) => {
                    let site = h.open_end_site(lex, joint, line, tok, err)?;
                    stack.push(Block::EndSite(site));
                }
                ("OFFSET", Some(Block::Joint(joint))) => h.joint_offset(lex, joint, line, err)?,
                ("OFFSET", Some(Block::EndSite(site))) => h.end_site_offset(lex, site, line, err)?,
                ("CHANNELS", Some(Block::Joint(joint))) => h.joint_channels(lex, joint, line, err)?,
                // The end of a block.
                ("}", Some(Block::Joint(joint))) => {
                    check_head(&h.joints[joint.index], joint.has_offset, joint.has_channels, line, err)?;
                    stack.pop();
                }
                ("}", Some(Block::EndSite(site))) => {
                    let Some(offset) = site.offset else {
                        return Err(err(
                            line,
                            format!("the End Site of `{}` has no OFFSET", h.joints[site.joint].name),
                        ));
                    };
                    h.joints[site.joint].end_site = Some(offset);
                    stack.pop();
                }
                ("MOTION", None) if !h.joints.is_empty() => {
                    if let Some(t) = lex.peek_on_line() {
                        return Err(err(line, format!("unexpected `{t}` after MOTION")));
                    }
                    return Ok((h, line));
                }
                // Everything else is misplaced or unknown.
                (_, top) => return Err(h.unexpected(top.map(|b| &*b), line, tok, &keyword, err)),
            }
        }
    }

    /// `ROOT name {` (no `parent`) or `JOINT name {` inside `parent`: checks the parent's head,
    /// the name and the `{`, and adds the joint.
    fn open_joint(
        &mut self,
        lex: &mut Lexer<'_>,
        parent: Option<&mut JointBlock>,
        line: usize,
        tok: &str,
        err: &LineError<'_>,
    ) -> Result<JointBlock, ImportError> {
        let parent = match parent {
            Some(p) => {
                check_head(&self.joints[p.index], p.has_offset, p.has_channels, line, err)?;
                p.has_children = true;
                Some(p.index)
            }
            None => None,
        };
        if self.joints.len() == MAX_JOINTS {
            return Err(err(line, format!("more than {MAX_JOINTS} joints: is this a BVH file?")));
        }
        let name = block_name(lex, line, tok, err)?;
        if let Some(&other) = self.names.get(&name) {
            return Err(err(
                line,
                format!("duplicate joint name `{name}` (also on line {other}): joint names must be unique"),
            ));
        }
        open_block(lex, line, tok, &name, err)?;
        self.names.insert(name.clone(), line);
        self.joints.push(BvhJoint {
            name,
            parent,
            offset: [0.0; 3],
            channels: Vec::new(),
            first_channel: self.channel_count,
            end_site: None,
        });
        Ok(JointBlock {
            index: self.joints.len() - 1,
            line,
            has_offset: false,
            has_channels: false,
            has_children: false,
        })
    }

    /// `End Site {` inside `joint` (after its head; at most one).
    fn open_end_site(
        &self,
        lex: &mut Lexer<'_>,
        joint: &mut JointBlock,
        line: usize,
        tok: &str,
        err: &LineError<'_>,
    ) -> Result<EndSiteBlock, ImportError> {
        let index = joint.index;
        check_head(&self.joints[index], joint.has_offset, joint.has_channels, line, err)?;
        joint.has_children = true;
        let name = block_name(lex, line, tok, err)?;
        if !name.eq_ignore_ascii_case("Site") {
            return Err(err(line, format!("found `End {name}`: expected `End Site`")));
        }
        open_block(lex, line, tok, &name, err)?;
        if self.joints[index].end_site.is_some() {
            return Err(err(line, format!("joint `{}` has a second End Site", self.joints[index].name)));
        }
        Ok(EndSiteBlock { joint: index, line, offset: None })
    }

    /// A joint's `OFFSET` line (once, before its children).
    fn joint_offset(
        &mut self,
        lex: &mut Lexer<'_>,
        block: &mut JointBlock,
        line: usize,
        err: &LineError<'_>,
    ) -> Result<(), ImportError> {
        let joint = &mut self.joints[block.index];
        if block.has_offset || block.has_children {
            let what = if block.has_children { "an OFFSET after its child joints" } else { "a second OFFSET" };
            return Err(err(line, format!("joint `{}` has {what}", joint.name)));
        }
        joint.offset = offset_values(lex, line, err)?;
        block.has_offset = true;
        Ok(())
    }

    /// An End Site's `OFFSET` line (once).
    fn end_site_offset(
        &self,
        lex: &mut Lexer<'_>,
        site: &mut EndSiteBlock,
        line: usize,
        err: &LineError<'_>,
    ) -> Result<(), ImportError> {
        if site.offset.is_some() {
            return Err(err(line, format!("the End Site of `{}` has a second OFFSET", self.joints[site.joint].name)));
        }
        site.offset = Some(offset_values(lex, line, err)?);
        Ok(())
    }

    /// A joint's `CHANNELS` line (once, before its children): its channels and their place in
    /// a frame row.
    fn joint_channels(
        &mut self,
        lex: &mut Lexer<'_>,
        block: &mut JointBlock,
        line: usize,
        err: &LineError<'_>,
    ) -> Result<(), ImportError> {
        let joint = &mut self.joints[block.index];
        if block.has_channels || block.has_children {
            let what = if block.has_children { "CHANNELS after its child joints" } else { "a second CHANNELS line" };
            return Err(err(line, format!("joint `{}` has {what}", joint.name)));
        }
        joint.channels = channel_list(lex, line, &joint.name, err)?;
        joint.first_channel = self.channel_count;
        self.channel_count += joint.channels.len();
        block.has_channels = true;
        Ok(())
    }

    /// The error for a file that ends inside the hierarchy (`open`: the innermost open block).
    fn truncated(&self, open: Option<&Block>, last_line: usize, err: &LineError<'_>) -> ImportError {
        match open {
            Some(Block::Joint(JointBlock { index, line, .. })) => {
                let name = &self.joints[*index].name;
                err(last_line, format!("the file ends inside joint `{name}` (line {line}): is it truncated?"))
            }
            Some(Block::EndSite(EndSiteBlock { joint, line, .. })) => {
                let name = &self.joints[*joint].name;
                err(last_line, format!("the file ends inside the End Site of `{name}` (line {line}): is it truncated?"))
            }
            None if self.joints.is_empty() => {
                err(last_line, "no ROOT joint and no MOTION section (is the file truncated?)".to_owned())
            }
            None => err(last_line, "no MOTION section after the hierarchy (is the file truncated?)".to_owned()),
        }
    }

    /// The error for token `tok` (upper-cased: `keyword`) where it does not belong (`top`: the
    /// innermost open block).
    fn unexpected(
        &self,
        top: Option<&Block>,
        line: usize,
        tok: &str,
        keyword: &str,
        err: &LineError<'_>,
    ) -> ImportError {
        let (expected, inside) = match top {
            None if self.joints.is_empty() => ("ROOT".to_owned(), String::new()),
            None => ("ROOT or MOTION".to_owned(), String::new()),
            Some(Block::Joint(JointBlock { index, line, .. })) => (
                "OFFSET, CHANNELS, JOINT, End Site or `}`".to_owned(),
                format!(" in joint `{}` (line {line})", self.joints[*index].name),
            ),
            Some(Block::EndSite(EndSiteBlock { joint, line, .. })) => (
                "OFFSET or `}`".to_owned(),
                format!(" in the End Site of `{}` (line {line})", self.joints[*joint].name),
            ),
        };
        let hint = match keyword {
            "MOTION" if top.is_some() => " (a `}` is missing)",
            "{" => " (a `{` belongs right after ROOT/JOINT/End Site)",
            "}" => " (unmatched `}`)",
            _ => "",
        };
        err(line, format!("unexpected `{tok}`{inside}{hint}: expected {expected}"))
    }
}

/// The `Frames: N` and `Frame Time: dt` lines after `MOTION`.
struct MotionHeader {
    /// `N`.
    nframes: usize,
    /// The line of `Frames:`.
    frames_line: usize,
    /// `dt` \[s\], positive.
    frame_time: f64,
}

impl MotionHeader {
    /// Reads the two header lines from the lines after `MOTION` (at `motion_line`).
    fn parse<'a>(
        lines: &mut impl Iterator<Item = (usize, &'a str)>,
        motion_line: usize,
        last_line: usize,
        err: &LineError<'_>,
    ) -> Result<Self, ImportError> {
        let Some((frames_line, text)) = lines.find(|(_, l)| !l.trim().is_empty()) else {
            return Err(err(
                last_line,
                format!("no `Frames:` line after MOTION (line {motion_line}): is the file truncated?"),
            ));
        };
        let Some(count) = header_value(text, &["Frames"]) else {
            return Err(err(frames_line, format!("found `{}`: expected `Frames: N` after MOTION", text.trim())));
        };
        let Ok(nframes) = count.parse::<usize>() else {
            return Err(err(frames_line, format!("Frames: `{count}` is not a whole number")));
        };
        let Some((time_line, text)) = lines.find(|(_, l)| !l.trim().is_empty()) else {
            return Err(err(
                last_line,
                format!("no `Frame Time:` line after `Frames:` (line {frames_line}): is the file truncated?"),
            ));
        };
        let Some(dt) = header_value(text, &["Frame", "Time"]) else {
            return Err(err(
                time_line,
                format!("found `{}`: expected `Frame Time: seconds` after `Frames:`", text.trim()),
            ));
        };
        let frame_time = number(dt).map_err(|problem| err(time_line, format!("Frame Time `{dt}` {problem}")))?;
        if frame_time <= 0.0 {
            return Err(err(time_line, format!("Frame Time {frame_time} s: the time between frames must be positive")));
        }
        Ok(Self { nframes, frames_line, frame_time })
    }
}

/// The frame lines: exactly `header.nframes` of them, each with a value per channel.
fn frame_rows<'a>(
    lines: impl Iterator<Item = (usize, &'a str)>,
    hierarchy: &Hierarchy,
    header: &MotionHeader,
    last_line: usize,
    err: &LineError<'_>,
) -> Result<(Vec<Vec<f64>>, Vec<usize>), ImportError> {
    let MotionHeader { nframes, frames_line, .. } = *header;
    // Grown as lines are read: `Frames:` is not trusted to size anything.
    let mut frames: Vec<Vec<f64>> = Vec::new();
    let mut frame_lines = Vec::new();
    for (line, text) in lines {
        if frames.len() == MAX_FRAMES {
            return Err(err(line, format!("more than {MAX_FRAMES} frame lines, the limit (`Frames: {nframes}`)")));
        }
        if frames.len() == nframes {
            return Err(err(
                line,
                format!("more frame lines than `Frames: {nframes}` (line {frames_line}) says: is the count wrong?"),
            ));
        }
        frames.push(frame_row(text, line, frames.len(), hierarchy, err)?);
        frame_lines.push(line);
    }
    if frames.len() != nframes {
        return Err(err(
            last_line,
            format!(
                "`Frames: {nframes}` (line {frames_line}), but the file ends after {} frame lines: is it truncated?",
                frames.len()
            ),
        ));
    }
    Ok((frames, frame_lines))
}

/// Frame `frame`'s values (the text of line `line`): one finite number per channel.
fn frame_row(
    text: &str,
    line: usize,
    frame: usize,
    hierarchy: &Hierarchy,
    err: &LineError<'_>,
) -> Result<Vec<f64>, ImportError> {
    let channel_count = hierarchy.channel_count;
    let mut row = Vec::with_capacity(channel_count);
    for tok in text.split_whitespace() {
        if row.len() == channel_count {
            let found = text.split_whitespace().count();
            return Err(err(
                line,
                format!("frame {frame} has {found} values, but the hierarchy has {channel_count} channels"),
            ));
        }
        let v = number(tok).map_err(|problem| {
            err(line, format!("frame {frame}, {}: `{tok}` {problem}", channel_at(&hierarchy.joints, row.len())))
        })?;
        row.push(v);
    }
    if row.len() != channel_count {
        return Err(err(
            line,
            format!("frame {frame} has {} values, but the hierarchy has {channel_count} channels", row.len()),
        ));
    }
    Ok(row)
}

/// Fails unless the joint's OFFSET and CHANNELS came (before a child, an End Site or `}`).
fn check_head(
    joint: &BvhJoint,
    has_offset: bool,
    has_channels: bool,
    line: usize,
    err: &LineError<'_>,
) -> Result<(), ImportError> {
    if !has_offset {
        return Err(err(line, format!("joint `{}` has no OFFSET line before this", joint.name)));
    }
    if !has_channels {
        return Err(err(
            line,
            format!("joint `{}` has no CHANNELS line before this (write `CHANNELS 0` for a fixed joint)", joint.name),
        ));
    }
    Ok(())
}

/// The name after `ROOT`/`JOINT`/`End`: the words of the rest of the line up to a `{` token,
/// joined by single spaces.
fn block_name(lex: &mut Lexer<'_>, line: usize, keyword: &str, err: &LineError<'_>) -> Result<String, ImportError> {
    let mut name = String::new();
    while let Some(word) = lex.next_on_line_unless("{") {
        if !name.is_empty() {
            name.push(' ');
        }
        name.push_str(word);
    }
    if name.is_empty() {
        return Err(err(line, format!("`{keyword}` without a name")));
    }
    Ok(name)
}

/// The `{` that opens block `keyword name` (of line `line`), on that line or as the next token.
fn open_block(
    lex: &mut Lexer<'_>,
    line: usize,
    keyword: &str,
    name: &str,
    err: &LineError<'_>,
) -> Result<(), ImportError> {
    match lex.next() {
        Some((_, "{")) => Ok(()),
        Some((l, t)) => Err(err(l, format!("found `{t}`: expected `{{` to open `{keyword} {name}` (line {line})"))),
        None => Err(err(line, format!("`{keyword} {name}` has no `{{` (is the file truncated?)"))),
    }
}

/// The three numbers of an OFFSET line.
fn offset_values(lex: &mut Lexer<'_>, line: usize, err: &LineError<'_>) -> Result<[f64; 3], ImportError> {
    let mut v = [0.0; 3];
    let mut n = 0;
    while let Some(tok) = lex.next_on_line_unless("}") {
        if n == 3 {
            return Err(err(line, "OFFSET has more than three values".to_owned()));
        }
        v[n] = number(tok).map_err(|problem| err(line, format!("OFFSET value `{tok}` {problem}")))?;
        n += 1;
    }
    if n != 3 {
        return Err(err(line, format!("OFFSET has {n} values: expected three (x y z)")));
    }
    Ok(v)
}

/// The count and channel names of a CHANNELS line.
fn channel_list(
    lex: &mut Lexer<'_>,
    line: usize,
    joint: &str,
    err: &LineError<'_>,
) -> Result<Vec<Channel>, ImportError> {
    let Some(count) = lex.next_on_line_unless("}") else {
        return Err(err(line, format!("CHANNELS of `{joint}` without a count")));
    };
    let count = match count.parse::<usize>() {
        Ok(n) if n <= MAX_CHANNELS_PER_JOINT => n,
        _ => {
            return Err(err(
                line,
                format!(
                    "CHANNELS count `{count}` of `{joint}`: expected a whole number from 0 to {MAX_CHANNELS_PER_JOINT}"
                ),
            ));
        }
    };
    let mut channels = Vec::with_capacity(count);
    while let Some(tok) = lex.next_on_line_unless("}") {
        let Some(c) = Channel::from_name(tok) else {
            return Err(err(
                line,
                format!(
                    "unknown channel `{tok}` of `{joint}`: expected Xposition … Zposition or Xrotation … Zrotation"
                ),
            ));
        };
        if channels.contains(&c) {
            return Err(err(line, format!("channel {c} of `{joint}` is listed twice")));
        }
        channels.push(c);
    }
    if channels.len() != count {
        return Err(err(line, format!("`CHANNELS {count}` of `{joint}` lists {} channels", channels.len())));
    }
    Ok(channels)
}

/// The value of a header line `Word1 Word2…: value` (words matched ASCII case-insensitively, any
/// spacing), or `None` if the line is not that header. The value may be empty.
fn header_value<'a>(line: &'a str, words: &[&str]) -> Option<&'a str> {
    let mut rest = line.trim();
    for (i, word) in words.iter().enumerate() {
        if i > 0 {
            let trimmed = rest.trim_start();
            if trimmed.len() == rest.len() {
                return None;
            }
            rest = trimmed;
        }
        let head = rest.get(..word.len())?;
        if !head.eq_ignore_ascii_case(word) {
            return None;
        }
        rest = &rest[word.len()..];
    }
    Some(rest.trim_start().strip_prefix(':')?.trim())
}

/// A finite number, or what is wrong with the text.
fn number(tok: &str) -> Result<f64, &'static str> {
    match tok.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err("is NaN or infinite"),
        Err(_) => Err("is not a number"),
    }
}

/// "`joint` channel" of value `k` of a frame row, for messages.
fn channel_at(joints: &[BvhJoint], k: usize) -> String {
    joints
        .iter()
        .find(|j| (j.first_channel..j.first_channel + j.channels.len()).contains(&k))
        .map_or_else(|| format!("value {k}"), |j| format!("`{}` {}", j.name, j.channels[k - j.first_channel]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("unit.bvh")
    }

    #[test]
    fn header_values() {
        assert_eq!(header_value("Frames: 344", &["Frames"]), Some("344"));
        assert_eq!(header_value("  frames:3", &["Frames"]), Some("3"));
        assert_eq!(header_value("Frame Time: .0083333", &["Frame", "Time"]), Some(".0083333"));
        assert_eq!(header_value("Frame\tTime :0.1 ", &["Frame", "Time"]), Some("0.1"));
        assert_eq!(header_value("FrameTime: 0.1", &["Frame", "Time"]), None);
        assert_eq!(header_value("Frames 3", &["Frames"]), None);
        assert_eq!(header_value("Frame Time: 1", &["Frames"]), None);
        assert_eq!(header_value("Fr", &["Frames"]), None);
        // Multi-byte text must not split a character.
        assert_eq!(header_value("Framé: 1", &["Frames"]), None);
    }

    #[test]
    fn rotations_compose_in_listed_order() {
        // Zrotation 90 then Xrotation 90 on column vectors: Rz·Rx·e_y = Rz·e_z = e_z.
        let joint = BvhJoint {
            name: "a".into(),
            parent: None,
            offset: [1.0, 2.0, 3.0],
            channels: vec![Channel::Yposition, Channel::Zrotation, Channel::Xrotation],
            first_channel: 0,
            end_site: None,
        };
        let (r, t) = local_transform(&joint, &[5.0, 90.0, 90.0]);
        assert_eq!(t, [1.0, 5.0, 3.0]);
        let v = mat_vec(&r, [0.0, 1.0, 0.0]);
        assert!((v[0]).abs() < 1e-15 && (v[1]).abs() < 1e-15 && (v[2] - 1.0).abs() < 1e-15, "{v:?}");
        let v = mat_vec(&r, [1.0, 0.0, 0.0]);
        assert!((v[1] - 1.0).abs() < 1e-15, "{v:?}");
    }

    #[test]
    fn zero_channel_file_frames_are_blank_lines() {
        let text = "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n\n\n";
        let bvh = parse_bvh(text, p()).unwrap();
        assert_eq!(bvh.frames, vec![Vec::<f64>::new(); 2]);
        assert_eq!(parse_bvh(&bvh_to_string(&bvh), p()).unwrap(), bvh);
        assert!(
            parse_bvh("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 3\nFrame Time: 0.5\n\n", p())
                .is_err()
        );
    }
}
