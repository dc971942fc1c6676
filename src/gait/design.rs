//! Gait design by nonlinear programming (SLSQP, pure Rust) over the free Bézier coefficients
//! and θ⁻, with every constraint of a walking gait evaluated on the zero-dynamics orbit.
//!
//! Parametrisation: α₂…α_M of every output are free except one entry of α_M, which is solved
//! so that the swing foot touches the ground at q⁻ (the output that moves the foot most);
//! θ⁻ is free; θ⁺, α₀, α₁ follow from hybrid invariance. Gradients are forward differences.

use super::metrics::{default_knees, metrics, GaitMetrics};
use super::zero_dynamics::PANELS;
use super::{analyze_on_grid, impose_invariance, Gait, GaitError};
use crate::model::{swing_foot, Data, Model};
use serde::Serialize;
use std::cell::RefCell;
use std::rc::Rc;

/// What the designed gait must satisfy.
#[derive(Debug, Clone, Serialize)]
pub struct DesignSettings {
    /// Target average speed (m/s); the result is within ±0.2 %.
    pub speed: f64,
    /// Required swing-foot clearance at mid-step (m), `mid · sin(π s)` along the step.
    pub mid_clearance: f64,
    /// Require the swing foot to clear the ground (off for straight-legged walkers such as the
    /// three-link model, whose swing foot must pass the ground at mid-step, as in the literature).
    pub require_clearance: bool,
    /// Knees stay bent by at least this much (rad).
    pub knee_margin: f64,
    /// Smallest stance normal force as a fraction of the weight.
    pub min_normal_fraction: f64,
    /// Friction use at most this fraction of μ (during the step and at impact).
    pub friction_fraction: f64,
    /// If set: a periodic orbit must exist under this sustained backward hip push (N).
    pub min_sustained_push: Option<f64>,
    /// Simpson panels of the θ grid in the loop (the result is checked on the fine grid).
    pub panels: usize,
    /// Most SLSQP iterations.
    pub max_evaluations: usize,
}

impl Default for DesignSettings {
    fn default() -> Self {
        DesignSettings {
            speed: 0.75,
            mid_clearance: 0.04,
            require_clearance: true,
            knee_margin: 0.05,
            min_normal_fraction: 0.1,
            friction_fraction: 0.9,
            min_sustained_push: None,
            panels: 40,
            max_evaluations: 300,
        }
    }
}

impl DesignSettings {
    /// Check every setting against its range ([`crate::limits`]; the command line and Python
    /// pass theirs through here).
    pub fn check(&self) -> Result<(), GaitError> {
        use crate::limits::{self, Limit};
        let fractions = |what| Limit {
            what,
            min: 0.0,
            min_allowed: false,
            max: 1.0,
            max_allowed: true,
        };
        let checks: [(&'static str, f64, Limit); 6] = [
            ("speed", self.speed, limits::SPEED),
            ("mid_clearance", self.mid_clearance, limits::CLEARANCE),
            ("knee_margin", self.knee_margin, limits::KNEE_MARGIN),
            (
                "friction_fraction",
                self.friction_fraction,
                fractions("the fraction of μ friction may use"),
            ),
            (
                "min_normal_fraction",
                self.min_normal_fraction,
                Limit {
                    min_allowed: true,
                    max_allowed: false,
                    ..fractions("the smallest normal force as a fraction of the weight")
                },
            ),
            (
                "min_sustained_push",
                self.min_sustained_push.unwrap_or(0.0),
                limits::FORCE,
            ),
        ];
        for (setting, v, limit) in checks {
            limit
                .check(v)
                .map_err(|message| GaitError::Setting { setting, message })?;
        }
        Ok(())
    }
}

/// A designed gait and how the design went.
#[derive(Debug, Clone)]
pub struct DesignResult<const N: usize> {
    /// The designed gait.
    pub gait: Gait<N>,
    /// Its orbit metrics.
    pub metrics: GaitMetrics,
    /// SLSQP's final status, in words.
    pub status: String,
    /// Constraint violations on the fine grid, in words (empty if the gait is feasible).
    pub violations: Vec<String>,
    /// Objective evaluations used.
    pub evaluations: usize,
}

struct Problem<'a, const N: usize> {
    model: &'a Model<N>,
    start: Gait<N>,
    settings: DesignSettings,
    knees: Vec<(usize, f64)>,
    /// (output, coefficient) of each free variable; θ⁻ is the last variable.
    free: Vec<(usize, usize)>,
    touchdown: usize,
    data: Data<N>,
    cache_x: Vec<f64>,
    cache_f: Vec<f64>,
    cache_grad_x: Vec<f64>,
    cache_jac: Vec<Vec<f64>>,
    evaluations: usize,
    /// Cost of every feasible point SLSQP evaluated (not the gradients' points), in order.
    feasible_costs: Vec<f64>,
}

