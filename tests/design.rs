//! Gait design, sustained-push limits and the full-order Poincaré map.

mod common;
use common::*;
use hzd_ndob::analysis::poincare::{analyze_poincare, orbit_state};
use hzd_ndob::control::Controller;
use hzd_ndob::gait::design::*;
use hzd_ndob::gait::start::five_link_start;
use hzd_ndob::gait::*;

#[test]
fn designed_rabbit_gait_meets_every_constraint() {
    let m = rabbit();
    let start = five_link_start(&m, 0.2, 0.1, 0.15, 0.4, 5).unwrap();
    let s = DesignSettings::default();
    let (m0, _) = check(&m, &start, &s).unwrap();
    let r = design(&m, &start, &s).unwrap();
    assert!(r.violations.is_empty(), "{:?}", r.violations);
    assert!(invariance_defect(&m, &r.gait).unwrap() <= 1e-9);
    let k = &r.metrics;
    assert!((k.speed / s.speed - 1.0).abs() < 0.005, "speed {}", k.speed);
    assert!(k.peak_torque.iter().all(|&p| p <= 150.0));
    assert!(k.min_normal_force > 0.0 && k.max_friction_ratio <= m.mu);
    assert!(k.delta2_zero > 0.0 && k.delta2_zero < 1.0);
    assert!(
        k.cost < 0.5 * m0.cost,
        "the optimiser lowered the cost: {} → {}",
        m0.cost,
        k.cost
    );
    // The knee margin and the friction bound are active at an energy optimum (see the pitfalls).
    assert!(
        k.knee_extension > -0.06 && k.knee_extension <= -0.049,
        "{}",
        k.knee_extension
    );
}

#[test]
fn push_aware_design_survives_its_sustained_push() {
    let m = rabbit();
    let start = five_link_start(&m, 0.2, 0.1, 0.15, 0.4, 5).unwrap();
    let s = DesignSettings {
        sustained_push: Some([-10.0, 0.0]),
        ..DesignSettings::default()
    };
    let r = design(&m, &start, &s).unwrap();
    assert!(r.violations.is_empty(), "{:?}", r.violations);
    let back = sustained_push_limit(&m, &r.gait, -1.0, 0.01).unwrap();
    assert!(back >= 10.0, "backward limit {back}");
    // Exact up to the bisection tolerance: just below exists, just above does not.
    assert!(analyze(&m, &r.gait, -(back - 0.02)).unwrap().exists);
    assert!(!analyze(&m, &r.gait, -(back + 0.02)).unwrap().exists);
    let fwd = sustained_push_limit(&m, &r.gait, 1.0, 0.01).unwrap();
    assert!(fwd > 0.0);
}

