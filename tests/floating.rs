//! The floating-base dynamics (`model::floating_forward_dynamics`, issue 29) against
//! independent facts: holding the first foot with the pinned model's own ground force gives the
//! pinned model's accelerations; in flight energy and the angular momentum about the centre of
//! mass are conserved and the centre of mass falls freely; a force at the other foot changes
//! the momenta by exactly its impulse and its moment.

mod common;
use common::*;
use hzd_ndob::model::*;
use nalgebra::Vector2;
use rand::Rng;

/// A state of RABBIT off its orbit, with every rate non-zero.
fn state(seed: u64) -> FloatingState<5> {
    let mut r = rng(seed);
    FloatingState {
        p: Vector2::new(0.3, 0.4),
        pd: Vector2::new(0.7, 1.1),
        q: VecN::<5>::new(0.2, 0.3, -0.4, -0.3, 0.4) + random_vec(&mut r, 0.1),
        qd: random_vec(&mut r, 1.5),
    }
}

/// The first foot's point (body 0's pivot).
fn first_foot() -> FloatingPoint {
    FloatingPoint {
        body: 0,
        r: Vector2::zeros(),
    }
}

#[test]
fn holding_the_first_foot_gives_the_pinned_dynamics() {
    let m = rabbit();
    let mut d = Data::new(&m);
    for seed in 0..5 {
        let mut s = state(seed);
        s.pd = Vector2::zeros();
        let mut r = rng(100 + seed);
        let u: Vec<f64> = (0..4)
            .map(|_| 20.0 * (rand::Rng::random::<f64>(&mut r) - 0.5))
            .collect();
        let tau = m.actuation(&u);
        let qdd_pin = *forward_dynamics(&m, &mut d, &s.q, &s.qd, &tau).unwrap();
        let grf = stance_force(&m, &mut d, &s.q, &s.qd, &qdd_pin);
        let f = FloatingForces {
            tau,
            points: &[(first_foot(), grf)],
        };
        let a = floating_forward_dynamics(&m, &mut d, &s, &f).unwrap();
        let scale = qdd_pin.amax().max(1.0);
        assert!(
            (a.qdd - qdd_pin).amax() < 1e-10 * scale,
            "seed {seed}: {} vs {}",
            a.qdd,
            qdd_pin
        );
        assert!(a.pdd.amax() < 1e-10 * scale, "seed {seed}: p̈ = {}", a.pdd);
    }
}

/// `(p, ṗ, q, q̇)` as one vector for the integrator, and back.
fn pack(s: &FloatingState<5>) -> nalgebra::SVector<f64, 14> {
    let mut x = nalgebra::SVector::<f64, 14>::zeros();
    x.fixed_rows_mut::<2>(0).copy_from(&s.p);
    x.fixed_rows_mut::<2>(2).copy_from(&s.pd);
    x.fixed_rows_mut::<5>(4).copy_from(&s.q);
    x.fixed_rows_mut::<5>(9).copy_from(&s.qd);
    x
}

fn unpack(x: &nalgebra::SVector<f64, 14>) -> FloatingState<5> {
    FloatingState {
        p: x.fixed_rows::<2>(0).into(),
        pd: x.fixed_rows::<2>(2).into(),
        q: x.fixed_rows::<5>(4).into(),
        qd: x.fixed_rows::<5>(9).into(),
    }
}

/// The generalised force on q and at most one world force at a point.
type Applied = (VecN<5>, Option<(FloatingPoint, Vector2<f64>)>);

