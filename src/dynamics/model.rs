//! The averaged (RMS) model of the DC grid, in per unit with time in seconds:
//!
//! ```text
//! bus node           C_b·dV_b/dt = Σ_conv P_c/V_b − Σ_lines i_out − (g_sh/2)·V_b − (1+n)·I_k (PFC/DC-DC input)
//! line, n π-sections L_s·di_k/dt = u_k − u_{k+1} − R_s·i_k,   C_s·du_j/dt = i_{j−1} − i_j   (R_s = R/n, L_s = L/n, C_s = C/n)
//! two-port (eq. 3)   V_out = (1+n)·V_in (algebraic),  I_in = (1+n)·I_k: lossless, V_in·I_in = V_out·I_k
//! power VSC          τ_P·dP/dt = P_ref − P
//! droop VSC          τ_P·dP/dt = P_set − (V − V_set)/k − P    (the power flow's droop law, with its deadband)
//! voltage VSC        dx/dt = k_i·(V_ref − V),  τ_P·dP/dt = k_p·(V_ref − V) + x − P
//! SPDC-PFC control   τ_f·dP_m/dt = P_line − P_m,  τ_r·dP_r/dt = P_set − P_r,  P_ref = P_r + (V_in − V_in,ref)/m_PFC,  e = P_m − P_ref
//!                    dx_i/dt = k_i·e,  ΔV = k_p·e + x_i,  n_cmd = clamp(n_ff + ΔV/V_in, n_min, n_max)
//!                    n = Padé₂(n_cmd):  (1 − sT/2 + s²T²/12)/(1 + sT/2 + s²T²/12)
//! DC/DC              τ·dn/dt = n_ref − n
//! ```
//!
//! - Line capacitance is distributed over the sections (half a section's at each end bus); the
//!   shunt conductance stays at the two ends, `g_sh/2` each, as in the static π model, so that the
//!   model's equilibrium is the power flow exactly (a series current constant along the line).
//! - A two-port's output bus has no state of its own: its voltage is `(1+n)·V_in`. The capacitance
//!   at it (converter and line ends) is lumped at the input bus, exact in steady state (the
//!   `(1+n)²` reflection, 1.000004 at n = 0.002, is neglected).
//! - The PFC droop reads the paper's "differential" droop as acting on the deviation of the input
//!   voltage from the reference the secondary layer dispatched: a falling grid voltage lowers the
//!   power reference (Fig. 11's behaviour).
//! - The set-point reaches the PI through a first-order reference filter (`tau_ref_s`, by default
//!   the controlled line's own L/R, the plant's dominant lag): the feed-forward `n_H,ff` alone moves
//!   the line along that same lag, so the PI corrects only what the feed-forward misses instead of
//!   integrating the whole step (which overshoots and unwinds slowly).
//! - Anti-windup: the integrator holds while `n_cmd` sits at a limit and the error drives it further.
//! - Converter capacitance from the stored energy: `C = 2·W·S_rating/S_base` (pu·s at 1 pu), i.e.
//!   40 kJ/MVA on 2 × 1200 MVA gives 0.384 s (600 µF per pole at 400 kV on 640 Ω).

use crate::dynamics::dual::Real;
use crate::dynamics::DynamicsError;
use crate::model::dynamics::{
    ConverterControl, DEFAULT_ENERGY_KJ_PER_MVA, DEFAULT_KI_PFC, DEFAULT_KI_V, DEFAULT_KP_PFC, DEFAULT_KP_V,
    DEFAULT_M_PFC, DEFAULT_SECTIONS, DEFAULT_TAU_FILTER_S, DEFAULT_TAU_P_S, DEFAULT_TAU_RATIO_S,
    DEFAULT_T_DELAY_S,
};
use crate::model::ids::{BusIx, Converter, DcdcIx, LineIx, PfcIx};
use crate::model::{BusKind, Grid};
use crate::network::{Network, PuBus, PuPfcControl, Tying};
use crate::solution::Flows;

/// What a bus is in the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Node {
    /// A state: its voltage is `x[i]`.
    State(usize),
    /// The output of two-port `p`: `(1 + n_p)·V_input`.
    Output(usize),
    /// Out of service.
    Off,
}

/// A line as π-sections.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct DynLine {
    pub(crate) line: LineIx,
    pub(crate) a: BusIx,
    pub(crate) b: BusIx,
    pub(crate) sections: usize,
    /// Series resistance and inductance of one section, pu and pu·s.
    pub(crate) r_s: f64,
    pub(crate) l_s: f64,
    /// Half the shunt conductance (at each end), pu.
    pub(crate) g_end: f64,
    /// First internal node voltage state (`sections − 1` of them).
    pub(crate) nodes: usize,
    /// First section current state (`sections` of them), from `a` to `b`.
    pub(crate) currents: usize,
    /// Capacitance of one section, pu·s.
    pub(crate) c_s: f64,
    /// In service (false after a trip: its currents are zero and stay so).
    pub(crate) on: bool,
}

/// A converter's control law and its references (the secondary layer's dispatch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Law {
    /// `P_ref` fixed, or ramping linearly `(t0, t1, p0)` from `p0` at `t0` to `p_ref` at `t1`.
    Power {
        p_ref: f64,
        ramp: Option<(f64, f64, f64)>,
    },
    /// The droop law of the power flow ([`PuBus::Droop`]).
    Droop { law: PuBus },
    /// PI on the voltage; `x` is state `integrator`.
    Voltage {
        v_ref: f64,
        kp: f64,
        ki: f64,
        integrator: usize,
    },
}

