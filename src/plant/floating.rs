//! The floating plant (issue 29): the robot free in the plane ([`floating_forward_dynamics`]),
//! a contact law at each foot ([`GroundContact`]: [`CompliantContact`] or MuJoCo's
//! [`SoftContact`]), world forces at frames, advanced over one fixed step with the torques
//! held ([`Method`]: RK4 or MuJoCo's semi-implicit Euler). The run around it is
//! [`walk`](super::walk).
//!
//! With the compliant law the bristle deflections are frozen within the step and then advanced
//! exactly (their equation is linear in `z` for the step's foot speed and normal force:
//! `z ← z_ss + (z − z_ss) e^{−r dt}`), which keeps the stiff relaxation `r = σ₀|v|/(μ F_n)` of
//! a lightly loaded foot stable. (Not yet: rigid contact with friction, event location, the
//! IMEX integrator.)
//!
//! [`floating_forward_dynamics`]: crate::model::floating_forward_dynamics

use super::{
    soft_forces, CompliantContact, ContactError, FootMode, RigidContact, SoftContact, Touch,
};
use crate::model::{
    floating_forward_dynamics_after_kinematics, floating_forward_dynamics_factored,
    floating_point_velocity, forward_kinematics, point_jacobian, Data, DynamicsError,
    FloatingForces, FloatingPoint, FloatingState, Model, VecN,
};
use nalgebra::Vector2;

/// The law of the contact at each foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GroundContact {
    /// Hunt–Crossley normal force and LuGre bristle friction at the foot point.
    Compliant(CompliantContact),
    /// MuJoCo's soft contact (`solref`, `solimp`, pyramidal friction cone) at foot spheres.
    Soft(SoftContact),
    /// Rigid ground with Coulomb friction: stick, slip, lift-off and impacts, located.
    Rigid(RigidContact),
}

impl GroundContact {
    /// Check the law's parameters for the step `dt`.
    pub fn check(&self, dt: f64) -> Result<(), ContactError> {
        match self {
            GroundContact::Compliant(c) => c.check(),
            GroundContact::Soft(c) => c.check(dt),
            GroundContact::Rigid(c) => c.check(),
        }
    }

    /// The height of the foot point above the ground when the foot just touches it (the foot
    /// sphere's radius; 0 for a point foot).
    pub fn foot_height(&self) -> f64 {
        match self {
            GroundContact::Compliant(_) | GroundContact::Rigid(_) => 0.0,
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
        if matches!(self.contact, GroundContact::Rigid(_)) && self.method != Method::Rk4 {
            return Err(FloatingError::RigidMethod);
        }
        if !(self.control_period >= self.dt && self.control_period <= 0.1) {
            return Err(FloatingError::Period(self.control_period));
        }
        Ok(())
    }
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
    /// The rigid contact with another method than RK4.
    #[error(
        "plant.method = \"semi_implicit_euler\" is for the soft and compliant contacts: the rigid \
         contact is integrated with RK4 between its located events (leave plant.method out)"
    )]
    RigidMethod,
    /// The contact cannot start (no consistent contact mode at the start state).
    #[error("the contact at the start: {0}")]
    StartContact(String),
    /// A disturbance the floating plant cannot apply.
    #[error("disturbance[{index}]: {why}")]
    Disturbance {
        /// Its index in the list.
        index: usize,
        /// Why, in words.
        why: String,
    },
}

/// Why a step of the floating plant failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The dynamics (a singular inertia, a non-finite rate).
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// The rigid contact's modes (no consistent one, chattering), in words.
    #[error("{0}")]
    Contact(String),
}

/// The most force disturbances a floating run applies.
pub const MAX_FORCES: usize = 4;

/// The plant's state: the robot, the two feet's bristle deflections (compliant contact), and
/// their modes and anchors (rigid contact: a sticking foot's x, a free foot's touch-down
/// height).
#[derive(Debug, Clone, Copy)]
pub(super) struct State<const N: usize> {
    pub robot: FloatingState<N>,
    pub bristle: [f64; 2],
    pub modes: [FootMode; 2],
    pub anchor: [f64; 2],
}

impl<const N: usize> State<N> {
    /// The robot with relaxed bristles and free feet.
    pub fn new(robot: FloatingState<N>) -> Self {
        State {
            robot,
            bristle: [0.0; 2],
            modes: [FootMode::Free; 2],
            anchor: [0.0; 2],
        }
    }
}

/// A step's outcome: the state, the contact forces a sensor reads over it, and the dynamics'
/// evaluations it took.
pub(super) struct Stepped<const N: usize> {
    pub state: State<N>,
    pub forces: [Vector2<f64>; 2],
    pub evaluations: usize,
}

/// What stays fixed over a run: the model, the ground, the feet's bodies' inverse weights.
pub(super) struct Plant<'a, const N: usize> {
    pub model: &'a Model<N>,
    pub ground: &'a Ground,
    /// MuJoCo's `body_invweight0` of each foot's body (the soft contact's regulariser).
    pub invweight: [f64; 2],
}

/// World forces held over a step, each at a frame's origin (at most [`MAX_FORCES`]).
pub(super) type Pushes<'a> = &'a [(usize, Vector2<f64>)];

