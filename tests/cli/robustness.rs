//! Issue 5, "Never a wrong answer with exit 0", through the real binary: values whose per-unit or
//! engineering form would overflow are validation errors (exit 1) naming the field; every message
//! is one line, names the element it is about and prints numbers readably; oversized, endless and
//! non-UTF-8 files are rejected; a closed standard error never turns into a panic (exit 101).

use std::process::{Command, Output, Stdio};

use crate::common::cli::{assert_fails_one_line, bin, edited, run, stderr};
use crate::common::data;
use crate::common::temp::{case_file, Temp};

/// A valid case: slack A, P bus B, droop bus D, P buses C and Cs with PFC-1 holding line A-Cs.
const BASE: &str = r#"[grid]
name = "robustness test"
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

/// [`BASE`] with each `(from, to)` replaced (each `from` must occur exactly once).
fn variant(edits: &[(&str, &str)]) -> String {
    edited(BASE, edits)
}

/// Solves `toml` and expects exit 1, nothing on stdout, and stderr with the file and `fragments`.
fn assert_invalid(name: &str, toml: &str, fragments: &[&str]) -> String {
    let case = case_file(name, toml.as_bytes());
    let out = run(&["solve", case.path()]);
    assert_eq!(String::from_utf8_lossy(&out.stdout), "", "nothing on stdout");
    assert_fails_one_line(&out, 1, &[&[case.path()], fragments].concat())
}

