//! The validated grid, in engineering units, with element ids.
//!
//! A [`Grid`] is built either from a case file ([`crate::case`]) or in code with [`GridBuilder`];
//! both end in [`Grid::new`], which checks every reference, sign and range and the island structure,
//! so that everything downstream (per-unit network, solver, report) can assume a well-posed problem.
//!
//! Sign convention: a bus power is the net injection **into the DC grid**, positive for generation.

use std::collections::{HashMap, HashSet};
use std::fmt;
use std::str::FromStr;

use crate::error::{num, ElementKind, ValidationError};
use crate::units::{
    Bases, Configuration, MAX_BASE, MAX_G_PU, MAX_P_PU, MAX_V_PU, MIN_BASE, MIN_DROOP_PU,
    MIN_RATED_CURRENT_KA, MIN_V_PU,
};

/// What a bus holds fixed.
#[derive(Debug, Clone, PartialEq)]
pub enum BusKind {
    /// Fixed voltage; its power balances the island.
    Slack {
        /// Voltage set-point, pu.
        v_pu: f64,
    },
    /// Fixed net injection (0 for a junction).
    P {
        /// Net injection into the grid, MW (+ = generation).
        p_mw: f64,
    },
    /// Voltage droop: `P = P_set − (V − V_ref) / k`, with `V_ref = V` inside the deadband
    /// `|V − V_set| ≤ deadband` and the nearer band edge `V_set ± deadband` outside it (MATACDC's
    /// DVDCSET; without a deadband, `V_ref = V_set`).
    Droop {
        /// `V_set`, pu.
        v_set_pu: f64,
        /// `P_set`, MW, injection into the grid.
        p_set_mw: f64,
        /// `k`, pu voltage per pu power.
        droop_pu: f64,
        /// Half-width of the deadband around `V_set`, pu (0: none).
        deadband_pu: f64,
    },
}

impl BusKind {
    /// The keyword used in case files and output: `slack`, `p`, `droop`.
    pub fn keyword(&self) -> &'static str {
        match self {
            BusKind::Slack { .. } => "slack",
            BusKind::P { .. } => "p",
            BusKind::Droop { .. } => "droop",
        }
    }
}

/// A DC bus.
#[derive(Debug, Clone, PartialEq)]
pub struct Bus {
    /// Unique id.
    pub id: String,
    /// Bus type and set-points.
    pub kind: BusKind,
    /// Its own voltage base, kV (`None`: the grid's `base_voltage_kv`). Per-unit voltages, kV, kA
    /// and loadings of the bus and its lines are on this base; a line joins buses of one base.
    pub base_voltage_kv: Option<f64>,
    /// False for an outage: the bus, and every line and converter at it, is out of the solve.
    pub in_service: bool,
    /// Lowest voltage before a violation is reported, pu (`None`: the grid's, default 0.9).
    pub v_min_pu: Option<f64>,
    /// Highest voltage before a violation is reported, pu (`None`: the grid's, default 1.1).
    pub v_max_pu: Option<f64>,
}

/// How a line's resistance is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Resistance {
    /// Loop resistance of the whole line in per unit (MATACDC's `r`); only with `circuits = 1`,
    /// since whether it covers one circuit or all of them would otherwise be a guess.
    PerUnit {
        /// r, pu.
        r_pu: f64,
    },
    /// Resistance of one conductor of one circuit, Ω.
    Ohm {
        /// R, Ω.
        r_ohm: f64,
    },
    /// Resistance per km of one conductor of one circuit.
    PerKm {
        /// R', Ω/km.
        r_ohm_per_km: f64,
    },
}

/// Cable or overhead line (informational).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineKind {
    /// Cable.
    Cable,
    /// Overhead line.
    Overhead,
}

/// A DC line (one or several identical parallel circuits).
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Unique id.
    pub id: String,
    /// From bus id.
    pub from: String,
    /// To bus id.
    pub to: String,
    /// Cable or overhead, if given.
    pub kind: Option<LineKind>,
    /// Resistance as given.
    pub resistance: Resistance,
    /// Length, km (required with `r_ohm_per_km` and with a shunt conductance).
    pub length_km: Option<f64>,
    /// Identical parallel circuits, ≥ 1.
    pub circuits: u32,
    /// Rating per circuit, kA.
    pub rated_current_ka: Option<f64>,
    /// Shunt conductance to ground per conductor and km, µS/km (eq. 6's `g_si`).
    pub g_us_per_km: f64,
    /// False for an outage: the line carries nothing.
    pub in_service: bool,
    /// Rating of the whole line, MW (the larger of the two ends' powers), beside or instead of
    /// `rated_current_ka`: a flow above it is reported as a violation.
    pub rating_mw: Option<f64>,
}

/// Operating mode of a PFC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PfcMode {
    /// `n_H = 0`: the output follows the input voltage.
    Blocked,
    /// `n_H` fixed at [`Pfc::n_h`].
    Fixed,
    /// `n_H` is an unknown chosen so that the controlled line carries `p_target_mw` into its `at` end.
    Power {
        /// Power flowing out of the controlled line into its `at` bus, MW.
        p_target_mw: f64,
    },
    /// `n_H` is an unknown chosen so that the series current of the controlled line, per circuit,
    /// flowing into its `at` end, is `i_target_ka`.
    Current {
        /// Current per circuit flowing out of the controlled line into its `at` bus, kA.
        i_target_ka: f64,
    },
}

impl PfcMode {
    /// True for the modes whose ratio is an unknown (power and current).
    pub fn is_controlling(&self) -> bool {
        matches!(self, PfcMode::Power { .. } | PfcMode::Current { .. })
    }

    /// The keyword used in case files and output.
    pub fn keyword(&self) -> &'static str {
        match self {
            PfcMode::Blocked => "blocked",
            PfcMode::Fixed => "fixed",
            PfcMode::Power { .. } => "power",
            PfcMode::Current { .. } => "current",
        }
    }
}

/// The line a PFC controls and the end where its power is measured.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlledLine {
    /// Line id.
    pub line: String,
    /// Bus id of the measuring end.
    pub at: String,
}

/// A serial-parallel DC power flow controller (SPDC-PFC): an ideal lossless two-port with
/// `V_output = (1 + n_H) · V_input` (eqs. 1–2, 18) and power in = power out (eq. 17).
#[derive(Debug, Clone, PartialEq)]
pub struct Pfc {
    /// Unique id.
    pub id: String,
    /// Shunt-connected terminal (bus id).
    pub input: String,
    /// Series terminal (bus id).
    pub output: String,
    /// Mode.
    pub mode: PfcMode,
    /// Fixed mode: the ratio; power mode: the initial guess.
    pub n_h: f64,
    /// The controlled line (required in power mode, kept in the others for `--pfc` overrides).
    pub control: Option<ControlledLine>,
    /// Largest `n_H` the device can insert (and `−n_h_max` the smallest, unless `n_h_min` is
    /// given); a target needing more is held at this limit and reported as not met.
    pub n_h_max: f64,
    /// Smallest `n_H` the device can insert (`None`: `−n_h_max`).
    pub n_h_min: Option<f64>,
    /// The converter's rating, MW: `|ΔV · I|` above it holds the PFC at its rating.
    pub rating_mw: Option<f64>,
    /// False for an outage: its two buses are no longer tied.
    pub in_service: bool,
}

