//! A case as a folder of CSV tables, one per element kind, with the case file's keys as columns
//! (the convention of PyPSA's `import_from_csv_folder`): `grid.csv` (one row: the `[grid]` keys),
//! and `buses.csv`, `lines.csv`, `pfcs.csv`, `dcdcs.csv` (one row per `[[bus]]`, `[[line]]`,
//! `[[pfc]]`, `[[dcdc]]`; each optional), and `dynamics.toml` (optional: the case's `[dynamics]`
//! tables, as TOML, since they are tables of tables). An empty cell is an absent key. The rows become the
//! same records as the TOML file's and go through the same validation, so a folder and a TOML
//! file with the same content give the same grid; [`to_case_folder`] writes a grid's folder.
//!
//! ```
//! use hvdcflow::io::folder::{load_case_folder, to_case_folder};
//! let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3").unwrap();
//! let dir = std::env::temp_dir().join(format!("hvdcflow-doc-folder-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! for (file, text) in to_case_folder(&grid) {
//!     std::fs::write(dir.join(file), text).unwrap();
//! }
//! let back = load_case_folder(&dir).unwrap();
//! assert_eq!(hvdcflow::to_toml(&back), hvdcflow::to_toml(&grid));
//! std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::path::Path;

use serde::de::DeserializeOwned;
use toml::{Table, Value};

use crate::error::{esc, CaseError};
use crate::io::csv::field;
use crate::io::csv::records;
use crate::io::toml::read::read_text;
use crate::io::toml::records::{BusRecord, CaseFile, DcdcRecord, GridRecord, LineRecord, PfcRecord};
use crate::io::toml::to_toml;
use crate::model::Grid;

/// The files of a case folder and the TOML table each holds, in the order they are written.
pub const FILES: [(&str, &str); 5] = [
    ("grid.csv", "grid"),
    ("buses.csv", "bus"),
    ("lines.csv", "line"),
    ("pfcs.csv", "pfc"),
    ("dcdcs.csv", "dcdc"),
];

/// The file of the `[dynamics]` tables (TOML).
pub const DYNAMICS_FILE: &str = "dynamics.toml";

/// `dynamics.toml`: the `[dynamics]` tables, read with the TOML case file's records.
fn dynamics(path: &Path) -> Result<crate::io::toml::records::DynamicsRecord, CaseError> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct File {
        dynamics: crate::io::toml::records::DynamicsRecord,
    }
    let (name, text) = read_text(path)?;
    toml::from_str::<File>(&text)
        .map(|f| f.dynamics)
        .map_err(|e| crate::io::toml::read::syntax_error(&text, &name, &e))
}

/// Keys whose cells are text (ids, modes, names), kept verbatim: `007` stays a string.
const TEXT_KEYS: [&str; 12] = [
    "at",
    "configuration",
    "from",
    "id",
    "input",
    "kind",
    "line",
    "mode",
    "name",
    "output",
    "to",
    "type",
];

/// Reads, parses and validates a case folder. Errors name the file, the line and the element.
pub fn load_case_folder(dir: &Path) -> Result<Grid, CaseError> {
    let grid_file = dir.join(FILES[0].0);
    if !grid_file.is_file() {
        return Err(CaseError::Syntax {
            file: esc(&dir.display().to_string()),
            line: None,
            element: None,
            message: "a case folder needs grid.csv (one row of [grid] keys); buses.csv, lines.csv, pfcs.csv and dcdcs.csv are optional".into(),
        });
    }
    let mut grids: Vec<GridRecord> = rows(&grid_file, "grid")?;
    if grids.len() != 1 {
        return Err(CaseError::Syntax {
            file: grid_file.display().to_string(),
            line: None,
            element: None,
            message: format!("grid.csv must have exactly one data row, not {}", grids.len()),
        });
    }
    let optional = |file: &str| {
        let path = dir.join(file);
        path.is_file().then_some(path)
    };
    let case = CaseFile {
        grid: grids.remove(0),
        bus: optional(FILES[1].0).map_or(Ok(Vec::new()), |p| rows::<BusRecord>(&p, "bus"))?,
        line: optional(FILES[2].0).map_or(Ok(Vec::new()), |p| rows::<LineRecord>(&p, "line"))?,
        pfc: optional(FILES[3].0).map_or(Ok(Vec::new()), |p| rows::<PfcRecord>(&p, "pfc"))?,
        dcdc: optional(FILES[4].0).map_or(Ok(Vec::new()), |p| rows::<DcdcRecord>(&p, "dcdc"))?,
        dynamics: match optional(DYNAMICS_FILE) {
            Some(p) => Some(dynamics(&p)?),
            None => None,
        },
    };
    case.into_grid().map_err(|source| CaseError::Invalid {
        file: esc(&dir.display().to_string()),
        source,
    })
}

