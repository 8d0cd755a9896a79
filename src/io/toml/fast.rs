//! The fast path of reading a TOML case: one pass over the lines straight into the records
//! ([`CaseFile`]), with no document tree, for the plain subset of TOML that case files are
//! written in (and that [`crate::to_toml`] and `hvdcflow generate` write):
//!
//! - `[grid]` once, and `[[bus]]`, `[[line]]`, `[[pfc]]`, `[[dcdc]]` headers (spaces inside the
//!   brackets and a comment after them allowed);
//! - `key = value` lines with a bare key (`A-Za-z0-9_-`) and one scalar: a basic string without
//!   escapes (`"B1"`), a literal string (`'B1'`), `true` / `false`, a decimal integer
//!   (`[+-]?(0|[1-9][0-9]*)`) or a decimal float (the same followed by `.digits` and/or an
//!   exponent `e[+-]?digits`), with a comment after it allowed;
//! - blank lines, comment lines, LF or CRLF line ends.
//!
//! Anything else — an escape, an inline table or array, a dotted or quoted key, `inf`, an
//! underscore in a number, a date, a duplicate key, an unknown key, a missing field, a value of
//! the wrong type — makes [`parse_records`] return `None`, and the caller reads the file with the
//! `toml` crate instead, which gives the same records for a file in the subset and the located
//! syntax error otherwise: the fast path never decides about an invalid file.
//!
//! Numbers are converted as the `toml` crate converts them: integers with `i64::from_str`, floats
//! with `f64::from_str` (a float that overflows to infinity is not taken), an integer given for a
//! float field as `i as f64` (serde's conversion).

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, Visitor};

use crate::io::toml::records::{BusRecord, CaseFile, DcdcRecord, GridRecord, LineRecord, PfcRecord};

/// One scalar value of the subset.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar<'a> {
    Str(&'a str),
    Int(i64),
    Float(f64),
    Bool(bool),
}

/// The table the lines being read belong to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Section {
    /// Before the first header: no key may be here (a case file has no top-level keys).
    Top,
    Grid,
    Bus,
    Line,
    Pfc,
    Dcdc,
}

/// The records of `text` when it is in the subset this module reads and every record
/// deserializes; `None` otherwise (the caller then reads it with the `toml` crate).
///
/// A large text is read in pieces on the threads of rayon's pool, each from a header at the
/// start of a line (`\n[`) to the next piece's: every line is read alone and a header sets the
/// section, so a piece reads exactly what the one pass reads of those lines, and the records are
/// joined in the pieces' order. The text is in the subset only when every piece is, and holds
/// one `[grid]` only.
pub(crate) fn parse_records(text: &str) -> Option<CaseFile> {
    // A small text is one piece, without asking rayon (whose pool would start its threads, and
    // with them the allocator's slower path for every allocation after).
    let threads = if text.len() < 2 * MIN_PIECE_BYTES {
        1
    } else {
        rayon::current_num_threads()
    };
    parse_in_pieces(text, threads, MIN_PIECE_BYTES)
}

/// [`parse_records`] in at most `n` pieces of at least `min_bytes`.
fn parse_in_pieces(text: &str, n: usize, min_bytes: usize) -> Option<CaseFile> {
    let pieces = split_at_headers(text, n, min_bytes);
    let parsed: Vec<Option<Records>> = if pieces.len() == 1 {
        vec![parse_piece(text)]
    } else {
        use rayon::prelude::*;
        pieces.par_iter().map(|p| parse_piece(p)).collect()
    };
    let mut all = Records::default();
    for piece in parsed {
        let piece = piece?;
        if piece.grid.is_some() {
            if all.grid.is_some() {
                return None;
            }
            all.grid = piece.grid;
        }
        join(&mut all.bus, piece.bus);
        join(&mut all.line, piece.line);
        join(&mut all.pfc, piece.pfc);
        join(&mut all.dcdc, piece.dcdc);
    }
    Some(CaseFile {
        grid: all.grid?,
        bus: all.bus,
        line: all.line,
        pfc: all.pfc,
        dcdc: all.dcdc,
        dynamics: None,
    })
}

/// `piece`'s records after `all`'s (the first piece's taken as they are, without a copy).
fn join<T>(all: &mut Vec<T>, piece: Vec<T>) {
    if all.is_empty() {
        *all = piece;
    } else {
        all.extend(piece);
    }
}

