//! `hvdcflow solve`: one power flow, printed as text tables, JSON or one CSV table, and with
//! `--output-dir` every CSV table in a file.

use hvdcflow::error::esc;
use hvdcflow::render::csv::{csv_failure_table, csv_table, CsvTable};
use hvdcflow::render::json::{render_failure_document, write_json_document_with};
use hvdcflow::render::{render, render_table, Format};
use hvdcflow::{load_case, solve_diagnosed};

use crate::args::{OutputFormat, Solve, TableArg};
use crate::exit::{Failure, Outcome};
use crate::output::{case_name, report, shown, write_dir, Sink};

pub fn run(a: &Solve, sink: &Sink) -> Result<Outcome, Failure> {
    // With --output-dir alone the tables go to files and standard output stays empty.
    let format = a.out.format(a.output_dir.is_some());
    if a.table.is_some() && format != Some(OutputFormat::Csv) {
        return Err(Failure::usage("--table needs --format csv"));
    }
    let phase = crate::progress::spinner(a.out.quiet, "reading and validating the case");
    let mut grid = load_case(&a.case).map_err(Failure::invalid)?;
    for ov in &a.pfc {
        grid = grid
            .with_override(ov)
            .map_err(|e| Failure::usage(format!("--pfc {}: {e}", esc(&ov.to_string()))))?;
    }
    let bases = grid.bases();
    phase.set_message("solving");
    let solved = solve_diagnosed(&grid, &a.solve.options());
    phase.set_message("writing the results");
    match solved {
        Ok(pf) => {
            if let Some(dir) = &a.output_dir {
                phase.suspend(|| write_tables(dir, sink, |t| csv_table(&pf, &bases, t)))?;
            }
            let violations = pf.violations.len();
            let (outcome, error) = if a.solve.fail_on_violation && violations > 0 {
                let message = format!(
                    "{}: {violations} violation(s) of limits (--fail-on-violation)",
                    case_name(&a.case)
                );
                (Outcome::Violation, Some(message))
            } else {
                (Outcome::Done, None)
            };
            let text = format.and_then(|format| match format {
                OutputFormat::Table => Some(render_table(&pf)),
                // Streamed below, not held whole.
                OutputFormat::Json => None,
                OutputFormat::Csv => Some(match a.table.unwrap_or(TableArg::Buses) {
                    TableArg::All => render(&pf, Format::Csv),
                    t => csv_table(&pf, &bases, csv_kind(t)),
                }),
            });
            // Cleared before the output, so that the bar's line never mixes with it.
            phase.finish_and_clear();
            if let Some(text) = text {
                sink.emit(&text)?;
            } else if format == Some(OutputFormat::Json) {
                sink.emit_with(|out| {
                    write_json_document_with(out, &pf, &bases, outcome.status(), error.as_deref())
                })?;
            }
            if let Some(message) = error {
                report(&format!("error: {message}"));
            }
            // The process ends next: its memory goes back to the system whole, without a walk
            // through every string of the grid and the report (a tenth of a large case's run).
            std::mem::forget(pf);
            std::mem::forget(grid);
            Ok(outcome)
        }
        Err(failure) => {
            phase.finish_and_clear();
            report(&format!("error: {}: {}", case_name(&a.case), failure.message));
            if let Some(dir) = &a.output_dir {
                write_tables(dir, sink, |t| csv_failure_table(grid.name(), &bases, &failure, t))?;
            }
            // Only the JSON document describes a failed solve on standard output.
            if format == Some(OutputFormat::Json) {
                sink.emit(&render_failure_document(grid.name(), &bases, &failure))?;
            }
            Ok(Outcome::SolveFailed)
        }
    }
}

fn csv_kind(t: TableArg) -> CsvTable {
    match t {
        TableArg::Buses | TableArg::All => CsvTable::Buses,
        TableArg::Lines => CsvTable::Lines,
        TableArg::Pfcs => CsvTable::Pfcs,
        TableArg::Dcdcs => CsvTable::Dcdcs,
        TableArg::Islands => CsvTable::Islands,
        TableArg::Violations => CsvTable::Violations,
        TableArg::Summary => CsvTable::Summary,
    }
}

/// Writes every CSV table, rendered by `table`, to its file in `dir`.
fn write_tables(
    dir: &std::path::Path,
    sink: &Sink,
    table: impl Fn(CsvTable) -> String,
) -> Result<(), Failure> {
    let files: Vec<(&'static str, String)> =
        CsvTable::ALL.iter().map(|&t| (t.file_name(), table(t))).collect();
    write_dir(dir, &files).map_err(|e| e.failure(dir, Some(e.file.unwrap_or("the directory"))))?;
    sink.info(&format!("wrote {} tables to {}", files.len(), shown(dir)));
    Ok(())
}
