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
    /// If set, `[backward, forward]` (N, backward ≤ 0 ≤ forward): under a sustained hip push
    /// at each end of the range the orbit must exist and the ground carry it (normal force and
    /// friction as for the unpushed orbit, with the same fractions).
    pub sustained_push: Option<[f64; 2]>,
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
            sustained_push: None,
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
        let checks: [(&'static str, f64, Limit); 5] = [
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
        ];
        for (setting, v, limit) in checks {
            limit
                .check(v)
                .map_err(|message| GaitError::Setting { setting, message })?;
        }
        limits::DESIGN_EVALUATIONS
            .check(self.max_evaluations as f64)
            .map_err(|message| GaitError::Setting {
                setting: "max_evaluations",
                message,
            })?;
        if let Some([b, f]) = self.sustained_push {
            for v in [b, f] {
                limits::FORCE
                    .check(v)
                    .map_err(|message| GaitError::Setting {
                        setting: "sustained_push",
                        message,
                    })?;
            }
            if b > 0.0 || f < 0.0 {
                return Err(GaitError::Setting {
                    setting: "sustained_push",
                    message: format!(
                        "the range [{b}, {f}] N must run from a backward push (≤ 0) to a forward one (≥ 0)"
                    ),
                });
            }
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
    /// The cheapest feasible point evaluated in this run, and its cost.
    best: Option<(f64, Vec<f64>)>,
    /// The feasibility phase: find an orbit first (objective: the existence margin's shortfall
    /// below [`FEASIBLE_MARGIN`]; constraints: δ² only), for starts whose zero dynamics have none.
    feasibility: bool,
    /// The start's variables: the feasibility phase stays near them.
    x_start: Vec<f64>,
    /// The speed band of the loop's constraint (relative): [`SPEED_TOLERANCE`], narrowed when
    /// restarting or polishing so that the result is inside the band, not on its edge.
    speed_tolerance: f64,
}

/// The existence margin `δ² ζ* − max V_zero` (J) the design's constraint asks for, and the
/// feasibility phase aims at: an orbit with this much kinetic energy to spare at the barrier.
const DESIGN_MARGIN: f64 = 5.0;
/// Where the feasibility phase stops: comfortably inside the design's margin constraint.
const FEASIBLE_MARGIN: f64 = 2.0 * DESIGN_MARGIN;

const N_CONS: usize = 11;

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

    /// The rows of one end `f` (N) of the sustained-push range: the orbit's existence margin
    /// (≥ 2 J), the normal force's fraction of the weight and the friction ratio, as for the
    /// unpushed orbit. Without an orbit the last two take the first's value (pointing the
    /// same way).
    fn pushed_rows(&self, g: &Gait<N>, f: f64, weight: f64) -> [f64; 3] {
        let s = &self.settings;
        if f == 0.0 {
            return [-1.0; 3];
        }
        let Ok(zd) = analyze_on_grid(self.model, g, f, s.panels) else {
            return [10.0; 3];
        };
        let margin = zd.delta2 * zd.zeta_star - zd.v_max;
        let exists = if margin.is_finite() {
            (2.0 - margin) / 50.0
        } else {
            10.0
        };
        if !zd.exists {
            return [exists; 3];
        }
        let orbit = zd.orbit(self.model, g);
        let min_normal = orbit.iter().map(|o| o.grf[1]).fold(f64::INFINITY, f64::min);
        let ratio = if min_normal > 0.0 {
            orbit
                .iter()
                .map(|o| o.grf[0].abs() / o.grf[1])
                .fold(0.0, f64::max)
        } else {
            f64::INFINITY
        };
        let friction = friction_row(&orbit, ratio, s.friction_fraction, self.model.mu, weight);
        [
            exists,
            s.min_normal_fraction - min_normal / weight,
            friction,
        ]
    }

    /// Objective and constraints (≤ 0) at x.
    fn eval(&mut self, x: &[f64]) -> Vec<f64> {
        self.evaluations += 1;
        // SLSQP's rows, then row 11's parts (clearance, each knee) for the restoration, then
        // the sustained-push range's rows (existence, normal force, friction at each end).
        let pushed = if self.settings.sustained_push.is_some() {
            6
        } else {
            0
        };
        let mut out = vec![1.0; N_CONS + 2 + self.knees.len() + pushed];
        out[0] = 1e3;
        let Ok(g) = self.gait_of(x) else { return out };
        let Ok(zd) = analyze_on_grid(self.model, &g, 0.0, self.settings.panels) else {
            return out;
        };
        let s = &self.settings;
        let margin = zd.delta2 * zd.zeta_star - zd.v_max;
        out[1] = if margin.is_finite() {
            (DESIGN_MARGIN - margin) / 50.0
        } else {
            10.0
        };
        out[2] = zd.delta2 - 0.98;
        out[3] = 0.02 - zd.delta2;
        if self.feasibility {
            // Only the margin, as a smooth shortfall, and δ² (computable without an orbit).
            let short = if margin.is_finite() {
                (FEASIBLE_MARGIN - margin).max(0.0) / 50.0
            } else {
                10.0
            };
            // Stay near the start: of the many ways to gain the margin, the least change.
            let moved: f64 = x
                .iter()
                .zip(&self.x_start)
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            out[0] = short * short + 1e-3 * moved;
            out[1] = -1.0;
            for v in out[4..].iter_mut() {
                *v = -1.0;
            }
            // And regular zero dynamics: λ keeps its sign, at least LAMBDA_FLOOR of its
            // largest size (the margin alone is blind to a λ through zero, where θ̇ and the
            // torques are unbounded).
            out[4] = lambda_row(&zd.lambda);
            return out;
        }
        if !zd.exists {
            return out;
        }
        let orbit = zd.orbit(self.model, &g);
        let m = metrics(self.model, &g, &zd, &orbit, &self.knees, s.mid_clearance);
        let weight = self.model.total_mass * self.model.gravity;
        out[0] = m.cost / 1000.0;
        out[4] = (m.speed - s.speed) / s.speed - self.speed_tolerance;
        out[5] = -(m.speed - s.speed) / s.speed - self.speed_tolerance;
        out[6] = m
            .peak_torque
            .iter()
            .zip(&self.model.torque_limit)
            .map(|(p, l)| p / l - 1.0)
            .fold(f64::NEG_INFINITY, f64::max);
        out[7] = s.min_normal_fraction - m.min_normal_force / weight;
        let mu = s.friction_fraction * self.model.mu;
        out[8] = friction_row(
            &orbit,
            m.max_friction_ratio,
            s.friction_fraction,
            self.model.mu,
            weight,
        );
        out[9] = if m.impact_friction_ratio.is_finite() {
            (m.impact_friction_ratio - mu) / self.model.mu
        } else {
            let [t, n] = zd.impact.impulse;
            // Per unit θ̇⁻, scaled by the orbit's θ̇⁻ to N·s, then by the weight × 0.1 s.
            zd.theta_dot_minus * (t.abs() - mu * n) / (self.model.mu * 0.1 * weight)
        };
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
        out[N_CONS + 1] = clearance;
        if let Some(range) = s.sustained_push {
            let base = N_CONS + 2 + self.knees.len();
            for (k, &f) in range.iter().enumerate() {
                let rows = self.pushed_rows(&g, f, weight);
                out[base + 3 * k..base + 3 * k + 3].copy_from_slice(&rows);
            }
        }
        for (k, &(j, sign)) in self.knees.iter().enumerate() {
            let extension = orbit
                .iter()
                .map(|o| sign * o.q[j])
                .fold(f64::NEG_INFINITY, f64::max);
            out[N_CONS + 2 + k] = (extension + s.knee_margin) / 0.05;
        }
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
                let cost = self.cache_f[0] * 1000.0;
                self.feasible_costs.push(cost);
                if self.best.as_ref().is_none_or(|(c, _)| cost < *c) {
                    self.best = Some((cost, x.to_vec()));
                }
            }
        }
        self.cache_f.clone()
    }

    fn gradient(&mut self, x: &[f64], row: usize) -> Vec<f64> {
        if self.cache_grad_x != x {
            let f0 = self.values(x);
            let n = x.len();
            let mut jac = vec![vec![0.0; n]; f0.len()];
            let mut xp = x.to_vec();
            for j in 0..n {
                let h = 1e-6 * (1.0 + x[j].abs());
                xp[j] = x[j] + h;
                let f1 = self.eval(&xp);
                xp[j] = x[j];
                for r in 0..f0.len() {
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
    let (free, touchdown, x0, bounds) = decision_variables(model, start);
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
        best: None,
        feasibility: false,
        x_start: x0.clone(),
        speed_tolerance: SPEED_TOLERANCE,
    }));
    let objective = |x: &[f64], grad: Option<&mut [f64]>, p: &mut Rc<RefCell<Problem<N>>>| -> f64 {
        let mut p = p.borrow_mut();
        if let Some(g) = grad {
            g.copy_from_slice(&p.gradient(x, 0));
        }
        p.values(x)[0]
    };
    let rows = constraint_rows(model, settings);
    let cons: Vec<_> = rows
        .into_iter()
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
    let run = |x0: &[f64], max_evaluations: usize| {
        {
            let mut p = problem.borrow_mut();
            p.feasible_costs.clear();
            p.best = None;
        }
        let result = slsqp::minimize(
            objective,
            x0,
            &bounds,
            &cons,
            problem.clone(),
            max_evaluations,
            Some(tols.clone()),
        );
        let (status, x) = match result {
            Ok((s, x, _)) => (format!("{s:?}"), x),
            Err((e, x, _)) => (format!("{e:?}"), x),
        };
        let mut p = problem.borrow_mut();
        let mut words = status_words(&status, max_evaluations, &p.feasible_costs);
        // SLSQP may end on an infeasible point after having passed feasible ones: keep the
        // cheapest feasible point then.
        // The third value: SLSQP stopped at its evaluation limit on the point returned.
        let at_limit = status == "MaxEvalReached";
        let feasible = p.values(&x)[1..].iter().all(|&c| c <= 1e-6);
        match p.best.take() {
            Some((cost, best)) if !feasible && !p.feasibility => {
                words = format!(
                    "{words}; its last point violates a constraint, so the cheapest feasible point it evaluated is kept (cost {cost:.2} on the optimiser's grid)"
                );
                (words, best, false)
            }
            _ => (words, x, at_limit),
        }
    };
    // A start without an orbit (e.g. a first gait on a new robot): find one first, then design
    // from there; SLSQP cannot design from it, every constraint on the orbit being undefined.
    let start_margin = {
        let zd = analyze_on_grid(model, start, 0.0, settings.panels);
        zd.map(|z| z.delta2 * z.zeta_star - z.v_max)
            .unwrap_or(f64::NEG_INFINITY)
    };
    let mut feasibility_words = None;
    let x0 = if start_margin.is_finite() && start_margin >= DESIGN_MARGIN {
        x0
    } else {
        problem.borrow_mut().feasibility = true;
        let before = problem.borrow().evaluations;
        let (s, x1, _) = run(&x0, settings.max_evaluations);
        let mut p = problem.borrow_mut();
        p.feasibility = false;
        p.cache_x.clear();
        p.cache_grad_x.clear();
        let margin = p
            .gait_of(&x1)
            .and_then(|g| analyze_on_grid(model, &g, 0.0, settings.panels))
            .map(|z| z.delta2 * z.zeta_star - z.v_max)
            .unwrap_or(f64::NEG_INFINITY);
        feasibility_words = Some(format!(
            "the start has no orbit (margin {start_margin:.1} J): a feasibility phase reached a margin of {margin:.1} J in {} evaluations ({})",
            p.evaluations - before,
            s.split([';', '(']).next().unwrap_or(&s).trim_end()
        ));
        x1
    };
    let (mut status, x, at_limit) = run(&x0, settings.max_evaluations);
    if let Some(w) = feasibility_words {
        status = format!("{w}; then {status}");
    }
    let x = improve(
        &problem,
        &run,
        &bounds,
        model,
        settings,
        &mut status,
        x,
        at_limit,
    )?;
    let mut p = problem.borrow_mut();
    finish(&mut p, model, settings, status, &x)
}

