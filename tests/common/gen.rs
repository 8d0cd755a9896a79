//! Random valid grids for the property tests: a [`GridSpec`] is what proptest generates and
//! shrinks, [`build`] turns it into a validated [`Grid`] deterministically.
//!
//! The grids stay in a physically sensible range, so that a failed solve is a bug and not a hard
//! case: 1–3 islands of 2–9 buses, each connected by a random spanning tree plus up to three extra
//! lines with loop resistances of 0.001–0.02 pu, P buses injecting at most 0.3 pu, slack voltages
//! of 0.95–1.05 pu, droop constants of 0.02–0.1, shunt conductances of at most 0.005 pu per line,
//! and 0–3 PFCs, each made by splitting a bus, blocked, fixed at |n_H| ≤ 0.01, or in power mode
//! with a target within ±10 % (± 0.05 pu) of the flow its line carries with every PFC blocked.
#![allow(dead_code)]

use hvdcflow::{
    Bases, Bus, BusKind, Configuration, ControlledLine, Grid, Line, Pfc, PfcMode, Resistance, SolveOptions,
    DEFAULT_N_H_MAX,
};
use proptest::collection::vec;
use proptest::prelude::*;

/// One line: its loop resistance in pu and how the case gives it.
#[derive(Debug, Clone)]
pub struct LineSpec {
    /// Loop resistance of the whole line, pu.
    pub r_pu: f64,
    /// Length, km.
    pub len_km: f64,
    /// 0: `r_pu`, 1: `r_ohm`, 2: `r_ohm_per_km`.
    pub form: u8,
    /// Parallel circuits (1 with `r_pu`).
    pub circuits: u32,
    /// Shunt conductance of the whole line, pu (0 for none).
    pub g_pu: f64,
}

/// The buses that set an island's voltage.
#[derive(Debug, Clone)]
pub enum Reference {
    /// Bus 0 is a slack at `v_pu`; droop buses may be added.
    Slack {
        /// Slack set-point, pu.
        v_pu: f64,
        /// Extra droop buses.
        droops: Vec<DroopSpec>,
    },
    /// No slack: 1–3 droop buses (the injections are balanced, so the droop buses move little).
    Droop {
        /// The droop buses.
        droops: Vec<DroopSpec>,
    },
}

/// A droop bus: which bus (fraction of the island's buses), `V_set`, `k`.
#[derive(Debug, Clone)]
pub struct DroopSpec {
    /// Position in the island, as a fraction in [0, 1).
    pub at: f64,
    /// `V_set`, pu.
    pub v_set_pu: f64,
    /// `k`, pu.
    pub droop_pu: f64,
}

/// One island.
#[derive(Debug, Clone)]
pub struct IslandSpec {
    /// Injection of each bus, pu (the set-point of a droop bus).
    pub p_pu: Vec<f64>,
    /// The tree parent of bus k+1, as a fraction of 0..=k.
    pub parents: Vec<f64>,
    /// The tree lines (one per bus but the first).
    pub tree: Vec<LineSpec>,
    /// Extra lines between two buses (fractions), closing loops.
    pub extra: Vec<(f64, f64, LineSpec)>,
    /// The voltage-setting buses.
    pub reference: Reference,
}

/// How a PFC operates.
#[derive(Debug, Clone)]
pub enum ModeSpec {
    /// n_H = 0.
    Blocked,
    /// n_H fixed.
    Fixed(f64),
    /// Target = factor × blocked flow + offset (pu).
    Power {
        /// Factor on the blocked flow.
        factor: f64,
        /// Offset, pu.
        offset_pu: f64,
    },
}

/// One PFC: which line (fraction of all lines), which end's bus is split, orientation, measuring end.
#[derive(Debug, Clone)]
pub struct PfcSpec {
    /// Line, as a fraction of the lines.
    pub line: f64,
    /// Split the `from` bus (else the `to` bus).
    pub split_from: bool,
    /// Input at the new bus (else at the old one).
    pub reversed: bool,
    /// Measure at the new bus (else at the line's other end).
    pub at_new: bool,
    /// Mode.
    pub mode: ModeSpec,
}

/// A whole grid.
#[derive(Debug, Clone)]
pub struct GridSpec {
    /// S_base, MW.
    pub base_mw: f64,
    /// V_base, kV.
    pub base_kv: f64,
    /// 0 bipolar, 1 symmetric monopole, 2 asymmetric monopole.
    pub config: u8,
    /// Islands.
    pub islands: Vec<IslandSpec>,
    /// PFCs.
    pub pfcs: Vec<PfcSpec>,
}

