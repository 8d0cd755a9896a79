//! The per-unit network: per-unit parameters and set-points of every element and the conductance
//! matrix (eqs. 5–6), stored sparse. [`Network::from_grid`] is the one place where a validated
//! grid's engineering units become per unit; [`Network`]'s conversions
//! ([`Network::line_current_base_ka`], [`Network::current_ka_to_pu`], …) are the only ones back.
//!
//! Element ids do not appear here; elements are addressed by the typed indices of
//! [`crate::model::ids`], which are the same positions as in the [`Grid`]. PFCs and DC/DC
//! converters are kept in their own lists ([`Network::pfcs`], [`Network::dcdcs`]); the equations
//! see both as two-port [`Converter`]s.

pub mod conductance;

pub use conductance::{conductance_matrix, Conductance};

use crate::model::ids::{BusIx, Converter, DcdcIx, LineIx, PfcIx};
use crate::model::{BusKind, DcdcMode, Grid, Limit, PfcMode};
use crate::units::Bases;

/// A bus's set-points in per unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PuBus {
    /// Fixed voltage.
    Slack {
        /// V, pu.
        v_pu: f64,
    },
    /// Fixed injection.
    P {
        /// P, pu, into the grid.
        p_pu: f64,
    },
    /// `P = P_set − (V − V_ref) / k`, `V_ref` = `V` within the deadband around `V_set`, else
    /// the nearer band edge (the law is [`PuBus::scheduled`], in [`crate::equations::laws`]).
    Droop {
        /// V_set, pu.
        v_set_pu: f64,
        /// P_set, pu.
        p_set_pu: f64,
        /// k, pu/pu.
        k_pu: f64,
        /// Deadband half-width, pu.
        deadband_pu: f64,
    },
}

impl PuBus {
    /// A bus type and its set-points in per unit (powers on `bases`).
    pub fn from_kind(kind: &BusKind, bases: &Bases) -> PuBus {
        match *kind {
            BusKind::Slack { v_pu } => PuBus::Slack { v_pu },
            BusKind::P { p_mw } => PuBus::P {
                p_pu: bases.p_to_pu(p_mw),
            },
            BusKind::Droop {
                v_set_pu,
                p_set_mw,
                droop_pu,
                deadband_pu,
            } => PuBus::Droop {
                v_set_pu,
                p_set_pu: bases.p_to_pu(p_set_mw),
                k_pu: droop_pu,
                deadband_pu,
            },
        }
    }

    /// The fixed voltage of a slack bus; `None` for other buses.
    pub fn slack_voltage(&self) -> Option<f64> {
        match *self {
            PuBus::Slack { v_pu } => Some(v_pu),
            _ => None,
        }
    }
}

/// A line in per unit: series conductance of all circuits, and shunt conductance (half at each end).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PuLine {
    /// From bus.
    pub from: BusIx,
    /// To bus.
    pub to: BusIx,
    /// `g = 1 / r_pu`, all circuits together (0 for a line out of the solve).
    pub g_series_pu: f64,
    /// Total shunt conductance `g_sh`; `g_sh / 2` sits at each end (π model).
    pub g_shunt_pu: f64,
    /// Parallel circuits.
    pub circuits: u32,
}

impl PuLine {
    /// Line `l` of `grid` in per unit on its buses' bases ([`crate::Line::conductances_pu`]),
    /// with zero conductances when not `active` (out of the solve). [`Network::from_grid`]
    /// builds its lines with it.
    #[inline]
    pub fn of(grid: &Grid, l: LineIx, active: bool) -> PuLine {
        let (from, to) = grid.line_ends(l);
        let (g_series_pu, g_shunt_pu) = if active {
            grid.line(l).conductances_pu(&grid.bus_bases(from))
        } else {
            (0.0, 0.0)
        };
        PuLine {
            from,
            to,
            g_series_pu,
            g_shunt_pu,
            circuits: grid.line(l).circuits,
        }
    }
}

