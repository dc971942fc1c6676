//! The floating plant on compliant ground, driven by the controller component as a robot's
//! computer drives a robot (issue 29, in progress): the robot free in the plane
//! ([`floating_forward_dynamics`]), a [`CompliantContact`] at each foot, a horizontal force at
//! the hip, and [`HzdController`] called on a clock with what a robot measures — the joints,
//! the base's pitch (`q[0]`, with the fixed labelling's coordinates), each foot's speed and
//! normal force, and a touch-down signal from the swing foot's force. Falls are physical: the
//! hip below half its standing height, no step for 3× the gait's step time, the controller
//! refusing the state.
//!
//! Integration: classical RK4 at a fixed step `dt` with the torques held over it, the bristle
//! deflections frozen within the step and then advanced exactly (their equation is linear in
//! `z` for the step's foot speed and normal force: `z ← z_ss + (z − z_ss) e^{−r dt}`), which
//! keeps the stiff relaxation `r = σ₀|v|/(μ F_n)` of a lightly loaded foot stable. (Not yet:
//! rigid contact with friction, event location, the IMEX integrator, scenario files.)

use super::{soft_forces, CompliantContact, ContactError, SoftContact, Touch};
use crate::model::{
    floating_forward_dynamics_after_kinematics, floating_forward_dynamics_factored,
    floating_point_velocity, forward_kinematics, frame_position, point_jacobian, Data,
    DynamicsError, FloatingForces, FloatingPoint, FloatingState, Model, VecN,
};
use crate::runtime::{HzdController, Leg, Measurement, RuntimeError};
use nalgebra::Vector2;

/// The law of the contact at each foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GroundContact {
    /// Hunt–Crossley normal force and LuGre bristle friction at the foot point.
    Compliant(CompliantContact),
    /// MuJoCo's soft contact (`solref`, `solimp`, pyramidal friction cone) at foot spheres.
    Soft(SoftContact),
}

impl GroundContact {
    /// Check the law's parameters for the step `dt`.
    pub fn check(&self, dt: f64) -> Result<(), ContactError> {
        match self {
            GroundContact::Compliant(c) => c.check(),
            GroundContact::Soft(c) => c.check(dt),
        }
    }

    /// The height of the foot point above the ground when the foot just touches it (the foot
    /// sphere's radius; 0 for a point foot).
    pub fn foot_height(&self) -> f64 {
        match self {
            GroundContact::Compliant(_) => 0.0,
            GroundContact::Soft(c) => c.foot_radius,
        }
    }
}

/// How the plant's state is advanced over one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Classical fourth-order Runge–Kutta, the torques held over the step.
    #[default]
    Rk4,
    /// Semi-implicit (symplectic) Euler — `q̇ += dt q̈`, then `q += dt q̇` — MuJoCo's `Euler`
    /// and `implicitfast` on a model without velocity-dependent passive or actuator forces:
    /// for side-by-side comparisons with MuJoCo at its step.
    SemiImplicitEuler,
}

/// The ground, the integration step and the controller's period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ground {
    /// The contact at each foot.
    pub contact: GroundContact,
    /// The integration step, s.
    pub dt: f64,
    /// The controller's period, s: it is called every `round(control_period / dt)` steps (at
    /// least every step), sees the state of that instant, and its torques are held until the
    /// next call — as on a robot's clock.
    pub control_period: f64,
    /// The integration method.
    pub method: Method,
}

impl Ground {
    /// Check the step (in (0, 0.01] s), the contact's parameters for it and the controller's
    /// period (in [dt, 0.1] s).
    pub fn check(&self) -> Result<(), FloatingError> {
        if !(self.dt > 0.0 && self.dt <= 0.01) {
            return Err(FloatingError::Step(self.dt));
        }
        self.contact.check(self.dt)?;
        if !(self.control_period >= self.dt && self.control_period <= 0.1) {
            return Err(FloatingError::Period(self.control_period));
        }
        Ok(())
    }
}

/// How a floating run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatingRun {
    /// Whether the robot fell (stopped walking) before the end.
    pub fell: bool,
    /// The time reached, s (the fall's, if it fell).
    pub time: f64,
    /// Why it fell, in words.
    pub why: Option<String>,
    /// Steps (touch-downs) taken.
    pub steps: usize,
    /// How far the hip went, m.
    pub distance: f64,
    /// The largest penetration of a foot, m.
    pub max_depth: f64,
}

