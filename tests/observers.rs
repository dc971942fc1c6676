//! The observer family beside the NDOB (issue 30, item 1): the generalized-momentum observer
//! (`observer::momentum`) — its estimate's dynamics against the closed form, its rule at the
//! impact (the reset's `r⁺ = r⁻`, and without it the impulse `(p⁺ − p⁻)/ε`), and the paper's
//! push through a scenario file, continuous and on a 1 kHz clock, and the component; and the
//! extended-state observer on the outputs (`observer::eso`): its filter of `Π_d d`, `Π_d B = I`
//! at every configuration, its two impact rules, and the paper's push by every path; and the
//! Kalman filter (`observer::kalman`): its estimate on the Riccati curve's closed form through
//! the impacts, its variance's growth there, and the paper's push by every path; and the
//! extended Kalman filter on `[q, q̇, d]` (`observer::ekf`, on a clock only): every joint's
//! disturbance, the unactuated one's too, through the impacts, and the paper's push by every
//! path.

mod common;
use common::*;
use hzd_ndob::control::Controller;
use hzd_ndob::disturbance::*;
use hzd_ndob::gait::*;
use hzd_ndob::model::*;
use hzd_ndob::observer::*;
use hzd_ndob::scenario::Scenario;
use hzd_ndob::sim::*;
use std::sync::Arc;

/// The constant generalised disturbance of the filter tests (no torque on the unactuated joint).
const CONSTANT: [f64; 5] = [0.0, 2.0, -1.5, 1.0, 0.8];

/// A 3 s run from the orbit of `g` under `CONSTANT` from t = 0, with `compensation`, at tight
/// tolerances, sampled at 200 Hz.
fn under_constant(m: &Model<5>, g: &Gait<5>, compensation: Compensation<5>) -> SimResult<5> {
    under_constant_on(m, g, compensation, None)
}

/// [`under_constant`] with the controller and observer on `clock`.
fn under_constant_on(
    m: &Model<5>,
    g: &Gait<5>,
    compensation: Compensation<5>,
    clock: Option<ControllerClock>,
) -> SimResult<5> {
    let zd = analyze(m, g, 0.0).unwrap();
    let ctrl = Controller::from_time_constant(0.1).unwrap();
    let d = Disturbance::Generalised {
        vector: VecN::<5>::from_column_slice(&CONSTANT),
        profile: Profile::Step {
            time: 0.0,
            magnitude: 1.0,
        },
        onset: Onset::Time,
    };
    let s = SimSettings {
        duration: 3.0,
        output_rate: 200.0,
        tol: hzd_ndob::sim::ode::Tolerances {
            rtol: 1e-10,
            atol: 1e-12,
            ..Default::default()
        },
        ..SimSettings::default()
    };
    let (q0, qd0) = zd.orbit_start();
    let mut cfg = LoopConfig::new(compensation, Some(d));
    cfg.clock = clock;
    simulate_loop(m, g, &ctrl, &cfg, &q0, &qd0, &s, zd.step_time)
}

/// The paper's push scenario (`examples/scenarios/paper-ndob-push.toml`) with its `[observer]`
/// table replaced by `observer` and the lines `extra` added to `[controller]`.
fn paper_scenario(observer: &str, extra: &str) -> String {
    paper_file_with(
        observer,
        &format!("[controller]\neps_c = 0.1\nsaturate = false\n{extra}"),
    )
}

