//! Model mismatch (the plant differs from the controller's model) and sensor noise.

mod common;
use common::*;
use hzd_ndob::control::Controller;
use hzd_ndob::disturbance::*;
use hzd_ndob::gait::*;
use hzd_ndob::model::*;
use hzd_ndob::observer::*;
use hzd_ndob::sim::noise::SensorNoise;
use hzd_ndob::sim::*;

fn link(m: &Model<5>, name: &str) -> usize {
    m.link_names.iter().position(|l| l == name).unwrap()
}

/// RABBIT with its torso scaled by `scale` (the plant of a mismatch test).
fn scaled_torso(m: &Model<5>, scale: LinkScale) -> Model<5> {
    m.with_scaled_link(link(m, "torso"), &scale).unwrap()
}

#[test]
fn scaled_links_change_the_dynamics_as_physics_says() {
    let m = rabbit();
    let torso = link(&m, "torso");
    let mut data = Data::new(&m);
    let mut r = rng(11);
    let scaled = |k: f64| {
        m.with_scaled_link(
            torso,
            &LinkScale {
                mass: k,
                ..LinkScale::default()
            },
        )
        .unwrap()
    };
    let (m0, m2) = (scaled(0.0), scaled(2.0));
    assert_eq!(scaled(1.0), m);
    assert!((m2.total_mass - m.total_mass - m.mass[torso]).abs() < 1e-12);
    for _ in 0..5 {
        let q = random_vec::<5>(&mut r, 1.0);
        // M and G are linear in one link's mass when its centre of mass stays put.
        let ma = *crba(&m, &mut data, &q);
        let m_0 = *crba(&m0, &mut data, &q);
        let m_2 = *crba(&m2, &mut data, &q);
        assert!((m_2 - 2.0 * ma + m_0).amax() < 1e-12 * ma.amax());
        assert!((m_2 - ma).amax() > 1e-3, "the torso's mass shows in M");
        let ga = *gravity(&m, &mut data, &q);
        let g0 = *gravity(&m0, &mut data, &q);
        let g2 = *gravity(&m2, &mut data, &q);
        assert!((g2 - 2.0 * ga + g0).amax() < 1e-12 * ga.amax());
    }
    // A robot λ times larger (every length × λ, inertias × λ²): M × λ², G × λ.
    let lam = 1.3;
    let mut big = m.clone();
    for b in 0..5 {
        big = big
            .with_scaled_link(
                b,
                &LinkScale {
                    mass: 1.0,
                    inertia: lam * lam,
                    length: lam,
                },
            )
            .unwrap();
    }
    for _ in 0..5 {
        let q = random_vec::<5>(&mut r, 1.0);
        let ma = *crba(&m, &mut data, &q);
        let mb = *crba(&big, &mut data, &q);
        assert!((mb - lam * lam * ma).amax() < 1e-12 * mb.amax());
        let ga = *gravity(&m, &mut data, &q);
        let gb = *gravity(&big, &mut data, &q);
        assert!((gb - lam * ga).amax() < 1e-12 * gb.amax());
    }
    let bad = m.with_scaled_link(
        torso,
        &LinkScale {
            length: 0.0,
            ..LinkScale::default()
        },
    );
    let e = bad.unwrap_err();
    assert!(matches!(e, ModelError::Invalid(_)), "{e:?}");
    assert!(e.to_string().contains("length factor"));
}

struct Setup {
    m: Model<5>,
    g: Gait<5>,
    q0: VecN<5>,
    qd0: VecN<5>,
    step_time: f64,
    ctrl: Controller,
    ndob: Ndob,
}

fn setup() -> Setup {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let ndob = Ndob::new(0.1, nu2_over_gait(&m, &g), JumpMap::Paper).unwrap();
    Setup {
        m,
        g,
        q0,
        qd0,
        step_time: zd.step_time,
        ctrl: Controller::from_time_constant(0.1).unwrap(),
        ndob,
    }
}

fn run(s: &Setup, cfg: &LoopConfig<5>, duration: f64) -> SimResult<5> {
    cfg.validate().unwrap();
    let settings = SimSettings {
        duration,
        ..SimSettings::default()
    };
    simulate_loop(
        &s.m,
        &s.g,
        &s.ctrl,
        cfg,
        &s.q0,
        &s.qd0,
        &settings,
        s.step_time,
    )
}

fn rms_y(r: &SimResult<5>) -> f64 {
    (r.samples.iter().map(|x| x.y.norm_squared()).sum::<f64>() / r.samples.len() as f64).sqrt()
}

