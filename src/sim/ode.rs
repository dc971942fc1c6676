//! Adaptive Dormand–Prince 5(4) integration with dense output and event location.
//!
//! Written for this project because no crate located DOPRI5 events reliably. Buffers are
//! allocated once in [`Dopri5::new`]; stepping allocates nothing.

#![allow(clippy::needless_range_loop)] // index loops read like the tableau

use super::integration::{locate, Interp};
pub use super::integration::{DenseStep, Direction, Event, OdeError, Outcome, Tolerances};
use super::stepper::{drive, AdaptiveMethod, SplitSystem, Stepper};

// Dormand–Prince 5(4) tableau.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error coefficients (5th minus 4th order weights).
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output (Shampine's continuous extension as in Hairer's DOPRI5).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The integrator with its preallocated buffers for a state of fixed dimension.
pub struct Dopri5 {
    /// Tolerances and step limits.
    pub tol: Tolerances,
    n: usize,
    k: [Vec<f64>; 7],
    y1: Vec<f64>,
    ytmp: Vec<f64>,
    rc: [Vec<f64>; 5],
    probe: Vec<f64>,
    /// Step size proposal carried between calls.
    pub h: f64,
    /// Right-hand-side evaluations so far.
    pub evaluations: usize,
    /// Accepted and rejected steps so far.
    pub accepted: usize,
    /// Rejected steps so far.
    pub rejected: usize,
}

impl Dopri5 {
    /// An integrator for states of dimension `n`.
    pub fn new(n: usize, tol: Tolerances) -> Self {
        let v = || vec![0.0; n];
        Dopri5 {
            tol,
            n,
            k: std::array::from_fn(|_| v()),
            y1: v(),
            ytmp: v(),
            rc: std::array::from_fn(|_| v()),
            probe: v(),
            h: 0.0,
            evaluations: 0,
            accepted: 0,
            rejected: 0,
        }
    }

    fn err_norm(&self, y0: &[f64], h: f64) -> f64 {
        let mut s = 0.0;
        for i in 0..self.n {
            let e = h
                * (E1 * self.k[0][i]
                    + E3 * self.k[2][i]
                    + E4 * self.k[3][i]
                    + E5 * self.k[4][i]
                    + E6 * self.k[5][i]
                    + E7 * self.k[6][i]);
            let sc = self.tol.atol + self.tol.rtol * y0[i].abs().max(self.y1[i].abs());
            s += (e / sc) * (e / sc);
        }
        (s / self.n as f64).sqrt()
    }

    /// Take one trial step of size h from (t, y0) with k[0] = f(t, y0); fills y1 and k[1..7].
    fn trial<S: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        y0: &[f64],
        h: f64,
    ) -> Result<(), OdeError> {
        let n = self.n;
        let stages: [(f64, &[f64]); 6] = [
            (C2, &[A21]),
            (C3, &[A31, A32]),
            (C4, &[A41, A42, A43]),
            (C5, &[A51, A52, A53, A54]),
            (1.0, &[A61, A62, A63, A64, A65]),
            (1.0, &[A71, 0.0, A73, A74, A75, A76]),
        ];
        for (s, (c, a)) in stages.iter().enumerate() {
            for i in 0..n {
                let mut acc = 0.0;
                for (j, aj) in a.iter().enumerate() {
                    acc += aj * self.k[j][i];
                }
                self.ytmp[i] = y0[i] + h * acc;
            }
            let (ks, rest) = self.k.split_at_mut(s + 1);
            let _ = ks;
            sys.eval(t + c * h, &self.ytmp, &mut rest[0], None)
                .map_err(|e| OdeError::Rhs {
                    t: t + c * h,
                    reason: e.to_string(),
                })?;
            self.evaluations += 1;
        }
        // The 7th stage was evaluated at y1 (FSAL).
        self.y1.copy_from_slice(&self.ytmp);
        Ok(())
    }

    fn build_dense(&mut self, y0: &[f64], h: f64) {
        for i in 0..self.n {
            let dy = self.y1[i] - y0[i];
            let bspl = h * self.k[0][i] - dy;
            self.rc[0][i] = y0[i];
            self.rc[1][i] = dy;
            self.rc[2][i] = bspl;
            self.rc[3][i] = dy - h * self.k[6][i] - bspl;
            self.rc[4][i] = h
                * (D1 * self.k[0][i]
                    + D3 * self.k[2][i]
                    + D4 * self.k[3][i]
                    + D5 * self.k[4][i]
                    + D6 * self.k[5][i]
                    + D7 * self.k[6][i]);
        }
    }

    /// Integrate `x' = f(t, x)` from `t0` until `t_end` or the first accepted event crossing.
    /// `x` holds the initial state and receives the final one. `observer` sees every
    /// accepted step (up to the event) with its dense output; returning false stops the
    /// integration at the end of that step.
    pub fn integrate<F, E, V, O>(
        &mut self,
        f: &mut F,
        t0: f64,
        x: &mut [f64],
        t_end: f64,
        event: Option<&mut V>,
        observer: &mut O,
    ) -> Result<(f64, Outcome), OdeError>
    where
        F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E>,
        E: std::fmt::Display,
        V: Event + ?Sized,
        O: FnMut(&DenseStep) -> bool,
    {
        let mut sys = FnSystem(f);
        self.integrate_system(&mut sys, t0, x, t_end, event, &mut |s, _| observer(s))
    }
}

