//! The hybrid simulation of a walking biped: swing phases integrated with DOPRI5, impacts
//! located on the switching surface (eq. 5), the impact map and leg swap (eq. 6) applied, and
//! falls detected and explained.

use super::ode::{DenseStep, Dopri5, Event, OdeError, Outcome, Tolerances};
use crate::control::{nominal, ControlTerms, Controller};
use crate::gait::Gait;
use crate::model::*;
use nalgebra::Vector2;

/// Simulation settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    /// Simulated time, s.
    pub duration: f64,
    pub tol: Tolerances,
    /// Rate of the recorded time series, Hz (from the dense output).
    pub output_rate: f64,
    /// A step lasting longer than this many nominal step times means the robot stopped walking.
    pub step_timeout_factor: f64,
    /// The hip falling below this fraction of its standing height is a fall.
    pub hip_min_fraction: f64,
    /// Largest torso tilt from vertical, rad.
    pub torso_limit: f64,
    /// Stop after this many impacts (e.g. 1 for a Poincaré map).
    pub stop_after_steps: Option<usize>,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            duration: 10.0,
            tol: Tolerances::default(),
            output_rate: 200.0,
            step_timeout_factor: 3.0,
            hip_min_fraction: 0.5,
            torso_limit: 1.0,
            stop_after_steps: None,
        }
    }
}

/// One recorded instant.
#[derive(Debug, Clone, Copy)]
pub struct Sample<const N: usize> {
    pub t: f64,
    pub step: usize,
    pub q: VecN<N>,
    pub qd: VecN<N>,
    /// Torques (first N−1 entries).
    pub u: VecN<N>,
    /// Outputs and their rates (first N−1 entries).
    pub y: VecN<N>,
    pub y_dot: VecN<N>,
    pub theta: f64,
    pub theta_dot: f64,
    /// Stance ground reaction `[F_t, F_n]`.
    pub grf: Vector2<f64>,
    /// Hip position in the world, x from the start.
    pub hip: Vector2<f64>,
}

/// One impact.
#[derive(Debug, Clone, Copy)]
pub struct ImpactRecord<const N: usize> {
    pub t: f64,
    /// Index of the step that ended.
    pub step: usize,
    pub q_minus: VecN<N>,
    pub qd_minus: VecN<N>,
    pub q_plus: VecN<N>,
    pub qd_plus: VecN<N>,
    pub impulse: Vector2<f64>,
    pub step_length: f64,
    pub step_time: f64,
    pub theta_dot_minus: f64,
}

/// The outcome of a simulation.
#[derive(Debug, Clone)]
pub struct SimResult<const N: usize> {
    pub samples: Vec<Sample<N>>,
    pub impacts: Vec<ImpactRecord<N>>,
    pub fell: bool,
    pub fall_time: Option<f64>,
    pub fall_reason: Option<String>,
    /// Simulated time reached.
    pub t_end: f64,
    pub steps: usize,
    /// Forward hip travel, m.
    pub distance: f64,
    pub average_speed: f64,
    pub rhs_evaluations: usize,
    /// State at the end: after the last impact's relabelling if the run stopped on an impact.
    pub final_q: VecN<N>,
    pub final_qd: VecN<N>,
}

struct SwingFoot<'a, const N: usize> {
    model: &'a Model<N>,
    data: Data<N>,
}

impl<const N: usize> Event for SwingFoot<'_, N> {
    fn value(&mut self, _t: f64, x: &[f64]) -> f64 {
        let q = VecN::<N>::from_column_slice(&x[..N]);
        swing_foot(self.model, &mut self.data, &q)[1]
    }
}

fn split<const N: usize>(x: &[f64]) -> (VecN<N>, VecN<N>) {
    (
        VecN::<N>::from_column_slice(&x[..N]),
        VecN::<N>::from_column_slice(&x[N..2 * N]),
    )
}

