//! `hvdcflow generate`: a realistic meshed test grid, written as a TOML case (and with
//! `--output-dir` as a folder of CSV tables).

use hvdcflow::{generate, to_toml, GenerateOptions};

use crate::args::Generate;
use crate::exit::{Failure, Outcome};
use crate::output::{shown, write_dir, Sink};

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
    if let Some(dir) = &a.output_dir {
        let files = hvdcflow::io::folder::to_case_folder(&grid);
        write_dir(dir, &files).map_err(|e| e.failure(dir, e.file))?;
        sink.info(&format!(
            "wrote the case as {} CSV tables to {}",
            files.len(),
            shown(dir)
        ));
    }
    // With --output-dir and no -o the case is in the folder only.
    if a.output_dir.is_none() || a.output.is_some() {
        sink.emit(&toml)?;
    }
    Ok(Outcome::Done)
}
