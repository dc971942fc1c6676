//! The NDOB on a controller clock: (16)–(17) discretised over one sample period `h`.
//!
//! With `d̂ = z + X⁻¹q̇` the observer (16) is `d/dt d̂ = L(h − Bu − d̂) + X⁻¹q̈`, `L = X⁻¹M⁻¹`.
//! Over a sample period with `M`, `h(q, q̇)` and the held `Bu` frozen and `q̇` moving linearly
//! between the two measurements (`q̈ = Δq̇/h`, `Δq̇ = q̇_k − q̇_{k−1}`), this is the linear decay
//! `d/dt d̂ = −L (d̂ − w)` towards
//!
//! `w = h(q, q̇) − B u + M Δq̇ / h`,
//!
//! the disturbance a finite-difference inverse dynamics sees over the period (`L⁻¹X⁻¹ = M`).
//! Every discretisation here is `d̂_k = w + G (d̂_{k−1} − w)` with its own `G`:
//!
//! | discretisation | `G` | stable (frozen M) |
//! | --- | --- | --- |
//! | [`Discretization::Euler`] (forward Euler of (16)–(17) in `z`) | `I − hL` | `h < 2/λ_max(L) = 2 x λ_min(M)` |
//! | [`Discretization::BackwardEuler`] | `(I + hL)⁻¹` | any `h` |
//! | [`Discretization::Exact`] (the exact solution for frozen M, h, Bu and linear q̇) | `exp(−hL)` | any `h` |
//!
//! Forward Euler freezes `M`, `h` at the period's start (sample k−1); backward Euler and the
//! exponential at its end (sample k, the newest measurement — for the exponential this halved
//! RMS ‖y‖ in the paper's push at 1 kHz, 4.22e-3 → 2.46e-3 rad, against the period's start:
//! `hzd-ndob rate-study`). All three reduce to the continuous observer as `h → 0`; at low rates
//! the stable two tend to `w`, a finite-difference estimate (the observer's filtering is then
//! the sample period's). The estimate's error obeys `e_k = G e_{k−1}` plus the change of `d`
//! over the period: the test problem of [`Discretization::Euler`]'s bound.

pub use super::interface::{Discretization, SampleTerms};
use super::jump::{force_attachment, jump, ImpactContext};
use super::{Ndob, SampledObserver};
use crate::disturbance::{Attachment, Disturbance};
use crate::linalg::{exp_neg_times, symmetric_eigen};
use crate::model::{cholesky_in_place, cholesky_solve, DynamicsError, MatN, Model, VecN};

/// The largest sample period at which forward Euler is stable with `M` frozen:
/// `2/λ_max(L) = 2 x λ_min(M)`, s.
pub fn euler_period_bound<const N: usize>(ndob: &Ndob, m: &MatN<N>) -> f64 {
    let (l, _) = symmetric_eigen(m);
    2.0 * ndob.x() * l.min()
}

/// A running discrete-time NDOB: the estimate, the previous sample, and (for the
/// force-re-estimating jump map) where it believes the force acts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteObserver<const N: usize> {
    /// Settings (ε, ν2, the jump map).
    pub ndob: Ndob,
    /// The discretisation.
    pub discretization: Discretization,
    dhat: VecN<N>,
    prev: Option<SampleTerms<N>>,
    at: Option<Attachment>,
    /// The state before the last call, for [`SampledObserver::revert`].
    before: Saved<N>,
}

/// What [`SampledObserver::revert`] restores.
type Saved<const N: usize> = (VecN<N>, Option<SampleTerms<N>>, Option<Attachment>);

impl<const N: usize> DiscreteObserver<N> {
    /// An observer starting at `d̂ = 0` for `model` (the controller's) under `disturbances`.
    pub fn new(
        ndob: Ndob,
        discretization: Discretization,
        model: &Model<N>,
        disturbances: &[Disturbance<N>],
    ) -> Self {
        let at = force_attachment(ndob.jump, model, disturbances);
        DiscreteObserver {
            ndob,
            discretization,
            dhat: VecN::<N>::zeros(),
            prev: None,
            at,
            before: (VecN::<N>::zeros(), None, at),
        }
    }

    fn save(&mut self) {
        self.before = (self.dhat, self.prev, self.at);
    }

