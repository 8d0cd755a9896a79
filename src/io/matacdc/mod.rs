//! MATACDC 1.0 DC case files: import into a [`Grid`] and export from one.
//!
//! A MATACDC DC case is a MATLAB function file
//! (`function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = NAME`) that assigns three
//! scalars and the matrices `busdc`, `convdc` and `branchdc`. [`import`] reads that text (a small
//! parser of the MATLAB subset such files use: scalar and matrix assignments, `%` comments, `...`
//! continuations) and maps it onto hvdcflow's model; [`export`] writes the reverse.
//!
//! The per-unit mapping (docs/case-format.md, "From MATACDC"): MATACDC's power is
//! `pol · V · I` with the per-pole resistance `r` on `BASE_KVDC² / baseMVAdc`; hvdcflow's power is
//! `V · I` with the loop resistance on `V_base² / S_base`. With `S_base = baseMVAdc` and
//! `V_base = pol · BASE_KVDC` (pole to pole for `pol = 2`), a branch's `r_pu = r / pol`, and every
//! voltage in pu is the same number in both formulations.
//!
//! The parser never panics: every failure is a [`MatacdcError`] naming the file and line, and for a
//! bad value the matrix, its row and its column.

use std::collections::{HashMap, HashSet};
use std::fmt;
use std::path::{Path, PathBuf};

use crate::error::{esc, num, ValidationError};
use crate::io::read::{display_name, read_bytes, utf8, ReadError, MAX_FILE_BYTES as MAX_CASE_BYTES};
use crate::model::{Bus, BusIx, BusKind, DcdcMode, Grid, Line, PfcMode, Resistance};
use crate::units::{Bases, Configuration};

/// An error reading, mapping or writing a MATACDC case.
#[derive(Debug)]
pub enum MatacdcError {
    /// The file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is larger than [`MAX_CASE_BYTES`].
    TooLarge {
        /// The file.
        path: PathBuf,
    },
    /// The file is not UTF-8.
    Encoding {
        /// The file.
        file: String,
        /// Line of the first invalid byte.
        line: usize,
        /// Byte offset of the first invalid byte.
        offset: usize,
    },
    /// The text is not the MATLAB subset of a MATACDC case.
    Syntax {
        /// The file.
        file: String,
        /// The line, 1-based.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A required scalar or matrix is missing.
    Missing {
        /// The file.
        file: String,
        /// The variable's name.
        name: &'static str,
    },
    /// A matrix row has too few columns.
    TooFewColumns {
        /// The file.
        file: String,
        /// The line of the row.
        line: usize,
        /// `busdc`, `convdc` or `branchdc`.
        matrix: &'static str,
        /// The row, 1-based.
        row: usize,
        /// Columns found.
        found: usize,
        /// Columns required.
        required: usize,
    },
    /// A value that the mapping cannot accept.
    BadValue {
        /// The file.
        file: String,
        /// The line of the value.
        line: usize,
        /// The matrix, or `scalar` for `baseMVAac` and the like.
        matrix: &'static str,
        /// The row, 1-based (0 for a scalar).
        row: usize,
        /// The column, 1-based (0 for a scalar).
        column: usize,
        /// The column's (or scalar's) name.
        name: &'static str,
        /// The value.
        value: f64,
        /// What it must be.
        requirement: String,
    },
    /// The mapped grid is not valid (for example a DC island without a slack or droop bus).
    Invalid {
        /// The file.
        file: String,
        /// The validation error.
        source: ValidationError,
    },
    /// The grid cannot be written as a MATACDC case with the chosen options.
    Export {
        /// What cannot be written.
        message: String,
    },
}

impl fmt::Display for MatacdcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MatacdcError::Io { path, source } => write!(
                f,
                "{}: cannot read the file: {}",
                esc(&path.display().to_string()),
                esc(&source.to_string())
            ),
            MatacdcError::TooLarge { path } => write!(
                f,
                "{}: the file is larger than {MAX_CASE_BYTES} bytes",
                esc(&path.display().to_string())
            ),
            MatacdcError::Encoding { file, line, offset } => write!(
                f,
                "{}:{line}: the file is not UTF-8 (first invalid byte at offset {offset})",
                esc(file)
            ),
            MatacdcError::Syntax { file, line, message } => {
                write!(f, "{}:{line}: {message}", esc(file))
            }
            MatacdcError::Missing { file, name } => {
                write!(f, "{}: the case does not assign `{name}`", esc(file))
            }
            MatacdcError::TooFewColumns {
                file,
                line,
                matrix,
                row,
                found,
                required,
            } => write!(
                f,
                "{}:{line}: {matrix} row {row} has {found} columns, at least {required} are required",
                esc(file)
            ),
            MatacdcError::BadValue {
                file,
                line,
                matrix,
                row,
                column,
                name,
                value,
                requirement,
            } => {
                if *row == 0 {
                    write!(f, "{}:{line}: {name} = {}: {requirement}", esc(file), num(*value))
                } else {
                    write!(
                        f,
                        "{}:{line}: {matrix} row {row}, column {column} ({name}) = {}: {requirement}",
                        esc(file),
                        num(*value)
                    )
                }
            }
            MatacdcError::Invalid { file, source } => write!(f, "{}: {source}", esc(file)),
            MatacdcError::Export { message } => write!(f, "{message}"),
        }
    }
}

impl std::error::Error for MatacdcError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            MatacdcError::Io { source, .. } => Some(source),
            MatacdcError::Invalid { source, .. } => Some(source),
            _ => None,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Lexer and parser of the MATLAB subset.
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Num(f64),
    Eq,
    LBracket,
    RBracket,
    Semi,
    Comma,
    Newline,
    Other(char),
}

