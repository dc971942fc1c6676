//! The closed loop's right-hand side: nominal HZD control, compensation, disturbances, the
//! plant's dynamics and the observer's flow, in the state `x = [q, q̇, ẽ]` (`ẽ = d̂ − d`, see
//! [`crate::observer::Observer`]). [`LoopRhs`] is the [`SplitSystem`] the integrators step.

use super::config::{Compensation, LoopConfig};
use super::eval::{LoopError, LoopEval};
use super::fall::Fall;
use super::ode::Tolerances;
use super::sampled::Digital;
use super::stepper::SplitSystem;
use super::tally::StatPoint;
use crate::control::{unsaturated_after_dynamics, unsaturated_into, ControlTerms, Controller};
use crate::disturbance::Disturbances;
use crate::gait::Gait;
use crate::model::*;
use crate::observer::{FlowInput, FlowObserver, Noisy};

/// Where the observer's state starts in the simulator's state `[q, q̇, ẽ]`.
pub(crate) const fn observer_offset<const N: usize>() -> usize {
    2 * N
}

/// The closed loop at `(t, q, q̇, d̂)`: nominal control, compensation, disturbance, dynamics.
/// `dhat` is the observer's estimate (ignored without an observer); `dist` the disturbances
/// in their current state.
#[allow(clippy::too_many_arguments)]
pub fn closed_loop_eval<const N: usize>(
    ctrl: &Controller,
    model: &Model<N>,
    data: &mut Data<N>,
    gait: &Gait<N>,
    cfg: &LoopConfig<N>,
    dist: &Disturbances<N>,
    t: f64,
    q: &VecN<N>,
    qd: &VecN<N>,
    dhat: &VecN<N>,
) -> Result<LoopEval<N>, LoopError> {
    ClosedLoop::new(ctrl, model, gait, cfg, dist.clone(), 1.0).eval(
        data,
        t,
        q,
        qd,
        Observed::Estimate(*dhat),
    )
}

/// The observer's part of the state: the estimate itself, or its error `d̂ − d`.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Observed<const N: usize> {
    Estimate(VecN<N>),
    Error(VecN<N>),
}

/// The closed loop: controller, model, gait and configuration, with the components that carry
/// state through a run — the disturbances and the observer.
#[derive(Clone)]
pub(crate) struct ClosedLoop<'a, const N: usize> {
    pub ctrl: &'a Controller,
    pub model: &'a Model<N>,
    pub gait: &'a Gait<N>,
    pub cfg: &'a LoopConfig<N>,
    pub dist: Disturbances<'a, N>,
    pub observer: Option<Box<dyn FlowObserver<N>>>,
    /// The controller and observer on a clock ([`LoopConfig::clock`]); the continuous
    /// observer is then absent, the torque held between samples.
    pub digital: Option<Digital<N>>,
    /// Why the controller clock's component could not be built (the run then stops at once).
    pub setup_error: Option<LoopError>,
}

impl<'a, const N: usize> ClosedLoop<'a, N> {
    /// The loop of `cfg` at the start of a run (the observer's error weighted by
    /// `observer_weight` in step-size control).
    pub fn new(
        ctrl: &'a Controller,
        model: &'a Model<N>,
        gait: &'a Gait<N>,
        cfg: &'a LoopConfig<N>,
        dist: Disturbances<'a, N>,
        observer_weight: f64,
    ) -> Self {
        let (digital, mut setup_error) = match cfg
            .clock
            .map(|c| Digital::new(c, &cfg.compensation, ctrl, model, gait, &cfg.disturbances))
        {
            None => (None, None),
            Some(Ok(d)) => (Some(d), None),
            Some(Err(e)) => (None, Some(LoopError::Component(e))),
        };
        let observer = match cfg.compensation.family() {
            Some(f) if cfg.clock.is_none() => {
                let flow = f.flow(model, &cfg.disturbances, observer_weight);
                if flow.is_none() {
                    setup_error = Some(LoopError::ClockOnly(f.name().to_string()));
                }
                flow
            }
            _ => None,
        };
        ClosedLoop {
            ctrl,
            model,
            gait,
            cfg,
            dist,
            observer,
            digital,
            setup_error,
        }
    }

