//! The hybrid NDOB and the paper's experiment: the result, and the paper's identities on
//! simulated trajectories.

mod common;
use common::*;
use hzd_ndob::analysis::paper::{run_paper, PaperSettings};
use hzd_ndob::control::Controller;
use hzd_ndob::disturbance::*;
use hzd_ndob::gait::*;
use hzd_ndob::model::*;
use hzd_ndob::observer::*;
use hzd_ndob::sim::*;

/// RABBIT on the shipped gait: its zero dynamics, the ε_c = 0.1 controller and the paper's
/// NDOB (ε = 0.1, jump map (29)).
struct Rig {
    m: Model<5>,
    g: Gait<5>,
    zd: ZeroDynamics<5>,
    ctrl: Controller,
    ndob: Ndob,
}

fn rig() -> Rig {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let ndob = Ndob::new(0.1, nu2_over_gait(&m, &g), JumpMap::Paper).unwrap();
    Rig {
        m,
        g,
        zd,
        ctrl: Controller::from_time_constant(0.1).unwrap(),
        ndob,
    }
}

#[test]
fn the_paper_result_on_the_shipped_gait() {
    let (runs, ids, _) = run_paper::<5>(&PaperSettings::default()).unwrap();
    let [a, b, c, d] = [
        &runs[0].stats,
        &runs[1].stats,
        &runs[2].stats,
        &runs[3].stats,
    ];
    assert!(!a.run.fell && !d.run.fell, "without the push neither falls");
    assert!(
        b.run.fell,
        "the nominal controller stops walking under the push"
    );
    assert!(
        b.run
            .fall_reason
            .as_ref()
            .unwrap()
            .contains("stopped walking"),
        "{:?}",
        b.run.fall_reason
    );
    let tf = b.run.fall_time.unwrap();
    assert!(tf > 3.0 && tf < 7.5, "fall at {tf}");
    assert!(
        !c.run.fell,
        "the NDOB controller walks to the end: {:?}",
        c.run.fall_reason
    );
    assert!(c.rms_ed_during_push < 0.2 * b.rms_ed_during_push);
    // The paper's identities on the simulated trajectories.
    assert!(ids.dhat_jump < 1e-9, "d̂⁺ = d̂⁻: {}", ids.dhat_jump);
    assert!(ids.ed_jump < 1e-9, "e_d⁺ = e_d⁻ − Δd: {}", ids.ed_jump);
    assert!(
        ids.output_error_dynamics < 1e-6,
        "(26): {}",
        ids.output_error_dynamics
    );
    // The true disturbance does jump at impacts under a smooth push (the pivot changes).
    let jumps: f64 = runs[2]
        .result
        .impacts
        .iter()
        .map(|i| (i.d_plus - i.d_minus).norm())
        .fold(0.0, f64::max);
    assert!(jumps > 0.05, "{jumps}");
}

#[test]
fn without_disturbance_the_ndob_run_equals_the_nominal_run() {
    let (runs, _, _) = run_paper::<5>(&PaperSettings {
        duration: 5.0,
        ..PaperSettings::default()
    })
    .unwrap();
    let (a, d) = (&runs[0].result, &runs[3].result);
    assert_eq!(a.samples.len(), d.samples.len());
    let (mut dq, mut du, mut dh): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for (x, y) in a.samples.iter().zip(&d.samples) {
        dq = dq.max((x.q - y.q).amax());
        du = du.max((x.u - y.u).amax());
        dh = dh.max(y.dhat.amax());
    }
    println!("max |Δq| {dq:e}, |Δu| {du:e}, |d̂| {dh:e}");
    // The estimate stays zero to rounding, and the robot's motion is the same up to the two
    // integrators' global errors (DOPRI5 without the observer, ARK5(4) with it; at rtol 1e-8
    // the ARK's is ~1.6e-7 rad after 5 s, measured against rtol 1e-12).
    assert!(
        dq < 5e-7 && du < 1e-4 && dh < 1e-10,
        "Δq {dq:e}, Δu {du:e}, d̂ {dh:e}"
    );
}

#[test]
fn swing_phase_estimate_dynamics() {
    // d/dt d̂ = −L(q) e_d with L = X⁻¹M⁻¹ and e_d = d̂ − d (eqs. 18–19), at states along a pushed run.
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let o = Ndob::new(0.1, nu2_over_gait(&m, &g), JumpMap::Paper).unwrap();
    let push = Disturbance::horizontal_force(&m, "hip", Profile::paper_push(-10.0)).unwrap();
    let cfg = LoopConfig {
        plant: None,
        noise: None,
        compensation: Compensation::Ndob(o),
        disturbances: vec![push.clone()],
        clock: None,
    };
    let ctrl = Controller::from_time_constant(0.1).unwrap();
    let s = SimSettings {
        duration: 4.0,
        output_rate: 20.0,
        ..SimSettings::default()
    };
    let r = simulate_loop(
        &m,
        &g,
        &ctrl,
        &cfg,
        &zd.orbit_start().0,
        &zd.orbit_start().1,
        &s,
        zd.step_time,
    );
    assert!(!r.fell);
    let mut data = Data::new(&m);
    let at = Disturbances::start(&cfg.disturbances, &m);
    for smp in r.samples.iter().filter(|x| x.t > 2.2) {
        let e = closed_loop_eval(
            &ctrl, &m, &mut data, &g, &cfg, &at, smp.t, &smp.q, &smp.qd, &smp.dhat,
        )
        .unwrap();
        let dhat_rate = e.zdot + e.qdd / o.x();
        let expect = -(e.terms.m_inv * (e.dhat - e.d)) / o.x();
        assert!(
            (dhat_rate - expect).amax() < 1e-6 * (1.0 + expect.amax()),
            "t = {}",
            smp.t
        );
        // ‖e_d‖ decays at least at rate 1/ε where d is constant (eq. 20): −e·L e ≤ −‖e‖²/ε.
        let ed = e.dhat - e.d;
        let quad = ed.dot(&(e.terms.m_inv * ed)) / o.x();
        assert!(
            quad >= ed.norm_squared() / o.eps * (1.0 - 1e-9),
            "{quad} vs {}",
            ed.norm_squared() / o.eps
        );
    }
}

