//! Time series: one power flow per row of a profile ([`Profile`], see [`crate::io::profile`])
//! that overrides set-points (and outages) of a case, solved with warm starts, in parallel across
//! cores.
//!
//! # The run
//!
//! [`run`] splits the rows into contiguous chunks of [`TimeSeriesOptions::chunk_len`] rows,
//! counted from the profile's first row, and solves the chunks in parallel (rayon). Within a chunk
//! every step starts from the previous step's solution (a warm start); a warm-started solve that
//! fails is retried once from the flat start. Each chunk keeps one [`Prepared`] grid per set of
//! outages and applies each step's set-points to it ([`crate::solve::SetPoint`]), so the
//! factorization's symbolic analysis is reused. Because the chunk boundaries do not depend on the
//! number of threads, the parallel result is bitwise the sequential one.
//!
//! Every step solves through the limit driver ([`crate::solve::limits`]), as `hvdcflow solve`
//! does: a converter whose target lies beyond its limits is held at the binding limit and reported
//! with `target_met = false` (with [`SolveOptions::strict_limits`] the step fails instead). Every
//! state is read from [`crate::solution::Flows`]; `violations` counts its violations.
//!
//! ```
//! use hvdcflow::timeseries::{run, Profile, TimeSeriesOptions};
//!
//! let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "cigre_dcs3.toml")?;
//! let csv = "step,Bb-C2.p_mw,Bb-B1.p_pu,SPDC-1.p_target_pu\n\
//!            0,450,-0.5,0.5\n\
//!            1,300,,0.4\n";
//! let profile = Profile::parse(csv, "profile.csv", &grid)?;
//! let steps = run(&grid, &profile, &TimeSeriesOptions::default())?;
//! assert!(steps.iter().all(|s| s.converged));
//! // Step 0 is the case itself: Table III of the paper, n_H = -0.0019749.
//! let s0 = steps[0].state.as_ref().unwrap();
//! assert!((s0.pfc_n_h[0] - (-0.0019749)).abs() < 1e-6);
//! // The CSV of the contract: header, then one row per step.
//! let text = hvdcflow::timeseries::to_csv(&grid, &profile, &steps, true);
//! assert!(text.starts_with("step,converged,iterations,max_mismatch_pu,losses_mw,Bb-A1.v_pu,"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::collections::BTreeMap;
use std::ops::Range;

use rayon::prelude::*;

use crate::error::ValidationError;
pub use crate::io::profile::{Profile, ProfileError, Target, MAX_PROFILE_BYTES};
use crate::model::ids::ElementIx;
use crate::model::Grid;
use crate::solution::{Flows, Prepared, SolveFailure};
use crate::solve::{SetPointError, SolveOptions};
use crate::studies::solve_in_chunks;

/// Default [`TimeSeriesOptions::chunk_len`].
pub const DEFAULT_CHUNK_LEN: usize = 256;

/// A run that cannot start: the profile was parsed against another grid.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum TimeSeriesError {
    /// The profile's element indices do not fit the grid.
    #[error("the profile was parsed against another grid (element counts differ)")]
    GridMismatch,
}

/// How a time series is run.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeSeriesOptions {
    /// The Newton options of every step.
    pub solve: SolveOptions,
    /// The rows to solve (0-based data rows, end exclusive; clamped to the profile), or all.
    pub steps: Option<Range<usize>>,
    /// Solve the chunks in parallel (rayon); the result is the same either way.
    pub parallel: bool,
    /// Start each step from the previous step's solution within a chunk (else from flat start).
    pub warm_start: bool,
    /// Rows per chunk, counted from the profile's first row (at least 1).
    pub chunk_len: usize,
}

impl Default for TimeSeriesOptions {
    fn default() -> Self {
        TimeSeriesOptions {
            solve: SolveOptions::default(),
            steps: None,
            parallel: true,
            warm_start: true,
            chunk_len: DEFAULT_CHUNK_LEN,
        }
    }
}

