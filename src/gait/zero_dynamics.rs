//! The hybrid zero dynamics of a gait (eqs. 10–13) and the walking orbit they predict.
//!
//! On Z, `ξ1 = θ`, `ξ2 = γ0(q) q̇ = λ(θ) θ̇` with `λ = γ0 σ`, `γ0 = B⊥ M` (row 0 of M, the
//! stance-foot pivot), and `ξ̇2 = −∂V/∂q_pivot + d_pivot` exactly (the kinetic energy does not
//! depend on the pivot angle). With `ζ = ½ ξ2²`, `dζ/dθ = λ κ2`, so
//! `ζ(θ) = ζ⁺ − V_zero(θ)`, `V_zero(θ) = −∫_{θ⁺}^{θ} λ κ2`, and the restricted Poincaré map is
//! `ζ⁻ ↦ δ²_zero ζ⁻ − V_zero(θ⁻)`.

use super::invariance::invariant_impact;
use super::{Gait, GaitError, InvariantImpact};
use crate::model::*;
use nalgebra::Vector2;

/// Panels of the θ grid (Simpson: 2·PANELS + 1 points).
pub const PANELS: usize = 200;

/// Zero-dynamics analysis of a gait, optionally under a constant horizontal hip force.
#[derive(Debug, Clone)]
pub struct ZeroDynamics<const N: usize> {
    /// Constant horizontal force at the hip used in the analysis (N; negative pushes backward).
    pub push: f64,
    /// θ grid from θ⁺ to θ⁻.
    pub theta: Vec<f64>,
    /// `V_zero(θ)` on the grid.
    pub v_zero: Vec<f64>,
    /// `λ(θ) = γ0 σ` on the grid (ξ2 = λ θ̇).
    pub lambda: Vec<f64>,
    /// `δ_zero = ξ2⁺ / ξ2⁻`.
    pub delta_zero: f64,
    /// δ²_zero.
    pub delta2: f64,
    /// `V_zero(θ⁻)` and `max V_zero` over the step.
    pub v_minus: f64,
    /// max V_zero over the step, J.
    pub v_max: f64,
    /// Fixed point `ζ*` of the restricted Poincaré map (pre-impact `½ ξ2²`), if `δ² ≠ 1`.
    pub zeta_star: f64,
    /// A periodic orbit exists: `0 < δ² < 1`, `ζ* > 0`, `δ² ζ* > max V_zero` and the zero
    /// dynamics are regular over the step (`singular_at` is `None`).
    pub exists: bool,
    /// The first θ of the grid where `λ(θ)` changes sign (rad), if it does: there the zero
    /// dynamics are singular (`θ̇ = ξ2/λ` is unbounded; the decoupling matrix loses rank on
    /// the constraint surface, so the outputs cannot be held with finite torque).
    pub singular_at: Option<f64>,
    /// It is exponentially stable: `0 < δ² < 1` (the restricted Poincaré map's derivative).
    pub stable: bool,
    /// Step time, step length (swing foot ahead of stance foot at impact), speed.
    pub step_time: f64,
    /// Step length, m.
    pub step_length: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// θ̇ just before and just after impact on the orbit.
    pub theta_dot_minus: f64,
    /// θ̇ just after impact, rad/s.
    pub theta_dot_plus: f64,
    /// The impact on the constraint surface.
    pub impact: InvariantImpact<N>,
}

/// One point of the periodic orbit.
#[derive(Debug, Clone, Copy)]
pub struct OrbitSample<const N: usize> {
    /// θ, rad.
    pub theta: f64,
    /// Time since the step began, s.
    pub t: f64,
    /// θ̇, rad/s.
    pub theta_dot: f64,
    /// Configuration, rad.
    pub q: VecN<N>,
    /// Velocities, rad/s.
    pub qd: VecN<N>,
    /// Accelerations, rad/s².
    pub qdd: VecN<N>,
    /// Motor torques (length N−1 used; index 0 is the unactuated pivot, always 0).
    pub u: VecN<N>,
    /// Stance ground reaction `[F_t, F_n]`.
    pub grf: Vector2<f64>,
    /// Swing-foot `[x, height]`.
    pub swing_foot: Vector2<f64>,
}