/// What stops a floating run from starting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FloatingError {
    /// A contact parameter is out of range.
    #[error(transparent)]
    Contact(#[from] ContactError),
    /// The step is not a positive number below 10 ms.
    #[error("the integration step dt = {0} s is not allowed: it must be in (0, 0.01]")]
    Step(f64),
    /// A foot starts below the ground.
    #[error("the start puts the {0} foot {1:.4} m below the ground")]
    Below(&'static str, f64),
    /// The controller's period is not in [dt, 0.1] s.
    #[error("the controller period {0} s is not allowed: it must be in [dt, 0.1]")]
    Period(f64),
    /// The duration or the start state is not one to simulate.
    #[error("{0}")]
    Start(String),
    /// The dynamics failed at the start.
    #[error("the dynamics at the start: {0}")]
    Dynamics(#[from] DynamicsError),
}

/// The plant's state: the robot and the two feet's bristle deflections.
#[derive(Debug, Clone, Copy)]
struct State<const N: usize> {
    robot: FloatingState<N>,
    bristle: [f64; 2],
}

/// What stays fixed over a run: the model, the ground, the feet's bodies' inverse weights.
struct Plant<'a, const N: usize> {
    model: &'a Model<N>,
    ground: &'a Ground,
    /// MuJoCo's `body_invweight0` of each foot's body (the soft contact's regulariser).
    invweight: [f64; 2],
}

/// The feet's points (the first leg's pivot, the second leg's foot frame) after kinematics.
fn feet<const N: usize>(model: &Model<N>, data: &Data<N>) -> [FloatingPoint; 2] {
    [
        FloatingPoint {
            body: 0,
            r: Vector2::zeros(),
        },
        FloatingPoint::at(model, data, model.swing_foot),
    ]
}

/// Each foot's point, world position and velocity, after kinematics of `s.q`.
fn contacts<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    s: &State<N>,
) -> [(FloatingPoint, Vector2<f64>, Vector2<f64>); 2] {
    feet(model, data).map(|pt| {
        let at = s.robot.p + pt.r;
        let v = floating_point_velocity(model, data, &s.robot, &pt);
        (pt, at, v)
    })
}

