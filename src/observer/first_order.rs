//! An observer that is a first-order filter on a controller clock: `d̂_k = w_k + G (d̂_{k−1} −
//! w_k)`, with `w_k` what the observer reads from two samples and `G` the discretisation's
//! factor over the period. The generalized-momentum observer ([`super::momentum`]) filters the
//! momentum's residual `w`, the extended-state observer ([`super::eso`]) its projection
//! `B Π_d w`; each says what it filters and what it does at an impact ([`FirstOrderFilter`]),
//! and [`SampledFirstOrder`] keeps the state, holds, jumps and reverts for both.

use super::interface::{Discretization, SampleTerms, SampledObserver};
use super::ImpactContext;
use crate::model::{DynamicsError, VecN};
use std::fmt::Debug;

/// What a first-order observer on a clock filters and its rule at an impact.
pub trait FirstOrderFilter<const N: usize>: Debug + Clone + Send + Sync + 'static {
    /// ε, s: the filter's time constant.
    fn eps(&self) -> f64;

    /// The filter's input over the period `h` from the sample `prev` to `now`, with `bu`
    /// applied over it.
    fn input(
        &self,
        prev: &SampleTerms<N>,
        now: &SampleTerms<N>,
        bu: &VecN<N>,
        h: f64,
    ) -> Result<VecN<N>, DynamicsError>;

    /// The estimate just after an impact, `ctx.dhat_minus` holding the one before it.
    fn impact_jump(&self, ctx: &mut ImpactContext<N>) -> VecN<N>;
}

/// The factor `G` by which a first-order filter `ẋ = (w − x)/ε` with `w` frozen over a period
/// keeps `x − w` over it, `a = h/ε`: `1 − a` (Euler), `1/(1 + a)` (backward Euler), `e^{−a}`
/// (exact).
pub fn filter_gain(discretization: Discretization, a: f64) -> f64 {
    match discretization {
        Discretization::Euler => 1.0 - a,
        Discretization::BackwardEuler => 1.0 / (1.0 + a),
        Discretization::Exact => (-a).exp(),
    }
}

/// A first-order observer on a controller clock: its settings, the discretisation, and its
/// state (the estimate and the last sample).
#[derive(Debug, Clone, PartialEq)]
pub struct SampledFirstOrder<const N: usize, O> {
    /// Its settings.
    pub observer: O,
    /// The discretisation.
    pub discretization: Discretization,
    dhat: VecN<N>,
    prev: Option<SampleTerms<N>>,
    before: (VecN<N>, Option<SampleTerms<N>>),
}

impl<const N: usize, O> SampledFirstOrder<N, O> {
    /// Starting at `d̂ = 0`.
    pub fn new(observer: O, discretization: Discretization) -> Self {
        SampledFirstOrder {
            observer,
            discretization,
            dhat: VecN::<N>::zeros(),
            prev: None,
            before: (VecN::<N>::zeros(), None),
        }
    }
}

impl<const N: usize, O: FirstOrderFilter<N>> SampledObserver<N> for SampledFirstOrder<N, O> {
    fn estimate(&self) -> VecN<N> {
        self.dhat
    }

    fn update(
        &mut self,
        h: f64,
        now: &SampleTerms<N>,
        bu: &VecN<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        self.before = (self.dhat, self.prev);
        if let Some(p) = self.prev.filter(|_| h > 0.0) {
            let w = self.observer.input(&p, now, bu, h)?;
            let g = filter_gain(self.discretization, h / self.observer.eps());
            self.dhat = w + (self.dhat - w) * g;
        }
        self.prev = Some(*now);
        Ok(self.dhat)
    }

    fn hold(&mut self, now: &SampleTerms<N>) {
        self.before = (self.dhat, self.prev);
        self.prev = Some(*now);
    }

    fn on_impact(
        &mut self,
        ctx: &mut ImpactContext<N>,
        now: &SampleTerms<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        self.before = (self.dhat, self.prev);
        ctx.dhat_minus = self.dhat;
        self.dhat = self.observer.impact_jump(ctx);
        self.prev = Some(*now);
        Ok(self.dhat)
    }

    fn revert(&mut self) {
        (self.dhat, self.prev) = self.before;
    }

    fn box_clone(&self) -> Box<dyn SampledObserver<N>> {
        Box::new(self.clone())
    }
}
