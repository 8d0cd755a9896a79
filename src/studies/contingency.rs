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
//! # Runs in parallel, warm starts
//!
//! The outages are solved in parallel (rayon, [`ContingencyOptions::parallel`]); the report lists
//! them in the order of [`outages`] whatever the number of threads, and each outage's result does
//! not depend on the others. A line outage keeps the bus set, so its runs start from the base
//! case's solution (bus voltages, PFC and DC/DC ratios; [`Prepared::start_from`],
//! [`ContingencyOptions::warm_start`]); a warm start that fails is retried from the flat start,
//! so the results are those of the flat start to the solver's tolerance. A bus outage starts flat.

use rayon::prelude::*;
use serde::Serialize;

use crate::error::ValidationError;
use crate::model::{BusKind, DcdcMode, Grid, GridParts, PfcMode};
use crate::solution::{Flows, PowerFlow, Prepared};
use crate::solve::SolveOptions;

use super::{csv_field, csv_num, text_table, violation_count, worst_loading};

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
}

impl Default for ContingencyOptions {
    fn default() -> Self {
        ContingencyOptions {
            converters: false,
            dcdc_fallback: DcdcFallback::KeepRatio,
            parallel: true,
            warm_start: true,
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
    /// The power flow failed.
    Failed,
}

impl RunOutcome {
    /// The words used in outputs: `converged`, `islanded without slack`, `no voltage reference`,
    /// `invalid`, `failed`.
    pub fn keyword(self) -> &'static str {
        match self {
            RunOutcome::Converged => "converged",
            RunOutcome::IslandedWithoutSlack => "islanded without slack",
            RunOutcome::NoVoltageReference => "no voltage reference",
            RunOutcome::Invalid => "invalid",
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

/// The result of [`contingency`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContingencyReport {
    /// Case name.
    pub case: String,
    /// The base case with the PFCs in their modes.
    pub base: ContingencyRun,
    /// One entry per outage, lines first (case order), then buses.
    pub cases: Vec<ContingencyCase>,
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
        for p in parts.pfcs.iter_mut() {
            p.mode = PfcMode::Blocked;
            p.n_h = 0.0; // a blocked PFC must not carry an initial guess
        }
    }
    let mut result = ContingencyRun {
        outcome: RunOutcome::Failed,
        converged: false,
        error: None,
        islands: None,
        islands_created: None,
        violations: None,
        worst_line: None,
        worst_loading_percent: None,
        fallbacks: Vec::new(),
    };
    // Each fallback blocks one more power-mode PFC or fixes one more power-mode DC/DC converter,
    // so this ends after at most |PFCs| + |DC/DCs| + 1 tries.
    let grid = loop {
        match Grid::from_parts(parts.clone()) {
            Ok(g) => break g,
            Err(e) => match fall_back(&e, &mut parts, base, opts.dcdc_fallback) {
                Some(f) => fallbacks.push(f),
                None => {
                    result.outcome = match e {
                        ValidationError::IslandWithoutSlack { .. } => RunOutcome::IslandedWithoutSlack,
                        ValidationError::FloatingSection { .. } => RunOutcome::NoVoltageReference,
                        _ => RunOutcome::Invalid,
                    };
                    result.error = Some(e.to_string());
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
    prepared.warm_start = false;
    if let (true, Some(b)) = (warm, base) {
        prepared.start_from(&b.flows);
    }
    let (pf, flows) = match prepared.solve_diagnosed() {
        Ok(pf) => {
            fill(&mut result, &pf, base.and_then(|b| b.islands));
            let flows = base.is_none().then(|| prepared.flows().clone());
            (Some(pf), flows)
        }
        Err(f) => {
            result.outcome = RunOutcome::Failed;
            result.error = Some(f.message);
            (None, None)
        }
    };
    result.fallbacks = fallbacks.iter().map(|f| f.text(&parts, pf.as_ref())).collect();
    Solved {
        run: result,
        pf,
        flows,
    }
}

fn fill(r: &mut ContingencyRun, pf: &PowerFlow, base_islands: Option<usize>) {
    r.outcome = RunOutcome::Converged;
    r.converged = true;
    r.islands = Some(pf.islands.len());
    r.islands_created = Some(
        pf.islands
            .len()
            .saturating_sub(base_islands.unwrap_or(pf.islands.len())),
    );
    r.violations = Some(violation_count(pf));
    if let Some((id, x)) = worst_loading(pf) {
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
    let one = |outage: &Outage| {
        let blocked = outage_run(grid, outage, false, base.as_ref(), opts, options).run;
        let controlling = outage_run(grid, outage, true, base.as_ref(), opts, options).run;
        progress(1);
        ContingencyCase {
            outage: outage.clone(),
            blocked,
            controlling,
        }
    };
    let list = outages(grid, opts);
    let cases = if opts.parallel {
        list.par_iter().map(one).collect()
    } else {
        list.iter().map(one).collect()
    };
    ContingencyReport {
        case: grid.name().to_string(),
        base: base_run,
        cases,
    }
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
