//! Newton–Raphson on a [`Problem`]: pure numerics, no ids, no files, no limits (the limit driver
//! around it is [`crate::solve::limits`]).
//!
//! # Start, damping, termination
//!
//! - **Start**: every group root starts at the voltage set-point of its island (its slack's `v_pu`,
//!   or the mean `v_set_pu` of its droop buses), every ratio at its initial value
//!   ([`crate::solve::start`]). If the Jacobian is singular at the start and there are ratio
//!   unknowns, the ratios are moved by a deterministic 0.01–0.04 and the iteration restarts once (a
//!   symmetric start can be exactly singular).
//! - **Steps**: each step solves `J · Δx = −F` (eq. 12) and sets `x ← x + α·Δx` (eq. 11). On the
//!   sparse path the step is a chord step while the last factorization still contracts the
//!   mismatch tenfold per step; it refactors otherwise. The first factorization there anticipates
//!   the solution (`System::assemble` with `predict`); when no step along its direction reduces the
//!   mismatch (a set-point far out of reach makes the anticipated currents meaningless), the
//!   exact Jacobian at the same point is factored and tried instead, so that the run fails, or is
//!   held at a limit, as a Newton run would.
//! - **Damping**: a step that leaves the domain (`V ≤ 0`, `1 + n ≤ 0`, non-finite) or does not reduce
//!   `‖F‖₂` is halved, up to 12 times (backtracking line search on the mismatch).
//! - **Convergence**: every equation's `|F_r|` below [`SolveOptions::tolerance_pu`], or below its
//!   round-off floor `2ε · Σ|terms|` where that floor is itself at most [`ROUNDOFF_FLOOR_MAX_PU`]
//!   (1e-8 pu). A floor above that — a line so short that double precision cannot resolve its
//!   current — ends in [`Termination::IllConditioned`], naming the line.
//!
//! The [`Outcome`] keeps the stop reason, the last state and the mismatch history, whatever the
//! reason. The [`Workspace`] keeps the factorization: a solve with a workspace does not allocate,
//! except to grow the mismatch history.

use crate::equations::system::State;
use crate::equations::{Equation, System, Unknown, ROUNDOFF_FLOOR_MAX_PU};
use crate::linalg::{
    BorderedLdlt, CscPattern, DenseLu, EliminatedLdlt, LinearSolver, RowUpdate, SparseLdlt, SparseLu,
};
use crate::model::ids::Converter;
use crate::network::PuBus;
use crate::solve::options::{SolveOptions, SolverKind, DENSE_MAX_UNKNOWNS};
use crate::solve::outcome::{Divergence, Outcome, Termination};
use crate::solve::problem::{DimensionMismatch, Problem};

/// A chord step (reusing the last factorization) is taken only while the previous step cut the
/// largest mismatch at least by this factor.
const CHORD_CONTRACTION: f64 = 0.1;

/// The cost of one numeric factorization, in chord steps (a solve plus a residual evaluation), as
/// measured on generated grids of 1,000–100,000 buses (4–6).
const CHORD_FACTOR_STEPS: f64 = 4.0;

/// Step halvings of the line search before it gives up.
const MAX_HALVINGS: usize = 12;

/// The factorization behind a [`Workspace`].
#[derive(Debug)]
enum Factorization {
    Dense(DenseLu),
    Sparse(Box<SparseLu>),
    /// LDLᵀ of the row-scaled symmetric Jacobian `diag(1/V_root)·J` (no ratio unknowns).
    Symmetric(Box<SparseLdlt>),
    /// The row-scaled Jacobian with a few ratio unknowns: LDLᵀ of its symmetric balance block and
    /// a dense LU of the Schur complement of the control rows and ratio columns.
    Bordered(Box<BorderedLdlt>),
    /// The row-scaled Jacobian with PFCs in series with their controlled lines: each ratio
    /// unknown and its control row eliminated locally, and LDLᵀ of the symmetric rest.
    Eliminated(Box<EliminatedLdlt>),
}

impl Factorization {
    fn solver(&mut self) -> &mut dyn LinearSolver {
        match self {
            Factorization::Dense(d) => d,
            Factorization::Sparse(s) => s.as_mut(),
            Factorization::Symmetric(s) => s.as_mut(),
            Factorization::Bordered(s) => s.as_mut(),
            Factorization::Eliminated(s) => s.as_mut(),
        }
    }

    /// True when the factored matrix is the row-scaled Jacobian `diag(1/V_root)·J` (the balance
    /// rows scaled, so that their voltage block is symmetric).
    fn scaled(&self) -> bool {
        matches!(
            self,
            Factorization::Symmetric(_) | Factorization::Bordered(_) | Factorization::Eliminated(_)
        )
    }

