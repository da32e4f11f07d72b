//! A `.osim` with a `WrapTorus` imports and its muscle path wraps as in OpenSim 4.6: length and
//! moment arm at four poses of a one-pin model whose muscle runs through a torus fixed on
//! ground (the torus turned so its axis runs along ground's y, off the pin's plane).

use std::path::Path;

use sinew_io::parse_osim;
use sinew_model::wrap::WrapShape;
use sinew_model::{Data, muscle_kinematics};

/// osim_errors.rs's one-pin model with a `WrapTorus` on ground in the muscle's `PathWrapSet`.
const TORUS_MODEL: &str = r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <Model name="tiny">
    <gravity>0 -9.80665 0</gravity>
    <Ground name="ground">
      <WrapObjectSet name="wrapobjectset">
        <objects>
          <WrapTorus name="ring">
            <xyz_body_rotation>1.5707963267948966 0 0.2</xyz_body_rotation>
            <translation>0.005 0.9 0.003</translation>
            <quadrant>all</quadrant>
            <inner_radius>0.015</inner_radius>
            <outer_radius>0.04</outer_radius>
          </WrapTorus>
        </objects>
      </WrapObjectSet>
    </Ground>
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
            <PathWrapSet>
              <objects>
                <PathWrap name="flexor-ring">
                  <wrap_object>ring</wrap_object>
                  <method>hybrid</method>
                  <range>-1 -1</range>
                </PathWrap>
              </objects>
            </PathWrapSet>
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

/// OpenSim 4.6 (`Model("tiny_torus.osim")`, `GeometryPath.getLength`, `Muscle.computeMomentArm`,
/// the current path's size; printed by `tools/golden/gen_torus_path_golden.py` from the model
/// above): `theta` [rad], length [m], moment arm [m], wrapped.
const OPENSIM: [(f64, f64, f64, bool); 4] = [
    (-0.3, 0.4104186396347902, 0.020814343365633755, false),
    (0.1, 0.39879954349060087, 0.01414195216291967, true),
    (0.5, 0.40704212460365996, -0.05539218599274108, true),
    (0.9, 0.44063475258653045, -0.10745525029607025, true),
];

#[test]
fn a_wrap_torus_imports_and_its_path_wraps_as_in_opensim() {
    let import = parse_osim(TORUS_MODEL, Path::new("tiny_torus.osim")).expect("imports");
    let torus = &import.spec.wrap_objects[0];
    assert_eq!(torus.shape, WrapShape::Torus { inner_radius: 0.015, outer_radius: 0.04 });
    let model = import.spec.compile().expect("compiles");
    let mut data = Data::new(&model);
    let v = vec![0.0; model.nv()];
    let (mut worst_length, mut worst_arm) = (0.0_f64, 0.0_f64);
    for (theta, length, arm, wrapped) in OPENSIM {
        let mut q = model.default_q();
        q[0] = theta;
        muscle_kinematics(&model, &mut data, q.as_slice(), &v);
        let straight = data.wrapped_path[0].len() == 2;
        assert_eq!(!straight, wrapped, "theta {theta}: {:?}", data.wrapped_path[0]);
        worst_length = worst_length.max((data.mt_length[0] - length).abs());
        worst_arm = worst_arm.max((data.moment_arm[(0, 0)] - arm).abs());
    }
    println!("torus path: worst length {worst_length:.2e} m, moment arm {worst_arm:.2e} m");
    assert!(worst_length < 1e-15 && worst_arm < 1e-15, "length {worst_length:e}, moment arm {worst_arm:e}");
}
