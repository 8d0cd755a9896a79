//! Field checks: every number of every element finite and within its documented range, every
//! field that a mode needs given. One function per element kind; each returns the first field at
//! fault.

use crate::error::{ElementKind, ValidationError};
use crate::model::elements::{BusKind, Dcdc, DcdcMode, Line, Pfc, PfcMode, Resistance};
use crate::model::grid::{bus_base_kv, bus_voltage_limits, GridParts};
use crate::units::{
    Bases, MAX_BASE, MAX_G_PU, MAX_P_PU, MAX_V_PU, MIN_BASE, MIN_DROOP_PU, MIN_RATED_CURRENT_KA, MIN_V_PU,
};

pub(crate) fn bad(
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

/// The `[grid]` table: the bases, and a base impedance and current that are representable.
pub(super) fn grid(p: &GridParts) -> Result<(), ValidationError> {
    check_bases(&p.bases)?;
    let z = p.bases.impedance_ohm();
    let i = p.bases.current_ka();
    if !(z.is_finite() && z > 0.0 && i.is_finite() && i > 0.0) {
        return Err(bad(
            ElementKind::Grid,
            "grid",
            "base_voltage_kv",
            p.bases.voltage_kv,
            "with base_power_mw gives a base impedance or current that is not representable",
        ));
    }
    Ok(())
}

/// Bus `k`: its own voltage base, its voltage band and its set-points.
pub(super) fn bus(p: &GridParts, k: usize) -> Result<(), ValidationError> {
    let b = &p.buses[k];
    let kind = ElementKind::Bus;
    if let Some(kv) = b.base_voltage_kv {
        check_bases(&Bases {
            voltage_kv: kv,
            ..p.bases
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
    let (lo, hi) = bus_voltage_limits(p, k);
    for (field, v) in [("v_min_pu", lo), ("v_max_pu", hi)] {
        check_voltage(kind, &b.id, field, v)?;
    }
    if lo >= hi {
        return Err(bad(kind, &b.id, "v_min_pu", lo, "must be below v_max_pu"));
    }
    match b.kind {
        BusKind::Slack { v_pu } => check_voltage(kind, &b.id, "v_pu", v_pu)?,
        BusKind::P { p_mw } => check_power(kind, &b.id, "p_mw", p_mw, &p.bases)?,
        BusKind::Droop {
            v_set_pu,
            p_set_mw,
            droop_pu,
            deadband_pu,
        } => {
            if !(deadband_pu.is_finite()
                && (0.0..=1.0).contains(&deadband_pu)
                && !deadband_pu.is_sign_negative())
            {
                return Err(bad(
                    kind,
                    &b.id,
                    "deadband_pu",
                    deadband_pu,
                    negative_zero(
                        deadband_pu,
                        "must lie within 0..=1 pu",
                        "must lie within 0..=1 pu (-0 counts as negative)",
                    ),
                ));
            }
            check_voltage(kind, &b.id, "v_set_pu", v_set_pu)?;
            check_power(kind, &b.id, "p_set_mw", p_set_mw, &p.bases)?;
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
    Ok(())
}

/// Line `l` between buses `f` and `t`: resistance, length, circuits, ratings, shunt, one voltage
/// base at both ends, and per-unit conductances that double precision can hold.
pub(super) fn line(p: &GridParts, l: &Line, f: usize, t: usize) -> Result<(), ValidationError> {
    let kind = ElementKind::Line;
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
    // A negative zero is refused with the negatives: its sign is a typing error, and accepting it
    // would let a "negative" shunt pass without length_km.
    if !(l.g_us_per_km.is_finite() && l.g_us_per_km >= 0.0 && !l.g_us_per_km.is_sign_negative()) {
        return Err(bad(
            kind,
            &l.id,
            "g_us_per_km",
            l.g_us_per_km,
            negative_zero(
                l.g_us_per_km,
                "must be zero or positive",
                "must be zero or positive (-0 counts as negative)",
            ),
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
    let (kf, kt) = (bus_base_kv(p, f), bus_base_kv(p, t));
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
    let bases = Bases {
        voltage_kv: kf,
        ..p.bases
    };
    let (g_series, g_shunt) = l.conductances_pu(&bases);
    if !(g_series.is_finite() && g_series > 0.0 && g_series <= MAX_G_PU) {
        let (field, value) = l.resistance_field();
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
    Ok(())
}

/// PFC `pf`'s numbers: limits, ratio, targets and rating (its references are checked apart).
pub(super) fn pfc(p: &GridParts, pf: &Pfc) -> Result<(), ValidationError> {
    let kind = ElementKind::Pfc;
    check_positive(kind, &pf.id, "n_h_max", pf.n_h_max)?;
    check_finite(kind, &pf.id, "n_h", pf.n_h)?;
    if pf.n_h <= -1.0 {
        return Err(bad(
            kind,
            &pf.id,
            "n_h",
            pf.n_h,
            "must be greater than -1 (1 + n_h > 0)",
        ));
    }
    if pf.mode == PfcMode::Fixed && pf.n_h.abs() > pf.n_h_max {
        return Err(bad(
            kind,
            &pf.id,
            "n_h",
            pf.n_h,
            "must not exceed n_h_max in magnitude",
        ));
    }
    if let PfcMode::Power { p_target_mw } = pf.mode {
        check_power(kind, &pf.id, "p_target_mw", p_target_mw, &p.bases)?;
    }
    if let PfcMode::Current { i_target_ka } = pf.mode {
        check_finite(kind, &pf.id, "i_target_ka", i_target_ka)?;
        if i_target_ka.abs() > 1e6 {
            return Err(bad(
                kind,
                &pf.id,
                "i_target_ka",
                i_target_ka,
                "must lie within ±1e6 kA",
            ));
        }
    }
    if let Some(lo) = pf.n_h_min {
        check_finite(kind, &pf.id, "n_h_min", lo)?;
        if !(lo > -1.0 && lo < pf.n_h_max) {
            return Err(bad(
                kind,
                &pf.id,
                "n_h_min",
                lo,
                "must be greater than -1 and below n_h_max",
            ));
        }
    }
    if let Some(r) = pf.rating_mw {
        check_positive(kind, &pf.id, "rating_mw", r)?;
    }
    // The ratio as given — fixed, or the initial guess of a controlling PFC — is one the device
    // can insert.
    if pf.mode != PfcMode::Blocked && (pf.n_h < pf.n_h_lower() || pf.n_h > pf.n_h_max) {
        return Err(bad(
            kind,
            &pf.id,
            "n_h",
            pf.n_h,
            "must lie within n_h_min..=n_h_max (also as the initial guess of a controlling PFC)",
        ));
    }
    Ok(())
}

/// A PFC joins buses of one voltage base.
pub(super) fn pfc_levels(p: &GridParts, pf: &Pfc, i: usize, o: usize) -> Result<(), ValidationError> {
    let (ki, ko) = (bus_base_kv(p, i), bus_base_kv(p, o));
    if ki != ko {
        return Err(ValidationError::VoltageLevels {
            kind: ElementKind::Pfc,
            id: pf.id.clone(),
            a: pf.input.clone(),
            a_kv: ki,
            b: pf.output.clone(),
            b_kv: ko,
        });
    }
    Ok(())
}

/// DC/DC converter `d`'s numbers: ratio, its limits, rating and set-point.
pub(super) fn dcdc(p: &GridParts, d: &Dcdc) -> Result<(), ValidationError> {
    let kind = ElementKind::Dcdc;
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
        check_power(kind, &d.id, "p_mw", p_mw, &p.bases)?;
    } else if d.ratio_min.is_some_and(|lo| d.ratio < lo) || d.ratio_max.is_some_and(|hi| d.ratio > hi) {
        return Err(bad(
            kind,
            &d.id,
            "ratio",
            d.ratio,
            "must lie within ratio_min..=ratio_max",
        ));
    }
    Ok(())
}

/// `requirement`, or `for_negative_zero` when `x` is `-0.0` (its sign is a typing error, and
/// accepting it would let a negative-looking value pass): the message then says why.
fn negative_zero(x: f64, requirement: &'static str, for_negative_zero: &'static str) -> &'static str {
    if x == 0.0 && x.is_sign_negative() {
        for_negative_zero
    } else {
        requirement
    }
}

/// A `[dynamics]` value that must be ≥ 0 and finite.
fn check_non_negative(
    kind: ElementKind,
    id: &str,
    field: &'static str,
    value: Option<f64>,
) -> Result<(), ValidationError> {
    match value {
        Some(x) if !(x.is_finite() && x >= 0.0) => {
            Err(bad(kind, id, field, x, "must be a finite number, zero or more"))
        }
        _ => Ok(()),
    }
}

/// A `[dynamics]` value that must be > 0 and finite.
fn check_positive_opt(
    kind: ElementKind,
    id: &str,
    field: &'static str,
    value: Option<f64>,
) -> Result<(), ValidationError> {
    value.map_or(Ok(()), |x| check_positive(kind, id, field, x))
}

/// The `[dynamics]` tables: each names an element of its kind, and every value is finite and in
/// range (time constants and ratings positive, gains and capacitances zero or more).
pub(crate) fn dynamics(p: &GridParts, r: &crate::model::grid::Resolved) -> Result<(), ValidationError> {
    let d = &p.dynamics;
    let unknown = |kind, id: &str| ValidationError::UnknownDynamicsId {
        kind,
        id: id.to_string(),
    };
    let k = ElementKind::Bus;
    for (id, b) in &d.buses {
        if r.bus(&p.buses, id).is_none() {
            return Err(unknown(k, id));
        }
        check_positive_opt(k, id, "dynamics.rating_mva", b.rating_mva)?;
        check_non_negative(k, id, "dynamics.energy_kj_per_mva", b.energy_kj_per_mva)?;
        check_positive_opt(k, id, "dynamics.tau_p_s", b.tau_p_s)?;
        check_positive_opt(k, id, "dynamics.droop_pu", b.droop_pu)?;
        check_non_negative(k, id, "dynamics.kp_v", b.kp_v)?;
        check_non_negative(k, id, "dynamics.ki_v", b.ki_v)?;
    }
    let k = ElementKind::Line;
    for (id, l) in &d.lines {
        if r.line(&p.lines, id).is_none() {
            return Err(unknown(k, id));
        }
        check_positive_opt(k, id, "dynamics.l_mh_per_km", l.l_mh_per_km)?;
        check_non_negative(k, id, "dynamics.c_uf_per_km", l.c_uf_per_km)?;
    }
    let k = ElementKind::Pfc;
    for (id, x) in &d.pfcs {
        if r.pfc(&p.pfcs, id).is_none() {
            return Err(unknown(k, id));
        }
        check_non_negative(k, id, "dynamics.m_droop_pu", x.m_droop_pu)?;
        check_non_negative(k, id, "dynamics.kp", x.kp)?;
        check_non_negative(k, id, "dynamics.ki", x.ki)?;
        check_non_negative(k, id, "dynamics.t_delay_s", x.t_delay_s)?;
        check_positive_opt(k, id, "dynamics.tau_filter_s", x.tau_filter_s)?;
        check_non_negative(k, id, "dynamics.c_in_uf", x.c_in_uf)?;
        check_positive_opt(k, id, "dynamics.tau_ref_s", x.tau_ref_s)?;
    }
    let k = ElementKind::Dcdc;
    for (id, x) in &d.dcdcs {
        if r.dcdc(&p.dcdcs, id).is_none() {
            return Err(unknown(k, id));
        }
        check_positive_opt(k, id, "dynamics.tau_s", x.tau_s)?;
    }
    Ok(())
}
