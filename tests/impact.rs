//! The rigid impact map and the leg swap, against conservation laws and an independent
//! solution of the full extended-coordinate system (eq. 6).

mod common;
use approx::assert_relative_eq;
use common::*;
use hzd_ndob::model::*;
use nalgebra::{DMatrix, DVector, Vector2};
use rand::Rng;

/// A RABBIT double-support posture: legs straight, spread by ±φ, torso upright,
/// swing foot on the ground ahead of the stance foot.
fn rabbit_pre_impact(phi: f64) -> VecN<5> {
    VecN::<5>::from_column_slice(&[phi, 0.0, -phi, -phi, 0.0])
}

/// Pre-impact states on the switching surface with the swing foot moving down, from
/// random velocities.
fn pre_impact_states(model: &Model<5>, seed: u64, n: usize) -> Vec<(VecN<5>, VecN<5>)> {
    let mut r = rng(seed);
    let mut data = Data::new(model);
    let mut out = Vec::new();
    while out.len() < n {
        let q = rabbit_pre_impact(r.random_range(0.1..0.35));
        let qd = random_vec::<5>(&mut r, 2.0);
        forward_kinematics(model, &mut data, &q);
        forward_velocity(model, &mut data, &qd);
        if frame_velocity(model, &data, model.swing_foot)[1] < 0.0 {
            out.push((q, qd));
        }
    }
    out
}

/// Extended inertia `De` built body by body from CoM and angular Jacobians with the stance
/// foot free to translate: independent of CRBA.
fn extended_inertia(model: &Model<5>, q: &VecN<5>) -> DMatrix<f64> {
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q);
    let n = 5;
    let mut de = DMatrix::<f64>::zeros(n + 2, n + 2);
    for b in 0..n {
        let jc = point_jacobian(model, &data, b, &data.com[b]);
        let mut jv = DMatrix::<f64>::zeros(2, n + 2);
        let mut jw = DMatrix::<f64>::zeros(1, n + 2);
        for k in 0..n {
            jv[(0, k)] = jc[(0, k)];
            jv[(1, k)] = jc[(1, k)];
            if model.ancestor[b][k] {
                jw[(0, k)] = model.sign[k];
            }
        }
        jv[(0, n)] = 1.0;
        jv[(1, n + 1)] = 1.0;
        de += model.mass[b] * jv.transpose() * &jv + model.inertia[b] * jw.transpose() * &jw;
    }
    de
}

#[test]
fn impact_matches_the_full_extended_system() {
    let m = rabbit();
    let mut data = Data::new(&m);
    for (q, qd) in pre_impact_states(&m, 1, 20) {
        let res = impact_map(&m, &mut data, &q, &qd).unwrap();
        let de = extended_inertia(&m, &q);
        forward_kinematics(&m, &mut data, &q);
        let j = frame_jacobian(&m, &data, m.swing_foot);
        let mut e2 = DMatrix::<f64>::zeros(2, 7);
        for k in 0..5 {
            e2[(0, k)] = j[(0, k)];
            e2[(1, k)] = j[(1, k)];
        }
        e2[(0, 5)] = 1.0;
        e2[(1, 6)] = 1.0;
        let mut a = DMatrix::<f64>::zeros(9, 9);
        a.view_mut((0, 0), (7, 7)).copy_from(&de);
        a.view_mut((0, 7), (7, 2)).copy_from(&(-e2.transpose()));
        a.view_mut((7, 0), (2, 7)).copy_from(&e2);
        let mut qde = DVector::<f64>::zeros(7);
        qde.rows_mut(0, 5).copy_from(&qd);
        let mut rhs = DVector::<f64>::zeros(9);
        rhs.rows_mut(0, 7).copy_from(&(&de * &qde));
        let sol = a.lu().solve(&rhs).unwrap();
        for k in 0..5 {
            assert_relative_eq!(res.qd_post[k], sol[k], epsilon = 1e-10);
        }
        assert_relative_eq!(res.old_stance_foot_velocity[0], sol[5], epsilon = 1e-10);
        assert_relative_eq!(res.old_stance_foot_velocity[1], sol[6], epsilon = 1e-10);
        assert_relative_eq!(res.impulse[0], sol[7], epsilon = 1e-9);
        assert_relative_eq!(res.impulse[1], sol[8], epsilon = 1e-9);
    }
}

