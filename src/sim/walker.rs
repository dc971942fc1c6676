//! The hybrid simulation of a walking biped: swing phases integrated with DOPRI5 (or, with the
//! stiff disturbance observer, the implicit–explicit ARK5(4)), impacts located on the switching
//! surface (eq. 5), the impact map and leg swap (eq. 6) applied, and falls detected and explained.
//!
//! With an NDOB the state is `(q, q̇, ẽ)` where `ẽ = d̂ − d(t, q)` is the estimation error:
//! the observer (eqs. 16–17) is integrated in these coordinates, an exact change of variables
//! `z = ẽ + d − X⁻¹q̇`, in which its rate is `ż + X⁻¹q̈ − ḋ` and its fast part is the linear
//! decay `−L(q) ẽ` (eq. 19) that the ARK treats implicitly. The observer's equations are not
//! changed: the simulator knows the true `d` because it applies it. The jump maps are applied
//! to `z` as the paper writes them.

use super::ark::{Ark548, SplitSystem};
use super::noise::SensorNoise;
use super::ode::{DenseStep, Dopri5, Event, OdeError, Outcome, Tolerances};
use crate::control::{unsaturated_after_dynamics, unsaturated_into, ControlTerms, Controller};
use crate::disturbance::{
    next_breakpoint, relocate, total, total_force, total_rate, Active, Attachment, Disturbance,
    DisturbanceError, Onset,
};
use crate::gait::Gait;
use crate::model::*;
use crate::observer::{JumpMap, Ndob};
use nalgebra::Vector2;
use std::cell::{Cell, RefCell};

/// How the nominal controller is complemented.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Compensation {
    /// The nominal HZD controller alone.
    None,
    /// `u = u_n − Π_d d̂` with the NDOB's estimate (eq. 25).
    Ndob(Ndob),
    /// `u = u_n − Π_d d` with the true disturbance: the best any observer could do.
    Ideal,
}

/// The closed loop beyond the nominal controller: compensation, disturbances (summed), and
/// what makes the real robot differ from what the controller knows.
#[derive(Debug, Clone)]
pub struct LoopConfig<const N: usize> {
    pub compensation: Compensation,
    pub disturbances: Vec<Disturbance<N>>,
    /// The simulated robot when it differs from the controller's model (model mismatch, e.g.
    /// from [`Model::with_scaled_link`]); `None`: the controller's model is exact. The plant
    /// moves, touches the ground and receives the disturbances; the controller and the
    /// observer compute with their own model.
    pub plant: Option<Model<N>>,
    /// Noise on the measured `q`, `q̇` that the controller and observer see.
    pub noise: Option<SensorNoise<N>>,
}

impl<const N: usize> LoopConfig<N> {
    /// One disturbance (or none).
    pub fn new(compensation: Compensation, disturbance: Option<Disturbance<N>>) -> Self {
        LoopConfig {
            compensation,
            disturbances: disturbance.into_iter().collect(),
            plant: None,
            noise: None,
        }
    }

    /// Check the profiles, and DH1: with an observer a disturbance may jump only at impacts
    /// (a phase-timed one may start with a jump when its phase is 0, i.e. at an impact).
    pub fn validate(&self) -> Result<(), DisturbanceError> {
        let ndob = matches!(self.compensation, Compensation::Ndob(_));
        for d in &self.disturbances {
            let p = d.profile();
            p.validate()?;
            if let Onset::Phase { step, phase } = d.onset() {
                if step == 0 || !(0.0..1.0).contains(&phase) {
                    return Err(DisturbanceError::Profile(format!(
                        "onset step {step} phase {phase}: steps count from 1, the phase is in [0, 1)"
                    )));
                }
            }
            if !ndob {
                continue;
            }
            let at_impact = matches!(d.onset(), Onset::Phase { phase, .. } if phase == 0.0);
            let mid_step_jump = match d.onset() {
                Onset::Time => p.jumps().first().copied(),
                Onset::Phase { .. } => p
                    .jumps()
                    .into_iter()
                    .find(|&t| !(at_impact && t == 0.0))
                    .or_else(|| (!at_impact && p.value(0.0) != 0.0).then_some(0.0)),
            };
            if let Some(t) = mid_step_jump {
                return Err(DisturbanceError::JumpsMidStep(t));
            }
        }
        if let Compensation::Ndob(o) = self.compensation {
            if o.jump == JumpMap::ForceReestimate
                && !self
                    .disturbances
                    .iter()
                    .any(|d| matches!(d, Disturbance::Force { .. }))
            {
                return Err(DisturbanceError::Profile(
                    "the force-re-estimating jump map needs a force disturbance (its point of application)".into(),
                ));
            }
        }
        if let Some(n) = &self.noise {
            n.validate().map_err(DisturbanceError::Noise)?;
        }
        Ok(())
    }

