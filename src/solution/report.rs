//! Results in engineering units, by element id: per unit back to MW, kV and kA.
//!
//! Sign conventions (as pandapower):
//! - a bus's `p` is its net injection into the DC grid (+ = generation);
//! - a line's `p_from` is the power flowing from its `from` bus into the line, `p_to` the power
//!   flowing from its `to` bus into the line, so `loss = p_from + p_to` and the power received at
//!   `to` is `−p_to`;
//! - `i_ka` is the series current per circuit from `from` to `to`;
//! - a PFC's `p` is the power flowing through it from its output (series) terminal to its input
//!   (shunt) terminal, positive in CIGRE DCS3 where line B1–B4s feeds bus B4 through SPDC-1;
//!   `converter_mw = |ΔV · I|` is the part its own converter handles (`ΔV = V_out − V_in`,
//!   `I` the current through the series terminal).

use crate::model::ids::{DcdcIx, PfcIx};
use crate::model::{DcdcMode, Grid, Limit, PfcMode};
use crate::network::{PuDcdcControl, PuPfcControl};
use crate::solution::flows::Flows;
pub use crate::solution::violations::Violation;
use crate::solve::{Outcome, Problem};

/// One bus's result.
#[derive(Debug, Clone, PartialEq)]
pub struct BusResult {
    /// Bus id.
    pub id: String,
    /// `slack` | `p` | `droop`.
    pub kind: &'static str,
    /// Voltage, pu.
    pub v_pu: f64,
    /// Voltage, kV (on the loop base: pole to pole for a bipole).
    pub v_kv: f64,
    /// Net injection into the grid, pu.
    pub p_pu: f64,
    /// Net injection into the grid, MW.
    pub p_mw: f64,
    /// The DC island (grid of buses joined by lines and PFCs) the bus belongs to, numbered from 1
    /// in case order; `None` for a bus out of service.
    pub island: Option<usize>,
    /// False for a bus out of service (its voltage and power are then 0).
    pub in_service: bool,
}

/// One DC island: buses joined by lines and PFCs (a DC/DC converter links two).
#[derive(Debug, Clone, PartialEq)]
pub struct IslandResult {
    /// Island number, from 1, in order of the first bus.
    pub island: usize,
    /// Buses in service in it.
    pub buses: usize,
    /// Voltage base of its first bus, kV.
    pub base_voltage_kv: f64,
    /// Line losses in it, MW.
    pub losses_mw: f64,
    /// Power its slack buses inject, MW (0 without one; printed as absent then).
    pub slack_p_mw: f64,
    /// Power that DC/DC converters bring into it, MW.
    pub dcdc_in_mw: f64,
    /// What sets its voltage: [`IslandReference`].
    pub reference: IslandReference,
    /// Power its droop buses inject, MW (0 without one; printed as absent then).
    pub droop_p_mw: f64,
}

/// What sets an island's voltage (the validation ensures there is something).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum IslandReference {
    /// One or more slack buses (their power balances the island).
    Slack,
    /// Droop buses only (they share the balance by their droop laws).
    Droop,
    /// Slack and droop buses.
    SlackAndDroop,
    /// Neither: a DC/DC converter in fixed-ratio mode sets its voltage from another island.
    Dcdc,
}

impl IslandReference {
    /// The keyword used in outputs: `slack`, `droop`, `slack+droop`, `dcdc`.
    pub fn keyword(self) -> &'static str {
        match self {
            IslandReference::Slack => "slack",
            IslandReference::Droop => "droop",
            IslandReference::SlackAndDroop => "slack+droop",
            IslandReference::Dcdc => "dcdc",
        }
    }

    /// Whether slack buses hold it.
    pub fn has_slack(self) -> bool {
        matches!(self, IslandReference::Slack | IslandReference::SlackAndDroop)
    }

    /// Whether droop buses share its balance.
    pub fn has_droop(self) -> bool {
        matches!(self, IslandReference::Droop | IslandReference::SlackAndDroop)
    }
}

