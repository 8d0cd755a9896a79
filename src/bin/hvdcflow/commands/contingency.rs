//! `hvdcflow contingency`: the N-1 screen.

use hvdcflow::error::esc;
use hvdcflow::render::json::with_exit_status;
use hvdcflow::{load_case, ContingencyOptions, SolveOptions};

use crate::args::{Contingency, OutputFormat};
use crate::exit::{Failure, Outcome};
use crate::output::{case_name, report, Sink};

pub fn run(a: &Contingency, sink: &Sink) -> Result<Outcome, Failure> {
    let format = a.out.format(false);
    let grid = load_case(&a.case).map_err(Failure::invalid)?;
    let r = hvdcflow::contingency(
        &grid,
        &ContingencyOptions {
            converters: a.converters,
        },
        &SolveOptions::default(),
    );
    // The outcomes of the outages are the result; only a base case that does not solve fails.
    let outcome = if r.base.converged {
        Outcome::Done
    } else {
        report(&format!(
            "error: {}: the base case does not solve: {}",
            case_name(&a.case),
            esc(r.base.error.as_deref().unwrap_or("failed"))
        ));
        Outcome::SolveFailed
    };
    sink.emit(&match format {
        Some(OutputFormat::Json) => with_exit_status(&r, outcome.status()),
        Some(OutputFormat::Csv) => r.to_csv(),
        _ => r.to_table(),
    })?;
    Ok(outcome)
}