    /// The simulated robot: [`LoopConfig::plant`], else the controller's `model`.
    pub fn plant_or<'a>(&'a self, model: &'a Model<N>) -> &'a Model<N> {
        self.plant.as_ref().unwrap_or(model)
    }
}

impl<const N: usize> Default for LoopConfig<N> {
    fn default() -> Self {
        LoopConfig {
            compensation: Compensation::None,
            disturbances: Vec::new(),
            plant: None,
            noise: None,
        }
    }
}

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
    /// Which integrator steps the swing phases.
    pub integrator: Integrator,
    /// With the ARK, the observer's local error `X ẽ` is held to this fraction of the
    /// velocities' tolerance ([`OBSERVER_ERROR_WEIGHT`] by default): smaller buys accuracy in
    /// d̂ with evaluations, larger trades it for speed (DOPRI5 weighs all components alike).
    pub observer_error_weight: f64,
}

/// The default [`SimSettings::observer_error_weight`]: with the ARK, the observer's local error
/// `X ẽ` (velocity units) is held to this fraction of the velocities' tolerance. Measured on the paper's push (8 s, rtol 1e-8, against DOPRI5 at
/// 1e-11): 1 gives 3.1e-7 rad in q and 2.1e-4 N·m in d̂ with 12.3k evaluations, 0.1 gives
/// 2.1e-7 rad and 5.3e-5 N·m with 14.3k, 0.01 1.4e-7 rad and 9.9e-6 N·m with 21.2k; DOPRI5 at
/// 1e-8 gives 3.0e-9 rad with 52.2k. (Tighter rtol at weight 1 lands on the same accuracy-cost
/// curve: the weight only trades accuracy in d̂ against accuracy in q.)
pub const OBSERVER_ERROR_WEIGHT: f64 = 0.1;

/// The swing-phase integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// DOPRI5 without an observer, the implicit–explicit ARK5(4) with one (its fast decay,
    /// up to ~3000 s⁻¹ for RABBIT at ε = 0.1, would hold DOPRI5 to ~1 ms steps).
    #[default]
    Auto,
    /// Explicit Dormand–Prince 5(4) for everything.
    Dopri5,
    /// Kennedy–Carpenter ARK5(4)8L\[2\]SA, the observer's decay implicit.
    Ark548,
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
            integrator: Integrator::Auto,
            observer_error_weight: OBSERVER_ERROR_WEIGHT,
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
    /// True generalised disturbance d, the estimate d̂ (zero without an observer), and the
    /// applied force (world frame) of a force disturbance.
    pub d: VecN<N>,
    pub dhat: VecN<N>,
    pub force: Vector2<f64>,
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
    /// d and d̂ just before and just after the impact (after relabelling).
    pub d_minus: VecN<N>,
    pub d_plus: VecN<N>,
    pub dhat_minus: VecN<N>,
    pub dhat_plus: VecN<N>,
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
    /// When each disturbance's profile clock started (`None`: its onset was never reached).
    pub onsets: Vec<Option<f64>>,
    /// State at the end: after the last impact's relabelling if the run stopped on an impact.
    pub final_q: VecN<N>,
    pub final_qd: VecN<N>,
    /// The observer's estimate d̂ at the end, as the controller saw it (with the sensor noise
    /// of that instant); `None` without an observer or where the loop cannot be evaluated.
    pub final_dhat: Option<VecN<N>>,
}

/// The switching surface (swing-foot height, or `θ⁻ − θ` for a model with a phase touchdown),
/// or, while a phase-timed disturbance waits for its onset, the earlier of touch-down and `θ`
/// reaching `onset_theta` (`min` of the two).
struct SwingFoot<'a, const N: usize> {
    model: &'a Model<N>,
    gait: &'a Gait<N>,
    data: Data<N>,
    onset_theta: Option<f64>,
}

impl<const N: usize> SwingFoot<'_, N> {
    /// `(touch-down function, θ_onset − θ)` at a state: the swing-foot height, or with a phase
    /// touchdown `θ⁻ − θ`.
    fn parts(&mut self, x: &[f64]) -> (f64, f64) {
        let q = VecN::<N>::from_column_slice(&x[..N]);
        let h = match self.model.touchdown {
            Touchdown::Foot => swing_foot(self.model, &mut self.data, &q)[1],
            Touchdown::Phase => self.gait.theta_minus - self.gait.theta(&q),
        };
        let g = self
            .onset_theta
            .map_or(f64::INFINITY, |th| th - self.gait.theta(&q));
        (h, g)
    }
}

