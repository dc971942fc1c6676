//! Simulation: the project's own DOPRI5 integrator with events, and the hybrid walker.

pub mod ark;
pub mod noise;
pub mod ode;
pub mod walker;
