//! Newton–Raphson DC power flow with SPDC-PFCs in the Jacobian: pure numerics on a [`Network`].
//!
//! # Formulation
//!
//! Unknowns `x` and equations `F(x) = 0` are laid out by [`Layout`] (see [`crate::pfc`]):
//! the root voltage of every bus group without a slack, and `n_H` of every PFC in power mode.
//! From `x` the solver forms the ratios `n_e`, all bus voltages `V_b = V_root · m_b(n)` and
//!
//! ```text
//! I_b = Σ_j G_bj V_j = Σ_{j≠b} g_bj (V_b − V_j) + g_s,b V_b          (eq. 5, branch form)
//! P_b = V_b · I_b                                                    (eq. 7)
//! F_group = Σ_{b ∈ group} (P_b − P_b^sched(V_b))                     (eqs. 10, 17)
//! F_pfc   = −[V_a·(V_a − V_o)·g + V_a²·g_sh/2] − P*                  (eqs. 16, 20, 23)
//! ```
//!
//! with `a` the measuring end of the controlled line, `o` its other end, and
//! `P_b^sched = P_set − (V_b − V_set)/k` for a droop bus. The Jacobian `J = ∂F/∂x` follows from the
//! chain rule `J = (∂F/∂V) · (∂V/∂x)` with
//!
//! ```text
//! ∂P_b/∂V_c      = δ_bc · I_b + V_b · G_bc                           (eq. 14, up to sign)
//! ∂V_c/∂V_root   = m_c                   (c in the root's group, else 0)
//! ∂V_c/∂n_e      = ±V_c / (1 + n_e)      (e on the path to c, +1 from input to output)   (eqs. 21–22)
//! ∂F_pfc/∂V_a    = −(2·V_a·(g + g_sh/2) − V_o·g),   ∂F_pfc/∂V_o = V_a·g
//! ```
//!
//! The paper's eq. 22 is the special case of one PFC whose input is the line end:
//! `∂V_i/∂n_H = −V_k / (1 + n_H)²`. Each step solves `J · Δx = −F` (eq. 12) and sets
//! `x ← x + α·Δx` (eq. 11, with `α = 1` unless the line search below damps it). The paper writes
//! `J = −∂P/∂V` (eq. 13) together with `ΔP = P* − P` (eq. 10), whose product steps the wrong way,
//! and `ΔP_ij = P_ij − P*` (eq. 20); we use the consistent pair `F = P − P*`, `J = ∂F/∂x`, which
//! gives the same iterates as a correct reading.
//!
//! # Sparsity
//!
//! Every entry of `J` is a sum of the terms above, enumerated in a fixed order by
//! `Problem::assemble`: for a balance row, one term per stored entry `G_bc` of each member `b`
//! (plus one per ratio unknown on `c`'s path), for a control row four. The sparsity pattern
//! ([`CscPattern`]) and the position of every term in its value array are computed once per
//! problem; each iteration refills the values in O(nnz) and refactors them numerically. Nothing is
//! stored n × n: G is sparse ([`crate::network::Conductance`]), and the dense LU
//! ([`DenseLu`]) is used only for small systems ([`SolverKind::Auto`]).
//!
//! # Start, damping, termination
//!
//! - **Start**: every group root starts at the voltage set-point of its island (its slack's `v_pu`,
//!   or the mean `v_set_pu` of its droop buses), every ratio at its initial value. If the Jacobian is
//!   singular at the start and there are ratio unknowns, the ratios are moved by a deterministic
//!   0.01–0.04 and the iteration restarts once (a symmetric start can be exactly singular).
//! - **Damping**: a step that leaves the domain (`V ≤ 0`, `1 + n ≤ 0`, non-finite) or does not reduce
//!   `‖F‖₂` is halved, up to 12 times (backtracking line search on the mismatch).
//! - **Convergence**: every equation's `|F_r|` below [`SolveOptions::tolerance_pu`], or below its
//!   round-off floor `2ε · Σ|terms|` where that floor is itself at most [`ROUNDOFF_FLOOR_MAX_PU`]
//!   (1e-8 pu). A floor above that — a line so short that double precision cannot resolve its
//!   current — ends in [`Termination::IllConditioned`], naming the line.
//!
//! The [`Outcome`] keeps the stop reason, the last state and the mismatch history, whatever the
//! reason.

use nalgebra::DMatrix;

use crate::linalg::{CscPattern, DenseLu, LinearSolver, SparseLdlt, SparseLu};
use crate::network::{BusIx, LineIx, Network, PfcIx, PuBus, PuPfcControl};
use crate::pfc::{Equation, Layout, Unknown};

/// Which factorization solves the Newton step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SolverKind {
    /// Dense LU up to [`DENSE_MAX_UNKNOWNS`] unknowns, sparse LU above (measured crossover).
    #[default]
    Auto,
    /// Dense LU with partial pivoting (O(m²) memory, O(m³) time).
    Dense,
    /// faer's sparse LU with a fill-reducing ordering, analyzed once per problem.
    Sparse,
}

/// Largest number of unknowns for which [`SolverKind::Auto`] picks the dense LU.
pub const DENSE_MAX_UNKNOWNS: usize = 12;

