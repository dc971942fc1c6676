//! What a simulation is asked to do: the closed loop beyond the nominal controller
//! ([`LoopConfig`]) and the numerical settings ([`SimSettings`]).

use super::noise::{NoiseError, SensorNoise};
use super::ode::Tolerances;
use crate::disturbance::{Disturbance, DisturbanceError, Onset};
use crate::model::Model;
use crate::observer::{JumpMap, Ndob, ObserverFamily};
use std::sync::Arc;
use thiserror::Error;

/// How the nominal controller is complemented.
#[derive(Debug, Clone)]
pub enum Compensation<const N: usize> {
    /// The nominal HZD controller alone.
    None,
    /// `u = u_n − Π_d d̂` with the NDOB's estimate (eq. 25).
    Ndob(Ndob),
    /// `u = u_n − Π_d d` with the true disturbance: the best any observer could do.
    Ideal,
    /// `u = u_n − Π_d d̂` with the estimate of any other observer (its continuous form, or
    /// its discrete one on a controller clock).
    Observer(Arc<dyn ObserverFamily<N>>),
}

impl<const N: usize> Compensation<N> {
    /// The observer that makes the estimate (`None`: no observer, or the ideal compensation).
    pub fn family(&self) -> Option<&dyn ObserverFamily<N>> {
        match self {
            Compensation::Ndob(n) => Some(n),
            Compensation::Observer(f) => Some(&**f),
            Compensation::None | Compensation::Ideal => None,
        }
    }
}

/// The closed loop beyond the nominal controller: compensation, disturbances (summed), and
/// what makes the real robot differ from what the controller knows.
#[derive(Debug, Clone)]
pub struct LoopConfig<const N: usize> {
    /// How the nominal controller is complemented.
    pub compensation: Compensation<N>,
    /// The disturbances, summed.
    pub disturbances: Vec<Disturbance<N>>,
    /// The simulated robot when it differs from the controller's model (model mismatch, e.g.
    /// from [`Model::with_scaled_link`]); `None`: the controller's model is exact. The plant
    /// moves, touches the ground and receives the disturbances; the controller and the
    /// observer compute with their own model.
    pub plant: Option<Model<N>>,
    /// Noise on the measured `q`, `q̇` that the controller and observer see.
    pub noise: Option<SensorNoise<N>>,
    /// A controller clock: the controller and the observer run at its samples, the torque held
    /// between them (`None`: continuous control, the paper's).
    pub clock: Option<ControllerClock>,
}

/// How the controller learns of an impact on a controller clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImpactDetection {
    /// At its first sample after the impact (a contact sensor polled at the controller's rate).
    #[default]
    NextSample,
    /// At the impact itself: a contact switch triggers an extra sample there.
    ContactSwitch,
}

/// The most samples a delay may hold.
pub const MAX_DELAY: usize = 100;

/// A controller clock (sampled-data control): the controller and the observer read the
/// (noisy, quantised) state at `t_k = k / rate`, the torque they compute is applied `delay`
/// samples later and held until the next one (zero-order hold), through an optional
/// first-order motor lag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerClock {
    /// Samples per second, Hz.
    pub rate: f64,
    /// Samples between a measurement and the torque computed from it being applied (0: at once).
    pub delay: usize,
    /// Encoder resolution of the joint angles, rad: measured `q = res · round(q / res)`.
    pub quantization: Option<f64>,
    /// How the controller learns of an impact.
    pub impact: ImpactDetection,
    /// The observer's discretisation.
    pub discretization: crate::observer::Discretization,
    /// Time constant of a first-order motor lag `T τ̇ = u − τ`, s (`None`: the torque is the
    /// command).
    pub motor_lag: Option<f64>,
}

/// Invalid controller-clock settings.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ClockError {
    /// The rate is outside [`crate::limits::CONTROLLER_RATE`].
    #[error("the controller rate {0} Hz must be in {interval}", interval = crate::limits::CONTROLLER_RATE.interval())]
    Rate(f64),
    /// More delay than [`MAX_DELAY`].
    #[error("a delay of {0} samples is more than {MAX_DELAY}")]
    Delay(usize),
    /// The encoder resolution is not a positive number.
    #[error("the encoder resolution {0} rad must be a positive number")]
    Quantization(f64),
    /// The motor time constant is not a positive number.
    #[error("the motor time constant {0} s must be a positive number")]
    MotorLag(f64),
}

