//! Bad motion-level input gives typed errors naming the file, the column or the body.

use std::path::PathBuf;

use sinew::io::{ImportError, Storage};
use sinew::states::{StatesError, inverse_dynamics, motion_states};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sinew-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A standing motion of gait2392 with every coordinate (or all but `skip`), 20 frames at 100 Hz.
fn standing(model: &sinew::model::Model, skip: Option<&str>) -> Storage {
    let labels: Vec<String> =
        model.coordinates().iter().map(|c| c.name.clone()).filter(|n| Some(n.as_str()) != skip).collect();
    let time: Vec<f64> = (0..20).map(|i| f64::from(i) * 0.01).collect();
    let columns = labels
        .iter()
        .map(|l| {
            let c = &model.coordinates()[model.coordinate_id(l).unwrap().index()];
            vec![c.default_value; time.len()]
        })
        .collect();
    Storage::new("standing", labels, time, columns, false)
}

#[test]
fn a_motion_missing_coordinates_names_them_and_the_file() {
    let model = sinew::gait2392().compile().unwrap();
    let motion = standing(&model, Some("knee_angle_r"));
    let path = PathBuf::from("standing.mot");
    match motion_states(&model, &motion, &path, None, None, None).unwrap_err() {
        StatesError::MissingCoordinates { path: p, missing } => {
            assert_eq!(p, path);
            assert_eq!(missing, vec!["knee_angle_r".to_owned()]);
        }
        e => panic!("{e}"),
    }
    assert!(motion_states(&model, &standing(&model, None), &path, Some(-3.0), None, None).is_err());
    assert!(motion_states(&model, &standing(&model, None), &path, None, Some(1.0), Some(0.5)).is_err());
}

#[test]
fn loads_on_unknown_bodies_and_frames_outside_the_load_data_are_errors() {
    let model = sinew::gait2392().compile().unwrap();
    let dir = scratch("loads");
    let data = "grf\nversion=1\nnRows=3\nnColumns=10\ninDegrees=no\nendheader\ntime\tf_vx\tf_vy\tf_vz\tf_px\tf_py\tf_pz\tt_x\tt_y\tt_z\n\
                0\t0\t700\t0\t0.1\t0\t0.1\t0\t0\t0\n0.05\t0\t700\t0\t0.1\t0\t0.1\t0\t0\t0\n0.1\t0\t700\t0\t0.1\t0\t0.1\t0\t0\t0\n";
    std::fs::write(dir.join("grf.mot"), data).unwrap();
    let xml = |body: &str| {
        format!(
            r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <ExternalLoads name="loads">
    <objects>
      <ExternalForce name="right">
        <applied_to_body>{body}</applied_to_body>
        <force_expressed_in_body>ground</force_expressed_in_body>
        <point_expressed_in_body>ground</point_expressed_in_body>
        <force_identifier>f_v</force_identifier>
        <point_identifier>f_p</point_identifier>
        <torque_identifier>t_</torque_identifier>
        <data_source_name>grf</data_source_name>
      </ExternalForce>
    </objects>
    <groups />
    <datafile>grf.mot</datafile>
  </ExternalLoads>
</OpenSimDocument>
"#
        )
    };
    std::fs::write(dir.join("bad_body.xml"), xml("calcaneus_r")).unwrap();
    std::fs::write(dir.join("good.xml"), xml("calcn_r")).unwrap();
    let motion = standing(&model, None);
    let states = motion_states(&model, &motion, &PathBuf::from("standing.mot"), None, None, None).unwrap();

    let bad = sinew::io::read_external_loads(&dir.join("bad_body.xml")).unwrap();
    match inverse_dynamics(&model, &states, Some(&bad), &model.gravity).unwrap_err() {
        StatesError::UnknownLoadBody { body, load, path } => {
            assert_eq!((body.as_str(), load.as_str()), ("calcaneus_r", "right"));
            assert!(path.ends_with("bad_body.xml"));
        }
        e => panic!("{e}"),
    }
    // The motion runs to 0.19 s, the load data stop at 0.1 s.
    let good = sinew::io::read_external_loads(&dir.join("good.xml")).unwrap();
    match inverse_dynamics(&model, &states, Some(&good), &model.gravity).unwrap_err() {
        StatesError::Import(ImportError::OutOfRange { time, last, path, .. }) => {
            println!("out of range: time {time}, last {last} (|last − 0.1| {:.1e})", (last - 0.1).abs());
            // `last` is the file's 0.1, measured bit for bit.
            assert!(time > 0.1 && (last - 0.1).abs() < 1e-15, "{time} {last}");
            assert!(path.ends_with("grf.mot"));
        }
        e => panic!("{e}"),
    }
    let _ = std::fs::remove_dir_all(dir);
}
