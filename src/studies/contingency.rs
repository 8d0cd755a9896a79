//! N-1 contingency screen: every line (and optionally every converter bus) out in turn, solved
//! twice — with every PFC blocked, and with the PFCs in their modes.
//!
//! An outage changes the conductance matrix's pattern and possibly the groups, so each run builds
//! its own problem (through [`crate::solve_diagnosed`]) from the case's parts with the element out
//! of service: every other field of the case — voltage bands, ratings, limits, DC/DC converters —
//! is kept, because the parts are the whole case.

use serde::Serialize;

use crate::error::ValidationError;
use crate::model::{BusKind, Grid, GridParts, PfcMode};
use crate::solution::{solve_diagnosed, PowerFlow};
use crate::solve::SolveOptions;

use super::{csv_field, csv_num, text_table, violation_count, worst_loading};

/// Options of [`contingency`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ContingencyOptions {
    /// Also take out each converter bus (slack, droop, and P buses with a non-zero injection).
    pub converters: bool,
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
    /// The case with the outage is invalid for another reason.
    Invalid,
    /// The power flow failed.
    Failed,
}

impl RunOutcome {
    /// The words used in outputs: `converged`, `islanded without slack`, `invalid`, `failed`.
    pub fn keyword(self) -> &'static str {
        match self {
            RunOutcome::Converged => "converged",
            RunOutcome::IslandedWithoutSlack => "islanded without slack",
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
    /// `converged`, `islanded without slack`, `invalid` or `failed`.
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
    /// PFCs that fell back to blocked, with the reason.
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

/// Builds and solves one run; `base_islands` None for the base case itself.
fn run(
    mut parts: GridParts,
    controlling: bool,
    base_islands: Option<usize>,
    options: &SolveOptions,
) -> ContingencyRun {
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
    // Each fallback blocks one more power-mode PFC, so this ends after at most |PFCs| + 1 tries.
    let grid = loop {
        match Grid::from_parts(parts.clone()) {
            Ok(g) => break g,
            Err(e) => {
                let blocked = blamed_pfc(&e).and_then(|id| {
                    parts
                        .pfcs
                        .iter_mut()
                        .find(|p| p.id == id && p.mode.is_controlling())
                });
                match blocked {
                    Some(p) => {
                        p.mode = PfcMode::Blocked;
                        p.n_h = 0.0;
                        fallbacks.push(format!("{} blocked: {e}", p.id));
                    }
                    None => {
                        result.outcome = match e {
                            ValidationError::IslandWithoutSlack { .. } => RunOutcome::IslandedWithoutSlack,
                            _ => RunOutcome::Invalid,
                        };
                        result.error = Some(e.to_string());
                        result.fallbacks = fallbacks;
                        return result;
                    }
                }
            }
        }
    };
    result.fallbacks = fallbacks;
    match solve_diagnosed(&grid, options) {
        Ok(pf) => fill(&mut result, &pf, base_islands),
        Err(f) => {
            result.outcome = RunOutcome::Failed;
            result.error = Some(f.message);
        }
    }
    result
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

/// Runs the N-1 screen: for each outage of [`outages`], the grid with the element
/// `in_service = false`, solved with every PFC blocked and with the PFCs in their modes. A PFC
/// whose controlled line is out, or whose control the outage makes impossible (a validation
/// error naming it), falls back to blocked, and the fallback is reported. An outage that leaves
/// an island without a slack or droop bus is the outcome `islanded without slack`; a solve that
/// fails is `failed` with its error. Nothing here panics or stops the screen.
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
    let parts = grid.parts();
    let base = run(parts.clone(), true, None, options);
    let base_islands = base.islands;
    let cases = outages(grid, opts)
        .into_iter()
        .map(|outage| {
            let mut p = parts.clone();
            match &outage {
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
            // Base islands: of the same mode's base case would differ only by PFC modes, which
            // do not change islands; use the controlling base.
            let blocked = run(p.clone(), false, base_islands, options);
            let controlling = run(p, true, base_islands, options);
            ContingencyCase {
                outage,
                blocked,
                controlling,
            }
        })
        .collect();
    ContingencyReport {
        case: grid.name().to_string(),
        base,
        cases,
    }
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
