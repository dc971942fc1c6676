//! The two legs and the coordinates of each stance: the caller's fixed labelling (the model's
//! coordinates with the first leg in stance) against the model's coordinates for the leg
//! actually in stance, through the model's leg swap `q⁺ = R q⁻ + c` (the impact's relabelling).

use crate::model::{MatN, Model, VecN};
use serde::{Deserialize, Serialize};

/// A leg, by the model's labelling at the start: [`Leg::First`] is the model's stance leg for
/// the coordinates as written (for RABBIT the `stance_*` joints), [`Leg::Second`] the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Leg {
    /// The model's stance leg in the fixed labelling.
    #[default]
    First,
    /// The model's swing leg in the fixed labelling.
    Second,
}

impl Leg {
    /// The other leg.
    pub fn other(self) -> Leg {
        match self {
            Leg::First => Leg::Second,
            Leg::Second => Leg::First,
        }
    }

    /// `"first"` or `"second"`.
    pub fn name(self) -> &'static str {
        match self {
            Leg::First => "first",
            Leg::Second => "second",
        }
    }
}

/// The maps between the fixed labelling and the model's coordinates with the second leg in
/// stance: `q_B = R q_A + c`, `q̇_B = R q̇_A`, generalised forces `τ_A = Rᵀ τ_B` (the same power).
#[derive(Debug, Clone, Copy)]
pub struct LegSwap<const N: usize> {
    r: MatN<N>,
    r_inv: MatN<N>,
    c: VecN<N>,
}

impl<const N: usize> LegSwap<N> {
    /// The swap of `model` (`None` if its relabelling matrix is singular).
    pub fn new(model: &Model<N>) -> Option<Self> {
        let r = model.relabel_matrix;
        Some(LegSwap {
            r,
            r_inv: r.try_inverse()?,
            c: model.relabel_offset,
        })
    }

    /// The model's coordinates for `stance` from the fixed labelling's `(q, q̇)`.
    #[inline]
    pub fn to_stance(&self, stance: Leg, q: &VecN<N>, qd: &VecN<N>) -> (VecN<N>, VecN<N>) {
        match stance {
            Leg::First => (*q, *qd),
            Leg::Second => (self.r * q + self.c, self.r * qd),
        }
    }

    /// The fixed labelling's `(q, q̇)` from the model's coordinates for `stance`.
    #[inline]
    pub fn from_stance(&self, stance: Leg, q: &VecN<N>, qd: &VecN<N>) -> (VecN<N>, VecN<N>) {
        match stance {
            Leg::First => (*q, *qd),
            Leg::Second => (self.r_inv * (q - self.c), self.r_inv * qd),
        }
    }

    /// Motor torques (the first N−1 entries; joint `i + 1`'s motor is entry `i`) computed in
    /// the model's coordinates for `stance`, as the fixed labelling's motors see them.
    #[inline]
    pub fn torque_from_stance(&self, stance: Leg, u: &VecN<N>) -> VecN<N> {
        match stance {
            Leg::First => *u,
            Leg::Second => {
                let bu = crate::control::ControlTerms::<N>::actuate(u);
                let tau = self.r.transpose() * bu;
                VecN::<N>::from_fn(|i, _| if i + 1 < N { tau[i + 1] } else { 0.0 })
            }
        }
    }

    /// Motor torques of the fixed labelling (the first N−1 entries) in the model's coordinates
    /// for `stance`: the torques the motors keep through a leg swap, `B⁺u⁺ = R⁻ᵀ B u`.
    #[inline]
    pub fn torque_to_stance(&self, stance: Leg, u: &VecN<N>) -> VecN<N> {
        match stance {
            Leg::First => *u,
            Leg::Second => {
                let bu = crate::control::ControlTerms::<N>::actuate(u);
                let tau = self.force_to_stance(stance, &bu);
                VecN::<N>::from_fn(|i, _| if i + 1 < N { tau[i + 1] } else { 0.0 })
            }
        }
    }

    /// Generalised forces of the fixed labelling in the model's coordinates for `stance`
    /// (`τ_B = R⁻ᵀ τ_A`): what a plant pinned at that stance foot receives.
    #[inline]
    pub fn force_to_stance(&self, stance: Leg, tau: &VecN<N>) -> VecN<N> {
        match stance {
            Leg::First => *tau,
            Leg::Second => self.r_inv.transpose() * tau,
        }
    }
}
