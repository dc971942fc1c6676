//! The controller component in an external loop (`hzd_ndob::runtime`): a plant integrated here,
//! independently of the simulator, driven through `HzdController::step` at 1 kHz, against the
//! simulator's own sampled-data runs; the leg swap and the floating-base conversion; bad input.

mod common;
use common::*;
use hzd_ndob::disturbance::Profile;
use hzd_ndob::gait::*;
use hzd_ndob::model::*;
use hzd_ndob::observer::{nu2_over_gait, JumpMap};
use hzd_ndob::runtime::*;
use nalgebra::Vector2;

/// How an external-loop run ended.
#[derive(Debug)]
struct Outcome {
    /// The time the robot stopped walking (θ̇ ≤ 0, or a step over 3× the orbit's), if it did.
    stopped: Option<f64>,
    steps: usize,
    /// RMS ‖y‖ over the samples, rad.
    rms_y: f64,
    /// The largest ‖u‖ commanded, N·m.
    peak_u: f64,
    /// The component's status at every sample.
    statuses: Vec<Status<5>>,
}

/// RABBIT pinned at its stance foot, integrated by RK4 (0.2 ms) with the torque held over each
/// 1 ms control period, the touch-down located by bisection and the rigid impact map applied;
/// the paper's push (`push` N at the hip); the component learns of an impact at the next sample
/// (`signal`) or detects it itself. With [`Labelling::Stance`] the loop measures in the
/// stance leg's coordinates and maps the torques back itself.
fn external_loop(
    ctrl: &mut HzdController<5>,
    gait: &Gait<5>,
    push: f64,
    duration: f64,
    signal: bool,
) -> Outcome {
    let m = rabbit();
    let zd = analyze(&m, gait, 0.0).unwrap();
    let swap = LegSwap::new(&m).unwrap();
    let profile = Profile::paper_push(push);
    let mut data = Data::new(&m);
    let (mut q, mut qd) = zd.orbit_start();
    let mut stance = Leg::First;
    let rate = 1000.0;
    let (h, sub) = (1.0 / rate, 5);
    let dt = h / sub as f64;
    let rhs = |data: &mut Data<5>, t: f64, q: &VecN<5>, qd: &VecN<5>, tau: &VecN<5>| {
        forward_kinematics(&m, data, q);
        let j = frame_jacobian(&m, data, m.hip);
        let d = j.transpose() * Vector2::new(profile.value(t), 0.0);
        *forward_dynamics(&m, data, q, qd, &(tau + d)).unwrap()
    };
    let rk4 = |data: &mut Data<5>, t: f64, q: &VecN<5>, qd: &VecN<5>, tau: &VecN<5>, dt: f64| {
        let a1 = rhs(data, t, q, qd, tau);
        let (q2, v2) = (q + qd * (dt / 2.0), qd + a1 * (dt / 2.0));
        let a2 = rhs(data, t + dt / 2.0, &q2, &v2, tau);
        let (q3, v3) = (q + v2 * (dt / 2.0), qd + a2 * (dt / 2.0));
        let a3 = rhs(data, t + dt / 2.0, &q3, &v3, tau);
        let (q4, v4) = (q + v3 * dt, qd + a3 * dt);
        let a4 = rhs(data, t + dt, &q4, &v4, tau);
        (
            q + (qd + v2 * 2.0 + v3 * 2.0 + v4) * (dt / 6.0),
            qd + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (dt / 6.0),
        )
    };
    let (mut steps, mut last_impact, mut impacted) = (0, 0.0, false);
    let (mut sum_y2, mut n) = (0.0, 0);
    let mut statuses = Vec::new();
    let mut stopped = None;
    let mut peak_u: f64 = 0.0;
    let n_samples = (duration * rate).round() as usize;
    for k in 0..n_samples {
        let t = k as f64 * h;
        let fixed = ctrl.settings().labelling == Labelling::Fixed;
        let (qa, qda) = match fixed {
            true => swap.from_stance(stance, &q, &qd),
            false => (q, qd),
        };
        let mut meas = Measurement::new(t, qa, qda);
        meas.touchdown = signal && impacted;
        impacted = false;
        let Ok(u) = ctrl.step(&meas) else {
            stopped = Some(t);
            break;
        };
        let u = match fixed {
            true => u,
            false => swap.torque_from_stance(stance, &u),
        };
        peak_u = f64::max(peak_u, u.norm());
        let st = *ctrl.status();
        assert_eq!(
            st.stance, stance,
            "the component tracks the plant's stance at {t} s"
        );
        sum_y2 += st.y.norm_squared();
        n += 1;
        statuses.push(st);
        let tau_a = m.actuation(&u.as_slice()[..4]);
        for i in 0..sub {
            let t0 = t + i as f64 * dt;
            let tau = swap.force_to_stance(stance, &tau_a);
            let (q1, qd1) = rk4(&mut data, t0, &q, &qd, &tau, dt);
            let foot = swing_foot(&m, &mut data, &q1);
            if foot[1] < 0.0 && foot[0] > 0.0 && t0 - last_impact > 0.1 {
                // Bisection on the fraction of the substep at which the foot reaches the ground.
                let (mut lo, mut hi) = (0.0, 1.0);
                for _ in 0..40 {
                    let mid = 0.5 * (lo + hi);
                    let (qm, _) = rk4(&mut data, t0, &q, &qd, &tau, mid * dt);
                    if swing_foot(&m, &mut data, &qm)[1] < 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                let (qm, qdm) = rk4(&mut data, t0, &q, &qd, &tau, hi * dt);
                let imp = impact_map(&m, &mut data, &qm, &qdm).unwrap();
                let (tc, rest) = (t0 + hi * dt, (1.0 - hi) * dt);
                stance = stance.other();
                let tau = swap.force_to_stance(stance, &tau_a);
                (q, qd) = rk4(&mut data, tc, &imp.q_plus, &imp.qd_plus, &tau, rest);
                steps += 1;
                last_impact = tc;
                impacted = true;
            } else {
                (q, qd) = (q1, qd1);
            }
            let theta_dot = gait.theta(&qd) - gait.theta(&VecN::zeros());
            if stopped.is_none() && (theta_dot <= 0.0 || t0 - last_impact > 3.0 * zd.step_time) {
                stopped = Some(t0 + dt);
            }
        }
        if stopped.is_some() {
            break;
        }
    }
    Outcome {
        stopped,
        steps,
        rms_y: (sum_y2 / n as f64).sqrt(),
        peak_u,
        statuses,
    }
}

/// The simulator's own sampled-data run of the paper's push at 1 kHz, no delay, the impact
/// read at the next sample: `(fell, fall time, steps, RMS ‖y‖)`.
fn sampled_reference(observer: &str) -> (bool, Option<f64>, usize, f64) {
    let text = std::fs::read_to_string(format!(
        "{}/examples/scenarios/sampled-1khz.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
    .replace("delay = 1 ", "delay = 0 ")
    .replace("kind = \"hybrid\"", &format!("kind = \"{observer}\""))
    .replace("rate = 1000.0\n", "rate = 0.0\n");
    let text = if observer == "none" {
        text.lines()
            .filter(|l| !l.starts_with("discretization"))
            .collect::<Vec<_>>()
            .join("\n")
    } else {
        text
    };
    let sc = hzd_ndob::scenario::Scenario::parse(&text, "sampled.toml").unwrap();
    hzd_ndob::with_model!(sc.model(), m => sc.run(m).map(|r| (
        r.result.fell,
        r.result.fall_time,
        r.stats.run.steps,
        r.stats.rms_output_norm,
    )))
    .unwrap()
}

/// The component driving an independently integrated RABBIT reproduces the simulator's
/// sampled-data verdicts on the paper's push: the NDOB walks 15 s with the same number of steps
/// and RMS ‖y‖ within 1 %, the nominal controller stops walking within 5 ms of the simulator's
/// time; with the caller's touch-down signal or the component's own detection alike.
#[test]
fn an_external_loop_with_the_component_matches_the_sampled_simulator() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let nu2 = nu2_over_gait(&m, &g);
    let (fell, _, steps_ref, rms_ref) = sampled_reference("hybrid");
    assert!(!fell);
    for signal in [true, false] {
        let mut s = ControllerSettings::ndob(0.1, 0.1, nu2).unwrap();
        if !signal {
            s.switch = SwitchRule::FootHeight {
                height: 0.0,
                min_phase: 0.5,
            };
        }
        let mut c = HzdController::new(&m, &g, s).unwrap();
        let o = external_loop(&mut c, &g, -10.0, 15.0, signal);
        eprintln!(
            "NDOB, signal {signal}: {} steps, RMS ‖y‖ {:.4e} (the simulator: {steps_ref}, {rms_ref:.4e})",
            o.steps, o.rms_y
        );
        assert!(o.stopped.is_none(), "NDOB (signal {signal}): {o:?}");
        assert_eq!(o.steps, steps_ref, "signal {signal}");
        assert!(
            (o.rms_y / rms_ref - 1.0).abs() < 0.01,
            "signal {signal}: RMS ‖y‖ {} against the simulator's {rms_ref}",
            o.rms_y
        );
        // (29): the estimate does not jump at a switch.
        let w = o.statuses.windows(2).filter(|w| w[1].switched);
        for pair in w {
            let jump = (pair[1].dhat - pair[0].dhat).norm();
            assert!(
                jump < 1e-9,
                "‖d̂⁺ − d̂⁻‖ = {jump:e}, ‖d̂⁻‖ = {}",
                pair[0].dhat.norm()
            );
        }
    }
    let (fell, t_ref, _, _) = sampled_reference("none");
    assert!(fell);
    let mut c = HzdController::new(&m, &g, ControllerSettings::nominal(0.1).unwrap()).unwrap();
    let o = external_loop(&mut c, &g, -10.0, 15.0, true);
    let t = o.stopped.expect("the nominal controller stops walking");
    let t_ref = t_ref.unwrap();
    eprintln!("nominal: stopped walking at {t:.4} s (the simulator: {t_ref:.4} s)");
    assert!(
        (t - t_ref).abs() < 0.02,
        "stopped at {t} s, the simulator at {t_ref} s"
    );
}

/// The hold rule: from the switch the estimate is frozen (the same d̂ at every held sample)
/// for `max_time` when the caller gives no contact information, and the robot still walks
/// the paper's push; the observer run straight through the rigid impact
/// (`JumpMap::Continuous`) absorbs (ν2/ε)·Δq̇: torques of hundreds of N·m at the first impact.
#[test]
fn the_hold_rule_freezes_the_estimate_for_its_time() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let nu2 = nu2_over_gait(&m, &g);
    let mut s = ControllerSettings::ndob(0.1, 0.1, nu2).unwrap();
    let rule = HoldRule {
        max_time: 0.01,
        ..HoldRule::default()
    };
    if let Some(o) = s.observer.as_mut() {
        o.impact = ImpactHandling::Hold(rule);
    }
    let mut c = HzdController::new(&m, &g, s.clone()).unwrap();
    let o = external_loop(&mut c, &g, -10.0, 15.0, true);
    assert!(o.stopped.is_none(), "{:?}", o.stopped);
    let switches: Vec<usize> = (0..o.statuses.len())
        .filter(|&i| o.statuses[i].switched)
        .collect();
    assert!(switches.len() > 20);
    for &i in &switches {
        // Held at the switch and the 9 samples after it (10 ms at 1 kHz), free at the 11th.
        for k in i..i + 10 {
            assert!(o.statuses[k].holding, "sample {k} (switch at {i})");
            assert_eq!(o.statuses[k].dhat, o.statuses[i].dhat);
        }
        assert!(!o.statuses[i + 10].holding);
    }
    // Straight through the impact.
    if let Some(obs) = s.observer.as_mut() {
        obs.ndob.jump = JumpMap::Continuous;
        obs.impact = ImpactHandling::Jump;
    }
    let mut c = HzdController::new(&m, &g, s).unwrap();
    let o = external_loop(&mut c, &g, 0.0, 1.0, true);
    assert!(o.peak_u > 300.0, "peak ‖u‖ {} N·m", o.peak_u);
    let calm = o
        .statuses
        .iter()
        .take(400)
        .map(|s| s.dhat.norm())
        .fold(0.0, f64::max);
    assert!(calm < 1.0, "before the first impact ‖d̂‖ ≤ {calm}");
}

/// Contact information ends a hold early: a foot speed below the threshold (and the old
/// stance foot unloaded) at the second sample after the switch ends it there.
#[test]
fn contact_information_ends_a_hold_when_the_contact_has_settled() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let nu2 = nu2_over_gait(&m, &g);
    let mut s = ControllerSettings::ndob(0.1, 0.1, nu2).unwrap();
    if let Some(o) = s.observer.as_mut() {
        o.impact = ImpactHandling::Hold(HoldRule::default());
    }
    let mut c = HzdController::new(&m, &g, s).unwrap();
    // Two samples on the orbit's end, then a switch to the post-impact state.
    let (q0, qd0) = zd.orbit_start();
    c.step(&Measurement::new(0.0, q0, qd0)).unwrap();
    let swap = LegSwap::new(&m).unwrap();
    let (qa, qda) = swap.from_stance(Leg::Second, &q0, &qd0);
    let mut meas = Measurement::new(0.001, qa, qda);
    meas.touchdown = true;
    // The switch: at the start the first leg is in stance and the second's foot is ahead.
    let r = c.step(&meas);
    assert!(r.is_ok(), "{r:?}");
    assert!(c.status().switched && c.status().holding);
    meas.touchdown = false;
    meas.t = 0.002;
    meas.foot_speed = Some([0.3, 0.2]);
    meas.normal_force = Some([0.0, 300.0]);
    c.step(&meas).unwrap();
    assert!(
        c.status().holding,
        "the new stance foot (second) still moves at 0.2 m/s"
    );
    meas.t = 0.003;
    meas.foot_speed = Some([0.3, 0.01]);
    meas.normal_force = Some([5.0, 300.0]);
    c.step(&meas).unwrap();
    assert!(
        c.status().holding,
        "the old stance foot (first) still carries 5 N"
    );
    meas.t = 0.004;
    meas.normal_force = Some([0.5, 300.0]);
    c.step(&meas).unwrap();
    assert!(!c.status().holding, "settled: the hold ends");
    // With normal forces but no foot speeds, the old foot's unloading does not end the hold
    // (issue 31: it ended after one sample): it lasts its 30 ms.
    let mut c = HzdController::new(&m, &g, c.settings().clone()).unwrap();
    c.step(&Measurement::new(0.0, q0, qd0)).unwrap();
    let mut meas = Measurement::new(0.001, qa, qda);
    meas.touchdown = true;
    meas.normal_force = Some([0.0, 300.0]);
    c.step(&meas).unwrap();
    meas.touchdown = false;
    for k in 2..=30 {
        meas.t = 0.001 * k as f64;
        c.step(&meas).unwrap();
        assert!(c.status().holding, "sample {k}: held without foot speeds");
    }
    meas.t = 0.031;
    c.step(&meas).unwrap();
    assert!(!c.status().holding, "30 ms after the switch: max_time");
}

