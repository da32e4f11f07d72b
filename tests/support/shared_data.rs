//! The `../shared/data` gate, shared by every test that reads it (`tests/it` includes it as a
//! module; `crates/io/tests/*.rs` include it with `#[path]`, since they cannot use the facade).
//!
//! On a user's fresh clone `../shared` is absent: such a test prints a visible
//! `SKIPPED <test>: <path> is absent …` line and returns. In CI (`CI` set to anything
//! non-empty, as CI services set it) the data must be there, so its absence FAILS the test
//! instead of letting it pass without checking anything.

use std::path::{Path, PathBuf};

/// What a test does when its shared data are absent.
#[derive(Debug, PartialEq, Eq)]
pub enum WhenAbsent {
    /// Print `SKIPPED …` and return (a fresh clone).
    Skip,
    /// Panic (CI must have `../shared`); carries the value of `CI`.
    Fail(String),
}

/// The decision from the value of the `CI` environment variable: set and non-empty fails.
pub fn when_absent(ci: Option<&str>) -> WhenAbsent {
    match ci {
        Some(v) if !v.is_empty() => WhenAbsent::Fail(v.to_owned()),
        _ => WhenAbsent::Skip,
    }
}

/// `path` if it exists. Otherwise, outside CI, prints `SKIPPED <test>: <path> is absent (it is
/// present in CI)` and returns `None`; in CI, panics naming the missing path.
pub fn require_shared(path: PathBuf, test: &str) -> Option<PathBuf> {
    if path.exists() {
        return Some(path);
    }
    let ci = std::env::var("CI").ok();
    match absent(&path, test, &when_absent(ci.as_deref())) {
        Ok(skipped) => {
            println!("{skipped}");
            None
        }
        Err(failure) => panic!("{failure}"),
    }
}

/// The line a skipped test prints (`Ok`) or the message a failing one panics with (`Err`).
fn absent(path: &Path, test: &str, decision: &WhenAbsent) -> Result<String, String> {
    match decision {
        WhenAbsent::Skip => Ok(format!("SKIPPED {test}: {} is absent (it is present in CI)", path.display())),
        WhenAbsent::Fail(ci) => Err(format!(
            "{test}: {} is absent, but CI={ci:?} is set: CI must have ../shared (the shared data next to the \
             repository); unset CI to skip such tests on a fresh clone",
            path.display()
        )),
    }
}

#[test]
fn shared_data_gate_skips_locally_and_fails_in_ci() {
    assert_eq!(when_absent(None), WhenAbsent::Skip);
    assert_eq!(when_absent(Some("")), WhenAbsent::Skip);
    assert_eq!(when_absent(Some("true")), WhenAbsent::Fail("true".into()));
    assert_eq!(when_absent(Some("1")), WhenAbsent::Fail("1".into()));
    let path = Path::new("/nonexistent/shared/data/x.bvh");
    let skipped = absent(path, "gate test", &WhenAbsent::Skip).expect("skipped outside CI");
    assert_eq!(skipped, "SKIPPED gate test: /nonexistent/shared/data/x.bvh is absent (it is present in CI)");
    let failure = absent(path, "gate test", &WhenAbsent::Fail("true".into())).expect_err("a failure in CI");
    assert!(failure.starts_with("gate test: /nonexistent/shared/data/x.bvh is absent"), "{failure}");
    assert!(failure.contains("CI=\"true\"") && failure.contains("CI must have ../shared"), "{failure}");
    // Present data are returned whatever `CI` says.
    let present = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    assert_eq!(require_shared(present.clone(), "gate test"), Some(present));
}
