//! The component for callers that learn the robot's size at run time (Python, C): built from
//! a model and a gait by name or path and options as TOML text, stepped with slices.

use super::{
    ControllerSettings, HoldRule, HzdController, ImpactHandling, Labelling, Leg, Measurement,
    ObserverSettings, RuntimeError, SwitchRule,
};
use crate::control::Controller;
use crate::model::{AnyModel, Model, VecN};
use crate::observer::registry::NOT_OBSERVERS;
use crate::observer::{Discretization, ObserverError, ObserverFamily, ObserverKind};
use serde::Deserialize;
use std::sync::Arc;

/// The component's options, as a TOML table (every key optional; an unknown key is an error
/// naming it). `observer` takes the names scenario files take (`observer.kind`), and the
/// observer's own settings are the keys the component does not have (for the NDOB `eps` and
/// `jump`, whose names are the files' too):
///
/// ```toml
/// eps_c = 0.1                 # output time constant, s
/// saturate = true             # clamp the torques to the model's limits (true), to ± a
///                             # limit in N·m for every motor (a number), or not (false)
/// observer = "hybrid"         # "hybrid" (the NDOB), "standard", another registered observer,
///                             # "none" (the nominal controller) or "ideal" (the true d, given
///                             # with each measurement)
/// eps = 0.1                   # the NDOB's ε
/// jump = "paper"              # its jump map: "paper" (29), "continuous", "force_reestimate",
///                             # "paper_predicted"
/// discretization = "exact"    # "exact", "backward_euler" or "euler"
/// impact = "hold"             # "hold" (frozen until settled) or "jump" (the map, then on)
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
#[serde(default)]
pub struct ControllerOptions {
    /// Output time constant ε_c, s.
    pub eps_c: f64,
    /// Clamp the torques to the model's limits (`true`) or to ± a limit for every motor.
    pub saturate: Saturate,
    /// `"hybrid"`, `"standard"`, another registered observer, `"none"` or `"ideal"`
    /// ([`ObserverKind`]).
    pub observer: String,
    /// How the observer is discretised over the period.
    pub discretization: Discretization,
    /// What the observer does at a switch.
    pub impact: ImpactChoice,
    /// [`HoldRule::max_time`], s.
    pub hold_max_time: f64,
    /// [`HoldRule::foot_speed`], m/s.
    pub hold_foot_speed: f64,
    /// [`HoldRule::unload_force`], N.
    pub hold_unload_force: f64,
    /// When the stance leg changes.
    pub switch: SwitchChoice,
    /// With `"foot_height"`: the height that counts as contact, m.
    pub switch_height: f64,
    /// With `"foot_height"`: the phase before which no touch-down is detected.
    pub switch_min_phase: f64,
    /// The leg in stance at the first call.
    pub initial_stance: Leg,
    /// The caller's coordinates ([`Labelling`]).
    pub labelling: Labelling,
    /// The observer's settings: every other key (the NDOB's `eps`, `jump`), read by the
    /// observer `observer` names.
    #[serde(flatten)]
    pub observer_settings: toml::Table,
}

/// `saturate`: `false`, `true` (the model's limits) or one limit for every motor, N·m.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Saturate {
    /// Off, or the model's limits.
    Model(bool),
    /// ± this for every motor, N·m.
    Limit(f64),
}

/// The model's limits: a real loop's motors have them (the rigid simulator's scenarios default
/// to `controller.saturate = false`, the paper's setting).
impl Default for Saturate {
    fn default() -> Self {
        Saturate::Model(true)
    }
}

/// `impact`: what the observer does at a switch ([`ImpactHandling`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImpactChoice {
    /// Its jump map, then on: for an instantaneous (rigid) impact.
    Jump,
    /// Frozen until the impact has settled ([`HoldRule`]): the default, safe on compliant
    /// contact, where an impact lasts milliseconds and the jump map would absorb it into d̂.
    #[default]
    Hold,
}

/// `switch`: when the stance leg changes ([`SwitchRule`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SwitchChoice {
    /// The caller's touch-down signal.
    #[default]
    Signal,
    /// The swing foot's height.
    FootHeight,
}

/// The component's own keys (the others are the observer's).
const OWN_KEYS: [&str; 13] = [
    "eps_c",
    "saturate",
    "observer",
    "discretization",
    "impact",
    "hold_max_time",
    "hold_foot_speed",
    "hold_unload_force",
    "switch",
    "switch_height",
    "switch_min_phase",
    "initial_stance",
    "labelling",
];

impl Default for ControllerOptions {
    fn default() -> Self {
        let h = HoldRule::default();
        ControllerOptions {
            eps_c: 0.1,
            saturate: Saturate::default(),
            observer: "hybrid".into(),
            discretization: Discretization::Exact,
            impact: ImpactChoice::Hold,
            hold_max_time: h.max_time,
            hold_foot_speed: h.foot_speed,
            hold_unload_force: h.unload_force,
            switch: SwitchChoice::Signal,
            switch_height: 0.0,
            switch_min_phase: 0.5,
            initial_stance: Leg::First,
            labelling: Labelling::Fixed,
            observer_settings: toml::Table::new(),
        }
    }
}

