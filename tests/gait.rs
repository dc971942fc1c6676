//! Virtual constraints, hybrid invariance and the zero dynamics against independent checks.

mod common;
use approx::assert_relative_eq;
use common::*;
use hzd_ndob::gait::start::{five_link_start, three_link_start};
use hzd_ndob::gait::*;
use hzd_ndob::model::*;

fn gait() -> (Model<5>, Gait<5>) {
    let m = rabbit();
    let g = five_link_start(&m, 0.2, 0.1, 0.15, 0.4, 5).unwrap();
    (m, g)
}

#[test]
fn outputs_vanish_on_the_surface_and_derivatives_match_finite_differences() {
    let (_m, g) = gait();
    let mut r = rng(1);
    for k in 0..=20 {
        let th = g.theta_plus + (g.theta_minus - g.theta_plus) * k as f64 / 20.0;
        let (q, sigma, sigma_p) = g.surface(th);
        let o = g.outputs(&q, &(sigma * 0.7));
        assert!(
            o.y.amax() < 1e-13 && o.y_dot.amax() < 1e-13,
            "on Z: y = ẏ = 0"
        );
        assert_relative_eq!(o.theta, th, epsilon = 1e-13);
        let e = 1e-6;
        assert_relative_eq!(
            sigma,
            (g.q_of_theta(th + e) - g.q_of_theta(th - e)) / (2.0 * e),
            epsilon = 1e-8
        );
        let (_, sp, _) = g.surface(th + e);
        let (_, sm, _) = g.surface(th - e);
        assert_relative_eq!(sigma_p, (sp - sm) / (2.0 * e), epsilon = 1e-6);
    }
    for _ in 0..20 {
        let q = g.q_of_theta(0.0) + random_vec::<5>(&mut r, 0.2);
        let qd = random_vec::<5>(&mut r, 1.0);
        let o = g.outputs(&q, &qd);
        let e = 1e-6;
        for j in 0..5 {
            let mut qp = q;
            qp[j] += e;
            let mut qm = q;
            qm[j] -= e;
            let fd = (g.outputs(&qp, &qd).y - g.outputs(&qm, &qd).y) / (2.0 * e);
            assert_relative_eq!(o.dy_dq.column(j).into_owned(), fd, epsilon = 1e-8);
        }
        // d/dt(∂y/∂q) q̇ along q + t q̇.
        let fd = (g.outputs(&(q + e * qd), &qd).dy_dq - g.outputs(&(q - e * qd), &qd).dy_dq) * qd
            / (2.0 * e);
        assert_relative_eq!(o.drift, fd, epsilon = 1e-7);
    }
}

#[test]
fn imposed_invariance_maps_the_zero_dynamics_manifold_into_itself() {
    let (m, g) = gait();
    assert!(invariance_defect(&m, &g).unwrap() < 1e-12);
    let mut data = Data::new(&m);
    let (qm, sm, _) = g.surface(g.theta_minus);
    for thd in [0.3, 1.0, 2.5] {
        let r = impact_map(&m, &mut data, &qm, &(sm * thd)).unwrap();
        let o = g.outputs(&r.q_plus, &r.qd_plus);
        assert!(o.y.amax() < 1e-12, "h(q⁺) = 0");
        assert!(o.y_dot.amax() < 1e-11 * thd, "∂h/∂q q̇⁺ = 0");
        assert_relative_eq!(o.theta, g.theta_plus, epsilon = 1e-13);
    }
    // A gait with a perturbed α₁ is reported with its defect.
    let mut bad = g.clone();
    bad.coeffs[1][2] += 0.01;
    let d = invariance_defect(&m, &bad).unwrap();
    assert!((d - 0.01).abs() < 1e-12, "{d}");
}

