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
    /// A `[[dcdc]]` (DC/DC converter).
    Dcdc,
}

impl serde::Serialize for ElementKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl fmt::Display for ElementKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ElementKind::Grid => "grid",
            ElementKind::Bus => "bus",
            ElementKind::Line => "line",
            ElementKind::Pfc => "pfc",
            ElementKind::Dcdc => "dcdc",
        })
    }
}

/// A converter limit: what holds a PFC or DC/DC converter when its target is out of reach.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Limit {
    /// A PFC's `n_h_min`.
    NhMin,
    /// A PFC's `n_h_max`.
    NhMax,
    /// A PFC converter's `rating_mw` (`|ΔV·I|`).
    Rating,
    /// A DC/DC converter's `ratio_min`.
    RatioMin,
    /// A DC/DC converter's `ratio_max`.
    RatioMax,
}

impl Limit {
    /// The word used in outputs (`at_limit`): the case-file field, or `rating`.
    pub fn keyword(self) -> &'static str {
        match self {
            Limit::NhMin => "n_h_min",
            Limit::NhMax => "n_h_max",
            Limit::Rating => "rating",
            Limit::RatioMin => "ratio_min",
            Limit::RatioMax => "ratio_max",
        }
    }
}

impl Limit {
    /// The case-file field of the limit: `n_h_min`, `n_h_max`, `rating_mw`, `ratio_min`,
    /// `ratio_max`.
    pub fn keyword_field(self) -> &'static str {
        match self {
            Limit::Rating => "rating_mw",
            other => other.keyword(),
        }
    }
}

impl std::fmt::Display for Limit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.keyword())
    }
}

impl serde::Serialize for Limit {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.keyword())
    }
}

/// How an element is named in messages: `bus "Bb-B1"`, `line "A1-C2"`, `pfc "SPDC-1"`, `[grid]`.
/// The id is escaped with [`esc`].
fn el(kind: &ElementKind, id: &str) -> String {
    match kind {
        ElementKind::Grid => "[grid]".to_string(),
        _ => format!("{kind} \"{}\"", esc(id)),
    }
}

/// Text from the input (an id, a keyword, a quoted source line, a path) made safe for a one-line
/// message: control characters and Unicode line or paragraph separators are shown as escapes
/// (`\n`, `\r`, `\t`, `\x1b`, `\u{2028}`), never written raw; everything else is kept.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() && (c as u32) < 0x100 => out.push_str(&format!("\\x{:02x}", c as u32)),
            c if c.is_control() || c == '\u{2028}' || c == '\u{2029}' => {
                out.push_str(&format!("\\u{{{:x}}}", c as u32))
            }
            c => out.push(c),
        }
    }
    out
}

/// Ids joined by `, `, each escaped with [`esc`].
fn ids(list: &[String]) -> String {
    list.iter().map(|s| esc(s)).collect::<Vec<_>>().join(", ")
}

/// The message of [`ValidationError::FloatingSection`]: PFCs called PFCs, DC/DC converters
/// DC/DC converters, each with its id, and the remedy that fits each kind.
fn floating_text(buses: &[String], pfcs: &[String], dcdcs: &[String]) -> String {
    let mut through = Vec::new();
    let mut remedy = Vec::new();
    if !pfcs.is_empty() {
        through.push(format!("PFCs in power mode ({})", ids(pfcs)));
        remedy.push(if pfcs.len() == 1 {
            "give the PFC mode \"fixed\" or \"blocked\""
        } else {
            "give one of these PFCs mode \"fixed\" or \"blocked\""
        });
    }
    if !dcdcs.is_empty() {
        through.push(format!("DC/DC converters in power mode ({})", ids(dcdcs)));
        remedy.push(if dcdcs.len() == 1 {
            "give the DC/DC converter mode \"fixed\""
        } else {
            "give one of these DC/DC converters mode \"fixed\""
        });
    }
    format!(
        "buses [{}] are joined to the rest of the grid only through {} and have no slack or droop bus, so their voltage level is undetermined: {}, or add a slack or droop bus",
        ids(buses),
        through.join(" and "),
        remedy.join(" or ")
    )
}

/// A target in pu, naming it a power or a current.
/// A target or a carried flow in a message, to six significant digits: `0.5 pu` (power), or in kA
/// per circuit (current, with the factor from pu of the line's current base to kA per circuit).
fn target_text(x: f64, ka_per_pu: Option<f64>) -> String {
    match ka_per_pu {
        Some(k) => format!("{} kA", sig6(x * k)),
        None => format!("{} pu", sig6(x)),
    }
}

