//! Starting gaits: built from a pre-impact posture by interpolation, made invariant. They depend
//! on a model's geometry, not on its name or its coordinate conventions: [`first_gait`] builds
//! one for any biped whose two legs are chains of links with the torso (if any) between them —
//! straight legs (the three-link walker), knees (RABBIT), or more links per leg — from a posture
//! given in physical terms (segment directions), [`posture_start`].

use super::{impose_invariance, Gait, GaitError};
use crate::model::{
    forward_kinematics, frame_jacobian, frame_position, relabel, swing_foot, Data, Model, VecN,
};
use std::f64::consts::FRAC_PI_2;

/// A hybrid-invariant starting gait for `model` (e.g. for [`design`](super::design)): the
/// [`posture_start`] of a walk with a half step angle of 0.2 rad, knees (if any) bent 0.15 rad
/// at impact and 0.4 rad more at mid-swing, the torso leaning 0.1 rad forward (0.2 rad on
/// straight legs); if that posture gives no valid impact on this robot, a few other steps and
/// knee bends are tried. On RABBIT and the three-link walker this is the posture of
/// [`five_link_start`] and [`three_link_start`].
pub fn first_gait<const N: usize>(model: &Model<N>, degree: usize) -> Result<Gait<N>, GaitError> {
    let legs = Legs::of(model)?;
    let lean = if legs.stance.len() > 1 { 0.1 } else { 0.2 };
    let first = posture_start(model, 0.2, lean, 0.15, 0.4, degree);
    if first.is_ok() {
        return first;
    }
    // Other steps and knee bends, in case the first posture has no valid impact on this robot.
    for (phi, knee) in [
        (0.15, 0.15),
        (0.25, 0.15),
        (0.2, 0.3),
        (0.2, 0.05),
        (0.15, 0.3),
    ] {
        if let Ok(g) = posture_start(model, phi, lean, knee, 0.4, degree) {
            return Ok(g);
        }
    }
    first
}

/// The moving bodies on the path from the stance contact to the swing foot: the stance leg
/// (from the foot up), the torso (if the path has a middle body), the swing leg (from the hip
/// down).
struct Legs {
    stance: Vec<usize>,
    torso: Option<usize>,
    swing: Vec<usize>,
}

impl Legs {
    fn of<const N: usize>(model: &Model<N>) -> Result<Self, GaitError> {
        let mut path = vec![model.frames[model.swing_foot].body];
        while let Some(&b) = path.last() {
            match model.parent[b] {
                p if p < N => path.push(p),
                _ => break,
            }
        }
        path.reverse();
        let n = path.len();
        if n < 2 || path[0] != 0 {
            return Err(GaitError::NoStartingGait { joints: N });
        }
        let half = n / 2;
        let (torso, swing_from) = if n % 2 == 1 {
            (Some(path[half]), half + 1)
        } else {
            (None, half)
        };
        Ok(Legs {
            stance: path[..half].to_vec(),
            torso,
            swing: path[swing_from..].to_vec(),
        })
    }
}

