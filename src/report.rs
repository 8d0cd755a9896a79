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

use serde::Serialize;

use crate::error::SolveError;
use crate::model::{Grid, PfcMode};
use crate::network::{BusIx, Network, PfcIx, PuPfcControl};
use crate::pfc::{Equation, Layout, Unknown};
use crate::solver::{Divergence, Outcome, Problem, SolveOptions, Termination};

/// One bus's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BusResult {
    /// Bus id.
    pub id: String,
    /// `slack` | `p` | `droop`.
    #[serde(rename = "type")]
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

/// One DC island: buses joined by lines and PFCs (DC/DC converters join islands).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IslandResult {
    /// Island number, from 1, in order of the first bus.
    pub island: usize,
    /// Buses in service in it.
    pub buses: usize,
    /// Voltage base of its first bus, kV.
    pub base_voltage_kv: f64,
    /// Line losses in it, MW.
    pub losses_mw: f64,
    /// Power its slack buses inject, MW.
    pub slack_p_mw: f64,
    /// Power that DC/DC converters bring into it, MW.
    pub dcdc_in_mw: f64,
}

/// One DC/DC converter's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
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
    pub at_limit: Option<&'static str>,
    /// `|p_mw| / rating_mw · 100`, when rated.
    pub loading_percent: Option<f64>,
    /// False for a converter out of service.
    pub in_service: bool,
}

/// One line's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize)]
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
    pub at_limit: Option<&'static str>,
    /// False for a PFC out of service (its buses are then not tied).
    pub in_service: bool,
}

/// A quantity beyond its limit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Violation {
    /// `bus`, `line`, `pfc` or `dcdc`.
    pub element: &'static str,
    /// Its id.
    pub id: String,
    /// `v_pu`, `i_ka` (per circuit, against `rated_current_ka`), `p_mw` (against `rating_mw`) or
    /// `converter_mw`.
    pub quantity: &'static str,
    /// The value.
    pub value: f64,
    /// The limit it passes.
    pub limit: f64,
}

