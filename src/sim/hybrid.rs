//! The hybrid system: flow (the closed-loop swing phase) until the first event, then the jump,
//! repeated. The components own their flows and jumps — [`LoopRhs`] the right-hand side, the
//! disturbances and the observer their states and impact jumps, [`jump`] the touch-down,
//! [`FallRules`] the located falls, [`Recorder`] the time series — and this loop only
//! orchestrates them.

use super::ark::Ark548;
use super::closed_loop::{observer_offset, ClosedLoop, LoopRhs};
use super::config::{Integrator, LoopConfig, SimSettings};
use super::fall::Fall;
use super::falls::FallRules;
use super::ode::{DenseStep, Dopri5, Outcome};
use super::record::{Recorder, SimResult};
use super::stepper::Stepper;
use super::touchdown::{jump, SwitchingSurface, Walk};
use crate::control::Controller;
use crate::disturbance::Disturbances;
use crate::gait::Gait;
use crate::model::*;

/// Simulate walking from `(q0, q̇0)` at the start of a step with the nominal controller.
/// `nominal_step_time` (from the zero dynamics) sets the stop-walking timeout.
pub fn simulate<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    ctrl: &Controller,
    q0: &VecN<N>,
    qd0: &VecN<N>,
    settings: &SimSettings,
    nominal_step_time: f64,
) -> SimResult<N> {
    let (cfg, t_step) = (LoopConfig::default(), nominal_step_time);
    simulate_loop(model, gait, ctrl, &cfg, q0, qd0, settings, t_step)
}

/// Simulate walking with a compensation (NDOB, ideal) and disturbances. The observer starts at
/// `z(0) = −p(q̇(0))`, i.e. `d̂(0) = 0`. DOPRI5 integrates the robot alone, the
/// implicit–explicit ARK5(4) a loop with the stiff observer ([`Integrator::Auto`]).
#[allow(clippy::too_many_arguments)]
pub fn simulate_loop<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    ctrl: &Controller,
    cfg: &LoopConfig<N>,
    q0: &VecN<N>,
    qd0: &VecN<N>,
    settings: &SimSettings,
    nominal_step_time: f64,
) -> SimResult<N> {
    let start = Start {
        q0,
        qd0,
        dhat0: None,
    };
    simulate_from(model, gait, ctrl, cfg, start, settings, nominal_step_time)
}

/// Where a run starts: the robot's state and, with an observer, its estimate `d̂(0)` (`None`:
/// `d̂(0) = 0`).
#[derive(Debug, Clone, Copy)]
pub struct Start<'a, const N: usize> {
    /// Positions at the start of a step.
    pub q0: &'a VecN<N>,
    /// Velocities.
    pub qd0: &'a VecN<N>,
    /// The continuous observer's estimate at the start (ignored without one; a sampled
    /// observer on a controller clock starts at `d̂ = 0`).
    pub dhat0: Option<&'a VecN<N>>,
}

/// [`simulate_loop`] from a given start, the observer's estimate included: the map a
/// Poincaré analysis of the robot and its observer together iterates.
pub fn simulate_from<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    ctrl: &Controller,
    cfg: &LoopConfig<N>,
    start: Start<N>,
    settings: &SimSettings,
    nominal_step_time: f64,
) -> SimResult<N> {
    let Start { q0, qd0, dhat0 } = start;
    let dist = Disturbances::start(&cfg.disturbances, cfg.plant_or(model));
    let lp = ClosedLoop::new(ctrl, model, gait, cfg, dist, settings.observer_error_weight);
    let use_ark = match settings.integrator {
        Integrator::Auto => lp.observer.as_ref().is_some_and(|o| o.is_stiff()),
        Integrator::Dopri5 => false,
        Integrator::Ark548 => true,
    };
    let rules = FallRules::new(settings, cfg.plant_or(model), nominal_step_time);
    let mut sys = LoopRhs::new(lp);
    let x = sys.initial_state(q0, qd0, dhat0);
    if use_ark {
        let mut a = Ark548::new(x.len(), settings.tol);
        a.second_order = N;
        a.fast = observer_offset::<N>(); // the observer's error is the fast block
        run(&mut a, sys, x, settings, rules)
    } else {
        let d = Dopri5::new(x.len(), settings.tol);
        run(&mut { d }, sys, x, settings, rules)
    }
}