/// A number as a person writes it: plain for ordinary magnitudes, in exponent form otherwise, so
/// that `1e300` never prints as a 301-digit decimal. Every number in a message goes through it.
pub fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A computed value (not one the user typed) to six significant digits, trailing zeros dropped,
/// in exponent form where plain form is not readable.
///
/// ```
/// use hvdcflow::error::sig6;
/// assert_eq!(sig6(0.5493773473791401), "0.549377");
/// assert_eq!(sig6(1234.5678), "1234.57");
/// assert_eq!(sig6(0.4), "0.4");
/// assert_eq!(sig6(1.5e-7), "1.5e-7");
/// assert_eq!(sig6(-2.0e12), "-2e12");
/// ```
pub fn sig6(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    if !(1e-4..1e9).contains(&x.abs()) {
        let s = format!("{x:.5e}");
        let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
        let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
        return format!("{mantissa}e{exponent}");
    }
    let decimals = (5 - x.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// `n_H` with six decimals where that is readable, in exponent form otherwise.
fn num6(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&x.abs()) {
        format!("{x:.6}")
    } else {
        format!("{x:e}")
    }
}

/// Why a grid (from a case file or from the builder) is not a valid power flow problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ValidationError {
    /// Two elements of the same kind share an id.
    #[error("{}: duplicate id (another {kind} has the same id)", el(kind, id))]
    DuplicateId {
        /// Element kind.
        kind: ElementKind,
        /// The repeated id.
        id: String,
    },
    /// An element's id is empty or only whitespace; it is named by its position (1-based) among
    /// the elements of its kind.
    #[error("{kind} #{position}: field id = \"{}\": must not be empty or blank", esc(id))]
    EmptyId {
        /// Element kind.
        kind: ElementKind,
        /// 1-based position among the elements of this kind.
        position: usize,
        /// The id as given.
        id: String,
    },
    /// An element's id contains a control character (or a line or paragraph separator), which
    /// would corrupt the table and CSV output.
    #[error(
        "{}: field id = \"{}\": must not contain control characters",
        el(kind, id),
        esc(id)
    )]
    ControlCharacterInId {
        /// Element kind.
        kind: ElementKind,
        /// The id as given.
        id: String,
    },
    /// A reference to another element (a bus, the controlled line) is empty or only whitespace.
    #[error(
        "{}: field {field} = \"{}\": must not be empty or blank (name a {target})",
        el(kind, id),
        esc(value)
    )]
    EmptyReference {
        /// Element kind.
        kind: ElementKind,
        /// Element id.
        id: String,
        /// The field holding the reference.
        field: &'static str,
        /// The reference as given.
        value: String,
        /// What it must name: `bus` or `line`.
        target: &'static str,
    },
    /// An element refers to a bus that does not exist.
    #[error("{}: field {field} = \"{}\": unknown bus", el(kind, id), esc(bus))]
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
    #[error("pfc \"{}\": field line = \"{}\": unknown line", esc(pfc), esc(line))]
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
    /// A `[dynamics]` table names an element that the case does not have.
    #[error("[dynamics.{kind}.\"{}\"]: no {kind} has this id", esc(id))]
    UnknownDynamicsId {
        /// Element kind of the table.
        kind: ElementKind,
        /// The id it names.
        id: String,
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
    #[error(
        "{}: field {field} = \"{}\": expected one of {allowed}",
        el(kind, id),
        esc(value)
    )]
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
    #[error("{}: both ends are bus \"{}\"", el(kind, id), esc(bus))]
    SelfLoop {
        /// Element kind.
        kind: ElementKind,
        /// Element id.
        id: String,
        /// The bus at both ends.
        bus: String,
    },
    /// A connected part of the grid has no slack or droop bus, so its voltage level is undefined.
    #[error(
        "island of buses [{}] has no slack or droop bus (each DC island needs one to set its voltage)",
        ids(buses)
    )]
    IslandWithoutSlack {
        /// The ids of the buses in the island.
        buses: Vec<String>,
    },
    /// The controlled end of a PFC's line is not one of the line's buses.
    #[error(
        "pfc \"{}\": field at = \"{}\": not an end of line \"{}\" (without `at`, the PFC's output is used)",
        esc(pfc),
        esc(at),
        esc(line)
    )]
    ControlEndNotOnLine {
        /// PFC id.
        pfc: String,
        /// Line id.
        line: String,
        /// The bus given as `at`.
        at: String,
    },
    /// PFCs form a closed loop; the product of their ratios would be over-determined.
    #[error(
        "{}: closes a loop of PFCs and DC/DC converters (they must not form a cycle)",
        el(kind, pfc)
    )]
    PfcLoop {
        /// `pfc` or `dcdc`.
        kind: ElementKind,
        /// The converter that closes the loop.
        pfc: String,
    },
    /// Two fixed-voltage (slack) buses are tied by PFCs, which over-determines the ratios.
    #[error("{}: ties slack buses \"{}\" and \"{}\" together (at most one slack per group of buses tied by PFCs and DC/DC converters)", el(kind, pfc), esc(a), esc(b))]
    SlacksTiedByPfc {
        /// `pfc` or `dcdc`.
        kind: ElementKind,
        /// The converter at fault.
        pfc: String,
        /// First slack bus.
        a: String,
        /// Second slack bus.
        b: String,
    },
    /// Buses joined to the rest of the grid only through converters (PFCs, DC/DC converters) in
    /// power mode, without a slack or droop bus: their voltage level is undetermined.
    #[error("{}", floating_text(buses, pfcs, dcdcs))]
    FloatingSection {
        /// Bus ids of the section.
        buses: Vec<String>,
        /// The power-mode PFCs around it (case order).
        pfcs: Vec<String>,
        /// The power-mode DC/DC converters around it (case order).
        dcdcs: Vec<String>,
    },
    /// Two PFCs in power mode control the same line.
    #[error(
        "pfc \"{}\": line \"{}\" is already controlled by pfc \"{}\" (one power-mode PFC per line)",
        esc(b),
        esc(line),
        esc(a)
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
    #[error(
        "pfc \"{}\": field line = \"{}\": cannot be controlled: {}",
        esc(pfc),
        esc(line),
        esc(reason)
    )]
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
    /// A line or PFC joins buses of different voltage bases (only a DC/DC converter may).
    #[error("{}: joins bus \"{}\" ({} kV base) and bus \"{}\" ({} kV base): a {kind} must join buses of one voltage base; use a [[dcdc]] converter between voltage levels", el(kind, id), esc(a), num(*a_kv), esc(b), num(*b_kv))]
    VoltageLevels {
        /// `line` or `pfc`.
        kind: ElementKind,
        /// Its id.
        id: String,
        /// One end.
        a: String,
        /// Its base, kV.
        a_kv: f64,
        /// The other end.
        b: String,
        /// Its base, kV.
        b_kv: f64,
    },
    /// A `--pfc` override names a PFC that does not exist.
    #[error("pfc \"{}\": unknown PFC in override", esc(id))]
    UnknownPfc {
        /// The id given.
        id: String,
    },
    /// A PFC override or a swept PFC names a DC/DC converter.
    #[error("\"{}\" is a DC/DC converter, not a PFC: --pfc takes the id of a [[pfc]]; a DC/DC's mode and set-point are set in its [[dcdc]] table (or per step by a time-series profile's {}.p_mw column)", esc(id), esc(id))]
    NotAPfc {
        /// The DC/DC converter's id.
        id: String,
    },
}

