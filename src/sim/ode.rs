//! Adaptive Dormand–Prince 5(4) integration with dense output and event location.
//!
//! Written for this project because no crate located DOPRI5 events reliably. Buffers are
//! allocated once in [`Dopri5::new`]; stepping allocates nothing.

#![allow(clippy::needless_range_loop)] // index loops read like the tableau

use super::stepper::{accept_step, SplitSystem, Stepper};
use thiserror::Error;

/// Why an integration stopped early.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum OdeError {
    #[error("the right-hand side failed at t = {t:.6} s: {reason}")]
    /// The right-hand side could not be evaluated.
    Rhs {
        /// When, s.
        t: f64,
        /// Why, in the system's words.
        reason: String,
    },
    #[error("the state became non-finite (NaN or infinite) at t = {t:.6} s")]
    /// The state became NaN or infinite.
    NonFinite {
        /// When, s.
        t: f64,
    },
    #[error("the step size fell below {h_min:e} s at t = {t:.6} s (the problem is too stiff or singular there)")]
    /// The step size underflowed.
    StepTooSmall {
        /// When, s.
        t: f64,
        /// The smallest step allowed, s.
        h_min: f64,
    },
    #[error("more than {0} steps")]
    /// More steps than allowed.
    TooManySteps(usize),
}

impl OdeError {
    /// When it happened, if the error knows.
    pub fn time(&self) -> Option<f64> {
        match self {
            OdeError::Rhs { t, .. }
            | OdeError::NonFinite { t }
            | OdeError::StepTooSmall { t, .. } => Some(*t),
            OdeError::TooManySteps(_) => None,
        }
    }
}

/// Which sign changes of an event function count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// From positive to zero or negative.
    Falling,
    /// From negative to zero or positive.
    Rising,
    /// Either way.
    Either,
}

/// An event: a scalar function of the state whose zero crossing stops the integration.
pub trait Event {
    /// The event function at `(t, x)`; the event is its zero crossing.
    fn value(&mut self, t: f64, x: &[f64]) -> f64;
    /// Which crossings count (default: falling).
    fn direction(&self) -> Direction {
        Direction::Falling
    }
    /// Whether a crossing at this state counts (e.g. only with the swing foot ahead).
    fn accept(&mut self, _t: f64, _x: &[f64]) -> bool {
        true
    }
    /// Crossings closer together than this (s) may be merged: each step is sampled at
    /// `min(8, ⌈h / resolution⌉)` points. 0 (the default) samples every step at 8 points.
    fn resolution(&self) -> f64 {
        0.0
    }
    /// How many leading components of the state [`Event::value`] and [`Event::accept`] read:
    /// event location then interpolates only those. 0 (the default): all of them.
    fn reads(&self) -> usize {
        0
    }
}

/// The part of `probe` an event reads (see [`Event::reads`]).
pub(crate) fn event_probe<'a, V: Event + ?Sized>(ev: &V, probe: &'a mut [f64]) -> &'a mut [f64] {
    match ev.reads() {
        k if k > 0 && k < probe.len() => &mut probe[..k],
        _ => probe,
    }
}

/// Step-size control shared by the integrators: rejection with a safety factor, and for
/// accepted steps Hairer's PI controller (β = 0.04) for a 5(4) pair.
pub(crate) struct StepControl {
    fac_old: f64,
}

impl StepControl {
    pub(crate) fn new() -> Self {
        StepControl { fac_old: 1e-4 }
    }

    /// Judge a trial step of size `h` at `t` with scaled error `err`: `Some(h_next)` if it is
    /// accepted, `None` (and `h` set to the retry size) if not.
    pub(crate) fn judge(
        &mut self,
        err: f64,
        h: f64,
        t: f64,
        tol: &Tolerances,
        h_store: &mut f64,
    ) -> Result<Option<f64>, OdeError> {
        if !err.is_finite() {
            if h <= tol.h_min {
                return Err(OdeError::NonFinite { t });
            }
            *h_store = h * 0.1;
            return Ok(None);
        }
        if err > 1.0 {
            *h_store = h * (0.9 * err.powf(-0.2)).max(0.2);
            if *h_store < tol.h_min {
                return Err(OdeError::StepTooSmall {
                    t,
                    h_min: tol.h_min,
                });
            }
            return Ok(None);
        }
        let fac = (err.powf(0.17) / self.fac_old.powf(0.04) / 0.9).clamp(0.1, 5.0);
        self.fac_old = err.max(1e-4);
        Ok(Some(h / fac))
    }
}

/// Integrator settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Largest step, s.
    pub h_max: f64,
    /// Smallest step before giving up, s.
    pub h_min: f64,
    /// Most steps per call.
    pub max_steps: usize,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            rtol: 1e-8,
            atol: 1e-10,
            h_max: 0.05,
            h_min: 1e-12,
            max_steps: 10_000_000,
        }
    }
}