fn push_force_row0<const N: usize>(model: &Model<N>, data: &Data<N>, fx: f64) -> f64 {
    if fx == 0.0 {
        return 0.0;
    }
    frame_jacobian(model, data, model.hip)[(0, 0)] * fx
}

/// Analyse the zero dynamics of `gait` under a constant horizontal hip force `push` (N).
pub fn analyze<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    push: f64,
) -> Result<ZeroDynamics<N>, GaitError> {
    analyze_on_grid(model, gait, push, PANELS)
}

/// [`analyze`] with `panels` Simpson panels over the step (the design loop uses a coarse grid).
pub fn analyze_on_grid<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    push: f64,
    panels: usize,
) -> Result<ZeroDynamics<N>, GaitError> {
    let impact = invariant_impact(model, gait)?;
    let mut data = Data::new(model);
    let n_pts = 2 * panels.max(2) + 1;
    let (tp, tm) = (gait.theta_plus, gait.theta_minus);
    let theta: Vec<f64> = (0..n_pts)
        .map(|i| tp + (tm - tp) * i as f64 / (n_pts - 1) as f64)
        .collect();
    let mut lambda = vec![0.0; n_pts];
    let mut f = vec![0.0; n_pts]; // λ κ2
    for (i, &th) in theta.iter().enumerate() {
        let (q, sigma, _) = gait.surface(th);
        check_workspace(model, &mut data, &q, th)?;
        let m = *crba(model, &mut data, &q);
        let g = *gravity(model, &mut data, &q);
        let l = m.row(0).dot(&sigma.transpose());
        lambda[i] = l;
        f[i] = l * (-g[0] + push_force_row0(model, &data, push));
        if !l.is_finite() || !f[i].is_finite() {
            return Err(GaitError::Workspace {
                theta: th,
                reason: "non-finite dynamics on the constraint surface".into(),
            });
        }
    }
    let v_zero = cumulative(&theta, &f)
        .iter()
        .map(|x| -x)
        .collect::<Vec<_>>();
    // δ_zero: ratio of the stance-foot angular momenta after and before impact on Z.
    let mut d = Data::new(model);
    let m_plus = *crba(model, &mut d, &impact.q_plus);
    let m_minus = *crba(model, &mut d, &impact.q_minus);
    let delta_zero = m_plus.row(0).dot(&impact.qd_plus.transpose())
        / m_minus.row(0).dot(&impact.sigma_minus.transpose());
    let delta2 = delta_zero * delta_zero;
    let v_minus = *v_zero.last().unwrap();
    let v_max = v_zero.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let zeta_star = if (1.0 - delta2).abs() > 1e-15 {
        -v_minus / (1.0 - delta2)
    } else {
        f64::INFINITY
    };
    let stable = delta2 > 0.0 && delta2 < 1.0;
    let singular_at = (1..n_pts)
        .find(|&i| lambda[i] * lambda[0] <= 0.0)
        .map(|i| theta[i]);
    let exists = stable && zeta_star > 0.0 && delta2 * zeta_star > v_max && singular_at.is_none();
    let step_length = {
        forward_kinematics(model, &mut d, &impact.q_minus);
        frame_position(model, &d, model.swing_foot)[0]
    };
    let (mut step_time, mut speed, mut thd_m, mut thd_p) = (f64::NAN, f64::NAN, f64::NAN, f64::NAN);
    if exists {
        let zeta_plus = delta2 * zeta_star;
        let inv: Vec<f64> = (0..n_pts)
            .map(|i| lambda[i].abs() / (2.0 * (zeta_plus - v_zero[i])).sqrt())
            .collect();
        step_time = *cumulative(&theta, &inv).last().unwrap();
        speed = step_length / step_time;
        thd_m = (2.0 * zeta_star).sqrt() / lambda[n_pts - 1].abs();
        thd_p = gait.theta(&impact.qd_plus) * thd_m;
    }
    Ok(ZeroDynamics {
        push,
        theta,
        v_zero,
        lambda,
        delta_zero,
        delta2,
        v_minus,
        v_max,
        zeta_star,
        exists,
        singular_at,
        stable,
        step_time,
        step_length,
        speed,
        theta_dot_minus: thd_m,
        theta_dot_plus: thd_p,
        impact,
    })
}