    /// The symbolic analysis of `pattern`. A pattern the factorization cannot take (structurally
    /// singular, or a border the eliminated LDLᵀ cannot eliminate) switches it: the eliminated
    /// LDLᵀ to the sparse LU, any other to the dense LU, which reports the column.
    fn analyze(&mut self, pattern: &CscPattern) {
        if self.solver().analyze(pattern).is_err() {
            *self = match self {
                Factorization::Eliminated(_) => Factorization::Sparse(Box::default()),
                _ => Factorization::Dense(DenseLu::default()),
            };
            if self.solver().analyze(pattern).is_err() {
                *self = Factorization::Dense(DenseLu::default());
                let _ = self.solver().analyze(pattern);
            }
        }
    }
}

/// Scratch space and factorization of one [`Problem`], reused across iterations and across solves
/// (the symbolic analysis of the sparse LU is done once, when the workspace is made). A solve with
/// a workspace does not allocate, except to grow the mismatch history.
#[derive(Debug)]
pub struct Workspace {
    state: State,
    values: Vec<f64>,
    dx: Vec<f64>,
    x: Vec<f64>,
    x_try: Vec<f64>,
    /// `1/V_root` of each row at the last factorization (symmetric path).
    row_scale: Vec<f64>,
    factorization: Factorization,
    /// Fingerprint of the pattern the factorization was analyzed for (None: not yet).
    analyzed: Option<u64>,
    /// The kept reference factorization ([`Problem::keep_reference`]), if any.
    reference: Option<Box<Reference>>,
    outcome: Outcome,
}

/// A factorization kept across solves: of the Jacobian at a reference state, as a chord run's
/// first factorization makes it there ([`System::assemble`]'s `predict`), with the values it
/// factored. A later run whose first Jacobian differs from it in at most
/// [`RowUpdate::MAX_ROWS`] rows — a line outage started from the base case's solution changes
/// the rows of the line's ends only — corrects it by Woodbury's identity instead of factoring.
#[derive(Debug)]
struct Reference {
    /// The pattern it was made on.
    pattern_id: u64,
    /// The values factored (rows scaled by `row_scale`), in pattern order.
    values: Vec<f64>,
    /// The row scaling of the factored matrix (all ones when not scaled).
    row_scale: Vec<f64>,
    factorization: Factorization,
    /// The correction for the present run's matrix.
    update: RowUpdate,
}

impl Workspace {
    /// The outcome of the last solve made with this workspace.
    pub fn outcome(&self) -> &Outcome {
        &self.outcome
    }

    /// True when a sparse factorization (LU or LDLᵀ) is in use.
    pub fn is_sparse(&self) -> bool {
        !matches!(self.factorization, Factorization::Dense(_))
    }

    /// True when the sparse LDLᵀ of the symmetric scaled Jacobian is in use.
    pub fn is_symmetric(&self) -> bool {
        matches!(self.factorization, Factorization::Symmetric(_))
    }

    /// Makes this workspace the one [`Problem::workspace`] gives for `problem` and `kind`, keeping
    /// its reference factorization ([`Problem::keep_reference`]; a reference made on another
    /// pattern is never used).
    pub fn renew(&mut self, problem: &Problem, kind: SolverKind) {
        let reference = self.reference.take();
        *self = problem.workspace(kind);
        self.reference = reference;
    }

    /// Frees the factorization and its symbolic analysis (on a sparse path, most of the
    /// workspace's memory), and the reference factorization; the scratch stays. The next solve
    /// analyzes the pattern again. For a workspace whose last solve is done, before work that
    /// wants the memory (the report of a one-shot solve).
    pub(crate) fn release_factorization(&mut self) {
        self.factorization = Factorization::new(self.factorization.kind());
        self.analyzed = None;
        self.reference = None;
    }

    /// True when a reference factorization is kept ([`Problem::keep_reference`]).
    pub fn has_reference(&self) -> bool {
        self.reference.is_some()
    }

    /// True when the bordered factorization is in use: LDLᵀ of the scaled Jacobian's symmetric
    /// balance block, with the few ratio unknowns as a dense Schur complement.
    pub fn is_bordered(&self) -> bool {
        matches!(self.factorization, Factorization::Bordered(_))
    }

    /// True when the eliminated LDLᵀ is in use: the ratio unknowns of PFCs in series with their
    /// controlled lines eliminated locally, and LDLᵀ of the symmetric rest.
    pub fn is_eliminated(&self) -> bool {
        matches!(self.factorization, Factorization::Eliminated(_))
    }
}

