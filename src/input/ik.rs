//! Inverse kinematics: the model pose that best matches target points and orientations
//! (mocap joint centres and segment rotations), frame by frame, warm-started.
//!
//! Per frame, minimize over `q`
//!
//! ```text
//! Σᵢ wᵢ ‖p_i(q) − p̂ᵢ‖² + Σⱼ wⱼ ‖log(R̂ⱼᵀ R_j(q))‖² + Σ_c ρ_c (q_c − q_ref,c)²
//! ```
//!
//! with damped Gauss–Newton (Levenberg–Marquardt) steps on the analytic Jacobians (point
//! Jacobians `ω_c × p + v0_c`, angular Jacobians `ω_c`). The small regularization `ρ` keeps
//! poorly observed coordinates (subtalar, mtp) near a reference; coordinates the model clamps
//! (OpenSim's `clamped`) are held in their range by projecting each step.

use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};
use sinew_model::{BodyId, Model, forward_kinematics};

/// A point fixed on a body that should be at a target position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointTarget {
    /// The body.
    pub body: BodyId,
    /// The point in the body frame \[m\].
    pub local: Vector3<f64>,
    /// Weight (dimensionless).
    pub weight: f64,
}

/// A body whose orientation should match a target rotation (body-to-ground).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientationTarget {
    /// The body.
    pub body: BodyId,
    /// Weight \[m²/rad²: an angle error of 1 rad costs like a 1 m point error times √weight\].
    pub weight: f64,
}

/// Options of the per-frame solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Largest number of Gauss–Newton steps per frame. Default 50.
    pub max_iterations: usize,
    /// Stop when the step is below this \[rad or m\]. Default 1e-10.
    pub step_tolerance: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self { max_iterations: 50, step_tolerance: 1e-7 }
    }
}

/// The result of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkFrame {
    /// RMS distance of the point targets \[m\] (unweighted).
    pub rms_point_error: f64,
    /// Largest point distance \[m\].
    pub max_point_error: f64,
    /// Gauss–Newton steps taken.
    pub iterations: usize,
}

/// Preallocated workspace of the IK solve (one per thread).
#[derive(Debug, Clone)]
pub struct IkSolver {
    /// Point targets.
    pub points: Vec<PointTarget>,
    /// Orientation targets.
    pub orientations: Vec<OrientationTarget>,
    /// Per-coordinate regularization weight ρ (toward `reference`), `nq`.
    pub regularization: Vec<f64>,
    /// Reference pose for the regularization, `nq`.
    pub reference: Vec<f64>,
    /// Options.
    pub options: IkOptions,
    kin: sinew_model::Data,
    jac: DMatrix<f64>,
    /// `Jᵀ`, for the normal matrix as one matrix product.
    jac_t: DMatrix<f64>,
    res: DVector<f64>,
    normal: DMatrix<f64>,
    grad: DVector<f64>,
    /// The damped normal matrix and the step (preallocated: no allocation per iteration).
    damped: DMatrix<f64>,
    delta: DVector<f64>,
    trial: Vec<f64>,
    /// Range of each coordinate the model clamps (`None`: free).
    bounds: Vec<Option<[f64; 2]>>,
}

impl IkSolver {
    /// A solver for `model` with the given targets; regularization zero, reference the default
    /// pose.
    #[must_use]
    pub fn new(model: &Model, points: Vec<PointTarget>, orientations: Vec<OrientationTarget>) -> Self {
        let rows = 3 * points.len() + 3 * orientations.len();
        Self {
            points,
            orientations,
            regularization: vec![0.0; model.nq()],
            reference: model.default_q().iter().copied().collect(),
            options: IkOptions::default(),
            kin: sinew_model::Data::new(model),
            jac: DMatrix::zeros(rows, model.nv()),
            jac_t: DMatrix::zeros(model.nv(), rows),
            res: DVector::zeros(rows),
            normal: DMatrix::zeros(model.nv(), model.nv()),
            grad: DVector::zeros(model.nv()),
            damped: DMatrix::zeros(model.nv(), model.nv()),
            delta: DVector::zeros(model.nv()),
            trial: vec![0.0; model.nq()],
            bounds: model.coordinates().iter().map(|c| c.clamped.then_some(c.range)).collect(),
        }
    }