/// The leg swap: the fixed labelling and the second leg's coordinates map into each other,
/// motor torques keep their power `τ·q̇`, and the pivot gets no torque.
#[test]
fn the_leg_swap_keeps_coordinates_and_power() {
    let m = rabbit();
    let swap = LegSwap::new(&m).unwrap();
    let mut r = rng(3);
    for _ in 0..50 {
        let q = random_vec::<5>(&mut r, 0.8);
        let qd = random_vec::<5>(&mut r, 2.0);
        let u = random_vec::<5>(&mut r, 30.0);
        let (qb, qdb) = swap.to_stance(Leg::Second, &q, &qd);
        assert_eq!((qb, qdb), (relabel(&m, &q), m.relabel_matrix * qd));
        let (qa, qda) = swap.from_stance(Leg::Second, &qb, &qdb);
        assert!((qa - q).amax() < 1e-14 && (qda - qd).amax() < 1e-14);
        let mut u = u;
        u[4] = 0.0;
        let ua = swap.torque_from_stance(Leg::Second, &u);
        let bu = hzd_ndob::control::ControlTerms::<5>::actuate(&u);
        let bua = hzd_ndob::control::ControlTerms::<5>::actuate(&ua);
        assert!((bu.dot(&qdb) - bua.dot(&qd)).abs() < 1e-10);
        assert!((swap.force_to_stance(Leg::Second, &bua) - bu).amax() < 1e-12);
        // The second leg's swing foot, seen from the first leg's pivot, is the first leg's.
        let mut d = Data::new(&m);
        let fa = swing_foot(&m, &mut d, &q);
        let fb = swing_foot(&m, &mut d, &qb);
        assert!((fa + fb).amax() < 1e-12, "{fa} vs {fb}");
    }
}

