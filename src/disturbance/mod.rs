//! Disturbances: time profiles, forces on body points mapped to joints by `d = Jᵀ(q) F`, and
//! generalised-force disturbances ([`Disturbance`]); their time shapes ([`Profile`]); and the set
//! of them acting during a run with its state ([`Disturbances`]).

mod error;
mod kind;
mod profile;
mod set;

pub use error::DisturbanceError;
pub use kind::{relocate, Active, Attachment, Disturbance, Onset};
pub use profile::{num, Profile, MAX_DISTURBANCE, MAX_FREQUENCY, MAX_TIME};
pub use set::{support_window, Disturbances};