/// Closed-loop accelerations and the controller terms at a state.
fn closed_loop<const N: usize>(
    ctrl: &Controller,
    model: &Model<N>,
    data: &mut Data<N>,
    gait: &Gait<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> Result<(VecN<N>, ControlTerms<N>), String> {
    let c = nominal(ctrl, model, data, gait, q, qd).map_err(|e| e.to_string())?;
    let tau = ControlTerms::<N>::actuate(&c.u);
    Ok((c.m_inv * (tau - c.h), c))
}

/// Simulate walking from `(q0, q̇0)` at the start of a step. `nominal_step_time` (from the
/// zero dynamics) sets the stop-walking timeout.
pub fn simulate<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    ctrl: &Controller,
    q0: &VecN<N>,
    qd0: &VecN<N>,
    settings: &SimSettings,
    nominal_step_time: f64,
) -> SimResult<N> {
    let mut x = vec![0.0; 2 * N];
    x[..N].copy_from_slice(q0.as_slice());
    x[N..].copy_from_slice(qd0.as_slice());
    let mut ode = Dopri5::new(2 * N, settings.tol);
    let mut rhs_data = Data::new(model);
    let mut obs_data = Data::new(model);
    let mut event = SwingFoot {
        model,
        data: Data::new(model),
    };
    let hip_stand = {
        let mut d = Data::new(model);
        forward_kinematics(model, &mut d, &VecN::<N>::zeros());
        frame_position(model, &d, model.hip)[1]
    };
    let mut t = 0.0;
    let mut step = 0usize;
    let mut step_start = 0.0;
    let mut foot_x = 0.0;
    let hip_x0 = {
        let mut d = Data::new(model);
        forward_kinematics(model, &mut d, q0);
        frame_position(model, &d, model.hip)[0]
    };
    let mut samples = Vec::new();
    let mut impacts = Vec::new();
    let mut fall: Option<(f64, String)> = None;
    let mut next_out: f64 = 0.0;
    let dt_out = if settings.output_rate > 0.0 {
        1.0 / settings.output_rate
    } else {
        f64::INFINITY
    };
    if !dt_out.is_finite() {
        next_out = f64::INFINITY;
    }
    let mut buf = vec![0.0; 2 * N];

    let mut rhs = |_t: f64, x: &[f64], dx: &mut [f64]| -> Result<(), String> {
        let (q, qd) = split::<N>(x);
        let (qdd, _) = closed_loop(ctrl, model, &mut rhs_data, gait, &q, &qd)?;
        dx[..N].copy_from_slice(qd.as_slice());
        dx[N..].copy_from_slice(qdd.as_slice());
        Ok(())
    };

    while t < settings.duration && fall.is_none() {
        let mut reason: Option<(f64, String)> = None;
        let cur_step = step;
        let cur_foot = foot_x;
        let mut observer = |s: &DenseStep| -> bool {
            // Record at the fixed output rate.
            while next_out <= s.t1 + 1e-12 && next_out <= settings.duration + 1e-12 {
                s.eval(next_out.min(s.t1), &mut buf);
                let (q, qd) = split::<N>(&buf);
                if let Ok((qdd, c)) = closed_loop(ctrl, model, &mut obs_data, gait, &q, &qd) {
                    let grf = stance_force(model, &mut obs_data, &q, &qd, &qdd);
                    forward_kinematics(model, &mut obs_data, &q);
                    let hip = frame_position(model, &obs_data, model.hip);
                    samples.push(Sample {
                        t: next_out,
                        step: cur_step,
                        q,
                        qd,
                        u: c.u,
                        y: c.outputs.y,
                        y_dot: c.outputs.y_dot,
                        theta: c.outputs.theta,
                        theta_dot: c.outputs.theta_dot,
                        grf,
                        hip: Vector2::new(cur_foot + hip[0] - hip_x0, hip[1]),
                    });
                }
                next_out += dt_out;
            }
            // Fall checks at the end of every accepted step.
            let (q, qd) = {
                s.eval(s.t1, &mut buf);
                split::<N>(&buf)
            };
            match check_state(
                model,
                &mut obs_data,
                gait,
                ctrl,
                &q,
                &qd,
                settings,
                hip_stand,
            ) {
                Some(r) => {
                    reason = Some((s.t1, r));
                    false
                }
                None => {
                    if s.t1 - step_start > settings.step_timeout_factor * nominal_step_time {
                        reason = Some((
                            s.t1,
                            format!(
                                "stopped walking: step {} has lasted {:.3} s, over {} × the gait's step time {:.3} s",
                                cur_step + 1,
                                s.t1 - step_start,
                                settings.step_timeout_factor,
                                nominal_step_time
                            ),
                        ));
                        return false;
                    }
                    true
                }
            }
        };
        let res = ode.integrate(
            &mut rhs,
            t,
            &mut x,
            settings.duration,
            Some(&mut event),
            &mut observer,
        );
        match res {
            Err(e) => {
                let te = match &e {
                    OdeError::Rhs { t, .. }
                    | OdeError::NonFinite { t }
                    | OdeError::StepTooSmall { t, .. } => *t,
                    OdeError::TooManySteps(_) => t,
                };
                fall = Some((te, format!("numerical failure: {e}")));
                t = te;
            }
            Ok((te, outcome)) => {
                t = te;
                if let Some(r) = reason {
                    fall = Some(r);
                    t = fall.as_ref().unwrap().0;
                    break;
                }
                if let Outcome::Event { .. } = outcome {
                    let (q, qd) = split::<N>(&x);
                    let foot = swing_foot(model, &mut obs_data, &q);
                    let s = gait.phase(gait.theta(&q));
                    if foot[0] <= 0.0 || s < 0.5 {
                        fall = Some((
                            te,
                            format!(
                                "the swing foot scuffed the ground at s = {s:.3}, {:.3} m {} the stance foot",
                                foot[0].abs(),
                                if foot[0] <= 0.0 { "behind" } else { "ahead of" }
                            ),
                        ));
                        break;
                    }
                    match impact_map(model, &mut obs_data, &q, &qd) {
                        Err(e) => {
                            fall = Some((te, format!("numerical failure in the impact map: {e}")));
                        }
                        Ok(r) => {
                            let problems = r.problems();
                            if !problems.is_empty() {
                                fall = Some((
                                    te,
                                    format!("impact {}: {}", step + 1, problems.join("; ")),
                                ));
                                break;
                            }
                            impacts.push(ImpactRecord {
                                t: te,
                                step,
                                q_minus: q,
                                qd_minus: qd,
                                q_plus: r.q_plus,
                                qd_plus: r.qd_plus,
                                impulse: r.impulse,
                                step_length: foot[0],
                                step_time: te - step_start,
                                theta_dot_minus: gait.theta(&qd),
                            });
                            foot_x += foot[0];
                            x[..N].copy_from_slice(r.q_plus.as_slice());
                            x[N..].copy_from_slice(r.qd_plus.as_slice());
                            step += 1;
                            step_start = te;
                            if settings.stop_after_steps.is_some_and(|n| step >= n) {
                                break;
                            }
                        }
                    }
                }
            }
        }
    }
    let distance = {
        let (q, _) = split::<N>(&x);
        forward_kinematics(model, &mut obs_data, &q);
        foot_x + frame_position(model, &obs_data, model.hip)[0] - hip_x0
    };
    let (final_q, final_qd) = split::<N>(&x);
    SimResult {
        final_q,
        final_qd,
        samples,
        impacts,
        fell: fall.is_some(),
        fall_time: fall.as_ref().map(|f| f.0),
        fall_reason: fall.map(|f| f.1),
        t_end: t,
        steps: step,
        distance,
        average_speed: if t > 0.0 { distance / t } else { 0.0 },
        rhs_evaluations: ode.evaluations,
    }
}

