//! Falls are located where their rule starts to hold, to 1e-9 s, as impacts are: for each rule
//! a run to just before the reported time does not fall (its last step ends there, where the
//! rule is checked), and a run to just after it falls at the same time for the same reason.

mod common;
use common::*;
use hzd_ndob::control::Controller;
use hzd_ndob::disturbance::*;
use hzd_ndob::gait::*;
use hzd_ndob::model::*;
use hzd_ndob::sim::ode::Tolerances;
use hzd_ndob::sim::*;
use nalgebra::Vector2;

fn tight(duration: f64) -> SimSettings {
    SimSettings {
        duration,
        tol: Tolerances {
            rtol: 1e-11,
            atol: 1e-13,
            ..Tolerances::default()
        },
        output_rate: 0.0,
        ..SimSettings::default()
    }
}

struct Case<'a> {
    model: &'a Model<5>,
    cfg: LoopConfig<5>,
    settings: SimSettings,
    ctrl: Controller,
}

/// Run `case` as it is and to 1 ns either side of its fall; the fall's kind, checked.
fn located(case: &Case, gait: &Gait<5>, zd: &ZeroDynamics<5>, kind: &str) -> f64 {
    let (q0, qd0) = zd.orbit_start();
    let run = |duration: f64| {
        let s = SimSettings {
            duration,
            ..case.settings.clone()
        };
        simulate_loop(
            case.model,
            gait,
            &case.ctrl,
            &case.cfg,
            &q0,
            &qd0,
            &s,
            zd.step_time,
        )
    };
    let r = run(case.settings.duration);
    let tf = r.fall_time.expect("falls");
    let fall = r.fall.clone().unwrap();
    assert_eq!(fall.kind(), kind, "{fall}");
    assert_eq!(r.fall_reason.as_deref(), Some(fall.to_string().as_str()));
    assert_eq!(r.t_end, tf);
    let before = run(tf - 1e-9);
    assert!(
        !before.fell,
        "{kind}: fell before {tf}: {:?}",
        before.fall_reason
    );
    let after = run(tf + 1e-9);
    assert_eq!(after.fall.as_ref().map(|f| f.kind()), Some(kind));
    assert!(
        (after.fall_time.unwrap() - tf).abs() < 1e-9,
        "{kind}: {tf} vs {}",
        after.fall_time.unwrap()
    );
    tf
}

fn setup() -> (Model<5>, Gait<5>, ZeroDynamics<5>) {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    (m, g, zd)
}

fn nominal(m: &Model<5>, disturbances: Vec<Disturbance<5>>, settings: SimSettings) -> Case<'_> {
    Case {
        model: m,
        cfg: LoopConfig {
            disturbances,
            ..LoopConfig::default()
        },
        settings,
        ctrl: Controller::from_time_constant(0.1).unwrap(),
    }
}

#[test]
fn stopped_walking_under_the_paper_push_is_located() {
    let (m, g, zd) = setup();
    let push = Disturbance::horizontal_force(&m, "hip", Profile::paper_push(-10.0)).unwrap();
    let tf = located(
        &nominal(&m, vec![push], tight(15.0)),
        &g,
        &zd,
        "stopped_walking",
    );
    assert!(tf > 4.0 && tf < 5.5, "{tf}");
}

#[test]
fn slipping_lift_off_hip_torso_and_timeout_are_located() {
    let (m, g, zd) = setup();
    // Slipping: a 10 % friction coefficient.
    let mut spec = hzd_ndob::model::builtin::spec("rabbit").unwrap().unwrap();
    spec.mu = 0.1;
    let icy: Model<5> = Model::from_spec(&spec).unwrap();
    located(&nominal(&icy, vec![], tight(2.0)), &g, &zd, "slipped");
    // Lift-off: with a continuous normal force the friction ratio reaches μ first, so lift-off
    // is a jump: the hip pulled up by 5 × the weight from 0.5 s on, at once.
    let hip = m.frame_id("hip").unwrap();
    let lift = Disturbance::Force {
        frame: hip,
        direction: Vector2::new(0.0, 1.0),
        profile: Profile::Step {
            time: 0.5,
            magnitude: 5.0 * m.total_mass * 9.81,
        },
        onset: Onset::Time,
    };
    let tf = located(&nominal(&m, vec![lift], tight(2.0)), &g, &zd, "lift_off");
    assert_eq!(tf, 0.5);
    // The hip's and the torso's limits set inside the range the gait moves through.
    let walk = simulate(
        &m,
        &g,
        &Controller::from_time_constant(0.1).unwrap(),
        &zd.orbit_start().0,
        &zd.orbit_start().1,
        &SimSettings {
            duration: 1.0,
            output_rate: 1000.0,
            ..SimSettings::default()
        },
        zd.step_time,
    );
    let (lo, hi) = walk
        .samples
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), s| {
            (lo.min(s.hip[1]), hi.max(s.hip[1]))
        });
    let stand = {
        let mut d = Data::new(&m);
        forward_kinematics(&m, &mut d, &VecN::zeros());
        frame_position(&m, &d, m.hip)[1]
    };
    let s = SimSettings {
        hip_min_fraction: 0.5 * (lo + hi) / stand,
        ..tight(2.0)
    };
    located(&nominal(&m, vec![], s), &g, &zd, "hip_too_low");
    let torso = m.torso.unwrap();
    let tilt = |q: &VecN<5>| {
        let mut d = Data::new(&m);
        forward_kinematics(&m, &mut d, q);
        frame_angle(&m, &d, torso).abs()
    };
    let (lo, hi) = walk
        .samples
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), s| {
            (lo.min(tilt(&s.q)), hi.max(tilt(&s.q)))
        });
    let s = SimSettings {
        torso_limit: 0.5 * (lo + hi),
        ..tight(2.0)
    };
    located(&nominal(&m, vec![], s), &g, &zd, "torso_tilt");
    // The timeout is a time: exactly the factor × the step time after the step started.
    let s = SimSettings {
        step_timeout_factor: 0.5,
        ..tight(2.0)
    };
    let tf = located(&nominal(&m, vec![], s), &g, &zd, "timeout");
    assert!((tf - 0.5 * zd.step_time).abs() < 1e-12, "{tf}");
}

/// With ideal compensation the outputs stay on the constraint surface whatever the output
/// dynamics: the push acts on the zero dynamics alone, so the time the robot stops walking
/// does not depend on ε_c (it did, by a step's length, when falls were reported at step ends).
#[test]
fn ideal_compensation_stops_walking_at_the_same_instant_for_every_eps_c() {
    let (m, g, zd) = setup();
    let push = Disturbance::horizontal_force(&m, "hip", Profile::paper_push(-20.0)).unwrap();
    let times: Vec<f64> = [0.05, 0.1, 0.2]
        .iter()
        .map(|&eps_c| {
            let case = Case {
                model: &m,
                cfg: LoopConfig {
                    compensation: Compensation::Ideal,
                    disturbances: vec![push.clone()],
                    ..LoopConfig::default()
                },
                settings: tight(15.0),
                ctrl: Controller::from_time_constant(eps_c).unwrap(),
            };
            located(&case, &g, &zd, "stopped_walking")
        })
        .collect();
    println!("ideal compensation, -20 N: stopped walking at {times:?}");
    for t in &times {
        assert!((t - times[0]).abs() < 1e-9, "{times:?}");
    }
}
