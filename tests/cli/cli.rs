//! Integration tests of the `hvdcflow` binary: exit statuses, error messages and output formats, as
//! fixed by the project's interface contract (case file, command line, JSON; kept outside this
//! repository) and by the README.
//!
//! Bad-input tests start from [`BASE`], a small valid case, change one thing with [`variant`], and
//! check the exit status (1 invalid case, 2 bad usage, 3 solve failed) and that standard error names
//! the file, the element, the field and the value, and never shows a panic.

use crate::common::cli::{assert_fails, assert_success, bin, edited, run, stdout};
use crate::common::json::{by_id, json, num};
use crate::common::temp::{case_file, Temp};
use crate::common::{data, dcs3_text};

/// A valid case: slack A, loads/generators B and C, a droop bus D, and PFC-1 between C and Cs
/// holding the flow of line A-Cs. Each line gives its resistance in a different form.
const BASE: &str = r#"[grid]
name = "four-bus test"
base_power_mw = 500.0
base_voltage_kv = 800.0
configuration = "bipolar"

[[bus]]
id = "A"
type = "slack"
v_pu = 1.0

[[bus]]
id = "B"
type = "p"
p_mw = -100.0

[[bus]]
id = "C"
type = "p"
p_mw = 50.0

[[bus]]
id = "Cs"
type = "p"

[[bus]]
id = "D"
type = "droop"
v_set_pu = 1.0
p_set_mw = 20.0
droop_pu = 0.05

[[line]]
id = "A-B"
from = "A"
to = "B"
length_km = 100.0
r_ohm_per_km = 0.0114
circuits = 2
rated_current_ka = 3.5

[[line]]
id = "B-C"
from = "B"
to = "C"
r_pu = 0.0025

[[line]]
id = "A-Cs"
from = "A"
to = "Cs"
r_ohm = 1.14

[[line]]
id = "B-D"
from = "B"
to = "D"
r_pu = 0.004

[[pfc]]
id = "PFC-1"
input = "C"
output = "Cs"
mode = "power"
line = "A-Cs"
at = "Cs"
p_target_pu = 0.05
"#;

/// [`BASE`] with each `(from, to)` replaced (each `from` must occur exactly once) and `extra` appended.
fn variant(edits: &[(&str, &str)], extra: &str) -> String {
    let mut text = edited(BASE, edits);
    text.push_str(extra);
    text
}

/// The 1-based line of `toml` that contains `needle`.
fn line_of(toml: &str, needle: &str) -> usize {
    toml.lines()
        .position(|l| l.contains(needle))
        .expect("needle in toml")
        + 1
}

/// Solves `toml` and expects exit 1, nothing on stdout, and stderr naming the file and `fragments`.
fn assert_invalid(name: &str, toml: &str, fragments: &[&str]) {
    let case = case_file(name, toml);
    let out = run(&["solve", case.path()]);
    assert_fails(&out, 1, &[&[case.path()], fragments].concat());
    assert_eq!(stdout(&out), "", "nothing on stdout for an invalid case");
}

// ---------------------------------------------------------------------------------------------
// The base case itself is valid (otherwise every bad-input test below would prove nothing).

#[test]
fn base_case_solves() {
    let case = case_file("base", BASE);
    let out = run(&["solve", case.path()]);
    let text = assert_success(&out);
    for id in ["A", "B", "C", "Cs", "D", "A-B", "B-C", "A-Cs", "B-D", "PFC-1"] {
        assert!(text.contains(id), "{id} missing from:\n{text}");
    }
}

// ---------------------------------------------------------------------------------------------
// Exit 1: the case cannot be read or is invalid.

#[test]
fn missing_file() {
    let missing = Temp::new("no-such-file.toml");
    let path = missing.path();
    let out = run(&["solve", path]);
    assert_fails(&out, 1, &[path, "cannot read file"]);
}

#[test]
fn toml_syntax_error() {
    let toml = variant(&[("r_pu = 0.0025", "r_pu = 0,0025")], "");
    let line = format!(":{}:", line_of(&toml, "r_pu = 0,0025"));
    assert_invalid("syntax", &toml, &[&line, "expected", "r_pu = 0,0025"]);
}

#[test]
fn wrong_value_type() {
    let toml = variant(&[("v_pu = 1.0", "v_pu = \"1.0\"")], "");
    let line = format!(":{}:", line_of(&toml, "v_pu = \"1.0\""));
    assert_invalid("wrong-type", &toml, &[&line, "invalid type", "\"1.0\""]);
}

// Unknown keys are reported with the file's line, the element id, the key and the keys allowed.

#[test]
fn unknown_key_in_line() {
    let toml = variant(&[("r_ohm_per_km = 0.0114", "r_ohm_per_kn = 0.0114")], "");
    let line = format!(":{}:", line_of(&toml, "r_ohm_per_kn"));
    assert_invalid(
        "typo-line",
        &toml,
        &[
            &line,
            "line \"A-B\"",
            "unknown field `r_ohm_per_kn`",
            "r_ohm_per_km",
        ],
    );
}

