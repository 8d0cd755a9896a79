//! One module per subcommand, each `run(&args, &sink) -> Result<Outcome, Failure>`: it reads
//! through the library, prints through the [`Sink`], reports the errors of a run that goes on
//! (failed solves, violations) where they happen, and leaves the exit status to [`crate::exit`].

mod contingency;
mod export_matacdc;
mod generate;
mod import_matacdc;
mod place;
mod simulate;
mod smallsignal;
mod solve;
mod sweep;
mod timeseries;
mod validate;

use crate::args::{Cli, Command};
use crate::exit::{Kind, Outcome};
use crate::output::Sink;

/// Runs the subcommand; a failure is reported (with `--format json` also as the JSON error
/// document) and only its kind is left.
pub fn run(cli: Cli) -> Result<Outcome, Kind> {
    let sink = sink(&cli.command);
    let result = match &cli.command {
        Command::Solve(a) => solve::run(a, &sink),
        Command::Validate(a) => validate::run(a, &sink),
        Command::Sweep(a) => sweep::run(a, &sink),
        Command::Place(a) => place::run(a, &sink),
        Command::Contingency(a) => contingency::run(a, &sink),
        Command::Generate(a) => generate::run(a, &sink),
        Command::ImportMatacdc(a) => import_matacdc::run(a, &sink),
        Command::ExportMatacdc(a) => export_matacdc::run(a, &sink),
        Command::Timeseries(a) => timeseries::run(a, &sink),
        Command::Simulate(a) => simulate::run(a, &sink),
        Command::Smallsignal(a) => smallsignal::run(a, &sink),
    };
    result.map_err(|failure| sink.fail(failure))
}

/// The sink of a subcommand: its `-o`, its `--quiet`, and `--format json` where there is one.
fn sink(command: &Command) -> Sink {
    let (output, quiet, json) = match command {
        Command::Solve(a) => (&a.out.output, a.out.quiet, a.out.json()),
        Command::Validate(a) => (&a.out.output, a.out.quiet, a.out.json()),
        Command::Sweep(a) => (&a.out.output, a.out.quiet, a.out.json()),
        Command::Place(a) => (&a.out.output, a.out.quiet, a.out.json()),
        Command::Contingency(a) => (&a.out.output, a.out.quiet, a.out.json()),
        Command::Generate(a) => (&a.output, a.quiet, false),
        Command::ImportMatacdc(a) => (&a.output, a.quiet, false),
        Command::ExportMatacdc(a) => (&a.output, a.quiet, false),
        Command::Timeseries(a) => (&a.output, a.quiet, false),
        Command::Simulate(a) => (
            &a.output,
            a.quiet,
            a.format == Some(crate::args::SimulateFormat::Json),
        ),
        Command::Smallsignal(a) => (&a.out.output, a.out.quiet, a.out.json()),
    };
    Sink::new(output.clone(), quiet, json)
}