/// The factorization a new workspace uses, as [`Problem::workspace`] chooses it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FactorizationKind {
    Dense,
    Sparse,
    Symmetric,
    /// With the border's order.
    Bordered(usize),
    /// With the border's order.
    Eliminated(usize),
}

impl Factorization {
    /// A new factorization of `kind`, not yet analyzed.
    fn new(kind: FactorizationKind) -> Factorization {
        match kind {
            FactorizationKind::Dense => Factorization::Dense(DenseLu::default()),
            FactorizationKind::Symmetric => Factorization::Symmetric(Box::default()),
            FactorizationKind::Bordered(border) => {
                Factorization::Bordered(Box::new(BorderedLdlt::new(border)))
            }
            FactorizationKind::Eliminated(border) => {
                Factorization::Eliminated(Box::new(EliminatedLdlt::new(border)))
            }
            FactorizationKind::Sparse => Factorization::Sparse(Box::default()),
        }
    }

    fn kind(&self) -> FactorizationKind {
        match self {
            Factorization::Dense(_) => FactorizationKind::Dense,
            Factorization::Sparse(_) => FactorizationKind::Sparse,
            Factorization::Symmetric(_) => FactorizationKind::Symmetric,
            Factorization::Bordered(b) => FactorizationKind::Bordered(b.border()),
            Factorization::Eliminated(b) => FactorizationKind::Eliminated(b.border()),
        }
    }
}

impl Workspace {
    /// True when this workspace still uses the factorization a new workspace of `problem` for
    /// `kind` would ([`Problem::workspace`]): a solve can switch the symmetric or bordered LDLᵀ
    /// to the LU for good, or a structurally singular pattern the sparse factorization to the
    /// dense one.
    pub fn is_fresh_for(&self, problem: &Problem, kind: SolverKind) -> bool {
        self.factorization.kind() == problem.factorization_kind(kind)
    }
}

impl Problem {
    /// The factorization a new workspace for `kind` uses: dense up to the threshold; above it
    /// the symmetric LDLᵀ without ratio unknowns; with them (laid out after the voltages, each
    /// with its control row at the same index, so the last rows and columns are the border) the
    /// eliminated LDLᵀ when every one is a PFC in series with its line
    /// ([`Self::border_eliminable`]), else the bordered LDLᵀ with a few, the sparse LU otherwise.
    fn factorization_kind(&self, kind: SolverKind) -> FactorizationKind {
        let sparse = match kind {
            SolverKind::Auto => self.dim() > DENSE_MAX_UNKNOWNS,
            SolverKind::Dense => false,
            SolverKind::Sparse => true,
        };
        let m = self.dim();
        let layout = self.system.layout();
        let border = layout.ratio_unknown.iter().flatten().count();
        let last_are_ratios = layout.unknowns[m - border..]
            .iter()
            .all(|u| matches!(u, Unknown::Ratio(_)));
        if !sparse {
            FactorizationKind::Dense
        } else if border == 0 {
            FactorizationKind::Symmetric
        } else if last_are_ratios && self.border_eliminable(m - border) {
            FactorizationKind::Eliminated(border)
        } else if last_are_ratios && BorderedLdlt::worthwhile(m, border) {
            FactorizationKind::Bordered(border)
        } else {
            FactorizationKind::Sparse
        }
    }

    /// True when every row from `first` on is the control row of a PFC in power mode whose output
    /// bus is a junction in series with the controlled line: a bus of fixed power whose only line
    /// is that line, its power measured there. Then each ratio column and control row can be
    /// eliminated locally and what is left is symmetric ([`EliminatedLdlt`], whose module
    /// documentation derives it); the factorization still checks it numerically and falls back
    /// to the LU when it does not hold.
    fn border_eliminable(&self, first: usize) -> bool {
        let layout = self.system.layout();
        layout.equations[first..].iter().all(|eq| match *eq {
            Equation::Control(p) => {
                // Measured at its output, a bus whose only line is the controlled one, and
                // hanging on the input through this PFC (`V_j = V_x·(1 + n)`): were the junction
                // its group's root, `V_x = V_j/(1 + n)` would put the ratio column in the
                // input's rows as well.
                let at = self.net.pfcs[p.0].output;
                self.system.fixed_by(at) == Some(p)
                    && matches!(self.net.buses[at.0], PuBus::P { .. })
                    && layout.parent[at.0]
                        .is_some_and(|tie| tie.converter == Converter::Pfc(p) && tie.exponent > 0.0)
            }
            _ => false,
        })
    }

