//! # sinew-solver
//!
//! [`qp`]: an active-set solver for the bounded, regularized least-squares problem at the heart
//! of Komura & Shinagawa's method (which muscle forces, within their capacities, best produce
//! the inverse-dynamics torques, and how much torque they cannot make). It is generic: no
//! muscles in its types, so it is tested on textbook problems against a general-purpose solver.
//!
//! ```
//! use nalgebra::DMatrix;
//! use sinew_solver::qp::{ActiveSetSolver, BoxLsq, QpOptions};
//!
//! // Two "muscles" with moment arms 0.05 and 0.03 m about one joint, 0..1000 N each, asked for
//! // 100 N·m: they can make at most 80 N·m, so both saturate and 20 N·m remain in reserve.
//! let c = DMatrix::from_row_slice(1, 2, &[0.05, 0.03]);
//! let problem = BoxLsq { c: &c, target: &[100.0], weight: &[1.0], regularization: &[1e-8, 1e-8], lower: &[0.0, 0.0], upper: &[1000.0, 1000.0] };
//! let mut solver = ActiveSetSolver::new(1, 2);
//! let sol = solver.solve(&problem, &QpOptions::default()).unwrap();
//! assert!((sol.x[0] - 1000.0).abs() < 1e-6 && (sol.x[1] - 1000.0).abs() < 1e-6);
//! assert!((sol.residual[0] - 20.0).abs() < 1e-9);
//! ```

pub mod band;
pub mod motion;
pub mod qp;
