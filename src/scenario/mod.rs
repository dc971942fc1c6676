//! Scenario files (TOML): one simulated experiment — robot, gait, controller, observer,
//! disturbances, initial condition, integrator and outputs — checked completely before
//! anything runs. Errors name the file, line, column and key, and say what is allowed.
//!
//! ```toml
//! name = "paper-ndob-push"
//! duration = 15.0
//! [model]
//! name = "rabbit"                  # built-in name or a model description file
//! [gait]
//! file = "rabbit"                  # built-in gait name or a gait file
//! [controller]
//! eps_c = 0.1
//! [observer]
//! kind = "hybrid"                  # none | ideal | an observer: hybrid | standard | …
//! eps = 0.1
//! jump = "paper"                   # hybrid only: paper | force_reestimate | paper_predicted
//! [[disturbance]]
//! kind = "force"
//! frame = "hip"
//! direction = [1.0, 0.0]
//! profile = { kind = "trapezoid", start = 2.0, full = 3.0, hold_end = 6.0, end = 7.0, magnitude = -10.0 }
//! ```
//!
//! See `examples/scenarios/` for every field, commented.

use crate::control::Controller;
use crate::disturbance::{Disturbance, Onset, Profile};
use crate::gait::{analyze, Gait, GaitFile, ZeroDynamics};
use crate::model::{
    forward_dynamics, forward_kinematics, frame_below_ground, swing_foot, AnyModel, Data,
    LinkScale, Model, Touchdown, VecN,
};
use crate::observer::Discretization;
use crate::sim::noise::SensorNoise;
use crate::sim::ode::Tolerances;
use crate::sim::RunStats;
use crate::sim::{
    simulate_loop, Compensation, ControllerClock, ImpactDetection, Integrator, LoopConfig,
    SimResult, SimSettings, OBSERVER_ERROR_WEIGHT,
};
use serde::{Deserialize, Serialize};
use thiserror::Error;

mod floating;
pub mod keys;
mod plant;
pub use floating::FloatingScenarioRun;
pub use plant::{PlantImpact, PlantKind, PlantSection};

/// A scenario that cannot be read, or cannot be run as written.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScenarioError {
    /// A problem at a place in the file (line and column 1-based; 0 when unknown, as in a
    /// scenario derived from another one, and then not shown).
    #[error("{path}{}: {key}: {message}", place(*.line, *.column))]
    At {
        /// The scenario file.
        path: String,
        /// Line, 1-based (0: unknown).
        line: usize,
        /// Column, 1-based (0: unknown).
        column: usize,
        /// The field, e.g. `disturbance[0].frame`.
        key: String,
        /// What is wrong, in words.
        message: String,
    },
    #[error("{path}: {message}")]
    /// A file that cannot be read.
    File {
        /// The file.
        path: String,
        /// What is wrong, in words.
        message: String,
    },
}

/// `:line:column`, or nothing when the place is unknown.
fn place(line: usize, column: usize) -> String {
    if line == 0 {
        String::new()
    } else {
        format!(":{line}:{column}")
    }
}

fn default_duration() -> f64 {
    15.0
}

/// The whole file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Used in reports and as the default output directory name.
    pub name: Option<String>,
    /// Free text, for the reader.
    pub description: Option<String>,
    /// Simulated time, s.
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// `[model]`; absent: the model the gait file records.
    #[serde(default)]
    pub model: Option<ModelSection>,
    /// `[gait]`.
    pub gait: GaitSection,
    #[serde(default)]
    /// `[controller]`.
    pub controller: ControllerSection,
    #[serde(default)]
    /// `[observer]`.
    pub observer: ObserverSection,
    #[serde(default, rename = "disturbance")]
    /// The `[[disturbance]]` entries.
    pub disturbances: Vec<DisturbanceSection>,
    /// Factors by which the simulated robot differs from the controller's model.
    #[serde(default)]
    pub mismatch: Vec<MismatchSection>,
    /// Noise on the measured joint positions and velocities.
    pub noise: Option<NoiseSection>,
    #[serde(default)]
    /// `[initial]`.
    pub initial: InitialSection,
    #[serde(default)]
    /// `[integrator]`.
    pub integrator: IntegratorSection,
    #[serde(default)]
    /// `[output]`.
    pub output: OutputSection,
    /// `[plant]`: the pinned model (default) or the floating plant on real ground.
    #[serde(default)]
    pub plant: PlantSection,
}

/// `[model]`: a built-in model name or a model description file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// A built-in model name or a model description (or URDF) file, relative to the scenario.
    pub name: String,
}

/// `[gait]`: a built-in gait name or a gait file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GaitSection {
    /// A built-in gait name or a gait file, relative to the scenario.
    pub file: String,
}

/// `[controller]`: the nominal HZD controller.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    /// Output error time constant ε_c, s (Kp = 1/ε_c², Kd = 2/ε_c).
    pub eps_c: f64,
    /// Clamp torques to the model's limits.
    pub saturate: bool,
    /// A controller clock, Hz: the controller and the observer run at its samples with the
    /// torque held between them (absent: continuous control).
    pub rate: Option<f64>,
    /// Samples between a measurement and its torque being applied (with `rate`).
    pub delay: usize,
    /// Encoder resolution of the measured joint angles, rad (with `rate`).
    pub quantization: Option<f64>,
    /// How the controller learns of an impact: `"next_sample"` (default) or `"contact_switch"`
    /// (with `rate`).
    pub impact: Option<ImpactDetection>,
    /// Time constant of a first-order motor lag, s (with `rate`).
    pub motor_lag: Option<f64>,
}

impl Default for ControllerSection {
    fn default() -> Self {
        ControllerSection {
            eps_c: 0.1,
            saturate: false,
            rate: None,
            delay: 0,
            quantization: None,
            impact: None,
            motor_lag: None,
        }
    }
}

/// The most controller samples a run may take (`controller.rate × duration`).
pub const MAX_CONTROLLER_SAMPLES: f64 = 2e7;

pub use crate::observer::ObserverKind;

/// `[observer]`: `kind` names what runs beside the nominal controller (`"none"`, `"ideal"`, or
/// an observer of [`crate::observer::registry`]: `"hybrid"`, `"standard"`, …); every other key
/// but `discretization` is that observer's setting, read and checked by it.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(default)]
pub struct ObserverSection {
    /// Which observer (or none, or ideal compensation).
    pub kind: String,
    /// With a controller clock (`controller.rate`): `"exact"` (default), `"euler"` or
    /// `"backward_euler"`.
    pub discretization: Option<Discretization>,
    /// The observer's settings (the hybrid NDOB's: `eps`, default 0.1; `jump`, default the
    /// paper's map).
    #[serde(flatten)]
    pub settings: toml::Table,
}

impl Default for ObserverSection {
    fn default() -> Self {
        ObserverSection {
            kind: "none".into(),
            discretization: None,
            settings: toml::Table::new(),
        }
    }
}