    /// The current estimate d̂.
    pub fn estimate(&self) -> VecN<N> {
        self.dhat
    }

    /// The previous sample's terms (`None` before the first sample).
    pub fn previous(&self) -> Option<&SampleTerms<N>> {
        self.prev.as_ref()
    }

    /// The update at a sample `h` s after the previous one, with the generalised input `bu`
    /// that was applied over the period (as the controller commanded it): the new estimate.
    /// The first sample only records its terms (`d̂` stays 0).
    pub fn update(
        &mut self,
        h: f64,
        now: &SampleTerms<N>,
        bu: &VecN<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        self.save();
        if let Some(p) = self.prev.filter(|_| h > 0.0) {
            let x = self.ndob.x();
            let dqd = now.qd - p.qd;
            self.dhat = match self.discretization {
                Discretization::Euler => {
                    // d̂ + hL(w − d̂) with L, w at the period's start.
                    let w = p.h - bu + p.m * dqd / h;
                    self.dhat + p.m_inv * (w - self.dhat) * (h / x)
                }
                Discretization::BackwardEuler => {
                    // (I + hL) d̂_k = d̂_{k−1} + hL w, i.e. (M + (h/x) I) d̂_k = M d̂_{k−1} + (h/x) w.
                    let w = now.h - bu + now.m * dqd / h;
                    let a = now.m + MatN::<N>::identity() * (h / x);
                    let mut l = MatN::<N>::zeros();
                    if !cholesky_in_place(&a, &mut l) {
                        return Err(DynamicsError::NotPositiveDefinite);
                    }
                    let mut v = now.m * self.dhat + w * (h / x);
                    cholesky_solve(&l, &mut v);
                    v
                }
                Discretization::Exact => {
                    // w + exp(−hX⁻¹M⁻¹)(d̂ − w), M⁻¹ at the period's end.
                    let w = now.h - bu + now.m * dqd / h;
                    w + exp_neg_times(&now.m_inv, h / x, &(self.dhat - w))
                }
            };
        }
        self.prev = Some(*now);
        Ok(self.dhat)
    }

    /// A sample at which the estimate is held (frozen): only this sample's terms are kept,
    /// for the period after the hold.
    pub fn hold(&mut self, now: &SampleTerms<N>) {
        self.save();
        self.prev = Some(*now);
    }

    /// The first sample after an impact: the jump map with the measurements the controller has
    /// — the last sample before the impact and this one (relabelled) — in place of a period's
    /// update (a period across an impact has no acceleration to difference). With the paper's
    /// map (29) this keeps `d̂` (`d̂_k = d̂_{k−1}`). `q_minus` is the previous sample's measured
    /// position. This sample's terms become the previous ones.
    pub fn on_impact(
        &mut self,
        ctx: &mut ImpactContext<N>,
        now: &SampleTerms<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        self.save();
        ctx.dhat_minus = self.dhat;
        self.dhat = jump(self.ndob.jump, self.ndob.x(), &mut self.at, ctx)?;
        self.prev = Some(*now);
        Ok(self.dhat)
    }
}

impl<const N: usize> SampledObserver<N> for DiscreteObserver<N> {
    fn estimate(&self) -> VecN<N> {
        self.dhat
    }

    fn update(
        &mut self,
        h: f64,
        now: &SampleTerms<N>,
        bu: &VecN<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        DiscreteObserver::update(self, h, now, bu)
    }

    fn hold(&mut self, now: &SampleTerms<N>) {
        DiscreteObserver::hold(self, now)
    }

    fn on_impact(
        &mut self,
        ctx: &mut ImpactContext<N>,
        now: &SampleTerms<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        DiscreteObserver::on_impact(self, ctx, now)
    }

    fn revert(&mut self) {
        (self.dhat, self.prev, self.at) = self.before;
    }

