//! JSON: the bare document of a result, and the command line's documents — one per exit status,
//! each with an `"exit_status"` — and a study result with its exit status.

use serde::Serialize;

use crate::error::SolveError;
use crate::render::columns::{JsonObjects, Tabled};
use crate::render::report::PowerFlowFields;
use crate::solution::{PowerFlow, SolveFailure};
use crate::units::Bases;

/// Pretty-printed JSON of the whole result.
pub fn render_json(pf: &PowerFlow) -> String {
    pretty(pf)
}

#[derive(Serialize)]
struct Failure<'a> {
    case: &'a str,
    converged: bool,
    error: String,
    iterations: Option<usize>,
    max_mismatch_pu: Option<f64>,
}

/// The JSON document printed when a solve fails: `"converged": false` and an `"error"` string.
pub fn render_failure_json(case: &str, err: &SolveError) -> String {
    let (iterations, max_mismatch_pu) = match err {
        SolveError::NotConverged {
            iterations,
            max_mismatch_pu,
        } => (Some(*iterations), Some(*max_mismatch_pu)),
        SolveError::Diverged {
            iteration,
            max_mismatch_pu,
            ..
        }
        | SolveError::SingularJacobian {
            iteration,
            max_mismatch_pu,
            ..
        } => (Some(*iteration), Some(*max_mismatch_pu)),
        SolveError::TargetOutOfReach { iterations, .. } | SolveError::DcdcOutOfReach { iterations, .. } => {
            (Some(*iterations), None)
        }
        SolveError::IllConditioned {
            iterations,
            max_mismatch_pu,
            ..
        }
        | SolveError::BeyondLoadability {
            iterations,
            max_mismatch_pu,
            ..
        } => (Some(*iterations), Some(*max_mismatch_pu)),
        SolveError::NonFiniteResult { .. }
        | SolveError::RatingExceeded { .. }
        | SolveError::CannotHold { .. } => (None, None),
        #[allow(unreachable_patterns)]
        _ => (None, None),
    };
    let doc = Failure {
        case,
        converged: false,
        error: err.to_string(),
        iterations,
        max_mismatch_pu,
    };
    pretty(&doc)
}

/// What the unit suffixes of the JSON and CSV keys mean, as printed in the `"units"` object.
pub const UNITS: [(&str, &str); 7] = [
    (
        "_pu",
        "per unit on the bases (power on base_power_mw, voltage on base_voltage_kv)",
    ),
    ("_mw", "MW"),
    (
        "_kv",
        "kV, across the current loop (pole to pole for bipolar and symmetric monopole)",
    ),
    ("_ka", "kA, per circuit"),
    ("_percent", "% of rated_current_ka"),
    ("n_h", "dimensionless: V_output = (1 + n_h) * V_input"),
    (
        "signs",
        "bus p: + into the grid; line p_from/p_to: from that end into the line; pfc p: output -> input",
    ),
];

/// The `"bases"` object of the command line's documents.
#[derive(Serialize)]
struct BasesDoc {
    power_mw: f64,
    voltage_kv: f64,
    configuration: &'static str,
}

impl From<&Bases> for BasesDoc {
    fn from(b: &Bases) -> Self {
        BasesDoc {
            power_mw: b.power_mw,
            voltage_kv: b.voltage_kv,
            configuration: b.configuration.keyword(),
        }
    }
}

/// The `"units"` object: [`UNITS`] in order.
struct UnitsDoc;

impl Serialize for UnitsDoc {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(UNITS.iter().copied())
    }
}

#[derive(Serialize)]
struct SuccessDoc<'a, P: Serialize> {
    #[serde(flatten)]
    pf: P,
    exit_status: u8,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<&'a str>,
    bases: BasesDoc,
    units: UnitsDoc,
}

#[derive(Serialize)]
struct IterateBus<'a> {
    id: &'a str,
    v_pu: Option<f64>,
}

#[derive(Serialize)]
struct IteratePfc<'a> {
    id: &'a str,
    n_h: Option<f64>,
}

#[derive(Serialize)]
struct LastIterate<'a> {
    buses: Vec<IterateBus<'a>>,
    pfcs: Vec<IteratePfc<'a>>,
}

