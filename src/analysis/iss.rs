//! Theorem 1 numerically: the ultimate bound of the distance to the extended orbit against the
//! disturbance's size, for families of hip pushes, for the nominal controller, every observer
//! of the family (the hybrid NDOB, the generalized-momentum observer, the extended-state
//! observer, the Kalman filter, and the extended Kalman filter on a 1 kHz clock) and the ideal
//! compensation.
//!
//! Theorem 1 states local input-to-state stability: from near the orbit, the distance to
//! `O_ext` is eventually at most ω_d, a class-K function of the disturbance's size (its
//! tangential part, its rate and its jumps at the impacts, all proportional to the push's
//! amplitude for one shape). Each run starts on the orbit (`d̂ = 0`), walks `duration` s under
//! the push, and its ultimate bound is the largest distance at the impacts of the second half:
//! `‖[q⁺; q̇⁺] − x*‖₂` from the orbit's post-impact state (the Poincaré section's distance) and,
//! with an observer, `‖e_d⁺‖∞ = ‖d̂⁺ − d⁺‖∞`. Linear at small amplitudes if the theorem's gain is,
//! its slope is the gain a user quotes; where the ratio leaves the line, or the robot falls,
//! the local region ends.
//!
//! **The disturbance's size.** Besides the amplitude each run measures the theorem's inputs
//! along its own motion: `‖d^∥‖∞`, the tangential part of Lemma 1 (`d = B d^∩ + M d^∥`,
//! `∂h/∂q d^∥ = 0`, so `d^∥ = M⁻¹(I − B Π_d) d`; rad/s²), `‖ḋ‖∞` (by differences of the 200 Hz
//! record within a step; none for the pulse trains, whose edges are jumps the theorem excludes
//! from the flow) and the largest jump `‖d⁺ − d⁻‖∞` at an impact; the gain is also given
//! against `‖d^∥‖∞`.
//!
//! **On a clock** (the EKF) the unpushed loop does not walk the continuous orbit: sampling and
//! the held torque move its post-impact state by about 7e-3 (RABBIT at 1 kHz) and the impacts'
//! phase within a period jitters it. Its bound is taken from its own orbit — the mean
//! post-impact state of an unpushed run's second half ([`ClockOrbit`]) — and that run's spread
//! about it is the floor below which its bound says nothing.

use crate::control::Controller;
use crate::disturbance::{Disturbance, DisturbanceError, Profile};
use crate::gait::{Gait, GaitError};
use crate::model::Model;
use crate::observer::{nu2_over_gait, JumpMap, Ndob, ObserverError, ObserverFamily};
use crate::sim::{simulate_loop, Compensation, ControllerClock, LoopConfig, SimSettings};
use rayon::prelude::*;
use serde::Serialize;
use std::sync::Arc;
use thiserror::Error;

/// A family of hip pushes, each scaled by an amplitude (N, horizontal, at the hip).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Family {
    /// `a` from t = 0 on (the sign: +1 forward, −1 backward).
    Constant {
        /// +1 or −1.
        sign: f64,
    },
    /// `a sin(2π f t)` from t = 0.
    Sinusoid {
        /// f, Hz.
        frequency: f64,
    },
    /// Pulses of 0.1 s, one in every 0.5–1.5 s (uniform), each of ±(0.5–1)·a (uniform, random
    /// sign), from a fixed seed: the same train at every amplitude.
    RandomPulses {
        /// The seed of the train.
        seed: u64,
    },
}

impl Family {
    /// Its name in tables: `constant backward`, `sinusoid 2 Hz`, `random pulses (seed 1)`.
    pub fn name(&self) -> String {
        match *self {
            Family::Constant { sign } if sign < 0.0 => "constant backward".into(),
            Family::Constant { .. } => "constant forward".into(),
            Family::Sinusoid { frequency } => format!("sinusoid {frequency} Hz"),
            Family::RandomPulses { seed } => format!("random pulses (seed {seed})"),
        }
    }

