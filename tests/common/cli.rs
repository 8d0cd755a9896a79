//! The `hvdcflow` binary run from the crate root, and the assertions on what it prints: exit
//! status, standard output and standard error.

use std::io::Write;
use std::process::{Command, Output, Stdio};

/// The binary as a command started in the crate root (where relative paths like
/// `data/cigre_dcs3.toml` resolve).
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hvdcflow"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// Runs the binary with `args` and waits for it.
pub fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("run hvdcflow")
}

/// Runs with `input` on standard input.
pub fn run_with_stdin(args: &[&str], input: &[u8]) -> Output {
    let mut child = bin()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn hvdcflow");
    let mut stdin = child.stdin.take().expect("stdin");
    stdin.write_all(input).expect("write stdin");
    drop(stdin);
    child.wait_with_output().expect("wait")
}

/// Runs and returns (exit status or -1 if killed by a signal, stdout, stderr), the texts decoded
/// lossily.
pub fn run_lossy(args: &[&str]) -> (i32, String, String) {
    let out = run(args);
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Standard output, which must be UTF-8.
pub fn stdout(out: &Output) -> String {
    String::from_utf8(out.stdout.clone()).expect("stdout is UTF-8")
}

/// Standard error, which must be UTF-8.
pub fn stderr(out: &Output) -> String {
    String::from_utf8(out.stderr.clone()).expect("stderr is UTF-8")
}

/// The exit status, checking that standard error shows no panic.
pub fn status(out: &Output) -> i32 {
    assert!(!stderr(out).contains("panicked"), "panic: {}", stderr(out));
    out.status.code().expect("an exit status")
}

/// Checks exit 0 and no panic on stderr; returns stdout.
pub fn assert_success(out: &Output) -> String {
    assert_eq!(
        out.status.code(),
        Some(0),
        "exit status; stderr:\n{}",
        stderr(out)
    );
    assert!(!stderr(out).contains("panicked"));
    stdout(out)
}

/// Checks the exit status, that stderr contains every fragment and no panic; returns stderr.
pub fn assert_fails(out: &Output, code: i32, fragments: &[&str]) -> String {
    let err = failed_with(out, code);
    assert_contains_all(&err, fragments);
    err
}

/// [`assert_fails`], and the message is exactly one line, ends with a newline and holds no raw
/// control character.
pub fn assert_fails_one_line(out: &Output, code: i32, fragments: &[&str]) -> String {
    let err = failed_with(out, code);
    assert_eq!(err.lines().count(), 1, "exactly one line on stderr:\n{err}");
    assert!(err.ends_with('\n'), "stderr ends with a newline: {err:?}");
    assert!(
        !err.trim_end_matches('\n').chars().any(|c| c.is_control()),
        "raw control character on stderr: {err:?}"
    );
    assert_contains_all(&err, fragments);
    err
}

/// Checks the exit status and that stderr shows no panic; returns stderr.
fn failed_with(out: &Output, code: i32) -> String {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(code), "exit status; stderr:\n{err}");
    assert!(!err.contains("panicked"), "panic on stderr:\n{err}");
    err
}

fn assert_contains_all(err: &str, fragments: &[&str]) {
    for f in fragments {
        assert!(err.contains(f), "stderr lacks {f:?}:\n{err}");
    }
}

/// `base` with each `(from, to)` replaced; each `from` must occur exactly once.
pub fn edited(base: &str, edits: &[(&str, &str)]) -> String {
    let mut text = base.to_string();
    for (from, to) in edits {
        assert_eq!(
            text.matches(from).count(),
            1,
            "edit target {from:?} must occur once"
        );
        text = text.replacen(from, to, 1);
    }
    text
}

/// Parses CSV output into rows of cells (RFC 4180 quotes, as the `error` column has; no field
/// holds a line end).
pub fn csv_cells(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .map(|l| {
            let mut row = vec![String::new()];
            let mut quoted = false;
            let mut chars = l.chars().peekable();
            while let Some(c) = chars.next() {
                match (c, quoted) {
                    ('"', true) if chars.peek() == Some(&'"') => {
                        chars.next();
                        row.last_mut().unwrap().push('"');
                    }
                    ('"', _) => quoted = !quoted,
                    (',', false) => row.push(String::new()),
                    (c, _) => row.last_mut().unwrap().push(c),
                }
            }
            row
        })
        .collect()
}