/// A VSC at a bus.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Conv {
    pub(crate) bus: BusIx,
    pub(crate) law: Law,
    pub(crate) tau_p: f64,
    /// Its power state.
    pub(crate) p: usize,
}

/// The PFC's local control.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PfcControl {
    pub(crate) pfc: PfcIx,
    /// Index into `lines`, the measuring end, and current (not power) mode.
    pub(crate) line: Option<(usize, BusIx, bool)>,
    /// Power-flow control on (S_m); off: blocked (n = 0) or fixed.
    pub(crate) active: bool,
    /// The ratio when not active.
    pub(crate) n_fixed: f64,
    pub(crate) m_droop: f64,
    pub(crate) kp: f64,
    pub(crate) ki: f64,
    pub(crate) t_delay: f64,
    pub(crate) tau_f: f64,
    pub(crate) p_set: f64,
    pub(crate) n_ff: f64,
    pub(crate) v_ref: f64,
    pub(crate) n_min: f64,
    pub(crate) n_max: f64,
    /// Time constant of the set-point's reference filter, s.
    pub(crate) tau_ref: f64,
    /// States: the filtered set-point, the filtered measurement, the integrator, and (with a
    /// delay) two Padé states.
    pub(crate) pr: usize,
    pub(crate) pm: usize,
    pub(crate) xi: usize,
    pub(crate) pade: Option<usize>,
    /// Open loop (small-signal): `ΔV` is an input, not the PI's output.
    pub(crate) open: Option<f64>,
}

/// A two-port: a PFC or a DC/DC converter.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum PortKind {
    Pfc(PfcControl),
    /// `n` is state `state`, lagging `n_ref` with `tau`.
    Dcdc {
        dcdc: DcdcIx,
        state: usize,
        tau: f64,
        n_ref: f64,
    },
}

/// A two-port between `input` (a state bus) and `output` (an algebraic bus).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Port {
    pub(crate) input: BusIx,
    pub(crate) output: BusIx,
    pub(crate) kind: PortKind,
}

/// The averaged model: its structure, parameters and references. Build it with
/// [`AveragedModel::new`] from a grid and a power-flow solution, which also gives the initial state
/// ([`AveragedModel::initial_state`]).
#[derive(Debug, Clone, PartialEq)]
pub struct AveragedModel {
    pub(crate) nodes: Vec<Node>,
    /// Capacitance at each bus (state buses), pu·s.
    pub(crate) c_bus: Vec<f64>,
    pub(crate) lines: Vec<DynLine>,
    pub(crate) convs: Vec<Conv>,
    pub(crate) ports: Vec<Port>,
    pub(crate) n_states: usize,
    pub(crate) names: Vec<String>,
    x0: Vec<f64>,
}

