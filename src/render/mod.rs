//! Renderers of a [`PowerFlow`]: an aligned text table, JSON and CSV. They return strings; printing
//! is the binary's business.
//!
//! - [`render`] gives the classic forms: a text table, the bare JSON of a [`PowerFlow`], and the
//!   sectioned CSV (several tables with their own headers, separated by blank lines).
//! - [`render_json_document`], [`render_failure_document`] and [`render_error_document`] give the
//!   command line's JSON documents, one per exit status, each with an `"exit_status"`.
//! - [`csv_table`] gives one plain CSV table (one header row, the same number of fields in every
//!   row), as `--format csv` and `--output-dir` write them: [`CsvTable`] names the tables.

use std::fmt::Write;

use serde::Serialize;

use crate::error::SolveError;
use crate::solution::{PowerFlow, SolveFailure};
use crate::units::Bases;

/// Output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Aligned text tables with units in the headers.
    Table,
    /// One JSON document (interfaces.md §3).
    Json,
    /// CSV sections (buses, lines, pfcs, totals), each with a header row, separated by blank lines.
    /// For one plain table per output, see [`csv_table`].
    Csv,
}

/// Renders a solved power flow in the chosen format.
pub fn render(pf: &PowerFlow, format: Format) -> String {
    match format {
        Format::Table => render_table(pf),
        Format::Json => render_json(pf),
        Format::Csv => render_csv(pf),
    }
}

/// Pretty-printed JSON of the whole result.
pub fn render_json(pf: &PowerFlow) -> String {
    // Serializing plain structs of numbers and strings cannot fail.
    serde_json::to_string_pretty(pf).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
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
        } => (Some(*iterations), Some(*max_mismatch_pu)),
        SolveError::NonFiniteResult { .. } | SolveError::RatingExceeded { .. } => (None, None),
    };
    let doc = Failure {
        case,
        converged: false,
        error: err.to_string(),
        iterations,
        max_mismatch_pu,
    };
    serde_json::to_string_pretty(&doc).unwrap_or_default()
}

/// Column alignment.
#[derive(Clone, Copy)]
enum Align {
    Left,
    Right,
}

/// A minimal aligned text table: a header row, a rule, and rows.
struct Table {
    headers: Vec<(&'static str, Align)>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn new(headers: &[(&'static str, Align)]) -> Self {
        Table {
            headers: headers.to_vec(),
            rows: Vec::new(),
        }
    }

    fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }

    fn write(&self, out: &mut String) {
        let mut widths: Vec<usize> = self.headers.iter().map(|(h, _)| h.chars().count()).collect();
        for r in &self.rows {
            for (w, c) in widths.iter_mut().zip(r) {
                *w = (*w).max(c.chars().count());
            }
        }
        let line = |cells: &mut dyn Iterator<Item = &str>, out: &mut String| {
            let mut s = String::new();
            for (k, c) in cells.enumerate() {
                let pad = widths[k].saturating_sub(c.chars().count());
                if k > 0 {
                    s.push_str("  ");
                }
                match self.headers[k].1 {
                    Align::Left => {
                        s.push_str(c);
                        s.extend(std::iter::repeat_n(' ', pad));
                    }
                    Align::Right => {
                        s.extend(std::iter::repeat_n(' ', pad));
                        s.push_str(c);
                    }
                }
            }
            out.push_str(s.trim_end());
            out.push('\n');
        };
        line(&mut self.headers.iter().map(|(h, _)| *h), out);
        let rule: Vec<String> = widths.iter().map(|&w| "-".repeat(w)).collect();
        line(&mut rule.iter().map(String::as_str), out);
        for r in &self.rows {
            line(&mut r.iter().map(String::as_str), out);
        }
    }
}

fn f(x: f64, decimals: usize) -> String {
    format!("{x:.decimals$}")
}

fn opt(x: Option<f64>, decimals: usize) -> String {
    x.map_or_else(|| "-".to_string(), |x| f(x, decimals))
}

