//! BVH motion capture: parsing, exact round trips, forward kinematics, and typed errors naming
//! file and line for bad input (nothing panics).
//!
//! The real-clip tests read the four CMU clips in `../shared/data/mocap/` (conventions and the
//! reference figures are in its `SOURCES.md`); they are skipped, with a printed `SKIPPED` line,
//! when the shared data are absent, and fail instead when `CI` is set (CI must have them).

use std::path::{Path, PathBuf};

use nalgebra::{Rotation3, Vector3};
use sinew_io::bvh::{CMU_METRES_PER_UNIT, Channel};
use sinew_io::{Bvh, BvhJoint, BvhPose, ImportError, bvh_to_string, parse_bvh, read_bvh, write_bvh};

const FILE: &str = "test.bvh";

/// Two roots, every channel order and count from 0 to 6, zero-length joints, End Sites, a
/// trailing space on the root CHANNELS line, `{` on the name line, a multi-word name, a
/// lower-case keyword, CRLF line endings in places, and `.5`-style numbers.
const SMALL: &str = "HIERARCHY\n\
ROOT Hips\n\
{\n\
\tOFFSET 0.00000 0.00000 0.00000\n\
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation \n\
\tJOINT LHipJoint\n\
\t{\n\
\t\tOFFSET 0 0 0\n\
\t\tCHANNELS 0\n\
\t\tJOINT LeftUpLeg {\n\
\t\t\tOFFSET 1.65674 -1.80282 0.62477\n\
\t\t\tCHANNELS 3 Xrotation Yrotation Zrotation\r\n\
\t\t\tEnd Site\n\
\t\t\t{\n\
\t\t\t\tOFFSET 2.59720 -7.13576 0.00000\n\
\t\t\t}\n\
\t\t}\n\
\t}\n\
\tjoint Left Arm\n\
\t{\n\
\t\tOFFSET 0 5 .5\n\
\t\tCHANNELS 2 Yrotation Zposition\n\
\t}\n\
}\n\
ROOT Prop\n\
{\n\
\tOFFSET 10 0 0\n\
\tCHANNELS 1 Yposition\n\
\tEnd Site { OFFSET 0 1 0 }\n\
}\n\
MOTION\n\
Frames: 3\n\
Frame Time: .0083333\n\
1 2 3 10 20 30 -5 15 -25 40 1 -1\n\
\n\
-0.0000 2.5 3 0 0 0 0 0 0 0 0 0\r\n\
1e-3 16.7048 -30.1003 -21 0 21 0 -21 0 8 7 -2.5\n\
\n";

fn small() -> Bvh {
    parse_bvh(SMALL, Path::new(FILE)).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn parses_hierarchy_and_motion() {
    let bvh = small();
    let names: Vec<&str> = bvh.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["Hips", "LHipJoint", "LeftUpLeg", "Left Arm", "Prop"]);
    let parents: Vec<Option<usize>> = bvh.joints.iter().map(|j| j.parent).collect();
    assert_eq!(parents, [None, Some(0), Some(1), Some(0), None]);
    let firsts: Vec<usize> = bvh.joints.iter().map(|j| j.first_channel).collect();
    assert_eq!(firsts, [0, 6, 6, 9, 11]);
    assert_eq!(bvh.channel_count(), 12);
    assert_eq!(bvh.joints[2].channels, [Channel::Xrotation, Channel::Yrotation, Channel::Zrotation]);
    assert_eq!(bvh.joints[3].channels, [Channel::Yrotation, Channel::Zposition]);
    assert!(bvh.joints[1].channels.is_empty());
    assert_eq!(bvh.joints[2].offset, [1.65674, -1.80282, 0.62477]);
    assert_eq!(bvh.joints[3].offset, [0.0, 5.0, 0.5]);
    assert_eq!(bvh.joints[2].end_site, Some([2.59720, -7.13576, 0.0]));
    assert_eq!(bvh.joints[4].end_site, Some([0.0, 1.0, 0.0]));
    assert_eq!(bvh.joints[0].end_site, None);
    assert_eq!(bvh.frame_time, 0.0083333);
    assert_eq!(bvh.frames.len(), 3);
    assert_eq!(bvh.frames[0], [1.0, 2.0, 3.0, 10.0, 20.0, 30.0, -5.0, 15.0, -25.0, 40.0, 1.0, -1.0]);
    assert_eq!(bvh.frames[2][0], 1e-3);
    assert!(bvh.frames[1][0] == 0.0 && bvh.frames[1][0].is_sign_negative());
    assert_eq!(bvh.joint_index("Left Arm"), Some(3));
    assert_eq!(bvh.joint_index("left arm"), None);
    assert_eq!(bvh.channel_index(3, Channel::Zposition), Some(10));
    assert_eq!(bvh.channel_index(3, Channel::Xposition), None);
    assert!((bvh.duration() - 2.0 * 0.0083333).abs() < 1e-18);
}

