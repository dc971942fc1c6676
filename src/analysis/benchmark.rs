//! The observers' benchmark (issue 30, item 2): every observer of the family — the hybrid NDOB,
//! the generalized-momentum observer, the extended-state observer, the Kalman filter, the
//! extended Kalman filter (on a 1 kHz clock in every case: it has no continuous form) — beside the nominal
//! controller and the ideal compensation, against the same cases, each a variant of the paper's
//! scenario ([`PaperSettings::scenario`]): the paper's push; the plant's links 20 % heavier and
//! 20 % lighter than the controller's model; sensor noise; encoder quantisation on a 1 kHz
//! clock; a 1 kHz clock with one sample (1 ms) of delay; a fixed seeded set of random pushes;
//! and the floating plant on a compliant ground. Push tolerance backward and forward, and the
//! cost of one controller call.
//!
//! **Fair tuning.** Every observer runs at the same ε (the same estimation bandwidth on the
//! orbit: the slowest mode of each estimate's error decays as `e^{−t/ε}`; the NDOB's faster
//! modes, `ν2/(ε λ_i(M))`, are faster still), and at its own best: the ε of a grid with the
//! largest backward push tolerance (ties: the larger forward one, then the smaller ε).
//!
//! **Metrics.** Survival (the fraction of a case's runs walked to the end), steps, RMS ‖y‖,
//! peak ‖u‖, RMS ‖e_d‖ (`d̂ − d`, meaningful for the observers that estimate `d` — not the ESO,
//! whose `d̂ = B τ̂` is a matched equivalent) and, for all alike, the RMS compensation error
//! `‖Π_d(q)(d̂ − d)‖` (the nominal controller's is `‖Π_d d‖`, the ideal compensation's 0); under
//! sensor noise the torque noise, RMS `‖u − u₀‖` over 0.5–2 s (before the push) against the
//! noise-free run.

use super::ground::GroundChoice;
use super::paper::{ExperimentError, PaperSettings};
use super::tolerance::push_limit;
use crate::disturbance::Profile;
use crate::scenario::{MismatchSection, ModelCache, NoiseSection, PerJoint, Scenario};
use rayon::prelude::*;
use serde::Serialize;

/// The controllers compared, by `observer.kind`: the nominal controller, the five observers,
/// the ideal compensation.
pub const CONTROLLERS: [&str; 7] = [
    "none", "hybrid", "momentum", "eso", "kalman", "ekf", "ideal",
];

/// The observers among [`CONTROLLERS`] (the ones with an ε to tune).
pub const OBSERVERS: [&str; 5] = ["hybrid", "momentum", "eso", "kalman", "ekf"];

/// The controller clock of an observer that runs on one only (the EKF), in the cases without
/// one, Hz.
pub const CLOCK_ONLY_RATE: f64 = 1000.0;

/// How tables name a controller: `nominal`, `NDOB`, `momentum`, `ESO`, `Kalman`, `EKF`,
/// `ideal`.
pub fn label(kind: &str) -> &str {
    match kind {
        "none" => "nominal",
        "hybrid" => "NDOB",
        "eso" => "ESO",
        "kalman" => "Kalman",
        "ekf" => "EKF",
        other => other,
    }
}

/// What the benchmark runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchmarkSettings {
    /// The model (built-in name or file).
    pub model: String,
    /// The gait (built-in name or file).
    pub gait: String,
    /// The common ε of every observer, s.
    pub eps: f64,
    /// The grid each observer's best ε is chosen from, s.
    pub eps_grid: Vec<f64>,
    /// The compliant ground of the floating-plant case (`None`: no such case).
    pub ground: Option<String>,
    /// The seeds of the random pushes (pulses of 0.1 s, one in every 0.5–1.5 s).
    pub random_seeds: Vec<u64>,
    /// Their amplitude, N.
    pub random_amplitude: f64,
    /// The push-tolerance bisection's resolution and bound, N.
    pub tol: f64,
    /// The bound, N.
    pub max: f64,
    /// Controller calls timed per controller for the cost.
    pub calls: usize,
}

