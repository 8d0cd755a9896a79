//! `hvdcflow timeseries`: one power flow per profile row, one CSV row each; a failed step is a
//! row with `converged = false`, and the run goes on (exit 3 at the end).

use std::path::Path;

use hvdcflow::error::esc;
use hvdcflow::timeseries::{run_with_progress, step_range, summary_csv, to_csv, StepResult};
use hvdcflow::{load_case, Profile, TimeSeriesOptions};

use crate::args::Timeseries;
use crate::exit::{Failure, Outcome};
use crate::output::{case_name, report, shown, write_dir, Sink};

/// At most this many failed steps are named on standard error.
const NAMED_FAILURES: usize = 10;

pub fn run(a: &Timeseries, sink: &Sink) -> Result<Outcome, Failure> {
    let stdin = Path::new("-");
    if a.case == stdin && a.profile == stdin {
        return Err(Failure::usage(
            "the case and the profile cannot both be standard input",
        ));
    }
    let grid = load_case(&a.case).map_err(Failure::invalid)?;
    let profile = Profile::load(&a.profile, &grid).map_err(Failure::invalid)?;
    let options = TimeSeriesOptions {
        solve: a.solve.options(),
        steps: a.steps.clone(),
        ..TimeSeriesOptions::default()
    };
    let n = step_range(&profile, options.steps.clone()).len();
    let bar = crate::progress::bar(n, a.quiet, "steps");
    let results =
        run_with_progress(&grid, &profile, &options, &|k| bar.inc(k as u64)).map_err(Failure::invalid)?;
    bar.finish_and_clear();
    // Making and writing the CSV (long for a large run) under a spinner, cleared before any line
    // is printed.
    let writing = crate::progress::spinner(a.quiet, "writing the CSV");
    let csv = to_csv(&grid, &profile, &results, !a.no_header);
    if let Some(dir) = &a.output_dir {
        let summary = summary_csv(&grid, &profile, &results);
        let written = write_dir(dir, &[("timeseries.csv", &csv), ("summary.csv", &summary)]);
        writing.finish_and_clear();
        written.map_err(|e| e.failure(dir, None))?;
        sink.info(&format!("wrote timeseries.csv and summary.csv to {}", shown(dir)));
    }
    writing.finish_and_clear();
    let failed: Vec<&StepResult> = results.iter().filter(|r| !r.converged).collect();
    let violating = results
        .iter()
        .filter(|r| r.state.as_ref().is_some_and(|s| s.violations > 0))
        .count();
    let outcome = match (failed.is_empty(), a.solve.fail_on_violation && violating > 0) {
        (false, _) => Outcome::SolveFailed,
        (true, true) => {
            report(&format!(
                "error: {}: {violating} step(s) with violations of limits (--fail-on-violation)",
                case_name(&a.case)
            ));
            Outcome::Violation
        }
        (true, false) => Outcome::Done,
    };
    if failed.is_empty() {
        sink.info(&format!("{}: {} steps solved", case_name(&a.case), results.len()));
    } else {
        report(&failures(&a.case, &profile, &failed, results.len()));
    }
    // With --output-dir and no -o the CSV is in the directory only.
    if a.output_dir.is_none() || a.output.is_some() {
        sink.emit(&csv)?;
    }
    Ok(outcome)
}

/// The error line of a run with failed steps: how many, and the first few by label, profile line
/// and error.
fn failures(case: &Path, profile: &Profile, failed: &[&StepResult], steps: usize) -> String {
    let named: Vec<String> = failed
        .iter()
        .take(NAMED_FAILURES)
        .map(|r| {
            let label = profile.labels().get(r.row).map(String::as_str).unwrap_or("");
            let line = profile.lines().get(r.row).copied().unwrap_or(0);
            format!(
                "{} (line {line}: {})",
                esc(label),
                esc(&r
                    .error
                    .as_ref()
                    .map_or_else(|| "failed".to_string(), |e| e.to_string()))
            )
        })
        .collect();
    let more = if failed.len() > NAMED_FAILURES {
        format!("; and {} more", failed.len() - NAMED_FAILURES)
    } else {
        String::new()
    };
    format!(
        "error: {}: {} of {} steps failed: {}{more}",
        case_name(case),
        failed.len(),
        steps,
        named.join("; ")
    )
}