/// The feet's points (the first leg's pivot, the second leg's foot frame) after kinematics.
pub(super) fn feet<const N: usize>(model: &Model<N>, data: &Data<N>) -> [FloatingPoint; 2] {
    [
        FloatingPoint {
            body: 0,
            r: Vector2::zeros(),
        },
        FloatingPoint::at(model, data, model.swing_foot),
    ]
}

/// Each foot's point, world position and velocity, after kinematics of `s.q`.
pub(super) fn contacts<const N: usize>(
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

/// The pushes as forces at points (after kinematics), in a fixed-size list with room for the
/// feet's two, and how many there are.
pub(super) fn push_points<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    pushes: Pushes<'_>,
) -> ([(FloatingPoint, Vector2<f64>); MAX_FORCES + 2], usize) {
    let none = (
        FloatingPoint {
            body: 0,
            r: Vector2::zeros(),
        },
        Vector2::zeros(),
    );
    let mut points = [none; MAX_FORCES + 2];
    let n = pushes.len().min(MAX_FORCES);
    for (slot, (frame, f)) in points.iter_mut().zip(&pushes[..n]) {
        *slot = (FloatingPoint::at(model, data, *frame), *f);
    }
    (points, n)
}

impl<const N: usize> Plant<'_, N> {
    /// The robot's rates under torques `tau`, the contacts and the forces `pushes`, and the
    /// contact force on each foot (world `[F_x, F_z]`).
    pub fn rates(
        &self,
        data: &mut Data<N>,
        s: &State<N>,
        tau: &VecN<N>,
        pushes: Pushes<'_>,
    ) -> Result<(FloatingState<N>, [Vector2<f64>; 2]), StepError> {
        let model = self.model;
        forward_kinematics(model, data, &s.robot.q);
        let (mut points, n) = push_points(model, data, pushes);
        let mut on_feet = [Vector2::zeros(); 2];
        let a = match &self.ground.contact {
            GroundContact::Compliant(c) => {
                for (k, (pt, at, v)) in contacts(model, data, s).into_iter().enumerate() {
                    let f = c.force(at[1], [v[0], v[1]], s.bristle[k]);
                    on_feet[k] = Vector2::new(f.force[0], f.force[1]);
                    points[n + k] = (pt, on_feet[k]);
                }
                let forces = FloatingForces {
                    tau: *tau,
                    points: &points[..n + 2],
                };
                floating_forward_dynamics_after_kinematics(model, data, &s.robot, &forces)?
            }
            GroundContact::Soft(c) => {
                let forces = FloatingForces {
                    tau: *tau,
                    points: &points[..n],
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
            GroundContact::Rigid(c) => {
                let e = self.rigid_eval(c, data, s, tau, pushes)?;
                return Ok((e.rates, e.forces));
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
    /// On rigid ground: `rigid_step` from a fresh evaluation (a run keeps the last step's end
    /// and calls `rigid_step` with it).
    pub fn step(
        &self,
        data: &mut Data<N>,
        s: &State<N>,
        tau: &VecN<N>,
        pushes: Pushes<'_>,
    ) -> Result<Stepped<N>, StepError> {
        if let GroundContact::Rigid(c) = &self.ground.contact {
            let (state, end, evaluations) = self.rigid_step(c, data, s, (tau, pushes), None)?;
            return Ok(Stepped {
                state,
                forces: end.forces,
                evaluations,
            });
        }
        let dt = self.ground.dt;
        let mut rate = |r: &FloatingState<N>| {
            let at = State { robot: *r, ..*s };
            self.rates(data, &at, tau, pushes)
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
        let mut next = State { robot, ..*s };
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
        let evaluations = match self.ground.method {
            Method::Rk4 => 4,
            Method::SemiImplicitEuler => 1,
        };
        Ok(Stepped {
            state: next,
            forces,
            evaluations,
        })
    }

    /// The state to start from at `s`: on rigid ground the feet on it (within 1e-9 m) get
    /// their modes (an impact first if one moves into the ground); the others unchanged.
    pub fn start(
        &self,
        data: &mut Data<N>,
        s: &State<N>,
        tau: &VecN<N>,
        pushes: Pushes<'_>,
    ) -> Result<(State<N>, [Vector2<f64>; 2]), StepError> {
        let mut s = *s;
        if let GroundContact::Rigid(c) = &self.ground.contact {
            forward_kinematics(self.model, data, &s.robot.q);
            let on = contacts(self.model, data, &s).map(|(_, at, _)| at[1] <= 1e-9);
            s = self.rigid_impact(c, data, &s, on, tau, pushes)?;
        }
        let forces = self.rates(data, &s, tau, pushes)?.1;
        forward_kinematics(self.model, data, &s.robot.q);
        Ok((s, forces))
    }
}

pub(super) fn axpy<const N: usize>(
    s: &FloatingState<N>,
    k: &FloatingState<N>,
    h: f64,
) -> FloatingState<N> {
    FloatingState {
        p: s.p + k.p * h,
        pd: s.pd + k.pd * h,
        q: s.q + k.q * h,
        qd: s.qd + k.qd * h,
    }
}
