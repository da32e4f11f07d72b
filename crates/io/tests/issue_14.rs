//! Issue 14 (reliability): the readers refuse non-regular and oversized files and untrusted
//! counts, the writers report bad data as typed errors instead of panicking, and writes are
//! atomic.

use std::path::{Path, PathBuf};

use sinew_io::bvh::{MAX_FRAMES, parse_bvh};
use sinew_io::storage::parse_storage;
use sinew_io::{
    Bvh, BvhJoint, Channel, ImportError, MAX_INPUT_BYTES, Storage, read_bvh, read_storage, read_text, write_atomic,
    write_bvh, write_storage,
};

/// A fresh directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sinew_issue_14_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The names in `dir` that look like `write_atomic`'s temporary files.
fn temp_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".sinew-tmp-"))
        .collect()
}

fn storage(time: Vec<f64>, columns: Vec<Vec<f64>>) -> Storage {
    let labels = (0..columns.len()).map(|j| format!("c{j}")).collect();
    Storage::new("test", labels, time, columns, false)
}

fn one_joint_bvh(frames: Vec<Vec<f64>>) -> Bvh {
    Bvh {
        joints: vec![BvhJoint {
            name: "Hips".into(),
            parent: None,
            offset: [0.0; 3],
            channels: vec![Channel::Xposition, Channel::Zrotation],
            first_channel: 0,
            end_site: Some([0.0, 1.0, 0.0]),
        }],
        frame_time: 1.0 / 120.0,
        frames,
        frame_lines: Vec::new(),
    }
}

