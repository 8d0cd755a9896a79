//! The device laws, each written once and used by the residual, the Jacobian and the
//! post-processing ([`crate::solution::Flows`]):
//!
//! ```text
//! line (π model, eq. 5)    P_a→line = V_a·(V_a − V_b)·g + V_a²·g_sh/2,   I_series = (V_a − V_b)·g
//! droop (MATACDC DVDCSET)  P = P_set − (V − V_ref)/k,  V_ref = V inside |V − V_set| ≤ db, else V_set ± db
//! PFC (eqs. 1–3, 17–18)    V_out = (1 + n)·V_in,  P_in = P_out,  converter |ΔV·I| = |n/(1+n)·P_through|
//! control (eqs. 16, 20)    power mode: −P_at→line − P*,   current mode: (V_o − V_at)·g − I*
//! ```

use crate::network::{PuBus, PuLine};

impl PuBus {
    /// The scheduled injection at voltage `v` (slack: not defined, returns 0), and its derivative
    /// `dP/dV`: the droop law with its deadband.
    pub fn scheduled(&self, v: f64) -> (f64, f64) {
        match *self {
            PuBus::Slack { .. } => (0.0, 0.0),
            PuBus::P { p_pu } => (p_pu, 0.0),
            PuBus::Droop {
                v_set_pu,
                p_set_pu,
                k_pu,
                deadband_pu,
            } => {
                // Deviation beyond the band: V − (V_set + db) above it, V − (V_set − db) below.
                // Without a band this is the plain law, slope −1/k everywhere (also at V = V_set).
                let dev = v - v_set_pu;
                if deadband_pu == 0.0 {
                    (p_set_pu - dev / k_pu, -1.0 / k_pu)
                } else if dev > deadband_pu {
                    (p_set_pu - (dev - deadband_pu) / k_pu, -1.0 / k_pu)
                } else if dev < -deadband_pu {
                    (p_set_pu - (dev + deadband_pu) / k_pu, -1.0 / k_pu)
                } else {
                    (p_set_pu, 0.0)
                }
            }
        }
    }
}

impl PuLine {
    /// Power flowing from bus `a` into the line, with `a`, `b` its two end voltages:
    /// `P_a = V_a·(V_a − V_b)·g + V_a²·g_sh/2`.
    pub fn p_into(&self, v_a: f64, v_b: f64) -> f64 {
        v_a * (v_a - v_b) * self.g_series_pu + 0.5 * self.g_shunt_pu * v_a * v_a
    }

    /// The series current of all circuits from end `a` to end `b`, pu: `(V_a − V_b)·g`.
    pub fn series_current(&self, v_a: f64, v_b: f64) -> f64 {
        (v_a - v_b) * self.g_series_pu
    }

    /// What a PFC's control equation measures at end `at` (voltage `v_at`, the other end `v_o`):
    /// the power out of the line into `at` (power mode), or the series current into `at`
    /// (current mode).
    pub fn controlled(&self, v_at: f64, v_o: f64, current: bool) -> f64 {
        if current {
            self.series_current(v_o, v_at)
        } else {
            -self.p_into(v_at, v_o)
        }
    }

    /// The derivatives of [`PuLine::controlled`] with respect to `V_at` and `V_o`.
    pub fn controlled_gradient(&self, v_at: f64, v_o: f64, current: bool) -> (f64, f64) {
        if current {
            (-self.g_series_pu, self.g_series_pu)
        } else {
            (
                -(2.0 * v_at * (self.g_series_pu + 0.5 * self.g_shunt_pu) - v_o * self.g_series_pu),
                v_at * self.g_series_pu,
            )
        }
    }

    /// The size of the terms of [`PuLine::controlled`], for the round-off floor.
    pub fn controlled_scale(&self, v_at: f64, v_o: f64, current: bool) -> f64 {
        if current {
            (v_at.abs() + v_o.abs()) * self.g_series_pu
        } else {
            v_at.abs() * (v_at.abs() + v_o.abs()) * self.g_series_pu + 0.5 * self.g_shunt_pu * v_at * v_at
        }
    }
}

/// The power a PFC's own converter handles, `|ΔV·I| = |n/(1+n) · P_through|` (eq. 3): with
/// `V_out = (1 + n)·V_in`, the series voltage is `ΔV = n·V_in = n/(1+n)·V_out` and the current
/// through the series terminal is `P_through / V_out`.
pub fn converter_power(n: f64, p_through: f64) -> f64 {
    (n / (1.0 + n) * p_through).abs()
}
