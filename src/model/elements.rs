//! The elements of a grid in engineering units, as a case file gives them: buses, lines, PFCs and
//! DC/DC converters, their kinds and modes, and the defaults of their optional fields.
//!
//! Sign convention: a bus power is the net injection **into the DC grid**, positive for
//! generation. Elements refer to each other by id; [`crate::Grid`] resolves the ids to typed
//! indices once, when it validates.

use crate::units::Bases;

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

pub use crate::error::Limit;

/// Default voltage limits of a bus, pu: a violation is reported outside 0.9–1.1 pu.
pub const DEFAULT_V_LIMITS_PU: (f64, f64) = (0.9, 1.1);

/// Default [`Pfc::n_h_max`]: a series voltage of a quarter of the bus voltage is far beyond any
/// fractionally rated device, so hitting it means the target cannot be reached by a real SPDC-PFC.
pub const DEFAULT_N_H_MAX: f64 = 0.25;

impl Line {
    /// The line's series conductance (all circuits) and total shunt conductance in per unit on
    /// `bases` (the bases of its buses): `r = conductors · r_ohm / circuits / Z_base` (or the line's
    /// `r_pu` as given), `g = 1/r`, `g_sh = g_us_per_km · 1e-6 · length_km · circuits /
    /// conductors · Z_base`. The one conversion of a line into per unit (eqs. 5–6 take `g`).
    pub fn conductances_pu(&self, b: &Bases) -> (f64, f64) {
        let r_pu = match self.resistance {
            Resistance::PerUnit { r_pu } => r_pu,
            Resistance::Ohm { r_ohm } => b.loop_r_pu(r_ohm, self.circuits),
            Resistance::PerKm { r_ohm_per_km } => {
                b.loop_r_pu(r_ohm_per_km * self.length_km.unwrap_or(0.0), self.circuits)
            }
        };
        let g_siemens = self.g_us_per_km * 1e-6 * self.length_km.unwrap_or(0.0);
        (1.0 / r_pu, b.shunt_g_pu(g_siemens, self.circuits))
    }

    /// The field that gives the resistance, and its value (for messages).
    pub fn resistance_field(&self) -> (&'static str, f64) {
        match self.resistance {
            Resistance::PerUnit { r_pu } => ("r_pu", r_pu),
            Resistance::Ohm { r_ohm } => ("r_ohm", r_ohm),
            Resistance::PerKm { r_ohm_per_km } => ("r_ohm_per_km", r_ohm_per_km),
        }
    }
}

impl Pfc {
    /// The smallest `n_H` the device can insert: `n_h_min`, or `−n_h_max`.
    pub fn n_h_lower(&self) -> f64 {
        self.n_h_min.unwrap_or(-self.n_h_max)
    }
}

macro_rules! identified {
    ($($t:ty),*) => {
        $(impl crate::model::ids::Identified for $t {
            fn id(&self) -> &str {
                &self.id
            }
        })*
    };
}
identified!(Bus, Line, Pfc, Dcdc);