#[test]
fn base_case_solves() {
    let case = case_file("base", BASE.as_bytes());
    let out = run(&["solve", case.path()]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
}

// ---- 1. overflowing derived values are validation errors naming the field ----

#[test]
fn p_mw_overflowing_in_per_unit() {
    let toml = variant(&[
        ("base_power_mw = 500.0", "base_power_mw = 1e-6"),
        ("p_mw = -100.0", "p_mw = 1e308"),
    ]);
    assert_invalid(
        "p-overflow",
        &toml,
        &["bus \"B\"", "field p_mw = 1e308", "overflows in per unit"],
    );
}

#[test]
fn p_mw_above_a_million_pu() {
    let toml = variant(&[
        ("base_power_mw = 500.0", "base_power_mw = 1e-3"),
        ("p_mw = -100.0", "p_mw = 1e10"),
    ]);
    assert_invalid("p-huge", &toml, &["bus \"B\"", "field p_mw = 1e10", "1e6 pu"]);
}

#[test]
fn p_set_mw_overflowing_in_per_unit() {
    let toml = variant(&[
        ("base_power_mw = 500.0", "base_power_mw = 1e-6"),
        ("p_mw = -100.0", "p_mw = -1e-4"),
        ("p_mw = 50.0", "p_mw = 1e-4"),
        ("p_set_mw = 20.0", "p_set_mw = -1e308"),
    ]);
    assert_invalid(
        "pset-overflow",
        &toml,
        &["bus \"D\"", "field p_set_mw = -1e308", "overflows in per unit"],
    );
}

#[test]
fn p_target_mw_overflowing_in_per_unit() {
    let toml = variant(&[
        ("base_power_mw = 500.0", "base_power_mw = 1e-6"),
        ("p_mw = -100.0", "p_mw = -1e-4"),
        ("p_mw = 50.0", "p_mw = 1e-4"),
        ("p_set_mw = 20.0", "p_set_mw = 1e-5"),
        ("p_target_pu = 0.05", "p_target_mw = 1e308"),
    ]);
    assert_invalid(
        "target-overflow",
        &toml,
        &[
            "pfc \"PFC-1\"",
            "field p_target_mw = 1e308",
            "overflows in per unit",
        ],
    );
}

#[test]
fn p_pu_above_a_million_names_p_pu() {
    let toml = variant(&[("p_mw = -100.0", "p_pu = 1e300")]);
    assert_invalid("ppu-huge", &toml, &["bus \"B\"", "field p_pu = 1e300", "1e6 pu"]);
}

#[test]
fn tiny_base_power_is_rejected() {
    let toml = variant(&[
        ("base_power_mw = 500.0", "base_power_mw = 1e-308"),
        ("p_mw = -100.0", "p_mw = 1e10"),
    ]);
    assert_invalid(
        "tiny-base",
        &toml,
        &["[grid]", "field base_power_mw = 1e-308", "1e-6..=1e9"],
    );
}

#[test]
fn huge_bases_are_rejected() {
    let toml = variant(&[("base_power_mw = 500.0", "base_power_mw = 1e308")]);
    assert_invalid(
        "huge-base-p",
        &toml,
        &["[grid]", "field base_power_mw = 1e308", "1e-6..=1e9"],
    );
    let toml = variant(&[("base_voltage_kv = 800.0", "base_voltage_kv = 1e200")]);
    assert_invalid(
        "huge-base-v",
        &toml,
        &["[grid]", "field base_voltage_kv = 1e200", "1e-6..=1e9"],
    );
}

#[test]
fn nan_base_is_reported_before_a_pu_power() {
    let toml = variant(&[
        ("base_power_mw = 500.0", "base_power_mw = nan"),
        ("p_mw = -100.0", "p_pu = -0.2"),
    ]);
    let err = assert_invalid("nan-base", &toml, &["[grid]", "field base_power_mw = NaN"]);
    assert!(!err.contains("p_pu"), "the bus's p_pu is not at fault: {err}");
}

#[test]
fn tiny_rated_current_is_rejected() {
    let toml = variant(&[("rated_current_ka = 3.5", "rated_current_ka = 1e-308")]);
    assert_invalid(
        "tiny-rating",
        &toml,
        &["line \"A-B\"", "field rated_current_ka = 1e-308", "1e-9 kA"],
    );
}

#[test]
fn droop_voltage_set_point_out_of_range() {
    let toml = variant(&[("v_set_pu = 1.0", "v_set_pu = 1e300")]);
    assert_invalid(
        "vset-huge",
        &toml,
        &["bus \"D\"", "field v_set_pu = 1e300", "0.01..=10 pu"],
    );
}

#[test]
fn slack_voltage_out_of_range() {
    let toml = variant(&[("v_pu = 1.0", "v_pu = 1e155")]);
    assert_invalid(
        "vslack-huge",
        &toml,
        &["bus \"A\"", "field v_pu = 1e155", "0.01..=10 pu"],
    );
    let toml = variant(&[("v_pu = 1.0", "v_pu = 1e-300")]);
    assert_invalid(
        "vslack-tiny",
        &toml,
        &["bus \"A\"", "field v_pu = 1e-300", "0.01..=10 pu"],
    );
}

#[test]
fn droop_constant_below_its_floor() {
    let toml = variant(&[("droop_pu = 0.05", "droop_pu = 1e-12")]);
    assert_invalid(
        "droop-tiny",
        &toml,
        &["bus \"D\"", "field droop_pu = 1e-12", "at least 1e-9"],
    );
}

#[test]
fn huge_shunt_conductance_is_rejected() {
    let toml = variant(&[(
        "rated_current_ka = 3.5",
        "rated_current_ka = 3.5\ng_us_per_km = 1e300",
    )]);
    assert_invalid(
        "g-huge",
        &toml,
        &["line \"A-B\"", "field g_us_per_km = 1e300", "shunt conductance"],
    );
}

// ---- 2. messages ----

#[test]
fn control_characters_in_an_id_are_escaped() {
    // A valid TOML escape puts ESC and a newline into the id; the message must show them escaped.
    let toml = variant(&[(
        "from = \"B\"\nto = \"C\"",
        "from = \"B\"\nto = \"C\\u001b[31m\\nX\"",
    )]);
    assert_invalid(
        "ctl-id",
        &toml,
        &["line \"B-C\"", "field to = \"C\\x1b[31m\\nX\"", "unknown bus"],
    );
}

#[test]
fn raw_control_character_in_the_toml_gives_a_reason() {
    let toml = variant(&[("id = \"B\"", "id = \"B\u{1b}[2J\u{7}\"")]);
    let err = assert_invalid("ctl-raw", &toml, &["bus #2", "\\x1b[2J\\x07"]);
    let reason = err.split("bus #2: ").nth(1).expect("a reason after the element");
    assert!(
        reason
            .split(" (in `")
            .next()
            .is_some_and(|r| !r.trim().is_empty()),
        "{err}"
    );
}

#[test]
fn syntax_error_names_the_element_it_is_about() {
    // Bus B has an unknown key (which `locate_element` would name), but the parser stops at line
    // B-D's malformed number; the message must name line B-D.
    let toml = variant(&[
        ("p_mw = -100.0", "p_mw = -100.0\nbogus = 1"),
        ("r_pu = 0.004", "r_pu = 0,004"),
    ]);
    let err = assert_invalid("two-errors", &toml, &["line \"B-D\"", "r_pu = 0,004"]);
    assert!(!err.contains("bus \"B\""), "{err}");
}

#[test]
fn type_error_names_the_element_it_is_about() {
    // Two elements with wrong types: the parser reports the first (bus C), and so must the element.
    let toml = variant(&[
        ("p_mw = 50.0", "p_mw = \"50\""),
        ("r_pu = 0.004", "r_pu = \"0.004\""),
    ]);
    let line = BASE.lines().position(|l| l == "p_mw = 50.0").unwrap() + 1;
    assert_invalid(
        "two-types",
        &toml,
        &[&format!(":{line}:"), "bus \"C\"", "invalid type"],
    );
}

#[test]
fn non_utf8_input_names_the_byte_offset() {
    let mut bytes = BASE.as_bytes().to_vec();
    let at = BASE.find("id = \"B\"").unwrap() + 6; // the B
    bytes[at] = 0xff;
    let line = BASE[..at].matches('\n').count() + 1;
    let case = case_file("non-utf8-raw", &bytes);
    let out = run(&["solve", case.path()]);
    assert_fails_one_line(
        &out,
        1,
        &[
            case.path(),
            &format!(":{line}:"),
            "not valid UTF-8",
            &format!("byte offset {at}"),
        ],
    );
}

#[test]
fn huge_numbers_print_in_exponent_form() {
    let toml = variant(&[("r_pu = 0.0025", "r_pu = -1e300")]);
    let err = assert_invalid("num-form", &toml, &["line \"B-C\"", "field r_pu = -1e300"]);
    assert!(!err.contains("00000000"), "{err}");
}

#[test]
fn huge_pfc_override_prints_in_exponent_form() {
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--pfc", "SPDC-1=p_pu:1e300"]);
    let err = assert_fails_one_line(&out, 2, &["--pfc SPDC-1=p_pu:1e300"]);
    assert!(!err.contains("00000000"), "{err}");
}

#[test]
fn long_source_line_is_cut_in_the_message() {
    let long = format!("r_pu = 0,0025 # {}", "x".repeat(10_000));
    let toml = variant(&[("r_pu = 0.0025", &long)]);
    let err = assert_invalid("long-line", &toml, &["line \"B-C\"", "r_pu = 0,0025", "…"]);
    assert!(err.len() < 400, "message of {} bytes: {err}", err.len());
}

#[test]
fn tolerance_outside_its_range_is_usage() {
    let case = data("cigre_dcs3.toml");
    for t in ["1e-15", "0.01", "1e300", "0", "-1e-10", "nan"] {
        let out = run(&["solve", &case, &format!("--tolerance={t}")]);
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(2), "--tolerance {t}: {err}");
        assert!(
            err.contains("--tolerance") && err.contains("1e-14 to 1e-3"),
            "{err}"
        );
    }
    for t in ["1e-14", "1e-3"] {
        let out = run(&["solve", &case, "--tolerance", t]);
        assert_eq!(out.status.code(), Some(0), "--tolerance {t}: {}", stderr(&out));
    }
}

