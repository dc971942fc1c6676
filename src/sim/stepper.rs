//! The integrator seam: a right-hand side ([`SplitSystem`]) and what steps it ([`Stepper`]).
//! DOPRI5 ([`Dopri5`](super::ode::Dopri5)) and the implicit–explicit ARK5(4)
//! ([`Ark548`](super::ark::Ark548)) implement [`Stepper`]; the hybrid simulator is written
//! against the trait, so another integrator is one more implementation of it.

use super::integration::{DenseStep, Event, OdeError, Outcome, Tolerances};

/// A system split into a non-stiff part and a stiff part affine in its fast components.
///
/// `f_I(t, x) = [0; J x_f + a]` where `x_f` are the fast components and `J`, `a` may depend on
/// `t` and the slow components (which `f_I` leaves alone).
pub trait SplitSystem {
    /// Why the system cannot be evaluated at a state (the integrator reports it with the time,
    /// as [`OdeError::Rhs`]).
    type Error: std::fmt::Display;
    /// The full right-hand side `f = f_E + f_I` at `(t, x)`; when `f_stiff` is given, also
    /// `f_I(t, x)` into it (zero on the slow components). `f_stiff` is asked for at step ends.
    fn eval(
        &mut self,
        t: f64,
        x: &[f64],
        f: &mut [f64],
        f_stiff: Option<&mut [f64]>,
    ) -> Result<(), Self::Error>;
    /// An implicit stage: replace the fast components `r` of `x` by the solution `v` of
    /// `v = r + c (J v + a)` with `J`, `a` at `t` and the slow components of `x`, which stay
    /// unchanged. The stage's [`SplitSystem::eval`] at the same `(t, x)` follows.
    fn solve_stage(&mut self, t: f64, c: f64, x: &mut [f64]) -> Result<(), Self::Error>;
    /// The error scale of component `k` over a step from `x0` to `x1`: a local error of this
    /// size is exactly acceptable. The default is `atol + rtol · max(|x0_k|, |x1_k|)`.
    fn error_scale(&self, tol: &Tolerances, x0: &[f64], x1: &[f64], k: usize) -> f64 {
        tol.atol + tol.rtol * x0[k].abs().max(x1[k].abs())
    }
}
/// An adaptive integrator with dense output and event location.
pub trait Stepper {
    /// Integrate `sys` from `t0` until `t_end` or the first accepted crossing of `event`.
    /// `x` holds the initial state and receives the final one (at an event: the state
    /// there, from a true step to it). `observer` sees every accepted step with its dense
    /// output and the system (to evaluate it between steps); returning false stops the
    /// integration at the end of that step.
    fn integrate_system<S, V, O>(
        &mut self,
        sys: &mut S,
        t0: f64,
        x: &mut [f64],
        t_end: f64,
        event: Option<&mut V>,
        observer: &mut O,
    ) -> Result<(f64, Outcome), OdeError>
    where
        S: SplitSystem + ?Sized,
        V: Event + ?Sized,
        O: FnMut(&DenseStep, &mut S) -> bool;

    /// Right-hand-side evaluations so far.
    fn evaluations(&self) -> usize;
}

/// The tail every accepted step shares, whatever the integrator: `observer` sees the step with
/// its dense output, the state moves on to the step's end `end` (the event's state for a step
/// cut at an event), and a non-finite state is an error. Returns what the observer answered
/// (false: stop).
pub(crate) fn accept_step<S, O>(
    observer: &mut O,
    sys: &mut S,
    step: &DenseStep,
    x: &mut [f64],
    end: &[f64],
) -> Result<bool, OdeError>
where
    S: SplitSystem + ?Sized,
    O: FnMut(&DenseStep, &mut S) -> bool,
{
    let keep_going = observer(step, sys);
    x.copy_from_slice(end);
    if x.iter().any(|v| !v.is_finite()) {
        return Err(OdeError::NonFinite { t: step.t1 });
    }
    Ok(keep_going)
}
