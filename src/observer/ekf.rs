//! An extended Kalman filter on the sampled pinned dynamics with a random-walk disturbance state
//! (the discrete–continuous EKF of D. Simon, "Optimal State Estimation", Wiley 2006, §13.2; the
//! disturbance-augmented state of §7.1 and, for robots, of Hu & Xiong, "Contact force estimation
//! for robot manipulator using semiparametric model and disturbance Kalman filter", IEEE T-IE
//! 65(4), 2018).
//!
//! **The model.** The state is `x = [q; q̇; d]` (3N), the motion the pinned dynamics of the
//! controller's model with the sampled input `B u` held over the period and the disturbance a
//! random walk:
//! `q̇ = v`, `v̇ = M(q)⁻¹(B u + d − h(q, v))`, `ḋ = w`, `E[w wᵀ] = s I δ`.
//! The encoders measure `q` and `q̇` at every sample with independent noise of standard
//! deviations `q_noise` and `qd_noise`.
//!
//! **Predict** (period h): the mean by one RK4 step of that model; its covariance by
//! `P ← F P Fᵀ + Q`, `F = I + hA + h²A²/2` with `A = ∂f/∂x` at the filtered state (`∂v̇/∂q`,
//! `∂v̇/∂v` by forward differences of the forward dynamics, `∂v̇/∂d = M⁻¹` exactly), and `Q` the
//! process noise of the frozen chain `q̈ = M⁻¹ d`, `ḋ = w` over h, in closed form (the triple
//! integrator's: `s h⁵/20 M⁻²`, `s h⁴/8 M⁻²`, `s h³/6 M⁻¹` for q with q, q̇, d; `s h³/3 M⁻²`,
//! `s h²/2 M⁻¹` for q̇ with q̇, d; `s h I` for d with d).
//!
//! **Update**: `K = P Hᵀ (H P Hᵀ + R)⁻¹` with `H = [I 0]` (the measured `q`, `q̇`), by a Cholesky
//! solve; `x ← x + K (z − H x)`, `P ← P − K H P` (symmetrised).
//!
//! **Tuning by ε.** The walk's intensity is `s = ν2² σ_q̇² h / ε⁴`. For a single joint of
//! inertia ν2 measured by its velocity alone the steady-state filter of `d` is then the
//! second-order low-pass `ω²/(s² + √2 ω s + ω²)` with `ω = 1/ε` (the Kalman–Bucy filter of the
//! double integrator ṗ = d, ḋ = w: poles `ω e^{±3iπ/4}`, `ω⁴ = s/(ν2² σ_q̇² h)`): ε is the time
//! constant of its slowest mode, as for the NDOB (whose rates `ν2/(ε λ_i(M))` are ≥ 1/ε), and
//! lighter joints are faster.
//!
//! **At an impact** (and at a held sample) the kinematic states restart from the measurement
//! after it (`q⁺`, `q̇⁺` with covariance `R`): the impact's velocity jump is not in the smooth
//! model, and the measurement is what is known of it. The disturbance keeps its estimate,
//! `d̂⁺ = d̂⁻` (the paper's (29) rule), its covariance with the kinematic states is dropped and
//! its variance grows by `impact_std²` per joint, since after the leg swap the disturbance acts
//! in other coordinates.
//!
//! The filter runs on a controller clock only: in the flow (exact, continuous measurements) its
//! kinematic states would be the measurement and what is left is the filter on `d` alone, the
//! linear [`KalmanFilter`](super::KalmanFilter).

use super::interface::{Discretization, FlowObserver, SampleTerms, SampledObserver};
use super::{ImpactContext, ObserverFamily};
use crate::disturbance::Disturbance;
use crate::model::{forward_dynamics, Data, DynamicsError, MatN, Model, VecN};
use nalgebra::{Cholesky, DMatrix, DVector};
use std::sync::Arc;

