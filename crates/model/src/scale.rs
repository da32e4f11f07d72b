//! Body-size scaling after OpenSim's Scale tool (`Model::scale` with manual factors).
//!
//! Per body `b` with factors `s = (sx, sy, sz)`:
//!
//! * the centre of mass, the body's path points, contact points and the offset frames fixed on
//!   the body are scaled component-wise by `s`; moving path point functions are multiplied by
//!   the factor of their component;
//! * each custom joint's translation functions (constants included) are multiplied by
//!   `axis · s_parent` (plain dot product with the stored axis), as OpenSim wraps them in a
//!   `MultiplierFunction`; the joint to ground is left alone;
//! * inertia: OpenSim's "cylinder" rule (see `scale_inertia`), which is what the Scale tool
//!   does, reproduced to the last bit rather than a physical rescaling;
//! * mass: with `preserve_mass_distribution` the masses keep their ratios and are multiplied
//!   by `final_mass / total mass` (inertias with them); otherwise each mass is multiplied by
//!   `sx·sy·sz` first;
//! * muscles: `optimal_fiber_length` and `tendon_slack_length` are multiplied by the ratio of
//!   the musculotendon length after and before scaling, in the default pose.

use nalgebra::Vector3;

use crate::ModelError;
use crate::kinematics::{Data, muscle_kinematics};
use crate::spec::{GROUND, ModelSpec, PathPointKind};

/// Scale factors for a model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaleSet {
    /// Factors `(sx, sy, sz)` along each body's own axes; bodies not listed use `default_factors`.
    pub body_factors: Vec<(String, [f64; 3])>,
    /// Factors of unlisted bodies (default `[1, 1, 1]`).
    pub default_factors: [f64; 3],
    /// Target total mass \[kg\]; `None` keeps the mass that results from scaling.
    pub final_mass: Option<f64>,
    /// Keep the mass ratios between bodies (OpenSim's `preserve_mass_distribution`).
    pub preserve_mass_distribution: bool,
}

impl ScaleSet {
    /// One factor for every body on every axis (a change of height), keeping the total mass
    /// unless `final_mass` is given.
    #[must_use]
    pub fn uniform(factor: f64, final_mass: Option<f64>) -> Self {
        Self { body_factors: Vec::new(), default_factors: [factor; 3], final_mass, preserve_mass_distribution: true }
    }

    fn factors(&self, body: &str) -> Vector3<f64> {
        if body == GROUND {
            return Vector3::new(1.0, 1.0, 1.0);
        }
        let f = self.body_factors.iter().find(|(name, _)| name == body).map_or(self.default_factors, |(_, f)| *f);
        Vector3::from(f)
    }

    fn validate(&self, spec: &ModelSpec) -> Result<(), ModelError> {
        for (name, f) in
            self.body_factors.iter().map(|(n, f)| (n.as_str(), f)).chain([("default", &self.default_factors)])
        {
            if name != "default" && !spec.bodies.iter().any(|b| b.name == name) {
                return Err(ModelError::UnknownReference {
                    referrer: "scale set".to_owned(),
                    kind: "body",
                    name: name.to_owned(),
                });
            }
            for &v in f {
                if !(v.is_finite() && v > 0.0) {
                    return Err(ModelError::InvalidValue {
                        element: format!("scale factors of `{name}`"),
                        field: "factor",
                        value: v,
                        expected: "a finite factor > 0",
                    });
                }
            }
        }
        if let Some(m) = self.final_mass
            && !(m.is_finite() && m > 0.0)
        {
            return Err(ModelError::InvalidValue {
                element: "scale set".to_owned(),
                field: "final_mass",
                value: m,
                expected: "a mass > 0",
            });
        }
        Ok(())
    }
}

/// OpenSim's inertia scaling (`Body::scaleInertialProperties`): not a physical rescaling of
/// the mass distribution but its "cylinder" rule, reproduced exactly.
///
/// `mass` is the unscaled mass, `scaled_mass` the mass after the volume step (equal to `mass`
/// when the mass distribution is preserved). Equal factors `s` give `I · (m'/m) · s²`.
/// Otherwise the cylinder axis `a` is the smallest diagonal entry (ties: x, then y), with
/// radius `√(2 I_aa/m)` and length `√(12 (I_oo − m r²/4)/m)` (`o` = y if `a` = x, else x); the
/// length scales by `s_a`, `r²` by `s_b s_c`, and `I'_aa = m' r²/2`, the other two diagonal
/// entries `m' (len²/12 + r²/4)`; products scale as `I_xy · s_x s_y · m'/m`.
fn scale_inertia(inertia: [f64; 6], s: &Vector3<f64>, mass: f64, scaled_mass: f64) -> [f64; 6] {
    let [ixx, iyy, izz, ixy, ixz, iyz] = inertia;
    if mass <= f64::EPSILON {
        return [0.0; 6];
    }
    let ratio = scaled_mass / mass;
    let equal = (s[0] - s[1]).abs() <= 1e-14 * s[0].abs() && (s[0] - s[2]).abs() <= 1e-14 * s[0].abs();
    if equal {
        let f = ratio * s[0] * s[0];
        return inertia.map(|i| i * f);
    }
    let diag = [ixx, iyy, izz];
    // Cylinder axis: the smallest diagonal entry, the first one on ties.
    let mut a = 0;
    for k in 1..3 {
        if diag[k] < diag[a] {
            a = k;
        }
    }
    let o = if a == 0 { 1 } else { 0 };
    let radius = (2.0 * diag[a] / mass).sqrt();
    let len_arg = 12.0 * (diag[o] - 0.25 * mass * radius * radius) / mass;
    let length = if len_arg > 0.0 { len_arg.sqrt() } else { 0.0 } * s[a];
    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
    let r2 = radius * s[b] * radius * s[c];
    let mut new_diag = [scaled_mass * (length * length / 12.0 + 0.25 * r2); 3];
    new_diag[a] = 0.5 * scaled_mass * r2;
    [
        new_diag[0],
        new_diag[1],
        new_diag[2],
        ixy * s[0] * s[1] * ratio,
        ixz * s[0] * s[2] * ratio,
        iyz * s[1] * s[2] * ratio,
    ]
}