    /// A workspace for this problem, with the factorization `kind` resolves to.
    pub fn workspace(&self, kind: SolverKind) -> Workspace {
        let mut state = State::default();
        self.system.alloc_state(&self.net, &mut state);
        let m = self.dim();
        Workspace {
            state,
            // Each written before it is read (the Jacobian's values by each fill, the step and
            // the trial point at each iteration, the start by each solve): NaN until then, a
            // fill that is not a byte pattern (a zeroed allocation is cleared byte by byte).
            values: vec![f64::NAN; self.system.pattern().nnz()],
            dx: vec![f64::NAN; m],
            x: Vec::with_capacity(m),
            x_try: vec![f64::NAN; m],
            factorization: Factorization::new(self.factorization_kind(kind)),
            row_scale: vec![1.0; m],
            analyzed: None,
            reference: None,
            outcome: Outcome::empty(),
        }
    }

    /// Runs Newton–Raphson from the start of [`Self::initial_guess`] (allocates a workspace).
    pub fn solve(&self, options: &SolveOptions) -> Outcome {
        let mut ws = self.workspace(options.solver);
        self.solve_in(&mut ws, options);
        ws.outcome
    }

    /// Runs Newton–Raphson from [`Self::initial_guess`] in a reused workspace (made by
    /// [`Self::workspace`] for this problem or one of the same pattern); the outcome stays in it.
    pub fn solve_in<'w>(&self, ws: &'w mut Workspace, options: &SolveOptions) -> &'w Outcome {
        let mut x = std::mem::take(&mut ws.x);
        self.fill_initial_guess(&mut x);
        ws.x = x;
        self.run(ws, options);
        &ws.outcome
    }

    /// Runs Newton–Raphson from `x0` (a warm start, e.g. the previous solution of a time series)
    /// in a reused workspace.
    pub fn solve_from_in<'w>(
        &self,
        ws: &'w mut Workspace,
        x0: &[f64],
        options: &SolveOptions,
    ) -> Result<&'w Outcome, DimensionMismatch> {
        self.check_dim(x0)?;
        ws.x.clear();
        ws.x.extend_from_slice(x0);
        self.run(ws, options);
        Ok(&ws.outcome)
    }

    /// True when `ws` has this problem's sizes (else it is a workspace of another problem).
    fn fits(&self, ws: &Workspace) -> bool {
        ws.state.v.len() == self.net.n_bus()
            && ws.state.n.len() == self.net.n_converters()
            && ws.values.len() == self.system.pattern().nnz()
            && ws.dx.len() == self.dim()
    }

    /// The Newton loop on `ws.x`, with one restart from moved ratios after a singular start.
    fn run(&self, ws: &mut Workspace, options: &SolveOptions) {
        if !self.fits(ws) {
            // A workspace of another problem: a fresh one, keeping the start given.
            let x = std::mem::take(&mut ws.x);
            *ws = self.workspace(options.solver);
            ws.x = x;
        }
        if ws.analyzed != Some(self.system.pattern_id()) {
            ws.factorization.analyze(self.system.pattern());
            ws.analyzed = Some(self.system.pattern_id());
        }
        self.newton(ws, options);
        // Singular before the first step: `ws.x` is still the start (no step was taken).
        let singular_start = matches!(ws.outcome.termination, Termination::SingularJacobian { .. })
            && ws.outcome.iterations == 0;
        if singular_start && self.system.layout().ratio_unknown.iter().any(Option::is_some) {
            let first = ws.outcome.clone();
            let ratios = self.system.layout().ratio_unknown.iter().flatten().copied();
            for (k, j) in ratios.enumerate() {
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                ws.x[j] += sign * 0.01 * (1 + k % 4) as f64;
            }
            self.newton(ws, options);
            if matches!(ws.outcome.termination, Termination::SingularJacobian { .. }) {
                ws.outcome = first;
            } else {
                ws.outcome.restarts = 1;
            }
        }
    }

    /// Newton–Raphson with backtracking from `ws.x`; the result into `ws.outcome`.
    fn newton(&self, ws: &mut Workspace, options: &SolveOptions) {
        let m = self.dim();
        let Workspace {
            state: st,
            values,
            dx,
            x,
            x_try,
            row_scale,
            factorization,
            reference,
            outcome,
            ..
        } = ws;
        outcome.mismatch_history.clear();
        outcome.restarts = 0;
        // The step policy depends on the problem, not on the factorization: the dense and the
        // sparse solver take the same steps (to round-off), so whether a case solves does not
        // depend on `--solver`. Chord steps above the size where the sparse path pays.
        let chord = m > DENSE_MAX_UNKNOWNS;
        let tol = options.tolerance_pu;
        let mut iterations = 0;
        let (mut factored, mut factorizations, mut last_ratio) = (false, 0usize, f64::INFINITY);
        // The present factorization is the kept reference corrected for a few rows.
        let (mut corrected, mut reference_updates) = (false, 0usize);
        self.system.state(&self.net, x, st);
        let mut res = self.system.evaluate(&self.net, st, tol);
        let termination = loop {
            outcome.mismatch_history.push(res.worst);
            if !res.worst.is_finite() {
                break Termination::Diverged {
                    reason: Divergence::NonFiniteMismatch,
                };
            }
            if res.converged {
                break Termination::Converged;
            }
            if iterations == options.max_iterations {
                break self
                    .ill_conditioned(st, tol)
                    .unwrap_or(Termination::MaxIterations);
            }
            // Chord step on the sparse path: keep the last factorization while the mismatch still
            // falls at least tenfold per step; refactor otherwise, or when its step is rejected.
            // Also refactor when, at the last step's rate, more chord steps would remain than a
            // fresh factorization (worth about CHORD_FACTOR_STEPS steps) and two Newton steps cost.
            let remaining = (tol / res.worst).ln() / last_ratio.ln();
            let mut stale =
                chord && factored && last_ratio <= CHORD_CONTRACTION && remaining <= 2.0 + CHORD_FACTOR_STEPS;
            let mut accepted = None;
            let mut first_reason = None;
            // The present factorization anticipates the solution (the first one of the run).
            let mut anticipated = false;
            let singular = loop {
                if !stale {
                    // The first factorization of a chord run anticipates the solution; it may be
                    // the kept reference, corrected.
                    let predict = chord && !factored;
                    corrected = predict
                        && reference
                            .as_deref_mut()
                            .is_some_and(|r| self.correct_reference(st, values, row_scale, r));
                    if corrected {
                        reference_updates += 1;
                    } else {
                        if let Err(column) =
                            self.factor_jacobian(st, predict, values, row_scale, factorization)
                        {
                            break Some(column);
                        }
                        factorizations += 1;
                    }
                    factored = true;
                    anticipated = predict;
                }
                if corrected || factorization.scaled() {
                    for ((d, f), s) in dx.iter_mut().zip(&st.f).zip(row_scale.iter()) {
                        *d = -f * s;
                    }
                } else {
                    for (d, f) in dx.iter_mut().zip(&st.f) {
                        *d = -f;
                    }
                }
                match (corrected, reference.as_deref_mut()) {
                    (true, Some(r)) => r.update.solve_in_place(r.factorization.solver(), dx),
                    _ => factorization.solver().solve_in_place(dx),
                }
                if let Some(column) = dx.iter().position(|d| !d.is_finite()) {
                    if stale {
                        stale = false;
                        continue;
                    }
                    break Some(column);
                }
                // Backtracking on ‖F‖₂: full step first.
                let mut alpha = 1.0;
                let floor = self.system.domain_floor();
                for _ in 0..=MAX_HALVINGS {
                    // The trial point, and whether every unknown is inside its domain (almost
                    // always: the kinds are looked at only to report the first one outside).
                    let mut inside = true;
                    for (((t, &xk), &d), &lo) in x_try.iter_mut().zip(x.iter()).zip(dx.iter()).zip(floor) {
                        *t = xk + alpha * d;
                        inside &= t.is_finite() & (*t > lo);
                    }
                    let outside = if inside { None } else { self.out_of_domain(x_try) };
                    match outside {
                        Some(reason) => {
                            first_reason.get_or_insert(reason);
                        }
                        None => {
                            self.system.state(&self.net, x_try, st);
                            let r = self.system.evaluate(&self.net, st, tol);
                            if r.merit.is_finite() && (r.merit < res.merit || r.converged) {
                                accepted = Some(r);
                                break;
                            }
                            first_reason.get_or_insert(Divergence::NoDescent);
                        }
                    }
                    if stale {
                        // A stale direction is not worth damping: refactor at x instead.
                        break;
                    }
                    alpha *= 0.5;
                }
                // A stale or anticipated direction that no step along reduces the mismatch is
                // not given up on: the exact Jacobian at x is factored and tried instead.
                if accepted.is_none() && (stale || anticipated) {
                    stale = false;
                    anticipated = false;
                    first_reason = None;
                    self.system.state(&self.net, x, st);
                    self.system.evaluate(&self.net, st, tol);
                    continue;
                }
                break None;
            };
            if let Some(column) = singular {
                break Termination::SingularJacobian { column };
            }
            if let Some(r) = &accepted {
                last_ratio = r.worst / res.worst;
            }
            iterations += 1;
            match accepted {
                Some(r) => {
                    std::mem::swap(x, x_try);
                    res = r;
                }
                None => {
                    // Restore the state of the last accepted iterate for the report.
                    self.system.state(&self.net, x, st);
                    self.system.evaluate(&self.net, st, tol);
                    let reason = first_reason.unwrap_or(Divergence::NoDescent);
                    break self
                        .ill_conditioned(st, tol)
                        .unwrap_or(Termination::Diverged { reason });
                }
            }
        };
        let termination = self.check_reach(termination, x);
        outcome.termination = termination;
        outcome.iterations = iterations;
        outcome.factorizations = factorizations;
        outcome.reference_updates = reference_updates;
        outcome.worst_row = res.worst_row;
        outcome.x.clone_from(x);
        outcome.v_pu.clone_from(&st.v);
        let n_pfc = self.net.pfcs.len();
        outcome.n_h.clear();
        outcome.n_h.extend_from_slice(&st.n[..n_pfc]);
        outcome.dcdc_n.clear();
        outcome.dcdc_n.extend_from_slice(&st.n[n_pfc..]);
    }

    /// When the worst unconverged row's floor is above [`ROUNDOFF_FLOOR_MAX_PU`] (and the
    /// tolerance), the failure is one of precision: name the row and its stiffest line.
    fn ill_conditioned(&self, st: &mut State, tol: f64) -> Option<Termination> {
        // The round-off floors, which the residual computes only where they decide.
        self.system.floors(&self.net, st, tol);
        let (mut best, mut row) = (0.0, None);
        for r in 0..self.dim() {
            let (f, floor) = (st.f[r].abs(), st.floor[r]);
            if f > tol && floor > ROUNDOFF_FLOOR_MAX_PU.max(tol) && floor > best {
                best = floor;
                row = Some(r);
            }
        }
        let r = row?;
        let line = match self.system.layout().equations[r] {
            Equation::Balance(_) | Equation::Throughput(_) | Equation::Rating(_) => {
                match self.system.layout().equations[r] {
                    Equation::Balance(gi) => self.system.layout().members(gi),
                    Equation::Throughput(e) => self.system.layout().beyond[e.0].as_slice(),
                    Equation::Rating(p) => self.system.layout().pfc_beyond[p.0].as_slice(),
                    Equation::Control(_) => &[],
                }
                .iter()
                .flat_map(|&b| self.lines_at(b).iter().copied())
                .max_by(|a, b| {
                    self.net.lines[a.0]
                        .g_series_pu
                        .total_cmp(&self.net.lines[b.0].g_series_pu)
                })
            }
            Equation::Control(p) => Some(System::control(&self.net, p).0),
        };
        Some(Termination::IllConditioned {
            row: r,
            line,
            floor_pu: st.floor[r],
            mismatch_pu: st.f[r].abs(),
        })
    }

    fn out_of_domain(&self, x: &[f64]) -> Option<Divergence> {
        // Almost always every unknown is inside: one pass over the bounds, the kinds only to
        // report the first one outside.
        let floor = self.system.domain_floor();
        if x.iter()
            .zip(floor)
            .all(|(&value, &lo)| value.is_finite() && value > lo)
        {
            return None;
        }
        for (u, &value) in self.system.layout().unknowns.iter().zip(x) {
            match *u {
                Unknown::Voltage(bus) if !(value.is_finite() && value > 0.0) => {
                    return Some(Divergence::Voltage { bus, value });
                }
                Unknown::Ratio(converter) if !(value.is_finite() && value > -1.0) => {
                    return Some(Divergence::Ratio { converter, value });
                }
                _ => {}
            }
        }
        None
    }

    /// A converter whose ratio unknown ended beyond its limits turns the stop reason into
    /// [`Termination::TargetOutOfReach`]: a converged state it cannot realise, or a failure caused by
    /// driving the ratio away.
    fn check_reach(&self, termination: Termination, x: &[f64]) -> Termination {
        if matches!(
            termination,
            Termination::SingularJacobian { .. } | Termination::IllConditioned { .. }
        ) {
            return termination;
        }
        for (u, &n) in self.system.layout().unknowns.iter().zip(x) {
            if let Unknown::Ratio(converter) = *u {
                let (lo, hi) = self.net.converter_range(converter);
                if n.is_finite() && (n > hi || n < lo) {
                    return Termination::TargetOutOfReach { converter };
                }
            }
        }
        termination
    }
}

