//! The paper's Table II (base case, SPDC-PFC blocked, n_H = 0), from `data/cigre_dcs3.toml` with
//! `--pfc SPDC-1=blocked`.
//!
//! Expected values and their sources:
//! - REF: independent reference values of `docs/cigre_dcs3.md` (published data, no fitting,
//!   solved to a mismatch < 1e-12 by another implementation), printed there with 7 decimals.
//! - PAPER: the paper's Table II, printed with 5 decimals.

use crate::common::*;
use hvdcflow::{PfcOverride, PowerFlow, SolveOptions};

/// REF voltages (pu) for the blocked case.
const REF_V: [(&str, f64); 8] = [
    ("Bb-A1", 1.0),
    ("Bb-B1", 1.0010572),
    ("Bb-B2", 0.9986657),
    ("Bb-B4", 0.9997359),
    ("Bb-B4s", 0.9997359),
    ("Bb-C2", 1.0047902),
    ("Bb-D1", 1.0079869),
    ("Bb-E1", 1.0045220),
];

/// PAPER Table II voltages (pu).
const PAPER_V: [(&str, f64); 8] = [
    ("Bb-A1", 1.00000),
    ("Bb-B1", 1.00102),
    ("Bb-B2", 0.99864),
    ("Bb-B4", 0.99971),
    ("Bb-B4s", 0.99971),
    ("Bb-C2", 1.00475),
    ("Bb-D1", 1.00792),
    ("Bb-E1", 1.00446),
];

/// REF is printed with 7 decimals: rounding contributes up to 5e-8, the solver's error is < 1e-12.
const REF_TOL: f64 = 6e-8;
/// With the published line data the paper's voltages are reproduced within 7.6e-5 pu (cigre_dcs3.md);
/// the rest is the paper's unpublished data (its voltages carry cable shunt losses, see
/// `shunt_variant_matches_paper_to_1e5`).
const PAPER_TOL: f64 = 1e-4;

fn blocked() -> PowerFlow {
    solve_checked(&with(&dcs3(), "SPDC-1=blocked"))
}

#[test]
fn voltages_match_reference() {
    let pf = blocked();
    for (id, v) in REF_V {
        let got = pf.bus(id).unwrap().v_pu;
        assert!((got - v).abs() < REF_TOL, "{id}: {got} vs reference {v}");
    }
}

#[test]
fn voltages_match_paper_digits() {
    let pf = blocked();
    let mut worst: f64 = 0.0;
    for (id, v) in PAPER_V {
        let got = pf.bus(id).unwrap().v_pu;
        worst = worst.max((got - v).abs());
        assert!((got - v).abs() < PAPER_TOL, "{id}: {got} vs paper {v}");
    }
    // The deviation is real, not zero: the paper's data differ from the published data.
    assert!(worst > 1e-5, "largest deviation {worst}");
}

#[test]
fn slack_power_losses_and_controlled_line_match_reference() {
    let pf = blocked();
    // REF: P slack −1.8806482, total losses 0.019352 pu (9.68 MW); printed with 7 and 6 decimals.
    assert!((pf.bus("Bb-A1").unwrap().p_pu - -1.8806482).abs() < REF_TOL);
    assert!((pf.losses_pu - 0.019352).abs() < 6e-7);
    assert!((pf.losses_mw - 9.68).abs() < 0.005);
    // REF: line B1→B4s 0.371274 pu sent at B1, 0.370784 pu received at B4s (6 decimals).
    let l = pf.line("B1-B4s").unwrap();
    assert!((l.p_from_pu - 0.371274).abs() < 6e-7, "{}", l.p_from_pu);
    assert!((-l.p_to_pu - 0.370784).abs() < 6e-7, "{}", l.p_to_pu);
    // PFC blocked: n_H = 0, no series voltage, B4s follows B4.
    let p = pf.pfc("SPDC-1").unwrap();
    assert_eq!(p.n_h, 0.0);
    assert_eq!(p.dv_kv, 0.0);
    assert_eq!(p.converter_mw, 0.0);
    assert_eq!(pf.bus("Bb-B4").unwrap().v_pu, pf.bus("Bb-B4s").unwrap().v_pu);
}

