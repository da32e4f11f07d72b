//! Small models built in code, for tests, examples and benchmarks.

use crate::function::FunctionSpec;
use crate::spec::{
    BodySpec, CoordinateSpec, GROUND, JointSpec, ModelSpec, MotionType, MovingComponent, MuscleGroupSpec, MuscleSpec,
    OffsetFrameSpec, PathPointKind, PathPointSpec, ThelenParams, TransformAxisSpec,
};

fn frame(body: &str, t: [f64; 3]) -> OffsetFrameSpec {
    OffsetFrameSpec { body: body.to_owned(), translation: t, orientation: [0.0; 3] }
}

fn fixed_axis(axis: [f64; 3]) -> TransformAxisSpec {
    TransformAxisSpec { axis, coordinate: None, function: FunctionSpec::Constant { value: 0.0 } }
}

fn driven(axis: [f64; 3], coord: &str, function: FunctionSpec) -> TransformAxisSpec {
    TransformAxisSpec { axis, coordinate: Some(coord.to_owned()), function }
}

fn identity() -> FunctionSpec {
    FunctionSpec::Linear { slope: 1.0, intercept: 0.0 }
}

fn pin_joint(name: &str, coord: &str, parent: OffsetFrameSpec, child: OffsetFrameSpec) -> JointSpec {
    JointSpec {
        name: name.to_owned(),
        parent,
        child,
        coordinates: vec![CoordinateSpec {
            name: coord.to_owned(),
            motion_type: MotionType::Rotational,
            range: [-2.5, 2.5],
            default_value: 0.3,
            default_speed: 0.0,
            clamped: false,
            locked: false,
        }],
        axes: [
            driven([0.0, 0.0, 1.0], coord, identity()),
            fixed_axis([1.0, 0.0, 0.0]),
            fixed_axis([0.0, 1.0, 0.0]),
            fixed_axis([1.0, 0.0, 0.0]),
            fixed_axis([0.0, 1.0, 0.0]),
            fixed_axis([0.0, 0.0, 1.0]),
        ],
    }
}

fn body(name: &str, mass: f64, com: [f64; 3]) -> BodySpec {
    BodySpec { name: name.to_owned(), mass, mass_center: com, inertia: [0.01, 0.002, 0.01, 0.0, 0.0, 0.0] }
}

fn muscle(name: &str, path: Vec<PathPointSpec>) -> MuscleSpec {
    MuscleSpec {
        name: name.to_owned(),
        max_isometric_force: 500.0,
        optimal_fiber_length: 0.1,
        tendon_slack_length: 0.15,
        pennation_angle_at_optimal: 0.1,
        max_contraction_velocity: 10.0,
        thelen: ThelenParams::default(),
        activation_time_constant: 0.01,
        deactivation_time_constant: 0.04,
        curves: crate::CurveFamily::Thelen2003,
        path,
        wraps: vec![],
        millard: None,
    }
}

fn fixed(name: &str, body: &str, loc: [f64; 3]) -> PathPointSpec {
    PathPointSpec { name: name.to_owned(), body: body.to_owned(), kind: PathPointKind::Fixed { location: loc } }
}

/// A single pendulum: one 1 kg body on a pin about ground's z axis, no muscles.
#[must_use]
pub fn pendulum() -> ModelSpec {
    ModelSpec {
        name: "pendulum".to_owned(),
        credits: String::new(),
        source: "sinew_model::testing::pendulum".to_owned(),
        gravity: [0.0, -9.80665, 0.0],
        bodies: vec![body("link", 1.0, [0.0, -0.5, 0.0])],
        joints: vec![pin_joint("pin", "theta", frame(GROUND, [0.0; 3]), frame("link", [0.0; 3]))],
        muscles: vec![],
        groups: vec![],
        contact_points: vec![],
        actuators: vec![],
        couplers: vec![],
        wrap_objects: vec![],
        wrap_tangents: crate::spec::WrapTangents::OpenSim,
    }
}

/// A planar two-link arm (shoulder and elbow pins about z) with a one-joint elbow flexor
/// (`biceps`, whose insertion is a moving point driven by the elbow angle), a two-joint
/// muscle (`biarticular`) and a conditional path point on the latter.
#[must_use]
pub fn two_link_arm() -> ModelSpec {
    let moving = PathPointSpec {
        name: "biceps-P2".to_owned(),
        body: "forearm".to_owned(),
        kind: PathPointKind::Moving {
            location: [
                MovingComponent {
                    coordinate: "elbow".to_owned(),
                    function: FunctionSpec::SimmSpline {
                        x: vec![-2.5, -1.0, 0.0, 1.0, 2.5],
                        y: vec![0.035, 0.04, 0.05, 0.045, 0.04],
                    },
                },
                MovingComponent {
                    coordinate: "elbow".to_owned(),
                    function: FunctionSpec::Linear { slope: 0.004, intercept: -0.03 },
                },
                MovingComponent { coordinate: "elbow".to_owned(), function: FunctionSpec::Constant { value: 0.0 } },
            ],
        },
    };
    let conditional = PathPointSpec {
        name: "biarticular-P2".to_owned(),
        body: "upper_arm".to_owned(),
        kind: PathPointKind::Conditional {
            location: [0.03, -0.28, 0.0],
            coordinate: "elbow".to_owned(),
            range: [0.5, 2.5],
        },
    };
    ModelSpec {
        name: "two_link_arm".to_owned(),
        credits: String::new(),
        source: "sinew_model::testing::two_link_arm".to_owned(),
        gravity: [0.0, -9.80665, 0.0],
        bodies: vec![body("upper_arm", 2.0, [0.0, -0.15, 0.0]), body("forearm", 1.5, [0.0, -0.12, 0.0])],
        joints: vec![
            pin_joint("shoulder", "shoulder", frame(GROUND, [0.0, 1.4, 0.0]), frame("upper_arm", [0.0; 3])),
            pin_joint("elbow", "elbow", frame("upper_arm", [0.0, -0.3, 0.0]), frame("forearm", [0.0; 3])),
        ],
        muscles: vec![
            muscle("biceps", vec![fixed("biceps-P1", "upper_arm", [0.02, -0.05, 0.0]), moving]),
            muscle(
                "biarticular",
                vec![
                    fixed("biarticular-P1", GROUND, [0.03, 1.45, 0.0]),
                    conditional,
                    fixed("biarticular-P3", "forearm", [0.02, -0.06, 0.0]),
                ],
            ),
        ],
        groups: vec![MuscleGroupSpec {
            name: "flexors".to_owned(),
            muscles: vec!["biceps".to_owned(), "biarticular".to_owned()],
        }],
        contact_points: vec![],
        actuators: vec![],
        couplers: vec![],
        wrap_objects: vec![],
        wrap_tangents: crate::spec::WrapTangents::OpenSim,
    }
}