/// The design's result at the point kept: the gait, the final check's metrics and violations,
/// and the status with the check's verdict.
fn finish<const N: usize>(
    p: &mut Problem<'_, N>,
    model: &Model<N>,
    settings: &DesignSettings,
    status: String,
    x: &[f64],
) -> Result<DesignResult<N>, GaitError> {
    let mut gait = p.gait_of(x)?;
    gait.design = Some(design_record(settings));
    let (metrics, mut violations) = check(model, &gait, settings)?;
    // A speed missed with no limit binding: the budget ran out.
    if let Some(v) = violations.iter_mut().find(|v| v.starts_with("speed")) {
        if !v.contains("cannot reach") && status.contains("evaluation limit") {
            v.push_str(&format!(
                " (no limit binds there: the optimiser stopped at its evaluation limit, {}; more evaluations — gait design --max-evaluations, max_evaluations in Python — or a start near this speed may reach it)",
                settings.max_evaluations
            ));
        }
    }
    // The stages' words end with what was kept, as the final check sees it.
    let status = match violations.len() {
        0 => format!(
            "{status}; result: feasible, cost {:.2} on the {}-point check grid",
            metrics.cost,
            2 * PANELS + 1
        ),
        n => format!(
            "{status}; result: infeasible on the {}-point check grid ({n} constraint{} violated)",
            2 * PANELS + 1,
            if n == 1 { "" } else { "s" }
        ),
    };
    Ok(DesignResult {
        gait,
        metrics,
        status,
        violations,
        evaluations: p.evaluations,
    })
}