#[test]
fn an_exact_plant_or_silent_sensors_change_nothing() {
    let s = setup();
    let push = Disturbance::horizontal_force(&s.m, "hip", Profile::paper_push(-10.0)).unwrap();
    let base = LoopConfig::new(Compensation::Ndob(s.ndob), Some(push));
    let a = run(&s, &base, 4.0);
    // The plant evaluated on its own path, with the same parameters.
    let b = run(
        &s,
        &LoopConfig {
            plant: Some(s.m.clone()),
            ..base.clone()
        },
        4.0,
    );
    assert_eq!(a.steps, b.steps);
    assert!(
        (a.final_q - b.final_q).amax() < 1e-12,
        "{}",
        (a.final_q - b.final_q).amax()
    );
    // Zero noise: the steps now end on every sample (1 kHz), the trajectory is the same to the
    // integration tolerance.
    let c = run(
        &s,
        &LoopConfig {
            noise: Some(SensorNoise {
                q_std: VecN::<5>::zeros(),
                qd_std: VecN::<5>::zeros(),
                rate: 1000.0,
                seed: 3,
            }),
            ..base.clone()
        },
        4.0,
    );
    assert_eq!(a.steps, c.steps);
    assert!(
        (a.final_q - c.final_q).amax() < 1e-6,
        "{}",
        (a.final_q - c.final_q).amax()
    );
}

#[test]
fn the_observer_absorbs_a_heavier_torso() {
    let s = setup();
    let plant = scaled_torso(
        &s.m,
        LinkScale {
            mass: 1.2,
            ..LinkScale::default()
        },
    );
    let nominal = run(
        &s,
        &LoopConfig {
            plant: Some(plant.clone()),
            ..LoopConfig::default()
        },
        6.0,
    );
    let ndob = run(
        &s,
        &LoopConfig {
            plant: Some(plant),
            ..LoopConfig::new(Compensation::Ndob(s.ndob), None)
        },
        6.0,
    );
    let exact = run(&s, &LoopConfig::default(), 6.0);
    assert!(
        !nominal.fell && !ndob.fell,
        "{:?} {:?}",
        nominal.fall_reason,
        ndob.fall_reason
    );
    let (yn, yo, ye) = (rms_y(&nominal), rms_y(&ndob), rms_y(&exact));
    // On the orbit with the exact model the outputs stay at zero; the mismatch makes them
    // move, and the observer takes most of that away.
    assert!(ye < 1e-4, "{ye}");
    assert!(yn > 1e-2, "{yn}");
    assert!(yo < 0.4 * yn, "NDOB {yo} vs nominal {yn}");
    // The estimate is the lumped disturbance: with no external push, d̂ is what the model
    // error costs, and it is not small.
    let peak = ndob
        .samples
        .iter()
        .map(|x| x.dhat.amax())
        .fold(0.0, f64::max);
    assert!(peak > 1.0, "{peak}");
}

#[test]
fn noise_is_reproducible_by_seed_and_reaches_the_outputs() {
    let s = setup();
    let noise = |seed| SensorNoise {
        q_std: VecN::<5>::repeat(2e-4),
        qd_std: VecN::<5>::repeat(2e-3),
        rate: 1000.0,
        seed,
    };
    let cfg = |seed| LoopConfig {
        noise: Some(noise(seed)),
        ..LoopConfig::default()
    };
    let a = run(&s, &cfg(1), 1.5);
    let b = run(&s, &cfg(1), 1.5);
    let c = run(&s, &cfg(2), 1.5);
    assert!(!a.fell);
    assert_eq!(a.final_q, b.final_q);
    assert!((a.final_q - c.final_q).amax() > 1e-7);
    // The controller acts on measured positions: its outputs move by about the noise.
    let y = rms_y(&a);
    assert!(y > 1e-5 && y < 1e-2, "{y}");
}

/// The force-re-estimating jump map is the observer's: with a mismatched plant it estimates the
/// force at the frame as the controller's model places it, not as the plant does.
#[test]
fn force_reestimation_uses_the_controllers_model_of_the_point() {
    let s = setup();
    // A longer torso moves the plant's torso-top frame away from the model's.
    let plant = scaled_torso(
        &s.m,
        LinkScale {
            length: 1.1,
            ..LinkScale::default()
        },
    );
    let top = s.m.frame_id("torso_top").unwrap();
    assert!((plant.frames[top].offset - s.m.frames[top].offset).norm() > 0.05);
    let cfg = LoopConfig {
        plant: Some(plant),
        noise: None,
        compensation: Compensation::Ndob(
            Ndob::new(0.1, s.ndob.nu2, JumpMap::ForceReestimate).unwrap(),
        ),
        disturbances: vec![Disturbance::horizontal_force(
            &s.m,
            "torso_top",
            Profile::paper_push(-4.0),
        )
        .unwrap()],
        clock: None,
    };
    let r = run(&s, &cfg, 8.0);
    assert!(!r.fell, "{:?}", r.fall_reason);
    let mut data = Data::new(&s.m);
    let mut checked = 0;
    for i in r.impacts.iter().filter(|i| i.t > 2.2 && i.t < 6.8) {
        // F̂ by least squares on the model's Jacobian of the frame before the impact, and the
        // estimate restarted on its Jacobian after it (the torso is its own mirror: same frame).
        forward_kinematics(&s.m, &mut data, &i.q_minus);
        let j = frame_jacobian(&s.m, &data, top);
        let f = (j * j.transpose()).try_inverse().unwrap() * (j * i.dhat_minus);
        forward_kinematics(&s.m, &mut data, &i.q_plus);
        let want = frame_jacobian(&s.m, &data, top).transpose() * f;
        assert!(
            (i.dhat_plus - want).amax() < 1e-9 * (1.0 + want.amax()),
            "impact at {:.3} s: d̂⁺ {:?}, expected {:?}",
            i.t,
            i.dhat_plus.as_slice(),
            want.as_slice()
        );
        assert!(f[0] < -1.0, "a backward force is estimated: {f:?}");
        checked += 1;
    }
    assert!(checked >= 3, "only {checked} impacts during the push");
}