    /// The robot that moves: the plant when it is mismatched, else the controller's model.
    pub fn plant(&self) -> &'a Model<N> {
        self.cfg.plant_or(self.model)
    }

    /// [`ClosedLoop::eval_into`] into a new buffer.
    pub fn eval(
        &self,
        data: &mut Data<N>,
        t: f64,
        q: &VecN<N>,
        qd: &VecN<N>,
        observed: Observed<N>,
    ) -> Result<LoopEval<N>, LoopError> {
        let mut out = LoopEval::zeroed();
        self.eval_into(data, t, q, qd, observed, None, &mut out)?;
        if self.digital.is_some() {
            // Under a held torque the outputs are not needed to move; the record wants them.
            self.gait.outputs_into(q, qd, &mut out.terms.outputs);
        }
        Ok(out)
    }

    /// The closed loop into a reused `out` (the integrator's hot path).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn eval_into(
        &self,
        data: &mut Data<N>,
        t: f64,
        q: &VecN<N>,
        qd: &VecN<N>,
        observed: Observed<N>,
        prepared: Option<&Prepared<N>>,
        out: &mut LoopEval<N>,
    ) -> Result<(), LoopError> {
        if let Some(dg) = &self.digital {
            return self.eval_held(dg, data, t, q, qd, false, out);
        }
        let (ctrl, model, gait, cfg) = (self.ctrl, self.model, self.gait, self.cfg);
        // What the controller and the observer see: the state, or the state plus sensor noise
        // (sampled once per stage: an implicit stage's solve already did).
        let noise = match prepared {
            Some(p) => p.noise,
            None => cfg.noise.as_ref().map(|n| n.at(t)),
        };
        let (qm, qdm) = match noise {
            Some((nq, nqd)) => (q + nq, qd + nqd),
            None => (*q, *qd),
        };
        if prepared.is_some() {
            // `data` holds the kinematics and M of the measured q (an implicit stage's solve).
            nonlinear_effects_after_kinematics(model, data, &qdm);
            unsaturated_after_dynamics(ctrl, data, gait, &qm, &qdm, &mut out.terms)
        } else {
            unsaturated_into(ctrl, model, data, gait, &qm, &qdm, &mut out.terms)
        }?;
        let c = &out.terms;
        // The plant's dynamics at the true state: the controller's terms when they are the
        // same (no mismatch, no noise; `data` then holds the kinematics of q), else its own.
        let separate = cfg.plant.is_some() || noise.is_some();
        let (plant_m_inv, plant_h) = if separate {
            mass_and_nonlinear_effects(self.plant(), data, q, qd);
            let m_inv = spd_inverse(&data.m).map_err(LoopError::Plant)?;
            (m_inv, data.h)
        } else {
            (c.m_inv, c.h)
        };
        let d = self.dist.total(self.plant(), data, t);
        if !d.iter().all(|v| v.is_finite()) {
            return Err(LoopError::Disturbance(t));
        }
        let (dhat, comp) = match (&cfg.compensation, &self.observer) {
            (_, Some(o)) => {
                let e = match observed {
                    Observed::Estimate(v) => v,
                    Observed::Error(v) => {
                        let noisy = noise.as_ref().map(|n| Noisy {
                            t,
                            qd: &n.1,
                            q: &qm,
                            m: &c.m,
                            m_inv: &c.m_inv,
                            terms: c,
                        });
                        o.estimate(&v, &d, noisy.as_ref())
                    }
                };
                (e, Some(e))
            }
            (Compensation::Ideal, _) => (VecN::<N>::zeros(), Some(d)),
            _ => (VecN::<N>::zeros(), None),
        };
        let u = c.compensated(ctrl, model, comp.as_ref());
        let bu = ControlTerms::<N>::actuate(&u);
        let qdd = plant_m_inv * (bu + d - plant_h);
        let (zdot, dhat_dot) = match &self.observer {
            // (16) with the controller's model at the measured state.
            Some(o) => {
                let input = FlowInput {
                    t,
                    q: &qm,
                    qd: &qdm,
                    m: &c.m,
                    m_inv: &c.m_inv,
                    h: &c.h,
                    bu: &bu,
                    qdd: &qdd,
                    terms: c,
                };
                o.rates(&input, &dhat)
            }
            None => (VecN::<N>::zeros(), VecN::<N>::zeros()),
        };
        out.qdd = qdd;
        out.zdot = zdot;
        out.dhat_dot = dhat_dot;
        out.u = u;
        out.d = d;
        out.dhat = dhat;
        Ok(())
    }
}

