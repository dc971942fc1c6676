//! What a disturbance's settings can get wrong.

use thiserror::Error;

/// Invalid disturbance settings.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DisturbanceError {
    #[error("unknown frame '{name}' for the push; frames are: {available}")]
    /// A frame the model does not have.
    UnknownFrame {
        /// The name given.
        name: String,
        /// The model's frames, comma separated.
        available: String,
    },
    #[error("the profile jumps at t = {0} s, mid-step: the NDOB's assumption DH1 allows jumps only at impacts (use a ramp)")]
    /// A profile that jumps mid-step (at this time, s) with an observer.
    JumpsMidStep(f64),
    #[error("invalid profile: {0}")]
    /// A profile's numbers, in words.
    Profile(String),
    #[error("generalised disturbance has {got} entries; the model has {n} joints")]
    /// A generalised disturbance of the wrong length.
    Size {
        /// Entries given.
        got: usize,
        /// The model's joints.
        n: usize,
    },
}