#[test]
fn round_trips_exactly() {
    let bvh = small();
    let text = bvh_to_string(&bvh);
    assert!(text.starts_with("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition"), "{text}");
    assert!(text.contains("\n\t\t\tEnd Site\n\t\t\t{\n\t\t\t\tOFFSET 2.5972 -7.13576 0\n\t\t\t}\n"), "{text}");
    assert!(text.contains("MOTION\nFrames: 3\nFrame Time: 0.0083333\n1 2 3 10 20 30 -5 15 -25 40 1 -1\n"), "{text}");
    let back = parse_bvh(&text, Path::new("copy.bvh")).unwrap();
    assert_eq!(back, bvh);
    assert_eq!(bvh_to_string(&back), text);

    // Awkward numbers survive exactly, through a file.
    let mut bvh = bvh;
    let awkward = [0.1, -1.0 / 3.0, 1e-300, 6.02e23, f64::MAX, f64::MIN_POSITIVE, -0.0, std::f64::consts::PI];
    for (k, v) in bvh.frames[1].iter_mut().enumerate() {
        *v = awkward[k % awkward.len()] * if k % 3 == 0 { -1.0 } else { 1.0 };
    }
    bvh.frame_time = 1.0 / 120.0;
    bvh.joints[0].offset = [1e-7, -123_456.789, 1e21];
    let dir = std::env::temp_dir().join(format!("sinew_bvh_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("rt.bvh");
    write_bvh(&bvh, &file).unwrap();
    assert_eq!(read_bvh(&file).unwrap(), bvh);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn writer_reorders_joints_that_are_not_depth_first() {
    // Breadth-first order: root, two children, then a grandchild of the first child.
    let joint = |name: &str, parent, offset, channels: Vec<Channel>, first_channel| BvhJoint {
        name: name.into(),
        parent,
        offset,
        channels,
        first_channel,
        end_site: None,
    };
    let bvh = Bvh {
        joints: vec![
            joint("root", None, [0.0; 3], vec![Channel::Yposition, Channel::Zrotation], 0),
            joint("a", Some(0), [1.0, 0.0, 0.0], vec![Channel::Xrotation], 2),
            joint("b", Some(0), [-1.0, 0.0, 0.0], vec![Channel::Yrotation], 3),
            joint("a1", Some(1), [0.0, 0.0, 2.0], vec![Channel::Xrotation], 4),
        ],
        frame_time: 0.01,
        frames: vec![vec![1.0, 30.0, 45.0, 10.0, -60.0]],
        frame_lines: Vec::new(),
    };
    let back = parse_bvh(&bvh_to_string(&bvh), Path::new(FILE)).unwrap();
    let names: Vec<&str> = back.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["root", "a", "a1", "b"]);
    let (mut before, mut after) = (Vec::new(), Vec::new());
    bvh.joint_transforms(0, &mut before);
    back.joint_transforms(0, &mut after);
    for (i, joint) in bvh.joints.iter().enumerate() {
        let j = back.joint_index(&joint.name).unwrap();
        assert_eq!(back.joints[j].channels, joint.channels);
        assert_eq!(before[i], after[j], "{}", joint.name);
    }
}

/// `R_local` as SOURCES.md states it, built with nalgebra: channels composed in listed order.
fn reference_rotation(channels: &[(Channel, f64)]) -> Rotation3<f64> {
    channels.iter().filter(|(c, _)| c.is_rotation()).fold(Rotation3::identity(), |r, &(c, deg)| {
        let axis = [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()][c.axis()];
        r * Rotation3::from_axis_angle(&axis, deg.to_radians())
    })
}

/// Asserts |a − b| < 5e-14 (measured 1.8e-15 on coordinates up to ~30) and returns it.
fn assert_close(a: [f64; 3], b: Vector3<f64>, what: &str) -> f64 {
    let d = (Vector3::from(a) - b).norm();
    assert!(d < 5e-14, "{what}: {a:?} vs {b:?} ({d:e})");
    d
}

#[test]
fn forward_kinematics_follows_the_stated_convention() {
    let bvh = small();
    let mut poses = Vec::new();
    let (mut worst_point, mut worst_rotation, mut worst_orthonormal) = (0.0_f64, 0.0_f64, 0.0_f64);
    for frame in 0..bvh.frames.len() {
        bvh.joint_transforms(frame, &mut poses);
        assert_eq!(poses.len(), bvh.joints.len());
        let row = &bvh.frames[frame];
        let values = |j: usize| -> Vec<(Channel, f64)> {
            let joint = &bvh.joints[j];
            joint.channels.iter().copied().zip(row[joint.first_channel..].iter().copied()).collect()
        };

        // Root: T(position) · Rz·Ry·Rx.
        let r_hips = reference_rotation(&values(0));
        let hips = Vector3::new(row[0], row[1], row[2]);
        worst_point = worst_point.max(assert_close(poses[0].origin, hips, "Hips origin"));
        let dr = (poses[0].world_from_joint().rotation.matrix() - r_hips.matrix()).norm();
        worst_rotation = worst_rotation.max(dr);
        // Measured bit for bit; ~50 roundings of a rotation entry.
        assert!(dr < 1e-14, "{dr:e}");
        // A zero-length joint without channels sits on its parent with its parent's axes.
        worst_point = worst_point.max(assert_close(poses[1].origin, hips, "LHipJoint origin"));
        assert_eq!(poses[1].rotation, poses[0].rotation);
        // G_joint = G_parent · T(offset) · R_local, with X Y Z order here.
        let r_leg = r_hips * reference_rotation(&values(2));
        let leg = hips + r_hips * Vector3::from(bvh.joints[2].offset);
        worst_point = worst_point.max(assert_close(poses[2].origin, leg, "LeftUpLeg origin"));
        let toe = leg + r_leg * Vector3::from(bvh.joints[2].end_site.unwrap());
        worst_point =
            worst_point.max(assert_close(bvh.end_site_position(frame, 2).unwrap(), toe, "LeftUpLeg End Site"));
        worst_point = worst_point.max(assert_close(
            poses[2].transform_point(bvh.joints[2].end_site.unwrap()),
            toe,
            "transform_point",
        ));
        // A position channel on a non-root joint replaces that axis of the OFFSET.
        let arm = Vector3::new(0.0, 5.0, row[10]);
        worst_point = worst_point.max(assert_close(poses[3].origin, hips + r_hips * arm, "Left Arm origin"));
        // The second root: offset x and z kept, y from its channel; no rotation.
        worst_point = worst_point.max(assert_close(poses[4].origin, Vector3::new(10.0, row[11], 0.0), "Prop origin"));
        worst_point = worst_point.max(assert_close(
            bvh.end_site_position(frame, 4).unwrap(),
            Vector3::new(10.0, row[11] + 1.0, 0.0),
            "Prop tip",
        ));
        assert_eq!(bvh.end_site_position(frame, 3), None);
        // Rotations stay orthonormal.
        for pose in &poses {
            let r = pose.world_from_joint().rotation;
            let e = (r.matrix() * r.matrix().transpose() - nalgebra::Matrix3::identity()).norm();
            worst_orthonormal = worst_orthonormal.max(e);
            // Measured 5.2e-16; ~20× that.
            assert!(e < 1e-14, "{e:e}");
        }
    }
    println!(
        "forward kinematics vs the stated convention: points {worst_point:.2e}, root rotation {worst_rotation:.2e}, orthonormality {worst_orthonormal:.2e}"
    );
}

#[test]
fn joint_transforms_reuses_the_output_buffer() {
    let bvh = small();
    let mut poses: Vec<BvhPose> = Vec::with_capacity(bvh.joints.len());
    let ptr = poses.as_ptr();
    for frame in [0, 1, 2, 1, 0] {
        bvh.joint_transforms(frame, &mut poses);
        assert_eq!(poses.as_ptr(), ptr, "joint_transforms reallocated");
        assert_eq!(poses.len(), bvh.joints.len());
    }
    assert_eq!(BvhPose::IDENTITY.transform_point([1.0, 2.0, 3.0]), [1.0, 2.0, 3.0]);
}

// ---------------------------------------------------------------------------------------------
// Bad input.

/// The error's line and message, checking that it is an `ImportError::Bvh` naming the file.
fn bad(text: &str) -> (usize, String) {
    match parse_bvh(text, Path::new(FILE)) {
        Ok(_) => panic!("parsed, but should not have:\n{text}"),
        Err(e @ ImportError::Bvh { line, .. }) => {
            let msg = e.to_string();
            assert!(msg.contains(FILE), "{msg}");
            assert!(msg.starts_with(&format!("line {line}: ")), "{msg}");
            (line, msg)
        }
        Err(other) => panic!("expected ImportError::Bvh, got {other}"),
    }
}

/// Asserts the error is on `line` and its message contains `needle`.
#[track_caller]
fn bad_at(text: &str, line: usize, needle: &str) {
    let (l, msg) = bad(text);
    assert_eq!(l, line, "{msg}");
    assert!(msg.contains(needle), "`{needle}` not in: {msg}");
}

const HEAD: &str = "HIERARCHY\nROOT r\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Xposition Yposition Zposition\n";

/// A one-joint file (3 channels): `Frames:` is line 8, `Frame Time:` line 9, and `rows` start
/// on line 10.
fn with_rows(frames: usize, frame_time: &str, rows: &str) -> String {
    format!("{HEAD}}}\nMOTION\nFrames: {frames}\nFrame Time: {frame_time}\n{rows}")
}

#[test]
fn good_baseline_of_the_error_tests_parses() {
    let bvh = parse_bvh(&with_rows(2, "0.01", "1 2 3\n4 5 6\n"), Path::new(FILE)).unwrap();
    assert_eq!(bvh.frames, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
}

#[test]
fn truncated_files() {
    bad_at("", 1, "empty file");
    bad_at("HIERARCHY\n", 1, "no ROOT joint");
    bad_at(HEAD, 5, "ends inside joint `r` (line 2)");
    bad_at(&format!("{HEAD}\tEnd Site\n\t{{\n\t\tOFFSET 0 0 1\n"), 8, "ends inside the End Site of `r`");
    bad_at(&format!("{HEAD}}}\n"), 6, "no MOTION section");
    bad_at(&format!("{HEAD}}}\nMOTION\n"), 7, "no `Frames:` line");
    bad_at(&format!("{HEAD}}}\nMOTION\nFrames: 2\n"), 8, "no `Frame Time:` line");
    bad_at(&with_rows(3, "0.01", "1 2 3\n4 5 6\n"), 11, "ends after 2 frame lines");
    bad_at(&with_rows(3, "0.01", ""), 9, "ends after 0 frame lines");
    bad_at("HIERARCHY\nROOT r", 2, "has no `{`");
}

#[test]
fn frame_lines_with_the_wrong_number_of_values() {
    bad_at(&with_rows(2, "0.01", "1 2 3\n4 5\n"), 11, "frame 1 has 2 values, but the hierarchy has 3 channels");
    bad_at(&with_rows(2, "0.01", "1 2 3 4\n4 5 6\n"), 10, "frame 0 has 4 values");
    bad_at(&with_rows(1, "0.01", "1 2 3\n4 5 6\n"), 11, "more frame lines than `Frames: 1`");
    bad_at(&with_rows(0, "0.01", "1 2 3\n"), 10, "more frame lines");
}

#[test]
fn non_numbers_nan_and_infinity() {
    bad_at(&with_rows(1, "0.01", "1 nan 3\n"), 10, "frame 0, `r` Yposition: `nan` is NaN or infinite");
    bad_at(&with_rows(1, "0.01", "1 2 inf\n"), 10, "is NaN or infinite");
    bad_at(&with_rows(1, "0.01", "1 2 1e999\n"), 10, "is NaN or infinite");
    bad_at(&with_rows(1, "0.01", "-infinity 2 3\n"), 10, "is NaN or infinite");
    bad_at(&with_rows(1, "0.01", "1 2 3x\n"), 10, "`3x` is not a number");
    bad_at(&with_rows(1, "0.01", "1,5 2 3\n"), 10, "is not a number");
    bad_at("HIERARCHY\nROOT r\n{\nOFFSET 0 NaN 0\n", 4, "OFFSET value `NaN` is NaN or infinite");
    bad_at("HIERARCHY\nROOT r\n{\nOFFSET 0 x 0\n", 4, "is not a number");
    bad_at(&with_rows(1, "nan", "1 2 3\n"), 9, "Frame Time `nan` is NaN or infinite");
    bad_at(&with_rows(1, "", "1 2 3\n"), 9, "Frame Time `` is not a number");
    bad_at(&with_rows(1, "0.01 0.02", "1 2 3\n"), 9, "is not a number");
}

#[test]
fn frame_time_and_frame_count_must_make_sense() {
    bad_at(&with_rows(1, "0", "1 2 3\n"), 9, "must be positive");
    bad_at(&with_rows(1, "-0.0083333", "1 2 3\n"), 9, "must be positive");
    bad_at(&with_rows(1, "-0", "1 2 3\n"), 9, "must be positive");
    bad_at(&format!("{HEAD}}}\nMOTION\nFrames: -1\nFrame Time: 0.1\n"), 8, "Frames: `-1` is not a whole number");
    bad_at(&format!("{HEAD}}}\nMOTION\nFrames: 2.0\nFrame Time: 0.1\n"), 8, "not a whole number");
    bad_at(&format!("{HEAD}}}\nMOTION\nFrame Time: 0.1\nFrames: 1\n"), 8, "expected `Frames: N`");
    bad_at(&format!("{HEAD}}}\nMOTION\nFrames: 1\nFrames: 1\n"), 9, "expected `Frame Time: seconds`");
    // A huge count is just a count: it fails for the missing lines, without reserving memory.
    bad_at(&format!("{HEAD}}}\nMOTION\nFrames: 18446744073709551615\nFrame Time: 0.1\n1 2 3\n"), 10, "ends after 1");
    bad_at(&format!("{HEAD}}}\nMOTION\nFrames: 18446744073709551616\nFrame Time: 0.1\n"), 8, "not a whole number");
}

#[test]
fn unknown_and_misplaced_keywords() {
    bad_at("HIERARCHIES\n", 1, "a BVH file starts with `HIERARCHY`");
    bad_at("HIERARCHY\nJOINT a\n", 2, "unexpected `JOINT`: expected ROOT");
    bad_at(&format!("{HEAD}\tROTATION 0 0 0\n"), 6, "unexpected `ROTATION` in joint `r` (line 2)");
    bad_at(&format!("{HEAD}\tROOT b\n"), 6, "unexpected `ROOT`");
    bad_at(&format!("{HEAD}\tEnd Site\n\t{{\n\t\tCHANNELS 0\n"), 8, "in the End Site of `r`");
    bad_at(&format!("{HEAD}\tEnd Point\n"), 6, "expected `End Site`");
    bad_at(&format!("{HEAD}}}\nMOTIONS\n"), 7, "expected ROOT or MOTION");
    bad_at(&format!("{HEAD}}}\nMOTION 3\n"), 7, "unexpected `3` after MOTION");
    bad_at(&format!("{HEAD}}}\nMOTION\nFrames: 1\nFrame Time: 0.1\nFrames: 1\n"), 10, "`Frames:` is not a number");
}

#[test]
fn missing_and_unmatched_braces() {
    bad_at("HIERARCHY\nROOT r\nOFFSET 0 0 0\n", 3, "found `OFFSET`: expected `{` to open `ROOT r` (line 2)");
    bad_at(&format!("{HEAD}\tJOINT c\n\tOFFSET 0 1 0\n"), 7, "expected `{` to open `JOINT c`");
    bad_at(&format!("{HEAD}\tEnd Site\n\tOFFSET 0 1 0\n"), 7, "expected `{` to open `End Site`");
    bad_at(&format!("{HEAD}MOTION\n"), 6, "unexpected `MOTION` in joint `r` (line 2) (a `}` is missing)");
    bad_at(&format!("{HEAD}}}\n}}\n"), 7, "unexpected `}` (unmatched `}`)");
    bad_at(&format!("{HEAD}\t{{\n"), 6, "a `{` belongs right after ROOT/JOINT/End Site");
    bad_at("HIERARCHY\nROOT a { b\n", 2, "unexpected `b` in joint `a` (line 2)");
}

#[test]
fn joints_need_a_name_offset_and_channels() {
    bad_at("HIERARCHY\nROOT\n{\n", 2, "`ROOT` without a name");
    bad_at("HIERARCHY\nROOT {\n", 2, "`ROOT` without a name");
    bad_at("HIERARCHY\nROOT r\n{\n\tCHANNELS 0\n}\n", 5, "joint `r` has no OFFSET line");
    bad_at("HIERARCHY\nROOT r\n{\n\tOFFSET 0 0 0\n}\n", 5, "joint `r` has no CHANNELS line");
    bad_at("HIERARCHY\nROOT r\n{\n\tOFFSET 0 0 0\n\tJOINT c\n", 5, "has no CHANNELS line before this");
    bad_at(&format!("{HEAD}\tOFFSET 0 0 0\n"), 6, "joint `r` has a second OFFSET");
    bad_at(&format!("{HEAD}\tCHANNELS 0\n"), 6, "joint `r` has a second CHANNELS line");
    let child = "\tJOINT c\n\t{\n\t\tOFFSET 0 1 0\n\t\tCHANNELS 0\n\t}\n";
    bad_at(&format!("{HEAD}{child}\tOFFSET 0 0 0\n"), 11, "an OFFSET after its child joints");
    bad_at("HIERARCHY\nROOT r\n{\n\tOFFSET 0 0 0\n\tEnd Site { OFFSET 0 0 1 }\n\tCHANNELS 0\n", 5, "no CHANNELS");
    let site = "\tEnd Site\n\t{\n\t\tOFFSET 0 0 1\n\t}\n";
    bad_at(&format!("{HEAD}{site}{site}"), 10, "joint `r` has a second End Site");
    bad_at(&format!("{HEAD}\tEnd Site\n\t{{\n\t}}\n"), 8, "the End Site of `r` has no OFFSET");
    bad_at(&format!("{HEAD}\tEnd Site\n\t{{\n\t\tOFFSET 0 0 1\n\t\tOFFSET 0 0 1\n"), 9, "a second OFFSET");
    bad_at("HIERARCHY\nROOT r\n{\n\tOFFSET 0 0\n", 4, "OFFSET has 2 values: expected three");
    bad_at("HIERARCHY\nROOT r\n{\n\tOFFSET 0 0 0 0\n", 4, "OFFSET has more than three values");
}

#[test]
fn duplicate_joint_names() {
    let text = format!("{HEAD}\tJOINT r\n\t{{\n\t\tOFFSET 0 1 0\n\t\tCHANNELS 0\n\t}}\n}}\n");
    bad_at(&text, 6, "duplicate joint name `r` (also on line 2)");
    bad_at(&format!("{HEAD}}}\nROOT r\n"), 7, "duplicate joint name `r`");
}

#[test]
fn channel_lists_must_match_their_count() {
    let joint = |channels: &str| format!("HIERARCHY\nROOT r\n{{\n\tOFFSET 0 0 0\n\tCHANNELS {channels}\n}}\n");
    bad_at(&joint("3 Zrotation Xrotation"), 5, "`CHANNELS 3` of `r` lists 2 channels");
    bad_at(&joint("1 Zrotation Xrotation"), 5, "`CHANNELS 1` of `r` lists 2 channels");
    bad_at(&joint("2"), 5, "`CHANNELS 2` of `r` lists 0 channels");
    bad_at(&joint("7 Xposition Yposition Zposition Zrotation Yrotation Xrotation Xrotation"), 5, "from 0 to 6");
    bad_at(&joint("-1"), 5, "from 0 to 6");
    bad_at(&joint("three"), 5, "from 0 to 6");
    bad_at(&joint(""), 5, "CHANNELS of `r` without a count");
    bad_at(&joint("2 Zrotation Wrotation"), 5, "unknown channel `Wrotation`");
    bad_at(&joint("2 Zrotation zROTATION"), 5, "channel Zrotation of `r` is listed twice");
    // Channel names are case-insensitive.
    let ok = format!("{}MOTION\nFrames: 1\nFrame Time: 1\n5\n", joint("1 yPOSITION"));
    assert_eq!(parse_bvh(&ok, Path::new(FILE)).unwrap().joints[0].channels, [Channel::Yposition]);
}

#[test]
fn read_bvh_reports_io_errors() {
    let e = read_bvh(Path::new("/nonexistent/walk.bvh")).unwrap_err();
    assert!(matches!(e, ImportError::Io { .. }), "{e}");
    assert!(e.to_string().contains("/nonexistent/walk.bvh"), "{e}");
}

/// Every prefix of a valid file, and many single-byte edits of it, parse or fail cleanly.
#[test]
fn truncations_and_edits_never_panic() {
    let text = SMALL;
    for end in (0..=text.len()).filter(|&i| text.is_char_boundary(i)) {
        let _ = parse_bvh(&text[..end], Path::new(FILE));
    }
    // A fixed-seed generator: replace, delete or insert one byte, from an alphabet of the
    // format's own characters.
    let alphabet = b"{}\n\t -.0123456789eE+xXyYzZ:ROOTJOINTEndSiteOFFSETCHANNELSMOTIONFramesTime";
    let mut state = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        usize::try_from(state % 1_000_003).unwrap()
    };
    let mut parsed = 0;
    for _ in 0..3000 {
        let mut bytes = text.as_bytes().to_vec();
        for _ in 0..1 + next() % 3 {
            let at = next() % bytes.len();
            let c = alphabet[next() % alphabet.len()];
            match next() % 3 {
                0 => bytes[at] = c,
                1 => {
                    bytes.remove(at);
                }
                _ => bytes.insert(at, c),
            }
        }
        let Ok(edited) = String::from_utf8(bytes) else { continue };
        if let Ok(bvh) = parse_bvh(&edited, Path::new(FILE)) {
            parsed += 1;
            // Whatever parses also round-trips and runs through the kinematics.
            assert_eq!(parse_bvh(&bvh_to_string(&bvh), Path::new(FILE)).unwrap(), bvh, "{edited}");
            let mut poses = Vec::new();
            for frame in 0..bvh.frames.len() {
                bvh.joint_transforms(frame, &mut poses);
            }
        }
    }
    println!("{parsed} of 3000 edited files parsed");
}

/// Deep nesting is handled without recursion.
#[test]
fn deep_hierarchies_do_not_overflow_the_stack() {
    let depth: usize = std::env::var("DEPTH").map_or(100_000, |d| d.parse().unwrap());
    let mut text = String::from("HIERARCHY\n");
    for i in 0..depth {
        text.push_str(if i == 0 { "ROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 1 Zrotation\n" } else { "" });
        if i > 0 {
            text.push_str(&format!("JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n"));
        }
    }
    text.push_str("End Site\n{\nOFFSET 0 1 0\n}\n");
    text.push_str(&"}\n".repeat(depth));
    text.push_str("MOTION\nFrames: 1\nFrame Time: 0.1\n90\n");
    let bvh = parse_bvh(&text, Path::new(FILE)).unwrap();
    assert_eq!(bvh.joints.len(), depth);
    let tip = bvh.end_site_position(0, depth - 1).unwrap();
    // `depth` unit segments rotated 90° about z: the tip is at x = −depth.
    println!("{depth} unit segments: tip {tip:?}, |x + depth| {:.2e}", (tip[0] + depth as f64).abs());
    // Measured: x exact, y = depth · cos 90° = 6.1e-12 at the default depth; ~16× that.
    let tol = 1e-15 * depth as f64;
    assert!((tip[0] + depth as f64).abs() < tol && tip[1].abs() < tol, "{tip:?}");
    assert_eq!(parse_bvh(&bvh_to_string(&bvh), Path::new(FILE)).unwrap(), bvh);
}

// ---------------------------------------------------------------------------------------------
// The CMU clips of ../shared/data/mocap (see its SOURCES.md).

#[path = "../../../tests/support/shared_data.rs"]
mod shared_data;

/// A clip of `../shared/data/mocap/`; absent: skipped locally, a failure in CI.
fn clip(file: &str, test: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mocap").join(file);
    shared_data::require_shared(p, test)
}

const M: f64 = CMU_METRES_PER_UNIT;

/// (file, frames, names of the finger joints)
const CLIPS: [(&str, usize, [&str; 2]); 4] = [
    ("walk_cmu_02_01.bvh", 344, ["LeftHandIndex1", "RightHandIndex1"]),
    ("kick_front_cmu_135_04.bvh", 1317, ["LeftHandIndex1", "RightHandIndex1"]),
    ("kick_side_cmu_135_11.bvh", 2447, ["LeftHandIndex1", "RightHandIndex1"]),
    ("jump_cmu_01_01.bvh", 2752, ["LFingers", "RFingers"]),
];

/// Per captured frame (frame 0, the synthetic T-pose, is skipped): time \[s\], the hips
/// position \[m\], the lowest toe point (toe-base joints and toe End Sites) \[m\], and the left
/// and right ankle heights \[m\].
struct Track {
    t: Vec<f64>,
    hips: Vec<[f64; 3]>,
    lowest_toe: Vec<f64>,
    ankle_y: [Vec<f64>; 2],
}

fn track(bvh: &Bvh) -> Track {
    let index = |name: &str| bvh.joint_index(name).unwrap_or_else(|| panic!("no joint {name}"));
    let (hips, toes, ankles) =
        (index("Hips"), [index("LeftToeBase"), index("RightToeBase")], [index("LeftFoot"), index("RightFoot")]);
    let mut tr = Track { t: Vec::new(), hips: Vec::new(), lowest_toe: Vec::new(), ankle_y: [Vec::new(), Vec::new()] };
    let mut poses = Vec::with_capacity(bvh.joints.len());
    for frame in 1..bvh.frames.len() {
        bvh.joint_transforms(frame, &mut poses);
        tr.t.push(frame as f64 * bvh.frame_time);
        tr.hips.push(poses[hips].origin.map(|x| x * M));
        let tips = toes.map(|j| bvh.end_site_position(frame, j).unwrap()[1]);
        let low = toes.iter().map(|&j| poses[j].origin[1]).chain(tips).fold(f64::INFINITY, f64::min);
        tr.lowest_toe.push(low * M);
        for side in 0..2 {
            tr.ankle_y[side].push(poses[ankles[side]].origin[1] * M);
        }
    }
    tr
}

fn range(v: &[f64]) -> (f64, f64) {
    v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)))
}

