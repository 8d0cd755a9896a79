//! Topology checks, on the resolved indices: converters free of loops and of two slacks tied by
//! ratios, a voltage-setting bus in every island, no section whose voltage level only power-mode
//! converters could set, and every power-mode PFC on a line whose flow it can change.
//!
//! Definitions (the same in every output):
//! - an **island** is a set of buses joined by lines and converters in the solve (PFCs and DC/DC
//!   converters tie their buses; the report's islands table splits at DC/DC converters, see
//!   [`crate::solution`]);
//! - a **group** is a set of buses tied by converters only (a tree; its voltages follow one root);
//! - a **level set** is a set of buses tied by lines and by converters whose ratio is known
//!   (blocked or fixed).

use std::collections::HashMap;

use crate::error::{ElementKind, ValidationError};
use crate::graph::{Adjacency, Bridges, UnionFind};
use crate::model::elements::{BusKind, DcdcMode};
use crate::model::grid::{GridParts, Resolved};

/// A converter in the solve as a tie between two buses.
struct Tie<'a> {
    kind: ElementKind,
    id: &'a str,
    input: usize,
    output: usize,
    /// The ratio is known (blocked or fixed).
    known: bool,
}

/// What the topology checks read: the parts, their resolved indices, and which elements are in
/// the solve.
struct View<'a> {
    p: &'a GridParts,
    r: &'a Resolved,
    /// A line read as out of service whatever its `in_service` says (a line outage checked
    /// without copying the parts).
    line_out: Option<usize>,
}

impl View<'_> {
    fn bus_on(&self, b: usize) -> bool {
        self.p.buses[b].in_service
    }

    fn line_active(&self, k: usize) -> bool {
        let (f, t) = self.r.line_ends[k];
        self.line_out != Some(k) && self.p.lines[k].in_service && self.bus_on(f.0) && self.bus_on(t.0)
    }

    /// The converters in the solve, PFCs then DC/DCs.
    fn ties(&self) -> Vec<Tie<'_>> {
        let pfcs = self.p.pfcs.iter().enumerate().filter_map(|(k, p)| {
            let (i, o) = self.r.pfc_ends[k];
            (p.in_service && self.bus_on(i.0) && self.bus_on(o.0)).then(|| Tie {
                kind: ElementKind::Pfc,
                id: p.id.as_str(),
                input: i.0,
                output: o.0,
                known: !p.mode.is_controlling(),
            })
        });
        let dcdcs = self.p.dcdcs.iter().enumerate().filter_map(|(k, d)| {
            let (i, o) = self.r.dcdc_ends[k];
            (d.in_service && self.bus_on(i.0) && self.bus_on(o.0)).then(|| Tie {
                kind: ElementKind::Dcdc,
                id: d.id.as_str(),
                input: i.0,
                output: o.0,
                known: d.mode == DcdcMode::Fixed,
            })
        });
        pfcs.chain(dcdcs).collect()
    }

    /// The bridges of the islands' graph, `marked` counting buses: edges 0..L are the lines
    /// (those out of the solve kept as edges that join nothing), then the converters `ties`
    /// (never bridges to report, but they connect).
    fn bridges(&self, ties: &[Tie<'_>], marked: impl Fn(usize) -> bool) -> Bridges {
        let (p, r) = (self.p, self.r);
        let ends: Vec<Option<(usize, usize)>> = (0..p.lines.len())
            .map(|l| {
                self.line_active(l)
                    .then(|| (r.line_ends[l].0 .0, r.line_ends[l].1 .0))
            })
            .chain(ties.iter().map(|t| Some((t.input, t.output))))
            .collect();
        Bridges::new(&Adjacency::new(p.buses.len(), &ends), p.lines.len(), marked)
    }

    fn sets_voltage(&self, b: usize) -> bool {
        !matches!(self.p.buses[b].kind, BusKind::P { .. })
    }
}

