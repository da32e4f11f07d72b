//! Rigs: which joint of a BVH clip plays which anatomical role (pelvis, spine, chest, neck,
//! head, and per side hip, knee, ankle, toe, shoulder, upper arm, elbow, wrist), recognized from
//! the joint names of the common skeleton conventions with no flags ([`recognize`]), or read
//! from a joint map for anything else ([`from_map`], [`read_map`]).
//!
//! | convention | legs (left side; right likewise) | spine → head | arms |
//! |---|---|---|---|
//! | [`Convention::Cmu`] (cgspeed) | `LHipJoint` (helper) → `LeftUpLeg`, `LeftLeg`, `LeftFoot`, `LeftToeBase` | `LowerBack`, `Spine`, `Spine1`, `Neck`, `Neck1`, `Head` | `LeftShoulder` (clavicle), `LeftArm`, `LeftForeArm`, `LeftHand` |
//! | [`Convention::HumanIk`] (MotionBuilder) | `LeftUpLeg`, `LeftLeg`, `LeftFoot`, `LeftToeBase` (or none) | `Spine`, `Spine1` … `Spine3`, `Neck`, `Head` | as CMU |
//! | [`Convention::Mixamo`] | as HumanIK, `mixamorig:` prefix | `Spine`, `Spine1`, `Spine2`, `Neck`, `Head` | as CMU |
//! | [`Convention::BandaiNamco`] | `UpperLeg_L`, `LowerLeg_L`, `Foot_L`, `Toes_L` | (`joint_Root` →) `Hips`, `Spine`, `Chest`, `Neck`, `Head` | `Shoulder_L` (clavicle), `UpperArm_L`, `LowerArm_L`, `Hand_L` |
//! | [`Convention::Biovision`] | `LeftHip`, `LeftKnee`, `LeftAnkle` (End Site toe) | `Hips`, `Chest`, `Neck`, `Head` | `LeftCollar`, `LeftShoulder` (upper arm!), `LeftElbow`, `LeftWrist` |
//! | [`Convention::Lafan1`] | `LeftUpLeg`, `LeftLeg`, `LeftFoot`, `LeftToe` | `Spine`, `Spine1`, `Spine2`, `Neck`, `Head` | as CMU |
//!
//! Matching. Each joint name is normalized: a namespace up to the last `:` or `|` is dropped
//! (`mixamorig:Hips` → `Hips`), the rest lowercased, and `_`, `-`, `.` and white space removed.
//! A prefix or suffix that every joint of the skeleton shares (`Character1_…`, `…_01`) is
//! removed too when that recognizes more joints; a single name ending in a separated number
//! (`LeftUpLeg_01`) is also tried without it. Sides are `left`/`l` and `right`/`r` before or after
//! the part's name (`LeftUpLeg`, `UpperLeg_L`, `l_thigh`, `thigh.L`). Besides the names above, a
//! few common synonyms are known (`pelvis`, `thigh`, `calf`, `shin`, `ball`, `clavicle`,
//! `upperarm`, `lowerarm`, `wrist`, …); a skeleton recognized through them is
//! [`Convention::Generic`].
//!
//! Structure decides what names alone cannot, so every role is found relative to others:
//! - a leg: its knee is the topmost knee-named joint of the side (`Leg`, `LowerLeg`, `Knee`);
//!   the hip is the knee's nearest thigh-named ancestor (`UpLeg`, `UpperLeg`, `Hip`: so CMU's
//!   `LHipJoint` helper is skipped); the ankle the topmost foot/ankle below the knee; the toe
//!   (optional: toe-less rigs end the ankle with an End Site) the topmost toe below the ankle;
//! - the hips: the nearest common ancestor of both thighs that is named `Hips`/`Pelvis`,
//!   otherwise their nearest common ancestor (Bandai Namco's `joint_Root` above `Hips` is not
//!   the pelvis);
//! - an arm: the elbow is the topmost elbow-named joint of the side (`ForeArm`, `LowerArm`,
//!   `Elbow`); the upper arm its nearest ancestor named `Arm`, `UpperArm` or `Shoulder`; the
//!   shoulder (clavicle) the upper arm's nearest ancestor named `Shoulder`, `Collar` or
//!   `Clavicle`. So HumanIK's `LeftShoulder` → `LeftArm` → `LeftForeArm` makes `LeftShoulder` the
//!   clavicle, while Biovision's `LeftCollar` → `LeftShoulder` → `LeftElbow` makes it the upper
//!   arm. Arms are optional;
//! - the neck is the topmost neck below the hips (CMU: `Neck`, not `Neck1`), the head the
//!   topmost head below it;
//! - the spine: the spine-named joints (`LowerBack`, `Spine…`, `Chest…`, `UpperChest`, `Torso`,
//!   …) on the path from the hips up to the neck (or the head, or the joint the arms hang from).
//!   The **spine base** ([`Rig::spine`]) is the first of them above the hips; the **chest**
//!   ([`Rig::chest`], the joint whose rotation the torso follows) is the last, the highest spine
//!   joint below the neck: CMU `Spine1`, HumanIK `Spine3` (or the highest it has), Mixamo and
//!   LaFAN1 `Spine2`, Bandai Namco `Chest`, Biovision `Chest`. With a single spine joint
//!   (Biovision) spine base and chest are the same joint.
//!
//! A joint map (`--joints MAP.toml`) is a TOML subset: `role = "JointName"` lines (the keys of
//! [`Role::key`]), `#` comments and blank lines; `""` leaves an optional role out. The
//! [`starter_map`] of a clip lists every role with its best guess and the clip's joints.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use sinew_io::bvh::Bvh;

/// A body side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The subject's right.
    Right,
    /// The subject's left.
    Left,
}

impl Side {
    /// Both sides, right first (the order of the legs in the BVH import).
    pub const BOTH: [Side; 2] = [Side::Right, Side::Left];

    /// `right` or `left`, as in the map file's role names.
    #[must_use]
    pub fn key(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
        }
    }
}

/// A role a clip joint plays. The discriminants index [`Role::ALL`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// The pelvis (the legs' and the spine's common ancestor). Required.
    Hips,
    /// The spine base: the first spine joint above the hips. Required.
    Spine,
    /// The chest: the highest spine joint below the neck, whose rotation the torso follows
    /// (may be the spine base itself). Required.
    Chest,
    /// The neck (its base). Optional.
    Neck,
    /// The head. Optional.
    Head,
    /// The right hip joint (the thigh's root). Required.
    RightHip,
    /// The right knee. Required.
    RightKnee,
    /// The right ankle. Required.
    RightAnkle,
    /// The right ball of the foot (toe joint). Optional: toe-less rigs end the ankle with an
    /// End Site.
    RightToe,
    /// The right shoulder girdle (clavicle, collar). Optional.
    RightShoulder,
    /// The right shoulder joint (the upper arm's root). Optional.
    RightUpperArm,
    /// The right elbow (the forearm's root). Optional.
    RightElbow,
    /// The right wrist (the hand's root). Optional.
    RightWrist,
    /// The left hip joint (the thigh's root). Required.
    LeftHip,
    /// The left knee. Required.
    LeftKnee,
    /// The left ankle. Required.
    LeftAnkle,
    /// The left ball of the foot (toe joint). Optional.
    LeftToe,
    /// The left shoulder girdle (clavicle, collar). Optional.
    LeftShoulder,
    /// The left shoulder joint (the upper arm's root). Optional.
    LeftUpperArm,
    /// The left elbow (the forearm's root). Optional.
    LeftElbow,
    /// The left wrist (the hand's root). Optional.
    LeftWrist,
}

/// The map-file keys, indexed like [`Role::ALL`].
const KEYS: [&str; Role::COUNT] = [
    "hips",
    "spine",
    "chest",
    "neck",
    "head",
    "right_hip",
    "right_knee",
    "right_ankle",
    "right_toe",
    "right_shoulder",
    "right_upper_arm",
    "right_elbow",
    "right_wrist",
    "left_hip",
    "left_knee",
    "left_ankle",
    "left_toe",
    "left_shoulder",
    "left_upper_arm",
    "left_elbow",
    "left_wrist",
];

/// What each role is, for the starter map's comments (limb roles without their side).
const DESCRIPTIONS: [&str; 5 + 8] = [
    "pelvis (root of the legs and the spine); required",
    "spine base, the first spine joint above the hips; required",
    "chest, the highest spine joint below the neck (the torso follows it); required",
    "neck base",
    "head",
    "hip joint (thigh root); required",
    "knee; required",
    "ankle; required",
    "ball of the foot (toe joint); \"\" if the ankle ends in an End Site",
    "shoulder girdle (clavicle, collar)",
    "shoulder joint (upper-arm root)",
    "elbow (forearm root)",
    "wrist (hand root)",
];

impl Role {
    /// The number of roles.
    pub const COUNT: usize = 21;

    /// Every role: the torso's five, then the right limbs' eight, then the left's.
    pub const ALL: [Role; Role::COUNT] = [
        Role::Hips,
        Role::Spine,
        Role::Chest,
        Role::Neck,
        Role::Head,
        Role::RightHip,
        Role::RightKnee,
        Role::RightAnkle,
        Role::RightToe,
        Role::RightShoulder,
        Role::RightUpperArm,
        Role::RightElbow,
        Role::RightWrist,
        Role::LeftHip,
        Role::LeftKnee,
        Role::LeftAnkle,
        Role::LeftToe,
        Role::LeftShoulder,
        Role::LeftUpperArm,
        Role::LeftElbow,
        Role::LeftWrist,
    ];

    /// One side's limb roles: hip, knee, ankle, toe, shoulder, upper arm, elbow, wrist.
    #[must_use]
    pub fn limb(side: Side) -> [Role; 8] {
        let first = match side {
            Side::Right => 5,
            Side::Left => 13,
        };
        std::array::from_fn(|k| Role::ALL[first + k])
    }

