//! The plants besides the paper's pinned model (issue 29): the floating plant
//! (`model::floating_forward_dynamics` with a contact law at each foot) driven by the
//! controller component ([`walk`]), on a compliant point-foot contact ([`CompliantContact`]:
//! Hunt–Crossley and LuGre), MuJoCo's soft contact ([`SoftContact`]) or rigid ground with
//! Coulomb friction ([`RigidContact`]), the ground as a user writes it ([`GroundSpec`]).

mod contact;
mod floating;
mod rigid;
mod rigid_step;
mod soft;
mod spec;
mod walk;

pub use contact::{CompliantContact, ContactError, ContactForce};
pub use floating::{FloatingError, Ground, GroundContact, Method, StepError, MAX_FORCES};
pub use rigid::{ContactFoot, ContactProblem, FootMode, Level, RigidContact, REST_SPEED};
pub use rigid_step::{rigid_impact, RigidImpact};
pub use soft::{body_invweight0, pyramid_edges, soft_forces, SoftContact, SoftForces, Touch};
pub use spec::{ContactSpec, GroundSpec};
pub use walk::{
    check_disturbances, walk, Experiment, FloatingRun, FloatingSample, FloatingTouchdown,
};
