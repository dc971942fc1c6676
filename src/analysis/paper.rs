//! Section VI of the paper: RABBIT on its periodic orbit, a horizontal push at the hip
//! (trapezoid 0 → F from 2 s to 3 s, held to 6 s, back to 0 at 7 s), nominal and NDOB control.

use crate::control::{ControlTerms, Controller};
use crate::gait::Gait;
use crate::model::{crba, mass_and_nonlinear_effects, spd_inverse, Data, Model};
use crate::observer::{JumpMap, Ndob, NdobSettings};
use crate::scenario::{ModelCache, ModelSection, ObserverSection, Scenario, ScenarioError};
use crate::sim::{Compensation, Integrator, LoopConfig, RunStats, SimResult};
use rayon::prelude::*;
use serde::Serialize;
use thiserror::Error;

/// The scenario of the paper's NDOB run, `examples/scenarios/paper-ndob-push.toml`: every run
/// of the experiment is this file with some fields changed.
pub const PAPER_SCENARIO: &str = include_str!("../../examples/scenarios/paper-ndob-push.toml");

/// Where [`PAPER_SCENARIO`] comes from, as messages name it.
pub const PAPER_SCENARIO_PATH: &str = "<built-in>/examples/scenarios/paper-ndob-push.toml";

#[derive(Debug, Error)]
/// Why the paper's experiment could not be set up.
pub enum ExperimentError {
    #[error(transparent)]
    /// A run's scenario is invalid (the settings, the model or the gait).
    Scenario(#[from] ScenarioError),
    /// An experiment's settings are out of range (the message names the setting).
    #[error("{0}")]
    Settings(String),
    /// A ground to predict margins on is unknown or wrong.
    #[error(transparent)]
    Ground(#[from] super::ground_error::GroundError),
    /// The model does not have the joints the caller expects.
    #[error("model '{model}' has {joints} joints, not {expected}")]
    Joints {
        /// The model.
        model: String,
        /// Its joints.
        joints: usize,
        /// What the caller asked for.
        expected: usize,
    },
}

/// Settings of the experiment.
#[derive(Debug, Clone, Serialize)]
pub struct PaperSettings {
    /// The model: a built-in name or a model description file.
    pub model: String,
    /// The gait: a built-in gait name or a gait file.
    pub gait: String,
    /// Simulated time per run, s.
    pub duration: f64,
    /// Push magnitude (N; negative = backward).
    pub push: f64,
    /// Controller time constant ε_c, s.
    pub eps_c: f64,
    /// The hybrid NDOB's settings (ε, the jump map), as `[observer]` of a scenario takes them.
    #[serde(flatten)]
    pub observer: NdobSettings,
    /// Output rate of the time series, Hz.
    pub output_rate: f64,
    /// The swing-phase integrator (the default: DOPRI5 without the observer, ARK with it).
    pub integrator: Integrator,
}

impl Default for PaperSettings {
    fn default() -> Self {
        PaperSettings {
            model: "rabbit".into(),
            gait: "rabbit".into(),
            duration: 15.0,
            push: -10.0,
            eps_c: 0.1,
            observer: NdobSettings::default(),
            output_rate: 200.0,
            integrator: Integrator::Auto,
        }
    }
}

impl PaperSettings {
    /// Hold every setting to its range ([`crate::limits`]; the observer's by
    /// [`NdobSettings`]'s own check): the error names the setting.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        use crate::limits;
        use crate::observer::{ObserverConfig, ObserverError};
        self.observer.check().map_err(|e| match e {
            ObserverError::Setting { message, .. } => ("eps", message),
            e => ("eps", e.to_string()),
        })?;
        for (setting, v, limit) in [
            ("eps_c", self.eps_c, limits::EPS_C),
            ("push", self.push, limits::FORCE),
            ("duration", self.duration, limits::DURATION),
            ("output_rate", self.output_rate, limits::OUTPUT_RATE),
        ] {
            limit.check(v).map_err(|message| (setting, message))?;
        }
        Ok(())
    }

    /// [`PAPER_SCENARIO`] with these settings: the NDOB run with the push.
    pub fn scenario(&self, models: &ModelCache) -> Result<Scenario, ScenarioError> {
        let base = Scenario::parse_with(PAPER_SCENARIO, PAPER_SCENARIO_PATH, models)?;
        // The push acts at the model's hip, whatever the frame is called.
        let model = models.get(&self.model).map_err(|e| ScenarioError::At {
            path: PAPER_SCENARIO_PATH.into(),
            line: 0,
            column: 0,
            key: "model.name".into(),
            message: e.to_string(),
        })?;
        let hip = crate::with_model!(&model, m => m.frames[m.hip].name.clone());
        base.derive(
            |f| {
                f.model = Some(ModelSection {
                    name: self.model.clone(),
                });
                f.disturbances[0].frame = Some(hip);
                f.gait.file = self.gait.clone();
                f.duration = self.duration;
                f.disturbances[0].profile.set_magnitude(self.push);
                f.controller.eps_c = self.eps_c;
                f.observer = ObserverSection::of("hybrid", &self.observer);
                f.output.rate = self.output_rate;
                f.integrator.method = self.integrator;
            },
            models,
        )
    }
}

/// `base` with the compensation `kind` (`"none"`, `"ideal"` or an observer's name) in place of
/// its own, keeping the observer's settings the new kind has.
pub fn with_observer(
    base: &Scenario,
    kind: &str,
    models: &ModelCache,
) -> Result<Scenario, ScenarioError> {
    base.derive(|f| f.observer = f.observer.with_kind(kind), models)
}

/// The scenario's model as `Model<N>`.
fn model_of<const N: usize>(sc: &Scenario) -> Result<&Model<N>, ExperimentError> {
    sc.model()
        .get::<N>()
        .ok_or_else(|| ExperimentError::Joints {
            model: sc.model().name().to_string(),
            joints: sc.model().nq(),
            expected: N,
        })
}

/// The four runs of Section VI, in order: nominal without push, nominal with push, NDOB with
/// push, NDOB without: the settings' scenario with `observer.kind` and the disturbance changed.
pub fn paper_scenarios(
    s: &PaperSettings,
    models: &ModelCache,
) -> Result<Vec<Scenario>, ScenarioError> {
    let ndob_push = s.scenario(models)?;
    let runs = [
        ("nominal, no push", "none", false),
        ("nominal, push", "none", true),
        ("NDOB, push", "hybrid", true),
        ("NDOB, no push", "hybrid", false),
    ];
    runs.into_iter()
        .map(|(name, kind, push)| {
            ndob_push.derive(
                |f| {
                    f.name = Some(name.into());
                    f.observer = f.observer.with_kind(kind);
                    if !push {
                        f.disturbances.clear();
                    }
                },
                models,
            )
        })
        .collect()
}

/// Residuals of the paper's identities on the NDOB runs.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Identities {
    /// max ‖d̂⁺ − d̂⁻‖ over impacts with the jump map (30).
    pub dhat_jump: f64,
    /// max ‖e_d⁺ − (e_d⁻ − Δd)‖ over impacts, Δd = d⁺ − d⁻ (eq. 31 with e_d = d̂ − d).
    pub ed_jump: f64,
    /// max over samples of ‖ÿ + Kp y + Kd ẏ + ∂h/∂q M⁻¹ e_d‖ / scale (eq. 26).
    pub output_error_dynamics: f64,
}