    /// A family by its word: `constant-backward`, `constant-forward`, `sinusoid-<f Hz>`,
    /// `random-<seed>`; the error says what is wrong with it.
    pub fn parse(word: &str) -> Result<Family, String> {
        let w = word.trim();
        match w {
            "constant-backward" => return Ok(Family::Constant { sign: -1.0 }),
            "constant-forward" => return Ok(Family::Constant { sign: 1.0 }),
            _ => {}
        }
        if let Some(f) = w.strip_prefix("sinusoid-") {
            let frequency =
                (f.parse::<f64>()).map_err(|_| format!("'{w}': '{f}' is not a number"))?;
            return Ok(Family::Sinusoid { frequency });
        }
        if let Some(k) = w.strip_prefix("random-") {
            let seed =
                (k.parse::<u64>()).map_err(|_| format!("'{w}': '{k}' is not a whole number"))?;
            return Ok(Family::RandomPulses { seed });
        }
        Err(format!(
            "'{w}' is not a family (constant-backward, constant-forward, sinusoid-<f Hz>, random-<seed>)"
        ))
    }

    /// Its profile at amplitude `a` over a run of `duration` s.
    pub fn profile(&self, a: f64, duration: f64) -> Profile {
        match *self {
            Family::Constant { sign } => Profile::Step {
                time: 0.0,
                magnitude: sign * a,
            },
            Family::Sinusoid { frequency } => Profile::Sinusoid {
                amplitude: a,
                frequency,
                phase: 0.0,
                start: 0.0,
            },
            Family::RandomPulses { seed } => Profile::Sum {
                parts: (pulse_train(seed, a, duration).into_iter())
                    .map(|(start, magnitude)| Profile::Pulse {
                        start,
                        end: start + 0.1,
                        magnitude,
                    })
                    .collect(),
            },
        }
    }
}

/// The seeded train of [`Family::RandomPulses`] at amplitude `a` within `duration` s: each
/// pulse's start (s; it lasts 0.1 s, one in every 0.5–1.5 s, uniform) and magnitude
/// (±(0.5–1)·`a`, uniform, random sign). The simulator's counter-based generator: channel 0
/// the gaps, 1 the sizes, 2 the signs.
pub fn pulse_train(seed: u64, a: f64, duration: f64) -> Vec<(f64, f64)> {
    let u = |channel: u64, k: u64| crate::sim::noise::uniform(seed, channel, k);
    let mut out = Vec::new();
    let mut t = 0.5 + u(0, 0);
    let mut k = 0;
    while t + 0.1 < duration {
        let sign = if u(2, k) < 0.5 { -1.0 } else { 1.0 };
        out.push((t, sign * (0.5 + 0.5 * u(1, k)) * a));
        k += 1;
        t += 0.1 + 0.5 + u(0, k);
    }
    out
}

/// What the study runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IssSettings {
    /// The families.
    pub families: Vec<Family>,
    /// The amplitudes, N, ascending and positive.
    pub amplitudes: Vec<f64>,
    /// The length of each run, s (the bound is taken over its second half).
    pub duration: f64,
    /// Every observer's ε, s (the NDOB with the paper's jump map, each other with its
    /// defaults).
    pub eps: f64,
    /// The controller's ε_c, s.
    pub eps_c: f64,
}

impl Default for IssSettings {
    /// Both constant pushes, sinusoids at 0.5, 1, 2 and 4 Hz, one random train; 0.25 N
    /// by factors of 2 to 64 N; 20 s runs; ε = ε_c = 0.1 s.
    fn default() -> Self {
        IssSettings {
            families: vec![
                Family::Constant { sign: -1.0 },
                Family::Constant { sign: 1.0 },
                Family::Sinusoid { frequency: 0.5 },
                Family::Sinusoid { frequency: 1.0 },
                Family::Sinusoid { frequency: 2.0 },
                Family::Sinusoid { frequency: 4.0 },
                Family::RandomPulses { seed: 1 },
            ],
            amplitudes: (0..9).map(|k| 0.25 * 2f64.powi(k)).collect(),
            duration: 20.0,
            eps: 0.1,
            eps_c: 0.1,
        }
    }
}