/// Classical RK4 of the floating robot under forces that depend on the state.
fn integrate(
    m: &Model<5>,
    s0: FloatingState<5>,
    t_end: f64,
    dt: f64,
    forces: &dyn Fn(&Model<5>, &mut Data<5>, &FloatingState<5>) -> Applied,
) -> FloatingState<5> {
    let mut d = Data::new(m);
    let mut f = |x: &nalgebra::SVector<f64, 14>| {
        let s = unpack(x);
        forward_kinematics(m, &mut d, &s.q);
        let (tau, point) = forces(m, &mut d, &s);
        let points: Vec<_> = point.into_iter().collect();
        let fs = FloatingForces {
            tau,
            points: &points,
        };
        let a = floating_forward_dynamics(m, &mut d, &s, &fs).unwrap();
        let mut dx = nalgebra::SVector::<f64, 14>::zeros();
        dx.fixed_rows_mut::<2>(0).copy_from(&s.pd);
        dx.fixed_rows_mut::<2>(2).copy_from(&a.pdd);
        dx.fixed_rows_mut::<5>(4).copy_from(&s.qd);
        dx.fixed_rows_mut::<5>(9).copy_from(&a.qdd);
        dx
    };
    let mut x = pack(&s0);
    let steps = (t_end / dt).round() as usize;
    for _ in 0..steps {
        let k1 = f(&x);
        let k2 = f(&(x + k1 * (dt / 2.0)));
        let k3 = f(&(x + k2 * (dt / 2.0)));
        let k4 = f(&(x + k3 * dt));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    }
    unpack(&x)
}

fn no_force(_: &Model<5>, _: &mut Data<5>, _: &FloatingState<5>) -> Applied {
    (VecN::<5>::zeros(), None)
}

#[test]
fn in_flight_energy_and_angular_momentum_are_conserved_and_the_com_falls_freely() {
    let mut m = rabbit();
    // Angular momentum is the bodies' alone without the reflected rotor inertia (which the
    // energy includes: that check runs on the model as shipped too).
    m.rotor_inertia = [0.0; 5];
    for model in [m.clone(), rabbit()] {
        let mut d = Data::new(&model);
        let s0 = state(7);
        let e = |d: &mut Data<5>, s: &FloatingState<5>| {
            floating_kinetic_energy(&model, d, s) + floating_potential_energy(&model, d, s)
        };
        let (c0, h0) = floating_momentum(&model, &mut d, &s0);
        let e0 = e(&mut d, &s0);
        forward_kinematics(&model, &mut d, &s0.q);
        forward_velocity(&model, &mut d, &s0.qd);
        let v0 = s0.pd + com_velocity(&model, &d);
        let t = 0.4;
        let s1 = integrate(&model, s0, t, 1e-4, &no_force);
        let (c1, h1) = floating_momentum(&model, &mut d, &s1);
        let e1 = e(&mut d, &s1);
        assert!((e1 - e0).abs() < 1e-9 * e0.abs(), "energy {e0} → {e1}");
        let fall = c0 + v0 * t - Vector2::new(0.0, 0.5 * model.gravity * t * t);
        assert!((c1 - fall).amax() < 1e-10, "com {c1} vs {fall}");
        if model.rotor_inertia == [0.0; 5] {
            assert!((h1 - h0).abs() < 1e-9 * h0.abs().max(1.0), "H {h0} → {h1}");
        }
    }
}

#[test]
fn a_force_at_the_other_foot_changes_the_momenta_by_its_impulse_and_moment() {
    let mut m = rabbit();
    m.rotor_inertia = [0.0; 5];
    let force = Vector2::new(40.0, 300.0);
    let at_swing_foot = |m: &Model<5>, d: &mut Data<5>, _: &FloatingState<5>| {
        (
            VecN::<5>::zeros(),
            Some((FloatingPoint::at(m, d, m.swing_foot), force)),
        )
    };
    let mut d = Data::new(&m);
    let s0 = state(3);
    // Over a short interval: Δ(m v_c) = (F − m g) Δt, and ΔH = ∫ (r_F − c) × F dt by
    // Simpson's rule (the arm at the start, the middle and the end).
    let dt = 1e-3;
    let mid = integrate(&m, s0, dt / 2.0, 1e-5, &at_swing_foot);
    let s1 = integrate(&m, s0, dt, 1e-5, &at_swing_foot);
    let momentum = |d: &mut Data<5>, s: &FloatingState<5>| {
        forward_kinematics(&m, d, &s.q);
        forward_velocity(&m, d, &s.qd);
        m.total_mass * (s.pd + com_velocity(&m, d))
    };
    let (l0, l1) = (momentum(&mut d, &s0), momentum(&mut d, &s1));
    let want = (force - Vector2::new(0.0, m.total_mass * m.gravity)) * dt;
    assert!(((l1 - l0) - want).amax() < 1e-9, "{} vs {want}", l1 - l0);
    let (_, h0) = floating_momentum(&m, &mut d, &s0);
    let (_, h1) = floating_momentum(&m, &mut d, &s1);
    let mut moment = |s: &FloatingState<5>| {
        let (c, _) = floating_momentum(&m, &mut d, s);
        let arm = floating_point_position(s, &FloatingPoint::at(&m, &d, m.swing_foot)) - c;
        arm[0] * force[1] - arm[1] * force[0]
    };
    let want = dt / 6.0 * (moment(&s0) + 4.0 * moment(&mid) + moment(&s1));
    assert!(
        ((h1 - h0) - want).abs() < 1e-9 * want.abs(),
        "ΔH {} vs {want}",
        h1 - h0
    );
}

