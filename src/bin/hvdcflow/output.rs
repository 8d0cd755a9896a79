//! Where the binary's output goes: the main output on standard output or in the file of `-o
//! FILE`, the tables of `--output-dir DIR`, information lines on standard error unless
//! `--quiet`, errors on standard error, and with `--format json` the JSON error document as the
//! main output. The text itself comes from the library's renderers (`hvdcflow::render`).

use std::io::Write;
use std::path::{Path, PathBuf};

use hvdcflow::error::esc;
use hvdcflow::io::read::display_name;
use hvdcflow::render::json::render_error_document;

use crate::exit::{Failure, Kind};

/// Writes one line to standard error, ignoring write errors: a closed standard error (a pipe
/// whose reader has gone) must not turn an error report into a panic (`eprintln!` would).
pub fn report(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{line}").and_then(|_| err.flush());
}

/// A path in messages, escaped.
pub fn shown(path: &Path) -> String {
    esc(&path.display().to_string())
}

/// The case's name in messages: the path, or `<stdin>`, escaped.
pub fn case_name(case: &Path) -> String {
    esc(&display_name(case))
}

/// Where the main output goes, whether information lines are wanted, and whether errors are
/// also printed as a JSON document there.
pub struct Sink {
    output: Option<PathBuf>,
    quiet: bool,
    json: bool,
}

impl Sink {
    /// The sink of `-o` (`None` or `-`: standard output), `--quiet` and `--format json`.
    pub fn new(output: Option<PathBuf>, quiet: bool, json: bool) -> Sink {
        Sink { output, quiet, json }
    }

    /// An information line on standard error, unless `--quiet`.
    pub fn info(&self, line: &str) {
        if !self.quiet {
            report(line);
        }
    }

    /// Writes the main output (with a final newline, none after an empty output). A failure to write `-o FILE` is
    /// [`Kind::Unwritable`], one to write standard output [`Kind::Stdout`]: both exit 2.
    pub fn emit(&self, text: &str) -> Result<(), Failure> {
        // An empty output (a `--steps` part without rows, with `--no-header`) stays empty, so
        // that joined parts gain no blank row.
        let newline = if text.is_empty() || text.ends_with('\n') {
            ""
        } else {
            "\n"
        };
        match self.output.as_deref().filter(|p| *p != Path::new("-")) {
            Some(path) => self.wrote(path, std::fs::write(path, format!("{text}{newline}"))),
            None => print_stdout(&format!("{text}{newline}")),
        }
    }

    /// Says `wrote PATH` after a successful write of the main output to `path`, or turns its
    /// error into the `-o` failure (exit status 2).
    fn wrote(&self, path: &Path, result: std::io::Result<()>) -> Result<(), Failure> {
        match result {
            Ok(()) => {
                self.info(&format!("wrote {}", shown(path)));
                Ok(())
            }
            Err(e) => Err(Failure::new(
                Kind::Unwritable,
                format!(
                    "-o {}: cannot write the output: {}",
                    shown(path),
                    esc(&e.to_string())
                ),
            )),
        }
    }

    /// Writes the main output as `write` produces it, into a buffer (so that its many small
    /// writes are copies, the file or stream seeing 64 KiB at a time), then a final newline:
    /// the same bytes as [`Sink::emit`] of the whole text (which must not be empty or end with a
    /// newline), without holding it in memory. Failures as for [`Sink::emit`].
    pub fn emit_with(
        &self,
        write: impl FnOnce(&mut std::io::BufWriter<&mut dyn Write>) -> std::io::Result<()>,
    ) -> Result<(), Failure> {
        const BUFFER_BYTES: usize = 1 << 16;
        let streamed = |out: &mut dyn Write| {
            let mut out = std::io::BufWriter::with_capacity(BUFFER_BYTES, out);
            write(&mut out)?;
            out.write_all(b"\n")?;
            out.flush()
        };
        match self.output.as_deref().filter(|p| *p != Path::new("-")) {
            Some(path) => self.wrote(
                path,
                std::fs::File::create(path).and_then(|mut f| streamed(&mut f)),
            ),
            None => stdout_written(streamed(&mut std::io::stdout().lock())),
        }
    }

    /// Reports a failure on standard error and, with `--format json` and a kind that has one,
    /// prints the JSON error document as the main output. Returns the kind left: the failure's,
    /// or that of a failure to write the document (reported too).
    pub fn fail(&self, failure: Failure) -> Kind {
        report(&format!("error: {}", failure.message));
        if self.json && failure.kind.documented() {
            let document = render_error_document(&failure.message, failure.kind.status());
            // Into `-o FILE` when it can be written, else on standard output: one document on
            // every exit, also when `-o FILE` is what failed.
            if let Err(not_there) = self.emit(&document) {
                if not_there.message != failure.message {
                    report(&format!("error: {}", not_there.message));
                }
                if let Err(unwritten) = print_stdout(&format!("{document}\n")) {
                    report(&format!("error: {}", unwritten.message));
                    return unwritten.kind;
                }
            }
        }
        failure.kind
    }
}

/// Writes to standard output; a closed pipe (`hvdcflow solve ... | head`) ends the program
/// quietly with the status it would have had, any other write error is [`Kind::Stdout`].
fn print_stdout(text: &str) -> Result<(), Failure> {
    let mut out = std::io::stdout().lock();
    stdout_written(write!(out, "{text}").and_then(|_| out.flush()))
}

/// The outcome of writing the main output to standard output: a closed pipe (`| head`) is no
/// failure, any other error is exit status 2.
fn stdout_written(result: std::io::Result<()>) -> Result<(), Failure> {
    match result {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(Failure::new(
            Kind::Stdout,
            format!("cannot write the output: {}", esc(&e.to_string())),
        )),
    }
}

/// The answer to a usage error that clap rejected, with `--format json`: the JSON error document
/// on standard output (clap has printed the error on standard error). Returns the kind left.
pub fn usage_document(message: &str) -> Kind {
    let document = render_error_document(message, Kind::Usage.status());
    match print_stdout(&format!("{document}\n")) {
        Ok(()) => Kind::Usage,
        Err(unwritten) => {
            report(&format!("error: {}", unwritten.message));
            unwritten.kind
        }
    }
}

/// A file of `--output-dir` that could not be written (`None`: the directory itself).
pub struct DirError {
    /// The file's name, or `None` for the directory.
    pub file: Option<&'static str>,
    /// The operating system's error.
    pub error: std::io::Error,
}

impl DirError {
    /// The failure: `--output-dir DIR: cannot write WHAT: error`, or `cannot write: error` without
    /// `what` (each subcommand words it as before); [`Kind::Unwritable`], exit 2: the argument
    /// names an unusable directory.
    pub fn failure(&self, dir: &Path, what: Option<&str>) -> Failure {
        let what = what.map(|w| format!(" {w}")).unwrap_or_default();
        Failure::new(
            Kind::Unwritable,
            format!(
                "--output-dir {}: cannot write{what}: {}",
                shown(dir),
                esc(&self.error.to_string())
            ),
        )
    }
}

/// `--output-dir DIR`: creates DIR if needed, then writes each (file name, text) into it, in
/// order, stopping at the first error.
pub fn write_dir(dir: &Path, files: &[(&'static str, impl AsRef<[u8]>)]) -> Result<(), DirError> {
    std::fs::create_dir_all(dir).map_err(|error| DirError { file: None, error })?;
    for (name, text) in files {
        std::fs::write(dir.join(name), text).map_err(|error| DirError {
            file: Some(name),
            error,
        })?;
    }
    Ok(())
}
