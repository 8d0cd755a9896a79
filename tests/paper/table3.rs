//! The paper's Table III (SPDC-1 holds 0.5 pu received at Bb-B4s), the Section V re-dispatch
//! (0.4 pu), the two orientations of n_H, and the shunt-conductance variant.
//!
//! Sources: REF = independent reference values of `docs/cigre_dcs3.md` (7 decimals);
//! PAPER = the paper's Table III (5 decimals) and its text.

use crate::common::*;
use hvdcflow::PowerFlow;

const IDS: [&str; 8] = [
    "Bb-A1", "Bb-B1", "Bb-B2", "Bb-B4", "Bb-B4s", "Bb-C2", "Bb-D1", "Bb-E1",
];

/// REF, 0.5 pu at B4s: voltages, P slack, n_H.
const REF_05: [f64; 8] = [
    1.0, 1.0006926, 0.9998171, 1.0008860, 0.9989094, 1.0047099, 1.0077857, 1.0042391,
];
const REF_05_SLACK: f64 = -1.8803869;
const REF_05_NH: f64 = -0.0019749;
/// REF, 0.4 pu at B4s (Section V re-dispatch).
const REF_04: [f64; 8] = [
    1.0, 1.0009748, 0.9989263, 0.9999962, 0.9995492, 1.0047721, 1.0079414, 1.0044581,
];
const REF_04_SLACK: f64 = -1.8806338;
const REF_04_NH: f64 = -0.0004470;
/// PAPER Table III voltages and n_H.
const PAPER_05: [f64; 8] = [
    1.00000, 1.00065, 0.99981, 1.00088, 0.99887, 1.00466, 1.00771, 1.00417,
];
const PAPER_05_NH: f64 = -0.00201;
/// REF with the cable shunt conductance of 0.048 µS/km (data/cigre_dcs3_shunt.toml).
const REF_SHUNT_BASE: [f64; 8] = [
    1.0, 1.0010254, 0.9986430, 0.9997132, 0.9997132, 1.0047513, 1.0079238, 1.0044654,
];
const REF_SHUNT_05: [f64; 8] = [
    1.0, 1.0006537, 0.9998171, 1.0008860, 0.9988704, 1.0046694, 1.0077186, 1.0041770,
];
/// PAPER Table II voltages (for the shunt variant's comparison).
const PAPER_BASE: [f64; 8] = [
    1.00000, 1.00102, 0.99864, 0.99971, 0.99971, 1.00475, 1.00792, 1.00446,
];

/// REF is printed with 7 decimals: rounding contributes up to 5e-8, the solver's error is < 1e-12.
const REF_TOL: f64 = 6e-8;
/// Published data reproduce the paper's voltages within 7.6e-5 pu (cigre_dcs3.md).
const PAPER_TOL: f64 = 1e-4;

fn assert_voltages(pf: &PowerFlow, expected: &[f64; 8], tol: f64, what: &str) -> f64 {
    let mut worst: f64 = 0.0;
    for (id, v) in IDS.iter().zip(expected) {
        let got = pf.bus(id).unwrap().v_pu;
        worst = worst.max((got - v).abs());
        assert!((got - v).abs() < tol, "{what}: {id}: {got} vs {v}");
    }
    worst
}

fn received_at_b4s(pf: &PowerFlow) -> f64 {
    -pf.line("B1-B4s").unwrap().p_to_pu
}

#[test]
fn table3_matches_reference() {
    let pf = solve_checked(&dcs3());
    assert_voltages(&pf, &REF_05, REF_TOL, "0.5 pu vs REF");
    assert!((pf.bus("Bb-A1").unwrap().p_pu - REF_05_SLACK).abs() < REF_TOL);
    let p = pf.pfc("SPDC-1").unwrap();
    assert!((p.n_h - REF_05_NH).abs() < 6e-8, "n_H {}", p.n_h);
    // REF: total losses 0.019613 pu with 0.5 pu on the controlled line.
    assert!((pf.losses_pu - 0.019613).abs() < 6e-7);
    // The set-point itself, to the solver tolerance.
    assert!((received_at_b4s(&pf) - 0.5).abs() < 1e-10);
}

