//! Sampled-data control (a controller clock): the sampled run approaches the continuous one as
//! the rate grows, the paper's contrast holds at 1 kHz with the exact discretisation, forward
//! Euler is unstable there (a clear verdict, no NaN), the torque is held between samples, the
//! delay shifts the command by one sample, the motor lag is the exponential it claims, and the
//! estimate stays continuous across impacts.

mod common;
use hzd_ndob::control::{nominal, Controller};
use hzd_ndob::gait::Gait;
use hzd_ndob::model::{Data, Model};
use hzd_ndob::scenario::Scenario;
use hzd_ndob::sim::SimResult;

/// The paper's push, 8 s (the push ends at 7 s), with `controller` and `observer` lines added.
fn scenario(controller: &str, observer: &str, output_rate: f64) -> String {
    format!(
        r#"name = "sampled"
duration = 8.0
[model]
name = "rabbit"
[gait]
file = "rabbit"
[controller]
eps_c = 0.1
{controller}
[observer]
eps = 0.1
{observer}
[[disturbance]]
kind = "force"
frame = "hip"
direction = [1.0, 0.0]
profile = {{ kind = "trapezoid", start = 2.0, full = 3.0, hold_end = 6.0, end = 7.0, magnitude = -10.0 }}
[output]
rate = {output_rate}
plots = false
animation = "none"
"#
    )
}

fn run_text(text: &str) -> (SimResult<5>, hzd_ndob::sim::RunStats) {
    let sc = Scenario::parse(text, "sampled.toml").unwrap();
    let m: &Model<5> = sc.model().get().unwrap();
    let r = sc.run(m).unwrap();
    (r.result, r.stats)
}

/// RMS ‖y‖ over the run's samples.
fn rms_y(r: &SimResult<5>) -> f64 {
    (r.samples.iter().map(|s| s.y.norm_squared()).sum::<f64>() / r.samples.len() as f64).sqrt()
}

#[test]
fn at_20_khz_the_sampled_run_approaches_the_continuous_one() {
    for kind in ["hybrid", "none"] {
        let obs = format!("kind = \"{kind}\"");
        let (cont, _) = run_text(&scenario("", &obs, 1000.0));
        let (fast, _) = run_text(&scenario("rate = 20000.0", &obs, 1000.0));
        assert_eq!(cont.fell, fast.fell, "{kind}");
        let (a, b) = (rms_y(&cont), rms_y(&fast));
        assert!((b / a - 1.0).abs() < 0.1, "{kind}: RMS ‖y‖ {b} vs {a}");
        if kind == "none" {
            let (ta, tb) = (cont.fall_time.unwrap(), fast.fall_time.unwrap());
            assert!((ta - tb).abs() < 0.01, "fall at {tb} vs {ta}");
        }
    }
}

#[test]
fn at_1_khz_the_exact_ndob_walks_the_push_the_nominal_controller_stops_and_euler_is_unstable() {
    let (ndob, _) = run_text(&scenario(
        "rate = 1000.0",
        "kind = \"hybrid\"\ndiscretization = \"exact\"",
        200.0,
    ));
    assert!(!ndob.fell, "{:?}", ndob.fall_reason);
    let (nominal, _) = run_text(&scenario("rate = 1000.0", "kind = \"none\"", 200.0));
    assert!(nominal.fell);
    assert!(nominal.fall_reason.unwrap().contains("stopped walking"));
    let (backward, _) = run_text(&scenario(
        "rate = 1000.0",
        "kind = \"hybrid\"\ndiscretization = \"backward_euler\"",
        200.0,
    ));
    assert!(!backward.fell, "{:?}", backward.fall_reason);
    // Euler: 1 ms is above its bound 2 x λ_min(M) (≈ 0.67 ms here): the run ends, in words,
    // with finite numbers everywhere.
    let (euler, stats) = run_text(&scenario(
        "rate = 1000.0",
        "kind = \"hybrid\"\ndiscretization = \"euler\"",
        1000.0,
    ));
    assert!(euler.fell, "Euler at 1 kHz walked");
    assert!(euler.fall_time.unwrap() < 1.0, "{:?}", euler.fall_time);
    for s in &euler.samples {
        for v in s.u.iter().chain(s.dhat.iter()).chain(s.q.iter()) {
            assert!(v.is_finite(), "NaN in the time series at {}", s.t);
        }
    }
    assert!(stats.peak_torque_norm.is_finite() && stats.rms_output_norm.is_finite());
    // Just above its rate bound Euler is stable.
    let (euler_fast, _) = run_text(&scenario(
        "rate = 2000.0",
        "kind = \"hybrid\"\ndiscretization = \"euler\"",
        200.0,
    ));
    assert!(!euler_fast.fell, "{:?}", euler_fast.fall_reason);
}

