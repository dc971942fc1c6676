//! The component for callers that learn the robot's size at run time (Python, C): built from
//! a model and a gait by name or path and options as TOML text, stepped with slices.

use super::{
    ControllerSettings, HoldRule, HzdController, ImpactHandling, Labelling, Leg, Measurement,
    ObserverSettings, RuntimeError, SwitchRule,
};
use crate::control::Controller;
use crate::model::{AnyModel, Model, VecN};
use crate::observer::{nu2_over_gait, Discretization, JumpMap, Ndob};
use serde::Deserialize;

/// The component's options, as a TOML table (every key optional; an unknown key is an error
/// naming it):
///
/// ```toml
/// eps_c = 0.1                 # output time constant, s
/// saturate = false            # clamp the torques to the model's limits
/// observer = "hybrid"         # "hybrid" (the NDOB) or "none" (the nominal controller)
/// eps = 0.1                   # the NDOB's ε
/// jump = "paper"              # the jump map at a switch: "paper" (29) or "continuous"
/// discretization = "exact"    # "exact", "backward_euler" or "euler"
/// impact = "jump"             # "jump" (the map, then on) or "hold" (frozen until settled)
/// hold_max_time = 0.03        # s
/// hold_foot_speed = 0.05      # m/s
/// hold_unload_force = 1.0     # N
/// switch = "signal"           # "signal" (the caller's touchdown) or "foot_height"
/// switch_height = 0.0         # m, with "foot_height"
/// switch_min_phase = 0.5      # with "foot_height"
/// initial_stance = "first"    # "first" or "second"
/// labelling = "fixed"         # "fixed" (the component relabels) or "stance" (the caller does)
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerOptions {
    /// Output time constant ε_c, s.
    pub eps_c: f64,
    /// Clamp the torques to the model's limits.
    pub saturate: bool,
    /// `"hybrid"` or `"none"`.
    pub observer: String,
    /// The NDOB's ε.
    pub eps: f64,
    /// `"paper"` or `"continuous"`.
    pub jump: String,
    /// `"exact"`, `"backward_euler"` or `"euler"`.
    pub discretization: Discretization,
    /// `"jump"` or `"hold"`.
    pub impact: String,
    /// [`HoldRule::max_time`], s.
    pub hold_max_time: f64,
    /// [`HoldRule::foot_speed`], m/s.
    pub hold_foot_speed: f64,
    /// [`HoldRule::unload_force`], N.
    pub hold_unload_force: f64,
    /// `"signal"` or `"foot_height"`.
    pub switch: String,
    /// With `"foot_height"`: the height that counts as contact, m.
    pub switch_height: f64,
    /// With `"foot_height"`: the phase before which no touch-down is detected.
    pub switch_min_phase: f64,
    /// The leg in stance at the first call.
    pub initial_stance: Leg,
    /// The caller's coordinates ([`Labelling`]).
    pub labelling: Labelling,
}

impl Default for ControllerOptions {
    fn default() -> Self {
        let h = HoldRule::default();
        ControllerOptions {
            eps_c: 0.1,
            saturate: false,
            observer: "hybrid".into(),
            eps: 0.1,
            jump: "paper".into(),
            discretization: Discretization::Exact,
            impact: "jump".into(),
            hold_max_time: h.max_time,
            hold_foot_speed: h.foot_speed,
            hold_unload_force: h.unload_force,
            switch: "signal".into(),
            switch_height: 0.0,
            switch_min_phase: 0.5,
            initial_stance: Leg::First,
            labelling: Labelling::Fixed,
        }
    }
}

fn choice<T: Copy>(key: &str, v: &str, options: &[(&str, T)]) -> Result<T, RuntimeError> {
    options
        .iter()
        .find(|(name, _)| *name == v)
        .map(|(_, t)| *t)
        .ok_or_else(|| {
            let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
            RuntimeError::Setting(format!("{key} = \"{v}\": expected one of {names:?}"))
        })
}

impl ControllerOptions {
    /// Parse the options' TOML text (empty: the defaults).
    pub fn parse(text: &str) -> Result<Self, RuntimeError> {
        toml::from_str(text).map_err(|e| RuntimeError::Setting(format!("options: {}", e.message())))
    }

    /// The settings for `model` and `gait` (ν2 from the gait, as the simulator takes it).
    pub fn settings<const N: usize>(
        &self,
        model: &Model<N>,
        gait: &crate::gait::Gait<N>,
    ) -> Result<ControllerSettings, RuntimeError> {
        let mut controller = Controller::from_time_constant(self.eps_c)?;
        controller.saturate = self.saturate;
        let observer = match choice(
            "observer",
            &self.observer,
            &[("hybrid", true), ("none", false)],
        )? {
            false => None,
            true => Some(ObserverSettings {
                ndob: Ndob::new(
                    self.eps,
                    nu2_over_gait(model, gait),
                    choice(
                        "jump",
                        &self.jump,
                        &[
                            ("paper", JumpMap::Paper),
                            ("continuous", JumpMap::Continuous),
                        ],
                    )?,
                )?,
                discretization: self.discretization,
                impact: match choice("impact", &self.impact, &[("jump", false), ("hold", true)])? {
                    false => ImpactHandling::Jump,
                    true => ImpactHandling::Hold(HoldRule {
                        max_time: self.hold_max_time,
                        foot_speed: self.hold_foot_speed,
                        unload_force: self.hold_unload_force,
                    }),
                },
            }),
        };
        let switch = match choice(
            "switch",
            &self.switch,
            &[("signal", false), ("foot_height", true)],
        )? {
            false => SwitchRule::Signal,
            true => SwitchRule::FootHeight {
                height: self.switch_height,
                min_phase: self.switch_min_phase,
            },
        };
        Ok(ControllerSettings {
            controller,
            observer,
            switch,
            initial_stance: self.initial_stance,
            labelling: self.labelling,
            ideal: false,
        })
    }
}

