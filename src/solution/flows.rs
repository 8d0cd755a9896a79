//! [`Flows`]: the one post-processing of a solved problem, in per unit. Every output — the report,
//! the time series, the sweep, the contingency screen, place — reads it; nothing else computes a
//! device power, a line current or a violation.
//!
//! Sign conventions (as pandapower): a bus's `p` is its net injection into the DC grid (+ =
//! generation); a line's `p_from` is the power flowing from its `from` bus into the line, `p_to`
//! from its `to` bus, so `loss = p_from + p_to`; a line's current is the series current of all
//! circuits from `from` to `to`; a PFC's `p` is the power through it from its output (series)
//! terminal to its input (shunt) terminal; a DC/DC converter's `p` flows input → output.

use crate::equations::laws::converter_power;
use crate::equations::Injections;
use crate::graph::components;
use crate::model::ids::{BusIx, Converter, DcdcIx, LineIx, PfcIx};
use crate::model::{BusKind, Grid, Limit};
use crate::network::{Network, PuPfcControl, Tying};
use crate::solution::violations::{violations, Violation};
use crate::solve::{Outcome, Problem};

/// One DC island in per unit: buses joined by lines and PFCs (a DC/DC converter links two).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IslandFlows {
    /// Buses in service in it.
    pub buses: usize,
    /// Its first bus (case order).
    pub first_bus: BusIx,
    /// Line losses in it, pu.
    pub losses_pu: f64,
    /// Power its slack buses inject, pu (0 without one).
    pub slack_p_pu: f64,
    /// Power that DC/DC converters bring into it, pu.
    pub dcdc_in_pu: f64,
    /// Slack buses in service in it.
    pub slack_buses: usize,
    /// Droop buses in service in it.
    pub droop_buses: usize,
    /// Power its droop buses inject, pu (0 without one).
    pub droop_p_pu: f64,
}

/// The per-unit state of a solved problem: voltages, injections, line flows, power through each
/// converter, ratios, converter power, islands, the limits that hold converters, and violations.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Flows {
    /// Bus voltages, pu.
    pub v_pu: Vec<f64>,
    /// Bus net injections into the grid, pu (a slack's balances its group).
    pub p_pu: Vec<f64>,
    /// Power from each line's `from` bus into it, pu.
    pub line_p_from_pu: Vec<f64>,
    /// Power from each line's `to` bus into it, pu.
    pub line_p_to_pu: Vec<f64>,
    /// Series current of each line, all circuits, `from` → `to`, pu of its current base.
    pub line_i_pu: Vec<f64>,
    /// Each line's shunt loss `g_sh/2 · (V_from² + V_to²)`, pu.
    pub line_shunt_loss_pu: Vec<f64>,
    /// Whether each line is in the solve.
    pub line_active: Vec<bool>,
    /// PFC ratios `n_H`.
    pub pfc_n_h: Vec<f64>,
    /// Power through each PFC, output → input, pu.
    pub pfc_p_pu: Vec<f64>,
    /// Power each PFC's own converter handles, `|ΔV·I|`, pu.
    pub pfc_converter_pu: Vec<f64>,
    /// For a PFC in power or current mode: the power out of its controlled line into its `at` end, pu.
    pub pfc_line_p_pu: Vec<Option<f64>>,
    /// For a PFC in current mode: the series current of its line into `at`, all circuits, pu.
    pub pfc_line_i_pu: Vec<Option<f64>>,
    /// The limit each PFC is held at, if any.
    pub pfc_limit: Vec<Option<Limit>>,
    /// DC/DC converters' per-unit `n` (`1 + n = ratio · V_base,in / V_base,out`).
    pub dcdc_n: Vec<f64>,
    /// Power through each DC/DC converter, input → output, pu.
    pub dcdc_p_pu: Vec<f64>,
    /// The limit each DC/DC converter is held at, if any.
    pub dcdc_limit: Vec<Option<Limit>>,
    /// The island of each bus in service, from 1 in order of its first bus.
    pub island_of: Vec<Option<usize>>,
    /// The islands, by number − 1.
    pub islands: Vec<IslandFlows>,
    /// Sum of all line losses, series and shunt, pu.
    pub losses_pu: f64,
    /// Shunt part of the losses, pu.
    pub shunt_losses_pu: f64,
    /// Every quantity beyond its limit.
    pub violations: Vec<Violation>,
    injections: Injections,
}

