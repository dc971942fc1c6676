//! The input–output linearising HZD controller `u_n = A⁻¹(−Kp y − Kd ẏ − L_f²h)` and the
//! quantities the disturbance observer needs from it (the decoupling matrix, eq. 9, and the
//! projection `Π_d = A⁻¹ ∂h/∂q M⁻¹`, eq. 22).

use crate::gait::{Gait, Outputs};
use crate::linalg::Lu;
use crate::model::{mass_and_nonlinear_effects, spd_inverse, Data, MatN, Model, VecN};
use thiserror::Error;

/// Controller failures.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ControlError {
    #[error("the mass matrix is not positive definite (NaN in the state?)")]
    MassMatrix,
    #[error("the decoupling matrix A(q) is singular at θ = {theta:.4} (OH1 fails)")]
    Decoupling { theta: f64 },
    #[error("invalid controller setting: {0}")]
    Setting(String),
}

/// Gains of the output PD law. `Kp = 1/ε_c²`, `Kd = 2/ε_c` from one time constant ε_c
/// (critically damped output error dynamics with both poles at −1/ε_c).
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    pub eps_c: f64,
    pub kp: f64,
    pub kd: f64,
    /// Clamp each torque to ± its limit.
    pub saturate: bool,
}

impl Controller {
    /// Gains from the time constant ε_c (s).
    pub fn from_time_constant(eps_c: f64) -> Result<Self, ControlError> {
        if !(eps_c.is_finite() && eps_c > 0.0) {
            return Err(ControlError::Setting(format!(
                "controller time constant ε_c = {eps_c} must be positive"
            )));
        }
        Ok(Controller {
            eps_c,
            kp: 1.0 / (eps_c * eps_c),
            kd: 2.0 / eps_c,
            saturate: false,
        })
    }
}

/// Everything one controller evaluation computes at a state.
#[derive(Debug, Clone, Copy)]
pub struct ControlTerms<const N: usize> {
    pub outputs: Outputs<N>,
    /// `M(q)`, `h(q, q̇)` and `M⁻¹`.
    pub m: MatN<N>,
    pub h: VecN<N>,
    pub m_inv: MatN<N>,
    /// Decoupling matrix `A` in the top-left (N−1)×(N−1) block, 1 in the last diagonal entry.
    pub a: MatN<N>,
    /// `L_f² h` (first N−1 entries).
    pub lf2h: VecN<N>,
    /// Nominal torques `u_n` (first N−1 entries; the last is 0).
    pub u: VecN<N>,
    /// `∂h/∂q M⁻¹` and the factorised decoupling matrix.
    pub jw: MatN<N>,
    pub lu: Lu<N>,
}

impl<const N: usize> ControlTerms<N> {
    /// Generalised force `B u` of torques `u` (first N−1 entries).
    pub fn actuate(u: &VecN<N>) -> VecN<N> {
        VecN::<N>::from_fn(|i, _| if i == 0 { 0.0 } else { u[i - 1] })
    }

    /// `Π_d = A⁻¹ ∂h/∂q M⁻¹` (eq. 22), rows 0..N−2 (last row 0).
    pub fn projection(&self) -> MatN<N> {
        let mut p = self.lu.solve_mat(&self.jw);
        for j in 0..N {
            p[(N - 1, j)] = 0.0;
        }
        p
    }

    /// `Π_d w` without forming Π_d (one solve).
    pub fn project(&self, w: &VecN<N>) -> VecN<N> {
        let mut v = self.jw * w;
        v[N - 1] = 0.0;
        let mut p = self.lu.solve(&v);
        p[N - 1] = 0.0;
        p
    }
}

/// Evaluate the nominal controller at `(q, q̇)`; fills `data` with M and h.
#[inline(always)]
pub fn nominal<const N: usize>(
    ctrl: &Controller,
    model: &Model<N>,
    data: &mut Data<N>,
    gait: &Gait<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> Result<ControlTerms<N>, ControlError> {
    mass_and_nonlinear_effects(model, data, q, qd);
    let (m, h) = (data.m, data.h);
    let m_inv = spd_inverse(&m).map_err(|_| ControlError::MassMatrix)?;
    let o = gait.outputs(q, qd);
    let jw = o.dy_dq * m_inv;
    // A = ∂h/∂q M⁻¹ B: column j of B is e_{j+1}.
    let mut a = MatN::<N>::zeros();
    for i in 0..N - 1 {
        for j in 0..N - 1 {
            a[(i, j)] = jw[(i, j + 1)];
        }
    }
    a[(N - 1, N - 1)] = 1.0;
    let mut lf2h = o.drift - jw * h;
    lf2h[N - 1] = 0.0;
    let mut v = -(o.y * ctrl.kp + o.y_dot * ctrl.kd) - lf2h;
    v[N - 1] = 0.0;
    let lu = match Lu::new(&a) {
        Some(lu) if lu.min_pivot_ratio > 1e-10 => lu,
        _ => return Err(ControlError::Decoupling { theta: o.theta }),
    };
    let mut u = lu.solve(&v);
    u[N - 1] = 0.0;
    if ctrl.saturate {
        for i in 0..N - 1 {
            let lim = model.torque_limit[i];
            u[i] = u[i].clamp(-lim, lim);
        }
    }
    Ok(ControlTerms {
        outputs: o,
        m,
        h,
        m_inv,
        a,
        lf2h,
        u,
        jw,
        lu,
    })
}
