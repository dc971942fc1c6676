//! Sampled-data control: the controller and the observer on a clock ([`ControllerClock`]).
//!
//! At each sample `t_k = k / rate` the sensor models make a measurement of the plant's state
//! (the sensor noise of that instant, the joint angles rounded to the encoder's resolution) and
//! the shipped component, [`HzdController`], runs on it — the one sampled controller, the one
//! users link: the observer makes its discrete update
//! ([`DiscreteObserver`](crate::observer::DiscreteObserver)) with the torque applied over the
//! period, and the controller computes `u_k = u_n − Π_d d̂_k` (clamped to the limits). The
//! actuator models are the simulator's: `u_k` is applied `delay`
//! samples later and held until the next sample (zero-order hold), through the motor lag
//! `T τ̇ = u − τ` if there is one — solved exactly between samples, `τ(t) = u + (τ_k − u)
//! e^{−(t−t_k)/T}`, so the plant's flow stays exact and its state is `[q, q̇]` alone.
//!
//! At an impact the plant jumps at once; the motors keep their physical torques
//! (`τ⁺ = R⁻ᵀ τ⁻` in the relabelled coordinates `q⁺ = R q⁻ + c`: the same power `τ·q̇`). The
//! controller learns of the impact at its next sample ([`ImpactDetection::NextSample`]) or at
//! the impact itself ([`ImpactDetection::ContactSwitch`], an extra sample there); the
//! observer's jump map is applied then, to the measurements it has: the last sample before the
//! impact and this one ([`DiscreteObserver::on_impact`](crate::observer::DiscreteObserver::on_impact)).
//! The plant's coordinates are those of the leg in stance (it relabels at each impact), so the
//! component runs with [`Labelling::Stance`] and the touch-down as its signal.

use super::config::{Compensation, ControllerClock};
use super::fall::Fall;
use super::noise::SensorNoise;
use crate::control::Controller;
use crate::disturbance::Disturbances;
use crate::gait::Gait;
use crate::model::*;
use crate::runtime::{
    ControllerSettings, HzdController, ImpactHandling, Labelling, Leg, LegSwap, Measurement,
    ObserverSettings, RuntimeError, SwitchRule,
};

/// The torque being applied: the command and, with a motor lag, where the torque started
/// from when the command changed.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Held<const N: usize> {
    command: VecN<N>,
    from: VecN<N>,
    since: f64,
    lag: Option<f64>,
}

impl<const N: usize> Held<N> {
    /// The applied torque at `t` (first N−1 entries).
    #[inline]
    pub fn torque(&self, t: f64) -> VecN<N> {
        match self.lag {
            None => self.command,
            Some(tc) => {
                let w = (-(t - self.since).max(0.0) / tc).exp();
                self.command + (self.from - self.command) * w
            }
        }
    }

    /// A new command from `t` on (the torque moves towards it from where it is).
    fn set(&mut self, t: f64, command: VecN<N>) {
        self.from = self.torque(t);
        self.since = t;
        self.command = command;
    }
}

/// The controller and observer on a clock, with what the actuators hold between samples.
#[derive(Debug, Clone)]
pub(crate) struct Digital<const N: usize> {
    pub clock: ControllerClock,
    /// The controller component (with its observer), in the plant's stance coordinates.
    pub component: HzdController<N>,
    /// The estimate the controller uses (the observer's, the true d with ideal compensation,
    /// else zero).
    pub dhat: VecN<N>,
    /// The torque being applied.
    pub held: Held<N>,
    /// Commands computed but not applied yet (the delay), oldest first.
    queue: std::collections::VecDeque<VecN<N>>,
    /// The command in effect over the current period, as the controller knows it.
    commanded: VecN<N>,
    /// The index of the next regular sample.
    next_k: u64,
    /// The time of the last sample.
    last_t: Option<f64>,
    /// An impact happened since the last sample.
    impact_pending: bool,
    /// The leg swap: torques through an impact.
    swap: LegSwap<N>,
}