const N_CONS: usize = 12;

impl<const N: usize> Problem<'_, N> {
    fn gait_of(&mut self, x: &[f64]) -> Result<Gait<N>, GaitError> {
        let mut g = self.start.clone();
        for (v, &(i, k)) in x.iter().zip(&self.free) {
            g.coeffs[k][i] = *v;
        }
        g.theta_minus = *x.last().unwrap();
        let m = g.degree();
        // Put the swing foot on the ground at q⁻ by moving α_M[touchdown].
        for _ in 0..30 {
            let mut end = g.coeffs[m];
            end[N - 1] = g.theta_minus;
            let q = g.t_inv * end;
            let h = swing_foot(self.model, &mut self.data, &q)[1];
            if h.abs() < 1e-13 {
                break;
            }
            let e = 1e-7;
            end[self.touchdown] += e;
            let h2 = swing_foot(self.model, &mut self.data, &(g.t_inv * end))[1];
            let d = (h2 - h) / e;
            if d.abs() < 1e-9 {
                return Err(GaitError::Numerical(
                    "the swing foot cannot reach the ground".into(),
                ));
            }
            g.coeffs[m][self.touchdown] -= h / d;
        }
        impose_invariance(self.model, &mut g)?;
        Ok(g)
    }

    /// Objective and constraints (≤ 0) at x.
    fn eval(&mut self, x: &[f64]) -> Vec<f64> {
        self.evaluations += 1;
        let mut out = vec![1.0; N_CONS + 1];
        out[0] = 1e3;
        let Ok(g) = self.gait_of(x) else { return out };
        let Ok(zd) = analyze_on_grid(self.model, &g, 0.0, self.settings.panels) else {
            return out;
        };
        let s = &self.settings;
        let margin = zd.delta2 * zd.zeta_star - zd.v_max;
        out[1] = if margin.is_finite() {
            (5.0 - margin) / 50.0
        } else {
            10.0
        };
        out[2] = zd.delta2 - 0.98;
        out[3] = 0.02 - zd.delta2;
        if let Some(f) = s.min_sustained_push {
            out[12] = match analyze_on_grid(self.model, &g, -f.abs(), s.panels) {
                Ok(p) => {
                    let m = p.delta2 * p.zeta_star - p.v_max;
                    if m.is_finite() {
                        (2.0 - m) / 50.0
                    } else {
                        10.0
                    }
                }
                Err(_) => 10.0,
            };
        } else {
            out[12] = -1.0;
        }
        if !zd.exists {
            return out;
        }
        let orbit = zd.orbit(self.model, &g);
        let m = metrics(self.model, &g, &zd, &orbit, &self.knees, s.mid_clearance);
        let weight = self.model.total_mass * self.model.gravity;
        out[0] = m.cost / 1000.0;
        out[4] = (m.speed - s.speed) / s.speed - SPEED_TOLERANCE;
        out[5] = -(m.speed - s.speed) / s.speed - SPEED_TOLERANCE;
        out[6] = m
            .peak_torque
            .iter()
            .zip(&self.model.torque_limit)
            .map(|(p, l)| p / l - 1.0)
            .fold(f64::NEG_INFINITY, f64::max);
        out[7] = s.min_normal_fraction - m.min_normal_force / weight;
        out[8] = (m.max_friction_ratio - s.friction_fraction * self.model.mu) / self.model.mu;
        out[9] = (m.impact_friction_ratio - s.friction_fraction * self.model.mu) / self.model.mu;
        out[10] = (0.05 - m.lift_off_velocity) / 0.1;
        let clearance = if s.require_clearance {
            -m.clearance_margin / 0.01
        } else {
            -1.0
        };
        out[11] = if self.knees.is_empty() {
            clearance
        } else {
            clearance.max((m.knee_extension + s.knee_margin) / 0.05)
        };
        for v in out.iter_mut() {
            if !v.is_finite() {
                *v = 10.0;
            }
        }
        out
    }

    fn values(&mut self, x: &[f64]) -> Vec<f64> {
        if self.cache_x != x {
            self.cache_f = self.eval(x);
            self.cache_x = x.to_vec();
            if self.cache_f[1..].iter().all(|&c| c <= 1e-6) {
                self.feasible_costs.push(self.cache_f[0] * 1000.0);
            }
        }
        self.cache_f.clone()
    }

    fn gradient(&mut self, x: &[f64], row: usize) -> Vec<f64> {
        if self.cache_grad_x != x {
            let f0 = self.values(x);
            let n = x.len();
            let mut jac = vec![vec![0.0; n]; N_CONS + 1];
            let mut xp = x.to_vec();
            for j in 0..n {
                let h = 1e-6 * (1.0 + x[j].abs());
                xp[j] = x[j] + h;
                let f1 = self.eval(&xp);
                xp[j] = x[j];
                for r in 0..=N_CONS {
                    jac[r][j] = (f1[r] - f0[r]) / h;
                }
            }
            self.cache_jac = jac;
            self.cache_grad_x = x.to_vec();
        }
        self.cache_jac[row].clone()
    }
}