/// The extended Kalman filter's settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ExtendedKalmanFilter {
    /// ε, s: the slowest disturbance mode's time constant (sets the walk's intensity).
    pub eps: f64,
    /// The encoders' angle noise σ_q, rad.
    pub q_noise: f64,
    /// The velocity noise σ_q̇, rad/s.
    pub qd_noise: f64,
    /// The disturbance's standard deviation at the start, N·m per joint.
    pub prior_std: f64,
    /// What an impact adds to the disturbance's standard deviation (in quadrature), N·m.
    pub impact_std: f64,
    /// ν2, M's largest eigenvalue over the gait, kg·m².
    pub nu2: f64,
}

impl ExtendedKalmanFilter {
    /// The random walk's intensity `s = ν2² σ_q̇² h / ε⁴` for a clock of period `h`,
    /// (N·m)²/s.
    pub fn walk_intensity(&self, h: f64) -> f64 {
        (self.nu2 * self.qd_noise / (self.eps * self.eps)).powi(2) * h
    }
}

/// Forward-difference step for the Jacobian's column of a state entry of size `x`.
fn fd_step(x: f64) -> f64 {
    1.5e-8 * x.abs().max(1.0)
}

/// The extended Kalman filter on a controller clock: its state `[q̂; q̇̂; d̂]`, covariance,
/// the controller's model and scratch buffers (allocated once, reused at every sample).
#[derive(Debug, Clone)]
pub struct SampledEkf<const N: usize> {
    /// Its settings.
    pub filter: ExtendedKalmanFilter,
    model: Arc<Model<N>>,
    data: Data<N>,
    x: DVector<f64>,
    p: DMatrix<f64>,
    started: bool,
    before: (DVector<f64>, DMatrix<f64>, bool),
    a: DMatrix<f64>,
    f: DMatrix<f64>,
    fp: DMatrix<f64>,
    s: DMatrix<f64>,
    top: DMatrix<f64>,
    kt: DMatrix<f64>,
    innovation: DVector<f64>,
}

impl<const N: usize> SampledEkf<N> {
    /// The filter for the controller's `model`, started at its first sample.
    pub fn new(filter: ExtendedKalmanFilter, model: &Model<N>) -> Self {
        let (n3, n2) = (3 * N, 2 * N);
        SampledEkf {
            filter,
            model: Arc::new(model.clone()),
            data: Data::new(model),
            x: DVector::zeros(n3),
            p: DMatrix::zeros(n3, n3),
            started: false,
            before: (DVector::zeros(n3), DMatrix::zeros(n3, n3), false),
            a: DMatrix::zeros(n3, n3),
            f: DMatrix::zeros(n3, n3),
            fp: DMatrix::zeros(n3, n3),
            s: DMatrix::zeros(n2, n2),
            top: DMatrix::zeros(n2, n3),
            kt: DMatrix::zeros(n2, n3),
            innovation: DVector::zeros(n2),
        }
    }

    /// The filtered state `(q̂, q̇̂, d̂)`.
    pub fn state(&self) -> (VecN<N>, VecN<N>, VecN<N>) {
        (self.block(0), self.block(1), self.block(2))
    }

