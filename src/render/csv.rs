//! CSV: the plain per-table CSV files of a result
//! ([`CsvTable`], [`csv_table`]; one header row, the same fields in every row) and the older
//! sectioned CSV ([`render_csv`]), all from the column lists of [`crate::render::report`].

use crate::render::columns::{csv_header, csv_row, csv_rows, Column, Value};
use crate::render::report::{BUSES, DCDCS, ISLANDS, LINES, PFCS, VIOLATIONS};
use crate::solution::{PowerFlow, SolveFailure};
use crate::units::Bases;

/// The one CSV quoting function, owned by [`crate::io::csv`] (a case folder writes CSV too).
pub use crate::io::csv::field;

/// The summary row of a result: the case, its convergence and losses, the bases, and the error of
/// a failed solve.
pub struct Summary<'a> {
    /// Case name.
    pub case: &'a str,
    /// The bases.
    pub bases: &'a Bases,
    /// The solved power flow, or `None` after a failure.
    pub pf: Option<&'a PowerFlow>,
    /// The failure, or `None` after a solve.
    pub failure: Option<&'a SolveFailure>,
}

/// The columns of `summary.csv` (and of the sectioned CSV's `total` section, its first eight).
pub fn summary_columns<'a>() -> [Column<Summary<'a>>; 12] {
    [
        Column::text("case", "", |s| Value::Text(s.case)),
        Column::text("converged", "", |s| {
            Value::Bool(s.pf.is_some_and(|p| p.converged))
        }),
        Column::num("iterations", "", 0, |s| {
            Value::Int(
                s.pf.map(|p| p.iterations)
                    .or(s.failure.map(|f| f.iterations))
                    .unwrap_or(0),
            )
        }),
        Column::num("max_mismatch_pu", "", 0, |s| match (s.pf, s.failure) {
            (Some(p), _) => Value::Num(p.max_mismatch_pu),
            (None, Some(f)) => Value::opt(
                f.mismatch_history_pu
                    .iter()
                    .rev()
                    .copied()
                    .find(|m| m.is_finite()),
            ),
            (None, None) => Value::None,
        }),
        Column::num("losses_pu", "", 0, |s| Value::opt(s.pf.map(|p| p.losses_pu))),
        Column::num("losses_mw", "", 0, |s| Value::opt(s.pf.map(|p| p.losses_mw))),
        Column::num("shunt_losses_pu", "", 0, |s| {
            Value::opt(s.pf.map(|p| p.shunt_losses_pu))
        }),
        Column::num("shunt_losses_mw", "", 0, |s| {
            Value::opt(s.pf.map(|p| p.shunt_losses_mw))
        }),
        Column::num("base_power_mw", "", 0, |s| Value::Num(s.bases.power_mw)),
        Column::num("base_voltage_kv", "", 0, |s| Value::Num(s.bases.voltage_kv)),
        Column::text("configuration", "", |s| {
            Value::Text(s.bases.configuration.keyword())
        }),
        Column::text("error", "", |s| {
            Value::opt_text(s.failure.map(|f| f.message.as_str()))
        }),
    ]
}

/// One plain CSV table of a result.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CsvTable {
    /// `buses.csv`.
    Buses,
    /// `lines.csv`.
    Lines,
    /// `pfcs.csv`.
    Pfcs,
    /// `dcdcs.csv`.
    Dcdcs,
    /// `islands.csv`.
    Islands,
    /// `violations.csv`.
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

    /// Its file name: `buses.csv`, `lines.csv`, `pfcs.csv`, `dcdcs.csv`, `islands.csv`,
    /// `violations.csv`, `summary.csv`.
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

    /// Its header row, without the line end (from its column list).
    pub fn header(self) -> String {
        match self {
            CsvTable::Buses => csv_header(&BUSES),
            CsvTable::Lines => csv_header(&LINES),
            CsvTable::Pfcs => csv_header(&PFCS),
            CsvTable::Dcdcs => csv_header(&DCDCS),
            CsvTable::Islands => csv_header(&ISLANDS),
            CsvTable::Violations => csv_header(&VIOLATIONS),
            CsvTable::Summary => csv_header(&summary_columns()),
        }
    }
}

