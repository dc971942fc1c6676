//! The plants the hybrid loop can drive besides the paper's pinned model (issue 29, in
//! progress): for now the compliant point-foot contact law ([`CompliantContact`]), which the
//! floating plant (on `model::floating_forward_dynamics`) will apply at each foot.

mod contact;

pub use contact::{CompliantContact, ContactError, ContactForce};
