//! Proposition 6 numerically: the full-order Poincaré map of the robot and its disturbance
//! observer together, from the state `[q⁺; q̇⁺; d̂⁺]` just after one impact to the next, its
//! spectral radius against the observer's ε and the controller's ε_c, and ε*, the largest ε at
//! which the extended orbit `O × {0}` (36) is exponentially stable.
//!
//! Without a disturbance (Proposition 6's case) the orbit's estimate is `d̂ = 0`. The map is
//! taken by central differences on all 3N coordinates, the estimate's included, with no use
//! of the structure the theory predicts; its Jacobian's blocks are reported so that the
//! prediction can be checked: on an exact model with the paper's jump map (30) the estimate's
//! rate `−X⁻¹M⁻¹(q) d̂` vanishes with `d̂`, so the estimate's row of the Jacobian is zero in the
//! robot's columns (`coupling` ≈ 0) and its own block is the transition matrix of
//! `ė = −X⁻¹M⁻¹(q(t)) e` over a step, whose eigenvalues lie inside the unit circle at every ε
//! because `M⁻¹` is positive definite (`d/dt ‖e‖² = −2 eᵀX⁻¹M⁻¹e < 0`). Proposition 6's ε* is
//! then infinite; the observer's block says how fast the estimate converges, a factor per
//! step. Model error, a sampled observer or another jump map break that structure: the same
//! map measures ε* there.

use super::poincare::{
    bisect, fixed_point_spectrum, largest_stable_below, map_tolerances, one_step, orbit_state,
    sorted_eigenvalues, PoincareAnalysis, PoincareError,
};
use crate::control::Controller;
use crate::gait::{Gait, ZeroDynamics};
use crate::model::{Model, VecN};
use crate::observer::{nu2_over_gait, JumpMap, Ndob};
use crate::sim::ode::Tolerances;
use crate::sim::{Compensation, LoopConfig, Start};
use nalgebra::DMatrix;

/// The largest ε the search for ε* tries, s (1000 × the paper's 0.1 s: an observer that slow
/// corrects a step's error by well under 1 %).
pub const EPS_SEARCH_CAP: f64 = 100.0;

/// The extended map's fixed point and linearisation at one (ε, ε_c).
#[derive(Debug, Clone)]
pub struct ExtendedAnalysis {
    /// The map: fixed point `[q⁺; q̇⁺; d̂⁺]`, Newton's residual and the 3N eigenvalues.
    pub map: PoincareAnalysis,
    /// The spectral radius of the estimate's own block `∂d̂⁺/∂d̂`.
    pub observer_radius: f64,
    /// `max |∂d̂⁺/∂(q, q̇)|`: how much the next estimate depends on the robot's state at the
    /// fixed point (0 when the estimate does not see the robot's error).
    pub coupling: f64,
    /// The map's Jacobian at the fixed point (3N × 3N; rows and columns `[q; q̇; d̂]`).
    pub jacobian: DMatrix<f64>,
}

impl ExtendedAnalysis {
    /// Largest eigenvalue magnitude of the extended map.
    pub fn spectral_radius(&self) -> f64 {
        self.map.spectral_radius()
    }
}

/// One step of the robot and its observer from `[q⁺; q̇⁺; d̂⁺]` to the next post-impact
/// `[q⁺; q̇⁺; d̂⁺]`, under `cfg` (its compensation must be a continuous observer).
pub fn extended_step_map<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    ctrl: &Controller,
    cfg: &LoopConfig<N>,
    x: &[f64],
    step_time: f64,
    tol: Tolerances,
) -> Result<Vec<f64>, PoincareError> {
    let q = VecN::<N>::from_column_slice(&x[..N]);
    let qd = VecN::<N>::from_column_slice(&x[N..2 * N]);
    let dhat = VecN::<N>::from_column_slice(&x[2 * N..3 * N]);
    let start = Start {
        q0: &q,
        qd0: &qd,
        dhat0: Some(&dhat),
    };
    let r = one_step(model, gait, ctrl, cfg, start, step_time, tol)?;
    let dhat = r.final_dhat.ok_or(PoincareError::NoImpact)?;
    Ok([r.final_q.as_slice(), r.final_qd.as_slice(), dhat.as_slice()].concat())
}

/// Newton on the extended map from `x0` (3N: the orbit's state and an estimate), then its
/// eigenvalues and blocks by central differences.
pub fn analyze_extended<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    ctrl: &Controller,
    cfg: &LoopConfig<N>,
    x0: &[f64],
    step_time: f64,
) -> Result<ExtendedAnalysis, PoincareError> {
    let tol = map_tolerances();
    let (map, dp) = fixed_point_spectrum(x0, |x| {
        extended_step_map(model, gait, ctrl, cfg, x, step_time, tol)
    })?;
    let (n, o) = (2 * N, N);
    let block: DMatrix<f64> = dp.view((n, n), (o, o)).into_owned();
    let observer_radius = sorted_eigenvalues(&block)
        .first()
        .map_or(f64::NAN, |e| e.norm());
    let coupling = dp.view((n, 0), (o, n)).amax();
    Ok(ExtendedAnalysis {
        map,
        observer_radius,
        coupling,
        jacobian: dp,
    })
}