/// Operating mode of a DC/DC converter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DcdcMode {
    /// The ratio is fixed at [`Dcdc::ratio`].
    Fixed,
    /// The ratio is an unknown chosen so that `p_mw` flows through the device from input to output.
    Power {
        /// Power through the device, input → output, MW.
        p_mw: f64,
    },
}

impl DcdcMode {
    /// The keyword used in case files and output.
    pub fn keyword(&self) -> &'static str {
        match self {
            DcdcMode::Fixed => "fixed",
            DcdcMode::Power { .. } => "power",
        }
    }
}

/// A DC/DC converter: an ideal lossless two-port between two buses, possibly of different voltage
/// levels, with `V_output = ratio · V_input` in kV and power in = power out. The SPDC-PFC is the
/// special case of a partial rating and a ratio near 1 (`ratio = 1 + n_H` on equal bases).
#[derive(Debug, Clone, PartialEq)]
pub struct Dcdc {
    /// Unique id.
    pub id: String,
    /// Input bus id.
    pub input: String,
    /// Output bus id.
    pub output: String,
    /// Mode.
    pub mode: DcdcMode,
    /// Fixed mode: the ratio, kV/kV; power mode: the initial guess. Default: the ratio of the two
    /// buses' voltage bases (1 pu/pu).
    pub ratio: f64,
    /// Smallest ratio the converter can set (power mode), kV/kV.
    pub ratio_min: Option<f64>,
    /// Largest ratio the converter can set (power mode), kV/kV.
    pub ratio_max: Option<f64>,
    /// Rating, MW: `|P|` above it is reported as a violation of the rating.
    pub rating_mw: Option<f64>,
    /// False for an outage: its two buses are no longer tied.
    pub in_service: bool,
}

/// Default voltage limits of a bus, pu: a violation is reported outside 0.9–1.1 pu.
pub const DEFAULT_V_LIMITS_PU: (f64, f64) = (0.9, 1.1);

/// Default [`Pfc::n_h_max`]: a series voltage of a quarter of the bus voltage is far beyond any
/// fractionally rated device, so hitting it means the target cannot be reached by a real SPDC-PFC.
pub const DEFAULT_N_H_MAX: f64 = 0.25;

/// A validated grid in engineering units. Construct with [`Grid::new`] or [`GridBuilder`].
///
/// The fields are private so that every `Grid` is valid: to change one, take it apart with
/// [`Grid::into_parts`] and build it again with [`Grid::new`], which validates.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    name: String,
    bases: Bases,
    buses: Vec<Bus>,
    lines: Vec<Line>,
    pfcs: Vec<Pfc>,
    dcdcs: Vec<Dcdc>,
    /// Default voltage limits (v_min_pu, v_max_pu) of every bus that gives none.
    v_limits: (f64, f64),
    /// Bus id → index, so that id look-ups stay O(1) on large grids.
    bus_lookup: HashMap<String, usize>,
    /// Line id → index.
    line_lookup: HashMap<String, usize>,
}

fn bad(
    kind: ElementKind,
    id: &str,
    field: &'static str,
    value: f64,
    requirement: &'static str,
) -> ValidationError {
    ValidationError::BadValue {
        kind,
        id: id.to_string(),
        field,
        value,
        requirement,
    }
}

fn check_positive(
    kind: ElementKind,
    id: &str,
    field: &'static str,
    value: f64,
) -> Result<(), ValidationError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(bad(kind, id, field, value, "must be a positive finite number"))
    }
}

fn check_finite(kind: ElementKind, id: &str, field: &'static str, value: f64) -> Result<(), ValidationError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(bad(kind, id, field, value, "must be a finite number"))
    }
}

/// A voltage set-point: finite and within `MIN_V_PU..=MAX_V_PU`.
fn check_voltage(
    kind: ElementKind,
    id: &str,
    field: &'static str,
    value: f64,
) -> Result<(), ValidationError> {
    check_positive(kind, id, field, value)?;
    if (MIN_V_PU..=MAX_V_PU).contains(&value) {
        Ok(())
    } else {
        Err(bad(kind, id, field, value, "must lie within 0.01..=10 pu"))
    }
}

/// A power set-point in MW, `field` naming it: finite, and its per-unit form `value / S_base`
/// finite and at most `MAX_P_PU` in magnitude.
fn check_power(
    kind: ElementKind,
    id: &str,
    field: &'static str,
    value: f64,
    bases: &Bases,
) -> Result<(), ValidationError> {
    check_finite(kind, id, field, value)?;
    let pu = bases.p_to_pu(value);
    if !pu.is_finite() {
        Err(bad(
            kind,
            id,
            field,
            value,
            "overflows in per unit (divided by base_power_mw it is not a finite number)",
        ))
    } else if pu.abs() > MAX_P_PU {
        Err(bad(
            kind,
            id,
            field,
            value,
            "is more than 1e6 pu in magnitude (divided by base_power_mw)",
        ))
    } else {
        Ok(())
    }
}

/// The bases: finite and within `MIN_BASE..=MAX_BASE` (1e-6 to 1e9 MW and kV), so that the base
/// current and impedance and every conversion of a result to MW, kV or kA are finite.
pub(crate) fn check_bases(bases: &Bases) -> Result<(), ValidationError> {
    for (field, value) in [
        ("base_power_mw", bases.power_mw),
        ("base_voltage_kv", bases.voltage_kv),
    ] {
        check_positive(ElementKind::Grid, "grid", field, value)?;
        if !(MIN_BASE..=MAX_BASE).contains(&value) {
            return Err(bad(
                ElementKind::Grid,
                "grid",
                field,
                value,
                "must lie within 1e-6..=1e9 (the accepted range of bases)",
            ));
        }
    }
    Ok(())
}

/// An empty or blank id, or one with a control character (or a line or paragraph separator).
fn check_id(kind: ElementKind, position: usize, id: &str) -> Result<(), ValidationError> {
    if id.trim().is_empty() {
        Err(ValidationError::EmptyId {
            kind,
            position: position + 1,
            id: id.to_string(),
        })
    } else if id
        .chars()
        .any(|c| c.is_control() || c == '\u{2028}' || c == '\u{2029}')
    {
        Err(ValidationError::ControlCharacterInId {
            kind,
            id: id.to_string(),
        })
    } else {
        Ok(())
    }
}

/// An empty or blank reference to a `target` (`bus` or `line`).
fn check_ref(
    kind: ElementKind,
    id: &str,
    field: &'static str,
    value: &str,
    target: &'static str,
) -> Result<(), ValidationError> {
    if value.trim().is_empty() {
        Err(ValidationError::EmptyReference {
            kind,
            id: id.to_string(),
            field,
            value: value.to_string(),
            target,
        })
    } else {
        Ok(())
    }
}

