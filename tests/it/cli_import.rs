//! `sinew import` and `sinew export` on other people's rigs, as a user runs them (issue 12).

use crate::common::{shared, sinew};

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("sinew-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn cli_imports_a_bandai_clip_with_no_flags_and_writes_it_back_on_its_rig() {
    let Some(clip) = shared("mocap/rigs/bandai_dataset-2_walk-turn-left_normal_001.bvh", "cli import") else {
        return;
    };
    let dir = temp_dir("import");
    let (json, report, back) = (dir.join("turn.json"), dir.join("fit.json"), dir.join("back.bvh"));
    let o = sinew().arg("import").arg(&clip).arg("--out").arg(&json).arg("--report").arg(&report).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // What was decided, in one line; no warnings on a good clip.
    assert!(err.contains("Bandai Namco rig") && err.contains("unit cm"), "{err}");
    assert!(!err.contains("warning"), "{err}");
    // The motion file records the decisions and no credit unless given.
    let file = sinew::input::motion_file::MotionFile::read(&json).unwrap();
    assert_eq!(file.capture.as_ref().map(|d| d.unit.as_str()), Some("cm"));
    assert!(file.credits.is_empty());
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    // Six plausibility checks, the clip's glitches and the soles' calibration.
    assert!(r["checks"].as_array().is_some_and(|c| c.len() == 8), "{r}");
    // Back onto the clip's own rig: the same hip heights (cm, Y up).
    let o = sinew().arg("export").arg(&json).arg("--out").arg(&back).arg("--bvh").arg(&clip).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (sinew::io::bvh::read_bvh(&clip).unwrap(), sinew::io::bvh::read_bvh(&back).unwrap());
    let hips = a.joint_index("Hips").unwrap();
    let (mut pa, mut pb) = (Vec::new(), Vec::new());
    let mut worst: f64 = 0.0;
    for f in 0..a.frames.len() {
        a.joint_transforms(f, &mut pa);
        b.joint_transforms(f, &mut pb);
        worst = worst.max((pa[hips].origin[1] - pb[hips].origin[1]).abs());
    }
    println!("export back onto the Bandai rig: hips within {worst:.3} cm");
    assert!(worst < 3.0, "{worst} cm");
    // With a credit.
    let o = sinew()
        .arg("import")
        .arg(&clip)
        .args(["--credit", "Bandai Namco Research Motion Dataset (CC BY-NC 4.0)", "--out"])
        .arg(&json)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(sinew::input::motion_file::MotionFile::read(&json).unwrap().credits.contains("Bandai Namco"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_strict_refuses_centimetres_read_as_metres() {
    let Some(clip) = shared("mocap/rigs/bandai_dataset-2_run_normal_002.bvh", "cli strict") else { return };
    let dir = temp_dir("strict");
    let out = dir.join("x.mot");
    let o = sinew().arg("import").arg(&clip).args(["--unit-scale", "1", "--out"]).arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("warning") && err.contains("standing_height"), "{err}");
    let o =
        sinew().arg("import").arg(&clip).args(["--unit-scale", "1", "--strict", "--out"]).arg(&out).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--strict"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_an_unknown_rig_lists_its_joints_and_writes_a_starter_map() {
    let dir = temp_dir("rig");
    let clip = dir.join("robot.bvh");
    let text = "HIERARCHY\nROOT Base\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n JOINT LinkA\n {\n  OFFSET 0 -40 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  JOINT LinkB\n  {\n   OFFSET 0 -40 0\n   CHANNELS 3 Zrotation Yrotation Xrotation\n   End Site\n   {\n    OFFSET 0 -5 10\n   }\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.01\n0 90 0 0 0 0 0 0 0 0 0 0\n0 90 1 0 0 0 0 0 0 0 0 0\n";
    std::fs::write(&clip, text).unwrap();
    let map = dir.join("robot.toml");
    let o = sinew()
        .arg("import")
        .arg(&clip)
        .arg("--write-joint-map")
        .arg(&map)
        .arg("--out")
        .arg(dir.join("x.mot"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("LinkA") && err.contains("LinkB"), "{err}");
    let starter = std::fs::read_to_string(&map).unwrap();
    assert!(starter.contains("right_knee") && starter.contains("LinkA"), "{starter}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_exports_an_opensim_motion_to_gltf() {
    let Some(ik) = shared("opensim/subject01_walk1/subject01_walk1_ik.mot", "cli export .mot") else { return };
    let dir = temp_dir("export-mot");
    let glb = dir.join("walk.glb");
    let o = sinew().arg("export").arg(&ik).args(["--model", "gait2392", "--out"]).arg(&glb).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let g = gltf::Gltf::from_slice(&std::fs::read(&glb).unwrap()).expect("a valid glTF");
    assert_eq!(g.document.animations().count(), 1);
    let _ = std::fs::remove_dir_all(&dir);
}
