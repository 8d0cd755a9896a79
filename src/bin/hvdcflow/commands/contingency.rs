//! `hvdcflow contingency`: the N-1 screen.

use hvdcflow::error::esc;
use hvdcflow::render::json::with_exit_status_and_error;
use hvdcflow::studies::{contingency_with_progress, outages, DcdcFallback};
use hvdcflow::{load_case, ContingencyOptions, SolveOptions};

use crate::args::{Contingency, DcdcFallbackArg, OutputFormat};
use crate::exit::{Failure, Outcome};
use crate::output::{case_name, report, Sink};

pub fn run(a: &Contingency, sink: &Sink) -> Result<Outcome, Failure> {
    let format = a.out.format(false);
    let grid = load_case(&a.case).map_err(Failure::invalid)?;
    let options = ContingencyOptions {
        converters: a.converters,
        dcdc_fallback: match a.dcdc_fallback {
            DcdcFallbackArg::KeepRatio => DcdcFallback::KeepRatio,
            DcdcFallbackArg::None => DcdcFallback::None,
        },
        ..ContingencyOptions::default()
    };
    let bar = crate::progress::bar(outages(&grid, &options).len(), a.out.quiet, "outages");
    let clock = std::time::Instant::now();
    let r = contingency_with_progress(&grid, &options, &SolveOptions::default(), &|k| bar.inc(k as u64));
    bar.finish_and_clear();
    let w = r.work;
    sink.info(&format!(
        "{}: {} outages in {:.2} s: {} runs on the base case's problem (its symbolic analysis reused; {} of them solved with its factorization corrected for the line, none of their own), {} answered by validation, {} rebuilt, {} the same as their outage's other run",
        case_name(&a.case),
        r.cases.len(),
        clock.elapsed().as_secs_f64(),
        w.reused,
        w.factorization_reused,
        w.invalid,
        w.rebuilt,
        w.shared
    ));
    // The outcomes of the outages are the result; only a base case that does not solve fails.
    let (outcome, error) = if r.base.converged {
        (Outcome::Done, None)
    } else {
        let message = format!(
            "{}: the base case does not solve: {}",
            case_name(&a.case),
            esc(r.base.error.as_deref().unwrap_or("failed"))
        );
        report(&format!("error: {message}"));
        (Outcome::SolveFailed, Some(message))
    };
    sink.emit(&match format {
        Some(OutputFormat::Json) => with_exit_status_and_error(&r, outcome.status(), error.as_deref()),
        Some(OutputFormat::Csv) => r.to_csv(),
        _ => r.to_table(),
    })?;
    Ok(outcome)
}