/// A small union-find over bus indices, for islands and PFC groups.
struct Dsu(Vec<usize>);

impl Dsu {
    fn new(n: usize) -> Self {
        Dsu((0..n).collect())
    }
    fn find(&mut self, mut a: usize) -> usize {
        while self.0[a] != a {
            self.0[a] = self.0[self.0[a]];
            a = self.0[a];
        }
        a
    }
    /// Joins the sets of `a` and `b`; false if they were already one.
    fn union(&mut self, a: usize, b: usize) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        self.0[ra] = rb;
        ra != rb
    }
}

/// The bridges among the lines (edges whose removal splits an island), found by one iterative
/// depth-first search over lines and PFCs (Tarjan's low-link), with per-subtree counts of buses
/// that set a voltage (slack or droop). O(buses + lines + PFCs).
struct Bridges {
    /// Discovery time of each bus.
    disc: Vec<usize>,
    /// Buses in each bus's DFS subtree.
    nodes: Vec<usize>,
    /// Voltage-setting buses in each bus's DFS subtree.
    refs: Vec<usize>,
    /// DFS root (island) of each bus.
    root: Vec<usize>,
    /// For a bridge line: the child end (the side below it in the DFS tree).
    bridge_child: Vec<Option<usize>>,
}

impl Bridges {
    fn new(grid: &Grid, ix: &dyn Fn(&str) -> usize) -> Bridges {
        let n = grid.buses.len();
        let n_lines = grid.lines.len();
        // Edges: lines 0..L, then PFCs and DC/DCs (never bridges to report, but they connect).
        // Elements out of the solve are kept as edges that join nothing.
        let ends: Vec<Option<(usize, usize)>> = grid
            .lines
            .iter()
            .map(|l| grid.line_active(l).then(|| (ix(&l.from), ix(&l.to))))
            .chain(grid.ties().map(|(_, _, i, o, _)| Some((ix(i), ix(o)))))
            .collect();
        let mut ptr = vec![0usize; n + 1];
        for &(a, b) in ends.iter().flatten() {
            ptr[a + 1] += 1;
            ptr[b + 1] += 1;
        }
        for k in 0..n {
            ptr[k + 1] += ptr[k];
        }
        let mut fill = ptr.clone();
        let mut adj = vec![(0usize, 0usize); ptr[n]];
        for (e, &(a, b)) in ends
            .iter()
            .enumerate()
            .filter_map(|(e, x)| x.as_ref().map(|x| (e, x)))
        {
            adj[fill[a]] = (b, e);
            fill[a] += 1;
            adj[fill[b]] = (a, e);
            fill[b] += 1;
        }
        let sets = |b: usize| usize::from(!matches!(grid.buses[b].kind, BusKind::P { .. }));
        let mut disc = vec![usize::MAX; n];
        let mut low = vec![0usize; n];
        let mut nodes = vec![1usize; n];
        let mut refs: Vec<usize> = (0..n).map(sets).collect();
        let mut root = vec![0usize; n];
        let mut bridge_child = vec![None; n_lines];
        let mut time = 0;
        // Stack frames: (bus, edge it was entered by, next adjacency position).
        let mut stack: Vec<(usize, usize, usize)> = Vec::new();
        for s in 0..n {
            if disc[s] != usize::MAX {
                continue;
            }
            disc[s] = time;
            low[s] = time;
            time += 1;
            root[s] = s;
            stack.push((s, usize::MAX, ptr[s]));
            while let Some(&mut (u, via, ref mut next)) = stack.last_mut() {
                if *next < ptr[u + 1] {
                    let (w, e) = adj[*next];
                    *next += 1;
                    if e == via {
                        continue;
                    }
                    if disc[w] == usize::MAX {
                        disc[w] = time;
                        low[w] = time;
                        time += 1;
                        root[w] = root[u];
                        stack.push((w, e, ptr[w]));
                    } else {
                        low[u] = low[u].min(disc[w]);
                    }
                } else {
                    stack.pop();
                    if let Some(&(p, _, _)) = stack.last() {
                        low[p] = low[p].min(low[u]);
                        nodes[p] += nodes[u];
                        refs[p] += refs[u];
                        if low[u] > disc[p] && via < n_lines {
                            bridge_child[via] = Some(u);
                        }
                    }
                }
            }
        }
        Bridges {
            disc,
            nodes,
            refs,
            root,
            bridge_child,
        }
    }

    /// For a bridge line: its child end and the voltage-setting buses below it.
    fn split(&self, line: usize) -> Option<(usize, usize)> {
        self.bridge_child[line].map(|c| (c, self.refs[c]))
    }

    /// Voltage-setting buses in `b`'s island.
    fn refs_in_island(&self, b: usize) -> usize {
        self.refs[self.root[b]]
    }

    /// The buses below `child` (`inside`) or the rest of its island, in bus order.
    fn side(&self, child: usize, inside: bool) -> Vec<usize> {
        let (lo, hi) = (self.disc[child], self.disc[child] + self.nodes[child]);
        (0..self.disc.len())
            .filter(|&b| self.root[b] == self.root[child])
            .filter(|&b| (lo..hi).contains(&self.disc[b]) == inside)
            .collect()
    }
}

impl Grid {
    /// Validates the elements and returns the grid.
    ///
    /// Checks, in order: bases within 1e-6..=1e9 ([`crate::units::MIN_BASE`]..=[`crate::units::MAX_BASE`]);
    /// bus ids non-blank and unique, voltage set-points within 0.01..=10 pu, powers at most 1e6 pu
    /// in magnitude, `droop_pu` ≥ 1e-9; line ids non-blank and unique,
    /// ends known and distinct, resistance positive, circuits ≥ 1, ratings ≥ 1e-9 kA, per-unit
    /// conductances at most 1e12 pu; PFC ids non-blank and unique,
    /// terminals known and distinct, controlled line known and `at` one of its ends, `1 + n_H > 0`;
    /// PFCs free of loops and of two slacks tied together; every island has a slack or droop bus.
    pub fn new(
        name: impl Into<String>,
        bases: Bases,
        buses: Vec<Bus>,
        lines: Vec<Line>,
        pfcs: Vec<Pfc>,
    ) -> Result<Grid, ValidationError> {
        Grid::with_dcdcs(name, bases, buses, lines, pfcs, Vec::new())
    }

    /// As [`Grid::new`], with DC/DC converters.
    pub fn with_dcdcs(
        name: impl Into<String>,
        bases: Bases,
        buses: Vec<Bus>,
        lines: Vec<Line>,
        pfcs: Vec<Pfc>,
        dcdcs: Vec<Dcdc>,
    ) -> Result<Grid, ValidationError> {
        let bus_lookup = buses.iter().enumerate().map(|(k, b)| (b.id.clone(), k)).collect();
        let line_lookup = lines.iter().enumerate().map(|(k, l)| (l.id.clone(), k)).collect();
        let grid = Grid {
            name: name.into(),
            bases,
            buses,
            lines,
            pfcs,
            dcdcs,
            v_limits: DEFAULT_V_LIMITS_PU,
            bus_lookup,
            line_lookup,
        };
        grid.validate()?;
        Ok(grid)
    }