    /// Residuals (and, if `with_jacobian`, the Jacobian) at `q`; returns the cost.
    fn evaluate(
        &mut self,
        model: &Model,
        q: &[f64],
        positions: &[Vector3<f64>],
        rotations: &[Matrix3<f64>],
        with_jacobian: bool,
    ) -> f64 {
        forward_kinematics(model, &mut self.kin, q);
        if with_jacobian {
            self.jac.fill(0.0);
        }
        let mut row = 0;
        for (t, target) in self.points.iter().zip(positions) {
            let pose = &self.kin.world_from_body[t.body.index()];
            let p = pose.rotation * t.local + pose.translation.vector;
            let w = t.weight.sqrt();
            let r = (p - target) * w;
            for k in 0..3 {
                self.res[row + k] = r[k];
            }
            if with_jacobian {
                for j in model.joints_between(BodyId::GROUND, t.body) {
                    let joint = &model.joints()[j.index()];
                    for c in joint.q_start..joint.q_start + joint.nq {
                        let col = (self.kin.coord_angular[c].cross(&p) + self.kin.coord_linear0[c]) * w;
                        for k in 0..3 {
                            self.jac[(row + k, c)] = col[k];
                        }
                    }
                }
            }
            row += 3;
        }
        for (t, target) in self.orientations.iter().zip(rotations) {
            let r_body = self.kin.world_from_body[t.body.index()].rotation.matrix();
            // Error rotation in ground: E = R(q) R̂ᵀ; its axis-angle vector e, ∂e/∂q ≈ ω_c.
            let e = Rotation3::from_matrix_unchecked(r_body * target.transpose()).scaled_axis();
            let w = t.weight.sqrt();
            for k in 0..3 {
                self.res[row + k] = e[k] * w;
            }
            if with_jacobian {
                for j in model.joints_between(BodyId::GROUND, t.body) {
                    let joint = &model.joints()[j.index()];
                    for c in joint.q_start..joint.q_start + joint.nq {
                        let col = self.kin.coord_angular[c] * w;
                        for k in 0..3 {
                            self.jac[(row + k, c)] = col[k];
                        }
                    }
                }
            }
            row += 3;
        }
        debug_assert_eq!(row, self.res.len());
        if with_jacobian {
            // A coupled coordinate follows its independent one: its column folds onto that one's.
            for k in model.couplers() {
                let (d, i) = (k.dependent.index(), k.independent.index());
                for r in 0..row {
                    let jd = std::mem::take(&mut self.jac[(r, d)]);
                    self.jac[(r, i)] += k.slope * jd;
                }
            }
        }
        // The regularization's rows are diagonal: added to the normal equations directly.
        let mut reg = 0.0;
        for c in 0..model.nq() {
            let d = q[c] - self.reference[c];
            reg += self.regularization[c] * d * d;
        }
        self.res.norm_squared() + reg
    }

