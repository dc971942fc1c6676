//! The floating plant on rigid ground with Coulomb friction (`plant::RigidContact`, issue 29)
//! against independent facts: a touch-down that sticks is the paper's impact map (the pinned
//! model's own, solved another way); one outside the cone slides with its impulse on the
//! cone's edge, conserving the angular momentum about the contact and losing energy; RABBIT on
//! rigid ground walks the pinned model's walk, touch-down for touch-down, and keeps the paper's
//! contrast; on slippery ground it slips, with the friction at the cone, and walks on.

mod common;
use common::*;
use hzd_ndob::model::*;
use hzd_ndob::plant::{
    rigid_impact, walk, Experiment, FloatingRun, FootMode, Ground, GroundContact, Method,
    RigidContact,
};
use hzd_ndob::runtime::{ControllerSettings, HzdController};
use hzd_ndob::scenario::Scenario;
use nalgebra::Vector2;

fn rigid(mu: f64, dt: f64) -> Ground {
    Ground {
        contact: GroundContact::Rigid(RigidContact { mu }),
        dt,
        control_period: dt,
        method: Method::Rk4,
    }
}

/// The shipped gait's pre-impact state on its orbit, as a floating state at rest on the first
/// foot (which the pinned impact map assumes).
fn pre_impact(m: &Model<5>) -> FloatingState<5> {
    let g = shipped_gait(m);
    let zd = hzd_ndob::gait::analyze(m, &g, 0.0).unwrap();
    FloatingState {
        p: Vector2::zeros(),
        pd: Vector2::zeros(),
        q: zd.impact.q_minus,
        qd: zd.impact.sigma_minus * zd.theta_dot_minus,
    }
}

#[test]
fn a_sticking_touch_down_is_the_papers_impact_map() {
    let m = rabbit();
    let mut d = Data::new(&m);
    let s = pre_impact(&m);
    let pinned = impact_map(&m, &mut d, &s.q, &s.qd).unwrap();
    let c = RigidContact { mu: 0.7 };
    let (after, modes, impulse) = rigid_impact(&m, &mut d, &c, &s, [false, true]).unwrap();
    assert_eq!(modes, [FootMode::Free, FootMode::Stick]);
    let scale = s.qd.amax();
    assert!(
        (after.qd - pinned.qd_post).amax() < 1e-10 * scale,
        "{} vs {}",
        after.qd,
        pinned.qd_post
    );
    assert!((impulse[1] - pinned.impulse).amax() < 1e-10 * pinned.impulse.norm());
    // The old stance foot moves as the pinned map says, upward: it lifts off.
    assert!((after.pd - pinned.old_stance_foot_velocity).amax() < 1e-10);
    assert!(after.pd[1] > 0.0);
    // Both feet eligible: the first foot, moving up after the impact, separates by itself.
    let (both, modes, impulse) = rigid_impact(&m, &mut d, &c, &s, [true, true]).unwrap();
    assert_eq!(modes, [FootMode::Free, FootMode::Stick]);
    assert_eq!(impulse[0], Vector2::zeros());
    assert!((both.qd - after.qd).amax() < 1e-12);
}