/// One DC/DC converter's result.
#[derive(Debug, Clone, PartialEq)]
pub struct DcdcResult {
    /// DC/DC converter id.
    pub id: String,
    /// `fixed` | `power`.
    pub mode: &'static str,
    /// Input bus id.
    pub input: String,
    /// Output bus id.
    pub output: String,
    /// `V_output / V_input` in kV.
    pub ratio: f64,
    /// Input voltage, kV.
    pub v_in_kv: f64,
    /// Output voltage, kV.
    pub v_out_kv: f64,
    /// Power through the device, input → output, MW.
    pub p_mw: f64,
    /// Power set-point, input → output, MW (mode power).
    pub p_set_mw: Option<f64>,
    /// Power mode: whether the set-point is met (false when a ratio limit holds the converter).
    pub target_met: Option<bool>,
    /// The limit that holds the converter: `ratio_min` or `ratio_max`.
    pub at_limit: Option<Limit>,
    /// `|p_mw| / rating_mw · 100`, when rated.
    pub loading_percent: Option<f64>,
    /// False for a converter out of service.
    pub in_service: bool,
}

/// One line's result.
#[derive(Debug, Clone, PartialEq)]
pub struct LineResult {
    /// Line id.
    pub id: String,
    /// From bus id.
    pub from: String,
    /// To bus id.
    pub to: String,
    /// Power from `from` into the line, pu.
    pub p_from_pu: f64,
    /// Power from `to` into the line, pu.
    pub p_to_pu: f64,
    /// Power from `from` into the line, MW.
    pub p_from_mw: f64,
    /// Power from `to` into the line, MW.
    pub p_to_mw: f64,
    /// False for a line out of service (it then carries nothing).
    pub in_service: bool,
    /// Loss (series and shunt), pu.
    pub loss_pu: f64,
    /// Loss, MW.
    pub loss_mw: f64,
    /// Series current per circuit, `from` → `to`, kA.
    pub i_ka: f64,
    /// `|i_ka| / rated_current_ka · 100`, when rated.
    pub loading_percent: Option<f64>,
}

/// One PFC's result.
#[derive(Debug, Clone, PartialEq)]
pub struct PfcResult {
    /// PFC id.
    pub id: String,
    /// `blocked` | `fixed` | `power`.
    pub mode: &'static str,
    /// Input (shunt) bus id.
    pub input: String,
    /// Output (series) bus id.
    pub output: String,
    /// Transformation ratio: `V_output = (1 + n_h) · V_input`.
    pub n_h: f64,
    /// Series voltage `ΔV = V_output − V_input = n_h · V_input`, kV.
    pub dv_kv: f64,
    /// Power through the device, output → input terminal, pu.
    pub p_pu: f64,
    /// Power through the device, output → input terminal, MW.
    pub p_mw: f64,
    /// `|ΔV · I|`, the power its converter handles, MW.
    pub converter_mw: f64,
    /// Controlled line id (power mode).
    pub line: Option<String>,
    /// Measuring end of the controlled line (power mode).
    pub at: Option<String>,
    /// Target: power out of the line into `at`, pu (power mode).
    pub p_target_pu: Option<f64>,
    /// Achieved power out of the line into `at`, pu (power mode).
    pub p_line_pu: Option<f64>,
    /// Target: series current per circuit out of the line into `at`, kA (current mode).
    pub i_target_ka: Option<f64>,
    /// Achieved series current per circuit out of the line into `at`, kA (current mode).
    pub i_line_ka: Option<f64>,
    /// Power or current mode: whether the target is met (false when a limit holds the PFC).
    pub target_met: Option<bool>,
    /// The limit that holds the PFC: `n_h_min`, `n_h_max` or `rating`.
    pub at_limit: Option<Limit>,
    /// False for a PFC out of service (its buses are then not tied).
    pub in_service: bool,
}

