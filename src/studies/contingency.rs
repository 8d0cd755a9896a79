//! N-1 contingency screen: every line (and optionally every converter bus) out in turn, solved
//! twice — with every PFC blocked, and with the PFCs in their modes.
//!
//! An outage changes the conductance matrix's pattern and possibly the groups, so each run builds
//! its own problem (through the solve layer, [`Prepared::solve_diagnosed`]) from the case's parts
//! with the element out of service: every other field of the case — voltage bands, ratings,
//! limits, DC/DC converters — is kept, because the parts are the whole case.
//!
//! # Fallbacks
//!
//! An outage can leave a converter unable to do what its mode asks; the screen then changes that
//! converter, says so in [`ContingencyRun::fallbacks`], and solves:
//!
//! - a PFC in power or current mode whose controlled line is out, or whose control the outage
//!   makes impossible (a validation error naming it), is **blocked** (`n_H = 0`);
//! - a DC/DC converter in power mode that, with the outage, is the only tie of a section with no
//!   slack or droop bus of its own (the section's voltage level would be undetermined) **keeps its
//!   base-case ratio** ([`DcdcFallback::KeepRatio`], the default): in that run it is in mode fixed
//!   at the ratio the base case solved (`DcdcResult::ratio`), so it sets the section's voltage and
//!   carries whatever power the section needs instead of its set-point. Of several such DC/DC
//!   converters around one section, the first in case order is fixed (then the check is made
//!   again). With [`DcdcFallback::None`] the run is the outcome `no voltage reference` instead.
//!
//! # The base case's structure, reused
//!
//! A line outage keeps the buses, the converters and so the layout of the unknowns; a line out
//! of service keeps its entries in the conductance matrix (with zero conductance), so the
//! Jacobian's pattern, and its symbolic analysis, stay those of the base case. Such an outage is
//! solved on the base case's problem with the line taken out in place
//! ([`Prepared::take_line_out`], after [`Grid::check_line_out`] has made validation's topology
//! checks with the line read as out): no case copied and validated, no network, layout, pattern
//! or symbolic analysis built again — only the numeric factorizations of the Newton steps. The
//! problem is then the one the case with the line out builds, bit for bit, and the run reads the
//! same [`Flows`] as a rebuilt run (islands, violations, the most loaded line), so the results are
//! the same bit for bit as with [`ContingencyOptions::reuse`] off, when each reused run factors
//! its own Jacobian ([`ContingencyOptions::reuse_factorization`] off).
//!
//! By default it does not: the chunk keeps the factorization the base case's problem makes
//! first at the outages' start ([`Prepared::keep_reference`]), and a reused run's Jacobian
//! there differs from it only in the rows of the line's two ends, so the run solves with that
//! factorization corrected for those rows by Woodbury's identity ([`crate::linalg::RowUpdate`]:
//! two solves instead of a numeric factorization) — the same matrix up to round-off, so the
//! result is the same to the solver's tolerance, not bit for bit. [`ScreenWork`] counts the
//! runs that needed no factorization of their own. (A reused run does not make
//! the [`PowerFlow`] report, whose ids are the costliest part of a run; so it does not repeat
//! the report's own finiteness check, which would only catch a number finite in the flows that
//! overflows in MW or kA.)
//!
//! The other runs are rebuilt from the case's parts, as before: bus outages, line outages that
//! split an island (a bridge of the lines and PFCs) and line outages whose case needs a
//! fallback (a PFC's controlled line, a floating section). A line outage whose case does not
//! validate and admits no fallback (an island without a slack or droop bus) is answered by that
//! validation error, the one [`Grid::from_parts`] gives. When blocking the PFCs changes nothing
//! in the case (no PFC in a controlling or fixed mode), an outage's two runs are one problem,
//! solved once. [`ContingencyReport::work`] counts the runs each way.
//!
//! # Runs in parallel, warm starts
//!
//! The outages are solved in parallel (rayon, [`ContingencyOptions::parallel`]), in chunks that
//! each prepare the base case once; the report lists
//! them in the order of [`outages`] whatever the number of threads, and each outage's result does
//! not depend on the others. A line outage keeps the bus set, so its runs start from the base
//! case's solution (bus voltages, PFC and DC/DC ratios; [`Prepared::start_from`],
//! [`ContingencyOptions::warm_start`]); a warm start that fails is retried from the flat start,
//! so the results are those of the flat start to the solver's tolerance. A bus outage starts flat.

use serde::Serialize;

use crate::error::{SolveError, ValidationError};
use crate::graph::{Adjacency, Bridges};
use crate::model::ids::LineIx;
use crate::model::{BusKind, DcdcMode, Grid, GridParts, PfcMode};
use crate::solution::{Flows, PowerFlow, Prepared};
use crate::solve::{Problem, SolveOptions};

use super::{csv_field, csv_num, solve_in_chunks, text_table, worst_loading_in};

