//! Results: the per-unit post-processing of a solved problem ([`flows`], the one place device
//! powers, currents and islands are computed), the violations ([`violations`]), the report in
//! engineering units by element id ([`report`]), failures by element id ([`failure`]), and the
//! pipeline that joins them to the solve layer: [`solve`], [`solve_diagnosed`] and [`Prepared`]
//! for many operating points of one grid.

pub mod failure;
pub mod flows;
pub mod report;
pub mod violations;

pub use failure::{BusIterate, PfcIterate, SolveFailure};
pub use flows::{Flows, IslandFlows};
pub use report::{BusResult, DcdcResult, IslandReference, IslandResult, LineResult, PfcResult, PowerFlow};
pub use violations::{Quantity, Violation};

use crate::error::{SolveError, ValidationError};
use crate::model::ids::LineIx;
use crate::model::validate::LineOutShortcut;
use crate::model::Grid;
use crate::network::{Network, PuLine};
use crate::solve::{
    solve_limited, Outcome, Problem, SetPoint, SetPointError, SolveOptions, Start, Workspace,
};

/// Solves a validated grid: per-unit conversion, Newton–Raphson with the limit driver, report.
///
/// ```
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "cigre_dcs3.toml").unwrap();
/// let pf = hvdcflow::solve(&grid, &hvdcflow::SolveOptions::default()).unwrap();
/// let line = pf.line("B1-B4s").unwrap();
/// assert!((-line.p_to_pu - 0.5).abs() < 1e-9); // 0.5 pu received at Bb-B4s (Table III)
/// ```
pub fn solve(grid: &Grid, options: &SolveOptions) -> Result<PowerFlow, SolveError> {
    solve_diagnosed(grid, options).map_err(|f| f.error)
}

/// As [`solve`], but a failure keeps the last iterate, the mismatch history and the worst
/// equation ([`SolveFailure`]), for diagnostics such as the CLI's JSON document on exit 3.
pub fn solve_diagnosed(grid: &Grid, options: &SolveOptions) -> Result<PowerFlow, Box<SolveFailure>> {
    let mut prepared = Prepared::new(grid, options);
    prepared.warm_start = false;
    prepared.solve()?;
    // One solve: the factorization and its analysis are freed before the report is made, so
    // that the report reuses their memory instead of touching new pages (at 100,000 buses,
    // about 25 MB).
    prepared.ws.release_factorization();
    let problem = prepared.held.as_ref().unwrap_or(&prepared.problem);
    checked_report(grid, problem, &prepared.outcome, &prepared.flows)
}

/// The report of a converged solve, or the failure when a reported quantity is not a finite
/// number ([`SolveError::NonFiniteResult`]).
fn checked_report(
    grid: &Grid,
    problem: &Problem,
    outcome: &Outcome,
    flows: &Flows,
) -> Result<PowerFlow, Box<SolveFailure>> {
    let pf = PowerFlow::from_flows(grid, problem, outcome, flows);
    match pf.first_non_finite() {
        Some((element, quantity)) => {
            let error = SolveError::NonFiniteResult { element, quantity };
            Err(Box::new(SolveFailure::new(grid, problem, outcome, error)))
        }
        None => Ok(pf),
    }
}

impl Grid {
    /// Solves this grid; see [`solve`].
    pub fn solve(&self, options: &SolveOptions) -> Result<PowerFlow, SolveError> {
        solve(self, options)
    }
}

impl PowerFlow {
    /// The report of an outcome of `problem`, built from `grid` (with [`Network::from_grid`],
    /// set-points possibly changed in place since): a typed error for a failed outcome or a
    /// non-finite number, the results by element id otherwise. Limits are not held here: solve
    /// through [`crate::solve::solve_limited`] or [`Prepared`] for that.
    pub fn from_problem(grid: &Grid, problem: &Problem, out: &Outcome) -> Result<PowerFlow, SolveError> {
        let net = problem.network();
        if net.n_bus() != grid.buses().len()
            || net.lines.len() != grid.lines().len()
            || net.pfcs.len() != grid.pfcs().len()
            || net.dcdcs.len() != grid.dcdcs().len()
            || out.v_pu.len() != net.n_bus()
        {
            return Err(SolveError::NonFiniteResult {
                element: "the problem (not built from this grid)".to_string(),
                quantity: "v_pu",
            });
        }
        if let Some(e) = failure::solve_error(grid, problem, out) {
            return Err(e);
        }
        let flows = Flows::new(grid, problem, out);
        let pf = PowerFlow::from_flows(grid, problem, out, &flows);
        match pf.first_non_finite() {
            Some((element, quantity)) => Err(SolveError::NonFiniteResult { element, quantity }),
            None => Ok(pf),
        }
    }
}

