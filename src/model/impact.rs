//! Rigid impact of the swing foot with the ground and the leg swap (eq. 6).

use super::dynamics::{
    com_jacobian, crba_after_kinematics, forward_kinematics, frame_jacobian, spd_solve,
};
use super::{Data, DynamicsError, MatN, Model, VecN};
use nalgebra::Vector2;

/// Result of [`impact_map`].
#[derive(Debug, Clone, PartialEq)]
pub struct ImpactResult<const N: usize> {
    /// Joint velocities just after impact, before relabelling.
    pub qd_post: VecN<N>,
    /// Impulse on the robot at the swing foot `[tangential, normal]`, N·s.
    pub impulse: Vector2<f64>,
    /// Velocity of the old stance foot just after impact (it must lift off: vertical > 0).
    pub old_stance_foot_velocity: Vector2<f64>,
    /// `q⁺ = Δ_q q⁻` (legs relabelled).
    pub q_plus: VecN<N>,
    /// `q̇⁺ = Δ_q̇(q⁻) q̇⁻` (legs relabelled).
    pub qd_plus: VecN<N>,
    /// Coulomb coefficient the impulse needs, `|F_t| / F_n`.
    pub friction_ratio: f64,
    /// Friction coefficient of the model, for [`ImpactResult::problems`].
    pub mu: f64,
}

impl<const N: usize> ImpactResult<N> {
    /// The ways this impact is not a valid walking impact, in words (empty if valid).
    pub fn problems(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.impulse[1].is_nan() || self.impulse[1] <= 0.0 {
            out.push(format!(
                "normal impulse {:.6} N·s is not positive (the ground would pull the foot)",
                self.impulse[1]
            ));
        } else if self.friction_ratio > self.mu {
            out.push(format!(
                "impulse leaves the friction cone: |F_t|/F_n = {:.4} > μ = {}",
                self.friction_ratio, self.mu
            ));
        }
        if self.old_stance_foot_velocity[1].is_nan() || self.old_stance_foot_velocity[1] <= 0.0 {
            out.push(format!(
                "the new swing foot does not lift off (vertical velocity {:.6} m/s after impact)",
                self.old_stance_foot_velocity[1]
            ));
        }
        out
    }
}

/// The leg swap on configurations, `q⁺ = Δ_q q⁻ = R q⁻ + c`.
pub fn relabel<const N: usize>(model: &Model<N>, q: &VecN<N>) -> VecN<N> {
    model.relabel_matrix * q + model.relabel_offset
}

/// Solve for the post-impact velocities (before relabelling), the impulse and the
/// old stance-foot velocity. Writes M into `data`.
///
/// The extended system `[De −E2ᵀ; E2 0][q̇e⁺; F] = [De q̇e⁻; 0]` is reduced exactly to
/// N×N: with the stance-foot velocity `ṗ⁺ = −J q̇⁺`, `De`'s coupling block equal to
/// `m J_comᵀ`, and `F = m (v_com⁺ − v_com⁻)`,
/// `(M − m J_comᵀJ − m Jᵀ J_com + m JᵀJ) q̇⁺ = (M − m Jᵀ J_com) q̇⁻`.
fn solve_impact<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> Result<(VecN<N>, Vector2<f64>, Vector2<f64>), DynamicsError> {
    forward_kinematics(model, data, q);
    crba_after_kinematics(model, data);
    let j = frame_jacobian(model, data, model.swing_foot);
    let jc = com_jacobian(model, data);
    let m = model.total_mass;
    let jtjc = j.transpose() * jc;
    let mw: MatN<N> = data.m - m * (jtjc + jtjc.transpose()) + m * j.transpose() * j;
    let rhs = data.m * qd - m * (jtjc * qd);
    let qd_post = spd_solve(&mw, &rhs).map_err(|_| DynamicsError::SingularImpact)?;
    let foot_v = -(j * qd_post);
    let impulse = m * (jc * qd_post + foot_v - jc * qd);
    Ok((qd_post, impulse, foot_v))
}

/// Rigid impact map with relabelling (eq. 6): post-impact state, impulse and validity checks.
pub fn impact_map<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> Result<ImpactResult<N>, DynamicsError> {
    let (qd_post, impulse, foot_v) = solve_impact(model, data, q, qd)?;
    Ok(ImpactResult {
        qd_post,
        impulse,
        old_stance_foot_velocity: foot_v,
        q_plus: relabel(model, q),
        qd_plus: model.relabel_matrix * qd_post,
        friction_ratio: if impulse[1] > 0.0 {
            impulse[0].abs() / impulse[1]
        } else {
            f64::INFINITY
        },
        mu: model.mu,
    })
}

/// The velocity impact matrix `Δ_q̇(q⁻)` (with relabelling): `q̇⁺ = Δ_q̇(q⁻) q̇⁻`.
pub fn impact_matrix<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
) -> Result<MatN<N>, DynamicsError> {
    let mut out = MatN::<N>::zeros();
    for k in 0..N {
        let mut e = VecN::<N>::zeros();
        e[k] = 1.0;
        let (qd_post, _, _) = solve_impact(model, data, q, &e)?;
        out.set_column(k, &(model.relabel_matrix * qd_post));
    }
    Ok(out)
}