/// One end of the range of ε at which the extended orbit is stable.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "kind", content = "eps", rename_all = "snake_case")]
pub enum Edge {
    /// Stable here and not just beyond (bisected to 2 %), s.
    Found(f64),
    /// Stable at every ε tried as far as this one, s: the search stopped there.
    Beyond(f64),
}

impl Edge {
    /// The ε of the edge, s.
    pub fn eps(&self) -> f64 {
        match *self {
            Edge::Found(e) | Edge::Beyond(e) => e,
        }
    }
}

/// The range of ε about the one asked for at which the extended orbit is stable.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StableRange {
    /// The smallest ε found stable (searched down to 1/1000 of the one asked for).
    pub low: Edge,
    /// The largest, Proposition 6's ε* (searched up to [`EPS_SEARCH_CAP`]).
    pub high: Edge,
}

impl StableRange {
    /// In words, for a report: "stable for ε from 1e-4 s (as far down as tried) to ε* = 3.1 s".
    pub fn words(&self) -> String {
        let low = match self.low {
            Edge::Found(e) => format!("{} s", seconds(e)),
            Edge::Beyond(e) => format!("{} s (as far down as tried)", seconds(e)),
        };
        let high = match self.high {
            Edge::Found(e) => format!("ε* = {} s", seconds(e)),
            Edge::Beyond(e) => {
                let e = seconds(e);
                format!("{e} s (as far up as tried: ε* ≥ {e} s)")
            }
        };
        format!("stable for ε from {low} to {high}")
    }
}

/// A time for a report: four decimals from 1 ms up, three significant digits below.
fn seconds(e: f64) -> String {
    if e >= 1e-3 {
        let s = format!("{e:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{e:.2e}")
    }
}

/// The extended orbit's stability at one (ε, ε_c) and the stable ranges around it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ObserverStability {
    /// The NDOB's ε, s.
    pub eps: f64,
    /// Its ν2 (over the gait's constraint surface).
    pub nu2: f64,
    /// Its jump map.
    pub jump: JumpMap,
    /// The controller's ε_c, s.
    pub eps_c: f64,
    /// The extended map's spectral radius (`None`: a step near the orbit fell, or its
    /// linearisation failed).
    pub spectral_radius: Option<f64>,
    /// The estimate's own block's spectral radius: the factor per step by which the estimate's
    /// error shrinks near the orbit.
    pub observer_radius: Option<f64>,
    /// `max |∂d̂⁺/∂(q, q̇)|` at the fixed point.
    pub coupling: Option<f64>,
    /// `‖d̂‖∞` at the fixed point, N·m: 0 on the extended orbit `O × {0}`; a jump map that does
    /// not keep `d̂⁺ = d̂⁻` shifts the fixed point away from it.
    pub fixed_estimate: Option<f64>,
    /// Spectral radius < 1.
    pub stable: bool,
    /// The range of ε at this ε_c with a stable extended orbit (`None`: none found from 1/64
    /// to 64 × ε).
    pub eps_range: Option<StableRange>,
    /// When no ε makes it stable at this ε_c: the largest ε_c below at which the extended
    /// orbit is stable at this ε, s (bisected to 2 %; `None` if none down to 1/64).
    pub stable_eps_c_below: Option<f64>,
}

impl ObserverStability {
    /// One line for a report.
    pub fn words(&self) -> String {
        let head = format!(
            "with the hybrid NDOB (ε = {} s, jump map {}) the extended orbit",
            self.eps,
            self.jump.name()
        );
        let state = match (self.spectral_radius, self.stable) {
            (None, _) => "is UNSTABLE (a step near it falls)".to_string(),
            (Some(r), true) => format!(
                "is stable (spectral radius {r:.4}; the estimate's error shrinks by {:.3e} a step)",
                self.observer_radius.unwrap_or(f64::NAN)
            ),
            (Some(r), false) => format!("is UNSTABLE (spectral radius {r:.4} ≥ 1)"),
        };
        let shifted = match self.fixed_estimate {
            Some(d) if d > 1e-6 => format!(
                " about a fixed point with ‖d̂‖∞ = {d:.3} N·m, not the orbit O × {{0}} (this jump map does not keep d̂⁺ = d̂⁻)"
            ),
            _ => String::new(),
        };
        let range = match (&self.eps_range, self.stable_eps_c_below) {
            (Some(r), _) => r.words(),
            (None, Some(e)) => format!(
                "no ε from {} to {} s makes it stable; at this ε it is stable for ε_c up to {} s",
                seconds(self.eps / 64.0),
                seconds(self.eps * 64.0),
                seconds(e)
            ),
            (None, None) => format!(
                "no ε from {} to {} s, nor any ε_c down to {} s, makes it stable",
                seconds(self.eps / 64.0),
                seconds(self.eps * 64.0),
                seconds(self.eps_c / 64.0)
            ),
        };
        format!("{head} {state}{shifted}; {range}")
    }
}

