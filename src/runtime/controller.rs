//! The HZD controller and the NDOB as a component: called every control period with the
//! measured state, it returns the motor torques.

use super::{Leg, LegSwap, RuntimeError};
use crate::control::{unsaturated_into, ControlTerms, Controller};
use crate::disturbance::Disturbance;
use crate::gait::Gait;
use crate::model::{swing_foot, Data, Model, VecN};
use crate::observer::discrete::SampleTerms;
use crate::observer::{
    divergence_bound, DiscreteObserver, Discretization, ImpactContext, Ndob, SampledObserver,
};
use serde::{Deserialize, Serialize};

/// When the stance leg changes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SwitchRule {
    /// Only when the caller says so ([`Measurement::touchdown`]: a contact sensor, or a
    /// simulator's contact force).
    Signal,
    /// Also when the swing foot, ahead of the stance foot, comes within `height` m of the
    /// stance foot's level (negative: below it, as a compliant foot sinks in) once the gait's
    /// phase has passed `min_phase` (so that a scuff at lift-off is not a touch-down).
    FootHeight {
        /// Height of the swing foot above the stance foot's level that counts as contact, m.
        height: f64,
        /// Gait phase `s` before which no touch-down is detected.
        min_phase: f64,
    },
}

/// What the observer does at a stance switch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ImpactHandling {
    /// The jump map at the switch sample (the paper's (29) keeps `d̂⁺ = d̂⁻`;
    /// [`JumpMap::Continuous`](crate::observer::JumpMap::Continuous) runs the observer
    /// straight through the impact), then the observer runs on.
    Jump,
    /// The jump map at the switch, then `d̂` frozen (the control keeps using it) until the
    /// contact has settled (see [`HoldRule`]); the observer then restarts from the frozen
    /// estimate with the period after the hold.
    Hold(HoldRule),
}

/// When a hold ends: at the first sample, after the switch, at which the new stance foot's
/// speed is below `foot_speed` (the caller gives foot speeds) and, if the caller gives
/// contact forces, the old stance foot's normal force is below `unload_force` — and at the
/// latest `max_time` s after the switch (the only condition without foot speeds: the old
/// foot's unloading alone does not show that the new contact has settled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldRule {
    /// The longest hold, s.
    pub max_time: f64,
    /// The new stance foot counts as settled below this speed, m/s.
    pub foot_speed: f64,
    /// The old stance foot counts as unloaded below this normal force, N.
    pub unload_force: f64,
}

impl Default for HoldRule {
    fn default() -> Self {
        HoldRule {
            max_time: 0.03,
            foot_speed: 0.05,
            unload_force: 1.0,
        }
    }
}

/// The observer's settings in the component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverSettings {
    /// ε, ν2 and the jump map (eqs. 16–17, 29).
    pub ndob: Ndob,
    /// How the observer is discretised over the control period.
    pub discretization: Discretization,
    /// What it does at a stance switch.
    pub impact: ImpactHandling,
}

/// The coordinates the caller measures `q`, `q̇` (and gives torques and forces) in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Labelling {
    /// The fixed labelling: the model's coordinates with the first leg in stance, whichever
    /// leg is in stance now (a floating-base simulator's or a robot's joints). The component
    /// relabels inside.
    #[default]
    Fixed,
    /// The model's coordinates for the leg in stance: the caller relabels at every switch
    /// (`q⁺ = R q⁻ + c`), as a simulator of the pinned model does (hzd-ndob's own controller
    /// clock). Switches then come only from the caller's signal ([`SwitchRule::Signal`]).
    Stance,
}

/// Everything the component is built from besides the model and the gait.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSettings {
    /// The HZD controller (ε_c, saturation).
    pub controller: Controller,
    /// The NDOB, or `None` for the nominal controller.
    pub observer: Option<ObserverSettings>,
    /// When the stance leg changes.
    pub switch: SwitchRule,
    /// The leg in stance at the first call.
    pub initial_stance: Leg,
    /// The caller's coordinates.
    pub labelling: Labelling,
    /// Compensate the true disturbance the caller gives with each measurement
    /// ([`Measurement::disturbance`]) in place of an estimate: the ideal compensation, for a
    /// simulator that knows `d` (with `observer: None`).
    pub ideal: bool,
}

