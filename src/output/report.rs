//! The reports of `hzd-ndob model dynamics|impact --json`, as JSON values: one place that
//! computes them for the CLI and the Python package.

use crate::model::*;
use serde_json::{json, Value};

fn mat<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    (0..R)
        .map(|i| (0..C).map(|j| m[(i, j)]).collect())
        .collect()
}

fn vecv<const R: usize>(v: &VecN<R>) -> Vec<f64> {
    v.iter().copied().collect()
}

/// What `hzd-ndob model dynamics --json` reports at `(q, q̇)`: `model, joints, q, qd, M, h, G,
/// B, frames, swing_foot {p, J}, kinetic_energy, potential_energy, com`.
pub fn dynamics_report<const N: usize>(
    m: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> Value {
    let (q, qd) = (*q, *qd);
    let mm = *crba(m, data, &q);
    let h = *nonlinear_effects(m, data, &q, &qd);
    let g = *gravity(m, data, &q);
    let ke = kinetic_energy(m, data, &q, &qd);
    let pe = potential_energy(m, data, &q);
    forward_kinematics(m, data, &q);
    let mut frames = serde_json::Map::new();
    for (i, f) in m.frames.iter().enumerate() {
        let p = frame_position(m, data, i);
        frames.insert(f.name.clone(), json!([p[0], p[1]]));
    }
    let p = frame_position(m, data, m.swing_foot);
    let j = frame_jacobian(m, data, m.swing_foot);
    let c = center_of_mass(m, data);
    json!({
        "model": m.name,
        "joints": m.joint_names,
        "q": vecv(&q), "qd": vecv(&qd),
        "M": mat(&mm), "h": vecv(&h), "G": vecv(&g),
        "B": m.actuation_matrix(),
        "frames": frames,
        "swing_foot": {"p": [p[0], p[1]], "J": mat(&j)},
        "kinetic_energy": ke, "potential_energy": pe,
        "com": [c[0], c[1]],
    })
}

/// What `hzd-ndob model impact --json` reports for the impact at `(q⁻, q̇⁻)`: `model, joints, q,
/// qd, qd_post, impulse, friction_ratio, old_stance_foot_velocity, q_plus, qd_plus, problems`
/// (why it is not a valid walking impact, in words; empty if it is).
pub fn impact_report<const N: usize>(
    m: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> Result<Value, DynamicsError> {
    let (q, qd) = (*q, *qd);
    let r = impact_map(m, data, &q, &qd)?;
    forward_kinematics(m, data, &q);
    let p = frame_position(m, data, m.swing_foot);
    let mut problems = r.problems();
    if p[1].abs() > 1e-6 {
        problems.push(format!(
            "the swing foot is {:.6} m {} the ground: this state is not on the switching surface",
            p[1].abs(),
            if p[1] > 0.0 { "above" } else { "below" }
        ));
    }
    if p[0] <= 0.0 {
        problems.push(format!(
                    "the swing foot is {:.6} m behind the stance foot: the switching surface needs it ahead (eq. 5)",
                    -p[0]
                ));
    }
    Ok(json!({
        "model": m.name,
        "joints": m.joint_names,
        "q": vecv(&q), "qd": vecv(&qd),
        "qd_post": vecv(&r.qd_post),
        "impulse": [r.impulse[0], r.impulse[1]],
        "friction_ratio": r.friction_ratio,
        "old_stance_foot_velocity": [r.old_stance_foot_velocity[0], r.old_stance_foot_velocity[1]],
        "q_plus": vecv(&r.q_plus),
        "qd_plus": vecv(&r.qd_plus),
        "problems": problems,
    }))
}
