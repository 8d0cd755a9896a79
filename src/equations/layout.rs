//! How converters shape the unknowns and equations of the power flow (paper Section III-B).
//!
//! An ideal SPDC-PFC between input bus `i` and output bus `k` imposes (eqs. 2, 17, 18), and a
//! DC/DC converter likewise in per unit on its buses' own bases
//!
//! ```text
//! V_k = (1 + n_H) · V_i          P into the device at i = P out of the device at k
//! ```
//!
//! Buses tied by converters (PFCs and DC/DC converters, [`Converter`]) form a *group* (a tree; loops are rejected by validation). One bus of each
//! group is its *root*: the slack bus if the group has one, otherwise its first bus that is no PFC's
//! output (its first bus when every one is). Every member's
//! voltage follows from the root's voltage and the ratios on the path between them, and is computed
//! from its parent's in breadth-first order (linear time, whatever the depth of the tree):
//!
//! ```text
//! V_b = V_root · m_b,     m_b = Π over the PFCs e on the path root → b of (1 + n_e)^(±1)
//! ```
//!
//! (+1 when the path crosses e from input to output, −1 the other way). Because the devices are
//! lossless, their internal powers cancel when the bus balances of a group are added up (eq. 17),
//! which leaves one balance equation per group:
//!
//! ```text
//! F_group = Σ_{b ∈ group} ( V_b · Σ_j G_bj V_j − P_b^sched(V_b) ) = 0
//! ```
//!
//! A PFC in power mode adds its ratio `n_H` as an unknown (eq. 19) and the control equation
//! `F_e = P_line→at(V) − P* = 0` (eqs. 16, 20, 23) — one row and one column per controlling PFC, as
//! in the augmented Jacobian of eqs. 15 and 24. A blocked or fixed PFC adds neither.
//! For a grid without PFCs every group is a single bus and this is the plain DC power flow of
//! eqs. 7–14.

use crate::model::ids::{BusIx, Converter, DcdcIx, PfcIx};
use crate::network::{Network, Tying};

/// One unknown of the Newton iteration (a column of the Jacobian).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unknown {
    /// The voltage of a group's root bus (a group without a slack bus).
    Voltage(BusIx),
    /// The ratio of a converter whose ratio is an unknown (a PFC in power or current mode, a DC/DC
    /// converter in power mode).
    Ratio(Converter),
}

/// One equation of the Newton iteration (a row of the Jacobian).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Equation {
    /// Power balance of the group with this index (see [`Layout::groups`]).
    Balance(usize),
    /// Control equation of a PFC in power or current mode.
    Control(PfcIx),
    /// Power set-point of a DC/DC converter in power mode: the power through it, input → output,
    /// is the power the buses beyond it (away from the group root) draw from it,
    /// `±Σ_{c ∈ beyond} (V_c·I_c − P_c^sched(V_c))`.
    Throughput(DcdcIx),
    /// A PFC held at its converter rating by the limit driver: `side · n/(1+n) · P_through −
    /// rating = 0`, with `P_through` the power the buses beyond it draw, as for
    /// [`Equation::Throughput`] (eq. 3: `|ΔV·I| = rating`).
    Rating(PfcIx),
}

/// A set of buses tied together by PFCs (a single bus when no PFC touches it).
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// The root bus.
    pub root: BusIx,
    /// Its members are `Layout::order[start..end]`, root first, each after its parent.
    pub start: usize,
    /// End of the member range in [`Layout::order`].
    pub end: usize,
    /// The root's fixed voltage when the root is a slack bus.
    pub fixed_v_pu: Option<f64>,
    /// Column of the root voltage in the unknown vector, when not fixed.
    pub voltage_unknown: Option<usize>,
}

/// How a bus hangs on its parent in its group's tree: `V_bus = V_parent · (1 + n)^exponent`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tie {
    /// The parent bus (nearer the root).
    pub parent: BusIx,
    /// The converter between them.
    pub converter: Converter,
    /// Its position in [`Network::converters`]' order (index of the solver's ratio vectors).
    pub slot: usize,
    /// +1 when the bus is the PFC's output (the parent its input), −1 the other way.
    pub exponent: f64,
}

/// A ratio unknown on the path from a group's root to a bus: `∂V_bus/∂n = exponent · V_bus / (1 + n)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RatioOnPath {
    /// The converter's position in [`Network::converters`]' order.
    pub slot: usize,
    /// Its column in the unknown vector.
    pub column: usize,
    /// ±1 as in [`Tie::exponent`].
    pub exponent: f64,
}