impl<const N: usize> Plant<'_, N> {
    /// The robot's rates under torques `tau`, the contacts and the hip force, and the contact
    /// force on each foot (world `[F_x, F_z]`).
    fn rates(
        &self,
        data: &mut Data<N>,
        s: &State<N>,
        tau: &VecN<N>,
        hip_force: f64,
    ) -> Result<(FloatingState<N>, [Vector2<f64>; 2]), DynamicsError> {
        let model = self.model;
        forward_kinematics(model, data, &s.robot.q);
        let hip = FloatingPoint::at(model, data, model.hip);
        let push = (hip, Vector2::new(hip_force, 0.0));
        let mut on_feet = [Vector2::zeros(); 2];
        let a = match &self.ground.contact {
            GroundContact::Compliant(c) => {
                let mut points = [push; 3];
                for (k, (pt, at, v)) in contacts(model, data, s).into_iter().enumerate() {
                    let f = c.force(at[1], [v[0], v[1]], s.bristle[k]);
                    on_feet[k] = Vector2::new(f.force[0], f.force[1]);
                    points[k + 1] = (pt, on_feet[k]);
                }
                let forces = FloatingForces {
                    tau: *tau,
                    points: &points,
                };
                floating_forward_dynamics_after_kinematics(model, data, &s.robot, &forces)?
            }
            GroundContact::Soft(c) => {
                let forces = FloatingForces {
                    tau: *tau,
                    points: &[push],
                };
                let (mut a, inertia) =
                    floating_forward_dynamics_factored(model, data, &s.robot, &forces)?;
                let mut touches = [Touch::<N>::none(); 2];
                let mut foot_of = [0usize; 2];
                let mut n = 0;
                for (k, pt) in feet(model, data).into_iter().enumerate() {
                    let centre = s.robot.p + pt.r;
                    let dist = centre[1] - c.foot_radius;
                    if dist < 0.0 {
                        // MuJoCo's contact point: midway in the penetration.
                        let at = Vector2::new(centre[0], 0.5 * dist) - s.robot.p + data.origin[0];
                        let j = point_jacobian(model, data, pt.body, &at);
                        touches[n] = Touch {
                            j,
                            v: s.robot.pd + j * s.robot.qd,
                            a0: a.pdd + j * a.qdd,
                            dist,
                            invweight: self.invweight[k],
                        };
                        foot_of[n] = k;
                        n += 1;
                    }
                }
                let f = soft_forces(c, &inertia, &touches[..n]).ok_or(DynamicsError::NotFinite)?;
                for slot in 0..n {
                    on_feet[foot_of[slot]] = f.world[slot];
                    let d = inertia.response(&touches[slot].j, &f.world[slot]);
                    a.pdd += d.pdd;
                    a.qdd += d.qdd;
                }
                a
            }
        };
        Ok((
            FloatingState {
                p: s.robot.pd,
                pd: a.pdd,
                q: s.robot.qd,
                qd: a.qdd,
            },
            on_feet,
        ))
    }

    /// One step of the robot (bristles frozen), then the bristles advanced exactly. Leaves
    /// the kinematics of the new state in `data`; returns the contact forces averaged over the
    /// step with the method's weights (the step's impulse over `dt`: what a force sensor that
    /// integrates over the step reads; for Euler the forces at the step's start, MuJoCo's
    /// `efc_force` after its step).
    fn step(
        &self,
        data: &mut Data<N>,
        s: &State<N>,
        tau: &VecN<N>,
        hip_force: f64,
    ) -> Result<(State<N>, [Vector2<f64>; 2]), DynamicsError> {
        let dt = self.ground.dt;
        let mut rate = |r: &FloatingState<N>| {
            let at = State {
                robot: *r,
                bristle: s.bristle,
            };
            self.rates(data, &at, tau, hip_force)
        };
        let (k1, f1) = rate(&s.robot)?;
        let (robot, forces) = match self.ground.method {
            Method::Rk4 => {
                let (k2, f2) = rate(&axpy(&s.robot, &k1, dt / 2.0))?;
                let (k3, f3) = rate(&axpy(&s.robot, &k2, dt / 2.0))?;
                let (k4, f4) = rate(&axpy(&s.robot, &k3, dt))?;
                let mut robot = s.robot;
                for (k, w) in [(&k1, 1.0), (&k2, 2.0), (&k3, 2.0), (&k4, 1.0)] {
                    robot = axpy(&robot, k, dt * w / 6.0);
                }
                let mean = |i: usize| (f1[i] + (f2[i] + f3[i]) * 2.0 + f4[i]) / 6.0;
                (robot, [mean(0), mean(1)])
            }
            Method::SemiImplicitEuler => {
                let pd = s.robot.pd + k1.pd * dt;
                let qd = s.robot.qd + k1.qd * dt;
                let robot = FloatingState {
                    p: s.robot.p + pd * dt,
                    pd,
                    q: s.robot.q + qd * dt,
                    qd,
                };
                (robot, f1)
            }
        };
        let mut next = State {
            robot,
            bristle: s.bristle,
        };
        forward_kinematics(self.model, data, &robot.q);
        if let GroundContact::Compliant(c) = &self.ground.contact {
            for (k, (_, at, v)) in contacts(self.model, data, &next).into_iter().enumerate() {
                let f = c.force(at[1], [v[0], v[1]], 0.0);
                let z = next.bristle[k];
                next.bristle[k] = if f.force[1] <= 0.0 {
                    0.0
                } else {
                    let r = c.bristle_stiffness * v[0].abs() / (c.mu * f.force[1]);
                    if r * dt < 1e-12 {
                        z + v[0] * dt
                    } else {
                        let ss = v[0] / r;
                        ss + (z - ss) * (-r * dt).exp()
                    }
                };
            }
        }
        Ok((next, forces))
    }
}

fn axpy<const N: usize>(s: &FloatingState<N>, k: &FloatingState<N>, h: f64) -> FloatingState<N> {
    FloatingState {
        p: s.p + k.p * h,
        pd: s.pd + k.pd * h,
        q: s.q + k.q * h,
        qd: s.qd + k.qd * h,
    }
}

