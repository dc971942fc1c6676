//! The generalized-momentum observer (De Luca & Mattone, "Actuator failure detection and
//! isolation using generalized momenta", ICRA 2003; De Luca, Albu-Schäffer, Haddadin &
//! Hirzinger, IROS 2006; the survey of Haddadin, De Luca & Albu-Schäffer, IEEE T-RO 33(6),
//! 2017, §IV): the residual on the momentum `p = M(q) q̇`,
//!
//! `r(t) = K_O [p(t) − p(t₀) − ∫_{t₀}^t (B u + Cᵀ(q, q̇) q̇ − G(q) + r) ds]`,
//!
//! which, because `ṗ = B u + d + Cᵀq̇ − G` (the skew symmetry of `Ṁ − 2C`), obeys `ṙ = K_O (d − r)`:
//! a first-order filter of the disturbance with one gain on every joint, where the NDOB's
//! `ė = −X⁻¹M⁻¹ e` weighs joints by the inertia. Here `K_O = I/ε` and `d̂ = r`.
//!
//! **At an impact** the momentum jumps by the impulse, `p⁺ − p⁻ = M(q⁺) q̇⁺ − M(q⁻) q̇⁻` (in the
//! relabelled coordinates after it), which the integral would read as a disturbance of infinite
//! size: the residual jumps by `K_O (p⁺ − p⁻)`. The reset restarts the integral at the impact
//! (`t₀ := t⁺` with its value carried), so that `r⁺ = r⁻` — the rule the paper's (29) gives the
//! NDOB. `reset = false` keeps the jump, as an implementation without the reset would.
//!
//! **On a clock** the momentum's difference over a period is `M_k q̇_k − M_{k−1} q̇_{k−1}`; with
//! `Ṁ q̇ ≈ (M_k − M_{k−1}) q̇_k / h` the residual then filters
//! `w = M_{k−1} Δq̇ / h + h(q_k, q̇_k) − B u` (no acceleration is measured), and
//! `d̂_k = w + G (d̂_{k−1} − w)` with `G` = `1 − h/ε` (Euler), `1/(1 + h/ε)` (backward Euler) or
//! `exp(−h/ε)` (exact for frozen `w`).

use super::first_order::{FirstOrderFilter, SampledFirstOrder};
use super::interface::{
    Discretization, FlowInput, FlowObserver, Noisy, SampleTerms, SampledObserver,
};
use super::{ImpactContext, ObserverFamily};
use crate::disturbance::Disturbance;
use crate::model::{crba, DynamicsError, MatN, Model, VecN};

/// The generalized-momentum observer's settings and formulas.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MomentumObserver {
    /// ε = 1/K_O, s: the residual's time constant on every joint.
    pub eps: f64,
    /// Restart the residual's integral at an impact (`r⁺ = r⁻`).
    pub reset: bool,
    /// ν2 (M's largest eigenvalue over the gait): only the error's scale in step-size control.
    pub nu2: f64,
}

/// The momentum observer in the simulator's flow: its settings and the weight of its error in
/// step-size control (as the NDOB's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MomentumFlow {
    /// Its settings.
    pub observer: MomentumObserver,
    /// The weight of its error in step-size control.
    pub error_weight: f64,
}

impl MomentumObserver {
    /// The residual just after an impact: `r⁻`, or with `reset = false`
    /// `r⁻ + (M(q⁺) q̇⁺ − M(q⁻) q̇⁻)/ε`.
    pub fn impact_jump<const N: usize>(&self, ctx: &mut ImpactContext<N>) -> VecN<N> {
        if self.reset {
            return ctx.dhat_minus;
        }
        let p_minus = *crba(ctx.model, ctx.data, &ctx.q_minus) * ctx.qd_minus;
        let p_plus = *crba(ctx.model, ctx.data, &ctx.q_plus) * ctx.qd_plus;
        ctx.dhat_minus + (p_plus - p_minus) / self.eps
    }
}

impl<const N: usize> FlowObserver<N> for MomentumFlow {
    /// `ṙ = (d − r)/ε` with `d = M q̈ + h − B u` the disturbance the motion implies.
    #[inline]
    fn rates(&self, i: &FlowInput<N>, dhat: &VecN<N>) -> (VecN<N>, VecN<N>) {
        let rate = (i.m * i.qdd + i.h - i.bu - dhat) / self.observer.eps;
        (rate, rate)
    }

    /// `K_O M(q) n_q̇ = M n_q̇/ε`: the residual is formed from the measured momentum.
    #[inline]
    fn noise_offset(&self, noise: &Noisy<N>) -> VecN<N> {
        noise.m * noise.qd / self.observer.eps
    }

    fn is_stiff(&self) -> bool {
        true
    }

    /// `−ẽ/ε`.
    #[inline]
    fn stiff(&self, _m_inv: &MatN<N>, err: &VecN<N>) -> VecN<N> {
        -err / self.observer.eps
    }

    /// `v = r − (c/ε) v`.
    #[inline]
    fn solve_stage(&self, _m: &MatN<N>, c: f64, r: &VecN<N>) -> Result<VecN<N>, DynamicsError> {
        Ok(r / (1.0 + c / self.observer.eps))
    }

    /// As the NDOB's at the same ε: an error `ẽ` moves the velocities by about `ε ẽ/ν2`.
    #[inline]
    fn error_scale(&self, velocity_scale: f64) -> f64 {
        self.error_weight * velocity_scale * self.observer.nu2 / self.observer.eps
    }

    fn jump(&mut self, ctx: &mut ImpactContext<N>) -> Result<VecN<N>, DynamicsError> {
        Ok(self.observer.impact_jump(ctx))
    }

    fn box_clone(&self) -> Box<dyn FlowObserver<N>> {
        Box::new(*self)
    }
}

/// The momentum observer on a controller clock.
pub type SampledMomentum<const N: usize> = SampledFirstOrder<N, MomentumObserver>;

impl<const N: usize> FirstOrderFilter<N> for MomentumObserver {
    fn eps(&self) -> f64 {
        self.eps
    }

    /// `w = M_{k−1} Δq̇/h + h(q_k, q̇_k) − B u`.
    fn input(
        &self,
        prev: &SampleTerms<N>,
        now: &SampleTerms<N>,
        bu: &VecN<N>,
        h: f64,
    ) -> Result<VecN<N>, DynamicsError> {
        Ok(prev.m * (now.qd - prev.qd) / h + now.h - bu)
    }

    fn impact_jump(&self, ctx: &mut ImpactContext<N>) -> VecN<N> {
        MomentumObserver::impact_jump(self, ctx)
    }
}

impl<const N: usize> ObserverFamily<N> for MomentumObserver {
    fn name(&self) -> &str {
        "generalized-momentum observer"
    }

    fn flow(
        &self,
        _model: &Model<N>,
        _disturbances: &[Disturbance<N>],
        error_weight: f64,
    ) -> Option<Box<dyn FlowObserver<N>>> {
        Some(Box::new(MomentumFlow {
            observer: *self,
            error_weight,
        }))
    }

    fn sampled(
        &self,
        _model: &Model<N>,
        _disturbances: &[Disturbance<N>],
        discretization: Discretization,
    ) -> Box<dyn SampledObserver<N>> {
        Box::new(SampledMomentum::new(*self, discretization))
    }
}
