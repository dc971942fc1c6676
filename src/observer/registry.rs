//! Observers by name: the one registry that scenario files (`[observer] kind = "…"`), the
//! component's options (`observer = "…"`, hence Python and C) and the command line read.
//!
//! An observer registers its settings type, an [`ObserverConfig`]: serde reads it from the
//! observer's keys (every key but `kind` and `discretization` of a scenario's `[observer]`; the
//! component's options that are not its own), [`ObserverConfig::check`] holds every field to its
//! range once, where it is read, and [`ObserverConfig::family`] builds the observer for a run on
//! a model and a gait. The built-in ones are the hybrid NDOB (`"hybrid"`, [`NdobSettings`]) and
//! the standard NDOB without a jump map (`"standard"`, [`StandardNdobSettings`]) and the
//! generalized-momentum observer (`"momentum"`, [`MomentumSettings`]) and the extended-state
//! observer on the outputs (`"eso"`, [`EsoSettings`]) and the Kalman filter (`"kalman"`,
//! [`KalmanSettings`]) and, on a controller clock only, the extended Kalman filter (`"ekf"`,
//! [`EkfSettings`]); another is one
//! call to [`register`] (as `tests/observer_seam.rs` does from outside the crate).

use super::{
    nu2_over_gait, EsoImpact, ExtendedKalmanFilter, ExtendedStateObserver, JumpMap, KalmanFilter,
    MomentumObserver, Ndob, ObserverError, ObserverFamily,
};
use crate::gait::Gait;
use crate::model::Model;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::any::Any;
use std::fmt::Debug;
use std::sync::{Arc, OnceLock, RwLock};

/// The names that choose no observer: the nominal controller (`"none"`) and the ideal
/// compensation with the true disturbance (`"ideal"`). No observer may take them.
pub const NOT_OBSERVERS: [&str; 2] = ["none", "ideal"];

/// One observer's settings, as read from its keys: what a registration supplies.
pub trait ObserverConfig:
    DeserializeOwned + Serialize + Default + Debug + Clone + Send + Sync + 'static
{
    /// Hold every field to its range ([`crate::limits`]): the one check, made where the
    /// settings are read. The error names the field.
    fn check(&self) -> Result<(), ObserverError>;

    /// The observer for runs of `model` on `gait` (the controller's model; e.g. the NDOB's ν2
    /// over the gait).
    fn family<const N: usize>(
        &self,
        model: &Model<N>,
        gait: &Gait<N>,
    ) -> Result<Arc<dyn ObserverFamily<N>>, ObserverError>;

    /// The hybrid NDOB's settings, when these are the NDOB's (the simulator and the paper's
    /// identities treat it by its formulas). Default: not an NDOB.
    fn ndob<const N: usize>(&self, model: &Model<N>, gait: &Gait<N>) -> Option<Ndob> {
        let _ = (model, gait);
        None
    }

    /// Does the observer run on a controller clock only (its family has no flow form)? Then a
    /// scenario without `controller.rate` is refused where it is read. Default: no.
    fn clock_only(&self) -> bool {
        false
    }
}

/// [`ObserverConfig`] without its generic methods, so that settings of any type are one value.
trait Erased: Debug + Send + Sync {
    /// `Box<Result<Arc<dyn ObserverFamily<N>>, ObserverError>>` for the `N` of `model`
    /// (a `&Model<N>`) and `gait` (a `&Gait<N>`).
    fn family_any(&self, model: &dyn Any, gait: &dyn Any) -> Option<Box<dyn Any>>;
    /// `Box<Option<Ndob>>` likewise.
    fn ndob_any(&self, model: &dyn Any, gait: &dyn Any) -> Option<Box<dyn Any>>;
    /// The settings as a TOML table (every field, defaults included).
    fn table(&self) -> toml::Table;
    /// [`ObserverConfig::clock_only`].
    fn clock_only(&self) -> bool;
}

