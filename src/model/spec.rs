//! Loading a planar biped from URDF plus a small biped description (sidecar TOML),
//! into a size-independent [`ModelSpec`] that [`crate::model::Model`] is built from.

use super::error::ModelError;
use super::reroot::{add_point_frame, mirror_pairs, reroot, rpy_matrix, LinkPoint};
use super::urdf_scan;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::f64::consts::PI;
use std::path::Path;

/// One moving body: a URDF link attached by a revolute joint, with every link
/// welded to it by fixed joints merged in.
#[derive(Debug, Clone, PartialEq)]
pub struct BodySpec {
    /// The URDF link that carries the joint.
    pub link: String,
    /// The URDF name of the joint that moves this body.
    pub joint: String,
    /// Parent body, `None` for the stance-foot pivot body.
    pub parent: Option<usize>,
    /// Joint position in the parent body frame, `(x, z)` in metres.
    pub offset: [f64; 2],
    /// Planar angle of the body frame in the parent frame at `q = 0` (counter-clockwise
    /// from x towards z, radians).
    pub angle0: f64,
    /// `+1` or `-1`: the body turns by `sign · q` (planar, counter-clockwise) when the joint turns by `q`.
    pub sign: f64,
    /// Mass in kg.
    pub mass: f64,
    /// Centre of mass in the body frame `(x, z)`.
    pub com: [f64; 2],
    /// Rotational inertia about the centre of mass, about the plane normal, kg·m².
    pub inertia: f64,
    /// Effort limit from the URDF (`<limit effort>`), N·m, if given and positive.
    pub effort: Option<f64>,
}

/// A named point with orientation rigidly attached to a body (every URDF link is one).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSpec {
    /// Its name.
    pub name: String,
    /// The body it is fixed on.
    pub body: usize,
    /// Its position in the body frame, m.
    pub offset: [f64; 2],
    /// Its angle to the body frame, rad.
    pub angle: f64,
}

/// What a biped needs beyond URDF: the sidecar TOML (see `models/*.toml`).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Description {
    /// Short name of the model (defaults to the URDF robot name).
    pub name: Option<String>,
    /// Path of the URDF, relative to the description file.
    pub urdf: Option<String>,
    /// The frame at the tip of the swing leg (the switching surface is its height): a frame
    /// name, or a point `{ link, point }` (then the frame is called `swing_foot`).
    pub swing_foot: FrameRef,
    /// The hip frame (where the paper pushes): a frame name or a point (then called `hip`).
    pub hip: FrameRef,
    /// The torso link, used for torso-angle fall checks.
    pub torso: Option<String>,
    /// Pairs of links that swap roles at impact (stance leg ↔ swing leg); for a torso-rooted
    /// URDF they are found from the two leg chains when not given.
    #[serde(default)]
    pub mirror: Vec<[String; 2]>,
    /// The standing leg's contact point, for a URDF rooted at the torso or pelvis (the
    /// floating-base convention): the model is re-rooted there ([`super::reroot`]).
    pub stance_foot: Option<LinkPoint>,
    /// Extra named frames: `name = { link, point }`.
    #[serde(default)]
    pub points: BTreeMap<String, LinkPoint>,
    /// Coulomb friction coefficient of the foot–ground contact.
    #[serde(default = "default_mu")]
    pub mu: f64,
    /// Actuator torque limit, N·m: one number for all actuated joints, or one per actuated joint.
    pub torque_limit: Option<TorqueLimit>,
    /// Reflected rotor inertia added to each actuated joint's diagonal of M (kg·m²): one value
    /// or one per actuated joint; absent: from the URDF's `<transmission>`s, else 0.
    pub rotor_inertia: Option<TorqueLimit>,
    /// Gravitational acceleration (m/s², along −z), default 9.81.
    #[serde(default = "default_gravity")]
    pub gravity: f64,
    /// What ends a step: the swing foot reaching the ground (the default) or the phase.
    #[serde(default)]
    pub touchdown: Touchdown,
}

/// What ends a step (the switching surface).
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Touchdown {
    /// The swing foot's downward crossing of the ground, ahead of the stance foot and past
    /// mid-step (eq. 5); a crossing elsewhere is a scuff, i.e. a fall.
    #[default]
    Foot,
    /// The phase variable reaching θ⁻, for legs that cannot clear the ground mid-step (the
    /// straight-legged three-link walker, whose swing leg is taken to pass through the ground,
    /// as in the literature). The swing foot must then be at the ground: within
    /// [`PHASE_TOUCHDOWN_TOLERANCE`] of it, else the step ends in a fall.
    Phase,
}

/// How far (m) from the ground the swing foot may be when a phase touchdown ends the step.
pub const PHASE_TOUCHDOWN_TOLERANCE: f64 = 0.01;

fn default_mu() -> f64 {
    0.7
}
fn default_gravity() -> f64 {
    9.81
}

/// A frame named in a description: an existing frame (link) name, or a point on a link.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(
    untagged,
    expecting = "expected a frame's name (\"torso\") or a point on a link ({ link = \"torso\", point = [x, y, z] })"
)]
pub enum FrameRef {
    /// A frame (every URDF link is one).
    Name(String),
    /// A point on a link, which becomes a frame of its own.
    Point(LinkPoint),
}

/// Where the rotor inertia of a model comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RotorInertiaSource {
    /// No rotor inertia.
    None,
    /// The description's `rotor_inertia`.
    Description,
    /// The URDF's `<transmission>`s: `motorInertia × mechanicalReduction²`.
    Transmission,
}

/// A value given as one number for every actuated joint or one per actuated joint.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(
    untagged,
    expecting = "expected one number for every actuated joint, or a list of one per actuated joint"
)]
pub enum TorqueLimit {
    /// One limit for every actuated joint, N·m.
    All(f64),
    /// One limit per actuated joint, N·m.
    PerJoint(Vec<f64>),
}

