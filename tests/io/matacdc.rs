//! MATACDC import and export (`hvdcflow::io::matacdc`).
//!
//! - The hand-written cases of `tests/cases/matacdc/` against hand derivations in MATACDC's own
//!   formulation (`P_i = pol · V_i · Σ_j Y_ij V_j`, per-pole `r`), written here independently of
//!   hvdcflow's per-unit code: a closed form for the point-to-point link, a small Newton iteration
//!   for the meshed grids.
//! - Garbage input: typed errors naming the file, line, matrix, row and column; never a panic.
//! - Round trip: `import(export(grid))` solves to the same voltages and line flows (1e-12 pu) on
//!   the shipped, test and generated cases.

use crate::common;
use crate::common::cli::{assert_success, run_lossy, run_with_stdin, stderr};
use crate::common::temp::Temp;

use hvdcflow::io::matacdc::{
    export, import, load_matacdc, ExportOptions, ImportOptions, MatacdcError, PfcExport,
};
use hvdcflow::{generate, parse_case, BusKind, GenerateOptions, Grid, PfcMode, PowerFlow, SolveOptions};

fn case(name: &str) -> String {
    common::path(&format!("tests/cases/matacdc/{name}"))
        .display()
        .to_string()
}

fn load(name: &str) -> hvdcflow::io::matacdc::Import {
    load_matacdc(case(name), &ImportOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn solve(grid: &Grid) -> PowerFlow {
    let options = SolveOptions {
        tolerance_pu: 1e-13,
        ..SolveOptions::default()
    };
    grid.solve(&options)
        .unwrap_or_else(|e| panic!("{}: {e}", grid.name()))
}

fn v(pf: &PowerFlow, id: &str) -> f64 {
    pf.bus(id).unwrap_or_else(|| panic!("no bus {id}")).v_pu
}

/// What a MATACDC bus does, in MATACDC's own terms (MW, pu voltage).
#[derive(Clone, Copy)]
enum Spec {
    /// DC slack at this voltage.
    Slack(f64),
    /// Power injected into the DC grid, MW.
    P(f64),
    /// Droop: P_MW = −PDCSET − PDC − (V − V_ref) / DROOP, deadband around VDCSET.
    Droop {
        pdcset: f64,
        pdc: f64,
        droop: f64,
        vset: f64,
        band: f64,
    },
}

/// MATACDC's DC power flow, written from its equations: unknowns the non-slack voltages,
/// mismatch `P_spec,i − pol · V_i · Σ_j Y_ij V_j` (pu on `base_mva`), Newton with a
/// central-difference Jacobian (the mismatch is exact, so the root is exact).
fn matacdc_newton(pol: f64, base_mva: f64, buses: &[Spec], branches: &[(usize, usize, f64)]) -> Vec<f64> {
    let n = buses.len();
    let mut y = vec![vec![0.0; n]; n];
    for &(f, t, r) in branches {
        y[f][f] += 1.0 / r;
        y[t][t] += 1.0 / r;
        y[f][t] -= 1.0 / r;
        y[t][f] -= 1.0 / r;
    }
    let free: Vec<usize> = (0..n).filter(|&i| !matches!(buses[i], Spec::Slack(_))).collect();
    let mut v: Vec<f64> = buses
        .iter()
        .map(|b| if let Spec::Slack(x) = b { *x } else { 1.0 })
        .collect();
    let mismatch = |v: &[f64], i: usize| {
        let p_net: f64 = pol * v[i] * (0..n).map(|j| y[i][j] * v[j]).sum::<f64>();
        let spec = match buses[i] {
            Spec::Slack(_) => unreachable!(),
            Spec::P(p) => p / base_mva,
            Spec::Droop {
                pdcset,
                pdc,
                droop,
                vset,
                band,
            } => {
                let vref = if (v[i] - vset).abs() <= band {
                    v[i]
                } else if v[i] > vset {
                    vset + band
                } else {
                    vset - band
                };
                (-pdcset - pdc - (v[i] - vref) / droop) / base_mva
            }
        };
        spec - p_net
    };
    for _ in 0..50 {
        let f: Vec<f64> = free.iter().map(|&i| mismatch(&v, i)).collect();
        if f.iter().all(|x| x.abs() < 1e-15) {
            break;
        }
        let m = free.len();
        let mut a = vec![vec![0.0; m + 1]; m];
        for (c, &j) in free.iter().enumerate() {
            let h = 1e-7;
            let (mut vp, mut vm) = (v.clone(), v.clone());
            vp[j] += h;
            vm[j] -= h;
            for (r, &i) in free.iter().enumerate() {
                a[r][c] = (mismatch(&vp, i) - mismatch(&vm, i)) / (2.0 * h);
            }
        }
        for (row, fr) in a.iter_mut().zip(&f) {
            row[m] = -fr;
        }
        // Gaussian elimination with partial pivoting.
        for k in 0..m {
            let p = (k..m)
                .max_by(|&x, &z| a[x][k].abs().total_cmp(&a[z][k].abs()))
                .unwrap();
            a.swap(k, p);
            let pivot = a[k].clone();
            for row in a.iter_mut().skip(k + 1) {
                let q = row[k] / pivot[k];
                for (x, p) in row.iter_mut().zip(&pivot).skip(k) {
                    *x -= q * p;
                }
            }
        }
        let mut dx = vec![0.0; m];
        for k in (0..m).rev() {
            dx[k] = (a[k][m] - (k + 1..m).map(|c| a[k][c] * dx[c]).sum::<f64>()) / a[k][k];
        }
        for (k, &i) in free.iter().enumerate() {
            v[i] += dx[k];
        }
    }
    v
}

fn assert_close(what: &str, a: f64, b: f64, tol: f64) {
    assert!(
        (a - b).abs() <= tol,
        "{what}: {a} vs {b} (difference {:e})",
        (a - b).abs()
    );
}

#[test]
fn p2p_link_matches_the_closed_form() {
    let imported = load("p2p_link.m");
    let grid = &imported.grid;
    assert_eq!(grid.name(), "p2p_link");
    assert_eq!(grid.buses().len(), 2);
    assert_eq!(grid.buses()[0].id, "1");
    assert_eq!(grid.buses()[0].kind, BusKind::Slack { v_pu: 1.0 });
    assert_eq!(grid.buses()[1].kind, BusKind::P { p_mw: -200.0 });
    // pole-to-pole base for pol = 2
    assert_eq!(grid.buses()[1].base_voltage_kv, Some(640.0));
    assert_eq!(grid.lines()[0].id, "1-2");
    assert_eq!(
        grid.lines()[0].resistance,
        hvdcflow::Resistance::PerUnit { r_pu: 0.026 }
    );
    assert_eq!(grid.lines()[0].rated_current_ka, Some(1000.0 / 640.0));
    assert!(imported
        .warnings
        .iter()
        .any(|w| w.contains("converter losses neglected")));
    assert!(imported
        .warnings
        .iter()
        .any(|w| w.contains("dropped") && w.contains("CDC")));
    // VDCMAX, VDCMIN: the voltage band (1.1, 0.9 on every bus: the default).
    assert_eq!(imported.grid.voltage_limits(), (0.9, 1.1));
    // MATACDC: P2 = pol · V2 (V2 − V1) / r = −200 MW / 100 MVA
    // ⇒ V2² − V1 V2 + 2 r / pol = 0 ⇒ V2 = (V1 + sqrt(V1² − 4 · 2 r / pol)) / 2.
    let (v1, r, pol, p) = (1.0f64, 0.052, 2.0, 2.0);
    let v2 = (v1 + (v1 * v1 - 4.0 * p * r / pol).sqrt()) / 2.0;
    let pf = solve(grid);
    assert_close("V2", v(&pf, "2"), v2, 1e-12);
    assert_close("kV", pf.bus("2").unwrap().v_kv, v2 * 640.0, 1e-9);
    // The slack supplies the load plus pol · (V1 − V2)² / r of losses.
    let loss = pol * (v1 - v2).powi(2) / r;
    assert_close("slack P", pf.bus("1").unwrap().p_pu, p + loss, 1e-12);
}

#[test]
fn p2p_link_with_converter_losses() {
    let imported = load_matacdc(
        case("p2p_link.m"),
        &ImportOptions {
            converter_losses: true,
        },
    )
    .unwrap();
    // Inverter at bus 2: I = sqrt(200² + 20²) / (√3 · 1.0 · 345) kA, LossCinv = 4.371 Ω.
    let i = (200.0f64 * 200.0 + 20.0 * 20.0).sqrt() / (3f64.sqrt() * 345.0);
    let loss = 1.103 + 0.887 * i + 4.371 * i * i;
    let BusKind::P { p_mw } = imported.grid.buses()[1].kind else {
        panic!("bus 2 is not a P bus")
    };
    assert_close("P2 with losses", p_mw, -200.0 - loss, 1e-12);
    assert!(imported
        .warnings
        .iter()
        .any(|w| w.contains("LossCinv") && w.contains("Vtar")));
}

fn meshed(band: f64) -> Vec<Spec> {
    vec![
        Spec::Slack(1.0),
        Spec::Droop {
            pdcset: -120.0,
            pdc: 0.0,
            droop: 0.005,
            vset: 1.0,
            band,
        },
        Spec::P(-250.0 - 15.0),
    ]
}

const MESHED_BRANCHES: [(usize, usize, f64); 3] = [(0, 1, 0.052), (1, 2, 0.073), (0, 2, 0.04)];

#[test]
fn meshed_droop_matches_matacdc_equations() {
    let imported = load("meshed3_droop.m");
    let grid = &imported.grid;
    assert_eq!(
        grid.buses()[1].kind,
        BusKind::Droop {
            v_set_pu: 1.0,
            p_set_mw: 120.0,
            droop_pu: 0.5,
            deadband_pu: 0.0
        }
    );
    assert_eq!(grid.buses()[2].kind, BusKind::P { p_mw: -265.0 });
    let expect = matacdc_newton(2.0, 100.0, &meshed(0.0), &MESHED_BRANCHES);
    let pf = solve(grid);
    for (k, id) in ["1", "2", "3"].iter().enumerate() {
        assert_close(&format!("V{id}"), v(&pf, id), expect[k], 1e-10);
    }
    // The droop bus's power follows its characteristic.
    assert_close(
        "P2",
        pf.bus("2").unwrap().p_pu,
        1.2 - (expect[1] - 1.0) / 0.5,
        1e-10,
    );
}

#[test]
fn meshed_deadband_matches_matacdc_equations() {
    let imported = load("meshed3_deadband.m");
    let BusKind::Droop { deadband_pu, .. } = imported.grid.buses()[1].kind else {
        panic!("bus 2 is not a droop bus")
    };
    assert_eq!(deadband_pu, 0.002);
    let expect = matacdc_newton(2.0, 100.0, &meshed(0.002), &MESHED_BRANCHES);
    let without = matacdc_newton(2.0, 100.0, &meshed(0.0), &MESHED_BRANCHES);
    // The case is built so that the deadband matters: bus 2 leaves the band.
    assert!(
        (expect[1] - 1.0).abs() > 0.002,
        "V2 = {} stays inside the band",
        expect[1]
    );
    assert!(
        (expect[1] - without[1]).abs() > 1e-6,
        "{} vs {}",
        expect[1],
        without[1]
    );
    let pf = solve(&imported.grid);
    // Outside the band the reference is its nearer edge, 1.002.
    assert_close(
        "P2",
        pf.bus("2").unwrap().p_pu,
        1.2 - (expect[1] - 1.002) / 0.5,
        1e-10,
    );
    let plain = solve(&load("meshed3_droop.m").grid);
    assert!((pf.bus("2").unwrap().p_pu - plain.bus("2").unwrap().p_pu).abs() > 1e-3);
    for (k, id) in ["1", "2", "3"].iter().enumerate() {
        assert_close(&format!("V{id}"), v(&pf, id), expect[k], 1e-10);
    }
}

#[test]
fn two_grids_at_different_voltages() {
    let imported = load("two_grids.m");
    let grid = &imported.grid;
    let bases: Vec<Option<f64>> = grid.buses().iter().map(|b| b.base_voltage_kv).collect();
    assert_eq!(
        bases,
        [Some(300.0), Some(300.0), Some(600.0), Some(600.0), Some(600.0)]
    );
    assert_eq!(grid.lines()[3].rated_current_ka, None);
    assert_eq!(grid.lines()[1].rated_current_ka, Some(2.0));
    let pf = solve(grid);
    // Grid 1: the closed form of the link.
    let v2 = (1.0 + (1.0f64 - 4.0 * 0.8 * 0.11 / 2.0).sqrt()) / 2.0;
    assert_close("V2", v(&pf, "2"), v2, 1e-12);
    assert_close("V2 kV", pf.bus("2").unwrap().v_kv, v2 * 300.0, 1e-9);
    // Grid 2: MATACDC's equations.
    let expect = matacdc_newton(
        2.0,
        100.0,
        &[Spec::Slack(1.02), Spec::P(300.0), Spec::P(-350.0 - 40.0)],
        &[(0, 1, 0.021), (1, 2, 0.034), (0, 2, 0.027)],
    );
    for (k, id) in ["3", "4", "5"].iter().enumerate() {
        assert_close(&format!("V{id}"), v(&pf, id), expect[k], 1e-10);
    }
    assert_close("V5 kV", pf.bus("5").unwrap().v_kv, expect[2] * 600.0, 1e-8);
}

#[test]
fn outages_of_a_branch_and_a_converter() {
    let imported = load("outages.m");
    let grid = &imported.grid;
    assert_eq!(
        grid.bases().configuration,
        hvdcflow::Configuration::AsymmetricMonopole
    );
    assert_eq!(grid.buses()[2].kind, BusKind::P { p_mw: -30.0 });
    assert!(imported
        .warnings
        .iter()
        .any(|w| w.contains("convdc row 3") && w.contains("out of service")));
    let ids: Vec<&str> = grid.lines().iter().map(|l| l.id.as_str()).collect();
    assert_eq!(ids, ["1-2", "2-3", "1-3", "2-4", "1-2#2"]);
    assert!(!grid.lines()[2].in_service);
    // pol = 1: r_pu = r.
    assert_eq!(
        grid.lines()[0].resistance,
        hvdcflow::Resistance::PerUnit { r_pu: 0.015 }
    );
    let expect = matacdc_newton(
        1.0,
        100.0,
        &[Spec::Slack(1.0), Spec::P(-150.0), Spec::P(-30.0), Spec::P(0.0)],
        &[(0, 1, 0.015), (1, 2, 0.020), (1, 3, 0.010), (0, 1, 0.030)],
    );
    let pf = solve(grid);
    for (k, id) in ["1", "2", "3", "4"].iter().enumerate() {
        assert_close(&format!("V{id}"), v(&pf, id), expect[k], 1e-10);
    }
    assert_close("line 1-3", pf.line("1-3").unwrap().p_from_pu, 0.0, 0.0);
}

/// The hand derivation of the per-unit mapping: with MATACDC's r and pol, hvdcflow's loop
/// resistance r / pol gives the same pu voltage for any link (and the test can fail: r alone
/// does not).
#[test]
fn loop_resistance_is_r_over_pol() {
    let text = std::fs::read_to_string(case("p2p_link.m")).unwrap();
    let imported = import(&text, "p2p_link.m", &ImportOptions::default()).unwrap();
    let pf = solve(&imported.grid);
    let v_matacdc = (1.0 + (1.0f64 - 4.0 * 2.0 * 0.052 / 2.0).sqrt()) / 2.0;
    let v_wrong = (1.0 + (1.0f64 - 4.0 * 2.0 * 0.052).sqrt()) / 2.0;
    assert_close("V2", v(&pf, "2"), v_matacdc, 1e-12);
    assert!((v(&pf, "2") - v_wrong).abs() > 1e-3);
}

// ---------------------------------------------------------------------------------------------
// Errors.
// ---------------------------------------------------------------------------------------------

const GOOD: &str = "function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = t
baseMVAac = 100;
baseMVAdc = 100;
pol = 2;
busdc = [
  1 1 1 0 1 320 1.1 0.9 0;
  2 2 1 0 1 320 1.1 0.9 0;
];
convdc = [
  1 2 1 0 0 1 0 0.1 0 0 0.1 345 1.1 0.9 1.1 1 0 0 0 0;
  2 1 1 50 0 1 0 0.1 0 0 0.1 345 1.1 0.9 1.1 1 0 0 0 0;
];
branchdc = [
  1 2 0.05 0 0 100 100 100 1;
];
";

fn err(text: &str) -> String {
    match import(text, "bad.m", &ImportOptions::default()) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn the_good_case_imports() {
    let imported = import(GOOD, "good.m", &ImportOptions::default()).unwrap();
    assert_eq!(imported.grid.buses().len(), 2);
}

#[test]
fn bad_values_name_the_file_line_matrix_row_and_column() {
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "320 1.1 0.9 0;\n  2 2",
            "-320 1.1 0.9 0;\n  2 2",
            &["bad.m:6:", "busdc row 1, column 6 (BASE_KVDC)", "-320"],
        ),
        (
            "0.05 0 0 100 100 100 1",
            "0.05 0 0 100 100 100 7",
            &["bad.m:14:", "branchdc row 1, column 9 (status)"],
        ),
        (
            "1 2 0.05",
            "1 3 0.05",
            &[
                "bad.m:14:",
                "branchdc row 1, column 2 (T_BUSDC)",
                "not a bus number",
            ],
        ),
        (
            "1 2 0.05",
            "1 2 -0.05",
            &["branchdc row 1, column 3 (r)", "positive"],
        ),
        (
            "  2 1 1 50",
            "  2 4 1 50",
            &["bad.m:11:", "convdc row 2, column 2 (CONVTYPE_DC)"],
        ),
        (
            "  2 2 1 0 1",
            "  1.5 2 1 0 1",
            &["bad.m:7:", "busdc row 2, column 1 (BUSDC_I)", "whole number"],
        ),
        (
            "  2 2 1 0 1",
            "  1 2 1 0 1",
            &["busdc row 2, column 1", "earlier row"],
        ),
        ("pol = 2;", "pol = 3;", &["bad.m:4:", "pol = 3"]),
        (
            "  2 1 1 50",
            "  3 1 1 50",
            &["bad.m:11:", "convdc row 2, column 1 (CONV_BUS)"],
        ),
    ];
    for (from, to, wants) in cases {
        assert!(GOOD.contains(from), "{from}");
        let msg = err(&GOOD.replacen(from, to, 1));
        for want in *wants {
            assert!(msg.contains(want), "`{msg}` lacks `{want}`");
        }
    }
}

#[test]
fn syntax_errors_name_the_file_and_line() {
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "0.05 0 0",
            "Inf 0 0",
            &["bad.m:14:", "branchdc", "row 1, column 3", "Inf"],
        ),
        ("0.05 0 0", "NaN 0 0", &["bad.m:14:", "NaN"]),
        ("0.05 0 0", "1e999 0 0", &["bad.m:14:", "finite"]),
        ("0.05 0 0", "0.05-1 0 0", &["bad.m:14:", "arithmetic"]),
        (
            "  2 2 1 0 1 320 1.1 0.9 0;",
            "  2 2 1 0 1 320 1.1 0.9;",
            &["bad.m:7:", "`busdc` row 2 has 8 columns, row 1 has 9"],
        ),
        (
            "baseMVAdc = 100;",
            "baseMVAdc 100;",
            &["bad.m:3:", "expected `=`"],
        ),
        ("baseMVAdc = 100;", "baseMVAdc = 'x';", &["bad.m:3:"]),
        ("1 2 0.05", "1 2 0.0.5", &["bad.m:14:", "not a number"]),
        ("1 2 0.05", "1 2 5e", &["bad.m:14:", "not a number"]),
        ("1 2 0.05", "1 2 abc", &["bad.m:14:", "only numbers"]),
    ];
    for (from, to, wants) in cases {
        assert!(GOOD.contains(from), "{from}");
        let msg = err(&GOOD.replacen(from, to, 1));
        for want in *wants {
            assert!(msg.contains(want), "`{msg}` lacks `{want}`");
        }
    }
}