impl ObserverSection {
    /// The section choosing the observer `kind` with `settings` (serialised to its keys).
    pub fn of(kind: &str, settings: &impl Serialize) -> Self {
        ObserverSection {
            kind: kind.into(),
            discretization: None,
            settings: toml::Table::try_from(settings).unwrap_or_default(),
        }
    }

    /// This section with `kind` in place of its own, keeping the settings the new kind has
    /// (all of them for `"none"` and `"ideal"`, which read none) and the discretisation.
    pub fn with_kind(&self, kind: &str) -> Self {
        let mut settings = self.settings.clone();
        if let Some(keys) = crate::observer::registry::observer_keys(kind) {
            settings.retain(|k, _| keys.iter().any(|n| n == k));
        }
        ObserverSection {
            kind: kind.into(),
            discretization: self.discretization,
            settings,
        }
    }
}

/// What a disturbance acts on.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceKind {
    /// A force on a frame of the model, `d = Jᵀ(q) F`.
    Force,
    /// A generalised force on the joints.
    Generalised,
}

/// The scenario fields that take whole numbers, as key paths without list indices (every other
/// numeric field is a float): `disturbance[i].onset.step` and `noise.seed`. Sweeps use it to
/// set them with whole numbers from a range.
pub const INTEGER_FIELDS: &[&[&str]] = &[
    &["disturbance", "onset", "step"],
    &["noise", "seed"],
    &["controller", "delay"],
];

/// `onset = { step = k, phase = s }`: the profile's times count from step k's phase s.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OnsetSection {
    /// The step, 1 = the run's first.
    pub step: usize,
    /// The normalised gait phase s ∈ [0, 1).
    pub phase: f64,
}

/// One `[[disturbance]]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSection {
    /// A force on a frame, or a generalised force on the joints.
    pub kind: DisturbanceKind,
    /// Force: the frame it acts on.
    pub frame: Option<String>,
    /// Force: its world direction (scaled by the profile; default `[1, 0]`, horizontal).
    pub direction: Option<[f64; 2]>,
    /// Generalised: one entry per joint.
    pub vector: Option<Vec<f64>>,
    /// Its time profile.
    pub profile: Profile,
    /// Absent: the profile's times are simulation times.
    pub onset: Option<OnsetSection>,
}

/// serde default for factors.
pub(crate) fn one() -> f64 {
    1.0
}

/// One `[[mismatch]]`: the plant's link `link` (or `"all"` links) has its mass, inertia and
/// length multiplied by these factors; the controller and observer keep the model's values.
/// Several entries on the same link multiply.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MismatchSection {
    /// The link (URDF name) that differs.
    pub link: String,
    #[serde(default = "one")]
    /// Mass factor.
    pub mass: f64,
    #[serde(default = "one")]
    /// Inertia factor (about the centre of mass).
    pub inertia: f64,
    #[serde(default = "one")]
    /// Length factor (centre of mass, child joints, frames).
    pub length: f64,
}

/// One number for every joint, or one per joint.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same for every joint.
    All(f64),
    /// One per joint.
    Each(Vec<f64>),
}

impl PerJoint {
    fn values<const N: usize>(&self) -> Option<VecN<N>> {
        match self {
            PerJoint::All(v) => Some(VecN::<N>::repeat(*v)),
            PerJoint::Each(v) if v.len() == N => Some(VecN::<N>::from_column_slice(v)),
            PerJoint::Each(_) => None,
        }
    }
}

fn default_noise_rate() -> f64 {
    1000.0
}

/// `[noise]`: Gaussian sensor noise, sampled at `rate` and interpolated linearly.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NoiseSection {
    /// Standard deviation on q, rad.
    #[serde(default = "zero_per_joint")]
    pub q_std: PerJoint,
    /// Standard deviation on q̇, rad/s.
    #[serde(default = "zero_per_joint")]
    pub qd_std: PerJoint,
    #[serde(default = "default_noise_rate")]
    /// Samples per second (linear between them).
    pub rate: f64,
    /// The random seed: the same seed gives the same noise.
    pub seed: u64,
}

fn zero_per_joint() -> PerJoint {
    PerJoint::All(0.0)
}

/// How the run starts.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Default)]
#[serde(rename_all = "snake_case")]
pub enum InitialKind {
    /// On the gait's periodic orbit, just after an impact.
    #[default]
    Orbit,
    /// The orbit's start, with `speed_factor` on the velocities and offsets `dq`, `dqd`.
    Perturbed,
    /// `q` and `qd` as given.
    Explicit,
}

/// `[initial]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct InitialSection {
    /// On the orbit, perturbed from it, or explicit.
    pub kind: InitialKind,
    /// Scale of the orbit's initial phase rate.
    pub speed_factor: Option<f64>,
    /// Perturbation of q, rad.
    pub dq: Option<Vec<f64>>,
    /// Perturbation of q̇, rad/s.
    pub dqd: Option<Vec<f64>>,
    /// Explicit q, rad.
    pub q: Option<Vec<f64>>,
    /// Explicit q̇, rad/s.
    pub qd: Option<Vec<f64>>,
}

/// `[integrator]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct IntegratorSection {
    /// The integrator.
    pub method: Integrator,
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// With the ARK: the observer's error tolerance as a fraction of the velocities'.
    pub observer_error_weight: f64,
}

impl Default for IntegratorSection {
    fn default() -> Self {
        let t = Tolerances::default();
        IntegratorSection {
            method: Integrator::Auto,
            rtol: t.rtol,
            atol: t.atol,
            observer_error_weight: OBSERVER_ERROR_WEIGHT,
        }
    }
}

/// `[output]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSection {
    /// Rate of the time series, Hz.
    pub rate: f64,
    /// Write the figures (PNG + SVG).
    pub plots: bool,
    /// The animation of the run (the stick figure, the push and its estimate).
    pub animation: AnimationKind,
}

/// Which animations a run writes.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum AnimationKind {
    /// No animation.
    None,
    /// `animation.html`: a self-contained page with a player (cheap to write).
    #[default]
    Html,
    /// `animation.gif` (about a second to encode for 15 s).
    Gif,
    /// Both.
    Both,
}

impl Default for OutputSection {
    fn default() -> Self {
        OutputSection {
            rate: 200.0,
            plots: true,
            animation: AnimationKind::Html,
        }
    }
}

/// Models loaded once and shared by many scenarios (by built-in name or resolved path).
#[derive(Debug, Default)]
pub struct ModelCache {
    models: std::sync::Mutex<std::collections::HashMap<String, AnyModel>>,
    /// Gait files by name and resolved path, read once: the scenarios of a sweep all run the
    /// gait as it was when the sweep was read, whatever happens to the file meanwhile.
    gaits: std::sync::Mutex<std::collections::HashMap<(String, String), (GaitFile, String)>>,
}

