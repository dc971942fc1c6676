//! The observer interface: what any disturbance observer supplies to the hybrid system, in its
//! two forms — the flow the simulator integrates ([`FlowObserver`]) and the discrete update on a
//! controller clock ([`SampledObserver`]) — and the family that builds both from its settings
//! ([`ObserverFamily`]). The hybrid NDOB ([`Ndob`](super::Ndob): [`Observer`](super::Observer)
//! and [`DiscreteObserver`](super::DiscreteObserver)) is one implementation.
//!
//! The control law (25) compensates `Π_d d̂` with whatever estimate the observer hands it; what
//! happens to the estimate at an impact is the observer's own rule (its jump map, or a hold in
//! the component).
//!
//! **The state in the simulator.** The simulator integrates the estimate's error
//! `ẽ = d̂ − d(t, q)` in place of the observer's own variable (for the NDOB `z`; see
//! [`Observer`](super::Observer)): an exact change of variables for every observer whose state
//! is one N-vector that determines `d̂` (the NDOB's `z`, a momentum observer's residual), which
//! keeps the integrator's error control on what matters, the estimation error. An observer's
//! flow therefore gives `d/dt d̂`; the simulator subtracts `ḋ`, which it knows because it
//! applies `d`. An observer never sees `d` itself.

use super::jump::ImpactContext;
use crate::control::ControlTerms;
use crate::disturbance::Disturbance;
use crate::model::{DynamicsError, MatN, Model, VecN};
use serde::{Deserialize, Serialize};
use std::fmt::Debug;

/// One sample's measurement and the controller model's dynamics there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleTerms<const N: usize> {
    /// Measured positions.
    pub q: VecN<N>,
    /// Measured velocities.
    pub qd: VecN<N>,
    /// `M(q)` of the controller's model at the measured q.
    pub m: MatN<N>,
    /// `h(q, q̇) = C q̇ + G`.
    pub h: VecN<N>,
    /// `M⁻¹`.
    pub m_inv: MatN<N>,
}

/// How the observer is discretised on a controller clock (see the module's table).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Discretization {
    /// Forward Euler of (16)–(17): `G = I − hL`, stable only for `h < 2 x λ_min(M)`.
    Euler,
    /// Backward Euler: `G = (I + hL)⁻¹` with `M`, `h` at the period's end; stable at any `h`.
    BackwardEuler,
    /// The exponential update `G = exp(−hL)` (exact for frozen M, h, Bu and linear q̇; M, h at
    /// the period's end); stable at any `h`.
    #[default]
    Exact,
}

impl Discretization {
    /// The file's word for it.
    pub fn name(self) -> &'static str {
        match self {
            Discretization::Euler => "euler",
            Discretization::BackwardEuler => "backward_euler",
            Discretization::Exact => "exact",
        }
    }
}

/// What an observer's flow sees at one instant besides its own estimate: the measured state,
/// the controller model's dynamics there, the applied input and the resulting motion.
#[derive(Debug, Clone, Copy)]
pub struct FlowInput<'a, const N: usize> {
    /// The time, s.
    pub t: f64,
    /// The measured positions.
    pub q: &'a VecN<N>,
    /// The measured velocities.
    pub qd: &'a VecN<N>,
    /// `M(q)` of the controller's model at the measured q.
    pub m: &'a MatN<N>,
    /// `M⁻¹`.
    pub m_inv: &'a MatN<N>,
    /// `h(q, q̇) = C q̇ + G` of the controller's model at the measured state.
    pub h: &'a VecN<N>,
    /// The applied generalised input `B u`.
    pub bu: &'a VecN<N>,
    /// The plant's accelerations `q̈` (what differentiating the measured `q̇` gives).
    pub qdd: &'a VecN<N>,
    /// The controller's terms at the measured state (its `Π_d`: [`ControlTerms::project`]).
    pub terms: &'a ControlTerms<N>,
}

/// Velocity-measurement noise as an observer's flow sees it: the noise, and the measured
/// positions with the controller model's `M` and `M⁻¹` there.
#[derive(Debug, Clone, Copy)]
pub struct Noisy<'a, const N: usize> {
    /// The time, s.
    pub t: f64,
    /// The noise on the velocities `n_q̇`.
    pub qd: &'a VecN<N>,
    /// The measured positions.
    pub q: &'a VecN<N>,
    /// `M(q)` of the controller's model at them.
    pub m: &'a MatN<N>,
    /// `M⁻¹`.
    pub m_inv: &'a MatN<N>,
    /// The controller's terms at the measured state (its `Π_d`: [`ControlTerms::project`]).
    pub terms: &'a ControlTerms<N>,
}

/// A disturbance observer in continuous time: its estimate's rate, its stiff part (which the
/// implicit–explicit integrator takes implicitly), and its jump at an impact.
pub trait FlowObserver<const N: usize>: Debug + Send + Sync {
    /// `(its own variable's rate, d/dt d̂)` at `input` with the estimate `dhat`: for the NDOB
    /// `(ż, ż + X⁻¹q̈)` (16); an observer whose variable is `d̂` itself gives the rate twice.
    fn rates(&self, input: &FlowInput<N>, dhat: &VecN<N>) -> (VecN<N>, VecN<N>);

    /// What velocity-measurement noise `n_q̇` adds to the estimate at once, the estimate being
    /// formed from the measured q̇ (the NDOB's `d̂ = z + X⁻¹q̇`: `X⁻¹ n_q̇`; a momentum
    /// residual's `K_O M(q) q̇`: `M n_q̇/ε`). Default: nothing.
    fn noise_offset(&self, noise: &Noisy<N>) -> VecN<N> {
        let _ = noise;
        VecN::<N>::zeros()
    }

