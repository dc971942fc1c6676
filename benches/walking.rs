//! Benchmarks of gait design and hybrid simulation: `cargo bench --bench walking`.

use divan::black_box;
use hzd_ndob::control::Controller;
use hzd_ndob::gait::design::{design, DesignSettings};
use hzd_ndob::gait::start::first_gait;
use hzd_ndob::gait::{analyze, builtin, Gait, GaitFile};
use hzd_ndob::model::*;
use hzd_ndob::sim::{simulate, SimSettings};

fn main() {
    divan::main();
}

fn rabbit() -> Model<5> {
    match AnyModel::load("rabbit").unwrap() {
        AnyModel::N5(m) => m,
        _ => unreachable!(),
    }
}

fn shipped(m: &Model<5>) -> Gait<5> {
    GaitFile::parse(builtin::gait_text("rabbit").unwrap(), "rabbit")
        .unwrap()
        .to_gait(m, "rabbit")
        .unwrap()
}

/// Energy-optimal RABBIT gait at 0.75 m/s from the first gait (as `gait design` starts).
#[divan::bench(sample_count = 5)]
fn design_rabbit_efficient() {
    let m = rabbit();
    let start = first_gait(&m, 5).unwrap();
    black_box(design(&m, &start, &DesignSettings::default()).unwrap());
}

/// Push-aware design, backward only (`--sustained-push -10,0`, or `--min-sustained-push 10`).
#[divan::bench(sample_count = 5)]
fn design_rabbit_push_aware() {
    let m = rabbit();
    let start = first_gait(&m, 5).unwrap();
    let s = DesignSettings {
        sustained_push: Some([-10.0, 0.0]),
        ..DesignSettings::default()
    };
    black_box(design(&m, &start, &s).unwrap());
}

/// A design for sustained pushes both ways (−10..10 N: the shipped default `rabbit`).
#[divan::bench(sample_count = 5)]
fn design_rabbit_both_ways() {
    let m = rabbit();
    let start = first_gait(&m, 5).unwrap();
    let s = DesignSettings {
        sustained_push: Some([-10.0, 10.0]),
        ..DesignSettings::default()
    };
    black_box(design(&m, &start, &s).unwrap());
}

/// A new robot from its URDF: the torso-rooted example walker (`examples/own-robot/`), loaded,
/// its first gait built from its geometry, and the energy-optimal gait at 0.7 m/s designed.
#[divan::bench(sample_count = 5)]
fn design_own_robot_from_urdf() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/own-robot/walker.toml"
    );
    let AnyModel::N5(m) = AnyModel::load(path).unwrap() else {
        unreachable!()
    };
    let start = first_gait(&m, 5).unwrap();
    let s = DesignSettings {
        speed: 0.7,
        ..DesignSettings::default()
    };
    black_box(design(&m, &start, &s).unwrap());
}