pub fn line_spec() -> impl Strategy<Value = LineSpec> {
    (
        0.001..0.02f64,
        50.0..400.0f64,
        0u8..3,
        1u32..=2,
        prop_oneof![2 => Just(0.0), 1 => 0.0..0.005f64],
    )
        .prop_map(|(r_pu, len_km, form, circuits, g_pu)| LineSpec {
            r_pu,
            len_km,
            form,
            circuits: if form == 0 { 1 } else { circuits },
            g_pu,
        })
}

fn droop_spec() -> impl Strategy<Value = DroopSpec> {
    (0.0..1.0f64, 0.97..1.03f64, 0.02..0.1f64).prop_map(|(at, v_set_pu, droop_pu)| DroopSpec {
        at,
        v_set_pu,
        droop_pu,
    })
}

fn reference() -> impl Strategy<Value = Reference> {
    prop_oneof![
        3 => (0.95..1.05f64, vec(droop_spec(), 0..=1)).prop_map(|(v_pu, droops)| Reference::Slack { v_pu, droops }),
        1 => vec(droop_spec(), 1..=3).prop_map(|droops| Reference::Droop { droops }),
    ]
}

pub fn island_spec() -> impl Strategy<Value = IslandSpec> {
    (2usize..=9).prop_flat_map(|n| {
        (
            vec(-0.3..0.3f64, n),
            vec(0.0..1.0f64, n - 1),
            vec(line_spec(), n - 1),
            vec((0.0..1.0f64, 0.0..1.0f64, line_spec()), 0..=3),
            reference(),
        )
            .prop_map(|(p_pu, parents, tree, extra, reference)| IslandSpec {
                p_pu,
                parents,
                tree,
                extra,
                reference,
            })
    })
}

fn mode_spec() -> impl Strategy<Value = ModeSpec> {
    prop_oneof![
        1 => Just(ModeSpec::Blocked),
        1 => (-0.01..0.01f64).prop_map(ModeSpec::Fixed),
        3 => (0.9..1.1f64, -0.05..0.05f64).prop_map(|(factor, offset_pu)| ModeSpec::Power { factor, offset_pu }),
    ]
}

fn pfc_spec() -> impl Strategy<Value = PfcSpec> {
    (
        0.0..1.0f64,
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
        mode_spec(),
    )
        .prop_map(|(line, split_from, reversed, at_new, mode)| PfcSpec {
            line,
            split_from,
            reversed,
            at_new,
            mode,
        })
}

pub fn grid_spec() -> impl Strategy<Value = GridSpec> {
    (
        100.0..2000.0f64,
        100.0..1000.0f64,
        0u8..3,
        vec(island_spec(), 1..=3),
        vec(pfc_spec(), 0..=3),
    )
        .prop_map(|(base_mw, base_kv, config, islands, pfcs)| GridSpec {
            base_mw,
            base_kv,
            config,
            islands,
            pfcs,
        })
}

fn pick(frac: f64, n: usize) -> usize {
    ((frac * n as f64) as usize).min(n - 1)
}

/// The line of `spec` between `from` and `to`, in the form the spec asks for.
pub fn make_line(id: String, from: String, to: String, s: &LineSpec, bases: &Bases) -> Line {
    let z = bases.impedance_ohm();
    let cond = bases.configuration.conductors();
    let circuits = s.circuits;
    let r_ohm = s.r_pu * z * f64::from(circuits) / cond;
    let resistance = match s.form {
        0 => Resistance::PerUnit { r_pu: s.r_pu },
        1 => Resistance::Ohm { r_ohm },
        _ => Resistance::PerKm {
            r_ohm_per_km: r_ohm / s.len_km,
        },
    };
    // g_pu = g_us·1e-6·len·circuits/conductors·Z_base
    let g_us_per_km = s.g_pu * cond / (1e-6 * s.len_km * f64::from(circuits) * z);
    let needs_length = s.form == 2 || g_us_per_km > 0.0;
    Line {
        rating_mw: None,
        in_service: true,
        id,
        from,
        to,
        kind: None,
        resistance,
        length_km: needs_length.then_some(s.len_km),
        circuits,
        rated_current_ka: Some(2.0),
        g_us_per_km,
    }
}

