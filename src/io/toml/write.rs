//! Writing a [`Grid`] back as a TOML case file, in the format [`crate::parse_case`] reads
//! (README, "Case files").
//!
//! Every number is written in Rust's shortest round-trip form, so that
//! `parse_case(&to_toml(&grid), ..) == grid` holds exactly. Powers are written in MW (`p_mw`,
//! `p_set_mw`, `p_target_mw`), the unit the [`Grid`] stores them in. Ids and the case name are TOML
//! basic strings with `"`, `\` and control characters escaped.
//!
//! One thing a case file cannot say: a blocked PFC's `n_h` (the parser sets it to 0, since it is
//! ignored). A blocked PFC whose `n_h` is not 0 is written without it and reads back with 0.

use std::fmt::Write;

use crate::model::dynamics::Dynamics;
use crate::model::{BusKind, DcdcMode, Grid, LineKind, PfcMode, Resistance, DEFAULT_V_LIMITS_PU};

/// A TOML float with the shortest representation that parses back to the same `f64`:
/// `500.0`, `0.0114`, `1e-7`, and `nan` / `inf` / `-inf` for the non-finite values.
pub fn toml_float(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        // `{:?}` is shortest round-trip and always has a `.` or an exponent, so TOML reads a float.
        format!("{x:?}")
    }
}

/// A TOML basic string (`"..."`) with `"`, `\` and control characters escaped.
pub fn toml_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// Writes `grid` as a TOML case file that [`crate::parse_case`] reads back to an equal grid.
///
/// ```
/// use hvdcflow::{parse_case, to_toml};
/// let grid = parse_case(include_str!("../../../data/cigre_dcs3.toml"), "cigre_dcs3.toml")?;
/// let text = to_toml(&grid);
/// assert!(text.contains("base_power_mw = 500.0"));
/// assert_eq!(parse_case(&text, "written.toml")?, grid);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn to_toml(grid: &Grid) -> String {
    let mut s = String::with_capacity(
        256 + 64 * grid.buses().len() + 200 * grid.lines().len() + 200 * grid.pfcs().len(),
    );
    // Writing to a String cannot fail; the results are ignored.
    let b = grid.bases();
    let _ = writeln!(s, "[grid]");
    let _ = writeln!(s, "name = {}", toml_string(grid.name()));
    let _ = writeln!(s, "base_power_mw = {}", toml_float(b.power_mw));
    let _ = writeln!(s, "base_voltage_kv = {}", toml_float(b.voltage_kv));
    let _ = writeln!(s, "configuration = {}", toml_string(b.configuration.keyword()));
    if grid.voltage_limits() != DEFAULT_V_LIMITS_PU {
        let _ = writeln!(s, "v_min_pu = {}", toml_float(grid.voltage_limits().0));
        let _ = writeln!(s, "v_max_pu = {}", toml_float(grid.voltage_limits().1));
    }
    for bus in grid.buses() {
        let _ = writeln!(s, "\n[[bus]]");
        let _ = writeln!(s, "id = {}", toml_string(&bus.id));
        let _ = writeln!(s, "type = {}", toml_string(bus.kind.keyword()));
        match bus.kind {
            BusKind::Slack { v_pu } => {
                let _ = writeln!(s, "v_pu = {}", toml_float(v_pu));
            }
            BusKind::P { p_mw } => {
                let _ = writeln!(s, "p_mw = {}", toml_float(p_mw));
            }
            BusKind::Droop {
                v_set_pu,
                p_set_mw,
                droop_pu,
                deadband_pu,
            } => {
                let _ = writeln!(s, "v_set_pu = {}", toml_float(v_set_pu));
                let _ = writeln!(s, "p_set_mw = {}", toml_float(p_set_mw));
                let _ = writeln!(s, "droop_pu = {}", toml_float(droop_pu));
                if deadband_pu != 0.0 {
                    let _ = writeln!(s, "deadband_pu = {}", toml_float(deadband_pu));
                }
            }
        }
        if let Some(kv) = bus.base_voltage_kv {
            let _ = writeln!(s, "base_voltage_kv = {}", toml_float(kv));
        }
        for (key, v) in [("v_min_pu", bus.v_min_pu), ("v_max_pu", bus.v_max_pu)] {
            if let Some(v) = v {
                let _ = writeln!(s, "{key} = {}", toml_float(v));
            }
        }
        if !bus.in_service {
            let _ = writeln!(s, "in_service = false");
        }
    }
    for l in grid.lines() {
        let _ = writeln!(s, "\n[[line]]");
        let _ = writeln!(s, "id = {}", toml_string(&l.id));
        let _ = writeln!(s, "from = {}", toml_string(&l.from));
        let _ = writeln!(s, "to = {}", toml_string(&l.to));
        if let Some(kind) = l.kind {
            let k = match kind {
                LineKind::Cable => "cable",
                LineKind::Overhead => "overhead",
            };
            let _ = writeln!(s, "kind = {}", toml_string(k));
        }
        if let Some(len) = l.length_km {
            let _ = writeln!(s, "length_km = {}", toml_float(len));
        }
        match l.resistance {
            Resistance::PerUnit { r_pu } => {
                let _ = writeln!(s, "r_pu = {}", toml_float(r_pu));
            }
            Resistance::Ohm { r_ohm } => {
                let _ = writeln!(s, "r_ohm = {}", toml_float(r_ohm));
            }
            Resistance::PerKm { r_ohm_per_km } => {
                let _ = writeln!(s, "r_ohm_per_km = {}", toml_float(r_ohm_per_km));
            }
        }
        let _ = writeln!(s, "circuits = {}", l.circuits);
        if let Some(r) = l.rated_current_ka {
            let _ = writeln!(s, "rated_current_ka = {}", toml_float(r));
        }
        if l.g_us_per_km != 0.0 {
            let _ = writeln!(s, "g_us_per_km = {}", toml_float(l.g_us_per_km));
        }
        if let Some(r) = l.rating_mw {
            let _ = writeln!(s, "rating_mw = {}", toml_float(r));
        }
        if !l.in_service {
            let _ = writeln!(s, "in_service = false");
        }
    }
    for p in grid.pfcs() {
        let _ = writeln!(s, "\n[[pfc]]");
        let _ = writeln!(s, "id = {}", toml_string(&p.id));
        let _ = writeln!(s, "input = {}", toml_string(&p.input));
        let _ = writeln!(s, "output = {}", toml_string(&p.output));
        let _ = writeln!(s, "mode = {}", toml_string(p.mode.keyword()));
        if !matches!(p.mode, PfcMode::Blocked) {
            let _ = writeln!(s, "n_h = {}", toml_float(p.n_h));
        }
        let _ = writeln!(s, "n_h_max = {}", toml_float(p.n_h_max));
        if let Some(c) = &p.control {
            let _ = writeln!(s, "line = {}", toml_string(&c.line));
            let _ = writeln!(s, "at = {}", toml_string(&c.at));
        }
        if let PfcMode::Power { p_target_mw } = p.mode {
            let _ = writeln!(s, "p_target_mw = {}", toml_float(p_target_mw));
        }
        if let PfcMode::Current { i_target_ka } = p.mode {
            let _ = writeln!(s, "i_target_ka = {}", toml_float(i_target_ka));
        }
        for (key, v) in [("n_h_min", p.n_h_min), ("rating_mw", p.rating_mw)] {
            if let Some(v) = v {
                let _ = writeln!(s, "{key} = {}", toml_float(v));
            }
        }
        if !p.in_service {
            let _ = writeln!(s, "in_service = false");
        }
    }
    for d in grid.dcdcs() {
        let _ = writeln!(s, "\n[[dcdc]]");
        let _ = writeln!(s, "id = {}", toml_string(&d.id));
        let _ = writeln!(s, "input = {}", toml_string(&d.input));
        let _ = writeln!(s, "output = {}", toml_string(&d.output));
        let _ = writeln!(s, "mode = {}", toml_string(d.mode.keyword()));
        let _ = writeln!(s, "ratio = {}", toml_float(d.ratio));
        for (key, v) in [
            ("ratio_min", d.ratio_min),
            ("ratio_max", d.ratio_max),
            ("rating_mw", d.rating_mw),
        ] {
            if let Some(v) = v {
                let _ = writeln!(s, "{key} = {}", toml_float(v));
            }
        }
        if let DcdcMode::Power { p_mw } = d.mode {
            let _ = writeln!(s, "p_mw = {}", toml_float(p_mw));
        }
        if !d.in_service {
            let _ = writeln!(s, "in_service = false");
        }
    }
    write_dynamics(&mut s, &grid.parts().dynamics);
    s
}