/// The hybrid loop: flow until the first event (touch-down, a disturbance's onset, a fall, the
/// end of a segment), then its jump.
fn run<S: Stepper, const N: usize>(
    stepper: &mut S,
    mut sys: LoopRhs<N>,
    mut x: Vec<f64>,
    settings: &SimSettings,
    rules: FallRules,
) -> SimResult<N> {
    let (gait, plant) = (sys.lp.gait, sys.lp.plant());
    let q0 = VecN::<N>::from_column_slice(&x[..N]);
    let mut rec = Recorder::new(settings, hip_position(plant, &mut sys.data, &q0)[0]);
    let mut surface = SwitchingSurface::new(plant, gait);
    let mut walk = Walk::<N>::default();
    let mut fall: Option<(f64, Fall)> = None;
    let mut buf = vec![0.0; x.len()];
    let mut t = 0.0;
    // A digital controller takes its first sample at the start.
    if let Some(error) = sys.lp.setup_error.take() {
        let when = " at the start";
        fall = Some((0.0, Fall::Controller { when, error }));
    } else if sys.lp.digital.is_some() {
        let qd0 = VecN::<N>::from_column_slice(&x[N..2 * N]);
        if let Err(f) = sys.lp.sample(&mut sys.data, 0.0, &q0, &qd0, true) {
            fall = Some((0.0, f));
        }
    }
    while t < settings.duration && fall.is_none() {
        // The flow, to the next event. No step crosses a corner of a disturbance profile or a
        // sensor-noise sample (where the measurement's slope changes).
        surface.onset_theta = sys.lp.dist.onset_theta(gait, walk.step + 1);
        let t_stop = (sys.lp.cfg.noise.as_ref())
            .map_or(settings.duration, |n| n.next_sample_after(t))
            .min(sys.lp.dist.next_breakpoint(t).unwrap_or(f64::INFINITY))
            .min(
                sys.lp
                    .digital
                    .as_ref()
                    .map_or(f64::INFINITY, |d| d.next_sample()),
            )
            .min(settings.duration);
        sys.segment_end = t_stop;
        rec.begin_segment();
        let mut fell: Option<(f64, Fall, Vec<f64>)> = None;
        let mut on_step = |s: &DenseStep, sys: &mut LoopRhs<N>| {
            let f = rules.check(sys, s, &mut buf, walk.step + 1, walk.step_start);
            let t_max = f.as_ref().map_or(s.t1, |f| f.0);
            rec.record(sys, s, t_max, &mut buf, walk.step, walk.foot_x);
            fell = f;
            fell.is_none()
        };
        let res = stepper.integrate_system(
            &mut sys,
            t,
            &mut x,
            t_stop,
            Some(&mut surface),
            &mut on_step,
        );
        match res {
            Err(e) => {
                t = e.time().unwrap_or(t);
                let reason = e.to_string();
                fall = Some((t, Fall::Numerical { reason }));
            }
            Ok((te, outcome)) => {
                t = te;
                if let Some((tf, f, xf)) = fell {
                    (t, x) = (tf, xf);
                    fall = Some((tf, f));
                    break;
                }
                let Outcome::Event { .. } = outcome else {
                    // A controller sample ends the segment: the controller runs.
                    if sys
                        .lp
                        .digital
                        .as_ref()
                        .is_some_and(|d| te >= d.next_sample())
                    {
                        let (q, qd) = (
                            VecN::<N>::from_column_slice(&x[..N]),
                            VecN::<N>::from_column_slice(&x[N..2 * N]),
                        );
                        if let Err(f) = sys.lp.sample(&mut sys.data, te, &q, &qd, true) {
                            fall = Some((te, f));
                        }
                    }
                    continue;
                };
                // The jump: a disturbance's onset (the step goes on), or a touch-down.
                let (height, to_onset) = surface.parts(&x);
                if to_onset <= height {
                    let th = gait.theta(&VecN::<N>::from_column_slice(&x[..N]));
                    sys.lp.dist.start_due(gait, walk.step + 1, te, th);
                    continue;
                }
                if let Err(f) = jump(&mut sys, &mut walk, te, &mut x) {
                    fall = Some((te, f));
                    break;
                }
                if settings.stop_after_steps.is_some_and(|n| walk.step >= n) {
                    break;
                }
            }
        }
    }
    rec.finish(sys, walk, fall, &x, t, stepper.evaluations())
}
