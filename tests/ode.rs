//! The DOPRI5 integrator against closed forms: accuracy, dense output, event location.

use hzd_ndob::sim::ode::*;

struct Height;
impl Event for Height {
    fn value(&mut self, _t: f64, x: &[f64]) -> f64 {
        x[0]
    }
}

fn tight() -> Tolerances {
    Tolerances {
        rtol: 1e-12,
        atol: 1e-14,
        h_max: 0.1,
        ..Tolerances::default()
    }
}

fn oscillator(w: f64) -> impl FnMut(f64, &[f64], &mut [f64]) -> Result<(), String> {
    move |_t, x, dx| {
        dx[0] = x[1];
        dx[1] = -w * w * x[0];
        Ok(())
    }
}

#[test]
fn oscillator_state_and_dense_output_match_the_closed_form() {
    let w = 3.0;
    let mut f = oscillator(w);
    let mut ode = Dopri5::new(
        2,
        Tolerances {
            rtol: 1e-10,
            atol: 1e-12,
            ..Tolerances::default()
        },
    );
    let mut x = [1.0, 0.0];
    let mut worst: f64 = 0.0;
    let mut buf = [0.0; 2];
    let mut obs = |s: &DenseStep| {
        for k in 0..=10 {
            let t = s.t0 + (s.t1 - s.t0) * k as f64 / 10.0;
            s.eval(t, &mut buf);
            worst = worst.max((buf[0] - (w * t).cos()).abs());
        }
        true
    };
    let (t, out) = ode
        .integrate(&mut f, 0.0, &mut x, 10.0, None::<&mut Height>, &mut obs)
        .unwrap();
    assert_eq!(out, Outcome::Done);
    assert_eq!(t, 10.0);
    assert!(
        (x[0] - (w * 10.0).cos()).abs() < 1e-8,
        "{}",
        x[0] - (w * 10.0).cos()
    );
    assert!((x[1] + w * (w * 10.0).sin()).abs() < 3e-8);
    assert!(worst < 1e-8, "dense output error {worst:e}");
    assert!(ode.accepted > 50 && ode.evaluations > 6 * ode.accepted);
}

#[test]
fn events_are_located_to_a_nanosecond() {
    // x = cos(w t) falls through zero at t = π/(2w) + 2πk/w.
    let w = 2.5;
    let mut f = oscillator(w);
    let mut ode = Dopri5::new(2, tight());
    let mut x = [1.0, 0.0];
    let mut t = 0.0;
    for k in 0..4 {
        let (te, out) = ode
            .integrate(
                &mut f,
                t,
                &mut x,
                100.0,
                Some(&mut Height),
                &mut |_: &DenseStep| true,
            )
            .unwrap();
        let exact = std::f64::consts::PI / (2.0 * w) + 2.0 * std::f64::consts::PI * k as f64 / w;
        assert_eq!(out, Outcome::Event { t: te });
        assert!((te - exact).abs() < 1e-9, "event {k}: {te} vs {exact}");
        assert!(x[0].abs() < 1e-9, "the state is at the event");
        // Step past the crossing before looking for the next one.
        t = te;
        x[0] = -x[0].abs().max(1e-300);
    }
}

#[test]
fn bouncing_ball_impacts_follow_the_closed_form() {
    let (g, e, h0) = (9.81, 0.8, 1.0);
    let mut f = |_t: f64, x: &[f64], dx: &mut [f64]| -> Result<(), String> {
        dx[0] = x[1];
        dx[1] = -g;
        Ok(())
    };
    let mut ode = Dopri5::new(2, tight());
    let mut x = [h0, 0.0];
    let mut t = 0.0;
    let mut v = (2.0 * g * h0).sqrt();
    let mut exact = (2.0 * h0 / g).sqrt();
    for _ in 0..6 {
        let (te, out) = ode
            .integrate(
                &mut f,
                t,
                &mut x,
                100.0,
                Some(&mut Height),
                &mut |_: &DenseStep| true,
            )
            .unwrap();
        assert!(matches!(out, Outcome::Event { .. }));
        assert!((te - exact).abs() < 1e-9, "{te} vs {exact}");
        assert!((x[1] + v).abs() < 1e-8);
        // Impact: reverse and scale the velocity, leave the ground.
        x[0] = 0.0;
        x[1] *= -e;
        v *= e;
        exact += 2.0 * v / g;
        t = te;
    }
}

