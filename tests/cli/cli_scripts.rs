//! The command line read the way a script reads it: the JSON document parsed on every exit status
//! (0, 1, 2, 3), every CSV table of `--format csv` and `--output-dir` parsed as one table (one
//! header row, the same number of fields in every row), `-o FILE`, `--quiet`, `validate`, a case on
//! standard input, `generate` followed by `solve`, `--solver dense` against `--solver sparse`, and
//! the help text's exit statuses and sign conventions.

use std::path::Path;
use std::process::Stdio;

use serde_json::Value;

use crate::common::cli::{bin, run, run_with_stdin, status, stderr, stdout};
use crate::common::json::json;
use crate::common::temp::Temp;
use crate::common::{data, dcs3_text};

/// A small valid case whose ids look like numbers or hold CSV specials: they must come out
/// verbatim (`007` stays `007`, not `7`) and as JSON strings.
const ODD_IDS: &str = r#"[grid]
name = "odd ids, \"quoted\""
base_power_mw = 100.0
base_voltage_kv = 320.0
configuration = "symmetric_monopole"

[[bus]]
id = "007"
type = "slack"
v_pu = 1.0

[[bus]]
id = "1e3"
type = "p"
p_mw = -50.0

[[bus]]
id = "a,b"
type = "p"
p_mw = 20.0

[[line]]
id = "10"
from = "007"
to = "1e3"
r_pu = 0.01

[[line]]
id = "say \"hi\""
from = "1e3"
to = "a,b"
r_pu = 0.02
"#;

/// A CSV text parsed as one table (RFC 4180: quoted fields may hold commas, doubled quotes and
/// line ends), checking that every row has as many fields as the header.
struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Csv {
    fn parse(text: &str) -> Csv {
        assert!(text.ends_with('\n'), "CSV ends with a line end: {text:?}");
        let mut records: Vec<Vec<String>> = Vec::new();
        let (mut record, mut field, mut quoted) = (Vec::new(), String::new(), false);
        let mut chars = text.chars().peekable();
        while let Some(c) = chars.next() {
            match (c, quoted) {
                ('"', true) if chars.peek() == Some(&'"') => {
                    field.push('"');
                    chars.next();
                }
                ('"', true) => quoted = false,
                ('"', false) => {
                    assert!(field.is_empty(), "quote inside an unquoted field in {text:?}");
                    quoted = true;
                }
                (',', false) => record.push(std::mem::take(&mut field)),
                ('\n', false) => {
                    record.push(std::mem::take(&mut field));
                    records.push(std::mem::take(&mut record));
                }
                ('\r', false) => panic!("CR outside quotes in {text:?}"),
                _ => field.push(c),
            }
        }
        assert!(!quoted, "unterminated quote in {text:?}");
        assert!(!records.is_empty(), "no header row in {text:?}");
        let header = records.remove(0);
        for r in &records {
            assert_eq!(r.len(), header.len(), "row {r:?} under header {header:?}");
        }
        assert!(
            records.iter().all(|r| r != &vec![String::new()]),
            "blank line in a plain CSV table: {text:?}"
        );
        Csv {
            header,
            rows: records,
        }
    }

    fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }

    fn column(&self, name: &str) -> Vec<&str> {
        let c = self.col(name);
        self.rows.iter().map(|r| r[c].as_str()).collect()
    }
}

fn header_of(names: &str) -> Vec<String> {
    names.split(',').map(str::to_string).collect()
}

const BUSES_HEADER: &str = "id,type,v_pu,v_kv,p_pu,p_mw,island,in_service";
const LINES_HEADER: &str =
    "id,from,to,p_from_pu,p_to_pu,p_from_mw,p_to_mw,loss_pu,loss_mw,i_ka,loading_percent,in_service";
const PFCS_HEADER: &str =
    "id,mode,input,output,n_h,dv_kv,p_pu,p_mw,converter_mw,line,at,p_target_pu,p_line_pu,\
i_target_ka,i_line_ka,target_met,at_limit,in_service";
const VIOLATIONS_HEADER: &str = "element,id,quantity,value,limit";
const SUMMARY_HEADER: &str = "case,converged,iterations,max_mismatch_pu,losses_pu,losses_mw,\
shunt_losses_pu,shunt_losses_mw,base_power_mw,base_voltage_kv,configuration,error";

