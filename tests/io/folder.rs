//! A case as a folder of CSV tables (issue 14, item 3, the reading and writing part): every
//! shipped case written as a folder reads back to the same grid, the binary reads a folder
//! wherever it takes CASE and `generate --output-dir` writes one, and bad tables are named by
//! file, line, element and column.

use std::path::Path;

use hvdcflow::io::folder::{load_case_folder, to_case_folder};
use hvdcflow::{load_case, to_toml};

use crate::common::cli::{run, status, stderr, stdout};
use crate::common::path;
use crate::common::temp::Temp;

/// The (file name, text) pairs of a case folder.
type Files<'a> = Vec<(&'a str, String)>;

/// Writes `files` into a new temporary folder.
fn folder(name: &str, files: &[(&str, String)]) -> Temp {
    let dir = Temp::new(name);
    std::fs::create_dir_all(&dir.0).unwrap();
    for (file, text) in files {
        std::fs::write(dir.0.join(file), text).unwrap();
    }
    dir
}

#[test]
fn every_shipped_case_reads_back_from_its_folder() {
    let mut cases = vec![path("data/cigre_dcs3.toml"), path("data/cigre_b4.toml")];
    for entry in std::fs::read_dir(path("tests/cases")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            cases.push(p);
        }
    }
    assert!(cases.len() >= 9, "{cases:?}");
    for case in cases {
        let grid = load_case(&case).unwrap();
        let files = to_case_folder(&grid);
        let dir = folder("case-folder", &files);
        let back = load_case_folder(&dir.0).unwrap_or_else(|e| panic!("{}: {e}", case.display()));
        assert_eq!(to_toml(&back), to_toml(&grid), "{}", case.display());
        // load_case takes the folder too.
        assert_eq!(to_toml(&load_case(&dir.0).unwrap()), to_toml(&grid));
    }
}

#[test]
fn ids_that_look_like_numbers_stay_text() {
    let grid = load_case(path("data/cigre_dcs3.toml")).unwrap();
    let mut files = to_case_folder(&grid);
    for (_, text) in files.iter_mut() {
        *text = text.replace("Bb-A1", "007");
    }
    let dir = folder("numeric-ids", &files);
    let back = load_case_folder(&dir.0).unwrap();
    assert!(back.buses().iter().any(|b| b.id == "007"));
}

#[test]
fn the_binary_reads_and_generate_writes_a_folder() {
    let dir = Temp::new("generated-folder");
    let out = run(&[
        "generate",
        "40",
        "--seed",
        "3",
        "--pfcs",
        "1",
        "--output-dir",
        dir.path(),
    ]);
    assert_eq!(status(&out), 0, "{}", stderr(&out));
    assert_eq!(stdout(&out), "", "the case is in the folder only");
    for file in ["grid.csv", "buses.csv", "lines.csv", "pfcs.csv"] {
        assert!(Path::new(dir.path()).join(file).is_file(), "{file}");
    }
    let toml = run(&["generate", "40", "--seed", "3", "--pfcs", "1"]);
    let case = Temp::with("generated.toml", stdout(&toml));
    let from_folder = run(&["solve", dir.path(), "--format", "json"]);
    let from_toml = run(&["solve", case.path(), "--format", "json"]);
    assert_eq!(status(&from_folder), 0, "{}", stderr(&from_folder));
    assert_eq!(stdout(&from_folder), stdout(&from_toml));
    let valid = run(&["validate", dir.path()]);
    assert_eq!(
        stdout(&valid),
        "41 buses, 65 lines, 1 PFC, 0 DC/DC converters: valid\n"
    );
}

#[test]
fn bad_tables_name_the_file_line_element_and_column() {
    let grid = load_case(path("data/cigre_dcs3.toml")).unwrap();
    let files = to_case_folder(&grid);
    let edit = |file: &str, f: &dyn Fn(&str) -> String| -> Files {
        files
            .iter()
            .map(|(n, t)| (*n, if *n == file { f(t) } else { t.clone() }))
            .collect()
    };
    let cases: Vec<(Files, &[&str])> = vec![
        (
            edit("buses.csv", &|t| t.replacen("-250", "lots", 1)),
            &[
                "buses.csv:3",
                "bus \"Bb-B1\"",
                "column `p_mw`: `lots` is not a number",
            ],
        ),
        (
            edit("buses.csv", &|t| t.replacen("p_mw", "p_mww", 1)),
            &["buses.csv:3", "bus \"Bb-B1\"", "unknown field `p_mww`"],
        ),
        (
            edit("lines.csv", &|t| {
                let mut lines: Vec<String> = t.lines().map(String::from).collect();
                lines[2].push_str(",extra");
                lines.join("\n")
            }),
            &["lines.csv:3", "fields where the header has"],
        ),
        (
            files.iter().filter(|(n, _)| *n != "grid.csv").cloned().collect(),
            &["needs grid.csv"],
        ),
        (
            edit("buses.csv", &|t| t.replacen("Bb-B1", "Bb-A1", 1)),
            &["duplicate"],
        ),
    ];
    for (k, (files, fragments)) in cases.iter().enumerate() {
        let dir = folder(&format!("bad-folder-{k}"), files);
        let out = run(&["validate", dir.path()]);
        assert_eq!(status(&out), 1, "case {k}: {}", stderr(&out));
        for f in *fragments {
            assert!(
                stderr(&out).contains(f),
                "case {k}: {f:?} not in {}",
                stderr(&out)
            );
        }
        assert_eq!(stderr(&out).lines().count(), 1, "one line: {}", stderr(&out));
    }
}
