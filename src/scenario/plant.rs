//! `[plant]`'s types: which plant a scenario runs on, and the floating plant's settings (the
//! run itself: `scenario/floating.rs`).

use crate::plant::{ContactSpec, Method};
use serde::{Deserialize, Serialize};

/// Which plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// The paper's model: the stance foot pinned, rigid impacts.
    #[default]
    Pinned,
    /// The robot free in the plane, both feet on a contact law.
    Floating,
}

/// What the observer does through a compliant impact on the floating plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantImpact {
    /// Frozen until the impact has settled (the component's hold rule).
    #[default]
    Hold,
    /// Its jump map at the switch, then on through the impact.
    Jump,
}

/// `[plant]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// Pinned (default) or floating.
    #[serde(default)]
    pub kind: PlantKind,
    /// The contact law (floating).
    pub contact: Option<ContactSpec>,
    /// The integration step, s (floating).
    pub dt: Option<f64>,
    /// The integration method (floating).
    pub method: Option<Method>,
    /// The observer through a compliant impact (floating).
    pub impact: Option<PlantImpact>,
}