impl ControllerSettings {
    /// The nominal controller with output time constant `eps_c` s; touch-down by the caller's
    /// signal, the first leg in stance.
    pub fn nominal(eps_c: f64) -> Result<Self, RuntimeError> {
        Ok(ControllerSettings {
            controller: Controller::from_time_constant(eps_c)?,
            observer: None,
            switch: SwitchRule::Signal,
            initial_stance: Leg::First,
            labelling: Labelling::Fixed,
            ideal: false,
        })
    }

    /// The controller with the hybrid NDOB (ε = `eps`, `nu2` as
    /// [`nu2_over_gait`](crate::observer::nu2_over_gait) gives it), the paper's jump map at
    /// the switch and the exact discretisation.
    pub fn ndob(eps_c: f64, eps: f64, nu2: f64) -> Result<Self, RuntimeError> {
        Ok(ControllerSettings {
            observer: Some(ObserverSettings {
                ndob: Ndob::new(eps, nu2, crate::observer::JumpMap::Paper)?,
                discretization: Discretization::Exact,
                impact: ImpactHandling::Jump,
            }),
            ..ControllerSettings::nominal(eps_c)?
        })
    }
}

/// What the caller measures at one control sample. `q`, `q̇` (and the torques and forces) are
/// in the caller's labelling: by default the fixed labelling (the model's coordinates with the
/// first leg in stance, whichever leg is in stance now; from a floating base:
/// [`super::pinned_from_floating`]), see [`Labelling`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement<const N: usize> {
    /// Time, s (increasing from call to call).
    pub t: f64,
    /// Joint positions, fixed labelling.
    pub q: VecN<N>,
    /// Joint velocities, fixed labelling.
    pub qd: VecN<N>,
    /// The swing foot has touched down at this sample (the caller's contact signal).
    pub touchdown: bool,
    /// The first and the second leg's foot speed, m/s, if known (for [`HoldRule`]).
    pub foot_speed: Option<[f64; 2]>,
    /// The first and the second leg's normal contact force, N, if known (for [`HoldRule`]).
    pub normal_force: Option<[f64; 2]>,
    /// The motor torques applied over the period that ends at this sample, if they are not
    /// the ones the last call returned (a known actuation delay): the observer's `B u`.
    pub applied: Option<VecN<N>>,
    /// The true generalised disturbance `d` at this sample (for [`ControllerSettings::ideal`]).
    pub disturbance: Option<VecN<N>>,
}

impl<const N: usize> Measurement<N> {
    /// A measurement of `(q, q̇)` at `t` with no contact information.
    pub fn new(t: f64, q: VecN<N>, qd: VecN<N>) -> Self {
        Measurement {
            t,
            q,
            qd,
            touchdown: false,
            foot_speed: None,
            normal_force: None,
            applied: None,
            disturbance: None,
        }
    }
}

/// What one call returns besides the torques.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status<const N: usize> {
    /// The leg in stance after this sample.
    pub stance: Leg,
    /// The stance leg changed at this sample.
    pub switched: bool,
    /// The observer's estimate is held (frozen) at this sample.
    pub holding: bool,
    /// The gait's phase variable θ and phase s at this sample.
    pub theta: f64,
    /// `s = (θ − θ⁺)/(θ⁻ − θ⁺)`.
    pub s: f64,
    /// The output `y = H0 q − h_d(θ)` (the first N−1 entries).
    pub y: VecN<N>,
    /// The estimate d̂ the control used, in the model's coordinates for the stance leg.
    pub dhat: VecN<N>,
}