/// One run of the experiment.
pub struct PaperRun<const N: usize> {
    /// Its statistics.
    pub stats: RunStats,
    /// The run.
    pub result: SimResult<N>,
}

/// Residual of the output error dynamics (26), `ÿ = −Kp y − Kd ẏ − ∂h/∂q M⁻¹ e_d`, at every
/// recorded sample of a run, relative to the terms' scale: `ÿ = ∂h/∂q q̈ + (d/dt ∂h/∂q) q̇` with
/// `q̈` from the recorded torques and disturbance through the plant's dynamics (what moved the
/// robot), `e_d = d̂ − d` as recorded, `M` the controller's model. Any disturbance (any point,
/// timed by time or by phase) and any compensation; (26) holds for the NDOB on the exact model
/// without torque saturation, so a mismatched plant or saturated torques show as a residual.
pub fn output_error_residual<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    ctrl: &Controller,
    cfg: &LoopConfig<N>,
    r: &SimResult<N>,
) -> f64 {
    let plant = cfg.plant_or(model);
    let mut data = Data::new(model);
    let mut worst: f64 = 0.0;
    for s in &r.samples {
        mass_and_nonlinear_effects(plant, &mut data, &s.q, &s.qd);
        let Ok(plant_m_inv) = spd_inverse(&data.m) else {
            continue;
        };
        let qdd = plant_m_inv * (ControlTerms::<N>::actuate(&s.u) + s.d - data.h);
        let m_inv = if cfg.plant.is_none() {
            plant_m_inv
        } else {
            let Ok(m_inv) = spd_inverse(crba(model, &mut data, &s.q)) else {
                continue;
            };
            m_inv
        };
        let o = gait.outputs(&s.q, &s.qd);
        let ydd = o.dy_dq * qdd + o.drift;
        let disturbance_term = o.dy_dq * m_inv * (s.dhat - s.d);
        let rhs = -(o.y * ctrl.kp + o.y_dot * ctrl.kd) - disturbance_term;
        let scale = 1.0
            + ydd
                .amax()
                .max((o.y * ctrl.kp).amax())
                .max((o.y_dot * ctrl.kd).amax())
                .max(disturbance_term.amax());
        let mut res = ydd - rhs;
        res[N - 1] = 0.0;
        worst = worst.max(res.amax() / scale);
    }
    worst
}