/// Aligned text tables: buses, lines, PFCs and totals, units in the headers.
pub fn render_table(pf: &PowerFlow) -> String {
    use Align::{Left as L, Right as R};
    let mut out = String::new();
    let name = if pf.case.is_empty() { "case" } else { &pf.case };
    let _ = writeln!(
        out,
        "{name}: converged in {} Newton iterations, largest mismatch {:.1e} pu\n",
        pf.iterations, pf.max_mismatch_pu
    );
    out.push_str("Buses (P: net injection into the DC grid, + = generation)\n");
    let mut t = Table::new(&[
        ("bus", L),
        ("type", L),
        ("V (pu)", R),
        ("V (kV)", R),
        ("P (pu)", R),
        ("P (MW)", R),
    ]);
    for b in &pf.buses {
        t.row(vec![
            b.id.clone(),
            b.kind.to_string(),
            f(b.v_pu, 7),
            f(b.v_kv, 3),
            f(b.p_pu, 7),
            f(b.p_mw, 3),
        ]);
    }
    t.write(&mut out);
    out.push_str("\nLines (P from/to: power from that end's bus into the line; received at to = -P to)\n");
    let mut t = Table::new(&[
        ("line", L),
        ("from", L),
        ("to", L),
        ("P from (pu)", R),
        ("P to (pu)", R),
        ("P from (MW)", R),
        ("P to (MW)", R),
        ("loss (MW)", R),
        ("I (kA)", R),
        ("loading (%)", R),
    ]);
    for l in &pf.lines {
        t.row(vec![
            l.id.clone(),
            l.from.clone(),
            l.to.clone(),
            f(l.p_from_pu, 7),
            f(l.p_to_pu, 7),
            f(l.p_from_mw, 3),
            f(l.p_to_mw, 3),
            f(l.loss_mw, 4),
            f(l.i_ka, 4),
            opt(l.loading_percent, 1),
        ]);
    }
    t.write(&mut out);
    if !pf.pfcs.is_empty() {
        out.push_str(
            "\nPFCs (V_output = (1 + n_H) V_input; P: through the device, output -> input; converter: |dV I|)\n",
        );
        let mut t = Table::new(&[
            ("pfc", L),
            ("mode", L),
            ("input", L),
            ("output", L),
            ("n_H", R),
            ("dV (kV)", R),
            ("P (MW)", R),
            ("converter (MW)", R),
            ("line", L),
            ("at", L),
            ("target (pu|kA)", R),
            ("achieved (pu|kA)", R),
            ("limit", L),
        ]);
        for p in &pf.pfcs {
            t.row(vec![
                p.id.clone(),
                p.mode.to_string(),
                p.input.clone(),
                p.output.clone(),
                f(p.n_h, 7),
                f(p.dv_kv, 4),
                f(p.p_mw, 3),
                f(p.converter_mw, 4),
                p.line.clone().unwrap_or_else(|| "-".into()),
                p.at.clone().unwrap_or_else(|| "-".into()),
                opt(p.p_target_pu.or(p.i_target_ka), 7),
                opt(p.i_line_ka.or(p.p_line_pu), 7),
                match (p.in_service, p.at_limit) {
                    (false, _) => "out".to_string(),
                    (true, Some(l)) => format!("{} (target not met)", l.keyword()),
                    (true, None) => "-".to_string(),
                },
            ]);
        }
        t.write(&mut out);
    }
    if !pf.dcdcs.is_empty() {
        out.push_str(
            "\nDC/DC converters (V_output = ratio V_input in kV; P: through the device, input -> output)\n",
        );
        let mut t = Table::new(&[
            ("dcdc", L),
            ("mode", L),
            ("input", L),
            ("output", L),
            ("ratio", R),
            ("V in (kV)", R),
            ("V out (kV)", R),
            ("P (MW)", R),
            ("set-point (MW)", R),
            ("loading (%)", R),
        ]);
        for d in &pf.dcdcs {
            t.row(vec![
                d.id.clone(),
                if d.in_service {
                    d.mode.to_string()
                } else {
                    "out".to_string()
                },
                d.input.clone(),
                d.output.clone(),
                f(d.ratio, 7),
                f(d.v_in_kv, 3),
                f(d.v_out_kv, 3),
                f(d.p_mw, 3),
                opt(d.p_set_mw, 3),
                opt(d.loading_percent, 1),
            ]);
        }
        t.write(&mut out);
    }
    if pf.islands.len() > 1 {
        out.push_str("\nDC islands (joined by lines and PFCs; DC/DC converters join islands)\n");
        let mut t = Table::new(&[
            ("island", R),
            ("buses", R),
            ("base (kV)", R),
            ("losses (MW)", R),
            ("slack P (MW)", R),
            ("DC/DC in (MW)", R),
        ]);
        for i in &pf.islands {
            t.row(vec![
                i.island.to_string(),
                i.buses.to_string(),
                f(i.base_voltage_kv, 1),
                f(i.losses_mw, 4),
                f(i.slack_p_mw, 3),
                f(i.dcdc_in_mw, 3),
            ]);
        }
        t.write(&mut out);
    }
    if !pf.violations.is_empty() {
        out.push_str("\nViolations (quantities beyond their limits)\n");
        let mut t = Table::new(&[
            ("element", L),
            ("id", L),
            ("quantity", L),
            ("value", R),
            ("limit", R),
        ]);
        for v in &pf.violations {
            t.row(vec![
                v.element.to_string(),
                v.id.clone(),
                v.quantity.to_string(),
                f(v.value, 4),
                f(v.limit, 4),
            ]);
        }
        t.write(&mut out);
    }
    out.push_str("\nTotals\n");
    let mut t = Table::new(&[("quantity", L), ("pu", R), ("MW", R)]);
    t.row(vec![
        "line losses (series + shunt)".into(),
        f(pf.losses_pu, 7),
        f(pf.losses_mw, 4),
    ]);
    t.row(vec![
        "  of which shunt".into(),
        f(pf.shunt_losses_pu, 7),
        f(pf.shunt_losses_mw, 4),
    ]);
    let inj_mw: f64 = pf.buses.iter().map(|b| b.p_mw).sum();
    t.row(vec![
        "sum of bus injections".into(),
        f(pf.total_injection_pu(), 7),
        f(inj_mw, 4),
    ]);
    t.write(&mut out);
    out
}

