//! Reading a TOML case: [`parse_case`] (text) and [`load_case`] (a file, or `-` for standard
//! input), with syntax errors that name the file, the line, the element and the offending text.

use std::path::Path;

use crate::error::CaseError;
use crate::io::read::{display_name, read_bytes, utf8, ReadError, MAX_FILE_BYTES};
use crate::io::toml::fast;
use crate::io::toml::records::{BusRecord, CaseFile, DcdcRecord, GridRecord, LineRecord, PfcRecord};
use crate::model::Grid;

/// The longest source line quoted in a syntax error, in characters; longer ones are cut with `…`.
const MAX_QUOTED_CHARS: usize = 80;

/// The longest parser reason in a syntax error (it may quote a value), in characters.
const MAX_REASON_CHARS: usize = 240;

/// Parses and validates a case from TOML text; `file` names it in error messages.
pub fn parse_case(text: &str, file: &str) -> Result<Grid, CaseError> {
    into_grid(parse_records(text, file)?, file)
}

/// The records into a validated grid; `file` names the case in error messages.
fn into_grid(raw: CaseFile, file: &str) -> Result<Grid, CaseError> {
    raw.into_grid().map_err(|source| CaseError::Invalid {
        file: file.to_string(),
        source,
    })
}

/// The records of a TOML case text: in one pass straight into the records when the text is in
/// the plain subset of TOML that case files are written in (module `fast`), else (any other TOML, and
/// every invalid file) through the `toml` crate, whose syntax errors are located here: file, line,
/// element and the offending text.
pub fn parse_records(text: &str, file: &str) -> Result<CaseFile, CaseError> {
    if let Some(raw) = fast::parse_records(text) {
        return Ok(raw);
    }
    toml::from_str(text).map_err(|e| syntax_error(text, file, &e))
}

/// A `toml` crate error in `text` (of `file`) as a [`CaseError::Syntax`]: the line, the element
/// and the offending text.
pub(crate) fn syntax_error(text: &str, file: &str, e: &toml::de::Error) -> CaseError {
    let start = e.span().map(|s| floor_char_boundary(text, s.start));
    let line = start.map(|s| line_of(text, s));
    let quoted = line
        .and_then(|l| text.lines().nth(l - 1))
        .map(|src| format!(" (in `{}`)", cut(src.trim())))
        .unwrap_or_default();
    let reason = e.message().trim();
    let reason = if reason.is_empty() {
        "invalid TOML".to_string()
    } else {
        cut_to(reason, MAX_REASON_CHARS)
    };
    CaseError::Syntax {
        file: file.to_string(),
        line,
        element: start
            .and_then(|s| element_at(text, s))
            .or_else(|| locate_element(text)),
        message: format!("{reason}{quoted}"),
    }
}

/// The 1-based line of byte `i` of `text` (`i` beyond the text: its last line; inside a
/// character: that character's line).
pub(crate) fn line_of(text: &str, i: usize) -> usize {
    text[..floor_char_boundary(text, i)].matches('\n').count() + 1
}