#[test]
fn table3_vs_paper_digits() {
    let pf = solve_checked(&dcs3());
    let worst = assert_voltages(&pf, &PAPER_05, PAPER_TOL, "0.5 pu vs PAPER");
    assert!(worst > 1e-5);
    // n_H: −0.0019749 against the paper's −0.00201, 1.8 % apart, for the same reason as the voltages.
    let n = pf.pfc("SPDC-1").unwrap().n_h;
    let rel = (n - PAPER_05_NH) / PAPER_05_NH;
    assert!(rel.abs() < 0.018, "relative deviation of n_H {rel}");
    // The paper's text: all P-bus injections unchanged from the base case, only the slack moves.
    let base = solve_checked(&with(&dcs3(), "SPDC-1=blocked"));
    for id in &IDS[1..] {
        assert_eq!(pf.bus(id).unwrap().p_pu, base.bus(id).unwrap().p_pu);
    }
    assert_ne!(pf.bus("Bb-A1").unwrap().p_pu, base.bus("Bb-A1").unwrap().p_pu);
}

#[test]
fn section5_redispatch_to_0_4_pu() {
    let pf = solve_checked(&with(&dcs3(), "SPDC-1=p_pu:0.4"));
    assert_voltages(&pf, &REF_04, REF_TOL, "0.4 pu vs REF");
    assert!((pf.bus("Bb-A1").unwrap().p_pu - REF_04_SLACK).abs() < REF_TOL);
    let n = pf.pfc("SPDC-1").unwrap().n_h;
    assert!((n - REF_04_NH).abs() < 6e-8, "n_H {n}");
    assert!((received_at_b4s(&pf) - 0.4).abs() < 1e-10);
    // The same target given in MW.
    let mw = solve_checked(&with(&dcs3(), "SPDC-1=p_mw:200"));
    assert!((mw.pfc("SPDC-1").unwrap().n_h - n).abs() < 1e-12);
    // PAPER Section V gives n_H = 0.00058 for 0.4 pu in its own orientation; the static model needs
    // 1/(1+n) − 1 = +0.000447. The paper's figure does not fit its own model (cigre_dcs3.md), so it
    // is documented here, not asserted as a target.
    let paper_orientation = 1.0 / (1.0 + n) - 1.0;
    assert!((paper_orientation - 0.000447).abs() < 1e-6);
    assert!((paper_orientation - 0.00058).abs() > 1e-4);
}

#[test]
fn other_orientation_describes_the_same_state() {
    // cigre_dcs3.md: input at B4s, output at B4 gives n' = 1/(1+n) − 1 for the same physical state.
    for ov in ["SPDC-1=p_pu:0.5", "SPDC-1=p_pu:0.4", "SPDC-1=p_pu:0.3"] {
        let a = solve_checked(&with(&dcs3(), ov));
        let b = solve_checked(&with(&reversed(&dcs3()), ov));
        let (n, n_rev) = (a.pfc("SPDC-1").unwrap().n_h, b.pfc("SPDC-1").unwrap().n_h);
        assert!(
            (n_rev - (1.0 / (1.0 + n) - 1.0)).abs() < 1e-12,
            "{ov}: {n} vs {n_rev}"
        );
        for id in IDS {
            let (va, vb) = (a.bus(id).unwrap().v_pu, b.bus(id).unwrap().v_pu);
            assert!((va - vb).abs() < 1e-12, "{ov}: {id}: {va} vs {vb}");
        }
        // The same power flows through the device, in the opposite reported direction.
        let (pa, pb) = (a.pfc("SPDC-1").unwrap().p_pu, b.pfc("SPDC-1").unwrap().p_pu);
        assert!((pa + pb).abs() < 1e-10, "{pa} vs {pb}");
        assert!(pb < 0.0);
        // |ΔV·I| takes I at the series (output) terminal, which the orientation moves from B4s to B4:
        // the two readings differ by V_B4 / V_B4s = 1/(1+n), 0.2 % here.
        let (ca, cb) = (
            a.pfc("SPDC-1").unwrap().converter_mw,
            b.pfc("SPDC-1").unwrap().converter_mw,
        );
        assert!((ca - cb / (1.0 + n)).abs() < 1e-9, "{ca} vs {cb}");
    }
    // In the paper's orientation Table III's ratio is positive: +0.0019788.
    let b = solve_checked(&with(&reversed(&dcs3()), "SPDC-1=p_pu:0.5"));
    let n_rev = b.pfc("SPDC-1").unwrap().n_h;
    assert!(n_rev > 0.0 && (n_rev - 0.0019788).abs() < 1e-6, "{n_rev}");
    // A fixed ratio in one orientation equals the converted fixed ratio in the other.
    let n = -0.0015;
    let a = solve_checked(&with(&dcs3(), &format!("SPDC-1=n_h:{n}")));
    let b = solve_checked(&with(
        &reversed(&dcs3()),
        &format!("SPDC-1=n_h:{}", 1.0 / (1.0 + n) - 1.0),
    ));
    for id in IDS {
        assert!((a.bus(id).unwrap().v_pu - b.bus(id).unwrap().v_pu).abs() < 1e-12);
    }
}

