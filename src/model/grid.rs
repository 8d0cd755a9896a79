//! The validated grid: [`GridParts`] (every field of a case, in engineering units, with ids) and
//! the typed indices its ids resolve to.
//!
//! A [`Grid`] is only made by validation ([`Grid::from_parts`] and the constructors and editors
//! built on it), so everything downstream — the per-unit network, the solver, the report — can
//! assume a well-posed problem and look elements up by typed index without a fallback. To change
//! a grid, edit a copy of all its parts ([`Grid::edit`], [`Grid::into_parts`]): nothing can be
//! dropped on the way, because the parts are the whole grid.

use crate::error::ValidationError;
use crate::model::dynamics::Dynamics;
use crate::model::elements::{Bus, Dcdc, Line, Pfc, PfcMode, DEFAULT_V_LIMITS_PU};
use crate::model::ids::{BusIx, DcdcIx, IdIndex, LineIx, PfcIx};
use crate::model::overrides::{PfcOverride, PfcSetting};
use crate::model::validate;
use crate::units::Bases;

/// Every field of a grid, in engineering units, with element ids: what a case file says.
/// [`Grid::from_parts`] validates it; [`Grid::into_parts`] and [`Grid::parts`] give it back whole.
#[derive(Debug, Clone, PartialEq)]
pub struct GridParts {
    /// Case name (may be empty).
    pub name: String,
    /// Per-unit bases and configuration.
    pub bases: Bases,
    /// Default lowest voltage of the buses that give none, pu (`[grid]` `v_min_pu`, 0.9).
    pub v_min_pu: f64,
    /// Default highest voltage of the buses that give none, pu (`[grid]` `v_max_pu`, 1.1).
    pub v_max_pu: f64,
    /// Buses, in case order.
    pub buses: Vec<Bus>,
    /// Lines, in case order.
    pub lines: Vec<Line>,
    /// PFCs, in case order.
    pub pfcs: Vec<Pfc>,
    /// DC/DC converters, in case order.
    pub dcdcs: Vec<Dcdc>,
    /// The averaged model's parameters (`[dynamics]`), per element id; ignored by the power flow.
    pub dynamics: Dynamics,
}

impl GridParts {
    /// An empty grid on `bases` with the default voltage band (0.9–1.1 pu).
    pub fn new(name: impl Into<String>, bases: Bases) -> Self {
        GridParts {
            name: name.into(),
            bases,
            v_min_pu: DEFAULT_V_LIMITS_PU.0,
            v_max_pu: DEFAULT_V_LIMITS_PU.1,
            buses: Vec::new(),
            lines: Vec::new(),
            pfcs: Vec::new(),
            dcdcs: Vec::new(),
            dynamics: Dynamics::default(),
        }
    }
}

/// What validation resolved: id look-ups and every reference as a typed index.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Resolved {
    pub(crate) bus_lookup: IdIndex<BusIx>,
    pub(crate) line_lookup: IdIndex<LineIx>,
    pub(crate) pfc_lookup: IdIndex<PfcIx>,
    pub(crate) dcdc_lookup: IdIndex<DcdcIx>,
    /// (from, to) of each line.
    pub(crate) line_ends: Vec<(BusIx, BusIx)>,
    /// (input, output) of each PFC.
    pub(crate) pfc_ends: Vec<(BusIx, BusIx)>,
    /// The controlled line and its measuring end, of each PFC that names one.
    pub(crate) pfc_control: Vec<Option<(LineIx, BusIx)>>,
    /// (input, output) of each DC/DC converter.
    pub(crate) dcdc_ends: Vec<(BusIx, BusIx)>,
}

impl Resolved {
    /// The bus of `buses` (the list the look-up was built from) with id `id`.
    pub(crate) fn bus(&self, buses: &[Bus], id: &str) -> Option<BusIx> {
        self.bus_lookup.get(id, buses)
    }

    /// The line of `lines` with id `id`.
    pub(crate) fn line(&self, lines: &[Line], id: &str) -> Option<LineIx> {
        self.line_lookup.get(id, lines)
    }