/// Splits `text` into tokens with their line numbers. `%` starts a comment to the end of the
/// line; `...` continues the line (the rest of the line is a comment, the line end is dropped).
fn lex(text: &str, file: &str) -> Result<Vec<(Tok, usize)>, MatacdcError> {
    let mut toks = Vec::new();
    let chars: Vec<char> = text.chars().collect();
    let mut i = 0;
    let mut line = 1;
    let syntax = |line: usize, message: String| MatacdcError::Syntax {
        file: file.to_string(),
        line,
        message,
    };
    let skip_to_eol = |i: &mut usize| {
        while *i < chars.len() && chars[*i] != '\n' {
            *i += 1;
        }
    };
    while i < chars.len() {
        let c = chars[i];
        match c {
            '\n' => {
                toks.push((Tok::Newline, line));
                line += 1;
                i += 1;
            }
            ' ' | '\t' | '\r' => i += 1,
            '%' | '#' => skip_to_eol(&mut i),
            '.' if chars.get(i + 1) == Some(&'.') && chars.get(i + 2) == Some(&'.') => {
                skip_to_eol(&mut i);
                // The line end is part of the continuation.
                if i < chars.len() {
                    i += 1;
                    line += 1;
                }
            }
            '=' => {
                toks.push((Tok::Eq, line));
                i += 1;
            }
            '[' => {
                toks.push((Tok::LBracket, line));
                i += 1;
            }
            ']' => {
                toks.push((Tok::RBracket, line));
                i += 1;
            }
            ';' => {
                toks.push((Tok::Semi, line));
                i += 1;
            }
            ',' => {
                toks.push((Tok::Comma, line));
                i += 1;
            }
            c if c.is_ascii_alphabetic() || c == '_' => {
                let start = i;
                while i < chars.len()
                    && (chars[i].is_ascii_alphanumeric() || chars[i] == '_' || chars[i] == '.')
                {
                    i += 1;
                }
                toks.push((Tok::Ident(chars[start..i].iter().collect()), line));
            }
            c if c.is_ascii_digit() || c == '.' || c == '-' || c == '+' => {
                let start = i;
                if c == '-' || c == '+' {
                    let next = chars.get(i + 1).copied();
                    let after = chars.get(i + 2).copied();
                    let starts_number = matches!(next, Some(d) if d.is_ascii_digit())
                        || (next == Some('.') && matches!(after, Some(d) if d.is_ascii_digit()));
                    if !starts_number {
                        return Err(syntax(
                            line,
                            format!(
                                "`{}` is not followed by a number (arithmetic is not supported)",
                                c
                            ),
                        ));
                    }
                    // `1-2` would be arithmetic in MATLAB: a sign must follow a separator.
                    if matches!(toks.last(), Some((Tok::Num(_), _)) | Some((Tok::Ident(_), _)))
                        && i > 0
                        && !matches!(chars[i - 1], ' ' | '\t' | ',' | '[' | ';')
                    {
                        return Err(syntax(
                            line,
                            format!("`{c}` between two values: arithmetic is not supported"),
                        ));
                    }
                    i += 1;
                }
                let mut digits = 0;
                while i < chars.len() && chars[i].is_ascii_digit() {
                    i += 1;
                    digits += 1;
                }
                if i < chars.len() && chars[i] == '.' {
                    i += 1;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                        digits += 1;
                    }
                }
                if digits > 0 && i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                    let mut j = i + 1;
                    if j < chars.len() && (chars[j] == '-' || chars[j] == '+') {
                        j += 1;
                    }
                    let exp_start = j;
                    while j < chars.len() && chars[j].is_ascii_digit() {
                        j += 1;
                    }
                    if j == exp_start {
                        let shown: String = chars[start..j.min(chars.len())].iter().collect();
                        return Err(syntax(line, format!("`{}` is not a number", esc(&shown))));
                    }
                    i = j;
                }
                let text: String = chars[start..i].iter().collect();
                if digits == 0 {
                    return Err(syntax(line, format!("`{}` is not a number", esc(&text))));
                }
                if i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '_' || chars[i] == '.')
                {
                    let end = (i + 1).min(chars.len());
                    let shown: String = chars[start..end].iter().collect();
                    return Err(syntax(line, format!("`{}` is not a number", esc(&shown))));
                }
                let value: f64 = text
                    .parse()
                    .map_err(|_| syntax(line, format!("`{}` is not a number", esc(&text))))?;
                if !value.is_finite() {
                    return Err(syntax(
                        line,
                        format!("`{}` overflows (numbers must be finite)", esc(&text)),
                    ));
                }
                toks.push((Tok::Num(value), line));
            }
            c => {
                toks.push((Tok::Other(c), line));
                i += 1;
            }
        }
    }
    Ok(toks)
}

/// A parsed matrix: rows of (value, line) cells; the line of each row's first cell.
#[derive(Debug, Default)]
struct Matrix {
    rows: Vec<Vec<(f64, usize)>>,
    /// The line of the assignment, for a matrix without rows.
    line: usize,
}

/// What the file assigns.
#[derive(Debug, Default)]
struct Parsed {
    name: String,
    scalars: HashMap<String, (f64, usize)>,
    matrices: HashMap<String, Matrix>,
    ignored: Vec<String>,
}