#[test]
fn unknown_key_in_bus() {
    let toml = variant(&[("p_mw = -100.0", "p_mv = -100.0")], "");
    let line = format!(":{}:", line_of(&toml, "p_mv"));
    assert_invalid(
        "typo-bus",
        &toml,
        &[&line, "bus \"B\"", "unknown field `p_mv`", "p_mw"],
    );
}

#[test]
fn unknown_key_in_pfc() {
    let toml = variant(&[("p_target_pu = 0.05", "p_traget_pu = 0.05")], "");
    let line = format!(":{}:", line_of(&toml, "p_traget_pu"));
    assert_invalid(
        "typo-pfc",
        &toml,
        &[
            &line,
            "pfc \"PFC-1\"",
            "unknown field `p_traget_pu`",
            "p_target_pu",
        ],
    );
}

#[test]
fn unknown_key_in_grid() {
    let toml = variant(&[("base_power_mw = 500.0", "base_powr_mw = 500.0")], "");
    let line = format!(":{}:", line_of(&toml, "base_powr_mw"));
    assert_invalid(
        "typo-grid",
        &toml,
        &[&line, "[grid]", "unknown field `base_powr_mw`", "base_power_mw"],
    );
}

#[test]
fn duplicate_bus_id() {
    let toml = variant(&[], "\n[[bus]]\nid = \"B\"\ntype = \"p\"\n");
    assert_invalid("dup-bus", &toml, &["bus \"B\"", "duplicate id"]);
}

#[test]
fn duplicate_line_id() {
    let toml = variant(
        &[],
        "\n[[line]]\nid = \"B-C\"\nfrom = \"A\"\nto = \"C\"\nr_pu = 0.01\n",
    );
    assert_invalid("dup-line", &toml, &["line \"B-C\"", "duplicate id"]);
}

#[test]
fn duplicate_pfc_id() {
    let extra = "\n[[pfc]]\nid = \"PFC-1\"\ninput = \"B\"\noutput = \"D\"\nmode = \"blocked\"\n";
    assert_invalid(
        "dup-pfc",
        &variant(&[], extra),
        &["pfc \"PFC-1\"", "duplicate id"],
    );
}

#[test]
fn line_from_unknown_bus() {
    let toml = variant(
        &[("id = \"B-C\"\nfrom = \"B\"", "id = \"B-C\"\nfrom = \"X9\"")],
        "",
    );
    assert_invalid(
        "unknown-from",
        &toml,
        &["line \"B-C\"", "field from = \"X9\"", "unknown bus"],
    );
}

#[test]
fn line_to_unknown_bus() {
    let toml = variant(&[("to = \"C\"\n", "to = \"X9\"\n")], "");
    assert_invalid(
        "unknown-to",
        &toml,
        &["line \"B-C\"", "field to = \"X9\"", "unknown bus"],
    );
}

#[test]
fn pfc_input_unknown_bus() {
    let toml = variant(&[("input = \"C\"", "input = \"X9\"")], "");
    assert_invalid(
        "unknown-input",
        &toml,
        &["pfc \"PFC-1\"", "field input = \"X9\"", "unknown bus"],
    );
}

#[test]
fn pfc_output_unknown_bus() {
    let toml = variant(&[("output = \"Cs\"", "output = \"X9\"")], "");
    assert_invalid(
        "unknown-output",
        &toml,
        &["pfc \"PFC-1\"", "field output = \"X9\"", "unknown bus"],
    );
}

#[test]
fn pfc_unknown_line() {
    let toml = variant(&[("line = \"A-Cs\"", "line = \"NO-LINE\"")], "");
    assert_invalid(
        "unknown-line",
        &toml,
        &["pfc \"PFC-1\"", "field line = \"NO-LINE\"", "unknown line"],
    );
}

#[test]
fn pfc_at_not_an_end_of_its_line() {
    let toml = variant(&[("at = \"Cs\"", "at = \"B\"")], "");
    assert_invalid(
        "at-not-end",
        &toml,
        &["pfc \"PFC-1\"", "field at = \"B\"", "not an end of line \"A-Cs\""],
    );
}

#[test]
fn zero_r_ohm_per_km() {
    let toml = variant(&[("r_ohm_per_km = 0.0114", "r_ohm_per_km = 0.0")], "");
    assert_invalid(
        "zero-r-per-km",
        &toml,
        &["line \"A-B\"", "field r_ohm_per_km = 0", "positive"],
    );
}

#[test]
fn negative_r_ohm_per_km() {
    let toml = variant(&[("r_ohm_per_km = 0.0114", "r_ohm_per_km = -0.0114")], "");
    assert_invalid(
        "neg-r-per-km",
        &toml,
        &["line \"A-B\"", "field r_ohm_per_km = -0.0114", "positive"],
    );
}

