//! A Kalman filter with a random-walk disturbance state (Kalman & Bucy, "New results in linear
//! filtering and prediction theory", J. Basic Eng. 83, 1961; the disturbance-augmented filter
//! of D. Simon, "Optimal State Estimation", Wiley 2006, §7.1 and §8.2).
//!
//! The disturbance is a random walk, `ḋ = w_d` with `E[w_d w_dᵀ] = q I δ`, measured through the
//! pinned dynamics' residual `y = M q̈ + h − B u = d + v` with `E[v vᵀ] = r I δ`. The filter is
//! linear with an isotropic covariance `P = p I`, so Kalman–Bucy's
//! `d/dt d̂ = (p/r)(y − d̂)`, `ṗ = q − p²/r`
//! has its gain in closed form. In the units of the steady state `√(qr)`, `π = p/√(qr)` obeys
//! `π̇ = λ (1 − π²)`, `λ = √(q/r) = 1/ε`: from `π₀` at `t₀`,
//! `π(t) = (π₀ + tanh λτ)/(1 + π₀ tanh λτ)`, `τ = t − t₀`, and the gain is `k = λ π`. So ε is the
//! steady state's time constant — the momentum observer's at the same ε — and the prior `π₀`
//! (the initial variance in units of the steady state's) makes the filter faster until it has
//! learned: `k(0) = π₀/ε`.
//!
//! **At an impact** the estimate is kept, `d̂⁺ = d̂⁻`, and its variance grows by the impact's
//! uncertainty: `π⁺ = π⁻ + impact_variance` (in the same units; 0 keeps it), since after the leg
//! swap the disturbance acts in other coordinates. The gain then rises at once and decays back
//! to `λ` on the Riccati curve.
//!
//! **On a clock** (period h) the discrete filter: predict `π ← π + λh`; measure
//! `w = M_{k−1} Δq̇/h + h(q_k, q̇_k) − B u` (the momentum observer's) with variance `1/(λh)` in
//! the same units; `K = π/(π + 1/(λh))`, `d̂ ← d̂ + K (w − d̂)`, `π ← (1 − K) π`. For `λh → 0` it
//! is the flow's filter.
//!
//! This is the linear filter on the disturbance alone, the dynamics giving its measurement; an
//! EKF on the whole state `[q, q̇, d]` would need a flow state beyond the one N-vector the
//! simulator integrates for an observer ([`FlowObserver`]).

use super::interface::{
    Discretization, FlowInput, FlowObserver, Noisy, SampleTerms, SampledObserver,
};
use super::{ImpactContext, ObserverFamily};
use crate::disturbance::Disturbance;
use crate::model::{DynamicsError, Model, VecN};

/// The Kalman filter's settings and formulas.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct KalmanFilter {
    /// ε = √(r/q), s: the steady state's time constant.
    pub eps: f64,
    /// π₀: the variance at the start, in units of the steady state's `√(qr)`.
    pub prior: f64,
    /// What an impact adds to the variance, in the same units.
    pub impact_variance: f64,
    /// ν2 (M's largest eigenvalue over the gait): only the error's scale in step-size control.
    pub nu2: f64,
}

impl KalmanFilter {
    /// The variance `τ` s after it was `pi0`, in units of the steady state (the Riccati curve).
    pub fn variance_after(&self, pi0: f64, tau: f64) -> f64 {
        let th = (tau.max(0.0) / self.eps).tanh();
        (pi0 + th) / (1.0 + pi0 * th)
    }
}

/// The Kalman filter in the simulator's flow: its settings, when its variance was last set and
/// to what (the start, then each impact), and the weight of its error in step-size control.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalmanFlow {
    /// Its settings.
    pub filter: KalmanFilter,
    /// `(t₀, π₀)`: the variance's last reset.
    pub since: (f64, f64),
    /// The weight of its error in step-size control.
    pub error_weight: f64,
}

impl KalmanFlow {
    /// The gain `k(t) = π(t)/ε`.
    #[inline]
    fn gain(&self, t: f64) -> f64 {
        let (t0, pi0) = self.since;
        self.filter.variance_after(pi0, t - t0) / self.filter.eps
    }
}