/// The HZD controller `u = u_n − Π_d d̂` with the discrete NDOB, for an external loop: it owns
/// the model, the gait, the stance leg and the observer's state, and allocates nothing per
/// call. Feed it every control period with [`HzdController::step`].
#[derive(Debug, Clone)]
pub struct HzdController<const N: usize> {
    model: Model<N>,
    gait: Gait<N>,
    settings: ControllerSettings,
    swap: LegSwap<N>,
    data: Data<N>,
    terms: ControlTerms<N>,
    observer: Option<Box<dyn SampledObserver<N>>>,
    /// The observer as it starts (for [`HzdController::reset`]).
    observer_start: Option<Box<dyn SampledObserver<N>>>,
    /// What the observer does at a switch.
    impact: ImpactHandling,
    /// ‖d̂‖ beyond which the estimate has diverged ([`divergence_bound`]).
    bound: f64,
    /// Per motor, the size beyond which a computed torque is refused
    /// ([`HzdController::with_torque_bound`]; none by default).
    torque_bound: Option<(VecN<N>, f64)>,
    stance: Leg,
    /// The last sample: time, measured (q, q̇) in the model's coordinates for its stance leg.
    last: Option<(f64, VecN<N>, VecN<N>)>,
    /// The torque commanded at the last sample (model coordinates of the current stance).
    commanded: VecN<N>,
    /// The switch time while the estimate is held.
    hold_since: Option<f64>,
    status: Status<N>,
}

impl<const N: usize> HzdController<N> {
    /// The component for `model` and `gait` (which must be the model's: the caller checks
    /// the gait file's model name).
    pub fn new(
        model: &Model<N>,
        gait: &Gait<N>,
        settings: ControllerSettings,
    ) -> Result<Self, RuntimeError> {
        let swap = LegSwap::new(model).ok_or(RuntimeError::LegSwap)?;
        if let SwitchRule::FootHeight { height, min_phase } = settings.switch {
            if !(height.is_finite() && height.abs() < 1.0) {
                return Err(RuntimeError::Setting(format!(
                    "switch height {height} m must be finite and under 1 m in size"
                )));
            }
            if !(0.0..1.0).contains(&min_phase) {
                return Err(RuntimeError::Setting(format!(
                    "switch min_phase {min_phase} must be in [0, 1)"
                )));
            }
        }
        if settings.labelling == Labelling::Stance && settings.switch != SwitchRule::Signal {
            return Err(RuntimeError::Setting(
                "labelling = stance needs switch = signal: the caller relabels at each switch, so it decides when they happen".into(),
            ));
        }
        if settings.ideal && settings.observer.is_some() {
            return Err(RuntimeError::Setting(
                "the ideal compensation uses the true disturbance, not an observer: give one of them".into(),
            ));
        }
        if let Some(ObserverSettings {
            impact: ImpactHandling::Hold(h),
            ..
        }) = settings.observer
        {
            check_hold(&h)?;
        }
        let observer = settings.observer.map(|o| {
            let d = DiscreteObserver::new(o.ndob, o.discretization, model, &[]);
            Box::new(d) as Box<dyn SampledObserver<N>>
        });
        let impact = settings.observer.map_or(ImpactHandling::Jump, |o| o.impact);
        let zero = VecN::<N>::zeros();
        Ok(HzdController {
            model: model.clone(),
            gait: gait.clone(),
            stance: settings.initial_stance,
            settings,
            swap,
            data: Data::new(model),
            terms: ControlTerms::zeroed(),
            observer_start: observer.clone(),
            observer,
            impact,
            bound: divergence_bound(model),
            torque_bound: None,
            last: None,
            commanded: zero,
            hold_since: None,
            status: Status {
                stance: Leg::First,
                switched: false,
                holding: false,
                theta: 0.0,
                s: 0.0,
                y: zero,
                dhat: zero,
            },
        })
    }

    /// The component with the force-re-estimating jump map
    /// ([`JumpMap::ForceReestimate`](crate::observer::JumpMap::ForceReestimate)) believing the
    /// force acts where the first force of `disturbances` does (without it that map keeps `d̂`).
    pub fn with_disturbances(mut self, disturbances: &[Disturbance<N>]) -> Self {
        if let Some(s) = self.settings.observer {
            let o = DiscreteObserver::new(s.ndob, s.discretization, &self.model, disturbances);
            self.observer_start = Some(Box::new(o));
            self.observer = self.observer_start.clone();
        }
        self
    }

