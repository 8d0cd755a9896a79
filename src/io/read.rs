//! The one reader of input files (TOML cases, MATACDC cases, profiles): capped at
//! [`MAX_FILE_BYTES`] whatever the file claims to be (a device or an endless pipe such as
//! `/dev/zero` is never read whole), with `-` meaning standard input, and a UTF-8 check that gives
//! the line and byte offset of the first invalid byte.

use std::io::Read;
use std::path::Path;

/// The largest input file read: 256 MiB.
pub const MAX_FILE_BYTES: u64 = 256 * 1024 * 1024;

/// The name of standard input in messages, when a path is `-`.
pub const STDIN_NAME: &str = "<stdin>";

/// Why an input could not be read.
#[derive(Debug)]
#[non_exhaustive]
pub enum ReadError {
    /// The operating system's error.
    Io(std::io::Error),
    /// The input is larger than [`MAX_FILE_BYTES`].
    TooLarge,
}

/// The first byte that is not UTF-8: its 1-based line and 0-based byte offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NotUtf8 {
    /// 1-based line of the first invalid byte.
    pub line: usize,
    /// 0-based byte offset of the first invalid byte.
    pub offset: usize,
}

/// True when `path` names standard input (`-`).
pub fn is_stdin(path: &Path) -> bool {
    path == Path::new("-")
}

/// The name of `path` in messages: the path, or `<stdin>` for `-`.
pub fn display_name(path: &Path) -> String {
    if is_stdin(path) {
        STDIN_NAME.to_string()
    } else {
        path.display().to_string()
    }
}

/// Reads at most one byte past [`MAX_FILE_BYTES`] from `reader`.
pub fn read_capped(reader: impl Read) -> Result<Vec<u8>, ReadError> {
    let mut bytes = Vec::new();
    reader
        .take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(ReadError::Io)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(ReadError::TooLarge);
    }
    Ok(bytes)
}

/// Reads the file at `path` (standard input for `-`), capped: a regular file whose size is above
/// the cap is refused before reading; the metadata length of a device or pipe says nothing, so
/// at most one byte past the cap is read from it.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, ReadError> {
    if is_stdin(path) {
        return read_capped(std::io::stdin().lock());
    }
    let file = std::fs::File::open(path).map_err(ReadError::Io)?;
    if file.metadata().map_err(ReadError::Io)?.len() > MAX_FILE_BYTES {
        return Err(ReadError::TooLarge);
    }
    read_capped(file)
}

/// The bytes as UTF-8 text, or where the first invalid byte is.
pub fn utf8(bytes: Vec<u8>) -> Result<String, NotUtf8> {
    String::from_utf8(bytes).map_err(|e| {
        let offset = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..offset].iter().filter(|&&b| b == b'\n').count() + 1;
        NotUtf8 { line, offset }
    })
}

/// The characters of Windows-1252 bytes 0x80..=0x9F; the five bytes that Windows-1252 leaves
/// undefined (0x81, 0x8D, 0x8F, 0x90, 0x9D) map to the C1 control of the same number, as the
/// WHATWG encoding standard (what browsers do) has it.
const CP1252_80_9F: [char; 32] = [
    '\u{20AC}', '\u{0081}', '\u{201A}', '\u{0192}', '\u{201E}', '\u{2026}', '\u{2020}', '\u{2021}',
    '\u{02C6}', '\u{2030}', '\u{0160}', '\u{2039}', '\u{0152}', '\u{008D}', '\u{017D}', '\u{008F}',
    '\u{0090}', '\u{2018}', '\u{2019}', '\u{201C}', '\u{201D}', '\u{2022}', '\u{2013}', '\u{2014}',
    '\u{02DC}', '\u{2122}', '\u{0161}', '\u{203A}', '\u{0153}', '\u{009D}', '\u{017E}', '\u{0178}',
];

/// The bytes read as Windows-1252 (every byte is a character: ASCII below 0x80, the table above
/// for 0x80..=0x9F, Latin-1 from 0xA0). Never fails.
pub fn windows_1252(bytes: &[u8]) -> String {
    bytes
        .iter()
        .map(|&b| match b {
            0x80..=0x9F => CP1252_80_9F[usize::from(b - 0x80)],
            b => char::from(b),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_1252_maps_every_byte() {
        assert_eq!(windows_1252(b"a \x96 b"), "a \u{2013} b");
        assert_eq!(
            windows_1252(b"\x80\x9f\xa0\xe9\xff"),
            "\u{20AC}\u{0178}\u{00A0}\u{00E9}\u{00FF}"
        );
        for b in [0x81u8, 0x8D, 0x8F, 0x90, 0x9D] {
            assert_eq!(windows_1252(&[b]), char::from(b).to_string());
        }
        let all: Vec<u8> = (0..=255).collect();
        assert_eq!(windows_1252(&all).chars().count(), 256);
    }
}
