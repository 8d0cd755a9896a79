//! `hvdcflow generate`: a realistic meshed test grid, written as a TOML case.

use hvdcflow::{generate, to_toml, GenerateOptions};

use crate::args::Generate;
use crate::exit::{Failure, Outcome};
use crate::output::Sink;

pub fn run(a: &Generate, sink: &Sink) -> Result<Outcome, Failure> {
    let grid = generate(&GenerateOptions::new(a.buses, a.seed).with_pfcs(a.pfcs))
        .map_err(|e| Failure::usage(format!("generate: {e}")))?;
    sink.info(&format!(
        "generated {} buses, {} lines, {} PFCs (seed {})",
        grid.buses().len(),
        grid.lines().len(),
        grid.pfcs().len(),
        a.seed
    ));
    sink.emit(&to_toml(&grid))?;
    Ok(Outcome::Done)
}
