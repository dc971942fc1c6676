//! Sampled-data control: the controller and the observer on a clock ([`ControllerClock`]).
//!
//! At each sample `t_k = k / rate` the controller reads the state (with the sensor noise of
//! that instant, the joint angles rounded to the encoder's resolution), the observer makes its
//! discrete update ([`DiscreteObserver`]) with the torque it commanded over the period, and the
//! controller computes `u_k = u_n − Π_d d̂_k` (clamped to the limits). `u_k` is applied `delay`
//! samples later and held until the next sample (zero-order hold), through the motor lag
//! `T τ̇ = u − τ` if there is one — solved exactly between samples, `τ(t) = u + (τ_k − u)
//! e^{−(t−t_k)/T}`, so the plant's flow stays exact and its state is `[q, q̇]` alone.
//!
//! At an impact the plant jumps at once; the motors keep their physical torques
//! (`τ⁺ = R⁻ᵀ τ⁻` in the relabelled coordinates `q⁺ = R q⁻ + c`: the same power `τ·q̇`). The
//! controller learns of the impact at its next sample ([`ImpactDetection::NextSample`]) or at
//! the impact itself ([`ImpactDetection::ContactSwitch`], an extra sample there); the
//! observer's jump map is applied then, to the measurements it has: the last sample before the
//! impact and this one ([`DiscreteObserver::on_impact`]).

use super::closed_loop::ClosedLoop;
use super::config::{Compensation, ControllerClock};
use super::falls::Fall;
use super::LoopError;
use crate::control::{unsaturated_into, ControlTerms};
use crate::model::*;
use crate::observer::discrete::SampleTerms;
use crate::observer::{DiscreteObserver, ImpactContext};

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

/// The estimate's norm beyond which the observer has diverged: 100 × the largest
/// gravitational torque the robot can exert about its stance foot (total weight × leg reach).
fn divergence_bound<const N: usize>(model: &Model<N>) -> f64 {
    let reach = super::record::hip_position(model, &mut Data::new(model), &VecN::zeros())[1];
    100.0 * model.total_mass * 9.81 * reach.abs().max(0.1)
}

/// The controller and observer on a clock, with what they remember between samples.
#[derive(Debug, Clone)]
pub(crate) struct Digital<const N: usize> {
    pub clock: ControllerClock,
    /// The discrete observer (with the NDOB).
    pub observer: Option<DiscreteObserver<N>>,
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
    last_t: f64,
    /// The last sample's measured `q`, `q̇` (for the jump map after an impact).
    last_measured: Option<(VecN<N>, VecN<N>)>,
    /// An impact happened since the last sample.
    impact_pending: bool,
    /// `R⁻ᵀ`: generalised forces through the leg swap.
    force_relabel: MatN<N>,
    bound: f64,
}

impl<const N: usize> Digital<N> {
    /// The digital controller of a loop on `clock` for `model` (the controller's).
    pub fn new(
        clock: ControllerClock,
        compensation: Compensation,
        model: &Model<N>,
        disturbances: &[crate::disturbance::Disturbance<N>],
    ) -> Self {
        let observer = match compensation {
            Compensation::Ndob(o) => Some(DiscreteObserver::new(
                o,
                clock.discretization,
                model,
                disturbances,
            )),
            _ => None,
        };
        let force_relabel = model
            .relabel_matrix
            .try_inverse()
            .map_or(MatN::<N>::identity(), |r| r.transpose());
        let zero = VecN::<N>::zeros();
        Digital {
            clock,
            observer,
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
            last_t: 0.0,
            last_measured: None,
            impact_pending: false,
            force_relabel,
            bound: divergence_bound(model),
        }
    }

    /// The next regular sample's time.
    pub fn next_sample(&self) -> f64 {
        self.next_k as f64 / self.clock.rate
    }

    /// Torques (first N−1 entries of an N-vector) through the leg swap.
    fn relabel_torque(&self, u: &VecN<N>) -> VecN<N> {
        let tau = self.force_relabel * ControlTerms::<N>::actuate(u);
        VecN::<N>::from_fn(|i, _| if i + 1 < N { tau[i + 1] } else { 0.0 })
    }