fn parse(text: &str, file: &str) -> Result<Parsed, MatacdcError> {
    let toks = lex(text, file)?;
    let syntax = |line: usize, message: String| MatacdcError::Syntax {
        file: file.to_string(),
        line,
        message,
    };
    let shown = |t: &Tok| match t {
        Tok::Ident(s) => format!("`{}`", esc(s)),
        Tok::Num(x) => format!("the number {}", num(*x)),
        Tok::Eq => "`=`".into(),
        Tok::LBracket => "`[`".into(),
        Tok::RBracket => "`]`".into(),
        Tok::Semi => "`;`".into(),
        Tok::Comma => "`,`".into(),
        Tok::Newline => "the end of the line".into(),
        Tok::Other(c) => format!("`{}`", esc(&c.to_string())),
    };
    let mut out = Parsed::default();
    let mut i = 0;
    let last_line = toks.last().map_or(1, |t| t.1);
    while i < toks.len() {
        let (tok, line) = &toks[i];
        match tok {
            Tok::Newline | Tok::Semi | Tok::Comma => i += 1,
            Tok::Ident(word) if word == "function" => {
                // function [outs] = NAME, or function NAME: the name is the last identifier.
                i += 1;
                let mut name = None;
                while i < toks.len() && toks[i].0 != Tok::Newline {
                    if let Tok::Ident(s) = &toks[i].0 {
                        name = Some(s.clone());
                    }
                    i += 1;
                }
                out.name = name.unwrap_or_default();
            }
            Tok::Ident(word) if word == "end" || word == "return" => i += 1,
            Tok::Ident(word) => {
                let name = word.clone();
                let line = *line;
                i += 1;
                if toks.get(i).map(|t| &t.0) != Some(&Tok::Eq) {
                    let what = toks
                        .get(i)
                        .map_or("the end of the file".to_string(), |t| shown(&t.0));
                    return Err(syntax(
                        line,
                        format!("expected `=` after `{}`, found {what}", esc(&name)),
                    ));
                }
                i += 1;
                match toks.get(i) {
                    Some((Tok::Num(x), l)) => {
                        let (x, l) = (*x, *l);
                        i += 1;
                        match toks.get(i).map(|t| &t.0) {
                            None | Some(Tok::Semi) | Some(Tok::Newline) | Some(Tok::Comma) => {}
                            Some(t) => {
                                return Err(syntax(
                                    l,
                                    format!(
                                        "expected `;` or a line end after `{} = {}`, found {}",
                                        esc(&name),
                                        num(x),
                                        shown(t)
                                    ),
                                ))
                            }
                        }
                        if out.scalars.insert(name.clone(), (x, l)).is_some()
                            || out.matrices.contains_key(&name)
                        {
                            return Err(syntax(l, format!("`{}` is assigned twice", esc(&name))));
                        }
                    }
                    Some((Tok::LBracket, l)) => {
                        let mut m = Matrix {
                            rows: Vec::new(),
                            line: *l,
                        };
                        i += 1;
                        let mut row: Vec<(f64, usize)> = Vec::new();
                        loop {
                            let Some((t, l)) = toks.get(i) else {
                                return Err(syntax(
                                    last_line,
                                    format!("the matrix `{}` is not closed with `]`", esc(&name)),
                                ));
                            };
                            match t {
                                Tok::Num(x) => row.push((*x, *l)),
                                Tok::Comma => {}
                                Tok::Semi | Tok::Newline => {
                                    if !row.is_empty() {
                                        m.rows.push(std::mem::take(&mut row));
                                    }
                                }
                                Tok::RBracket => {
                                    if !row.is_empty() {
                                        m.rows.push(std::mem::take(&mut row));
                                    }
                                    i += 1;
                                    break;
                                }
                                Tok::Ident(s) => {
                                    let lower = s.to_ascii_lowercase();
                                    let why = if lower == "inf" || lower == "nan" {
                                        "Inf and NaN are not accepted (every value must be finite)"
                                    } else {
                                        "only numbers are accepted in a matrix"
                                    };
                                    return Err(syntax(
                                        *l,
                                        format!(
                                            "matrix `{}` row {}, column {}: `{}`: {why}",
                                            esc(&name),
                                            m.rows.len() + 1,
                                            row.len() + 1,
                                            esc(s)
                                        ),
                                    ));
                                }
                                t => {
                                    return Err(syntax(
                                        *l,
                                        format!(
                                            "matrix `{}` row {}, column {}: unexpected {}",
                                            esc(&name),
                                            m.rows.len() + 1,
                                            row.len() + 1,
                                            shown(t)
                                        ),
                                    ))
                                }
                            }
                            i += 1;
                        }
                        if let Some(first) = m.rows.first() {
                            let width = first.len();
                            if let Some((k, r)) = m.rows.iter().enumerate().find(|(_, r)| r.len() != width) {
                                return Err(syntax(
                                    r[0].1,
                                    format!(
                                        "matrix `{}` row {} has {} columns, row 1 has {width} (every row needs the same number)",
                                        esc(&name),
                                        k + 1,
                                        r.len()
                                    ),
                                ));
                            }
                        }
                        if out.matrices.contains_key(&name) || out.scalars.contains_key(&name) {
                            return Err(syntax(m.line, format!("`{}` is assigned twice", esc(&name))));
                        }
                        out.matrices.insert(name.clone(), m);
                    }
                    Some((t, l)) => {
                        return Err(syntax(
                            *l,
                            format!(
                                "`{} =` must be followed by a number or a matrix `[...]`, found {}",
                                esc(&name),
                                shown(t)
                            ),
                        ))
                    }
                    None => {
                        return Err(syntax(
                            line,
                            format!("`{} =` is not followed by a value", esc(&name)),
                        ))
                    }
                }
                if !matches!(
                    name.as_str(),
                    "baseMVAac" | "baseMVAdc" | "pol" | "busdc" | "convdc" | "branchdc"
                ) {
                    out.ignored.push(name);
                }
            }
            t => {
                return Err(syntax(
                    *line,
                    format!(
                        "expected an assignment such as `busdc = [...]`, found {}",
                        shown(t)
                    ),
                ))
            }
        }
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Import.
// ---------------------------------------------------------------------------------------------

/// Options of [`import`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ImportOptions {
    /// Apply MATACDC's converter loss model `P_loss = a + b·I + c·I²` to constant-P converters
    /// at their AC set-point (default: neglect converter losses, DC power = −P_g).
    pub converter_losses: bool,
}

/// The result of [`import`]: the grid and what the mapping estimated or dropped.
#[derive(Debug, Clone)]
pub struct Import {
    /// The grid.
    pub grid: Grid,
    /// One line per estimate or dropped datum.
    pub warnings: Vec<String>,
}

const BUSDC_NAMES: [&str; 9] = [
    "BUSDC_I",
    "BUSAC_I",
    "GRIDDC",
    "PDC",
    "VDC",
    "BASE_KVDC",
    "VDCMAX",
    "VDCMIN",
    "CDC",
];
const CONVDC_NAMES: [&str; 24] = [
    "CONV_BUS",
    "CONVTYPE_DC",
    "CONVTYPE_AC",
    "P_g",
    "Q_g",
    "Vtar",
    "rtf",
    "xtf",
    "bf",
    "rc",
    "xc",
    "basekVac",
    "Vmmax",
    "Vmmin",
    "Imax",
    "status",
    "LossA",
    "LossB",
    "LossCrec",
    "LossCinv",
    "DROOP",
    "PDCSET",
    "VDCSET",
    "DVDCSET",
];
const BRANCHDC_NAMES: [&str; 9] = [
    "F_BUSDC", "T_BUSDC", "r", "l", "c", "rateA", "rateB", "rateC", "status",
];

/// One cell of a matrix, with what is needed to report it.
struct Cell<'a> {
    file: &'a str,
    matrix: &'static str,
    names: &'static [&'static str],
    row: usize,
    cells: &'a [(f64, usize)],
}