/// A validated, size-independent planar biped.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSpec {
    /// Its name.
    pub name: String,
    /// The bodies in joint order.
    pub bodies: Vec<BodySpec>,
    /// Every frame.
    pub frames: Vec<FrameSpec>,
    /// Gravity, m/s².
    pub gravity: f64,
    /// Friction coefficient.
    pub mu: f64,
    /// Torque limit of each actuated joint (joints 2..N), N·m.
    pub torque_limit: Vec<f64>,
    /// Reflected rotor inertia of each actuated joint (joints 2..N), kg·m².
    pub rotor_inertia: Vec<f64>,
    /// Where it came from.
    pub rotor_inertia_source: RotorInertiaSource,
    /// What each coordinate is, in words (relative to the URDF).
    pub coordinates: Vec<String>,
    /// The swing-foot frame.
    pub swing_foot: usize,
    /// The hip frame.
    pub hip: usize,
    /// The torso frame.
    pub torso: Option<usize>,
    /// Body permutation of the leg swap: physical body of new body `b` is old body `mirror[b]`.
    pub mirror: Vec<usize>,
    /// Relabelling `q⁺ = R q⁻ + c`.
    pub relabel_matrix: Vec<Vec<f64>>,
    /// `c` of the relabelling.
    pub relabel_offset: Vec<f64>,
    /// What ends a step.
    pub touchdown: Touchdown,
    /// What of the URDF the model leaves out, in words (a `<limit>` without `velocity`, joint
    /// damping and friction), each with its joint and line.
    pub ignored: Vec<String>,
}

const AXIS_TOL: f64 = 1e-9;

/// The hip and the torso given by another frame's name (`hip = "torso"`) are also frames under
/// their role's name, as they are when given by a point: scenario files say `frame = "hip"`
/// either way. (Not the swing foot: the fall rules tell a foot by its index.)
fn alias_roles(frames: &mut Vec<FrameSpec>, desc: &Description) {
    let torso = desc.torso.clone().map(FrameRef::Name);
    for (role, given) in [("hip", Some(&desc.hip)), ("torso", torso.as_ref())] {
        if let Some(FrameRef::Name(n)) = given {
            if n != role && !frames.iter().any(|f| f.name == role) {
                if let Some(f) = frames.iter().find(|f| &f.name == n).cloned() {
                    frames.push(FrameSpec {
                        name: role.to_string(),
                        ..f
                    });
                }
            }
        }
    }
}

/// Planar (counter-clockwise in x–z) angle of a URDF rotation that must be about y.
fn planar_angle(rpy: &[f64; 3], joint: &str) -> Result<f64, ModelError> {
    let r = rpy_matrix(rpy);
    let ey = r * Vector3::y();
    if (ey - Vector3::y()).norm() > 1e-9 {
        return Err(ModelError::NonPlanar {
            joint: joint.to_string(),
            reason: format!(
                "origin rpy {rpy:?} is not a rotation about y; a planar model may only rotate frames about y"
            ),
        });
    }
    // A rotation about +y by φ turns z towards x: clockwise in the (x, z) plane.
    Ok(-r[(0, 2)].atan2(r[(0, 0)]))
}

fn rot(a: f64, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = a.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

fn wrap(a: f64) -> f64 {
    let mut x = (a + PI).rem_euclid(2.0 * PI) - PI;
    if x <= -PI + 1e-15 {
        x += 2.0 * PI;
    }
    x
}

fn finite(link: &str, what: &str, v: &[f64]) -> Result<(), ModelError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(ModelError::NotFinite {
            link: link.to_string(),
            what: what.to_string(),
        })
    }
}

impl Description {
    /// Parse a biped description from TOML text; `path` names the file in errors.
    pub fn from_toml(text: &str, path: &str) -> Result<Self, ModelError> {
        let d: Description = toml::from_str(text).map_err(|e| ModelError::Description {
            path: path.to_string(),
            reason: crate::input::toml_error(text, &e),
        })?;
        let bad = |reason: String| ModelError::Description {
            path: path.to_string(),
            reason,
        };
        // The ranges are crate::limits' (shared with the rest of the crate).
        use crate::limits::{self, Limit};
        let within = |key: &str, v: f64, limit: &Limit| {
            limit
                .check(v)
                .map(|_| ())
                .map_err(|m| bad(format!("{key}: {m}")))
        };
        within("mu", d.mu, &limits::FRICTION)?;
        within("gravity", d.gravity, &limits::GRAVITY)?;
        for (key, value, limit) in [
            ("rotor_inertia", &d.rotor_inertia, &limits::ROTOR_INERTIA),
            ("torque_limit", &d.torque_limit, &limits::TORQUE_LIMIT),
        ] {
            match value {
                Some(TorqueLimit::All(v)) => within(key, *v, limit)?,
                Some(TorqueLimit::PerJoint(v)) => {
                    for (i, x) in v.iter().enumerate() {
                        within(&format!("{key}[{i}]"), *x, limit)?;
                    }
                }
                None => {}
            }
        }
        Ok(d)
    }
}

