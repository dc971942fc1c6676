//! Floating base ↔ pinned coordinates for a planar robot.
//!
//! A compliant-contact simulator (MuJoCo, Drake) or a robot's state estimator sees the robot
//! as a floating base: a base frame's world pose `(x, z, φ)` and rates, plus the joints. The
//! model pins the stance foot: `q = (q_pivot, joints)`. Angles do not depend on where the foot
//! is, so `q_pivot` follows from the base frame's pitch alone (a frame's world angle is
//! `const + Σ sign_j q_j` over its ancestors, `q_pivot` among them), and the rates from the
//! pitch rate; the base's position then says where the feet are, and its velocity how fast
//! they move — the quantities a contact rule needs (the pinned model assumes them zero).

use super::{Leg, LegSwap, RuntimeError};
use crate::model::{
    forward_kinematics, forward_velocity, frame_angle, frame_position, frame_velocity, Data, Model,
    VecN,
};
use nalgebra::Vector2;

/// The fixed labelling's pinned state (about the first leg's foot) and where the feet are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinned<const N: usize> {
    /// Positions in the fixed labelling (`q[0]` the first leg's pivot angle).
    pub q: VecN<N>,
    /// Velocities in the fixed labelling.
    pub qd: VecN<N>,
    /// World positions `[x, z]` of the first and the second leg's foot.
    pub feet: [Vector2<f64>; 2],
    /// World velocities of the two feet.
    pub feet_velocity: [Vector2<f64>; 2],
}

/// A planar floating-base state: the base frame's world pose `[x, z, φ]` (φ its world angle
/// as the model measures angles) and rates, and the joints `q[1..N]` of the fixed labelling.
#[derive(Debug, Clone, PartialEq)]
pub struct Floating {
    /// `[x, z, φ]` of the base frame, m and rad.
    pub base: [f64; 3],
    /// `[ẋ, ż, φ̇]`.
    pub base_rate: [f64; 3],
    /// The N−1 joint angles (the model's `q[1..N]`, fixed labelling), rad.
    pub joints: Vec<f64>,
    /// Their rates, rad/s.
    pub joint_rates: Vec<f64>,
}

fn finite(what: &'static str, v: &[f64]) -> Result<(), RuntimeError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(RuntimeError::NotFinite {
            what,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

/// The frame's index, or an error naming the model's frames.
pub fn base_frame<const N: usize>(model: &Model<N>, name: &str) -> Result<usize, RuntimeError> {
    model
        .frame_id(name)
        .ok_or_else(|| RuntimeError::UnknownFrame {
            name: name.to_string(),
            frames: model.frame_list(),
        })
}

/// The pinned state about the first leg's foot from a floating-base state whose base is
/// `frame` (a frame index of `model`), with both feet's world positions and velocities.
pub fn pinned_from_floating<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    frame: usize,
    s: &Floating,
) -> Result<Pinned<N>, RuntimeError> {
    for (what, v) in [("joints", &s.joints), ("joint_rates", &s.joint_rates)] {
        if v.len() != N - 1 {
            return Err(RuntimeError::WrongSize {
                what,
                expected: N - 1,
                got: v.len(),
            });
        }
    }
    finite("base", &s.base)?;
    finite("base_rate", &s.base_rate)?;
    finite("joints", &s.joints)?;
    finite("joint_rates", &s.joint_rates)?;
    let sign0 = model.sign[0];
    let mut q = VecN::<N>::from_fn(|i, _| if i == 0 { 0.0 } else { s.joints[i - 1] });
    let mut qd = VecN::<N>::from_fn(|i, _| if i == 0 { 0.0 } else { s.joint_rates[i - 1] });
    // φ = φ(q_pivot = 0) + sign₀ q_pivot; taken to (−π, π].
    forward_kinematics(model, data, &q);
    let mut p = (s.base[2] - frame_angle(model, data, frame)) / sign0;
    p -= (p / std::f64::consts::TAU).round() * std::f64::consts::TAU;
    q[0] = p;
    forward_kinematics(model, data, &q);
    forward_velocity(model, data, &qd);
    let body = model.frames[frame].body;
    qd[0] = (s.base_rate[2] - data.twist[body][0]) / sign0;
    forward_velocity(model, data, &qd);
    let base = Vector2::new(s.base[0], s.base[1]);
    let base_v = Vector2::new(s.base_rate[0], s.base_rate[1]);
    // The pinned frame translates rigidly with the first foot: world = foot + pinned.
    let foot = base - frame_position(model, data, frame);
    let foot_v = base_v - frame_velocity(model, data, frame);
    Ok(Pinned {
        q,
        qd,
        feet: [foot, foot + frame_position(model, data, model.swing_foot)],
        feet_velocity: [
            foot_v,
            foot_v + frame_velocity(model, data, model.swing_foot),
        ],
    })
}

/// The floating-base state (base `frame`) of the model's coordinates `(q, q̇)` for `stance`,
/// with the stance foot at `foot` (world `[x, z]`) and at rest.
pub fn floating_from_pinned<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    frame: usize,
    stance: Leg,
    q: &VecN<N>,
    qd: &VecN<N>,
    foot: Vector2<f64>,
) -> Result<Floating, RuntimeError> {
    finite("q", q.as_slice())?;
    finite("qd", qd.as_slice())?;
    let swap = LegSwap::new(model).ok_or(RuntimeError::LegSwap)?;
    let (qa, qda) = swap.from_stance(stance, q, qd);
    forward_kinematics(model, data, &qa);
    forward_velocity(model, data, &qda);
    // Where the first leg's foot is: the stance foot itself, or behind it by the swing foot's
    // offset (and moving with the stance foot at rest).
    let (foot_a, foot_a_v) = match stance {
        Leg::First => (foot, Vector2::zeros()),
        Leg::Second => (
            foot - frame_position(model, data, model.swing_foot),
            -frame_velocity(model, data, model.swing_foot),
        ),
    };
    let p = foot_a + frame_position(model, data, frame);
    let v = foot_a_v + frame_velocity(model, data, frame);
    let body = model.frames[frame].body;
    Ok(Floating {
        base: [p[0], p[1], frame_angle(model, data, frame)],
        base_rate: [v[0], v[1], data.twist[body][0]],
        joints: qa.iter().skip(1).copied().collect(),
        joint_rates: qda.iter().skip(1).copied().collect(),
    })
}