/// How [`Dopri5::integrate`] ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// Reached `t_end`.
    Done,
    /// The event fired at this time; the state is the state at the event.
    Event {
        /// When, s.
        t: f64,
    },
}

/// One accepted step with its continuous extension.
pub struct DenseStep<'a> {
    /// Start of the step.
    pub t0: f64,
    /// End of the part of the step that was kept (the event time if one fired).
    pub t1: f64,
    /// End of the integration step the interpolant spans.
    pub(crate) t_full: f64,
    pub(crate) interp: Interp<'a>,
}

/// The continuous extension of one step.
#[derive(Clone, Copy)]
pub(crate) enum Interp<'a> {
    /// Dormand–Prince's 4th-order extension (Shampine's coefficients).
    Dopri(&'a [Vec<f64>; 5]),
    /// Cubic Hermite through the end points and their derivatives (3rd order). For a
    /// second-order system (`nq > 0`: `x = [q; q̇; …]` with `q' = q̇`) the positions are quintic
    /// Hermite in `q, q̇, q̈` at both ends (5th order). (The velocities stay cubic: the
    /// quintic's derivative needs `(q1 − q0)/h`, which rounding spoils on tiny steps.)
    Hermite {
        x0: &'a [f64],
        f0: &'a [f64],
        x1: &'a [f64],
        f1: &'a [f64],
        nq: usize,
    },
}

impl Interp<'_> {
    pub(crate) fn eval(&self, t0: f64, t1: f64, t: f64, out: &mut [f64]) {
        match self {
            Interp::Dopri(rc) => dense_eval(rc, t0, t1, t, out),
            // At the step's end the interpolant is the end state (exactly, as the formulas
            // give it): copied, since the fall checks and the event ask for it every step.
            Interp::Hermite { x1, .. } if t == t1 => out.copy_from_slice(&x1[..out.len()]),
            Interp::Hermite { x0, f0, x1, f1, nq } => {
                let h = t1 - t0;
                let s = if h != 0.0 { (t - t0) / h } else { 1.0 };
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = (s3 - 2.0 * s2 + s) * h;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = (s3 - s2) * h;
                for i in *nq..out.len() {
                    out[i] = h00 * x0[i] + h10 * f0[i] + h01 * x1[i] + h11 * f1[i];
                }
                if *nq > 0 {
                    let (s4, s5) = (s3 * s, s3 * s2);
                    let p0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
                    let p1 = (s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5) * h;
                    let p2 = 0.5 * (s2 - 3.0 * s3 + 3.0 * s4 - s5) * h * h;
                    let p3 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
                    let p4 = (-4.0 * s3 + 7.0 * s4 - 3.0 * s5) * h;
                    let p5 = 0.5 * (s3 - 2.0 * s4 + s5) * h * h;
                    for i in 0..*nq {
                        let v = nq + i;
                        let (q0, v0, a0) = (x0[i], x0[v], f0[v]);
                        let (q1, v1, a1) = (x1[i], x1[v], f1[v]);
                        out[i] = p0 * q0 + p1 * v0 + p2 * a0 + p3 * q1 + p4 * v1 + p5 * a1;
                    }
                }
            }
        }
    }
}

impl DenseStep<'_> {
    /// The state at `t` in `[t0, t1]` from the step's continuous extension.
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        self.interp.eval(self.t0, self.t_full, t, out);
    }
}

