//! The command line's arguments: one clap struct per subcommand, the flag groups they share
//! ([`OutputArgs`], [`SolveArgs`]) declared once and flattened where used, and the value parsers
//! that reject a bad value before anything runs (exit 2).

use std::ops::Range;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use hvdcflow::error::esc;
use hvdcflow::{PfcExport, PfcOverride, SolveOptions, SolverKind, SweepQuantity};

use crate::exit::Kind;
use crate::help;
use crate::output;

#[derive(Parser)]
#[command(
    name = "hvdcflow",
    version,
    about = "Static power flow of multi-terminal HVDC grids with SPDC power flow controllers",
    after_help = help::top()
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Solve a case file and print bus voltages, powers, line flows, losses and PFC states.
    #[command(after_help = help::solve())]
    Solve(Solve),
    /// Check a case file without solving it: "N buses, M lines, K PFCs, L DC/DC converters:
    /// valid", or the error.
    #[command(after_help = help::validate())]
    Validate(Validate),
    /// Sweep one PFC's set-point (power target or fixed n_H) and report each point (CSV: one row per point).
    Sweep(Sweep),
    /// Rank every line end as a PFC location by the n_H needed to shift that line's flow.
    Place(Place),
    /// N-1 screen: each line (and with --converters each converter bus) out in turn, PFCs blocked vs controlling.
    #[command(after_help = help::CONTINGENCY)]
    Contingency(Contingency),
    /// Generate a realistic meshed test grid and write it as a TOML case (to standard output or -o).
    Generate(Generate),
    /// Read a MATACDC DC case (busdc, convdc, branchdc) and write it as a TOML case; what the
    /// mapping estimates or drops is printed on standard error.
    ImportMatacdc(ImportMatacdc),
    /// Write a case as a MATACDC DC case (.m); what cannot be represented is printed on standard error.
    ExportMatacdc(ExportMatacdc),
    /// Solve one power flow per row of a profile CSV (set-points and outages per step) and write
    /// one CSV row per step.
    //
    // The solve group is worded for `solve`; `timeseries` words three of its flags for a run of
    // steps and lists --strict-limits and --fail-on-violation after --solver. Display orders
    // 997 and 998 put them last, before --help (999: clap's order for an argument without one).
    #[command(
        after_help = help::TIMESERIES,
        mut_arg("max_iterations", |a| a.help("Newton iteration limit per step (1 to 1000)")),
        mut_arg("strict_limits", |a| a
            .help(
                "A step whose target is beyond a converter's limits fails (instead of holding the \
                 converter at the limit and reporting the target unmet)"
            )
            .display_order(997)),
        mut_arg("fail_on_violation", |a| a
            .help("Exit with status 4 when every step converged but some step has a violation")
            .display_order(998)),
    )]
    Timeseries(Timeseries),
    /// Simulate the averaged (RMS) model through a scenario of events: CSV time series and plots.
    #[command(after_help = help::simulate())]
    Simulate(Simulate),
    /// Small-signal analysis at the power flow: modes, and each PFC power loop's margins.
    #[command(after_help = help::smallsignal())]
    Smallsignal(Smallsignal),
}

#[derive(Args)]
pub struct Simulate {
    /// The case file (TOML), with its optional [dynamics] tables.
    pub case: PathBuf,
    /// The scenario file (TOML): [simulation], [secondary], [[event]].
    pub scenario: PathBuf,
    /// Output format [default: csv].
    #[arg(long, value_enum)]
    pub format: Option<SimulateFormat>,
    /// Write the time series to FILE instead of standard output (- for standard output).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Write simulation.csv and events.csv to DIR.
    #[arg(long, value_name = "DIR")]
    pub output_dir: Option<PathBuf>,
    /// Write SVG plots (controlled line power, converter powers, DC voltages, n_H) to DIR.
    #[arg(long, value_name = "DIR")]
    pub plot_dir: Option<PathBuf>,
    /// No progress bar and no information lines (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SimulateFormat {
    Csv,
    Json,
}

#[derive(Args)]
pub struct Smallsignal {
    /// The case file (TOML), with its optional [dynamics] tables.
    pub case: PathBuf,
    /// Also tune each PFC's PI for this 2 % settling time, s (with --overshoot).
    #[arg(long, value_name = "SECONDS")]
    pub settling: Option<f64>,
    /// The largest overshoot of the tuning, as a fraction (0.02: 2 %).
    #[arg(long, default_value = "0.02")]
    pub overshoot: f64,
    /// Write modes.csv, loops.csv and summary.csv to DIR.
    #[arg(long, value_name = "DIR")]
    pub output_dir: Option<PathBuf>,
    #[command(flatten)]
    pub out: OutputArgs,
}

