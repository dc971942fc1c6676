//! Analysis of simulated walking: the full-order Poincaré map of the closed loop; with the
//! `experiments` feature, the paper's experiment and push tolerance.

#[cfg(feature = "experiments")]
pub mod paper;
pub mod poincare;
#[cfg(feature = "experiments")]
pub mod tolerance;