/// Errors from reading and validating a case file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CaseError {
    /// The file could not be read.
    #[error("{}: cannot read file: {}", esc(&path.display().to_string()), esc(&source.to_string()))]
    Io {
        /// The path given.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is larger than [`crate::io::MAX_FILE_BYTES`]; it is not read.
    #[error("{}: file is larger than the limit of {limit} bytes (256 MiB) for a case file", esc(&path.display().to_string()))]
    TooLarge {
        /// The path given.
        path: PathBuf,
        /// The limit, bytes.
        limit: u64,
    },
    /// The file is not valid UTF-8.
    #[error(
        "{}:{line}: not valid UTF-8: invalid byte at byte offset {offset} (case files must be UTF-8 text)",
        esc(file)
    )]
    Encoding {
        /// The file name.
        file: String,
        /// 1-based line of the first invalid byte.
        line: usize,
        /// 0-based byte offset of the first invalid byte.
        offset: usize,
    },
    /// The TOML is malformed, a key is unknown, or a value has the wrong type.
    #[error("{}{}: {}{}", esc(file), line.map(|l| format!(":{l}")).unwrap_or_default(), element.as_ref().map(|e| format!("{}: ", esc(e))).unwrap_or_default(), esc(message))]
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
    #[error("{}: {source}", esc(file))]
    Invalid {
        /// The file name (or `<string>`).
        file: String,
        /// What is wrong.
        source: ValidationError,
    },
}