#[test]
fn invalid_observer_settings_are_refused() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let e = Ndob::new(0.0, 30.0, JumpMap::Paper)
        .unwrap_err()
        .to_string();
    assert!(e.contains("ε = 0 must be positive"), "{e}");
    let e = Disturbance::horizontal_force(&m, "pelvis", Profile::paper_push(-10.0))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unknown frame 'pelvis'") && e.contains("hip"),
        "{e}"
    );
    let step = Disturbance::horizontal_force(
        &m,
        "hip",
        Profile::Step {
            time: 2.2,
            magnitude: -5.0,
        },
    )
    .unwrap();
    let cfg = LoopConfig {
        plant: None,
        noise: None,
        compensation: Compensation::Ndob(Ndob::new(0.1, 30.0, JumpMap::Paper).unwrap()),
        disturbances: vec![step],
        clock: None,
    };
    let e = cfg.validate().unwrap_err();
    assert!(
        matches!(e, DisturbanceError::JumpsMidStep(t) if (t - 2.2).abs() < 1e-12),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(e.contains("jumps at t = 2.2") && e.contains("DH1"), "{e}");
    let bad = Profile::Trapezoid {
        start: 3.0,
        full: 2.0,
        hold_end: 6.0,
        end: 7.0,
        magnitude: 1.0,
    };
    assert!(Disturbance::horizontal_force(&m, "hip", bad).is_err());
    let _ = g;
}

#[test]
fn sustained_push_limit_of_the_zero_dynamics_holds_in_simulation() {
    // With the NDOB the posture stays on Z, so the largest constant hip push with a periodic
    // orbit of the (pushed) zero dynamics is the largest the robot survives.
    let Rig {
        m,
        g,
        zd,
        ctrl,
        ndob: o,
    } = rig();
    let limit = hzd_ndob::gait::design::sustained_push_limit(&m, &g, -1.0, 0.01).unwrap();
    let run = |f: f64| {
        let push = Disturbance::horizontal_force(
            &m,
            "hip",
            Profile::Ramp {
                start: 0.5,
                end: 2.5,
                magnitude: -f,
            },
        )
        .unwrap();
        let cfg = LoopConfig {
            plant: None,
            noise: None,
            compensation: Compensation::Ndob(o),
            disturbances: vec![push],
            clock: None,
        };
        let s = SimSettings {
            duration: 30.0,
            output_rate: 0.0,
            ..SimSettings::default()
        };
        simulate_loop(
            &m,
            &g,
            &ctrl,
            &cfg,
            &zd.orbit_start().0,
            &zd.orbit_start().1,
            &s,
            zd.step_time,
        )
    };
    let below = run(0.95 * limit);
    assert!(!below.fell, "{} N: {:?}", 0.95 * limit, below.fall_reason);
    let above = run(1.05 * limit);
    assert!(above.fell, "{} N survived", 1.05 * limit);
    assert!(above.fall_reason.unwrap().contains("stopped walking"));
}

#[test]
fn constant_actuated_disturbance_is_rejected_completely() {
    // Proposition 6: a constant disturbance with no tangential component (here d = B c, on the
    // actuated joints only) leaves the zero dynamics alone; with the NDOB the outputs and e_d
    // converge to zero, while the nominal controller keeps a steady output error.
    let Rig {
        m,
        g,
        zd,
        ctrl,
        ndob: o,
    } = rig();
    let d = Disturbance::Generalised {
        vector: VecN::<5>::from_column_slice(&[0.0, 2.0, -1.5, 1.0, 0.8]),
        profile: Profile::Ramp {
            start: 0.5,
            end: 1.5,
            magnitude: 1.0,
        },
        onset: Onset::Time,
    };
    let s = SimSettings {
        duration: 10.0,
        output_rate: 50.0,
        ..SimSettings::default()
    };
    let go = |comp| {
        let cfg = LoopConfig {
            plant: None,
            noise: None,
            compensation: comp,
            disturbances: vec![d.clone()],
            clock: None,
        };
        simulate_loop(
            &m,
            &g,
            &ctrl,
            &cfg,
            &zd.orbit_start().0,
            &zd.orbit_start().1,
            &s,
            zd.step_time,
        )
    };
    let with = go(Compensation::Ndob(o));
    let without = go(Compensation::None);
    assert!(!with.fell && !without.fell);
    let late = |r: &SimResult<5>, f: &dyn Fn(&Sample<5>) -> f64| {
        r.samples
            .iter()
            .filter(|x| x.t > 8.0)
            .map(f)
            .fold(0.0, f64::max)
    };
    let y_ndob = late(&with, &|x| x.y.amax());
    let e_ndob = late(&with, &|x| (x.dhat - x.d).amax());
    let y_nom = late(&without, &|x| x.y.amax());
    assert!(
        y_ndob < 1e-6 && e_ndob < 1e-3,
        "NDOB: y {y_ndob:e}, e_d {e_ndob:e}"
    );
    assert!(
        y_nom > 1e-3,
        "the nominal controller alone keeps an output error: {y_nom:e}"
    );
    // Without a tangential component the walk is the undisturbed one.
    let step = with.impacts.last().unwrap().step_time;
    assert!(
        (step / zd.step_time - 1.0).abs() < 1e-3,
        "{step} vs {}",
        zd.step_time
    );
}

#[test]
fn lemma_1_decomposition_and_the_tangential_component() {
    // v = B v∩ + M v∥ with v∥ ∈ Ker ∂h/∂q (= span σ on Z); the tangential part α of d enters
    // the zero dynamics as ζ(ξ1) α with ζ = λ = γ0 σ (Proposition 4): ξ̇2 = κ2 + d_pivot.
    let m = rabbit();
    let g = shipped_gait(&m);
    let mut data = Data::new(&m);
    let mut r = rng(11);
    for k in 0..=10 {
        let th = g.theta_plus + (g.theta_minus - g.theta_plus) * k as f64 / 10.0;
        let (q, sigma, _) = g.surface(th);
        let o = g.outputs(&q, &sigma);
        assert!((o.dy_dq * sigma).amax() < 1e-12, "σ spans Ker ∂h/∂q");
        let mm = *crba(&m, &mut data, &q);
        let lambda = mm.row(0).dot(&sigma.transpose());
        for _ in 0..5 {
            let v = random_vec::<5>(&mut r, 10.0);
            // Solve [B, Mσ] [v∩; α] = v.
            let mut a = MatN::<5>::zeros();
            for i in 1..5 {
                a[(i, i - 1)] = 1.0;
            }
            a.set_column(4, &(mm * sigma));
            let sol = hzd_ndob::linalg::Lu::new(&a).unwrap().solve(&v);
            let alpha = sol[4];
            let mut recon = mm * sigma * alpha;
            for i in 1..5 {
                recon[i] += sol[i - 1];
            }
            assert!((recon - v).amax() < 1e-10);
            // The tangential component is fixed by the unactuated row: α = v_pivot / λ.
            assert!((alpha - v[0] / lambda).abs() < 1e-10 * (1.0 + alpha.abs()));
        }
    }
}