    /// The component with `observer` in place of the settings' NDOB (any
    /// [`SampledObserver`], e.g. from an [`ObserverFamily`](crate::observer::ObserverFamily)),
    /// doing `impact` at a switch. Refused for the ideal compensation, which has no observer.
    pub fn with_observer(
        mut self,
        observer: Box<dyn SampledObserver<N>>,
        impact: ImpactHandling,
    ) -> Result<Self, RuntimeError> {
        if self.settings.ideal {
            return Err(RuntimeError::Setting(
                "the ideal compensation uses the true disturbance, not an observer: give one of them".into(),
            ));
        }
        if let ImpactHandling::Hold(h) = impact {
            check_hold(&h)?;
        }
        self.observer_start = Some(observer.clone());
        self.observer = Some(observer);
        self.impact = impact;
        Ok(self)
    }

    /// Does the component run an observer?
    pub fn has_observer(&self) -> bool {
        self.observer.is_some()
    }

    /// The settings it was built with.
    pub fn settings(&self) -> &ControllerSettings {
        &self.settings
    }

    /// The model's leg swap, as the component relabels with it.
    pub fn leg_swap(&self) -> &LegSwap<N> {
        &self.swap
    }

    /// ‖d̂‖ beyond which the component refuses an estimate
    /// ([`divergence_bound`](crate::observer::divergence_bound) of its model), N·m.
    pub fn divergence_bound(&self) -> f64 {
        self.bound
    }

    /// The model the component computes with.
    pub fn model(&self) -> &Model<N> {
        &self.model
    }

    /// The leg in stance.
    pub fn stance(&self) -> Leg {
        self.stance
    }

    /// What the last call did.
    pub fn status(&self) -> &Status<N> {
        &self.status
    }

    /// Forget the past: the next call starts afresh (d̂ = 0) with `stance` in stance.
    pub fn reset(&mut self, stance: Leg) {
        self.stance = stance;
        self.last = None;
        self.hold_since = None;
        self.commanded = VecN::<N>::zeros();
        self.observer.clone_from(&self.observer_start);
    }

    /// Refuse a step whose computed torque (before any saturation) exceeds `factor` × the
    /// model's limit at some motor (a motor with no limit: `factor` × the robot's weight × its
    /// standing hip height, [`divergence_bound`] / 100 × `factor`): such a torque says the state
    /// is far outside what the gait's controller was made for (or the measurement is wrong),
    /// and is an error ([`RuntimeError::TorqueBeyondBound`]) rather than a command.
    pub fn with_torque_bound(mut self, factor: f64) -> Self {
        let scale = divergence_bound(&self.model) / 100.0;
        let bound = VecN::<N>::from_fn(|i, _| match i {
            i if i + 1 < N && self.model.torque_limit[i].is_finite() => {
                factor * self.model.torque_limit[i]
            }
            _ => factor * scale,
        });
        self.torque_bound = Some((bound, factor));
        self
    }

