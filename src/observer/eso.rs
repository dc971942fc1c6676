//! The linear extended-state observer on the output dynamics (Han, "From PID to active
//! disturbance rejection control", IEEE T-IE 56(3), 2009; the bandwidth parameterisation of
//! Gao, "Scaling and bandwidth-parameterization based controller tuning", ACC 2003; in
//! input–output linearising designs, Freidovich & Khalil, "Performance recovery of
//! feedback-linearization-based designs", IEEE T-AC 53(10), 2008).
//!
//! The outputs obey `ÿ = L_f²h + A(q) u + f` (eq. 20 with the disturbance), where the "total
//! disturbance" `f = ∂h/∂q M⁻¹ d` is all the outputs feel of `d` (and of the model's error).
//! The observer estimates `f` in the space of the N−1 outputs, not `d` in the joints': it
//! knows nothing of what `d` does to the zero dynamics. With `ẏ` measured (q and q̇ are), its
//! reduced order is one filter per output channel of bandwidth `ω_o = 1/ε`:
//! `f̂ = ξ + ω_o ẏ`, `ξ̇ = −ω_o ξ − ω_o (ω_o ẏ + L_f²h + A u)`, so `d/dt f̂ = ω_o (f − f̂)`.
//!
//! The state kept is the input-equivalent disturbance `τ̂ = A⁻¹ f̂`: the torques that cancel
//! it, `u = u_n − τ̂`, which is the ideal compensation `Π_d d` once `τ̂` has converged. Its rate
//! is `d/dt τ̂ = ω_o (Π_d(q) (M q̈ + h − B u) − τ̂)` — `A⁻¹` inside the filter, so that a
//! constant `Π_d d` is tracked without lag. It hands the control law (25) the matched
//! generalised force `d̂ = B τ̂` (zero on the unactuated joint), for which `Π_d(q) B = I` gives
//! back `Π_d d̂ = τ̂` at every `q`. So its `d̂` is not an estimate of `d`: only `Π_d (d̂ − d)`,
//! the compensation's error, measures it.
//!
//! **At an impact** the channels are the outputs, defined by the legs' roles, so they carry
//! through the relabelling: `at_impact = "hold"` keeps `τ̂⁺ = τ̂⁻` (ADRC's continuous state), the
//! compensation torques continuous, although `Π_d d` itself jumps (the disturbance acts on other
//! joints in the new labelling): the output-space estimate cannot map through the impact,
//! because it does not know `d`. `at_impact = "zero"` restarts it at `τ̂⁺ = 0`.
//!
//! **On a clock** it filters `Π_d(q_k) w` with the momentum observer's `w` (see
//! [`super::momentum`]): `τ̂_k = τ_k + G (τ̂_{k−1} − τ_k)`, the same `G`.

use super::first_order::{FirstOrderFilter, SampledFirstOrder};
use super::interface::{
    Discretization, FlowInput, FlowObserver, Noisy, SampleTerms, SampledObserver,
};
use super::{ImpactContext, ObserverFamily};
use crate::control::{project_at, ControlTerms};
use crate::disturbance::Disturbance;
use crate::gait::Gait;
use crate::model::{DynamicsError, MatN, Model, VecN};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// What the extended-state observer does at an impact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EsoImpact {
    /// Keep the estimate per output channel: `τ̂⁺ = τ̂⁻`.
    #[default]
    Hold,
    /// Restart it: `τ̂⁺ = 0`.
    Zero,
}

/// The extended-state observer's settings and formulas, on one gait (whose outputs it lives
/// in).
#[derive(Debug, Clone, PartialEq)]
pub struct ExtendedStateObserver<const N: usize> {
    /// ε = 1/ω_o, s: each channel's time constant.
    pub eps: f64,
    /// Its rule at an impact.
    pub impact: EsoImpact,
    /// ν2 (M's largest eigenvalue over the gait): only the error's scale in step-size control.
    pub nu2: f64,
    /// The gait whose outputs it observes (the controller's).
    pub gait: Arc<Gait<N>>,
}

impl<const N: usize> ExtendedStateObserver<N> {
    /// The input-equivalent disturbance a generalised force `w` gives at `q`: `Π_d(q) w` as the
    /// matched `B Π_d(q) w`. Where `A` is singular (the controller fails there too) `None`.
    #[inline]
    fn matched(&self, q: &VecN<N>, m_inv: &MatN<N>, w: &VecN<N>) -> Option<VecN<N>> {
        project_at(&self.gait, q, m_inv, w)
            .ok()
            .map(|tau| ControlTerms::actuate(&tau))
    }