/// The smallest piece worth a thread of its own, bytes.
const MIN_PIECE_BYTES: usize = 1 << 20;

/// `text` cut into at most `n` pieces of at least `min_bytes`, every piece after the first
/// starting at a line that opens with `[`.
fn split_at_headers(text: &str, n: usize, min_bytes: usize) -> Vec<&str> {
    let n = n.clamp(1, (text.len() / min_bytes.max(1)).max(1));
    let mut pieces = Vec::with_capacity(n);
    let mut start = 0;
    for k in 1..n {
        let target = (text.len() * k / n).max(start);
        // The next "\n[" at or after the target: the piece ends after the newline.
        let Some(at) = text.as_bytes()[target..].windows(2).position(|w| w == b"\n[") else {
            break;
        };
        let end = target + at + 1;
        pieces.push(&text[start..end]);
        start = end;
    }
    pieces.push(&text[start..]);
    pieces
}

/// The records one piece holds.
#[derive(Default)]
struct Records {
    grid: Option<GridRecord>,
    bus: Vec<BusRecord>,
    line: Vec<LineRecord>,
    pfc: Vec<PfcRecord>,
    dcdc: Vec<DcdcRecord>,
}

/// The records of one piece of the text (see [`parse_records`]).
fn parse_piece(text: &str) -> Option<Records> {
    let mut r = Records::default();
    let mut section = Section::Top;
    let mut entries: Vec<(&str, Scalar<'_>)> = Vec::with_capacity(16);
    let mut flush = |section: Section, entries: &mut Vec<(&str, Scalar<'_>)>| -> Option<()> {
        let table = Table(entries.as_slice());
        match section {
            Section::Top if entries.is_empty() => {}
            Section::Top => return None,
            Section::Grid => r.grid = Some(table.record()?),
            Section::Bus => r.bus.push(table.record::<BusRecord>()?),
            Section::Line => r.line.push(table.record::<LineRecord>()?),
            Section::Pfc => r.pfc.push(table.record::<PfcRecord>()?),
            Section::Dcdc => r.dcdc.push(table.record::<DcdcRecord>()?),
        }
        entries.clear();
        Some(())
    };
    let mut seen_grid = false;
    for l in lines(text) {
        let t = skip_ws(l);
        if t.is_empty() {
            continue;
        }
        if let Some(comment) = t.strip_prefix('#') {
            comment_ok(comment)?;
            continue;
        }
        if t.starts_with('[') {
            flush(section, &mut entries)?;
            section = header(t)?;
            if section == Section::Grid {
                if seen_grid {
                    return None;
                }
                seen_grid = true;
            }
            continue;
        }
        entries.push(key_value(t)?);
    }
    flush(section, &mut entries)?;
    Some(r)
}

/// The lines of `text`, each without its end (LF, or CRLF; a CR not followed by LF stays), as
/// `text.split_inclusive('\n')` with the ends stripped. A plain byte scan for the LF: the lines
/// of a case are short (about 14 bytes), too short for the standard library's `memchr`, whose
/// setup cost more per line than the scan (a quarter of the fast path's instructions).
fn lines(text: &str) -> impl Iterator<Item = &str> {
    let mut rest = text;
    std::iter::from_fn(move || {
        if rest.is_empty() {
            return None;
        }
        match find_lf(rest.as_bytes()) {
            Some(i) => {
                // `i` is an LF, a one-byte character: both slices are on character boundaries.
                let (line, next) = (&rest[..i], &rest[i + 1..]);
                rest = next;
                Some(line.strip_suffix('\r').unwrap_or(line))
            }
            None => Some(std::mem::take(&mut rest)),
        }
    })
}

/// The position of the first LF in `b`, eight bytes at a time: a byte of `w ^ 0x0a…0a` is zero
/// where `w` holds an LF, and `(x − 0x01…01) & !x & 0x80…80` flags the zero bytes of `x`, the
/// lowest flag exactly (a borrow can only flag bytes above a zero one).
fn find_lf(b: &[u8]) -> Option<usize> {
    const ONES: u64 = 0x0101_0101_0101_0101;
    const HIGHS: u64 = 0x8080_8080_8080_8080;
    let mut words = b.chunks_exact(8);
    let mut at = 0;
    for chunk in &mut words {
        let Ok(bytes) = <[u8; 8]>::try_from(chunk) else {
            break;
        };
        let x = u64::from_le_bytes(bytes) ^ (ONES * u64::from(b'\n'));
        let flags = x.wrapping_sub(ONES) & !x & HIGHS;
        if flags != 0 {
            return Some(at + (flags.trailing_zeros() / 8) as usize);
        }
        at += 8;
    }
    words.remainder().iter().position(|&c| c == b'\n').map(|p| at + p)
}

/// `s` without its leading spaces and tabs.
fn skip_ws(s: &str) -> &str {
    // A byte scan: `trim_start_matches` with a character pattern decodes UTF-8 on every call,
    // four calls per line. Spaces and tabs are ASCII, so `n` is on a character boundary.
    &s[run_of(s.as_bytes(), SPACE)..]
}

/// A comment's text holds no control character but tab.
fn comment_ok(comment: &str) -> Option<()> {
    comment
        .chars()
        .all(|c| c == '\t' || !(c < ' ' || c == '\u{7f}'))
        .then_some(())
}

/// After a header or a value: nothing, or spaces and a comment.
fn line_end(rest: &str) -> Option<()> {
    let rest = skip_ws(rest);
    match rest.strip_prefix('#') {
        Some(comment) => comment_ok(comment),
        None => rest.is_empty().then_some(()),
    }
}

/// Byte classes, looked up once per byte (a table instead of the tests' chain of comparisons,
/// which cost a fifth of the fast path): [`KEY`], [`IN_BASIC`], [`IN_LITERAL`], [`TOKEN`],
/// [`SPACE`] and [`DIGIT`].
const CLASS: [u8; 256] = {
    let mut t = [0u8; 256];
    let mut b = 0;
    while b < 256 {
        let c = b as u8;
        if c.is_ascii_alphanumeric() || c == b'_' || c == b'-' {
            t[b] |= KEY;
        }
        if c == b'\t' || (c >= b' ' && c != 0x7f && c != b'\\') {
            if c != b'"' {
                t[b] |= IN_BASIC;
            }
            if c != b'\'' {
                t[b] |= IN_LITERAL;
            }
        }
        if !matches!(c, b' ' | b'\t' | b'#') {
            t[b] |= TOKEN;
        }
        if c == b' ' || c == b'\t' {
            t[b] |= SPACE;
        }
        if c.is_ascii_digit() {
            t[b] |= DIGIT;
        }
        b += 1;
    }
    t
};
/// A byte of a bare key: ASCII letter, digit, `_` or `-`.
const KEY: u8 = 1;
/// A byte allowed inside a `"…"` string of the subset: not the quote, not a backslash, nor an
/// ASCII control character other than tab (an escape is read by the `toml` crate, a control
/// character is an error there; a byte test suffices: the bytes of a multi-byte UTF-8 character
/// are all at least 0x80, and TOML forbids only ASCII controls).
const IN_BASIC: u8 = 2;
/// The same inside a `'…'` string: the quote is `'`.
const IN_LITERAL: u8 = 8;
/// A byte of an unquoted value: not a space, a tab or `#`.
const TOKEN: u8 = 4;
/// A space or a tab.
const SPACE: u8 = 16;
/// An ASCII digit.
const DIGIT: u8 = 32;

/// The number of bytes at the start of `b` in `class`.
fn run_of(b: &[u8], class: u8) -> usize {
    b.iter()
        .position(|&c| CLASS[usize::from(c)] & class == 0)
        .unwrap_or(b.len())
}

/// The length of the bare key at the start of `s` (0 when there is none).
fn bare_key_len(s: &str) -> usize {
    run_of(s.as_bytes(), KEY)
}

/// The section a header line (trimmed at the start, opening with `[`) opens.
fn header(t: &str) -> Option<Section> {
    let (inner, array) = match t.strip_prefix("[[") {
        Some(rest) => (rest, true),
        None => (&t[1..], false),
    };
    let inner = skip_ws(inner);
    let n = bare_key_len(inner);
    let (name, rest) = inner.split_at(n);
    let rest = skip_ws(rest);
    let rest = rest.strip_prefix(if array { "]]" } else { "]" })?;
    line_end(rest)?;
    match (name, array) {
        ("grid", false) => Some(Section::Grid),
        ("bus", true) => Some(Section::Bus),
        ("line", true) => Some(Section::Line),
        ("pfc", true) => Some(Section::Pfc),
        ("dcdc", true) => Some(Section::Dcdc),
        _ => None,
    }
}

/// A `key = value` line (trimmed at the start).
fn key_value(t: &str) -> Option<(&str, Scalar<'_>)> {
    let n = bare_key_len(t);
    if n == 0 {
        return None;
    }
    let (key, rest) = t.split_at(n);
    let rest = skip_ws(rest).strip_prefix('=')?;
    let (value, rest) = scalar(skip_ws(rest))?;
    line_end(rest)?;
    Some((key, value))
}

/// The scalar at the start of `s`, and what follows it.
fn scalar(s: &str) -> Option<(Scalar<'_>, &str)> {
    let first = *s.as_bytes().first()?;
    if first == b'"' || first == b'\'' {
        let body = &s[1..];
        // One scan for the closing quote: the first byte not of the string's class must be it.
        let end = run_of(body.as_bytes(), if first == b'"' { IN_BASIC } else { IN_LITERAL });
        if body.as_bytes().get(end) != Some(&first) {
            return None;
        }
        return Some((Scalar::Str(&body[..end]), &body[end + 1..]));
    }
    let n = run_of(s.as_bytes(), TOKEN);
    let (token, rest) = s.split_at(n);
    let value = match token {
        "true" => Scalar::Bool(true),
        "false" => Scalar::Bool(false),
        _ => number(token)?,
    };
    Some((value, rest))
}

/// The number of digits at the start of `b`.
fn digits(b: &[u8]) -> usize {
    run_of(b, DIGIT)
}

/// A decimal integer or float of the subset, converted as the `toml` crate converts it.
fn number(token: &str) -> Option<Scalar<'static>> {
    let b = token.as_bytes();
    let mut i = usize::from(matches!(b.first(), Some(b'+' | b'-')));
    let int = digits(&b[i..]);
    // No leading zero (`01` is not TOML), at least one digit.
    if int == 0 || (int > 1 && b[i] == b'0') {
        return None;
    }
    let int_start = i;
    i += int;
    let mut float = false;
    // The digits after the point, when there is one.
    let mut fraction = None;
    if b.get(i) == Some(&b'.') {
        let frac = digits(&b[i + 1..]);
        if frac == 0 {
            return None;
        }
        i += 1 + frac;
        float = true;
        fraction = Some(frac);
    }
    if let (Some(frac), true) = (fraction, i == b.len()) {
        // `±int.frac`, what a case file holds: most take the fast path.
        if let Some(x) = plain_decimal(&b[int_start..], frac) {
            return Some(Scalar::Float(if b[0] == b'-' { -x } else { x }));
        }
    }
    if matches!(b.get(i), Some(b'e' | b'E')) {
        i += 1;
        if matches!(b.get(i), Some(b'+' | b'-')) {
            i += 1;
        }
        let exp = digits(&b[i..]);
        if exp == 0 {
            return None;
        }
        i += exp;
        float = true;
    }
    if i != b.len() {
        return None;
    }
    if float {
        let x: f64 = token.parse().ok()?;
        x.is_finite().then_some(Scalar::Float(x))
    } else {
        token.parse().ok().map(Scalar::Int)
    }
}

