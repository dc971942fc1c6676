//! Gait design for a ground and a contrast (issue 33, item 3): a gait on which, on the given
//! ground, the NDOB survives a push of the paper's shape with a margin and the nominal
//! controller does not, by a margin — a robust contrast, not a knife edge.
//!
//! The compliant impact enters through the ground's own margins. The HZD design (SLSQP on the
//! rigid model's zero dynamics, [`crate::gait::design`]) has one knob that moves both
//! controllers' margins together: the sustained backward hip push B under which the orbit
//! must exist and the ground must carry it (`--sustained-push -B,F`). Every gait of a scan over
//! B and over the target speeds is judged by its push margins on the floating plant on the
//! ground ([`super::tolerance::push_limit`] on [`GroundChoice::apply`]'s scenario), where the
//! compliant impacts' energy loss — which the rigid impact map the SLSQP design uses does not
//! see — sets how much of each margin is left. Where the sustained-push constraint binds,
//! both margins grow with B (measured on RABBIT: docs/theory.md), so for each speed the scan
//! goes up in B from the push until the nominal controller's margin passes the push less the
//! margin asked for. The gait kept has the largest slack (the most robust contrast; of slacks
//! within the bisection's tolerance, the cheapest), and the scan's Pareto front (speed, cost,
//! NDOB margin, nominal margin) says what can be reached.

use super::ground::GroundChoice;
use super::paper::ExperimentError;
use super::tolerance::{push_limit, tolerance_scenario};
use crate::gait::design::{design, DesignSettings};
use crate::gait::metrics::GaitMetrics;
use crate::gait::{Gait, GaitFile};
use crate::model::Model;
use crate::scenario::ModelCache;
use rayon::prelude::*;
use serde::Serialize;

/// What to design for.
#[derive(Debug, Clone)]
pub struct ContrastSettings {
    /// The ground.
    pub ground: GroundChoice,
    /// The push the contrast is for: the trapezoid's magnitude, N (negative: backward).
    pub push: f64,
    /// How far each margin must be from the push, N.
    pub margin: f64,
    /// Target speeds to scan, m/s.
    pub speeds: Vec<f64>,
    /// The controller time constant of the runs, s.
    pub eps_c: f64,
    /// The sustained forward push the inner designs carry (the `F` of `--sustained-push -B,F`).
    pub forward: f64,
    /// The largest B scanned above |push|, N.
    pub reach: f64,
    /// B's step, N.
    pub step: f64,
    /// The bisection's tolerance, N.
    pub tol: f64,
    /// The spacing of the grid on which a candidate whose bisected margins meet the contrast
    /// is checked, N ([`DEFAULT_GRID`]; a window narrower than it can be missed).
    pub grid: f64,
    /// Everything else of the inner designs (speed and sustained push are set per candidate).
    pub design: DesignSettings,
}

impl ContrastSettings {
    /// Check the settings, in words naming each as Python's keywords do (`contrast`,
    /// `contrast_margin`, `contrast_step`, `contrast_reach`, `speeds`; the CLI's flags are
    /// these with `--` and hyphens), and every speed's inner design settings.
    pub fn check(&self) -> Result<(), String> {
        let f = self.push.abs();
        if !(f > 0.0 && f <= crate::limits::MAX_DISTURBANCE) {
            return Err(format!(
                "contrast {}: give the push's magnitude in N (negative: backward, as the paper's -10)",
                self.push
            ));
        }
        if !(self.margin > 0.0 && self.margin < f) {
            return Err(format!(
                "contrast_margin {}: it must be positive and below the push's magnitude ({f} N)",
                self.margin
            ));
        }
        if !(self.step >= 0.1 && self.step <= 100.0) {
            return Err(format!(
                "contrast_step {}: it must be in [0.1, 100] N",
                self.step
            ));
        }
        if !(self.grid >= 0.01 && self.grid <= self.margin) {
            return Err(format!(
                "contrast_grid {}: it must be in [0.01, {}] N (at most the margin)",
                self.grid, self.margin
            ));
        }
        if !(self.reach >= 0.0 && self.reach / self.step <= 100.0) {
            return Err(format!(
                "contrast_reach {}: it must be at least 0 and at most 100 steps of {} N",
                self.reach, self.step
            ));
        }
        if self.speeds.is_empty() || self.speeds.len() > 32 {
            return Err("speeds: give 1 to 32 target speeds".into());
        }
        for &v in &self.speeds {
            DesignSettings {
                speed: v,
                sustained_push: Some([-f, self.forward]),
                ..self.design.clone()
            }
            .check()
            .map_err(|e| format!("speeds: {e}"))?;
        }
        Ok(())
    }
}