// ---------------------------------------------------------------------------------------------
// JSON on every exit status.

#[test]
fn json_on_exit_0_has_bases_units_and_string_ids() {
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--format", "json"]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    let doc = json(&out);
    assert_eq!(doc["exit_status"], 0);
    assert_eq!(doc["converged"], true);
    assert_eq!(doc["bases"]["power_mw"], 500.0);
    assert_eq!(doc["bases"]["voltage_kv"], 800.0);
    assert_eq!(doc["bases"]["configuration"], "bipolar");
    assert_eq!(doc["units"]["_mw"], "MW");
    for table in ["buses", "lines", "pfcs"] {
        for e in doc[table].as_array().expect("array") {
            assert!(e["id"].is_string(), "{table}: {e}");
        }
    }
    let odd = Temp::with("odd-json.toml", ODD_IDS);
    let doc = json(&run(&["solve", odd.path(), "--format", "json"]));
    let ids: Vec<&str> = doc["buses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["id"].as_str().expect("id is a JSON string"))
        .collect();
    assert_eq!(ids, ["007", "1e3", "a,b"]);
    assert_eq!(doc["lines"][0]["id"], "10");
    assert_eq!(doc["bases"]["configuration"], "symmetric_monopole");
}

#[test]
fn json_on_exit_1() {
    let missing = run(&["solve", "no/such/case.toml", "--format", "json"]);
    assert_eq!(status(&missing), 1);
    let doc = json(&missing);
    assert_eq!(doc["exit_status"], 1);
    assert!(
        doc["error"].as_str().unwrap().contains("no/such/case.toml"),
        "{doc}"
    );
    assert!(
        stderr(&missing).contains("no/such/case.toml"),
        "error also on stderr"
    );

    let bad = Temp::with("bad-json.toml", ODD_IDS.replace("r_pu = 0.02", "r_pu = -0.02"));
    for cmd in ["solve", "validate"] {
        let out = run(&[cmd, bad.path(), "--format", "json"]);
        assert_eq!(status(&out), 1, "{cmd}");
        let doc = json(&out);
        assert_eq!(doc["exit_status"], 1);
        let msg = doc["error"].as_str().unwrap();
        assert!(msg.contains("r_pu") && msg.contains("-0.02"), "{cmd}: {msg}");
        assert!(msg.contains(bad.path()), "{cmd}: {msg}");
    }
}

#[test]
fn json_on_exit_2_also_for_usage_errors_clap_rejects() {
    let case = data("cigre_dcs3.toml");
    let cases: [&[&str]; 5] = [
        &["solve", &case, "--format", "json", "--pfc", "NOPE=blocked"],
        &["solve", &case, "--format", "json", "--tolerance", "0"],
        &["solve", &case, "--format=json", "--bogus"],
        &["solve", "--format", "json"],
        &["solve", &case, "--format", "json", "--table", "lines"],
    ];
    for args in cases {
        let out = run(args);
        assert_eq!(status(&out), 2, "{args:?}: {}", stderr(&out));
        let doc = json(&out);
        assert_eq!(doc["exit_status"], 2, "{args:?}");
        assert!(!doc["error"].as_str().unwrap().is_empty(), "{args:?}");
        assert!(!stderr(&out).is_empty(), "{args:?}: the error is on stderr too");
    }
    // Without --format json a usage error prints nothing on standard output.
    let out = run(&["solve", &case, "--bogus"]);
    assert_eq!(status(&out), 2);
    assert_eq!(stdout(&out), "");
}

#[test]
fn json_on_exit_2_names_the_missing_argument() {
    let out = run(&["solve", "--format", "json"]);
    assert_eq!(status(&out), 2);
    let doc = json(&out);
    assert_eq!(
        doc["error"], "the following required arguments were not provided: <CASE>",
        "{doc}"
    );
}

#[test]
fn json_on_exit_4_carries_the_status_and_the_error() {
    let case = Temp::with(
        "band.toml",
        dcs3_text().replacen("[grid]\n", "[grid]\nv_max_pu = 1.005\n", 1),
    );
    let out = run(&["solve", case.path(), "--fail-on-violation", "--format", "json"]);
    assert_eq!(status(&out), 4, "{}", stderr(&out));
    let doc = json(&out);
    assert_eq!(doc["exit_status"], 4, "{doc}");
    let error = doc["error"].as_str().expect("an error message");
    assert!(
        error.contains("violation(s) of limits (--fail-on-violation)"),
        "{error}"
    );
    assert!(
        stderr(&out).contains(error),
        "the same message on stderr: {}",
        stderr(&out)
    );
    // The result is all there: the violations the status is about.
    assert!(!doc["violations"].as_array().unwrap().is_empty());
    // Without the flag: exit 0, no error.
    let out = run(&["solve", case.path(), "--format", "json"]);
    assert_eq!(status(&out), 0);
    let doc = json(&out);
    assert_eq!(doc["exit_status"], 0);
    assert!(doc.get("error").is_none(), "{doc}");
}

#[test]
fn json_when_the_output_cannot_be_written_is_on_standard_output() {
    let case = data("cigre_dcs3.toml");
    let out = run(&[
        "solve",
        &case,
        "--format",
        "json",
        "-o",
        "/nonexistent-dir/x.json",
    ]);
    assert_eq!(status(&out), 2);
    let doc = json(&out);
    assert_eq!(doc["exit_status"], 2);
    assert!(
        doc["error"].as_str().unwrap().contains("/nonexistent-dir/x.json"),
        "{doc}"
    );
    assert_eq!(stderr(&out).lines().count(), 1, "reported once: {}", stderr(&out));

    let blocker = Temp::with("blocker.json", "a file, not a directory");
    for extra in [&[][..], &["-o", "-"][..]] {
        let mut args = vec!["solve", &case, "--format", "json", "--output-dir", blocker.path()];
        args.extend_from_slice(extra);
        let out = run(&args);
        assert_eq!(status(&out), 2, "{args:?}");
        let doc = json(&out);
        assert_eq!(doc["exit_status"], 2, "{args:?}");
        assert!(doc["error"].as_str().unwrap().contains("--output-dir"), "{doc}");
    }
    // A failed study output too.
    let out = run(&[
        "place",
        &case,
        "--format",
        "json",
        "-o",
        "/nonexistent-dir/p.json",
    ]);
    assert_eq!(status(&out), 2);
    assert_eq!(json(&out)["exit_status"], 2);
}

#[test]
fn an_output_that_cannot_be_written_is_one_status() {
    let case = data("cigre_dcs3.toml");
    let full = run(&["solve", &case, "-o", "/dev/full"]);
    assert_eq!(status(&full), 2, "{}", stderr(&full));
    let to_full = bin()
        .args(["solve", &case])
        .stdout(std::fs::File::create("/dev/full").expect("/dev/full"))
        .output()
        .expect("run hvdcflow");
    assert_eq!(status(&to_full), 2, "{}", stderr(&to_full));
    assert!(
        stderr(&to_full).contains("cannot write the output"),
        "{}",
        stderr(&to_full)
    );
}

#[test]
fn json_on_exit_3_has_the_diagnostics() {
    let out = run(&[
        "solve",
        &data("cigre_dcs3.toml"),
        "--format",
        "json",
        "--max-iterations",
        "1",
    ]);
    assert_eq!(status(&out), 3);
    let doc = json(&out);
    assert_eq!(doc["exit_status"], 3);
    assert_eq!(doc["converged"], false);
    assert_eq!(doc["iterations"], 1);
    assert!(doc["error"].as_str().unwrap().contains("did not converge"));
    let history = doc["mismatch_history_pu"].as_array().expect("history");
    assert_eq!(history.len(), 2, "flat start and one iterate: {history:?}");
    assert!(history.iter().all(Value::is_f64));
    assert_eq!(doc["max_mismatch_pu"], history[1]);
    assert!(doc["worst_equation"].as_str().unwrap().contains('"'), "{doc}");
    let buses = doc["last_iterate"]["buses"].as_array().expect("buses");
    assert_eq!(buses.len(), 8);
    assert_eq!(buses[0]["id"], "Bb-A1");
    assert_eq!(buses[0]["v_pu"], 1.0);
    let pfcs = doc["last_iterate"]["pfcs"].as_array().expect("pfcs");
    assert_eq!(pfcs[0]["id"], "SPDC-1");
    assert!(pfcs[0]["n_h"].is_f64());
    assert_eq!(doc["bases"]["power_mw"], 500.0);
}

// ---------------------------------------------------------------------------------------------
// CSV.

#[test]
fn output_dir_writes_seven_plain_tables() {
    let dir = Temp::new("tables");
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--output-dir", dir.path()]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    assert_eq!(stdout(&out), "", "--output-dir alone leaves stdout empty");
    let read = |f: &str| Csv::parse(&std::fs::read_to_string(dir.0.join(f)).expect(f));
    let expected = [
        ("buses.csv", BUSES_HEADER, 8),
        ("lines.csv", LINES_HEADER, 8),
        ("pfcs.csv", PFCS_HEADER, 1),
        (
            "dcdcs.csv",
            "id,mode,input,output,ratio,v_in_kv,v_out_kv,p_mw,p_set_mw,loading_percent,target_met,at_limit,in_service",
            0,
        ),
        (
            "islands.csv",
            "island,buses,base_voltage_kv,losses_mw,slack_p_mw,dcdc_in_mw,reference,droop_p_mw",
            1,
        ),
        ("violations.csv", VIOLATIONS_HEADER, 0),
        ("summary.csv", SUMMARY_HEADER, 1),
    ];
    for (file, header, rows) in expected {
        let t = read(file);
        assert_eq!(t.header, header_of(header), "{file}");
        assert_eq!(t.rows.len(), rows, "{file}");
    }
    let buses = read("buses.csv");
    let b1 = buses.rows.iter().find(|r| r[0] == "Bb-B1").expect("Bb-B1");
    let v: f64 = b1[buses.col("v_pu")].parse().unwrap();
    assert!((v - 1.0006926).abs() < 1e-7, "{v}");
    let pfcs = read("pfcs.csv");
    let n_h: f64 = pfcs.rows[0][pfcs.col("n_h")].parse().unwrap();
    assert!((n_h - -0.0019749).abs() < 1e-7, "{n_h}");
    let summary = read("summary.csv");
    assert_eq!(summary.column("converged"), ["true"]);
    assert_eq!(summary.column("case"), ["CIGRE B4 DCS3 with SPDC-PFC"]);
    assert_eq!(summary.column("configuration"), ["bipolar"]);
    assert_eq!(summary.column("error"), [""]);
    let losses: f64 = summary.column("losses_mw")[0].parse().unwrap();
    assert!((losses - 9.8066).abs() < 1e-3, "{losses}");
}

#[test]
fn csv_ids_are_verbatim() {
    let case = Temp::with("odd-csv.toml", ODD_IDS);
    let dir = Temp::new("odd-tables");
    let out = run(&["solve", case.path(), "--output-dir", dir.path()]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    let read = |f: &str| Csv::parse(&std::fs::read_to_string(dir.0.join(f)).expect(f));
    assert_eq!(read("buses.csv").column("id"), ["007", "1e3", "a,b"]);
    let lines = read("lines.csv");
    assert_eq!(lines.column("id"), ["10", "say \"hi\""]);
    assert_eq!(lines.column("to"), ["1e3", "a,b"]);
    assert_eq!(lines.column("loading_percent"), ["", ""], "no rating: empty");
    assert_eq!(read("summary.csv").column("case"), ["odd ids, \"quoted\""]);
    let text = std::fs::read_to_string(dir.0.join("buses.csv")).unwrap();
    assert!(text.contains("\n007,slack,"), "written verbatim:\n{text}");
}

#[test]
fn format_csv_prints_one_plain_table_equal_to_the_file() {
    let case = data("cigre_dcs3.toml");
    let dir = Temp::new("csv-vs-dir");
    assert_eq!(status(&run(&["solve", &case, "--output-dir", dir.path()])), 0);
    for (table, file) in [
        (None, "buses.csv"),
        (Some("buses"), "buses.csv"),
        (Some("lines"), "lines.csv"),
        (Some("pfcs"), "pfcs.csv"),
        (Some("violations"), "violations.csv"),
        (Some("summary"), "summary.csv"),
    ] {
        let mut args = vec!["solve", case.as_str(), "--format", "csv"];
        args.extend(table.iter().flat_map(|t| ["--table", *t]));
        let out = run(&args);
        assert_eq!(status(&out), 0, "{args:?}");
        let text = stdout(&out);
        Csv::parse(&text);
        let written = std::fs::read_to_string(dir.0.join(file)).unwrap();
        assert_eq!(text, written, "{args:?} against {file}");
    }
}

#[test]
fn output_dir_after_a_failed_solve() {
    let dir = Temp::new("failed-tables");
    let out = run(&[
        "solve",
        &data("cigre_dcs3.toml"),
        "--max-iterations",
        "1",
        "--output-dir",
        dir.path(),
    ]);
    assert_eq!(status(&out), 3);
    let read = |f: &str| Csv::parse(&std::fs::read_to_string(dir.0.join(f)).expect(f));
    assert_eq!(read("buses.csv").rows.len(), 0, "no results after a failure");
    assert_eq!(read("buses.csv").header, header_of(BUSES_HEADER));
    let summary = read("summary.csv");
    assert_eq!(summary.header, header_of(SUMMARY_HEADER));
    assert_eq!(summary.column("converged"), ["false"]);
    assert_eq!(summary.column("iterations"), ["1"]);
    assert!(summary.column("error")[0].contains("did not converge"));
}

// ---------------------------------------------------------------------------------------------
// -o FILE and --quiet.

#[test]
fn output_file_gets_the_output_and_stdout_nothing() {
    let file = Temp::new("out.json");
    let out = run(&[
        "solve",
        &data("cigre_dcs3.toml"),
        "--format",
        "json",
        "-o",
        file.path(),
    ]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    assert_eq!(stdout(&out), "");
    assert!(stderr(&out).contains(file.path()), "info line names the file");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&file.0).unwrap()).unwrap();
    assert_eq!(doc["exit_status"], 0);

    // The error document goes to the file too, the error message to stderr.
    let out = run(&["solve", "no-such.toml", "--format", "json", "-o", file.path()]);
    assert_eq!(status(&out), 1);
    assert_eq!(stdout(&out), "");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&file.0).unwrap()).unwrap();
    assert_eq!(doc["exit_status"], 1);

    // `-o -` is standard output.
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--format", "json", "-o", "-"]);
    assert_eq!(json(&out)["exit_status"], 0);
    assert!(!Path::new(env!("CARGO_MANIFEST_DIR")).join("-").exists());

    let table = Temp::new("out.txt");
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--output", table.path()]);
    assert_eq!(status(&out), 0);
    assert_eq!(stdout(&out), "");
    assert!(std::fs::read_to_string(&table.0).unwrap().contains("SPDC-1"));
}

