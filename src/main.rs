//! `hvdcflow`: the command line. Parses arguments, calls the library, prints, and turns the result
//! into an exit status: 0 solved, 1 case unreadable or invalid, 2 bad usage, 3 solve failed.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use hvdcflow::error::esc;
use hvdcflow::{load_case, render, render_failure_json, Format, PfcOverride, SolveOptions};

const EXAMPLES: &str = "\
Examples:
  hvdcflow solve data/cigre_dcs3.toml                        # Table III: SPDC-1 holds 0.5 pu
  hvdcflow solve data/cigre_dcs3.toml --pfc SPDC-1=blocked   # Table II: base case, n_H = 0
  hvdcflow solve data/cigre_dcs3.toml --pfc SPDC-1=p_pu:0.4 --format json";

#[derive(Parser)]
#[command(
    name = "hvdcflow",
    version,
    about = "Static power flow of multi-terminal HVDC grids with SPDC power flow controllers",
    after_help = EXAMPLES
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve a case file and print bus voltages, powers, line flows, losses and PFC states.
    #[command(after_help = EXAMPLES)]
    Solve {
        /// The case file (TOML).
        case: PathBuf,
        /// Output format.
        #[arg(long, value_enum, default_value_t = OutputFormat::Table)]
        format: OutputFormat,
        /// Override a PFC for this run: ID=blocked, ID=n_h:VALUE, ID=p_pu:VALUE or ID=p_mw:VALUE.
        #[arg(long = "pfc", value_name = "ID=SETTING")]
        pfc: Vec<PfcOverride>,
        /// Convergence tolerance on the largest power mismatch, pu (1e-14 to 1e-3).
        #[arg(long, default_value = "1e-10", value_parser = tolerance)]
        tolerance: f64,
        /// Newton iteration limit (1 to 1000).
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u16).range(1..=1000))]
        max_iterations: u16,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum OutputFormat {
    Table,
    Json,
    Csv,
}

/// Smallest accepted `--tolerance`, pu: a few ulps of a 1 pu power; below it the stopping rule
/// would only ever be met by the round-off floor.
const MIN_TOLERANCE: f64 = 1e-14;

/// Largest accepted `--tolerance`, pu: a looser stop is not a power flow solution.
const MAX_TOLERANCE: f64 = 1e-3;

/// `--tolerance`: a number within `MIN_TOLERANCE..=MAX_TOLERANCE`.
fn tolerance(s: &str) -> Result<f64, String> {
    let shown = esc(s);
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => {
            if (MIN_TOLERANCE..=MAX_TOLERANCE).contains(&x) {
                Ok(x)
            } else {
                Err(format!(
                    "`{shown}` is outside the accepted range 1e-14 to 1e-3 pu"
                ))
            }
        }
        _ => Err(format!(
            "`{shown}` is not a positive number (the accepted range is 1e-14 to 1e-3 pu)"
        )),
    }
}

/// Writes one line to standard error, ignoring write errors: a closed standard error (a pipe
/// whose reader has gone) must not turn an error report into a panic (`eprintln!` would).
fn report(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{line}").and_then(|_| err.flush());
}

/// Writes the output; a closed pipe (`hvdcflow solve ... | head`) ends the program quietly with
/// the status it would have had, any other write error is reported.
fn print_stdout(text: &str, status: ExitCode) -> ExitCode {
    let mut out = std::io::stdout().lock();
    let newline = if text.ends_with('\n') { "" } else { "\n" };
    match write!(out, "{text}{newline}").and_then(|_| out.flush()) {
        Ok(()) => status,
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => status,
        Err(e) => {
            report(&format!(
                "error: cannot write the output: {}",
                esc(&e.to_string())
            ));
            ExitCode::from(1)
        }
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    match cli.command {
        Command::Solve {
            case,
            format,
            pfc,
            tolerance,
            max_iterations,
        } => {
            let format = match format {
                OutputFormat::Table => Format::Table,
                OutputFormat::Json => Format::Json,
                OutputFormat::Csv => Format::Csv,
            };
            let mut grid = match load_case(&case) {
                Ok(g) => g,
                Err(e) => {
                    report(&format!("error: {e}"));
                    return ExitCode::from(1);
                }
            };
            for ov in &pfc {
                grid = match grid.with_override(ov) {
                    Ok(g) => g,
                    Err(e) => {
                        report(&format!("error: --pfc {}: {e}", esc(&ov.to_string())));
                        return ExitCode::from(2);
                    }
                };
            }
            let options = SolveOptions {
                tolerance_pu: tolerance,
                max_iterations: usize::from(max_iterations),
                ..SolveOptions::default()
            };
            match grid.solve(&options) {
                Ok(pf) => print_stdout(&render(&pf, format), ExitCode::SUCCESS),
                Err(e) => {
                    report(&format!("error: {}: {e}", esc(&case.display().to_string())));
                    if matches!(format, Format::Json) {
                        return print_stdout(&render_failure_json(grid.name(), &e), ExitCode::from(3));
                    }
                    ExitCode::from(3)
                }
            }
        }
    }
}