/// Calls `$call` with the model and gait downcast to the first size `N` that fits.
macro_rules! per_size {
    ($model:expr, $gait:expr, |$m:ident, $g:ident| $call:expr) => {{
        per_size!(@ $model, $gait, |$m, $g| $call; 2, 3, 4, 5, 6, 7)
    }};
    (@ $model:expr, $gait:expr, |$m:ident, $g:ident| $call:expr; $($n:literal),*) => {{
        $(
            if let (Some($m), Some($g)) = (
                $model.downcast_ref::<Model<$n>>(),
                $gait.downcast_ref::<Gait<$n>>(),
            ) {
                return Some(Box::new($call) as Box<dyn Any>);
            }
        )*
        None
    }};
}

impl<T: ObserverConfig> Erased for T {
    fn family_any(&self, model: &dyn Any, gait: &dyn Any) -> Option<Box<dyn Any>> {
        per_size!(model, gait, |m, g| self.family(m, g))
    }

    fn ndob_any(&self, model: &dyn Any, gait: &dyn Any) -> Option<Box<dyn Any>> {
        per_size!(model, gait, |m, g| self.ndob(m, g))
    }

    fn table(&self) -> toml::Table {
        toml::Table::try_from(self).unwrap_or_default()
    }

    fn clock_only(&self) -> bool {
        ObserverConfig::clock_only(self)
    }
}

/// An observer chosen by name with its settings, read and checked ([`parse`]).
#[derive(Debug, Clone)]
pub struct ObserverChoice {
    name: String,
    settings: Arc<dyn Erased>,
}

impl PartialEq for ObserverChoice {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name && self.settings.table() == other.settings.table()
    }
}

impl ObserverChoice {
    /// The name it was chosen by.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its settings as a TOML table, defaults filled in.
    pub fn settings(&self) -> toml::Table {
        self.settings.table()
    }

    /// Does it run on a controller clock only ([`ObserverConfig::clock_only`])?
    pub fn clock_only(&self) -> bool {
        self.settings.clock_only()
    }

    /// The observer for runs of `model` on `gait`.
    pub fn family<const N: usize>(
        &self,
        model: &Model<N>,
        gait: &Gait<N>,
    ) -> Result<Arc<dyn ObserverFamily<N>>, ObserverError> {
        let out = self
            .settings
            .family_any(model, gait)
            .ok_or(ObserverError::Size(N))?;
        *out.downcast::<Result<Arc<dyn ObserverFamily<N>>, ObserverError>>()
            .map_err(|_| ObserverError::Size(N))?
    }

    /// The hybrid NDOB's settings on `model` and `gait`, if the choice is the NDOB.
    pub fn ndob<const N: usize>(&self, model: &Model<N>, gait: &Gait<N>) -> Option<Ndob> {
        let out = self.settings.ndob_any(model, gait)?;
        out.downcast::<Option<Ndob>>().ok().and_then(|b| *b)
    }
}

/// One registered observer.
struct Entry {
    name: String,
    read: fn(&toml::Table) -> Result<Arc<dyn Erased>, ObserverError>,
    keys: fn() -> Vec<String>,
}

/// The keys of settings `T` (those its defaults write).
fn keys<T: ObserverConfig>() -> Vec<String> {
    T::default().table().keys().cloned().collect()
}

/// Read and check settings of type `T`.
fn read<T: ObserverConfig>(table: &toml::Table) -> Result<Arc<dyn Erased>, ObserverError> {
    let de = |t: &toml::Table| toml::Value::Table(t.clone()).try_into::<T>();
    let s: T = de(table).map_err(|e| match settings_error(e.message()) {
        // A wrong value: the key whose value alone fails (the others take their defaults).
        ObserverError::Setting { key: None, message } => ObserverError::Setting {
            key: table
                .iter()
                .find(|(k, v)| de(&toml::Table::from_iter([((*k).clone(), (*v).clone())])).is_err())
                .map(|(k, _)| k.clone()),
            message,
        },
        e => e,
    })?;
    s.check()?;
    Ok(Arc::new(s))
}

