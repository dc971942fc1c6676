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
        "three-link",
        include_str!("../../models/gaits/three-link.toml"),
    ),
];

/// The text of a shipped gait by name.
pub fn gait_text(name: &str) -> Option<&'static str> {
    GAITS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}