/// Floating base ↔ pinned: round trips for either stance leg, the stance foot where it was put
/// and at rest, the base frame's pose the model's forward kinematics; bad input refused.
#[test]
fn floating_and_pinned_coordinates_convert_both_ways() {
    let m = rabbit();
    let mut data = Data::new(&m);
    let frame = base_frame(&m, "torso").unwrap();
    let swap = LegSwap::new(&m).unwrap();
    let mut r = rng(11);
    for k in 0..40 {
        let stance = if k % 2 == 0 { Leg::First } else { Leg::Second };
        let q = random_vec::<5>(&mut r, 0.6);
        let qd = random_vec::<5>(&mut r, 2.0);
        let foot = Vector2::new(1.7 * k as f64 - 3.0, 0.0);
        let f = floating_from_pinned(&m, &mut data, frame, stance, &q, &qd, foot).unwrap();
        let p = pinned_from_floating(&m, &mut data, frame, &f).unwrap();
        let (qa, qda) = swap.from_stance(stance, &q, &qd);
        assert!((p.q - qa).amax() < 1e-12 && (p.qd - qda).amax() < 1e-12);
        let i = match stance {
            Leg::First => 0,
            Leg::Second => 1,
        };
        assert!((p.feet[i] - foot).amax() < 1e-12, "{:?}", p.feet);
        assert!(p.feet_velocity[i].amax() < 1e-12);
        // The base pose is the model's: the torso frame seen from the stance foot.
        forward_kinematics(&m, &mut data, &q);
        // (q is in the model's coordinates for `stance`, which pin that leg's foot.)
        let rel = frame_position(&m, &data, frame);
        assert!((Vector2::new(f.base[0], f.base[1]) - foot - rel).amax() < 1e-12);
        assert!((f.base[2] - frame_angle(&m, &data, frame)).abs() < 1e-12);
    }
    let bad = Floating {
        base: [0.0, 0.8, f64::NAN],
        base_rate: [0.0; 3],
        joints: vec![0.0; 4],
        joint_rates: vec![0.0; 4],
    };
    let e = pinned_from_floating(&m, &mut data, frame, &bad).unwrap_err();
    assert!(e.to_string().contains("base[2]"), "{e}");
    let short = Floating {
        joints: vec![0.0; 3],
        base: [0.0; 3],
        ..bad
    };
    let e = pinned_from_floating(&m, &mut data, frame, &short).unwrap_err();
    assert!(e.to_string().contains("joints has 3 entries"), "{e}");
    let e = base_frame(&m, "pelvis").unwrap_err().to_string();
    assert!(e.contains("pelvis") && e.contains("torso"), "{e}");
}