impl Problem {
    /// Factors the Jacobian at `x` (exactly there: no chord, no prediction) in `ws`, for tangent
    /// and adjoint solves ([`Workspace::solve_tangent`], [`Workspace::solve_adjoint`]). The symbolic
    /// analysis of the workspace is reused. Errors give the column without a pivot.
    pub fn factor_at(&self, ws: &mut Workspace, x: &[f64]) -> Result<(), usize> {
        self.check_dim(x).map_err(|_| 0usize)?;
        if !self.fits(ws) {
            *ws = self.workspace(SolverKind::Auto);
        }
        if ws.analyzed != Some(self.system.pattern_id()) {
            ws.factorization.analyze(self.system.pattern());
            ws.analyzed = Some(self.system.pattern_id());
        }
        let Workspace {
            state: st,
            values,
            row_scale,
            factorization,
            ..
        } = ws;
        self.system.state(&self.net, x, st);
        self.factor_jacobian(st, false, values, row_scale, factorization)
    }

    /// Keeps in `ws` the factorization a chord run started at `x` makes first (the Jacobian there,
    /// anticipating the solution), for the solves that follow in `ws`: a run whose first
    /// Jacobian differs from it in at most [`RowUpdate::MAX_ROWS`] rows — this problem with a
    /// line taken out in place ([`Problem::set_line`]), started at the same `x` — solves with it
    /// corrected by Woodbury's identity instead of a factorization of its own
    /// ([`Outcome::reference_updates`] counts them). The steps are then those of its own
    /// factorization up to round-off, so the result is the same to the solver's tolerance, not
    /// bit for bit. Nothing is kept for a problem on the dense path (no chord steps). Errors give
    /// the column without a pivot (nothing is kept).
    pub fn keep_reference(&self, ws: &mut Workspace, x: &[f64]) -> Result<(), usize> {
        ws.reference = None;
        self.check_dim(x).map_err(|_| 0usize)?;
        if self.dim() <= DENSE_MAX_UNKNOWNS {
            return Ok(());
        }
        if !self.fits(ws) {
            *ws = self.workspace(SolverKind::Auto);
        }
        let pattern = self.system.pattern();
        let kind = ws.factorization.kind();
        if kind == FactorizationKind::Dense {
            return Ok(());
        }
        let mut factorization = Factorization::new(kind);
        if factorization.solver().analyze(pattern).is_err() {
            return Err(0);
        }
        let mut values = vec![0.0; pattern.nnz()];
        let mut row_scale = vec![1.0; self.dim()];
        self.system.state(&self.net, x, &mut ws.state);
        self.system
            .jacobian_values(&self.net, &ws.state, true, &mut values);
        self.factor_values(&ws.state, &mut values, &mut row_scale, &mut factorization)?;
        ws.reference = Some(Box::new(Reference {
            pattern_id: self.system.pattern_id(),
            values,
            row_scale,
            factorization,
            update: RowUpdate::default(),
        }));
        Ok(())
    }

