//! The one place that turns how a subcommand ended into an exit status.
//!
//! A subcommand returns `Result<Outcome, Failure>`: an [`Outcome`] when it ran to the end and
//! printed its output (0, or 3 and 4 when that output reports failed solves or violations), a
//! [`Failure`] when it stopped early (its [`Kind`] gives the status; the message is reported by
//! [`crate::output::Sink::fail`], which leaves only the kind).

use std::process::ExitCode;

/// Solved, valid, written.
const OK: u8 = 0;
/// The case (or profile, or MATACDC file) could not be read or is invalid.
const INVALID: u8 = 1;
/// Bad command-line usage.
const USAGE: u8 = 2;
/// The case is valid but the solve failed.
const SOLVE_FAILED: u8 = 3;
/// Solved, but with `--fail-on-violation` a quantity is beyond its limit.
const VIOLATION: u8 = 4;

/// A subcommand that ran to the end; its errors, if any, are reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Solved, valid, written: 0.
    Done,
    /// The output was printed, but a solve failed (the case, some sweep points or time steps,
    /// the base case of a contingency screen): 3.
    SolveFailed,
    /// Solved, but with `--fail-on-violation` there is a violation: 4.
    Violation,
}

impl Outcome {
    /// The exit status (also the `"exit_status"` of a JSON document).
    pub const fn status(self) -> u8 {
        match self {
            Outcome::Done => OK,
            Outcome::SolveFailed => SOLVE_FAILED,
            Outcome::Violation => VIOLATION,
        }
    }
}

/// Why a subcommand stopped early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// The case, the profile or the MATACDC file cannot be read or is invalid: 1.
    Invalid,
    /// Bad usage, also a value the library refuses (a bad `--pfc`, generate's sizes, an unknown
    /// swept PFC, an unwritable `--plot`): 2.
    Usage,
    /// The study's base case does not solve (`place`): 3.
    SolveFailed,
    /// The output cannot be written: `-o FILE`, `--output-dir DIR`, `--plot FILE` or standard
    /// output (other than a closed pipe): 2, one status for one failure.
    Unwritable,
    /// Standard output cannot be written, other than a closed pipe: 2, as [`Kind::Unwritable`]
    /// (kept apart because no JSON document can be printed there).
    Stdout,
}

impl Kind {
    /// The exit status (also the `"exit_status"` of the JSON error document).
    pub const fn status(self) -> u8 {
        match self {
            Kind::Invalid => INVALID,
            Kind::Usage | Kind::Unwritable | Kind::Stdout => USAGE,
            Kind::SolveFailed => SOLVE_FAILED,
        }
    }

    /// Whether `--format json` answers the failure with the JSON error document: every kind but
    /// an unwritable standard output (where the document would go). An unwritable `-o FILE`
    /// answers on standard output instead ([`crate::output::Sink::fail`]).
    pub const fn documented(self) -> bool {
        !matches!(self, Kind::Stdout)
    }
}

/// Why a subcommand stopped early: the kind and the message (without `error: `), not yet
/// reported.
#[derive(Debug)]
pub struct Failure {
    /// The kind, which gives the exit status.
    pub kind: Kind,
    /// The message.
    pub message: String,
}

impl Failure {
    /// A failure of `kind`.
    pub fn new(kind: Kind, message: impl ToString) -> Failure {
        Failure {
            kind,
            message: message.to_string(),
        }
    }

    /// The case (or profile, or MATACDC file) cannot be read or is invalid.
    pub fn invalid(message: impl ToString) -> Failure {
        Failure::new(Kind::Invalid, message)
    }

    /// Bad usage.
    pub fn usage(message: impl ToString) -> Failure {
        Failure::new(Kind::Usage, message)
    }
}

/// The exit status of a run: its outcome, or the kind of its (reported) failure.
pub fn code(result: Result<Outcome, Kind>) -> ExitCode {
    ExitCode::from(match result {
        Ok(outcome) => outcome.status(),
        Err(kind) => kind.status(),
    })
}