#[test]
fn delta_zero_is_the_ratio_of_stance_angular_momenta() {
    let (m, g) = gait();
    let zd = analyze(&m, &g, 0.0).unwrap();
    let mut data = Data::new(&m);
    let (qm, sm, _) = g.surface(g.theta_minus);
    let thd = 1.3;
    let r = impact_map(&m, &mut data, &qm, &(sm * thd)).unwrap();
    let before = crba(&m, &mut data, &qm).row(0).dot(&(sm * thd).transpose());
    let after = crba(&m, &mut data, &r.q_plus)
        .row(0)
        .dot(&r.qd_plus.transpose());
    assert_relative_eq!(after / before, zd.delta_zero, epsilon = 1e-12);
    // ξ2 = γ0 q̇ is the angular momentum about the stance foot (up to the pivot's sign).
    forward_kinematics(&m, &mut data, &qm);
    let mut l = 0.0;
    for b in 0..5 {
        let v = point_jacobian(&m, &data, b, &data.com[b]) * (sm * thd);
        let w: f64 = (0..5)
            .filter(|&k| m.ancestor[b][k])
            .map(|k| m.sign[k] * sm[k] * thd)
            .sum();
        let c = data.com[b];
        l += m.inertia[b] * w + m.mass[b] * (c[0] * v[1] - c[1] * v[0]);
    }
    assert_relative_eq!(before, m.sign[0] * l, epsilon = 1e-10);
}

#[test]
fn zero_dynamics_energy_is_consistent_with_the_orbit() {
    let (m, g) = gait();
    let zd = analyze(&m, &g, 0.0).unwrap();
    assert!(zd.exists && zd.stable, "{zd:?}");
    assert!(zd.delta2 > 0.0 && zd.delta2 < 1.0);
    // Fixed point of ρ(ζ) = δ² ζ − V(θ⁻).
    assert_relative_eq!(
        zd.delta2 * zd.zeta_star - zd.v_minus,
        zd.zeta_star,
        epsilon = 1e-9
    );
    let orbit = zd.orbit(&m, &g);
    // θ̇ from the energy equals ξ2/λ; the orbit's end matches ζ*.
    let last = orbit.last().unwrap();
    assert_relative_eq!(
        0.5 * (zd.lambda.last().unwrap() * last.theta_dot).powi(2),
        zd.zeta_star,
        epsilon = 1e-9
    );
    assert_relative_eq!(last.t, zd.step_time, epsilon = 1e-12);
    // The unactuated pivot gets no torque along the orbit (θ̈ from row 0 of the dynamics).
    for o in &orbit {
        let mut data = Data::new(&m);
        let tau = *rnea(&m, &mut data, &o.q, &o.qd, &o.qdd);
        assert!(tau[0].abs() < 1e-9, "pivot torque {}", tau[0]);
        assert_relative_eq!(
            tau.rows(1, 4).into_owned(),
            o.u.rows(1, 4).into_owned(),
            epsilon = 1e-9
        );
    }
    // dθ̇/dt by finite differences of the sampled orbit equals θ̈ = σ-row of q̈.
    for i in 1..orbit.len() - 1 {
        let (a, b) = (&orbit[i - 1], &orbit[i + 1]);
        let thdd_fd = (b.theta_dot - a.theta_dot) / (b.t - a.t);
        let thdd = g.theta(&orbit[i].qdd);
        assert!(
            (thdd_fd - thdd).abs() < 1e-3 * (1.0 + thdd.abs()),
            "{thdd_fd} vs {thdd}"
        );
    }
}

#[test]
fn a_backward_push_slows_the_zero_dynamics() {
    let (m, g) = gait();
    let free = analyze(&m, &g, 0.0).unwrap();
    let pushed = analyze(&m, &g, -5.0).unwrap();
    // The hip is above the stance foot: a backward force takes angular momentum away.
    assert!(pushed.v_minus > free.v_minus);
    if pushed.exists {
        assert!(pushed.speed < free.speed);
    }
    let strong = analyze(&m, &g, -200.0).unwrap();
    assert!(!strong.exists);
}

