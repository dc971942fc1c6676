//! Closed-loop hybrid walking against the zero-dynamics predictions.

mod common;
use common::*;
use hzd_ndob::control::Controller;
use hzd_ndob::gait::start::five_link_start;
use hzd_ndob::gait::*;
use hzd_ndob::model::*;
use hzd_ndob::sim::ode::Tolerances;
use hzd_ndob::sim::*;

fn setup() -> (Model<5>, Gait<5>, ZeroDynamics<5>) {
    let m = rabbit();
    let g = five_link_start(&m, 0.2, 0.1, 0.15, 0.4, 5).unwrap();
    let zd = analyze(&m, &g, 0.0).unwrap();
    assert!(zd.exists);
    (m, g, zd)
}

fn tight(duration: f64) -> SimSettings {
    SimSettings {
        duration,
        tol: Tolerances {
            rtol: 1e-10,
            atol: 1e-12,
            ..Tolerances::default()
        },
        output_rate: 50.0,
        ..SimSettings::default()
    }
}

#[test]
fn on_the_orbit_it_walks_sixty_seconds_repeating_the_fixed_point() {
    let (m, g, zd) = setup();
    let ctrl = Controller::from_time_constant(0.1).unwrap();
    let q0 = zd.impact.q_plus;
    let qd0 = zd.impact.qd_plus * zd.theta_dot_minus;
    let r = simulate(&m, &g, &ctrl, &q0, &qd0, &tight(60.0), zd.step_time);
    assert!(!r.fell, "{:?}", r.fall_reason);
    assert!(r.steps > 100);
    let mut data = Data::new(&m);
    for i in &r.impacts {
        assert!(
            (i.q_minus - zd.impact.q_minus).amax() < 1e-6,
            "step {}: q⁻ drifted",
            i.step
        );
        assert!((i.qd_minus - zd.impact.sigma_minus * zd.theta_dot_minus).amax() < 1e-6);
        // Step time and length from the zero dynamics.
        assert!(
            (i.step_time / zd.step_time - 1.0).abs() < 1e-4,
            "{} vs {}",
            i.step_time,
            zd.step_time
        );
        assert!((i.step_length / zd.step_length - 1.0).abs() < 1e-6);
        // ξ2⁺ = δ_zero ξ2⁻ (stance-foot angular momenta).
        let before = crba(&m, &mut data, &i.q_minus)
            .row(0)
            .dot(&i.qd_minus.transpose());
        let after = crba(&m, &mut data, &i.q_plus)
            .row(0)
            .dot(&i.qd_plus.transpose());
        assert!((after - zd.delta_zero * before).abs() < 1e-9 * before.abs());
    }
    assert!(
        (r.average_speed / zd.speed - 1.0).abs() < 2e-3,
        "hip speed over 60 s vs step length / step time"
    );
}

#[test]
fn started_off_the_orbit_it_converges_back() {
    let (m, g, zd) = setup();
    let ctrl = Controller::from_time_constant(0.1).unwrap();
    let q0 = zd.impact.q_plus + VecN::<5>::from_column_slice(&[0.0, 0.01, -0.01, 0.02, 0.0]);
    let qd0 = zd.impact.qd_plus * (zd.theta_dot_minus * 1.05)
        + VecN::<5>::from_column_slice(&[0.0, 0.05, 0.0, -0.1, 0.05]);
    // δ² ≈ 0.84: the restricted Poincaré map contracts slowly, so give it 60 s (≈ 137 steps).
    let r = simulate(&m, &g, &ctrl, &q0, &qd0, &tight(60.0), zd.step_time);
    assert!(!r.fell, "{:?}", r.fall_reason);
    let first = (r.impacts[0].qd_minus - zd.impact.sigma_minus * zd.theta_dot_minus).amax();
    let last = r.impacts.last().unwrap();
    let err = (last.qd_minus - zd.impact.sigma_minus * zd.theta_dot_minus).amax();
    assert!(first > 1e-2 && err < 1e-6, "first {first:e}, last {err:e}");
    // The outputs, reset a little at every impact while the state is off the orbit, vanish.
    let early: f64 = r
        .samples
        .iter()
        .filter(|s| s.t < 2.0)
        .map(|s| s.y.amax())
        .fold(0.0, f64::max);
    let late: f64 = r
        .samples
        .iter()
        .filter(|s| s.t > 40.0)
        .map(|s| s.y.amax())
        .fold(0.0, f64::max);
    assert!(
        early > 1e-3 && late < 1e-9,
        "early {early:e}, late {late:e}"
    );
}

