//! Issue 12, item 1: a binding limit is held exactly, on the branch nearest the target, with the
//! other limits, whatever the solver; every reproducer of the issue through the binary, on
//! `data/cigre_dcs3.toml` with SPDC-1's target and limits changed.

use crate::common::cli::run;
use crate::common::json::json;
use crate::common::temp::case_file;
use crate::common::*;
use serde_json::Value;

/// DCS3 with SPDC-1's `p_target_pu = 0.5` replaced by `lines` (the target and the limits).
fn case(name: &str, lines: &str) -> crate::common::temp::Temp {
    let text = dcs3_text();
    let from = "p_target_pu = 0.5                # power flowing out of the line into Bb-B4s";
    assert!(text.contains(from));
    case_file(name, text.replacen(from, lines, 1))
}

/// The JSON document of `solve` with `extra` arguments; its SPDC-1 and the document.
fn solve(path: &str, extra: &[&str]) -> (Value, Value) {
    let mut args = vec!["solve", path, "--format", "json"];
    args.extend_from_slice(extra);
    let out = run(&args);
    let doc = json(&out);
    assert_eq!(out.status.code(), Some(0), "{doc}");
    let pfc = doc["pfcs"][0].clone();
    (pfc, doc)
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} in {v}"))
}

/// Dense and sparse hold the same state, to 1e-9 (both solved to a mismatch of 1e-12 pu).
fn same_with_both_solvers(path: &str) {
    let (d, _) = solve(path, &["--solver", "dense", "--tolerance", "1e-12"]);
    let (s, _) = solve(path, &["--solver", "sparse", "--tolerance", "1e-12"]);
    for key in ["n_h", "converter_mw", "p_line_pu"] {
        assert!(
            (f(&d, key) - f(&s, key)).abs() < 1e-9,
            "{key}: dense {d} sparse {s}"
        );
    }
    assert_eq!(d["at_limit"], s["at_limit"]);
}

#[test]
fn a_rating_equal_to_the_need_is_held_exactly_and_is_no_violation() {
    // Was 0.2000015 MW, listed as a violation of its own rating.
    let c = case("rating_exact.toml", "p_target_pu = 0.2\nrating_mw = 0.2");
    let (p, doc) = solve(c.path(), &[]);
    assert!((f(&p, "converter_mw") - 0.2).abs() < 1e-8, "{p}");
    assert_eq!(p["at_limit"], "rating");
    assert_eq!(doc["violations"].as_array().unwrap().len(), 0, "{doc}");
    // The branch nearest the target (0.2 pu, below the unconstrained 0.37): the line carries 0.276.
    assert!((f(&p, "p_line_pu") - 0.27609).abs() < 1e-4, "{p}");
    same_with_both_solvers(c.path());
}

#[test]
fn a_far_target_is_held_at_the_rating_to_solver_precision() {
    // Was off by 1e-3 pu on the line.
    let c = case("rating_far.toml", "p_target_pu = 1.2\nrating_mw = 4.0");
    let (p, _) = solve(c.path(), &[]);
    assert!((f(&p, "converter_mw") - 4.0).abs() < 4e-8, "{p}");
    assert_eq!(p["target_met"], false);
    same_with_both_solvers(c.path());
}

#[test]
fn a_reversing_target_is_held_on_the_branch_nearest_it() {
    // Was "at_limit rating" with 378 MW through the converter and lines at 118–140 %.
    let c = case("rating_reverse.toml", "p_target_pu = -0.4\nrating_mw = 1.0");
    let (p, doc) = solve(c.path(), &[]);
    assert!((f(&p, "converter_mw") - 1.0).abs() < 1e-8, "{p}");
    assert!(
        f(&p, "p_line_pu") < 0.0,
        "the flow has reversed toward the target: {p}"
    );
    for l in doc["lines"].as_array().unwrap() {
        assert!(f(l, "loading_percent") < 100.0, "{l}");
    }
    same_with_both_solvers(c.path());
    // A tighter rating: the line still carries power toward the target (was +0.331 pu, the wrong
    // sign): the feasible states nearest -0.4 pu lie where the flow through the device reverses.
    let c = case("rating_reverse_tight.toml", "p_target_pu = -0.4\nrating_mw = 0.1");
    let (p, _) = solve(c.path(), &[]);
    assert!((f(&p, "converter_mw") - 0.1).abs() < 1e-8, "{p}");
    assert!(f(&p, "p_line_pu") < 0.0, "{p}");
    same_with_both_solvers(c.path());
}

#[test]
fn a_rating_and_ratio_limits_are_met_together() {
    // Was held at n_h_min with 0.352 MW through a 0.2 MW converter.
    let c = case(
        "rating_and_ratio.toml",
        "p_target_pu = 0.5\nn_h_min = -0.0015\nn_h_max = 0.01\nrating_mw = 0.2",
    );
    let (p, doc) = solve(c.path(), &[]);
    let n = f(&p, "n_h");
    assert!((-0.0015..=0.01).contains(&n), "{p}");
    assert!(f(&p, "converter_mw") <= 0.2 * (1.0 + 1e-8), "{p}");
    assert_eq!(doc["violations"].as_array().unwrap().len(), 0, "{doc}");
    same_with_both_solvers(c.path());
}

#[test]
fn strict_limits_name_the_limit_on_the_targets_side() {
    // 0.5 pu needs n_H = −0.00197: below n_h_min = −0.001. Was reported as n_h_max.
    let c = case("strict_min.toml", "p_target_pu = 0.5\nn_h_max = 0.001");
    let out = run(&["solve", c.path(), "--strict-limits"]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(err.contains("n_h_min = -0.001"), "{err}");
    assert!(!err.contains("n_h_max"), "{err}");
}

#[test]
fn an_initial_ratio_outside_the_limits_is_an_input_error() {
    let c = case("initial_outside.toml", "p_target_pu = 0.5\nn_h_max = 0.01");
    let text = std::fs::read_to_string(c.path())
        .unwrap()
        .replace("n_h = 0.0                        # initial guess", "n_h = 0.02");
    let c = case_file("initial_outside2.toml", text);
    let out = run(&["solve", c.path()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        err.contains("pfc \"SPDC-1\": field n_h = 0.02") && err.contains("n_h_min..=n_h_max"),
        "{err}"
    );
}

#[test]
fn a_converter_that_no_state_allows_is_exit_3_with_the_reason() {
    // n_h_min above 0 with a rating too small for any n_H in the range: no state meets both.
    let c = case(
        "cannot_hold.toml",
        "p_target_pu = 0.5\nn_h_min = 0.001\nn_h_max = 0.003\nrating_mw = 0.01",
    );
    let text = std::fs::read_to_string(c.path())
        .unwrap()
        .replace("n_h = 0.0                        # initial guess", "n_h = 0.002");
    let c = case_file("cannot_hold2.toml", text);
    let out = run(&["solve", c.path()]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(err.contains("no state meets its limits"), "{err}");
}
