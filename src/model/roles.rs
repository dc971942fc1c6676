//! Coordinates by the role they play: the model's coordinates are relabelled at every impact
//! (coordinate 1 is the stance knee whichever physical knee that is), so a plot's legend names
//! the role ("stance knee"), not the URDF joint the coordinate had at the start ("l_knee").

use super::Model;

impl<const N: usize> Model<N> {
    /// Each coordinate's name by its role in the step: `stance pivot` for coordinate 0, then
    /// `stance …` for the joints between the stance contact and the hip, `swing …` for the
    /// joints the leg swap exchanges with them; a joint moving a body the swap keeps (the
    /// torso) is the stance side's if its URDF name has a side, else keeps its name. The side in a URDF name (`l_`, `_right`, `Left…`) is dropped;
    /// a name that already says `stance` or `swing` is kept as it is.
    pub fn role_names(&self) -> Vec<String> {
        let stance = self.stance_chain();
        (0..N)
            .map(|i| {
                let name = &self.joint_names[i];
                let lower = name.to_ascii_lowercase();
                if lower.contains("stance") || lower.contains("swing") {
                    return name.clone();
                }
                if i == 0 {
                    return "stance pivot".to_string();
                }
                let base = without_side(name);
                let role = if stance.contains(&i) {
                    "stance"
                } else if self.mirror[i] != i {
                    "swing"
                } else if base != *name {
                    // A body the swap keeps (the torso) hangs from the stance leg: a sided
                    // joint name there is the stance side's.
                    "stance"
                } else {
                    return name.clone();
                };
                format!("{role} {base}")
            })
            .collect()
    }

    /// The bodies from the stance contact to the hip frame (a hip frame at a body's joint
    /// belongs to the parent's end).
    fn stance_chain(&self) -> Vec<usize> {
        let hip = &self.frames[self.hip];
        let at_joint = hip.offset.norm() < 1e-9;
        let mut b = match self.parent[hip.body] {
            p if at_joint && p != usize::MAX => p,
            _ => hip.body,
        };
        let mut chain = vec![b];
        while self.parent[b] != usize::MAX {
            b = self.parent[b];
            chain.push(b);
        }
        chain
    }
}

/// A URDF joint name without its side: `l_knee`, `knee_r`, `left-hip`, `LeftKnee` → `knee`,
/// `knee`, `hip`, `knee`. A name that is only a side is kept.
fn without_side(name: &str) -> String {
    const SIDES: [&str; 6] = ["l", "r", "left", "right", "lft", "rgt"];
    let parts: Vec<&str> = name
        .split(['_', '-', ' '])
        .filter(|p| !p.is_empty() && !SIDES.contains(&p.to_ascii_lowercase().as_str()))
        .collect();
    let joined = parts.join(" ");
    // CamelCase: a leading Left/Right before an upper-case letter.
    for side in ["Left", "Right"] {
        if let Some(rest) = joined.strip_prefix(side) {
            if rest.starts_with(|c: char| c.is_ascii_uppercase()) {
                let mut out = rest.to_string();
                out[..1].make_ascii_lowercase();
                return out;
            }
        }
    }
    if joined.is_empty() {
        name.to_string()
    } else {
        joined
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sides_are_dropped_from_joint_names() {
        for (name, want) in [
            ("l_knee", "knee"),
            ("knee_r", "knee"),
            ("left-hip", "hip"),
            ("LeftKnee", "knee"),
            ("RightHipPitch", "hipPitch"),
            ("hip", "hip"),
            ("l", "l"),
            ("Lever", "Lever"),
        ] {
            assert_eq!(without_side(name), want, "{name}");
        }
    }

    #[test]
    fn a_torso_rooted_walker_names_its_coordinates_by_role() {
        let m = crate::model::AnyModel::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/own-robot/walker.toml"
        ))
        .unwrap();
        let crate::model::AnyModel::N5(m) = m else {
            unreachable!()
        };
        assert_eq!(
            m.joint_names,
            ["stance_pivot", "l_knee", "l_hip", "r_hip", "r_knee"]
        );
        assert_eq!(
            m.role_names(),
            [
                "stance_pivot",
                "stance knee",
                "stance hip",
                "swing hip",
                "swing knee"
            ]
        );
    }

    #[test]
    fn rabbit_keeps_its_role_names() {
        let crate::model::AnyModel::N5(m) = crate::model::AnyModel::load("rabbit").unwrap() else {
            unreachable!()
        };
        assert_eq!(m.role_names(), m.joint_names);
    }
}
