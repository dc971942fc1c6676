//! The input–output linearising HZD controller `u_n = A⁻¹(−Kp y − Kd ẏ − L_f²h)` and the
//! quantities the disturbance observer needs from it (the decoupling matrix, eq. 9, and the
//! projection `Π_d = A⁻¹ ∂h/∂q M⁻¹`, eq. 22).

use crate::gait::{Gait, Outputs};
use crate::linalg::{mul_leading_rows, Lu};
use crate::model::{mass_and_nonlinear_effects, spd_inverse, Data, MatN, Model, VecN};
use thiserror::Error;

/// Controller failures.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ControlError {
    #[error("the mass matrix is not positive definite (NaN in the state?)")]
    /// M(q) is not positive definite.
    MassMatrix,
    #[error("the decoupling matrix A(q) is singular at θ = {} (OH1 fails)", crate::limits::fmt4(*theta))]
    /// A(q) is singular.
    Decoupling {
        /// The phase variable where it is singular.
        theta: f64,
    },
    #[error("invalid controller setting: {0}")]
    /// A setting out of range, in words.
    Setting(String),
}

/// Gains of the output PD law. `Kp = 1/ε_c²`, `Kd = 2/ε_c` from one time constant ε_c
/// (critically damped output error dynamics with both poles at −1/ε_c).
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    /// The time constant ε_c, s.
    pub eps_c: f64,
    /// `Kp = 1/ε_c²`.
    pub kp: f64,
    /// `Kd = 2/ε_c`.
    pub kd: f64,
    /// Clamp each torque to ± its limit.
    pub saturate: bool,
    /// With `saturate`: one limit for every motor, N·m, in place of the model's.
    pub limit: Option<f64>,
}

impl Controller {
    /// Gains from the time constant ε_c (s), held to [`crate::limits::EPS_C`] (the one check
    /// of ε_c for files, flags, Python and C).
    pub fn from_time_constant(eps_c: f64) -> Result<Self, ControlError> {
        crate::limits::EPS_C
            .check(eps_c)
            .map_err(ControlError::Setting)?;
        Ok(Controller {
            eps_c,
            kp: 1.0 / (eps_c * eps_c),
            kd: 2.0 / eps_c,
            saturate: false,
            limit: None,
        })
    }
}

impl Controller {
    /// Clamp torques `u` (first N−1 entries) to the model's limits (or to `limit`) if
    /// `saturate` is set.
    pub fn clamp<const N: usize>(&self, model: &Model<N>, u: &mut VecN<N>) {
        if self.saturate {
            for i in 0..N - 1 {
                let lim = self.limit.unwrap_or(model.torque_limit[i]);
                u[i] = u[i].clamp(-lim, lim);
            }
        }
    }
}

/// Everything one controller evaluation computes at a state.
#[derive(Debug, Clone, Copy)]
pub struct ControlTerms<const N: usize> {
    /// The outputs y, ẏ and the phase θ, θ̇ at the state.
    pub outputs: Outputs<N>,
    /// `M(q)`, `h(q, q̇)` and `M⁻¹`.
    pub m: MatN<N>,
    /// `h(q, q̇) = C q̇ + G` of the controller's model.
    pub h: VecN<N>,
    /// `M⁻¹(q)` of the controller's model.
    pub m_inv: MatN<N>,
    /// Decoupling matrix `A` in the top-left (N−1)×(N−1) block, 1 in the last diagonal entry.
    pub a: MatN<N>,
    /// `L_f² h` (first N−1 entries).
    pub lf2h: VecN<N>,
    /// Nominal torques `u_n` (first N−1 entries; the last is 0).
    pub u: VecN<N>,
    /// `∂h/∂q M⁻¹` and the factorised decoupling matrix.
    pub jw: MatN<N>,
    /// The LU factors of the decoupling matrix A (padded to N×N).
    pub lu: Lu<N>,
}

impl<const N: usize> ControlTerms<N> {
    /// All zeros: a buffer for [`nominal_into`].
    pub fn zeroed() -> Self {
        ControlTerms {
            outputs: Outputs::zeroed(),
            m: MatN::<N>::zeros(),
            h: VecN::<N>::zeros(),
            m_inv: MatN::<N>::zeros(),
            a: MatN::<N>::zeros(),
            lf2h: VecN::<N>::zeros(),
            u: VecN::<N>::zeros(),
            jw: MatN::<N>::zeros(),
            lu: Lu::identity(),
        }
    }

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

    /// The control law (25), `u = u_n − Π_d(q) w` with the estimate `w` (`None`: the nominal
    /// controller), clamped to the model's limits when `ctrl` saturates. The one place the
    /// compensation is applied: the continuous loop, the controller clock and the component.
    #[inline]
    pub fn compensated(&self, ctrl: &Controller, model: &Model<N>, w: Option<&VecN<N>>) -> VecN<N> {
        let mut u = self.unclamped(w);
        ctrl.clamp(model, &mut u);
        u
    }