/// The output group of the subcommands that print a result (solve, validate, sweep, place,
/// contingency).
#[derive(Args)]
pub struct OutputArgs {
    /// Output format [default: table].
    #[arg(long, value_enum)]
    pub format: Option<OutputFormat>,
    /// Write the main output to FILE instead of standard output (- for standard output).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// No information lines on standard error (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

impl OutputArgs {
    /// The format printed: `--format`, else a table; `None` (nothing on standard output) when
    /// the output goes to files only (`--output-dir` or `--plot` without `--format` or `-o`).
    pub fn format(&self, files_only: bool) -> Option<OutputFormat> {
        match (self.format, &self.output, files_only) {
            (Some(f), _, _) => Some(f),
            (None, None, true) => None,
            (None, _, _) => Some(OutputFormat::Table),
        }
    }

    /// Whether errors are also printed as a JSON document.
    pub fn json(&self) -> bool {
        self.format == Some(OutputFormat::Json)
    }
}

/// The solve group of `solve` and `timeseries` (worded here for `solve`; see [`Command`]).
#[derive(Args)]
pub struct SolveArgs {
    /// Convergence tolerance on the largest power mismatch, pu (1e-14 to 1e-3).
    #[arg(long, default_value = "1e-10", value_parser = tolerance)]
    pub tolerance: f64,
    /// Newton iteration limit (1 to 1000).
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u16).range(1..=1000))]
    pub max_iterations: u16,
    /// A target beyond a PFC's or DC/DC converter's limits is an error (exit 3) that says what is
    /// reachable, instead of holding the converter at the limit and reporting the target unmet.
    #[arg(long)]
    pub strict_limits: bool,
    /// Exit with status 4 when the solution has a violation (voltage, current, rating).
    #[arg(long)]
    pub fail_on_violation: bool,
    /// Linear solver of the Newton steps: dense LU, sparse LU, or auto (dense for small grids).
    #[arg(long, value_enum, default_value_t = SolverArg::Auto)]
    pub solver: SolverArg,
}

impl SolveArgs {
    /// The library's solve options.
    pub fn options(&self) -> SolveOptions {
        SolveOptions {
            tolerance_pu: self.tolerance,
            max_iterations: usize::from(self.max_iterations),
            solver: self.solver.into(),
            strict_limits: self.strict_limits,
        }
    }
}

#[derive(Args)]
pub struct Solve {
    /// The case file (TOML), or - for standard input.
    pub case: PathBuf,
    #[command(flatten)]
    pub out: OutputArgs,
    /// With --format csv: the table printed (all: the older sectioned CSV) [default: buses].
    #[arg(long, value_enum, value_name = "TABLE")]
    pub table: Option<TableArg>,
    /// Write buses.csv, lines.csv, pfcs.csv, dcdcs.csv, islands.csv, violations.csv and
    /// summary.csv (plain CSV) to DIR.
    #[arg(long, value_name = "DIR")]
    pub output_dir: Option<PathBuf>,
    /// Override a PFC for this run: ID=blocked, ID=n_h:VALUE, ID=p_pu:VALUE, ID=p_mw:VALUE or
    /// ID=i_ka:VALUE (current mode, kA per circuit).
    #[arg(long = "pfc", value_name = "ID=SETTING")]
    pub pfc: Vec<PfcOverride>,
    #[command(flatten)]
    pub solve: SolveArgs,
}

#[derive(Args)]
pub struct Validate {
    /// The case file (TOML), or - for standard input.
    pub case: PathBuf,
    #[command(flatten)]
    pub out: OutputArgs,
}

