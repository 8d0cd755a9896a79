//! Progress on standard error for every command that can take more than a second: a bar for a
//! known number of items (outages, sweep points, time steps, candidates), a spinner with the
//! phase's name for one long step (reading, validating, solving and writing a large case).
//!
//! Both are drawn only when standard error is a terminal (indicatif's stderr target hides itself
//! otherwise) and never with `--quiet`; a finished bar clears its line, so the output and the
//! information lines read as without it.

use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressFinish, ProgressStyle};

/// How often a spinner redraws while its phase runs.
const TICK: Duration = Duration::from_millis(120);

/// A bar over `len` items named `what` (e.g. `outages`), hidden with `quiet`.
pub fn bar(len: usize, quiet: bool, what: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    // Cleared also when dropped early (an error returned with `?`).
    let bar = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr())
        .with_finish(ProgressFinish::AndClear);
    if let Ok(style) = ProgressStyle::with_template(&format!(
        "{{spinner}} {{wide_bar}} {{pos}}/{{len}} {what} {{elapsed}} (eta {{eta}})"
    )) {
        bar.set_style(style);
    }
    bar
}

/// A spinner showing `phase` (e.g. `validating`), hidden with `quiet`; set the next phase with
/// `set_message`, end it with `finish_and_clear`.
pub fn spinner(quiet: bool, phase: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let spinner = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr())
        .with_finish(ProgressFinish::AndClear);
    if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} {elapsed}") {
        spinner.set_style(style);
    }
    spinner.set_message(phase.to_string());
    spinner.enable_steady_tick(TICK);
    spinner
}