#[test]
fn a_diverging_observer_is_reported_as_unstable() {
    // Euler at 200 Hz: the estimate grows by |1 − hλ_max(L)| ≈ 14 a sample, and the bound on
    // ‖d̂‖ ends the run within a few samples, before the robot has time to fall.
    let (r, _) = run_text(&scenario(
        "rate = 200.0",
        "kind = \"hybrid\"\ndiscretization = \"euler\"",
        200.0,
    ));
    assert!(r.fell);
    assert_eq!(r.fall.as_ref().map(|f| f.kind()), Some("observer_unstable"));
    let why = r.fall_reason.unwrap();
    assert!(why.contains("observer unstable: ‖d̂‖ ="), "{why}");
    assert!(r.fall_time.unwrap() < 0.1);
}

/// The controller's model, gait and nominal controller, to recompute commands from the record.
fn controller() -> (Model<5>, Gait<5>, Controller) {
    let m = common::rabbit();
    let g = common::shipped_gait(&m);
    (m, g, Controller::from_time_constant(0.1).unwrap())
}

/// Whether an impact lies in `(a, b]`.
fn impact_in(r: &SimResult<5>, a: f64, b: f64) -> bool {
    r.impacts
        .iter()
        .any(|i| i.t > a - 1e-12 && i.t <= b + 1e-12)
}

#[test]
fn the_torque_is_held_between_samples_and_the_delay_shifts_it_by_one_sample() {
    let (m, g, ctrl) = controller();
    let mut data = Data::new(&m);
    let period = 1.0 / 500.0;
    for delay in [0usize, 1] {
        // 500 Hz control, 4 kHz output: 8 output samples a period; the nominal controller (its
        // command is a function of the state at the sample alone).
        let (r, _) = run_text(&scenario(
            &format!("rate = 500.0\ndelay = {delay}"),
            "kind = \"none\"",
            4000.0,
        ));
        let at_sample = |k: usize| {
            r.samples
                .iter()
                .find(|s| (s.t - k as f64 * period).abs() < 1e-9)
        };
        let mut checked = 0;
        for k in 2..2000 {
            // The command computed at sample k is applied over (t_{k+delay}, t_{k+delay+1}].
            let (a, b) = ((k + delay) as f64 * period, (k + delay + 1) as f64 * period);
            if impact_in(&r, k as f64 * period, b) || b > r.t_end {
                continue;
            }
            let Some(s) = at_sample(k) else { continue };
            let want = nominal(&ctrl, &m, &mut data, &g, &s.q, &s.qd).unwrap().u;
            let inside: Vec<_> = r
                .samples
                .iter()
                .filter(|x| x.t > a + 1e-9 && x.t <= b + 1e-9)
                .collect();
            assert!(inside.len() >= 7, "{} samples in ({a}, {b}]", inside.len());
            for x in inside {
                assert!(
                    (x.u - want).amax() < 1e-9,
                    "delay {delay}: u at {} is {} but the command of sample {k} is {}",
                    x.t,
                    x.u.transpose(),
                    want.transpose()
                );
            }
            checked += 1;
        }
        assert!(checked > 1000, "{checked} periods checked");
    }
}