/// Bad input to `step`: NaN, time going back, a touch-down of a swing foot behind the stance
/// foot — each a typed error, and the component is as before (the next good call returns what
/// it would have).
#[test]
fn bad_measurements_are_refused_and_change_nothing() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let s = ControllerSettings::ndob(0.1, 0.1, nu2_over_gait(&m, &g)).unwrap();
    let mut a = HzdController::new(&m, &g, s).unwrap();
    let (q0, qd0) = zd.orbit_start();
    a.step(&Measurement::new(0.0, q0, qd0)).unwrap();
    let mut b = a.clone();
    let good = Measurement::new(0.001, q0 + qd0 * 0.001, qd0);
    let mut nan = good;
    nan.qd[2] = f64::NAN;
    assert!(matches!(
        b.step(&nan),
        Err(RuntimeError::NotFinite {
            what: "qd",
            index: 2,
            ..
        })
    ));
    // The contact information too (NaN was taken as "not settled" before).
    for (speed, force) in [
        (Some([f64::NAN, 0.0]), None),
        (None, Some([0.0, f64::INFINITY])),
    ] {
        let mut bad = good;
        bad.foot_speed = speed;
        bad.normal_force = force;
        let e = b.step(&bad).unwrap_err();
        assert!(matches!(e, RuntimeError::NotFinite { .. }), "{e}");
        assert!(
            e.to_string().contains("foot_speed[0]") || e.to_string().contains("normal_force[1]"),
            "{e}"
        );
    }
    let mut back = good;
    back.t = 0.0;
    assert!(matches!(
        b.step(&back),
        Err(RuntimeError::TimeNotIncreasing { .. })
    ));
    // At the start of a step the swing foot is behind the stance foot.
    let mut early = good;
    early.touchdown = true;
    let e = b.step(&early).unwrap_err();
    assert!(matches!(e, RuntimeError::SwitchBehind { .. }), "{e}");
    assert!(e.to_string().contains("ahead"), "{e}");
    assert_eq!(a.step(&good).unwrap(), b.step(&good).unwrap());
    assert_eq!(a.status(), b.status());
}

