//! The tables of a [`PowerFlow`], each described once: the CSV files (`buses.csv`, …), the text
//! tables, the sectioned CSV and the JSON arrays are all rendered from these column lists.

use serde::ser::SerializeStruct;
use serde::Serialize;

use crate::render::columns::{Column, JsonRow, Tabled, Value};
use crate::solution::{BusResult, DcdcResult, IslandResult, LineResult, PfcResult, PowerFlow, Violation};

/// `buses.csv` and the buses text table (where a bus out of service shows `out` as its type and
/// `-` for its voltage and power).
pub static BUSES: [Column<BusResult>; 13] = [
    Column::text("id", "bus", |b| Value::Text(&b.id)),
    Column::text("type", "", |b| Value::Text(b.kind)),
    Column::text("", "type", |b| {
        Value::Text(if b.in_service { b.kind } else { "out" })
    }),
    Column::num("v_pu", "", 7, |b| Value::Num(b.v_pu)),
    Column::num("", "V (pu)", 7, |b| in_service(b.in_service, b.v_pu)),
    Column::num("v_kv", "", 3, |b| Value::Num(b.v_kv)),
    Column::num("", "V (kV)", 3, |b| in_service(b.in_service, b.v_kv)),
    Column::num("p_pu", "", 7, |b| Value::Num(b.p_pu)),
    Column::num("", "P (pu)", 7, |b| in_service(b.in_service, b.p_pu)),
    Column::num("p_mw", "", 3, |b| Value::Num(b.p_mw)),
    Column::num("", "P (MW)", 3, |b| in_service(b.in_service, b.p_mw)),
    Column::num("island", "", 0, |b| b.island.map_or(Value::None, Value::Int)),
    Column::text("in_service", "", |b| Value::Bool(b.in_service)),
];

/// A text cell of an element that may be out of service: `-` when it is.
fn in_service<'a>(in_service: bool, x: f64) -> Value<'a> {
    if in_service {
        Value::Num(x)
    } else {
        Value::None
    }
}

/// `lines.csv` and the lines text table (where a line out of service shows `out` as its loading).
pub static LINES: [Column<LineResult>; 13] = [
    Column::text("id", "line", |l| Value::Text(&l.id)),
    Column::text("from", "from", |l| Value::Text(&l.from)),
    Column::text("to", "to", |l| Value::Text(&l.to)),
    Column::num("p_from_pu", "P from (pu)", 7, |l| Value::Num(l.p_from_pu)),
    Column::num("p_to_pu", "P to (pu)", 7, |l| Value::Num(l.p_to_pu)),
    Column::num("p_from_mw", "P from (MW)", 3, |l| Value::Num(l.p_from_mw)),
    Column::num("p_to_mw", "P to (MW)", 3, |l| Value::Num(l.p_to_mw)),
    Column::num("loss_pu", "", 0, |l| Value::Num(l.loss_pu)),
    Column::num("loss_mw", "loss (MW)", 4, |l| Value::Num(l.loss_mw)),
    Column::num("i_ka", "I (kA)", 4, |l| Value::Num(l.i_ka)),
    Column::num("loading_percent", "", 1, |l| Value::opt(l.loading_percent)),
    Column::num("", "loading (%)", 1, |l| {
        if l.in_service {
            Value::opt(l.loading_percent)
        } else {
            Value::Text("out")
        }
    }),
    Column::text("in_service", "", |l| Value::Bool(l.in_service)),
];