/// A solved power flow in engineering units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PowerFlow {
    /// Case name.
    pub case: String,
    /// Always true for a `PowerFlow` (failed solves are [`SolveError`]s); kept for the JSON contract.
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

    /// The report of an outcome of `problem`, built from `grid` (with `Network::from_grid`, set-points
    /// possibly changed in place since): a typed error for a failed outcome or a non-finite
    /// number, the results by element id otherwise. For studies that drive a [`Problem`] and a
    /// [`crate::Workspace`] themselves (time series, sweeps); limits are not held here.
    pub fn from_problem(grid: &Grid, problem: &Problem, out: &Outcome) -> Result<PowerFlow, SolveError> {
        let (net, layout) = (problem.network(), problem.layout());
        if net.n_bus() != grid.buses().len()
            || net.lines.len() != grid.lines().len()
            || out.v_pu.len() != net.n_bus()
        {
            return Err(SolveError::NonFiniteResult {
                element: "the problem (not built from this grid)".to_string(),
                quantity: "v_pu",
            });
        }
        if let Some(e) = solve_error(grid, net, layout, out) {
            return Err(e);
        }
        let pf = Self::from_outcome_held(grid, net, layout, out, &[]);
        match pf.first_non_finite() {
            Some((element, quantity)) => Err(SolveError::NonFiniteResult { element, quantity }),
            None => Ok(pf),
        }
    }

    /// As `from_outcome`, with the converters that limits hold (by converter index).
    pub(crate) fn from_outcome_held(
        grid: &Grid,
        net: &Network,
        layout: &Layout,
        out: &Outcome,
        held: &[Option<&'static str>],
    ) -> PowerFlow {
        let b = &net.bases;
        let v = &out.v_pu;
        let n = net.n_bus();
        // Power each bus pushes into the lines: P_calc = V · (G·V) (eq. 7), branch form.
        let (mut cur, mut size) = (vec![0.0; n], vec![0.0; n]);
        net.g.current_into(v, &mut cur, &mut size);
        let p_calc: Vec<f64> = (0..n).map(|i| v[i] * cur[i]).collect();
        // External injections: scheduled, except the slack of a group, which balances it.
        let mut p_ext: Vec<f64> = (0..n).map(|i| net.buses[i].scheduled(v[i]).0).collect();
        for (gi, g) in layout.groups.iter().enumerate() {
            if g.fixed_v_pu.is_some() {
                let r = g.root.0;
                let members = layout.members(gi);
                p_ext[r] = members.iter().map(|m| p_calc[m.0]).sum::<f64>()
                    - members
                        .iter()
                        .filter(|m| m.0 != r)
                        .map(|m| p_ext[m.0])
                        .sum::<f64>();
            }
        }
        // Power each bus receives from its PFCs, summed over the subtree hanging below it: what
        // flows through the tie to its parent (children after parents in `order`, so reversed).
        let mut through: Vec<f64> = (0..n).map(|c| p_calc[c] - p_ext[c]).collect();
        for &c in layout.order.iter().rev() {
            if let Some(t) = layout.parent[c.0] {
                through[t.parent.0] += through[c.0];
            }
        }
        // Islands: buses joined by lines and PFCs in the solve, numbered in order of their first bus.
        let island_of = islands(grid, net);
        let n_islands = island_of.iter().flatten().max().map_or(0, |&k| k);
        let mut islands: Vec<IslandResult> = (1..=n_islands)
            .map(|k| IslandResult {
                island: k,
                buses: 0,
                base_voltage_kv: 0.0,
                losses_mw: 0.0,
                slack_p_mw: 0.0,
                dcdc_in_mw: 0.0,
            })
            .collect();
        let buses: Vec<BusResult> = grid
            .buses()
            .iter()
            .enumerate()
            .map(|(i, bus)| {
                if let Some(k) = island_of[i] {
                    let isl = &mut islands[k - 1];
                    if isl.buses == 0 {
                        isl.base_voltage_kv = net.v_base_kv[i];
                    }
                    isl.buses += 1;
                    if matches!(bus.kind, crate::model::BusKind::Slack { .. }) {
                        isl.slack_p_mw += b.p_to_mw(p_ext[i]);
                    }
                }
                BusResult {
                    id: bus.id.clone(),
                    kind: bus.kind.keyword(),
                    v_pu: v[i],
                    v_kv: v[i] * net.v_base_kv[i],
                    p_pu: p_ext[i],
                    p_mw: b.p_to_mw(p_ext[i]),
                    island: island_of[i],
                    in_service: bus.in_service,
                }
            })
            .collect();
        let mut losses_pu = 0.0;
        let mut shunt_losses_pu = 0.0;
        let lines: Vec<LineResult> = grid
            .lines()
            .iter()
            .zip(&net.lines)
            .map(|(line, l)| {
                let (vf, vt) = (v[l.from.0], v[l.to.0]);
                let (pf, pt) = (l.p_into(vf, vt), l.p_into(vt, vf));
                losses_pu += pf + pt;
                shunt_losses_pu += 0.5 * l.g_shunt_pu * (vf * vf + vt * vt);
                if let Some(k) = island_of[l.from.0] {
                    islands[k - 1].losses_mw += b.p_to_mw(pf + pt);
                }
                // Current on the line's own voltage base: I_base = S_base / V_base.
                let i_base_ka = b.power_mw / net.v_base_kv[l.from.0];
                let i_ka = (vf - vt) * l.g_series_pu / f64::from(l.circuits) * i_base_ka;
                LineResult {
                    id: line.id.clone(),
                    from: line.from.clone(),
                    to: line.to.clone(),
                    p_from_pu: pf,
                    p_to_pu: pt,
                    p_from_mw: b.p_to_mw(pf),
                    p_to_mw: b.p_to_mw(pt),
                    in_service: grid.line_active(line),
                    loss_pu: pf + pt,
                    loss_mw: b.p_to_mw(pf + pt),
                    i_ka,
                    loading_percent: line.rated_current_ka.map(|r| i_ka.abs() / r * 100.0),
                }
            })
            .collect();
        let pfcs: Vec<PfcResult> = grid
            .pfcs()
            .iter()
            .zip(&net.pfcs)
            .enumerate()
            .map(|(e, (pfc, p))| {
                let (vi, vo) = (v[p.input.0], v[p.output.0]);
                let nh = out.n_h[e];
                // Device power input → output: what the side away from the group root draws.
                let far = layout.far_terminal(net, PfcIx(e));
                let p_in_to_out = if p.control == PuPfcControl::Out {
                    0.0
                } else if far == p.output {
                    through[p.output.0]
                } else {
                    -through[p.input.0]
                };
                let p_through = -p_in_to_out;
                let converter_pu = (nh / (1.0 + nh) * p_in_to_out).abs();
                // The controlled line, as the case gives it (a PFC held at a limit is solved with a
                // fixed ratio; its target stays the case's).
                let controlled = pfc.control.as_ref().filter(|_| pfc.mode.is_controlling());
                let (line, at, target, achieved, i_target, i_achieved) = match (pfc.mode, controlled) {
                    (mode, Some(c)) => {
                        let li = grid.line_index(&c.line).unwrap_or(0);
                        let l = &net.lines[li];
                        let at = BusIx(grid.bus_index(&c.at).unwrap_or(0));
                        let o = if l.from == at { l.to } else { l.from };
                        let achieved = -l.p_into(v[at.0], v[o.0]);
                        let i_base_ka = b.power_mw / net.v_base_kv[l.from.0];
                        let i_into_at =
                            (v[o.0] - v[at.0]) * l.g_series_pu / f64::from(l.circuits) * i_base_ka;
                        let (p_t, i_t, i_a) = match mode {
                            PfcMode::Power { p_target_mw } => (Some(b.p_to_pu(p_target_mw)), None, None),
                            PfcMode::Current { i_target_ka } => (None, Some(i_target_ka), Some(i_into_at)),
                            _ => (None, None, None),
                        };
                        (
                            Some(c.line.clone()),
                            Some(c.at.clone()),
                            p_t,
                            Some(achieved),
                            i_t,
                            i_a,
                        )
                    }
                    _ => (None, None, None, None, None, None),
                };
                let held_at = held.get(e).copied().flatten();
                PfcResult {
                    id: pfc.id.clone(),
                    mode: pfc.mode.keyword(),
                    input: pfc.input.clone(),
                    output: pfc.output.clone(),
                    n_h: nh,
                    dv_kv: (vo - vi) * net.v_base_kv[p.input.0],
                    p_pu: p_through,
                    p_mw: b.p_to_mw(p_through),
                    converter_mw: b.p_to_mw(converter_pu),
                    line,
                    at,
                    p_target_pu: target,
                    p_line_pu: achieved,
                    i_target_ka: i_target,
                    i_line_ka: i_achieved,
                    target_met: pfc.mode.is_controlling().then_some(held_at.is_none()),
                    at_limit: held_at,
                    in_service: grid.pfc_active(pfc),
                }
            })
            .collect();
        // DC/DC converters: power input → output as for PFCs; ratio back in kV/kV.
        let dcdcs: Vec<DcdcResult> = grid
            .dcdcs()
            .iter()
            .enumerate()
            .map(|(k, d)| {
                let e = net.n_pfc + k;
                let p = &net.pfcs[e];
                let far = layout.far_terminal(net, PfcIx(e));
                let p_in_to_out = if p.control == PuPfcControl::Out {
                    0.0
                } else if far == p.output {
                    through[p.output.0]
                } else {
                    -through[p.input.0]
                };
                let (kv_in, kv_out) = (net.v_base_kv[p.input.0], net.v_base_kv[p.output.0]);
                let p_mw = b.p_to_mw(p_in_to_out);
                if let Some(i) = island_of[p.input.0] {
                    islands[i - 1].dcdc_in_mw -= p_mw;
                }
                if let Some(i) = island_of[p.output.0] {
                    islands[i - 1].dcdc_in_mw += p_mw;
                }
                DcdcResult {
                    id: d.id.clone(),
                    mode: d.mode.keyword(),
                    input: d.input.clone(),
                    output: d.output.clone(),
                    ratio: (1.0 + out.n_h[e]) * kv_out / kv_in,
                    v_in_kv: v[p.input.0] * kv_in,
                    v_out_kv: v[p.output.0] * kv_out,
                    p_mw,
                    p_set_mw: match d.mode {
                        crate::model::DcdcMode::Power { p_mw } => Some(p_mw),
                        crate::model::DcdcMode::Fixed => None,
                    },
                    target_met: matches!(d.mode, crate::model::DcdcMode::Power { .. })
                        .then_some(held.get(e).copied().flatten().is_none()),
                    at_limit: held.get(e).copied().flatten(),
                    loading_percent: d.rating_mw.map(|r| p_mw.abs() / r * 100.0),
                    in_service: grid.dcdc_active(d),
                }
            })
            .collect();
        let violations = violations(grid, &buses, &lines, &pfcs, &dcdcs);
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
            violations,
            islands,
            losses_pu,
            losses_mw: b.p_to_mw(losses_pu),
            shunt_losses_pu,
            shunt_losses_mw: b.p_to_mw(shunt_losses_pu),
        }
    }
}

