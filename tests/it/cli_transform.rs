//! `sinew transform` as a user runs it: a small job's outputs and report, and bad input.

use crate::common::sinew;

#[test]
fn cli_transform_writes_the_motion_and_the_report() {
    let dir = std::env::temp_dir().join(format!("sinew-cli-transform-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (out, report) = (dir.join("weak.mot"), dir.join("weak.json"));
    let status = sinew()
        .args(["transform", "--motion", "walk", "--window", "0.2,0.9", "--strength", "right_leg=0.5"])
        .args(["--gravity-tilt", "10", "--band", "body=calcn_r,anchor=0.3:0:0.1,k=100"])
        .args(["--rate", "30", "--iterations", "15", "--out"])
        .arg(&out)
        .arg("--report")
        .arg(&report)
        .status()
        .unwrap();
    assert!(status.success());
    let mot = sinew::io::read_storage(&out).unwrap();
    assert!(mot.column("knee_angle_r").is_some() && mot.time().len() > 10);
    let r: sinew::transform::TransformReport =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r.conditions.strength, vec![("right_leg".to_string(), 0.5)]);
    assert_eq!(r.conditions.bands.len(), 1);
    assert_eq!(r.passes.len(), 2);
    for p in &r.passes {
        assert!(p.after.total < p.before.total, "{}", p.name);
        assert!(p.iterations > 0 && p.seconds > 0.0 && !p.j_history.is_empty());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_transform_names_bad_conditions() {
    let out = std::env::temp_dir().join("sinew-never-written.mot");
    let o =
        sinew().args(["transform", "--motion", "walk", "--gravity-tilt", "95", "--out"]).arg(&out).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("gravity.tilt"), "{err}");
    let o = sinew()
        .args(["transform", "--motion", "walk", "--band", "body=calcn_r,anchor=0:0:0,k=0,rest=0.2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("bands[0].stiffness"));
    let o = sinew().args(["transform", "--motion", "no_such_motion.json", "--out"]).arg(&out).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no_such_motion.json"));
    assert!(!out.exists());
}

/// Issue 14: an error prints its message chain only, even with `RUST_BACKTRACE` set; `-v` adds
/// the backtrace.
#[test]
fn issue_14_errors_print_the_message_chain_without_a_backtrace() {
    let out = std::env::temp_dir().join("sinew-never-written-either.mot");
    let o = sinew()
        .env("RUST_BACKTRACE", "1")
        .args(["transform", "--motion", "no_such_motion.json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.starts_with("error: ") && err.contains("no_such_motion.json"), "{err}");
    assert!(!err.to_lowercase().contains("backtrace") && err.lines().count() <= 3, "{err}");
    let o = sinew()
        .env("RUST_BACKTRACE", "1")
        .args(["-v", "transform", "--motion", "no_such_motion.json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).lines().count() > 3);
}

/// Issue 14: a `.bvh` output that cannot be written (a window, no clip) is refused before the
/// optimization runs.
#[test]
fn a_bvh_output_that_cannot_be_written_is_refused_before_computing() {
    let out = std::env::temp_dir().join(format!("sinew-never-{}.bvh", std::process::id()));
    for (args, expect) in
        [(vec!["--motion", "walk", "--window", "0,1"], "no --window"), (vec!["--motion", "walk"], "needs --bvh")]
    {
        let o = sinew().arg("transform").args(&args).arg("--out").arg(&out).output().unwrap();
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        // Refused before the first pass ran (it would have printed its figures).
        assert!(err.contains(expect) && !err.contains("first pass"), "{err}");
        assert!(!out.exists());
    }
}
