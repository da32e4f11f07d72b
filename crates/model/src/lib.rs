//! # sinew-model
//!
//! Sinew's musculoskeletal model: an editable [`ModelSpec`] (bodies, OpenSim-style custom
//! joints, Hill-type muscles with path points, muscle groups, foot contact points) compiled
//! into an immutable [`Model`], plus the pure algorithms on it: forward kinematics, muscle path
//! lengths, speeds and moment arms, rigid-tendon Hill capacity, body scaling and strength.
//!
//! File formats live elsewhere (`sinew-io` reads `.osim` and the project's JSON into a
//! `ModelSpec`). Units are SI throughout: m, kg, s, N, rad.
//!
//! ```
//! use sinew_model::{testing, Data, muscle_capacity};
//!
//! let model = testing::two_link_arm().compile().unwrap();
//! let mut data = Data::new(&model);
//! let q = model.default_q();
//! let v = vec![0.0; model.nv()];
//! muscle_capacity(&model, &mut data, q.as_slice(), &v, None);
//! // One muscle crossing the elbow: its length and its moment arm about the elbow.
//! assert!(data.mt_length[0] > 0.0);
//! assert!(data.moment_arm[(1, 0)].abs() > 0.0);
//! assert!(data.f_max[0] >= data.f_min[0]);
//! ```

pub mod contact;
mod error;
pub mod fatigue;
pub mod fullbody;
pub mod function;
pub mod hill;
pub mod kinematics;
pub mod millard;
pub mod model;
pub mod rotation;
pub mod scale;
pub mod spec;
pub mod strength;
pub mod testing;
pub mod wrap;
pub mod wrap_ellipsoid;
pub mod wrap_torus;

pub use error::ModelError;
pub use function::{Function, FunctionSpec, SimmSpline};
pub use hill::{Capacity, CurveFamily, HillParams, ThelenParams};
pub use kinematics::{
    Data, forward_kinematics, muscle_capacity, muscle_capacity_posed, muscle_kinematics, muscle_kinematics_posed,
};
pub use model::{Actuator, BodyId, CoordinateId, Coupler, JointId, Model, MuscleId};
pub use scale::ScaleSet;
pub use spec::ModelSpec;
pub use strength::Strength;
