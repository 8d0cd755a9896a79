//! Ids and references: every id non-blank, free of control characters and unique among its
//! kind; every reference to a bus or line names one that exists. Resolves each reference to its
//! typed index, once.

use crate::error::{ElementKind, ValidationError};
use crate::model::elements::{Bus, Line, Pfc};
use crate::model::grid::Resolved;
use crate::model::ids::{BusIx, ElementIndex, IdIndex, Identified, LineIx};

/// An empty or blank id, or one with a control character (or a line or paragraph separator).
pub(super) fn check_id(kind: ElementKind, position: usize, id: &str) -> Result<(), ValidationError> {
    // Most ids are printable ASCII: not blank when one byte is not a space, and no control
    // character (the checks below, without decoding characters).
    let printable = id.bytes().all(|b| (b' '..=b'~').contains(&b));
    if printable && id.bytes().any(|b| b != b' ') {
        Ok(())
    } else if id.trim().is_empty() {
        Err(ValidationError::EmptyId {
            kind,
            position: position + 1,
            id: id.to_string(),
        })
    } else if id
        .chars()
        .any(|c| c.is_control() || c == '\u{2028}' || c == '\u{2029}')
    {
        Err(ValidationError::ControlCharacterInId {
            kind,
            id: id.to_string(),
        })
    } else {
        Ok(())
    }
}

/// An empty or blank reference to a `target` (`bus` or `line`).
fn check_ref(
    kind: ElementKind,
    id: &str,
    field: &'static str,
    value: &str,
    target: &'static str,
) -> Result<(), ValidationError> {
    if value.trim().is_empty() {
        Err(ValidationError::EmptyReference {
            kind,
            id: id.to_string(),
            field,
            value: value.to_string(),
            target,
        })
    } else {
        Ok(())
    }
}

/// Registers `id` as element `ix` of `kind`; a second element of the kind with the id is an error.
/// `list`: the elements of the kind, those registered before among them.
pub(super) fn register<I: ElementIndex, T: Identified>(
    lookup: &mut IdIndex<I>,
    kind: ElementKind,
    id: &str,
    ix: I,
    list: &[T],
) -> Result<(), ValidationError> {
    lookup
        .insert(id, ix, list)
        .map_err(|()| ValidationError::DuplicateId {
            kind,
            id: id.to_string(),
        })
}

/// The bus a field names.
fn find_bus(
    r: &Resolved,
    buses: &[Bus],
    kind: ElementKind,
    id: &str,
    field: &'static str,
    bus: &str,
) -> Result<BusIx, ValidationError> {
    check_ref(kind, id, field, bus, "bus")?;
    r.bus(buses, bus).ok_or_else(|| ValidationError::UnknownBus {
        kind,
        id: id.to_string(),
        field,
        bus: bus.to_string(),
    })
}

/// A two-terminal element's buses: both known and distinct.
pub(super) fn two_terminals(
    r: &Resolved,
    buses: &[Bus],
    kind: ElementKind,
    id: &str,
    (field_a, a): (&'static str, &str),
    (field_b, b): (&'static str, &str),
) -> Result<(BusIx, BusIx), ValidationError> {
    let (ia, ib) = (
        find_bus(r, buses, kind, id, field_a, a)?,
        find_bus(r, buses, kind, id, field_b, b)?,
    );
    if ia == ib {
        return Err(ValidationError::SelfLoop {
            kind,
            id: id.to_string(),
            bus: a.to_string(),
        });
    }
    Ok((ia, ib))
}

/// A PFC's controlled line (needed in power and current mode) and its measuring end, which must
/// be one of the line's buses.
pub(super) fn control(
    r: &Resolved,
    lines: &[Line],
    p: &Pfc,
) -> Result<Option<(LineIx, BusIx)>, ValidationError> {
    let kind = ElementKind::Pfc;
    match &p.control {
        None if p.mode.is_controlling() => Err(ValidationError::MissingField {
            kind,
            id: p.id.clone(),
            field: "line",
            hint: "modes \"power\" and \"current\" need the controlled line",
        }),
        None => Ok(None),
        Some(c) => {
            check_ref(kind, &p.id, "line", &c.line, "line")?;
            check_ref(kind, &p.id, "at", &c.at, "bus")?;
            let li = r
                .line(lines, &c.line)
                .ok_or_else(|| ValidationError::UnknownLine {
                    pfc: p.id.clone(),
                    line: c.line.clone(),
                })?;
            let (f, t) = r.line_ends[li.0];
            let line = &lines[li.0];
            let at = if c.at == line.from {
                f
            } else if c.at == line.to {
                t
            } else {
                return Err(ValidationError::ControlEndNotOnLine {
                    pfc: p.id.clone(),
                    line: c.line.clone(),
                    at: c.at.clone(),
                });
            };
            Ok(Some((li, at)))
        }
    }
}
