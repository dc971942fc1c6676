//! The floating plant's steps on rigid ground ([`RigidContact`], its law in `rigid.rs`): RK4
//! in the feet's modes, each transition located and handled — an impact ([`rigid_impact`]) or
//! new modes — before the rest of the step.

use super::floating::{axpy, feet, push_points, Plant, Pushes, State, StepError, MAX_FORCES};
use super::{ContactFoot, ContactProblem, FootMode, Level, RigidContact, REST_SPEED};
use crate::model::{
    floating_forward_dynamics_factored, forward_kinematics, point_jacobian, point_jdot_qd, Data,
    FloatingAcceleration, FloatingForces, FloatingInertia, FloatingState, Model, VecN,
};
use nalgebra::{Matrix2, SMatrix, Vector2};

/// What [`Plant::rigid_eval`] finds at a state: the rates, the contact forces and each foot's
/// guard (its mode ends where the guard crosses zero).
#[derive(Debug, Clone, Copy)]
pub(super) struct RigidEval<const N: usize> {
    pub rates: FloatingState<N>,
    pub forces: [Vector2<f64>; 2],
    pub guards: [f64; 2],
    /// What it was computed from, so that the same state under other torques and pushes
    /// needs no new dynamics ([`Plant::rigid_reuse`]): the accelerations without contacts, the
    /// inverse inertia, the feet, the torques and the pushes.
    free: FloatingAcceleration<N>,
    inertia: FloatingInertia<N>,
    feet: FeetState<N>,
    tau: VecN<N>,
    pushes: [(usize, Vector2<f64>); MAX_FORCES],
    n_pushes: usize,
}

impl<const N: usize> RigidEval<N> {
    fn worst(&self) -> (usize, f64) {
        if self.guards[0] <= self.guards[1] {
            (0, self.guards[0])
        } else {
            (1, self.guards[1])
        }
    }
}

/// A free foot that left the ground touches it again this far below (m): past the drift a
/// lifted foot leaves.
const TOUCH_DEPTH: f64 = 1e-9;
/// The most mode changes in one step before the modes are declared chattering.
const MAX_EVENTS: usize = 24;

/// The feet's kinematics at a state, with the contact problem's biases and Λ.
#[derive(Debug, Clone, Copy)]
struct FeetState<const N: usize> {
    j: [SMatrix<f64, 2, N>; 2],
    at: [Vector2<f64>; 2],
    problem: ContactProblem,
}