    /// The plant has just impacted at `t`: the motors keep their torques in the relabelled
    /// coordinates, the controller will apply the jump map at its next sample.
    pub fn on_impact(&mut self) {
        let Held {
            command, from, lag, ..
        } = self.held;
        self.held = Held {
            command: self.relabel_torque(&command),
            from: self.relabel_torque(&from),
            since: self.held.since,
            lag,
        };
        // (With a lag, `from` is the torque at `since`: relabelled as it stands, the decay
        // towards the relabelled command is the same.)
        self.commanded = self.relabel_torque(&self.commanded);
        for i in 0..self.queue.len() {
            self.queue[i] = self.relabel_torque(&self.queue[i]);
        }
        self.impact_pending = true;
    }
}

impl<const N: usize> ClosedLoop<'_, N> {
    /// A sample of the digital controller at `t` with the plant in `(q, q̇)`: measure, update
    /// the observer, compute and queue the torque. A regular sample (on the clock) advances the
    /// clock; a contact switch's does not.
    pub(crate) fn sample(
        &mut self,
        data: &mut Data<N>,
        t: f64,
        q: &VecN<N>,
        qd: &VecN<N>,
        regular: bool,
    ) -> Result<(), Fall> {
        let (ctrl, model, gait, cfg) = (self.ctrl, self.model, self.gait, self.cfg);
        let plant = cfg.plant_or(model);
        let Some(dg) = self.digital.as_mut() else {
            return Ok(());
        };
        // What the controller measures.
        let (mut qm, qdm) = match cfg.noise.as_ref().map(|n| n.at(t)) {
            Some((nq, nqd)) => (q + nq, qd + nqd),
            None => (*q, *qd),
        };
        if let Some(res) = dg.clock.quantization {
            qm = qm.map(|v| (v / res).round() * res);
        }
        let mut terms = ControlTerms::zeroed();
        unsaturated_into(ctrl, model, data, gait, &qm, &qdm, &mut terms).map_err(|e| {
            Fall::Controller {
                when: " at a controller sample",
                error: LoopError::Controller(e),
            }
        })?;
        let now = SampleTerms {
            qd: qdm,
            m: terms.m,
            h: terms.h,
            m_inv: terms.m_inv,
        };
        let dhat = match (cfg.compensation, dg.observer.as_mut()) {
            (Compensation::Ndob(_), Some(o)) => {
                let r = match (dg.impact_pending, dg.last_measured) {
                    (true, Some((q_minus, qd_minus))) => o.on_impact(
                        &mut ImpactContext {
                            model,
                            data,
                            q_minus,
                            qd_minus,
                            q_plus: qm,
                            qd_plus: qdm,
                            dhat_minus: dg.dhat,
                        },
                        &now,
                    ),
                    _ => o.update(
                        t - dg.last_t,
                        &now,
                        &ControlTerms::<N>::actuate(&dg.commanded),
                    ),
                };
                r.map_err(|e| Fall::ObserverUnstable {
                    norm: f64::NAN,
                    bound: dg.bound,
                    reason: Some(e.to_string()),
                })?
            }
            (Compensation::Ideal, _) => {
                forward_kinematics(plant, data, q);
                self.dist.total(plant, data, t)
            }
            _ => VecN::<N>::zeros(),
        };
        let norm = dhat.norm();
        if !(norm.is_finite() && norm <= dg.bound) {
            return Err(Fall::ObserverUnstable {
                norm,
                bound: dg.bound,
                reason: None,
            });
        }
        dg.dhat = dhat;
        let mut u = terms.u;
        if !matches!(cfg.compensation, Compensation::None) {
            u -= terms.project(&dhat);
        }
        ctrl.clamp(model, &mut u);
        // The delay: the command applied now is the one computed `delay` samples ago (at the
        // start, the first command stands in for the ones before it).
        if dg.queue.is_empty() {
            for _ in 0..dg.clock.delay {
                dg.queue.push_back(u);
            }
        }
        dg.queue.push_back(u);
        let applied = dg.queue.pop_front().unwrap_or(u);
        dg.held.set(t, applied);
        dg.commanded = applied;
        dg.last_measured = Some((qm, qdm));
        dg.last_t = t;
        dg.impact_pending = false;
        if regular {
            dg.next_k += 1;
        }
        Ok(())
    }
}
