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
use crate::network::{Network, PfcIx, PuPfcControl};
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
    /// False for a PFC out of service (its buses are then not tied).
    pub in_service: bool,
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
        let bad = |x: f64| !x.is_finite();
        for b in &self.buses {
            for (q, x) in [
                ("v_pu", b.v_pu),
                ("v_kv", b.v_kv),
                ("p_pu", b.p_pu),
                ("p_mw", b.p_mw),
            ] {
                if bad(x) {
                    return Some((format!("bus \"{}\"", b.id), q));
                }
            }
        }
        for l in &self.lines {
            for (q, x) in [
                ("p_from_pu", l.p_from_pu),
                ("p_to_pu", l.p_to_pu),
                ("p_from_mw", l.p_from_mw),
                ("p_to_mw", l.p_to_mw),
                ("loss_pu", l.loss_pu),
                ("loss_mw", l.loss_mw),
                ("i_ka", l.i_ka),
                ("loading_percent", l.loading_percent.unwrap_or(0.0)),
            ] {
                if bad(x) {
                    return Some((format!("line \"{}\"", l.id), q));
                }
            }
        }
        for p in &self.pfcs {
            for (q, x) in [
                ("n_h", p.n_h),
                ("dv_kv", p.dv_kv),
                ("p_pu", p.p_pu),
                ("p_mw", p.p_mw),
                ("converter_mw", p.converter_mw),
                ("p_target_pu", p.p_target_pu.unwrap_or(0.0)),
                ("p_line_pu", p.p_line_pu.unwrap_or(0.0)),
            ] {
                if bad(x) {
                    return Some((format!("pfc \"{}\"", p.id), q));
                }
            }
        }
        for (q, x) in [
            ("losses_pu", self.losses_pu),
            ("losses_mw", self.losses_mw),
            ("shunt_losses_pu", self.shunt_losses_pu),
            ("shunt_losses_mw", self.shunt_losses_mw),
            ("max_mismatch_pu", self.max_mismatch_pu),
        ] {
            if bad(x) {
                return Some(("totals".to_string(), q));
            }
        }
        None
    }

    /// Builds the report of a converged outcome of `grid`'s own network and layout.
    pub(crate) fn from_outcome(grid: &Grid, net: &Network, layout: &Layout, out: &Outcome) -> PowerFlow {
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
        let buses = grid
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
        let lines = grid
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
        let pfcs = grid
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
                let (line, at, target, achieved) = match (p.control, &pfc.control) {
                    (
                        PuPfcControl::Power {
                            line, at, target_pu, ..
                        },
                        Some(c),
                    ) => {
                        let l = &net.lines[line.0];
                        let o = if l.from == at { l.to } else { l.from };
                        let achieved = -l.p_into(v[at.0], v[o.0]);
                        (
                            Some(c.line.clone()),
                            Some(c.at.clone()),
                            Some(target_pu),
                            Some(achieved),
                        )
                    }
                    _ => (None, None, None, None),
                };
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
                    loading_percent: d.rating_mw.map(|r| p_mw.abs() / r * 100.0),
                    in_service: grid.dcdc_active(d),
                }
            })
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
            islands,
            losses_pu,
            losses_mw: b.p_to_mw(losses_pu),
            shunt_losses_pu,
            shunt_losses_mw: b.p_to_mw(shunt_losses_pu),
        }
    }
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
                Divergence::Ratio { pfc, value } => format!(
                    "n_h of pfc \"{}\" became {value:e} (1 + n_h must be positive)",
                    grid.pfcs()[pfc.0].id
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
                target_pu: match p.mode {
                    PfcMode::Power { p_target_mw } => grid.bases().p_to_pu(p_target_mw),
                    _ => f64::NAN,
                },
                n_h: out.n_h[pfc.0],
                n_h_max: p.n_h_max,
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
    let problem = Problem::from_network(Network::from_grid(grid));
    let net = problem.network();
    let out = problem.solve(options);
    let error = solve_error(grid, net, problem.layout(), &out).or_else(|| {
        let pf = PowerFlow::from_outcome(grid, net, problem.layout(), &out);
        pf.first_non_finite()
            .map(|(element, quantity)| SolveError::NonFiniteResult { element, quantity })
    });
    match error {
        None => Ok(PowerFlow::from_outcome(grid, net, problem.layout(), &out)),
        Some(error) => Err(Box::new(SolveFailure {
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
        })),
    }
}

impl Grid {
    /// Solves this grid; see [`solve`].
    pub fn solve(&self, options: &SolveOptions) -> Result<PowerFlow, SolveError> {
        solve(self, options)
    }
}
