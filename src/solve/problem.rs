//! [`Problem`]: the power flow problem of one per-unit network — its equations ([`System`]),
//! start, and the set-points that can change without changing its structure.

use std::sync::OnceLock;

use nalgebra::DMatrix;

use crate::equations::system::State;
use crate::equations::{Layout, System, Unknown};
use crate::linalg::CscPattern;
use crate::model::ids::{BusIx, Converter, DcdcIx, LineIx, PfcIx};
use crate::network::{Network, PuBus, PuDcdcControl, PuLine, PuPfcControl, Tying};
use crate::solve::start::start_voltages;

/// A set-point change that would change a [`Problem`]'s structure, or names no element.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SetPointError {
    /// The new setting is of another bus type (slack, P, droop): a new problem is needed.
    #[error("bus {} would change type; build a new problem", bus.0)]
    BusKind {
        /// The bus.
        bus: BusIx,
    },
    /// The PFC is not in the mode the setting needs (power or current for a target, fixed for a
    /// ratio).
    #[error("pfc {} is not in the mode this setting needs; build a new problem", pfc.0)]
    PfcMode {
        /// The PFC.
        pfc: PfcIx,
    },
    /// The DC/DC converter is not in power mode.
    #[error("dcdc {} is not in the mode this setting needs; build a new problem", dcdc.0)]
    DcdcMode {
        /// The DC/DC converter.
        dcdc: DcdcIx,
    },
    /// The element is out of service: it has no set-point in this problem.
    #[error("the element is out of service in this problem")]
    OutOfService,
    /// The value is not finite or outside the case file's bounds.
    #[error("{field} = {value} is outside its accepted range")]
    BadValue {
        /// The case-file field.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// The index is beyond the network's elements.
    #[error("no such element")]
    OutOfRange,
    /// A line's new ends differ from its ends: the pattern would change.
    #[error("line {} would change ends; build a new problem", line.0)]
    LineEnds {
        /// The line.
        line: LineIx,
    },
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

/// The power flow problem of one network: residual and analytic Jacobian over the unknowns, the
/// start, and in-place set-point changes that keep the structure (so that a [`crate::Workspace`]'s
/// symbolic analysis stays valid).
#[derive(Debug, Clone)]
pub struct Problem {
    pub(crate) net: Network,
    pub(crate) system: System,
    /// Start voltage of each group root ([`start_voltages`]), computed when first needed after
    /// a line change ([`Problem::set_line`]: a warm start needs none).
    v_start: OnceLock<Vec<f64>>,
}

impl Problem {
    /// Lays out the unknowns and equations of `net`, the Jacobian's sparsity pattern and the start
    /// (copies the network; see [`Self::from_network`]). O(N + lines + converter path lengths),
    /// plus a sort of the Jacobian's terms.
    pub fn new(net: &Network) -> Self {
        Self::from_network(net.clone())
    }

    /// As [`Self::new`], taking the network.
    pub fn from_network(net: Network) -> Self {
        let system = System::new(&net);
        let v_start = OnceLock::from(start_voltages(&net, system.layout()));
        Problem { net, system, v_start }
    }

    /// Replaces bus `bus`'s set-points with `setting` of the same kind (a slack's voltage, a P bus's
    /// injection, a droop bus's law), keeping the structure: the pattern, its symbolic analysis in
    /// any [`crate::Workspace`] of this problem, and the layout stay valid. O(1), or O(N) for a
    /// slack (the start voltages follow it).
    pub fn set_bus(&mut self, bus: BusIx, setting: PuBus) -> Result<(), SetPointError> {
        let current = self.net.buses.get(bus.0).ok_or(SetPointError::OutOfRange)?;
        if std::mem::discriminant(current) != std::mem::discriminant(&setting) {
            return Err(SetPointError::BusKind { bus });
        }
        self.net.buses[bus.0] = setting;
        if let PuBus::Slack { v_pu } = setting {
            let layout = self.system.layout_mut();
            let g = layout.group_of[bus.0];
            if layout.groups[g].root == bus {
                layout.groups[g].fixed_v_pu = Some(v_pu);
            }
            self.v_start = OnceLock::from(start_voltages(&self.net, self.system.layout()));
        }
        Ok(())
    }

    /// Replaces line `l` by `line` (same ends) and marks it in the solve or not (`on`; a line out
    /// has zero conductances, [`PuLine::of`]), keeping the structure: G's rows at its ends are
    /// recomputed on the same pattern ([`Network::set_line`]), so the layout, the Jacobian's
    /// pattern and its symbolic analysis in any [`crate::Workspace`] of this problem stay valid,
    /// and the problem is then the one [`Problem::new`] makes of the network with the line so.
    /// The start voltages follow (a line out can split an island), computed when a start first
    /// needs them. Returns the line and flag replaced. O(lines).
    pub fn set_line(&mut self, l: LineIx, line: PuLine, on: bool) -> Result<(PuLine, bool), SetPointError> {
        if l.0 >= self.net.lines.len() {
            return Err(SetPointError::OutOfRange);
        }
        for (field, value) in [("g_series_pu", line.g_series_pu), ("g_shunt_pu", line.g_shunt_pu)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SetPointError::BadValue { field, value });
            }
            if !on && value != 0.0 {
                // A line out of the solve conducts nothing.
                return Err(SetPointError::BadValue { field, value });
            }
        }
        let old = self
            .net
            .set_line(l, line, on)
            .ok_or(SetPointError::LineEnds { line: l })?;
        self.v_start = OnceLock::new();
        Ok(old)
    }

    /// Sets the target (pu) of PFC `pfc` in power or current mode (a current in pu of its line's
    /// current base, all circuits).
    pub fn set_pfc_target(&mut self, pfc: PfcIx, target_pu: f64) -> Result<(), SetPointError> {
        let line_of = |c: &PuPfcControl| c.controlled_line().map(|(l, _)| l);
        let line = self.net.pfcs.get(pfc.0).and_then(|p| line_of(&p.control));
        let target_ka = line.map(|l| self.net.current_pu_to_ka(l, target_pu));
        match self.net.pfcs.get_mut(pfc.0).map(|p| &mut p.control) {
            Some(PuPfcControl::Power { target_pu: t, .. }) => {
                *t = target_pu;
                Ok(())
            }
            Some(PuPfcControl::Current {
                target_pu: t,
                target_ka: ka,
                ..
            }) => {
                *t = target_pu;
                *ka = target_ka.unwrap_or(f64::NAN);
                Ok(())
            }
            Some(_) => Err(SetPointError::PfcMode { pfc }),
            None => Err(SetPointError::OutOfRange),
        }
    }

    /// Sets the current target of PFC `pfc` in current mode, kA per circuit into its `at` end.
    pub fn set_pfc_current_ka(&mut self, pfc: PfcIx, i_ka: f64) -> Result<(), SetPointError> {
        let (line, pu) = match self.net.pfcs.get(pfc.0).map(|p| p.control) {
            Some(PuPfcControl::Current { line, .. }) => (line, self.net.current_ka_to_pu(line, i_ka)),
            Some(_) => return Err(SetPointError::PfcMode { pfc }),
            None => return Err(SetPointError::OutOfRange),
        };
        let _ = line;
        if let PuPfcControl::Current {
            target_pu, target_ka, ..
        } = &mut self.net.pfcs[pfc.0].control
        {
            *target_pu = pu;
            *target_ka = i_ka;
        }
        Ok(())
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

    /// Sets the power set-point (pu, input → output) of DC/DC converter `dcdc` in power mode;
    /// `p_set_mw` is the same set-point as given, for the report.
    pub fn set_dcdc_target(
        &mut self,
        dcdc: DcdcIx,
        target_pu: f64,
        p_set_mw: f64,
    ) -> Result<(), SetPointError> {
        match self.net.dcdcs.get_mut(dcdc.0).map(|d| &mut d.control) {
            Some(PuDcdcControl::Power {
                target_pu: t,
                p_set_mw: mw,
                ..
            }) => {
                *t = target_pu;
                *mw = p_set_mw;
                Ok(())
            }
            Some(_) => Err(SetPointError::DcdcMode { dcdc }),
            None => Err(SetPointError::OutOfRange),
        }
    }

    /// The layout (unknowns, equations, groups).
    pub fn layout(&self) -> &Layout {
        self.system.layout()
    }

    /// The equations.
    pub fn system(&self) -> &System {
        &self.system
    }

    /// The network.
    pub fn network(&self) -> &Network {
        &self.net
    }

    /// Number of unknowns.
    pub fn dim(&self) -> usize {
        self.system.dim()
    }

    /// The Jacobian's sparsity pattern (compressed sparse columns).
    pub fn pattern(&self) -> &CscPattern {
        self.system.pattern()
    }

    /// The lines at bus `b`.
    pub fn lines_at(&self, b: BusIx) -> &[LineIx] {
        self.system.lines_at(b)
    }

    /// The column of converter `c`'s ratio, when it is an unknown.
    pub fn ratio_column(&self, c: Converter) -> Option<usize> {
        self.layout().ratio_column(&self.net, c)
    }

    /// Start: every root voltage at its island's set-point, every ratio at its initial value.
    pub fn initial_guess(&self) -> Vec<f64> {
        let mut x = Vec::with_capacity(self.dim());
        self.fill_initial_guess(&mut x);
        x
    }

    /// A start at a known state, for a warm start from a solution of another problem on the same
    /// buses and converters (e.g. the base case of an outage): each root voltage at `v_pu[root]`,
    /// each ratio unknown at the converter's `n` (`pfc_n_h`, `dcdc_n`: per unit, as in
    /// [`crate::solution::Flows`]); an entry that is not a positive finite voltage or a finite
    /// ratio keeps [`Self::initial_guess`]'s value. `None` when the lengths do not fit this
    /// problem's buses and converters.
    pub fn start_at(&self, v_pu: &[f64], pfc_n_h: &[f64], dcdc_n: &[f64]) -> Option<Vec<f64>> {
        if v_pu.len() != self.net.n_bus()
            || pfc_n_h.len() != self.net.pfcs.len()
            || dcdc_n.len() != self.net.dcdcs.len()
        {
            return None;
        }
        let layout = self.layout();
        let x = layout
            .unknowns
            .iter()
            .map(|u| {
                let known = match *u {
                    Unknown::Voltage(b) => Some(v_pu[b.0]).filter(|v| v.is_finite() && *v > 0.0),
                    Unknown::Ratio(Converter::Pfc(p)) => Some(pfc_n_h[p.0]).filter(|n| n.is_finite()),
                    Unknown::Ratio(Converter::Dcdc(d)) => Some(dcdc_n[d.0]).filter(|n| n.is_finite()),
                };
                known.unwrap_or_else(|| self.initial_value(*u))
            })
            .collect();
        Some(x)
    }

    /// Writes [`Self::initial_guess`] into `x` (cleared first).
    pub(crate) fn fill_initial_guess(&self, x: &mut Vec<f64>) {
        x.clear();
        x.extend(self.layout().unknowns.iter().map(|&u| self.initial_value(u)));
    }

    /// The start value of unknown `u` ([`Self::initial_guess`]).
    fn initial_value(&self, u: Unknown) -> f64 {
        match u {
            Unknown::Voltage(b) => {
                let layout = self.layout();
                let v_start = self.v_start.get_or_init(|| start_voltages(&self.net, layout));
                v_start[layout.group_of[b.0]]
            }
            Unknown::Ratio(c) => match self.net.converter_tying(c) {
                Tying::Unknown { initial } => initial,
                _ => 0.0,
            },
        }
    }

    pub(crate) fn check_dim(&self, x: &[f64]) -> Result<(), DimensionMismatch> {
        if x.len() == self.dim() {
            Ok(())
        } else {
            Err(DimensionMismatch {
                expected: self.dim(),
                got: x.len(),
            })
        }
    }

    /// The state at `x` (allocates).
    pub(crate) fn state_at(&self, x: &[f64]) -> State {
        let mut st = State::default();
        self.system.alloc_state(&self.net, &mut st);
        self.system.state(&self.net, x, &mut st);
        st
    }

    /// The residual `F(x)` (allocates; for tests and inspection).
    pub fn residual(&self, x: &[f64]) -> Result<Vec<f64>, DimensionMismatch> {
        self.check_dim(x)?;
        let mut st = self.state_at(x);
        self.system.evaluate(&self.net, &mut st, 0.0);
        Ok(st.f)
    }

    /// The analytic Jacobian `∂F/∂x` at `x`, dense (allocates O(m²); for tests and inspection).
    pub fn jacobian(&self, x: &[f64]) -> Result<DMatrix<f64>, DimensionMismatch> {
        self.check_dim(x)?;
        let st = self.state_at(x);
        let m = self.dim();
        let mut j = DMatrix::zeros(m, m);
        self.system
            .assemble(&self.net, &st, false, &mut |r, c, a| j[(r, c)] += a);
        Ok(j)
    }
}