/// Stiff compliant ground (a linear spring of 8 MN/m with Hunt–Crossley damping, μ = 0.7),
/// RK4 at 0.1 ms, the controller every `period` s.
fn stiff_ground(period: f64) -> hzd_ndob::plant::Ground {
    hzd_ndob::plant::Ground {
        contact: hzd_ndob::plant::GroundContact::Compliant(
            hzd_ndob::plant::CompliantContact::stiff(),
        ),
        method: hzd_ndob::plant::Method::Rk4,
        dt: 1e-4,
        control_period: period,
    }
}

/// The floating plant on stiff compliant ground (issue 29: a first check of the plant, not yet
/// the MuJoCo comparison), with the controller every 0.1 ms step and on a 1 kHz clock:
/// unpushed, RABBIT walks under the nominal controller from the orbit's start near the rigid
/// orbit's speed; under the paper's push the nominal controller stops walking and
/// the NDOB (holding its estimate through the compliant impacts) walks on.
#[test]
fn rabbit_walks_on_stiff_compliant_ground_and_the_ndob_keeps_the_papers_contrast() {
    use hzd_ndob::plant::{walk, Experiment};
    use hzd_ndob::runtime::{ControllerSettings, HoldRule, HzdController, ImpactHandling};
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = hzd_ndob::gait::analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let nominal = || HzdController::new(&m, &g, ControllerSettings::nominal(0.1).unwrap()).unwrap();
    let ndob = || {
        let mut s =
            ControllerSettings::ndob(0.1, 0.1, hzd_ndob::observer::nu2_over_gait(&m, &g)).unwrap();
        if let Some(o) = s.observer.as_mut() {
            o.impact = ImpactHandling::Hold(HoldRule::default());
        }
        HzdController::new(&m, &g, s).unwrap()
    };
    let pushed = [paper_push(&m, -10.0)];
    let still: [hzd_ndob::disturbance::Disturbance<5>; 0] = [];
    // The speed's tolerance: 3 % controlled every step (measured −2.2 %), 5 % on the 1 kHz
    // clock, whose held torques slow the walk (measured −3.5 %).
    for (period, tol) in [(1e-4, 0.03), (1e-3, 0.05)] {
        let ground = stiff_ground(period);
        let run = |c: &mut HzdController<5>,
                   duration: f64,
                   disturbances: &[hzd_ndob::disturbance::Disturbance<5>]| {
            let e = Experiment {
                step_time: zd.step_time,
                duration,
                disturbances,
                output_rate: 0.0,
            };
            walk(&m, c, &q0, &qd0, &ground, &e).unwrap()
        };
        let r = run(&mut nominal(), 5.0, &still);
        let speed = r.distance / r.time;
        let rigid = zd.step_length / zd.step_time;
        eprintln!("{period} s: unpushed nominal: {r:?}, {speed:.4} m/s (rigid {rigid:.4})");
        assert!(!r.fell && r.steps >= 9, "{r:?}");
        assert!((speed / rigid - 1.0).abs() < tol, "{speed} vs {rigid}");
        let r = run(&mut nominal(), 15.0, &pushed);
        eprintln!("{period} s: pushed nominal: {r:?}");
        assert!(r.fell && r.time > 2.0, "{r:?}");
        let r = run(&mut ndob(), 15.0, &pushed);
        eprintln!("{period} s: pushed NDOB: {r:?}");
        assert!(!r.fell, "{r:?}");
    }
}