    /// The estimate from the simulator's state `ẽ`, the true `d` and the velocity noise now:
    /// `d̂ = ẽ + d + noise_offset(n_q̇)`.
    #[inline]
    fn estimate(&self, err: &VecN<N>, d: &VecN<N>, noise: Option<&Noisy<N>>) -> VecN<N> {
        match noise {
            Some(n) => err + d + self.noise_offset(n),
            None => err + d,
        }
    }

    /// The simulator's state for an estimate: [`FlowObserver::estimate`] inverted (after a
    /// jump).
    #[inline]
    fn error(&self, dhat: &VecN<N>, d: &VecN<N>, noise: Option<&Noisy<N>>) -> VecN<N> {
        match noise {
            Some(n) => dhat - d - self.noise_offset(n),
            None => dhat - d,
        }
    }

    /// The state at the start of a run, `d̂(0) = 0` under the disturbance `d0` there.
    fn initial_error(&self, d0: &VecN<N>) -> VecN<N> {
        -d0
    }

    /// Is there a stiff part ([`FlowObserver::stiff`])? Then the simulator's automatic choice
    /// of integrator is the implicit–explicit ARK.
    fn is_stiff(&self) -> bool {
        false
    }

    /// The stiff part of the error's rate, linear in `ẽ` with `M⁻¹(q)` (the NDOB's
    /// `−X⁻¹M⁻¹ẽ`, eq. 19). Default: none.
    fn stiff(&self, m_inv: &MatN<N>, err: &VecN<N>) -> VecN<N> {
        let _ = (m_inv, err);
        VecN::<N>::zeros()
    }

    /// An implicit stage: `v = r + c · stiff(v)` with `M` at the stage's q. Default (no stiff
    /// part): `v = r`.
    fn solve_stage(&self, m: &MatN<N>, c: f64, r: &VecN<N>) -> Result<VecN<N>, DynamicsError> {
        let _ = (m, c);
        Ok(*r)
    }

    /// The error scale of a component of `ẽ` in step-size control, given the scale of the
    /// velocity it acts on (N·m against rad/s: each observer says how they compare).
    fn error_scale(&self, velocity_scale: f64) -> f64;

    /// The estimate just after an impact (its jump map), from what the observer sees of it.
    fn jump(&mut self, ctx: &mut ImpactContext<N>) -> Result<VecN<N>, DynamicsError>;

    /// A boxed copy (for a closed loop that is cloned).
    fn box_clone(&self) -> Box<dyn FlowObserver<N>>;
}

/// A disturbance observer on a controller clock: it owns its state between samples.
pub trait SampledObserver<const N: usize>: Debug + Send + Sync {
    /// The current estimate `d̂`.
    fn estimate(&self) -> VecN<N>;

    /// The update at a sample `h` s after the previous one (`h = 0` at the first), with the
    /// generalised input `bu` applied over the period: the new estimate.
    fn update(
        &mut self,
        h: f64,
        now: &SampleTerms<N>,
        bu: &VecN<N>,
    ) -> Result<VecN<N>, DynamicsError>;

    /// A sample at which the estimate is held (frozen): keep what the next update needs.
    fn hold(&mut self, now: &SampleTerms<N>);

    /// The first sample after an impact (its jump map, in place of an update), with the last
    /// sample before the impact and this one in `ctx`: the estimate after it.
    fn on_impact(
        &mut self,
        ctx: &mut ImpactContext<N>,
        now: &SampleTerms<N>,
    ) -> Result<VecN<N>, DynamicsError>;

    /// Forget the last [`update`](SampledObserver::update), [`hold`](SampledObserver::hold) or
    /// [`on_impact`](SampledObserver::on_impact): the state before it (the component refuses a
    /// sample whose estimate fails its checks, and keeps its state as it was).
    fn revert(&mut self);

    /// A boxed copy (for a component that is cloned).
    fn box_clone(&self) -> Box<dyn SampledObserver<N>>;
}

impl<const N: usize> Clone for Box<dyn FlowObserver<N>> {
    fn clone(&self) -> Self {
        self.box_clone()
    }
}

impl<const N: usize> Clone for Box<dyn SampledObserver<N>> {
    fn clone(&self) -> Self {
        self.box_clone()
    }
}

/// An observer as settings: what builds its two forms for a run. Implement it (with
/// [`FlowObserver`] and [`SampledObserver`]) to add an observer; the hybrid NDOB's is
/// [`Ndob`](super::Ndob).
pub trait ObserverFamily<const N: usize>: Debug + Send + Sync {
    /// Its name, as results and messages show it.
    fn name(&self) -> &str;

    /// The continuous form for a run of `model` (the controller's) under `disturbances` (an
    /// observer may take where a force acts from them, never its value), its estimate's error
    /// held to `error_weight` of the velocities' tolerance in step-size control. `None`: the
    /// observer has no continuous form and runs on a controller clock only (a run without one
    /// is refused, naming it).
    fn flow(
        &self,
        model: &Model<N>,
        disturbances: &[Disturbance<N>],
        error_weight: f64,
    ) -> Option<Box<dyn FlowObserver<N>>>;

    /// The discrete form on a controller clock, discretised as `discretization` says (an
    /// observer with one discretisation may ignore it), starting at `d̂ = 0`.
    fn sampled(
        &self,
        model: &Model<N>,
        disturbances: &[Disturbance<N>],
        discretization: Discretization,
    ) -> Box<dyn SampledObserver<N>>;
}