/// What a PFC does, in per unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PuPfcControl {
    /// `n_H = 0`.
    Blocked,
    /// `n_H` fixed.
    Fixed {
        /// The ratio.
        n_h: f64,
    },
    /// `n_H` is an unknown; the power flowing out of `line` into bus `at` must equal `target_pu`.
    Power {
        /// Controlled line.
        line: LineIx,
        /// Measuring end (one of the line's buses).
        at: BusIx,
        /// Target, pu.
        target_pu: f64,
        /// Initial guess for `n_H`.
        n_h_initial: f64,
    },
    /// `n_H` is an unknown; the series current of `line` (all circuits) flowing into bus `at`,
    /// `(V_o − V_at)·g`, must equal `target_pu` (pu of the line's current base).
    Current {
        /// Controlled line.
        line: LineIx,
        /// Measuring end.
        at: BusIx,
        /// Target current, pu, all circuits.
        target_pu: f64,
        /// The same target as given: kA per circuit (for the report).
        target_ka: f64,
        /// Initial guess for `n_H`.
        n_h_initial: f64,
    },
    /// Out of service (or at a bus out of service): the two buses are not tied.
    Out,
}

impl PuPfcControl {
    /// The controlled line and its measuring end, in power and current mode.
    pub fn controlled_line(&self) -> Option<(LineIx, BusIx)> {
        match *self {
            PuPfcControl::Power { line, at, .. } | PuPfcControl::Current { line, at, .. } => Some((line, at)),
            _ => None,
        }
    }
}

/// A PFC in per unit: `V_output = (1 + n_H) · V_input`, lossless (eqs. 1–3, 17–18).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PuPfc {
    /// Shunt terminal.
    pub input: BusIx,
    /// Series terminal.
    pub output: BusIx,
    /// Mode.
    pub control: PuPfcControl,
    /// Largest `n_H` reachable.
    pub n_h_max: f64,
    /// Smallest `n_H` reachable.
    pub n_h_min: f64,
    /// The converter's rating `|ΔV·I|`, pu (`None`: unrated).
    pub rating_pu: Option<f64>,
    /// Held at a limit by the limit driver ([`crate::solve::limits`]). Its control stays as
    /// given, for the report.
    pub held: Option<Hold>,
}

/// What a DC/DC converter does, in per unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PuDcdcControl {
    /// `n` fixed (`1 + n = ratio · V_base,in / V_base,out`).
    Fixed {
        /// The per-unit ratio minus one.
        n: f64,
    },
    /// `n` is an unknown; the power through the device, input → output, must equal `target_pu`.
    Power {
        /// Target, pu.
        target_pu: f64,
        /// The same set-point as given, MW (for the report).
        p_set_mw: f64,
        /// Initial guess for `n`.
        n_initial: f64,
    },
    /// Out of service: the two buses are not tied.
    Out,
}

/// A DC/DC converter in per unit: `V_output = (1 + n) · V_input` in pu on each bus's own base,
/// lossless. `1 + n = ratio · V_base,in / V_base,out` with `ratio` in kV/kV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PuDcdc {
    /// Input bus.
    pub input: BusIx,
    /// Output bus.
    pub output: BusIx,
    /// Mode.
    pub control: PuDcdcControl,
    /// Largest `n` reachable (from `ratio_max`; `+∞` without one).
    pub n_max: f64,
    /// Smallest `n` reachable (from `ratio_min`; −1 without one).
    pub n_min: f64,
    /// Held at a ratio limit by the limit driver (a DC/DC converter has no rating hold).
    pub held: Option<Hold>,
}

/// How the limit driver holds a converter whose target is out of reach: the limit's own equation
/// replaces the target's, like a PV bus switched to PQ at its reactive limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hold {
    /// At a ratio limit (`n_h_min`/`n_h_max`, `ratio_min`/`ratio_max`): `n = bound`, a known
    /// ratio.
    Ratio {
        /// Which limit.
        limit: Limit,
        /// The bound, per-unit `n`.
        n: f64,
    },
    /// A PFC at its converter rating: the ratio stays an unknown, and its row is
    /// `side · n/(1+n) · P_through − rating = 0` (`|ΔV·I| = rating`, eq. 3, on the branch of sign
    /// `side`).
    Rating {
        /// +1 or −1: the sign of `n/(1+n)·P_through` at the held state.
        side: f64,
        /// The ratio the iteration starts from.
        initial: f64,
    },
}

