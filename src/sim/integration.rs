//! What the integrators share: why an integration stops ([`OdeError`]), the tolerances, the
//! outcome, the dense output of an accepted step ([`DenseStep`]) and events located on it, the
//! step-size control and the first step. DOPRI5 ([`Dopri5`](super::ode::Dopri5)) and the
//! implicit–explicit ARK5(4) ([`Ark548`](super::ark::Ark548)) are built on it.

#![allow(clippy::needless_range_loop)] // index loops read like the tableau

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

/// How an integration ([`Dopri5::integrate`](super::ode::Dopri5::integrate)) ended.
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
