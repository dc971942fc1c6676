//! The ARK5(4)8L[2]SA integrator: its tableaus' order conditions (each part and the coupled
//! ones), its order on a split problem, stiff stability, events and dense output.

use hzd_ndob::sim::ark::{tableau, Ark548, SplitSystem};
use hzd_ndob::sim::ode::*;

type Mat = [[f64; 8]; 8];

fn mv(a: &Mat, v: &[f64; 8]) -> [f64; 8] {
    std::array::from_fn(|i| (0..8).map(|j| a[i][j] * v[j]).sum())
}
fn had(a: &[f64; 8], b: &[f64; 8]) -> [f64; 8] {
    std::array::from_fn(|i| a[i] * b[i])
}
fn dot(a: &[f64; 8], b: &[f64; 8]) -> f64 {
    (0..8).map(|i| a[i] * b[i]).sum()
}

/// All rooted trees to order 5 as (weight vector given the two A's choice, 1/γ(tree)), checked
/// for every assignment of the explicit/implicit matrix to each A in the tree.
fn order_conditions(b: &[f64; 8], c: &[f64; 8], ae: &Mat, ai: &Mat, max_order: usize) -> f64 {
    let mats = [ae, ai];
    let one = [1.0; 8];
    let mut worst: f64 = 0.0;
    let mut check = |v: f64, exact: f64| worst = worst.max((v - exact).abs());
    let c2 = had(c, c);
    let c3 = had(&c2, c);
    check(dot(b, &one), 1.0);
    check(dot(b, c), 0.5);
    if max_order >= 3 {
        check(dot(b, &c2), 1.0 / 3.0);
        for a in mats {
            check(dot(b, &mv(a, c)), 1.0 / 6.0);
        }
    }
    if max_order >= 4 {
        check(dot(b, &c3), 0.25);
        for a in mats {
            check(dot(b, &had(c, &mv(a, c))), 1.0 / 8.0);
            check(dot(b, &mv(a, &c2)), 1.0 / 12.0);
            for a2 in mats {
                check(dot(b, &mv(a, &mv(a2, c))), 1.0 / 24.0);
            }
        }
    }
    if max_order >= 5 {
        check(dot(b, &had(&c2, &c2)), 0.2);
        for a in mats {
            check(dot(b, &had(&c2, &mv(a, c))), 0.1);
            check(dot(b, &had(c, &mv(a, &c2))), 1.0 / 15.0);
            check(dot(b, &mv(a, &c3)), 1.0 / 20.0);
            for a2 in mats {
                check(dot(b, &had(&mv(a, c), &mv(a2, c))), 1.0 / 20.0);
                check(dot(b, &had(c, &mv(a, &mv(a2, c)))), 1.0 / 30.0);
                check(dot(b, &mv(a, &had(c, &mv(a2, c)))), 1.0 / 40.0);
                check(dot(b, &mv(a, &mv(a2, &c2))), 1.0 / 60.0);
                for a3 in mats {
                    check(dot(b, &mv(a, &mv(a2, &mv(a3, c)))), 1.0 / 120.0);
                }
            }
        }
    }
    worst
}

#[test]
fn tableaus_satisfy_the_order_conditions() {
    let (c, ae, ai, b, bhat) = tableau();
    for i in 0..8 {
        let se: f64 = ae[i].iter().sum();
        let si: f64 = ai[i].iter().sum();
        assert!(
            (se - c[i]).abs() < 1e-12 && (si - c[i]).abs() < 1e-12,
            "row {i}"
        );
        for j in i + 1..8 {
            assert_eq!(ae[i][j], 0.0);
            assert_eq!(ai[i][j], 0.0);
        }
        if i > 0 {
            assert_eq!(ai[i][i], ai[1][1], "singly diagonal");
        }
        // Stiffly accurate: b is the last row of the implicit tableau.
        assert_eq!(b[i], ai[7][i]);
    }
    assert_eq!(ai[0][0], 0.0, "explicit first stage");
    let main = order_conditions(&b, &c, &ae, &ai, 5);
    assert!(main < 1e-11, "5th-order (coupled) conditions: {main:e}");
    let emb = order_conditions(&bhat, &c, &ae, &ai, 4);
    assert!(emb < 1e-11, "embedded 4th-order conditions: {emb:e}");
    // And the embedded method is not 5th order (else it estimates nothing).
    let emb5 = order_conditions(&bhat, &c, &ae, &ai, 5);
    assert!(emb5 > 1e-6, "{emb5:e}");
}

/// A slow oscillator driving a fast linear relaxation: `q'' = −w² q + k y`,
/// `y' = −λ(q) (y − sin q)` with `λ(q) = λ (1 + vary · q²)` (a rate that moves with the slow
/// state, as the observer's `X⁻¹M⁻¹(q)`), the stiff part `−λ(q) (y − sin q)` implicit.
struct Relax {
    w: f64,
    k: f64,
    lambda: f64,
    vary: f64,
}