/// The largest char boundary of `text` at or below `i`.
fn floor_char_boundary(text: &str, i: usize) -> usize {
    let mut i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// `src` cut to at most [`MAX_QUOTED_CHARS`] characters, with `…` where it was cut.
fn cut(src: &str) -> String {
    cut_to(src, MAX_QUOTED_CHARS)
}

/// `src` cut to at most `max` characters, with `…` where it was cut.
fn cut_to(src: &str, max: usize) -> String {
    match src.char_indices().nth(max) {
        Some((i, _)) => format!("{}…", &src[..i]),
        None => src.to_string(),
    }
}

/// The table header a trimmed line opens, if any: `("grid", false)` for `[grid]`, `("bus", true)`
/// for `[[bus]]`; spaces inside the brackets and a trailing comment are allowed.
fn header(line: &str) -> Option<(String, bool)> {
    let t = line.trim();
    let (inner, array) = if let Some(rest) = t.strip_prefix("[[") {
        (rest.split_once("]]")?.0, true)
    } else if let Some(rest) = t.strip_prefix('[') {
        (rest.split_once(']')?.0, false)
    } else {
        return None;
    };
    Some((inner.trim().to_string(), array))
}

/// The element whose table holds byte offset `pos` of `text`, found from the `[grid]`, `[[bus]]`,
/// `[[line]]` or `[[pfc]]` header that precedes it: `bus "B"`, or `bus #3` when its id cannot be
/// read. `None` before the first header or in another table.
fn element_at(text: &str, pos: usize) -> Option<String> {
    let mut current: Option<(String, usize, usize)> = None; // (kind, index, byte offset of the body)
    let mut counts: std::collections::HashMap<String, usize> = Default::default();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        if offset > pos {
            break;
        }
        if let Some((name, array)) = header(line) {
            let body = offset + line.len();
            current = if array {
                let n = counts.entry(name.clone()).or_insert(0);
                *n += 1;
                Some((name, *n - 1, body))
            } else {
                Some((name, usize::MAX, body))
            };
        }
        offset += line.len();
    }
    let (kind, index, body) = current?;
    if index == usize::MAX {
        return (kind == "grid").then(|| "[grid]".to_string());
    }
    if !matches!(kind.as_str(), "bus" | "line" | "pfc") {
        return None;
    }
    // Its id: from the whole document if it parses (type errors), else from the element's lines.
    let from_table = text.parse::<toml::Table>().ok().and_then(|t| {
        t.get(&kind)?
            .as_array()?
            .get(index)?
            .get("id")?
            .as_str()
            .map(str::to_string)
    });
    let id = from_table.or_else(|| {
        text[body..]
            .lines()
            .take_while(|l| header(l).is_none())
            .filter_map(|l| l.parse::<toml::Table>().ok())
            .find_map(|t| t.get("id")?.as_str().map(str::to_string))
    });
    Some(match id {
        Some(id) => format!("{kind} \"{id}\""),
        None => format!("{kind} #{}", index + 1),
    })
}

/// Finds the first element whose record does not deserialize (unknown key, wrong type), so that
/// a syntax error can name it: `line "A1-C2"`, or `bus #3` when it has no id.
fn locate_element(text: &str) -> Option<String> {
    let table: toml::Table = text.parse().ok()?;
    if let Some(g) = table.get("grid") {
        if g.clone().try_into::<GridRecord>().is_err() {
            return Some("[grid]".into());
        }
    }
    for kind in ["bus", "line", "pfc", "dcdc"] {
        let Some(items) = table.get(kind).and_then(|v| v.as_array()) else {
            continue;
        };
        for (k, v) in items.iter().enumerate() {
            let ok = match kind {
                "bus" => v.clone().try_into::<BusRecord>().is_ok(),
                "dcdc" => v.clone().try_into::<DcdcRecord>().is_ok(),
                "line" => v.clone().try_into::<LineRecord>().is_ok(),
                _ => v.clone().try_into::<PfcRecord>().is_ok(),
            };
            if !ok {
                return Some(match v.get("id").and_then(|x| x.as_str()) {
                    Some(id) => format!("{kind} \"{id}\""),
                    None => format!("{kind} #{}", k + 1),
                });
            }
        }
    }
    None
}

/// Reads, parses and validates a case file (`-`: standard input, named `<stdin>` in messages),
/// at most [`MAX_FILE_BYTES`], UTF-8; a directory is read as a folder of CSV tables
/// ([`crate::io::folder`]).
pub fn load_case(path: impl AsRef<Path>) -> Result<Grid, CaseError> {
    let path = path.as_ref();
    if path.is_dir() {
        return crate::io::folder::load_case_folder(path);
    }
    let (name, text) = read_text(path)?;
    let raw = parse_records(&text, &name)?;
    // The text is not needed past the records: it is not held alongside the grid.
    drop(text);
    into_grid(raw, &name)
}

/// The text of a case file and its name in messages: capped at [`MAX_FILE_BYTES`], UTF-8.
pub(crate) fn read_text(path: &Path) -> Result<(String, String), CaseError> {
    let name = display_name(path);
    let shown = std::path::PathBuf::from(&name);
    let bytes = read_bytes(path).map_err(|e| match e {
        ReadError::Io(source) => CaseError::Io {
            path: shown.clone(),
            source,
        },
        ReadError::TooLarge => CaseError::TooLarge {
            path: shown.clone(),
            limit: MAX_FILE_BYTES,
        },
    })?;
    let text = utf8(bytes).map_err(|e| CaseError::Encoding {
        file: name.clone(),
        line: e.line,
        offset: e.offset,
    })?;
    Ok((name, text))
}
