//! What a new user tripped on (issue 13), through the binary: outputs that say what they show
//! (item 7: out-of-service marks, what holds an island, DC/DCs counted, the help's file list,
//! the current-mode override, a rounded strict-limits figure) and small contract breaks (item 8:
//! an empty `--steps` part, one spelling of a step range, a negative zero).

use crate::common::cli::{run, status, stderr, stdout};
use crate::common::json::{by_id, json, num};
use crate::common::temp::Temp;
use crate::common::{data, dcs3_text, path};

/// DCS3 with bus Bb-B2 out of service (and so its line B2-B4).
fn dcs3_without_bb_b2() -> Temp {
    let text = dcs3_text().replacen(
        "id = \"Bb-B2\"                     # onshore converter Cb-B2\n",
        "id = \"Bb-B2\"                     # onshore converter Cb-B2\nin_service = false\n",
        1,
    );
    assert!(text.contains("in_service = false"), "the edit applies");
    Temp::with("without-bb-b2.toml", text)
}

/// The row of `id` in a text table.
fn row<'a>(table: &'a str, id: &str) -> &'a str {
    table
        .lines()
        .find(|l| l.split_whitespace().next() == Some(id))
        .unwrap_or_else(|| panic!("no row {id} in\n{table}"))
}

#[test]
fn elements_out_of_service_are_marked_in_the_text_table() {
    let case = dcs3_without_bb_b2();
    let out = run(&["solve", case.path()]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    let text = stdout(&out);
    let bus: Vec<&str> = row(&text, "Bb-B2").split_whitespace().collect();
    assert_eq!(bus, ["Bb-B2", "out", "-", "-", "-", "-"], "no V 0.0000 pu");
    assert!(
        row(&text, "B2-B4").trim_end().ends_with("out"),
        "{}",
        row(&text, "B2-B4")
    );
    assert!(!row(&text, "A1-B4").contains("out"));
    assert!(
        !row(&text, "B2-B4").contains("-0.0"),
        "no negative zero: {}",
        row(&text, "B2-B4")
    );
    // The CSV keeps the numbers and says in_service = false.
    let out = run(&["solve", case.path(), "--format", "csv"]);
    let csv = stdout(&out);
    let line = csv.lines().find(|l| l.starts_with("Bb-B2,")).unwrap();
    assert!(line.ends_with(",false"), "{line}");
    let lines = stdout(&run(&[
        "solve",
        case.path(),
        "--format",
        "csv",
        "--table",
        "lines",
    ]));
    let b2_b4 = lines.lines().find(|l| l.starts_with("B2-B4,")).unwrap();
    assert!(!b2_b4.contains("-0"), "{b2_b4}");
}

#[test]
fn the_islands_table_says_what_holds_each_island() {
    let case = path("tests/cases/droop_islands.toml");
    let out = run(&["solve", case.to_str().unwrap()]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    let text = stdout(&out);
    let islands = &text[text.find("DC islands").expect("islands table")..];
    let header = islands.lines().nth(1).unwrap();
    assert!(
        header.contains("reference") && header.contains("droop P (MW)"),
        "{header}"
    );
    let held_by_droop: Vec<&str> = islands.lines().nth(4).unwrap().split_whitespace().collect();
    assert_eq!(held_by_droop[3], "droop", "{islands}");
    assert_eq!(
        held_by_droop[5], "-",
        "no slack P for an island without a slack: {islands}"
    );
    let droop_p: f64 = held_by_droop[6].parse().unwrap();
    // The droop buses balance the island: their power equals its losses minus its loads.
    let doc = json(&run(&["solve", case.to_str().unwrap(), "--format", "json"]));
    let isl = &doc["islands"][1];
    assert_eq!(isl["reference"], "droop");
    assert!(isl["slack_p_mw"].is_null(), "{isl}");
    assert!((num(isl, "droop_p_mw") - droop_p).abs() < 1e-3);
    assert_eq!(doc["islands"][0]["reference"], "slack");
    assert!(doc["islands"][0]["droop_p_mw"].is_null());
}

#[test]
fn validate_counts_the_dcdc_converters() {
    let b4 = data("cigre_b4.toml");
    let out = run(&["validate", &b4]);
    assert_eq!(
        stdout(&out),
        "15 buses, 13 lines, 0 PFCs, 2 DC/DC converters: valid\n"
    );
    let doc = json(&run(&["validate", &b4, "--format", "json"]));
    assert_eq!(doc["dcdcs"], 2);
    assert_eq!(doc["pfcs"], 0);
    let csv = stdout(&run(&["validate", &b4, "--format", "csv"]));
    assert!(
        csv.starts_with("case,file,buses,lines,pfcs,dcdcs,valid\n"),
        "{csv}"
    );
    assert!(csv.trim_end().ends_with(",15,13,0,2,true"), "{csv}");
}

#[test]
fn solve_help_names_every_file_of_output_dir() {
    let help = stdout(&run(&["solve", "--help"]));
    let dir = Temp::new("seven");
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--output-dir", dir.path()]);
    assert_eq!(status(&out), 0);
    let mut written: Vec<String> = std::fs::read_dir(&dir.0)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    assert_eq!(written.len(), 7);
    let flat = help.split_whitespace().collect::<Vec<_>>().join(" ");
    for file in &written {
        assert!(flat.contains(file.as_str()), "--help does not name {file}");
    }
}

#[test]
fn a_current_target_is_an_override_too() {
    let case = data("cigre_dcs3.toml");
    let out = run(&["solve", &case, "--pfc", "SPDC-1=i_ka:0.3", "--format", "json"]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    let doc = json(&out);
    let pfc = by_id(&doc["pfcs"], "SPDC-1");
    assert_eq!(pfc["mode"], "current");
    assert!((num(pfc, "i_line_ka") - 0.3).abs() < 1e-9, "{pfc}");
    assert!((num(pfc, "i_target_ka") - 0.3).abs() < 1e-15, "{pfc}");
    let bad = run(&["solve", &case, "--pfc", "SPDC-1=i_kA:0.3"]);
    assert_eq!(status(&bad), 2);
    assert!(stderr(&bad).contains("ID=i_ka:VALUE"), "{}", stderr(&bad));
}

#[test]
fn strict_limits_print_the_needed_power_rounded() {
    let case = path("tests/golden/cases/dcs3_limits.toml");
    let out = run(&["solve", case.to_str().unwrap(), "--strict-limits"]);
    assert_eq!(status(&out), 3);
    let err = stderr(&out);
    assert!(
        err.contains("would handle 0.549377 MW, above its rating_mw = 0.4"),
        "{err}"
    );
}

#[test]
fn an_empty_part_without_header_prints_nothing() {
    let (case, profile) = (data("cigre_dcs3.toml"), data("cigre_dcs3_year.csv"));
    let part = |steps: &str, header: bool| {
        let mut args = vec!["timeseries", &case, &profile, "--quiet", "--steps", steps];
        if !header {
            args.push("--no-header");
        }
        let out = run(&args);
        assert_eq!(status(&out), 0, "{}", stderr(&out));
        stdout(&out)
    };
    assert_eq!(part("3..3", false), "", "an empty part adds no row");
    // Parts that split at a chunk boundary (256 rows) join byte for byte, an empty one included.
    let joined = part("0..256", true) + &part("256..256", false) + &part("256..260", false);
    assert_eq!(joined, part("0..260", true));
}

#[test]
fn a_step_range_has_one_spelling() {
    let (case, profile) = (data("cigre_dcs3.toml"), data("cigre_dcs3_year.csv"));
    for steps in [" 0..1", "00..01", "0..+1", "0.. 1"] {
        let out = run(&["timeseries", &case, &profile, "--steps", steps]);
        assert_eq!(status(&out), 2, "{steps:?}");
        assert!(
            stderr(&out).contains("no leading zeros"),
            "{steps:?}: {}",
            stderr(&out)
        );
    }
}

#[test]
fn a_negative_zero_shunt_is_refused() {
    let text = dcs3_text();
    let at = text.find("[[line]]\n").unwrap() + "[[line]]\n".len();
    let case = Temp::with(
        "negative-zero.toml",
        format!("{}g_us_per_km = -0.0\n{}", &text[..at], &text[at..]),
    );
    let out = run(&["validate", case.path()]);
    assert_eq!(status(&out), 1);
    assert!(stderr(&out).contains("g_us_per_km = -0"), "{}", stderr(&out));
}

#[test]
fn help_and_readme_state_the_droop_law_and_what_an_island_is() {
    let help = stdout(&run(&["solve", "--help"]));
    assert!(help.contains("P = P_set - (V - V_ref)/k"), "{help}");
    assert!(help.contains("|V - V_set| <= deadband_pu"), "{help}");
    assert!(
        help.contains("island       buses joined by lines and PFCs in service"),
        "{help}"
    );
    let readme = std::fs::read_to_string(path("README.md")).unwrap();
    let conventions =
        &readme[readme.find("## Conventions").unwrap()..readme.find("## Architecture").unwrap()];
    assert!(conventions.contains("**Droop buses.**") && conventions.contains("deadband_pu"));
    assert!(conventions.contains("**Islands.**"));
    // A target beyond the ratio limit is held (exit 0), an error only with --strict-limits.
    let ratio = &conventions[conventions.find("**Ratio limit.**").unwrap()..];
    assert!(
        ratio.contains("held at the limit")
            && ratio.contains("(exit 0)")
            && ratio.contains("--strict-limits")
    );
    let format = std::fs::read_to_string(path("docs/case-format.md")).unwrap();
    let opening = &format[..format.find("General rules").unwrap()];
    assert!(opening.contains("`[[dcdc]]`"), "{opening}");
    assert!(format.contains("**Grids of different configurations in one case.**"));
}

#[test]
fn study_json_on_exit_3_carries_the_error() {
    let case = data("cigre_dcs3.toml");
    let out = run(&[
        "sweep",
        &case,
        "--pfc",
        "SPDC-1",
        "--quantity",
        "n_h",
        "--from",
        "-1.5",
        "--to",
        "0",
        "--steps",
        "4",
        "--format",
        "json",
    ]);
    assert_eq!(status(&out), 3, "{}", stderr(&out));
    let doc = json(&out);
    assert_eq!(doc["exit_status"], 3);
    assert!(
        doc["error"]
            .as_str()
            .unwrap()
            .contains("3 of 4 sweep points did not solve"),
        "{doc}"
    );
    let diverging = Temp::with(
        "diverging.toml",
        dcs3_text().replacen(
            "p_mw = -250.0                    # -0.5 pu",
            "p_mw = -300000.0",
            1,
        ),
    );
    let out = run(&["contingency", diverging.path(), "--format", "json"]);
    assert_eq!(status(&out), 3, "{}", stderr(&out));
    let doc = json(&out);
    assert_eq!(doc["exit_status"], 3);
    assert!(
        doc["error"]
            .as_str()
            .unwrap()
            .contains("the base case does not solve"),
        "{doc}"
    );
    // A screen whose base solves has no error.
    let doc = json(&run(&["contingency", &case, "--format", "json"]));
    assert_eq!(doc["exit_status"], 0);
    assert!(doc.get("error").is_none());
}

#[test]
fn a_dcdc_is_not_taken_for_a_pfc() {
    let b4 = data("cigre_b4.toml");
    let out = run(&["solve", &b4, "--pfc", "Cd-B1=p_mw:500"]);
    assert_eq!(status(&out), 2);
    assert!(
        stderr(&out).contains("\"Cd-B1\" is a DC/DC converter, not a PFC"),
        "{}",
        stderr(&out)
    );
    let out = run(&[
        "sweep", &b4, "--pfc", "Cd-B1", "--from", "0", "--to", "1", "--steps", "3",
    ]);
    assert_eq!(status(&out), 2);
    assert!(
        stderr(&out).contains("\"Cd-B1\" is a DC/DC converter, not a PFC"),
        "{}",
        stderr(&out)
    );
    let out = run(&["solve", &b4, "--pfc", "NOPE=blocked"]);
    assert!(stderr(&out).contains("unknown PFC"), "{}", stderr(&out));
}

#[test]
fn a_held_current_target_is_reported_in_ka() {
    let case = path("tests/golden/cases/dcs3_nhmax_small.toml");
    let case = case.to_str().unwrap();
    let out = run(&["solve", case, "--strict-limits", "--pfc", "SPDC-1=i_ka:0.4"]);
    assert_eq!(status(&out), 3);
    let err = stderr(&out);
    assert!(err.contains("target 0.4 kA on line"), "{err}");
    assert!(err.contains("the line carries 0.27279 kA"), "six digits: {err}");
    let out = run(&["solve", case, "--strict-limits"]);
    assert!(
        stderr(&out).contains("the line carries 0.436167 pu"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn a_negative_zero_deadband_is_refused() {
    let case = std::fs::read_to_string(path("tests/cases/droop_islands.toml")).unwrap();
    // After the first droop bus's droop_pu line.
    let at = case.find("droop_pu").expect("the case has a droop bus");
    let end = at + case[at..].find('\n').unwrap();
    let edited = format!("{}\ndeadband_pu = -0.0{}", &case[..end], &case[end..]);
    let file = Temp::with("negative-zero-deadband.toml", edited);
    let out = run(&["validate", file.path()]);
    assert_eq!(status(&out), 1);
    assert!(stderr(&out).contains("deadband_pu = -0"), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("(-0 counts as negative)"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn export_says_that_circuits_are_combined() {
    let out = run(&["export-matacdc", &data("cigre_dcs3.toml"), "--pfc", "blocked"]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    assert!(
        stderr(&out).contains("MATACDC has no circuits column"),
        "{}",
        stderr(&out)
    );
    assert!(stderr(&out).contains("A1-B1 (2)"), "{}", stderr(&out));
}