#[test]
fn disturbance_rate_matches_finite_differences() {
    // ḋ = J̇ᵀF + JᵀḞ against a central difference of d(t, q) along (1, q̇), for forces on body
    // points (torso top, swing foot, hip) with a sinusoid-plus-ramp profile, and for a
    // generalised disturbance.
    let m = rabbit();
    let profile = Profile::Sum {
        parts: vec![
            Profile::Ramp {
                start: 0.0,
                end: 2.0,
                magnitude: -7.0,
            },
            Profile::Sinusoid {
                amplitude: 3.0,
                frequency: 1.3,
                phase: 0.4,
                start: 0.0,
            },
        ],
    };
    let mut dists: Vec<Disturbance<5>> = ["torso_top", "swing_foot", "hip"]
        .iter()
        .map(|name| Disturbance::Force {
            frame: m.frame_id(name).unwrap(),
            direction: nalgebra::Vector2::new(0.6, -0.8),
            profile: profile.clone(),
            onset: Onset::Time,
        })
        .collect();
    dists.push(Disturbance::Generalised {
        vector: VecN::<5>::from_column_slice(&[0.5, -1.0, 2.0, 0.0, 1.5]),
        profile,
        onset: Onset::Time,
    });
    let mut data = Data::new(&m);
    let mut worst: f64 = 0.0;
    for k in 0..20 {
        let x = k as f64;
        let q = VecN::<5>::from_fn(|i, _| 0.3 * (0.7 * x + i as f64).sin());
        let qd = VecN::<5>::from_fn(|i, _| 1.5 * (1.1 * x - i as f64).cos());
        let t = 0.05 + 0.09 * x;
        for dist in &dists {
            let at = dist.attachment(&m);
            forward_kinematics(&m, &mut data, &q);
            let rate = dist.generalised_rate(&m, &data, &at, t, &qd);
            let dt = 1e-6;
            forward_kinematics(&m, &mut data, &(q + qd * dt));
            let up = dist.generalised(&m, &data, &at, t + dt);
            forward_kinematics(&m, &mut data, &(q - qd * dt));
            let down = dist.generalised(&m, &data, &at, t - dt);
            let fd = (up - down) / (2.0 * dt);
            worst = worst.max((rate - fd).amax() / (1.0 + fd.amax()));
        }
    }
    assert!(worst < 1e-7, "relative error {worst:e}");
}

#[test]
fn ark_and_dopri5_agree_on_the_pushed_ndob_run() {
    // The default (implicit–explicit ARK) against DOPRI5 (explicit, stability-limited steps,
    // measured 3.0e-9 rad from a 1e-11 reference) on 8 s of the paper's push with the NDOB.
    let Rig {
        m,
        g,
        zd,
        ctrl,
        ndob,
    } = rig();
    let cfg = LoopConfig {
        plant: None,
        noise: None,
        compensation: Compensation::Ndob(ndob),
        disturbances: vec![
            Disturbance::horizontal_force(&m, "hip", Profile::paper_push(-10.0)).unwrap(),
        ],
        clock: None,
    };
    let (q0, qd0) = zd.orbit_start();
    let run_weighted = |integrator, observer_error_weight| {
        let s = SimSettings {
            duration: 8.0,
            output_rate: 100.0,
            integrator,
            observer_error_weight,
            ..SimSettings::default()
        };
        simulate_loop(&m, &g, &ctrl, &cfg, &q0, &qd0, &s, zd.step_time)
    };
    let run = |integrator| run_weighted(integrator, OBSERVER_ERROR_WEIGHT);
    let (a, b) = (run(Integrator::Auto), run(Integrator::Dopri5));
    assert!(!a.fell && !b.fell);
    assert_eq!(a.impacts.len(), b.impacts.len());
    assert_eq!(a.samples.len(), b.samples.len());
    let (mut dq, mut dd): (f64, f64) = (0.0, 0.0);
    for (x, y) in a.samples.iter().zip(&b.samples) {
        dq = dq.max((x.q - y.q).amax());
        dd = dd.max((x.dhat - y.dhat).amax());
    }
    println!("max |Δq| {dq:e} rad, |Δd̂| {dd:e} N·m");
    // Measured 2.0e-7 rad and 5.3e-5 N·m (see OBSERVER_ERROR_WEIGHT).
    assert!(dq < 1e-6 && dd < 2e-4, "Δq {dq:e}, Δd̂ {dd:e}");
    for (x, y) in a.impacts.iter().zip(&b.impacts) {
        assert!((x.t - y.t).abs() < 1e-6, "impact at {} vs {}", x.t, y.t);
    }
    assert!(a.rhs_evaluations * 2 < b.rhs_evaluations);
    // The observer's error weight trades accuracy in d̂ for evaluations (measured here, against
    // DOPRI5 at 1e-8: weight 1 1.6e-4 N·m with 12.3k evaluations, 0.01 9.9e-6 N·m with 21.2k).
    let dhat_error = |r: &SimResult<5>| {
        r.samples
            .iter()
            .zip(&b.samples)
            .map(|(x, y)| (x.dhat - y.dhat).amax())
            .fold(0.0, f64::max)
    };
    let (loose, tight) = (
        run_weighted(Integrator::Auto, 1.0),
        run_weighted(Integrator::Auto, 0.01),
    );
    assert!(!loose.fell && !tight.fell);
    let (el, et) = (dhat_error(&loose), dhat_error(&tight));
    println!(
        "weight 1: {el:e} N·m, {} evaluations; 0.01: {et:e} N·m, {}",
        loose.rhs_evaluations, tight.rhs_evaluations
    );
    assert!(et * 5.0 < el, "d̂ error {et:e} at 0.01 vs {el:e} at 1");
    assert!(
        loose.rhs_evaluations < a.rhs_evaluations && a.rhs_evaluations < tight.rhs_evaluations,
        "{} / {} / {}",
        loose.rhs_evaluations,
        a.rhs_evaluations,
        tight.rhs_evaluations
    );
}

#[test]
fn the_estimate_starts_at_zero_under_a_disturbance_present_at_t0() {
    // d̂(0) = 0 (z(0) = −p(q̇(0))) even when d(0) ≠ 0; e_d(0) = −d(0).
    let Rig {
        m,
        g,
        zd,
        ctrl,
        ndob,
    } = rig();
    let cfg = LoopConfig {
        plant: None,
        noise: None,
        compensation: Compensation::Ndob(ndob),
        disturbances: vec![Disturbance::Generalised {
            vector: VecN::<5>::from_column_slice(&[0.0, 2.0, -1.0, 0.5, 0.0]),
            profile: Profile::Ramp {
                start: -1.0,
                end: 100.0,
                magnitude: 101.0,
            },
            onset: Onset::Time,
        }],
        clock: None,
    };
    let s = SimSettings {
        duration: 0.05,
        output_rate: 1000.0,
        ..SimSettings::default()
    };
    let (q0, qd0) = zd.orbit_start();
    let r = simulate_loop(&m, &g, &ctrl, &cfg, &q0, &qd0, &s, zd.step_time);
    let first = &r.samples[0];
    assert_eq!(first.t, 0.0);
    assert!(first.d.amax() > 1.0, "{}", first.d);
    assert!(first.dhat.amax() < 1e-12, "d̂(0) = {}", first.dhat);
}

