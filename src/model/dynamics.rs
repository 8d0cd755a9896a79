//! Dynamic parameters of the elements, in engineering units, as the case file's optional
//! `[dynamics]` tables give them (`[dynamics.bus."Bb-B1"]`, `[dynamics.line."A1-C2"]`,
//! `[dynamics.pfc."SPDC-1"]`, `[dynamics.dcdc."Cd-E1"]`). The static power flow ignores them; the
//! averaged model of [`crate::dynamics`] reads them. Every field is optional: a missing one takes the
//! documented default (`DEFAULT_*` below, `docs/case-format.md`, "Dynamics").
//!
//! Values marked *assumed* are typical values where CIGRE publishes none (see the README's
//! "Dynamics: modelling assumptions").

use std::collections::BTreeMap;

use crate::model::LineKind;

/// Stored energy of an MMC's DC side, kJ/MVA of its rating (typical 30–40).
pub const DEFAULT_ENERGY_KJ_PER_MVA: f64 = 40.0;
/// Power lag of a power-controlled or droop VSC in the averaged model, s (assumed; 1–20 ms).
pub const DEFAULT_TAU_P_S: f64 = 0.005;
/// Proportional gain of a voltage-controlling VSC, pu power per pu voltage (assumed).
pub const DEFAULT_KP_V: f64 = 50.0;
/// Integral gain of a voltage-controlling VSC, pu power per pu voltage and second (assumed).
pub const DEFAULT_KI_V: f64 = 500.0;
/// π-sections per line.
pub const DEFAULT_SECTIONS: u32 = 1;
/// Series inductance of a ±400 kV overhead line per conductor and km, mH/km (Vrana et al. 2013).
pub const DEFAULT_L_MH_PER_KM_OVERHEAD: f64 = 0.9356;
/// Capacitance of a ±400 kV overhead line per conductor and km, µF/km (Vrana et al. 2013).
pub const DEFAULT_C_UF_PER_KM_OVERHEAD: f64 = 0.0123;
/// Series inductance of a ±400 kV cable per conductor and km, mH/km (Vrana et al. 2013).
pub const DEFAULT_L_MH_PER_KM_CABLE: f64 = 2.1120;
/// Capacitance of a ±400 kV cable per conductor and km, µF/km (Vrana et al. 2013).
pub const DEFAULT_C_UF_PER_KM_CABLE: f64 = 0.1906;
/// Slope of the PFC's voltage–power droop, pu voltage per pu power (assumed; 0 switches it off).
pub const DEFAULT_M_PFC: f64 = 0.05;
/// Proportional gain of the PFC's power loop, pu voltage per pu power (tuned on DCS3 with
/// `hvdcflow smallsignal`).
pub const DEFAULT_KP_PFC: f64 = 0.0;
/// Integral gain of the PFC's power loop, pu voltage per pu power and second (tuned on DCS3).
pub const DEFAULT_KI_PFC: f64 = 0.2;
/// Equivalent delay of the PFC's PWM and control, s (second-order Padé).
pub const DEFAULT_T_DELAY_S: f64 = 0.002;
/// Time constant of the PFC's power measurement filter, s.
pub const DEFAULT_TAU_FILTER_S: f64 = 0.001;
/// Lag of a DC/DC converter's ratio, s (assumed).
pub const DEFAULT_TAU_RATIO_S: f64 = 0.01;

/// How a converter at a bus acts in the averaged model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConverterControl {
    /// PI control of the bus voltage (the power flow's slack).
    Voltage,
    /// Voltage droop `P = P_set − (V − V_set)/k` (the power flow's droop law).
    Droop,
    /// Constant power through a lag (a P bus, a wind farm).
    Power,
    /// No converter: a junction (only line capacitance).
    None,
}

impl ConverterControl {
    /// The keyword in case files: `voltage`, `droop`, `power`, `none`.
    pub fn keyword(self) -> &'static str {
        match self {
            ConverterControl::Voltage => "voltage",
            ConverterControl::Droop => "droop",
            ConverterControl::Power => "power",
            ConverterControl::None => "none",
        }
    }

    /// The control a keyword names.
    pub fn from_keyword(s: &str) -> Option<ConverterControl> {
        Some(match s {
            "voltage" => ConverterControl::Voltage,
            "droop" => ConverterControl::Droop,
            "power" => ConverterControl::Power,
            "none" => ConverterControl::None,
            _ => return None,
        })
    }
}