impl Flows {
    /// The flows of `out`, a converged outcome of `problem` (built from `grid`, set-points
    /// possibly changed since, converters possibly held by the limit driver).
    pub fn new(grid: &Grid, problem: &Problem, out: &Outcome) -> Flows {
        let mut f = Flows::default();
        f.compute(grid, problem, out);
        f
    }

    /// As [`Flows::new`], into the buffers of `self` (no allocation once they have grown).
    pub fn compute(&mut self, grid: &Grid, problem: &Problem, out: &Outcome) {
        let net = problem.network();
        let layout = problem.layout();
        let v = &out.v_pu;
        self.v_pu.clone_from(v);
        self.injections.compute(net, layout, v);
        self.p_pu.clone_from(&self.injections.p_ext);
        // Lines (eq. 5, π model).
        self.line_p_from_pu.clear();
        self.line_p_to_pu.clear();
        self.line_i_pu.clear();
        self.line_shunt_loss_pu.clear();
        self.line_active.clear();
        let (mut losses, mut shunt) = (0.0, 0.0);
        for (k, l) in net.lines.iter().enumerate() {
            let (vf, vt) = (v[l.from.0], v[l.to.0]);
            // `+ 0.0` turns the −0.0 of a line out of service (zero conductance times a negative
            // voltage difference) into 0.0 and changes no other number.
            let (pf, pt) = (l.p_into(vf, vt) + 0.0, l.p_into(vt, vf) + 0.0);
            let sh = 0.5 * l.g_shunt_pu * (vf * vf + vt * vt);
            losses += pf + pt;
            shunt += sh;
            self.line_p_from_pu.push(pf);
            self.line_p_to_pu.push(pt);
            self.line_i_pu.push(l.series_current(vf, vt) + 0.0);
            self.line_shunt_loss_pu.push(sh);
            self.line_active.push(net.line_on[k]);
        }
        self.losses_pu = losses;
        self.shunt_losses_pu = shunt;
        // PFCs: ratio, power through, converter power, the controlled line's quantity.
        self.pfc_n_h.clear();
        self.pfc_p_pu.clear();
        self.pfc_converter_pu.clear();
        self.pfc_line_p_pu.clear();
        self.pfc_line_i_pu.clear();
        self.pfc_limit.clear();
        for (k, p) in net.pfcs.iter().enumerate() {
            let n = out.n_h[k];
            let p_io = self
                .injections
                .converter_in_to_out(net, layout, Converter::Pfc(PfcIx(k)));
            self.pfc_n_h.push(n);
            self.pfc_p_pu.push(-p_io);
            self.pfc_converter_pu.push(converter_power(n, p_io));
            // The controlled line as the case gives it: also for a PFC held at a limit or out of
            // service, whose target is the case's.
            let pfc = grid.pfc(PfcIx(k));
            let (line_p, line_i) = match (pfc.mode.is_controlling(), grid.pfc_control(PfcIx(k))) {
                (true, Some((line, at))) => {
                    let from_end = grid.line_ends(line).0 == at;
                    let (p_into, i) = (
                        if from_end {
                            self.line_p_from_pu[line.0]
                        } else {
                            self.line_p_to_pu[line.0]
                        },
                        self.line_i_pu[line.0],
                    );
                    let current = matches!(pfc.mode, crate::model::PfcMode::Current { .. });
                    (Some(-p_into), current.then(|| if from_end { -i } else { i }))
                }
                _ => (None, None),
            };
            self.pfc_line_p_pu.push(line_p);
            self.pfc_line_i_pu.push(line_i);
            self.pfc_limit.push(p.held.map(|h| h.limit()));
        }
        self.dcdc_n.clear();
        self.dcdc_p_pu.clear();
        self.dcdc_limit.clear();
        for (k, d) in net.dcdcs.iter().enumerate() {
            self.dcdc_n.push(out.dcdc_n[k]);
            self.dcdc_p_pu.push(
                self.injections
                    .converter_in_to_out(net, layout, Converter::Dcdc(DcdcIx(k))),
            );
            self.dcdc_limit.push(d.held.map(|h| h.limit()));
        }
        self.islands_of(grid, net);
        self.violations = violations(grid, net, self);
    }

