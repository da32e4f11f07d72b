#![allow(clippy::result_large_err)]

//! Bad `.osim` input gives typed errors naming file, line and element; nothing panics.

use std::path::Path;

use sinew_io::{ImportError, parse_osim};

/// A minimal valid OpenSim 4 model: one body on a pin, one muscle from ground to the body.
const GOOD: &str = r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <Model name="tiny">
    <gravity>0 -9.80665 0</gravity>
    <BodySet name="bodyset">
      <objects>
        <Body name="link">
          <mass>1.5</mass>
          <mass_center>0 -0.2 0</mass_center>
          <inertia>0.01 0.002 0.01 0 0 0</inertia>
        </Body>
      </objects>
    </BodySet>
    <JointSet name="jointset">
      <objects>
        <CustomJoint name="pin">
          <socket_parent_frame>ground_offset</socket_parent_frame>
          <socket_child_frame>link_offset</socket_child_frame>
          <coordinates>
            <Coordinate name="theta">
              <default_value>0.1</default_value>
              <range>-2 2</range>
            </Coordinate>
          </coordinates>
          <frames>
            <PhysicalOffsetFrame name="ground_offset">
              <socket_parent>/ground</socket_parent>
              <translation>0 1 0</translation>
              <orientation>0 0 0</orientation>
            </PhysicalOffsetFrame>
            <PhysicalOffsetFrame name="link_offset">
              <socket_parent>/bodyset/link</socket_parent>
              <translation>0 0 0</translation>
              <orientation>0 0 0</orientation>
            </PhysicalOffsetFrame>
          </frames>
          <SpatialTransform>
            <TransformAxis name="rotation1"><coordinates>theta</coordinates><axis>0 0 1</axis><LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction></TransformAxis>
            <TransformAxis name="rotation2"><coordinates></coordinates><axis>0 1 0</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
            <TransformAxis name="rotation3"><coordinates></coordinates><axis>1 0 0</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
            <TransformAxis name="translation1"><coordinates>theta</coordinates><axis>1 0 0</axis><SimmSpline name="function"><x>-2 0 2</x><y>0.01 0 0.01</y></SimmSpline></TransformAxis>
            <TransformAxis name="translation2"><coordinates></coordinates><axis>0 1 0</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
            <TransformAxis name="translation3"><coordinates></coordinates><axis>0 0 1</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
          </SpatialTransform>
        </CustomJoint>
      </objects>
    </JointSet>
    <ForceSet name="forceset">
      <objects>
        <Thelen2003Muscle name="flexor">
          <GeometryPath name="geometrypath">
            <PathPointSet>
              <objects>
                <PathPoint name="flexor-P1"><socket_parent_frame>/ground</socket_parent_frame><location>0.05 1.1 0</location></PathPoint>
                <PathPoint name="flexor-P2"><socket_parent_frame>/bodyset/link</socket_parent_frame><location>0.03 -0.3 0</location></PathPoint>
              </objects>
            </PathPointSet>
          </GeometryPath>
          <max_isometric_force>800</max_isometric_force>
          <optimal_fiber_length>0.12</optimal_fiber_length>
          <tendon_slack_length>0.2</tendon_slack_length>
          <pennation_angle_at_optimal>0.1</pennation_angle_at_optimal>
        </Thelen2003Muscle>
      </objects>
    </ForceSet>
  </Model>
</OpenSimDocument>
"#;

fn import(text: &str) -> Result<sinew_io::OsimImport, ImportError> {
    parse_osim(text, Path::new("tiny.osim"))
}

fn line_of(text: &str, needle: &str) -> u32 {
    u32::try_from(text.lines().position(|l| l.contains(needle)).expect("needle") + 1).unwrap()
}

#[test]
fn the_reference_model_imports() {
    let spec = import(GOOD).unwrap().spec;
    let model = spec.compile().unwrap();
    assert_eq!((model.nq(), model.nmuscles(), model.nbodies()), (1, 1, 2));
}

#[test]
fn malformed_xml_names_the_file_and_position() {
    let bad = GOOD.replace("</Body>", "</Bodyy>");
    let e = import(&bad).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, ImportError::Xml { .. }), "{msg}");
    assert!(msg.contains("tiny.osim") && msg.contains(&line_of(&bad, "</Bodyy>").to_string()), "{msg}");
}

