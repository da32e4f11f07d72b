//! The per-frame muscle-force problem (static optimization) and its runs over motions.
//!
//! At each frame, over all coordinates including the root's six:
//!
//! ```text
//! min  ‖τ_ext‖² + w_root ‖r_root‖² + ε Σ (fᵢ/F0ᵢ)² + ε_c ‖λ‖²
//! s.t. τ_ID = A f + J_cᵀ E λ + [r_root; τ_ext],   f_min ≤ f ≤ f_max,   λ ≥ 0
//! ```
//!
//! `A` is the moment-arm matrix (zero on the root rows), `f_min`/`f_max` the rigid-tendon Hill
//! capacity times strength multipliers (by default the active part only: see
//! [`SoOptions::passive_forces`]), `λ` the weights on the friction-cone edges `E` of the
//! touching contact points (so the problem decides how the ground reaction splits between the
//! feet), `τ_ext` the torque the muscles cannot make and `r_root` the wrench the ground cannot
//! supply (the balance residual). With measured loads they enter `τ_ID` and `λ` drops out. The
//! problem is solved by [`sinew_solver::qp::ActiveSetSolver`], warm-started frame to frame.

use nalgebra::{DMatrix, Vector3};
use sinew_dynamics::contact::{ContactPointState, contact_states, point_jacobian};
use sinew_dynamics::{ContactThresholds, Data, Environment, FrictionCone, PointLoad, rnea};
use sinew_model::{Model, muscle_capacity};
use sinew_solver::qp::{ActiveSetSolver, BoxLsq, QpError, QpOptions, QpStatus};

use crate::spacetime::ContactColumns;

/// Weights and settings of the per-frame problem.
#[derive(Debug, Clone, PartialEq)]
pub struct SoOptions {
    /// Effort weight ε on `Σ (f/F0)²` (dimensionless activations squared, in the units of
    /// `‖τ_ext‖²`, i.e. N²·m²). Default 1: small against reserve torques of 1 N·m, large enough
    /// to fix the redundant force distribution well.
    pub effort_weight: f64,
    /// Weight ε_c on `‖λ‖²` \[N⁻² in the units of the objective\]. Default 1e-6.
    pub contact_weight: f64,
    /// Weight `w_root` of the root residual rows. Default 1.
    pub root_weight: f64,
    /// Linearized friction cone of the contact points.
    pub cone: FrictionCone,
    /// Which contact points touch.
    pub thresholds: ContactThresholds,
    /// Gravity in ground \[m/s²\].
    pub gravity: Vector3<f64>,
    /// Include passive fiber force in the bounds (`f_min` = passive force, the paper's model)
    /// or not (`f_min = 0`, `f_max` = the active part only: OpenSim's Static Optimization
    /// convention). Default `false`: with a rigid tendon the fiber takes all of the
    /// musculotendon's stretch, and the exponential passive curve then produces forces no real
    /// muscle carries — in the subject01 walk at t = 1.441 s (knee flexed 59°) rectus femoris
    /// would be at 1.85 optimal fiber lengths with 6.2 kN of passive force, 263 N·m of knee
    /// extension torque that the other muscles must fight.
    pub passive_forces: bool,
    /// QP options.
    pub qp: QpOptions,
}

impl SoOptions {
    /// Defaults for `model` (its gravity).
    #[must_use]
    pub fn new(model: &Model) -> Self {
        Self {
            effort_weight: 1.0,
            contact_weight: 1e-6,
            root_weight: 1.0,
            cone: FrictionCone::default(),
            thresholds: ContactThresholds::default(),
            gravity: model.gravity,
            passive_forces: false,
            qp: QpOptions::default(),
        }
    }
}

/// The ground reaction the problem chose for one foot, in ground.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FootReaction {
    /// Total force \[N\].
    pub force: Vector3<f64>,
    /// Centre of pressure on the plane `y = 0` \[m\] (zero when the foot carries no weight).
    pub cop: Vector3<f64>,
    /// Free moment about the centre of pressure \[N·m\] (its vertical part is the twist).
    pub torque: Vector3<f64>,
}

