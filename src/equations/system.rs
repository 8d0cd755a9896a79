//! The power flow equations of one network as numerics: the state derived from an unknown vector,
//! the residual with its round-off floor, and the analytic Jacobian on a fixed sparsity pattern.
//!
//! # Formulation
//!
//! Unknowns `x` and equations `F(x) = 0` are laid out by [`Layout`]: the root voltage of every
//! bus group without a slack, and the ratio of every converter whose ratio is an unknown. From
//! `x` the state holds the ratios `n_e`, all bus voltages `V_b = V_root · m_b(n)` and
//!
//! ```text
//! I_b = Σ_j G_bj V_j = Σ_{j≠b} g_bj (V_b − V_j) + g_s,b V_b          (eq. 5, branch form)
//! P_b = V_b · I_b                                                    (eq. 7)
//! F_group = Σ_{b ∈ group} (P_b − P_b^sched(V_b))                     (eqs. 10, 17)
//! F_pfc   = −[V_a·(V_a − V_o)·g + V_a²·g_sh/2] − P*                  (eqs. 16, 20, 23)
//! F_dcdc  = ±Σ_{c ∈ beyond} (P_c − P_c^sched(V_c)) − P*               (throughput)
//! ```
//!
//! with `a` the measuring end of the controlled line, `o` its other end, and
//! `P_b^sched = P_set − (V_b − V_set)/k` for a droop bus (the laws are in [`super::laws`]). The
//! Jacobian `J = ∂F/∂x` follows from the chain rule `J = (∂F/∂V) · (∂V/∂x)` with
//!
//! ```text
//! ∂P_b/∂V_c      = δ_bc · I_b + V_b · G_bc                           (eq. 14, up to sign)
//! ∂V_c/∂V_root   = m_c                   (c in the root's group, else 0)
//! ∂V_c/∂n_e      = ±V_c / (1 + n_e)      (e on the path to c, +1 from input to output)   (eqs. 21–22)
//! ∂F_pfc/∂V_a    = −(2·V_a·(g + g_sh/2) − V_o·g),   ∂F_pfc/∂V_o = V_a·g
//! ```
//!
//! The paper's eq. 22 is the special case of one PFC whose input is the line end:
//! `∂V_i/∂n_H = −V_k / (1 + n_H)²`. The paper writes `J = −∂P/∂V` (eq. 13) together with
//! `ΔP = P* − P` (eq. 10), whose product steps the wrong way, and `ΔP_ij = P_ij − P*` (eq. 20); we
//! use the consistent pair `F = P − P*`, `J = ∂F/∂x`, which gives the same iterates as a correct
//! reading.
//!
//! # Sparsity
//!
//! Every entry of `J` is a sum of the terms above, enumerated in a fixed order by
//! `System::assemble`: for a balance row, one term per stored entry `G_bc` of each member `b`
//! (plus one per ratio unknown on `c`'s path), for a control row four. The sparsity pattern
//! ([`CscPattern`]) and the position of every term in its value array are computed once per
//! system; each refill is O(nnz). Nothing is stored n × n. Up to `DENSE_POSITIONS_MAX` (12)
//! unknowns the position of every term in a dense matrix is kept as well, and the dense path writes
//! the Jacobian there directly (`System::jacobian_dense`).

use crate::equations::layout::{Equation, Layout, Unknown};
use crate::linalg::CscPattern;
use crate::model::ids::{BusIx, DcdcIx, LineIx, PfcIx};
use crate::network::{Hold, Network, PuDcdcControl, PuPfcControl, Tying};

/// Largest round-off floor (pu) below which a mismatch counts as converged although above the
/// tolerance: a floor above this means the equation cannot be checked to engineering precision.
pub const ROUNDOFF_FLOOR_MAX_PU: f64 = 1e-8;

/// Largest number of unknowns for which a [`System`] keeps the dense position of every Jacobian
/// term ([`System::jacobian_dense`]): the sizes the dense LU has specialised kernels for.
pub(crate) const DENSE_POSITIONS_MAX: usize = crate::linalg::dense::SMALL_MAX;

/// The state derived from an unknown vector: ratios, voltages, currents, residual.
#[derive(Debug, Clone, Default)]
pub(crate) struct State {
    /// `n_e` of every converter, by position in [`Network::converters`]' order.
    pub(crate) n: Vec<f64>,
    /// `1 + n_e`.
    pub(crate) t: Vec<f64>,
    /// `m_b`: `V_b / V_root`.
    pub(crate) m: Vec<f64>,
    /// `V_b`.
    pub(crate) v: Vec<f64>,
    /// `I_b = (G·V)_b`.
    pub(crate) cur: Vec<f64>,
    /// `Σ_j g_bj (|V_b| + |V_j|)`, for the round-off floor.
    pub(crate) size: Vec<f64>,
    /// `F_r`.
    pub(crate) f: Vec<f64>,
    /// Round-off floor of each row.
    pub(crate) floor: Vec<f64>,
    /// `V_b·I_b − P_b^sched(V_b)` of every bus and the size of its terms,
    /// `|V_b|·size_b + g_s,b·V_b² + |P_b^sched|`, for the round-off floor (by
    /// [`System::evaluate`]; one vector, one allocation).
    pub(crate) p_net: Vec<(f64, f64)>,
}

/// What a residual evaluation found.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Residual {
    /// Largest `|F_r|` (NaN if any is NaN).
    pub(crate) worst: f64,
    /// Its row.
    pub(crate) worst_row: Option<usize>,
    /// `Σ F_r²`.
    pub(crate) merit: f64,
    /// Every row converged.
    pub(crate) converged: bool,
}

/// [`System::residual`]'s modes: convergence on the tolerance alone, with bounds of the
/// round-off floors, with the floors themselves.
const TOL_ONLY: u8 = 0;
/// See [`TOL_ONLY`].
const FLOOR_BOUNDS: u8 = 1;
/// See [`TOL_ONLY`].
const FLOORS: u8 = 2;

