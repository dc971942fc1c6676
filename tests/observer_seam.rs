//! The observer interface from outside the crate: an observer written here — a first-order
//! filter of the inverse-dynamics residual, `τ d/dt d̂ = M q̈ + h − B u − d̂` (the disturbance
//! the measured motion implies, low-passed; at a sample, `M Δq̇/h` for `M q̈`), its estimate kept
//! through an impact — runs through a scenario, the simulator (continuous and on a 1 kHz
//! clock) and the controller component, with nothing in `src/` changed; registered by name
//! (`observer::register`), scenario files and the component's options (so Python and C) take
//! it as they take `"hybrid"`.

mod common;
use common::*;
use hzd_ndob::disturbance::Disturbance;
use hzd_ndob::model::*;
use hzd_ndob::observer::{
    register, Discretization, FlowInput, FlowObserver, ImpactContext, ObserverConfig,
    ObserverError, ObserverFamily, SampleTerms, SampledObserver,
};
use hzd_ndob::runtime::{AnyController, ControllerOptions};
use hzd_ndob::runtime::{ControllerSettings, HzdController, ImpactHandling, Measurement};
use hzd_ndob::scenario::Scenario;
use hzd_ndob::sim::{Compensation, ControllerClock, ImpactDetection};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The filter's settings: its time constant, s.
#[derive(Debug, Clone, Copy)]
struct Residual {
    tau: f64,
}

impl<const N: usize> FlowObserver<N> for Residual {
    fn rates(&self, i: &FlowInput<N>, dhat: &VecN<N>) -> (VecN<N>, VecN<N>) {
        let rate = (i.m * i.qdd + i.h - i.bu - dhat) / self.tau;
        (rate, rate)
    }

    fn error_scale(&self, velocity_scale: f64) -> f64 {
        // An estimate error of ε·τ⁻¹ N·m moves q̇ by about ε·τ rad/s over the filter's time.
        velocity_scale / self.tau
    }

    fn jump(&mut self, ctx: &mut ImpactContext<N>) -> Result<VecN<N>, DynamicsError> {
        Ok(ctx.dhat_minus)
    }

    fn box_clone(&self) -> Box<dyn FlowObserver<N>> {
        Box::new(*self)
    }
}

/// Its discrete form: the exact update of the filter over a period with `w` frozen.
#[derive(Debug, Clone, Copy)]
struct SampledResidual<const N: usize> {
    tau: f64,
    dhat: VecN<N>,
    prev: Option<VecN<N>>,
    before: (VecN<N>, Option<VecN<N>>),
}

impl<const N: usize> SampledObserver<N> for SampledResidual<N> {
    fn estimate(&self) -> VecN<N> {
        self.dhat
    }

    fn update(
        &mut self,
        h: f64,
        now: &SampleTerms<N>,
        bu: &VecN<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        self.before = (self.dhat, self.prev);
        if let Some(qd0) = self.prev.filter(|_| h > 0.0) {
            let w = now.h - bu + now.m * (now.qd - qd0) / h;
            self.dhat = w + (self.dhat - w) * (-h / self.tau).exp();
        }
        self.prev = Some(now.qd);
        Ok(self.dhat)
    }

    fn hold(&mut self, now: &SampleTerms<N>) {
        self.before = (self.dhat, self.prev);
        self.prev = Some(now.qd);
    }

    fn on_impact(
        &mut self,
        _ctx: &mut ImpactContext<N>,
        now: &SampleTerms<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        self.hold(now);
        Ok(self.dhat)
    }

    fn revert(&mut self) {
        (self.dhat, self.prev) = self.before;
    }

    fn box_clone(&self) -> Box<dyn SampledObserver<N>> {
        Box::new(*self)
    }
}

impl<const N: usize> ObserverFamily<N> for Residual {
    fn name(&self) -> &str {
        "residual filter"
    }

    fn flow(&self, _: &Model<N>, _: &[Disturbance<N>], _: f64) -> Option<Box<dyn FlowObserver<N>>> {
        Some(Box::new(*self))
    }

    fn sampled(
        &self,
        _: &Model<N>,
        _: &[Disturbance<N>],
        _: Discretization,
    ) -> Box<dyn SampledObserver<N>> {
        let zero = VecN::<N>::zeros();
        Box::new(SampledResidual {
            tau: self.tau,
            dhat: zero,
            prev: None,
            before: (zero, None),
        })
    }
}

