//! # sinew-dynamics
//!
//! Inverse dynamics (recursive Newton–Euler over OpenSim custom joints, ground frame),
//! momentum, external loads (point loads, elastic bands), and — in the modules that follow —
//! contact points, the zero moment point and the balance term of Komura & Shinagawa.
//! Units are SI; every spatial quantity is in ground, Plücker coordinates at the origin.
//!
//! ```
//! use nalgebra::Vector3;
//! use sinew_dynamics::{Data, Environment, rnea};
//! use sinew_model::testing;
//!
//! let model = testing::pendulum().compile().unwrap();
//! let mut data = Data::new(&model);
//! let g = Vector3::new(0.0, -9.80665, 0.0);
//! // Holding the 1 kg pendulum, 0.5 m centre of mass, at θ = 0.3 rad needs m g l sin θ.
//! let tau = rnea(&model, &mut data, &[0.3], &[0.0], &[0.0], &Environment::gravity(g));
//! assert!((tau[0] - 9.80665 * 0.5 * 0.3_f64.sin()).abs() < 1e-12);
//! ```

pub mod contact;
pub mod derivatives;
pub mod loads;
pub mod muscle_derivatives;
pub mod rnea;
pub mod spatial;
pub mod zmp;

pub use contact::{ContactPointState, ContactThresholds, FrictionCone};
pub use derivatives::{DerivativeData, rnea_derivatives};
pub use loads::{Band, ElasticBand, Environment, PointLoad};
pub use muscle_derivatives::{MuscleDerivativeData, add_muscle_length_hessian, add_muscle_speed_gradient};
pub use rnea::{Data, Momentum, momentum, rnea};
pub use spatial::{Force, Inertia, Motion};
pub use zmp::{Balance, SupportPolygon, balance, zmp};