/// Load a model from a description TOML file (which names its URDF) or a URDF file
/// (whose description is the `.toml` of the same stem beside it).
pub fn load_path(path: &Path) -> Result<ModelSpec, ModelError> {
    let read = |p: &Path| {
        let is_urdf = !p
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        let limit = match is_urdf {
            true => crate::input::MAX_URDF_FILE,
            false => crate::input::MAX_TEXT_FILE,
        };
        crate::input::read_text(p, limit).map_err(|reason| ModelError::Io {
            path: p.display().to_string(),
            reason,
        })
    };
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let (urdf_path, desc_path) = match ext.as_str() {
        "toml" => {
            let text = read(path)?;
            let d = Description::from_toml(&text, &path.display().to_string())?;
            let urdf = d.urdf.clone().ok_or_else(|| ModelError::Description {
                path: path.display().to_string(),
                reason: "missing key 'urdf' (the URDF file, relative to this file)".into(),
            })?;
            let base = path.parent().unwrap_or(Path::new("."));
            (base.join(urdf), path.to_path_buf())
        }
        "urdf" | "xml" => (path.to_path_buf(), path.with_extension("toml")),
        _ => {
            return Err(ModelError::Description {
                path: path.display().to_string(),
                reason: "a model is a biped description (.toml) or a URDF (.urdf, .xml) with its description beside it".into(),
            });
        }
    };
    let urdf_text = read(&urdf_path)?;
    let desc_text = read(&desc_path).map_err(|e| match e {
        ModelError::Io { path, reason } => ModelError::Io {
            path,
            reason: format!(
                "{reason} (a URDF needs a biped description beside it: {} with swing_foot and hip, and stance_foot for a URDF rooted at the torso or pelvis, or mirror for one rooted at the stance foot; see docs/models.md)",
                desc_path.display()
            ),
        },
        e => e,
    })?;
    let desc = Description::from_toml(&desc_text, &desc_path.display().to_string())?;
    build_spec(&urdf_text, &urdf_path.display().to_string(), &desc)
}

struct LinkInertial {
    mass: f64,
    com: [f64; 2],
    inertia: f64,
}