/// The `[dynamics.<kind>."ID"]` tables, each field that is given.
fn write_dynamics(s: &mut String, d: &Dynamics) {
    let table = |s: &mut String, kind: &str, id: &str, fields: &[(&str, Option<f64>)]| {
        let _ = writeln!(s, "\n[dynamics.{kind}.{}]", toml_string(id));
        for (name, value) in fields {
            if let Some(x) = value {
                let _ = writeln!(s, "{name} = {}", toml_float(*x));
            }
        }
    };
    for (id, b) in &d.buses {
        table(
            s,
            "bus",
            id,
            &[
                ("rating_mva", b.rating_mva),
                ("energy_kj_per_mva", b.energy_kj_per_mva),
                ("tau_p_s", b.tau_p_s),
                ("droop_pu", b.droop_pu),
                ("kp_v", b.kp_v),
                ("ki_v", b.ki_v),
            ],
        );
        if let Some(c) = b.control {
            let _ = writeln!(s, "control = {}", toml_string(c.keyword()));
        }
    }
    for (id, l) in &d.lines {
        table(
            s,
            "line",
            id,
            &[("l_mh_per_km", l.l_mh_per_km), ("c_uf_per_km", l.c_uf_per_km)],
        );
        if let Some(n) = l.sections {
            let _ = writeln!(s, "sections = {n}");
        }
    }
    for (id, p) in &d.pfcs {
        table(
            s,
            "pfc",
            id,
            &[
                ("m_droop_pu", p.m_droop_pu),
                ("kp", p.kp),
                ("ki", p.ki),
                ("t_delay_s", p.t_delay_s),
                ("tau_filter_s", p.tau_filter_s),
                ("c_in_uf", p.c_in_uf),
                ("tau_ref_s", p.tau_ref_s),
            ],
        );
    }
    for (id, x) in &d.dcdcs {
        table(s, "dcdc", id, &[("tau_s", x.tau_s)]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_and_strings() {
        assert_eq!(toml_float(500.0), "500.0");
        assert_eq!(toml_float(-0.5), "-0.5");
        assert_eq!(toml_float(1e-7), "1e-7");
        assert_eq!(toml_float(f64::INFINITY), "inf");
        assert_eq!(toml_string("a\"b\\c\n\u{1}"), "\"a\\\"b\\\\c\\n\\u0001\"");
        for x in [0.1, 1.0 / 3.0, 1e300, 5e-324, 123456789.125, -2.5e-8] {
            let v: toml::Value =
                format!("x = {}", toml_float(x)).parse::<toml::Table>().unwrap()["x"].clone();
            assert_eq!(v.as_float(), Some(x));
        }
    }
}
