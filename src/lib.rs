//! # Sinew
//!
//! Physiologically based motion editing (Komura & Shinagawa): put a musculoskeletal model
//! under a captured motion and compute the motion a different body would perform.
//!
//! This facade re-exports the workspace crates and holds the pipeline pieces the `sinew`
//! program and the viewer share. Today it covers the model: import, the embedded gait2392,
//! kinematics and muscle geometry.
//!
//! ```
//! let model = sinew::gait2392().compile().unwrap();
//! let mut data = sinew::model::Data::new(&model);
//! let q = model.default_q();
//! let v = vec![0.0; model.nv()];
//! sinew::model::muscle_capacity(&model, &mut data, q.as_slice(), &v, None);
//! let soleus = model.muscle_id("soleus_r").unwrap();
//! let ankle = model.coordinate_id("ankle_angle_r").unwrap();
//! // The soleus plantarflexes: a negative moment arm about ankle dorsiflexion.
//! assert!(data.moment_arm[(ankle.index(), soleus.index())] < 0.0);
//! ```

#![allow(clippy::result_large_err)] // ImportError carries file, line and element context.

pub mod conditions;
pub mod experiments;
pub mod ik;
pub mod mocap;
pub mod motion_file;
pub mod pipeline;
pub mod report;
pub mod signal;
pub mod spacetime;
pub mod static_opt;
pub mod transform;

pub use sinew_dynamics as dynamics;
pub use sinew_io as io;
pub use sinew_io::{gait2392, load_model};
pub use sinew_model as model;
pub use sinew_solver as solver;
