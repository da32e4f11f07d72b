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
            "  {:<18} joint {:<13} range [{:.4}, {:.4}] {unit}  default {:.4} {unit}{}",
            c.name,
            model.joints()[c.joint.index()].name,
            c.range[0] * f,
            c.range[1] * f,
            c.default_value * f,
            if c.locked { "  locked" } else { "" }
        );
    }
    for k in model.couplers() {
        let _ = writeln!(
            s,
            "  coupler {}: {} = {} · {} + {}",
            k.name,
            model.coordinates()[k.dependent.index()].name,
            k.slope,
            model.coordinates()[k.independent.index()].name,
            k.intercept
        );
    }
    let _ = writeln!(s, "muscles: {}", model.nmuscles());
    let names: Vec<&str> = model.muscles().iter().map(|m| m.name.as_str()).collect();
    for chunk in names.chunks(8) {
        let _ = writeln!(s, "  {}", chunk.join(" "));
    }
    if !model.actuators().is_empty() {
        let _ = writeln!(s, "actuators: {}", model.actuators().len());
        for a in model.actuators() {
            let c = &model.coordinates()[a.coordinate.index()];
            let unit = if c.motion_type == MotionType::Rotational { "N·m" } else { "N" };
            let _ = writeln!(
                s,
                "  {:<18} on {:<18} optimal force {} {unit}, control [{}, {}]",
                a.name, c.name, a.optimal_force, a.control[0], a.control[1]
            );
        }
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

/// Inverse dynamics of prescribed states: reads `state_id,coordinate,q,qdot,qddot` (SI;
/// coordinates left out take their default value and zero speed and acceleration) and
/// optional forces `state_id,body,Fx,Fy,Fz,px,py,pz,Tx,Ty,Tz` (ground frame, several rows per
/// state allowed); returns CSV `state_id,coordinate,tau` in the model's coordinate order.
///
/// # Errors
/// [`ImportError::Table`] naming file and line for unknown coordinates or bodies, bad numbers,
/// or forces for a state that has no state rows.
pub fn id_states_csv(
    model: &Model,
    states: &std::path::Path,
    forces: Option<&std::path::Path>,
    gravity: &nalgebra::Vector3<f64>,
) -> Result<String, ImportError> {
    use sinew_dynamics::{Data, Environment, PointLoad, rnea};
    let t = sinew_io::table::read_csv(states)?;
    let [sid, coord, qc, vc, ac] = [
        t.require_column("state_id")?,
        t.require_column("coordinate")?,
        t.require_column("q")?,
        t.require_column("qdot")?,
        t.require_column("qddot")?,
    ];
    let mut order: Vec<String> = Vec::new();
    type StateRow = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<PointLoad>);
    let mut st: std::collections::HashMap<String, StateRow> = std::collections::HashMap::new();
    for (r, row) in t.rows.iter().enumerate() {
        let c = model.coordinate_id(&row[coord]).ok_or_else(|| ImportError::Table {
            path: t.path.clone(),
            line: t.lines[r],
            message: format!("unknown coordinate `{}` (model `{}`)", row[coord], model.name()),
        })?;
        let e = st.entry(row[sid].clone()).or_insert_with(|| {
            order.push(row[sid].clone());
            (model.default_q().iter().copied().collect(), vec![0.0; model.nv()], vec![0.0; model.nv()], Vec::new())
        });
        e.0[c.index()] = t.number(r, qc)?;
        e.1[c.index()] = t.number(r, vc)?;
        e.2[c.index()] = t.number(r, ac)?;
    }
    if let Some(fpath) = forces {
        let f = sinew_io::table::read_csv(fpath)?;
        let cols: Vec<usize> = ["state_id", "body", "Fx", "Fy", "Fz", "px", "py", "pz", "Tx", "Ty", "Tz"]
            .iter()
            .map(|c| f.require_column(c))
            .collect::<Result<_, _>>()?;
        for (r, row) in f.rows.iter().enumerate() {
            let err = |message: String| ImportError::Table { path: f.path.clone(), line: f.lines[r], message };
            let body = model.body_id(&row[cols[1]]).ok_or_else(|| err(format!("unknown body `{}`", row[cols[1]])))?;
            let n = |k: usize| f.number(r, cols[k]);
            let load = PointLoad {
                body,
                force: nalgebra::Vector3::new(n(2)?, n(3)?, n(4)?),
                point: nalgebra::Vector3::new(n(5)?, n(6)?, n(7)?),
                torque: nalgebra::Vector3::new(n(8)?, n(9)?, n(10)?),
            };
            st.get_mut(&row[cols[0]])
                .ok_or_else(|| err(format!("state `{}` has no rows in the states file", row[cols[0]])))?
                .3
                .push(load);
        }
    }
    let mut data = Data::new(model);
    let mut out = String::from("state_id,coordinate,tau\n");
    for id in &order {
        let (q, v, a, loads) = &st[id];
        let tau = rnea(model, &mut data, q, v, a, &Environment { gravity: *gravity, loads, bands: &[] });
        for (c, coord) in model.coordinates().iter().enumerate() {
            let _ = writeln!(out, "{id},{},{}", coord.name, tau[c]);
        }
    }
    Ok(out)
}

