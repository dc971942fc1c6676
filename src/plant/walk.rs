//! The floating plant driven by the controller component as a robot's computer drives a robot
//! (issue 29): [`HzdController`] called on a clock with what a robot measures — the joints,
//! the base's pitch (`q[0]`, with the fixed labelling's coordinates), each foot's speed and
//! normal force, and a touch-down signal from the swing foot's force — its torques held until
//! the next call. Falls are physical, with the pinned simulator's limits: the hip below half its
//! standing height, the torso tilted more than 1 rad (both located inside the step by linear
//! interpolation), no step for 3× the gait's step time (at its exact time), a touch-down behind
//! the stance foot, the controller refusing the state.

use super::floating::{contacts, Plant, State, MAX_FORCES};
use super::{FloatingError, Ground, GroundContact, StepError};
use crate::disturbance::{support_window, Disturbance, Onset, Profile};
use crate::model::{
    forward_kinematics, frame_jacobian, frame_position, Data, FloatingState, Model, VecN,
};
use crate::runtime::{HzdController, Leg, LegSwap, Measurement, RuntimeError};
use crate::sim::Fall;
use nalgebra::Vector2;

/// What a floating run does besides the plant: the gait's step time (the touch-down signal's
/// guard and the stopped-walking rule), the duration, the disturbances (forces at frames with
/// their profiles in simulation time, at most [`MAX_FORCES`]) and the time series' rate.
#[derive(Debug, Clone, Copy)]
pub struct Experiment<'a, const N: usize> {
    /// The gait's step time, s.
    pub step_time: f64,
    /// Simulated time, s.
    pub duration: f64,
    /// The disturbances.
    pub disturbances: &'a [Disturbance<N>],
    /// Samples per second of [`FloatingRun::samples`] (0: none).
    pub output_rate: f64,
}

/// One recorded instant of a floating run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatingSample<const N: usize> {
    /// Time, s.
    pub t: f64,
    /// Touch-downs before this instant.
    pub step: usize,
    /// The leg in stance for the controller.
    pub stance: Leg,
    /// The first leg's pivot (its foot point) in the world, m.
    pub base: Vector2<f64>,
    /// The model's coordinates in the fixed labelling, rad.
    pub q: VecN<N>,
    /// Their rates, rad/s.
    pub qd: VecN<N>,
    /// The motor torques held (first N − 1 entries; fixed labelling), N·m.
    pub u: VecN<N>,
    /// The controller's outputs y (first N − 1 entries), rad.
    pub y: VecN<N>,
    /// The estimate d̂ (zero without an observer; the stance leg's coordinates), N·m.
    pub dhat: VecN<N>,
    /// The disturbance d the pinned model at the stance foot receives (the stance leg's
    /// coordinates), N·m.
    pub d: VecN<N>,
    /// The contact force on each foot `[F_x, F_z]` (first leg, second leg), N.
    pub feet: [Vector2<f64>; 2],
    /// The hip in the world, x from its start, m.
    pub hip: Vector2<f64>,
    /// The disturbances' world force (their sum), N.
    pub force: Vector2<f64>,
}

/// A touch-down the controller switched on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatingTouchdown {
    /// Time, s.
    pub t: f64,
    /// Touch-downs so far, this one included.
    pub step: usize,
    /// The new stance leg.
    pub stance: Leg,
    /// How long the step that ended lasted, s.
    pub step_time: f64,
    /// The new stance foot ahead of the old one, m.
    pub step_length: f64,
}

/// How a floating run went.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatingRun<const N: usize> {
    /// Whether the robot fell (stopped walking) before the end.
    pub fell: bool,
    /// The time reached, s (the fall's, if it fell).
    pub time: f64,
    /// Why it fell, in words (`fall`'s text).
    pub why: Option<String>,
    /// Why it fell, as data.
    pub fall: Option<Fall>,
    /// Steps (touch-downs) taken.
    pub steps: usize,
    /// How far the hip went, m.
    pub distance: f64,
    /// The largest penetration of a foot, m.
    pub max_depth: f64,
    /// How long a loaded foot slid, s: in a slip mode on rigid ground; elsewhere with a normal
    /// force above 1 N and a speed along the ground above 1 mm/s.
    pub slip_time: f64,
    /// The largest ‖u‖ the controller returned, N·m.
    pub peak_torque_norm: f64,
    /// RMS ‖y‖ over the controller's calls (each for its period), rad.
    pub rms_output_norm: f64,
    /// RMS ‖d̂ − d‖ over the calls while the disturbances act (0 without a disturbance), N·m.
    pub rms_ed_during_push: f64,
    /// When the disturbances act, s.
    pub push_window: Option<(f64, f64)>,
    /// Evaluations of the plant's dynamics.
    pub evaluations: usize,
    /// The time series at [`Experiment::output_rate`].
    pub samples: Vec<FloatingSample<N>>,
    /// The touch-downs.
    pub touchdowns: Vec<FloatingTouchdown>,
}

