//! The tokens of the MATLAB subset of a MATACDC case file.

use super::MatacdcError;
use crate::error::esc;

/// A token.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Tok {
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
pub(super) fn lex(text: &str, file: &str) -> Result<Vec<(Tok, usize)>, MatacdcError> {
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
