//! The walking orbit under a sustained horizontal hip push (either sign), and the ground's
//! verdict on it: the push's moment about the stance foot enters the zero dynamics
//! ([`analyze`] with a force), and the push itself changes the ground reaction
//! (`F_ground = ṗ − m g − F`), so a forward push raises the friction the stance foot needs.

use super::metrics::{default_knees, metrics, GaitMetrics};
use super::{analyze, Gait, GaitError};
use crate::model::Model;
use serde::Serialize;

/// What the ground needs under a constant hip push on the pushed orbit: the metrics of
/// [`metrics`] on the zero-dynamics orbit with the push, and the first ground constraint it
/// breaks.
#[derive(Debug, Clone, Serialize)]
pub struct PushedOrbit {
    /// The horizontal hip force, N (negative: backward).
    pub force: f64,
    /// The orbit's metrics under it (normal force, friction ratio, impact, lift-off, speed).
    pub metrics: GaitMetrics,
    /// The first ground constraint broken, or `None` if the orbit exists and the ground can
    /// carry it.
    pub broken: Option<GroundConstraint>,
}

/// A constraint a walking orbit needs from the ground (or from its zero dynamics).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GroundConstraint {
    /// The zero dynamics have no periodic orbit under the push.
    NoOrbit,
    /// The stance normal force is not positive somewhere on the step: the foot lifts off.
    NormalForce,
    /// The stance friction ratio exceeds μ somewhere on the step: the foot slips.
    Friction,
    /// The impact impulse's friction ratio exceeds μ: the new stance foot slips at touchdown.
    ImpactFriction,
    /// The new swing foot does not lift off after the impact.
    LiftOff,
}

impl GroundConstraint {
    /// In words.
    pub fn words(self) -> &'static str {
        match self {
            GroundConstraint::NoOrbit => "no periodic orbit",
            GroundConstraint::NormalForce => "the stance normal force reaches zero",
            GroundConstraint::Friction => "the stance foot's friction ratio exceeds μ",
            GroundConstraint::ImpactFriction => "the impact impulse's friction ratio exceeds μ",
            GroundConstraint::LiftOff => "the new swing foot does not lift off",
        }
    }
}

/// The orbit of `gait` under a constant horizontal hip force `force` (N) and the first
/// ground constraint it breaks (μ of the model).
pub fn pushed_orbit<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    force: f64,
) -> Result<PushedOrbit, GaitError> {
    let zd = analyze(model, gait, force)?;
    let orbit = zd.orbit(model, gait);
    let m = metrics(model, gait, &zd, &orbit, &default_knees(model), 0.0);
    let broken = if !m.exists {
        Some(GroundConstraint::NoOrbit)
    } else if m.min_normal_force.is_nan() || m.min_normal_force <= 0.0 {
        Some(GroundConstraint::NormalForce)
    } else if m.max_friction_ratio.is_nan() || m.max_friction_ratio > model.mu {
        Some(GroundConstraint::Friction)
    } else if m.impact_friction_ratio.is_nan() || m.impact_friction_ratio > model.mu {
        Some(GroundConstraint::ImpactFriction)
    } else if m.lift_off_velocity.is_nan() || m.lift_off_velocity <= 0.0 {
        Some(GroundConstraint::LiftOff)
    } else {
        None
    };
    Ok(PushedOrbit {
        force,
        metrics: m,
        broken,
    })
}

/// The largest sustained push in one direction under which the orbit exists and the ground
/// carries it.
#[derive(Debug, Clone, Serialize)]
pub struct GroundLimit {
    /// Largest magnitude, N, to the bisection's tolerance (0 if the unpushed orbit already
    /// breaks a constraint; the search bound if none is reached).
    pub force: f64,
    /// The constraint broken just above it (`None`: none up to the search bound).
    pub limited_by: Option<GroundConstraint>,
}

/// Search bound of [`ground_limit`], N.
pub const GROUND_LIMIT_MAX: f64 = 1e4;

/// The largest sustained horizontal hip push in `direction` (−1 backward, +1 forward) with a
/// periodic orbit whose ground reaction satisfies every [`GroundConstraint`]: doubling from
/// 0.5 N to a push that breaks one, then bisection to `tol` N.
pub fn ground_limit<const N: usize>(
    model: &Model<N>,
    gait: &Gait<N>,
    direction: f64,
    tol: f64,
) -> Result<GroundLimit, GaitError> {
    let s = direction.signum();
    let broken = |f: f64| -> Result<Option<GroundConstraint>, GaitError> {
        Ok(pushed_orbit(model, gait, s * f)?.broken)
    };
    if let Some(c) = broken(0.0)? {
        return Ok(GroundLimit {
            force: 0.0,
            limited_by: Some(c),
        });
    }
    let (mut lo, mut hi) = (0.0, 0.5);
    let mut by = loop {
        match broken(hi)? {
            Some(c) => break c,
            None if hi >= GROUND_LIMIT_MAX => {
                return Ok(GroundLimit {
                    force: hi,
                    limited_by: None,
                })
            }
            None => {
                lo = hi;
                hi = (2.0 * hi).min(GROUND_LIMIT_MAX);
            }
        }
    };
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        match broken(mid)? {
            None => lo = mid,
            Some(c) => {
                hi = mid;
                by = c;
            }
        }
    }
    Ok(GroundLimit {
        force: lo,
        limited_by: Some(by),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::AnyModel;

    #[test]
    fn the_unpushed_orbit_is_the_gaits_orbit_and_a_forward_push_needs_more_friction() {
        let AnyModel::N5(m) = AnyModel::load("rabbit").unwrap() else {
            panic!()
        };
        let (file, path) =
            crate::gait::builtin::load("rabbit-efficient", "rabbit-efficient").unwrap();
        let g = file.to_gait(&m, &path).unwrap();
        let p0 = pushed_orbit(&m, &g, 0.0).unwrap();
        assert!(p0.broken.is_none());
        let zd = analyze(&m, &g, 0.0).unwrap();
        assert_eq!(p0.metrics.speed, zd.speed);
        let fwd = pushed_orbit(&m, &g, 5.0).unwrap();
        assert!(fwd.metrics.speed > p0.metrics.speed);
        assert!(fwd.metrics.max_friction_ratio > p0.metrics.max_friction_ratio);
        assert_eq!(fwd.broken, Some(GroundConstraint::Friction));
    }
}