    /// This grid with other default voltage limits for the buses that give none (`[grid]`'s
    /// `v_min_pu`, `v_max_pu`; default 0.9 and 1.1 pu).
    pub fn with_voltage_limits(mut self, v_min_pu: f64, v_max_pu: f64) -> Result<Grid, ValidationError> {
        self.v_limits = (v_min_pu, v_max_pu);
        self.validate()?;
        Ok(self)
    }

    /// The default voltage limits of the buses that give none, pu.
    pub fn voltage_limits(&self) -> (f64, f64) {
        self.v_limits
    }

    /// The voltage limits of bus `k`, pu: its own, or the grid's defaults.
    pub fn bus_voltage_limits(&self, k: usize) -> (f64, f64) {
        let b = &self.buses[k];
        (
            b.v_min_pu.unwrap_or(self.v_limits.0),
            b.v_max_pu.unwrap_or(self.v_limits.1),
        )
    }

    /// DC/DC converters in case order.
    pub fn dcdcs(&self) -> &[Dcdc] {
        &self.dcdcs
    }

    /// Index of a DC/DC converter by id.
    pub fn dcdc_index(&self, id: &str) -> Option<usize> {
        self.dcdcs.iter().position(|d| d.id == id)
    }

    /// Takes the grid apart with its DC/DC converters: name, bases, buses, lines, PFCs, DC/DCs
    /// (the arguments of [`Grid::with_dcdcs`]).
    pub fn into_all_parts(self) -> (String, Bases, Vec<Bus>, Vec<Line>, Vec<Pfc>, Vec<Dcdc>) {
        (
            self.name, self.bases, self.buses, self.lines, self.pfcs, self.dcdcs,
        )
    }

    /// The voltage base of bus `k`, kV: its own, or the grid's.
    pub fn bus_base_kv(&self, k: usize) -> f64 {
        self.buses[k].base_voltage_kv.unwrap_or(self.bases.voltage_kv)
    }

    /// The per-unit bases of bus `k` (the grid's power base and configuration, its voltage base).
    pub fn bus_bases(&self, k: usize) -> Bases {
        Bases {
            voltage_kv: self.bus_base_kv(k),
            ..self.bases
        }
    }

    /// True when bus `k` and both ends of a two-terminal element are in service.
    fn alive(&self, a: &str, b: &str) -> bool {
        let up = |id: &str| self.bus_index(id).is_some_and(|k| self.buses[k].in_service);
        up(a) && up(b)
    }

    /// True when line `l` is in the solve: in service, both buses in service.
    pub fn line_active(&self, l: &Line) -> bool {
        l.in_service && self.alive(&l.from, &l.to)
    }

    /// True when PFC `p` is in the solve: in service, both buses in service.
    pub fn pfc_active(&self, p: &Pfc) -> bool {
        p.in_service && self.alive(&p.input, &p.output)
    }

    /// True when DC/DC converter `d` is in the solve: in service, both buses in service.
    pub fn dcdc_active(&self, d: &Dcdc) -> bool {
        d.in_service && self.alive(&d.input, &d.output)
    }

