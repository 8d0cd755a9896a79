//! `hvdcflow import-matacdc`: a MATACDC DC case written as a TOML case.

use hvdcflow::{load_matacdc, to_toml, ImportOptions};

use crate::args::ImportMatacdc;
use crate::exit::{Failure, Outcome};
use crate::output::{case_name, Sink};

pub fn run(a: &ImportMatacdc, sink: &Sink) -> Result<Outcome, Failure> {
    let imported = load_matacdc(
        &a.case,
        &ImportOptions {
            converter_losses: a.converter_losses,
        },
    )
    .map_err(Failure::invalid)?;
    for w in &imported.warnings {
        sink.info(&format!("warning: {}: {w}", case_name(&a.case)));
    }
    sink.emit(&to_toml(&imported.grid))?;
    Ok(Outcome::Done)
}