/// The absolute planar angle of every body on the legs in the posture of [`posture_start`]
/// (`bump`: the mid-step swing flexion); `None` for bodies off the legs.
fn posture<const N: usize>(
    model: &Model<N>,
    legs: &Legs,
    phi: f64,
    lean: f64,
    knee: f64,
    bump: f64,
) -> [Option<f64>; N] {
    // A segment's direction in its body's frame: to the next body on the path, or to the swing
    // foot; the torso's to its centre of mass (or its frame's +z when the mass is at the hip).
    let next = |i: usize, chain: &[usize]| -> nalgebra::Vector2<f64> {
        match chain.get(i + 1) {
            Some(&c) => model.offset[c],
            None => model.frames[model.swing_foot].offset,
        }
    };
    let stance_next = |i: usize| match legs.stance.get(i + 1) {
        Some(&c) => model.offset[c],
        None => match (legs.torso, legs.swing.first()) {
            (Some(t), _) => model.offset[t],
            (None, Some(&s)) => model.offset[s],
            (None, None) => nalgebra::Vector2::new(0.0, 1.0),
        },
    };
    let dir = |v: nalgebra::Vector2<f64>| v[1].atan2(v[0]);
    let spread = |n: usize, top: f64, bottom: f64, k: usize| {
        if n == 1 {
            top
        } else {
            bottom + (top - bottom) * k as f64 / (n - 1) as f64
        }
    };
    // Absolute angles: stance segments `ψ` forward of up, swing segments `ψ` forward of down.
    {
        let mut alpha = [None; N];
        let ns = legs.stance.len();
        for (k, &b) in legs.stance.iter().enumerate() {
            // k = 0 is the lowest segment.
            let psi = if ns == 1 {
                phi
            } else {
                spread(ns, phi - 0.5 * knee, phi + 0.5 * knee, k)
            };
            alpha[b] = Some(FRAC_PI_2 - psi - dir(stance_next(k)));
        }
        if let Some(t) = legs.torso {
            let c = model.com[t];
            let up = if c.norm() > 1e-9 {
                c
            } else {
                nalgebra::Vector2::new(0.0, 1.0)
            };
            alpha[t] = Some(FRAC_PI_2 - lean - dir(up));
        }
        let nw = legs.swing.len();
        for (k, &b) in legs.swing.iter().enumerate() {
            // k = 0 is the highest segment.
            let psi = spread(nw, phi, phi - knee, nw - 1 - k);
            let b_psi = spread(nw, 0.5 * bump, -0.5 * bump, nw - 1 - k);
            let psi = if nw == 1 { phi } else { psi + b_psi };
            alpha[b] = Some(psi - FRAC_PI_2 - dir(next(k, &legs.swing)));
        }
        alpha
    }
}

/// The knees of a biped — the joints between two segments of a leg — and the sign of the angle
/// that hyperextends each (+1: a positive angle bends it backwards): found at the upright
/// posture from which way the joint moves the hip (stance leg) or the swing foot (swing leg).
pub fn knees<const N: usize>(model: &Model<N>) -> Vec<(usize, f64)> {
    let Ok(legs) = Legs::of(model) else {
        return Vec::new();
    };
    let upright = joints_for(model, &posture(model, &legs, 0.0, 0.0, 0.0, 0.0));
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, &upright);
    let hip = frame_jacobian(model, &data, model.hip);
    let foot = frame_jacobian(model, &data, model.swing_foot);
    let stance = legs.stance.iter().skip(1).map(|&b| (b, hip[(0, b)]));
    let swing = legs.swing.iter().skip(1).map(|&b| (b, foot[(0, b)]));
    stance
        .chain(swing)
        .filter(|(_, d)| d.abs() > 1e-9)
        .map(|(b, d)| (b, d.signum()))
        .collect()
}

/// Joint angles that give each body `b` the absolute planar angle `alpha[b]` (bodies off the
/// legs keep their joint at 0): `α_b = α_parent + angle0_b + sign_b q_b`.
fn joints_for<const N: usize>(model: &Model<N>, alpha: &[Option<f64>; N]) -> VecN<N> {
    let mut abs = [0.0; N];
    let mut q = VecN::<N>::zeros();
    for b in 0..N {
        let parent = if model.parent[b] < N {
            abs[model.parent[b]]
        } else {
            0.0
        };
        match alpha[b] {
            Some(a) => {
                q[b] = wrap((a - parent - model.angle0[b]) / model.sign[b]);
                abs[b] = a;
            }
            None => abs[b] = parent + model.angle0[b],
        }
    }
    q
}

fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    a - two_pi * (a / two_pi).round()
}

