//! What a run's result comes to in numbers: the summary `summary.json` holds ([`RunSummary`])
//! and the statistics of an experiment's run ([`RunStats`]), both from a [`SimResult`].

use super::record::SimResult;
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

/// Per-run statistics for `summary.json`: the run summary plus the experiment's metrics.
#[derive(Debug, Clone, Serialize)]
pub struct RunStats {
    /// The run's name.
    pub name: String,
    /// Its summary.
    #[serde(flatten)]
    pub run: RunSummary,
    /// Largest ‖u‖ over the recorded samples, N·m.
    pub peak_torque_norm: f64,
    /// RMS ‖y‖ over the recorded samples, rad.
    pub rms_output_norm: f64,
    /// RMS ‖e_d‖ = ‖d̂ − d‖ while the push acts (2–7 s for the paper's); for runs without an
    /// observer d̂ = 0.
    pub rms_ed_during_push: f64,
}

impl RunStats {
    /// The statistics of a run; `rms_ed_during_push` over the time window `push`.
    pub fn of<const N: usize>(name: &str, r: &SimResult<N>, push: (f64, f64)) -> Self {
        let n = r.samples.len().max(1) as f64;
        let window = push;
        let push: Vec<f64> = r
            .samples
            .iter()
            .filter(|s| s.t >= window.0 && s.t <= window.1)
            .map(|s| (s.dhat - s.d).norm_squared())
            .collect();
        RunStats {
            name: name.to_string(),
            run: RunSummary::of(r),
            peak_torque_norm: r.samples.iter().map(|s| s.u.norm()).fold(0.0, f64::max),
            // (`fold` from +0: an empty sum is -0 in Rust, and its root would print "-0".)
            rms_output_norm: (r
                .samples
                .iter()
                .map(|s| s.y.norm_squared())
                .fold(0.0, |a, b| a + b)
                / n)
                .sqrt(),
            rms_ed_during_push: if push.is_empty() {
                0.0
            } else {
                (push.iter().fold(0.0, |a, b| a + b) / push.len() as f64).sqrt()
            },
        }
    }
}
