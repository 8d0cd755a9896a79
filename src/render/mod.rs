//! Rendering results: every table is described once ([`columns`], [`report`]), and the text
//! table ([`text`]), the CSV ([`csv`]) and the JSON ([`json`]) are rendered from that
//! description. The functions return strings; printing is the binary's business.
//!
//! - [`render`] gives the classic forms: a text table, the bare JSON of a [`PowerFlow`], and the
//!   sectioned CSV (several tables with their own headers, separated by blank lines).
//! - [`json::render_json_document`], [`json::render_failure_document`] and
//!   [`json::render_error_document`] give the command line's JSON documents, one per exit
//!   status, each with an `"exit_status"`.
//! - [`csv::csv_table`] gives one plain CSV table (one header row, the same number of fields in
//!   every row), as `--format csv` and `--output-dir` write them: [`csv::CsvTable`] names them.

pub mod columns;
pub mod csv;
pub mod json;
pub mod report;
pub mod text;

pub use csv::{csv_failure_table, csv_table, render_csv, CsvTable};
pub use json::{
    render_error_document, render_failure_document, render_failure_json, render_json, render_json_document,
    with_exit_status, UNITS,
};

use std::fmt::Write;

use crate::render::columns::Align;
use crate::render::report::{BUSES, DCDCS, ISLANDS, LINES, PFCS, VIOLATIONS};
use crate::render::text::{columns_table, table};
use crate::solution::PowerFlow;

/// Output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Aligned text tables with units in the headers.
    Table,
    /// One JSON document.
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

/// Aligned text tables: buses, lines, PFCs, DC/DC converters, islands (when more than one),
/// violations (when any) and totals, units in the headers.
pub fn render_table(pf: &PowerFlow) -> String {
    let mut out = String::new();
    let name = if pf.case.is_empty() { "case" } else { &pf.case };
    let _ = writeln!(
        out,
        "{name}: converged in {} Newton iterations, largest mismatch {:.1e} pu\n",
        pf.iterations, pf.max_mismatch_pu
    );
    out.push_str("Buses (P: net injection into the DC grid, + = generation)\n");
    columns_table(&BUSES, &pf.buses, &mut out);
    out.push_str("\nLines (P from/to: power from that end's bus into the line; received at to = -P to)\n");
    columns_table(&LINES, &pf.lines, &mut out);
    if !pf.pfcs.is_empty() {
        out.push_str(
            "\nPFCs (V_output = (1 + n_H) V_input; P: through the device, output -> input; converter: |dV I|)\n",
        );
        columns_table(&PFCS, &pf.pfcs, &mut out);
    }
    if !pf.dcdcs.is_empty() {
        out.push_str(
            "\nDC/DC converters (V_output = ratio V_input in kV; P: through the device, input -> output)\n",
        );
        columns_table(&DCDCS, &pf.dcdcs, &mut out);
    }
    if pf.islands.len() > 1 {
        out.push_str("\nDC islands (buses joined by lines and PFCs; a DC/DC converter links two islands)\n");
        columns_table(&ISLANDS, &pf.islands, &mut out);
    }
    if !pf.violations.is_empty() {
        out.push_str("\nViolations (quantities beyond their limits)\n");
        columns_table(&VIOLATIONS, &pf.violations, &mut out);
    }
    out.push_str("\nTotals\n");
    let inj_mw: f64 = pf.buses.iter().map(|b| b.p_mw).sum();
    let rows = vec![
        vec![
            "line losses (series + shunt)".to_string(),
            format!("{:.7}", pf.losses_pu),
            format!("{:.4}", pf.losses_mw),
        ],
        vec![
            "  of which shunt".to_string(),
            format!("{:.7}", pf.shunt_losses_pu),
            format!("{:.4}", pf.shunt_losses_mw),
        ],
        vec![
            "sum of bus injections".to_string(),
            format!("{:.7}", pf.total_injection_pu()),
            format!("{inj_mw:.4}"),
        ],
    ];
    table(
        &[
            ("quantity", Align::Left),
            ("pu", Align::Right),
            ("MW", Align::Right),
        ],
        &rows,
        &mut out,
    );
    out
}
