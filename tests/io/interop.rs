//! The interoperability model (issue 7): several voltage levels joined by DC/DC converters (fixed
//! ratio and power mode), outages with `in_service = false`, and the droop deadband — each checked
//! against a hand derivation or an equivalent case, with every invariant of `check_invariants`.

use crate::common::*;
use hvdcflow::{parse_case, Grid, SolveOptions, ValidationError};

fn case(text: &str) -> Grid {
    parse_case(text, "interop.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// DC grid A (800 kV pole to pole) and DC grid B (400 kV), each with a slack, joined by the DC/DC
/// converter D from A2 to B2. A2 draws 200 MW; lines of r_pu 0.004 (A, on 800 kV) and 0.01 (B,
/// on 400 kV); `DCDC` is replaced by the converter's mode lines.
const TWO_LEVELS: &str = r#"[grid]
name = "two voltage levels"
base_power_mw = 500.0
base_voltage_kv = 800.0
configuration = "bipolar"

[[bus]]
id = "A"
type = "slack"
v_pu = 1.0

[[bus]]
id = "A2"
type = "p"
p_mw = -200.0

[[bus]]
id = "B"
type = "slack"
v_pu = 1.02
base_voltage_kv = 400.0

[[bus]]
id = "B2"
type = "p"
base_voltage_kv = 400.0

[[line]]
id = "A-A2"
from = "A"
to = "A2"
r_pu = 0.004

[[line]]
id = "B2-B"
from = "B2"
to = "B"
r_pu = 0.01

[[dcdc]]
id = "D"
input = "A2"
output = "B2"
DCDC
"#;

#[test]
fn a_dcdc_in_power_mode_between_two_voltage_levels() {
    let g = case(&TWO_LEVELS.replace("DCDC", "mode = \"power\"\np_mw = 300.0"));
    let pf = solve_checked(&g);
    let d = pf.dcdc("D").unwrap();
    assert!((d.p_mw - 300.0).abs() < 1e-8);
    // Hand derivation, grid B: B2 pushes 0.6 pu into B2-B, V2·(V2 − V_B)·g = 0.6 ⇒
    // V2 = (V_B + sqrt(V_B² + 4·0.6/g)) / 2 with g = 100.
    let (vb, g_b) = (1.02_f64, 100.0);
    let v2 = (vb + (vb * vb + 4.0 * 0.6 / g_b).sqrt()) / 2.0;
    let b2 = pf.bus("B2").unwrap();
    assert!((b2.v_pu - v2).abs() < 1e-12, "{} vs {v2}", b2.v_pu);
    // Grid A: A2 takes 200 MW for its load and 300 MW for the converter: 1.0 pu from A,
    // V_A2·(1 − V_A2)·250 = 1.0 ⇒ V_A2 = (1 + sqrt(1 − 4·1.0/250)) / 2.
    let va2 = (1.0 + (1.0_f64 - 4.0 / 250.0).sqrt()) / 2.0;
    let a2 = pf.bus("A2").unwrap();
    assert!((a2.v_pu - va2).abs() < 1e-12);
    // kV on each bus's own base, and the ratio in kV.
    assert!((b2.v_kv - 400.0 * v2).abs() < 1e-9 && (a2.v_kv - 800.0 * va2).abs() < 1e-9);
    assert!((d.ratio - b2.v_kv / a2.v_kv).abs() < 1e-12);
    // Two islands: each slack balances its own grid, the converter carries 300 MW between them.
    assert_eq!(pf.islands.len(), 2);
    let (ia, ib) = (&pf.islands[0], &pf.islands[1]);
    assert_eq!((ia.base_voltage_kv, ib.base_voltage_kv), (800.0, 400.0));
    assert!((ia.dcdc_in_mw + 300.0).abs() < 1e-8 && (ib.dcdc_in_mw - 300.0).abs() < 1e-8);
    assert!((ib.slack_p_mw + 300.0 - ib.losses_mw).abs() < 1e-8, "{ib:?}");
    assert_eq!(pf.bus("B").unwrap().island, Some(2));
}

#[test]
fn a_fixed_ratio_dcdc_sets_the_level_of_a_grid_without_slack() {
    // Grid B without its slack: its level follows grid A through the fixed ratio 0.49.
    let text = TWO_LEVELS
        .replace("DCDC", "mode = \"fixed\"\nratio = 0.49")
        .replace(
            "id = \"B\"\ntype = \"slack\"\nv_pu = 1.02",
            "id = \"B\"\ntype = \"p\"\np_mw = -100.0",
        );
    let pf = solve_checked(&case(&text));
    let (a2, b2) = (pf.bus("A2").unwrap(), pf.bus("B2").unwrap());
    assert!((b2.v_kv - 0.49 * a2.v_kv).abs() < 1e-9);
    // Lossless: the converter delivers B's load plus the line loss.
    let d = pf.dcdc("D").unwrap();
    let loss = pf.line("B2-B").unwrap().loss_mw;
    // To the convergence tolerance, 1e-10 pu of 500 MW per equation.
    assert!(
        (d.p_mw - (100.0 + loss)).abs() < INVARIANT_TOL * 500.0,
        "{} MW, loss {loss} MW",
        d.p_mw
    );
}

#[test]
fn a_dcdc_set_point_beyond_its_ratio_limits_is_held_at_the_limit() {
    let text = TWO_LEVELS.replace(
        "DCDC",
        "mode = \"power\"\np_mw = 300.0\nratio_min = 0.5\nratio_max = 0.505",
    );
    let g = case(&text);
    // Strict: an error that names the converter.
    let strict = SolveOptions {
        strict_limits: true,
        ..SolveOptions::default()
    };
    let msg = g.solve(&strict).unwrap_err().to_string();
    assert!(
        msg.contains("dcdc \"D\"") && msg.contains("out of reach"),
        "{msg}"
    );
    // By default: held at the binding ratio limit, the set-point reported as not met.
    let pf = solve_checked(&g);
    let d = pf.dcdc("D").unwrap();
    assert_eq!(
        (d.target_met, d.at_limit),
        (Some(false), Some(hvdcflow::Limit::RatioMax))
    );
    assert!((d.ratio - 0.505).abs() < 1e-12, "{}", d.ratio);
    assert!(d.p_mw < 300.0);
}

#[test]
fn a_line_between_voltage_levels_is_rejected() {
    let text = TWO_LEVELS.replace("DCDC", "mode = \"fixed\"")
        + "\n[[line]]\nid = \"A-B\"\nfrom = \"A\"\nto = \"B\"\nr_pu = 0.01\n";
    match parse_case(&text, "x.toml") {
        Err(hvdcflow::CaseError::Invalid {
            source: ValidationError::VoltageLevels { id, a_kv, b_kv, .. },
            ..
        }) => assert_eq!((id.as_str(), a_kv, b_kv), ("A-B", 800.0, 400.0)),
        other => panic!("{other:?}"),
    }
}

/// A two-bus grid: slack S at 1.0 pu and a droop bus D (k = 0.05) on a line of r_pu 0.01.
fn droop(v_set: f64, deadband: f64, p_set_mw: f64) -> Grid {
    case(&format!(
        "[grid]\nbase_power_mw = 500.0\nbase_voltage_kv = 800.0\nconfiguration = \"bipolar\"\n\n\
         [[bus]]\nid = \"S\"\ntype = \"slack\"\nv_pu = 1.0\n\n\
         [[bus]]\nid = \"D\"\ntype = \"droop\"\nv_set_pu = {v_set:?}\np_set_mw = {p_set_mw:?}\ndroop_pu = 0.05\ndeadband_pu = {deadband:?}\n\n\
         [[line]]\nid = \"S-D\"\nfrom = \"S\"\nto = \"D\"\nr_pu = 0.01\n"
    ))
}

#[test]
fn inside_the_deadband_a_droop_bus_holds_its_power() {
    // V_D stays within 1.0 ± 0.02: P = P_set = 0.2 pu exactly, V from V(V − 1)·100 = 0.2.
    let pf = solve_checked(&droop(1.0, 0.02, 100.0));
    let d = pf.bus("D").unwrap();
    let v = (1.0 + (1.0_f64 + 4.0 * 0.2 / 100.0).sqrt()) / 2.0;
    assert!((d.v_pu - v).abs() < 1e-12 && (d.p_mw - 100.0).abs() < 1e-9);
    assert!((d.v_pu - 1.0).abs() < 0.02);
}

#[test]
fn beyond_the_deadband_the_droop_law_starts_at_the_band_edge() {
    // V_set 0.95 with a band of 0.01: V ≈ 1.0 is above the band, so P = P_set − (V − 0.96)/k.
    let pf = solve_checked(&droop(0.95, 0.01, 100.0));
    let d = pf.bus("D").unwrap();
    assert!(d.v_pu > 0.96);
    let p = 0.2 - (d.v_pu - 0.96) / 0.05;
    assert!((d.p_pu - p).abs() < 1e-12);
    // The same from below: V_set 1.05, band 0.01 → V below 1.04.
    let pf = solve_checked(&droop(1.05, 0.01, 100.0));
    let d = pf.bus("D").unwrap();
    assert!(d.v_pu < 1.04);
    assert!((d.p_pu - (0.2 - (d.v_pu - 1.04) / 0.05)).abs() < 1e-12);
    // Without a band it is the plain law about V_set.
    let pf = solve_checked(&droop(0.95, 0.0, 100.0));
    let d = pf.bus("D").unwrap();
    assert!((d.p_pu - (0.2 - (d.v_pu - 0.95) / 0.05)).abs() < 1e-12);
}

/// DCS3 with `in_service = false` added to the record whose `id` line is `id_line`.
fn dcs3_out(id_line: &str) -> String {
    let text = dcs3_text();
    assert!(text.contains(id_line), "{id_line}");
    text.replacen(id_line, &format!("{id_line}\nin_service = false"), 1)
}

/// `text` without the records (from their header to the next blank line) whose `id` lines are
/// given.
fn without(text: &str, id_lines: &[&str]) -> String {
    id_lines.iter().fold(text.to_string(), |t, id_line| {
        let at = t.find(id_line).unwrap_or_else(|| panic!("{id_line}"));
        let start = t[..at].rfind("[[").unwrap();
        let end = t[at..].find("\n\n").map_or(t.len(), |k| at + k + 1);
        let t = format!("{}{}", &t[..start], &t[end..]);
        // And the element's `[dynamics.<kind>."ID"]` table, if it has one.
        let id = id_line.trim_start_matches("id = ");
        match t
            .find(&format!(".{id}]\n"))
            .and_then(|k| t[..k].rfind("\n[dynamics.").map(|s| (s, k)))
        {
            Some((s, k)) => {
                let end = t[k..].find("\n\n").map_or(t.len(), |e| k + e + 1);
                format!("{}{}", &t[..s + 1], &t[end..])
            }
            None => t,
        }
    })
}

fn same_state(a: &hvdcflow::PowerFlow, b: &hvdcflow::PowerFlow) {
    for x in &b.buses {
        let y = a.bus(&x.id).unwrap();
        assert!(
            (x.v_pu - y.v_pu).abs() < 1e-12,
            "{}: {} vs {}",
            x.id,
            x.v_pu,
            y.v_pu
        );
    }
}

#[test]
fn a_line_out_of_service_is_the_grid_without_it() {
    let out = case(&dcs3_out("id = \"C2-D1\""));
    let pf = solve_checked(&out);
    let line = pf.line("C2-D1").unwrap();
    assert!(!line.in_service && line.p_from_mw == 0.0 && line.i_ka == 0.0);
    same_state(
        &pf,
        &solve_checked(&case(&without(&dcs3_text(), &["id = \"C2-D1\""]))),
    );
}

#[test]
fn a_bus_out_of_service_takes_its_lines_with_it() {
    // Bb-C2 out: lines A1-C2 and C2-D1 with it; Bb-D1 still reaches the grid through D1-E1.
    let pf = solve_checked(&case(&dcs3_out("id = \"Bb-C2\"")));
    let c2 = pf.bus("Bb-C2").unwrap();
    assert!(!c2.in_service && c2.island.is_none());
    assert!(!pf.line("A1-C2").unwrap().in_service && !pf.line("C2-D1").unwrap().in_service);
    let without = without(
        &dcs3_text(),
        &["id = \"A1-C2\"", "id = \"C2-D1\"", "id = \"Bb-C2\""],
    );
    same_state(&pf, &solve_checked(&case(&without)));
}

#[test]
fn an_island_left_without_a_slack_is_reported_not_solved() {
    // Lines A1-C2 and C2-D1 out: Bb-C2 is cut off, with no slack or droop bus of its own.
    let text = dcs3_out("id = \"A1-C2\"").replacen("id = \"C2-D1\"", "id = \"C2-D1\"\nin_service = false", 1);
    match parse_case(&text, "x.toml") {
        Err(hvdcflow::CaseError::Invalid {
            source: ValidationError::IslandWithoutSlack { buses },
            ..
        }) => assert_eq!(buses, ["Bb-C2"]),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_pfc_out_of_service_unties_its_buses() {
    // SPDC-1 out: Bb-B4s hangs on line B1-B4s alone and carries nothing; Bb-B4 is a junction.
    let text = dcs3_out("id = \"SPDC-1\"")
        .replace("mode = \"power\"", "mode = \"blocked\"")
        .replace("n_h = 0.0                        # initial guess\n", "");
    let text = text.replace(
        "p_target_pu = 0.5                # power flowing out of the line into Bb-B4s\n",
        "",
    );
    let pf = solve_checked(&case(&text));
    let p = pf.pfc("SPDC-1").unwrap();
    assert!(!p.in_service && p.p_mw == 0.0);
    assert!(pf.line("B1-B4s").unwrap().p_from_mw.abs() < 1e-12);
    assert!((pf.bus("Bb-B4s").unwrap().v_pu - pf.bus("Bb-B1").unwrap().v_pu).abs() < 1e-15);
    // A PFC in power mode whose controlled line is out cannot control it.
    let text = dcs3_out("id = \"B1-B4s\"");
    let err = parse_case(&text, "x.toml").unwrap_err().to_string();
    assert!(err.contains("out of service"), "{err}");
}
