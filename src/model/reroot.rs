//! Published planar biped URDFs as they are: rooted at the torso or pelvis with two leg chains
//! hanging from it (the floating-base convention of FROST's, Drake's and Pinocchio's examples),
//! re-rooted at the stance contact point into the pinned stance-phase tree the loader builds
//! models from — a massless `world`, the unactuated pivot at the contact, then every URDF joint.
//!
//! Coordinates: the pivot is the absolute pitch of the stance link's frame about +y (the URDF's
//! rotation sense: positive turns the link's z axis towards +x); every other coordinate is the
//! URDF joint's own angle, with the URDF's sign, also for the joints between the stance contact
//! and the root, whose parent and child swap (such a joint turns about its reversed axis, which
//! keeps the angle's value). Re-rooting a tree at a new base is the standard construction of
//! Featherstone, *Rigid Body Dynamics Algorithms* (2008), §4.1–4.2 (a tree's topology is fixed by
//! the choice of base; the joints on the path to the new base are inverted).

use super::error::ModelError;
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::collections::HashMap;
use urdf_rs::{Joint, JointLimit, JointType, Link, LinkName, Robot, Vec3};

/// A point fixed in a URDF link, in the link's frame, m.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(
    deny_unknown_fields,
    expecting = "a point on a link: { link = \"…\", point = [x, y, z] }"
)]
pub struct LinkPoint {
    /// The URDF link.
    pub link: String,
    /// The point in the link's frame `[x, y, z]`.
    pub point: [f64; 3],
}

/// A rigid transform whose rotation is about y: `x ↦ R_y(pitch) x + p`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct YPose {
    p: [f64; 3],
    pitch: f64,
}

impl YPose {
    const IDENTITY: YPose = YPose {
        p: [0.0; 3],
        pitch: 0.0,
    };

    fn translation(p: [f64; 3]) -> Self {
        YPose { p, pitch: 0.0 }
    }

    /// A URDF origin, which must rotate about y only.
    fn from_urdf(o: &urdf_rs::Pose, joint: &str) -> Result<Self, ModelError> {
        let r = rpy_matrix(&o.rpy.0);
        if (r * Vector3::y() - Vector3::y()).norm() > 1e-9 {
            return Err(ModelError::NonPlanar {
                joint: joint.to_string(),
                reason: format!(
                    "origin rpy {:?} is not a rotation about y; a planar model may only rotate frames about y",
                    o.rpy.0
                ),
            });
        }
        Ok(YPose {
            p: o.xyz.0,
            pitch: r[(0, 2)].atan2(r[(0, 0)]),
        })
    }

    fn to_urdf(self) -> urdf_rs::Pose {
        urdf_rs::Pose {
            xyz: Vec3(self.p),
            rpy: Vec3([0.0, self.pitch, 0.0]),
        }
    }

    fn rotate(pitch: f64, v: [f64; 3]) -> [f64; 3] {
        let (s, c) = pitch.sin_cos();
        [c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]]
    }

    /// `self ∘ b`.
    fn then(self, b: YPose) -> YPose {
        let r = Self::rotate(self.pitch, b.p);
        YPose {
            p: [self.p[0] + r[0], self.p[1] + r[1], self.p[2] + r[2]],
            pitch: self.pitch + b.pitch,
        }
    }

    fn inverse(self) -> YPose {
        let r = Self::rotate(-self.pitch, self.p);
        YPose {
            p: [-r[0], -r[1], -r[2]],
            pitch: -self.pitch,
        }
    }

    fn apply(self, v: [f64; 3]) -> [f64; 3] {
        let r = Self::rotate(self.pitch, v);
        [self.p[0] + r[0], self.p[1] + r[1], self.p[2] + r[2]]
    }
}