/// One gait of the scan.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    /// Target speed, m/s.
    pub speed: f64,
    /// The sustained backward push the design carries, N (positive).
    pub sustained_backward: f64,
    /// Why the inner design failed (`None`: it is feasible).
    pub failed: Option<String>,
    /// Its cost ∫‖u‖²dt / step length.
    pub cost: f64,
    /// Its largest torque, N·m.
    pub peak_torque: f64,
    /// The NDOB's largest push survived on the ground, N.
    pub ndob_margin: f64,
    /// The nominal controller's, N.
    pub nominal_margin: f64,
    /// min(NDOB margin − |push|, |push| − nominal margin) − margin: ≥ 0 when the bisected
    /// margins meet the contrast.
    pub slack: f64,
    /// Where the verdict on a grid of pushes (every [`ContrastSettings::grid`] N from |push| − margin to
    /// |push| + margin for the NDOB, to |push| for the nominal controller) is not the
    /// contrast's: the NDOB falling or the nominal controller walking, e.g. "nominal walks
    /// 8.25 N". Near a margin the verdict need not be monotone in the push (a walk can survive
    /// a push just above one it does not), which a bisection cannot see; checked when the
    /// slack is ≥ 0.
    pub exceptions: Vec<String>,
    /// On the Pareto front of the feasible candidates (speed up, cost down, NDOB margin up,
    /// nominal margin down).
    pub pareto: bool,
}

impl Candidate {
    /// Whether it meets both margins, on the bisection and on the grid.
    pub fn meets(&self) -> bool {
        self.failed.is_none() && self.slack >= 0.0 && self.exceptions.is_empty()
    }
}

/// The scan and the gait kept.
#[derive(Debug, Clone)]
pub struct ContrastDesign<const N: usize> {
    /// Every gait designed, in scan order.
    pub candidates: Vec<Candidate>,
    /// The kept one's index (`None`: no design was feasible).
    pub chosen: Option<usize>,
    /// The kept gait.
    pub gait: Option<Gait<N>>,
    /// Its orbit's metrics (the inner design's).
    pub metrics: Option<GaitMetrics>,
}

impl<const N: usize> ContrastDesign<N> {
    /// Whether the kept gait meets both margins.
    pub fn met(&self) -> bool {
        self.chosen.is_some_and(|i| self.candidates[i].meets())
    }

    /// The kept gait with what it was designed for recorded in its `[design]` table (the
    /// Bézier degree, the ground, the push, the grid, the controller's ε_c of the runs, both
    /// margins, the sustained push it carries) and
    /// `command`: what a gait file keeps to be reproduced and judged.
    pub fn kept_gait(&self, s: &ContrastSettings, command: &str) -> Option<Gait<N>> {
        let (i, mut gait) = (self.chosen?, self.gait.clone()?);
        let c = &self.candidates[i];
        let degree = gait.degree() as i64;
        let d = gait.design.get_or_insert_with(Default::default);
        d.insert("command".into(), command.into());
        d.insert("degree".into(), degree.into());
        d.insert("contrast_ground".into(), s.ground.name.clone().into());
        d.insert("contrast_push".into(), s.push.into());
        d.insert("contrast_grid".into(), s.grid.into());
        d.insert("contrast_eps_c".into(), s.eps_c.into());
        d.insert("ndob_margin".into(), c.ndob_margin.into());
        d.insert("nominal_margin".into(), c.nominal_margin.into());
        d.insert(
            "sustained_push".into(),
            toml::Value::Array(vec![(-c.sustained_backward).into(), s.forward.into()]),
        );
        Some(gait)
    }
}

/// Whether `a` dominates `b` (no worse in every objective, better in one).
fn dominates(a: &Candidate, b: &Candidate) -> bool {
    let ge = [
        a.speed >= b.speed,
        a.cost <= b.cost,
        a.ndob_margin >= b.ndob_margin,
        a.nominal_margin <= b.nominal_margin,
    ];
    let gt = [
        a.speed > b.speed,
        a.cost < b.cost,
        a.ndob_margin > b.ndob_margin,
        a.nominal_margin < b.nominal_margin,
    ];
    ge.iter().all(|&x| x) && gt.iter().any(|&x| x)
}

