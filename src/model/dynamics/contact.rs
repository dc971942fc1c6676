//! The ground: the stance foot's reaction force `m (a_com + g e_z)` during single support, the
//! swing foot's position (the switching surface of eq. 5) and frames below the ground.

use super::*;
use crate::model::{Model, VecN};
use nalgebra::Vector2;

/// Ground reaction force `[F_x, F_z]` on the stance foot during single support for the
/// motion `(q, q̇, q̈)`, with no external force (`m (a_com + g e_z)`); subtract any external
/// force acting on the robot. Leaves the kinematics of `q` in `data`.
pub fn stance_force<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
    qdd: &VecN<N>,
) -> Vector2<f64> {
    forward_kinematics(model, data, q);
    rnea_after_kinematics(model, data, qd, Some(qdd), true);
    Vector2::new(data.root_force[1], data.root_force[2])
}

/// Swing-foot position `[p_h, p_v]` (horizontal position and height above the stance foot;
/// the switching surface is `p_v = 0, p_h > 0`, eq. 5). Leaves only positions in `data`
/// ([`forward_positions`]).
pub fn swing_foot<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
) -> Vector2<f64> {
    forward_positions(model, data, q);
    frame_position(model, data, model.swing_foot)
}

/// The first frame other than the feet (the swing foot and the stance-foot contact) lying more
/// than `tol` below the ground, with its depth (after kinematics).
pub fn frame_below_ground<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    tol: f64,
) -> Option<(usize, f64)> {
    model.frames.iter().enumerate().find_map(|(i, f)| {
        if i == model.swing_foot || (f.body == 0 && f.offset.norm() == 0.0) {
            return None;
        }
        let z = frame_position(model, data, i)[1];
        (z < -tol).then_some((i, -z))
    })
}