impl<const N: usize> Digital<N> {
    /// The digital controller of a loop on `clock` with `compensation` for `model` (the
    /// controller's) and `gait`.
    pub fn new(
        clock: ControllerClock,
        compensation: &Compensation<N>,
        ctrl: &Controller,
        model: &Model<N>,
        gait: &Gait<N>,
        disturbances: &[crate::disturbance::Disturbance<N>],
    ) -> Result<Self, RuntimeError> {
        let settings = ControllerSettings {
            controller: ctrl.clone(),
            observer: match compensation {
                Compensation::Ndob(ndob) => Some(ObserverSettings {
                    ndob: *ndob,
                    discretization: clock.discretization,
                    impact: ImpactHandling::Jump,
                }),
                _ => None,
            },
            switch: SwitchRule::Signal,
            initial_stance: Leg::First,
            labelling: Labelling::Stance,
            ideal: matches!(compensation, Compensation::Ideal),
        };
        let mut component =
            HzdController::new(model, gait, settings)?.with_disturbances(disturbances);
        if let Compensation::Observer(family) = compensation {
            let observer = family.sampled(model, disturbances, clock.discretization);
            component = component.with_observer(observer, ImpactHandling::Jump)?;
        }
        let zero = VecN::<N>::zeros();
        Ok(Digital {
            clock,
            swap: *component.leg_swap(),
            component,
            dhat: zero,
            held: Held {
                command: zero,
                from: zero,
                since: 0.0,
                lag: clock.motor_lag,
            },
            queue: std::collections::VecDeque::with_capacity(clock.delay + 1),
            commanded: zero,
            next_k: 0,
            last_t: None,
            impact_pending: false,
        })
    }

    /// The next regular sample's time.
    pub fn next_sample(&self) -> f64 {
        self.next_k as f64 / self.clock.rate
    }

    /// Does the controller run an observer?
    pub fn has_observer(&self) -> bool {
        self.component.has_observer()
    }

    /// The plant has just impacted at `t`: the motors keep their torques in the relabelled
    /// coordinates, the controller will apply the jump map at its next sample.
    pub fn on_impact(&mut self) {
        let to_new = |u: &VecN<N>| self.swap.torque_to_stance(Leg::Second, u);
        let Held {
            command, from, lag, ..
        } = self.held;
        self.held = Held {
            command: to_new(&command),
            from: to_new(&from),
            since: self.held.since,
            lag,
        };
        // (With a lag, `from` is the torque at `since`: relabelled as it stands, the decay
        // towards the relabelled command is the same.)
        self.commanded = to_new(&self.commanded);
        for u in self.queue.iter_mut() {
            *u = to_new(u);
        }
        self.impact_pending = true;
    }

    /// The fall a refusal of the component at a sample means.
    fn fall(&self, e: RuntimeError) -> Fall {
        Fall::of_refusal(e, self.component.divergence_bound())
    }
}

impl<const N: usize> Digital<N> {
    /// A sample at `t` with the plant (`plant`, under `dist`) in `(q, q̇)`: measure (with
    /// `noise`), run the component, queue its torque. A regular sample (on the clock) advances
    /// the clock; a contact switch's does not.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn sample(
        &mut self,
        plant: &Model<N>,
        dist: &Disturbances<N>,
        noise: Option<&SensorNoise<N>>,
        data: &mut Data<N>,
        t: f64,
        q: &VecN<N>,
        qd: &VecN<N>,
        regular: bool,
    ) -> Result<(), Fall> {
        if self.last_t.is_some_and(|t0| t <= t0) {
            // A regular sample at the very instant of a contact switch's: that one ran.
            self.next_k += u64::from(regular);
            return Ok(());
        }
        // What the sensors measure.
        let (mut qm, qdm) = match noise.map(|n| n.at(t)) {
            Some((nq, nqd)) => (q + nq, qd + nqd),
            None => (*q, *qd),
        };
        if let Some(res) = self.clock.quantization {
            qm = qm.map(|v| (v / res).round() * res);
        }
        let disturbance = self.component.settings().ideal.then(|| {
            forward_kinematics(plant, data, q);
            dist.total(plant, data, t)
        });
        let m = Measurement {
            touchdown: self.impact_pending,
            applied: Some(self.commanded),
            disturbance,
            ..Measurement::new(t, qm, qdm)
        };
        let u = self.component.step(&m).map_err(|e| self.fall(e))?;
        self.dhat = self.component.status().dhat;
        // The delay: the command applied now is the one computed `delay` samples ago (at the
        // start, the first command stands in for the ones before it).
        if self.queue.is_empty() {
            for _ in 0..self.clock.delay {
                self.queue.push_back(u);
            }
        }
        self.queue.push_back(u);
        let applied = self.queue.pop_front().unwrap_or(u);
        self.held.set(t, applied);
        self.commanded = applied;
        self.last_t = Some(t);
        self.impact_pending = false;
        self.next_k += u64::from(regular);
        Ok(())
    }
}
