//! The observer as a component of a simulation: its state, its flow and its jump.
//!
//! The state a simulator integrates is the estimation error `ẽ = d̂ − d(t, q)` (an exact change
//! of variables, `z = ẽ + d − X⁻¹q̇`: the simulator knows `d` because it applies it). Its rate
//! is `ż + X⁻¹q̈ − ḋ`, whose fast part is the linear decay `−L(q) ẽ` (eq. 19) with
//! `L = X⁻¹M⁻¹`, up to ν2/(ε ν1) ≈ 3000 s⁻¹ for RABBIT at ε = 0.1: an implicit–explicit
//! integrator takes that part implicitly ([`Observer::stiff`], [`Observer::solve_stage`]).

use super::interface::{FlowInput, FlowObserver, Noisy};
use super::jump::{force_attachment, jump, ImpactContext};
use super::Ndob;
use crate::disturbance::{Attachment, Disturbance};
use crate::model::{cholesky_in_place, cholesky_solve, DynamicsError, MatN, Model, VecN};

/// A running NDOB: its settings, the weight of its error in step-size control, and, for the
/// force-re-estimating jump map, where it believes the force acts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observer<const N: usize> {
    /// The observer's settings and formulas.
    pub ndob: Ndob,
    /// The observer's local error `X ẽ` (velocity units) is held to this fraction of the
    /// velocities' tolerance.
    pub error_weight: f64,
    /// Where the (first) force acts as the controller's model places it, followed through the
    /// leg swaps with that model's kinematics ([`super::JumpMap::ForceReestimate`] only).
    at: Option<Attachment>,
}

impl<const N: usize> Observer<N> {
    /// The observer for a run of `model` (the controller's) under `disturbances`.
    pub fn new(
        ndob: Ndob,
        error_weight: f64,
        model: &Model<N>,
        disturbances: &[Disturbance<N>],
    ) -> Self {
        let at = force_attachment(ndob.jump, model, disturbances);
        Observer {
            ndob,
            error_weight,
            at,
        }
    }

    /// Where the observer's state starts in the simulator's state `[q, q̇, ẽ]`.
    pub const OFFSET: usize = 2 * N;

    /// `x` of `X = x I`.
    #[inline]
    pub fn x(&self) -> f64 {
        self.ndob.x()
    }

    /// `ẽ(0)` for `d̂(0) = 0` (`z(0) = −p(q̇(0))`) under the disturbance `d0` at the start.
    pub fn initial_error(&self, d0: &VecN<N>) -> VecN<N> {
        -d0
    }

    /// The estimate the controller sees, `d̂ = ẽ + d`, plus its measurement noise `X⁻¹ n_q̇`
    /// (`d̂ = z + X⁻¹q̇` is formed from the measured q̇).
    #[inline]
    pub fn estimate(&self, err: &VecN<N>, d: &VecN<N>, noise_qd: Option<&VecN<N>>) -> VecN<N> {
        match noise_qd {
            Some(n) => err + d + n / self.x(),
            None => err + d,
        }
    }

    /// The state for an estimate: [`Observer::estimate`] inverted.
    pub fn error(&self, dhat: &VecN<N>, d: &VecN<N>, noise_qd: Option<&VecN<N>>) -> VecN<N> {
        match noise_qd {
            Some(n) => dhat - d - n / self.x(),
            None => dhat - d,
        }
    }

    /// `(ż, d/dt d̂)`: (16) with the controller's `M⁻¹`, `h` at the measured state, and
    /// `d/dt d̂ = ż + X⁻¹q̈`.
    #[inline]
    pub fn rates(
        &self,
        m_inv: &MatN<N>,
        h: &VecN<N>,
        bu: &VecN<N>,
        dhat: &VecN<N>,
        qdd: &VecN<N>,
    ) -> (VecN<N>, VecN<N>) {
        let zdot = self.ndob.rate(m_inv, h, bu, dhat);
        (zdot, zdot + qdd / self.x())
    }

    /// The stiff part of the error's rate, `−L(q) ẽ = −X⁻¹M⁻¹(q) ẽ` (19).
    #[inline]
    pub fn stiff(&self, m_inv: &MatN<N>, err: &VecN<N>) -> VecN<N> {
        -(m_inv * err) / self.x()
    }

    /// An implicit stage `v = r − (c/x) M⁻¹ v`, i.e. `(M + (c/x) I) v = M r`: one SPD solve.
    #[inline]
    pub fn solve_stage(&self, m: &MatN<N>, c: f64, r: &VecN<N>) -> Result<VecN<N>, DynamicsError> {
        let a = m + MatN::<N>::identity() * (c / self.x());
        let mut l = MatN::<N>::zeros();
        if !cholesky_in_place(&a, &mut l) {
            return Err(DynamicsError::NotPositiveDefinite);
        }
        let mut v = m * r;
        cholesky_solve(&l, &mut v);
        Ok(v)
    }

    /// The error scale of a component of `ẽ` whose velocity has error scale `velocity_scale`:
    /// `X ẽ_k` is held to [`Observer::error_weight`] of it.
    #[inline]
    pub fn error_scale(&self, velocity_scale: f64) -> f64 {
        self.error_weight * velocity_scale / self.x()
    }

    /// The jump at an impact: the estimate after it under the jump map ([`super::jump`]).
    pub fn on_impact(&mut self, ctx: &mut ImpactContext<N>) -> Result<VecN<N>, DynamicsError> {
        jump(self.ndob.jump, self.ndob.x(), &mut self.at, ctx)
    }
}

impl<const N: usize> FlowObserver<N> for Observer<N> {
    #[inline]
    fn rates(&self, input: &FlowInput<N>, dhat: &VecN<N>) -> (VecN<N>, VecN<N>) {
        Observer::rates(self, input.m_inv, input.h, input.bu, dhat, input.qdd)
    }

    #[inline]
    fn noise_offset(&self, noise: &Noisy<N>) -> VecN<N> {
        noise.qd / self.x()
    }

    fn is_stiff(&self) -> bool {
        true
    }

    #[inline]
    fn stiff(&self, m_inv: &MatN<N>, err: &VecN<N>) -> VecN<N> {
        Observer::stiff(self, m_inv, err)
    }

    #[inline]
    fn solve_stage(&self, m: &MatN<N>, c: f64, r: &VecN<N>) -> Result<VecN<N>, DynamicsError> {
        Observer::solve_stage(self, m, c, r)
    }

    #[inline]
    fn error_scale(&self, velocity_scale: f64) -> f64 {
        Observer::error_scale(self, velocity_scale)
    }

    fn jump(&mut self, ctx: &mut ImpactContext<N>) -> Result<VecN<N>, DynamicsError> {
        self.on_impact(ctx)
    }

    fn box_clone(&self) -> Box<dyn FlowObserver<N>> {
        Box::new(*self)
    }
}