/// One grid prepared for many solves: its problem, a workspace whose symbolic analysis is reused,
/// set-points applied in place ([`Prepared::apply`]), warm starts from the last solution, the limit
/// driver, and the flows of each solve in reused buffers. The sweep and the time series solve
/// through it; so can any caller that drives one grid through many operating points.
///
/// ```
/// use hvdcflow::solution::Prepared;
/// use hvdcflow::solve::{Power, SetPoint};
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3")?;
/// let mut p = Prepared::new(&grid, &hvdcflow::SolveOptions::default());
/// let pfc = grid.pfc_index("SPDC-1").unwrap();
/// for target in [0.3, 0.4, 0.5] {
///     p.apply(&SetPoint::PfcTarget { pfc, p: Power::Pu(target) })?;
///     let s = p.solve().map_err(|f| f.error)?;
///     assert!((s.flows().pfc_line_p_pu[0].unwrap() - target).abs() < 1e-9);
/// }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Prepared<'g> {
    grid: &'g Grid,
    problem: Problem,
    ws: Workspace,
    options: SolveOptions,
    /// Start each solve from the last solution that held nothing (else from the flat start).
    pub warm_start: bool,
    warm: Option<Vec<f64>>,
    flows: Flows,
    held: Option<Problem>,
    outcome: Outcome,
    /// The grid's bridges, for [`Prepared::take_line_out`] (made on its first call).
    line_out: Option<LineOutShortcut>,
}

/// A converged solve of a [`Prepared`] grid.
#[derive(Debug)]
pub struct Solution<'a, 'g> {
    prepared: &'a Prepared<'g>,
}

impl Solution<'_, '_> {
    /// The flows, in per unit.
    pub fn flows(&self) -> &Flows {
        &self.prepared.flows
    }

    /// The outcome of the last Newton run.
    pub fn outcome(&self) -> &Outcome {
        &self.prepared.outcome
    }

    /// The problem solved (with the converters the limit driver held, if any).
    pub fn problem(&self) -> &Problem {
        self.prepared.held.as_ref().unwrap_or(&self.prepared.problem)
    }

    /// True when the limit driver held a converter at a limit.
    pub fn held(&self) -> bool {
        self.prepared.held.is_some()
    }

    /// The report in engineering units.
    pub fn report(&self) -> PowerFlow {
        PowerFlow::from_flows(self.prepared.grid, self.problem(), self.outcome(), self.flows())
    }
}

impl<'g> Prepared<'g> {
    /// Converts `grid` to per unit and lays out its problem (the symbolic analysis is made on the
    /// first solve).
    pub fn new(grid: &'g Grid, options: &SolveOptions) -> Prepared<'g> {
        let problem = Problem::from_network(Network::from_grid(grid));
        let ws = problem.workspace(options.solver);
        Prepared {
            grid,
            problem,
            ws,
            options: *options,
            warm_start: true,
            warm: None,
            flows: Flows::default(),
            held: None,
            outcome: Outcome::empty(),
            line_out: None,
        }
    }

    /// The grid (as given; set-points applied since live in the problem).
    pub fn grid(&self) -> &'g Grid {
        self.grid
    }

    /// The problem, with every set-point applied so far.
    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    /// The solve options.
    pub fn options(&self) -> &SolveOptions {
        &self.options
    }

    /// Applies one set-point (see [`Problem::apply`]).
    pub fn apply(&mut self, sp: &SetPoint) -> Result<(), SetPointError> {
        self.problem.apply(sp)
    }

    /// Forgets the warm start: the next solve starts flat.
    pub fn reset_start(&mut self) {
        self.warm = None;
    }

    /// Sets the next solve's warm start to the state `base` (the flows of a solve of another
    /// grid on the same buses and converters, e.g. the base case of a line outage; see
    /// [`Problem::start_at`]) and turns [`Prepared::warm_start`] on. A warm start that fails is
    /// retried from the flat start ([`crate::solve::limits`]), so the result does not depend on
    /// it. Returns false, and changes nothing, when `base` does not fit this grid.
    pub fn start_from(&mut self, base: &Flows) -> bool {
        match self.problem.start_at(&base.v_pu, &base.pfc_n_h, &base.dcdc_n) {
            Some(x) => {
                self.warm = Some(x);
                self.warm_start = true;
                true
            }
            None => false,
        }
    }

    /// Keeps the factorization the next solve makes first, at its start (the warm start, else
    /// the flat start), for the solves that follow: a solve after [`Prepared::take_line_out`]
    /// from the same start then corrects it for the rows of the line's two ends (Woodbury's
    /// identity) instead of factoring ([`Problem::keep_reference`]; the result is the same to the
    /// solver's tolerance, not bit for bit). False when nothing could be kept (a problem on the
    /// dense path, or a Jacobian singular there).
    pub fn keep_reference(&mut self) -> bool {
        let x = match (&self.warm, self.warm_start) {
            (Some(x), true) => x.clone(),
            _ => self.problem.initial_guess(),
        };
        self.problem.keep_reference(&mut self.ws, &x).is_ok() && self.ws.has_reference()
    }