impl<const N: usize> ClosedLoop<'_, N> {
    /// The plant under the held torque of a digital controller: `q̈ = M⁻¹(B τ(t) + d − h)` at
    /// the true state, with the controller's estimate ([`ClosedLoop::eval`] adds the outputs).
    ///
    /// `reuse`: `data` already holds the plant's kinematics, `M` (its Cholesky factor in
    /// `data.chol`) and `h` at exactly this `(q, q̇)` — a segment's first evaluation at the
    /// previous segment's last state, where only the held torque changed.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn eval_held(
        &self,
        dg: &Digital<N>,
        data: &mut Data<N>,
        t: f64,
        q: &VecN<N>,
        qd: &VecN<N>,
        reuse: bool,
        out: &mut LoopEval<N>,
    ) -> Result<(), LoopError> {
        let plant = self.plant();
        if !reuse {
            mass_and_nonlinear_effects(plant, data, q, qd);
            let m = data.m;
            if !cholesky_in_place(&m, &mut data.chol) {
                return Err(LoopError::Plant(DynamicsError::NotPositiveDefinite));
            }
        }
        let d = self.dist.total(plant, data, t);
        if !d.iter().all(|v| v.is_finite()) {
            return Err(LoopError::Disturbance(t));
        }
        let u = dg.held.torque(t);
        let mut qdd = ControlTerms::<N>::actuate(&u) + d - data.h;
        cholesky_solve(&data.chol, &mut qdd);
        out.qdd = qdd;
        out.zdot = VecN::<N>::zeros();
        out.dhat_dot = VecN::<N>::zeros();
        out.u = u;
        out.d = d;
        out.dhat = dg.dhat;
        Ok(())
    }
}

impl<const N: usize> ClosedLoop<'_, N> {
    /// A sample of the digital controller at `t` with the plant in `(q, q̇)`
    /// ([`Digital::sample`]); nothing without a controller clock.
    pub(crate) fn sample(
        &mut self,
        data: &mut Data<N>,
        t: f64,
        q: &VecN<N>,
        qd: &VecN<N>,
        regular: bool,
    ) -> Result<(), Fall> {
        let plant = self.cfg.plant_or(self.model);
        match self.digital.as_mut() {
            Some(dg) => dg.sample(
                plant,
                &self.dist,
                self.cfg.noise.as_ref(),
                data,
                t,
                q,
                qd,
                regular,
            ),
            None => Ok(()),
        }
    }
}

/// `(q, q̇, ẽ)` from a state `[q, q̇]` or `[q, q̇, ẽ]` (ẽ = 0 without an observer).
pub(crate) fn unpack<const N: usize>(x: &[f64]) -> (VecN<N>, VecN<N>, VecN<N>) {
    let q = VecN::<N>::from_column_slice(&x[..N]);
    let qd = VecN::<N>::from_column_slice(&x[N..2 * N]);
    let err = if x.len() == 3 * N {
        VecN::<N>::from_column_slice(&x[observer_offset::<N>()..])
    } else {
        VecN::<N>::zeros()
    };
    (q, qd, err)
}

/// The closed-loop right-hand side in `(q, q̇, ẽ = d̂ − d)`, split for the ARK: the observer's
/// fast part `f_I = −L(q) ẽ` (zero on q, q̇), everything else explicit.
pub(crate) struct LoopRhs<'a, const N: usize> {
    pub lp: ClosedLoop<'a, N>,
    /// Scratch for the integrator's evaluations and for the monitor between steps.
    pub data: Data<N>,
    /// The implicit stage just solved, whose kinematics and `M` (of the measured q) `data`
    /// then holds for the stage's evaluation.
    prepared: Option<Prepared<N>>,
    /// The last evaluation with `f_stiff` (the ARK's step ends), for the fall checks, with what
    /// the statistics need there (not on a controller clock, whose evaluations leave out y).
    pub last: Option<(f64, [VecN<N>; 3], VecN<N>, Option<StatPoint>)>,
    /// The statistics' point of the last [`LoopRhs::at`] (cleared by every right-hand side, so
    /// it holds only between a step's end and the next step).
    at_point: Option<(f64, [VecN<N>; 3], StatPoint)>,
    scratch: LoopEval<N>,
    /// A digital controller's plant evaluations: their workspace, and the state it holds the
    /// dynamics of.
    held_data: Data<N>,
    held_at: Option<(VecN<N>, VecN<N>)>,
    /// The end of the current integration segment (a profile breakpoint, a noise sample or the
    /// end of the run): the disturbances are evaluated there as their limit from the left, so
    /// that the steps ending there see the slope of the piece they integrate.
    pub segment_end: f64,
}