/// What a DC/DC converter in power mode does when an outage leaves it (with other power-mode
/// converters only) tying a section without a slack or droop bus to the rest of the grid (see
/// the [module documentation](self)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DcdcFallback {
    /// It keeps its base-case solved ratio: mode fixed at that ratio in the outage's runs.
    #[default]
    KeepRatio,
    /// No fallback: the run is the outcome `no voltage reference`.
    None,
}

impl DcdcFallback {
    /// The words of the command line: `keep-ratio`, `none`.
    pub fn keyword(self) -> &'static str {
        match self {
            DcdcFallback::KeepRatio => "keep-ratio",
            DcdcFallback::None => "none",
        }
    }
}

/// Options of [`contingency`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContingencyOptions {
    /// Also take out each converter bus (slack, droop, and P buses with a non-zero injection).
    pub converters: bool,
    /// The fallback of a DC/DC converter in power mode that is left as a section's only voltage
    /// tie (default [`DcdcFallback::KeepRatio`]).
    pub dcdc_fallback: DcdcFallback,
    /// Solve the outages in parallel (rayon); the result is the same either way (default true).
    pub parallel: bool,
    /// Start each line outage's runs from the base case's solution (else from the flat start);
    /// the result is the same to the solver's tolerance (default true).
    pub warm_start: bool,
    /// Solve each line outage that keeps the base case's structure on the base case's problem,
    /// its symbolic analysis reused (else every run builds its problem from the case's parts);
    /// the result is the same bit for bit (default true; see the
    /// [module documentation](self)).
    pub reuse: bool,
    /// With [`Self::reuse`]: keep the base case's first factorization and solve each reused
    /// line outage with it corrected for the rows of the line's ends (Woodbury's identity,
    /// [`Prepared::keep_reference`]) instead of a factorization of its own; the result is the
    /// same to the solver's tolerance instead of bit for bit (default true).
    pub reuse_factorization: bool,
}

impl Default for ContingencyOptions {
    fn default() -> Self {
        ContingencyOptions {
            converters: false,
            dcdc_fallback: DcdcFallback::KeepRatio,
            parallel: true,
            warm_start: true,
            reuse: true,
            reuse_factorization: true,
        }
    }
}

/// The element taken out.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "element", content = "id", rename_all = "snake_case")]
pub enum Outage {
    /// A line.
    Line(String),
    /// A converter bus.
    Bus(String),
}

impl Outage {
    /// `line` or `bus`.
    pub fn element(&self) -> &'static str {
        match self {
            Outage::Line(_) => "line",
            Outage::Bus(_) => "bus",
        }
    }

    /// The element's id.
    pub fn id(&self) -> &str {
        match self {
            Outage::Line(id) | Outage::Bus(id) => id,
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum RunOutcome {
    /// The power flow converged.
    Converged,
    /// The outage leaves an island without a slack or droop bus.
    IslandedWithoutSlack,
    /// The outage leaves a section joined to the rest only through power-mode converters, without
    /// a slack or droop bus, and no fallback applies (e.g. [`DcdcFallback::None`]).
    NoVoltageReference,
    /// The case with the outage is invalid for another reason.
    Invalid,
    /// The power flow has no solution: the set-points lie beyond the grid's loadability with the
    /// outage (a continuation in the loading found its limit below them; the error says how far
    /// the loads could go and which bus collapses first).
    BeyondLoadability,
    /// The power flow failed for another reason (the error says why).
    Failed,
}

impl RunOutcome {
    /// The words used in outputs: `converged`, `islanded without slack`, `no voltage reference`,
    /// `invalid`, `beyond loadability`, `failed`.
    pub fn keyword(self) -> &'static str {
        match self {
            RunOutcome::Converged => "converged",
            RunOutcome::IslandedWithoutSlack => "islanded without slack",
            RunOutcome::NoVoltageReference => "no voltage reference",
            RunOutcome::Invalid => "invalid",
            RunOutcome::BeyondLoadability => "beyond loadability",
            RunOutcome::Failed => "failed",
        }
    }
}

impl std::fmt::Display for RunOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.keyword())
    }
}

impl PartialEq<&str> for RunOutcome {
    fn eq(&self, other: &&str) -> bool {
        self.keyword() == *other
    }
}

impl Serialize for RunOutcome {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.keyword())
    }
}

/// How one run of one contingency ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContingencyRun {
    /// `converged`, `islanded without slack`, `no voltage reference`, `invalid` or `failed`.
    pub outcome: RunOutcome,
    /// True when the solve converged.
    pub converged: bool,
    /// The validation or solve error, if any.
    pub error: Option<String>,
    /// Number of islands of the solved grid.
    pub islands: Option<usize>,
    /// Islands more than in the base case.
    pub islands_created: Option<usize>,
    /// Number of limit violations (`PowerFlow::violations`).
    pub violations: Option<usize>,
    /// The most loaded line.
    pub worst_line: Option<String>,
    /// Its loading, %.
    pub worst_loading_percent: Option<f64>,
    /// Converters that fell back (PFCs blocked, DC/DC converters fixed at their base-case ratio),
    /// with the reason.
    pub fallbacks: Vec<String>,
}