/// Every quantity beyond its limit, in element order.
fn violations(
    grid: &Grid,
    buses: &[BusResult],
    lines: &[LineResult],
    pfcs: &[PfcResult],
    dcdcs: &[DcdcResult],
) -> Vec<Violation> {
    let mut out = Vec::new();
    let mut add = |element, id: &str, quantity, value: f64, limit: f64| {
        out.push(Violation {
            element,
            id: id.to_string(),
            quantity,
            value,
            limit,
        })
    };
    for (k, b) in buses.iter().enumerate().filter(|(_, b)| b.in_service) {
        let (lo, hi) = grid.bus_voltage_limits(k);
        if b.v_pu < lo {
            add("bus", &b.id, "v_pu", b.v_pu, lo);
        } else if b.v_pu > hi {
            add("bus", &b.id, "v_pu", b.v_pu, hi);
        }
    }
    for (line, l) in grid.lines().iter().zip(lines).filter(|(_, l)| l.in_service) {
        if let Some(r) = line.rated_current_ka {
            if l.i_ka.abs() > r {
                add("line", &l.id, "i_ka", l.i_ka.abs(), r);
            }
        }
        if let Some(r) = line.rating_mw {
            let p = l.p_from_mw.abs().max(l.p_to_mw.abs());
            if p > r {
                add("line", &l.id, "p_mw", p, r);
            }
        }
    }
    for (pfc, p) in grid.pfcs().iter().zip(pfcs).filter(|(_, p)| p.in_service) {
        if let Some(r) = pfc.rating_mw {
            // A PFC held at its rating sits at it (to the solver's precision): not a violation.
            if p.converter_mw > r * (1.0 + 1e-6) {
                add("pfc", &p.id, "converter_mw", p.converter_mw, r);
            }
        }
    }
    for (dcdc, d) in grid.dcdcs().iter().zip(dcdcs).filter(|(_, d)| d.in_service) {
        if let Some(r) = dcdc.rating_mw {
            if d.p_mw.abs() > r {
                add("dcdc", &d.id, "p_mw", d.p_mw.abs(), r);
            }
        }
    }
    out
}