    /// The PFC of `pfcs` with id `id`.
    pub(crate) fn pfc(&self, pfcs: &[Pfc], id: &str) -> Option<PfcIx> {
        self.pfc_lookup.get(id, pfcs)
    }

    /// The DC/DC converter of `dcdcs` with id `id`.
    pub(crate) fn dcdc(&self, dcdcs: &[Dcdc], id: &str) -> Option<DcdcIx> {
        self.dcdc_lookup.get(id, dcdcs)
    }
}

/// A validated grid in engineering units. Construct with [`Grid::from_parts`], [`Grid::new`] or
/// [`crate::GridBuilder`]; change with [`Grid::edit`].
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    parts: GridParts,
    ix: Resolved,
}

impl Grid {
    /// Validates `parts` and returns the grid (see [`crate::model::validate`] for the checks, in
    /// the order they are made).
    pub fn from_parts(parts: GridParts) -> Result<Grid, ValidationError> {
        let ix = validate::validate(&parts)?;
        Ok(Grid { parts, ix })
    }

    /// Validates the elements and returns the grid, with the default voltage band and no DC/DC
    /// converters.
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
        Grid::from_parts(GridParts {
            buses,
            lines,
            pfcs,
            dcdcs,
            ..GridParts::new(name, bases)
        })
    }

    /// What [`Grid::from_parts`] would say of this grid with line `l` out of service
    /// (`in_service = false`): `Ok` when it would be valid, else the same error, found without
    /// copying the grid (only the topology checks read `in_service`, and only they are made
    /// again; an index beyond the lines changes nothing: `Ok`). The N-1 screen asks it before
    /// solving an outage on the base case's problem.
    ///
    /// ```
    /// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3")?;
    /// let l = grid.line_index("B1-B4s").unwrap();
    /// let expected = grid.edit(|g| g.lines[l.0].in_service = false).map(|_| ());
    /// assert_eq!(grid.check_line_out(l), expected);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn check_line_out(&self, l: LineIx) -> Result<(), ValidationError> {
        if l.0 >= self.parts.lines.len() {
            return Ok(());
        }
        validate::validate_line_out(&self.parts, &self.ix, l)
    }

    /// What [`Grid::check_line_out_with`] needs to answer many line outages of this grid: its
    /// bridges, found once. O(buses + lines + converters).
    pub(crate) fn line_out_shortcut(&self) -> validate::LineOutShortcut {
        validate::LineOutShortcut::new(&self.parts, &self.ix)
    }

    /// [`Grid::check_line_out`] through `shortcut` (made by this grid's
    /// [`Grid::line_out_shortcut`]): the same answer, without the checks when no converter
    /// controls and the line is not a bridge (see [`validate::LineOutShortcut`]).
    pub(crate) fn check_line_out_with(
        &self,
        shortcut: &validate::LineOutShortcut,
        l: LineIx,
    ) -> Result<(), ValidationError> {
        if l.0 >= self.parts.lines.len() {
            return Ok(());
        }
        shortcut.check(&self.parts, &self.ix, l.0)
    }

    /// The resolved indices (unit tests of the validation).
    #[cfg(test)]
    pub(crate) fn ix_for_tests(&self) -> &Resolved {
        &self.ix
    }

    /// Every field of the grid.
    pub fn parts(&self) -> &GridParts {
        &self.parts
    }

    /// Takes the grid apart into all its fields (the argument of [`Grid::from_parts`]).
    pub fn into_parts(self) -> GridParts {
        self.parts
    }

    /// A copy of the grid changed by `change`, validated again. Every field not changed is kept.
    ///
    /// ```
    /// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3")?;
    /// let out = grid.edit(|g| g.lines[1].in_service = false)?;
    /// assert!(!out.lines()[1].in_service);
    /// assert_eq!(out.voltage_limits(), grid.voltage_limits());
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn edit(&self, change: impl FnOnce(&mut GridParts)) -> Result<Grid, ValidationError> {
        let mut parts = self.parts.clone();
        change(&mut parts);
        Grid::from_parts(parts)
    }

    /// This grid with other default voltage limits for the buses that give none (`[grid]`'s
    /// `v_min_pu`, `v_max_pu`; default 0.9 and 1.1 pu).
    pub fn with_voltage_limits(mut self, v_min_pu: f64, v_max_pu: f64) -> Result<Grid, ValidationError> {
        self.parts.v_min_pu = v_min_pu;
        self.parts.v_max_pu = v_max_pu;
        Grid::from_parts(self.parts)
    }

    /// Returns a copy of the grid with one PFC's mode replaced (the CLI's `--pfc`), validated again.
    pub fn with_override(&self, ov: &PfcOverride) -> Result<Grid, ValidationError> {
        let k = self.pfc_index(&ov.id).ok_or_else(|| {
            if self.dcdc_index(&ov.id).is_some() {
                ValidationError::NotAPfc { id: ov.id.clone() }
            } else {
                ValidationError::UnknownPfc { id: ov.id.clone() }
            }
        })?;
        let bases = self.parts.bases;
        self.edit(|g| {
            let pfc = &mut g.pfcs[k.0];
            match ov.setting {
                PfcSetting::Blocked => pfc.mode = PfcMode::Blocked,
                PfcSetting::FixedNh(n) => {
                    pfc.mode = PfcMode::Fixed;
                    pfc.n_h = n;
                }
                PfcSetting::TargetPu(p) => {
                    pfc.mode = PfcMode::Power {
                        p_target_mw: bases.p_to_mw(p),
                    }
                }
                PfcSetting::TargetMw(p) => pfc.mode = PfcMode::Power { p_target_mw: p },
                PfcSetting::CurrentKa(i) => pfc.mode = PfcMode::Current { i_target_ka: i },
            }
        })
    }

    /// Case name (may be empty).
    pub fn name(&self) -> &str {
        &self.parts.name
    }

    /// Per-unit bases and configuration.
    pub fn bases(&self) -> Bases {
        self.parts.bases
    }

    /// Buses in case order.
    pub fn buses(&self) -> &[Bus] {
        &self.parts.buses
    }

    /// Lines in case order.
    pub fn lines(&self) -> &[Line] {
        &self.parts.lines
    }

    /// PFCs in case order.
    pub fn pfcs(&self) -> &[Pfc] {
        &self.parts.pfcs
    }

    /// DC/DC converters in case order.
    pub fn dcdcs(&self) -> &[Dcdc] {
        &self.parts.dcdcs
    }

    /// Bus `b`.
    pub fn bus(&self, b: BusIx) -> &Bus {
        &self.parts.buses[b.0]
    }

    /// Line `l`.
    pub fn line(&self, l: LineIx) -> &Line {
        &self.parts.lines[l.0]
    }

    /// PFC `p`.
    pub fn pfc(&self, p: PfcIx) -> &Pfc {
        &self.parts.pfcs[p.0]
    }

    /// DC/DC converter `d`.
    pub fn dcdc(&self, d: DcdcIx) -> &Dcdc {
        &self.parts.dcdcs[d.0]
    }

    /// The default voltage limits of the buses that give none, pu.
    pub fn voltage_limits(&self) -> (f64, f64) {
        (self.parts.v_min_pu, self.parts.v_max_pu)
    }

    /// The voltage limits of bus `b`, pu: its own, or the grid's defaults.
    pub fn bus_voltage_limits(&self, b: BusIx) -> (f64, f64) {
        bus_voltage_limits(&self.parts, b.0)
    }

    /// The voltage base of bus `b`, kV: its own, or the grid's.
    pub fn bus_base_kv(&self, b: BusIx) -> f64 {
        bus_base_kv(&self.parts, b.0)
    }

    /// The per-unit bases of bus `b` (the grid's power base and configuration, its voltage base).
    pub fn bus_bases(&self, b: BusIx) -> Bases {
        Bases {
            voltage_kv: self.bus_base_kv(b),
            ..self.parts.bases
        }
    }

    /// Index of a bus by id.
    pub fn bus_index(&self, id: &str) -> Option<BusIx> {
        self.ix.bus(&self.parts.buses, id)
    }

    /// Index of a line by id.
    pub fn line_index(&self, id: &str) -> Option<LineIx> {
        self.ix.line(&self.parts.lines, id)
    }

    /// Index of a PFC by id.
    pub fn pfc_index(&self, id: &str) -> Option<PfcIx> {
        self.ix.pfc(&self.parts.pfcs, id)
    }

    /// Index of a DC/DC converter by id.
    pub fn dcdc_index(&self, id: &str) -> Option<DcdcIx> {
        self.ix.dcdc(&self.parts.dcdcs, id)
    }

    /// The (from, to) buses of line `l`.
    pub fn line_ends(&self, l: LineIx) -> (BusIx, BusIx) {
        self.ix.line_ends[l.0]
    }

    /// The (input, output) buses of PFC `p`.
    pub fn pfc_terminals(&self, p: PfcIx) -> (BusIx, BusIx) {
        self.ix.pfc_ends[p.0]
    }

    /// The line PFC `p` controls and the bus at which it measures it, if it names one.
    pub fn pfc_control(&self, p: PfcIx) -> Option<(LineIx, BusIx)> {
        self.ix.pfc_control[p.0]
    }

    /// The (input, output) buses of DC/DC converter `d`.
    pub fn dcdc_terminals(&self, d: DcdcIx) -> (BusIx, BusIx) {
        self.ix.dcdc_ends[d.0]
    }

    /// True when bus `b` is in service.
    pub fn bus_in_service(&self, b: BusIx) -> bool {
        self.parts.buses[b.0].in_service
    }

    /// True when line `l` is in the solve: in service, both buses in service.
    #[inline]
    pub fn line_active(&self, l: LineIx) -> bool {
        let (f, t) = self.line_ends(l);
        self.parts.lines[l.0].in_service && self.bus_in_service(f) && self.bus_in_service(t)
    }

    /// True when PFC `p` is in the solve: in service, both buses in service.
    pub fn pfc_active(&self, p: PfcIx) -> bool {
        let (i, o) = self.pfc_terminals(p);
        self.parts.pfcs[p.0].in_service && self.bus_in_service(i) && self.bus_in_service(o)
    }

    /// True when DC/DC converter `d` is in the solve: in service, both buses in service.
    pub fn dcdc_active(&self, d: DcdcIx) -> bool {
        let (i, o) = self.dcdc_terminals(d);
        self.parts.dcdcs[d.0].in_service && self.bus_in_service(i) && self.bus_in_service(o)
    }

    /// Bus indices in case order.
    pub fn bus_ixs(&self) -> impl Iterator<Item = BusIx> {
        (0..self.parts.buses.len()).map(BusIx)
    }

    /// Line indices in case order.
    pub fn line_ixs(&self) -> impl Iterator<Item = LineIx> {
        (0..self.parts.lines.len()).map(LineIx)
    }

    /// PFC indices in case order.
    pub fn pfc_ixs(&self) -> impl Iterator<Item = PfcIx> {
        (0..self.parts.pfcs.len()).map(PfcIx)
    }

    /// DC/DC converter indices in case order.
    pub fn dcdc_ixs(&self) -> impl Iterator<Item = DcdcIx> {
        (0..self.parts.dcdcs.len()).map(DcdcIx)
    }
}

/// The voltage limits of bus `k` of `parts`, pu: its own, or the grid's defaults.
pub(crate) fn bus_voltage_limits(parts: &GridParts, k: usize) -> (f64, f64) {
    let b = &parts.buses[k];
    (
        b.v_min_pu.unwrap_or(parts.v_min_pu),
        b.v_max_pu.unwrap_or(parts.v_max_pu),
    )
}

/// The voltage base of bus `k` of `parts`, kV.
pub(crate) fn bus_base_kv(parts: &GridParts, k: usize) -> f64 {
    parts.buses[k].base_voltage_kv.unwrap_or(parts.bases.voltage_kv)
}