fn walk(bencher: divan::Bencher, rate: f64) {
    let m = rabbit();
    let g = shipped(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let ctrl = Controller::from_time_constant(0.1).unwrap();
    let s = SimSettings {
        duration: 10.0,
        output_rate: rate,
        ..SimSettings::default()
    };
    let (q0, qd0) = zd.orbit_start();
    bencher.bench_local(|| {
        let r = simulate(&m, &g, &ctrl, &q0, &qd0, &s, zd.step_time);
        assert!(!r.fell);
        black_box(r)
    });
}

/// 10 s of walking on the shipped gait, rtol 1e-8, no recording (setup outside the timing).
#[divan::bench(sample_count = 20)]
fn walk_10s(bencher: divan::Bencher) {
    walk(bencher, 0.0);
}

/// The same with the 200 Hz time series recorded.
#[divan::bench(sample_count = 20)]
fn walk_10s_recorded(bencher: divan::Bencher) {
    walk(bencher, 200.0);
}

/// One 15 s NDOB push-recovery run (the paper's push, ε = 0.1), no recording. The model, gait
/// and zero-dynamics analysis are prepared once, outside the timing (≈ 1.5 ms).
#[divan::bench(sample_count = 10)]
fn ndob_push_run_15s(bencher: divan::Bencher) {
    ndob_push_run(bencher, hzd_ndob::sim::Integrator::Auto, None);
}

/// The same run with the controller and the NDOB on a 1 kHz clock (exact discretisation,
/// torque held between samples, no delay): the plant alone is integrated, stopping every 1 ms.
#[divan::bench(sample_count = 10)]
fn ndob_push_run_15s_sampled_1khz(bencher: divan::Bencher) {
    use hzd_ndob::observer::Discretization;
    use hzd_ndob::sim::{ControllerClock, ImpactDetection};
    let clock = ControllerClock {
        rate: 1000.0,
        delay: 0,
        quantization: None,
        impact: ImpactDetection::NextSample,
        discretization: Discretization::Exact,
        motor_lag: None,
    };
    ndob_push_run(bencher, hzd_ndob::sim::Integrator::Auto, Some(clock));
}

/// The same run with explicit DOPRI5 (held to ~1 ms steps by the observer's fast decay).
#[divan::bench(sample_count = 10)]
fn ndob_push_run_15s_dopri5(bencher: divan::Bencher) {
    ndob_push_run(bencher, hzd_ndob::sim::Integrator::Dopri5, None);
}

fn ndob_push_run(
    bencher: divan::Bencher,
    integrator: hzd_ndob::sim::Integrator,
    clock: Option<hzd_ndob::sim::ControllerClock>,
) {
    use hzd_ndob::disturbance::{Disturbance, Profile};
    use hzd_ndob::observer::{nu2_over_gait, JumpMap, Ndob};
    use hzd_ndob::sim::{simulate_loop, Compensation, LoopConfig};
    let m = rabbit();
    let g = shipped(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let ctrl = Controller::from_time_constant(0.1).unwrap();
    let cfg = LoopConfig {
        plant: None,
        noise: None,
        compensation: Compensation::Ndob(
            Ndob::new(0.1, nu2_over_gait(&m, &g), JumpMap::Paper).unwrap(),
        ),
        disturbances: vec![
            Disturbance::horizontal_force(&m, "hip", Profile::paper_push(-10.0)).unwrap(),
        ],
        clock,
    };
    let s = SimSettings {
        duration: 15.0,
        output_rate: 0.0,
        integrator,
        ..SimSettings::default()
    };
    let (q0, qd0) = zd.orbit_start();
    bencher.bench_local(|| {
        let r = simulate_loop(&m, &g, &ctrl, &cfg, &q0, &qd0, &s, zd.step_time);
        assert!(!r.fell);
        black_box(r)
    });
}

/// The 15 s paper push with the NDOB (holding its estimate through the impacts) on the floating
/// plant on stiff compliant ground (`CompliantContact::stiff()`): RK4 at 0.1 ms, the controller
/// component every step (issue 29; compare MuJoCo's `mj_step` loop, ≈ 180 ms for the same 15 s
/// at 0.5 ms steps).
#[divan::bench(sample_count = 5)]
fn floating_ndob_push_run_15s_compliant(bencher: divan::Bencher) {
    floating_ndob_push_run(bencher, 1e-4);
}

/// The same with the controller on a 1 kHz clock (torques held between samples).
#[divan::bench(sample_count = 5)]
fn floating_ndob_push_run_15s_compliant_1khz(bencher: divan::Bencher) {
    floating_ndob_push_run(bencher, 1e-3);
}

/// 15 s with the NDOB (hold rule) on MuJoCo's soft contact at its default `solref` (0.02 s),
/// MuJoCo's semi-implicit Euler at its 0.5 ms step, the controller every step — the loop
/// `python/examples/mujoco_rabbit.py` runs around MuJoCo (unpushed: pushed, the robot stops at
/// 4.87 s on this ground, so a 15 s run needs no push).
#[divan::bench(sample_count = 10)]
fn floating_ndob_15s_mujoco_contact_euler(bencher: divan::Bencher) {
    floating_soft_run(bencher, hzd_ndob::plant::Method::SemiImplicitEuler);
}

/// The same with RK4 at 0.5 ms.
#[divan::bench(sample_count = 10)]
fn floating_ndob_15s_mujoco_contact_rk4(bencher: divan::Bencher) {
    floating_soft_run(bencher, hzd_ndob::plant::Method::Rk4);
}

fn floating_soft_run(bencher: divan::Bencher, method: hzd_ndob::plant::Method) {
    use hzd_ndob::plant::{walk, Ground, GroundContact, SoftContact};
    use hzd_ndob::runtime::{ControllerSettings, HoldRule, HzdController, ImpactHandling};
    let m = rabbit();
    let g = shipped(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let ground = Ground {
        contact: GroundContact::Soft(SoftContact::mujoco_default(m.mu)),
        dt: 5e-4,
        control_period: 5e-4,
        method,
    };
    let mut s =
        ControllerSettings::ndob(0.1, 0.1, hzd_ndob::observer::nu2_over_gait(&m, &g)).unwrap();
    if let Some(o) = s.observer.as_mut() {
        o.impact = ImpactHandling::Hold(HoldRule::default());
    }
    let e = hzd_ndob::plant::Experiment {
        step_time: zd.step_time,
        duration: 15.0,
        disturbances: &[],
        output_rate: 0.0,
    };
    bencher.bench_local(|| {
        let mut c = HzdController::new(&m, &g, s.clone()).unwrap();
        let r = walk(&m, &mut c, &q0, &qd0, &ground, &e);
        assert!(!r.unwrap().fell);
    });
}

fn floating_ndob_push_run(bencher: divan::Bencher, control_period: f64) {
    use hzd_ndob::plant::{CompliantContact, Ground, GroundContact, Method};
    let ground = Ground {
        contact: GroundContact::Compliant(CompliantContact::stiff()),
        dt: 1e-4,
        control_period,
        method: Method::Rk4,
    };
    floating_push_run(bencher, &ground, true);
}

/// The 15 s paper push with the NDOB (the paper's jump map) on the floating plant on rigid
/// ground with Coulomb friction (μ = 0.7: the feet stick), RK4 at 1 ms with the transitions
/// located, the controller on the 1 kHz clock (issue 29: compare `ndob_push_run_15s_sampled_1khz`,
/// the pinned model on the same clock).
#[divan::bench(sample_count = 10)]
fn floating_ndob_push_run_15s_rigid_1khz(bencher: divan::Bencher) {
    use hzd_ndob::plant::{Ground, GroundContact, Method, RigidContact};
    let ground = Ground {
        contact: GroundContact::Rigid(RigidContact { mu: 0.7 }),
        dt: 1e-3,
        control_period: 1e-3,
        method: Method::Rk4,
    };
    floating_push_run(bencher, &ground, false);
}

fn floating_push_run(bencher: divan::Bencher, ground: &hzd_ndob::plant::Ground, hold: bool) {
    use hzd_ndob::plant::walk;
    use hzd_ndob::runtime::{ControllerSettings, HoldRule, HzdController, ImpactHandling};
    let m = rabbit();
    let g = shipped(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let mut s =
        ControllerSettings::ndob(0.1, 0.1, hzd_ndob::observer::nu2_over_gait(&m, &g)).unwrap();
    if let Some(o) = s.observer.as_mut().filter(|_| hold) {
        o.impact = ImpactHandling::Hold(HoldRule::default());
    }
    let push = [hzd_ndob::disturbance::Disturbance::Force {
        frame: m.hip,
        direction: nalgebra::Vector2::new(1.0, 0.0),
        profile: hzd_ndob::disturbance::Profile::paper_push(-10.0),
        onset: hzd_ndob::disturbance::Onset::Time,
    }];
    let e = hzd_ndob::plant::Experiment {
        step_time: zd.step_time,
        duration: 15.0,
        disturbances: &push,
        output_rate: 0.0,
    };
    bencher.bench_local(|| {
        let mut c = HzdController::new(&m, &g, s.clone()).unwrap();
        let r = walk(&m, &mut c, &q0, &qd0, ground, &e);
        assert!(!r.unwrap().fell);
    });
}