#[test]
fn zero_r_ohm() {
    let toml = variant(&[("r_ohm = 1.14", "r_ohm = 0.0")], "");
    assert_invalid(
        "zero-r-ohm",
        &toml,
        &["line \"A-Cs\"", "field r_ohm = 0", "positive"],
    );
}

#[test]
fn negative_r_ohm() {
    let toml = variant(&[("r_ohm = 1.14", "r_ohm = -1.14")], "");
    assert_invalid(
        "neg-r-ohm",
        &toml,
        &["line \"A-Cs\"", "field r_ohm = -1.14", "positive"],
    );
}

#[test]
fn zero_r_pu() {
    let toml = variant(&[("r_pu = 0.0025", "r_pu = 0.0")], "");
    assert_invalid(
        "zero-r-pu",
        &toml,
        &["line \"B-C\"", "field r_pu = 0", "positive"],
    );
}

#[test]
fn negative_r_pu() {
    let toml = variant(&[("r_pu = 0.0025", "r_pu = -0.0025")], "");
    assert_invalid(
        "neg-r-pu",
        &toml,
        &["line \"B-C\"", "field r_pu = -0.0025", "positive"],
    );
}

#[test]
fn r_ohm_per_km_without_length() {
    let toml = variant(&[("length_km = 100.0\n", "")], "");
    assert_invalid(
        "no-length",
        &toml,
        &[
            "line \"A-B\"",
            "missing field length_km",
            "r_ohm_per_km needs length_km",
        ],
    );
}

#[test]
fn two_resistance_forms() {
    let toml = variant(&[("r_ohm = 1.14", "r_ohm = 1.14\nr_pu = 0.001")], "");
    assert_invalid(
        "two-r",
        &toml,
        &["line \"A-Cs\"", "field r_pu", "give exactly one of r_pu, r_ohm"],
    );
}

#[test]
fn no_resistance() {
    let toml = variant(&[("r_ohm = 1.14\n", "")], "");
    assert_invalid(
        "no-r",
        &toml,
        &[
            "line \"A-Cs\"",
            "missing field",
            "give exactly one of r_pu, r_ohm",
        ],
    );
}

#[test]
fn both_p_mw_and_p_pu() {
    let toml = variant(&[("p_mw = -100.0", "p_mw = -100.0\np_pu = -0.2")], "");
    assert_invalid(
        "p-both",
        &toml,
        &["bus \"B\"", "field p_pu", "in MW or in pu, not both"],
    );
}

#[test]
fn bad_bus_type() {
    let toml = variant(
        &[("type = \"p\"\np_mw = -100.0", "type = \"pq\"\np_mw = -100.0")],
        "",
    );
    assert_invalid(
        "bad-type",
        &toml,
        &["bus \"B\"", "field type = \"pq\"", "slack, p, droop"],
    );
}

#[test]
fn bad_configuration() {
    let toml = variant(&[("\"bipolar\"", "\"tripolar\"")], "");
    assert_invalid(
        "bad-configuration",
        &toml,
        &[
            "field configuration = \"tripolar\"",
            "bipolar, symmetric_monopole, asymmetric_monopole",
        ],
    );
}

#[test]
fn slack_without_v_pu() {
    let toml = variant(&[("v_pu = 1.0\n", "")], "");
    assert_invalid("slack-no-v", &toml, &["bus \"A\"", "missing field v_pu", "slack"]);
}

#[test]
fn droop_without_droop_pu() {
    let toml = variant(&[("droop_pu = 0.05\n", "")], "");
    assert_invalid("droop-no-k", &toml, &["bus \"D\"", "missing field droop_pu"]);
}

#[test]
fn zero_droop_pu() {
    let toml = variant(&[("droop_pu = 0.05", "droop_pu = 0.0")], "");
    assert_invalid(
        "droop-zero-k",
        &toml,
        &["bus \"D\"", "field droop_pu = 0", "positive"],
    );
}

#[test]
fn negative_droop_pu() {
    let toml = variant(&[("droop_pu = 0.05", "droop_pu = -0.05")], "");
    assert_invalid(
        "droop-neg-k",
        &toml,
        &["bus \"D\"", "field droop_pu = -0.05", "positive"],
    );
}

#[test]
fn zero_circuits() {
    let toml = variant(&[("circuits = 2", "circuits = 0")], "");
    assert_invalid(
        "circuits-0",
        &toml,
        &["line \"A-B\"", "field circuits = 0", "at least 1"],
    );
}

#[test]
fn island_without_slack_or_droop() {
    let extra = "\n[[bus]]\nid = \"X1\"\ntype = \"p\"\np_mw = 10.0\n\n[[bus]]\nid = \"X2\"\ntype = \"p\"\n\
                 p_mw = -10.0\n\n[[line]]\nid = \"X1-X2\"\nfrom = \"X1\"\nto = \"X2\"\nr_pu = 0.01\n";
    assert_invalid(
        "island",
        &variant(&[], extra),
        &["island of buses [X1, X2]", "no slack or droop bus"],
    );
}

