//! What a simulation records: the time series at a fixed rate from the dense output
//! ([`Sample`]), the impacts ([`ImpactRecord`]) and the outcome ([`SimResult`]).

use super::closed_loop::{unpack, LoopRhs};
use super::config::SimSettings;
use super::fall::Fall;
use super::ode::DenseStep;
use super::tally::{RunIntegrals, Tally};
pub use super::touchdown::ImpactRecord;
use super::touchdown::Walk;
use crate::model::*;
use nalgebra::Vector2;

/// One recorded instant.
#[derive(Debug, Clone, Copy)]
pub struct Sample<const N: usize> {
    /// Time, s.
    pub t: f64,
    /// Impacts before this instant (the step is `step + 1`).
    pub step: usize,
    /// Joint angles, rad.
    pub q: VecN<N>,
    /// Joint rates, rad/s.
    pub qd: VecN<N>,
    /// Torques (first N−1 entries).
    pub u: VecN<N>,
    /// Outputs and their rates (first N−1 entries).
    pub y: VecN<N>,
    /// Output rates (first N−1 entries).
    pub y_dot: VecN<N>,
    /// Phase variable θ = c0 q, rad.
    pub theta: f64,
    /// Its rate θ̇, rad/s.
    pub theta_dot: f64,
    /// Stance ground reaction `[F_t, F_n]`.
    pub grf: Vector2<f64>,
    /// Hip position in the world, x from the start.
    pub hip: Vector2<f64>,
    /// True generalised disturbance d, the estimate d̂ (zero without an observer), and the
    /// applied force (world frame) of a force disturbance.
    pub d: VecN<N>,
    /// The estimate d̂ (zero without an observer).
    pub dhat: VecN<N>,
    /// The applied force of the force disturbances (world frame), N.
    pub force: Vector2<f64>,
}

/// The outcome of a simulation.
#[derive(Debug, Clone)]
pub struct SimResult<const N: usize> {
    /// The time series at the output rate.
    pub samples: Vec<Sample<N>>,
    /// The impacts.
    pub impacts: Vec<ImpactRecord<N>>,
    /// Whether it fell (see `fall`).
    pub fell: bool,
    /// When the robot fell, located to 1e-9 s (see [`Fall`]).
    pub fall_time: Option<f64>,
    /// Why, in words (`fall`'s [`Display`](std::fmt::Display)).
    pub fall_reason: Option<String>,
    /// Why, as data.
    pub fall: Option<Fall>,
    /// Simulated time reached.
    pub t_end: f64,
    /// Impacts in the run.
    pub steps: usize,
    /// Forward hip travel, m.
    pub distance: f64,
    /// Distance over simulated time, m/s.
    pub average_speed: f64,
    /// Right-hand-side evaluations of the integrator.
    pub rhs_evaluations: usize,
    /// When each disturbance's profile clock started (`None`: its onset was never reached).
    pub onsets: Vec<Option<f64>>,
    /// State at the end: after the last impact's relabelling if the run stopped on an impact,
    /// at the located instant if it fell.
    pub final_q: VecN<N>,
    /// Velocities at the end (see `final_q`).
    pub final_qd: VecN<N>,
    /// The observer's estimate d̂ at the end, as the controller saw it (with the sensor noise
    /// of that instant); `None` without an observer or where the loop cannot be evaluated.
    pub final_dhat: Option<VecN<N>>,
    /// The time integrals and the peak of the statistics, from every accepted step (independent
    /// of the output rate).
    pub integrals: RunIntegrals,
}

/// Samples the run at a fixed rate from each accepted step's dense output, and accumulates the
/// statistics' integrals on every step.
pub(crate) struct Recorder<const N: usize> {
    tally: Tally,
    next_out: f64,
    dt_out: f64,
    duration: f64,
    /// The hip's starting x (world), subtracted from the recorded hip positions.
    hip_x0: f64,
    pub samples: Vec<Sample<N>>,
}

impl<const N: usize> Recorder<N> {
    /// Every `1/output_rate` s from 0 to the run's duration (nothing if the rate is 0), hip
    /// positions from `hip_x0`.
    pub fn new(settings: &SimSettings, hip_x0: f64) -> Self {
        let rate = settings.output_rate;
        let dt_out = if rate > 0.0 {
            1.0 / rate
        } else {
            f64::INFINITY
        };
        Recorder {
            tally: Tally::default(),
            next_out: if dt_out.is_finite() {
                0.0
            } else {
                f64::INFINITY
            },
            dt_out,
            duration: settings.duration,
            hip_x0,
            samples: Vec::new(),
        }
    }

    /// Record the output instants of step `s` up to `t_max` (its end, or a fall in it), during
    /// step `step` whose stance foot is `foot_x` m from the start.
    pub fn record(
        &mut self,
        sys: &mut LoopRhs<N>,
        s: &DenseStep,
        t_max: f64,
        buf: &mut [f64],
        step: usize,
        foot_x: f64,
    ) {
        let window = sys.lp.dist.window(t_max);
        self.tally.add(s.t0, t_max, window, |t| {
            s.eval(t, buf);
            let (q, qd, err) = unpack::<N>(buf);
            sys.stat_point(t, &q, &qd, &err)
        });
        while self.next_out <= t_max + 1e-12 && self.next_out <= self.duration + 1e-12 {
            let t = self.next_out;
            s.eval(t.min(t_max), buf);
            let (q, qd, err) = unpack::<N>(buf);
            if let Ok(e) = sys.at(t, &q, &qd, &err) {
                let force = sys.lp.dist.total_force(t);
                let plant = sys.lp.plant();
                let grf = stance_force(plant, &mut sys.data, &q, &qd, &e.qdd) - force;
                let hip = frame_position(plant, &sys.data, plant.hip);
                self.samples.push(Sample {
                    t,
                    step,
                    q,
                    qd,
                    u: e.u,
                    y: e.terms.outputs.y,
                    y_dot: e.terms.outputs.y_dot,
                    theta: e.terms.outputs.theta,
                    theta_dot: e.terms.outputs.theta_dot,
                    grf,
                    hip: Vector2::new(foot_x + hip[0] - self.hip_x0, hip[1]),
                    d: e.d,
                    dhat: e.dhat,
                    force,
                });
            }
            self.next_out += self.dt_out;
        }
    }

    /// A segment of the flow starts: see [`Tally::begin_segment`].
    pub fn begin_segment(&mut self) {
        self.tally.begin_segment();
    }

    /// The outcome of a run that ended at `t` in state `x` (after `fall`, if it fell).
    pub fn finish(
        self,
        mut sys: LoopRhs<N>,
        walk: Walk<N>,
        fall: Option<(f64, Fall)>,
        x: &[f64],
        t: f64,
        rhs_evaluations: usize,
    ) -> SimResult<N> {
        let (final_q, final_qd, final_err) = unpack::<N>(x);
        // The estimate the observer holds at the end (measured, as the controller used it).
        let final_dhat = (sys.lp.observer.is_some()
            || sys.lp.digital.as_ref().is_some_and(|d| d.has_observer()))
        .then(|| {
            sys.at(t, &final_q, &final_qd, &final_err)
                .ok()
                .map(|e| e.dhat)
        })
        .flatten();
        let integrals = RunIntegrals {
            window: sys.lp.dist.window(t),
            ..self.tally.out
        };
        let plant = sys.lp.plant();
        let distance = walk.foot_x + hip_position(plant, &mut sys.data, &final_q)[0] - self.hip_x0;
        SimResult {
            final_q,
            final_qd,
            final_dhat,
            integrals,
            samples: self.samples,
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
}