/// Builds the grid of `spec`. Panics (a property failure) if the grid with every PFC blocked is
/// invalid or does not solve: both are sensible by construction. A power-mode PFC that validation
/// rejects (for example on a line that is the only tie of a part with fixed powers) stays blocked.
pub fn build(spec: &GridSpec) -> Grid {
    let configuration = match spec.config {
        0 => Configuration::Bipolar,
        1 => Configuration::SymmetricMonopole,
        _ => Configuration::AsymmetricMonopole,
    };
    let bases = Bases {
        power_mw: spec.base_mw,
        voltage_kv: spec.base_kv,
        configuration,
    };
    let mut buses = Vec::new();
    let mut lines = Vec::new();
    for (i, isl) in spec.islands.iter().enumerate() {
        let n = isl.p_pu.len();
        let id = |k: usize| format!("I{i}B{k}");
        let mut kinds: Vec<BusKind> = isl
            .p_pu
            .iter()
            .map(|&p| BusKind::P {
                p_mw: p * spec.base_mw,
            })
            .collect();
        let droops = match &isl.reference {
            Reference::Slack { v_pu, droops } => {
                kinds[0] = BusKind::Slack { v_pu: *v_pu };
                droops.clone()
            }
            Reference::Droop { droops } => {
                // Balance the island so that the droop buses do not move the voltage far.
                let mean = isl.p_pu.iter().sum::<f64>() / n as f64;
                for (k, kind) in kinds.iter_mut().enumerate() {
                    *kind = BusKind::P {
                        p_mw: (isl.p_pu[k] - mean) * spec.base_mw,
                    };
                }
                droops.clone()
            }
        };
        for d in &droops {
            let k = pick(d.at, n);
            if let BusKind::P { p_mw } = kinds[k] {
                kinds[k] = BusKind::Droop {
                    deadband_pu: 0.0,
                    v_set_pu: d.v_set_pu,
                    p_set_mw: p_mw,
                    droop_pu: d.droop_pu,
                };
            }
        }
        for (k, kind) in kinds.into_iter().enumerate() {
            buses.push(Bus {
                v_min_pu: None,
                v_max_pu: None,
                base_voltage_kv: None,
                in_service: true,
                id: id(k),
                kind,
            });
        }
        for (k, (&u, s)) in isl.parents.iter().zip(&isl.tree).enumerate() {
            let child = k + 1;
            let parent = pick(u, child);
            lines.push(make_line(
                format!("I{i}T{child}"),
                id(parent),
                id(child),
                s,
                &bases,
            ));
        }
        for (k, (u1, u2, s)) in isl.extra.iter().enumerate() {
            let (a, b) = (pick(*u1, n), pick(*u2, n));
            if a != b {
                lines.push(make_line(format!("I{i}X{k}"), id(a), id(b), s, &bases));
            }
        }
    }
    let mut pfcs = Vec::new();
    let mut used = Vec::new();
    let mut power = Vec::new();
    for (k, p) in spec.pfcs.iter().enumerate() {
        let li = pick(p.line, lines.len());
        if used.contains(&li) {
            continue;
        }
        used.push(li);
        let line: &mut Line = &mut lines[li];
        let old = if p.split_from {
            line.from.clone()
        } else {
            line.to.clone()
        };
        let new = format!("{old}-s{k}");
        let other = if p.split_from {
            line.to.clone()
        } else {
            line.from.clone()
        };
        if p.split_from {
            line.from = new.clone();
        } else {
            line.to = new.clone();
        }
        buses.push(Bus {
            v_min_pu: None,
            v_max_pu: None,
            base_voltage_kv: None,
            in_service: true,
            id: new.clone(),
            kind: BusKind::P { p_mw: 0.0 },
        });
        let (input, output) = if p.reversed {
            (new.clone(), old)
        } else {
            (old, new.clone())
        };
        let (mode, n_h) = match p.mode {
            ModeSpec::Fixed(n) => (PfcMode::Fixed, n),
            _ => (PfcMode::Blocked, 0.0),
        };
        if let ModeSpec::Power { factor, offset_pu } = p.mode {
            power.push((pfcs.len(), factor, offset_pu));
        }
        pfcs.push(Pfc {
            n_h_min: None,
            rating_mw: None,
            in_service: true,
            id: format!("PFC-{k}"),
            input,
            output,
            mode,
            n_h,
            control: Some(ControlledLine {
                line: line.id.clone(),
                at: if p.at_new { new } else { other },
            }),
            n_h_max: DEFAULT_N_H_MAX,
        });
    }
    let name = "generated";
    let blocked = Grid::new(name, bases, buses, lines, pfcs)
        .unwrap_or_else(|e| panic!("generated grid with blocked PFCs is invalid: {e}"));
    if power.is_empty() {
        return blocked;
    }
    let pf = blocked
        .solve(&SolveOptions::default())
        .unwrap_or_else(|e| panic!("generated grid with blocked PFCs does not solve: {e}"));
    let mut grid = blocked;
    for (e, factor, offset_pu) in power {
        let hvdcflow::GridParts {
            bases,
            buses,
            lines,
            mut pfcs,
            ..
        } = grid.clone().into_parts();
        let c = pfcs[e].control.clone().expect("every generated PFC has a line");
        let l = pf.line(&c.line).expect("controlled line");
        let into_at_mw = if c.at == l.to { -l.p_to_mw } else { -l.p_from_mw };
        pfcs[e].mode = PfcMode::Power {
            p_target_mw: factor * into_at_mw + offset_pu * bases.power_mw,
        };
        if let Ok(g) = Grid::new(name, bases, buses, lines, pfcs) {
            grid = g;
        }
    }
    grid
}

