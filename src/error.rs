//! Typed errors: reading a case, validating a grid, and solving it.
//!
//! Every validation error names the element kind, its id, the field and the offending value, so that
//! a message such as `line "B1-B4s": field r_ohm_per_km = -0.0114: must be positive` can be acted on
//! without opening a debugger. The file name is added by [`CaseError`].

use std::fmt;
use std::path::PathBuf;

/// The kind of a grid element, used in error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ElementKind {
    /// The `[grid]` table.
    Grid,
    /// A `[[bus]]`.
    Bus,
    /// A `[[line]]`.
    Line,
    /// A `[[pfc]]` (SPDC power flow controller).
    Pfc,
}

impl fmt::Display for ElementKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ElementKind::Grid => "grid",
            ElementKind::Bus => "bus",
            ElementKind::Line => "line",
            ElementKind::Pfc => "pfc",
        })
    }
}

/// How an element is named in messages: `bus "Bb-B1"`, `line "A1-C2"`, `pfc "SPDC-1"`, `[grid]`.
fn el(kind: &ElementKind, id: &str) -> String {
    match kind {
        ElementKind::Grid => "[grid]".to_string(),
        _ => format!("{kind} \"{id}\""),
    }
}

/// A number as a person writes it: plain for ordinary magnitudes, in exponent form otherwise.
fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Why a grid (from a case file or from the builder) is not a valid power flow problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValidationError {
    /// Two elements of the same kind share an id.
    #[error("{}: duplicate id (another {kind} has the same id)", el(kind, id))]
    DuplicateId {
        /// Element kind.
        kind: ElementKind,
        /// The repeated id.
        id: String,
    },
    /// An element refers to a bus that does not exist.
    #[error("{}: field {field} = \"{bus}\": unknown bus", el(kind, id))]
    UnknownBus {
        /// Element kind.
        kind: ElementKind,
        /// Element id.
        id: String,
        /// The field holding the reference.
        field: &'static str,
        /// The bus id that was not found.
        bus: String,
    },
    /// A PFC refers to a line that does not exist.
    #[error("pfc \"{pfc}\": field line = \"{line}\": unknown line")]
    UnknownLine {
        /// PFC id.
        pfc: String,
        /// The line id that was not found.
        line: String,
    },
    /// A numeric field is outside its allowed range (zero or negative resistance, NaN, ...).
    #[error("{}: field {field} = {}: {requirement}", el(kind, id), num(*value))]
    BadValue {
        /// Element kind.
        kind: ElementKind,
        /// Element id.
        id: String,
        /// Field name as in the case file.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the value must satisfy, e.g. "must be positive".
        requirement: &'static str,
    },
    /// A required field is missing.
    #[error("{}: missing field {field} ({hint})", el(kind, id))]
    MissingField {
        /// Element kind.
        kind: ElementKind,
        /// Element id.
        id: String,
        /// The missing field.
        field: &'static str,
        /// What is needed instead.
        hint: &'static str,
    },
    /// Fields that exclude each other were given together, or a field that does not apply was given.
    #[error("{}: field {field}: {reason}", el(kind, id))]
    Conflict {
        /// Element kind.
        kind: ElementKind,
        /// Element id.
        id: String,
        /// The field at fault.
        field: &'static str,
        /// Why it conflicts.
        reason: &'static str,
    },
    /// A string field holds a value that is not one of the allowed words.
    #[error("{}: field {field} = \"{value}\": expected one of {allowed}", el(kind, id))]
    BadKeyword {
        /// Element kind.
        kind: ElementKind,
        /// Element id.
        id: String,
        /// Field name.
        field: &'static str,
        /// The value given.
        value: String,
        /// The allowed values.
        allowed: &'static str,
    },
    /// A line or PFC connects a bus to itself.
    #[error("{}: both ends are bus \"{bus}\"", el(kind, id))]
    SelfLoop {
        /// Element kind.
        kind: ElementKind,
        /// Element id.
        id: String,
        /// The bus at both ends.
        bus: String,
    },
    /// A connected part of the grid has no slack or droop bus, so its voltage level is undefined.
    #[error("island of buses [{}] has no slack or droop bus (each DC island needs one to set its voltage)", buses.join(", "))]
    IslandWithoutSlack {
        /// The ids of the buses in the island.
        buses: Vec<String>,
    },
    /// The controlled end of a PFC's line is not one of the line's buses.
    #[error("pfc \"{pfc}\": field at = \"{at}\": not an end of line \"{line}\" (without `at`, the PFC's output is used)")]
    ControlEndNotOnLine {
        /// PFC id.
        pfc: String,
        /// Line id.
        line: String,
        /// The bus given as `at`.
        at: String,
    },
    /// PFCs form a closed loop; the product of their ratios would be over-determined.
    #[error("pfc \"{pfc}\": closes a loop of PFCs (PFCs must not form a cycle)")]
    PfcLoop {
        /// The PFC that closes the loop.
        pfc: String,
    },
    /// Two fixed-voltage (slack) buses are tied by PFCs, which over-determines the ratios.
    #[error("pfc \"{pfc}\": ties slack buses \"{a}\" and \"{b}\" together (at most one slack per group of PFC-connected buses)")]
    SlacksTiedByPfc {
        /// The PFC at fault.
        pfc: String,
        /// First slack bus.
        a: String,
        /// Second slack bus.
        b: String,
    },
    /// Buses joined to the rest of the grid only through PFCs in power mode, without a slack or
    /// droop bus: their voltage level is undetermined.
    #[error("buses [{}] are joined to the rest of the grid only through PFCs in power mode ({}) and have no slack or droop bus, so their voltage level is undetermined: give one of these PFCs mode \"fixed\" or \"blocked\", or add a slack or droop bus", buses.join(", "), pfcs.join(", "))]
    FloatingSection {
        /// Bus ids of the section.
        buses: Vec<String>,
        /// The PFCs around it.
        pfcs: Vec<String>,
    },
    /// Two PFCs in power mode control the same line.
    #[error(
        "pfc \"{b}\": line \"{line}\" is already controlled by pfc \"{a}\" (one power-mode PFC per line)"
    )]
    LineControlledTwice {
        /// The line.
        line: String,
        /// The first PFC.
        a: String,
        /// The second PFC.
        b: String,
    },
    /// A PFC in power mode controls a line whose flow it cannot change.
    #[error("pfc \"{pfc}\": field line = \"{line}\": cannot be controlled: {reason}")]
    UncontrollableLine {
        /// The PFC.
        pfc: String,
        /// The line.
        line: String,
        /// Why.
        reason: String,
    },
    /// The grid has no buses.
    #[error("grid has no buses")]
    EmptyGrid,
    /// A `--pfc` override names a PFC that does not exist.
    #[error("pfc \"{id}\": unknown PFC in override")]
    UnknownPfc {
        /// The id given.
        id: String,
    },
}