#[test]
fn empty_or_blank_ids_are_rejected() {
    let toml = variant(&[
        ("id = \"B\"", "id = \"\""),
        ("from = \"B\"\nto = \"C\"", "from = \"\"\nto = \"C\""),
    ]);
    assert_invalid(
        "empty-bus-id",
        &toml,
        &["bus #2", "field id = \"\"", "must not be empty"],
    );
    let toml = variant(&[("id = \"B-C\"", "id = \"  \\t\"")]);
    assert_invalid(
        "blank-line-id",
        &toml,
        &["line #2", "field id = \"  \\t\"", "must not be empty"],
    );
    let toml = variant(&[("id = \"PFC-1\"", "id = \" \"")]);
    assert_invalid(
        "blank-pfc-id",
        &toml,
        &["pfc #1", "field id = \" \"", "must not be empty"],
    );
}

#[test]
fn empty_bus_references_are_rejected() {
    let toml = variant(&[("from = \"B\"\nto = \"C\"", "from = \"B\"\nto = \" \"")]);
    assert_invalid(
        "empty-to",
        &toml,
        &["line \"B-C\"", "field to = \" \"", "must not be empty"],
    );
    let toml = variant(&[("input = \"C\"", "input = \"\"")]);
    assert_invalid(
        "empty-input",
        &toml,
        &["pfc \"PFC-1\"", "field input = \"\"", "must not be empty"],
    );
    let toml = variant(&[("at = \"Cs\"", "at = \"\"")]);
    assert_invalid(
        "empty-at",
        &toml,
        &["pfc \"PFC-1\"", "field at = \"\"", "must not be empty"],
    );
    let toml = variant(&[("line = \"A-Cs\"", "line = \"\"")]);
    assert_invalid(
        "empty-line",
        &toml,
        &["pfc \"PFC-1\"", "field line = \"\"", "must not be empty"],
    );
}