/// The component built from the options text `options` on RABBIT's shipped gait, stepped 50
/// times at 1 kHz along the orbit: every torque finite.
fn component_runs_the_orbit(options: &str) {
    let m = rabbit();
    let opts = hzd_ndob::runtime::ControllerOptions::parse(options).unwrap();
    let mut any = hzd_ndob::runtime::AnyController::build("rabbit", "rabbit", &opts).unwrap();
    let zd = analyze(&m, &shipped_gait(&m), 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let mut u = [0.0; 4];
    for k in 0..50 {
        let t = k as f64 * 1e-3;
        let q = q0 + qd0 * t;
        any.step_slices(t, q.as_slice(), qd0.as_slice(), false, None, None, &mut u)
            .unwrap();
        assert!(u.iter().all(|x| x.is_finite()), "{options}: {u:?}");
    }
}

fn momentum(eps: f64, reset: bool, m: &Model<5>, g: &Gait<5>) -> Compensation<5> {
    let o = MomentumObserver {
        eps,
        reset,
        nu2: nu2_over_gait(m, g),
    };
    Compensation::Observer(Arc::new(o))
}

/// Under a constant generalised disturbance the residual obeys `ṙ = (d − r)/ε`: from `d̂(0) = 0`,
/// `d̂(t) = (1 − e^{−t/ε}) d` until the first impact, on every joint alike; with the reset the
/// estimate is continuous through every impact, and without it jumps by `(p⁺ − p⁻)/ε` with
/// `p = M(q) q̇` before and after (relabelled).
#[test]
fn the_momentum_residual_is_a_first_order_filter_and_its_reset_keeps_it_through_the_impact() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let c = VecN::<5>::from_column_slice(&CONSTANT);
    for reset in [true, false] {
        let eps = 0.05;
        let r = under_constant(&m, &g, momentum(eps, reset, &m, &g));
        assert!(!r.fell, "{:?}", r.fall_reason);
        let t1 = r.impacts[0].t;
        for x in r.samples.iter().filter(|x| x.t > 0.0 && x.t < t1) {
            let want = c * (1.0 - (-x.t / eps).exp());
            assert!(
                (x.dhat - want).amax() < 1e-6 * c.amax(),
                "t = {}: {:?} against {want:?}",
                x.t,
                x.dhat
            );
        }
        let mut data = Data::new(&m);
        for i in &r.impacts {
            let jumped = i.dhat_plus - i.dhat_minus;
            let want = if reset {
                VecN::<5>::zeros()
            } else {
                let p_minus = *crba(&m, &mut data, &i.q_minus) * i.qd_minus;
                let p_plus = *crba(&m, &mut data, &i.q_plus) * i.qd_plus;
                (p_plus - p_minus) / eps
            };
            assert!(
                (jumped - want).amax() <= 1e-9 * (1.0 + want.amax()),
                "reset {reset}: the estimate jumped by {jumped:?}, not {want:?}"
            );
        }
    }
}