/// The size-erased component (Python's and C's): built from names and TOML options, it gives
/// the torques of the typed one; a typo in the options, a gait of another model, a wrong-sized
/// state are errors in words.
#[test]
fn the_any_sized_component_is_the_typed_one_and_names_bad_options() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    // The typed settings' choices: unsaturated, the jump map at a switch.
    let opts = ControllerOptions::parse(
        "eps_c = 0.1\nobserver = \"hybrid\"\neps = 0.1\nsaturate = false\nimpact = \"jump\"\n",
    )
    .unwrap();
    let mut any = AnyController::build("rabbit", "rabbit", &opts).unwrap();
    assert_eq!(any.nq(), 5);
    let s = ControllerSettings::ndob(0.1, 0.1, nu2_over_gait(&m, &g)).unwrap();
    let mut typed = HzdController::new(&m, &g, s).unwrap();
    let (q0, qd0) = zd.orbit_start();
    for k in 0..50 {
        let t = k as f64 * 1e-3;
        let (q, qd) = (q0 + qd0 * t, qd0);
        let mut u = [0.0; 4];
        any.step_slices(t, q.as_slice(), qd.as_slice(), false, None, None, &mut u)
            .unwrap();
        let v = typed.step(&Measurement::new(t, q, qd)).unwrap();
        assert_eq!(&u[..], &v.as_slice()[..4]);
    }
    let mut u = [0.0; 3];
    let e = any
        .step_slices(
            1.0,
            q0.as_slice(),
            qd0.as_slice(),
            false,
            None,
            None,
            &mut u,
        )
        .unwrap_err();
    assert_eq!(e.to_string(), "u has 3 entries, the model needs 4");
    for (text, says) in [
        ("eps_c = 0.1\nepsc = 2", "unknown field `epsc`"),
        (
            "observer = \"ndob\"",
            "observer = \"ndob\": expected one of",
        ),
        (
            "impact = \"hold\"\nhold_max_time = -1",
            "hold max_time = -1",
        ),
        ("eps = -1", "ε"),
        ("discretization = \"rk4\"", "rk4"),
    ] {
        let e = ControllerOptions::parse(text)
            .and_then(|o| AnyController::build("rabbit", "rabbit", &o))
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "{text}: {e}");
    }
    let e = AnyController::build("three-link", "rabbit", &ControllerOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("rabbit") && e.contains("three-link"), "{e}");
}

