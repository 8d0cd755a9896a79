//! `hvdcflow`: the command line. Parses arguments, calls the library, prints, and turns the result
//! into an exit status: 0 solved, 1 case unreadable or invalid, 2 bad usage, 3 solve failed.
//!
//! Every subcommand follows one convention: the main output goes to standard output, or to the
//! file of `-o FILE`; `--format table|json|csv` chooses it (`generate` always writes TOML);
//! information lines and errors go to standard error, the former silenced by `--quiet`; with
//! `--format json` exactly one JSON document is printed on every exit status.

mod help;
use help as cli_help;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};
use hvdcflow::error::esc;
use hvdcflow::render::{
    csv_failure_table, csv_table, render_error_document, render_failure_document, render_json_document,
    render_table, CsvTable,
};
use hvdcflow::{
    export_matacdc, generate, load_case, load_matacdc, render, solve_diagnosed, to_toml, CaseError,
    ExportOptions, Format, GenerateOptions, Grid, ImportOptions, PfcExport, PfcOverride, SolveOptions,
    SolverKind,
};

/// Exit status: solved, valid, written.
const OK: u8 = 0;
/// Exit status: the case could not be read or is invalid.
const INVALID: u8 = 1;
/// Exit status: bad command-line usage.
const USAGE: u8 = 2;
/// Exit status: the case is valid but the solve failed.
const SOLVE_FAILED: u8 = 3;
/// Exit status: solved, but with `--fail-on-violation` a quantity is beyond its limit.
const VIOLATION: u8 = 4;

/// The name of standard input in messages, when the case is `-`.
const STDIN_NAME: &str = "<stdin>";

#[derive(Parser)]
#[command(
    name = "hvdcflow",
    version,
    about = "Static power flow of multi-terminal HVDC grids with SPDC power flow controllers",
    after_help = top_help()
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

fn top_help() -> String {
    format!(
        "{}\n{}\n\n{}\n\n{}\n\n{}",
        cli_help::SOLVE_EXAMPLES,
        cli_help::OTHER_EXAMPLES,
        cli_help::CASE_FORMAT,
        cli_help::SIGNS,
        cli_help::OUTPUT_AND_EXIT
    )
}

fn solve_help() -> String {
    format!(
        "{}\n\n{}\n\n{}\n\n{}",
        cli_help::SOLVE_EXAMPLES,
        cli_help::CASE_FORMAT,
        cli_help::SIGNS,
        cli_help::OUTPUT_AND_EXIT
    )
}

fn validate_help() -> String {
    format!("{}\n\n{}", cli_help::CASE_FORMAT, cli_help::OUTPUT_AND_EXIT)
}

