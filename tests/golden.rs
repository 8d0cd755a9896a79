//! Golden outputs: the JSON (or CSV) that the command line printed for the shipped cases and the
//! studies before the architecture step (issue 11), kept in `tests/golden/expected/`, compared
//! with what the binary prints now. Numbers must agree to 1e-12 (relative to their magnitude, at
//! least 1e-12 absolute), everything else (ids, keys, messages, exit statuses) exactly.
//!
//! The expected files were written by the code before the step with
//! `HVDCFLOW_BLESS=1 cargo test --test golden`; a fix that changes an output on purpose rewrites
//! its file the same way, and the commit says which and why (see `tests/golden/README.md`).

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// Relative (and smallest absolute) tolerance of a number.
const TOL: f64 = 1e-12;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The kind of output a golden run compares.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    /// One JSON document: numbers to [`TOL`], the rest exactly.
    Json,
    /// CSV: cell by cell, numbers to [`TOL`].
    Csv,
    /// A text table: exactly (its numbers are rounded for reading).
    Text,
}

/// One golden run: a name (the expected file's stem), the arguments, and the kind of output.
struct Run {
    name: String,
    args: Vec<String>,
    kind: Kind,
}

fn run(name: &str, args: &[&str]) -> Run {
    Run {
        name: name.to_string(),
        args: args.iter().map(|s| s.to_string()).collect(),
        kind: Kind::Json,
    }
}

fn csv(name: &str, args: &[&str]) -> Run {
    Run {
        kind: Kind::Csv,
        ..run(name, args)
    }
}

fn text(name: &str, args: &[&str]) -> Run {
    Run {
        kind: Kind::Text,
        ..run(name, args)
    }
}

/// Every case file of `dir` (relative to the crate root), sorted.
fn cases(dir: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root().join(dir))
        .expect("case directory")
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        // Dynamic scenarios (`[simulation]`) are not cases.
        .filter(|p| {
            !std::fs::read_to_string(p)
                .unwrap_or_default()
                .contains("\n[simulation]\n")
        })
        .map(|p| format!("{dir}/{}", p.file_name().unwrap().to_string_lossy()))
        .collect();
    v.sort();
    v
}

fn stem(path: &str) -> String {
    Path::new(path)
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .into_owned()
}