impl<const N: usize> Plant<'_, N> {
    fn tolerances(&self, level: Level) -> (f64, f64) {
        let weight = self.model.total_mass * self.model.gravity;
        match level {
            Level::Acceleration => (1e-8 * weight, 1e-8 * self.model.gravity),
            Level::Impulse => (1e-8 * self.model.total_mass, 1e-8),
        }
    }

    /// Baumgarte's gain α (1/s): fast beside the gait, slow beside the step.
    fn baumgarte(&self) -> f64 {
        (0.05 / self.ground.dt).min(50.0)
    }

    /// The feet's problem at `s` (accelerations without contacts `a0`, inverse inertia
    /// `inertia`; `data` after the factored dynamics of `s`).
    fn feet_state(
        &self,
        data: &Data<N>,
        s: &State<N>,
        (a0, inertia): (&FloatingAcceleration<N>, &FloatingInertia<N>),
        needed: [bool; 2],
    ) -> FeetState<N> {
        let model = self.model;
        let alpha = self.baumgarte();
        let pts = feet(model, data);
        let mut j = [SMatrix::zeros(); 2];
        let mut at = [Vector2::zeros(); 2];
        let mut x = [SMatrix::<f64, N, 2>::zeros(); 2];
        let none = ContactFoot {
            v: Vector2::zeros(),
            bias: Vector2::zeros(),
            target: Vector2::zeros(),
        };
        let mut out = [none; 2];
        for (k, pt) in pts.iter().enumerate() {
            let world = pt.r + data.origin[0];
            j[k] = point_jacobian(model, data, pt.body, &world);
            at[k] = s.robot.p + pt.r;
            out[k].v = s.robot.pd + j[k] * s.robot.qd;
            if !needed[k] {
                continue;
            }
            let v = out[k].v;
            x[k] = inertia.mobility(&j[k]);
            let drift = point_jdot_qd(model, data, pt.body, &world, &s.robot.qd);
            let e = Vector2::new(at[k][0] - s.anchor[k], at[k][1]);
            out[k].bias = a0.pdd + j[k] * a0.qdd + drift;
            out[k].target = -v * (2.0 * alpha) - e * (alpha * alpha);
        }
        let mut lambda = [[Matrix2::zeros(); 2]; 2];
        for k in 0..2 {
            for l in 0..2 {
                if needed[k] && needed[l] {
                    lambda[k][l] = inertia.point_inverse_inertia_with(&j[k], &x[l]);
                }
            }
        }
        FeetState {
            j,
            at,
            problem: ContactProblem { feet: out, lambda },
        }
    }

    /// The accelerations at `robot` without the contacts (torques `tau`, the pushes) and the
    /// factored inverse inertia; leaves the kinematics, velocities, M and h in `data`.
    fn unconstrained(
        &self,
        data: &mut Data<N>,
        robot: &FloatingState<N>,
        tau: &VecN<N>,
        pushes: Pushes<'_>,
    ) -> Result<(FloatingAcceleration<N>, FloatingInertia<N>), StepError> {
        forward_kinematics(self.model, data, &robot.q);
        let (points, n) = push_points(self.model, data, pushes);
        let forces = FloatingForces {
            tau: *tau,
            points: &points[..n],
        };
        Ok(floating_forward_dynamics_factored(
            self.model, data, robot, &forces,
        )?)
    }

    /// The rates at `s` in its feet's modes, the contact forces and the guards.
    pub(super) fn rigid_eval(
        &self,
        c: &RigidContact,
        data: &mut Data<N>,
        s: &State<N>,
        tau: &VecN<N>,
        pushes: Pushes<'_>,
    ) -> Result<RigidEval<N>, StepError> {
        let (free, inertia) = self.unconstrained(data, &s.robot, tau, pushes)?;
        let feet = self.feet_state(data, s, (&free, &inertia), s.modes.map(|m| m.in_contact()));
        let mut held = [(0usize, Vector2::zeros()); MAX_FORCES];
        let n_pushes = pushes.len().min(MAX_FORCES);
        held[..n_pushes].copy_from_slice(&pushes[..n_pushes]);
        self.constrained(
            c,
            s,
            RigidEval {
                rates: s.robot,
                forces: [Vector2::zeros(); 2],
                guards: [0.0; 2],
                free,
                inertia,
                feet,
                tau: *tau,
                pushes: held,
                n_pushes,
            },
        )
    }

    /// [`Self::rigid_eval`] at the state `s` of `e` (`data` holding its kinematics) under other
    /// torques and pushes (the same frames), without new dynamics: the accelerations and the
    /// feet's biases are linear in them (`FloatingInertia::torque_response`, `response`), the
    /// contact forces are solved anew. `None` if the pushes' frames differ.
    pub(super) fn rigid_reuse(
        &self,
        c: &RigidContact,
        data: &Data<N>,
        s: &State<N>,
        e: &RigidEval<N>,
        (tau, pushes): (&VecN<N>, Pushes<'_>),
    ) -> Option<Result<RigidEval<N>, StepError>> {
        let n = pushes.len();
        if n != e.n_pushes || pushes.iter().zip(&e.pushes).any(|(a, b)| a.0 != b.0) {
            return None;
        }
        let model = self.model;
        let mut d = e.inertia.torque_response(&(tau - e.tau));
        for ((frame, f), (_, f0)) in pushes.iter().zip(&e.pushes) {
            let pt = crate::model::FloatingPoint::at(model, data, *frame);
            let j = point_jacobian(model, data, pt.body, &(pt.r + data.origin[0]));
            let r = e.inertia.response(&j, &(f - f0));
            d.pdd += r.pdd;
            d.qdd += r.qdd;
        }
        let mut next = *e;
        next.free.pdd += d.pdd;
        next.free.qdd += d.qdd;
        for k in 0..2 {
            next.feet.problem.feet[k].bias += d.pdd + next.feet.j[k] * d.qdd;
        }
        next.tau = *tau;
        next.pushes[..n].copy_from_slice(pushes);
        Some(self.constrained(c, s, next))
    }

    /// The contact forces of `e`'s feet in `s`'s modes, the rates with them and the guards.
    fn constrained(
        &self,
        c: &RigidContact,
        s: &State<N>,
        mut e: RigidEval<N>,
    ) -> Result<RigidEval<N>, StepError> {
        let fs = &e.feet;
        let f = if s.modes.iter().any(|m| m.in_contact()) {
            fs.problem.forces(c.mu, s.modes).ok_or_else(|| {
                StepError::Contact("the feet's contact constraints are singular".into())
            })?
        } else {
            [Vector2::zeros(); 2]
        };
        let mut a = e.free;
        let force_tol = self.tolerances(Level::Acceleration).0;
        for (k, fk) in f.iter().enumerate() {
            if s.modes[k].in_contact() {
                let d = e.inertia.response(&fs.j[k], fk);
                a.pdd += d.pdd;
                a.qdd += d.qdd;
            }
            // Each guard has a margin past the tolerance its mode was chosen with, so a mode
            // just chosen does not end at once.
            let v = fs.problem.feet[k].v;
            let margin = 2.0 * force_tol;
            e.guards[k] = match s.modes[k] {
                FootMode::Free => fs.at[k][1] - s.anchor[k],
                FootMode::Stick => (fk[1] + margin).min(c.mu * fk[1] - fk[0].abs() + margin),
                m => (fk[1] + margin).min(m.slip().unwrap_or(0.0) * v[0] + 0.5 * REST_SPEED),
            };
        }
        e.rates = FloatingState {
            p: s.robot.pd,
            pd: a.pdd,
            q: s.robot.qd,
            qd: a.qdd,
        };
        e.forces = f;
        Ok(e)
    }

    /// One RK4 step of `h` in the feet's current modes, and the evaluation at its end.
    fn rigid_rk4(
        &self,
        c: &RigidContact,
        data: &mut Data<N>,
        s: &State<N>,
        k1: &RigidEval<N>,
        (tau, pushes): (&VecN<N>, Pushes<'_>),
        h: f64,
    ) -> Result<(State<N>, RigidEval<N>), StepError> {
        let at = |r: FloatingState<N>| State { robot: r, ..*s };
        let k2 = self.rigid_eval(
            c,
            data,
            &at(axpy(&s.robot, &k1.rates, h / 2.0)),
            tau,
            pushes,
        )?;
        let k3 = self.rigid_eval(
            c,
            data,
            &at(axpy(&s.robot, &k2.rates, h / 2.0)),
            tau,
            pushes,
        )?;
        let k4 = self.rigid_eval(c, data, &at(axpy(&s.robot, &k3.rates, h)), tau, pushes)?;
        let mut robot = s.robot;
        for (k, w) in [
            (&k1.rates, 1.0),
            (&k2.rates, 2.0),
            (&k3.rates, 2.0),
            (&k4.rates, 1.0),
        ] {
            robot = axpy(&robot, k, h * w / 6.0);
        }
        let next = at(robot);
        let end = self.rigid_eval(c, data, &next, tau, pushes)?;
        Ok((next, end))
    }

    /// One step of `dt` on rigid ground: RK4 in the feet's modes, each transition located (the
    /// Illinois method on the step's length, to 1e-10 s) and handled (an impact, or new modes)
    /// before the rest of the step. Returns the state, the contact forces at its end and the
    /// dynamics' evaluations.
    pub(super) fn rigid_step(
        &self,
        c: &RigidContact,
        data: &mut Data<N>,
        s: &State<N>,
        (tau, pushes): (&VecN<N>, Pushes<'_>),
        last: Option<&RigidEval<N>>,
    ) -> Result<(State<N>, RigidEval<N>, usize), StepError> {
        let mut s = *s;
        let mut left = self.ground.dt;
        // The last step's end is this step's start: its evaluation serves under the new
        // torques and pushes (`data` holds its kinematics).
        let (mut k1, mut evals) =
            match last.and_then(|e| self.rigid_reuse(c, data, &s, e, (tau, pushes))) {
                Some(k1) => (k1?, 0),
                None => (self.rigid_eval(c, data, &s, tau, pushes)?, 1),
            };
        for _ in 0..MAX_EVENTS {
            let (s1, e1) = self.rigid_rk4(c, data, &s, &k1, (tau, pushes), left)?;
            evals += 4;
            let (foot, g) = e1.worst();
            if g >= 0.0 {
                return Ok((s1, e1, evals));
            }
            // Illinois on h ∈ (lo, hi]: the earliest crossing of a guard.
            let (mut lo, mut g_lo) = (0.0, k1.worst().1.max(0.0));
            let (mut hi, mut g_hi, mut at_hi, mut foot_hi) = (left, g, (s1, e1), foot);
            let mut side = 0i8;
            for _ in 0..60 {
                if hi - lo <= 1e-10 {
                    break;
                }
                let h = if g_lo - g_hi > 0.0 {
                    (lo + (hi - lo) * g_lo / (g_lo - g_hi))
                        .clamp(lo + 0.01 * (hi - lo), hi - 0.01 * (hi - lo))
                } else {
                    0.5 * (lo + hi)
                };
                let (sh, eh) = self.rigid_rk4(c, data, &s, &k1, (tau, pushes), h)?;
                evals += 4;
                let (fh, gh) = eh.worst();
                if gh < 0.0 {
                    (hi, g_hi, at_hi, foot_hi) = (h, gh, (sh, eh), fh);
                    if side == -1 {
                        g_lo *= 0.5;
                    }
                    side = -1;
                } else {
                    (lo, g_lo) = (h, gh);
                    if side == 1 {
                        g_hi *= 0.5;
                    }
                    side = 1;
                }
            }
            s = self.transition(c, data, &at_hi.0, foot_hi, tau, pushes)?;
            left -= hi;
            k1 = self.rigid_eval(c, data, &s, tau, pushes)?;
            evals += 1;
            if left <= 1e-12 {
                return Ok((s, k1, evals));
            }
        }
        Err(StepError::Contact(format!(
            "the feet's contact modes changed more than {MAX_EVENTS} times in one step of {} s \
             (chattering or Zeno behaviour; the first foot {}, the second {})",
            self.ground.dt,
            s.modes[0].name(),
            s.modes[1].name()
        )))
    }

    /// The new modes after `foot`'s guard crossed zero at `s`: an impact if it was free, else
    /// the first consistent modes with its old one tried last.
    fn transition(
        &self,
        c: &RigidContact,
        data: &mut Data<N>,
        s: &State<N>,
        foot: usize,
        tau: &VecN<N>,
        pushes: Pushes<'_>,
    ) -> Result<State<N>, StepError> {
        if s.modes[foot] == FootMode::Free {
            let mut eligible = s.modes.map(|m| m.in_contact());
            eligible[foot] = true;
            return self.rigid_impact(c, data, s, eligible, tau, pushes);
        }
        let mut avoid = [None; 2];
        avoid[foot] = Some(s.modes[foot]);
        self.settle(
            c,
            data,
            s,
            s.modes.map(|m| m.in_contact()),
            avoid,
            tau,
            pushes,
        )
    }

    /// The plastic impact of the `eligible` feet at `s` (see the module), then their modes.
    pub(super) fn rigid_impact(
        &self,
        c: &RigidContact,
        data: &mut Data<N>,
        s: &State<N>,
        eligible: [bool; 2],
        tau: &VecN<N>,
        pushes: Pushes<'_>,
    ) -> Result<State<N>, StepError> {
        let (next, modes, _) = rigid_impact(self.model, data, c, &s.robot, eligible)?;
        let after = State {
            robot: next,
            modes: [FootMode::Free; 2],
            ..*s
        };
        // The touching feet are on the ground whatever their impulse: the accelerations decide
        // whether they stay.
        let mut on_ground = modes.map(|m| m.in_contact());
        for k in 0..2 {
            on_ground[k] |= eligible[k] && !s.modes[k].in_contact();
        }
        self.settle(c, data, &after, on_ground, [None; 2], tau, pushes)
    }

    /// The feet's modes at `s` for the `eligible` feet (on the ground, at rest normally):
    /// the first consistent ones, `avoid` last. Sticking feet keep their anchor or take it here.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn settle(
        &self,
        c: &RigidContact,
        data: &mut Data<N>,
        s: &State<N>,
        eligible: [bool; 2],
        avoid: [Option<FootMode>; 2],
        tau: &VecN<N>,
        pushes: Pushes<'_>,
    ) -> Result<State<N>, StepError> {
        let model = self.model;
        let (a, inertia) = self.unconstrained(data, &s.robot, tau, pushes)?;
        let mut fresh = *s;
        // A foot that sticks anew is anchored where it is.
        let pts = feet(model, data);
        for (k, pt) in pts.iter().enumerate() {
            if s.modes[k] != FootMode::Stick {
                fresh.anchor[k] = s.robot.p[0] + pt.r[0];
            }
        }
        let fs = self.feet_state(data, &fresh, (&a, &inertia), eligible);
        let (modes, _) = fs
            .problem
            .select(
                (c.mu, Level::Acceleration),
                eligible,
                avoid,
                self.tolerances(Level::Acceleration),
            )
            .ok_or_else(|| {
                StepError::Contact(format!(
                    "no consistent contact mode for the feet ({} and {}): Painlevé's paradox of \
                     rigid contact with friction",
                    s.modes[0].name(),
                    s.modes[1].name()
                ))
            })?;
        for k in 0..2 {
            if modes[k] == FootMode::Stick && s.modes[k] == FootMode::Stick {
                fresh.anchor[k] = s.anchor[k];
            }
            if modes[k] == FootMode::Free {
                // A free foot touches down below where it is (or the ground) by a margin, so
                // one that just left the ground does not touch it again at once.
                fresh.anchor[k] = (s.robot.p[1] + pts[k].r[1]).min(0.0) - TOUCH_DEPTH;
            }
        }
        fresh.modes = modes;
        Ok(fresh)
    }
}

/// What a rigid impact does: the state just after it, the feet's modes in the impulse's
/// solution (a foot that separates is free) and the impulses (world, N·s).
pub type RigidImpact<const N: usize> = (FloatingState<N>, [FootMode; 2], [Vector2<f64>; 2]);

/// The plastic impact with Coulomb friction of the `eligible` feet of the floating state `s`
/// (see the module). Leaves the kinematics of `s.q` in `data`.
pub fn rigid_impact<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    c: &RigidContact,
    s: &FloatingState<N>,
    eligible: [bool; 2],
) -> Result<RigidImpact<N>, StepError> {
    forward_kinematics(model, data, &s.q);
    let forces = FloatingForces {
        tau: VecN::<N>::zeros(),
        points: &[],
    };
    let (_, inertia) = floating_forward_dynamics_factored(model, data, s, &forces)?;
    let pts = feet(model, data);
    let j: [SMatrix<f64, 2, N>; 2] = std::array::from_fn(|k| {
        point_jacobian(model, data, pts[k].body, &(pts[k].r + data.origin[0]))
    });
    let x: [SMatrix<f64, N, 2>; 2] = std::array::from_fn(|k| inertia.mobility(&j[k]));
    let problem = ContactProblem {
        feet: std::array::from_fn(|k| {
            let v = s.pd + j[k] * s.qd;
            ContactFoot {
                v,
                bias: v,
                target: Vector2::zeros(),
            }
        }),
        lambda: std::array::from_fn(|k| {
            std::array::from_fn(|l| inertia.point_inverse_inertia_with(&j[k], &x[l]))
        }),
    };
    let m = model.total_mass;
    let (modes, impulses) = problem
        .select(
            (c.mu, Level::Impulse),
            eligible,
            [None; 2],
            (1e-9 * m, 1e-9),
        )
        .ok_or_else(|| {
            StepError::Contact(
                "no consistent impulse at the touch-down (rigid impact with friction)".into(),
            )
        })?;
    let mut next = *s;
    for k in 0..2 {
        let d = inertia.response(&j[k], &impulses[k]);
        next.pd += d.pdd;
        next.qd += d.qdd;
    }
    Ok((next, modes, impulses))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::AnyModel;
    use crate::plant::{Ground, GroundContact, Method};

    /// The last step's end evaluation reused under other torques and pushes is the fresh
    /// evaluation there: the same rates, forces and guards to rounding.
    #[test]
    fn a_reused_evaluation_is_the_fresh_one() {
        let AnyModel::N5(m) = AnyModel::load("rabbit").unwrap() else {
            panic!("RABBIT has five coordinates")
        };
        let c = RigidContact { mu: 0.7 };
        let ground = Ground {
            contact: GroundContact::Rigid(c),
            dt: 1e-3,
            control_period: 1e-3,
            method: Method::Rk4,
        };
        let plant = Plant {
            model: &m,
            ground: &ground,
            invweight: [1.0; 2],
        };
        let mut data = Data::new(&m);
        let q = VecN::<5>::new(0.03, -0.41, 0.52, 0.04, 0.17);
        let qd = VecN::<5>::new(0.8, -0.5, 0.3, 0.6, -0.4);
        let mut s = State::new(FloatingState {
            p: Vector2::zeros(),
            pd: Vector2::zeros(),
            q,
            qd,
        });
        s.modes = [FootMode::Stick, FootMode::Free];
        s.anchor = [0.0, -TOUCH_DEPTH];
        let (tau0, tau1) = (
            m.actuation(&[3.0, -2.0, 1.0, 4.0]),
            m.actuation(&[-5.0, 6.0, 2.0, -1.0]),
        );
        let (hip, torso) = (m.hip, m.torso.unwrap_or(m.hip));
        let p0 = [
            (hip, Vector2::new(-4.0, 0.0)),
            (torso, Vector2::new(1.0, 2.0)),
        ];
        let p1 = [
            (hip, Vector2::new(-9.0, 1.0)),
            (torso, Vector2::new(0.5, -3.0)),
        ];
        let old = plant.rigid_eval(&c, &mut data, &s, &tau0, &p0).unwrap();
        let reused = plant
            .rigid_reuse(&c, &data, &s, &old, (&tau1, &p1))
            .unwrap()
            .unwrap();
        let fresh = plant.rigid_eval(&c, &mut data, &s, &tau1, &p1).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9 * (1.0 + b.abs());
        for (a, b) in reused.rates.qd.iter().zip(fresh.rates.qd.iter()) {
            assert!(close(*a, *b), "{a} vs {b}");
        }
        for k in 0..2 {
            assert!(close(reused.rates.pd[k], fresh.rates.pd[k]));
            assert!(close(reused.forces[0][k], fresh.forces[0][k]));
            assert!(close(reused.guards[k], fresh.guards[k]));
        }
        // A push at another frame: not reused.
        let p2 = [
            (m.swing_foot, Vector2::new(1.0, 0.0)),
            (torso, Vector2::zeros()),
        ];
        assert!(plant
            .rigid_reuse(&c, &data, &s, &old, (&tau1, &p2))
            .is_none());
    }
}