#[test]
fn full_order_poincare_map_is_stable_and_tends_to_the_restricted_map() {
    let m = rabbit();
    let g = five_link_start(&m, 0.2, 0.1, 0.15, 0.4, 5).unwrap();
    let zd = analyze(&m, &g, 0.0).unwrap();
    let x0 = orbit_state(&zd);
    let slow = analyze_poincare(
        &m,
        &g,
        &Controller::from_time_constant(0.1).unwrap(),
        &x0,
        zd.step_time,
    )
    .unwrap();
    assert!(
        slow.residual < 1e-9,
        "fixed point residual {}",
        slow.residual
    );
    assert!(slow.spectral_radius() < 1.0, "{:?}", slow.eigenvalues);
    let fast = analyze_poincare(
        &m,
        &g,
        &Controller::from_time_constant(0.02).unwrap(),
        &x0,
        zd.step_time,
    )
    .unwrap();
    let dominant = fast.eigenvalues[0];
    assert!(
        dominant.im.abs() < 1e-6 && (dominant.re - zd.delta2).abs() < 0.01 * zd.delta2,
        "{dominant} vs δ² = {}",
        zd.delta2
    );
    // The ZD fixed point is the closed-loop fixed point.
    let d: f64 = fast
        .fixed_point
        .iter()
        .zip(&x0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(d < 1e-8, "{d}");
}

/// The speed bound the README promises (±0.2 %) is the one checked, on the fine grid, at the
/// end of a design: a fast request (1.4 m/s, which the coarse loop grid alone left at −0.203 %)
/// is polished on the check grid; and the optimiser's stop is reported with how settled the
/// cost was.
#[test]
fn designs_meet_the_promised_speed_on_the_check_grid() {
    let m = rabbit();
    let start = hzd_ndob::gait::start::first_gait(&m, 5).unwrap();
    for speed in [0.75, 1.4] {
        let s = DesignSettings {
            speed,
            ..DesignSettings::default()
        };
        let r = design(&m, &start, &s).unwrap();
        let fine = analyze(&m, &r.gait, 0.0).unwrap();
        let rel = fine.speed / speed - 1.0;
        assert!(
            rel.abs() <= SPEED_TOLERANCE + 1e-12 || !r.violations.is_empty(),
            "{speed} m/s: {} m/s ({:+.4} %) with no violation reported",
            fine.speed,
            100.0 * rel
        );
        assert!(r.violations.is_empty(), "{speed}: {:?}", r.violations);
        assert!(r.status.contains("SLSQP"), "{}", r.status);
    }
    // A gait off its design speed by more than the tolerance is reported by the check.
    let r = design(&m, &start, &DesignSettings::default()).unwrap();
    let off = DesignSettings {
        speed: 0.75 * 1.003,
        ..DesignSettings::default()
    };
    let (_, v) = check(&m, &r.gait, &off).unwrap();
    assert!(v.iter().any(|x| x.contains("±0.2 %")), "{v:?}");
}

/// Issue 15: a design for sustained pushes both ways (`sustained_push = [−10, 10]`): under
/// either end of the range the orbit exists and the ground carries it within the friction
/// fraction asked for, which the energy-optimal gait does not; a tighter friction fraction is
/// honoured too; a range that does not straddle zero is refused.
#[test]
fn a_design_for_pushes_both_ways_carries_both_ends_of_its_range() {
    use hzd_ndob::gait::sustained::{ground_limit, pushed_orbit};
    let m = rabbit();
    let start = hzd_ndob::gait::start::first_gait(&m, 5).unwrap();
    let efficient = design(&m, &start, &DesignSettings::default()).unwrap();
    for f in [-10.0, 10.0] {
        assert!(
            pushed_orbit(&m, &efficient.gait, f)
                .unwrap()
                .broken
                .is_some(),
            "the energy-optimal gait already carries {f} N: the test would not test"
        );
    }
    for fraction in [0.9, 0.8] {
        let s = DesignSettings {
            sustained_push: Some([-10.0, 10.0]),
            friction_fraction: fraction,
            ..DesignSettings::default()
        };
        let r = design(&m, &start, &s).unwrap();
        assert!(r.violations.is_empty(), "{fraction}: {:?}", r.violations);
        for f in [-10.0, 10.0] {
            let p = pushed_orbit(&m, &r.gait, f).unwrap();
            assert!(p.broken.is_none(), "{fraction}, {f} N: {:?}", p.broken);
            // The loop's grid is coarser than pushed_orbit's: allow 1 % of μ.
            assert!(
                p.metrics.max_friction_ratio <= (fraction + 0.01) * m.mu,
                "{fraction}, {f} N: friction ratio {}",
                p.metrics.max_friction_ratio
            );
        }
        assert!(r.metrics.max_friction_ratio <= (fraction + 0.01) * m.mu);
        let fwd = ground_limit(&m, &r.gait, 1.0, 0.01).unwrap();
        assert!(fwd.force >= 10.0, "{fraction}: {fwd:?}");
    }
    let bad = DesignSettings {
        sustained_push: Some([5.0, 10.0]),
        ..DesignSettings::default()
    };
    let e = design(&m, &start, &bad).unwrap_err().to_string();
    assert!(
        e.contains("sustained_push") && e.contains("backward"),
        "{e}"
    );
}
