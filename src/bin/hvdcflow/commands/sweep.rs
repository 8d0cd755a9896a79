//! `hvdcflow sweep`: one PFC's set-point swept over a range, one solve per point (in parallel,
//! with a progress bar on standard error).

use hvdcflow::render::json::with_exit_status_and_error;
use hvdcflow::studies::{sweep_svg, sweep_with_progress};
use hvdcflow::{load_case, SolveOptions, SweepSpec};

use crate::args::{OutputFormat, Sweep};
use crate::exit::{Failure, Outcome};
use crate::output::{case_name, report, shown, write_dir, Sink};

pub fn run(a: &Sweep, sink: &Sink) -> Result<Outcome, Failure> {
    // --plot adds a file and keeps the standard output; --output-dir alone writes files only.
    let format = a.out.format(a.output_dir.is_some());
    let grid = load_case(&a.case).map_err(Failure::invalid)?;
    let spec = SweepSpec {
        pfc: a.pfc.clone(),
        quantity: a.quantity.into(),
        from: a.from,
        to: a.to,
        steps: a.steps,
    };
    let bar = crate::progress::bar(a.steps, a.out.quiet, "points");
    let result = sweep_with_progress(&grid, &spec, &SolveOptions::default(), &|k| bar.inc(k as u64))
        .map_err(|e| Failure::usage(format!("sweep: {e}")))?;
    bar.finish_and_clear();
    let failed = result.points.iter().filter(|p| !p.converged).count();
    let (outcome, error) = if failed > 0 {
        let message = format!(
            "{}: {failed} of {} sweep points did not solve",
            case_name(&a.case),
            result.points.len()
        );
        (Outcome::SolveFailed, Some(message))
    } else {
        (Outcome::Done, None)
    };
    // Every text is made under one spinner, which is cleared before anything is printed.
    let writing = crate::progress::spinner(a.out.quiet, "writing the output");
    let csv = (a.output_dir.is_some() || format == Some(OutputFormat::Csv)).then(|| result.to_csv());
    let svg = a.plot.as_ref().map(|_| sweep_svg(&result));
    let main = match format {
        None => None,
        Some(OutputFormat::Table) => Some(result.to_table()),
        Some(OutputFormat::Json) => Some(with_exit_status_and_error(
            &result,
            outcome.status(),
            error.as_deref(),
        )),
        Some(OutputFormat::Csv) => csv.clone(),
    };
    writing.finish_and_clear();
    if let (Some(dir), Some(csv)) = (&a.output_dir, &csv) {
        write_dir(dir, &[("sweep.csv", csv)]).map_err(|e| e.failure(dir, Some("sweep.csv")))?;
        sink.info(&format!("wrote sweep.csv to {}", shown(dir)));
    }
    if let (Some(path), Some(svg)) = (&a.plot, svg) {
        let svg = svg.map_err(|e| Failure::usage(format!("--plot: {e}")))?;
        std::fs::write(path, svg).map_err(|source| {
            let e = hvdcflow::studies::PlotError::Io {
                path: path.clone(),
                source,
            };
            Failure::usage(format!("--plot: {e}"))
        })?;
        sink.info(&format!("wrote {}", shown(path)));
    }
    if let Some(message) = &error {
        report(&format!("error: {message}"));
    }
    if let Some(text) = main {
        sink.emit(&text)?;
    }
    Ok(outcome)
}