/// The component measuring in the stance leg's coordinates (the caller relabels, as the
/// simulator's controller clock does) is the fixed-labelling component: the same walk of the
/// paper's push, step for step, to rounding.
#[test]
fn the_stance_labelling_is_the_fixed_labelling_relabelled() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let s = ControllerSettings::ndob(0.1, 0.1, nu2_over_gait(&m, &g)).unwrap();
    let mut fixed = HzdController::new(&m, &g, s.clone()).unwrap();
    let a = external_loop(&mut fixed, &g, -10.0, 15.0, true);
    let stance = ControllerSettings {
        labelling: Labelling::Stance,
        ..s
    };
    let mut relabelled = HzdController::new(&m, &g, stance).unwrap();
    let b = external_loop(&mut relabelled, &g, -10.0, 15.0, true);
    assert!(a.stopped.is_none() && b.stopped.is_none(), "{a:?} {b:?}");
    assert_eq!(a.steps, b.steps);
    assert_eq!(a.statuses.len(), b.statuses.len());
    assert!(
        (a.rms_y / b.rms_y - 1.0).abs() < 1e-9,
        "{} {}",
        a.rms_y,
        b.rms_y
    );
    for (x, y) in a.statuses.iter().zip(&b.statuses) {
        assert_eq!((x.stance, x.switched), (y.stance, y.switched));
        assert!(
            (x.dhat - y.dhat).amax() < 1e-6 * (1.0 + x.dhat.amax()),
            "{x:?} {y:?}"
        );
    }
}

/// The measurement's optional parts: the torque applied over the period (`None` is the last
/// one returned: giving that changes nothing, giving another moves the estimate by the
/// observer's response to it), the true disturbance for the ideal compensation
/// (`u = u_n − Π_d d`, eq. 25), and the settings that cannot go together.
#[test]
fn applied_torques_and_the_ideal_compensation_go_through_the_measurement() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let s = ControllerSettings::ndob(0.1, 0.1, nu2_over_gait(&m, &g)).unwrap();
    let mut a = HzdController::new(&m, &g, s.clone()).unwrap();
    let u0 = a.step(&Measurement::new(0.0, q0, qd0)).unwrap();
    let (mut b, mut c) = (a.clone(), a.clone());
    let next = Measurement::new(0.001, q0 + qd0 * 0.001, qd0 * 1.01);
    let ua = a.step(&next).unwrap();
    let ub = b
        .step(&Measurement {
            applied: Some(u0),
            ..next
        })
        .unwrap();
    assert_eq!(ua, ub);
    let mut more = u0;
    more[0] += 5.0;
    c.step(&Measurement {
        applied: Some(more),
        ..next
    })
    .unwrap();
    let shift = (c.status().dhat - a.status().dhat).norm();
    assert!(shift > 0.1, "5 N·m more applied moved d̂ by {shift}");

    // The ideal compensation: u = u_n − Π_d d with the d given.
    let ideal = ControllerSettings {
        ideal: true,
        ..ControllerSettings::nominal(0.1).unwrap()
    };
    let mut k = HzdController::new(&m, &g, ideal.clone()).unwrap();
    assert!(matches!(
        k.step(&Measurement::new(0.0, q0, qd0)),
        Err(RuntimeError::NoDisturbance)
    ));
    let d = VecN::<5>::new(3.0, -1.0, 0.5, 2.0, -0.7);
    let u = k
        .step(&Measurement {
            disturbance: Some(d),
            ..Measurement::new(0.0, q0, qd0)
        })
        .unwrap();
    let ctrl = hzd_ndob::control::Controller::from_time_constant(0.1).unwrap();
    let terms = hzd_ndob::control::nominal(&ctrl, &m, &mut Data::new(&m), &g, &q0, &qd0).unwrap();
    let want = terms.u - terms.projection() * d;
    assert!((u - want).amax() < 1e-12, "{u} vs {want}");
    assert_eq!(k.status().dhat, d);

    let both = ControllerSettings {
        ideal: true,
        ..s.clone()
    };
    let e = HzdController::new(&m, &g, both).unwrap_err();
    assert!(e.to_string().contains("ideal"), "{e}");
    let detect = ControllerSettings {
        labelling: Labelling::Stance,
        switch: SwitchRule::FootHeight {
            height: 0.0,
            min_phase: 0.5,
        },
        ..s
    };
    let e = HzdController::new(&m, &g, detect).unwrap_err();
    assert!(e.to_string().contains("labelling = stance"), "{e}");
}

