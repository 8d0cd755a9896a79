//! Shared helpers for the integration tests, included by every topic binary (`tests/<topic>/main.rs`)
//! with `#[path = "../common/mod.rs"] mod common;`:
//!
//! - this file: paths, the shipped cases, PFC variants, and the invariants every solution must
//!   satisfy, checked from the report alone (engineering-unit results by element id);
//! - [`cli`]: the one runner of the `hvdcflow` binary and the assertions on its output;
//! - [`json`]: reading its JSON documents and the reference fixtures;
//! - [`temp`]: temporary case files and output paths, removed when dropped;
//! - [`gen`]: random valid grids for the property tests.
//!
//! `tests/golden.rs` stays a test binary of its own, with its own helpers.
#![allow(dead_code)]

pub mod cli;
pub mod gen;
pub mod json;
pub mod temp;

use std::path::PathBuf;

use hvdcflow::{load_case, BusKind, Grid, Limit, PfcMode, PowerFlow, SolveOptions};

/// Path of a file relative to the crate root.
pub fn path(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Absolute path of a file in `data/`, as a string for the command line.
pub fn data(name: &str) -> String {
    path("data").join(name).display().to_string()
}

/// The text of the shipped CIGRE DCS3 case, to edit before parsing.
pub fn dcs3_text() -> String {
    std::fs::read_to_string(path("data/cigre_dcs3.toml")).expect("shipped case reads")
}

/// The shipped CIGRE DCS3 case (SPDC-1 in power mode, 0.5 pu at Bb-B4s).
pub fn dcs3() -> Grid {
    load_case(path("data/cigre_dcs3.toml")).expect("shipped case loads")
}

/// CIGRE B4 with a PFC as well as its DC/DC converters: SPDC-B4 between Bb-B4 (input) and a new
/// bus Bb-B4s (output), in power mode on line B1-B4 (moved from Bb-B4 to Bb-B4s), 4 pu into
/// Bb-B4s, in DCS3's mesh.
pub fn b4_with_pfc() -> Grid {
    let text = std::fs::read_to_string(path("data/cigre_b4.toml")).expect("shipped case reads");
    let at = text.find("id = \"B1-B4\"").expect("line B1-B4");
    let to = at + text[at..].find("to = \"Bb-B4\"").expect("its to end");
    let mut text = format!(
        "{}to = \"Bb-B4s\"{}",
        &text[..to],
        &text[to + "to = \"Bb-B4\"".len()..]
    );
    text.push_str(
        r#"
[[bus]]
id = "Bb-B4s"
type = "p"
p_mw = 0.0

[[pfc]]
id = "SPDC-B4"
input = "Bb-B4"
output = "Bb-B4s"
mode = "power"
n_h = 0.0
line = "B1-B4"
at = "Bb-B4s"
p_target_pu = 4.0
"#,
    );
    hvdcflow::parse_case(&text, "cigre_b4_pfc.toml").expect("B4 with a PFC validates")
}

/// The shipped shunt-conductance variant.
pub fn dcs3_shunt() -> Grid {
    load_case(path("data/cigre_dcs3_shunt.toml")).expect("shipped case loads")
}

/// A grid with one PFC override applied, e.g. `"SPDC-1=blocked"`.
pub fn with(grid: &Grid, ov: &str) -> Grid {
    grid.with_override(&ov.parse().expect("valid override"))
        .expect("override applies")
}

/// The grid with every PFC's terminals swapped: the paper's eqs. 21–23 put the input at the line
/// end, the other orientation of the same device.
pub fn reversed(grid: &Grid) -> Grid {
    grid.edit(|g| {
        for p in &mut g.pfcs {
            std::mem::swap(&mut p.input, &mut p.output);
        }
    })
    .expect("reversed grid is valid")
}

/// The grid with every power-mode PFC measuring its line at the far end (the target negated, so
/// that it asks about the same flow the other way): the PFC is then not a junction in series with
/// its line as generated grids place it, and the solver cannot eliminate its ratio (the bordered
/// LDLᵀ with a few PFCs, the sparse LU with more).
pub fn measured_at_far_end(grid: &Grid) -> Grid {
    grid.edit(|g| {
        for p in &mut g.pfcs {
            let (Some(c), PfcMode::Power { p_target_mw }) = (p.control.as_mut(), &mut p.mode) else {
                continue;
            };
            let line = g
                .lines
                .iter()
                .find(|l| l.id == c.line)
                .expect("the controlled line");
            c.at = if line.from == c.at {
                line.to.clone()
            } else {
                line.from.clone()
            };
            *p_target_mw = -*p_target_mw;
        }
    })
    .expect("the grid measured at the far end is valid")
}

/// Solves with default options and checks the invariants.
pub fn solve_checked(grid: &Grid) -> PowerFlow {
    let pf = grid.solve(&SolveOptions::default()).expect("solves");
    check_invariants(grid, &pf);
    pf
}

/// The largest difference between the bus voltages of two power flows of the same grid, pu
/// (bus by bus, in order).
pub fn max_voltage_difference(a: &PowerFlow, b: &PowerFlow) -> f64 {
    assert_eq!(a.buses.len(), b.buses.len(), "power flows of different grids");
    a.buses
        .iter()
        .zip(&b.buses)
        .map(|(x, y)| (x.v_pu - y.v_pu).abs())
        .fold(0.0, f64::max)
}

/// Tolerance of the invariants, pu power: the solver stops below 1e-10 pu mismatch per equation,
/// so sums over a few dozen elements stay below 1e-9.
pub const INVARIANT_TOL: f64 = 1e-9;

/// Checks, from the report alone:
/// - Σ bus injections = Σ line losses (PFCs are lossless);
/// - every line's loss = p_from + p_to, and p_mw = p_pu · S_base consistently;
/// - Kirchhoff at every bus: its injection plus what PFCs deliver there equals what it sends into
///   its lines — with one PFC power used at both terminals, this is "PFC input power = output power";
/// - every PFC's V_output = (1 + n_H) · V_input, ΔV and |ΔV·I|;
/// - every set-point met: slack voltage, P, droop law, power-mode target.
pub fn check_invariants(grid: &Grid, pf: &PowerFlow) {
    let s_base = grid.bases().power_mw;
    let total = pf.total_injection_pu();
    assert!(
        (total - pf.losses_pu).abs() < INVARIANT_TOL,
        "{}: sum of injections {total} != losses {}",
        grid.name(),
        pf.losses_pu
    );
    let line_sum: f64 = pf.lines.iter().map(|l| l.loss_pu).sum();
    assert!((line_sum - pf.losses_pu).abs() < 1e-12);
    assert!(pf.shunt_losses_pu >= 0.0 && pf.shunt_losses_pu <= pf.losses_pu + 1e-15);
    for l in &pf.lines {
        assert!(
            (l.loss_pu - (l.p_from_pu + l.p_to_pu)).abs() < 1e-14,
            "line {}",
            l.id
        );
        assert!(
            l.loss_pu > -1e-15,
            "line {} has negative loss {}",
            l.id,
            l.loss_pu
        );
        assert!((l.p_from_mw - l.p_from_pu * s_base).abs() < 1e-9);
        assert!((l.p_to_mw - l.p_to_pu * s_base).abs() < 1e-9);
    }
    for (k, (bus, b)) in grid.bus_ixs().zip(grid.buses().iter().zip(&pf.buses)) {
        assert_eq!(bus.id, b.id);
        assert!((b.p_mw - b.p_pu * s_base).abs() < 1e-9);
        // kV on the bus's own base (the grid's unless the bus gives one).
        assert!((b.v_kv - b.v_pu * grid.bus_base_kv(k)).abs() < 1e-9);
        assert_eq!(b.in_service, bus.in_service);
        if !bus.in_service {
            // Out of the solve: nothing at the bus, and no line or converter in service at it.
            assert_eq!((b.v_pu, b.p_pu, b.island), (0.0, 0.0, None), "bus {}", b.id);
            assert!(pf
                .lines
                .iter()
                .all(|l| !l.in_service || (l.from != b.id && l.to != b.id)));
            continue;
        }
        assert!(b.v_pu > 0.0);
        // Kirchhoff at the bus.
        let into_lines: f64 = pf
            .lines
            .iter()
            .map(|l| {
                (if l.from == b.id { l.p_from_pu } else { 0.0 })
                    + (if l.to == b.id { l.p_to_pu } else { 0.0 })
            })
            .sum();
        // PFC power is reported output -> input: it arrives at the input bus, leaves the output bus.
        let from_pfcs: f64 = pf
            .pfcs
            .iter()
            .map(|p| {
                (if p.input == b.id { p.p_pu } else { 0.0 }) - (if p.output == b.id { p.p_pu } else { 0.0 })
            })
            .sum();
        // DC/DC power is reported input -> output: it leaves the input bus, arrives at the output.
        let from_dcdcs: f64 = pf
            .dcdcs
            .iter()
            .map(|d| {
                ((if d.output == b.id { d.p_mw } else { 0.0 }) - (if d.input == b.id { d.p_mw } else { 0.0 }))
                    / s_base
            })
            .sum();
        let from_pfcs = from_pfcs + from_dcdcs;
        assert!(
            (b.p_pu + from_pfcs - into_lines).abs() < INVARIANT_TOL,
            "{}: Kirchhoff at bus {}: {} + {} != {}",
            grid.name(),
            b.id,
            b.p_pu,
            from_pfcs,
            into_lines
        );
        match bus.kind {
            BusKind::Slack { v_pu } => assert!((b.v_pu - v_pu).abs() < 1e-15, "slack {}", b.id),
            BusKind::P { p_mw } => assert!((b.p_mw - p_mw).abs() < 1e-9, "P bus {}", b.id),
            BusKind::Droop {
                v_set_pu,
                p_set_mw,
                droop_pu,
                deadband_pu,
            } => {
                // V_ref = V inside the band, the nearer band edge outside it.
                let dev = b.v_pu - v_set_pu;
                let beyond = dev - dev.clamp(-deadband_pu, deadband_pu);
                let p = p_set_mw / s_base - beyond / droop_pu;
                assert!((b.p_pu - p).abs() < 1e-12, "droop bus {}", b.id);
            }
        }
    }
    for (k, (pfc, p)) in grid.pfc_ixs().zip(grid.pfcs().iter().zip(&pf.pfcs)) {
        assert_eq!(p.in_service, grid.pfc_active(k));
        if !p.in_service {
            // Its buses are not tied: no ratio, no power.
            assert_eq!((p.n_h, p.p_pu), (0.0, 0.0), "pfc {} out of service", p.id);
            continue;
        }
        let vi = pf.bus(&p.input).unwrap().v_pu;
        let vo = pf.bus(&p.output).unwrap().v_pu;
        assert!(
            (vo - (1.0 + p.n_h) * vi).abs() < 1e-14,
            "pfc {}: V_out != (1+n)V_in",
            p.id
        );
        let base_kv = grid.bus_base_kv(grid.bus_index(&p.input).unwrap());
        assert!((p.dv_kv - (vo - vi) * base_kv).abs() < 1e-9);
        // |ΔV · I| with I = P / V_out the current through the series terminal.
        let conv = ((vo - vi) * p.p_pu / vo).abs() * s_base;
        assert!(
            (p.converter_mw - conv).abs() < 1e-9,
            "pfc {} converter power",
            p.id
        );
        match pfc.mode {
            PfcMode::Blocked => assert_eq!(p.n_h, 0.0),
            PfcMode::Fixed => assert_eq!(p.n_h, pfc.n_h),
            // A PFC held at a limit does not meet its target: it must say so, and sit at the limit.
            PfcMode::Power { .. } | PfcMode::Current { .. } if p.target_met == Some(false) => {
                let at = p.at_limit.expect("a target not met names its limit");
                let (lo, hi) = (pfc.n_h_min.unwrap_or(-pfc.n_h_max), pfc.n_h_max);
                match at {
                    Limit::NhMax => assert!((p.n_h - hi).abs() < 1e-12, "pfc {}", p.id),
                    Limit::NhMin => assert!((p.n_h - lo).abs() < 1e-12, "pfc {}", p.id),
                    Limit::Rating => {
                        let r = pfc.rating_mw.expect("held at a rating it has");
                        assert!(
                            (p.converter_mw - r).abs() < 1e-6 * r,
                            "pfc {}: {} vs {r}",
                            p.id,
                            p.converter_mw
                        )
                    }
                    other => panic!("pfc {}: unknown limit {other}", p.id),
                }
            }
            PfcMode::Current { i_target_ka } => {
                let c = pfc.control.as_ref().unwrap();
                let l = pf.line(&c.line).unwrap();
                let into_at = if c.at == l.to { l.i_ka } else { -l.i_ka };
                assert!(
                    (into_at - i_target_ka).abs() < 1e-9 * i_target_ka.abs().max(1.0),
                    "pfc {}: line {} carries {into_at} kA into {}, target {i_target_ka}",
                    p.id,
                    c.line,
                    c.at
                );
                assert_eq!(p.i_line_ka.map(|x| (x - into_at).abs() < 1e-12), Some(true));
            }
            PfcMode::Power { p_target_mw } => {
                assert_eq!(p.target_met, Some(true));
                let c = pfc.control.as_ref().unwrap();
                let l = pf.line(&c.line).unwrap();
                let into_at = if c.at == l.to { -l.p_to_pu } else { -l.p_from_pu };
                assert!(
                    (into_at - p_target_mw / s_base).abs() < 1e-10,
                    "pfc {}: line {} carries {into_at} pu into {}, target {}",
                    p.id,
                    c.line,
                    c.at,
                    p_target_mw / s_base
                );
                assert_eq!(p.p_line_pu, Some(into_at));
            }
        }
    }
    for (dcdc, d) in grid.dcdcs().iter().zip(&pf.dcdcs) {
        assert_eq!(dcdc.id, d.id);
        if !d.in_service {
            assert_eq!(d.p_mw, 0.0, "dcdc {} out of service", d.id);
            continue;
        }
        // V_out = ratio · V_in in kV; lossless; the set-point met, or the ratio held.
        assert!(
            (d.v_out_kv - d.ratio * d.v_in_kv).abs() < 1e-9 * d.v_out_kv.abs().max(1.0),
            "dcdc {}: {} kV != {} · {} kV",
            d.id,
            d.v_out_kv,
            d.ratio,
            d.v_in_kv
        );
        match dcdc.mode {
            hvdcflow::DcdcMode::Fixed => assert!((d.ratio - dcdc.ratio).abs() < 1e-12 * dcdc.ratio),
            hvdcflow::DcdcMode::Power { .. } if d.target_met == Some(false) => {
                // Held at a ratio limit: that limit, not the set-point.
                let limit = match d.at_limit {
                    Some(Limit::RatioMin) => dcdc.ratio_min,
                    Some(Limit::RatioMax) => dcdc.ratio_max,
                    other => panic!("dcdc {}: unknown limit {other:?}", d.id),
                };
                let limit = limit.expect("held at a limit it has");
                assert!((d.ratio - limit).abs() < 1e-12 * limit, "dcdc {}", d.id);
            }
            hvdcflow::DcdcMode::Power { p_mw } => {
                assert_eq!(d.target_met, Some(true));
                assert!(
                    (d.p_mw - p_mw).abs() < INVARIANT_TOL * s_base,
                    "dcdc {}: {} MW, set-point {p_mw}",
                    d.id,
                    d.p_mw
                )
            }
        }
    }
    // Per island: its line losses, slack power and DC/DC power balance its injections.
    for isl in &pf.islands {
        let inj: f64 = pf
            .buses
            .iter()
            .filter(|b| b.island == Some(isl.island))
            .map(|b| b.p_mw)
            .sum();
        assert!(
            (inj + isl.dcdc_in_mw - isl.losses_mw).abs() < INVARIANT_TOL * s_base,
            "{}: island {}: injections {inj} + DC/DC {} != losses {}",
            grid.name(),
            isl.island,
            isl.dcdc_in_mw,
            isl.losses_mw
        );
    }
    assert!(pf.converged && pf.max_mismatch_pu < SolveOptions::default().tolerance_pu);
    assert_eq!(pf.mismatch_history_pu.len(), pf.iterations + 1);
}

use hvdcflow::generate::{insert_pfcs, meshed_grid, targets_from_blocked};
use hvdcflow::{Configuration, GridBuilder};

/// Grids built in code that exercise the PFC layout beyond DCS3: a PFC at the slack bus, a chain of
/// two PFCs sharing a bus, a droop-controlled island with its own PFC next to a slack island, a
/// droop bus as a PFC's input, and a fixed-ratio PFC. Power targets are 1.1 × the blocked flow, so
/// solutions exist.
pub fn special_grids() -> Vec<Grid> {
    let b = |name: &str| GridBuilder::new(name, 500.0, 800.0, Configuration::Bipolar);
    let pfc_at_slack = b("pfc at slack")
        .slack("S", 1.0)
        .p_bus("Ss", 0.0)
        .p_bus("A", -300.0)
        .p_bus("B", 200.0)
        .p_bus("C", 50.0)
        .line_per_km("Ss-A", "Ss", "A", 0.0114, 300.0, 1)
        .line_per_km("S-B", "S", "B", 0.0114, 200.0, 1)
        .line_per_km("A-B", "A", "B", 0.0095, 150.0, 1)
        .line_per_km("B-C", "B", "C", 0.0095, 100.0, 1)
        .line_per_km("C-A", "C", "A", 0.0114, 250.0, 2)
        .pfc_power("P1", "S", "Ss", "Ss-A", "A", 0.0)
        .build()
        .unwrap();
    let chain = b("pfc chain")
        .slack("S", 1.0)
        .p_bus("X", 0.0)
        .p_bus("Y", 0.0)
        .p_bus("Z", 0.0)
        .p_bus("A", -400.0)
        .p_bus("B", -300.0)
        .p_bus("W", 900.0)
        .line_per_km("S-X", "S", "X", 0.0114, 200.0, 1)
        .line_per_km("Z-A", "Z", "A", 0.0114, 300.0, 1)
        .line_per_km("Y-B", "Y", "B", 0.0095, 150.0, 1)
        .line_per_km("A-B", "A", "B", 0.0095, 200.0, 1)
        .line_per_km("S-A", "S", "A", 0.0114, 400.0, 1)
        .line_per_km("W-B", "W", "B", 0.0095, 250.0, 1)
        .line_per_km("W-S", "W", "S", 0.0095, 300.0, 1)
        .pfc_power("P1", "X", "Y", "Y-B", "B", 0.0)
        .pfc_power("P2", "Y", "Z", "Z-A", "A", 0.0)
        .build()
        .unwrap();
    let islands = b("slack island and droop island with a PFC")
        .slack("S1", 1.0)
        .p_bus("L1", -200.0)
        .line_per_km("S1-L1", "S1", "L1", 0.0114, 100.0, 1)
        .droop_bus("D1", 1.0, 300.0, 0.05)
        .droop_bus("D2", 0.99, 150.0, 0.1)
        .p_bus("L", -400.0)
        .p_bus("J", 0.0)
        .p_bus("Js", 0.0)
        .line_per_km("D1-J", "D1", "J", 0.0095, 200.0, 1)
        .line_per_km("Js-L", "Js", "L", 0.0095, 150.0, 1)
        .line_per_km("D2-L", "D2", "L", 0.0114, 300.0, 1)
        .line_per_km("D1-D2", "D1", "D2", 0.0114, 250.0, 1)
        .pfc_power("P1", "J", "Js", "Js-L", "L", 0.0)
        .build()
        .unwrap();
    let fixed = islands
        .edit(|g| {
            g.name = "fixed-ratio PFC in a droop island".into();
            g.pfcs[0].mode = PfcMode::Fixed;
            g.pfcs[0].n_h = 0.004;
        })
        .unwrap();
    let droop_terminal = b("droop bus as a PFC terminal")
        .slack("S", 1.0)
        .droop_bus("D", 1.0, -200.0, 0.05)
        .p_bus("Ds", 0.0)
        .p_bus("L", -300.0)
        .p_bus("G", 400.0)
        .line_per_km("S-L", "S", "L", 0.0114, 200.0, 1)
        .line_per_km("Ds-L", "Ds", "L", 0.0095, 150.0, 1)
        .line_per_km("D-G", "D", "G", 0.0114, 250.0, 1)
        .line_per_km("G-S", "G", "S", 0.0095, 300.0, 1)
        .pfc_power("P1", "D", "Ds", "Ds-L", "L", 0.0)
        .build()
        .unwrap();
    let mut grids: Vec<Grid> = [pfc_at_slack, chain, islands, droop_terminal]
        .iter()
        .map(|g| targets_from_blocked(g, 1.1).unwrap())
        .collect();
    grids.push(fixed);
    grids
}

/// Generated meshed grids with 0–3 PFCs in power mode (targets 0.9 × or 1.1 × the blocked flow).
pub fn generated_grids() -> Vec<Grid> {
    let mut out = Vec::new();
    for (n, seed, pfcs) in [
        (5, 1, 1),
        (12, 2, 2),
        (40, 7, 3),
        (100, 4, 3),
        (60, 5, 0),
        (25, 6, 2),
    ] {
        let g = insert_pfcs(&meshed_grid(n, seed).unwrap(), pfcs, seed).unwrap();
        let factor = if seed % 2 == 0 { 1.1 } else { 0.9 };
        out.push(targets_from_blocked(&g, factor).unwrap());
    }
    out
}

/// Generated overlay grids (`hvdcflow::generate`: geographic neighbours, CIGRE line data, power
/// targets near the blocked flow) of 5–300 buses with 0–6 PFCs in power mode.
pub fn overlay_grids() -> Vec<Grid> {
    [
        (5, 1, 1),
        (12, 2, 2),
        (40, 7, 3),
        (100, 4, 3),
        (60, 5, 0),
        (25, 6, 2),
        (300, 8, 6),
    ]
    .iter()
    .map(|&(n, seed, pfcs)| {
        hvdcflow::generate(&hvdcflow::GenerateOptions::new(n, seed).with_pfcs(pfcs))
            .unwrap_or_else(|e| panic!("generate({n}, {seed}, {pfcs}): {e}"))
    })
    .collect()
}