/// Results of one frame, written into preallocated vectors.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameOutput {
    /// Muscle forces \[N\], `nm`.
    pub forces: Vec<f64>,
    /// Activations `(f − f_min)/(f_max − f_min)` (0 where the two are equal), `nm`.
    pub activations: Vec<f64>,
    /// Residuals per coordinate, `nv`: `r_root` on the root coordinates, `τ_ext` elsewhere
    /// \[N·m or N\].
    pub residuals: Vec<f64>,
    /// Chosen ground reaction per foot (index 0 right, 1 left).
    pub feet: [FootReaction; 2],
    /// Optimal value of the QP.
    pub value: f64,
    /// QP iterations.
    pub iterations: usize,
    /// Whether the QP proved optimality.
    pub optimal: bool,
}

impl FrameOutput {
    /// Zeroed output for `model`.
    #[must_use]
    pub fn new(model: &Model) -> Self {
        Self {
            forces: vec![0.0; model.nmuscles()],
            activations: vec![0.0; model.nmuscles()],
            residuals: vec![0.0; model.nv()],
            feet: [FootReaction::default(); 2],
            value: 0.0,
            iterations: 0,
            optimal: false,
        }
    }
}

/// The per-frame problem's workspace (one per thread): dynamics scratch, the QP and its data.
#[derive(Debug, Clone)]
pub struct StaticOptimization {
    /// Options.
    pub options: SoOptions,
    data: Data,
    solver: ActiveSetSolver,
    c: DMatrix<f64>,
    target: Vec<f64>,
    weight: Vec<f64>,
    reg: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    jac: DMatrix<f64>,
    contacts: Vec<ContactPointState>,
    foot_of_point: Vec<Option<usize>>,
    root_rows: Vec<bool>,
    strength: Vec<f64>,
}

impl StaticOptimization {
    /// A workspace for `model` with the given options and per-muscle strength factors
    /// (`None` = full strength).
    ///
    /// # Panics
    /// If `strength` has the wrong length (a programming error).
    #[must_use]
    pub fn new(model: &Model, options: SoOptions, strength: Option<&[f64]>) -> Self {
        let (nv, nm) = (model.nv(), model.nmuscles());
        let ncol = nm + model.contact_points().len() * options.cone.edges.len();
        let root_rows: Vec<bool> = (0..nv).map(|c| model.is_root_coordinate(c)).collect();
        let weight = root_rows.iter().map(|&r| if r { options.root_weight } else { 1.0 }).collect();
        let foot_of_point = model
            .contact_points()
            .iter()
            .map(|p| {
                if p.name.ends_with("_r") {
                    Some(0)
                } else if p.name.ends_with("_l") {
                    Some(1)
                } else {
                    None
                }
            })
            .collect();
        let strength = strength.map_or_else(|| vec![1.0; nm], <[f64]>::to_vec);
        assert_eq!(strength.len(), nm, "strength has the wrong length");
        Self {
            data: Data::new(model),
            solver: ActiveSetSolver::new(nv, ncol),
            c: DMatrix::zeros(nv, ncol),
            target: vec![0.0; nv],
            weight,
            reg: vec![0.0; ncol],
            lower: vec![0.0; ncol],
            upper: vec![0.0; ncol],
            jac: DMatrix::zeros(3, nv),
            contacts: Vec::with_capacity(model.contact_points().len()),
            foot_of_point,
            root_rows,
            strength,
            options,
        }
    }

