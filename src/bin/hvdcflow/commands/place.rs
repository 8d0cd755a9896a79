//! `hvdcflow place`: every line end ranked as a PFC location.

use hvdcflow::render::json::with_exit_status;
use hvdcflow::studies::place::place_with_progress;
use hvdcflow::studies::PlaceError;
use hvdcflow::{load_case, PlaceOptions, SolveOptions};

use crate::args::{OutputFormat, Place};
use crate::exit::{Failure, Kind, Outcome};
use crate::output::{case_name, Sink};

pub fn run(a: &Place, sink: &Sink) -> Result<Outcome, Failure> {
    let format = a.out.format(false);
    let grid = load_case(&a.case).map_err(Failure::invalid)?;
    let options = PlaceOptions {
        shift_mw: a.shift_mw,
        lines: None,
    };
    // Two candidates (the line's ends) per line in service; the callback gives the number done.
    let total = 2 * grid.lines().iter().filter(|l| l.in_service).count();
    let bar = crate::progress::bar(total, a.out.quiet, "candidates");
    let placed = place_with_progress(&grid, &options, &SolveOptions::default(), &|done| {
        bar.set_position(done as u64)
    });
    bar.finish_and_clear();
    let r = placed.map_err(|e| match e {
        PlaceError::Base(_) => Failure::new(Kind::SolveFailed, format!("{}: place: {e}", case_name(&a.case))),
        e => Failure::usage(format!("place: {e}")),
    })?;
    sink.emit(&match format {
        Some(OutputFormat::Json) => with_exit_status(&r, Outcome::Done.status()),
        Some(OutputFormat::Csv) => r.to_csv(),
        _ => r.to_table(),
    })?;
    Ok(Outcome::Done)
}