impl Cell<'_> {
    fn get(&self, col: usize) -> f64 {
        self.cells[col - 1].0
    }
    fn err(&self, col: usize, requirement: impl Into<String>) -> MatacdcError {
        MatacdcError::BadValue {
            file: self.file.to_string(),
            line: self.cells[col - 1].1,
            matrix: self.matrix,
            row: self.row,
            column: col,
            name: self.names.get(col - 1).copied().unwrap_or("output"),
            value: self.cells[col - 1].0,
            requirement: requirement.into(),
        }
    }
    /// A bus number: a positive whole number.
    fn bus_number(&self, col: usize) -> Result<u64, MatacdcError> {
        let x = self.get(col);
        if (1.0..=9.007_199_254_740_992e15).contains(&x) && x.fract() == 0.0 {
            Ok(x as u64)
        } else {
            Err(self.err(col, "must be a positive whole number (a bus number)"))
        }
    }
    fn positive(&self, col: usize) -> Result<f64, MatacdcError> {
        let x = self.get(col);
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(col, "must be positive"))
        }
    }
    fn status(&self, col: usize) -> Result<bool, MatacdcError> {
        match self.get(col) {
            1.0 => Ok(true),
            0.0 => Ok(false),
            _ => Err(self.err(col, "must be 1 (in service) or 0 (out of service)")),
        }
    }
}

fn rows_of<'a>(
    parsed: &'a Parsed,
    file: &'a str,
    matrix: &'static str,
    names: &'static [&'static str],
    required: usize,
) -> Result<Vec<Cell<'a>>, MatacdcError> {
    let m = parsed.matrices.get(matrix).ok_or(MatacdcError::Missing {
        file: file.to_string(),
        name: matrix,
    })?;
    m.rows
        .iter()
        .enumerate()
        .map(|(k, r)| {
            if r.len() < required {
                Err(MatacdcError::TooFewColumns {
                    file: file.to_string(),
                    line: r[0].1,
                    matrix,
                    row: k + 1,
                    found: r.len(),
                    required,
                })
            } else {
                Ok(Cell {
                    file,
                    matrix,
                    names,
                    row: k + 1,
                    cells: r,
                })
            }
        })
        .collect()
}

fn scalar(parsed: &Parsed, file: &str, name: &'static str) -> Result<(f64, usize), MatacdcError> {
    parsed.scalars.get(name).copied().ok_or(MatacdcError::Missing {
        file: file.to_string(),
        name,
    })
}