/// The island of every bus in service: components of the lines and PFCs in the solve, numbered
/// from 1 in order of their first bus.
fn islands(grid: &Grid, net: &Network) -> Vec<Option<usize>> {
    let n = net.n_bus();
    let mut up: Vec<usize> = (0..n).collect();
    fn find(up: &mut [usize], mut a: usize) -> usize {
        while up[a] != a {
            up[a] = up[up[a]];
            a = up[a];
        }
        a
    }
    let ends = grid
        .lines()
        .iter()
        .zip(&net.lines)
        .filter(|(l, _)| grid.line_active(l))
        .map(|(_, l)| (l.from.0, l.to.0))
        .chain(
            net.pfcs[..net.n_pfc]
                .iter()
                .filter(|p| p.control != PuPfcControl::Out)
                .map(|p| (p.input.0, p.output.0)),
        );
    for (a, b) in ends {
        let (ra, rb) = (find(&mut up, a), find(&mut up, b));
        up[ra] = rb;
    }
    let mut number = vec![0usize; n];
    let mut next = 0;
    (0..n)
        .map(|b| {
            if !grid.buses()[b].in_service {
                return None;
            }
            let r = find(&mut up, b);
            if number[r] == 0 {
                next += 1;
                number[r] = next;
            }
            Some(number[r])
        })
        .collect()
}