/// Every topology check, in order, with line `line_out` (if any) read as out of service.
pub(super) fn check(p: &GridParts, r: &Resolved, line_out: Option<usize>) -> Result<(), ValidationError> {
    let v = View { p, r, line_out };
    let n = p.buses.len();
    let ties = v.ties();
    let mut islands = UnionFind::new(n);
    for k in 0..p.lines.len() {
        if v.line_active(k) {
            let (f, t) = r.line_ends[k];
            islands.union(f.0, t.0);
        }
    }
    // The converters in the solve tie their buses into groups (trees) and islands.
    let mut groups = UnionFind::new(n);
    // The slack bus of each group (by its root), to find two tied together in one pass.
    let mut group_slack: Vec<Option<usize>> = p
        .buses
        .iter()
        .enumerate()
        .map(|(k, b)| matches!(b.kind, BusKind::Slack { .. }).then_some(k))
        .collect();
    for t in &ties {
        let (ri, ro) = (groups.find(t.input), groups.find(t.output));
        if !groups.union(t.input, t.output) {
            return Err(ValidationError::PfcLoop {
                kind: t.kind,
                pfc: t.id.to_string(),
            });
        }
        islands.union(t.input, t.output);
        // At most one slack per group: two fixed voltages tied by ratios over-determine them.
        let merged = groups.find(t.input);
        match (group_slack[ri], group_slack[ro]) {
            (Some(a), Some(b)) => {
                let (a, b) = (a.min(b), a.max(b));
                return Err(ValidationError::SlacksTiedByPfc {
                    kind: t.kind,
                    pfc: t.id.to_string(),
                    a: p.buses[a].id.clone(),
                    b: p.buses[b].id.clone(),
                });
            }
            (a, b) => group_slack[merged] = a.or(b),
        }
    }
    // Every island needs a bus that sets its voltage level.
    // By island root: None for no bus in service, else whether one sets the voltage.
    let mut has_ref: Vec<Option<bool>> = vec![None; n];
    for k in (0..n).filter(|&k| v.bus_on(k)) {
        let r = islands.find(k);
        has_ref[r] = Some(has_ref[r].unwrap_or(false) | v.sets_voltage(k));
    }
    // The orphan island of the smallest root.
    if let Some(root) = has_ref.iter().position(|&ok| ok == Some(false)) {
        let buses = (0..n)
            .filter(|&k| v.bus_on(k) && islands.find(k) == root)
            .map(|k| p.buses[k].id.clone())
            .collect();
        return Err(ValidationError::IslandWithoutSlack { buses });
    }
    // A power-mode PFC whose controlled line is out of the solve cannot control it (checked
    // first: the section it leaves behind would otherwise be reported as floating).
    for (k, pfc) in p.pfcs.iter().enumerate() {
        let (i, o) = r.pfc_ends[k];
        let active = pfc.in_service && v.bus_on(i.0) && v.bus_on(o.0);
        if let (true, true, Some((line, _))) = (active, pfc.mode.is_controlling(), r.pfc_control[k]) {
            if !v.line_active(line.0) {
                return Err(out_of_service(&pfc.id, &p.lines[line.0].id));
            }
        }
    }
    if !(p.pfcs.is_empty() && p.dcdcs.is_empty()) {
        floating_sections(&v, &ties)?;
    }
    controllable(&v, &ties, &mut islands)
}

/// What the topology checks need to answer many line outages of one valid grid quickly: which
/// lines are bridges of the islands' graph (lines and converters in the solve), and whether any
/// converter in the solve controls (a PFC in power or current mode, a DC/DC converter not fixed).
///
/// When no converter controls, an outage of a line that is not a bridge passes every check
/// [`check`] makes, so it needs none of them:
/// - the converter loops and the slacks tied by ratios do not read the lines;
/// - the islands are those of the valid grid (the line's ends stay joined), so each keeps its
///   voltage-setting bus;
/// - every converter's ratio is known, so the level sets are the islands and no converter joins
///   two of them: no floating section;
/// - no PFC controls, so none loses its line or its controllability.
///
/// Any other outage (a bridge, or a grid with a controlling converter) is checked in full.
#[derive(Debug, Clone)]
pub(crate) struct LineOutShortcut {
    /// Per line: out, it needs the full check.
    full_check: Vec<bool>,
}