/// The structure of the unknown vector and the equations for one network.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The groups.
    pub groups: Vec<Group>,
    /// All buses, group by group, each group in breadth-first order from its root.
    pub order: Vec<BusIx>,
    /// Group of each bus.
    pub group_of: Vec<usize>,
    /// Each bus's tie to its parent (`None` for a root).
    pub parent: Vec<Option<Tie>>,
    /// Columns: the unknowns.
    pub unknowns: Vec<Unknown>,
    /// Rows: the equations (as many as unknowns).
    pub equations: Vec<Equation>,
    /// Column of each converter's ratio (by position in [`Network::converters`]' order), for
    /// converters whose ratio is an unknown.
    pub ratio_unknown: Vec<Option<usize>>,
    /// `ratios[ratio_ptr[b]..ratio_ptr[b + 1]]`: the ratio unknowns on the path root → `b`
    /// (empty when the layout has no ratio unknowns: every path is empty).
    ratio_ptr: Vec<usize>,
    ratios: Vec<RatioOnPath>,
    /// For a DC/DC converter in power mode (by [`DcdcIx`]): the buses beyond it (see
    /// [`Equation::Throughput`]).
    pub beyond: Vec<Vec<BusIx>>,
    /// For a DC/DC converter in power mode (by [`DcdcIx`]): +1 when the buses beyond it are on its
    /// output side.
    pub throughput_sign: Vec<f64>,
    /// For a PFC held at its rating (by [`PfcIx`]): the buses beyond it.
    pub pfc_beyond: Vec<Vec<BusIx>>,
    /// For a PFC held at its rating (by [`PfcIx`]): +1 when the buses beyond it are on its output
    /// side.
    pub pfc_beyond_sign: Vec<f64>,
}