/// The options every subcommand that prints a result shares.
#[derive(Args)]
struct OutputArgs {
    /// Output format [default: table].
    #[arg(long, value_enum)]
    format: Option<OutputFormat>,
    /// Write the main output to FILE instead of standard output (- for standard output).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    output: Option<PathBuf>,
    /// No information lines on standard error (errors are still printed).
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Solve a case file and print bus voltages, powers, line flows, losses and PFC states.
    #[command(after_help = solve_help())]
    Solve {
        /// The case file (TOML), or - for standard input.
        case: PathBuf,
        #[command(flatten)]
        out: OutputArgs,
        /// With --format csv: the table printed (all: the older sectioned CSV) [default: buses].
        #[arg(long, value_enum, value_name = "TABLE")]
        table: Option<TableArg>,
        /// Write buses.csv, lines.csv, pfcs.csv, violations.csv and summary.csv (plain CSV) to DIR.
        #[arg(long, value_name = "DIR")]
        output_dir: Option<PathBuf>,
        /// Override a PFC for this run: ID=blocked, ID=n_h:VALUE, ID=p_pu:VALUE or ID=p_mw:VALUE.
        #[arg(long = "pfc", value_name = "ID=SETTING")]
        pfc: Vec<PfcOverride>,
        /// Convergence tolerance on the largest power mismatch, pu (1e-14 to 1e-3).
        #[arg(long, default_value = "1e-10", value_parser = tolerance)]
        tolerance: f64,
        /// Newton iteration limit (1 to 1000).
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u16).range(1..=1000))]
        max_iterations: u16,
        /// A target beyond a PFC's or DC/DC converter's limits is an error (exit 3) that says what is
        /// reachable, instead of holding the converter at the limit and reporting the target unmet.
        #[arg(long)]
        strict_limits: bool,
        /// Exit with status 4 when the solution has a violation (voltage, current, rating).
        #[arg(long)]
        fail_on_violation: bool,
        /// Linear solver of the Newton steps: dense LU, sparse LU, or auto (dense for small grids).
        #[arg(long, value_enum, default_value_t = SolverArg::Auto)]
        solver: SolverArg,
    },
    /// Check a case file without solving it: "N buses, M lines, K PFCs: valid", or the error.
    #[command(after_help = validate_help())]
    Validate {
        /// The case file (TOML), or - for standard input.
        case: PathBuf,
        #[command(flatten)]
        out: OutputArgs,
    },
    /// Sweep one PFC's set-point (power target or fixed n_H) and report each point (CSV: one row per point).
    Sweep {
        /// The case file (TOML), or - for standard input.
        case: PathBuf,
        #[command(flatten)]
        out: OutputArgs,
        /// The PFC swept.
        #[arg(long = "pfc", value_name = "ID")]
        pfc: String,
        /// First value.
        #[arg(long, allow_negative_numbers = true)]
        from: f64,
        /// Last value.
        #[arg(long, allow_negative_numbers = true)]
        to: f64,
        /// Number of points (both ends included), 1 to 1000000.
        #[arg(long)]
        steps: usize,
        /// What is swept: the power target in pu or MW (power mode), the current target in kA per
        /// circuit (current mode), or a fixed n_H.
        #[arg(long, default_value = "p_pu", value_parser = ["p_pu", "p_mw", "i_ka", "n_h"])]
        quantity: String,
        /// Write sweep.csv (plain CSV) to DIR.
        #[arg(long, value_name = "DIR")]
        output_dir: Option<PathBuf>,
        /// Write an SVG plot of n_H, the converter rating and the 3 most loaded lines to FILE.
        #[arg(long, value_name = "FILE")]
        plot: Option<PathBuf>,
    },
    /// Rank every line end as a PFC location by the n_H needed to shift that line's flow.
    Place {
        /// The case file (TOML), or - for standard input.
        case: PathBuf,
        #[command(flatten)]
        out: OutputArgs,
        /// The flow shift, MW (into the candidate's end).
        #[arg(long, default_value_t = 50.0, allow_negative_numbers = true)]
        shift_mw: f64,
    },
    /// N-1 screen: each line (and with --converters each converter bus) out in turn, PFCs blocked vs controlling.
    Contingency {
        /// The case file (TOML), or - for standard input.
        case: PathBuf,
        #[command(flatten)]
        out: OutputArgs,
        /// Also take out each converter bus (slack, droop, P buses with a non-zero injection).
        #[arg(long)]
        converters: bool,
    },
    /// Generate a realistic meshed test grid and write it as a TOML case (to standard output or -o).
    Generate {
        /// Number of buses before the PFC junctions (each PFC adds one), 2 or more.
        buses: usize,
        /// Seed of the random generator: the same arguments give the same case.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Number of power-mode PFCs.
        #[arg(long, default_value_t = 0)]
        pfcs: usize,
        /// Write the case to FILE instead of standard output (- for standard output).
        #[arg(short = 'o', long = "output", value_name = "FILE")]
        output: Option<PathBuf>,
        /// No information lines on standard error (errors are still printed).
        #[arg(short, long)]
        quiet: bool,
    },
    /// Read a MATACDC DC case (busdc, convdc, branchdc) and write it as a TOML case; what the
    /// mapping estimates or drops is printed on standard error.
    ImportMatacdc {
        /// The MATACDC case file (a MATLAB function file, .m).
        case: PathBuf,
        /// Write the TOML case to FILE instead of standard output (- for standard output).
        #[arg(short = 'o', long = "output", value_name = "FILE")]
        output: Option<PathBuf>,
        /// Apply MATACDC's converter loss model at each constant-P converter's AC set-point
        /// (default: losses neglected, DC power = -P_g).
        #[arg(long)]
        converter_losses: bool,
        /// No warnings or information lines on standard error (errors are still printed).
        #[arg(short, long)]
        quiet: bool,
    },
    /// Write a case as a MATACDC DC case (.m); what cannot be represented is printed on standard error.
    ExportMatacdc {
        /// The case file (TOML), or - for standard input.
        case: PathBuf,
        /// Write the MATACDC case to FILE instead of standard output (- for standard output).
        #[arg(short = 'o', long = "output", value_name = "FILE")]
        output: Option<PathBuf>,
        /// PFCs (and unit-ratio DC/DC converters): refuse the case, or write them blocked (n_H = 0),
        /// their two buses merged into one.
        #[arg(long, value_enum, default_value_t = PfcExportArg::Refuse)]
        pfc: PfcExportArg,
        /// No warnings or information lines on standard error (errors are still printed).
        #[arg(short, long)]
        quiet: bool,
    },
    /// Solve one power flow per row of a profile CSV (set-points and outages per step) and write
    /// one CSV row per step.
    #[command(after_help = TIMESERIES_HELP)]
    Timeseries {
        /// The case file (TOML), or - for standard input.
        case: PathBuf,
        /// The profile (CSV): a `step` column, then `<element id>.<field>` columns.
        profile: PathBuf,
        /// Output format (CSV only).
        #[arg(long, value_enum)]
        format: Option<TimeseriesFormat>,
        /// Write the CSV to FILE instead of standard output (- for standard output).
        #[arg(short = 'o', long = "output", value_name = "FILE")]
        output: Option<PathBuf>,
        /// Write timeseries.csv and summary.csv to DIR.
        #[arg(long, value_name = "DIR")]
        output_dir: Option<PathBuf>,
        /// No progress bar and no information lines (errors are still printed).
        #[arg(short, long)]
        quiet: bool,
        /// Solve only data rows A..B (0-based, B exclusive, clamped to the profile).
        #[arg(long, value_name = "A..B", value_parser = step_range)]
        steps: Option<std::ops::Range<usize>>,
        /// Leave out the header row (to append a part with `cat`).
        #[arg(long)]
        no_header: bool,
        /// Convergence tolerance on the largest power mismatch, pu (1e-14 to 1e-3).
        #[arg(long, default_value = "1e-10", value_parser = tolerance)]
        tolerance: f64,
        /// Newton iteration limit per step (1 to 1000).
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u16).range(1..=1000))]
        max_iterations: u16,
        /// Linear solver of the Newton steps: dense LU, sparse LU, or auto (dense for small grids).
        #[arg(long, value_enum, default_value_t = SolverArg::Auto)]
        solver: SolverArg,
        /// A step whose target is beyond a converter's limits fails (instead of holding the
        /// converter at the limit and reporting the target unmet).
        #[arg(long)]
        strict_limits: bool,
        /// Exit with status 4 when every step converged but some step has a violation.
        #[arg(long)]
        fail_on_violation: bool,
    },
}