/// FNV-1a over the pattern's dimensions and indices.
fn fingerprint(p: &CscPattern) -> u64 {
    let step = |h: u64, x: usize| (h ^ x as u64).wrapping_mul(0x0000_0100_0000_01b3);
    let h = step(0xcbf2_9ce4_8422_2325, p.n);
    // The same sequence as one chained iterator, in two plain loops (cheaper).
    let h = p.col_ptr.iter().fold(h, |h, &x| step(h, x));
    p.row_idx.iter().fold(h, |h, &x| step(h, x))
}

/// The unknowns a bus voltage `V_c` depends on, looked up once per Jacobian term: the column of its
/// group root's voltage ([`NO_COLUMN`] when the root is a slack), and the span of the ratio
/// unknowns on its path in [`Layout::ratio_entries`]; with the span of its row's entries that
/// add terms in [`System`]'s entry list (kept here rather than in a vector of its own: one
/// allocation less per system).
#[derive(Debug, Clone, Copy)]
struct BusColumns {
    voltage: usize,
    ratios_start: usize,
    ratios_end: usize,
    entries_start: usize,
    entries_end: usize,
}

/// [`BusColumns::voltage`] of a bus whose group root voltage is fixed.
const NO_COLUMN: usize = usize::MAX;

impl BusColumns {
    /// True when `V_c` depends on some unknown (a term of `∂F/∂V_c` lands in the Jacobian).
    fn any(&self) -> bool {
        self.voltage != NO_COLUMN || self.ratios_start < self.ratios_end
    }
}

/// A stored entry `G_bc` of bus `b`'s row whose column bus `c` depends on some unknown, with what
/// [`System::assemble`] needs of it, looked up once: the entries whose `V_c` is fixed add no
/// term and are left out.
#[derive(Debug, Clone, Copy)]
struct Entry {
    /// Its position in G's value array ([`crate::network::Conductance::values`]).
    k: usize,
    /// The column bus `c`.
    c: usize,
    /// `c = b`.
    diag: bool,
}

/// No PFC fixes the bus's power (see `System::fixed_by`).
const NO_PFC: u32 = u32::MAX;

/// The equations of one network: layout, Jacobian pattern and the position of every term in it.
#[derive(Debug, Clone)]
pub struct System {
    layout: Layout,
    pattern: CscPattern,
    /// Position in the value array of every term of [`Self::assemble`], in its order.
    slots: Vec<usize>,
    /// A fingerprint of `pattern`, to tell whether a factorization was analyzed for it.
    pattern_id: u64,
    /// The position of every term in a dense column-major `dim × dim` matrix, for systems of at
    /// most [`DENSE_POSITIONS_MAX`] unknowns (empty above).
    dense_positions: Vec<u32>,
    /// The unknowns each bus voltage depends on, by bus (see [`BusColumns`]).
    bus_columns: Vec<BusColumns>,
    /// The entries of G's rows that add Jacobian terms, row after row (row `b`'s at
    /// [`BusColumns::entries_start`]`..`[`BusColumns::entries_end`] of bus `b`).
    entries: Vec<Entry>,
    /// The bound each unknown must stay above, by column: 0 for a voltage, −1 for a ratio
    /// (`1 + n > 0`).
    domain_floor: Vec<f64>,
    /// Lines at each bus: `line_at[line_ptr[b]..line_ptr[b + 1]]`.
    line_ptr: Vec<usize>,
    line_at: Vec<LineIx>,
    /// By bus, the PFC whose set-point fixes the power `V_b·I_b` the bus sends into the network
    /// at the solution (`NO_PFC` otherwise; empty when no PFC does): the measuring end of a PFC in power mode whose only
    /// line is the controlled one sends `−P*`. The anticipating Jacobian uses it (see
    /// [`Self::assemble`]); the target is read from the network each time, so that a prepared
    /// problem's new set-points are anticipated too.
    fixed_by: Vec<u32>,
}

impl System {
    /// Lays out the unknowns and equations of `net` and the Jacobian's sparsity pattern.
    /// O(N + lines + converter path lengths), plus a sort of the Jacobian's terms.
    pub fn new(net: &Network) -> System {
        let layout = Layout::new(net);
        let n = net.n_bus();
        // Bus b's count at line_ptr[b + 1], turned into b's start there; the fill moves it on to
        // b's end, which leaves line_ptr the pointers (no cursor copy). Every place of line_at is
        // written (a line past the last until then: a fill that is not a byte pattern, which a
        // zeroed allocation's `rep stosb` would clear at one instruction per byte under callgrind).
        let mut line_ptr = vec![0usize; n + 1];
        for l in &net.lines {
            line_ptr[l.from.0 + 1] += 1;
            line_ptr[l.to.0 + 1] += 1;
        }
        let mut start = 0;
        for c in &mut line_ptr[1..] {
            start += std::mem::replace(c, start);
        }
        let mut line_at = vec![LineIx(net.lines.len()); 2 * net.lines.len()];
        for (k, l) in net.lines.iter().enumerate() {
            for b in [l.from.0, l.to.0] {
                let next = &mut line_ptr[b + 1];
                line_at[*next] = LineIx(k);
                *next += 1;
            }
        }
        let mut bus_columns = (0..n)
            .map(|b| {
                let span = layout.ratio_span(BusIx(b));
                BusColumns {
                    voltage: layout.groups[layout.group_of[b]]
                        .voltage_unknown
                        .unwrap_or(NO_COLUMN),
                    ratios_start: span.start,
                    ratios_end: span.end,
                    entries_start: 0,
                    entries_end: 0,
                }
            })
            .collect::<Vec<BusColumns>>();
        let mut entries = Vec::with_capacity(net.g.nnz());
        for b in 0..n {
            bus_columns[b].entries_start = entries.len();
            let range = net.g.row_range(b);
            for (k, &c) in range.clone().zip(&net.g.columns()[range]) {
                if bus_columns[c].any() {
                    entries.push(Entry { k, c, diag: c == b });
                }
            }
            bus_columns[b].entries_end = entries.len();
        }
        let domain_floor = layout
            .unknowns
            .iter()
            .map(|u| match u {
                Unknown::Voltage(_) => 0.0,
                Unknown::Ratio(_) => -1.0,
            })
            .collect();
        let mut system = System {
            bus_columns,
            entries,
            domain_floor,
            fixed_by: Vec::new(),
            layout,
            pattern: CscPattern::default(),
            slots: Vec::new(),
            pattern_id: 0,
            dense_positions: Vec::new(),
            line_ptr,
            line_at,
        };
        // Empty (every bus `NO_PFC`) until a PFC fixes a bus's power.
        let mut fixed_by = Vec::new();
        for eq in &system.layout.equations {
            if let Equation::Control(p) = *eq {
                if let PuPfcControl::Power { line, at, .. } = net.pfcs[p.0].control {
                    if system.lines_at(at) == [line] {
                        if fixed_by.is_empty() {
                            fixed_by = vec![NO_PFC; n];
                        }
                        fixed_by[at.0] = u32::try_from(p.0).unwrap_or(NO_PFC);
                    }
                }
            }
        }
        system.fixed_by = fixed_by;
        let (pattern, slots) = system
            .single_bus_pattern()
            .unwrap_or_else(|| system.enumerated_pattern(net));
        system.pattern_id = fingerprint(&pattern);
        if system.dim() <= DENSE_POSITIONS_MAX {
            system.dense_positions = dense_positions(&pattern, &slots);
        }
        system.pattern = pattern;
        system.slots = slots;
        system
    }