#[test]
fn the_motor_lag_is_a_first_order_response_to_the_held_command() {
    let lag = 0.004;
    let (r, _) = run_text(&scenario(
        &format!("rate = 250.0\nmotor_lag = {lag}"),
        "kind = \"none\"",
        8000.0,
    ));
    assert!(!r.fell || r.fall_time.unwrap() > 4.0);
    let period = 1.0 / 250.0;
    let mut checked = 0;
    for k in 10..1000 {
        let (a, b) = (k as f64 * period, (k + 1) as f64 * period);
        if impact_in(&r, a - period, b) || b > r.t_end {
            continue;
        }
        let inside: Vec<_> = r
            .samples
            .iter()
            .filter(|x| x.t > a + 1e-9 && x.t <= b + 1e-9)
            .collect();
        // τ(t) = u + (τ_a − u) e^{−(t−a)/T}: three points determine u and τ_a; the rest follow.
        let (s1, s2) = (inside[0], inside[inside.len() / 2]);
        let (w1, w2) = ((-(s1.t - a) / lag).exp(), (-(s2.t - a) / lag).exp());
        // u (1 − w) + τ_a w = τ(t) at both points.
        let tau_a = (s1.u * (1.0 - w2) - s2.u * (1.0 - w1)) / (w1 * (1.0 - w2) - w2 * (1.0 - w1));
        let u = (s1.u - tau_a * w1) / (1.0 - w1);
        for x in &inside {
            let w = (-(x.t - a) / lag).exp();
            let want = u + (tau_a - u) * w;
            assert!(
                (x.u - want).amax() < 1e-6 * (1.0 + want.amax()),
                "at {}",
                x.t
            );
        }
        // And the torque is continuous at the sample (it lags, it does not jump).
        if let Some(before) = r.samples.iter().rev().find(|x| x.t <= a + 1e-9) {
            assert!((before.u - tau_a).amax() < 1e-6 * (1.0 + tau_a.amax()));
        }
        checked += 1;
    }
    assert!(checked > 500, "{checked}");
}

#[test]
fn the_estimate_stays_continuous_across_impacts_to_first_order_in_the_period() {
    // The continuous hybrid NDOB keeps d̂⁺ = d̂⁻ (29); on a clock the estimate after an impact
    // is the last one before it (the period across the impact is not differenced), so it
    // differs from the continuous estimate at the impact by O(h): halving h halves it.
    let obs = "kind = \"hybrid\"";
    let (cont, _) = run_text(&scenario("", obs, 200.0));
    let gap = |rate: f64| {
        let (r, _) = run_text(&scenario(&format!("rate = {rate}"), obs, 200.0));
        assert!(!r.fell);
        let mut worst: f64 = 0.0;
        for (a, b) in r.impacts.iter().zip(&cont.impacts) {
            if a.t > 2.0 && a.t < 7.0 {
                // The estimate does not jump at the impact…
                assert_eq!(a.dhat_plus, a.dhat_minus);
                // …and is the continuous observer's there to O(h).
                worst = worst.max((a.dhat_minus - b.dhat_minus).norm());
            }
        }
        worst
    };
    let (g1, g2, g4) = (gap(2000.0), gap(4000.0), gap(8000.0));
    eprintln!("max ‖d̂_sampled − d̂_continuous‖ at the impacts: {g1:.3}, {g2:.3}, {g4:.3} N·m at 2, 4, 8 kHz");
    assert!(g4 < 0.15, "{g1} {g2} {g4}");
    assert!(
        g1 / g2 > 1.5 && g2 / g4 > 1.5,
        "not first order: {g1} {g2} {g4}"
    );
}