/// Two pushes on the same point act as one with the summed profile.
#[test]
fn disturbances_add_up() {
    let Rig {
        m,
        g,
        zd,
        ctrl,
        ndob: o,
    } = rig();
    let a = Profile::paper_push(-4.0);
    let b = Profile::Ramp {
        start: 1.0,
        end: 2.5,
        magnitude: -3.0,
    };
    let s = SimSettings {
        duration: 4.0,
        output_rate: 0.0,
        ..SimSettings::default()
    };
    let (q0, qd0) = zd.orbit_start();
    let run = |dists: Vec<Disturbance<5>>| {
        let cfg = LoopConfig {
            plant: None,
            noise: None,
            compensation: Compensation::Ndob(o),
            disturbances: dists,
            clock: None,
        };
        cfg.validate().unwrap();
        simulate_loop(&m, &g, &ctrl, &cfg, &q0, &qd0, &s, zd.step_time)
    };
    let two = run(vec![
        Disturbance::horizontal_force(&m, "hip", a.clone()).unwrap(),
        Disturbance::horizontal_force(&m, "hip", b.clone()).unwrap(),
    ]);
    let one = run(vec![Disturbance::horizontal_force(
        &m,
        "hip",
        Profile::Sum { parts: vec![a, b] },
    )
    .unwrap()]);
    assert_eq!(two.steps, one.steps);
    assert!(two.steps >= 6);
    assert!(
        (two.final_q - one.final_q).amax() < 1e-7,
        "{}",
        (two.final_q - one.final_q).amax()
    );
    assert_eq!(two.onsets, vec![Some(0.0), Some(0.0)]);
}

/// A push timed by step and phase starts when that step reaches that phase (and not before);
/// one timed from phase 0 starts at the impact that begins its step.
#[test]
fn phase_timed_pushes_start_at_their_step_and_phase() {
    let Rig {
        m,
        g,
        zd,
        ctrl,
        ndob: o,
    } = rig();
    let pulse = Profile::Trapezoid {
        start: 0.0,
        full: 0.05,
        hold_end: 0.15,
        end: 0.2,
        magnitude: -15.0,
    };
    let hip = m.frame_id("hip").unwrap();
    let push = |onset| Disturbance::Force {
        frame: hip,
        direction: nalgebra::Vector2::new(1.0, 0.0),
        profile: pulse.clone(),
        onset,
    };
    let cfg = LoopConfig {
        plant: None,
        noise: None,
        compensation: Compensation::Ndob(o),
        disturbances: vec![
            push(Onset::Phase {
                step: 3,
                phase: 0.4,
            }),
            push(Onset::Phase {
                step: 5,
                phase: 0.0,
            }),
            push(Onset::Phase {
                step: 1000,
                phase: 0.5,
            }),
        ],
        clock: None,
    };
    cfg.validate().unwrap();
    let s = SimSettings {
        duration: 4.0,
        output_rate: 1000.0,
        ..SimSettings::default()
    };
    let (q0, qd0) = zd.orbit_start();
    let r = simulate_loop(&m, &g, &ctrl, &cfg, &q0, &qd0, &s, zd.step_time);
    assert!(!r.fell, "{:?}", r.fall_reason);
    let t3 = r.onsets[0].expect("step 3 reached phase 0.4");
    // Step 3 runs from the 2nd impact to the 3rd.
    assert!(t3 > r.impacts[1].t && t3 < r.impacts[2].t);
    let t5 = r.onsets[1].expect("step 5 started");
    assert!(
        (t5 - r.impacts[3].t).abs() < 1e-12,
        "{t5} vs {}",
        r.impacts[3].t
    );
    assert_eq!(r.onsets[2], None);
    // The phase at the onset, from the dense output around it.
    let near: Vec<_> = r
        .samples
        .iter()
        .filter(|x| (x.t - t3).abs() < 2e-3)
        .collect();
    for x in &near {
        let s = g.phase(x.theta);
        assert!((s - 0.4) * (x.t - t3) >= -1e-9, "phase {s} at t = {}", x.t);
    }
    // No force before the first onset, the pulse's shape after it.
    for x in &r.samples {
        let tl = x.t - t3;
        let expect = if x.t < t5 || x.t > t5 + 0.2 {
            pulse.value(tl)
        } else {
            pulse.value(tl) + pulse.value(x.t - t5)
        };
        assert!(
            (x.force[0] - expect).abs() < 1e-9,
            "t {}: {} vs {expect}",
            x.t,
            x.force[0]
        );
    }
    // With an observer a phase-timed jump is allowed only at phase 0 (an impact).
    let step = |phase| LoopConfig::<5> {
        plant: None,
        noise: None,
        clock: None,
        compensation: Compensation::Ndob(o),
        disturbances: vec![Disturbance::Force {
            frame: hip,
            direction: nalgebra::Vector2::new(1.0, 0.0),
            profile: Profile::Step {
                time: 0.0,
                magnitude: -2.0,
            },
            onset: Onset::Phase { step: 2, phase },
        }],
    };
    assert!(step(0.0).validate().is_ok());
    let e = step(0.3).validate().unwrap_err();
    assert!(matches!(e, DisturbanceError::JumpsMidStep(_)), "{e:?}");
    assert!(e.to_string().contains("DH1"), "{e}");
}

/// The integrators stop at the corners of the profiles (in simulation time, from each
/// disturbance's onset) instead of stepping across them.
#[test]
fn profile_breakpoints_are_the_corners() {
    let push = Profile::paper_push(-10.0);
    let mut t = -1.0;
    let mut seen = Vec::new();
    while let Some(b) = push.next_breakpoint(t) {
        seen.push(b);
        t = b;
    }
    assert_eq!(seen, vec![2.0, 3.0, 6.0, 7.0]);
    let sum = Profile::Sum {
        parts: vec![
            Profile::Ramp {
                start: 0.5,
                end: 2.5,
                magnitude: 1.0,
            },
            Profile::Sinusoid {
                amplitude: 1.0,
                frequency: 2.0,
                phase: 0.0,
                start: 1.0,
            },
        ],
    };
    assert_eq!(sum.next_breakpoint(0.0), Some(0.5));
    assert_eq!(sum.next_breakpoint(0.5), Some(1.0));
    assert_eq!(sum.next_breakpoint(1.0), Some(2.5));
    assert_eq!(sum.next_breakpoint(2.5), None);
    let m = rabbit();
    let d = vec![Disturbance::horizontal_force(&m, "hip", push).unwrap()];
    let mut a = vec![d[0].start(&m)];
    let next_breakpoint =
        |a: &[Active], t| Disturbances::with_states(&d, a.to_vec()).next_breakpoint(t);
    assert_eq!(next_breakpoint(&a, 0.0), Some(2.0));
    // At a breakpoint (to within 1 ns), the next one.
    assert_eq!(next_breakpoint(&a, 3.0 - 1e-10), Some(6.0));
    // Clocks started later shift the corners; a disturbance not started has none.
    a[0].t_on = Some(1.25);
    assert_eq!(next_breakpoint(&a, 3.0), Some(3.25));
    assert_eq!(next_breakpoint(&a, 3.25), Some(4.25));
    a[0].t_on = None;
    assert_eq!(next_breakpoint(&a, 0.0), None);
}