/// One contingency, both runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContingencyCase {
    /// What is out.
    pub outage: Outage,
    /// Every PFC blocked.
    pub blocked: ContingencyRun,
    /// PFCs in their modes (with fallbacks).
    pub controlling: ContingencyRun,
}

/// How the runs of a screen were solved: the results are the same either way (see the
/// [module documentation](self)); the counts say how much of the work the reuse took.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ScreenWork {
    /// Runs solved on the base case's problem with the line taken out in place (its layout,
    /// pattern and symbolic analysis reused).
    pub reused: usize,
    /// Line outages' runs answered by validating the case with the line out, without copying
    /// it: it does not validate and no fallback applies (an island without a slack or droop
    /// bus, say), so the outcome is the error.
    pub invalid: usize,
    /// Runs built from the case's parts with the element out: bus outages, and line outages that
    /// split an island, need a fallback or are already out.
    pub rebuilt: usize,
    /// Runs that are their outage's other run (blocking the PFCs changes nothing): not solved
    /// again.
    pub shared: usize,
    /// Of the `reused` runs, those solved without a factorization of their own: the base
    /// case's, corrected for the line ([`ContingencyOptions::reuse_factorization`]), served
    /// every chord step.
    pub factorization_reused: usize,
}

/// The result of [`contingency`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContingencyReport {
    /// Case name.
    pub case: String,
    /// The base case with the PFCs in their modes.
    pub base: ContingencyRun,
    /// One entry per outage, lines first (case order), then buses.
    pub cases: Vec<ContingencyCase>,
    /// How the runs were solved (not a result: not in the outputs).
    #[serde(skip)]
    pub work: ScreenWork,
}

/// The PFC a validation error blames, when blocking it can fix the error.
fn blamed_pfc(e: &ValidationError) -> Option<&str> {
    match e {
        ValidationError::UncontrollableLine { pfc, .. } => Some(pfc),
        ValidationError::LineControlledTwice { b, .. } => Some(b),
        ValidationError::FloatingSection { pfcs, .. } => pfcs.first().map(String::as_str),
        _ => None,
    }
}

/// What the outage runs take from the solved base case.
struct Base {
    /// Its number of islands.
    islands: Option<usize>,
    /// The solved ratio of each DC/DC converter, kV/kV (`DcdcResult::ratio`, case order).
    dcdc_ratio: Vec<f64>,
    /// Its flows, the warm start of a line outage.
    flows: Flows,
}

/// A fallback taken in one run, rendered once the run is solved.
enum Fallback {
    /// A PFC blocked: its id and the reason.
    Pfc(String, String),
    /// A DC/DC converter fixed at its base-case ratio.
    Dcdc {
        /// Its index (case order).
        k: usize,
        /// The ratio, kV/kV.
        ratio: f64,
        /// Its power-mode set-point, MW.
        p_set_mw: f64,
        /// The validation error it answers.
        reason: String,
    },
}

impl Fallback {
    fn text(&self, parts: &GridParts, pf: Option<&PowerFlow>) -> String {
        match self {
            Fallback::Pfc(id, reason) => format!("{id} blocked: {reason}"),
            Fallback::Dcdc {
                k,
                ratio,
                p_set_mw,
                reason,
            } => {
                let carries = pf
                    .and_then(|pf| pf.dcdcs.get(*k))
                    .map(|d| {
                        // Rounded first, + 0.0: never "-0.0".
                        let p = (d.p_mw * 10.0).round() / 10.0 + 0.0;
                        format!("carries {p:.1} MW, ")
                    })
                    .unwrap_or_default();
                format!(
                    "DC/DC {} fixed at its base-case ratio {ratio} ({carries}its power-mode set-point {p_set_mw} MW given up): {reason}",
                    parts.dcdcs[*k].id
                )
            }
        }
    }
}

/// Changes `parts` so that the validation error `e` goes away, when a fallback applies: blocks
/// the PFC it blames, or fixes the first power-mode DC/DC converter around a floating section at
/// its base-case ratio. None when no fallback applies.
fn fall_back(
    e: &ValidationError,
    parts: &mut GridParts,
    base: Option<&Base>,
    dcdc: DcdcFallback,
) -> Option<Fallback> {
    if let Some(p) = blamed_pfc(e).and_then(|id| {
        parts
            .pfcs
            .iter_mut()
            .find(|p| p.id == id && p.mode.is_controlling())
    }) {
        p.mode = PfcMode::Blocked;
        p.n_h = 0.0; // a blocked PFC must not carry an initial guess
        return Some(Fallback::Pfc(p.id.clone(), e.to_string()));
    }
    let (DcdcFallback::KeepRatio, Some(base), ValidationError::FloatingSection { dcdcs, .. }) =
        (dcdc, base, e)
    else {
        return None;
    };
    let id = dcdcs.first()?;
    let k = parts.dcdcs.iter().position(|d| &d.id == id)?;
    let d = &mut parts.dcdcs[k];
    let (DcdcMode::Power { p_mw }, Some(&ratio)) = (d.mode, base.dcdc_ratio.get(k)) else {
        return None;
    };
    if !(ratio.is_finite() && ratio > 0.0) {
        return None;
    }
    d.mode = DcdcMode::Fixed;
    d.ratio = ratio;
    Some(Fallback::Dcdc {
        k,
        ratio,
        p_set_mw: p_mw,
        reason: e.to_string(),
    })
}

