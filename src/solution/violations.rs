//! Violations: every quantity of a solved state beyond the case's limits, in the limit's own unit.
//! The one place a violation is decided.

use serde::Serialize;

use crate::error::ElementKind;
use crate::model::Grid;
use crate::network::{Network, Tying};
use crate::solution::flows::Flows;

/// What is beyond its limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Quantity {
    /// A bus voltage outside `v_min_pu..v_max_pu`, pu.
    VPu,
    /// A line's current per circuit above `rated_current_ka`, kA.
    IKa,
    /// A line's or DC/DC converter's power above `rating_mw`, MW (a line: the larger of its two
    /// ends' powers).
    PMw,
    /// A PFC converter's `|ΔV·I|` above its `rating_mw`, MW.
    ConverterMw,
}

impl std::fmt::Display for Quantity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.keyword())
    }
}

impl Quantity {
    /// The name used in outputs: `v_pu`, `i_ka`, `p_mw`, `converter_mw`.
    pub fn keyword(self) -> &'static str {
        match self {
            Quantity::VPu => "v_pu",
            Quantity::IKa => "i_ka",
            Quantity::PMw => "p_mw",
            Quantity::ConverterMw => "converter_mw",
        }
    }
}

/// A quantity beyond its limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// `bus`, `line`, `pfc` or `dcdc`.
    pub element: ElementKind,
    /// Its id.
    pub id: String,
    /// `v_pu`, `i_ka` (per circuit, against `rated_current_ka`), `p_mw` (against `rating_mw`) or
    /// `converter_mw`.
    pub quantity: Quantity,
    /// The value.
    pub value: f64,
    /// The limit it passes.
    pub limit: f64,
}

/// Every quantity of `f` beyond its limit, in element order: bus voltages outside their band,
/// line currents above `rated_current_ka`, line, PFC converter and DC/DC powers above `rating_mw`.
pub(crate) fn violations(grid: &Grid, net: &Network, f: &Flows) -> Vec<Violation> {
    let b = &net.bases;
    let mut out = Vec::new();
    let mut add = |element, id: &str, quantity: Quantity, value: f64, limit: f64| {
        out.push(Violation {
            element,
            id: id.to_string(),
            quantity,
            value,
            limit,
        })
    };
    for k in grid.bus_ixs().filter(|&k| grid.bus_in_service(k)) {
        let (lo, hi) = grid.bus_voltage_limits(k);
        let v = f.v_pu[k.0];
        if v < lo {
            add(ElementKind::Bus, &grid.bus(k).id, Quantity::VPu, v, lo);
        } else if v > hi {
            add(ElementKind::Bus, &grid.bus(k).id, Quantity::VPu, v, hi);
        }
    }
    // Lines in the solve: the problem's (a line outage applied in place is out).
    for k in grid.line_ixs().filter(|&k| net.line_on[k.0]) {
        let line = grid.line(k);
        if let Some(r) = line.rated_current_ka {
            let i_ka = net.current_pu_to_ka(k, f.line_i_pu[k.0]);
            if i_ka.abs() > r {
                add(ElementKind::Line, &line.id, Quantity::IKa, i_ka.abs(), r);
            }
        }
        if let Some(r) = line.rating_mw {
            let p = b
                .p_to_mw(f.line_p_from_pu[k.0])
                .abs()
                .max(b.p_to_mw(f.line_p_to_pu[k.0]).abs());
            if p > r {
                add(ElementKind::Line, &line.id, Quantity::PMw, p, r);
            }
        }
    }
    for k in grid.pfc_ixs().filter(|&k| grid.pfc_active(k)) {
        let pfc = grid.pfc(k);
        if let Some(r) = pfc.rating_mw {
            let c = b.p_to_mw(f.pfc_converter_pu[k.0]);
            // A PFC held at its rating sits at it (to the solver's precision): not a violation.
            if c > r * (1.0 + 1e-6) {
                add(ElementKind::Pfc, &pfc.id, Quantity::ConverterMw, c, r);
            }
        }
    }
    for k in grid.dcdc_ixs().filter(|&k| grid.dcdc_active(k)) {
        let d = grid.dcdc(k);
        if let (Some(r), true) = (d.rating_mw, net.dcdcs[k.0].tying() != Tying::Out) {
            let p = b.p_to_mw(f.dcdc_p_pu[k.0]).abs();
            if p > r {
                add(ElementKind::Dcdc, &d.id, Quantity::PMw, p, r);
            }
        }
    }
    out
}
