//! The power flow equations: which quantities are unknown and which equations hold them
//! ([`layout`]), the device laws written once ([`laws`]), the residual and analytic Jacobian as
//! numerics on a fixed sparsity pattern ([`system`]), and the injections and converter powers of a
//! state ([`injections`]).
//!
//! Nothing here iterates: the Newton–Raphson solve, its start and its globalisation are in
//! [`mod@crate::solve`].

pub mod injections;
pub mod laws;
pub mod layout;
pub mod system;

pub use injections::Injections;
pub use layout::{Equation, Group, Layout, RatioOnPath, Tie, Unknown};
pub use system::{System, ROUNDOFF_FLOOR_MAX_PU};