#[test]
fn line_from_a_bus_to_itself() {
    let toml = variant(&[("to = \"C\"\n", "to = \"B\"\n")], "");
    assert_invalid("self-loop", &toml, &["line \"B-C\"", "both ends are bus \"B\""]);
}

#[test]
fn pfc_loop() {
    let extra = "\n[[pfc]]\nid = \"PFC-2\"\ninput = \"Cs\"\noutput = \"C\"\nmode = \"blocked\"\n";
    assert_invalid(
        "pfc-loop",
        &variant(&[], extra),
        &["pfc \"PFC-2\"", "loop of PFCs"],
    );
}

#[test]
fn two_slacks_tied_by_a_pfc() {
    let extra = "\n[[bus]]\nid = \"E\"\ntype = \"slack\"\nv_pu = 1.0\n\n\
                 [[pfc]]\nid = \"PFC-2\"\ninput = \"A\"\noutput = \"E\"\nmode = \"blocked\"\n";
    assert_invalid(
        "slacks-tied",
        &variant(&[], extra),
        &["pfc \"PFC-2\"", "ties slack buses \"A\" and \"E\""],
    );
}

#[test]
fn power_mode_without_target() {
    let toml = variant(&[("p_target_pu = 0.05\n", "")], "");
    assert_invalid(
        "no-target",
        &toml,
        &["pfc \"PFC-1\"", "missing field p_target_pu", "mode \"power\""],
    );
}

#[test]
fn nan_value() {
    let toml = variant(&[("v_pu = 1.0", "v_pu = nan")], "");
    assert_invalid("nan", &toml, &["bus \"A\"", "field v_pu = NaN", "finite"]);
}

#[test]
fn infinite_value() {
    let toml = variant(&[("r_ohm_per_km = 0.0114", "r_ohm_per_km = inf")], "");
    assert_invalid(
        "inf",
        &toml,
        &["line \"A-B\"", "field r_ohm_per_km = inf", "finite"],
    );
}

#[test]
fn negative_infinite_power() {
    let toml = variant(&[("p_mw = -100.0", "p_mw = -inf")], "");
    assert_invalid("neg-inf", &toml, &["bus \"B\"", "field p_mw = -inf", "finite"]);
}

// ---------------------------------------------------------------------------------------------
// Exit 3: the case is valid but the solve fails.

#[test]
fn target_out_of_reach() {
    let case = data("cigre_dcs3.toml");
    // Strict limits: the target beyond n_h_max is an error (by default the PFC is held at the
    // limit instead; see tests/solver/limits.rs).
    let out = run(&["solve", &case, "--pfc", "SPDC-1=p_pu:1000", "--strict-limits"]);
    assert_fails(
        &out,
        3,
        &[&case, "pfc \"SPDC-1\"", "line \"B1-B4s\"", "out of reach"],
    );
}

#[test]
fn not_converged() {
    let case = data("cigre_dcs3.toml");
    let out = run(&["solve", &case, "--max-iterations", "1"]);
    assert_fails(&out, 3, &[&case, "did not converge in 1 iterations"]);
}

#[test]
fn pfc_on_a_radial_line_is_rejected() {
    // PFC-1 now controls line Cs-L into the leaf bus L, whose fixed load alone sets that line's flow.
    // (Before validation caught it, this ended in a singular Jacobian; see tests/solver/solver.rs.)
    let toml = variant(
        &[
            ("line = \"A-Cs\"", "line = \"Cs-L\""),
            ("at = \"Cs\"", "at = \"L\""),
        ],
        "\n[[bus]]\nid = \"L\"\ntype = \"p\"\np_mw = -30.0\n\n\
         [[line]]\nid = \"Cs-L\"\nfrom = \"Cs\"\nto = \"L\"\nr_pu = 0.01\n",
    );
    let case = case_file("singular", &toml);
    let out = run(&["solve", case.path()]);
    assert_fails(
        &out,
        1,
        &[
            case.path(),
            "pfc \"PFC-1\"",
            "field line = \"Cs-L\"",
            "cannot be controlled",
            "[L]",
        ],
    );
}

#[test]
fn failed_solve_json_document() {
    let case = data("cigre_dcs3.toml");
    let out = run(&["solve", &case, "--max-iterations", "1", "--format", "json"]);
    assert_fails(&out, 3, &["did not converge"]);
    let doc = json(&out);
    assert_eq!(doc["converged"], false);
    assert!(
        doc["error"].as_str().unwrap().contains("did not converge"),
        "{doc}"
    );
    assert_eq!(doc["case"], "CIGRE B4 DCS3 with SPDC-PFC");
}

#[test]
fn out_of_reach_json_document() {
    let case = data("cigre_dcs3.toml");
    let out = run(&[
        "solve",
        &case,
        "--pfc",
        "SPDC-1=p_pu:1000",
        "--format",
        "json",
        "--strict-limits",
    ]);
    assert_fails(&out, 3, &["SPDC-1"]);
    let doc = json(&out);
    assert_eq!(doc["converged"], false);
    assert!(doc["error"].as_str().unwrap().contains("SPDC-1"), "{doc}");
}

