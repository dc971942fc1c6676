//! The workspace of the algorithms: every buffer they write, allocated once per model (as
//! Pinocchio's `Data`).

use super::*;
use crate::model::{MatN, Model, VecN};
use nalgebra::{Vector2, Vector3};

/// Scratch space for the algorithms on one [`Model`]: reuse it across steps.
#[derive(Debug, Clone)]
pub struct Data<const N: usize> {
    /// World angle of each body frame.
    pub angle: [f64; N],
    /// `(cos, sin)` of each body angle.
    pub cs: [Vector2<f64>; N],
    /// World position of each joint (= body frame origin).
    pub origin: [Vector2<f64>; N],
    /// World position of each body's centre of mass.
    pub com: [Vector2<f64>; N],
    /// Joint motion subspaces in the world frame.
    pub s: [Vector3<f64>; N],
    /// Each body's world inertia.
    pub body_inertia: [Inertia2; N],
    /// Composite inertias (CRBA).
    pub composite: [Inertia2; N],
    /// Body twists.
    pub twist: [Vector3<f64>; N],
    /// Body accelerations (RNEA).
    pub acc: [Vector3<f64>; N],
    /// Body forces (RNEA).
    pub force: [Vector3<f64>; N],
    /// Mass matrix `M(q)` (after [`crba`]).
    pub m: MatN<N>,
    /// `h = C q̇ + G` (after [`nonlinear_effects`]).
    pub h: VecN<N>,
    /// `G(q)` (after [`gravity`]).
    pub g: VecN<N>,
    /// Joint torques (after [`rnea`]).
    pub tau: VecN<N>,
    /// Accelerations (after [`forward_dynamics`]).
    pub qdd: VecN<N>,
    /// Spatial force the ground applies through the pivot (after an RNEA pass).
    pub root_force: Vector3<f64>,
    /// Cholesky factor of M (after [`forward_dynamics`]).
    pub chol: MatN<N>,
}

impl<const N: usize> Data<N> {
    /// Allocate the workspace for `model` (once; every algorithm then reuses it).
    pub fn new(_model: &Model<N>) -> Self {
        let z2 = Vector2::zeros();
        let z3 = Vector3::zeros();
        Data {
            angle: [0.0; N],
            cs: [z2; N],
            origin: [z2; N],
            com: [z2; N],
            s: [z3; N],
            body_inertia: [Inertia2::default(); N],
            composite: [Inertia2::default(); N],
            twist: [z3; N],
            acc: [z3; N],
            force: [z3; N],
            m: MatN::<N>::zeros(),
            h: VecN::<N>::zeros(),
            g: VecN::<N>::zeros(),
            tau: VecN::<N>::zeros(),
            qdd: VecN::<N>::zeros(),
            root_force: z3,
            chol: MatN::<N>::zeros(),
        }
    }
}
