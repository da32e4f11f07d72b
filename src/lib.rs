//! # Sinew
//!
//! Physiologically based motion editing (Komura & Shinagawa): put a musculoskeletal model
//! under a captured motion and compute the motion a different body would perform — weakened,
//! tired, trained, resized, pulled by an elastic band, or under tilted gravity.
//!
//! The modules follow the data:
//!
//! | stage | module | entry point |
//! |---|---|---|
//! | the model | [`model`], [`io`] | [`gait2392`], [`load_model`] → `ModelSpec::compile` |
//! | the motion | [`input`] | [`input::open_motion`] (embedded, `.json`, `.bvh`, `.mot`/`.sto`) |
//! | states, inverse dynamics, balance | [`states`] | [`states::motion_states`], [`states::inverse_dynamics`] |
//! | which feet may push, the treadmill belt | [`contact_plan`] | [`contact_plan::plan_contacts`], [`contact_plan::estimate_belt`] |
//! | one frame: can the muscles do it? | [`frame`] | [`frame::FrameProblem`] |
//! | every frame | [`static_opt`] | [`static_opt::static_optimization`] |
//! | the nearest feasible motion | [`spacetime`] | [`spacetime::Problem`], [`spacetime::optimize`] |
//! | a changed body or world | [`transform`] | [`transform::transform`] under [`transform::Conditions`] |
//! | writing it out | [`output`] | [`output::export_motion`] (`.mot`, `.glb`, `.json`, `.bvh`) |
//! | the paper's experiments | `experiments` (feature `experiments`) | `experiments::run_experiment` |
//!
//! The `sinew` program (feature `cli`, on by default) is a thin layer over these; with
//! `default-features = false` a library user compiles neither clap nor plotters.
//!
//! ```
//! // The model: OpenSim's gait2392, embedded; the motion: the CMU walk mapped onto it.
//! let base = sinew::gait2392();
//! let walk = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
//! let model = walk.spec.compile().unwrap();
//!
//! // Static optimization over a quarter second: muscle forces and what they cannot make.
//! let states = sinew::states::states_of_motion(&walk.motion, 0.0, 0.25, 100.0);
//! let options = sinew::frame::FrameOptions::new(&model);
//! let run = sinew::static_opt::static_optimization(&model, &states, None, options, None).unwrap();
//! let soleus = model.muscle_id("soleus_r").unwrap().index();
//! let peak = run.frames.iter().map(|f| f.forces[soleus]).fold(0.0, f64::max);
//! assert!(peak > 100.0); // N: the stance leg's soleus carries the body
//! ```
//!
//! A transformation (a minute of optimization in a debug build, a second in release) is shown
//! on [`transform::transform`]; `examples/weaken_leg.rs` weakens a leg in a BVH clip and writes
//! a `.glb`.

#![allow(clippy::result_large_err)] // ImportError carries file, line and element context.

pub mod batch;
pub mod contact_plan;
#[cfg(feature = "experiments")]
pub mod experiments;
pub mod frame;
pub mod input;
pub mod job;
pub mod output;
pub mod spacetime;
pub mod states;
pub mod static_opt;
pub mod transform;

pub use sinew_dynamics as dynamics;
pub use sinew_io as io;
pub use sinew_io::{gait2392, load_model};
pub use sinew_model as model;
pub use sinew_solver as solver;

/// The types most programs need.
pub mod prelude {
    pub use crate::frame::{FrameOptions, FrameProblem};
    pub use crate::input::{OpenOptions, OpenedMotion, open_motion};
    pub use crate::output::{Export, export_motion};
    pub use crate::spacetime::{Control, Status};
    pub use crate::transform::{Conditions, Gravity, Repetitions, TransformOptions, Transformed, transform};
    pub use sinew_model::{Model, ModelSpec};
    pub use sinew_solver::motion::Motion;
}