#[derive(Serialize)]
struct FailureDoc<'a> {
    case: &'a str,
    converged: bool,
    exit_status: u8,
    error: &'a str,
    iterations: usize,
    max_mismatch_pu: Option<f64>,
    mismatch_history_pu: Vec<Option<f64>>,
    worst_equation: Option<&'a str>,
    last_iterate: LastIterate<'a>,
    bases: BasesDoc,
    units: UnitsDoc,
}

#[derive(Serialize)]
struct ErrorDoc<'a> {
    error: &'a str,
    exit_status: u8,
}

fn pretty<T: Serialize>(doc: &T) -> String {
    // Plain structs of strings and numbers always serialize (a non-finite number becomes null).
    serde_json::to_string_pretty(doc).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

/// The JSON document of a solved power flow (exit status 0): every field of [`PowerFlow`], plus
/// `"exit_status": 0`, the `"bases"` (`power_mw`, `voltage_kv`, `configuration`) and a `"units"`
/// object that explains the key suffixes.
pub fn render_json_document(pf: &PowerFlow, bases: &Bases) -> String {
    render_json_document_with(pf, bases, 0, None)
}

/// As [`render_json_document`], with the process's exit status and, when the run ends with an
/// error although the power flow solved (exit 4: a violation with `--fail-on-violation`), the
/// `"error"` message after `"exit_status"`.
pub fn render_json_document_with(
    pf: &PowerFlow,
    bases: &Bases,
    exit_status: u8,
    error: Option<&str>,
) -> String {
    pretty(&success_doc(pf, bases, exit_status, error))
}

/// The document of [`render_json_document_with`] and [`write_json_document_with`], with the
/// power flow's fields as `pf` serializes them.
fn success_doc<'a, P: Serialize>(
    pf: P,
    bases: &Bases,
    exit_status: u8,
    error: Option<&'a str>,
) -> SuccessDoc<'a, P> {
    SuccessDoc {
        pf,
        exit_status,
        error,
        bases: bases.into(),
        units: UnitsDoc,
    }
}

/// As [`render_json_document_with`], written into `out` as it is rendered, byte for byte the same
/// document (no final newline), without holding it whole in memory: the command line streams a
/// large grid's results this way. The serializer makes many small writes: give it a buffered
/// `out` (a [`std::io::BufWriter`]) when it is a file or a stream; nothing is flushed here.
///
/// With at least [`PARALLEL_ROWS`] buses and lines and two threads available, the rows of the
/// `buses` and `lines` arrays are rendered on two threads, in alternate chunks (see
/// `write_rows_on_two_threads`; the skeleton of the document — every other field — is
/// rendered with the two arrays empty and cut where they go).
pub fn write_json_document_with(
    out: impl std::io::Write,
    pf: &PowerFlow,
    bases: &Bases,
    exit_status: u8,
    error: Option<&str>,
) -> std::io::Result<()> {
    let two_threads = std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2);
    let parallel_rows = if two_threads { PARALLEL_ROWS } else { usize::MAX };
    write_document(out, pf, bases, exit_status, error, parallel_rows, CHUNK_ROWS)
}

/// [`write_json_document_with`], on two threads from `parallel_rows` buses and lines on.
fn write_document(
    mut out: impl std::io::Write,
    pf: &PowerFlow,
    bases: &Bases,
    exit_status: u8,
    error: Option<&str>,
    parallel_rows: usize,
    chunk_rows: usize,
) -> std::io::Result<()> {
    if pf.buses.len() + pf.lines.len() < parallel_rows {
        return serde_json::to_writer_pretty(out, &success_doc(pf, bases, exit_status, error))
            .map_err(std::io::Error::from);
    }
    let none: [(); 0] = [];
    let fields = PowerFlowFields {
        pf,
        buses: none,
        lines: none,
    };
    let skeleton = pretty(&success_doc(fields, bases, exit_status, error));
    // The empty arrays stand as top-level keys (a string value cannot hold them: its quotes are
    // escaped).
    let cut = |text: &str, key: &str| -> std::io::Result<(usize, usize)> {
        let empty = format!("\n  \"{key}\": []");
        let at = text
            .find(&empty)
            .ok_or_else(|| std::io::Error::other(format!("the document has no {key} array")))?;
        Ok((at, at + empty.len()))
    };
    let (b0, b1) = cut(&skeleton, "buses")?;
    let (l0, l1) = cut(&skeleton[b1..], "lines")?;
    let skeleton = skeleton.as_bytes();
    out.write_all(&skeleton[..b0])?;
    write_array(&mut out, "buses", &pf.buses, chunk_rows)?;
    out.write_all(&skeleton[b1..b1 + l0])?;
    write_array(&mut out, "lines", &pf.lines, chunk_rows)?;
    out.write_all(&skeleton[b1 + l1..])
}