impl Relax {
    fn rate(&self, q: f64) -> f64 {
        self.lambda * (1.0 + self.vary * q * q)
    }
    fn full(&self, x: &[f64], f: &mut [f64]) {
        f[0] = x[1];
        f[1] = -self.w * self.w * x[0] + self.k * x[2];
        f[2] = -self.rate(x[0]) * (x[2] - x[0].sin());
    }
}

impl SplitSystem for Relax {
    type Error = String;

    fn eval(
        &mut self,
        _t: f64,
        x: &[f64],
        f: &mut [f64],
        f_stiff: Option<&mut [f64]>,
    ) -> Result<(), String> {
        self.full(x, f);
        if let Some(fs) = f_stiff {
            fs[0] = 0.0;
            fs[1] = 0.0;
            fs[2] = -self.rate(x[0]) * (x[2] - x[0].sin());
        }
        Ok(())
    }
    fn solve_stage(&mut self, _t: f64, c: f64, x: &mut [f64]) -> Result<(), String> {
        let l = self.rate(x[0]);
        x[2] = (x[2] + c * l * x[0].sin()) / (1.0 + c * l);
        Ok(())
    }
}

fn reference(sys: &Relax, t_end: f64) -> Vec<f64> {
    let mut ode = Dopri5::new(
        3,
        Tolerances {
            rtol: 1e-13,
            atol: 1e-15,
            h_max: 1e-3,
            ..Tolerances::default()
        },
    );
    let mut x = vec![1.0, 0.0, 0.0];
    let mut f = |_t: f64, x: &[f64], dx: &mut [f64]| -> Result<(), String> {
        sys.full(x, dx);
        Ok(())
    };
    ode.integrate(
        &mut f,
        0.0,
        &mut x,
        t_end,
        None::<&mut Never>,
        &mut |_: &DenseStep| true,
    )
    .unwrap();
    x
}

struct Never;
impl Event for Never {
    fn value(&mut self, _t: f64, _x: &[f64]) -> f64 {
        1.0
    }
}

/// Fixed steps of size h (tolerance so loose every step is accepted at h_max).
fn fixed_step_error(sys: &mut Relax, h: f64, exact: &[f64], t_end: f64) -> f64 {
    let tol = Tolerances {
        rtol: 1e6,
        atol: 1e6,
        h_max: h,
        ..Tolerances::default()
    };
    let (x, ode) = ark_run(sys, t_end, tol, 0, h);
    assert_eq!(ode.rejected, 0);
    (0..3).map(|i| (x[i] - exact[i]).abs()).fold(0.0, f64::max)
}

/// The order observed with fixed steps 0.1 and 0.05 over 2 s, mildly stiff (λ = 5) so that
/// the implicit part matters but the asymptotic regime is reachable.
fn assert_fifth_order(vary: f64) {
    let mut sys = Relax {
        w: 2.0,
        k: 1.0,
        lambda: 5.0,
        vary,
    };
    let exact = reference(&sys, 2.0);
    let e1 = fixed_step_error(&mut sys, 0.1, &exact, 2.0);
    let e2 = fixed_step_error(&mut sys, 0.05, &exact, 2.0);
    let order = (e1 / e2).log2();
    assert!(
        order > 4.6 && order < 5.6,
        "observed order {order} ({e1:e}, {e2:e})"
    );
}

/// An ARK run of `sys` from (1, 0, 0) to `t_end` with the components from `fast` on declared
/// fast and a first step `h0` (0: chosen by the integrator): the final state and the integrator
/// (for its counts).
fn ark_run(
    sys: &mut Relax,
    t_end: f64,
    tol: Tolerances,
    fast: usize,
    h0: f64,
) -> (Vec<f64>, Ark548) {
    let mut ode = Ark548::new(3, tol);
    ode.fast = fast;
    ode.h = h0;
    let mut x = vec![1.0, 0.0, 0.0];
    ode.integrate(
        sys,
        0.0,
        &mut x,
        t_end,
        None::<&mut Never>,
        &mut |_: &DenseStep| true,
    )
    .unwrap();
    (x, ode)
}

#[test]
fn fifth_order_on_a_split_problem() {
    assert_fifth_order(0.0);
}

#[test]
fn fifth_order_with_a_stiff_rate_that_moves_with_the_slow_state() {
    // The implicit stages take λ(q) at their own q, so the order is that of the constant case.
    assert_fifth_order(0.8);
    // Stiff (λ from 1e4 to 1.8e4 along the motion), adaptive, with only y declared fast: as
    // accurate, and in about as many steps, as with the rate held at 1e4.
    let adaptive = |vary: f64| {
        let mut sys = Relax {
            w: 2.0,
            k: 1.0,
            lambda: 1e4,
            vary,
        };
        let exact = reference(&sys, 3.0);
        let tol = Tolerances {
            rtol: 1e-9,
            atol: 1e-11,
            ..Tolerances::default()
        };
        let (x, ode) = ark_run(&mut sys, 3.0, tol, 2, 0.0);
        let err = (0..3).map(|i| (x[i] - exact[i]).abs()).fold(0.0, f64::max);
        (err, ode.accepted + ode.rejected)
    };
    let (err_fixed, steps_fixed) = adaptive(0.0);
    let (err, steps) = adaptive(0.8);
    println!("rate fixed: {err_fixed:e} in {steps_fixed} steps; moving: {err:e} in {steps}");
    assert!(err < 1e-8 && err_fixed < 1e-8, "{err:e}, {err_fixed:e}");
    assert!(
        steps * 4 < steps_fixed * 5,
        "{steps} vs {steps_fixed} steps"
    );
}

