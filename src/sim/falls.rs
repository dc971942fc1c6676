//! Falls: what ends a walk, in words and as data ([`Fall`]), and the rules that detect them.
//!
//! Every rule that is the sign change of a smooth function of the state — the phase rate
//! θ̇ = 0, the friction ratio reaching μ, the normal force reaching 0, the hip's height, the
//! torso's tilt, a frame reaching the ground — is located on the integrator's dense output as
//! impacts are: the step in which a rule first holds is searched for the instant its margin
//! crosses zero (bracketing, to 1e-12 s), and the fall and the state reported are those of that
//! instant. The step timeout is a time and is located exactly.

use super::closed_loop::{unpack, LoopRhs};
use super::config::SimSettings;
pub use super::fall::Fall;
use super::ode::DenseStep;
use crate::model::*;
use nalgebra::Vector2;

/// A fall rule that is the sign change of a smooth function of the state, in the order they
/// are checked (the first of several that hold at the same instant names the fall).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rule {
    HipTooLow,
    BelowGround(usize),
    TorsoTilt,
    LiftOff,
    Slipped,
    StoppedWalking,
}

/// How deep below the ground a frame may go before it counts, m.
const GROUND_TOLERANCE: f64 = 1e-6;

/// What the rules read at one state: the closed loop, the stance ground reaction, and (in the
/// workspace) the plant's kinematics of q.
struct View {
    grf: Vector2<f64>,
    theta_dot: f64,
}

/// The fall rules of a run.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FallRules {
    /// The hip's lowest allowed height, m.
    pub hip_min: f64,
    pub torso_limit: f64,
    pub timeout_factor: f64,
    pub step_time: f64,
}

impl FallRules {
    /// The rules of `settings` for `plant`, whose gait takes `step_time` per step.
    pub fn new<const N: usize>(settings: &SimSettings, plant: &Model<N>, step_time: f64) -> Self {
        let stand = hip_position(plant, &mut Data::new(plant), &VecN::zeros())[1];
        FallRules {
            hip_min: settings.hip_min_fraction * stand,
            torso_limit: settings.torso_limit,
            timeout_factor: settings.step_timeout_factor,
            step_time,
        }
    }

    /// The state at `t` (closed loop `pre` if already evaluated there): `Err` if the loop
    /// cannot be evaluated. Leaves the plant's kinematics of q in `sys.data`.
    fn view<const N: usize>(
        &self,
        sys: &mut LoopRhs<N>,
        pre: Option<VecN<N>>,
        t: f64,
        x: &[f64],
    ) -> Result<View, Fall> {
        let (q, qd, err) = unpack::<N>(x);
        let qdd = match pre {
            Some(qdd) => qdd,
            None => {
                sys.at(t, &q, &qd, &err)
                    .map_err(|error| Fall::Controller { when: "", error })?
                    .qdd
            }
        };
        let force = sys.lp.dist.total_force(t);
        let plant = sys.lp.plant();
        // (`stance_force` leaves the kinematics of q in `data`.)
        let grf = stance_force(plant, &mut sys.data, &q, &qd, &qdd) - force;
        Ok(View {
            grf,
            theta_dot: sys.lp.gait.theta(&qd),
        })
    }

    /// A rule's margin at a state: positive while the rule does not hold.
    fn margin<const N: usize>(&self, rule: Rule, sys: &LoopRhs<N>, v: &View) -> f64 {
        let plant = sys.lp.plant();
        let data = &sys.data;
        match rule {
            Rule::HipTooLow => frame_position(plant, data, plant.hip)[1] - self.hip_min,
            Rule::BelowGround(i) => frame_position(plant, data, i)[1] + GROUND_TOLERANCE,
            Rule::TorsoTilt => match plant.torso {
                Some(ti) => self.torso_limit - torso_tilt(plant, data, ti).abs(),
                None => f64::INFINITY,
            },
            Rule::LiftOff => v.grf[1],
            Rule::Slipped => plant.mu * v.grf[1] - v.grf[0].abs(),
            Rule::StoppedWalking => v.theta_dot,
        }
    }