/// The long help of `timeseries`.
const TIMESERIES_HELP: &str = "\
Profile (CSV): the first column is `step` (a label, copied unchanged); every other column is
`<element id>.<field>`, overriding that case-file field for the step: bus p_mw|p_pu (P buses),
p_set_mw|p_set_pu and v_set_pu (droop buses), v_pu (slack buses); pfc p_target_mw|p_target_pu
(power mode) and n_h (fixed mode); in_service (0|1) of any bus, line, pfc or dcdc. An empty cell
keeps the case value.

Output (CSV, one row per step): step, converged, iterations, max_mismatch_pu, losses_mw, then
<bus>.v_pu, <bus>.p_mw; <line>.p_from_mw, <line>.p_to_mw, <line>.loading_percent;
<pfc>.n_h, <pfc>.p_mw, <pfc>.converter_mw, <pfc>.target_met; violations. A failed step has
converged = false and empty state cells; the run goes on.

Parts: every part writes the header unless --no-header, so parts concatenate with
  hvdcflow timeseries C P --steps 0..4380 -o a.csv; hvdcflow timeseries C P --steps 4380..8760 --no-header >> a.csv
or with `tail -n +2` on every part but the first.

Exit status: 0 every step converged; 1 the case or the profile is invalid (the message names the
line, the column and the value; nothing is solved); 2 bad usage; 3 some step failed (standard
error names them).