/// Length of the hips' path on the floor plane \[m\].
fn path_length(hips: &[[f64; 3]]) -> f64 {
    hips.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][2] - w[0][2])).sum()
}

/// Peaks of an ankle height above `above` \[m\]: (time \[s\], height \[m\]), one per excursion.
fn peaks(t: &[f64], y: &[f64], above: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut inside = false;
    for (&t, &y) in t.iter().zip(y) {
        if y > above {
            if !inside {
                out.push((t, y));
            } else if let Some(last) = out.last_mut()
                && y > last.1
            {
                *last = (t, y);
            }
        }
        inside = y > above;
    }
    out
}

#[test]
fn cmu_clips_parse_with_the_documented_layout() {
    for (file, frames, fingers) in CLIPS {
        let Some(path) = clip(file, "cmu_clips_parse_with_the_documented_layout") else { return };
        let bvh = read_bvh(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((bvh.joints.len(), bvh.channel_count(), bvh.frames.len()), (31, 96, frames), "{file}");
        assert_eq!(bvh.frame_time, 0.0083333, "{file}");
        let dt = (bvh.duration() - (frames - 1) as f64 / 120.0).abs();
        assert!(dt < 1e-4, "{file}: {}", bvh.duration());
        let root = &bvh.joints[0];
        assert_eq!((root.name.as_str(), root.parent, root.offset), ("Hips", None, [0.0; 3]));
        let root_channels = [Channel::Xposition, Channel::Yposition, Channel::Zposition];
        assert_eq!(root.channels[..3], root_channels);
        let zyx = [Channel::Zrotation, Channel::Yrotation, Channel::Xrotation];
        assert!(bvh.joints.iter().all(|j| j.channels.ends_with(&zyx)), "{file}: Z Y X everywhere");
        let mut sites: Vec<&str> =
            bvh.joints.iter().filter(|j| j.end_site.is_some()).map(|j| j.name.as_str()).collect();
        sites.sort_unstable();
        let mut expected = vec!["Head", "LThumb", "LeftToeBase", "RThumb", "RightToeBase", fingers[0], fingers[1]];
        expected.sort_unstable();
        assert_eq!(sites, expected, "{file}");
        for zero_length in ["LHipJoint", "RHipJoint", "LowerBack", "Neck", "LeftShoulder", "RightShoulder", "LThumb"] {
            assert_eq!(bvh.joints[bvh.joint_index(zero_length).unwrap()].offset, [0.0; 3], "{file}: {zero_length}");
        }
        let chain = ["LeftToeBase", "LeftFoot", "LeftLeg", "LeftUpLeg", "LHipJoint", "Hips"];
        for pair in chain.windows(2) {
            let child = &bvh.joints[bvh.joint_index(pair[0]).unwrap()];
            assert_eq!(child.parent, bvh.joint_index(pair[1]), "{file}: parent of {}", pair[0]);
        }
        // The text of the hierarchy plus all values round-trip exactly.
        let back = parse_bvh(&bvh_to_string(&bvh), Path::new("copy.bvh")).unwrap();
        assert!(back == bvh, "{file} does not round-trip");
        println!(
            "{file}: {} joints, {} channels, {frames} frames, {:.3} s (|Δ| from 120 Hz {dt:.1e} s)",
            31,
            96,
            bvh.duration()
        );
    }
}

#[test]
fn cmu_walk_kinematics_match_sources_md() {
    let Some(path) = clip("walk_cmu_02_01.bvh", "cmu_walk_kinematics_match_sources_md") else { return };
    let bvh = read_bvh(&path).unwrap();
    let tr = track(&bvh);
    let (first, last) = (tr.hips[0], tr.hips[tr.hips.len() - 1]);
    let (travel_x, travel_z) = (last[0] - first[0], last[2] - first[2]);
    let path = path_length(&tr.hips);
    let (hips_lo, hips_hi) = range(&tr.hips.iter().map(|h| h[1]).collect::<Vec<_>>());
    let (toe_lo, toe_hi) = range(&tr.lowest_toe);
    let mut sorted = tr.lowest_toe.clone();
    sorted.sort_by(f64::total_cmp);
    let toe_median = sorted[sorted.len() / 2];
    println!(
        "walk: hips travel {travel_z:.3} m along +Z ({travel_x:+.3} m in x) over a {path:.3} m path, \
         {:.2} m/s; hips height {hips_lo:.3} … {hips_hi:.3} m; lowest toe point {toe_lo:+.3} … {toe_hi:.3} m \
         (median {toe_median:.3} m)",
        travel_z / (tr.t[tr.t.len() - 1] - tr.t[0])
    );
    // SOURCES.md: 3.36 m along +Z over a 3.37 m path, hips at 0.93–1.01 m.
    assert!((travel_z - 3.36).abs() < 0.02, "travel {travel_z}");
    assert!(travel_x.abs() < 0.1, "sideways drift {travel_x}");
    assert!((path - 3.37).abs() < 0.02, "path {path}");
    assert!(hips_lo > 0.92 && hips_hi < 1.02, "hips {hips_lo} … {hips_hi}");
    // The feet are on the floor: the lowest toe point stays within a few cm of y = 0.
    assert!(toe_lo > -0.02 && toe_lo < 0.02, "lowest toe {toe_lo}");
    assert!(toe_hi < 0.08, "highest lowest-toe {toe_hi}");
    assert!(toe_median < 0.06, "median lowest toe {toe_median}");
}

#[test]
fn cmu_kick_ankle_peaks_match_sources_md() {
    // SOURCES.md: (side 0 = left / 1 = right, time [s], ankle height [m] where it gives one).
    let front: &[(usize, f64, Option<f64>)] = &[(1, 3.13, Some(1.18)), (0, 4.87, Some(1.22)), (1, 6.77, Some(1.25))];
    let side: &[(usize, f64, Option<f64>)] = &[
        (1, 2.90, None),
        (1, 5.08, None),
        (1, 7.37, None),
        (0, 10.93, None),
        (0, 13.16, None),
        (0, 15.43, None),
        (0, 17.76, None),
    ];
    for (file, kicks) in [("kick_front_cmu_135_04.bvh", front), ("kick_side_cmu_135_11.bvh", side)] {
        let Some(path) = clip(file, "cmu_kick_ankle_peaks_match_sources_md") else { return };
        let tr = track(&read_bvh(&path).unwrap());
        let found: [Vec<(f64, f64)>; 2] = [0, 1].map(|s| peaks(&tr.t, &tr.ankle_y[s], 0.9));
        println!("{file}: (t [s], ankle height [m]) peaks: left {:.3?}, right {:.3?}", found[0], found[1]);
        assert_eq!(found[0].len() + found[1].len(), kicks.len(), "{file}: one ankle peak above 0.9 m per kick");
        for &(side, t, height) in kicks {
            let hit = found[side].iter().find(|p| (p.0 - t).abs() < 0.05);
            let Some(&(_, h)) = hit else { panic!("{file}: no ankle peak near t = {t} s: {found:?}") };
            match height {
                Some(height) => {
                    assert!((h - height).abs() < 0.015, "{file}: ankle peak {h} m at {t} s, not {height} m")
                }
                // The side kicks: peaks of 1.07–1.32 m.
                None => assert!((1.06..1.335).contains(&h), "{file}: ankle peak {h} m at {t} s"),
            }
        }
        let (toe_lo, _) = range(&tr.lowest_toe);
        assert!(toe_lo.abs() < 0.02, "{file}: floor at {toe_lo}");
    }
    // The side kick's clip ends near its start after an 8.2 m path.
    let Some(path) = clip("kick_side_cmu_135_11.bvh", "cmu_kick_ankle_peaks_match_sources_md") else { return };
    let tr = track(&read_bvh(&path).unwrap());
    let (a, b) = (tr.hips[0], tr.hips[tr.hips.len() - 1]);
    let path = path_length(&tr.hips);
    println!("kick_side: path {path:.3} m, end {:.3} m from the start", (b[0] - a[0]).hypot(b[2] - a[2]));
    assert!((path - 8.2).abs() < 0.1 && (b[0] - a[0]).hypot(b[2] - a[2]) < 0.5);
}

#[test]
fn cmu_jump_stays_on_the_floor() {
    let Some(path) = clip("jump_cmu_01_01.bvh", "cmu_jump_stays_on_the_floor") else { return };
    let tr = track(&read_bvh(&path).unwrap());
    let (toe_lo, toe_hi) = range(&tr.lowest_toe);
    let (hips_lo, hips_hi) = range(&tr.hips.iter().map(|h| h[1]).collect::<Vec<_>>());
    let path = path_length(&tr.hips);
    println!("jump: lowest toe {toe_lo:+.3} … {toe_hi:.3} m, hips {hips_lo:.3} … {hips_hi:.3} m, path {path:.2} m");
    // SOURCES.md: hips 0.84–1.30 m, an 11.4 m path; the floor within about ±2 cm.
    assert!(toe_lo.abs() < 0.025, "floor at {toe_lo}");
    assert!(toe_hi > 0.15, "the feet leave the floor in a jump: {toe_hi}");
    assert!((hips_lo - 0.84).abs() < 0.03 && (hips_hi - 1.30).abs() < 0.03, "hips {hips_lo} … {hips_hi}");
    assert!((path - 11.4).abs() < 0.1, "path {path}");
}

/// Speed sanity check (no assertion): parsing the 1.9 MB side-kick clip. Run with
/// `cargo test -p sinew-io --release --test bvh -- --nocapture parse_speed` for the real figure.
#[test]
fn parse_speed_of_the_side_kick_clip() {
    let Some(path) = clip("kick_side_cmu_135_11.bvh", "parse_speed_of_the_side_kick_clip") else { return };
    let text = std::fs::read_to_string(&path).unwrap();
    let mut best = std::time::Duration::MAX;
    for _ in 0..5 {
        let start = std::time::Instant::now();
        let bvh = parse_bvh(&text, &path).unwrap();
        best = best.min(start.elapsed());
        assert_eq!(bvh.frames.len(), 2447);
    }
    let bvh = parse_bvh(&text, &path).unwrap();
    let mut poses = Vec::with_capacity(bvh.joints.len());
    let start = std::time::Instant::now();
    for frame in 0..bvh.frames.len() {
        bvh.joint_transforms(frame, &mut poses);
    }
    let fk = start.elapsed();
    let profile = if cfg!(debug_assertions) { "debug" } else { "release" };
    println!(
        "parse_bvh of {} ({:.2} MB, {} values): best of 5 {:.2} ms; forward kinematics of all frames {:.2} ms ({profile})",
        path.file_name().unwrap().to_string_lossy(),
        text.len() as f64 / 1e6,
        bvh.frames.len() * bvh.channel_count(),
        best.as_secs_f64() * 1e3,
        fk.as_secs_f64() * 1e3,
    );
}