    /// The covariance of `[q; q̇; d]` (3N × 3N).
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.p
    }

    fn block(&self, k: usize) -> VecN<N> {
        VecN::<N>::from_fn(|i, _| self.x[k * N + i])
    }

    fn set_block(&mut self, k: usize, v: &VecN<N>) {
        for i in 0..N {
            self.x[k * N + i] = v[i];
        }
    }

    fn save(&mut self) {
        self.before.0.copy_from(&self.x);
        self.before.1.copy_from(&self.p);
        self.before.2 = self.started;
    }

    fn accel(&mut self, q: &VecN<N>, v: &VecN<N>, tau: &VecN<N>) -> Result<VecN<N>, DynamicsError> {
        forward_dynamics(&self.model, &mut self.data, q, v, tau).copied()
    }

    /// The kinematic states from the measurement `now` with covariance `R`, uncorrelated with
    /// the disturbance (at the start, a held sample and an impact).
    fn restart_kinematics(&mut self, now: &SampleTerms<N>) {
        self.set_block(0, &now.q);
        self.set_block(1, &now.qd);
        let (r_q, r_v) = (
            self.filter.q_noise * self.filter.q_noise,
            self.filter.qd_noise * self.filter.qd_noise,
        );
        for i in 0..2 * N {
            for j in 0..3 * N {
                self.p[(i, j)] = 0.0;
                self.p[(j, i)] = 0.0;
            }
            self.p[(i, i)] = if i < N { r_q } else { r_v };
        }
    }

    /// `A = ∂f/∂x` at the filtered state into `self.a`, and the mean one RK4 step on; returns
    /// `M⁻¹` at the filtered q.
    fn linearise_and_step(&mut self, h: f64, bu: &VecN<N>) -> Result<MatN<N>, DynamicsError> {
        let (q, v, d) = self.state();
        let tau = bu + d;
        let k1 = self.accel(&q, &v, &tau)?;
        let m_inv = self
            .data
            .m
            .try_inverse()
            .ok_or(DynamicsError::NotPositiveDefinite)?;
        self.a.fill(0.0);
        for j in 0..N {
            let mut qj = q;
            let dq = fd_step(q[j]);
            qj[j] += dq;
            let col_q = (self.accel(&qj, &v, &tau)? - k1) / dq;
            let mut vj = v;
            let dv = fd_step(v[j]);
            vj[j] += dv;
            let col_v = (self.accel(&q, &vj, &tau)? - k1) / dv;
            self.a[(j, N + j)] = 1.0;
            for i in 0..N {
                self.a[(N + i, j)] = col_q[i];
                self.a[(N + i, N + j)] = col_v[i];
                self.a[(N + i, 2 * N + j)] = m_inv[(i, j)];
            }
        }
        let (q2, v2) = (q + v * (h / 2.0), v + k1 * (h / 2.0));
        let k2 = self.accel(&q2, &v2, &tau)?;
        let (q3, v3) = (q + v2 * (h / 2.0), v + k2 * (h / 2.0));
        let k3 = self.accel(&q3, &v3, &tau)?;
        let (q4, v4) = (q + v3 * h, v + k3 * h);
        let k4 = self.accel(&q4, &v4, &tau)?;
        self.set_block(0, &(q + (v + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0)));
        self.set_block(1, &(v + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)));
        Ok(m_inv)
    }

    /// Predict over `h` with `bu` held: the mean by RK4, `P ← F P Fᵀ + Q`.
    fn predict(&mut self, h: f64, bu: &VecN<N>) -> Result<(), DynamicsError> {
        let m_inv = self.linearise_and_step(h, bu)?;
        // F = I + hA + h²A²/2 (A² into fp as scratch).
        mul_into(&mut self.fp, &self.a, &self.a, false);
        self.f.fill_with_identity();
        let half_h2 = h * h / 2.0;
        self.f.zip_apply(&self.a, |f, a| *f += h * a);
        self.f.zip_apply(&self.fp, |f, a2| *f += half_h2 * a2);
        mul_into(&mut self.fp, &self.f, &self.p, false);
        mul_into(&mut self.p, &self.fp, &self.f, true);
        self.add_process_noise(h, &m_inv);
        symmetrise(&mut self.p);
        Ok(())
    }

    /// `Q` of the frozen chain `q̈ = M⁻¹ d`, `ḋ = w` over `h` (the module's formulas).
    fn add_process_noise(&mut self, h: f64, m_inv: &MatN<N>) {
        let s = self.filter.walk_intensity(h);
        let m2 = m_inv * m_inv;
        let h2 = h * h;
        let blocks: [(usize, usize, MatN<N>); 6] = [
            (0, 0, m2 * (s * h2 * h2 * h / 20.0)),
            (0, 1, m2 * (s * h2 * h2 / 8.0)),
            (0, 2, m_inv * (s * h2 * h / 6.0)),
            (1, 1, m2 * (s * h2 * h / 3.0)),
            (1, 2, m_inv * (s * h2 / 2.0)),
            (2, 2, MatN::<N>::identity() * (s * h)),
        ];
        for (bi, bj, b) in blocks {
            for i in 0..N {
                for j in 0..N {
                    self.p[(bi * N + i, bj * N + j)] += b[(i, j)];
                    if bi != bj {
                        self.p[(bj * N + j, bi * N + i)] += b[(i, j)];
                    }
                }
            }
        }
    }

    /// The measurement update with the measured `q`, `q̇` of `now`.
    fn measure(&mut self, now: &SampleTerms<N>) -> Result<(), DynamicsError> {
        let (n2, n3) = (2 * N, 3 * N);
        for i in 0..N {
            self.innovation[i] = now.q[i] - self.x[i];
            self.innovation[N + i] = now.qd[i] - self.x[N + i];
        }
        self.top.copy_from(&self.p.view((0, 0), (n2, n3)));
        self.s.copy_from(&self.p.view((0, 0), (n2, n2)));
        for i in 0..n2 {
            let sigma = if i < N {
                self.filter.q_noise
            } else {
                self.filter.qd_noise
            };
            self.s[(i, i)] += sigma * sigma;
        }
        let Some(chol) = Cholesky::new(std::mem::replace(&mut self.s, DMatrix::zeros(0, 0))) else {
            self.s = DMatrix::zeros(n2, n2);
            return Err(DynamicsError::CovarianceNotPositiveDefinite);
        };
        self.kt.copy_from(&self.top);
        chol.solve_mut(&mut self.kt);
        self.s = chol.unpack();
        self.x.gemv_tr(1.0, &self.kt, &self.innovation, 1.0);
        self.p.gemm_tr(-1.0, &self.kt, &self.top, 1.0);
        symmetrise(&mut self.p);
        if !(self.x.iter().all(|v| v.is_finite()) && self.p.iter().all(|v| v.is_finite())) {
            return Err(DynamicsError::NotFinite);
        }
        Ok(())
    }
}