/// Angular momentum of the robot about a world point, with the stance foot moving at `vp`.
fn angular_momentum(
    model: &Model<5>,
    q: &VecN<5>,
    qd: &VecN<5>,
    vp: Vector2<f64>,
    about: Vector2<f64>,
) -> f64 {
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q);
    let mut l = 0.0;
    for b in 0..5 {
        let jc = point_jacobian(model, &data, b, &data.com[b]);
        let v = jc * qd + vp;
        let w: f64 = (0..5)
            .filter(|&k| model.ancestor[b][k])
            .map(|k| model.sign[k] * qd[k])
            .sum();
        let r = data.com[b] - about;
        l += model.inertia[b] * w + model.mass[b] * (r[0] * v[1] - r[1] * v[0]);
    }
    l
}

#[test]
fn impact_conserves_angular_momentum_about_the_impact_point_and_loses_energy() {
    let m = rabbit();
    let mut data = Data::new(&m);
    let mut lost = 0;
    for (q, qd) in pre_impact_states(&m, 2, 30) {
        let res = impact_map(&m, &mut data, &q, &qd).unwrap();
        forward_kinematics(&m, &mut data, &q);
        let foot = frame_position(&m, &data, m.swing_foot);
        let l0 = angular_momentum(&m, &q, &qd, Vector2::zeros(), foot);
        let l1 = angular_momentum(&m, &q, &res.qd_post, res.old_stance_foot_velocity, foot);
        assert_relative_eq!(l0, l1, epsilon = 1e-10 * (1.0 + l0.abs()));
        // The swing foot is at rest after impact: its velocity with the moving base is zero.
        forward_kinematics(&m, &mut data, &q);
        let j = frame_jacobian(&m, &data, m.swing_foot);
        assert_relative_eq!(
            j * res.qd_post + res.old_stance_foot_velocity,
            Vector2::zeros(),
            epsilon = 1e-12
        );
        // Kinetic energy: before (stance pinned) and after, measured in the relabelled
        // coordinates (new stance foot pinned) — an independent path through the swap.
        let ke0 = kinetic_energy(&m, &mut data, &q, &qd);
        let ke1 = kinetic_energy(&m, &mut data, &res.q_plus, &res.qd_plus);
        let de = extended_inertia(&m, &q);
        let mut v = DVector::<f64>::zeros(7);
        v.rows_mut(0, 5).copy_from(&res.qd_post);
        v[5] = res.old_stance_foot_velocity[0];
        v[6] = res.old_stance_foot_velocity[1];
        let ke_ext = 0.5 * v.dot(&(&de * &v));
        assert_relative_eq!(ke1, ke_ext, max_relative = 1e-10);
        assert!(
            ke1 <= ke0 * (1.0 + 1e-12),
            "kinetic energy grew: {ke0} → {ke1}"
        );
        if ke1 < ke0 * (1.0 - 1e-6) {
            lost += 1;
        }
        // The old stance foot's velocity, seen from the new coordinates, is the new swing foot's.
        forward_kinematics(&m, &mut data, &res.q_plus);
        forward_velocity(&m, &mut data, &res.qd_plus);
        let v_new_swing = frame_velocity(&m, &data, m.swing_foot);
        assert_relative_eq!(v_new_swing, res.old_stance_foot_velocity, epsilon = 1e-10);
    }
    assert!(lost > 20, "impacts dissipate energy");
}

fn wrap(x: f64) -> f64 {
    let t = std::f64::consts::TAU;
    x - t * (x / t).round()
}