fn manifest() -> Vec<Run> {
    let mut runs = Vec::new();
    for dir in ["data", "tests/cases", "tests/cases/invalid", "tests/golden/cases"] {
        for case in cases(dir) {
            let name = format!("solve_{}", stem(&case));
            runs.push(run(&name, &["solve", &case, "--format", "json"]));
        }
    }
    let dcs3 = "data/cigre_dcs3.toml";
    let b4 = "data/cigre_b4.toml";
    let g = |s: &str| format!("tests/golden/cases/{s}.toml");
    runs.extend([
        run(
            "solve_dcs3_blocked",
            &["solve", dcs3, "--pfc", "SPDC-1=blocked", "--format", "json"],
        ),
        run(
            "solve_dcs3_0.4",
            &["solve", dcs3, "--pfc", "SPDC-1=p_pu:0.4", "--format", "json"],
        ),
        run(
            "solve_dcs3_sparse",
            &["solve", dcs3, "--solver", "sparse", "--format", "json"],
        ),
        run(
            "solve_nhmax_strict",
            &["solve", &g("dcs3_nhmax"), "--strict-limits", "--format", "json"],
        ),
        run(
            "solve_rating_strict",
            &["solve", &g("dcs3_rating"), "--strict-limits", "--format", "json"],
        ),
        csv(
            "csv_dcs3_all",
            &["solve", dcs3, "--format", "csv", "--table", "all"],
        ),
        csv(
            "csv_b4_lines",
            &["solve", b4, "--format", "csv", "--table", "lines"],
        ),
        csv(
            "csv_b4_dcdcs",
            &["solve", b4, "--format", "csv", "--table", "dcdcs"],
        ),
        csv(
            "csv_b4_islands",
            &["solve", b4, "--format", "csv", "--table", "islands"],
        ),
        csv(
            "csv_b4_summary",
            &["solve", b4, "--format", "csv", "--table", "summary"],
        ),
        csv(
            "csv_rating_pfcs",
            &["solve", &g("dcs3_rating"), "--format", "csv", "--table", "pfcs"],
        ),
        csv(
            "csv_band_violations",
            &[
                "solve",
                &g("dcs3_band"),
                "--format",
                "csv",
                "--table",
                "violations",
            ],
        ),
        run(
            "sweep_dcs3_p_pu",
            &[
                "sweep", dcs3, "--pfc", "SPDC-1", "--from", "0.2", "--to", "0.8", "--steps", "13",
                "--format", "json",
            ],
        ),
        run(
            "sweep_dcs3_n_h",
            &[
                "sweep",
                dcs3,
                "--pfc",
                "SPDC-1",
                "--quantity",
                "n_h",
                "--from",
                "-0.004",
                "--to",
                "0.004",
                "--steps",
                "9",
                "--format",
                "json",
            ],
        ),
        run(
            "sweep_dcs3_p_mw_wide",
            &[
                "sweep",
                dcs3,
                "--pfc",
                "SPDC-1",
                "--quantity",
                "p_mw",
                "--from",
                "-500",
                "--to",
                "1000",
                "--steps",
                "16",
                "--format",
                "json",
            ],
        ),
        csv(
            "sweep_dcs3_i_ka_csv",
            &[
                "sweep",
                dcs3,
                "--pfc",
                "SPDC-1",
                "--quantity",
                "i_ka",
                "--from",
                "0.2",
                "--to",
                "0.5",
                "--steps",
                "4",
                "--format",
                "csv",
            ],
        ),
        run("contingency_dcs3", &["contingency", dcs3, "--format", "json"]),
        run(
            "contingency_dcs3_converters",
            &["contingency", dcs3, "--converters", "--format", "json"],
        ),
        run(
            "contingency_band",
            &["contingency", &g("dcs3_band"), "--format", "json"],
        ),
        run("contingency_b4", &["contingency", b4, "--format", "json"]),
        csv("contingency_dcs3_csv", &["contingency", dcs3, "--format", "csv"]),
        run("place_dcs3", &["place", dcs3, "--format", "json"]),
        run(
            "place_dcs3_shift",
            &["place", dcs3, "--shift-mw", "-120", "--format", "json"],
        ),
        run("place_b4", &["place", b4, "--format", "json"]),
        csv(
            "timeseries_dcs3",
            &[
                "timeseries",
                dcs3,
                "data/cigre_dcs3_year.csv",
                "--steps",
                "0..1500",
                "--quiet",
            ],
        ),
        csv(
            "timeseries_dcs3_late",
            &[
                "timeseries",
                dcs3,
                "data/cigre_dcs3_year.csv",
                "--steps",
                "6000..6300",
                "--quiet",
            ],
        ),
        run("validate_dcs3", &["validate", dcs3, "--format", "json"]),
        run("validate_b4", &["validate", b4, "--format", "json"]),
        text("text_solve_dcs3", &["solve", dcs3]),
        text(
            "text_solve_dcs3_blocked",
            &["solve", dcs3, "--pfc", "SPDC-1=blocked"],
        ),
        text("text_solve_b4", &["solve", b4]),
        text("text_solve_rating", &["solve", &g("dcs3_rating")]),
        text("text_solve_band", &["solve", &g("dcs3_band")]),
        text(
            "text_solve_droop_islands",
            &["solve", "tests/cases/droop_islands.toml"],
        ),
        text(
            "text_sweep_dcs3",
            &[
                "sweep", dcs3, "--pfc", "SPDC-1", "--from", "0.2", "--to", "0.8", "--steps", "7",
            ],
        ),
        text("text_contingency_dcs3", &["contingency", dcs3, "--converters"]),
        text("text_contingency_b4", &["contingency", b4]),
        text("text_validate_dcs3", &["validate", dcs3]),
        csv("csv_place_dcs3", &["place", dcs3, "--format", "csv"]),
        csv(
            "csv_sweep_dcs3_p_pu",
            &[
                "sweep", dcs3, "--pfc", "SPDC-1", "--from", "0.2", "--to", "0.8", "--steps", "7", "--format",
                "csv",
            ],
        ),
        csv("csv_b4_buses", &["solve", b4, "--format", "csv"]),
        csv(
            "csv_b4_pfcs",
            &["solve", b4, "--format", "csv", "--table", "pfcs"],
        ),
        csv(
            "csv_b4_violations",
            &["solve", b4, "--format", "csv", "--table", "violations"],
        ),
        csv("csv_b4_all", &["solve", b4, "--format", "csv", "--table", "all"]),
        csv("csv_validate_dcs3", &["validate", dcs3, "--format", "csv"]),
        csv(
            "csv_failure_summary",
            &[
                "solve",
                &g("dcs3_nhmax"),
                "--strict-limits",
                "--format",
                "csv",
                "--table",
                "summary",
            ],
        ),
    ]);
    runs
}

