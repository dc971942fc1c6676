//! What `urdf-rs` does not read from a URDF: `<transmission>` elements (a motor's inertia and
//! gear ratio, from which the reflected rotor inertia follows) — and a guard on the nesting
//! depth and the element count, so that a hostile file is refused before the recursive parser
//! could exhaust its stack or the memory (its tree takes ~150× the text's size). It also reads
//! URDFs as the field's tools do (Drake, Pinocchio): a `<limit>` without the `velocity` the
//! model never uses gets `velocity="0"` for the parser, and that and any joint `<dynamics>`
//! (damping, friction: not modelled) are reported, with the joint and the line.
//!
//! Transmissions are read in both ROS conventions (`ros-controls/ros_control`'s
//! `transmission_interface` and the older one): `<mechanicalReduction>` directly in the
//! transmission or in its `<actuator>`, `<motorInertia>` in the actuator.

use super::error::ModelError;
use quick_xml::events::Event;
use quick_xml::Reader;

/// Deepest element nesting accepted (a URDF needs about 5).
pub const MAX_DEPTH: usize = 64;

/// Most elements accepted in one URDF: a planar biped's has a few hundred, a full humanoid's with
/// collision primitives some thousands. (A 32 MiB file of empty elements held ~4.8 GB in the
/// parser's tree before this bound.)
pub const MAX_ELEMENTS: usize = 100_000;

/// One `<transmission>`: the joint it drives and what it says about the motor.
#[derive(Debug, Clone, PartialEq)]
pub struct Transmission {
    /// The transmission's `name`.
    pub name: String,
    /// The joint it drives (its first `<joint name>`).
    pub joint: String,
    /// `<mechanicalReduction>` (1 if absent): joint speed × reduction = motor speed.
    pub reduction: f64,
    /// `<motorInertia>`, kg·m² (0 if absent).
    pub motor_inertia: f64,
}

impl Transmission {
    /// The motor's inertia as seen at the joint: `motorInertia × mechanicalReduction²`.
    pub fn reflected_inertia(&self) -> f64 {
        self.motor_inertia * self.reduction * self.reduction
    }
}

/// What [`scan`] read.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scan {
    /// The `<transmission>` elements.
    pub transmissions: Vec<Transmission>,
    /// The text for the parser: the URDF with `velocity="0"` added to each `<limit>` without
    /// one (`None`: the URDF as it is).
    pub patched: Option<String>,
    /// What of the URDF the model leaves out, in words (the joint and the line each).
    pub ignored: Vec<String>,
}