/// The paper's push scenario with the nominal controller, run with `compensation` in place of
/// its own, optionally on a 1 kHz clock: `(fell, RMS ‖e_d‖ during the push, steps)`.
fn paper_push(compensation: Option<Compensation<5>>, clock: bool) -> (bool, f64, usize) {
    let path = format!(
        "{}/examples/scenarios/paper-nominal-push.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let sc = Scenario::parse(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
    let m = rabbit();
    let mut b = sc.build(&m).unwrap();
    if let Some(c) = compensation {
        b.cfg.compensation = c;
    }
    if clock {
        b.cfg.clock = Some(ControllerClock {
            rate: 1000.0,
            delay: 0,
            quantization: None,
            impact: ImpactDetection::NextSample,
            discretization: Discretization::Exact,
            motor_lag: None,
        });
    }
    let r = sc.run_built(&m, b);
    (r.result.fell, r.stats.rms_ed_during_push, r.stats.run.steps)
}

/// Through a scenario and the simulator: the nominal controller stops walking under the
/// paper's push; with the residual filter (τ = 20 ms) in its place the robot walks the 15 s,
/// in continuous time and on a 1 kHz clock, its estimate within a few N·m of the push's d.
#[test]
fn an_observer_written_outside_the_crate_runs_in_the_simulator() {
    let (fell, ed_nominal, _) = paper_push(None, false);
    assert!(fell, "the nominal controller stops walking under the push");
    for clock in [false, true] {
        let family: Arc<dyn ObserverFamily<5>> = Arc::new(Residual { tau: 0.02 });
        let (fell, ed, steps) = paper_push(Some(Compensation::Observer(family)), clock);
        eprintln!("residual filter, clock {clock}: fell {fell}, {steps} steps, RMS ‖e_d‖ {ed:.3} (nominal {ed_nominal:.3})");
        assert!(!fell, "clock {clock}: the residual filter walks the push");
        assert!(steps > 20, "clock {clock}: {steps} steps");
        assert!(
            ed < 0.2 * ed_nominal,
            "clock {clock}: RMS ‖e_d‖ {ed} against {ed_nominal}"
        );
    }
}

/// Through the component: `with_observer` puts the residual filter in place of the NDOB; on a
/// robot held still under a constant load the estimate converges to the load `G − B u` (the
/// residual at rest), a refused sample leaves it as it was, and a reset starts it afresh.
#[test]
fn an_observer_written_outside_the_crate_runs_in_the_component() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = hzd_ndob::gait::analyze(&m, &g, 0.0).unwrap();
    let (q0, _) = zd.orbit_start();
    let family = Residual { tau: 0.02 };
    let observer = family.sampled(&m, &[], Discretization::Exact);
    let nominal = ControllerSettings::nominal(0.1).unwrap();
    let mut c = HzdController::new(&m, &g, nominal.clone())
        .unwrap()
        .with_observer(observer, ImpactHandling::Jump)
        .unwrap();
    assert!(c.has_observer());
    let rest = VecN::<5>::zeros();
    let mut u = VecN::<5>::zeros();
    let gravity = {
        let mut data = Data::new(&m);
        mass_and_nonlinear_effects(&m, &mut data, &q0, &rest);
        data.h
    };
    for k in 0..400 {
        u = c
            .step(&Measurement::new(k as f64 * 1e-3, q0, rest))
            .unwrap();
    }
    // At rest the residual is G − B u with the torques commanded; the estimate follows it.
    let want = gravity - m.actuation(&u.as_slice()[..4]);
    let got = c.status().dhat;
    assert!(
        (got - want).amax() < 1e-3 * want.amax(),
        "d̂ {got} against G − Bu {want}"
    );
    // A refused sample (time going back) changes nothing.
    let before = *c.status();
    assert!(c.step(&Measurement::new(0.1, q0, rest)).is_err());
    assert_eq!(*c.status(), before);
    c.reset(hzd_ndob::runtime::Leg::First);
    c.step(&Measurement::new(0.0, q0, rest)).unwrap();
    assert_eq!(c.status().dhat, VecN::<5>::zeros());
    // The ideal compensation has no observer to replace.
    let ideal = ControllerSettings {
        ideal: true,
        ..nominal
    };
    let e = HzdController::new(&m, &g, ideal)
        .unwrap()
        .with_observer(
            family.sampled(&m, &[], Discretization::Exact),
            ImpactHandling::Jump,
        )
        .unwrap_err();
    assert!(e.to_string().contains("ideal"), "{e}");
}

/// The residual filter's settings as files and options write them: `tau`, s, in (0, 10].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct ResidualSettings {
    tau: f64,
}

impl Default for ResidualSettings {
    fn default() -> Self {
        ResidualSettings { tau: 0.02 }
    }
}

impl ObserverConfig for ResidualSettings {
    fn check(&self) -> Result<(), ObserverError> {
        if self.tau > 0.0 && self.tau <= 10.0 {
            Ok(())
        } else {
            Err(ObserverError::Setting {
                key: Some("tau".into()),
                message: format!(
                    "{} is not allowed: the filter's τ (s) must be in (0, 10]",
                    self.tau
                ),
            })
        }
    }

    fn family<const N: usize>(
        &self,
        _: &Model<N>,
        _: &hzd_ndob::gait::Gait<N>,
    ) -> Result<Arc<dyn ObserverFamily<N>>, ObserverError> {
        Ok(Arc::new(Residual { tau: self.tau }))
    }
}

