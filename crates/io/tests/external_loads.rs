//! OpenSim data files of `../shared/data/opensim/subject01_walk1/`: every `.mot`/`.sto` parses,
//! and the ExternalLoads reproduce OpenSim 4.6's `ExternalForce` values
//! (`tests/golden/golden_id_walk_forces.csv`, made by `tools/golden/gen_id_golden.py`).
//!
//! Skipped, with a printed `SKIPPED` line, when the shared data are absent (a failure when `CI`
//! is set: CI must have them). `SINEW_TOL_SCALE` scales the tolerances; `SINEW_TOL_SCALE=0`
//! only prints the residuals.

use std::path::{Path, PathBuf};

use sinew_io::external_loads::Interpolation;
use sinew_io::table::read_csv;
use sinew_io::{ImportError, read_external_loads, read_storage};

#[path = "../../../tests/support/shared_data.rs"]
mod shared_data;

/// A file of `../shared/data/opensim/subject01_walk1/`; absent: skipped locally, a failure in CI.
fn subject01(file: &str, test: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/opensim/subject01_walk1").join(file);
    shared_data::require_shared(p, test)
}

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/golden").join(name)
}

fn tol_scale() -> f64 {
    std::env::var("SINEW_TOL_SCALE").ok().and_then(|s| s.parse().ok()).unwrap_or(1.0)
}