/// What an implicit stage's solve leaves for the stage's evaluation: its time and q, and the
/// sensor-noise sample it measured q with (`data` holds the kinematics and M of that q).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Prepared<const N: usize> {
    t: f64,
    q: VecN<N>,
    noise: Option<(VecN<N>, VecN<N>)>,
}

impl<'a, const N: usize> LoopRhs<'a, N> {
    pub fn new(lp: ClosedLoop<'a, N>) -> Self {
        LoopRhs {
            data: Data::new(lp.model),
            held_data: Data::new(lp.plant()),
            lp,
            prepared: None,
            last: None,
            at_point: None,
            scratch: LoopEval::zeroed(),
            held_at: None,
            segment_end: f64::INFINITY,
        }
    }

    /// The state `[q, q̇]` at the start of a run, with an observer `[q, q̇, ẽ]` where
    /// `ẽ(0) = d̂(0) − d(0, q0)`: the estimate starts at `dhat0`, or at `d̂(0) = 0` without one.
    pub fn initial_state(
        &mut self,
        q0: &VecN<N>,
        qd0: &VecN<N>,
        dhat0: Option<&VecN<N>>,
    ) -> Vec<f64> {
        let mut x = [q0.as_slice(), qd0.as_slice()].concat();
        if let Some(o) = &self.lp.observer {
            let plant = self.lp.plant();
            forward_kinematics(plant, &mut self.data, q0);
            let d0 = self.lp.dist.total(plant, &self.data, 0.0);
            let e0 = match dhat0 {
                Some(dhat) => o.error(dhat, &d0, None),
                None => o.initial_error(&d0),
            };
            x.extend_from_slice(e0.as_slice());
        }
        x
    }

    /// The time the closed loop is evaluated at: at the segment's end, the float just below it
    /// (the profiles' pieces are closed on the left).
    fn clock(&self, t: f64) -> f64 {
        let end = self.segment_end;
        if t >= end && end > 0.0 && end.is_finite() {
            f64::from_bits(end.to_bits() - 1)
        } else {
            t
        }
    }

    /// The closed loop at a state `(q, q̇, ẽ)` of the run, into a new buffer (scratch `data`).
    pub fn at(
        &mut self,
        t: f64,
        q: &VecN<N>,
        qd: &VecN<N>,
        err: &VecN<N>,
    ) -> Result<LoopEval<N>, LoopError> {
        // `data` will no longer hold a stage's kinematics.
        self.prepared = None;
        let e = self
            .lp
            .eval(&mut self.data, t, q, qd, Observed::Error(*err))?;
        self.at_point = Some((t, [*q, *qd, *err], StatPoint::of(&e)));
        Ok(e)
    }

    /// What the statistics need at a state `(q, q̇, ẽ)` of the step just accepted, as that
    /// step's flow saw it (at its segment's end, the limit from the left): from the integrator's
    /// or the fall checks' evaluation of this state when there was one (`None`: the loop cannot
    /// be evaluated there).
    pub fn stat_point(
        &mut self,
        t: f64,
        q: &VecN<N>,
        qd: &VecN<N>,
        err: &VecN<N>,
    ) -> Option<StatPoint> {
        let t = self.clock(t);
        let state = [*q, *qd, *err];
        let last = self.last.and_then(|(tc, st, _, p)| Some((tc, st, p?)));
        if let Some((_, _, p)) = [last, self.at_point]
            .into_iter()
            .flatten()
            .find(|&(tc, st, _)| tc == t && st == state)
        {
            return Some(p);
        }
        if let Some(dg) = &self.lp.digital {
            // Under a held torque the point needs no dynamics: the torque and the estimate are
            // held, d needs the kinematics, y the outputs at the state.
            self.prepared = None;
            let plant = self.lp.plant();
            forward_kinematics(plant, &mut self.data, q);
            let d = self.lp.dist.total(plant, &self.data, t);
            let mut o = crate::gait::Outputs::zeroed();
            self.lp.gait.outputs_into(q, qd, &mut o);
            let u = dg.held.torque(t);
            let p = StatPoint {
                u: u.norm(),
                y2: o.y.norm_squared(),
                e2: (dg.dhat - d).norm_squared(),
            };
            return [p.u, p.y2, p.e2].iter().all(|v| v.is_finite()).then_some(p);
        }
        self.at(t, q, qd, err).ok().map(|e| StatPoint::of(&e))
    }
}

