//! `parse_bvh` on arbitrary UTF-8: it must return (`Ok` or a typed error) without panicking,
//! and whatever parses must write back to text that parses to an equal `Bvh`, and run through
//! the forward kinematics.

#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use sinew_io::{bvh_to_string, parse_bvh};

fuzz_target!(|text: &str| {
    let Ok(bvh) = parse_bvh(text, Path::new("fuzz.bvh")) else { return };
    let again = parse_bvh(&bvh_to_string(&bvh), Path::new("fuzz-copy.bvh")).expect("written BVH parses");
    assert!(again == bvh, "BVH round trip changed the data");
    let mut poses = Vec::with_capacity(bvh.joints.len());
    for frame in 0..bvh.frames.len().min(8) {
        bvh.joint_transforms(frame, &mut poses);
        for joint in 0..bvh.joints.len() {
            let _ = bvh.end_site_position(frame, joint);
        }
    }
});
