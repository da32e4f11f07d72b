//! Kinematics and muscle geometry against OpenSim 4.6 (fixtures from
//! `tools/golden/gen_model_golden.py`): spline functions, body transforms, musculotendon
//! lengths and speeds, moment arms, on the generic gait2392 (the embedded asset) and the
//! scaled subject01 model. The targets are transforms 1e-9, lengths 1e-7 m, moment arms
//! 1e-6 m; the fixtures are fixed numbers, so each comparison is held to ~10–30× its measured
//! residual (docs/validation.md), leaving room for other platforms' libm.

use std::collections::HashMap;

use sinew::model::spec::{ModelSpec, PathPointKind};
use sinew::model::{Data, Model, muscle_kinematics};

use crate::common::{Residual, poses, shared, table};

fn subject01() -> Option<ModelSpec> {
    let path = shared("opensim/subject01_walk1/subject01_simbody.osim", "subject01 golden")?;
    Some(sinew::io::read_osim(&path).unwrap_or_else(|e| panic!("{e}")).spec)
}

/// `tol`: value, first and second derivative.
pub(crate) fn check_functions(spec: &ModelSpec, file: &str, tol: [f64; 3]) {
    let t = table(file);
    let [owner, element, x, value, d1, d2] =
        ["owner", "element", "x", "value", "d1", "d2"].map(|c| t.require_column(c).unwrap());
    let mut compiled = HashMap::new();
    let mut rv = Residual::new(&format!("{file} value"), tol[0]);
    let mut r1 = Residual::new(&format!("{file} d1"), tol[1]);
    let mut r2 = Residual::new(&format!("{file} d2"), tol[2]);
    for (r, row) in t.rows.iter().enumerate() {
        let key = (row[owner].clone(), row[element].clone());
        let f = compiled.entry(key.clone()).or_insert_with(|| {
            let spec_fn = if let Some(j) = spec.joints.iter().find(|j| j.name == key.0) {
                let i = ["rotation1", "rotation2", "rotation3", "translation1", "translation2", "translation3"]
                    .iter()
                    .position(|n| *n == key.1)
                    .expect("axis name");
                j.axes[i].function.clone()
            } else {
                let m = spec.muscles.iter().find(|m| m.name == key.0).unwrap_or_else(|| panic!("no owner {}", key.0));
                let (point, comp) = key.1.rsplit_once('.').unwrap();
                let p = m.path.iter().find(|p| p.name == point).unwrap();
                let PathPointKind::Moving { location } = &p.kind else { panic!("{point} is not moving") };
                location[["x", "y", "z"].iter().position(|c| *c == comp).unwrap()].function.clone()
            };
            spec_fn.compile("golden").unwrap()
        });
        let xv = t.number(r, x).unwrap();
        let (v, dv, ddv) = f.eval(xv);
        let at = || format!("{} {} x={xv}", key.0, key.1);
        rv.add(v, t.number(r, value).unwrap(), at);
        r1.add(dv, t.number(r, d1).unwrap(), at);
        r2.add(ddv, t.number(r, d2).unwrap(), at);
    }
    rv.check();
    r1.check();
    r2.check();
}

pub(crate) fn check_bodies(model: &Model, poses_file: &str, bodies_file: &str) {
    let poses = poses(model, poses_file);
    let t = table(bodies_file);
    let pid = t.require_column("pose_id").unwrap();
    let bcol = t.require_column("body").unwrap();
    let cols: Vec<usize> = ["px", "py", "pz", "R00", "R01", "R02", "R10", "R11", "R12", "R20", "R21", "R22"]
        .iter()
        .map(|c| t.require_column(c).unwrap())
        .collect();
    let mut data = Data::new(model);
    // Measured (generic, subject01, scaled): positions 4.4e-16 m at most, rotations 8.9e-16.
    let mut rp = Residual::new(&format!("{bodies_file} position [m]"), 1e-14);
    let mut rr = Residual::new(&format!("{bodies_file} rotation"), 2e-14);
    for (r, row) in t.rows.iter().enumerate() {
        let q = &poses.iter().find(|(id, _)| *id == row[pid]).expect("pose").1;
        sinew::model::forward_kinematics(model, &mut data, q);
        let b = model.body_id(&row[bcol]).unwrap_or_else(|| panic!("body {}", row[bcol]));
        let pose = &data.world_from_body[b.index()];
        let at = || format!("pose {} body {}", row[pid], row[bcol]);
        for k in 0..3 {
            rp.add(pose.translation.vector[k], t.number(r, cols[k]).unwrap(), at);
        }
        let m = pose.rotation.matrix();
        for i in 0..3 {
            for j in 0..3 {
                rr.add(m[(i, j)], t.number(r, cols[3 + 3 * i + j]).unwrap(), at);
            }
        }
    }
    rp.check();
    rr.check();
}

