//! The nonlinear disturbance observer (eqs. 16–17) and its jump maps at impact (eq. 29).
//!
//! `ż = −L z + L (C q̇ + G − B u − p)`, `d̂ = z + p`, `p = X⁻¹ q̇`, `L = X⁻¹ M⁻¹`,
//! `X = (ε/ν2) I`. With `d̂ = z + p` this is `ż = X⁻¹ M⁻¹ (h − B u − d̂)`.
//!
//! [`Ndob`] holds the settings and the formulas; [`Observer`] is the component a simulation
//! runs: its state, its flow (with the stiff part an implicit integrator treats implicitly) and
//! its jump at an impact, whose maps live in [`jump`]. On a controller clock the observer is
//! [`DiscreteObserver`], (16)–(17) discretised over a sample period ([`discrete`]).

pub mod discrete;
mod flow;
mod interface;
pub mod jump;

pub use discrete::{DiscreteObserver, Discretization, SampleTerms};
pub use flow::Observer;
pub use interface::{FlowInput, FlowObserver, ObserverFamily, SampledObserver};
pub use jump::{ImpactContext, JumpMap};

use crate::gait::Gait;
use crate::model::{crba, hip_position, Data, MatN, Model, VecN};
use serde::Serialize;
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
/// Invalid observer settings.
pub enum ObserverError {
    #[error("observer ε = {0} must be positive")]
    /// ε is not a positive number.
    Epsilon(f64),
    #[error("ν2 = {0} must be positive")]
    /// ν2 is not a positive number.
    Nu2(f64),
    #[error("observer ε = {0} s is too large: an observer slower than {max:e} s estimates nothing in a run (and its error weighting makes the integrator crawl); ε must be ≤ {max:e}", max = MAX_EPS)]
    /// ε is above [`MAX_EPS`].
    TooSlow(f64),
}

/// The largest observer ε accepted, s. (At ε = 1e5 the paper's push run takes 14.7k
/// evaluations, at 0.1 26k; at 1e12 and beyond the evaluations exploded.)
pub const MAX_EPS: f64 = 1e6;

/// Observer settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ndob {
    /// ε of `X = (ε/ν2) I`: the estimate's time constant is at most ε.
    pub eps: f64,
    /// Upper bound of M's eigenvalues over the workspace.
    pub nu2: f64,
    /// What happens to the estimate at an impact.
    pub jump: JumpMap,
}

impl Ndob {
    /// Settings, checked (ε and ν2 positive).
    pub fn new(eps: f64, nu2: f64, jump: JumpMap) -> Result<Self, ObserverError> {
        if !(eps.is_finite() && eps > 0.0) {
            return Err(ObserverError::Epsilon(eps));
        }
        if eps > MAX_EPS {
            return Err(ObserverError::TooSlow(eps));
        }
        if !(nu2.is_finite() && nu2 > 0.0) {
            return Err(ObserverError::Nu2(nu2));
        }
        Ok(Ndob { eps, nu2, jump })
    }

    /// `X = x I` with `x = ε/ν2`.
    pub fn x(&self) -> f64 {
        self.eps / self.nu2
    }

    /// `p(q̇) = X⁻¹ q̇`.
    pub fn p<const N: usize>(&self, qd: &VecN<N>) -> VecN<N> {
        qd / self.x()
    }

    /// `d̂ = z + p(q̇)`.
    pub fn estimate<const N: usize>(&self, z: &VecN<N>, qd: &VecN<N>) -> VecN<N> {
        z + self.p(qd)
    }

    /// `z(0) = −p(q̇(0))`, so that `d̂(0) = 0`.
    pub fn initial_state<const N: usize>(&self, qd0: &VecN<N>) -> VecN<N> {
        -self.p(qd0)
    }

    /// `ż` given `M⁻¹`, `h`, the applied generalised input `B u` and `d̂`.
    pub fn rate<const N: usize>(
        &self,
        m_inv: &MatN<N>,
        h: &VecN<N>,
        bu: &VecN<N>,
        dhat: &VecN<N>,
    ) -> VecN<N> {
        m_inv * (h - bu - dhat) / self.x()
    }
}

/// The hybrid NDOB as an observer family: [`Observer`] in the flow, [`DiscreteObserver`] on a
/// clock.
impl<const N: usize> ObserverFamily<N> for Ndob {
    fn name(&self) -> &str {
        "hybrid NDOB"
    }

    fn flow(
        &self,
        model: &Model<N>,
        disturbances: &[crate::disturbance::Disturbance<N>],
        error_weight: f64,
    ) -> Box<dyn FlowObserver<N>> {
        Box::new(Observer::new(*self, error_weight, model, disturbances))
    }

    fn sampled(
        &self,
        model: &Model<N>,
        disturbances: &[crate::disturbance::Disturbance<N>],
        discretization: Discretization,
    ) -> Box<dyn SampledObserver<N>> {
        Box::new(DiscreteObserver::new(
            *self,
            discretization,
            model,
            disturbances,
        ))
    }
}

/// The estimate's norm beyond which an observer has diverged, N·m: 100 × the largest
/// gravitational torque the robot can exert about its stance foot (total weight × standing hip
/// height). The component and the simulator's controller clock both stop there.
pub fn divergence_bound<const N: usize>(model: &Model<N>) -> f64 {
    let reach = hip_position(model, &mut Data::new(model), &VecN::zeros())[1];
    100.0 * model.total_mass * 9.81 * reach.abs().max(0.1)
}

/// ν2: the largest eigenvalue of M over the gait's constraint surface (401 points from θ⁺ to θ⁻),
/// times 1.1 for the states the robot visits off the surface.
pub fn nu2_over_gait<const N: usize>(model: &Model<N>, gait: &Gait<N>) -> f64 {
    let mut data = Data::new(model);
    let mut best: f64 = 0.0;
    for i in 0..=400 {
        let th = gait.theta_plus + (gait.theta_minus - gait.theta_plus) * i as f64 / 400.0;
        let m = *crba(model, &mut data, &gait.q_of_theta(th));
        // Largest eigenvalue of a symmetric positive definite matrix by power iteration.
        let mut v = VecN::<N>::from_element(1.0);
        let mut lam = 0.0;
        for _ in 0..200 {
            let w = m * v;
            let nl = w.norm();
            v = w / nl;
            if (nl - lam).abs() < 1e-12 * nl {
                lam = nl;
                break;
            }
            lam = nl;
        }
        best = best.max(lam);
    }
    1.1 * best
}
