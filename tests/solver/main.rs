//! The solver at library level: stop reasons, the sparse path, the analytic Jacobian, the
//! fuzz-campaign regressions, the invariants after every solve, and limits (one test binary, one
//! module per topic).

#[path = "../common/mod.rs"]
mod common;

mod held;
mod invariants;
mod jacobian;
mod limits;
mod line_outage;
mod robust_solver;
mod solver;
mod sparse;
mod start;