#[test]
fn unwritable_output_is_usage() {
    let out = run(&["solve", &data("cigre_dcs3.toml"), "-o", "/nonexistent-dir/x.txt"]);
    assert_eq!(status(&out), 2);
    assert!(
        stderr(&out).contains("/nonexistent-dir/x.txt"),
        "{}",
        stderr(&out)
    );
    let blocker = Temp::with("blocker", "a file, not a directory");
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--output-dir", blocker.path()]);
    assert_eq!(status(&out), 2);
    assert!(stderr(&out).contains(blocker.path()), "{}", stderr(&out));
}

#[test]
fn quiet_silences_information_but_not_errors() {
    let case = data("cigre_dcs3.toml");
    let file = Temp::new("quiet.txt");
    let dir = Temp::new("quiet-dir");
    let loud = run(&["solve", &case, "-o", file.path(), "--output-dir", dir.path()]);
    assert_eq!(status(&loud), 0);
    assert_eq!(stderr(&loud).lines().count(), 2, "{}", stderr(&loud));
    let quiet = run(&[
        "solve",
        &case,
        "-o",
        file.path(),
        "--output-dir",
        dir.path(),
        "--quiet",
    ]);
    assert_eq!(status(&quiet), 0);
    assert_eq!(stderr(&quiet), "");
    let gen = run(&["generate", "10", "--seed", "3", "-q"]);
    assert_eq!(status(&gen), 0);
    assert_eq!(stderr(&gen), "");
    let err = run(&["solve", "no-such.toml", "--quiet"]);
    assert_eq!(status(&err), 1);
    assert!(stderr(&err).contains("no-such.toml"));
}