/// With sensor noise the paper's jump map keeps the estimate the observer computes (from
/// measured velocities) continuous through an impact, `d̂⁺ = d̂⁻` (30), and the run goes on from
/// that estimate: the measurement noise of the impact instant is not counted twice.
#[test]
fn with_noise_the_jump_keeps_the_measured_estimate_continuous() {
    let s = setup();
    let noise = SensorNoise {
        q_std: VecN::<5>::repeat(1e-4),
        qd_std: VecN::<5>::repeat(2e-3),
        rate: 200.0,
        seed: 5,
    };
    let cfg = LoopConfig {
        plant: None,
        noise: Some(noise),
        compensation: Compensation::Ndob(s.ndob),
        disturbances: vec![],
        clock: None,
    };
    cfg.validate().unwrap();
    let settings = SimSettings {
        duration: 2.0,
        output_rate: 0.0,
        stop_after_steps: Some(2),
        ..SimSettings::default()
    };
    let r = simulate_loop(
        &s.m,
        &s.g,
        &s.ctrl,
        &cfg,
        &s.q0,
        &s.qd0,
        &settings,
        s.step_time,
    );
    assert_eq!(r.impacts.len(), 2, "{:?}", r.fall_reason);
    for i in &r.impacts {
        assert!((i.dhat_plus - i.dhat_minus).amax() < 1e-12 * (1.0 + i.dhat_minus.amax()));
    }
    // The run stopped right after the second impact: the estimate it holds is d̂⁺.
    let last = r.impacts.last().unwrap();
    let held = r.final_dhat.unwrap();
    assert!(
        (held - last.dhat_plus).amax() < 1e-9,
        "held {:?}, d̂⁺ {:?}",
        held.as_slice(),
        last.dhat_plus.as_slice()
    );
    // (Counting the noise twice would be off by X⁻¹ n_q̇ there, which is not small.)
    let (_, nqd) = noise.at(last.t);
    assert!((nqd / s.ndob.x()).amax() > 0.05);
}

/// The paper's (29) with the model's impact map: on the exact model it is the paper's map; on
/// a heavier torso the estimate jumps at each impact by X⁻¹ times the model's error in the
/// post-impact velocity, where the paper's map applied to measured velocities keeps it.
#[test]
fn the_model_predicted_jump_shows_the_impact_map_error() {
    let s = setup();
    let with = |jump, plant: Option<Model<5>>| LoopConfig {
        plant,
        noise: None,
        compensation: Compensation::Ndob(Ndob::new(0.1, s.ndob.nu2, jump).unwrap()),
        disturbances: vec![],
        clock: None,
    };
    let exact = run(&s, &with(JumpMap::Paper, None), 3.0);
    let predicted = run(&s, &with(JumpMap::PaperPredicted, None), 3.0);
    assert!(!exact.fell && exact.impacts.len() >= 5);
    assert_eq!(exact.final_q, predicted.final_q);
    assert_eq!(exact.final_dhat, predicted.final_dhat);
    let heavy = scaled_torso(
        &s.m,
        LinkScale {
            mass: 1.2,
            ..LinkScale::default()
        },
    );
    let kept = run(&s, &with(JumpMap::Paper, Some(heavy.clone())), 3.0);
    let jumped = run(&s, &with(JumpMap::PaperPredicted, Some(heavy)), 3.0);
    assert!(!kept.fell && !jumped.fell, "{:?}", jumped.fall_reason);
    for i in &kept.impacts {
        assert!((i.dhat_plus - i.dhat_minus).amax() < 1e-9);
    }
    let mut data = Data::new(&s.m);
    let mut largest: f64 = 0.0;
    for i in &jumped.impacts {
        let model_plus = impact_map(&s.m, &mut data, &i.q_minus, &i.qd_minus)
            .unwrap()
            .qd_plus;
        let want = (i.qd_plus - model_plus) / s.ndob.x();
        let got = i.dhat_plus - i.dhat_minus;
        assert!(
            (got - want).amax() < 1e-9 * (1.0 + want.amax()),
            "{:?} vs {:?}",
            got.as_slice(),
            want.as_slice()
        );
        largest = largest.max(got.amax());
    }
    assert!(largest > 1.0, "the estimate jumps by {largest} N·m at most");
}