/// The state of a converged step in engineering units, in case order of the elements.
#[derive(Debug, Clone, PartialEq)]
pub struct StepState {
    /// Line losses (series and shunt), MW.
    pub losses_mw: f64,
    /// Bus voltages, pu.
    pub bus_v_pu: Vec<f64>,
    /// Bus net injections into the grid, MW.
    pub bus_p_mw: Vec<f64>,
    /// Power from each line's `from` bus into it, MW.
    pub line_p_from_mw: Vec<f64>,
    /// Power from each line's `to` bus into it, MW.
    pub line_p_to_mw: Vec<f64>,
    /// `|I| / rated current · 100`, when the line has a rating.
    pub line_loading_percent: Vec<Option<f64>>,
    /// PFC ratios.
    pub pfc_n_h: Vec<f64>,
    /// Power through each PFC, output → input, MW.
    pub pfc_p_mw: Vec<f64>,
    /// Power each PFC's own converter handles, `|ΔV·I|`, MW.
    pub pfc_converter_mw: Vec<f64>,
    /// Whether a PFC in power or current mode met its target (`None` for blocked or fixed).
    pub pfc_target_met: Vec<Option<bool>>,
    /// Limit violations ([`Flows::violations`]): bus voltages outside their limits, line currents
    /// and powers beyond their ratings, PFC converter and DC/DC powers beyond theirs.
    pub violations: usize,
}

/// Why a step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StepFailure {
    /// The step's outages make the case invalid (e.g. an island without a slack or droop bus).
    #[error("with these outages the case is invalid: {0}")]
    Invalid(ValidationError),
    /// A set-point of the step cannot be applied.
    #[error("cannot set {element}: {error}")]
    SetPoint {
        /// The element, as `bus "ID"` or `pfc "ID"`.
        element: String,
        /// Why.
        error: SetPointError,
    },
    /// The power flow of the step failed: the failure as `solve` reports it (the same message,
    /// the typed error in [`SolveFailure::error`]).
    #[error("{}", .0.message)]
    Solve(Box<SolveFailure>),
    /// A result of the step is not a finite number.
    #[error("a result is not finite ({0})")]
    NonFinite(&'static str),
}

/// The result of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepResult {
    /// The profile row (0-based data row).
    pub row: usize,
    /// True when the step's power flow converged.
    pub converged: bool,
    /// Newton iterations of the step (of the retry, if the warm start failed); 0 when the step
    /// failed before any iteration (an invalid set of outages, a set-point that cannot be applied).
    pub iterations: usize,
    /// Largest mismatch at the last iterate, pu (NaN when nothing was solved: a step that failed
    /// before any iteration has no state whose mismatch could be evaluated).
    pub max_mismatch_pu: f64,
    /// The state, for a converged step.
    pub state: Option<StepState>,
    /// Why the step failed.
    pub error: Option<StepFailure>,
}

/// Everything a chunk needs, shared read-only.
struct Plan<'a> {
    profile: &'a Profile,
    /// One grid per set of outages among the rows run (or why it is invalid).
    built: Vec<Result<Grid, ValidationError>>,
    key_of_row: Vec<usize>,
    /// The set-point columns (all but `in_service`).
    set_cols: Vec<usize>,
    options: &'a TimeSeriesOptions,
}

/// Solves the steps of `profile` (see the module documentation); results in row order.
pub fn run(
    grid: &Grid,
    profile: &Profile,
    options: &TimeSeriesOptions,
) -> Result<Vec<StepResult>, TimeSeriesError> {
    run_with_progress(grid, profile, options, &|_| {})
}