    /// The converters in the solve, PFCs then DC/DCs, as ties between two buses: (kind, id,
    /// input, output, ratio known).
    fn ties(&self) -> impl Iterator<Item = (ElementKind, &str, &str, &str, bool)> + '_ {
        self.pfcs
            .iter()
            .filter(|p| self.pfc_active(p))
            .map(|p| {
                (
                    ElementKind::Pfc,
                    p.id.as_str(),
                    p.input.as_str(),
                    p.output.as_str(),
                    !p.mode.is_controlling(),
                )
            })
            .chain(self.dcdcs.iter().filter(|d| self.dcdc_active(d)).map(|d| {
                (
                    ElementKind::Dcdc,
                    d.id.as_str(),
                    d.input.as_str(),
                    d.output.as_str(),
                    d.mode == DcdcMode::Fixed,
                )
            }))
    }

    /// Case name (may be empty).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Per-unit bases and configuration.
    pub fn bases(&self) -> Bases {
        self.bases
    }

    /// Buses in case order.
    pub fn buses(&self) -> &[Bus] {
        &self.buses
    }

    /// Lines in case order.
    pub fn lines(&self) -> &[Line] {
        &self.lines
    }

    /// PFCs in case order.
    pub fn pfcs(&self) -> &[Pfc] {
        &self.pfcs
    }

    /// Takes the grid apart: name, bases, buses, lines, PFCs (the arguments of [`Grid::new`]).
    pub fn into_parts(self) -> (String, Bases, Vec<Bus>, Vec<Line>, Vec<Pfc>) {
        (self.name, self.bases, self.buses, self.lines, self.pfcs)
    }

    /// Index of a bus by id.
    pub fn bus_index(&self, id: &str) -> Option<usize> {
        self.bus_lookup.get(id).copied()
    }

    /// Index of a line by id.
    pub fn line_index(&self, id: &str) -> Option<usize> {
        self.line_lookup.get(id).copied()
    }

    /// Index of a PFC by id.
    pub fn pfc_index(&self, id: &str) -> Option<usize> {
        self.pfcs.iter().position(|p| p.id == id)
    }

    fn validate<'a>(&'a self) -> Result<(), ValidationError> {
        let g = "grid";
        check_bases(&self.bases)?;
        let z = self.bases.impedance_ohm();
        if !(z.is_finite() && z > 0.0 && self.bases.current_ka().is_finite() && self.bases.current_ka() > 0.0)
        {
            return Err(bad(
                ElementKind::Grid,
                g,
                "base_voltage_kv",
                self.bases.voltage_kv,
                "with base_power_mw gives a base impedance or current that is not representable",
            ));
        }
        if self.buses.is_empty() {
            return Err(ValidationError::EmptyGrid);
        }
        let mut bus_ix: HashMap<&str, usize> = HashMap::new();
        for (k, b) in self.buses.iter().enumerate() {
            check_id(ElementKind::Bus, k, &b.id)?;
            if bus_ix.insert(b.id.as_str(), k).is_some() {
                return Err(ValidationError::DuplicateId {
                    kind: ElementKind::Bus,
                    id: b.id.clone(),
                });
            }
            let kind = ElementKind::Bus;
            if let Some(kv) = b.base_voltage_kv {
                check_bases(&Bases {
                    voltage_kv: kv,
                    ..self.bases
                })
                .map_err(|_| {
                    bad(
                        kind,
                        &b.id,
                        "base_voltage_kv",
                        kv,
                        "must lie within 1e-6..=1e9 kV",
                    )
                })?;
            }
            let (lo, hi) = self.bus_voltage_limits(k);
            for (field, v) in [("v_min_pu", lo), ("v_max_pu", hi)] {
                check_voltage(kind, &b.id, field, v)?;
            }
            if lo >= hi {
                return Err(bad(kind, &b.id, "v_min_pu", lo, "must be below v_max_pu"));
            }
            match b.kind {
                BusKind::Slack { v_pu } => check_voltage(kind, &b.id, "v_pu", v_pu)?,
                BusKind::P { p_mw } => check_power(kind, &b.id, "p_mw", p_mw, &self.bases)?,
                BusKind::Droop {
                    v_set_pu,
                    p_set_mw,
                    droop_pu,
                    deadband_pu,
                } => {
                    if !(deadband_pu.is_finite() && (0.0..=1.0).contains(&deadband_pu)) {
                        return Err(bad(
                            kind,
                            &b.id,
                            "deadband_pu",
                            deadband_pu,
                            "must lie within 0..=1 pu",
                        ));
                    }
                    check_voltage(kind, &b.id, "v_set_pu", v_set_pu)?;
                    check_power(kind, &b.id, "p_set_mw", p_set_mw, &self.bases)?;
                    check_positive(kind, &b.id, "droop_pu", droop_pu)?;
                    if droop_pu < MIN_DROOP_PU {
                        return Err(bad(
                            kind,
                            &b.id,
                            "droop_pu",
                            droop_pu,
                            "is too small: must be at least 1e-9 so that (V - V_set) / k stays finite",
                        ));
                    }
                }
            }
        }
        let find_bus = |kind, id: &str, field, bus: &str| {
            check_ref(kind, id, field, bus, "bus")?;
            bus_ix
                .get(bus)
                .copied()
                .ok_or_else(|| ValidationError::UnknownBus {
                    kind,
                    id: id.to_string(),
                    field,
                    bus: bus.to_string(),
                })
        };
        // A line or PFC: its id unique among its kind, both terminals known and distinct.
        let two_terminals = |kind,
                             id: &'a str,
                             ids: &mut HashSet<&'a str>,
                             (field_a, a): (&'static str, &str),
                             (field_b, b): (&'static str, &str)| {
            if !ids.insert(id) {
                return Err(ValidationError::DuplicateId {
                    kind,
                    id: id.to_string(),
                });
            }
            let (ia, ib) = (find_bus(kind, id, field_a, a)?, find_bus(kind, id, field_b, b)?);
            if ia == ib {
                return Err(ValidationError::SelfLoop {
                    kind,
                    id: id.to_string(),
                    bus: a.to_string(),
                });
            }
            Ok((ia, ib))
        };
        let mut islands = Dsu::new(self.buses.len());
        let mut line_ids = HashSet::new();
        for (k, l) in self.lines.iter().enumerate() {
            let kind = ElementKind::Line;
            check_id(kind, k, &l.id)?;
            let (f, t) = two_terminals(kind, &l.id, &mut line_ids, ("from", &l.from), ("to", &l.to))?;
            match l.resistance {
                Resistance::PerUnit { r_pu } => check_positive(kind, &l.id, "r_pu", r_pu)?,
                Resistance::Ohm { r_ohm } => check_positive(kind, &l.id, "r_ohm", r_ohm)?,
                Resistance::PerKm { r_ohm_per_km } => {
                    check_positive(kind, &l.id, "r_ohm_per_km", r_ohm_per_km)?;
                    if l.length_km.is_none() {
                        return Err(ValidationError::MissingField {
                            kind,
                            id: l.id.clone(),
                            field: "length_km",
                            hint: "r_ohm_per_km needs length_km",
                        });
                    }
                }
            }
            if let Some(len) = l.length_km {
                check_positive(kind, &l.id, "length_km", len)?;
            }
            if l.circuits == 0 {
                return Err(bad(kind, &l.id, "circuits", 0.0, "must be at least 1"));
            }
            if let Some(r) = l.rating_mw {
                check_positive(kind, &l.id, "rating_mw", r)?;
            }
            if let Some(r) = l.rated_current_ka {
                check_positive(kind, &l.id, "rated_current_ka", r)?;
                if r < MIN_RATED_CURRENT_KA {
                    return Err(bad(
                        kind,
                        &l.id,
                        "rated_current_ka",
                        r,
                        "is too small: must be at least 1e-9 kA so that the loading stays finite",
                    ));
                }
            }
            if matches!(l.resistance, Resistance::PerUnit { .. }) && l.circuits != 1 {
                return Err(ValidationError::Conflict {
                    kind,
                    id: l.id.clone(),
                    field: "circuits",
                    reason: "r_pu is the loop resistance of the whole line; with several circuits give r_ohm or r_ohm_per_km per circuit instead",
                });
            }
            if !(l.g_us_per_km.is_finite() && l.g_us_per_km >= 0.0) {
                return Err(bad(
                    kind,
                    &l.id,
                    "g_us_per_km",
                    l.g_us_per_km,
                    "must be zero or positive",
                ));
            }
            if l.g_us_per_km > 0.0 && l.length_km.is_none() {
                return Err(ValidationError::MissingField {
                    kind,
                    id: l.id.clone(),
                    field: "length_km",
                    hint: "g_us_per_km needs length_km",
                });
            }
            let (kf, kt) = (self.bus_base_kv(f), self.bus_base_kv(t));
            if kf != kt {
                return Err(ValidationError::VoltageLevels {
                    kind,
                    id: l.id.clone(),
                    a: l.from.clone(),
                    a_kv: kf,
                    b: l.to.clone(),
                    b_kv: kt,
                });
            }
            let (g_series, g_shunt) = crate::network::line_conductances_pu(l, &self.bus_bases(f));
            if !(g_series.is_finite() && g_series > 0.0 && g_series <= MAX_G_PU) {
                let (field, value) = match l.resistance {
                    Resistance::PerUnit { r_pu } => ("r_pu", r_pu),
                    Resistance::Ohm { r_ohm } => ("r_ohm", r_ohm),
                    Resistance::PerKm { r_ohm_per_km } => ("r_ohm_per_km", r_ohm_per_km),
                };
                return Err(bad(
                    kind,
                    &l.id,
                    field,
                    value,
                    "gives a per-unit series conductance 1/r that is not representable or above 1e12 pu (too small or too large)",
                ));
            }
            if !(g_shunt.is_finite() && g_shunt <= MAX_G_PU) {
                return Err(bad(
                    kind,
                    &l.id,
                    "g_us_per_km",
                    l.g_us_per_km,
                    "gives a per-unit shunt conductance that is not representable or above 1e12 pu",
                ));
            }
            if self.line_active(l) {
                islands.union(f, t);
            }
        }
        let mut pfc_ids = HashSet::new();
        let mut groups = Dsu::new(self.buses.len());
        // The slack bus of each PFC group (by its root), to find two tied together in one pass.
        let mut group_slack: Vec<Option<usize>> = self
            .buses
            .iter()
            .enumerate()
            .map(|(k, b)| matches!(b.kind, BusKind::Slack { .. }).then_some(k))
            .collect();
        for (k, p) in self.pfcs.iter().enumerate() {
            let kind = ElementKind::Pfc;
            check_id(kind, k, &p.id)?;
            let (i, o) = two_terminals(
                kind,
                &p.id,
                &mut pfc_ids,
                ("input", &p.input),
                ("output", &p.output),
            )?;
            check_positive(kind, &p.id, "n_h_max", p.n_h_max)?;
            check_finite(kind, &p.id, "n_h", p.n_h)?;
            if p.n_h <= -1.0 {
                return Err(bad(
                    kind,
                    &p.id,
                    "n_h",
                    p.n_h,
                    "must be greater than -1 (1 + n_h > 0)",
                ));
            }
            if p.mode == PfcMode::Fixed && p.n_h.abs() > p.n_h_max {
                return Err(bad(
                    kind,
                    &p.id,
                    "n_h",
                    p.n_h,
                    "must not exceed n_h_max in magnitude",
                ));
            }
            if let PfcMode::Power { p_target_mw } = p.mode {
                check_power(kind, &p.id, "p_target_mw", p_target_mw, &self.bases)?;
            }
            if let PfcMode::Current { i_target_ka } = p.mode {
                check_finite(kind, &p.id, "i_target_ka", i_target_ka)?;
                if i_target_ka.abs() > 1e6 {
                    return Err(bad(
                        kind,
                        &p.id,
                        "i_target_ka",
                        i_target_ka,
                        "must lie within ±1e6 kA",
                    ));
                }
            }
            if let Some(lo) = p.n_h_min {
                check_finite(kind, &p.id, "n_h_min", lo)?;
                if !(lo > -1.0 && lo < p.n_h_max) {
                    return Err(bad(
                        kind,
                        &p.id,
                        "n_h_min",
                        lo,
                        "must be greater than -1 and below n_h_max",
                    ));
                }
            }
            if let Some(r) = p.rating_mw {
                check_positive(kind, &p.id, "rating_mw", r)?;
            }
            match (&p.control, p.mode) {
                (None, mode) if mode.is_controlling() => {
                    return Err(ValidationError::MissingField {
                        kind,
                        id: p.id.clone(),
                        field: "line",
                        hint: "modes \"power\" and \"current\" need the controlled line",
                    })
                }
                (Some(c), _) => {
                    check_ref(kind, &p.id, "line", &c.line, "line")?;
                    check_ref(kind, &p.id, "at", &c.at, "bus")?;
                    let li = self
                        .line_index(&c.line)
                        .ok_or_else(|| ValidationError::UnknownLine {
                            pfc: p.id.clone(),
                            line: c.line.clone(),
                        })?;
                    let line = &self.lines[li];
                    if c.at != line.from && c.at != line.to {
                        return Err(ValidationError::ControlEndNotOnLine {
                            pfc: p.id.clone(),
                            line: c.line.clone(),
                            at: c.at.clone(),
                        });
                    }
                }
                (None, _) => {}
            }
            let (ki, ko) = (self.bus_base_kv(i), self.bus_base_kv(o));
            if ki != ko {
                return Err(ValidationError::VoltageLevels {
                    kind,
                    id: p.id.clone(),
                    a: p.input.clone(),
                    a_kv: ki,
                    b: p.output.clone(),
                    b_kv: ko,
                });
            }
        }
        let mut dcdc_ids = HashSet::new();
        for (k, d) in self.dcdcs.iter().enumerate() {
            let kind = ElementKind::Dcdc;
            check_id(kind, k, &d.id)?;
            two_terminals(
                kind,
                &d.id,
                &mut dcdc_ids,
                ("input", &d.input),
                ("output", &d.output),
            )?;
            check_positive(kind, &d.id, "ratio", d.ratio)?;
            for (field, v) in [("ratio_min", d.ratio_min), ("ratio_max", d.ratio_max)] {
                if let Some(v) = v {
                    check_positive(kind, &d.id, field, v)?;
                }
            }
            if let (Some(lo), Some(hi)) = (d.ratio_min, d.ratio_max) {
                if lo > hi {
                    return Err(bad(kind, &d.id, "ratio_min", lo, "must not exceed ratio_max"));
                }
            }
            if let Some(r) = d.rating_mw {
                check_positive(kind, &d.id, "rating_mw", r)?;
            }
            if let DcdcMode::Power { p_mw } = d.mode {
                check_power(kind, &d.id, "p_mw", p_mw, &self.bases)?;
            } else if d.ratio_min.is_some_and(|lo| d.ratio < lo) || d.ratio_max.is_some_and(|hi| d.ratio > hi)
            {
                return Err(bad(
                    kind,
                    &d.id,
                    "ratio",
                    d.ratio,
                    "must lie within ratio_min..=ratio_max",
                ));
            }
        }
        // The converters in the solve tie their buses into groups (trees) and islands.
        for (kind, id, input, output, _) in self.ties() {
            let (i, o) = (bus_ix[input], bus_ix[output]);
            let (ri, ro) = (groups.find(i), groups.find(o));
            if !groups.union(i, o) {
                return Err(ValidationError::PfcLoop {
                    kind,
                    pfc: id.to_string(),
                });
            }
            islands.union(i, o);
            // At most one slack per group: two fixed voltages tied by ratios over-determine them.
            let merged = groups.find(i);
            match (group_slack[ri], group_slack[ro]) {
                (Some(a), Some(b)) => {
                    let (a, b) = (a.min(b), a.max(b));
                    return Err(ValidationError::SlacksTiedByPfc {
                        kind,
                        pfc: id.to_string(),
                        a: self.buses[a].id.clone(),
                        b: self.buses[b].id.clone(),
                    });
                }
                (a, b) => group_slack[merged] = a.or(b),
            }
        }
        // Every island needs a bus that sets its voltage level.
        let mut has_ref: HashMap<usize, bool> = HashMap::new();
        for (k, b) in self.buses.iter().enumerate() {
            if !b.in_service {
                continue;
            }
            let r = islands.find(k);
            let sets_voltage = !matches!(b.kind, BusKind::P { .. });
            *has_ref.entry(r).or_insert(false) |= sets_voltage;
        }
        let mut orphan_roots: Vec<usize> = has_ref.iter().filter(|(_, &ok)| !ok).map(|(&r, _)| r).collect();
        orphan_roots.sort_unstable();
        if let Some(&root) = orphan_roots.first() {
            let buses = (0..self.buses.len())
                .filter(|&k| self.buses[k].in_service && islands.find(k) == root)
                .map(|k| self.buses[k].id.clone())
                .collect();
            return Err(ValidationError::IslandWithoutSlack { buses });
        }
        // A power-mode PFC whose controlled line is out of the solve cannot control it (checked
        // first: the section it leaves behind would otherwise be reported as floating).
        for p in self.pfcs.iter().filter(|p| self.pfc_active(p)) {
            if let (true, Some(c)) = (p.mode.is_controlling(), &p.control) {
                if let Some(li) = self.line_index(&c.line) {
                    if !self.line_active(&self.lines[li]) {
                        return Err(ValidationError::UncontrollableLine {
                            pfc: p.id.clone(),
                            line: c.line.clone(),
                            reason: "the line is out of service (give the PFC mode \"blocked\" or \"fixed\")"
                                .into(),
                        });
                    }
                }
            }
        }
        self.check_floating_sections()?;
        self.check_controllable(&mut islands)
    }

    /// Buses whose voltage level is tied together: by lines, and by blocked or fixed PFCs (whose
    /// ratio is known). Returns the set of each bus.
    fn level_sets(&self, ix: &dyn Fn(&str) -> usize) -> Vec<usize> {
        let mut sets = Dsu::new(self.buses.len());
        for l in self.lines.iter().filter(|l| self.line_active(l)) {
            sets.union(ix(&l.from), ix(&l.to));
        }
        for (_, _, input, output, known) in self.ties() {
            if known {
                sets.union(ix(input), ix(output));
            }
        }
        (0..self.buses.len()).map(|b| sets.find(b)).collect()
    }

    /// A set of buses tied by lines and blocked/fixed PFCs, joined to the rest of its island only
    /// through PFCs in power mode and without a slack or droop bus of its own, has no defined
    /// voltage level: every power into it is fixed, so only its losses (∝ 1/V²) could set its
    /// level. Newton's Jacobian is singular at the flat start and nearly so at any solution.
    /// Reject it, naming the buses and the PFCs around them.
    fn check_floating_sections(&self) -> Result<(), ValidationError> {
        if self.pfcs.is_empty() && self.dcdcs.is_empty() {
            return Ok(());
        }
        let ix = |id: &str| self.bus_index(id).unwrap_or(0);
        let set = self.level_sets(&ix);
        let n = self.buses.len();
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (b, &r) in set.iter().enumerate() {
            members[r].push(b);
        }
        // Power-mode PFCs with exactly one terminal in a set are its only ties to the rest.
        let mut around: Vec<Vec<&str>> = vec![Vec::new(); n];
        for (_, id, input, output, _) in self.ties() {
            let (si, so) = (set[ix(input)], set[ix(output)]);
            if si != so {
                around[si].push(id);
                around[so].push(id);
            }
        }
        for root in 0..n {
            let m = &members[root];
            if m.is_empty()
                || !self.buses[m[0]].in_service
                || around[root].is_empty()
                || m.iter()
                    .any(|&b| !matches!(self.buses[b].kind, BusKind::P { .. }))
            {
                continue;
            }
            return Err(ValidationError::FloatingSection {
                buses: m.iter().map(|&b| self.buses[b].id.clone()).collect(),
                pfcs: around[root].iter().map(|id| id.to_string()).collect(),
            });
        }
        Ok(())
    }

    /// A power-mode PFC can only control a line whose flow it can change: the line must be in the
    /// PFC's island, no other power-mode PFC may control it, and it must not be the only tie of a
    /// part of the grid whose powers are all fixed (its flow is then fixed by those powers).
    fn check_controllable(&self, islands: &mut Dsu) -> Result<(), ValidationError> {
        let ix = |id: &str| self.bus_index(id).unwrap_or(0);
        let mut controlled: HashMap<&str, &str> = HashMap::new();
        let mut bridges: Option<Bridges> = None;
        for (e, p) in self.pfcs.iter().enumerate() {
            let (true, Some(c), true) = (p.mode.is_controlling(), &p.control, self.pfc_active(p)) else {
                continue;
            };
            if let Some(other) = controlled.insert(c.line.as_str(), p.id.as_str()) {
                return Err(ValidationError::LineControlledTwice {
                    line: c.line.clone(),
                    a: other.to_string(),
                    b: p.id.clone(),
                });
            }
            let li = self.line_index(&c.line).unwrap_or(0);
            let line = &self.lines[li];
            if !self.line_active(line) {
                return Err(ValidationError::UncontrollableLine {
                    pfc: p.id.clone(),
                    line: c.line.clone(),
                    reason: "the line is out of service (give the PFC mode \"blocked\" or \"fixed\")".into(),
                });
            }
            if islands.find(ix(&line.from)) != islands.find(ix(&p.input)) {
                return Err(ValidationError::UncontrollableLine {
                    pfc: p.id.clone(),
                    line: c.line.clone(),
                    reason: "the line is in another DC island".into(),
                });
            }
            // If the line is a bridge, is one side without a voltage-setting bus?
            let bridges = bridges.get_or_insert_with(|| Bridges::new(self, &ix));
            let Some((child, below)) = bridges.split(li) else {
                continue;
            };
            let from_is_child = ix(&line.from) == child;
            let island_refs = bridges.refs_in_island(child);
            for from_side in [true, false] {
                let inside = from_side == from_is_child;
                let refs = if inside { below } else { island_refs - below };
                if refs == 0 {
                    let names: Vec<&str> = bridges
                        .side(child, inside)
                        .into_iter()
                        .map(|b| self.buses[b].id.as_str())
                        .collect();
                    return Err(ValidationError::UncontrollableLine {
                        pfc: self.pfcs[e].id.clone(),
                        line: c.line.clone(),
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

    /// Returns a copy of the grid with one PFC's mode replaced (the CLI's `--pfc`), validated again.
    pub fn with_override(&self, ov: &PfcOverride) -> Result<Grid, ValidationError> {
        let k = self
            .pfc_index(&ov.id)
            .ok_or_else(|| ValidationError::UnknownPfc { id: ov.id.clone() })?;
        let mut grid = self.clone();
        let pfc = &mut grid.pfcs[k];
        match ov.setting {
            PfcSetting::Blocked => pfc.mode = PfcMode::Blocked,
            PfcSetting::FixedNh(n) => {
                pfc.mode = PfcMode::Fixed;
                pfc.n_h = n;
            }
            PfcSetting::TargetPu(p) => {
                pfc.mode = PfcMode::Power {
                    p_target_mw: self.bases.p_to_mw(p),
                }
            }
            PfcSetting::TargetMw(p) => pfc.mode = PfcMode::Power { p_target_mw: p },
        }
        grid.validate()?;
        Ok(grid)
    }
}

/// A new setting for one PFC, as given by `--pfc ID=...`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PfcSetting {
    /// `ID=blocked`.
    Blocked,
    /// `ID=n_h:VALUE`.
    FixedNh(f64),
    /// `ID=p_pu:VALUE`.
    TargetPu(f64),
    /// `ID=p_mw:VALUE`.
    TargetMw(f64),
}

/// An override of one PFC's mode: `ID=blocked`, `ID=n_h:VALUE`, `ID=p_pu:VALUE` or `ID=p_mw:VALUE`.
///
/// ```
/// use hvdcflow::{PfcOverride, PfcSetting};
/// let ov: PfcOverride = "SPDC-1=p_pu:0.4".parse().unwrap();
/// assert_eq!(ov.id, "SPDC-1");
/// assert_eq!(ov.setting, PfcSetting::TargetPu(0.4));
/// assert!("SPDC-1=fast".parse::<PfcOverride>().is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PfcOverride {
    /// PFC id.
    pub id: String,
    /// The new setting.
    pub setting: PfcSetting,
}

impl FromStr for PfcOverride {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        const FORMS: &str = "expected ID=blocked, ID=n_h:VALUE, ID=p_pu:VALUE or ID=p_mw:VALUE";
        // The argument is echoed escaped, so that the message stays one line.
        let shown = crate::error::esc(s);
        let (id, rest) = s.rsplit_once('=').ok_or_else(|| format!("`{shown}`: {FORMS}"))?;
        if id.trim().is_empty() {
            return Err(format!("`{shown}`: empty PFC id; {FORMS}"));
        }
        let setting = if rest == "blocked" {
            PfcSetting::Blocked
        } else {
            let (key, val) = rest
                .split_once(':')
                .ok_or_else(|| format!("`{shown}`: {FORMS}"))?;
            let x: f64 =
                val.parse().ok().filter(|x: &f64| x.is_finite()).ok_or_else(|| {
                    format!("`{shown}`: `{}` is not a finite number", crate::error::esc(val))
                })?;
            match key {
                "n_h" => PfcSetting::FixedNh(x),
                "p_pu" => PfcSetting::TargetPu(x),
                "p_mw" => PfcSetting::TargetMw(x),
                _ => {
                    return Err(format!(
                        "`{shown}`: unknown setting `{}`; {FORMS}",
                        crate::error::esc(key)
                    ))
                }
            }
        };
        Ok(PfcOverride {
            id: id.to_string(),
            setting,
        })
    }
}

impl fmt::Display for PfcOverride {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.setting {
            PfcSetting::Blocked => write!(f, "{}=blocked", self.id),
            PfcSetting::FixedNh(x) => write!(f, "{}=n_h:{}", self.id, num(x)),
            PfcSetting::TargetPu(x) => write!(f, "{}=p_pu:{}", self.id, num(x)),
            PfcSetting::TargetMw(x) => write!(f, "{}=p_mw:{}", self.id, num(x)),
        }
    }
}

/// Builds a [`Grid`] in code, without a case file.
///
/// ```
/// use hvdcflow::{Configuration, GridBuilder};
/// let grid = GridBuilder::new("two buses", 500.0, 800.0, Configuration::Bipolar)
///     .slack("A", 1.0)
///     .p_bus("B", -250.0)
///     .line_per_km("A-B", "A", "B", 0.0114, 100.0, 1)
///     .build()
///     .unwrap();
/// assert_eq!(grid.buses().len(), 2);
/// ```
#[derive(Debug, Clone)]
pub struct GridBuilder {
    name: String,
    bases: Bases,
    buses: Vec<Bus>,
    lines: Vec<Line>,
    pfcs: Vec<Pfc>,
}

impl GridBuilder {
    /// Starts a grid with its bases: `S_base` in MW, `V_base` in kV, and the configuration.
    pub fn new(
        name: impl Into<String>,
        base_power_mw: f64,
        base_voltage_kv: f64,
        configuration: Configuration,
    ) -> Self {
        GridBuilder {
            name: name.into(),
            bases: Bases {
                power_mw: base_power_mw,
                voltage_kv: base_voltage_kv,
                configuration,
            },
            buses: Vec::new(),
            lines: Vec::new(),
            pfcs: Vec::new(),
        }
    }

    /// Adds a bus of any kind.
    pub fn bus(mut self, id: impl Into<String>, kind: BusKind) -> Self {
        self.buses.push(Bus {
            v_min_pu: None,
            v_max_pu: None,
            base_voltage_kv: None,
            in_service: true,
            id: id.into(),
            kind,
        });
        self
    }

    /// Adds a slack bus at `v_pu`.
    pub fn slack(self, id: impl Into<String>, v_pu: f64) -> Self {
        self.bus(id, BusKind::Slack { v_pu })
    }

    /// Adds a P bus injecting `p_mw` into the grid (negative for a load, 0 for a junction).
    pub fn p_bus(self, id: impl Into<String>, p_mw: f64) -> Self {
        self.bus(id, BusKind::P { p_mw })
    }

    /// Adds a droop bus: `P = P_set − (V − V_set) / k`.
    pub fn droop_bus(self, id: impl Into<String>, v_set_pu: f64, p_set_mw: f64, droop_pu: f64) -> Self {
        self.bus(
            id,
            BusKind::Droop {
                deadband_pu: 0.0,
                v_set_pu,
                p_set_mw,
                droop_pu,
            },
        )
    }

    /// Adds a fully specified line.
    pub fn line(mut self, line: Line) -> Self {
        self.lines.push(line);
        self
    }

    /// Adds a line from its per-conductor resistance per km, length and number of circuits.
    pub fn line_per_km(
        self,
        id: impl Into<String>,
        from: impl Into<String>,
        to: impl Into<String>,
        r_ohm_per_km: f64,
        length_km: f64,
        circuits: u32,
    ) -> Self {
        self.line(Line {
            rating_mw: None,
            in_service: true,
            id: id.into(),
            from: from.into(),
            to: to.into(),
            kind: None,
            resistance: Resistance::PerKm { r_ohm_per_km },
            length_km: Some(length_km),
            circuits,
            rated_current_ka: None,
            g_us_per_km: 0.0,
        })
    }

    /// Adds a line from its loop resistance in per unit.
    pub fn line_pu(
        self,
        id: impl Into<String>,
        from: impl Into<String>,
        to: impl Into<String>,
        r_pu: f64,
    ) -> Self {
        self.line(Line {
            rating_mw: None,
            in_service: true,
            id: id.into(),
            from: from.into(),
            to: to.into(),
            kind: None,
            resistance: Resistance::PerUnit { r_pu },
            length_km: None,
            circuits: 1,
            rated_current_ka: None,
            g_us_per_km: 0.0,
        })
    }

    /// Adds a fully specified PFC.
    pub fn pfc(mut self, pfc: Pfc) -> Self {
        self.pfcs.push(pfc);
        self
    }

    /// Adds a PFC in power mode holding `p_target_mw` flowing out of `line` into its end `at`.
    pub fn pfc_power(
        self,
        id: impl Into<String>,
        input: impl Into<String>,
        output: impl Into<String>,
        line: impl Into<String>,
        at: impl Into<String>,
        p_target_mw: f64,
    ) -> Self {
        self.pfc(Pfc {
            n_h_min: None,
            rating_mw: None,
            in_service: true,
            id: id.into(),
            input: input.into(),
            output: output.into(),
            mode: PfcMode::Power { p_target_mw },
            n_h: 0.0,
            control: Some(ControlledLine {
                line: line.into(),
                at: at.into(),
            }),
            n_h_max: DEFAULT_N_H_MAX,
        })
    }

    /// Validates and returns the grid.
    pub fn build(self) -> Result<Grid, ValidationError> {
        Grid::new(self.name, self.bases, self.buses, self.lines, self.pfcs)
    }
}
