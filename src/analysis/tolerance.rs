//! Push tolerance: the largest magnitude of the paper's trapezoidal hip push that a controller
//! survives (walks to the end of the 15 s run), found by bisection.

use super::paper::ExperimentError;
use crate::control::Controller;
use crate::disturbance::{Disturbance, Profile};
use crate::gait::{analyze, Gait};
use crate::model::Model;
use crate::observer::{nu2_over_gait, JumpMap, Ndob};
use crate::sim::{simulate_loop, Compensation, LoopConfig, SimSettings};
use rayon::prelude::*;
use serde::Serialize;

/// Which compensation a tolerance is computed for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// The nominal HZD controller alone.
    Nominal,
    /// NDOB with ε = 0.1 and the paper's jump map.
    Ndob,
    /// `u = u_n − Π_d d` with the true disturbance.
    Ideal,
}

/// One row of the tolerance table.
#[derive(Debug, Clone, Serialize)]
pub struct ToleranceRow {
    /// Controller time constant ε_c, s.
    pub eps_c: f64,
    /// The controller.
    pub scheme: Scheme,
    /// Largest backward (negative x) push magnitude survived, N.
    pub backward: f64,
    /// Largest forward push magnitude survived, N (capped at the search bound).
    pub forward: f64,
    /// Simulations the bisection took.
    pub runs: usize,
}

/// Does the robot walk to the end of the run under the trapezoid push of `force` N?
pub fn survives<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    eps_c: f64,
    scheme: Scheme,
    force: f64,
) -> Result<bool, ExperimentError> {
    let zd = analyze(model, gait, 0.0)?;
    let ctrl = Controller::from_time_constant(eps_c)
        .map_err(|e| ExperimentError::Setting(e.to_string()))?;
    let compensation = match scheme {
        Scheme::Nominal => Compensation::None,
        Scheme::Ndob => {
            Compensation::Ndob(Ndob::new(0.1, nu2_over_gait(model, gait), JumpMap::Paper)?)
        }
        Scheme::Ideal => Compensation::Ideal,
    };
    let hip = model.frames[model.hip].name.clone();
    let cfg = LoopConfig {
        plant: None,
        noise: None,
        compensation,
        disturbances: vec![Disturbance::horizontal_force(
            model,
            &hip,
            Profile::paper_push(force),
        )?],
    };
    let s = SimSettings {
        duration: 15.0,
        output_rate: 0.0,
        ..SimSettings::default()
    };
    let r = simulate_loop(
        model,
        gait,
        &ctrl,
        &cfg,
        &zd.orbit_start().0,
        &zd.orbit_start().1,
        &s,
        zd.step_time,
    );
    Ok(!r.fell)
}

/// Largest push magnitude in `direction` (−1 backward, +1 forward) survived, to `tol` N, searching
/// up to `max` N. Returns (limit, runs).
pub fn push_limit<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    eps_c: f64,
    scheme: Scheme,
    direction: f64,
    tol: f64,
    max: f64,
) -> Result<(f64, usize), ExperimentError> {
    let mut runs = 1;
    if survives(model, gait, eps_c, scheme, direction.signum() * max)? {
        return Ok((max, runs));
    }
    let (mut lo, mut hi) = (0.0, max);
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        runs += 1;
        if survives(model, gait, eps_c, scheme, direction.signum() * mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok((lo, runs))
}

/// The table for ε_c ∈ `eps_cs` and every scheme, backward and forward, on two threads.
pub fn tolerance_table<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    eps_cs: &[f64],
    tol: f64,
    max: f64,
) -> Result<Vec<ToleranceRow>, ExperimentError> {
    let mut jobs = Vec::new();
    for &e in eps_cs {
        for s in [Scheme::Nominal, Scheme::Ndob, Scheme::Ideal] {
            for d in [-1.0, 1.0] {
                jobs.push((e, s, d));
            }
        }
    }
    let results: Vec<_> = jobs
        .par_iter()
        .map(|&(e, s, d)| push_limit(model, gait, e, s, d, tol, max))
        .collect();
    let mut rows = Vec::new();
    for (k, pair) in results.chunks(2).enumerate() {
        let (e, s, _) = jobs[2 * k];
        let (b, rb) = pair[0]
            .as_ref()
            .map_err(|e| ExperimentError::Setting(e.to_string()))?;
        let (f, rf) = pair[1]
            .as_ref()
            .map_err(|e| ExperimentError::Setting(e.to_string()))?;
        rows.push(ToleranceRow {
            eps_c: e,
            scheme: s,
            backward: *b,
            forward: *f,
            runs: rb + rf,
        });
    }
    Ok(rows)
}
