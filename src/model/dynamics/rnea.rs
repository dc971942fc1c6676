//! The recursive Newton–Euler algorithm for inverse dynamics `τ = M q̈ + C q̇ + G` (Featherstone
//! 2008, §5.3), its special cases `h = C q̇ + G` and `G`, and forward dynamics `q̈ = M⁻¹(τ − h)`
//! by CRBA + RNEA + Cholesky (eq. 1 of the paper).

use super::*;
use crate::model::{Model, VecN, ROOT};
use nalgebra::Vector3;

/// Recursive Newton–Euler after kinematics; writes `data.tau` and `data.root_force`.
#[inline(always)]
pub(crate) fn rnea_after_kinematics<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    qd: &VecN<N>,
    qdd: Option<&VecN<N>>,
    gravity: bool,
) {
    let a0 = if gravity {
        Vector3::new(0.0, 0.0, model.gravity)
    } else {
        Vector3::zeros()
    };
    for i in 0..N {
        let p = model.parent[i];
        let (vp, ap) = if p == ROOT {
            (Vector3::zeros(), a0)
        } else {
            (data.twist[p], data.acc[p])
        };
        let s = data.s[i];
        let v = vp + s * qd[i];
        let mut a = ap + cross_motion(&vp, &s) * qd[i];
        if let Some(qdd) = qdd {
            a += s * qdd[i];
        }
        let inertia = &data.body_inertia[i];
        data.force[i] = inertia.apply(&a) + cross_force(&v, &inertia.apply(&v));
        data.twist[i] = v;
        data.acc[i] = a;
    }
    data.root_force = Vector3::zeros();
    for i in (0..N).rev() {
        let f = data.force[i];
        data.tau[i] = data.s[i].dot(&f);
        if i > 0 {
            if let Some(qdd) = qdd {
                data.tau[i] += model.rotor_inertia[i] * qdd[i];
            }
        }
        let p = model.parent[i];
        if p == ROOT {
            data.root_force += f;
        } else {
            data.force[p] += f;
        }
    }
}

/// Inverse dynamics (RNEA): `τ = M(q) q̈ + C(q, q̇) q̇ + G(q)`.
pub fn rnea<'a, const N: usize>(
    model: &Model<N>,
    data: &'a mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
    qdd: &VecN<N>,
) -> &'a VecN<N> {
    forward_kinematics(model, data, q);
    rnea_after_kinematics(model, data, qd, Some(qdd), true);
    &data.tau
}

/// `h(q, q̇) = C(q, q̇) q̇ + G(q)`: RNEA with `q̈ = 0`.
pub fn nonlinear_effects<'a, const N: usize>(
    model: &Model<N>,
    data: &'a mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> &'a VecN<N> {
    forward_kinematics(model, data, q);
    rnea_after_kinematics(model, data, qd, None, true);
    data.h = data.tau;
    &data.h
}

/// Generalised gravity `G(q) = ∂V/∂q`.
pub fn gravity<'a, const N: usize>(
    model: &Model<N>,
    data: &'a mut Data<N>,
    q: &VecN<N>,
) -> &'a VecN<N> {
    forward_kinematics(model, data, q);
    rnea_after_kinematics(model, data, &VecN::<N>::zeros(), None, true);
    data.g = data.tau;
    &data.g
}

/// `M(q)` and `h(q, q̇)` together, sharing one kinematics pass (into `data.m`, `data.h`).
pub fn mass_and_nonlinear_effects<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) {
    forward_kinematics(model, data, q);
    crba_after_kinematics(model, data);
    rnea_after_kinematics(model, data, qd, None, true);
    data.h = data.tau;
}

/// `h(q, q̇)` into `data.h` when `data` already holds the kinematics of q (e.g. after
/// [`crba`]): [`mass_and_nonlinear_effects`] without its first two passes.
pub fn nonlinear_effects_after_kinematics<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    qd: &VecN<N>,
) {
    rnea_after_kinematics(model, data, qd, None, true);
    data.h = data.tau;
}

/// Forward dynamics `q̈ = M⁻¹(τ − h)` for a generalised force `τ` (= `B u + d`):
/// CRBA + RNEA + Cholesky, sharing one kinematics pass. A state whose dynamics overflow (q̇ =
/// 1e200: h ∝ q̇²) is an error ([`DynamicsError::NotFinite`]), never a NaN row.
pub fn forward_dynamics<'a, const N: usize>(
    model: &Model<N>,
    data: &'a mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
    tau: &VecN<N>,
) -> Result<&'a VecN<N>, DynamicsError> {
    forward_kinematics(model, data, q);
    crba_after_kinematics(model, data);
    rnea_after_kinematics(model, data, qd, None, true);
    data.h = data.tau;
    let m = data.m;
    if !cholesky_in_place(&m, &mut data.chol) {
        return Err(DynamicsError::NotPositiveDefinite);
    }
    data.qdd = tau - data.h;
    let l = data.chol;
    cholesky_solve(&l, &mut data.qdd);
    if !data.qdd.iter().all(|x| x.is_finite()) {
        return Err(DynamicsError::NotFinite);
    }
    Ok(&data.qdd)
}
