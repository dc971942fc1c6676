//! Jacobians of body points, frames and the centre of mass, and their `J̇ q̇` terms, from the
//! joint axes of the planar tree (Featherstone 2008, §4.2; column k of a point's Jacobian is
//! `s_k (p − o_k)^⊥`).

use super::*;
use crate::model::{Model, VecN};
use nalgebra::{SMatrix, Vector2};

/// Jacobian `∂p/∂q` (2×N) of a world point `p` fixed on `body` (after kinematics).
pub fn point_jacobian<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    body: usize,
    p: &Vector2<f64>,
) -> SMatrix<f64, 2, N> {
    let mut j = SMatrix::<f64, 2, N>::zeros();
    for k in 0..N {
        if model.ancestor[body][k] {
            let c = model.sign[k] * perp(p - data.origin[k]);
            j[(0, k)] = c[0];
            j[(1, k)] = c[1];
        }
    }
    j
}

/// Jacobian (2×N) of a frame's position (after kinematics).
pub fn frame_jacobian<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    frame: usize,
) -> SMatrix<f64, 2, N> {
    let p = frame_position(model, data, frame);
    point_jacobian(model, data, model.frames[frame].body, &p)
}

/// `J̇ q̇` of a world point fixed on `body` (after kinematics and [`forward_velocity`]).
pub fn point_jdot_qd<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    body: usize,
    p: &Vector2<f64>,
    qd: &VecN<N>,
) -> Vector2<f64> {
    let vp = point_velocity_from_twist(&data.twist[body], p);
    let mut a = Vector2::zeros();
    for k in 0..N {
        if model.ancestor[body][k] {
            let vo = point_velocity_from_twist(&data.twist[k], &data.origin[k]);
            a += model.sign[k] * qd[k] * perp(vp - vo);
        }
    }
    a
}

/// `J̇ q̇` of a frame (after kinematics and [`forward_velocity`]).
pub fn frame_jdot_qd<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    frame: usize,
    qd: &VecN<N>,
) -> Vector2<f64> {
    let p = frame_position(model, data, frame);
    point_jdot_qd(model, data, model.frames[frame].body, &p, qd)
}

/// Centre of mass of the whole robot (after kinematics).
pub fn center_of_mass<const N: usize>(model: &Model<N>, data: &Data<N>) -> Vector2<f64> {
    let mut c = Vector2::zeros();
    for i in 0..N {
        c += model.mass[i] * data.com[i];
    }
    c / model.total_mass
}

/// Jacobian (2×N) of the centre of mass (after kinematics).
pub fn com_jacobian<const N: usize>(model: &Model<N>, data: &Data<N>) -> SMatrix<f64, 2, N> {
    let mut j = SMatrix::<f64, 2, N>::zeros();
    for i in 0..N {
        if model.mass[i] > 0.0 {
            j += model.mass[i] * point_jacobian(model, data, i, &data.com[i]);
        }
    }
    j / model.total_mass
}

/// Velocity of the centre of mass (after kinematics and [`forward_velocity`]).
pub fn com_velocity<const N: usize>(model: &Model<N>, data: &Data<N>) -> Vector2<f64> {
    let mut v = Vector2::zeros();
    for i in 0..N {
        v += model.mass[i] * point_velocity_from_twist(&data.twist[i], &data.com[i]);
    }
    v / model.total_mass
}

/// `J̇_com q̇` (after kinematics and [`forward_velocity`]).
pub fn com_jdot_qd<const N: usize>(model: &Model<N>, data: &Data<N>, qd: &VecN<N>) -> Vector2<f64> {
    let mut a = Vector2::zeros();
    for i in 0..N {
        if model.mass[i] > 0.0 {
            a += model.mass[i] * point_jdot_qd(model, data, i, &data.com[i], qd);
        }
    }
    a / model.total_mass
}