/// `moment_arm_tol` [m]: the measured residual differs between the models (see the callers).
pub(crate) fn check_kinematics(
    model: &Model,
    poses_file: &str,
    speeds_file: Option<&str>,
    kin_file: &str,
    moment_arm_tol: f64,
) {
    // Measured (generic, subject01, scaled): lengths 6.1e-16 m at most, speeds 3.7e-15 m/s.
    check_kinematics_with(model, poses_file, speeds_file, kin_file, [1e-14, 1e-13, moment_arm_tol]);
}

/// [`check_kinematics`] with tolerances `[length m, speed m/s, moment arm m]`.
pub(crate) fn check_kinematics_with(
    model: &Model,
    poses_file: &str,
    speeds_file: Option<&str>,
    kin_file: &str,
    [length_tol, speed_tol, moment_arm_tol]: [f64; 3],
) {
    let poses = poses(model, poses_file);
    let speeds = speeds_file.map(|f| {
        // Speeds share the poses' layout; missing columns are zero.
        let t = table(f);
        let id = t.require_column("pose_id").unwrap();
        t.rows
            .iter()
            .enumerate()
            .map(|(r, row)| {
                let mut v = vec![0.0; model.nv()];
                for (k, h) in t.header.iter().enumerate() {
                    if k != id {
                        v[model.coordinate_id(h).unwrap().index()] = t.number(r, k).unwrap();
                    }
                }
                (row[id].clone(), v)
            })
            .collect::<Vec<_>>()
    });
    let t = table(kin_file);
    let [pid, mcol, qcol, ccol, vcol] =
        ["pose_id", "muscle", "quantity", "coordinate", "value"].map(|c| t.require_column(c).unwrap());
    let mut data = Data::new(model);
    let mut rl = Residual::new(&format!("{kin_file} mt_length [m]"), length_tol);
    let mut rs = Residual::new(&format!("{kin_file} mt_speed [m/s]"), speed_tol);
    let mut rm = Residual::new(&format!("{kin_file} moment_arm [m]"), moment_arm_tol);
    let mut current = String::new();
    let mut crossed_rows = 0;
    // OpenSim's moment arm about a coupled coordinate's independent one includes the dependent
    // one's (its MomentArmSolver projects the unit speed onto the constraint): the column folded.
    let mut arms = vec![vec![0.0; model.nv()]; model.nmuscles()];
    for (r, row) in t.rows.iter().enumerate() {
        if row[pid] != current {
            current = row[pid].clone();
            let q = &poses.iter().find(|(id, _)| *id == current).expect("pose").1;
            let zero = vec![0.0; model.nv()];
            let v = speeds.as_ref().map_or(&zero, |s| &s.iter().find(|(id, _)| *id == current).expect("speed").1);
            muscle_kinematics(model, &mut data, q, v);
            for (m, arm) in arms.iter_mut().enumerate() {
                arm.copy_from_slice(data.moment_arm.column(m).as_slice());
                model.fold_couplers(arm);
            }
        }
        let m = model.muscle_id(&row[mcol]).unwrap_or_else(|| panic!("muscle {}", row[mcol]));
        let theirs = t.number(r, vcol).unwrap();
        let at = || format!("pose {} {} {} {}", row[pid], row[mcol], row[qcol], row[ccol]);
        match row[qcol].as_str() {
            "mt_length" => rl.add(data.mt_length[m.index()], theirs, at),
            "mt_speed" => rs.add(data.mt_speed[m.index()], theirs, at),
            "moment_arm" => {
                let c = model.coordinate_id(&row[ccol]).unwrap();
                assert!(folded_crossed(model, m).contains(&c), "{} does not cross {}", row[mcol], row[ccol]);
                crossed_rows += 1;
                rm.add(arms[m.index()][c.index()], theirs, at);
            }
            other => panic!("unknown quantity {other}"),
        }
    }
    rl.check();
    if speeds.is_some() {
        rs.check();
    }
    rm.check();
    // Every crossed pair OpenSim lists is one we list, and the count agrees.
    let ours: usize = (0..model.nmuscles()).map(|m| folded_crossed(model, sinew::model::MuscleId(m)).len()).sum();
    assert_eq!(ours * poses.len(), crossed_rows, "crossed (muscle, coordinate) pairs differ from OpenSim's");
}

