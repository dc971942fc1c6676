//! Why a ground to predict push margins on ([`super::ground::GroundChoice`]) is refused.

use thiserror::Error;

/// Why a ground could not be read.
#[derive(Debug, Error, PartialEq)]
pub enum GroundError {
    /// Neither a built-in name nor a file.
    #[error("ground '{given}': not a built-in ground (rigid, mujoco, mujoco-<time constant s>, e.g. mujoco-0.005) nor a file")]
    Unknown {
        /// What was given.
        given: String,
    },
    /// `mujoco-<τ>` with a time constant out of range.
    #[error("ground '{given}': the contact time constant must be a number of seconds in [{min}, {max}] (MuJoCo's solref[0]; its default is 0.02)")]
    TimeConstant {
        /// What was given.
        given: String,
        /// Smallest allowed, s (twice MuJoCo's step).
        min: f64,
        /// Largest allowed, s.
        max: f64,
    },
    /// A ground file that cannot be read or is not a `[plant]` table.
    #[error("ground file {path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What is wrong, in words (its place, never its content).
        message: String,
    },
}