/// Why the study could not run.
#[derive(Debug, Error)]
pub enum IssError {
    /// The gait's zero dynamics.
    #[error(transparent)]
    Gait(#[from] GaitError),
    /// The gait has no periodic orbit to be near.
    #[error("the gait has no periodic orbit")]
    NoOrbit,
    /// A setting.
    #[error("{0}")]
    Setting(String),
    /// The hip push.
    #[error(transparent)]
    Disturbance(#[from] DisturbanceError),
    /// The observer's settings.
    #[error(transparent)]
    Observer(#[from] ObserverError),
    /// The controller's time constant.
    #[error(transparent)]
    Control(#[from] crate::control::ControlError),
}

/// The controllers the study compares, in its table's order: the nominal controller, the
/// hybrid NDOB, the generalized-momentum observer (with its reset), the extended-state observer,
/// the Kalman filter, the extended Kalman filter and the ideal compensation.
pub const CONTROLLERS: [&str; 7] = [
    "nominal", "NDOB", "momentum", "ESO", "Kalman", "EKF", "ideal",
];

/// The registry's name of each observer among [`CONTROLLERS`] after the NDOB.
const KINDS: [(&str, &str); 4] = [
    ("momentum", "momentum"),
    ("ESO", "eso"),
    ("Kalman", "kalman"),
    ("EKF", "ekf"),
];

/// The clock of the observers that run on one only (the EKF): 1 kHz, no delay.
const CLOCK: ControllerClock = ControllerClock {
    rate: 1000.0,
    delay: 0,
    quantization: None,
    impact: crate::sim::ImpactDetection::NextSample,
    discretization: crate::observer::Discretization::Exact,
    motor_lag: None,
};

/// One run.
#[derive(Debug, Clone, Serialize)]
pub struct IssRow {
    /// The family's name.
    pub family: String,
    /// The amplitude, N.
    pub amplitude: f64,
    /// One of [`CONTROLLERS`].
    pub controller: &'static str,
    /// It fell (then no bound).
    pub fell: bool,
    /// When, s.
    pub fall_time: Option<f64>,
    /// The ultimate bound of `‖[q⁺; q̇⁺] − x*‖₂` (rad, rad/s).
    pub bound_state: Option<f64>,
    /// The ultimate bound of `‖d̂⁺ − d⁺‖∞`, N·m (the observers that estimate `d`: not the
    /// ESO, whose `d̂ = B τ̂` is a matched equivalent).
    pub bound_estimate: Option<f64>,
    /// `‖d^∥‖∞` along the run, rad/s² (the module's definition).
    pub d_tangential: f64,
    /// `‖ḋ‖∞` along the run, N·m/s (none for the pulse trains).
    pub d_rate: Option<f64>,
    /// The largest `‖d⁺ − d⁻‖∞` at an impact, N·m.
    pub d_jump: f64,
}

/// The gain of one family and controller.
#[derive(Debug, Clone, Serialize)]
pub struct Gain {
    /// The family's name.
    pub family: String,
    /// One of [`CONTROLLERS`].
    pub controller: &'static str,
    /// The slope of the state's bound against the amplitude over the linear region (least
    /// squares through the origin), per N.
    pub slope: Option<f64>,
    /// The same against `‖d^∥‖∞` (per rad/s²), over the same runs.
    pub slope_tangential: Option<f64>,
    /// The largest amplitude whose bound/amplitude is within 20 % of the smallest amplitude's,
    /// every smaller one too: the linear region, N.
    pub linear_up_to: Option<f64>,
    /// The largest amplitude the robot walked, every smaller one too, N.
    pub survives_up_to: Option<f64>,
}

/// The orbit of the loop on a clock, from an unpushed run: where its bounds are measured from.
#[derive(Debug, Clone, Serialize)]
pub struct ClockOrbit {
    /// The clock, Hz.
    pub rate: f64,
    /// The mean post-impact state over the unpushed run's second half.
    pub state: Vec<f64>,
    /// Its distance from `x*`.
    pub offset: f64,
    /// The largest distance of that run's post-impact states from `state`: the floor.
    pub spread: f64,
}

/// The study.
#[derive(Debug, Clone, Serialize)]
pub struct IssStudy {
    /// What was run.
    pub settings: IssSettings,
    /// The orbit's post-impact state `x*`.
    pub fixed_point: Vec<f64>,
    /// The EKF's loop on its clock: its own orbit (its bounds are from it); `None` when that
    /// loop does not walk unpushed (its bounds are then from `x*`, and its runs fall).
    pub clock_orbit: Option<ClockOrbit>,
    /// Every run: for each family, each amplitude, each controller.
    pub rows: Vec<IssRow>,
    /// For each family and controller.
    pub gains: Vec<Gain>,
}

/// Run the study on `gait` (in parallel on all cores).
pub fn iss_study<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    settings: &IssSettings,
) -> Result<IssStudy, IssError> {
    check(settings)?;
    let zd = crate::gait::analyze(model, gait, 0.0)?;
    if !zd.exists {
        return Err(IssError::NoOrbit);
    }
    let ctrl = Controller::from_time_constant(settings.eps_c)?;
    let ndob = Ndob::new(settings.eps, nu2_over_gait(model, gait), JumpMap::Paper)?;
    let eps = toml::Table::from_iter([("eps".to_string(), toml::Value::Float(settings.eps))]);
    let mut observers: Vec<Arc<dyn ObserverFamily<N>>> = Vec::new();
    for (_, kind) in KINDS {
        observers.push(crate::observer::registry::parse(kind, &eps)?.family(model, gait)?);
    }
    let (q0, qd0) = zd.orbit_start();
    let x_star: Vec<f64> = q0.iter().chain(qd0.iter()).copied().collect();
    let run = |compensation: Compensation<N>, push: Option<Disturbance<N>>, clocked: bool| {
        let mut cfg = LoopConfig::new(compensation, push);
        if clocked {
            cfg.clock = Some(CLOCK);
        }
        let sim = SimSettings {
            duration: settings.duration,
            output_rate: 200.0,
            ..SimSettings::default()
        };
        simulate_loop(model, gait, &ctrl, &cfg, &q0, &qd0, &sim, zd.step_time)
    };
    let ekf = KINDS.iter().position(|(n, _)| *n == "EKF").unwrap_or(0);
    let clock_orbit = clock_orbit(
        &run(Compensation::Observer(observers[ekf].clone()), None, true),
        &x_star,
        settings.duration,
    );
    // Every push is built (and checked) before the runs.
    let mut plan = Vec::new();
    for &family in &settings.families {
        for &a in &settings.amplitudes {
            let profile = family.profile(a, settings.duration);
            let push = Disturbance::horizontal_force(model, "hip", profile)?;
            plan.extend((0..CONTROLLERS.len()).map(|c| (family, a, c, push.clone())));
        }
    }
    let rows: Vec<IssRow> = plan
        .into_par_iter()
        .map(|(family, a, c, push)| {
            let controller = CONTROLLERS[c];
            let observer = KINDS.iter().position(|(name, _)| *name == controller);
            let compensation = match (controller, observer) {
                ("nominal", _) => Compensation::None,
                ("NDOB", _) => Compensation::Ndob(ndob),
                (_, Some(k)) => Compensation::Observer(observers[k].clone()),
                _ => Compensation::Ideal,
            };
            let clocked = controller == "EKF";
            let r = run(compensation, Some(push), clocked);
            let reference = match (&clock_orbit, clocked) {
                (Some(o), true) => &o.state,
                _ => &x_star,
            };
            let late = r.impacts.iter().filter(|i| i.t >= 0.5 * settings.duration);
            let (mut state, mut estimate) = (None::<f64>, None::<f64>);
            let estimates_d = !matches!(controller, "nominal" | "ESO" | "ideal");
            for i in late {
                let dx = distance(i, reference);
                state = Some(state.map_or(dx, |s| s.max(dx)));
                if estimates_d {
                    let e = (i.dhat_plus - i.d_plus).amax();
                    estimate = Some(estimate.map_or(e, |s| s.max(e)));
                }
            }
            let size = disturbance_size(model, gait, &r);
            IssRow {
                family: family.name(),
                amplitude: a,
                controller,
                fell: r.fell,
                fall_time: r.fall_time,
                bound_state: if r.fell { None } else { state },
                bound_estimate: if r.fell { None } else { estimate },
                d_tangential: size.0,
                d_rate: (!matches!(family, Family::RandomPulses { .. })).then_some(size.1),
                d_jump: size.2,
            }
        })
        .collect();
    let gains = (settings.families.iter())
        .flat_map(|f| CONTROLLERS.iter().map(move |c| (f.name(), *c)))
        .map(|(family, controller)| {
            let of: Vec<&IssRow> = (rows.iter())
                .filter(|r| r.family == family && r.controller == controller)
                .collect();
            gain(family, controller, &of)
        })
        .collect();
    Ok(IssStudy {
        settings: settings.clone(),
        fixed_point: x_star,
        clock_orbit,
        rows,
        gains,
    })
}

/// `‖[q⁺; q̇⁺] − x‖₂` at an impact.
fn distance<const N: usize>(i: &crate::sim::ImpactRecord<N>, x: &[f64]) -> f64 {
    (i.q_plus.iter().chain(i.qd_plus.iter()))
        .zip(x)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The clocked loop's own orbit from its unpushed run `r` (the impacts of the second half);
/// `None` if it falls or has no impact there.
fn clock_orbit<const N: usize>(
    r: &crate::sim::SimResult<N>,
    x_star: &[f64],
    duration: f64,
) -> Option<ClockOrbit> {
    let late: Vec<_> = (r.impacts.iter())
        .filter(|i| i.t >= 0.5 * duration)
        .collect();
    if r.fell || late.is_empty() {
        return None;
    }
    let mut state = vec![0.0; 2 * N];
    for i in &late {
        for (s, v) in state
            .iter_mut()
            .zip(i.q_plus.iter().chain(i.qd_plus.iter()))
        {
            *s += v / late.len() as f64;
        }
    }
    let offset = (state.iter().zip(x_star))
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    let spread = late.iter().map(|i| distance(i, &state)).fold(0.0, f64::max);
    Some(ClockOrbit {
        rate: CLOCK.rate,
        state,
        offset,
        spread,
    })
}

/// The disturbance's size along a run's record: `(‖d^∥‖∞, ‖ḋ‖∞ by differences within a step,
/// the largest ‖d⁺ − d⁻‖∞ at an impact)` (the module's definitions).
fn disturbance_size<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    r: &crate::sim::SimResult<N>,
) -> (f64, f64, f64) {
    let mut data = crate::model::Data::new(model);
    let mut tangential = 0.0f64;
    for x in &r.samples {
        let m = *crate::model::crba(model, &mut data, &x.q);
        let Some(m_inv) = m.try_inverse() else {
            continue;
        };
        if let Ok(matched) = crate::control::project_at(gait, &x.q, &m_inv, &x.d) {
            let bd = crate::control::ControlTerms::actuate(&matched);
            tangential = tangential.max((m_inv * (x.d - bd)).amax());
        }
    }
    let rate = (r.samples.windows(2))
        .filter(|w| w[0].step == w[1].step && w[1].t > w[0].t)
        .map(|w| (w[1].d - w[0].d).amax() / (w[1].t - w[0].t))
        .fold(0.0, f64::max);
    let jump = (r.impacts.iter())
        .map(|i| (i.d_plus - i.d_minus).amax())
        .fold(0.0, f64::max);
    (tangential, rate, jump)
}

/// The settings' ranges: at least one family and amplitude, amplitudes positive and
/// ascending, the run at least 4 s, sinusoid frequencies positive.
fn check(s: &IssSettings) -> Result<(), IssError> {
    let bad = |m: String| Err(IssError::Setting(m));
    if s.families.is_empty() || s.amplitudes.is_empty() {
        return bad("give at least one family and one amplitude".into());
    }
    if let Some(a) = (s.amplitudes.iter()).find(|a| !(a.is_finite() && **a > 0.0)) {
        return bad(format!(
            "amplitude {a}: an amplitude is a positive number of N"
        ));
    }
    if s.amplitudes.windows(2).any(|w| w[1] <= w[0]) {
        return bad("the amplitudes must ascend".into());
    }
    crate::limits::FORCE
        .check(*s.amplitudes.last().unwrap_or(&0.0))
        .map_err(|m| IssError::Setting(format!("amplitude: {m}")))?;
    if !(s.duration.is_finite() && s.duration >= 4.0 && s.duration <= 1e4) {
        return bad(format!(
            "duration {}: a run lasts 4 to 10000 s (its second half gives the bound)",
            s.duration
        ));
    }
    for f in &s.families {
        if let Family::Sinusoid { frequency } = *f {
            if !(frequency.is_finite() && frequency > 0.0 && frequency <= 1e3) {
                return bad(format!("sinusoid frequency {frequency}: 0 < f ≤ 1000 Hz"));
            }
        }
    }
    Ok(())
}

/// The gain of one family and controller from its rows (amplitude ascending).
fn gain(family: String, controller: &'static str, rows: &[&IssRow]) -> Gain {
    let walked: Vec<(f64, f64)> = (rows.iter())
        .map_while(|r| r.bound_state.map(|b| (r.amplitude, b)))
        .collect();
    let survives_up_to = walked.last().map(|p| p.0);
    let linear: Vec<(f64, f64)> = match walked.first() {
        None => Vec::new(),
        Some(&(a0, b0)) => (walked.iter())
            .take_while(|(a, b)| ((b / a) / (b0 / a0) - 1.0).abs() <= 0.2)
            .copied()
            .collect(),
    };
    let through_origin = |points: &[(f64, f64)]| {
        (!points.is_empty()).then(|| {
            let (num, den) =
                (points.iter()).fold((0.0, 0.0), |(n, d), (a, b)| (n + a * b, d + a * a));
            num / den
        })
    };
    let slope = through_origin(&linear);
    let tangential: Vec<(f64, f64)> = (rows.iter().zip(&linear))
        .map(|(r, &(_, b))| (r.d_tangential, b))
        .collect();
    Gain {
        family,
        controller,
        slope,
        slope_tangential: through_origin(&tangential),
        linear_up_to: linear.last().map(|p| p.0),
        survives_up_to,
    }
}

#[cfg(test)]
mod tests {
    use crate::model::{crba, AnyModel, Data, VecN};

    /// Lemma 1's decomposition as the study forms it: `d^∥ = M⁻¹(d − B Π_d d)` lies in the
    /// kernel of `∂h/∂q` (1e-10 of its size), at configurations along RABBIT's shipped gait and
    /// for disturbances on every joint.
    #[test]
    fn the_tangential_part_is_in_the_kernel_of_the_outputs() {
        let AnyModel::N5(m) = AnyModel::load("rabbit").unwrap() else {
            panic!("five joints")
        };
        let file = crate::gait::GaitFile::parse(
            crate::gait::builtin::gait_text("rabbit").unwrap(),
            "rabbit",
        )
        .unwrap();
        let g = file.to_gait(&m, "rabbit").unwrap();
        let zd = crate::gait::analyze(&m, &g, 0.0).unwrap();
        let (q0, qd0) = zd.orbit_start();
        let mut data = Data::new(&m);
        for k in 0..5 {
            let q = q0 + qd0 * (0.08 * k as f64);
            let d = VecN::<5>::new(1.0, -2.0, 0.5, 3.0, -1.5) * (1.0 + k as f64);
            let m_inv = crba(&m, &mut data, &q).try_inverse().unwrap();
            let matched = crate::control::project_at(&g, &q, &m_inv, &d).unwrap();
            let tangential = m_inv * (d - crate::control::ControlTerms::actuate(&matched));
            let mut o = crate::gait::Outputs::zeroed();
            g.outputs_into(&q, &VecN::<5>::zeros(), &mut o);
            let along = o.dy_dq * tangential;
            assert!(
                along.rows(0, 4).amax() < 1e-10 * tangential.amax(),
                "k = {k}: ∂h/∂q d∥ = {along:?} for d∥ = {tangential:?}"
            );
            assert!(
                tangential.amax() > 1e-3,
                "a disturbance with a tangential part"
            );
        }
    }
}