fn link_list(robot: &Robot) -> String {
    robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Drop a floating base above the robot: while the root link is massless and hangs the rest on
/// one floating, planar or prismatic joint (or, below such a joint, one revolute or continuous
/// pitch joint — the x/z-slider-and-pitch chain of planar walkers, as Drake's planar models
/// write it), remove it.
fn strip_floating_base(robot: &mut Robot) {
    let mut stripped = false;
    loop {
        let children: HashMap<&str, usize> = robot
            .joints
            .iter()
            .map(|j| (j.child.link.as_str(), 0))
            .collect();
        let roots: Vec<usize> = (0..robot.links.len())
            .filter(|&i| !children.contains_key(robot.links[i].name.as_str()))
            .collect();
        let [root] = roots[..] else { return };
        let name = robot.links[root].name.clone();
        if robot.links[root].inertial.mass.value != 0.0 {
            return;
        }
        let out: Vec<usize> = (0..robot.joints.len())
            .filter(|&j| robot.joints[j].parent.link == name)
            .collect();
        let [j] = out[..] else { return };
        let floating = matches!(
            robot.joints[j].joint_type,
            JointType::Floating | JointType::Planar | JointType::Prismatic
        ) || (stripped
            && matches!(
                robot.joints[j].joint_type,
                JointType::Revolute | JointType::Continuous
            ));
        if !floating {
            return;
        }
        robot.joints.remove(j);
        robot.links.remove(root);
        stripped = true;
    }
}

fn massless(name: &str) -> Link {
    Link {
        name: name.to_string(),
        inertial: urdf_rs::Inertial::default(),
        visual: Vec::new(),
        collision: Vec::new(),
    }
}

/// Add `name` as a massless link fixed to `at.link` at `at.point` (a named frame of the model).
pub(crate) fn add_point_frame(
    robot: &mut Robot,
    name: &str,
    at: &LinkPoint,
    key: &str,
) -> Result<(), ModelError> {
    if !robot.links.iter().any(|l| l.name == at.link) {
        return Err(ModelError::UnknownLink {
            key: format!("{key}.link"),
            link: at.link.clone(),
            available: link_list(robot),
        });
    }
    if !at.point.iter().all(|x| x.is_finite()) {
        return Err(ModelError::Invalid(format!(
            "{key}.point {:?} must be three finite numbers",
            at.point
        )));
    }
    if robot.links.iter().any(|l| l.name == name) {
        return Err(ModelError::Invalid(format!(
            "{key}: the URDF already has a link '{name}'; name the frame in the URDF instead, or give {key} = \"{name}\""
        )));
    }
    robot.links.push(massless(name));
    robot.joints.push(Joint {
        name: format!("{name}_frame"),
        joint_type: JointType::Fixed,
        origin: YPose::translation(at.point).to_urdf(),
        parent: LinkName {
            link: at.link.clone(),
        },
        child: LinkName {
            link: name.to_string(),
        },
        axis: urdf_rs::Axis::default(),
        limit: JointLimit::default(),
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    });
    Ok(())
}

/// The inertial of a link whose frame moves by `f` (the new frame expressed in the old one).
fn reframe_inertial(i: &urdf_rs::Inertial, f: YPose) -> urdf_rs::Inertial {
    let inv = f.inverse();
    let t = &i.inertia;
    let tensor = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    let r = rpy_matrix(&[0.0, inv.pitch, 0.0]) * rpy_matrix(&i.origin.rpy.0);
    let n = r * tensor * r.transpose();
    urdf_rs::Inertial {
        origin: urdf_rs::Pose {
            xyz: Vec3(inv.apply(i.origin.xyz.0)),
            rpy: Vec3([0.0; 3]),
        },
        mass: i.mass.clone(),
        inertia: urdf_rs::Inertia {
            ixx: n[(0, 0)],
            ixy: n[(0, 1)],
            ixz: n[(0, 2)],
            iyy: n[(1, 1)],
            iyz: n[(1, 2)],
            izz: n[(2, 2)],
        },
    }
}

/// A re-rooted URDF tree.
pub struct Rerooted {
    /// The stance-phase tree.
    pub robot: Robot,
    /// The joints whose parent and child swapped.
    pub inverted: Vec<String>,
    /// For every link whose frame moved: where its URDF frame is in the moved one, planar
    /// `((x, z), angle)` (counter-clockwise from x towards z), so that frames stay at the URDF's
    /// link origins.
    pub moved: HashMap<String, ([f64; 2], f64)>,
}

/// Re-root `robot` (its root the torso or pelvis, or a floating base above it) at the contact
/// point `stance` of the standing leg: the result is rooted at a massless link `world` with the
/// revolute joint `stance_pivot` (axis +y) to `stance.link`, whose frame moves to the contact
/// point; every joint between the contact and the old root is inverted. Visual and collision
/// elements are dropped (the model does not use them).
pub fn reroot(robot: &Robot, stance: &LinkPoint) -> Result<Rerooted, ModelError> {
    let mut robot = robot.clone();
    strip_floating_base(&mut robot);
    for l in &mut robot.links {
        l.visual.clear();
        l.collision.clear();
    }
    if !robot.links.iter().any(|l| l.name == stance.link) {
        return Err(ModelError::UnknownLink {
            key: "stance_foot.link".into(),
            link: stance.link.clone(),
            available: link_list(&robot),
        });
    }
    if !stance.point.iter().all(|x| x.is_finite()) {
        return Err(ModelError::Invalid(format!(
            "stance_foot.point {:?} must be three finite numbers",
            stance.point
        )));
    }
    for name in ["world", "stance_pivot"] {
        if robot.links.iter().any(|l| l.name == name) || robot.joints.iter().any(|j| j.name == name)
        {
            return Err(ModelError::Reroot(format!(
                "the URDF already has a link or joint '{name}', the name the stance-phase tree gives its ground (link 'world') and contact pivot (joint 'stance_pivot'); rename it"
            )));
        }
    }
    // The parent joint of every link.
    let mut parent_joint: HashMap<&str, usize> = HashMap::new();
    for (j, joint) in robot.joints.iter().enumerate() {
        if parent_joint.insert(joint.child.link.as_str(), j).is_some() {
            return Err(ModelError::Reroot(format!(
                "link '{}' is the child of more than one joint (closed loops are not supported)",
                joint.child.link
            )));
        }
    }
    // The path from the stance link up to the root: the joints to invert.
    let mut path: Vec<usize> = Vec::new();
    let mut link = stance.link.as_str();
    while let Some(&j) = parent_joint.get(link) {
        if path.contains(&j) || path.len() > robot.joints.len() {
            return Err(ModelError::Reroot("the joints form a cycle".into()));
        }
        path.push(j);
        link = robot.joints[j].parent.link.as_str();
    }
    // How each link's frame moves: the stance link's to the contact point, each link above it
    // on the path to the joint it had towards the stance link.
    let mut moved: HashMap<String, YPose> = HashMap::new();
    moved.insert(stance.link.clone(), YPose::translation(stance.point));
    for &j in &path {
        let joint = &robot.joints[j];
        moved.insert(
            joint.parent.link.clone(),
            YPose::from_urdf(&joint.origin, &joint.name)?,
        );
    }
    let frame = |l: &str| moved.get(l).copied().unwrap_or(YPose::IDENTITY);
    let mut joints = Vec::with_capacity(robot.joints.len() + 1);
    joints.push(Joint {
        name: "stance_pivot".into(),
        joint_type: JointType::Revolute,
        origin: YPose::IDENTITY.to_urdf(),
        parent: LinkName {
            link: "world".into(),
        },
        child: LinkName {
            link: stance.link.clone(),
        },
        axis: urdf_rs::Axis {
            xyz: Vec3([0.0, 1.0, 0.0]),
        },
        limit: JointLimit {
            lower: -std::f64::consts::PI,
            upper: std::f64::consts::PI,
            effort: 0.0,
            velocity: f64::INFINITY,
            ..JointLimit::default()
        },
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    });
    for &j in &path {
        let mut inv = robot.joints[j].clone();
        std::mem::swap(&mut inv.parent, &mut inv.child);
        inv.origin = frame(&inv.parent.link).inverse().to_urdf();
        let a = inv.axis.xyz.0;
        inv.axis.xyz = Vec3([-a[0], -a[1], -a[2]]);
        joints.push(inv);
    }
    for (j, joint) in robot.joints.iter().enumerate() {
        if path.contains(&j) {
            continue;
        }
        let mut joint = joint.clone();
        let f = frame(&joint.parent.link);
        if f != YPose::IDENTITY {
            joint.origin = f
                .inverse()
                .then(YPose::from_urdf(&joint.origin, &joint.name)?)
                .to_urdf();
        }
        joints.push(joint);
    }
    let mut links = Vec::with_capacity(robot.links.len() + 1);
    links.push(massless("world"));
    for l in &robot.links {
        let mut l = l.clone();
        let f = frame(&l.name);
        if f != YPose::IDENTITY {
            l.inertial = reframe_inertial(&l.inertial, f);
        }
        links.push(l);
    }
    let inverted = path.iter().map(|&j| robot.joints[j].name.clone()).collect();
    let moved = moved
        .into_iter()
        .map(|(link, f)| {
            let back = f.inverse();
            (link, ([back.p[0], back.p[2]], -back.pitch))
        })
        .collect();
    Ok(Rerooted {
        robot: Robot {
            name: robot.name.clone(),
            version: robot.version.clone(),
            links,
            joints,
            materials: Vec::new(),
        },
        inverted,
        moved,
    })
}

/// Mirror pairs found by structure in a re-rooted tree: the moving links (children of revolute
/// joints) on the path from the stance link to `swing_link`, paired from the two ends inwards
/// (stance tibia with swing tibia, stance femur with swing femur…); the middle one — the torso —
/// is its own mirror image.
pub fn mirror_pairs(robot: &Robot, swing_link: &str) -> Result<Vec<[String; 2]>, ModelError> {
    let parent: HashMap<&str, &Joint> = robot
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j))
        .collect();
    if !robot.links.iter().any(|l| l.name == swing_link) {
        return Err(ModelError::UnknownLink {
            key: "swing_foot.link".into(),
            link: swing_link.into(),
            available: link_list(robot),
        });
    }
    let mut bodies = Vec::new();
    let mut link = swing_link;
    while let Some(j) = parent.get(link) {
        if j.joint_type != JointType::Fixed {
            bodies.push(link.to_string());
        }
        link = j.parent.link.as_str();
    }
    bodies.reverse();
    if bodies.len() % 2 == 0 {
        return Err(ModelError::Reroot(format!(
            "the path from the stance contact to the swing foot moves {} links ({}): the two legs must have as many joints each, with the torso between them",
            bodies.len(),
            bodies.join(", ")
        )));
    }
    let n = bodies.len();
    Ok((0..n / 2)
        .map(|i| [bodies[i].clone(), bodies[n - 1 - i].clone()])
        .collect())
}