/// Build and validate a model from URDF text and a biped description.
pub fn build_spec(
    urdf_text: &str,
    urdf_path: &str,
    desc: &Description,
) -> Result<ModelSpec, ModelError> {
    // The nesting depth first: the URDF parser recurses.
    let scan = urdf_scan::scan(urdf_text, urdf_path)?;
    let transmissions = scan.transmissions;
    let mut robot = urdf_rs::read_from_string(scan.patched.as_deref().unwrap_or(urdf_text))
        .map_err(|e| ModelError::Urdf {
            path: urdf_path.to_string(),
            reason: e.to_string().trim().replace('\n', " "),
        })?;
    // Points named in the description become frames (massless links on fixed joints).
    let mut named = |frame: &FrameRef, default: &str| -> Result<(String, String), ModelError> {
        Ok(match frame {
            FrameRef::Name(n) => (n.clone(), n.clone()),
            FrameRef::Point(p) => {
                add_point_frame(&mut robot, default, p, default)?;
                (default.to_string(), p.link.clone())
            }
        })
    };
    let (swing_foot, swing_link) = named(&desc.swing_foot, "swing_foot")?;
    let (hip, _) = named(&desc.hip, "hip")?;
    for (name, p) in &desc.points {
        add_point_frame(&mut robot, name, p, &format!("points.{name}"))?;
    }
    let mut mirror = desc.mirror.clone();
    let (mut inverted, mut rerooted, mut moved) = (Vec::new(), None, HashMap::new());
    if let Some(stance) = &desc.stance_foot {
        if !robot.links.iter().any(|l| l.name == "stance_foot") {
            add_point_frame(&mut robot, "stance_foot", stance, "stance_foot")?;
        }
        let r = reroot(&robot, stance)?;
        robot = r.robot;
        inverted = r.inverted;
        moved = r.moved;
        rerooted = Some(stance.link.clone());
        if mirror.is_empty() {
            mirror = mirror_pairs(&robot, &swing_link)?;
        }
    } else if let Some(reason) = torso_rooted(&robot) {
        return Err(ModelError::Root(reason));
    }
    let desc = &Description {
        swing_foot: FrameRef::Name(swing_foot),
        hip: FrameRef::Name(hip),
        mirror,
        ..desc.clone()
    };
    let (link_index, parent_joint, children) = joint_tree(&robot, urdf_path)?;
    let (pivot, pivot_name, pivot_axis) = pivot_of(&robot, &parent_joint, &children)?;

    let inertial = link_inertials(&robot)?;
    let (mut bodies, link_place) = bodies_from_pivot(
        &robot,
        &link_index,
        &children,
        pivot,
        &pivot_name,
        pivot_axis,
    )?;
    merge_inertials(&mut bodies, &link_place, &inertial)?;

    let mut frames: Vec<FrameSpec> = link_place
        .iter()
        .enumerate()
        .filter_map(|(li, p)| {
            p.map(|(body, offset, angle)| {
                let name = robot.links[li].name.clone();
                // A link whose frame re-rooting moved keeps its frame at the URDF's link origin.
                let (offset, angle) = match moved.get(&name) {
                    Some((o, a)) => {
                        let d = rot(angle, *o);
                        ([offset[0] + d[0], offset[1] + d[1]], angle + a)
                    }
                    None => (offset, angle),
                };
                FrameSpec {
                    name,
                    body,
                    offset,
                    angle,
                }
            })
        })
        .collect();
    alias_roles(&mut frames, desc);
    let find_frame = |name: &str, role: &str| -> Result<usize, ModelError> {
        frames
            .iter()
            .position(|f| f.name == name)
            .ok_or_else(|| ModelError::UnknownFrame {
                name: name.to_string(),
                role: role.to_string(),
                available: frames
                    .iter()
                    .map(|f| f.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    };
    let frame_name = |f: &FrameRef| match f {
        FrameRef::Name(n) => n.clone(),
        FrameRef::Point(p) => p.link.clone(),
    };
    let swing_foot = find_frame(&frame_name(&desc.swing_foot), "swing_foot")?;
    let hip = find_frame(&frame_name(&desc.hip), "hip")?;
    let torso = desc
        .torso
        .as_deref()
        .map(|t| find_frame(t, "torso"))
        .transpose()?;

    let (torque_limit, rotor_inertia, rotor_inertia_source) =
        actuation(desc, &bodies, &transmissions)?;

    let coordinates = coordinate_names(&bodies, rerooted.as_deref(), &inverted);
    let mut spec = ModelSpec {
        coordinates,
        name: desc.name.clone().unwrap_or_else(|| robot.name.clone()),
        bodies,
        frames,
        gravity: desc.gravity,
        mu: desc.mu,
        torque_limit,
        rotor_inertia,
        rotor_inertia_source,
        swing_foot,
        hip,
        torso,
        mirror: Vec::new(),
        relabel_matrix: Vec::new(),
        relabel_offset: Vec::new(),
        touchdown: desc.touchdown,
        ignored: scan.ignored,
    };
    swing_foot_beyond_hip(&spec)?;
    let mirror = mirror_permutation(&spec, &desc.mirror)?;
    let (r, c) = relabelling(&spec, &mirror)?;
    spec.mirror = mirror;
    spec.relabel_matrix = r;
    spec.relabel_offset = c;
    Ok(spec)
}

/// The swing foot hangs from the hip on the other leg: its link is not on the chain from the
/// stance contact to the hip frame (that chain is the stance leg).
fn swing_foot_beyond_hip(spec: &ModelSpec) -> Result<(), ModelError> {
    let (foot, hip) = (&spec.frames[spec.swing_foot], &spec.frames[spec.hip]);
    let mut chain = Vec::new();
    // A hip frame at a body's joint is also on the parent's end (as the swing thigh's origin).
    let at_joint = hip.offset[0].hypot(hip.offset[1]) < 1e-9;
    let mut b = match spec.bodies[hip.body].parent {
        Some(p) if at_joint => Some(p),
        _ => Some(hip.body),
    };
    while let Some(x) = b {
        chain.push(x);
        b = spec.bodies[x].parent;
    }
    if !chain.contains(&foot.body) {
        return Ok(());
    }
    let links: Vec<&str> = chain
        .iter()
        .rev()
        .map(|&x| spec.bodies[x].link.as_str())
        .collect();
    Err(ModelError::Invalid(format!(
        "swing_foot is on link '{}', which is on the stance leg (the links from the stance contact to the hip frame: {}): the swing foot is the other leg's contact point, on that leg's last link (the mirror of the stance foot's)",
        spec.bodies[foot.body].link,
        links.join(" → ")
    )))
}

/// What each coordinate is, in words: the pivot (or, re-rooted, the pitch of the stance link)
/// and each joint's URDF angle (`inverted`: turned round by re-rooting).
fn coordinate_names(
    bodies: &[BodySpec],
    rerooted: Option<&str>,
    inverted: &[String],
) -> Vec<String> {
    bodies
        .iter()
        .enumerate()
        .map(|(i, b)| match (rerooted, i) {
            (Some(link), 0) => format!(
                "pitch of link '{link}' about +y, at the stance contact (+ turns the link's z axis towards +x)"
            ),
            (None, 0) => format!("URDF joint '{}', the stance-foot pivot", b.joint),
            _ if inverted.contains(&b.joint) => format!(
                "URDF joint '{}', its angle and sign (inverted by re-rooting: it turns its URDF parent relative to its child, about the reversed axis)",
                b.joint
            ),
            _ => format!("URDF joint '{}', its angle and sign", b.joint),
        })
        .collect()
}

/// The URDF's tree: each link's index by name, its parent joint, and each link's child
/// joints; names defined twice, unknown links, closed loops and unsupported joint types refused.
#[allow(clippy::type_complexity)]
fn joint_tree<'a>(
    robot: &'a urdf_rs::Robot,
    urdf_path: &str,
) -> Result<(HashMap<&'a str, usize>, Vec<Option<usize>>, Vec<Vec<usize>>), ModelError> {
    let mut link_index: HashMap<&str, usize> = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            return Err(ModelError::Urdf {
                path: urdf_path.to_string(),
                reason: format!("link '{}' is defined twice", l.name),
            });
        }
    }
    // Joint names are the coordinates' names (CSV columns, scenario keys): one each.
    let mut joint_names: HashMap<&str, usize> = HashMap::new();
    for j in &robot.joints {
        if joint_names.insert(j.name.as_str(), 0).is_some() {
            return Err(ModelError::Urdf {
                path: urdf_path.to_string(),
                reason: format!("joint '{}' is defined twice", j.name),
            });
        }
    }
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (j, joint) in robot.joints.iter().enumerate() {
        let p = *link_index
            .get(joint.parent.link.as_str())
            .ok_or_else(|| ModelError::Urdf {
                path: urdf_path.to_string(),
                reason: format!(
                    "joint '{}' names unknown parent link '{}'",
                    joint.name, joint.parent.link
                ),
            })?;
        let c = *link_index
            .get(joint.child.link.as_str())
            .ok_or_else(|| ModelError::Urdf {
                path: urdf_path.to_string(),
                reason: format!(
                    "joint '{}' names unknown child link '{}'",
                    joint.name, joint.child.link
                ),
            })?;
        if parent_joint[c].is_some() {
            return Err(ModelError::Root(format!(
                "link '{}' is the child of more than one joint (closed loops are not supported)",
                joint.child.link
            )));
        }
        parent_joint[c] = Some(j);
        children[p].push(j);
        use urdf_rs::JointType as T;
        match joint.joint_type {
            T::Revolute | T::Continuous | T::Fixed => {}
            ref other => {
                return Err(ModelError::UnsupportedJoint {
                    joint: joint.name.clone(),
                    kind: format!("{other:?}").to_lowercase(),
                })
            }
        }
    }
    Ok((link_index, parent_joint, children))
}