    /// Islands: buses joined by lines and PFCs in the solve, numbered in order of their first
    /// bus, with their losses, slack power and the power DC/DC converters bring in.
    fn islands_of(&mut self, grid: &Grid, net: &Network) {
        let ends = net
            .lines
            .iter()
            .zip(&self.line_active)
            .filter(|(_, on)| **on)
            .map(|(l, _)| (l.from.0, l.to.0))
            .chain(
                net.pfcs
                    .iter()
                    .filter(|p| p.control != PuPfcControl::Out)
                    .map(|p| (p.input.0, p.output.0)),
            );
        self.island_of = components(net.n_bus(), ends, |b| grid.buses()[b].in_service);
        let count = self.island_of.iter().flatten().max().map_or(0, |&k| k);
        self.islands.clear();
        self.islands.resize(
            count,
            IslandFlows {
                buses: 0,
                first_bus: BusIx(0),
                losses_pu: 0.0,
                slack_p_pu: 0.0,
                dcdc_in_pu: 0.0,
                slack_buses: 0,
                droop_buses: 0,
                droop_p_pu: 0.0,
            },
        );
        for (b, island) in self.island_of.iter().enumerate() {
            if let Some(k) = island {
                let isl = &mut self.islands[k - 1];
                if isl.buses == 0 {
                    isl.first_bus = BusIx(b);
                }
                isl.buses += 1;
                match grid.buses()[b].kind {
                    BusKind::Slack { .. } => {
                        isl.slack_buses += 1;
                        isl.slack_p_pu += self.p_pu[b];
                    }
                    BusKind::Droop { .. } => {
                        isl.droop_buses += 1;
                        isl.droop_p_pu += self.p_pu[b];
                    }
                    BusKind::P { .. } => {}
                }
            }
        }
        for (k, l) in net.lines.iter().enumerate() {
            if let Some(i) = self.island_of[l.from.0] {
                self.islands[i - 1].losses_pu += self.line_p_from_pu[k] + self.line_p_to_pu[k];
            }
        }
        for (k, d) in net.dcdcs.iter().enumerate() {
            if d.tying() == Tying::Out {
                continue;
            }
            let p = self.dcdc_p_pu[k];
            if let Some(i) = self.island_of[d.input.0] {
                self.islands[i - 1].dcdc_in_pu -= p;
            }
            if let Some(i) = self.island_of[d.output.0] {
                self.islands[i - 1].dcdc_in_pu += p;
            }
        }
    }

    /// Line `l`'s loading, % of its `rated_current_ka` (`None` without one): its current in kA
    /// per circuit ([`Network::current_pu_to_ka`]), in absolute value, over the rating. The one
    /// formula of a loading: the report ([`crate::solution::LineResult::loading_percent`]) and
    /// the studies read it.
    pub fn line_loading_percent(&self, grid: &Grid, net: &Network, l: LineIx) -> Option<f64> {
        let i_ka = net.current_pu_to_ka(l, self.line_i_pu[l.0]);
        grid.line(l).rated_current_ka.map(|r| i_ka.abs() / r * 100.0)
    }

    /// Sum of all bus injections, pu: equals [`Flows::losses_pu`] (converters are lossless).
    pub fn total_injection_pu(&self) -> f64 {
        self.p_pu.iter().sum()
    }
}