/// One plain CSV table of a solved power flow: one header row ([`CsvTable::header`]) and one row
/// per element, ids verbatim (quoted only when they hold a comma, a quote or a line end), numbers
/// at full precision, an absent value as an empty field.
pub fn csv_table(pf: &PowerFlow, bases: &Bases, table: CsvTable) -> String {
    let mut out = String::with_capacity(64 * (pf.buses.len() + pf.lines.len() + 2));
    match table {
        CsvTable::Buses => csv_rows(&BUSES, &pf.buses, &mut out),
        CsvTable::Lines => csv_rows(&LINES, &pf.lines, &mut out),
        CsvTable::Pfcs => csv_rows(&PFCS, &pf.pfcs, &mut out),
        CsvTable::Dcdcs => csv_rows(&DCDCS, &pf.dcdcs, &mut out),
        CsvTable::Islands => csv_rows(&ISLANDS, &pf.islands, &mut out),
        CsvTable::Violations => csv_rows(&VIOLATIONS, &pf.violations, &mut out),
        CsvTable::Summary => summary(
            &Summary {
                case: &pf.case,
                bases,
                pf: Some(pf),
                failure: None,
            },
            &mut out,
        ),
    }
    out
}

/// The summary table: its header and one row.
fn summary(s: &Summary<'_>, out: &mut String) {
    let columns = summary_columns();
    out.push_str(&csv_header(&columns));
    out.push('\n');
    out.push_str(&csv_row(&columns, s));
    out.push('\n');
}

/// One plain CSV table after a failed solve: the element tables have their header only, and the
/// summary has one row with `converged = false`, the iterations, the last finite mismatch and the
/// error message (the losses are empty).
pub fn csv_failure_table(case: &str, bases: &Bases, failure: &SolveFailure, table: CsvTable) -> String {
    let mut out = String::new();
    match table {
        CsvTable::Summary => summary(
            &Summary {
                case,
                bases,
                pf: None,
                failure: Some(failure),
            },
            &mut out,
        ),
        t => {
            out.push_str(&t.header());
            out.push('\n');
        }
    }
    out
}

/// The sectioned CSV (`--table all`): four sections (`bus`, `line`, `pfc`, `total`), each a header
/// row and data rows whose first column names the section, separated by a blank line. The columns
/// are the first ones of `buses.csv` (6), `lines.csv` (11), `pfcs.csv` (13) and `summary.csv` (8).
pub fn render_csv(pf: &PowerFlow) -> String {
    fn section<R>(out: &mut String, name: &str, columns: &[Column<R>], n: usize, rows: &[R]) {
        let keyed: Vec<&Column<R>> = columns.iter().filter(|c| !c.key.is_empty()).take(n).collect();
        out.push_str("section,");
        out.push_str(&keyed.iter().map(|c| c.key).collect::<Vec<_>>().join(","));
        out.push('\n');
        for r in rows {
            out.push_str(name);
            for c in &keyed {
                out.push(',');
                out.push_str(&(c.value)(r).csv());
            }
            out.push('\n');
        }
        out.push('\n');
    }
    let mut out = String::new();
    section(&mut out, "bus", &BUSES, 6, &pf.buses);
    section(&mut out, "line", &LINES, 11, &pf.lines);
    section(&mut out, "pfc", &PFCS, 13, &pf.pfcs);
    let bases = Bases {
        power_mw: 0.0,
        voltage_kv: 0.0,
        configuration: crate::units::Configuration::Bipolar,
    };
    let total = Summary {
        case: &pf.case,
        bases: &bases,
        pf: Some(pf),
        failure: None,
    };
    section(
        &mut out,
        "total",
        &summary_columns(),
        8,
        std::slice::from_ref(&total),
    );
    out.pop(); // no blank line at the very end
    out
}