/// The full (N + 2)×(N + 2) floating-base mass matrix `[[m I, m J_c], [m J_cᵀ, M]]` of the
/// Lagrangian in `model::dynamics::floating`, built directly (not through the Schur complement).
fn full_mass_matrix(m: &Model<5>, data: &mut Data<5>, q: &VecN<5>) -> nalgebra::DMatrix<f64> {
    forward_kinematics(m, data, q);
    crba(m, data, q);
    let jc = com_jacobian(m, data);
    let mass = m.total_mass;
    let mut full = nalgebra::DMatrix::<f64>::zeros(7, 7);
    full[(0, 0)] = mass;
    full[(1, 1)] = mass;
    for k in 0..5 {
        for r in 0..2 {
            full[(r, 2 + k)] = mass * jc[(r, k)];
            full[(2 + k, r)] = mass * jc[(r, k)];
        }
        for l in 0..5 {
            full[(2 + k, 2 + l)] = data.m[(k, l)];
        }
    }
    full
}

/// The factored inverse inertia (`FloatingInertia`) against the inverse of the full floating
/// mass matrix, inverted by LU: the point-to-point inverse inertia `[I J_a] M_f⁻¹ [I J_b]ᵀ` and
/// the accelerations' response to a force, at random configurations.
#[test]
fn the_floating_inverse_inertia_is_the_inverse_of_the_full_mass_matrix() {
    let m = rabbit();
    let mut data = Data::new(&m);
    let mut rng = rng(29);
    for _ in 0..20 {
        let q = random_vec::<5>(&mut rng, 1.0);
        let full = full_mass_matrix(&m, &mut data, &q);
        let inv = full.clone().lu().try_inverse().unwrap();
        let s = FloatingState {
            p: Vector2::zeros(),
            pd: Vector2::zeros(),
            q,
            qd: VecN::<5>::zeros(),
        };
        let forces = FloatingForces {
            tau: VecN::<5>::zeros(),
            points: &[],
        };
        forward_kinematics(&m, &mut data, &q);
        let (_, inertia) = floating_forward_dynamics_factored(&m, &mut data, &s, &forces).unwrap();
        let foot = point_jacobian(&m, &data, 0, &data.origin[0]);
        let hip = frame_jacobian(&m, &data, m.hip);
        let widen = |j: &nalgebra::SMatrix<f64, 2, 5>| {
            let mut w = nalgebra::DMatrix::<f64>::zeros(2, 7);
            w[(0, 0)] = 1.0;
            w[(1, 1)] = 1.0;
            for r in 0..2 {
                for k in 0..5 {
                    w[(r, 2 + k)] = j[(r, k)];
                }
            }
            w
        };
        for (a, b) in [(&foot, &hip), (&hip, &hip), (&hip, &foot)] {
            let want = widen(a) * &inv * widen(b).transpose();
            let got = inertia.point_inverse_inertia(a, b);
            for r in 0..2 {
                for c in 0..2 {
                    assert!(
                        (got[(r, c)] - want[(r, c)]).abs() < 1e-10 * (1.0 + want.amax()),
                        "{got} vs {want}"
                    );
                }
            }
        }
        let f = Vector2::new(3.0, -7.0);
        let d = inertia.response(&hip, &f);
        let gen = widen(&hip).transpose() * nalgebra::DVector::from_column_slice(f.as_slice());
        let want = &inv * gen;
        for i in 0..7 {
            let got = if i < 2 { d.pdd[i] } else { d.qdd[i - 2] };
            assert!(
                (got - want[i]).abs() < 1e-10 * (1.0 + want.amax()),
                "{i}: {got} vs {}",
                want[i]
            );
        }
    }
}

