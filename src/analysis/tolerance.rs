//! Push tolerance: the largest magnitude of the paper's trapezoidal hip push that a controller
//! survives (walks to the end of the 15 s run), found by bisection. Every run is the paper's
//! scenario ([`PaperSettings::scenario`]) with the controller, the observer and the push's
//! magnitude changed.
//!
//! A bisection finds one edge between a push survived and one not. Near a fall, survival need
//! not be monotone in the push (a walk can survive a push just above one that ends it: the fall
//! depends on where in the step the push catches the robot), so the edge need not be "every
//! smaller push is survived". [`grid_check`] runs every push of a grid and reports the first
//! push not survived and the largest survived: the two numbers a robust claim needs (below the
//! first fall, every grid push walks; above the last walk, every grid push falls).

use super::paper::{ExperimentError, PaperSettings};
use crate::scenario::{ModelCache, Scenario};
use rayon::prelude::*;
use serde::Serialize;

/// The compensations a tolerance table compares: the nominal controller, the hybrid NDOB
/// (ε = 0.1, the paper's jump map) and ideal compensation with the true disturbance.
pub const OBSERVERS: [&str; 3] = ["none", "hybrid", "ideal"];

/// How tables name a compensation of [`OBSERVERS`]: `nominal`, `NDOB`, `ideal`.
pub fn label(observer: &str) -> &str {
    match observer {
        "none" => "nominal",
        "hybrid" => "NDOB",
        other => other,
    }
}

/// One row of the tolerance table.
#[derive(Debug, Clone, Serialize)]
pub struct ToleranceRow {
    /// Controller time constant ε_c, s.
    pub eps_c: f64,
    /// The compensation (`observer.kind` of the scenario).
    pub observer: String,
    /// Largest backward (negative x) push magnitude survived, N.
    pub backward: f64,
    /// Largest forward push magnitude survived, N (capped at the search bound).
    pub forward: f64,
    /// What ended the weakest backward push that was not survived (`None`: the search bound
    /// was survived).
    pub backward_ended_by: Option<Ending>,
    /// The same forward.
    pub forward_ended_by: Option<Ending>,
    /// Simulations the bisection took.
    pub runs: usize,
    /// The backward pushes of a grid, if one was asked for ([`grid_check`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backward_grid: Option<GridCheck>,
    /// The same forward.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub forward_grid: Option<GridCheck>,
}

/// The verdicts on a grid of pushes in one direction: every `step` N from `step` to the
/// search bound.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GridCheck {
    /// The grid's spacing, N.
    pub step: f64,
    /// The smallest push of the grid not survived, N (`None`: all were).
    pub first_fall: Option<f64>,
    /// The largest push of the grid survived, N (`None`: none was).
    pub last_walk: Option<f64>,
    /// Pushes of the grid above the first fall that were survived (windows of survival; 0
    /// where survival is monotone on the grid).
    pub walks_above_first_fall: usize,
    /// Simulations it took.
    pub runs: usize,
}

/// How a run that was not survived ended: the fall rule and when.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ending {
    /// The push magnitude of that run, N (signed: negative is backward).
    pub force: f64,
    /// The fall rule, machine-readable (`stopped_walking`, `slipped`, `lift_off`, …: a
    /// [`Fall::kind`](crate::sim::Fall::kind)).
    pub kind: &'static str,
    /// The rule in words, with its numbers.
    pub reason: String,
    /// When, s.
    pub time: f64,
}

/// The largest push survived in one direction, and what ended the weakest push that was not.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PushLimit {
    /// Largest magnitude survived, N (the search bound if that was survived).
    pub limit: f64,
    /// Simulations the bisection took.
    pub runs: usize,
    /// How the run just above the limit ended (`None` if the search bound was survived).
    pub ended_by: Option<Ending>,
}

/// The scenario the bisection varies: the paper's, on `model` and `gait` (built-in names or
/// files), with no time series.
pub fn tolerance_scenario(
    model: &str,
    gait: &str,
    models: &ModelCache,
) -> Result<Scenario, ExperimentError> {
    let s = PaperSettings {
        model: model.into(),
        gait: gait.into(),
        output_rate: 0.0,
        ..PaperSettings::default()
    };
    Ok(s.scenario(models)?)
}