/// Describes a Jacobian column by element id.
fn describe_unknown(grid: &Grid, layout: &Layout, column: usize) -> String {
    match layout.unknowns.get(column) {
        Some(Unknown::Voltage(b)) => format!("voltage of bus \"{}\"", grid.buses()[b.0].id),
        Some(Unknown::Ratio(e)) if e.0 < grid.pfcs().len() => {
            format!("n_h of pfc \"{}\"", grid.pfcs()[e.0].id)
        }
        Some(Unknown::Ratio(e)) => format!("ratio of dcdc \"{}\"", grid.dcdcs()[e.0 - grid.pfcs().len()].id),
        None => format!("column {column}"),
    }
}

/// Turns a failed outcome into a [`SolveError`] naming elements by id.
pub(crate) fn solve_error(grid: &Grid, net: &Network, layout: &Layout, out: &Outcome) -> Option<SolveError> {
    let max_mismatch_pu = out.max_mismatch_pu();
    Some(match &out.termination {
        Termination::Converged => return None,
        Termination::MaxIterations => SolveError::NotConverged {
            iterations: out.iterations,
            max_mismatch_pu,
        },
        Termination::Diverged { reason } => {
            // The mismatch before the failing step: the last finite one.
            let max_mismatch_pu = out
                .mismatch_history
                .iter()
                .rev()
                .copied()
                .find(|m| m.is_finite())
                .unwrap_or(max_mismatch_pu);
            let reason = match *reason {
                Divergence::NonFiniteMismatch => "the mismatch is not finite".to_string(),
                Divergence::Voltage { bus, value } => {
                    format!("voltage of bus \"{}\" became {value:e}", grid.buses()[bus.0].id)
                }
                Divergence::Ratio { pfc, value } if pfc.0 < grid.pfcs().len() => format!(
                    "n_h of pfc \"{}\" became {value:e} (1 + n_h must be positive)",
                    grid.pfcs()[pfc.0].id
                ),
                // A DC/DC converter's unknown is 1 + n = ratio · V_base,in / V_base,out.
                Divergence::Ratio { pfc, value } => format!(
                    "the ratio of dcdc \"{}\" left the positive numbers (1 + n = {:e})",
                    grid.dcdcs()[pfc.0 - grid.pfcs().len()].id,
                    1.0 + value
                ),
                Divergence::NoDescent => {
                    "no step along the Newton direction (down to 1/4096 of it) reduces the mismatch"
                        .to_string()
                }
            };
            SolveError::Diverged {
                iteration: out.iterations,
                max_mismatch_pu,
                reason,
            }
        }
        Termination::SingularJacobian { column } => SolveError::SingularJacobian {
            iteration: out.iterations,
            unknown: describe_unknown(grid, layout, *column),
            max_mismatch_pu,
        },
        Termination::IllConditioned { line, floor_pu, .. } => {
            let (element, r_pu) = match line {
                Some(l) => (
                    format!("line \"{}\"", grid.lines()[l.0].id),
                    1.0 / net.lines[l.0].g_series_pu,
                ),
                None => ("an equation".to_string(), f64::NAN),
            };
            SolveError::IllConditioned {
                iterations: out.iterations,
                element,
                r_pu,
                floor_pu: *floor_pu,
                max_mismatch_pu,
            }
        }
        Termination::TargetOutOfReach { pfc } if pfc.0 >= grid.pfcs().len() => {
            let d = &grid.dcdcs()[pfc.0 - grid.pfcs().len()];
            let k = net.v_base_kv[net.pfcs[pfc.0].output.0] / net.v_base_kv[net.pfcs[pfc.0].input.0];
            SolveError::DcdcOutOfReach {
                iterations: out.iterations,
                dcdc: d.id.clone(),
                p_mw: match d.mode {
                    crate::model::DcdcMode::Power { p_mw } => p_mw,
                    crate::model::DcdcMode::Fixed => f64::NAN,
                },
                ratio: (1.0 + out.n_h[pfc.0]) * k,
                ratio_min: d.ratio_min,
                ratio_max: d.ratio_max,
            }
        }
        Termination::TargetOutOfReach { pfc } => {
            let p = &grid.pfcs()[pfc.0];
            SolveError::TargetOutOfReach {
                iterations: out.iterations,
                pfc: p.id.clone(),
                line: p.control.as_ref().map(|c| c.line.clone()).unwrap_or_default(),
                target_pu: match (p.mode, &net.pfcs[pfc.0].control) {
                    (PfcMode::Power { p_target_mw }, _) => grid.bases().p_to_pu(p_target_mw),
                    (_, PuPfcControl::Current { target_pu, .. }) => *target_pu,
                    _ => f64::NAN,
                },
                n_h: out.n_h[pfc.0],
                n_h_max: p.n_h_max,
                current: matches!(p.mode, PfcMode::Current { .. }),
                reachable: None,
            }
        }
    })
}

