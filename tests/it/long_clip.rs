//! A window of a long clip costs what the window costs (issue 14): a 1.6 s window of a
//! 30-minute `.mot` is cut before it is filtered and fitted.

use crate::common::sinew;

/// The embedded walk, repeated for `minutes` at 60 Hz as an OpenSim `.mot` (the pelvis moving
/// on by one cycle's travel each cycle).
fn long_walk_mot(minutes: f64, path: &std::path::Path) {
    let base = sinew::gait2392();
    let walk = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
    let model = walk.spec.compile().unwrap();
    let (time, q) = walk.motion.resample(60.0).unwrap();
    let period = walk.motion.duration;
    let tx = model.coordinate_id("pelvis_tx").unwrap().index();
    let travel = q[q.len() - 1][tx] - q[0][tx];
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = (minutes * 60.0 * 60.0) as usize;
    let mut all_t = Vec::with_capacity(n);
    let mut all_q = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 / 60.0;
        let cycle = (t / period).floor();
        let i = (((t - cycle * period) * 60.0).round() as usize).min(time.len() - 1);
        let mut row = q[i].clone();
        row[tx] += cycle * travel;
        all_t.push(t);
        all_q.push(row);
    }
    let storage = sinew::input::motion_file::mot_storage(&model, "long walk", &all_t, &all_q);
    sinew::io::write_storage(&storage, path).unwrap();
}

/// Largest resident set size the process has had \[bytes\] (`VmHWM`), if the OS reports it.
fn peak_rss(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

#[test]
fn issue_14_a_window_of_a_30_minute_clip_stays_small() {
    let dir = std::env::temp_dir().join(format!("sinew-long-clip-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mot = dir.join("walk_30min.mot");
    long_walk_mot(30.0, &mot);
    let out = dir.join("window.mot");
    let start = std::time::Instant::now();
    let mut child = sinew()
        .args(["transform", "--motion"])
        .arg(&mot)
        .args(["--window", "1000,1001.6", "--rate", "30", "--iterations", "3", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Poll the child's peak memory until it ends.
    let mut peak = 0;
    loop {
        if let Some(p) = peak_rss(child.id()) {
            peak = peak.max(p);
        }
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let output = child.wait_with_output().unwrap();
    let seconds = start.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{err}");
    #[allow(clippy::cast_precision_loss)]
    let mib = peak as f64 / (1024.0 * 1024.0);
    println!("1.6 s window of a 30-minute .mot: {seconds:.2} s wall (this build), peak {mib:.0} MiB");
    assert!(peak > 0, "no /proc status: cannot measure");
    assert!(mib < 500.0, "{mib} MiB");
    // The window, not the clip: its duration is free within T₀ e^{±0.5} in the optimization.
    let back = sinew::io::read_storage(&out).unwrap();
    let t = back.time();
    let d = t[t.len() - 1] - t[0];
    assert!((1.6 * (-0.5f64).exp()..=1.6 * 0.5f64.exp()).contains(&d), "{} .. {}", t[0], t[t.len() - 1]);
    let _ = std::fs::remove_dir_all(&dir);
}