    /// The map-file key: `hips`, `spine`, `chest`, `neck`, `head`, `right_hip`, `right_knee`,
    /// `right_ankle`, `right_toe`, `right_shoulder`, `right_upper_arm`, `right_elbow`,
    /// `right_wrist`, and `left_…` likewise.
    #[must_use]
    pub fn key(self) -> &'static str {
        KEYS[self as usize]
    }

    /// The role with map-file key `key` (exact).
    #[must_use]
    pub fn from_key(key: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.key() == key)
    }

    /// Whether every rig needs it: hips, spine, chest, and each leg's hip, knee and ankle.
    #[must_use]
    pub fn is_required(self) -> bool {
        matches!(
            self,
            Role::Hips
                | Role::Spine
                | Role::Chest
                | Role::RightHip
                | Role::RightKnee
                | Role::RightAnkle
                | Role::LeftHip
                | Role::LeftKnee
                | Role::LeftAnkle
        )
    }

    /// The side of a limb role; `None` for the torso's.
    #[must_use]
    pub fn side(self) -> Option<Side> {
        match self as usize {
            0..5 => None,
            5..13 => Some(Side::Right),
            _ => Some(Side::Left),
        }
    }

    /// What the role is, in words (limb roles without their side).
    #[must_use]
    pub fn description(self) -> &'static str {
        let i = self as usize;
        DESCRIPTIONS[if i < 5 { i } else { 5 + (i - 5) % 8 }]
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

/// The naming convention a rig was recognized by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Convention {
    /// CMU motion capture in cgspeed's BVH conversion (`LHipJoint`, `LowerBack`, `Spine1`).
    Cmu,
    /// MotionBuilder / HumanIK (`LeftUpLeg`, `Spine` … `Spine3`; also with a shared prefix such
    /// as `Character1_`, and toe-less).
    HumanIk,
    /// Mixamo (HumanIK names under a `mixamorig:` namespace).
    Mixamo,
    /// The Bandai Namco Research Motion Dataset (`joint_Root`, `UpperLeg_L`, `Chest`).
    BandaiNamco,
    /// Biovision's original skeleton (`LeftHip`, `LeftKnee`, `LeftAnkle`, `LeftCollar`).
    Biovision,
    /// Ubisoft's LaFAN1 (HumanIK-like, with `LeftToe`).
    Lafan1,
    /// Recognized through common synonyms (`pelvis`, `thigh_l`, `calf_l`, …) that follow none
    /// of the conventions above exactly.
    Generic,
    /// Given by a joint map file.
    Custom,
}

impl Convention {
    /// A human-readable name, e.g. `MotionBuilder/HumanIK`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Convention::Cmu => "CMU (cgspeed)",
            Convention::HumanIk => "MotionBuilder/HumanIK",
            Convention::Mixamo => "Mixamo",
            Convention::BandaiNamco => "Bandai Namco",
            Convention::Biovision => "Biovision",
            Convention::Lafan1 => "LaFAN1",
            Convention::Generic => "generic names",
            Convention::Custom => "joint map",
        }
    }
}

impl std::fmt::Display for Convention {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A clip joint in a role.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RigJoint {
    /// Index in [`Bvh::joints`].
    pub index: usize,
    /// The joint's name in the clip.
    pub name: String,
}

/// One side's limb joints.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SideJoints {
    /// Hip joint (the thigh's root).
    pub hip: RigJoint,
    /// Knee.
    pub knee: RigJoint,
    /// Ankle.
    pub ankle: RigJoint,
    /// Ball of the foot; `None` for a toe-less rig (its ankle ends in an End Site).
    pub toe: Option<RigJoint>,
    /// Shoulder girdle (clavicle, collar), if any.
    pub shoulder: Option<RigJoint>,
    /// Shoulder joint (the upper arm's root), if the rig has arms.
    pub upper_arm: Option<RigJoint>,
    /// Elbow, if the rig has arms.
    pub elbow: Option<RigJoint>,
    /// Wrist, if the rig has arms.
    pub wrist: Option<RigJoint>,
}

impl SideJoints {
    /// Limb joint `k`: hip, knee, ankle, toe, shoulder, upper arm, elbow, wrist.
    fn get(&self, k: usize) -> Option<&RigJoint> {
        match k {
            0 => Some(&self.hip),
            1 => Some(&self.knee),
            2 => Some(&self.ankle),
            3 => self.toe.as_ref(),
            4 => self.shoulder.as_ref(),
            5 => self.upper_arm.as_ref(),
            6 => self.elbow.as_ref(),
            _ => self.wrist.as_ref(),
        }
    }
}

/// Which clip joint plays each role (see the module docs for how they are chosen).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rig {
    /// The convention the names follow ([`Convention::Custom`] for a joint map).
    pub convention: Convention,
    /// The pelvis.
    pub hips: RigJoint,
    /// The spine base (the first spine joint above the hips).
    pub spine: RigJoint,
    /// The chest: the highest spine joint below the neck; the torso follows its rotation. The
    /// same joint as [`Rig::spine`] in a rig with one spine joint.
    pub chest: RigJoint,
    /// The neck, if any.
    pub neck: Option<RigJoint>,
    /// The head, if any.
    pub head: Option<RigJoint>,
    /// The right limbs.
    pub right: SideJoints,
    /// The left limbs.
    pub left: SideJoints,
}

impl Rig {
    /// The joint in `role`, if the rig has one.
    #[must_use]
    pub fn get(&self, role: Role) -> Option<&RigJoint> {
        let i = role as usize;
        match i {
            0 => Some(&self.hips),
            1 => Some(&self.spine),
            2 => Some(&self.chest),
            3 => self.neck.as_ref(),
            4 => self.head.as_ref(),
            5..13 => self.right.get(i - 5),
            _ => self.left.get(i - 13),
        }
    }

    /// One side's limbs.
    #[must_use]
    pub fn side(&self, side: Side) -> &SideJoints {
        match side {
            Side::Right => &self.right,
            Side::Left => &self.left,
        }
    }

    /// Whether both feet have a toe joint.
    #[must_use]
    pub fn has_toes(&self) -> bool {
        self.right.toe.is_some() && self.left.toe.is_some()
    }

    /// The joint map that gives this rig (every role, `""` for absent ones), for `--joints`.
    #[must_use]
    pub fn to_map(&self) -> String {
        let mut out = format!("# Sinew joint map ({}): role = \"JointName\"\n", self.convention);
        role_lines(&mut out, &|r| self.get(r).map(|j| j.name.as_str()));
        out
    }

    /// Joint indices per role, indexed like [`Role::ALL`].
    #[cfg(test)]
    fn assignment(&self) -> Assignment {
        std::array::from_fn(|i| self.get(Role::ALL[i]).map(|j| j.index))
    }
}

impl std::fmt::Display for Rig {
    /// One line: the convention and every role's joint.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} rig:", self.convention)?;
        let mut sep = " ";
        for role in Role::ALL {
            if let Some(j) = self.get(role) {
                write!(f, "{sep}{role} = {}", j.name)?;
                sep = ", ";
            }
        }
        if !self.has_toes() {
            f.write_str(" (no toe joints)")?;
        }
        Ok(())
    }
}

