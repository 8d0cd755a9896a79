//! The solve layer: Newton–Raphson on a prepared [`Problem`] ([`newton`], pure numerics), its
//! start ([`start`]), the limit driver around it ([`limits`], used by every command),
//! set-points in engineering units applied in one place ([`setpoint`]), and sensitivities on the
//! solve's own factorization ([`sensitivity`]).

pub mod limits;
pub mod newton;
pub mod options;
pub mod outcome;
pub mod problem;
pub mod sensitivity;
pub mod setpoint;
pub mod start;

pub use limits::{solve_limited, Limited, Start, StopReason, Stopped};
pub use newton::Workspace;
pub use options::{SolveOptions, SolverKind, DENSE_MAX_UNKNOWNS};
pub use outcome::{Divergence, Outcome, Termination};
pub use problem::{DimensionMismatch, Problem, SetPointError};
pub use setpoint::{Power, SetPoint};