/// A walking gait for any biped from a posture in physical terms, at impact: the hip `phi` rad
/// ahead of the stance foot and behind the swing foot (half the step angle), the torso leaning
/// `lean` rad forward, the knees bent `knee` rad (the stance leg's lowest segment `phi +
/// knee/2` from vertical, its highest `phi − knee/2`; the swing leg's highest `phi`, its lowest
/// `phi − knee`), the swing leg's highest segment `swing/2` further forward and its lowest
/// `swing/2` further back at mid-step (for clearance). The swing hip then moves the swing foot
/// onto the ground. Phase variable: the stance-leg angle from the contact to the hip,
/// linearised at the upright posture (`θ = c0 q`); outputs: the actuated joints (`H0 = [0 I]`).
pub fn posture_start<const N: usize>(
    model: &Model<N>,
    phi: f64,
    lean: f64,
    knee: f64,
    swing: f64,
    degree: usize,
) -> Result<Gait<N>, GaitError> {
    let legs = Legs::of(model)?;
    let posture = |phi, lean, knee, bump| posture(model, &legs, phi, lean, knee, bump);
    let mut q = joints_for(model, &posture(phi, lean, knee, 0.0));
    let swing_hip = *legs
        .swing
        .first()
        .ok_or(GaitError::NoStartingGait { joints: N })?;
    touch_down(model, &mut q, swing_hip)?;
    let bump = if legs.swing.len() > 1 {
        joints_for(model, &posture(phi, lean, knee, swing))
            - joints_for(model, &posture(phi, lean, knee, 0.0))
    } else {
        VecN::<N>::zeros()
    };
    // θ: the angle of the contact-to-hip line from vertical, linearised upright.
    let upright = joints_for(model, &posture(0.0, 0.0, 0.0, 0.0));
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, &upright);
    let hip = frame_position(model, &data, model.hip);
    let j = frame_jacobian(model, &data, model.hip);
    let r2 = hip.norm_squared();
    if r2 < 1e-12 {
        return Err(GaitError::NoStartingGait { joints: N });
    }
    // d/dq atan2(x, z) = (z ∂x − x ∂z) / (x² + z²).
    let c0: Vec<f64> = (0..N)
        .map(|k| (hip[1] * j[(0, k)] - hip[0] * j[(1, k)]) / r2)
        .collect();
    let (h0, _) = default_coordinates(N);
    let bump: Vec<f64> = (1..N).map(|k| bump[k]).collect();
    from_pre_impact(model, &h0, &c0, &q, degree, &bump)
}

/// A gait that moves the outputs `H0 q` linearly from the post-impact posture `Δ_q q⁻` to the
/// pre-impact posture `q⁻`, plus `bump · sin(π s)` (e.g. a swing-knee bend for clearance),
/// made hybrid invariant.
pub fn from_pre_impact<const N: usize>(
    model: &Model<N>,
    h0: &[Vec<f64>],
    c0: &[f64],
    q_minus: &VecN<N>,
    degree: usize,
    bump: &[f64],
) -> Result<Gait<N>, GaitError> {
    let q_plus = relabel(model, q_minus);
    let dot = |r: &[f64], q: &VecN<N>| r.iter().zip(q.iter()).map(|(a, b)| a * b).sum::<f64>();
    let alpha: Vec<Vec<f64>> = (0..N - 1)
        .map(|i| {
            (0..=degree)
                .map(|k| {
                    let s = k as f64 / degree as f64;
                    dot(&h0[i], &q_plus) * (1.0 - s)
                        + dot(&h0[i], q_minus) * s
                        + bump[i] * (std::f64::consts::PI * s).sin()
                })
                .collect()
        })
        .collect();
    let mut g = Gait::new(
        &model.name,
        h0,
        c0,
        &alpha,
        dot(c0, &q_plus),
        dot(c0, q_minus),
    )?;
    impose_invariance(model, &mut g)?;
    Ok(g)
}