    /// The rules that hold at a state, in order.
    fn holding<const N: usize>(&self, sys: &LoopRhs<N>, v: &View) -> Vec<Rule> {
        let plant = sys.lp.plant();
        let mut out = Vec::new();
        let mut push = |r: Rule, holds: bool| {
            if holds {
                out.push(r)
            }
        };
        push(Rule::HipTooLow, self.margin(Rule::HipTooLow, sys, v) < 0.0);
        for i in 0..plant.frames.len() {
            let foot = i == plant.swing_foot
                || (plant.frames[i].body == 0 && plant.frames[i].offset.norm() == 0.0);
            if !foot {
                push(
                    Rule::BelowGround(i),
                    self.margin(Rule::BelowGround(i), sys, v) < 0.0,
                );
            }
        }
        push(Rule::TorsoTilt, self.margin(Rule::TorsoTilt, sys, v) < 0.0);
        push(Rule::LiftOff, v.grf[1] <= 0.0);
        push(Rule::Slipped, self.margin(Rule::Slipped, sys, v) < 0.0);
        push(Rule::StoppedWalking, v.theta_dot <= 0.0);
        out
    }

    /// The fall a rule names, with the values at the state.
    fn fall<const N: usize>(&self, rule: Rule, sys: &LoopRhs<N>, v: &View) -> Fall {
        let plant = sys.lp.plant();
        let data = &sys.data;
        match rule {
            Rule::HipTooLow => Fall::HipTooLow {
                height: frame_position(plant, data, plant.hip)[1],
                limit: self.hip_min,
            },
            Rule::BelowGround(i) => Fall::BelowGround {
                frame: plant.frames[i].name.clone(),
                depth: -frame_position(plant, data, i)[1],
            },
            Rule::TorsoTilt => Fall::TorsoTilt {
                tilt: plant.torso.map_or(0.0, |ti| torso_tilt(plant, data, ti)),
                limit: self.torso_limit,
            },
            Rule::LiftOff => Fall::LiftOff {
                normal_force: v.grf[1],
            },
            Rule::Slipped => friction_fall(v.grf, plant.mu),
            Rule::StoppedWalking => Fall::StoppedWalking {
                theta_dot: v.theta_dot,
            },
        }
    }

    /// Check an accepted step `[t0, t1]` of step `step` (1-based), begun at `step_start`.
    /// `Some((t, fall, x))`: the robot fell at `t` in state `x`, located on the dense output.
    pub fn check<const N: usize>(
        &self,
        sys: &mut LoopRhs<N>,
        s: &DenseStep,
        buf: &mut [f64],
        step: usize,
        step_start: f64,
    ) -> Option<(f64, Fall, Vec<f64>)> {
        s.eval(s.t1, buf);
        let (q, qd, err) = unpack::<N>(buf);
        // The integrator's evaluation at exactly this state, when it made one.
        let pre = match sys.last {
            Some((tc, st, e, _)) if tc == s.t1 && st == [q, qd, err] => Some(e),
            _ => None,
        };
        let v = match self.view(sys, pre, s.t1, buf) {
            Ok(v) => v,
            Err(f) => return Some((s.t1, f, buf.to_vec())),
        };
        let holding = self.holding(sys, &v);
        let allowed = self.timeout_factor * self.step_time;
        let timed_out = s.t1 - step_start > allowed;
        if holding.is_empty() && !timed_out {
            return None;
        }
        // The earliest crossing among the rules that hold at the step's end.
        let mut first: Option<(f64, Option<Rule>)> = None;
        for &rule in &holding {
            let te = self.crossing(sys, s, buf, rule);
            if first.is_none_or(|(tf, _)| te < tf) {
                first = Some((te, Some(rule)));
            }
        }
        if timed_out {
            let te = (step_start + allowed).max(s.t0);
            if first.is_none_or(|(tf, _)| te < tf) {
                first = Some((te, None));
            }
        }
        let (te, rule) = first?;
        s.eval(te, buf);
        let fall = match self.view(sys, None, te, buf) {
            Err(f) => f,
            Ok(v) => match rule {
                Some(r) => self.fall(r, sys, &v),
                None => Fall::Timeout {
                    step,
                    lasted: te - step_start,
                    factor: self.timeout_factor,
                    step_time: self.step_time,
                },
            },
        };
        Some((te, fall, buf.to_vec()))
    }