/// By name in a scenario file (`kind = "momentum"`), continuous and on a 1 kHz clock, the
/// momentum observer walks the paper's push as the NDOB does (the nominal controller stops);
/// a wrong setting is refused at its line; the component takes it by its options.
#[test]
fn the_momentum_observer_walks_the_paper_push_from_a_scenario_file_and_the_component() {
    let m = rabbit();
    let with = paper_scenario;
    for extra in ["", "rate = 1000.0"] {
        let sc = Scenario::parse(
            &with("[observer]\nkind = \"momentum\"\neps = 0.1", extra),
            "s.toml",
        )
        .unwrap();
        let r = sc.run(&m).unwrap();
        assert!(!r.result.fell, "{extra}: {:?}", r.result.fall_reason);
        assert!(r.result.steps > 25, "{extra}: {} steps", r.result.steps);
        let sc = Scenario::parse(&with("[observer]\nkind = \"none\"", extra), "s.toml").unwrap();
        assert!(
            sc.run(&m).unwrap().result.fell,
            "{extra}: the nominal controller walked"
        );
    }
    for (observer, says) in [
        ("[observer]\nkind = \"momentum\"\neps = -1.0", "eps"),
        ("[observer]\nkind = \"momentum\"\nreset = \"yes\"", "reset"),
        (
            "[observer]\nkind = \"momentum\"\nrest = true",
            "unknown field `rest`",
        ),
    ] {
        let e = Scenario::parse(&with(observer, ""), "s.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "{observer}: {e}");
    }
    component_runs_the_orbit("observer = \"momentum\"\neps = 0.1");
}

fn eso(eps: f64, impact: EsoImpact, m: &Model<5>, g: &Gait<5>) -> Compensation<5> {
    let o = ExtendedStateObserver {
        eps,
        impact,
        nu2: nu2_over_gait(m, g),
        gait: Arc::new(g.clone()),
    };
    Compensation::Observer(Arc::new(o))
}

/// Under a constant matched disturbance `d = B c` (no torque on the unactuated joint)
/// `Π_d d = c` at every q, so the observer's estimate is `d̂ = (1 − e^{−t/ε}) d` — through every
/// impact with `at_impact = "hold"`, restarting from 0 at each one with `"zero"` — and its
/// unactuated entry stays 0; at every impact `Π_d(q⁺) d̂⁺` is `Π_d(q⁻) d̂⁻` (hold) or 0 (zero),
/// formed independently from the gait's outputs.
#[test]
fn the_extended_state_observer_filters_the_matched_disturbance_and_holds_or_zeroes_it_at_impacts() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let c = VecN::<5>::from_column_slice(&CONSTANT);
    let mut data = Data::new(&m);
    let mut project = |q: &VecN<5>, w: &VecN<5>| {
        let m_inv = crba(&m, &mut data, q).try_inverse().unwrap();
        hzd_ndob::control::project_at(&g, q, &m_inv, w).unwrap()
    };
    for impact in [EsoImpact::Hold, EsoImpact::Zero] {
        let eps = 0.05;
        let r = under_constant(&m, &g, eso(eps, impact, &m, &g));
        assert!(!r.fell, "{:?}", r.fall_reason);
        assert!(r.impacts.len() >= 3, "{} impacts", r.impacts.len());
        for x in r.samples.iter().filter(|x| x.t > 0.0) {
            let since = match impact {
                EsoImpact::Hold => x.t,
                EsoImpact::Zero => {
                    x.t - r
                        .impacts
                        .iter()
                        .map(|i| i.t)
                        .filter(|t| *t <= x.t)
                        .fold(0.0, f64::max)
                }
            };
            let want = c * (1.0 - (-since / eps).exp());
            assert!(
                (x.dhat - want).amax() < 1e-6 * c.amax(),
                "{impact:?}, t = {}: {:?} against {want:?}",
                x.t,
                x.dhat
            );
        }
        for i in &r.impacts {
            assert_eq!(i.dhat_plus[0], 0.0);
            let (before, after) = (
                project(&i.q_minus, &i.dhat_minus),
                project(&i.q_plus, &i.dhat_plus),
            );
            // Π_d B = I: the compensation is the estimate's actuated part at both configurations.
            let tau = VecN::<5>::from_fn(|k, _| if k < 4 { i.dhat_minus[k + 1] } else { 0.0 });
            assert!(
                (before - tau).amax() < 1e-9 * c.amax(),
                "{before:?} against {tau:?}"
            );
            let want = match impact {
                EsoImpact::Hold => before,
                EsoImpact::Zero => VecN::<5>::zeros(),
            };
            assert!(
                (after - want).amax() < 1e-9 * c.amax(),
                "{impact:?}: Π_d d̂ after the impact {after:?}, not {want:?}"
            );
        }
    }
}