impl<const N: usize> Event for SwingFoot<'_, N> {
    fn value(&mut self, _t: f64, x: &[f64]) -> f64 {
        let (h, g) = self.parts(x);
        h.min(g)
    }
    /// Two touch-downs less than 2 ms apart are not a walking motion: sample steps at 2 ms.
    fn resolution(&self) -> f64 {
        2e-3
    }
    /// Only the positions.
    fn reads(&self) -> usize {
        N
    }
}

/// Everything the closed loop computes at one state.
#[derive(Debug, Clone, Copy)]
pub struct LoopEval<const N: usize> {
    pub qdd: VecN<N>,
    /// The observer's rate (16), `ż = X⁻¹M⁻¹(h − Bu − d̂)` (zero without an observer).
    pub zdot: VecN<N>,
    /// The estimate's rate `d/dt d̂ = ż + X⁻¹q̈` (zero without an observer).
    pub dhat_dot: VecN<N>,
    /// Applied torques (first N−1 entries).
    pub u: VecN<N>,
    pub d: VecN<N>,
    pub dhat: VecN<N>,
    pub terms: ControlTerms<N>,
}

impl<const N: usize> LoopEval<N> {
    /// All zeros: a buffer to evaluate into.
    pub fn zeroed() -> Self {
        LoopEval {
            qdd: VecN::<N>::zeros(),
            zdot: VecN::<N>::zeros(),
            dhat_dot: VecN::<N>::zeros(),
            u: VecN::<N>::zeros(),
            d: VecN::<N>::zeros(),
            dhat: VecN::<N>::zeros(),
            terms: ControlTerms::zeroed(),
        }
    }
}

/// The closed loop at `(t, q, q̇, d̂)`: nominal control, compensation, disturbance, dynamics.
/// `dhat` is the observer's estimate (ignored without an observer).
#[allow(clippy::too_many_arguments)]
pub fn closed_loop_eval<const N: usize>(
    ctrl: &Controller,
    model: &Model<N>,
    data: &mut Data<N>,
    gait: &Gait<N>,
    cfg: &LoopConfig<N>,
    active: &[Active],
    t: f64,
    q: &VecN<N>,
    qd: &VecN<N>,
    dhat: &VecN<N>,
) -> Result<LoopEval<N>, String> {
    ClosedLoop {
        ctrl,
        model,
        gait,
        cfg,
    }
    .eval(data, active, t, q, qd, Observed::Estimate(*dhat))
}

/// The observer's part of the state: the estimate itself, or its error `d̂ − d`.
#[derive(Debug, Clone, Copy)]
enum Observed<const N: usize> {
    Estimate(VecN<N>),
    Error(VecN<N>),
}

/// The fixed parts of a closed loop: controller, model, gait, compensation and disturbances.
#[derive(Clone, Copy)]
struct ClosedLoop<'a, const N: usize> {
    ctrl: &'a Controller,
    model: &'a Model<N>,
    gait: &'a Gait<N>,
    cfg: &'a LoopConfig<N>,
}

impl<const N: usize> ClosedLoop<'_, N> {
    /// [`ClosedLoop::eval_into`] into a new buffer.
    fn eval(
        &self,
        data: &mut Data<N>,
        active: &[Active],
        t: f64,
        q: &VecN<N>,
        qd: &VecN<N>,
        observed: Observed<N>,
    ) -> Result<LoopEval<N>, String> {
        let mut out = LoopEval::zeroed();
        self.eval_into(data, active, t, q, qd, observed, None, &mut out)?;
        Ok(out)
    }

    /// The closed loop into a reused `out` (the integrator's hot path).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn eval_into(
        &self,
        data: &mut Data<N>,
        active: &[Active],
        t: f64,
        q: &VecN<N>,
        qd: &VecN<N>,
        observed: Observed<N>,
        prepared: Option<&Prepared<N>>,
        out: &mut LoopEval<N>,
    ) -> Result<(), String> {
        let ClosedLoop {
            ctrl,
            model,
            gait,
            cfg,
        } = *self;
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
        }
        .map_err(|e| e.to_string())?;
        let c = &out.terms;
        // The plant's dynamics at the true state: the controller's terms when they are the
        // same (no mismatch, no noise; `data` then holds the kinematics of q), else its own.
        let separate = cfg.plant.is_some() || noise.is_some();
        let (plant_m_inv, plant_h) = if separate {
            let plant = cfg.plant_or(model);
            mass_and_nonlinear_effects(plant, data, q, qd);
            let m_inv = spd_inverse(&data.m).map_err(|e| format!("the plant's {e}"))?;
            (m_inv, data.h)
        } else {
            (c.m_inv, c.h)
        };
        let d = total(&cfg.disturbances, active, cfg.plant_or(model), data, t);
        let (dhat, comp) = match cfg.compensation {
            Compensation::None => (VecN::<N>::zeros(), None),
            Compensation::Ndob(o) => {
                let e = match observed {
                    Observed::Estimate(v) => v,
                    // d̂ = z + X⁻¹q̇ is measured: its noise is X⁻¹ n_q̇.
                    Observed::Error(v) => match noise {
                        Some((_, nqd)) => v + d + nqd / o.x(),
                        None => v + d,
                    },
                };
                (e, Some(e))
            }
            Compensation::Ideal => (VecN::<N>::zeros(), Some(d)),
        };
        let mut u = c.u;
        if let Some(w) = comp {
            u -= c.project(&w);
        }
        ctrl.clamp(model, &mut u);
        let bu = ControlTerms::<N>::actuate(&u);
        let qdd = plant_m_inv * (bu + d - plant_h);
        let (zdot, dhat_dot) = match cfg.compensation {
            Compensation::Ndob(o) => {
                // (16) with the controller's model at the measured state.
                let zdot = o.rate(&c.m_inv, &c.h, &bu, &dhat);
                (zdot, zdot + qdd / o.x())
            }
            _ => (VecN::<N>::zeros(), VecN::<N>::zeros()),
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
    simulate_loop(
        model,
        gait,
        ctrl,
        &LoopConfig::default(),
        q0,
        qd0,
        settings,
        nominal_step_time,
    )
}