/// When a description has no `stance_foot`: why the URDF cannot be the stance-phase tree as it
/// is, if it is written the floating-base way (rooted at a link with mass, or hanging from a
/// floating, planar or prismatic joint), with what to add to the description.
fn torso_rooted(robot: &urdf_rs::Robot) -> Option<String> {
    let is_child = |l: &str| robot.joints.iter().any(|j| j.child.link == l);
    let roots: Vec<&urdf_rs::Link> = robot.links.iter().filter(|l| !is_child(&l.name)).collect();
    let [root] = roots[..] else { return None };
    let base = robot.joints.iter().find(|j| {
        j.parent.link == root.name
            && matches!(
                j.joint_type,
                urdf_rs::JointType::Floating
                    | urdf_rs::JointType::Planar
                    | urdf_rs::JointType::Prismatic
            )
    });
    let how = match (root.inertial.mass.value != 0.0, base) {
        (true, _) => format!(
            "its root link '{}' has mass {} kg",
            root.name, root.inertial.mass.value
        ),
        (false, Some(j)) => format!(
            "its root link '{}' carries the robot on joint '{}' of type {}",
            root.name,
            j.name,
            format!("{:?}", j.joint_type).to_lowercase()
        ),
        (false, None) => return None,
    };
    let leaves: Vec<&str> = robot
        .links
        .iter()
        .filter(|l| {
            // A point frame (a massless child) does not make a link an inner one.
            let heavy = |c: &str| {
                robot
                    .links
                    .iter()
                    .any(|x| x.name == c && x.inertial.mass.value > 0.0)
            };
            l.inertial.mass.value > 0.0
                && !robot
                    .joints
                    .iter()
                    .any(|j| j.parent.link == l.name && heavy(&j.child.link))
        })
        .map(|l| l.name.as_str())
        .collect();
    Some(format!(
        "the URDF is written the floating-base way ({how}) and the description has no stance_foot: add `stance_foot = {{ link = \"…\", point = [x, y, z] }}` to the description, the standing leg's contact point in that link's frame (the legs end at: {}), and the model is re-rooted there; or root the URDF at a massless ground link with the stance-foot pivot",
        leaves.join(", ")
    ))
}

/// The stance-foot pivot: the one revolute joint from the one massless root link (the ground),
/// about ±y: its index, name and axis.
fn pivot_of(
    robot: &urdf_rs::Robot,
    parent_joint: &[Option<usize>],
    children: &[Vec<usize>],
) -> Result<(usize, String, [f64; 3]), ModelError> {
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    if roots.len() != 1 {
        let names: Vec<&str> = roots
            .iter()
            .map(|&i| robot.links[i].name.as_str())
            .collect();
        return Err(ModelError::Root(format!(
            "expected one root link (the ground, e.g. 'world'), found {}: {}",
            roots.len(),
            names.join(", ")
        )));
    }
    let root = roots[0];
    let root_name = robot.links[root].name.clone();
    if robot.links[root].inertial.mass.value != 0.0 {
        return Err(ModelError::Root(format!(
            "the root link '{}' has mass {} kg; the root is the ground and must be massless",
            root_name, robot.links[root].inertial.mass.value
        )));
    }
    if children[root].len() != 1 {
        let names: Vec<&str> = children[root]
            .iter()
            .map(|&j| robot.joints[j].name.as_str())
            .collect();
        return Err(ModelError::Root(format!(
            "the root link '{}' must connect to the robot by exactly one revolute joint (the stance-foot pivot); found {}: [{}]",
            root_name,
            names.len(),
            names.join(", ")
        )));
    }
    let pivot = children[root][0];
    {
        let pj = &robot.joints[pivot];
        if pj.joint_type == urdf_rs::JointType::Fixed {
            return Err(ModelError::Root(format!(
                "the joint '{}' from the root link '{}' is fixed; it must be the revolute stance-foot pivot",
                pj.name, root_name
            )));
        }
    }
    let pivot_name = robot.joints[pivot].name.clone();
    let pivot_axis = normalised_axis(&robot.joints[pivot])?;
    if pivot_axis[1].abs() < 1.0 - AXIS_TOL {
        return Err(ModelError::NonPlanar {
            joint: pivot_name,
            reason: format!(
                "the pivot axis {pivot_axis:?} is not along ±y; hzd-ndob models motion in the x–z plane"
            ),
        });
    }
    Ok((pivot, pivot_name, pivot_axis))
}

/// Each link's inertial data in its frame, planar (mass, x–z centre of mass, inertia about y),
/// checked finite and not negative.
fn link_inertials(robot: &urdf_rs::Robot) -> Result<Vec<LinkInertial>, ModelError> {
    let mut inertial = Vec::with_capacity(robot.links.len());
    for l in &robot.links {
        let i = &l.inertial;
        finite(&l.name, "mass", &[i.mass.value])?;
        finite(
            &l.name,
            "inertial origin",
            &[i.origin.xyz[0], i.origin.xyz[1], i.origin.xyz[2]],
        )?;
        finite(&l.name, "inertial rpy", &i.origin.rpy.0)?;
        let t = &i.inertia;
        finite(
            &l.name,
            "inertia",
            &[t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz],
        )?;
        if i.mass.value < 0.0 {
            return Err(ModelError::NegativeInertial {
                link: l.name.clone(),
                what: "mass".into(),
                value: i.mass.value,
            });
        }
        for (what, v) in [("ixx", t.ixx), ("iyy", t.iyy), ("izz", t.izz)] {
            if v < 0.0 {
                return Err(ModelError::NegativeInertial {
                    link: l.name.clone(),
                    what: format!("inertia {what}"),
                    value: v,
                });
            }
        }
        let tensor = Matrix3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        let r = rpy_matrix(&i.origin.rpy.0);
        let iyy = (r * tensor * r.transpose())[(1, 1)];
        inertial.push(LinkInertial {
            mass: i.mass.value,
            com: [i.origin.xyz[0], i.origin.xyz[2]],
            inertia: iyy,
        });
    }
    Ok(inertial)
}