// ---------------------------------------------------------------------------------------------
// validate, standard input.

#[test]
fn validate_a_good_and_a_bad_case() {
    let out = run(&["validate", &data("cigre_dcs3.toml")]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    assert_eq!(
        stdout(&out),
        "8 buses, 8 lines, 1 PFC, 0 DC/DC converters: valid\n"
    );
    let doc = json(&run(&["validate", &data("cigre_dcs3.toml"), "--format", "json"]));
    assert_eq!(doc["exit_status"], 0);
    assert_eq!(doc["valid"], true);
    assert_eq!((doc["buses"].clone(), doc["lines"].clone()), (8.into(), 8.into()));
    let csv = Csv::parse(&stdout(&run(&[
        "validate",
        &data("cigre_dcs3.toml"),
        "--format",
        "csv",
    ])));
    assert_eq!(csv.column("valid"), ["true"]);

    let bad = Temp::with(
        "bad-validate.toml",
        ODD_IDS.replace("to = \"a,b\"", "to = \"nowhere\""),
    );
    let out = run(&["validate", bad.path()]);
    assert_eq!(status(&out), 1);
    assert_eq!(stdout(&out), "");
    let err = stderr(&out);
    assert!(err.contains(bad.path()) && err.contains("nowhere"), "{err}");
    // A case that is valid but does not solve (target out of reach) validates: nothing is solved.
    let text = dcs3_text();
    assert_eq!(text.matches("p_target_pu = 0.5 ").count(), 1);
    let far = Temp::with(
        "far-target.toml",
        text.replace("p_target_pu = 0.5 ", "p_target_pu = 1000 "),
    );
    assert_eq!(status(&run(&["solve", far.path(), "--strict-limits"])), 3);
    let out = run(&["validate", far.path(), "--quiet"]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    assert_eq!(
        stdout(&out),
        "8 buses, 8 lines, 1 PFC, 0 DC/DC converters: valid\n"
    );
}

#[test]
fn case_on_standard_input() {
    let text = std::fs::read(data("cigre_dcs3.toml")).unwrap();
    let from_stdin = run_with_stdin(&["solve", "-", "--format", "json"], &text);
    assert_eq!(status(&from_stdin), 0, "{}", stderr(&from_stdin));
    let from_file = run(&["solve", &data("cigre_dcs3.toml"), "--format", "json"]);
    assert_eq!(json(&from_stdin), json(&from_file));
    let out = run_with_stdin(&["validate", "-"], &text);
    assert_eq!(
        stdout(&out),
        "8 buses, 8 lines, 1 PFC, 0 DC/DC converters: valid\n"
    );

    let out = run_with_stdin(&["solve", "-"], b"[grid]\nbase_power_mw = \"x\"\n");
    assert_eq!(status(&out), 1);
    assert!(stderr(&out).contains("<stdin>"), "{}", stderr(&out));
    let out = run_with_stdin(&["validate", "-", "--format", "json"], b"\xff\xfe");
    assert_eq!(status(&out), 1);
    let doc = json(&out);
    assert!(doc["error"].as_str().unwrap().contains("UTF-8"), "{doc}");
}

#[test]
fn endless_standard_input_is_rejected_at_the_cap() {
    let zero = std::fs::File::open("/dev/zero").expect("/dev/zero");
    let out = bin()
        .args(["validate", "-"])
        .stdin(Stdio::from(zero))
        .output()
        .expect("run");
    assert_eq!(status(&out), 1);
    let err = stderr(&out);
    assert!(err.contains("<stdin>") && err.contains("256 MiB"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// generate, --solver.

#[test]
fn generate_then_solve() {
    let file = Temp::new("generated.toml");
    let out = run(&["generate", "300", "--seed", "1", "--pfcs", "3", "-o", file.path()]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    assert_eq!(stdout(&out), "");
    let text = std::fs::read_to_string(&file.0).unwrap();
    let to_stdout = run(&["generate", "300", "--seed", "1", "--pfcs", "3"]);
    assert_eq!(stdout(&to_stdout), text, "the same TOML on stdout");
    let grid = hvdcflow::parse_case(&text, "generated.toml").expect("a valid case");
    assert_eq!(grid.pfcs().len(), 3);
    assert_eq!(grid.buses().len(), 303);

    let out = run(&["solve", file.path(), "--format", "json"]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    assert_eq!(json(&out)["buses"].as_array().unwrap().len(), 303);
}

#[test]
fn generate_bad_arguments_are_usage() {
    for args in [&["generate", "1"][..], &["generate", "abc"], &["generate"]] {
        let out = run(args);
        assert_eq!(status(&out), 2, "{args:?}");
        assert_eq!(stdout(&out), "", "{args:?}");
        assert!(!stderr(&out).is_empty(), "{args:?}");
    }
    assert!(stderr(&run(&["generate", "1"])).contains("between 2 and"));
}

/// Bus voltages of a `--format json` solve, by id.
fn voltages(args: &[&str]) -> Vec<(String, f64)> {
    let out = run(args);
    assert_eq!(status(&out), 0, "{args:?}: {}", stderr(&out));
    json(&out)["buses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| (b["id"].as_str().unwrap().to_string(), b["v_pu"].as_f64().unwrap()))
        .collect()
}

#[test]
fn dense_and_sparse_solvers_agree() {
    let generated = Temp::new("dense-sparse.toml");
    let out = run(&[
        "generate",
        "120",
        "--seed",
        "7",
        "--pfcs",
        "2",
        "-o",
        generated.path(),
    ]);
    assert_eq!(status(&out), 0);
    // Solved to 1e-12 pu: at the default 1e-10 pu the voltages are determined only to about
    // 1e-12 pu (see tests/solver/sparse.rs), so the solutions, not the stopping points, are compared.
    for case in [data("cigre_dcs3.toml"), generated.path().to_string()] {
        let solve = |solver| {
            voltages(&[
                "solve",
                &case,
                "--format",
                "json",
                "--tolerance",
                "1e-12",
                "--solver",
                solver,
            ])
        };
        let (dense, sparse) = (solve("dense"), solve("sparse"));
        assert_eq!(dense.len(), sparse.len());
        for ((id, vd), (id2, vs)) in dense.iter().zip(&sparse) {
            assert_eq!(id, id2);
            assert!(
                (vd - vs).abs() <= 1e-12,
                "{case}: bus {id}: dense {vd} sparse {vs}"
            );
        }
    }
    let out = run(&["solve", &data("cigre_dcs3.toml"), "--solver", "qr"]);
    assert_eq!(status(&out), 2);
}

// ---------------------------------------------------------------------------------------------
// Help.

#[test]
fn help_has_exit_statuses_signs_and_case_format() {
    for args in [&["--help"][..], &["solve", "--help"]] {
        let out = run(args);
        assert_eq!(status(&out), 0);
        let text = stdout(&out);
        for fragment in [
            "Exit status",
            "0  solved",
            "1  the case could not be read or is invalid",
            "2  bad command-line usage",
            "3  the case is valid but the solve failed",
            "Sign conventions",
            "net injection into the DC grid, + = generation",
            "power from the from bus into the line",
            "V_out = (1 + n_H) * V_in",
            "output -> input",
            "base_power_mw",
            "r_ohm_per_km",
            "p_target_pu",
            "--output-dir",
            "--format csv",
        ] {
            assert!(text.contains(fragment), "{args:?} lacks {fragment:?}:\n{text}");
        }
    }
    let text = stdout(&run(&["--help"]));
    assert!(text.contains("hvdcflow generate") && text.contains("hvdcflow validate"));
}