/// The records of one CSV table: its header names the keys, each further row one element.
fn rows<R: DeserializeOwned>(path: &Path, kind: &str) -> Result<Vec<R>, CaseError> {
    let (name, text) = read_text(path)?;
    let syntax = |line: Option<usize>, element: Option<String>, message: String| CaseError::Syntax {
        file: name.clone(),
        line,
        element,
        message,
    };
    let recs = records(&text).map_err(|(line, m)| syntax(Some(line), None, m))?;
    let Some(((_, header), body)) = recs.split_first() else {
        return Ok(Vec::new());
    };
    let keys: Vec<&str> = header.iter().map(|k| k.trim()).collect();
    if let Some(k) = keys.iter().position(|k| k.is_empty()) {
        return Err(syntax(Some(1), None, format!("column {} has no name", k + 1)));
    }
    for (k, key) in keys.iter().enumerate() {
        if keys[..k].contains(key) {
            return Err(syntax(
                Some(1),
                None,
                format!("column `{}` appears twice", esc(key)),
            ));
        }
    }
    body.iter()
        .map(|(line, cells)| {
            if cells.len() != keys.len() {
                return Err(syntax(
                    Some(*line),
                    None,
                    format!("{} fields where the header has {}", cells.len(), keys.len()),
                ));
            }
            let mut table = Table::new();
            for (key, cell) in keys.iter().zip(cells) {
                if !cell.is_empty() {
                    table.insert(key.to_string(), typed(key, cell));
                }
            }
            let element = table
                .get("id")
                .and_then(Value::as_str)
                .map(|id| format!("{kind} \"{}\"", esc(id)));
            R::deserialize(Value::Table(table)).map_err(|e| {
                // The record's own message does not name the key of a bad value; the cell does
                // (looked for only once a row has failed).
                let not_a_number = keys.iter().zip(cells).find(|(key, cell)| {
                    !cell.is_empty()
                        && !TEXT_KEYS.contains(key)
                        && matches!(typed(key, cell), Value::String(_))
                });
                let message = match not_a_number {
                    Some((key, cell)) if !e.message().contains("unknown field") => format!(
                        "column `{}`: `{}` is not {}",
                        esc(key),
                        esc(cell),
                        match *key {
                            "in_service" => "true or false",
                            "circuits" => "a whole number",
                            _ => "a number",
                        }
                    ),
                    _ => e.message().trim().to_string(),
                };
                syntax(Some(*line), element, message)
            })
        })
        .collect()
}

/// A cell as the TOML value its key takes: text for [`TEXT_KEYS`], `true`/`false` for
/// `in_service`, an integer for `circuits`, a number otherwise (a cell that is not one stays
/// text, and the record then names the key and the expected type).
fn typed(key: &str, cell: &str) -> Value {
    let text = || Value::String(cell.to_string());
    if TEXT_KEYS.contains(&key) {
        return text();
    }
    let t = cell.trim();
    match key {
        "in_service" => match t {
            "true" => Value::Boolean(true),
            "false" => Value::Boolean(false),
            _ => text(),
        },
        "circuits" => t.parse::<i64>().map_or_else(|_| text(), Value::Integer),
        _ => t.parse::<f64>().map_or_else(|_| text(), Value::Float),
    }
}

/// A grid as a case folder: (file name, CSV text) for `grid.csv` and for every element kind the
/// grid has, each with the keys its elements use as columns (in order of first use), written as
/// the TOML writer writes them ([`to_toml`]), so that the folder reads back to the same grid.
pub fn to_case_folder(grid: &Grid) -> Vec<(&'static str, String)> {
    // The TOML writer is the one owner of how a grid becomes keys and values.
    let doc: Table = toml::from_str(&to_toml(grid)).unwrap_or_default();
    let mut out = Vec::new();
    for (file, key) in FILES {
        let tables: Vec<&Table> = match doc.get(key) {
            Some(Value::Table(t)) => vec![t],
            Some(Value::Array(a)) => a.iter().filter_map(Value::as_table).collect(),
            _ => Vec::new(),
        };
        if tables.is_empty() && key != "grid" {
            continue;
        }
        let mut columns: Vec<&str> = Vec::new();
        for t in &tables {
            for k in t.keys() {
                if !columns.contains(&k.as_str()) {
                    columns.push(k);
                }
            }
        }
        // Ids (and the case name) first, the rest in the writer's order.
        if let Some(k) = columns.iter().position(|c| *c == "id" || *c == "name") {
            let first = columns.remove(k);
            columns.insert(0, first);
        }
        let mut text = columns.iter().map(|c| field(c)).collect::<Vec<_>>().join(",");
        text.push('\n');
        for t in &tables {
            let row: Vec<String> = columns
                .iter()
                .map(|c| t.get(*c).map_or_else(String::new, cell))
                .collect();
            text.push_str(&row.join(","));
            text.push('\n');
        }
        out.push((file, text));
    }
    // The `[dynamics]` tables, as the TOML writer writes them.
    let full = to_toml(grid);
    if let Some(k) = full.find("\n[dynamics.") {
        out.push((DYNAMICS_FILE, full[k + 1..].to_string()));
    }
    out
}

/// A TOML value as a CSV cell: text quoted where CSV needs it, numbers at full precision.
fn cell(v: &Value) -> String {
    match v {
        Value::String(s) => field(s),
        Value::Integer(i) => i.to_string(),
        Value::Float(x) => format!("{x}"),
        Value::Boolean(b) => b.to_string(),
        other => field(&other.to_string()),
    }
}