/// Why a rig could not be recognized or read. Map-file errors name the file and line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RigError {
    /// The joint names follow no known convention (or lack a leg, the spine…).
    #[error(
        "the BVH skeleton's joint names follow no known convention: found no joint for {}{}.\n\
         The clip's joints:\n{joints}\n\
         Write a joint map (one `role = \"JointName\"` line per role: {}) and pass it with \
         `--joints MAP.toml`; a starter map lists every role with its best guess",
        roles_list(.missing),
        found_list(.found),
        roles_list(&Role::ALL)
    )]
    Unrecognized {
        /// The required roles no joint was found for.
        missing: Vec<Role>,
        /// The roles that were found, with their joints' names.
        found: Vec<(Role, String)>,
        /// The clip's joint names, one a line, indented by depth ([`joint_listing`]).
        joints: String,
    },
    /// A line of a map file that is not `role = "JointName"`.
    #[error("{}:{line}: {message}", .path.display())]
    MapSyntax {
        /// The map file.
        path: PathBuf,
        /// The line (from 1).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A map-file key that is no role.
    #[error("{}:{line}: unknown role `{role}`; the roles are {}", .path.display(), roles_list(&Role::ALL))]
    UnknownRole {
        /// The map file.
        path: PathBuf,
        /// The line (from 1).
        line: usize,
        /// The key.
        role: String,
    },
    /// A role given twice.
    #[error("{}:{line}: `{role}` is given twice (first on line {first_line})", .path.display())]
    DuplicateRole {
        /// The map file.
        path: PathBuf,
        /// The line of the second.
        line: usize,
        /// The role.
        role: Role,
        /// The line of the first.
        first_line: usize,
    },
    /// A map-file joint name that is not in the clip.
    #[error(
        "{}:{line}: {role} = \"{joint}\": the clip has no joint `{joint}`{} (names are exact; the clip's joints: {joints})",
        .path.display(),
        did_you_mean(.similar)
    )]
    UnknownJoint {
        /// The map file.
        path: PathBuf,
        /// The line (from 1).
        line: usize,
        /// The role.
        role: Role,
        /// The name given.
        joint: String,
        /// A clip joint whose name differs only in case, separators or namespace.
        similar: Option<String>,
        /// The clip's joint names, comma-separated.
        joints: String,
    },
    /// A map that leaves a required role out (or gives it `""`).
    #[error("{}: the map gives no joint for {} (required)", .path.display(), roles_list(.missing))]
    MissingRoles {
        /// The map file.
        path: PathBuf,
        /// The required roles without a joint.
        missing: Vec<Role>,
    },
    /// A map whose joints are not in anatomical order (a knee not below its hip, one joint in
    /// two roles…).
    #[error("{}:{line}: {message}", .path.display())]
    Structure {
        /// The map file.
        path: PathBuf,
        /// The line of the role at fault.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A map file that cannot be read or written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

fn roles_list(roles: &[Role]) -> String {
    roles.iter().map(|r| r.key()).collect::<Vec<_>>().join(", ")
}

fn found_list(found: &[(Role, String)]) -> String {
    if found.is_empty() {
        return String::new();
    }
    let list: Vec<String> = found.iter().map(|(r, n)| format!("{r} = {n}")).collect();
    format!(" (found: {})", list.join(", "))
}

fn did_you_mean(similar: &Option<String>) -> String {
    similar.as_ref().map_or_else(String::new, |s| format!(" (did you mean `{s}`?)"))
}

/// Recognizes the clip's rig from its joint names and hierarchy (see the module docs).
///
/// # Errors
/// [`RigError::Unrecognized`] if a required role (hips, spine, chest, a leg's hip, knee or
/// ankle) has no joint; its message lists the clip's joints and the missing roles.
pub fn recognize(bvh: &Bvh) -> Result<Rig, RigError> {
    let (a, convention) = analyse(bvh);
    build(bvh, convention, &a).map_err(|missing| RigError::Unrecognized {
        missing,
        found: Role::ALL.into_iter().filter_map(|r| a[r as usize].map(|j| (r, bvh.joints[j].name.clone()))).collect(),
        joints: joint_listing(bvh),
    })
}

/// The rig given by joint map `text` (read from `path`, named in errors): `role = "JointName"`
/// lines, `#` comments and blank lines. Joint names are exact; `""` leaves an optional role
/// out. The rig's convention is [`Convention::Custom`].
///
/// # Errors
/// [`RigError::MapSyntax`] for a line that is not `role = "JointName"`,
/// [`RigError::UnknownRole`], [`RigError::DuplicateRole`], [`RigError::UnknownJoint`] (each
/// naming the line), [`RigError::MissingRoles`] for a required role left out, and
/// [`RigError::Structure`] for joints out of anatomical order (a knee not below its hip, an
/// ankle not below its knee, one joint in two roles…).
pub fn from_map(bvh: &Bvh, text: &str, path: &Path) -> Result<Rig, RigError> {
    let mut a: Assignment = [None; Role::COUNT];
    let mut lines = [0usize; Role::COUNT];
    for entry in parse_map(text, path)? {
        let r = entry.role as usize;
        if lines[r] != 0 {
            return Err(RigError::DuplicateRole {
                path: path.to_owned(),
                line: entry.line,
                role: entry.role,
                first_line: lines[r],
            });
        }
        lines[r] = entry.line;
        if entry.joint.is_empty() {
            continue;
        }
        let Some(index) = bvh.joint_index(&entry.joint) else {
            let key = squash(strip_namespace(&entry.joint));
            let similar = bvh.joints.iter().find(|j| squash(strip_namespace(&j.name)) == key).map(|j| j.name.clone());
            return Err(RigError::UnknownJoint {
                path: path.to_owned(),
                line: entry.line,
                role: entry.role,
                joint: entry.joint,
                similar,
                joints: bvh.joints.iter().map(|j| j.name.as_str()).collect::<Vec<_>>().join(", "),
            });
        };
        a[r] = Some(index);
    }
    let missing: Vec<Role> = Role::ALL.into_iter().filter(|r| r.is_required() && a[*r as usize].is_none()).collect();
    if !missing.is_empty() {
        return Err(RigError::MissingRoles { path: path.to_owned(), missing });
    }
    let tree = Tree::new(bvh);
    if let Some(problem) = structure_problem(&tree, &a) {
        let name = |r: Role| a[r as usize].map_or("", |j| bvh.joints[j].name.as_str());
        let (role, message) = match problem {
            Problem::NotBelow { role, parent } => (
                role,
                format!(
                    "{role} = \"{}\" is not below {parent} = \"{}\" (line {}) in the clip's hierarchy",
                    name(role),
                    name(parent),
                    lines[parent as usize]
                ),
            ),
            Problem::Shared { role, other } => (
                role,
                format!(
                    "{role} = \"{}\" is also {other} (line {}): a joint plays one role (only spine and chest may share)",
                    name(role),
                    lines[other as usize]
                ),
            ),
        };
        return Err(RigError::Structure { path: path.to_owned(), line: lines[role as usize], message });
    }
    build(bvh, Convention::Custom, &a).map_err(|missing| RigError::MissingRoles { path: path.to_owned(), missing })
}

/// Reads the joint map at `path` and applies it to the clip ([`from_map`]).
///
/// # Errors
/// [`RigError::Io`] if the file cannot be read, otherwise as [`from_map`].
pub fn read_map(bvh: &Bvh, path: &Path) -> Result<Rig, RigError> {
    let text = std::fs::read_to_string(path).map_err(|source| RigError::Io { path: path.to_owned(), source })?;
    from_map(bvh, &text, path)
}

/// A joint map to fill in for the clip: a comment listing the clip's joints (indented by
/// depth), then every role with its best guess (`""` where there is none). For a recognized
/// clip, [`from_map`] of it gives the recognized joints.
#[must_use]
pub fn starter_map(bvh: &Bvh) -> String {
    let (a, convention) = analyse(bvh);
    let complete = build(bvh, convention, &a).is_ok();
    let mut out = String::from(
        "# Sinew joint map for a BVH clip (`--joints MAP.toml`): one `role = \"JointName\"` line per role,\n\
         # with the clip's exact joint names. \"\" leaves an optional role out; hips, spine, chest\n\
         # and each leg's hip, knee and ankle are required.\n",
    );
    if complete {
        let _ = writeln!(out, "# The guesses below recognize the clip as {convention}.");
    } else {
        out.push_str("# The clip follows no known convention: the guesses below are partial; fill in the rest.\n");
    }
    out.push_str("#\n# The clip's joints (indented by depth):\n");
    for line in joint_listing(bvh).lines() {
        let _ = writeln!(out, "#{line}");
    }
    out.push('\n');
    role_lines(&mut out, &|r| a[r as usize].map(|j| bvh.joints[j].name.as_str()));
    out
}

/// Writes the clip's [`starter_map`] to `path`.
///
/// # Errors
/// [`RigError::Io`] if the file cannot be written.
pub fn write_starter_map(bvh: &Bvh, path: &Path) -> Result<(), RigError> {
    std::fs::write(path, starter_map(bvh)).map_err(|source| RigError::Io { path: path.to_owned(), source })
}

/// The clip's joint names, one a line, each indented by two spaces per level of depth (plus
/// two), in file order.
#[must_use]
pub fn joint_listing(bvh: &Bvh) -> String {
    let tree = Tree::new(bvh);
    let mut out = String::new();
    for (j, joint) in bvh.joints.iter().enumerate() {
        let _ = writeln!(out, "{:width$}{}", "", joint.name, width = 2 + 2 * tree.depth[j]);
    }
    out.truncate(out.trim_end().len());
    out
}

/// The `role = "Name"  # description` lines of a map, every role, comments aligned.
fn role_lines<'a>(out: &mut String, name: &dyn Fn(Role) -> Option<&'a str>) {
    let assignments: Vec<String> =
        Role::ALL.into_iter().map(|r| format!("{} = {}", r.key(), quote(name(r).unwrap_or("")))).collect();
    let width = assignments.iter().map(|s| s.chars().count()).max().unwrap_or(0);
    for (r, text) in Role::ALL.into_iter().zip(&assignments) {
        let side = r.side().map_or(String::new(), |s| format!("{} ", s.key()));
        let _ = writeln!(out, "{text:width$}  # {side}{}", r.description());
    }
}

/// A TOML basic string.
fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\t' => out.push_str("\\t"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// One `role = "JointName"` line of a map file.
struct MapEntry {
    line: usize,
    role: Role,
    joint: String,
}

/// The entries of map file `text` (from `path`), in order.
fn parse_map(text: &str, path: &Path) -> Result<Vec<MapEntry>, RigError> {
    let syntax = |line: usize, message: String| RigError::MapSyntax { path: path.to_owned(), line, message };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut entries = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let s = raw.trim();
        if s.is_empty() || s.starts_with('#') {
            continue;
        }
        if s.starts_with('[') {
            return Err(syntax(
                line,
                format!("`{s}`: tables are not part of a joint map; write `role = \"JointName\"` lines"),
            ));
        }
        let Some((key, rest)) = s.split_once('=') else {
            return Err(syntax(line, format!("`{s}`: expected `role = \"JointName\"`")));
        };
        let key = key.trim();
        if key.is_empty() || !key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            return Err(syntax(line, format!("`{key}` is not a role name: expected `role = \"JointName\"`")));
        }
        let (joint, after) = string_value(rest.trim_start()).map_err(|message| syntax(line, message))?;
        let after = after.trim_start();
        if !(after.is_empty() || after.starts_with('#')) {
            return Err(syntax(line, format!("unexpected `{after}` after the joint name")));
        }
        let Some(role) = Role::from_key(key) else {
            return Err(RigError::UnknownRole { path: path.to_owned(), line, role: key.to_owned() });
        };
        entries.push(MapEntry { line, role, joint });
    }
    Ok(entries)
}