impl<const N: usize> FlowObserver<N> for KalmanFlow {
    /// `d/dt d̂ = k(t) (M q̈ + h − B u − d̂)`.
    #[inline]
    fn rates(&self, i: &FlowInput<N>, dhat: &VecN<N>) -> (VecN<N>, VecN<N>) {
        let rate = (i.m * i.qdd + i.h - i.bu - dhat) * self.gain(i.t);
        (rate, rate)
    }

    /// As the momentum observer's with its gain `k(t)` for `1/ε`: `k M n_q̇`.
    #[inline]
    fn noise_offset(&self, noise: &Noisy<N>) -> VecN<N> {
        noise.m * noise.qd * self.gain(noise.t)
    }

    /// As the NDOB's at the same ε.
    #[inline]
    fn error_scale(&self, velocity_scale: f64) -> f64 {
        self.error_weight * velocity_scale * self.filter.nu2 / self.filter.eps
    }

    /// `d̂⁺ = d̂⁻`; the variance grows by `impact_variance` at the impact.
    fn jump(&mut self, ctx: &mut ImpactContext<N>) -> Result<VecN<N>, DynamicsError> {
        let (t0, pi0) = self.since;
        let before = self.filter.variance_after(pi0, ctx.t - t0);
        self.since = (ctx.t, before + self.filter.impact_variance);
        Ok(ctx.dhat_minus)
    }

    fn box_clone(&self) -> Box<dyn FlowObserver<N>> {
        Box::new(*self)
    }
}

/// The Kalman filter on a controller clock: the discrete filter with its variance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledKalman<const N: usize> {
    /// Its settings.
    pub filter: KalmanFilter,
    dhat: VecN<N>,
    variance: f64,
    prev: Option<SampleTerms<N>>,
    before: (VecN<N>, f64, Option<SampleTerms<N>>),
}

impl<const N: usize> SampledKalman<N> {
    /// Starting at `d̂ = 0` with the prior variance.
    pub fn new(filter: KalmanFilter) -> Self {
        SampledKalman {
            filter,
            dhat: VecN::<N>::zeros(),
            variance: filter.prior,
            prev: None,
            before: (VecN::<N>::zeros(), filter.prior, None),
        }
    }

    /// The variance now, in units of the steady state's.
    pub fn variance(&self) -> f64 {
        self.variance
    }

    fn save(&mut self) {
        self.before = (self.dhat, self.variance, self.prev);
    }
}

impl<const N: usize> SampledObserver<N> for SampledKalman<N> {
    fn estimate(&self) -> VecN<N> {
        self.dhat
    }

    fn update(
        &mut self,
        h: f64,
        now: &SampleTerms<N>,
        bu: &VecN<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        self.save();
        if let Some(p) = self.prev.filter(|_| h > 0.0) {
            let w = p.m * (now.qd - p.qd) / h + now.h - bu;
            let lh = h / self.filter.eps;
            let predicted = self.variance + lh;
            let k = predicted / (predicted + 1.0 / lh);
            self.dhat += (w - self.dhat) * k;
            self.variance = (1.0 - k) * predicted;
        }
        self.prev = Some(*now);
        Ok(self.dhat)
    }

    /// The estimate and its variance are held; no measurement is taken.
    fn hold(&mut self, now: &SampleTerms<N>) {
        self.save();
        self.prev = Some(*now);
    }

    fn on_impact(
        &mut self,
        _ctx: &mut ImpactContext<N>,
        now: &SampleTerms<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        self.save();
        self.variance += self.filter.impact_variance;
        self.prev = Some(*now);
        Ok(self.dhat)
    }

    fn revert(&mut self) {
        (self.dhat, self.variance, self.prev) = self.before;
    }

    fn box_clone(&self) -> Box<dyn SampledObserver<N>> {
        Box::new(*self)
    }
}

impl<const N: usize> ObserverFamily<N> for KalmanFilter {
    fn name(&self) -> &str {
        "Kalman filter"
    }