/// `base` with controller time constant `eps_c`, compensation `observer` (`"none"`,
/// `"ideal"` or an observer's name, with the base's observer settings) and its first
/// disturbance's magnitude `force` N.
pub fn variant(
    base: &Scenario,
    models: &ModelCache,
    eps_c: f64,
    observer: &str,
    force: f64,
) -> Result<Scenario, ExperimentError> {
    Ok(base.derive(
        |f| {
            f.controller.eps_c = eps_c;
            f.observer = f.observer.with_kind(observer);
            f.disturbances[0].profile.set_magnitude(force);
        },
        models,
    )?)
}

/// How the run of `base` (a [`tolerance_scenario`]) with controller time constant `eps_c`,
/// compensation `observer` (`"none"`, `"ideal"` or an observer's name, with the base's
/// observer settings) and the trapezoid push of `force` N ends: `None` if the robot walks
/// to the end, else the fall rule that ended it.
pub fn outcome(
    base: &Scenario,
    models: &ModelCache,
    eps_c: f64,
    observer: &str,
    force: f64,
) -> Result<Option<Ending>, ExperimentError> {
    let sc = variant(base, models, eps_c, observer, force)?;
    Ok(crate::with_model!(sc.model(), m => {
        let r = sc.run_stats(m)?.run;
        match r.fell {
            false => None,
            true => Some(Ending {
                force,
                kind: r.fall_kind.unwrap_or("fell"),
                reason: r.fall_reason.unwrap_or_else(|| "fell".into()),
                time: r.fall_time.unwrap_or(r.simulated_time),
            }),
        }
    }))
}

/// Does the robot walk to the end of `base` with these settings? ([`outcome`] is `None`.)
pub fn survives(
    base: &Scenario,
    models: &ModelCache,
    eps_c: f64,
    observer: &str,
    force: f64,
) -> Result<bool, ExperimentError> {
    Ok(outcome(base, models, eps_c, observer, force)?.is_none())
}

/// Largest push magnitude in `direction` (−1 backward, +1 forward) survived, to `tol` N,
/// searching up to `max` N, and how the weakest push not survived ended.
pub fn push_limit(
    base: &Scenario,
    models: &ModelCache,
    eps_c: f64,
    observer: &str,
    direction: f64,
    tol: f64,
    max: f64,
) -> Result<PushLimit, ExperimentError> {
    let outcome = |force| outcome(base, models, eps_c, observer, direction.signum() * force);
    let mut runs = 1;
    let mut ended_by = outcome(max)?;
    if ended_by.is_none() {
        return Ok(PushLimit {
            limit: max,
            runs,
            ended_by,
        });
    }
    let (mut lo, mut hi) = (0.0, max);
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        runs += 1;
        match outcome(mid)? {
            None => lo = mid,
            Some(e) => {
                hi = mid;
                ended_by = Some(e);
            }
        }
    }
    Ok(PushLimit {
        limit: lo,
        runs,
        ended_by,
    })
}

/// A grid's push, N, rounded to 1e-9 N (so that 0.1 × 117 is 11.7, not 11.700000000000001).
pub(crate) fn grid_push(push: f64) -> f64 {
    (push * 1e9).round() / 1e9
}

/// The largest number of pushes a grid check runs in one direction ([`grid_check`]).
pub const MAX_GRID_POINTS: usize = 2000;

/// Run every push of `step`, `2 step`, … up to `max` N in `direction` (−1 backward, +1
/// forward), on all cores, and report the first not survived and the largest survived.
pub fn grid_check(
    base: &Scenario,
    models: &ModelCache,
    eps_c: f64,
    observer: &str,
    direction: f64,
    step: f64,
    max: f64,
) -> Result<GridCheck, ExperimentError> {
    let n = ((max / step) + 1e-9).floor() as usize;
    let pushes: Vec<f64> = (1..=n).map(|k| grid_push(k as f64 * step)).collect();
    let walks = pushes
        .par_iter()
        .map(|&f| survives(base, models, eps_c, observer, direction.signum() * f))
        .collect::<Result<Vec<bool>, _>>()?;
    let first = walks.iter().position(|w| !w);
    Ok(GridCheck {
        step,
        first_fall: first.map(|i| pushes[i]),
        last_walk: walks.iter().rposition(|&w| w).map(|i| pushes[i]),
        walks_above_first_fall: first.map_or(0, |i| walks[i..].iter().filter(|&&w| w).count()),
        runs: n,
    })
}