/// The bodies in parent-before-child order, by a depth-first traversal from the pivot (fixed
/// joints merge their child into the parent's body), and where every link's frame sits: its
/// body, offset and angle in the body frame.
#[allow(clippy::type_complexity)]
fn bodies_from_pivot(
    robot: &urdf_rs::Robot,
    link_index: &HashMap<&str, usize>,
    children: &[Vec<usize>],
    pivot: usize,
    pivot_name: &str,
    pivot_axis: [f64; 3],
) -> Result<(Vec<BodySpec>, Vec<Option<(usize, [f64; 2], f64)>>), ModelError> {
    let mut bodies: Vec<BodySpec> = Vec::new();
    // For every link: (body, offset, angle) of its frame in the body frame.
    let mut link_place: Vec<Option<(usize, [f64; 2], f64)>> = vec![None; robot.links.len()];
    let mut stack: Vec<usize> = vec![pivot];
    while let Some(j) = stack.pop() {
        let joint = &robot.joints[j];
        let child = link_index[joint.child.link.as_str()];
        let xyz = &joint.origin.xyz;
        finite(
            &joint.child.link,
            &format!("origin of joint '{}'", joint.name),
            &[xyz[0], xyz[1], xyz[2]],
        )?;
        let phi = planar_angle(&joint.origin.rpy.0, &joint.name)?;
        let (pbody, poff, pang) = if j == pivot {
            (None, [0.0, 0.0], 0.0)
        } else {
            let parent_link = link_index[joint.parent.link.as_str()];
            let (b, o, a) = link_place[parent_link].expect("parent placed before child");
            (Some(b), o, a)
        };
        let d = rot(pang, [xyz[0], xyz[2]]);
        let offset = [poff[0] + d[0], poff[1] + d[1]];
        let angle = pang + phi;
        if joint.joint_type == urdf_rs::JointType::Fixed {
            let b = pbody.expect("pivot is not fixed");
            link_place[child] = Some((b, offset, angle));
        } else {
            let axis = normalised_axis(joint)?;
            if axis[1].abs() < 1.0 - AXIS_TOL {
                return Err(ModelError::NonParallelAxis {
                    joint: joint.name.clone(),
                    axis,
                    pivot: pivot_name.to_string(),
                    pivot_axis,
                });
            }
            let e = joint.limit.effort;
            if j != pivot && (e.is_nan() || e < 0.0) {
                return Err(ModelError::Effort {
                    joint: joint.name.clone(),
                    value: e,
                });
            }
            let effort = (e.is_finite() && e > 0.0).then_some(e);
            bodies.push(BodySpec {
                link: joint.child.link.clone(),
                joint: joint.name.clone(),
                parent: pbody,
                offset: if pbody.is_none() { [0.0, 0.0] } else { offset },
                angle0: angle,
                sign: -axis[1].signum(),
                mass: 0.0,
                com: [0.0, 0.0],
                inertia: 0.0,
                effort,
            });
            link_place[child] = Some((bodies.len() - 1, [0.0, 0.0], 0.0));
        }
        // Push children in reverse so they are visited in file order.
        for &cj in children[child].iter().rev() {
            stack.push(cj);
        }
    }
    if !(2..=7).contains(&bodies.len()) {
        return Err(ModelError::UnsupportedSize(bodies.len()));
    }
    Ok((bodies, link_place))
}

/// Each body's mass, centre of mass and inertia from its links' (placed by `link_place`); an
/// error if the robot has no mass.
fn merge_inertials(
    bodies: &mut [BodySpec],
    link_place: &[Option<(usize, [f64; 2], f64)>],
    inertial: &[LinkInertial],
) -> Result<(), ModelError> {
    let nb = bodies.len();
    let mut m = vec![0.0; nb];
    let mut first = vec![[0.0; 2]; nb];
    let mut second = vec![0.0; nb]; // inertia about the body origin
    for (li, place) in link_place.iter().enumerate() {
        let Some((b, off, ang)) = *place else {
            continue;
        };
        let li_in = &inertial[li];
        let c = rot(ang, li_in.com);
        let c = [off[0] + c[0], off[1] + c[1]];
        m[b] += li_in.mass;
        first[b][0] += li_in.mass * c[0];
        first[b][1] += li_in.mass * c[1];
        second[b] += li_in.inertia + li_in.mass * (c[0] * c[0] + c[1] * c[1]);
    }
    for b in 0..nb {
        let com = if m[b] > 0.0 {
            [first[b][0] / m[b], first[b][1] / m[b]]
        } else {
            [0.0, 0.0]
        };
        bodies[b].mass = m[b];
        bodies[b].com = com;
        bodies[b].inertia = (second[b] - m[b] * (com[0] * com[0] + com[1] * com[1])).max(0.0);
    }
    let total: f64 = m.iter().sum();
    if total.is_nan() || total <= 0.0 {
        return Err(ModelError::NonPositiveMass(total));
    }
    Ok(())
}

