//! `hvdcflow generate`: a realistic meshed test grid, written as a TOML case.

use hvdcflow::{generate, to_toml, GenerateOptions};

use crate::args::Generate;
use crate::exit::{Failure, Outcome};
use crate::output::Sink;

pub fn run(a: &Generate, sink: &Sink) -> Result<Outcome, Failure> {
    let phase = crate::progress::spinner(a.quiet, "generating the grid");
    let grid = generate(&GenerateOptions::new(a.buses, a.seed).with_pfcs(a.pfcs))
        .map_err(|e| Failure::usage(format!("generate: {e}")))?;
    phase.set_message("writing the case");
    let toml = to_toml(&grid);
    phase.finish_and_clear();
    sink.info(&format!(
        "generated {} buses, {} lines, {} PFCs (seed {})",
        grid.buses().len(),
        grid.lines().len(),
        grid.pfcs().len(),
        a.seed
    ));
    sink.emit(&toml)?;
    Ok(Outcome::Done)
}