/// Register the filter once for the tests of this file (they may run in any order).
fn registered() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| register::<ResidualSettings>("residual").unwrap());
}

/// By name in a scenario file: `kind = "residual"` with its `tau` runs the filter, in
/// continuous time and on a 1 kHz clock, and walks the push as the hand-built run above does;
/// its settings are read and checked by it, at their line.
#[test]
fn a_registered_observer_is_named_in_scenario_files() {
    registered();
    let m = rabbit();
    for controller in [
        "[controller]\neps_c = 0.1",
        "[controller]\neps_c = 0.1\nrate = 1000.0",
    ] {
        let text = paper_file_with("[observer]\nkind = \"residual\"\ntau = 0.02", controller);
        let sc = Scenario::parse(&text, "residual.toml").unwrap();
        let run = sc.run(&m).unwrap();
        eprintln!(
            "{controller:?}: fell {}, {} steps, RMS ‖e_d‖ {:.3}",
            run.result.fell, run.stats.run.steps, run.stats.rms_ed_during_push
        );
        assert!(
            !run.result.fell,
            "{controller}: the residual filter walks the push"
        );
        assert!(
            run.stats.rms_ed_during_push < 1.0,
            "{}",
            run.stats.rms_ed_during_push
        );
    }
    for (observer, key, says) in [
        (
            "kind = \"residual\"\ntau = -1.0",
            "observer.tau",
            "must be in (0, 10]",
        ),
        (
            "kind = \"residual\"\neps = 0.1",
            "observer.eps",
            "it is one of \"hybrid\"",
        ),
        ("kind = \"residul\"", "observer.kind", "\"residual\""),
    ] {
        let text = paper_file_with(
            &format!("[observer]\n{observer}"),
            "[controller]\neps_c = 0.1",
        );
        let e = Scenario::parse(&text, "residual.toml").unwrap_err();
        let line = text
            .lines()
            .position(|l| l.starts_with(&format!("{} =", &key[9..])))
            .unwrap()
            + 1;
        match &e {
            hzd_ndob::scenario::ScenarioError::At {
                key: k,
                line: l,
                message,
                ..
            } => {
                assert_eq!((k.as_str(), *l), (key, line), "{e}");
                assert!(message.contains(says), "{e}");
            }
            e => panic!("{e:?}"),
        }
    }
}

/// By name in the component's options (the text Python and C pass): `observer = "residual"`
/// with `tau` builds the component with the filter, which at rest converges to the load as
/// the component built by hand does; a wrong setting is refused naming it.
#[test]
fn a_registered_observer_is_named_in_the_component_options() {
    registered();
    let opts = ControllerOptions::parse("observer = \"residual\"\ntau = 0.02").unwrap();
    let mut any = AnyController::build("rabbit", "rabbit", &opts).unwrap();
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = hzd_ndob::gait::analyze(&m, &g, 0.0).unwrap();
    let (q0, _) = zd.orbit_start();
    let mut by_hand = HzdController::new(&m, &g, ControllerSettings::nominal(0.1).unwrap())
        .unwrap()
        .with_observer(
            Residual { tau: 0.02 }.sampled(&m, &[], Discretization::Exact),
            ImpactHandling::Jump,
        )
        .unwrap();
    let rest = [0.0; 5];
    let mut u = [0.0; 4];
    for k in 0..300 {
        let t = k as f64 * 1e-3;
        any.step_slices(t, q0.as_slice(), &rest, false, None, None, &mut u)
            .unwrap();
        let v = by_hand
            .step(&Measurement::new(t, q0, VecN::<5>::zeros()))
            .unwrap();
        assert_eq!(&u[..], &v.as_slice()[..4], "sample {k}");
    }
    for (text, says) in [
        (
            "observer = \"residual\"\ntau = 20.0",
            "tau: 20 is not allowed",
        ),
        ("observer = \"residual\"\ntua = 0.02", "unknown field `tua`"),
    ] {
        let e = ControllerOptions::parse(text).unwrap_err().to_string();
        assert!(e.contains(says), "{text}: {e}");
    }
}

/// A name is a name: the ones taken, `none`, `ideal` and anything not a plain word are refused.
#[test]
fn observer_names_are_plain_and_unique() {
    registered();
    for name in ["hybrid", "residual", "none", "ideal"] {
        let e = register::<ResidualSettings>(name).unwrap_err();
        assert!(e.to_string().contains("taken"), "{name}: {e}");
    }
    for name in ["", "a b", "../x", "x\ny", &"x".repeat(65)] {
        let e = register::<ResidualSettings>(name).unwrap_err();
        assert!(e.to_string().contains("plain word"), "{name:?}: {e}");
    }
    let names = hzd_ndob::observer::observer_names();
    assert_eq!(&names[..2], ["hybrid", "standard"]);
    assert!(names.contains(&"residual".to_string()));
}
