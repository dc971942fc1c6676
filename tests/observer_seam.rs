//! The observer interface from outside the crate: an observer written here — a first-order
//! filter of the inverse-dynamics residual, `τ d/dt d̂ = M q̈ + h − B u − d̂` (the disturbance
//! the measured motion implies, low-passed; at a sample, `M Δq̇/h` for `M q̈`), its estimate kept
//! through an impact — runs through a scenario, the simulator (continuous and on a 1 kHz
//! clock) and the controller component, with nothing in `src/` changed.

mod common;
use common::*;
use hzd_ndob::disturbance::Disturbance;
use hzd_ndob::model::*;
use hzd_ndob::observer::{
    Discretization, FlowInput, FlowObserver, ImpactContext, ObserverFamily, SampleTerms,
    SampledObserver,
};
use hzd_ndob::runtime::{ControllerSettings, HzdController, ImpactHandling, Measurement};
use hzd_ndob::scenario::Scenario;
use hzd_ndob::sim::{Compensation, ControllerClock, ImpactDetection};
use std::sync::Arc;

/// The filter's settings: its time constant, s.
#[derive(Debug, Clone, Copy)]
struct Residual {
    tau: f64,
}

impl FlowObserver<5> for Residual {
    fn rates(&self, i: &FlowInput<5>, dhat: &VecN<5>) -> (VecN<5>, VecN<5>) {
        let rate = (i.m * i.qdd + i.h - i.bu - dhat) / self.tau;
        (rate, rate)
    }

    fn error_scale(&self, velocity_scale: f64) -> f64 {
        // An estimate error of ε·τ⁻¹ N·m moves q̇ by about ε·τ rad/s over the filter's time.
        velocity_scale / self.tau
    }

    fn jump(&mut self, ctx: &mut ImpactContext<5>) -> Result<VecN<5>, DynamicsError> {
        Ok(ctx.dhat_minus)
    }

    fn box_clone(&self) -> Box<dyn FlowObserver<5>> {
        Box::new(*self)
    }
}

/// Its discrete form: the exact update of the filter over a period with `w` frozen.
#[derive(Debug, Clone, Copy)]
struct SampledResidual {
    tau: f64,
    dhat: VecN<5>,
    prev: Option<VecN<5>>,
    before: (VecN<5>, Option<VecN<5>>),
}

impl SampledObserver<5> for SampledResidual {
    fn estimate(&self) -> VecN<5> {
        self.dhat
    }

    fn update(
        &mut self,
        h: f64,
        now: &SampleTerms<5>,
        bu: &VecN<5>,
    ) -> Result<VecN<5>, DynamicsError> {
        self.before = (self.dhat, self.prev);
        if let Some(qd0) = self.prev.filter(|_| h > 0.0) {
            let w = now.h - bu + now.m * (now.qd - qd0) / h;
            self.dhat = w + (self.dhat - w) * (-h / self.tau).exp();
        }
        self.prev = Some(now.qd);
        Ok(self.dhat)
    }

    fn hold(&mut self, now: &SampleTerms<5>) {
        self.before = (self.dhat, self.prev);
        self.prev = Some(now.qd);
    }

    fn on_impact(
        &mut self,
        _ctx: &mut ImpactContext<5>,
        now: &SampleTerms<5>,
    ) -> Result<VecN<5>, DynamicsError> {
        self.hold(now);
        Ok(self.dhat)
    }

    fn revert(&mut self) {
        (self.dhat, self.prev) = self.before;
    }

    fn box_clone(&self) -> Box<dyn SampledObserver<5>> {
        Box::new(*self)
    }
}

impl ObserverFamily<5> for Residual {
    fn name(&self) -> &str {
        "residual filter"
    }

    fn flow(&self, _: &Model<5>, _: &[Disturbance<5>], _: f64) -> Box<dyn FlowObserver<5>> {
        Box::new(*self)
    }

    fn sampled(
        &self,
        _: &Model<5>,
        _: &[Disturbance<5>],
        _: Discretization,
    ) -> Box<dyn SampledObserver<5>> {
        let zero = VecN::<5>::zeros();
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
