//! Built-in models, compiled in from the files under `models/` (so `--model rabbit` and
//! `--model models/rabbit.urdf` are the same numbers).

use super::error::ModelError;
use super::spec::{build_spec, Description, ModelSpec};

/// RABBIT URDF (Chevallereau et al. 2003).
pub const RABBIT_URDF: &str = include_str!("../../models/rabbit.urdf");
/// RABBIT biped description.
pub const RABBIT_TOML: &str = include_str!("../../models/rabbit.toml");
/// Three-link walker URDF (Grizzle, Abba, Plestan 2001).
pub const THREE_LINK_URDF: &str = include_str!("../../models/three_link.urdf");
/// Three-link walker biped description.
pub const THREE_LINK_TOML: &str = include_str!("../../models/three_link.toml");

/// Names of the built-in models.
pub const NAMES: [&str; 2] = ["rabbit", "three-link"];

/// The sources of a built-in model: URDF, description, file stem.
fn sources(name: &str) -> Option<(&'static str, &'static str, &'static str)> {
    match name {
        "rabbit" => Some((RABBIT_URDF, RABBIT_TOML, "rabbit")),
        "three-link" | "three_link" | "threelink" => {
            Some((THREE_LINK_URDF, THREE_LINK_TOML, "three_link"))
        }
        _ => None,
    }
}

/// Whether `name` names a built-in model (without building it).
pub fn is_builtin(name: &str) -> bool {
    sources(name).is_some()
}

/// The spec of a built-in model, or `None` if `name` is not built in.
pub fn spec(name: &str) -> Option<Result<ModelSpec, ModelError>> {
    let (urdf, toml, file) = sources(name)?;
    Some(
        Description::from_toml(toml, &format!("<built-in>/models/{file}.toml"))
            .and_then(|d| build_spec(urdf, &format!("<built-in>/models/{file}.urdf"), &d)),
    )
}
