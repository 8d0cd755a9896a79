//! Per-unit bases and the conversions between engineering units and per unit. Nothing else.
//!
//! Conventions (see README, "Conventions"):
//! - `S_base` (`base_power_mw`) is the power of the whole grid, all poles together.
//! - `V_base` (`base_voltage_kv`) is the voltage across the current loop: pole to pole for a bipole
//!   or a symmetric monopole, pole to ground for an asymmetric monopole.
//! - Then `P = V · I` holds in per unit with `I_base = S_base / V_base` the conductor current, and
//!   `Z_base = V_base² / S_base`.
//! - A line's loop resistance is `conductors · R_conductor / circuits` (two conductors in series for a
//!   bipole or symmetric monopole, one for an asymmetric monopole with ground return).

use serde::Serialize;

/// Smallest accepted `base_power_mw` and `base_voltage_kv` (1 W, 1 V). Together with
/// [`MAX_BASE`] this keeps `I_base`, `Z_base` and every MW, kV and kA conversion of a result of
/// up to 1e6 pu finite; a base outside `MIN_BASE..=MAX_BASE` is a validation error.
pub const MIN_BASE: f64 = 1e-6;

/// Largest accepted `base_power_mw` and `base_voltage_kv` (1 PW, 1 PV). See [`MIN_BASE`].
pub const MAX_BASE: f64 = 1e9;

/// Largest accepted magnitude of a power set-point in per unit (`|P| / S_base`): a DC grid
/// scheduled at a million times its base power is an input error, and the bound keeps every power
/// and its MW conversion finite.
pub const MAX_P_PU: f64 = 1e6;

/// Smallest accepted voltage set-point (`v_pu`, `v_set_pu`), pu.
pub const MIN_V_PU: f64 = 0.01;

/// Largest accepted voltage set-point (`v_pu`, `v_set_pu`), pu: a DC grid at ten times its base
/// voltage is an input error.
pub const MAX_V_PU: f64 = 10.0;

/// Smallest accepted droop constant `k` (`droop_pu`), pu/pu, so that `(V − V_set) / k` stays
/// finite (at most `MAX_V_PU / MIN_DROOP_PU` = 1e10 pu).
pub const MIN_DROOP_PU: f64 = 1e-9;

/// Smallest accepted `rated_current_ka` (1 µA), so that `loading_percent` stays finite.
pub const MIN_RATED_CURRENT_KA: f64 = 1e-9;

/// Largest accepted series or shunt conductance of a line, pu (a resistance of 1e-12 pu).
pub const MAX_G_PU: f64 = 1e12;

/// How many conductors a line's current loop passes through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Configuration {
    /// Bipolar: the current goes out on one pole and back on the other; two conductors in the loop.
    Bipolar,
    /// Symmetric monopole: two conductors at ±V/2; two conductors in the loop.
    SymmetricMonopole,
    /// Asymmetric monopole with ground or sea return: one conductor in the loop.
    AsymmetricMonopole,
}

impl Configuration {
    /// Number of conductors in a line's current loop: 2, 2, 1.
    pub fn conductors(self) -> f64 {
        match self {
            Configuration::Bipolar | Configuration::SymmetricMonopole => 2.0,
            Configuration::AsymmetricMonopole => 1.0,
        }
    }

    /// The keyword used in case files.
    pub fn keyword(self) -> &'static str {
        match self {
            Configuration::Bipolar => "bipolar",
            Configuration::SymmetricMonopole => "symmetric_monopole",
            Configuration::AsymmetricMonopole => "asymmetric_monopole",
        }
    }
}

/// The per-unit system of one grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bases {
    /// `S_base`, MW, whole grid.
    pub power_mw: f64,
    /// `V_base`, kV, across the current loop.
    pub voltage_kv: f64,
    /// Grid configuration (conductors per loop).
    pub configuration: Configuration,
}

impl Bases {
    /// `Z_base = V_base² / S_base`, in Ω. CIGRE DCS3: 800² / 500 = 1280 Ω.
    pub fn impedance_ohm(&self) -> f64 {
        self.voltage_kv * self.voltage_kv / self.power_mw
    }

    /// `I_base = S_base / V_base`, in kA (conductor current). CIGRE DCS3: 0.625 kA.
    pub fn current_ka(&self) -> f64 {
        self.power_mw / self.voltage_kv
    }

    /// MW → pu.
    pub fn p_to_pu(&self, p_mw: f64) -> f64 {
        p_mw / self.power_mw
    }

    /// pu → MW.
    pub fn p_to_mw(&self, p_pu: f64) -> f64 {
        p_pu * self.power_mw
    }

    /// pu → kV.
    pub fn v_to_kv(&self, v_pu: f64) -> f64 {
        v_pu * self.voltage_kv
    }

    /// pu current → kA.
    pub fn i_to_ka(&self, i_pu: f64) -> f64 {
        i_pu * self.current_ka()
    }

    /// Loop resistance in pu of `circuits` parallel circuits whose conductors each have `r_ohm`:
    /// `r_pu = conductors · r_ohm / circuits / Z_base`.
    pub fn loop_r_pu(&self, r_ohm: f64, circuits: u32) -> f64 {
        self.configuration.conductors() * r_ohm / f64::from(circuits) / self.impedance_ohm()
    }

    /// Loop inductance in pu·s of `circuits` parallel circuits whose conductors each have `l_henry`:
    /// `l_pu = conductors · L / circuits / Z_base` (the same scaling as [`Bases::loop_r_pu`]).
    pub fn loop_l_pu(&self, l_henry: f64, circuits: u32) -> f64 {
        self.loop_r_pu(l_henry, circuits)
    }

    /// Capacitance in pu·s of `circuits` circuits whose conductors each have `c_farad` to ground:
    /// `c_pu = C · circuits / conductors · Z_base` (the same scaling as [`Bases::shunt_g_pu`]); a
    /// capacitor per pole (a converter's, a PFC's) is one circuit.
    pub fn shunt_c_pu(&self, c_farad: f64, circuits: u32) -> f64 {
        self.shunt_g_pu(c_farad, circuits)
    }

    /// Shunt conductance in pu of `circuits` circuits whose conductors each have `g_siemens` to
    /// ground: each conductor sits at `V / conductors`, so the loss `circuits · conductors ·
    /// g · (V/conductors)²` equals `g_pu · V²` with `g_pu = g · circuits / conductors · Z_base`.
    pub fn shunt_g_pu(&self, g_siemens: f64, circuits: u32) -> f64 {
        g_siemens * f64::from(circuits) / self.configuration.conductors() * self.impedance_ohm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cigre_bases() {
        let b = Bases {
            power_mw: 500.0,
            voltage_kv: 800.0,
            configuration: Configuration::Bipolar,
        };
        assert_eq!(b.impedance_ohm(), 1280.0);
        assert_eq!(b.current_ka(), 0.625);
        // cigre_dcs3.md: Bb-A1–Bb-C2, 200 km × 0.0095 Ω/km → 2 · 1.9 / 1280 = 0.00296875 pu.
        approx::assert_relative_eq!(b.loop_r_pu(1.9, 1), 0.00296875, max_relative = 1e-15);
        approx::assert_relative_eq!(b.loop_r_pu(4.56, 2), 4.56 / 1280.0, max_relative = 1e-15);
    }
}