    /// Fills the anticipating Jacobian at `st` into `values`, scaled as `r`'s, and prepares
    /// `r`'s correction for it; true (with `row_scale` set to `r`'s) when it applies.
    fn correct_reference(
        &self,
        st: &State,
        values: &mut [f64],
        row_scale: &mut [f64],
        r: &mut Reference,
    ) -> bool {
        if r.pattern_id != self.system.pattern_id() || r.row_scale.len() != row_scale.len() {
            return false;
        }
        let pattern = self.system.pattern();
        self.system.jacobian_values(&self.net, st, true, values);
        for (v, &row) in values.iter_mut().zip(&pattern.row_idx) {
            *v *= r.row_scale[row];
        }
        if !r
            .update
            .prepare(pattern, &r.values, values, r.factorization.solver())
        {
            return false;
        }
        row_scale.copy_from_slice(&r.row_scale);
        true
    }

    /// Fills the Jacobian at `st` (see [`System::assemble`] for `predict`) and factors it. On the
    /// dense path of a small system the Jacobian is written straight into the dense LU's storage
    /// and `values` is left alone; otherwise it goes through `values` and [`Self::factor_values`].
    /// Errors give the column without a pivot.
    fn factor_jacobian(
        &self,
        st: &State,
        predict: bool,
        values: &mut [f64],
        row_scale: &mut [f64],
        factorization: &mut Factorization,
    ) -> Result<(), usize> {
        if let Factorization::Dense(lu) = factorization {
            if lu.n() == self.dim()
                && self
                    .system
                    .jacobian_dense(&self.net, st, predict, lu.zeroed_matrix())
            {
                return lu.factor_filled().map_err(|p| p.index);
            }
        }
        self.system.jacobian_values(&self.net, st, predict, values);
        self.factor_values(st, values, row_scale, factorization)
    }