/// The design's unknowns — every Bézier coefficient from the third on of every output, but the
/// last one of the output that moves the swing foot's height most (`touchdown`: it is solved
/// for so that the foot lands), and θ⁻ — with their start `x0` and bounds.
#[allow(clippy::type_complexity)]
fn decision_variables<const N: usize>(
    model: &Model<N>,
    start: &Gait<N>,
) -> (Vec<(usize, usize)>, usize, Vec<f64>, Vec<(f64, f64)>) {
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
    (free, touchdown, x0, bounds)
}

/// The constraint rows SLSQP is given: row 11 is the worst of the clearance and every knee, and
/// with more than one knee per leg (seven links and up) that maximum is too rough for SLSQP,
/// which is given its parts; with a sustained push, the pushed orbit's rows.
fn constraint_rows<const N: usize>(model: &Model<N>, settings: &DesignSettings) -> Vec<usize> {
    let n_knees = default_knees(model).len();
    let mut rows: Vec<usize> = if n_knees > 2 {
        (1..=N_CONS)
            .filter(|&r| r != 11)
            .chain(N_CONS + 1..N_CONS + 2 + n_knees)
            .collect()
    } else {
        (1..=N_CONS).collect()
    };
    if settings.sustained_push.is_some() {
        let base = N_CONS + 2 + n_knees;
        rows.extend(base..base + 6);
    }
    rows
}