/// The coordinates a muscle crosses, a coupled one replaced by its independent one.
fn folded_crossed(model: &Model, m: sinew::model::MuscleId) -> Vec<sinew::model::CoordinateId> {
    let mut out: Vec<_> = model
        .crossed_coordinates(m)
        .into_iter()
        .map(|c| model.coupler_of(c.index()).map_or(c, |k| k.independent))
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

#[test]
fn generic_gait2392_functions_match_opensim() {
    // Measured 5.6e-17, 1.4e-16, 8.9e-16.
    check_functions(&sinew::gait2392(), "golden_functions_generic.csv", [1e-15, 3e-15, 2e-14]);
}

#[test]
fn generic_gait2392_body_transforms_match_opensim() {
    let model = sinew::gait2392().compile().unwrap();
    check_bodies(&model, "golden_poses_generic.csv", "golden_bodies_generic.csv");
}

#[test]
fn generic_gait2392_muscle_geometry_matches_opensim() {
    let model = sinew::gait2392().compile().unwrap();
    check_kinematics(
        &model,
        "golden_poses_generic.csv",
        Some("golden_speeds_generic.csv"),
        "golden_kinematics_generic.csv",
        2e-14, // measured 8.0e-16 m
    );
}

#[test]
fn subject01_functions_match_opensim() {
    let Some(spec) = subject01() else { return };
    // Measured 9.4e-16, 3.5e-14, 2.2e-10 (the second derivative next to a knot of vas_lat_r's
    // path spline; its 1e-8 is ~45× that).
    check_functions(&spec, "golden_functions_subject01.csv", [2e-14, 1e-12, 1e-8]);
}

#[test]
fn subject01_body_transforms_match_opensim() {
    let Some(spec) = subject01() else { return };
    check_bodies(&spec.compile().unwrap(), "golden_poses_subject01.csv", "golden_bodies_subject01.csv");
}

#[test]
fn subject01_muscle_geometry_matches_opensim() {
    let Some(spec) = subject01() else { return };
    check_kinematics(
        &spec.compile().unwrap(),
        "golden_poses_subject01.csv",
        Some("golden_speeds_subject01.csv"),
        "golden_kinematics_subject01.csv",
        3e-13, // measured 1.4e-14 m
    );
}

#[test]
fn embedded_gait2392_is_the_importers_output() {
    let Some(path) = shared("opensim/models/gait2392_thelen2003muscle.osim", "embedded asset check") else { return };
    let mut imported = sinew::io::read_osim(&path).unwrap().spec;
    let embedded = sinew::gait2392();
    // The provenance text is the only intended difference.
    imported.source.clone_from(&embedded.source);
    assert_eq!(embedded.contact_points.len(), 8, "the importer adds the foot contact points");
    assert!(
        imported == embedded,
        "assets/models/gait2392.json is stale: regenerate it with `sinew model convert` (see assets/models/CREDITS.md)"
    );
}
