//! External loads: forces at points (measured ground reactions, any push) and elastic bands.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use sinew_model::BodyId;

/// A force applied at a point of a body, plus a free moment; everything in ground.
/// This is how measured ground reactions enter (OpenSim's `ExternalForce` with force, point
/// and torque expressed in ground).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointLoad {
    /// The body the load acts on.
    pub body: BodyId,
    /// Point of application in ground \[m\].
    pub point: Vector3<f64>,
    /// Force in ground \[N\].
    pub force: Vector3<f64>,
    /// Free moment in ground \[N·m\].
    pub torque: Vector3<f64>,
}

/// An elastic band from a ground anchor to a point on a body, tension only:
/// `f = −k (ℓ − ℓ₀) d/ℓ` when its length `ℓ = |p − anchor|` exceeds the rest length `ℓ₀`,
/// zero when slack. With `ℓ₀ = 0` this is the linear spring `−k (p − anchor)` of the method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElasticBand {
    /// Name of the body the band is tied to.
    pub body: String,
    /// Attachment point in the body frame \[m\].
    pub attachment: [f64; 3],
    /// Anchor in ground \[m\].
    pub anchor: [f64; 3],
    /// Stiffness k \[N/m\], > 0.
    pub stiffness: f64,
    /// Rest length ℓ₀ \[m\], ≥ 0.
    pub rest_length: f64,
}

/// A band resolved against a model (body id looked up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// Body.
    pub body: BodyId,
    /// Attachment in the body frame \[m\].
    pub attachment: Vector3<f64>,
    /// Anchor in ground \[m\].
    pub anchor: Vector3<f64>,
    /// Stiffness \[N/m\].
    pub stiffness: f64,
    /// Rest length \[m\].
    pub rest_length: f64,
}

impl Band {
    /// The band's force on the body \[N\] when the attachment is at `p` (ground).
    #[inline]
    #[must_use]
    pub fn force_at(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let d = p - self.anchor;
        let len = d.norm();
        if len <= self.rest_length || len == 0.0 {
            Vector3::zeros()
        } else {
            d * (-self.stiffness * (len - self.rest_length) / len)
        }
    }
}

/// The world a motion happens in: gravity and the external loads of one frame.
#[derive(Debug, Clone, Copy)]
pub struct Environment<'a> {
    /// Gravity in ground \[m/s²\] (any direction: tilted gravity is one of the paper's edits).
    pub gravity: Vector3<f64>,
    /// Point loads of this frame.
    pub loads: &'a [PointLoad],
    /// Elastic bands (their force follows from the pose).
    pub bands: &'a [Band],
}

impl<'a> Environment<'a> {
    /// Gravity only.
    #[must_use]
    pub fn gravity(gravity: Vector3<f64>) -> Self {
        Self { gravity, loads: &[], bands: &[] }
    }
}