/// What the gait file records of how it was designed.
fn design_record(settings: &DesignSettings) -> toml::Table {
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
    if let Some([b, f]) = settings.sustained_push {
        design.insert(
            "sustained_push".into(),
            toml::Value::Array(vec![b.into(), f.into()]),
        );
    }
    design.insert(
        "objective".into(),
        "integral of |u|^2 dt / step length".into(),
    );
    design
}

/// After the first SLSQP run (`status`, ending at `x`, `at_limit` if at its evaluation limit):
/// once more if it stalled, restarts while infeasible, Gauss–Newton steps to feasibility and to
/// the target speed, and a polish on the final check's grid. Returns the point kept; `status`
/// gets each stage's words.
#[allow(clippy::too_many_arguments)]
fn improve<const N: usize>(
    problem: &Rc<RefCell<Problem<N>>>,
    run: &impl Fn(&[f64], usize) -> (String, Vec<f64>, bool),
    bounds: &[(f64, f64)],
    model: &Model<N>,
    settings: &DesignSettings,
    status: &mut String,
    mut x: Vec<f64>,
    at_limit: bool,
) -> Result<Vec<f64>, GaitError> {
    // Stalled: at the evaluation limit with no feasible progress over the last fifth (wandering
    // outside the feasible set): once more from its result, with a fresh quasi-Newton Hessian,
    // kept if cheaper and feasible.
    let stalled =
        at_limit && settling(&problem.borrow().feasible_costs).is_some_and(|(d, _, _)| d == 0.0);
    if stalled {
        let before = problem.borrow_mut().values(&x);
        let (s, x1, _) = run(&x, settings.max_evaluations);
        let after = problem.borrow_mut().values(&x1);
        if after[1..].iter().all(|&c| c <= 1e-6)
            && (after[0] < before[0] || before[1..].iter().any(|&c| c > 1e-6))
        {
            *status = format!("{status}; stalled, so once more from there: {s}");
            x = x1;
        }
    }
    // Still infeasible (larger problems, e.g. seven links, can end near but outside a
    // constraint): restart from there, with a fresh quasi-Newton Hessian.
    for restart in 1..=RESTARTS {
        let feasible = problem.borrow_mut().values(&x)[1..]
            .iter()
            .all(|&c| c <= 1e-6);
        if feasible {
            break;
        }
        {
            // Aim inside the speed band, not at its edge, where the last run hovered.
            let mut p = problem.borrow_mut();
            p.speed_tolerance = 0.9 * SPEED_TOLERANCE;
            p.cache_x.clear();
            p.cache_grad_x.clear();
        }
        // A larger budget each time: a run that ends at its limit short of the speed band
        // (nothing binding) usually needs only more steps.
        let (s, x1, _) = run(&x, (restart + 1) * settings.max_evaluations);
        *status = format!("{status}; infeasible, restart {restart}: {s}");
        x = x1;
    }
    // Still infeasible, but near: restore feasibility by Gauss–Newton steps.
    {
        let mut p = problem.borrow_mut();
        if let Some((steps, x1)) = restore(&mut p, &x, bounds, false) {
            *status = format!("{status}; feasibility restored by {steps} Gauss–Newton steps");
            x = x1;
        }
    }
    // The loop's constraints are on a coarser θ grid than the final check; if the result misses
    // only the speed band there, put the speed at the target (Gauss–Newton); if it fails
    // otherwise, polish it with the check's grid in the loop.
    let coarse = problem.borrow_mut().gait_of(&x)?;
    let misses = check(model, &coarse, settings)?.1;
    if !misses.is_empty() && misses.iter().all(|v| v.starts_with("speed")) {
        let mut p = problem.borrow_mut();
        if let Some((steps, x1)) = restore(&mut p, &x, bounds, true) {
            *status =
                format!("{status}; the speed put at the target by {steps} Gauss–Newton steps");
            x = x1;
        }
    }
    let coarse = problem.borrow_mut().gait_of(&x)?;
    if settings.panels < PANELS && !check(model, &coarse, settings)?.1.is_empty() {
        {
            let mut p = problem.borrow_mut();
            p.settings.panels = PANELS;
            p.speed_tolerance = 0.9 * SPEED_TOLERANCE;
            p.cache_x.clear();
            p.cache_grad_x.clear();
        }
        // Twice the budget: the fine grid's constraints are rougher to follow.
        let (mut s2, mut x2, _) = run(&x, 2 * settings.max_evaluations);
        if let Some((steps, x3)) = restore(&mut problem.borrow_mut(), &x2, bounds, false) {
            s2 = format!("{s2}; feasibility restored by {steps} Gauss–Newton steps");
            x2 = x3;
        }
        let polished = problem.borrow_mut().gait_of(&x2)?;
        if check(model, &polished, settings)?.1.len() < check(model, &coarse, settings)?.1.len() {
            *status = format!(
                "{status}; polished on the {}-point check grid: {s2}",
                2 * PANELS + 1
            );
            x = x2;
        }
    }
    Ok(x)
}