impl ControllerOptions {
    /// Parse the options' TOML text (empty: the defaults), the observer's settings read and
    /// checked by it.
    pub fn parse(text: &str) -> Result<Self, RuntimeError> {
        let o: Self = toml::from_str(text)
            .map_err(|e| RuntimeError::Setting(format!("options: {}", e.message())))?;
        o.observer_kind()?;
        Ok(o)
    }

    /// `observer` with its settings, read and checked by the observer
    /// ([`ObserverKind::parse`]): the one check of the observer's settings, the same as a
    /// scenario file's.
    pub fn observer_kind(&self) -> Result<ObserverKind, RuntimeError> {
        ObserverKind::parse(&self.observer, &self.observer_settings).map_err(|e| {
            RuntimeError::Setting(match e {
                ObserverError::Unknown { name, known } => format!(
                    "observer = \"{name}\": expected one of {}",
                    known
                        .iter()
                        .map(String::as_str)
                        .chain(NOT_OBSERVERS)
                        .map(|k| format!("\"{k}\""))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                ObserverError::Setting {
                    key: Some(key),
                    message,
                } if message.starts_with("unknown field") => {
                    let why = message.split_once(": ").map_or("", |(_, w)| w);
                    format!(
                        "options: unknown field `{key}`: not an option of the component ({}); {why}",
                        OWN_KEYS.join(", "),
                    )
                }
                e => format!("options: {e}"),
            })
        })
    }

    /// What the observer does at a switch.
    fn impact_handling(&self) -> ImpactHandling {
        match self.impact {
            ImpactChoice::Jump => ImpactHandling::Jump,
            ImpactChoice::Hold => ImpactHandling::Hold(HoldRule {
                max_time: self.hold_max_time,
                foot_speed: self.hold_foot_speed,
                unload_force: self.hold_unload_force,
            }),
        }
    }

    /// The settings for `model` and `gait` (ν2 from the gait, as the simulator takes it), and
    /// the observer when it is not the NDOB (for [`HzdController::with_observer`]).
    #[allow(clippy::type_complexity)]
    pub fn settings<const N: usize>(
        &self,
        model: &Model<N>,
        gait: &crate::gait::Gait<N>,
    ) -> Result<(ControllerSettings, Option<Arc<dyn ObserverFamily<N>>>), RuntimeError> {
        let mut controller = Controller::from_time_constant(self.eps_c)?;
        match self.saturate {
            Saturate::Model(on) => controller.saturate = on,
            Saturate::Limit(l) if l.is_finite() && l > 0.0 => {
                controller.saturate = true;
                controller.limit = Some(l);
            }
            Saturate::Limit(l) => {
                return Err(RuntimeError::Setting(format!(
                    "saturate = {l}: a torque limit must be a positive number of N·m (or true: the model's limits)"
                )))
            }
        }
        let impact = self.impact_handling();
        let kind = self.observer_kind()?;
        let (observer, family) = match &kind {
            ObserverKind::None | ObserverKind::Ideal => (None, None),
            ObserverKind::Observer(c) => match c.ndob(model, gait) {
                Some(ndob) => (
                    Some(ObserverSettings {
                        ndob,
                        discretization: self.discretization,
                        impact,
                    }),
                    None,
                ),
                None => (
                    None,
                    Some(
                        c.family(model, gait)
                            .map_err(|e| RuntimeError::Setting(format!("observer: {e}")))?,
                    ),
                ),
            },
        };
        let switch = match self.switch {
            SwitchChoice::Signal => SwitchRule::Signal,
            SwitchChoice::FootHeight => SwitchRule::FootHeight {
                height: self.switch_height,
                min_phase: self.switch_min_phase,
            },
        };
        let settings = ControllerSettings {
            controller,
            observer,
            switch,
            initial_stance: self.initial_stance,
            labelling: self.labelling,
            ideal: kind == ObserverKind::Ideal,
        };
        Ok((settings, family))
    }

    /// The component for `model` and `gait` with these options.
    pub fn build<const N: usize>(
        &self,
        model: &Model<N>,
        gait: &crate::gait::Gait<N>,
    ) -> Result<HzdController<N>, RuntimeError> {
        let (settings, family) = self.settings(model, gait)?;
        let c = HzdController::new(model, gait, settings)?;
        match family {
            None => Ok(c),
            Some(f) => {
                let sampled = f.sampled(model, &[], self.discretization);
                c.with_observer(sampled, self.impact_handling())
            }
        }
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
                AnyController::$variant(
                    options
                        .build($m, &g)?
                        .with_torque_bound(super::TORQUE_SANITY),
                )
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