impl AveragedModel {
    /// The model of `grid` at the power-flow solution `flows` (of that grid), with the
    /// references dispatched from it. Errors name the element: a bus without capacitance, a line
    /// of several sections without capacitance, a chain of two-ports, a droop without a slope.
    pub fn new(grid: &Grid, flows: &Flows) -> Result<AveragedModel, DynamicsError> {
        let net = Network::from_grid(grid);
        let dynp = &grid.parts().dynamics;
        let nb = grid.buses().len();
        let mut names = Vec::new();
        let next = |names: &mut Vec<String>, name: String| {
            names.push(name);
            names.len() - 1
        };
        // Two-ports first: their output buses are algebraic.
        let mut nodes = vec![Node::Off; nb];
        // The two-ports in service, in the network's order; slot k is `ports[k]` below.
        let port_ends: Vec<(BusIx, BusIx, Converter)> = net
            .converters()
            .filter(|(.., tying)| !matches!(tying, Tying::Out))
            .map(|(c, i, o, _)| (i, o, c))
            .collect();
        for (slot, (_, o, _)) in port_ends.iter().enumerate() {
            nodes[o.0] = Node::Output(slot);
        }
        for &(i, _, c) in &port_ends {
            if matches!(nodes[i.0], Node::Output(_)) {
                let id = match c {
                    Converter::Pfc(p) => grid.pfc(p).id.clone(),
                    Converter::Dcdc(d) => grid.dcdc(d).id.clone(),
                };
                return Err(DynamicsError::Unsupported {
                    element: id,
                    reason: format!(
                        "its input bus \"{}\" is the output of another two-port; chained PFCs/DC-DC converters are not modelled",
                        grid.bus(i).id
                    ),
                });
            }
        }
        for (b, node) in nodes.iter_mut().enumerate() {
            if *node == Node::Off && net.bus_on[b] {
                *node = Node::State(next(&mut names, format!("{}.v_pu", grid.bus(BusIx(b)).id)));
            }
        }
        // Where the capacitance of a bus goes: itself, or its two-port's input.
        let cap_bus = |b: usize| -> usize {
            match nodes[b] {
                Node::Output(slot) => port_ends[slot].0 .0,
                _ => b,
            }
        };
        let mut c_bus = vec![0.0; nb];
        // Lines.
        let mut lines = Vec::new();
        for (k, pl) in net.lines.iter().enumerate() {
            if !net.line_on[k] || pl.g_series_pu == 0.0 {
                continue;
            }
            let line = grid.line(LineIx(k));
            let ld = dynp.lines.get(&line.id).cloned().unwrap_or_default();
            let sections = ld.sections.unwrap_or(DEFAULT_SECTIONS) as usize;
            let (l_mh, c_uf) = ld.l_c_per_km(line.kind);
            let length = line.length_km.unwrap_or(0.0);
            let bases = grid.bus_bases(pl.from);
            let l_pu = bases.loop_l_pu(l_mh * 1e-3 * length, line.circuits);
            let c_pu = bases.shunt_c_pu(c_uf * 1e-6 * length, line.circuits);
            if !(l_pu > 0.0 && l_pu.is_finite()) {
                return Err(DynamicsError::Unsupported {
                    element: line.id.clone(),
                    reason: "has no inductance (give length_km, or dynamics.l_mh_per_km)".into(),
                });
            }
            if sections > 1 && c_pu <= 0.0 {
                return Err(DynamicsError::Unsupported {
                    element: line.id.clone(),
                    reason: format!("has {sections} π-sections but no capacitance (dynamics.c_uf_per_km)"),
                });
            }
            let c_s = c_pu / sections as f64;
            c_bus[cap_bus(pl.from.0)] += 0.5 * c_s;
            c_bus[cap_bus(pl.to.0)] += 0.5 * c_s;
            let nodes_at = names.len();
            for j in 1..sections {
                next(&mut names, format!("{}.u{j}_pu", line.id));
            }
            let currents = names.len();
            for j in 0..sections {
                next(&mut names, format!("{}.i{j}_pu", line.id));
            }
            lines.push(DynLine {
                line: LineIx(k),
                a: pl.from,
                b: pl.to,
                sections,
                r_s: 1.0 / pl.g_series_pu / sections as f64,
                l_s: l_pu / sections as f64,
                g_end: 0.5 * pl.g_shunt_pu,
                nodes: nodes_at,
                currents,
                c_s,
                on: true,
            });
        }
        // Converters.
        let s_base = grid.bases().power_mw;
        let mut convs = Vec::new();
        for (b, bus) in grid.buses().iter().enumerate() {
            if !net.bus_on[b] {
                continue;
            }
            let bd = dynp.buses.get(&bus.id).cloned().unwrap_or_default();
            let default = match bus.kind {
                BusKind::Slack { .. } => ConverterControl::Voltage,
                BusKind::Droop { .. } => ConverterControl::Droop,
                BusKind::P { p_mw } if p_mw != 0.0 => ConverterControl::Power,
                BusKind::P { .. } => ConverterControl::None,
            };
            let control = bd.control.unwrap_or(default);
            if let Some(rating) = bd.rating_mva {
                let w = bd.energy_kj_per_mva.unwrap_or(DEFAULT_ENERGY_KJ_PER_MVA);
                c_bus[cap_bus(b)] += 2.0 * w * 1e-3 * rating / s_base;
            }
            let p_pf = flows.p_pu[b];
            let v_pf = flows.v_pu[b];
            let tau_p = bd.tau_p_s.unwrap_or(DEFAULT_TAU_P_S);
            let law = match control {
                ConverterControl::None => {
                    if p_pf.abs() > 1e-9 {
                        return Err(DynamicsError::Unsupported {
                            element: bus.id.clone(),
                            reason: "has an injection but dynamics.control = \"none\"".into(),
                        });
                    }
                    continue;
                }
                ConverterControl::Power => Law::Power {
                    p_ref: p_pf,
                    ramp: None,
                },
                ConverterControl::Droop => {
                    let (k_pu, deadband_pu) =
                        match (bd.droop_pu, bus.kind.clone()) {
                            (Some(k), BusKind::Droop { deadband_pu, .. }) => (k, deadband_pu),
                            (Some(k), _) => (k, 0.0),
                            (
                                None,
                                BusKind::Droop {
                                    droop_pu,
                                    deadband_pu,
                                    ..
                                },
                            ) => (droop_pu, deadband_pu),
                            (None, _) => return Err(DynamicsError::Unsupported {
                                element: bus.id.clone(),
                                reason:
                                    "has dynamics.control = \"droop\" but no droop slope (dynamics.droop_pu)"
                                        .into(),
                            }),
                        };
                    Law::Droop {
                        law: PuBus::Droop {
                            v_set_pu: v_pf,
                            p_set_pu: p_pf,
                            k_pu,
                            deadband_pu,
                        },
                    }
                }
                ConverterControl::Voltage => {
                    let integrator = next(&mut names, format!("{}.x_v", bus.id));
                    Law::Voltage {
                        v_ref: v_pf,
                        kp: bd.kp_v.unwrap_or(DEFAULT_KP_V),
                        ki: bd.ki_v.unwrap_or(DEFAULT_KI_V),
                        integrator,
                    }
                }
            };
            let p = next(&mut names, format!("{}.p_pu", bus.id));
            convs.push(Conv {
                bus: BusIx(b),
                law,
                tau_p,
                p,
            });
        }
        // Two-ports.
        let mut ports = Vec::new();
        for &(input, output, converter) in &port_ends {
            let kind = match converter {
                Converter::Pfc(k) => {
                    let pd = dynp.pfcs.get(&grid.pfc(k).id).cloned().unwrap_or_default();
                    let pu = &net.pfcs[k.0];
                    let id = &grid.pfc(k).id;
                    let line = match pu.control.controlled_line() {
                        Some((l, at)) => {
                            let ix = lines.iter().position(|d| d.line == l).ok_or_else(|| {
                                DynamicsError::Unsupported {
                                    element: id.clone(),
                                    reason: "its controlled line is out of service".into(),
                                }
                            })?;
                            Some((ix, at, matches!(pu.control, PuPfcControl::Current { .. })))
                        }
                        None => None,
                    };
                    let pr = next(&mut names, format!("{id}.p_ref_filtered_pu"));
                    let pm = next(&mut names, format!("{id}.p_meas_pu"));
                    // The reference filter's default: the controlled line's own L/R, the plant's
                    // dominant lag, so that the feed-forward alone follows the filtered set-point.
                    let tau_ref = pd
                        .tau_ref_s
                        .unwrap_or_else(|| line.map_or(0.05, |(ix, _, _)| lines[ix].l_s / lines[ix].r_s));
                    let xi = next(&mut names, format!("{id}.x_i"));
                    let t_delay = pd.t_delay_s.unwrap_or(DEFAULT_T_DELAY_S);
                    let pade = if t_delay > 0.0 {
                        let z = next(&mut names, format!("{id}.pade1"));
                        next(&mut names, format!("{id}.pade2"));
                        Some(z)
                    } else {
                        None
                    };
                    let c_in = pd.c_in_uf.unwrap_or(0.0) * 1e-6;
                    c_bus[input.0] += grid.bus_bases(input).shunt_c_pu(c_in, 1);
                    let n_pf = flows.pfc_n_h[k.0];
                    PortKind::Pfc(PfcControl {
                        pfc: k,
                        line,
                        active: pu.control.controlled_line().is_some(),
                        n_fixed: n_pf,
                        m_droop: pd.m_droop_pu.unwrap_or(DEFAULT_M_PFC),
                        kp: pd.kp.unwrap_or(DEFAULT_KP_PFC),
                        ki: pd.ki.unwrap_or(DEFAULT_KI_PFC),
                        t_delay,
                        tau_f: pd.tau_filter_s.unwrap_or(DEFAULT_TAU_FILTER_S),
                        p_set: 0.0,
                        n_ff: n_pf,
                        v_ref: flows.v_pu[input.0],
                        n_min: pu.n_h_min,
                        n_max: pu.n_h_max,
                        tau_ref,
                        pr,
                        pm,
                        xi,
                        pade,
                        open: None,
                    })
                }
                Converter::Dcdc(d) => {
                    let dd = dynp.dcdcs.get(&grid.dcdc(d).id).cloned().unwrap_or_default();
                    let state = next(&mut names, format!("{}.n", grid.dcdc(d).id));
                    PortKind::Dcdc {
                        dcdc: d,
                        state,
                        tau: dd.tau_s.unwrap_or(DEFAULT_TAU_RATIO_S),
                        n_ref: flows.dcdc_n[d.0],
                    }
                }
            };
            ports.push(Port { input, output, kind });
        }
        for (b, node) in nodes.iter().enumerate() {
            if let Node::State(_) = node {
                if c_bus[b].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                    return Err(DynamicsError::Unsupported {
                        element: grid.bus(BusIx(b)).id.clone(),
                        reason: "has no capacitance: give its converter a dynamics.rating_mva, or its lines a capacitance".into(),
                    });
                }
            }
        }
        let n_states = names.len();
        let mut model = AveragedModel {
            nodes,
            c_bus,
            lines,
            convs,
            ports,
            n_states,
            names,
            x0: Vec::new(),
        };
        model.dispatch(flows);
        model.x0 = model.state_of(flows);
        Ok(model)
    }

    /// The secondary layer's dispatch of a power-flow solution `flows` (of a grid with the model's
    /// structure): each VSC's references (voltage: `V_ref`; droop: `P_set`, `V_set`; power:
    /// `P_ref`), each PFC's set-point (the controlled quantity the power flow reached), feed-forward
    /// ratio `n_H,ff = n_H` and droop reference `V_in,ref`, each DC/DC's ratio.
    pub fn dispatch(&mut self, flows: &Flows) {
        for c in &mut self.convs {
            let (v, p) = (flows.v_pu[c.bus.0], flows.p_pu[c.bus.0]);
            match &mut c.law {
                Law::Power { p_ref, ramp } => {
                    *p_ref = p;
                    *ramp = None;
                }
                Law::Droop {
                    law: PuBus::Droop {
                        v_set_pu, p_set_pu, ..
                    },
                } => {
                    *v_set_pu = v;
                    *p_set_pu = p;
                }
                Law::Droop { .. } => {}
                Law::Voltage { v_ref, .. } => *v_ref = v,
            }
        }
        for port in &mut self.ports {
            match &mut port.kind {
                PortKind::Pfc(c) => {
                    let k = c.pfc.0;
                    c.n_ff = flows.pfc_n_h[k];
                    c.v_ref = flows.v_pu[port.input.0];
                    if let Some((_, _, current)) = c.line {
                        let reached = if current {
                            flows.pfc_line_i_pu[k]
                        } else {
                            flows.pfc_line_p_pu[k]
                        };
                        if let Some(q) = reached {
                            c.p_set = q;
                        }
                    }
                    if !c.active {
                        c.n_fixed = flows.pfc_n_h[k];
                    }
                }
                PortKind::Dcdc { dcdc, n_ref, .. } => *n_ref = flows.dcdc_n[dcdc.0],
            }
        }
    }

    /// A set-point of a step or ramp event, in the local controls at once: a P bus's power
    /// reference (ramped over `ramp = (t0, t1)` when given), a droop's `P_set`/`V_set`, a voltage
    /// VSC's `V_ref`, a PFC's target or fixed ratio. `value` is in the unit of `target`.
    pub(crate) fn apply_local(
        &mut self,
        grid: &Grid,
        target: crate::io::profile::Target,
        value: f64,
        ramp: Option<(f64, f64)>,
        t_s: f64,
    ) -> Result<(), DynamicsError> {
        use crate::io::profile::{PowerUnit, Target};
        let b = grid.bases();
        let pu = |u: PowerUnit| {
            if u == PowerUnit::Mw {
                b.p_to_pu(value)
            } else {
                value
            }
        };
        let not_ramped = |what: &str| DynamicsError::Unsupported {
            element: what.to_string(),
            reason: "a ramp moves a bus's p_mw/p_pu only; use a step for this field".into(),
        };
        match target {
            Target::BusP(bus, u) | Target::DroopP(bus, u) => {
                let c = self.convs.iter_mut().find(|c| c.bus == bus).ok_or_else(|| {
                    DynamicsError::Unsupported {
                        element: grid.bus(bus).id.clone(),
                        reason: "has no converter in the dynamic model (a junction): its power cannot change"
                            .into(),
                    }
                })?;
                match &mut c.law {
                    Law::Power { p_ref, ramp: r } => {
                        let now = ramped(t_s, *p_ref, *r);
                        *r = ramp.map(|(t0, t1)| (t0, t1, now));
                        *p_ref = pu(u);
                    }
                    Law::Droop {
                        law: PuBus::Droop { p_set_pu, .. },
                    } if ramp.is_none() => *p_set_pu = pu(u),
                    _ if ramp.is_some() => return Err(not_ramped(&grid.bus(bus).id)),
                    _ => {
                        return Err(DynamicsError::Unsupported {
                            element: grid.bus(bus).id.clone(),
                            reason: "its converter holds the voltage: set v_pu, not its power".into(),
                        })
                    }
                }
            }
            Target::SlackV(bus) | Target::DroopV(bus) => {
                if ramp.is_some() {
                    return Err(not_ramped(&grid.bus(bus).id));
                }
                for c in self.convs.iter_mut().filter(|c| c.bus == bus) {
                    match &mut c.law {
                        Law::Voltage { v_ref, .. } => *v_ref = value,
                        Law::Droop {
                            law: PuBus::Droop { v_set_pu, .. },
                        } => *v_set_pu = value,
                        _ => {}
                    }
                }
            }
            Target::PfcTarget(p, u) => {
                if ramp.is_some() {
                    return Err(not_ramped(&grid.pfc(p).id));
                }
                let v = pu(u);
                self.with_pfc(p, |c| c.p_set = v);
            }
            Target::PfcCurrent(p) => {
                if ramp.is_some() {
                    return Err(not_ramped(&grid.pfc(p).id));
                }
                let net = Network::from_grid(grid);
                if let Some((l, _)) = net.pfcs[p.0].control.controlled_line() {
                    let v = net.current_ka_to_pu(l, value);
                    self.with_pfc(p, |c| c.p_set = v);
                }
            }
            Target::PfcRatio(p) => {
                if ramp.is_some() {
                    return Err(not_ramped(&grid.pfc(p).id));
                }
                self.with_pfc(p, |c| c.n_fixed = value);
            }
            _ => {}
        }
        Ok(())
    }

    fn with_pfc(&mut self, p: PfcIx, f: impl FnOnce(&mut PfcControl)) {
        for port in &mut self.ports {
            if let PortKind::Pfc(c) = &mut port.kind {
                if c.pfc == p {
                    f(c);
                    return;
                }
            }
        }
    }

    /// A line trips: its currents drop to zero and it carries nothing from then on.
    pub(crate) fn trip(&mut self, l: LineIx, x: &mut [f64]) {
        for dl in self.lines.iter_mut().filter(|d| d.line == l) {
            dl.on = false;
            for j in 0..dl.sections {
                x[dl.currents + j] = 0.0;
            }
        }
    }

    /// A PFC is put in power-flow control (`on`) or blocked (`n_H = 0`, integrator reset).
    pub(crate) fn set_mode(&mut self, p: PfcIx, on: bool) {
        self.with_pfc(p, |c| {
            c.active = on && c.line.is_some();
            if !on {
                c.n_fixed = 0.0;
            }
        });
    }

    /// A PFC's set-point in MW (the power reference its control holds), for the secondary layer's
    /// grid when the PFC is put back in control.
    pub(crate) fn pfc_target_mw(&self, grid: &Grid, p: PfcIx) -> f64 {
        let mut v = 0.0;
        for port in &self.ports {
            if let PortKind::Pfc(c) = &port.kind {
                if c.pfc == p {
                    v = c.p_set;
                }
            }
        }
        grid.bases().p_to_mw(v)
    }

    /// Fails when the state left the physical range: a bus voltage at or below zero, or a
    /// non-finite value.
    pub(crate) fn check(&self, t_s: f64, x: &[f64]) -> Result<(), DynamicsError> {
        for (k, &v) in x.iter().enumerate() {
            if !v.is_finite() {
                return Err(DynamicsError::Unstable {
                    t_s,
                    quantity: self.names[k].clone(),
                    value: v,
                });
            }
        }
        for node in &self.nodes {
            if let Node::State(i) = *node {
                if x[i] <= 0.0 {
                    return Err(DynamicsError::Unstable {
                        t_s,
                        quantity: self.names[i].clone(),
                        value: x[i],
                    });
                }
            }
        }
        Ok(())
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.n_states
    }

    /// True for a model without states.
    pub fn is_empty(&self) -> bool {
        self.n_states == 0
    }

    /// The states' names (`<element id>.<state>`), in state order.
    pub fn state_names(&self) -> &[String] {
        &self.names
    }

    /// The initial state: the power-flow solution the model was built from.
    pub fn initial_state(&self) -> &[f64] {
        &self.x0
    }

    /// The state at a power-flow solution of the model's grid: bus voltages, line currents constant
    /// along each line (nodes interpolated), converter powers, controller states at rest.
    pub(crate) fn state_of(&self, flows: &Flows) -> Vec<f64> {
        let mut x = vec![0.0; self.n_states];
        for (b, node) in self.nodes.iter().enumerate() {
            if let Node::State(i) = *node {
                x[i] = flows.v_pu[b];
            }
        }
        for l in &self.lines {
            let (va, vb) = (flows.v_pu[l.a.0], flows.v_pu[l.b.0]);
            let i = (va - vb) / (l.r_s * l.sections as f64);
            for j in 0..l.sections {
                x[l.currents + j] = i;
            }
            for j in 1..l.sections {
                x[l.nodes + j - 1] = va - (va - vb) * j as f64 / l.sections as f64;
            }
        }
        for c in &self.convs {
            x[c.p] = flows.p_pu[c.bus.0];
            if let Law::Voltage { integrator, .. } = c.law {
                x[integrator] = flows.p_pu[c.bus.0];
            }
        }
        for p in &self.ports {
            match &p.kind {
                PortKind::Pfc(c) => {
                    let n = flows.pfc_n_h[c.pfc.0];
                    x[c.xi] = (n - c.n_ff) * flows.v_pu[p.input.0];
                    // The filter at rest holds the measured quantity: the set-point the power flow met.
                    x[c.pm] = if c.active { c.p_set } else { 0.0 };
                    x[c.pr] = c.p_set;
                    if let Some(z) = c.pade {
                        x[z] = n;
                        x[z + 1] = 0.0;
                    }
                }
                PortKind::Dcdc { dcdc, state, .. } => x[*state] = flows.dcdc_n[dcdc.0],
            }
        }
        // A PFC out of control (blocked or fixed) measures its line without acting on it.
        for (k, p) in self.ports.iter().enumerate() {
            if let PortKind::Pfc(c) = &p.kind {
                if !c.active {
                    x[c.pm] = self.measured(&x, k);
                }
            }
        }
        x
    }

    /// The ratio `n` of two-port `p` (its Padé output, or its DC/DC state).
    fn port_n<T: Real>(&self, x: &[T], p: usize) -> T {
        let port = &self.ports[p];
        match &port.kind {
            PortKind::Dcdc { state, .. } => x[*state],
            PortKind::Pfc(c) => {
                let cmd = self.pfc_command(x, p, c).0;
                match c.pade {
                    Some(z) => cmd - x[z + 1] * c.t_delay,
                    None => cmd,
                }
            }
        }
    }

    /// The PFC's power reference `P_ref = P_r + (V_in − V_in,ref)/m_PFC` (the droop on the
    /// filtered set-point; without droop, `P_r`).
    fn pfc_reference<T: Real>(x: &[T], v_in: T, c: &PfcControl) -> T {
        if c.m_droop > 0.0 {
            (v_in - c.v_ref) / c.m_droop + x[c.pr]
        } else {
            x[c.pr]
        }
    }

    /// The net current into each bus from its lines (section ends and end shunts) and its
    /// converters, before the two-ports: what a two-port's output bus asks of its input.
    fn bus_injections<T: Real>(&self, x: &[T]) -> Vec<T> {
        let mut inj: Vec<T> = vec![T::cst(0.0); self.nodes.len()];
        for l in self.lines.iter().filter(|l| l.on) {
            inj[l.a.0] = inj[l.a.0] - self.line_out(x, l, true);
            inj[l.b.0] = inj[l.b.0] - self.line_out(x, l, false);
        }
        for c in &self.convs {
            inj[c.bus.0] = inj[c.bus.0] + x[c.p] / self.v(x, c.bus);
        }
        inj
    }

    /// The PFC's command `n_cmd`, its error `e`, and whether the integrator may run.
    fn pfc_command<T: Real>(&self, x: &[T], p: usize, c: &PfcControl) -> (T, T, bool) {
        if !c.active {
            return (T::cst(c.n_fixed), T::cst(0.0), false);
        }
        let v_in = self.v(x, self.ports[p].input);
        let e = x[c.pm] - Self::pfc_reference(x, v_in, c);
        let dv = match c.open {
            Some(u) => T::cst(u) + x[c.xi],
            None => e * c.kp + x[c.xi],
        };
        let raw = dv / v_in + c.n_ff;
        let r = raw.val();
        if r > c.n_max {
            (T::cst(c.n_max), e, e.val() < 0.0)
        } else if r < c.n_min {
            (T::cst(c.n_min), e, e.val() > 0.0)
        } else {
            (raw, e, true)
        }
    }

    /// The power loop's error `e = P_m − P_ref` of PFC port `p` (0 when not in control).
    pub(crate) fn pfc_error<T: Real>(&self, x: &[T], p: usize) -> T {
        match &self.ports[p].kind {
            PortKind::Pfc(c) if c.active => self.pfc_command(x, p, c).1,
            _ => T::cst(0.0),
        }
    }

    /// The voltage of bus `b`.
    fn v<T: Real>(&self, x: &[T], b: BusIx) -> T {
        match self.nodes[b.0] {
            Node::State(i) => x[i],
            Node::Output(p) => self.v(x, self.ports[p].input) * (self.port_n(x, p) + 1.0),
            Node::Off => T::cst(0.0),
        }
    }

    /// The current flowing from bus `b` into line section ends (positive out of the bus), with
    /// the end shunt.
    fn line_out<T: Real>(&self, x: &[T], l: &DynLine, at_a: bool) -> T {
        let (bus, i) = if at_a {
            (l.a, x[l.currents])
        } else {
            (l.b, -x[l.currents + l.sections - 1])
        };
        i + self.v(x, bus) * l.g_end
    }

    /// The PFC's measured quantity: the power (or series current) out of its controlled line into
    /// the measuring end, the static control law's quantity ([`crate::network::PuLine::controlled`]
    /// in steady state).
    fn measured<T: Real>(&self, x: &[T], p: usize) -> T {
        let PortKind::Pfc(c) = &self.ports[p].kind else {
            return T::cst(0.0);
        };
        let Some((li, at, current)) = c.line else {
            return T::cst(0.0);
        };
        let l = &self.lines[li];
        let at_a = at == l.a;
        let series_into_at = if at_a {
            -x[l.currents]
        } else {
            x[l.currents + l.sections - 1]
        };
        if current {
            series_into_at
        } else {
            let v = self.v(x, at);
            -(self.line_out(x, l, at_a) * v)
        }
    }

    /// The right-hand side `dx/dt = f(x)`, written once for `f64` and for dual numbers.
    pub(crate) fn rhs<T: Real>(&self, t: f64, x: &[T], dx: &mut [T]) {
        for d in dx.iter_mut() {
            *d = T::cst(0.0);
        }
        // Net current into each bus (state or algebraic), before the two-ports.
        let mut inj = self.bus_injections(x);
        for l in self.lines.iter().filter(|l| l.on) {
            // Sections.
            for j in 0..l.sections {
                let u_k = if j == 0 {
                    self.v(x, l.a)
                } else {
                    x[l.nodes + j - 1]
                };
                let u_next = if j + 1 == l.sections {
                    self.v(x, l.b)
                } else {
                    x[l.nodes + j]
                };
                let i = x[l.currents + j];
                dx[l.currents + j] = (u_k - u_next - i * l.r_s) / l.l_s;
            }
            for j in 1..l.sections {
                dx[l.nodes + j - 1] = (x[l.currents + j - 1] - x[l.currents + j]) / l.c_s;
            }
        }
        for c in &self.convs {
            let v = self.v(x, c.bus);
            let p = x[c.p];
            let p_ref = match c.law {
                Law::Power { p_ref, ramp } => T::cst(ramped(t, p_ref, ramp)),
                Law::Droop { law } => {
                    let (f, df) = law.scheduled(v.val());
                    v.map(f, df)
                }
                Law::Voltage {
                    v_ref,
                    kp,
                    ki,
                    integrator,
                } => {
                    let e = -(v - v_ref);
                    dx[integrator] = e * ki;
                    e * kp + x[integrator]
                }
            };
            dx[c.p] = (p_ref - p) / c.tau_p;
        }
        // Two-ports: the output bus's net current is drawn from the input as (1+n)·I_k.
        for (k, port) in self.ports.iter().enumerate() {
            let n = self.port_n(x, k);
            let i_k = -inj[port.output.0];
            inj[port.input.0] = inj[port.input.0] - i_k * (n + 1.0);
            match &port.kind {
                PortKind::Dcdc {
                    state, tau, n_ref, ..
                } => dx[*state] = (-x[*state] + *n_ref) / *tau,
                PortKind::Pfc(c) => {
                    let meas = self.measured(x, k);
                    dx[c.pm] = (meas - x[c.pm]) / c.tau_f;
                    dx[c.pr] = (-x[c.pr] + c.p_set) / c.tau_ref;
                    let (cmd, e, integrate) = self.pfc_command(x, k, c);
                    dx[c.xi] = if integrate && c.open.is_none() {
                        e * c.ki
                    } else {
                        T::cst(0.0)
                    };
                    if let Some(z) = c.pade {
                        // z1' = z2, z2' = (u − z1 − a1·z2)/a2 with a1 = T/2, a2 = T²/12.
                        let (a1, a2) = (0.5 * c.t_delay, c.t_delay * c.t_delay / 12.0);
                        dx[z] = x[z + 1];
                        dx[z + 1] = (cmd - x[z] - x[z + 1] * a1) / a2;
                    }
                }
            }
        }
        for (b, node) in self.nodes.iter().enumerate() {
            if let Node::State(i) = *node {
                dx[i] = inj[b] / self.c_bus[b];
            }
        }
    }

    /// `dx/dt` at time `t_s` and state `x`.
    pub fn derivative(&self, t_s: f64, x: &[f64], dx: &mut [f64]) {
        self.rhs(t_s, x, dx);
    }

    /// The Jacobian–vector product `J(x)·v`, exact (forward-mode dual numbers).
    pub fn jacobian_times(&self, t_s: f64, x: &[f64], v: &[f64], out: &mut [f64]) {
        use crate::dynamics::dual::Dual;
        let xd: Vec<Dual> = x.iter().zip(v).map(|(&a, &b)| Dual { v: a, d: b }).collect();
        let mut dd = vec![Dual::default(); x.len()];
        self.rhs(t_s, &xd, &mut dd);
        for (o, d) in out.iter_mut().zip(&dd) {
            *o = d.d;
        }
    }

    /// The dense Jacobian `∂f/∂x` at `x`, column by column from [`Self::jacobian_times`].
    pub fn jacobian(&self, t_s: f64, x: &[f64]) -> nalgebra::DMatrix<f64> {
        let n = self.n_states;
        let mut j = nalgebra::DMatrix::zeros(n, n);
        let mut e = vec![0.0; n];
        let mut col = vec![0.0; n];
        for k in 0..n {
            e[k] = 1.0;
            self.jacobian_times(t_s, x, &e, &mut col);
            e[k] = 0.0;
            for r in 0..n {
                j[(r, k)] = col[r];
            }
        }
        j
    }

    /// Outputs at state `x`, per unit: each bus's voltage and converter power, each line's
    /// end powers (from each end into the line, the power flow's convention), each PFC's ratio,
    /// power through, reference and converter power.
    pub(crate) fn outputs(&self, x: &[f64]) -> Outputs {
        let nb = self.nodes.len();
        let inj = self.bus_injections(x);
        let mut o = Outputs {
            v_pu: (0..nb).map(|b| self.v(x, BusIx(b))).collect(),
            p_pu: vec![0.0; nb],
            line_p_from_pu: Vec::new(),
            line_p_to_pu: Vec::new(),
            pfc_n_h: Vec::new(),
            pfc_p_pu: Vec::new(),
            pfc_p_ref_pu: Vec::new(),
            pfc_converter_pu: Vec::new(),
        };
        for c in &self.convs {
            o.p_pu[c.bus.0] = x[c.p];
        }
        for l in &self.lines {
            let on = if l.on { 1.0 } else { 0.0 };
            o.line_p_from_pu
                .push((l.line, on * self.line_out(x, l, true) * o.v_pu[l.a.0]));
            o.line_p_to_pu
                .push((l.line, on * self.line_out(x, l, false) * o.v_pu[l.b.0]));
        }
        for (k, port) in self.ports.iter().enumerate() {
            if let PortKind::Pfc(c) = &port.kind {
                let n = self.port_n(x, k);
                // Power through: what the output bus hands to the grid, V_out·I_k.
                let p_through = -o.v_pu[port.output.0] * inj[port.output.0];
                let p_ref = if c.active {
                    Self::pfc_reference(x, o.v_pu[port.input.0], c)
                } else {
                    f64::NAN
                };
                o.pfc_n_h.push((c.pfc, n));
                o.pfc_p_pu.push((c.pfc, p_through));
                o.pfc_p_ref_pu.push((c.pfc, p_ref));
                o.pfc_converter_pu
                    .push((c.pfc, crate::equations::laws::converter_power(n, p_through)));
            }
        }
        o
    }
}

/// The model's outputs at one instant, per unit (see [`AveragedModel`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Outputs {
    pub(crate) v_pu: Vec<f64>,
    pub(crate) p_pu: Vec<f64>,
    pub(crate) line_p_from_pu: Vec<(LineIx, f64)>,
    pub(crate) line_p_to_pu: Vec<(LineIx, f64)>,
    pub(crate) pfc_n_h: Vec<(PfcIx, f64)>,
    pub(crate) pfc_p_pu: Vec<(PfcIx, f64)>,
    pub(crate) pfc_p_ref_pu: Vec<(PfcIx, f64)>,
    pub(crate) pfc_converter_pu: Vec<(PfcIx, f64)>,
}

/// `p_ref`, or on its ramp `(t0, t1, p0)` the linear value between `p0` at `t0` and `p_ref` at `t1`.
fn ramped(t: f64, p_ref: f64, ramp: Option<(f64, f64, f64)>) -> f64 {
    match ramp {
        Some((t0, t1, p0)) if t < t1 => p0 + (p_ref - p0) * ((t - t0) / (t1 - t0)).clamp(0.0, 1.0),
        _ => p_ref,
    }
}