/// Every frame but the feet above the ground, the hip above the stance foot.
fn check_workspace<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    theta: f64,
) -> Result<(), GaitError> {
    forward_kinematics(model, data, q);
    if let Some((i, depth)) = frame_below_ground(model, data, 0.0) {
        return Err(GaitError::Workspace {
            theta,
            reason: format!(
                "'{}' is {:.3} m below the ground",
                model.frames[i].name, depth
            ),
        });
    }
    if q.iter().any(|x| !x.is_finite()) {
        return Err(GaitError::Workspace {
            theta,
            reason: "non-finite configuration".into(),
        });
    }
    Ok(())
}

/// Cumulative integral of `f` over the uniform grid `x` (odd length): Simpson on each panel,
/// the half-panel formula at midpoints.
fn cumulative(x: &[f64], f: &[f64]) -> Vec<f64> {
    let n = x.len();
    let mut out = vec![0.0; n];
    let mut i = 0;
    while i + 2 < n {
        let h = x[i + 2] - x[i];
        out[i + 1] = out[i] + h / 24.0 * (5.0 * f[i] + 8.0 * f[i + 1] - f[i + 2]);
        out[i + 2] = out[i] + h / 6.0 * (f[i] + 4.0 * f[i + 1] + f[i + 2]);
        i += 2;
    }
    out
}

impl<const N: usize> ZeroDynamics<N> {
    /// The post-impact state on the periodic orbit `(q⁺, q̇⁺)`: where walking starts.
    pub fn orbit_start(&self) -> (VecN<N>, VecN<N>) {
        (
            self.impact.q_plus,
            self.impact.qd_plus * self.theta_dot_minus,
        )
    }

    /// The orbit sampled at every grid point: time, θ̇, state, torques, ground force, clearance.
    /// Empty if no orbit exists.
    pub fn orbit(&self, model: &Model<N>, gait: &Gait<N>) -> Vec<OrbitSample<N>> {
        if !self.exists {
            return Vec::new();
        }
        let mut data = Data::new(model);
        let zeta_plus = self.delta2 * self.zeta_star;
        let n = self.theta.len();
        let thd: Vec<f64> = (0..n)
            .map(|i| (2.0 * (zeta_plus - self.v_zero[i])).sqrt() / self.lambda[i].abs())
            .collect();
        let inv: Vec<f64> = thd.iter().map(|v| 1.0 / v).collect();
        let times = cumulative(&self.theta, &inv);
        (0..n)
            .map(|i| {
                let th = self.theta[i];
                let (q, sigma, sigma_p) = gait.surface(th);
                let qd = sigma * thd[i];
                let m = *crba(model, &mut data, &q);
                let h = *nonlinear_effects(model, &mut data, &q, &qd);
                forward_kinematics(model, &mut data, &q);
                let jh = frame_jacobian(model, &data, model.hip);
                let d = VecN::<N>::from_fn(|k, _| jh[(0, k)] * self.push);
                let m0 = m.row(0);
                let thdd = (d[0] - h[0] - m0.dot(&sigma_p.transpose()) * thd[i] * thd[i])
                    / m0.dot(&sigma.transpose());
                let qdd = sigma * thdd + sigma_p * (thd[i] * thd[i]);
                let tau = m * qdd + h - d;
                let mut u = tau;
                u[0] = 0.0;
                let grf =
                    stance_force(model, &mut data, &q, &qd, &qdd) - Vector2::new(self.push, 0.0);
                forward_kinematics(model, &mut data, &q);
                OrbitSample {
                    theta: th,
                    t: times[i],
                    theta_dot: thd[i],
                    q,
                    qd,
                    qdd,
                    u,
                    grf,
                    swing_foot: frame_position(model, &data, model.swing_foot),
                }
            })
            .collect()
    }
}