/// Under the paper's push (not matched) the estimate's compensation `Π_d d̂` is the first-order
/// filter of the ideal one, `Π_d d`, along the motion (which lags it: `Π_d(q) d` swings within a
/// step and jumps at the impact); and by name in a scenario file (`kind = "eso"`),
/// continuous and on a 1 kHz clock, the robot walks where the nominal controller stops; a
/// wrong setting is refused with its key; the component takes it by its options.
#[test]
fn the_extended_state_observer_walks_the_paper_push_by_every_path() {
    let m = rabbit();
    let with = paper_scenario;
    let g = shipped_gait(&m);
    let mut data = Data::new(&m);
    for extra in ["", "rate = 1000.0"] {
        for impact in ["hold", "zero"] {
            let sc = Scenario::parse(
                &with(
                    &format!("[observer]\nkind = \"eso\"\neps = 0.1\nat_impact = \"{impact}\""),
                    extra,
                ),
                "s.toml",
            )
            .unwrap();
            let r = sc.run(&m).unwrap();
            assert!(
                !r.result.fell,
                "{extra} {impact}: {:?}",
                r.result.fall_reason
            );
            assert!(
                r.result.steps > 25,
                "{extra} {impact}: {} steps",
                r.result.steps
            );
            // From each impact to the next, the filter of Π_d d along the recorded motion
            // (exact for an input linear between samples), from the recorded estimate after the
            // impact, gives the recorded estimate at every sample.
            let x = &r.result.samples;
            let (mut worst, mut scale) = (0.0f64, 0.0f64);
            let mut tau: Option<VecN<5>> = None;
            for k in 1..x.len() {
                let mut at = |x: &hzd_ndob::sim::Sample<5>, w: &VecN<5>| {
                    let m_inv = crba(&m, &mut data, &x.q).try_inverse().unwrap();
                    hzd_ndob::control::project_at(&g, &x.q, &m_inv, w).unwrap()
                };
                let (a, b) = (&x[k - 1], &x[k]);
                if a.step != b.step || b.t - a.t < 1e-9 || b.t < 2.5 || b.t > 6.0 {
                    tau = None;
                    continue;
                }
                let (pa, pb) = (at(a, &a.d), at(b, &b.d));
                let prev = tau.unwrap_or_else(|| at(a, &a.dhat));
                let (h, eps) = (b.t - a.t, 0.1);
                let e = (-h / eps).exp();
                // τ̇ = (p(t) − τ)/ε with p linear from pa to pb over h.
                let slope = (pb - pa) / h;
                let next = pb - slope * eps + (prev - pa + slope * eps) * e;
                let got = at(b, &b.dhat);
                worst = worst.max((got - next).amax());
                scale = scale.max(pb.amax());
                tau = Some(next);
            }
            // On the clock the estimate is held for up to 1 ms between updates and filters a
            // difference quotient: measured 3.2 % there, 0.2 % in the flow.
            let limit = if extra.is_empty() { 2e-3 } else { 5e-2 };
            assert!(
                worst < limit * scale,
                "{extra} {impact}: Π_d d̂ is off the filter of Π_d d by {worst} (of {scale})"
            );
        }
    }
    for (observer, says) in [
        ("[observer]\nkind = \"eso\"\neps = 0.0", "eps"),
        (
            "[observer]\nkind = \"eso\"\nat_impact = \"keep\"",
            "at_impact",
        ),
        ("[observer]\nkind = \"eso\"\nreset = true", "\"momentum\""),
    ] {
        let e = Scenario::parse(&with(observer, ""), "s.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "{observer}: {e}");
    }
    component_runs_the_orbit("observer = \"eso\"\neps = 0.1\nat_impact = \"zero\"");
}

/// Every setting of every registered observer reaches the observer through the component's
/// options (Python's keywords, C's options text) — no observer's key is one the component takes
/// for itself (as `impact` is), which would swallow it silently.
#[test]
fn no_observer_setting_is_swallowed_by_the_components_own_options() {
    for name in observer_names() {
        let defaults = registry::parse(&name, &toml::Table::new())
            .unwrap()
            .settings();
        assert!(!defaults.is_empty() || name == "none", "{name}");
        for (key, value) in &defaults {
            let text = format!("observer = \"{name}\"\n{key} = {value}");
            let opts = hzd_ndob::runtime::ControllerOptions::parse(&text)
                .unwrap_or_else(|e| panic!("{text}: {e}"));
            assert_eq!(
                opts.observer_settings.get(key),
                Some(value),
                "{name}.{key}: taken by the component, not handed to the observer"
            );
        }
    }
}

/// Under a constant generalised disturbance `c` the Kalman filter's error `e = c − d̂` obeys
/// `ė = −k(t) e` with `k = π/ε` on the Riccati curve, so from each reset `(t_k, π_k, e_k)`,
/// `e(t) = e_k / (cosh λτ + π_k sinh λτ)`; at each impact `d̂⁺ = d̂⁻` and the variance grows by
/// `impact_variance` — here followed independently, impact by impact, from the recorded times.
#[test]
fn the_kalman_filter_follows_its_riccati_closed_form_through_the_impacts() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let c = VecN::<5>::from_column_slice(&CONSTANT);
    for impact_variance in [0.0, 20.0] {
        let f = KalmanFilter {
            eps: 0.2,
            prior: 3.0,
            impact_variance,
            nu2: nu2_over_gait(&m, &g),
        };
        let r = under_constant(&m, &g, Compensation::Observer(Arc::new(f)));
        assert!(!r.fell, "{:?}", r.fall_reason);
        assert!(r.impacts.len() >= 3);
        // The resets: the start, then each impact with the variance it had plus the growth.
        let mut resets = vec![(0.0, f.prior, c)];
        for i in &r.impacts {
            assert_eq!(i.dhat_plus, i.dhat_minus, "d̂⁺ = d̂⁻");
            let (t0, pi0, _) = *resets.last().unwrap();
            let pi = f.variance_after(pi0, i.t - t0) + impact_variance;
            resets.push((i.t, pi, c - i.dhat_minus));
        }
        for x in r.samples.iter().filter(|x| x.t > 0.0) {
            let &(t0, pi0, e0) = resets.iter().rev().find(|(t, ..)| *t <= x.t).unwrap();
            let l = (x.t - t0) / f.eps;
            let want = c - e0 / (l.cosh() + pi0 * l.sinh());
            assert!(
                (x.dhat - want).amax() < 1e-6 * c.amax(),
                "impact variance {impact_variance}, t = {}: {:?} against {want:?}",
                x.t,
                x.dhat
            );
        }
    }
}