/// Simulate walking with a compensation (NDOB, ideal) and a disturbance. The observer starts at
/// `z(0) = −p(q̇(0))`, i.e. `d̂(0) = 0`.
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
    // The robot that moves (the controller's model unless the plant is mismatched).
    let plant = cfg.plant_or(model);
    let ndob = match cfg.compensation {
        Compensation::Ndob(o) => Some(o),
        _ => None,
    };
    let dim = if ndob.is_some() { 3 * N } else { 2 * N };
    let mut x = vec![0.0; dim];
    x[..N].copy_from_slice(q0.as_slice());
    x[N..2 * N].copy_from_slice(qd0.as_slice());
    // Each disturbance's point of application and clock.
    let active = RefCell::new(
        cfg.disturbances
            .iter()
            .map(|d| d.start(plant))
            .collect::<Vec<Active>>(),
    );
    // For the force-re-estimating jump map: where the observer believes the (first) force acts,
    // the same frame on the controller's model (it differs from the plant's point when a
    // mismatched link carries it), followed through the leg swaps with that model's kinematics.
    let mut observer_at: Option<Attachment> = match ndob {
        Some(o) if o.jump == JumpMap::ForceReestimate => cfg
            .disturbances
            .iter()
            .find(|d| matches!(d, Disturbance::Force { .. }))
            .map(|d| d.attachment(model)),
        _ => None,
    };
    // d̂(0) = 0, i.e. the estimation error starts at ẽ(0) = −d(0, q0).
    if ndob.is_some() {
        let mut d = Data::new(model);
        forward_kinematics(plant, &mut d, q0);
        let d0 = total(&cfg.disturbances, &active.borrow(), plant, &d, 0.0);
        x[2 * N..].copy_from_slice((-d0).as_slice());
    }
    let use_ark = match settings.integrator {
        Integrator::Auto => ndob.is_some(),
        Integrator::Dopri5 => false,
        Integrator::Ark548 => true,
    };
    let mut stepper = if use_ark {
        let mut a = Ark548::new(dim, settings.tol);
        a.second_order = N;
        // The observer's error is the fast block.
        a.fast = 2 * N;
        Stepper::Ark(a)
    } else {
        Stepper::Dopri(Dopri5::new(dim, settings.tol))
    };
    let mut obs_data = Data::new(model);
    let mut event = SwingFoot {
        model: plant,
        gait,
        data: Data::new(model),
        onset_theta: None,
    };
    let hip_stand = {
        let mut d = Data::new(model);
        forward_kinematics(plant, &mut d, &VecN::<N>::zeros());
        frame_position(plant, &d, plant.hip)[1]
    };
    let mut t = 0.0;
    let mut step = 0usize;
    let mut step_start = 0.0;
    let mut foot_x = 0.0;
    let hip_x0 = {
        let mut d = Data::new(model);
        forward_kinematics(plant, &mut d, q0);
        frame_position(plant, &d, plant.hip)[0]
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
    let mut buf = vec![0.0; dim];
    let unpack = unpack::<N>;
    let last_eval: LastEval<N> = Cell::new(None);
    let lp = ClosedLoop {
        ctrl,
        model,
        gait,
        cfg,
    };
    let mut rhs = LoopRhs {
        lp,
        data: Data::new(model),
        active: &active,
        prepared: None,
        last: &last_eval,
        scratch: LoopEval::zeroed(),
        segment_end: f64::INFINITY,
        observer_weight: settings.observer_error_weight,
    };

    while t < settings.duration && fall.is_none() {
        let mut reason: Option<(f64, String)> = None;
        let cur_step = step;
        let cur_foot = foot_x;
        // The earliest pending phase-timed onset of this step (phase 0 ones start at impacts).
        event.onset_theta = cfg
            .disturbances
            .iter()
            .zip(active.borrow().iter())
            .filter_map(|(d, a)| d.pending_phase(a, step + 1))
            .filter(|&s| s > 0.0)
            .map(|s| gait.theta_at_phase(s))
            .reduce(f64::min);
        let act = active.borrow().clone();
        let at = &act[..];
        let mut observer = |s: &DenseStep| -> bool {
            // Record at the fixed output rate.
            while next_out <= s.t1 + 1e-12 && next_out <= settings.duration + 1e-12 {
                s.eval(next_out.min(s.t1), &mut buf);
                let (q, qd, dhat) = unpack(&buf);
                if let Ok(e) = lp.eval(&mut obs_data, at, next_out, &q, &qd, Observed::Error(dhat))
                {
                    let force = total_force(&cfg.disturbances, at, next_out);
                    let grf = stance_force(plant, &mut obs_data, &q, &qd, &e.qdd) - force;
                    let hip = frame_position(plant, &obs_data, plant.hip);
                    samples.push(Sample {
                        t: next_out,
                        step: cur_step,
                        q,
                        qd,
                        u: e.u,
                        y: e.terms.outputs.y,
                        y_dot: e.terms.outputs.y_dot,
                        theta: e.terms.outputs.theta,
                        theta_dot: e.terms.outputs.theta_dot,
                        grf,
                        hip: Vector2::new(cur_foot + hip[0] - hip_x0, hip[1]),
                        d: e.d,
                        dhat: e.dhat,
                        force,
                    });
                }
                next_out += dt_out;
            }
            // Fall checks at the end of every accepted step (reusing the integrator's evaluation
            // there when it is of exactly this state).
            s.eval(s.t1, &mut buf);
            let (q, qd, dhat) = unpack(&buf);
            let pre = match last_eval.get() {
                Some((tc, st, e)) if tc == s.t1 && st == [q, qd, dhat] => Some(e),
                _ => None,
            };
            match check_state(
                pre,
                &lp,
                &mut obs_data,
                at,
                s.t1,
                &q,
                &qd,
                &dhat,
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
        // No step crosses a corner of a disturbance profile or, with sensor noise, a noise
        // sample (where the slope of the measurement changes): the integrators would otherwise
        // shrink their steps by orders of magnitude to get across.
        let t_stop = cfg
            .noise
            .as_ref()
            .map_or(settings.duration, |n| n.next_sample_after(t))
            .min(next_breakpoint(&cfg.disturbances, at, t).unwrap_or(f64::INFINITY))
            .min(settings.duration);
        rhs.segment_end = t_stop;
        let res = match &mut stepper {
            Stepper::Dopri(ode) => ode.integrate(
                &mut |t: f64, x: &[f64], dx: &mut [f64]| rhs.eval(t, x, dx, None),
                t,
                &mut x,
                t_stop,
                Some(&mut event),
                &mut observer,
            ),
            Stepper::Ark(ode) => {
                ode.integrate(&mut rhs, t, &mut x, t_stop, Some(&mut event), &mut observer)
            }
        };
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
                    t = r.0;
                    fall = Some(r);
                    break;
                }
                if let Outcome::Event { .. } = outcome {
                    let (q, qd, err_minus) = unpack(&x);
                    let (height, to_onset) = event.parts(&x);
                    if to_onset <= height {
                        // A phase-timed disturbance starts here (its profile is 0 at its start
                        // with an observer, so ẽ is continuous); the step goes on.
                        let th = gait.theta(&q);
                        for (d, a) in cfg.disturbances.iter().zip(active.borrow_mut().iter_mut()) {
                            if d.pending_phase(a, step + 1)
                                .is_some_and(|s| gait.theta_at_phase(s) <= th + 1e-9)
                            {
                                a.t_on = Some(te);
                            }
                        }
                        continue;
                    }
                    let foot = swing_foot(plant, &mut obs_data, &q);
                    let s = gait.phase(gait.theta(&q));
                    if plant.touchdown == Touchdown::Phase {
                        if foot[1].abs() > PHASE_TOUCHDOWN_TOLERANCE {
                            fall = Some((
                                te,
                                format!(
                                    "the step reached θ⁻ with the swing foot {:.3} m {} the ground (a phase touchdown needs it within {} m)",
                                    foot[1].abs(),
                                    if foot[1] > 0.0 { "above" } else { "below" },
                                    PHASE_TOUCHDOWN_TOLERANCE
                                ),
                            ));
                            break;
                        }
                    } else if foot[0] <= 0.0 || s < 0.5 {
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
                    let before =
                        lp.eval(&mut obs_data, at, te, &q, &qd, Observed::Error(err_minus));
                    let (d_minus, dhat_minus) = match before {
                        Ok(e) => (e.d, e.dhat),
                        Err(e) => {
                            fall = Some((te, format!("controller failure at impact: {e}")));
                            break;
                        }
                    };
                    match impact_map(plant, &mut obs_data, &q, &qd) {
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
                            // The disturbances' new points of application (and the clocks of
                            // those timed from phase 0 of the step that starts now), and the
                            // observer's jump.
                            let mut new_active = act.clone();
                            for (d, a) in cfg.disturbances.iter().zip(new_active.iter_mut()) {
                                if let Disturbance::Force { .. } = d {
                                    a.at = relocate(plant, &mut obs_data, &a.at, &q, &r.q_plus);
                                }
                                if d.pending_phase(a, step + 2) == Some(0.0) {
                                    a.t_on = Some(te);
                                }
                            }
                            // What the observer sees of the impact: the measured state before
                            // it and the measured velocities after it (the same noise sample:
                            // the impact is instantaneous). It applies the jump to those, so
                            // the paper's map keeps the estimate it computes continuous,
                            // `d̂⁺ = d̂⁻` (30), whatever its model's impact map would predict.
                            let noise_now = cfg.noise.as_ref().map(|n| n.at(te));
                            let (obs_q, obs_qd, obs_q_plus, obs_qd_plus) = match noise_now {
                                Some((nq, nqd)) => {
                                    let qm = q + nq;
                                    (qm, qd + nqd, relabel(model, &qm), r.qd_plus + nqd)
                                }
                                None => (q, qd, r.q_plus, r.qd_plus),
                            };
                            let dhat_plus = match ndob {
                                None => VecN::<N>::zeros(),
                                Some(o) => match (o.jump, observer_at) {
                                    (JumpMap::ForceReestimate, Some(old)) => {
                                        let new = relocate(
                                            model,
                                            &mut obs_data,
                                            &old,
                                            &obs_q,
                                            &obs_q_plus,
                                        );
                                        observer_at = Some(new);
                                        reestimate(
                                            model,
                                            &mut obs_data,
                                            &old,
                                            &new,
                                            &obs_q,
                                            &obs_q_plus,
                                            &dhat_minus,
                                        )
                                    }
                                    (JumpMap::PaperPredicted, _) => {
                                        match impact_map(model, &mut obs_data, &obs_q, &obs_qd) {
                                            Ok(p) => o.jump_predicted(
                                                &dhat_minus,
                                                &obs_qd,
                                                &p.qd_plus,
                                                &obs_qd_plus,
                                            ),
                                            Err(e) => {
                                                fall = Some((
                                                    te,
                                                    format!("the observer's impact map failed at impact {}: {e}", step + 1),
                                                ));
                                                break;
                                            }
                                        }
                                    }
                                    // (ForceReestimate without a force is validated away.)
                                    _ => o.jump(&dhat_minus, &obs_qd, &obs_qd_plus),
                                },
                            };
                            *active.borrow_mut() = new_active;
                            let after = lp.eval(
                                &mut obs_data,
                                &active.borrow(),
                                te,
                                &r.q_plus,
                                &r.qd_plus,
                                Observed::Estimate(dhat_plus),
                            );
                            let d_plus = match after {
                                Ok(e) => e.d,
                                Err(e) => {
                                    fall =
                                        Some((te, format!("controller failure after impact: {e}")));
                                    break;
                                }
                            };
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
                                d_minus,
                                d_plus,
                                dhat_minus,
                                dhat_plus,
                            });
                            foot_x += foot[0];
                            x[..N].copy_from_slice(r.q_plus.as_slice());
                            x[N..2 * N].copy_from_slice(r.qd_plus.as_slice());
                            if let Some(o) = ndob {
                                // The state is the estimate's error without its measurement
                                // noise X⁻¹ n_q̇ (which the evaluations add back).
                                let e_plus = match noise_now {
                                    Some((_, nqd)) => dhat_plus - d_plus - nqd / o.x(),
                                    None => dhat_plus - d_plus,
                                };
                                x[2 * N..].copy_from_slice(e_plus.as_slice());
                            }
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
    let (final_q, final_qd, final_err) = unpack(&x);
    // The estimate the observer holds at the end (measured, as the controller used it).
    let final_dhat = ndob.and_then(|_| {
        lp.eval(
            &mut obs_data,
            &active.borrow(),
            t,
            &final_q,
            &final_qd,
            Observed::Error(final_err),
        )
        .ok()
        .map(|e| e.dhat)
    });
    let distance = {
        forward_kinematics(plant, &mut obs_data, &final_q);
        foot_x + frame_position(plant, &obs_data, plant.hip)[0] - hip_x0
    };
    let onsets = active.borrow().iter().map(|a| a.t_on).collect();
    SimResult {
        final_q,
        final_qd,
        final_dhat,
        samples,
        impacts,
        fell: fall.is_some(),
        fall_time: fall.as_ref().map(|f| f.0),
        fall_reason: fall.map(|f| f.1),
        t_end: t,
        steps: step,
        distance,
        average_speed: if t > 0.0 { distance / t } else { 0.0 },
        onsets,
        rhs_evaluations: match &stepper {
            Stepper::Dopri(o) => o.evaluations,
            Stepper::Ark(o) => o.evaluations,
        },
    }
}

fn unpack<const N: usize>(x: &[f64]) -> (VecN<N>, VecN<N>, VecN<N>) {
    let q = VecN::<N>::from_column_slice(&x[..N]);
    let qd = VecN::<N>::from_column_slice(&x[N..2 * N]);
    let dhat = if x.len() == 3 * N {
        VecN::<N>::from_column_slice(&x[2 * N..])
    } else {
        VecN::<N>::zeros()
    };
    (q, qd, dhat)
}

/// DOPRI5 for the robot alone; the implicit–explicit ARK when the stiff observer is on.
/// (One per simulation: the size difference of the variants does not matter.)
#[allow(clippy::large_enum_variant)]
enum Stepper {
    Dopri(Dopri5),
    Ark(Ark548),
}

/// The closed-loop right-hand side in `(q, q̇, ẽ = d̂ − d)`, split for the ARK: the observer's
/// fast part `f_I = −L(q) ẽ` (zero on q, q̇), everything else explicit.
struct LoopRhs<'a, const N: usize> {
    lp: ClosedLoop<'a, N>,
    data: Data<N>,
    active: &'a RefCell<Vec<Active>>,
    /// The implicit stage just solved, whose kinematics and `M` (of the measured q) `data`
    /// then holds for the stage's evaluation.
    prepared: Option<Prepared<N>>,
    /// The last evaluation with `f_stiff` (the ARK's step ends), shared with the fall checks.
    last: &'a LastEval<N>,
    scratch: LoopEval<N>,
    /// The end of the current integration segment (a profile breakpoint, a noise sample or the
    /// end of the run): the disturbances are evaluated there as their limit from the left, so
    /// that the steps ending there see the slope of the piece they integrate.
    segment_end: f64,
    /// [`SimSettings::observer_error_weight`].
    observer_weight: f64,
}

/// What an implicit stage's solve leaves for the stage's evaluation: its time and q, and the
/// sensor-noise sample it measured q with (`data` holds the kinematics and M of that q).
#[derive(Debug, Clone, Copy)]
struct Prepared<const N: usize> {
    t: f64,
    q: VecN<N>,
    noise: Option<(VecN<N>, VecN<N>)>,
}

impl<const N: usize> LoopRhs<'_, N> {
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
}

/// The last closed-loop evaluation: time, `[q, q̇, ẽ]`, result.
type LastEval<const N: usize> = Cell<Option<(f64, [VecN<N>; 3], LoopEval<N>)>>;

impl<const N: usize> SplitSystem for LoopRhs<'_, N> {
    fn eval(
        &mut self,
        t: f64,
        x: &[f64],
        dx: &mut [f64],
        f_stiff: Option<&mut [f64]>,
    ) -> Result<(), String> {
        let (q, qd, err) = unpack::<N>(x);
        let active = self.active.borrow();
        let t = self.clock(t);
        let prepared = self.prepared.take().filter(|p| p.t == t && p.q == q);
        self.lp.eval_into(
            &mut self.data,
            &active,
            t,
            &q,
            &qd,
            Observed::Error(err),
            prepared.as_ref(),
            &mut self.scratch,
        )?;
        let e = &self.scratch;
        dx[..N].copy_from_slice(qd.as_slice());
        dx[N..2 * N].copy_from_slice(e.qdd.as_slice());
        if dx.len() == 3 * N {
            // d/dt (d̂ − d) with `data` still holding the kinematics of q.
            let d_dot = total_rate(
                &self.lp.cfg.disturbances,
                &active,
                self.lp.model,
                &self.data,
                t,
                &qd,
            );
            dx[2 * N..].copy_from_slice((e.dhat_dot - d_dot).as_slice());
        }
        if let Some(fs) = f_stiff {
            fs[..2 * N].fill(0.0);
            if let Compensation::Ndob(o) = self.lp.cfg.compensation {
                let fi = -(e.terms.m_inv * err) / o.x();
                fs[2 * N..].copy_from_slice(fi.as_slice());
            }
            // A step end: the fall checks will look at this state.
            self.last.set(Some((t, [q, qd, err], *e)));
        }
        Ok(())
    }

    /// The observer's components are held to the accuracy of the velocities they act on:
    /// `X ẽ_k` (velocity units) to [`SimSettings::observer_error_weight`] `· (atol + rtol · |q̇_k|)`.
    fn error_scale(&self, tol: &Tolerances, x0: &[f64], x1: &[f64], k: usize) -> f64 {
        match self.lp.cfg.compensation {
            Compensation::Ndob(o) if k >= 2 * N => {
                let v = k - N;
                self.observer_weight * (tol.atol + tol.rtol * x0[v].abs().max(x1[v].abs())) / o.x()
            }
            _ => tol.atol + tol.rtol * x0[k].abs().max(x1[k].abs()),
        }
    }

    /// `v = r − (c/x) M⁻¹(q) v`, i.e. `(M + (c/x) I) v = M r`, with M at the stage's own q
    /// (final already: f_I is zero on q) as the observer sees it. The kinematics and M stay
    /// in `data` for the stage's evaluation.
    fn solve_stage(&mut self, t: f64, c: f64, x: &mut [f64]) -> Result<(), String> {
        let Compensation::Ndob(o) = self.lp.cfg.compensation else {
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
        let a = m + MatN::<N>::identity() * (c / o.x());
        let mut l = MatN::<N>::zeros();
        if !cholesky_in_place(&a, &mut l) {
            return Err("the mass matrix is not positive definite".into());
        }
        let mut v = m * r;
        cholesky_solve(&l, &mut v);
        x[2 * N..].copy_from_slice(v.as_slice());
        Ok(())
    }
}

/// The force-re-estimating jump: `F̂ = argmin ‖Jₚᵀ(q⁻) F − d̂⁻‖`, restart at `Jₚᵀ(q⁺) F̂`.
/// `model` and the attachments are the observer's (the controller's model), not the plant's.
fn reestimate<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    old: &Attachment,
    new: &Attachment,
    q_minus: &VecN<N>,
    q_plus: &VecN<N>,
    dhat: &VecN<N>,
) -> VecN<N> {
    forward_kinematics(model, data, q_minus);
    let j = point_jacobian(model, data, old.body, &old.position(data));
    let jjt = j * j.transpose();
    let f = match jjt.try_inverse() {
        Some(inv) => inv * (j * dhat),
        None => Vector2::zeros(),
    };
    forward_kinematics(model, data, q_plus);
    point_jacobian(model, data, new.body, &new.position(data)).transpose() * f
}