/// Per-frame balance as CSV: `time,com_x,com_y,com_z,zmp_x,zmp_z,normal_force,supported,
/// distance,tau_plus_x,tau_plus_y,tau_plus_z,touching` (metres, newtons, N·m; `zmp_*` empty
/// when the ground would have to pull; `touching` lists contact point names separated by `;`).
#[must_use]
pub fn balance_csv(model: &Model, frames: &[crate::states::FrameBalance]) -> String {
    let mut s = String::from(
        "time,com_x,com_y,com_z,zmp_x,zmp_z,normal_force,supported,distance,tau_plus_x,tau_plus_y,tau_plus_z,touching\n",
    );
    for f in frames {
        let (zx, zz) = f.balance.zmp.map_or((String::new(), String::new()), |p| (p.x.to_string(), p.z.to_string()));
        let touching: Vec<&str> = model
            .contact_points()
            .iter()
            .zip(&f.contacts)
            .filter(|(_, c)| c.touching)
            .map(|(p, _)| p.name.as_str())
            .collect();
        let tp = f.balance.tau_plus;
        let _ = writeln!(
            s,
            "{},{},{},{},{zx},{zz},{},{},{},{},{},{},{}",
            f.time,
            f.com.x,
            f.com.y,
            f.com.z,
            f.normal_force,
            u8::from(f.balance.supported),
            if f.balance.distance.is_finite() { f.balance.distance.to_string() } else { String::new() },
            tp.x,
            tp.y,
            tp.z,
            touching.join(";")
        );
    }
    s
}

/// The storages `sinew so` writes.
#[derive(Debug, Clone)]
pub struct SoStorages {
    /// Muscle forces \[N\], then actuator generalized forces \[N·m or N\].
    pub forces: sinew_io::Storage,
    /// Muscle activations, then actuator controls (`τ / optimal force`).
    pub activations: sinew_io::Storage,
    /// Residuals per coordinate (named like the coordinates) \[N·m or N\].
    pub residuals: sinew_io::Storage,
    /// Chosen ground reactions in OpenSim's GRF layout (right `ground_*`, left `1_ground_*`).
    pub grf: sinew_io::Storage,
}

/// Builds the output storages of a static-optimization run.
#[must_use]
pub fn so_storages(model: &Model, run: &crate::static_opt::SoRun) -> SoStorages {
    // Muscles, then actuators (their generalized force \[N·m or N\] and control `u = τ/F0`), as
    // OpenSim's Static Optimization writes them.
    let mut names: Vec<String> = model.muscles().iter().map(|m| m.name.clone()).collect();
    names.extend(model.actuators().iter().map(|a| a.name.clone()));
    let column = |m: usize, activation: bool| -> Vec<f64> {
        run.frames
            .iter()
            .map(|f| match m.checked_sub(model.nmuscles()) {
                None if activation => f.activations[m],
                None => f.forces[m],
                Some(a) if activation => f.actuators[a] / model.actuators()[a].optimal_force,
                Some(a) => f.actuators[a],
            })
            .collect()
    };
    let n = names.len();
    let forces = sinew_io::Storage::new(
        "Static Optimization forces",
        names.clone(),
        run.time.clone(),
        (0..n).map(|m| column(m, false)).collect(),
        false,
    );
    let activations = sinew_io::Storage::new(
        "Static Optimization activations",
        names,
        run.time.clone(),
        (0..n).map(|m| column(m, true)).collect(),
        false,
    );
    let coords: Vec<String> = model.coordinates().iter().map(|c| c.name.clone()).collect();
    let residuals = sinew_io::Storage::new(
        "Static Optimization residuals",
        coords,
        run.time.clone(),
        (0..model.nv()).map(|c| run.frames.iter().map(|f| f.residuals[c]).collect()).collect(),
        false,
    );
    let mut labels = Vec::new();
    let mut columns: Vec<Vec<f64>> = Vec::new();
    for (foot, prefix) in [(0, ""), (1, "1_")] {
        for (kind, pick) in [("force_v", 0), ("force_p", 1)] {
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                labels.push(format!("{prefix}ground_{kind}{axis}"));
                columns.push(
                    run.frames
                        .iter()
                        .map(|f| if pick == 0 { f.feet[foot].force[k] } else { f.feet[foot].cop[k] })
                        .collect(),
                );
            }
        }
    }
    for (foot, prefix) in [(0, ""), (1, "1_")] {
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            labels.push(format!("{prefix}ground_torque_{axis}"));
            columns.push(run.frames.iter().map(|f| f.feet[foot].torque[k]).collect());
        }
    }
    let grf = sinew_io::Storage::new("Sinew ground reactions", labels, run.time.clone(), columns, false);
    SoStorages { forces, activations, residuals, grf }
}

/// Summary of a static-optimization run: frames, time, RMS and max residual per coordinate.
#[must_use]
pub fn so_summary(model: &Model, run: &crate::static_opt::SoRun) -> String {
    let mut s = String::new();
    let n = run.frames.len().max(1);
    let optimal = run.frames.iter().filter(|f| f.optimal).count();
    let iters: usize = run.frames.iter().map(|f| f.iterations).sum();
    let _ = writeln!(
        s,
        "frames: {} ({optimal} optimal), QP iterations {iters}, time {:.2} ms ({:.1} µs per frame)",
        run.frames.len(),
        run.seconds * 1e3,
        run.seconds * 1e6 / n as f64
    );
    let _ = writeln!(s, "{:<20} {:>12} {:>12}", "residual", "RMS", "max |.|");
    for (c, coord) in model.coordinates().iter().enumerate() {
        let rms = (run.frames.iter().map(|f| f.residuals[c] * f.residuals[c]).sum::<f64>() / n as f64).sqrt();
        let max = run.frames.iter().map(|f| f.residuals[c].abs()).fold(0.0, f64::max);
        let unit = if coord.motion_type == MotionType::Rotational { "N·m" } else { "N" };
        let _ = writeln!(s, "{:<20} {rms:>12.4} {max:>12.4} {unit}", coord.name);
    }
    s
}