#[test]
fn gait_files_round_trip_and_bad_files_are_explained() {
    let (m, g) = gait();
    let text = GaitFile::from_gait(&g).to_toml();
    let back = GaitFile::parse(&text, "g.toml")
        .unwrap()
        .to_gait(&m, "g.toml")
        .unwrap();
    assert_eq!(back, g);
    // Not invariant.
    let mut bad = GaitFile::from_gait(&g);
    bad.gait.alpha[1][1] += 0.02;
    let e = GaitFile::parse(&bad.to_toml(), "g.toml")
        .unwrap()
        .to_gait(&m, "g.toml")
        .unwrap_err();
    assert!(
        matches!(&e, GaitError::NotInvariant { path, defect, .. } if path == "g.toml" && (defect - 2e-2).abs() < 1e-4),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(
        e.contains("g.toml") && e.contains("not hybrid invariant") && e.contains("2.000e-2"),
        "{e}"
    );
    // Another model's gait.
    let t = three_link();
    let e = GaitFile::parse(&text, "g.toml")
        .unwrap()
        .to_gait(&t, "g.toml")
        .unwrap_err();
    assert!(
        matches!(&e, GaitError::WrongModel { gait, model } if gait == "rabbit" && model == "three-link"),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(e.contains("model 'rabbit', not 'three-link'"), "{e}");
    // Typos and sizes.
    let e = GaitFile::parse(&text.replace("theta_minus", "theta_minsu"), "g.toml").unwrap_err();
    assert!(
        matches!(&e, GaitError::File { path, .. } if path == "g.toml"),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(e.contains("g.toml") && e.contains("theta_minsu"), "{e}");
    let mut short = GaitFile::from_gait(&g);
    short.gait.alpha[2].pop();
    let e = short.to_gait(&m, "g.toml").unwrap_err();
    assert!(matches!(&e, GaitError::File { .. }), "{e:?}");
    let e = e.to_string();
    assert!(
        e.contains("alpha row 3 has 5 coefficients; degree 5 needs 6"),
        "{e}"
    );
    let mut sing = GaitFile::from_gait(&g);
    sing.gait.c0 = vec![0.0, 1.0, 0.0, 0.0, 0.0];
    let e = sing.to_gait(&m, "g.toml").unwrap_err();
    assert!(matches!(e, GaitError::SingularCoordinates), "{e:?}");
}

#[test]
fn three_link_gait_walks_in_the_zero_dynamics() {
    let t = three_link();
    let g = three_link_start(&t, 0.2, 0.2, 4).unwrap();
    assert!(invariance_defect(&t, &g).unwrap() < 1e-12);
    let zd = analyze(&t, &g, 0.0).unwrap();
    assert!(zd.delta2 > 0.0 && zd.delta2 < 1.0, "δ² = {}", zd.delta2);
}

#[test]
fn a_phase_range_that_leaves_the_workspace_is_an_error() {
    let (m, g) = gait();
    // Stretch the step so far that the robot would lie on the ground.
    let mut wide = g.clone();
    wide.theta_minus = 2.5;
    wide.set_phase_coefficients();
    let e = analyze(&m, &wide, 0.0).unwrap_err();
    assert!(matches!(&e, GaitError::Workspace { .. }), "{e:?}");
    let e = e.to_string();
    assert!(
        e.contains("leaves the workspace") && e.contains("below the ground"),
        "{e}"
    );
}

/// Bézier degrees beyond the supported 3..=15 are refused with words, in a gait file and from
/// code, instead of a panic in the polynomial's evaluation.
#[test]
fn gaits_of_unsupported_degree_are_refused() {
    let (m, g) = gait();
    let mut high = GaitFile::from_gait(&g);
    high.gait.degree = 16;
    for r in high.gait.alpha.iter_mut() {
        let last = *r.last().unwrap();
        r.resize(17, last);
    }
    let e = high.to_gait(&m, "g.toml").unwrap_err();
    assert!(
        matches!(&e, GaitError::File { path, .. } if path == "g.toml"),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(
        e.contains("g.toml") && e.contains("gait.degree = 16"),
        "{e}"
    );
    let rows: Vec<Vec<f64>> = (0..4).map(|_| vec![0.1; 17]).collect();
    let (h0, c0) = hzd_ndob::gait::start::default_coordinates(5);
    let e = Gait::<5>::new("rabbit", &h0, &c0, &rows, 0.2, -0.2).unwrap_err();
    assert!(
        e.to_string()
            .contains("degree 16 is above the largest supported, 15"),
        "{e}"
    );
}