/// A serde message as an [`ObserverError::Setting`], with the key it names when it names one.
fn settings_error(message: &str) -> ObserverError {
    let message = message.trim().replace('\n', " ");
    let key = message
        .strip_prefix("unknown field `")
        .and_then(|r| r.split('`').next())
        .map(str::to_string);
    ObserverError::Setting { key, message }
}

fn registry() -> &'static RwLock<Vec<Entry>> {
    static REGISTRY: OnceLock<RwLock<Vec<Entry>>> = OnceLock::new();
    REGISTRY.get_or_init(|| {
        RwLock::new(vec![
            Entry {
                name: "hybrid".into(),
                read: read::<NdobSettings>,
                keys: keys::<NdobSettings>,
            },
            Entry {
                name: "standard".into(),
                read: read::<StandardNdobSettings>,
                keys: keys::<StandardNdobSettings>,
            },
            Entry {
                name: "momentum".into(),
                read: read::<MomentumSettings>,
                keys: keys::<MomentumSettings>,
            },
            Entry {
                name: "eso".into(),
                read: read::<EsoSettings>,
                keys: keys::<EsoSettings>,
            },
            Entry {
                name: "kalman".into(),
                read: read::<KalmanSettings>,
                keys: keys::<KalmanSettings>,
            },
            Entry {
                name: "ekf".into(),
                read: read::<EkfSettings>,
                keys: keys::<EkfSettings>,
            },
        ])
    })
}

/// Register the observer `name` with settings `T`: from then on scenario files, the component's
/// options (Python, C) and the command line accept it. Refused for a name taken (by an observer,
/// `"none"` or `"ideal"`) or not a plain word (letters, digits, `_`, `-`).
pub fn register<T: ObserverConfig>(name: &str) -> Result<(), ObserverError> {
    let plain = !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if !plain {
        return Err(ObserverError::Name(name.to_string()));
    }
    let mut r = registry().write().unwrap_or_else(|e| e.into_inner());
    if NOT_OBSERVERS.contains(&name) || r.iter().any(|e| e.name == name) {
        return Err(ObserverError::Taken(name.to_string()));
    }
    r.push(Entry {
        name: name.to_string(),
        read: read::<T>,
        keys: keys::<T>,
    });
    Ok(())
}

/// The names of the registered observers, built-in first.
pub fn observer_names() -> Vec<String> {
    let r = registry().read().unwrap_or_else(|e| e.into_inner());
    r.iter().map(|e| e.name.clone()).collect()
}

/// The keys of the settings of the observer `name` (`None`: no observer has that name).
pub fn observer_keys(name: &str) -> Option<Vec<String>> {
    let r = registry().read().unwrap_or_else(|e| e.into_inner());
    r.iter().find(|e| e.name == name).map(|e| (e.keys)())
}

/// The observer `name` with the settings `table` (its keys only), read and checked.
pub fn parse(name: &str, table: &toml::Table) -> Result<ObserverChoice, ObserverError> {
    let r = registry().read().unwrap_or_else(|e| e.into_inner());
    let entry = r
        .iter()
        .find(|e| e.name == name)
        .ok_or_else(|| ObserverError::Unknown {
            name: name.to_string(),
            known: r.iter().map(|e| e.name.clone()).collect(),
        })?;
    let settings = (entry.read)(table).map_err(|e| match e {
        ObserverError::Setting {
            key: Some(key),
            message,
        } if message.starts_with("unknown field") => {
            let having: Vec<&str> = r
                .iter()
                .filter(|o| (o.keys)().contains(&key))
                .map(|o| o.name.as_str())
                .collect();
            let theirs = (entry.keys)().join(", ");
            let message = match having.is_empty() {
                true => format!("unknown field `{key}`: not a setting of the observer \"{name}\" (its settings: {theirs})"),
                false => format!(
                    "unknown field `{key}`: not a setting of the observer \"{name}\" (its settings: {theirs}); it is one of {}",
                    having.iter().map(|h| format!("\"{h}\"")).collect::<Vec<_>>().join(", ")
                ),
            };
            ObserverError::Setting {
                key: Some(key),
                message,
            }
        }
        e => e,
    })?;
    Ok(ObserverChoice {
        name: entry.name.clone(),
        settings,
    })
}

