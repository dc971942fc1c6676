//! The composite rigid-body algorithm for the joint-space mass matrix `M(q)` (Featherstone 2008,
//! §6.2), with the composite inertias accumulated leaf to root in world coordinates.

use super::*;
use crate::model::{MatN, Model, VecN, ROOT};

#[inline(always)]
pub(crate) fn composite_inertias<const N: usize>(model: &Model<N>, data: &mut Data<N>) {
    data.composite = data.body_inertia;
    for i in (0..N).rev() {
        let p = model.parent[i];
        if p != ROOT {
            let c = data.composite[i];
            data.composite[p].add(&c);
        }
    }
}

#[inline(always)]
pub(crate) fn crba_after_kinematics<const N: usize>(model: &Model<N>, data: &mut Data<N>) {
    composite_inertias(model, data);
    let mut m = MatN::<N>::zeros();
    for i in 0..N {
        let f = data.composite[i].apply(&data.s[i]);
        for j in 0..i {
            if model.ancestor[i][j] {
                let v = f.dot(&data.s[j]);
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
        }
        m[(i, i)] = f.dot(&data.s[i]) + model.rotor_inertia[i];
    }
    data.m = m;
}

/// Composite rigid-body algorithm: the joint-space mass matrix `M(q)`.
pub fn crba<'a, const N: usize>(
    model: &Model<N>,
    data: &'a mut Data<N>,
    q: &VecN<N>,
) -> &'a MatN<N> {
    forward_kinematics(model, data, q);
    crba_after_kinematics(model, data);
    &data.m
}