/// The powers of ten that are exact doubles (5²² < 2⁵³).
const EXACT_POWERS_OF_TEN: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18,
    1e19, 1e20, 1e21, 1e22,
];

/// `digits.digits` (ASCII digits and one point, `frac` digits after it) as the nearest double,
/// when its digits read as an integer m are at most 2⁵³ and `frac` ≤ 22: m and 10^frac are
/// then exact doubles, and one division, correctly rounded, gives the double nearest
/// m / 10^frac (Clinger's fast path; the standard library's parser, correctly rounded too, gives
/// the same bits). `None` for any other number (the caller uses the standard parser).
fn plain_decimal(b: &[u8], frac: usize) -> Option<f64> {
    let scale = *EXACT_POWERS_OF_TEN.get(frac)?;
    let mut m: u64 = 0;
    for &c in b {
        if c != b'.' {
            m = m.checked_mul(10)?.checked_add(u64::from(c.wrapping_sub(b'0')))?;
        }
    }
    (m <= 1 << 53).then(|| m as f64 / scale)
}

/// Why a record did not deserialize; the details come from the `toml` crate's reading.
#[derive(Debug)]
struct NotFast;

impl std::fmt::Display for NotFast {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("not in the fast subset")
    }
}

impl std::error::Error for NotFast {}