/// The fall rules at one state; `Some(reason)` if the robot has fallen.
#[allow(clippy::too_many_arguments)]
fn check_state<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    gait: &Gait<N>,
    ctrl: &Controller,
    q: &VecN<N>,
    qd: &VecN<N>,
    settings: &SimSettings,
    hip_stand: f64,
) -> Option<String> {
    let (qdd, _) = match closed_loop(ctrl, model, data, gait, q, qd) {
        Ok(v) => v,
        Err(e) => return Some(format!("controller failure: {e}")),
    };
    let grf = stance_force(model, data, q, qd, &qdd);
    forward_kinematics(model, data, q);
    let hip = frame_position(model, data, model.hip);
    if hip[1] < settings.hip_min_fraction * hip_stand {
        return Some(format!(
            "hip too low: {:.3} m above the stance foot (limit {:.3} m)",
            hip[1],
            settings.hip_min_fraction * hip_stand
        ));
    }
    for (i, f) in model.frames.iter().enumerate() {
        if i == model.swing_foot || (f.body == 0 && f.offset.norm() == 0.0) {
            continue;
        }
        let p = frame_position(model, data, i);
        if p[1] < -1e-6 {
            return Some(format!("'{}' is {:.3} m below the ground", f.name, -p[1]));
        }
    }
    if let Some(ti) = model.torso {
        // The torso frame's z axis points along the torso (upright at q = 0).
        let a = frame_angle(model, data, ti);
        let tilt =
            (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        if tilt.abs() > settings.torso_limit {
            return Some(format!(
                "torso tilted {:.1}° from vertical (limit {:.1}°)",
                tilt.to_degrees(),
                settings.torso_limit.to_degrees()
            ));
        }
    }
    if grf[1] <= 0.0 {
        return Some(format!(
            "the stance foot lifted off (normal force {:.2} N)",
            grf[1]
        ));
    }
    if grf[0].abs() > model.mu * grf[1] {
        return Some(format!(
            "the stance foot slipped: friction ratio |F_t|/F_n = {:.3} > μ = {}",
            grf[0].abs() / grf[1],
            model.mu
        ));
    }
    if gait.theta(qd) <= 0.0 {
        return Some(format!(
            "stopped walking: the phase rate θ̇ = {:.4} rad/s reversed",
            gait.theta(qd)
        ));
    }
    None
}
