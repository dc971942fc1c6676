//! What the closed loop computes at one state ([`LoopEval`]), and why it may not
//! ([`LoopError`]).

use crate::control::{ControlError, ControlTerms};
use crate::model::{DynamicsError, VecN};
use thiserror::Error;

/// Why the closed loop cannot be evaluated at a state.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LoopError {
    /// The controller's model (its mass or decoupling matrix) fails at the measured state.
    #[error(transparent)]
    Controller(#[from] ControlError),
    /// The plant's mass matrix (with model mismatch or sensor noise) fails at the true state.
    #[error("the plant's {0}")]
    Plant(DynamicsError),
    /// The observer's implicit stage fails (its matrix `M + (c/x) I` is not positive definite).
    #[error("the observer's stage: {0}")]
    ObserverStage(DynamicsError),
    /// The disturbance is not a finite number (its numbers overflow).
    #[error("the disturbance is not finite at t = {0} s (its numbers overflow)")]
    Disturbance(f64),
    /// The controller component of a controller clock cannot be built.
    #[error("the controller component: {0}")]
    Component(crate::runtime::RuntimeError),
    /// The observer has no continuous form and the run has no controller clock.
    #[error("the {0} runs on a controller clock only (it filters sampled measurements): give the run a controller rate")]
    ClockOnly(String),
}

/// Everything the closed loop computes at one state.
#[derive(Debug, Clone, Copy)]
pub struct LoopEval<const N: usize> {
    /// The plant's accelerations q̈.
    pub qdd: VecN<N>,
    /// The observer's rate (16), `ż = X⁻¹M⁻¹(h − Bu − d̂)` (zero without an observer).
    pub zdot: VecN<N>,
    /// The estimate's rate `d/dt d̂ = ż + X⁻¹q̈` (zero without an observer).
    pub dhat_dot: VecN<N>,
    /// Applied torques (first N−1 entries).
    pub u: VecN<N>,
    /// The true generalised disturbance d.
    pub d: VecN<N>,
    /// The estimate d̂ as the controller sees it (zero without an observer).
    pub dhat: VecN<N>,
    /// The nominal controller's terms at the measured state.
    pub terms: ControlTerms<N>,
}

impl<const N: usize> LoopEval<N> {
    /// All zeros: a buffer to evaluate into.
    pub fn zeroed() -> Self {
        LoopEval {
            qdd: VecN::<N>::zeros(),
            zdot: VecN::<N>::zeros(),
            dhat_dot: VecN::<N>::zeros(),
            u: VecN::<N>::zeros(),
            d: VecN::<N>::zeros(),
            dhat: VecN::<N>::zeros(),
            terms: ControlTerms::zeroed(),
        }
    }
}