#[test]
fn oversized_file_is_rejected_before_reading() {
    // A sparse file just over the limit: its length is checked, it is not read.
    let big = Temp::new("big.toml");
    let f = std::fs::File::create(&big.0).unwrap();
    f.set_len(256 * 1024 * 1024 + 1).unwrap();
    drop(f);
    let out = run(&["solve", big.path()]);
    assert_fails_one_line(&out, 1, &[big.path(), "larger than the limit", "268435456 bytes"]);
}

#[cfg(unix)]
#[test]
fn endless_device_is_rejected() {
    let out = run(&["solve", "/dev/zero"]);
    assert_fails_one_line(&out, 1, &["/dev/zero", "larger than the limit"]);
}

// ---- 3. a closed standard error never panics ----

/// Runs the binary with standard error a pipe whose read end is already closed: the pipe is the
/// standard input of a `true` process that has exited (`std::io::pipe` needs Rust 1.87, above
/// this crate's MSRV).
#[cfg(unix)]
fn run_closed_stderr(args: &[&str]) -> Output {
    let mut reader = Command::new("true")
        .stdin(Stdio::piped())
        .spawn()
        .expect("spawn true");
    let writer = reader.stdin.take().expect("pipe to true");
    reader.wait().expect("true exits");
    bin()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::from(writer))
        .output()
        .expect("run hvdcflow")
}

#[cfg(unix)]
#[test]
fn closed_stderr_keeps_the_exit_status() {
    let missing = Temp::new("missing.toml");
    let invalid = case_file(
        "closed-invalid",
        variant(&[("r_pu = 0.0025", "r_pu = -1.0")]).as_bytes(),
    );
    let dcs3 = data("cigre_dcs3.toml");
    let cases: [(&[&str], i32); 5] = [
        (&["solve", missing.to_str().unwrap()], 1),
        (&["solve", invalid.path()], 1),
        (&["solve", &dcs3, "--bogus"], 2),
        (&["solve", &dcs3, "--pfc", "NOPE=blocked"], 2),
        (&["solve", &dcs3, "--max-iterations", "1"], 3),
    ];
    for (args, code) in cases {
        let out = run_closed_stderr(args);
        assert_eq!(out.status.code(), Some(code), "{args:?}");
    }
    // The same runs with a readable stderr do report (so the statuses above are not vacuous).
    let out = run(&["solve", &dcs3, "--max-iterations", "1"]);
    assert_fails_one_line(&out, 3, &["did not converge"]);
}

#[test]
fn huge_quoted_value_in_a_type_error_is_cut() {
    let long = format!("v_pu = \"{}\"", "9".repeat(10_000));
    let toml = variant(&[("v_pu = 1.0", &long)]);
    let err = assert_invalid("long-value", &toml, &["bus \"A\"", "invalid type", "…"]);
    assert!(err.len() < 600, "message of {} bytes: {err}", err.len());
}

#[test]
fn pfc_override_id_with_control_characters_is_escaped() {
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--pfc", "SP\u{1b}DC\n=blocked"]);
    assert_fails_one_line(&out, 2, &["pfc \"SP\\x1bDC\\n\"", "unknown PFC"]);
}

#[test]
fn syntax_error_in_an_element_with_spaced_header() {
    // `[[ line ]]` is the same header as `[[line]]`; the error is in the second line, B-C.
    let toml = variant(&[("r_pu = 0.0025", "r_pu = 0..0025")]).replace("[[line]]", "[[ line ]]  # spaced");
    assert_invalid("spaced-header", &toml, &["line \"B-C\"", "r_pu = 0..0025"]);
}

#[test]
fn control_characters_in_an_element_id_are_rejected() {
    // They would reach the table and CSV output raw; the message shows them escaped.
    let toml = variant(&[("id = \"B-C\"", "id = \"B-C\\u001b[2J\\r\"")]);
    assert_invalid(
        "ctl-element-id",
        &toml,
        &[
            "line \"B-C\\x1b[2J\\r\"",
            "field id",
            "must not contain control characters",
        ],
    );
}