#[test]
fn a_missing_body_is_an_unknown_reference_with_its_line() {
    let bad =
        GOOD.replace("<socket_parent>/bodyset/link</socket_parent>", "<socket_parent>/bodyset/shank</socket_parent>");
    match import(&bad).unwrap_err() {
        ImportError::UnknownReference { line, target, element, .. } => {
            assert_eq!(line, line_of(&bad, "/bodyset/shank"));
            assert_eq!(target, "/bodyset/shank");
            assert_eq!(element, "PhysicalOffsetFrame");
        }
        e => panic!("{e}"),
    }
    let bad = GOOD.replace(
        "<PathPoint name=\"flexor-P2\"><socket_parent_frame>/bodyset/link",
        "<PathPoint name=\"flexor-P2\"><socket_parent_frame>/bodyset/thigh",
    );
    let e = import(&bad).unwrap_err();
    assert!(e.to_string().contains("flexor-P2") && e.to_string().contains("thigh"), "{e}");
}

#[test]
fn an_unknown_function_type_is_unsupported_with_element_and_line() {
    let bad = GOOD.replace(
        "<SimmSpline name=\"function\"><x>-2 0 2</x><y>0.01 0 0.01</y></SimmSpline>",
        "<PiecewiseQuintic name=\"function\"><x>-2 0 2</x><y>0.01 0 0.01</y></PiecewiseQuintic>",
    );
    match import(&bad).unwrap_err() {
        ImportError::Unsupported { element, line, hint, .. } => {
            assert_eq!(element, "PiecewiseQuintic");
            assert_eq!(line, line_of(&bad, "PiecewiseQuintic"));
            assert!(hint.contains("SimmSpline"), "{hint}");
        }
        e => panic!("{e}"),
    }
}

#[test]
fn nan_and_bad_numbers_name_the_field() {
    for (from, to, field) in [
        ("<max_isometric_force>800<", "<max_isometric_force>NaN<", "max_isometric_force"),
        ("<mass>1.5</mass>", "<mass>inf</mass>", "mass"),
        ("<mass_center>0 -0.2 0</mass_center>", "<mass_center>0 -0.2</mass_center>", "mass_center"),
        ("<range>-2 2</range>", "<range>-2 two</range>", "range"),
    ] {
        let bad = GOOD.replace(from, to);
        match import(&bad).unwrap_err() {
            ImportError::InvalidValue { field: f, line, path, .. } => {
                assert_eq!(f, field);
                assert_eq!(line, line_of(&bad, to));
                assert_eq!(path, Path::new("tiny.osim"));
            }
            e => panic!("{field}: {e}"),
        }
    }
}

#[test]
fn physics_changing_elements_are_refused_not_skipped() {
    let bad = GOOD
        .replace("<Thelen2003Muscle name=\"flexor\">", "<RigidTendonMuscle name=\"flexor\">")
        .replace("</Thelen2003Muscle>", "</RigidTendonMuscle>");
    assert!(
        matches!(import(&bad).unwrap_err(), ImportError::Unsupported { element, .. } if element == "RigidTendonMuscle")
    );
    let bad = GOOD
        .replace("<CustomJoint name=\"pin\">", "<PlanarJoint name=\"pin\">")
        .replace("</CustomJoint>", "</PlanarJoint>");
    assert!(matches!(import(&bad).unwrap_err(), ImportError::Unsupported { element, .. } if element == "PlanarJoint"));
    let bad = GOOD.replace(
        "</JointSet>",
        "</JointSet><ConstraintSet><objects><PointConstraint name=\"c\"/></objects></ConstraintSet>",
    );
    assert!(
        matches!(import(&bad).unwrap_err(), ImportError::Unsupported { element, .. } if element == "PointConstraint")
    );
    // A coupler without its coordinates names the missing field.
    let bad = GOOD.replace(
        "</JointSet>",
        "</JointSet><ConstraintSet><objects><CoordinateCouplerConstraint name=\"c\"/></objects></ConstraintSet>",
    );
    let e = import(&bad).unwrap_err();
    assert!(e.to_string().contains("independent_coordinate_names"), "{e}");
    // Older than OpenSim 3.x's layout.
    let bad = GOOD.replace("<OpenSimDocument Version=\"40000\">", "<OpenSimDocument Version=\"20000\">");
    assert!(matches!(import(&bad).unwrap_err(), ImportError::Unsupported { .. }));
    // A pin with a wrong number of coordinates.
    let bad = GOOD
        .replace("<CustomJoint name=\"pin\">", "<UniversalJoint name=\"pin\">")
        .replace("</CustomJoint>", "</UniversalJoint>");
    let e = import(&bad).unwrap_err();
    assert!(e.to_string().contains("has 2 coordinate(s), this one lists 1"), "{e}");
}