/// Design a gait from `start` (an invariant gait of the same model and coordinates).
pub fn design<const N: usize>(
    model: &Model<N>,
    start: &Gait<N>,
    settings: &DesignSettings,
) -> Result<DesignResult<N>, GaitError> {
    settings.check()?;
    let m = start.degree();
    // The output whose last coefficient moves the swing-foot height most.
    let mut data = Data::new(model);
    let mut end = start.coeffs[m];
    end[N - 1] = start.theta_minus;
    let h0 = swing_foot(model, &mut data, &(start.t_inv * end))[1];
    let touchdown = (0..N - 1)
        .map(|i| {
            let mut e = end;
            e[i] += 1e-6;
            (
                i,
                ((swing_foot(model, &mut data, &(start.t_inv * e))[1] - h0) / 1e-6).abs(),
            )
        })
        .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a })
        .0;
    let mut free = Vec::new();
    for k in 2..=m {
        for i in 0..N - 1 {
            if !(k == m && i == touchdown) {
                free.push((i, k));
            }
        }
    }
    let mut x0: Vec<f64> = free.iter().map(|&(i, k)| start.coeffs[k][i]).collect();
    x0.push(start.theta_minus);
    let bounds: Vec<(f64, f64)> = x0
        .iter()
        .enumerate()
        .map(|(j, &v)| {
            if j + 1 == x0.len() {
                (0.02, 0.8)
            } else {
                (v - 1.0, v + 1.0)
            }
        })
        .collect();
    let problem = Rc::new(RefCell::new(Problem {
        model,
        start: start.clone(),
        settings: settings.clone(),
        knees: default_knees(model),
        free,
        touchdown,
        data: Data::new(model),
        cache_x: Vec::new(),
        cache_f: Vec::new(),
        cache_grad_x: Vec::new(),
        cache_jac: Vec::new(),
        evaluations: 0,
        feasible_costs: Vec::new(),
    }));
    let objective = |x: &[f64], grad: Option<&mut [f64]>, p: &mut Rc<RefCell<Problem<N>>>| -> f64 {
        let mut p = p.borrow_mut();
        if let Some(g) = grad {
            g.copy_from_slice(&p.gradient(x, 0));
        }
        p.values(x)[0]
    };
    let cons: Vec<_> = (1..=N_CONS)
        .map(|r| {
            move |x: &[f64], grad: Option<&mut [f64]>, p: &mut Rc<RefCell<Problem<N>>>| -> f64 {
                let mut p = p.borrow_mut();
                if let Some(g) = grad {
                    g.copy_from_slice(&p.gradient(x, r));
                }
                p.values(x)[r]
            }
        })
        .collect();
    let tols = slsqp::StopTols {
        ftol_rel: 1e-7,
        ftol_abs: 0.0,
        xtol_rel: 1e-7,
        xtol_abs: vec![0.0; x0.len()],
    };
    let run = |x0: &[f64]| {
        problem.borrow_mut().feasible_costs.clear();
        let result = slsqp::minimize(
            objective,
            x0,
            &bounds,
            &cons,
            problem.clone(),
            settings.max_evaluations,
            Some(tols.clone()),
        );
        let p = problem.borrow();
        match result {
            Ok((s, x, _)) => (
                status_words(
                    &format!("{s:?}"),
                    settings.max_evaluations,
                    &p.feasible_costs,
                ),
                x,
            ),
            Err((e, x, _)) => (
                status_words(
                    &format!("{e:?}"),
                    settings.max_evaluations,
                    &p.feasible_costs,
                ),
                x,
            ),
        }
    };
    let (mut status, mut x) = run(&x0);
    // The loop's constraints are on a coarser θ grid than the final check; if the result fails
    // the check there, polish it with the check's grid in the loop.
    let coarse = problem.borrow_mut().gait_of(&x)?;
    if settings.panels < PANELS && !check(model, &coarse, settings)?.1.is_empty() {
        problem.borrow_mut().settings.panels = PANELS;
        let (s2, x2) = run(&x);
        let polished = problem.borrow_mut().gait_of(&x2)?;
        if check(model, &polished, settings)?.1.len() < check(model, &coarse, settings)?.1.len() {
            status = format!(
                "{status}; polished on the {}-point check grid: {s2}",
                2 * PANELS + 1
            );
            x = x2;
        }
    }
    let mut p = problem.borrow_mut();
    let mut gait = p.gait_of(&x)?;
    let mut design = toml::Table::new();
    design.insert(
        "method".into(),
        "SLSQP over Bézier coefficients and θ⁻, zero-dynamics orbit".into(),
    );
    design.insert("speed".into(), settings.speed.into());
    design.insert("mid_clearance".into(), settings.mid_clearance.into());
    design.insert(
        "require_clearance".into(),
        settings.require_clearance.into(),
    );
    design.insert("knee_margin".into(), settings.knee_margin.into());
    design.insert(
        "min_normal_fraction".into(),
        settings.min_normal_fraction.into(),
    );
    design.insert(
        "friction_fraction".into(),
        settings.friction_fraction.into(),
    );
    if let Some(f) = settings.min_sustained_push {
        design.insert("min_sustained_push".into(), f.into());
    }
    design.insert(
        "objective".into(),
        "integral of |u|^2 dt / step length".into(),
    );
    gait.design = Some(design);
    let (metrics, violations) = check(model, &gait, settings)?;
    Ok(DesignResult {
        gait,
        metrics,
        status,
        violations,
        evaluations: p.evaluations,
    })
}