impl Default for BenchmarkSettings {
    /// RABBIT's shipped gait; ε = 0.1 s, best from 0.02–0.5 s; MuJoCo's contact at a 5 ms time
    /// constant (where the shipped gait keeps the contrast, docs/theory.md); eight
    /// random trains of 10 N; tolerance to 0.25 N up to 40 N; 20 000 timed calls.
    fn default() -> Self {
        BenchmarkSettings {
            model: "rabbit".into(),
            gait: "rabbit".into(),
            eps: 0.1,
            eps_grid: vec![0.02, 0.05, 0.1, 0.2, 0.5],
            ground: Some("mujoco-0.005".into()),
            random_seeds: (1..=8).collect(),
            random_amplitude: 10.0,
            tol: 0.25,
            max: 40.0,
            calls: 20_000,
        }
    }
}

impl BenchmarkSettings {
    /// Every setting in its range; the message names it.
    pub fn check(&self) -> Result<(), ExperimentError> {
        let bad = |m: String| Err(ExperimentError::Settings(m));
        for &e in std::iter::once(&self.eps).chain(&self.eps_grid) {
            if let Err(m) = crate::limits::OBSERVER_EPS.check(e) {
                return bad(format!("eps: {m}"));
            }
        }
        if self.eps_grid.is_empty() {
            return bad("eps_grid: give at least one ε".into());
        }
        if self.random_seeds.is_empty() || self.random_seeds.len() > 1000 {
            return bad("random_seeds: give 1 to 1000 seeds".into());
        }
        if let Err(m) = crate::limits::FORCE.check(self.random_amplitude) {
            return bad(format!("random_amplitude: {m}"));
        }
        super::tolerance::check_search(&[0.1], self.tol, self.max)
            .map_err(ExperimentError::Settings)?;
        if let Some(g) = &self.ground {
            GroundChoice::parse(g)?;
        }
        if !(1..=10_000_000).contains(&self.calls) {
            return bad(format!("calls: {} is not in 1..=10000000", self.calls));
        }
        Ok(())
    }
}

/// An observer's tuning in one row: the common ε or its own best.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Tuning {
    /// The common ε.
    Common,
    /// Its best ε on the grid.
    Best,
}

/// One observer's push tolerance at one ε of the grid.
#[derive(Debug, Clone, Serialize)]
pub struct TuningPoint {
    /// The controller (`observer.kind`).
    pub controller: String,
    /// ε, s (`None` for the nominal controller and the ideal compensation).
    pub eps: Option<f64>,
    /// The largest backward push survived, N.
    pub backward: f64,
    /// The largest forward push survived, N.
    pub forward: f64,
}

/// One case for one controller at one tuning.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    /// The case.
    pub case: String,
    /// The controller (`observer.kind`).
    pub controller: String,
    /// Common or best ε (the nominal controller and the ideal compensation: common).
    pub tuning: Tuning,
    /// ε, s (`None` without an observer).
    pub eps: Option<f64>,
    /// The case's runs.
    pub runs: usize,
    /// The fraction of them walked to the end.
    pub survival: f64,
    /// Mean steps walked.
    pub steps: f64,
    /// RMS ‖y‖ over the runs, rad (mean over the runs).
    pub rms_output: f64,
    /// RMS ‖d̂ − d‖ while a disturbance acts, N·m (mean over the runs; the observers that
    /// estimate `d` only — not the ESO — and the nominal controller, whose `d̂ = 0`).
    pub rms_ed: Option<f64>,
    /// RMS ‖Π_d (d̂ − d)‖, N·m (pinned plant only; not the ideal compensation, whose
    /// compensation is `Π_d d` by definition).
    pub rms_compensation_error: Option<f64>,
    /// Peak ‖u‖, N·m (the largest over the runs).
    pub peak_torque: f64,
    /// RMS ‖u − u₀‖ over 0.5–2 s against the noise-free run, N·m (the noise case only).
    pub torque_noise: Option<f64>,
}

