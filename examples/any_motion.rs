//! Issue 13's seven motions, one base transform each, as a Markdown table for
//! `docs/validation.md`: status, residual RMS `sqrt(J/T)` of the last pass \[N·m and N\],
//! heading, hips and knees against the capture \[deg\], coordinates newly out of range, the
//! change of the centre of mass's height excursion \[m\] and of the trunk's swing \[deg\],
//! iterations and time per pass.
//!
//!     cargo run --release --example any_motion [-- [--contact-edge=S] [--stance-replans=N] CASE ...]     # CASE: jump, turn, walk, run, treadmill, kick, uphill
//!
//! `--contact-edge=S` sets the stance edges' half-width \[s\] (`TransformOptions::contact_edge`).
//! `--stance-replans=N` re-plans the stance edges from the residual up to N times
//! (`TransformOptions::stance_replans`).
//!
//! Reads `../shared/data` (the uphill walk is embedded); the cases, windows and targets are in
//! `tests/support/any_motion_cases.rs`, shared with `tests/it/any_motion.rs`. Prints every
//! case's figures in full after the table.

#[path = "../tests/support/any_motion_cases.rs"]
mod cases;

use cases::Case;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let edge: Option<f64> =
        args.iter().find_map(|a| a.strip_prefix("--contact-edge=")).map(|v| v.parse().expect("--contact-edge=SECONDS"));
    let replans: Option<usize> =
        args.iter().find_map(|a| a.strip_prefix("--stance-replans=")).map(|v| v.parse().expect("--stance-replans=N"));
    let wanted: Vec<String> = args.into_iter().filter(|a| !a.starts_with("--")).collect();
    let pick = |c: Case| wanted.is_empty() || wanted.iter().any(|w| w == c.key());
    let data = cases::data_dir();
    let mut rows = Vec::new();
    let mut details = Vec::new();
    for case in Case::ALL.into_iter().filter(|&c| pick(c)) {
        if let Some(missing) = case.files().iter().find(|f| !data.join(f).exists()) {
            rows.push(format!("| {} | skipped: {} is absent |", case.name(), data.join(missing).display()));
            continue;
        }
        eprintln!("{} …", case.name());
        let outcome = cases::prepare_with(case, &data, |o| {
            if let Some(e) = edge {
                o.contact_edge = e;
            }
            if let Some(n) = replans {
                o.stance_replans = n;
            }
        })
        .and_then(|p| cases::run(&p));
        match outcome {
            Ok(o) => {
                rows.push(o.row());
                let failures = o.failures();
                let verdict = if failures.is_empty() {
                    "meets every target".to_string()
                } else {
                    format!("misses: {}", failures.join("; "))
                };
                details.push(format!("{o}\n  {verdict}"));
            }
            Err(e) => rows.push(format!("| {} | error: {e} |", case.name())),
        }
    }
    println!("{}", cases::Outcome::header());
    for r in &rows {
        println!("{r}");
    }
    println!();
    for d in &details {
        println!("{d}\n");
    }
}