// ---------------------------------------------------------------------------------------------
// Exit 2: bad command-line usage.

#[test]
fn usage_unknown_format() {
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--format", "xml"]);
    assert_fails(&out, 2, &["'xml'", "--format", "table, json, csv"]);
}

#[test]
fn usage_bad_pfc_setting() {
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--pfc", "SPDC-1=fast"]);
    assert_fails(&out, 2, &["SPDC-1=fast", "--pfc", "ID=blocked"]);
}

#[test]
fn usage_bad_pfc_number() {
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--pfc", "SPDC-1=n_h:abc"]);
    assert_fails(&out, 2, &["SPDC-1=n_h:abc", "`abc` is not a finite number"]);
}

#[test]
fn usage_unknown_pfc() {
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--pfc", "NOPE=blocked"]);
    assert_fails(&out, 2, &["--pfc NOPE=blocked", "pfc \"NOPE\"", "unknown PFC"]);
}

#[test]
fn usage_pfc_override_out_of_range() {
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--pfc", "SPDC-1=n_h:-1.5"]);
    assert_fails(&out, 2, &["pfc \"SPDC-1\"", "field n_h = -1.5"]);
}

#[test]
fn usage_missing_case_argument() {
    let out = run(&["solve"]);
    assert_fails(&out, 2, &["<CASE>"]);
}

#[test]
fn usage_bad_tolerance() {
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--tolerance", "0"]);
    assert_fails(&out, 2, &["--tolerance", "`0` is not a positive number"]);
}

// ---------------------------------------------------------------------------------------------
// Exit 0: results.

#[test]
fn table_of_cigre_dcs3() {
    let text = assert_success(&run(&["solve", &data("cigre_dcs3.toml")]));
    for id in [
        "Bb-A1", "Bb-B1", "Bb-B2", "Bb-B4", "Bb-B4s", "Bb-C2", "Bb-D1", "Bb-E1", "B1-B4s", "SPDC-1",
    ] {
        assert!(text.contains(id), "{id} missing from:\n{text}");
    }
    for header in [
        "V (pu)",
        "V (kV)",
        "P (pu)",
        "P (MW)",
        "I (kA)",
        "loading (%)",
        "dV (kV)",
    ] {
        assert!(text.contains(header), "{header} missing from:\n{text}");
    }
    // Table III: V_B1 and n_H with SPDC-1 holding 0.5 pu into Bb-B4s.
    let b1 = text.lines().find(|l| l.starts_with("Bb-B1 ")).expect("row Bb-B1");
    assert!(b1.contains("1.0006926"), "{b1}");
    let pfc = text
        .lines()
        .find(|l| l.starts_with("SPDC-1 "))
        .expect("row SPDC-1");
    assert!(pfc.contains("-0.0019749"), "{pfc}");
}

#[test]
fn table_with_pfc_blocked() {
    let text = assert_success(&run(&[
        "solve",
        &data("cigre_dcs3.toml"),
        "--pfc",
        "SPDC-1=blocked",
    ]));
    // Table II: the base case without control.
    let b1 = text.lines().find(|l| l.starts_with("Bb-B1 ")).expect("row Bb-B1");
    assert!(b1.contains("1.0010572"), "{b1}");
    let pfc = text
        .lines()
        .find(|l| l.starts_with("SPDC-1 "))
        .expect("row SPDC-1");
    assert!(pfc.contains("blocked") && pfc.contains("0.0000000"), "{pfc}");
}

#[test]
fn json_of_cigre_dcs3() {
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--format", "json"]);
    assert_success(&out);
    let doc = json(&out);
    assert_eq!(doc["case"], "CIGRE B4 DCS3 with SPDC-PFC");
    assert_eq!(doc["converged"], true);
    assert!(doc["iterations"].as_u64().is_some());
    assert!(num(&doc, "max_mismatch_pu") < 1e-9);
    let losses_pu = num(&doc, "losses_pu");
    assert!(losses_pu > 0.0);
    assert!((num(&doc, "losses_mw") - 500.0 * losses_pu).abs() < 1e-9);
    assert_eq!(num(&doc, "shunt_losses_pu"), 0.0);

    let buses = doc["buses"].as_array().expect("buses");
    assert_eq!(buses.len(), 8);
    for b in buses {
        for field in ["v_pu", "v_kv", "p_pu", "p_mw"] {
            num(b, field);
        }
        assert!(b["id"].is_string() && b["type"].is_string(), "{b}");
    }
    assert_eq!(by_id(&doc["buses"], "Bb-A1")["type"], "slack");
    assert!((num(by_id(&doc["buses"], "Bb-B1"), "v_pu") - 1.0006926).abs() < 1e-7);
    let injections: f64 = buses.iter().map(|b| num(b, "p_pu")).sum();
    assert!(
        (injections - losses_pu).abs() < 1e-9,
        "{injections} vs {losses_pu}"
    );

    let lines = doc["lines"].as_array().expect("lines");
    assert_eq!(lines.len(), 8);
    let mut line_losses = 0.0;
    for l in lines {
        for field in ["p_from_mw", "p_to_mw", "loss_mw", "i_ka", "loading_percent"] {
            num(l, field);
        }
        let loss = num(l, "loss_pu");
        assert!(
            (loss - (num(l, "p_from_pu") + num(l, "p_to_pu"))).abs() < 1e-12,
            "{l}"
        );
        assert!(
            (num(l, "loss_mw") - (num(l, "p_from_mw") + num(l, "p_to_mw"))).abs() < 1e-9,
            "{l}"
        );
        line_losses += loss;
    }
    assert!((line_losses - losses_pu).abs() < 1e-12);
    assert!((-num(by_id(&doc["lines"], "B1-B4s"), "p_to_pu") - 0.5).abs() < 1e-9);

    let spdc = by_id(&doc["pfcs"], "SPDC-1");
    for field in ["dv_kv", "p_mw", "converter_mw"] {
        num(spdc, field);
    }
    assert!((num(spdc, "n_h") - -0.0019749).abs() < 1e-7, "{spdc}");
}