/// The actuated joints' torque limits (the description's, else the URDF's efforts, else none)
/// and rotor inertias (the description's, else the URDF's transmissions, else none).
fn actuation(
    desc: &Description,
    bodies: &[BodySpec],
    transmissions: &[urdf_scan::Transmission],
) -> Result<(Vec<f64>, Vec<f64>, RotorInertiaSource), ModelError> {
    let nb = bodies.len();
    let torque_limit = match &desc.torque_limit {
        Some(TorqueLimit::All(v)) => vec![*v; nb - 1],
        Some(TorqueLimit::PerJoint(v)) => {
            if v.len() != nb - 1 {
                return Err(ModelError::Invalid(format!(
                    "torque_limit has {} entries; the model has {} actuated joints",
                    v.len(),
                    nb - 1
                )));
            }
            v.clone()
        }
        None => bodies[1..]
            .iter()
            .map(|b| b.effort.unwrap_or(f64::INFINITY))
            .collect(),
    };

    let (rotor_inertia, rotor_inertia_source) = match &desc.rotor_inertia {
        Some(TorqueLimit::All(v)) => (vec![*v; nb - 1], RotorInertiaSource::Description),
        Some(TorqueLimit::PerJoint(v)) => {
            if v.len() != nb - 1 {
                return Err(ModelError::Invalid(format!(
                    "rotor_inertia has {} entries; the model has {} actuated joints",
                    v.len(),
                    nb - 1
                )));
            }
            (v.clone(), RotorInertiaSource::Description)
        }
        None if !transmissions.is_empty() => {
            let mut r = vec![0.0; nb - 1];
            for t in transmissions {
                let b = bodies
                    .iter()
                    .position(|b| b.joint == t.joint)
                    .filter(|&b| b > 0)
                    .ok_or_else(|| ModelError::Transmission {
                        transmission: t.name.clone(),
                        joint: t.joint.clone(),
                    })?;
                r[b - 1] += t.reflected_inertia();
            }
            (r, RotorInertiaSource::Transmission)
        }
        None => (vec![0.0; nb - 1], RotorInertiaSource::None),
    };
    Ok((torque_limit, rotor_inertia, rotor_inertia_source))
}

fn normalised_axis(joint: &urdf_rs::Joint) -> Result<[f64; 3], ModelError> {
    let a = joint.axis.xyz.0;
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    if !(n.is_finite() && n > 0.0) {
        return Err(ModelError::NonPlanar {
            joint: joint.name.clone(),
            reason: format!("axis {a:?} has no direction"),
        });
    }
    Ok([a[0] / n, a[1] / n, a[2] / n])
}

fn body_of_link(spec: &ModelSpec, link: &str) -> Option<usize> {
    spec.frames.iter().find(|f| f.name == link).map(|f| f.body)
}

fn mirror_permutation(spec: &ModelSpec, pairs: &[[String; 2]]) -> Result<Vec<usize>, ModelError> {
    let nb = spec.bodies.len();
    let mut perm: Vec<usize> = (0..nb).collect();
    let mut used = vec![false; nb];
    for [a, b] in pairs {
        let err = |reason: String| ModelError::Mirror {
            a: a.clone(),
            b: b.clone(),
            reason,
        };
        let links = spec
            .frames
            .iter()
            .map(|f| f.name.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        let ba = body_of_link(spec, a)
            .ok_or_else(|| err(format!("no link '{a}' in the model (links: {links})")))?;
        let bb = body_of_link(spec, b)
            .ok_or_else(|| err(format!("no link '{b}' in the model (links: {links})")))?;
        if ba == bb {
            return Err(err("both links belong to the same rigid body".into()));
        }
        if used[ba] || used[bb] {
            return Err(err("a body appears in more than one mirror pair".into()));
        }
        used[ba] = true;
        used[bb] = true;
        perm[ba] = bb;
        perm[bb] = ba;
    }
    let foot_body = spec.frames[spec.swing_foot].body;
    if perm[0] != foot_body {
        return Err(ModelError::Mirror {
            a: spec.bodies[0].link.clone(),
            b: spec.bodies[foot_body].link.clone(),
            reason: format!(
                "the stance-foot link '{}' must be mirrored by the link carrying the swing foot ('{}'); add this pair to `mirror`",
                spec.bodies[0].link, spec.bodies[foot_body].link
            ),
        });
    }
    Ok(perm)
}

/// Neighbours of a body for matching its two descriptions: another body, or a foot contact.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Anchor {
    Body(usize),
    StanceContact,
    SwingContact,
}

/// Points of body `b` (in its own frame) where it meets each neighbour.
fn anchors(spec: &ModelSpec, b: usize) -> Vec<(Anchor, [f64; 2])> {
    let mut out = Vec::new();
    match spec.bodies[b].parent {
        None => out.push((Anchor::StanceContact, [0.0, 0.0])),
        Some(p) => out.push((Anchor::Body(p), [0.0, 0.0])),
    }
    for (c, body) in spec.bodies.iter().enumerate() {
        if body.parent == Some(b) {
            out.push((Anchor::Body(c), body.offset));
        }
    }
    let f = &spec.frames[spec.swing_foot];
    if f.body == b {
        out.push((Anchor::SwingContact, f.offset));
    }
    out
}