/// Quotes a CSV field when needed (RFC 4180).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn num(x: f64) -> String {
    format!("{x}")
}

fn opt_num(x: Option<f64>) -> String {
    x.map(num).unwrap_or_default()
}

/// CSV: four sections (`bus`, `line`, `pfc`, `total`), each a header row and data rows whose first
/// column names the section, separated by a blank line. Numbers at full precision.
pub fn render_csv(pf: &PowerFlow) -> String {
    let mut out = String::new();
    let mut rows = |header: &str, rows: Vec<Vec<String>>| {
        out.push_str(header);
        out.push('\n');
        for r in rows {
            let cells: Vec<String> = r.iter().map(|c| csv_field(c)).collect();
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        out.push('\n');
    };
    rows(
        "section,id,type,v_pu,v_kv,p_pu,p_mw",
        pf.buses
            .iter()
            .map(|b| {
                vec![
                    "bus".into(),
                    b.id.clone(),
                    b.kind.to_string(),
                    num(b.v_pu),
                    num(b.v_kv),
                    num(b.p_pu),
                    num(b.p_mw),
                ]
            })
            .collect(),
    );
    rows(
        "section,id,from,to,p_from_pu,p_to_pu,p_from_mw,p_to_mw,loss_pu,loss_mw,i_ka,loading_percent",
        pf.lines
            .iter()
            .map(|l| {
                vec![
                    "line".into(),
                    l.id.clone(),
                    l.from.clone(),
                    l.to.clone(),
                    num(l.p_from_pu),
                    num(l.p_to_pu),
                    num(l.p_from_mw),
                    num(l.p_to_mw),
                    num(l.loss_pu),
                    num(l.loss_mw),
                    num(l.i_ka),
                    opt_num(l.loading_percent),
                ]
            })
            .collect(),
    );
    rows(
        "section,id,mode,input,output,n_h,dv_kv,p_pu,p_mw,converter_mw,line,at,p_target_pu,p_line_pu",
        pf.pfcs
            .iter()
            .map(|p| {
                vec![
                    "pfc".into(),
                    p.id.clone(),
                    p.mode.to_string(),
                    p.input.clone(),
                    p.output.clone(),
                    num(p.n_h),
                    num(p.dv_kv),
                    num(p.p_pu),
                    num(p.p_mw),
                    num(p.converter_mw),
                    p.line.clone().unwrap_or_default(),
                    p.at.clone().unwrap_or_default(),
                    opt_num(p.p_target_pu),
                    opt_num(p.p_line_pu),
                ]
            })
            .collect(),
    );
    rows(
        "section,case,converged,iterations,max_mismatch_pu,losses_pu,losses_mw,shunt_losses_pu,shunt_losses_mw",
        vec![vec![
            "total".into(),
            pf.case.clone(),
            pf.converged.to_string(),
            pf.iterations.to_string(),
            num(pf.max_mismatch_pu),
            num(pf.losses_pu),
            num(pf.losses_mw),
            num(pf.shunt_losses_pu),
            num(pf.shunt_losses_mw),
        ]],
    );
    out.pop(); // no blank line at the very end
    out
}

// ---------------------------------------------------------------------------------------------
// The command line's documents: JSON with an exit status, and plain CSV tables.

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
struct SuccessDoc<'a> {
    #[serde(flatten)]
    pf: &'a PowerFlow,
    exit_status: u8,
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
    pretty(&SuccessDoc {
        pf,
        exit_status: 0,
        bases: bases.into(),
        units: UnitsDoc,
    })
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

/// One plain CSV table of a result.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CsvTable {
    /// `buses.csv`: `id,type,v_pu,v_kv,p_pu,p_mw,island,in_service`.
    Buses,
    /// `lines.csv`: `id,from,to,p_from_pu,p_to_pu,p_from_mw,p_to_mw,loss_pu,loss_mw,i_ka,loading_percent`.
    Lines,
    /// `pfcs.csv`: `id,mode,input,output,n_h,dv_kv,p_pu,p_mw,converter_mw,line,at,p_target_pu,p_line_pu`.
    Pfcs,
    /// `dcdcs.csv`: `id,mode,input,output,ratio,v_in_kv,v_out_kv,p_mw,p_set_mw,loading_percent,in_service`.
    Dcdcs,
    /// `islands.csv`: `island,buses,base_voltage_kv,losses_mw,slack_p_mw,dcdc_in_mw`.
    Islands,
    /// `violations.csv`: `element,id,quantity,value,limit`.
    Violations,
    /// `summary.csv`: one row of case, convergence, losses, bases and error.
    Summary,
}

