//! The full-order Poincaré map of the closed-loop hybrid system, taken from one post-impact
//! state to the next, its fixed point (Newton) and the eigenvalues of its Jacobian.
//!
//! A perturbation along the flow reaches the same next impact, so one eigenvalue of this
//! 2N×2N Jacobian is ≈ 0 (the time-shift direction); the remaining 2N−1 are those of the
//! Poincaré map on the switching surface. For high controller gain the dominant one tends to
//! δ²_zero (the restricted map).

use crate::control::Controller;
use crate::gait::{Gait, ZeroDynamics};
use crate::model::{Model, VecN};
use crate::sim::ode::Tolerances;
use crate::sim::Fall;
use crate::sim::{simulate_from, LoopConfig, SimResult, SimSettings, Start};
use nalgebra::{Complex, DMatrix, DVector};
use thiserror::Error;

/// Why the Poincaré map could not be analysed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PoincareError {
    /// A step from a state near the fixed point ended in a fall.
    #[error("{0}")]
    Fell(Fall),
    /// A step from a state near the fixed point did not reach the switching surface.
    #[error("no impact within four step times")]
    NoImpact,
    /// Newton's iteration met a singular `DP − I`.
    #[error("DP − I is singular")]
    Singular,
}

/// Fixed point and linearisation of the full-order Poincaré map.
#[derive(Debug, Clone)]
pub struct PoincareAnalysis {
    /// Post-impact fixed point `[q⁺; q̇⁺]`.
    pub fixed_point: Vec<f64>,
    /// `‖P(x*) − x*‖∞` after Newton.
    pub residual: f64,
    /// Newton iterations to the fixed point.
    pub newton_iterations: usize,
    /// Eigenvalues of DP, largest magnitude first.
    pub eigenvalues: Vec<Complex<f64>>,
}

impl PoincareAnalysis {
    /// Largest eigenvalue magnitude.
    pub fn spectral_radius(&self) -> f64 {
        self.eigenvalues
            .first()
            .map(|e| e.norm())
            .unwrap_or(f64::NAN)
    }
}

/// The post-impact state `[q⁺; q̇⁺]` of the zero-dynamics orbit: the closed loop's fixed
/// point when the outputs are zero, and the Newton start.
pub fn orbit_state<const N: usize>(zd: &ZeroDynamics<N>) -> Vec<f64> {
    let (q, qd) = zd.orbit_start();
    q.iter().chain(qd.iter()).copied().collect()
}

/// One step of the closed loop from a post-impact state to the next post-impact state.
pub fn step_map<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    ctrl: &Controller,
    x: &[f64],
    step_time: f64,
    tol: Tolerances,
) -> Result<Vec<f64>, PoincareError> {
    let q = VecN::<N>::from_column_slice(&x[..N]);
    let qd = VecN::<N>::from_column_slice(&x[N..]);
    let start = Start {
        q0: &q,
        qd0: &qd,
        dhat0: None,
    };
    let cfg = LoopConfig::default();
    let r = one_step(model, gait, ctrl, &cfg, start, step_time, tol)?;
    Ok(r.final_q.iter().chain(r.final_qd.iter()).copied().collect())
}

/// The run of one step under `cfg` from `start` (at most 4 step times): `Err` if it falls or
/// meets no impact.
pub(crate) fn one_step<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    ctrl: &Controller,
    cfg: &LoopConfig<N>,
    start: Start<N>,
    step_time: f64,
    tol: Tolerances,
) -> Result<SimResult<N>, PoincareError> {
    let settings = SimSettings {
        duration: 4.0 * step_time,
        tol,
        output_rate: 0.0,
        stop_after_steps: Some(1),
        ..SimSettings::default()
    };
    let r = simulate_from(model, gait, ctrl, cfg, start, &settings, step_time);
    if let Some(f) = r.fall {
        return Err(PoincareError::Fell(f));
    }
    if r.steps != 1 {
        return Err(PoincareError::NoImpact);
    }
    Ok(r)
}