/// Splits one CSV record (RFC 4180 quoting, no embedded newlines).
fn csv_fields(line: &str) -> Vec<String> {
    let (mut fields, mut field, mut quoted, mut chars) =
        (Vec::new(), String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(std::mem::take(&mut field)),
            _ => field.push(c),
        }
    }
    fields.push(field);
    fields
}

/// Parses CSV output into sections: (header fields, data rows), checking every row's width.
fn csv_sections(text: &str) -> Vec<(Vec<String>, Vec<Vec<String>>)> {
    text.trim_end()
        .split("\n\n")
        .map(|section| {
            let mut lines = section.lines();
            let header = csv_fields(lines.next().expect("header row"));
            assert_eq!(header[0], "section", "header row {header:?}");
            let rows: Vec<Vec<String>> = lines.map(csv_fields).collect();
            for r in &rows {
                assert_eq!(r.len(), header.len(), "row {r:?} under {header:?}");
            }
            (header, rows)
        })
        .collect()
}

#[test]
fn csv_of_cigre_dcs3() {
    // The older sectioned CSV, kept as `--table all` (plain tables: tests/cli/cli_scripts.rs).
    let text = assert_success(&run(&[
        "solve",
        &data("cigre_dcs3.toml"),
        "--format",
        "csv",
        "--table",
        "all",
    ]));
    let sections = csv_sections(&text);
    let kinds: Vec<(&str, usize)> = sections
        .iter()
        .map(|(_, rows)| (rows[0][0].as_str(), rows.len()))
        .collect();
    assert_eq!(kinds, [("bus", 8), ("line", 8), ("pfc", 1), ("total", 1)]);
    for (header, rows) in &sections {
        assert!(
            rows.iter().all(|r| r[0] == rows[0][0]),
            "mixed section under {header:?}"
        );
    }
    let (bus_header, buses) = &sections[0];
    let v = bus_header.iter().position(|h| h == "v_pu").expect("v_pu column");
    let b1 = buses.iter().find(|r| r[1] == "Bb-B1").expect("Bb-B1 row");
    assert!((b1[v].parse::<f64>().unwrap() - 1.0006926).abs() < 1e-7);
}

#[test]
fn csv_quotes_a_case_name_with_comma() {
    let toml = variant(
        &[(
            "name = \"four-bus test\"",
            "name = \"four-bus, \\\"quoted\\\" test\"",
        )],
        "",
    );
    let case = case_file("csv-quoting", &toml);
    let text = assert_success(&run(&["solve", case.path(), "--format", "csv", "--table", "all"]));
    let sections = csv_sections(&text);
    let (header, rows) = sections.last().unwrap();
    let name = header.iter().position(|h| h == "case").expect("case column");
    assert_eq!(rows[0][name], "four-bus, \"quoted\" test");
}

// ---------------------------------------------------------------------------------------------
// Help and its examples.

const EXAMPLE: &str = "hvdcflow solve data/cigre_dcs3.toml";

#[test]
fn help_has_example() {
    for args in [&["--help"][..], &["solve", "--help"]] {
        let text = assert_success(&run(args));
        assert!(text.contains(EXAMPLE), "{args:?}:\n{text}");
    }
}

#[test]
fn help_examples_work() {
    let help = assert_success(&run(&["solve", "--help"]));
    let examples: Vec<Vec<&str>> = help
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with("hvdcflow "))
        .map(|l| l.split(" #").next().unwrap().split_whitespace().skip(1).collect())
        .collect();
    assert!(examples.len() >= 3, "examples in help:\n{help}");
    for args in examples {
        let out = run(&args);
        assert_success(&out);
        if args.contains(&"json") {
            assert_eq!(json(&out)["converged"], true, "{args:?}");
        }
    }
}