impl de::Error for NotFast {
    fn custom<T: std::fmt::Display>(_: T) -> Self {
        NotFast
    }
}

/// One table's key-value pairs, in file order, as a serde map.
struct Table<'b, 'a>(&'b [(&'a str, Scalar<'a>)]);

impl<'a> Table<'_, 'a> {
    fn record<T: de::Deserialize<'a>>(self) -> Option<T> {
        T::deserialize(self).ok()
    }
}

impl<'de> Deserializer<'de> for Table<'_, 'de> {
    type Error = NotFast;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, NotFast> {
        visitor.visit_map(Entries {
            entries: self.0,
            next: 0,
        })
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf option unit unit_struct newtype_struct seq tuple
        tuple_struct map struct enum identifier ignored_any
    }
}

/// The map access over a table's pairs.
struct Entries<'b, 'a> {
    entries: &'b [(&'a str, Scalar<'a>)],
    next: usize,
}

impl<'de> MapAccess<'de> for Entries<'_, 'de> {
    type Error = NotFast;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, NotFast> {
        match self.entries.get(self.next) {
            Some((key, _)) => seed.deserialize(Value(Scalar::Str(key))).map(Some),
            None => Ok(None),
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, NotFast> {
        let (_, value) = self.entries.get(self.next).ok_or(NotFast)?;
        self.next += 1;
        seed.deserialize(Value(*value))
    }
}

/// One scalar as a serde value; an option is present (TOML has no null).
struct Value<'a>(Scalar<'a>);

impl<'de> Deserializer<'de> for Value<'de> {
    type Error = NotFast;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, NotFast> {
        match self.0 {
            Scalar::Str(s) => visitor.visit_borrowed_str(s),
            Scalar::Int(i) => visitor.visit_i64(i),
            Scalar::Float(x) => visitor.visit_f64(x),
            Scalar::Bool(b) => visitor.visit_bool(b),
        }
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, NotFast> {
        visitor.visit_some(self)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf unit unit_struct newtype_struct seq tuple
        tuple_struct map struct enum identifier ignored_any
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `lines` splits as `split_inclusive('\n')` with LF and CRLF ends stripped, and `find_lf`
    /// finds the first LF, at every position within and across the eight-byte words: on random
    /// texts of LF, CR, spaces, letters and a multi-byte character.
    #[test]
    fn lines_are_split_inclusive_without_their_ends() {
        let mut rng = crate::generate::SplitMix64::new(5);
        let alphabet = ["\n", "\r", " ", "a", "b", "é", "\r\n", "#"];
        for len in 0..200 {
            let text: String = (0..len)
                .map(|_| alphabet[(rng.uniform(0.0, 1.0) * alphabet.len() as f64) as usize % alphabet.len()])
                .collect();
            let expected: Vec<&str> = text
                .split_inclusive('\n')
                .map(|raw| {
                    raw.strip_suffix("\r\n")
                        .or_else(|| raw.strip_suffix('\n'))
                        .unwrap_or(raw)
                })
                .collect();
            assert_eq!(lines(&text).collect::<Vec<_>>(), expected, "{text:?}");
            for start in 0..text.len() {
                let b = &text.as_bytes()[start..];
                assert_eq!(
                    find_lf(b),
                    b.iter().position(|&c| c == b'\n'),
                    "{text:?} from {start}"
                );
            }
        }
    }

    /// The records of the `toml` crate, for comparison (`Debug` prints floats exactly).
    fn slow(text: &str) -> Option<String> {
        toml::from_str::<CaseFile>(text).ok().map(|c| format!("{c:?}"))
    }

    fn fast(text: &str) -> Option<String> {
        parse_records(text).map(|c| format!("{c:?}"))
    }

    /// The TOML files shipped in `data/`, with their text.
    fn shipped_toml() -> Vec<(std::path::PathBuf, String)> {
        let dir = std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/data")).unwrap();
        dir.map(|entry| entry.unwrap().path())
            .filter(|path| path.extension().and_then(|e| e.to_str()) == Some("toml"))
            .map(|path| {
                let text = std::fs::read_to_string(&path).unwrap();
                (path, text)
            })
            .collect()
    }

    /// Read in pieces (as a large file is, on several threads), a case gives the records of the
    /// one pass, whatever the number of pieces; a second `[grid]` in a later piece, or a piece
    /// outside the subset, sends the whole file to the `toml` crate.
    #[test]
    fn a_case_read_in_pieces_gives_the_records_of_one_pass() {
        let generated =
            crate::to_toml(&crate::generate(&crate::GenerateOptions::new(300, 2).with_pfcs(6)).unwrap());
        let mut texts: Vec<String> = shipped_toml()
            .into_iter()
            .map(|(_, t)| t)
            .filter(|t| !t.contains("\n[dynamics."))
            .collect();
        texts.push(generated.clone());
        let (mut split, mut read) = (0, 0);
        for text in &texts {
            // Scenario files and cases outside the subset are not read fast in one piece either.
            let Some(whole) = parse_in_pieces(text, 1, 1).map(|c| format!("{c:?}")) else {
                continue;
            };
            read += 1;
            let whole = Some(whole);
            for n in [2, 3, 7, 50] {
                split += usize::from(split_at_headers(text, n, 1).len() > 1);
                let pieces = parse_in_pieces(text, n, 1).map(|c| format!("{c:?}"));
                assert_eq!(pieces, whole, "{n} pieces");
            }
        }
        assert!(split > 3 && read > 3, "{split} split, {read} read");
        // Two [grid] tables far apart, and a line outside the subset near the end.
        let twice = format!("{generated}\n[grid]\nname = \"again\"\n");
        let odd = format!("{generated}\n[[bus]]\nid = \"x\\u0041\"\n");
        for text in [twice, odd] {
            for n in [1, 2, 5] {
                assert_eq!(parse_in_pieces(&text, n, 1).map(|_| ()), None, "{n} pieces");
            }
        }
    }

    /// Every case shipped in `data/` reads fast, to the records the `toml` crate reads.
    #[test]
    fn shipped_cases_read_fast_to_the_same_records() {
        let (mut n, mut aside) = (0, 0);
        for (path, text) in shipped_toml() {
            let Some(expected) = slow(&text) else {
                continue;
            };
            if text.contains("\n[dynamics.") {
                // `[dynamics.<kind>."ID"]` tables are not in the fast subset: it steps aside.
                assert_eq!(fast(&text), None, "{}", path.display());
                aside += 1;
                continue;
            }
            assert_eq!(fast(&text), Some(expected), "{}", path.display());
            n += 1;
        }
        assert!(
            n >= 3 && n + aside >= 5,
            "only {n} shipped cases read fast, {aside} stepped aside"
        );
    }

    /// Every shipped case as the writer writes it back reads fast, to the same records.
    #[test]
    fn written_cases_read_fast_to_the_same_records() {
        let (mut n, mut aside) = (0, 0);
        for (path, text) in shipped_toml() {
            let Ok(grid) = crate::io::toml::parse_case(&text, "case") else {
                continue;
            };
            let written = crate::io::toml::to_toml(&grid);
            let expected = slow(&written).unwrap();
            if written.contains("\n[dynamics.") {
                assert_eq!(fast(&written), None, "{}", path.display());
                aside += 1;
                continue;
            }
            assert_eq!(fast(&written), Some(expected), "{}", path.display());
            n += 1;
        }
        assert!(
            n >= 3 && n + aside >= 5,
            "only {n} shipped cases read fast, {aside} stepped aside"
        );
    }

    const HEAD: &str = "[grid]\nbase_power_mw = 100\nbase_voltage_kv = 320.0\nconfiguration = \"bipolar\"\n";

    #[test]
    fn plain_decimals_read_to_the_standard_parsers_bits() {
        let mut tokens: Vec<String> = [
            "0.0",
            "-0.0",
            "+0.0",
            "0.1",
            "-0.1",
            "1.0",
            "909.4",
            "-723.1",
            "0.07",
            "123456.789",
            "9007199254740992.0",
            "9007199254740993.0",
            "900719925474099.3",
            "18446744073709551615.0",
            "18446744073709551616.0",
            "0.0000000000000000000001",
            "0.00000000000000000000001",
            "1.7976931348623157",
            "4.9406564584124654",
            "0.30000000000000004",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        // Pseudo-random mantissas and point positions (a fixed LCG: the same tokens every run).
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        for _ in 0..20_000 {
            x = x
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let m = (x >> 11) % 10u64.pow(1 + (x % 17) as u32);
            let digits = m.to_string();
            let point = (x >> 7) as usize % (digits.len() + 22);
            let (int, frac) = if point < digits.len() {
                (
                    digits[..digits.len() - point].to_string(),
                    digits[digits.len() - point..].to_string(),
                )
            } else {
                (
                    "0".to_string(),
                    format!("{}{digits}", "0".repeat(point - digits.len())),
                )
            };
            let frac = if frac.is_empty() { "0".to_string() } else { frac };
            let sign = ["", "-", "+"][(x >> 3) as usize % 3];
            tokens.push(format!("{sign}{int}.{frac}"));
        }
        for t in &tokens {
            let expected: f64 = t.parse().unwrap();
            match number(t) {
                Some(Scalar::Float(v)) => assert_eq!(v.to_bits(), expected.to_bits(), "{t}"),
                other => panic!("{t}: {other:?}"),
            }
        }
    }

    /// Inputs at the edges of the subset: the fast path reads them as the `toml` crate does, or
    /// leaves them to it (`None`), and never accepts a file the `toml` crate rejects.
    #[test]
    fn the_fast_path_agrees_or_steps_aside() {
        let bodies = [
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1\n",
            "[[bus]]\nid = 'A'\ntype = \"slack\"\nv_pu = 1.0 # set\n",
            "[[bus]]\r\nid = \"A\"\r\ntype = \"slack\"\r\nv_pu = 1.0\r\n",
            "[[ bus ]]  # the slack\nid = \"A\"\ntype = \"slack\"\nv_pu = +1e0\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1E-0\nin_service = true\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 01.0\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1.\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = .5\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1_0.0\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = inf\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1e400\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = \"1\"\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1.0\nv_pu = 1.0\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pux = 1.0\n",
            "[[bus]]\nid = \"A\\u0042\"\ntype = \"slack\"\nv_pu = 1.0\n",
            "[[bus]]\nid = \"\"\"A\"\"\"\ntype = \"slack\"\nv_pu = 1.0\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1.0\r",
            "[[bus]]\nid = \"A\" x\ntype = \"slack\"\nv_pu = 1.0\n",
            "[[bus]]\nid = \"A\tB\"\ntype = \"slack\"\nv_pu = 1.0\n",
            "[bus]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1.0\n",
            "[[bus]]\nbus.id = \"A\"\ntype = \"slack\"\nv_pu = 1.0\n",
            "[grid]\nname = \"x\"\n[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1.0\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1.0\n[[line]]\nid = \"L\"\nfrom = \"A\"\nto = \"B\"\ncircuits = 2\nr_pu = 0.1\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1.0\n[[line]]\nid = \"L\"\nfrom = \"A\"\nto = \"B\"\ncircuits = 2.0\nr_pu = 0.1\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1.0\n[[line]]\nid = \"L\"\nfrom = \"A\"\nto = \"B\"\ncircuits = 99999999999999999999\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = -0\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1.0\n# é comment\n",
            "[[bus]]\nid = \"A\"\ntype = \"slack\"\nv_pu = 1979-05-27\n",
        ];
        let mut fast_count = 0;
        for body in bodies {
            let text = format!("{HEAD}{body}");
            let f = fast(&text);
            if f.is_some() {
                fast_count += 1;
                assert_eq!(f, slow(&text), "{text:?}");
            }
        }
        assert!(fast_count >= 8, "only {fast_count} read fast");
        // Top-level keys and a missing [grid] are left to the `toml` crate.
        assert_eq!(fast("x = 1\n[grid]\n"), None);
        assert_eq!(fast("[[bus]]\nid = \"A\"\ntype = \"p\"\n"), None);
    }
}