/// A solved power flow in engineering units. Its JSON is rendered from the column lists of
/// [`crate::render::report`].
#[derive(Debug, Clone, PartialEq)]
pub struct PowerFlow {
    /// Case name.
    pub case: String,
    /// Always true for a `PowerFlow` (failed solves are [`crate::SolveError`]s); kept for the JSON contract.
    pub converged: bool,
    /// Newton iterations.
    pub iterations: usize,
    /// Largest mismatch at the solution, pu.
    pub max_mismatch_pu: f64,
    /// Largest mismatch at each iterate, pu, starting with the flat start.
    pub mismatch_history_pu: Vec<f64>,
    /// Buses, in case order.
    pub buses: Vec<BusResult>,
    /// Lines, in case order.
    pub lines: Vec<LineResult>,
    /// PFCs, in case order.
    pub pfcs: Vec<PfcResult>,
    /// DC/DC converters, in case order.
    pub dcdcs: Vec<DcdcResult>,
    /// Every quantity beyond its limit: bus voltages outside `v_min_pu..v_max_pu`, line currents
    /// above `rated_current_ka`, line, PFC converter and DC/DC powers above `rating_mw`.
    pub violations: Vec<Violation>,
    /// DC islands, with their losses and slack power.
    pub islands: Vec<IslandResult>,
    /// Sum of all line losses, series and shunt, pu.
    pub losses_pu: f64,
    /// Sum of all line losses, MW.
    pub losses_mw: f64,
    /// Shunt part of the losses, pu.
    pub shunt_losses_pu: f64,
    /// Shunt part of the losses, MW.
    pub shunt_losses_mw: f64,
}

impl PowerFlow {
    /// The result of bus `id`.
    pub fn bus(&self, id: &str) -> Option<&BusResult> {
        self.buses.iter().find(|b| b.id == id)
    }

    /// The result of line `id`.
    pub fn line(&self, id: &str) -> Option<&LineResult> {
        self.lines.iter().find(|l| l.id == id)
    }

    /// The result of DC/DC converter `id`.
    pub fn dcdc(&self, id: &str) -> Option<&DcdcResult> {
        self.dcdcs.iter().find(|d| d.id == id)
    }

    /// The result of PFC `id`.
    pub fn pfc(&self, id: &str) -> Option<&PfcResult> {
        self.pfcs.iter().find(|p| p.id == id)
    }

    /// Sum of all bus injections, pu. Equals [`Self::losses_pu`] (PFCs are lossless).
    pub fn total_injection_pu(&self) -> f64 {
        self.buses.iter().map(|b| b.p_pu).sum()
    }

