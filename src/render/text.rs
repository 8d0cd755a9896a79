//! The one text-table engine: a header row, a rule, and rows; every column as wide as its widest
//! cell, aligned by its [`Align`], two spaces between columns, no trailing spaces.

use crate::render::columns::{text_rows, Align, Column};

/// Writes an aligned text table of `headers` and `rows` into `out`.
pub fn table(headers: &[(&str, Align)], rows: &[Vec<String>], out: &mut String) {
    let mut widths: Vec<usize> = headers.iter().map(|(h, _)| h.chars().count()).collect();
    for r in rows {
        for (w, c) in widths.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: &mut dyn Iterator<Item = &str>, out: &mut String| {
        let mut s = String::new();
        for (k, c) in cells.enumerate() {
            let pad = widths
                .get(k)
                .copied()
                .unwrap_or(0)
                .saturating_sub(c.chars().count());
            if k > 0 {
                s.push_str("  ");
            }
            match headers.get(k).map_or(Align::Right, |h| h.1) {
                Align::Left => {
                    s.push_str(c);
                    s.extend(std::iter::repeat_n(' ', pad));
                }
                Align::Right => {
                    s.extend(std::iter::repeat_n(' ', pad));
                    s.push_str(c);
                }
            }
        }
        out.push_str(s.trim_end());
        out.push('\n');
    };
    line(&mut headers.iter().map(|(h, _)| *h), out);
    let rule: Vec<String> = widths.iter().map(|&w| "-".repeat(w)).collect();
    line(&mut rule.iter().map(String::as_str), out);
    for r in rows {
        line(&mut r.iter().map(String::as_str), out);
    }
}

/// The text table of `rows` described by `columns` (those with a title).
pub fn columns_table<R>(columns: &[Column<R>], rows: &[R], out: &mut String) {
    let (headers, cells) = text_rows(columns, rows);
    table(&headers, &cells, out);
}

/// A table of right-aligned columns (the studies' tables) from string headers and cells.
pub fn right_aligned(header: &[String], rows: &[Vec<String>]) -> String {
    let headers: Vec<(&str, Align)> = header.iter().map(|h| (h.as_str(), Align::Right)).collect();
    let mut out = String::new();
    table(&headers, rows, &mut out);
    out
}