/// Largest round-off floor (pu) below which a mismatch counts as converged although above the
/// tolerance: a floor above this means the equation cannot be checked to engineering precision.
pub const ROUNDOFF_FLOOR_MAX_PU: f64 = 1e-8;

/// A chord step (reusing the last factorization) is taken only while the previous step cut the
/// largest mismatch at least by this factor.
const CHORD_CONTRACTION: f64 = 0.1;

/// The cost of one numeric factorization, in chord steps (a solve plus a residual evaluation), as
/// measured on generated grids of 1,000–100,000 buses (4–6).
const CHORD_FACTOR_STEPS: f64 = 4.0;

/// Which factorization a workspace holds (for the step policy).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FactorizationKind {
    Dense,
    Sparse,
}

/// Step halvings of the line search before it gives up.
const MAX_HALVINGS: usize = 12;

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// Converged when every equation's mismatch is below this, pu power. Default 1e-10.
    ///
    /// An equation whose mismatch is below its own round-off floor (2 ε times the size of the
    /// terms it sums) also counts as converged, provided that floor is at most
    /// [`ROUNDOFF_FLOOR_MAX_PU`]: with very small resistances (large conductances) a fixed
    /// tolerance can be below what double precision can resolve.
    pub tolerance_pu: f64,
    /// Newton iterations allowed. Default 20.
    pub max_iterations: usize,
    /// Factorization. Default [`SolverKind::Auto`].
    pub solver: SolverKind,
    /// A target beyond a converter's limits (PFC `n_h_min`/`n_h_max`/`rating_mw`, DC/DC
    /// `ratio_min`/`ratio_max`) is an error when true; by default the converter is held at the
    /// binding limit and its target reported as not met, like a PV bus at its reactive limit.
    pub strict_limits: bool,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            tolerance_pu: 1e-10,
            max_iterations: 20,
            solver: SolverKind::Auto,
            strict_limits: false,
        }
    }
}

/// Why the iteration stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// Largest mismatch below the tolerance.
    Converged,
    /// Iteration limit reached.
    MaxIterations,
    /// The iterate left the domain (non-finite, non-positive voltage, `1 + n_H ≤ 0`).
    Diverged {
        /// What happened.
        reason: Divergence,
    },
    /// The Jacobian had no pivot for this column (see [`Layout::unknowns`]).
    SingularJacobian {
        /// Column index.
        column: usize,
    },
    /// A PFC in power mode needs `|n_H|` beyond its limit (at the solution, or where the iteration
    /// failed).
    TargetOutOfReach {
        /// The PFC.
        pfc: PfcIx,
    },
    /// An equation could not be brought below the tolerance because its round-off floor is above
    /// [`ROUNDOFF_FLOOR_MAX_PU`]: the line named has so small a resistance, next to the grid's other
    /// lines, that double precision cannot resolve its current.
    IllConditioned {
        /// The equation (row).
        row: usize,
        /// The line with the largest conductance in that equation.
        line: Option<LineIx>,
        /// The equation's round-off floor, pu.
        floor_pu: f64,
        /// Its mismatch, pu.
        mismatch_pu: f64,
    },
}

/// How an iterate left the domain of the power flow equations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Divergence {
    /// The mismatch became infinite or NaN.
    NonFiniteMismatch,
    /// A group root voltage became non-positive or non-finite.
    Voltage {
        /// The bus.
        bus: BusIx,
        /// Its value, pu.
        value: f64,
    },
    /// A ratio left `1 + n_H > 0` or became non-finite.
    Ratio {
        /// The PFC.
        pfc: PfcIx,
        /// Its value.
        value: f64,
    },
    /// No step along the Newton direction, down to 2⁻¹² of it, reduced the mismatch.
    NoDescent,
}

/// The result of a Newton run: stop reason, last state and history.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// Why it stopped.
    pub termination: Termination,
    /// Newton steps taken.
    pub iterations: usize,
    /// Largest mismatch (pu) at each iterate, starting with the initial guess.
    pub mismatch_history: Vec<f64>,
    /// The last unknown vector.
    pub x: Vec<f64>,
    /// All bus voltages at the last iterate, pu, by bus index.
    pub v_pu: Vec<f64>,
    /// All PFC ratios at the last iterate, by PFC index.
    pub n_h: Vec<f64>,
    /// Row of the largest mismatch at the last iterate (see [`Layout::equations`]).
    pub worst_row: Option<usize>,
    /// Restarts from a moved ratio start after a singular start (0 or 1).
    pub restarts: usize,
    /// Numeric factorizations of the Jacobian (fewer than `iterations` when chord steps reused one).
    pub factorizations: usize,
}

impl Outcome {
    /// Largest mismatch at the last evaluated iterate, pu.
    pub fn max_mismatch_pu(&self) -> f64 {
        self.mismatch_history.last().copied().unwrap_or(f64::NAN)
    }

    /// True when converged.
    pub fn converged(&self) -> bool {
        self.termination == Termination::Converged
    }

    fn empty() -> Outcome {
        Outcome {
            termination: Termination::MaxIterations,
            iterations: 0,
            mismatch_history: Vec::new(),
            x: Vec::new(),
            v_pu: Vec::new(),
            n_h: Vec::new(),
            worst_row: None,
            restarts: 0,
            factorizations: 0,
        }
    }
}