/// How close to the target speed a designed gait's orbit must be (relative).
pub const SPEED_TOLERANCE: f64 = 0.002;

/// SLSQP's stop, in words, with how settled the cost was: its relative change over the last
/// fifth of the feasible points evaluated.
fn status_words(status: &str, max_evaluations: usize, costs: &[f64]) -> String {
    let why = match status {
        "Success" | "FtolReached" => {
            "converged: the cost changed by less than 1e-7 (relative)".to_string()
        }
        "XtolReached" => "converged: the step was below 1e-7 (relative)".to_string(),
        "MaxEvalReached" => format!("stopped at the evaluation limit ({max_evaluations})"),
        "RoundoffLimited" => {
            "stopped: rounding in the finite-difference gradients limits further progress"
                .to_string()
        }
        other => format!("stopped: {other}"),
    };
    let n = costs.len();
    if n < 5 {
        return format!("{why} (SLSQP {status})");
    }
    let tail = &costs[n - n.div_ceil(5)..];
    let best = costs.iter().copied().fold(f64::INFINITY, f64::min);
    let before = costs[..n - tail.len()]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    format!(
        "{why}; the best feasible cost improved by {:.1e} (relative) over the last {} of {n} feasible points (SLSQP {status})",
        ((before - best) / best.abs().max(1e-300)).max(0.0),
        tail.len()
    )
}