fn relabelling(spec: &ModelSpec, perm: &[usize]) -> Result<(Vec<Vec<f64>>, Vec<f64>), ModelError> {
    let nb = spec.bodies.len();
    let map_anchor = |a: Anchor| match a {
        Anchor::Body(x) => Anchor::Body(perm[x]),
        Anchor::StanceContact => Anchor::SwingContact,
        Anchor::SwingContact => Anchor::StanceContact,
    };
    let mut delta = vec![0.0; nb];
    for b in 0..nb {
        let pb = perm[b];
        let err = |reason: String| ModelError::Mirror {
            a: spec.bodies[b].link.clone(),
            b: spec.bodies[pb].link.clone(),
            reason,
        };
        let new_anchors = anchors(spec, b);
        let old_anchors = anchors(spec, pb);
        let mut pairs = Vec::new();
        for (a, p_new) in &new_anchors {
            let target = map_anchor(*a);
            let p_old = old_anchors.iter().find(|(x, _)| *x == target).map(|(_, p)| *p).ok_or_else(|| {
                err(format!(
                    "the kinematic trees do not match: '{}' meets {:?} but its mirror does not meet the mirrored neighbour",
                    spec.bodies[b].link, a
                ))
            })?;
            pairs.push((*p_new, p_old));
        }
        if new_anchors.len() != old_anchors.len() {
            return Err(err("the links have different numbers of neighbours".into()));
        }
        // Rigid transform p_new = R(ρ) p_old + t from the two most separated anchors.
        let (mut best, mut bi, mut bj) = (0.0, 0, 0);
        for i in 0..pairs.len() {
            for j in i + 1..pairs.len() {
                let d = ((pairs[i].0[0] - pairs[j].0[0]).powi(2)
                    + (pairs[i].0[1] - pairs[j].0[1]).powi(2))
                .sqrt();
                if d > best {
                    best = d;
                    bi = i;
                    bj = j;
                }
            }
        }
        let rho = if best < 1e-9 {
            if pb != b {
                return Err(err(
                    "cannot orient the mirrored link: all its joints sit at one point".into(),
                ));
            }
            0.0
        } else {
            let vn = [
                pairs[bj].0[0] - pairs[bi].0[0],
                pairs[bj].0[1] - pairs[bi].0[1],
            ];
            let vo = [
                pairs[bj].1[0] - pairs[bi].1[0],
                pairs[bj].1[1] - pairs[bi].1[1],
            ];
            vn[1].atan2(vn[0]) - vo[1].atan2(vo[0])
        };
        let ro = rot(rho, pairs[bi].1);
        let t = [pairs[bi].0[0] - ro[0], pairs[bi].0[1] - ro[1]];
        let apply = |p: [f64; 2]| {
            let r = rot(rho, p);
            [r[0] + t[0], r[1] + t[1]]
        };
        let tol = 1e-9;
        for (p_new, p_old) in &pairs {
            let q = apply(*p_old);
            if (q[0] - p_new[0]).hypot(q[1] - p_new[1]) > tol {
                return Err(err(
                    "the links are not mirror images: their joint positions differ".into(),
                ));
            }
        }
        let (bn, bo) = (&spec.bodies[b], &spec.bodies[pb]);
        let c = apply(bo.com);
        let mut differ = Vec::new();
        if (bn.mass - bo.mass).abs() > tol * (1.0 + bn.mass) {
            differ.push(format!("mass {:.6} vs {:.6} kg", bn.mass, bo.mass));
        }
        if (bn.inertia - bo.inertia).abs() > tol * (1.0 + bn.inertia) {
            differ.push(format!(
                "inertia {:.6} vs {:.6} kg·m²",
                bn.inertia, bo.inertia
            ));
        }
        if bn.mass > 0.0 && (c[0] - bn.com[0]).hypot(c[1] - bn.com[1]) > tol {
            differ.push(format!(
                "the centre of mass of '{}' is at ({:.4}, {:.4}) m where the mirror of '{}''s puts it at ({:.4}, {:.4}) m (in the first link's frame, x forward, z up)",
                bn.link, bn.com[0], bn.com[1], bo.link, c[0], c[1]
            ));
        }
        if !differ.is_empty() {
            // A leg that meets the ground is matched through its foot contact: a contact point
            // given with the wrong sign turns the mirrored leg upside down.
            let contact = new_anchors
                .iter()
                .chain(&old_anchors)
                .any(|(a, _)| !matches!(a, Anchor::Body(_)));
            let hint = if contact {
                "; these links carry the feet, and the legs are matched through the contact points: check that swing_foot's point is the mirror of the stance contact (stance_foot's point, or the pivot), the same point in the other leg's frame (a sign?)"
            } else {
                ""
            };
            return Err(err(format!(
                "the links are not mirror images: {}{hint}",
                differ.join(", ")
            )));
        }
        delta[b] = -rho;
    }
    // α(q) = α0 + K q, with K[b][j] = sign_j for j on the path to b.
    let mut k = DMatrix::<f64>::zeros(nb, nb);
    let mut alpha0 = DVector::<f64>::zeros(nb);
    for b in 0..nb {
        let mut j = Some(b);
        while let Some(x) = j {
            k[(b, x)] = spec.bodies[x].sign;
            alpha0[b] += spec.bodies[x].angle0;
            j = spec.bodies[x].parent;
        }
    }
    let mut p = DMatrix::<f64>::zeros(nb, nb);
    for b in 0..nb {
        p[(b, perm[b])] = 1.0;
    }
    let kinv = k
        .clone()
        .try_inverse()
        .expect("K is triangular with ±1 diagonal");
    let r = &kinv * &p * &k;
    let dv = DVector::from_vec(delta);
    let c = &kinv * (&p * &alpha0 + dv - &alpha0);
    let r_rows = (0..nb)
        .map(|i| {
            (0..nb)
                .map(|j| r[(i, j)].round_ties_even_if_close())
                .collect()
        })
        .collect();
    let c_vec = c.iter().map(|&x| wrap(x)).collect();
    Ok((r_rows, c_vec))
}

trait RoundIfClose {
    fn round_ties_even_if_close(self) -> f64;
}
impl RoundIfClose for f64 {
    /// R is an integer matrix; remove rounding noise from the inverse.
    fn round_ties_even_if_close(self) -> f64 {
        let r = self.round();
        if (self - r).abs() < 1e-9 {
            r
        } else {
            self
        }
    }
}
