//! The shipped gaits, compiled in from `models/gaits/` (each reproducible by the command in
//! its header and in the README).

/// `(name, file text)` of each shipped gait.
pub const GAITS: &[(&str, &str)] = &[
    ("rabbit", include_str!("../../models/gaits/rabbit.toml")),
    (
        "rabbit-efficient",
        include_str!("../../models/gaits/rabbit-efficient.toml"),
    ),
    (
        "rabbit-mujoco",
        include_str!("../../models/gaits/rabbit-mujoco.toml"),
    ),
    (
        "rabbit-mujoco-strict",
        include_str!("../../models/gaits/rabbit-mujoco-strict.toml"),
    ),
    (
        "rabbit-mujoco-stiff",
        include_str!("../../models/gaits/rabbit-mujoco-stiff.toml"),
    ),
    (
        "three-link",
        include_str!("../../models/gaits/three-link.toml"),
    ),
];

/// The text of a shipped gait by name.
pub fn gait_text(name: &str) -> Option<&'static str> {
    GAITS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The name a shipped gait is reported by (`<built-in>/models/gaits/{name}.toml`).
pub fn builtin_path(name: &str) -> String {
    format!("<built-in>/models/gaits/{name}.toml")
}

/// A gait by shipped name or file path (`path` is the file to read when `name` is not a
/// shipped gait; callers pass `name` itself, or `name` resolved against a scenario's folder):
/// the parsed file and the path to report.
pub fn load(name: &str, path: &str) -> Result<(super::GaitFile, String), super::GaitError> {
    let reported = reported_path(name, path);
    match gait_text(name) {
        Some(text) => Ok((super::GaitFile::parse(text, &reported)?, reported)),
        None => Ok((super::GaitFile::read(path)?, reported)),
    }
}

/// The path [`load`] reports for `name` (read from `path` when it is not a shipped gait).
pub fn reported_path(name: &str, path: &str) -> String {
    match gait_text(name) {
        Some(_) => builtin_path(name),
        None => path.to_string(),
    }
}