#[test]
fn missing_parts_and_short_rows() {
    let msg = err(&GOOD[..GOOD.len() - 3]);
    assert!(msg.contains("bad.m:14:") && msg.contains("not closed"), "{msg}");
    let msg = err(&GOOD.replace("baseMVAdc = 100;", ""));
    assert!(msg.contains("baseMVAdc"), "{msg}");
    let msg = err(&GOOD.replace("branchdc", "branchesdc"));
    assert!(msg.contains("`branchdc`"), "{msg}");
    let short = GOOD.replace(" 0 0 100 100 100 1;", " 0 0;");
    let msg = err(&short);
    assert!(
        msg.contains("bad.m:14: branchdc row 1 has 5 columns, at least 9"),
        "{msg}"
    );
    // An island without a voltage-setting bus is a validation error, with the file.
    let msg = err(&GOOD.replace("  1 2 1 0 0 1", "  1 1 1 0 0 1"));
    assert!(msg.starts_with("bad.m: "), "{msg}");
    assert!(matches!(
        import(
            &GOOD.replace("  1 2 1 0 0 1", "  1 1 1 0 0 1"),
            "x",
            &ImportOptions::default()
        ),
        Err(MatacdcError::Invalid { .. })
    ));
}

#[test]
fn garbage_never_panics() {
    let mut texts: Vec<String> = Vec::new();
    for n in 0..GOOD.len() {
        if GOOD.is_char_boundary(n) {
            texts.push(GOOD[..n].to_string());
        }
    }
    let junk = [
        "", "[", "]", ";", "...", "%", "-", "+", ".", "e", "=", "\0", "é", "1e", "-.", "inf", "'", "(", "\n",
    ];
    let bytes: Vec<char> = GOOD.chars().collect();
    for k in 0..bytes.len() {
        for j in junk {
            let mut s: String = bytes[..k].iter().collect();
            s.push_str(j);
            s.extend(&bytes[k + 1..]);
            texts.push(s);
        }
    }
    texts.push("function".into());
    texts.push("x = [1 2; 3 4]".into());
    texts.push("busdc = [".into());
    texts.push("... \n...".into());
    texts.push(GOOD.replace("0.05", "1e-320"));
    texts.push(GOOD.replace("320", "1e300"));
    texts.push(GOOD.replace("100;", "1e-300;"));
    for t in &texts {
        for losses in [false, true] {
            if let Ok(imported) = import(
                t,
                "g.m",
                &ImportOptions {
                    converter_losses: losses,
                },
            ) {
                let _ = imported.grid.solve(&SolveOptions::default());
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Round trip.
// ---------------------------------------------------------------------------------------------

/// Every PFC blocked (the form `PfcExport::Blocked` writes).
fn all_blocked(grid: &Grid) -> Grid {
    let hvdcflow::GridParts {
        name,
        bases,
        buses,
        lines,
        mut pfcs,
        dcdcs,
        ..
    } = grid.clone().into_parts();
    for p in &mut pfcs {
        p.mode = PfcMode::Blocked;
        p.n_h = 0.0;
    }
    Grid::with_dcdcs(name, bases, buses, lines, pfcs, dcdcs).unwrap()
}

fn without_shunt(grid: &Grid) -> Grid {
    let hvdcflow::GridParts {
        name,
        bases,
        buses,
        mut lines,
        pfcs,
        dcdcs,
        ..
    } = grid.clone().into_parts();
    for l in &mut lines {
        l.g_us_per_km = 0.0;
    }
    Grid::with_dcdcs(name, bases, buses, lines, pfcs, dcdcs).unwrap()
}

/// Exports, imports and compares the solutions bus by bus and line by line; returns the largest
/// voltage difference.
fn round_trip(grid: &Grid, reference: &Grid) -> f64 {
    let exported = export(
        grid,
        &ExportOptions {
            pfc: PfcExport::Blocked,
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", grid.name()));
    let back = import(&exported.text, "exported.m", &ImportOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}\n{}", grid.name(), exported.text));
    println!(
        "{}: {} warnings: {:?}",
        grid.name(),
        exported.warnings.len(),
        exported.warnings
    );
    let a = solve(reference);
    let b = solve(&back.grid);
    let mut worst: f64 = 0.0;
    // The imported bus of a MATACDC number: named by the number, or by the `number -> id` table
    // (the buses numbered 1..N in order).
    let renumbered = exported.text.contains("% bus number -> hvdcflow bus id");
    let back_id = |n: u64| {
        if renumbered {
            back.grid.buses()[n as usize - 1].id.clone()
        } else {
            n.to_string()
        }
    };
    for (id, number) in &exported.bus_numbers {
        let d = (v(&a, id) - v(&b, &back_id(*number))).abs();
        worst = worst.max(d);
        assert!(d <= 1e-12, "{}: bus {id} ({number}): {d:e}", grid.name());
    }
    assert_eq!(
        exported.bus_numbers.len(),
        reference.buses().iter().filter(|b| b.in_service).count()
    );
    // Lines in order, except those between merged buses.
    let number = |id: &str| {
        exported
            .bus_numbers
            .iter()
            .find(|(b, _)| b == id)
            .map(|(_, n)| *n)
    };
    let kept: Vec<_> = reference
        .lines()
        .iter()
        .filter(|l| number(&l.from).is_some() && number(&l.to).is_some() && number(&l.from) != number(&l.to))
        .collect();
    assert_eq!(kept.len(), back.grid.lines().len(), "{}", grid.name());
    for (l, m) in kept.iter().zip(back.grid.lines()) {
        let (pa, pb) = (a.line(&l.id).unwrap().p_from_pu, b.line(&m.id).unwrap().p_from_pu);
        // A flow is a voltage difference over a small r: 1e-12 pu of voltage is up to 1e-10 here.
        assert!(
            (pa - pb).abs() <= 1e-10,
            "{}: line {}: {pa} vs {pb}",
            grid.name(),
            l.id
        );
    }
    println!("{}: largest voltage difference {worst:e} pu", grid.name());
    worst
}

#[test]
fn round_trip_dcs3_with_spdc_blocked() {
    let grid = common::dcs3();
    assert!(matches!(
        export(&grid, &ExportOptions::default()),
        Err(MatacdcError::Export { .. })
    ));
    let exported = export(
        &grid,
        &ExportOptions {
            pfc: PfcExport::Blocked,
        },
    )
    .unwrap();
    assert!(exported.text.contains("%   1 -> Bb-A1"), "{}", exported.text);
    assert!(exported
        .warnings
        .iter()
        .any(|w| w.contains("SPDC-1") && w.contains("blocked")));
    assert!(exported.warnings.iter().any(|w| w.contains("numbered 1..N")));
    round_trip(&grid, &all_blocked(&grid));
}

#[test]
fn round_trip_dcs3_shunt_drops_the_shunt() {
    let grid = common::dcs3_shunt();
    let exported = export(
        &grid,
        &ExportOptions {
            pfc: PfcExport::Blocked,
        },
    )
    .unwrap();
    assert!(exported.warnings.iter().any(|w| w.contains("shunt")));
    round_trip(&grid, &all_blocked(&without_shunt(&grid)));
}

#[test]
fn round_trip_test_cases() {
    let dir = common::path("tests/cases");
    let mut done = 0;
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    names.sort();
    for path in names
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
    {
        let text = std::fs::read_to_string(path).unwrap();
        let Ok(grid) = parse_case(&text, &path.display().to_string()) else {
            continue;
        };
        if !grid.dcdcs().is_empty() {
            continue;
        }
        round_trip(&grid, &all_blocked(&without_shunt(&grid)));
        done += 1;
    }
    assert!(done >= 7, "only {done} cases");
}

#[test]
fn round_trip_generated_grids() {
    for (n, seed, pfcs) in [(5, 1, 0), (30, 2, 0), (80, 3, 2), (200, 4, 4)] {
        let grid = generate(&GenerateOptions::new(n, seed).with_pfcs(pfcs)).unwrap();
        round_trip(&grid, &all_blocked(&without_shunt(&grid)));
    }
}

#[test]
fn round_trip_of_the_matacdc_cases() {
    for name in [
        "p2p_link.m",
        "meshed3_droop.m",
        "meshed3_deadband.m",
        "two_grids.m",
        "outages.m",
    ] {
        let grid = load(name).grid;
        let exported = export(&grid, &ExportOptions::default()).unwrap();
        // Numeric ids are kept: no table.
        assert!(!exported.text.contains("->"), "{name}");
        round_trip(&grid, &grid);
    }
}

#[test]
fn export_renumbers_and_keeps_numeric_ids() {
    let grid = load("two_grids.m").grid;
    let exported = export(&grid, &ExportOptions::default()).unwrap();
    let numbers: Vec<u64> = exported.bus_numbers.iter().map(|(_, n)| *n).collect();
    assert_eq!(numbers, [1, 2, 3, 4, 5]);
    assert!(
        exported.text.contains("    3 3 1 0.0 1.02 300.0"),
        "{}",
        exported.text
    );
}

// ---------------------------------------------------------------------------------------------
// Command line.
// ---------------------------------------------------------------------------------------------

#[test]
fn cli_import_writes_a_case_that_solves() {
    let (code, toml, err) = run_lossy(&["import-matacdc", "tests/cases/matacdc/meshed3_deadband.m"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: tests/cases/matacdc/meshed3_deadband.m: not used by the DC power flow"),
        "{err}"
    );
    let grid = parse_case(&toml, "imported.toml").unwrap();
    assert_eq!(grid, load("meshed3_deadband.m").grid);
    let (code, _, err) = run_lossy(&[
        "import-matacdc",
        "tests/cases/matacdc/p2p_link.m",
        "--quiet",
        "--converter-losses",
    ]);
    assert_eq!((code, err.as_str()), (0, ""));
}

#[test]
fn cli_import_rejects_a_bad_file_with_exit_1() {
    let dir = Temp::new("matacdc");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.m");
    std::fs::write(&bad, GOOD.replace("0.05 0 0", "NaN 0 0")).unwrap();
    let (code, out, err) = run_lossy(&["import-matacdc", bad.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 1);
    assert!(out.is_empty());
    assert!(
        err.starts_with("error: ") && err.contains("bad.m:14:") && err.contains("NaN"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    let (code, _, err) = run_lossy(&["import-matacdc", dir.join("missing.m").to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    // Not UTF-8: read as Windows-1252, where 0xff 0xfe are `ÿþ`, not an assignment.
    std::fs::write(&bad, [0xffu8, 0xfe, b'\n']).unwrap();
    let (code, _, err) = run_lossy(&["import-matacdc", bad.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("bad.m:1: expected an assignment"), "{err}");
}

#[test]
fn cli_export_refuses_a_pfc_unless_blocked() {
    let (code, out, err) = run_lossy(&["export-matacdc", "data/cigre_dcs3.toml"]);
    assert_eq!(code, 1);
    assert!(out.is_empty());
    assert!(
        err.contains("SPDC-1") && err.contains("MATACDC has no power flow controller"),
        "{err}"
    );
    let (code, text, err) = run_lossy(&["export-matacdc", "data/cigre_dcs3.toml", "--pfc", "blocked"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("written as blocked"), "{err}");
    let back = import(&text, "cli.m", &ImportOptions::default()).unwrap();
    let pf = solve(&back.grid);
    // Table II (README), at the original names (read back from the `number -> id` table).
    assert_close("Bb-B1", v(&pf, "Bb-B1"), 1.0010572, 5e-8);
    assert_close("Bb-D1", v(&pf, "Bb-D1"), 1.0079869, 5e-8);
    let (code, _, err) = run_lossy(&["export-matacdc", "data/cigre_dcs3.toml", "--pfc", "sometimes"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn export_of_an_out_of_service_bus_and_a_dcdc() {
    let hvdcflow::GridParts {
        name,
        bases,
        mut buses,
        lines,
        pfcs,
        ..
    } = load("outages.m").grid.into_parts();
    buses[3].in_service = false;
    let grid = Grid::with_dcdcs(name, bases, buses, lines, pfcs, Vec::new()).unwrap();
    let exported = export(&grid, &ExportOptions::default()).unwrap();
    assert!(exported
        .warnings
        .iter()
        .any(|w| w.contains("out of service") && w.contains('4')));
    assert!(!exported.text.contains("    4 4 1"), "{}", exported.text);
    round_trip(&grid, &grid);

    // A fixed unit-ratio DC/DC between buses of one base is merged with --pfc blocked only.
    let hvdcflow::GridParts {
        name,
        bases,
        mut buses,
        lines,
        pfcs,
        ..
    } = load("p2p_link.m").grid.into_parts();
    let mut extra = buses[1].clone();
    extra.id = "3".into();
    extra.kind = BusKind::P { p_mw: -100.0 };
    buses.push(extra);
    let dcdc = hvdcflow::Dcdc {
        id: "DC1".into(),
        input: "2".into(),
        output: "3".into(),
        mode: hvdcflow::DcdcMode::Fixed,
        ratio: 1.0,
        ratio_min: None,
        ratio_max: None,
        rating_mw: None,
        in_service: true,
    };
    let grid = Grid::with_dcdcs(
        name.clone(),
        bases,
        buses.clone(),
        lines.clone(),
        pfcs.clone(),
        vec![dcdc.clone()],
    )
    .unwrap();
    assert!(matches!(
        export(&grid, &ExportOptions::default()),
        Err(MatacdcError::Export { .. })
    ));
    let exported = export(
        &grid,
        &ExportOptions {
            pfc: PfcExport::Blocked,
        },
    )
    .unwrap();
    assert!(exported.warnings.iter().any(|w| w.contains("DC1")));
    assert!(exported.text.contains("    2 2 1 300.0 "), "{}", exported.text);
    round_trip(&grid, &grid);
    let ratio = hvdcflow::Dcdc { ratio: 1.01, ..dcdc };
    let grid = Grid::with_dcdcs(name, bases, buses, lines, pfcs, vec![ratio]).unwrap();
    let e = export(
        &grid,
        &ExportOptions {
            pfc: PfcExport::Blocked,
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("DC1"), "{e}");
}

/// Two blocked PFCs in a chain (a -> b -> c, listed output-first) merge three buses into one whose
/// representative is the droop bus `c`, not the first bus of the group; the line a-b joins two
/// merged buses and is left out. The text is the one `export` wrote before it was split into
/// stages (with its own union-find), byte for byte.
#[test]
fn export_merges_a_chain_of_two_blocked_pfcs_as_before() {
    let grid = parse_case(
        r#"[grid]
name = "chain of two blocked PFCs"
base_power_mw = 100.0
base_voltage_kv = 640.0
configuration = "bipolar"

[[bus]]
id = "s"
type = "slack"
v_pu = 1.01

[[bus]]
id = "x"
type = "p"
p_mw = -40.0

[[bus]]
id = "c"
type = "droop"
v_set_pu = 1.0
p_set_mw = 20.0
droop_pu = 0.05

[[bus]]
id = "b"
type = "p"
p_mw = -30.0

[[bus]]
id = "a"
type = "p"
p_mw = 15.0

[[line]]
id = "s-x"
from = "s"
to = "x"
r_pu = 0.01

[[line]]
id = "x-a"
from = "x"
to = "a"
r_pu = 0.02
rated_current_ka = 1.5

[[line]]
id = "b-s"
from = "b"
to = "s"
r_pu = 0.03

[[line]]
id = "c-x"
from = "c"
to = "x"
r_pu = 0.04

[[line]]
id = "a-b"
from = "a"
to = "b"
r_pu = 0.05

[[pfc]]
id = "P2"
input = "b"
output = "c"
mode = "blocked"

[[pfc]]
id = "P1"
input = "a"
output = "b"
mode = "blocked"
"#,
        "chain.toml",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let exported = export(
        &grid,
        &ExportOptions {
            pfc: PfcExport::Blocked,
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let numbers: Vec<(&str, u64)> = exported
        .bus_numbers
        .iter()
        .map(|(id, n)| (id.as_str(), *n))
        .collect();
    assert_eq!(numbers, [("s", 1), ("x", 2), ("c", 3), ("b", 3), ("a", 3)]);
    let expected = "\
function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = chain_of_two_blocked_PFCs
% Written by hvdcflow from the case \"chain of two blocked PFCs\": DC grid only. The AC-side columns of convdc
% (BUSAC_I, P_g, Q_g, Vtar, impedances, basekVac, limits, losses) are placeholders.
% bus number -> hvdcflow bus id
%   1 -> s
%   2 -> x
%   3 -> c
baseMVAac = 100.0;
baseMVAdc = 100.0;
pol = 2;

%% DC buses: busdc_i busac_i grid Pdc Vdc basekVdc Vdcmax Vdcmin Cdc
busdc = [
    1 1 1 0.0 1.01 320.0 1.1 0.9 0;
    2 2 1 40.0 1.0 320.0 1.1 0.9 0;
    3 3 1 15.0 1.0 320.0 1.1 0.9 0;
];

%% converters: bus type_dc type_ac P_g Q_g Vtar rtf xtf bf rc xc basekVac Vmmax Vmmin Imax status LossA LossB LossCrec LossCinv droop Pdcset Vdcset dVdcset
convdc = [
    1 2 1 0 0 1 0 0.1 0 0 0.1 320.0 1.1 0.9 1.1 1 0 0 0 0 0 0 1.01 0;
    3 3 1 0 0 1 0 0.1 0 0 0.1 320.0 1.1 0.9 1.1 1 0 0 0 0 0.0005 -20.0 1.0 0.0;
];

%% branches: fbusdc tbusdc r l c rateA rateB rateC status
branchdc = [
    1 2 0.02 0 0 0.0 0.0 0.0 1;  % s-x
    2 3 0.04 0 0 960.0 960.0 960.0 1;  % x-a
    3 1 0.06 0 0 0.0 0.0 0.0 1;  % b-s
    3 2 0.08 0 0 0.0 0.0 0.0 1;  % c-x
];
";
    assert_eq!(exported.text, expected, "\n{}", exported.text);
    assert_eq!(
        exported.warnings,
        [
            "pfc \"P2\" (blocked): buses \"c\" and \"b\" become one MATACDC bus",
            "pfc \"P1\" (blocked): buses \"b\" and \"a\" become one MATACDC bus",
            "bus ids are not all positive whole numbers: the buses are numbered 1..N in case order (the table at the top of the file maps numbers to ids)",
            "lines between buses merged into one are not written (they carry no current with n_H = 0): a-b",
            "MATACDC branches have no ids: each line id is written as a comment after its row",
        ]
    );
}

// ---------------------------------------------------------------------------------------------
// Issue 13: MatACDC's own files, and round trips that keep names.
// ---------------------------------------------------------------------------------------------

/// MatACDC's own DC cases are Windows-1252 (an en dash, byte 0x96, in a citation): such a file is
/// read as Windows-1252 with one warning line on standard error.
#[test]
fn cli_import_reads_a_windows_1252_file() {
    let path = "tests/cases/matacdc/mtdc_droop_cp1252.m";
    let bytes = std::fs::read(common::path(path)).unwrap();
    assert!(std::str::from_utf8(&bytes).is_err() && bytes.contains(&0x96));
    let (code, toml, err) = run_lossy(&["import-matacdc", path]);
    assert_eq!(code, 0, "{err}");
    let warning = format!("warning: {path}: the file is not UTF-8 (first invalid byte at line 6, offset 356); read as Windows-1252");
    assert_eq!(
        err.lines().filter(|l| l.contains("Windows-1252")).count(),
        1,
        "{err}"
    );
    assert!(err.lines().any(|l| l == warning), "{err}");
    let grid = parse_case(&toml, "imported.toml").unwrap();
    assert_eq!(grid.buses().len(), 3);
    solve(&grid);
    let (code, _, err) = run_lossy(&["import-matacdc", path, "--quiet"]);
    assert_eq!((code, err.as_str()), (0, ""));
}

/// `import-matacdc -` reads standard input, named `<stdin>` in messages.
#[test]
fn cli_import_reads_standard_input() {
    let text = std::fs::read(common::path("tests/cases/matacdc/meshed3_droop.m")).unwrap();
    let out = run_with_stdin(&["import-matacdc", "-"], &text);
    let toml = assert_success(&out);
    assert_eq!(
        parse_case(&toml, "stdin.toml").unwrap(),
        load("meshed3_droop.m").grid
    );
    assert!(stderr(&out).contains("warning: <stdin>: "), "{}", stderr(&out));
    let out = run_with_stdin(&["import-matacdc", "-"], b"busdc = [1 2");
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).starts_with("error: <stdin>:1: "), "{}", stderr(&out));
}

/// Droop constants come out as typed (0.0070 · 100 is 0.7, not 0.7000000000000001), and a
/// product of numbers with at most 15 digits in general.
#[test]
fn droop_values_come_out_as_typed() {
    let (code, toml, err) = run_lossy(&["import-matacdc", "tests/cases/matacdc/mtdc_droop_cp1252.m", "-q"]);
    assert_eq!(code, 0, "{err}");
    for want in [
        "droop_pu = 0.5\n",
        "droop_pu = 0.7\n",
        "p_set_mw = 58.6274\n",
        "p_set_mw = -21.9013\n",
    ] {
        assert!(toml.contains(want), "{want}: {toml}");
    }
    assert!(!toml.contains("0000000"), "{toml}");
    // Droop and PDC that add up with round-off, at another base.
    for (droop, base, want) in [
        (0.0070, 100.0, 0.7),
        (0.0013, 30.0, 0.039),
        (0.123456789012345, 10.0, 1.23456789012345),
    ] {
        let text = GOOD
            .replace(
                "baseMVAac = 100;\nbaseMVAdc = 100;",
                &format!("baseMVAac = {base};\nbaseMVAdc = {base};"),
            )
            .replace(
                "1 2 1 0 0 1 0 0.1 0 0 0.1 345 1.1 0.9 1.1 1 0 0 0 0;",
                "1 2 1 0 0 1 0 0.1 0 0 0.1 345 1.1 0.9 1.1 1 0 0 0 0 0 0 1 0;",
            )
            .replace(
                "2 1 1 50 0 1 0 0.1 0 0 0.1 345 1.1 0.9 1.1 1 0 0 0 0;",
                &format!("2 3 1 0 0 1 0 0.1 0 0 0.1 345 1.1 0.9 1.1 1 0 0 0 0 {droop} 0.1 1.0 0;"),
            )
            .replace("2 2 1 0 1 320", "2 2 1 0.2 1 320");
        let grid = import(&text, "droop.m", &ImportOptions::default()).unwrap().grid;
        match grid.buses()[1].kind {
            BusKind::Droop {
                droop_pu, p_set_mw, ..
            } => {
                assert_eq!(droop_pu, want, "{droop} · {base}");
                assert_eq!(p_set_mw, -0.3, "−0.1 − 0.2");
            }
            ref k => panic!("{k:?}"),
        }
        // And back: DROOP as typed.
        let back = export(&grid, &ExportOptions::default()).unwrap().text;
        assert!(back.contains(&format!(" {droop:?} ")), "{back}");
    }
}

/// `VDCMAX` and `VDCMIN` are the bus voltage band: the grid's when every bus gives the same, each
/// bus's own otherwise; export writes them back.
#[test]
fn voltage_band_imports_and_round_trips() {
    let grid = load("mtdc_droop_cp1252.m").grid;
    assert_eq!(grid.voltage_limits(), (0.9, 1.1));
    let bands: Vec<_> = grid.bus_ixs().map(|b| grid.bus_voltage_limits(b)).collect();
    assert_eq!(bands, [(0.9, 1.1), (0.9, 1.1), (0.95, 1.05)]);
    let text = export(&grid, &ExportOptions::default()).unwrap().text;
    assert!(text.contains("    3 3 1 0.0 0.9978 345.0 1.05 0.95 0;"), "{text}");
    assert_eq!(
        import(&text, "back.m", &ImportOptions::default())
            .unwrap()
            .grid
            .bus_voltage_limits(hvdcflow::BusIx(2)),
        (0.95, 1.05)
    );
    // One band for all: the grid's, written once in the TOML case.
    let one = GOOD.replace("1.1 0.9 0;", "1.08 0.93 0;");
    let grid = import(&one, "one.m", &ImportOptions::default()).unwrap().grid;
    assert_eq!(grid.voltage_limits(), (0.93, 1.08));
    assert!(grid
        .buses()
        .iter()
        .all(|b| b.v_min_pu.is_none() && b.v_max_pu.is_none()));
    let toml = hvdcflow::to_toml(&grid);
    assert!(toml.contains("v_min_pu = 0.93\nv_max_pu = 1.08\n"), "{toml}");
    let text = export(&grid, &ExportOptions::default()).unwrap().text;
    assert_eq!(text.matches(" 1.08 0.93 0;").count(), 2, "{text}");
    // 0 0: no band (the default); a bad band names the row and column.
    let none = GOOD.replacen("1.1 0.9 0;", "0 0 0;", 1);
    let imported = import(&none, "none.m", &ImportOptions::default()).unwrap();
    assert_eq!(imported.grid.bus_voltage_limits(hvdcflow::BusIx(0)), (0.9, 1.1));
    assert!(imported
        .warnings
        .iter()
        .any(|w| w.contains("VDCMAX and VDCMIN 0")));
    let e = err(&GOOD.replacen("1.1 0.9 0;", "0.9 1.1 0;", 1));
    assert!(
        e.contains("bad.m:6: busdc row 1, column 7 (VDCMAX) = 0.9: must be above VDCMIN"),
        "{e}"
    );
    let e = err(&GOOD.replacen("1.1 0.9 0;", "1.1 -1 0;", 1));
    assert!(
        e.contains("busdc row 1, column 8 (VDCMIN) = -1: must be positive"),
        "{e}"
    );
}

/// An AC case (MATPOWER's bus, gen, branch; MatACDC's Cases/PowerflowAC) is refused with one
/// clear message; a MATPOWER `mpc.version = '2'`, cell arrays and AC matrices next to the DC part
/// are skipped, and the DC part imported.
#[test]
fn ac_cases_are_refused_and_ac_parts_skipped() {
    let (code, out, stderr) = run_lossy(&["import-matacdc", "tests/cases/matacdc/ac_case.m"]);
    assert_eq!(code, 1);
    assert!(out.is_empty());
    assert_eq!(
        stderr.trim_end(),
        "error: tests/cases/matacdc/ac_case.m: this is an AC case (it assigns `bus`, `gen`, `branch` and no busdc); only the DC part (busdc, convdc, branchdc) is read: give the DC case file (MatACDC's Cases/PowerflowAC/ holds the AC ones, Cases/PowerflowDC/ the DC ones)"
    );
    let mpc = "function mpc = case5\nmpc.version = '2';\nmpc.baseMVA = 100;\nmpc.bus = [\n 1 3 0 0 0 0 1 1.06 0 345 1 1.1 0.9;\n];\nmpc.bus_name = { 'Bus 1'; \"it's\" };\n";
    let e = err(mpc);
    assert!(
        e.starts_with("bad.m: this is an AC case (it assigns `mpc.bus`"),
        "{e}"
    );
    let e = err("function mpc = c\nmpc.version = '2';\nmpc.busdc = [1 1 1 0 1 345 1.1 0.9 0];\n");
    assert!(e.contains("PowerModelsACDC"), "{e}");
    // Both parts: the DC one is read.
    let both = format!("{GOOD}\nmpc.version = '2';  % a comment with 'quotes'\nmpc.gen = [1 0 0 500 -500 1.06 100 1 250 10; 2 40 0 300 -300 1 100 1 300 10];\nmpc.bus_name = {{ 'a', 'b' }};\n");
    let imported = import(&both, "both.m", &ImportOptions::default()).unwrap();
    assert_eq!(
        imported.grid,
        import(GOOD, "t.m", &ImportOptions::default()).unwrap().grid
    );
    assert!(
        imported
            .warnings
            .iter()
            .any(|w| w.contains("mpc.version, mpc.gen, mpc.bus_name")),
        "{:?}",
        imported.warnings
    );
    // A string where a DC number belongs, and a string left open.
    let e = err(&GOOD.replace("pol = 2;", "pol = '2';"));
    assert!(
        e.contains("bad.m:4: `pol =` must be followed by a number or a matrix `[...]`, found a string"),
        "{e}"
    );
    let e = err(&format!("{GOOD}\nname = 'open\n"));
    assert!(
        e.contains("a string opened with ' is not closed on its line"),
        "{e}"
    );
}

/// Bus numbers above 2^53 are not exactly representable as doubles (MATLAB's numbers):
/// 9007199254740993 and 9007199254740992 would merge, so they are refused as written.
#[test]
fn bus_numbers_above_2_pow_53_are_refused_as_written() {
    let big = GOOD
        .replace("  1 1 1 0 1 320", "  9007199254740993 1 1 0 1 320")
        .replace("  2 2 1 0 1 320", "  9007199254740992 2 1 0 1 320");
    let e = err(&big);
    assert_eq!(
        e,
        "bad.m:6: busdc row 1, column 1 (BUSDC_I) = 9007199254740993: a bus number above 2^53 = 9007199254740992 is not exactly representable (MATLAB holds it as a double, 9.007199254740992e15, and would merge it with its neighbours); renumber the buses"
    );
    // 2^53 itself is exact.
    let edge = GOOD
        .replace("  1 1 1 0 1 320", "  9007199254740992 1 1 0 1 320")
        .replace("1 2 1 0 0 1 0 0.1", "9007199254740992 2 1 0 0 1 0 0.1")
        .replace("  1 2 0.05", "  9007199254740992 2 0.05");
    let grid = import(&edge, "edge.m", &ImportOptions::default()).unwrap().grid;
    assert_eq!(grid.buses()[0].id, "9007199254740992");
    // A fraction that a double would round to a whole number.
    let e = err(&GOOD.replace("  2 2 1 0 1 320", "  4503599627370494.8 2 1 0 1 320"));
    assert!(
        e.contains("(BUSDC_I) = 4503599627370494.8: must be a positive whole number"),
        "{e}"
    );
    // Written as 2.0 or 2e0: the same bus.
    let grid = import(
        &GOOD
            .replace("  2 1 1 50", "  2e0 1 1 50")
            .replace("  1 2 0.05", "  1 2.0 0.05"),
        "e.m",
        &ImportOptions::default(),
    )
    .unwrap()
    .grid;
    assert_eq!(grid.lines()[0].to, "2");
}

/// `export-matacdc --pfc blocked` then `import-matacdc`: the bus ids (from the `% number -> id`
/// table), the line ids (the comment after each branch row) and the case name come back.
#[test]
fn cli_round_trip_keeps_bus_and_line_ids() {
    let (code, m, err) = run_lossy(&["export-matacdc", "data/cigre_dcs3.toml", "--pfc", "blocked"]);
    assert_eq!(code, 0, "{err}");
    let file = Temp::with("dcs3.m", &m);
    let (code, toml, err) = run_lossy(&["import-matacdc", file.path()]);
    assert_eq!(code, 0, "{err}");
    let back = parse_case(&toml, "back.toml").unwrap();
    let original = common::dcs3();
    assert_eq!(back.name(), original.name());
    // Every bus but Bb-B4s (merged into Bb-B4 by the blocked SPDC-1) keeps its id.
    let ids: Vec<&str> = back.buses().iter().map(|b| b.id.as_str()).collect();
    let want: Vec<&str> = original
        .buses()
        .iter()
        .map(|b| b.id.as_str())
        .filter(|id| *id != "Bb-B4s")
        .collect();
    assert_eq!(ids, want);
    let lines: Vec<(&str, &str, &str)> = back
        .lines()
        .iter()
        .map(|l| (l.id.as_str(), l.from.as_str(), l.to.as_str()))
        .collect();
    let want: Vec<(&str, &str, &str)> = original
        .lines()
        .iter()
        .map(|l| {
            (
                l.id.as_str(),
                l.from.as_str(),
                if l.to == "Bb-B4s" { "Bb-B4" } else { l.to.as_str() },
            )
        })
        .collect();
    assert_eq!(lines, want);
    assert!(!err.contains("ignored"), "{err}");
    // Table II at the original names.
    let pf = solve(&back);
    assert_close("Bb-B1", v(&pf, "Bb-B1"), 1.0010572, 5e-8);
    // A table or comments that do not match the file: ignored, no error.
    let edited = m
        .replace("%   7 -> Bb-E1", "%   9 -> Bb-E1")
        .replace("  % A1-B1", "  % A1-C2");
    let imported = import(&edited, "edited.m", &ImportOptions::default()).unwrap();
    let ids: Vec<&str> = imported.grid.buses().iter().map(|b| b.id.as_str()).collect();
    assert_eq!(ids, ["1", "2", "3", "4", "5", "6", "7"]);
    assert_eq!(imported.grid.lines()[0].id, "1-5");
    assert!(imported
        .warnings
        .iter()
        .any(|w| w.contains("table does not match")));
    assert!(imported
        .warnings
        .iter()
        .any(|w| w.contains("line ids after the branchdc rows")));
    // Without hvdcflow's first line, comments after rows are not ids.
    let foreign = m.replacen("% Written by hvdcflow", "% Written by hand", 1);
    let imported = import(&foreign, "foreign.m", &ImportOptions::default()).unwrap();
    assert_eq!(imported.grid.lines()[0].id, "1-5");
    assert_eq!(imported.grid.buses()[0].id, "1");
}

/// The refusals name the element, what MATACDC lacks and what to do: a PFC names `--pfc blocked`;
/// CIGRE B4's power-mode DC/DC says that MATACDC has no DC/DC converter nor any element that
/// sets a power between DC buses; a fixed ratio other than 1 says why it cannot be merged.
#[test]
fn cli_export_refusals_say_why() {
    let (code, out, err) = run_lossy(&["export-matacdc", "data/cigre_dcs3.toml"]);
    assert_eq!((code, out.as_str()), (1, ""));
    assert_eq!(
        err.trim_end(),
        "error: data/cigre_dcs3.toml: pfc \"SPDC-1\": MATACDC has no power flow controller; export it as blocked (n_H = 0, its two buses merged into one: the option `--pfc blocked`, `PfcExport::Blocked` in the library), or take it out of service (in_service = false)"
    );
    for pfc in ["refuse", "blocked"] {
        let (code, out, err) = run_lossy(&["export-matacdc", "data/cigre_b4.toml", "--pfc", pfc]);
        assert_eq!((code, out.as_str()), (1, ""));
        assert_eq!(
            err.trim_end(),
            "error: data/cigre_b4.toml: dcdc \"Cd-B1\" between \"Bb-B1s\" and \"Bb-B1\": MATACDC has no DC/DC converter, and no element that sets the power between two DC buses (this one carries 600 MW in power mode); take it out of service (in_service = false) to export the DC grids on its two sides without it (each then needs its own slack or droop bus), or write its power as two injections yourself (p_mw − 600 at \"Bb-B1s\", + 600 at \"Bb-B1\") where its ratio limits do not bind"
        );
    }
    // Fixed ratio: 1 between buses of one base needs --pfc blocked; any other is refused.
    let base = "[grid]\nbase_power_mw = 100\nbase_voltage_kv = 640\nconfiguration = \"bipolar\"\n\n[[bus]]\nid = \"a\"\ntype = \"slack\"\nv_pu = 1.0\n\n[[bus]]\nid = \"b\"\ntype = \"p\"\np_mw = -100\nBASE\n\n[[dcdc]]\nid = \"D\"\ninput = \"a\"\noutput = \"b\"\nmode = \"fixed\"\nRATIO\n";
    let unit = Temp::with(
        "unit.toml",
        base.replace("BASE\n", "").replace("RATIO\n", "ratio = 1.0\n"),
    );
    let (code, _, err) = run_lossy(&["export-matacdc", unit.path()]);
    assert_eq!(code, 1);
    assert!(err.contains("dcdc \"D\" between \"a\" and \"b\": MATACDC has no DC/DC converter; with fixed ratio 1 between buses of one base it is written exactly as one merged bus with the option `--pfc blocked`"), "{err}");
    let (code, m, err) = run_lossy(&["export-matacdc", unit.path(), "--pfc", "blocked"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("dcdc \"D\" (fixed ratio 1): buses \"b\" and \"a\" become one MATACDC bus"),
        "{err}"
    );
    assert!(
        m.contains("busdc = [\n    1 1 1 100.0 1.0 320.0 1.1 0.9 0;\n];"),
        "{m}"
    );
    let half = Temp::with(
        "half.toml",
        base.replace("BASE\n", "base_voltage_kv = 320\n")
            .replace("RATIO\n", "ratio = 0.5\n"),
    );
    let (code, _, err) = run_lossy(&["export-matacdc", half.path(), "--pfc", "blocked"]);
    assert_eq!(code, 1);
    assert!(err.contains("dcdc \"D\" between \"a\" and \"b\": MATACDC has no DC/DC converter; a fixed-ratio one is written exactly only as one merged bus, which needs ratio 1 between buses of one voltage base (this one: ratio 0.5 kV/kV, 640 kV to 320 kV, which would put one bus on two voltage bases); take it out of service"), "{err}");
}
