//! `[plant]`: which plant a scenario runs on — the paper's pinned model (the default) or the
//! floating plant on real ground (issue 29), driven by the controller component as a robot's
//! computer drives a robot.
//!
//! ```toml
//! [plant]
//! kind = "floating"          # "pinned" (default) | "floating"
//! dt = 0.0005                # the step, s (default: 0.5 ms for mujoco, 0.1 ms for compliant)
//! method = "rk4"             # "rk4" | "semi_implicit_euler" (MuJoCo's)
//! impact = "hold"            # the observer at an impact: "hold" | "jump" (rigid's default)
//! [plant.contact]
//! law = "mujoco"             # MuJoCo's soft contact | "compliant" (Hunt–Crossley, LuGre)
//! solref = [0.02, 1.0]
//! ```
//!
//! The controller runs every step, or at `controller.rate` (Hz) with its torques held.

use super::plant::{PlantImpact, PlantKind};
use super::{ScenarioError, Seg};
use crate::disturbance::Disturbance;
use crate::gait::analyze;
use crate::model::Model;
use crate::plant::{walk, Experiment, FloatingError, FloatingRun, Ground, GroundSpec};
use crate::runtime::{ControllerOptions, HzdController, ImpactChoice};
use crate::sim::{RunStats, RunSummary};

/// A scenario run on the floating plant.
#[derive(Debug, Clone)]
pub struct FloatingScenarioRun<const N: usize> {
    /// The statistics `summary.json` and a sweep's row report, as for a pinned run.
    pub stats: RunStats,
    /// The run.
    pub run: FloatingRun<N>,
    /// The ground it ran on.
    pub ground: Ground,
    /// Where the gait came from.
    pub gait_path: String,
    /// The zero dynamics' speed, m/s, when the run starts on the orbit.
    pub predicted_speed: Option<f64>,
}

impl super::Scenario {
    /// Whether the scenario runs on the floating plant.
    pub fn is_floating(&self) -> bool {
        self.file.plant.kind == PlantKind::Floating
    }

    /// The ground of `[plant]` for model `m`, checked; the settings a pinned plant would
    /// ignore are refused for it, and the pinned loop's settings for a floating one.
    pub(super) fn check_plant<const N: usize>(
        &self,
        m: &Model<N>,
    ) -> Result<Option<Ground>, ScenarioError> {
        use Seg::*;
        let p = &self.file.plant;
        if p.kind == PlantKind::Pinned {
            let given = [
                ("contact", p.contact.is_some()),
                ("dt", p.dt.is_some()),
                ("method", p.method.is_some()),
                ("impact", p.impact.is_some()),
            ];
            self.refuse_given(
                "plant",
                &given,
                "is a setting of the floating plant: give plant.kind = \"floating\" too",
            )?;
            return Ok(None);
        }
        let f = &self.file;
        let unsupported: [(&[Seg], bool, &str); 6] = [
            (&[Key("mismatch")], !f.mismatch.is_empty(), "model mismatch"),
            (&[Key("noise")], f.noise.is_some(), "sensor noise"),
            (&[Key("controller"), Key("delay")], f.controller.delay != 0, "a controller delay"),
            (&[Key("controller"), Key("quantization")], f.controller.quantization.is_some(), "encoder quantisation"),
            (&[Key("controller"), Key("motor_lag")], f.controller.motor_lag.is_some(), "a motor lag"),
            (&[Key("controller"), Key("impact")], f.controller.impact.is_some(), "impact detection by the sampled loop (the floating plant's controller sees the swing foot's force)"),
        ];
        for (at, given, what) in unsupported {
            if given {
                return Err(self.error(
                    at,
                    format!("{what} is not supported on the floating plant yet"),
                ));
            }
        }
        if f.integrator != super::IntegratorSection::default() {
            return Err(self.error(
                &[Key("integrator")],
                "sets the pinned model's integrator: the floating plant's are plant.dt and plant.method",
            ));
        }
        let dt = p.dt.unwrap_or(p.contact.unwrap_or_default().default_dt());
        let spec = GroundSpec {
            contact: p.contact.unwrap_or_default(),
            dt: Some(dt),
            control_period: Some(f.controller.rate.map_or(dt, |r| 1.0 / r)),
            method: p.method.unwrap_or_default(),
        };
        let ground = spec.ground(m.mu).map_err(|e| {
            let at: &[Seg] = match &e {
                FloatingError::Contact(_) => &[Key("plant"), Key("contact")],
                FloatingError::Step(_) => &[Key("plant"), Key("dt")],
                FloatingError::RigidMethod => &[Key("plant"), Key("method")],
                FloatingError::Period(_) => &[Key("controller"), Key("rate")],
                _ => &[Key("plant")],
            };
            self.error(at, e.to_string())
        })?;
        Ok(Some(ground))
    }

