//! `hvdcflow`: the command line. Parses the arguments, runs the subcommand through the library,
//! and maps how it ended to the exit status:
//!
//! - 0: solved (validate: the case is valid; generate, import-matacdc, export-matacdc: the case
//!   was written)
//! - 1: the case or the profile (or the MATACDC file) cannot be read or is invalid
//! - 2: bad usage, also a value the library refuses (a bad `--pfc`, generate's sizes), and an
//!   output that cannot be written (`-o FILE`, `--output-dir`, `--plot`, standard output)
//! - 3: the case is valid but the solve failed (place, contingency: the base case; sweep,
//!   timeseries: some points or steps, whose results are still printed)
//! - 4: solved, but with `--fail-on-violation` a voltage, current or rating is beyond its limit
//!
//! Every subcommand follows one convention: the main output goes to standard output, or to the
//! file of `-o FILE`; `--format table|json|csv` chooses it (`generate` always writes TOML);
//! information lines and errors go to standard error, the former silenced by `--quiet`; with
//! `--format json` one JSON document is printed on every exit, with the exit status (on standard
//! output when `-o FILE` or `--output-dir` is what cannot be written; none only when standard
//! output itself cannot be written, [`exit::Kind::documented`]).
//!
//! - [`args`]: the clap structs and value parsers; [`help`]: the long help texts
//! - [`commands`]: one module per subcommand, each returning `Result<Outcome, Failure>`
//! - [`output`]: the sink (standard output or `-o FILE`, `--output-dir`, standard error)
//! - [`exit`]: the exit statuses, in one place
//! - [`progress`]: bars and spinners on standard error (a terminal only, never with `--quiet`)

mod args;
mod commands;
mod exit;
mod help;
mod output;
mod progress;

use std::process::ExitCode;

use exit::Outcome;

fn main() -> ExitCode {
    // `None`: clap has printed --help or --version.
    exit::code(args::parse().and_then(|cli| cli.map_or(Ok(Outcome::Done), commands::run)))
}
