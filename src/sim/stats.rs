//! What a run's result comes to in numbers: the summary `summary.json` holds ([`RunSummary`])
//! and the statistics of an experiment's run ([`RunStats`]), both from a [`SimResult`].

use super::record::SimResult;
pub use super::tally::RunIntegrals;
use serde::Serialize;

/// Summary of one simulated run (what `summary.json` holds).
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Whether it fell.
    pub fell: bool,
    /// When, s (located to 1e-9 s).
    pub fall_time: Option<f64>,
    /// The fall's stable machine-readable name ([`crate::sim::Fall::kind`]).
    pub fall_kind: Option<&'static str>,
    /// Why, in words.
    pub fall_reason: Option<String>,
    /// Impacts.
    pub steps: usize,
    /// Forward hip travel, m.
    pub distance: f64,
    /// Distance over simulated time, m/s.
    pub average_speed: f64,
    /// Simulated time reached, s.
    pub simulated_time: f64,
    /// Right-hand-side evaluations of the integrator.
    pub rhs_evaluations: usize,
}

impl RunSummary {
    /// The summary of a run.
    pub fn of<const N: usize>(r: &SimResult<N>) -> Self {
        RunSummary {
            fell: r.fell,
            fall_time: r.fall_time,
            fall_kind: r.fall.as_ref().map(|f| f.kind()),
            fall_reason: r.fall_reason.clone(),
            steps: r.steps,
            distance: r.distance,
            average_speed: r.average_speed,
            simulated_time: r.t_end,
            rhs_evaluations: r.rhs_evaluations,
        }
    }
}

/// Per-run statistics for `summary.json`: the run summary plus the experiment's metrics, from
/// the run's [`RunIntegrals`] (exact up to the integrator's accuracy, whatever the output rate).
#[derive(Debug, Clone, Serialize)]
pub struct RunStats {
    /// The run's name.
    pub name: String,
    /// Its summary.
    #[serde(flatten)]
    pub run: RunSummary,
    /// Largest ‖u‖ over the run, N·m ([`RunIntegrals::peak_torque_norm`]).
    pub peak_torque_norm: f64,
    /// RMS ‖y‖ over the run, `(∫‖y‖² dt / T)^½`, rad.
    pub rms_output_norm: f64,
    /// RMS ‖e_d‖ = ‖d̂ − d‖ while the disturbances act (from the earliest start to the latest end
    /// of their supports: 2–7 s for the paper's push), N·m; 0 without a disturbance. For runs
    /// without an observer d̂ = 0.
    pub rms_ed_during_push: f64,
}

impl RunStats {
    /// The statistics of a run.
    pub fn of<const N: usize>(name: &str, r: &SimResult<N>) -> Self {
        let i = &r.integrals;
        RunStats {
            name: name.to_string(),
            run: RunSummary::of(r),
            peak_torque_norm: i.peak_torque_norm,
            rms_output_norm: if i.time > 0.0 {
                (i.output_norm_sq / i.time).sqrt()
            } else {
                0.0
            },
            rms_ed_during_push: match i.window {
                Some((a, b)) if b > a => (i.ed_norm_sq / (b - a)).sqrt(),
                _ => 0.0,
            },
        }
    }
}