/// Feasibility restoration from `x`, a point near feasibility that SLSQP ended on: Gauss–Newton
/// steps on the violated constraints alone, each the least-norm step `d = −Jᵀ (J Jᵀ)⁻¹ c` that
/// puts them, linearised, just inside (the speed at the target, the others 0.01 inside), with
/// the nearly active ones (within [`NEAR`]) held there too, up to [`RESTORATION_STEPS`]. Returns the steps and the point if every constraint then holds; `None` otherwise
/// (the caller keeps `x`). With `on_speed`, the speed is put at the target too (for a point
/// that holds on the loop's grid but misses the band on the check's).
fn restore<const N: usize>(
    p: &mut Problem<'_, N>,
    x: &[f64],
    bounds: &[(f64, f64)],
    on_speed: bool,
) -> Option<(usize, Vec<f64>)> {
    let tol = p.speed_tolerance;
    let holds = |f: &[f64]| {
        f[1..].iter().all(|&c| c <= 1e-6)
            && (!on_speed || (f[4] + tol).abs() <= 0.25 * SPEED_TOLERANCE)
    };
    if holds(&p.values(x)) {
        return None;
    }
    let mut x = x.to_vec();
    for step in 1..=RESTORATION_STEPS {
        let f = p.values(&x);
        // The violated and nearly active rows (those a step may break), and the speed if asked;
        // row 11 through its parts: a maximum of several, it is not smooth.
        let rows: Vec<(usize, f64)> = (1..f.len())
            .filter(|&k| k != 11 && (f[k] > -NEAR || (on_speed && k == 4)))
            .map(|k| (k, if k == 4 || k == 5 { -tol } else { -0.01 }))
            .collect();
        let jac: Vec<Vec<f64>> = rows.iter().map(|&(k, _)| p.gradient(&x, k)).collect();
        let n = rows.len();
        let jjt = nalgebra::DMatrix::from_fn(n, n, |i, j| {
            jac[i].iter().zip(&jac[j]).map(|(a, b)| a * b).sum::<f64>()
        });
        let rhs = nalgebra::DVector::from_fn(n, |i, _| rows[i].1 - f[rows[i].0]);
        let w = jjt.lu().solve(&rhs)?;
        for (j, (v, (lo, hi))) in x.iter_mut().zip(bounds).enumerate() {
            let d: f64 = (0..n).map(|i| jac[i][j] * w[i]).sum();
            *v = (*v + d).clamp(*lo, *hi);
        }
        if holds(&p.values(&x)) {
            return Some((step, x));
        }
    }
    None
}