/// The long option names of a `--help`'s options section, in the order listed.
fn listed_options(help: &str) -> Vec<String> {
    let options = help.split("Options:\n").nth(1).unwrap_or("");
    let options = options.split("\n\n").next().unwrap_or("");
    options
        .lines()
        .filter_map(|l| l.split_whitespace().find(|w| w.starts_with("--")))
        .map(|w| w.trim_end_matches(',').to_string())
        .collect()
}

#[test]
fn solve_group_keeps_each_subcommands_order_and_wording() {
    // One declaration, flattened into both: solve lists --solver last, timeseries before
    // --strict-limits, each with its own wording.
    let order = |sub: &str| {
        let flags = [
            "--tolerance",
            "--max-iterations",
            "--solver",
            "--strict-limits",
            "--fail-on-violation",
        ];
        let listed = listed_options(&assert_success(&run(&[sub, "--help"])));
        listed
            .into_iter()
            .filter(|f| flags.contains(&f.as_str()))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        order("solve"),
        [
            "--tolerance",
            "--max-iterations",
            "--strict-limits",
            "--fail-on-violation",
            "--solver"
        ]
    );
    assert_eq!(
        order("timeseries"),
        [
            "--tolerance",
            "--max-iterations",
            "--solver",
            "--strict-limits",
            "--fail-on-violation"
        ]
    );
    let help = assert_success(&run(&["timeseries", "--help"]));
    assert!(
        help.contains("Newton iteration limit per step (1 to 1000)"),
        "{help}"
    );
    assert!(
        help.contains("Exit with status 4 when every step converged"),
        "{help}"
    );
    let listed = listed_options(&help);
    assert_eq!(listed.last().map(String::as_str), Some("--help"), "{help}");
}

#[test]
fn sweep_quantity_is_checked_by_the_parser() {
    let sweep = |quantity: &str| {
        run(&[
            "sweep",
            &data("cigre_dcs3.toml"),
            "--pfc",
            "SPDC-1",
            "--from",
            "0",
            "--to",
            "0.5",
            "--steps",
            "2",
            "--quantity",
            quantity,
        ])
    };
    assert_fails(
        &sweep("p_kw"),
        2,
        &[
            "invalid value 'p_kw' for '--quantity <QUANTITY>'",
            "[possible values: p_pu, p_mw, i_ka, n_h]",
        ],
    );
    assert_success(&sweep("p_pu"));
    assert_success(&sweep("p_mw"));
}

// ---- messages name the field as written (p_pu, p_set_pu, p_target_mw) and the element id ----

#[test]
fn nan_p_pu_names_p_pu() {
    let toml = variant(&[("p_mw = -100.0", "p_pu = nan")], "");
    assert_invalid("nan-p-pu", &toml, &["bus \"B\"", "field p_pu = NaN"]);
}

#[test]
fn nan_p_target_pu_names_p_target_pu() {
    let toml = variant(&[("p_target_pu = 0.05", "p_target_pu = nan")], "");
    assert_invalid(
        "nan-target-pu",
        &toml,
        &["pfc \"PFC-1\"", "field p_target_pu = NaN"],
    );
}

#[test]
fn nan_p_set_pu_names_p_set_pu() {
    let toml = variant(&[("p_set_mw = 20.0", "p_set_pu = nan")], "");
    assert_invalid("nan-p-set-pu", &toml, &["bus \"D\"", "field p_set_pu = NaN"]);
}

#[test]
fn p_pu_on_slack_names_p_pu() {
    let toml = variant(&[("v_pu = 1.0", "v_pu = 1.0\np_pu = 0.1")], "");
    assert_invalid("slack-p-pu", &toml, &["bus \"A\"", "field p_pu"]);
}

#[test]
fn p_pu_on_droop_names_p_pu() {
    let toml = variant(&[("v_set_pu = 1.0", "v_set_pu = 1.0\np_pu = 0.1")], "");
    assert_invalid("droop-p-pu", &toml, &["bus \"D\"", "field p_pu"]);
}

#[test]
fn p_set_pu_on_slack_names_p_set_pu() {
    let toml = variant(&[("v_pu = 1.0", "v_pu = 1.0\np_set_pu = 0.1")], "");
    assert_invalid("slack-p-set-pu", &toml, &["bus \"A\"", "field p_set_pu"]);
}

#[test]
fn p_target_mw_without_power_mode_names_p_target_mw() {
    let toml = variant(
        &[
            ("mode = \"power\"", "mode = \"blocked\""),
            ("p_target_pu = 0.05", "p_target_mw = 25.0"),
        ],
        "",
    );
    assert_invalid(
        "blocked-target-mw",
        &toml,
        &["pfc \"PFC-1\"", "field p_target_mw"],
    );
}