/// As [`run`], calling `progress(n)` as every `n` further steps are done (from several threads).
pub fn run_with_progress(
    grid: &Grid,
    profile: &Profile,
    options: &TimeSeriesOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<StepResult>, TimeSeriesError> {
    if !profile.fits(grid) {
        return Err(TimeSeriesError::GridMismatch);
    }
    let range = step_range(profile, options.steps.clone());
    let targets = profile.targets();
    let service_cols: Vec<(ElementIx, usize)> = targets
        .iter()
        .enumerate()
        .filter_map(|(c, t)| match t {
            Target::InService(e) => Some((*e, c)),
            _ => None,
        })
        .collect();
    let set_cols = (0..targets.len())
        .filter(|&c| !matches!(targets[c], Target::InService(_)))
        .collect();
    // One grid per set of outages among the rows run.
    let mut keys: BTreeMap<Vec<bool>, usize> = BTreeMap::new();
    let mut key_of_row = vec![0usize; profile.len()];
    let mut built = Vec::new();
    for r in range.clone() {
        let row = profile.row(r).unwrap_or(&[]);
        let key: Vec<bool> = service_cols
            .iter()
            .map(|&(_, c)| row.get(c) == Some(&1.0))
            .collect();
        let next = keys.len();
        let k = *keys.entry(key.clone()).or_insert(next);
        if k == next {
            built.push(if service_cols.is_empty() {
                Ok(grid.clone())
            } else {
                grid.edit(|g| {
                    for (&(e, _), &on) in service_cols.iter().zip(&key) {
                        match e {
                            ElementIx::Bus(b) => g.buses[b.0].in_service = on,
                            ElementIx::Line(l) => g.lines[l.0].in_service = on,
                            ElementIx::Pfc(p) => g.pfcs[p.0].in_service = on,
                            ElementIx::Dcdc(d) => g.dcdcs[d.0].in_service = on,
                        }
                    }
                })
            });
        }
        key_of_row[r] = k;
    }
    let plan = Plan {
        profile,
        built,
        key_of_row,
        set_cols,
        options,
    };
    let chunk = options.chunk_len.max(1);
    // Chunks: [range.start, next multiple of chunk), then whole chunks, then the rest.
    let mut chunks = Vec::new();
    let mut s = range.start;
    while s < range.end {
        let e = ((s / chunk + 1) * chunk).min(range.end);
        chunks.push(s..e);
        s = e;
    }
    Ok(solve_in_chunks(
        &chunks,
        options.parallel,
        progress,
        || -> Vec<Option<Prepared>> { (0..plan.built.len()).map(|_| None).collect() },
        |slots, r| solve_step(&plan, slots, r),
    ))
}

/// The rows `steps` selects, clamped to the profile.
pub fn step_range(profile: &Profile, steps: Option<Range<usize>>) -> Range<usize> {
    let n = profile.len();
    match steps {
        None => 0..n,
        Some(r) => r.start.min(n)..r.end.min(n).max(r.start.min(n)),
    }
}

fn failed(row: usize, iterations: usize, max_mismatch_pu: f64, error: StepFailure) -> StepResult {
    StepResult {
        row,
        converged: false,
        iterations,
        max_mismatch_pu,
        state: None,
        error: Some(error),
    }
}

/// Solves row `r` in its chunk's slots.
fn solve_step<'p>(plan: &'p Plan<'_>, slots: &mut [Option<Prepared<'p>>], r: usize) -> StepResult {
    let k = plan.key_of_row[r];
    let grid = match &plan.built[k] {
        Ok(g) => g,
        Err(e) => return failed(r, 0, f64::NAN, StepFailure::Invalid(e.clone())),
    };
    let prepared = slots[k].get_or_insert_with(|| {
        let mut p = Prepared::new(grid, &plan.options.solve);
        p.warm_start = plan.options.warm_start;
        p
    });
    let row = plan.profile.row(r).unwrap_or(&[]);
    let targets = plan.profile.targets();
    for &c in &plan.set_cols {
        let Some(sp) = targets[c].set_point(row.get(c).copied().unwrap_or(f64::NAN)) else {
            continue;
        };
        if let Err(error) = prepared.apply(&sp) {
            let element = match targets[c] {
                Target::PfcTarget(p, _) | Target::PfcCurrent(p) | Target::PfcRatio(p) => {
                    format!("pfc \"{}\"", crate::error::esc(&grid.pfc(p).id))
                }
                Target::DcdcPower(d, _) => format!("dcdc \"{}\"", crate::error::esc(&grid.dcdc(d).id)),
                Target::BusP(b, _) | Target::SlackV(b) | Target::DroopP(b, _) | Target::DroopV(b) => {
                    format!("bus \"{}\"", crate::error::esc(&grid.bus(b).id))
                }
                Target::InService(_) => String::new(),
            };
            return failed(r, 0, f64::NAN, StepFailure::SetPoint { element, error });
        }
    }
    match prepared.solve() {
        Ok(solution) => {
            let out = solution.outcome();
            let state = step_state(grid, solution.problem().network(), solution.flows());
            if let Some(bad) = non_finite(&state) {
                let (it, mm) = (out.iterations, out.max_mismatch_pu());
                prepared.reset_start();
                return failed(r, it, mm, StepFailure::NonFinite(bad));
            }
            StepResult {
                row: r,
                converged: true,
                iterations: out.iterations,
                max_mismatch_pu: out.max_mismatch_pu(),
                state: Some(state),
                error: None,
            }
        }
        Err(f) => {
            let mm = f.mismatch_history_pu.last().copied().unwrap_or(f64::NAN);
            failed(r, f.iterations, mm, StepFailure::Solve(f))
        }
    }
}

