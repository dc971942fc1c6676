//! Simulation: the project's own integrators behind one [`Stepper`] trait (DOPRI5 with events,
//! and the implicit–explicit ARK5(4) for the stiff observer), and the hybrid walker.
//!
//! One concept a file: [`config`] what a run is asked to do, `closed_loop` the right-hand
//! side, `touchdown` the switching surface and the jump, [`falls`] the located falls,
//! [`record`] what a run records, `sampled` the controller on a clock, `hybrid` the loop that
//! orchestrates them.

pub mod ark;
mod closed_loop;
pub mod config;
mod eval;
mod fall;
pub mod falls;
mod hybrid;
mod integration;
pub mod noise;
pub mod ode;
pub mod record;
mod sampled;
pub mod stats;
pub mod stepper;
mod tally;
mod touchdown;

pub use closed_loop::closed_loop_eval;
pub use config::{
    ClockError, Compensation, ConfigError, ControllerClock, ImpactDetection, Integrator,
    LoopConfig, SimSettings, MAX_SAMPLES, OBSERVER_ERROR_WEIGHT,
};
pub use eval::{LoopError, LoopEval};
pub use fall::Fall;
pub use hybrid::{simulate, simulate_from, simulate_loop, Start};
pub use record::{ImpactRecord, Sample, SimResult};
pub use stats::{RunIntegrals, RunStats, RunSummary};
pub use stepper::{SplitSystem, Stepper};
