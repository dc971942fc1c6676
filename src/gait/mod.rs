//! Gaits: Bézier virtual constraints `y = H0 q − h_d(θ)` (eq. 8), their hybrid invariance
//! (OH2), and the hybrid zero dynamics they induce (eqs. 10–13).
//!
//! Internally the N−1 outputs are stacked with the phase into an N-vector: with
//! `T = [H0; c0]` and Bézier coefficients `a_k = [α_k; θ⁺ + k Δθ / M]`, the configuration on
//! the constraint surface is `q(s) = T⁻¹ b(s)` and the augmented output `T q − b(s)` has a last
//! component that vanishes identically.

pub mod bezier;
pub mod builtin;
pub mod design;
mod file;
mod invariance;
pub mod metrics;
pub mod start;
pub mod sustained;
pub mod zero_dynamics;

pub use file::GaitFile;
pub use invariance::{impose_invariance, invariance_defect, InvariantImpact};
pub use zero_dynamics::{analyze, analyze_on_grid, OrbitSample, ZeroDynamics};

use crate::model::{MatN, VecN};
use thiserror::Error;

/// Problems with a gait: each says which file, key or condition.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GaitError {
    #[error("{path}: {reason}")]
    /// A gait file that cannot be read or is invalid.
    File {
        /// The file.
        path: String,
        /// What is wrong, in words.
        reason: String,
    },
    #[error("gait is for model '{gait}', not '{model}'")]
    /// The gait names another model.
    WrongModel {
        /// The model the gait names.
        gait: String,
        /// The model given.
        model: String,
    },
    #[error("gait '{path}' is not hybrid invariant: defect {defect:.3e} > {tol:.0e} (α₀, α₁ or θ⁺ do not follow from the impact map; `hzd-ndob gait analyze` reports it, and designed gaits impose it)")]
    /// The gait is not hybrid invariant.
    NotInvariant {
        /// The file.
        path: String,
        /// The invariance defect.
        defect: f64,
        /// The tolerance.
        tol: f64,
    },
    #[error("[H0; c0] is singular: θ = c0 q and H0 q are not independent coordinates")]
    /// `[H0; c0]` is singular.
    SingularCoordinates,
    #[error("θ⁺ = θ⁻ = {0}: the gait has no phase range")]
    /// θ⁺ = θ⁻.
    EmptyPhase(f64),
    #[error("after impact θ̇⁺ = c0 q̇⁺ = {0:.4} ≤ 0: the phase would run backwards")]
    /// θ̇⁺ ≤ 0 after impact.
    PhaseReverses(f64),
    #[error("the decoupling matrix A(q) = ∂h/∂q M⁻¹ B is singular at θ = {} (OH1 fails)", crate::limits::fmt4(*theta))]
    /// The decoupling matrix is singular.
    Decoupling {
        /// The phase variable there, rad.
        theta: f64,
    },
    #[error("the configuration at θ = {theta:.4} leaves the workspace: {reason}")]
    /// The gait leaves the workspace.
    Workspace {
        /// The phase variable there, rad.
        theta: f64,
        /// What is wrong, in words.
        reason: String,
    },
    #[error("numerical failure: {0}")]
    /// A numerical failure, in words.
    Numerical(String),
    #[error("no starting gait for this {joints}-joint model: a starting gait needs the swing foot on a chain of links from the stance contact, through the hip frame (away from the contact): give one with --start <gait.toml>")]
    /// No starting gait for this joint layout.
    NoStartingGait {
        /// The model's joints.
        joints: usize,
    },
    /// A design setting out of its range ([`crate::limits`]).
    #[error("{setting}: {message}")]
    Setting {
        /// The setting's name (as `DesignSettings` spells it).
        setting: &'static str,
        /// What is wrong, in words.
        message: String,
    },
}