fn non_finite(s: &StepState) -> Option<&'static str> {
    let all = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !s.losses_mw.is_finite() {
        Some("losses_mw")
    } else if !all(&s.bus_v_pu) || !all(&s.bus_p_mw) {
        Some("a bus")
    } else if !all(&s.line_p_from_mw)
        || !all(&s.line_p_to_mw)
        || s.line_loading_percent.iter().flatten().any(|x| !x.is_finite())
    {
        Some("a line")
    } else if !all(&s.pfc_n_h) || !all(&s.pfc_p_mw) || !all(&s.pfc_converter_mw) {
        Some("a pfc")
    } else {
        None
    }
}

/// The columns of the time series from the step's flows, in engineering units.
fn step_state(grid: &Grid, net: &crate::network::Network, f: &Flows) -> StepState {
    let b = &net.bases;
    let mw = |v: &[f64]| v.iter().map(|&p| b.p_to_mw(p)).collect::<Vec<f64>>();
    StepState {
        losses_mw: b.p_to_mw(f.losses_pu),
        bus_v_pu: f.v_pu.clone(),
        bus_p_mw: mw(&f.p_pu),
        line_p_from_mw: mw(&f.line_p_from_pu),
        line_p_to_mw: mw(&f.line_p_to_pu),
        line_loading_percent: grid
            .line_ixs()
            .map(|k| {
                let i_ka = net.current_pu_to_ka(k, f.line_i_pu[k.0]);
                grid.line(k).rated_current_ka.map(|r| i_ka.abs() / r * 100.0)
            })
            .collect(),
        pfc_n_h: f.pfc_n_h.clone(),
        pfc_p_mw: mw(&f.pfc_p_pu),
        pfc_converter_mw: mw(&f.pfc_converter_pu),
        pfc_target_met: grid
            .pfcs()
            .iter()
            .zip(&f.pfc_limit)
            .map(|(p, l)| p.mode.is_controlling().then_some(l.is_none()))
            .collect(),
        violations: f.violations.len(),
    }
}

use crate::render::columns::Value;
use crate::render::csv::field as quote;

/// A per-element output column: `<element id>.<name>`, its value in a step's state.
type ElementColumn = (&'static str, fn(&StepState, usize) -> Value<'static>);

/// The columns of each bus, line and PFC, in the contract's order (described once: the header
/// and the rows are both written from these lists).
const BUS_COLUMNS: [ElementColumn; 2] = [
    ("v_pu", |s, k| Value::Num(s.bus_v_pu[k])),
    ("p_mw", |s, k| Value::Num(s.bus_p_mw[k])),
];
const LINE_COLUMNS: [ElementColumn; 3] = [
    ("p_from_mw", |s, k| Value::Num(s.line_p_from_mw[k])),
    ("p_to_mw", |s, k| Value::Num(s.line_p_to_mw[k])),
    ("loading_percent", |s, k| Value::opt(s.line_loading_percent[k])),
];
const PFC_COLUMNS: [ElementColumn; 4] = [
    ("n_h", |s, k| Value::Num(s.pfc_n_h[k])),
    ("p_mw", |s, k| Value::Num(s.pfc_p_mw[k])),
    ("converter_mw", |s, k| Value::Num(s.pfc_converter_mw[k])),
    ("target_met", |s, k| {
        s.pfc_target_met[k].map_or(Value::None, Value::Bool)
    }),
];

