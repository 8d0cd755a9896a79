//! The tokens of the MATLAB subset of a MATACDC case file.

use super::MatacdcError;
use crate::error::esc;

/// A token.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Tok {
    Ident(String),
    /// A number and its text as written.
    Num(f64, String),
    /// A quoted string (`'...'` or `"..."`), its quotes removed.
    Str(String),
    Eq,
    LBracket,
    RBracket,
    Semi,
    Comma,
    Newline,
    Other(char),
}

/// The tokens of a file with their line numbers, and its `%` comments.
#[derive(Debug, Default)]
pub(super) struct Lexed {
    /// The tokens, each with its line.
    pub(super) toks: Vec<(Tok, usize)>,
    /// Each `%` comment's line and its text after the `%` (to the line end, without a `\r`).
    pub(super) comments: Vec<(usize, String)>,
}

/// Splits `text` into tokens with their line numbers. `%` starts a comment to the end of the
/// line; `...` continues the line (the rest of the line is a comment, the line end is dropped).
/// A `'` starts a string unless it follows a name, a number, `]`, `)`, `}`, `.` or `'` without a
/// blank (MATLAB's transpose, kept as [`Tok::Other`]).
pub(super) fn lex(text: &str, file: &str) -> Result<Lexed, MatacdcError> {
    let mut toks = Vec::new();
    let mut comments = Vec::new();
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
            '%' | '#' => {
                let start = i + 1;
                skip_to_eol(&mut i);
                if c == '%' {
                    let mut comment: String = chars[start.min(i)..i].iter().collect();
                    if comment.ends_with('\r') {
                        comment.pop();
                    }
                    comments.push((line, comment));
                }
            }
            '"' | '\''
                if c == '"'
                    || i == 0
                    || !(chars[i - 1].is_ascii_alphanumeric()
                        || matches!(chars[i - 1], '_' | ']' | ')' | '}' | '.' | '\'')) =>
            {
                // A string to the closing quote on the same line; a doubled quote is one quote.
                let mut value = String::new();
                i += 1;
                loop {
                    match chars.get(i) {
                        None | Some('\n') => {
                            return Err(syntax(
                                line,
                                format!("a string opened with {c} is not closed on its line"),
                            ))
                        }
                        Some(&q) if q == c => {
                            if chars.get(i + 1) == Some(&c) {
                                value.push(c);
                                i += 2;
                            } else {
                                i += 1;
                                break;
                            }
                        }
                        Some(&other) => {
                            value.push(other);
                            i += 1;
                        }
                    }
                }
                toks.push((Tok::Str(value), line));
            }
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
                    if matches!(toks.last(), Some((Tok::Num(..), _)) | Some((Tok::Ident(_), _)))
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
                toks.push((Tok::Num(value, text), line));
            }
            c => {
                toks.push((Tok::Other(c), line));
                i += 1;
            }
        }
    }
    Ok(Lexed { toks, comments })
}