    /// Takes line `l` out of the solve in place, keeping the structure (the layout, the
    /// Jacobian's pattern and the workspace's symbolic analysis; [`Problem::set_line`]): the
    /// problem is then the one [`Prepared::new`] makes of the grid with the line out of service,
    /// and a solve gives the same result bit for bit, through the same post-processing (the
    /// flows, the violations and the report read which lines are in the solve from the problem).
    /// Refused with the validation error [`Grid::from_parts`] would give that grid
    /// ([`Grid::check_line_out`]), and with `Ok(false)` when the line is already out of the solve;
    /// `Ok(true)`: taken out, until [`Prepared::put_line_back`].
    pub fn take_line_out(&mut self, l: LineIx) -> Result<bool, ValidationError> {
        if !self.problem.network().line_on.get(l.0).copied().unwrap_or(false) {
            return Ok(false);
        }
        let grid = self.grid;
        let shortcut = self.line_out.get_or_insert_with(|| grid.line_out_shortcut());
        grid.check_line_out_with(shortcut, l)?;
        let out = PuLine::of(self.grid, l, false);
        Ok(self.problem.set_line(l, out, false).is_ok())
    }

    /// Puts line `l` back as the grid gives it ([`PuLine::of`]), undoing
    /// [`Prepared::take_line_out`]: the problem is the grid's again, bit for bit. The workspace
    /// goes back to the factorization a new one would use, if a solve switched it (the
    /// symmetric LDLᵀ falls back to the LU for good when a Jacobian is not definite enough).
    pub fn put_line_back(&mut self, l: LineIx) {
        if l.0 < self.grid.lines().len() {
            let active = self.grid.line_active(l);
            let _ = self.problem.set_line(l, PuLine::of(self.grid, l, active), active);
        }
        if !self.ws.is_fresh_for(&self.problem, self.options.solver) {
            self.ws.renew(&self.problem, self.options.solver);
        }
    }

    /// The flows of the last solve that converged (empty before the first).
    pub fn flows(&self) -> &Flows {
        &self.flows
    }

    /// As [`Prepared::solve`], returning the report in engineering units, or the failure with the
    /// last iterate and the worst equation ([`solve_diagnosed`] is this on a new [`Prepared`],
    /// its factorization freed before the report).
    pub fn solve_diagnosed(&mut self) -> Result<PowerFlow, Box<SolveFailure>> {
        let grid = self.grid;
        let solution = self.solve()?;
        checked_report(grid, solution.problem(), solution.outcome(), solution.flows())
    }

    /// Solves with the set-points applied so far, warm-started from the last solution that held
    /// no converter (when [`Prepared::warm_start`]), through the limit driver. A result that is not
    /// a finite number is a failure ([`SolveError::NonFiniteResult`]).
    pub fn solve(&mut self) -> Result<Solution<'_, 'g>, Box<SolveFailure>> {
        let start = match (&self.warm, self.warm_start) {
            (Some(x), true) => Start::Warm(x),
            _ => Start::Flat,
        };
        match solve_limited(&self.problem, &mut self.ws, start, &self.options) {
            Ok(limited) => {
                self.held = limited.held;
                self.outcome = limited.outcome;
                let problem = self.held.as_ref().unwrap_or(&self.problem);
                self.flows.compute(self.grid, problem, &self.outcome);
                if let Some((element, quantity)) = first_non_finite(&self.flows, &self.outcome) {
                    self.warm = None;
                    let error = SolveError::NonFiniteResult { element, quantity };
                    return Err(Box::new(SolveFailure::new(
                        self.grid,
                        problem,
                        &self.outcome,
                        error,
                    )));
                }
                if self.held.is_none() {
                    match &mut self.warm {
                        Some(x) => x.clone_from(&self.outcome.x),
                        None => self.warm = Some(self.outcome.x.clone()),
                    }
                }
                Ok(Solution { prepared: self })
            }
            Err(stopped) => {
                self.warm = None;
                self.held = None;
                Err(Box::new(SolveFailure::of_stop(
                    self.grid,
                    &self.problem,
                    &stopped,
                )))
            }
        }
    }
}

/// A quick finiteness check of the flows (the report checks every field it prints again).
fn first_non_finite(f: &Flows, out: &Outcome) -> Option<(String, &'static str)> {
    let bad = |v: &[f64]| v.iter().any(|x| !x.is_finite());
    if bad(&f.v_pu) || bad(&f.p_pu) {
        return Some(("a bus".to_string(), "v_pu"));
    }
    if bad(&f.line_p_from_pu) || bad(&f.line_p_to_pu) || bad(&f.line_i_pu) {
        return Some(("a line".to_string(), "p_from_pu"));
    }
    if bad(&f.pfc_n_h) || bad(&f.pfc_p_pu) || bad(&f.pfc_converter_pu) {
        return Some(("a pfc".to_string(), "n_h"));
    }
    if !f.losses_pu.is_finite() || !out.max_mismatch_pu().is_finite() {
        return Some(("totals".to_string(), "losses_pu"));
    }
    None
}
