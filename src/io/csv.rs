//! CSV, both ways and once: the record splitter of every CSV input (time-series profiles, case
//! folders) and the one quoting function of every CSV output ([`field`], RFC 4180; re-exported
//! as `render::csv::field`).

/// Quotes a CSV field when needed (RFC 4180): a field with a comma, a quote or a line end is
/// written in quotes, its quotes doubled.
///
/// ```
/// assert_eq!(hvdcflow::io::csv::field("A1,B1"), "\"A1,B1\"");
/// assert_eq!(hvdcflow::io::csv::field("Bb-A1"), "Bb-A1");
/// ```
pub fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A CSV record: the line it starts on and its fields.
pub(crate) type Record = (usize, Vec<String>);

/// Splits CSV text into records (RFC 4180: quoted fields, doubled quotes, CRLF), each with the
/// line it starts on. Blank lines are skipped.
pub(crate) fn records(text: &str) -> Result<Vec<Record>, (usize, String)> {
    let mut out = Vec::new();
    let mut chars = text.chars().peekable();
    let mut line = 1usize;
    let text_start = text.strip_prefix('\u{feff}').is_some();
    if text_start {
        chars.next();
    }
    while chars.peek().is_some() {
        let start = line;
        let mut fields = Vec::new();
        let mut field = String::new();
        let mut quoted_field = false;
        loop {
            match chars.next() {
                None => {
                    fields.push(std::mem::take(&mut field));
                    break;
                }
                Some('"') if field.is_empty() && !quoted_field => {
                    quoted_field = true;
                    loop {
                        match chars.next() {
                            None => return Err((start, "a quoted field is not closed".into())),
                            Some('"') if chars.peek() == Some(&'"') => {
                                chars.next();
                                field.push('"');
                            }
                            Some('"') => break,
                            Some(c) => {
                                if c == '\n' {
                                    line += 1;
                                }
                                field.push(c);
                            }
                        }
                    }
                    match chars.peek() {
                        None | Some(',') | Some('\n') | Some('\r') => {}
                        Some(_) => return Err((line, "text after a closing quote".into())),
                    }
                }
                Some(',') => {
                    fields.push(std::mem::take(&mut field));
                    quoted_field = false;
                }
                Some('\r') if chars.peek() == Some(&'\n') => {}
                Some('\n') => {
                    fields.push(std::mem::take(&mut field));
                    line += 1;
                    break;
                }
                Some(c) => field.push(c),
            }
        }
        let blank = fields.len() == 1 && fields[0].trim().is_empty() && !quoted_field;
        if !blank {
            out.push((start, fields));
        }
    }
    Ok(out)
}
