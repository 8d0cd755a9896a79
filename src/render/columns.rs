//! Tables described once: a [`Column`] is a key (the CSV header and the JSON key), a title with
//! its unit (the text table's header), an alignment and number of decimals, and the function that
//! reads the value from a row. The text table ([`text_rows`]), the CSV ([`csv_rows`]) and the JSON
//! ([`JsonRow`]) are rendered from the same list, so a header cannot drift from its rows.

use std::io::Write;

use serde::ser::SerializeMap;
use serde::Serialize;

use crate::render::csv::field;

/// A cell's value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value<'a> {
    /// A number (CSV: full precision; text: the column's decimals; JSON: a number, or null when
    /// not finite).
    Num(f64),
    /// A count.
    Int(usize),
    /// A flag.
    Bool(bool),
    /// Text, borrowed from the row.
    Text(&'a str),
    /// Text made for the cell.
    Owned(String),
    /// Absent (CSV: empty; text: `-`; JSON: null).
    None,
}

impl<'a> Value<'a> {
    /// `Num` for `Some`, `None` otherwise.
    pub fn opt(x: Option<f64>) -> Value<'a> {
        x.map_or(Value::None, Value::Num)
    }

    /// `Num` for a finite number, `None` otherwise (the studies' convention: a non-finite or absent
    /// value is an empty cell).
    pub fn finite(x: Option<f64>) -> Value<'a> {
        match x {
            Some(v) if v.is_finite() => Value::Num(v),
            _ => Value::None,
        }
    }

    /// `Text` for `Some`, `None` otherwise.
    pub fn opt_text(s: Option<&'a str>) -> Value<'a> {
        s.map_or(Value::None, Value::Text)
    }

    /// The cell as CSV (quoted when needed; an absent value is empty).
    pub fn csv(&self) -> String {
        match self {
            Value::Num(x) => format!("{x}"),
            Value::Int(k) => k.to_string(),
            Value::Bool(b) => b.to_string(),
            Value::Text(s) => field(s),
            Value::Owned(s) => field(s),
            Value::None => String::new(),
        }
    }

    /// Appends [`Value::csv`] to `out`, without a string per cell.
    pub fn write_csv(&self, out: &mut String) {
        use std::fmt::Write;
        match self {
            Value::Num(x) => {
                let _ = write!(out, "{x}");
            }
            Value::Int(k) => {
                let _ = write!(out, "{k}");
            }
            Value::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
            Value::Text(s) => out.push_str(&field(s)),
            Value::Owned(s) => out.push_str(&field(s)),
            Value::None => {}
        }
    }

    /// The cell as text with `decimals` digits (an absent value is `-`).
    pub fn text(&self, decimals: usize) -> String {
        match self {
            Value::Num(x) => format!("{x:.decimals$}"),
            Value::Int(k) => k.to_string(),
            Value::Bool(b) => b.to_string(),
            Value::Text(s) => s.to_string(),
            Value::Owned(s) => s.clone(),
            Value::None => "-".to_string(),
        }
    }
}

impl Serialize for Value<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Value::Num(x) => s.serialize_f64(*x),
            Value::Int(k) => s.serialize_u64(*k as u64),
            Value::Bool(b) => s.serialize_bool(*b),
            Value::Text(t) => s.serialize_str(t),
            Value::Owned(t) => s.serialize_str(t),
            Value::None => s.serialize_none(),
        }
    }
}

/// Alignment of a text-table column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    /// Ids and words.
    Left,
    /// Numbers.
    Right,
}

/// One column of a table of rows `R`.
pub struct Column<R> {
    /// The CSV header and JSON key (`""`: a column of the text table only).
    pub key: &'static str,
    /// The text table's header, with its unit (`""`: not in the text table).
    pub title: &'static str,
    /// Alignment in the text table.
    pub align: Align,
    /// Decimals of a number in the text table.
    pub decimals: usize,
    /// The value of a row.
    pub value: fn(&R) -> Value<'_>,
}

impl<R> Column<R> {
    /// A column of words or ids, left-aligned.
    pub const fn text(key: &'static str, title: &'static str, value: fn(&R) -> Value<'_>) -> Self {
        Column {
            key,
            title,
            align: Align::Left,
            decimals: 0,
            value,
        }
    }

    /// A column of numbers, right-aligned with `decimals` digits in the text table.
    pub const fn num(
        key: &'static str,
        title: &'static str,
        decimals: usize,
        value: fn(&R) -> Value<'_>,
    ) -> Self {
        Column {
            key,
            title,
            align: Align::Right,
            decimals,
            value,
        }
    }
}

/// The CSV header of the columns that have a key, joined by commas.
pub fn csv_header<R>(columns: &[Column<R>]) -> String {
    columns
        .iter()
        .filter(|c| !c.key.is_empty())
        .map(|c| c.key)
        .collect::<Vec<_>>()
        .join(",")
}