/// MuJoCo's soft contact at one foot, from the LCP's definition: each active edge of the
/// pyramid meets its reference acceleration up to its regulariser, `J_e a = a_ref,e − R_e f_e`
/// (the accelerations `a` with the contact forces added through the full mass matrix, not the
/// solver's operator), inactive edges carry no force and accelerate away, and the force lies
/// in the friction cone.
#[test]
fn the_soft_contact_meets_its_reference_acceleration_on_every_active_edge() {
    use hzd_ndob::plant::{pyramid_edges, soft_forces, SoftContact, Touch};
    let m = rabbit();
    let mut data = Data::new(&m);
    let mut rng = rng(30);
    let c = SoftContact::mujoco_default(m.mu);
    let (k, b) = c.gains();
    let mut sliding = 0;
    for trial in 0..40 {
        let q = random_vec::<5>(&mut rng, 0.5);
        let qd = random_vec::<5>(&mut rng, 1.0);
        let pd = Vector2::new(
            0.3 * rng.random_range(-1.0..1.0f64),
            -0.3 * rng.random_range(0.0..1.0f64),
        );
        let dist = -1e-3 * (0.1 + rng.random_range(0.0..1.0f64));
        let s = FloatingState {
            p: Vector2::new(0.0, c.foot_radius + dist),
            pd,
            q,
            qd,
        };
        let tau = random_vec::<5>(&mut rng, 20.0);
        let forces = FloatingForces { tau, points: &[] };
        forward_kinematics(&m, &mut data, &q);
        let (a0, inertia) = floating_forward_dynamics_factored(&m, &mut data, &s, &forces).unwrap();
        let at = data.origin[0] + Vector2::new(0.0, -c.foot_radius - 0.5 * dist);
        let j = point_jacobian(&m, &data, 0, &at);
        let t = Touch {
            j,
            v: pd + j * qd,
            a0: a0.pdd + j * a0.qdd,
            dist,
            invweight: 0.078,
        };
        let sf = soft_forces(&c, &inertia, &[t]).unwrap();
        let f = sf.world[0];
        assert!(
            f[1] >= 0.0 && f[0].abs() <= c.mu * f[1] * (1.0 + 1e-12),
            "{trial}: {f}"
        );
        if sf.edges[1] == 0.0 || sf.edges[0] == 0.0 {
            sliding += 1;
        }
        // The accelerations with the force, through the full mass matrix.
        let full = full_mass_matrix(&m, &mut data, &q);
        let mut gen = nalgebra::DVector::<f64>::zeros(7);
        gen[0] = f[0];
        gen[1] = f[1];
        let jt = j.transpose() * f;
        for i in 0..5 {
            gen[2 + i] = jt[i];
        }
        let da = full.lu().solve(&gen).unwrap();
        let d = inertia.response(&j, &f);
        for i in 0..7 {
            let got = if i < 2 { d.pdd[i] } else { d.qdd[i - 2] };
            assert!((got - da[i]).abs() < 1e-9 * (1.0 + da.amax()));
        }
        let mut qdd = VecN::<5>::zeros();
        for i in 0..5 {
            qdd[i] = da[2 + i];
        }
        let acc = t.a0 + Vector2::new(da[0], da[1]) + j * qdd;
        let imp = c.impedance(dist);
        let reg = c.regulariser(dist, t.invweight);
        for (e, (w, share)) in pyramid_edges(c.mu).iter().enumerate() {
            let aref = -b * w.dot(&t.v) - k * imp * dist;
            let slack = w.dot(&acc) - aref;
            let fe = sf.edges[e];
            let scale = 1e-9 * (1.0 + aref.abs() + w.dot(&t.a0).abs());
            assert!(fe >= 0.0, "{trial}: edge {e} pulls: {fe}");
            if fe > 0.0 {
                let want = -reg * share * fe;
                assert!(
                    (slack - want).abs() < scale,
                    "{trial}: edge {e}: {slack} vs {want}"
                );
            } else {
                assert!(
                    slack >= -scale,
                    "{trial}: edge {e} without force penetrates: {slack}"
                );
            }
        }
    }
    eprintln!("{sliding} of 40 random contacts slide");
}

