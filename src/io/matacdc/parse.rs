//! The scalars and matrices that a MATACDC case file assigns (the MATLAB subset: scalar and
//! matrix assignments, `%` comments, `...` continuations), with the line of every value.

use std::collections::HashMap;

use super::lex::{lex, Tok};
use super::MatacdcError;
use crate::error::{esc, num};

/// One value of a matrix: the number, its line and its text as written (to check that a bus
/// number is exactly the whole number written).
pub(super) type Val = (f64, usize, String);

/// The names of a MATACDC DC case.
pub(super) const DC_NAMES: [&str; 6] = ["baseMVAac", "baseMVAdc", "pol", "busdc", "convdc", "branchdc"];

/// A parsed matrix: rows of (value, line, text) cells.
#[derive(Debug, Default)]
pub(super) struct Matrix {
    pub(super) rows: Vec<Vec<Val>>,
    /// The line of the assignment, for a matrix without rows.
    pub(super) line: usize,
}

/// What the file assigns.
#[derive(Debug, Default)]
pub(super) struct Parsed {
    /// The function's name.
    pub(super) name: String,
    /// Scalar assignments: value and line.
    pub(super) scalars: HashMap<String, (f64, usize)>,
    /// Matrix assignments.
    pub(super) matrices: HashMap<String, Matrix>,
    /// Assigned names that are not part of a MATACDC DC case, in file order (their values, which
    /// may be strings, cell arrays `{...}` or matrices of anything, are skipped).
    pub(super) ignored: Vec<String>,
    /// The `%` comments: line and text after the `%`.
    pub(super) comments: Vec<(usize, String)>,
}

/// Parses `text` (`file` names it in messages) into what it assigns.
pub(super) fn parse(text: &str, file: &str) -> Result<Parsed, MatacdcError> {
    let lexed = lex(text, file)?;
    let toks = lexed.toks;
    let syntax = |line: usize, message: String| MatacdcError::Syntax {
        file: file.to_string(),
        line,
        message,
    };
    let shown = |t: &Tok| match t {
        Tok::Ident(s) => format!("`{}`", esc(s)),
        Tok::Num(x, _) => format!("the number {}", num(*x)),
        Tok::Str(_) => "a string".into(),
        Tok::Eq => "`=`".into(),
        Tok::LBracket => "`[`".into(),
        Tok::RBracket => "`]`".into(),
        Tok::Semi => "`;`".into(),
        Tok::Comma => "`,`".into(),
        Tok::Newline => "the end of the line".into(),
        Tok::Other(c) => format!("`{}`", esc(&c.to_string())),
    };
    let mut out = Parsed {
        comments: lexed.comments,
        ..Parsed::default()
    };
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
                let dc = DC_NAMES.contains(&name.as_str());
                match toks.get(i) {
                    // Not part of the DC case (a MATPOWER `mpc.version = '2'`, `mpc.bus = [...]`,
                    // `mpc.bus_name = {...}`): the value is skipped to its closing bracket.
                    Some((Tok::Str(_), _)) if !dc => i += 1,
                    Some((Tok::LBracket, _)) | Some((Tok::Other('{'), _)) if !dc => {
                        let mut depth = 0usize;
                        loop {
                            match toks.get(i).map(|t| &t.0) {
                                None => {
                                    return Err(syntax(
                                        last_line,
                                        format!("the value of `{}` is not closed", esc(&name)),
                                    ))
                                }
                                Some(Tok::LBracket) | Some(Tok::Other('{')) => depth += 1,
                                Some(Tok::RBracket) | Some(Tok::Other('}')) => {
                                    depth -= 1;
                                    if depth == 0 {
                                        i += 1;
                                        break;
                                    }
                                }
                                Some(_) => {}
                            }
                            i += 1;
                        }
                    }
                    Some((Tok::Num(x, _), l)) => {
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
                        let mut row: Vec<Val> = Vec::new();
                        loop {
                            let Some((t, l)) = toks.get(i) else {
                                return Err(syntax(
                                    last_line,
                                    format!("the matrix `{}` is not closed with `]`", esc(&name)),
                                ));
                            };
                            match t {
                                Tok::Num(x, text) => row.push((*x, *l, text.clone())),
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
                if !dc {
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
