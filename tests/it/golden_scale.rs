//! Body-size scaling against OpenSim 4.6's `Model::scale` (fixtures from
//! `tools/golden/gen_scale_golden.py`): non-uniform factors on all 12 gait2392 bodies, total
//! mass 80 kg, with and without preserved mass distribution.

use sinew::model::ScaleSet;
use sinew::model::spec::{ModelSpec, PathPointKind};

use crate::common::{Residual, table};
use crate::golden_model::{check_bodies, check_kinematics};

fn scale_set(mass_file: &str) -> ScaleSet {
    let f = table("golden_scaled_factors.csv");
    let body_factors = (0..f.rows.len())
        .map(|r| (f.rows[r][0].clone(), [f.number(r, 1).unwrap(), f.number(r, 2).unwrap(), f.number(r, 3).unwrap()]))
        .collect();
    let m = table(mass_file);
    let get = |name: &str| m.rows.iter().position(|row| row[0] == name).map(|r| m.number(r, 1).unwrap()).unwrap();
    ScaleSet {
        body_factors,
        default_factors: [1.0; 3],
        final_mass: Some(get("final_mass")),
        preserve_mass_distribution: get("preserve_mass_distribution") != 0.0,
    }
}

fn check_scaled_bodies(spec: &ModelSpec, file: &str) {
    let t = table(file);
    // Measured: masses and mass centres bit for bit, inertias 8.7e-19 (one rounding of a small
    // one). The tolerances are ~15 roundings of the largest value (37 kg, 0.31 m, 1.65 kg·m²).
    let mut rm = Residual::new(&format!("{file} mass [kg]"), 1e-13);
    let mut rc = Residual::new(&format!("{file} mass centre [m]"), 1e-15);
    let mut ri = Residual::new(&format!("{file} inertia [kg m^2]"), 4e-15);
    for (r, row) in t.rows.iter().enumerate() {
        let b = spec.bodies.iter().find(|b| b.name == row[0]).unwrap();
        let at = || row[0].clone();
        rm.add(b.mass, t.number(r, 1).unwrap(), at);
        for k in 0..3 {
            rc.add(b.mass_center[k], t.number(r, 2 + k).unwrap(), at);
        }
        for k in 0..6 {
            ri.add(b.inertia[k], t.number(r, 5 + k).unwrap(), at);
        }
    }
    rm.check();
    rc.check();
    ri.check();
}

#[test]
fn scaling_matches_opensim_scale_tool() {
    let generic = sinew::gait2392();
    let spec = generic.scaled(&scale_set("golden_scaled_mass.csv")).unwrap();
    check_scaled_bodies(&spec, "golden_scaled_bodies.csv");
    println!("scaled total mass − 80 kg: {:.2e} kg", (spec.total_mass() - 80.0).abs());
    assert!((spec.total_mass() - 80.0).abs() < 1e-12);

    // Joint offset frames.
    let t = table("golden_scaled_frames.csv");
    let mut rf = Residual::new("golden_scaled_frames.csv translation [m]", 1e-15);
    for (r, row) in t.rows.iter().enumerate() {
        let j = spec.joints.iter().find(|j| j.name == row[0]).unwrap();
        let frame = if row[1] == "parent" { &j.parent } else { &j.child };
        for k in 0..3 {
            rf.add(frame.translation[k], t.number(r, 2 + k).unwrap(), || format!("{} {}", row[0], row[1]));
            assert_eq!(frame.orientation[k], t.number(r, 5 + k).unwrap());
        }
    }
    rf.check();

    // Muscle parameters.
    let t = table("golden_scaled_muscles.csv");
    // Measured bit for bit; ~20 roundings of the longest (0.59 m).
    let mut rl = Residual::new("golden_scaled_muscles.csv fiber and tendon lengths [m]", 2e-15);
    for (r, row) in t.rows.iter().enumerate() {
        let m = spec.muscles.iter().find(|m| m.name == row[0]).unwrap();
        rl.add(m.optimal_fiber_length, t.number(r, 1).unwrap(), || row[0].clone());
        rl.add(m.tendon_slack_length, t.number(r, 2).unwrap(), || row[0].clone());
        assert_eq!(m.max_isometric_force, t.number(r, 3).unwrap());
    }
    rl.check();

    // Path points (moving points at the default pose).
    let model = spec.compile().unwrap();
    let q0 = model.default_q();
    let t = table("golden_scaled_pathpoints.csv");
    let mut rp = Residual::new("golden_scaled_pathpoints.csv location [m]", 1e-15);
    for (r, row) in t.rows.iter().enumerate() {
        let m = spec.muscles.iter().find(|m| m.name == row[0]).unwrap();
        let p = m.path.iter().find(|p| p.name == row[1]).unwrap();
        assert_eq!(p.body, row[3]);
        let loc = match &p.kind {
            PathPointKind::Fixed { location } | PathPointKind::Conditional { location, .. } => *location,
            PathPointKind::Moving { location } => location.each_ref().map(|c| {
                let f = c.function.compile("t").unwrap();
                f.value(q0[model.coordinate_id(&c.coordinate).unwrap().index()])
            }),
        };
        for k in 0..3 {
            rp.add(loc[k], t.number(r, 4 + k).unwrap(), || format!("{} {}", row[0], row[1]));
        }
    }
    rp.check();

    // Kinematics of the scaled model at random poses.
    check_bodies(&model, "golden_scaled_poses.csv", "golden_scaled_bodies_pose.csv");
    check_kinematics(&model, "golden_scaled_poses.csv", None, "golden_scaled_kinematics.csv", 5e-13); // measured 2.1e-14 m
}

#[test]
fn scaling_without_preserved_mass_distribution_matches_opensim() {
    let spec = sinew::gait2392().scaled(&scale_set("golden_scaled_nopreserve_mass.csv")).unwrap();
    check_scaled_bodies(&spec, "golden_scaled_nopreserve_bodies.csv");
}