/// Reads a MATACDC DC case from `text` (`file` names it in messages) and maps it onto a [`Grid`].
///
/// ```
/// use hvdcflow::io::matacdc::{import, ImportOptions};
/// let text = "function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = link
/// baseMVAac = 100; baseMVAdc = 100; pol = 2;
/// busdc = [ 1 1 1 0 1.0 320 1.1 0.9 0;
///           2 2 1 0 1.0 320 1.1 0.9 0 ];
/// convdc = [ 1 2 1 0 0 1 0 0.1 0 0 0.1 345 1.1 0.9 1.1 1 0 0 0 0;
///            2 1 1 -50 0 1 0 0.1 0 0 0.1 345 1.1 0.9 1.1 1 0 0 0 0 ];
/// branchdc = [ 1 2 0.05 0 0 100 100 100 1 ];";
/// let imported = import(text, "link.m", &ImportOptions::default())?;
/// let grid = &imported.grid;
/// assert_eq!(grid.buses()[1].id, "2");
/// assert_eq!(grid.buses()[0].base_voltage_kv, Some(640.0));
/// # Ok::<(), hvdcflow::io::matacdc::MatacdcError>(())
/// ```
pub fn import(text: &str, file: &str, options: &ImportOptions) -> Result<Import, MatacdcError> {
    let parsed = parse(text, file)?;
    let mut warnings = Vec::new();
    let bad_scalar =
        |name: &'static str, (value, line): (f64, usize), requirement: &str| MatacdcError::BadValue {
            file: file.to_string(),
            line,
            matrix: "scalar",
            row: 0,
            column: 0,
            name,
            value,
            requirement: requirement.to_string(),
        };
    let mva_ac = scalar(&parsed, file, "baseMVAac")?;
    let mva_dc = scalar(&parsed, file, "baseMVAdc")?;
    let pol_s = scalar(&parsed, file, "pol")?;
    for (name, s) in [("baseMVAac", mva_ac), ("baseMVAdc", mva_dc)] {
        if s.0 <= 0.0 {
            return Err(bad_scalar(name, s, "must be positive"));
        }
    }
    let pol = match pol_s.0 {
        1.0 => 1.0,
        2.0 => 2.0,
        _ => return Err(bad_scalar("pol", pol_s, "must be 1 (monopole) or 2 (bipole)")),
    };
    let (mva_ac, mva_dc) = (mva_ac.0, mva_dc.0);
    let configuration = if pol == 2.0 {
        Configuration::Bipolar
    } else {
        Configuration::AsymmetricMonopole
    };
    if !parsed.ignored.is_empty() {
        warnings.push(format!(
            "ignored assignments not part of a MATACDC DC case: {}",
            parsed
                .ignored
                .iter()
                .map(|s| esc(s))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }

    let busdc = rows_of(&parsed, file, "busdc", &BUSDC_NAMES, 9)?;
    let convdc = rows_of(&parsed, file, "convdc", &CONVDC_NAMES, 20)?;
    let branchdc = rows_of(&parsed, file, "branchdc", &BRANCHDC_NAMES, 9)?;
    if busdc.is_empty() {
        return Err(MatacdcError::Syntax {
            file: file.to_string(),
            line: parsed.matrices.get("busdc").map_or(1, |m| m.line),
            message: "busdc has no rows: a case needs at least one DC bus".into(),
        });
    }

    // Buses: number → (index, base kV loop, PDC).
    let mut number_ix: HashMap<u64, usize> = HashMap::new();
    let mut buses: Vec<Bus> = Vec::with_capacity(busdc.len());
    let mut pdc: Vec<f64> = Vec::with_capacity(busdc.len());
    let mut vdc: Vec<f64> = Vec::with_capacity(busdc.len());
    let mut base_kv: Vec<f64> = Vec::with_capacity(busdc.len());
    for row in &busdc {
        let n = row.bus_number(1)?;
        if number_ix.insert(n, buses.len()).is_some() {
            return Err(row.err(1, "is a bus number used by an earlier row"));
        }
        let base = row.positive(6)?;
        let v = row.positive(5)?;
        buses.push(Bus {
            v_min_pu: None,
            v_max_pu: None,
            id: n.to_string(),
            kind: BusKind::P { p_mw: 0.0 },
            base_voltage_kv: Some(pol * base),
            in_service: true,
        });
        pdc.push(row.get(4));
        vdc.push(v);
        base_kv.push(pol * base);
    }
    // Converters.
    let mut has_conv = vec![false; buses.len()];
    let mut kinds: Vec<Option<BusKind>> = vec![None; buses.len()];
    let mut any_const_p = false;
    let mut loss_total = 0.0;
    for row in &convdc {
        let n = row.bus_number(1)?;
        let Some(&b) = number_ix.get(&n) else {
            return Err(row.err(1, "is not a bus number of busdc"));
        };
        if std::mem::replace(&mut has_conv[b], true) {
            return Err(row.err(1, "has a second converter (one converter per DC bus)"));
        }
        let t = row.get(2);
        if !(t == 1.0 || t == 2.0 || t == 3.0) {
            return Err(row.err(2, "must be 1 (constant P), 2 (DC slack) or 3 (droop)"));
        }
        if !row.status(16)? {
            warnings.push(format!(
                "convdc row {}: the converter at bus {n} is out of service (status 0): bus {n} keeps only its busdc PDC",
                row.row
            ));
            continue;
        }
        let kind = if t == 2.0 {
            BusKind::Slack { v_pu: vdc[b] }
        } else if t == 1.0 {
            any_const_p = true;
            let p_g = row.get(4);
            let mut p = -p_g;
            if options.converter_losses {
                let q_g = row.get(5);
                let vtar = row.positive(6)?;
                let kv_ac = row.positive(12)?;
                // I in kA from the AC-side apparent power at the target voltage.
                let i_ka = (p_g * p_g + q_g * q_g).sqrt() / (3f64.sqrt() * vtar * kv_ac);
                let c = if p_g < 0.0 { row.get(19) } else { row.get(20) };
                let loss = row.get(17) + row.get(18) * i_ka + c * i_ka * i_ka;
                if !loss.is_finite() {
                    return Err(row.err(17, "gives a loss that is not a finite number"));
                }
                loss_total += loss;
                p -= loss;
            }
            BusKind::P { p_mw: p }
        } else {
            if row.cells.len() < 23 {
                return Err(MatacdcError::TooFewColumns {
                    file: file.to_string(),
                    line: row.cells[0].1,
                    matrix: "convdc",
                    row: row.row,
                    found: row.cells.len(),
                    required: 23,
                });
            }
            let droop = row.positive(21)?;
            let deadband = if row.cells.len() >= 24 { row.get(24) } else { 0.0 };
            if deadband < 0.0 {
                return Err(row.err(24, "must not be negative"));
            }
            let v_set = row.positive(23)?;
            BusKind::Droop {
                v_set_pu: v_set,
                // PDCSET is power taken out of the DC grid; PDC adds at the same bus below.
                p_set_mw: -row.get(22),
                // MATACDC: P_MW = -PDCSET - (V - V_ref) / DROOP, DROOP in pu voltage per MW.
                droop_pu: droop * mva_dc,
                deadband_pu: deadband,
            }
        };
        kinds[b] = Some(kind);
    }
    for (b, bus) in buses.iter_mut().enumerate() {
        let load = pdc[b];
        bus.kind = match kinds[b].take() {
            None => BusKind::P { p_mw: 0.0 - load },
            Some(BusKind::P { p_mw }) => BusKind::P { p_mw: p_mw - load },
            Some(BusKind::Droop {
                v_set_pu,
                p_set_mw,
                droop_pu,
                deadband_pu,
            }) => BusKind::Droop {
                v_set_pu,
                p_set_mw: p_set_mw - load,
                droop_pu,
                deadband_pu,
            },
            Some(slack) => slack,
        };
    }
    if any_const_p {
        warnings.push(if options.converter_losses {
            format!(
                "converter losses: MATACDC's P_loss = LossA + LossB·I + LossC·I² (MW, kV, Ω) applied at each constant-P converter's AC set-point, I = sqrt(P_g² + Q_g²) / (√3 · Vtar · basekVac) kA (the AC voltage approximated by Vtar), LossCrec for rectifiers (P_g < 0) and LossCinv for inverters; DC power = −P_g − P_loss; {} MW in all",
                num(loss_total)
            )
        } else {
            "converter losses neglected: the DC power of a constant-P converter is −P_g (use the converter-losses option for MATACDC's loss model at the AC set-point)".to_string()
        });
    }

    // Branches.
    let mut lines: Vec<Line> = Vec::with_capacity(branchdc.len());
    let mut seen: HashMap<(u64, u64), usize> = HashMap::new();
    let mut ids: HashSet<String> = HashSet::new();
    for row in &branchdc {
        let f = row.bus_number(1)?;
        let t = row.bus_number(2)?;
        let (Some(&fb), Some(&tb)) = (number_ix.get(&f), number_ix.get(&t)) else {
            let col = if number_ix.contains_key(&f) { 2 } else { 1 };
            return Err(row.err(col, "is not a bus number of busdc"));
        };
        if f == t {
            return Err(row.err(2, "is the branch's from bus too"));
        }
        if base_kv[fb] != base_kv[tb] {
            return Err(row.err(
                2,
                format!(
                    "joins buses of different BASE_KVDC ({} kV and {} kV)",
                    num(base_kv[fb] / pol),
                    num(base_kv[tb] / pol)
                ),
            ));
        }
        let r = row.positive(3)?;
        let rate = row.get(6);
        if rate < 0.0 {
            return Err(row.err(6, "must not be negative (0: unrated)"));
        }
        let in_service = row.status(9)?;
        let count = seen.entry((f, t)).or_insert(0);
        *count += 1;
        let mut id = if *count == 1 {
            format!("{f}-{t}")
        } else {
            format!("{f}-{t}#{count}")
        };
        while !ids.insert(id.clone()) {
            id.push('\'');
        }
        lines.push(Line {
            rating_mw: None,
            id,
            from: f.to_string(),
            to: t.to_string(),
            kind: None,
            resistance: Resistance::PerUnit { r_pu: r / pol },
            length_km: None,
            circuits: 1,
            rated_current_ka: (rate > 0.0).then(|| rate / base_kv[fb]),
            g_us_per_km: 0.0,
            in_service,
        });
    }

    // Columns the model cannot use: one warning naming them.
    let present = |rows: &[Cell], col: usize| rows.iter().any(|r| r.cells.len() >= col);
    let mut dropped = vec![
        "busdc BUSAC_I (2), GRIDDC (3: the DC grids follow from the branches), VDC (5) of buses that are not DC slacks (initial values), VDCMAX, VDCMIN, CDC (7–9)".to_string(),
    ];
    if busdc.iter().any(|r| r.cells.len() > 9) {
        dropped.push("busdc columns 10 and above".into());
    }
    if !convdc.is_empty() {
        let mut c = "convdc CONVTYPE_AC (3), ".to_string();
        if options.converter_losses {
            c.push_str("rtf, xtf, bf, rc, xc (7–11), Vmmax, Vmmin, Imax (13–15); P_g, Q_g, Vtar, basekVac and the losses of slack and droop converters");
        } else {
            c.push_str("Q_g, Vtar, rtf, xtf, bf, rc, xc, basekVac, Vmmax, Vmmin, Imax (5–15), LossA, LossB, LossCrec, LossCinv (17–20); P_g of slack and droop converters");
        }
        if present(&convdc, 21) {
            c.push_str(
                "; DROOP, PDCSET, VDCSET, DVDCSET (21–24) of converters that are not droop converters",
            );
        }
        if present(&convdc, 25) {
            c.push_str("; columns 25 and above (outputs)");
        }
        dropped.push(c);
    }
    if !branchdc.is_empty() {
        let mut c = "branchdc l, c (4–5), rateB, rateC (7–8)".to_string();
        if present(&branchdc, 10) {
            c.push_str(", columns 10 and above (outputs)");
        }
        dropped.push(c);
    }
    warnings.push(format!(
        "not used by the DC power flow and dropped: {}",
        dropped.join("; ")
    ));
    if pdc
        .iter()
        .zip(&buses)
        .any(|(&p, b)| p != 0.0 && matches!(b.kind, BusKind::Slack { .. }))
    {
        warnings.push(
            "the busdc PDC of a DC slack bus is part of the slack's net injection in the results".into(),
        );
    }

    let bases = Bases {
        power_mw: mva_dc,
        voltage_kv: base_kv[0],
        configuration,
    };
    if mva_ac != mva_dc && convdc.iter().any(|r| r.get(2) == 3.0) {
        warnings.push(format!(
            "baseMVAac ({}) differs from baseMVAdc ({}): hvdcflow's per unit is on baseMVAdc, so a droop constant is DROOP · baseMVAdc (the same MW characteristic)",
            num(mva_ac),
            num(mva_dc)
        ));
    }
    let grid =
        Grid::with_dcdcs(parsed.name, bases, buses, lines, Vec::new(), Vec::new()).map_err(|source| {
            MatacdcError::Invalid {
                file: file.to_string(),
                source,
            }
        })?;
    Ok(Import { grid, warnings })
}

/// Reads the MATACDC case at `path` (`-`: standard input; at most [`MAX_CASE_BYTES`], UTF-8) and
/// [`import`]s it.
pub fn load_matacdc(path: impl AsRef<Path>, options: &ImportOptions) -> Result<Import, MatacdcError> {
    let path = path.as_ref();
    let name = display_name(path);
    let bytes = read_bytes(path).map_err(|e| match e {
        ReadError::Io(source) => MatacdcError::Io {
            path: std::path::PathBuf::from(&name),
            source,
        },
        ReadError::TooLarge => MatacdcError::TooLarge {
            path: std::path::PathBuf::from(&name),
        },
    })?;
    let text = utf8(bytes).map_err(|e| MatacdcError::Encoding {
        file: name.clone(),
        line: e.line,
        offset: e.offset,
    })?;
    import(&text, &name, options)
}

// ---------------------------------------------------------------------------------------------
// Export.
// ---------------------------------------------------------------------------------------------

/// What [`export`] does with a PFC, which MATACDC cannot represent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum PfcExport {
    /// Export the PFC as blocked (`n_H = 0`): its output bus and its input bus become one MATACDC
    /// bus, the lines of the output bus attached to the input bus. A DC/DC converter in fixed mode
    /// with ratio 1 between buses of one base is merged the same way.
    Blocked,
    /// Refuse a grid with an in-service PFC or DC/DC converter (an error).
    #[default]
    Refuse,
}

