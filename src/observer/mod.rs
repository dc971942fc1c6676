//! The nonlinear disturbance observer (eqs. 16–17) and its jump maps at impact (eq. 29).
//!
//! `ż = −L z + L (C q̇ + G − B u − p)`, `d̂ = z + p`, `p = X⁻¹ q̇`, `L = X⁻¹ M⁻¹`,
//! `X = (ε/ν2) I`. With `d̂ = z + p` this is `ż = X⁻¹ M⁻¹ (h − B u − d̂)`.
//!
//! [`Ndob`] holds the settings and the formulas; [`Observer`] is the component a simulation
//! runs: its state, its flow (with the stiff part an implicit integrator treats implicitly) and
//! its jump at an impact, whose maps live in [`jump`]. On a controller clock the observer is
//! [`DiscreteObserver`], (16)–(17) discretised over a sample period ([`discrete`]). Beside it,
//! the generalized-momentum observer ([`momentum`]), the extended-state observer on the
//! outputs ([`eso`]), a Kalman filter with a random-walk disturbance ([`kalman`]) and, on a
//! clock only, an extended Kalman filter on `[q, q̇, d]` ([`ekf`]).

pub mod discrete;
pub mod ekf;
pub mod eso;
mod family;
mod first_order;
mod flow;
mod interface;
pub mod jump;
pub mod kalman;
pub mod momentum;
mod ndob;
pub mod registry;

pub use discrete::DiscreteObserver;
pub use ekf::{ExtendedKalmanFilter, SampledEkf};
pub use eso::{EsoFlow, EsoImpact, ExtendedStateObserver, SampledEso};
pub use first_order::{filter_gain, FirstOrderFilter, SampledFirstOrder};
pub use flow::Observer;
pub use interface::{
    Discretization, FlowInput, FlowObserver, Noisy, ObserverFamily, SampleTerms, SampledObserver,
};
pub use jump::{ImpactContext, JumpMap};
pub use kalman::{KalmanFilter, KalmanFlow, SampledKalman};
pub use momentum::{MomentumFlow, MomentumObserver, SampledMomentum};
pub use ndob::{divergence_bound, nu2_over_gait, Ndob, ObserverError, MAX_EPS};
pub use registry::{
    observer_names, register, EkfSettings, EsoSettings, KalmanSettings, MomentumSettings,
    NdobSettings, ObserverChoice, ObserverConfig, ObserverKind, StandardNdobSettings,
};
