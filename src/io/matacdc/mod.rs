//! MATACDC 1.0 DC case files: import into a [`Grid`](crate::model::Grid) and export from one.
//!
//! A MATACDC DC case is a MATLAB function file
//! (`function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = NAME`) that assigns three
//! scalars and the matrices `busdc`, `convdc` and `branchdc`. [`import`](fn@import) reads that
//! text (a small parser of the MATLAB subset such files use: scalar and matrix assignments, `%`
//! comments, `...` continuations) and maps it onto hvdcflow's model; [`export`](fn@export) writes
//! the reverse.
//!
//! The per-unit mapping (docs/case-format.md, "From MATACDC"): MATACDC's power is
//! `pol · V · I` with the per-pole resistance `r` on `BASE_KVDC² / baseMVAdc`; hvdcflow's power is
//! `V · I` with the loop resistance on `V_base² / S_base`. With `S_base = baseMVAdc` and
//! `V_base = pol · BASE_KVDC` (pole to pole for `pol = 2`), a branch's `r_pu = r / pol`, and every
//! voltage in pu is the same number in both formulations.
//!
//! The parser never panics: every failure is a [`MatacdcError`] naming the file and line, and for a
//! bad value the matrix, its row and its column.
//!
//! The module is split by stage: `lex` (tokens), `parse` (the scalars and matrices of the MATLAB
//! subset), `import` (the mapping onto the grid, [`import`](fn@import) and [`load_matacdc`]) and
//! `export` ([`export`](fn@export)).

use std::fmt;
use std::path::PathBuf;

use crate::error::{esc, num, ValidationError};
use crate::io::read::MAX_FILE_BYTES as MAX_CASE_BYTES;

mod export;
mod import;
mod lex;
mod parse;

pub use export::{export, Export, ExportOptions, PfcExport};
pub use import::{import, load_matacdc, Import, ImportOptions};

/// An error reading, mapping or writing a MATACDC case.
#[derive(Debug)]
#[non_exhaustive]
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
    /// The file is not UTF-8. [`load_matacdc`] no longer gives it (such a file is read as
    /// Windows-1252); kept for callers that match on it.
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
    /// A bus number that is not a whole number from 1 to 2^53, shown as written (a double, as
    /// MATLAB reads it, cannot tell apart the whole numbers above 2^53).
    BadNumber {
        /// The file.
        file: String,
        /// The line of the value.
        line: usize,
        /// The matrix.
        matrix: &'static str,
        /// The row, 1-based.
        row: usize,
        /// The column, 1-based.
        column: usize,
        /// The column's name.
        name: &'static str,
        /// The number as written in the file.
        written: Box<str>,
        /// What it must be.
        requirement: Box<str>,
    },
    /// The file is not a MATACDC DC case (for example an AC case: MATPOWER's `bus`, `gen`,
    /// `branch` without `busdc`).
    NotDcCase {
        /// The file.
        file: String,
        /// What the file is and what is read.
        message: String,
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
            MatacdcError::BadNumber {
                file,
                line,
                matrix,
                row,
                column,
                name,
                written,
                requirement,
            } => write!(
                f,
                "{}:{line}: {matrix} row {row}, column {column} ({name}) = {}: {requirement}",
                esc(file),
                esc(written)
            ),
            MatacdcError::NotDcCase { file, message } => write!(f, "{}: {message}", esc(file)),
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