/// The rotation of a URDF `rpy` (fixed axes x, y, z: `R = Rz Ry Rx`).
pub(crate) fn rpy_matrix(rpy: &[f64; 3]) -> Matrix3<f64> {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_compose_and_invert() {
        let a = YPose {
            p: [0.3, 0.1, -0.2],
            pitch: 0.7,
        };
        let b = YPose {
            p: [-0.5, 0.0, 0.4],
            pitch: -1.9,
        };
        let v = [0.2, -0.3, 0.9];
        let ab = a.then(b).apply(v);
        let direct = a.apply(b.apply(v));
        let back = a.inverse().apply(a.apply(v));
        for k in 0..3 {
            assert!((ab[k] - direct[k]).abs() < 1e-15);
            assert!((back[k] - v[k]).abs() < 1e-15);
        }
        // The URDF's rotation about +y by a positive angle turns z towards +x.
        let z = YPose {
            p: [0.0; 3],
            pitch: 0.5,
        }
        .apply([0.0, 0.0, 1.0]);
        assert!(z[0] > 0.0 && (z[0] - 0.5f64.sin()).abs() < 1e-15);
        // A URDF origin round-trips, and one rotating about x is refused.
        let o = urdf_rs::Pose {
            xyz: Vec3([0.1, 0.0, 0.2]),
            rpy: Vec3([0.0, 0.4, 0.0]),
        };
        assert_eq!(YPose::from_urdf(&o, "j").unwrap().pitch, 0.4);
        let bad = urdf_rs::Pose {
            xyz: Vec3([0.0; 3]),
            rpy: Vec3([0.1, 0.0, 0.0]),
        };
        assert!(matches!(
            YPose::from_urdf(&bad, "j"),
            Err(ModelError::NonPlanar { .. })
        ));
    }
}
