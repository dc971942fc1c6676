//! Analysis of simulated walking: the full-order Poincaré map of the closed loop, alone and
//! with its observer (Proposition 6); with the
//! `experiments` feature, the paper's experiment, push tolerance, the controller-rate study and
//! the input-to-state gain study (Theorem 1).

#[cfg(feature = "experiments")]
pub mod benchmark;
#[cfg(feature = "experiments")]
pub mod contrast;
pub mod extended;
#[cfg(feature = "experiments")]
pub mod ground;
#[cfg(feature = "experiments")]
mod ground_error;
#[cfg(feature = "experiments")]
pub mod iss;
#[cfg(feature = "experiments")]
pub mod paper;
pub mod poincare;
#[cfg(feature = "experiments")]
pub mod rate_study;
#[cfg(feature = "experiments")]
pub mod tolerance;
