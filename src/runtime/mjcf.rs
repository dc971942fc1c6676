//! The model as a MuJoCo MJCF file: the same kinematic tree, rooted at the first leg's foot on
//! a planar floating base (slide x, slide z, then the pivot hinge), so that MuJoCo's
//! `qpos = [x, z, q]` and `qvel = [ẋ, ż, q̇]` carry the model's coordinates in the fixed
//! labelling unchanged, and the block of MuJoCo's mass matrix for `q` is the pinned model's M.
//! The feet are small spheres (the only geoms that touch the ground); the motors drive
//! joints 2…N with unit gear and no limits (the component returns their torques).

use crate::model::{Model, ROOT};

/// How the MJCF file is made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MjcfOptions {
    /// Radius of the foot spheres, m (small: the model's feet are points).
    pub foot_radius: f64,
    /// MuJoCo's time step, s.
    pub timestep: f64,
    /// The contact's `solref`: time constant (s) and damping ratio.
    pub solref: [f64; 2],
}

impl Default for MjcfOptions {
    fn default() -> Self {
        MjcfOptions {
            foot_radius: 0.005,
            timestep: 0.0005,
            solref: [0.002, 1.0],
        }
    }
}

/// The MJCF text of `model` (see the module's comment).
pub fn mjcf<const N: usize>(model: &Model<N>, o: &MjcfOptions) -> String {
    let f = |v: f64| format!("{v:.17e}");
    let mut s = String::new();
    s.push_str(&format!(
        "<mujoco model=\"{}\">\n  <compiler angle=\"radian\" inertiafromgeom=\"false\"/>\n  \
         <option timestep=\"{}\" gravity=\"0 0 {}\" integrator=\"implicitfast\"/>\n  \
         <worldbody>\n    <geom name=\"ground\" type=\"plane\" size=\"0 0 1\" friction=\"{} 0.005 0.0001\" \
         solref=\"{} {}\" condim=\"3\"/>\n",
        model.name,
        f(o.timestep),
        f(-model.gravity),
        f(model.mu),
        f(o.solref[0]),
        f(o.solref[1]),
    ));
    // Children in the model's order (parents come first in a pinned tree).
    fn body<const N: usize>(
        model: &Model<N>,
        o: &MjcfOptions,
        i: usize,
        depth: usize,
        s: &mut String,
        f: &dyn Fn(f64) -> String,
    ) {
        let pad = "  ".repeat(depth + 2);
        let off = model.offset[i];
        s.push_str(&format!(
            "{pad}<body name=\"{}\" pos=\"{} 0 {}\" axisangle=\"0 -1 0 {}\">\n",
            model.link_names[i],
            f(off[0]),
            f(off[1]),
            f(model.angle0[i])
        ));
        if i == 0 {
            s.push_str(&format!(
                "{pad}  <joint name=\"base_x\" type=\"slide\" axis=\"1 0 0\"/>\n\
                 {pad}  <joint name=\"base_z\" type=\"slide\" axis=\"0 0 1\"/>\n"
            ));
        }
        s.push_str(&format!(
            "{pad}  <joint name=\"{}\" type=\"hinge\" axis=\"0 {} 0\" armature=\"{}\"/>\n",
            model.joint_names[i],
            f(-model.sign[i]),
            f(model.rotor_inertia[i])
        ));
        let c = model.com[i];
        let inertia = model.inertia[i].max(1e-9);
        s.push_str(&format!(
            "{pad}  <inertial pos=\"{} 0 {}\" mass=\"{}\" diaginertia=\"{} {} {}\"/>\n",
            f(c[0]),
            f(c[1]),
            f(model.mass[i]),
            f(inertia),
            f(inertia),
            f(inertia)
        ));
        // The feet: the first leg's at the root's origin, the second's at the swing-foot frame.
        let foot = |name: &str, x: f64, z: f64| {
            format!(
                "{pad}  <geom name=\"{name}\" type=\"sphere\" size=\"{}\" pos=\"{} 0 {}\" \
                 condim=\"3\" friction=\"{} 0.005 0.0001\" solref=\"{} {}\"/>\n",
                f(o.foot_radius),
                f(x),
                f(z),
                f(model.mu),
                f(o.solref[0]),
                f(o.solref[1])
            )
        };
        if i == 0 {
            s.push_str(&foot("foot_first", 0.0, 0.0));
        }
        let sf = &model.frames[model.swing_foot];
        if sf.body == i {
            s.push_str(&foot("foot_second", sf.offset[0], sf.offset[1]));
        }
        for j in 0..N {
            if model.parent[j] == i {
                body(model, o, j, depth + 1, s, f);
            }
        }
        s.push_str(&format!("{pad}</body>\n"));
    }
    for i in 0..N {
        if model.parent[i] == ROOT {
            body(model, o, i, 0, &mut s, &f);
        }
    }
    s.push_str("  </worldbody>\n  <actuator>\n");
    for j in 1..N {
        s.push_str(&format!(
            "    <motor name=\"{0}\" joint=\"{0}\" gear=\"1\"/>\n",
            model.joint_names[j]
        ));
    }
    s.push_str("  </actuator>\n</mujoco>\n");
    s
}