/// A quoted TOML string at the start of `s` (basic `"…"` with `\"`, `\\`, `\t` escapes, or
/// literal `'…'`) and the text after it.
fn string_value(s: &str) -> Result<(String, &str), String> {
    let mut chars = s.char_indices();
    match chars.next() {
        Some((_, '"')) => {
            let mut out = String::new();
            let mut escaped = false;
            for (i, c) in chars {
                if escaped {
                    match c {
                        '"' | '\\' => out.push(c),
                        't' => out.push('\t'),
                        other => return Err(format!("unknown escape `\\{other}` in the joint name")),
                    }
                    escaped = false;
                } else if c == '\\' {
                    escaped = true;
                } else if c == '"' {
                    return Ok((out, &s[i + 1..]));
                } else {
                    out.push(c);
                }
            }
            Err("the joint name has no closing `\"`".to_owned())
        }
        Some((_, '\'')) => match s[1..].find('\'') {
            Some(k) => Ok((s[1..1 + k].to_owned(), &s[2 + k..])),
            None => Err("the joint name has no closing `'`".to_owned()),
        },
        _ => Err(format!("`{s}`: the joint name must be a quoted string, e.g. `hips = \"Hips\"`")),
    }
}

// ---------------------------------------------------------------------------------------------
// Recognition.

/// Joint indices per role, indexed like [`Role::ALL`].
type Assignment = [Option<usize>; Role::COUNT];

/// What a joint's name says it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Part {
    Hips,
    Spine,
    Neck,
    Head,
    /// CMU's zero-length `LHipJoint`/`RHipJoint`.
    HipHelper,
    Thigh,
    Knee,
    Ankle,
    Toe,
    Clavicle,
    /// Clavicle (HumanIK, CMU, Bandai Namco) or upper arm (Biovision): the hierarchy decides.
    Shoulder,
    UpperArm,
    Elbow,
    Wrist,
}

/// A classified joint name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Class {
    part: Part,
    side: Option<Side>,
    /// The name without its side marker (normalized), e.g. `upleg`.
    base: &'static str,
    /// Whether the side marker came after the base (`UpperLeg_L`).
    side_after: bool,
}

/// Limb part names (normalized) that take a side marker.
const SIDED: [(&str, Part); 29] = [
    ("hipjoint", Part::HipHelper),
    ("upleg", Part::Thigh),
    ("upperleg", Part::Thigh),
    ("thigh", Part::Thigh),
    ("hip", Part::Thigh),
    ("femur", Part::Thigh),
    ("leg", Part::Knee),
    ("lowerleg", Part::Knee),
    ("knee", Part::Knee),
    ("shin", Part::Knee),
    ("calf", Part::Knee),
    ("shank", Part::Knee),
    ("foot", Part::Ankle),
    ("ankle", Part::Ankle),
    ("toebase", Part::Toe),
    ("toe", Part::Toe),
    ("toes", Part::Toe),
    ("ball", Part::Toe),
    ("collar", Part::Clavicle),
    ("clavicle", Part::Clavicle),
    ("shoulder", Part::Shoulder),
    ("arm", Part::UpperArm),
    ("upperarm", Part::UpperArm),
    ("humerus", Part::UpperArm),
    ("forearm", Part::Elbow),
    ("lowerarm", Part::Elbow),
    ("elbow", Part::Elbow),
    ("hand", Part::Wrist),
    ("wrist", Part::Wrist),
];

/// Torso part names (normalized), without a side. `spine`, `chest` and `neck` also take a
/// number (`spine2`, `neck1`).
const UNSIDED: [(&str, Part); 12] = [
    ("hips", Part::Hips),
    ("pelvis", Part::Hips),
    ("hip", Part::Hips),
    ("spine", Part::Spine),
    ("chest", Part::Spine),
    ("upperchest", Part::Spine),
    ("lowerback", Part::Spine),
    ("upperback", Part::Spine),
    ("torso", Part::Spine),
    ("abdomen", Part::Spine),
    ("neck", Part::Neck),
    ("head", Part::Head),
];

/// The joint name without a namespace (up to the last `:` or `|`).
fn strip_namespace(name: &str) -> &str {
    name.rsplit([':', '|']).next().unwrap_or(name)
}

/// Lowercase, without `_`, `-`, `.` and white space.
fn squash(name: &str) -> String {
    name.chars().filter(|c| !matches!(c, '_' | '-' | '.') && !c.is_whitespace()).flat_map(char::to_lowercase).collect()
}

/// What normalized name `n` says the joint is.
fn classify(n: &str) -> Option<Class> {
    let unsided = |part, base| Some(Class { part, side: None, base, side_after: false });
    if let Some(&(base, part)) = UNSIDED.iter().find(|(b, _)| *b == n) {
        return unsided(part, base);
    }
    for (stem, part) in [("spine", Part::Spine), ("chest", Part::Spine), ("neck", Part::Neck)] {
        if n.strip_prefix(stem).is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit())) {
            return unsided(part, stem);
        }
    }
    let mut found: Option<Class> = None;
    for (side, words) in [(Side::Right, ["right", "r"]), (Side::Left, ["left", "l"])] {
        for word in words {
            for (rest, side_after) in [(n.strip_prefix(word), false), (n.strip_suffix(word), true)] {
                let Some(&(base, part)) = rest.and_then(|rest| SIDED.iter().find(|(b, _)| *b == rest)) else {
                    continue;
                };
                match found {
                    None => found = Some(Class { part, side: Some(side), base, side_after }),
                    Some(f) if f.part == part && f.side == Some(side) => {}
                    Some(_) => return None,
                }
            }
        }
    }
    found
}

/// [`classify`] of normalized `n`, or of `n` without the number that the raw (namespace-free)
/// name ends in after a separator (`LeftUpLeg_01`).
fn classify_joint(raw: &str, n: &str) -> Option<Class> {
    classify(n).or_else(|| {
        let digits = raw.bytes().rev().take_while(u8::is_ascii_digit).count();
        let before = &raw[..raw.len() - digits];
        if digits == 0 || !before.ends_with(['_', '-', '.', ' ']) {
            return None;
        }
        n.strip_suffix(&raw[raw.len() - digits..]).and_then(classify)
    })
}

/// Bytes of the prefix every name shares (on a character boundary).
fn common_prefix(names: &[String]) -> usize {
    let Some(first) = names.first() else { return 0 };
    let mut n =
        names.iter().map(|s| first.bytes().zip(s.bytes()).take_while(|(a, b)| a == b).count()).min().unwrap_or(0);
    while !first.is_char_boundary(n) {
        n -= 1;
    }
    n
}

/// Bytes of the suffix every name shares (on a character boundary).
fn common_suffix(names: &[String]) -> usize {
    let Some(first) = names.first() else { return 0 };
    let mut n = names
        .iter()
        .map(|s| first.bytes().rev().zip(s.bytes().rev()).take_while(|(a, b)| a == b).count())
        .min()
        .unwrap_or(0);
    while !first.is_char_boundary(first.len() - n) {
        n -= 1;
    }
    n
}

/// Every joint's class, with a shared prefix/suffix removed when that recognizes more joints,
/// and whether the skeleton is Mixamo's.
fn classify_all(bvh: &Bvh) -> (Vec<Option<Class>>, bool) {
    let raw: Vec<&str> = bvh.joints.iter().map(|j| strip_namespace(&j.name)).collect();
    let norm: Vec<String> = raw.iter().map(|r| squash(r)).collect();
    let (p, s) = (common_prefix(&norm), common_suffix(&norm));
    let strip = |n: &'_ str, p: usize, s: usize| -> String {
        if p + s <= n.len() { n[p..n.len() - s].to_owned() } else { String::new() }
    };
    let mut best: Option<(usize, Vec<Option<Class>>, usize)> = None;
    for (pp, ss) in [(0, 0), (p, 0), (0, s), (p, s)] {
        let classes: Vec<Option<Class>> =
            raw.iter().zip(&norm).map(|(r, n)| classify_joint(r, &strip(n, pp, ss))).collect();
        let count = classes.iter().flatten().count();
        if best.as_ref().is_none_or(|(c, _, _)| count > *c) {
            best = Some((count, classes, pp));
        }
    }
    let (_, classes, prefix) = best.unwrap_or_default();
    let mixamo = bvh
        .joints
        .iter()
        .any(|j| j.name.rfind([':', '|']).is_some_and(|i| j.name[..i].to_lowercase().contains("mixamorig")))
        || norm.first().is_some_and(|n| n[..prefix].starts_with("mixamorig"));
    (classes, mixamo)
}

/// The hierarchy: parents and depths.
struct Tree {
    parent: Vec<Option<usize>>,
    depth: Vec<usize>,
}

impl Tree {
    fn new(bvh: &Bvh) -> Self {
        let n = bvh.joints.len();
        // Parents come before their children (the `Bvh` invariant); anything else is a root here.
        let parent: Vec<Option<usize>> =
            bvh.joints.iter().enumerate().map(|(i, j)| j.parent.filter(|&p| p < i)).collect();
        let mut depth = vec![0; n];
        for i in 0..n {
            depth[i] = parent[i].map_or(0, |p| depth[p] + 1);
        }
        Self { parent, depth }
    }

    /// Strict ancestors of `j`, nearest first.
    fn ancestors(&self, j: usize) -> impl Iterator<Item = usize> + '_ {
        std::iter::successors(self.parent[j], |&p| self.parent[p])
    }

    /// Whether `d` is a strict descendant of `a`.
    fn is_below(&self, d: usize, a: usize) -> bool {
        self.ancestors(d).any(|p| p == a)
    }

    /// The nearest strict ancestor of `j` with `pred`.
    fn nearest_ancestor(&self, j: usize, pred: impl Fn(usize) -> bool) -> Option<usize> {
        self.ancestors(j).find(|&p| pred(p))
    }

    /// The joint with `pred` nearest the root (then first in file order).
    fn topmost(&self, pred: impl Fn(usize) -> bool) -> Option<usize> {
        (0..self.parent.len()).filter(|&j| pred(j)).min_by_key(|&j| (self.depth[j], j))
    }
}