#[test]
fn stiff_part_does_not_limit_the_step() {
    // λ = 1e5: an explicit method is stable only for h < 3.3e-5 s; the ARK is not limited.
    let sys0 = Relax {
        w: 2.0,
        k: 1.0,
        lambda: 1e5,
        vary: 0.0,
    };
    let exact = reference(&sys0, 3.0);
    let tol = Tolerances {
        rtol: 1e-9,
        atol: 1e-11,
        ..Tolerances::default()
    };
    let mut sys = sys0;
    let (x, ode) = ark_run(&mut sys, 3.0, tol, 0, 0.0);
    let err_slow = (x[0] - exact[0]).abs().max((x[1] - exact[1]).abs());
    let err_fast = (x[2] - exact[2]).abs();
    assert!(
        err_slow < 1e-9 && err_fast < 1e-8,
        "errors {err_slow:e}, {err_fast:e}"
    );
    let mut explicit = Dopri5::new(3, tol);
    let mut xe = vec![1.0, 0.0, 0.0];
    let mut f = |_t: f64, x: &[f64], dx: &mut [f64]| -> Result<(), String> {
        sys.full(x, dx);
        Ok(())
    };
    explicit
        .integrate(
            &mut f,
            0.0,
            &mut xe,
            3.0,
            None::<&mut Never>,
            &mut |_: &DenseStep| true,
        )
        .unwrap();
    let (ark_steps, dp_steps) = (
        ode.accepted + ode.rejected,
        explicit.accepted + explicit.rejected,
    );
    assert!(
        ark_steps * 4 < dp_steps && dp_steps > 80_000,
        "ARK {ark_steps} steps, DOPRI5 {dp_steps}"
    );
}

struct Crossing;
impl Event for Crossing {
    fn value(&mut self, _t: f64, x: &[f64]) -> f64 {
        x[0]
    }
}

fn event_run(second_order: usize, rtol: f64) -> (f64, f64, f64, f64) {
    // A pure oscillator (no coupling): q = cos(w t) crosses zero at π/(2w).
    let w = 3.0;
    let mut sys = Relax {
        w,
        k: 0.0,
        lambda: 1e4,
        vary: 0.0,
    };
    let mut ode = Ark548::new(
        3,
        Tolerances {
            rtol,
            atol: rtol * 1e-2,
            ..Tolerances::default()
        },
    );
    ode.second_order = second_order;
    let mut x = vec![1.0, 0.0, 0.0];
    let (mut worst_q, mut worst_v): (f64, f64) = (0.0, 0.0);
    let mut buf = [0.0; 3];
    let mut obs = |s: &DenseStep| {
        for k in 0..=10 {
            let t = s.t0 + (s.t1 - s.t0) * k as f64 / 10.0;
            s.eval(t, &mut buf);
            worst_q = worst_q.max((buf[0] - (w * t).cos()).abs());
            worst_v = worst_v.max((buf[1] + w * (w * t).sin()).abs());
        }
        true
    };
    let (t, out) = ode
        .integrate(&mut sys, 0.0, &mut x, 5.0, Some(&mut Crossing), &mut obs)
        .unwrap();
    assert!(matches!(out, Outcome::Event { .. }));
    (t, x[0], worst_q, worst_v)
}

#[test]
fn events_land_exactly_and_dense_output_is_accurate() {
    let exact = std::f64::consts::FRAC_PI_2 / 3.0;
    for nq in [0, 1] {
        let (t, q, _, _) = event_run(nq, 1e-10);
        assert!((t - exact).abs() < 1e-11, "event at {t}, exact {exact}");
        assert!(q.abs() < 1e-11, "state at the event {q}");
    }
    // Cubic Hermite, then quintic in q with q̈ from f.
    // Loose tolerance, long steps: the interpolant's own error shows.
    let (_, _, cq, cv) = event_run(0, 1e-6);
    let (_, _, qq, qv) = event_run(1, 1e-6);
    println!("cubic {cq:e} {cv:e}, quintic {qq:e} {qv:e}");
    assert!(cq < 1e-5 && cv < 1e-4, "cubic: {cq:e}, {cv:e}");
    assert!(qq < cq / 100.0, "quintic {qq:e} vs cubic {cq:e}");
    assert!(
        qv <= cv * 1.000001,
        "velocities stay cubic: {qv:e} vs {cv:e}"
    );
}