#[test]
fn clock_settings_are_checked_with_their_keys() {
    let bad = [
        ("rate = 0.0", "", "controller.rate"),
        ("rate = 1e9", "", "controller.rate"),
        ("delay = 1", "", "controller.delay"),
        ("rate = 1000.0\ndelay = 1000", "", "controller.delay"),
        (
            "rate = 1000.0\nquantization = -1.0",
            "",
            "controller.quantization",
        ),
        ("rate = 1000.0\nmotor_lag = 0.0", "", "controller.motor_lag"),
        ("rate = 1000.0\nimpact = \"later\"", "", "impact"),
        (
            "",
            "kind = \"hybrid\"\ndiscretization = \"exact\"",
            "observer.discretization",
        ),
        (
            "rate = 1000.0",
            "kind = \"none\"\ndiscretization = \"exact\"",
            "observer.discretization",
        ),
        (
            "rate = 1000.0",
            "kind = \"hybrid\"\ndiscretization = \"rk4\"",
            "discretization",
        ),
    ];
    for (c, o, key) in bad {
        let text = scenario(c, o, 200.0);
        let e = Scenario::parse(&text, "s.toml")
            .err()
            .unwrap_or_else(|| panic!("{c} {o}: accepted"));
        assert!(e.to_string().contains(key), "{c} / {o}: {e}");
    }
}

#[test]
fn the_rate_study_finds_the_lowest_rate_of_each_discretisation() {
    use hzd_ndob::analysis::paper::PaperSettings;
    use hzd_ndob::analysis::rate_study::rate_study;
    use hzd_ndob::observer::Discretization;
    let study = rate_study(
        &PaperSettings {
            duration: 8.0,
            ..PaperSettings::default()
        },
        &[2000.0, 200.0, 1000.0],
    )
    .unwrap();
    assert_eq!(study.rates, vec![200.0, 1000.0, 2000.0]);
    assert_eq!(study.rows.len(), 12);
    let lowest = |d| {
        study
            .lowest
            .iter()
            .find(|l| l.discretization == d)
            .unwrap()
            .rate
    };
    // The stable discretisations walk at 200 Hz already; Euler needs more than 1 kHz.
    assert_eq!(lowest(Discretization::Exact), Some(200.0));
    assert_eq!(lowest(Discretization::BackwardEuler), Some(200.0));
    assert_eq!(lowest(Discretization::Euler), Some(2000.0));
    // The nominal controller stops walking at every rate.
    assert!(study
        .rows
        .iter()
        .filter(|r| r.discretization.is_none())
        .all(|r| r.stats.run.fell));
}

#[test]
fn rate_study_command_writes_its_table_and_figure_and_a_sweep_takes_the_rate_as_an_axis() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-rate-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("study");
    let o = common::run(&[
        "rate-study",
        "--rates",
        "500,2000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("euler           2000 Hz"), "{stdout}");
    for f in [
        "rate-study.csv",
        "rate-study.json",
        "rate-study.png",
        "rate-study.svg",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let csv = std::fs::read_to_string(out.join("rate-study.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 8, "{csv}");
    let o = common::run(&["rate-study", "--rates", "0", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--rates"));
    // `controller.rate` and `observer.discretization` as sweep axes.
    let sweep = dir.join("rates.toml");
    std::fs::write(
        &sweep,
        format!(
            r#"name = "rates"
scenario = "{}/examples/scenarios/sampled-1khz.toml"
[[axis]]
key = "duration"
values = [4.0]
[[axis]]
key = "controller.rate"
values = [500.0, 2000.0]
[[axis]]
key = "observer.discretization"
values = ["exact", "euler"]
"#,
            env!("CARGO_MANIFEST_DIR")
        ),
    )
    .unwrap();
    let o = common::run(&[
        "sweep",
        sweep.to_str().unwrap(),
        "--out",
        dir.join("sweep").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let runs = std::fs::read_to_string(dir.join("sweep/runs.csv")).unwrap();
    let fell: Vec<&str> = runs
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(4).unwrap())
        .collect();
    assert_eq!(fell, ["false", "true", "false", "false"], "{runs}");
    let _ = std::fs::remove_dir_all(&dir);
}
