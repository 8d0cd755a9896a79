//! `hvdcflow sweep`: one PFC's set-point swept over a range, one solve per point.

use hvdcflow::render::json::with_exit_status;
use hvdcflow::studies::plot_sweep_svg;
use hvdcflow::{load_case, SolveOptions, SweepSpec};

use crate::args::{OutputFormat, Sweep};
use crate::exit::{Failure, Outcome};
use crate::output::{case_name, report, shown, write_dir, Sink};

pub fn run(a: &Sweep, sink: &Sink) -> Result<Outcome, Failure> {
    let format = a.out.format(a.output_dir.is_some() || a.plot.is_some());
    let grid = load_case(&a.case).map_err(Failure::invalid)?;
    let spec = SweepSpec {
        pfc: a.pfc.clone(),
        quantity: a.quantity.into(),
        from: a.from,
        to: a.to,
        steps: a.steps,
    };
    let result = hvdcflow::sweep(&grid, &spec, &SolveOptions::default())
        .map_err(|e| Failure::usage(format!("sweep: {e}")))?;
    if let Some(dir) = &a.output_dir {
        write_dir(dir, &[("sweep.csv", &result.to_csv())]).map_err(|e| e.failure(dir, Some("sweep.csv")))?;
        sink.info(&format!("wrote sweep.csv to {}", shown(dir)));
    }
    if let Some(path) = &a.plot {
        plot_sweep_svg(&result, path).map_err(|e| Failure::usage(format!("--plot: {e}")))?;
        sink.info(&format!("wrote {}", shown(path)));
    }
    let failed = result.points.iter().filter(|p| !p.converged).count();
    let outcome = if failed > 0 {
        report(&format!(
            "error: {}: {failed} of {} sweep points did not solve",
            case_name(&a.case),
            result.points.len()
        ));
        Outcome::SolveFailed
    } else {
        Outcome::Done
    };
    match format {
        None => {}
        Some(OutputFormat::Table) => sink.emit(&result.to_table())?,
        Some(OutputFormat::Json) => sink.emit(&with_exit_status(&result, outcome.status()))?,
        Some(OutputFormat::Csv) => sink.emit(&result.to_csv())?,
    }
    Ok(outcome)
}
