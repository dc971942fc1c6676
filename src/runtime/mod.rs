//! The controller and the observer in someone else's loop: a component called every control
//! period with the measured state, returning motor torques — for a compliant-contact
//! simulator (MuJoCo, Drake) or a robot.
//!
//! - [`HzdController`] (`controller.rs`): `u = u_n − Π_d d̂` with the discrete NDOB, the stance
//!   leg tracked inside (the caller's touch-down signal, or the swing foot's height), the
//!   relabelling done inside, and the observer's impact handling: the jump map at the switch,
//!   or a hold of `d̂` until the contact has settled ([`HoldRule`]).
//! - [`Leg`], [`LegSwap`] (`legs.rs`): the caller's fixed labelling against the model's
//!   coordinates for each stance leg.
//! - [`pinned_from_floating`], [`floating_from_pinned`] (`floating.rs`): a planar floating
//!   base `(x, z, φ)` + joints ↔ the pinned model's `(q_pivot, joints)`.
//! - [`mjcf`] (`mjcf.rs`): the model as a MuJoCo file, rooted at the first leg's foot on a
//!   planar floating base, so that MuJoCo's state is `[x, z, q]` in the fixed labelling.
//! - [`AnyController`], [`ControllerOptions`] (`any.rs`): the component for callers that
//!   learn the size at run time (Python, the C ABI), its options as TOML text.
//!
//! ```
//! use hzd_ndob::model::*;
//! use hzd_ndob::gait::*;
//! use hzd_ndob::runtime::*;
//! let AnyModel::N5(m) = AnyModel::load("rabbit").unwrap() else { unreachable!() };
//! let (file, path) = hzd_ndob::gait::builtin::load("rabbit", "rabbit").unwrap();
//! let gait = file.to_gait(&m, &path).unwrap();
//! let zd = analyze(&m, &gait, 0.0).unwrap();
//! let settings = ControllerSettings::ndob(0.1, 0.1, hzd_ndob::observer::nu2_over_gait(&m, &gait)).unwrap();
//! let mut c = HzdController::new(&m, &gait, settings).unwrap();
//! let (q, qd) = zd.orbit_start();
//! let u = c.step(&Measurement::new(0.0, q, qd)).unwrap();   // torques of the 4 motors
//! assert!(u.iter().take(4).all(|x| x.is_finite()));
//! ```

mod any;
mod controller;
mod floating;
mod legs;
mod mjcf;

/// The sanity bound of the components built from names (Python's and C's): a computed torque
/// beyond this many times the model's limit is an error ([`HzdController::with_torque_bound`]).
pub const TORQUE_SANITY: f64 = 100.0;

pub use any::{AnyController, AnyStatus, ControllerOptions, ImpactChoice, Saturate, SwitchChoice};
pub use controller::{
    ControllerSettings, HoldRule, HzdController, ImpactHandling, Labelling, Measurement,
    ObserverSettings, Status, SwitchRule,
};
pub use floating::{base_frame, floating_from_pinned, pinned_from_floating, Floating, Pinned};
pub use legs::{Leg, LegSwap};
pub use mjcf::{mjcf, MjcfOptions};

use thiserror::Error;

/// What the component refuses, in words.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RuntimeError {
    /// A measured value is NaN or infinite.
    #[error("{what}[{index}] = {value} is not a finite number")]
    NotFinite {
        /// Which input.
        what: &'static str,
        /// Its index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// An input has the wrong length.
    #[error("{what} has {got} entries, the model needs {expected}")]
    WrongSize {
        /// Which input.
        what: &'static str,
        /// The model's size.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// The time did not increase from the last call.
    #[error("time {now} s does not follow the last call's {previous} s")]
    TimeNotIncreasing {
        /// The last call's time.
        previous: f64,
        /// This call's.
        now: f64,
    },
    /// A touch-down of a swing foot that is not ahead of the stance foot.
    #[error("a stance switch with the swing foot {ahead:.4} m ahead of the {} leg's stance foot (it must be ahead, > 0)", stance.name())]
    SwitchBehind {
        /// The swing foot's horizontal distance ahead of the stance foot, m.
        ahead: f64,
        /// The stance leg before the switch.
        stance: Leg,
    },
    /// The model's leg swap cannot be inverted.
    #[error("the model's leg-swap matrix is singular")]
    LegSwap,
    /// No such frame.
    #[error("no frame '{name}' in the model (frames: {frames})")]
    UnknownFrame {
        /// The name asked for.
        name: String,
        /// The model's frames.
        frames: String,
    },
    /// The model or the gait could not be loaded (the loader's message).
    #[error("{0}")]
    Load(String),
    /// A setting out of its range.
    #[error("invalid setting: {0}")]
    Setting(String),
    /// The controller failed (singular decoupling matrix, …).
    #[error(transparent)]
    Control(#[from] crate::control::ControlError),
    /// The observer's settings.
    #[error(transparent)]
    Observer(#[from] crate::observer::ObserverError),
    /// A dynamics computation failed.
    #[error(transparent)]
    Dynamics(#[from] crate::model::DynamicsError),
    /// The estimate is no longer finite, or beyond the divergence bound
    /// ([`divergence_bound`](crate::observer::divergence_bound)).
    #[error("the observer's estimate diverged (‖d̂‖ = {norm:.3e} N·m, beyond {bound:.3e} N·m: 100 × the robot's weight × its standing hip height)")]
    ObserverDiverged {
        /// ‖d̂‖.
        norm: f64,
        /// The bound, N·m.
        bound: f64,
    },
    /// The ideal compensation was asked for and the measurement has no disturbance.
    #[error("the ideal compensation needs the true disturbance with every measurement (Measurement::disturbance)")]
    NoDisturbance,
    /// A computed torque (before saturation) beyond the sanity bound
    /// ([`HzdController::with_torque_bound`]).
    #[error("torque u[{index}] = {value:.4e} N·m at joint '{joint}' (before saturation) is beyond the sanity bound {bound:.4e} N·m ({factor} × the model's limit): the measured state is far from anything the gait's controller was made for, or the measurement is wrong (units, signs, joint order); no torque returned")]
    TorqueBeyondBound {
        /// The model joint whose motor it is (stance labelling).
        joint: String,
        /// The torque's index, in the caller's labelling.
        index: usize,
        /// Its value, N·m.
        value: f64,
        /// The bound, N·m.
        bound: f64,
        /// The bound as a multiple of the model's limit.
        factor: f64,
    },
    /// The torques came out NaN or infinite: the measured state is beyond what the model's
    /// dynamics evaluate in floating point (e.g. |q̇| ≈ 1e200).
    #[error("torque u[{index}] = {value} is not a finite number: the measured state is beyond what the model's dynamics can evaluate (velocities of order 1e150 and up overflow); no torque returned")]
    TorqueNotFinite {
        /// The torque's index, in the caller's labelling (as it would have been returned).
        index: usize,
        /// Its value.
        value: f64,
    },
}
