//! Issue 14 (reliability): the spline fit of a long clip is linear in time and memory.
//!
//! This binary installs a counting global allocator, so it holds this one test only (other
//! tests running in parallel would count towards its peak).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use sinew_solver::motion::{FitOptions, fit};

/// The system allocator, counting live bytes and their peak.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

#[allow(unsafe_code)]
// SAFETY: every call is forwarded unchanged to the system allocator; only counters are added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's layout.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let live = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(live, Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `alloc` above with this layout.
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: forwarded with the caller's pointer, layout and size.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                let live = LIVE.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size - layout.size();
                PEAK.fetch_max(live, Ordering::Relaxed);
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Issue 14 (reliability, <https://example.invalid/sinew/issues/14>): fitting a 30-minute,
/// 60 Hz, 23-coordinate clip completes, allocates memory linear in its length (the dense
/// solve needed an `n × n` matrix: 16 GB here), and its time is printed.
#[test]
fn issue_14_thirty_minute_fit_is_linear_in_memory_and_time() {
    let (rate, minutes, nc) = (60.0, 30.0, 23);
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let ns = (minutes * 60.0 * rate) as usize + 1;
    let times: Vec<f64> = (0..ns).map(|k| k as f64 / rate).collect();
    // Smooth gait-like signals: a few harmonics of a 1.1 s cycle, a slow drift, per coordinate.
    let y: Vec<Vec<f64>> = times
        .iter()
        .map(|&t| {
            (0..nc)
                .map(|c| {
                    let w = std::f64::consts::TAU / 1.1;
                    let phase = c as f64 * 0.37;
                    0.6 * (w * t + phase).sin() + 0.15 * (2.0 * w * t + 2.0 * phase).cos() + 0.01 * (t / 60.0).sin()
                })
                .collect()
        })
        .collect();
    let options = FitOptions::default();
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let start = Instant::now();
    let (motion, report) = fit(&times, &y, &options).unwrap();
    let seconds = start.elapsed().as_secs_f64();
    let peak = PEAK.load(Ordering::Relaxed) - before;
    let n = motion.n_control();
    // 1800 s / 0.04 s spans.
    assert_eq!(n, 45_000 + 3);
    assert!(report.max.iter().all(|&e| e < 1e-3), "{report:?}");
    // What the banded fit holds at once, in f64s: the band (4 n), the right-hand sides and the
    // control points (n · nc each) and each sample's span (5 per sample). Allow twice that.
    let linear = 8 * (4 * n + 2 * n * nc + 5 * ns);
    let dense = 8 * n * n;
    println!(
        "issue 14: fit of {ns} samples × {nc} coordinates ({n} control points) in {seconds:.3} s, \
         peak extra memory {:.1} MB (linear bound {:.1} MB; a dense n × n matrix would be {:.1} GB)",
        peak as f64 / 1e6,
        2.0 * linear as f64 / 1e6,
        dense as f64 / 1e9
    );
    assert!(peak <= 2 * linear, "peak {peak} B > 2 × {linear} B: the fit is not linear in memory");
    // Generous for an unoptimized build on a loaded machine; the dense fit took minutes.
    assert!(seconds < 30.0, "the fit took {seconds} s");
}