    /// The instant in `[t0, t1]` where `rule`'s margin crosses zero (it holds at `t1`): the
    /// end of a bracket narrowed to 1e-12 s by the Illinois method, at which the rule holds.
    fn crossing<const N: usize>(
        &self,
        sys: &mut LoopRhs<N>,
        s: &DenseStep,
        buf: &mut [f64],
        rule: Rule,
    ) -> f64 {
        let g = |t: f64, sys: &mut LoopRhs<N>, buf: &mut [f64]| -> f64 {
            s.eval(t, buf);
            match self.view(sys, None, t, buf) {
                Ok(v) => self.margin(rule, sys, &v),
                // Where the loop cannot be evaluated the robot has fallen.
                Err(_) => -1.0,
            }
        };
        let (mut a, mut b) = (s.t0, s.t1);
        let mut ga = g(a, sys, buf);
        if ga <= 0.0 {
            return a;
        }
        let mut gb = g(b, sys, buf);
        if gb > 0.0 {
            // (Held at the end by a strict inequality the margin reads as zero.)
            return b;
        }
        let mut side = 0;
        for _ in 0..200 {
            if b - a <= 1e-12 {
                break;
            }
            let mut c = b - gb * (b - a) / (gb - ga);
            if !(c > a && c < b) {
                c = 0.5 * (a + b);
            }
            let gc = g(c, sys, buf);
            if gc > 0.0 {
                a = c;
                ga = gc;
                if side == -1 {
                    gb *= 0.5;
                }
                side = -1;
            } else {
                b = c;
                gb = gc;
                if side == 1 {
                    ga *= 0.5;
                }
                side = 1;
            }
        }
        b
    }
}

/// The fall the friction rule names at a ground reaction `[F_t, F_n]`: a slip while the ground
/// pushes (`F_n > 0`), else a lift-off — right after an impact the normal force can start
/// negative, where a friction ratio means nothing (issue 31: it was reported as a slip with a
/// negative ratio).
fn friction_fall(grf: nalgebra::Vector2<f64>, mu: f64) -> Fall {
    if grf[1] > 0.0 {
        Fall::Slipped {
            ratio: grf[0].abs() / grf[1],
            mu,
        }
    } else {
        Fall::LiftOff {
            normal_force: grf[1],
        }
    }
}

/// The torso's tilt from vertical, wrapped to (−π, π] (its frame's z axis points along the
/// torso, upright at q = 0).
pub(crate) fn torso_tilt<const N: usize>(model: &Model<N>, data: &Data<N>, torso: usize) -> f64 {
    let a = frame_angle(model, data, torso);
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pulling_ground_is_a_lift_off_not_a_slip() {
        let f = friction_fall(nalgebra::Vector2::new(30.0, -14.09), 0.7);
        assert_eq!(
            f,
            Fall::LiftOff {
                normal_force: -14.09
            }
        );
        assert_eq!(
            f.to_string(),
            "the stance foot lifted off (normal force -14.09 N)"
        );
        let f = friction_fall(nalgebra::Vector2::new(-30.0, 40.0), 0.7);
        assert_eq!(
            f,
            Fall::Slipped {
                ratio: 0.75,
                mu: 0.7
            }
        );
        assert!(friction_fall(nalgebra::Vector2::new(1.0, 0.0), 0.7).kind() == "lift_off");
    }
}