/// Walk `model` on `ground` from the pinned state `(q0, qd0)` (fixed labelling, the first leg
/// in stance, its foot at the origin) for `duration` s under the controller, with the
/// horizontal force `hip_force(t)` (N) at the hip. `step_time` is the gait's (for the
/// touch-down signal's guard and the stopped-walking rule).
#[allow(clippy::too_many_arguments)]
pub fn walk<const N: usize>(
    model: &Model<N>,
    controller: &mut HzdController<N>,
    q0: &VecN<N>,
    qd0: &VecN<N>,
    step_time: f64,
    ground: &Ground,
    duration: f64,
    hip_force: &dyn Fn(f64) -> f64,
) -> Result<FloatingRun, FloatingError> {
    ground.check()?;
    let every = ((ground.control_period / ground.dt).round() as u64).max(1);
    crate::limits::DURATION
        .check(duration)
        .map_err(|e| FloatingError::Start(format!("duration: {e}")))?;
    if !(q0.iter().chain(qd0.iter()).all(|x| x.is_finite())) {
        return Err(FloatingError::Start("the start state is not finite".into()));
    }
    let mut data = Data::new(model);
    let height = ground.contact.foot_height();
    let mut s = State {
        robot: FloatingState {
            p: Vector2::new(0.0, height),
            pd: Vector2::zeros(),
            q: *q0,
            qd: *qd0,
        },
        bristle: [0.0; 2],
    };
    let feet_bodies = [0, model.frames[model.swing_foot].body];
    let plant = Plant {
        model,
        ground,
        invweight: feet_bodies.map(|b| super::body_invweight0(model, &mut data, b)),
    };
    forward_kinematics(model, &mut data, q0);
    let hip0 = s.robot.p[1] + frame_position(model, &data, model.hip)[1] - data.origin[0][1];
    let x0 = s.robot.p[0] + frame_position(model, &data, model.hip)[0] - data.origin[0][0];
    for (k, (_, at, _)) in contacts(model, &data, &s).into_iter().enumerate() {
        if at[1] - height < -1e-9 {
            return Err(FloatingError::Below(["first", "second"][k], height - at[1]));
        }
    }
    // The soft contact's forces over the last step (see `Plant::step`), first those at the
    // start with no torque.
    let mut last_forces = plant
        .rates(&mut data, &s, &VecN::<N>::zeros(), hip_force(0.0))?
        .1;
    forward_kinematics(model, &mut data, q0);
    let (mut t, mut n, mut steps, mut last_switch, mut stance) =
        (0.0, 0u64, 0usize, 0.0, Leg::First);
    let mut tau = VecN::<N>::zeros();
    let mut max_depth: f64 = 0.0;
    let mut why = None;
    // `data` holds the kinematics of `s.q` here: from the start, then from each `step`.
    while t < duration {
        let mut normal = [0.0; 2];
        let mut speed = [0.0; 2];
        for (k, (_, at, v)) in contacts(model, &data, &s).into_iter().enumerate() {
            normal[k] = match &ground.contact {
                GroundContact::Compliant(c) => c.force(at[1], [v[0], v[1]], s.bristle[k]).force[1],
                GroundContact::Soft(_) => last_forces[k][1],
            };
            speed[k] = v.norm();
            max_depth = max_depth.max(height - at[1]);
        }
        let hip = s.robot.p + frame_position(model, &data, model.hip) - data.origin[0];
        if hip[1] < 0.5 * hip0 {
            why = Some("the hip fell below half its standing height".to_string());
            break;
        }
        if t - last_switch > 3.0 * step_time {
            why = Some("stopped walking (no step for 3× the gait's step time)".to_string());
            break;
        }
        if n % every == 0 {
            let swing = match stance {
                Leg::First => 1,
                Leg::Second => 0,
            };
            let touchdown = normal[swing] > 1.0 && t - last_switch > 0.5 * step_time;
            let mut m = Measurement::new(t, s.robot.q, s.robot.qd);
            m.touchdown = touchdown;
            m.foot_speed = Some(speed);
            m.normal_force = Some(normal);
            let u = match controller.step(&m) {
                Ok(u) => u,
                Err(e @ RuntimeError::SwitchBehind { .. }) => {
                    why = Some(format!("stopped walking: {e}"));
                    break;
                }
                Err(e) => {
                    why = Some(format!("the controller refused the state: {e}"));
                    break;
                }
            };
            if touchdown {
                stance = controller.status().stance;
                steps += 1;
                last_switch = t;
            }
            tau = model.actuation(&u.as_slice()[..N - 1]);
        }
        match plant.step(&mut data, &s, &tau, hip_force(t)) {
            Ok((next, forces)) => {
                s = next;
                last_forces = forces;
            }
            Err(e) => {
                why = Some(format!("numerical failure: {e}"));
                break;
            }
        }
        n += 1;
        t = n as f64 * ground.dt;
    }
    forward_kinematics(model, &mut data, &s.robot.q);
    let hip_x = s.robot.p[0] + frame_position(model, &data, model.hip)[0] - data.origin[0][0];
    Ok(FloatingRun {
        fell: why.is_some(),
        time: t.min(duration),
        why,
        steps,
        distance: hip_x - x0,
        max_depth,
    })
}
