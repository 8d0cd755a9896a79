//! How SPDC-PFCs shape the unknowns and equations of the power flow (paper Section III-B).
//!
//! An ideal SPDC-PFC between input bus `i` and output bus `k` imposes (eqs. 2, 17, 18)
//!
//! ```text
//! V_k = (1 + n_H) · V_i          P into the device at i = P out of the device at k
//! ```
//!
//! Buses tied by PFCs form a *group* (a tree; loops are rejected by validation). One bus of each
//! group is its *root*: the slack bus if the group has one, otherwise its first bus. Every member's
//! voltage follows from the root's voltage and the ratios on the path between them:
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

use crate::network::{BusIx, Network, PfcIx, PuBus, PuPfcControl};

/// One unknown of the Newton iteration (a column of the Jacobian).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unknown {
    /// The voltage of a group's root bus (a group without a slack bus).
    Voltage(BusIx),
    /// The ratio `n_H` of a PFC in power mode.
    Ratio(PfcIx),
}

/// One equation of the Newton iteration (a row of the Jacobian).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Equation {
    /// Power balance of the group with this index (see [`Layout::groups`]).
    Balance(usize),
    /// Control equation of a PFC in power mode.
    Control(PfcIx),
}

/// A set of buses tied together by PFCs (a single bus when no PFC touches it).
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// The root bus.
    pub root: BusIx,
    /// All members, root first.
    pub members: Vec<BusIx>,
    /// The root's fixed voltage when the root is a slack bus.
    pub fixed_v_pu: Option<f64>,
    /// Column of the root voltage in the unknown vector, when not fixed.
    pub voltage_unknown: Option<usize>,
}

/// The structure of the unknown vector and the equations for one network.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The groups.
    pub groups: Vec<Group>,
    /// Group of each bus.
    pub group_of: Vec<usize>,
    /// For each bus, the PFCs on the path from its group root, with exponent +1 or −1.
    pub path: Vec<Vec<(PfcIx, f64)>>,
    /// Columns: the unknowns.
    pub unknowns: Vec<Unknown>,
    /// Rows: the equations (as many as unknowns).
    pub equations: Vec<Equation>,
    /// Column of each PFC's ratio, for PFCs in power mode.
    pub ratio_unknown: Vec<Option<usize>>,
}

impl Layout {
    /// Builds the groups, paths, unknowns and equations of a network.
    pub fn new(net: &Network) -> Layout {
        let n = net.n_bus();
        // Adjacency through PFCs: (neighbour, pfc, exponent when stepping to the neighbour).
        let mut adj: Vec<Vec<(usize, PfcIx, f64)>> = vec![Vec::new(); n];
        for (e, p) in net.pfcs.iter().enumerate() {
            adj[p.input.0].push((p.output.0, PfcIx(e), 1.0));
            adj[p.output.0].push((p.input.0, PfcIx(e), -1.0));
        }
        let mut group_of = vec![usize::MAX; n];
        let mut path: Vec<Vec<(PfcIx, f64)>> = vec![Vec::new(); n];
        let mut groups = Vec::new();
        for start in 0..n {
            if group_of[start] != usize::MAX {
                continue;
            }
            if adj[start].is_empty() {
                // No PFC at this bus: a group of one, its own root, with an empty path (skips the
                // searches below, about a tenth of a DCS3 solve's instructions).
                group_of[start] = groups.len();
                groups.push(Group {
                    root: BusIx(start),
                    members: vec![BusIx(start)],
                    fixed_v_pu: slack_voltage(&net.buses[start]),
                    voltage_unknown: None,
                });
                continue;
            }
            // Collect the group by depth-first search, then pick the root and lay out the paths.
            let mut members = vec![start];
            let mut seen = vec![start];
            group_of[start] = groups.len();
            while let Some(u) = seen.pop() {
                for &(w, _, _) in &adj[u] {
                    if group_of[w] == usize::MAX {
                        group_of[w] = groups.len();
                        members.push(w);
                        seen.push(w);
                    }
                }
            }
            let root = members
                .iter()
                .copied()
                .find(|&b| slack_voltage(&net.buses[b]).is_some())
                .unwrap_or(start);
            let mut ordered = vec![root];
            let mut visited = vec![false; members.len()];
            let pos = |b: usize| members.iter().position(|&m| m == b).unwrap_or(0);
            visited[pos(root)] = true;
            path[root].clear();
            let mut k = 0;
            while k < ordered.len() {
                let u = ordered[k];
                for &(w, e, s) in &adj[u] {
                    if !visited[pos(w)] {
                        visited[pos(w)] = true;
                        let mut pw = path[u].clone();
                        pw.push((e, s));
                        path[w] = pw;
                        ordered.push(w);
                    }
                }
                k += 1;
            }
            groups.push(Group {
                root: BusIx(root),
                members: ordered.into_iter().map(BusIx).collect(),
                fixed_v_pu: slack_voltage(&net.buses[root]),
                voltage_unknown: None,
            });
        }
        let mut unknowns = Vec::new();
        let mut equations = Vec::new();
        for (gi, g) in groups.iter_mut().enumerate() {
            if g.fixed_v_pu.is_none() {
                g.voltage_unknown = Some(unknowns.len());
                unknowns.push(Unknown::Voltage(g.root));
                equations.push(Equation::Balance(gi));
            }
        }
        let mut ratio_unknown = vec![None; net.pfcs.len()];
        for (e, p) in net.pfcs.iter().enumerate() {
            if let PuPfcControl::Power { .. } = p.control {
                ratio_unknown[e] = Some(unknowns.len());
                unknowns.push(Unknown::Ratio(PfcIx(e)));
                equations.push(Equation::Control(PfcIx(e)));
            }
        }
        Layout {
            groups,
            group_of,
            path,
            unknowns,
            equations,
            ratio_unknown,
        }
    }

    /// Number of unknowns (= equations).
    pub fn dim(&self) -> usize {
        self.unknowns.len()
    }
}

/// The fixed voltage of a slack bus; `None` for other buses.
fn slack_voltage(bus: &PuBus) -> Option<f64> {
    match *bus {
        PuBus::Slack { v_pu } => Some(v_pu),
        _ => None,
    }
}