/// An [`HzdController`] of any supported size.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum AnyController {
    /// Two joints.
    N2(HzdController<2>),
    /// Three joints.
    N3(HzdController<3>),
    /// Four joints.
    N4(HzdController<4>),
    /// Five joints.
    N5(HzdController<5>),
    /// Six joints.
    N6(HzdController<6>),
    /// Seven joints.
    N7(HzdController<7>),
}

macro_rules! with_controller {
    ($any:expr, $c:ident => $body:expr) => {
        match $any {
            AnyController::N2($c) => $body,
            AnyController::N3($c) => $body,
            AnyController::N4($c) => $body,
            AnyController::N5($c) => $body,
            AnyController::N6($c) => $body,
            AnyController::N7($c) => $body,
        }
    };
}

/// What a call reports besides the torques, for any size.
#[derive(Debug, Clone, PartialEq)]
pub struct AnyStatus {
    /// The leg in stance.
    pub stance: Leg,
    /// The stance leg changed at this call.
    pub switched: bool,
    /// The estimate is held.
    pub holding: bool,
    /// The phase variable θ, rad.
    pub theta: f64,
    /// The gait phase s.
    pub s: f64,
    /// The estimate d̂ (N entries, the stance leg's coordinates).
    pub dhat: Vec<f64>,
    /// The outputs y (N − 1 entries), rad.
    pub y: Vec<f64>,
}

impl AnyController {
    /// The component for a model and a gait (built-in names or files) with `options`.
    pub fn build(
        model: &str,
        gait: &str,
        options: &ControllerOptions,
    ) -> Result<Self, RuntimeError> {
        let m = AnyModel::load(model).map_err(|e| RuntimeError::Load(e.to_string()))?;
        macro_rules! one {
            ($m:expr, $variant:ident) => {{
                let (file, path) = crate::gait::builtin::load(gait, gait)
                    .map_err(|e| RuntimeError::Load(e.to_string()))?;
                let g = file
                    .to_gait($m, &path)
                    .map_err(|e| RuntimeError::Load(e.to_string()))?;
                let s = options.settings($m, &g)?;
                AnyController::$variant(HzdController::new($m, &g, s)?)
            }};
        }
        Ok(match &m {
            AnyModel::N2(m) => one!(m, N2),
            AnyModel::N3(m) => one!(m, N3),
            AnyModel::N4(m) => one!(m, N4),
            AnyModel::N5(m) => one!(m, N5),
            AnyModel::N6(m) => one!(m, N6),
            AnyModel::N7(m) => one!(m, N7),
        })
    }

    /// The number of joints N (the state has N entries, the torques N − 1).
    pub fn nq(&self) -> usize {
        with_controller!(self, c => c.model().joint_names.len())
    }

    /// One control sample ([`HzdController::step`]) with the state as slices of N entries
    /// and the N − 1 torques written to `u`.
    #[allow(clippy::too_many_arguments)]
    pub fn step_slices(
        &mut self,
        t: f64,
        q: &[f64],
        qd: &[f64],
        touchdown: bool,
        foot_speed: Option<[f64; 2]>,
        normal_force: Option<[f64; 2]>,
        u: &mut [f64],
    ) -> Result<(), RuntimeError> {
        let n = self.nq();
        for (what, len, want) in [
            ("q", q.len(), n),
            ("qd", qd.len(), n),
            ("u", u.len(), n - 1),
        ] {
            if len != want {
                return Err(RuntimeError::WrongSize {
                    what,
                    expected: want,
                    got: len,
                });
            }
        }
        with_controller!(self, c => {
            let meas = Measurement {
                t,
                q: VecN::from_column_slice(q),
                qd: VecN::from_column_slice(qd),
                touchdown,
                foot_speed,
                normal_force,
                applied: None,
                disturbance: None,
            };
            let out = c.step(&meas)?;
            u.copy_from_slice(&out.as_slice()[..n - 1]);
            Ok(())
        })
    }

    /// What the last call did.
    pub fn status(&self) -> AnyStatus {
        with_controller!(self, c => {
            let s = c.status();
            AnyStatus {
                stance: s.stance,
                switched: s.switched,
                holding: s.holding,
                theta: s.theta,
                s: s.s,
                dhat: s.dhat.as_slice().to_vec(),
                y: s.y.as_slice()[..s.y.len() - 1].to_vec(),
            }
        })
    }

    /// The last call's stance leg, whether it switched and holds, θ and s ([`AnyStatus`]
    /// without the estimate; allocates nothing).
    pub fn status_flags(&self) -> (Leg, bool, bool, f64, f64) {
        with_controller!(self, c => {
            let s = c.status();
            (s.stance, s.switched, s.holding, s.theta, s.s)
        })
    }

    /// The estimate d̂ of the last call into `out` (N entries, the stance leg's coordinates).
    pub fn dhat_into(&self, out: &mut [f64]) -> Result<(), RuntimeError> {
        let n = self.nq();
        if out.len() != n {
            return Err(RuntimeError::WrongSize {
                what: "dhat",
                expected: n,
                got: out.len(),
            });
        }
        with_controller!(self, c => out.copy_from_slice(c.status().dhat.as_slice()));
        Ok(())
    }

    /// Start afresh with `stance` in stance.
    pub fn reset(&mut self, stance: Leg) {
        with_controller!(self, c => c.reset(stance))
    }
}
