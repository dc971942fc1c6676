//! Analysis of simulated walking: the full-order Poincaré map of the closed loop.

pub mod paper;
pub mod poincare;
pub mod tolerance;
