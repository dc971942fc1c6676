//! What a gait does on its periodic orbit: the numbers a designer constrains and a user reads.

use super::{Gait, OrbitSample, ZeroDynamics};
use crate::model::Model;
use serde::Serialize;

/// Orbit metrics of a gait (from its zero dynamics, no simulation).
#[derive(Debug, Clone, Serialize)]
pub struct GaitMetrics {
    /// A periodic orbit exists.
    pub exists: bool,
    /// δ²_zero.
    pub delta2_zero: f64,
    /// V_zero(θ⁻), J.
    pub v_zero_minus: f64,
    /// max V_zero over the step, J.
    pub v_zero_max: f64,
    /// The fixed point ζ* of the restricted Poincaré map, J.
    pub zeta_star: f64,
    /// `δ² ζ* − max V_zero`: how far the orbit is from stopping mid-step (J).
    pub existence_margin: f64,
    /// Step time, s.
    pub step_time: f64,
    /// Step length, m.
    pub step_length: f64,
    /// Walking speed, m/s.
    pub speed: f64,
    /// `∫ ‖u‖² dt / step length` (N²·m·s).
    pub cost: f64,
    /// Largest |u| of each actuated joint, N·m.
    pub peak_torque: Vec<f64>,
    /// Smallest stance normal force, N.
    pub min_normal_force: f64,
    /// Largest stance friction ratio |F_t|/F_n.
    pub max_friction_ratio: f64,
    /// Smallest swing-foot height over `0.1 ≤ s ≤ 0.9`, and at mid-step.
    pub min_clearance: f64,
    /// Swing-foot height at mid-step, m.
    pub mid_clearance: f64,
    /// Smallest `clearance(s) − required(s)` over the interior (the design constraint).
    pub clearance_margin: f64,
    /// Largest knee extension over the step (rad; positive = hyperextended, see
    /// [`default_knees`]): at most −margin for a gait whose knees stay bent.
    pub knee_extension: f64,
    /// The impact impulse's friction ratio.
    pub impact_friction_ratio: f64,
    /// The impact's normal impulse, N·s.
    pub impact_normal_impulse: f64,
    /// The new swing foot's upward velocity after impact, m/s.
    pub lift_off_velocity: f64,
}

/// Required swing-foot clearance at phase `s`: `mid · sin(π s)`.
pub fn required_clearance(mid: f64, s: f64) -> f64 {
    mid * (std::f64::consts::PI * s).sin()
}

/// Metrics of a gait from its zero dynamics and sampled orbit; `knees` lists the joint index and
/// the sign (+1: positive angle is hyperextension) of each knee, `mid_clearance` the required
/// clearance at mid-step.
pub fn metrics<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    zd: &ZeroDynamics<N>,
    orbit: &[OrbitSample<N>],
    knees: &[(usize, f64)],
    mid_clearance: f64,
) -> GaitMetrics {
    let mut m = GaitMetrics {
        exists: zd.exists,
        delta2_zero: zd.delta2,
        v_zero_minus: zd.v_minus,
        v_zero_max: zd.v_max,
        zeta_star: zd.zeta_star,
        existence_margin: zd.delta2 * zd.zeta_star - zd.v_max,
        step_time: zd.step_time,
        step_length: zd.step_length,
        speed: zd.speed,
        cost: f64::NAN,
        peak_torque: vec![f64::NAN; N - 1],
        min_normal_force: f64::NAN,
        max_friction_ratio: f64::NAN,
        min_clearance: f64::NAN,
        mid_clearance: f64::NAN,
        clearance_margin: f64::NAN,
        knee_extension: f64::NAN,
        impact_friction_ratio: if zd.impact.impulse[1] > 0.0 {
            zd.impact.impulse[0].abs() / zd.impact.impulse[1]
        } else {
            f64::INFINITY
        },
        // The invariant impact is computed per unit θ̇⁻: scale to the orbit's θ̇⁻.
        impact_normal_impulse: zd.impact.impulse[1] * zd.theta_dot_minus,
        lift_off_velocity: zd.impact.lift_off * zd.theta_dot_minus,
    };
    if orbit.is_empty() {
        return m;
    }
    // ∫ ‖u‖² dt by the trapezoid rule on the orbit samples.
    let mut cost = 0.0;
    for w in orbit.windows(2) {
        let a: f64 = (0..N - 1).map(|i| w[0].u[i + 1] * w[0].u[i + 1]).sum();
        let b: f64 = (0..N - 1).map(|i| w[1].u[i + 1] * w[1].u[i + 1]).sum();
        cost += 0.5 * (a + b) * (w[1].t - w[0].t);
    }
    m.cost = cost / zd.step_length;
    m.peak_torque = (0..N - 1)
        .map(|i| orbit.iter().map(|o| o.u[i + 1].abs()).fold(0.0, f64::max))
        .collect();
    m.min_normal_force = orbit.iter().map(|o| o.grf[1]).fold(f64::INFINITY, f64::min);
    m.max_friction_ratio = orbit
        .iter()
        .map(|o| {
            if o.grf[1] > 0.0 {
                o.grf[0].abs() / o.grf[1]
            } else {
                f64::INFINITY
            }
        })
        .fold(0.0, f64::max);
    let (mut minc, mut margin, mut mid, mut best_mid) =
        (f64::INFINITY, f64::INFINITY, f64::NAN, f64::INFINITY);
    for o in orbit {
        let s = gait.phase(o.theta);
        if s > 0.02 && s < 0.98 {
            margin = margin.min(o.swing_foot[1] - required_clearance(mid_clearance, s));
        }
        if (0.1..=0.9).contains(&s) {
            minc = minc.min(o.swing_foot[1]);
        }
        if (s - 0.5).abs() < best_mid {
            best_mid = (s - 0.5).abs();
            mid = o.swing_foot[1];
        }
    }
    m.min_clearance = minc;
    m.mid_clearance = mid;
    m.clearance_margin = margin;
    m.knee_extension = knees
        .iter()
        .map(|&(j, sgn)| {
            orbit
                .iter()
                .map(|o| sgn * o.q[j])
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .fold(f64::NEG_INFINITY, f64::max);
    let _ = model;
    m
}

/// Knee joints of a model and the sign of the angle that hyperextends them, found from its
/// geometry ([`super::start::knees`]).
pub fn default_knees<const N: usize>(model: &Model<N>) -> Vec<(usize, f64)> {
    super::start::knees(model)
}
