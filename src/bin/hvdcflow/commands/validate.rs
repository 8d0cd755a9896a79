//! `hvdcflow validate`: reads and checks a case without solving it.

use serde::Serialize;

use hvdcflow::load_case;
use hvdcflow::render::csv::field;

use crate::args::{OutputFormat, Validate};
use crate::exit::{Failure, Outcome};
use crate::output::{case_name, Sink};

/// The JSON document of a valid case. The keys are in alphabetical order, as `serde_json::json!`
/// wrote them before (its map sorts the keys): the document stays byte for byte the same.
#[derive(Serialize)]
struct ValidDoc<'a> {
    bases: BasesDoc,
    buses: usize,
    case: &'a str,
    dcdcs: usize,
    exit_status: u8,
    file: String,
    lines: usize,
    pfcs: usize,
    valid: bool,
}

/// The bases, keys in alphabetical order.
#[derive(Serialize)]
struct BasesDoc {
    configuration: &'static str,
    power_mw: f64,
    voltage_kv: f64,
}

pub fn run(a: &Validate, sink: &Sink) -> Result<Outcome, Failure> {
    let phase = crate::progress::spinner(a.out.quiet, "reading and validating the case");
    let grid = load_case(&a.case).map_err(Failure::invalid)?;
    phase.finish_and_clear();
    let (nb, nl, np, nd) = (
        grid.buses().len(),
        grid.lines().len(),
        grid.pfcs().len(),
        grid.dcdcs().len(),
    );
    let text = match a.out.format.unwrap_or(OutputFormat::Table) {
        OutputFormat::Table => format!(
            "{}, {}, {}, {}: valid",
            count(nb, "bus", "buses"),
            count(nl, "line", "lines"),
            count(np, "PFC", "PFCs"),
            count(nd, "DC/DC converter", "DC/DC converters")
        ),
        OutputFormat::Json => {
            let bases = grid.bases();
            serde_json::to_string_pretty(&ValidDoc {
                bases: BasesDoc {
                    configuration: bases.configuration.keyword(),
                    power_mw: bases.power_mw,
                    voltage_kv: bases.voltage_kv,
                },
                buses: nb,
                case: grid.name(),
                dcdcs: nd,
                exit_status: Outcome::Done.status(),
                file: case_name(&a.case),
                lines: nl,
                pfcs: np,
                valid: true,
            })
            .unwrap_or_default()
        }
        OutputFormat::Csv => {
            let row = [
                field(grid.name()),
                field(&case_name(&a.case)),
                nb.to_string(),
                nl.to_string(),
                np.to_string(),
                nd.to_string(),
                "true".to_string(),
            ];
            format!("case,file,buses,lines,pfcs,dcdcs,valid\n{}\n", row.join(","))
        }
    };
    sink.emit(&text)?;
    Ok(Outcome::Done)
}

/// `1 bus`, `2 buses`.
fn count(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}