/// `pfcs.csv` and the PFCs text table (whose target, achieved and limit columns combine fields).
pub static PFCS: [Column<PfcResult>; 21] = [
    Column::text("id", "pfc", |p| Value::Text(&p.id)),
    Column::text("mode", "mode", |p| Value::Text(p.mode)),
    Column::text("input", "input", |p| Value::Text(&p.input)),
    Column::text("output", "output", |p| Value::Text(&p.output)),
    Column::num("n_h", "n_H", 7, |p| Value::Num(p.n_h)),
    Column::num("dv_kv", "dV (kV)", 4, |p| Value::Num(p.dv_kv)),
    Column::num("p_pu", "", 0, |p| Value::Num(p.p_pu)),
    Column::num("p_mw", "P (MW)", 3, |p| Value::Num(p.p_mw)),
    Column::num("converter_mw", "converter (MW)", 4, |p| {
        Value::Num(p.converter_mw)
    }),
    Column::text("line", "line", |p| Value::opt_text(p.line.as_deref())),
    Column::text("at", "at", |p| Value::opt_text(p.at.as_deref())),
    Column::num("", "target (pu|kA)", 7, |p| {
        Value::opt(p.p_target_pu.or(p.i_target_ka))
    }),
    Column::num("", "achieved (pu|kA)", 7, |p| {
        Value::opt(p.i_line_ka.or(p.p_line_pu))
    }),
    Column::text("", "limit", |p| {
        Value::Owned(match (p.in_service, p.at_limit) {
            (false, _) => "out".to_string(),
            (true, Some(l)) => format!("{} (target not met)", l.keyword()),
            (true, None) => "-".to_string(),
        })
    }),
    Column::num("p_target_pu", "", 0, |p| Value::opt(p.p_target_pu)),
    Column::num("p_line_pu", "", 0, |p| Value::opt(p.p_line_pu)),
    Column::num("i_target_ka", "", 0, |p| Value::opt(p.i_target_ka)),
    Column::num("i_line_ka", "", 0, |p| Value::opt(p.i_line_ka)),
    Column::text("target_met", "", |p| {
        p.target_met.map_or(Value::None, Value::Bool)
    }),
    Column::text("at_limit", "", |p| {
        Value::opt_text(p.at_limit.map(|l| l.keyword()))
    }),
    Column::text("in_service", "", |p| Value::Bool(p.in_service)),
];

/// `dcdcs.csv` and the DC/DC converters text table.
pub static DCDCS: [Column<DcdcResult>; 14] = [
    Column::text("id", "dcdc", |d| Value::Text(&d.id)),
    Column::text("mode", "", |d| Value::Text(d.mode)),
    Column::text("", "mode", |d| {
        Value::Text(if d.in_service { d.mode } else { "out" })
    }),
    Column::text("input", "input", |d| Value::Text(&d.input)),
    Column::text("output", "output", |d| Value::Text(&d.output)),
    Column::num("ratio", "ratio", 7, |d| Value::Num(d.ratio)),
    Column::num("v_in_kv", "V in (kV)", 3, |d| Value::Num(d.v_in_kv)),
    Column::num("v_out_kv", "V out (kV)", 3, |d| Value::Num(d.v_out_kv)),
    Column::num("p_mw", "P (MW)", 3, |d| Value::Num(d.p_mw)),
    Column::num("p_set_mw", "set-point (MW)", 3, |d| Value::opt(d.p_set_mw)),
    Column::num("loading_percent", "loading (%)", 1, |d| {
        Value::opt(d.loading_percent)
    }),
    Column::text("target_met", "", |d| {
        d.target_met.map_or(Value::None, Value::Bool)
    }),
    Column::text("at_limit", "", |d| {
        Value::opt_text(d.at_limit.map(|l| l.keyword()))
    }),
    Column::text("in_service", "", |d| Value::Bool(d.in_service)),
];