/// The friction constraint on an orbit whose largest friction ratio is `ratio` (∞ where the
/// normal force is not positive): `(ratio − f μ)/μ`; where the normal force is not positive,
/// the cone in force terms, `max (|F_t| − f μ F_n)/(μ W)` (positive there), which still tells
/// SLSQP which way is better.
/// The design's limits a point is at (within 2 %) or past, in words: each motor's torque, the
/// friction ratio (during the step and at the impact) against `friction_fraction` μ.
fn binding<const N: usize>(model: &Model<N>, m: &GaitMetrics, s: &DesignSettings) -> Vec<String> {
    let mut out: Vec<String> = m
        .peak_torque
        .iter()
        .zip(&model.torque_limit)
        .enumerate()
        .filter(|(_, (p, l))| **p >= 0.98 * **l)
        .map(|(j, (p, l))| {
            format!(
                "the torque at '{}' is at its limit, {p:.1} of {l} N·m",
                model.joint_names[j + 1]
            )
        })
        .collect();
    let mu = s.friction_fraction * model.mu;
    for (what, r) in [
        ("friction ratio", m.max_friction_ratio),
        ("impact friction ratio", m.impact_friction_ratio),
    ] {
        if r >= 0.98 * mu {
            out.push(format!(
                "the {what} is at the design's bound, {r:.3} of {} μ = {mu:.3}",
                s.friction_fraction
            ));
        }
    }
    out
}

/// The smallest `|λ|` a feasibility phase accepts on the step, as a fraction of the largest.
const LAMBDA_FLOOR: f64 = 0.1;