/// The output columns, in the contract's order: `step`, `converged`, `iterations`,
/// `max_mismatch_pu`, `losses_mw`, then per bus, line and PFC its columns, then `violations` and
/// `error` (the reason of a failed step, empty on success).
pub fn columns(grid: &Grid) -> Vec<String> {
    let mut h: Vec<String> = ["step", "converged", "iterations", "max_mismatch_pu", "losses_mw"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let mut each = |ids: &mut dyn Iterator<Item = &str>, cols: &[ElementColumn]| {
        for id in ids {
            h.extend(cols.iter().map(|(f, _)| format!("{id}.{f}")));
        }
    };
    each(&mut grid.buses().iter().map(|b| b.id.as_str()), &BUS_COLUMNS);
    each(&mut grid.lines().iter().map(|l| l.id.as_str()), &LINE_COLUMNS);
    each(&mut grid.pfcs().iter().map(|p| p.id.as_str()), &PFC_COLUMNS);
    h.push("violations".into());
    h.push("error".into());
    h
}

/// The output CSV: the header row (when `header`) and one row per result, every row with the
/// same number of fields. A failed step has `converged = false`, its iterations and mismatch,
/// empty state cells and its reason in `error` (CSV-quoted); `error` is empty on success.
///
/// Every cell is written straight into one buffer (no string per cell), rows of the results in
/// parallel (rayon) in blocks joined in order, so the text is the same on any number of threads.
pub fn to_csv(grid: &Grid, profile: &Profile, results: &[StepResult], header: bool) -> String {
    let cols = columns(grid);
    let mut out = String::new();
    if header {
        let h: Vec<String> = cols.iter().map(|c| quote(c)).collect();
        out.push_str(&h.join(","));
        out.push('\n');
    }
    // Every field after the mismatch and before the error: losses_mw and the state.
    let state_cells = cols.len() - 5;
    let block = |rows: &[StepResult]| -> String {
        let mut text = String::with_capacity(rows.len() * cols.len() * 12);
        for r in rows {
            write_row(&mut text, grid, profile, r, state_cells);
        }
        text
    };
    let blocks: Vec<String> = results.par_chunks(64).map(block).collect();
    out.reserve(blocks.iter().map(String::len).sum());
    for b in &blocks {
        out.push_str(b);
    }
    out
}

/// One row of [`to_csv`] appended to `out`.
fn write_row(out: &mut String, grid: &Grid, profile: &Profile, r: &StepResult, state_cells: usize) {
    use std::fmt::Write;
    let (nb, nl, np) = (grid.buses().len(), grid.lines().len(), grid.pfcs().len());
    let label = profile.labels().get(r.row).map(String::as_str).unwrap_or("");
    let _ = write!(out, "{},{},{},", quote(label), r.converged, r.iterations);
    Value::finite(Some(r.max_mismatch_pu)).write_csv(out);
    match &r.state {
        None => {
            for _ in 0..state_cells {
                out.push(',');
            }
        }
        Some(s) => {
            let _ = write!(out, ",{}", s.losses_mw);
            for (n, cols) in [
                (nb, &BUS_COLUMNS[..]),
                (nl, &LINE_COLUMNS[..]),
                (np, &PFC_COLUMNS[..]),
            ] {
                for k in 0..n {
                    for (_, value) in cols {
                        out.push(',');
                        value(s, k).write_csv(out);
                    }
                }
            }
            let _ = write!(out, ",{}", s.violations);
        }
    }
    out.push(',');
    if let Some(e) = &r.error {
        out.push_str(&quote(&e.to_string()));
    }
    out.push('\n');
}

/// Columns of [`summary_csv`].
pub const SUMMARY_HEADER: &str = "case,profile,steps,converged_steps,failed_steps,total_iterations,max_iterations,worst_mismatch_pu,mean_losses_mw,max_losses_mw,first_failed_step";

/// One-row summary of a run: `case,profile,steps,converged_steps,failed_steps,total_iterations,
/// max_iterations,worst_mismatch_pu,mean_losses_mw,max_losses_mw,first_failed_step` (the last
/// empty when every step converged; mismatch and losses over the converged steps).
pub fn summary_csv(grid: &Grid, profile: &Profile, results: &[StepResult]) -> String {
    let ok: Vec<&StepResult> = results.iter().filter(|r| r.converged).collect();
    let losses: Vec<f64> = ok
        .iter()
        .filter_map(|r| r.state.as_ref().map(|s| s.losses_mw))
        .collect();
    let opt = |x: Option<f64>| x.map(|x| x.to_string()).unwrap_or_default();
    let mean = (!losses.is_empty()).then(|| losses.iter().sum::<f64>() / losses.len() as f64);
    let max_loss = losses.iter().copied().reduce(f64::max);
    let worst = ok.iter().map(|r| r.max_mismatch_pu).reduce(f64::max);
    let first_failed = results
        .iter()
        .find(|r| !r.converged)
        .and_then(|r| profile.labels().get(r.row))
        .map(|l| quote(l))
        .unwrap_or_default();
    format!(
        "{SUMMARY_HEADER}\n{},{},{},{},{},{},{},{},{},{},{}\n",
        quote(grid.name()),
        quote(profile.name()),
        results.len(),
        ok.len(),
        results.len() - ok.len(),
        results.iter().map(|r| r.iterations).sum::<usize>(),
        results.iter().map(|r| r.iterations).max().unwrap_or(0),
        opt(worst),
        opt(mean),
        opt(max_loss),
        first_failed
    )
}