    /// Solves one frame at `(q, v, a)`. With `loads` non-empty the measured loads enter the
    /// inverse dynamics and no contact forces are chosen; otherwise the touching contact points
    /// supply the ground reaction.
    ///
    /// # Errors
    /// [`QpError`] for non-finite input (a NaN state).
    pub fn solve_frame(
        &mut self,
        model: &Model,
        q: &[f64],
        v: &[f64],
        a: &[f64],
        loads: &[PointLoad],
        out: &mut FrameOutput,
    ) -> Result<(), QpError> {
        self.assemble_frame(model, q, v, a, loads);
        self.solve_assembled(model, out)
    }

    /// Builds the frame's problem (inverse dynamics, muscle capacities, contact columns)
    /// without solving it; [`StaticOptimization::solve_assembled`] solves it.
    pub fn assemble_frame(&mut self, model: &Model, q: &[f64], v: &[f64], a: &[f64], loads: &[PointLoad]) {
        let nm = model.nmuscles();
        // Inverse dynamics (and the kinematics the rest reuses).
        let env = Environment { gravity: self.options.gravity, loads, bands: &[] };
        rnea(model, &mut self.data, q, v, a, &env);
        self.target.copy_from_slice(self.data.tau.as_slice());
        // Muscles: moment arms and capacities (recomputes kinematics in its own scratch).
        muscle_capacity(model, &mut self.data.kin, q, v, Some(&self.strength));
        let kin = &self.data.kin;
        crate::spacetime::fill_muscle_columns(
            model,
            kin,
            &self.options,
            &mut self.c,
            &mut self.lower,
            &mut self.upper,
            &mut self.reg,
        );
        // Contacts: columns J_cᵀ e_k for touching points; fixed at zero otherwise.
        let ne = self.options.cone.edges.len();
        contact_states(model, kin, v, &self.options.thresholds, &mut self.contacts);
        for (k, cp) in model.contact_points().iter().enumerate() {
            let touching = loads.is_empty() && self.contacts[k].touching;
            let base = nm + k * ne;
            if touching {
                point_jacobian(model, kin, cp.body, &self.contacts[k].position, &mut self.jac, 0);
            }
            let cols =
                ContactColumns { c: &mut self.c, lower: &mut self.lower, upper: &mut self.upper, reg: &mut self.reg };
            crate::spacetime::fill_contact_columns(cols, &self.jac, 0, base, &self.options, touching);
        }
    }

    /// Solves the problem last built by [`StaticOptimization::assemble_frame`] (warm-started
    /// from the previous solve) and writes the results.
    ///
    /// # Errors
    /// [`QpError`] for non-finite input (a NaN state).
    pub fn solve_assembled(&mut self, model: &Model, out: &mut FrameOutput) -> Result<(), QpError> {
        let nm = model.nmuscles();
        let ne = self.options.cone.edges.len();
        // Solve.
        let problem = BoxLsq {
            c: &self.c,
            target: &self.target,
            weight: &self.weight,
            regularization: &self.reg,
            lower: &self.lower,
            upper: &self.upper,
        };
        let sol = self.solver.solve(&problem, &self.options.qp)?;
        // Report.
        for m in 0..nm {
            let f = sol.x[m];
            out.forces[m] = f;
            let span = self.upper[m] - self.lower[m];
            out.activations[m] = if span > 0.0 { ((f - self.lower[m]) / span).clamp(0.0, 1.0) } else { 0.0 };
        }
        out.residuals.copy_from_slice(sol.residual.as_slice());
        out.value = sol.value;
        out.iterations = sol.iterations;
        out.optimal = sol.status == QpStatus::Optimal;
        let mut moment = [Vector3::zeros(); 2];
        out.feet = [FootReaction::default(); 2];
        for (k, foot) in self.foot_of_point.iter().enumerate() {
            let Some(foot) = *foot else { continue };
            let mut f = Vector3::zeros();
            for (e, edge) in self.options.cone.edges.iter().enumerate() {
                f += edge * sol.x[nm + k * ne + e];
            }
            out.feet[foot].force += f;
            moment[foot] += self.contacts.get(k).map_or(Vector3::zeros(), |c| c.position).cross(&f);
        }
        for (foot, m) in out.feet.iter_mut().zip(moment) {
            let fy = foot.force.y;
            if fy > 1e-9 {
                foot.cop = Vector3::new(m.z / fy, 0.0, -m.x / fy);
                foot.torque = m - foot.cop.cross(&foot.force);
            }
        }
        let _ = &self.root_rows;
        Ok(())
    }