impl Layout {
    /// Builds the groups, trees, unknowns and equations of a network in O(buses + PFCs) (plus the
    /// ratio unknowns on each bus's path).
    pub fn new(net: &Network) -> Layout {
        let n = net.n_bus();
        let ports: Vec<(Converter, BusIx, BusIx, Tying)> = net.converters().collect();
        // Adjacency through converters in compressed form: (neighbour, slot, exponent stepping to it);
        // none at all (`ptr` left empty) when no converter ties two buses.
        let tied = |t: &Tying| *t != Tying::Out;
        let mut ptr = Vec::new();
        let mut adj = Vec::new();
        if ports.iter().any(|p| tied(&p.3)) {
            let mut deg = vec![0usize; n + 1];
            for (_, i, o, _) in ports.iter().filter(|p| tied(&p.3)) {
                deg[i.0] += 1;
                deg[o.0] += 1;
            }
            ptr = vec![0usize; n + 1];
            for b in 0..n {
                ptr[b + 1] = ptr[b] + deg[b];
            }
            let mut fill = ptr.clone();
            adj = vec![(0usize, 0usize, 0.0f64); ptr[n]];
            for (e, (_, i, o, _)) in ports.iter().enumerate().filter(|(_, p)| tied(&p.3)) {
                adj[fill[i.0]] = (o.0, e, 1.0);
                fill[i.0] += 1;
                adj[fill[o.0]] = (i.0, e, -1.0);
                fill[o.0] += 1;
            }
        }
        let neighbours = |b: usize| match ptr.get(b..b + 2) {
            Some(&[start, end]) => &adj[start..end],
            _ => &[][..],
        };
        let mut ratio_unknown = vec![None; ports.len()];
        // At most one unknown and one equation per group and per converter.
        let mut unknowns = Vec::with_capacity(n + ports.len());
        let mut equations = Vec::with_capacity(n + ports.len());
        // `n`: no group yet (a fill that is not a byte pattern, unlike `usize::MAX`'s memset).
        let mut group_of = vec![n; n];
        let mut parent = vec![None; n];
        let mut order = Vec::with_capacity(n);
        let mut groups = Vec::with_capacity(n);
        // First pass: the members of each group (any order), to find its root.
        let mut members = Vec::new();
        for start in 0..n {
            if group_of[start] != n {
                continue;
            }
            let gi = groups.len();
            if neighbours(start).is_empty() {
                // A bus no converter ties: a group of its own, its root.
                group_of[start] = gi;
                order.push(BusIx(start));
                Self::push_group(
                    net,
                    start,
                    order.len() - 1,
                    order.len(),
                    &mut groups,
                    &mut unknowns,
                    &mut equations,
                );
                continue;
            }
            members.clear();
            members.push(start);
            group_of[start] = gi;
            let mut k = 0;
            while k < members.len() {
                let u = members[k];
                for &(w, _, _) in neighbours(u) {
                    if group_of[w] == n {
                        group_of[w] = gi;
                        members.push(w);
                    }
                }
                k += 1;
            }
            // The slack; else the first member that is no PFC's output, so that a PFC's output
            // hangs on its input (`V_k = (1 + n_H)·V_i`, as in eq. 2), which the solver's
            // elimination of series PFCs needs; else the first member.
            let pfc_output = |b: usize| {
                neighbours(b)
                    .iter()
                    .any(|&(_, e, step)| step < 0.0 && matches!(ports[e].0, Converter::Pfc(_)))
            };
            let root = members
                .iter()
                .copied()
                .find(|&b| net.buses[b].slack_voltage().is_some())
                .or_else(|| members.iter().copied().filter(|&b| !pfc_output(b)).min())
                .unwrap_or(start);
            // Second pass: breadth-first from the root, recording each bus's tie to its parent.
            let begin = order.len();
            order.push(BusIx(root));
            let mut k = begin;
            while k < order.len() {
                let u = order[k].0;
                for &(w, e, s) in neighbours(u) {
                    if w != root && parent[w].is_none() {
                        parent[w] = Some(Tie {
                            parent: BusIx(u),
                            converter: ports[e].0,
                            slot: e,
                            exponent: s,
                        });
                        order.push(BusIx(w));
                    }
                }
                k += 1;
            }
            Self::push_group(
                net,
                root,
                begin,
                order.len(),
                &mut groups,
                &mut unknowns,
                &mut equations,
            );
        }
        let rated = |p: PfcIx| matches!(net.pfcs[p.0].held, Some(crate::network::Hold::Rating { .. }));
        for (e, &(c, _, _, t)) in ports.iter().enumerate() {
            if !matches!(t, Tying::Unknown { .. }) {
                continue;
            }
            let equation = match c {
                Converter::Pfc(p) if rated(p) => Equation::Rating(p),
                Converter::Pfc(p) => Equation::Control(p),
                Converter::Dcdc(d) => Equation::Throughput(d),
            };
            ratio_unknown[e] = Some(unknowns.len());
            unknowns.push(Unknown::Ratio(c));
            equations.push(equation);
        }
        // The buses beyond each DC/DC converter in power mode and each PFC held at its rating, and
        // the sign of the power through it.
        let mut beyond = vec![Vec::new(); net.dcdcs.len()];
        let mut throughput_sign = vec![0.0; net.dcdcs.len()];
        let mut pfc_beyond = vec![Vec::new(); net.pfcs.len()];
        let mut pfc_beyond_sign = vec![0.0; net.pfcs.len()];
        let mut mark = vec![false; n];
        for (e, &(c, input, output, t)) in ports.iter().enumerate() {
            let needed = match c {
                Converter::Dcdc(_) => matches!(t, Tying::Unknown { .. }),
                Converter::Pfc(p) => rated(p) && matches!(t, Tying::Unknown { .. }),
            };
            if !needed {
                continue;
            }
            let far = match parent[output.0] {
                Some(t) if t.slot == e => output,
                _ => input,
            };
            let sign = if far == output { 1.0 } else { -1.0 };
            let g = &groups[group_of[far.0]];
            let mut sub = Vec::new();
            for &b in &order[g.start..g.end] {
                let inside = b == far || parent[b.0].is_some_and(|t| mark[t.parent.0]);
                if inside {
                    mark[b.0] = true;
                    sub.push(b);
                }
            }
            for b in &sub {
                mark[b.0] = false;
            }
            match c {
                Converter::Dcdc(d) => {
                    throughput_sign[d.0] = sign;
                    beyond[d.0] = sub;
                }
                Converter::Pfc(p) => {
                    pfc_beyond_sign[p.0] = sign;
                    pfc_beyond[p.0] = sub;
                }
            }
        }
        let (ratio_ptr, by_bus) = if ratio_unknown.iter().all(Option::is_none) {
            // No ratio unknowns: every path is empty (no pointers; see `ratio_span`).
            (Vec::new(), Vec::new())
        } else {
            Self::ratios_on_paths(n, &order, &parent, &ratio_unknown)
        };
        Layout {
            groups,
            order,
            group_of,
            parent,
            unknowns,
            equations,
            ratio_unknown,
            ratio_ptr,
            ratios: by_bus,
            beyond,
            throughput_sign,
            pfc_beyond,
            pfc_beyond_sign,
        }
    }