/// A closed loop that cannot run as configured: each concept's error.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    /// A disturbance's profile or onset, or DH1 with an observer.
    #[error(transparent)]
    Disturbance(#[from] DisturbanceError),
    /// The sensor noise.
    #[error("sensor noise: {0}")]
    Noise(#[from] NoiseError),
    /// The controller clock.
    #[error("controller clock: {0}")]
    Clock(#[from] ClockError),
}

impl ControllerClock {
    /// The period `1 / rate`, s.
    pub fn period(&self) -> f64 {
        1.0 / self.rate
    }

    /// Check the settings: a rate in [`crate::limits::CONTROLLER_RATE`], a delay of at most [`MAX_DELAY`] samples, a positive
    /// resolution and lag.
    pub fn validate(&self) -> Result<(), ClockError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !crate::limits::CONTROLLER_RATE.contains(self.rate) {
            return Err(ClockError::Rate(self.rate));
        }
        if self.delay > MAX_DELAY {
            return Err(ClockError::Delay(self.delay));
        }
        if let Some(r) = self.quantization.filter(|&r| !positive(r)) {
            return Err(ClockError::Quantization(r));
        }
        if let Some(t) = self.motor_lag.filter(|&t| !positive(t)) {
            return Err(ClockError::MotorLag(t));
        }
        Ok(())
    }
}

impl<const N: usize> LoopConfig<N> {
    /// One disturbance (or none).
    pub fn new(compensation: Compensation<N>, disturbance: Option<Disturbance<N>>) -> Self {
        LoopConfig {
            compensation,
            disturbances: disturbance.into_iter().collect(),
            plant: None,
            noise: None,
            clock: None,
        }
    }

    /// Check everything: the disturbances ([`LoopConfig::validate`]), the sensor noise and the
    /// controller clock, each with its own error.
    pub fn check(&self) -> Result<(), ConfigError> {
        self.validate()?;
        if let Some(n) = &self.noise {
            n.validate()?;
        }
        if let Some(c) = &self.clock {
            c.validate()?;
        }
        Ok(())
    }

    /// Check the disturbances' profiles, and DH1: with an observer a disturbance may jump only
    /// at impacts (a phase-timed one may start with a jump when its phase is 0, i.e. at an
    /// impact). ([`LoopConfig::check`] checks the noise and the clock too.)
    pub fn validate(&self) -> Result<(), DisturbanceError> {
        let observer = self.compensation.family().is_some();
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
            if !observer {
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
        if let Compensation::Ndob(o) = &self.compensation {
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
            clock: None,
        }
    }
}

/// Simulation settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    /// Simulated time, s.
    pub duration: f64,
    /// The integrator's tolerances.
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

/// The most samples a run's time series may hold (`output_rate × duration`): 2 million, about
/// 0.9 GB for RABBIT. Scenario files and the command line refuse more.
pub const MAX_SAMPLES: f64 = 2e6;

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
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Integrator {
    /// DOPRI5 without an observer, the implicit–explicit ARK5(4) with one (its fast decay,
    /// up to ~3000 s⁻¹ for RABBIT at ε = 0.1, would hold DOPRI5 to ~1 ms steps).
    #[default]
    Auto,
    /// Explicit Dormand–Prince 5(4) for everything.
    Dopri5,
    /// Kennedy–Carpenter ARK5(4)8L\[2\]SA, the observer's decay implicit.
    #[cfg_attr(feature = "cli", value(alias = "ark"))]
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

#[cfg(test)]
mod tests {
    use super::*;

    fn clock() -> ControllerClock {
        ControllerClock {
            rate: 1000.0,
            delay: 0,
            quantization: None,
            impact: ImpactDetection::NextSample,
            discretization: crate::observer::Discretization::Exact,
            motor_lag: None,
        }
    }

    /// Each concept's mistake is its own error, and `check` reports it with the concept named.
    #[test]
    fn a_closed_loop_is_checked_by_concept() {
        let bad = [
            (
                ControllerClock {
                    rate: 0.0,
                    ..clock()
                },
                ClockError::Rate(0.0),
            ),
            (
                ControllerClock {
                    delay: MAX_DELAY + 1,
                    ..clock()
                },
                ClockError::Delay(MAX_DELAY + 1),
            ),
            (
                ControllerClock {
                    quantization: Some(-1e-3),
                    ..clock()
                },
                ClockError::Quantization(-1e-3),
            ),
            (
                ControllerClock {
                    motor_lag: Some(f64::NAN),
                    ..clock()
                },
                ClockError::MotorLag(f64::NAN),
            ),
        ];
        assert_eq!(clock().validate(), Ok(()));
        for (c, want) in bad {
            let got = c.validate().unwrap_err();
            assert_eq!(got.to_string(), want.to_string());
            let cfg = LoopConfig::<5> {
                clock: Some(c),
                ..LoopConfig::default()
            };
            let e = cfg.check().unwrap_err();
            assert!(matches!(e, ConfigError::Clock(_)), "{e:?}");
            assert!(e.to_string().starts_with("controller clock: "), "{e}");
            assert_eq!(
                cfg.validate(),
                Ok(()),
                "validate is the disturbances' check"
            );
        }
        let cfg = LoopConfig::<5> {
            noise: Some(SensorNoise {
                q_std: crate::model::VecN::<5>::zeros(),
                qd_std: crate::model::VecN::<5>::zeros(),
                rate: -1.0,
                seed: 1,
            }),
            ..LoopConfig::default()
        };
        let e = cfg.check().unwrap_err();
        assert_eq!(e, ConfigError::Noise(NoiseError::Rate(-1.0)));
        assert!(e.to_string().starts_with("sensor noise: "), "{e}");
    }
}