/// A set-point change that would change a [`Problem`]'s structure, or names no element.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SetPointError {
    /// The new setting is of another bus type (slack, P, droop): a new problem is needed.
    #[error("bus {} would change type; build a new problem", bus.0)]
    BusKind {
        /// The bus.
        bus: BusIx,
    },
    /// The PFC is not in the mode the setting needs (power for a target, fixed for a ratio).
    #[error("pfc {} is not in the mode this setting needs; build a new problem", pfc.0)]
    PfcMode {
        /// The PFC.
        pfc: PfcIx,
    },
    /// The index is beyond the network's elements.
    #[error("no such element")]
    OutOfRange,
}

/// `x` does not have one entry per unknown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the vector has {got} entries, the problem has {expected} unknowns")]
pub struct DimensionMismatch {
    /// Number of unknowns.
    pub expected: usize,
    /// Length given.
    pub got: usize,
}

/// FNV-1a over the pattern's dimensions and indices.
fn fingerprint(p: &CscPattern) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for x in std::iter::once(p.n)
        .chain(p.col_ptr.iter().copied())
        .chain(p.row_idx.iter().copied())
    {
        h ^= x as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The state derived from an unknown vector: ratios, voltages, currents.
#[derive(Debug, Clone, Default)]
struct State {
    /// `n_e` of every PFC.
    n_h: Vec<f64>,
    /// `1 + n_e`.
    t: Vec<f64>,
    /// `m_b`: `V_b / V_root`.
    m: Vec<f64>,
    /// `V_b`.
    v: Vec<f64>,
    /// `I_b = (G·V)_b`.
    cur: Vec<f64>,
    /// `Σ_j g_bj (|V_b| + |V_j|)`, for the round-off floor.
    size: Vec<f64>,
    /// `F_r`.
    f: Vec<f64>,
    /// Round-off floor of each row.
    floor: Vec<f64>,
}

/// What a residual evaluation found.
#[derive(Debug, Clone, Copy)]
struct Residual {
    /// Largest `|F_r|` (NaN if any is NaN).
    worst: f64,
    /// Its row.
    worst_row: Option<usize>,
    /// `Σ F_r²`.
    merit: f64,
    /// Every row converged.
    converged: bool,
}

/// The factorization behind a [`Workspace`].
#[derive(Debug)]
enum Factorization {
    Dense(DenseLu),
    Sparse(Box<SparseLu>),
    /// LDLᵀ of the row-scaled symmetric Jacobian `diag(1/V_root)·J` (no ratio unknowns).
    Symmetric(Box<SparseLdlt>),
}

impl Factorization {
    fn solver(&mut self) -> &mut dyn LinearSolver {
        match self {
            Factorization::Dense(d) => d,
            Factorization::Sparse(s) => s.as_mut(),
            Factorization::Symmetric(s) => s.as_mut(),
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
    outcome: Outcome,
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
}

/// The power flow problem of one network: residual and analytic Jacobian over the unknowns.
#[derive(Debug, Clone)]
pub struct Problem {
    net: Network,
    layout: Layout,
    pattern: CscPattern,
    /// Position in the value array of every term of [`Self::assemble`], in its order.
    slots: Vec<usize>,
    /// A fingerprint of `pattern`, to tell whether a workspace was analyzed for it.
    pattern_id: u64,
    /// Start voltage of each group root.
    v_start: Vec<f64>,
    /// Lines at each bus: `line_at[line_ptr[b]..line_ptr[b + 1]]`.
    line_ptr: Vec<usize>,
    line_at: Vec<LineIx>,
}

impl Problem {
    /// Lays out the unknowns and equations of `net`, the Jacobian's sparsity pattern and the start
    /// (copies the network; see [`Self::from_network`]). O(N + lines + PFC path lengths), plus a
    /// sort of the Jacobian's terms.
    pub fn new(net: &Network) -> Self {
        Self::from_network(net.clone())
    }

    /// As [`Self::new`], taking the network.
    pub fn from_network(net: Network) -> Self {
        let layout = Layout::new(&net);
        let n = net.n_bus();
        let mut line_ptr = vec![0usize; n + 1];
        for l in &net.lines {
            line_ptr[l.from.0 + 1] += 1;
            line_ptr[l.to.0 + 1] += 1;
        }
        for b in 0..n {
            line_ptr[b + 1] += line_ptr[b];
        }
        let mut fill = line_ptr.clone();
        let mut line_at = vec![LineIx(0); line_ptr[n]];
        for (k, l) in net.lines.iter().enumerate() {
            for b in [l.from.0, l.to.0] {
                line_at[fill[b]] = LineIx(k);
                fill[b] += 1;
            }
        }
        let mut problem = Problem {
            net,
            layout,
            pattern: CscPattern::default(),
            slots: Vec::new(),
            pattern_id: 0,
            v_start: Vec::new(),
            line_ptr,
            line_at,
        };
        problem.v_start = problem.start_voltages();
        // The pattern: enumerate the terms once at the start state.
        let mut st = State::default();
        problem.alloc_state(&mut st);
        let x0 = problem.initial_guess();
        problem.state(&x0, &mut st);
        let mut pairs = Vec::new();
        problem.assemble(&st, false, &mut |r, c, _| pairs.push((r, c)));
        let (pattern, slots) = CscPattern::from_pairs(problem.dim(), &pairs);
        problem.pattern_id = fingerprint(&pattern);
        problem.pattern = pattern;
        problem.slots = slots;
        problem
    }

    /// The voltage each group root starts from: the set-point of its island (lines and PFCs
    /// together), i.e. its slack's `v_pu`, or else the mean `v_set_pu` of its droop buses.
    fn start_voltages(&self) -> Vec<f64> {
        let net = &self.net;
        let n = net.n_bus();
        // Union-find over lines and PFCs, with path halving.
        let mut up: Vec<usize> = (0..n).collect();
        fn find(up: &mut [usize], mut a: usize) -> usize {
            while up[a] != a {
                up[a] = up[up[a]];
                a = up[a];
            }
            a
        }
        let ends = net
            .lines
            .iter()
            .filter(|l| l.g_series_pu > 0.0)
            .map(|l| (l.from.0, l.to.0))
            .chain(
                net.pfcs
                    .iter()
                    .filter(|p| p.control != PuPfcControl::Out)
                    .map(|p| (p.input.0, p.output.0)),
            );
        for (a, b) in ends {
            let (ra, rb) = (find(&mut up, a), find(&mut up, b));
            up[ra] = rb;
        }
        // Per island: the first slack's voltage, or the sum and count of droop set-points.
        let mut slack: Vec<Option<f64>> = vec![None; n];
        let mut droop = vec![(0.0, 0usize); n];
        for (b, bus) in net.buses.iter().enumerate() {
            let r = find(&mut up, b);
            match *bus {
                // A bus out of service is a slack at 0 pu on its own: not a set-point.
                PuBus::Slack { v_pu } if v_pu > 0.0 => {
                    slack[r].get_or_insert(v_pu);
                }
                PuBus::Slack { .. } => {}
                PuBus::Droop { v_set_pu, .. } => {
                    droop[r].0 += v_set_pu;
                    droop[r].1 += 1;
                }
                PuBus::P { .. } => {}
            }
        }
        self.layout
            .groups
            .iter()
            .map(|g| {
                let r = find(&mut up, g.root.0);
                let (sum, count) = droop[r];
                slack[r].unwrap_or(if count > 0 { sum / count as f64 } else { 1.0 })
            })
            .collect()
    }

    /// Replaces bus `bus`'s set-points with `setting` of the same kind (a slack's voltage, a P bus's
    /// injection, a droop bus's law), keeping the structure: the pattern, its symbolic analysis in
    /// any [`Workspace`] of this problem, and the layout stay valid. O(1), or O(N) for a slack
    /// (the start voltages follow it).
    pub fn set_bus(&mut self, bus: BusIx, setting: PuBus) -> Result<(), SetPointError> {
        let current = self.net.buses.get(bus.0).ok_or(SetPointError::OutOfRange)?;
        if std::mem::discriminant(current) != std::mem::discriminant(&setting) {
            return Err(SetPointError::BusKind { bus });
        }
        self.net.buses[bus.0] = setting;
        if let PuBus::Slack { v_pu } = setting {
            let g = self.layout.group_of[bus.0];
            if self.layout.groups[g].root == bus {
                self.layout.groups[g].fixed_v_pu = Some(v_pu);
            }
            self.v_start = self.start_voltages();
        }
        Ok(())
    }

    /// Sets the target (pu) of PFC `pfc` in power or current mode, or the power set-point of a
    /// DC/DC converter in power mode.
    pub fn set_pfc_target(&mut self, pfc: PfcIx, target_pu: f64) -> Result<(), SetPointError> {
        match self.net.pfcs.get_mut(pfc.0).map(|p| &mut p.control) {
            Some(
                PuPfcControl::Power { target_pu: t, .. }
                | PuPfcControl::Current { target_pu: t, .. }
                | PuPfcControl::Throughput { target_pu: t, .. },
            ) => {
                *t = target_pu;
                Ok(())
            }
            Some(_) => Err(SetPointError::PfcMode { pfc }),
            None => Err(SetPointError::OutOfRange),
        }
    }

    /// Sets the ratio of PFC `pfc`, which must be in fixed mode.
    pub fn set_pfc_ratio(&mut self, pfc: PfcIx, n_h: f64) -> Result<(), SetPointError> {
        match self.net.pfcs.get_mut(pfc.0).map(|p| &mut p.control) {
            Some(PuPfcControl::Fixed { n_h: n }) => {
                *n = n_h;
                Ok(())
            }
            Some(_) => Err(SetPointError::PfcMode { pfc }),
            None => Err(SetPointError::OutOfRange),
        }
    }

    /// The layout (unknowns, equations, groups).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The network.
    pub fn network(&self) -> &Network {
        &self.net
    }

    /// Number of unknowns.
    pub fn dim(&self) -> usize {
        self.layout.dim()
    }

    /// The Jacobian's sparsity pattern (compressed sparse columns).
    pub fn pattern(&self) -> &CscPattern {
        &self.pattern
    }

    /// The lines at bus `b`.
    pub fn lines_at(&self, b: BusIx) -> &[LineIx] {
        &self.line_at[self.line_ptr[b.0]..self.line_ptr[b.0 + 1]]
    }

    /// Start: every root voltage at its island's set-point, every ratio at its initial value.
    pub fn initial_guess(&self) -> Vec<f64> {
        self.layout
            .unknowns
            .iter()
            .map(|u| match *u {
                Unknown::Voltage(b) => self.v_start[self.layout.group_of[b.0]],
                Unknown::Ratio(e) => match self.net.pfcs[e.0].control {
                    PuPfcControl::Power { n_h_initial, .. }
                    | PuPfcControl::Throughput { n_h_initial, .. } => n_h_initial,
                    _ => 0.0,
                },
            })
            .collect()
    }

    /// A workspace for this problem, with the factorization `kind` resolves to.
    pub fn workspace(&self, kind: SolverKind) -> Workspace {
        let sparse = match kind {
            SolverKind::Auto => self.dim() > DENSE_MAX_UNKNOWNS,
            SolverKind::Dense => false,
            SolverKind::Sparse => true,
        };
        let mut state = State::default();
        self.alloc_state(&mut state);
        let m = self.dim();
        Workspace {
            state,
            values: vec![0.0; self.pattern.nnz()],
            dx: vec![0.0; m],
            x: vec![0.0; m],
            x_try: vec![0.0; m],
            factorization: if !sparse {
                Factorization::Dense(DenseLu::default())
            } else if self.layout.ratio_unknown.iter().all(Option::is_none) {
                Factorization::Symmetric(Box::default())
            } else {
                Factorization::Sparse(Box::default())
            },
            row_scale: vec![1.0; m],
            analyzed: None,
            outcome: Outcome::empty(),
        }
    }

    fn alloc_state(&self, st: &mut State) {
        let (n, e, m) = (self.net.n_bus(), self.net.pfcs.len(), self.dim());
        st.n_h = vec![0.0; e];
        st.t = vec![1.0; e];
        st.m = vec![1.0; n];
        st.v = vec![1.0; n];
        st.cur = vec![0.0; n];
        st.size = vec![0.0; n];
        st.f = vec![0.0; m];
        st.floor = vec![0.0; m];
    }

    /// Ratios and voltages of all elements at `x`, then `I = G·V` in branch form.
    fn state(&self, x: &[f64], st: &mut State) {
        for (e, p) in self.net.pfcs.iter().enumerate() {
            let n = match p.control {
                PuPfcControl::Blocked | PuPfcControl::Out => 0.0,
                PuPfcControl::Fixed { n_h } => n_h,
                PuPfcControl::Power { .. }
                | PuPfcControl::Current { .. }
                | PuPfcControl::Throughput { .. } => self.layout.ratio_unknown[e].map_or(0.0, |j| x[j]),
            };
            st.n_h[e] = n;
            st.t[e] = 1.0 + n;
        }
        for g in &self.layout.groups {
            let v_root = g
                .fixed_v_pu
                .unwrap_or_else(|| g.voltage_unknown.map_or(1.0, |j| x[j]));
            for &b in &self.layout.order[g.start..g.end] {
                // Parents come first: V_b = V_parent · (1 + n)^(±1).
                let m = match self.layout.parent[b.0] {
                    None => 1.0,
                    Some(t) => {
                        let tp = st.t[t.pfc.0];
                        if t.exponent > 0.0 {
                            st.m[t.parent.0] * tp
                        } else {
                            st.m[t.parent.0] / tp
                        }
                    }
                };
                st.m[b.0] = m;
                st.v[b.0] = v_root * m;
            }
        }
        self.net.g.current_into(&st.v, &mut st.cur, &mut st.size);
    }

    /// The power set-point of a DC/DC converter in power mode, pu.
    fn throughput_target(&self, e: PfcIx) -> f64 {
        match self.net.pfcs[e.0].control {
            PuPfcControl::Throughput { target_pu, .. } => target_pu,
            _ => unreachable!("throughput equations exist only for DC/DC converters in power mode"),
        }
    }

    /// The line, measuring end, other end, target and whether it is a current target, of a
    /// control row.
    fn control(&self, e: PfcIx) -> (usize, usize, usize, f64, bool) {
        let (line, at, target_pu, current) = match self.net.pfcs[e.0].control {
            PuPfcControl::Power {
                line, at, target_pu, ..
            } => (line, at, target_pu, false),
            PuPfcControl::Current {
                line, at, target_pu, ..
            } => (line, at, target_pu, true),
            _ => unreachable!("control equations exist only for PFCs in power or current mode"),
        };
        let l = &self.net.lines[line.0];
        let o = if l.from == at { l.to.0 } else { l.from.0 };
        (line.0, at.0, o, target_pu, current)
    }

    /// Residual and round-off floor of every row into `st.f`, `st.floor`. Requires `state`.
    ///
    /// Row `r` is converged when `|F_r| ≤ tol`, or when `|F_r| ≤ floor_r ≤ 1e-8` pu, with
    /// `floor_r = 2ε · Σ|terms|`: `Σ_b (|V_b|·Σ_j g_bj(|V_b| + |V_j|) + g_s,b·V_b² + |P_b^sched|)`
    /// for a balance, `|V_a|·(|V_a| + |V_o|)·g + g_sh·V_a²/2 + |P*|` for a control row. The branch
    /// form of the current makes that the real resolution: each voltage difference is exact to one
    /// unit in the last place.
    fn evaluate(&self, st: &mut State, tol: f64) -> Residual {
        let eps2 = 2.0 * f64::EPSILON;
        let mut res = Residual {
            worst: 0.0,
            worst_row: None,
            merit: 0.0,
            converged: true,
        };
        let mut nan = false;
        for (r, eq) in self.layout.equations.iter().enumerate() {
            // Σ (V_b·I_b − P_b^sched) over some buses, and the size of its terms.
            let sum_over = |buses: &[BusIx]| {
                let (mut f, mut scale) = (0.0, 0.0);
                for &b in buses {
                    let v = st.v[b.0];
                    let sched = self.net.buses[b.0].scheduled(v).0;
                    f += v * st.cur[b.0] - sched;
                    scale += v.abs() * st.size[b.0] + self.net.g.shunt(b.0) * v * v + sched.abs();
                }
                (f, scale)
            };
            let (f, scale) = match *eq {
                Equation::Balance(gi) => sum_over(self.layout.members(gi)),
                Equation::Throughput(e) => {
                    let (f, scale) = sum_over(&self.layout.beyond[e.0]);
                    let target = self.throughput_target(e);
                    (
                        self.layout.throughput_sign[e.0] * f - target,
                        scale + target.abs(),
                    )
                }
                Equation::Control(e) => {
                    let (line, a, o, target, current) = self.control(e);
                    let l = &self.net.lines[line];
                    let (va, vo) = (st.v[a], st.v[o]);
                    if current {
                        // Series current into `at`: (V_o − V_a)·g − I*.
                        let scale = (va.abs() + vo.abs()) * l.g_series_pu + target.abs();
                        ((vo - va) * l.g_series_pu - target, scale)
                    } else {
                        let scale = va.abs() * (va.abs() + vo.abs()) * l.g_series_pu
                            + 0.5 * l.g_shunt_pu * va * va
                            + target.abs();
                        (-l.p_into(va, vo) - target, scale)
                    }
                }
            };
            let floor = eps2 * scale;
            st.f[r] = f;
            st.floor[r] = floor;
            let af = f.abs();
            if f.is_nan() {
                nan = true;
                res.worst_row = Some(r);
            } else if !nan && (af > res.worst || res.worst_row.is_none()) {
                res.worst = af;
                res.worst_row = Some(r);
            }
            res.merit += f * f;
            res.converged &= af <= tol || (af <= floor && floor <= ROUNDOFF_FLOOR_MAX_PU);
        }
        if nan {
            res.worst = f64::NAN;
            res.converged = false;
        }
        res
    }

    /// Enumerates every term of the Jacobian at the state `st` as `(row, column, value)`, in a
    /// fixed order that does not depend on the values (see the module header).
    ///
    /// With `predict`, the current `I_b` in the diagonal term of a bus that is a group of its own
    /// is replaced by `P_b^sched(V_b) / V_b`, its value at the solution: the Jacobian then
    /// anticipates the operating point, which makes a factorization made at the flat start
    /// (where every `I_b` is 0) good for the chord steps that follow.
    fn assemble(&self, st: &State, predict: bool, sink: &mut impl FnMut(usize, usize, f64)) {
        // ∂F_r/∂V_c = a, spread over the unknowns V_c depends on.
        let voltage = |sink: &mut dyn FnMut(usize, usize, f64), r: usize, c: usize, a: f64| {
            if let Some(j) = self.layout.groups[self.layout.group_of[c]].voltage_unknown {
                sink(r, j, a * st.m[c]);
            }
            for rp in self.layout.ratios_on_path(BusIx(c)) {
                sink(r, rp.column, a * rp.exponent * st.v[c] / st.t[rp.pfc.0]);
            }
        };
        for (r, eq) in self.layout.equations.iter().enumerate() {
            match *eq {
                Equation::Balance(_) | Equation::Throughput(_) => {
                    let (members, sign) = match *eq {
                        Equation::Balance(gi) => (self.layout.members(gi), 1.0),
                        Equation::Throughput(e) => (
                            self.layout.beyond[e.0].as_slice(),
                            self.layout.throughput_sign[e.0],
                        ),
                        Equation::Control(_) => unreachable!(),
                    };
                    let alone = predict && members.len() == 1 && matches!(eq, Equation::Balance(_));
                    for &b in members {
                        let vb = st.v[b.0];
                        let (cols, vals) = self.net.g.row(b.0);
                        let d = self.net.g.diag_position(b.0);
                        let (sched, dsched) = self.net.buses[b.0].scheduled(vb);
                        let cur = if alone { sched / vb } else { st.cur[b.0] };
                        for (k, (&c, &gbc)) in cols.iter().zip(vals).enumerate() {
                            let mut a = vb * gbc;
                            if k == d {
                                a += cur - dsched;
                            }
                            voltage(sink, r, c, sign * a);
                        }
                    }
                }
                Equation::Control(e) => {
                    let (line, a, o, _, current) = self.control(e);
                    let l = &self.net.lines[line];
                    let (va, vo) = (st.v[a], st.v[o]);
                    if current {
                        // ∂/∂V_a = −g, ∂/∂V_o = g.
                        voltage(sink, r, a, -l.g_series_pu);
                        voltage(sink, r, o, l.g_series_pu);
                    } else {
                        voltage(
                            sink,
                            r,
                            a,
                            -(2.0 * va * (l.g_series_pu + 0.5 * l.g_shunt_pu) - vo * l.g_series_pu),
                        );
                        voltage(sink, r, o, va * l.g_series_pu);
                    }
                }
            }
        }
    }

    /// Refills `values` (pattern order) with the Jacobian at `st`: O(terms).
    fn jacobian_values(&self, st: &State, predict: bool, values: &mut [f64]) {
        values.iter_mut().for_each(|v| *v = 0.0);
        let mut k = 0;
        let slots = &self.slots;
        self.assemble(st, predict, &mut |_, _, a| {
            values[slots[k]] += a;
            k += 1;
        });
    }

    fn check_dim(&self, x: &[f64]) -> Result<(), DimensionMismatch> {
        if x.len() == self.dim() {
            Ok(())
        } else {
            Err(DimensionMismatch {
                expected: self.dim(),
                got: x.len(),
            })
        }
    }

    /// The residual `F(x)` (allocates; for tests and inspection).
    pub fn residual(&self, x: &[f64]) -> Result<Vec<f64>, DimensionMismatch> {
        self.check_dim(x)?;
        let mut st = State::default();
        self.alloc_state(&mut st);
        self.state(x, &mut st);
        self.evaluate(&mut st, 0.0);
        Ok(st.f)
    }

    /// The analytic Jacobian `∂F/∂x` at `x`, dense (allocates O(m²); for tests and inspection).
    pub fn jacobian(&self, x: &[f64]) -> Result<DMatrix<f64>, DimensionMismatch> {
        self.check_dim(x)?;
        let mut st = State::default();
        self.alloc_state(&mut st);
        self.state(x, &mut st);
        let m = self.dim();
        let mut j = DMatrix::zeros(m, m);
        self.assemble(&st, false, &mut |r, c, a| j[(r, c)] += a);
        Ok(j)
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
        x.clear();
        x.extend(self.layout.unknowns.iter().map(|u| match *u {
            Unknown::Voltage(b) => self.v_start[self.layout.group_of[b.0]],
            Unknown::Ratio(e) => match self.net.pfcs[e.0].control {
                PuPfcControl::Power { n_h_initial, .. }
                | PuPfcControl::Current { n_h_initial, .. }
                | PuPfcControl::Throughput { n_h_initial, .. } => n_h_initial,
                _ => 0.0,
            },
        }));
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

    /// The Newton loop on `ws.x`, with one restart from moved ratios after a singular start.
    fn run(&self, ws: &mut Workspace, options: &SolveOptions) {
        if ws.state.v.len() != self.net.n_bus() || ws.values.len() != self.pattern.nnz() {
            *ws = self.workspace(options.solver);
            ws.x = self.initial_guess();
        }
        if ws.analyzed != Some(self.pattern_id) {
            let pattern = &self.pattern;
            if ws.factorization.solver().analyze(pattern).is_err() {
                // A structurally singular pattern: let the factorization report the column.
                ws.factorization = Factorization::Dense(DenseLu::default());
                let _ = ws.factorization.solver().analyze(pattern);
            }
            ws.analyzed = Some(self.pattern_id);
        }
        self.newton(ws, options);
        // Singular before the first step: `ws.x` is still the start (no step was taken).
        let singular_start = matches!(ws.outcome.termination, Termination::SingularJacobian { .. })
            && ws.outcome.iterations == 0;
        if singular_start && self.layout.ratio_unknown.iter().any(Option::is_some) {
            let first = ws.outcome.clone();
            let ratios = self.layout.ratio_unknown.iter().flatten().copied();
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
            outcome,
            ..
        } = ws;
        let factorization_kind = match factorization {
            Factorization::Dense(_) => FactorizationKind::Dense,
            Factorization::Sparse(_) | Factorization::Symmetric(_) => FactorizationKind::Sparse,
        };
        outcome.mismatch_history.clear();
        outcome.restarts = 0;
        let chord = matches!(factorization_kind, FactorizationKind::Sparse);
        let tol = options.tolerance_pu;
        let mut iterations = 0;
        let (mut factored, mut factorizations, mut last_ratio) = (false, 0usize, f64::INFINITY);
        self.state(x, st);
        let mut res = self.evaluate(st, tol);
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
            let singular = loop {
                if !stale {
                    // The first factorization of a chord run anticipates the solution.
                    let predict = chord && !factored;
                    self.jacobian_values(st, predict, values);
                    if let Factorization::Symmetric(_) = factorization {
                        // J = diag(V_root)·S with S symmetric: factor S.
                        for (r, eq) in self.layout.equations.iter().enumerate() {
                            if let Equation::Balance(g) = *eq {
                                row_scale[r] = 1.0 / st.v[self.layout.groups[g].root.0];
                            }
                        }
                        for (v, &r) in values.iter_mut().zip(&self.pattern.row_idx) {
                            *v *= row_scale[r];
                        }
                        if factorization.solver().factor(&self.pattern, values).is_err() {
                            // Not definite enough for LDLᵀ without pivoting: LU from here on.
                            for (v, &r) in values.iter_mut().zip(&self.pattern.row_idx) {
                                *v /= row_scale[r];
                            }
                            row_scale.iter_mut().for_each(|s| *s = 1.0);
                            *factorization = Factorization::Sparse(Box::default());
                            let _ = factorization.solver().analyze(&self.pattern);
                            if let Err(p) = factorization.solver().factor(&self.pattern, values) {
                                break Some(p.index);
                            }
                        }
                    } else if let Err(p) = factorization.solver().factor(&self.pattern, values) {
                        break Some(p.index);
                    }
                    factored = true;
                    factorizations += 1;
                }
                let scaled = matches!(factorization, Factorization::Symmetric(_));
                for ((d, f), s) in dx.iter_mut().zip(&st.f).zip(row_scale.iter()) {
                    *d = if scaled { -f * s } else { -f };
                }
                factorization.solver().solve_in_place(dx);
                if let Some(column) = dx.iter().position(|d| !d.is_finite()) {
                    if stale {
                        stale = false;
                        continue;
                    }
                    break Some(column);
                }
                // Backtracking on ‖F‖₂: full step first.
                let mut alpha = 1.0;
                for _ in 0..=MAX_HALVINGS {
                    for k in 0..m {
                        x_try[k] = x[k] + alpha * dx[k];
                    }
                    match self.out_of_domain(x_try) {
                        Some(reason) => {
                            first_reason.get_or_insert(reason);
                        }
                        None => {
                            self.state(x_try, st);
                            let r = self.evaluate(st, tol);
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
                if accepted.is_none() && stale {
                    stale = false;
                    first_reason = None;
                    self.state(x, st);
                    self.evaluate(st, tol);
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
                    self.state(x, st);
                    self.evaluate(st, tol);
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
        outcome.worst_row = res.worst_row;
        outcome.x.clone_from(x);
        outcome.v_pu.clone_from(&st.v);
        outcome.n_h.clone_from(&st.n_h);
    }

    /// When the worst unconverged row's floor is above [`ROUNDOFF_FLOOR_MAX_PU`] (and the
    /// tolerance), the failure is one of precision: name the row and its stiffest line.
    fn ill_conditioned(&self, st: &State, tol: f64) -> Option<Termination> {
        let (mut best, mut row) = (0.0, None);
        for r in 0..self.dim() {
            let (f, floor) = (st.f[r].abs(), st.floor[r]);
            if f > tol && floor > ROUNDOFF_FLOOR_MAX_PU.max(tol) && floor > best {
                best = floor;
                row = Some(r);
            }
        }
        let r = row?;
        let line = match self.layout.equations[r] {
            Equation::Balance(_) | Equation::Throughput(_) => match self.layout.equations[r] {
                Equation::Balance(gi) => self.layout.members(gi),
                Equation::Throughput(e) => self.layout.beyond[e.0].as_slice(),
                Equation::Control(_) => &[],
            }
            .iter()
            .flat_map(|&b| self.lines_at(b).iter().copied())
            .max_by(|a, b| {
                self.net.lines[a.0]
                    .g_series_pu
                    .total_cmp(&self.net.lines[b.0].g_series_pu)
            }),
            Equation::Control(e) => Some(LineIx(self.control(e).0)),
        };
        Some(Termination::IllConditioned {
            row: r,
            line,
            floor_pu: st.floor[r],
            mismatch_pu: st.f[r].abs(),
        })
    }

    fn out_of_domain(&self, x: &[f64]) -> Option<Divergence> {
        for (u, &value) in self.layout.unknowns.iter().zip(x) {
            match *u {
                Unknown::Voltage(bus) if !(value.is_finite() && value > 0.0) => {
                    return Some(Divergence::Voltage { bus, value });
                }
                Unknown::Ratio(pfc) if !(value.is_finite() && value > -1.0) => {
                    return Some(Divergence::Ratio { pfc, value });
                }
                _ => {}
            }
        }
        None
    }

    /// A power-mode PFC whose ratio ended beyond its limit turns the stop reason into
    /// [`Termination::TargetOutOfReach`]: a converged state it cannot realise, or a failure caused by
    /// driving the ratio away.
    fn check_reach(&self, termination: Termination, x: &[f64]) -> Termination {
        if matches!(
            termination,
            Termination::SingularJacobian { .. } | Termination::IllConditioned { .. }
        ) {
            return termination;
        }
        for (e, p) in self.net.pfcs.iter().enumerate() {
            if let Some(j) = self.layout.ratio_unknown[e] {
                let n = x[j];
                if n.is_finite() && (n > p.n_h_max || n < p.n_h_min) {
                    return Termination::TargetOutOfReach { pfc: PfcIx(e) };
                }
            }
        }
        termination
    }
}