/// Output and exit status of a run, as one text: `exit N` on the first line, the output after.
fn output(r: &Run) -> String {
    // HVDCFLOW_GOLDEN_BIN runs another build (an older one, to check what a change changed).
    let bin =
        std::env::var("HVDCFLOW_GOLDEN_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_hvdcflow").to_string());
    let out = Command::new(bin)
        .args(&r.args)
        .current_dir(root())
        .output()
        .expect("the binary runs");
    format!(
        "exit {}\n{}",
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout)
    )
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= TOL * a.abs().max(b.abs()).max(1.0)
}

/// Differences between two JSON values, with their paths.
fn diff_json(path: &str, a: &Value, b: &Value, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap_or(f64::NAN), y.as_f64().unwrap_or(f64::NAN));
            if !close(x, y) {
                out.push(format!("{path}: expected {x:e}, got {y:e}"));
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            if x.len() != y.len() {
                out.push(format!("{path}: expected {} entries, got {}", x.len(), y.len()));
            }
            for (k, (p, q)) in x.iter().zip(y).enumerate() {
                diff_json(&format!("{path}[{k}]"), p, q, out);
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            let kx: Vec<&String> = x.keys().collect();
            let ky: Vec<&String> = y.keys().collect();
            if kx != ky {
                out.push(format!("{path}: expected keys {kx:?}, got {ky:?}"));
            }
            for (k, p) in x {
                if let Some(q) = y.get(k) {
                    diff_json(&format!("{path}.{k}"), p, q, out);
                }
            }
        }
        _ if a == b => {}
        _ => out.push(format!("{path}: expected {a}, got {b}")),
    }
}

/// Differences between two CSV texts, cell by cell (numbers to [`TOL`]).
fn diff_csv(a: &str, b: &str, out: &mut Vec<String>) {
    let (la, lb): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    if la.len() != lb.len() {
        out.push(format!("expected {} lines, got {}", la.len(), lb.len()));
    }
    for (k, (x, y)) in la.iter().zip(&lb).enumerate() {
        let (cx, cy): (Vec<&str>, Vec<&str>) = (x.split(',').collect(), y.split(',').collect());
        if cx.len() != cy.len() {
            out.push(format!("line {}: expected `{x}`, got `{y}`", k + 1));
            continue;
        }
        for (c, (p, q)) in cx.iter().zip(&cy).enumerate() {
            let same = match (p.parse::<f64>(), q.parse::<f64>()) {
                (Ok(u), Ok(v)) => close(u, v),
                _ => p == q,
            };
            if !same {
                out.push(format!(
                    "line {} field {}: expected `{p}`, got `{q}`",
                    k + 1,
                    c + 1
                ));
            }
        }
    }
}