/// (26) on a push the leg swaps carry from body to body (at the stance knee, which becomes the
/// swing knee), timed by gait phase: the residual is taken on what the simulator applied.
/// Torque saturation breaks (26), so the same run with tight limits shows a residual.
#[test]
fn output_error_dynamics_hold_for_a_phase_timed_push_on_a_swapped_leg() {
    use hzd_ndob::analysis::paper::output_error_residual;
    let Rig {
        m,
        g,
        zd,
        ctrl,
        ndob: o,
    } = rig();
    let knee = m.frame_id("stance_femur").unwrap();
    let cfg = LoopConfig {
        plant: None,
        noise: None,
        compensation: Compensation::Ndob(o),
        disturbances: vec![Disturbance::Force {
            frame: knee,
            direction: nalgebra::Vector2::new(1.0, 0.0),
            profile: Profile::Trapezoid {
                start: 0.0,
                full: 0.3,
                hold_end: 1.2,
                end: 1.5,
                magnitude: -6.0,
            },
            onset: Onset::Phase {
                step: 2,
                phase: 0.3,
            },
        }],
        clock: None,
    };
    cfg.validate().unwrap();
    let s = SimSettings {
        duration: 3.5,
        output_rate: 500.0,
        ..SimSettings::default()
    };
    let (q0, qd0) = zd.orbit_start();
    let r = simulate_loop(&m, &g, &ctrl, &cfg, &q0, &qd0, &s, zd.step_time);
    assert!(!r.fell, "{:?}", r.fall_reason);
    let t_on = r.onsets[0].unwrap();
    let swaps = r
        .impacts
        .iter()
        .filter(|i| i.t > t_on && i.t < t_on + 1.5)
        .count();
    assert!(swaps >= 2, "{swaps} leg swaps during the push");
    let res = output_error_residual(&m, &g, &ctrl, &cfg, &r);
    assert!(res < 1e-6, "residual of (26): {res:e}");
    // The same push against torques clamped to ±5 N·m: (26) no longer holds.
    let mut weak = m.clone();
    weak.torque_limit = vec![5.0; 4];
    let tight = Controller {
        saturate: true,
        ..ctrl.clone()
    };
    let r = simulate_loop(&weak, &g, &tight, &cfg, &q0, &qd0, &s, zd.step_time);
    let res = output_error_residual(&weak, &g, &tight, &cfg, &r);
    assert!(res > 1e-3, "saturated run's residual {res:e}");
    // Nor on a plant whose torso is 20 % heavier than the controller's model.
    let torso = m.link_names.iter().position(|l| l == "torso").unwrap();
    let heavy = LoopConfig {
        plant: Some(
            m.with_scaled_link(
                torso,
                &LinkScale {
                    mass: 1.2,
                    ..LinkScale::default()
                },
            )
            .unwrap(),
        ),
        ..cfg.clone()
    };
    let r = simulate_loop(&m, &g, &ctrl, &heavy, &q0, &qd0, &s, zd.step_time);
    let res = output_error_residual(&m, &g, &ctrl, &heavy, &r);
    assert!(res > 1e-3, "mismatched run's residual {res:e}");
}

