//! The integrator seam: a right-hand side ([`SplitSystem`]) and what steps it ([`Stepper`]).
//! DOPRI5 ([`Dopri5`](super::ode::Dopri5)) and the implicit–explicit ARK5(4)
//! ([`Ark548`](super::ark::Ark548)) implement [`Stepper`]; the hybrid simulator is written
//! against the trait, so another integrator is one more implementation of it.

use super::integration::{
    initial_step, DenseStep, Event, Interp, OdeError, Outcome, StepControl, Tolerances,
};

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

/// An adaptive Runge–Kutta method as the one step-size loop ([`drive`]) steps it: its trial
/// steps and error norm, its dense output, and its landing on an event located on it. DOPRI5
/// ([`Dopri5`](super::ode::Dopri5)) and the ARK5(4) ([`Ark548`](super::ark::Ark548)) supply
/// these as data and stages; the loop — step-size control, the end of the interval, event
/// location, the accepted step's tail — is written once.
pub(crate) trait AdaptiveMethod {
    /// The state's dimension.
    fn dim(&self) -> usize;
    /// The tolerances.
    fn tolerances(&self) -> &Tolerances;
    /// The step size to try next (0 before the first integration: then [`initial_step`]).
    fn step_size(&mut self) -> &mut f64;
    /// Evaluate the first stage at the start `(t, x)` of an integration.
    fn start<S: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &[f64],
    ) -> Result<(), OdeError>;
    /// The rate at the start (for the first step size).
    fn first_rate(&self) -> &[f64];
    /// A trial step of size `h` from `(t, x)`: its weighted RMS error.
    fn trial_step<S: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &[f64],
        h: f64,
    ) -> Result<f64, OdeError>;
    /// Count a step (accepted or rejected).
    fn count(&mut self, accepted: bool);
    /// The step of size `h` from `x`, ending at `t1`, is accepted: build its dense output.
    fn build_output<S: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        x: &[f64],
        t1: f64,
        h: f64,
    ) -> Result<(), OdeError>;
    /// The first accepted crossing of `ev` in the step `[t, t1]` (its value `g0` at `t`),
    /// landed on: its time (the state there is [`AdaptiveMethod::event_state`]), and the
    /// event's value at `t1` when the dense output gives it exactly (else it is evaluated).
    #[allow(clippy::too_many_arguments)]
    fn find_event<S: SplitSystem + ?Sized, V: Event + ?Sized>(
        &mut self,
        sys: &mut S,
        ev: &mut V,
        t: f64,
        t1: f64,
        g0: f64,
        x: &[f64],
    ) -> Result<(Option<f64>, Option<f64>), OdeError>;
    /// The accepted step's dense output.
    fn interp(&self) -> Interp<'_>;
    /// The state at the step's end.
    fn end_state(&self) -> &[f64];
    /// The state at a landed event.
    fn event_state(&self) -> &[f64];
    /// The step is taken: its end is the next step's start.
    fn advance(&mut self);
}

/// The one adaptive step-size loop: integrate `sys` from `(t0, x)` until `t_end` or the first
/// accepted crossing of `event`, `observer` seeing every accepted step with its dense output
/// (returning false stops at that step's end). What [`Stepper::integrate_system`] does for
/// every method.
pub(crate) fn drive<M, S, V, O>(
    m: &mut M,
    sys: &mut S,
    t0: f64,
    x: &mut [f64],
    t_end: f64,
    mut event: Option<&mut V>,
    observer: &mut O,
) -> Result<(f64, Outcome), OdeError>
where
    M: AdaptiveMethod,
    S: SplitSystem + ?Sized,
    V: Event + ?Sized,
    O: FnMut(&DenseStep, &mut S) -> bool,
{
    assert_eq!(x.len(), m.dim(), "state dimension");
    let mut t = t0;
    m.start(sys, t, x)?;
    if *m.step_size() <= 0.0 {
        *m.step_size() = initial_step(m.tolerances(), x, m.first_rate());
    }
    let mut g0 = match event.as_deref_mut() {
        Some(ev) => ev.value(t, x),
        None => 0.0,
    };
    let tol = *m.tolerances();
    let mut steps = 0usize;
    let mut control = StepControl::new();
    while t < t_end {
        steps += 1;
        if steps > tol.max_steps {
            return Err(OdeError::TooManySteps(tol.max_steps));
        }
        let mut h = m.step_size().min(tol.h_max);
        let last = t + h >= t_end;
        if last {
            h = t_end - t;
        }
        let err = m.trial_step(sys, t, x, h);
        let Some(h_next) = control.judge(err?, h, t, &tol, m.step_size())? else {
            m.count(false);
            continue;
        };
        m.count(true);
        let t1 = if last { t_end } else { t + h };
        m.build_output(sys, x, t1, h)?;
        let mut g_end = None;
        if let Some(ev) = event.as_deref_mut() {
            let (found, g1) = m.find_event(sys, ev, t, t1, g0, x)?;
            g_end = g1;
            if let Some(te) = found {
                let step = DenseStep {
                    t0: t,
                    t1: te,
                    t_full: t1,
                    interp: m.interp(),
                };
                accept_step(observer, sys, &step, x, m.event_state())?;
                *m.step_size() = h_next.max(tol.h_min);
                return Ok((te, Outcome::Event { t: te }));
            }
        }
        let step = DenseStep {
            t0: t,
            t1,
            t_full: t1,
            interp: m.interp(),
        };
        let keep_going = accept_step(observer, sys, &step, x, m.end_state())?;
        m.advance();
        t = t1;
        if let Some(ev) = event.as_deref_mut() {
            g0 = g_end.unwrap_or_else(|| ev.value(t, x));
        }
        if !last {
            *m.step_size() = h_next;
        }
        if !keep_going {
            break;
        }
    }
    Ok((t, Outcome::Done))
}