/// A gait for a model with N joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Gait<const N: usize> {
    /// Model this gait was designed for.
    pub model: String,
    /// `T = [H0; c0]`.
    pub t: MatN<N>,
    /// `T⁻¹`.
    pub t_inv: MatN<N>,
    /// θ at the start of a step, rad.
    pub theta_plus: f64,
    /// θ at its end, rad.
    pub theta_minus: f64,
    /// Augmented Bézier coefficients `[α_k; θ⁺ + k Δθ/M]`, k = 0..=M.
    pub coeffs: Vec<VecN<N>>,
    /// The design settings it came from (free-form, kept for the record).
    pub design: Option<toml::Table>,
}

/// Virtual-constraint quantities at one state.
#[derive(Debug, Clone, Copy)]
pub struct Outputs<const N: usize> {
    /// θ = c0 q, rad.
    pub theta: f64,
    /// θ̇, rad/s.
    pub theta_dot: f64,
    /// Normalised phase `s`.
    pub s: f64,
    /// Augmented `y` (last component 0).
    pub y: VecN<N>,
    /// Augmented ẏ (last component 0).
    pub y_dot: VecN<N>,
    /// `∂y/∂q` (last row 0).
    pub dy_dq: MatN<N>,
    /// `(d/dt ∂y/∂q) q̇ = −h_d''(θ) θ̇²`.
    pub drift: VecN<N>,
}

impl<const N: usize> Outputs<N> {
    /// All zeros: a buffer for [`Gait::outputs_into`].
    pub fn zeroed() -> Self {
        Outputs {
            theta: 0.0,
            theta_dot: 0.0,
            s: 0.0,
            y: VecN::<N>::zeros(),
            y_dot: VecN::<N>::zeros(),
            dy_dq: MatN::<N>::zeros(),
            drift: VecN::<N>::zeros(),
        }
    }
}

impl<const N: usize> Gait<N> {
    /// Build from `H0` ((N−1)×N rows), `c0`, Bézier coefficients `alpha` ((N−1) rows of M+1) and θ±.
    pub fn new(
        model: &str,
        h0: &[Vec<f64>],
        c0: &[f64],
        alpha: &[Vec<f64>],
        theta_plus: f64,
        theta_minus: f64,
    ) -> Result<Self, GaitError> {
        let bad = |reason: String| GaitError::File {
            path: "<gait>".into(),
            reason,
        };
        if h0.len() != N - 1 || h0.iter().any(|r| r.len() != N) {
            return Err(bad(format!("H0 must be {}×{N}", N - 1)));
        }
        if c0.len() != N {
            return Err(bad(format!("c0 must have {N} entries")));
        }
        if alpha.len() != N - 1 {
            return Err(bad(format!(
                "alpha must have {} rows (one per output)",
                N - 1
            )));
        }
        let m1 = alpha[0].len();
        if m1 < 4 || alpha.iter().any(|r| r.len() != m1) {
            return Err(bad(
                "every alpha row must have the same number (≥ 4) of coefficients, degree + 1"
                    .into(),
            ));
        }
        if m1 - 1 > bezier::MAX_DEGREE {
            return Err(bad(format!(
                "Bézier degree {} is above the largest supported, {}",
                m1 - 1,
                bezier::MAX_DEGREE
            )));
        }
        let t = MatN::<N>::from_fn(|i, j| if i < N - 1 { h0[i][j] } else { c0[j] });
        let t_inv = t.try_inverse().ok_or(GaitError::SingularCoordinates)?;
        if (theta_minus - theta_plus).abs() < 1e-9 {
            return Err(GaitError::EmptyPhase(theta_plus));
        }
        let mut g = Gait {
            model: model.to_string(),
            t,
            t_inv,
            theta_plus,
            theta_minus,
            coeffs: (0..m1)
                .map(|k| VecN::<N>::from_fn(|i, _| if i < N - 1 { alpha[i][k] } else { 0.0 }))
                .collect(),
            design: None,
        };
        g.set_phase_coefficients();
        Ok(g)
    }

