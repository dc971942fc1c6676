//! The hybrid system: flow (the closed-loop swing phase) until the first event, then the jump,
//! repeated. The components own their flows and jumps — [`LoopRhs`] the right-hand side, the
//! disturbances and the observer their states and impact jumps, [`jump`] the touch-down,
//! [`FallRules`] the located falls, [`Recorder`] the time series — and this loop only
//! orchestrates them.

use super::ark::Ark548;
use super::closed_loop::{unpack, ClosedLoop, LoopRhs};
use super::config::{Integrator, LoopConfig, SimSettings};
use super::falls::{Fall, FallRules};
use super::ode::{DenseStep, Dopri5, OdeError, Outcome};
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
    let cfg = LoopConfig::default();
    simulate_loop(
        model,
        gait,
        ctrl,
        &cfg,
        q0,
        qd0,
        settings,
        nominal_step_time,
    )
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
    let plant = cfg.plant_or(model);
    let dist = Disturbances::start(&cfg.disturbances, plant);
    let lp = ClosedLoop::new(ctrl, model, gait, cfg, dist, settings.observer_error_weight);
    let observed = lp.observer.is_some();
    let mut sys = LoopRhs::new(lp);
    // [q, q̇] and, with an observer, its error ẽ(0) = −d(0, q0) (d̂(0) = 0).
    let mut x = [q0.as_slice(), qd0.as_slice()].concat();
    if let Some(o) = &sys.lp.observer {
        forward_kinematics(plant, &mut sys.data, q0);
        let d0 = sys.lp.dist.total(plant, &sys.data, 0.0);
        x.extend_from_slice(o.initial_error(&d0).as_slice());
    }
    let use_ark = match settings.integrator {
        Integrator::Auto => observed,
        Integrator::Dopri5 => false,
        Integrator::Ark548 => true,
    };
    let rules = FallRules {
        hip_min: settings.hip_min_fraction * hip_position(plant, &mut sys.data, &VecN::zeros())[1],
        torso_limit: settings.torso_limit,
        timeout_factor: settings.step_timeout_factor,
        step_time: nominal_step_time,
    };
    if use_ark {
        let mut a = Ark548::new(x.len(), settings.tol);
        a.second_order = N;
        a.fast = 2 * N; // the observer's error is the fast block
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
    let hip_x0 = hip_position(plant, &mut sys.data, &q0)[0];
    let mut rec = Recorder::new(settings.output_rate, settings.duration, hip_x0);
    let mut surface = SwitchingSurface {
        model: plant,
        gait,
        data: Data::new(plant),
        onset_theta: None,
    };
    let mut walk = Walk::<N>::default();
    let mut fall: Option<(f64, Fall)> = None;
    let mut buf = vec![0.0; x.len()];
    let mut t = 0.0;
    while t < settings.duration && fall.is_none() {
        // The flow, to the next event. No step crosses a corner of a disturbance profile or a
        // sensor-noise sample (where the measurement's slope changes).
        surface.onset_theta = sys.lp.dist.onset_theta(gait, walk.step + 1);
        let t_stop = (sys.lp.cfg.noise.as_ref())
            .map_or(settings.duration, |n| n.next_sample_after(t))
            .min(sys.lp.dist.next_breakpoint(t).unwrap_or(f64::INFINITY))
            .min(settings.duration);
        sys.segment_end = t_stop;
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
                t = match &e {
                    OdeError::Rhs { t, .. }
                    | OdeError::NonFinite { t }
                    | OdeError::StepTooSmall { t, .. } => *t,
                    OdeError::TooManySteps(_) => t,
                };
                fall = Some((
                    t,
                    Fall::Numerical {
                        reason: e.to_string(),
                    },
                ));
            }
            Ok((te, outcome)) => {
                t = te;
                if let Some((tf, f, xf)) = fell {
                    (t, x) = (tf, xf);
                    fall = Some((tf, f));
                    break;
                }
                let Outcome::Event { .. } = outcome else {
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
    finish(sys, walk, rec, fall, &x, t, hip_x0, stepper.evaluations())
}

/// The hip's position (world) at `q` on `model`.
fn hip_position<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
) -> nalgebra::Vector2<f64> {
    forward_kinematics(model, data, q);
    frame_position(model, data, model.hip)
}

/// The outcome of a run that ended at `t` in state `x`.
#[allow(clippy::too_many_arguments)]
fn finish<const N: usize>(
    mut sys: LoopRhs<N>,
    walk: Walk<N>,
    rec: Recorder<N>,
    fall: Option<(f64, Fall)>,
    x: &[f64],
    t: f64,
    hip_x0: f64,
    rhs_evaluations: usize,
) -> SimResult<N> {
    let (final_q, final_qd, final_err) = unpack::<N>(x);
    // The estimate the observer holds at the end (measured, as the controller used it).
    let final_dhat = (sys.lp.observer.is_some())
        .then(|| {
            sys.at(t, &final_q, &final_qd, &final_err)
                .ok()
                .map(|e| e.dhat)
        })
        .flatten();
    let plant = sys.lp.plant();
    let distance = walk.foot_x + hip_position(plant, &mut sys.data, &final_q)[0] - hip_x0;
    SimResult {
        final_q,
        final_qd,
        final_dhat,
        samples: rec.samples,
        impacts: walk.impacts,
        fell: fall.is_some(),
        fall_time: fall.as_ref().map(|f| f.0),
        fall_reason: fall.as_ref().map(|f| f.1.to_string()),
        fall: fall.map(|f| f.1),
        t_end: t,
        steps: walk.step,
        distance,
        average_speed: if t > 0.0 { distance / t } else { 0.0 },
        onsets: sys.lp.dist.onsets(),
        rhs_evaluations,
    }
}