    /// The control law (25) before any clamping: `u_n − Π_d(q) w`.
    #[inline]
    pub fn unclamped(&self, w: Option<&VecN<N>>) -> VecN<N> {
        let mut u = self.u;
        if let Some(w) = w {
            u -= self.project(w);
        }
        u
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
pub fn nominal<const N: usize>(
    ctrl: &Controller,
    model: &Model<N>,
    data: &mut Data<N>,
    gait: &Gait<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> Result<ControlTerms<N>, ControlError> {
    let mut out = ControlTerms::zeroed();
    nominal_into(ctrl, model, data, gait, q, qd, &mut out)?;
    Ok(out)
}

/// [`nominal`] into a reused `out` (nothing is moved or allocated).
pub fn nominal_into<const N: usize>(
    ctrl: &Controller,
    model: &Model<N>,
    data: &mut Data<N>,
    gait: &Gait<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
    out: &mut ControlTerms<N>,
) -> Result<(), ControlError> {
    unsaturated_into(ctrl, model, data, gait, q, qd, out)?;
    ctrl.clamp(model, &mut out.u);
    Ok(())
}

/// [`nominal_into`] without the torque limits (the simulator's hot path: it adds the
/// compensation first and clamps the sum).
#[inline(always)]
pub fn unsaturated_into<const N: usize>(
    ctrl: &Controller,
    model: &Model<N>,
    data: &mut Data<N>,
    gait: &Gait<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
    out: &mut ControlTerms<N>,
) -> Result<(), ControlError> {
    mass_and_nonlinear_effects(model, data, q, qd);
    unsaturated_after_dynamics(ctrl, data, gait, q, qd, out)
}

/// [`unsaturated_into`] with `data` already holding `M(q)` and `h(q, q̇)`.
#[inline(always)]
pub fn unsaturated_after_dynamics<const N: usize>(
    ctrl: &Controller,
    data: &Data<N>,
    gait: &Gait<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
    out: &mut ControlTerms<N>,
) -> Result<(), ControlError> {
    out.m = data.m;
    out.h = data.h;
    out.m_inv = spd_inverse(&out.m).map_err(|_| ControlError::MassMatrix)?;
    gait.outputs_into(q, qd, &mut out.outputs);
    let o = &out.outputs;
    // (∂y/∂q's last row is zero.)
    out.jw = mul_leading_rows(&o.dy_dq, &out.m_inv);
    decoupling_from(&out.jw, &mut out.a);
    out.lf2h = o.drift - out.jw * out.h;
    out.lf2h[N - 1] = 0.0;
    let mut v = -(o.y * ctrl.kp + o.y_dot * ctrl.kd) - out.lf2h;
    v[N - 1] = 0.0;
    if !(out.lu.factor_padded(&out.a) && out.lu.min_pivot_ratio > 1e-10) {
        return Err(ControlError::Decoupling { theta: o.theta });
    }
    out.u = out.lu.solve(&v);
    out.u[N - 1] = 0.0;
    Ok(())
}

/// The decoupling matrix `A = ∂h/∂q M⁻¹ B` (eq. 21) from `jw = ∂h/∂q M⁻¹`, padded to N×N with
/// 1 in the last diagonal entry: column j of `B = [0; I]` is `e_{j+1}`.
#[inline(always)]
fn decoupling_from<const N: usize>(jw: &MatN<N>, a: &mut MatN<N>) {
    for i in 0..N - 1 {
        for j in 0..N - 1 {
            a[(i, j)] = jw[(i, j + 1)];
        }
        a[(i, N - 1)] = 0.0;
        a[(N - 1, i)] = 0.0;
    }
    a[(N - 1, N - 1)] = 1.0;
}

/// `Π_d(q) w = A⁻¹ ∂h/∂q M⁻¹ w` (eq. 22) at `q` from the gait and `M⁻¹(q)` alone, for a
/// component that forms it without the controller's terms (the extended-state observer): the
/// first N−1 entries, the last 0. An error where A is singular, as the controller's.
pub fn project_at<const N: usize>(
    gait: &Gait<N>,
    q: &VecN<N>,
    m_inv: &MatN<N>,
    w: &VecN<N>,
) -> Result<VecN<N>, ControlError> {
    let mut o = Outputs::zeroed();
    gait.outputs_into(q, &VecN::<N>::zeros(), &mut o);
    let jw = mul_leading_rows(&o.dy_dq, m_inv);
    let mut a = MatN::<N>::zeros();
    decoupling_from(&jw, &mut a);
    let mut lu = Lu::identity();
    if !(lu.factor_padded(&a) && lu.min_pivot_ratio > 1e-10) {
        return Err(ControlError::Decoupling { theta: o.theta });
    }
    let mut v = jw * w;
    v[N - 1] = 0.0;
    let mut p = lu.solve(&v);
    p[N - 1] = 0.0;
    Ok(p)
}