/// Check a grid's spacing against the search bound `max`, in words naming the setting: positive,
/// at most `max`, and at most [`MAX_GRID_POINTS`] pushes a direction.
pub fn check_grid(step: f64, max: f64) -> Result<(), String> {
    if !(step > 0.0 && step <= max) {
        return Err(format!(
            "grid must be positive and at most max ({max} N): it is {step}"
        ));
    }
    if max / step > MAX_GRID_POINTS as f64 {
        return Err(format!(
            "grid {step} N up to max {max} N is {:.0} pushes a direction, more than {MAX_GRID_POINTS}: give a coarser grid or a smaller max",
            (max / step).floor()
        ));
    }
    Ok(())
}

/// Check a search's settings, in words naming the setting: every ε_c within
/// [`crate::limits::EPS_C`] (at least one), the tolerance positive and below the bound, the
/// bound at most [`crate::disturbance::MAX_DISTURBANCE`].
pub fn check_search(eps_cs: &[f64], tol: f64, max: f64) -> Result<(), String> {
    if eps_cs.is_empty() {
        return Err("eps_c: give at least one controller time constant".into());
    }
    for &e in eps_cs {
        crate::limits::EPS_C
            .check(e)
            .map_err(|m| format!("eps_c: {m}"))?;
    }
    let bound = crate::disturbance::MAX_DISTURBANCE;
    if !(tol > 0.0 && max > tol && max <= bound) {
        return Err(format!(
            "tol must be positive and below max, max at most {} N (tol {tol}, max {max})",
            crate::disturbance::num(bound)
        ));
    }
    Ok(())
}

/// The table for ε_c ∈ `eps_cs` and every compensation of [`OBSERVERS`], backward and
/// forward, on all cores (`models`: where the runs find the base's model and gait); with
/// `grid` (a spacing, N, checked by [`check_grid`]) each side's [`grid_check`] too.
pub fn tolerance_table(
    base: &Scenario,
    models: &ModelCache,
    eps_cs: &[f64],
    tol: f64,
    max: f64,
    grid: Option<f64>,
) -> Result<Vec<ToleranceRow>, ExperimentError> {
    let mut jobs = Vec::new();
    for &e in eps_cs {
        for o in OBSERVERS {
            jobs.push((e, o));
        }
    }
    let limits = jobs
        .iter()
        .flat_map(|&(e, o)| [(e, o, -1.0), (e, o, 1.0)])
        .collect::<Vec<_>>()
        .par_iter()
        .map(|&(e, o, d)| push_limit(base, models, e, o, d, tol, max))
        .collect::<Result<Vec<_>, _>>()?;
    let grids = match grid {
        None => vec![None; 2 * jobs.len()],
        Some(step) => (jobs.iter())
            .flat_map(|&(e, o)| [(e, o, -1.0), (e, o, 1.0)])
            .collect::<Vec<_>>()
            .par_iter()
            .map(|&(e, o, d)| grid_check(base, models, e, o, d, step, max).map(Some))
            .collect::<Result<Vec<_>, _>>()?,
    };
    Ok(jobs
        .iter()
        .zip(limits.chunks(2).zip(grids.chunks(2)))
        .map(|(&(eps_c, observer), (pair, grid))| ToleranceRow {
            eps_c,
            observer: observer.to_string(),
            backward: pair[0].limit,
            forward: pair[1].limit,
            backward_ended_by: pair[0].ended_by.clone(),
            forward_ended_by: pair[1].ended_by.clone(),
            runs: pair[0].runs + pair[1].runs,
            backward_grid: grid[0].clone(),
            forward_grid: grid[1].clone(),
        })
        .collect())
}