/// The hybrid NDOB's settings (`kind = "hybrid"`): ε and the jump map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NdobSettings {
    /// ε of `X = (ε/ν2) I`, s ([`crate::limits::OBSERVER_EPS`]).
    pub eps: f64,
    /// The jump map at an impact (default: the paper's (29)).
    pub jump: JumpMap,
}

impl Default for NdobSettings {
    fn default() -> Self {
        NdobSettings {
            eps: 0.1,
            jump: JumpMap::Paper,
        }
    }
}

/// ε held to [`crate::limits::OBSERVER_EPS`].
fn check_eps(eps: f64) -> Result<(), ObserverError> {
    check_limit("eps", crate::limits::OBSERVER_EPS, eps)
}

impl ObserverConfig for NdobSettings {
    fn check(&self) -> Result<(), ObserverError> {
        check_eps(self.eps)
    }

    fn family<const N: usize>(
        &self,
        model: &Model<N>,
        gait: &Gait<N>,
    ) -> Result<Arc<dyn ObserverFamily<N>>, ObserverError> {
        Ok(Arc::new(Ndob::new(
            self.eps,
            nu2_over_gait(model, gait),
            self.jump,
        )?))
    }

    fn ndob<const N: usize>(&self, model: &Model<N>, gait: &Gait<N>) -> Option<Ndob> {
        Ndob::new(self.eps, nu2_over_gait(model, gait), self.jump).ok()
    }
}

/// The standard NDOB's settings (`kind = "standard"`): ε; its estimate does not jump at an
/// impact ([`JumpMap::Continuous`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StandardNdobSettings {
    /// ε of `X = (ε/ν2) I`, s ([`crate::limits::OBSERVER_EPS`]).
    pub eps: f64,
}

impl Default for StandardNdobSettings {
    fn default() -> Self {
        StandardNdobSettings { eps: 0.1 }
    }
}

impl StandardNdobSettings {
    fn hybrid(self) -> NdobSettings {
        NdobSettings {
            eps: self.eps,
            jump: JumpMap::Continuous,
        }
    }
}

impl ObserverConfig for StandardNdobSettings {
    fn check(&self) -> Result<(), ObserverError> {
        check_eps(self.eps)
    }

    fn family<const N: usize>(
        &self,
        model: &Model<N>,
        gait: &Gait<N>,
    ) -> Result<Arc<dyn ObserverFamily<N>>, ObserverError> {
        self.hybrid().family(model, gait)
    }

    fn ndob<const N: usize>(&self, model: &Model<N>, gait: &Gait<N>) -> Option<Ndob> {
        self.hybrid().ndob(model, gait)
    }
}

/// The generalized-momentum observer's settings (`kind = "momentum"`, [`MomentumObserver`]):
/// ε = 1/K_O and whether its integral restarts at an impact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MomentumSettings {
    /// ε = 1/K_O, s ([`crate::limits::OBSERVER_EPS`]).
    pub eps: f64,
    /// Restart the residual's integral at an impact, so that `r⁺ = r⁻` (default); `false`: the
    /// impulse enters the residual.
    pub reset: bool,
}

impl Default for MomentumSettings {
    fn default() -> Self {
        MomentumSettings {
            eps: 0.1,
            reset: true,
        }
    }
}

impl ObserverConfig for MomentumSettings {
    fn check(&self) -> Result<(), ObserverError> {
        check_eps(self.eps)
    }