/// RABBIT on MuJoCo's soft contact (the paper's push, the NDOB holding its estimate through
/// the impacts), with MuJoCo's integrator and step and with RK4: on stiff contact
/// (`solref` 0.002 s) the paper's contrast holds, the nominal controller stops and the NDOB
/// walks; at MuJoCo's default (0.02 s) the NDOB stops too (issue 29's MuJoCo measurements).
#[test]
fn on_mujocos_soft_contact_the_contrast_holds_when_stiff_and_is_gone_at_the_default() {
    use hzd_ndob::plant::{walk, Experiment, Ground, GroundContact, Method, SoftContact};
    use hzd_ndob::runtime::{ControllerSettings, HoldRule, HzdController, ImpactHandling};
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = hzd_ndob::gait::analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let ndob = |on: bool| {
        let s = if on {
            let mut s =
                ControllerSettings::ndob(0.1, 0.1, hzd_ndob::observer::nu2_over_gait(&m, &g))
                    .unwrap();
            if let Some(o) = s.observer.as_mut() {
                o.impact = ImpactHandling::Hold(HoldRule::default());
            }
            s
        } else {
            ControllerSettings::nominal(0.1).unwrap()
        };
        HzdController::new(&m, &g, s).unwrap()
    };
    for method in [Method::SemiImplicitEuler, Method::Rk4] {
        let run = |tc: f64, on: bool, f: f64| {
            let mut c = SoftContact::mujoco_default(m.mu);
            c.timeconst = tc;
            let ground = Ground {
                contact: GroundContact::Soft(c),
                dt: 5e-4,
                control_period: 5e-4,
                method,
            };
            let pushes = [paper_push(&m, f)];
            let e = Experiment {
                step_time: zd.step_time,
                duration: 15.0,
                disturbances: if f == 0.0 { &[] } else { &pushes },
                output_rate: 0.0,
            };
            walk(&m, &mut ndob(on), &q0, &qd0, &ground, &e).unwrap()
        };
        let still = run(0.002, false, 0.0);
        let rigid = zd.step_length / zd.step_time;
        let speed = still.distance / still.time;
        eprintln!(
            "{method:?}: unpushed nominal at 0.002 s: {still:?}, {speed:.4} m/s (rigid {rigid:.4})"
        );
        assert!(
            !still.fell && (speed / rigid - 1.0).abs() < 0.03,
            "{still:?}"
        );
        let r = run(0.002, false, -10.0);
        assert!(
            r.fell && r.time > 3.0,
            "{method:?}: nominal at 0.002 s: {r:?}"
        );
        let r = run(0.002, true, -10.0);
        assert!(!r.fell, "{method:?}: NDOB at 0.002 s: {r:?}");
        let r = run(0.02, true, -10.0);
        assert!(r.fell && r.time > 3.0, "{method:?}: NDOB at 0.02 s: {r:?}");
    }
}

/// A floating run's records against independent computations: the time series at its rate,
/// the disturbance d each sample reports equal to the pinned model's `Jᵀ F` at the stance
/// foot (the pinned kinematics of the relabelled state, not the floating plant's Jacobians), the
/// touch-downs a walk's (steps of half to 1.5× the gait's length, half to 3× its time: the push slows
/// them), and the statistics finite.
#[test]
fn a_floating_run_records_what_the_pinned_model_would_receive() {
    use hzd_ndob::plant::{walk, Experiment, Ground, GroundContact, Method, SoftContact};
    use hzd_ndob::runtime::{
        ControllerSettings, HoldRule, HzdController, ImpactHandling, Leg, LegSwap,
    };
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = hzd_ndob::gait::analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let mut s =
        ControllerSettings::ndob(0.1, 0.1, hzd_ndob::observer::nu2_over_gait(&m, &g)).unwrap();
    if let Some(o) = s.observer.as_mut() {
        o.impact = ImpactHandling::Hold(HoldRule::default());
    }
    let mut c = HzdController::new(&m, &g, s).unwrap();
    let mut soft = SoftContact::mujoco_default(m.mu);
    soft.timeconst = 0.002;
    let ground = Ground {
        contact: GroundContact::Soft(soft),
        dt: 5e-4,
        control_period: 1e-3,
        method: Method::Rk4,
    };
    let pushes = [paper_push(&m, -10.0)];
    let e = Experiment {
        step_time: zd.step_time,
        duration: 8.0,
        disturbances: &pushes,
        output_rate: 100.0,
    };
    let r = walk(&m, &mut c, &q0, &qd0, &ground, &e).unwrap();
    eprintln!(
        "fell {:?}, steps {}, RMS ‖y‖ {:.3e}, RMS ‖e_d‖ {:.3}, peak ‖u‖ {:.1}, window {:?}",
        r.why, r.steps, r.rms_output_norm, r.rms_ed_during_push, r.peak_torque_norm, r.push_window
    );
    assert!(!r.fell, "{r:?}");
    assert_eq!(r.samples.len(), 800);
    assert_eq!(r.push_window, Some((2.0, 7.0)));
    let legs = LegSwap::new(&m).unwrap();
    let mut data = Data::new(&m);
    let mut second = 0;
    for x in &r.samples {
        let f = pushes[0].force(x.t);
        assert_eq!(x.force, f);
        let (qs, _) = legs.to_stance(x.stance, &x.q, &x.qd);
        forward_kinematics(&m, &mut data, &qs);
        let want = frame_jacobian(&m, &data, m.hip).transpose() * f;
        assert!(
            (x.d - want).norm() < 1e-9 * (1.0 + want.norm()),
            "{}: {} vs {want}",
            x.t,
            x.d
        );
        second += usize::from(x.stance == Leg::Second);
    }
    assert!(
        second > 200,
        "{second} samples with the second leg in stance"
    );
    assert_eq!(r.touchdowns.len(), r.steps);
    for td in &r.touchdowns[1..] {
        assert!(
            td.step_length > 0.5 * zd.step_length && td.step_length < 1.5 * zd.step_length,
            "{td:?}"
        );
        assert!(
            td.step_time > 0.5 * zd.step_time && td.step_time < 3.0 * zd.step_time,
            "{td:?}"
        );
    }
    assert!(
        r.rms_output_norm.is_finite()
            && r.rms_ed_during_push.is_finite()
            && r.peak_torque_norm > 0.0
    );
}