    /// Refresh the phase component of the coefficients after θ± changed.
    pub fn set_phase_coefficients(&mut self) {
        let m = self.degree() as f64;
        let (tp, dt) = (self.theta_plus, self.theta_minus - self.theta_plus);
        for (k, a) in self.coeffs.iter_mut().enumerate() {
            a[N - 1] = tp + k as f64 / m * dt;
        }
    }

    /// Bézier degree M.
    pub fn degree(&self) -> usize {
        self.coeffs.len() - 1
    }

    /// `H0` as rows.
    pub fn h0(&self) -> Vec<Vec<f64>> {
        (0..N - 1)
            .map(|i| (0..N).map(|j| self.t[(i, j)]).collect())
            .collect()
    }

    /// `c0`.
    pub fn c0(&self) -> Vec<f64> {
        (0..N).map(|j| self.t[(N - 1, j)]).collect()
    }

    /// `α` as rows (one per output).
    pub fn alpha(&self) -> Vec<Vec<f64>> {
        (0..N - 1)
            .map(|i| self.coeffs.iter().map(|a| a[i]).collect())
            .collect()
    }

    /// Phase `θ = c0 q`.
    #[inline]
    pub fn theta(&self, q: &VecN<N>) -> f64 {
        self.t.row(N - 1).dot(&q.transpose())
    }

    /// `Δθ = θ⁻ − θ⁺`.
    #[inline]
    pub fn delta_theta(&self) -> f64 {
        self.theta_minus - self.theta_plus
    }

    /// Normalised phase `s = (θ − θ⁺)/(θ⁻ − θ⁺)`.
    #[inline]
    pub fn phase(&self, theta: f64) -> f64 {
        (theta - self.theta_plus) / self.delta_theta()
    }

    /// θ at normalised phase s (the inverse of [`Gait::phase`]).
    pub fn theta_at_phase(&self, s: f64) -> f64 {
        self.theta_plus + s * self.delta_theta()
    }

    /// `[h_d; θ]` and its first two θ-derivatives at phase θ.
    pub fn desired(&self, theta: f64) -> (VecN<N>, VecN<N>, VecN<N>) {
        let dt = self.delta_theta();
        let (b, d1, d2) = bezier::eval(&self.coeffs, self.phase(theta));
        (b, d1 / dt, d2 / (dt * dt))
    }

    /// Configuration on the constraint surface at phase θ (eq. 12).
    pub fn q_of_theta(&self, theta: f64) -> VecN<N> {
        self.t_inv * self.desired(theta).0
    }

    /// `q(θ)`, `σ = dq/dθ`, `σ' = d²q/dθ²` on the constraint surface.
    pub fn surface(&self, theta: f64) -> (VecN<N>, VecN<N>, VecN<N>) {
        let (b, d1, d2) = self.desired(theta);
        (self.t_inv * b, self.t_inv * d1, self.t_inv * d2)
    }

    /// Outputs and their derivatives at a state (exact, no finite differences).
    pub fn outputs(&self, q: &VecN<N>, qd: &VecN<N>) -> Outputs<N> {
        let mut o = Outputs::zeroed();
        self.outputs_into(q, qd, &mut o);
        o
    }

    /// [`Gait::outputs`] into a reused `o`.
    #[inline(always)]
    pub fn outputs_into(&self, q: &VecN<N>, qd: &VecN<N>, o: &mut Outputs<N>) {
        let theta = self.theta(q);
        let theta_dot = self.theta(qd);
        let (b, d1, d2) = self.desired(theta);
        o.theta = theta;
        o.theta_dot = theta_dot;
        o.s = self.phase(theta);
        o.y = self.t * q - b;
        o.y[N - 1] = 0.0;
        let c0 = self.t.row(N - 1);
        let dy_dq = &mut o.dy_dq;
        for j in 0..N {
            for i in 0..N - 1 {
                dy_dq[(i, j)] = self.t[(i, j)] - d1[i] * c0[j];
            }
            dy_dq[(N - 1, j)] = 0.0;
        }
        o.drift = -d2 * (theta_dot * theta_dot);
        o.drift[N - 1] = 0.0;
        o.y_dot = o.dy_dq * qd;
    }
}