    fn flow(
        &self,
        _model: &Model<N>,
        _disturbances: &[Disturbance<N>],
        error_weight: f64,
    ) -> Option<Box<dyn FlowObserver<N>>> {
        Some(Box::new(KalmanFlow {
            filter: *self,
            since: (0.0, self.prior),
            error_weight,
        }))
    }

    /// One discrete filter (the discretisation setting does not apply).
    fn sampled(
        &self,
        _model: &Model<N>,
        _disturbances: &[Disturbance<N>],
        _discretization: Discretization,
    ) -> Box<dyn SampledObserver<N>> {
        Box::new(SampledKalman::new(*self))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::MatN;

    fn filter(prior: f64) -> KalmanFilter {
        KalmanFilter {
            eps: 0.1,
            prior,
            impact_variance: 5.0,
            nu2: 1.0,
        }
    }

    /// The Riccati curve solves `π̇ = (1 − π²)/ε` (central differences) and tends to 1.
    #[test]
    fn the_variance_follows_the_riccati_equation_to_the_steady_state() {
        let f = filter(10.0);
        assert_eq!(f.variance_after(10.0, 0.0), 10.0);
        for tau in [0.001, 0.01, 0.05, 0.2] {
            let dt = 1e-6;
            let slope =
                (f.variance_after(10.0, tau + dt) - f.variance_after(10.0, tau - dt)) / (2.0 * dt);
            let pi = f.variance_after(10.0, tau);
            assert!(
                (slope - (1.0 - pi * pi) / f.eps).abs() < 1e-5 * slope.abs(),
                "τ = {tau}"
            );
        }
        assert!((f.variance_after(10.0, 5.0) - 1.0).abs() < 1e-12);
        assert!((f.variance_after(0.0, 5.0) - 1.0).abs() < 1e-12);
    }

    /// With a constant measurement the discrete filter at a short period is the flow's:
    /// variance on the Riccati curve and `d̂ = w (1 − 1/(cosh λt + π₀ sinh λt))`; an impact
    /// keeps `d̂` and adds `impact_variance`; revert undoes the last call.
    #[test]
    fn the_sampled_filter_at_a_short_period_is_the_flows_and_an_impact_adds_variance() {
        let f = filter(10.0);
        let mut s = SampledKalman::<3>::new(f);
        let (m, w) = (MatN::<3>::identity(), VecN::<3>::new(2.0, -1.0, 0.5));
        let terms = SampleTerms {
            q: VecN::<3>::zeros(),
            qd: VecN::<3>::zeros(),
            m,
            h: w,
            m_inv: m,
        };
        let (h, n) = (1e-5, 20_000);
        for _ in 0..=n {
            s.update(h, &terms, &VecN::<3>::zeros()).unwrap();
        }
        let t = n as f64 * h;
        let want_pi = f.variance_after(10.0, t);
        assert!(
            (s.variance() - want_pi).abs() < 1e-3 * want_pi,
            "{} against {want_pi}",
            s.variance()
        );
        let l = t / f.eps;
        let want = w * (1.0 - 1.0 / (l.cosh() + 10.0 * l.sinh()));
        assert!(
            (s.estimate() - want).amax() < 1e-3,
            "{:?} against {want:?}",
            s.estimate()
        );
        let (before, pi) = (s.estimate(), s.variance());
        let crate::model::AnyModel::N3(model) = crate::model::AnyModel::load("three-link").unwrap()
        else {
            panic!("three joints")
        };
        let mut data = crate::model::Data::new(&model);
        let mut ctx = ImpactContext {
            t,
            model: &model,
            data: &mut data,
            q_minus: VecN::<3>::zeros(),
            qd_minus: VecN::<3>::zeros(),
            q_plus: VecN::<3>::zeros(),
            qd_plus: VecN::<3>::zeros(),
            dhat_minus: before,
        };
        assert_eq!(s.on_impact(&mut ctx, &terms).unwrap(), before);
        assert!((s.variance() - (pi + 5.0)).abs() < 1e-12);
        s.revert();
        assert_eq!((s.estimate(), s.variance()), (before, pi));
    }
}