/// A closure `f(t, x, dx)` as a [`SplitSystem`] with no stiff part.
struct FnSystem<'f, F>(&'f mut F);

impl<F, E> SplitSystem for FnSystem<'_, F>
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E>,
    E: std::fmt::Display,
{
    type Error = E;
    fn eval(
        &mut self,
        t: f64,
        x: &[f64],
        dx: &mut [f64],
        _f_stiff: Option<&mut [f64]>,
    ) -> Result<(), E> {
        (self.0)(t, x, dx)
    }
    fn solve_stage(&mut self, _t: f64, _c: f64, _x: &mut [f64]) -> Result<(), E> {
        Ok(())
    }
}

impl Stepper for Dopri5 {
    /// DOPRI5 integrates the whole right-hand side explicitly (the stiff part is not asked
    /// for, and [`SplitSystem::solve_stage`] is never called).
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
        O: FnMut(&DenseStep, &mut S) -> bool,
    {
        drive(self, sys, t0, x, t_end, event, observer)
    }

    fn evaluations(&self) -> usize {
        self.evaluations
    }
}

/// DOPRI5's part of the shared loop: the explicit stages with FSAL, the 4th-order error
/// estimate, the Dormand–Prince dense output, and an event landed by a fresh step to it.
impl AdaptiveMethod for Dopri5 {
    fn dim(&self) -> usize {
        self.n
    }

    fn tolerances(&self) -> &Tolerances {
        &self.tol
    }

    fn step_size(&mut self) -> &mut f64 {
        &mut self.h
    }

    fn start<S: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &[f64],
    ) -> Result<(), OdeError> {
        let mut k0 = std::mem::take(&mut self.k[0]);
        let r = sys.eval(t, x, &mut k0, None);
        self.k[0] = k0;
        r.map_err(|e| OdeError::Rhs {
            t,
            reason: e.to_string(),
        })?;
        self.evaluations += 1;
        Ok(())
    }

    fn first_rate(&self) -> &[f64] {
        &self.k[0]
    }

    fn trial_step<S: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &[f64],
        h: f64,
    ) -> Result<f64, OdeError> {
        self.trial(sys, t, x, h)?;
        Ok(self.err_norm(x, h))
    }

    fn count(&mut self, accepted: bool) {
        match accepted {
            true => self.accepted += 1,
            false => self.rejected += 1,
        }
    }

    fn build_output<S: SplitSystem + ?Sized>(
        &mut self,
        _sys: &mut S,
        x: &[f64],
        _t1: f64,
        h: f64,
    ) -> Result<(), OdeError> {
        self.build_dense(x, h);
        Ok(())
    }

    fn find_event<S: SplitSystem + ?Sized, V: Event + ?Sized>(
        &mut self,
        sys: &mut S,
        ev: &mut V,
        t: f64,
        t1: f64,
        g0: f64,
        x: &[f64],
    ) -> Result<(Option<f64>, Option<f64>), OdeError> {
        let (Some(te), _) = locate(ev, &Interp::Dopri(&self.rc), t, t1, g0, &mut self.probe) else {
            return Ok((None, None));
        };
        // Land exactly on the event with a fresh step (5th-order state).
        let he = te - t;
        if he > 0.0 {
            self.trial(sys, t, x, he)?;
        } else {
            self.y1.copy_from_slice(x);
        }
        Ok((Some(te), None))
    }

    fn interp(&self) -> Interp<'_> {
        Interp::Dopri(&self.rc)
    }

    fn end_state(&self) -> &[f64] {
        &self.y1
    }

    fn event_state(&self) -> &[f64] {
        &self.y1
    }

    fn advance(&mut self) {
        // FSAL: the last stage is the next first.
        self.k.swap(0, 6);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_ends_on_the_step_end_and_is_continuous_there() {
        // x = [q; q̇; e] with a quintic q, a cubic q̇ and a cubic e.
        let (x0, f0) = ([0.3, -1.2, 2.0], [-1.2, 4.5, -7.0]);
        let (x1, f1) = ([0.25, 0.9, 1.1], [0.9, -3.3, 2.5]);
        let interp = Interp::Hermite {
            x0: &x0,
            f0: &f0,
            x1: &x1,
            f1: &f1,
            nq: 1,
        };
        let (t0, t1) = (0.5, 0.5 + 3e-3);
        let mut end = [0.0; 3];
        interp.eval(t0, t1, t1, &mut end);
        assert_eq!(end, x1);
        let mut start = [0.0; 3];
        interp.eval(t0, t1, t0, &mut start);
        assert_eq!(start, x0);
        // Just before the end the formulas give the same state to rounding.
        let mut near = [0.0; 3];
        interp.eval(t0, t1, t1 - 1e-12, &mut near);
        for (a, b) in near.iter().zip(&x1) {
            assert!((a - b).abs() < 1e-10, "{a} vs {b}");
        }
        // Only the first components asked for.
        let mut q_only = [0.0; 1];
        interp.eval(t0, t1, t1, &mut q_only);
        assert_eq!(q_only[0], x1[0]);
    }
}
