//! Starting gaits: built from a pre-impact posture by interpolation, made invariant. They depend
//! on a model's joint layout, not on its name: [`first_gait`] gives one for any model with the
//! layout of RABBIT (five joints: pivot, stance knee, stance hip, swing hip, swing knee) or of the
//! three-link walker (pivot, two hips), whatever its dimensions and masses.

use super::{impose_invariance, Gait, GaitError};
use crate::model::{relabel, swing_foot, Data, Model, VecN};
use std::any::Any;

/// A hybrid-invariant starting gait for `model` (e.g. for [`design`](super::design)), from a
/// layout's default posture: [`five_link_start`] for five joints, [`three_link_start`] for three.
pub fn first_gait<const N: usize>(model: &Model<N>, degree: usize) -> Result<Gait<N>, GaitError> {
    let m: &dyn Any = model;
    let g: Box<dyn Any> = if let Some(m5) = m.downcast_ref::<Model<5>>() {
        Box::new(five_link_start(m5, 0.2, 0.1, 0.15, 0.4, degree)?)
    } else if let Some(m3) = m.downcast_ref::<Model<3>>() {
        Box::new(three_link_start(m3, 0.2, 0.2, degree)?)
    } else {
        return Err(GaitError::NoStartingGait { joints: N });
    };
    Ok(*g
        .downcast::<Gait<N>>()
        .expect("the gait has the model's dimension"))
}

/// A gait that moves the outputs `H0 q` linearly from the post-impact posture `Δ_q q⁻` to the
/// pre-impact posture `q⁻`, plus `bump · sin(π s)` (e.g. a swing-knee bend for clearance),
/// made hybrid invariant.
pub fn from_pre_impact<const N: usize>(
    model: &Model<N>,
    h0: &[Vec<f64>],
    c0: &[f64],
    q_minus: &VecN<N>,
    degree: usize,
    bump: &[f64],
) -> Result<Gait<N>, GaitError> {
    let q_plus = relabel(model, q_minus);
    let dot = |r: &[f64], q: &VecN<N>| r.iter().zip(q.iter()).map(|(a, b)| a * b).sum::<f64>();
    let alpha: Vec<Vec<f64>> = (0..N - 1)
        .map(|i| {
            (0..=degree)
                .map(|k| {
                    let s = k as f64 / degree as f64;
                    dot(&h0[i], &q_plus) * (1.0 - s)
                        + dot(&h0[i], q_minus) * s
                        + bump[i] * (std::f64::consts::PI * s).sin()
                })
                .collect()
        })
        .collect();
    let mut g = Gait::new(
        &model.name,
        h0,
        c0,
        &alpha,
        dot(c0, &q_plus),
        dot(c0, q_minus),
    )?;
    impose_invariance(model, &mut g)?;
    Ok(g)
}

/// Adjust joint `joint` of `q` so that the swing foot touches the ground (Newton).
pub fn touch_down<const N: usize>(
    model: &Model<N>,
    q: &mut VecN<N>,
    joint: usize,
) -> Result<(), GaitError> {
    let mut data = Data::new(model);
    for _ in 0..60 {
        let h = swing_foot(model, &mut data, q)[1];
        if h.abs() < 1e-14 {
            return Ok(());
        }
        let e = 1e-7;
        q[joint] += e;
        let h2 = swing_foot(model, &mut data, q)[1];
        q[joint] -= e;
        let d = (h2 - h) / e;
        if d.abs() < 1e-12 {
            break;
        }
        q[joint] -= h / d;
    }
    let h = swing_foot(model, &mut data, q)[1];
    if h.abs() < 1e-12 {
        Ok(())
    } else {
        Err(GaitError::Numerical(format!(
            "cannot put the swing foot on the ground by moving joint {joint}"
        )))
    }
}

/// The default coordinates of a joint layout: `H0 = [0 I]` and `θ = c0 q` (five joints, as
/// RABBIT: the virtual stance-leg angle `q_pivot + q_knee/2`; otherwise the pivot angle, for the
/// three-link walker the stance-leg angle).
pub fn default_coordinates(nq: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    let h0 = (1..nq)
        .map(|i| (0..nq).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
        .collect();
    let mut c0 = vec![0.0; nq];
    c0[0] = 1.0;
    if nq == 5 {
        c0[1] = 0.5;
    }
    (h0, c0)
}

/// A walking gait for a five-link knee walker (RABBIT's layout) from a few posture parameters:
/// half the step angle `phi`, torso lean `lean` (forward positive), knee bend at impact `knee`,
/// swing-knee bend at mid-step `swing`.
pub fn five_link_start(
    model: &Model<5>,
    phi: f64,
    lean: f64,
    knee: f64,
    swing: f64,
    degree: usize,
) -> Result<Gait<5>, GaitError> {
    let q0 = phi + 0.5 * knee;
    let q1 = -knee;
    let mut q = VecN::<5>::from_column_slice(&[q0, q1, lean - q0 - q1, -lean - phi, knee]);
    touch_down(model, &mut q, 3)?;
    let (h0, c0) = default_coordinates(5);
    from_pre_impact(
        model,
        &h0,
        &c0,
        &q,
        degree,
        &[0.0, 0.0, -0.5 * swing, swing],
    )
}

/// A walking three-link gait: half the step angle `phi`, torso lean `lean`.
pub fn three_link_start(
    model: &Model<3>,
    phi: f64,
    lean: f64,
    degree: usize,
) -> Result<Gait<3>, GaitError> {
    let mut q = VecN::<3>::from_column_slice(&[phi, lean - phi, -lean - phi]);
    touch_down(model, &mut q, 2)?;
    let (h0, c0) = default_coordinates(3);
    from_pre_impact(model, &h0, &c0, &q, degree, &[0.0, 0.0])
}