impl Hold {
    /// The limit that holds the converter.
    pub fn limit(&self) -> Limit {
        match *self {
            Hold::Ratio { limit, .. } => limit,
            Hold::Rating { .. } => Limit::Rating,
        }
    }
}

impl PuPfc {
    /// How the PFC ties its buses.
    pub fn tying(&self) -> Tying {
        match (self.control, self.held) {
            (PuPfcControl::Out, _) => Tying::Out,
            (_, Some(Hold::Ratio { n, .. })) => Tying::Known(n),
            (_, Some(Hold::Rating { initial, .. })) => Tying::Unknown { initial },
            (control, None) => match control {
                PuPfcControl::Out => Tying::Out,
                PuPfcControl::Blocked => Tying::Known(0.0),
                PuPfcControl::Fixed { n_h } => Tying::Known(n_h),
                PuPfcControl::Power { n_h_initial, .. } | PuPfcControl::Current { n_h_initial, .. } => {
                    Tying::Unknown { initial: n_h_initial }
                }
            },
        }
    }
}

impl PuDcdc {
    /// How the DC/DC converter ties its buses.
    pub fn tying(&self) -> Tying {
        match (self.control, self.held) {
            (PuDcdcControl::Out, _) => Tying::Out,
            (_, Some(Hold::Ratio { n, .. })) => Tying::Known(n),
            (PuDcdcControl::Fixed { n }, Some(Hold::Rating { .. })) => Tying::Known(n),
            (PuDcdcControl::Power { n_initial, .. }, Some(Hold::Rating { .. })) => {
                Tying::Unknown { initial: n_initial }
            }
            (PuDcdcControl::Fixed { n }, None) => Tying::Known(n),
            (PuDcdcControl::Power { n_initial, .. }, None) => Tying::Unknown { initial: n_initial },
        }
    }
}

/// How a converter ties its buses, as the equations see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tying {
    /// Out of service: no tie.
    Out,
    /// A known ratio `n` (blocked PFC: 0).
    Known(f64),
    /// The ratio is an unknown, starting at `initial`.
    Unknown {
        /// Initial guess.
        initial: f64,
    },
}

/// The per-unit network and its conductance matrix.
///
/// Build it with [`Network::from_grid`]. The fields are public for inspection and numerical
/// experiments; a network changed by hand must keep every index in range and `g` consistent with
/// `lines` (rebuild it with [`conductance_matrix`]), or the solver may index out of bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    /// Bases used for the conversion.
    pub bases: Bases,
    /// Buses, by [`BusIx`].
    pub buses: Vec<PuBus>,
    /// Lines, by [`LineIx`].
    pub lines: Vec<PuLine>,
    /// PFCs, by [`PfcIx`].
    pub pfcs: Vec<PuPfc>,
    /// DC/DC converters, by [`DcdcIx`].
    pub dcdcs: Vec<PuDcdc>,
    /// Conductance matrix G (eq. 6), N × N, sparse.
    pub g: Conductance,
    /// Each bus's voltage base, kV.
    pub v_base_kv: Vec<f64>,
    /// Whether each bus is in service (a bus out of service is a slack at 0 pu with nothing
    /// connected).
    pub bus_on: Vec<bool>,
    /// Whether each line is in the solve ([`Grid::line_active`] when built; a line taken out
    /// since by [`Network::set_line`] is not). A line out of the solve has zero conductances.
    pub line_on: Vec<bool>,
}