/// Why a valid case could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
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
    #[error("Newton-Raphson diverged at iteration {iteration}: {} (largest mismatch before the step {max_mismatch_pu:.3e} pu)", esc(reason))]
    Diverged {
        /// The iteration whose step failed.
        iteration: usize,
        /// Largest mismatch before the failing step, per unit.
        max_mismatch_pu: f64,
        /// What went wrong.
        reason: String,
    },
    /// The Jacobian has no usable pivot in a column.
    #[error("singular Jacobian at iteration {iteration}: no pivot for unknown {} (largest mismatch {max_mismatch_pu:.3e} pu)", esc(unknown))]
    SingularJacobian {
        /// The iteration.
        iteration: usize,
        /// The unknown (matrix column) without a pivot, described by element id.
        unknown: String,
        /// Largest mismatch at that iterate, per unit.
        max_mismatch_pu: f64,
    },
    /// A PFC in power or current mode cannot reach its target within its limits (with strict
    /// limits, or when holding it at them failed).
    #[error("pfc \"{}\": target {} on line \"{}\" is out of reach: it needs n_h beyond its limits (n_h = {} after {iterations} iterations; the limit on the target's side is {} = {}){}", esc(pfc), target_text(*target_pu, *current_ka_per_pu), esc(line), num6(*n_h), limit.keyword_field(), num(*bound), reachable.map_or(String::new(), |(n, p)| format!("; held at that limit n_h = {}, the line carries {}", num6(n), target_text(p, *current_ka_per_pu))))]
    TargetOutOfReach {
        /// Newton iterations performed.
        iterations: usize,
        /// PFC id (boxed, so that the error stays small).
        pfc: Box<str>,
        /// Controlled line id.
        line: Box<str>,
        /// The target, per unit.
        target_pu: f64,
        /// The ratio at the last iterate.
        n_h: f64,
        /// The limit on the side where the target lies: `n_h_min`, `n_h_max` or the rating.
        limit: Limit,
        /// Its value (`n_H`, or MW for the rating).
        bound: f64,
        /// For a current target (rather than a power target): the factor from pu of the line's
        /// current base to kA per circuit, so that the message gives the target as it was set.
        current_ka_per_pu: Option<f64>,
        /// What is reachable: the ratio at that limit and what the line carries there, pu
        /// (`None` when the solve at the limit failed too).
        reachable: Option<(f64, f64)>,
    },
    /// No state meets a converter's limits: neither end of its allowed range (its ratio limits,
    /// or its rating where that binds first) solves.
    #[error("{element}: no state meets its limits ({limits}): the case does not solve with it held at either end of its range")]
    CannotHold {
        /// The converter, as `pfc "ID"` or `dcdc "ID"`.
        element: String,
        /// Its limits, as written in the case.
        limits: String,
    },
    /// The Newton run failed and the set-points are beyond the grid's loadability: scaled
    /// together from zero (every injection, droop `p_set` and converter target), the power flow
    /// is lost before the full set-points, in a voltage collapse.
    #[error("no power flow solution: the set-points are beyond the grid's loadability: scaled together from zero (every injection, droop p_set and PFC/DC-DC target), the power flow solves up to {} % of them and is then lost in a voltage collapse (bus \"{}\" at {} pu there); Newton-Raphson from the flat start: {}", num(*percent), esc(bus), num(*v_pu), esc(newton))]
    BeyondLoadability {
        /// The largest fraction of the set-points that solves, percent (to 0.1 %).
        percent: f64,
        /// The bus of lowest voltage there.
        bus: String,
        /// Its voltage there, pu (to 4 decimals).
        v_pu: f64,
        /// Iterations of the failed Newton run.
        iterations: usize,
        /// Its largest mismatch, pu.
        max_mismatch_pu: f64,
        /// How the Newton run failed (its own message).
        newton: String,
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
    /// A DC/DC converter in power mode cannot hold its set-point within its ratio limits.
    #[error("dcdc \"{}\": set-point {} MW is out of reach: the iteration took the ratio to {} (limits {} .. {}) after {iterations} iterations", esc(dcdc), num(*p_mw), sig6(*ratio), ratio_min.map_or("none".to_string(), num), ratio_max.map_or("none".to_string(), num))]
    DcdcOutOfReach {
        /// Newton iterations performed.
        iterations: usize,
        /// DC/DC id.
        dcdc: String,
        /// The set-point, MW.
        p_mw: f64,
        /// The ratio at the last iterate, kV/kV.
        ratio: f64,
        /// Lower limit.
        ratio_min: Option<f64>,
        /// Upper limit.
        ratio_max: Option<f64>,
    },
    /// A PFC's converter would exceed its rating (with strict limits).
    #[error("pfc \"{}\": its converter would handle {} MW, above its rating_mw = {} (without strict limits it is held at its rating and the target is reported as not met)", esc(pfc), sig6(*converter_mw), num(*rating_mw))]
    RatingExceeded {
        /// PFC id.
        pfc: String,
        /// Converter power the target needs, MW.
        converter_mw: f64,
        /// Its rating, MW.
        rating_mw: f64,
    },
}