/// Run the four runs of [`paper_scenarios`] on all cores, with the paper's identities checked
/// on the NDOB runs; statistics over the push's window 2–7 s for every run. `N` is the model's
/// number of joints (5 for RABBIT).
pub fn run_paper<const N: usize>(
    s: &PaperSettings,
) -> Result<(Vec<PaperRun<N>>, Identities, Ndob), ExperimentError> {
    let models = ModelCache::default();
    let scenarios = paper_scenarios(s, &models)?;
    let model = model_of::<N>(&scenarios[0])?;
    let runs = scenarios
        .par_iter()
        .map(|sc| sc.run(model))
        .collect::<Result<Vec<_>, _>>()?;
    let mut out = Vec::new();
    let mut ids = Identities::default();
    let mut ndob = None;
    for (sc, run) in scenarios.iter().zip(runs) {
        let (b, r) = (&run.built, run.result);
        if let Compensation::Ndob(n) = b.cfg.compensation {
            ndob = Some(n);
            for i in &r.impacts {
                ids.dhat_jump = ids.dhat_jump.max((i.dhat_plus - i.dhat_minus).norm());
                let (e_minus, e_plus) = (i.dhat_minus - i.d_minus, i.dhat_plus - i.d_plus);
                ids.ed_jump = ids
                    .ed_jump
                    .max((e_plus - (e_minus - (i.d_plus - i.d_minus))).norm());
            }
            ids.output_error_dynamics = ids
                .output_error_dynamics
                .max(output_error_residual(model, &b.gait, &b.ctrl, &b.cfg, &r));
        }
        out.push(PaperRun {
            stats: RunStats::of(&sc.name(), &r),
            result: r,
        });
    }
    let ndob = ndob.expect("two of the paper's runs have the NDOB");
    Ok((out, ids, ndob))
}

/// How well a jump map keeps the estimate after impacts (NDOB run with the push).
#[derive(Debug, Clone, Serialize)]
pub struct JumpMapStats {
    /// The observer's jump map.
    pub jump: JumpMap,
    /// Whether the run fell.
    pub fell: bool,
    /// When, s.
    pub fall_time: Option<f64>,
    /// Why, in words.
    pub fall_reason: Option<String>,
    /// RMS ‖e_d‖ over the 50 ms after every impact while the push acts (2–7 s); `None` if
    /// the run had no impact then (it fell before).
    pub rms_ed_after_impacts: Option<f64>,
    /// Largest ‖e_d‖ just after an impact during the push (`None` likewise).
    pub max_ed_at_impact: Option<f64>,
}

/// Run the NDOB with the push under each jump map (time series at 1 kHz).
pub fn compare_jump_maps<const N: usize>(
    s: &PaperSettings,
) -> Result<Vec<JumpMapStats>, ExperimentError> {
    let models = ModelCache::default();
    let base = s.scenario(&models)?;
    let jumps = [
        JumpMap::Paper,
        JumpMap::Continuous,
        JumpMap::ForceReestimate,
    ];
    let scenarios = jumps
        .iter()
        .map(|&jump| {
            let observer = NdobSettings { jump, ..s.observer };
            base.derive(
                |f| {
                    f.observer = ObserverSection::of("hybrid", &observer);
                    f.output.rate = 1000.0;
                },
                &models,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let model = model_of::<N>(&base)?;
    let results = scenarios
        .par_iter()
        .map(|sc| sc.run(model).map(|r| r.result))
        .collect::<Result<Vec<_>, _>>()?;
    let mut out = Vec::new();
    for (jump, r) in jumps.into_iter().zip(results) {
        let during: Vec<f64> = r
            .impacts
            .iter()
            .filter(|i| i.t > 2.0 && i.t < 7.0)
            .map(|i| i.t)
            .collect();
        let window: Vec<f64> = r
            .samples
            .iter()
            .filter(|x| during.iter().any(|&ti| x.t >= ti && x.t < ti + 0.05))
            .map(|x| (x.dhat - x.d).norm_squared())
            .collect();
        let at_impact = r
            .impacts
            .iter()
            .filter(|i| i.t > 2.0 && i.t < 7.0)
            .map(|i| (i.dhat_plus - i.d_plus).norm())
            .reduce(f64::max);
        out.push(JumpMapStats {
            jump,
            fell: r.fell,
            fall_time: r.fall_time,
            fall_reason: r.fall_reason.clone(),
            rms_ed_after_impacts: if window.is_empty() {
                None
            } else {
                Some((window.iter().sum::<f64>() / window.len() as f64).sqrt())
            },
            max_ed_at_impact: at_impact,
        });
    }
    Ok(out)
}