impl Network {
    /// Converts a validated grid to per unit and builds G. Lines by [`crate::Line::conductances_pu`]
    /// on their buses' bases; a PFC current target from kA per circuit to pu of its line's current
    /// base, all circuits ([`Network::current_ka_to_pu`]); a DC/DC ratio from kV/kV to per unit.
    pub fn from_grid(grid: &Grid) -> Network {
        let b = grid.bases();
        let v_base_kv: Vec<f64> = grid.bus_ixs().map(|k| grid.bus_base_kv(k)).collect();
        let buses = grid
            .buses()
            .iter()
            .map(|bus| {
                if bus.in_service {
                    PuBus::from_kind(&bus.kind, &b)
                } else {
                    // A bus out of service sits at a fixed 0 pu with nothing connected.
                    PuBus::Slack { v_pu: 0.0 }
                }
            })
            .collect();
        let line_on: Vec<bool> = grid.line_ixs().map(|k| grid.line_active(k)).collect();
        let lines: Vec<PuLine> = grid
            .line_ixs()
            .zip(&line_on)
            .map(|(k, &on)| PuLine::of(grid, k, on))
            .collect();
        let g = conductance_matrix(grid.buses().len(), &lines);
        let mut net = Network {
            bases: b,
            buses,
            lines,
            pfcs: Vec::with_capacity(grid.pfcs().len()),
            dcdcs: Vec::with_capacity(grid.dcdcs().len()),
            g,
            v_base_kv,
            bus_on: grid.buses().iter().map(|b| b.in_service).collect(),
            line_on,
        };
        for k in grid.pfc_ixs() {
            let p = grid.pfc(k);
            let control = match (p.mode, grid.pfc_control(k)) {
                _ if !grid.pfc_active(k) => PuPfcControl::Out,
                (PfcMode::Blocked, _) | (PfcMode::Power { .. } | PfcMode::Current { .. }, None) => {
                    PuPfcControl::Blocked
                }
                (PfcMode::Fixed, _) => PuPfcControl::Fixed { n_h: p.n_h },
                (PfcMode::Power { p_target_mw }, Some((line, at))) => PuPfcControl::Power {
                    line,
                    at,
                    target_pu: b.p_to_pu(p_target_mw),
                    n_h_initial: p.n_h,
                },
                (PfcMode::Current { i_target_ka }, Some((line, at))) => PuPfcControl::Current {
                    line,
                    at,
                    target_pu: net.current_ka_to_pu(line, i_target_ka),
                    target_ka: i_target_ka,
                    n_h_initial: p.n_h,
                },
            };
            let (input, output) = grid.pfc_terminals(k);
            net.pfcs.push(PuPfc {
                input,
                output,
                control,
                n_h_max: p.n_h_max,
                n_h_min: p.n_h_lower(),
                rating_pu: p.rating_mw.map(|r| b.p_to_pu(r)),
                held: None,
            });
        }
        for k in grid.dcdc_ixs() {
            let d = grid.dcdc(k);
            let (input, output) = grid.dcdc_terminals(k);
            // 1 + n = ratio · V_base,in / V_base,out.
            let scale = net.v_base_kv[input.0] / net.v_base_kv[output.0];
            let control = match d.mode {
                _ if !grid.dcdc_active(k) => PuDcdcControl::Out,
                DcdcMode::Fixed => PuDcdcControl::Fixed {
                    n: d.ratio * scale - 1.0,
                },
                DcdcMode::Power { p_mw } => PuDcdcControl::Power {
                    target_pu: b.p_to_pu(p_mw),
                    p_set_mw: p_mw,
                    n_initial: d.ratio * scale - 1.0,
                },
            };
            net.dcdcs.push(PuDcdc {
                input,
                output,
                control,
                n_max: d.ratio_max.map_or(f64::INFINITY, |r| r * scale - 1.0),
                n_min: d.ratio_min.map_or(-1.0, |r| r * scale - 1.0),
                held: None,
            });
        }
        net
    }

    /// Replaces line `l` by `line` (same ends, other conductances) and marks it in the solve or
    /// not (`on`; a line out of the solve must have zero conductances, as [`PuLine::of`] gives
    /// it), recomputing G's rows at its ends as [`conductance_matrix`] sums them
    /// ([`Conductance::refresh_rows`]): G's pattern stays, and the network is then the one
    /// [`Network::from_grid`] makes of the grid with the line so. Returns the line and flag
    /// replaced, or `None`, changing nothing, when `l` is out of range or `line`'s ends differ.
    pub fn set_line(&mut self, l: LineIx, line: PuLine, on: bool) -> Option<(PuLine, bool)> {
        let old = *self.lines.get(l.0)?;
        if (old.from, old.to) != (line.from, line.to) {
            return None;
        }
        self.lines[l.0] = line;
        if !self.g.refresh_rows(&[line.from.0, line.to.0], &self.lines) {
            self.lines[l.0] = old;
            return None;
        }
        let was_on = std::mem::replace(&mut self.line_on[l.0], on);
        Some((old, was_on))
    }

