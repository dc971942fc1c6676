//! The observer family beside the NDOB (issue 30, item 1): the generalized-momentum observer
//! (`observer::momentum`) — its estimate's dynamics against the closed form, its rule at the
//! impact (the reset's `r⁺ = r⁻`, and without it the impulse `(p⁺ − p⁻)/ε`), and the paper's
//! push through a scenario file, continuous and on a 1 kHz clock, and the component.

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
    let zd = analyze(&m, &g, 0.0).unwrap();
    let ctrl = Controller::from_time_constant(0.1).unwrap();
    let c = VecN::<5>::from_column_slice(&[0.0, 2.0, -1.5, 1.0, 0.8]);
    let d = Disturbance::Generalised {
        vector: c,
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
    for reset in [true, false] {
        let eps = 0.05;
        let cfg = LoopConfig::new(momentum(eps, reset, &m, &g), Some(d.clone()));
        let r = simulate_loop(&m, &g, &ctrl, &cfg, &q0, &qd0, &s, zd.step_time);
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
    let path = format!(
        "{}/examples/scenarios/paper-ndob-push.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let start = text.find("[observer]").unwrap();
    let end = start + text[start..].find("\n[").unwrap();
    let with = |observer: &str, extra: &str| {
        let t = format!("{}{observer}{}", &text[..start], &text[end..]);
        t.replace("eps_c = 0.1", &format!("eps_c = 0.1\n{extra}"))
    };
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
    let opts =
        hzd_ndob::runtime::ControllerOptions::parse("observer = \"momentum\"\neps = 0.1").unwrap();
    let mut any = hzd_ndob::runtime::AnyController::build("rabbit", "rabbit", &opts).unwrap();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let mut u = [0.0; 4];
    for k in 0..50 {
        let t = k as f64 * 1e-3;
        let q = q0 + qd0 * t;
        any.step_slices(t, q.as_slice(), qd0.as_slice(), false, None, None, &mut u)
            .unwrap();
        assert!(u.iter().all(|x| x.is_finite()));
    }
}
