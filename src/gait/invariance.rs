//! Hybrid invariance (OH2): the first two Bézier coefficient columns follow from the last
//! two, θ⁻ and the impact map.

use super::{Gait, GaitError};
use crate::model::{impact_map, relabel, Data, Model, VecN};

/// The impact of a gait's pre-impact point on the zero-dynamics manifold.
#[derive(Debug, Clone, PartialEq)]
pub struct InvariantImpact<const N: usize> {
    /// Pre-impact configuration `q⁻ = T⁻¹ [α_M; θ⁻]`.
    pub q_minus: VecN<N>,
    /// `σ(θ⁻) = dq/dθ` at the end of the step (pre-impact velocity per unit θ̇⁻).
    pub sigma_minus: VecN<N>,
    /// Post-impact configuration `Δ_q q⁻`.
    pub q_plus: VecN<N>,
    /// `Δ_q̇(q⁻) σ(θ⁻)`: post-impact velocity per unit θ̇⁻.
    pub qd_plus: VecN<N>,
    /// θ⁺ = c0 q⁺.
    pub theta_plus: f64,
    /// `α₀` and `α₁` that make the gait invariant (augmented vectors).
    pub alpha0: VecN<N>,
    /// α₁ (augmented).
    pub alpha1: VecN<N>,
    /// Impulse per unit θ̇⁻ `[tangential, normal]` and the old stance foot's lift-off velocity.
    pub impulse: [f64; 2],
    /// The old stance foot's upward velocity per unit θ̇⁻, m/s.
    pub lift_off: f64,
}

/// Compute the invariant impact of `gait` (from α_M, α_{M−1} and θ⁻).
pub fn invariant_impact<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
) -> Result<InvariantImpact<N>, GaitError> {
    let m = gait.degree();
    let mut data = Data::new(model);
    let mut end = gait.coeffs[m];
    end[N - 1] = gait.theta_minus;
    let q_minus = gait.t_inv * end;
    let q_plus = relabel(model, &q_minus);
    let theta_plus = gait.theta(&q_plus);
    let dtheta = gait.theta_minus - theta_plus;
    if dtheta.abs() < 1e-9 {
        return Err(GaitError::EmptyPhase(theta_plus));
    }
    let mut slope = (gait.coeffs[m] - gait.coeffs[m - 1]) * (m as f64 / dtheta);
    slope[N - 1] = 1.0;
    let sigma_minus = gait.t_inv * slope;
    let r = impact_map(model, &mut data, &q_minus, &sigma_minus)
        .map_err(|e| GaitError::Numerical(e.to_string()))?;
    let qd_plus = r.qd_plus;
    let thd = gait.theta(&qd_plus);
    if thd <= 0.0 {
        return Err(GaitError::PhaseReverses(thd));
    }
    let mut alpha0 = gait.t * q_plus;
    alpha0[N - 1] = theta_plus;
    let mut alpha1 = alpha0 + gait.t * qd_plus * (dtheta / (m as f64 * thd));
    alpha1[N - 1] = theta_plus + dtheta / m as f64;
    Ok(InvariantImpact {
        q_minus,
        sigma_minus,
        q_plus,
        qd_plus,
        theta_plus,
        alpha0,
        alpha1,
        impulse: [r.impulse[0], r.impulse[1]],
        lift_off: r.old_stance_foot_velocity[1],
    })
}

/// Make `gait` hybrid invariant: set θ⁺, α₀ and α₁ from the impact map.
pub fn impose_invariance<const N: usize>(
    model: &Model<N>,
    gait: &mut Gait<N>,
) -> Result<InvariantImpact<N>, GaitError> {
    // θ⁺ enters σ(θ⁻) through Δθ, and σ(θ⁻) only through α_M, α_{M−1}: one pass is exact.
    let imp = invariant_impact(model, gait)?;
    gait.theta_plus = imp.theta_plus;
    gait.coeffs[0] = imp.alpha0;
    gait.coeffs[1] = imp.alpha1;
    gait.set_phase_coefficients();
    Ok(imp)
}

/// Largest deviation of θ⁺, α₀ and α₁ from what hybrid invariance requires.
pub fn invariance_defect<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
) -> Result<f64, GaitError> {
    let imp = invariant_impact(model, gait)?;
    let mut d = (imp.theta_plus - gait.theta_plus).abs();
    for i in 0..N - 1 {
        d = d.max((imp.alpha0[i] - gait.coeffs[0][i]).abs());
        d = d.max((imp.alpha1[i] - gait.coeffs[1][i]).abs());
    }
    Ok(d)
}