/// One run solved: the summary, and the power flow when it converged.
struct Solved {
    run: ContingencyRun,
    pf: Option<PowerFlow>,
    /// The flows, when asked for (the base case's).
    flows: Option<Flows>,
}

/// Builds and solves one run; `base` None for the base case itself; `warm`: start from the base
/// case's solution.
fn run(
    mut parts: GridParts,
    controlling: bool,
    base: Option<&Base>,
    warm: bool,
    opts: &ContingencyOptions,
    options: &SolveOptions,
) -> Solved {
    let mut fallbacks = Vec::new();
    if !controlling {
        parts = blocked_parts(&parts);
    }
    let mut result = unsolved();
    // Each fallback blocks one more power-mode PFC or fixes one more power-mode DC/DC converter,
    // so this ends after at most |PFCs| + |DC/DCs| + 1 tries.
    let grid = loop {
        match Grid::from_parts(parts.clone()) {
            Ok(g) => break g,
            Err(e) => match fall_back(&e, &mut parts, base, opts.dcdc_fallback) {
                Some(f) => fallbacks.push(f),
                None => {
                    result = invalid(&e);
                    result.fallbacks = fallbacks.iter().map(|f| f.text(&parts, None)).collect();
                    return Solved {
                        run: result,
                        pf: None,
                        flows: None,
                    };
                }
            },
        }
    };
    let mut prepared = Prepared::new(&grid, options);
    start(&mut prepared, base, warm);
    let pf = match prepared.solve_diagnosed() {
        Ok(pf) => {
            fill(&mut result, &grid, prepared.problem(), prepared.flows(), base);
            Some(pf)
        }
        Err(f) => {
            if matches!(f.error, SolveError::BeyondLoadability { .. }) {
                result.outcome = RunOutcome::BeyondLoadability;
            }
            result.error = Some(f.message);
            None
        }
    };
    let flows = (base.is_none() && pf.is_some()).then(|| prepared.flows().clone());
    result.fallbacks = fallbacks.iter().map(|f| f.text(&parts, pf.as_ref())).collect();
    Solved {
        run: result,
        pf,
        flows,
    }
}

/// A run before it is solved.
fn unsolved() -> ContingencyRun {
    ContingencyRun {
        outcome: RunOutcome::Failed,
        converged: false,
        error: None,
        islands: None,
        islands_created: None,
        violations: None,
        worst_line: None,
        worst_loading_percent: None,
        fallbacks: Vec::new(),
    }
}

/// The run of a case that does not validate, when no fallback applies: its outcome and error.
fn invalid(e: &ValidationError) -> ContingencyRun {
    ContingencyRun {
        outcome: match e {
            ValidationError::IslandWithoutSlack { .. } => RunOutcome::IslandedWithoutSlack,
            ValidationError::FloatingSection { .. } => RunOutcome::NoVoltageReference,
            _ => RunOutcome::Invalid,
        },
        error: Some(e.to_string()),
        ..unsolved()
    }
}

/// Whether [`fall_back`] can apply to `e` (it blames a PFC, or it is a floating section); when
/// not, the run is [`invalid`] whatever the base case.
fn may_fall_back(e: &ValidationError) -> bool {
    blamed_pfc(e).is_some() || matches!(e, ValidationError::FloatingSection { .. })
}

/// Sets the start of `prepared`'s next solve: the base case's solution when `warm`, else the
/// flat start.
fn start(prepared: &mut Prepared<'_>, base: Option<&Base>, warm: bool) {
    prepared.warm_start = false;
    prepared.reset_start();
    if let (true, Some(b)) = (warm, base) {
        prepared.start_from(&b.flows);
    }
}

/// How a line outage's run was answered on the base case's problem.
enum Reused {
    /// Solved with the line taken out in place; true when with no factorization of its own.
    Solved(ContingencyRun, bool),
    /// The case with the line out does not validate and no fallback applies: the outcome is
    /// the validation error ([`Grid::check_line_out`] gives the one [`Grid::from_parts`] would).
    Invalid(ContingencyRun),
}