fn check_relabel_and_geometry<const N: usize>(model: &Model<N>, seed: u64) {
    let r = model.relabel_matrix;
    assert_eq!(
        r * r,
        MatN::<N>::identity(),
        "relabelling twice is the identity"
    );
    let mut rg = rng(seed);
    let mut d0 = Data::new(model);
    let mut d1 = Data::new(model);
    for _ in 0..50 {
        let q = random_vec::<N>(&mut rg, 1.5);
        let qp = relabel(model, &q);
        let qpp = relabel(model, &qp);
        for k in 0..N {
            assert!(wrap(qpp[k] - q[k]).abs() < 1e-12, "Δ_q(Δ_q(q)) = q");
        }
        // Same robot: every body of the new labelling sits where its mirror body was,
        // with the origin moved to the old swing foot.
        forward_kinematics(model, &mut d0, &q);
        forward_kinematics(model, &mut d1, &qp);
        let foot = frame_position(model, &d0, model.swing_foot);
        for b in 0..N {
            let pb = model.mirror[b];
            assert_relative_eq!(d1.com[b] + foot, d0.com[pb], epsilon = 1e-12);
            assert!(wrap(d1.angle[b] - d0.angle[pb]).abs() < 1e-12);
        }
        // The new swing foot is the old stance foot; the hip stays the hip.
        assert_relative_eq!(
            frame_position(model, &d1, model.swing_foot) + foot,
            Vector2::zeros(),
            epsilon = 1e-12
        );
        assert_relative_eq!(
            frame_position(model, &d1, model.hip) + foot,
            frame_position(model, &d0, model.hip),
            epsilon = 1e-12
        );
        // Energy is a property of the physical state, not of the labels.
        let qd = random_vec::<N>(&mut rg, 2.0);
        let pe0 = potential_energy(model, &mut d0, &q);
        let pe1 = potential_energy(model, &mut d1, &qp);
        forward_kinematics(model, &mut d0, &q);
        let g = model.gravity * model.total_mass * foot[1];
        assert_relative_eq!(pe1 + g, pe0, epsilon = 1e-10);
        let _ = qd;
    }
}

#[test]
fn relabelling_is_an_involution_and_keeps_the_same_robot() {
    check_relabel_and_geometry(&rabbit(), 3);
    check_relabel_and_geometry(&three_link(), 4);
}

#[test]
fn impact_matrix_reproduces_the_map() {
    let m = rabbit();
    let mut data = Data::new(&m);
    for (q, qd) in pre_impact_states(&m, 5, 10) {
        let res = impact_map(&m, &mut data, &q, &qd).unwrap();
        let delta = impact_matrix(&m, &mut data, &q).unwrap();
        assert_relative_eq!(delta * qd, res.qd_plus, epsilon = 1e-11);
    }
}

#[test]
fn invalid_impacts_are_reported() {
    let m = rabbit();
    let mut data = Data::new(&m);
    // Pre-impact states with the foot moving down, and the first whose impact is valid.
    let states = pre_impact_states(&m, 6, 40);
    let (q, qd) = states
        .iter()
        .copied()
        .find(|(q, qd)| {
            impact_map(&m, &mut data, q, qd)
                .unwrap()
                .problems()
                .is_empty()
        })
        .expect("some random downward impacts are valid walking impacts");
    let res = impact_map(&m, &mut data, &q, &qd).unwrap();
    assert!(res.impulse[1] > 0.0 && res.old_stance_foot_velocity[1] > 0.0);
    // The same state moving the other way: the ground would have to pull.
    let bad = impact_map(&m, &mut data, &q, &(-qd)).unwrap();
    assert!(bad.impulse[1] < 0.0);
    let p = bad.problems();
    assert!(p.iter().any(|s| s.contains("normal impulse")), "{p:?}");
    assert!(p.iter().any(|s| s.contains("does not lift off")), "{p:?}");
    // Friction: a model with μ tiny flags the cone.
    let mut spec = hzd_ndob::model::builtin::spec("rabbit").unwrap().unwrap();
    spec.mu = 1e-6;
    let slippery: Model<5> = Model::from_spec(&spec).unwrap();
    let mut d2 = Data::new(&slippery);
    let r2 = impact_map(&slippery, &mut d2, &q, &qd).unwrap();
    assert!(
        r2.problems().iter().any(|s| s.contains("friction cone")),
        "{:?}",
        r2.problems()
    );
}
