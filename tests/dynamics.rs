//! The multibody algorithms against independent facts: Pinocchio, finite differences,
//! the Lagrangian, energy conservation and the work–energy theorem.

mod common;
use approx::assert_relative_eq;
use common::*;
use hzd_ndob::model::*;
use nalgebra::{SMatrix, Vector2};

fn check_pinocchio<const N: usize>(model: &Model<N>, file: &str) {
    let text = std::fs::read_to_string(format!("{}/tests/data/{file}", env!("CARGO_MANIFEST_DIR")))
        .unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let joints: Vec<String> = serde_json::from_value(doc["joints"].clone()).unwrap();
    assert_eq!(
        joints, model.joint_names,
        "joint order agrees with Pinocchio"
    );
    let vec = |v: &serde_json::Value| VecN::<N>::from_fn(|i, _| v[i].as_f64().unwrap());
    let mut data = Data::new(model);
    let states = doc["states"].as_array().unwrap();
    assert!(states.len() >= 30);
    for s in states {
        let (q, qd) = (vec(&s["q"]), vec(&s["qd"]));
        let m = *crba(model, &mut data, &q);
        let m_ref = MatN::<N>::from_fn(|i, j| s["M"][i][j].as_f64().unwrap());
        assert_relative_eq!(m, m_ref, epsilon = 1e-12, max_relative = 1e-12);
        let h = *nonlinear_effects(model, &mut data, &q, &qd);
        assert_relative_eq!(h, vec(&s["h"]), epsilon = 1e-11, max_relative = 1e-12);
        let g = *gravity(model, &mut data, &q);
        assert_relative_eq!(g, vec(&s["G"]), epsilon = 1e-11, max_relative = 1e-12);
        forward_kinematics(model, &mut data, &q);
        let p = frame_position(model, &data, model.swing_foot);
        assert_relative_eq!(p[0], s["swing_foot"][0].as_f64().unwrap(), epsilon = 1e-13);
        assert_relative_eq!(p[1], s["swing_foot"][1].as_f64().unwrap(), epsilon = 1e-13);
        let j = frame_jacobian(model, &data, model.swing_foot);
        let j_ref = SMatrix::<f64, 2, N>::from_fn(|r, c| s["J"][r][c].as_f64().unwrap());
        assert_relative_eq!(j, j_ref, epsilon = 1e-13);
        let c = center_of_mass(model, &data);
        assert_relative_eq!(c[0], s["com"][0].as_f64().unwrap(), epsilon = 1e-13);
        assert_relative_eq!(c[1], s["com"][1].as_f64().unwrap(), epsilon = 1e-13);
        let ke = kinetic_energy(model, &mut data, &q, &qd);
        assert_relative_eq!(
            ke,
            s["kinetic_energy"].as_f64().unwrap(),
            max_relative = 1e-12
        );
        let pe = potential_energy(model, &mut data, &q);
        assert_relative_eq!(pe, s["potential_energy"].as_f64().unwrap(), epsilon = 1e-11);
    }
}

#[test]
fn rabbit_agrees_with_pinocchio() {
    check_pinocchio(&rabbit(), "rabbit_pinocchio.json");
}

#[test]
fn three_link_agrees_with_pinocchio() {
    check_pinocchio(&three_link(), "three_link_pinocchio.json");
}