    fn family<const N: usize>(
        &self,
        model: &Model<N>,
        gait: &Gait<N>,
    ) -> Result<Arc<dyn ObserverFamily<N>>, ObserverError> {
        Ok(Arc::new(MomentumObserver {
            eps: self.eps,
            reset: self.reset,
            nu2: nu2_over_gait(model, gait),
        }))
    }
}

/// The extended-state observer's settings (`kind = "eso"`, [`ExtendedStateObserver`]):
/// ε = 1/ω_o and its rule at an impact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EsoSettings {
    /// ε = 1/ω_o, s: each output channel's time constant ([`crate::limits::OBSERVER_EPS`]).
    pub eps: f64,
    /// At an impact: `"hold"` the estimate per output channel (default) or `"zero"` it. (Not
    /// `impact`: the component's options use that word for its own impact handling.)
    pub at_impact: EsoImpact,
}

impl Default for EsoSettings {
    fn default() -> Self {
        EsoSettings {
            eps: 0.1,
            at_impact: EsoImpact::Hold,
        }
    }
}

impl ObserverConfig for EsoSettings {
    fn check(&self) -> Result<(), ObserverError> {
        check_eps(self.eps)
    }

    fn family<const N: usize>(
        &self,
        model: &Model<N>,
        gait: &Gait<N>,
    ) -> Result<Arc<dyn ObserverFamily<N>>, ObserverError> {
        Ok(Arc::new(ExtendedStateObserver {
            eps: self.eps,
            impact: self.at_impact,
            nu2: nu2_over_gait(model, gait),
            gait: Arc::new(gait.clone()),
        }))
    }
}

/// The Kalman filter's settings (`kind = "kalman"`, [`KalmanFilter`]): ε = √(r/q), the prior
/// variance and what an impact adds to it (both in units of the steady state's).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KalmanSettings {
    /// ε = √(r/q), s: the steady state's time constant ([`crate::limits::OBSERVER_EPS`]).
    pub eps: f64,
    /// The variance at the start, in units of the steady state's: 0 to 1e6 (default 10).
    pub prior: f64,
    /// What an impact adds to the variance, in the same units: 0 to 1e6 (default 10).
    pub impact_variance: f64,
}

impl Default for KalmanSettings {
    fn default() -> Self {
        KalmanSettings {
            eps: 0.1,
            prior: 10.0,
            impact_variance: 10.0,
        }
    }
}

impl ObserverConfig for KalmanSettings {
    fn check(&self) -> Result<(), ObserverError> {
        check_eps(self.eps)?;
        for (key, v) in [
            ("prior", self.prior),
            ("impact_variance", self.impact_variance),
        ] {
            if !(0.0..=1e6).contains(&v) {
                return Err(ObserverError::Setting {
                    key: Some(key.into()),
                    message: format!("{v} is not allowed: {key} must be in [0, 1e6]"),
                });
            }
        }
        Ok(())
    }

    fn family<const N: usize>(
        &self,
        model: &Model<N>,
        gait: &Gait<N>,
    ) -> Result<Arc<dyn ObserverFamily<N>>, ObserverError> {
        Ok(Arc::new(KalmanFilter {
            eps: self.eps,
            prior: self.prior,
            impact_variance: self.impact_variance,
            nu2: nu2_over_gait(model, gait),
        }))
    }
}

/// The extended Kalman filter's settings (`kind = "ekf"`, [`ExtendedKalmanFilter`]; on a
/// controller clock only): ε, the encoders' noise and the disturbance's uncertainty at the start
/// and at each impact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EkfSettings {
    /// ε, s: the slowest disturbance mode's time constant ([`crate::limits::OBSERVER_EPS`]).
    pub eps: f64,
    /// The encoders' angle noise σ_q, rad ([`crate::limits::EKF_Q_NOISE`]; default 1e-4).
    pub q_noise: f64,
    /// The velocity noise σ_q̇, rad/s ([`crate::limits::EKF_QD_NOISE`]; default 1e-3).
    pub qd_noise: f64,
    /// The disturbance's standard deviation at the start, N·m: 0 to 1e6 (default 10).
    pub prior_std: f64,
    /// What an impact adds to it (in quadrature), N·m: 0 to 1e6 (default 2).
    pub impact_std: f64,
}