impl CsvTable {
    /// Every table, in the order they are written.
    pub const ALL: [CsvTable; 7] = [
        CsvTable::Buses,
        CsvTable::Lines,
        CsvTable::Pfcs,
        CsvTable::Dcdcs,
        CsvTable::Islands,
        CsvTable::Violations,
        CsvTable::Summary,
    ];

    /// Its file name: `buses.csv`, `lines.csv`, `pfcs.csv`, `violations.csv`, `summary.csv`.
    pub fn file_name(self) -> &'static str {
        match self {
            CsvTable::Buses => "buses.csv",
            CsvTable::Lines => "lines.csv",
            CsvTable::Pfcs => "pfcs.csv",
            CsvTable::Dcdcs => "dcdcs.csv",
            CsvTable::Islands => "islands.csv",
            CsvTable::Violations => "violations.csv",
            CsvTable::Summary => "summary.csv",
        }
    }

    /// Its header row, without the line end.
    pub fn header(self) -> &'static str {
        match self {
            CsvTable::Buses => "id,type,v_pu,v_kv,p_pu,p_mw,island,in_service",
            CsvTable::Lines => {
                "id,from,to,p_from_pu,p_to_pu,p_from_mw,p_to_mw,loss_pu,loss_mw,i_ka,loading_percent,in_service"
            }
            CsvTable::Pfcs => {
                "id,mode,input,output,n_h,dv_kv,p_pu,p_mw,converter_mw,line,at,p_target_pu,p_line_pu,\
                 i_target_ka,i_line_ka,target_met,at_limit,in_service"
            }
            CsvTable::Dcdcs => {
                "id,mode,input,output,ratio,v_in_kv,v_out_kv,p_mw,p_set_mw,loading_percent,target_met,at_limit,in_service"
            }
            CsvTable::Islands => "island,buses,base_voltage_kv,losses_mw,slack_p_mw,dcdc_in_mw",
            CsvTable::Violations => "element,id,quantity,value,limit",
            CsvTable::Summary => {
                "case,converged,iterations,max_mismatch_pu,losses_pu,losses_mw,shunt_losses_pu,\
                 shunt_losses_mw,base_power_mw,base_voltage_kv,configuration,error"
            }
        }
    }
}