/// Adjust joint `joint` of `q` so that the swing foot touches the ground (Newton).
pub fn touch_down<const N: usize>(
    model: &Model<N>,
    q: &mut VecN<N>,
    joint: usize,
) -> Result<(), GaitError> {
    let mut data = Data::new(model);
    for _ in 0..60 {
        let h = swing_foot(model, &mut data, q)[1];
        if h.abs() < 1e-14 {
            return Ok(());
        }
        let e = 1e-7;
        q[joint] += e;
        let h2 = swing_foot(model, &mut data, q)[1];
        q[joint] -= e;
        let d = (h2 - h) / e;
        if d.abs() < 1e-12 {
            break;
        }
        q[joint] -= h / d;
    }
    let h = swing_foot(model, &mut data, q)[1];
    if h.abs() < 1e-12 {
        Ok(())
    } else {
        Err(GaitError::Numerical(format!(
            "cannot put the swing foot on the ground by moving joint {joint}"
        )))
    }
}

/// The default coordinates of a joint layout: `H0 = [0 I]` and `θ = c0 q` (five joints, as
/// RABBIT: the virtual stance-leg angle `q_pivot + q_knee/2`; otherwise the pivot angle, for the
/// three-link walker the stance-leg angle).
pub fn default_coordinates(nq: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    let h0 = (1..nq)
        .map(|i| (0..nq).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
        .collect();
    let mut c0 = vec![0.0; nq];
    c0[0] = 1.0;
    if nq == 5 {
        c0[1] = 0.5;
    }
    (h0, c0)
}

/// A walking gait for a five-link knee walker (RABBIT's layout) from a few posture parameters:
/// half the step angle `phi`, torso lean `lean` (forward positive), knee bend at impact `knee`,
/// swing-knee bend at mid-step `swing`.
pub fn five_link_start(
    model: &Model<5>,
    phi: f64,
    lean: f64,
    knee: f64,
    swing: f64,
    degree: usize,
) -> Result<Gait<5>, GaitError> {
    let q0 = phi + 0.5 * knee;
    let q1 = -knee;
    let mut q = VecN::<5>::from_column_slice(&[q0, q1, lean - q0 - q1, -lean - phi, knee]);
    touch_down(model, &mut q, 3)?;
    let (h0, c0) = default_coordinates(5);
    from_pre_impact(
        model,
        &h0,
        &c0,
        &q,
        degree,
        &[0.0, 0.0, -0.5 * swing, swing],
    )
}

/// A walking three-link gait: half the step angle `phi`, torso lean `lean`.
pub fn three_link_start(
    model: &Model<3>,
    phi: f64,
    lean: f64,
    degree: usize,
) -> Result<Gait<3>, GaitError> {
    let mut q = VecN::<3>::from_column_slice(&[phi, lean - phi, -lean - phi]);
    touch_down(model, &mut q, 2)?;
    let (h0, c0) = default_coordinates(3);
    from_pre_impact(model, &h0, &c0, &q, degree, &[0.0, 0.0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::AnyModel;

    /// The posture in physical terms gives, on the built-in models, the starting gaits written
    /// in their coordinates.
    #[test]
    fn the_physical_posture_is_the_layouts_posture_on_the_built_in_models() {
        let AnyModel::N5(r) = AnyModel::load("rabbit").unwrap() else {
            panic!()
        };
        let a = first_gait(&r, 5).unwrap();
        let b = five_link_start(&r, 0.2, 0.1, 0.15, 0.4, 5).unwrap();
        assert_eq!(a.c0(), b.c0());
        assert_eq!(a.h0(), b.h0());
        for (x, y) in a.alpha().iter().flatten().zip(b.alpha().iter().flatten()) {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
        assert!((a.theta_minus - b.theta_minus).abs() < 1e-12);
        // The knees by geometry are the shipped URDF's named knees.
        assert_eq!(knees(&r), vec![(1, 1.0), (4, -1.0)]);
        let AnyModel::N3(t) = AnyModel::load("three-link").unwrap() else {
            panic!()
        };
        assert!(knees(&t).is_empty());
        let a = first_gait(&t, 4).unwrap();
        let b = three_link_start(&t, 0.2, 0.2, 4).unwrap();
        assert_eq!(a.c0(), b.c0());
        for (x, y) in a.alpha().iter().flatten().zip(b.alpha().iter().flatten()) {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
    }
}