/// Errors from reading and validating a case file.
#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    /// The file could not be read.
    #[error("{}: cannot read file: {source}", path.display())]
    Io {
        /// The path given.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The TOML is malformed, a key is unknown, or a value has the wrong type.
    #[error("{file}{}: {}{message}", line.map(|l| format!(":{l}")).unwrap_or_default(), element.as_ref().map(|e| format!("{e}: ")).unwrap_or_default())]
    Syntax {
        /// The file name (or `<string>`).
        file: String,
        /// 1-based line of the error, when known.
        line: Option<usize>,
        /// The element at fault (`line "A1-C2"`), when it can be told.
        element: Option<String>,
        /// The parser's message.
        message: String,
    },
    /// The case parses but does not describe a valid grid.
    #[error("{file}: {source}")]
    Invalid {
        /// The file name (or `<string>`).
        file: String,
        /// What is wrong.
        source: ValidationError,
    },
}

/// Why a valid case could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// The iteration limit was reached before the mismatch fell below the tolerance.
    #[error("Newton-Raphson did not converge in {iterations} iterations (largest mismatch {max_mismatch_pu:.3e} pu)")]
    NotConverged {
        /// Iterations performed.
        iterations: usize,
        /// Largest mismatch at the last iterate, per unit.
        max_mismatch_pu: f64,
    },
    /// The iterates left the physical domain (non-finite values, a non-positive voltage).
    #[error("Newton-Raphson diverged at iteration {iteration}: {reason} (largest mismatch before the step {max_mismatch_pu:.3e} pu)")]
    Diverged {
        /// The iteration whose step failed.
        iteration: usize,
        /// Largest mismatch before the failing step, per unit.
        max_mismatch_pu: f64,
        /// What went wrong.
        reason: String,
    },
    /// The Jacobian has no usable pivot in a column.
    #[error("singular Jacobian at iteration {iteration}: no pivot for unknown {unknown} (largest mismatch {max_mismatch_pu:.3e} pu)")]
    SingularJacobian {
        /// The iteration.
        iteration: usize,
        /// The unknown (matrix column) without a pivot, described by element id.
        unknown: String,
        /// Largest mismatch at that iterate, per unit.
        max_mismatch_pu: f64,
    },
    /// A PFC in power mode cannot reach its target within its ratio limit.
    #[error("pfc \"{pfc}\": target {target_pu} pu on line \"{line}\" is out of reach: the iteration took |n_h| beyond its limit n_h_max = {n_h_max} (n_h = {n_h:.6} after {iterations} iterations)")]
    TargetOutOfReach {
        /// Newton iterations performed.
        iterations: usize,
        /// PFC id.
        pfc: String,
        /// Controlled line id.
        line: String,
        /// The target, per unit.
        target_pu: f64,
        /// The ratio at the last iterate.
        n_h: f64,
        /// The PFC's ratio limit.
        n_h_max: f64,
    },
    /// The iteration cannot certify an equation because a line's resistance is too small for
    /// double precision next to the grid's other lines.
    #[error("{element}: r_pu = {} is too small to resolve in double precision against the grid's other lines (the power balance at its buses cannot be checked better than {floor_pu:.1e} pu; largest mismatch {max_mismatch_pu:.3e} pu after {iterations} iterations); merge its buses", num(*r_pu))]
    IllConditioned {
        /// Iterations performed.
        iterations: usize,
        /// The line, as `line "ID"`.
        element: String,
        /// Its loop resistance, pu.
        r_pu: f64,
        /// The round-off floor of the worst equation, pu.
        floor_pu: f64,
        /// Largest mismatch at the last iterate, pu.
        max_mismatch_pu: f64,
    },
    /// The iteration converged but a reported quantity is not a finite number (an overflow in the
    /// conversion to engineering units).
    #[error("the solution has a non-finite {quantity} at {element} (an overflow in the conversion to engineering units)")]
    NonFiniteResult {
        /// The element, as `bus "ID"`, `line "ID"`, `pfc "ID"` or `totals`.
        element: String,
        /// The quantity, e.g. `p_mw`.
        quantity: &'static str,
    },
}