#[derive(Args)]
pub struct Sweep {
    /// The case file (TOML), or - for standard input.
    pub case: PathBuf,
    #[command(flatten)]
    pub out: OutputArgs,
    /// The PFC swept.
    #[arg(long = "pfc", value_name = "ID")]
    pub pfc: String,
    /// First value.
    #[arg(long, allow_negative_numbers = true)]
    pub from: f64,
    /// Last value.
    #[arg(long, allow_negative_numbers = true)]
    pub to: f64,
    /// Number of points (both ends included), 1 to 1000000.
    #[arg(long)]
    pub steps: usize,
    /// What is swept: the power target in pu or MW (power mode), the current target in kA per
    /// circuit (current mode), or a fixed n_H.
    #[arg(long, value_enum, default_value = "p_pu")]
    pub quantity: QuantityArg,
    /// Write sweep.csv (plain CSV) to DIR.
    #[arg(long, value_name = "DIR")]
    pub output_dir: Option<PathBuf>,
    /// Also write an SVG plot of n_H, the converter rating and the 3 most loaded lines to FILE
    /// (points held at a limit marked); the table, or what --format says, is still printed.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

#[derive(Args)]
pub struct Place {
    /// The case file (TOML), or - for standard input.
    pub case: PathBuf,
    #[command(flatten)]
    pub out: OutputArgs,
    /// The flow shift, MW (into the candidate's end).
    #[arg(long, default_value_t = 50.0, allow_negative_numbers = true)]
    pub shift_mw: f64,
}

#[derive(Args)]
pub struct Contingency {
    /// The case file (TOML), or - for standard input.
    pub case: PathBuf,
    #[command(flatten)]
    pub out: OutputArgs,
    /// Also take out each converter bus (slack, droop, P buses with a non-zero injection).
    #[arg(long)]
    pub converters: bool,
    /// What a power-mode DC/DC converter does when an outage leaves it the only tie of a section
    /// without a slack or droop bus: keep its base-case ratio (mode fixed at it), or nothing (the
    /// outage is "no voltage reference").
    #[arg(long, value_enum, default_value_t = DcdcFallbackArg::KeepRatio)]
    pub dcdc_fallback: DcdcFallbackArg,
}

/// `contingency --dcdc-fallback`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DcdcFallbackArg {
    /// Fixed at its base-case solved ratio in the outage's runs.
    KeepRatio,
    /// No fallback.
    None,
}

// `generate`, `import-matacdc`, `export-matacdc` and `timeseries` have no output group: they
// write one format (TOML, MATACDC, CSV), and their -o and --quiet say what they write.