/// `islands.csv` and the islands text table: what sets each island's voltage, and the power of
/// its slack and droop buses (absent when it has none).
pub static ISLANDS: [Column<IslandResult>; 10] = [
    Column::num("island", "island", 0, |i| Value::Int(i.island)),
    Column::num("buses", "buses", 0, |i| Value::Int(i.buses)),
    Column::num("base_voltage_kv", "base (kV)", 1, |i| {
        Value::Num(i.base_voltage_kv)
    }),
    Column::text("", "reference", |i| Value::Text(i.reference.keyword())),
    Column::num("losses_mw", "losses (MW)", 4, |i| Value::Num(i.losses_mw)),
    Column::num("slack_p_mw", "slack P (MW)", 3, |i| {
        if i.reference.has_slack() {
            Value::Num(i.slack_p_mw)
        } else {
            Value::None
        }
    }),
    Column::num("", "droop P (MW)", 3, droop_p),
    Column::num("dcdc_in_mw", "DC/DC in (MW)", 3, |i| Value::Num(i.dcdc_in_mw)),
    Column::text("reference", "", |i| Value::Text(i.reference.keyword())),
    Column::num("droop_p_mw", "", 3, droop_p),
];

/// The power of an island's droop buses, absent when it has none.
fn droop_p<'a>(i: &IslandResult) -> Value<'a> {
    if i.reference.has_droop() {
        Value::Num(i.droop_p_mw)
    } else {
        Value::None
    }
}

/// `violations.csv` and the violations text table.
pub static VIOLATIONS: [Column<Violation>; 5] = [
    Column::text("element", "element", |v| Value::Owned(v.element.to_string())),
    Column::text("id", "id", |v| Value::Text(&v.id)),
    Column::text("quantity", "quantity", |v| Value::Text(v.quantity.keyword())),
    Column::num("value", "value", 4, |v| Value::Num(v.value)),
    Column::num("limit", "limit", 4, |v| Value::Num(v.limit)),
];

macro_rules! serialize_by_columns {
    ($($ty:ty => $cols:expr),* $(,)?) => {
        $(impl Serialize for $ty {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                JsonRow { columns: &$cols, row: self }.serialize(s)
            }
        }
        impl Tabled for $ty {
            fn columns() -> &'static [Column<Self>] {
                &$cols
            }
        })*
    };
}

serialize_by_columns!(
    BusResult => BUSES,
    LineResult => LINES,
    PfcResult => PFCS,
    DcdcResult => DCDCS,
    IslandResult => ISLANDS,
    Violation => VIOLATIONS,
);

impl Serialize for PowerFlow {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        PowerFlowFields {
            pf: self,
            buses: &self.buses,
            lines: &self.lines,
        }
        .serialize(s)
    }
}

/// The fields of a [`PowerFlow`] in the JSON's order, with the `buses` and `lines` arrays given
/// apart: a large document writes its skeleton with them empty and renders them in parallel
/// ([`crate::render::json::write_json_document_with`]).
pub(crate) struct PowerFlowFields<'a, B, L> {
    pub(crate) pf: &'a PowerFlow,
    pub(crate) buses: B,
    pub(crate) lines: L,
}

impl<B: Serialize, L: Serialize> Serialize for PowerFlowFields<'_, B, L> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let pf = self.pf;
        let mut st = s.serialize_struct("PowerFlow", 15)?;
        st.serialize_field("case", &pf.case)?;
        st.serialize_field("converged", &pf.converged)?;
        st.serialize_field("iterations", &pf.iterations)?;
        st.serialize_field("max_mismatch_pu", &pf.max_mismatch_pu)?;
        st.serialize_field("mismatch_history_pu", &pf.mismatch_history_pu)?;
        st.serialize_field("buses", &self.buses)?;
        st.serialize_field("lines", &self.lines)?;
        st.serialize_field("pfcs", &pf.pfcs)?;
        st.serialize_field("dcdcs", &pf.dcdcs)?;
        st.serialize_field("violations", &pf.violations)?;
        st.serialize_field("islands", &pf.islands)?;
        st.serialize_field("losses_pu", &pf.losses_pu)?;
        st.serialize_field("losses_mw", &pf.losses_mw)?;
        st.serialize_field("shunt_losses_pu", &pf.shunt_losses_pu)?;
        st.serialize_field("shunt_losses_mw", &pf.shunt_losses_mw)?;
        st.end()
    }
}
