//! Cross-checks the solver against an independent reference implementation.
//!
//! Every `tests/cases/NAME.toml` that has a `tests/cases/NAME.expected.json` is solved with the
//! public API and compared with the fixture. The fixtures were produced by
//! `tests/reference/independent_solver.py`, a pure-Python solver written from the specification
//! without reading `src/`, with a different formulation: the voltages of *both* terminals of every
//! PFC, the device power of every PFC and `n_H` of every power-mode PFC are unknowns, and every
//! non-slack bus keeps its own power balance (no merging of a PFC's two buses). Regenerate a
//! fixture with
//! `python3 tests/reference/independent_solver.py tests/cases/NAME.toml --fixture > tests/cases/NAME.expected.json`.
//!
//! Tolerances: both solutions are Newton–Raphson solutions driven to a mismatch below 1e-12 pu,
//! so each is within about 1e-12 / G of the exact state (G ~ 1e2..1e3 pu on these grids, i.e.
//! 1e-14 pu in voltage) plus rounding. Voltages and `n_H` must therefore agree to 1e-9 and powers
//! (which are G × voltage differences, one to three orders of magnitude more sensitive) to 1e-8.
//! A failure here is a modelling disagreement, not numerical noise: do not loosen these.

use std::collections::BTreeSet;
use std::path::PathBuf;

use serde_json::Value;

use crate::common::json::fixture_num;
use crate::common::path;

/// Voltages (pu) and PFC ratios.
const TOL_V: f64 = 1e-9;
/// Powers (pu).
const TOL_P: f64 = 1e-8;

fn cases_dir() -> PathBuf {
    path("tests/cases")
}

fn check(name: &str, label: &str, got: f64, want: f64, tol: f64, failures: &mut Vec<String>) {
    let dev = (got - want).abs();
    if dev.is_nan() || dev > tol {
        failures.push(format!(
            "{name}: {label}: solver {got:.15e}, reference {want:.15e}, |dev| {dev:.3e} > {tol:e}"
        ));
    }
}

/// Solves `tests/cases/NAME.toml` and compares it with `NAME.expected.json`.
fn run_case(name: &str) {
    let dir = cases_dir();
    let case = dir.join(format!("{name}.toml"));
    let fixture = dir.join(format!("{name}.expected.json"));
    let text = std::fs::read_to_string(&fixture).unwrap_or_else(|e| panic!("{}: {e}", fixture.display()));
    let expected: Value =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", fixture.display()));

    let grid = hvdcflow::load_case(&case).unwrap_or_else(|e| panic!("{}: {e}", case.display()));
    let pf = grid
        .solve(&hvdcflow::SolveOptions::default())
        .unwrap_or_else(|e| panic!("{name}: solve failed: {e}"));

    let mut failures = Vec::new();

    let buses = expected["buses"].as_object().expect("fixture: buses");
    assert_eq!(pf.buses.len(), buses.len(), "{name}: number of buses");
    for (id, want) in buses {
        let got = pf
            .bus(id)
            .unwrap_or_else(|| panic!("{name}: no bus {id} in the result"));
        check(
            name,
            &format!("bus {id} v_pu"),
            got.v_pu,
            fixture_num(&want["v_pu"], "v_pu"),
            TOL_V,
            &mut failures,
        );
        check(
            name,
            &format!("bus {id} p_pu"),
            got.p_pu,
            fixture_num(&want["p_pu"], "p_pu"),
            TOL_P,
            &mut failures,
        );
    }

    let lines = expected["lines"].as_object().expect("fixture: lines");
    assert_eq!(pf.lines.len(), lines.len(), "{name}: number of lines");
    for (id, want) in lines {
        let got = pf
            .line(id)
            .unwrap_or_else(|| panic!("{name}: no line {id} in the result"));
        let (pf_want, pt_want) = (
            fixture_num(&want["p_from_pu"], "p_from_pu"),
            fixture_num(&want["p_to_pu"], "p_to_pu"),
        );
        check(
            name,
            &format!("line {id} p_from_pu"),
            got.p_from_pu,
            pf_want,
            TOL_P,
            &mut failures,
        );
        check(
            name,
            &format!("line {id} p_to_pu"),
            got.p_to_pu,
            pt_want,
            TOL_P,
            &mut failures,
        );
    }

    let pfcs = expected["pfcs"].as_object().expect("fixture: pfcs");
    assert_eq!(pf.pfcs.len(), pfcs.len(), "{name}: number of PFCs");
    for (id, want) in pfcs {
        let got = pf
            .pfc(id)
            .unwrap_or_else(|| panic!("{name}: no pfc {id} in the result"));
        check(
            name,
            &format!("pfc {id} n_h"),
            got.n_h,
            fixture_num(&want["n_h"], "n_h"),
            TOL_V,
            &mut failures,
        );
        // The reference's device power flows input -> output; `PfcResult::p_pu` is documented as
        // the power through the device from output to input.
        if let Some(p) = want.get("p_in_to_out_pu") {
            let p = fixture_num(p, "p_in_to_out_pu");
            check(
                name,
                &format!("pfc {id} p_pu (= -P_d)"),
                got.p_pu,
                -p,
                TOL_P,
                &mut failures,
            );
        }
    }

    check(
        name,
        "losses_pu",
        pf.losses_pu,
        fixture_num(&expected["losses_pu"], "losses_pu"),
        TOL_P,
        &mut failures,
    );

    assert!(
        failures.is_empty(),
        "{} disagreement(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The cases with a named test below; `every_fixture_has_a_test` keeps this list complete.
const CASES: &[&str] = &[
    "two_pfcs",
    "pfc_at_slack",
    "pfc_chain",
    "droop_islands",
    "reversed_orientation",
    "fixed_nh",
    "monopole_ohm",
];

macro_rules! case_tests {
    ($($name:ident),* $(,)?) => {
        $(
            #[test]
            fn $name() {
                run_case(stringify!($name));
            }
        )*
    };
}

case_tests!(
    two_pfcs,
    pfc_at_slack,
    pfc_chain,
    droop_islands,
    reversed_orientation,
    fixed_nh,
    monopole_ohm,
);

#[test]
fn every_fixture_has_a_test() {
    let mut with_fixture = BTreeSet::new();
    for entry in std::fs::read_dir(cases_dir()).expect("tests/cases") {
        let path = entry.expect("dir entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            if cases_dir().join(format!("{stem}.expected.json")).exists() {
                with_fixture.insert(stem);
            }
        }
    }
    let named: BTreeSet<String> = CASES.iter().map(|s| s.to_string()).collect();
    assert_eq!(
        with_fixture, named,
        "every tests/cases/*.toml with an .expected.json needs a named test in tests/paper/independent.rs"
    );
}
