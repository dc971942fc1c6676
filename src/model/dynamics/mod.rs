//! Planar rigid-body algorithms in world-frame spatial vectors, one file per family. Every
//! function writes into a [`Data`] and allocates nothing.

mod cholesky;
mod contact;
mod crba;
mod data;
mod energy;
mod floating;
mod jacobians;
mod kinematics;
mod rnea;
mod spatial;

pub use cholesky::*;
pub use contact::*;
pub use crba::*;
pub use data::*;
pub use energy::*;
pub use floating::*;
pub use jacobians::*;
pub use kinematics::*;
pub use rnea::*;
pub use spatial::*;
