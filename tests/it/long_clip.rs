//! A window of a long clip costs what the window costs (issue 14): a 1.6 s window of a
//! 30-minute `.mot` is cut before it is filtered and fitted.

use crate::common::sinew;

#[path = "../support/long_clip.rs"]
mod seamless;

/// The seamless long walk of `minutes` written into a fresh temporary folder named by `tag`:
/// `(folder, file)`.
fn long_walk(tag: &str, minutes: f64) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("sinew-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mot = dir.join(format!("walk_{minutes}min.mot"));
    seamless::write_long_walk(&mot, minutes);
    (dir, mot)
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
    let (dir, mot) = long_walk("long-clip", 30.0);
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

#[test]
fn issue_14_a_window_read_alone_opens_as_from_the_whole_file() {
    // A window of a long `.mot` parses only its rows (with the padding and the filter's
    // margin); the motion opened must be the one the whole file gives.
    let (dir, mot) = long_walk("span", 3.0);
    let name = mot.to_str().unwrap();
    let base = sinew::gait2392();
    let mut job = sinew::job::TransformJob::new(name);
    job.window = Some([100.6, 102.2]);
    let partial = sinew::job::read_source(&job).unwrap();
    let whole = sinew::input::read_source(name).unwrap();
    let (sinew::input::Source::Mot(part, extent, _), sinew::input::Source::Mot(all, extent_all, _)) =
        (&partial, &whole)
    else {
        panic!("not read as .mot");
    };
    assert_eq!(extent, extent_all);
    assert!(part.nrows() * 10 < all.nrows(), "{} of {} rows parsed", part.nrows(), all.nrows());
    let options = sinew::input::OpenOptions { window: Some((100.35, 102.45)), ..Default::default() };
    let a = sinew::input::map_source(&partial, &base, "gait2392", &options).unwrap();
    let b = sinew::input::map_source(&whole, &base, "gait2392", &options).unwrap();
    assert_eq!(a.motion.control, b.motion.control);
    assert_eq!(a.motion.duration, b.motion.duration);
    // A window beyond the rows read is refused, not filtered over missing rows.
    let far = sinew::input::OpenOptions { window: Some((10.0, 11.6)), ..Default::default() };
    let e = sinew::input::map_source(&partial, &base, "gait2392", &far).unwrap_err();
    assert!(e.to_string().contains("were read"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn issue_14_the_long_clip_has_no_joins_larger_than_the_capture_s_own_steps() {
    let (dir, mot) = long_walk("joins", 1.0);
    let model = sinew::gait2392().compile().unwrap();
    let rotational = |label: &str| {
        model
            .coordinate_id(label)
            .is_some_and(|c| model.coordinates()[c.index()].motion_type == sinew::model::spec::MotionType::Rotational)
    };
    let s = sinew::io::read_storage(&mot).unwrap().to_si(&rotational);
    // The largest change between two rows (radians, metres) over every coordinate but the
    // translations carried from cycle to cycle: over the whole minute (joins included), and in
    // the embedded walk itself at the same rate.
    let carried = ["pelvis_tx", "pelvis_tz"].map(|n| model.coordinate_id(n).unwrap().index());
    let mut all: f64 = 0.0;
    for (label, col) in s.labels().iter().zip(s.columns()) {
        if carried.contains(&model.coordinate_id(label).unwrap().index()) {
            continue;
        }
        for i in 1..col.len() {
            all = all.max((col[i] - col[i - 1]).abs());
        }
    }
    let walk = sinew::input::open_motion("walk", &sinew::gait2392(), "gait2392", &Default::default()).unwrap();
    let (_, q) = walk.motion.resample(seamless::RATE).unwrap();
    let mut own: f64 = 0.0;
    for i in 1..q.len() {
        for c in (0..q[i].len()).filter(|c| !carried.contains(c)) {
            own = own.max((q[i][c] - q[i - 1][c]).abs());
        }
    }
    println!("largest row-to-row change: {all:.4} over a minute of the long clip, {own:.4} in the walk");
    assert!(all <= own * 1.0001, "a join jumps {all} (the capture's largest step is {own})");
    let _ = std::fs::remove_dir_all(&dir);
}