    /// The estimate just after an impact.
    fn impact_jump(&self, dhat_minus: &VecN<N>) -> VecN<N> {
        match self.impact {
            EsoImpact::Hold => *dhat_minus,
            EsoImpact::Zero => VecN::<N>::zeros(),
        }
    }
}

/// The extended-state observer in the simulator's flow.
#[derive(Debug, Clone)]
pub struct EsoFlow<const N: usize> {
    /// Its settings.
    pub observer: ExtendedStateObserver<N>,
    /// The weight of its error in step-size control.
    pub error_weight: f64,
}

impl<const N: usize> FlowObserver<N> for EsoFlow<N> {
    /// `d/dt d̂ = B ω_o (Π_d(q)(M q̈ + h − B u) − τ̂)`, with the controller's `Π_d` at the
    /// measured state (its decoupling matrix is regular there, or the controller has stopped
    /// the run).
    #[inline]
    fn rates(&self, i: &FlowInput<N>, dhat: &VecN<N>) -> (VecN<N>, VecN<N>) {
        let w = i.m * i.qdd + i.h - i.bu;
        let target = ControlTerms::actuate(&i.terms.project(&w));
        let rate = (target - dhat) / self.observer.eps;
        (rate, rate)
    }

    /// `f̂ = ξ + ω_o ẏ` is formed from the measured `ẏ = ∂h/∂q q̇`: `τ̂` moves by
    /// `ω_o A⁻¹ ∂h/∂q n_q̇ = Π_d(q) M n_q̇/ε`, as `d̂ = B τ̂`.
    #[inline]
    fn noise_offset(&self, noise: &Noisy<N>) -> VecN<N> {
        let w = noise.m * noise.qd / self.observer.eps;
        ControlTerms::actuate(&noise.terms.project(&w))
    }

    /// As the NDOB's at the same ε (see [`super::MomentumFlow`]).
    #[inline]
    fn error_scale(&self, velocity_scale: f64) -> f64 {
        self.error_weight * velocity_scale * self.observer.nu2 / self.observer.eps
    }

    fn jump(&mut self, ctx: &mut ImpactContext<N>) -> Result<VecN<N>, DynamicsError> {
        Ok(self.observer.impact_jump(&ctx.dhat_minus))
    }

    fn box_clone(&self) -> Box<dyn FlowObserver<N>> {
        Box::new(self.clone())
    }
}

/// The extended-state observer on a controller clock.
pub type SampledEso<const N: usize> = SampledFirstOrder<N, ExtendedStateObserver<N>>;

impl<const N: usize> FirstOrderFilter<N> for ExtendedStateObserver<N> {
    fn eps(&self) -> f64 {
        self.eps
    }

    /// `B Π_d(q_k) w` with the momentum observer's `w`.
    fn input(
        &self,
        prev: &SampleTerms<N>,
        now: &SampleTerms<N>,
        bu: &VecN<N>,
        h: f64,
    ) -> Result<VecN<N>, DynamicsError> {
        let w = prev.m * (now.qd - prev.qd) / h + now.h - bu;
        self.matched(&now.q, &now.m_inv, &w)
            .ok_or(DynamicsError::SingularDecoupling)
    }

    fn impact_jump(&self, ctx: &mut ImpactContext<N>) -> VecN<N> {
        ExtendedStateObserver::impact_jump(self, &ctx.dhat_minus)
    }
}

impl<const N: usize> ObserverFamily<N> for ExtendedStateObserver<N> {
    fn name(&self) -> &str {
        "extended-state observer"
    }

    fn flow(
        &self,
        _model: &Model<N>,
        _disturbances: &[Disturbance<N>],
        error_weight: f64,
    ) -> Option<Box<dyn FlowObserver<N>>> {
        Some(Box::new(EsoFlow {
            observer: self.clone(),
            error_weight,
        }))
    }

    fn sampled(
        &self,
        _model: &Model<N>,
        _disturbances: &[Disturbance<N>],
        discretization: Discretization,
    ) -> Box<dyn SampledObserver<N>> {
        Box::new(SampledEso::new(self.clone(), discretization))
    }
}
