//! Section VI of the paper: RABBIT on its periodic orbit, a horizontal push at the hip
//! (trapezoid 0 → F from 2 s to 3 s, held to 6 s, back to 0 at 7 s), nominal and NDOB control.

use crate::control::{ControlTerms, Controller};
use crate::disturbance::{Disturbance, DisturbanceError, Profile};
use crate::gait::{analyze, Gait, GaitError};
use crate::model::{crba, mass_and_nonlinear_effects, spd_inverse, Data, Model, VecN};
use crate::observer::{nu2_over_gait, JumpMap, Ndob, ObserverError};
use crate::sim::{
    simulate_loop, Compensation, Integrator, LoopConfig, RunStats, SimResult, SimSettings,
};
use rayon::prelude::*;
use serde::Serialize;
use thiserror::Error;

#[derive(Debug, Error)]
/// Why the paper's experiment could not be set up.
pub enum ExperimentError {
    #[error(transparent)]
    /// The gait is invalid.
    Gait(#[from] GaitError),
    #[error(transparent)]
    /// The observer settings are invalid.
    Observer(#[from] ObserverError),
    #[error(transparent)]
    /// The disturbance is invalid.
    Disturbance(#[from] DisturbanceError),
    #[error("{0}")]
    /// A setting out of range, in words.
    Setting(String),
}

/// Settings of the experiment.
#[derive(Debug, Clone, Serialize)]
pub struct PaperSettings {
    /// Simulated time per run, s.
    pub duration: f64,
    /// Push magnitude (N; negative = backward).
    pub push: f64,
    /// Controller time constant ε_c, s.
    pub eps_c: f64,
    /// Observer ε.
    pub eps: f64,
    /// The observer's jump map.
    pub jump: JumpMap,
    /// Output rate of the time series, Hz.
    pub output_rate: f64,
    /// The swing-phase integrator (the default: DOPRI5 without the observer, ARK with it).
    pub integrator: Integrator,
}

impl Default for PaperSettings {
    fn default() -> Self {
        PaperSettings {
            duration: 15.0,
            push: -10.0,
            eps_c: 0.1,
            eps: 0.1,
            jump: JumpMap::Paper,
            output_rate: 200.0,
            integrator: Integrator::Auto,
        }
    }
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

fn stats<const N: usize>(name: &str, r: &SimResult<N>) -> RunStats {
    RunStats::of(name, r, (2.0, 7.0))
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

/// Run the four runs: nominal without push, nominal with push, NDOB with push, NDOB without.
pub fn run_paper<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    s: &PaperSettings,
) -> Result<(Vec<PaperRun<N>>, Identities, Ndob), ExperimentError> {
    let zd = analyze(model, gait, 0.0)?;
    if !zd.exists {
        return Err(ExperimentError::Setting(
            "the gait has no periodic orbit to start from".into(),
        ));
    }
    let ctrl = Controller::from_time_constant(s.eps_c)
        .map_err(|e| ExperimentError::Setting(e.to_string()))?;
    let ndob = Ndob::new(s.eps, nu2_over_gait(model, gait), s.jump)?;
    let push =
        Disturbance::horizontal_force(model, "hip", Profile::paper_push(s.push)).or_else(|_| {
            let hip = &model.frames[model.hip].name;
            Disturbance::horizontal_force(model, hip, Profile::paper_push(s.push))
        })?;
    let settings = SimSettings {
        duration: s.duration,
        output_rate: s.output_rate,
        integrator: s.integrator,
        ..SimSettings::default()
    };
    let q0 = zd.impact.q_plus;
    let qd0: VecN<N> = zd.impact.qd_plus * zd.theta_dot_minus;
    let runs = [
        ("nominal, no push", Compensation::None, None),
        ("nominal, push", Compensation::None, Some(push.clone())),
        ("NDOB, push", Compensation::Ndob(ndob), Some(push.clone())),
        ("NDOB, no push", Compensation::Ndob(ndob), None),
    ];
    let mut out = Vec::new();
    let mut ids = Identities::default();
    let cfgs: Vec<(&str, LoopConfig<N>)> = runs
        .into_iter()
        .map(|(name, compensation, disturbance)| (name, LoopConfig::new(compensation, disturbance)))
        .collect();
    for (_, cfg) in &cfgs {
        cfg.validate()?;
    }
    // The runs are independent: simulate them on all cores.
    let results: Vec<_> = cfgs
        .par_iter()
        .map(|(_, cfg)| simulate_loop(model, gait, &ctrl, cfg, &q0, &qd0, &settings, zd.step_time))
        .collect();
    for ((name, cfg), r) in cfgs.iter().zip(results) {
        if let Compensation::Ndob(_) = cfg.compensation {
            for i in &r.impacts {
                ids.dhat_jump = ids.dhat_jump.max((i.dhat_plus - i.dhat_minus).norm());
                let (e_minus, e_plus) = (i.dhat_minus - i.d_minus, i.dhat_plus - i.d_plus);
                ids.ed_jump = ids
                    .ed_jump
                    .max((e_plus - (e_minus - (i.d_plus - i.d_minus))).norm());
            }
            ids.output_error_dynamics = ids
                .output_error_dynamics
                .max(output_error_residual(model, gait, &ctrl, cfg, &r));
        }
        out.push(PaperRun {
            stats: stats(name, &r),
            result: r,
        });
    }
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

/// Run the NDOB with the push under each jump map.
pub fn compare_jump_maps<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    s: &PaperSettings,
) -> Result<Vec<JumpMapStats>, ExperimentError> {
    let zd = analyze(model, gait, 0.0)?;
    let ctrl = Controller::from_time_constant(s.eps_c)
        .map_err(|e| ExperimentError::Setting(e.to_string()))?;
    let nu2 = nu2_over_gait(model, gait);
    let hip = model.frames[model.hip].name.clone();
    let push = Disturbance::horizontal_force(model, &hip, Profile::paper_push(s.push))?;
    let settings = SimSettings {
        duration: s.duration,
        output_rate: 1000.0,
        integrator: s.integrator,
        ..SimSettings::default()
    };
    let mut out = Vec::new();
    let jumps = [
        JumpMap::Paper,
        JumpMap::Continuous,
        JumpMap::ForceReestimate,
    ];
    let mut cfgs = Vec::new();
    for jump in jumps {
        cfgs.push(LoopConfig {
            plant: None,
            noise: None,
            compensation: Compensation::Ndob(Ndob::new(s.eps, nu2, jump)?),
            disturbances: vec![push.clone()],
        });
    }
    let (q0, qd0) = zd.orbit_start();
    let results: Vec<_> = cfgs
        .par_iter()
        .map(|cfg| simulate_loop(model, gait, &ctrl, cfg, &q0, &qd0, &settings, zd.step_time))
        .collect();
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
