//! A long, seamless walk for issue 14's "window of a 30-minute clip" (shared by
//! `tests/it/long_clip.rs` and `benches/spacetime.rs`).
//!
//! One gait cycle of the embedded walk is repeated with the pelvis carried forward by the
//! cycle's travel. The cycle is the stretch of 0.8–1.4 s whose end pose and speed are closest to
//! its start, so the joins are as smooth as the capture itself (a real 30-minute capture has no
//! joins at all). Repeating the whole clip instead would join its last frame to its first with a
//! 45° jump of the left hip every 2.9 s, and a window padded across such a join starts from an
//! impossible motion.

use std::path::Path;

/// Rate of the written clip \[Hz\].
pub const RATE: f64 = 60.0;

/// The embedded walk's best cycle at [`RATE`]: `(rows, travel)` with `rows` the coordinates of
/// one cycle (OpenSim order, radians and metres) and `travel` the pelvis translation over it
/// (`pelvis_tx`, `pelvis_tz` index and distance).
fn walk_cycle() -> (Vec<Vec<f64>>, Vec<(usize, f64)>) {
    let base = sinew::gait2392();
    let walk = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
    let model = walk.spec.compile().unwrap();
    let (_, q) = walk.motion.resample(RATE).unwrap();
    let carried: Vec<usize> =
        ["pelvis_tx", "pelvis_tz"].iter().map(|n| model.coordinate_id(n).unwrap().index()).collect();
    let compared: Vec<usize> = (0..model.nq()).filter(|c| !carried.contains(c)).collect();
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let (lo, hi) = ((0.8 * RATE) as usize, (1.4 * RATE) as usize);
    let n = q.len();
    // Pose and speed mismatch of a join from frame i + len back to frame i.
    let mismatch = |i: usize, len: usize| -> f64 {
        compared
            .iter()
            .map(|&c| {
                let dp = q[i + len][c] - q[i][c];
                let dv = (q[i + len + 1][c] - q[i + len][c]) - (q[i + 1][c] - q[i][c]);
                dp * dp + 25.0 * dv * dv
            })
            .sum()
    };
    let mut best = (f64::INFINITY, 0, lo);
    for len in lo..=hi {
        for i in 0..n.saturating_sub(len + 1) {
            let m = mismatch(i, len);
            if m < best.0 {
                best = (m, i, len);
            }
        }
    }
    let (_, i0, len) = best;
    let rows = q[i0..i0 + len].to_vec();
    let travel = carried.iter().map(|&c| (c, q[i0 + len][c] - q[i0][c])).collect();
    (rows, travel)
}

/// Writes the embedded walk's cycle repeated for `minutes` at [`RATE`] as an OpenSim `.mot`.
pub fn write_long_walk(path: &Path, minutes: f64) {
    let (cycle, travel) = walk_cycle();
    let base = sinew::gait2392();
    let model = base.compile().unwrap();
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = (minutes * 60.0 * RATE) as usize;
    let mut time = Vec::with_capacity(n);
    let mut rows = Vec::with_capacity(n);
    for k in 0..n {
        #[allow(clippy::cast_precision_loss)]
        time.push(k as f64 / RATE);
        let (rep, i) = (k / cycle.len(), k % cycle.len());
        let mut row = cycle[i].clone();
        #[allow(clippy::cast_precision_loss)]
        for &(c, d) in &travel {
            row[c] += rep as f64 * d;
        }
        rows.push(row);
    }
    let storage = sinew::input::motion_file::mot_storage(&model, "long walk", &time, &rows);
    sinew::io::write_storage(&storage, path).unwrap();
}
