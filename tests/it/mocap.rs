//! The CMU clips mapped onto gait2392 by inverse kinematics.

use sinew::mocap::{BvhImportOptions, import_bvh};

use crate::common::shared;

fn import(file: &str) -> Option<sinew::mocap::BvhImport> {
    let path = shared(&format!("mocap/{file}"), "BVH import")?;
    let bvh = sinew::io::bvh::read_bvh(&path).unwrap();
    Some(import_bvh(&bvh, &sinew::gait2392(), &BvhImportOptions::cmu()).unwrap())
}

#[test]
fn the_cmu_walk_maps_onto_gait2392_within_2_cm() {
    let Some(imp) = import("walk_cmu_02_01.bvh") else { return };
    let r = &imp.report;
    println!(
        "walk: {} frames, RMS joint-centre error {:.4} m, max {:.4} m",
        r.frames, r.rms_joint_error, r.max_joint_error
    );
    println!("per joint: {:?}", r.per_joint_rms);
    println!("scale factors: {:?}", r.scale_factors);
    assert_eq!(r.frames, 343);
    assert!(r.rms_joint_error < 0.02, "{}", r.rms_joint_error);
    // The walk goes forward (+X in Sinew's ground) about 3.4 m.
    let model = imp.model.compile().unwrap();
    let tx = model.coordinate_id("pelvis_tx").unwrap().index();
    let travel = imp.q[imp.q.len() - 1][tx] - imp.q[0][tx];
    println!("pelvis travel {travel:.3} m");
    assert!((3.0..3.7).contains(&travel), "{travel}");
}

#[test]
fn the_cmu_kicks_map_onto_gait2392() {
    for file in ["kick_front_cmu_135_04.bvh", "kick_side_cmu_135_11.bvh"] {
        let Some(imp) = import(file) else { return };
        let r = &imp.report;
        println!(
            "{file}: {} frames, RMS joint-centre error {:.4} m, max {:.4} m",
            r.frames, r.rms_joint_error, r.max_joint_error
        );
        assert!(r.rms_joint_error < 0.03, "{file}: {}", r.rms_joint_error);
    }
}