    /// Everything a floating scenario needs checked before it runs: the ground, the
    /// controller component's options with the gait, the disturbances the plant can apply.
    pub(super) fn check_floating<const N: usize>(&self, m: &Model<N>) -> Result<(), ScenarioError> {
        use Seg::*;
        if self.check_plant(m)?.is_none() {
            return Ok(());
        }
        let (gait, _) = self.gait(m)?;
        self.component_options()
            .build(m, &gait)
            .map_err(|e| self.error(&[Key("observer")], e.to_string()))?;
        let disturbances: Vec<Disturbance<N>> = self.disturbances(m)?;
        crate::plant::check_disturbances(&disturbances).map_err(|e| match e {
            FloatingError::Disturbance { index, why } => {
                self.error(&[Key("disturbance"), Index(index)], why)
            }
            e => self.error(&[Key("disturbance")], e.to_string()),
        })
    }

    /// The controller component's options from `[controller]`, `[observer]` and `plant.impact`.
    fn component_options(&self) -> ControllerOptions {
        let f = &self.file;
        ControllerOptions {
            eps_c: f.controller.eps_c,
            saturate: crate::runtime::Saturate::Model(f.controller.saturate),
            observer: f.observer.kind.clone(),
            discretization: f.observer.discretization.unwrap_or_default(),
            impact: match f.plant.impact.unwrap_or(match f.plant.contact {
                // An instantaneous impact: the paper's jump map.
                Some(crate::plant::ContactSpec::Rigid { .. }) => PlantImpact::Jump,
                _ => PlantImpact::Hold,
            }) {
                PlantImpact::Hold => ImpactChoice::Hold,
                PlantImpact::Jump => ImpactChoice::Jump,
            },
            observer_settings: f.observer.settings.clone(),
            ..ControllerOptions::default()
        }
    }

    /// Run on the floating plant (the scenario must be [`Scenario::is_floating`]) on model `m`
    /// (which must be [`Scenario::model`]).
    ///
    /// [`Scenario::is_floating`]: super::Scenario::is_floating
    /// [`Scenario::model`]: super::Scenario::model
    pub fn run_floating<const N: usize>(
        &self,
        m: &Model<N>,
    ) -> Result<FloatingScenarioRun<N>, ScenarioError> {
        use Seg::*;
        let ground = self
            .check_plant(m)?
            .ok_or_else(|| self.error(&[Key("plant"), Key("kind")], "is not \"floating\""))?;
        let (gait, gait_path) = self.gait(m)?;
        let zd = analyze(m, &gait, 0.0)
            .map_err(|e| self.error(&[Key("gait"), Key("file")], e.to_string()))?;
        let (q0, qd0) = self.start(m, &zd, &gait_path)?;
        let disturbances: Vec<Disturbance<N>> = self.disturbances(m)?;
        let mut controller: HzdController<N> = self
            .component_options()
            .build(m, &gait)
            .map_err(|e| self.error(&[Key("observer")], e.to_string()))?
            .with_disturbances(&disturbances);
        let experiment = Experiment {
            step_time: if zd.exists {
                zd.step_time
            } else {
                f64::INFINITY
            },
            duration: self.file.duration,
            disturbances: &disturbances,
            output_rate: self.file.output.rate,
        };
        let run =
            walk(m, &mut controller, &q0, &qd0, &ground, &experiment).map_err(|e| match e {
                FloatingError::Disturbance { index, why } => {
                    self.error(&[Key("disturbance"), Index(index)], why)
                }
                FloatingError::Below(..) => self.error(&[Key("initial")], e.to_string()),
                e => self.error(&[Key("plant")], e.to_string()),
            })?;
        let stats = RunStats {
            name: self.name(),
            run: RunSummary {
                fell: run.fell,
                fall_time: run.fell.then_some(run.time),
                fall_kind: run.fall.as_ref().map(|f| f.kind()),
                fall_reason: run.why.clone(),
                steps: run.steps,
                distance: run.distance,
                average_speed: if run.time > 0.0 {
                    run.distance / run.time
                } else {
                    0.0
                },
                simulated_time: run.time,
                rhs_evaluations: run.evaluations,
            },
            peak_torque_norm: run.peak_torque_norm,
            rms_output_norm: run.rms_output_norm,
            rms_ed_during_push: run.rms_ed_during_push,
        };
        Ok(FloatingScenarioRun {
            stats,
            run,
            ground,
            gait_path,
            predicted_speed: zd.exists.then_some(zd.speed),
        })
    }

    /// The statistics of a run of this scenario on model `m`, on whichever plant it names.
    pub fn run_stats<const N: usize>(&self, m: &Model<N>) -> Result<RunStats, ScenarioError> {
        if self.is_floating() {
            Ok(self.run_floating(m)?.stats)
        } else {
            Ok(self.run(m)?.stats)
        }
    }
}

impl<const N: usize> FloatingScenarioRun<N> {
    /// The content of `summary.json` for this run of `sc` on `model`.
    pub fn summary(
        &self,
        sc: &super::Scenario,
        model: &Model<N>,
        compute_seconds: f64,
    ) -> serde_json::Value {
        serde_json::json!({
            "scenario": sc.name(),
            "file": sc.path,
            "model": model.name,
            "gait": self.gait_path,
            "plant": "floating",
            "predicted_speed": self.predicted_speed,
            "run": self.stats,
            "max_depth": self.run.max_depth,
            "slip_time": self.run.slip_time,
            "push_window": self.run.push_window,
            "settings": sc.file_resolved(),
            "compute_seconds": compute_seconds,
        })
    }
}