/// A line outage's run on the base case's problem (`prepared`, the case with the PFCs as the
/// run has them), the line taken out in place and put back after. `None` when the run must be
/// rebuilt: the case with the line out needs a fallback, or the line is out already. The caller
/// leaves out the lines that split an island.
fn reused_run(prepared: &mut Prepared<'_>, l: LineIx, base: Option<&Base>, warm: bool) -> Option<Reused> {
    match prepared.take_line_out(l) {
        Ok(true) => {}
        Ok(false) => return None,
        Err(e) if may_fall_back(&e) => return None,
        Err(e) => return Some(Reused::Invalid(invalid(&e))),
    }
    let mut result = unsolved();
    start(prepared, base, warm);
    // The run reads the flows, as a rebuilt run does; the report (every id copied, the costliest
    // part of a run) is not made.
    let grid = prepared.grid();
    let mut no_factorization = false;
    match prepared.solve() {
        Ok(s) => {
            fill(&mut result, grid, s.problem(), s.flows(), base);
            no_factorization = s.outcome().factorizations == 0 && s.outcome().reference_updates > 0;
        }
        Err(f) => result.error = Some(f.message),
    }
    prepared.put_line_back(l);
    Some(Reused::Solved(result, no_factorization))
}

/// A converged run's summary, from the flows of its solve (`problem`, of `grid`): the islands
/// ([`Flows::islands`], the report's), the violations ([`Flows::violations`], the report's list)
/// and the most loaded line ([`worst_loading`] on the flows). Islands created are counted
/// against the base case's.
fn fill(r: &mut ContingencyRun, grid: &Grid, problem: &Problem, f: &Flows, base: Option<&Base>) {
    let islands = f.islands.len();
    r.outcome = RunOutcome::Converged;
    r.converged = true;
    r.islands = Some(islands);
    r.islands_created = Some(islands.saturating_sub(base.and_then(|b| b.islands).unwrap_or(islands)));
    r.violations = Some(f.violations.len());
    if let Some((id, x)) = worst_loading_in(grid, problem, f) {
        r.worst_line = Some(id);
        r.worst_loading_percent = Some(x);
    }
}

/// The outages of the screen: every in-service line, then (with
/// [`ContingencyOptions::converters`]) every in-service converter bus.
pub fn outages(grid: &Grid, opts: &ContingencyOptions) -> Vec<Outage> {
    let mut v: Vec<Outage> = grid
        .lines()
        .iter()
        .filter(|l| l.in_service)
        .map(|l| Outage::Line(l.id.clone()))
        .collect();
    if opts.converters {
        v.extend(
            grid.buses()
                .iter()
                .filter(|b| b.in_service)
                .filter(|b| match b.kind {
                    BusKind::Slack { .. } | BusKind::Droop { .. } => true,
                    BusKind::P { p_mw } => p_mw != 0.0,
                })
                .map(|b| Outage::Bus(b.id.clone())),
        );
    }
    v
}

/// The base case solved, and what the outage runs take from it (None when it does not solve).
fn base_case(
    grid: &Grid,
    opts: &ContingencyOptions,
    options: &SolveOptions,
) -> (ContingencyRun, Option<Base>) {
    let s = run(grid.parts().clone(), true, None, false, opts, options);
    let base = match (s.pf, s.flows) {
        (Some(pf), Some(flows)) => Some(Base {
            islands: s.run.islands,
            dcdc_ratio: pf.dcdcs.iter().map(|d| d.ratio).collect(),
            flows,
        }),
        _ => None,
    };
    (s.run, base)
}

/// The parts with every PFC blocked (the blocked runs' case).
fn blocked_parts(parts: &GridParts) -> GridParts {
    let mut p = parts.clone();
    for pfc in p.pfcs.iter_mut() {
        pfc.mode = PfcMode::Blocked;
        pfc.n_h = 0.0; // a blocked PFC must not carry an initial guess
    }
    p
}

/// The parts with `outage` out of service.
fn with_outage(grid: &Grid, outage: &Outage) -> GridParts {
    let mut p = grid.parts().clone();
    match outage {
        Outage::Line(id) => p
            .lines
            .iter_mut()
            .filter(|l| &l.id == id)
            .for_each(|l| l.in_service = false),
        Outage::Bus(id) => p
            .buses
            .iter_mut()
            .filter(|b| &b.id == id)
            .for_each(|b| b.in_service = false),
    }
    p
}

/// One outage's run: `controlling` false blocks every PFC.
fn outage_run(
    grid: &Grid,
    outage: &Outage,
    controlling: bool,
    base: Option<&Base>,
    opts: &ContingencyOptions,
    options: &SolveOptions,
) -> Solved {
    // A line outage keeps the bus set: the base case's solution is a start for it.
    let warm = opts.warm_start && matches!(outage, Outage::Line(_));
    // Islands created are counted against the controlling base: PFC modes do not change islands.
    run(with_outage(grid, outage), controlling, base, warm, opts, options)
}

