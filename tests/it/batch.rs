//! Issue 18: `sinew batch` and `sinew::batch` — manifests read strictly, items resumable, a
//! failed item recorded without stopping the batch, shards, and the same motion as
//! `sinew transform` for the same job.

use crate::common::sinew;

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("sinew-batch-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Two embedded clips × two conditions, short windows, few iterations; and one item that
/// cannot run.
const MANIFEST: &str = r#"{
  "settings": { "rate": 30, "iterations": 8 },
  "clips": [
    { "name": "walk", "motion": "walk", "window": [0.2, 0.9] },
    { "name": "kick", "motion": "kick_front", "window": [1.0, 1.6] },
    { "name": "missing", "motion": "no_such_clip.bvh" }
  ],
  "conditions": { "base": {}, "weak": { "strength": { "right_leg": 0.5 } } }
}"#;

#[test]
fn issue_18_a_batch_runs_every_item_records_failures_and_resumes() {
    let dir = scratch("run");
    let manifest = dir.join("manifest.json");
    std::fs::write(&manifest, MANIFEST).unwrap();
    let out = dir.join("out");
    let run = || sinew().arg("batch").arg(&manifest).arg("--out").arg(&out).args(["--jobs", "2"]).output().unwrap();
    let o = run();
    let err = String::from_utf8_lossy(&o.stderr);
    // Two items fail (the missing clip under both conditions): the exit status says so, the
    // other four are written.
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("2 of 6 items failed"), "{err}");
    // Eight iterations converge nothing: every computed item is said not to be.
    assert!(
        err.contains("warning: walk-base: not_converged") || err.contains("warning: walk-base: not_feasible"),
        "{err}"
    );
    let records: Vec<sinew::batch::Record> =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let ids: Vec<&str> = records.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids, ["walk-base", "walk-weak", "kick-base", "kick-weak", "missing-base", "missing-weak"]);
    for r in &records[..4] {
        assert_eq!(r.status, sinew::batch::ItemStatus::Done, "{r:?}");
        assert!(out.join(&r.output).exists() && out.join(format!("{}.report.json", r.id)).exists());
        assert!(r.j.is_some_and(f64::is_finite) && r.iterations > 0);
    }
    for r in &records[4..] {
        assert_eq!(r.status, sinew::batch::ItemStatus::Failed);
        assert!(r.message.contains("no_such_clip.bvh"), "{}", r.message);
        let error = std::fs::read_to_string(out.join(format!("{}.error.txt", r.id))).unwrap();
        assert!(error.contains("no_such_clip.bvh"));
    }
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7, "{csv}");
    // The weakened items carry their conditions (the report holds the job).
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("walk-weak.report.json")).unwrap()).unwrap();
    assert_eq!(report["job"]["conditions"]["strength"][0][0], "right_leg");
    assert_eq!(report["report"]["passes"].as_array().unwrap().len(), 2);
    // Resumed: the finished items are skipped, the motion untouched; the failed ones run again.
    let before = std::fs::read(out.join("walk-base.mot")).unwrap();
    let modified = std::fs::metadata(out.join("walk-base.mot")).unwrap().modified().unwrap();
    let o = run();
    assert!(!o.status.success());
    let records: Vec<sinew::batch::Record> =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let skipped = records.iter().filter(|r| r.status == sinew::batch::ItemStatus::Skipped).count();
    assert_eq!(skipped, 4, "{records:?}");
    assert_eq!(std::fs::metadata(out.join("walk-base.mot")).unwrap().modified().unwrap(), modified);
    // --force runs them again, to the same bytes.
    let o =
        sinew().arg("batch").arg(&manifest).arg("--out").arg(&out).args(["--force", "--jobs", "1"]).output().unwrap();
    assert!(!o.status.success());
    assert_eq!(std::fs::read(out.join("walk-base.mot")).unwrap(), before);
    let records: Vec<sinew::batch::Record> =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(records[..4].iter().all(|r| r.status == sinew::batch::ItemStatus::Done));
    // A changed job under the same id is not "finished".
    let changed = MANIFEST.replace("\"iterations\": 8", "\"iterations\": 9");
    std::fs::write(&manifest, changed).unwrap();
    let _ = run();
    let records: Vec<sinew::batch::Record> =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(records[..4].iter().all(|r| r.status == sinew::batch::ItemStatus::Done), "{records:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn issue_18_a_batch_item_equals_sinew_transform_of_the_same_job() {
    let dir = scratch("same");
    let manifest = dir.join("m.csv");
    std::fs::write(dir.join("weak.json"), r#"{"strength": [["right_leg", 0.5]], "gravity": {"tilt": {"degrees": 5}}}"#)
        .unwrap();
    std::fs::write(&manifest, "id,motion,t0,t1,conditions\nw,walk,0.2,0.9,weak.json\n").unwrap();
    // The CSV manifest has no settings columns: the defaults, as the CLI's.
    let out = dir.join("out");
    let o = sinew().arg("batch").arg(&manifest).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cli = dir.join("cli.mot");
    let o = sinew()
        .args(["transform", "--motion", "walk", "--window", "0.2,0.9", "--conditions"])
        .arg(dir.join("weak.json"))
        .arg("--out")
        .arg(&cli)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(out.join("w.mot")).unwrap(), std::fs::read(&cli).unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn issue_18_manifests_are_read_strictly_with_the_file_and_the_field() {
    let dir = scratch("strict");
    let cases: &[(&str, &str, &str)] = &[
        (
            "a.json",
            r#"{"clips": [{"motion": "walk"}], "conditions": {"c": {"strenght": {"right_leg": 0.2}}}}"#,
            "strenght",
        ),
        ("b.json", r#"{"clips": [{"motion": "walk", "windw": [0, 1]}], "conditions": {"c": {}}}"#, "windw"),
        ("c.json", r#"[{"id": "x", "motion": "walk"}, {"id": "x", "motion": "kick_front"}]"#, "used twice"),
        ("d.json", r#"[{"id": "../x", "motion": "walk"}]"#, "file name"),
        ("e.json", r#"[{"motion": "walk", "format": "exe"}]"#, "format `exe`"),
        ("f.json", r#"[{"motion": "walk", "settings": {"rate": 1e9}}]"#, "settings.rate"),
        ("f2.json", r#"[{"motion": "walk", "settings": {"stance_replans": 21}}]"#, "settings.stance_replans"),
        ("f3.json", r#"[{"motion": "walk", "settings": {"relaxations": 7}}]"#, "settings.relaxations"),
        ("g.csv", "motion,speed\nwalk,1\n", "unknown column `speed`"),
        ("h.csv", "motion,t0,t1\nwalk,0\n", "h.csv:2"),
        ("i.csv", "motion,t0\nwalk,0.5\n", "both t0 and t1"),
        ("j.json", r#"[{"motion": "walk", "conditions": {"strength": {"right_leg": 50}}}]"#, "strength"),
    ];
    for (name, text, expect) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let e = sinew::batch::read_manifest(&path).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains(expect) && e.contains(name), "{name}: {e}");
    }
    // A matrix: ids CLIP-CONDITION, relative paths against the manifest's folder.
    let path = dir.join("ok.json");
    std::fs::write(
        &path,
        r#"{"clips": [{"motion": "walk"}, {"name": "k", "motion": "clips/k.bvh", "window": [0, 1]}],
            "conditions": {"base": {}, "limp": {"strength": {"right_leg": 0.2, "soleus_r": 0.5}}}}"#,
    )
    .unwrap();
    let items = sinew::batch::read_manifest(&path).unwrap();
    let ids: Vec<&str> = items.iter().map(|i| i.id.as_str()).collect();
    assert_eq!(ids, ["walk-base", "walk-limp", "k-base", "k-limp"]);
    assert_eq!(items[0].job.motion, "walk");
    assert_eq!(std::path::Path::new(&items[2].job.motion), dir.join("clips/k.bvh"));
    // Strength as an object keeps the order written.
    assert_eq!(items[1].job.conditions.strength, vec![("right_leg".into(), 0.2), ("soleus_r".into(), 0.5)]);
    // Shards partition the items in manifest order.
    let s0 = sinew::batch::shard(&items, 0, 3).unwrap();
    let s1 = sinew::batch::shard(&items, 1, 3).unwrap();
    let s2 = sinew::batch::shard(&items, 2, 3).unwrap();
    let ids = |s: &[sinew::batch::Item]| s.iter().map(|i| i.id.clone()).collect::<Vec<_>>();
    assert_eq!(ids(&s0), ["walk-base", "k-limp"]);
    assert_eq!(ids(&s1), ["walk-limp"]);
    assert_eq!(ids(&s2), ["k-base"]);
    assert!(sinew::batch::shard(&items, 3, 3).is_err());
    let o = sinew().arg("batch").arg(&path).args(["--out", "x", "--shard", "2/2"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("shard 2/2"));
    let _ = std::fs::remove_dir_all(&dir);
}