impl Default for EkfSettings {
    fn default() -> Self {
        EkfSettings {
            eps: 0.1,
            q_noise: 1e-4,
            qd_noise: 1e-3,
            prior_std: 10.0,
            impact_std: 2.0,
        }
    }
}

/// `v` at `key` within `limit`, as an observer's setting error.
fn check_limit(key: &str, limit: crate::limits::Limit, v: f64) -> Result<(), ObserverError> {
    limit
        .check(v)
        .map(|_| ())
        .map_err(|message| ObserverError::Setting {
            key: Some(key.into()),
            message,
        })
}

impl ObserverConfig for EkfSettings {
    fn check(&self) -> Result<(), ObserverError> {
        use crate::limits::{EKF_DISTURBANCE_STD, EKF_QD_NOISE, EKF_Q_NOISE};
        check_eps(self.eps)?;
        check_limit("q_noise", EKF_Q_NOISE, self.q_noise)?;
        check_limit("qd_noise", EKF_QD_NOISE, self.qd_noise)?;
        check_limit("prior_std", EKF_DISTURBANCE_STD, self.prior_std)?;
        check_limit("impact_std", EKF_DISTURBANCE_STD, self.impact_std)
    }

    fn family<const N: usize>(
        &self,
        model: &Model<N>,
        gait: &Gait<N>,
    ) -> Result<Arc<dyn ObserverFamily<N>>, ObserverError> {
        Ok(Arc::new(ExtendedKalmanFilter {
            eps: self.eps,
            q_noise: self.q_noise,
            qd_noise: self.qd_noise,
            prior_std: self.prior_std,
            impact_std: self.impact_std,
            nu2: nu2_over_gait(model, gait),
        }))
    }

    fn clock_only(&self) -> bool {
        true
    }
}

/// What runs beside the nominal controller, by the name files, options and flags give: no
/// compensation (`"none"`), the ideal one with the true disturbance (`"ideal"`), or a
/// registered observer.
#[derive(Debug, Clone, PartialEq)]
pub enum ObserverKind {
    /// The nominal controller alone.
    None,
    /// Compensation with the true disturbance (`u = u_n − Π_d d`): the best any observer does.
    Ideal,
    /// An observer's estimate compensated (`u = u_n − Π_d d̂`, eq. 25).
    Observer(ObserverChoice),
}

impl ObserverKind {
    /// `name` with the observer's keys `table`. With `"none"` or `"ideal"` no observer runs and
    /// the keys are not read, but each must be a setting some observer has (a typo is refused).
    pub fn parse(name: &str, table: &toml::Table) -> Result<Self, ObserverError> {
        let kind = match name {
            "none" => ObserverKind::None,
            "ideal" => ObserverKind::Ideal,
            _ => return parse(name, table).map(ObserverKind::Observer),
        };
        let known = setting_keys();
        if let Some(k) = table.keys().find(|k| !known.contains(k)) {
            return Err(ObserverError::Setting {
                key: Some(k.clone()),
                message: format!(
                    "unknown field `{k}`: neither [observer] (kind, discretization) nor any observer has this setting (theirs: {})",
                    known.join(", ")
                ),
            });
        }
        Ok(kind)
    }

    /// The name it was chosen by.
    pub fn name(&self) -> &str {
        match self {
            ObserverKind::None => "none",
            ObserverKind::Ideal => "ideal",
            ObserverKind::Observer(c) => c.name(),
        }
    }
}

/// Every key of every registered observer's settings, sorted.
fn setting_keys() -> Vec<String> {
    let r = registry().read().unwrap_or_else(|e| e.into_inner());
    let mut keys: Vec<String> = r.iter().flat_map(|e| (e.keys)()).collect();
    keys.sort();
    keys.dedup();
    keys
}