/// The top-level array `key` of `rows` as the pretty printer writes it, on two threads.
fn write_array<T: Tabled + Sync>(
    out: &mut impl std::io::Write,
    key: &str,
    rows: &[T],
    chunk_rows: usize,
) -> std::io::Result<()> {
    write!(out, "\n  \"{key}\": [")?;
    write_rows_on_two_threads(out, rows, chunk_rows)?;
    out.write_all(if rows.is_empty() { b"]" } else { b"\n  ]" })
}

/// Rows a thread renders at a time when [`write_json_document_with`] renders on two threads.
const CHUNK_ROWS: usize = 2048;

/// [`write_rows`] of all `rows` on two threads: in chunks of `chunk_rows`, the even ones
/// streamed into `out` here, the odd ones rendered meanwhile by a second thread into one of two
/// buffers that go back and forth, and written in their turn. At most two chunks are held.
fn write_rows_on_two_threads<T: Tabled + Sync>(
    out: &mut impl std::io::Write,
    rows: &[T],
    chunk_rows: usize,
) -> std::io::Result<()> {
    let chunks: Vec<&[T]> = rows.chunks(chunk_rows.max(1)).collect();
    if chunks.len() < 2 {
        return write_rows(out, rows, true);
    }
    let chunks = &chunks;
    std::thread::scope(|scope| {
        let (done, rendered) = std::sync::mpsc::sync_channel::<std::io::Result<Vec<u8>>>(1);
        let (give_back, returned) = std::sync::mpsc::channel::<Vec<u8>>();
        scope.spawn(move || {
            for chunk in chunks.iter().skip(1).step_by(2) {
                let mut buf = returned.try_recv().unwrap_or_default();
                buf.clear();
                let result = write_rows(&mut buf, chunk, false).map(|()| buf);
                if done.send(result).is_err() {
                    // The writer stopped (an output error): nothing more is wanted.
                    break;
                }
            }
        });
        for (k, chunk) in chunks.iter().enumerate() {
            if k % 2 == 0 {
                write_rows(out, chunk, k == 0)?;
            } else {
                let buf = rendered
                    .recv()
                    .map_err(|_| std::io::Error::other("the JSON thread stopped"))??;
                out.write_all(&buf)?;
                let _ = give_back.send(buf);
            }
        }
        Ok(())
    })
}

/// The fewest buses and lines for which [`write_json_document_with`] renders on two threads.
pub const PARALLEL_ROWS: usize = 20_000;

/// The elements of a top-level array as the pretty printer writes them (each on a new line,
/// indented two levels, its fields three), `first` when none precedes them.
fn write_rows<T: Tabled>(out: &mut impl std::io::Write, rows: &[T], first: bool) -> std::io::Result<()> {
    let objects = JsonObjects::new(T::columns(), 2);
    for (k, row) in rows.iter().enumerate() {
        out.write_all(if first && k == 0 { b"\n    " } else { b",\n    " })?;
        objects.write(out, row)?;
    }
    Ok(())
}