/// Runs the N-1 screen: for each outage of [`outages`], the grid with the element
/// `in_service = false`, solved with every PFC blocked and with the PFCs in their modes. A PFC
/// whose controlled line is out, or whose control the outage makes impossible (a validation
/// error naming it), falls back to blocked; a power-mode DC/DC converter left as the only tie of
/// a section without a slack or droop bus keeps its base-case ratio
/// ([`ContingencyOptions::dcdc_fallback`]); every fallback is reported (see the
/// [module documentation](self)). An outage that leaves an island without a slack or droop bus
/// is the outcome `islanded without slack`; a solve that fails is `failed` with its error.
/// Nothing here panics or stops the screen. The outages are solved in parallel
/// ([`ContingencyOptions::parallel`]); the report is the same as a sequential run's.
///
/// ```
/// use hvdcflow::studies::{contingency, ContingencyOptions};
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3").unwrap();
/// let r = contingency(&grid, &ContingencyOptions::default(), &hvdcflow::SolveOptions::default());
/// assert_eq!(r.cases.len(), grid.lines().len());
/// // B1-B4s is SPDC-1's controlled line: out, the PFC falls back to blocked.
/// let c = r.cases.iter().find(|c| c.outage.id() == "B1-B4s").unwrap();
/// assert!(c.controlling.converged && !c.controlling.fallbacks.is_empty());
/// println!("{}", r.to_table());
/// ```
pub fn contingency(grid: &Grid, opts: &ContingencyOptions, options: &SolveOptions) -> ContingencyReport {
    contingency_with_progress(grid, opts, options, &|_| {})
}

/// As [`contingency`], calling `progress(n)` as every `n` further outages are done (from
/// several threads when [`ContingencyOptions::parallel`]).
pub fn contingency_with_progress(
    grid: &Grid,
    opts: &ContingencyOptions,
    options: &SolveOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> ContingencyReport {
    let (base_run, base) = base_case(grid, opts, options);
    let base = base.as_ref();
    let list = outages(grid, opts);
    // The blocked runs' case; when blocking changes nothing, an outage's two runs are one.
    let blocked_parts = blocked_parts(grid.parts());
    let shared = &blocked_parts == grid.parts();
    let blocked_grid = if opts.reuse && !shared {
        Grid::from_parts(blocked_parts).ok()
    } else {
        None
    };
    let splits = if opts.reuse {
        island_bridges(grid)
    } else {
        Vec::new()
    };
    let screen = Screen {
        grid,
        blocked: blocked_grid.as_ref(),
        shared,
        splits: &splits,
        base,
        opts,
        options,
    };
    let threads = if opts.parallel {
        rayon::current_num_threads()
    } else {
        1
    };
    // A few chunks per thread, to balance the load; each result is independent of the chunking.
    let n_chunks = (4 * threads).min(list.len().div_ceil(MIN_CHUNK_LEN)).max(1);
    let chunks: Vec<std::ops::Range<usize>> = (0..n_chunks)
        .map(|c| c * list.len() / n_chunks..(c + 1) * list.len() / n_chunks)
        .collect();
    // Each chunk prepares the base case (both runs' problems, when it needs them) once.
    let solved = solve_in_chunks(
        &chunks,
        opts.parallel,
        progress,
        || [None, None],
        |prepared, i| screen.outage(prepared, &list[i]),
    );
    let mut work = ScreenWork::default();
    let cases = solved
        .into_iter()
        .map(|(case, w)| {
            work.reused += w.reused;
            work.invalid += w.invalid;
            work.rebuilt += w.rebuilt;
            work.shared += w.shared;
            work.factorization_reused += w.factorization_reused;
            case
        })
        .collect();
    ContingencyReport {
        case: grid.name().to_string(),
        base: base_run,
        cases,
        work,
    }
}

/// What every outage of a screen reads.
struct Screen<'g> {
    grid: &'g Grid,
    /// The case with every PFC blocked, when it differs from `grid` and validates.
    blocked: Option<&'g Grid>,
    /// Blocking the PFCs changes nothing: an outage's two runs are one.
    shared: bool,
    /// The lines that split an island ([`island_bridges`]; empty: no reuse).
    splits: &'g [bool],
    base: Option<&'g Base>,
    opts: &'g ContingencyOptions,
    options: &'g SolveOptions,
}