/// The best role assignment for the clip (possibly incomplete) and its convention.
fn analyse(bvh: &Bvh) -> (Assignment, Convention) {
    let (class, mixamo) = classify_all(bvh);
    let t = Tree::new(bvh);
    let is = |j: usize, part: Part, side: Option<Side>| class[j].is_some_and(|c| c.part == part && c.side == side);
    let is_any = |j: usize, parts: &[Part], side: Option<Side>| {
        class[j].is_some_and(|c| parts.contains(&c.part) && c.side == side)
    };
    let mut a: Assignment = [None; Role::COUNT];

    // Legs: the knee, then its thigh above, the ankle and the toe below.
    let mut thighs = [None; 2];
    for (s, side) in Side::BOTH.into_iter().enumerate() {
        let side = Some(side);
        let knee = t.topmost(|j| is(j, Part::Knee, side));
        let thigh = match knee {
            Some(k) => t.nearest_ancestor(k, |j| is(j, Part::Thigh, side)),
            None => t.topmost(|j| is(j, Part::Thigh, side)),
        };
        let above = knee.or(thigh);
        let ankle = t.topmost(|j| is(j, Part::Ankle, side) && above.is_none_or(|u| t.is_below(j, u)));
        let toe = ankle.and_then(|an| t.topmost(|j| is(j, Part::Toe, side) && t.is_below(j, an)));
        let roles = Role::limb(Side::BOTH[s]);
        for (role, joint) in roles.into_iter().zip([thigh, knee, ankle, toe]) {
            a[role as usize] = joint;
        }
        thighs[s] = thigh;
    }

    // Hips: a hips-named common ancestor of the thighs, else their nearest common ancestor.
    let is_hips = |j: usize| is(j, Part::Hips, None);
    let hips = match thighs {
        [Some(r), Some(l)] => {
            let common: Vec<usize> = t.ancestors(r).filter(|&p| t.is_below(l, p)).collect();
            common.iter().copied().find(|&j| is_hips(j)).or(common.first().copied())
        }
        [Some(x), None] | [None, Some(x)] => t.nearest_ancestor(x, is_hips).or_else(|| t.topmost(is_hips)),
        [None, None] => t.topmost(is_hips),
    };
    a[Role::Hips as usize] = hips;
    let in_legs = |j: usize| thighs.iter().flatten().any(|&th| j == th || t.is_below(j, th));
    let upper_body = |j: usize| hips.is_none_or(|h| t.is_below(j, h)) && !in_legs(j);

    // Arms: the elbow, then the upper arm and the clavicle above it, the wrist below.
    let mut arm_roots = Vec::new();
    for side in Side::BOTH {
        let roles = Role::limb(side);
        let side = Some(side);
        let elbow = t.topmost(|j| is(j, Part::Elbow, side) && upper_body(j));
        let upper = elbow.and_then(|e| t.nearest_ancestor(e, |j| is_any(j, &[Part::UpperArm, Part::Shoulder], side)));
        let shoulder =
            upper.and_then(|u| t.nearest_ancestor(u, |j| is_any(j, &[Part::Clavicle, Part::Shoulder], side)));
        let wrist = elbow.and_then(|e| t.topmost(|j| is(j, Part::Wrist, side) && t.is_below(j, e)));
        for (role, joint) in roles[4..].iter().zip([shoulder, upper, elbow, wrist]) {
            a[*role as usize] = joint;
        }
        arm_roots.extend(shoulder.or(upper));
    }

    // Neck and head.
    let neck = t.topmost(|j| is(j, Part::Neck, None) && upper_body(j));
    let head = t.topmost(|j| is(j, Part::Head, None) && neck.map_or(upper_body(j), |n| t.is_below(j, n)));
    a[Role::Neck as usize] = neck;
    a[Role::Head as usize] = head;

    // The spine: its joints on the path from the hips up to the neck (or the head, or where the
    // arms hang from); without any of those, the chain of spine joints above the hips.
    let top = neck.or(head).or_else(|| match arm_roots[..] {
        [r, l] => t.ancestors(r).find(|&p| t.is_below(l, p)),
        [x] => t.parent[x],
        _ => None,
    });
    let is_spine = |j: usize| is(j, Part::Spine, None);
    let spines: Vec<usize> = match (top, hips) {
        (Some(top), Some(h)) if t.is_below(top, h) => {
            let mut path: Vec<usize> =
                std::iter::once(top).chain(t.ancestors(top)).take_while(|&j| j != h).filter(|&j| is_spine(j)).collect();
            path.reverse();
            path
        }
        (None, Some(h)) => {
            let mut chain = Vec::new();
            let mut at = h;
            while let Some(next) =
                (0..bvh.joints.len()).find(|&j| t.parent[j] == Some(at) && is_spine(j) && !in_legs(j))
            {
                chain.push(next);
                at = next;
            }
            chain
        }
        _ => Vec::new(),
    };
    a[Role::Spine as usize] = spines.first().copied();
    a[Role::Chest as usize] = spines.last().copied();

    // Cross-check the hierarchy: drop a joint out of anatomical order (and what hangs off it).
    while let Some(problem) = structure_problem(&t, &a) {
        let role = match problem {
            Problem::NotBelow { role, .. } | Problem::Shared { role, .. } => role,
        };
        a[role as usize] = None;
    }
    (a, convention(&class, &a, mixamo))
}

/// The convention of a recognized assignment, from the leg joints' names.
fn convention(class: &[Option<Class>], a: &Assignment, mixamo: bool) -> Convention {
    if mixamo {
        return Convention::Mixamo;
    }
    let legs = Side::BOTH.map(|side| Role::limb(side).map(|r| a[r as usize].and_then(|j| class[j])));
    let both = |k: usize, base: &str| legs.iter().all(|l| l[k].is_some_and(|c| c.base == base));
    if both(0, "upperleg") && both(1, "lowerleg") && legs.iter().all(|l| l[0].is_some_and(|c| c.side_after)) {
        Convention::BandaiNamco
    } else if both(0, "hip") && both(1, "knee") && both(2, "ankle") {
        Convention::Biovision
    } else if both(0, "upleg") && both(1, "leg") && both(2, "foot") {
        let cmu_helpers = class.iter().flatten().any(|c| c.part == Part::HipHelper || c.base == "lowerback");
        if both(3, "toe") {
            Convention::Lafan1
        } else if cmu_helpers {
            Convention::Cmu
        } else {
            Convention::HumanIk
        }
    } else {
        Convention::Generic
    }
}

/// Why an assignment is out of anatomical order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Problem {
    /// `role`'s joint is not below `parent`'s.
    NotBelow { role: Role, parent: Role },
    /// `role`'s joint also plays `other` (an earlier role).
    Shared { role: Role, other: Role },
}

/// The roles a role's joint must be below: the first of them that has a joint.
fn must_be_below(role: Role) -> Vec<Role> {
    match role {
        Role::Hips => vec![],
        Role::Spine => vec![Role::Hips],
        Role::Chest => vec![Role::Spine],
        Role::Neck => vec![Role::Chest],
        Role::Head => vec![Role::Neck, Role::Chest],
        _ => {
            let side = role.side().unwrap_or(Side::Right);
            let l = Role::limb(side);
            let k = l.iter().position(|&r| r == role).unwrap_or(0);
            match k {
                0 => vec![Role::Hips],
                1..4 => vec![l[k - 1]],
                // Arms: below the spine base (shoulders may hang from any spine joint).
                _ => l[4..k].iter().rev().copied().chain([Role::Spine]).collect(),
            }
        }
    }
}

/// The first role (in [`Role::ALL`] order) whose joint is out of anatomical order.
fn structure_problem(t: &Tree, a: &Assignment) -> Option<Problem> {
    for role in Role::ALL {
        let Some(j) = a[role as usize] else { continue };
        if let Some(other) = Role::ALL[..role as usize]
            .iter()
            .copied()
            .find(|&o| a[o as usize] == Some(j) && !(o == Role::Spine && role == Role::Chest))
        {
            return Some(Problem::Shared { role, other });
        }
        let Some(parent) = must_be_below(role).into_iter().find(|p| a[*p as usize].is_some()) else { continue };
        let pj = a[parent as usize].unwrap_or(j);
        let ok = t.is_below(j, pj) || (role == Role::Chest && j == pj);
        if !ok {
            return Some(Problem::NotBelow { role, parent });
        }
    }
    None
}