/// `out = a b` (`transpose_b`: `a bᵀ`) for square matrices of one size, in place of nalgebra's
/// `gemm`, whose packing buffers are allocated at every call; zeros of `b` are skipped (`A` is
/// mostly zeros).
fn mul_into(out: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>, transpose_b: bool) {
    let n = a.nrows();
    let (out, a, b) = (out.as_mut_slice(), a.as_slice(), b.as_slice());
    out.fill(0.0);
    for j in 0..n {
        for k in 0..n {
            let c = if transpose_b {
                b[j + k * n]
            } else {
                b[k + j * n]
            };
            if c == 0.0 {
                continue;
            }
            let (col, a_k) = (&mut out[j * n..(j + 1) * n], &a[k * n..(k + 1) * n]);
            for (o, x) in col.iter_mut().zip(a_k) {
                *o += x * c;
            }
        }
    }
}

/// `P ← (P + Pᵀ)/2`.
fn symmetrise(p: &mut DMatrix<f64>) {
    let n = p.nrows();
    for i in 0..n {
        for j in i + 1..n {
            let m = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = m;
            p[(j, i)] = m;
        }
    }
}

impl<const N: usize> SampledObserver<N> for SampledEkf<N> {
    fn estimate(&self) -> VecN<N> {
        self.block(2)
    }