    /// The Jacobian's pattern and the slot of every term of [`Self::assemble`], in its order,
    /// from the terms themselves: they are enumerated once (their order and positions do not
    /// depend on the values, so any state will do: every ratio 0 and every voltage 1 pu, as
    /// `alloc_state` leaves them, without deriving it from an unknown vector; `assemble` reads
    /// the ratios, voltages and currents only) and [`CscPattern::from_pairs`] sorts and merges
    /// them.
    fn enumerated_pattern(&self, net: &Network) -> (CscPattern, Vec<usize>) {
        let (buses, converters) = (net.n_bus(), net.n_converters());
        let st = State {
            n: vec![0.0; converters],
            t: vec![1.0; converters],
            m: vec![1.0; buses],
            v: vec![1.0; buses],
            cur: vec![0.0; buses],
            ..State::default()
        };
        // Every entry of G that adds terms adds one per unknown its column bus depends on, and a
        // control row four.
        let mut pairs = Vec::with_capacity(self.entries.len() + 4 * self.layout.ratio_unknown.len());
        self.assemble(net, &st, false, &mut |r, c, _| pairs.push((r, c)));
        CscPattern::from_pairs(self.dim(), &pairs)
    }

    /// [`Self::enumerated_pattern`] without enumerating the terms, when every group is a single
    /// bus (no converter ties two buses, so every unknown is a voltage and every equation a
    /// balance): row and column `j` are then the balance and the voltage of the same bus, and
    /// [`Self::assemble`]'s terms are, row by row, one per entry of `entries` at the column of
    /// its bus's voltage — the rows of G without the fixed voltages, a symmetric pattern, its own
    /// transpose. Each term's slot is its position in the transpose. `None` (the caller
    /// enumerates) for any other system, or when the rows found are not ascending or not
    /// symmetric (a network whose G was changed by hand).
    fn single_bus_pattern(&self) -> Option<(CscPattern, Vec<usize>)> {
        let layout = &self.layout;
        if layout.groups.len() != layout.order.len() || layout.ratio_unknown.iter().any(Option::is_some) {
            return None;
        }
        let m = self.dim();
        // Row r's columns (ascending, no duplicates), rows in order: the rows of the pattern
        // read as compressed rows.
        let mut ptr = Vec::with_capacity(m + 1);
        let mut idx = Vec::with_capacity(self.entries.len());
        ptr.push(0);
        for eq in &layout.equations {
            let Equation::Balance(g) = *eq else {
                return None;
            };
            let span = *self.bus_columns.get(layout.groups.get(g)?.root.0)?;
            let start = idx.len();
            for e in self.entries.get(span.entries_start..span.entries_end)? {
                let j = self.bus_columns.get(e.c)?.voltage;
                if j >= m || (idx.len() > start && idx.last() >= Some(&j)) {
                    return None;
                }
                idx.push(j);
            }
            ptr.push(idx.len());
        }
        // The term (r, j), taken row by row, is the next row of column j: that must be r (the
        // rows of column j are the columns of row j). All terms matched, every column is used
        // up, and the compressed rows are the compressed columns.
        let mut fill = ptr[..m].to_vec();
        let mut slots = Vec::with_capacity(idx.len());
        for r in 0..m {
            for &j in &idx[ptr[r]..ptr[r + 1]] {
                let s = fill[j];
                if s >= ptr[j + 1] || idx[s] != r {
                    return None;
                }
                fill[j] = s + 1;
                slots.push(s);
            }
        }
        Some((
            CscPattern {
                n: m,
                col_ptr: ptr,
                row_idx: idx,
            },
            slots,
        ))
    }

    /// The layout (unknowns, equations, groups).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Number of unknowns.
    pub fn dim(&self) -> usize {
        self.layout.dim()
    }

    /// The Jacobian's sparsity pattern (compressed sparse columns).
    pub fn pattern(&self) -> &CscPattern {
        &self.pattern
    }

    /// The bound each unknown must stay above, by column: 0 for a voltage, −1 for a ratio.
    pub(crate) fn domain_floor(&self) -> &[f64] {
        &self.domain_floor
    }