impl<const N: usize> SplitSystem for LoopRhs<'_, N> {
    type Error = LoopError;

    fn eval(
        &mut self,
        t: f64,
        x: &[f64],
        dx: &mut [f64],
        f_stiff: Option<&mut [f64]>,
    ) -> Result<(), LoopError> {
        let (q, qd, err) = unpack::<N>(x);
        self.at_point = None;
        let t_step = t;
        let t = self.clock(t);
        let prepared = self.prepared.take().filter(|p| p.t == t && p.q == q);
        if let Some(dg) = &self.lp.digital {
            // The plant under the held torque, in a workspace of its own: a state evaluated
            // last (the previous segment's end) needs only the new torque and d(t).
            let reuse = self.held_at == Some((q, qd));
            self.held_at = None;
            self.lp.eval_held(
                dg,
                &mut self.held_data,
                t,
                &q,
                &qd,
                reuse,
                &mut self.scratch,
            )?;
            self.held_at = Some((q, qd));
        } else {
            self.lp.eval_into(
                &mut self.data,
                t,
                &q,
                &qd,
                Observed::Error(err),
                prepared.as_ref(),
                &mut self.scratch,
            )?;
        }
        let e = &self.scratch;
        dx[..N].copy_from_slice(qd.as_slice());
        dx[N..2 * N].copy_from_slice(e.qdd.as_slice());
        if dx.len() == 3 * N {
            // d/dt (d̂ − d) with `data` still holding the kinematics of q.
            let d_dot = self.lp.dist.total_rate(self.lp.model, &self.data, t, &qd);
            dx[observer_offset::<N>()..].copy_from_slice((e.dhat_dot - d_dot).as_slice());
        }
        if self.lp.digital.is_some() {
            // Held torque: the last evaluation is the step's end (DOPRI5's last stage is at its
            // end state), which the fall checks then need not repeat.
            self.last = Some((t_step, [q, qd, err], e.qdd, None));
        }
        if let Some(fs) = f_stiff {
            fs[..observer_offset::<N>()].fill(0.0);
            if let Some(o) = &self.lp.observer {
                fs[observer_offset::<N>()..]
                    .copy_from_slice(o.stiff(&e.terms.m_inv, &err).as_slice());
            }
            // A step end: the fall checks and the statistics will look at this state.
            self.last = Some((t, [q, qd, err], e.qdd, Some(StatPoint::of(e))));
        }
        Ok(())
    }

    /// The observer's components are held to the accuracy of the velocities they act on
    /// ([`FlowObserver::error_scale`]).
    fn error_scale(&self, tol: &Tolerances, x0: &[f64], x1: &[f64], k: usize) -> f64 {
        match &self.lp.observer {
            Some(o) if k >= observer_offset::<N>() => {
                let v = k - N;
                o.error_scale(tol.atol + tol.rtol * x0[v].abs().max(x1[v].abs()))
            }
            _ => tol.atol + tol.rtol * x0[k].abs().max(x1[k].abs()),
        }
    }

    /// The observer's implicit stage ([`FlowObserver::solve_stage`]) with M at the stage's own q
    /// (final already: f_I is zero on q) as the observer sees it. The kinematics and M stay
    /// in `data` for the stage's evaluation.
    fn solve_stage(&mut self, t: f64, c: f64, x: &mut [f64]) -> Result<(), LoopError> {
        let Some(o) = self.lp.observer.as_ref() else {
            return Ok(());
        };
        let t = self.clock(t);
        let (q, _, r) = unpack::<N>(x);
        let noise = self.lp.cfg.noise.as_ref().map(|n| n.at(t));
        let qm = match noise {
            Some((nq, _)) => q + nq,
            None => q,
        };
        let m = *crba(self.lp.model, &mut self.data, &qm);
        self.prepared = Some(Prepared { t, q, noise });
        let v = o.solve_stage(&m, c, &r).map_err(LoopError::ObserverStage)?;
        x[observer_offset::<N>()..].copy_from_slice(v.as_slice());
        Ok(())
    }
}