/// The fall rules at one state; `Some(reason)` if the robot has fallen.
#[allow(clippy::too_many_arguments)]
fn check_state<const N: usize>(
    pre: Option<LoopEval<N>>,
    lp: &ClosedLoop<N>,
    data: &mut Data<N>,
    active: &[Active],
    t: f64,
    q: &VecN<N>,
    qd: &VecN<N>,
    dhat: &VecN<N>,
    settings: &SimSettings,
    hip_stand: f64,
) -> Option<String> {
    let ClosedLoop {
        model, gait, cfg, ..
    } = *lp;
    let model = cfg.plant_or(model);
    let e = match pre
        .map(Ok)
        .unwrap_or_else(|| lp.eval(data, active, t, q, qd, Observed::Error(*dhat)))
    {
        Ok(v) => v,
        Err(e) => return Some(format!("controller failure: {e}")),
    };
    let force = total_force(&cfg.disturbances, active, t);
    // (`stance_force` leaves the kinematics of q in `data`.)
    let grf = stance_force(model, data, q, qd, &e.qdd) - force;
    let hip = frame_position(model, data, model.hip);
    if hip[1] < settings.hip_min_fraction * hip_stand {
        return Some(format!(
            "hip too low: {:.3} m above the stance foot (limit {:.3} m)",
            hip[1],
            settings.hip_min_fraction * hip_stand
        ));
    }
    if let Some((i, depth)) = frame_below_ground(model, data, 1e-6) {
        return Some(format!(
            "'{}' is {:.3} m below the ground",
            model.frames[i].name, depth
        ));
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