impl ModelCache {
    /// The model `name` (a built-in name or a path), loaded on first use.
    pub fn get(&self, name: &str) -> Result<AnyModel, crate::model::ModelError> {
        let mut m = self.models.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(model) = m.get(name) {
            return Ok(model.clone());
        }
        let model = AnyModel::load(name)?;
        m.insert(name.to_string(), model.clone());
        Ok(model)
    }

    /// The gait file `name` (a built-in name, or the file at `resolved`), read on first use.
    pub fn gait(
        &self,
        name: &str,
        resolved: &str,
    ) -> Result<(GaitFile, String), crate::gait::GaitError> {
        let key = (name.to_string(), resolved.to_string());
        let mut g = self.gaits.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(file) = g.get(&key) {
            return Ok(file.clone());
        }
        let file = crate::gait::builtin::load(name, resolved)?;
        g.insert(key, file.clone());
        Ok(file)
    }

    /// Hold `file` as the gait `name`, a name no file has (e.g. `<design 0.9 m/s>`): a
    /// scenario of this cache that names it runs it without a file (a design's candidates).
    pub fn insert_gait(&self, name: &str, file: crate::gait::GaitFile) {
        let mut g = self.gaits.lock().unwrap_or_else(|e| e.into_inner());
        g.insert(
            (name.to_string(), name.to_string()),
            (file, name.to_string()),
        );
    }
}

/// A read and checked scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file as read.
    pub file: ScenarioFile,
    /// Where it came from (for messages).
    pub path: String,
    /// The file's text, for the line and column of messages (empty for a derived scenario).
    text: String,
    /// The file as a TOML tree, which [`Scenario::with_changes`] edits.
    table: toml::Table,
    /// The model it names, loaded once (`Some` for every parsed scenario).
    model: Option<AnyModel>,
    /// `[observer]` read and checked by the observer it names.
    observer: ObserverKind,
    /// The gait file, read once when the scenario is read (every build uses this copy).
    gait_file: Option<(GaitFile, String)>,
}

/// A key path inside a TOML file, for messages: `disturbance[1].profile.magnitude`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

/// Line and column of the deepest part of `path` present in `text` ((0, 0) if none).
pub(crate) fn locate_in(text: &str, path: &[Seg]) -> (usize, usize) {
    let Ok(doc) = toml_edit::ImDocument::parse(text) else {
        return (0, 0);
    };
    let mut item = doc.as_item();
    let mut best = None;
    for seg in path {
        let next = match seg {
            Seg::Key(k) => item.get(*k),
            Seg::Index(i) => item.get(*i),
        };
        match next {
            Some(n) => {
                item = n;
                if let Some(sp) = item.span() {
                    best = Some(sp.start);
                }
            }
            None => break,
        }
    }
    best.map_or((0, 0), |o| line_col(text, o))
}

/// Where a TOML syntax or type error is: `(line, column, key path, message)`. The key is the
/// innermost value at the error, plus the unknown key if the error names one.
pub(crate) fn toml_error_place(text: &str, e: &toml::de::Error) -> (usize, usize, String, String) {
    let offset = e.span().map(|s| s.start);
    let (line, column) = offset.map_or((0, 0), |o| line_col(text, o));
    let message = e.message().trim().replace('\n', " ");
    let mut key = offset
        .and_then(|o| key_path_at(text, o))
        .unwrap_or_default();
    if let Some(unknown) = message
        .strip_prefix("unknown field `")
        .and_then(|r| r.split('`').next())
    {
        if !key.ends_with(unknown) {
            key = if key.is_empty() {
                unknown.to_string()
            } else {
                format!("{key}.{unknown}")
            };
        }
    }
    if key.is_empty() {
        key = "(top level)".into();
    }
    (line, column, key, message)
}