    /// One control sample: the motor torques (first N−1 entries, the caller's labelling's
    /// motor order: joint `i + 1`'s motor is entry `i`) to apply until the next call. A state
    /// that is not finite, time that does not increase, or a touch-down of a swing foot behind
    /// the stance foot is refused (the component's state is then unchanged).
    pub fn step(&mut self, m: &Measurement<N>) -> Result<VecN<N>, RuntimeError> {
        self.check(m)?;
        let fixed = self.settings.labelling == Labelling::Fixed;
        let switched = if fixed {
            self.switch_detected(m)?
        } else {
            m.touchdown
        };
        let stance = if switched {
            self.stance.other()
        } else {
            self.stance
        };
        let (q, qd) = match fixed {
            true => self.swap.to_stance(stance, &m.q, &m.qd),
            false => (m.q, m.qd),
        };
        unsaturated_into(
            &self.settings.controller,
            &self.model,
            &mut self.data,
            &self.gait,
            &q,
            &qd,
            &mut self.terms,
        )?;
        let mut hold_since = self.hold_since;
        let dhat = self.estimate(m, switched, stance, &q, &qd, &mut hold_since)?;
        if let Some(d) = &dhat {
            let norm = d.norm();
            if !(norm.is_finite() && norm <= self.bound) {
                // Refused: the observer as it was.
                if let Some(o) = self.observer.as_mut() {
                    o.revert();
                }
                return Err(RuntimeError::ObserverDiverged {
                    norm,
                    bound: self.bound,
                });
            }
        }
        // The control law (25), checked against the sanity bound before any clamping (in the
        // caller's labelling, whose joints are the model's).
        let mut u = self.terms.unclamped(dhat.as_ref());
        if let Some((bound, factor)) = &self.torque_bound {
            let raw = match fixed {
                true => self.swap.torque_from_stance(stance, &u),
                false => u,
            };
            if let Some(index) = (0..N - 1).find(|&j| raw[j].abs() > bound[j]) {
                if let Some(o) = self.observer.as_mut() {
                    o.revert();
                }
                return Err(RuntimeError::TorqueBeyondBound {
                    joint: self.model.joint_names[index + 1].clone(),
                    index,
                    value: raw[index],
                    bound: bound[index],
                    factor: *factor,
                });
            }
        }
        self.settings.controller.clamp(&self.model, &mut u);
        let out = match fixed {
            true => self.swap.torque_from_stance(stance, &u),
            false => u,
        };
        if let Some(index) = out.iter().position(|x| !x.is_finite()) {
            // Refused: the observer as it was.
            if let Some(o) = self.observer.as_mut() {
                o.revert();
            }
            return Err(RuntimeError::TorqueNotFinite {
                index,
                value: out[index],
            });
        }
        self.stance = stance;
        self.hold_since = hold_since;
        self.commanded = u;
        self.last = Some((m.t, q, qd));
        self.status = Status {
            stance,
            switched,
            holding: hold_since.is_some(),
            theta: self.terms.outputs.theta,
            s: self.terms.outputs.s,
            y: self.terms.outputs.y,
            dhat: dhat.unwrap_or_else(VecN::<N>::zeros),
        };
        Ok(out)
    }

