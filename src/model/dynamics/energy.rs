//! Kinetic and potential energy, computed from the body twists and centres of mass (independently
//! of CRBA, so that `½ q̇ᵀ M q̇` can be checked against them).

use super::*;
use crate::model::{Model, VecN};

/// Kinetic energy `½ q̇ᵀ M q̇`, computed from the body twists (independently of CRBA).
pub fn kinetic_energy<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> f64 {
    forward_kinematics(model, data, q);
    forward_velocity(model, data, qd);
    let mut t = 0.0;
    for i in 0..N {
        let v = data.twist[i];
        t += 0.5 * v.dot(&data.body_inertia[i].apply(&v));
        if i > 0 {
            t += 0.5 * model.rotor_inertia[i] * qd[i] * qd[i];
        }
    }
    t
}

/// Potential energy `Σ m g z_com`, zero at the stance-foot height.
pub fn potential_energy<const N: usize>(model: &Model<N>, data: &mut Data<N>, q: &VecN<N>) -> f64 {
    forward_kinematics(model, data, q);
    (0..N)
        .map(|i| model.mass[i] * model.gravity * data.com[i][1])
        .sum()
}
