//! Issue 14 (reliability) at the command line: outputs checked before anything is computed,
//! written atomically, bad numbers refused up front, failed optimizations never exit 0.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::sinew;

/// A fresh temporary folder for one test.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sinew-cli-reliability-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `sinew ARGS` and returns its output.
fn run(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    let mut c = sinew();
    for a in args {
        c.arg(a);
    }
    c.output().unwrap()
}

/// Asserts a refusal: non-zero, the message containing every one of `needles`.
fn refused(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert!(!o.status.success(), "expected a refusal: {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}

/// Files left in `dir` other than `keep` (probe or temporary files would show here).
fn strays(dir: &Path, keep: &[&str]) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !keep.contains(&n.as_str()))
        .collect()
}

/// Item 1: an output that is one of the inputs is refused before anything is read, and the
/// input is left byte for byte (`import`, `export`, `model convert`, `id`, the same file
/// through another spelling of its path too).
#[test]
fn issue_14_an_output_equal_to_an_input_is_refused_and_the_input_kept() {
    let dir = temp_dir("in-place");
    // import c.bvh --out c.bvh (not even a BVH: nothing is read).
    let bvh = dir.join("c.bvh");
    std::fs::write(&bvh, b"not read").unwrap();
    refused(&run(&[&"import", &bvh, &"--out", &bvh]), &["--out", "is the input", "c.bvh"]);
    assert_eq!(std::fs::read(&bvh).unwrap(), b"not read");
    // export m.json --out m.json, and via `dir/./m.json`.
    let json = dir.join("m.json");
    let o = run(&[&"export", &"walk", &"--out", &json]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read(&json).unwrap();
    refused(&run(&[&"export", &json, &"--out", &json]), &["--out", "is the input"]);
    refused(&run(&[&"export", &json, &"--out", &dir.join(".").join("m.json")]), &["--out", "is the input"]);
    assert_eq!(std::fs::read(&json).unwrap(), before);
    // model convert g.osim --out g.osim (an extension convert never writes, refused as the input first)
    // and g.json --out g.json.
    let osim = dir.join("g.osim");
    std::fs::write(&osim, b"<OpenSimDocument/>").unwrap();
    refused(&run(&[&"model", &"convert", &osim, &"--out", &osim]), &["--out", "is the input", "g.osim"]);
    assert_eq!(std::fs::read(&osim).unwrap(), b"<OpenSimDocument/>");
    let model = dir.join("g.json");
    let o = run(&[&"model", &"convert", &"gait2392", &"--out", &model]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read(&model).unwrap();
    refused(&run(&[&"model", &"convert", &model, &"--out", &model]), &["--out", "is the input"]);
    assert_eq!(std::fs::read(&model).unwrap(), before);
    // id in place: --motion m.mot --out m.mot.
    let mot = dir.join("m.mot");
    let o = run(&[&"export", &"walk", &"--out", &mot]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read(&mot).unwrap();
    refused(&run(&[&"id", &"--model", &"gait2392", &"--motion", &mot, &"--out", &mot]), &["--out", "is the input"]);
    assert_eq!(std::fs::read(&mot).unwrap(), before);
    assert!(strays(&dir, &["c.bvh", "m.json", "g.osim", "g.json", "m.mot"]).is_empty(), "{:?}", strays(&dir, &[]));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Item 1: two outputs on one path are refused, naming both flags (`--report` = `--out` for
/// `transform` and `import`, two `so` tables).
#[test]
fn issue_14_two_outputs_on_one_path_are_refused() {
    let dir = temp_dir("same-outputs");
    let out = dir.join("x.json");
    refused(&run(&[&"transform", &"--motion", &"walk", &"--out", &out, &"--report", &out]), &["--report", "--out"]);
    let bvh = dir.join("c.bvh");
    std::fs::write(&bvh, b"not read").unwrap();
    refused(&run(&[&"import", &bvh, &"--out", &out, &"--report", &out]), &["--report", "--out"]);
    let sto = dir.join("f.sto");
    refused(
        &run(&[
            &"so",
            &"--model",
            &"gait2392",
            &"--motion",
            &"none.mot",
            &"--out-forces",
            &sto,
            &"--out-activations",
            &sto,
        ]),
        &["--out-activations", "--out-forces", "f.sto"],
    );
    assert!(strays(&dir, &["c.bvh"]).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Item 1: an output extension the subcommand does not write is refused before anything is
/// computed (a whole-walk transform would take minutes; this takes well under one).
#[test]
fn issue_14_an_unknown_output_extension_is_refused_before_computing() {
    let dir = temp_dir("extension");
    let start = std::time::Instant::now();
    refused(&run(&[&"transform", &"--motion", &"walk", &"--out", &dir.join("x.txt")]), &["--out", "x.txt", ".mot"]);
    refused(
        &run(&[&"transform", &"--motion", &"walk", &"--out", &dir.join("x.mot"), &"--report", &dir.join("r.txt")]),
        &["--report", "r.txt", ".json"],
    );
    refused(&run(&[&"export", &"walk", &"--out", &dir.join("x")]), &["--out", "no file extension"]);
    refused(&run(&[&"model", &"convert", &"gait2392", &"--out", &dir.join("g.osim")]), &["--out", ".json"]);
    refused(
        &run(&[&"balance", &"--model", &"gait2392", &"--motion", &"none.mot", &"--out", &dir.join("b.sto")]),
        &["--out", ".csv"],
    );
    assert!(start.elapsed().as_secs_f64() < 20.0, "{:?}", start.elapsed());
    assert!(strays(&dir, &[]).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Item 1: an output in a folder that does not exist is refused before anything is computed.
#[test]
fn issue_14_a_missing_output_folder_is_refused_before_computing() {
    let dir = temp_dir("folder");
    let missing = dir.join("no-such-folder");
    let start = std::time::Instant::now();
    refused(
        &run(&[&"transform", &"--motion", &"walk", &"--out", &missing.join("x.mot")]),
        &["--out", "no-such-folder", "does not exist"],
    );
    refused(
        &run(&[&"transform", &"--motion", &"walk", &"--out", &dir.join("x.mot"), &"--report", &missing.join("r.json")]),
        &["--report", "does not exist"],
    );
    refused(
        &run(&[&"id", &"--model", &"gait2392", &"--motion", &"none.mot", &"--out", &missing.join("t.sto")]),
        &["--out", "does not exist"],
    );
    // An output that is a folder.
    refused(&run(&[&"export", &"walk", &"--out", &dir.join("d.json").join("..")]), &["--out"]);
    assert!(start.elapsed().as_secs_f64() < 20.0, "{:?}", start.elapsed());
    assert!(!missing.exists() && strays(&dir, &[]).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Item 3: NaN and infinite numbers are refused by the argument parser, naming the flag.
#[test]
fn issue_14_a_nan_flag_is_refused_naming_the_flag() {
    let dir = temp_dir("nan");
    let out = dir.join("x.mot");
    for (flag, value) in [
        ("--tracking-weight", "nan"),
        ("--fatigability", "inf"),
        ("--rest", "NaN"),
        ("--gravity-tilt", "nan"),
        ("--mass", "nan"),
        ("--rate", "inf"),
    ] {
        refused(
            &run(&[&"transform", &"--motion", &"walk", &flag, &value, &"--out", &out]),
            &[flag, &format!("got `{value}`")],
        );
    }
    refused(
        &run(&[&"transform", &"--motion", &"walk", &"--band", &"body=calcn_r,anchor=0:0:0,k=nan", &"--out", &out]),
        &["--band", "band k", "finite"],
    );
    let (f, a) = (dir.join("f.sto"), dir.join("a.sto"));
    let so = |flag: &str, value: &str| {
        run(&[
            &"so",
            &"--model",
            &"gait2392",
            &"--motion",
            &"none.mot",
            &flag,
            &value,
            &"--out-forces",
            &f,
            &"--out-activations",
            &a,
        ])
    };
    refused(&so("--contact-height", "nan"), &["--contact-height", "finite"]);
    refused(&so("--effort-weight", "-inf"), &["--effort-weight"]);
    refused(&so("--gravity", "0,nan,0"), &["--gravity", "finite"]);
    assert!(strays(&dir, &[]).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Item 4: numbers out of their range are refused, naming the flag and the range.
#[test]
fn issue_14_out_of_range_numbers_are_refused_naming_the_range() {
    let dir = temp_dir("range");
    let out = dir.join("x.mot");
    for (flag, value, range) in [
        ("--rate", "0", "(0, 1000]"),
        ("--rate", "5000", "(0, 1000]"),
        ("--repetitions", "1001", "1..=1000"),
        ("--scale-height", "0.1", "[0.3, 3]"),
        ("--mass", "10", "(10, 500]"),
        ("--mass", "501", "(10, 500]"),
        ("--mass", "-70", "(10, 500]"),
        ("--iterations", "100001", "0..=100000"),
    ] {
        refused(&run(&[&"transform", &"--motion", &"walk", &flag, &value, &"--out", &out]), &[flag, range]);
    }
    refused(&run(&[&"export", &"walk", &"--rate", &"1e4", &"--out", &out]), &["--rate", "(0, 1000]"]);
    // The changed body's effort weight is a conditions field: its range is the conditions'.
    refused(
        &run(&[&"transform", &"--motion", &"walk", &"--effort-weight", &"1000", &"--out", &out]),
        &["effort_weight", "[0, 100]"],
    );
    let (f, a) = (dir.join("f.sto"), dir.join("a.sto"));
    let so = |flag: &str, value: &str| {
        run(&[
            &"so",
            &"--model",
            &"gait2392",
            &"--motion",
            &"none.mot",
            &flag,
            &value,
            &"--out-forces",
            &f,
            &"--out-activations",
            &a,
        ])
    };
    refused(&so("--lowpass-hz", "0.1"), &["--lowpass-hz", "[0.5, 1000]"]);
    refused(&so("--contact-speed", "-1"), &["--contact-speed", ">= 0"]);
    refused(&so("--step-interval", "0"), &["--step-interval", ">= 1"]);
    refused(&so("--gravity", "0,-2000,0"), &["--gravity", "1000"]);
    assert!(strays(&dir, &[]).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The quick transform of the tests: half a second of the walk at 30 Hz, 3 iterations a pass.
fn quick_transform(extra: &[&str], out: &Path, report: &Path) -> Output {
    let mut c = sinew();
    c.args(["transform", "--motion", "walk", "--window", "0,0.5", "--rate", "30", "--iterations", "3"]);
    c.args(extra).arg("--out").arg(out).arg("--report").arg(report);
    c.output().unwrap()
}

/// A band this stiff (10⁶ N/m, anchored at the origin) leaves the second pass far from
/// feasible (residual RMS ~10⁶ N·m); with `--require-feasible` that is a failure.
const FAILING_BAND: &[&str] = &["--band", "body=calcn_r,anchor=0:0:0,k=1e6", "--require-feasible"];

/// Item 3 (and 2): a failed pass exits non-zero and writes nothing — a previous output
/// survives byte for byte; `--keep-best` writes the best iterate (and the report) and still
/// exits non-zero, saying so.
#[test]
fn issue_14_a_failed_pass_exits_non_zero_and_writes_nothing() {
    let dir = temp_dir("failed");
    let (out, report) = (dir.join("x.mot"), dir.join("r.json"));
    let o = quick_transform(FAILING_BAND, &out, &report);
    refused(&o, &["second pass", "not feasible", "nothing written", "--keep-best"]);
    assert!(!out.exists() && !report.exists());
    // A previous output survives a failed run.
    std::fs::write(&out, b"previous").unwrap();
    refused(&quick_transform(FAILING_BAND, &out, &report), &["nothing written"]);
    assert_eq!(std::fs::read(&out).unwrap(), b"previous");
    assert!(!report.exists());
    // --keep-best: written, and still a failure.
    let mut extra = FAILING_BAND.to_vec();
    extra.push("--keep-best");
    refused(&quick_transform(&extra, &out, &report), &["best iterate of a failed run"]);
    let mot = sinew::io::read_storage(&out).unwrap();
    assert!(mot.column("knee_angle_r").is_some() && !mot.time().is_empty());
    let r: sinew::transform::TransformReport =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert!(r.passes.last().is_some_and(|p| !p.residual.feasible && p.residual.rms > 1e3), "{:?}", r.passes);
    assert!(strays(&dir, &["x.mot", "r.json"]).is_empty(), "{:?}", strays(&dir, &[]));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Item 3: a pass stopped by its iteration limit is a warning naming the pass, its status, J
/// and the fix; the run succeeds and writes its outputs atomically (no temporary files left).
#[test]
fn issue_14_an_iteration_limit_warns_and_succeeds() {
    let dir = temp_dir("limit");
    let (out, report) = (dir.join("x.mot"), dir.join("r.json"));
    let o = quick_transform(&[], &out, &report);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: first pass: not converged after 3 iterations") && err.contains("--iterations"),
        "{err}"
    );
    assert!(err.contains(" J "), "{err}");
    assert!(out.exists() && report.exists());
    assert!(strays(&dir, &["x.mot", "r.json"]).is_empty(), "{:?}", strays(&dir, &[]));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Item 2: the CSV writers of the command line write whole files and leave nothing beside them.
#[test]
fn issue_14_csv_outputs_are_written_whole() {
    let dir = temp_dir("csv");
    let (mot, csv) = (dir.join("m.mot"), dir.join("b.csv"));
    let o = run(&[&"export", &"walk", &"--rate", &"30", &"--out", &mot]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::write(&csv, b"previous").unwrap();
    let o = run(&[&"balance", &"--model", &"gait2392", &"--motion", &mot, &"--out", &csv]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.lines().count() > 10 && text.ends_with('\n'), "{text}");
    assert!(strays(&dir, &["m.mot", "b.csv"]).is_empty(), "{:?}", strays(&dir, &[]));
    let _ = std::fs::remove_dir_all(&dir);
}
