//! `hvdcflow export-matacdc`: a case written as a MATACDC DC case.

use hvdcflow::{export_matacdc, load_case, ExportOptions};

use crate::args::ExportMatacdc;
use crate::exit::{Failure, Outcome};
use crate::output::{case_name, Sink};

pub fn run(a: &ExportMatacdc, sink: &Sink) -> Result<Outcome, Failure> {
    let grid = load_case(&a.case).map_err(Failure::invalid)?;
    let exported = export_matacdc(&grid, &ExportOptions { pfc: a.pfc.into() })
        .map_err(|e| Failure::invalid(format!("{}: {e}", case_name(&a.case))))?;
    for w in &exported.warnings {
        sink.info(&format!("warning: {}: {w}", case_name(&a.case)));
    }
    sink.emit(&exported.text)?;
    Ok(Outcome::Done)
}
