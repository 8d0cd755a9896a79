//! Validation of [`GridParts`] into a [`crate::Grid`]: split by concern into [`fields`] (numbers
//! and required fields), [`references`] (ids and references, resolved to typed indices once) and
//! [`topology`] (islands, converter groups, level sets, controllable lines).
//!
//! The checks run element by element in case order, so that the error reported is the first one
//! a reader of the case file meets:
//!
//! 1. the `[grid]` bases (within 1e-6..=1e9, see [`crate::units::MIN_BASE`]); at least one bus;
//! 2. each bus: id non-blank and unique, voltage base, voltage band (within 0.01..=10 pu, `v_min`
//!    below `v_max`), set-points (voltages within 0.01..=10 pu, powers at most 1e6 pu, `droop_pu`
//!    ≥ 1e-9, deadband within 0..=1 pu);
//! 3. each line: id, ends known and distinct, resistance positive, circuits ≥ 1, ratings ≥ 1e-9
//!    kA, one voltage base at both ends, per-unit conductances at most 1e12 pu;
//! 4. each PFC: id, terminals, limits and targets, controlled line known with `at` one of its
//!    ends, `1 + n_H > 0`, one voltage base;
//! 5. each DC/DC converter: id, terminals, ratio and its limits, rating, set-point;
//! 6. the topology ([`topology`]).

pub mod fields;
pub mod references;
pub mod topology;

use crate::error::{ElementKind, ValidationError};
use crate::model::grid::{GridParts, Resolved};
use crate::model::ids::{BusIx, DcdcIx, LineIx, PfcIx};

/// Every check, in order; the resolved indices of a valid grid.
pub(crate) fn validate(p: &GridParts) -> Result<Resolved, ValidationError> {
    fields::grid(p)?;
    if p.buses.is_empty() {
        return Err(ValidationError::EmptyGrid);
    }
    let mut r = Resolved::default();
    r.bus_lookup.reserve(p.buses.len());
    r.line_lookup.reserve(p.lines.len());
    r.pfc_lookup.reserve(p.pfcs.len());
    r.dcdc_lookup.reserve(p.dcdcs.len());
    r.line_ends.reserve(p.lines.len());
    r.pfc_ends.reserve(p.pfcs.len());
    r.pfc_control.reserve(p.pfcs.len());
    r.dcdc_ends.reserve(p.dcdcs.len());
    for (k, b) in p.buses.iter().enumerate() {
        references::check_id(ElementKind::Bus, k, &b.id)?;
        references::register(&mut r.bus_lookup, ElementKind::Bus, &b.id, BusIx(k), &p.buses)?;
        fields::bus(p, k)?;
    }
    for (k, l) in p.lines.iter().enumerate() {
        let kind = ElementKind::Line;
        references::check_id(kind, k, &l.id)?;
        references::register(&mut r.line_lookup, kind, &l.id, LineIx(k), &p.lines)?;
        let (f, t) = references::two_terminals(&r, &p.buses, kind, &l.id, ("from", &l.from), ("to", &l.to))?;
        fields::line(p, l, f.0, t.0)?;
        r.line_ends.push((f, t));
    }
    for (k, pf) in p.pfcs.iter().enumerate() {
        let kind = ElementKind::Pfc;
        references::check_id(kind, k, &pf.id)?;
        references::register(&mut r.pfc_lookup, kind, &pf.id, PfcIx(k), &p.pfcs)?;
        let (i, o) = references::two_terminals(
            &r,
            &p.buses,
            kind,
            &pf.id,
            ("input", &pf.input),
            ("output", &pf.output),
        )?;
        fields::pfc(p, pf)?;
        let control = references::control(&r, &p.lines, pf)?;
        fields::pfc_levels(p, pf, i.0, o.0)?;
        r.pfc_ends.push((i, o));
        r.pfc_control.push(control);
    }
    for (k, d) in p.dcdcs.iter().enumerate() {
        let kind = ElementKind::Dcdc;
        references::check_id(kind, k, &d.id)?;
        references::register(&mut r.dcdc_lookup, kind, &d.id, DcdcIx(k), &p.dcdcs)?;
        let (i, o) = references::two_terminals(
            &r,
            &p.buses,
            kind,
            &d.id,
            ("input", &d.input),
            ("output", &d.output),
        )?;
        fields::dcdc(p, d)?;
        r.dcdc_ends.push((i, o));
    }
    topology::check(p, &r, None)?;
    fields::dynamics(p, &r)?;
    Ok(r)
}

/// The result [`validate`] gives for `p` with line `line` out of service, when `p` itself is
/// valid with the resolved indices `r`: only the topology checks read `in_service` (the field,
/// id and reference checks of steps 1–5 do not), so only they are made again, on the parts as
/// they are, with the line read as out. O(buses + lines + converters), no copy of the parts.
pub(crate) fn validate_line_out(p: &GridParts, r: &Resolved, line: LineIx) -> Result<(), ValidationError> {
    topology::check(p, r, Some(line.0))
}

pub(crate) use topology::LineOutShortcut;
