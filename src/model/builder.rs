//! [`GridBuilder`]: a grid in code, without a case file.

use crate::error::ValidationError;
use crate::model::elements::{
    Bus, BusKind, ControlledLine, Dcdc, Line, Pfc, PfcMode, Resistance, DEFAULT_N_H_MAX,
};
use crate::model::grid::{Grid, GridParts};
use crate::units::{Bases, Configuration};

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
    parts: GridParts,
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
            parts: GridParts::new(
                name,
                Bases {
                    power_mw: base_power_mw,
                    voltage_kv: base_voltage_kv,
                    configuration,
                },
            ),
        }
    }

    /// Adds a bus of any kind.
    pub fn bus(mut self, id: impl Into<String>, kind: BusKind) -> Self {
        self.parts.buses.push(Bus {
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
        self.parts.lines.push(line);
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
        self.parts.pfcs.push(pfc);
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

    /// Adds a DC/DC converter.
    pub fn dcdc(mut self, dcdc: Dcdc) -> Self {
        self.parts.dcdcs.push(dcdc);
        self
    }

    /// Sets the default voltage band of the buses that give none, pu (0.9–1.1 unless set).
    pub fn voltage_limits(mut self, v_min_pu: f64, v_max_pu: f64) -> Self {
        self.parts.v_min_pu = v_min_pu;
        self.parts.v_max_pu = v_max_pu;
        self
    }

    /// Validates and returns the grid.
    pub fn build(self) -> Result<Grid, ValidationError> {
        Grid::from_parts(self.parts)
    }
}