/// The cost of one call of the component (`runtime`) with a controller, measured here.
#[derive(Debug, Clone, Serialize)]
pub struct CallCost {
    /// The controller.
    pub controller: String,
    /// Mean wall time per call, µs.
    pub micros_per_call: f64,
}

/// The benchmark's result.
#[derive(Debug, Clone, Serialize)]
pub struct Benchmark {
    /// What ran.
    pub settings: BenchmarkSettings,
    /// Every observer's tolerance at every ε of the grid, and the two without an ε.
    pub tuning: Vec<TuningPoint>,
    /// Each observer's best ε.
    pub best_eps: Vec<(String, f64)>,
    /// One row per case, controller and tuning.
    pub rows: Vec<BenchRow>,
    /// The cost per call.
    pub cost: Vec<CallCost>,
}

/// A case: its name and its scenarios (a random set has several), from the paper's scenario.
type CaseRuns = (String, Vec<Scenario>);

/// The cases' scenarios from `base` (the paper's, 200 Hz time series).
fn cases(
    base: &Scenario,
    s: &BenchmarkSettings,
    models: &ModelCache,
) -> Result<Vec<CaseRuns>, ExperimentError> {
    let links: Vec<String> = crate::with_model!(base.model(), m => m.link_names.iter().filter(|l| !l.is_empty()).cloned().collect());
    let mismatch = |factor: f64| {
        let links = links.clone();
        base.derive(
            move |f| {
                f.mismatch = links
                    .iter()
                    .map(|l| MismatchSection {
                        link: l.clone(),
                        mass: factor,
                        inertia: factor,
                        length: 1.0,
                    })
                    .collect()
            },
            models,
        )
    };
    let mut out: Vec<CaseRuns> = vec![
        ("paper push".into(), vec![base.clone()]),
        ("links +20 %".into(), vec![mismatch(1.2)?]),
        ("links −20 %".into(), vec![mismatch(0.8)?]),
        (
            "sensor noise".into(),
            vec![base.derive(|f| f.noise = Some(noise()), models)?],
        ),
        (
            "quantisation 1 kHz".into(),
            vec![base.derive(
                |f| {
                    f.controller.rate = Some(1000.0);
                    f.controller.quantization = Some(QUANTIZATION);
                },
                models,
            )?],
        ),
        (
            "1 kHz, 1 ms delay".into(),
            vec![base.derive(
                |f| {
                    f.controller.rate = Some(1000.0);
                    f.controller.delay = 1;
                },
                models,
            )?],
        ),
    ];
    let random = s
        .random_seeds
        .iter()
        .map(|&seed| {
            base.derive(
                |f| f.disturbances[0].profile = random_pushes(seed, s.random_amplitude, f.duration),
                models,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    out.push((
        format!(
            "random pushes {} N",
            crate::disturbance::num(s.random_amplitude)
        ),
        random,
    ));
    if let Some(g) = &s.ground {
        let g = GroundChoice::parse(g)?;
        out.push((format!("ground {}", g.name), vec![g.apply(base, models)?]));
    }
    Ok(out)
}

/// A train of hip pushes from `seed`: trapezoids of 0.1 s (20 ms ramps: a scenario's
/// disturbance may jump only at impacts), one in every 0.5–1.5 s (uniform), each of
/// ±(0.5–1)·`a` (uniform, random sign) — the random family of the ISS study
/// ([`super::iss::Family::RandomPulses`]) with its steps ramped.
pub fn random_pushes(seed: u64, a: f64, duration: f64) -> Profile {
    Profile::Sum {
        parts: (super::iss::pulse_train(seed, a, duration).into_iter())
            .map(|(start, magnitude)| Profile::Trapezoid {
                start,
                full: start + 0.02,
                hold_end: start + 0.08,
                end: start + 0.1,
                magnitude,
            })
            .collect(),
    }
}

/// Encoder resolution of the quantisation case: 14 bits a turn, rad.
pub const QUANTIZATION: f64 = std::f64::consts::TAU / 16384.0;

/// The sensor noise of the noise case, `examples/scenarios/sensor-noise.toml`'s: 1e-4 rad on
/// q, 1e-3 rad/s on q̇, at 1 kHz, seed 7.
fn noise() -> NoiseSection {
    NoiseSection {
        q_std: PerJoint::All(1e-4),
        qd_std: PerJoint::All(1e-3),
        rate: 1000.0,
        seed: 7,
    }
}

/// `sc` with the controller `kind` at `eps` (ignored without an observer); an observer that
/// runs on a clock only gets one at [`CLOCK_ONLY_RATE`] where `sc` has none (on the pinned
/// plant; the floating plant samples the controller at its steps).
fn with_controller(
    sc: &Scenario,
    kind: &str,
    eps: f64,
    models: &ModelCache,
) -> Result<Scenario, ExperimentError> {
    let floating = sc.is_floating();
    Ok(sc.derive(
        |f| {
            f.observer = f.observer.with_kind(kind);
            f.observer
                .settings
                .insert("eps".into(), toml::Value::Float(eps));
            let clock_only = crate::observer::registry::parse(kind, &f.observer.settings)
                .is_ok_and(|c| c.clock_only());
            if clock_only && !floating && f.controller.rate.is_none() {
                f.controller.rate = Some(CLOCK_ONLY_RATE);
            }
        },
        models,
    )?)
}

/// What one run gives the metrics.
#[derive(Debug, Clone, Default)]
struct RunMetrics {
    walked: bool,
    steps: f64,
    rms_output: f64,
    rms_ed: f64,
    rms_compensation_error: Option<f64>,
    peak_torque: f64,
    /// (t, u) of the samples in 0.5–2 s.
    early_torques: Vec<(f64, Vec<f64>)>,
}

/// Run `sc` and measure it.
fn measure(sc: &Scenario) -> Result<RunMetrics, ExperimentError> {
    if sc.is_floating() {
        let st = crate::with_model!(sc.model(), m => sc.run_stats(m))?;
        return Ok(RunMetrics {
            walked: !st.run.fell,
            steps: st.run.steps as f64,
            rms_output: st.rms_output_norm,
            rms_ed: st.rms_ed_during_push,
            peak_torque: st.peak_torque_norm,
            ..RunMetrics::default()
        });
    }
    crate::with_model!(sc.model(), m => {
        let r = sc.run(m)?;
        let (g, mut data) = (&r.built.gait, crate::model::Data::new(m));
        let mut sum = 0.0;
        for x in &r.result.samples {
            let m_inv = crate::model::crba(m, &mut data, &x.q)
                .try_inverse()
                .unwrap_or_else(crate::model::MatN::zeros);
            let e = crate::control::project_at(g, &x.q, &m_inv, &(x.dhat - x.d))
                .map(|v| v.norm_squared())
                .unwrap_or(f64::NAN);
            sum += e;
        }
        let n = r.result.samples.len().max(1) as f64;
        Ok(RunMetrics {
            walked: !r.stats.run.fell,
            steps: r.stats.run.steps as f64,
            rms_output: r.stats.rms_output_norm,
            rms_ed: r.stats.rms_ed_during_push,
            rms_compensation_error: Some((sum / n).sqrt()),
            peak_torque: r.stats.peak_torque_norm,
            early_torques: (r.result.samples.iter())
                .filter(|x| (0.5..=2.0).contains(&x.t))
                .map(|x| (x.t, x.u.as_slice().to_vec()))
                .collect(),
        })
    })
}

/// RMS ‖u − u₀‖ over the samples both runs have at the same time.
fn torque_noise(noisy: &[(f64, Vec<f64>)], clean: &[(f64, Vec<f64>)]) -> Option<f64> {
    let pairs: Vec<f64> = noisy
        .iter()
        .zip(clean)
        .filter(|(a, b)| (a.0 - b.0).abs() < 1e-9)
        .map(|(a, b)| a.1.iter().zip(&b.1).map(|(x, y)| (x - y).powi(2)).sum())
        .collect();
    (!pairs.is_empty()).then(|| (pairs.iter().sum::<f64>() / pairs.len() as f64).sqrt())
}

/// The tolerance at every ε, and each observer's best ε.
type Tuned = (Vec<TuningPoint>, Vec<(String, f64)>);

/// Every observer's push tolerance at every ε of the grid (and the nominal controller's and
/// the ideal compensation's), and each observer's best ε.
fn tune(
    base: &Scenario,
    s: &BenchmarkSettings,
    models: &ModelCache,
) -> Result<Tuned, ExperimentError> {
    let mut jobs: Vec<(&str, Option<f64>)> = vec![("none", None), ("ideal", None)];
    for o in OBSERVERS {
        let mut grid = s.eps_grid.clone();
        grid.push(s.eps);
        grid.sort_by(f64::total_cmp);
        grid.dedup();
        jobs.extend(grid.into_iter().map(|e| (o, Some(e))));
    }
    let limits = (jobs.iter())
        .flat_map(|&(o, e)| [(o, e, -1.0), (o, e, 1.0)])
        .collect::<Vec<_>>()
        .par_iter()
        .map(|&(o, e, d)| {
            let sc = with_controller(base, o, e.unwrap_or(s.eps), models)?;
            push_limit(&sc, models, sc.file.controller.eps_c, o, d, s.tol, s.max)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let points: Vec<TuningPoint> = jobs
        .iter()
        .zip(limits.chunks(2))
        .map(|(&(o, eps), p)| TuningPoint {
            controller: o.into(),
            eps,
            backward: p[0].limit,
            forward: p[1].limit,
        })
        .collect();
    let best = OBSERVERS
        .iter()
        .map(|&o| {
            let mut mine: Vec<&TuningPoint> = points
                .iter()
                .filter(|p| p.controller == o && s.eps_grid.contains(&p.eps.unwrap_or(-1.0)))
                .collect();
            mine.sort_by(|a, b| {
                (b.backward.total_cmp(&a.backward))
                    .then(b.forward.total_cmp(&a.forward))
                    .then(a.eps.unwrap_or(0.0).total_cmp(&b.eps.unwrap_or(0.0)))
            });
            (o.to_string(), mine[0].eps.unwrap_or(s.eps))
        })
        .collect();
    Ok((points, best))
}

/// The cost per call of the component with each controller but the ideal one (which needs the
/// true disturbance), stepped at 1 kHz along the orbit's first 0.2 s (the start, moved by
/// its velocity), over and over.
fn call_costs(base: &Scenario, s: &BenchmarkSettings) -> Result<Vec<CallCost>, ExperimentError> {
    use crate::runtime::{AnyController, ControllerOptions};
    let err = |e: crate::runtime::RuntimeError| ExperimentError::Settings(e.to_string());
    let (q0, qd0): (Vec<f64>, Vec<f64>) = crate::with_model!(base.model(), m => {
        let b = base.build(m)?;
        let zd = crate::gait::analyze(m, &b.gait, 0.0)
            .map_err(|e| ExperimentError::Settings(format!("the gait: {e}")))?;
        let (q0, qd0) = zd.orbit_start();
        (q0.as_slice().to_vec(), qd0.as_slice().to_vec())
    });
    let mut out = Vec::new();
    for kind in CONTROLLERS.iter().filter(|k| **k != "ideal") {
        let opts = ControllerOptions::parse(&format!("observer = \"{kind}\"\neps = {}", s.eps))
            .map_err(err)?;
        let mut c = AnyController::build(&s.model, &s.gait, &opts).map_err(err)?;
        let mut u = vec![0.0; q0.len() - 1];
        let mut q = q0.clone();
        let t0 = std::time::Instant::now();
        for k in 0..s.calls {
            let t = k as f64 * 1e-3;
            for (qi, (a, v)) in q.iter_mut().zip(q0.iter().zip(&qd0)) {
                *qi = a + v * (t % 0.2);
            }
            c.step_slices(t, &q, &qd0, false, None, None, &mut u)
                .map_err(err)?;
        }
        out.push(CallCost {
            controller: kind.to_string(),
            micros_per_call: t0.elapsed().as_secs_f64() * 1e6 / s.calls as f64,
        });
    }
    Ok(out)
}

/// Run the benchmark on all cores.
pub fn benchmark(s: &BenchmarkSettings) -> Result<Benchmark, ExperimentError> {
    s.check()?;
    let models = ModelCache::default();
    let base = PaperSettings {
        model: s.model.clone(),
        gait: s.gait.clone(),
        ..PaperSettings::default()
    }
    .scenario(&models)?;
    let (tuning, best_eps) = tune(&base, s, &models)?;
    let cases = cases(&base, s, &models)?;
    let mut jobs: Vec<(usize, &str, Tuning, Option<f64>)> = Vec::new();
    for c in 0..cases.len() {
        for kind in CONTROLLERS {
            jobs.push((
                c,
                kind,
                Tuning::Common,
                OBSERVERS.contains(&kind).then_some(s.eps),
            ));
            if let Some((_, e)) = best_eps.iter().find(|(o, _)| o == kind) {
                jobs.push((c, kind, Tuning::Best, Some(*e)));
            }
        }
    }
    let runs: Vec<(usize, usize, usize)> = (jobs.iter().enumerate())
        .flat_map(|(j, &(c, ..))| (0..cases[c].1.len()).map(move |k| (j, c, k)))
        .collect();
    let measured = runs
        .par_iter()
        .map(|&(j, c, k)| {
            let (_, kind, _, eps) = jobs[j];
            measure(&with_controller(
                &cases[c].1[k],
                kind,
                eps.unwrap_or(s.eps),
                &models,
            )?)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let rows = rows_of(&cases, &jobs, &runs, &measured);
    Ok(Benchmark {
        settings: s.clone(),
        tuning,
        best_eps,
        rows,
        cost: call_costs(&base, s)?,
    })
}

/// The table from the runs' metrics.
fn rows_of(
    cases: &[CaseRuns],
    jobs: &[(usize, &str, Tuning, Option<f64>)],
    runs: &[(usize, usize, usize)],
    measured: &[RunMetrics],
) -> Vec<BenchRow> {
    let of = |j: usize| -> Vec<&RunMetrics> {
        (runs.iter().zip(measured))
            .filter(|((jj, ..), _)| *jj == j)
            .map(|(_, m)| m)
            .collect()
    };
    let clean = |kind: &str, tuning: Tuning| {
        let j = jobs
            .iter()
            .position(|&(c, k, t, _)| c == 0 && k == kind && t == tuning)?;
        of(j).first().map(|m| m.early_torques.clone())
    };
    (jobs.iter().enumerate())
        .map(|(j, &(c, kind, tuning, eps))| {
            let ms = of(j);
            let n = ms.len() as f64;
            let mean = |f: &dyn Fn(&RunMetrics) -> f64| ms.iter().map(|m| f(m)).sum::<f64>() / n;
            let comp: Option<Vec<f64>> = ms.iter().map(|m| m.rms_compensation_error).collect();
            let noisy = cases[c].0 == "sensor noise";
            BenchRow {
                case: cases[c].0.clone(),
                controller: kind.into(),
                tuning,
                eps,
                runs: ms.len(),
                survival: mean(&|m| if m.walked { 1.0 } else { 0.0 }),
                steps: mean(&|m| m.steps),
                rms_output: mean(&|m| m.rms_output),
                rms_ed: (!["eso", "ideal"].contains(&kind)).then(|| mean(&|m| m.rms_ed)),
                rms_compensation_error: comp
                    .filter(|_| kind != "ideal")
                    .map(|v| v.iter().sum::<f64>() / n),
                peak_torque: ms.iter().map(|m| m.peak_torque).fold(0.0, f64::max),
                torque_noise: noisy
                    .then(|| {
                        clean(kind, tuning).and_then(|c| torque_noise(&ms[0].early_torques, &c))
                    })
                    .flatten(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_pushes_are_ramped_pulses_of_the_amplitudes_range_that_never_overlap() {
        let Profile::Sum { parts } = random_pushes(3, 10.0, 15.0) else {
            panic!("not a sum")
        };
        assert!(parts.len() >= 9, "{} pulses in 15 s", parts.len());
        let mut last_end = 0.0;
        for p in &parts {
            let Profile::Trapezoid {
                start,
                full,
                hold_end,
                end,
                magnitude,
            } = *p
            else {
                panic!("{p:?}")
            };
            assert!(
                start >= last_end + 0.5 && start <= last_end + 1.5 + 1e-12,
                "{p:?}"
            );
            assert!((full - start - 0.02).abs() < 1e-12 && (end - hold_end - 0.02).abs() < 1e-12);
            assert!((5.0..=10.0).contains(&magnitude.abs()), "{p:?}");
            last_end = end;
        }
        assert!(last_end < 15.0);
        // Both signs, and the same train from the same seed.
        assert!(parts
            .iter()
            .any(|p| matches!(p, Profile::Trapezoid { magnitude, .. } if *magnitude < 0.0)));
        assert!(parts
            .iter()
            .any(|p| matches!(p, Profile::Trapezoid { magnitude, .. } if *magnitude > 0.0)));
        assert_eq!(random_pushes(3, 10.0, 15.0), Profile::Sum { parts });
        assert_ne!(random_pushes(4, 10.0, 15.0), random_pushes(3, 10.0, 15.0));
    }

    #[test]
    fn torque_noise_pairs_samples_by_time() {
        let clean = vec![(0.5, vec![1.0, 0.0]), (0.6, vec![2.0, 0.0])];
        let noisy = vec![(0.5, vec![1.0, 3.0]), (0.6, vec![2.0, 4.0])];
        // RMS of ‖(0, 3)‖ and ‖(0, 4)‖: √((9 + 16)/2).
        let got = torque_noise(&noisy, &clean).unwrap();
        assert!((got - 12.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(torque_noise(&noisy[..1], &clean[1..]), None);
    }

    #[test]
    fn settings_out_of_range_are_refused_by_name() {
        for (s, says) in [
            (
                BenchmarkSettings {
                    eps: 0.0,
                    ..Default::default()
                },
                "eps",
            ),
            (
                BenchmarkSettings {
                    eps_grid: vec![],
                    ..Default::default()
                },
                "eps_grid",
            ),
            (
                BenchmarkSettings {
                    random_seeds: vec![],
                    ..Default::default()
                },
                "random_seeds",
            ),
            (
                BenchmarkSettings {
                    tol: 50.0,
                    ..Default::default()
                },
                "tol",
            ),
            (
                BenchmarkSettings {
                    ground: Some("mujuco".into()),
                    ..Default::default()
                },
                "mujuco",
            ),
            (
                BenchmarkSettings {
                    calls: 0,
                    ..Default::default()
                },
                "calls",
            ),
        ] {
            let e = s.check().unwrap_err().to_string();
            assert!(e.contains(says), "{says}: {e}");
        }
        BenchmarkSettings::default().check().unwrap();
    }
}