/// The extended map of the robot under the hybrid NDOB (ε, ν2, `jump`) with no disturbance,
/// at one (ε, ε_c), from the orbit with `d̂ = 0`.
fn at<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    zd: &ZeroDynamics<N>,
    ndob: (f64, JumpMap),
    eps: f64,
    eps_c: f64,
) -> Option<ExtendedAnalysis> {
    let ctrl = Controller::from_time_constant(eps_c).ok()?;
    let ndob = Ndob::new(eps, ndob.0, ndob.1).ok()?;
    let cfg = LoopConfig::new(Compensation::Ndob(ndob), None);
    let mut x0 = orbit_state(zd);
    x0.extend(std::iter::repeat_n(0.0, N));
    analyze_extended(model, gait, &ctrl, &cfg, &x0, zd.step_time).ok()
}

/// Proposition 6 numerically on `gait`'s orbit, for the hybrid NDOB at ε with `jump` and
/// the controller at ε_c: the extended map there; the range of ε with a stable extended
/// orbit (from ε by factors of 10 down to ε/1000 and up to [`EPS_SEARCH_CAP`], edges bisected
/// to 2 %; when ε itself is unstable, from the nearest stable ε among ε·2^±k, k ≤ 6); and when
/// no ε is stable, the stable ε_c below.
pub fn observer_stability<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    zd: &ZeroDynamics<N>,
    eps: f64,
    jump: JumpMap,
    eps_c: f64,
) -> ObserverStability {
    let nu2 = nu2_over_gait(model, gait);
    let here = at(model, gait, zd, (nu2, jump), eps, eps_c);
    let radius = here.as_ref().map(|a| a.spectral_radius());
    let stable = radius.is_some_and(|r| r < 1.0);
    let stable_at = |e: f64, ec: f64| {
        at(model, gait, zd, (nu2, jump), e, ec).is_some_and(|a| a.spectral_radius() < 1.0)
    };
    let (floor, cap) = (eps / 1000.0, EPS_SEARCH_CAP.max(eps));
    let by_eps = |e: f64| stable_at(e, eps_c);
    let eps_range = if stable {
        Some(StableRange {
            low: scan(eps, floor, 0.1, by_eps),
            high: scan(eps, cap, 10.0, by_eps),
        })
    } else {
        let mut tries = (1..=6).flat_map(|k| [eps / 2f64.powi(k), eps * 2f64.powi(k)]);
        tries.find(|&e| by_eps(e)).map(|s| {
            if s < eps {
                StableRange {
                    low: scan(s, floor, 0.1, by_eps),
                    high: Edge::Found(bisect(s, 2.0 * s, by_eps)),
                }
            } else {
                StableRange {
                    low: Edge::Found(bisect(s, 0.5 * s, by_eps)),
                    high: scan(s, cap, 10.0, by_eps),
                }
            }
        })
    };
    ObserverStability {
        eps,
        nu2,
        jump,
        eps_c,
        spectral_radius: radius,
        observer_radius: here.as_ref().map(|a| a.observer_radius),
        coupling: here.as_ref().map(|a| a.coupling),
        fixed_estimate: (here.as_ref()).map(|a| {
            let d = &a.map.fixed_point[2 * N..];
            d.iter().fold(0.0, |m: f64, v| m.max(v.abs()))
        }),
        stable,
        stable_eps_c_below: match eps_range {
            None => largest_stable_below(eps_c, |ec| stable_at(eps, ec)),
            Some(_) => None,
        },
        eps_range,
    }
}

/// From a stable `from`, by `factor` towards `limit` until a value is unstable (then the edge
/// bisected between the two) or `limit` is reached (stable at every value tried).
fn scan(from: f64, limit: f64, factor: f64, stable: impl Fn(f64) -> bool) -> Edge {
    let mut last = from;
    loop {
        let next = if factor > 1.0 {
            (last * factor).min(limit)
        } else {
            (last * factor).max(limit)
        };
        if next == last {
            return Edge::Beyond(last);
        }
        if !stable(next) {
            return Edge::Found(bisect(last, next, stable));
        }
        last = next;
    }
}