/// Solves a validated grid: per-unit conversion, Newton–Raphson, report.
///
/// ```
/// let grid = hvdcflow::parse_case(include_str!("../data/cigre_dcs3.toml"), "cigre_dcs3.toml").unwrap();
/// let pf = hvdcflow::solve(&grid, &hvdcflow::SolveOptions::default()).unwrap();
/// let line = pf.line("B1-B4s").unwrap();
/// assert!((-line.p_to_pu - 0.5).abs() < 1e-9); // 0.5 pu received at Bb-B4s (Table III)
/// ```
pub fn solve(grid: &Grid, options: &SolveOptions) -> Result<PowerFlow, SolveError> {
    solve_diagnosed(grid, options).map_err(|f| f.error)
}

/// A bus voltage of the last iterate of a failed solve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BusIterate {
    /// Bus id.
    pub id: String,
    /// Voltage, pu.
    pub v_pu: f64,
}

/// A PFC ratio of the last iterate of a failed solve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PfcIterate {
    /// PFC id.
    pub id: String,
    /// Ratio `n_H`.
    pub n_h: f64,
}

/// What a failed solve leaves behind, by element id: the error, the last iterate, the mismatch
/// history and the equation that was worst.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolveFailure {
    /// The typed error.
    #[serde(skip)]
    pub error: SolveError,
    /// Its message.
    pub message: String,
    /// Newton iterations performed.
    pub iterations: usize,
    /// Largest mismatch at each iterate, pu, starting with the initial guess.
    pub mismatch_history_pu: Vec<f64>,
    /// The equation with the largest mismatch at the last iterate, e.g. `power balance at bus
    /// "Bb-B4"` or `power target of pfc "SPDC-1"`.
    pub worst_equation: Option<String>,
    /// Bus voltages at the last iterate.
    pub last_iterate_buses: Vec<BusIterate>,
    /// PFC ratios at the last iterate.
    pub last_iterate_pfcs: Vec<PfcIterate>,
}

/// Describes an equation (Jacobian row) by element id.
fn describe_equation(grid: &Grid, layout: &Layout, row: usize) -> Option<String> {
    Some(match layout.equations.get(row)? {
        Equation::Balance(g) => {
            let members = layout.members(*g);
            let ids: Vec<&str> = members.iter().map(|b| grid.buses()[b.0].id.as_str()).collect();
            if ids.len() == 1 {
                format!("power balance at bus \"{}\"", ids[0])
            } else {
                format!("power balance of the PFC-tied buses [{}]", ids.join(", "))
            }
        }
        Equation::Control(e) => format!("power target of pfc \"{}\"", grid.pfcs()[e.0].id),
        Equation::Throughput(e) => format!(
            "power set-point of dcdc \"{}\"",
            grid.dcdcs()[e.0 - grid.pfcs().len()].id
        ),
    })
}