fn compare(r: &Run, expected: &str, got: &str) -> Vec<String> {
    let mut out = Vec::new();
    let (eh, eb) = expected.split_once('\n').unwrap_or((expected, ""));
    let (gh, gb) = got.split_once('\n').unwrap_or((got, ""));
    if eh != gh {
        out.push(format!("expected `{eh}`, got `{gh}`"));
    }
    match r.kind {
        Kind::Csv => diff_csv(eb, gb, &mut out),
        Kind::Text => {
            for (k, (x, y)) in eb.lines().zip(gb.lines()).enumerate() {
                if x != y {
                    out.push(format!("line {}: expected `{x}`, got `{y}`", k + 1));
                }
            }
            if eb.lines().count() != gb.lines().count() {
                out.push(format!(
                    "expected {} lines, got {}",
                    eb.lines().count(),
                    gb.lines().count()
                ));
            }
        }
        Kind::Json => match (
            serde_json::from_str::<Value>(eb),
            serde_json::from_str::<Value>(gb),
        ) {
            (Ok(a), Ok(b)) => diff_json("$", &a, &b, &mut out),
            (Err(e), _) => out.push(format!("the expected file is not JSON: {e}")),
            (_, Err(e)) => out.push(format!("the output is not JSON: {e}")),
        },
    }
    out
}

#[test]
fn outputs_match_the_golden_files() {
    let dir = root().join("tests/golden/expected");
    let bless = std::env::var_os("HVDCFLOW_BLESS").is_some();
    let mut failures = Vec::new();
    let runs = manifest();
    for r in &runs {
        let ext = match r.kind {
            Kind::Json => "json",
            Kind::Csv => "csv",
            Kind::Text => "txt",
        };
        let file = dir.join(format!("{}.{ext}", r.name));
        let got = output(r);
        // HVDCFLOW_BLESS=1 writes every file; HVDCFLOW_BLESS=name,name writes those only;
        // HVDCFLOW_BLESS=changed writes those that no longer match (within the tolerance).
        let how = std::env::var("HVDCFLOW_BLESS").unwrap_or_default();
        let blessed = bless && (how == "1" || how.split(',').any(|n| n == r.name));
        if blessed || (bless && !file.exists()) {
            std::fs::write(&file, &got).expect("write golden file");
            continue;
        }
        let expected = std::fs::read_to_string(&file)
            .unwrap_or_else(|e| panic!("{}: {e} (HVDCFLOW_BLESS=1 writes it)", file.display()));
        let d = compare(r, &expected, &got);
        if how == "changed" && !d.is_empty() {
            std::fs::write(&file, &got).expect("write golden file");
            continue;
        }
        if !d.is_empty() {
            let shown: Vec<&String> = d.iter().take(8).collect();
            failures.push(format!(
                "{} ({}): {} difference(s): {shown:#?}",
                r.name,
                r.args.join(" "),
                d.len()
            ));
        }
    }
    assert!(runs.len() > 40, "the manifest lists {} runs", runs.len());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_comparison_catches_a_change() {
    // The comparison itself must be able to fail: a number off by 1e-9, a changed key, a changed
    // string, a CSV cell.
    let r = run("x", &[]);
    let a = "exit 0\n{\"a\": 1.0, \"b\": \"x\"}";
    assert!(compare(&r, a, a).is_empty());
    assert!(!compare(&r, a, "exit 0\n{\"a\": 1.000000001, \"b\": \"x\"}").is_empty());
    assert!(compare(&r, a, "exit 0\n{\"a\": 1.0000000000001, \"b\": \"x\"}").is_empty());
    assert!(!compare(&r, a, "exit 0\n{\"a\": 1.0, \"c\": \"x\"}").is_empty());
    assert!(!compare(&r, a, "exit 0\n{\"a\": 1.0, \"b\": \"y\"}").is_empty());
    assert!(!compare(&r, a, "exit 3\n{\"a\": 1.0, \"b\": \"x\"}").is_empty());
    let c = csv("x", &[]);
    assert!(!compare(&c, "exit 0\nh,k\n1,2\n", "exit 0\nh,k\n1,2.001\n").is_empty());
    assert!(compare(&c, "exit 0\nh,k\n1,2\n", "exit 0\nh,k\n1,2.0\n").is_empty());
}