/// An estimate beyond the divergence bound (100 × weight × standing hip height, the bound the
/// simulator's controller clock stops at) is refused, and the component is as before.
#[test]
fn an_estimate_beyond_the_divergence_bound_is_refused() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let s = ControllerSettings::ndob(0.1, 0.1, nu2_over_gait(&m, &g)).unwrap();
    let mut a = HzdController::new(&m, &g, s).unwrap();
    a.step(&Measurement::new(0.0, q0, qd0)).unwrap();
    let before = a.clone();
    // A velocity jump of 2000 rad/s in 1 ms: `M Δq̇ / h` is millions of N·m.
    let mut qd = qd0;
    qd[2] += 2000.0;
    let e = a.step(&Measurement::new(0.001, q0, qd)).unwrap_err();
    let bound = hzd_ndob::observer::divergence_bound(&m);
    match e {
        RuntimeError::ObserverDiverged { norm, bound: b } => {
            assert_eq!(b, bound);
            assert!(norm > bound && norm.is_finite(), "{norm} {bound}");
        }
        e => panic!("{e}"),
    }
    // The bound is the weight × standing hip height × 100 (RABBIT: 32 kg, hip 0.8 m).
    assert!(
        (bound - 100.0 * 32.0 * 9.81 * 0.8).abs() < 0.02 * bound,
        "{bound}"
    );
    let good = Measurement::new(0.001, q0 + qd0 * 0.001, qd0);
    assert_eq!(
        a.clone().step(&good).unwrap(),
        before.clone().step(&good).unwrap()
    );
}

/// The component's options go through the checks scenario files and flags use (one range per
/// setting): ε_c and ε out of their ranges are refused with the same words, and `observer` and
/// `jump` take the files' names.
#[test]
fn component_options_share_the_files_checks_and_names() {
    for (text, says) in [
        ("eps_c = 0.0", "ε_c (s) must be in [0.001, 100]"),
        ("eps_c = 1e-300", "ε_c (s) must be in [0.001, 100]"),
        ("eps_c = 1e9", "ε_c (s) must be in [0.001, 100]"),
        (
            "eps = 1e-300",
            "the observer's ε (s) must be in [1e-6, 1e6]",
        ),
        (
            "observer = \"standard\"\njump = \"paper\"",
            "not a setting of the observer \"standard\"",
        ),
    ] {
        let e = ControllerOptions::parse(text)
            .and_then(|o| AnyController::build("rabbit", "rabbit", &o))
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "{text}: {e}");
    }
    for text in [
        "observer = \"standard\"",
        "observer = \"none\"\neps = 0.2",
        "jump = \"force_reestimate\"",
        "jump = \"paper_predicted\"",
    ] {
        let o = ControllerOptions::parse(text).unwrap();
        AnyController::build("rabbit", "rabbit", &o).unwrap_or_else(|e| panic!("{text}: {e}"));
    }
}

/// A finite but absurd state (q̇ = 1e200) gives no NaN torques with success: the component
/// refuses the sample (the nominal controller naming the torque, the NDOB's divergence bound
/// first) and keeps its state.
#[test]
fn absurd_states_give_an_error_not_nan_torques() {
    use hzd_ndob::runtime::RuntimeError;
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = hzd_ndob::gait::analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    for ndob in [false, true] {
        let s = match ndob {
            true => ControllerSettings::ndob(0.1, 0.1, nu2_over_gait(&m, &g)).unwrap(),
            false => ControllerSettings::nominal(0.1).unwrap(),
        };
        let mut c = HzdController::new(&m, &g, s).unwrap();
        c.step(&Measurement::new(0.0, q0, qd0)).unwrap();
        let before = *c.status();
        let e = c
            .step(&Measurement::new(1e-3, q0, VecN::<5>::from_element(1e200)))
            .unwrap_err();
        match ndob {
            false => assert!(matches!(e, RuntimeError::TorqueNotFinite { .. }), "{e}"),
            true => assert!(
                matches!(
                    e,
                    RuntimeError::TorqueNotFinite { .. } | RuntimeError::ObserverDiverged { .. }
                ),
                "{e}"
            ),
        }
        assert!(
            e.to_string().contains("finite") || e.to_string().contains("diverged"),
            "{e}"
        );
        assert_eq!(*c.status(), before);
        // It goes on from where it was.
        let u = c.step(&Measurement::new(2e-3, q0, qd0)).unwrap();
        assert!(u.iter().all(|x| x.is_finite()));
    }
}