/// `[dynamics.bus."ID"]`: the converter at a bus.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BusDynamics {
    /// Control (default: `voltage` at a slack bus, `droop` at a droop bus, `power` at a P bus with
    /// an injection, `none` at a junction).
    pub control: Option<ConverterControl>,
    /// Converter rating, MVA (needed for its capacitance; without it the bus has none).
    pub rating_mva: Option<f64>,
    /// DC-side stored energy, kJ/MVA ([`DEFAULT_ENERGY_KJ_PER_MVA`]).
    pub energy_kj_per_mva: Option<f64>,
    /// Power lag, s ([`DEFAULT_TAU_P_S`]).
    pub tau_p_s: Option<f64>,
    /// Droop `k`, pu voltage per pu power (default: the bus's static droop; required for
    /// `control = "droop"` at a bus that has none).
    pub droop_pu: Option<f64>,
    /// Voltage PI proportional gain, pu/pu ([`DEFAULT_KP_V`]).
    pub kp_v: Option<f64>,
    /// Voltage PI integral gain, pu/pu/s ([`DEFAULT_KI_V`]).
    pub ki_v: Option<f64>,
}

/// `[dynamics.line."ID"]`: the line's π-sections and its per-km inductance and capacitance.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LineDynamics {
    /// Number of π-sections ([`DEFAULT_SECTIONS`]).
    pub sections: Option<u32>,
    /// Series inductance per conductor and km, mH/km (default by line kind).
    pub l_mh_per_km: Option<f64>,
    /// Capacitance per conductor and km, µF/km (default by line kind).
    pub c_uf_per_km: Option<f64>,
}

/// `[dynamics.pfc."ID"]`: the SPDC-PFC's local control (paper Figs. 3–4).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PfcDynamics {
    /// Droop slope `m_PFC`, pu voltage per pu power ([`DEFAULT_M_PFC`]; 0: no droop).
    pub m_droop_pu: Option<f64>,
    /// PI proportional gain, pu voltage per pu power ([`DEFAULT_KP_PFC`]).
    pub kp: Option<f64>,
    /// PI integral gain, pu voltage per pu power and s ([`DEFAULT_KI_PFC`]).
    pub ki: Option<f64>,
    /// Equivalent PWM/control delay, s ([`DEFAULT_T_DELAY_S`]; 0: none).
    pub t_delay_s: Option<f64>,
    /// Power measurement filter, s ([`DEFAULT_TAU_FILTER_S`]).
    pub tau_filter_s: Option<f64>,
    /// Input capacitor of the device per pole, µF (eq. 3's C; default 0).
    pub c_in_uf: Option<f64>,
    /// Reference filter of the set-point, s (default: the controlled line's L/R).
    pub tau_ref_s: Option<f64>,
}

/// `[dynamics.dcdc."ID"]`: the DC/DC converter's ratio lag.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DcdcDynamics {
    /// Ratio lag, s ([`DEFAULT_TAU_RATIO_S`]).
    pub tau_s: Option<f64>,
}

/// All `[dynamics]` tables of a case, keyed by element id (each id refers to an element of that
/// kind; [`crate::Grid`] checks it).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dynamics {
    /// Per bus.
    pub buses: BTreeMap<String, BusDynamics>,
    /// Per line.
    pub lines: BTreeMap<String, LineDynamics>,
    /// Per PFC.
    pub pfcs: BTreeMap<String, PfcDynamics>,
    /// Per DC/DC converter.
    pub dcdcs: BTreeMap<String, DcdcDynamics>,
}

impl Dynamics {
    /// True when the case gives no dynamic parameter at all.
    pub fn is_empty(&self) -> bool {
        self.buses.is_empty() && self.lines.is_empty() && self.pfcs.is_empty() && self.dcdcs.is_empty()
    }
}

impl LineDynamics {
    /// Inductance and capacitance per conductor and km (mH/km, µF/km): as given, else the default of
    /// the line's kind (overhead when the kind is not given).
    pub fn l_c_per_km(&self, kind: Option<LineKind>) -> (f64, f64) {
        let (l, c) = match kind {
            Some(LineKind::Cable) => (DEFAULT_L_MH_PER_KM_CABLE, DEFAULT_C_UF_PER_KM_CABLE),
            _ => (DEFAULT_L_MH_PER_KM_OVERHEAD, DEFAULT_C_UF_PER_KM_OVERHEAD),
        };
        (self.l_mh_per_km.unwrap_or(l), self.c_uf_per_km.unwrap_or(c))
    }
}