#[test]
fn too_slow_a_start_stops_walking_with_a_reason() {
    let (m, g, zd) = setup();
    let ctrl = Controller::from_time_constant(0.1).unwrap();
    let q0 = zd.impact.q_plus;
    let qd0 = zd.impact.qd_plus * (zd.theta_dot_minus * 0.3);
    let r = simulate(&m, &g, &ctrl, &q0, &qd0, &tight(5.0), zd.step_time);
    assert!(r.fell);
    let why = r.fall_reason.unwrap();
    assert!(why.contains("stopped walking"), "{why}");
    assert!(r.fall_time.unwrap() < 5.0);
}

#[test]
fn slipping_is_detected_and_named() {
    let (_, g, zd) = setup();
    let mut spec = hzd_ndob::model::builtin::spec("rabbit").unwrap().unwrap();
    spec.mu = 0.05;
    let icy: Model<5> = Model::from_spec(&spec).unwrap();
    let ctrl = Controller::from_time_constant(0.1).unwrap();
    let r = simulate(
        &icy,
        &g,
        &ctrl,
        &zd.orbit_start().0,
        &zd.orbit_start().1,
        &tight(2.0),
        zd.step_time,
    );
    assert!(r.fell);
    let why = r.fall_reason.unwrap();
    assert!(why.contains("slipped") && why.contains("μ = 0.05"), "{why}");
}

#[test]
fn shipped_gaits_walk_sixty_seconds_on_their_orbits() {
    let m = rabbit();
    for name in ["rabbit", "rabbit-efficient"] {
        let g = GaitFile::parse(hzd_ndob::gait::builtin::gait_text(name).unwrap(), name)
            .unwrap()
            .to_gait(&m, name)
            .unwrap();
        let zd = analyze(&m, &g, 0.0).unwrap();
        let ctrl = Controller::from_time_constant(0.1).unwrap();
        let (q0, qd0) = zd.orbit_start();
        let r = simulate(&m, &g, &ctrl, &q0, &qd0, &tight(60.0), zd.step_time);
        assert!(!r.fell, "{name}: {:?}", r.fall_reason);
        for i in &r.impacts {
            assert!(
                (i.q_minus - zd.impact.q_minus).amax() < 1e-6,
                "{name} step {}",
                i.step
            );
            assert!(
                (i.step_time / zd.step_time - 1.0).abs() < 1e-4,
                "{name}: {} vs {}",
                i.step_time,
                zd.step_time
            );
        }
        assert!(
            (r.average_speed / zd.speed - 1.0).abs() < 2e-3,
            "{name}: {} vs {}",
            r.average_speed,
            zd.speed
        );
    }
}

/// The straight-legged three-link walker (touchdown = "phase": its swing leg passes through the
/// ground mid-step) walks its shipped gait on the orbit, its steps ending at θ⁻ with the foot on
/// the ground; started far from the constraint surface with a slow controller it reaches θ⁻
/// with the foot off the ground, which is reported as a fall.
#[test]
fn the_three_link_walker_walks_its_orbit_with_a_phase_touchdown() {
    let m = three_link();
    assert_eq!(m.touchdown, Touchdown::Phase);
    let g = builtin_gait(&m, "three-link");
    let zd = analyze(&m, &g, 0.0).unwrap();
    assert!(zd.exists);
    let ctrl = Controller::from_time_constant(0.1).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let r = simulate(&m, &g, &ctrl, &q0, &qd0, &tight(30.0), zd.step_time);
    assert!(!r.fell, "{:?}", r.fall_reason);
    assert!(r.impacts.len() >= 60, "{} steps", r.impacts.len());
    let mut data = Data::new(&m);
    for i in &r.impacts {
        assert!((g.theta(&i.q_minus) - g.theta_minus).abs() < 1e-9);
        assert!(
            (i.q_minus - zd.impact.q_minus).amax() < 1e-6,
            "step {}",
            i.step
        );
        assert!(swing_foot(&m, &mut data, &i.q_minus)[1].abs() < 1e-6);
        assert!((i.step_time / zd.step_time - 1.0).abs() < 1e-4);
    }
    assert!((r.average_speed / zd.speed - 1.0).abs() < 2e-3);
    // Far off the surface, with slow output dynamics: the foot is not on the ground at θ⁻.
    let slow = Controller::from_time_constant(0.4).unwrap();
    let mut q_off = q0;
    q_off[2] += 0.25;
    let r = simulate(&m, &g, &slow, &q_off, &qd0, &tight(5.0), zd.step_time);
    assert!(r.fell);
    let why = r.fall_reason.unwrap();
    assert!(why.contains("reached θ⁻ with the swing foot"), "{why}");
}