/// A force disturbance as the plant applies it: its frame, direction and profile.
type Force<'a> = (usize, Vector2<f64>, &'a Profile);

/// The disturbances as forces, or why the floating plant cannot apply one.
fn forces<const N: usize>(list: &[Disturbance<N>]) -> Result<Vec<Force<'_>>, FloatingError> {
    let mut out = Vec::new();
    for (index, d) in list.iter().enumerate() {
        let why = |s: &str| FloatingError::Disturbance {
            index,
            why: s.to_string(),
        };
        match d {
            Disturbance::Force {
                frame,
                direction,
                profile,
                onset: Onset::Time,
            } => out.push((*frame, *direction, profile)),
            Disturbance::Force { .. } => {
                return Err(why(
                    "an onset by step and phase is not supported on the floating plant yet \
                     (give the profile in simulation time)",
                ))
            }
            Disturbance::Generalised { .. } => {
                return Err(why(
                    "a generalised force is not supported on the floating plant yet (its joints \
                     would be the stance leg's; give kind = \"force\" at a frame)",
                ))
            }
        }
    }
    if out.len() > MAX_FORCES {
        return Err(FloatingError::Disturbance {
            index: MAX_FORCES,
            why: format!("the floating plant applies at most {MAX_FORCES} forces"),
        });
    }
    Ok(out)
}

/// Whether the floating plant can apply these disturbances (forces at frames with their
/// profiles in simulation time, at most [`MAX_FORCES`]), or why not.
pub fn check_disturbances<const N: usize>(list: &[Disturbance<N>]) -> Result<(), FloatingError> {
    forces(list).map(|_| ())
}

/// Walk `model` on `ground` from the pinned state `(q0, qd0)` (fixed labelling, the first leg
/// in stance, its foot on the ground at the origin) under the controller, as `experiment`
/// says.
pub fn walk<const N: usize>(
    model: &Model<N>,
    controller: &mut HzdController<N>,
    q0: &VecN<N>,
    qd0: &VecN<N>,
    ground: &Ground,
    experiment: &Experiment<'_, N>,
) -> Result<FloatingRun<N>, FloatingError> {
    ground.check()?;
    let (step_time, duration) = (experiment.step_time, experiment.duration);
    crate::limits::DURATION
        .check(duration)
        .map_err(|e| FloatingError::Start(format!("duration: {e}")))?;
    if !(q0.iter().chain(qd0.iter()).all(|x| x.is_finite())) {
        return Err(FloatingError::Start("the start state is not finite".into()));
    }
    if !(step_time > 0.0 && step_time.is_finite()) {
        return Err(FloatingError::Start(format!(
            "the gait's step time {step_time} s is not a positive number"
        )));
    }
    let pushes = forces(experiment.disturbances)?;
    let legs = LegSwap::new(model)
        .ok_or_else(|| FloatingError::Start("the model's leg swap cannot be inverted".into()))?;
    let mut run = Runner::start(model, ground, q0, qd0, experiment, &pushes)?;
    run.go(controller, &legs);
    Ok(run.finish())
}

/// What the feet's sensors read: each foot's contact force (world), normal force, speed and x.
struct Feet {
    feet: [Vector2<f64>; 2],
    normal: [f64; 2],
    speed: [f64; 2],
    foot_x: [f64; 2],
}

/// A floating run in progress.
struct Runner<'a, const N: usize> {
    plant: Plant<'a, N>,
    experiment: &'a Experiment<'a, N>,
    pushes: &'a [Force<'a>],
    data: Data<N>,
    s: State<N>,
    /// The hip's standing height and its start x (world), m.
    hip0: f64,
    x0: f64,
    every: u64,
    /// The soft contact's forces over the last step (see `Plant::step`).
    last_forces: [Vector2<f64>; 2],
    /// The rigid contact's evaluation at the last step's end (this step's start).
    end: Option<super::rigid_step::RigidEval<N>>,
    window: Option<(f64, f64)>,
    t: f64,
    n: u64,
    /// A physical fall's time, located inside its step.
    located: Option<f64>,
    out: FloatingRun<N>,
    sums: [f64; 2],
}