    /// Factors the Jacobian whose values (filled at `st`) are in `values`. On the symmetric path
    /// `J = diag(V_root)·S` with `S` symmetric: the rows are scaled by `1/V_root` into
    /// `row_scale` and `S` is factored by LDLᵀ; when `S` is not definite enough for LDLᵀ without
    /// pivoting, the values are unscaled and the workspace switches to the sparse LU for good.
    /// The bordered path scales the same rows (its border, the control rows, keeps scale 1) and
    /// falls back the same way when the balance block or the Schur complement has no usable
    /// pivot, so that a singular Jacobian is reported by the LU as on the general path; the
    /// eliminated path too, and when a border column is not proportional to its row.
    /// Errors give the column without a pivot.
    fn factor_values(
        &self,
        st: &State,
        values: &mut [f64],
        row_scale: &mut [f64],
        factorization: &mut Factorization,
    ) -> Result<(), usize> {
        // `row_scale` is all ones except on the symmetric path (and back to ones when it ends).
        let pattern = self.system.pattern();
        if factorization.scaled() {
            let layout = self.system.layout();
            for (r, eq) in layout.equations.iter().enumerate() {
                row_scale[r] = match *eq {
                    Equation::Balance(g) => 1.0 / st.v[layout.groups[g].root.0],
                    _ => 1.0,
                };
            }
            for (v, &r) in values.iter_mut().zip(&pattern.row_idx) {
                *v *= row_scale[r];
            }
            if factorization.solver().factor(pattern, values).is_ok() {
                return Ok(());
            }
            for (v, &r) in values.iter_mut().zip(&pattern.row_idx) {
                *v /= row_scale[r];
            }
            row_scale.iter_mut().for_each(|s| *s = 1.0);
            *factorization = Factorization::Sparse(Box::default());
            let _ = factorization.solver().analyze(pattern);
        }
        factorization
            .solver()
            .factor(pattern, values)
            .map_err(|p| p.index)
    }
}