    /// A copy of the problem last built by [`StaticOptimization::assemble_frame`] (for
    /// benchmarks, tests and debugging).
    #[must_use]
    pub fn snapshot(&self) -> QpProblemData {
        QpProblemData {
            c: self.c.clone(),
            target: self.target.clone(),
            weight: self.weight.clone(),
            regularization: self.reg.clone(),
            lower: self.lower.clone(),
            upper: self.upper.clone(),
        }
    }

    /// Whether coordinate `c` is a root coordinate (its residual is `r_root`).
    #[must_use]
    pub fn is_root(&self, c: usize) -> bool {
        self.root_rows[c]
    }
}

/// An owned copy of one frame's QP (see [`BoxLsq`] for the meaning of the fields).
#[derive(Debug, Clone, PartialEq)]
pub struct QpProblemData {
    /// `C = [A, J_cᵀ E]`, `nv × (nm + contact weights)`.
    pub c: DMatrix<f64>,
    /// Inverse-dynamics generalized forces.
    pub target: Vec<f64>,
    /// Row weights.
    pub weight: Vec<f64>,
    /// Effort and contact regularization.
    pub regularization: Vec<f64>,
    /// Lower bounds.
    pub lower: Vec<f64>,
    /// Upper bounds.
    pub upper: Vec<f64>,
}

impl QpProblemData {
    /// The problem as the solver takes it.
    #[must_use]
    pub fn view(&self) -> BoxLsq<'_> {
        BoxLsq {
            c: &self.c,
            target: &self.target,
            weight: &self.weight,
            regularization: &self.regularization,
            lower: &self.lower,
            upper: &self.upper,
        }
    }
}

/// Static optimization over a motion: per-frame outputs and the time it took.
#[derive(Debug, Clone, PartialEq)]
pub struct SoRun {
    /// Frame times \[s\].
    pub time: Vec<f64>,
    /// Per frame results.
    pub frames: Vec<FrameOutput>,
    /// Wall time of the solves (inverse dynamics, muscle kinematics, QPs) \[s\].
    pub seconds: f64,
}

/// Runs the per-frame problem over `states`; with `loads` the measured loads are applied.
///
/// # Errors
/// A loads file that does not cover the frames or names unknown bodies, or a QP input error.
pub fn static_optimization(
    model: &Model,
    states: &crate::pipeline::MotionStates,
    loads: Option<&sinew_io::ExternalLoads>,
    options: SoOptions,
    strength: Option<&[f64]>,
) -> Result<SoRun, crate::pipeline::PipelineError> {
    let bodies = match loads {
        Some(l) => crate::pipeline::load_bodies(model, l)?,
        None => Vec::new(),
    };
    let mut so = StaticOptimization::new(model, options, strength);
    let mut frames = vec![FrameOutput::new(model); states.time.len()];
    let mut applied = Vec::new();
    let mut point_loads = Vec::with_capacity(bodies.len());
    let start = std::time::Instant::now();
    for (f, &t) in states.time.iter().enumerate() {
        crate::pipeline::loads_at(loads, &bodies, t, &mut applied, &mut point_loads)?;
        so.solve_frame(model, &states.q[f], &states.v[f], &states.a[f], &point_loads, &mut frames[f]).map_err(|e| {
            crate::pipeline::PipelineError::InvalidArgument { what: "frame state", message: format!("t = {t} s: {e}") }
        })?;
    }
    Ok(SoRun { time: states.time.clone(), frames, seconds: start.elapsed().as_secs_f64() })
}