    fn box_clone(&self) -> Box<dyn SampledObserver<N>> {
        Box::new(*self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observer::JumpMap;

    fn mass() -> MatN<3> {
        MatN::<3>::new(2.0, 0.3, 0.1, 0.3, 1.0, 0.2, 0.1, 0.2, 0.5)
    }

    /// The frozen-M test problem: a constant disturbance `d` on a robot at rest under no
    /// input (`h(q, q̇) = G`, `q̈ = M⁻¹(d − G)`); the estimate's error after `k` samples.
    fn error_after(disc: Discretization, period: f64, samples: usize) -> f64 {
        let ndob = Ndob::new(0.1, 2.0, JumpMap::Paper).unwrap();
        let m = mass();
        let g = VecN::<3>::new(1.0, -2.0, 0.5);
        let d = VecN::<3>::new(3.0, 1.0, -2.0);
        let qdd = spd(&m) * (d - g);
        let mut o = DiscreteObserver {
            ndob,
            discretization: disc,
            dhat: VecN::<3>::zeros(),
            prev: None,
            at: None,
            before: (VecN::<3>::zeros(), None, None),
        };
        let bu = VecN::<3>::zeros();
        let mut last = 0.0;
        for k in 0..=samples {
            let now = SampleTerms {
                q: VecN::<3>::zeros(),
                qd: qdd * (k as f64 * period),
                m,
                h: g,
                m_inv: spd(&m),
            };
            last = (o.update(period, &now, &bu).unwrap() - d).norm();
        }
        last
    }

    fn spd(m: &MatN<3>) -> MatN<3> {
        m.try_inverse().unwrap()
    }

    #[test]
    fn euler_is_stable_just_below_its_bound_and_unstable_just_above() {
        let ndob = Ndob::new(0.1, 2.0, JumpMap::Paper).unwrap();
        let bound = euler_period_bound(&ndob, &mass());
        // 2 x λ_min(M), λ_min from the characteristic polynomial's smallest root.
        let (l, _) = symmetric_eigen(&mass());
        assert!((bound - 2.0 * 0.05 * l.min()).abs() < 1e-15);
        let start = 3.0f64.hypot(1.0).hypot(2.0);
        let below = error_after(Discretization::Euler, 0.98 * bound, 2000);
        let above = error_after(Discretization::Euler, 1.02 * bound, 2000);
        assert!(below < 1e-6 * start, "below the bound: error {below}");
        assert!(above > 1e3 * start, "above the bound: error {above}");
        // The stable discretisations converge at any period, here 10× and 1000× Euler's bound.
        for disc in [Discretization::BackwardEuler, Discretization::Exact] {
            for f in [10.0, 1000.0] {
                let e = error_after(disc, f * bound, 400);
                assert!(e < 1e-9 * start, "{disc:?} at {f}× the bound: {e}");
            }
        }
    }

    #[test]
    fn the_exact_update_is_the_exponential_of_the_observer_flow() {
        // One period from d̂ = 0 with a constant acceleration: against (16)–(17) integrated with
        // tiny Euler steps (M, h, Bu frozen, q̇ linear).
        let ndob = Ndob::new(0.1, 2.0, JumpMap::Paper).unwrap();
        let (m, g, bu) = (
            mass(),
            VecN::<3>::new(1.0, -2.0, 0.5),
            VecN::<3>::new(0.2, 0.0, 0.0),
        );
        let qdd = VecN::<3>::new(0.5, -1.0, 2.0);
        let (h, x) = (0.004, ndob.x());
        let mut o = DiscreteObserver {
            ndob,
            discretization: Discretization::Exact,
            dhat: VecN::<3>::zeros(),
            prev: None,
            at: None,
            before: (VecN::<3>::zeros(), None, None),
        };
        let qd0 = VecN::<3>::new(0.1, 0.2, -0.3);
        let m_inv = spd(&m);
        o.update(
            h,
            &SampleTerms {
                q: VecN::<3>::zeros(),
                qd: qd0,
                m,
                h: g,
                m_inv,
            },
            &bu,
        )
        .unwrap();
        let got = o
            .update(
                h,
                &SampleTerms {
                    q: VecN::<3>::zeros(),
                    qd: qd0 + qdd * h,
                    m,
                    h: g,
                    m_inv,
                },
                &bu,
            )
            .unwrap();
        let n = 200_000;
        let dt = h / n as f64;
        let mut z = -qd0 / x;
        for i in 0..n {
            let qd = qd0 + qdd * (i as f64 * dt);
            let dhat = z + qd / x;
            z += m_inv * (g - bu - dhat) * (dt / x);
        }
        let want = z + (qd0 + qdd * h) / x;
        assert!((got - want).amax() < 1e-4 * want.amax(), "{got} vs {want}");
    }
}