/// The rig of a complete assignment, or the required roles it lacks.
fn build(bvh: &Bvh, convention: Convention, a: &Assignment) -> Result<Rig, Vec<Role>> {
    let missing: Vec<Role> = Role::ALL.into_iter().filter(|r| r.is_required() && a[*r as usize].is_none()).collect();
    let joint = |r: Role| a[r as usize].map(|index| RigJoint { index, name: bvh.joints[index].name.clone() });
    let side = |s: Side| {
        let l = Role::limb(s);
        Some(SideJoints {
            hip: joint(l[0])?,
            knee: joint(l[1])?,
            ankle: joint(l[2])?,
            toe: joint(l[3]),
            shoulder: joint(l[4]),
            upper_arm: joint(l[5]),
            elbow: joint(l[6]),
            wrist: joint(l[7]),
        })
    };
    let rig = || {
        Some(Rig {
            convention,
            hips: joint(Role::Hips)?,
            spine: joint(Role::Spine)?,
            chest: joint(Role::Chest)?,
            neck: joint(Role::Neck),
            head: joint(Role::Head),
            right: side(Side::Right)?,
            left: side(Side::Left)?,
        })
    };
    rig().ok_or(missing)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sinew_io::bvh::{BvhJoint, Channel, bvh_to_string, parse_bvh};

    /// A joint: name, parent, offset, End Site.
    type Row<'a> = (&'a str, Option<usize>, [f64; 3], Option<[f64; 3]>);

    /// A `Bvh` from (name, parent, offset, end site) rows, parents first: the root with six
    /// channels, the others with three rotations, and one zero frame. Checks the invariants by
    /// a write/parse round trip.
    fn skeleton(rows: &[Row<'_>]) -> Bvh {
        let mut joints = Vec::new();
        let mut first_channel = 0;
        for &(name, parent, offset, end_site) in rows {
            let channels = if parent.is_none() {
                vec![
                    Channel::Xposition,
                    Channel::Yposition,
                    Channel::Zposition,
                    Channel::Zrotation,
                    Channel::Yrotation,
                    Channel::Xrotation,
                ]
            } else {
                vec![Channel::Zrotation, Channel::Yrotation, Channel::Xrotation]
            };
            let n = channels.len();
            joints.push(BvhJoint { name: name.to_owned(), parent, offset, channels, first_channel, end_site });
            first_channel += n;
        }
        let bvh =
            Bvh { joints, frame_time: 1.0 / 30.0, frames: vec![vec![0.0; first_channel]], frame_lines: Vec::new() };
        assert_eq!(parse_bvh(&bvh_to_string(&bvh), Path::new("synthetic.bvh")).unwrap(), bvh);
        bvh
    }

    /// A `Bvh` from an indented tree (two spaces a level); leaves get an End Site.
    fn tree(text: &str) -> Bvh {
        let lines: Vec<(usize, &str)> = text
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| ((l.len() - l.trim_start().len()) / 2, l.trim()))
            .collect();
        let base = lines[0].0;
        let mut stack: Vec<usize> = Vec::new();
        let mut rows = Vec::new();
        for (i, &(depth, name)) in lines.iter().enumerate() {
            let depth = depth - base;
            stack.truncate(depth);
            let parent = stack.last().copied();
            let leaf = lines.get(i + 1).is_none_or(|&(d, _)| d - base <= depth);
            let offset = if parent.is_some() { [0.0, 1.0, 0.0] } else { [0.0; 3] };
            rows.push((name, parent, offset, leaf.then_some([0.0, 0.5, 0.0])));
            stack.push(i);
        }
        skeleton(&rows)
    }

    /// Asserts every role's joint name ("" for none), and that indices match names.
    fn expect(bvh: &Bvh, rig: &Rig, torso: [&str; 5], right: [&str; 8], left: [&str; 8]) {
        let expected: Vec<&str> = torso.into_iter().chain(right).chain(left).collect();
        let got: Vec<&str> = Role::ALL
            .into_iter()
            .map(|r| {
                rig.get(r).map_or("", |j| {
                    assert_eq!(bvh.joints[j.index].name, j.name);
                    j.name.as_str()
                })
            })
            .collect();
        assert_eq!(got, expected, "{rig}");
        assert_eq!(structure_problem(&Tree::new(bvh), &rig.assignment()), None);
    }

    /// A HumanIK-family side: `{p}{S}UpLeg`, … with `toe` as the toe joint's name part.
    fn humanik_side(p: &str, s: &str, toe: &str) -> [String; 8] {
        ["UpLeg", "Leg", "Foot", toe, "Shoulder", "Arm", "ForeArm", "Hand"]
            .map(|part| if part.is_empty() { String::new() } else { format!("{p}{s}{part}") })
    }

    fn strs(a: &[String; 8]) -> [&str; 8] {
        std::array::from_fn(|k| a[k].as_str())
    }

    const CMU: &str = "
Hips
  LHipJoint
    LeftUpLeg
      LeftLeg
        LeftFoot
          LeftToeBase
  RHipJoint
    RightUpLeg
      RightLeg
        RightFoot
          RightToeBase
  LowerBack
    Spine
      Spine1
        Neck
          Neck1
            Head
        LeftShoulder
          LeftArm
            LeftForeArm
              LeftHand
                LeftFingerBase
                  LFingers
                LThumb
        RightShoulder
          RightArm
            RightForeArm
              RightHand
                RightFingerBase
                  RFingers
                RThumb
";

    /// A HumanIK-family skeleton, each name `{p}Name`: legs with `{Side}{toe}` toe joints (none
    /// if `toe` is empty), the `spines` chain up to `Neck` → `Head`, arms with a thumb joint.
    fn humanik(p: &str, spines: &[&str], toe: &str) -> String {
        let mut out = String::new();
        let mut line = |depth: usize, name: String| {
            let _ = writeln!(out, "{:w$}{p}{name}", "", w = 2 * depth);
        };
        line(0, "Hips".into());
        for s in ["Right", "Left"] {
            for (k, part) in ["UpLeg", "Leg", "Foot", toe].into_iter().enumerate() {
                if !part.is_empty() {
                    line(1 + k, format!("{s}{part}"));
                }
            }
        }
        for (k, spine) in spines.iter().enumerate() {
            line(1 + k, (*spine).to_owned());
        }
        let d = 1 + spines.len();
        line(d, "Neck".into());
        line(d + 1, "Head".into());
        for s in ["Right", "Left"] {
            for (k, part) in ["Shoulder", "Arm", "ForeArm", "Hand", "HandThumb1"].into_iter().enumerate() {
                line(d + k, format!("{s}{part}"));
            }
        }
        out
    }

    const SPINE3: [&str; 4] = ["Spine", "Spine1", "Spine2", "Spine3"];

    #[test]
    fn cmu() {
        let bvh = tree(CMU);
        let rig = recognize(&bvh).unwrap();
        assert_eq!(rig.convention, Convention::Cmu);
        expect(
            &bvh,
            &rig,
            ["Hips", "LowerBack", "Spine1", "Neck", "Head"],
            strs(&humanik_side("", "Right", "ToeBase")),
            strs(&humanik_side("", "Left", "ToeBase")),
        );
        assert!(rig.has_toes());
        assert_eq!(rig.hips.index, 0);
        assert_eq!(rig.side(Side::Left).knee.name, "LeftLeg");
    }

    #[test]
    fn cmu_lowercase() {
        let bvh = tree(&CMU.to_lowercase());
        let rig = recognize(&bvh).unwrap();
        assert_eq!(rig.convention, Convention::Cmu);
        let low = |a: [String; 8]| a.map(|s| s.to_lowercase());
        expect(
            &bvh,
            &rig,
            ["hips", "lowerback", "spine1", "neck", "head"],
            strs(&low(humanik_side("", "Right", "ToeBase"))),
            strs(&low(humanik_side("", "Left", "ToeBase"))),
        );
    }

    #[test]
    fn humanik_spine3_chest_is_the_highest_spine_joint() {
        let bvh = tree(&humanik("", &SPINE3, "ToeBase"));
        let rig = recognize(&bvh).unwrap();
        assert_eq!(rig.convention, Convention::HumanIk);
        expect(
            &bvh,
            &rig,
            ["Hips", "Spine", "Spine3", "Neck", "Head"],
            strs(&humanik_side("", "Right", "ToeBase")),
            strs(&humanik_side("", "Left", "ToeBase")),
        );
    }

    #[test]
    fn humanik_with_a_shared_prefix_and_suffix() {
        let bvh = tree(&humanik("Character1_", &SPINE3, "ToeBase"));
        let rig = recognize(&bvh).unwrap();
        assert_eq!(rig.convention, Convention::HumanIk);
        let p = "Character1_";
        expect(
            &bvh,
            &rig,
            ["Character1_Hips", "Character1_Spine", "Character1_Spine3", "Character1_Neck", "Character1_Head"],
            strs(&humanik_side(p, "Right", "ToeBase")),
            strs(&humanik_side(p, "Left", "ToeBase")),
        );
        // Every joint `…_01`: a shared suffix.
        let text: String = humanik("", &SPINE3, "ToeBase").lines().map(|l| format!("{l}_01\n")).collect();
        let bvh = tree(&text);
        let rig = recognize(&bvh).unwrap();
        assert_eq!(rig.convention, Convention::HumanIk);
        assert_eq!(rig.chest.name, "Spine3_01");
        assert_eq!(rig.left.toe.as_ref().unwrap().name, "LeftToeBase_01");
        // Only some joints numbered: each is tried without its number.
        let bvh = tree(
            &humanik("", &SPINE3, "ToeBase").replace("LeftUpLeg", "LeftUpLeg_01").replace("RightLeg", "RightLeg.2"),
        );
        let rig = recognize(&bvh).unwrap();
        assert_eq!((rig.left.hip.name.as_str(), rig.right.knee.name.as_str()), ("LeftUpLeg_01", "RightLeg.2"));
    }

    #[test]
    fn mixamo() {
        let bvh = tree(
            "mixamorig:Hips
  mixamorig:LeftUpLeg
    mixamorig:LeftLeg
      mixamorig:LeftFoot
        mixamorig:LeftToeBase
          mixamorig:LeftToe_End
  mixamorig:RightUpLeg
    mixamorig:RightLeg
      mixamorig:RightFoot
        mixamorig:RightToeBase
          mixamorig:RightToe_End
  mixamorig:Spine
    mixamorig:Spine1
      mixamorig:Spine2
        mixamorig:Neck
          mixamorig:Head
            mixamorig:HeadTop_End
        mixamorig:LeftShoulder
          mixamorig:LeftArm
            mixamorig:LeftForeArm
              mixamorig:LeftHand
        mixamorig:RightShoulder
          mixamorig:RightArm
            mixamorig:RightForeArm
              mixamorig:RightHand
",
        );
        let rig = recognize(&bvh).unwrap();
        assert_eq!(rig.convention, Convention::Mixamo);
        let m = |a: [String; 8]| a.map(|s| s.replace("mixamorig", "mixamorig:"));
        expect(
            &bvh,
            &rig,
            ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:Spine2", "mixamorig:Neck", "mixamorig:Head"],
            strs(&m(humanik_side("mixamorig", "Right", "ToeBase"))),
            strs(&m(humanik_side("mixamorig", "Left", "ToeBase"))),
        );
        // Also without the colon: a prefix `mixamorig_` that every joint shares.
        let bvh = tree(&humanik("mixamorig_", &SPINE3[..3], "ToeBase"));
        let rig = recognize(&bvh).unwrap();
        assert_eq!((rig.convention, rig.chest.name.as_str()), (Convention::Mixamo, "mixamorig_Spine2"));
    }

    const BANDAI: &str = "