/// The push-tolerance bisection on the three-link walker: the limit it returns is survived and
/// a push one tolerance stronger is not; the NDOB tolerates more than the nominal controller.
/// The CLI prints and saves the table for any built-in model's gait.
#[test]
fn push_tolerance_brackets_the_limit() {
    use hzd_ndob::analysis::tolerance::{push_limit, survives, tolerance_scenario};
    use hzd_ndob::scenario::ModelCache;
    let models = ModelCache::default();
    let base = tolerance_scenario("three-link", "three-link", &models).unwrap();
    let tol = 0.1;
    let limit = push_limit(&base, &models, 0.1, "none", -1.0, tol, 20.0).unwrap();
    let (nominal, runs) = (limit.limit, limit.runs);
    // The rule reported is the one that ended the weakest push not survived.
    let ended = limit.ended_by.expect("20 N is not survived");
    assert!(
        ended.force < -nominal && ended.force >= -(nominal + tol),
        "{ended:?}"
    );
    let again = hzd_ndob::analysis::tolerance::outcome(&base, &models, 0.1, "none", ended.force)
        .unwrap()
        .unwrap();
    assert_eq!(again, ended);
    assert!(
        runs > 5 && nominal > 1.0 && nominal < 20.0,
        "{nominal} N in {runs} runs"
    );
    assert!(survives(&base, &models, 0.1, "none", -nominal).unwrap());
    assert!(!survives(&base, &models, 0.1, "none", -(nominal + tol)).unwrap());
    let ndob = push_limit(&base, &models, 0.1, "hybrid", -1.0, tol, 20.0)
        .unwrap()
        .limit;
    assert!(ndob > nominal + 1.0, "NDOB {ndob} N vs nominal {nominal} N");
    let out = std::env::temp_dir().join(format!("hzd-ndob-tol-{}.json", std::process::id()));
    let o = run(&[
        "push-tolerance",
        "--gaits",
        "three-link",
        "--eps-c",
        "0.1",
        "--max",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let rows = v["tables"][0]["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    let row = rows.iter().find(|r| r["observer"] == "none").unwrap();
    assert!((row["backward"].as_f64().unwrap() - nominal).abs() < 1e-12);
    // The table and its JSON say what ended the weakest push not survived.
    assert_eq!(row["backward_ended_by"]["kind"], ended.kind);
    assert!((row["backward_ended_by"]["force"].as_f64().unwrap() - ended.force).abs() < 1e-12);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("ended by") && stdout.contains(ended.kind),
        "{stdout}"
    );
    std::fs::remove_file(&out).ok();
}

/// Issue 15, item 3: on the default gait the NDOB walks through the paper's trapezoid at 10 N
/// backward and at 10 N forward, at ε_c = 0.05 and 0.1, and the nominal controller (ε_c = 0.1)
/// still stops walking under the paper's −10 N push; on the energy-optimal gait the forward
/// push breaks the NDOB run too (so the bracket tests something).
#[test]
fn the_default_gait_carries_the_paper_push_both_ways_with_the_ndob() {
    use hzd_ndob::analysis::tolerance::{outcome, tolerance_scenario};
    use hzd_ndob::scenario::ModelCache;
    let models = ModelCache::default();
    let base = tolerance_scenario("rabbit", "rabbit", &models).unwrap();
    for eps_c in [0.05, 0.1] {
        for force in [-10.0, 10.0] {
            let end = outcome(&base, &models, eps_c, "hybrid", force).unwrap();
            assert!(end.is_none(), "NDOB, ε_c {eps_c}, {force} N: {end:?}");
        }
    }
    let nominal = outcome(&base, &models, 0.1, "none", -10.0)
        .unwrap()
        .expect("the nominal controller walks through the paper's push");
    assert_eq!(nominal.kind, "stopped_walking", "{nominal:?}");
    let efficient = tolerance_scenario("rabbit", "rabbit-efficient", &models).unwrap();
    let end = outcome(&efficient, &models, 0.1, "hybrid", 10.0).unwrap();
    assert!(
        end.is_some(),
        "the efficient gait carries +10 N with the NDOB"
    );
}

/// An observer ε beyond any run's length is refused (issue 17: ε = 1e13 took 5 s for a 3 s
/// run, 1e15 more than a minute); a slow but usable one is not.
#[test]
fn an_observer_slower_than_any_run_is_refused() {
    assert_eq!(
        Ndob::new(1e12, 30.0, JumpMap::Paper),
        Err(ObserverError::TooSlow(1e12))
    );
    assert!(Ndob::new(MAX_EPS, 30.0, JumpMap::Paper).is_ok());
}

/// Ideal compensation (`u = u_n − Π_d d`) under a constant hip push `force` from t = 0 (or a
/// ramp to it over 0.5–2.5 s with `ramp`), from `q0, qd0`.
fn pushed_run(
    rig: &Rig,
    force: f64,
    ramp: bool,
    start: (VecN<5>, VecN<5>),
    duration: f64,
    rtol: f64,
) -> SimResult<5> {
    let profile = if ramp {
        Profile::Ramp {
            start: 0.5,
            end: 2.5,
            magnitude: force,
        }
    } else {
        Profile::Step {
            time: 0.0,
            magnitude: force,
        }
    };
    let push = Disturbance::horizontal_force(&rig.m, "hip", profile).unwrap();
    let cfg = LoopConfig {
        plant: None,
        noise: None,
        compensation: Compensation::Ideal,
        disturbances: vec![push],
        clock: None,
    };
    let mut s = SimSettings {
        duration,
        output_rate: 0.0,
        ..SimSettings::default()
    };
    s.tol.rtol = rtol;
    s.tol.atol = rtol * 1e-2;
    simulate_loop(
        &rig.m,
        &rig.g,
        &rig.ctrl,
        &cfg,
        &start.0,
        &start.1,
        &s,
        rig.zd.step_time,
    )
}

/// Issue 15: the zero-dynamics orbit under a sustained push, backward and forward, is the
/// closed loop's under that constant push with ideal compensation (which keeps the outputs on
/// Z): started on the pushed orbit, every step takes the predicted time and leaves the impact
/// with the predicted θ̇⁺.
#[test]
fn the_pushed_zero_dynamics_orbit_is_the_closed_loop_orbit_under_a_constant_push() {
    let rig = rig();
    for force in [-6.0, 1.0] {
        let zd = analyze(&rig.m, &rig.g, force).unwrap();
        assert!(zd.exists, "{force} N");
        let r = pushed_run(&rig, force, false, zd.orbit_start(), 4.0, 1e-11);
        assert!(!r.fell, "{force} N: {:?}", r.fall_reason);
        assert!(r.impacts.len() >= 5, "{force} N: {} steps", r.impacts.len());
        let c0 = rig.g.c0();
        for imp in &r.impacts[1..] {
            let dt = (imp.step_time - zd.step_time).abs();
            let thd_plus: f64 = c0.iter().zip(imp.qd_plus.iter()).map(|(a, b)| a * b).sum();
            let dthd = (thd_plus - zd.theta_dot_plus).abs();
            assert!(
                dt < 1e-6 && dthd < 1e-6,
                "{force} N: step time off by {dt:.2e} s, θ̇⁺ by {dthd:.2e}"
            );
        }
        // A forward push speeds the walk up, a backward one slows it.
        assert_eq!(zd.speed > rig.zd.speed, force > 0.0, "{force} N");
    }
}

/// Issue 15: the largest sustained push whose orbit the ground carries
/// (`gait::sustained::ground_limit`) holds in simulation on both sides: with ideal
/// compensation, a push ramped to 97 % of it walks 20 s; to 105 % the robot falls by the rule
/// the limit names (forward: the stance foot slips; backward: no orbit, it stops walking or a step times out).
#[test]
fn the_ground_limit_of_a_sustained_push_is_survived_below_and_broken_above() {
    use hzd_ndob::gait::sustained::{ground_limit, GroundConstraint};
    let rig = rig();
    for direction in [-1.0, 1.0] {
        let limit = ground_limit(&rig.m, &rig.g, direction, 1e-3).unwrap();
        let by = limit.limited_by.expect("a limit below the search bound");
        let start = rig.zd.orbit_start();
        let below = pushed_run(
            &rig,
            direction * 0.97 * limit.force,
            true,
            start,
            20.0,
            1e-9,
        );
        assert!(
            !below.fell,
            "{direction}: 97 % of {} N: {:?}",
            limit.force, below.fall_reason
        );
        let above = pushed_run(
            &rig,
            direction * 1.05 * limit.force,
            true,
            start,
            20.0,
            1e-9,
        );
        let fall = above.fall.expect("105 % survived");
        let expected = match by {
            GroundConstraint::Friction | GroundConstraint::ImpactFriction => "slipped",
            // No orbit: the robot slows to a standstill, by either rule.
            GroundConstraint::NoOrbit if fall.kind() == "timeout" => "timeout",
            GroundConstraint::NoOrbit => "stopped_walking",
            GroundConstraint::NormalForce => "lift_off",
            GroundConstraint::LiftOff => "invalid_impact",
        };
        assert_eq!(
            fall.kind(),
            expected,
            "{direction}: {by:?} at {} N: {fall}",
            limit.force
        );
    }
}

/// Proposition 6 numerically: the extended Poincaré map of the robot and the NDOB (its
/// estimate in the map) contains the robot's own map's eigenvalues; at d = 0 the estimate does
/// not depend on the robot's state (the Jacobian is block-triangular), and its block is the
/// transition matrix of `ė = −X⁻¹M⁻¹(q(t)) e` along the orbit (integrated here by RK4 on a
/// densely sampled step), whose determinant is Liouville's `exp(−X⁻¹ ∫₀ᵀ tr M⁻¹ dt)`.
#[test]
fn the_extended_orbit_of_proposition_6_has_the_robots_spectrum_and_the_estimates_transition() {
    use hzd_ndob::analysis::extended::{analyze_extended, observer_stability, Edge};
    use hzd_ndob::analysis::poincare::{analyze_poincare, orbit_state};
    let r = rig();
    let x0 = orbit_state(&r.zd);
    let robot = analyze_poincare(&r.m, &r.g, &r.ctrl, &x0, r.zd.step_time).unwrap();
    // M⁻¹ along the orbit, from a densely sampled nominal step.
    let settings = SimSettings {
        duration: 2.0 * r.zd.step_time,
        output_rate: 20_000.0,
        stop_after_steps: Some(1),
        ..SimSettings::default()
    };
    let (q0, qd0) = (
        VecN::<5>::from_column_slice(&x0[..5]),
        VecN::<5>::from_column_slice(&x0[5..]),
    );
    let run = simulate(&r.m, &r.g, &r.ctrl, &q0, &qd0, &settings, r.zd.step_time);
    let mut data = Data::new(&r.m);
    let mut path: Vec<(f64, MatN<5>)> = (run.samples.iter())
        .map(|s| (s.t, crba(&r.m, &mut data, &s.q).try_inverse().unwrap()))
        .collect();
    let last = path.last().unwrap().1;
    path.push((run.t_end, last));
    for eps in [0.1, 30.0] {
        let ndob = Ndob::new(eps, r.ndob.nu2, JumpMap::Paper).unwrap();
        let cfg = LoopConfig::new(Compensation::Ndob(ndob), None);
        let mut x = x0.clone();
        x.extend([0.0; 5]);
        let ext = analyze_extended(&r.m, &r.g, &r.ctrl, &cfg, &x, r.zd.step_time).unwrap();
        // The fixed point is the orbit's, with d̂ = 0.
        assert!(ext.map.residual < 1e-9, "{}", ext.map.residual);
        for (a, b) in ext.map.fixed_point.iter().zip(&robot.fixed_point) {
            assert!((a - b).abs() < 1e-8, "{a} vs {b}");
        }
        assert!(ext.map.fixed_point[10..].iter().all(|v| v.abs() < 1e-9));
        // Every eigenvalue of the robot's map is one of the extended map's (the time-shift
        // direction's ≈ 0 ones aside).
        for e in robot.eigenvalues.iter().filter(|e| e.norm() > 1e-4) {
            let near = (ext.map.eigenvalues.iter())
                .map(|f| (f - e).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                near < 1e-5 * (1.0 + e.norm()),
                "ε = {eps}: robot eigenvalue {e} is not the extended map's (nearest {near:e})"
            );
        }
        assert!(
            ext.coupling < 1e-5,
            "ε = {eps}: coupling {:e}",
            ext.coupling
        );
        // The estimate's block against the transition matrix, by RK4 on the sampled M⁻¹.
        let k = 1.0 / ndob.x();
        let mut phi = MatN::<5>::identity();
        let mut log_det = 0.0;
        for w in path.windows(2) {
            let ((t0, a), (t1, b)) = (w[0], w[1]);
            let h = t1 - t0;
            let mid = (a + b) * 0.5;
            let f = |mi: &MatN<5>, p: &MatN<5>| -(mi * p) * k;
            let k1 = f(&a, &phi);
            let k2 = f(&mid, &(phi + k1 * (0.5 * h)));
            let k3 = f(&mid, &(phi + k2 * (0.5 * h)));
            let k4 = f(&b, &(phi + k3 * h));
            phi += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
            log_det -= k * h * 0.5 * (a.trace() + b.trace());
        }
        let block = ext.jacobian.view((10, 10), (5, 5)).into_owned();
        let rho = |m: &nalgebra::DMatrix<f64>| {
            m.complex_eigenvalues()
                .iter()
                .map(|e| e.norm())
                .fold(0.0, f64::max)
        };
        let predicted = rho(&nalgebra::DMatrix::from_column_slice(5, 5, phi.as_slice()));
        assert!(
            (ext.observer_radius - predicted).abs() < 1e-4 * predicted,
            "ε = {eps}: the estimate's block radius {} against the transition matrix's {predicted}",
            ext.observer_radius
        );
        assert!((rho(&block) - ext.observer_radius).abs() < 1e-12);
        if eps > 1.0 {
            // Slow enough that every mode of the block is measurable: Liouville.
            let measured = block.determinant().ln();
            assert!(
                (measured - log_det).abs() < 1e-6 * log_det.abs(),
                "ln det {measured} against Liouville's {log_det}"
            );
        }
    }
    let s = observer_stability(&r.m, &r.g, &r.zd, 0.1, JumpMap::Paper, 0.1);
    assert!(s.stable, "{}", s.words());
    let cap = hzd_ndob::analysis::extended::EPS_SEARCH_CAP;
    let range = s.eps_range.expect("stable at 0.1 s");
    assert_eq!(range.high, Edge::Beyond(cap), "{}", s.words());
    assert!(s.fixed_estimate.unwrap() < 1e-9);
}

/// The stable range of ε that `observer_stability` reports is the simulator's: with the
/// continuous jump map (no jump of z, so d̂ jumps by X⁻¹(q̇⁺ − q̇⁻) at every impact) a small ε
/// is unstable; above the reported lower edge the robot started on the orbit with d̂ = 0 walks,
/// well below it it falls at the first impact; and the fixed point is shifted off `O × {0}`.
#[test]
fn the_stable_range_of_eps_is_where_the_robot_walks_under_the_continuous_jump_map() {
    use hzd_ndob::analysis::extended::{observer_stability, Edge};
    let r = rig();
    let s = observer_stability(&r.m, &r.g, &r.zd, 0.1, JumpMap::Continuous, 0.1);
    assert!(!s.stable, "{}", s.words());
    let range = s.eps_range.expect("a stable ε above 0.1 s");
    let Edge::Found(low) = range.low else {
        panic!("the lower edge is bisected: {}", s.words())
    };
    assert!(s.fixed_estimate.unwrap_or(1.0) > 1.0 || s.spectral_radius.is_none());
    let walk = |eps: f64| {
        let ndob = Ndob::new(eps, r.ndob.nu2, JumpMap::Continuous).unwrap();
        let cfg = LoopConfig::new(Compensation::Ndob(ndob), None);
        let settings = SimSettings {
            duration: 20.0,
            output_rate: 0.0,
            ..SimSettings::default()
        };
        let (q0, qd0) = r.zd.orbit_start();
        let run = simulate_loop(
            &r.m,
            &r.g,
            &r.ctrl,
            &cfg,
            &q0,
            &qd0,
            &settings,
            r.zd.step_time,
        );
        (run.fall.is_none(), run.steps)
    };
    let (walks, steps) = walk(1.15 * low);
    assert!(walks && steps > 35, "ε = {}: {steps} steps", 1.15 * low);
    let (walks, steps) = walk(0.85 * low);
    assert!(!walks && steps <= 2, "ε = {}: {steps} steps", 0.85 * low);
    // The paper's map at the same ε keeps the orbit's estimate at zero.
    let p = observer_stability(&r.m, &r.g, &r.zd, 1.15 * low, JumpMap::Paper, 0.1);
    assert!(
        p.stable && p.fixed_estimate.unwrap() < 1e-6,
        "{}",
        p.words()
    );
}

/// Theorem 1 numerically: the ultimate bound of the distance to the orbit is linear in the
/// push's amplitude at small amplitudes for every controller; under a constant push the ideal
/// compensation's bound is the distance from the orbit to the pushed zero dynamics' orbit
/// (which the closed loop converges to); and bad settings are refused.
#[test]
fn the_ultimate_bound_grows_linearly_with_the_push_and_is_the_pushed_orbits_distance() {
    use hzd_ndob::analysis::iss::{iss_study, Family, IssError, IssSettings};
    let r = rig();
    let settings = IssSettings {
        families: vec![
            Family::Constant { sign: -1.0 },
            Family::Sinusoid { frequency: 2.0 },
            Family::RandomPulses { seed: 7 },
        ],
        amplitudes: vec![0.25, 0.5, 1.0],
        ..IssSettings::default()
    };
    let s = iss_study(&r.m, &r.g, &settings).unwrap();
    assert_eq!(s.rows.len(), 3 * 3 * 7);
    // The EKF's loop on its 1 kHz clock has its own orbit, near x*, with a small floor.
    assert!(
        s.clock_orbit
            .as_ref()
            .is_some_and(|o| o.offset < 0.02 && o.spread < 1e-3),
        "{:?}",
        s.clock_orbit
    );
    let bound = |family: &str, c: &str, a: f64| {
        let row = (s.rows.iter())
            .find(|x| x.family == family && x.controller == c && x.amplitude == a)
            .unwrap();
        row.bound_state
            .unwrap_or_else(|| panic!("{family} {c} {a}: fell"))
    };
    for family in [
        "constant backward",
        "sinusoid 2 Hz",
        "random pulses (seed 7)",
    ] {
        for c in hzd_ndob::analysis::iss::CONTROLLERS {
            let row = |a: f64| {
                (s.rows.iter())
                    .find(|x| x.family == family && x.controller == c && x.amplitude == a)
                    .unwrap()
            };
            for a in [0.25, 0.5] {
                let ratio = bound(family, c, 2.0 * a) / bound(family, c, a);
                // On its clock the EKF's bound is known only to its orbit's spread.
                let floor = match c {
                    "EKF" => 2.0 * s.clock_orbit.as_ref().unwrap().spread / bound(family, c, a),
                    _ => 0.0,
                };
                assert!(
                    (ratio - 2.0).abs() < 0.1 + floor,
                    "{family} {c}: bound({})/bound({a}) = {ratio}",
                    2.0 * a
                );
                // The disturbance's measured size scales with the push (the sup over a
                // random train depends on where its pulses land in the steps, which drifts
                // with the push: 1.74–2.06 measured, so only its rate's absence is checked).
                let (small, large) = (row(a), row(2.0 * a));
                for (what, x, y) in [
                    ("‖d∥‖∞", small.d_tangential, large.d_tangential),
                    ("Δd", small.d_jump, large.d_jump),
                ] {
                    assert!(
                        family.starts_with("random") || (y / x - 2.0).abs() < 0.1,
                        "{family} {c} {what}: {x} → {y}"
                    );
                }
                match (small.d_rate, large.d_rate) {
                    (Some(x), Some(y)) => {
                        assert!((y / x - 2.0).abs() < 0.1, "{family} {c} ḋ: {x} → {y}")
                    }
                    (None, None) => assert!(family.starts_with("random")),
                    other => panic!("{family} {c}: {other:?}"),
                }
            }
            let g = (s.gains.iter())
                .find(|g| g.family == family && g.controller == c)
                .unwrap();
            assert_eq!(g.linear_up_to, Some(1.0), "{g:?}");
            let slope = g.slope.unwrap();
            assert!(
                (slope - bound(family, c, 1.0)).abs() < 0.05 * slope,
                "{g:?}"
            );
        }
    }
    // The ideal compensation under a constant push walks the pushed zero dynamics' orbit.
    let x_star = hzd_ndob::analysis::poincare::orbit_state(&r.zd);
    for a in [0.25, 1.0] {
        let pushed = analyze(&r.m, &r.g, -a).unwrap();
        let x = hzd_ndob::analysis::poincare::orbit_state(&pushed);
        let d: f64 = x
            .iter()
            .zip(&x_star)
            .map(|(p, q)| (p - q).powi(2))
            .sum::<f64>()
            .sqrt();
        let b = bound("constant backward", "ideal", a);
        assert!(
            (b - d).abs() < 1e-3 * d,
            "{a} N: bound {b} against the pushed orbit's {d}"
        );
    }
    // The NDOB's estimate error is bounded and linear too; the NDOB halves the nominal gain
    // against a 2 Hz sinusoid (measured 0.49).
    let ndob = |a: f64| {
        (s.rows.iter())
            .find(|x| x.family == "sinusoid 2 Hz" && x.controller == "NDOB" && x.amplitude == a)
            .and_then(|x| x.bound_estimate)
            .unwrap()
    };
    assert!((ndob(1.0) / ndob(0.5) - 2.0).abs() < 0.1);
    let gain = |c: &str| {
        (s.gains.iter())
            .find(|g| g.family == "sinusoid 2 Hz" && g.controller == c)
            .and_then(|g| g.slope)
            .unwrap()
    };
    assert!(gain("NDOB") < 0.6 * gain("nominal"));
    for bad in [
        IssSettings {
            amplitudes: vec![1.0, 0.5],
            ..IssSettings::default()
        },
        IssSettings {
            amplitudes: vec![f64::NAN],
            ..IssSettings::default()
        },
        IssSettings {
            families: vec![Family::Sinusoid { frequency: 0.0 }],
            ..IssSettings::default()
        },
        IssSettings {
            duration: 1.0,
            ..IssSettings::default()
        },
    ] {
        assert!(
            matches!(iss_study(&r.m, &r.g, &bad), Err(IssError::Setting(_))),
            "{bad:?}"
        );
    }
}