/// Options of [`export`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ExportOptions {
    /// PFCs and DC/DC converters.
    pub pfc: PfcExport,
}

/// The result of [`export`].
#[derive(Debug, Clone)]
pub struct Export {
    /// The MATACDC case (a MATLAB function file).
    pub text: String,
    /// What the export changed or dropped.
    pub warnings: Vec<String>,
    /// The MATACDC bus number of every bus in service, in case order (a merged bus has its
    /// group's number).
    pub bus_numbers: Vec<(String, u64)>,
}

/// A MATLAB number that reads back to the same `f64`.
fn m_num(x: f64) -> String {
    let x = if x == 0.0 { 0.0 } else { x };
    format!("{x:?}")
}

/// A positive whole number written canonically (no sign, no leading zero), below 2^53.
fn as_number(id: &str) -> Option<u64> {
    let n: u64 = id.parse().ok()?;
    ((1..=(1u64 << 53)).contains(&n) && n.to_string() == id).then_some(n)
}

/// Writes `grid` as a MATACDC DC case. P buses are written as `busdc` PDC (no converter), slack
/// and droop buses as converters of type 2 and 3 whose AC-side columns are placeholders; every
/// line as one branch with `r = pol · r_pu` (its loop resistance in pu on its bus's base).
/// The function name is the case name with every character that MATLAB does not allow in a name
/// replaced by `_` (and `case_` in front unless it starts with a letter).
pub fn export(grid: &Grid, options: &ExportOptions) -> Result<Export, MatacdcError> {
    let mut warnings = Vec::new();
    let bases = grid.bases();
    let pol = match bases.configuration {
        Configuration::AsymmetricMonopole => 1.0,
        Configuration::Bipolar | Configuration::SymmetricMonopole => 2.0,
    };
    let buses = grid.buses();
    let n = buses.len();
    // Groups of buses merged by blocked PFCs and unit-ratio DC/DCs.
    let mut rep: Vec<usize> = (0..n).collect();
    fn find(rep: &mut [usize], mut a: usize) -> usize {
        while rep[a] != a {
            rep[a] = rep[rep[a]];
            a = rep[a];
        }
        a
    }
    let mut merges: Vec<(usize, usize)> = Vec::new();
    for (k, p) in grid.pfc_ixs().zip(grid.pfcs()) {
        if !grid.pfc_active(k) {
            warnings.push(format!(
                "pfc \"{}\" is out of the solve and is not written",
                esc(&p.id)
            ));
            continue;
        }
        match options.pfc {
            PfcExport::Refuse => {
                return Err(MatacdcError::Export {
                    message: format!(
                        "pfc \"{}\": MATACDC has no power flow controller (export it as blocked, or take it out of service)",
                        esc(&p.id)
                    ),
                })
            }
            PfcExport::Blocked => {
                if p.mode != PfcMode::Blocked {
                    warnings.push(format!(
                        "pfc \"{}\" ({} mode) is written as blocked (n_H = 0): buses \"{}\" and \"{}\" become one MATACDC bus",
                        esc(&p.id),
                        p.mode.keyword(),
                        esc(&p.output),
                        esc(&p.input)
                    ));
                } else {
                    warnings.push(format!(
                        "pfc \"{}\" (blocked): buses \"{}\" and \"{}\" become one MATACDC bus",
                        esc(&p.id),
                        esc(&p.output),
                        esc(&p.input)
                    ));
                }
                let (i, o) = grid.pfc_terminals(k);
                merges.push((i.0, o.0));
            }
        }
    }
    for (k, d) in grid.dcdc_ixs().zip(grid.dcdcs()) {
        if !grid.dcdc_active(k) {
            warnings.push(format!(
                "dcdc \"{}\" is out of the solve and is not written",
                esc(&d.id)
            ));
            continue;
        }
        let (i, o) = grid.dcdc_terminals(k);
        let unit = d.mode == DcdcMode::Fixed && d.ratio == 1.0 && grid.bus_base_kv(i) == grid.bus_base_kv(o);
        let (i, o) = (i.0, o.0);
        if options.pfc == PfcExport::Refuse || !unit {
            return Err(MatacdcError::Export {
                message: format!(
                    "dcdc \"{}\": MATACDC has no DC/DC converter (only a fixed ratio of 1 between buses of one base can be merged, with the blocked option)",
                    esc(&d.id)
                ),
            });
        }
        warnings.push(format!(
            "dcdc \"{}\" (fixed ratio 1): buses \"{}\" and \"{}\" become one MATACDC bus",
            esc(&d.id),
            esc(&d.output),
            esc(&d.input)
        ));
        merges.push((i, o));
    }
    for &(i, o) in &merges {
        let (ri, ro) = (find(&mut rep, i), find(&mut rep, o));
        rep[ro] = ri;
    }
    // The representative of each group: its voltage-setting bus, else its first bus.
    let mut group_rep: HashMap<usize, usize> = HashMap::new();
    for k in 0..n {
        if !buses[k].in_service {
            continue;
        }
        let r = find(&mut rep, k);
        let sets = !matches!(buses[k].kind, BusKind::P { .. });
        match group_rep.get(&r).copied() {
            None => {
                group_rep.insert(r, k);
            }
            Some(cur) => {
                let cur_sets = !matches!(buses[cur].kind, BusKind::P { .. });
                if sets && cur_sets {
                    return Err(MatacdcError::Export {
                        message: format!(
                            "buses \"{}\" and \"{}\" both set a voltage and would become one MATACDC bus",
                            esc(&buses[cur].id),
                            esc(&buses[k].id)
                        ),
                    });
                }
                if sets {
                    group_rep.insert(r, k);
                }
            }
        }
    }
    let mut out_of_service = Vec::new();
    let head = |rep: &mut Vec<usize>, k: usize| group_rep.get(&find(rep, k)).copied();
    // Numbers.
    let written: Vec<usize> = (0..n)
        .filter(|&k| buses[k].in_service && head(&mut rep, k) == Some(k))
        .collect();
    let numeric = written.iter().all(|&k| as_number(&buses[k].id).is_some());
    let mut number = vec![0u64; n];
    for (pos, &k) in written.iter().enumerate() {
        number[k] = if numeric {
            as_number(&buses[k].id).unwrap_or(0)
        } else {
            pos as u64 + 1
        };
    }
    let mut bus_numbers = Vec::new();
    for k in 0..n {
        if !buses[k].in_service {
            out_of_service.push(esc(&buses[k].id));
            continue;
        }
        if let Some(h) = head(&mut rep, k) {
            number[k] = number[h];
            bus_numbers.push((buses[k].id.clone(), number[h]));
        }
    }
    if !out_of_service.is_empty() {
        warnings.push(format!(
            "buses out of service are not written, nor their lines: {}",
            out_of_service.join(", ")
        ));
    }
    if !numeric {
        warnings.push("bus ids are not all positive whole numbers: the buses are numbered 1..N in case order (the table at the top of the file maps numbers to ids)".into());
    }
    // Power per written bus: sum of the P buses of its group (PDC = −p).
    let mut p_sum = vec![0.0; n];
    for (k, bus) in buses.iter().enumerate() {
        if let (true, BusKind::P { p_mw }) = (bus.in_service, &bus.kind) {
            if let Some(h) = head(&mut rep, k) {
                p_sum[h] += p_mw;
            }
        }
    }

    let mut s = String::new();
    // A MATLAB identifier: letters, digits and `_`, starting with a letter.
    let mut name: String = grid
        .name()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if !name.starts_with(|c: char| c.is_ascii_alphabetic()) {
        name = format!("case_{name}");
    }
    s.push_str(&format!(
        "function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = {name}\n"
    ));
    s.push_str(&format!(
        "% Written by hvdcflow from the case \"{}\": DC grid only. The AC-side columns of convdc\n% (BUSAC_I, P_g, Q_g, Vtar, impedances, basekVac, limits, losses) are placeholders.\n",
        esc(grid.name()).replace('\n', " ")
    ));
    if !numeric {
        s.push_str("% bus number -> hvdcflow bus id\n");
        for &k in &written {
            s.push_str(&format!("%   {} -> {}\n", number[k], esc(&buses[k].id)));
        }
    }
    s.push_str(&format!(
        "baseMVAac = {};\nbaseMVAdc = {};\npol = {};\n\n",
        m_num(bases.power_mw),
        m_num(bases.power_mw),
        pol as u32
    ));
    s.push_str("%% DC buses: busdc_i busac_i grid Pdc Vdc basekVdc Vdcmax Vdcmin Cdc\nbusdc = [\n");
    let mut conv = String::new();
    for &k in &written {
        let base = grid.bus_base_kv(BusIx(k)) / pol;
        let v = match buses[k].kind {
            BusKind::Slack { v_pu } => v_pu,
            BusKind::Droop { v_set_pu, .. } => v_set_pu,
            BusKind::P { .. } => 1.0,
        };
        let pdc = 0.0 - p_sum[k];
        s.push_str(&format!(
            "    {} {} 1 {} {} {} 1.1 0.9 0;\n",
            number[k],
            number[k],
            m_num(pdc),
            m_num(v),
            m_num(base)
        ));
        let placeholders = "0 0.1 0 0 0.1";
        match buses[k].kind {
            BusKind::Slack { v_pu } => conv.push_str(&format!(
                "    {} 2 1 0 0 1 {placeholders} {} 1.1 0.9 1.1 1 0 0 0 0 0 0 {} 0;\n",
                number[k],
                m_num(base),
                m_num(v_pu)
            )),
            BusKind::Droop {
                v_set_pu,
                p_set_mw,
                droop_pu,
                deadband_pu,
            } => conv.push_str(&format!(
                "    {} 3 1 0 0 1 {placeholders} {} 1.1 0.9 1.1 1 0 0 0 0 {} {} {} {};\n",
                number[k],
                m_num(base),
                m_num(droop_pu / bases.power_mw),
                m_num(-p_set_mw),
                m_num(v_set_pu),
                m_num(deadband_pu)
            )),
            BusKind::P { .. } => {}
        }
    }
    s.push_str("];\n\n");
    s.push_str("%% converters: bus type_dc type_ac P_g Q_g Vtar rtf xtf bf rc xc basekVac Vmmax Vmmin Imax status LossA LossB LossCrec LossCinv droop Pdcset Vdcset dVdcset\nconvdc = [\n");
    s.push_str(&conv);
    s.push_str("];\n\n");
    s.push_str("%% branches: fbusdc tbusdc r l c rateA rateB rateC status\nbranchdc = [\n");
    let mut shunt = Vec::new();
    let mut self_loops = Vec::new();
    for (lk, l) in grid.line_ixs().zip(grid.lines()) {
        let (f, t) = grid.line_ends(lk);
        let (f, t) = (f.0, t.0);
        if !buses[f].in_service || !buses[t].in_service {
            continue;
        }
        if number[f] == number[t] {
            self_loops.push(esc(&l.id));
            continue;
        }
        let lb = grid.bus_bases(BusIx(f));
        let r_loop = match l.resistance {
            Resistance::PerUnit { r_pu } => r_pu,
            Resistance::Ohm { r_ohm } => lb.loop_r_pu(r_ohm, l.circuits),
            Resistance::PerKm { r_ohm_per_km } => {
                lb.loop_r_pu(r_ohm_per_km * l.length_km.unwrap_or(0.0), l.circuits)
            }
        };
        if l.g_us_per_km != 0.0 {
            shunt.push(esc(&l.id));
        }
        let rate = l
            .rated_current_ka
            .map_or(0.0, |i| i * f64::from(l.circuits) * lb.voltage_kv);
        s.push_str(&format!(
            "    {} {} {} 0 0 {} {} {} {};  % {}\n",
            number[f],
            number[t],
            m_num(pol * r_loop),
            m_num(rate),
            m_num(rate),
            m_num(rate),
            u8::from(l.in_service),
            esc(&l.id).replace('\n', " ")
        ));
    }
    s.push_str("];\n");
    if !shunt.is_empty() {
        warnings.push(format!(
            "MATACDC has no shunt conductance: dropped on lines {}",
            shunt.join(", ")
        ));
    }
    if !self_loops.is_empty() {
        warnings.push(format!(
            "lines between buses merged into one are not written (they carry no current with n_H = 0): {}",
            self_loops.join(", ")
        ));
    }
    warnings.push("MATACDC branches have no ids: each line id is written as a comment after its row".into());
    Ok(Export {
        text: s,
        warnings,
        bus_numbers,
    })
}