#[test]
fn fractional_rating_of_the_converter() {
    // The paper's point: the device carries the line's full 250 MW but its converter only
    // |ΔV·I| = |n/(1+n)|·P ≈ 0.49 MW, 0.2 % of it.
    let pf = solve_checked(&dcs3());
    let p = pf.pfc("SPDC-1").unwrap();
    assert!((p.p_mw - 250.0).abs() < 1e-6, "{}", p.p_mw);
    let expect = (p.n_h / (1.0 + p.n_h) * p.p_mw).abs();
    assert!((p.converter_mw - expect).abs() < 1e-9);
    assert!((p.converter_mw - 0.4947).abs() < 1e-4);
    // ΔV = n·V_in·V_base = −1.58 kV.
    assert!((p.dv_kv - REF_05_NH * 1.0008860 * 800.0).abs() < 1e-4);
}

#[test]
fn shunt_variant_matches_reference() {
    let base = solve_checked(&with(&dcs3_shunt(), "SPDC-1=blocked"));
    assert_voltages(&base, &REF_SHUNT_BASE, REF_TOL, "shunt base vs REF");
    assert!((base.bus("Bb-A1").unwrap().p_pu - -1.8530000).abs() < REF_TOL);
    assert!((base.losses_pu - 0.047000).abs() < 6e-7);
    let pf = solve_checked(&dcs3_shunt());
    assert_voltages(&pf, &REF_SHUNT_05, REF_TOL, "shunt 0.5 pu vs REF");
    assert!((pf.bus("Bb-A1").unwrap().p_pu - -1.8527387).abs() < REF_TOL);
    assert!((pf.pfc("SPDC-1").unwrap().n_h - -0.0020138).abs() < 6e-8);
    assert!((pf.losses_pu - 0.047261).abs() < 6e-7);
    assert!(pf.shunt_losses_pu > 0.027 && pf.shunt_losses_pu < pf.losses_pu);
}

#[test]
fn shunt_variant_matches_paper_to_1e5() {
    // With the (unconfirmed) cable shunt conductance, every voltage of Tables II and III is within
    // 1e-5 pu of the paper (cigre_dcs3.md) and n_H prints as the paper's −0.00201.
    let base = solve_checked(&with(&dcs3_shunt(), "SPDC-1=blocked"));
    assert_voltages(&base, &PAPER_BASE, 1e-5, "shunt base vs PAPER");
    let pf = solve_checked(&dcs3_shunt());
    assert_voltages(&pf, &PAPER_05, 1e-5, "shunt 0.5 pu vs PAPER");
    assert_eq!(format!("{:.5}", pf.pfc("SPDC-1").unwrap().n_h), "-0.00201");
    // Its slack power is also what KCL gives on the paper's printed voltages (≈ −1.854), not the
    // printed −1.80299.
    assert!((base.bus("Bb-A1").unwrap().p_pu - -1.853).abs() < 1e-6);
}
