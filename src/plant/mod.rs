//! The plants the hybrid loop can drive besides the paper's pinned model (issue 29, in
//! progress): the compliant point-foot contact law ([`CompliantContact`]) and the floating
//! plant on it ([`walk`]: `model::floating_forward_dynamics` with a contact at each foot,
//! driven by the controller component).

mod contact;
mod floating;
mod soft;
mod spec;
mod walk;

pub use contact::{CompliantContact, ContactError, ContactForce};
pub use floating::{FloatingError, Ground, GroundContact, Method, MAX_FORCES};
pub use soft::{body_invweight0, pyramid_edges, soft_forces, SoftContact, SoftForces, Touch};
pub use spec::{ContactSpec, GroundSpec};
pub use walk::{
    check_disturbances, walk, Experiment, FloatingRun, FloatingSample, FloatingTouchdown,
};
