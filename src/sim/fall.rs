//! Why a walk ended ([`Fall`]): each way in words, and a stable name.

use super::eval::LoopError;
use std::fmt;

/// Why a walk ended. [`fmt::Display`] gives the explanation in words; [`Fall::kind`] a stable
/// machine-readable name.
#[derive(Debug, Clone, PartialEq)]
pub enum Fall {
    /// The phase rate θ̇ reached zero: the robot stopped and would walk backwards.
    StoppedWalking {
        /// θ̇ there, rad/s (zero to the located precision).
        theta_dot: f64,
    },
    /// A step lasted longer than `factor` × the gait's step time.
    Timeout {
        /// The step, 1-based.
        step: usize,
        /// How long it had lasted, s.
        lasted: f64,
        /// The allowed multiple of the step time.
        factor: f64,
        /// The gait's step time, s.
        step_time: f64,
    },
    /// The stance foot's friction ratio |F_t|/F_n reached μ.
    Slipped {
        /// The friction ratio there.
        ratio: f64,
        /// The friction coefficient.
        mu: f64,
    },
    /// The stance foot's normal force reached zero.
    LiftOff {
        /// The normal force there, N.
        normal_force: f64,
    },
    /// The hip fell below its limit (a fraction of its standing height).
    HipTooLow {
        /// The hip's height above the stance foot, m.
        height: f64,
        /// The limit, m.
        limit: f64,
    },
    /// The torso tilted beyond its limit from vertical.
    TorsoTilt {
        /// The tilt, rad.
        tilt: f64,
        /// The limit, rad.
        limit: f64,
    },
    /// A frame other than the feet went below the ground.
    BelowGround {
        /// The frame's name.
        frame: String,
        /// How far below, m.
        depth: f64,
    },
    /// The swing foot touched the ground too early in the step or behind the stance foot.
    Scuff {
        /// The gait phase s of the touch.
        s: f64,
        /// The swing foot's distance from the stance foot, m.
        distance: f64,
        /// Whether it was behind the stance foot.
        behind: bool,
    },
    /// With a phase touchdown, θ reached θ⁻ with the swing foot off the ground.
    MissedTouchdown {
        /// The swing foot's height (negative: below), m.
        height: f64,
        /// The allowed distance from the ground, m.
        tolerance: f64,
    },
    /// The impact is not physical (impulse outside the friction cone, pulling ground, …).
    InvalidImpact {
        /// The impact, 1-based.
        step: usize,
        /// What is wrong with it, in words.
        problems: Vec<String>,
    },
    /// The controller or observer could not be evaluated.
    Controller {
        /// When: "" (mid-step), " at impact" or " after impact".
        when: &'static str,
        /// Why.
        error: LoopError,
    },
    /// The observer's model could not predict an impact (its impact map failed).
    ObserverImpact {
        /// The impact, 1-based.
        step: usize,
        /// Why, in words.
        reason: String,
    },
    /// On a controller clock, the observer's estimate diverged (its norm beyond `bound`, or
    /// its update failed): the discretisation is unstable at this rate.
    ObserverUnstable {
        /// ‖d̂‖ at the sample (NaN if the update failed).
        norm: f64,
        /// The bound, 100 × total weight × standing hip height, N·m.
        bound: f64,
        /// Why the update failed, if it did.
        reason: Option<String>,
    },
    /// The plant's impact map failed.
    ImpactMap {
        /// Why, in words.
        reason: String,
    },
    /// The integration failed (non-finite state, step size underflow, …).
    Numerical {
        /// Why, in words.
        reason: String,
    },
}

impl Fall {
    /// The fall a refusal of the controller component means (`bound`: its divergence bound):
    /// a control law that cannot be evaluated, a diverged or failed observer, or else a
    /// numerical failure at the sample.
    pub fn of_refusal(e: crate::runtime::RuntimeError, bound: f64) -> Fall {
        use crate::runtime::RuntimeError;
        match e {
            RuntimeError::Control(error) => Fall::Controller {
                when: " at a controller sample",
                error: LoopError::Controller(error),
            },
            RuntimeError::ObserverDiverged { norm, bound } => Fall::ObserverUnstable {
                norm,
                bound,
                reason: None,
            },
            RuntimeError::Dynamics(e) => Fall::ObserverUnstable {
                norm: f64::NAN,
                bound,
                reason: Some(e.to_string()),
            },
            e => Fall::Numerical {
                reason: format!("at a controller sample: {e}"),
            },
        }
    }