#[test]
fn subject01_motion_files_parse() {
    for (file, rows, cols, in_degrees, first, last) in [
        ("subject01_walk1_ik.mot", 211, 23, true, 0.5, 4.0),
        ("subject01_walk1_grf.mot", 1501, 18, true, 0.0, 2.5),
        ("subject01_walk1_RRA_Kinematics_q.sto", 1500, 23, false, 0.5, 1.999),
        ("reference_results/InverseDynamicsOutput.sto", 73, 23, false, 0.39999934, 1.59999886),
    ] {
        let Some(path) = subject01(file, "subject01_motion_files_parse") else { return };
        let s = read_storage(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((s.nrows(), s.ncolumns(), s.in_degrees()), (rows, cols, in_degrees), "{file}");
        assert_eq!((s.time()[0], s.time()[rows - 1]), (first, last), "{file}");
        println!("{file}: `{}`, {rows} rows, {cols} columns, t = {first} … {last} s", s.name());
    }
    let Some(path) = subject01("subject01_walk1_ik.mot", "subject01_motion_files_parse") else { return };
    let ik = read_storage(&path).unwrap();
    assert_eq!(ik.column("knee_angle_r").unwrap()[0], -19.85408256);
    let si = ik.to_si(&|l: &str| !matches!(l, "pelvis_tx" | "pelvis_ty" | "pelvis_tz"));
    assert_eq!(si.column("knee_angle_r").unwrap()[0], (-19.85408256f64).to_radians());
    assert_eq!(si.column("pelvis_ty").unwrap()[0], 1.03324624);
    let grf = read_storage(&subject01("subject01_walk1_grf.mot", "").unwrap()).unwrap();
    assert_eq!(grf.labels()[0], "ground_force_vx");
    assert_eq!(grf.column("1_ground_torque_z").unwrap()[0], 6.88030347);
}

/// Largest |ours − OpenSim| of one quantity, with where it happened.
#[derive(Default)]
struct MaxErr {
    max: f64,
    at: String,
}

impl MaxErr {
    fn add(&mut self, ours: f64, theirs: f64, at: impl FnOnce() -> String) {
        let e = (ours - theirs).abs();
        if e > self.max || e.is_nan() {
            self.max = if e.is_nan() { f64::INFINITY } else { e };
            self.at = format!("{} (ours {ours}, OpenSim {theirs})", at());
        }
    }
}

/// Max errors [force N, point m, torque N·m] of an interpolation against the golden values.
fn compare(interpolation: Interpolation) -> Option<[MaxErr; 3]> {
    let xml = subject01("subject01_walk1_grf.xml", "subject01_external_loads_match_opensim")?;
    let loads = read_external_loads(&xml).unwrap_or_else(|e| panic!("{e}")).with_interpolation(interpolation);
    let times = read_csv(&golden("golden_id_walk_times.csv")).unwrap();
    let forces = read_csv(&golden("golden_id_walk_forces.csv")).unwrap();
    let id = forces.require_column("state_id").unwrap();
    let body = forces.require_column("body").unwrap();
    let cols: Vec<usize> = ["Fx", "Fy", "Fz", "px", "py", "pz", "Tx", "Ty", "Tz"]
        .iter()
        .map(|c| forces.require_column(c).unwrap())
        .collect();
    let mut errs: [MaxErr; 3] = Default::default();
    let mut out = Vec::new();
    let mut rows = 0;
    for r in 0..times.rows.len() {
        let sid = &times.rows[r][0];
        let t = times.number(r, 1).unwrap();
        loads.loads_at_into(t, &mut out).unwrap();
        for g in (0..forces.rows.len()).filter(|&g| &forces.rows[g][id] == sid) {
            let name = &forces.rows[g][body];
            let load = out.iter().find(|l| &l.body == name).unwrap_or_else(|| panic!("no load on {name}"));
            let ours = [load.force, load.point, load.torque];
            for (k, &c) in cols.iter().enumerate() {
                let theirs = forces.number(g, c).unwrap();
                errs[k / 3].add(ours[k / 3][k % 3], theirs, || format!("t = {t} s, {name}, {}", forces.header[c]));
            }
            rows += 1;
        }
    }
    assert_eq!(rows, 146, "2 loads at each of the 73 times");
    Some(errs)
}

/// Tolerances: OpenSim's `ExternalForce` splines the 600 Hz data with a `GCVSpline` of degree
/// 3 and zero error variance, i.e. the natural cubic interpolating spline (GCVSPL adds a
/// relative smoothing of 1e-15 to keep its system regular). Sinew computes the same spline,
/// so only rounding separates the two: measured 3.4e-13 N (on ~700 N: 5e-16 relative),
/// 3.3e-16 m and 3.6e-15 N·m. The tolerances are ~30× those, a margin for other platforms'
/// libm and summation orders, still 9 orders of magnitude below the 0.011 N by which linear
/// interpolation misses (printed below, not asserted).
#[test]
fn subject01_external_loads_match_opensim() {
    let Some(linear) = compare(Interpolation::Linear) else { return };
    let Some(cubic) = compare(Interpolation::NaturalCubic) else { return };
    for (what, e) in ["force [N]", "point [m]", "torque [N·m]"].iter().zip(&linear) {
        println!("linear interpolation:  max |Δ{what}| = {:.3e} at {}", e.max, e.at);
    }
    let tol = [1e-11, 1e-14, 1e-13];
    let scale = tol_scale();
    for ((what, e), tol) in ["force [N]", "point [m]", "torque [N·m]"].iter().zip(&cubic).zip(tol) {
        println!("natural cubic spline:  max |Δ{what}| = {:.3e} at {} (tolerance {:.0e})", e.max, e.at, tol * scale);
        if scale > 0.0 {
            assert!(e.max <= tol * scale, "{what}: {:.3e} > {:.0e} at {}", e.max, tol * scale, e.at);
        }
    }
}

#[test]
fn subject01_external_loads_reject_times_outside_the_data() {
    let Some(xml) = subject01("subject01_walk1_grf.xml", "subject01_external_loads_reject_times_outside_the_data")
    else {
        return;
    };
    let loads = read_external_loads(&xml).unwrap();
    assert_eq!(loads.time_range(), (0.0, 2.5));
    assert_eq!(loads.forces().len(), 2);
    assert_eq!(loads.forces()[1].applied_to_body, "calcn_l");
    assert!(loads.data_path().ends_with("subject01_walk1_grf.mot"));
    let e = loads.loads_at(2.6).unwrap_err();
    assert!(matches!(e, ImportError::OutOfRange { .. }), "{e}");
    assert!(e.to_string().contains("subject01_walk1_grf.mot"), "{e}");
    assert_eq!(loads.loads_at(2.5).unwrap().len(), 2);
}