/// The JSON document of a failed solve (exit status 3): `"converged": false`, the `"error"`
/// message, `"iterations"`, `"max_mismatch_pu"` (the last finite one, or null),
/// `"mismatch_history_pu"` (non-finite entries as null), `"worst_equation"` and `"last_iterate"`
/// (`buses`: id and `v_pu`; `pfcs`: id and `n_h`; non-finite values as null), and the bases.
pub fn render_failure_document(case: &str, bases: &Bases, failure: &SolveFailure) -> String {
    let finite = |x: f64| x.is_finite().then_some(x);
    let history: Vec<Option<f64>> = failure.mismatch_history_pu.iter().map(|&m| finite(m)).collect();
    pretty(&FailureDoc {
        case,
        converged: false,
        exit_status: 3,
        error: &failure.message,
        iterations: failure.iterations,
        max_mismatch_pu: history.iter().rev().find_map(|m| *m),
        mismatch_history_pu: history,
        worst_equation: failure.worst_equation.as_deref(),
        last_iterate: LastIterate {
            buses: failure
                .last_iterate_buses
                .iter()
                .map(|b| IterateBus {
                    id: &b.id,
                    v_pu: finite(b.v_pu),
                })
                .collect(),
            pfcs: failure
                .last_iterate_pfcs
                .iter()
                .map(|p| IteratePfc {
                    id: &p.id,
                    n_h: finite(p.n_h),
                })
                .collect(),
        },
        bases: bases.into(),
        units: UnitsDoc,
    })
}

/// The JSON document of an error that is not a failed solve: `{"error": message, "exit_status":
/// status}` (exit status 1: the case is unreadable or invalid; 2: bad usage).
pub fn render_error_document(message: &str, exit_status: u8) -> String {
    pretty(&ErrorDoc {
        error: message,
        exit_status,
    })
}

/// A study result as one JSON document with an `"exit_status"` field.
pub fn with_exit_status(result: &impl Serialize, status: u8) -> String {
    with_exit_status_and_error(result, status, None)
}

/// As [`with_exit_status`], with an `"error"` message when the run ends with one (a failed base
/// case, steps that failed, violations with `--fail-on-violation`).
pub fn with_exit_status_and_error(result: &impl Serialize, status: u8, error: Option<&str>) -> String {
    let mut v = serde_json::to_value(result).unwrap_or_default();
    if let Some(m) = v.as_object_mut() {
        m.insert("exit_status".into(), status.into());
        if let Some(error) = error {
            m.insert("error".into(), error.into());
        }
    }
    serde_json::to_string_pretty(&v).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{generate, parse_case, GenerateOptions, SolveOptions};

    /// The document rendered on two threads is the one rendered on one, byte for byte: with more
    /// lines than buses and fewer, with no line and with no bus.
    #[test]
    fn the_two_thread_document_is_the_one_thread_document() {
        let dcs3 = parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3").unwrap();
        let meshed = generate(&GenerateOptions::new(200, 1).with_pfcs(4)).unwrap();
        let mut cases = Vec::new();
        for grid in [&dcs3, &meshed] {
            let pf = grid.solve(&SolveOptions::default()).unwrap();
            let mut no_lines = pf.clone();
            no_lines.lines.clear();
            let mut no_buses = pf.clone();
            no_buses.buses.clear();
            let mut few_lines = pf.clone();
            few_lines.lines.truncate(3);
            // Ids to escape, numbers JSON has no literal for, absent values, whole numbers.
            let mut odd = pf.clone();
            odd.buses[0].id = "a \"quoted\"\tbus\\ \u{1} é".into();
            odd.buses[0].v_pu = f64::NAN;
            odd.buses[0].p_mw = f64::NEG_INFINITY;
            odd.buses[0].p_pu = 1.0;
            odd.buses[0].island = None;
            odd.buses[0].in_service = false;
            odd.lines[0].from = "\n".into();
            odd.lines[0].loading_percent = None;
            odd.lines[0].i_ka = -0.0;
            odd.lines[0].p_from_pu = 1e300;
            cases.extend([pf, no_lines, no_buses, few_lines, odd]);
        }
        for pf in &cases {
            for (status, error) in [(0, None), (4, Some("a \"quoted\" message"))] {
                let one = render_json_document_with(pf, &dcs3.bases(), status, error);
                for chunk_rows in [1, 3, 7, CHUNK_ROWS] {
                    let mut two = Vec::new();
                    write_document(&mut two, pf, &dcs3.bases(), status, error, 0, chunk_rows).unwrap();
                    assert_eq!(
                        String::from_utf8(two).unwrap(),
                        one,
                        "{} buses, {} lines, chunks of {chunk_rows}",
                        pf.buses.len(),
                        pf.lines.len()
                    );
                }
            }
        }
    }
}