/// The most robust contrast: the largest slack, and of slacks equal to the bisection's
/// tolerance `tol`, the cheapest.
fn choose(candidates: &[Candidate], feasible: &[usize], tol: f64) -> Option<usize> {
    // Those that meet on the grid too, if any.
    let meeting: Vec<usize> = feasible
        .iter()
        .copied()
        .filter(|&i| candidates[i].meets())
        .collect();
    let feasible = if meeting.is_empty() {
        feasible
    } else {
        &meeting
    };
    let best = feasible
        .iter()
        .map(|&i| candidates[i].slack)
        .fold(f64::NEG_INFINITY, f64::max);
    feasible
        .iter()
        .copied()
        .filter(|&i| candidates[i].slack >= best - tol)
        .min_by(|&a, &b| candidates[a].cost.total_cmp(&candidates[b].cost))
}

/// The grid's spacing by default, N.
pub const DEFAULT_GRID: f64 = 0.25;

/// The grid's verdicts that are not the contrast's (see [`Candidate::exceptions`]).
fn exceptions(
    base: &crate::scenario::Scenario,
    models: &ModelCache,
    s: &ContrastSettings,
    dir: f64,
) -> Result<Vec<String>, ExperimentError> {
    let f = s.push.abs();
    let n = (2.0 * s.margin / s.grid + 1e-9).floor() as usize;
    let mut jobs = Vec::new();
    for k in 0..=n {
        let force = super::tolerance::grid_push(f - s.margin + k as f64 * s.grid);
        jobs.push(("hybrid", force));
        if force <= f + 1e-9 {
            jobs.push(("none", force));
        }
    }
    let verdicts = jobs
        .par_iter()
        .map(|&(obs, force)| super::tolerance::survives(base, models, s.eps_c, obs, dir * force))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(jobs
        .iter()
        .zip(verdicts)
        .filter(|&(&(obs, _), walks)| walks != (obs == "hybrid"))
        .map(|(&(obs, force), _)| match obs {
            "hybrid" => format!("NDOB falls {force} N"),
            _ => format!("nominal walks {force} N"),
        })
        .collect())
}

/// One candidate: the inner design at `speed` carrying `b` N backward, and its margins on
/// the ground.
fn candidate<const N: usize>(
    m: &Model<N>,
    model_source: &str,
    start: &Gait<N>,
    s: &ContrastSettings,
    models: &ModelCache,
    (speed, b): (f64, f64),
) -> Result<(Candidate, Option<(Gait<N>, GaitMetrics)>), ExperimentError> {
    let settings = DesignSettings {
        speed,
        sustained_push: Some([-b, s.forward]),
        ..s.design.clone()
    };
    let mut c = Candidate {
        speed,
        sustained_backward: b,
        failed: None,
        cost: f64::NAN,
        peak_torque: f64::NAN,
        ndob_margin: f64::NAN,
        nominal_margin: f64::NAN,
        slack: f64::NEG_INFINITY,
        exceptions: Vec::new(),
        pareto: false,
    };
    let r = match design(m, start, &settings) {
        Ok(r) if r.violations.is_empty() => r,
        Ok(r) => {
            c.failed = Some(r.violations.join("; "));
            return Ok((c, None));
        }
        Err(e) => {
            c.failed = Some(e.to_string());
            return Ok((c, None));
        }
    };
    c.cost = r.metrics.cost;
    c.peak_torque = r
        .metrics
        .peak_torque
        .iter()
        .fold(0.0, |a: f64, &t| a.max(t));
    let name = format!("<design {speed} m/s, sustained -{b},{} N>", s.forward);
    models.insert_gait(&name, GaitFile::from_gait(&r.gait));
    let base = s
        .ground
        .apply(&tolerance_scenario(model_source, &name, models)?, models)?;
    let f = s.push.abs();
    let dir = if s.push < 0.0 { -1.0 } else { 1.0 };
    let max = (4.0 * f).max(f + 4.0 * s.margin);
    let (ndob, nominal) = rayon::join(
        || push_limit(&base, models, s.eps_c, "hybrid", dir, s.tol, max),
        || push_limit(&base, models, s.eps_c, "none", dir, s.tol, max),
    );
    c.ndob_margin = ndob?.limit;
    c.nominal_margin = nominal?.limit;
    c.slack = (c.ndob_margin - f).min(f - c.nominal_margin) - s.margin;
    if c.slack >= 0.0 {
        c.exceptions = exceptions(&base, models, s, dir)?;
    }
    Ok((c, Some((r.gait, r.metrics))))
}