fn mul(v: [f64; 3], s: &Vector3<f64>) -> [f64; 3] {
    [v[0] * s[0], v[1] * s[1], v[2] * s[2]]
}

impl ModelSpec {
    /// Returns a copy of the model scaled by `scale` (OpenSim's Scale-tool rules; see the
    /// module docs).
    ///
    /// # Errors
    /// Unknown bodies or non-positive factors in `scale`, or a model that does not compile.
    pub fn scaled(&self, scale: &ScaleSet) -> Result<ModelSpec, ModelError> {
        scale.validate(self)?;
        let before = self.compile()?;
        let mut data = Data::new(&before);
        let q0 = before.default_q();
        let v0 = vec![0.0; before.nv()];
        muscle_kinematics(&before, &mut data, q0.as_slice(), &v0);
        let lengths_before = data.mt_length.clone();

        let mut out = self.clone();
        // Bodies: centre of mass, inertia, mass.
        for b in &mut out.bodies {
            let s = scale.factors(&b.name);
            b.mass_center = mul(b.mass_center, &s);
            let mass = b.mass;
            if !scale.preserve_mass_distribution {
                b.mass *= (s[0] * s[1] * s[2]).abs();
            }
            b.inertia = scale_inertia(b.inertia, &s, mass, b.mass);
        }
        // Joints: offset frames by their body's factors, translations by the parent's.
        for j in &mut out.joints {
            let sp = scale.factors(&j.parent.body);
            let sc = scale.factors(&j.child.body);
            j.parent.translation = mul(j.parent.translation, &sp);
            j.child.translation = mul(j.child.translation, &sc);
            // Translations: multiplied by axis · s_parent (OpenSim leaves ground's joint alone).
            if j.parent.body != GROUND {
                for axis in &mut j.axes[3..] {
                    let factor = Vector3::from(axis.axis).dot(&sp);
                    axis.function.scale_by(factor);
                }
            }
        }
        // Muscle path points.
        for m in &mut out.muscles {
            for p in &mut m.path {
                let s = scale.factors(&p.body);
                match &mut p.kind {
                    PathPointKind::Fixed { location } | PathPointKind::Conditional { location, .. } => {
                        *location = mul(*location, &s);
                    }
                    PathPointKind::Moving { location } => {
                        for (k, c) in location.iter_mut().enumerate() {
                            c.function.scale_by(s[k]);
                        }
                    }
                }
            }
        }
        for c in &mut out.contact_points {
            c.location = mul(c.location, &scale.factors(&c.body));
        }
        // Wrap objects: the origin by its body's factors; a cylinder's radius by the mean
        // stretch of its local x and y axes, its length by its z axis's; an ellipsoid's
        // semi-axes by their axes' stretches; a sphere's radius by the mean factor; both of a
        // torus's radii by the mean stretch of its x and y axes (OpenSim's `extendScale`).
        for w in &mut out.wrap_objects {
            let s = scale.factors(&w.body);
            w.translation = mul(w.translation, &s);
            let r = crate::rotation::body_xyz(w.orientation);
            let stretch = |k: usize| Vector3::from(s).component_mul(&r.column(k).into_owned()).norm();
            match &mut w.shape {
                crate::spec::WrapShapeSpec::Cylinder { radius, length } => {
                    *radius *= 0.5 * (stretch(0) + stretch(1));
                    *length *= stretch(2);
                }
                crate::spec::WrapShapeSpec::Sphere { radius } => *radius *= (s[0] + s[1] + s[2]) / 3.0,
                crate::spec::WrapShapeSpec::Ellipsoid { radii } => {
                    for (k, r) in radii.iter_mut().enumerate() {
                        *r *= stretch(k);
                    }
                }
                crate::spec::WrapShapeSpec::Torus { inner_radius, outer_radius } => {
                    let xy = 0.5 * (stretch(0) + stretch(1));
                    *inner_radius *= xy;
                    *outer_radius *= xy;
                }
            }
        }
        // Total mass, summed in tree order as OpenSim does (it matters in the last bit).
        if let Some(target) = scale.final_mass {
            let tree_order = out.compile()?;
            let total: f64 = tree_order.bodies().iter().map(|b| b.mass).sum();
            if total > 0.0 {
                let ratio = target / total;
                for b in &mut out.bodies {
                    b.mass *= ratio;
                    b.inertia.iter_mut().for_each(|i| *i *= ratio);
                }
            }
        }
        // Fiber and tendon lengths follow the musculotendon length in the default pose.
        let after = out.compile()?;
        let mut data = Data::new(&after);
        muscle_kinematics(&after, &mut data, q0.as_slice(), &v0);
        for (k, m) in out.muscles.iter_mut().enumerate() {
            let ratio = data.mt_length[k] / lengths_before[k];
            m.optimal_fiber_length *= ratio;
            m.tendon_slack_length *= ratio;
        }
        Ok(out)
    }
}