#[test]
fn a_touch_down_outside_the_cone_slides_on_its_edge_and_loses_energy() {
    let m = rabbit();
    let mut d = Data::new(&m);
    let s = pre_impact(&m);
    let pinned = impact_map(&m, &mut d, &s.q, &s.qd).unwrap();
    // Below the friction ratio the sticking impulse needs, the foot slides.
    let mu = 0.5 * pinned.friction_ratio;
    let c = RigidContact { mu };
    let (after, modes, p) = rigid_impact(&m, &mut d, &c, &s, [false, true]).unwrap();
    let slip = modes[1].slip().expect("the foot slides");
    assert!(
        (p[1][0] + slip * mu * p[1][1]).abs() < 1e-12 * p[1].norm(),
        "{p:?}"
    );
    forward_kinematics(&m, &mut d, &after.q);
    let foot = FloatingPoint::at(&m, &d, m.swing_foot);
    let v = floating_point_velocity(&m, &d, &after, &foot);
    assert!(v[1].abs() < 1e-10 && v[0] * slip > 0.0, "{v}");
    // The impulse acts at the foot alone: the angular momentum about the foot point is kept,
    // the linear momentum changes by the impulse (the pinned-free `floating_momentum`).
    let (c0, l0) = floating_momentum(&m, &mut d, &s);
    let (c1, l1) = floating_momentum(&m, &mut d, &after);
    forward_kinematics(&m, &mut d, &s.q);
    let at = s.p + FloatingPoint::at(&m, &d, m.swing_foot).r;
    let vc = |st: &FloatingState<5>, d: &mut Data<5>| {
        forward_kinematics(&m, d, &st.q);
        st.pd + com_jacobian(&m, d) * st.qd
    };
    let (v0, v1) = (vc(&s, &mut d), vc(&after, &mut d));
    let mass = m.total_mass;
    assert!(((v1 - v0) * mass - p[1]).amax() < 1e-10);
    let about = |l: f64, c: Vector2<f64>, v: Vector2<f64>| {
        let r = c - at;
        l + mass * (r[0] * v[1] - r[1] * v[0])
    };
    assert!((about(l0, c0, v0) - about(l1, c1, v1)).abs() < 1e-10 * l0.abs().max(1.0));
    let e0 = floating_kinetic_energy(&m, &mut d, &s);
    let e1 = floating_kinetic_energy(&m, &mut d, &after);
    assert!(e1 < e0, "{e1} vs {e0}");
}

/// The paper's scenario on the pinned model, `f` N, `duration` s.
fn pinned_run(f: f64, duration: f64) -> hzd_ndob::sim::SimResult<5> {
    let push = if f == 0.0 {
        String::new()
    } else {
        format!(
            "[[disturbance]]\nkind = \"force\"\nframe = \"hip\"\ndirection = [1.0, 0.0]\n\
             profile = {{ kind = \"trapezoid\", start = 2.0, full = 3.0, hold_end = 6.0, end = 7.0, magnitude = {f} }}\n"
        )
    };
    let text = format!(
        "name = \"pinned\"\nduration = {duration}\n[model]\nname = \"rabbit\"\n[gait]\nfile = \"rabbit\"\n\
         [controller]\neps_c = 0.1\n[observer]\nkind = \"none\"\n{push}[output]\nrate = 100.0\nplots = false\nanimation = \"none\"\n"
    );
    let sc = Scenario::parse(&text, "pinned.toml").unwrap();
    let m: &Model<5> = sc.model().get().unwrap();
    sc.run(m).unwrap().result
}

fn floating_run(ndob: bool, f: f64, duration: f64, ground: &Ground) -> FloatingRun<5> {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = hzd_ndob::gait::analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let s = if ndob {
        ControllerSettings::ndob(0.1, 0.1, hzd_ndob::observer::nu2_over_gait(&m, &g)).unwrap()
    } else {
        ControllerSettings::nominal(0.1).unwrap()
    };
    let mut c = HzdController::new(&m, &g, s).unwrap();
    let pushes = [paper_push(&m, f)];
    let e = Experiment {
        step_time: zd.step_time,
        duration,
        disturbances: if f == 0.0 { &[] } else { &pushes },
        output_rate: 1000.0,
    };
    walk(&m, &mut c, &q0, &qd0, ground, &e).unwrap()
}

