#![warn(missing_docs)]
//! # hzd-ndob
//!
//! Simulation and analysis of underactuated planar bipedal robots under hybrid-zero-dynamics
//! control with a hybrid nonlinear disturbance observer.
//!
//! The data flow is one way: [`model`] (robot description and its algorithms) → gait →
//! controller/observer → simulator (or [`runtime`]: the controller in someone else's loop) →
//! analysis → output.

pub mod analysis;
pub mod control;
pub mod disturbance;
pub mod gait;
pub mod input;
pub mod limits;
pub mod linalg;
pub mod model;
pub mod observer;
#[cfg(feature = "experiments")]
pub mod output;
pub mod plant;
pub mod runtime;
#[cfg(feature = "experiments")]
pub mod scenario;
pub mod sim;
#[cfg(feature = "experiments")]
pub mod sweep;