/// `λ(θ)` keeps the sign it has at θ⁺ and stays above [`LAMBDA_FLOOR`] of its largest size
/// (≤ 0 when it does).
fn lambda_row(lambda: &[f64]) -> f64 {
    let sign = lambda.first().map_or(1.0, |l| l.signum());
    let largest = lambda.iter().fold(0.0_f64, |a, l| a.max(l.abs()));
    if largest == 0.0 {
        return 10.0;
    }
    let smallest = lambda.iter().fold(f64::INFINITY, |a, l| a.min(sign * l));
    LAMBDA_FLOOR - smallest / largest
}

fn friction_row<const N: usize>(
    orbit: &[super::OrbitSample<N>],
    ratio: f64,
    fraction: f64,
    mu: f64,
    weight: f64,
) -> f64 {
    let allowed = fraction * mu;
    if ratio.is_finite() {
        (ratio - allowed) / mu
    } else {
        orbit
            .iter()
            .map(|o| (o.grf[0].abs() - allowed * o.grf[1]) / (mu * weight))
            .fold(0.0, f64::max)
    }
}

/// Gauss–Newton steps of the feasibility restoration, at most.
const RESTORATION_STEPS: usize = 10;
/// A constraint this close to active (scaled units) joins the restoration's rows.
const NEAR: f64 = 0.005;

/// Restarts of SLSQP from a result that still violates a constraint.
const RESTARTS: usize = 2;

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
    match settling(costs) {
        None => format!("{why} (SLSQP {status})"),
        Some((improved, tail, n)) => format!(
            "{why}; the best feasible cost improved by {improved:.1e} (relative) over the last {tail} of {n} feasible points (SLSQP {status})"
        ),
    }
}

/// How settled a run's cost was: the best feasible cost's relative improvement over the last
/// fifth of the feasible points, that fifth's size and their number (`None` below 5 points).
fn settling(costs: &[f64]) -> Option<(f64, usize, usize)> {
    let n = costs.len();
    if n < 5 {
        return None;
    }
    let tail = n.div_ceil(5);
    let best = costs.iter().copied().fold(f64::INFINITY, f64::min);
    let before = costs[..n - tail]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    Some((((before - best) / best.abs().max(1e-300)).max(0.0), tail, n))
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
    if let Some(th) = zd.singular_at {
        v.push(format!(
            "the zero dynamics are singular at θ = {th:.4} rad: λ(θ), the stance-foot angular momentum per unit θ̇, passes through zero there, so the decoupling matrix is singular on the constraint surface and no finite torque holds the outputs (change the gait's virtual constraints there, or the robot's leg inertia or mass distribution)"
        ));
        return Ok((m, v));
    }
    if !m.exists {
        v.push(format!(
            "no periodic orbit: δ² = {:.4}, δ² ζ* − max V_zero = {:.3} J",
            m.delta2_zero, m.existence_margin
        ));
        return Ok((m, v));
    }
    if (m.speed / s.speed - 1.0).abs() > SPEED_TOLERANCE + 1e-12 {
        // Missed with the motors or the ground at their limits: the robot, not the
        // optimiser, is the reason.
        let limits = binding(model, &m, s);
        let binding = match limits.is_empty() {
            true => String::new(),
            false => format!(
                " (at this point {}: the robot cannot reach the speed within them)",
                limits.join(", ")
            ),
        };
        v.push(format!(
            "speed {:.5} m/s is not within ±{} % of {:.4} m/s{binding}",
            m.speed,
            100.0 * SPEED_TOLERANCE,
            s.speed
        ));
    }
    for (j, (p, l)) in m.peak_torque.iter().zip(&model.torque_limit).enumerate() {
        if p > l {
            // Enough digits to show the excess of a point at the limit.
            let prec = if *p < 1.001 * l { 4 } else { 1 };
            v.push(format!(
                "peak torque {p:.prec$} N·m at '{}' exceeds {l}",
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
    if let Some(range) = s.sustained_push {
        for f in range.into_iter().filter(|&f| f != 0.0) {
            let p = super::sustained::pushed_orbit(model, gait, f)?;
            if let Some(c) = p.broken {
                let side = if f < 0.0 { "backward" } else { "forward" };
                v.push(format!(
                    "under a sustained {} N {side} hip push: {}",
                    f.abs(),
                    c.words()
                ));
            }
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