#[test]
fn controlled_line_flow_vs_paper() {
    // PAPER prints 0.36871 pu received at B4s; the published data give 0.370784, 0.56 % more. The
    // gap is of the same origin as the voltages' and cannot be closed without the paper's data.
    let pf = blocked();
    let received = -pf.line("B1-B4s").unwrap().p_to_pu;
    let rel = (received - 0.36871) / 0.36871;
    assert!(rel.abs() < 0.006, "relative deviation {rel}");
}

/// Kirchhoff's current law on the PAPER's own printed voltages gives a slack power of about −1.854
/// and losses of about 0.02 pu, while the paper prints −1.80299 (losses 0.097 pu). The printed slack
/// power is inconsistent with the printed voltages, so no test asserts it.
#[test]
fn paper_slack_power_contradicts_paper_voltages() {
    let grid = with(&dcs3(), "SPDC-1=blocked");
    let net = hvdcflow::Network::from_grid(&grid);
    let v: Vec<f64> = PAPER_V.iter().map(|&(_, v)| v).collect();
    let ids: Vec<&str> = grid.buses().iter().map(|b| b.id.as_str()).collect();
    assert_eq!(ids, PAPER_V.iter().map(|&(id, _)| id).collect::<Vec<_>>());
    let a1 = 0;
    let p_slack_kcl: f64 = v[a1] * (0..v.len()).map(|j| net.g[(a1, j)] * v[j]).sum::<f64>();
    let paper_slack = -1.80299;
    // KCL on the printed voltages: about −1.854 (the printed voltages are rounded to 1e-5 pu, which
    // moves this by up to ~0.01 pu).
    assert!(
        (p_slack_kcl - -1.854).abs() < 0.01,
        "KCL slack power {p_slack_kcl}"
    );
    assert!((p_slack_kcl - paper_slack).abs() > 0.04);
    // Losses implied by the paper's table: Σ net powers = 0.09701 pu, five times the physical losses.
    let paper_losses: f64 = paper_slack - 0.5 - 0.4 + 0.9 + 1.9;
    assert!((paper_losses - 0.09701).abs() < 1e-12);
    let pf = blocked();
    assert!(
        paper_losses / pf.losses_pu > 4.9,
        "{} vs {}",
        paper_losses,
        pf.losses_pu
    );
    // Our own slack power is consistent with our own voltages (checked in solve_checked) and with REF.
    assert!((pf.bus("Bb-A1").unwrap().p_pu - -1.8806482).abs() < REF_TOL);
}

#[test]
fn blocked_equals_fixed_zero() {
    let a = blocked();
    let b = solve_checked(&with(&dcs3(), "SPDC-1=n_h:0"));
    for (x, y) in a.buses.iter().zip(&b.buses) {
        assert_eq!(x.v_pu, y.v_pu);
    }
}

#[test]
fn converges_quadratically_from_flat_start() {
    let pf = blocked();
    let h = &pf.mismatch_history_pu;
    assert!(pf.iterations <= 4, "{h:?}");
    // Each Newton step at least squares the (relative) error once close: e_{k+1} ≤ C e_k².
    for w in h.windows(2).skip(1) {
        if w[0] > 1e-12 {
            assert!(w[1] < 100.0 * w[0] * w[0] + 1e-12, "{h:?}");
        }
    }
    let tight = with(&dcs3(), "SPDC-1=blocked")
        .solve(&SolveOptions {
            tolerance_pu: 1e-13,
            ..SolveOptions::default()
        })
        .unwrap();
    assert!(tight.max_mismatch_pu < 1e-13);
    let ov: PfcOverride = "SPDC-1=blocked".parse().unwrap();
    assert_eq!(ov.to_string(), "SPDC-1=blocked");
}