fn dense_eval(rc: &[Vec<f64>; 5], t0: f64, t1: f64, t: f64, out: &mut [f64]) {
    let h = t1 - t0;
    let s = if h != 0.0 { (t - t0) / h } else { 1.0 };
    let s1 = 1.0 - s;
    for i in 0..out.len() {
        out[i] = rc[0][i] + s * (rc[1][i] + s1 * (rc[2][i] + s * (rc[3][i] + s1 * rc[4][i])));
    }
}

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
        mut event: Option<&mut V>,
        observer: &mut O,
    ) -> Result<(f64, Outcome), OdeError>
    where
        S: SplitSystem + ?Sized,
        V: Event + ?Sized,
        O: FnMut(&DenseStep, &mut S) -> bool,
    {
        let n = self.n;
        assert_eq!(x.len(), n, "state dimension");
        let mut t = t0;
        let mut k0 = std::mem::take(&mut self.k[0]);
        let r = sys.eval(t, x, &mut k0, None);
        self.k[0] = k0;
        r.map_err(|e| OdeError::Rhs {
            t,
            reason: e.to_string(),
        })?;
        self.evaluations += 1;
        if self.h <= 0.0 {
            self.h = initial_step(&self.tol, x, &self.k[0]);
        }
        let mut g0 = match event.as_deref_mut() {
            Some(ev) => ev.value(t, x),
            None => 0.0,
        };
        let mut steps = 0usize;
        let mut control = StepControl::new();
        while t < t_end {
            steps += 1;
            if steps > self.tol.max_steps {
                return Err(OdeError::TooManySteps(self.tol.max_steps));
            }
            let mut h = self.h.min(self.tol.h_max);
            let last = t + h >= t_end;
            if last {
                h = t_end - t;
            }
            self.trial(sys, t, x, h)?;
            let err = self.err_norm(x, h);
            let Some(h_next) = control.judge(err, h, t, &self.tol, &mut self.h)? else {
                self.rejected += 1;
                continue;
            };
            self.accepted += 1;
            self.build_dense(x, h);
            let t1 = if last { t_end } else { t + h };
            if let Some(ev) = event.as_deref_mut() {
                if let (Some(te), _) =
                    locate(ev, &Interp::Dopri(&self.rc), t, t1, g0, &mut self.probe)
                {
                    // Land exactly on the event with a fresh step (5th-order state).
                    let he = te - t;
                    if he > 0.0 {
                        self.trial(sys, t, x, he)?;
                    } else {
                        self.y1.copy_from_slice(x);
                    }
                    let step = DenseStep {
                        t0: t,
                        t1: te,
                        t_full: t1,
                        interp: Interp::Dopri(&self.rc),
                    };
                    accept_step(observer, sys, &step, x, &self.y1)?;
                    self.h = h_next.max(self.tol.h_min);
                    return Ok((te, Outcome::Event { t: te }));
                }
            }
            let step = DenseStep {
                t0: t,
                t1,
                t_full: t1,
                interp: Interp::Dopri(&self.rc),
            };
            let keep_going = accept_step(observer, sys, &step, x, &self.y1)?;
            // FSAL: the last stage is the next first.
            self.k.swap(0, 6);
            t = t1;
            if let Some(ev) = event.as_deref_mut() {
                g0 = ev.value(t, x);
            }
            if !last {
                self.h = h_next;
            }
            if !keep_going {
                break;
            }
        }
        Ok((t, Outcome::Done))
    }

    fn evaluations(&self) -> usize {
        self.evaluations
    }
}

/// A first step size from the state and its derivative (Hairer's simple estimate).
pub(crate) fn initial_step(tol: &Tolerances, x: &[f64], f: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mut d0, mut d1) = (0.0, 0.0);
    for (xi, fi) in x.iter().zip(f) {
        let sc = tol.atol + tol.rtol * xi.abs();
        d0 += (xi / sc).powi(2);
        d1 += (fi / sc).powi(2);
    }
    let (d0, d1) = ((d0 / n).sqrt(), (d1 / n).sqrt());
    let h = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    h.clamp(1e-8, tol.h_max)
}

/// First accepted crossing of the event in the dense step `[t0, t1]`, or None; and, when there
/// is none, the event's value on the interpolant at `t1` (the last sample).
pub(crate) fn locate<V: Event + ?Sized>(
    ev: &mut V,
    interp: &Interp,
    t0: f64,
    t1: f64,
    g0: f64,
    probe: &mut [f64],
) -> (Option<f64>, f64) {
    const MAX_SAMPLES: usize = 8;
    let probe = event_probe(ev, probe);
    let res = ev.resolution();
    let samples = if res > 0.0 {
        (((t1 - t0) / res).ceil() as usize).clamp(1, MAX_SAMPLES)
    } else {
        MAX_SAMPLES
    };
    let dir = ev.direction();
    let crosses = |a: f64, b: f64| match dir {
        Direction::Falling => a > 0.0 && b <= 0.0,
        Direction::Rising => a < 0.0 && b >= 0.0,
        Direction::Either => (a > 0.0 && b <= 0.0) || (a < 0.0 && b >= 0.0),
    };
    let mut ta = t0;
    let mut ga = g0;
    let mut found = None;
    for s in 1..=samples {
        let tb = if s == samples {
            t1
        } else {
            t0 + (t1 - t0) * s as f64 / samples as f64
        };
        interp.eval(t0, t1, tb, probe);
        let gb = ev.value(tb, probe);
        if crosses(ga, gb) {
            // Illinois regula falsi on the dense output.
            let (mut a, mut fa, mut b, mut fb) = (ta, ga, tb, gb);
            let mut side = 0i8;
            for _ in 0..100 {
                let c = if fb != fa {
                    (a * fb - b * fa) / (fb - fa)
                } else {
                    0.5 * (a + b)
                };
                let c = if c > a && c < b { c } else { 0.5 * (a + b) };
                interp.eval(t0, t1, c, probe);
                let fc = ev.value(c, probe);
                if crosses(fa, fc) || fc == 0.0 {
                    b = c;
                    fb = fc;
                    if side == -1 {
                        fa *= 0.5;
                    }
                    side = -1;
                } else {
                    a = c;
                    fa = fc;
                    if side == 1 {
                        fb *= 0.5;
                    }
                    side = 1;
                }
                if b - a <= 1e-14 * (1.0 + b.abs()) {
                    break;
                }
            }
            interp.eval(t0, t1, b, probe);
            if ev.accept(b, probe) {
                found = Some(b);
                break;
            }
        }
        ta = tb;
        ga = gb;
    }
    (found, ga)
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