/// Check a gait against the design settings on the fine grid; the violations in words.
pub fn check<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    s: &DesignSettings,
) -> Result<(GaitMetrics, Vec<String>), GaitError> {
    let zd = super::analyze(model, gait, 0.0)?;
    let orbit = zd.orbit(model, gait);
    let m = metrics(
        model,
        gait,
        &zd,
        &orbit,
        &default_knees(model),
        s.mid_clearance,
    );
    let mut v = Vec::new();
    if !m.exists {
        v.push(format!(
            "no periodic orbit: δ² = {:.4}, δ² ζ* − max V_zero = {:.3} J",
            m.delta2_zero, m.existence_margin
        ));
        return Ok((m, v));
    }
    if (m.speed / s.speed - 1.0).abs() > SPEED_TOLERANCE + 1e-12 {
        v.push(format!(
            "speed {:.5} m/s is not within ±{} % of {:.4} m/s",
            m.speed,
            100.0 * SPEED_TOLERANCE,
            s.speed
        ));
    }
    for (j, (p, l)) in m.peak_torque.iter().zip(&model.torque_limit).enumerate() {
        if p > l {
            v.push(format!(
                "peak torque {p:.1} N·m at '{}' exceeds {l}",
                model.joint_names[j + 1]
            ));
        }
    }
    if m.min_normal_force <= 0.0 {
        v.push(format!(
            "stance normal force reaches {:.2} N",
            m.min_normal_force
        ));
    }
    if m.max_friction_ratio > model.mu {
        v.push(format!("friction ratio {:.3} > μ", m.max_friction_ratio));
    }
    if m.impact_friction_ratio > model.mu {
        v.push(format!(
            "impact impulse friction ratio {:.3} > μ",
            m.impact_friction_ratio
        ));
    }
    if m.lift_off_velocity <= 0.0 {
        v.push("the new swing leg does not lift off after impact".into());
    }
    if s.require_clearance && m.clearance_margin < -1e-3 {
        v.push(format!(
            "swing-foot clearance falls {:.4} m short of the requirement",
            -m.clearance_margin
        ));
    }
    if m.knee_extension > 0.0 {
        v.push(format!(
            "a knee hyperextends by {:.4} rad",
            m.knee_extension
        ));
    }
    if let Some(f) = s.min_sustained_push {
        let p = super::analyze(model, gait, -f.abs())?;
        if !p.exists {
            v.push(format!(
                "no periodic orbit under a sustained {f} N backward hip push"
            ));
        }
    }
    Ok((m, v))
}

/// The largest sustained horizontal hip force (N) in one direction (`direction` = −1 backward,
/// +1 forward) under which the gait's zero dynamics still have a periodic orbit, by bisection
/// to `tol` N (the perturbed zero dynamics stay integrable for a constant force, so this is exact
/// up to the quadrature). Returns 0 if the gait has no orbit without a push.
pub fn sustained_push_limit<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    direction: f64,
    tol: f64,
) -> Result<f64, GaitError> {
    let exists = |f: f64| -> Result<bool, GaitError> {
        Ok(super::analyze(model, gait, direction.signum() * f)?.exists)
    };
    if !exists(0.0)? {
        return Ok(0.0);
    }
    let (mut lo, mut hi) = (0.0, 10.0);
    while exists(hi)? {
        lo = hi;
        hi *= 2.0;
        if hi > 1e5 {
            return Ok(f64::INFINITY);
        }
    }
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if exists(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(lo)
}