    /// Number of buses N.
    pub fn n_bus(&self) -> usize {
        self.buses.len()
    }

    /// Number of converters (PFCs and DC/DC converters).
    pub fn n_converters(&self) -> usize {
        self.pfcs.len() + self.dcdcs.len()
    }

    /// Every converter in order (PFCs, then DC/DC converters) with its input, output and tie.
    pub fn converters(&self) -> impl Iterator<Item = (Converter, BusIx, BusIx, Tying)> + '_ {
        let pfcs = self
            .pfcs
            .iter()
            .enumerate()
            .map(|(k, p)| (Converter::Pfc(PfcIx(k)), p.input, p.output, p.tying()));
        let dcdcs = self
            .dcdcs
            .iter()
            .enumerate()
            .map(|(k, d)| (Converter::Dcdc(DcdcIx(k)), d.input, d.output, d.tying()));
        pfcs.chain(dcdcs)
    }

    /// How converter `c` ties its buses.
    pub fn converter_tying(&self, c: Converter) -> Tying {
        match c {
            Converter::Pfc(p) => self.pfcs[p.0].tying(),
            Converter::Dcdc(d) => self.dcdcs[d.0].tying(),
        }
    }

    /// The position of a converter in [`Network::converters`]' order.
    pub fn converter_slot(&self, c: Converter) -> usize {
        match c {
            Converter::Pfc(p) => p.0,
            Converter::Dcdc(d) => self.pfcs.len() + d.0,
        }
    }

    /// The converter at a position of [`Network::converters`]' order.
    pub fn converter_at(&self, slot: usize) -> Converter {
        if slot < self.pfcs.len() {
            Converter::Pfc(PfcIx(slot))
        } else {
            Converter::Dcdc(DcdcIx(slot - self.pfcs.len()))
        }
    }

    /// A converter's (input, output) buses.
    pub fn converter_terminals(&self, c: Converter) -> (BusIx, BusIx) {
        match c {
            Converter::Pfc(p) => (self.pfcs[p.0].input, self.pfcs[p.0].output),
            Converter::Dcdc(d) => (self.dcdcs[d.0].input, self.dcdcs[d.0].output),
        }
    }

    /// A converter's reachable range of `n`: (smallest, largest).
    pub fn converter_range(&self, c: Converter) -> (f64, f64) {
        match c {
            Converter::Pfc(p) => (self.pfcs[p.0].n_h_min, self.pfcs[p.0].n_h_max),
            Converter::Dcdc(d) => (self.dcdcs[d.0].n_min, self.dcdcs[d.0].n_max),
        }
    }

    /// `I_base = S_base / V_base` of line `l`, kA: the current base on its buses' voltage base
    /// (conductor current, see [`Bases::current_ka`]). The one place a current base is formed.
    pub fn line_current_base_ka(&self, l: LineIx) -> f64 {
        self.bases.power_mw / self.v_base_kv[self.lines[l.0].from.0]
    }

    /// A current per circuit in kA on line `l` as pu of its current base, all circuits.
    pub fn current_ka_to_pu(&self, l: LineIx, i_ka: f64) -> f64 {
        i_ka * f64::from(self.lines[l.0].circuits) / self.line_current_base_ka(l)
    }

    /// A current of line `l` in pu of its current base, all circuits, as kA per circuit.
    pub fn current_pu_to_ka(&self, l: LineIx, i_pu: f64) -> f64 {
        i_pu / f64::from(self.lines[l.0].circuits) * self.line_current_base_ka(l)
    }

    /// The other end of line `l` from bus `at`.
    pub fn other_end(&self, l: LineIx, at: BusIx) -> BusIx {
        let line = &self.lines[l.0];
        if line.from == at {
            line.to
        } else {
            line.from
        }
    }
}
