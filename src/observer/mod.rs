//! The nonlinear disturbance observer (eqs. 16–17) and its jump maps at impact (eq. 29).
//!
//! `ż = −L z + L (C q̇ + G − B u − p)`, `d̂ = z + p`, `p = X⁻¹ q̇`, `L = X⁻¹ M⁻¹`,
//! `X = (ε/ν2) I`. With `d̂ = z + p` this is `ż = X⁻¹ M⁻¹ (h − B u − d̂)`.

use crate::gait::Gait;
use crate::model::{crba, Data, MatN, Model, VecN};
use serde::Serialize;
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum ObserverError {
    #[error("observer ε = {0} must be positive")]
    Epsilon(f64),
    #[error("ν2 = {0} must be positive")]
    Nu2(f64),
}

/// What happens to the observer state at an impact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JumpMap {
    /// The paper's map (29): `z⁺ = z⁻ − X⁻¹(Δ_q̇(q⁻) q̇⁻ − q̇⁻)`, so `d̂⁺ = d̂⁻`.
    Paper,
    /// No jump: `z⁺ = z⁻` (so `d̂` jumps by `X⁻¹(q̇⁺ − q̇⁻)`).
    Continuous,
    /// Re-estimate the force at the known point of application: `F̂` from `d̂⁻ = Jₚᵀ(q⁻) F̂`
    /// (least squares), restart at `d̂⁺ = Jₚᵀ(q⁺) F̂`.
    ForceReestimate,
    /// The paper's map (29) with `Δ_q̇(q⁻) q̇⁻` predicted by the controller's model from the
    /// measured state, the estimate then formed with the measured `q̇⁺`: the same as
    /// [`JumpMap::Paper`] on an exact model without noise, while with model error `d̂` jumps by
    /// `X⁻¹(q̇⁺ − Δ_q̇(q⁻) q̇⁻)` at every impact. ([`JumpMap::Paper`] applies (29) to the
    /// measured velocities, which keeps `d̂⁺ = d̂⁻` whatever the model.)
    PaperPredicted,
}

/// Observer settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ndob {
    pub eps: f64,
    /// Upper bound of M's eigenvalues over the workspace.
    pub nu2: f64,
    pub jump: JumpMap,
}

impl Ndob {
    pub fn new(eps: f64, nu2: f64, jump: JumpMap) -> Result<Self, ObserverError> {
        if !(eps.is_finite() && eps > 0.0) {
            return Err(ObserverError::Epsilon(eps));
        }
        if !(nu2.is_finite() && nu2 > 0.0) {
            return Err(ObserverError::Nu2(nu2));
        }
        Ok(Ndob { eps, nu2, jump })
    }

    /// `X = x I` with `x = ε/ν2`.
    pub fn x(&self) -> f64 {
        self.eps / self.nu2
    }

    /// `p(q̇) = X⁻¹ q̇`.
    pub fn p<const N: usize>(&self, qd: &VecN<N>) -> VecN<N> {
        qd / self.x()
    }

    /// `d̂ = z + p(q̇)`.
    pub fn estimate<const N: usize>(&self, z: &VecN<N>, qd: &VecN<N>) -> VecN<N> {
        z + self.p(qd)
    }

    /// `z(0) = −p(q̇(0))`, so that `d̂(0) = 0`.
    pub fn initial_state<const N: usize>(&self, qd0: &VecN<N>) -> VecN<N> {
        -self.p(qd0)
    }

    /// `ż` given `M⁻¹`, `h`, the applied generalised input `B u` and `d̂`.
    pub fn rate<const N: usize>(
        &self,
        m_inv: &MatN<N>,
        h: &VecN<N>,
        bu: &VecN<N>,
        dhat: &VecN<N>,
    ) -> VecN<N> {
        m_inv * (h - bu - dhat) / self.x()
    }

    /// The estimate after an impact for the [`JumpMap::Paper`] and [`JumpMap::Continuous`] maps,
    /// applied to `z = d̂ − p(q̇)` as the paper writes them: `d̂⁺ = z⁺ + p(q̇⁺)`.
    /// ([`JumpMap::ForceReestimate`] needs the kinematics: see the simulator.)
    pub fn jump<const N: usize>(
        &self,
        dhat_minus: &VecN<N>,
        qd_minus: &VecN<N>,
        qd_plus: &VecN<N>,
    ) -> VecN<N> {
        self.jump_predicted(dhat_minus, qd_minus, qd_plus, qd_plus)
    }

    /// [`Ndob::jump`] with the post-impact velocity in (29) (`predicted_plus`, the model's
    /// `Δ_q̇(q⁻) q̇⁻` for [`JumpMap::PaperPredicted`]) apart from the one the estimate is
    /// formed with (`measured_plus`): `d̂⁺ = z⁺ + p(q̇⁺_measured)`.
    pub fn jump_predicted<const N: usize>(
        &self,
        dhat_minus: &VecN<N>,
        qd_minus: &VecN<N>,
        predicted_plus: &VecN<N>,
        measured_plus: &VecN<N>,
    ) -> VecN<N> {
        let z_minus = dhat_minus - self.p(qd_minus);
        let z_plus = match self.jump {
            JumpMap::Paper | JumpMap::PaperPredicted => {
                self.jump_paper(&z_minus, qd_minus, predicted_plus)
            }
            JumpMap::Continuous | JumpMap::ForceReestimate => z_minus,
        };
        self.estimate(&z_plus, measured_plus)
    }

    /// The paper's jump (29): `z⁺ = z⁻ − X⁻¹(q̇⁺ − q̇⁻)` with `q̇⁺` relabelled.
    pub fn jump_paper<const N: usize>(
        &self,
        z: &VecN<N>,
        qd_minus: &VecN<N>,
        qd_plus: &VecN<N>,
    ) -> VecN<N> {
        z - (qd_plus - qd_minus) / self.x()
    }
}

/// ν2: the largest eigenvalue of M over the gait's constraint surface (401 points from θ⁺ to θ⁻),
/// times 1.1 for the states the robot visits off the surface.
pub fn nu2_over_gait<const N: usize>(model: &Model<N>, gait: &Gait<N>) -> f64 {
    let mut data = Data::new(model);
    let mut best: f64 = 0.0;
    for i in 0..=400 {
        let th = gait.theta_plus + (gait.theta_minus - gait.theta_plus) * i as f64 / 400.0;
        let m = *crba(model, &mut data, &gait.q_of_theta(th));
        // Largest eigenvalue of a symmetric positive definite matrix by power iteration.
        let mut v = VecN::<N>::from_element(1.0);
        let mut lam = 0.0;
        for _ in 0..200 {
            let w = m * v;
            let nl = w.norm();
            v = w / nl;
            if (nl - lam).abs() < 1e-12 * nl {
                lam = nl;
                break;
            }
            lam = nl;
        }
        best = best.max(lam);
    }
    1.1 * best
}