#[test]
fn duplicate_bus_message_spells_buses() {
    let case = case_file(
        "dup-bus-plural",
        variant(&[], "\n[[bus]]\nid = \"B\"\ntype = \"p\"\n"),
    );
    let err = assert_fails(&run(&["solve", case.path()]), 1, &["bus \"B\"", "duplicate id"]);
    assert!(!err.contains("buss"), "{err}");
}

#[test]
fn unknown_key_names_element_id() {
    let toml = variant(&[("r_ohm_per_km = 0.0114", "r_ohm_per_kn = 0.0114")], "");
    assert_invalid("typo-line-id", &toml, &["line \"A-B\"", "r_ohm_per_kn"]);
}

#[test]
fn closed_stdout_pipe_is_not_a_panic() {
    // `hvdcflow solve ... | head -1`: the reader goes away before the output is written.
    use std::process::Stdio;
    let case = format!("{}/data/cigre_dcs3.toml", env!("CARGO_MANIFEST_DIR"));
    let mut child = bin()
        .args(["solve", &case, "--format", "csv"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(0), "{err}");
}

// ---- validation added after review: ill-posed PFC control, unrepresentable values ----

#[test]
fn r_pu_with_several_circuits_is_ambiguous() {
    let toml = variant(&[("r_pu = 0.0025", "r_pu = 0.0025\ncircuits = 2")], "");
    assert_invalid(
        "rpu-circuits",
        &toml,
        &[
            "line \"B-C\"",
            "field circuits",
            "r_pu is the loop resistance of the whole line",
        ],
    );
}

#[test]
fn resistance_too_small_to_represent() {
    let toml = variant(&[("r_pu = 0.0025", "r_pu = 1e-320")], "");
    assert_invalid(
        "tiny-r",
        &toml,
        &["line \"B-C\"", "field r_pu = 1e-320", "not representable"],
    );
}

#[test]
fn n_h_on_a_blocked_pfc_would_be_ignored() {
    let toml = variant(
        &[
            ("mode = \"power\"", "mode = \"blocked\""),
            ("p_target_pu = 0.05", "n_h = 0.01"),
        ],
        "",
    );
    assert_invalid("blocked-nh", &toml, &["pfc \"PFC-1\"", "field n_h", "blocked"]);
}

#[test]
fn controlled_line_in_another_island() {
    let toml = variant(
        &[("line = \"A-Cs\"", "line = \"Y-Z\""), ("at = \"Cs\"", "at = \"Z\"")],
        "\n[[bus]]\nid = \"Y\"\ntype = \"slack\"\nv_pu = 1.0\n\n[[bus]]\nid = \"Z\"\ntype = \"p\"\np_mw = -10.0\n\n\
         [[line]]\nid = \"Y-Z\"\nfrom = \"Y\"\nto = \"Z\"\nr_pu = 0.01\n",
    );
    assert_invalid(
        "other-island",
        &toml,
        &["pfc \"PFC-1\"", "field line = \"Y-Z\"", "another DC island"],
    );
}

#[test]
fn one_line_controlled_by_two_pfcs() {
    let dcs3 = dcs3_text();
    let toml = dcs3.replacen("to = \"Bb-E1\"\nkind = \"cable\"\nlength_km = 200.0\nr_ohm_per_km = 0.0095\ncircuits = 1\nrated_current_ka = 2.265\n\n[[line]]\nid = \"B1-B4s\"", "to = \"Bb-E1s\"\nkind = \"cable\"\nlength_km = 200.0\nr_ohm_per_km = 0.0095\ncircuits = 1\nrated_current_ka = 2.265\n\n[[line]]\nid = \"B1-B4s\"", 1)
        + "\n[[bus]]\nid = \"Bb-E1s\"\ntype = \"p\"\n\n[[pfc]]\nid = \"SPDC-2\"\ninput = \"Bb-E1\"\noutput = \"Bb-E1s\"\n\
           mode = \"power\"\nline = \"B1-B4s\"\nat = \"Bb-B1\"\np_target_mw = -251.0\n";
    assert!(toml.contains("to = \"Bb-E1s\""));
    assert_invalid(
        "same-line",
        &toml,
        &[
            "pfc \"SPDC-2\"",
            "line \"B1-B4s\" is already controlled by pfc \"SPDC-1\"",
        ],
    );
}

#[test]
fn floating_section_behind_a_fixed_pfc() {
    // Two sections tied to each other by a fixed PFC, and to the slack only by a power-mode PFC.
    let path = format!(
        "{}/tests/cases/invalid/floating_through_fixed_pfc.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = run(&["solve", &path]);
    assert_fails(
        &out,
        1,
        &[
            &path,
            "buses [S1, S1b, S2, S2b]",
            "only through PFCs in power mode (PFC-P)",
            "voltage level is undetermined",
        ],
    );
}

#[test]
fn iteration_limit_out_of_range_is_usage() {
    let case = data("cigre_dcs3.toml");
    for n in ["0", "5000", "many"] {
        let out = run(&["solve", &case, "--max-iterations", n]);
        assert_fails(&out, 2, &["--max-iterations"]);
    }
}