#[derive(Args)]
pub struct Generate {
    /// Number of buses before the PFC junctions (each PFC adds one), 2 or more.
    pub buses: usize,
    /// Seed of the random generator: the same arguments give the same case.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Number of power-mode PFCs.
    #[arg(long, default_value_t = 0)]
    pub pfcs: usize,
    /// Write the case to FILE instead of standard output (- for standard output).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Also write the case as a folder of CSV tables (grid.csv, buses.csv, lines.csv, pfcs.csv)
    /// to DIR, which every subcommand reads as CASE; standard output then stays empty unless -o
    /// is given too.
    #[arg(long, value_name = "DIR")]
    pub output_dir: Option<PathBuf>,
    /// No information lines on standard error (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(Args)]
pub struct ImportMatacdc {
    /// The MATACDC case file (a MATLAB function file, .m; UTF-8, or else read as Windows-1252),
    /// or - for standard input.
    pub case: PathBuf,
    /// Write the TOML case to FILE instead of standard output (- for standard output).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Apply MATACDC's converter loss model at each constant-P converter's AC set-point
    /// (default: losses neglected, DC power = -P_g).
    #[arg(long)]
    pub converter_losses: bool,
    /// No warnings or information lines on standard error (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(Args)]
pub struct ExportMatacdc {
    /// The case file (TOML), or - for standard input.
    pub case: PathBuf,
    /// Write the MATACDC case to FILE instead of standard output (- for standard output).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// PFCs (and fixed ratio-1 DC/DC converters between buses of one base): refuse the case, or
    /// write them blocked (n_H = 0), their two buses merged into one. Other DC/DC converters are
    /// refused (MATACDC has none).
    #[arg(long, value_enum, default_value_t = PfcExportArg::Refuse)]
    pub pfc: PfcExportArg,
    /// No warnings or information lines on standard error (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(Args)]
pub struct Timeseries {
    /// The case file (TOML), or - for standard input.
    pub case: PathBuf,
    /// The profile (CSV): a `step` column, then `<element id>.<field>` columns.
    pub profile: PathBuf,
    /// Output format (CSV only).
    #[arg(long, value_enum)]
    pub format: Option<TimeseriesFormat>,
    /// Write the CSV to FILE instead of standard output (- for standard output).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Write timeseries.csv and summary.csv to DIR.
    #[arg(long, value_name = "DIR")]
    pub output_dir: Option<PathBuf>,
    /// No progress bar and no information lines (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
    /// Solve only data rows A..B (0-based, B exclusive, clamped to the profile).
    #[arg(long, value_name = "A..B", value_parser = step_range)]
    pub steps: Option<Range<usize>>,
    /// Leave out the header row (to append a part with `cat`).
    #[arg(long)]
    pub no_header: bool,
    #[command(flatten)]
    pub solve: SolveArgs,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OutputFormat {
    Table,
    Json,
    Csv,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TimeseriesFormat {
    Csv,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TableArg {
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
pub enum SolverArg {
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

// No doc comments on the variants: clap would list them in `--help` as a table of values.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum QuantityArg {
    #[value(name = "p_pu")]
    PPu,
    #[value(name = "p_mw")]
    PMw,
    #[value(name = "i_ka")]
    IKa,
    #[value(name = "n_h")]
    NH,
}

impl From<QuantityArg> for SweepQuantity {
    fn from(q: QuantityArg) -> Self {
        match q {
            QuantityArg::PPu => SweepQuantity::PPu,
            QuantityArg::PMw => SweepQuantity::PMw,
            QuantityArg::IKa => SweepQuantity::IKa,
            QuantityArg::NH => SweepQuantity::NH,
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PfcExportArg {
    Blocked,
    Refuse,
}

impl From<PfcExportArg> for PfcExport {
    fn from(p: PfcExportArg) -> Self {
        match p {
            PfcExportArg::Blocked => PfcExport::Blocked,
            PfcExportArg::Refuse => PfcExport::Refuse,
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

/// `--steps A..B`: two non-negative integers with A <= B.
fn step_range(s: &str) -> Result<Range<usize>, String> {
    let shown = esc(s);
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("`{shown}` is not a range A..B of data rows"))?;
    let (a, b) = match (row_number(a), row_number(b)) {
        (Some(a), Some(b)) => (a, b),
        _ => {
            return Err(format!(
                "`{shown}` is not a range A..B of non-negative integers (digits only, no spaces, \
                 no leading zeros)"
            ))
        }
    };
    if a > b {
        return Err(format!("`{shown}`: the start is after the end"));
    }
    Ok(a..b)
}

/// A data row number of `--steps`: ASCII digits, no sign, no spaces, no leading zero (`0` itself
/// is one), so that one range has one spelling.
fn row_number(s: &str) -> Option<usize> {
    let digits = !s.is_empty() && s.bytes().all(|c| c.is_ascii_digit());
    let canonical = s == "0" || !s.starts_with('0');
    (digits && canonical).then(|| s.parse().ok()).flatten()
}

/// Parses the command line. `Ok(None)`: clap printed `--help` or `--version` (exit 0). A usage
/// error is printed by clap on standard error and, with `--format json`, also answered with the
/// JSON error document on standard output; the error is then reported and only its kind is left.
pub fn parse() -> Result<Option<Cli>, Kind> {
    let raw: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    let e = match Cli::try_parse_from(std::env::args_os()) {
        Ok(cli) => return Ok(Some(cli)),
        Err(e) => e,
    };
    let _ = e.print();
    if !e.use_stderr() {
        return Ok(None); // --help, --version
    }
    if wants_json(&raw) {
        let rendered = e.render().to_string();
        let message = usage_message(&rendered);
        return Err(output::usage_document(&message));
    }
    Err(Kind::Usage)
}

/// The one-line message of a clap error: its first line without `error: `, and when that line
/// introduces a list (it ends with `:`, as "the following required arguments were not provided:"
/// does) the list's items that follow, up to the first blank line: `... not provided: <CASE>`.
fn usage_message(rendered: &str) -> String {
    let mut lines = rendered.lines().map(str::trim).skip_while(|l| l.is_empty());
    let first = lines.next().unwrap_or("bad usage");
    let mut message = first.strip_prefix("error: ").unwrap_or(first).to_string();
    if message.ends_with(':') {
        let items: Vec<&str> = lines.take_while(|l| !l.is_empty()).collect();
        if !items.is_empty() {
            message = format!("{message} {}", items.join(", "));
        }
    }
    message
}

/// Whether the raw arguments ask for `--format json`, read leniently so that a usage error
/// that clap rejects can still be answered with a JSON document.
fn wants_json(args: &[String]) -> bool {
    args.iter()
        .zip(args.iter().skip(1))
        .any(|(a, b)| a == "--format" && b == "json")
        || args.iter().any(|a| a == "--format=json")
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    #[test]
    fn a_usage_message_keeps_the_list_its_first_line_introduces() {
        let rendered = "error: the following required arguments were not provided:\n  <CASE>\n  <PROFILE>\n\nUsage: hvdcflow timeseries <CASE> <PROFILE>\n";
        assert_eq!(
            super::usage_message(rendered),
            "the following required arguments were not provided: <CASE>, <PROFILE>"
        );
        assert_eq!(
            super::usage_message("error: unexpected argument '--x' found\n\nUsage: x"),
            "unexpected argument '--x' found"
        );
        assert_eq!(super::usage_message(""), "bad usage");
    }

    #[test]
    fn a_step_range_has_one_spelling() {
        assert_eq!(super::step_range("0..1"), Ok(0..1));
        assert_eq!(super::step_range("10..10"), Ok(10..10));
        for bad in [
            " 0..1", "0 ..1", "00..01", "0..01", "+1..2", "-1..2", "1..", "..2", "a..b", "2..1",
        ] {
            assert!(super::step_range(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn the_command_line_is_consistent() {
        // clap's own checks (ids, names, the groups flattened twice, the arguments `mut_arg` names).
        super::Cli::command().debug_assert();
    }
}
