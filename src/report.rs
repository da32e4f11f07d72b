//! Text and CSV outputs of the `sinew` program (kept here so they are testable).

use std::fmt::Write as _;

use sinew_io::ImportError;
use sinew_io::table::Table;
use sinew_model::spec::MotionType;
use sinew_model::{Data, Model, MuscleId, muscle_kinematics};

/// A human-readable summary of a model: bodies, coordinates, muscles, groups, mass.
#[must_use]
pub fn model_info(model: &Model) -> String {
    let mut s = String::new();
    let spec = model.spec();
    let _ = writeln!(s, "model: {}", spec.name);
    let _ = writeln!(s, "mass: {:.3} kg", model.total_mass());
    let g = model.gravity;
    let _ = writeln!(s, "gravity: {} {} {} m/s^2", g.x, g.y, g.z);
    let _ = writeln!(s, "bodies: {}", model.nbodies() - 1);
    for b in &model.bodies()[1..] {
        let _ = writeln!(s, "  {:<10} {:>8.4} kg  parent {}", b.name, b.mass, model.bodies()[b.parent.index()].name);
    }
    let _ = writeln!(s, "coordinates: {}", model.nq());
    for c in model.coordinates() {
        let (unit, f) = match c.motion_type {
            MotionType::Rotational => ("deg", 180.0 / std::f64::consts::PI),
            MotionType::Translational => ("m", 1.0),
        };
        let _ = writeln!(
            s,
            "  {:<18} joint {:<13} range [{:.4}, {:.4}] {unit}  default {:.4} {unit}",
            c.name,
            model.joints()[c.joint.index()].name,
            c.range[0] * f,
            c.range[1] * f,
            c.default_value * f
        );
    }
    let _ = writeln!(s, "muscles: {}", model.nmuscles());
    let names: Vec<&str> = model.muscles().iter().map(|m| m.name.as_str()).collect();
    for chunk in names.chunks(8) {
        let _ = writeln!(s, "  {}", chunk.join(" "));
    }
    let _ = writeln!(s, "groups: {}", model.groups().len());
    for grp in model.groups() {
        let _ = writeln!(s, "  {:<18} {} muscles", grp.name, grp.muscles.len());
    }
    let _ = writeln!(s, "contact points: {}", model.contact_points().len());
    if !spec.credits.is_empty() {
        let _ = writeln!(s, "credits: {}", spec.credits);
    }
    s
}

/// Reads poses (`pose_id,<coordinate>...`, SI) into `(pose_id, q)` pairs; coordinates left
/// out take their defaults.
///
/// # Errors
/// [`ImportError::Table`] for a missing `pose_id` column, an unknown coordinate or a bad number.
pub fn read_poses(model: &Model, table: &Table) -> Result<Vec<(String, Vec<f64>)>, ImportError> {
    let id_col = table.require_column("pose_id")?;
    let mut cols = Vec::new();
    for (k, h) in table.header.iter().enumerate() {
        if k == id_col {
            continue;
        }
        let c = model.coordinate_id(h).ok_or_else(|| ImportError::Table {
            path: table.path.clone(),
            line: 1,
            message: format!("unknown coordinate `{h}` in the header (model `{}`)", model.name()),
        })?;
        cols.push((k, c));
    }
    let q0 = model.default_q();
    let mut poses = Vec::with_capacity(table.rows.len());
    for (r, row) in table.rows.iter().enumerate() {
        let mut q: Vec<f64> = q0.iter().copied().collect();
        for &(k, c) in &cols {
            q[c.index()] = table.number(r, k)?;
        }
        poses.push((row[id_col].clone(), q));
    }
    Ok(poses)
}

/// Muscle lengths and moment arms for each pose: CSV `pose_id,muscle,quantity,coordinate,value`
/// with `mt_length` rows (coordinate empty) and `moment_arm` rows for every coordinate the
/// muscle crosses, in metres. Optionally also the body poses:
/// `pose_id,body,px,py,pz,R00..R22` (origin in ground, body-to-ground rotation, row-major).
#[must_use]
pub fn kinematics_csv(model: &Model, poses: &[(String, Vec<f64>)], with_bodies: bool) -> (String, Option<String>) {
    let mut data = Data::new(model);
    let v = vec![0.0; model.nv()];
    let crossed: Vec<_> = (0..model.nmuscles()).map(|m| model.crossed_coordinates(MuscleId(m))).collect();
    let mut out = String::from("pose_id,muscle,quantity,coordinate,value\n");
    let mut bodies = with_bodies.then(|| String::from("pose_id,body,px,py,pz,R00,R01,R02,R10,R11,R12,R20,R21,R22\n"));
    for (id, q) in poses {
        muscle_kinematics(model, &mut data, q, &v);
        for (m, muscle) in model.muscles().iter().enumerate() {
            let _ = writeln!(out, "{id},{},mt_length,,{}", muscle.name, data.mt_length[m]);
            for c in &crossed[m] {
                let _ = writeln!(
                    out,
                    "{id},{},moment_arm,{},{}",
                    muscle.name,
                    model.coordinates()[c.index()].name,
                    data.moment_arm[(c.index(), m)]
                );
            }
        }
        if let Some(b) = bodies.as_mut() {
            for (k, body) in model.bodies().iter().enumerate().skip(1) {
                let pose = &data.world_from_body[k];
                let p = pose.translation.vector;
                let r = pose.rotation.matrix();
                let _ = write!(b, "{id},{},{},{},{}", body.name, p.x, p.y, p.z);
                for i in 0..3 {
                    for j in 0..3 {
                        let _ = write!(b, ",{}", r[(i, j)]);
                    }
                }
                b.push('\n');
            }
        }
    }
    (out, bodies)
}
