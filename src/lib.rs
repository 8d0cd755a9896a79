//! # hvdcflow
//!
//! Static power flow of multi-terminal HVDC grids with serial-parallel DC power flow controllers
//! (SPDC-PFC), after "Power Flow Control in Multi-Terminal HVDC Grids using a Serial-Parallel DC
//! Power Flow Controller" (Sections II-B, III, IV). A PFC in power mode puts its transformation
//! ratio `n_H` into the Newton–Raphson Jacobian as an extra unknown, with one row and one column
//! per controller (eqs. 15–24), so the solver finds the `n_H` that holds a line's power at its
//! set-point.
//!
//! Data flows one way:
//!
//! ```text
//! case file (TOML) → case records → Grid (engineering units, ids) → Network (per unit, G matrix)
//!   → Problem / Newton–Raphson (pure numerics) → Outcome → PowerFlow (engineering units, ids)
//!   → table / JSON / CSV
//! ```
//!
//! ```
//! use hvdcflow::{parse_case, PfcOverride, SolveOptions};
//!
//! let grid = parse_case(include_str!("../data/cigre_dcs3.toml"), "cigre_dcs3.toml")?;
//! // Table III: SPDC-1 holds 0.5 pu received at Bb-B4s.
//! let pf = grid.solve(&SolveOptions::default())?;
//! let pfc = pf.pfc("SPDC-1").unwrap();
//! assert!((pfc.n_h - (-0.0019749)).abs() < 1e-6);
//! // Table II: the same case with the PFC blocked.
//! let blocked = grid.with_override(&"SPDC-1=blocked".parse::<PfcOverride>()?)?;
//! let pf2 = blocked.solve(&SolveOptions::default())?;
//! assert!((pf2.bus("Bb-B1").unwrap().v_pu - 1.0010572).abs() < 1e-6);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The case file, key by key with units, defaults, bounds and the MATACDC mapping, is specified in
//! `docs/case-format.md` (in the repository and the crate package); the README gives the command
//! line, the conventions and the measured figures.
#![deny(missing_docs)]

pub mod case;
pub mod error;
pub mod format;
pub mod generate;
pub mod linalg;
pub mod matacdc;
pub mod model;
pub mod network;
pub mod pfc;
pub mod report;
pub mod solver;
pub mod studies;
pub mod synthetic;
pub mod timeseries;
pub mod units;
pub mod write;

/// The README's code blocks, compiled and run by `cargo test` so the README stays true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

pub use case::{load_case, parse_case};
pub use error::{CaseError, ElementKind, SolveError, ValidationError};
pub use format::{render, render_failure_json, Format};
pub use generate::{generate, GenerateError, GenerateOptions};
pub use matacdc::{
    export as export_matacdc, import as import_matacdc, load_matacdc, Export, ExportOptions, Import,
    ImportOptions, MatacdcError, PfcExport,
};
pub use model::{
    Bus, BusKind, ControlledLine, Dcdc, DcdcMode, Grid, GridBuilder, Line, LineKind, Pfc, PfcMode,
    PfcOverride, PfcSetting, Resistance, DEFAULT_N_H_MAX,
};
pub use network::Network;
pub use report::{
    solve, solve_diagnosed, BusIterate, BusResult, LineResult, PfcIterate, PfcResult, PowerFlow, SolveFailure,
};
pub use solver::{
    Divergence, Outcome, Problem, SetPointError, SolveOptions, SolverKind, Termination, Workspace,
};
pub use studies::{
    contingency, place, sweep, ContingencyOptions, ContingencyReport, PlaceOptions, PlaceReport, Sweep,
    SweepQuantity, SweepSpec,
};
pub use timeseries::{Profile, ProfileError, StepResult, StepState, TimeSeriesOptions};
pub use units::{Bases, Configuration};
pub use write::to_toml;