/// Scan the speeds (in parallel) and, for each, B upward from |push| in `step` N to
/// |push| + `reach`, until the nominal margin passes |push| − margin; keep the cheapest gait
/// that meets both margins, else the one of largest slack. `model_source` is `m`'s name or
/// file (the runs' scenarios name it); `start` the inner designs' starting gait.
pub fn design_for_contrast<const N: usize>(
    m: &Model<N>,
    model_source: &str,
    start: &Gait<N>,
    s: &ContrastSettings,
) -> Result<ContrastDesign<N>, ExperimentError> {
    s.check().map_err(ExperimentError::Settings)?;
    let models = ModelCache::default();
    let f = s.push.abs();
    let n = (s.reach / s.step).floor() as usize;
    type Scan<const N: usize> = Vec<(Candidate, Option<(Gait<N>, GaitMetrics)>)>;
    let scans: Vec<Scan<N>> = s
        .speeds
        .par_iter()
        .map(|&v| {
            let mut out = Vec::new();
            let mut failures = 0;
            for k in 0..=n {
                let b = f + k as f64 * s.step;
                let (c, g) = candidate(m, model_source, start, s, &models, (v, b))?;
                let past = c.failed.is_none() && c.nominal_margin > f - s.margin;
                failures = if c.failed.is_some() { failures + 1 } else { 0 };
                out.push((c, g));
                // Stronger designs only raise the nominal margin; two failed designs in a
                // row mean the speed cannot carry stronger pushes.
                if past || failures == 2 {
                    break;
                }
            }
            Ok(out)
        })
        .collect::<Result<_, ExperimentError>>()?;
    let (mut candidates, mut gaits): (Vec<Candidate>, Vec<Option<(Gait<N>, GaitMetrics)>>) =
        scans.into_iter().flatten().unzip();
    let feasible: Vec<usize> = (0..candidates.len())
        .filter(|&i| candidates[i].failed.is_none())
        .collect();
    for &i in &feasible {
        candidates[i].pareto = !feasible
            .iter()
            .any(|&j| dominates(&candidates[j], &candidates[i]));
    }
    let chosen = choose(&candidates, &feasible, s.tol);
    let kept = chosen.and_then(|i| gaits[i].take());
    let (gait, metrics) = kept.map_or((None, None), |(g, m)| (Some(g), Some(m)));
    Ok(ContrastDesign {
        gait,
        metrics,
        candidates,
        chosen,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(speed: f64, cost: f64, ndob: f64, nominal: f64) -> Candidate {
        Candidate {
            speed,
            sustained_backward: 10.0,
            failed: None,
            cost,
            peak_torque: 0.0,
            ndob_margin: ndob,
            nominal_margin: nominal,
            slack: 0.0,
            exceptions: Vec::new(),
            pareto: false,
        }
    }

    #[test]
    fn the_most_robust_contrast_is_kept_and_of_near_equals_the_cheapest() {
        let mut v = vec![
            c(1.0, 900.0, 12.5, 7.5),
            c(1.0, 800.0, 12.0, 7.9),
            c(1.1, 700.0, 13.0, 7.0),
        ];
        for (x, slack) in v.iter_mut().zip([0.5, 0.1, 0.45]) {
            x.slack = slack;
        }
        assert_eq!(choose(&v, &[0, 1, 2], 0.1), Some(2));
        assert_eq!(choose(&v, &[0, 1], 0.1), Some(0));
        // One whose grid says otherwise is kept only when none meets.
        v[2].exceptions.push("nominal walks 8.25 N".into());
        assert_eq!(choose(&v, &[0, 1, 2], 0.1), Some(0));
        // When none meets, the largest slack again (of slacks within 0.1 N, the cheapest).
        v[0].exceptions.push("NDOB falls 11.75 N".into());
        v[1].exceptions.push("NDOB falls 11.75 N".into());
        assert_eq!(choose(&v, &[0, 1, 2], 0.1), Some(2));
        assert_eq!(choose(&v, &[], 0.1), None);
    }

    #[test]
    fn a_candidate_is_dominated_only_when_no_better_anywhere() {
        let a = c(1.0, 800.0, 12.5, 7.5);
        assert!(dominates(&a, &c(1.0, 900.0, 12.5, 7.5)));
        assert!(dominates(&a, &c(0.9, 800.0, 12.0, 7.6)));
        assert!(!dominates(&a, &a.clone()));
        assert!(!dominates(&a, &c(1.0, 700.0, 11.0, 7.0)));
    }
}