    /// The measurement's numbers are finite and its time follows the last call's.
    fn check(&self, m: &Measurement<N>) -> Result<(), RuntimeError> {
        let all: [(&'static str, Option<&[f64]>); 6] = [
            ("q", Some(m.q.as_slice())),
            ("qd", Some(m.qd.as_slice())),
            ("applied", m.applied.as_ref().map(|v| v.as_slice())),
            ("disturbance", m.disturbance.as_ref().map(|v| v.as_slice())),
            ("foot_speed", m.foot_speed.as_ref().map(|v| v.as_slice())),
            (
                "normal_force",
                m.normal_force.as_ref().map(|v| v.as_slice()),
            ),
        ];
        for (what, v) in all {
            if let Some((index, &value)) =
                v.and_then(|v| v.iter().enumerate().find(|(_, x)| !x.is_finite()))
            {
                return Err(RuntimeError::NotFinite { what, index, value });
            }
        }
        if !m.t.is_finite() {
            return Err(RuntimeError::NotFinite {
                what: "t",
                index: 0,
                value: m.t,
            });
        }
        if let Some((t0, _, _)) = self.last {
            if m.t <= t0 {
                return Err(RuntimeError::TimeNotIncreasing {
                    previous: t0,
                    now: m.t,
                });
            }
        }
        Ok(())
    }

    /// Does the stance leg change at this sample (fixed labelling: by the caller's signal or
    /// the swing foot's height)? A switch with the swing foot behind the stance foot is refused.
    fn switch_detected(&mut self, m: &Measurement<N>) -> Result<bool, RuntimeError> {
        let (q_old, _) = self.swap.to_stance(self.stance, &m.q, &m.qd);
        // (The swing foot's kinematics only when a switch is signalled or may be detected.)
        let needs_foot = m.touchdown || !matches!(self.settings.switch, SwitchRule::Signal);
        let foot = if needs_foot {
            swing_foot(&self.model, &mut self.data, &q_old)
        } else {
            nalgebra::Vector2::zeros()
        };
        let detected = match self.settings.switch {
            SwitchRule::Signal => false,
            SwitchRule::FootHeight { height, min_phase } => {
                let s = self.gait.phase(self.gait.theta(&q_old));
                foot[1] <= height && foot[0] > 0.0 && s >= min_phase
            }
        };
        let switched = m.touchdown || detected;
        if switched && foot[0] <= 0.0 {
            return Err(RuntimeError::SwitchBehind {
                ahead: foot[0],
                stance: self.stance,
            });
        }
        Ok(switched)
    }

    /// The estimate the control law compensates at this sample (`None`: the nominal
    /// controller), with `self.terms` at the measured `(q, q̇)` in the coordinates of `stance`:
    /// the observer's update, its jump map at a switch, or its hold; or the true disturbance.
    /// The observer has made its update (which [`SampledObserver::revert`] undoes if the
    /// caller refuses the estimate); on an error it is as it was.
    fn estimate(
        &mut self,
        m: &Measurement<N>,
        switched: bool,
        stance: Leg,
        q: &VecN<N>,
        qd: &VecN<N>,
        hold_since: &mut Option<f64>,
    ) -> Result<Option<VecN<N>>, RuntimeError> {
        let fixed = self.settings.labelling == Labelling::Fixed;
        if self.settings.ideal {
            let d = m.disturbance.ok_or(RuntimeError::NoDisturbance)?;
            let d = match fixed {
                true => self.swap.force_to_stance(stance, &d),
                false => d,
            };
            return Ok(Some(d));
        }
        let Some(o) = self.observer.as_mut() else {
            return Ok(None);
        };
        let now = SampleTerms {
            q: *q,
            qd: *qd,
            m: self.terms.m,
            h: self.terms.h,
            m_inv: self.terms.m_inv,
        };
        let dhat = match (switched, self.last) {
            (true, Some((_, q_minus, qd_minus))) => {
                let mut ctx = ImpactContext {
                    t: m.t,
                    model: &self.model,
                    data: &mut self.data,
                    q_minus,
                    qd_minus,
                    q_plus: *q,
                    qd_plus: *qd,
                    dhat_minus: o.estimate(),
                };
                let d = o.on_impact(&mut ctx, &now)?;
                if let ImpactHandling::Hold(_) = self.impact {
                    *hold_since = Some(m.t);
                }
                d
            }
            _ => match (self.impact, *hold_since) {
                (ImpactHandling::Hold(rule), Some(t0)) if !settled(&rule, m, stance, t0) => {
                    o.hold(&now);
                    o.estimate()
                }
                _ => {
                    *hold_since = None;
                    let h = self.last.map_or(0.0, |(t0, _, _)| m.t - t0);
                    // What was applied over the period (in the coordinates of the stance then).
                    let applied = match (m.applied, fixed) {
                        (Some(a), true) => self.swap.torque_to_stance(self.stance, &a),
                        (Some(a), false) => a,
                        (None, _) => self.commanded,
                    };
                    o.update(h, &now, &ControlTerms::<N>::actuate(&applied))?
                }
            },
        };
        Ok(Some(dhat))
    }
}

/// A hold rule's numbers are finite and not negative.
fn check_hold(h: &HoldRule) -> Result<(), RuntimeError> {
    for (what, v) in [
        ("max_time", h.max_time),
        ("foot_speed", h.foot_speed),
        ("unload_force", h.unload_force),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(RuntimeError::Setting(format!(
                "hold {what} = {v} must be finite and ≥ 0"
            )));
        }
    }
    Ok(())
}

/// Has the contact settled `t − t0` s after the switch at `t0` (see [`HoldRule`])?
fn settled<const N: usize>(rule: &HoldRule, m: &Measurement<N>, stance: Leg, t0: f64) -> bool {
    // (To 1 ns: sample times k·h are not exact in floating point.)
    if m.t - t0 >= rule.max_time - 1e-9 {
        return true;
    }
    let (new, old) = match stance {
        Leg::First => (0, 1),
        Leg::Second => (1, 0),
    };
    // The new stance foot's speed is what shows the new contact has settled: without it the
    // hold lasts `max_time` (the old foot unloads at once; that alone ended a hold after one
    // sample, issue 31).
    let Some(speed) = m.foot_speed else {
        return false;
    };
    let unloaded = m.normal_force.map(|f| f[old] <= rule.unload_force);
    speed[new] <= rule.foot_speed && unloaded.unwrap_or(true)
}