/// On rigid ground with the friction the gait needs, the floating robot is the pinned model:
/// the feet stick, each touch-down is the impact map, the old foot lifts off. With the
/// controller on a 4 kHz clock (its torques held for 0.25 ms) every step lasts the pinned
/// run's to half a millisecond (measured: 0.01–0.27 ms longer, as the force sensor sees the
/// touch-down at the next tick: the controller switches late), the distance within 0.2 %, no
/// foot slides; the paper's push stops the nominal controller after the pinned
/// model's located stop and the NDOB (with the paper's jump map: the impact is instantaneous
/// here) walks.
#[test]
fn on_rigid_ground_rabbit_walks_the_pinned_models_walk_and_keeps_the_contrast() {
    let ground = rigid(0.7, 2.5e-4);
    let pinned = pinned_run(0.0, 10.0);
    let r = floating_run(false, 0.0, 10.0, &ground);
    assert!(!r.fell && !pinned.fell, "{:?}", r.why);
    assert_eq!(r.steps, pinned.impacts.len(), "{:?}", r.touchdowns);
    let mut last = 0.0;
    for (a, b) in r.touchdowns.iter().zip(&pinned.impacts) {
        let step = b.t - last;
        last = b.t;
        assert!(
            a.step_time >= step - 1e-9 && a.step_time - step < 5e-4,
            "{} s: a step of {} s against {step}",
            a.t,
            a.step_time
        );
    }
    let rel = r.distance / pinned.distance - 1.0;
    assert!(rel.abs() < 2e-3, "{} vs {}", r.distance, pinned.distance);
    assert_eq!(r.slip_time, 0.0);
    let stopped = pinned_run(-10.0, 15.0);
    let t_stop = stopped.fall_time.expect("the pinned nominal stops");
    let r = floating_run(false, -10.0, 15.0, &ground);
    assert!(r.fell && r.time > t_stop, "{:?} at {}", r.why, r.time);
    let r = floating_run(true, -10.0, 15.0, &ground);
    assert!(!r.fell, "{:?}", r.why);
}

/// At μ = 0.3, below the friction ratio the gait's impacts need, feet slide — after
/// touch-downs and in stance — and the robot walks on: slips that recover are walking. While a
/// loaded foot slides its force is on the cone's edge; no force ever leaves the cone.
#[test]
fn on_slippery_rigid_ground_the_feet_slip_and_the_robot_walks_on() {
    let m = rabbit();
    let mut d = Data::new(&m);
    let need = impact_map(&m, &mut d, &pre_impact(&m).q, &pre_impact(&m).qd)
        .unwrap()
        .friction_ratio;
    let mu = 0.3;
    assert!(need > mu, "the gait's impact needs μ = {need}");
    let r = floating_run(false, 0.0, 10.0, &rigid(mu, 1e-3));
    assert!(!r.fell, "{:?}", r.why);
    assert!(r.slip_time > 0.01, "{}", r.slip_time);
    let mut on_edge = 0;
    for x in &r.samples {
        for f in &x.feet {
            assert!(f[1] >= -1e-6, "{}: {f}", x.t);
            assert!(
                f[0].abs() <= mu * f[1] * (1.0 + 1e-9) + 1e-6,
                "{}: {f}",
                x.t
            );
            if f[1] > 1.0 && (f[0].abs() - mu * f[1]).abs() < 1e-9 * f[1] {
                on_edge += 1;
            }
        }
    }
    assert!(on_edge > 0);
    // The slips cost distance against the sticking ground's walk.
    let sticking = floating_run(false, 0.0, 10.0, &rigid(0.7, 1e-3));
    assert!(r.distance < sticking.distance);
}

#[test]
fn rigid_ground_settings_out_of_range_are_refused() {
    let mut g = rigid(0.0, 1e-3);
    assert!(g.check().unwrap_err().to_string().contains("contact.mu"));
    g = rigid(0.7, 1e-3);
    g.method = Method::SemiImplicitEuler;
    let e = g.check().unwrap_err().to_string();
    assert!(e.contains("plant.method") && e.contains("RK4"), "{e}");
}

/// A fall's time is located inside its step: the nominal controller on slippery ground under
/// the paper's push stops stepping, and the timeout is reported at exactly 3 step times after
/// the last touch-down, not at the next step's start.
#[test]
fn a_timeout_is_reported_at_its_exact_time() {
    let r = floating_run(false, -10.0, 15.0, &rigid(0.3, 1e-3));
    let last = r.touchdowns.last().unwrap().t;
    let m = rabbit();
    let step_time = hzd_ndob::gait::analyze(&m, &shipped_gait(&m), 0.0)
        .unwrap()
        .step_time;
    match r.fall {
        Some(hzd_ndob::sim::Fall::Timeout {
            lasted,
            factor,
            step_time: st,
            ..
        }) => {
            assert!((st - step_time).abs() < 1e-12 && factor == 3.0);
            assert!((lasted - factor * st).abs() < 1e-12);
            assert!(
                (r.time - (last + factor * st)).abs() < 1e-12,
                "{} vs {last}",
                r.time
            );
        }
        other => panic!("{other:?} {:?}", r.why),
    }
}
