//! Forward kinematics of the planar tree: body poses, centres of mass, joint axes, world inertias
//! and body twists, by one pass from the root (Featherstone 2008, §4.1 and §5.3's first pass).

use super::*;
use crate::model::{Model, VecN, ROOT};
use nalgebra::{Vector2, Vector3};

/// Forward kinematics: body poses, centres of mass, joint axes and world inertias.
#[inline(always)]
pub fn forward_kinematics<const N: usize>(model: &Model<N>, data: &mut Data<N>, q: &VecN<N>) {
    for i in 0..N {
        let (cs, o) = place_body(model, data, q, i);
        let com = o + rotate(&cs, &model.com[i]);
        data.com[i] = com;
        data.s[i] = model.sign[i] * Vector3::new(1.0, o[1], -o[0]);
        let m = model.mass[i];
        data.body_inertia[i] = Inertia2 {
            m,
            hx: m * com[0],
            hz: m * com[1],
            io: model.inertia[i] + m * com.norm_squared(),
        };
    }
}

/// The positions part of [`forward_kinematics`] only (`angle`, `cs`, `origin`): enough for
/// [`frame_position`] and [`frame_angle`], not for dynamics.
pub fn forward_positions<const N: usize>(model: &Model<N>, data: &mut Data<N>, q: &VecN<N>) {
    for i in 0..N {
        place_body(model, data, q, i);
    }
}

/// Body i's world angle, `(cos, sin)` and joint origin from its parent's (into `data`, and
/// returned): one step of the kinematics passes.
#[inline(always)]
pub(crate) fn place_body<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    i: usize,
) -> (Vector2<f64>, Vector2<f64>) {
    let p = model.parent[i];
    let (pa, po, pcs) = if p == ROOT {
        (0.0, Vector2::zeros(), Vector2::new(1.0, 0.0))
    } else {
        (data.angle[p], data.origin[p], data.cs[p])
    };
    let a = pa + model.angle0[i] + model.sign[i] * q[i];
    let (s, c) = crate::model::trig::sin_cos(a);
    let cs = Vector2::new(c, s);
    let o = po + rotate(&pcs, &model.offset[i]);
    data.angle[i] = a;
    data.cs[i] = cs;
    data.origin[i] = o;
    (cs, o)
}

/// World position of a frame (after [`forward_kinematics`]).
pub fn frame_position<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    frame: usize,
) -> Vector2<f64> {
    let f = &model.frames[frame];
    data.origin[f.body] + rotate(&data.cs[f.body], &f.offset)
}

/// The hip's world position at `q` (fills `data` with the kinematics).
pub fn hip_position<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
) -> Vector2<f64> {
    forward_kinematics(model, data, q);
    frame_position(model, data, model.hip)
}

/// World angle of a frame (after [`forward_kinematics`]).
pub fn frame_angle<const N: usize>(model: &Model<N>, data: &Data<N>, frame: usize) -> f64 {
    let f = &model.frames[frame];
    data.angle[f.body] + f.angle
}

/// Velocity of the body point at world position `p` from the body twists (after [`forward_velocity`]).
#[inline]
pub(crate) fn point_velocity_from_twist(v: &Vector3<f64>, p: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(v[1] - v[0] * p[1], v[2] + v[0] * p[0])
}

/// Body twists for velocities `qd` (after kinematics).
pub fn forward_velocity<const N: usize>(model: &Model<N>, data: &mut Data<N>, qd: &VecN<N>) {
    for i in 0..N {
        let p = model.parent[i];
        let vp = if p == ROOT {
            Vector3::zeros()
        } else {
            data.twist[p]
        };
        data.twist[i] = vp + data.s[i] * qd[i];
    }
}

/// Velocity of a frame (after kinematics and [`forward_velocity`]).
pub fn frame_velocity<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    frame: usize,
) -> Vector2<f64> {
    let p = frame_position(model, data, frame);
    point_velocity_from_twist(&data.twist[model.frames[frame].body], &p)
}