/// The torso rule: a start with the torso tilted 1.2 rad back (the swing leg turned with it
/// to stay clear of the ground) ends at once with the torso's tilt, as the pinned simulator's
/// rule says.
#[test]
fn a_floating_run_falls_when_the_torso_tilts_past_its_limit() {
    use hzd_ndob::plant::{walk, Experiment, Ground, GroundContact, Method, SoftContact};
    use hzd_ndob::runtime::{ControllerSettings, HzdController};
    use hzd_ndob::sim::Fall;
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = hzd_ndob::gait::analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let torso = m.torso.unwrap();
    let mut data = Data::new(&m);
    let tilt_of = |q: &VecN<5>, data: &mut Data<5>| {
        forward_kinematics(&m, data, q);
        frame_angle(&m, data, torso)
    };
    let base = tilt_of(&q0, &mut data);
    // Turn the stance hip by 1.2 rad more than the torso's current tilt, and the swing hip
    // back by as much, whichever sign keeps the swing foot above the ground.
    let mut start = None;
    for s2 in [1.0, -1.0] {
        for s3 in [1.0, -1.0] {
            let mut q = q0;
            q[2] += s2 * (1.2 + base.abs());
            q[3] += s3 * (1.2 + base.abs());
            let tilt = tilt_of(&q, &mut data);
            let foot = frame_position(&m, &data, m.swing_foot)[1] - data.origin[0][1];
            if tilt.abs() > 1.1 && foot > 0.01 {
                start = Some(q);
            }
        }
    }
    let q = start.expect("a tilted start with the swing foot up");
    let ground = Ground {
        contact: GroundContact::Soft(SoftContact::mujoco_default(m.mu)),
        dt: 5e-4,
        control_period: 5e-4,
        method: Method::Rk4,
    };
    let mut c = HzdController::new(&m, &g, ControllerSettings::nominal(0.1).unwrap()).unwrap();
    let e = Experiment {
        step_time: zd.step_time,
        duration: 1.0,
        disturbances: &[],
        output_rate: 0.0,
    };
    let r = walk(&m, &mut c, &q, &qd0, &ground, &e).unwrap();
    match r.fall {
        Some(Fall::TorsoTilt { tilt, limit }) => {
            assert!(tilt.abs() > 1.1 && limit == 1.0 && r.time == 0.0, "{r:?}")
        }
        other => panic!("{other:?}"),
    }
    assert!(r.why.unwrap().starts_with("torso tilted"));
}