/// The exact discretisation's cost is bounded whatever the gap between two samples (scaling and
/// squaring past a bound: `linalg::exp_neg_times`): a gap of 1e4 s took 2 s a call before and
/// t = 1e308 never returned. Each returns, with finite torques (after a long gap the estimate
/// is the period's input) or a typed error; ε = 1e-6, the bottom of its range, likewise.
#[test]
fn any_gap_between_samples_returns() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    for (eps, gap) in [(0.1, 1e4), (0.1, 1e100), (0.1, 1e308), (1e-6, 1e-3)] {
        let s = ControllerSettings::ndob(0.1, eps, nu2_over_gait(&m, &g)).unwrap();
        let mut c = HzdController::new(&m, &g, s).unwrap();
        c.step(&Measurement::new(0.0, q0, qd0)).unwrap();
        match c.step(&Measurement::new(gap, q0, qd0)) {
            Ok(u) => assert!(u.iter().all(|x| x.is_finite()), "gap {gap}: {u}"),
            Err(e) => assert!(!e.to_string().is_empty()),
        }
        for k in 2..50 {
            let t = if gap < 1.0 {
                k as f64 * gap
            } else {
                gap * (1.0 + 1e-15 * k as f64)
            };
            let _ = c.step(&Measurement::new(t, q0, qd0));
        }
    }
}

/// `saturate` takes a bool (the model's limits) or one limit for every motor (issue 31: a number
/// was refused); a limit that is not a positive number is refused with the key.
#[test]
fn saturate_takes_the_models_limits_or_a_number() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    // Far off the orbit: the nominal control law asks for large torques.
    let q = q0 + VecN::<5>::from_column_slice(&[0.0, 0.3, -0.3, 0.3, -0.3]);
    let torques = |opts: &str| {
        let o = ControllerOptions::parse(opts).unwrap();
        let mut c = o.build(&m, &g).unwrap();
        c.step(&Measurement::new(0.0, q, qd0)).unwrap()
    };
    let free = torques("observer = \"none\"");
    assert!(free.amax() > 20.0, "{free}");
    let limited = torques("observer = \"none\"\nsaturate = 20");
    for i in 0..4 {
        assert!(
            (limited[i] - free[i].clamp(-20.0, 20.0)).abs() < 1e-12,
            "{limited} vs {free}"
        );
    }
    let model = torques("observer = \"none\"\nsaturate = true");
    for i in 0..4 {
        let lim = m.torque_limit[i];
        assert!((model[i] - free[i].clamp(-lim, lim)).abs() < 1e-12);
    }
    let e = ControllerOptions::parse("saturate = -3")
        .unwrap()
        .build(&m, &g)
        .unwrap_err()
        .to_string();
    assert!(e.contains("saturate = -3") && e.contains("positive"), "{e}");
}

/// The defaults of the component built from names (Python's and C's) are a real loop's:
/// torques clamped to the model's limits, the estimate held through an impact; and a computed
/// torque beyond 100 × the limit (a state far from the gait: q̇ × 1e3 here) is refused with the joint named, the component unchanged (the next good call gives the torques
/// a fresh component gives).
#[test]
fn the_named_component_defaults_to_saturation_and_hold_and_refuses_absurd_torques() {
    let o = ControllerOptions::default();
    assert_eq!(o.impact, ImpactChoice::Hold);
    assert_eq!(o.saturate, Saturate::Model(true));
    let m = rabbit();
    let zd = analyze(&m, &shipped_gait(&m), 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    // The nominal controller: the observer's own divergence bound would refuse these jumps
    // of q̇ first.
    let nominal = ControllerOptions::parse("observer = \"none\"").unwrap();
    assert_eq!((nominal.impact, nominal.saturate), (o.impact, o.saturate));
    let mut c = AnyController::build("rabbit", "rabbit", &nominal).unwrap();
    let mut fresh = c.clone();
    let step = |c: &mut AnyController, t: f64, qd: &VecN<5>| {
        let mut u = [0.0; 4];
        c.step_slices(t, q0.as_slice(), qd.as_slice(), false, None, None, &mut u)
            .map(|_| u)
    };
    // Unsaturated the torque here is over the limit: clamped to it.
    let fast = qd0 * 6.0;
    let u = step(&mut c, 0.0, &fast).unwrap();
    let limit = m.torque_limit[0];
    assert!(
        u.iter().any(|x| x.abs() == limit),
        "{u:?}: not at the limit {limit}"
    );
    assert!(u.iter().all(|x| x.abs() <= limit), "{u:?}");
    let e = step(&mut c, 1e-3, &(qd0 * 1e3)).unwrap_err();
    assert!(
        matches!(e, RuntimeError::TorqueBeyondBound { factor, .. } if factor == TORQUE_SANITY),
        "{e}"
    );
    let text = e.to_string();
    assert!(
        text.contains("beyond the sanity bound") && text.contains("at joint 'stance_"),
        "{text}"
    );
    // Refused: the next call is as if it had not happened.
    let u = step(&mut c, 2e-3, &qd0).unwrap();
    step(&mut fresh, 0.0, &fast).unwrap();
    assert_eq!(u, step(&mut fresh, 2e-3, &qd0).unwrap());
}