/// OpenSim's `PinJoint` (its spatial transform, if any, is not read: a pin turns about the
/// joint frames' z) and `Millard2012EquilibriumMuscle` (parameters and OpenSim's curves; a
/// muscle without curve elements takes OpenSim's default curves).
#[test]
fn pin_joints_and_millard_muscles_are_read() {
    let text = GOOD
        .replace("<CustomJoint name=\"pin\">", "<PinJoint name=\"pin\">")
        .replace("</CustomJoint>", "</PinJoint>")
        .replace("<Thelen2003Muscle name=\"flexor\">", "<Millard2012EquilibriumMuscle name=\"flexor\">")
        .replace("</Thelen2003Muscle>", "</Millard2012EquilibriumMuscle>");
    let import = import(&text).unwrap();
    let j = &import.spec.joints[0];
    assert_eq!(j.axes[2].coordinate.as_deref(), Some("theta"));
    assert_eq!(j.axes[2].axis, [0.0, 0.0, 1.0]);
    assert!(j.axes.iter().enumerate().all(|(i, a)| i == 2 || a.coordinate.is_none()));
    assert_eq!(import.spec.muscles[0].curves, sinew_model::CurveFamily::Millard2012);
    assert_eq!(import.spec.muscles[0].millard, Some(sinew_model::spec::MillardCurveParams::default()));
    assert!(import.notes.iter().any(|n| n.contains("Millard2012EquilibriumMuscle")), "{:?}", import.notes);
}

#[test]
fn negative_parameters_are_model_errors_naming_the_muscle() {
    let bad = GOOD.replace("<optimal_fiber_length>0.12<", "<optimal_fiber_length>-0.12<");
    let e = import(&bad).unwrap_err();
    assert!(matches!(e, ImportError::Model { .. }), "{e}");
    assert!(e.to_string().contains("flexor") && e.to_string().contains("optimal_fiber_length"), "{e}");
}

#[test]
fn the_json_format_round_trips_and_reports_positions() {
    let spec = import(GOOD).unwrap().spec;
    let text = sinew_io::model_to_json(&spec);
    let back = sinew_io::model_from_json(&text, Path::new("tiny.json")).unwrap();
    assert_eq!(back, spec);
    let broken = text.replacen("\"mass\": 1.5", "\"mass\": \"heavy\"", 1);
    match sinew_io::model_from_json(&broken, Path::new("tiny.json")).unwrap_err() {
        ImportError::Json { line, .. } => {
            assert_eq!(line, broken.lines().position(|l| l.contains("heavy")).unwrap() + 1)
        }
        e => panic!("{e}"),
    }
}

/// `CoordinateActuator`s are read with OpenSim's spellings of infinity and defaults; a bad one
/// names its field and line.
#[test]
fn coordinate_actuators_are_read_and_checked() {
    let actuator = |body: &str| {
        GOOD.replace(
            "</Thelen2003Muscle>",
            &format!("</Thelen2003Muscle><CoordinateActuator name=\"motor\"><coordinate>theta</coordinate>{body}</CoordinateActuator>"),
        )
    };
    let text = actuator("<optimal_force>50</optimal_force><min_control>-Inf</min_control><max_control>2</max_control>");
    let spec = import(&text).unwrap().spec;
    assert_eq!(spec.actuators.len(), 1);
    let a = &spec.actuators[0];
    assert_eq!((a.name.as_str(), a.coordinate.as_str(), a.optimal_force), ("motor", "theta", 50.0));
    assert_eq!((a.min_control, a.max_control), (f64::NEG_INFINITY, 2.0));
    let model = spec.compile().unwrap();
    assert_eq!(model.actuators()[0].control, [f64::NEG_INFINITY, 2.0]);
    // OpenSim's defaults: optimal force 1, controls unbounded.
    let a = &import(&actuator("")).unwrap().spec.actuators[0];
    assert_eq!((a.optimal_force, a.min_control, a.max_control), (1.0, f64::NEG_INFINITY, f64::INFINITY));
    for (body, needle) in [
        ("<optimal_force>0</optimal_force>", "<optimal_force>0"),
        ("<min_control>nan</min_control>", "<min_control>nan"),
        ("<min_control>3</min_control><max_control>1</max_control>", "<min_control>3"),
    ] {
        let bad = actuator(body);
        let msg = import(&bad).unwrap_err().to_string();
        assert!(msg.contains("tiny.osim") && msg.contains(&line_of(&bad, needle).to_string()), "{body}: {msg}");
    }
    let bad = actuator("").replace("<coordinate>theta</coordinate>", "<coordinate>phi</coordinate>");
    assert!(matches!(import(&bad).unwrap_err(), ImportError::UnknownReference { target, .. } if target == "phi"));
}