fn key_string(path: &[Seg]) -> String {
    let mut s = String::new();
    for p in path {
        match p {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

pub(crate) use crate::input::line_col;

/// The dotted key path of the innermost item whose span contains byte `offset`.
fn key_path_at(text: &str, offset: usize) -> Option<String> {
    let doc = toml_edit::ImDocument::parse(text).ok()?;
    fn inside(span: Option<std::ops::Range<usize>>, o: usize) -> bool {
        span.is_some_and(|s| s.start <= o && o < s.end.max(s.start + 1))
    }
    fn step(
        name: String,
        child: &toml_edit::Item,
        key_span: Option<std::ops::Range<usize>>,
        o: usize,
        path: &mut String,
    ) -> bool {
        if inside(child.span(), o) || inside(key_span, o) {
            path.push_str(&name);
            walk(child, o, path);
            true
        } else {
            false
        }
    }
    fn walk(item: &toml_edit::Item, o: usize, path: &mut String) {
        match item {
            toml_edit::Item::Table(t) => {
                let sep = if path.is_empty() { "" } else { "." };
                for (k, v) in t.iter() {
                    let ks = t.key(k).and_then(|k| k.span());
                    if step(format!("{sep}{k}"), v, ks, o, path) {
                        return;
                    }
                }
            }
            toml_edit::Item::ArrayOfTables(a) => {
                for (i, t) in a.iter().enumerate() {
                    if inside(t.span(), o) {
                        path.push_str(&format!("[{i}]"));
                        for (k, v) in t.iter() {
                            let ks = t.key(k).and_then(|k| k.span());
                            if step(format!(".{k}"), v, ks, o, path) {
                                return;
                            }
                        }
                        return;
                    }
                }
            }
            toml_edit::Item::Value(toml_edit::Value::InlineTable(t)) => {
                for (k, v) in t.iter() {
                    if inside(v.span(), o) {
                        path.push_str(&format!(".{k}"));
                        return;
                    }
                }
            }
            _ => {}
        }
    }
    let mut path = String::new();
    walk(doc.as_item(), offset, &mut path);
    Some(path)
}

impl Scenario {
    /// Parse and check a scenario; `path` names it in messages and anchors its relative paths.
    pub fn parse(text: &str, path: &str) -> Result<Self, ScenarioError> {
        Self::parse_with(text, path, &ModelCache::default())
    }

    /// [`Scenario::parse`], taking models already loaded from `models` (many scenarios on
    /// one robot, as in a sweep, load it once).
    pub fn parse_with(text: &str, path: &str, models: &ModelCache) -> Result<Self, ScenarioError> {
        Self::parse_text(text, path, models, true)
    }

    /// A scenario from a TOML tree, checked as a file is: `path` names the file it was derived
    /// from (messages name the key, not a line, and relative paths are anchored there).
    pub fn from_table(
        table: &toml::Table,
        path: &str,
        models: &ModelCache,
    ) -> Result<Self, ScenarioError> {
        let text = toml::to_string(table).map_err(|e| ScenarioError::File {
            path: path.to_string(),
            message: e.to_string(),
        })?;
        Self::parse_text(&text, path, models, false)
    }

    /// This scenario with the fields at `changes` (key paths such as
    /// `disturbance[0].profile.magnitude`, as a sweep's axes name them) set, checked as a file
    /// is. `disturbance = []` removes the disturbances.
    pub fn with_changes(
        &self,
        changes: &[(&str, toml::Value)],
        models: &ModelCache,
    ) -> Result<Self, ScenarioError> {
        let mut t = self.table.clone();
        for (key, v) in changes {
            keys::set_key(&mut t, key, v.clone()).map_err(|e| ScenarioError::At {
                path: self.path.clone(),
                line: 0,
                column: 0,
                key: key.to_string(),
                message: e.to_string(),
            })?;
        }
        Self::from_table(&t, &self.path, models)
    }

    /// This scenario with its typed fields changed by `edit`, checked as a file is (as
    /// [`Scenario::with_changes`]: messages name the key, relative paths are anchored at this
    /// scenario's file). What `reproduce`, `push-tolerance`, `rate-study` and `simulate` derive
    /// their runs with.
    pub fn derive(
        &self,
        edit: impl FnOnce(&mut ScenarioFile),
        models: &ModelCache,
    ) -> Result<Self, ScenarioError> {
        let mut file = self.file.clone();
        edit(&mut file);
        let table = toml::Table::try_from(&file).map_err(|e| ScenarioError::File {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        Self::from_table(&table, &self.path, models)
    }

    /// The file as a TOML tree.
    pub fn table(&self) -> &toml::Table {
        &self.table
    }

    fn parse_text(
        text: &str,
        path: &str,
        models: &ModelCache,
        located: bool,
    ) -> Result<Self, ScenarioError> {
        let unplaced = |e: ScenarioError| match e {
            ScenarioError::At {
                path, key, message, ..
            } if !located => ScenarioError::At {
                path,
                line: 0,
                column: 0,
                key,
                message,
            },
            e => e,
        };
        let syntax = |e: toml::de::Error| {
            let (line, column, key, message) = toml_error_place(text, &e);
            unplaced(ScenarioError::At {
                path: path.to_string(),
                line,
                column,
                key,
                message,
            })
        };
        let table: toml::Table = toml::from_str(text).map_err(syntax)?;
        let file: ScenarioFile = toml::from_str(text).map_err(syntax)?;
        let mut sc = Scenario {
            file,
            path: path.to_string(),
            text: if located {
                text.to_string()
            } else {
                String::new()
            },
            table,
            model: None,
            observer: ObserverKind::None,
            gait_file: None,
        };
        let name = &sc.file.gait.file;
        sc.gait_file = Some(
            models
                .gait(name, &sc.resolve(name, false))
                .map_err(|e| sc.error(&[Seg::Key("gait"), Seg::Key("file")], e.to_string()))?,
        );
        sc.observer = sc.read_observer()?;
        sc.check_values()?;
        // Everything that needs the model: frames, sizes, the gait, the closed loop.
        let model = sc.load_model(models)?;
        crate::with_model!(&model, m => sc.build(m).and_then(|_| sc.check_floating(m)))?;
        sc.model = Some(model);
        Ok(sc)
    }

    /// Read a scenario file.
    pub fn read(path: &str) -> Result<Self, ScenarioError> {
        let text = crate::input::read_text(std::path::Path::new(path), crate::input::MAX_TEXT_FILE)
            .map_err(|message| ScenarioError::File {
                path: path.to_string(),
                message,
            })?;
        Self::parse(&text, path)
    }

    /// The name for reports: `name`, else the file stem.
    pub fn name(&self) -> String {
        self.file.name.clone().unwrap_or_else(|| {
            std::path::Path::new(&self.path)
                .file_stem()
                .map_or("scenario".into(), |s| s.to_string_lossy().into_owned())
        })
    }

    /// The error at `section.key` for the first key of `given` that is set, if any: a
    /// setting that only means something with another one.
    fn refuse_given(
        &self,
        section: &'static str,
        given: &[(&'static str, bool)],
        message: &str,
    ) -> Result<(), ScenarioError> {
        match given.iter().find(|(_, g)| *g) {
            Some((k, _)) => Err(self.error(&[Seg::Key(section), Seg::Key(k)], message)),
            None => Ok(()),
        }
    }

    fn error(&self, path: &[Seg], message: impl Into<String>) -> ScenarioError {
        let (line, column) = locate_in(&self.text, path);
        ScenarioError::At {
            path: self.path.clone(),
            line,
            column,
            key: key_string(path),
            message: message.into(),
        }
    }

    /// The controller clock's settings: in range, and only with `controller.rate`.
    fn check_clock(&self) -> Result<(), ScenarioError> {
        use Seg::*;
        let f = &self.file;
        let c = &f.controller;
        let Some(rate) = c.rate else {
            let given = [
                ("delay", c.delay != 0),
                ("quantization", c.quantization.is_some()),
                ("impact", c.impact.is_some()),
                ("motor_lag", c.motor_lag.is_some()),
            ];
            self.refuse_given(
                "controller",
                &given,
                "is a setting of a controller clock: give controller.rate (Hz) too",
            )?;
            if f.observer.discretization.is_some() {
                return Err(self.error(
                    &[Key("observer"), Key("discretization")],
                    "discretises the observer on a controller clock: give controller.rate (Hz) too",
                ));
            }
            return Ok(());
        };
        let at = |k: &'static str| [Key("controller"), Key(k)];
        crate::limits::CONTROLLER_RATE
            .check(rate)
            .map_err(|m| self.error(&at("rate"), m))?;
        if rate * f.duration > MAX_CONTROLLER_SAMPLES {
            return Err(self.error(
                &at("rate"),
                format!(
                    "{rate} Hz over {} s is {:.3e} controller samples, more than {MAX_CONTROLLER_SAMPLES:e}: lower the rate or the duration",
                    f.duration,
                    rate * f.duration
                ),
            ));
        }
        if c.delay > crate::sim::config::MAX_DELAY {
            return Err(self.error(
                &at("delay"),
                format!(
                    "{} samples is more than {}",
                    c.delay,
                    crate::sim::config::MAX_DELAY
                ),
            ));
        }
        for (k, v, what) in [
            (
                "quantization",
                c.quantization,
                "the encoder resolution (rad)",
            ),
            ("motor_lag", c.motor_lag, "the motor time constant (s)"),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(self.error(
                        &at(k),
                        format!(
                            "{} is not allowed: {what} must be a positive number",
                            keys::num(v)
                        ),
                    ));
                }
            }
        }
        if f.observer.discretization.is_some()
            && !matches!(self.observer, ObserverKind::Observer(_))
        {
            return Err(self.error(
                &[Key("observer"), Key("discretization")],
                format!(
                    "is for an observer: kind = {}",
                    crate::observer::observer_names()
                        .iter()
                        .map(|n| format!("\"{n}\""))
                        .collect::<Vec<_>>()
                        .join(" or ")
                ),
            ));
        }
        Ok(())
    }

    /// `[observer]`, read by the observer `kind` names (its errors at the key they name).
    fn read_observer(&self) -> Result<ObserverKind, ScenarioError> {
        use crate::observer::ObserverError;
        let o = &self.file.observer;
        let kind = ObserverKind::parse(&o.kind, &o.settings).map_err(|e| match &e {
            ObserverError::Setting { key, message } => match key {
                Some(k) => self.error(&[Seg::Key("observer"), Seg::Key(k)], message.clone()),
                None => self.error(&[Seg::Key("observer")], message.clone()),
            },
            ObserverError::Unknown { .. } => {
                self.error(&[Seg::Key("observer"), Seg::Key("kind")], e.to_string())
            }
            _ => self.error(&[Seg::Key("observer")], e.to_string()),
        })?;
        match &kind {
            ObserverKind::Observer(c)
                if c.clock_only()
                    && self.file.controller.rate.is_none()
                    && self.file.plant.kind != plant::PlantKind::Floating =>
            {
                Err(self.error(
                    &[Seg::Key("observer"), Seg::Key("kind")],
                    format!(
                        "\"{}\" runs on a controller clock only (it filters sampled measurements): give controller.rate (Hz) too",
                        c.name()
                    ),
                ))
            }
            _ => Ok(kind),
        }
    }

    /// The file with `[observer]`'s settings as the observer read them (its defaults filled
    /// in): what a run's summary records.
    pub fn file_resolved(&self) -> ScenarioFile {
        let mut f = self.file.clone();
        if let ObserverKind::Observer(c) = &self.observer {
            f.observer.settings = c.settings();
        }
        f
    }

    /// What `[observer]` chose, read and checked.
    pub fn observer(&self) -> &ObserverKind {
        &self.observer
    }

    /// Range checks that need no model.
    fn check_values(&self) -> Result<(), ScenarioError> {
        use Seg::*;
        let f = &self.file;
        use crate::limits;
        let within = |path: &[Seg], v: f64, limit| self.within(path, v, limit);
        if let Some(name) = &f.name {
            limits::check_name(name).map_err(|m| self.error(&[Key("name")], m))?;
        }
        within(&[Key("duration")], f.duration, &limits::DURATION)?;
        within(
            &[Key("controller"), Key("eps_c")],
            f.controller.eps_c,
            &limits::EPS_C,
        )?;
        self.check_clock()?;
        let it = &f.integrator;
        within(&[Key("integrator"), Key("rtol")], it.rtol, &limits::RTOL)?;
        within(&[Key("integrator"), Key("atol")], it.atol, &limits::ATOL)?;
        within(
            &[Key("integrator"), Key("observer_error_weight")],
            it.observer_error_weight,
            &limits::OBSERVER_ERROR_WEIGHT,
        )?;
        within(
            &[Key("output"), Key("rate")],
            f.output.rate,
            &limits::OUTPUT_RATE,
        )?;
        if f.output.rate * f.duration > crate::sim::MAX_SAMPLES {
            return Err(self.error(
                &[Key("output"), Key("rate")],
                format!(
                    "{} Hz for {} s is {:.3e} samples, more than the {:.0e} a run may record: lower the rate or the duration",
                    f.output.rate,
                    f.duration,
                    f.output.rate * f.duration,
                    crate::sim::MAX_SAMPLES
                ),
            ));
        }
        for (i, d) in f.disturbances.iter().enumerate() {
            self.check_disturbance(i, d)?;
        }
        self.check_initial()
    }

    /// A number within its range (the command line's too: [`crate::limits`]), or the error at
    /// `path`.
    fn within(
        &self,
        path: &[Seg],
        v: f64,
        limit: &crate::limits::Limit,
    ) -> Result<(), ScenarioError> {
        limit.check(v).map(|_| ()).map_err(|m| self.error(path, m))
    }

    /// `[[disturbance]]` number `i`: its profile, onset and the keys of its kind.
    fn check_disturbance(&self, i: usize, d: &DisturbanceSection) -> Result<(), ScenarioError> {
        use Seg::*;
        let here = |k: &'static str| vec![Key("disturbance"), Index(i), Key(k)];
        if let Err(e) = d.profile.validate() {
            return Err(self.error(&here("profile"), e.to_string()));
        }
        if let Some(o) = &d.onset {
            if o.step == 0 {
                return Err(self.error(
                    &[Key("disturbance"), Index(i), Key("onset"), Key("step")],
                    "steps count from 1 (the run's first step)",
                ));
            }
            if !(o.phase.is_finite() && (0.0..1.0).contains(&o.phase)) {
                return Err(self.error(
                    &[Key("disturbance"), Index(i), Key("onset"), Key("phase")],
                    format!("{} is not allowed: the gait phase is in [0, 1)", o.phase),
                ));
            }
        }
        match d.kind {
            DisturbanceKind::Force => {
                if d.frame.is_none() {
                    return Err(self.error(
                        &here("kind"),
                        "a force needs `frame = \"…\"` (the frame it acts on)",
                    ));
                }
                if d.vector.is_some() {
                    return Err(self.error(&here("vector"), "`vector` is for kind = \"generalised\"; a force has `frame` and `direction`"));
                }
                if let Some(dir) = d.direction {
                    let limit = crate::disturbance::MAX_DISTURBANCE;
                    if !(dir.iter().all(|v| v.is_finite() && v.abs() <= limit)
                        && dir[0].hypot(dir[1]) > 0.0)
                    {
                        return Err(self.error(
                            &here("direction"),
                            format!(
                                "the direction must be a non-zero [x, z] vector with entries of at most {} in size",
                                keys::num(limit)
                            ),
                        ));
                    }
                }
            }
            DisturbanceKind::Generalised => {
                if d.frame.is_some() || d.direction.is_some() {
                    return Err(self.error(
                        &here(if d.frame.is_some() { "frame" } else { "direction" }),
                        "`frame` and `direction` are for kind = \"force\"; a generalised disturbance has `vector`",
                    ));
                }
                match &d.vector {
                    None => return Err(self.error(
                        &here("kind"),
                        "a generalised disturbance needs `vector = [...]` (one entry per joint)",
                    )),
                    Some(v)
                        if v.iter().any(|x| {
                            !(x.is_finite() && x.abs() <= crate::disturbance::MAX_DISTURBANCE)
                        }) =>
                    {
                        return Err(self.error(
                            &here("vector"),
                            format!(
                                "every entry must be a number of at most {} in size",
                                keys::num(crate::disturbance::MAX_DISTURBANCE)
                            ),
                        ))
                    }
                    _ => {}
                }
            }
        }
        Ok(())
    }

    /// `[initial]`: the keys of its kind.
    fn check_initial(&self) -> Result<(), ScenarioError> {
        use crate::limits;
        use Seg::*;
        let within = |path: &[Seg], v: f64, limit| self.within(path, v, limit);
        let ini = &self.file.initial;
        let only = |names: &[(&'static str, bool)], kind: &str| -> Result<(), ScenarioError> {
            for (n, present) in names {
                if *present {
                    return Err(self.error(
                        &[Key("initial"), Key(n)],
                        format!("`{n}` is not used with kind = \"{kind}\""),
                    ));
                }
            }
            Ok(())
        };
        match ini.kind {
            InitialKind::Orbit => only(
                &[
                    ("speed_factor", ini.speed_factor.is_some()),
                    ("dq", ini.dq.is_some()),
                    ("dqd", ini.dqd.is_some()),
                    ("q", ini.q.is_some()),
                    ("qd", ini.qd.is_some()),
                ],
                "orbit",
            )?,
            InitialKind::Perturbed => {
                only(
                    &[("q", ini.q.is_some()), ("qd", ini.qd.is_some())],
                    "perturbed",
                )?;
                if let Some(v) = ini.speed_factor {
                    within(
                        &[Key("initial"), Key("speed_factor")],
                        v,
                        &limits::SPEED_FACTOR,
                    )?;
                }
            }
            InitialKind::Explicit => {
                only(
                    &[
                        ("speed_factor", ini.speed_factor.is_some()),
                        ("dq", ini.dq.is_some()),
                        ("dqd", ini.dqd.is_some()),
                    ],
                    "explicit",
                )?;
                for (n, v) in [("q", &ini.q), ("qd", &ini.qd)] {
                    if v.is_none() {
                        return Err(self.error(
                            &[Key("initial"), Key("kind")],
                            format!("kind = \"explicit\" needs `{n} = [...]`"),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// A path in the file, relative to the scenario's directory unless absolute or built in.
    fn resolve(&self, name: &str, builtin: bool) -> String {
        if builtin || std::path::Path::new(name).is_absolute() {
            return name.to_string();
        }
        match std::path::Path::new(&self.path).parent() {
            Some(dir) if !dir.as_os_str().is_empty() => {
                let p = dir.join(name);
                if p.exists() {
                    return p.to_string_lossy().into_owned();
                }
                name.to_string()
            }
            _ => name.to_string(),
        }
    }

    /// The model the scenario names (loaded when it was parsed).
    pub fn model(&self) -> &AnyModel {
        // Only `parse` makes a `Scenario`, and it sets the model.
        self.model
            .as_ref()
            .expect("a parsed scenario has its model")
    }

    fn load_model(&self, models: &ModelCache) -> Result<AnyModel, ScenarioError> {
        let Some(section) = &self.file.model else {
            // The model the gait file records.
            let (file, path) = self.gait_file()?;
            let source = file.model_source(&path);
            return models.get(&source).map_err(|e| {
                self.error(
                    &[Seg::Key("gait"), Seg::Key("file")],
                    format!("the gait's model '{source}': {e} (or name one in [model])"),
                )
            });
        };
        let name = &section.name;
        let builtin = crate::model::builtin::is_builtin(name);
        models
            .get(&self.resolve(name, builtin))
            .map_err(|e| self.error(&[Seg::Key("model"), Seg::Key("name")], e.to_string()))
    }

    /// The gait file the scenario names, as TOML (what it was read as).
    pub fn gait_text(&self) -> Result<String, ScenarioError> {
        Ok(self.gait_file()?.0.to_toml())
    }

    /// The gait file the scenario names, as reported (a built-in gait's `<built-in>/…` path, a
    /// file's path resolved against the scenario's folder).
    pub fn gait_path(&self) -> String {
        let name = &self.file.gait.file;
        crate::gait::builtin::reported_path(name, &self.resolve(name, false))
    }

    /// The gait file the scenario names, and its path.
    fn gait_file(&self) -> Result<(GaitFile, String), ScenarioError> {
        if let Some(g) = &self.gait_file {
            return Ok(g.clone());
        }
        let name = &self.file.gait.file;
        crate::gait::builtin::load(name, &self.resolve(name, false))
            .map_err(|e| self.error(&[Seg::Key("gait"), Seg::Key("file")], e.to_string()))
    }

    fn gait<const N: usize>(&self, m: &Model<N>) -> Result<(Gait<N>, String), ScenarioError> {
        let (file, path) = self.gait_file()?;
        let g = file
            .to_gait(m, &path)
            .map_err(|e| self.error(&[Seg::Key("gait"), Seg::Key("file")], e.to_string()))?;
        Ok((g, path))
    }

    /// The simulated robot when `[[mismatch]]` makes it differ from `m`.
    fn plant<const N: usize>(&self, m: &Model<N>) -> Result<Option<Model<N>>, ScenarioError> {
        use Seg::*;
        let f = &self.file;
        if f.mismatch.is_empty() {
            return Ok(None);
        }
        let mut scale = [LinkScale::default(); N];
        for (i, s) in f.mismatch.iter().enumerate() {
            let at = |k: &'static str| vec![Key("mismatch"), Index(i), Key(k)];
            let factors = LinkScale {
                mass: s.mass,
                inertia: s.inertia,
                length: s.length,
            };
            if let Some((k, v, rule)) = factors.invalid_factor() {
                return Err(self.error(
                    &at(k),
                    format!(
                        "{} is not allowed: the {k} factor must be {rule} (1 = as modelled)",
                        keys::num(v)
                    ),
                ));
            }
            let bodies: Vec<usize> = if s.link == "all" {
                (0..N).collect()
            } else {
                match m.link_names.iter().position(|l| *l == s.link) {
                    Some(b) => vec![b],
                    None => {
                        return Err(self.error(
                            &at("link"),
                            format!(
                                "'{}' is not a link of {}; links are: {} (or \"all\")",
                                s.link,
                                m.name,
                                m.link_names.join(", ")
                            ),
                        ))
                    }
                }
            };
            for b in bodies {
                scale[b].mass *= s.mass;
                scale[b].inertia *= s.inertia;
                scale[b].length *= s.length;
            }
        }
        // The model is labelled by role (stance/swing leg), and the legs swap roles at every
        // impact: a leg link must be scaled like its mirror, or the plant would change legs.
        for b in 0..N {
            let o = m.mirror[b];
            if scale[b] != scale[o] {
                let i = f
                    .mismatch
                    .iter()
                    .position(|s| s.link == m.link_names[b] || s.link == m.link_names[o])
                    .unwrap_or(0);
                return Err(self.error(
                    &[Key("mismatch"), Index(i), Key("link")],
                    format!(
                        "'{}' and '{}' are the same physical links in turn (the legs swap roles at every impact): scale them alike (a robot with unequal legs is not supported)",
                        m.link_names[b], m.link_names[o]
                    ),
                ));
            }
        }
        let mut plant = m.clone();
        for (b, s) in scale.iter().enumerate() {
            if *s != LinkScale::default() {
                plant = plant.with_scaled_link(b, s).map_err(|e| {
                    self.error(&[Key("mismatch")], format!("the scaled plant: {e}"))
                })?;
            }
        }
        plant.name = format!("{} (mismatched plant)", m.name);
        Ok(Some(plant))
    }

    /// Build everything the run needs for model `m` (which must be [`Scenario::model`]).
    pub fn build<const N: usize>(&self, m: &Model<N>) -> Result<Built<N>, ScenarioError> {
        use Seg::*;
        let f = &self.file;
        let (gait, gait_path) = self.gait(m)?;
        let zd = analyze(m, &gait, 0.0)
            .map_err(|e| self.error(&[Key("gait"), Key("file")], e.to_string()))?;
        let mut ctrl = Controller::from_time_constant(f.controller.eps_c)
            .map_err(|e| self.error(&[Key("controller"), Key("eps_c")], e.to_string()))?;
        ctrl.saturate = f.controller.saturate;
        let compensation = match &self.observer {
            ObserverKind::None => Compensation::None,
            ObserverKind::Ideal => Compensation::Ideal,
            ObserverKind::Observer(c) => match c.ndob(m, &gait) {
                Some(ndob) => Compensation::Ndob(ndob),
                None => Compensation::Observer(
                    c.family(m, &gait)
                        .map_err(|e| self.error(&[Key("observer")], e.to_string()))?,
                ),
            },
        };
        let disturbances = self.disturbances(m)?;
        let plant = self.plant(m)?;
        let noise = self.noise(m)?;
        let c = &f.controller;
        let clock = c.rate.map(|rate| ControllerClock {
            rate,
            delay: c.delay,
            quantization: c.quantization,
            impact: c.impact.unwrap_or_default(),
            discretization: f.observer.discretization.unwrap_or_default(),
            motor_lag: c.motor_lag,
        });
        let cfg = LoopConfig {
            compensation,
            disturbances,
            plant,
            noise,
            clock,
        };
        if let Err(e) = cfg.check() {
            use crate::sim::ConfigError;
            let at = match e {
                ConfigError::Noise(_) => vec![Key("noise")],
                ConfigError::Clock(_) => vec![Key("controller")],
                ConfigError::Disturbance(_) if f.disturbances.is_empty() => {
                    vec![Key("observer"), Key("jump")]
                }
                ConfigError::Disturbance(_) => vec![Key("disturbance")],
            };
            return Err(self.error(&at, e.to_string()));
        }
        let (q0, qd0) = self.start(m, &zd, &gait_path)?;
        let settings = SimSettings {
            duration: f.duration,
            tol: Tolerances {
                rtol: f.integrator.rtol,
                atol: f.integrator.atol,
                ..Tolerances::default()
            },
            output_rate: f.output.rate,
            integrator: f.integrator.method,
            observer_error_weight: f.integrator.observer_error_weight,
            ..SimSettings::default()
        };
        Ok(Built {
            gait,
            gait_path,
            ctrl,
            cfg,
            q0,
            qd0,
            settings,
            step_time: if zd.exists {
                zd.step_time
            } else {
                f64::INFINITY
            },
            predicted_speed: zd.exists.then_some(zd.speed),
        })
    }

    /// The `[[disturbance]]` tables as the simulator's disturbances on `m`.
    fn disturbances<const N: usize>(
        &self,
        m: &Model<N>,
    ) -> Result<Vec<Disturbance<N>>, ScenarioError> {
        use Seg::*;
        let f = &self.file;
        let mut disturbances = Vec::new();
        for (i, d) in f.disturbances.iter().enumerate() {
            let here = |k: &'static str| vec![Key("disturbance"), Index(i), Key(k)];
            let onset = match d.onset {
                None => Onset::Time,
                Some(o) => Onset::Phase {
                    step: o.step,
                    phase: o.phase,
                },
            };
            disturbances.push(match d.kind {
                DisturbanceKind::Force => {
                    let name = d.frame.as_deref().unwrap_or_default();
                    let frame = m.frame_id(name).ok_or_else(|| {
                        self.error(
                            &here("frame"),
                            format!(
                                "'{name}' is not a frame of {}; frames are: {}",
                                m.name,
                                m.frame_list()
                            ),
                        )
                    })?;
                    let dir = d.direction.unwrap_or([1.0, 0.0]);
                    Disturbance::Force {
                        frame,
                        direction: nalgebra::Vector2::new(dir[0], dir[1]),
                        profile: d.profile.clone(),
                        onset,
                    }
                }
                DisturbanceKind::Generalised => {
                    let v = d.vector.as_deref().unwrap_or_default();
                    if v.len() != N {
                        return Err(self.error(
                            &here("vector"),
                            format!(
                                "{} entries given; {} has {N} joints ({})",
                                v.len(),
                                m.name,
                                m.joint_names.join(", ")
                            ),
                        ));
                    }
                    Disturbance::Generalised {
                        vector: VecN::<N>::from_column_slice(v),
                        profile: d.profile.clone(),
                        onset,
                    }
                }
            });
        }
        Ok(disturbances)
    }

    /// The `[noise]` table as sensor noise on `m`'s joints (`None`: no noise).
    fn noise<const N: usize>(&self, m: &Model<N>) -> Result<Option<SensorNoise<N>>, ScenarioError> {
        use Seg::*;
        let f = &self.file;
        let noise = match &f.noise {
            None => None,
            Some(n) => {
                let at = |k: &'static str| [Key("noise"), Key(k)];
                let vals = |k: &'static str, v: &PerJoint| {
                    v.values::<N>()
                        .filter(|x| x.iter().all(|e| crate::limits::NOISE_STD.contains(*e)))
                        .ok_or_else(|| {
                            self.error(
                                &at(k),
                                format!(
                                    "give one standard deviation in {} for every joint, or {N} of them ({})",
                                    crate::limits::NOISE_STD.interval(),
                                    m.joint_names.join(", ")
                                ),
                            )
                        })
                };
                let nz = SensorNoise {
                    q_std: vals("q_std", &n.q_std)?,
                    qd_std: vals("qd_std", &n.qd_std)?,
                    rate: n.rate,
                    seed: n.seed,
                };
                crate::limits::NOISE_RATE
                    .check(n.rate)
                    .map_err(|m| self.error(&at("rate"), m))?;
                if n.rate * f.duration > MAX_CONTROLLER_SAMPLES {
                    return Err(self.error(
                        &at("rate"),
                        format!(
                            "{} Hz over {} s is {:.3e} noise samples, more than {MAX_CONTROLLER_SAMPLES:e}: lower the rate or the duration",
                            n.rate,
                            f.duration,
                            n.rate * f.duration
                        ),
                    ));
                }
                nz.validate()
                    .map_err(|e| self.error(&at("rate"), e.to_string()))?;
                Some(nz)
            }
        };
        Ok(noise)
    }

    /// The start `(q0, q̇0)` the `[initial]` table asks for, on the orbit of `zd` (the zero
    /// dynamics of the gait at `gait_path`) or off it, checked to put no frame under the ground.
    fn start<const N: usize>(
        &self,
        m: &Model<N>,
        zd: &ZeroDynamics<N>,
        gait_path: &str,
    ) -> Result<(VecN<N>, VecN<N>), ScenarioError> {
        use Seg::*;
        let f = &self.file;
        let ini = &f.initial;
        let vec_of =
            |k: &'static str, v: &Option<Vec<f64>>| -> Result<Option<VecN<N>>, ScenarioError> {
                match v {
                    None => Ok(None),
                    Some(v) if v.len() != N || v.iter().any(|x| !x.is_finite()) => Err(self.error(
                        &[Key("initial"), Key(k)],
                        format!(
                            "needs {N} finite numbers ({}), got {}",
                            m.joint_names.join(", "),
                            v.len()
                        ),
                    )),
                    Some(v) => Ok(Some(VecN::<N>::from_column_slice(v))),
                }
            };
        let needs_orbit = ini.kind != InitialKind::Explicit;
        if needs_orbit && !zd.exists {
            return Err(self.error(
                &[Key("initial"), Key("kind")],
                format!("gait {gait_path} has no periodic orbit (δ² = {:.4}): there is no walking state to start from; give kind = \"explicit\"", zd.delta2),
            ));
        }
        let (q0, qd0) = match ini.kind {
            InitialKind::Orbit => zd.orbit_start(),
            InitialKind::Perturbed => {
                let (q, qd) = zd.orbit_start();
                let k = ini.speed_factor.unwrap_or(1.0);
                (
                    q + vec_of("dq", &ini.dq)?.unwrap_or_else(VecN::<N>::zeros),
                    qd * k + vec_of("dqd", &ini.dqd)?.unwrap_or_else(VecN::<N>::zeros),
                )
            }
            InitialKind::Explicit => (
                vec_of("q", &ini.q)?.unwrap_or_else(VecN::<N>::zeros),
                vec_of("qd", &ini.qd)?.unwrap_or_else(VecN::<N>::zeros),
            ),
        };
        // A start with the swing foot (or another frame) under the ground is not a walking
        // state: the first step would begin inside the floor.
        if ini.kind != InitialKind::Orbit && m.touchdown == Touchdown::Foot {
            let mut data = Data::new(m);
            let foot = swing_foot(m, &mut data, &q0)[1];
            forward_kinematics(m, &mut data, &q0);
            let below = frame_below_ground(m, &data, 1e-6)
                .map(|(i, depth)| (m.frames[i].name.clone(), depth))
                .or_else(|| (foot < -1e-6).then(|| (m.frames[m.swing_foot].name.clone(), -foot)));
            if let Some((frame, depth)) = below {
                let key = if ini.kind == InitialKind::Explicit {
                    "q"
                } else {
                    "dq"
                };
                return Err(self.error(
                    &[Key("initial"), Key(key)],
                    format!("the start puts '{frame}' {depth:.4} m below the ground"),
                ));
            }
        }
        // A start whose dynamics overflow (q̇ = 1e200: h ∝ q̇²) is no state to simulate from.
        if ini.kind != InitialKind::Orbit {
            let mut data = Data::new(m);
            if forward_dynamics(m, &mut data, &q0, &qd0, &VecN::<N>::zeros()).is_err() {
                let key = if ini.kind == InitialKind::Explicit {
                    "qd"
                } else {
                    "dqd"
                };
                return Err(self.error(
                    &[Key("initial"), Key(key)],
                    "the dynamics overflow at this start (q̈ is not finite): the velocities are too large to simulate",
                ));
            }
        }
        Ok((q0, qd0))
    }

    /// Build and simulate on model `m` (which must be [`Scenario::model`]).
    pub fn run<const N: usize>(&self, m: &Model<N>) -> Result<ScenarioRun<N>, ScenarioError> {
        Ok(self.run_built(m, self.build(m)?))
    }

    /// Simulate what [`Scenario::build`] made, changed as the caller likes — e.g. with an
    /// observer of its own (`b.cfg.compensation = Compensation::Observer(…)`).
    pub fn run_built<const N: usize>(&self, m: &Model<N>, b: Built<N>) -> ScenarioRun<N> {
        let r = simulate_loop(
            m,
            &b.gait,
            &b.ctrl,
            &b.cfg,
            &b.q0,
            &b.qd0,
            &b.settings,
            b.step_time,
        );
        let window = push_window(&b.cfg, &r);
        let stats = RunStats::of(&self.name(), &r);
        ScenarioRun {
            built: b,
            stats,
            push_window: window,
            result: r,
        }
    }
}

/// The time interval in which any disturbance is non-zero (clipped to the run), if any.
pub fn push_window<const N: usize>(cfg: &LoopConfig<N>, r: &SimResult<N>) -> Option<(f64, f64)> {
    crate::disturbance::support_window(&cfg.disturbances, r.onsets.iter().copied(), r.t_end)
}

/// A scenario's parts, ready to simulate.
#[derive(Debug, Clone)]
pub struct Built<const N: usize> {
    /// The gait.
    pub gait: Gait<N>,
    /// Where the gait came from.
    pub gait_path: String,
    /// The controller.
    pub ctrl: Controller,
    /// The closed loop beyond the nominal controller.
    pub cfg: LoopConfig<N>,
    /// Initial q.
    pub q0: VecN<N>,
    /// Initial q̇.
    pub qd0: VecN<N>,
    /// The simulation settings.
    pub settings: SimSettings,
    /// The gait's step time (the stop-walking timeout's scale).
    pub step_time: f64,
    /// The zero dynamics' speed, m/s, when the run starts on the orbit.
    pub predicted_speed: Option<f64>,
}

/// A simulated scenario.
#[derive(Debug, Clone)]
pub struct ScenarioRun<const N: usize> {
    /// What was simulated.
    pub built: Built<N>,
    /// The same statistics `hzd-ndob reproduce` reports.
    pub stats: RunStats,
    /// When the disturbances act (`rms_ed_during_push` is over this window).
    pub push_window: Option<(f64, f64)>,
    /// The run.
    pub result: SimResult<N>,
}

impl<const N: usize> ScenarioRun<N> {
    /// The content of the `summary.json` that `hzd-ndob run` writes for this run of `sc` on
    /// `model`, `compute_seconds` the time it took.
    pub fn summary(
        &self,
        sc: &Scenario,
        model: &Model<N>,
        compute_seconds: f64,
    ) -> serde_json::Value {
        serde_json::json!({
            "scenario": sc.name(),
            "file": sc.path,
            "model": model.name,
            "gait": self.built.gait_path,
            "predicted_speed": self.built.predicted_speed,
            "run": self.stats,
            "push_window": self.push_window,
            "disturbance_onsets": self.result.onsets,
            "settings": sc.file_resolved(),
            "compute_seconds": compute_seconds,
        })
    }
}