joint_Root
  Hips
    Spine
      Chest
        Neck
          Head
        Shoulder_L
          UpperArm_L
            LowerArm_L
              Hand_L
        Shoulder_R
          UpperArm_R
            LowerArm_R
              Hand_R
    UpperLeg_L
      LowerLeg_L
        Foot_L
          Toes_L
    UpperLeg_R
      LowerLeg_R
        Foot_R
          Toes_R
";

    fn bandai_side(s: &str) -> [String; 8] {
        ["UpperLeg", "LowerLeg", "Foot", "Toes", "Shoulder", "UpperArm", "LowerArm", "Hand"].map(|p| format!("{p}_{s}"))
    }

    #[test]
    fn bandai_namco() {
        let bvh = tree(BANDAI);
        let rig = recognize(&bvh).unwrap();
        assert_eq!(rig.convention, Convention::BandaiNamco);
        expect(
            &bvh,
            &rig,
            ["Hips", "Spine", "Chest", "Neck", "Head"],
            strs(&bandai_side("R")),
            strs(&bandai_side("L")),
        );
        assert_eq!(rig.hips.index, 1, "joint_Root is above the pelvis");
    }

    #[test]
    fn biovision_shoulder_is_the_upper_arm() {
        let bvh = tree(
            "
Hips
  LeftHip
    LeftKnee
      LeftAnkle
  RightHip
    RightKnee
      RightAnkle
  Chest
    LeftCollar
      LeftShoulder
        LeftElbow
          LeftWrist
    RightCollar
      RightShoulder
        RightElbow
          RightWrist
    Neck
      Head
",
        );
        let rig = recognize(&bvh).unwrap();
        assert_eq!(rig.convention, Convention::Biovision);
        let side = |s: &str| {
            ["Hip", "Knee", "Ankle", "", "Collar", "Shoulder", "Elbow", "Wrist"]
                .map(|p| if p.is_empty() { String::new() } else { format!("{s}{p}") })
        };
        expect(&bvh, &rig, ["Hips", "Chest", "Chest", "Neck", "Head"], strs(&side("Right")), strs(&side("Left")));
        assert!(!rig.has_toes());
    }

    #[test]
    fn lafan1() {
        let out = humanik("", &SPINE3[..3], "Toe");
        let bvh = tree(&out);
        let rig = recognize(&bvh).unwrap();
        assert_eq!(rig.convention, Convention::Lafan1, "{}", joint_listing(&bvh));
        expect(
            &bvh,
            &rig,
            ["Hips", "Spine", "Spine2", "Neck", "Head"],
            strs(&humanik_side("", "Right", "Toe")),
            strs(&humanik_side("", "Left", "Toe")),
        );
    }

    #[test]
    fn toe_less_humanik() {
        let bvh = tree(&humanik("", &SPINE3, ""));
        let rig = recognize(&bvh).unwrap();
        assert_eq!(rig.convention, Convention::HumanIk);
        expect(
            &bvh,
            &rig,
            ["Hips", "Spine", "Spine3", "Neck", "Head"],
            strs(&humanik_side("", "Right", "")),
            strs(&humanik_side("", "Left", "")),
        );
        assert!(!rig.has_toes());
        assert!(rig.to_string().contains("no toe joints"), "{rig}");
    }

    #[test]
    fn generic_synonyms_and_side_markers() {
        // Unreal-like names: `_l` suffixes, numbered spine.
        let bvh = tree(
            "
root
  pelvis
    spine_01
      spine_02
        spine_03
          clavicle_l
            upperarm_l
              lowerarm_l
                hand_l
          clavicle_r
            upperarm_r
              lowerarm_r
                hand_r
          neck_01
            head
    thigh_l
      calf_l
        foot_l
          ball_l
    thigh_r
      calf_r
        foot_r
          ball_r
",
        );
        let rig = recognize(&bvh).unwrap();
        assert_eq!(rig.convention, Convention::Generic);
        let side = |s: &str| {
            ["thigh", "calf", "foot", "ball", "clavicle", "upperarm", "lowerarm", "hand"].map(|p| format!("{p}_{s}"))
        };
        expect(&bvh, &rig, ["pelvis", "spine_01", "spine_03", "neck_01", "head"], strs(&side("r")), strs(&side("l")));
        // `L_`/`R_` prefixes, `.L` suffixes, no neck nor head: the spine ends where the arms hang.
        let bvh = tree(
            "
Hips
  L_Thigh
    L_Shin
      L_Foot
  R_Thigh
    R_Shin
      R_Foot
  Spine
    Chest
      shoulder.L
        upper_arm.L
          forearm.L
            hand.L
      shoulder.R
        upper_arm.R
          forearm.R
            hand.R
",
        );
        let rig = recognize(&bvh).unwrap();
        assert_eq!((rig.spine.name.as_str(), rig.chest.name.as_str()), ("Spine", "Chest"));
        assert_eq!((rig.left.hip.name.as_str(), rig.right.ankle.name.as_str()), ("L_Thigh", "R_Foot"));
        assert_eq!(rig.left.upper_arm.as_ref().unwrap().name, "upper_arm.L");
        assert_eq!(rig.right.shoulder.as_ref().unwrap().name, "shoulder.R");
        assert_eq!((rig.neck.as_ref(), rig.head.as_ref()), (None, None));
    }

    #[test]
    fn dictionary_is_unambiguous() {
        for (base, part) in SIDED {
            for (side, words) in [(Side::Right, ["right", "r"]), (Side::Left, ["left", "l"])] {
                for word in words {
                    for (name, after) in [(format!("{word}{base}"), false), (format!("{base}{word}"), true)] {
                        let c = classify(&name).unwrap_or_else(|| panic!("`{name}` unrecognized"));
                        assert_eq!((c.part, c.side, c.base, c.side_after), (part, Some(side), base, after), "{name}");
                    }
                }
            }
            // `hip` alone is the pelvis; the other limb names need a side.
            if base != "hip" {
                assert_eq!(classify(base), None, "`{base}` without a side");
            }
        }
        for (base, part) in UNSIDED {
            assert_eq!(classify(base).map(|c| (c.part, c.side)), Some((part, None)), "{base}");
        }
        assert_eq!(classify("spine12").map(|c| c.part), Some(Part::Spine));
        assert_eq!(classify("neck1").map(|c| c.part), Some(Part::Neck));
        assert_eq!(classify("lowerback").map(|c| c.side), Some(None));
        assert_eq!(classify("lfingers"), None);
        assert_eq!(classify("spinex"), None);
    }

    #[test]
    fn unrecognized_lists_the_joints_and_the_missing_roles() {
        let bvh = tree(
            "
Root
  Body
    LegA
      LegB
    Torso_A
  RightUpLeg
    RightLeg
      RightFoot
",
        );
        let err = recognize(&bvh).unwrap_err();
        let RigError::Unrecognized { missing, found, joints } = &err else { panic!("{err}") };
        assert!(missing.contains(&Role::LeftHip) && missing.contains(&Role::LeftKnee), "{missing:?}");
        assert!(missing.contains(&Role::Hips) && missing.contains(&Role::Spine), "{missing:?}");
        assert!(!missing.contains(&Role::RightKnee), "{missing:?}");
        assert!(found.contains(&(Role::RightKnee, "RightLeg".to_owned())), "{found:?}");
        assert!(joints.contains("\n    Body\n      LegA\n        LegB\n"), "{joints}");
        let message = err.to_string();
        println!("{message}");
        for name in ["Root", "Body", "LegA", "LegB", "Torso_A", "RightFoot"] {
            assert!(message.contains(&format!("  {name}\n")), "{message}");
        }
        assert!(message.contains("found no joint for hips, spine, chest, left_hip"), "{message}");
        assert!(message.contains("right_knee = RightLeg"), "{message}");
        assert!(message.contains("--joints MAP.toml"), "{message}");
    }

    #[test]
    fn starter_map_lists_roles_and_joints_and_round_trips() {
        let bvh = tree(&humanik("", &SPINE3, "").replace("RightUpLeg", "Thigh_Rt").replace("LeftUpLeg", "Thigh_Lf"));
        let map = starter_map(&bvh);
        assert!(recognize(&bvh).is_err());
        for role in Role::ALL {
            assert!(map.lines().any(|l| l.starts_with(&format!("{} = \"", role.key()))), "{role}\n{map}");
        }
        assert!(map.contains("\n#    Thigh_Rt\n#      RightLeg\n"), "{map}");
        assert!(map.contains("right_hip = \"\""), "{map}");
        assert!(map.contains("right_knee = \"RightLeg\""), "{map}");
        assert!(map.contains("chest = \"Spine3\""), "{map}");
        assert!(map.contains("partial"), "{map}");
        // Filled in, it reads back.
        let filled = map
            .replace("right_hip = \"\"", "right_hip = \"Thigh_Rt\"")
            .replace("left_hip = \"\"", "left_hip = \"Thigh_Lf\"");
        let rig = from_map(&bvh, &filled, Path::new("map.toml")).unwrap();
        assert_eq!(rig.convention, Convention::Custom);
        assert_eq!((rig.right.hip.name.as_str(), rig.left.knee.name.as_str()), ("Thigh_Rt", "LeftLeg"));
        // A recognized clip's starter map (and `to_map`) give the recognized rig.
        for text in [CMU, BANDAI] {
            let bvh = tree(text);
            let rig = recognize(&bvh).unwrap();
            let map = starter_map(&bvh);
            assert!(map.contains(&format!("recognize the clip as {}", rig.convention)), "{map}");
            for map in [map, rig.to_map()] {
                let read = from_map(&bvh, &map, Path::new("map.toml")).unwrap();
                assert_eq!(Rig { convention: rig.convention, ..read }, rig);
            }
        }
    }

    #[test]
    fn write_starter_map_to_a_file() {
        let bvh = tree(BANDAI);
        let path = std::env::temp_dir().join(format!("sinew-rig-starter-{}.toml", std::process::id()));
        write_starter_map(&bvh, &path).unwrap();
        let rig = read_map(&bvh, &path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(rig.chest.name, "Chest");
        let missing = Path::new("/nonexistent/sinew/map.toml");
        let err = read_map(&bvh, missing).unwrap_err();
        assert!(matches!(err, RigError::Io { .. }) && err.to_string().contains("/nonexistent/sinew/map.toml"));
    }

    const GOOD_MAP: &str = "\u{feff}# Bandai Namco, by hand
hips = \"Hips\"
spine = 'Spine'   # literal string
chest = \"Chest\" # the torso follows it

neck = \"\"
head = \"Head\"
right_hip = \"UpperLeg_R\"
right_knee = \"LowerLeg_R\"
right_ankle = \"Foot_R\"
right_toe = \"Toes_R\"
left_hip   =   \"UpperLeg_L\"
left_knee = \"LowerLeg_L\"
left_ankle = \"Foot_L\"
left_elbow = \"LowerArm_L\"
";

    #[test]
    fn map_file_good() {
        let bvh = tree(BANDAI);
        let rig = from_map(&bvh, GOOD_MAP, Path::new("bandai.toml")).unwrap();
        assert_eq!(rig.convention, Convention::Custom);
        expect(
            &bvh,
            &rig,
            ["Hips", "Spine", "Chest", "", "Head"],
            ["UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R", "", "", "", ""],
            ["UpperLeg_L", "LowerLeg_L", "Foot_L", "", "", "", "LowerArm_L", ""],
        );
        // Escapes, and names with spaces and colons.
        let bvh = tree("a:Hips\n  Bip01 L Thigh\n    b\\c\n      d\"e\n  Spine\n  R\n    RK\n      RA\n");
        let map = "hips = \"a:Hips\"\nspine = \"Spine\"\nchest = \"Spine\"\nleft_hip = \"Bip01 L Thigh\"\n\
                   left_knee = \"b\\\\c\"\nleft_ankle = \"d\\\"e\"\nright_hip = \"R\"\nright_knee = \"RK\"\n\
                   right_ankle = \"RA\"\n";
        let rig = from_map(&bvh, map, Path::new("m.toml")).unwrap();
        assert_eq!((rig.left.knee.name.as_str(), rig.left.ankle.name.as_str()), ("b\\c", "d\"e"));
        assert_eq!(rig.spine, rig.chest);
        assert_eq!(from_map(&bvh, &rig.to_map(), Path::new("again.toml")).unwrap(), rig);
    }

    fn map_err(bvh: &Bvh, text: &str) -> (RigError, String) {
        let err = from_map(bvh, text, Path::new("dir/map.toml")).unwrap_err();
        let message = err.to_string();
        (err, message)
    }

    #[test]
    fn map_file_bad_lines() {
        let bvh = tree(BANDAI);
        for (text, line, what) in [
            ("hips \"Hips\"\n", 1, "expected `role = \"JointName\"`"),
            ("# c\n\nhips = Hips\n", 3, "must be a quoted string"),
            ("hips = \"Hips\n", 1, "no closing `\"`"),
            ("hips = 'Hips\n", 1, "no closing `'`"),
            ("hips = \"Hips\" extra\n", 1, "unexpected `extra`"),
            ("hips = \"Hi\\ps\"\n", 1, "unknown escape"),
            ("[joints]\nhips = \"Hips\"\n", 1, "tables are not part"),
            ("\nleft hip = \"UpperLeg_L\"\n", 2, "is not a role name"),
        ] {
            let (err, message) = map_err(&bvh, text);
            assert!(matches!(err, RigError::MapSyntax { line: l, .. } if l == line), "{text:?}: {err:?}");
            assert!(message.starts_with(&format!("dir/map.toml:{line}: ")), "{message}");
            assert!(message.contains(what), "{text:?}: {message}");
        }
    }

    #[test]
    fn map_file_unknown_role_and_joint() {
        let bvh = tree(BANDAI);
        let (err, message) = map_err(&bvh, "hips = \"Hips\"\npelvis = \"Hips\"\n");
        assert!(matches!(&err, RigError::UnknownRole { line: 2, role, .. } if role == "pelvis"), "{err:?}");
        assert!(message.starts_with("dir/map.toml:2: unknown role `pelvis`"), "{message}");
        assert!(message.contains("right_upper_arm"), "{message}");

        let (err, message) = map_err(&bvh, "hips = \"Hips\"\n# c\nright_knee = \"lowerleg_r\"\n");
        assert!(matches!(&err, RigError::UnknownJoint { line: 3, role: Role::RightKnee, .. }), "{err:?}");
        assert!(message.starts_with("dir/map.toml:3: right_knee = \"lowerleg_r\""), "{message}");
        assert!(message.contains("did you mean `LowerLeg_R`?"), "{message}");
        assert!(message.contains("joint_Root, Hips, Spine"), "{message}");
        let (_, message) = map_err(&bvh, "hips = \"Pelvis\"\n");
        assert!(!message.contains("did you mean"), "{message}");

        let (err, message) = map_err(&bvh, "hips = \"Hips\"\nhips = \"Spine\"\n");
        assert!(matches!(err, RigError::DuplicateRole { line: 2, first_line: 1, role: Role::Hips, .. }));
        assert!(message.contains("first on line 1"), "{message}");
    }

    #[test]
    fn map_file_missing_roles_and_structure() {
        let bvh = tree(BANDAI);
        let (err, message) = map_err(&bvh, "hips = \"Hips\"\nspine = \"Spine\"\nchest = \"Chest\"\nleft_toe = \"\"\n");
        let RigError::MissingRoles { missing, .. } = &err else { panic!("{err:?}") };
        assert_eq!(missing.len(), 6);
        assert!(message.contains("right_hip, right_knee, right_ankle, left_hip"), "{message}");
        // A knee above its hip: the knee's line.
        let swapped = GOOD_MAP
            .replace("right_hip = \"UpperLeg_R\"", "right_hip = \"LowerLeg_R\"")
            .replace("right_knee = \"LowerLeg_R\"", "right_knee = \"UpperLeg_R\"");
        let (err, message) = map_err(&bvh, &swapped);
        assert!(matches!(err, RigError::Structure { line: 9, .. }), "{err:?}");
        assert!(message.contains("right_knee = \"UpperLeg_R\" is not below right_hip = \"LowerLeg_R\" (line 8)"));
        // One joint in two roles.
        let shared = GOOD_MAP.replace("head = \"Head\"", "head = \"Chest\"");
        let (err, message) = map_err(&bvh, &shared);
        assert!(matches!(err, RigError::Structure { line: 7, .. }), "{err:?}: {message}");
        assert!(message.contains("is also chest (line 4)"), "{message}");
    }

    /// The real clips of `../shared/data/mocap` (see `rigs/SOURCES.md`).
    #[test]
    fn real_clips() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/mocap");
        let clips = [
            ("rigs/bandai_dataset-2_walk-turn-left_normal_001.bvh", Convention::BandaiNamco, true),
            ("rigs/bandai_dataset-2_run_normal_002.bvh", Convention::BandaiNamco, true),
            ("rigs/bvhmatlab_milad.bvh", Convention::HumanIk, false),
            ("walk_cmu_02_01.bvh", Convention::Cmu, true),
        ];
        for (file, convention, toes) in clips {
            let path = dir.join(file);
            if !path.exists() {
                let ci = std::env::var("CI").unwrap_or_default();
                assert!(ci.is_empty(), "{} is absent, but CI={ci:?} is set: CI must have ../shared", path.display());
                println!("SKIPPED real_clips: {} is absent", path.display());
                return;
            }
            let bvh = sinew_io::bvh::read_bvh(&path).unwrap();
            let rig = recognize(&bvh).unwrap();
            println!("{file}: {rig}");
            assert_eq!(rig.convention, convention, "{file}: {rig}");
            assert_eq!(rig.has_toes(), toes, "{file}: {rig}");
            assert_eq!(structure_problem(&Tree::new(&bvh), &rig.assignment()), None);
            assert!(rig.right.wrist.is_some() && rig.left.elbow.is_some(), "{file}: {rig}");
            match convention {
                Convention::BandaiNamco => {
                    assert_eq!((rig.hips.name.as_str(), rig.chest.name.as_str()), ("Hips", "Chest"));
                    assert_eq!(rig.left.ankle.name, "Foot_L");
                }
                Convention::HumanIk => {
                    assert_eq!((rig.spine.name.as_str(), rig.chest.name.as_str()), ("Spine", "Spine3"));
                    assert_eq!(rig.right.ankle.name, "RightFoot");
                    assert!(bvh.joints[rig.right.ankle.index].end_site.is_some());
                }
                _ => assert_eq!(rig.chest.name, "Spine1"),
            }
        }
    }
}