    /// The fingerprint of the pattern.
    pub(crate) fn pattern_id(&self) -> u64 {
        self.pattern_id
    }

    /// The lines at bus `b`.
    pub fn lines_at(&self, b: BusIx) -> &[LineIx] {
        &self.line_at[self.line_ptr[b.0]..self.line_ptr[b.0 + 1]]
    }

    /// The layout, mutable (a slack set-point moves a group root's fixed voltage; the structure,
    /// which the Jacobian's pattern and column lookups were built from, must not change).
    pub(crate) fn layout_mut(&mut self) -> &mut Layout {
        &mut self.layout
    }

    pub(crate) fn alloc_state(&self, net: &Network, st: &mut State) {
        let (n, e, m) = (net.n_bus(), net.n_converters(), self.dim());
        st.n = vec![0.0; e];
        st.t = vec![1.0; e];
        st.m = vec![1.0; n];
        st.v = vec![1.0; n];
        // The currents (by `state`), the sizes (by `floors`, before the floors read them) and the
        // net injections (by every residual) are written before they are read: NaN until then, a
        // fill that is not a byte pattern (a zeroed allocation's `rep stosb` counts one
        // instruction per byte under callgrind). The residual and the floors start at 0 (the
        // floors stay so until first computed).
        st.cur = vec![f64::NAN; n];
        st.size = vec![f64::NAN; n];
        st.f = vec![0.0; m];
        st.floor = vec![0.0; m];
        st.p_net = vec![(f64::NAN, f64::NAN); n];
    }