struct Sine;
impl Event for Sine {
    fn value(&mut self, t: f64, _x: &[f64]) -> f64 {
        (50.0 * t).sin() + 0.2
    }
}

#[test]
fn the_first_of_several_crossings_in_a_step_is_found() {
    let mut f = |_t: f64, _x: &[f64], dx: &mut [f64]| -> Result<(), String> {
        dx[0] = 0.0;
        Ok(())
    };
    let mut ode = Dopri5::new(
        1,
        Tolerances {
            h_max: 0.2,
            ..Tolerances::default()
        },
    );
    let mut x = [0.0];
    // The first step spans [0, 0.2], which holds falling crossings at 0.067 and 0.193.
    ode.h = 0.2;
    let (te, _) = ode
        .integrate(
            &mut f,
            0.0,
            &mut x,
            1.0,
            Some(&mut Sine),
            &mut |_: &DenseStep| true,
        )
        .unwrap();
    let exact = (std::f64::consts::PI + (0.2f64).asin()) / 50.0;
    assert!((te - exact).abs() < 1e-10, "{te} vs {exact}");
    assert_eq!(ode.accepted, 1, "one large step held several crossings");
}

struct Filtered;
impl Event for Filtered {
    fn value(&mut self, _t: f64, x: &[f64]) -> f64 {
        x[0]
    }
    fn accept(&mut self, t: f64, _x: &[f64]) -> bool {
        t > 2.0
    }
}

#[test]
fn rejected_crossings_are_passed_over() {
    let w = 2.5;
    let mut f = oscillator(w);
    let mut ode = Dopri5::new(2, tight());
    let mut x = [1.0, 0.0];
    let (te, _) = ode
        .integrate(
            &mut f,
            0.0,
            &mut x,
            100.0,
            Some(&mut Filtered),
            &mut |_: &DenseStep| true,
        )
        .unwrap();
    let exact = std::f64::consts::PI / (2.0 * w) + 2.0 * std::f64::consts::PI / w;
    assert!((te - exact).abs() < 1e-9, "{te} vs {exact}");
}

#[test]
fn failures_are_reported_not_hidden() {
    let mut nan = |t: f64, _x: &[f64], dx: &mut [f64]| -> Result<(), String> {
        dx[0] = if t > 0.5 { f64::NAN } else { 1.0 };
        Ok(())
    };
    let mut ode = Dopri5::new(1, Tolerances::default());
    let e = ode
        .integrate(
            &mut nan,
            0.0,
            &mut [0.0],
            1.0,
            None::<&mut Height>,
            &mut |_: &DenseStep| true,
        )
        .unwrap_err();
    assert!(
        matches!(
            e,
            OdeError::NonFinite { .. } | OdeError::StepTooSmall { .. }
        ),
        "{e}"
    );
    let mut fail = |t: f64, _x: &[f64], _dx: &mut [f64]| -> Result<(), String> {
        if t > 0.25 {
            Err("mass matrix not positive definite".to_string())
        } else {
            Ok(())
        }
    };
    let mut ode = Dopri5::new(1, Tolerances::default());
    let e = ode
        .integrate(
            &mut fail,
            0.0,
            &mut [0.0],
            1.0,
            None::<&mut Height>,
            &mut |_: &DenseStep| true,
        )
        .unwrap_err();
    assert!(
        matches!(&e, OdeError::Rhs { t, reason } if *t > 0.25 && reason == "mass matrix not positive definite"),
        "{e:?}"
    );
}