/// Newton on `P(x) = x` from `x0`, then the eigenvalues of DP by central differences.
pub fn analyze_poincare<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    ctrl: &Controller,
    x0: &[f64],
    step_time: f64,
) -> Result<PoincareAnalysis, PoincareError> {
    let tol = map_tolerances();
    fixed_point_spectrum(x0, |x| step_map(model, gait, ctrl, x, step_time, tol)).map(|(p, _)| p)
}

/// The tolerances every step of a Poincaré map is simulated at (tight: the Jacobian is taken
/// by central differences of 1e-6).
pub(crate) fn map_tolerances() -> Tolerances {
    Tolerances {
        rtol: 1e-11,
        atol: 1e-13,
        ..Tolerances::default()
    }
}

/// Newton on `P(x) = x` from `x0` (at most five iterations, to `‖P(x) − x‖∞ < 1e-11`), then
/// the eigenvalues of DP by central differences (step `1e-6 (1 + |x_k|)`), and DP itself.
pub(crate) fn fixed_point_spectrum(
    x0: &[f64],
    map: impl Fn(&[f64]) -> Result<Vec<f64>, PoincareError>,
) -> Result<(PoincareAnalysis, DMatrix<f64>), PoincareError> {
    let n = x0.len();
    let jac = |x: &[f64]| -> Result<DMatrix<f64>, PoincareError> {
        let mut j = DMatrix::<f64>::zeros(n, n);
        for k in 0..n {
            let h = 1e-6 * (1.0 + x[k].abs());
            let mut xp = x.to_vec();
            xp[k] += h;
            let mut xm = x.to_vec();
            xm[k] -= h;
            let (fp, fm) = (map(&xp)?, map(&xm)?);
            for r in 0..n {
                j[(r, k)] = (fp[r] - fm[r]) / (2.0 * h);
            }
        }
        Ok(j)
    };
    let mut x = x0.to_vec();
    let mut residual = f64::INFINITY;
    let mut iterations = 0;
    let mut dp = jac(&x)?;
    for _ in 0..5 {
        let px = map(&x)?;
        let r = DVector::from_iterator(n, px.iter().zip(&x).map(|(a, b)| a - b));
        residual = r.amax();
        if residual < 1e-11 {
            break;
        }
        iterations += 1;
        let a = &dp - DMatrix::<f64>::identity(n, n);
        let dx = a.lu().solve(&(-r)).ok_or(PoincareError::Singular)?;
        for (xi, d) in x.iter_mut().zip(dx.iter()) {
            *xi += d;
        }
        dp = jac(&x)?;
    }
    let eigenvalues = sorted_eigenvalues(&dp);
    let analysis = PoincareAnalysis {
        fixed_point: x,
        residual,
        newton_iterations: iterations,
        eigenvalues,
    };
    Ok((analysis, dp))
}

