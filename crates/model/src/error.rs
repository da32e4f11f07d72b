//! The model crate's error type.

use thiserror::Error;

/// What can go wrong when a [`ModelSpec`](crate::ModelSpec) is compiled, scaled or edited.
///
/// Each variant names the element (body, joint, coordinate, muscle, field) and says what to
/// check. Numeric failures are values, never panics.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ModelError {
    /// Two elements of the same kind share a name.
    #[error("duplicate {kind} name `{name}`: names must be unique within their kind")]
    DuplicateName {
        /// "body", "joint", "coordinate", "muscle" or "group".
        kind: &'static str,
        /// The repeated name.
        name: String,
    },
    /// A reference to an element that does not exist.
    #[error("{referrer}: unknown {kind} `{name}`")]
    UnknownReference {
        /// Which element holds the reference (e.g. "joint `knee_r`, parent frame").
        referrer: String,
        /// "body", "coordinate", "muscle", ...
        kind: &'static str,
        /// The name that was not found.
        name: String,
    },
    /// A numeric field is NaN/inf or outside its documented bounds.
    #[error("{element}: field `{field}` = {value} is invalid: {expected}")]
    InvalidValue {
        /// Which element (e.g. "muscle `soleus_r`").
        element: String,
        /// Field name (OpenSim's name where there is one).
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the field must satisfy.
        expected: &'static str,
    },
    /// The joints do not form a tree rooted at ground.
    #[error("joint topology: {reason}")]
    Topology {
        /// What is wrong (a body with two parent joints, a cycle, a body without joint).
        reason: String,
    },
    /// A spline function is malformed (too few knots, unsorted or mismatched x/y).
    #[error("{element}: spline invalid: {reason}")]
    InvalidFunction {
        /// Which element owns the function.
        element: String,
        /// What is wrong.
        reason: String,
    },
    /// A muscle path with fewer than two points, or other path problems.
    #[error("muscle `{muscle}`: {reason}")]
    InvalidPath {
        /// The muscle.
        muscle: String,
        /// What is wrong.
        reason: String,
    },
}