Example:
  hvdcflow timeseries data/cigre_dcs3.toml data/cigre_dcs3_year.csv --output-dir results/";

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum TimeseriesFormat {
    Csv,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PfcExportArg {
    Blocked,
    Refuse,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum OutputFormat {
    Table,
    Json,
    Csv,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum TableArg {
    Buses,
    Lines,
    Pfcs,
    Dcdcs,
    Islands,
    Violations,
    Summary,
    All,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SolverArg {
    Auto,
    Dense,
    Sparse,
}

impl From<SolverArg> for SolverKind {
    fn from(s: SolverArg) -> Self {
        match s {
            SolverArg::Auto => SolverKind::Auto,
            SolverArg::Dense => SolverKind::Dense,
            SolverArg::Sparse => SolverKind::Sparse,
        }
    }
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

/// Where the main output goes, whether information lines are wanted, and whether errors are
/// also printed as a JSON document there.
struct Sink {
    output: Option<PathBuf>,
    quiet: bool,
    json: bool,
}

impl Sink {
    /// An information line on standard error, unless `--quiet`.
    fn info(&self, line: &str) {
        if !self.quiet {
            report(line);
        }
    }

    /// Writes the main output (with a final newline) and returns `status`; a write error is
    /// reported and gives exit status 2 for `-o FILE` (the argument names an unusable path) and 1
    /// for standard output, as before.
    fn emit(&self, text: &str, status: u8) -> ExitCode {
        let newline = if text.ends_with('\n') { "" } else { "\n" };
        match self.output.as_deref().filter(|p| *p != Path::new("-")) {
            Some(path) => match std::fs::write(path, format!("{text}{newline}")) {
                Ok(()) => {
                    self.info(&format!("wrote {}", esc(&path.display().to_string())));
                    ExitCode::from(status)
                }
                Err(e) => {
                    report(&format!(
                        "error: -o {}: cannot write the output: {}",
                        esc(&path.display().to_string()),
                        esc(&e.to_string())
                    ));
                    ExitCode::from(USAGE)
                }
            },
            None => print_stdout(&format!("{text}{newline}"), status),
        }
    }

    /// Reports an error on standard error and, with `--format json`, prints the error document as
    /// the main output; returns `status`.
    fn fail(&self, message: &str, status: u8) -> ExitCode {
        report(&format!("error: {message}"));
        if self.json {
            self.emit(&render_error_document(message, status), status)
        } else {
            ExitCode::from(status)
        }
    }
}

/// Writes to standard output; a closed pipe (`hvdcflow solve ... | head`) ends the program
/// quietly with the status it would have had, any other write error is reported (exit 1).
fn print_stdout(text: &str, status: u8) -> ExitCode {
    let mut out = std::io::stdout().lock();
    match write!(out, "{text}").and_then(|_| out.flush()) {
        Ok(()) => ExitCode::from(status),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::from(status),
        Err(e) => {
            report(&format!(
                "error: cannot write the output: {}",
                esc(&e.to_string())
            ));
            ExitCode::from(INVALID)
        }
    }
}

/// Reads, parses and validates the case at `path`, or from standard input when `path` is `-`.
fn read_case(path: &Path) -> Result<Grid, CaseError> {
    load_case(path)
}

/// Whether the raw arguments ask for `--format json`, read leniently so that a usage error
/// that clap rejects can still be answered with a JSON document.
fn wants_json(args: &[String]) -> bool {
    args.iter()
        .zip(args.iter().skip(1))
        .any(|(a, b)| a == "--format" && b == "json")
        || args.iter().any(|a| a == "--format=json")
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    let cli = match Cli::try_parse_from(std::env::args_os()) {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            if !e.use_stderr() {
                return ExitCode::SUCCESS; // --help, --version
            }
            if wants_json(&args) {
                let rendered = e.render().to_string();
                let first = rendered
                    .lines()
                    .map(str::trim)
                    .find(|l| !l.is_empty())
                    .unwrap_or("bad usage");
                let message = first.strip_prefix("error: ").unwrap_or(first);
                return print_stdout(&format!("{}\n", render_error_document(message, USAGE)), USAGE);
            }
            return ExitCode::from(USAGE);
        }
    };
    match cli.command {
        Command::Solve {
            case,
            out,
            table,
            output_dir,
            pfc,
            tolerance,
            max_iterations,
            solver,
            strict_limits,
            fail_on_violation,
        } => {
            let options = SolveOptions {
                tolerance_pu: tolerance,
                max_iterations: usize::from(max_iterations),
                solver: solver.into(),
                strict_limits,
            };
            let mut violations = 0;
            let status = solve(
                &case,
                &out,
                table,
                output_dir.as_deref(),
                &pfc,
                &options,
                &mut violations,
            );
            if fail_on_violation && violations > 0 && status == ExitCode::SUCCESS {
                report(&format!(
                    "error: {}: {violations} violation(s) of limits (--fail-on-violation)",
                    case_name(&case)
                ));
                return ExitCode::from(VIOLATION);
            }
            status
        }
        Command::Validate { case, out } => validate(&case, &out),
        Command::Sweep {
            case,
            out,
            pfc,
            from,
            to,
            steps,
            quantity,
            output_dir,
            plot,
        } => {
            let spec = hvdcflow::SweepSpec {
                pfc,
                quantity: quantity.parse().unwrap_or(hvdcflow::SweepQuantity::PPu),
                from,
                to,
                steps,
            };
            sweep(&case, &out, &spec, output_dir.as_deref(), plot.as_deref())
        }
        Command::Place { case, out, shift_mw } => place(&case, &out, shift_mw),
        Command::Contingency {
            case,
            out,
            converters,
        } => contingency(&case, &out, converters),
        Command::Generate {
            buses,
            seed,
            pfcs,
            output,
            quiet,
        } => {
            let sink = Sink {
                output,
                quiet,
                json: false,
            };
            match generate(&GenerateOptions::new(buses, seed).with_pfcs(pfcs)) {
                Ok(grid) => {
                    sink.info(&format!(
                        "generated {} buses, {} lines, {} PFCs (seed {seed})",
                        grid.buses().len(),
                        grid.lines().len(),
                        grid.pfcs().len()
                    ));
                    sink.emit(&to_toml(&grid), OK)
                }
                Err(e) => sink.fail(&format!("generate: {e}"), USAGE),
            }
        }
        Command::ImportMatacdc {
            case,
            output,
            converter_losses,
            quiet,
        } => {
            let sink = Sink {
                output,
                quiet,
                json: false,
            };
            match load_matacdc(&case, &ImportOptions { converter_losses }) {
                Ok(imported) => {
                    for w in &imported.warnings {
                        sink.info(&format!("warning: {}: {w}", case_name(&case)));
                    }
                    sink.emit(&to_toml(&imported.grid), OK)
                }
                Err(e) => sink.fail(&e.to_string(), INVALID),
            }
        }
        Command::ExportMatacdc {
            case,
            output,
            pfc,
            quiet,
        } => {
            let sink = Sink {
                output,
                quiet,
                json: false,
            };
            let grid = match read_case(&case) {
                Ok(g) => g,
                Err(e) => return sink.fail(&e.to_string(), INVALID),
            };
            let pfc = match pfc {
                PfcExportArg::Blocked => PfcExport::Blocked,
                PfcExportArg::Refuse => PfcExport::Refuse,
            };
            match export_matacdc(&grid, &ExportOptions { pfc }) {
                Ok(exported) => {
                    for w in &exported.warnings {
                        sink.info(&format!("warning: {}: {w}", case_name(&case)));
                    }
                    sink.emit(&exported.text, OK)
                }
                Err(e) => sink.fail(&format!("{}: {e}", case_name(&case)), INVALID),
            }
        }
        Command::Timeseries {
            case,
            profile,
            format: _,
            output,
            output_dir,
            quiet,
            steps,
            no_header,
            tolerance,
            max_iterations,
            solver,
            strict_limits,
            fail_on_violation,
        } => {
            let options = hvdcflow::TimeSeriesOptions {
                solve: SolveOptions {
                    tolerance_pu: tolerance,
                    max_iterations: usize::from(max_iterations),
                    solver: solver.into(),
                    strict_limits,
                },
                steps,
                ..hvdcflow::TimeSeriesOptions::default()
            };
            let sink = Sink {
                output,
                quiet,
                json: false,
            };
            timeseries(
                &case,
                &profile,
                output_dir.as_deref(),
                !no_header,
                &options,
                &sink,
                fail_on_violation,
            )
        }
    }
}

/// The case's name in messages: the path, or `<stdin>`.
fn case_name(case: &Path) -> String {
    if case == Path::new("-") {
        STDIN_NAME.to_string()
    } else {
        esc(&case.display().to_string())
    }
}

fn solve(
    case: &Path,
    out: &OutputArgs,
    table: Option<TableArg>,
    output_dir: Option<&Path>,
    overrides: &[PfcOverride],
    options: &SolveOptions,
    violations: &mut usize,
) -> ExitCode {
    // With --output-dir alone the tables go to files and standard output stays empty.
    let format = match (out.format, &out.output, output_dir) {
        (Some(f), _, _) => Some(f),
        (None, None, Some(_)) => None,
        (None, _, _) => Some(OutputFormat::Table),
    };
    let sink = Sink {
        output: out.output.clone(),
        quiet: out.quiet,
        json: format == Some(OutputFormat::Json),
    };
    if table.is_some() && format != Some(OutputFormat::Csv) {
        return sink.fail("--table needs --format csv", USAGE);
    }
    let mut grid = match read_case(case) {
        Ok(g) => g,
        Err(e) => return sink.fail(&e.to_string(), INVALID),
    };
    for ov in overrides {
        grid = match grid.with_override(ov) {
            Ok(g) => g,
            Err(e) => return sink.fail(&format!("--pfc {}: {e}", esc(&ov.to_string())), USAGE),
        };
    }
    let bases = grid.bases();
    match solve_diagnosed(&grid, options) {
        Ok(pf) => {
            *violations = pf.violations.len();
            if let Some(dir) = output_dir {
                let files: Vec<(CsvTable, String)> = CsvTable::ALL
                    .iter()
                    .map(|&t| (t, csv_table(&pf, &bases, t)))
                    .collect();
                if let Err(status) = write_tables(dir, &files, &sink) {
                    return status;
                }
            }
            let Some(format) = format else {
                return ExitCode::SUCCESS;
            };
            let text = match format {
                OutputFormat::Table => render_table(&pf),
                OutputFormat::Json => render_json_document(&pf, &bases),
                OutputFormat::Csv => match table.unwrap_or(TableArg::Buses) {
                    TableArg::All => render(&pf, Format::Csv),
                    t => csv_table(&pf, &bases, csv_kind(t)),
                },
            };
            sink.emit(&text, OK)
        }
        Err(failure) => {
            report(&format!("error: {}: {}", case_name(case), failure.message));
            if let Some(dir) = output_dir {
                let files: Vec<(CsvTable, String)> = CsvTable::ALL
                    .iter()
                    .map(|&t| (t, csv_failure_table(grid.name(), &bases, &failure, t)))
                    .collect();
                if let Err(status) = write_tables(dir, &files, &sink) {
                    return status;
                }
            }
            if format == Some(OutputFormat::Json) {
                return sink.emit(
                    &render_failure_document(grid.name(), &bases, &failure),
                    SOLVE_FAILED,
                );
            }
            ExitCode::from(SOLVE_FAILED)
        }
    }
}

fn csv_kind(t: TableArg) -> CsvTable {
    match t {
        TableArg::Buses | TableArg::All => CsvTable::Buses,
        TableArg::Lines => CsvTable::Lines,
        TableArg::Pfcs => CsvTable::Pfcs,
        TableArg::Dcdcs => CsvTable::Dcdcs,
        TableArg::Islands => CsvTable::Islands,
        TableArg::Violations => CsvTable::Violations,
        TableArg::Summary => CsvTable::Summary,
    }
}

/// Writes each table to its file in `dir`, creating `dir` if needed; a failure is reported and
/// gives exit status 2 (the argument names an unusable directory).
fn write_tables(dir: &Path, files: &[(CsvTable, String)], sink: &Sink) -> Result<(), ExitCode> {
    let shown = esc(&dir.display().to_string());
    let fail = |what: String, e: std::io::Error| {
        report(&format!(
            "error: --output-dir {shown}: cannot write {what}: {}",
            esc(&e.to_string())
        ));
        ExitCode::from(USAGE)
    };
    std::fs::create_dir_all(dir).map_err(|e| fail("the directory".into(), e))?;
    for (table, text) in files {
        std::fs::write(dir.join(table.file_name()), text)
            .map_err(|e| fail(table.file_name().to_string(), e))?;
    }
    sink.info(&format!("wrote {} tables to {shown}", files.len()));
    Ok(())
}

fn validate(case: &Path, out: &OutputArgs) -> ExitCode {
    let format = out.format.unwrap_or(OutputFormat::Table);
    let sink = Sink {
        output: out.output.clone(),
        quiet: out.quiet,
        json: format == OutputFormat::Json,
    };
    let grid = match read_case(case) {
        Ok(g) => g,
        Err(e) => return sink.fail(&e.to_string(), INVALID),
    };
    let (nb, nl, np) = (grid.buses().len(), grid.lines().len(), grid.pfcs().len());
    let text = match format {
        OutputFormat::Table => format!("{nb} buses, {nl} lines, {np} PFCs: valid"),
        OutputFormat::Json => {
            let bases = grid.bases();
            serde_json::to_string_pretty(&serde_json::json!({
                "case": grid.name(),
                "file": case_name(case),
                "valid": true,
                "exit_status": OK,
                "buses": nb,
                "lines": nl,
                "pfcs": np,
                "bases": {
                    "power_mw": bases.power_mw,
                    "voltage_kv": bases.voltage_kv,
                    "configuration": bases.configuration.keyword(),
                },
            }))
            .unwrap_or_default()
        }
        OutputFormat::Csv => {
            let row = [
                grid.name().to_string(),
                case_name(case),
                nb.to_string(),
                nl.to_string(),
                np.to_string(),
                "true".to_string(),
            ];
            let cells: Vec<String> = row.iter().map(|c| csv_quote(c)).collect();
            format!("case,file,buses,lines,pfcs,valid\n{}\n", cells.join(","))
        }
    };
    sink.emit(&text, OK)
}

/// The sink and format of a study subcommand; with --output-dir alone standard output stays empty.
fn study_sink(out: &OutputArgs, files_only: bool) -> (Sink, Option<OutputFormat>) {
    let format = match (out.format, &out.output, files_only) {
        (Some(f), _, _) => Some(f),
        (None, None, true) => None,
        (None, _, _) => Some(OutputFormat::Table),
    };
    let sink = Sink {
        output: out.output.clone(),
        quiet: out.quiet,
        json: format == Some(OutputFormat::Json),
    };
    (sink, format)
}

fn sweep(
    case: &Path,
    out: &OutputArgs,
    spec: &hvdcflow::SweepSpec,
    output_dir: Option<&Path>,
    plot: Option<&Path>,
) -> ExitCode {
    let (sink, format) = study_sink(out, output_dir.is_some() || plot.is_some());
    let grid = match read_case(case) {
        Ok(g) => g,
        Err(e) => return sink.fail(&e.to_string(), INVALID),
    };
    let result = match hvdcflow::sweep(&grid, spec, &SolveOptions::default()) {
        Ok(r) => r,
        Err(e) => return sink.fail(&format!("sweep: {e}"), USAGE),
    };
    if let Some(dir) = output_dir {
        let shown = esc(&dir.display().to_string());
        if let Err(e) =
            std::fs::create_dir_all(dir).and_then(|_| std::fs::write(dir.join("sweep.csv"), result.to_csv()))
        {
            report(&format!(
                "error: --output-dir {shown}: cannot write sweep.csv: {}",
                esc(&e.to_string())
            ));
            return ExitCode::from(USAGE);
        }
        sink.info(&format!("wrote sweep.csv to {shown}"));
    }
    if let Some(path) = plot {
        match hvdcflow::studies::plot_sweep_svg(&result, path) {
            Ok(()) => sink.info(&format!("wrote {}", esc(&path.display().to_string()))),
            Err(e) => return sink.fail(&format!("--plot: {e}"), USAGE),
        }
    }
    let failed = result.points.iter().filter(|p| !p.converged).count();
    if failed > 0 {
        report(&format!(
            "error: {}: {failed} of {} sweep points did not solve",
            case_name(case),
            result.points.len()
        ));
    }
    let status = if failed > 0 { SOLVE_FAILED } else { OK };
    match format {
        None => ExitCode::from(status),
        Some(OutputFormat::Table) => sink.emit(&result.to_table(), status),
        Some(OutputFormat::Json) => sink.emit(&with_exit_status(&result, status), status),
        Some(OutputFormat::Csv) => sink.emit(&result.to_csv(), status),
    }
}

fn place(case: &Path, out: &OutputArgs, shift_mw: f64) -> ExitCode {
    let (sink, format) = study_sink(out, false);
    let grid = match read_case(case) {
        Ok(g) => g,
        Err(e) => return sink.fail(&e.to_string(), INVALID),
    };
    let opts = hvdcflow::PlaceOptions {
        shift_mw,
        lines: None,
    };
    match hvdcflow::place(&grid, &opts, &SolveOptions::default()) {
        Ok(r) => match format {
            Some(OutputFormat::Json) => sink.emit(&with_exit_status(&r, OK), OK),
            Some(OutputFormat::Csv) => sink.emit(&r.to_csv(), OK),
            _ => sink.emit(&r.to_table(), OK),
        },
        Err(e @ hvdcflow::studies::PlaceError::Base(_)) => {
            sink.fail(&format!("{}: place: {e}", case_name(case)), SOLVE_FAILED)
        }
        Err(e) => sink.fail(&format!("place: {e}"), USAGE),
    }
}

fn contingency(case: &Path, out: &OutputArgs, converters: bool) -> ExitCode {
    let (sink, format) = study_sink(out, false);
    let grid = match read_case(case) {
        Ok(g) => g,
        Err(e) => return sink.fail(&e.to_string(), INVALID),
    };
    let r = hvdcflow::contingency(
        &grid,
        &hvdcflow::ContingencyOptions { converters },
        &SolveOptions::default(),
    );
    // The outcomes of the outages are the result; only a base case that does not solve fails.
    let status = if r.base.converged { OK } else { SOLVE_FAILED };
    if !r.base.converged {
        report(&format!(
            "error: {}: the base case does not solve: {}",
            case_name(case),
            esc(r.base.error.as_deref().unwrap_or("failed"))
        ));
    }
    match format {
        Some(OutputFormat::Json) => sink.emit(&with_exit_status(&r, status), status),
        Some(OutputFormat::Csv) => sink.emit(&r.to_csv(), status),
        _ => sink.emit(&r.to_table(), status),
    }
}

/// A study result as one JSON document with an `"exit_status"` field.
fn with_exit_status(result: &impl serde::Serialize, status: u8) -> String {
    let mut v = serde_json::to_value(result).unwrap_or_default();
    if let Some(m) = v.as_object_mut() {
        m.insert("exit_status".into(), status.into());
    }
    serde_json::to_string_pretty(&v).unwrap_or_default()
}

/// Quotes a CSV field when needed (RFC 4180).
fn csv_quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `--steps A..B`: two non-negative integers with A <= B.
fn step_range(s: &str) -> Result<std::ops::Range<usize>, String> {
    let shown = esc(s);
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("`{shown}` is not a range A..B of data rows"))?;
    let (a, b) = match (a.trim().parse::<usize>(), b.trim().parse::<usize>()) {
        (Ok(a), Ok(b)) => (a, b),
        _ => return Err(format!("`{shown}` is not a range A..B of non-negative integers")),
    };
    if a > b {
        return Err(format!("`{shown}`: the start is after the end"));
    }
    Ok(a..b)
}

/// `hvdcflow timeseries`: every step solved, one CSV row each; exit 3 when a step failed.
fn timeseries(
    case: &Path,
    profile_path: &Path,
    output_dir: Option<&Path>,
    header: bool,
    options: &hvdcflow::TimeSeriesOptions,
    sink: &Sink,
    fail_on_violation: bool,
) -> ExitCode {
    use hvdcflow::timeseries;
    if case == Path::new("-") && profile_path == Path::new("-") {
        return sink.fail("the case and the profile cannot both be standard input", USAGE);
    }
    let grid = match read_case(case) {
        Ok(g) => g,
        Err(e) => return sink.fail(&e.to_string(), INVALID),
    };
    let loaded = if profile_path == Path::new("-") {
        hvdcflow::Profile::read(std::io::stdin().lock(), STDIN_NAME, &grid)
    } else {
        hvdcflow::Profile::load(profile_path, &grid)
    };
    let profile = match loaded {
        Ok(p) => p,
        Err(e) => return sink.fail(&e.to_string(), INVALID),
    };
    let n = timeseries::step_range(&profile, options.steps.clone()).len();
    let bar = if sink.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        // Drawn on standard error only when it is a terminal.
        indicatif::ProgressBar::new(n as u64)
    };
    let results = match timeseries::run_with_progress(&grid, &profile, options, &|k| bar.inc(k as u64)) {
        Ok(r) => r,
        Err(e) => return sink.fail(&e.to_string(), INVALID),
    };
    bar.finish_and_clear();
    let csv = timeseries::to_csv(&grid, &profile, &results, header);
    if let Some(dir) = output_dir {
        let summary = timeseries::summary_csv(&grid, &profile, &results);
        let shown = esc(&dir.display().to_string());
        let written = std::fs::create_dir_all(dir)
            .and_then(|_| std::fs::write(dir.join("timeseries.csv"), &csv))
            .and_then(|_| std::fs::write(dir.join("summary.csv"), &summary));
        if let Err(e) = written {
            report(&format!(
                "error: --output-dir {shown}: cannot write: {}",
                esc(&e.to_string())
            ));
            return ExitCode::from(USAGE);
        }
        sink.info(&format!("wrote timeseries.csv and summary.csv to {shown}"));
    }
    let failed: Vec<&timeseries::StepResult> = results.iter().filter(|r| !r.converged).collect();
    let violating = results
        .iter()
        .filter(|r| r.state.as_ref().is_some_and(|s| s.violations > 0))
        .count();
    let status = match (failed.is_empty(), fail_on_violation && violating > 0) {
        (false, _) => SOLVE_FAILED,
        (true, true) => {
            report(&format!(
                "error: {}: {violating} step(s) with violations of limits (--fail-on-violation)",
                case_name(case)
            ));
            VIOLATION
        }
        (true, false) => OK,
    };
    if failed.is_empty() {
        sink.info(&format!("{}: {} steps solved", case_name(case), results.len()));
    } else {
        let named: Vec<String> = failed
            .iter()
            .take(10)
            .map(|r| {
                let label = profile.labels().get(r.row).map(String::as_str).unwrap_or("");
                let line = profile.lines().get(r.row).copied().unwrap_or(0);
                format!(
                    "{} (line {line}: {})",
                    esc(label),
                    esc(&r
                        .error
                        .as_ref()
                        .map_or_else(|| "failed".to_string(), |e| e.to_string()))
                )
            })
            .collect();
        let more = if failed.len() > 10 {
            format!("; and {} more", failed.len() - 10)
        } else {
            String::new()
        };
        report(&format!(
            "error: {}: {} of {} steps failed: {}{more}",
            case_name(case),
            failed.len(),
            results.len(),
            named.join("; ")
        ));
    }
    if output_dir.is_some() && sink.output.is_none() {
        return ExitCode::from(status);
    }
    sink.emit(&csv, status)
}