/// As [`solve`], but a failure keeps the last iterate, the mismatch history and the worst
/// equation ([`SolveFailure`]), for diagnostics such as the CLI's JSON document on exit 3.
pub fn solve_diagnosed(grid: &Grid, options: &SolveOptions) -> Result<PowerFlow, Box<SolveFailure>> {
    // The case as given; solved first, and the base of the re-solves when a limit binds.
    let first = Problem::from_network(Network::from_grid(grid));
    let base = first.network();
    // Converters held at a limit: (which limit, the ratio n they are held at).
    let mut held: Vec<Option<(&'static str, f64)>> = vec![None; base.pfcs.len()];
    let max_rounds = 3 * base.pfcs.len() + 8;
    let mut round = 0;
    loop {
        round += 1;
        let rebuilt;
        let problem = if held.iter().all(Option::is_none) {
            &first
        } else {
            rebuilt = Problem::from_network(held_network(base, &held));
            &rebuilt
        };
        let net = problem.network();
        let out = problem.solve(options);
        let kinds: Vec<Option<&'static str>> = held.iter().map(|h| h.map(|(k, _)| k)).collect();
        // A target beyond a ratio limit: hold the converter at that limit and solve again.
        if let Termination::TargetOutOfReach { pfc } = out.termination {
            let e = pfc.0;
            let p = &base.pfcs[e];
            let n = out.n_h[e];
            let (kind, at) = if n > p.n_h_max {
                (if e < base.n_pfc { "n_h_max" } else { "ratio_max" }, p.n_h_max)
            } else {
                (if e < base.n_pfc { "n_h_min" } else { "ratio_min" }, p.n_h_min)
            };
            if options.strict_limits || held[e].is_some() || round > max_rounds {
                let mut error =
                    solve_error(grid, net, problem.layout(), &out).unwrap_or(SolveError::NotConverged {
                        iterations: out.iterations,
                        max_mismatch_pu: out.max_mismatch_pu(),
                    });
                if let SolveError::TargetOutOfReach { reachable, .. } = &mut error {
                    *reachable = reachable_at(grid, base, &held, e, at, options);
                }
                return Err(failure(grid, problem, &out, error));
            }
            held[e] = Some((kind, at));
            continue;
        }
        if let Some(error) = solve_error(grid, net, problem.layout(), &out) {
            return Err(failure(grid, problem, &out, error));
        }
        let pf = PowerFlow::from_outcome_held(grid, net, problem.layout(), &out, &kinds);
        if let Some((element, quantity)) = pf.first_non_finite() {
            return Err(failure(
                grid,
                problem,
                &out,
                SolveError::NonFiniteResult { element, quantity },
            ));
        }
        // A PFC converter above its rating: hold it at the rating (its converter power is about
        // proportional to n), refined by a few solves.
        let mut again = false;
        for (e, (pfc, r)) in grid.pfcs().iter().zip(&pf.pfcs).enumerate() {
            let (Some(rating), true) = (pfc.rating_mw, pfc.mode.is_controlling() && r.in_service) else {
                continue;
            };
            let held_at_rating = matches!(held[e], Some(("rating", _)));
            let off = (r.converter_mw - rating).abs() > 1e-9 * rating;
            if (r.converter_mw > rating && held[e].is_none()) || (held_at_rating && off) {
                if options.strict_limits {
                    let error = SolveError::RatingExceeded {
                        pfc: pfc.id.clone(),
                        converter_mw: r.converter_mw,
                        rating_mw: rating,
                    };
                    return Err(failure(grid, problem, &out, error));
                }
                if round <= max_rounds && r.converter_mw > 0.0 {
                    held[e] = Some(("rating", r.n_h * rating / r.converter_mw));
                    again = true;
                }
            }
        }
        if !again {
            return Ok(pf);
        }
    }
}

/// `base` with every converter that a limit holds solved at its held ratio (fixed mode).
fn held_network(base: &Network, held: &[Option<(&'static str, f64)>]) -> Network {
    let mut net = base.clone();
    for (p, h) in net.pfcs.iter_mut().zip(held) {
        if let Some((_, n_h)) = *h {
            p.control = PuPfcControl::Fixed { n_h };
        }
    }
    net
}

/// The state a PFC in power or current mode reaches held at a ratio limit: `(n, what the line
/// carries)`, for the message of a target out of reach.
fn reachable_at(
    grid: &Grid,
    base: &Network,
    held: &[Option<(&'static str, f64)>],
    e: usize,
    n_h: f64,
    options: &SolveOptions,
) -> Option<(f64, f64)> {
    let (PuPfcControl::Power { line, at, .. } | PuPfcControl::Current { line, at, .. }) =
        base.pfcs[e].control
    else {
        return None;
    };
    let mut net = held_network(base, held);
    let current = matches!(base.pfcs[e].control, PuPfcControl::Current { .. });
    net.pfcs[e].control = PuPfcControl::Fixed { n_h };
    let problem = Problem::from_network(net);
    let out = problem.solve(options);
    if !out.converged() || solve_error(grid, problem.network(), problem.layout(), &out).is_some() {
        return None;
    }
    let l = &problem.network().lines[line.0];
    let o = if l.from == at { l.to } else { l.from };
    let (va, vo) = (out.v_pu[at.0], out.v_pu[o.0]);
    Some((
        n_h,
        if current {
            (vo - va) * l.g_series_pu
        } else {
            -l.p_into(va, vo)
        },
    ))
}

/// A [`SolveFailure`] from a failed outcome.
fn failure(grid: &Grid, problem: &Problem, out: &Outcome, error: SolveError) -> Box<SolveFailure> {
    Box::new(SolveFailure {
        message: error.to_string(),
        error,
        iterations: out.iterations,
        mismatch_history_pu: out.mismatch_history.clone(),
        worst_equation: out
            .worst_row
            .and_then(|r| describe_equation(grid, problem.layout(), r)),
        last_iterate_buses: grid
            .buses()
            .iter()
            .zip(&out.v_pu)
            .map(|(b, &v_pu)| BusIterate {
                id: b.id.clone(),
                v_pu,
            })
            .collect(),
        last_iterate_pfcs: grid
            .pfcs()
            .iter()
            .zip(&out.n_h)
            .map(|(p, &n_h)| PfcIterate {
                id: p.id.clone(),
                n_h,
            })
            .collect(),
    })
}

impl Grid {
    /// Solves this grid; see [`solve`].
    pub fn solve(&self, options: &SolveOptions) -> Result<PowerFlow, SolveError> {
        solve(self, options)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: a DC/DC converter's ratio leaving the domain was described through the PFC
    /// list and panicked (index out of bounds); the property tests found it on mutated CIGRE B4
    /// cases. The message must name the converter.
    #[test]
    fn a_dcdc_ratio_divergence_names_the_converter() {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/cigre_b4.toml"))
            .expect("shipped case");
        let grid = crate::parse_case(&text, "cigre_b4.toml").expect("valid");
        let problem = Problem::from_network(Network::from_grid(&grid));
        let mut out = problem.solve(&SolveOptions::default());
        let e = grid.pfcs().len() + 1; // the second DC/DC converter, Cd-E1
        out.termination = Termination::Diverged {
            reason: Divergence::Ratio {
                pfc: PfcIx(e),
                value: -1.5,
            },
        };
        let err = solve_error(&grid, problem.network(), problem.layout(), &out).expect("a failure");
        let msg = err.to_string();
        assert!(msg.contains("dcdc \"Cd-E1\""), "{msg}");
        out.termination = Termination::SingularJacobian {
            column: problem.dim() - 1,
        };
        let msg = solve_error(&grid, problem.network(), problem.layout(), &out)
            .expect("a failure")
            .to_string();
        assert!(msg.contains("ratio of dcdc"), "{msg}");
    }
}
