//! The NDOB's settings and formulas (eqs. 16–17): `X = (ε/ν2) I`, `p(q̇) = X⁻¹q̇`, the rate of
//! `z`, and ν2 over a gait.

use super::jump::{jump_paper, jump_predicted, JumpMap};
use crate::gait::Gait;
use crate::model::{crba, hip_position, Data, MatN, Model, VecN};
use serde::Serialize;
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
/// Invalid observer settings.
pub enum ObserverError {
    #[error("observer ε = {0} must be positive")]
    /// ε is not a positive number.
    Epsilon(f64),
    #[error("ν2 = {0} must be positive")]
    /// ν2 is not a positive number.
    Nu2(f64),
    #[error("observer ε = {0} s is too large: an observer slower than {max:e} s estimates nothing in a run (and its error weighting makes the integrator crawl); ε must be ≤ {max:e}", max = MAX_EPS)]
    /// ε is above [`MAX_EPS`].
    TooSlow(f64),
    #[error("{}{message}", key.as_ref().map_or(String::new(), |k| format!("{k}: ")))]
    /// A setting of an observer is wrong (a key it does not have, a value out of range).
    Setting {
        /// The key, when the error is about one.
        key: Option<String>,
        /// What is wrong.
        message: String,
    },
    #[error("there is no observer called \"{name}\": the observers are {}, or \"none\" (the nominal controller) or \"ideal\" (compensating the true disturbance)", known.iter().map(|k| format!("\"{k}\"")).collect::<Vec<_>>().join(", "))]
    /// No observer is registered by that name.
    Unknown {
        /// The name asked for.
        name: String,
        /// The names registered.
        known: Vec<String>,
    },
    #[error("an observer's name is a plain word of letters, digits, '_' and '-' (at most 64): {0:?} is not")]
    /// A name that cannot be registered.
    Name(String),
    #[error("the observer name \"{0}\" is taken")]
    /// A name already registered (or `none`, `ideal`).
    Taken(String),
    #[error("no observer for a model of {0} joints (the sizes are 2 to 7)")]
    /// A model size the registry does not build for.
    Size(usize),
}

pub use crate::limits::MAX_EPS;

/// Observer settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ndob {
    /// ε of `X = (ε/ν2) I`: the estimate's time constant is at most ε.
    pub eps: f64,
    /// Upper bound of M's eigenvalues over the workspace.
    pub nu2: f64,
    /// What happens to the estimate at an impact.
    pub jump: JumpMap,
}

impl Ndob {
    /// Settings, checked (ε and ν2 positive).
    pub fn new(eps: f64, nu2: f64, jump: JumpMap) -> Result<Self, ObserverError> {
        if !(eps.is_finite() && eps > 0.0) {
            return Err(ObserverError::Epsilon(eps));
        }
        if eps > MAX_EPS {
            return Err(ObserverError::TooSlow(eps));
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
}

impl Ndob {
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
        jump_predicted(
            self.jump,
            self.x(),
            dhat_minus,
            qd_minus,
            predicted_plus,
            measured_plus,
        )
    }

    /// The paper's jump (29): `z⁺ = z⁻ − X⁻¹(q̇⁺ − q̇⁻)` with `q̇⁺` relabelled.
    pub fn jump_paper<const N: usize>(
        &self,
        z: &VecN<N>,
        qd_minus: &VecN<N>,
        qd_plus: &VecN<N>,
    ) -> VecN<N> {
        jump_paper(self.x(), z, qd_minus, qd_plus)
    }
}

/// The estimate's norm beyond which an observer has diverged, N·m: 100 × the largest
/// gravitational torque the robot can exert about its stance foot (total weight × standing hip
/// height). The component and the simulator's controller clock both stop there.
pub fn divergence_bound<const N: usize>(model: &Model<N>) -> f64 {
    let reach = hip_position(model, &mut Data::new(model), &VecN::zeros())[1];
    100.0 * model.total_mass * 9.81 * reach.abs().max(0.1)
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