    /// Ratios and voltages of all elements at `x`, then `I = G·V` in branch form.
    pub(crate) fn state(&self, net: &Network, x: &[f64], st: &mut State) {
        for (e, (_, _, _, tying)) in net.converters().enumerate() {
            let n = match tying {
                Tying::Out => 0.0,
                Tying::Known(n) => n,
                Tying::Unknown { .. } => self.layout.ratio_unknown[e].map_or(0.0, |j| x[j]),
            };
            st.n[e] = n;
            st.t[e] = 1.0 + n;
        }
        for g in &self.layout.groups {
            let v_root = g
                .fixed_v_pu
                .unwrap_or_else(|| g.voltage_unknown.map_or(1.0, |j| x[j]));
            // The root first (m = 1, no parent), then the members, each after its parent.
            let Some((&root, members)) = self.layout.order[g.start..g.end].split_first() else {
                continue;
            };
            st.m[root.0] = 1.0;
            st.v[root.0] = v_root;
            for &b in members {
                // V_b = V_parent · (1 + n)^(±1).
                let m = match self.layout.parent[b.0] {
                    None => 1.0,
                    Some(t) => {
                        let tp = st.t[t.slot];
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
        net.g.current_into(&st.v, &mut st.cur);
    }

    /// The power set-point of a DC/DC converter in power mode, pu.
    fn throughput_target(net: &Network, d: DcdcIx) -> f64 {
        match net.dcdcs[d.0].control {
            PuDcdcControl::Power { target_pu, .. } => target_pu,
            _ => 0.0,
        }
    }

    /// The line, measuring end, other end, target and whether it is a current target, of the
    /// control row of PFC `p`.
    pub(crate) fn control(net: &Network, p: PfcIx) -> (LineIx, BusIx, BusIx, f64, bool) {
        let (line, at, target_pu, current) = match net.pfcs[p.0].control {
            PuPfcControl::Power {
                line, at, target_pu, ..
            } => (line, at, target_pu, false),
            PuPfcControl::Current {
                line, at, target_pu, ..
            } => (line, at, target_pu, true),
            // Control rows exist only for PFCs in power or current mode.
            _ => (LineIx(0), BusIx(0), 0.0, false),
        };
        (line, at, net.other_end(line, at), target_pu, current)
    }

    /// The side and the rating (pu) of a PFC held at its rating.
    fn rating(net: &Network, p: PfcIx) -> (f64, f64) {
        let side = match net.pfcs[p.0].held {
            Some(Hold::Rating { side, .. }) => side,
            _ => 1.0,
        };
        (side, net.pfcs[p.0].rating_pu.unwrap_or(0.0))
    }

    /// Residual of every row into `st.f`, and whether it has converged. Requires `state`.
    ///
    /// Row `r` is converged when `|F_r| ≤ tol`, or when `|F_r| ≤ floor_r ≤ 1e-8` pu, with
    /// `floor_r = 2ε · Σ|terms|`: `Σ_b (|V_b|·Σ_j g_bj(|V_b| + |V_j|) + g_s,b·V_b² + |P_b^sched|)`
    /// for a balance, `|V_a|·(|V_a| + |V_o|)·g + g_sh·V_a²/2 + |P*|` for a control row. The branch
    /// form of the current makes that the real resolution: each voltage difference is exact to one
    /// unit in the last place. The floors are computed (into `st.floor`, by [`Self::floors`])
    /// only when they can decide: when every row is within `tol`, or some row is beyond `tol` and
    /// beyond 1e-8 pu or a bound of its floor (from `Σ_j g_bj(|V_b| + |V_j|) ≤ (|V_b| + max|V|)·
    /// Σ_j g_bj`, O(N) instead of O(nnz)), the verdict is the same whatever the floors are, and
    /// `st.floor` is left as it was.
    pub(crate) fn evaluate(&self, net: &Network, st: &mut State, tol: f64) -> Residual {
        // On `tol` and 1e-8 pu alone, then on the bounds, then on the floors.
        let (r, undecided) = self.residual::<TOL_ONLY>(net, st, tol);
        if !undecided {
            return r;
        }
        let (r, undecided) = self.residual::<FLOOR_BOUNDS>(net, st, tol);
        if !undecided {
            return r;
        }
        self.floors(net, st, tol)
    }

    /// [`Self::evaluate`] with the round-off floor of every row computed into `st.floor` (the
    /// size of each bus's terms into `st.size` first).
    pub(crate) fn floors(&self, net: &Network, st: &mut State, tol: f64) -> Residual {
        net.g.sizes_into(&st.v, &mut st.size);
        self.residual::<FLOORS>(net, st, tol).0
    }

    /// The rows' residuals and, in mode [`FLOORS`], their round-off floors (which `st.size` must
    /// hold the sizes for); in the other modes convergence is judged on `tol` alone, and the
    /// flag returned says whether the floors could change that verdict: some row beyond `tol`,
    /// and none beyond both `tol` and 1e-8 pu ([`TOL_ONLY`]) or, in [`FLOOR_BOUNDS`], beyond
    /// both `tol` and either 1e-8 pu or the bound of its floor.
    fn residual<const MODE: u8>(&self, net: &Network, st: &mut State, tol: f64) -> (Residual, bool) {
        let eps2 = 2.0 * f64::EPSILON;
        let (mut merit, mut converged) = (0.0, true);
        // Without floors: whether some row is beyond tol, and whether one is unconverged
        // whatever its floor.
        let (mut above_tol, mut unconverged) = (false, false);
        // The largest |F_r| and its first row (any |F_r| ≥ 0 beats the −1 of no row yet), and
        // the last row whose F_r is NaN.
        let (mut worst, mut worst_row, mut nan_row) = (-1.0_f64, None, None);
        // Every bus's net injection and the size of its terms, in one pass: exact in `FLOORS`,
        // with the bound `|V_b|·(|V_b| + max|V|)·Σ_j g_bj` of the lines' part in `FLOOR_BOUNDS`,
        // none in `TOL_ONLY`.
        let per_bus = st.p_net.iter_mut();
        if MODE == FLOORS {
            let inputs =
                st.v.iter()
                    .zip(&st.cur)
                    .zip(&st.size)
                    .zip(&net.buses)
                    .zip(net.g.shunts());
            for (out, ((((&v, &cur), &size), bus), &g_s)) in per_bus.zip(inputs) {
                let sched = bus.scheduled(v).0;
                *out = (v * cur - sched, v.abs() * size + g_s * v * v + sched.abs());
            }
        } else if MODE == FLOOR_BOUNDS {
            let v_max = st.v.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let inputs =
                st.v.iter()
                    .zip(&st.cur)
                    .zip(net.g.line_conductance_sums())
                    .zip(&net.buses)
                    .zip(net.g.shunts());
            for (out, ((((&v, &cur), g_lines), bus), &g_s)) in per_bus.zip(inputs) {
                let sched = bus.scheduled(v).0;
                let bound = v.abs() * (v.abs() + v_max) * g_lines.max(0.0);
                *out = (v * cur - sched, bound + g_s * v * v + sched.abs());
            }
        } else {
            let inputs = st.v.iter().zip(&st.cur).zip(&net.buses);
            for (out, ((&v, &cur), bus)) in per_bus.zip(inputs) {
                *out = (v * cur - bus.scheduled(v).0, 0.0);
            }
        }
        let p_net = &st.p_net;
        let outs = st.f.iter_mut().zip(st.floor.iter_mut());
        for (r, (eq, (f_out, floor_out))) in self.layout.equations.iter().zip(outs).enumerate() {
            // Σ (V_b·I_b − P_b^sched) over some buses, and the size of its terms.
            let sum_over = |buses: &[BusIx]| {
                let (mut f, mut scale) = (0.0, 0.0);
                for &b in buses {
                    let (p, size) = p_net[b.0];
                    f += p;
                    scale += size;
                }
                (f, scale)
            };
            let (f, scale) = match *eq {
                Equation::Balance(gi) => sum_over(self.layout.members(gi)),
                Equation::Throughput(d) => {
                    let (f, scale) = sum_over(&self.layout.beyond[d.0]);
                    let target = Self::throughput_target(net, d);
                    (
                        self.layout.throughput_sign[d.0] * f - target,
                        scale + target.abs(),
                    )
                }
                Equation::Rating(p) => {
                    // side · n/(1+n) · P_through − rating (eq. 3 at the rating).
                    let (f, scale) = sum_over(&self.layout.pfc_beyond[p.0]);
                    let (side, rating) = Self::rating(net, p);
                    let n = st.n[p.0];
                    let q = n / (1.0 + n);
                    let p_io = self.layout.pfc_beyond_sign[p.0] * f;
                    (side * q * p_io - rating, q.abs() * scale + rating)
                }
                Equation::Control(p) => {
                    let (line, a, o, target, current) = Self::control(net, p);
                    let l = &net.lines[line.0];
                    let (va, vo) = (st.v[a.0], st.v[o.0]);
                    (
                        l.controlled(va, vo, current) - target,
                        l.controlled_scale(va, vo, current) + target.abs(),
                    )
                }
            };
            *f_out = f;
            let af = f.abs();
            if af > worst {
                worst = af;
                worst_row = Some(r);
            } else if f.is_nan() {
                nan_row = Some(r);
            }
            merit += f * f;
            // Without short-circuits: the comparisons are cheaper than the branches.
            if MODE == FLOORS {
                let floor = eps2 * scale;
                *floor_out = floor;
                converged &= (af <= tol) | ((af <= floor) & (floor <= ROUNDOFF_FLOOR_MAX_PU));
            } else {
                // A bound of the floor (twice the bound of the terms: rounding in the bound
                // itself cannot bring it below the floor). A row beyond tol and beyond the bound
                // or 1e-8 pu is unconverged whatever its floor; one within both, undecided.
                let _ = floor_out;
                let beyond = af > tol;
                above_tol |= beyond;
                let past_floor = if MODE == FLOOR_BOUNDS {
                    af > 2.0 * eps2 * scale
                } else {
                    false
                };
                unconverged |= beyond & (past_floor | (af > ROUNDOFF_FLOOR_MAX_PU));
            }
        }
        if MODE != FLOORS {
            converged = !above_tol;
        }
        let undecided = MODE != FLOORS && nan_row.is_none() && above_tol && !unconverged;
        let residual = match nan_row {
            Some(r) => Residual {
                worst: f64::NAN,
                worst_row: Some(r),
                merit,
                converged: false,
            },
            None => Residual {
                worst: if worst_row.is_some() { worst } else { 0.0 },
                worst_row,
                merit,
                converged,
            },
        };
        (residual, undecided)
    }

    /// Enumerates every term of the Jacobian at the state `st` as `(row, column, value)`, in a
    /// fixed order that does not depend on the values (see the module header).
    ///
    /// With `predict`, the current `I_b` in the diagonal term of a bus that is a group of its own
    /// is replaced by `P_b^sched(V_b) / V_b`, its value at the solution: the Jacobian then
    /// anticipates the operating point, which makes a factorization made at the flat start
    /// (where every `I_b` is 0) good for the chord steps that follow. In a group whose members
    /// but one send a power fixed by a set-point (a PFC's junction, `V_j·I_j = −P*`), those
    /// members get `I_j = −P*/V_j` and the remaining one what closes the group's balance
    /// (eq. 17, the PFC lossless): `I_x = (Σ_g P_b^sched − Σ_j V_j·I_j) / V_x`.
    pub(crate) fn assemble(
        &self,
        net: &Network,
        st: &State,
        predict: bool,
        sink: &mut impl FnMut(usize, usize, f64),
    ) {
        for (r, eq) in self.layout.equations.iter().enumerate() {
            match *eq {
                Equation::Balance(_) | Equation::Throughput(_) | Equation::Rating(_) => {
                    let (members, sign) = match *eq {
                        Equation::Balance(gi) => (self.layout.members(gi), 1.0),
                        Equation::Throughput(d) => (
                            self.layout.beyond[d.0].as_slice(),
                            self.layout.throughput_sign[d.0],
                        ),
                        Equation::Rating(p) => {
                            let n = st.n[p.0];
                            (
                                self.layout.pfc_beyond[p.0].as_slice(),
                                Self::rating(net, p).0 * n / (1.0 + n) * self.layout.pfc_beyond_sign[p.0],
                            )
                        }
                        Equation::Control(_) => (&[][..], 0.0),
                    };
                    // The power the one member without a fixed power sends at the solution (a
                    // group of one: its own scheduled power, taken in the loop).
                    let balance = predict && matches!(eq, Equation::Balance(_));
                    let alone = balance && members.len() == 1;
                    let free_power = if balance && !alone {
                        self.free_power(net, st, members)
                    } else {
                        None
                    };
                    let g = net.g.values();
                    for &b in members {
                        let vb = st.v[b.0];
                        let (sched, dsched) = net.buses[b.0].scheduled(vb);
                        let cur = if alone {
                            sched / vb
                        } else if let Some(free) = free_power {
                            let known = self.known_power(net, b);
                            if known.is_nan() {
                                free / vb
                            } else {
                                known / vb
                            }
                        } else {
                            st.cur[b.0]
                        };
                        // G's row b in column order, without the entries whose V_c is fixed.
                        let span = self.bus_columns[b.0];
                        for e in &self.entries[span.entries_start..span.entries_end] {
                            let mut a = vb * g[e.k];
                            if e.diag {
                                a += cur - dsched;
                            }
                            self.voltage(st, sink, r, e.c, sign * a);
                        }
                    }
                    if let Equation::Rating(p) = *eq {
                        // ∂/∂n of n/(1+n) is 1/(1+n)²: side · P_through / (1+n)² at the ratio's column.
                        let mut f = 0.0;
                        for &b in members {
                            let v = st.v[b.0];
                            f += v * st.cur[b.0] - net.buses[b.0].scheduled(v).0;
                        }
                        let n = st.n[p.0];
                        let p_io = self.layout.pfc_beyond_sign[p.0] * f;
                        if let Some(col) = self.layout.ratio_unknown[p.0] {
                            sink(r, col, Self::rating(net, p).0 * p_io / ((1.0 + n) * (1.0 + n)));
                        }
                    }
                }
                Equation::Control(p) => {
                    let (line, a, o, _, current) = Self::control(net, p);
                    let l = &net.lines[line.0];
                    let (va, vo) = (st.v[a.0], st.v[o.0]);
                    let (mut da, dc) = l.controlled_gradient(va, vo, current);
                    let known = self.known_power(net, a);
                    if predict && !current && !known.is_nan() {
                        // `∂F/∂V_a = −(I_a + V_a·(g + g_sh/2))` with the line's current at `a`,
                        // `I_a = P_into/V_a`, anticipated as in the junction's balance,
                        // `I_a = −P*/V_a`.
                        da += (l.p_into(va, vo) - known) / va;
                    }
                    self.voltage(st, sink, r, a.0, da);
                    self.voltage(st, sink, r, o.0, dc);
                }
            }
        }
    }

    /// The PFC in power mode measured at bus `b` whose controlled line is `b`'s only line: its
    /// set-point fixes the power `b` sends into the network at the solution.
    pub(crate) fn fixed_by(&self, b: BusIx) -> Option<PfcIx> {
        match self.fixed_by.get(b.0) {
            Some(&p) if p != NO_PFC => Some(PfcIx(p as usize)),
            _ => None,
        }
    }

    /// The power bus `b` sends into the network at the solution when a PFC's set-point fixes it
    /// (see [`Self::fixed_by`]), NaN otherwise.
    #[inline]
    fn known_power(&self, net: &Network, b: BusIx) -> f64 {
        match self.fixed_by(b).and_then(|p| net.pfcs.get(p.0)) {
            Some(pfc) => match pfc.control {
                PuPfcControl::Power { target_pu, .. } => -target_pu,
                _ => f64::NAN,
            },
            None => f64::NAN,
        }
    }

    /// `Σ_g P_b^sched(V_b) − Σ_j P_j` over a group's members, `P_j` the members' fixed powers,
    /// when exactly one member has no fixed power (see [`Self::assemble`]).
    fn free_power(&self, net: &Network, st: &State, members: &[BusIx]) -> Option<f64> {
        let mut free = 0usize;
        let mut power = 0.0;
        for &b in members {
            power += net.buses[b.0].scheduled(st.v[b.0]).0;
            let known = self.known_power(net, b);
            if known.is_nan() {
                free += 1;
            } else {
                power -= known;
            }
        }
        (free == 1).then_some(power)
    }

    /// `∂F_r/∂V_c = a`, spread over the unknowns `V_c` depends on: `a · m_c` at the group root's
    /// voltage, `a · (±1) · V_c / (1 + n_e)` at each ratio on the path to `c`.
    #[inline(always)]
    fn voltage(&self, st: &State, sink: &mut impl FnMut(usize, usize, f64), r: usize, c: usize, a: f64) {
        if let Some(&cols) = self.bus_columns.get(c) {
            self.voltage_of(st, sink, r, c, cols, a);
        }
    }

    /// [`Self::voltage`] with the unknowns `V_c` depends on already looked up.
    #[inline(always)]
    fn voltage_of(
        &self,
        st: &State,
        sink: &mut impl FnMut(usize, usize, f64),
        r: usize,
        c: usize,
        cols: BusColumns,
        a: f64,
    ) {
        if cols.voltage != NO_COLUMN {
            sink(r, cols.voltage, a * st.m[c]);
        }
        if cols.ratios_start < cols.ratios_end {
            let ratios = self
                .layout
                .ratio_entries()
                .get(cols.ratios_start..cols.ratios_end);
            for rp in ratios.unwrap_or_default() {
                sink(r, rp.column, a * rp.exponent * st.v[c] / st.t[rp.slot]);
            }
        }
    }

    /// Refills `values` (pattern order) with the Jacobian at `st`: O(terms).
    ///
    /// When every slot takes exactly one term (no two terms share an entry: as many terms as
    /// entries, e.g. any grid without converters), each entry is written once as `0 + a`, the
    /// sum the zeroed entry would get, without zeroing the values first.
    pub(crate) fn jacobian_values(&self, net: &Network, st: &State, predict: bool, values: &mut [f64]) {
        let mut terms = self.slots.iter();
        if self.slots.len() == self.pattern.nnz() && values.len() == self.slots.len() {
            self.assemble(net, st, predict, &mut |_, _, a| {
                if let Some(v) = terms.next().and_then(|&s| values.get_mut(s)) {
                    *v = 0.0 + a;
                }
            });
            return;
        }
        values.fill(0.0);
        self.assemble(net, st, predict, &mut |_, _, a| {
            if let Some(v) = terms.next().and_then(|&s| values.get_mut(s)) {
                *v += a;
            }
        });
    }

    /// Writes the Jacobian at `st` into `dense`, a column-major `dim × dim` matrix (`(r, c)` at
    /// `c·dim + r`) zeroed by the caller, through the dense position of every term: the same sums,
    /// in the same order, as [`Self::jacobian_values`], without the compressed values and their
    /// scatter. O(terms). False, with nothing written, when the system has more than
    /// [`DENSE_POSITIONS_MAX`] unknowns (no dense positions are kept) or `dense` is not
    /// `dim × dim`.
    pub(crate) fn jacobian_dense(&self, net: &Network, st: &State, predict: bool, dense: &mut [f64]) -> bool {
        let m = self.dim();
        if m > DENSE_POSITIONS_MAX || dense.len() != m * m {
            return false;
        }
        let mut terms = self.dense_positions.iter();
        self.assemble(net, st, predict, &mut |_, _, a| {
            if let Some(v) = terms.next().and_then(|&s| dense.get_mut(s as usize)) {
                *v += a;
            }
        });
        true
    }
}

/// The dense position (`c·n + r` in a column-major `n × n` matrix) of every term, through its
/// slot in the compressed pattern.
fn dense_positions(pattern: &CscPattern, slots: &[usize]) -> Vec<u32> {
    let n = pattern.n;
    let mut entry = Vec::with_capacity(pattern.nnz());
    for c in 0..n {
        let rows = &pattern.row_idx[pattern.col_ptr[c]..pattern.col_ptr[c + 1]];
        // Below DENSE_POSITIONS_MAX unknowns, n² fits in u32.
        entry.extend(rows.iter().map(|&r| (c * n + r) as u32));
    }
    slots.iter().map(|&s| entry[s]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The small cases: the shipped DCS3 variants and the special cases of `tests/cases/`.
    const CASES: [&str; 9] = [
        include_str!("../../data/cigre_dcs3.toml"),
        include_str!("../../data/cigre_dcs3_shunt.toml"),
        include_str!("../../tests/cases/droop_islands.toml"),
        include_str!("../../tests/cases/fixed_nh.toml"),
        include_str!("../../tests/cases/monopole_ohm.toml"),
        include_str!("../../tests/cases/pfc_at_slack.toml"),
        include_str!("../../tests/cases/pfc_chain.toml"),
        include_str!("../../tests/cases/reversed_orientation.toml"),
        include_str!("../../tests/cases/two_pfcs.toml"),
    ];

    /// The [`CASES`], then generated grids of `(buses, pfcs)` (seed 1).
    fn cases_and_generated(generated: &[(usize, usize)]) -> Vec<crate::Grid> {
        let mut grids: Vec<crate::Grid> = CASES
            .iter()
            .map(|text| crate::parse_case(text, "case").expect("shipped case"))
            .collect();
        for &(buses, pfcs) in generated {
            let options = crate::GenerateOptions::new(buses, 1).with_pfcs(pfcs);
            grids.push(crate::generate(&options).expect("generated grid"));
        }
        grids
    }

    /// The residual's verdict judged lazily (on the tolerance, then on bounds of the round-off
    /// floors, then on the floors) is the one judged on the floors, at the solution and at
    /// states perturbed by 1e-13 to 1e-3 pu, at tolerances from 1e-14 to 1e-3 pu: on the shipped
    /// cases, generated grids, and DCS3 with a line of 2e-7 Ω per km (a floor of about 1e-9 pu,
    /// which decides convergence between the tolerance and 1e-8 pu).
    #[test]
    fn the_lazy_verdict_is_the_verdict_on_the_floors() {
        let mut grids = cases_and_generated(&[(30, 0), (200, 4)]);
        let stiff = CASES[0].replacen("r_ohm_per_km = 0.0095", "r_ohm_per_km = 2e-7", 1);
        grids.push(crate::parse_case(&stiff, "stiff").expect("valid case"));
        let (mut decided_by_floor, mut checked) = (0, 0);
        for grid in &grids {
            let problem = crate::Problem::from_network(Network::from_grid(grid));
            let solved = problem.solve(&crate::SolveOptions {
                tolerance_pu: 1e-12,
                ..crate::SolveOptions::default()
            });
            let (sys, net) = (problem.system(), problem.network());
            for delta in [
                0.0, 1e-13, 1e-12, 1e-11, 1e-10, 3e-10, 1e-9, 3e-9, 1e-8, 1e-6, 1e-3,
            ] {
                // Alternate signs, so that the mismatches do not cancel.
                let x: Vec<f64> = solved
                    .x
                    .iter()
                    .enumerate()
                    .map(|(k, &x)| x + if k % 2 == 0 { delta } else { -delta })
                    .collect();
                for tol in [1e-14, 1e-12, 1e-10, 1e-9, 1e-8, 1e-3] {
                    let (mut lazy, mut exact) = (problem.state_at(&x), problem.state_at(&x));
                    let a = sys.evaluate(net, &mut lazy, tol);
                    let b = sys.floors(net, &mut exact, tol);
                    let same = (a.worst.to_bits(), a.worst_row, a.merit.to_bits(), a.converged);
                    let want = (b.worst.to_bits(), b.worst_row, b.merit.to_bits(), b.converged);
                    assert_eq!(same, want, "{}: delta {delta}, tol {tol}", grid.name());
                    assert_eq!(lazy.f, exact.f);
                    let by_tol = exact.f.iter().all(|f| f.abs() <= tol);
                    decided_by_floor += usize::from(b.converged && !by_tol);
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, grids.len() * 66);
        // The stiff case converges on its floor at some of these points (the test would not
        // see a wrong floor verdict otherwise).
        assert!(decided_by_floor > 0, "no verdict depended on a floor");
    }

    /// Without converter groups the pattern read off G's rows is the enumerated one, slot for
    /// slot; with them there is none, and the enumeration is used.
    #[test]
    fn single_bus_pattern_is_the_enumerated_pattern() {
        let grids = cases_and_generated(&[(30, 0), (200, 0), (200, 4)]);
        let mut single = 0;
        for grid in &grids {
            let net = Network::from_grid(grid);
            let sys = System::new(&net);
            let enumerated = sys.enumerated_pattern(&net);
            assert_eq!((sys.pattern.clone(), sys.slots.clone()), enumerated);
            let singletons = sys.layout.groups.len() == sys.layout.order.len();
            match sys.single_bus_pattern() {
                Some(found) => {
                    assert!(singletons);
                    assert_eq!(found, enumerated);
                    single += 1;
                }
                None => assert!(!singletons),
            }
        }
        // The generated grids without PFCs (every shipped case has converters).
        assert_eq!(single, 2, "grids without converter groups");
    }

    /// The dense fill is the compressed fill scattered, to the bit, with and without the
    /// prediction, at a state away from the flat start.
    #[test]
    fn dense_fill_is_the_compressed_fill_scattered() {
        let mut checked = 0;
        for text in CASES {
            let grid = crate::parse_case(text, "case").expect("shipped case");
            let net = Network::from_grid(&grid);
            let sys = System::new(&net);
            let m = sys.dim();
            assert!(m <= DENSE_POSITIONS_MAX, "{m} unknowns");
            let x: Vec<f64> = sys
                .layout()
                .unknowns
                .iter()
                .enumerate()
                .map(|(k, u)| match u {
                    Unknown::Voltage(_) => 1.0 - 0.003 * k as f64,
                    Unknown::Ratio(_) => 0.01 + 0.002 * k as f64,
                })
                .collect();
            let mut st = State::default();
            sys.alloc_state(&net, &mut st);
            sys.state(&net, &x, &mut st);
            for predict in [false, true] {
                let mut values = vec![f64::NAN; sys.pattern().nnz()];
                sys.jacobian_values(&net, &st, predict, &mut values);
                let p = sys.pattern();
                let mut expect = vec![0.0; m * m];
                for c in 0..m {
                    for k in p.col_ptr[c]..p.col_ptr[c + 1] {
                        expect[c * m + p.row_idx[k]] = values[k];
                    }
                }
                let mut dense = vec![0.0; m * m];
                assert!(sys.jacobian_dense(&net, &st, predict, &mut dense));
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&dense), bits(&expect));
                assert!(expect.iter().any(|&v| v != 0.0));
                // A matrix of the wrong size is refused, and left alone.
                let mut short = vec![0.0; m * m - 1];
                assert!(!sys.jacobian_dense(&net, &st, predict, &mut short));
                assert!(short.iter().all(|&v| v == 0.0));
            }
            checked += 1;
        }
        assert_eq!(checked, CASES.len());
    }
}