    /// The ratio unknowns on each bus's path, bus after bus, and where each bus's list starts: its
    /// parent's, plus its own tie if that is one. Buses are visited parents first (in `order`),
    /// and the lists are stored in that order, then re-indexed by bus so that the starts are
    /// monotone.
    fn ratios_on_paths(
        n: usize,
        order: &[BusIx],
        parent: &[Option<Tie>],
        ratio_unknown: &[Option<usize>],
    ) -> (Vec<usize>, Vec<RatioOnPath>) {
        let mut ratio_start = vec![0usize; n];
        let mut ratio_len = vec![0usize; n];
        let mut ratios = Vec::new();
        for &b in order {
            let start = ratios.len();
            if let Some(t) = parent[b.0] {
                let (ps, pl) = (ratio_start[t.parent.0], ratio_len[t.parent.0]);
                ratios.extend_from_within(ps..ps + pl);
                if let Some(column) = ratio_unknown[t.slot] {
                    ratios.push(RatioOnPath {
                        slot: t.slot,
                        column,
                        exponent: t.exponent,
                    });
                }
            }
            ratio_start[b.0] = start;
            ratio_len[b.0] = ratios.len() - start;
        }
        let mut ratio_ptr = vec![0usize; n + 1];
        for b in 0..n {
            ratio_ptr[b + 1] = ratio_ptr[b] + ratio_len[b];
        }
        let mut by_bus = Vec::with_capacity(ratios.len());
        for b in 0..n {
            by_bus.extend_from_slice(&ratios[ratio_start[b]..ratio_start[b] + ratio_len[b]]);
        }
        (ratio_ptr, by_bus)
    }

    /// Appends the group rooted at `root` whose members are `order[start..end]`, with its root
    /// voltage's unknown and balance equation when the root is no slack.
    fn push_group(
        net: &Network,
        root: usize,
        start: usize,
        end: usize,
        groups: &mut Vec<Group>,
        unknowns: &mut Vec<Unknown>,
        equations: &mut Vec<Equation>,
    ) {
        let fixed_v_pu = net.buses[root].slack_voltage();
        let voltage_unknown = if fixed_v_pu.is_none() {
            unknowns.push(Unknown::Voltage(BusIx(root)));
            equations.push(Equation::Balance(groups.len()));
            Some(unknowns.len() - 1)
        } else {
            None
        };
        groups.push(Group {
            root: BusIx(root),
            start,
            end,
            fixed_v_pu,
            voltage_unknown,
        });
    }

    /// Number of unknowns (= equations).
    pub fn dim(&self) -> usize {
        self.unknowns.len()
    }

    /// The members of group `g`, root first, each after its parent.
    pub fn members(&self, g: usize) -> &[BusIx] {
        let grp = &self.groups[g];
        &self.order[grp.start..grp.end]
    }

    /// The ratio unknowns on the path from bus `b`'s group root to `b`.
    pub fn ratios_on_path(&self, b: BusIx) -> &[RatioOnPath] {
        &self.ratios[self.ratio_span(b)]
    }

    /// Where [`Self::ratios_on_path`] of bus `b` lies in [`Self::ratio_entries`].
    pub(crate) fn ratio_span(&self, b: BusIx) -> std::ops::Range<usize> {
        match self.ratio_ptr.get(b.0..b.0 + 2) {
            Some(&[start, end]) => start..end,
            // No ratio unknowns (no pointers kept), or no such bus.
            _ => 0..0,
        }
    }

    /// The ratio unknowns on the paths of all buses, bus after bus.
    pub(crate) fn ratio_entries(&self) -> &[RatioOnPath] {
        &self.ratios
    }

    /// For converter `c`, the bus on the side away from its group's root (the one whose tie is `c`).
    pub fn far_terminal(&self, net: &Network, c: Converter) -> BusIx {
        let (input, output) = net.converter_terminals(c);
        match self.parent[output.0] {
            Some(t) if t.converter == c => output,
            _ => input,
        }
    }

    /// The column of converter `c`'s ratio, when it is an unknown.
    pub fn ratio_column(&self, net: &Network, c: Converter) -> Option<usize> {
        self.ratio_unknown[net.converter_slot(c)]
    }
}