impl<'a, const N: usize> Runner<'a, N> {
    fn start(
        model: &'a Model<N>,
        ground: &'a Ground,
        q0: &VecN<N>,
        qd0: &VecN<N>,
        experiment: &'a Experiment<'a, N>,
        pushes: &'a [Force<'a>],
    ) -> Result<Self, FloatingError> {
        let mut data = Data::new(model);
        let height = ground.contact.foot_height();
        let s = State::new(FloatingState {
            p: Vector2::new(0.0, height),
            pd: Vector2::zeros(),
            q: *q0,
            qd: *qd0,
        });
        let feet_bodies = [0, model.frames[model.swing_foot].body];
        let plant = Plant {
            model,
            ground,
            invweight: feet_bodies.map(|b| super::body_invweight0(model, &mut data, b)),
        };
        forward_kinematics(model, &mut data, q0);
        let hip = s.robot.p + frame_position(model, &data, model.hip) - data.origin[0];
        for (k, (_, at, _)) in contacts(model, &data, &s).into_iter().enumerate() {
            if at[1] - height < -1e-9 {
                return Err(FloatingError::Below(["first", "second"][k], height - at[1]));
            }
        }
        let mut held = [(0usize, Vector2::zeros()); MAX_FORCES];
        let n = pushes.len();
        for (slot, (frame, dir, profile)) in held.iter_mut().zip(pushes) {
            *slot = (*frame, dir * profile.value(0.0));
        }
        let (s, last_forces) = plant
            .start(&mut data, &s, &VecN::<N>::zeros(), &held[..n])
            .map_err(|e| match e {
                StepError::Dynamics(e) => FloatingError::Dynamics(e),
                StepError::Contact(why) => FloatingError::StartContact(why),
            })?;
        let window = support_window(
            experiment.disturbances,
            experiment.disturbances.iter().map(|_| Some(0.0)),
            experiment.duration,
        );
        Ok(Runner {
            every: ((ground.control_period / ground.dt).round() as u64).max(1),
            plant,
            experiment,
            pushes,
            data,
            s,
            hip0: hip[1],
            x0: hip[0],
            last_forces,
            end: None,
            window,
            t: 0.0,
            n: 0,
            located: None,
            out: FloatingRun {
                fell: false,
                time: 0.0,
                why: None,
                fall: None,
                steps: 0,
                distance: 0.0,
                max_depth: 0.0,
                slip_time: 0.0,
                peak_torque_norm: 0.0,
                rms_output_norm: 0.0,
                rms_ed_during_push: 0.0,
                push_window: window,
                evaluations: 1,
                samples: Vec::new(),
                touchdowns: Vec::new(),
            },
            sums: [0.0; 2],
        })
    }

    /// The disturbances' forces at `t`, held over a step (fixed-size, no allocation).
    fn held(&self, t: f64) -> ([(usize, Vector2<f64>); MAX_FORCES], usize) {
        let mut held = [(0usize, Vector2::zeros()); MAX_FORCES];
        for (slot, (frame, dir, profile)) in held.iter_mut().zip(self.pushes) {
            *slot = (*frame, dir * profile.value(t));
        }
        (held, self.pushes.len())
    }

    /// The disturbance the pinned model at the `stance` foot receives from the forces at `t`,
    /// in the fixed labelling's coordinates (after kinematics of the state): `(J_f −
    /// J_stance)ᵀ F`, J the fixed labelling's Jacobians.
    fn fixed_disturbance(&self, stance: Leg, t: f64) -> VecN<N> {
        let (model, data) = (self.plant.model, &self.data);
        let foot = match stance {
            Leg::First => None,
            Leg::Second => Some(frame_jacobian(model, data, model.swing_foot)),
        };
        let mut d = VecN::<N>::zeros();
        for (frame, dir, profile) in self.pushes {
            let mut j = frame_jacobian(model, data, *frame);
            if let Some(f) = &foot {
                j -= f;
            }
            d += j.transpose() * (dir * profile.value(t));
        }
        d
    }

    /// [`Self::fixed_disturbance`] in the stance leg's coordinates (`R⁻ᵀ d`): what the
    /// observer estimates.
    fn pinned_disturbance(&self, legs: &LegSwap<N>, stance: Leg, t: f64) -> VecN<N> {
        legs.force_to_stance(stance, &self.fixed_disturbance(stance, t))
    }

    /// Record the instant `t` of state `s` (torques `u` held and the disturbances' world
    /// force, contact forces `feet`, world hip `hip`) with the controller's last status.
    fn record(
        &mut self,
        controller: &HzdController<N>,
        legs: &LegSwap<N>,
        s: &State<N>,
        (u, force): (VecN<N>, Vector2<f64>),
        feet: [Vector2<f64>; 2],
        hip: Vector2<f64>,
    ) {
        let t = self.t;
        let st = controller.status();
        self.out.samples.push(FloatingSample {
            t,
            step: self.out.steps,
            stance: st.stance,
            base: s.robot.p,
            q: s.robot.q,
            qd: s.robot.qd,
            u,
            y: st.y,
            dhat: st.dhat,
            d: self.pinned_disturbance(legs, st.stance, t),
            feet,
            hip: Vector2::new(hip[0] - self.x0, hip[1]),
            force,
        });
    }

    /// The pinned simulator's fall rules with its default limits (world hip `hip`, the torso's
    /// tilt `tilt`, the step lasting `lasted` s): the hip below half its standing height, the
    /// torso tilted past 1 rad (the fixed labelling's `q[0]` is the base's absolute pitch, so
    /// frame angles are the world's), a step lasting 3× the gait's.
    fn physical_fall(&self, hip: Vector2<f64>, tilt: Option<f64>, lasted: f64) -> Option<Fall> {
        let rules = crate::sim::SimSettings::default();
        if hip[1] < rules.hip_min_fraction * self.hip0 {
            return Some(Fall::HipTooLow {
                height: hip[1],
                limit: rules.hip_min_fraction * self.hip0,
            });
        }
        if let Some(tilt) = tilt.filter(|t| t.abs() > rules.torso_limit) {
            return Some(Fall::TorsoTilt {
                tilt,
                limit: rules.torso_limit,
            });
        }
        let step_time = self.experiment.step_time;
        (lasted > rules.step_timeout_factor * step_time).then(|| Fall::Timeout {
            step: self.out.steps + 1,
            lasted,
            factor: rules.step_timeout_factor,
            step_time,
        })
    }

    /// The fall's time inside the step that ended at `t` (of `dt`), and the fall at it: the
    /// crossing of its rule by linear interpolation between the step's start (`before`: the
    /// hip's height and the torso's tilt there) and its end, the value at the limit; a timeout's
    /// exactly (`last_switch` + its multiple of the step time).
    fn locate(
        fall: Fall,
        before: Option<(f64, Option<f64>)>,
        (t, dt): (f64, f64),
        last_switch: f64,
    ) -> (f64, Fall) {
        let within = |g0: f64, g1: f64| {
            if g0 > 0.0 && g1 < 0.0 {
                t - dt + dt * g0 / (g0 - g1)
            } else {
                t
            }
        };
        match (fall, before) {
            (Fall::HipTooLow { height, limit }, Some((h0, _))) => (
                within(h0 - limit, height - limit),
                Fall::HipTooLow {
                    height: limit,
                    limit,
                },
            ),
            (Fall::TorsoTilt { tilt, limit }, Some((_, Some(t0)))) => (
                within(limit - t0.abs(), limit - tilt.abs()),
                Fall::TorsoTilt {
                    tilt: limit.copysign(tilt),
                    limit,
                },
            ),
            (
                Fall::Timeout {
                    step,
                    factor,
                    step_time,
                    ..
                },
                _,
            ) => (
                (last_switch + factor * step_time).min(t),
                Fall::Timeout {
                    step,
                    lasted: factor * step_time,
                    factor,
                    step_time,
                },
            ),
            (fall, _) => (t, fall),
        }
    }

    fn fall(&mut self, fall: Fall) {
        self.out.why = Some(fall.to_string());
        self.out.fall = Some(fall);
    }

    /// What the feet's sensors read at `s` (after kinematics of `s.q`), with the run's depth
    /// and slip tallies updated.
    fn sense(&mut self, s: &State<N>) -> Feet {
        let (model, ground) = (self.plant.model, self.plant.ground);
        let height = ground.contact.foot_height();
        let mut out = Feet {
            feet: [Vector2::zeros(); 2],
            normal: [0.0; 2],
            speed: [0.0; 2],
            foot_x: [0.0; 2],
        };
        let mut sliding = false;
        for (k, (_, at, v)) in contacts(model, &self.data, s).into_iter().enumerate() {
            out.feet[k] = match &ground.contact {
                GroundContact::Compliant(c) => {
                    let f = c.force(at[1], [v[0], v[1]], s.bristle[k]).force;
                    Vector2::new(f[0], f[1])
                }
                GroundContact::Soft(_) | GroundContact::Rigid(_) => self.last_forces[k],
            };
            out.normal[k] = out.feet[k][1];
            out.speed[k] = v.norm();
            sliding |= match &ground.contact {
                GroundContact::Rigid(_) => s.modes[k].slip().is_some(),
                _ => out.normal[k] > 1.0 && v[0].abs() > 1e-3,
            };
            out.foot_x[k] = at[0];
            self.out.max_depth = self.out.max_depth.max(height - at[1]);
        }
        if sliding {
            self.out.slip_time += ground.dt;
        }
        out
    }

    /// One step of the plant from `s` under the torques `tau` and the forces `pushes`; on rigid
    /// ground from the last step's end evaluation (this step's start).
    fn advance(
        &mut self,
        s: &State<N>,
        tau: &VecN<N>,
        pushes: super::floating::Pushes<'_>,
    ) -> Result<super::floating::Stepped<N>, StepError> {
        let GroundContact::Rigid(c) = &self.plant.ground.contact else {
            return self.plant.step(&mut self.data, s, tau, pushes);
        };
        let last = self.end.take();
        let (state, end, evaluations) =
            self.plant
                .rigid_step(c, &mut self.data, s, (tau, pushes), last.as_ref())?;
        self.end = Some(end);
        Ok(super::floating::Stepped {
            state,
            forces: end.forces,
            evaluations,
        })
    }

    /// The loop: measure, maybe control, step; until the end or a fall.
    fn go(&mut self, controller: &mut HzdController<N>, legs: &LegSwap<N>) {
        let model = self.plant.model;
        let ground = self.plant.ground;
        let exp = self.experiment;
        let dt = ground.dt;
        let period = self.every as f64 * dt;
        let dt_out = if exp.output_rate > 0.0 {
            1.0 / exp.output_rate
        } else {
            f64::INFINITY
        };
        let (mut next_out, mut last_switch, mut stance) = (0.0, 0.0, Leg::First);
        let mut before = None;
        let mut u = VecN::<N>::zeros();
        let mut tau = VecN::<N>::zeros();
        let ideal = controller.settings().ideal;
        // `data` holds the kinematics of `s.q` here: from the start, then from each `step`.
        while self.t < exp.duration {
            let t = self.t;
            let s = self.s;
            let Feet {
                feet,
                normal,
                speed,
                foot_x,
            } = self.sense(&s);
            let hip =
                s.robot.p + frame_position(model, &self.data, model.hip) - self.data.origin[0];
            let spin = s.robot.qd.amax();
            if spin * dt > 0.1 {
                self.fall(Fall::Numerical {
                    reason: format!(
                        "a joint turns at {spin:.3e} rad/s, faster than the step of {dt} s \
                         resolves (the controller's torques reached {:.3e} N·m)",
                        self.out.peak_torque_norm
                    ),
                });
                break;
            }
            let tilt = model
                .torso
                .map(|torso| crate::sim::falls::torso_tilt(model, &self.data, torso));
            if let Some(fall) = self.physical_fall(hip, tilt, t - last_switch) {
                let (at, fall) = Self::locate(fall, before, (t, dt), last_switch);
                self.located = Some(at);
                self.fall(fall);
                break;
            }
            before = Some((hip[1], tilt));
            if self.n % self.every == 0 {
                let swing = match stance {
                    Leg::First => 1,
                    Leg::Second => 0,
                };
                let touchdown = normal[swing] > 1.0 && t - last_switch > 0.5 * exp.step_time;
                let mut m = Measurement::new(t, s.robot.q, s.robot.qd);
                m.touchdown = touchdown;
                m.foot_speed = Some(speed);
                m.normal_force = Some(normal);
                // The true disturbance, for the ideal compensation (only it reads it).
                if ideal {
                    let after = if touchdown { stance.other() } else { stance };
                    m.disturbance = Some(self.fixed_disturbance(after, t));
                }
                let out = match controller.step(&m) {
                    Ok(out) => out,
                    Err(RuntimeError::SwitchBehind { ahead, .. }) => {
                        let st = controller.status();
                        self.fall(Fall::Scuff {
                            s: st.s,
                            distance: ahead.abs(),
                            behind: true,
                        });
                        break;
                    }
                    Err(e) => {
                        let bound = controller.divergence_bound();
                        self.fall(Fall::of_refusal(e, bound));
                        break;
                    }
                };
                let st = *controller.status();
                if touchdown {
                    let old = match stance {
                        Leg::First => 0,
                        Leg::Second => 1,
                    };
                    self.out.steps += 1;
                    self.out.touchdowns.push(super::FloatingTouchdown {
                        t,
                        step: self.out.steps,
                        stance: st.stance,
                        step_time: t - last_switch,
                        step_length: foot_x[1 - old] - foot_x[old],
                    });
                    stance = st.stance;
                    last_switch = t;
                }
                u = VecN::<N>::zeros();
                u.as_mut_slice()[..N - 1].copy_from_slice(&out.as_slice()[..N - 1]);
                tau = model.actuation(&out.as_slice()[..N - 1]);
                self.out.peak_torque_norm = self.out.peak_torque_norm.max(u.norm());
                self.sums[0] += st.y.norm_squared() * period;
                if let Some((a, b)) = self.window {
                    if t >= a && t < b {
                        let d = self.pinned_disturbance(legs, st.stance, t);
                        self.sums[1] += (st.dhat - d).norm_squared() * period;
                    }
                }
            }
            let (held, n) = self.held(t);
            if t >= next_out - 1e-12 {
                let force = held[..n].iter().map(|(_, f)| f).sum();
                self.record(controller, legs, &s, (u, force), feet, hip);
                next_out += dt_out;
            }
            match self.advance(&s, &tau, &held[..n]) {
                Ok(stepped) => {
                    self.s = stepped.state;
                    self.last_forces = stepped.forces;
                    self.out.evaluations += stepped.evaluations;
                }
                Err(e) => {
                    self.fall(Fall::Numerical {
                        reason: e.to_string(),
                    });
                    break;
                }
            }
            self.n += 1;
            self.t = self.n as f64 * dt;
        }
    }

    fn finish(mut self) -> FloatingRun<N> {
        let model = self.plant.model;
        forward_kinematics(model, &mut self.data, &self.s.robot.q);
        let hip_x = self.s.robot.p[0] + frame_position(model, &self.data, model.hip)[0]
            - self.data.origin[0][0];
        let time = self.located.unwrap_or(self.t).min(self.experiment.duration);
        let mut out = self.out;
        out.fell = out.fall.is_some();
        out.time = time;
        out.distance = hip_x - self.x0;
        out.rms_output_norm = if time > 0.0 {
            (self.sums[0] / time).sqrt()
        } else {
            0.0
        };
        out.rms_ed_during_push = match self.window {
            Some((a, b)) if b.min(time) > a => (self.sums[1] / (b.min(time) - a)).sqrt(),
            _ => 0.0,
        };
        out.push_window = self.window;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fall_is_located_where_its_rule_crosses_the_limit() {
        // The hip from 0.42 to 0.38 m over a step of 1 ms ending at 2.0 s, limit 0.40: crossed
        // half way. The tilt from 0.99 to −1.02 rad: its margin to 1 rad goes from 0.01 to
        // −0.02, crossing zero a third of the way.
        let hip = Fall::HipTooLow {
            height: 0.38,
            limit: 0.40,
        };
        let (t, f) = Runner::<5>::locate(hip.clone(), Some((0.42, None)), (2.0, 1e-3), 0.0);
        assert!((t - 1.9995).abs() < 1e-12, "{t}");
        assert_eq!(
            f,
            Fall::HipTooLow {
                height: 0.40,
                limit: 0.40
            }
        );
        let tilt = Fall::TorsoTilt {
            tilt: -1.02,
            limit: 1.0,
        };
        let (t, f) = Runner::<5>::locate(tilt, Some((0.5, Some(0.99))), (2.0, 1e-3), 0.0);
        assert!((t - (1.999 + 1e-3 / 3.0)).abs() < 1e-12, "{t}");
        assert_eq!(
            f,
            Fall::TorsoTilt {
                tilt: -1.0,
                limit: 1.0
            }
        );
        // At the start (no step before) the fall is where it is.
        let (t, _) = Runner::<5>::locate(hip, None, (0.0, 1e-3), 0.0);
        assert_eq!(t, 0.0);
    }
}
