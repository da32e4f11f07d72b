//! Strength multipliers (injury, training) and the standard muscle groups.
//!
//! A strength factor `s ≥ 0` scales only a muscle's active capacity:
//! `f_max' = f_min + s · (f_max − f_min)`; passive force is unchanged.

use crate::ModelError;
use crate::model::{Model, MuscleId};
use crate::spec::{ModelSpec, MuscleGroupSpec, PathPointKind};

/// Sinew's standard group names and the OpenSim gait2392 groups they alias (`_r`/`_l` sides).
pub const STANDARD_ALIASES: [(&str, &str); 8] = [
    ("hip_flexors", "hip_flex"),
    ("hip_extensors", "hip_ext"),
    ("hip_abductors", "hip_abd"),
    ("hip_adductors", "hip_add"),
    ("knee_extensors", "knee_ext"),
    ("knee_flexors", "knee_bend"),
    ("plantarflexors", "ankle_pf"),
    ("dorsiflexors", "ankle_df"),
];

impl ModelSpec {
    /// Adds Sinew's standard groups where they are missing:
    ///
    /// * `right_leg` / `left_leg`: muscles with at least one path point on a body whose name
    ///   ends in `_r` / `_l` (gait2392's femur, tibia, talus, calcn, toes) and none on an arm;
    /// * `right_arm` / `left_arm`: muscles with a point on an arm body of that side (a name
    ///   starting with `humerus`, `ulna`, `radius`, `hand`, `scapula` or `clavicle`);
    /// * `trunk`: muscles with no point on either leg or arm;
    /// * `hip_flexors_r`, `hip_extensors_r`, `knee_extensors_r`, `plantarflexors_r`, ... (see
    ///   [`STANDARD_ALIASES`]) copied from OpenSim's `R_hip_flex`, `R_hip_ext`, ... groups when
    ///   the model has them (and the `_l`/`L_` counterparts).
    pub fn add_standard_groups(&mut self) {
        const ARM_BODIES: [&str; 6] = ["humerus", "ulna", "radius", "hand", "scapula", "clavicle"];
        let arm_body = |b: &str| ARM_BODIES.iter().any(|a| b.starts_with(a));
        let on_arm = |m: &crate::spec::MuscleSpec, suffix: &str| {
            m.path.iter().any(|p| arm_body(&p.body) && p.body.ends_with(suffix))
        };
        let on_side = |m: &crate::spec::MuscleSpec, suffix: &str| {
            !on_arm(m, "_r") && !on_arm(m, "_l") && m.path.iter().any(|p| p.body.ends_with(suffix))
        };
        let mut new_groups = Vec::new();
        let named = |keep: &dyn Fn(&crate::spec::MuscleSpec) -> bool| -> Vec<String> {
            self.muscles.iter().filter(|m| keep(m)).map(|m| m.name.clone()).collect()
        };
        let right = named(&|m| on_side(m, "_r"));
        let left = named(&|m| on_side(m, "_l"));
        let trunk = named(&|m| !on_side(m, "_r") && !on_side(m, "_l") && !on_arm(m, "_r") && !on_arm(m, "_l"));
        new_groups.push(("right_leg".to_owned(), right));
        new_groups.push(("left_leg".to_owned(), left));
        new_groups.push(("trunk".to_owned(), trunk));
        new_groups.push(("right_arm".to_owned(), named(&|m| on_arm(m, "_r"))));
        new_groups.push(("left_arm".to_owned(), named(&|m| on_arm(m, "_l"))));
        for (ours, theirs) in STANDARD_ALIASES {
            for (side, prefix) in [("r", "R"), ("l", "L")] {
                let source = format!("{prefix}_{theirs}");
                if let Some(g) = self.groups.iter().find(|g| g.name == source) {
                    new_groups.push((format!("{ours}_{side}"), g.muscles.clone()));
                }
            }
        }
        for (name, muscles) in new_groups {
            if !muscles.is_empty() && !self.groups.iter().any(|g| g.name == name) {
                self.groups.push(MuscleGroupSpec { name, muscles });
            }
        }
    }

    /// Names of the muscles with a moving or conditional path point (for reports).
    #[must_use]
    pub fn muscles_with_coupled_points(&self) -> Vec<&str> {
        self.muscles
            .iter()
            .filter(|m| m.path.iter().any(|p| !matches!(p.kind, PathPointKind::Fixed { .. })))
            .map(|m| m.name.as_str())
            .collect()
    }
}

/// Per-muscle strength factors (dimensionless, ≥ 0, default 1), `nm`.
#[derive(Debug, Clone, PartialEq)]
pub struct Strength {
    factors: Vec<f64>,
}

impl Strength {
    /// All muscles at full strength.
    #[must_use]
    pub fn full(model: &Model) -> Self {
        Self { factors: vec![1.0; model.nmuscles()] }
    }

    /// The factors, indexed by [`MuscleId`].
    #[must_use]
    pub fn factors(&self) -> &[f64] {
        &self.factors
    }

    fn check(factor: f64, element: String) -> Result<(), ModelError> {
        if factor.is_finite() && factor >= 0.0 {
            Ok(())
        } else {
            Err(ModelError::InvalidValue {
                element,
                field: "strength",
                value: factor,
                expected: "a finite factor >= 0",
            })
        }
    }

    /// Multiplies one muscle's factor by `factor`.
    ///
    /// # Errors
    /// A negative or non-finite factor.
    pub fn scale_muscle(&mut self, m: MuscleId, factor: f64) -> Result<(), ModelError> {
        Self::check(factor, format!("muscle #{}", m.0))?;
        self.factors[m.0] *= factor;
        Ok(())
    }

    /// Multiplies the factors of a named group, or of a single muscle of that name.
    ///
    /// # Errors
    /// An unknown name, or a negative or non-finite factor.
    pub fn scale_named(&mut self, model: &Model, name: &str, factor: f64) -> Result<(), ModelError> {
        Self::check(factor, format!("group or muscle `{name}`"))?;
        if let Some(g) = model.group(name) {
            for m in &g.muscles {
                self.factors[m.0] *= factor;
            }
            Ok(())
        } else if let Some(m) = model.muscle_id(name) {
            self.factors[m.0] *= factor;
            Ok(())
        } else {
            Err(ModelError::UnknownReference {
                referrer: "strength".to_owned(),
                kind: "group or muscle",
                name: name.to_owned(),
            })
        }
    }
}