/// By name (`kind = "kalman"`) from a scenario file, continuous and at 1 kHz, the Kalman filter
/// walks the paper's push; wrong settings are refused by key; the component takes it.
#[test]
fn the_kalman_filter_walks_the_paper_push_from_a_scenario_file_and_the_component() {
    let m = rabbit();
    let with = paper_scenario;
    for extra in ["", "rate = 1000.0"] {
        let sc = Scenario::parse(
            &with(
                "[observer]\nkind = \"kalman\"\neps = 0.1\nprior = 10.0\nimpact_variance = 10.0",
                extra,
            ),
            "s.toml",
        )
        .unwrap();
        let r = sc.run(&m).unwrap();
        assert!(!r.result.fell, "{extra}: {:?}", r.result.fall_reason);
        assert!(r.result.steps > 25, "{extra}: {} steps", r.result.steps);
    }
    for (observer, says) in [
        ("[observer]\nkind = \"kalman\"\nprior = -1.0", "prior"),
        (
            "[observer]\nkind = \"kalman\"\nimpact_variance = 1e9",
            "impact_variance",
        ),
        ("[observer]\nkind = \"kalman\"\neps = 0.0", "eps"),
    ] {
        let e = Scenario::parse(&with(observer, ""), "s.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "{observer}: {e}");
    }
    component_runs_the_orbit("observer = \"kalman\"\neps = 0.1");
}

fn ekf(m: &Model<5>, g: &Gait<5>) -> ExtendedKalmanFilter {
    ExtendedKalmanFilter {
        eps: 0.1,
        q_noise: 1e-4,
        qd_noise: 1e-3,
        prior_std: 10.0,
        impact_std: 2.0,
        nu2: nu2_over_gait(m, g),
    }
}

/// On a 1 kHz clock under a constant generalised disturbance, the extended Kalman filter
/// estimates all of it — the unactuated joint's 0 too, which no output-space observer sees — to
/// 1e-4 of its size by the first impact (its large prior makes it learn fast; measured 7e-7) and
/// 1e-6 N·m at 3 s, after six impacts (measured 5e-10; the impact rule itself is
/// `observer::ekf`'s unit test). Without a clock the run stops at once, saying the filter needs
/// one.
#[test]
fn the_extended_kalman_filter_estimates_every_joints_disturbance_through_the_impacts() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let c = VecN::<5>::from_column_slice(&CONSTANT);
    let clock = ControllerClock {
        rate: 1000.0,
        delay: 0,
        quantization: None,
        impact: ImpactDetection::NextSample,
        discretization: Discretization::Exact,
        motor_lag: None,
    };
    let f = Arc::new(ekf(&m, &g));
    let r = under_constant_on(&m, &g, Compensation::Observer(f.clone()), Some(clock));
    assert!(!r.fell, "{:?}", r.fall_reason);
    assert!(r.impacts.len() >= 4);
    let first = r.impacts[0].t;
    let before = r.samples.iter().rfind(|x| x.t < first).unwrap();
    assert!(
        (before.dhat - c).amax() < 1e-4 * c.amax(),
        "at {} s: {:?}",
        before.t,
        before.dhat
    );
    let last = r.samples.last().unwrap();
    assert!(r.impacts.len() >= 6 && r.impacts.last().unwrap().t < last.t);
    assert!((last.dhat - c).amax() < 1e-6, "at 3 s: {:?}", last.dhat);
    let r = under_constant(&m, &g, Compensation::Observer(f));
    let why = r.fall_reason.unwrap_or_default();
    assert!(r.fell && why.contains("controller clock only"), "{why}");
}