    /// At the first sample: the kinematic states from the measurement, `d̂ = 0` with variance
    /// `prior_std²`. Then predict over `h` and update with the measurement.
    fn update(
        &mut self,
        h: f64,
        now: &SampleTerms<N>,
        bu: &VecN<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        self.save();
        if !self.started || h <= 0.0 {
            if !self.started {
                self.p.fill(0.0);
                for i in 2 * N..3 * N {
                    self.x[i] = 0.0;
                    self.p[(i, i)] = self.filter.prior_std * self.filter.prior_std;
                }
                self.started = true;
            }
            self.restart_kinematics(now);
            return Ok(self.block(2));
        }
        let result = self.predict(h, bu).and_then(|()| self.measure(now));
        if result.is_err() {
            self.revert();
        }
        result.map(|()| self.block(2))
    }

    /// The estimate and its variance are held; the kinematic states restart from the
    /// measurement.
    fn hold(&mut self, now: &SampleTerms<N>) {
        self.save();
        self.restart_kinematics(now);
    }

    /// `d̂⁺ = d̂⁻`, its variance grown by `impact_std²`; the kinematic states restart from the
    /// measurement after the impact.
    fn on_impact(
        &mut self,
        _ctx: &mut ImpactContext<N>,
        now: &SampleTerms<N>,
    ) -> Result<VecN<N>, DynamicsError> {
        self.save();
        self.restart_kinematics(now);
        let grow = self.filter.impact_std * self.filter.impact_std;
        for i in 2 * N..3 * N {
            self.p[(i, i)] += grow;
        }
        Ok(self.block(2))
    }

    fn revert(&mut self) {
        self.x.copy_from(&self.before.0);
        self.p.copy_from(&self.before.1);
        self.started = self.before.2;
    }

    fn box_clone(&self) -> Box<dyn SampledObserver<N>> {
        Box::new(self.clone())
    }
}

impl<const N: usize> ObserverFamily<N> for ExtendedKalmanFilter {
    fn name(&self) -> &str {
        "extended Kalman filter"
    }

    /// None: it filters sampled measurements (see the module).
    fn flow(
        &self,
        _model: &Model<N>,
        _disturbances: &[Disturbance<N>],
        _error_weight: f64,
    ) -> Option<Box<dyn FlowObserver<N>>> {
        None
    }

