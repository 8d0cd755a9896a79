//! Dynamics: the averaged (RMS) model of the DC grid with the SPDC-PFC's two-layer control (the
//! paper's Sections II-C and V), its time-domain simulation, and its small-signal analysis.
//!
//! - [`model`]: [`AveragedModel`], built from a grid and its power-flow solution (the one
//!   post-processing, [`crate::Flows`]), which is also its initial state; the equations are in the
//!   module's header;
//! - [`scenario`]: a scenario file (events, the secondary layer, integration options);
//! - [`simulate`](mod@simulate): piecewise integration between events with diffsol's BDF/SDIRK;
//! - [`smallsignal`]: the linearisation, its modes, and the PFC power loop's margins;
//! - [`plot`]: SVG plots of a simulation.
//!
//! The secondary layer runs the static power flow ([`crate::solution::Prepared`]) on the grid as
//! the events have left it, and dispatches what it finds after a communication delay: the droop
//! and voltage references of the VSCs, and the PFC's set-point, feed-forward ratio `n_H,ff` and
//! droop reference. One owner per quantity: the static solve computes every reference the model
//! holds.

pub mod dual;
pub mod model;
pub mod plot;
pub mod scenario;
pub mod simulate;
pub mod smallsignal;

pub use model::AveragedModel;
pub use scenario::{Event, EventKind, Method, Scenario};
pub use simulate::{simulate, trajectory, Simulation};

use crate::error::{esc, SolveError};

/// Why a dynamic study could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DynamicsError {
    /// The grid holds something the averaged model does not represent.
    #[error("{}: {reason}", esc(element))]
    Unsupported {
        /// The element's id.
        element: String,
        /// What is missing or not modelled.
        reason: String,
    },
    /// The scenario file cannot be read or is not valid.
    #[error("{}{}: {message}", esc(file), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Scenario {
        /// The file.
        file: String,
        /// The line, when known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// The power flow (the initial state, or a secondary-layer dispatch) did not solve.
    #[error("power flow at t = {t_s} s failed: {source}")]
    PowerFlow {
        /// When.
        t_s: f64,
        /// The solver's error.
        source: SolveError,
    },
    /// The integrator failed.
    #[error("integration failed at t = {t_s} s: {message}")]
    Integration {
        /// When.
        t_s: f64,
        /// The integrator's message.
        message: String,
    },
    /// The state left the physical range (a voltage at or below zero, a non-finite value).
    #[error("the simulation became unstable at t = {t_s} s: {quantity} = {value}")]
    Unstable {
        /// When.
        t_s: f64,
        /// The quantity.
        quantity: String,
        /// Its value.
        value: f64,
    },
}