fn check_spd<const N: usize>(model: &Model<N>, seed: u64) {
    let mut r = rng(seed);
    let mut data = Data::new(model);
    for _ in 0..200 {
        let q = random_vec::<N>(&mut r, std::f64::consts::PI);
        let m = *crba(model, &mut data, &q);
        assert_eq!(m, m.transpose(), "M is exactly symmetric");
        // nalgebra's Cholesky (not the project's) succeeds exactly for positive definite M.
        let l = m.cholesky().expect("M positive definite").l();
        assert!(l.diagonal().min() > 1e-3, "M is far from singular");
        // The kinetic energy from body twists equals ½ q̇ᵀ M q̇ (an independent path).
        let qd = random_vec::<N>(&mut r, 2.0);
        let ke = kinetic_energy(model, &mut data, &q, &qd);
        assert_relative_eq!(ke, 0.5 * qd.dot(&(m * qd)), max_relative = 1e-12);
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    check_spd(&rabbit(), 1);
    check_spd(&three_link(), 2);
}

fn check_gravity_gradient<const N: usize>(model: &Model<N>, seed: u64) {
    let mut r = rng(seed);
    let mut data = Data::new(model);
    let eps = 1e-6;
    for _ in 0..50 {
        let q = random_vec::<N>(&mut r, 2.0);
        let g = *gravity(model, &mut data, &q);
        for k in 0..N {
            let mut qp = q;
            qp[k] += eps;
            let mut qm = q;
            qm[k] -= eps;
            let fd = (potential_energy(model, &mut data, &qp)
                - potential_energy(model, &mut data, &qm))
                / (2.0 * eps);
            assert_relative_eq!(g[k], fd, epsilon = 1e-7);
        }
    }
}

#[test]
fn gravity_is_gradient_of_potential_energy() {
    check_gravity_gradient(&rabbit(), 3);
    check_gravity_gradient(&three_link(), 4);
}

/// `h − G = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q` (Lagrange's equations), with M differentiated numerically,
/// and `Ṁ − 2C` skew-symmetric with C from the Christoffel symbols of the numerical ∂M/∂q.
fn check_lagrangian<const N: usize>(model: &Model<N>, seed: u64) {
    let mut r = rng(seed);
    let mut data = Data::new(model);
    let eps = 1e-6;
    for _ in 0..30 {
        let q = random_vec::<N>(&mut r, 2.0);
        let qd = random_vec::<N>(&mut r, 2.0);
        let h = *nonlinear_effects(model, &mut data, &q, &qd);
        let g = *gravity(model, &mut data, &q);
        let dm: Vec<MatN<N>> = (0..N)
            .map(|k| {
                let mut qp = q;
                qp[k] += eps;
                let mut qm = q;
                qm[k] -= eps;
                (*crba(model, &mut data, &qp) - *crba(model, &mut data, &qm)) / (2.0 * eps)
            })
            .collect();
        let mdot: MatN<N> = (0..N).map(|k| dm[k] * qd[k]).sum();
        let grad = VecN::<N>::from_fn(|k, _| 0.5 * qd.dot(&(dm[k] * qd)));
        let lag = mdot * qd - grad;
        assert_relative_eq!(h - g, lag, epsilon = 1e-6 * (1.0 + lag.amax()));
        // Christoffel symbols: C_kj = ½ Σ_i (∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k) q̇_i.
        let c = MatN::<N>::from_fn(|k, j| {
            (0..N)
                .map(|i| 0.5 * (dm[i][(k, j)] + dm[j][(k, i)] - dm[k][(i, j)]) * qd[i])
                .sum()
        });
        assert_relative_eq!(c * qd, h - g, epsilon = 1e-6 * (1.0 + lag.amax()));
        let s = mdot - 2.0 * c;
        assert_relative_eq!(s, -s.transpose(), epsilon = 1e-6 * (1.0 + s.amax()));
    }
}

#[test]
fn nonlinear_effects_follow_from_the_lagrangian() {
    check_lagrangian(&rabbit(), 5);
    check_lagrangian(&three_link(), 6);
}

fn check_jacobians<const N: usize>(model: &Model<N>, seed: u64) {
    let mut r = rng(seed);
    let mut data = Data::new(model);
    let eps = 1e-6;
    let pos = |data: &mut Data<N>, q: &VecN<N>, f: Option<usize>| {
        forward_kinematics(model, data, q);
        match f {
            Some(f) => frame_position(model, data, f),
            None => center_of_mass(model, data),
        }
    };
    for _ in 0..30 {
        let q = random_vec::<N>(&mut r, 2.0);
        let qd = random_vec::<N>(&mut r, 2.0);
        let frames: Vec<Option<usize>> = (0..model.frames.len()).map(Some).chain([None]).collect();
        for f in frames {
            forward_kinematics(model, &mut data, &q);
            forward_velocity(model, &mut data, &qd);
            let (j, jdqd, v) = match f {
                Some(f) => (
                    frame_jacobian(model, &data, f),
                    frame_jdot_qd(model, &data, f, &qd),
                    frame_velocity(model, &data, f),
                ),
                None => (
                    com_jacobian(model, &data),
                    com_jdot_qd(model, &data, &qd),
                    com_velocity(model, &data),
                ),
            };
            assert_relative_eq!(j * qd, v, epsilon = 1e-12);
            for k in 0..N {
                let mut qp = q;
                qp[k] += eps;
                let mut qm = q;
                qm[k] -= eps;
                let fd = (pos(&mut data, &qp, f) - pos(&mut data, &qm, f)) / (2.0 * eps);
                assert_relative_eq!(j.column(k).into_owned(), fd, epsilon = 1e-8);
            }
            // J̇ q̇ = d/dt (J q̇) along q(t) = q + t q̇ with q̈ = 0.
            let jac = |data: &mut Data<N>, q: &VecN<N>| -> SMatrix<f64, 2, N> {
                forward_kinematics(model, data, q);
                match f {
                    Some(f) => frame_jacobian(model, data, f),
                    None => com_jacobian(model, data),
                }
            };
            let fd: Vector2<f64> =
                (jac(&mut data, &(q + eps * qd)) - jac(&mut data, &(q - eps * qd))) * qd
                    / (2.0 * eps);
            assert_relative_eq!(jdqd, fd, epsilon = 1e-7 * (1.0 + fd.amax()));
        }
    }
}

#[test]
fn jacobians_and_jdot_qd_match_finite_differences() {
    check_jacobians(&rabbit(), 7);
    check_jacobians(&three_link(), 8);
}

fn check_energy_conservation<const N: usize>(model: &Model<N>, q0: VecN<N>, qd0: VecN<N>) {
    let mut data = Data::new(model);
    let (mut q, mut qd) = (q0, qd0);
    let e0 = energy(model, &mut data, &q, &qd);
    let ke0 = kinetic_energy(model, &mut data, &q, &qd);
    rk4(
        model,
        &mut data,
        &mut q,
        &mut qd,
        &VecN::<N>::zeros(),
        2.5e-5,
        40_000,
    );
    let e1 = energy(model, &mut data, &q, &qd);
    let scale = ke0.max(e0.abs());
    assert!(
        (e1 - e0).abs() <= 1e-9 * scale,
        "energy drift {} of {}",
        (e1 - e0).abs(),
        scale
    );
    // It moved: the test is not vacuous.
    assert!((q - q0).amax() > 0.1);
}

#[test]
fn unforced_swing_dynamics_conserve_energy() {
    let m = rabbit();
    // A walking-like posture, moving.
    check_energy_conservation(
        &m,
        VecN::<5>::from_column_slice(&[0.2, 0.3, -0.4, -0.3, 0.4]),
        VecN::<5>::from_column_slice(&[-0.8, 0.5, 0.4, 1.0, -1.5]),
    );
    let t = three_link();
    check_energy_conservation(
        &t,
        VecN::<3>::from_column_slice(&[0.2, -0.1, -0.3]),
        VecN::<3>::from_column_slice(&[-0.8, 0.5, 1.0]),
    );
}

#[test]
fn work_of_constant_torques_equals_energy_change() {
    let m = rabbit();
    let mut data = Data::new(&m);
    let u = [3.0, -2.0, 1.5, -1.0];
    let tau = m.actuation(&u);
    let q0 = VecN::<5>::from_column_slice(&[0.2, 0.3, -0.4, -0.3, 0.4]);
    let qd0 = VecN::<5>::from_column_slice(&[-0.8, 0.5, 0.4, 1.0, -1.5]);
    let (mut q, mut qd) = (q0, qd0);
    let e0 = energy(&m, &mut data, &q, &qd);
    rk4(&m, &mut data, &mut q, &mut qd, &tau, 2.5e-5, 40_000);
    let e1 = energy(&m, &mut data, &q, &qd);
    // Constant torques: work = u · (q_a(T) − q_a(0)).
    let work = tau.dot(&(q - q0));
    assert!(work.abs() > 0.1, "the torques did work");
    assert!(
        (e1 - e0 - work).abs() < 1e-9 * e0.abs().max(1.0),
        "ΔE {} vs work {}",
        e1 - e0,
        work
    );
}

#[test]
fn forward_dynamics_inverts_rnea() {
    let m = rabbit();
    let mut data = Data::new(&m);
    let mut r = rng(9);
    for _ in 0..50 {
        let q = random_vec::<5>(&mut r, 2.0);
        let qd = random_vec::<5>(&mut r, 2.0);
        let tau = random_vec::<5>(&mut r, 50.0);
        let qdd = *forward_dynamics(&m, &mut data, &q, &qd, &tau).unwrap();
        let back = *rnea(&m, &mut data, &q, &qd, &qdd);
        assert_relative_eq!(back, tau, epsilon = 1e-9);
    }
}

#[test]
fn stance_force_is_total_momentum_rate_plus_weight() {
    let m = rabbit();
    let mut data = Data::new(&m);
    let mut r = rng(10);
    for _ in 0..30 {
        let q = random_vec::<5>(&mut r, 1.0);
        let qd = random_vec::<5>(&mut r, 2.0);
        let qdd = random_vec::<5>(&mut r, 5.0);
        let f = stance_force(&m, &mut data, &q, &qd, &qdd);
        forward_kinematics(&m, &mut data, &q);
        forward_velocity(&m, &mut data, &qd);
        let a_com = com_jacobian(&m, &data) * qdd + com_jdot_qd(&m, &data, &qd);
        let expect = m.total_mass * (a_com + Vector2::new(0.0, m.gravity));
        assert_relative_eq!(f, expect, epsilon = 1e-9);
    }
}

#[test]
fn rabbit_facts() {
    let m = rabbit();
    assert_relative_eq!(m.total_mass, 32.0, epsilon = 1e-12);
    let mut data = Data::new(&m);
    let q = VecN::<5>::zeros();
    forward_kinematics(&m, &mut data, &q);
    let hip = frame_position(&m, &data, m.hip);
    assert_relative_eq!(hip, Vector2::new(0.0, 0.8), epsilon = 1e-15);
    let top = frame_position(&m, &data, m.frame_id("torso_top").unwrap());
    assert_relative_eq!(top, Vector2::new(0.0, 1.425), epsilon = 1e-15);
    // Straight stance leg, any lean: the hip stays 0.8 m from the foot.
    let q = VecN::<5>::from_column_slice(&[0.3, 0.0, 0.5, -0.2, 0.1]);
    forward_kinematics(&m, &mut data, &q);
    assert_relative_eq!(
        frame_position(&m, &data, m.hip).norm(),
        0.8,
        epsilon = 1e-15
    );
    assert_eq!(m.torque_limit, vec![150.0; 4]);
    assert_eq!(m.mu, 0.7);
    let t = three_link();
    assert_relative_eq!(t.total_mass, 35.0, epsilon = 1e-12); // 5 + 5 + 15 + 10
}

#[test]
fn builtin_and_file_models_are_identical() {
    let dir = env!("CARGO_MANIFEST_DIR");
    for (name, file) in [
        ("rabbit", "rabbit.urdf"),
        ("rabbit", "rabbit.toml"),
        ("three-link", "three_link.urdf"),
    ] {
        let a = AnyModel::load(name).unwrap();
        let b = AnyModel::load(&format!("{dir}/models/{file}")).unwrap();
        match (a, b) {
            (AnyModel::N5(a), AnyModel::N5(b)) => assert_eq!(a, b),
            (AnyModel::N3(a), AnyModel::N3(b)) => assert_eq!(a, b),
            _ => panic!("sizes differ"),
        }
    }
}

#[test]
fn rotor_inertia_adds_to_actuated_diagonal() {
    let mut spec = hzd_ndob::model::builtin::spec("rabbit").unwrap().unwrap();
    let plain: Model<5> = Model::from_spec(&spec).unwrap();
    spec.rotor_inertia = vec![0.83; 4];
    let geared: Model<5> = Model::from_spec(&spec).unwrap();
    let q = VecN::<5>::from_column_slice(&[0.2, 0.3, -0.4, -0.3, 0.4]);
    let qd = VecN::<5>::from_column_slice(&[-0.8, 0.5, 0.4, 1.0, -1.5]);
    let (mut d1, mut d2) = (Data::new(&plain), Data::new(&geared));
    let diff = crba(&geared, &mut d2, &q) - crba(&plain, &mut d1, &q);
    let expect = MatN::<5>::from_diagonal(&VecN::<5>::from_column_slice(&[
        0.0, 0.83, 0.83, 0.83, 0.83,
    ]));
    assert_relative_eq!(diff, expect, epsilon = 1e-14);
    let ke = kinetic_energy(&geared, &mut d2, &q, &qd);
    let m = *crba(&geared, &mut d2, &q);
    assert_relative_eq!(ke, 0.5 * qd.dot(&(m * qd)), max_relative = 1e-12);
}

#[test]
fn spd_inverse_and_solve_of_the_mass_matrix() {
    let m = rabbit();
    let mut data = Data::new(&m);
    for k in 0..10 {
        let q = VecN::<5>::from_fn(|i, _| 0.4 * (1.3 * k as f64 + 0.7 * i as f64).sin());
        let mm = *crba(&m, &mut data, &q);
        let inv = spd_inverse(&mm).unwrap();
        assert_eq!(inv, inv.transpose(), "symmetric by construction");
        let err = (inv * mm - MatN::<5>::identity()).amax();
        assert!(err < 1e-12, "{err:e}");
        let b = VecN::<5>::from_fn(|i, _| i as f64 - 1.7);
        let x = spd_solve(&mm, &b).unwrap();
        assert!((mm * x - b).amax() < 1e-12);
        assert!((inv * b - x).amax() < 1e-12);
    }
    let mut bad = MatN::<5>::identity();
    bad[(3, 3)] = -1.0;
    assert!(spd_inverse(&bad).is_err() && spd_solve(&bad, &VecN::<5>::zeros()).is_err());
}

fn check_positions<const N: usize>(model: &Model<N>, seed: u64) {
    let mut r = rng(seed);
    let (mut full, mut light) = (Data::new(model), Data::new(model));
    for _ in 0..100 {
        let q = random_vec::<N>(&mut r, std::f64::consts::PI);
        forward_kinematics(model, &mut full, &q);
        forward_positions(model, &mut light, &q);
        for f in 0..model.frames.len() {
            assert_eq!(
                frame_position(model, &full, f),
                frame_position(model, &light, f)
            );
            assert_eq!(frame_angle(model, &full, f), frame_angle(model, &light, f));
        }
        assert_eq!(
            swing_foot(model, &mut light, &q),
            frame_position(model, &full, model.swing_foot)
        );
    }
}

/// The positions-only pass (the event's hot path) gives exactly the full pass's frames.
#[test]
fn positions_only_kinematics_match_the_full_pass() {
    check_positions(&rabbit(), 5);
    check_positions(&three_link(), 6);
}

/// A finite state whose dynamics overflow (q̇ = 1e200, h ∝ q̇²) is an error, not a NaN q̈.
#[test]
fn forward_dynamics_refuses_an_overflowing_state() {
    let m = rabbit();
    let mut d = Data::new(&m);
    let q = VecN::<5>::new(0.3, -0.2, 0.1, 0.5, -0.1);
    let tau = VecN::<5>::zeros();
    assert!(forward_dynamics(&m, &mut d, &q, &VecN::<5>::from_element(1.0), &tau).is_ok());
    let e = forward_dynamics(&m, &mut d, &q, &VecN::<5>::from_element(1e200), &tau).unwrap_err();
    assert!(matches!(e, DynamicsError::NotFinite), "{e}");
    assert!(e.to_string().contains("overflow"), "{e}");
}