impl LineOutShortcut {
    /// The shortcut of the valid grid `p` (resolved as `r`). O(buses + lines + converters).
    pub(crate) fn new(p: &GridParts, r: &Resolved) -> LineOutShortcut {
        let v = View { p, r, line_out: None };
        let ties = v.ties();
        let full_check = if ties.iter().any(|t| !t.known) {
            vec![true; p.lines.len()]
        } else {
            let bridges = v.bridges(&ties, |_| false);
            (0..p.lines.len()).map(|l| bridges.split(l).is_some()).collect()
        };
        LineOutShortcut { full_check }
    }

    /// [`check`] with line `line` out, made in full only where the shortcut does not answer.
    pub(crate) fn check(&self, p: &GridParts, r: &Resolved, line: usize) -> Result<(), ValidationError> {
        if self.full_check.get(line).copied().unwrap_or(true) {
            check(p, r, Some(line))
        } else {
            Ok(())
        }
    }
}

fn out_of_service(pfc: &str, line: &str) -> ValidationError {
    ValidationError::UncontrollableLine {
        pfc: pfc.to_string(),
        line: line.to_string(),
        reason: "the line is out of service (give the PFC mode \"blocked\" or \"fixed\")".into(),
    }
}

/// A level set joined to the rest of its island only through power-mode converters and without
/// a slack or droop bus of its own has no defined voltage level: every power into it is fixed, so
/// only its losses (∝ 1/V²) could set its level, and Newton's Jacobian is singular at the flat
/// start and nearly so at any solution. Reject it, naming the buses and the converters around it.
fn floating_sections(v: &View<'_>, ties: &[Tie<'_>]) -> Result<(), ValidationError> {
    let n = v.p.buses.len();
    let mut sets = UnionFind::new(n);
    for k in 0..v.p.lines.len() {
        if v.line_active(k) {
            let (f, t) = v.r.line_ends[k];
            sets.union(f.0, t.0);
        }
    }
    for t in ties.iter().filter(|t| t.known) {
        sets.union(t.input, t.output);
    }
    let set = sets.roots();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (b, &r) in set.iter().enumerate() {
        members[r].push(b);
    }
    // Converters with exactly one terminal in a set are its only ties to the rest.
    let mut around: Vec<Vec<&Tie<'_>>> = vec![Vec::new(); n];
    for t in ties {
        let (si, so) = (set[t.input], set[t.output]);
        if si != so {
            around[si].push(t);
            around[so].push(t);
        }
    }
    for root in 0..n {
        let m = &members[root];
        if m.is_empty() || !v.bus_on(m[0]) || around[root].is_empty() || m.iter().any(|&b| v.sets_voltage(b))
        {
            continue;
        }
        let of = |kind: ElementKind| -> Vec<String> {
            around[root]
                .iter()
                .filter(|t| t.kind == kind)
                .map(|t| t.id.to_string())
                .collect()
        };
        return Err(ValidationError::FloatingSection {
            buses: m.iter().map(|&b| v.p.buses[b].id.clone()).collect(),
            pfcs: of(ElementKind::Pfc),
            dcdcs: of(ElementKind::Dcdc),
        });
    }
    Ok(())
}