    /// One filter (the discretisation setting does not apply).
    fn sampled(
        &self,
        model: &Model<N>,
        _disturbances: &[Disturbance<N>],
        _discretization: Discretization,
    ) -> Box<dyn SampledObserver<N>> {
        Box::new(SampledEkf::new(*self, model))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{crba, AnyModel};
    use crate::sim::noise::gaussian;

    fn rabbit() -> Model<5> {
        let AnyModel::N5(m) = AnyModel::load("rabbit").unwrap() else {
            panic!("five joints")
        };
        m
    }

    fn filter() -> ExtendedKalmanFilter {
        ExtendedKalmanFilter {
            eps: 0.1,
            q_noise: 1e-4,
            qd_noise: 1e-3,
            prior_std: 10.0,
            impact_std: 2.0,
            nu2: 35.5,
        }
    }

    /// A state near RABBIT's stance: angles, velocities, disturbance.
    fn start() -> (VecN<5>, VecN<5>, VecN<5>) {
        (
            VecN::<5>::new(0.15, -0.3, 0.5, 2.9, 3.5),
            VecN::<5>::new(-0.8, 0.4, 1.2, -0.5, 0.3),
            VecN::<5>::new(0.0, 2.0, -1.5, 1.0, 0.8),
        )
    }

    fn terms(q: VecN<5>, qd: VecN<5>) -> SampleTerms<5> {
        SampleTerms {
            q,
            qd,
            m: MatN::<5>::identity(),
            h: VecN::<5>::zeros(),
            m_inv: MatN::<5>::identity(),
        }
    }

    /// The closed-form `Q` is the integral `∫₀ʰ e^{Aτ} G s Gᵀ e^{Aᵀτ} dτ` of the frozen chain
    /// `A = [0 I 0; 0 0 M⁻¹; 0 0 0]`, `G = [0; 0; I]` (`e^{Aτ} = I + Aτ + A²τ²/2` exactly),
    /// by Simpson's rule.
    #[test]
    fn the_process_noise_is_the_frozen_chains_integral() {
        let m = rabbit();
        let mut ekf = SampledEkf::new(filter(), &m);
        let mut data = Data::new(&m);
        let m_inv = crba(&m, &mut data, &start().0).try_inverse().unwrap();
        let h = 0.01;
        ekf.add_process_noise(h, &m_inv);
        let mut a = DMatrix::<f64>::zeros(15, 15);
        let mut g = DMatrix::<f64>::zeros(15, 5);
        for i in 0..5 {
            a[(i, 5 + i)] = 1.0;
            g[(10 + i, i)] = 1.0;
            for j in 0..5 {
                a[(5 + i, 10 + j)] = m_inv[(i, j)];
            }
        }
        let s = ekf.filter.walk_intensity(h);
        let integrand = |tau: f64| {
            let e = DMatrix::<f64>::identity(15, 15) + &a * tau + &a * &a * (tau * tau / 2.0);
            let eg = &e * &g;
            &eg * eg.transpose() * s
        };
        let n = 200;
        let mut q = DMatrix::<f64>::zeros(15, 15);
        for k in 0..=n {
            let w = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            q += integrand(h * k as f64 / n as f64) * (w * h / (3.0 * n as f64));
        }
        let scale = q.amax();
        assert!(
            (&ekf.p - &q).amax() < 1e-10 * scale,
            "{:e} of {scale:e}",
            (&ekf.p - &q).amax()
        );
    }

    /// The update `P − K H P` (symmetrised) equals the Joseph form
    /// `(I − KH) P (I − KH)ᵀ + K R Kᵀ` with `K = P Hᵀ (H P Hᵀ + R)⁻¹` formed by a dense inverse,
    /// and the mean moves by `K (z − H x)`.
    #[test]
    fn the_measurement_update_is_the_joseph_forms() {
        let m = rabbit();
        let mut ekf = SampledEkf::new(filter(), &m);
        let l = DMatrix::<f64>::from_fn(15, 15, |i, j| {
            if i >= j {
                0.01 * (1.0 + ((3 * i + 7 * j) % 11) as f64)
            } else {
                0.0
            }
        });
        ekf.p = &l * l.transpose();
        ekf.x = DVector::from_fn(15, |i, _| 0.1 * i as f64);
        let (p0, x0) = (ekf.p.clone(), ekf.x.clone());
        let (q, qd, _) = start();
        ekf.measure(&terms(q, qd)).unwrap();
        let mut hm = DMatrix::<f64>::zeros(10, 15);
        let mut r = DMatrix::<f64>::zeros(10, 10);
        let mut z = DVector::<f64>::zeros(10);
        for i in 0..10 {
            hm[(i, i)] = 1.0;
            r[(i, i)] = if i < 5 { 1e-8 } else { 1e-6 };
            z[i] = if i < 5 { q[i] } else { qd[i - 5] };
        }
        let s = &hm * &p0 * hm.transpose() + &r;
        let k = &p0 * hm.transpose() * s.try_inverse().unwrap();
        let ikh = DMatrix::<f64>::identity(15, 15) - &k * &hm;
        let joseph = &ikh * &p0 * ikh.transpose() + &k * &r * k.transpose();
        let x = &x0 + &k * (z - &hm * &x0);
        assert!((&ekf.p - &joseph).amax() < 1e-9 * p0.amax());
        assert!((&ekf.x - &x).amax() < 1e-9);
    }

    /// `F = I + hA + h²A²/2` is the Jacobian of the RK4 step of the mean (central differences
    /// of the step map) up to terms of second order in h (A's change along the step, `h³A³`):
    /// their share of `F − I` is 1e-3 at h = 1 ms and halves with h.
    #[test]
    fn the_transition_matrix_is_the_jacobian_of_the_step() {
        let m = rabbit();
        let (q, qd, d) = start();
        let bu = VecN::<5>::new(0.0, 5.0, -3.0, 10.0, 4.0);
        let share = |h: f64| {
            let step = |x: &DVector<f64>| {
                let mut e = SampledEkf::new(filter(), &m);
                e.x.copy_from(x);
                e.linearise_and_step(h, &bu).unwrap();
                e.x.clone()
            };
            let mut ekf = SampledEkf::new(filter(), &m);
            ekf.set_block(0, &q);
            ekf.set_block(1, &qd);
            ekf.set_block(2, &d);
            let x0 = ekf.x.clone();
            ekf.predict(h, &bu).unwrap();
            let mut fd = DMatrix::<f64>::zeros(15, 15);
            for j in 0..15 {
                let mut xp = x0.clone();
                let mut xm = x0.clone();
                xp[j] += 1e-6;
                xm[j] -= 1e-6;
                fd.set_column(j, &((step(&xp) - step(&xm)) / 2e-6));
            }
            let off = (&ekf.f - &fd).amax();
            // The M⁻¹ block (d's effect on q̇ over h) is in it.
            assert!(fd.view((5, 10), (5, 5)).amax() > 10.0 * off, "h = {h}");
            off / (&fd - DMatrix::<f64>::identity(15, 15)).amax()
        };
        let (s1, s2) = (share(1e-3), share(5e-4));
        assert!(s1 < 2e-3, "{s1:e} at 1 ms");
        assert!(
            (0.4..0.6).contains(&(s2 / s1)),
            "{s2:e} at 0.5 ms against {s1:e}"
        );
    }

    /// Filter consistency on the pinned robot whose disturbance is the filter's random walk,
    /// measured with the filter's noise (truth by RK4 at h/20): the normalised innovations
    /// squared average 2N (χ² with 10 degrees of freedom) over 300 samples, and the normalised
    /// estimation errors squared of `[q, q̇, d]` average 3N over 24 independent runs.
    #[test]
    fn the_filter_is_consistent_on_the_robot_with_its_noise_model() {
        let m = rabbit();
        let mut data = Data::new(&m);
        let f = filter();
        let h = 1e-3;
        let walk = (f.walk_intensity(h) * h).sqrt();
        let (mut nis, mut nis_n, mut nees) = (0.0, 0, Vec::new());
        for run in 0..24u64 {
            let (mut q, mut qd, mut d) = start();
            d *= 1.0 + 0.1 * gaussian(run, 99, 0);
            let bu = VecN::<5>::new(0.0, 30.0, -20.0, 40.0, 10.0);
            let noisy = |q: &VecN<5>, qd: &VecN<5>, k: i64| {
                let nq = VecN::<5>::from_fn(|i, _| f.q_noise * gaussian(run, i as u64, k));
                let nv = VecN::<5>::from_fn(|i, _| f.qd_noise * gaussian(run, 10 + i as u64, k));
                terms(q + nq, qd + nv)
            };
            let mut ekf = SampledEkf::new(f, &m);
            ekf.update(0.0, &noisy(&q, &qd, 0), &bu).unwrap();
            ekf.x.rows_mut(10, 5).copy_from(&d);
            for k in 1..=300i64 {
                let sub = h / 20.0;
                for _ in 0..20 {
                    let mut acc = |q: &VecN<5>, v: &VecN<5>| {
                        *forward_dynamics(&m, &mut data, q, v, &(bu + d)).unwrap()
                    };
                    let k1 = acc(&q, &qd);
                    let k2 = acc(&(q + qd * (sub / 2.0)), &(qd + k1 * (sub / 2.0)));
                    let v2 = qd + k1 * (sub / 2.0);
                    let v3 = qd + k2 * (sub / 2.0);
                    let k3 = acc(&(q + v2 * (sub / 2.0)), &v3);
                    let v4 = qd + k3 * sub;
                    let k4 = acc(&(q + v3 * sub), &v4);
                    q += (qd + v2 * 2.0 + v3 * 2.0 + v4) * (sub / 6.0);
                    qd += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (sub / 6.0);
                }
                d += VecN::<5>::from_fn(|i, _| walk * gaussian(run, 20 + i as u64, k));
                let z = noisy(&q, &qd, k);
                ekf.predict(h, &bu).unwrap();
                if run == 0 && k > 20 {
                    let mut y = DVector::<f64>::zeros(10);
                    let mut s = ekf.p.view((0, 0), (10, 10)).into_owned();
                    for i in 0..5 {
                        y[i] = z.q[i] - ekf.x[i];
                        y[5 + i] = z.qd[i] - ekf.x[5 + i];
                        s[(i, i)] += f.q_noise * f.q_noise;
                        s[(5 + i, 5 + i)] += f.qd_noise * f.qd_noise;
                    }
                    nis += (y.transpose() * s.try_inverse().unwrap() * &y)[0];
                    nis_n += 1;
                }
                ekf.measure(&z).unwrap();
            }
            let mut e = DVector::<f64>::zeros(15);
            for i in 0..5 {
                e[i] = q[i] - ekf.x[i];
                e[5 + i] = qd[i] - ekf.x[5 + i];
                e[10 + i] = d[i] - ekf.x[10 + i];
            }
            nees.push((e.transpose() * ekf.p.clone().try_inverse().unwrap() * &e)[0]);
        }
        let nis = nis / nis_n as f64;
        let nees = nees.iter().sum::<f64>() / nees.len() as f64;
        assert!((8.5..11.5).contains(&nis), "mean NIS {nis} (χ²₁₀: 10)");
        assert!((11.0..19.5).contains(&nees), "mean NEES {nees} (χ²₁₅: 15)");
    }

    /// A held sample and an impact restart the kinematic states from the measurement with `R`,
    /// keep `d̂` and drop its correlation; the impact adds `impact_std²`; revert undoes either.
    #[test]
    fn an_impact_keeps_the_estimate_and_grows_its_variance() {
        let m = rabbit();
        let mut ekf = SampledEkf::new(filter(), &m);
        let (q, qd, _) = start();
        let bu = VecN::<5>::new(0.0, 5.0, -3.0, 10.0, 4.0);
        ekf.update(0.0, &terms(q, qd), &bu).unwrap();
        for k in 1..50 {
            let t = k as f64 * 1e-3;
            ekf.update(1e-3, &terms(q + qd * t, qd), &bu).unwrap();
        }
        let (dhat, p) = (ekf.estimate(), ekf.p.clone());
        let mut data = Data::new(&m);
        let mut ctx = ImpactContext {
            t: 0.05,
            model: &m,
            data: &mut data,
            q_minus: q,
            qd_minus: qd,
            q_plus: q,
            qd_plus: qd,
            dhat_minus: dhat,
        };
        let after = terms(q * 0.9, qd * 0.5);
        assert_eq!(ekf.on_impact(&mut ctx, &after).unwrap(), dhat);
        assert_eq!(ekf.state().0, after.q);
        assert_eq!(ekf.state().1, after.qd);
        for i in 0..15 {
            for j in 0..15 {
                let want = match (i / 5, j / 5) {
                    (2, 2) if i == j => p[(i, j)] + 4.0,
                    (2, 2) => p[(i, j)],
                    (0, 0) if i == j => 1e-8,
                    (1, 1) if i == j => 1e-6,
                    _ => 0.0,
                };
                assert!((ekf.p[(i, j)] - want).abs() < 1e-12, "({i}, {j})");
            }
        }
        ekf.revert();
        assert_eq!((ekf.estimate(), &ekf.p), (dhat, &p));
        ekf.hold(&after);
        assert_eq!(ekf.estimate(), dhat);
        assert!((ekf.p[(12, 12)] - p[(12, 12)]).abs() < 1e-15);
    }
}