/// By name (`kind = "ekf"`) from a scenario file on a 1 kHz clock, the extended Kalman filter
/// walks the paper's push where the nominal controller falls; without `controller.rate` the
/// file is refused at `observer.kind`; wrong settings are refused by key; the component takes it
/// by its options.
#[test]
fn the_extended_kalman_filter_walks_the_paper_push_from_a_scenario_file_and_the_component() {
    let m = rabbit();
    let with = paper_scenario;
    let all = "[observer]\nkind = \"ekf\"\neps = 0.1\nq_noise = 1e-4\nqd_noise = 1e-3\nprior_std = 10.0\nimpact_std = 2.0";
    let sc = Scenario::parse(&with(all, "rate = 1000.0"), "s.toml").unwrap();
    let r = sc.run(&m).unwrap();
    assert!(!r.result.fell, "{:?}", r.result.fall_reason);
    assert!(r.result.steps > 25, "{} steps", r.result.steps);
    let nominal = Scenario::parse(
        &with("[observer]\nkind = \"none\"", "rate = 1000.0"),
        "s.toml",
    )
    .unwrap()
    .run(&m)
    .unwrap();
    assert!(nominal.result.fell);
    let e = Scenario::parse(&with(all, ""), "s.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("observer.kind")
            && e.contains("controller clock only")
            && e.contains("controller.rate"),
        "{e}"
    );
    for (observer, says) in [
        ("[observer]\nkind = \"ekf\"\nq_noise = 0.0", "q_noise"),
        ("[observer]\nkind = \"ekf\"\nqd_noise = 100.0", "qd_noise"),
        ("[observer]\nkind = \"ekf\"\nprior_std = -1.0", "prior_std"),
        ("[observer]\nkind = \"ekf\"\nimpact_std = 1e9", "impact_std"),
        ("[observer]\nkind = \"ekf\"\nprior = 10.0", "prior"),
    ] {
        let e = Scenario::parse(&with(observer, "rate = 1000.0"), "s.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "{observer}: {e}");
    }
    component_runs_the_orbit("observer = \"ekf\"\neps = 0.1");
}