/// A power-mode PFC can only control a line whose flow it can change: the line must be in the
/// PFC's island, no other power-mode PFC may control it, and it must not be the only tie of a
/// part of the grid whose powers are all fixed (its flow is then fixed by those powers).
fn controllable(v: &View<'_>, ties: &[Tie<'_>], islands: &mut UnionFind) -> Result<(), ValidationError> {
    let (p, r) = (v.p, v.r);
    let mut controlled: HashMap<usize, &str> = HashMap::new();
    let mut bridges: Option<Bridges> = None;
    for (k, pfc) in p.pfcs.iter().enumerate() {
        let (i, o) = r.pfc_ends[k];
        let active = pfc.in_service && v.bus_on(i.0) && v.bus_on(o.0);
        let (true, Some((li, _)), true) = (pfc.mode.is_controlling(), r.pfc_control[k], active) else {
            continue;
        };
        let line = &p.lines[li.0];
        if let Some(other) = controlled.insert(li.0, pfc.id.as_str()) {
            return Err(ValidationError::LineControlledTwice {
                line: line.id.clone(),
                a: other.to_string(),
                b: pfc.id.clone(),
            });
        }
        if !v.line_active(li.0) {
            return Err(out_of_service(&pfc.id, &line.id));
        }
        let (from, _) = r.line_ends[li.0];
        if islands.find(from.0) != islands.find(i.0) {
            return Err(ValidationError::UncontrollableLine {
                pfc: pfc.id.clone(),
                line: line.id.clone(),
                reason: "the line is in another DC island".into(),
            });
        }
        // If the line is a bridge, is one side without a voltage-setting bus?
        let bridges = bridges.get_or_insert_with(|| v.bridges(ties, |b| v.sets_voltage(b)));
        let Some((child, below)) = bridges.split(li.0) else {
            continue;
        };
        let from_is_child = from.0 == child;
        let island_refs = bridges.marked_in_part(child);
        for from_side in [true, false] {
            let inside = from_side == from_is_child;
            let refs = if inside { below } else { island_refs - below };
            if refs == 0 {
                let names: Vec<&str> = bridges
                    .side(child, inside)
                    .into_iter()
                    .map(|b| p.buses[b].id.as_str())
                    .collect();
                return Err(ValidationError::UncontrollableLine {
                    pfc: pfc.id.clone(),
                    line: line.id.clone(),
                    reason: format!(
                        "the line is the only tie of buses [{}], whose powers are all fixed, so its flow is fixed by them",
                        names.join(", ")
                    ),
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::model::PfcMode;
    use crate::{generate, parse_case, GenerateOptions, Grid};

    /// The shortcut answers as the full check for every line, and answers without it for the
    /// lines that are not bridges when no converter controls.
    #[test]
    fn the_line_out_shortcut_answers_as_the_full_check() {
        let dcs3 = parse_case(include_str!("../../../data/cigre_dcs3.toml"), "dcs3").unwrap();
        let blocked = dcs3.edit(|g| g.pfcs[0].mode = PfcMode::Blocked).unwrap();
        let cases: Vec<(Grid, bool)> = vec![
            (dcs3, false),
            (blocked, true),
            (generate(&GenerateOptions::new(60, 3)).unwrap(), true),
            (
                generate(&GenerateOptions::new(60, 3).with_pfcs(2)).unwrap(),
                false,
            ),
        ];
        let (mut skipped, mut errors) = (0, 0);
        for (grid, shortcut_applies) in &cases {
            let (p, r) = (grid.parts(), &grid.ix_for_tests());
            let shortcut = super::LineOutShortcut::new(p, r);
            for l in 0..p.lines.len() {
                let full = super::check(p, r, Some(l));
                assert_eq!(shortcut.check(p, r, l), full, "{} line {l}", grid.name());
                errors += usize::from(full.is_err());
                skipped += usize::from(!shortcut.full_check[l]);
            }
            assert_eq!(
                shortcut.full_check.iter().any(|&f| !f),
                *shortcut_applies,
                "{}",
                grid.name()
            );
        }
        assert!(skipped > 0 && errors > 0, "{skipped} skipped, {errors} errors");
    }
}