    /// A stable machine-readable name (`summary.json`'s `fall_kind`, a sweep's column).
    pub fn kind(&self) -> &'static str {
        match self {
            Fall::StoppedWalking { .. } => "stopped_walking",
            Fall::Timeout { .. } => "timeout",
            Fall::Slipped { .. } => "slipped",
            Fall::LiftOff { .. } => "lift_off",
            Fall::HipTooLow { .. } => "hip_too_low",
            Fall::TorsoTilt { .. } => "torso_tilt",
            Fall::BelowGround { .. } => "below_ground",
            Fall::Scuff { .. } => "scuff",
            Fall::MissedTouchdown { .. } => "missed_touchdown",
            Fall::InvalidImpact { .. } => "invalid_impact",
            Fall::Controller { .. } => "controller",
            Fall::ObserverImpact { .. } => "observer_impact",
            Fall::ObserverUnstable { .. } => "observer_unstable",
            Fall::ImpactMap { .. } => "impact_map",
            Fall::Numerical { .. } => "numerical",
        }
    }
}

impl fmt::Display for Fall {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fall::StoppedWalking { theta_dot } => write!(
                f,
                "stopped walking: the phase rate θ̇ = {:.4} rad/s reversed",
                // (Located where it crosses zero: no "-0.0000".)
                if theta_dot.abs() < 5e-5 { 0.0 } else { *theta_dot }
            ),
            Fall::Timeout {
                step,
                lasted,
                factor,
                step_time,
            } => write!(
                f,
                "stopped walking: step {step} has lasted {lasted:.3} s, over {factor} × the gait's step time {step_time:.3} s"
            ),
            Fall::Slipped { ratio, mu } => write!(
                f,
                "the stance foot slipped: friction ratio |F_t|/F_n = {ratio:.3} > μ = {mu}"
            ),
            Fall::LiftOff { normal_force } => write!(
                f,
                "the stance foot lifted off (normal force {normal_force:.2} N)"
            ),
            Fall::HipTooLow { height, limit } => write!(
                f,
                "hip too low: {height:.3} m above the stance foot (limit {limit:.3} m)"
            ),
            Fall::TorsoTilt { tilt, limit } => write!(
                f,
                "torso tilted {:.1}° from vertical (limit {:.1}°)",
                tilt.to_degrees(),
                limit.to_degrees()
            ),
            Fall::BelowGround { frame, depth } => {
                write!(f, "'{frame}' is {depth:.3} m below the ground")
            }
            Fall::Scuff { s, distance, behind } => write!(
                f,
                "the swing foot scuffed the ground at s = {s:.3}, {distance:.3} m {} the stance foot",
                if *behind { "behind" } else { "ahead of" }
            ),
            Fall::MissedTouchdown { height, tolerance } => write!(
                f,
                "the step reached θ⁻ with the swing foot {:.3} m {} the ground (a phase touchdown needs it within {tolerance} m)",
                height.abs(),
                if *height > 0.0 { "above" } else { "below" }
            ),
            Fall::InvalidImpact { step, problems } => {
                write!(f, "impact {step}: {}", problems.join("; "))
            }
            Fall::Controller { when, error } => write!(f, "controller failure{when}: {error}"),
            Fall::ObserverImpact { step, reason } => write!(
                f,
                "the observer's impact map failed at impact {step}: {reason}"
            ),
            Fall::ObserverUnstable { norm, bound, reason } => match reason {
                Some(r) => write!(f, "observer unstable: its update failed ({r})"),
                None => write!(
                    f,
                    "observer unstable: ‖d̂‖ = {norm:.3e} N·m exceeds {bound:.3e} N·m (the discretisation is unstable at this controller rate)"
                ),
            },
            Fall::ImpactMap { reason } => {
                write!(f, "numerical failure in the impact map: {reason}")
            }
            Fall::Numerical { reason } => write!(f, "numerical failure: {reason}"),
        }
    }
}