impl<'g> Screen<'g> {
    /// The base case `case` prepared for the reused line outages: with
    /// [`ContingencyOptions::reuse_factorization`], its first factorization from the start the
    /// outages take is kept ([`Prepared::keep_reference`]).
    fn prepare(&self, case: &'g Grid) -> Prepared<'g> {
        let mut p = Prepared::new(case, self.options);
        if self.opts.reuse_factorization {
            start(&mut p, self.base, self.opts.warm_start);
            p.keep_reference();
        }
        p
    }

    /// Both runs of `outage`: on the base case's problems in `prepared` (the blocked one, the
    /// controlling one; made on first use) when the outage keeps their structure, else rebuilt.
    fn outage(
        &self,
        prepared: &mut [Option<Prepared<'g>>; 2],
        outage: &Outage,
    ) -> (ContingencyCase, ScreenWork) {
        let (grid, opts) = (self.grid, self.opts);
        let line = match outage {
            Outage::Line(id) if opts.reuse => grid.line_index(id),
            _ => None,
        };
        let splits = line.is_none_or(|l| self.splits.get(l.0).copied().unwrap_or(true));
        let mut work = ScreenWork::default();
        let mut one = |controlling: bool, work: &mut ScreenWork| {
            let whole = controlling || self.shared;
            let case = if whole { Some(grid) } else { self.blocked };
            if let (Some(l), Some(case), true) = (line, case, splits) {
                // A line that splits an island is rebuilt, unless its case does not validate
                // and no fallback applies: then the outcome is the error.
                match case.check_line_out(l) {
                    Err(e) if !may_fall_back(&e) => {
                        work.invalid += 1;
                        return invalid(&e);
                    }
                    _ => {}
                }
            } else if let (Some(l), Some(case)) = (line, case) {
                let p = prepared[usize::from(whole)].get_or_insert_with(|| self.prepare(case));
                match reused_run(p, l, self.base, opts.warm_start) {
                    Some(Reused::Solved(run, no_factorization)) => {
                        work.reused += 1;
                        work.factorization_reused += usize::from(no_factorization);
                        return run;
                    }
                    Some(Reused::Invalid(run)) => {
                        work.invalid += 1;
                        return run;
                    }
                    None => {}
                }
            }
            work.rebuilt += 1;
            outage_run(grid, outage, controlling, self.base, opts, self.options).run
        };
        let blocked = one(false, &mut work);
        let controlling = if self.shared {
            work.shared += 1;
            blocked.clone()
        } else {
            one(true, &mut work)
        };
        let case = ContingencyCase {
            outage: outage.clone(),
            blocked,
            controlling,
        };
        (case, work)
    }
}

/// The smallest number of outages worth a chunk of their own (each chunk prepares the base case).
const MIN_CHUNK_LEN: usize = 16;

/// For each line, whether it is a bridge of the islands (buses joined by the lines and PFCs in
/// the solve, as [`Flows`] counts them): out, it splits an island, and its runs are rebuilt.
fn island_bridges(grid: &Grid) -> Vec<bool> {
    let ends: Vec<Option<(usize, usize)>> = grid
        .line_ixs()
        .map(|l| {
            let (f, t) = grid.line_ends(l);
            grid.line_active(l).then_some((f.0, t.0))
        })
        .chain(grid.pfc_ixs().map(|p| {
            let (i, o) = grid.pfc_terminals(p);
            grid.pfc_active(p).then_some((i.0, o.0))
        }))
        .collect();
    let bridges = Bridges::new(
        &Adjacency::new(grid.buses().len(), &ends),
        grid.lines().len(),
        |_| false,
    );
    grid.line_ixs().map(|l| bridges.split(l.0).is_some()).collect()
}

/// One run of the screen for one outage, with its power flow when it converged: the run
/// [`contingency`] reports for `outage` (`controlling`: the PFCs in their modes, else every PFC
/// blocked; with the same fallbacks), and the state behind it, for a closer look at one outage.
///
/// ```
/// use hvdcflow::studies::{contingency_run, ContingencyOptions, Outage};
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_b4.toml"), "b4").unwrap();
/// let outage = Outage::Line("B2-B3".into());
/// let (run, pf) = contingency_run(&grid, &outage, true, &ContingencyOptions::default(), &Default::default());
/// // Cd-E1 keeps its base-case ratio and sets the voltage of DCS2's rest.
/// assert!(run.converged && run.fallbacks[0].starts_with("DC/DC Cd-E1 fixed"));
/// assert_eq!(pf.unwrap().dcdcs[1].mode, "fixed");
/// ```
pub fn contingency_run(
    grid: &Grid,
    outage: &Outage,
    controlling: bool,
    opts: &ContingencyOptions,
    options: &SolveOptions,
) -> (ContingencyRun, Option<PowerFlow>) {
    let (_, base) = base_case(grid, opts, options);
    let s = outage_run(grid, outage, controlling, base.as_ref(), opts, options);
    (s.run, s.pf)
}

fn short(r: &ContingencyRun) -> [String; 4] {
    [
        r.outcome.to_string(),
        r.islands_created.map_or("-".into(), |x| x.to_string()),
        r.violations.map_or("-".into(), |x| x.to_string()),
        match (&r.worst_line, r.worst_loading_percent) {
            (Some(id), Some(x)) => format!("{} {x:.1}", crate::error::esc(id)),
            _ => "-".into(),
        },
    ]
}

impl ContingencyReport {
    /// An aligned text table: one row per contingency, the blocked run and the controlling run
    /// side by side, then the fallbacks and errors.
    pub fn to_table(&self) -> String {
        let header: Vec<String> = [
            "out",
            "id",
            "blocked: result",
            "new islands",
            "viol",
            "worst line (%)",
            "controlling: result",
            "new islands",
            "viol",
            "worst line (%)",
            "fallbacks",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let rows: Vec<Vec<String>> = self
            .cases
            .iter()
            .map(|c| {
                let mut r = vec![c.outage.element().to_string(), crate::error::esc(c.outage.id())];
                r.extend(short(&c.blocked));
                r.extend(short(&c.controlling));
                r.push(c.controlling.fallbacks.len().to_string());
                r
            })
            .collect();
        let mut out = format!(
            "{}: N-1 screen, {} contingencies (violations: the case's limits, PowerFlow::violations)\nbase case: {}, violations {}, worst {}\n\n",
            crate::error::esc(&self.case),
            self.cases.len(),
            self.base.outcome,
            self.base.violations.map_or("-".into(), |x| x.to_string()),
            short(&self.base)[3],
        );
        out.push_str(&text_table(&header, &rows));
        for c in &self.cases {
            for (which, r) in [("blocked", &c.blocked), ("controlling", &c.controlling)] {
                for f in &r.fallbacks {
                    out.push_str(&format!(
                        "{} {} ({which}): {}\n",
                        c.outage.element(),
                        crate::error::esc(c.outage.id()),
                        crate::error::esc(f)
                    ));
                }
                if let Some(e) = &r.error {
                    out.push_str(&format!(
                        "{} {} ({which}): {}\n",
                        c.outage.element(),
                        crate::error::esc(c.outage.id()),
                        crate::error::esc(e)
                    ));
                }
            }
        }
        out
    }

    /// One plain CSV table, one row per contingency and run (`run` = `blocked` or `controlling`).
    pub fn to_csv(&self) -> String {
        let mut out = String::from(
            "element,id,run,outcome,converged,islands,islands_created,violations,worst_line,worst_loading_percent,fallbacks,error\n",
        );
        for c in &self.cases {
            for (which, r) in [("blocked", &c.blocked), ("controlling", &c.controlling)] {
                let row = [
                    c.outage.element().to_string(),
                    csv_field(c.outage.id()),
                    which.to_string(),
                    csv_field(r.outcome.keyword()),
                    r.converged.to_string(),
                    r.islands.map(|x| x.to_string()).unwrap_or_default(),
                    r.islands_created.map(|x| x.to_string()).unwrap_or_default(),
                    r.violations.map(|x| x.to_string()).unwrap_or_default(),
                    csv_field(r.worst_line.as_deref().unwrap_or("")),
                    csv_num(r.worst_loading_percent),
                    csv_field(&r.fallbacks.join("; ")),
                    csv_field(r.error.as_deref().unwrap_or("")),
                ];
                out.push_str(&row.join(","));
                out.push('\n');
            }
        }
        out
    }

    /// One JSON document.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b4() -> Grid {
        crate::parse_case(include_str!("../../data/cigre_b4.toml"), "b4").unwrap()
    }

    #[test]
    fn contingency_fall_back_fixes_the_first_dcdc_at_its_base_ratio() {
        let grid = b4();
        let mut parts = with_outage(&grid, &Outage::Line("A1-C2".into()));
        let e = Grid::from_parts(parts.clone()).unwrap_err();
        let base = Base {
            islands: Some(3),
            dcdc_ratio: vec![0.99, 0.5],
            flows: Flows::default(),
        };
        // No fallback without a base case or with DcdcFallback::None.
        assert!(fall_back(&e, &mut parts.clone(), None, DcdcFallback::KeepRatio).is_none());
        assert!(fall_back(&e, &mut parts.clone(), Some(&base), DcdcFallback::None).is_none());
        match fall_back(&e, &mut parts, Some(&base), DcdcFallback::KeepRatio) {
            Some(Fallback::Dcdc {
                k: 0,
                ratio,
                p_set_mw,
                ..
            }) => {
                assert_eq!((ratio, p_set_mw), (0.99, 600.0));
            }
            _ => panic!("Cd-B1 should be fixed"),
        }
        assert_eq!(parts.dcdcs[0].mode, DcdcMode::Fixed);
        assert_eq!(parts.dcdcs[0].ratio, 0.99);
        assert!(matches!(parts.dcdcs[1].mode, DcdcMode::Power { .. }));
        // Fixed, the section has its voltage reference.
        assert!(Grid::from_parts(parts).is_ok());
    }

    #[test]
    fn contingency_floating_message_names_pfcs_and_dcdcs_apart() {
        let e = ValidationError::FloatingSection {
            buses: vec!["A".into(), "B".into()],
            pfcs: vec!["P1".into()],
            dcdcs: vec!["D1".into(), "D2".into()],
        };
        assert_eq!(
            e.to_string(),
            "buses [A, B] are joined to the rest of the grid only through PFCs in power mode (P1) and DC/DC converters in power mode (D1, D2) and have no slack or droop bus, so their voltage level is undetermined: give the PFC mode \"fixed\" or \"blocked\" or give one of these DC/DC converters mode \"fixed\", or add a slack or droop bus"
        );
    }
}