/// The header and `rows` as CSV text, every field quoted when needed (RFC 4180), `\n` line ends.
fn csv_text(header: &str, rows: Vec<Vec<String>>) -> String {
    let mut out = String::with_capacity(64 * (rows.len() + 1));
    out.push_str(header);
    out.push('\n');
    for r in rows {
        let cells: Vec<String> = r.iter().map(|c| csv_field(c)).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// One plain CSV table of a solved power flow: one header row ([`CsvTable::header`]) and one row
/// per element, ids verbatim (quoted only when they hold a comma, a quote or a line end), numbers
/// at full precision, an absent value as an empty field.
pub fn csv_table(pf: &PowerFlow, bases: &Bases, table: CsvTable) -> String {
    let rows: Vec<Vec<String>> = match table {
        CsvTable::Buses => pf
            .buses
            .iter()
            .map(|b| {
                vec![
                    b.id.clone(),
                    b.kind.to_string(),
                    num(b.v_pu),
                    num(b.v_kv),
                    num(b.p_pu),
                    num(b.p_mw),
                    b.island.map(|k| k.to_string()).unwrap_or_default(),
                    b.in_service.to_string(),
                ]
            })
            .collect(),
        CsvTable::Lines => pf
            .lines
            .iter()
            .map(|l| {
                vec![
                    l.id.clone(),
                    l.from.clone(),
                    l.to.clone(),
                    num(l.p_from_pu),
                    num(l.p_to_pu),
                    num(l.p_from_mw),
                    num(l.p_to_mw),
                    num(l.loss_pu),
                    num(l.loss_mw),
                    num(l.i_ka),
                    opt_num(l.loading_percent),
                    l.in_service.to_string(),
                ]
            })
            .collect(),
        CsvTable::Pfcs => pf
            .pfcs
            .iter()
            .map(|p| {
                vec![
                    p.id.clone(),
                    p.mode.to_string(),
                    p.input.clone(),
                    p.output.clone(),
                    num(p.n_h),
                    num(p.dv_kv),
                    num(p.p_pu),
                    num(p.p_mw),
                    num(p.converter_mw),
                    p.line.clone().unwrap_or_default(),
                    p.at.clone().unwrap_or_default(),
                    opt_num(p.p_target_pu),
                    opt_num(p.p_line_pu),
                    opt_num(p.i_target_ka),
                    opt_num(p.i_line_ka),
                    p.target_met.map(|t| t.to_string()).unwrap_or_default(),
                    p.at_limit.map(|l| l.keyword()).unwrap_or_default().to_string(),
                    p.in_service.to_string(),
                ]
            })
            .collect(),
        CsvTable::Dcdcs => pf
            .dcdcs
            .iter()
            .map(|d| {
                vec![
                    d.id.clone(),
                    d.mode.to_string(),
                    d.input.clone(),
                    d.output.clone(),
                    num(d.ratio),
                    num(d.v_in_kv),
                    num(d.v_out_kv),
                    num(d.p_mw),
                    opt_num(d.p_set_mw),
                    opt_num(d.loading_percent),
                    d.target_met.map(|t| t.to_string()).unwrap_or_default(),
                    d.at_limit.map(|l| l.keyword()).unwrap_or_default().to_string(),
                    d.in_service.to_string(),
                ]
            })
            .collect(),
        CsvTable::Islands => pf
            .islands
            .iter()
            .map(|i| {
                vec![
                    i.island.to_string(),
                    i.buses.to_string(),
                    num(i.base_voltage_kv),
                    num(i.losses_mw),
                    num(i.slack_p_mw),
                    num(i.dcdc_in_mw),
                ]
            })
            .collect(),
        CsvTable::Violations => pf
            .violations
            .iter()
            .map(|v| {
                vec![
                    v.element.to_string(),
                    v.id.clone(),
                    v.quantity.to_string(),
                    num(v.value),
                    num(v.limit),
                ]
            })
            .collect(),
        CsvTable::Summary => vec![vec![
            pf.case.clone(),
            pf.converged.to_string(),
            pf.iterations.to_string(),
            num(pf.max_mismatch_pu),
            num(pf.losses_pu),
            num(pf.losses_mw),
            num(pf.shunt_losses_pu),
            num(pf.shunt_losses_mw),
            num(bases.power_mw),
            num(bases.voltage_kv),
            bases.configuration.keyword().to_string(),
            String::new(),
        ]],
    };
    csv_text(table.header(), rows)
}

/// One plain CSV table after a failed solve: the element tables have their header only, and the
/// summary has one row with `converged = false`, the iterations, the last finite mismatch and the
/// error message (the losses are empty).
pub fn csv_failure_table(case: &str, bases: &Bases, failure: &SolveFailure, table: CsvTable) -> String {
    let rows = match table {
        CsvTable::Summary => vec![vec![
            case.to_string(),
            "false".into(),
            failure.iterations.to_string(),
            failure
                .mismatch_history_pu
                .iter()
                .rev()
                .copied()
                .find(|m| m.is_finite())
                .map(num)
                .unwrap_or_default(),
            String::new(),
            String::new(),
            String::new(),
            String::new(),
            num(bases.power_mw),
            num(bases.voltage_kv),
            bases.configuration.keyword().to_string(),
            failure.message.clone(),
        ]],
        _ => Vec::new(),
    };
    csv_text(table.header(), rows)
}