/// Issue 14 (reliability, <https://example.invalid/sinew/issues/14>): `/dev/zero` and
/// directories are refused before reading, as every reader's input.
#[test]
fn issue_14_non_regular_files_are_refused() {
    let dir = scratch("non_regular");
    let e = read_storage(&dir).unwrap_err();
    assert!(matches!(&e, ImportError::NotAFile { path, kind: "a directory" } if *path == dir), "{e:?}");
    assert!(e.to_string().contains("not a regular file"), "{e}");
    let zero = Path::new("/dev/zero");
    if zero.exists() {
        for e in [read_storage(zero).unwrap_err(), read_bvh(zero).unwrap_err(), read_text(zero, 10).unwrap_err()] {
            assert!(matches!(&e, ImportError::NotAFile { kind: "a character device", .. }), "{e:?}");
            assert!(e.to_string().contains("/dev/zero"), "{e}");
        }
        let e = sinew_io::load_model("/dev/zero.osim").unwrap_err();
        assert!(matches!(&e, ImportError::Io { .. } | ImportError::NotAFile { .. }), "{e:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 14 (reliability, <https://example.invalid/sinew/issues/14>): a file above the size
/// limit is refused with its size and the limit, without being read (a sparse file).
#[test]
fn issue_14_oversized_files_are_refused() {
    let dir = scratch("oversized");
    let big = dir.join("big.mot");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(MAX_INPUT_BYTES + 1).unwrap();
    drop(f);
    for e in [read_storage(&big).unwrap_err(), read_bvh(&big).unwrap_err()] {
        assert!(
            matches!(&e, ImportError::TooLarge { path, size, limit } if *path == big && *size == MAX_INPUT_BYTES + 1 && *limit == MAX_INPUT_BYTES),
            "{e:?}"
        );
        let msg = e.to_string();
        assert!(msg.contains("536870913 bytes") && msg.contains("536870912") && msg.contains("big.mot"), "{msg}");
    }
    // The limit is the caller's; a file at the limit is read.
    let small = dir.join("small.txt");
    std::fs::write(&small, "0123456789").unwrap();
    assert!(matches!(read_text(&small, 9).unwrap_err(), ImportError::TooLarge { size: 10, limit: 9, .. }));
    assert_eq!(read_text(&small, 10).unwrap(), "0123456789");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 14 (reliability, <https://example.invalid/sinew/issues/14>): counts in headers size
/// nothing: a lying `Frames:` or `nRows` is an error once the data actually present is read,
/// and frame lines beyond [`MAX_FRAMES`] are refused.
#[test]
fn issue_14_header_counts_are_not_trusted() {
    let head = "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\n";
    let e = parse_bvh(&format!("{head}Frames: 1000000000\nFrame Time: 0.01\n0\n"), Path::new("big.bvh")).unwrap_err();
    assert!(matches!(&e, ImportError::Bvh { line: 10, .. }), "{e:?}");
    assert!(e.to_string().contains("ends after 1 frame lines"), "{e}");
    let e = parse_bvh(&format!("{head}Frames: 1e9\nFrame Time: 0.01\n0\n"), Path::new("big.bvh")).unwrap_err();
    assert!(matches!(&e, ImportError::Bvh { line: 8, .. }), "{e:?}");
    // Many tiny frame lines: refused at the first line past the limit, whatever `Frames:` says.
    let text = format!("{head}Frames: {}\nFrame Time: 0.01\n{}", MAX_FRAMES + 1, "0\n".repeat(MAX_FRAMES + 1));
    let e = parse_bvh(&text, Path::new("many.bvh")).unwrap_err();
    assert!(matches!(&e, ImportError::Bvh { line, .. } if *line == 10 + MAX_FRAMES), "{e:?}");
    assert!(e.to_string().contains(&MAX_FRAMES.to_string()), "{e}");
    let e =
        parse_storage("x\nnRows=1000000000000\nendheader\ntime\ta\n0 1\n0.1 2\n", Path::new("lie.mot")).unwrap_err();
    assert!(matches!(&e, ImportError::Motion { line: 2, .. }), "{e:?}");
    assert!(e.to_string().contains("but the file has 2 data rows"), "{e}");
    let e =
        parse_storage("x\nnRows=99999999999999999999999\nendheader\ntime\ta\n0 1\n", Path::new("lie.mot")).unwrap_err();
    assert!(matches!(&e, ImportError::Motion { line: 2, .. }), "{e:?}");
}

/// Issue 14 (reliability, <https://example.invalid/sinew/issues/14>): `Storage::new` takes
/// finite-but-huge values, a 1e-300 s time step, even NaN torques and repeated times without
/// panicking; writing NaN or non-increasing times is a typed error naming the column and row
/// (and nothing is written), while huge and tiny finite values round-trip.
#[test]
fn issue_14_storage_data_errors_are_typed_not_panics() {
    let dir = scratch("storage_data");
    // Huge values and a tiny time step are valid data.
    let time: Vec<f64> = (0..4).map(|k| f64::from(k) * 1e-300).collect();
    let s = storage(time.clone(), vec![vec![1e308, -1e308, 1e100, 0.0]]);
    let file = dir.join("huge.sto");
    write_storage(&s, &file).unwrap();
    let back = read_storage(&file).unwrap();
    assert_eq!(back.time(), time.as_slice());
    assert_eq!(back.columns(), s.columns());
    // NaN torques (e.g. from --gravity 1e308) are an error naming column and row.
    let s = storage(vec![0.0, 0.1, 0.2], vec![vec![1.0, 2.0, 3.0], vec![0.0, f64::NAN, f64::INFINITY]]);
    let nan = dir.join("nan.sto");
    let e = write_storage(&s, &nan).unwrap_err();
    match &e {
        ImportError::InvalidData { path, column, row, value, .. } => {
            assert_eq!(path.as_deref(), Some(nan.as_path()));
            assert_eq!(column.as_deref(), Some("c1"));
            assert_eq!(*row, Some(1));
            assert!(value.is_some_and(f64::is_nan));
        }
        other => panic!("expected InvalidData, got {other:?}"),
    }
    let msg = e.to_string();
    assert!(
        msg.contains("row 1") && msg.contains("column `c1`") && msg.contains("NaN") && msg.contains("nan.sto"),
        "{msg}"
    );
    assert!(!nan.exists());
    assert!(temp_files(&dir).is_empty());
    // Times that collapse (1 + 1e-300 == 1) or are not finite.
    let e = write_storage(&storage(vec![1.0, 1.0 + 1e-300], vec![vec![0.0, 0.0]]), &nan).unwrap_err();
    assert!(matches!(&e, ImportError::InvalidData { column: Some(c), row: Some(1), .. } if c == "time"), "{e:?}");
    let e = write_storage(&storage(vec![0.0, f64::INFINITY], vec![vec![0.0, 0.0]]), &nan).unwrap_err();
    assert!(matches!(&e, ImportError::InvalidData { row: Some(1), value: Some(v), .. } if v.is_infinite()), "{e:?}");
    // Labels that would not read back.
    for labels in [vec!["a\tb".to_owned()], vec![String::new()], vec!["time".to_owned()], vec!["a".into(), "a".into()]]
    {
        let columns = vec![vec![0.0]; labels.len()];
        let s = Storage::new("x", labels.clone(), vec![0.0], columns.clone(), false);
        let e = write_storage(&s, &nan).unwrap_err();
        assert!(matches!(&e, ImportError::InvalidData { column: Some(_), row: None, .. }), "{labels:?}: {e:?}");
        assert!(Storage::try_new("x", labels, vec![0.0], columns, false).is_err());
    }
    // try_new checks everything up front, shapes included.
    let e = Storage::try_new("x", vec!["a".into()], vec![0.0, 1.0], vec![vec![0.0]], false).unwrap_err();
    assert!(matches!(&e, ImportError::InvalidData { path: None, .. }), "{e:?}");
    assert!(e.to_string().contains("in memory"), "{e}");
    assert!(Storage::try_new("x", vec!["a".into()], vec![0.0], vec![], false).is_err());
    let ok = Storage::try_new("x", vec!["a".into()], vec![0.0, 1e-300], vec![vec![1e308, -1e308]], true).unwrap();
    assert_eq!(ok.nrows(), 2);
    assert!(!nan.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 14 (reliability, <https://example.invalid/sinew/issues/14>): writing a BVH clip
/// that breaks its invariants is a typed error (joint channel, frame, value), not a panic.
#[test]
fn issue_14_bvh_writer_reports_bad_clips() {
    let dir = scratch("bvh_data");
    let file = dir.join("out.bvh");
    let good = one_joint_bvh(vec![vec![0.0, 1e300], vec![-1e300, 5.0]]);
    write_bvh(&good, &file).unwrap();
    assert_eq!(read_bvh(&file).unwrap(), good);
    let bad_file = dir.join("bad.bvh");
    let e = write_bvh(&one_joint_bvh(vec![vec![0.0, 1.0], vec![0.0, f64::NAN]]), &bad_file).unwrap_err();
    assert!(
        matches!(&e, ImportError::InvalidData { column: Some(c), row: Some(1), value: Some(v), .. } if c == "Hips Zrotation" && v.is_nan()),
        "{e:?}"
    );
    let mut cases = Vec::new();
    cases.push(one_joint_bvh(vec![vec![0.0]]));
    let mut b = one_joint_bvh(vec![]);
    b.frame_time = 0.0;
    cases.push(b);
    let mut b = one_joint_bvh(vec![]);
    b.joints[0].first_channel = usize::MAX;
    cases.push(b);
    let mut b = one_joint_bvh(vec![]);
    b.joints[0].offset[1] = f64::INFINITY;
    cases.push(b);
    let mut b = one_joint_bvh(vec![]);
    b.joints[0].name = "Hips {".into();
    cases.push(b);
    let mut b = one_joint_bvh(vec![]);
    b.joints[0].parent = Some(0);
    cases.push(b);
    let mut b = one_joint_bvh(vec![]);
    b.joints[0].channels = vec![Channel::Xrotation, Channel::Xrotation];
    cases.push(b);
    let mut b = one_joint_bvh(vec![]);
    b.joints.push(b.joints[0].clone());
    cases.push(b);
    for (k, bvh) in cases.iter().enumerate() {
        let e = write_bvh(bvh, &bad_file).unwrap_err();
        assert!(matches!(&e, ImportError::InvalidData { path: Some(_), .. }), "case {k}: {e:?}");
    }
    assert!(!bad_file.exists());
    assert!(temp_files(&dir).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 14 (reliability, <https://example.invalid/sinew/issues/14>): `write_atomic`
/// replaces an existing file; a failed write leaves no temporary file and the target as it
/// was; a read-only directory fails cleanly.
#[test]
fn issue_14_writes_are_atomic() {
    let dir = scratch("atomic");
    let target = dir.join("out.sto");
    write_atomic(&target, b"old").unwrap();
    write_atomic(&target, b"new contents").unwrap();
    assert_eq!(std::fs::read(&target).unwrap(), b"new contents");
    assert!(temp_files(&dir).is_empty());

    // The target directory is missing: an Io error naming the target.
    let missing = dir.join("no_such_dir").join("out.sto");
    let e = write_atomic(&missing, b"x").unwrap_err();
    assert!(matches!(&e, ImportError::Io { path, .. } if *path == missing), "{e:?}");
    assert!(e.to_string().contains("out.sto"), "{e}");
    assert!(temp_files(&dir).is_empty());

    // The rename fails (the target is a non-empty directory): nothing left, target untouched.
    let occupied = dir.join("occupied");
    std::fs::create_dir(&occupied).unwrap();
    std::fs::write(occupied.join("keep"), b"keep").unwrap();
    let e = write_atomic(&occupied, b"x").unwrap_err();
    assert!(matches!(&e, ImportError::Io { path, .. } if *path == occupied), "{e:?}");
    assert!(temp_files(&dir).is_empty(), "{:?}", temp_files(&dir));
    assert_eq!(std::fs::read(occupied.join("keep")).unwrap(), b"keep");

    // A storage write that fails leaves the old file in place.
    let s = storage(vec![0.0], vec![vec![f64::NAN]]);
    assert!(write_storage(&s, &target).is_err());
    assert_eq!(std::fs::read(&target).unwrap(), b"new contents");

    // No file name.
    assert!(matches!(write_atomic(Path::new("/"), b"x").unwrap_err(), ImportError::Io { .. }));

    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        let ro = dir.join("read_only");
        std::fs::create_dir(&ro).unwrap();
        let existing = ro.join("out.bvh");
        std::fs::write(&existing, b"old").unwrap();
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
        // Root (as in some CI containers) ignores directory permissions: then the case cannot
        // be enforced and is skipped.
        let probe = ro.join("probe");
        let enforced = std::fs::write(&probe, b"").is_err();
        let _ = std::fs::remove_file(&probe);
        if enforced {
            let e = write_atomic(&existing, b"new").unwrap_err();
            assert!(matches!(&e, ImportError::Io { path, .. } if *path == existing), "{e:?}");
            assert_eq!(std::fs::read(&existing).unwrap(), b"old");
            assert!(temp_files(&ro).is_empty());
            let e = write_bvh(&one_joint_bvh(vec![vec![0.0, 0.0]]), &existing).unwrap_err();
            assert!(matches!(&e, ImportError::Io { .. }), "{e:?}");
        } else {
            eprintln!("issue_14_writes_are_atomic: running as root, read-only directory case skipped");
        }
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