/// The 1-based line of byte `pos` of `text`.
fn line_at(text: &str, pos: usize) -> usize {
    1 + text.as_bytes()[..pos.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// Check the nesting depth and read every `<transmission>` of URDF text, and what the model
/// leaves out ([`Scan`]).
pub fn scan(text: &str, path: &str) -> Result<Scan, ModelError> {
    let bad = |reason: String| ModelError::Urdf {
        path: path.to_string(),
        reason,
    };
    let mut reader = Reader::from_str(text);
    let mut depth = 0usize;
    let mut elements = 0usize;
    let mut out = Vec::new();
    // The transmission being read, the element whose text is wanted, and the text.
    let mut current: Option<Transmission> = None;
    let mut field: Option<&'static str> = None;
    // The robot's joint being read (outside transmissions), the byte offsets where a
    // `velocity` goes, and what is left out.
    let mut joint = String::new();
    let mut inserts: Vec<usize> = Vec::new();
    let mut ignored = Vec::new();
    loop {
        let event = reader
            .read_event()
            .map_err(|e| bad(format!("at byte {}: {e}", reader.buffer_position())))?;
        match event {
            Event::Start(ref e) | Event::Empty(ref e) => {
                elements += 1;
                if elements > MAX_ELEMENTS {
                    return Err(bad(format!(
                        "has more than {MAX_ELEMENTS} elements (a robot's URDF has hundreds to a few thousand): refused before it is parsed"
                    )));
                }
                let name = e.local_name();
                let tag = name.as_ref();
                let attr = |key: &str| -> Result<Option<String>, ModelError> {
                    e.try_get_attribute(key)
                        .map_err(|x| bad(x.to_string()))?
                        .map(|a| a.unescape_value().map(|v| v.into_owned()))
                        .transpose()
                        .map_err(|x| bad(x.to_string()))
                };
                let end = reader.buffer_position() as usize;
                match (tag, current.as_mut()) {
                    (b"joint", None) => joint = attr("name")?.unwrap_or_default(),
                    (b"limit", None) if attr("velocity")?.is_none() => {
                        // Before the tag's `/>` or `>`.
                        let close = if matches!(event, Event::Empty(_)) {
                            2
                        } else {
                            1
                        };
                        inserts.push(end.saturating_sub(close));
                        ignored.push(format!(
                            "joint '{joint}': <limit> has no velocity (line {}); the model does not use it (read as 0)",
                            line_at(text, end)
                        ));
                    }
                    (b"dynamics", None) => {
                        let num = |k: &str| -> Result<f64, ModelError> {
                            Ok(attr(k)?.and_then(|v| v.trim().parse().ok()).unwrap_or(0.0))
                        };
                        let (damping, friction) = (num("damping")?, num("friction")?);
                        if damping != 0.0 || friction != 0.0 {
                            ignored.push(format!(
                                "joint '{joint}': <dynamics damping=\"{damping}\" friction=\"{friction}\"> (line {}) is not modelled: the joints move without damping or friction",
                                line_at(text, end)
                            ));
                        }
                    }
                    (b"transmission", None) => {
                        current = Some(Transmission {
                            name: attr("name")?.unwrap_or_default(),
                            joint: String::new(),
                            reduction: 1.0,
                            motor_inertia: 0.0,
                        });
                    }
                    (b"joint", Some(t)) if t.joint.is_empty() => {
                        t.joint = attr("name")?.unwrap_or_default();
                    }
                    (b"mechanicalReduction", Some(_)) => field = Some("mechanicalReduction"),
                    (b"motorInertia", Some(_)) => field = Some("motorInertia"),
                    _ => {}
                }
                if matches!(event, Event::Empty(_)) {
                    continue;
                }
                depth += 1;
                if depth > MAX_DEPTH {
                    return Err(ModelError::TooDeep {
                        path: path.to_string(),
                        depth,
                        max: MAX_DEPTH,
                    });
                }
            }
            Event::Text(t) => {
                if let (Some(f), Some(tr)) = (field, current.as_mut()) {
                    let raw = t.decode().map_err(|x| bad(x.to_string()))?;
                    let v: f64 = raw.trim().parse().map_err(|_| {
                        bad(format!(
                            "transmission '{}': <{f}> '{}' is not a number",
                            tr.name,
                            raw.trim()
                        ))
                    })?;
                    if !(v.is_finite() && v >= 0.0) || (f == "mechanicalReduction" && v == 0.0) {
                        return Err(bad(format!(
                            "transmission '{}': <{f}> {v} must be a positive number",
                            tr.name
                        )));
                    }
                    match f {
                        "mechanicalReduction" => tr.reduction = v,
                        _ => tr.motor_inertia = v,
                    }
                }
            }
            Event::End(e) => {
                depth = depth.saturating_sub(1);
                field = None;
                if e.local_name().as_ref() == b"transmission" {
                    if let Some(t) = current.take() {
                        if t.joint.is_empty() {
                            return Err(bad(format!(
                                "transmission '{}' names no <joint name=\"…\">",
                                t.name
                            )));
                        }
                        out.push(t);
                    }
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    Ok(Scan {
        transmissions: out,
        patched: (!inserts.is_empty()).then(|| with_velocities(text, &inserts)),
        ignored,
    })
}

/// `text` with ` velocity="0"` at each byte offset of `inserts` (ascending).
fn with_velocities(text: &str, inserts: &[usize]) -> String {
    let mut t = String::with_capacity(text.len() + 16 * inserts.len());
    let mut at = 0;
    for &i in inserts {
        t.push_str(&text[at..i]);
        t.push_str(" velocity=\"0\"");
        at = i;
    }
    t.push_str(&text[at..]);
    t
}