    /// Solves one frame, starting from and updating `q` (warm start: pass the previous
    /// frame's solution). `positions[i]` is the target of `points[i]` \[m, ground\],
    /// `rotations[j]` the target body-to-ground rotation of `orientations[j]`.
    ///
    /// # Panics
    /// If the target slices do not match the targets (a programming error).
    pub fn solve(
        &mut self,
        model: &Model,
        q: &mut [f64],
        positions: &[Vector3<f64>],
        rotations: &[Matrix3<f64>],
    ) -> IkFrame {
        assert!(
            positions.len() == self.points.len() && rotations.len() == self.orientations.len(),
            "targets do not match"
        );
        let n = model.nv();
        model.enforce_couplers(q);
        let mut cost = self.evaluate(model, q, positions, rotations, true);
        let mut mu = 1e-6;
        let mut iterations = 0;
        while iterations < self.options.max_iterations {
            iterations += 1;
            // Damped normal equations (JᵀJ + μ diag) δ = −Jᵀ r.
            self.jac_t.tr_copy_from(&self.jac);
            self.normal.gemm(1.0, &self.jac_t, &self.jac, 0.0);
            self.grad.gemv(1.0, &self.jac_t, &self.res, 0.0);
            for c in 0..n {
                self.normal[(c, c)] += self.regularization[c];
                self.grad[c] += self.regularization[c] * (q[c] - self.reference[c]);
            }
            let mut accepted = false;
            let mut step_norm = 0.0;
            for _ in 0..10 {
                self.damped.copy_from(&self.normal);
                for k in 0..n {
                    self.damped[(k, k)] += mu * (1.0 + self.normal[(k, k)]);
                }
                let Some(chol) = std::mem::take(&mut self.damped).cholesky() else {
                    self.damped = DMatrix::zeros(n, n);
                    mu *= 10.0;
                    continue;
                };
                self.delta.copy_from(&self.grad);
                self.delta.neg_mut();
                chol.solve_mut(&mut self.delta);
                self.damped = chol.unpack_dirty();
                for k in 0..n {
                    // Coordinates the model clamps stay in their range.
                    let x = q[k] + self.delta[k];
                    self.trial[k] = self.bounds[k].map_or(x, |[lo, hi]| x.clamp(lo, hi));
                }
                model.enforce_couplers(&mut self.trial);
                // The trial's residuals and Jacobian: kept if accepted (the normal equations of
                // the current point are already formed, so a rejection loses nothing).
                let trial = std::mem::take(&mut self.trial);
                let c_new = self.evaluate(model, &trial, positions, rotations, true);
                self.trial = trial;
                if c_new <= cost {
                    q.copy_from_slice(&self.trial);
                    cost = c_new;
                    mu = (mu * 0.3).max(1e-12);
                    step_norm = self.delta.norm();
                    accepted = true;
                    break;
                }
                mu *= 10.0;
            }
            if !accepted || step_norm < self.options.step_tolerance {
                break;
            }
        }
        // Point errors at the solution.
        forward_kinematics(model, &mut self.kin, q);
        let (mut sum, mut max) = (0.0, 0.0_f64);
        for (t, target) in self.points.iter().zip(positions) {
            let pose = &self.kin.world_from_body[t.body.index()];
            let d = (pose.rotation * t.local + pose.translation.vector - target).norm();
            sum += d * d;
            max = max.max(d);
        }
        #[allow(clippy::cast_precision_loss)]
        let rms = (sum / self.points.len().max(1) as f64).sqrt();
        IkFrame { rms_point_error: rms, max_point_error: max, iterations }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_pose_of_gait2392() {
        let model = crate::gait2392().compile().unwrap();
        let names = ["femur_r", "femur_l", "tibia_r", "tibia_l", "talus_r", "talus_l", "toes_r", "toes_l", "torso"];
        let mut points: Vec<PointTarget> = names
            .iter()
            .map(|n| PointTarget { body: model.body_id(n).unwrap(), local: Vector3::zeros(), weight: 1.0 })
            .collect();
        for n in ["toes_r", "toes_l"] {
            points.push(PointTarget {
                body: model.body_id(n).unwrap(),
                local: Vector3::new(0.06, 0.0, 0.0),
                weight: 1.0,
            });
        }
        points.push(PointTarget {
            body: model.body_id("torso").unwrap(),
            local: Vector3::new(0.0, 0.4, 0.0),
            weight: 1.0,
        });
        let orientations = vec![OrientationTarget { body: model.body_id("pelvis").unwrap(), weight: 0.01 }];
        // The true pose.
        let mut truth: Vec<f64> = model.default_q().iter().copied().collect();
        for (name, v) in [
            ("pelvis_tilt", 0.1),
            ("pelvis_tx", 0.3),
            ("hip_flexion_r", 0.5),
            ("knee_angle_r", -0.8),
            ("ankle_angle_r", 0.2),
            ("hip_flexion_l", -0.2),
            ("knee_angle_l", -0.1),
            ("lumbar_extension", -0.15),
            ("hip_adduction_l", 0.05),
        ] {
            truth[model.coordinate_id(name).unwrap().index()] = v;
        }
        let mut kin = sinew_model::Data::new(&model);
        forward_kinematics(&model, &mut kin, &truth);
        let positions: Vec<Vector3<f64>> =
            points.iter().map(|t| sinew_model::kinematics::body_point_in_world(&kin, t.body, &t.local)).collect();
        let rotations = vec![*kin.world_from_body[model.body_id("pelvis").unwrap().index()].rotation.matrix()];
        let mut solver = IkSolver::new(&model, points, orientations);
        solver.regularization[model.coordinate_id("subtalar_angle_r").unwrap().index()] = 1e-8;
        let mut q: Vec<f64> = model.default_q().iter().copied().collect();
        let frame = solver.solve(&model, &mut q, &positions, &rotations);
        assert!(frame.rms_point_error < 1e-6, "{frame:?}");
        for (name, _) in [("hip_flexion_r", 0), ("knee_angle_r", 0), ("lumbar_extension", 0)] {
            let c = model.coordinate_id(name).unwrap().index();
            assert!((q[c] - truth[c]).abs() < 1e-4, "{name}: {} vs {}", q[c], truth[c]);
        }
    }
}