    /// The first quantity of the report that is not a finite number, as (element, field).
    pub fn first_non_finite(&self) -> Option<(String, &'static str)> {
        // An absent optional quantity counts as finite; the element is named only when found.
        let opt = |x: Option<f64>| x.unwrap_or(0.0);
        let find = |element: &dyn Fn() -> String, quantities: &[(&'static str, f64)]| {
            quantities
                .iter()
                .find(|(_, x)| !x.is_finite())
                .map(|&(q, _)| (element(), q))
        };
        let named = |kind: &'static str, id: &str| format!("{kind} \"{id}\"");
        for b in &self.buses {
            let q = [
                ("v_pu", b.v_pu),
                ("v_kv", b.v_kv),
                ("p_pu", b.p_pu),
                ("p_mw", b.p_mw),
            ];
            if let Some(r) = find(&|| named("bus", &b.id), &q) {
                return Some(r);
            }
        }
        for l in &self.lines {
            let q = [
                ("p_from_pu", l.p_from_pu),
                ("p_to_pu", l.p_to_pu),
                ("p_from_mw", l.p_from_mw),
                ("p_to_mw", l.p_to_mw),
                ("loss_pu", l.loss_pu),
                ("loss_mw", l.loss_mw),
                ("i_ka", l.i_ka),
                ("loading_percent", opt(l.loading_percent)),
            ];
            if let Some(r) = find(&|| named("line", &l.id), &q) {
                return Some(r);
            }
        }
        for p in &self.pfcs {
            let q = [
                ("n_h", p.n_h),
                ("dv_kv", p.dv_kv),
                ("p_pu", p.p_pu),
                ("p_mw", p.p_mw),
                ("converter_mw", p.converter_mw),
                ("p_target_pu", opt(p.p_target_pu)),
                ("p_line_pu", opt(p.p_line_pu)),
                ("i_line_ka", opt(p.i_line_ka)),
            ];
            if let Some(r) = find(&|| named("pfc", &p.id), &q) {
                return Some(r);
            }
        }
        for d in &self.dcdcs {
            let q = [
                ("ratio", d.ratio),
                ("v_in_kv", d.v_in_kv),
                ("v_out_kv", d.v_out_kv),
                ("p_mw", d.p_mw),
                ("loading_percent", opt(d.loading_percent)),
            ];
            if let Some(r) = find(&|| named("dcdc", &d.id), &q) {
                return Some(r);
            }
        }
        for i in &self.islands {
            let q = [
                ("losses_mw", i.losses_mw),
                ("slack_p_mw", i.slack_p_mw),
                ("dcdc_in_mw", i.dcdc_in_mw),
                ("droop_p_mw", i.droop_p_mw),
            ];
            if let Some(r) = find(&|| format!("island {}", i.island), &q) {
                return Some(r);
            }
        }
        let q = [
            ("losses_pu", self.losses_pu),
            ("losses_mw", self.losses_mw),
            ("shunt_losses_pu", self.shunt_losses_pu),
            ("shunt_losses_mw", self.shunt_losses_mw),
            ("max_mismatch_pu", self.max_mismatch_pu),
        ];
        find(&|| "totals".to_string(), &q)
    }

    /// The report of a converged outcome `out` of `problem` (built from `grid`; set-points
    /// possibly changed since; converters possibly held at limits), with its [`Flows`]: per unit
    /// back to MW, kV and kA by element id. Nothing is computed here but unit conversions.
    pub fn from_flows(grid: &Grid, problem: &Problem, out: &Outcome, f: &Flows) -> PowerFlow {
        let net = problem.network();
        let b = &net.bases;
        let v = &f.v_pu;
        let buses: Vec<BusResult> = grid
            .buses()
            .iter()
            .enumerate()
            .map(|(i, bus)| BusResult {
                id: bus.id.clone(),
                kind: bus.kind.keyword(),
                v_pu: v[i],
                v_kv: v[i] * net.v_base_kv[i],
                p_pu: f.p_pu[i],
                p_mw: b.p_to_mw(f.p_pu[i]),
                island: f.island_of[i],
                in_service: bus.in_service,
            })
            .collect();
        let islands: Vec<IslandResult> = f
            .islands
            .iter()
            .enumerate()
            .map(|(k, i)| IslandResult {
                island: k + 1,
                buses: i.buses,
                base_voltage_kv: net.v_base_kv[i.first_bus.0],
                losses_mw: b.p_to_mw(i.losses_pu),
                slack_p_mw: b.p_to_mw(i.slack_p_pu),
                dcdc_in_mw: b.p_to_mw(i.dcdc_in_pu),
                reference: match (i.slack_buses > 0, i.droop_buses > 0) {
                    (true, false) => IslandReference::Slack,
                    (false, true) => IslandReference::Droop,
                    (true, true) => IslandReference::SlackAndDroop,
                    (false, false) => IslandReference::Dcdc,
                },
                droop_p_mw: b.p_to_mw(i.droop_p_pu),
            })
            .collect();
        let lines: Vec<LineResult> = grid
            .line_ixs()
            .map(|k| {
                let line = grid.line(k);
                let (pf, pt) = (f.line_p_from_pu[k.0], f.line_p_to_pu[k.0]);
                let i_ka = net.current_pu_to_ka(k, f.line_i_pu[k.0]);
                LineResult {
                    id: line.id.clone(),
                    from: line.from.clone(),
                    to: line.to.clone(),
                    p_from_pu: pf,
                    p_to_pu: pt,
                    p_from_mw: b.p_to_mw(pf),
                    p_to_mw: b.p_to_mw(pt),
                    in_service: f.line_active[k.0],
                    loss_pu: pf + pt,
                    loss_mw: b.p_to_mw(pf + pt),
                    i_ka,
                    loading_percent: f.line_loading_percent(grid, net, k),
                }
            })
            .collect();
        let pfcs: Vec<PfcResult> = grid.pfc_ixs().map(|k| pfc_result(grid, problem, f, k)).collect();
        let dcdcs: Vec<DcdcResult> = grid
            .dcdc_ixs()
            .map(|k| dcdc_result(grid, problem, f, k))
            .collect();
        PowerFlow {
            case: grid.name().to_string(),
            converged: out.converged(),
            iterations: out.iterations,
            max_mismatch_pu: out.max_mismatch_pu(),
            mismatch_history_pu: out.mismatch_history.clone(),
            buses,
            lines,
            pfcs,
            dcdcs,
            violations: f.violations.clone(),
            islands,
            losses_pu: f.losses_pu,
            losses_mw: b.p_to_mw(f.losses_pu),
            shunt_losses_pu: f.shunt_losses_pu,
            shunt_losses_mw: b.p_to_mw(f.shunt_losses_pu),
        }
    }
}

/// PFC `k`'s result: its ratio, the power through it and its converter, its target (the
/// problem's, or the case's when it is out of the solve) and what its line carries.
fn pfc_result(grid: &Grid, problem: &Problem, f: &Flows, k: PfcIx) -> PfcResult {
    let net = problem.network();
    let b = &net.bases;
    let pfc = grid.pfc(k);
    let p = &net.pfcs[k.0];
    let (vi, vo) = (f.v_pu[p.input.0], f.v_pu[p.output.0]);
    let controlling = pfc.mode.is_controlling();
    let control = pfc.control.as_ref().filter(|_| controlling);
    let p_target_pu = match (pfc.mode, p.control) {
        (PfcMode::Power { .. }, PuPfcControl::Power { target_pu, .. }) => Some(target_pu),
        (PfcMode::Power { p_target_mw }, _) => Some(b.p_to_pu(p_target_mw)),
        _ => None,
    };
    let i_target_ka = match (pfc.mode, p.control) {
        (PfcMode::Current { .. }, PuPfcControl::Current { target_ka, .. }) => Some(target_ka),
        (PfcMode::Current { i_target_ka }, _) => Some(i_target_ka),
        _ => None,
    };
    let i_line_ka = match (f.pfc_line_i_pu[k.0], grid.pfc_control(k)) {
        (Some(i), Some((line, _))) => Some(net.current_pu_to_ka(line, i)),
        _ => None,
    };
    let limit = f.pfc_limit[k.0];
    PfcResult {
        id: pfc.id.clone(),
        mode: pfc.mode.keyword(),
        input: pfc.input.clone(),
        output: pfc.output.clone(),
        n_h: f.pfc_n_h[k.0],
        dv_kv: (vo - vi) * net.v_base_kv[p.input.0],
        p_pu: f.pfc_p_pu[k.0],
        p_mw: b.p_to_mw(f.pfc_p_pu[k.0]),
        converter_mw: b.p_to_mw(f.pfc_converter_pu[k.0]),
        line: control.map(|c| c.line.clone()),
        at: control.map(|c| c.at.clone()),
        p_target_pu,
        p_line_pu: f.pfc_line_p_pu[k.0],
        i_target_ka,
        i_line_ka,
        target_met: controlling.then_some(limit.is_none()),
        at_limit: limit,
        in_service: grid.pfc_active(k),
    }
}

/// DC/DC converter `k`'s result: its ratio back in kV/kV, its voltages and the power through it.
fn dcdc_result(grid: &Grid, problem: &Problem, f: &Flows, k: DcdcIx) -> DcdcResult {
    let net = problem.network();
    let b = &net.bases;
    let d = grid.dcdc(k);
    let p = &net.dcdcs[k.0];
    let (kv_in, kv_out) = (net.v_base_kv[p.input.0], net.v_base_kv[p.output.0]);
    let p_mw = b.p_to_mw(f.dcdc_p_pu[k.0]);
    let limit = f.dcdc_limit[k.0];
    DcdcResult {
        id: d.id.clone(),
        mode: d.mode.keyword(),
        input: d.input.clone(),
        output: d.output.clone(),
        ratio: (1.0 + f.dcdc_n[k.0]) * kv_out / kv_in,
        v_in_kv: f.v_pu[p.input.0] * kv_in,
        v_out_kv: f.v_pu[p.output.0] * kv_out,
        p_mw,
        p_set_mw: match (d.mode, p.control) {
            (DcdcMode::Power { .. }, PuDcdcControl::Power { p_set_mw, .. }) => Some(p_set_mw),
            (DcdcMode::Power { p_mw }, _) => Some(p_mw),
            (DcdcMode::Fixed, _) => None,
        },
        target_met: matches!(d.mode, DcdcMode::Power { .. }).then_some(limit.is_none()),
        at_limit: limit,
        loading_percent: d.rating_mw.map(|r| p_mw.abs() / r * 100.0),
        in_service: grid.dcdc_active(k),
    }
}