/// One CSV row of `row` (the columns that have a key).
pub fn csv_row<R>(columns: &[Column<R>], row: &R) -> String {
    columns
        .iter()
        .filter(|c| !c.key.is_empty())
        .map(|c| (c.value)(row).csv())
        .collect::<Vec<_>>()
        .join(",")
}

/// The header row and one row per element, as CSV lines (`\n` after each).
pub fn csv_rows<R>(columns: &[Column<R>], rows: &[R], out: &mut String) {
    out.push_str(&csv_header(columns));
    out.push('\n');
    for r in rows {
        out.push_str(&csv_row(columns, r));
        out.push('\n');
    }
}

/// The header titles and cells of the text table of `rows` (the columns that have a title).
pub fn text_rows<R>(columns: &[Column<R>], rows: &[R]) -> (Vec<(&'static str, Align)>, Vec<Vec<String>>) {
    let shown: Vec<&Column<R>> = columns.iter().filter(|c| !c.title.is_empty()).collect();
    let headers = shown.iter().map(|c| (c.title, c.align)).collect();
    let cells = rows
        .iter()
        .map(|r| shown.iter().map(|c| (c.value)(r).text(c.decimals)).collect())
        .collect();
    (headers, cells)
}

/// A row serialized as a JSON object of the columns that have a key, in column order.
pub struct JsonRow<'a, R: 'static> {
    /// The columns.
    pub columns: &'a [Column<R>],
    /// The row.
    pub row: &'a R,
}

impl<R> Serialize for JsonRow<'_, R> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let keyed = self.columns.iter().filter(|c| !c.key.is_empty());
        let mut map = s.serialize_map(Some(keyed.clone().count()))?;
        for c in keyed {
            map.serialize_entry(c.key, &(c.value)(self.row))?;
        }
        map.end()
    }
}

/// A row type and the columns its JSON object is made of (through [`JsonRow`]).
pub trait Tabled: Sized + 'static {
    /// The columns, in order.
    fn columns() -> &'static [Column<Self>];
}

/// Writes rows as the JSON objects [`JsonRow`] serializes, laid out as serde_json's pretty
/// printer lays out an object `depth` levels deep (its fields one level deeper), without the
/// serializer's per-key machinery: what goes before each value (separator, indent, key) is
/// rendered once, each value goes through serde_json (the same numbers, `null`s and escapes).
/// The same bytes as the serializer, as `the_two_thread_document_is_the_one_thread_document`
/// checks.
pub struct JsonObjects<'a, R> {
    /// The keyed columns and the bytes before each one's value.
    fields: Vec<(&'a Column<R>, Vec<u8>)>,
    /// The bytes after the last value.
    end: Vec<u8>,
}

impl<'a, R> JsonObjects<'a, R> {
    /// The writer of objects of `columns` (those with a key) at `depth`.
    pub fn new(columns: &'a [Column<R>], depth: usize) -> Self {
        let indent = |d: usize| " ".repeat(2 * d);
        let mut fields = Vec::new();
        for c in columns.iter().filter(|c| !c.key.is_empty()) {
            let mut before = if fields.is_empty() {
                b"{\n".to_vec()
            } else {
                b",\n".to_vec()
            };
            before.extend_from_slice(indent(depth + 1).as_bytes());
            // serde_json's escapes of the key (a static identifier: none, in practice).
            before.extend_from_slice(serde_json::to_string(c.key).unwrap_or_default().as_bytes());
            before.extend_from_slice(b": ");
            fields.push((c, before));
        }
        let end = if fields.is_empty() {
            b"{}".to_vec()
        } else {
            format!("\n{}}}", indent(depth)).into_bytes()
        };
        JsonObjects { fields, end }
    }

    /// Writes `row`'s object.
    pub fn write(&self, out: &mut impl Write, row: &R) -> std::io::Result<()> {
        for (c, before) in &self.fields {
            out.write_all(before)?;
            let value = (c.value)(row);
            let text = match &value {
                Value::Text(t) => Some(*t),
                Value::Owned(t) => Some(t.as_str()),
                _ => None,
            };
            if let Some(t) = text {
                // A string serde_json writes as it is (no `"`, `\\` or control character: the
                // only bytes it escapes) is written here, between quotes: the same bytes.
                if t.bytes().all(|b| b >= b' ' && b != b'"' && b != b'\\') {
                    out.write_all(b"\"")?;
                    out.write_all(t.as_bytes())?;
                    out.write_all(b"\"")?;
                    continue;
                }
            }
            let mut ser = serde_json::Serializer::new(&mut *out);
            value.serialize(&mut ser).map_err(std::io::Error::from)?;
        }
        out.write_all(&self.end)
    }
}