/// The eigenvalues of a square matrix, largest magnitude first.
pub(crate) fn sorted_eigenvalues(m: &DMatrix<f64>) -> Vec<Complex<f64>> {
    let mut eig: Vec<Complex<f64>> = m.complex_eigenvalues().iter().copied().collect();
    eig.sort_by(|a, b| {
        b.norm()
            .partial_cmp(&a.norm())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    eig
}

/// The closed loop's stability at one controller time constant: the full-order Poincaré map's
/// spectral radius there and, when it is ≥ 1, the stable range of ε_c below it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ClosedLoopStability {
    /// The controller time constant ε_c, s.
    pub eps_c: f64,
    /// The full-order map's spectral radius (`None`: a step near the orbit fell, or its
    /// linearisation failed; see `error`).
    pub spectral_radius: Option<f64>,
    /// Spectral radius < 1.
    pub stable: bool,
    /// When unstable: the largest ε_c below at which the closed loop is stable, s (bisected to
    /// 2 %; `None` if none down to 1/64 of `eps_c`).
    pub stable_eps_c_below: Option<f64>,
}

impl ClosedLoopStability {
    /// One line for a report: "stable (spectral radius 0.53)" or "UNSTABLE … stable for ε_c up
    /// to …".
    pub fn words(&self) -> String {
        let radius = self
            .spectral_radius
            .map_or("a step near the orbit falls".to_string(), |r| {
                format!("spectral radius {r:.4}")
            });
        if self.stable {
            return format!("stable at ε_c = {} s ({radius})", self.eps_c);
        }
        let range = match self.stable_eps_c_below {
            Some(e) => format!("it is stable for ε_c up to {e:.4} s"),
            None => format!("no ε_c down to {:.4} s makes it stable", self.eps_c / 64.0),
        };
        format!(
            "UNSTABLE at ε_c = {} s ({radius}{}): it leaves this orbit, so the robot cannot walk this gait with this controller; {range}",
            self.eps_c,
            if self.spectral_radius.is_some() { " ≥ 1" } else { "" }
        )
    }
}

/// Why a gait's closed-loop stability could not be computed.
#[derive(Debug, Error)]
pub enum ClosedLoopError {
    /// The gait's zero dynamics.
    #[error(transparent)]
    Gait(#[from] crate::gait::GaitError),
    /// The controller's time constant.
    #[error(transparent)]
    Control(#[from] crate::control::ControlError),
}

/// The closed loop's stability on `gait` at `eps_c` ([`closed_loop_stability`] on its zero
/// dynamics; `None` when the gait has no periodic orbit).
pub fn closed_loop_of<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    eps_c: f64,
) -> Result<Option<ClosedLoopStability>, ClosedLoopError> {
    let zd = crate::gait::analyze(model, gait, 0.0)?;
    if !zd.exists {
        return Ok(None);
    }
    Ok(Some(closed_loop_stability(model, gait, &zd, eps_c)?))
}

/// The closed loop's stability on the gait's orbit at `eps_c` (the full-order Poincaré map,
/// 4N+1 steps, and when unstable the bisection of [`stable_eps_c_limit`]). `Err` only for an
/// `eps_c` outside its range.
pub fn closed_loop_stability<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    zd: &ZeroDynamics<N>,
    eps_c: f64,
) -> Result<ClosedLoopStability, crate::control::ControlError> {
    let ctrl = Controller::from_time_constant(eps_c)?;
    let radius = analyze_poincare(model, gait, &ctrl, &orbit_state(zd), zd.step_time)
        .ok()
        .map(|p| p.spectral_radius());
    let stable = radius.is_some_and(|r| r < 1.0);
    Ok(ClosedLoopStability {
        eps_c,
        spectral_radius: radius,
        stable,
        stable_eps_c_below: if stable {
            None
        } else {
            stable_eps_c_limit(model, gait, zd, eps_c)
        },
    })
}

/// The largest controller time constant ε_c (s) below `unstable` at which the closed loop's
/// full-order Poincaré map is stable (spectral radius < 1): from `unstable` halved until stable
/// (at most six times: as ε_c → 0 the radius tends to δ²_zero), then bisected to 2 %. `None`
/// if no ε_c down to `unstable`/64 is stable, or the map cannot be analysed there (a fall near
/// the orbit counts as unstable).
pub fn stable_eps_c_limit<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    zd: &ZeroDynamics<N>,
    unstable: f64,
) -> Option<f64> {
    let stable = |eps: f64| {
        let Ok(ctrl) = Controller::from_time_constant(eps) else {
            return false;
        };
        analyze_poincare(model, gait, &ctrl, &orbit_state(zd), zd.step_time)
            .is_ok_and(|p| p.spectral_radius() < 1.0)
    };
    largest_stable_below(unstable, stable)
}

/// The largest value below `unstable` at which `stable` holds: halved from `unstable` until
/// stable (at most six times), then bisected to 2 %. `None` if none down to `unstable`/64.
pub(crate) fn largest_stable_below(unstable: f64, stable: impl Fn(f64) -> bool) -> Option<f64> {
    let mut hi = unstable;
    for _ in 0..6 {
        let e = hi / 2.0;
        if stable(e) {
            return Some(bisect(e, hi, stable));
        }
        hi = e;
    }
    None
}

/// Bisection (geometric) between a stable `good` and an unstable `bad`, either above the
/// other, to a ratio of 1.02: the stable end.
pub(crate) fn bisect(mut good: f64, mut bad: f64, stable: impl Fn(f64) -> bool) -> f64 {
    while (bad / good).max(good / bad) > 1.02 {
        let mid = (good * bad).sqrt();
        if stable(mid) {
            good = mid;
        } else {
            bad = mid;
        }
    }
    good
}
