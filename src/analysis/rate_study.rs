//! The rate study: the paper's push with the controller and the NDOB on a clock, over a range
//! of controller rates and every observer discretisation, beside the nominal controller at the
//! same rates. It answers "how slow may my controller run, and how must the observer be
//! discretised": for each discretisation, the lowest rate from which on (at every higher rate
//! of the grid) the NDOB walks the push while the nominal controller stops walking, and how
//! the tracking degrades with the rate. Every run is the paper's scenario
//! ([`PaperSettings::scenario`]) with `controller.rate` and `observer.discretization` changed.

use super::paper::{ExperimentError, PaperSettings};
use crate::observer::Discretization;
use crate::scenario::{ModelCache, Scenario};
use crate::sim::RunStats;
use rayon::prelude::*;
use serde::Serialize;

/// The discretisations a study compares, in its table's order.
pub const DISCRETIZATIONS: [Discretization; 3] = [
    Discretization::Exact,
    Discretization::BackwardEuler,
    Discretization::Euler,
];

/// The default grid of controller rates, Hz (log-spaced, 100 Hz to 10 kHz).
pub const DEFAULT_RATES: [f64; 13] = [
    100.0, 150.0, 200.0, 300.0, 500.0, 700.0, 1000.0, 1500.0, 2000.0, 3000.0, 5000.0, 7000.0,
    10000.0,
];

/// One run of the study.
#[derive(Debug, Clone, Serialize)]
pub struct RateRow {
    /// The controller rate, Hz.
    pub rate: f64,
    /// The observer's discretisation (`None`: the nominal controller, no observer).
    pub discretization: Option<Discretization>,
    /// The run's statistics (the push window 2–7 s for RMS ‖e_d‖).
    pub stats: RunStats,
}

/// The answer for one discretisation.
#[derive(Debug, Clone, Serialize)]
pub struct LowestRate {
    /// The discretisation.
    pub discretization: Discretization,
    /// The lowest grid rate from which on the NDOB walks the push and the nominal controller
    /// stops walking at every rate (`None`: not even at the highest rate).
    pub rate: Option<f64>,
}

/// The study: every run, and the lowest rate for each discretisation.
#[derive(Debug, Clone, Serialize)]
pub struct RateStudy {
    /// The gait, as reported.
    pub gait: String,
    /// The rates, Hz, ascending.
    pub rates: Vec<f64>,
    /// Every run: for each rate the nominal controller, then each discretisation.
    pub rows: Vec<RateRow>,
    /// For each discretisation.
    pub lowest: Vec<LowestRate>,
}

/// Run the study on `settings` (the paper's experiment: model, gait, push, ε, ε_c) over `rates`
/// (Hz, positive), in parallel on all cores.
pub fn rate_study(settings: &PaperSettings, rates: &[f64]) -> Result<RateStudy, ExperimentError> {
    let models = ModelCache::default();
    let mut rates = rates.to_vec();
    rates.sort_by(f64::total_cmp);
    rates.dedup();
    // No time series: the statistics come from the integrator's steps.
    let base = PaperSettings {
        output_rate: 0.0,
        ..settings.clone()
    }
    .scenario(&models)?;
    let gait = base.gait_path();
    let mut plan: Vec<(f64, Option<Discretization>)> = Vec::new();
    for &r in &rates {
        plan.push((r, None));
        plan.extend(DISCRETIZATIONS.iter().map(|&d| (r, Some(d))));
    }
    let scenarios = plan
        .iter()
        .map(|&(rate, disc)| study_scenario(&base, &models, rate, disc))
        .collect::<Result<Vec<_>, _>>()?;
    let rows = scenarios
        .par_iter()
        .zip(plan.par_iter())
        .map(|(sc, &(rate, discretization))| {
            let stats = crate::with_model!(sc.model(), m => sc.run(m).map(|r| r.stats))?;
            Ok(RateRow {
                rate,
                discretization,
                stats,
            })
        })
        .collect::<Result<Vec<_>, ExperimentError>>()?;
    let lowest = DISCRETIZATIONS
        .iter()
        .map(|&d| LowestRate {
            discretization: d,
            rate: lowest_rate(&rows, &rates, d),
        })
        .collect();
    Ok(RateStudy {
        gait,
        rates,
        rows,
        lowest,
    })
}

/// The paper's scenario at `rate` with the NDOB discretised as `disc`, or the nominal
/// controller (`None`).
fn study_scenario(
    base: &Scenario,
    models: &ModelCache,
    rate: f64,
    disc: Option<Discretization>,
) -> Result<Scenario, ExperimentError> {
    Ok(base.derive(
        |f| {
            f.controller.rate = Some(rate);
            match disc {
                None => f.observer = f.observer.with_kind("none"),
                Some(d) => f.observer.discretization = Some(d),
            }
        },
        models,
    )?)
}

/// The lowest rate of `rates` from which on every row of `d` walks and every nominal row falls.
fn lowest_rate(rows: &[RateRow], rates: &[f64], d: Discretization) -> Option<f64> {
    let ok = |rate: f64| {
        let at = |disc: Option<Discretization>| {
            rows.iter()
                .find(|r| r.rate == rate && r.discretization == disc)
                .map(|r| r.stats.run.fell)
        };
        at(Some(d)) == Some(false) && at(None) == Some(true)
    };
    let mut lowest = None;
    for &r in rates.iter().rev() {
        if !ok(r) {
            break;
        }
        lowest = Some(r);
    }
    lowest
}