/// The grid as a case file (for failure messages: a minimal failing input can be replayed with
/// `hvdcflow solve`).
pub fn to_toml(grid: &Grid) -> String {
    use std::fmt::Write;
    let b = grid.bases();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "[grid]\nname = {:?}\nbase_power_mw = {:?}\nbase_voltage_kv = {:?}\nconfiguration = {:?}",
        grid.name(),
        b.power_mw,
        b.voltage_kv,
        b.configuration.keyword()
    );
    for bus in grid.buses() {
        let _ = writeln!(s, "\n[[bus]]\nid = {:?}\ntype = {:?}", bus.id, bus.kind.keyword());
        let _ = match bus.kind {
            BusKind::Slack { v_pu } => writeln!(s, "v_pu = {v_pu:?}"),
            BusKind::P { p_mw } => writeln!(s, "p_mw = {p_mw:?}"),
            BusKind::Droop {
                v_set_pu,
                p_set_mw,
                droop_pu,
                ..
            } => writeln!(
                s,
                "v_set_pu = {v_set_pu:?}\np_set_mw = {p_set_mw:?}\ndroop_pu = {droop_pu:?}"
            ),
        };
    }
    for l in grid.lines() {
        let _ = writeln!(
            s,
            "\n[[line]]\nid = {:?}\nfrom = {:?}\nto = {:?}",
            l.id, l.from, l.to
        );
        let _ = match l.resistance {
            Resistance::PerUnit { r_pu } => writeln!(s, "r_pu = {r_pu:?}"),
            Resistance::Ohm { r_ohm } => writeln!(s, "r_ohm = {r_ohm:?}"),
            Resistance::PerKm { r_ohm_per_km } => writeln!(s, "r_ohm_per_km = {r_ohm_per_km:?}"),
        };
        if let Some(len) = l.length_km {
            let _ = writeln!(s, "length_km = {len:?}");
        }
        let _ = writeln!(s, "circuits = {}", l.circuits);
        if let Some(r) = l.rated_current_ka {
            let _ = writeln!(s, "rated_current_ka = {r:?}");
        }
        if l.g_us_per_km > 0.0 {
            let _ = writeln!(s, "g_us_per_km = {:?}", l.g_us_per_km);
        }
    }
    for p in grid.pfcs() {
        let _ = writeln!(
            s,
            "\n[[pfc]]\nid = {:?}\ninput = {:?}\noutput = {:?}\nmode = {:?}\nn_h = {:?}\nn_h_max = {:?}",
            p.id,
            p.input,
            p.output,
            p.mode.keyword(),
            p.n_h,
            p.n_h_max
        );
        if let Some(c) = &p.control {
            let _ = writeln!(s, "line = {:?}\nat = {:?}", c.line, c.at);
        }
        if let PfcMode::Power { p_target_mw } = p.mode {
            let _ = writeln!(s, "p_target_mw = {p_target_mw:?}");
        }
    }
    s
}
