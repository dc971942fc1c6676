//! Errors raised while loading or validating a robot model.

use thiserror::Error;

/// Everything that can be wrong with a robot model: each variant says which
/// file, link, joint or field is at fault, in words a user can act on.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    #[error("cannot read {path}: {reason}")]
    Io { path: String, reason: String },
    #[error("{path}: not a valid URDF: {reason}")]
    Urdf { path: String, reason: String },
    #[error("{path}: invalid biped description: {reason}")]
    Description { path: String, reason: String },
    #[error("unknown model '{0}': give a built-in name (rabbit, three-link) or a path to a .urdf or .toml file")]
    UnknownModel(String),
    #[error(
        "joint '{joint}' has type {kind}; only revolute, continuous and fixed joints are supported"
    )]
    UnsupportedJoint { joint: String, kind: String },
    #[error("joint '{joint}' has axis {axis:?}, not parallel to the pivot axis {pivot_axis:?} of joint '{pivot}': a planar model needs every revolute axis along ±y (motion in the x–z plane)")]
    NonParallelAxis {
        joint: String,
        axis: [f64; 3],
        pivot: String,
        pivot_axis: [f64; 3],
    },
    #[error("joint '{joint}': {reason}")]
    NonPlanar { joint: String, reason: String },
    #[error("the kinematic tree is not rooted at a single stance-foot pivot: {0}")]
    Root(String),
    #[error("link '{link}' has negative {what} ({value}); masses and inertias must be ≥ 0")]
    NegativeInertial {
        link: String,
        what: String,
        value: f64,
    },
    #[error("link '{link}': {what} is not a finite number")]
    NotFinite { link: String, what: String },
    #[error("total mass of the robot is {0} kg; it must be positive")]
    NonPositiveMass(f64),
    #[error("unknown frame '{name}' for {role}; frames are: {available}")]
    UnknownFrame {
        name: String,
        role: String,
        available: String,
    },
    #[error("mirror pair [{a}, {b}]: {reason}")]
    Mirror {
        a: String,
        b: String,
        reason: String,
    },
    #[error("the mass matrix M(q) is singular at q = {q:?}{hint}")]
    SingularMass { q: Vec<f64>, hint: String },
    #[error("the model has {0} joints; hzd-ndob supports planar bipeds with 2 to 7 joints")]
    UnsupportedSize(usize),
    #[error("{0}")]
    Invalid(String),
}
