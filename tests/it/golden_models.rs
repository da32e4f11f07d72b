//! Issue 16: the models people use, against OpenSim 4.6 (fixtures from
//! `tools/golden/gen_model_golden.py` and `gen_id_golden.py`, tag per model). Each model is read
//! from `../shared/data/opensim/models/` (not embedded: the test skips on a fresh clone).
//!
//! gait10dof18musc (Seth, CC BY 3.0): a planar 10-dof gait model built from `PinJoint`s and
//! `WeldJoint`s (subtalar and MTP welded) with 18 `Millard2012EquilibriumMuscle`s.

use sinew::model::spec::ModelSpec;

use crate::common::shared;
use crate::golden_id::{add_gravity, check_tau, states};
use crate::golden_model::{check_bodies, check_functions, check_kinematics, check_kinematics_with};

fn gait10dof18musc() -> Option<ModelSpec> {
    let path = shared("opensim/models/gait10dof18musc.osim", "gait10dof18musc golden")?;
    let import = sinew::io::read_osim(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(import.notes.iter().any(|n| n.contains("18 Millard2012EquilibriumMuscle")), "{:?}", import.notes);
    Some(import.spec)
}

#[test]
fn gait10dof18musc_pin_and_weld_joints_load_as_opensim_builds_them() {
    let Some(spec) = gait10dof18musc() else { return };
    let model = spec.compile().unwrap();
    assert_eq!((model.nq(), model.nmuscles(), model.bodies().len()), (10, 18, 13));
    for (joint, dofs) in [("hip_r", 1), ("knee_r", 1), ("ankle_r", 1), ("subtalar_r", 0), ("mtp_r", 0)] {
        let j = spec.joints.iter().find(|j| j.name == joint).unwrap_or_else(|| panic!("no joint {joint}"));
        assert_eq!(j.coordinates.len(), dofs, "{joint}");
    }
    check_functions(&spec, "golden_functions_gait10dof18musc.csv", [1e-15, 3e-15, 2e-14]);
}

#[test]
fn gait10dof18musc_body_transforms_match_opensim() {
    let Some(spec) = gait10dof18musc() else { return };
    check_bodies(&spec.compile().unwrap(), "golden_poses_gait10dof18musc.csv", "golden_bodies_gait10dof18musc.csv");
}

#[test]
fn gait10dof18musc_muscle_geometry_matches_opensim() {
    let Some(spec) = gait10dof18musc() else { return };
    check_kinematics(
        &spec.compile().unwrap(),
        "golden_poses_gait10dof18musc.csv",
        Some("golden_speeds_gait10dof18musc.csv"),
        "golden_kinematics_gait10dof18musc.csv",
        3e-13,
    );
}

#[test]
fn gait10dof18musc_random_states_match_opensim_inverse_dynamics() {
    let Some(spec) = gait10dof18musc() else { return };
    let model = spec.compile().unwrap();
    let mut s = states(&model, "golden_id_states_gait10dof18musc.csv");
    add_gravity(&mut s, "golden_id_gravity_gait10dof18musc.csv");
    check_tau(&model, &s, "golden_id_tau_gait10dof18musc.csv", 1e-11, 5e-13);
}

fn leg6dof9musc() -> Option<ModelSpec> {
    let path = shared("opensim/models/leg6dof9musc.osim", "leg6dof9musc golden")?;
    let import = sinew::io::read_osim(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(import.notes.iter().any(|n| n.contains("knee_angle_pat_r follow")), "{:?}", import.notes);
    Some(import.spec)
}

/// leg6dof9musc (Delp, Reinbolt, Seth; CC BY 3.0): its patella's angle follows the knee's
/// through a `CoordinateCouplerConstraint`. Moment arms about the knee are OpenSim's, which
/// include the dependent coordinate's (none of its nine muscles reaches the patella).
#[test]
fn leg6dof9musc_coupled_patella_loads_and_matches_opensim_kinematics() {
    let Some(spec) = leg6dof9musc() else { return };
    let model = spec.compile().unwrap();
    assert_eq!((model.nq(), model.nmuscles(), model.couplers().len()), (7, 9, 1));
    let k = &model.couplers()[0];
    assert_eq!(model.coordinates()[k.dependent.index()].name, "knee_angle_pat_r");
    assert_eq!((k.slope, k.intercept), (1.0, 0.0));
    // The dependent coordinate gets no actuator of its own: the constraint supplies its force.
    assert!(model.actuators().iter().all(|a| a.coordinate != k.dependent), "{:?}", model.actuators());
    check_functions(&spec, "golden_functions_leg6dof9musc.csv", [1e-15, 3e-15, 2e-14]);
    check_bodies(&model, "golden_poses_leg6dof9musc.csv", "golden_bodies_leg6dof9musc.csv");
    check_kinematics(
        &model,
        "golden_poses_leg6dof9musc.csv",
        Some("golden_speeds_leg6dof9musc.csv"),
        "golden_kinematics_leg6dof9musc.csv",
        3e-13,
    );
}

/// OpenSim's inverse dynamics ignores constraints (the residual of every mobility, the
/// dependent one's included) at states that satisfy the coupler.
#[test]
fn leg6dof9musc_random_states_match_opensim_inverse_dynamics() {
    let Some(spec) = leg6dof9musc() else { return };
    let model = spec.compile().unwrap();
    let mut s = states(&model, "golden_id_states_leg6dof9musc.csv");
    add_gravity(&mut s, "golden_id_gravity_leg6dof9musc.csv");
    check_tau(&model, &s, "golden_id_tau_leg6dof9musc.csv", 1e-11, 5e-13);
}

fn rajagopal(file: &str) -> Option<ModelSpec> {
    let path = shared(&format!("opensim/models/{file}"), "Rajagopal golden")?;
    let import = sinew::io::read_osim(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(import.notes.iter().any(|n| n.contains("wrap object(s)")), "{:?}", import.notes);
    Some(import.spec)
}

/// Rajagopal 2016 (Rajagopal, Dembia, DeMers, Delp, Hicks, Delp 2016): 40 `WrapCylinder`s with
/// quadrants on 42 muscle paths (four with two wraps), couplers for the patellae, 80 Millard
/// muscles, torque-driven arms. Against OpenSim 4.6 at 10 random poses.
#[test]
fn rajagopal2016_wrapping_paths_match_opensim() {
    let Some(spec) = rajagopal("Rajagopal2016.osim") else { return };
    let model = spec.compile().unwrap();
    assert_eq!((model.couplers().len(), model.wrap_objects().len()), (2, 40));
    check_functions(&spec, "golden_functions_rajagopal2016.csv", [1e-15, 3e-15, 2e-14]);
    check_bodies(&model, "golden_poses_rajagopal2016.csv", "golden_bodies_rajagopal2016.csv");
    // Wrapped paths: a near-tangent wrap (5e-7 m of surface) is ill-conditioned; measured
    // 1.1e-13 m (2016's addmagProx_l), moment arms 7.8e-15 m, speeds 3.4e-14 m/s.
    check_kinematics_with(
        &model,
        "golden_poses_rajagopal2016.csv",
        Some("golden_speeds_rajagopal2016.csv"),
        "golden_kinematics_rajagopal2016.csv",
        [1e-12, 1e-12, 1e-12],
    );
}

/// Rajagopal 2016's inverse dynamics at random states that keep the couplers and locks (the
/// locked subtalar, MTP and wrist coordinates at rest at their default values). OpenSim 4.6's
/// velocity-product term for its knees (three rotations and two translations driven by one
/// coordinate through splines) disagrees with its own mass matrix by up to 0.072 N: the
/// fixture is OpenSim's inverse dynamics at zero speed plus the Coriolis and centrifugal forces
/// from central differences of OpenSim's mass matrix (`tools/golden/gen_id_golden.py`), exact
/// to the differences' error (measured 7.1e-8 N, 8.3e-9 relative).
#[test]
fn rajagopal2016_random_states_match_opensim_inverse_dynamics() {
    let Some(spec) = rajagopal("Rajagopal2016.osim") else { return };
    let model = spec.compile().unwrap();
    let mut s = states(&model, "golden_id_states_rajagopal2016.csv");
    add_gravity(&mut s, "golden_id_gravity_rajagopal2016.csv");
    check_tau(&model, &s, "golden_id_tau_rajagopal2016.csv", 1e-6, 1e-7);
}

/// Rajagopal, Lai, Uhlrich 2023: 44 `WrapCylinder`s, polynomial knee functions.
#[test]
fn rajagopal2023_wrapping_paths_match_opensim() {
    let Some(spec) = rajagopal("RajagopalLaiUhlrich2023.osim") else { return };
    let model = spec.compile().unwrap();
    assert_eq!((model.couplers().len(), model.wrap_objects().len()), (2, 44));
    // Its Millard muscles carry their own passive curves into the capacity.
    let gasmed = spec.muscles.iter().find(|m| m.name == "gasmed_r").unwrap();
    let passive = gasmed.millard.expect("Millard curve parameters").passive;
    assert_eq!((passive.strain_at_zero_force, passive.curviness), (0.15063246213625714, Some(0.75)));
    assert_eq!(gasmed.curves, sinew::model::CurveFamily::Millard2012);
    check_functions(&spec, "golden_functions_rajagopal2023.csv", [1e-15, 3e-15, 2e-14]);
    check_bodies(&model, "golden_poses_rajagopal2023.csv", "golden_bodies_rajagopal2023.csv");
    // Wrapped paths: a near-tangent wrap (5e-7 m of surface) is ill-conditioned; measured
    // 1.1e-13 m (2016's addmagProx_l), moment arms 7.8e-15 m, speeds 3.4e-14 m/s.
    check_kinematics_with(
        &model,
        "golden_poses_rajagopal2023.csv",
        Some("golden_speeds_rajagopal2023.csv"),
        "golden_kinematics_rajagopal2023.csv",
        [1e-12, 1e-12, 1e-12],
    );
}

/// arm26 (Holzbaur, Murray, Delp 2005 simplified; CC BY 3.0): two `WrapCylinder`s and two
/// `WrapEllipsoid`s, the triceps long head over three wraps. Against OpenSim 4.6 at 10 random
/// poses: lengths, speeds and moment arms, and inverse dynamics at 10 random states.
#[test]
fn arm26_ellipsoid_and_cylinder_wraps_match_opensim() {
    let Some(path) = shared("opensim/models/arm26.osim", "arm26 golden") else { return };
    let import = sinew::io::read_osim(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(import.notes.iter().any(|n| n.contains("2 ellipsoid(s)")), "{:?}", import.notes);
    let model = import.spec.compile().unwrap();
    assert_eq!((model.nq(), model.nmuscles(), model.wrap_objects().len()), (2, 6, 4));
    check_bodies(&model, "golden_poses_arm26.csv", "golden_bodies_arm26.csv");
    check_kinematics_with(
        &model,
        "golden_poses_arm26.csv",
        Some("golden_speeds_arm26.csv"),
        "golden_kinematics_arm26.csv",
        [1e-12, 1e-12, 1e-12],
    );
    let mut s = states(&model, "golden_id_states_arm26.csv");
    add_gravity(&mut s, "golden_id_gravity_arm26.csv");
    check_tau(&model, &s, "golden_id_tau_arm26.csv", 1e-11, 5e-13);
}

/// A coupler whose function is not affine, and a constraint of another type, are refused with
/// the file, line and element named (Sinew eliminates a coupled coordinate exactly only when the
/// coupling is affine).
#[test]
fn a_non_linear_coupler_and_other_constraints_are_refused_by_name() {
    let Some(path) = shared("opensim/models/leg6dof9musc.osim", "coupler errors") else { return };
    let text = std::fs::read_to_string(&path).unwrap();
    let (head, tail) = text.split_at(text.find("<ConstraintSet").unwrap());
    let tail = tail
        .replacen("<LinearFunction>", "<SimmSpline><x>0 1 2</x><y>0 1 3</y>", 1)
        .replacen("<coefficients> 1 0</coefficients>", "", 1)
        .replacen("</LinearFunction>", "</SimmSpline>", 1);
    let spline = format!("{head}{tail}");
    assert_ne!(spline, text, "the coupler's function was not found");
    let err = sinew::io::parse_osim(&spline, std::path::Path::new("bad.osim")).unwrap_err().to_string();
    assert!(err.contains("bad.osim") && err.contains("pat_angle_r") && err.contains("non-linear"), "{err}");
    let other = text.replacen("<CoordinateCouplerConstraint ", "<PointOnLineConstraint ", 1).replacen(
        "</CoordinateCouplerConstraint>",
        "</PointOnLineConstraint>",
        1,
    );
    let err = sinew::io::parse_osim(&other, std::path::Path::new("bad.osim")).unwrap_err().to_string();
    assert!(err.contains("PointOnLineConstraint") && err.contains("CoordinateCouplerConstraint"), "{err}");
    let off = text.replacen("<isEnforced>true</isEnforced>", "<isEnforced>false</isEnforced>", 1);
    let import = sinew::io::parse_osim(&off, std::path::Path::new("off.osim")).unwrap();
    assert!(import.spec.couplers.is_empty() && import.notes.iter().any(|n| n.contains("not enforced")));
}

/// OpenSim's fixed-layout joints, each once in a chain with random offset frames
/// (`tools/golden/gen_joints_golden.py` builds the models with OpenSim's API and commits them):
/// body poses at random coordinates. Ball and free joints' coordinates are body-fixed X-Y-Z
/// angles in OpenSim 4.6 as here (their speeds are not: Simbody's are angular velocities).
#[test]
fn every_fixed_layout_joint_places_its_bodies_as_opensim_does() {
    let path = crate::common::golden("joint_zoo.osim");
    let import = sinew::io::read_osim(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(import.notes.iter().any(|n| n.contains("gimbal lock")), "{:?}", import.notes);
    let model = import.spec.compile().unwrap();
    assert_eq!((model.nq(), model.bodies().len()), (16, 8));
    check_bodies(&model, "golden_poses_joint_zoo.csv", "golden_bodies_joint_zoo.csv");
}

/// Gimbal, universal, slider, pin and weld joints in a chain: inverse dynamics at random
/// states (their speeds are the coordinates' rates in Simbody too).
#[test]
fn fixed_layout_joints_match_opensim_inverse_dynamics() {
    let path = crate::common::golden("joint_chain.osim");
    let model = sinew::io::read_osim(&path).unwrap_or_else(|e| panic!("{e}")).spec.compile().unwrap();
    let mut s = states(&model, "golden_id_states_joint_chain.csv");
    add_gravity(&mut s, "golden_id_gravity_joint_chain.csv");
    check_tau(&model, &s, "golden_id_tau_joint_chain.csv", 1e-11, 5e-13);
}

/// A joint type Sinew does not read is refused with its name, line and the list it reads.
#[test]
fn an_unknown_joint_type_is_refused_naming_the_supported_ones() {
    let text = std::fs::read_to_string(crate::common::golden("joint_chain.osim")).unwrap();
    let bad = text.replacen("<SliderJoint ", "<ScapulothoracicJoint ", 1).replacen(
        "</SliderJoint>",
        "</ScapulothoracicJoint>",
        1,
    );
    let err = sinew::io::parse_osim(&bad, std::path::Path::new("bad.osim")).unwrap_err().to_string();
    assert!(err.contains("bad.osim") && err.contains("ScapulothoracicJoint") && err.contains("PinJoint"), "{err}");
}

/// OpenSim 3.x's layout (Version 30000: joints inside bodies, path points naming their body by
/// element): gait2354 as shipped in 2017 imports as the same model as its OpenSim 4 file, body
/// for body and muscle for muscle, at random poses.
#[test]
fn an_opensim_3_file_imports_as_the_same_model_as_its_opensim_4_form() {
    use sinew::model::{Data, forward_kinematics, muscle_kinematics};
    let Some(v3) = shared("opensim/models/gait2354_simbody_v30000_2017.osim", "OpenSim 3.x import") else { return };
    let Some(v4) = shared("opensim/models/gait2354_simbody.osim", "OpenSim 3.x import") else { return };
    let old = sinew::io::read_osim(&v3).unwrap_or_else(|e| panic!("{e}"));
    assert!(old.notes.iter().any(|n| n.contains("OpenSim 3.x")), "{:?}", old.notes);
    let new = sinew::io::read_osim(&v4).unwrap().spec;
    // Muscle parameters and paths, coordinate ranges and defaults as the 4.x file has them.
    assert_eq!(old.spec.muscles, new.muscles);
    assert_eq!(old.spec.bodies, new.bodies);
    let (a, b) = (old.spec.compile().unwrap(), new.compile().unwrap());
    let names = |m: &sinew::model::Model| {
        (
            m.coordinates().iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
            m.bodies().iter().map(|b| b.name.clone()).collect::<Vec<_>>(),
            m.muscles().iter().map(|m| m.name.clone()).collect::<Vec<_>>(),
        )
    };
    assert_eq!(names(&a), names(&b));
    assert_eq!((a.nq(), a.nmuscles()), (23, 54));
    let (mut da, mut db) = (Data::new(&a), Data::new(&b));
    let mut seed = 2354_u64;
    let mut uniform = || {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut worst_pose, mut worst_length, mut worst_arm) = (0.0_f64, 0.0_f64, 0.0_f64);
    for _ in 0..10 {
        let q: Vec<f64> = a.coordinates().iter().map(|c| c.range[0] + (c.range[1] - c.range[0]) * uniform()).collect();
        let v: Vec<f64> = (0..a.nv()).map(|_| 2.0 * uniform() - 1.0).collect();
        forward_kinematics(&a, &mut da, &q);
        forward_kinematics(&b, &mut db, &q);
        for k in 0..a.bodies().len() {
            let (x, y) = (&da.world_from_body[k], &db.world_from_body[k]);
            worst_pose = worst_pose
                .max((x.translation.vector - y.translation.vector).abs().max())
                .max((x.rotation.matrix() - y.rotation.matrix()).abs().max());
        }
        muscle_kinematics(&a, &mut da, &q, &v);
        muscle_kinematics(&b, &mut db, &q, &v);
        for m in 0..a.nmuscles() {
            worst_length = worst_length.max((da.mt_length[m] - db.mt_length[m]).abs());
        }
        worst_arm = worst_arm.max((&da.moment_arm - &db.moment_arm).abs().max());
    }
    println!("3.x against 4.x: poses {worst_pose:.1e}, lengths {worst_length:.1e} m, moment arms {worst_arm:.1e} m");
    assert!(worst_pose < 1e-12 && worst_length < 1e-12 && worst_arm < 1e-12);
}

/// `sinew model info` says what an import approximated (here: a ball joint's angles).
#[test]
fn model_info_prints_the_import_notes() {
    let out =
        crate::common::sinew().args(["model", "info"]).arg(crate::common::golden("joint_zoo.osim")).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (stderr, stdout) = (String::from_utf8_lossy(&out.stderr), String::from_utf8_lossy(&out.stdout));
    assert!(stderr.contains("note: ball and free joints") && stderr.contains("gimbal lock"), "{stderr}");
    assert!(stdout.contains("coordinates: 16"), "{stdout}");
}