impl Workspace {
    /// Overwrites `b` with `J⁻¹ b` (a tangent), `J` as last factored by [`Problem::factor_at`].
    pub fn solve_tangent(&mut self, b: &mut [f64]) {
        if self.factorization.scaled() {
            // J = diag(1/s)·S: J⁻¹b = S⁻¹(s∘b).
            b.iter_mut().zip(&self.row_scale).for_each(|(x, s)| *x *= s);
        }
        self.factorization.solver().solve_in_place(b);
    }

    /// Overwrites `b` with `J⁻ᵀ b` (an adjoint), `J` as last factored by [`Problem::factor_at`].
    pub fn solve_adjoint(&mut self, b: &mut [f64]) {
        let scaled = self.factorization.scaled();
        self.factorization.solver().solve_transpose_in_place(b);
        if scaled {
            // S = diag(s)·J, so Jᵀ = Sᵀ·diag(s)⁻¹ and J⁻ᵀb = s∘(S⁻ᵀb) (S symmetric on the
            // plain path, not on the bordered and eliminated ones: hence the transpose solve).
            b.iter_mut().zip(&self.row_scale).for_each(|(x, s)| *x *= s);
        }
    }

    /// As [`Self::solve_tangent`] for `k` right-hand sides at once, stored one after the other in
    /// `b` (column-major, `b.len() = k · dim`): one blocked pass through the factors.
    pub fn solve_tangent_many(&mut self, b: &mut [f64], k: usize) {
        if k == 0 || b.is_empty() {
            return;
        }
        let m = b.len() / k;
        if self.factorization.scaled() {
            for col in b.chunks_exact_mut(m) {
                col.iter_mut().zip(&self.row_scale).for_each(|(x, s)| *x *= s);
            }
        }
        self.factorization.solver().solve_many_in_place(b, k);
    }

    /// As [`Self::solve_adjoint`] for `k` right-hand sides at once (column-major in `b`).
    pub fn solve_adjoint_many(&mut self, b: &mut [f64], k: usize) {
        if k == 0 || b.is_empty() {
            return;
        }
        let m = b.len() / k;
        let scaled = self.factorization.scaled();
        self.factorization.solver().solve_transpose_many_in_place(b, k);
        if scaled {
            for col in b.chunks_exact_mut(m) {
                col.iter_mut().zip(&self.row_scale).for_each(|(x, s)| *x *= s);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::{generate, GenerateOptions, Network, Problem, SolveOptions, SolverKind};

    #[test]
    fn a_released_factorization_is_analyzed_again_by_the_next_solve() {
        let grid = generate(&GenerateOptions::new(200, 1).with_pfcs(4)).unwrap();
        let problem = Problem::from_network(Network::from_grid(&grid));
        let opts = SolveOptions::default();
        for kind in [SolverKind::Sparse, SolverKind::Dense] {
            let mut ws = problem.workspace(kind);
            let first = problem.solve_in(&mut ws, &opts).clone();
            ws.release_factorization();
            let again = problem.solve_in(&mut ws, &opts);
            assert!(first.converged() && again.converged());
            assert_eq!(first.x, again.x, "{kind:?}");
        }
    }
}
