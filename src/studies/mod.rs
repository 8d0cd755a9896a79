//! Planning studies on top of the power flow: a set-point sweep of one PFC ([`sweep()`]), a
//! sensitivity ranking of candidate PFC locations ([`place()`]), an N-1 contingency screen
//! ([`contingency()`]) and a time series ([`timeseries`]), with a plot of a sweep
//! ([`plot_sweep_svg`]). Each solves through the solve layer ([`crate::solution::Prepared`],
//! [`crate::solve_diagnosed`]) and reads its results from the one post-processing
//! ([`crate::solution::Flows`]).
//!
//! Every study is a library call that returns plain data (serializable to JSON) with `to_csv` /
//! `to_table` renderings; the CLI's `sweep`, `place` and `contingency` subcommands only parse,
//! call and print.
//!
//! **Violations** are the power flow's own list ([`PowerFlow::violations`]): bus voltages outside
//! `v_min..v_max` (grid defaults 0.9/1.1 pu), line currents above `rated_current_ka`, line, PFC
//! converter and DC/DC powers above `rating_mw`.

pub mod contingency;
pub mod place;
pub mod plot;
pub mod sweep;
pub mod timeseries;

pub use contingency::{
    contingency, contingency_run, contingency_with_progress, outages, ContingencyCase, ContingencyOptions,
    ContingencyReport, ContingencyRun, DcdcFallback, Outage, RunOutcome, ScreenWork,
};
pub use place::{candidate_grid, place, Candidate, PlaceError, PlaceOptions, PlaceReport};
pub use plot::{plot_sweep_svg, sweep_svg, PlotError};
pub use sweep::{
    sweep, sweep_with_progress, Sweep, SweepError, SweepPoint, SweepQuantity, SweepSpec, MAX_SWEEP_POINTS,
    SWEEP_CHUNK_LEN,
};

use std::ops::Range;

use rayon::prelude::*;

use crate::model::ids::LineIx;
use crate::model::Grid;
use crate::solution::{Flows, PowerFlow};
use crate::solve::Problem;

/// How many items a chunk solves between two progress calls.
const PROGRESS_BATCH: usize = 64;

/// The items of `chunks` (ranges of item numbers) solved in order: each chunk gets its own state
/// from `start` (so that a chunk warm-starts item to item, and its result does not depend on the
/// other chunks), every item `i` is `solve(&mut state, i)`, and the chunks run in parallel
/// (rayon) when `parallel`. The results come back in the items' order; `progress(n)` is called
/// as every `n` further items are done (in batches of [`PROGRESS_BATCH`], from several threads).
/// The time series and the sweep run through it.
pub(crate) fn solve_in_chunks<S, R: Send>(
    chunks: &[Range<usize>],
    parallel: bool,
    progress: &(dyn Fn(usize) + Sync),
    start: impl Fn() -> S + Sync,
    solve: impl Fn(&mut S, usize) -> R + Sync,
) -> Vec<R> {
    let one = |chunk: &Range<usize>| -> Vec<R> {
        let mut state = start();
        let mut out = Vec::with_capacity(chunk.len());
        let mut pending = 0;
        for i in chunk.clone() {
            out.push(solve(&mut state, i));
            pending += 1;
            if pending == PROGRESS_BATCH {
                progress(pending);
                pending = 0;
            }
        }
        if pending > 0 {
            progress(pending);
        }
        out
    };
    let parts: Vec<Vec<R>> = if parallel {
        chunks.par_iter().map(one).collect()
    } else {
        chunks.iter().map(one).collect()
    };
    parts.into_iter().flatten().collect()
}

/// Number of limit violations in a solved power flow ([`PowerFlow::violations`]).
///
/// ```
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3").unwrap();
/// let pf = grid.solve(&hvdcflow::SolveOptions::default()).unwrap();
/// assert_eq!(hvdcflow::studies::violation_count(&pf), 0);
/// ```
pub fn violation_count(pf: &PowerFlow) -> usize {
    pf.violations.len()
}

/// The most loaded in-service line: (id, loading %), None when no line has a rating.
///
/// Loadings within [`TIE`] (relative) of the largest count as equal, and the first such line in
/// case order is named: two lines in series carry the same current, and which of them round-off
/// puts on top must not change the answer between runs, solvers or starts.
pub fn worst_loading(pf: &PowerFlow) -> Option<(String, f64)> {
    most_loaded(
        pf.lines
            .iter()
            .filter(|l| l.in_service)
            .filter_map(|l| l.loading_percent.map(|x| (l.id.as_str(), x))),
    )
}

/// As [`worst_loading`], from the flows of a solve of `problem` (of `grid`) without the report:
/// the same lines (in the solve), loadings ([`Flows::line_loading_percent`]) and ties.
pub(crate) fn worst_loading_in(grid: &Grid, problem: &Problem, f: &Flows) -> Option<(String, f64)> {
    let net = problem.network();
    most_loaded(
        (0..grid.lines().len())
            .map(LineIx)
            .filter(|l| f.line_active[l.0])
            .filter_map(|l| {
                f.line_loading_percent(grid, net, l)
                    .map(|x| (grid.line(l).id.as_str(), x))
            }),
    )
}

/// The first of the finite `(id, loading)` pairs within [`TIE`] of the largest.
fn most_loaded<'a>(loadings: impl Iterator<Item = (&'a str, f64)> + Clone) -> Option<(String, f64)> {
    let loadings = loadings.filter(|(_, x)| x.is_finite());
    let max = loadings.clone().map(|(_, x)| x).max_by(f64::total_cmp)?;
    loadings
        .clone()
        .find(|&(_, x)| x >= max - TIE * max.abs())
        .map(|(id, x)| (id.to_string(), x))
}

/// Relative difference below which two loadings tie in [`worst_loading`].
pub const TIE: f64 = 1e-9;

/// Power of the slack buses, MW (+ = into the grid).
pub fn slack_mw(pf: &PowerFlow) -> f64 {
    pf.buses
        .iter()
        .filter(|b| b.in_service && b.kind == "slack")
        .map(|b| b.p_mw)
        .sum()
}

pub(crate) use crate::render::csv::field as csv_field;
pub(crate) use crate::render::text::right_aligned as text_table;

/// A number for CSV: full precision, empty when absent or not finite.
pub(crate) fn csv_num(x: Option<f64>) -> String {
    crate::render::columns::Value::finite(x).csv()
}

/// A cell for a text table: `x` with `digits` decimals, `-` when absent or not finite.
pub(crate) fn cell(x: Option<f64>, digits: usize) -> String {
    crate::render::columns::Value::finite(x).text(digits)
}
