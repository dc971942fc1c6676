//! The observer's jump maps at an impact (eq. 29 and its alternatives): what becomes of the
//! estimate `d̂` when the legs swap. Changing or adding a jump map touches this file only.

use crate::disturbance::{relocate, Attachment, Disturbance};
use crate::model::{
    forward_kinematics, impact_map, point_jacobian, Data, DynamicsError, Model, VecN,
};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// What happens to the observer state at an impact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(
    feature = "cli",
    derive(clap::ValueEnum),
    value(rename_all = "snake_case")
)]
pub enum JumpMap {
    /// The paper's map (29): `z⁺ = z⁻ − X⁻¹(Δ_q̇(q⁻) q̇⁻ − q̇⁻)`, so `d̂⁺ = d̂⁻`.
    #[default]
    Paper,
    /// No jump: `z⁺ = z⁻` (so `d̂` jumps by `X⁻¹(q̇⁺ − q̇⁻)`).
    Continuous,
    /// Re-estimate the force at the known point of application: `F̂` from `d̂⁻ = Jₚᵀ(q⁻) F̂`
    /// (least squares), restart at `d̂⁺ = Jₚᵀ(q⁺) F̂`.
    #[cfg_attr(feature = "cli", value(alias = "force"))]
    ForceReestimate,
    /// The paper's map (29) with `Δ_q̇(q⁻) q̇⁻` predicted by the controller's model from the
    /// measured state, the estimate then formed with the measured `q̇⁺`: the same as
    /// [`JumpMap::Paper`] on an exact model without noise, while with model error `d̂` jumps by
    /// `X⁻¹(q̇⁺ − Δ_q̇(q⁻) q̇⁻)` at every impact. ([`JumpMap::Paper`] applies (29) to the
    /// measured velocities, which keeps `d̂⁺ = d̂⁻` whatever the model.)
    #[cfg_attr(feature = "cli", value(alias = "paper-predicted"))]
    PaperPredicted,
}

impl JumpMap {
    /// The files' word for it.
    pub fn name(self) -> &'static str {
        match self {
            JumpMap::Paper => "paper",
            JumpMap::Continuous => "continuous",
            JumpMap::ForceReestimate => "force_reestimate",
            JumpMap::PaperPredicted => "paper_predicted",
        }
    }
}

/// What the observer sees of an impact: the controller's model (not the plant's), and the
/// measured state just before the impact and just after it (relabelled).
pub struct ImpactContext<'a, const N: usize> {
    /// When the observer meets the impact, s.
    pub t: f64,
    /// The controller's model.
    pub model: &'a Model<N>,
    /// Scratch space for the jump's kinematics.
    pub data: &'a mut Data<N>,
    /// Measured positions just before the impact.
    pub q_minus: VecN<N>,
    /// Measured velocities just before the impact.
    pub qd_minus: VecN<N>,
    /// Positions just after the impact, relabelled.
    pub q_plus: VecN<N>,
    /// Measured velocities just after the impact, relabelled.
    pub qd_plus: VecN<N>,
    /// The estimate just before the impact.
    pub dhat_minus: VecN<N>,
}

/// Where the force-re-estimating map starts believing the (first) force acts, on the
/// observer's `model`; `None` for the other maps (or without a force).
pub fn force_attachment<const N: usize>(
    map: JumpMap,
    model: &Model<N>,
    disturbances: &[Disturbance<N>],
) -> Option<Attachment> {
    match map {
        JumpMap::ForceReestimate => disturbances
            .iter()
            .find(|d| matches!(d, Disturbance::Force { .. }))
            .map(|d| d.attachment(model)),
        _ => None,
    }
}

/// The estimate `d̂⁺` after an impact under the jump map `map` of an NDOB with `X = x I`. `at` is
/// where the force-re-estimating map believes the force acts; it follows the leg swap on the
/// observer's model.
pub fn jump<const N: usize>(
    map: JumpMap,
    x: f64,
    at: &mut Option<Attachment>,
    ctx: &mut ImpactContext<N>,
) -> Result<VecN<N>, DynamicsError> {
    let ImpactContext {
        model,
        data,
        q_minus,
        qd_minus,
        q_plus,
        qd_plus,
        dhat_minus,
        ..
    } = ctx;
    Ok(match (map, at.as_mut()) {
        (JumpMap::ForceReestimate, Some(old)) => {
            let new = relocate(model, data, old, q_minus, q_plus);
            let dhat = reestimate(model, data, old, &new, q_minus, q_plus, dhat_minus);
            *old = new;
            dhat
        }
        (JumpMap::PaperPredicted, _) => {
            let p = impact_map(model, data, q_minus, qd_minus)?;
            jump_predicted(map, x, dhat_minus, qd_minus, &p.qd_plus, qd_plus)
        }
        // (ForceReestimate without a force is refused when the loop is validated.)
        _ => jump_predicted(map, x, dhat_minus, qd_minus, qd_plus, qd_plus),
    })
}

/// The estimate after an impact for the [`JumpMap::Paper`], [`JumpMap::PaperPredicted`] and
/// [`JumpMap::Continuous`] maps of an NDOB with `X = x I`, applied to `z = d̂ − p(q̇)` as the
/// paper writes them, with the post-impact velocity in (29) (`predicted_plus`: the model's
/// `Δ_q̇(q⁻) q̇⁻` for [`JumpMap::PaperPredicted`], else the measured one) apart from the one the
/// estimate is formed with (`measured_plus`): `d̂⁺ = z⁺ + p(q̇⁺_measured)`.
pub fn jump_predicted<const N: usize>(
    map: JumpMap,
    x: f64,
    dhat_minus: &VecN<N>,
    qd_minus: &VecN<N>,
    predicted_plus: &VecN<N>,
    measured_plus: &VecN<N>,
) -> VecN<N> {
    let z_minus = dhat_minus - qd_minus / x;
    let z_plus = match map {
        JumpMap::Paper | JumpMap::PaperPredicted => {
            jump_paper(x, &z_minus, qd_minus, predicted_plus)
        }
        JumpMap::Continuous | JumpMap::ForceReestimate => z_minus,
    };
    z_plus + measured_plus / x
}

/// The paper's jump (29): `z⁺ = z⁻ − X⁻¹(q̇⁺ − q̇⁻)` with `q̇⁺` relabelled.
pub fn jump_paper<const N: usize>(
    x: f64,
    z: &VecN<N>,
    qd_minus: &VecN<N>,
    qd_plus: &VecN<N>,
) -> VecN<N> {
    z - (qd_plus - qd_minus) / x
}

/// The force-re-estimating jump: `F̂ = argmin ‖Jₚᵀ(q⁻) F − d̂⁻‖`, restart at `Jₚᵀ(q⁺) F̂`.
/// `model` and the attachments are the observer's (the controller's model), not the plant's.
fn reestimate<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    old: &Attachment,
    new: &Attachment,
    q_minus: &VecN<N>,
    q_plus: &VecN<N>,
    dhat: &VecN<N>,
) -> VecN<N> {
    forward_kinematics(model, data, q_minus);
    let j = point_jacobian(model, data, old.body, &old.position(data));
    let jjt = j * j.transpose();
    let f = match jjt.try_inverse() {
        Some(inv) => inv * (j * dhat),
        None => Vector2::zeros(),
    };
    forward_kinematics(model, data, q_plus);
    point_jacobian(model, data, new.body, &new.position(data)).transpose() * f
}
